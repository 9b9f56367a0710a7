//! What goes into the body's state machine and what comes out: every
//! network input is a [`BodyEvent`], every output a [`BodyAction`] for the
//! shell to carry out.

use newheel_schemas::{
    Command, CommandReply, DriveCommand, ErrorCode, InstanceId, RobotStatus, WheelId, WheelInfo,
    WheelSetpoint, WheelState,
};

/// An input to the body core.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyEvent {
    /// A wheel's liveliness token appeared.
    WheelAlive {
        /// The wheel.
        wheel: WheelId,
        /// Its process.
        instance: InstanceId,
    },
    /// A wheel's liveliness token vanished (graceful leave or crash).
    WheelGone {
        /// The wheel.
        wheel: WheelId,
        /// Its process.
        instance: InstanceId,
    },
    /// A wheel's info arrived.
    WheelInfo(WheelInfo),
    /// A reply to an info fetch did not decode (or was out of range).
    InfoRefused {
        /// The wheel.
        wheel: WheelId,
        /// Why.
        reason: String,
    },
    /// Fetch `attempt` of a wheel's info ended without its info.
    InfoTimeout {
        /// The wheel.
        wheel: WheelId,
        /// The process whose info was asked for.
        instance: InstanceId,
        /// Which attempt, from 1.
        attempt: u32,
    },
    /// A wheel's state arrived.
    WheelState {
        /// The wheel.
        wheel: WheelId,
        /// The state.
        state: WheelState,
    },
    /// A command arrived; the reply goes back as [`BodyAction::Reply`]
    /// with the same `id`.
    Command {
        /// The shell's handle on the query.
        id: u64,
        /// The command.
        cmd: Command,
    },
    /// A command query that did not decode; it is answered with `code`.
    BadCommand {
        /// The shell's handle on the query.
        id: u64,
        /// `malformed`, or `out_of_range` for a field out of its range.
        code: ErrorCode,
        /// Why.
        reason: String,
    },
    /// A teleop twist on `cmd_vel`.
    CmdVel(DriveCommand),
    /// Another body agent's token for this robot: the older one (the lower
    /// instance id) keeps the robot.
    OtherBody(InstanceId),
    /// Check for silent wheels now, between control ticks (the shell runs
    /// this every few ms so a frozen wheel is dropped close to its
    /// deadline).
    Watchdog,
    /// The control period elapsed.
    Tick,
}

/// What the shell must do.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyAction {
    /// Query this wheel process's info, after `delay_s`, waiting at most
    /// `timeout_s`; report [`BodyEvent::WheelInfo`] or
    /// [`BodyEvent::InfoTimeout`] with this `attempt`.
    FetchInfo {
        /// The wheel.
        wheel: WheelId,
        /// The process.
        instance: InstanceId,
        /// Which attempt, from 1.
        attempt: u32,
        /// The query's timeout, s.
        timeout_s: f64,
        /// Wait this long first, s.
        delay_s: f64,
    },
    /// Send a setpoint.
    Setpoint {
        /// The wheel.
        wheel: WheelId,
        /// The setpoint.
        setpoint: WheelSetpoint,
    },
    /// Publish this status, and answer status queries with it.
    PublishStatus(Box<RobotStatus>),
    /// Answer command `id`.
    Reply {
        /// The shell's handle on the query.
        id: u64,
        /// The answer.
        reply: CommandReply,
    },
    /// Ask the module's coupling to release it (an ejection).
    Release {
        /// The wheel.
        wheel: WheelId,
    },
    /// Another body holds the robot: stop, with this reason.
    RefuseToRun(String),
    /// Something worth an info log line happened.
    Log(String),
    /// Something worth a warning happened (a refusal, a loss).
    Warn(String),
}
