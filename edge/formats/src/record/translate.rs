//! From a robot's [`Event`]s to the channels newheel records and shows
//! live: topic, schema name and JSON message, the same for an MCAP file
//! ([`super::Recorder`]) and for Foxglove's live view (`newheel viz`), so
//! that a recording and the live view look the same. Pure: it keeps only
//! what it needs to derive messages (the last mode, the faults already
//! told, whether ground truth is flowing).

use newheel_schemas::record::{json_schema, schema_names};
use newheel_schemas::{ModeChange, MotionMode, Odometry, RobotId, RobotStatus, keys};
use serde::Serialize;

use super::{Event, FaultTracker, RecordError, foxglove, scene};

/// One message for one channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Message {
    /// The topic (a Zenoh key, or a recording-only one).
    pub topic: String,
    /// The schema name (`newheel.*` or `foxglove.*`).
    pub schema: &'static str,
    /// The message, JSON.
    pub data: Vec<u8>,
}

/// The JSON schema of `schema` (newheel's own or Foxglove's well-known),
/// or an open object for an unknown name.
pub fn schema_json(schema: &str) -> serde_json::Value {
    json_schema(schema)
        .or_else(|| foxglove::schema(schema))
        .unwrap_or_else(|| serde_json::json!({"type": "object"}))
}

/// Turns one robot's events into channel messages.
#[derive(Debug, Clone)]
pub struct Translator {
    robot: RobotId,
    last_mode: Option<MotionMode>,
    faults: FaultTracker,
    truth_seen: bool,
}

impl Translator {
    /// A translator for `robot`.
    pub fn new(robot: RobotId) -> Self {
        Translator {
            robot,
            last_mode: None,
            faults: FaultTracker::default(),
            truth_seen: false,
        }
    }

    /// The robot.
    pub fn robot(&self) -> &RobotId {
        &self.robot
    }

    /// The messages `event` at `t_ns` (ns) gives, appended to `out`.
    ///
    /// # Errors
    ///
    /// [`RecordError::Json`] if a message does not encode.
    pub fn messages(
        &mut self,
        t_ns: u64,
        event: &Event,
        out: &mut Vec<Message>,
    ) -> Result<(), RecordError> {
        let robot = self.robot.clone();
        match event {
            Event::Setpoint(w, sp) => put(
                out,
                keys::wheel_setpoint(&robot, w),
                schema_names::WHEEL_SETPOINT,
                sp,
            ),
            Event::State(w, st) => put(
                out,
                keys::wheel_state(&robot, w),
                schema_names::WHEEL_STATE,
                st,
            ),
            Event::Truth(pose) => {
                self.truth_seen = true;
                put(out, keys::sim_truth(&robot), schema_names::POSE2, pose)?;
                let tf = scene::transform(t_ns, &robot, pose);
                put(out, keys::viz(&robot, "tf"), foxglove::FRAME_TRANSFORM, &tf)?;
                let p = scene::pose_in_world(t_ns, pose);
                put(
                    out,
                    keys::viz(&robot, "truth_pose"),
                    foxglove::POSE_IN_FRAME,
                    &p,
                )
            }
            Event::Status(st) => self.status(t_ns, &robot, st, out),
        }
    }

    fn status(
        &mut self,
        t_ns: u64,
        robot: &RobotId,
        st: &RobotStatus,
        out: &mut Vec<Message>,
    ) -> Result<(), RecordError> {
        put(out, keys::status(robot), schema_names::ROBOT_STATUS, st)?;
        let odom = Odometry {
            t: st.t,
            pose: st.pose,
            twist: st.twist,
        };
        put(out, keys::odom(robot), schema_names::ODOMETRY, &odom)?;
        if self.last_mode != Some(st.mode) {
            let change = ModeChange {
                t: st.t,
                from: self.last_mode,
                to: st.mode,
                dof: st.dof,
                requested: st.requested_mode,
            };
            self.last_mode = Some(st.mode);
            put(
                out,
                keys::mode_events(robot),
                schema_names::MODE_CHANGE,
                &change,
            )?;
        }
        for f in self.faults.update(st) {
            put(out, keys::fault_events(robot), schema_names::FAULT, &f)?;
        }
        let p = scene::pose_in_world(t_ns, &st.pose);
        put(
            out,
            keys::viz(robot, "odom_pose"),
            foxglove::POSE_IN_FRAME,
            &p,
        )?;
        if !self.truth_seen {
            let tf = scene::transform(t_ns, robot, &st.pose);
            put(out, keys::viz(robot, "tf"), foxglove::FRAME_TRANSFORM, &tf)?;
        }
        let scene = scene::update(t_ns, st);
        put(
            out,
            keys::viz(robot, "scene"),
            foxglove::SCENE_UPDATE,
            &scene,
        )
    }
}

fn put<T: Serialize>(
    out: &mut Vec<Message>,
    topic: String,
    schema: &'static str,
    msg: &T,
) -> Result<(), RecordError> {
    let data = serde_json::to_vec(msg).map_err(|source| RecordError::Json {
        schema: schema.to_owned(),
        source,
    })?;
    out.push(Message {
        topic,
        schema,
        data,
    });
    Ok(())
}
