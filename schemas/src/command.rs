//! Commands any peer can send to a robot (`newheel/<robot>/cmd`, a
//! queryable; the command is the query payload) and their replies.
//!
//! JSON is externally tagged snake_case, for example
//! `{"goto": {"x": 5.0, "y": 5.0, "theta": 3.14}}`,
//! `{"drive": {"vx": 0.2, "vy": 0.0, "wz": 0.1}}` or `"stop"`.

use serde::{Deserialize, Serialize};

use crate::bounds::{
    self, MAX_DURATION_S, MAX_GOAL_M, MAX_ICR_M, MAX_RATE_RADPS, MAX_SPEED_MPS, RangeError,
    Validate,
};
use crate::geometry::{Twist2, Vec2};
use crate::ids::WheelId;
use crate::wheel::FailureKind;

/// The motion mode an operator asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModeRequest {
    /// Let the failure strategy pick (paper Fig. 2).
    #[default]
    Auto,
    /// Non-holonomic omnidirectional: ICR anywhere, 3 DOF.
    Omni,
    /// ICR on one wheel's axle line; lateral input becomes yaw rate.
    Ackermann,
    /// ICR on the axle line of the two rearmost wheels.
    Tricycle,
    /// ICR on the lateral line through the wheel centroid.
    Diff,
}

impl ModeRequest {
    /// Parses a mode name as typed on a command line.
    pub fn parse(s: &str) -> Option<ModeRequest> {
        match s {
            "auto" => Some(ModeRequest::Auto),
            "omni" => Some(ModeRequest::Omni),
            "ackermann" => Some(ModeRequest::Ackermann),
            "tricycle" => Some(ModeRequest::Tricycle),
            "diff" => Some(ModeRequest::Diff),
            _ => None,
        }
    }

    /// The lowercase name.
    pub fn as_str(&self) -> &'static str {
        match self {
            ModeRequest::Auto => "auto",
            ModeRequest::Omni => "omni",
            ModeRequest::Ackermann => "ackermann",
            ModeRequest::Tricycle => "tricycle",
            ModeRequest::Diff => "diff",
        }
    }
}

/// The motion model a robot is running (paper Fig. 6 and section V).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MotionMode {
    /// All three degrees of freedom.
    Omni,
    /// ICR on one wheel's axle line (a failed steering motor, or on request).
    Ackermann,
    /// ICR on the axle line of two wheels.
    Tricycle,
    /// ICR on the lateral line through the centroid.
    Diff,
    /// A wheel with a failed drive is steered along its velocity and dragged.
    SteeredDrag,
    /// A wheel with both actuators failed is dragged along its fixed heading.
    DeadDrag,
    /// Only translation along one direction is feasible (1 DOF).
    TranslateOnly,
    /// Only rotation about one point is feasible (1 DOF).
    RotateOnly,
    /// No motion is feasible.
    Immobile,
}

impl MotionMode {
    /// The lowercase name.
    pub fn as_str(&self) -> &'static str {
        match self {
            MotionMode::Omni => "omni",
            MotionMode::Ackermann => "ackermann",
            MotionMode::Tricycle => "tricycle",
            MotionMode::Diff => "diff",
            MotionMode::SteeredDrag => "steered_drag",
            MotionMode::DeadDrag => "dead_drag",
            MotionMode::TranslateOnly => "translate_only",
            MotionMode::RotateOnly => "rotate_only",
            MotionMode::Immobile => "immobile",
        }
    }
}

/// A twist command, optionally for a limited time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DriveCommand {
    /// Forward velocity of the centre of rotation, m/s, body frame.
    pub vx: f64,
    /// Leftward velocity of the centre of rotation, m/s, body frame.
    pub vy: f64,
    /// Yaw rate, rad/s.
    pub wz: f64,
    /// Stop after this many seconds; `None` keeps the twist until the next
    /// command (`stop`, another `drive`, a `goto`).
    #[serde(default)]
    pub duration: Option<f64>,
}

impl DriveCommand {
    /// The commanded twist.
    pub fn twist(&self) -> Twist2 {
        Twist2 {
            vx: self.vx,
            vy: self.vy,
            wz: self.wz,
        }
    }
}

/// Drive to a pose in the odometry frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GotoCommand {
    /// Goal x, m.
    pub x: f64,
    /// Goal y, m.
    pub y: f64,
    /// Goal heading, rad.
    pub theta: f64,
}

/// Set the motion mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeCommand {
    /// The mode.
    pub mode: ModeRequest,
    /// The centre of rotation (omni) or a point on the axle line (the
    /// constrained modes), body frame, m. `None` takes the mode's default.
    #[serde(default)]
    pub icr: Option<Vec2>,
}

/// Declare a failure, as an operator would in the paper's experiments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FailCommand {
    /// The wheel.
    pub wheel: WheelId,
    /// What failed.
    pub kind: FailureKind,
}

/// Clear a wheel's failure flags, or eject it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WheelCommand {
    /// The wheel.
    pub wheel: WheelId,
}

/// Every command a robot accepts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Command {
    /// Follow a twist.
    Drive(DriveCommand),
    /// Go to a pose.
    Goto(GotoCommand),
    /// Stop now and drop any goal.
    Stop,
    /// Set the motion mode.
    Mode(ModeCommand),
    /// Declare a failure.
    Fail(FailCommand),
    /// Clear a wheel's failure flags.
    Repair(WheelCommand),
    /// Release a wheel from the body.
    Eject(WheelCommand),
    /// Reset the odometry to a pose (the robot was put back by hand, or the
    /// simulator reset it).
    SetPose(crate::geometry::Pose2),
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// The payload could not be decoded.
    Malformed,
    /// A number is NaN, infinite or out of range.
    OutOfRange,
    /// The robot has no wheel with that id.
    UnknownWheel,
    /// The command names another robot.
    UnknownRobot,
    /// The robot cannot do this in its current state.
    Infeasible,
    /// The peer is not allowed to do this.
    Denied,
    /// The protocol versions do not match.
    Version,
    /// The robot is shedding load; try again.
    Busy,
}

/// The reply to a command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandReply {
    /// Accepted and applied.
    Ack {
        /// Human-readable detail (the resulting mode, say).
        #[serde(default)]
        detail: String,
    },
    /// Refused; nothing changed.
    Error {
        /// Machine-readable reason.
        code: ErrorCode,
        /// Human-readable reason.
        reason: String,
    },
}

impl CommandReply {
    /// An error reply.
    pub fn error(code: ErrorCode, reason: impl Into<String>) -> Self {
        CommandReply::Error {
            code,
            reason: reason.into(),
        }
    }

    /// An ack with a detail string.
    pub fn ack(detail: impl Into<String>) -> Self {
        CommandReply::Ack {
            detail: detail.into(),
        }
    }
}

impl Validate for DriveCommand {
    fn validate(&self) -> Result<(), RangeError> {
        bounds::magnitude("drive.vx", self.vx, MAX_SPEED_MPS, "m/s")?;
        bounds::magnitude("drive.vy", self.vy, MAX_SPEED_MPS, "m/s")?;
        bounds::magnitude("drive.wz", self.wz, MAX_RATE_RADPS, "rad/s")?;
        if let Some(d) = self.duration {
            bounds::positive("drive.duration", d, MAX_DURATION_S, "s")?;
        }
        Ok(())
    }
}

impl Validate for GotoCommand {
    fn validate(&self) -> Result<(), RangeError> {
        bounds::magnitude("goto.x", self.x, MAX_GOAL_M, "m")?;
        bounds::magnitude("goto.y", self.y, MAX_GOAL_M, "m")?;
        bounds::angle("goto.theta", self.theta)
    }
}

impl Validate for ModeCommand {
    fn validate(&self) -> Result<(), RangeError> {
        match self.icr {
            Some(p) => p.check("mode.icr", MAX_ICR_M),
            None => Ok(()),
        }
    }
}

impl Validate for Command {
    fn validate(&self) -> Result<(), RangeError> {
        match self {
            Command::Drive(d) => d.validate(),
            Command::Goto(g) => g.validate(),
            Command::Mode(m) => m.validate(),
            Command::SetPose(p) => {
                bounds::magnitude("set_pose.x", p.x, MAX_GOAL_M, "m")?;
                bounds::magnitude("set_pose.y", p.y, MAX_GOAL_M, "m")?;
                bounds::angle("set_pose.theta", p.theta)
            }
            Command::Stop | Command::Fail(_) | Command::Repair(_) | Command::Eject(_) => Ok(()),
        }
    }
}

impl Validate for CommandReply {
    fn validate(&self) -> Result<(), RangeError> {
        Ok(())
    }
}
