//! A robot's status (`newheel/<robot>/status`: a queryable, and published at
//! 10 Hz).

use serde::{Deserialize, Serialize};

use crate::command::{ModeRequest, MotionMode};
use crate::geometry::{Mount, Pose2, Twist2, Vec2};
use crate::ids::{RobotId, WheelId};
use crate::wheel::FailureKind;

/// One wheel as the body sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WheelStatus {
    /// The module id.
    pub id: WheelId,
    /// Its state stream is arriving.
    pub online: bool,
    /// Where it is mounted.
    pub mount: Mount,
    /// Its steering motor has failed.
    pub steer_failed: bool,
    /// Its drive motor has failed.
    pub drive_failed: bool,
    /// Measured heading, body frame, rad.
    pub heading: f64,
    /// Measured signed rim speed, m/s.
    pub speed: f64,
    /// Commanded heading, body frame, rad.
    pub target_heading: f64,
    /// Commanded signed rim speed, m/s.
    pub target_speed: f64,
    /// Forward-kinematics residual: how far its measured velocity is from
    /// the rigid-body fit of all wheels, m/s.
    pub residual: f64,
}

/// Something the robot noticed or did about a fault.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// Body time, s.
    pub t: f64,
    /// The wheel concerned, if any.
    #[serde(default)]
    pub wheel: Option<WheelId>,
    /// What failed, if a failure.
    #[serde(default)]
    pub kind: Option<FailureKind>,
    /// What happened and why, for people.
    pub message: String,
}

/// The whole robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotStatus {
    /// Protocol version of the body agent.
    pub protocol: u16,
    /// The robot.
    pub robot: RobotId,
    /// Body time, s.
    pub t: f64,
    /// The mode the operator asked for.
    pub requested_mode: ModeRequest,
    /// The motion mode in effect.
    pub mode: MotionMode,
    /// Feasible degrees of freedom of the body twist (0 to 3).
    pub dof: u8,
    /// The current centre of rotation, body frame, m; `None` while
    /// translating or standing still.
    pub icr: Option<Vec2>,
    /// Odometry pose of the body origin.
    pub pose: Pose2,
    /// Measured body twist about the body origin, body frame.
    pub twist: Twist2,
    /// The go-to goal, if any.
    pub goal: Option<Pose2>,
    /// The last goal was reached.
    pub goal_reached: bool,
    /// Every known wheel.
    pub wheels: Vec<WheelStatus>,
    /// Wheels the strategy recommends ejecting.
    pub eject_recommended: Vec<WheelId>,
    /// Wheels ejected from this robot (no longer part of its model).
    pub ejected: Vec<WheelId>,
    /// Recent faults and what was done about them, oldest first.
    pub faults: Vec<Fault>,
}
