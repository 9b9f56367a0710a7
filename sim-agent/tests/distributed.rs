//! The same scenario distributed (simulator, body and wheel agents as
//! separate Zenoh peers on loopback, real time) and in fast lockstep mode:
//! both reach the goal and end in the same place within tolerance.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use newheel_sim_agent::distributed::{Options, run_distributed};
use newheel_sim_agent::run::run_fast;
use newheel_sim_agent::scenario::Scenario;

/// One real-time distributed run at a time: each starts a simulator, a
/// body and four wheel agents that must keep their control periods, and
/// two of them at once on this 2-core machine starve each other.
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn omni_4_distributed_ends_where_fast_mode_does() {
    let _serial = ONE_AT_A_TIME.lock().await;
    let s = Scenario::load("omni-4").unwrap();
    let (fast, _) = run_fast(&s, &mut |_, _| {}).unwrap();
    let opts = Options {
        listen: "tcp/127.0.0.1:0".to_owned(),
        narrate: false,
        record: Some(std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("omni-4-dist.mcap")),
        // The ROS face rides along: it must not change the run.
        ros2: true,
        viz: None,
    };
    let (dist, trace) = tokio::time::timeout(
        std::time::Duration::from_secs(90),
        run_distributed(&s, &opts),
    )
    .await
    .expect("the distributed run finishes")
    .unwrap();
    assert!(
        fast.reached && dist.reached,
        "fast {fast:?}\ndistributed {dist:?}"
    );
    let d = (fast.final_pose.x - dist.final_pose.x).hypot(fast.final_pose.y - dist.final_pose.y);
    assert!(
        d < 0.1,
        "final poses differ by {d} m: {:?} vs {:?}",
        fast.final_pose,
        dist.final_pose
    );
    assert_eq!(
        dist.modes, fast.modes,
        "detections over the network: {:?}",
        dist.detections
    );
    assert!(trace.samples.len() > 100);
    // Recorded over Zenoh: every channel, closed cleanly.
    let rec = newheel_formats::record::Recording::open(opts.record.as_ref().unwrap()).unwrap();
    assert!(rec.complete);
    for topic in [
        "newheel/r1/status",
        "newheel/sim/truth/r1",
        "newheel/r1/wheel/w1/setpoint",
        "newheel/r1/wheel/w4/state",
        "newheel/r1/viz/scene",
    ] {
        assert!(rec.count(topic) > 10, "{topic}: {}", rec.count(topic));
    }
    let replayed = rec.trace(None).unwrap().samples.last().unwrap().pose;
    let d = (replayed.x - dist.final_pose.x).hypot(replayed.y - dist.final_pose.y);
    assert!(
        d < 0.1,
        "replayed end {replayed:?} vs {:?}",
        dist.final_pose
    );
}

/// How near its goal, m by ground truth, a distributed run that drags a
/// seized wheel must end. Fast mode ends 0.01 m off (tests/scenarios.rs
/// holds every scenario to 0.1). Real time on this shared 2-core machine
/// ended 0.08–0.34 m off in eight runs (2026-12-21): while three wheels
/// drag the seized one the wheels' yaw is not trusted, so the heading
/// rests on the gyros' fused bias, learned only in the 1.5 s before the
/// failure from wheel fits whose residuals the states' timing skew
/// inflates; these seeds' fused bias is −0.008 rad/s and the heading
/// drifts up to ~0.006 rad/s (issue 17 notes). The fast-mode gate is the
/// accuracy goal; this one says the robot arrives near its goal over
/// the network.
const DISTRIBUTED_DRAG_WITHIN_M: f64 = 0.5;

/// Issue 7 over the network: a drive seizes silently mid-run; the wheel agent
/// (its own Zenoh peer) flags the stall itself, the body adapts, the
/// detection reaches the status `faults` with its evidence and action, and
/// the robot still reaches its goal. No timing goal here (real time on a
/// shared machine): `sim-agent detection` measures the latency.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_silent_drive_failure_is_detected_over_zenoh_and_the_robot_still_arrives() {
    let _serial = ONE_AT_A_TIME.lock().await;
    let s = Scenario::load("silent-drive-4").unwrap();
    let opts = Options {
        listen: "tcp/127.0.0.1:0".to_owned(),
        narrate: false,
        record: None,
        ros2: false,
        viz: None,
    };
    // Past the phase's own 120 s timeout (and start-up): a run whose body
    // never declares arrival still ends by itself and is judged on where
    // it is.
    let (dist, _) = tokio::time::timeout(
        std::time::Duration::from_secs(200),
        run_distributed(&s, &opts),
    )
    .await
    .expect("the distributed run finishes")
    .unwrap();
    // The body declared arrival itself (before the phase's timeout), and
    // ground truth is within the distributed allowance, not the 0.1 m of
    // `reached` (see DISTRIBUTED_DRAG_WITHIN_M).
    assert!(
        dist.time_s < s.phases[0].timeout,
        "the body never declared arrival: {dist:?}"
    );
    assert!(
        dist.pose_error.position_m <= DISTRIBUTED_DRAG_WITHIN_M,
        "{dist:?}"
    );
    let on_w3: Vec<_> = dist.detections.iter().filter(|d| d.wheel == "w3").collect();
    assert!(
        dist.detections.iter().all(|d| d.wheel == "w3"),
        "a healthy wheel was blamed: {:?}",
        dist.detections
    );
    let d = on_w3
        .iter()
        .find(|d| d.kind == newheel_schemas::FailureKind::Drive)
        .unwrap_or_else(|| panic!("w3's drive not detected: {:?}", dist.detections));
    assert_eq!(d.by, newheel_schemas::DetectedBy::Wheel, "{d:?}");
    assert!(d.value > d.threshold, "{d:?}");
    assert!(d.action.contains("steered_drag"), "{d:?}");
    // Found after the failure, not before it.
    assert!(d.latency_s.is_some_and(|l| l >= 0.0), "{d:?}");
    assert!(
        dist.modes
            .contains(&newheel_schemas::MotionMode::SteeredDrag)
    );
}

/// Issue 18 over the network: the `replace` scenario with every agent its
/// own Zenoh peer. The fresh module's agent runs from the start, uncoupled
/// (a spare on the shelf); once the simulator plugs it in at the ejected
/// module's mount it announces itself and the body takes it into the
/// model: omni → dead drag → 3-wheel omni → 4-wheel omni, and the body
/// declares arrival. Ground truth is judged at the distributed allowance
/// (a drag phase is in it, see DISTRIBUTED_DRAG_WITHIN_M).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_module_is_replaced_over_zenoh_and_the_robot_arrives_on_four_wheels() {
    use newheel_schemas::MotionMode::{DeadDrag, Omni};
    use newheel_sim_agent::result::TimelineEvent;
    let _serial = ONE_AT_A_TIME.lock().await;
    let s = Scenario::load("replace").unwrap();
    let opts = Options {
        listen: "tcp/127.0.0.1:0".to_owned(),
        narrate: false,
        record: None,
        ros2: false,
        viz: None,
    };
    let (dist, _) = tokio::time::timeout(
        std::time::Duration::from_secs(200),
        run_distributed(&s, &opts),
    )
    .await
    .expect("the distributed run finishes")
    .unwrap();
    let shapes: Vec<_> = dist
        .timeline
        .iter()
        .filter_map(|e| match e.event {
            TimelineEvent::Mode { mode, wheels } => Some((mode, wheels)),
            _ => None,
        })
        .collect();
    assert_eq!(
        shapes,
        [(Omni, 4), (DeadDrag, 4), (Omni, 3), (Omni, 4)],
        "{:#?}",
        dist.timeline
    );
    assert!(
        dist.time_s < s.phases[0].timeout,
        "the body never declared arrival: {dist:?}"
    );
    assert!(
        dist.pose_error.position_m <= DISTRIBUTED_DRAG_WITHIN_M,
        "{dist:?}"
    );
    assert_eq!(dist.ejected, ["w1"]);
}
