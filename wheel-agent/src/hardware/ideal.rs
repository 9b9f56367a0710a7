//! `--hardware ideal`: a kinematic actuator model for tests and benchmarks.
//! Steering rate and drive speed follow their commands through first-order
//! responses within the module's limits. Pure: time is passed in.

use newheel_schemas::{ActuatorCommand, FaultBits, SensorReading, WheelLimits};

use super::Hardware;

/// Time constant of the steering-rate response, s.
pub const STEER_TAU: f64 = 0.03;
/// Time constant of the drive-speed response, s.
pub const DRIVE_TAU: f64 = 0.05;

/// The ideal actuator model.
#[derive(Debug, Clone)]
pub struct IdealHardware {
    limits: WheelLimits,
    angle: f64,
    rate: f64,
    speed: f64,
    cmd: ActuatorCommand,
    time: Option<f64>,
    seq: u64,
    /// Faults to report (a test can set them).
    pub faults: FaultBits,
}

impl IdealHardware {
    /// A module at rest at steering angle 0.
    pub fn new(limits: WheelLimits) -> Self {
        IdealHardware {
            limits,
            angle: 0.0,
            rate: 0.0,
            speed: 0.0,
            cmd: ActuatorCommand::default(),
            time: None,
            seq: 0,
            faults: FaultBits::default(),
        }
    }

    fn advance(&mut self, now: f64) {
        let dt = match self.time {
            Some(t) if now > t => now - t,
            Some(_) => return,
            None => {
                self.time = Some(now);
                return;
            }
        };
        self.time = Some(now);
        // Integrate in ≤ 1 ms steps so large gaps stay stable.
        let n = (dt / 1e-3).ceil().max(1.0) as usize;
        let h = dt / n as f64;
        let lim = self.limits;
        let want_rate = self
            .cmd
            .steer_rate
            .clamp(-lim.max_steer_rate, lim.max_steer_rate);
        let want_speed = self.cmd.drive_speed.clamp(-lim.max_speed, lim.max_speed);
        for _ in 0..n {
            self.rate += (want_rate - self.rate) * (h / STEER_TAU).min(1.0);
            let dv = (want_speed - self.speed) * (h / DRIVE_TAU).min(1.0);
            let dv_max = lim.max_accel * h;
            self.speed += dv.clamp(-dv_max, dv_max);
            self.angle += self.rate * h;
            if let Some([lo, hi]) = lim.steer_limits
                && (self.angle <= lo || self.angle >= hi)
            {
                self.angle = self.angle.clamp(lo, hi);
                self.rate = 0.0;
            }
        }
        if lim.steer_limits.is_none() {
            self.angle = newheel_core::geom::wrap_angle(self.angle);
        }
    }
}

impl Hardware for IdealHardware {
    fn read(&mut self, now: f64) -> SensorReading {
        self.advance(now);
        self.seq += 1;
        SensorReading {
            ignored: 0,
            seq: self.seq,
            stamp: now,
            steer_angle: self.angle,
            steer_rate: self.rate,
            wheel_speed: self.speed,
            current: self.cmd.drive_force.abs() * self.limits.radius / 0.1,
            faults: self.faults,
            // Ideal hardware has no body around it to turn.
            gyro_z: None,
        }
    }

    fn write(&mut self, cmd: &ActuatorCommand, now: f64) {
        self.advance(now);
        self.cmd = *cmd;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_commands_within_limits() {
        let lim = WheelLimits::default();
        let mut hw = IdealHardware::new(lim);
        hw.read(0.0);
        hw.write(
            &ActuatorCommand {
                steer_rate: 100.0,
                drive_speed: 100.0,
                ..ActuatorCommand::default()
            },
            0.0,
        );
        let s = hw.read(0.1);
        assert!(s.steer_rate <= lim.max_steer_rate + 1e-12);
        // Acceleration-limited: at most 2 m/s² × 0.1 s.
        assert!(s.wheel_speed <= lim.max_accel * 0.1 + 1e-9);
        let s = hw.read(5.0);
        assert!((s.wheel_speed - lim.max_speed).abs() < 1e-6);
    }
}
