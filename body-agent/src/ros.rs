//! The body's ROS 2 face, pure: what the body knows (its status, its model,
//! its mode's centre) as the ROS messages of `/<ns>/odom`, `/<ns>/tf`,
//! `/<ns>/tf_static`, `/<ns>/joint_states` and `/diagnostics`, and a ROS
//! `cmd_vel` as the same [`DriveCommand`] that `newheel/<robot>/cmd_vel`
//! carries. No control logic: the body core decides, this only translates.
//! The Zenoh side (keys, tokens, attachments) is a shell around it.
//!
//! Frames follow REP-105: `odom` → `base_link` → one `<wheel>_mount` per
//! module (static); `--ros-frame-prefix` prefixes every frame id. ROS
//! twists are `base_link`'s, in its own frame; newheel's drive commands are
//! the velocity of the mode's centre, so the conversion is here.

use std::collections::BTreeMap;

use nalgebra::Vector2;
use newheel_core::model::RobotModel;
use newheel_formats::urdf::{DRIVE_JOINT_SUFFIX, STEER_JOINT_SUFFIX};
use newheel_schemas::ros2::msg::{
    Covariance, DiagnosticArray, DiagnosticStatus, Header, JointState, KeyValue, Odometry, Pose,
    PoseWithCovariance, Quaternion, TfMessage, Time, Transform, TransformStamped, Twist,
    TwistWithCovariance, Vector3, level,
};
use newheel_schemas::{DriveCommand, RangeError, RobotStatus, Validate, WheelId};

/// How the face names things.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RosNames {
    /// The node's namespace, e.g. `/r1`.
    pub namespace: String,
    /// Prefixed to every frame id (empty by default).
    pub frame_prefix: String,
}

/// Variance floor of the odometry's pose and twist, m² or rad² (a fit
/// with no residual is still not perfect).
pub const VARIANCE_FLOOR: f64 = 1e-4;

/// The 6×6 pose covariance of ROS from the status's fused x, y, yaw
/// upper triangle (xx, xy, xθ, yy, yθ, θθ) over [`VARIANCE_FLOOR`]; z,
/// roll and pitch are not estimated (1e6).
fn fused_pose_covariance(c: [f64; 6]) -> Covariance {
    let mut cov = Covariance::diagonal([
        VARIANCE_FLOOR,
        VARIANCE_FLOOR,
        1e6,
        1e6,
        1e6,
        VARIANCE_FLOOR,
    ]);
    let [xx, xy, xt, yy, yt, tt] = c;
    for (r, k, v) in [
        (0, 0, xx),
        (0, 1, xy),
        (0, 5, xt),
        (1, 1, yy),
        (1, 5, yt),
        (5, 5, tt),
    ] {
        let v = if v.is_finite() { v } else { 1e6 };
        cov.0[r * 6 + k] += v;
        if r != k {
            cov.0[k * 6 + r] += v;
        }
    }
    cov
}

/// The face's state: each drive joint's integrated angle.
#[derive(Debug, Clone)]
pub struct RosFace {
    names: RosNames,
    drive_angle: BTreeMap<WheelId, f64>,
    last_t: Option<f64>,
}

impl RosFace {
    /// A face with `names`.
    pub fn new(names: RosNames) -> Self {
        RosFace {
            names,
            drive_angle: BTreeMap::new(),
            last_t: None,
        }
    }

    /// A topic in the node's namespace, fully qualified.
    pub fn topic(&self, name: &str) -> String {
        let ns = self.names.namespace.trim_end_matches('/');
        format!("{ns}/{name}")
    }

    /// A frame id with the prefix.
    pub fn frame(&self, name: &str) -> String {
        format!("{}{name}", self.names.frame_prefix)
    }

    fn header(&self, stamp: Time, frame: &str) -> Header {
        Header {
            stamp,
            frame_id: self.frame(frame),
        }
    }

    /// A ROS `cmd_vel` (`base_link`'s twist) as the drive command for a
    /// mode whose centre is at `centre` (body frame, m).
    ///
    /// # Errors
    ///
    /// The twist is out of range or not finite.
    pub fn cmd_vel(&self, twist: &Twist, centre: Vector2<f64>) -> Result<DriveCommand, RangeError> {
        twist.validate()?;
        let w = twist.angular.z;
        Ok(DriveCommand {
            vx: twist.linear.x - w * centre.y,
            vy: twist.linear.y + w * centre.x,
            wz: w,
            duration: None,
        })
    }

    /// `odom` → `base_link` with the status's pose and twist; the pose's
    /// covariance is the fused odometry's (wheels and gyros) over the
    /// floor, the twist's grows with the wheels' forward-kinematics
    /// residuals.
    pub fn odometry(&self, st: &RobotStatus, stamp: Time) -> Odometry {
        let online: Vec<f64> = st
            .wheels
            .iter()
            .filter(|w| w.online)
            .map(|w| w.residual)
            .collect();
        let mean_sq = if online.is_empty() {
            1.0
        } else {
            online.iter().map(|r| r * r).sum::<f64>() / online.len() as f64
        };
        let var = VARIANCE_FLOOR + mean_sq;
        // z, roll and pitch are not estimated: a large variance says so.
        let cov = Covariance::diagonal([var, var, 1e6, 1e6, 1e6, var]);
        let pose_cov = fused_pose_covariance(st.pose_covariance);
        Odometry {
            header: self.header(stamp, "odom"),
            child_frame_id: self.frame("base_link"),
            pose: PoseWithCovariance {
                pose: Pose {
                    position: Vector3 {
                        x: st.pose.x,
                        y: st.pose.y,
                        z: 0.0,
                    },
                    orientation: Quaternion::yaw(st.pose.theta),
                },
                covariance: pose_cov,
            },
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: Vector3 {
                        x: st.twist.vx,
                        y: st.twist.vy,
                        z: 0.0,
                    },
                    angular: Vector3 {
                        x: 0.0,
                        y: 0.0,
                        z: st.twist.wz,
                    },
                },
                covariance: cov,
            },
        }
    }

    /// `odom` → `base_link`.
    pub fn tf(&self, st: &RobotStatus, stamp: Time) -> TfMessage {
        TfMessage {
            transforms: vec![TransformStamped {
                header: self.header(stamp, "odom"),
                child_frame_id: self.frame("base_link"),
                transform: Transform {
                    translation: Vector3 {
                        x: st.pose.x,
                        y: st.pose.y,
                        z: 0.0,
                    },
                    rotation: Quaternion::yaw(st.pose.theta),
                },
            }],
        }
    }

    /// `base_link` → `<wheel>_mount` for every wheel of `model`.
    pub fn tf_static(&self, model: &RobotModel, stamp: Time) -> TfMessage {
        let transforms = model
            .wheels()
            .iter()
            .map(|w| TransformStamped {
                header: self.header(stamp, "base_link"),
                child_frame_id: self.frame(&format!("{}_mount", w.id)),
                transform: Transform {
                    translation: Vector3 {
                        x: w.mount.x,
                        y: w.mount.y,
                        z: 0.0,
                    },
                    rotation: Quaternion::yaw(w.mount.yaw),
                },
            })
            .collect();
        TfMessage { transforms }
    }

    /// Each online wheel of `model`: its steering joint (the heading
    /// relative to the mount) and its drive joint (angle integrated from
    /// the rim speed over the radius, and its rate), at status time `t` s.
    pub fn joint_states(
        &mut self,
        st: &RobotStatus,
        model: &RobotModel,
        t: f64,
        stamp: Time,
    ) -> JointState {
        let dt = self.last_t.map_or(0.0, |l| (t - l).clamp(0.0, 1.0));
        self.last_t = Some(t);
        let mut js = JointState {
            header: self.header(stamp, ""),
            ..JointState::default()
        };
        for w in st.wheels.iter().filter(|w| w.online) {
            let Some(radius) = model
                .wheels()
                .iter()
                .find(|m| m.id == w.id)
                .map(|m| m.limits.radius)
            else {
                continue;
            };
            let rate = w.speed / radius;
            let angle = self.drive_angle.entry(w.id.clone()).or_insert(0.0);
            *angle += rate * dt;
            let steer = newheel_core::geom::wrap_angle(w.heading - w.mount.yaw);
            js.name.push(format!("{}{STEER_JOINT_SUFFIX}", w.id));
            js.position.push(steer);
            js.velocity.push(0.0);
            js.name.push(format!("{}{DRIVE_JOINT_SUFFIX}", w.id));
            js.position.push(*angle);
            js.velocity.push(rate);
        }
        js
    }

    /// One status per wheel (OK, WARN when a motor failed, ERROR when both
    /// did or it is offline or its ejection is advised) and one for the
    /// body (mode, DOF; ERROR when immobile).
    pub fn diagnostics(&self, st: &RobotStatus, stamp: Time) -> DiagnosticArray {
        let robot = st.robot.as_str();
        let mut status = vec![DiagnosticStatus {
            level: if st.dof == 0 { level::ERROR } else { level::OK },
            name: format!("{robot}/body"),
            message: format!("mode {} with {} DOF", st.mode.as_str(), st.dof),
            hardware_id: robot.to_owned(),
            values: vec![
                kv("mode", st.mode.as_str()),
                kv("dof", &st.dof.to_string()),
                kv(
                    "ejected",
                    &st.ejected
                        .iter()
                        .map(|w| w.as_str())
                        .collect::<Vec<_>>()
                        .join(","),
                ),
            ],
        }];
        for w in &st.wheels {
            let eject = st.eject_recommended.contains(&w.id);
            let (lvl, msg) = match (w.online, w.steer_failed, w.drive_failed) {
                (false, _, _) => (level::ERROR, "offline".to_owned()),
                (true, true, true) => (level::ERROR, "steering and drive failed".to_owned()),
                (true, true, false) => (level::WARN, "steering failed".to_owned()),
                (true, false, true) => (level::WARN, "drive failed".to_owned()),
                (true, false, false) => (level::OK, "ok".to_owned()),
            };
            let (lvl, msg) = if eject {
                (level::ERROR, format!("{msg}; ejection recommended"))
            } else {
                (lvl, msg)
            };
            status.push(DiagnosticStatus {
                level: lvl,
                name: format!("{robot}/{}", w.id),
                message: msg,
                hardware_id: w.id.to_string(),
                values: vec![
                    kv("online", &w.online.to_string()),
                    kv("steer_failed", &w.steer_failed.to_string()),
                    kv("drive_failed", &w.drive_failed.to_string()),
                    kv("residual_mps", &format!("{:.4}", w.residual)),
                ],
            });
        }
        DiagnosticArray {
            header: self.header(stamp, ""),
            status,
        }
    }
}

fn kv(key: &str, value: &str) -> KeyValue {
    KeyValue {
        key: key.to_owned(),
        value: value.to_owned(),
    }
}

#[cfg(test)]
mod tests;
