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
    /// Steering-rate feed-forward of the target, rad/s (the setpoint's;
    /// 0 while holding).
    pub steer_ff_rate: f64,
    /// The steering position for hardware with its own position loop:
    /// the target, or `None` while the steering is failed or passive.
    pub steer_position: Option<f64>,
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
        let err = target - measured;
        let steer_rate = self.steer_loop(err, ff_rate, dt, failures);
        let drive = self.drive_loop(speed_ref, err, sensors.wheel_speed, holding, dt, failures);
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
            steer_ff_rate: ff_rate,
            steer_position: (!(failures.steer_failed || self.limits.passive)).then_some(target),
        }
    }

    /// Steering: FF + PI on the angle error `err`, rad, rate-limited, with
    /// conditional integration (no wind-up while saturated). Returns the
    /// steering rate command, rad/s.
    fn steer_loop(&mut self, err: f64, ff_rate: f64, dt: f64, failures: &FailureFlags) -> f64 {
        let lim = self.limits;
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
        steer_rate
    }

    /// Drive: cosine-scaled target, PI on speed, acceleration-limited.
    /// Returns the rim speed command, m/s.
    fn drive_loop(
        &mut self,
        speed_ref: f64,
        err: f64,
        wheel_speed: f64,
        holding: bool,
        dt: f64,
        failures: &FailureFlags,
    ) -> f64 {
        let lim = self.limits;
        let mut reference = speed_ref;
        if self.cfg.cosine_scaling && !failures.steer_failed {
            reference *= err.cos().max(0.0);
        }
        reference = reference.clamp(-lim.max_speed, lim.max_speed);
        let speed_err = reference - wheel_speed;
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
        drive
    }

    /// The output as an actuator command.
    pub fn command(out: &ControlOutput, seq: u64, now: f64) -> ActuatorCommand {
        ActuatorCommand {
            steer_ff_rate: out.steer_ff_rate,
            steer_target: out.steer_position,
            seq,
            stamp: now,
            steer_rate: out.steer_rate,
            drive_speed: out.drive_speed,
            drive_force: out.drive_force,
        }
    }
}

#[cfg(test)]
mod tests;
