//! Messages that exist only in recordings (MCAP files written by
//! `newheel record` and `sim-agent --record`), derived from the live
//! stream: the odometry part of the status, and mode changes. Faults are
//! recorded as [`crate::Fault`], one message per new fault. Their topics are
//! built in [`crate::keys`] ([`crate::keys::odom`],
//! [`crate::keys::mode_events`], [`crate::keys::fault_events`]).

use serde::{Deserialize, Serialize};

use crate::command::{ModeRequest, MotionMode};
use crate::geometry::{Pose2, Twist2};
use serde_json::{Value, json};

/// The body's odometry, taken from one [`crate::RobotStatus`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Body time, s.
    pub t: f64,
    /// Odometry pose of the body origin (odometry frame), m, m, rad.
    pub pose: Pose2,
    /// Measured body twist about the body origin, body frame, m/s, m/s, rad/s.
    pub twist: Twist2,
}

/// The motion mode in effect changed (the first status of a recording
/// counts as a change from `None`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeChange {
    /// Body time, s.
    pub t: f64,
    /// The mode before, `None` at the start of a recording.
    pub from: Option<MotionMode>,
    /// The mode now in effect.
    pub to: MotionMode,
    /// Feasible degrees of freedom in the new mode (0 to 3).
    pub dof: u8,
    /// The mode the operator asked for.
    pub requested: ModeRequest,
}

/// Schema names (MCAP `Schema.name`) of newheel's own recorded messages.
pub mod schema_names {
    /// [`crate::RobotStatus`].
    pub const ROBOT_STATUS: &str = "newheel.RobotStatus";
    /// [`crate::WheelSetpoint`].
    pub const WHEEL_SETPOINT: &str = "newheel.WheelSetpoint";
    /// [`crate::WheelState`].
    pub const WHEEL_STATE: &str = "newheel.WheelState";
    /// [`crate::Pose2`] (ground truth).
    pub const POSE2: &str = "newheel.Pose2";
    /// [`super::Odometry`].
    pub const ODOMETRY: &str = "newheel.Odometry";
    /// [`super::ModeChange`].
    pub const MODE_CHANGE: &str = "newheel.ModeChange";
    /// [`crate::Fault`].
    pub const FAULT: &str = "newheel.Fault";
}

/// A minimal JSON schema (draft 2020-12 keywords) of one of newheel's
/// messages as its JSON codec writes it: every top-level field with its
/// type and unit; nested objects are typed but not spelled out. `None` for a
/// name not in [`schema_names`].
pub fn json_schema(name: &str) -> Option<serde_json::Value> {
    use schema_names::*;
    let (desc, props) = match name {
        ROBOT_STATUS => robot_status(),
        WHEEL_SETPOINT => wheel_setpoint(),
        WHEEL_STATE => wheel_state(),
        POSE2 => return Some(pose()),
        ODOMETRY => (
            "The body's odometry, from its status",
            json!({"t": num("body time, s"), "pose": pose(), "twist": twist()}),
        ),
        MODE_CHANGE => (
            "The motion mode in effect changed",
            json!({
                "t": num("body time, s"),
                "from": {"type": ["string", "null"], "description": "the mode before"},
                "to": mode(),
                "dof": int("feasible degrees of freedom"),
                "requested": string("the mode the operator asked for")
            }),
        ),
        FAULT => fault(),
        _ => return None,
    };
    Some(json!({"title": name, "description": desc, "type": "object", "properties": props}))
}

fn num(d: &str) -> Value {
    json!({"type": "number", "description": d})
}

fn int(d: &str) -> Value {
    json!({"type": "integer", "minimum": 0, "description": d})
}

fn boolean(d: &str) -> Value {
    json!({"type": "boolean", "description": d})
}

fn string(d: &str) -> Value {
    json!({"type": "string", "description": d})
}

fn obj(d: &str) -> Value {
    json!({"type": "object", "description": d})
}

fn pose() -> Value {
    json!({"type": "object", "title": schema_names::POSE2, "properties": {
    "x": num("x, m"), "y": num("y, m"), "theta": num("heading, rad, counter-clockwise from +x")}})
}

fn twist() -> Value {
    json!({"type": "object", "title": "newheel.Twist2", "properties": {
    "vx": num("forward velocity, m/s"), "vy": num("leftward velocity, m/s"),
    "wz": num("yaw rate, rad/s")}})
}

fn mode() -> Value {
    json!({"type": "string", "description": "motion mode (snake_case)"})
}

fn failures() -> Value {
    obj("failure flags: steer_failed, steer_angle (rad), drive_failed")
}

fn instance() -> Value {
    int("the wheel process's instance id (16 hex digits in keys)")
}

/// The description and properties of `robot status`.
fn robot_status() -> (&'static str, Value) {
    (
        "A robot's status (newheel/<robot>/status)",
        json!({
            "protocol": int("protocol version"),
            "robot": string("robot id"),
            "instance": int("the body agent's instance id (16 hex digits in keys); a new one means the body restarted"),
            "t": num("body time, s"),
            "requested_mode": string("the mode the operator asked for"),
            "mode": mode(),
            "dof": int("feasible degrees of freedom, 0 to 3"),
            "icr": {"type": ["object", "null"], "description": "centre of rotation, body frame, m"},
            "pose": pose(),
            "twist": twist(),
            "goal": {"type": ["object", "null"], "description": "go-to goal (x m, y m, theta rad)"},
            "goal_reached": boolean("the last goal was reached"),
            "wheels": {"type": "array", "items": {"type": "object", "properties": {
                "id": string("wheel id"), "online": boolean("its state stream arrives"),
                "mount": obj("mount x, y (m), yaw (rad), body frame"),
                "steer_failed": boolean("steering motor failed"),
                "drive_failed": boolean("drive motor failed"),
                "heading": num("measured heading, body frame, rad"),
                "speed": num("measured rim speed, m/s"),
                "target_heading": num("commanded heading, body frame, rad"),
                "target_speed": num("commanded rim speed, m/s"),
                "residual": num("forward-kinematics residual, m/s")}}},
            "eject_recommended": {"type": "array", "items": {"type": "string"}},
            "ejected": {"type": "array", "items": {"type": "string"}},
            "faults": {"type": "array", "items": {"type": "object"}},
            "refused": {"type": "object", "description": "what the body refused from the network since it started", "properties": {
                "states": int("wheel states refused"),
                "cmd_vel": int("cmd_vel twists refused"),
                "commands": int("commands answered with an error"),
                "announcements": int("wheel announcements refused")}},
            "front": {"type": ["object", "null"], "description": "the front frame commands are read in while a stuck steering relocates it: origin (body frame, m), heading (rad), remap_radius (m: vy becomes yaw rate vy / remap_radius); null in the body frame"},
            "pose_covariance": {"type": "array", "items": {"type": "number"}, "description": "covariance of pose (x, y, theta) upper triangle: xx, xy, xtheta, yy, ytheta, thetatheta in m^2, m rad, rad^2"}
        }),
    )
}

/// The description and properties of `wheel setpoint`.
fn wheel_setpoint() -> (&'static str, Value) {
    (
        "What the body tells a wheel each tick (newheel/<robot>/wheel/<wheel>/setpoint)",
        json!({
            "instance": instance(),
            "body": int("the sending body agent's instance id (16 hex digits in keys)"),
            "seq": int("sequence number"),
            "stamp": num("body time, s"),
            "heading": num("target heading, body frame, rad"),
            "speed": num("target rim speed, m/s"),
            "heading_rate": num("feed-forward steering rate, rad/s"),
            "accel": num("feed-forward rim acceleration, m/s^2"),
            "force": num("feed-forward drive force, N"),
            "lifetime": num("validity from arrival, s (0: the wheel's default)")
        }),
    )
}

/// The description and properties of `wheel state`.
fn wheel_state() -> (&'static str, Value) {
    (
        "What a wheel reports (newheel/<robot>/wheel/<wheel>/state)",
        json!({
            "instance": instance(),
            "seq": int("sequence number"),
            "stamp": num("wheel time, s"),
            "heading": num("measured heading, body frame, rad"),
            "speed": num("measured rim speed, m/s"),
            "heading_rate": num("measured steering rate, rad/s"),
            "current": num("drive current, A"),
            "setpoint_seq": int("seq of the setpoint tracked"),
            "holding": boolean("the setpoint expired"),
            "failures": failures(),
            "info_rev": int("revision of the wheel's info"),
            "refused": int("setpoints refused since the agent started"),
            "hw_ignored": int("messages the hardware bus ignored since start (malformed, wrong length, unknown id)"),
            "yaw_rate": {"type": ["number", "null"], "description": "the body's yaw rate the module's gyro implies (gyro minus steering rate), rad/s; null without a gyro"}
        }),
    )
}

/// The description and properties of `fault`.
fn fault() -> (&'static str, Value) {
    (
        "A fault the robot noticed, and what it did",
        json!({
            "t": num("body time, s"),
            "wheel": {"type": ["string", "null"], "description": "wheel id"},
            "kind": {"type": ["string", "null"], "description": "steer, drive or both"},
            "message": string("what happened and why"),
            "detection": {
                "type": ["object", "null"],
                "description": "for an automatic detection: who found it (by: wheel or body), the evidence (detector, value, threshold, persisted_s) and the action taken (mode_before, mode_after, drag_strategy, eject_recommended, ejected)",
                "properties": {
                    "by": string("wheel or body"),
                    "evidence": {"type": "object", "properties": {
                        "detector": string("which detector fired"),
                        "value": num("the signal when it fired, in the detector's unit"),
                        "threshold": num("the threshold it crossed"),
                        "persisted_s": num("how long it stayed past it, s")}},
                    "action": {"type": "object", "properties": {
                        "mode_before": mode(),
                        "mode_after": mode(),
                        "drag_strategy": boolean("a dragged wheel's load is shared"),
                        "eject_recommended": boolean("ejection recommended"),
                        "ejected": boolean("the wheel was ejected")}}
                }
            }
        }),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{
        FailureFlags, Fault, InstanceId, PROTOCOL_VERSION, RobotId, RobotStatus, WheelSetpoint,
        WheelState,
    };

    fn keys_match(name: &str, v: serde_json::Value) {
        let s = json_schema(name).unwrap();
        let mut want: Vec<&String> = s["properties"].as_object().unwrap().keys().collect();
        let mut got: Vec<&String> = v.as_object().unwrap().keys().collect();
        want.sort();
        got.sort();
        assert_eq!(
            got, want,
            "{name}: the schema's fields differ from the JSON"
        );
    }

    #[test]
    fn schemas_list_every_top_level_field() {
        let pose = Pose2::default();
        let status = RobotStatus {
            pose_covariance: [0.0; 6],
            front: None,
            protocol: PROTOCOL_VERSION,
            robot: RobotId::new("r1").unwrap(),
            t: 0.0,
            requested_mode: ModeRequest::Auto,
            mode: MotionMode::Omni,
            dof: 3,
            icr: None,
            pose,
            twist: Twist2::default(),
            goal: None,
            goal_reached: false,
            wheels: vec![],
            eject_recommended: vec![],
            ejected: vec![],
            faults: vec![],
            instance: InstanceId(2),
            refused: crate::Refusals::default(),
        };
        keys_match(
            schema_names::ROBOT_STATUS,
            serde_json::to_value(&status).unwrap(),
        );
        let sp = WheelSetpoint {
            instance: InstanceId(1),
            body: InstanceId(2),
            seq: 1,
            stamp: 0.0,
            heading: 0.0,
            speed: 0.0,
            heading_rate: 0.0,
            accel: 0.0,
            force: 0.0,
            lifetime: 0.1,
        };
        keys_match(
            schema_names::WHEEL_SETPOINT,
            serde_json::to_value(sp).unwrap(),
        );
        let st = WheelState {
            yaw_rate: None,
            hw_ignored: 0,
            instance: InstanceId(1),
            seq: 1,
            stamp: 0.0,
            heading: 0.0,
            speed: 0.0,
            heading_rate: 0.0,
            current: 0.0,
            setpoint_seq: 0,
            holding: false,
            failures: FailureFlags::HEALTHY,
            info_rev: 0,
            refused: 0,
        };
        keys_match(schema_names::WHEEL_STATE, serde_json::to_value(st).unwrap());
        keys_match(schema_names::POSE2, serde_json::to_value(pose).unwrap());
        let odom = Odometry {
            t: 0.0,
            pose,
            twist: Twist2::default(),
        };
        keys_match(schema_names::ODOMETRY, serde_json::to_value(odom).unwrap());
        let mc = ModeChange {
            t: 0.0,
            from: None,
            to: MotionMode::Omni,
            dof: 3,
            requested: ModeRequest::Auto,
        };
        keys_match(schema_names::MODE_CHANGE, serde_json::to_value(mc).unwrap());
        let f = Fault {
            t: 0.0,
            wheel: None,
            kind: None,
            message: String::new(),
            detection: None,
        };
        keys_match(schema_names::FAULT, serde_json::to_value(f).unwrap());
        assert!(json_schema("newheel.Nothing").is_none());
    }
}
