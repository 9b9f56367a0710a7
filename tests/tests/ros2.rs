//! The body agent's ROS 2 face, seen by a plain Zenoh session playing a
//! ROS node on rmw_zenoh's wire format: the graph tokens, odom, tf and
//! joint_states, driving with Twist and TwistStamped, the cmd_vel timeout,
//! a live robot_description, and hostile samples ignored.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use newheel_schemas::ros2::msg::{
    DiagnosticArray, Header, JointState, Odometry, StringMsg, TfMessage, Time, Twist, TwistStamped,
    Vector3, level,
};
use newheel_schemas::ros2::types::{self, RosType};
use newheel_schemas::ros2::{Attachment, data_key, decode, encode};
use newheel_tests::ChildGuard;
use newheel_tests::net::{Hub, STEP, within};
use newheel_tests::procs::{SQUARE, peer_flags, spawn, wheel};
use zenoh::Session;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

type Sub = Subscriber<FifoChannelHandler<Sample>>;

async fn sub(s: &Session, topic: &str, ty: &RosType) -> Sub {
    within("subscribing", s.declare_subscriber(data_key(0, topic, ty)))
        .await
        .unwrap()
}

/// The next sample on `sub` that decodes as `T` and satisfies `pred`.
async fn next<T: serde::de::DeserializeOwned>(
    sub: &Sub,
    what: &str,
    pred: impl Fn(&T) -> bool,
) -> (T, Sample) {
    let deadline = Instant::now() + STEP;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let Ok(Ok(s)) = tokio::time::timeout(left, sub.recv_async()).await else {
            panic!("no {what} within {STEP:?}");
        };
        if let Ok(v) = decode::<T>(&s.payload().to_bytes())
            && pred(&v)
        {
            return (v, s);
        }
    }
}

fn twist(vx: f64, vy: f64, wz: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: vx,
            y: vy,
            z: 0.0,
        },
        angular: Vector3 {
            x: 0.0,
            y: 0.0,
            z: wz,
        },
    }
}

/// Puts `msg` on `topic` as a ROS publisher would, with an attachment.
async fn ros_put<T: serde::Serialize>(s: &Session, topic: &str, ty: &RosType, msg: &T, seq: i64) {
    let att = Attachment {
        sequence: seq,
        source_time_ns: 1,
        gid: [7; 16],
    };
    s.put(data_key(0, topic, ty), encode(msg).unwrap())
        .attachment(att.to_bytes().to_vec())
        .await
        .unwrap();
}

fn body_ros(hub: &Hub, robot: &str) -> ChildGuard {
    let mut args: Vec<String> = ["--robot", robot, "--ros2"].map(String::from).to_vec();
    args.extend(peer_flags(hub));
    spawn("body-agent", &args)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_plain_zenoh_ros_node_sees_drives_and_watches_the_robot() {
    let hub = Hub::start().await;
    let s = &hub.session;
    let flags = peer_flags(&hub);
    let odom = sub(s, "/rr/odom", &types::ODOMETRY).await;
    let tf = sub(s, "/rr/tf", &types::TF_MESSAGE).await;
    let joints = sub(s, "/rr/joint_states", &types::JOINT_STATE).await;
    let desc = sub(s, "/rr/robot_description", &types::STRING).await;
    let mut wheels: Vec<ChildGuard> = SQUARE
        .iter()
        .map(|(id, m)| wheel(id, "rr", *m, &flags))
        .collect();
    let _body = body_ros(&hub, "rr");

    // The graph: the node and its entities, as `ros2 node list` sees them.
    let deadline = Instant::now() + STEP;
    loop {
        let replies = within("a graph query", s.liveliness().get("@ros2_lv/**"))
            .await
            .unwrap();
        let mut keys = Vec::new();
        while let Ok(r) = replies.recv_async().await {
            if let Ok(sample) = r.result() {
                keys.push(sample.key_expr().to_string());
            }
        }
        let has = |part: &str| keys.iter().any(|k| k.contains(part));
        if has("/NN/%/%rr/newheel_body")
            && has("/MP/%/%rr/newheel_body/%rr%odom/nav_msgs::msg::dds_::Odometry_/")
            && has("/MS/%/%rr/newheel_body/%rr%cmd_vel/geometry_msgs::msg::dds_::TwistStamped_/")
            && has(
                "/MP/%/%rr/newheel_body/%rr%robot_description/std_msgs::msg::dds_::String_/RIHS01_df668c74",
            )
        {
            break;
        }
        assert!(Instant::now() < deadline, "graph tokens missing: {keys:#?}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }

    // A description with all four wheels, odom and tf with their frames,
    // joint states with the URDF's joint names; every sample carries
    // rmw_zenoh's attachment.
    let (d, _) = next::<StringMsg>(&desc, "a robot_description with 4 wheels", |d| {
        d.data.matches("_steer_joint\"").count() == 4
    })
    .await;
    assert!(d.data.contains("w4_drive_joint"));
    // A late joiner gets it too: rmw_zenoh's TRANSIENT_LOCAL subscription
    // is an AdvancedSubscriber with history from detected publishers.
    {
        use zenoh_ext::{AdvancedSubscriberBuilderExt, HistoryConfig};
        let late = within(
            "a late subscriber",
            s.declare_subscriber(data_key(0, "/rr/robot_description", &types::STRING))
                .history(HistoryConfig::default().detect_late_publishers()),
        )
        .await
        .unwrap();
        let sample = within("the latched robot_description", late.recv_async())
            .await
            .unwrap();
        let late_d: StringMsg = decode(&sample.payload().to_bytes()).unwrap();
        assert_eq!(late_d.data, d.data);
    }
    // Diagnostics: the body and each wheel.
    let diags = sub(s, "/diagnostics", &types::DIAGNOSTIC_ARRAY).await;
    let (dg, _) = next::<DiagnosticArray>(&diags, "diagnostics", |d| d.status.len() == 5).await;
    assert_eq!(dg.status[0].name, "rr/body");
    assert!(
        dg.status[1..].iter().all(|w| w.level == level::OK),
        "{dg:?}"
    );
    let (o, sample) = next::<Odometry>(&odom, "odom", |_| true).await;
    assert_eq!(
        (o.header.frame_id.as_str(), o.child_frame_id.as_str()),
        ("odom", "base_link")
    );
    let att = Attachment::from_bytes(&sample.attachment().unwrap().to_bytes()).unwrap();
    assert!(att.sequence >= 1 && att.source_time_ns > 0);
    let (t, _) = next::<TfMessage>(&tf, "tf", |_| true).await;
    assert_eq!(t.transforms[0].child_frame_id, "base_link");
    next::<JointState>(&joints, "joint states of 4 wheels", |j| {
        j.name.len() == 8 && j.name[0] == "w1_steer_joint"
    })
    .await;

    // Drive with Twist: odom's twist follows.
    for i in 0..20 {
        ros_put(
            s,
            "/rr/cmd_vel",
            &types::TWIST,
            &twist(0.2, 0.0, 0.0),
            i + 1,
        )
        .await;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    next::<Odometry>(&odom, "odom at 0.2 m/s forward", |o| {
        (o.twist.twist.linear.x - 0.2).abs() < 0.03
    })
    .await;
    // Stopped publishing: the timeout stops the robot.
    next::<Odometry>(&odom, "odom stopped after the cmd_vel timeout", |o| {
        o.twist.twist.linear.x.abs() < 0.01
    })
    .await;

    // Hostile samples: no attachment, bad CDR, NaN. Ignored; still alive.
    s.put(
        data_key(0, "/rr/cmd_vel", &types::TWIST),
        encode(&twist(0.3, 0.0, 0.0)).unwrap(),
    )
    .await
    .unwrap();
    ros_put(
        s,
        "/rr/cmd_vel",
        &types::TWIST,
        &StringMsg { data: "x".into() },
        99,
    )
    .await;
    ros_put(
        s,
        "/rr/cmd_vel",
        &types::TWIST,
        &twist(f64::NAN, 0.0, 0.0),
        100,
    )
    .await;
    // The next 25 odometry samples (half a second at 50 Hz): still.
    for _ in 0..25 {
        let (o, _) = next::<Odometry>(&odom, "odom after hostile samples", |_| true).await;
        assert!(
            o.twist.twist.linear.x.abs() < 0.01,
            "a refused sample moved the robot: {:?}",
            o.twist
        );
    }

    // Drive with TwistStamped, sideways.
    let stamped = |i| TwistStamped {
        header: Header {
            stamp: Time { sec: i, nanosec: 0 },
            frame_id: "base_link".into(),
        },
        twist: twist(0.0, 0.15, 0.0),
    };
    for i in 0..20 {
        ros_put(
            s,
            "/rr/cmd_vel",
            &types::TWIST_STAMPED,
            &stamped(i),
            i64::from(i) + 200,
        )
        .await;
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    next::<Odometry>(&odom, "odom moving sideways", |o| {
        (o.twist.twist.linear.y - 0.15).abs() < 0.03
    })
    .await;

    // A wheel leaves: the description changes, live.
    drop(wheels.remove(3));
    let (d, _) = next::<StringMsg>(&desc, "a robot_description with 3 wheels", |d| {
        d.data.matches("_steer_joint\"").count() == 3
    })
    .await;
    assert!(!d.data.contains("w4_"), "w4 is gone");
    next::<JointState>(&joints, "joint states of 3 wheels", |j| j.name.len() == 6).await;
    // Diagnostics follow: w4 offline (ERROR) or gone from the robot.
    next::<DiagnosticArray>(&diags, "diagnostics without a healthy w4", |d| {
        let w4 = d.status.iter().find(|w| w.name == "rr/w4");
        w4.map_or(d.status.len() == 4, |w| w.level == level::ERROR)
    })
    .await;
}

/// Where ROS 2 with rmw_zenoh is installed, `ros2 topic echo` reads the
/// robot's odometry. Elsewhere it says why it skipped.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn ros2_topic_echo_reads_odom_where_ros_is_installed() {
    let has_ros = std::process::Command::new("ros2")
        .arg("--help")
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_ros || std::env::var("RMW_IMPLEMENTATION").ok().as_deref() != Some("rmw_zenoh_cpp") {
        eprintln!(
            "skipped: no ROS 2 here (needs `ros2` on PATH and RMW_IMPLEMENTATION=rmw_zenoh_cpp)"
        );
        return;
    }
    let hub = Hub::start().await;
    let flags = peer_flags(&hub);
    let _wheels: Vec<ChildGuard> = SQUARE
        .iter()
        .map(|(id, m)| wheel(id, "re", *m, &flags))
        .collect();
    let _body = body_ros(&hub, "re");
    let out = tokio::process::Command::new("ros2")
        .args([
            "topic",
            "echo",
            "--once",
            "/re/odom",
            "nav_msgs/msg/Odometry",
        ])
        .env(
            "ZENOH_CONFIG_OVERRIDE",
            format!("connect/endpoints=[\"{}\"]", hub.endpoint),
        )
        .kill_on_drop(true)
        .output();
    let out = within("ros2 topic echo", out).await.unwrap();
    assert!(String::from_utf8_lossy(&out.stdout).contains("child_frame_id: base_link"));
}
