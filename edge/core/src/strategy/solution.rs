//! Mode solving: the decision tree of [`super`] turned into a
//! [`ModeSolution`], computed once per configuration.

use nalgebra::Vector2;
use newheel_schemas::{ModeRequest, MotionMode, Sig, Twist2, Vec2, WheelId};

use super::drag::{DragProblem, TerrainParams};
use super::eject::{EjectReason, recommend_ejections};
use super::front::{front_frame_command, front_reach};
use super::loads::level_loads;
use super::robust::{CentreChoice, ICR_ERROR_M, away_centre};
use crate::geom::{twist_at_origin, unit, v2, wrap_angle};
use crate::model::{RobotModel, Wheel};
use crate::modes::{Feasible, FeasibleSet, LineConstraint, closest_on_axle};

/// How a configuration drags its failed wheels.
#[derive(Debug, Clone, PartialEq)]
pub struct DragPlan {
    /// Model indices of the dragged wheels.
    pub dragged: Vec<usize>,
    /// Body-frame travel direction with the least peak wheel force, rad
    /// (its opposite is as good).
    pub travel_heading: f64,
    /// Body-frame centre of rotation, m: the robust one (`robust.centre`),
    /// whose peak wheel force stays least under an ICR error of up to
    /// `icr_error_m`.
    pub rotation_centre: Vector2<f64>,
    /// Peak functional-wheel force translating along `travel_heading`, N.
    pub peak_force_translate: f64,
    /// Peak functional-wheel force rotating exactly about
    /// `rotation_centre`, N (`robust.peak_n`).
    pub peak_force_rotate: f64,
    /// Distance of the farthest wheel from `rotation_centre`, m: it bounds
    /// the yaw rate so that no wheel outruns its speed limit.
    pub rotation_reach: f64,
    /// Peak force of the naive strategy (translate along body x, rotate
    /// about the wheel centroid), N, for comparison.
    pub naive_peak_force: f64,
    /// The smallest functional-wheel force capacity, N.
    pub capacity: f64,
    /// The centre with the least worst-case peak force over the ICR error
    /// disc (the one used: `rotation_centre`), with its nominal and
    /// worst-case peaks, m and N.
    pub robust: CentreChoice,
    /// The centre with the least nominal peak force (on a dead wheel, the
    /// wheel itself: a knife edge), with its nominal and worst-case peaks,
    /// m and N.
    pub knife_edge: CentreChoice,
    /// The paper's "away from the failed wheel" centre (the functional
    /// wheels' centroid, projected on the axle line in the line modes),
    /// with its nominal and worst-case peaks, m and N.
    pub away: CentreChoice,
    /// Radius of the ICR error disc the worst cases are taken over, m.
    pub icr_error_m: f64,
}

/// The chosen motion mode and everything the controller and planner need
/// from it.
#[derive(Debug, Clone, PartialEq)]
pub struct ModeSolution {
    /// What the operator asked for.
    pub requested: ModeRequest,
    /// The mode in effect.
    pub mode: MotionMode,
    /// The feasible twists.
    pub feasible: FeasibleSet,
    /// The default centre of rotation for operator twists, body frame, m:
    /// the driven-wheel centroid (omni), or the pivot on the axle line.
    pub centre: Vector2<f64>,
    /// Body-frame heading of the nominal front, rad.
    pub front: f64,
    /// Lateral-to-yaw gain of the constrained modes: the length that turns a
    /// lateral speed into a yaw rate, m.
    pub remap_radius: f64,
    /// Distance of the farthest wheel from `centre`, m.
    pub centre_reach: f64,
    /// Present when a wheel is being dragged.
    pub drag: Option<DragPlan>,
    /// Wheels recommended for ejection, with the reason.
    pub eject: Vec<(WheelId, EjectReason)>,
    /// Ejections the strategy would have advised but refused because the
    /// robot would tip without the wheel (it is kept).
    pub eject_refused: Vec<crate::stability::Unstable>,
    /// Why each decision was taken, for people.
    pub notes: Vec<String>,
}

/// Why a mode cannot be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModeError {
    /// Tricycle needs at least 3 wheels.
    #[error("tricycle mode needs at least 3 wheels; this robot has {0}")]
    TooFewWheels(usize),
    /// The requested centre is not finite, or farther than
    /// [`newheel_schemas::bounds::MAX_ICR_M`] from the body.
    #[error(
        "the ICR must be finite and within {} m of the body, got ({}, {}); for pure translation drive with a twist instead",
        Sig(newheel_schemas::bounds::MAX_ICR_M), Sig(*.0), Sig(*.1)
    )]
    BadIcr(f64, f64),
}

/// An axle line a forced mode adds: a point on it (body frame, m) and the
/// front heading (rad).
type AxleLine = (Vector2<f64>, f64);

/// One row per velocity component a driven wheel controls (unscaled twist
/// coordinates): two for a steerable drive (its contact moves any way),
/// one along the heading of a stuck one.
pub(super) fn actuator_rows(model: &RobotModel) -> Vec<nalgebra::Vector3<f64>> {
    let mut rows = Vec::new();
    for w in model.wheels().iter().filter(|w| w.can_drive()) {
        let (px, py) = (w.mount.x, w.mount.y);
        if w.can_steer() {
            rows.push(nalgebra::Vector3::new(1.0, 0.0, -py));
            rows.push(nalgebra::Vector3::new(0.0, 1.0, px));
        } else {
            let (s, c) = w.stuck_heading().sin_cos();
            rows.push(nalgebra::Vector3::new(c, s, px * s - py * c));
        }
    }
    rows
}

pub(super) fn stuck_constraints(model: &RobotModel) -> Vec<LineConstraint> {
    model
        .wheels()
        .iter()
        .filter(|w| w.heading_fixed())
        .map(|w| LineConstraint {
            point: w.position(),
            heading: w.stuck_heading(),
        })
        .collect()
}

/// The axle line a forced mode adds, as (point, front heading).
pub(super) fn mode_line(
    model: &RobotModel,
    req: ModeRequest,
    icr: Option<Vector2<f64>>,
) -> Result<Option<AxleLine>, ModeError> {
    let rear_first = |a: &&Wheel, b: &&Wheel| a.mount.x.total_cmp(&b.mount.x);
    Ok(match req {
        ModeRequest::Auto | ModeRequest::Omni => None,
        // With a stuck wheel and no point given, Ackermann is about that
        // wheel: its own constraint is the axle line.
        ModeRequest::Ackermann
            if icr.is_none() && model.wheels().iter().any(Wheel::heading_fixed) =>
        {
            None
        }
        ModeRequest::Ackermann => {
            let p = match icr {
                Some(p) => p,
                None => {
                    // The rearmost wheels' axle: the mean of those within
                    // 1 mm of the smallest x.
                    let min_x = model
                        .wheels()
                        .iter()
                        .map(|w| w.mount.x)
                        .fold(f64::INFINITY, f64::min);
                    let rear: Vec<Vector2<f64>> = model
                        .wheels()
                        .iter()
                        .filter(|w| w.mount.x < min_x + 1e-3)
                        .map(Wheel::position)
                        .collect();
                    rear.iter().sum::<Vector2<f64>>() / rear.len() as f64
                }
            };
            Some((p, 0.0))
        }
        ModeRequest::Tricycle => {
            if model.len() < 3 {
                return Err(ModeError::TooFewWheels(model.len()));
            }
            match icr {
                Some(p) => Some((p, 0.0)),
                None => {
                    let mut ws: Vec<&Wheel> = model.wheels().iter().collect();
                    ws.sort_by(rear_first);
                    let (a, b) = (ws[0].position(), ws[1].position());
                    let mid = (a + b) / 2.0;
                    let along = b - a;
                    // Front perpendicular to the rear axle, towards the rest.
                    let mut front = along.y.atan2(along.x) + std::f64::consts::FRAC_PI_2;
                    if unit(front).dot(&(model.centroid() - mid)) < 0.0 {
                        front += std::f64::consts::PI;
                    }
                    Some((mid, wrap_angle(front)))
                }
            }
        }
        ModeRequest::Diff => Some((icr.unwrap_or_else(|| model.centroid()), 0.0)),
    })
}

/// The feasible set under the stuck wheels' constraints and the line a
/// forced mode adds (returned as well), with a note per stuck wheel.
fn feasible_set(
    model: &RobotModel,
    req: ModeRequest,
    icr: Option<Vector2<f64>>,
    notes: &mut Vec<String>,
) -> Result<(FeasibleSet, Option<AxleLine>), ModeError> {
    let mut constraints = stuck_constraints(model);
    for w in model.wheels().iter().filter(|w| w.heading_fixed()) {
        notes.push(format!(
            "{}: steering stuck at {:.3} rad (body frame); it cannot move sideways",
            w.id,
            w.stuck_heading()
        ));
    }
    let forced = mode_line(model, req, icr)?;
    if let Some((p, h)) = forced {
        constraints.push(LineConstraint {
            point: p,
            heading: h,
        });
    }
    Ok((
        FeasibleSet::new(constraints, model.characteristic_radius()),
        forced,
    ))
}

/// Solves the mode for `model` under request `req`, with optional centre
/// `icr` (body frame, m) and ground `terrain`.
pub fn solve_mode(
    model: &RobotModel,
    req: ModeRequest,
    icr: Option<Vec2>,
    terrain: TerrainParams,
) -> Result<ModeSolution, ModeError> {
    // Fix (far ICR): an ICR of 1e154 or more silently turned ackermann
    // into omni, and 1.7e308 into immobile.
    if let Some(p) = icr
        && p.check("icr", newheel_schemas::bounds::MAX_ICR_M).is_err()
    {
        return Err(ModeError::BadIcr(p.x, p.y));
    }
    let icr = icr.map(v2);
    let mut notes = Vec::new();
    let (feasible, forced) = feasible_set(model, req, icr, &mut notes)?;
    let actuated = feasible.actuated_dof(&actuator_rows(model));
    // Fix (one wheel reported as omni with 3 DOF): a configuration whose
    // driven wheels cannot move it along every feasible direction is not
    // controllable; calling it a mode would promise motion it cannot make.
    let any_drive = model.wheels().iter().any(Wheel::can_drive) && actuated >= feasible.dof();
    if model.wheels().iter().any(Wheel::can_drive) && !any_drive {
        notes.push(format!(
            "the driven wheels control {actuated} of the {} feasible DOF (one steerable wheel cannot turn the body about itself): immobile",
            feasible.dof()
        ));
    }
    let dragged: Vec<usize> = (0..model.len())
        .filter(|&i| {
            let w = &model.wheels()[i];
            !w.limits.passive && w.failures.drive_failed
        })
        .collect();
    let shape = if any_drive {
        feasible.shape()
    } else {
        Feasible::Immobile
    };
    let (mode, centre, front) = pick_mode(model, req, shape, forced, icr, &dragged);
    if !model.wheels().iter().any(Wheel::can_drive) {
        notes.push("no wheel can drive: immobile".to_owned());
    }
    let dof = if any_drive { feasible.dof() } else { 0 };
    notes.push(format!("mode {} with {dof} DOF", mode.as_str()));

    let drag = if dragged.is_empty() || !any_drive {
        None
    } else {
        Some(plan_drag(model, &dragged, &feasible, terrain, &mut notes))
    };
    let advice = recommend_ejections(model, req, terrain, dof, drag.as_ref(), &mut notes);
    // Keeping a wheel the robot cannot carry and cannot drop: hold still
    // and wait for an operator rather than strain or tip.
    let mode = if advice.stop {
        MotionMode::Immobile
    } else {
        mode
    };
    // Dead drag turns about the drag plan's centre on the axle line (the
    // robust one, away from the locked wheel), not about the wheel itself.
    let centre = match (&drag, mode, icr) {
        (Some(plan), MotionMode::DeadDrag, None) => plan.rotation_centre,
        _ => centre,
    };
    let (centre_reach, remap_radius) = front_reach(model, shape, mode, centre, front, &mut notes);
    Ok(ModeSolution {
        centre_reach,
        requested: req,
        mode,
        feasible,
        centre,
        front,
        remap_radius,
        drag,
        eject: advice.eject,
        eject_refused: advice.refused,
        notes,
    })
}

/// The mode, its centre (body frame, m) and front heading (rad) for the
/// feasible `shape`; `dragged` are the model indices of drive-failed wheels.
fn pick_mode(
    model: &RobotModel,
    req: ModeRequest,
    shape: Feasible,
    forced: Option<AxleLine>,
    icr: Option<Vector2<f64>>,
    dragged: &[usize],
) -> (MotionMode, Vector2<f64>, f64) {
    let dead = dragged
        .iter()
        .any(|&i| model.wheels()[i].failures.steer_failed);
    match shape {
        Feasible::Omni => {
            let c = icr.unwrap_or_else(|| model.driven_centroid());
            let mode = if dragged.is_empty() {
                MotionMode::Omni
            } else {
                MotionMode::SteeredDrag
            };
            (mode, c, 0.0)
        }
        Feasible::Line { point, heading } => {
            // Pivot: the requested point, else the axle point nearest the
            // driven centroid's projection (for a stuck wheel, the wheel).
            let pivot = match (forced, icr) {
                (Some((p, _)), _) => p,
                (None, Some(q)) => closest_on_axle(point, heading, q),
                (None, None) => point,
            };
            let mode = match req {
                ModeRequest::Tricycle => MotionMode::Tricycle,
                ModeRequest::Diff => MotionMode::Diff,
                _ if dead => MotionMode::DeadDrag,
                _ => MotionMode::Ackermann,
            };
            // A stuck wheel's line has two directions; the front is the
            // one nearer the body's own forward, so "forward" stays
            // forward for the operator. A forced mode's front is its own.
            let front = match forced {
                Some((_, h)) => h,
                None if heading.cos() < -1e-9 => wrap_angle(heading + std::f64::consts::PI),
                None => heading,
            };
            (mode, pivot, front)
        }
        Feasible::Translate { heading } => {
            (MotionMode::TranslateOnly, model.driven_centroid(), heading)
        }
        Feasible::Rotate { centre } => (MotionMode::RotateOnly, centre, 0.0),
        Feasible::Immobile => (MotionMode::Immobile, model.centroid(), 0.0),
    }
}

fn plan_drag(
    model: &RobotModel,
    dragged: &[usize],
    feasible: &FeasibleSet,
    terrain: TerrainParams,
    notes: &mut Vec<String>,
) -> DragPlan {
    let loads = level_loads(model);
    let problem = DragProblem::new(model, &loads, terrain);
    let capacity = problem
        .functional
        .iter()
        .map(|&(i, _, load)| {
            model.wheels()[i]
                .limits
                .max_drive_force
                .min(terrain.mu * load)
        })
        .fold(f64::INFINITY, f64::min);
    let naive_peak_force = problem
        .peak_translate(0.0)
        .max(problem.peak_rotate(model.centroid()));
    let motion = best_drag_motion(model, &problem, feasible);
    let (travel_heading, peak_force_translate) = (motion.heading, motion.peak_translate);
    let (rotation_centre, peak_force_rotate) = (motion.robust.centre, motion.robust.peak_n);
    for &i in dragged {
        let w = &model.wheels()[i];
        notes.push(format!(
            "{}: drive failed; dragged {} (load {:.1} N)",
            w.id,
            if w.failures.steer_failed {
                "along its fixed heading"
            } else {
                "steered along its velocity"
            },
            loads[i]
        ));
    }
    notes.push(format!(
        "drag: travel at {travel_heading:.3} rad needs {peak_force_translate:.1} N peak; rotate about ({:.3}, {:.3}) m needs {peak_force_rotate:.1} N; naive {naive_peak_force:.1} N; capacity {capacity:.1} N",
        rotation_centre.x, rotation_centre.y
    ));
    for (rule, c) in [
        ("robust", motion.robust),
        ("knife-edge", motion.knife_edge),
        ("away", motion.away),
    ] {
        notes.push(format!(
            "drag: {rule} centre ({:.3}, {:.3}) m: {:.1} N nominal, {:.1} N worst over a {:.3} m ICR error",
            c.centre.x, c.centre.y, c.peak_n, c.worst_peak_n, ICR_ERROR_M
        ));
    }
    let rotation_reach = model
        .wheels()
        .iter()
        .map(|w| (w.position() - rotation_centre).norm())
        .fold(0.0, f64::max);
    DragPlan {
        rotation_reach,
        dragged: dragged.to_vec(),
        travel_heading,
        rotation_centre,
        peak_force_translate,
        peak_force_rotate,
        naive_peak_force,
        capacity,
        robust: motion.robust,
        knife_edge: motion.knife_edge,
        away: motion.away,
        icr_error_m: ICR_ERROR_M,
    }
}

/// What [`best_drag_motion`] found.
struct DragMotion {
    /// Travel heading, rad.
    heading: f64,
    /// Its peak force, N.
    peak_translate: f64,
    /// The robust rotation centre.
    robust: CentreChoice,
    /// The least-nominal-force centre.
    knife_edge: CentreChoice,
    /// The paper's centre.
    away: CentreChoice,
}

/// The drag-friendliest motions. On an axle line travel is forced along
/// the line and rotation is about a point of the axle; otherwise the
/// centre is searched over a grid and the wheel mounts. The rotation
/// centre is the robust one ([`super::robust`]), over an ICR error disc of
/// [`ICR_ERROR_M`].
fn best_drag_motion(
    model: &RobotModel,
    problem: &DragProblem,
    feasible: &FeasibleSet,
) -> DragMotion {
    let r = model.characteristic_radius();
    let rho = ICR_ERROR_M;
    let fallback = model.driven_centroid();
    match feasible.shape() {
        Feasible::Line { point, heading } => {
            let axle = unit(heading + std::f64::consts::FRAC_PI_2);
            let span = 3.0 * r;
            let cands: Vec<Vector2<f64>> = (-60..=60)
                .map(|k| point + axle * (span * k as f64 / 60.0))
                .collect();
            let away = away_centre(problem, Some((point, heading))).unwrap_or(fallback);
            let cmp = problem.compare_centres(&cands, away, rho);
            DragMotion {
                heading,
                peak_translate: problem.peak_translate(heading),
                robust: cmp.robust,
                knife_edge: cmp.knife_edge,
                away: cmp.away,
            }
        }
        _ => {
            let (dir, pt) = problem.best_translation();
            // Candidates: a grid over the layout's bounding box grown by
            // the characteristic radius, plus every wheel mount.
            let c0 = model.centroid();
            let cands: Vec<Vector2<f64>> = (-20..=20)
                .flat_map(|i| {
                    (-20..=20).map(move |j| c0 + Vector2::new(i as f64, j as f64) * (r / 10.0))
                })
                .chain(model.wheels().iter().map(Wheel::position))
                .collect();
            let away = away_centre(problem, None).unwrap_or(fallback);
            let cmp = problem.compare_centres(&cands, away, rho);
            DragMotion {
                heading: dir,
                peak_translate: pt,
                robust: cmp.robust,
                knife_edge: cmp.knife_edge,
                away: cmp.away,
            }
        }
    }
}

impl ModeSolution {
    /// Feasible DOF (0 when nothing can drive).
    pub fn dof(&self) -> u8 {
        if matches!(self.mode, MotionMode::Immobile) {
            0
        } else {
            self.feasible.dof()
        }
    }

    /// Turns an operator twist into the feasible body twist about the
    /// origin.
    ///
    /// - In the line modes (Ackermann, tricycle, diff and dead drag: the
    ///   ICR on one axle line) the command is read in the **front frame**
    ///   (paper V-B, Fig. 8): `vx` moves the mode's centre along the front
    ///   (parallel to a stuck wheel), `vy` is remapped to yaw rate
    ///   `vy / remap_radius`, and `wz` is yaw rate as it is, so
    ///   ω = wz + vy / L. A pure forward command turns nothing, and a
    ///   positive `wz` alone never turns the robot the other way. `centre`
    ///   is ignored: the centre is on the axle line.
    /// - In the other modes `(vx, vy)` of `cmd` is the body-frame velocity
    ///   of `centre` (the mode's centre if `None`), projected onto the
    ///   feasible set.
    pub fn command_twist(&self, cmd: Twist2, centre: Option<Vector2<f64>>) -> Twist2 {
        if matches!(self.mode, MotionMode::Immobile) {
            return Twist2::ZERO;
        }
        match self.feasible.shape() {
            Feasible::Line { point, heading } => {
                let pivot = closest_on_axle(point, heading, self.centre);
                let (forward, w) = front_frame_command(cmd, self.remap_radius);
                let vp = unit(self.front_heading(heading)) * forward;
                twist_at_origin(
                    Twist2 {
                        vx: vp.x,
                        vy: vp.y,
                        wz: w,
                    },
                    pivot,
                )
            }
            _ => {
                let c = centre.unwrap_or(self.centre);
                self.feasible.project(twist_at_origin(cmd, c))
            }
        }
    }
}

#[cfg(test)]
mod tests;
