//! # newheel-wheel-agent: one agent per NeWheel module
//!
//! It announces the module on the Zenoh network (a liveliness token whose
//! key carries a per-process instance id, and an info queryable declared
//! before it: mount, radius, limits, failure flags), takes setpoints from
//! its body and runs the module's local controller against its hardware.
//!
//! Layout:
//! - [`controller`] — the local controller: steering position and drive
//!   speed loops (feed-forward + PI), rate and acceleration limits, cosine
//!   scaling, setpoint lifetime. Pure, time passed in.
//! - [`core`] — the agent's state machine (events in, actions out): coupling
//!   changes (join, leave, move), failure flags from the hardware and from
//!   the detectors, state.
//! - [`detect`] — the module's own failure detectors (steering tracking,
//!   drive stall, drive runaway, sensor dropout): threshold + persistence,
//!   pure, time passed in.
//! - [`hardware`] — the `Hardware` trait, the ideal actuator model, the
//!   simulator's interface over Zenoh, and motor controllers on CAN
//!   ([`hardware::can`]: the module's two axes and their unit conversion,
//!   pure; the bus thread and the SocketCAN / slcan transports, the only
//!   blocking I/O here).
//! - [`agent`] — the Zenoh shell: `run(config, session, shutdown)`.
//! - [`args`] — the command line.
//!
//! Must never import the CLI (`newheel-cli`), the body agent or the
//! simulator; the protocols themselves live in `newheel-can`.

pub mod agent;
pub mod args;
pub mod controller;
pub mod core;
pub mod detect;
pub mod hardware;

pub use agent::{HardwareKind, WheelAgentConfig, run};
