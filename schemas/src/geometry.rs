//! Planar geometry on the wire. Frames and units follow ROS REP-103:
//! x forward, y left, z up, yaw counter-clockwise, metres, radians, seconds.

use serde::{Deserialize, Serialize};

use crate::bounds::{
    self, MAX_ANGLE_RAD, MAX_MOUNT_M, MAX_POSITION_M, MAX_RATE_RADPS, MAX_SPEED_MPS, RangeError,
    Validate, path,
};

/// A point or vector in a plane, metres (or metres per second where the
/// field says so).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vec2 {
    /// x, m (forward in the body frame).
    pub x: f64,
    /// y, m (left in the body frame).
    pub y: f64,
}

/// A planar pose: position in metres and heading in radians.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// Heading, rad, counter-clockwise from +x.
    pub theta: f64,
}

/// A planar body twist.
///
/// Unless a message says otherwise, (vx, vy) is the velocity of the body
/// origin expressed in the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist2 {
    /// Forward velocity, m/s.
    pub vx: f64,
    /// Leftward velocity, m/s.
    pub vy: f64,
    /// Yaw rate, rad/s, counter-clockwise.
    pub wz: f64,
}

/// Where a wheel module is mounted on a body, in the body frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Mount {
    /// Steering-axis position x, m.
    pub x: f64,
    /// Steering-axis position y, m.
    pub y: f64,
    /// Yaw of the module's zero steering angle relative to body +x, rad.
    pub yaw: f64,
}

impl Vec2 {
    /// All components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

impl Pose2 {
    /// All components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.theta.is_finite()
    }
}

impl Twist2 {
    /// The zero twist.
    pub const ZERO: Twist2 = Twist2 {
        vx: 0.0,
        vy: 0.0,
        wz: 0.0,
    };

    /// All components are finite.
    pub fn is_finite(&self) -> bool {
        self.vx.is_finite() && self.vy.is_finite() && self.wz.is_finite()
    }
}

impl Mount {
    /// All components are finite.
    pub fn is_finite(&self) -> bool {
        self.x.is_finite() && self.y.is_finite() && self.yaw.is_finite()
    }

    /// The mount position.
    pub fn position(&self) -> Vec2 {
        Vec2 {
            x: self.x,
            y: self.y,
        }
    }
}

impl Pose2 {
    /// Checks a reported pose under `prefix`: |x|, |y| ≤
    /// [`MAX_POSITION_M`], |θ| ≤ [`MAX_ANGLE_RAD`].
    ///
    /// # Errors
    ///
    /// The first field out of range.
    pub fn check(&self, prefix: &str) -> Result<(), RangeError> {
        bounds::magnitude(&path(prefix, "x"), self.x, MAX_POSITION_M, "m")?;
        bounds::magnitude(&path(prefix, "y"), self.y, MAX_POSITION_M, "m")?;
        bounds::magnitude(&path(prefix, "theta"), self.theta, MAX_ANGLE_RAD, "rad")
    }
}

impl Validate for Pose2 {
    fn validate(&self) -> Result<(), RangeError> {
        self.check("pose")
    }
}

impl Twist2 {
    /// Checks a twist under `prefix`: |vx|, |vy| ≤ [`MAX_SPEED_MPS`],
    /// |wz| ≤ [`MAX_RATE_RADPS`].
    ///
    /// # Errors
    ///
    /// The first field out of range.
    pub fn check(&self, prefix: &str) -> Result<(), RangeError> {
        bounds::magnitude(&path(prefix, "vx"), self.vx, MAX_SPEED_MPS, "m/s")?;
        bounds::magnitude(&path(prefix, "vy"), self.vy, MAX_SPEED_MPS, "m/s")?;
        bounds::magnitude(&path(prefix, "wz"), self.wz, MAX_RATE_RADPS, "rad/s")
    }
}

impl Validate for Twist2 {
    fn validate(&self) -> Result<(), RangeError> {
        self.check("twist")
    }
}

impl Mount {
    /// Checks a mount under `prefix`: |x|, |y| ≤ [`MAX_MOUNT_M`], |yaw| ≤
    /// [`MAX_ANGLE_RAD`].
    ///
    /// # Errors
    ///
    /// The first field out of range.
    pub fn check(&self, prefix: &str) -> Result<(), RangeError> {
        bounds::magnitude(&path(prefix, "x"), self.x, MAX_MOUNT_M, "m")?;
        bounds::magnitude(&path(prefix, "y"), self.y, MAX_MOUNT_M, "m")?;
        bounds::angle(&path(prefix, "yaw"), self.yaw)
    }
}

impl Vec2 {
    /// Checks a body-frame point under `prefix`: |x|, |y| ≤ `max` m.
    ///
    /// # Errors
    ///
    /// The first field out of range.
    pub fn check(&self, prefix: &str, max: f64) -> Result<(), RangeError> {
        bounds::magnitude(&path(prefix, "x"), self.x, max, "m")?;
        bounds::magnitude(&path(prefix, "y"), self.y, max, "m")
    }
}
