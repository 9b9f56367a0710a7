//! A robot's status (`newheel/<robot>/status`: a queryable, and published at
//! 10 Hz).

use serde::{Deserialize, Serialize};

use crate::bounds::{self, MAX_LIST, MAX_SPEED_MPS, MAX_WHEELS, RangeError, Validate};
use crate::command::{ModeRequest, MotionMode};
use crate::detect::FaultDetection;
use crate::geometry::{Mount, Pose2, Twist2, Vec2};
use crate::ids::{InstanceId, RobotId, WheelId};
use crate::wheel::FailureKind;

/// Reads an `f64` that may be NaN: JSON has no NaN and serde_json writes
/// it as `null`, so in human-readable formats `null` reads back as NaN;
/// binary formats (postcard) carry NaN as it is.
fn nan_or_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    if d.is_human_readable() {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    } else {
        f64::deserialize(d)
    }
}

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
    /// Measured heading, body frame, rad; NaN until the wheel is heard from
    /// (JSON: `null`).
    #[serde(deserialize_with = "nan_or_null")]
    pub heading: f64,
    /// Measured signed rim speed, m/s.
    pub speed: f64,
    /// Commanded heading, body frame, rad; NaN while the wheel is not in
    /// the model (JSON: `null`).
    #[serde(deserialize_with = "nan_or_null")]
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
    /// For an automatic detection: who detected it, the evidence and the
    /// action taken.
    #[serde(default)]
    pub detection: Option<FaultDetection>,
}

/// What the body refused from the network since it started, by kind.
/// Each refusal is also logged, at most once a second per kind with a
/// count.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Refusals {
    /// Wheel states: undecodable, out of range, non-finite, from an
    /// instance it did not admit, or out of order.
    pub states: u64,
    /// `cmd_vel` twists: undecodable, out of range or over the limits.
    pub cmd_vel: u64,
    /// Commands answered with an error.
    pub commands: u64,
    /// Wheel announcements (tokens and infos) refused.
    pub announcements: u64,
}

/// The whole robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotStatus {
    /// Protocol version of the body agent.
    pub protocol: u16,
    /// The robot.
    pub robot: RobotId,
    /// The body agent's process: a new one means the body restarted (and
    /// its odometry with it).
    pub instance: InstanceId,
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
    /// What the body refused from the network.
    pub refused: Refusals,
    /// The front frame commands are read in while a stuck steering
    /// relocates the front (Ackermann, tricycle and dead-drag modes about
    /// a stuck wheel, paper V-B); `None` in the body frame.
    pub front: Option<FrontFrame>,
    /// Covariance of `pose` (x, y, θ), row-major upper triangle: xx, xy,
    /// xθ, yy, yθ, θθ, in m², m·rad and rad².
    pub pose_covariance: [f64; 6],
}

/// The relocated front of a constrained mode (paper V-B, Fig. 8): a
/// command's `vx` moves `origin` along `heading`, its `vy` becomes yaw
/// rate `vy / remap_radius`, and its `wz` is yaw rate as it is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FrontFrame {
    /// The new centre the front passes through, body frame, m.
    pub origin: Vec2,
    /// The front's heading, body frame, rad: parallel to the stuck wheel.
    pub heading: f64,
    /// The length that turns a lateral speed into a yaw rate, m: the
    /// distance from `origin` to the farthest wheel, so a full-scale
    /// lateral command spins that wheel at the full-scale speed.
    pub remap_radius: f64,
}

impl WheelStatus {
    fn check(&self) -> Result<(), RangeError> {
        self.mount.check("status.wheels.mount")?;
        // NaN headings mean "not heard from yet" (JSON null).
        for (f, v) in [
            ("status.wheels.heading", self.heading),
            ("status.wheels.target_heading", self.target_heading),
        ] {
            if !v.is_nan() {
                bounds::angle(f, v)?;
            }
        }
        bounds::magnitude("status.wheels.speed", self.speed, MAX_SPEED_MPS, "m/s")?;
        bounds::magnitude(
            "status.wheels.target_speed",
            self.target_speed,
            MAX_SPEED_MPS,
            "m/s",
        )?;
        bounds::finite("status.wheels.residual", self.residual)
    }
}

impl Validate for RobotStatus {
    fn validate(&self) -> Result<(), RangeError> {
        bounds::time("status.t", self.t)?;
        if self.dof > 3 {
            return Err(RangeError::Invalid {
                field: "status.dof".to_owned(),
                reason: format!("{} is not 0 to 3", self.dof),
            });
        }
        if let Some(p) = self.icr {
            bounds::finite("status.icr.x", p.x)?;
            bounds::finite("status.icr.y", p.y)?;
        }
        if let Some(f) = self.front {
            f.origin.check("status.front.origin", bounds::MAX_ICR_M)?;
            bounds::angle("status.front.heading", f.heading)?;
            bounds::finite("status.front.remap_radius", f.remap_radius)?;
        }
        for v in self.pose_covariance {
            bounds::finite("status.pose_covariance", v)?;
        }
        self.pose.check("status.pose")?;
        self.twist.check("status.twist")?;
        if let Some(g) = self.goal {
            g.check("status.goal")?;
        }
        bounds::count("status.wheels", self.wheels.len(), MAX_WHEELS)?;
        for w in &self.wheels {
            w.check()?;
        }
        bounds::count(
            "status.eject_recommended",
            self.eject_recommended.len(),
            MAX_WHEELS,
        )?;
        bounds::count("status.ejected", self.ejected.len(), MAX_WHEELS)?;
        bounds::count("status.faults", self.faults.len(), MAX_LIST)?;
        for f in &self.faults {
            bounds::time("status.faults.t", f.t)?;
            if let Some(d) = &f.detection {
                d.evidence.check("status.faults.detection.evidence")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{WireFormat, encode};
    use serde::de::DeserializeOwned;

    fn decode<T: DeserializeOwned>(bytes: &[u8], format: WireFormat) -> T {
        match format {
            WireFormat::Json => serde_json::from_slice(bytes).unwrap(),
            WireFormat::Postcard => postcard::from_bytes(bytes).unwrap(),
        }
    }

    /// Regression: a status taken before a wheel was heard from has a NaN
    /// heading; JSON wrote it as `null` and then refused to read it back
    /// (`newheel urdf ROBOT` failed right after a join).
    #[test]
    fn nan_headings_survive_json_and_postcard() {
        let w = WheelStatus {
            id: WheelId::new("w1").unwrap(),
            online: true,
            mount: Mount::default(),
            steer_failed: false,
            drive_failed: false,
            heading: f64::NAN,
            speed: 0.0,
            target_heading: f64::NAN,
            target_speed: 0.0,
            residual: 0.0,
        };
        for format in [WireFormat::Json, WireFormat::Postcard] {
            let bytes = encode(&w, format).unwrap();
            let back: WheelStatus = decode(&bytes, format);
            assert!(
                back.heading.is_nan() && back.target_heading.is_nan(),
                "{format:?}"
            );
            assert_eq!(back.id, w.id);
        }
    }
}
