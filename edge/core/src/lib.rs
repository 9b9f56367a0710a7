//! # newheel-core: the pure control core
//!
//! Synchronous code with time passed in: no I/O, no async, no Zenoh, no
//! files. The agents and the simulator's fast mode run exactly this code.
//! It may import only `newheel-schemas`, `nalgebra`, `serde` and
//! `thiserror`; it must never import zenoh, tokio, clap or any other
//! newheel crate (`.ci/run` checks `cargo tree -p newheel-core`).
//!
//! - [`model`] — the robot model (wheels mounted anywhere, limits, failure
//!   flags), checked on construction.
//! - [`geom`] — angles, SE(2) exponential map, conversions.
//! - [`kinematics`] — inverse kinematics (eq. 1) with flip, heading hold,
//!   cosine scaling and proportional desaturation; second-order
//!   feed-forward (eq. 2); least-squares forward kinematics with per-wheel
//!   residuals and odometry (eqs. 3, 4, 7).
//! - [`modes`] — every mode and failure as linear constraints on the body
//!   twist; the feasible set is their null space (Fig. 6).
//! - [`strategy`] — the failure decision tree (Fig. 2, V-B to V-D), drag
//!   force sharing (eqs. 15-16) and the tyre slip that carries it, static
//!   loads and ejection advice.
//! - [`detect`] — the body's failure detectors: leave-one-out
//!   forward-kinematics residual (drive) and heading tracking (steering),
//!   threshold + persistence.
//! - [`estimate`] — the pose filter: the modules' gyros (consensus with
//!   outvoting, bias learned) fused with the wheels' odometry, which
//!   alone drifts when a dragged wheel makes the others slip.
//! - [`planner`] — the reactive go-to-pose planner (IV-C) and the body's
//!   rate and speed limits.
//! - [`tick`] — one control tick (mode projection → IK → feed-forward →
//!   per-wheel targets, and FK) as the body runs it.
//! - [`refusals`] — rate-limited reporting of refused network input.
//! - [`stability`] — the support polygon and the static-stability margin
//!   that gates every ejection.
//!
//! The wheel's local controller and detectors, and the agents' state
//! machines, are pure too; they live in their agents' crates.

pub mod detect;
pub mod estimate;
pub mod geom;
pub mod kinematics;
pub mod model;
pub mod modes;
pub mod planner;
pub mod refusals;
pub mod stability;
pub mod strategy;
pub mod tick;
