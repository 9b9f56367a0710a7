//! Mode solving: the decision tree of [`super`] turned into a
//! [`ModeSolution`], computed once per configuration.

use nalgebra::Vector2;
use newheel_schemas::{ModeRequest, MotionMode, Sig, Twist2, Vec2, WheelId};

use super::drag::{DragProblem, TerrainParams};
use super::loads::level_loads;
use crate::geom::{twist_at_origin, unit, v2, wrap_angle};
use crate::model::{RobotModel, Wheel};
use crate::modes::{Feasible, FeasibleSet, LineConstraint, closest_on_axle, remap_lateral_to_yaw};

/// A dragged wheel is a liability once dragging it needs more than this
/// share of what the weakest functional wheel can give: the rest is the
/// margin for slopes, softer ground and accelerating.
pub const EJECT_MARGIN: f64 = 0.8;

/// Why the strategy recommends ejecting a wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EjectReason {
    /// Keeping it leaves fewer than 2 feasible degrees of freedom.
    Immobilises {
        /// DOF with it.
        dof: u8,
        /// DOF without it.
        dof_without: u8,
    },
    /// Dragging it needs more than [`EJECT_MARGIN`] of the force a
    /// functional wheel can give.
    TooMuchDrag {
        /// Peak functional-wheel force needed, N.
        needed: f64,
        /// The smallest functional-wheel capacity, N.
        capacity: f64,
    },
}

impl std::fmt::Display for EjectReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EjectReason::Immobilises { dof, dof_without } => write!(
                f,
                "with it the robot has {dof} DOF, without it {dof_without}"
            ),
            EjectReason::TooMuchDrag { needed, capacity } => write!(
                f,
                "dragging it needs {needed:.1} N per wheel, more than {:.0} % of the {capacity:.1} N a functional wheel gives",
                EJECT_MARGIN * 100.0
            ),
        }
    }
}

/// How a configuration drags its failed wheels.
#[derive(Debug, Clone, PartialEq)]
pub struct DragPlan {
    /// Model indices of the dragged wheels.
    pub dragged: Vec<usize>,
    /// Body-frame travel direction with the least peak wheel force, rad
    /// (its opposite is as good).
    pub travel_heading: f64,
    /// Body-frame centre of rotation with the least peak wheel force, m.
    pub rotation_centre: Vector2<f64>,
    /// Peak functional-wheel force translating along `travel_heading`, N.
    pub peak_force_translate: f64,
    /// Peak functional-wheel force rotating about `rotation_centre`, N.
    pub peak_force_rotate: f64,
    /// Distance of the farthest wheel from `rotation_centre`, m: it bounds
    /// the yaw rate so that no wheel outruns its speed limit.
    pub rotation_reach: f64,
    /// Peak force of the naive strategy (translate along body x, rotate
    /// about the wheel centroid), N, for comparison.
    pub naive_peak_force: f64,
    /// The smallest functional-wheel force capacity, N.
    pub capacity: f64,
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

/// One row per velocity component a driven wheel controls (unscaled twist
/// coordinates): two for a steerable drive (its contact moves any way),
/// one along the heading of a stuck one.
fn actuator_rows(model: &RobotModel) -> Vec<nalgebra::Vector3<f64>> {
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

fn stuck_constraints(model: &RobotModel) -> Vec<LineConstraint> {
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
fn mode_line(
    model: &RobotModel,
    req: ModeRequest,
    icr: Option<Vector2<f64>>,
) -> Result<Option<(Vector2<f64>, f64)>, ModeError> {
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
    let radius = model.characteristic_radius();
    let mut notes = Vec::new();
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
    let feasible = FeasibleSet::new(constraints, radius);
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
    let dead = dragged
        .iter()
        .any(|&i| model.wheels()[i].failures.steer_failed);

    let shape = if any_drive {
        feasible.shape()
    } else {
        Feasible::Immobile
    };
    let (mode, centre, front) = match shape {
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
            (mode, pivot, heading)
        }
        Feasible::Translate { heading } => {
            (MotionMode::TranslateOnly, model.driven_centroid(), heading)
        }
        Feasible::Rotate { centre } => (MotionMode::RotateOnly, centre, 0.0),
        Feasible::Immobile => (MotionMode::Immobile, model.centroid(), 0.0),
    };
    if !model.wheels().iter().any(Wheel::can_drive) {
        notes.push("no wheel can drive: immobile".to_owned());
    }
    notes.push(format!(
        "mode {} with {} DOF",
        mode.as_str(),
        if any_drive { feasible.dof() } else { 0 }
    ));

    let drag = if dragged.is_empty() || !any_drive {
        None
    } else {
        Some(plan_drag(model, &dragged, &feasible, terrain, &mut notes))
    };

    let mut eject = Vec::new();
    let dof = if any_drive { feasible.dof() } else { 0 };
    if dof < 2
        && let Some((id, without)) = best_ejection(model, req, terrain)
    {
        notes.push(format!(
            "eject {id}: it leaves {dof} DOF; without it {without}"
        ));
        eject.push((
            id,
            EjectReason::Immobilises {
                dof,
                dof_without: without,
            },
        ));
    }
    if let Some(plan) = &drag {
        // Translation is the motion the robot cannot do without; rotation
        // can always be made about the best centre.
        let needed = plan.peak_force_translate;
        if needed > EJECT_MARGIN * plan.capacity {
            // The heaviest dragged wheel is the liability.
            if let Some(&i) = plan.dragged.iter().max_by(|&&a, &&b| {
                let la = model.wheels()[a].limits.mass;
                let lb = model.wheels()[b].limits.mass;
                la.total_cmp(&lb)
            }) {
                let id = model.wheels()[i].id.clone();
                if !eject.iter().any(|(e, _)| e == &id) {
                    notes.push(format!(
                        "eject {id}: dragging it needs {needed:.1} N per wheel; a functional wheel gives {:.1} N",
                        plan.capacity
                    ));
                    eject.push((
                        id,
                        EjectReason::TooMuchDrag {
                            needed,
                            capacity: plan.capacity,
                        },
                    ));
                }
            }
        }
    }

    let centre_reach = model
        .wheels()
        .iter()
        .map(|w| (w.position() - centre).norm())
        .fold(0.0, f64::max);
    Ok(ModeSolution {
        centre_reach,
        requested: req,
        mode,
        feasible,
        centre,
        front,
        remap_radius: radius,
        drag,
        eject,
        notes,
    })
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
    let (travel_heading, peak_force_translate, rotation_centre, peak_force_rotate) = match feasible
        .shape()
    {
        Feasible::Line { point, heading } => {
            // Travel is forced along the line's heading; rotate about the
            // best point of the axle line.
            let axle = unit(heading + std::f64::consts::FRAC_PI_2);
            let span = 3.0 * model.characteristic_radius();
            let cands = (-60..=60).map(|k| point + axle * (span * k as f64 / 60.0));
            let (c, pr) = problem.best_rotation(cands);
            (heading, problem.peak_translate(heading), c, pr)
        }
        _ => {
            let (dir, pt) = problem.best_translation();
            // Candidates: a grid over the layout's bounding box grown by
            // the characteristic radius, plus every wheel mount.
            let r = model.characteristic_radius();
            let c0 = model.centroid();
            let grid = (-20..=20).flat_map(move |i| {
                (-20..=20).map(move |j| c0 + Vector2::new(i as f64, j as f64) * (2.0 * r / 20.0))
            });
            let mounts: Vec<Vector2<f64>> = model.wheels().iter().map(Wheel::position).collect();
            let (c, pr) = problem.best_rotation(grid.chain(mounts));
            (dir, pt, c, pr)
        }
    };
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
    }
}

/// The failed wheel whose removal leaves the most DOF, and that DOF.
fn best_ejection(
    model: &RobotModel,
    req: ModeRequest,
    terrain: TerrainParams,
) -> Option<(WheelId, u8)> {
    let mut best: Option<(WheelId, u8, bool)> = None;
    for w in model.wheels().iter().filter(|w| w.failures.any()) {
        let Some(rest) = model.without(&w.id) else {
            continue;
        };
        let Ok(sol) = solve_mode_without_ejection(&rest, req, terrain) else {
            continue;
        };
        let dead = w.failures.steer_failed && w.failures.drive_failed;
        let better = match &best {
            None => true,
            Some((_, d, was_dead)) => sol > *d || (sol == *d && dead && !was_dead),
        };
        if better {
            best = Some((w.id.clone(), sol, dead));
        }
    }
    best.and_then(|(id, d, _)| (d > 0).then_some((id, d)))
}

fn solve_mode_without_ejection(
    model: &RobotModel,
    req: ModeRequest,
    _terrain: TerrainParams,
) -> Result<u8, ModeError> {
    let mut c = stuck_constraints(model);
    let req = if matches!(req, ModeRequest::Tricycle) && model.len() < 3 {
        ModeRequest::Auto
    } else {
        req
    };
    if let Some((p, h)) = mode_line(model, req, None)? {
        c.push(LineConstraint {
            point: p,
            heading: h,
        });
    }
    let feasible = FeasibleSet::new(c, model.characteristic_radius());
    let actuated = feasible.actuated_dof(&actuator_rows(model));
    Ok(if actuated >= feasible.dof() {
        feasible.dof()
    } else {
        0
    })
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
    /// origin. `(vx, vy)` of `cmd` is the velocity of `centre` (the mode's
    /// centre if `None`). In the 2-DOF line modes the lateral component
    /// becomes yaw rate (paper V-B); other modes project onto the feasible
    /// set.
    pub fn command_twist(&self, cmd: Twist2, centre: Option<Vector2<f64>>) -> Twist2 {
        let c = centre.unwrap_or(self.centre);
        let at_origin = twist_at_origin(cmd, c);
        match self.feasible.shape() {
            Feasible::Line { point, heading } if !matches!(self.mode, MotionMode::Immobile) => {
                let pivot = closest_on_axle(point, heading, self.centre);
                // Velocity of the pivot under the requested twist.
                let v = crate::geom::point_velocity(at_origin, pivot);
                let (fwd, w) = remap_lateral_to_yaw(
                    Twist2 {
                        vx: v.x,
                        vy: v.y,
                        wz: at_origin.wz,
                    },
                    heading,
                    self.remap_radius,
                );
                let vp = unit(heading) * fwd;
                twist_at_origin(
                    Twist2 {
                        vx: vp.x,
                        vy: vp.y,
                        wz: w,
                    },
                    pivot,
                )
            }
            _ if matches!(self.mode, MotionMode::Immobile) => Twist2::ZERO,
            _ => self.feasible.project(at_origin),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::BodyParams;
    use approx::assert_relative_eq;
    use newheel_schemas::RobotId;

    fn square() -> Vec<Wheel> {
        [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)]
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
            .collect()
    }

    fn build(w: Vec<Wheel>) -> RobotModel {
        RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), w).unwrap()
    }

    fn auto(m: &RobotModel) -> ModeSolution {
        solve_mode(m, ModeRequest::Auto, None, TerrainParams::default()).unwrap()
    }

    #[test]
    fn healthy_is_omni_with_three_dof() {
        let s = auto(&build(square()));
        assert_eq!(s.mode, MotionMode::Omni);
        assert_eq!(s.dof(), 3);
        assert!(s.eject.is_empty());
    }

    #[test]
    fn failed_steering_is_ackermann_about_that_wheel() {
        let mut w = square();
        w[2].failures.steer_failed = true;
        w[2].failures.steer_angle = 0.3;
        let s = auto(&build(w));
        assert_eq!(s.mode, MotionMode::Ackermann);
        assert_eq!(s.dof(), 2);
        assert_relative_eq!(s.front, 0.3, epsilon = 1e-12);
        assert_relative_eq!(s.centre, Vector2::new(-0.3, -0.3), epsilon = 1e-12);
        // A lateral command becomes a yaw rate and stays feasible.
        let t = s.command_twist(
            Twist2 {
                vx: 0.0,
                vy: 0.4,
                wz: 0.0,
            },
            None,
        );
        assert!(t.wz > 0.0);
        assert!(s.feasible.max_violation(t) < 1e-12);
    }

    #[test]
    fn failed_drive_is_steered_drag() {
        let mut w = square();
        w[0].failures.drive_failed = true;
        let s = auto(&build(w));
        assert_eq!(s.mode, MotionMode::SteeredDrag);
        assert_eq!(s.dof(), 3);
        let d = s.drag.unwrap();
        assert!(d.peak_force_translate < d.naive_peak_force);
    }

    #[test]
    fn both_failed_is_dead_drag() {
        let mut w = square();
        w[3].failures = newheel_schemas::FailureFlags {
            steer_failed: true,
            steer_angle: 0.0,
            drive_failed: true,
        };
        let s = auto(&build(w));
        assert_eq!(s.mode, MotionMode::DeadDrag);
        assert_eq!(s.dof(), 2);
        assert!(s.drag.is_some());
    }

    #[test]
    fn two_stuck_wheels_crossing_recommend_an_ejection() {
        let mut w = square();
        w[0].failures.steer_failed = true;
        w[0].failures.steer_angle = 0.0;
        w[2].failures.steer_failed = true;
        w[2].failures.steer_angle = 1.0;
        let s = auto(&build(w));
        assert_eq!(s.dof(), 1);
        assert_eq!(s.mode, MotionMode::RotateOnly);
        assert_eq!(s.eject.len(), 1);
        assert!(matches!(
            s.eject[0].1,
            EjectReason::Immobilises {
                dof: 1,
                dof_without: 2
            }
        ));
    }

    #[test]
    fn forced_modes_on_a_healthy_robot() {
        let m = build(square());
        for (req, mode) in [
            (ModeRequest::Ackermann, MotionMode::Ackermann),
            (ModeRequest::Tricycle, MotionMode::Tricycle),
            (ModeRequest::Diff, MotionMode::Diff),
            (ModeRequest::Omni, MotionMode::Omni),
        ] {
            let s = solve_mode(&m, req, None, TerrainParams::default()).unwrap();
            assert_eq!(s.mode, mode, "{req:?}");
            assert_eq!(s.dof(), if mode == MotionMode::Omni { 3 } else { 2 });
        }
        let s = solve_mode(&m, ModeRequest::Diff, None, TerrainParams::default()).unwrap();
        // Diff turns in place about the centroid.
        let t = s.command_twist(
            Twist2 {
                vx: 0.0,
                vy: 0.0,
                wz: 1.0,
            },
            None,
        );
        assert_relative_eq!(t.vx, 0.0, epsilon = 1e-12);
        assert_relative_eq!(t.vy, 0.0, epsilon = 1e-12);
    }

    /// Regression (far ICR): 1e154 turned ackermann into omni and 1.7e308
    /// into immobile; an ICR beyond 1e4 m is refused with the reason.
    #[test]
    fn far_icr_is_refused_with_the_reason() {
        let m = build(square());
        for (x, y) in [(1e300, 0.0), (0.0, 1e154), (1.7e308, 0.0), (1e4 + 1.0, 0.0)] {
            for req in [ModeRequest::Omni, ModeRequest::Ackermann, ModeRequest::Diff] {
                let e =
                    solve_mode(&m, req, Some(Vec2 { x, y }), TerrainParams::default()).unwrap_err();
                let text = e.to_string();
                assert!(text.contains("within 10000 m"), "{text}");
                assert!(text.len() < 200, "{text}");
            }
        }
        assert!(
            solve_mode(
                &m,
                ModeRequest::Ackermann,
                Some(Vec2 { x: -0.3, y: 1e3 }),
                TerrainParams::default()
            )
            .is_ok()
        );
    }

    /// Regression (one wheel reported as omni with 3 DOF).
    #[test]
    fn one_steerable_wheel_alone_cannot_do_omni() {
        let one = build(vec![square().remove(0)]);
        let s = auto(&one);
        assert_eq!(s.mode, MotionMode::Immobile);
        assert_eq!(s.dof(), 0);
        // Two are enough.
        let two = build(square().into_iter().take(2).collect());
        assert_eq!(auto(&two).dof(), 3);
    }

    #[test]
    fn all_drives_failed_is_immobile() {
        let mut w = square();
        for x in &mut w {
            x.failures.drive_failed = true;
        }
        let s = auto(&build(w));
        assert_eq!(s.mode, MotionMode::Immobile);
        assert_eq!(s.dof(), 0);
        assert_eq!(
            s.command_twist(
                Twist2 {
                    vx: 1.0,
                    vy: 0.0,
                    wz: 0.0
                },
                None
            ),
            Twist2::ZERO
        );
    }
}
