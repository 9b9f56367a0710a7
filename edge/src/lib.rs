//! # newheel-edge: the control core, the shared Zenoh plumbing and the CLI
//!
//! The crate has two halves that never mix.
//!
//! **The pure control core**: synchronous, no I/O, no async, no Zenoh;
//! time is passed in. Agents and the simulator's fast mode run exactly this
//! code.
//! - [`model`] — the robot model (wheels mounted anywhere, limits, failure
//!   flags), checked on construction.
//! - [`description`] — the TOML robot description that the CLI and the
//!   simulator share.
//! - [`geom`] — angles, SE(2) exponential map, conversions.
//! - [`kinematics`] — inverse kinematics (eq. 1) with flip, heading hold,
//!   cosine scaling and proportional desaturation; second-order
//!   feed-forward (eq. 2); least-squares forward kinematics with per-wheel
//!   residuals and odometry (eqs. 3, 4, 7).
//! - [`modes`] — every mode and failure as linear constraints on the body
//!   twist; the feasible set is their null space (Fig. 6).
//! - [`strategy`] — the failure decision tree (Fig. 2, V-B to V-D), drag
//!   force sharing (eqs. 15-16), static loads and ejection advice.
//! - [`detect`] — the body's failure detectors: leave-one-out
//!   forward-kinematics residual (drive) and heading tracking (steering),
//!   threshold + persistence.
//! - [`planner`] — the reactive go-to-pose planner (IV-C).
//! - [`refusals`] — rate-limited reporting of refused network input.
//! - [`tick`] — one control tick (mode projection → IK → FK) as the agents
//!   run it.
//! - [`urdf`] — URDF export and import of a robot model (urdf-rs).
//! - [`trace`] / [`plot`] — a run's trajectory (ground truth, odometry,
//!   modes, wheel headings) and its SVG plot, shared by the simulator and
//!   `newheel replay`.
//! - [`record`] — MCAP recordings: the [`record::Recorder`] that writes
//!   typed events (with Foxglove scene channels), and reading them back.
//!
//! **The shell**: [`net`] holds the Zenoh plumbing shared by every binary
//! (common flags, session opening, codecs, logging); [`cli`] is the
//! `newheel` command-line tool (`src/bin/newheel.rs` only calls into it).

pub mod cli;
pub mod description;
pub mod detect;
pub mod geom;
pub mod kinematics;
pub mod model;
pub mod modes;
pub mod net;
pub mod planner;
pub mod plot;
pub mod record;
pub mod refusals;
pub mod strategy;
pub mod tick;
pub mod trace;
pub mod urdf;
