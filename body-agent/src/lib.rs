//! # newheel-body-agent: one agent per robot
//!
//! It auto-discovers the robot's wheels (liveliness tokens with history,
//! then each wheel's info), builds the kinematic model from what they
//! advertise, picks the motion mode from their failure flags, runs the
//! control tick (planner → mode projection → IK → setpoints, FK odometry),
//! and reconfigures on every join, leave, loss, failure and ejection with
//! no restart. Any Zenoh peer can command it and query its status.
//!
//! Layout:
//! - [`roster`] — the book of wheels: tokens, admission and validation.
//! - [`core`] — the state machine: events in, actions out, time passed in;
//!   reconfiguration, watchdog and the control tick.
//! - [`commands`] — operator commands, validated before anything changes.
//! - [`detection`] — automatic failure detection (the wheels' and the
//!   body's own detectors) and adaptation, with `auto_eject`.
//! - [`status`] — the robot's status.
//! - [`agent`] — the Zenoh shell: `run(config, session, shutdown)`.
//! - [`args`] — the command line.

pub mod agent;
pub mod args;
pub mod commands;
pub mod core;
pub mod detection;
pub mod roster;
pub mod status;

pub use agent::{BodyAgentConfig, run};
pub use core::{BodyAction, BodyConfig, BodyCore, BodyEvent};
pub use detection::DetectionRecord;
