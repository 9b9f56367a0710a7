//! # newheel-body-agent: one agent per robot
//!
//! It auto-discovers the robot's wheels (liveliness tokens with history,
//! then each wheel's info), builds the kinematic model from what they
//! advertise, picks the motion mode from their failure flags, runs the
//! control tick (planner → mode projection → IK → setpoints, FK odometry),
//! and reconfigures on every join, leave, loss, failure and ejection with
//! no restart. Any Zenoh peer can command it and query its status.
//!
//! Layout: a pure state machine ([`core`]) of four owned parts, and a thin
//! Zenoh shell. Everything but [`agent`], [`wiring`], [`ros_shell`] and [`args`] is
//! synchronous with time passed in and must never import zenoh or tokio.
//! - [`event`] — [`BodyEvent`] in, [`BodyAction`] out.
//! - [`config`] — [`BodyConfig`], the tuning.
//! - [`core`] — [`BodyCore`]: the rules that join the parts, the election
//!   and the control tick.
//! - [`discovery`] and [`roster`] — the book of wheels: tokens, info
//!   fetches and their back-off, admission, state ordering, the watchdog.
//! - [`intent`] — goal, drive and teleop: the twist each tick asks for.
//! - [`reconfig`] — model, mode, control core and odometry.
//! - [`faults`] — the fault log, detections and refusal counts.
//! - [`detect`] — the body's own failure detectors; [`adapt`] — what the
//!   body does about a failure, however it was found.
//! - [`commands`] — operator commands, validated before anything changes.
//! - [`status`] — the robot's status.
//! - [`ros`] — the ROS 2 face's translation, pure: status and model to
//!   odom, tf, joint_states and diagnostics; a ROS `cmd_vel` to a drive
//!   command; [`ros_shell`] is its Zenoh shell (`--ros2`): rmw_zenoh's
//!   keys, graph tokens and attachments.
//! - [`agent`] — the Zenoh shell: `run(config, session, shutdown)`, a
//!   merged event stream and one `perform` per action; [`wiring`] declares
//!   what it listens on.
//! - [`args`] — the command line.

pub mod adapt;
pub mod agent;
pub mod args;
pub mod commands;
pub mod config;
pub mod core;
pub mod detect;
pub mod discovery;
pub mod event;
pub mod faults;
mod fusion;
pub mod intent;
pub mod reconfig;
pub mod ros;
pub mod ros_shell;
pub mod roster;
pub mod status;
mod watchdog;
pub mod wiring;

pub use agent::{BodyAgentConfig, run};
pub use core::{BodyConfig, BodyCore};
pub use event::{BodyAction, BodyEvent};
pub use faults::DetectionRecord;
