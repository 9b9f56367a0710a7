//! Ejection: which failed wheel has become a liability, and why (paper
//! VI). A wheel is recommended for ejection when keeping it leaves the robot
//! fewer than 2 DOF, or when dragging it needs more than [`EJECT_MARGIN`]
//! of what a functional wheel can push — and only when the robot still
//! stands without it ([`crate::stability`]): an ejection that would leave
//! the centre of mass within the robot's stability margin
//! (`BodyParams::stability_margin_m`, default
//! [`crate::stability::STABILITY_MARGIN_M`]) of the support polygon's edge
//! is refused, and the wheel is kept (dragged, or the robot
//! stops and asks when it cannot be dragged).

use newheel_schemas::{ModeRequest, WheelId};

use super::drag::TerrainParams;
use super::solution::{DragPlan, ModeError, actuator_rows, mode_line, stuck_constraints};
use crate::model::RobotModel;
use crate::modes::{FeasibleSet, LineConstraint};
use crate::stability::{Unstable, check_ejection};

/// What the strategy advises about ejections.
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct EjectAdvice {
    /// Wheels to eject, with the reason.
    pub eject: Vec<(WheelId, EjectReason)>,
    /// Ejections the strategy would have advised but the robot would tip.
    pub refused: Vec<Unstable>,
    /// A kept wheel needs more drag force than the functional wheels have:
    /// the robot stops and waits for an operator.
    pub stop: bool,
}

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

/// The ejections for a solved configuration with `dof` feasible DOF and
/// drag plan `drag`; each decision is explained in `notes`.
pub(super) fn recommend_ejections(
    model: &RobotModel,
    req: ModeRequest,
    terrain: TerrainParams,
    dof: u8,
    drag: Option<&DragPlan>,
    notes: &mut Vec<String>,
) -> EjectAdvice {
    let mut advice = EjectAdvice::default();
    if dof < 2 {
        let (best, refused) = best_ejection(model, req, terrain);
        match best {
            Some((id, without)) => {
                notes.push(format!(
                    "eject {id}: it leaves {dof} DOF; without it {without}"
                ));
                advice.eject.push((
                    id,
                    EjectReason::Immobilises {
                        dof,
                        dof_without: without,
                    },
                ));
            }
            None if !refused.is_empty() => {
                for r in &refused {
                    notes.push(format!(
                        "keep it: {r}; with {dof} DOF the robot stops and asks"
                    ));
                }
                advice.stop = true;
            }
            None => {}
        }
        advice.refused.extend(refused);
    }
    if let Some(plan) = drag {
        drag_ejection(model, plan, &mut advice, notes);
    }
    advice
}

/// The drag half of the advice: eject the heaviest dragged wheel once it
/// needs more than [`EJECT_MARGIN`] of a functional wheel's force, unless
/// the robot would tip without it.
fn drag_ejection(
    model: &RobotModel,
    plan: &DragPlan,
    advice: &mut EjectAdvice,
    notes: &mut Vec<String>,
) {
    // Translation is the motion the robot cannot do without; rotation can
    // always be made about the best centre.
    let needed = plan.peak_force_translate;
    if needed <= EJECT_MARGIN * plan.capacity {
        return;
    }
    // The heaviest dragged wheel is the liability.
    let heaviest = plan.dragged.iter().max_by(|&&a, &&b| {
        let la = model.wheels()[a].limits.mass;
        let lb = model.wheels()[b].limits.mass;
        la.total_cmp(&lb)
    });
    let Some(&i) = heaviest else {
        return;
    };
    let id = model.wheels()[i].id.clone();
    if advice.eject.iter().any(|(e, _)| e == &id) {
        return;
    }
    match check_ejection(model, &id, model.body().stability_margin_m) {
        Ok(_) => {
            notes.push(format!(
                "eject {id}: dragging it needs {needed:.1} N per wheel; a functional wheel gives {:.1} N",
                plan.capacity
            ));
            advice.eject.push((
                id,
                EjectReason::TooMuchDrag {
                    needed,
                    capacity: plan.capacity,
                },
            ));
        }
        Err(unstable) => {
            if needed <= plan.capacity {
                notes.push(format!(
                    "keep {id} and drag it ({needed:.1} N of {:.1} N per wheel): {unstable}",
                    plan.capacity
                ));
            } else {
                notes.push(format!(
                    "keep {id}, but dragging it needs {needed:.1} N and a wheel gives {:.1} N: the robot stops and asks ({unstable})",
                    plan.capacity
                ));
                advice.stop = true;
            }
            advice.refused.push(unstable);
        }
    }
}

/// The failed wheel whose removal leaves the most DOF, and that DOF,
/// among those the robot stands without; and the ones it would not.
fn best_ejection(
    model: &RobotModel,
    req: ModeRequest,
    terrain: TerrainParams,
) -> (Option<(WheelId, u8)>, Vec<Unstable>) {
    let mut best: Option<(WheelId, u8, bool)> = None;
    let mut refused = Vec::new();
    for w in model.wheels().iter().filter(|w| w.failures.any()) {
        let Some(rest) = model.without(&w.id) else {
            continue;
        };
        if let Err(e) = check_ejection(model, &w.id, model.body().stability_margin_m) {
            refused.push(e);
            continue;
        }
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
    (
        best.and_then(|(id, d, _)| (d > 0).then_some((id, d))),
        refused,
    )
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
