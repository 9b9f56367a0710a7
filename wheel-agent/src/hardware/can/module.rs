//! One module's two motor-controller axes as the wheel's hardware, pure:
//! the only place where motor units (rev, rev/s, N·m, A) meet the wheel's
//! (rad, m/s, N). Frames in, frames out, time passed in.
//!
//! - Steering: angle = 2π · sign · (motor − zero_offset) / gear_ratio,
//!   wrapped for continuous rotation; commanded as a motor position (the
//!   controller's kHz position loop) with the setpoint's steering rate as
//!   velocity feed-forward. With continuous rotation the target is taken
//!   the short way round from where the motor is.
//! - Drive: rim speed = 2π · r · sign · motor_velocity / gear_ratio;
//!   commanded as a motor velocity with the body's force plan as torque
//!   feed-forward, torque = sign · force · r / gear_ratio.
//! - An axis fault (error, left closed loop, silent) is an announced
//!   failure of that motor in the reading's fault bits.

use std::f64::consts::TAU;

use newheel_can::{AxisDriver, AxisState, CanFrame, Handled};
use newheel_core::geom::wrap_angle;
use newheel_schemas::{ActuatorCommand, FaultBits, SensorReading};

/// How one axis's motor turns for the wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gearing {
    /// Motor revolutions per wheel (or steering) revolution.
    pub ratio: f64,
    /// The motor turns the other way round.
    pub invert: bool,
    /// Steering: the motor position, rev, at steering angle 0.
    pub zero_offset_rev: f64,
}

impl Gearing {
    fn sign(&self) -> f64 {
        if self.invert { -1.0 } else { 1.0 }
    }

    /// Motor rev → wheel rad (continuous).
    fn angle(&self, motor_rev: f64) -> f64 {
        TAU * self.sign() * (motor_rev - self.zero_offset_rev) / self.ratio
    }

    /// Motor rev/s → wheel rad/s.
    fn rate(&self, motor_rev_s: f64) -> f64 {
        TAU * self.sign() * motor_rev_s / self.ratio
    }

    /// Wheel rad/s → motor rev/s.
    fn motor_rate(&self, rad_s: f64) -> f64 {
        self.sign() * self.ratio * rad_s / TAU
    }
}

/// A module's two axes and how they map to the wheel.
#[derive(Debug)]
pub struct ModuleAxes {
    drive: Box<dyn AxisDriver>,
    steer: Box<dyn AxisDriver>,
    drive_gear: Gearing,
    steer_gear: Gearing,
    radius_m: f64,
    continuous: bool,
    ignored: u64,
}

impl ModuleAxes {
    /// The module with wheel radius `radius_m`; `continuous` when the
    /// steering turns without limits.
    pub fn new(
        drive: Box<dyn AxisDriver>,
        drive_gear: Gearing,
        steer: Box<dyn AxisDriver>,
        steer_gear: Gearing,
        radius_m: f64,
        continuous: bool,
    ) -> Self {
        ModuleAxes {
            drive,
            steer,
            drive_gear,
            steer_gear,
            radius_m,
            continuous,
            ignored: 0,
        }
    }

    /// Starts both axes.
    pub fn start(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        self.drive.start(now, out);
        self.steer.start(now, out);
    }

    /// Takes one frame from the bus. One that neither axis takes (another
    /// node's, malformed, an unknown id) is counted and dropped.
    pub fn on_frame(&mut self, now: f64, frame: &CanFrame) -> Handled {
        let d = self.drive.on_frame(now, frame);
        let s = self.steer.on_frame(now, frame);
        match (d, s) {
            (Handled::Taken, _) | (_, Handled::Taken) => Handled::Taken,
            (Handled::Malformed(why), _) | (_, Handled::Malformed(why)) => {
                self.ignored += 1;
                Handled::Malformed(why)
            }
            (Handled::NotOurs, Handled::NotOurs) => {
                self.ignored += 1;
                Handled::NotOurs
            }
        }
    }

    /// Periodic work of both axes.
    pub fn poll(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        self.drive.poll(now, out);
        self.steer.poll(now, out);
    }

    /// Both axes in closed-loop control.
    pub fn ready(&self) -> bool {
        matches!(self.drive.state(), AxisState::Ready)
            && matches!(self.steer.state(), AxisState::Ready)
    }

    /// What start-up still waits for, naming the axis and node; `None`
    /// once both are ready.
    pub fn waiting_for(&self, now: f64) -> Option<String> {
        let parts: Vec<String> = [("drive", &self.drive), ("steer", &self.steer)]
            .into_iter()
            .filter_map(|(name, a)| a.waiting_for(now).map(|w| format!("{name} axis {w}")))
            .collect();
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    /// The axes' states (drive, steer).
    pub fn states(&self) -> (&AxisState, &AxisState) {
        (self.drive.state(), self.steer.state())
    }

    /// Frames ignored so far.
    pub fn ignored(&self) -> u64 {
        self.ignored
    }

    /// Sends the local controller's command: the steering position (when
    /// given) with its rate as feed-forward, and the drive velocity with
    /// the force as torque feed-forward.
    pub fn command(&mut self, now: f64, cmd: &ActuatorCommand, out: &mut Vec<CanFrame>) {
        let fb = self.steer.feedback();
        if let Some(target) = cmd.steer_target
            && fb.at.is_some()
        {
            let g = self.steer_gear;
            let motor = if self.continuous {
                let delta = wrap_angle(target - wrap_angle(g.angle(fb.position_rev)));
                fb.position_rev + g.sign() * g.ratio * delta / TAU
            } else {
                g.zero_offset_rev + g.sign() * g.ratio * target / TAU
            };
            self.steer
                .set_position(now, motor, g.motor_rate(cmd.steer_ff_rate), out);
        }
        let g = self.drive_gear;
        let velocity = g.motor_rate(cmd.drive_speed / self.radius_m);
        let torque = g.sign() * cmd.drive_force * self.radius_m / g.ratio;
        self.drive.set_velocity(now, velocity, torque, out);
    }

    /// Both axes idle (motors unpowered).
    pub fn idle(&mut self, now: f64, out: &mut Vec<CanFrame>) {
        self.drive.idle(now, out);
        self.steer.idle(now, out);
    }

    /// The wheel's reading from the newest encoder estimates. Its sequence
    /// counts encoder messages (0 before the first); its stamp is when the
    /// newest arrived.
    pub fn reading(&self) -> SensorReading {
        let (d, s) = (self.drive.feedback(), self.steer.feedback());
        let angle = self.steer_gear.angle(s.position_rev);
        let faulted = |st: &AxisState| matches!(st, AxisState::Fault(_));
        SensorReading {
            seq: d.count + s.count,
            stamp: d.at.unwrap_or(0.0).max(s.at.unwrap_or(0.0)),
            steer_angle: if self.continuous {
                wrap_angle(angle)
            } else {
                angle
            },
            steer_rate: self.steer_gear.rate(s.velocity_rev_s),
            wheel_speed: self.drive_gear.rate(d.velocity_rev_s) * self.radius_m,
            current: d.current_a,
            faults: FaultBits {
                steer: faulted(self.steer.state()),
                drive: faulted(self.drive.state()),
            },
            // Motor controllers carry no IMU; a module with one reads it
            // beside the bus.
            gyro_z: None,
            ignored: self.ignored,
        }
    }
}
