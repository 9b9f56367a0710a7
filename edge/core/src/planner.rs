//! Reactive go-to-pose planner (paper section IV-C), feasible in every
//! motion mode.
//!
//! Each tick it looks at the pose and the goal and returns a body twist
//! that the current mode allows; nothing is planned ahead, so a mode change
//! mid-run (a failure) just changes the next twist. The strategies:
//! - **omni** (3 DOF): head straight for the goal and turn towards the goal
//!   heading while driving;
//! - **line modes** (Ackermann, tricycle, diff, dead-drag; ICR on an axle
//!   line): steer the axle's pivot point like a unicycle, turning in place
//!   about it when the heading error is large and following arcs when it is
//!   small, driving backwards when that is shorter, then turn in place to the
//!   goal heading. The pivot's goal is where it sits when the body is at the
//!   goal, so the last turn about it lands the body exactly;
//! - **steered-drag** (3 DOF with a dragged wheel): turn about the
//!   least-force centre until the least-force travel direction points at the
//!   goal, translate, then turn about that centre to the goal heading;
//! - **1 DOF** modes: the omni twist projected onto the feasible set.
//!
//! Speeds follow `min(v_max, k·d, √(2·a·d))` so the robot can always stop
//! in time, and the twist's change per tick is limited by one common factor
//! so that a blend of feasible twists stays feasible.

use nalgebra::Vector2;
use newheel_schemas::{MotionMode, Pose2, Twist2};

use crate::geom::{body_to_world, rotate, twist_at_origin, unit, wrap_angle};
use crate::modes::{Feasible, closest_on_axle};
use crate::strategy::ModeSolution;

/// Planner tuning. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerConfig {
    /// Largest translational speed of the tracked point, m/s.
    pub max_speed: f64,
    /// Largest yaw rate, rad/s.
    pub max_yaw_rate: f64,
    /// Largest translational acceleration, m/s².
    pub max_accel: f64,
    /// Largest yaw acceleration, rad/s².
    pub max_yaw_accel: f64,
    /// Goal position tolerance, m.
    pub position_tolerance: f64,
    /// Goal heading tolerance, rad.
    pub heading_tolerance: f64,
    /// Heading error above which constrained modes turn in place first, rad.
    pub align_tolerance: f64,
    /// Position gain, 1/s.
    pub position_gain: f64,
    /// Heading gain, 1/s.
    pub heading_gain: f64,
}

impl PlannerConfig {
    /// This tuning for turning about a point `reach` m from the farthest
    /// wheel: the yaw rate and yaw acceleration are capped so that wheel
    /// moves no faster than `max_speed` and speeds up no harder than
    /// `max_accel`. A `reach` of zero (or less) changes nothing.
    pub fn capped_by_reach(self, reach: f64) -> Self {
        let mut c = self;
        if reach.is_finite() && reach > 1e-6 {
            c.max_yaw_rate = c.max_yaw_rate.min(c.max_speed / reach);
            c.max_yaw_accel = c.max_yaw_accel.min(c.max_accel / reach);
        }
        c
    }
}

impl Default for PlannerConfig {
    /// 0.5 m/s, 0.8 rad/s, 0.5 m/s², 1.5 rad/s², 2 cm, 0.02 rad, align at
    /// 0.35 rad, gains 1.2 and 1.5 1/s.
    fn default() -> Self {
        PlannerConfig {
            max_speed: 0.5,
            max_yaw_rate: 0.8,
            max_accel: 0.5,
            max_yaw_accel: 1.5,
            position_tolerance: 0.02,
            heading_tolerance: 0.02,
            align_tolerance: 0.35,
            position_gain: 1.2,
            heading_gain: 1.5,
        }
    }
}

/// What the planner is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// No goal.
    #[default]
    Idle,
    /// Turning in place to face the way to go.
    Align,
    /// Driving towards the goal position.
    Drive,
    /// At the goal position, turning to the goal heading.
    FinalTurn,
    /// Within tolerance of the goal.
    Reached,
    /// The mode allows no motion towards the goal.
    Unreachable,
}

/// One planner tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanStep {
    /// The body twist to command, about the origin, body frame.
    pub twist: Twist2,
    /// The phase.
    pub phase: Phase,
    /// Distance of the body origin from the goal, m.
    pub distance: f64,
    /// Heading error to the goal, rad.
    pub heading_error: f64,
}

impl PlanStep {
    /// The goal is reached.
    pub fn reached(&self) -> bool {
        self.phase == Phase::Reached
    }
}

/// The reactive planner. Keeps only the last twist (for acceleration
/// limits) and the phase (for hysteresis).
#[derive(Debug, Clone, Default)]
pub struct Planner {
    cfg: PlannerConfig,
    last: Twist2,
    phase: Phase,
}

/// The final turn about body point `p` (within tolerance of its goal):
/// turn to the goal heading, or once that is done and the origin is still
/// not home (else the goal would be reached), translate the rest of the
/// way where the mode allows (`omni`). Turning about `p` again would only
/// nudge the heading, and the point tracked within twice the tolerance
/// can leave the origin outside it for good (the steered-drag robot crept
/// near its goal for 30 s, issue 17).
fn final_turn(
    cfg: &PlannerConfig,
    pose: Pose2,
    goal: Pose2,
    p: Vector2<f64>,
    omni: bool,
) -> Twist2 {
    let heading_error = wrap_angle(goal.theta - pose.theta);
    if omni && heading_error.abs() <= cfg.heading_tolerance {
        let eo = Vector2::new(goal.x - pose.x, goal.y - pose.y);
        let dn = eo.norm().max(1e-12);
        let v = rotate(eo / dn * profile(cfg, dn), -pose.theta);
        return Twist2 {
            vx: v.x,
            vy: v.y,
            wz: 0.0,
        };
    }
    twist_at_origin(
        Twist2 {
            vx: 0.0,
            vy: 0.0,
            wz: yaw_profile(cfg, heading_error),
        },
        p,
    )
}

fn profile(cfg: &PlannerConfig, d: f64) -> f64 {
    cfg.max_speed
        .min(cfg.position_gain * d)
        .min((2.0 * cfg.max_accel * d).sqrt())
}

fn yaw_profile(cfg: &PlannerConfig, e: f64) -> f64 {
    let m = cfg
        .max_yaw_rate
        .min(cfg.heading_gain * e.abs())
        .min((2.0 * cfg.max_yaw_accel * e.abs()).sqrt());
    m.copysign(e)
}

impl Planner {
    /// A planner with `cfg`.
    pub fn new(cfg: PlannerConfig) -> Self {
        Planner {
            cfg,
            last: Twist2::ZERO,
            phase: Phase::Idle,
        }
    }

    /// The tuning.
    pub fn config(&self) -> &PlannerConfig {
        &self.cfg
    }

    /// Forgets the motion history (after a stop, or a new goal).
    pub fn reset(&mut self) {
        self.last = Twist2::ZERO;
        self.phase = Phase::Idle;
    }

    /// Tells the planner what twist the robot actually ended up commanding
    /// (after desaturation), so acceleration limits start from there.
    pub fn set_last(&mut self, twist: Twist2) {
        if twist.is_finite() {
            self.last = twist;
        }
    }

    /// One tick: the twist that moves from `pose` towards `goal` in `sol`'s
    /// mode, `dt` s after the previous tick.
    pub fn step(&mut self, pose: Pose2, goal: Pose2, sol: &ModeSolution, dt: f64) -> PlanStep {
        let cfg = self.cfg;
        let distance = (Vector2::new(goal.x - pose.x, goal.y - pose.y)).norm();
        let heading_error = wrap_angle(goal.theta - pose.theta);
        if distance <= cfg.position_tolerance && heading_error.abs() <= cfg.heading_tolerance {
            self.phase = Phase::Reached;
            self.last = Twist2::ZERO;
            return PlanStep {
                twist: Twist2::ZERO,
                phase: Phase::Reached,
                distance,
                heading_error,
            };
        }
        // Turning about a point far from some wheels: cap the yaw rate and
        // yaw acceleration so the farthest wheel goes no faster, and speeds
        // up no harder, than the planner allows for translation.
        let reach = match (sol.feasible.shape(), &sol.drag) {
            (Feasible::Line { .. }, _) => sol.centre_reach,
            (Feasible::Omni, Some(plan)) => plan.rotation_reach,
            _ => 0.0,
        };
        let cfg = cfg.capped_by_reach(reach);
        let (target, phase) = match (sol.mode, sol.feasible.shape()) {
            (MotionMode::Immobile, _) => (Twist2::ZERO, Phase::Unreachable),
            (_, Feasible::Line { point, heading }) => {
                let pivot = closest_on_axle(point, heading, sol.centre);
                self.about_point(&cfg, pose, goal, pivot, heading, false)
            }
            (_, Feasible::Omni) => match &sol.drag {
                Some(plan) => self.about_point(
                    &cfg,
                    pose,
                    goal,
                    plan.rotation_centre,
                    plan.travel_heading,
                    true,
                ),
                None => (self.omni(pose, goal), Phase::Drive),
            },
            _ => {
                let t = sol.feasible.project(self.omni(pose, goal));
                let moving = t.vx.abs() + t.vy.abs() + t.wz.abs() > 1e-9;
                (
                    t,
                    if moving {
                        Phase::Drive
                    } else {
                        Phase::Unreachable
                    },
                )
            }
        };
        self.phase = phase;
        let twist = self.limit(&cfg, target, dt);
        PlanStep {
            twist,
            phase,
            distance,
            heading_error,
        }
    }

    fn omni(&self, pose: Pose2, goal: Pose2) -> Twist2 {
        let cfg = &self.cfg;
        let e = Vector2::new(goal.x - pose.x, goal.y - pose.y);
        let d = e.norm();
        let v_world = if d > 1e-12 {
            e / d * profile(cfg, d)
        } else {
            Vector2::zeros()
        };
        let v = rotate(v_world, -pose.theta);
        // Turn while driving, spread over the rest of the drive (paper Fig.
        // 7) rather than at full rate at the start: the wheels then steer
        // slowly and stay aligned, which keeps them from fighting.
        let eth = wrap_angle(goal.theta - pose.theta);
        let remaining = d / cfg.max_speed;
        let fast = yaw_profile(cfg, eth);
        let wz = if remaining > 1.0 {
            let spread = eth / remaining;
            if spread.abs() < fast.abs() {
                spread
            } else {
                fast
            }
        } else {
            fast
        };
        Twist2 {
            vx: v.x,
            vy: v.y,
            wz,
        }
    }

    /// Tracks body point `p` (the pivot or the least-force centre) with
    /// preferred body travel direction `front`. `omni` allows sideways
    /// corrections while driving (3 DOF); otherwise `p` moves along `front`
    /// only.
    fn about_point(
        &self,
        cfg: &PlannerConfig,
        pose: Pose2,
        goal: Pose2,
        p: Vector2<f64>,
        front: f64,
        omni: bool,
    ) -> (Twist2, Phase) {
        let pw = body_to_world(pose, p);
        let pg = body_to_world(goal, p);
        let e = pg - pw;
        let d = e.norm();
        let settled = matches!(self.phase, Phase::FinalTurn);
        let near = d <= cfg.position_tolerance || (settled && d <= 2.0 * cfg.position_tolerance);
        if near {
            return (final_turn(cfg, pose, goal, p, omni), Phase::FinalTurn);
        }
        // Heading error between the travel direction and the way to go,
        // taking the reverse direction when it is nearer.
        let phi = e.y.atan2(e.x);
        let mut alpha = wrap_angle(phi - (pose.theta + front));
        let mut dir = 1.0;
        if alpha.abs() > std::f64::consts::FRAC_PI_2 {
            alpha = wrap_angle(alpha - std::f64::consts::PI);
            dir = -1.0;
        }
        let aligning = matches!(self.phase, Phase::Align);
        let must_align = alpha.abs() > cfg.align_tolerance
            || (aligning && alpha.abs() > cfg.align_tolerance / 4.0);
        if must_align {
            let w = yaw_profile(cfg, alpha);
            return (
                twist_at_origin(
                    Twist2 {
                        vx: 0.0,
                        vy: 0.0,
                        wz: w,
                    },
                    p,
                ),
                Phase::Align,
            );
        }
        let speed = profile(cfg, d);
        let (vp, w) = if omni {
            // Translate the point straight at its goal; hold the heading
            // that keeps the travel direction on the goal line.
            (rotate(e / d * speed, -pose.theta), yaw_profile(cfg, alpha))
        } else {
            let u = dir * speed * alpha.cos();
            let w = (2.0 * cfg.heading_gain * alpha).clamp(-cfg.max_yaw_rate, cfg.max_yaw_rate);
            (unit(front) * u, w)
        };
        (
            twist_at_origin(
                Twist2 {
                    vx: vp.x,
                    vy: vp.y,
                    wz: w,
                },
                p,
            ),
            Phase::Drive,
        )
    }

    /// Limits the change from the last twist with one common factor.
    fn limit(&mut self, cfg: &PlannerConfig, target: Twist2, dt: f64) -> Twist2 {
        let t = rate_limit(self.last, target, cfg.max_accel, cfg.max_yaw_accel, dt);
        self.last = t;
        t
    }
}

/// Moves from twist `last` towards `target` by at most `max_accel` m/s² ×
/// `dt` in translation and `max_yaw_accel` rad/s² × `dt` in yaw, scaling
/// the whole change by one factor so that a blend of two feasible twists
/// stays feasible (the feasible set is a linear space).
pub fn rate_limit(
    last: Twist2,
    target: Twist2,
    max_accel: f64,
    max_yaw_accel: f64,
    dt: f64,
) -> Twist2 {
    let (dvx, dvy, dw) = (
        target.vx - last.vx,
        target.vy - last.vy,
        target.wz - last.wz,
    );
    let dv = dvx.hypot(dvy);
    let mut s: f64 = 1.0;
    if dt > 0.0 {
        if dv > max_accel * dt {
            s = s.min(max_accel * dt / dv);
        }
        if dw.abs() > max_yaw_accel * dt {
            s = s.min(max_yaw_accel * dt / dw.abs());
        }
    }
    Twist2 {
        vx: last.vx + s * dvx,
        vy: last.vy + s * dvy,
        wz: last.wz + s * dw,
    }
}

/// Scales `twist` (about the origin) by one factor so that body point
/// `point` moves at most `max_speed` m/s and the yaw rate is at most
/// `max_yaw_rate` rad/s. One factor keeps the centre of rotation, so a
/// feasible twist stays feasible. The body's speed limit, applied after
/// mode projection in every mode.
pub fn limit_speed(
    twist: Twist2,
    point: nalgebra::Vector2<f64>,
    max_speed: f64,
    max_yaw_rate: f64,
) -> Twist2 {
    let v = crate::geom::point_velocity(twist, point).norm();
    let mut s: f64 = 1.0;
    if v > max_speed {
        s = s.min(max_speed / v);
    }
    if twist.wz.abs() > max_yaw_rate {
        s = s.min(max_yaw_rate / twist.wz.abs());
    }
    if !(s.is_finite() && s >= 0.0) {
        return Twist2::ZERO;
    }
    Twist2 {
        vx: twist.vx * s,
        vy: twist.vy * s,
        wz: twist.wz * s,
    }
}

#[cfg(test)]
mod tests;
