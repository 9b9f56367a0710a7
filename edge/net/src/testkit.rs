//! Test fixtures shared by the CLI's tests: loopback session pairs, a
//! fake body agent and a sample status.

use std::time::Duration;

use newheel_schemas::command::WheelCommand;
use newheel_schemas::{
    Command, CommandReply, ErrorCode, ModeRequest, MotionMode, Pose2, RobotId, RobotStatus, Twist2,
    WheelId, WheelStatus, WireFormat, keys,
};
use tokio::time::timeout;
use zenoh::Session;

use crate::query::encode_command;
use crate::{ZenohArgs, encode_payload, format_of, listening_locators, open_session};

/// Bound on every await in the tests.
pub const STEP: Duration = Duration::from_secs(10);

/// Answers `query` with `value` in `format`, on the query's own key.
pub async fn reply_value<T: serde::Serialize>(
    query: &zenoh::query::Query,
    value: &T,
    format: WireFormat,
) {
    let (payload, encoding) = encode_payload(value, format).unwrap();
    timeout(
        STEP,
        query
            .reply(query.key_expr().clone(), payload)
            .encoding(encoding),
    )
    .await
    .unwrap()
    .unwrap();
}

/// Two loopback peers: `a` listens, `b` connects to it.
pub async fn pair() -> (Session, Session) {
    let a = timeout(STEP, open_session(&ZenohArgs::loopback_test(true, vec![])))
        .await
        .unwrap()
        .unwrap();
    let locators = timeout(STEP, listening_locators(&a))
        .await
        .unwrap()
        .unwrap();
    let b = timeout(
        STEP,
        open_session(&ZenohArgs::loopback_test(false, locators)),
    )
    .await
    .unwrap()
    .unwrap();
    (a, b)
}

pub fn robot(s: &str) -> RobotId {
    RobotId::new(s).unwrap()
}

pub fn sample_status(id: &str) -> RobotStatus {
    RobotStatus {
        protocol: newheel_schemas::PROTOCOL_VERSION,
        robot: robot(id),
        t: 12.5,
        requested_mode: ModeRequest::Auto,
        mode: MotionMode::Ackermann,
        dof: 2,
        icr: Some(newheel_schemas::Vec2 { x: -0.3, y: 0.0 }),
        pose: Pose2 {
            x: 1.0,
            y: -0.5,
            theta: 0.1,
        },
        twist: Twist2 {
            vx: 0.2,
            vy: 0.0,
            wz: 0.1,
        },
        goal: Some(Pose2 {
            x: 5.0,
            y: 5.0,
            theta: 3.14,
        }),
        goal_reached: false,
        front: Some(newheel_schemas::FrontFrame {
            origin: newheel_schemas::Vec2 { x: -0.3, y: 0.0 },
            heading: 0.0,
            remap_radius: 0.6,
        }),
        pose_covariance: [1e-4, 0.0, 0.0, 1e-4, 0.0, 1e-5],
        wheels: ["w1", "w2", "w3"]
            .iter()
            .enumerate()
            .map(|(i, w)| WheelStatus {
                id: WheelId::new(*w).unwrap(),
                online: i != 2,
                mount: newheel_schemas::Mount {
                    x: 0.3,
                    y: 0.3 - 0.3 * i as f64,
                    yaw: 0.0,
                },
                steer_failed: i == 2,
                drive_failed: false,
                heading: 0.1,
                speed: 0.2,
                target_heading: 0.1,
                target_speed: 0.2,
                residual: 0.001,
            })
            .collect(),
        eject_recommended: vec![WheelId::new("w3").unwrap()],
        ejected: vec![WheelId::new("w4").unwrap()],
        faults: vec![newheel_schemas::Fault {
            t: 10.0,
            wheel: Some(WheelId::new("w3").unwrap()),
            kind: Some(newheel_schemas::FailureKind::Steer),
            message: "steering motor stalled; switching to ackermann".into(),
            detection: None,
        }],
        instance: newheel_schemas::InstanceId(0x2a),
        refused: newheel_schemas::Refusals::default(),
    }
}

/// A fake body agent: a command queryable for `id` that refuses
/// `eject` and acknowledges everything else, checking that commands
/// arrive as postcard.
pub async fn fake_body(session: &Session, id: &str) -> tokio::task::JoinHandle<()> {
    let queryable = timeout(STEP, session.declare_queryable(keys::cmd(&robot(id))))
        .await
        .unwrap()
        .unwrap();
    tokio::spawn(async move {
        while let Ok(query) = queryable.recv_async().await {
            let encoding = query.encoding().cloned().unwrap_or_default();
            let command: Command = crate::decode_query(&query).unwrap().unwrap();
            assert_eq!(
                format_of(&encoding),
                format_of(&encode_command(&command).unwrap().1)
            );
            let reply = match command {
                Command::Eject(WheelCommand { wheel }) => CommandReply::error(
                    ErrorCode::UnknownWheel,
                    format!("no wheel {wheel} on this robot"),
                ),
                Command::Mode(m) => CommandReply::ack(format!("mode {}", m.mode.as_str())),
                _ => CommandReply::ack("stopped"),
            };
            reply_value(&query, &reply, WireFormat::Postcard).await;
        }
    })
}
