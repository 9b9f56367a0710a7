//! Inverse kinematics (paper eq. 1): body twist → per-wheel heading and
//! signed rim speed.
//!
//! For wheel i at body point r_i, `v_i = v + ω × r_i` with the twist taken
//! about the body origin (move a twist given at another centre with
//! [`crate::geom::twist_at_origin`]). Beyond the bare equation the solver:
//! - flips a wheel 180° and reverses its speed when that shortens the
//!   steering move, within the wheel's steering limits when it has them;
//! - holds a wheel's last heading when its speed is about zero (a zero
//!   command, or the ICR on that wheel) instead of snapping it to 0;
//! - desaturates proportionally: every wheel is scaled by one factor
//!   against each wheel's own speed limit, so the ICR never moves;
//! - scales each speed by cos(steering error) while a wheel is still
//!   turning, when measured headings are given.
//!
//! Wheels that cannot steer (failed steering) keep their stuck heading and
//! drive the component of their velocity along it; wheels that cannot drive
//! (failed drive, passive casters) get speed 0, and a steerable one is
//! pointed along its velocity, which drags least (paper Fig. 10).

use std::f64::consts::PI;

use newheel_schemas::Twist2;

use crate::geom::wrap_angle;
use crate::model::{RobotModel, Wheel};

/// A wheel speed at or below this, m/s, counts as zero: the heading is
/// held (WPILib uses the same 1e-6).
pub const ZERO_SPEED: f64 = 1e-6;

/// What a wheel can do, flattened for the hot loop.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    /// Steering and drive work.
    Steered,
    /// Steering stuck at the given body-frame heading; drive may work.
    Stuck { heading: f64, drives: bool },
    /// Steering works, drive locked: point it along its velocity.
    SteeredDragged,
    /// Passive caster: reported along its velocity, no command.
    Caster,
}

#[derive(Debug, Clone, Copy)]
struct Geo {
    x: f64,
    y: f64,
    yaw: f64,
    max_speed: f64,
    limits: Option<[f64; 2]>,
    kind: Kind,
}

/// One wheel's command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelTarget {
    /// Target heading in the body frame, wrapped to (−π, π], rad.
    pub heading: f64,
    /// Target steering angle relative to the mount yaw, rad. For wheels
    /// with steering limits it is the unwrapped angle within them.
    pub steer_angle: f64,
    /// Signed rim speed, m/s (after desaturation and cosine scaling).
    pub speed: f64,
    /// The wheel was flipped 180° with its speed reversed.
    pub flipped: bool,
    /// The speed was about zero and the last heading was held.
    pub held: bool,
    /// The steering limits forced a heading that cannot carry the wanted
    /// velocity; `speed` is the component along the heading.
    pub steer_limited: bool,
    /// Velocity the twist asks of this wheel that it cannot produce
    /// (sideways on a stuck wheel), m/s.
    pub lateral_error: f64,
    /// cos(measured − target heading) of a steered wheel (1 without a
    /// measurement).
    pub cosine: f64,
}

/// The solver's output for one tick.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IkOutput {
    /// One target per wheel, in model order.
    pub wheels: Vec<WheelTarget>,
    /// The factor applied by desaturation, in (0, 1].
    pub scale: f64,
    /// The twist the wheels realise (the input times `scale`, and times
    /// `alignment` with robot-wide cosine scaling), about the body origin.
    pub twist: Twist2,
    /// The smallest cosine factor over the steered wheels, in [0, 1]: how
    /// aligned the robot's wheels are with what they are asked to do.
    pub alignment: f64,
}

/// Steering error beyond which [`CosineScaling::AlignFirst`] holds the
/// drive, rad (about 29°).
pub const ALIGN_GATE_RAD: f64 = 0.5;
/// Steering error within which [`CosineScaling::AlignFirst`] allows full
/// speed, rad (about 6°). Between the two the speed ramps linearly in the
/// cosine of the worst wheel's error.
pub const ALIGN_FULL_RAD: f64 = 0.1;

/// How the speeds are scaled while wheels are still turning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CosineScaling {
    /// Each wheel by the cosine of its own steering error (WPILib's
    /// `cosineScale`). Wheels then disagree during transients, which moves
    /// the ICR and makes them fight.
    PerWheel,
    /// Every wheel by the smallest factor (the worst-aligned wheel's,
    /// never negative): the robot slows as one and the ICR stays put, like
    /// proportional desaturation.
    RobotWide,
    /// Robot-wide, and the robot waits for its wheels: no drive at all while
    /// any steered wheel is more than [`ALIGN_GATE_RAD`] off its target,
    /// then a linear ramp in the cosine up to full speed within
    /// [`ALIGN_FULL_RAD`].
    /// Misaligned wheels that drive push against each other and against any
    /// dragged wheel; waiting costs a fraction of a second and saves the
    /// friction budget. The default.
    #[default]
    AlignFirst,
    /// No scaling.
    Off,
}

/// Inverse kinematics for one robot model, with the per-wheel memory that
/// heading hold and flip decisions need.
#[derive(Debug, Clone)]
pub struct InverseKinematics {
    geo: Vec<Geo>,
    cosine: CosineScaling,
    /// Last commanded steering angle per wheel (relative to mount yaw).
    last_angle: Vec<f64>,
}

fn kind_of(w: &Wheel) -> Kind {
    if w.limits.passive {
        Kind::Caster
    } else if w.failures.steer_failed {
        Kind::Stuck {
            heading: w.stuck_heading(),
            drives: !w.failures.drive_failed,
        }
    } else if w.failures.drive_failed {
        Kind::SteeredDragged
    } else {
        Kind::Steered
    }
}

/// Picks the steering angle for a wanted wheel direction `raw` (body
/// frame), considering the 180° flip, closest to `last` (relative to the
/// mount), within `limits`. Returns (angle, flipped, limited).
fn choose_angle(
    raw: f64,
    yaw: f64,
    last: f64,
    limits: Option<[f64; 2]>,
    may_flip: bool,
) -> (f64, bool, bool) {
    let a0 = wrap_angle(raw - yaw);
    let a1 = wrap_angle(raw + PI - yaw);
    match limits {
        None => {
            let d0 = wrap_angle(a0 - last).abs();
            let d1 = wrap_angle(a1 - last).abs();
            if may_flip && d1 < d0 - 1e-12 {
                (a1, true, false)
            } else {
                (a0, false, false)
            }
        }
        Some([lo, hi]) => {
            // Every representative a + 2πk inside [lo, hi], for both the
            // direct and the flipped direction; the closest to `last` wins.
            let mut best: Option<(f64, bool, f64)> = None;
            let candidates: &[(f64, bool)] = if may_flip {
                &[(a0, false), (a1, true)]
            } else {
                &[(a0, false)]
            };
            for &(a, flip) in candidates {
                let k_lo = ((lo - a) / (2.0 * PI)).ceil() as i64;
                let k_hi = ((hi - a) / (2.0 * PI)).floor() as i64;
                for k in k_lo..=k_hi.min(k_lo + 4) {
                    let cand = a + 2.0 * PI * k as f64;
                    let cost = (cand - last).abs();
                    if best.is_none_or(|(_, _, c)| cost < c - 1e-12) {
                        best = Some((cand, flip, cost));
                    }
                }
            }
            match best {
                Some((a, flip, _)) => (a, flip, false),
                None => {
                    // Nothing reachable: go to the nearer limit.
                    let clamp = |a: f64| {
                        let d_lo = wrap_angle(a - lo).abs();
                        let d_hi = wrap_angle(a - hi).abs();
                        if d_lo < d_hi { lo } else { hi }
                    };
                    (clamp(a0), false, true)
                }
            }
        }
    }
}

impl InverseKinematics {
    /// A solver for `model`, with every wheel starting at steering angle 0.
    pub fn new(model: &RobotModel) -> Self {
        let geo: Vec<Geo> = model
            .wheels()
            .iter()
            .map(|w| Geo {
                x: w.mount.x,
                y: w.mount.y,
                yaw: w.mount.yaw,
                max_speed: w.limits.max_speed,
                limits: w.limits.steer_limits,
                kind: kind_of(w),
            })
            .collect();
        let last_angle = model
            .wheels()
            .iter()
            .map(|w| {
                if w.failures.steer_failed {
                    w.failures.steer_angle
                } else {
                    0.0
                }
            })
            .collect();
        InverseKinematics {
            geo,
            cosine: CosineScaling::default(),
            last_angle,
        }
    }

    /// Chooses how speeds are scaled while wheels still turn.
    pub fn set_cosine_scaling(&mut self, mode: CosineScaling) {
        self.cosine = mode;
    }

    /// Number of wheels.
    pub fn len(&self) -> usize {
        self.geo.len()
    }

    /// True if there are no wheels (never, for a checked model).
    pub fn is_empty(&self) -> bool {
        self.geo.is_empty()
    }

    /// Seeds the remembered steering angles (relative to mount yaw), e.g.
    /// from measured headings after a reconfiguration, so that the first
    /// command after it does not swing every wheel.
    pub fn set_last_angles(&mut self, angles: impl IntoIterator<Item = f64>) {
        for (slot, a) in self.last_angle.iter_mut().zip(angles) {
            if a.is_finite() {
                *slot = a;
            }
        }
    }

    /// Seeds the remembered steering from measured body-frame headings.
    pub fn set_last_headings(&mut self, headings: &[f64]) {
        let angles: Vec<f64> = self
            .geo
            .iter()
            .zip(headings)
            .map(|(g, h)| wrap_angle(h - g.yaw))
            .collect();
        self.set_last_angles(angles);
    }

    /// Solves one tick into `out` (reusing its allocation).
    ///
    /// `twist` is about the body origin. `measured` holds the unit vectors
    /// (cos, sin) of the measured body-frame headings for cosine scaling, one
    /// per wheel (NaN for none), or is `None` for the steady-state command.
    /// [`crate::kinematics::FkOutput::dirs`] is exactly that.
    pub fn solve_into(
        &mut self,
        twist: Twist2,
        measured: Option<&[(f64, f64)]>,
        out: &mut IkOutput,
    ) {
        let n = self.geo.len();
        out.wheels.clear();
        out.wheels.resize(n, WheelTarget::default());
        let mut worst = 0.0f64;
        for (i, g) in self.geo.iter().enumerate() {
            let t = &mut out.wheels[i];
            raw_target(g, self.last_angle[i], twist, t);
            worst = worst.max(t.speed.abs() / g.max_speed);
        }
        let scale = if worst > 1.0 { 1.0 / worst } else { 1.0 };
        out.scale = scale;
        out.twist = Twist2 {
            vx: twist.vx * scale,
            vy: twist.vy * scale,
            wz: twist.wz * scale,
        };
        let common = self.cosine_factors(twist, measured, out);
        self.apply_cosine(common, out);
    }

    /// Scales every target by the speed-limit factor `out.scale` and fills
    /// each steered wheel's cosine factor cos(measured − target); returns
    /// the robot-wide factor (the smallest, gated for `AlignFirst`).
    fn cosine_factors(
        &self,
        twist: Twist2,
        measured: Option<&[(f64, f64)]>,
        out: &mut IkOutput,
    ) -> f64 {
        let scale = out.scale;
        let mut common = 1.0f64;
        for (i, t) in out.wheels.iter_mut().enumerate() {
            t.speed *= scale;
            t.lateral_error *= scale;
            t.cosine = 1.0;
            if let Some(&(mc, ms)) = measured.and_then(|m| m.get(i))
                && mc.is_finite()
                && matches!(self.geo[i].kind, Kind::Steered)
                && t.speed != 0.0
            {
                // Without another transcendental when the target is along
                // the wanted velocity.
                let (hs, hc) = if t.steer_limited {
                    t.heading.sin_cos()
                } else {
                    let (vx, vy, v) = contact_velocity(&self.geo[i], twist);
                    let sign = if t.flipped { -1.0 } else { 1.0 };
                    (sign * vy / v, sign * vx / v)
                };
                t.cosine = mc * hc + ms * hs;
                common = common.min(t.cosine.max(0.0));
            }
        }
        if matches!(self.cosine, CosineScaling::AlignFirst) {
            let (gate, full) = (ALIGN_GATE_RAD.cos(), ALIGN_FULL_RAD.cos());
            common = ((common - gate) / (full - gate)).clamp(0.0, 1.0);
        }
        common
    }

    /// Applies the cosine policy to the wheel speeds (and, robot-wide, to
    /// the twist) and remembers each steerable wheel's angle for the next
    /// tick's continuity.
    fn apply_cosine(&mut self, common: f64, out: &mut IkOutput) {
        let robot_wide = matches!(
            self.cosine,
            CosineScaling::RobotWide | CosineScaling::AlignFirst
        );
        if robot_wide {
            out.twist = Twist2 {
                vx: out.twist.vx * common,
                vy: out.twist.vy * common,
                wz: out.twist.wz * common,
            };
        }
        out.alignment = common;
        for (i, t) in out.wheels.iter_mut().enumerate() {
            t.speed *= match self.cosine {
                CosineScaling::PerWheel => t.cosine,
                CosineScaling::RobotWide | CosineScaling::AlignFirst => common,
                CosineScaling::Off => 1.0,
            };
            if !matches!(self.geo[i].kind, Kind::Stuck { .. }) {
                self.last_angle[i] = t.steer_angle;
            }
        }
    }

    /// Solves one tick into a new output; `measured` are measured
    /// body-frame headings, rad, for cosine scaling.
    pub fn solve(&mut self, twist: Twist2, measured: Option<&[f64]>) -> IkOutput {
        let dirs: Option<Vec<(f64, f64)>> = measured.map(|m| {
            m.iter()
                .map(|h| {
                    let (s, c) = h.sin_cos();
                    (c, s)
                })
                .collect()
        });
        let mut out = IkOutput::default();
        self.solve_into(twist, dirs.as_deref(), &mut out);
        out
    }
}

/// Velocity of a wheel's contact point for a body twist: (vx, vy, |v|), m/s.
fn contact_velocity(g: &Geo, twist: Twist2) -> (f64, f64, f64) {
    let vx = twist.vx - twist.wz * g.y;
    let vy = twist.vy + twist.wz * g.x;
    (vx, vy, (vx * vx + vy * vy).sqrt())
}

/// One wheel's target before speed limiting and cosine scaling; `last` is
/// its previous steer angle, rad.
fn raw_target(g: &Geo, last: f64, twist: Twist2, t: &mut WheelTarget) {
    let (vx, vy, v) = contact_velocity(g, twist);
    match g.kind {
        Kind::Stuck { heading, drives } => {
            let (s, c) = heading.sin_cos();
            t.heading = heading;
            t.steer_angle = last;
            t.speed = if drives { vx * c + vy * s } else { 0.0 };
            t.lateral_error = (-vx * s + vy * c).abs();
            t.held = v <= ZERO_SPEED;
        }
        Kind::Steered | Kind::SteeredDragged | Kind::Caster => {
            if v <= ZERO_SPEED {
                t.steer_angle = last;
                t.heading = wrap_angle(g.yaw + last);
                t.speed = 0.0;
                t.held = true;
                return;
            }
            let may_flip = !matches!(g.kind, Kind::Caster);
            let (a, flipped, limited) = choose_angle(vy.atan2(vx), g.yaw, last, g.limits, may_flip);
            let heading = wrap_angle(g.yaw + a);
            let along = if limited {
                let (s, c) = heading.sin_cos();
                vx * c + vy * s
            } else if flipped {
                -v
            } else {
                v
            };
            t.steer_angle = a;
            t.heading = heading;
            t.flipped = flipped;
            t.steer_limited = limited;
            t.speed = if matches!(g.kind, Kind::Steered) {
                along
            } else {
                0.0
            };
            if limited {
                let (s, c) = heading.sin_cos();
                t.lateral_error = (-vx * s + vy * c).abs();
            }
        }
    }
}

#[cfg(test)]
mod tests;
