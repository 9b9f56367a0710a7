//! # newheel-formats: what newheel reads and writes as files
//!
//! - [`description`] — the TOML robot description that the CLI, the body
//!   and the simulator share.
//! - [`fleet`] — fleet files and the router configuration with per-robot
//!   access control generated from them (`newheel acl`).
//! - [`urdf`] — URDF export and import of a robot model (urdf-rs).
//! - [`record`] — MCAP recordings: the [`record::Recorder`] that writes
//!   typed events (with Foxglove scene channels), reading them back, and
//!   the [`record::FaultTracker`] that finds the new faults in a status.
//! - [`trace`] / [`plot`] — a run's trajectory (ground truth, odometry,
//!   modes, wheel headings) and its SVG plot, shared by the simulator and
//!   `newheel replay`.
//!
//! Synchronous and free of the network: it may import `newheel-schemas`,
//! `newheel-core` and the format libraries (toml, urdf-rs, mcap, plotters),
//! and must never import zenoh, tokio or clap.

pub mod description;
pub mod fleet;
pub mod plot;
pub mod record;
pub mod trace;
pub mod urdf;
