//! The module's local controller: pure, synchronous, with time passed in.
//!
//! - **Steering position loop**: feed-forward steering rate from the setpoint
//!   (eq. 2) plus PI on the steering-angle error, limited to the module's
//!   steering rate. Continuous-rotation modules take the short way round;
//!   modules with steering limits stay inside them.
//! - **Drive speed loop**: the target rim speed plus PI on the speed error,
//!   limited to the module's speed and acceleration, with the setpoint's
//!   acceleration feed-forward and drag-share force passed through.
//! - **Cosine scaling**: while the wheel is still turning towards its
//!   heading the drive target is scaled by cos(steering error) (and never
//!   reversed by it), so a wheel does not push sideways.
//! - **Setpoint lifetime** (250 ms by default, HEBI's command lifetime):
//!   when the last setpoint is older than its lifetime the drive ramps to
//!   zero and the steering holds where it is, so a wheel never runs away
//!   when its body vanishes (ros2_controllers PR #1289 behaviour). The
//!   wheel owns the limit: a setpoint's own lifetime is clamped to
//!   [`ControllerConfig::max_lifetime`] (at most 1 s) and counted from its
//!   arrival on the wheel's clock, never from the sender's stamp.
//! - **Ordering that forgery cannot poison**: setpoints of one body
//!   instance are taken in sequence order, but once the newest one has
//!   expired any valid setpoint starts a new stream, whatever its number;
//!   a number far ahead ([`MAX_SEQ_JUMP`]) is refused without moving the
//!   order, so it cannot lock the stream.

use newheel_schemas::bounds::{DEFAULT_SETPOINT_LIFETIME_S, MAX_SEQ_JUMP, SETPOINT_LIFETIME_S};
use newheel_schemas::{ActuatorCommand, FailureFlags, SensorReading, WheelLimits, WheelSetpoint};

/// Steering errors beyond this, rad, are left to the P term.
const INTEGRAL_BAND_RAD: f64 = 0.1;
/// Speed errors beyond this, m/s, are left to the P term.
const INTEGRAL_BAND_MPS: f64 = 0.1;

/// Gains and timing. Gains in 1/s (P) and 1/s² (I).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Steering P gain, (rad/s) per rad.
    pub steer_kp: f64,
    /// Steering I gain, (rad/s) per rad·s.
    pub steer_ki: f64,
    /// Drive P gain, (m/s) per (m/s).
    pub drive_kp: f64,
    /// Drive I gain, (m/s) per (m/s)·s.
    pub drive_ki: f64,
    /// The longest a setpoint stays valid after it arrived, s, whatever
    /// it says: a setpoint that carries no lifetime (0) or a longer one
    /// gets this. Within [`SETPOINT_LIFETIME_S`].
    pub max_lifetime: f64,
    /// Scale the drive by cos(steering error).
    pub cosine_scaling: bool,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            steer_kp: 10.0,
            steer_ki: 2.0,
            drive_kp: 0.5,
            drive_ki: 2.0,
            max_lifetime: DEFAULT_SETPOINT_LIFETIME_S,
            cosine_scaling: true,
        }
    }
}

/// What one controller step decided.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Steering-rate command, rad/s.
    pub steer_rate: f64,
    /// Drive rim-speed command, m/s.
    pub drive_speed: f64,
    /// Drive force feed-forward, N.
    pub drive_force: f64,
    /// Target steering angle relative to the mount, rad.
    pub target_angle: f64,
    /// Steering error, rad.
    pub steer_error: f64,
    /// The setpoint has expired (or none has arrived): holding.
    pub holding: bool,
}

/// Why a setpoint was not taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SetpointRefusal {
    /// A number is not finite.
    #[error("a field is not a finite number")]
    NotFinite,
    /// Not newer than the live setpoint of the same body.
    #[error("sequence {got} is not after the live setpoint's {live}")]
    OutOfOrder {
        /// Its sequence number.
        got: u64,
        /// The live one's.
        live: u64,
    },
    /// Implausibly far ahead of the live setpoint.
    #[error("sequence {got} jumps more than {MAX_SEQ_JUMP} ahead of the live setpoint's {live}")]
    SeqJump {
        /// Its sequence number.
        got: u64,
        /// The live one's.
        live: u64,
    },
    /// From another body than the live setpoint's.
    #[error("another body's setpoint while body {live}'s is live")]
    OtherBody {
        /// The live setpoint's body.
        live: newheel_schemas::InstanceId,
    },
}

/// The controller of one module.
#[derive(Debug, Clone)]
pub struct LocalController {
    cfg: ControllerConfig,
    limits: WheelLimits,
    mount_yaw: f64,
    setpoint: Option<(WheelSetpoint, f64)>,
    hold_angle: Option<f64>,
    steer_i: f64,
    drive_i: f64,
    last_drive: f64,
    last_time: Option<f64>,
}

fn wrap(a: f64) -> f64 {
    newheel_core::geom::wrap_angle(a)
}

impl LocalController {
    /// A controller for a module with `limits`, mounted at `mount_yaw` rad.
    pub fn new(cfg: ControllerConfig, limits: WheelLimits, mount_yaw: f64) -> Self {
        LocalController {
            cfg,
            limits,
            mount_yaw,
            setpoint: None,
            hold_angle: None,
            steer_i: 0.0,
            drive_i: 0.0,
            last_drive: 0.0,
            last_time: None,
        }
    }

    /// The mount yaw changed (the module was moved).
    pub fn set_mount_yaw(&mut self, yaw: f64) {
        self.mount_yaw = yaw;
        self.clear_setpoint();
    }

    /// Takes a new setpoint received at `now` s (the wheel's clock).
    ///
    /// While the current one is live, only a later setpoint of the same
    /// body is taken: later by sequence number, never by stamp (a sender's
    /// stamp says nothing the wheel can trust), and not more than
    /// [`MAX_SEQ_JUMP`] later. Once it has expired, any valid setpoint
    /// starts a new stream.
    ///
    /// # Errors
    ///
    /// Why it was not taken; nothing changes then.
    pub fn set_setpoint(&mut self, sp: WheelSetpoint, now: f64) -> Result<(), SetpointRefusal> {
        let finite = sp.heading.is_finite()
            && sp.speed.is_finite()
            && sp.heading_rate.is_finite()
            && sp.accel.is_finite()
            && sp.force.is_finite()
            && sp.lifetime.is_finite();
        if !finite {
            return Err(SetpointRefusal::NotFinite);
        }
        // Fix (restarted body ignored as stale): a restarted body counts its
        // sequence from zero again, so its setpoints looked older than the
        // dead body's last one. Ordering only matters against a live
        // setpoint (a reordered one must not replace a newer one); after
        // expiry the wheel holds, and the next setpoint starts a new stream.
        //
        // Fix (forged setpoint runaway): a setpoint with seq 2^64-1, stamp
        // and lifetime 1e300 was taken and, being "newest" for ever, locked
        // out the body's real ones while it drove the wheel. The lifetime
        // is now the wheel's own (clamped, from arrival), the stamp plays no
        // part, and a jump far ahead is refused without moving the order.
        if let Some(cur) = self.live_setpoint(now) {
            if sp.body != cur.body {
                return Err(SetpointRefusal::OtherBody { live: cur.body });
            }
            if sp.seq <= cur.seq {
                return Err(SetpointRefusal::OutOfOrder {
                    got: sp.seq,
                    live: cur.seq,
                });
            }
            if sp.seq - cur.seq > MAX_SEQ_JUMP {
                return Err(SetpointRefusal::SeqJump {
                    got: sp.seq,
                    live: cur.seq,
                });
            }
        }
        self.setpoint = Some((sp, now));
        self.hold_angle = None;
        Ok(())
    }

    /// How long `sp` stays valid after its arrival, s: its own lifetime,
    /// never more than the wheel's maximum; the maximum if it says 0.
    pub fn granted_lifetime(&self, sp: &WheelSetpoint) -> f64 {
        let max = self
            .cfg
            .max_lifetime
            .clamp(SETPOINT_LIFETIME_S.min, SETPOINT_LIFETIME_S.max);
        if sp.lifetime > 0.0 {
            sp.lifetime.min(max)
        } else {
            max
        }
    }

    /// Forgets the setpoint (the body changed): drive stops, steering holds.
    pub fn clear_setpoint(&mut self) {
        self.setpoint = None;
    }

    /// The sequence number of the setpoint being tracked (0 if none).
    pub fn setpoint_seq(&self) -> u64 {
        self.setpoint.map(|(s, _)| s.seq).unwrap_or(0)
    }

    fn live_setpoint(&self, now: f64) -> Option<WheelSetpoint> {
        let (sp, at) = self.setpoint?;
        (now - at <= self.granted_lifetime(&sp)).then_some(sp)
    }

    /// Picks the target steering angle for a body-frame heading.
    fn target_angle(&self, heading: f64, measured: f64) -> f64 {
        let a = wrap(heading - self.mount_yaw);
        match self.limits.steer_limits {
            None => measured + wrap(a - measured),
            Some([lo, hi]) => {
                // The representative inside the limits nearest the measured
                // angle.
                let mut best = a.clamp(lo, hi);
                let mut cost = f64::INFINITY;
                for k in -2..=2 {
                    let c = a + std::f64::consts::TAU * k as f64;
                    if c >= lo && c <= hi && (c - measured).abs() < cost {
                        cost = (c - measured).abs();
                        best = c;
                    }
                }
                best
            }
        }
    }

    /// One control step at time `now` s with the latest `sensors`.
    pub fn step(
        &mut self,
        now: f64,
        sensors: &SensorReading,
        failures: &FailureFlags,
    ) -> ControlOutput {
        let dt = match self.last_time {
            Some(t) if now > t => (now - t).min(0.1),
            _ => 0.0,
        };
        self.last_time = Some(now);
        let lim = self.limits;
        let measured = sensors.steer_angle;
        let sp = self.live_setpoint(now);
        let holding = sp.is_none();
        let (target, ff_rate, speed_ref, force) = match sp {
            Some(sp) => (
                self.target_angle(sp.heading, measured),
                sp.heading_rate,
                sp.speed,
                sp.force,
            ),
            None => {
                let hold = *self.hold_angle.get_or_insert(measured);
                (hold, 0.0, 0.0, 0.0)
            }
        };
        // Steering: FF + PI, rate-limited, with conditional integration
        // (no wind-up while saturated).
        let err = target - measured;
        let mut steer_rate = ff_rate + self.cfg.steer_kp * err + self.cfg.steer_ki * self.steer_i;
        let max_rate = lim.max_steer_rate;
        // Integral separation: the I term only trims small residual errors,
        // so large moves (rate-limited anyway) do not wind it up.
        if steer_rate.abs() < max_rate && err.abs() < INTEGRAL_BAND_RAD {
            self.steer_i += err * dt;
        }
        steer_rate = steer_rate.clamp(-max_rate, max_rate);
        if failures.steer_failed || lim.passive {
            steer_rate = 0.0;
            self.steer_i = 0.0;
        }
        // Drive: cosine-scaled target, PI on speed, acceleration-limited.
        let mut reference = speed_ref;
        if self.cfg.cosine_scaling && !failures.steer_failed {
            reference *= err.cos().max(0.0);
        }
        reference = reference.clamp(-lim.max_speed, lim.max_speed);
        let speed_err = reference - sensors.wheel_speed;
        let mut drive =
            reference + self.cfg.drive_kp * speed_err + self.cfg.drive_ki * self.drive_i;
        if holding || speed_ref == 0.0 {
            // Stop (an expired setpoint, or the body asks for zero speed):
            // no integral or proportional push against a stopped body. A
            // wheel that corrects its own creep while the others do too
            // pushes against them; stopping the motor is what every wheel
            // can agree on.
            self.drive_i = 0.0;
            drive = 0.0;
        }
        let unclipped = drive;
        drive = drive.clamp(-lim.max_speed, lim.max_speed);
        // Fix (acceleration limit bypassed at dt = 0): a setpoint applied
        // at the instant of the last step (dt = 0) used to skip this clamp,
        // so a stop or a reversal jumped the drive command to its new value
        // at once. The limit holds over the whole timeline: no time, no
        // change.
        let step = lim.max_accel * dt;
        drive = drive.clamp(self.last_drive - step, self.last_drive + step);
        // Conditional integration: not while the speed or acceleration
        // limit clips the output (the error is then the limiter's doing).
        if !holding && (drive - unclipped).abs() < 1e-12 && speed_err.abs() < INTEGRAL_BAND_MPS {
            self.drive_i += speed_err * dt;
        }
        if failures.drive_failed || lim.passive {
            drive = 0.0;
            self.drive_i = 0.0;
        }
        self.last_drive = drive;
        ControlOutput {
            steer_rate,
            drive_speed: drive,
            drive_force: if holding || failures.drive_failed {
                0.0
            } else {
                force
            },
            target_angle: target,
            steer_error: err,
            holding,
        }
    }

    /// The output as an actuator command.
    pub fn command(out: &ControlOutput, seq: u64, now: f64) -> ActuatorCommand {
        ActuatorCommand {
            seq,
            stamp: now,
            steer_rate: out.steer_rate,
            drive_speed: out.drive_speed,
            drive_force: out.drive_force,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hardware::{Hardware, IdealHardware};
    use approx::assert_abs_diff_eq;

    fn sp(seq: u64, heading: f64, speed: f64) -> WheelSetpoint {
        WheelSetpoint {
            instance: newheel_schemas::InstanceId(1),
            body: newheel_schemas::InstanceId(2),
            seq,
            stamp: seq as f64 * 0.02,
            heading,
            speed,
            heading_rate: 0.0,
            accel: 0.0,
            force: 0.0,
            lifetime: 0.25,
        }
    }

    /// Runs the controller against the ideal actuator model for `secs`,
    /// refreshing the setpoint every 20 ms while `fresh(t)`.
    fn run(
        secs: f64,
        target: (f64, f64),
        fresh: impl Fn(f64) -> bool,
    ) -> (IdealHardware, Vec<(f64, SensorReading)>) {
        let limits = WheelLimits::default();
        let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
        let mut hw = IdealHardware::new(limits);
        let mut log = Vec::new();
        let dt = 0.005;
        let mut seq = 0;
        let mut next_sp = 0.0;
        let mut t = 0.0;
        while t < secs {
            if t >= next_sp && fresh(t) {
                seq += 1;
                let _ = c.set_setpoint(sp(seq, target.0, target.1), t);
                next_sp += 0.02;
            } else if t >= next_sp {
                next_sp += 0.02;
            }
            let s = hw.read(t);
            let out = c.step(t, &s, &FailureFlags::HEALTHY);
            hw.write(&LocalController::command(&out, seq, t), t);
            log.push((t, s));
            t += dt;
        }
        (hw, log)
    }

    /// Regression (acceleration limit bypassed at dt = 0): a stop applied
    /// at the same instant as the last step cut the drive command from
    /// 0.6 m/s to 0 at once.
    #[test]
    fn a_stop_at_the_instant_of_the_last_step_keeps_the_acceleration_limit() {
        let limits = WheelLimits::default();
        let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
        let mut hw = IdealHardware::new(limits);
        let mut t = 0.0;
        for k in 1..=50 {
            t = k as f64 * 0.02;
            let _ = c.set_setpoint(sp(k, 0.0, 0.6), t);
            let out = c.step(t, &hw.read(t), &FailureFlags::HEALTHY);
            hw.write(&LocalController::command(&out, k, t), t);
        }
        let before = c.last_drive;
        assert!(before > 0.55, "{before}");
        // The stop arrives at the instant of the last step (dt = 0).
        let _ = c.set_setpoint(sp(51, 0.0, 0.0), t);
        let out = c.step(t, &hw.read(t), &FailureFlags::HEALTHY);
        assert_abs_diff_eq!(out.drive_speed, before, epsilon = 1e-12);
        let out = c.step(t + 0.02, &hw.read(t + 0.02), &FailureFlags::HEALTHY);
        assert_abs_diff_eq!(
            out.drive_speed,
            before - limits.max_accel * 0.02,
            epsilon = 1e-9
        );
    }

    #[test]
    fn tracks_heading_and_speed() {
        let (mut hw, _) = run(3.0, (1.2, 0.6), |_| true);
        let s = hw.read(3.0);
        assert_abs_diff_eq!(s.steer_angle, 1.2, epsilon = 1e-3);
        assert_abs_diff_eq!(s.wheel_speed, 0.6, epsilon = 5e-3);
    }

    #[test]
    fn cosine_scaling_holds_the_drive_while_turning() {
        // Asked to go 90° sideways at once: while the error is large the
        // drive stays near zero.
        let (_, log) = run(0.1, (std::f64::consts::FRAC_PI_2, 0.8), |_| true);
        let early = log.iter().find(|(t, _)| *t > 0.03).unwrap().1;
        assert!(early.wheel_speed.abs() < 0.05, "{early:?}");
    }

    /// Regression: after its body died, a wheel ignored a restarted body
    /// (sequence and stamps from zero again) as stale.
    #[test]
    fn restarted_body_is_not_ignored_as_stale_after_expiry() {
        let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
        assert!(c.set_setpoint(sp(5000, 0.0, 0.5), 100.0).is_ok());
        // While it is live, an older setpoint is still refused.
        assert!(c.set_setpoint(sp(4999, 0.0, 0.5), 100.1).is_err());
        // Expired (lifetime 0.25 s): a new body's first setpoints are taken.
        assert!(c.set_setpoint(sp(1, 0.0, 0.3), 100.3).is_ok());
        assert_eq!(c.setpoint_seq(), 1);
        assert!(c.set_setpoint(sp(2, 0.0, 0.3), 100.32).is_ok());
        assert_eq!(c.setpoint_seq(), 2);
    }

    /// Regression (forged setpoint runaway): three forged setpoints with
    /// seq = 2^64 - 1, a huge stamp and a long lifetime drove the wheel for
    /// good and locked out the body. Now the far jump is refused while the
    /// body's stream is live, and even a forgery taken after a gap lives
    /// only the wheel's own lifetime, after which the body's next setpoint
    /// is taken whatever its number.
    #[test]
    fn forged_setpoint_runaway_cannot_outlive_the_wheels_lifetime() {
        let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
        assert!(c.set_setpoint(sp(10, 0.0, 0.1), 0.0).is_ok());
        let mut forged = sp(u64::MAX, 0.0, 0.6);
        forged.stamp = 1e9;
        forged.lifetime = 1.0;
        assert!(matches!(
            c.set_setpoint(forged, 0.01),
            Err(SetpointRefusal::SeqJump { .. })
        ));
        // The body's stream goes on.
        assert!(c.set_setpoint(sp(11, 0.0, 0.1), 0.02).is_ok());
        // After a gap (the stream expired) a forgery is taken...
        assert!(c.set_setpoint(forged, 1.0).is_ok());
        assert_eq!(
            c.granted_lifetime(&forged),
            0.25,
            "clamped to the wheel's maximum"
        );
        // ...but the wheel holds once the wheel's lifetime has passed...
        let s = SensorReading::default();
        assert!(!c.step(1.2, &s, &FailureFlags::HEALTHY).holding);
        assert!(c.step(1.26, &s, &FailureFlags::HEALTHY).holding);
        // ...and the body's next setpoint is taken.
        assert!(c.set_setpoint(sp(12, 0.0, 0.1), 1.27).is_ok());
        assert_eq!(c.setpoint_seq(), 12);
    }

    /// Regression (lifetime bound): `--setpoint-lifetime 3600` was
    /// accepted and wheels drove on after their body was killed. The
    /// wheel grants at most its own maximum, counted from arrival.
    #[test]
    fn lifetime_bound_is_the_wheels_own_counted_from_arrival() {
        let mut cfg = ControllerConfig {
            max_lifetime: 0.5,
            ..ControllerConfig::default()
        };
        let c = LocalController::new(cfg, WheelLimits::default(), 0.0);
        let mut s = sp(1, 0.0, 0.5);
        s.lifetime = 3600.0;
        assert_eq!(c.granted_lifetime(&s), 0.5);
        s.lifetime = 0.1;
        assert_eq!(c.granted_lifetime(&s), 0.1);
        s.lifetime = 0.0;
        assert_eq!(c.granted_lifetime(&s), 0.5, "none given: the maximum");
        cfg.max_lifetime = 1e6;
        let c = LocalController::new(cfg, WheelLimits::default(), 0.0);
        assert_eq!(
            c.granted_lifetime(&s),
            SETPOINT_LIFETIME_S.max,
            "never over 1 s"
        );
        // A stamp from the far future or past changes nothing.
        let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
        let mut late = sp(1, 0.0, 0.5);
        late.stamp = -1e6;
        assert!(c.set_setpoint(late, 5.0).is_ok());
        assert!(
            !c.step(5.2, &SensorReading::default(), &FailureFlags::HEALTHY)
                .holding
        );
    }

    #[test]
    fn a_setpoint_from_another_body_is_refused_while_one_is_live() {
        let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
        assert!(c.set_setpoint(sp(5, 0.0, 0.1), 0.0).is_ok());
        let mut other = sp(6, 0.0, 0.1);
        other.body = newheel_schemas::InstanceId(99);
        assert!(matches!(
            c.set_setpoint(other, 0.01),
            Err(SetpointRefusal::OtherBody { .. })
        ));
    }

    #[test]
    fn expired_setpoint_stops_drive_and_holds_steering() {
        // Setpoints stop at t = 1 s; within lifetime + ramp-down the wheel
        // is stopped and its steering has not moved.
        let (mut hw, log) = run(2.0, (0.7, 0.8), |t| t < 1.0);
        let at_expiry = log.iter().find(|(t, _)| *t >= 1.0).unwrap().1.steer_angle;
        let s = hw.read(2.0);
        assert!(s.wheel_speed.abs() < 1e-3, "{s:?}");
        assert_abs_diff_eq!(s.steer_angle, at_expiry, epsilon = 2e-2);
        // Below 1 cm/s no later than: last setpoint (0.98 s) + lifetime
        // (0.25 s) + ramp-down at the acceleration limit (0.8 / 2.0 s) +
        // three time constants of the actuator (3 × 0.05 s).
        let stopped = log
            .iter()
            .find(|(t, s)| *t > 1.0 && s.wheel_speed.abs() < 1e-2)
            .unwrap()
            .0;
        assert!(stopped <= 0.98 + 0.25 + 0.4 + 0.15, "stopped at {stopped}");
        // And it was still driving before the lifetime ran out.
        let before = log.iter().find(|(t, _)| *t >= 1.2).unwrap().1;
        assert!(before.wheel_speed > 0.7, "{before:?}");
    }

    /// Regression: asked for zero speed, the drive PI kept correcting the
    /// wheel's creep with its P and I terms; wheels at different headings
    /// then crept against each other (and against a dragged wheel) while
    /// they steered at a standstill.
    #[test]
    fn zero_speed_reference_stops_the_motor_instead_of_correcting_creep() {
        let limits = WheelLimits::default();
        let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
        // Drive a while, so the integrator holds something.
        let mut t = 0.0;
        for k in 0..100 {
            let _ = c.set_setpoint(sp(k, 0.0, 0.5), t);
            let s = SensorReading {
                wheel_speed: 0.45,
                ..SensorReading::default()
            };
            c.step(t, &s, &FailureFlags::HEALTHY);
            t += 0.01;
        }
        // Now zero speed, with the wheel still creeping backwards.
        let mut last = f64::NAN;
        for k in 100..400 {
            let _ = c.set_setpoint(sp(k, 1.0, 0.0), t);
            let s = SensorReading {
                wheel_speed: -0.003,
                ..SensorReading::default()
            };
            last = c.step(t, &s, &FailureFlags::HEALTHY).drive_speed;
            t += 0.01;
        }
        assert_eq!(last, 0.0, "no push against the creep");
    }

    #[test]
    fn continuous_rotation_takes_the_short_way() {
        let limits = WheelLimits::default();
        let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
        let _ = c.set_setpoint(sp(1, -3.0, 0.0), 0.0);
        let s = SensorReading {
            steer_angle: 3.0,
            ..SensorReading::default()
        };
        let out = c.step(0.0, &s, &FailureFlags::HEALTHY);
        // From 3.0 to −3.0 rad the short way is +0.28 rad, not −6 rad.
        assert!(out.steer_rate > 0.0);
        assert_abs_diff_eq!(
            out.steer_error,
            std::f64::consts::TAU - 6.0,
            epsilon = 1e-12
        );
    }

    #[test]
    fn stale_or_non_finite_setpoints_are_ignored() {
        let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
        assert!(c.set_setpoint(sp(5, 0.1, 0.1), 0.0).is_ok());
        assert!(c.set_setpoint(sp(4, 0.1, 0.1), 0.01).is_err());
        assert!(c.set_setpoint(sp(6, f64::NAN, 0.1), 0.02).is_err());
        assert_eq!(c.setpoint_seq(), 5);
    }

    #[test]
    fn failed_actuators_do_not_move() {
        let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
        let _ = c.set_setpoint(sp(1, 1.0, 0.5), 0.0);
        let f = FailureFlags {
            steer_failed: true,
            steer_angle: 0.0,
            drive_failed: true,
        };
        let out = c.step(0.0, &SensorReading::default(), &f);
        assert_eq!((out.steer_rate, out.drive_speed), (0.0, 0.0));
    }
}
