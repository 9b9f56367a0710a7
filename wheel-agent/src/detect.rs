//! The module's own failure detectors: pure, synchronous, time passed in.
//!
//! Each compares a signal with a threshold and fires only once the signal
//! has stayed past it for a persistence time, so a transient (a step in the
//! command, one noisy reading) never raises a flag:
//!
//! | detector | signal | fires when (defaults) | classified |
//! |---|---|---|---|
//! | steer tracking | measured ÷ expected steering travel while a rate ≥ 0.05 rad/s is commanded on average (expected: the commands as sent, each through the motor's first-order response, 30 ms, from when it was sent to the next, scaled to the hardware's own time between fresh readings; readings more than 0.1 s apart restart it) | ratio < 0.3 in two windows in a row, each ≥ 0.1 s and ≥ 0.02 rad expected | steer |
//! | drive stall | current while the drive is commanded ≥ 0.1 m/s and the rim turns at < 30 % of it | ≥ 60 % of stall current for 0.1 s | drive |
//! | drive runaway | rim speed minus the speed a healthy drive would have (the commands as sent, each through its first-order response, 50 ms, within its acceleration limit) | beyond max(0.25 m/s, 50 %) faster or the wrong way, for 0.1 s | drive |
//! | sensor dropout | age of the newest changed reading; non-finite values | no fresh reading for 0.25 s: both, until readings have been fresh again for 0.5 s (the one detection that does not latch); a non-finite angle or speed for 0.04 s: steer or drive | both / steer / drive |
//!
//! The command side of each comparison is what healthy motors make of the
//! commands as they were sent ([`Detectors::commanded`]): a wheel commands
//! on every reading and again on every setpoint, and a setpoint that lands
//! just before a reading has acted for a sliver of the interval, not all
//! of it. Steering and drive detectors run only while a setpoint is live
//! (a holding wheel is told to stand still, which a stuck actuator also
//! does).

use newheel_core::geom::wrap_angle;
use newheel_schemas::{
    Detection, Detector, Evidence, FailureFlags, FailureKind, SensorReading, WheelLimits,
};

use crate::controller::ControlOutput;

mod response;
use response::{Motors, Response};

/// Thresholds and persistence times. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// Steering: judged only while the commanded rate is at least this,
    /// rad/s.
    pub steer_min_rate: f64,
    /// Steering: judged only while the tracking error is at least this,
    /// rad (0: whenever a rate is commanded, feed-forward included, so a
    /// stuck motor shows as soon as the heading is asked to move).
    pub steer_min_error: f64,
    /// Steering: fires when measured travel is below this fraction of the
    /// commanded travel.
    pub steer_ratio: f64,
    /// Steering: shortest window, s.
    pub steer_persist_s: f64,
    /// Steering: consecutive windows that must fail.
    pub steer_windows: u32,
    /// Steering: least expected travel in the window, rad.
    pub steer_min_travel: f64,
    /// Steering: fresh readings further apart than this on the wheel's
    /// clock restart the judgement, s (hardware must report at least this
    /// often for its steering to be judged).
    pub steer_gap_s: f64,
    /// Time constant of the steering motor's rate response, s: the
    /// expected travel follows the command through it (the simulator's
    /// modules: 0.03 s).
    pub steer_tau_s: f64,
    /// Drive: judged only while the commanded speed is at least this, m/s.
    pub drive_min_speed: f64,
    /// Stall: the rim turns at less than this fraction of the command.
    pub stall_speed_ratio: f64,
    /// Stall: the current is at least this fraction of the stall current.
    pub stall_current_ratio: f64,
    /// Motor torque constant, N·m/A: the stall current is
    /// `max_drive_force × radius ÷ torque_constant`. 0.1 matches the
    /// simulator's modules.
    pub torque_constant: f64,
    /// Runaway: the least speed excess, m/s.
    pub runaway_min_mps: f64,
    /// Runaway: the least speed excess as a fraction of the command.
    pub runaway_ratio: f64,
    /// Stall and runaway persistence, s.
    pub drive_persist_s: f64,
    /// Time constant of the drive's speed response, s (the simulator's
    /// modules: 0.05 s); it follows within the module's acceleration limit.
    pub drive_tau_s: f64,
    /// Dropout: no fresh reading for this long, s.
    pub dropout_s: f64,
    /// Dropout: readings fresh again for this long end it, s. Unlike the
    /// other detections a dropout does not latch: the module is treated as
    /// dead while its readings are stale, and comes back when they resume.
    pub dropout_recover_s: f64,
    /// Non-finite readings for this long, s.
    pub nonfinite_s: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            steer_min_rate: 0.05,
            steer_min_error: 0.0,
            steer_ratio: 0.3,
            steer_persist_s: 0.1,
            steer_windows: 2,
            steer_min_travel: 0.02,
            steer_gap_s: 0.1,
            steer_tau_s: 0.03,
            drive_min_speed: 0.1,
            stall_speed_ratio: 0.3,
            stall_current_ratio: 0.6,
            torque_constant: 0.1,
            runaway_min_mps: 0.25,
            runaway_ratio: 0.5,
            drive_persist_s: 0.1,
            drive_tau_s: 0.05,
            dropout_s: 0.25,
            dropout_recover_s: 0.5,
            nonfinite_s: 0.04,
        }
    }
}

/// A condition's onset time while it holds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Persist {
    since: Option<f64>,
}

impl Persist {
    /// Updates with the condition at `now`; returns how long it has held.
    fn update(&mut self, now: f64, holds: bool) -> Option<f64> {
        if !holds {
            self.since = None;
            return None;
        }
        let since = *self.since.get_or_insert(now);
        Some(now - since)
    }
}

/// The steering window: commanded and measured travel since it opened.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SteerWindow {
    start: f64,
    sign: f64,
    commanded: f64,
    measured: f64,
}

/// What the detectors look at in one step.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// Wheel time, s.
    pub now: f64,
    /// The newest reading.
    pub sensors: &'a SensorReading,
    /// The output of the previous control step (the newest command: its
    /// holding flag and tracking error; what the motors made of all the
    /// commands is [`Detectors::commanded`]'s).
    pub applied: &'a ControlOutput,
    /// The flags already raised (a detector for a failed actuator rests).
    pub failures: FailureFlags,
}

/// The detectors of one module.
#[derive(Debug, Clone)]
pub struct Detectors {
    cfg: DetectorConfig,
    limits: WheelLimits,
    steer: Option<SteerWindow>,
    /// Consecutive failed steering windows, and when the first opened.
    steer_failed_windows: (u32, f64),
    stall: Persist,
    runaway: Persist,
    bad_angle: Persist,
    bad_speed: Persist,
    /// What healthy motors made of the commands sent.
    response: Response,
    /// The readings are stale (a dropout is in progress).
    stale: bool,
    /// When the readings last became fresh again after a dropout, s.
    recovered_at: Option<f64>,
    /// (seq, stamp, wheel time) of the newest reading that changed.
    fresh: Option<(u64, f64, f64)>,
    /// The newest fresh reading the steering was judged on: (wheel time,
    /// hardware stamp, angle).
    last_fresh: Option<(f64, f64, f64)>,
}

impl Detectors {
    /// Detectors for a module with `limits`.
    pub fn new(cfg: DetectorConfig, limits: WheelLimits) -> Self {
        Detectors {
            cfg,
            limits,
            steer: None,
            steer_failed_windows: (0, 0.0),
            stall: Persist::default(),
            runaway: Persist::default(),
            bad_angle: Persist::default(),
            bad_speed: Persist::default(),
            response: Response::default(),
            stale: false,
            recovered_at: None,
            fresh: None,
            last_fresh: None,
        }
    }

    /// Forgets all history (after a repair or a new coupling).
    pub fn reset(&mut self) {
        *self = Detectors::new(self.cfg, self.limits);
    }

    /// A dropout is in progress, or ended less than `dropout_recover_s`
    /// ago: treat the module as dead (both failed).
    pub fn dropped_out(&self, now: f64) -> bool {
        self.stale
            || self
                .recovered_at
                .is_some_and(|t| now - t < self.cfg.dropout_recover_s)
    }

    /// The stall current, A.
    pub fn stall_current(&self) -> f64 {
        self.limits.max_drive_force * self.limits.radius / self.cfg.torque_constant
    }

    /// A command sent to the motors at wheel time `now` s: every control
    /// step's, the ones a setpoint triggers between readings included.
    /// What the motors are expected to do follows each from its time.
    pub fn commanded(&mut self, now: f64, o: &ControlOutput) {
        let m = self.motors();
        self.response.command(now, o.steer_rate, o.drive_speed, &m);
    }

    fn motors(&self) -> Motors {
        Motors {
            steer_tau_s: self.cfg.steer_tau_s,
            drive_tau_s: self.cfg.drive_tau_s,
            max_accel: self.limits.max_accel,
        }
    }

    /// One step; appends what fired to `out`.
    pub fn step(&mut self, i: Inputs<'_>, out: &mut Vec<Detection>) {
        let s = i.sensors;
        let now = i.now;
        let m = self.motors();
        self.response.advance(now, &m);
        let (steer_ok, drive_ok) = (
            !i.failures.steer_failed && !self.limits.passive,
            !i.failures.drive_failed && !self.limits.passive,
        );
        // Dropout: the reading stopped changing. Judged from the first real
        // reading on (hardware not yet heard from reads sequence 0): a
        // simulator or driver still starting up is not a dropout.
        if s.seq == 0 && self.fresh.is_none() {
            return;
        }
        let fresh = self
            .fresh
            .is_none_or(|(seq, stamp, _)| s.seq != seq || s.stamp != stamp);
        if self.dropout_step(s, now, out) {
            return;
        }
        self.nonfinite_step(s, now, steer_ok, drive_ok, out);
        let live = !i.applied.holding;
        if !(s.steer_angle.is_finite() && s.wheel_speed.is_finite()) {
            self.steer = None;
            self.last_fresh = None;
            return;
        }
        if steer_ok && live {
            if fresh {
                let previous = self.last_fresh.replace((now, s.stamp, s.steer_angle));
                self.steer_step(&i, previous, out);
            }
        } else {
            self.last_fresh = None;
            self.steer = None;
            self.response.rest_steer();
        }
        // The healthy drive's speed follows every command, live or not.
        let model = *self.response.drive_speed.get_or_insert(s.wheel_speed);
        if drive_ok && live {
            self.drive_step(&i, model, out);
        } else {
            self.stall.since = None;
            self.runaway.since = None;
        }
    }

    /// Non-finite angle or speed readings, held past their persistence.
    fn nonfinite_step(
        &mut self,
        s: &SensorReading,
        now: f64,
        steer_ok: bool,
        drive_ok: bool,
        out: &mut Vec<Detection>,
    ) {
        let nonfinite = self.cfg.nonfinite_s;
        if let Some(p) = self.bad_angle.update(now, !s.steer_angle.is_finite())
            && p >= nonfinite
            && steer_ok
        {
            out.push(fire(
                now,
                FailureKind::Steer,
                Detector::SensorDropout,
                p,
                nonfinite,
                p,
            ));
        }
        if let Some(p) = self.bad_speed.update(now, !s.wheel_speed.is_finite())
            && p >= nonfinite
            && drive_ok
        {
            out.push(fire(
                now,
                FailureKind::Drive,
                Detector::SensorDropout,
                p,
                nonfinite,
                p,
            ));
        }
    }

    /// Tracks whether the reading still changes; `true` while it is stale
    /// (longer than the dropout time), when nothing else can be judged.
    fn dropout_step(&mut self, s: &SensorReading, now: f64, out: &mut Vec<Detection>) -> bool {
        let fresh = match self.fresh {
            Some((seq, stamp, _)) => s.seq != seq || s.stamp != stamp,
            None => true,
        };
        if fresh {
            self.fresh = Some((s.seq, s.stamp, now));
            if self.stale {
                self.stale = false;
                self.recovered_at = Some(now);
            }
        }
        let age = self.fresh.map_or(0.0, |(_, _, at)| now - at);
        if age <= self.cfg.dropout_s {
            return false;
        }
        if !self.stale {
            self.stale = true;
            self.recovered_at = None;
            let limit = self.cfg.dropout_s;
            out.push(fire(
                now,
                FailureKind::Both,
                Detector::SensorDropout,
                age,
                limit,
                age,
            ));
        }
        true
    }

    /// One steering judgement on a fresh reading; `previous` is the fresh
    /// reading before it (wheel time, stamp, angle).
    fn steer_step(
        &mut self,
        i: &Inputs<'_>,
        previous: Option<(f64, f64, f64)>,
        out: &mut Vec<Detection>,
    ) {
        let cfg = self.cfg;
        let (travel, commanded) = self.response.take_steer();
        let Some((t0, stamp0, a0)) = previous.filter(|(t0, _, a0)| i.now > *t0 && a0.is_finite())
        else {
            self.steer = None;
            self.response.rest_steer();
            return;
        };
        // Readings this far apart mean the loop ran blind (a starved or
        // stalled link to the motors): what it commanded meanwhile was
        // never seen acting, so the judgement starts afresh.
        let own = i.now - t0;
        if own > cfg.steer_gap_s {
            self.steer = None;
            self.steer_failed_windows = (0, 0.0);
            return;
        }
        // The travel a healthy motor made of the commands since the last
        // reading (each from when it was sent, its rate following
        // first-order, so a reversal or a step is expected to lag, not
        // blamed for it), at the pace of the hardware's own clock: a motor
        // that reports late moved in its own time, not in ours, and never
        // longer than our own interval.
        let dt = (i.sensors.stamp - stamp0).clamp(0.0, own);
        if dt == 0.0 {
            return;
        }
        let expected = travel * (dt / own);
        let judged = (commanded / own).abs() >= cfg.steer_min_rate
            && i.applied.steer_error.abs() >= cfg.steer_min_error;
        let sign = expected.signum();
        if !judged || expected == 0.0 {
            self.steer = None;
            return;
        }
        let w = match self.steer {
            Some(w) if w.sign == sign => self.steer.insert(w),
            _ => self.steer.insert(SteerWindow {
                start: t0,
                sign,
                commanded: 0.0,
                measured: 0.0,
            }),
        };
        w.commanded += expected.abs();
        w.measured += wrap_angle(i.sensors.steer_angle - a0) * sign;
        let elapsed = i.now - w.start;
        if elapsed >= cfg.steer_persist_s && w.commanded >= cfg.steer_min_travel {
            let ratio = w.measured / w.commanded;
            if ratio < cfg.steer_ratio {
                let (n, since) = self.steer_failed_windows;
                let since = if n == 0 { w.start } else { since };
                self.steer_failed_windows = (n + 1, since);
                if n + 1 >= cfg.steer_windows {
                    out.push(Detection {
                        kind: FailureKind::Steer,
                        t_s: i.now,
                        evidence: Evidence {
                            detector: Detector::SteerTracking,
                            value: ratio,
                            threshold: cfg.steer_ratio,
                            persisted_s: i.now - since,
                        },
                    });
                    self.steer_failed_windows = (0, 0.0);
                }
            } else {
                self.steer_failed_windows = (0, 0.0);
            }
            // Judged: the next stretch is judged afresh.
            self.steer = None;
        }
    }

    fn drive_step(&mut self, i: &Inputs<'_>, model: f64, out: &mut Vec<Detection>) {
        let cfg = self.cfg;
        let u = i.applied.drive_speed;
        let v = i.sensors.wheel_speed;
        let commanded = u.abs() >= cfg.drive_min_speed;
        let stall_current = self.stall_current();
        let stalled = commanded
            && v * u.signum() < cfg.stall_speed_ratio * u.abs()
            && i.sensors.current.abs() >= cfg.stall_current_ratio * stall_current;
        if let Some(p) = self.stall.update(i.now, stalled)
            && p >= cfg.drive_persist_s
        {
            out.push(Detection {
                kind: FailureKind::Drive,
                t_s: i.now,
                evidence: Evidence {
                    detector: Detector::DriveStall,
                    value: i.sensors.current.abs(),
                    threshold: cfg.stall_current_ratio * stall_current,
                    persisted_s: p,
                },
            });
            self.stall.since = None;
        }
        // Against what a healthy drive would do now, not the bare command:
        // a stop takes the rim speed over accel·time to reach.
        let excess_limit = cfg.runaway_min_mps.max(cfg.runaway_ratio * model.abs());
        let error = v - model;
        let wrong_way =
            model.abs() >= cfg.drive_min_speed && v * model.signum() < -cfg.runaway_min_mps;
        let too_fast = v.abs() > model.abs() && error.abs() > excess_limit;
        if let Some(p) = self.runaway.update(i.now, wrong_way || too_fast)
            && p >= cfg.drive_persist_s
        {
            out.push(Detection {
                kind: FailureKind::Drive,
                t_s: i.now,
                evidence: Evidence {
                    detector: Detector::DriveRunaway,
                    value: error.abs(),
                    threshold: excess_limit,
                    persisted_s: p,
                },
            });
            self.runaway.since = None;
        }
    }
}

/// A detection at `now` s with its evidence.
fn fire(
    now: f64,
    kind: FailureKind,
    detector: Detector,
    value: f64,
    threshold: f64,
    persisted_s: f64,
) -> Detection {
    Detection {
        kind,
        t_s: now,
        evidence: Evidence {
            detector,
            value,
            threshold,
            persisted_s,
        },
    }
}

#[cfg(test)]
mod tests;
