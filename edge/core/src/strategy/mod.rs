//! The failure strategy: picks the motion mode from the failure flags
//! (paper Fig. 2, sections V-B to V-D) or applies an operator's forced mode.
//!
//! The decision tree, for `auto`:
//! 1. No usable drive at all → immobile.
//! 2. Every wheel with a fixed heading (failed steering, with or without a
//!    working drive) adds a line constraint at its mount along its stuck
//!    heading: it cannot move sideways. A steerable wheel with a failed
//!    drive adds none: it is steered along its velocity and dragged
//!    lengthwise, which drags least (Fig. 10).
//! 3. The feasible set (see [`crate::modes`]) names the mode: 3 DOF is
//!    omni, or steered-drag when a wheel is being dragged; 2 DOF is
//!    Ackermann about the stuck wheel with the nominal front along its
//!    heading (V-B), or dead-drag when that wheel's drive has failed too
//!    (V-D: it is dragged lengthwise along its fixed heading); 1 DOF is
//!    translate-only or rotate-only; 0 DOF is immobile.
//! 4. With a dragged wheel the body prefers a travel direction that puts
//!    the drag line through the functional wheels (Fig. 11a) and rotates
//!    about the centre whose peak wheel force stays least when the body
//!    does not turn exactly about it ([`robust`]: the worst case over an
//!    ICR error disc, not the knife edge on a dead wheel; eqs. 15-16,
//!    Fig. 11b); the allocation of the extra force
//!    among the functional wheels is [`drag::ForceAllocator`].
//! 5. A wheel is recommended for ejection when the feasible DOF falls
//!    below 2 (the wheel whose removal restores the most freedom), or when
//!    dragging it needs more than 80 % of the force a functional wheel can
//!    give (the margin is for slopes, softer ground and accelerating).
//! 6. The functional wheels carry their shares as the tyres can: each is
//!    steered by the slip angle its side share needs, and the odometry
//!    takes that slip back out ([`slip`]).

pub mod drag;
mod eject;
mod front;
pub mod loads;
pub mod robust;
pub mod slip;
mod solution;

pub use drag::{DragProblem, ForceAllocator, TerrainParams, locked_wheel_force};
pub use eject::{EJECT_MARGIN, EjectReason};
pub use front::front_frame_command;
pub use loads::{level_loads, static_loads};
pub use robust::{CentreChoice, CentreComparison, ICR_ERROR_M, ROBUST_TOLERANCE};
pub use solution::{DragPlan, ModeError, ModeSolution, solve_mode};
