//! The Foxglove scene of a robot: its frame transform, poses, and the body
//! and wheels drawn from its status.

use newheel_schemas::{Pose2, RobotId, RobotStatus};

use super::foxglove::{
    ArrowPrimitive, Color, CubePrimitive, FrameTransform, Pose, PoseInFrame, Quaternion,
    SceneEntity, SceneUpdate, TextPrimitive, Time, Vector3,
};
use super::{WORLD_FRAME, base_frame};

/// Drawn wheel radius, m (the status carries no radii).
const WHEEL_RADIUS_M: f64 = 0.1;
/// Drawn wheel width, m.
const WHEEL_WIDTH_M: f64 = 0.05;
/// Drawn body thickness, m.
const BODY_THICKNESS_M: f64 = 0.06;
/// Body margin around the wheel mounts, m.
const BODY_MARGIN_M: f64 = 0.08;

const BODY: Color = Color {
    r: 0.25,
    g: 0.45,
    b: 0.75,
    a: 0.6,
};
const WHEEL_OK: Color = Color {
    r: 0.15,
    g: 0.15,
    b: 0.15,
    a: 1.0,
};
const WHEEL_FAILED: Color = Color {
    r: 0.85,
    g: 0.15,
    b: 0.1,
    a: 1.0,
};
const WHEEL_OFFLINE: Color = Color {
    r: 0.6,
    g: 0.6,
    b: 0.6,
    a: 0.5,
};
const TARGET: Color = Color {
    r: 0.1,
    g: 0.7,
    b: 0.2,
    a: 0.9,
};

/// `world` → `<robot>/base_link` at `pose`.
pub fn transform(t_ns: u64, robot: &RobotId, pose: &Pose2) -> FrameTransform {
    FrameTransform {
        timestamp: Time::from_ns(t_ns),
        parent_frame_id: WORLD_FRAME.to_owned(),
        child_frame_id: base_frame(robot),
        translation: Vector3 {
            x: pose.x,
            y: pose.y,
            z: 0.0,
        },
        rotation: Quaternion::yaw(pose.theta),
    }
}

/// `pose` in the world frame.
pub fn pose_in_world(t_ns: u64, pose: &Pose2) -> PoseInFrame {
    PoseInFrame {
        timestamp: Time::from_ns(t_ns),
        frame_id: WORLD_FRAME.to_owned(),
        pose: Pose::planar(pose.x, pose.y, 0.0, pose.theta),
    }
}

/// The body (a slab over the wheel mounts), each wheel (a box along its
/// measured heading, with an arrow of its commanded velocity) and a label
/// with the mode, in the body frame.
pub fn update(t_ns: u64, st: &RobotStatus) -> SceneUpdate {
    let ts = Time::from_ns(t_ns);
    let frame = base_frame(&st.robot);
    let mut body = SceneEntity::new(ts, &frame, "body");
    let xs = st.wheels.iter().map(|w| w.mount.x);
    let ys = st.wheels.iter().map(|w| w.mount.y);
    let span = |v: &mut dyn Iterator<Item = f64>| {
        v.fold((0.0_f64, 0.0_f64), |(lo, hi), x| (lo.min(x), hi.max(x)))
    };
    let (x0, x1) = span(&mut xs.into_iter());
    let (y0, y1) = span(&mut ys.into_iter());
    body.cubes.push(CubePrimitive {
        pose: Pose::planar((x0 + x1) / 2.0, (y0 + y1) / 2.0, 2.0 * WHEEL_RADIUS_M, 0.0),
        size: Vector3 {
            x: x1 - x0 + 2.0 * BODY_MARGIN_M,
            y: y1 - y0 + 2.0 * BODY_MARGIN_M,
            z: BODY_THICKNESS_M,
        },
        color: BODY,
    });
    body.arrows.push(ArrowPrimitive {
        pose: Pose::planar(0.0, 0.0, 2.0 * WHEEL_RADIUS_M + BODY_THICKNESS_M, 0.0),
        shaft_length: 0.2,
        shaft_diameter: 0.03,
        head_length: 0.08,
        head_diameter: 0.07,
        color: BODY,
    });
    body.texts.push(TextPrimitive {
        pose: Pose::planar(0.0, 0.0, 0.5, 0.0),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: WHEEL_OK,
        text: format!("{} {} ({} DOF)", st.robot, st.mode.as_str(), st.dof),
    });
    let mut entities = vec![body];
    for w in &st.wheels {
        let mut e = SceneEntity::new(ts, &frame, &format!("wheel/{}", w.id));
        let color = if !w.online {
            WHEEL_OFFLINE
        } else if w.steer_failed || w.drive_failed {
            WHEEL_FAILED
        } else {
            WHEEL_OK
        };
        e.cubes.push(CubePrimitive {
            pose: Pose::planar(w.mount.x, w.mount.y, WHEEL_RADIUS_M, w.heading),
            size: Vector3 {
                x: 2.0 * WHEEL_RADIUS_M,
                y: WHEEL_WIDTH_M,
                z: 2.0 * WHEEL_RADIUS_M,
            },
            color,
        });
        if w.target_speed.abs() > 1e-3 {
            // The commanded rim velocity: along the target heading, 1 m
            // drawn per 1 m/s.
            let dir = if w.target_speed < 0.0 {
                w.target_heading + std::f64::consts::PI
            } else {
                w.target_heading
            };
            e.arrows.push(ArrowPrimitive {
                pose: Pose::planar(w.mount.x, w.mount.y, 2.0 * WHEEL_RADIUS_M + 0.02, dir),
                shaft_length: w.target_speed.abs(),
                shaft_diameter: 0.015,
                head_length: 0.05,
                head_diameter: 0.04,
                color: TARGET,
            });
        }
        entities.push(e);
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities,
    }
}
