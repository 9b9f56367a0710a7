//! Planar geometry on the wire. Frames and units follow ROS REP-103:
//! x forward, y left, z up, yaw counter-clockwise, metres, radians, seconds.

use serde::{Deserialize, Serialize};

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
