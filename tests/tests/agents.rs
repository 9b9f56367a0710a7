//! Wheel and body agents over real Zenoh sessions on loopback:
//! plug-and-play discovery, live reconfiguration, multi-robot isolation,
//! remote commands from a plain session, and wheels stopping when their
//! body vanishes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use newheel_schemas::{
    Command, CommandReply, Coupling, DriveCommand, ErrorCode, GotoCommand, Mount, RobotId, WheelId,
    WheelState, WireFormat, keys,
};
use newheel_tests::net::{
    Hub, command, online, put_coupling, send_raw, spawn_body, spawn_body_process, spawn_wheel,
    spawn_wheel_process, wait_status, within,
};

const SQUARE: [(f64, f64, f64); 4] = [
    (0.3, 0.3, 0.0),
    (-0.3, 0.3, 0.0),
    (-0.3, -0.3, 0.0),
    (0.3, -0.3, 0.0),
];

fn drive(vx: f64, vy: f64, wz: f64) -> Command {
    Command::Drive(DriveCommand {
        vx,
        vy,
        wz,
        duration: None,
    })
}

fn acked(r: &CommandReply) -> bool {
    matches!(r, CommandReply::Ack { .. })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plug_and_play_join_leave_and_crash() {
    let hub = Hub::start().await;
    let s = &hub.session;
    // Two wheels before the body, two after: order does not matter.
    let w1 = spawn_wheel(&hub, "w1", "pp", SQUARE[0]).await;
    let w2 = spawn_wheel(&hub, "w2", "pp", SQUARE[1]).await;
    let _body = spawn_body(&hub, "pp").await;
    let w3 = spawn_wheel(&hub, "w3", "pp", SQUARE[2]).await;
    // w4 is a child process, to be killed without goodbye.
    let mut w4 = spawn_wheel_process(&hub, "w4", "pp", SQUARE[3]);
    let st = wait_status(s, "pp", "4 wheels online", |st| online(st).len() == 4).await;
    for (w, m) in ["w1", "w2", "w3", "w4"].iter().zip(SQUARE) {
        let got = st
            .wheels
            .iter()
            .find(|x| x.id.as_str() == *w)
            .unwrap()
            .mount;
        assert_eq!((got.x, got.y, got.yaw), m, "{w} mount as advertised");
    }
    assert_eq!(st.dof, 3);

    // A fifth wheel joins.
    let w5 = spawn_wheel(&hub, "w5", "pp", (0.0, 0.45, 0.0)).await;
    wait_status(s, "pp", "5 wheels", |st| online(st).len() == 5).await;
    // It leaves gracefully.
    w5.stop().await;
    wait_status(s, "pp", "back to 4", |st| {
        st.wheels.len() == 4 && online(st).len() == 4
    })
    .await;

    // Drive, then kill w4 abruptly: the body reconfigures and drives on.
    assert!(acked(
        &command(s, "pp", &drive(0.3, 0.0, 0.0), WireFormat::Postcard).await
    ));
    wait_status(s, "pp", "moving", |st| st.twist.vx > 0.2).await;
    let _ = w4.0.kill();
    let _ = w4.0.wait();
    let st = wait_status(s, "pp", "w4 gone", |st| {
        !st.wheels.iter().any(|w| w.id.as_str() == "w4")
    })
    .await;
    assert_eq!(online(&st), vec!["w1", "w2", "w3"]);
    // Still driving with the other three.
    let st = wait_status(s, "pp", "moving on 3 wheels", |st| {
        st.twist.vx > 0.2 && st.pose.x > 0.1
    })
    .await;
    assert_eq!(st.dof, 3);
    drop((w1, w2, w3));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn moving_a_wheel_between_robots_reconfigures_both_without_crosstalk() {
    let hub = Hub::start().await;
    let s = &hub.session;
    let _a = spawn_body(&hub, "ra").await;
    let _b = spawn_body(&hub, "rb").await;
    let mut wheels = Vec::new();
    for (k, m) in SQUARE.iter().enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("a{k}"), "ra", *m).await);
    }
    for (k, m) in SQUARE.iter().take(3).enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("b{k}"), "rb", *m).await);
    }
    wait_status(s, "ra", "A has 4", |st| online(st).len() == 4).await;
    wait_status(s, "rb", "B has 3", |st| online(st).len() == 3).await;
    assert!(acked(
        &command(s, "ra", &drive(0.2, 0.0, 0.0), WireFormat::Postcard).await
    ));
    assert!(acked(
        &command(s, "rb", &drive(0.0, 0.2, 0.0), WireFormat::Json).await
    ));

    // Move a3 from A to B, at B's free corner.
    put_coupling(
        s,
        "a3",
        &Coupling {
            robot: Some(RobotId::new("rb").unwrap()),
            mount: Mount {
                x: 0.3,
                y: -0.3,
                yaw: 0.0,
            },
        },
    )
    .await;
    let sa = wait_status(s, "ra", "A down to 3", |st| {
        st.wheels.len() == 3 && online(st).len() == 3
    })
    .await;
    let sb = wait_status(s, "rb", "B up to 4", |st| online(st).len() == 4).await;
    assert!(!sa.wheels.iter().any(|w| w.id.as_str() == "a3"));
    assert!(sb.wheels.iter().any(|w| w.id.as_str() == "a3" && w.online));
    // Both keep driving.
    wait_status(s, "ra", "A drives", |st| st.twist.vx > 0.15).await;
    wait_status(s, "rb", "B drives", |st| st.twist.vy > 0.15).await;

    // Nothing crosses: no setpoint or state for a3 on A's keys any more.
    let spy = within("spy", s.declare_subscriber("newheel/ra/wheel/a3/**"))
        .await
        .unwrap();
    let crossed = tokio::time::timeout(Duration::from_millis(600), spy.recv_async()).await;
    assert!(
        crossed.is_err(),
        "a message for a3 still flows on robot A: {:?}",
        crossed.map(|s| s.map(|s| s.key_expr().to_string()))
    );
    // And a3 receives B's setpoints (its state tracks B's sequence).
    let states = within(
        "a3 state on B",
        s.declare_subscriber(keys::wheel_state(
            &RobotId::new("rb").unwrap(),
            &WheelId::new("a3").unwrap(),
        )),
    )
    .await
    .unwrap();
    let sample = within("a3 state", states.recv_async()).await.unwrap();
    let state: WheelState = newheel_net::decode_sample(&sample).unwrap();
    assert!(state.setpoint_seq > 0 && !state.holding, "{state:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn plain_zenoh_session_commands_in_json_and_postcard() {
    let hub = Hub::start().await;
    let s = &hub.session;
    let _body = spawn_body(&hub, "rc").await;
    let mut wheels = Vec::new();
    for (k, m) in SQUARE.iter().enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("w{k}"), "rc", *m).await);
    }
    wait_status(s, "rc", "4 wheels", |st| online(st).len() == 4).await;

    // JSON, as any language would send it.
    let json = br#"{"goto": {"x": 0.5, "y": 0.0, "theta": 0.0}}"#.to_vec();
    let r = send_raw(s, "rc", json, zenoh::bytes::Encoding::APPLICATION_JSON).await;
    assert!(acked(&r), "{r:?}");
    wait_status(s, "rc", "goal set", |st| {
        st.goal.is_some_and(|g| g.x == 0.5)
    })
    .await;
    // Postcard.
    let r = command(
        s,
        "rc",
        &Command::Goto(GotoCommand {
            x: 0.4,
            y: 0.1,
            theta: 0.2,
        }),
        WireFormat::Postcard,
    )
    .await;
    assert!(acked(&r));
    let before = wait_status(s, "rc", "new goal", |st| {
        st.goal.is_some_and(|g| g.x == 0.4)
    })
    .await;

    // Malformed and out-of-range commands: an error reply, nothing changes.
    let garbage = send_raw(
        s,
        "rc",
        vec![0xff, 0x00, 0x13],
        zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM,
    )
    .await;
    assert!(
        matches!(
            garbage,
            CommandReply::Error {
                code: ErrorCode::Malformed,
                ..
            }
        ),
        "{garbage:?}"
    );
    let bad_json = send_raw(
        s,
        "rc",
        br#"{"goto": {"x": "far"}}"#.to_vec(),
        zenoh::bytes::Encoding::APPLICATION_JSON,
    )
    .await;
    assert!(matches!(
        bad_json,
        CommandReply::Error {
            code: ErrorCode::Malformed,
            ..
        }
    ));
    let too_fast = command(s, "rc", &drive(100.0, 0.0, 0.0), WireFormat::Json).await;
    assert!(matches!(
        too_fast,
        CommandReply::Error {
            code: ErrorCode::OutOfRange,
            ..
        }
    ));
    let unknown = send_raw(
        s,
        "rc",
        br#"{"eject": {"wheel": "nope"}}"#.to_vec(),
        zenoh::bytes::Encoding::APPLICATION_JSON,
    )
    .await;
    assert!(matches!(
        unknown,
        CommandReply::Error {
            code: ErrorCode::UnknownWheel,
            ..
        }
    ));
    let after = wait_status(s, "rc", "status", |_| true).await;
    assert_eq!(after.goal, before.goal);
    assert_eq!(after.mode, before.mode);
    assert_eq!(online(&after).len(), 4);

    // The status queryable answers JSON when asked.
    let replies = within("json status", s.get("newheel/rc/status?format=json"))
        .await
        .unwrap();
    let reply = within("json status reply", replies.recv_async())
        .await
        .unwrap();
    let sample = reply.result().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&sample.payload().to_bytes()).unwrap();
    for field in [
        "robot",
        "mode",
        "dof",
        "icr",
        "pose",
        "twist",
        "goal",
        "goal_reached",
        "wheels",
        "faults",
    ] {
        assert!(v.get(field).is_some(), "status JSON lacks {field}: {v}");
    }
    assert_eq!(v["wheels"][0]["online"], true);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
/// Every wheel holds (drive stopping, steering held) and then stands when
/// its body is killed. That it does so within its setpoint lifetime is
/// the controller's unit test (`expired_setpoint_stops_drive_and_holds_
/// steering`, with time injected); how soon on a real machine is
/// `newheel-bench failsafe`'s figure.
async fn wheels_stop_when_the_body_vanishes() {
    let hub = Hub::start().await;
    let s = &hub.session;
    let mut body = spawn_body_process(&hub, "rv", &[]);
    let mut wheels = Vec::new();
    for (k, m) in SQUARE.iter().enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("v{k}"), "rv", *m).await);
    }
    wait_status(s, "rv", "4 wheels", |st| online(st).len() == 4).await;
    assert!(acked(
        &command(s, "rv", &drive(0.4, 0.0, 0.0), WireFormat::Postcard).await
    ));
    wait_status(s, "rv", "moving", |st| st.twist.vx > 0.3).await;

    let states = within(
        "state spy",
        s.declare_subscriber("newheel/rv/wheel/*/state"),
    )
    .await
    .unwrap();
    let _ = body.0.kill();
    let _ = body.0.wait();
    let mut stopped = std::collections::HashSet::new();
    while stopped.len() < 4 {
        let sample = within("wheel states after the body died", states.recv_async())
            .await
            .unwrap();
        let id = sample
            .key_expr()
            .as_str()
            .split('/')
            .nth(3)
            .unwrap()
            .to_owned();
        let st: WheelState = newheel_net::decode_sample(&sample).unwrap();
        if st.holding && st.speed.abs() < 1e-2 {
            stopped.insert(id);
        }
    }
    // Stopped for good: the next states all stand still.
    for _ in 0..8 {
        let sample = within("wheel states", states.recv_async()).await.unwrap();
        let st: WheelState = newheel_net::decode_sample(&sample).unwrap();
        assert!(st.holding && st.speed.abs() < 1e-2, "{st:?}");
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_or_duplicate_announcements_are_refused_and_the_robot_keeps_running() {
    let hub = Hub::start().await;
    let s = &hub.session;
    let _body = spawn_body(&hub, "rd").await;
    let mut wheels = Vec::new();
    for (k, m) in SQUARE.iter().enumerate() {
        wheels.push(spawn_wheel(&hub, &format!("w{k}"), "rd", *m).await);
    }
    wait_status(s, "rd", "4 wheels", |st| online(st).len() == 4).await;
    // Same id as w0 from another process, elsewhere on the body.
    let dup = spawn_wheel(&hub, "w0", "rd", (0.0, 0.0, 0.0)).await;
    // A new wheel on w1's spot.
    let clash = spawn_wheel(&hub, "w9", "rd", SQUARE[1]).await;
    assert!(acked(
        &command(s, "rd", &drive(0.2, 0.0, 0.0), WireFormat::Postcard).await
    ));
    let st = wait_status(s, "rd", "both refused, still driving", |st| {
        st.twist.vx > 0.15
            && st
                .faults
                .iter()
                .filter(|f| f.message.contains("refused"))
                .count()
                >= 2
    })
    .await;
    assert_eq!(online(&st), vec!["w0", "w1", "w2", "w3"]);
    let w0 = st.wheels.iter().find(|w| w.id.as_str() == "w0").unwrap();
    assert_eq!(
        (w0.mount.x, w0.mount.y),
        (SQUARE[0].0, SQUARE[0].1),
        "the first w0 keeps its place"
    );
    drop((dup, clash));
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_second_body_for_the_same_robot_is_refused() {
    let hub = Hub::start().await;
    let first = spawn_body(&hub, "r2").await;
    wait_status(&hub.session, "r2", "first body up", |_| true).await;
    let second = spawn_body(&hub, "r2").await;
    let err = second
        .result()
        .await
        .expect_err("the second body must refuse to run");
    assert!(
        format!("{err:#}").contains("already has a body agent"),
        "{err:#}"
    );
    // The first one still answers.
    wait_status(&hub.session, "r2", "first body still up", |_| true).await;
    first.stop().await;
}
