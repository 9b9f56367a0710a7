//! The same scenario distributed (simulator, body and wheel agents as
//! separate Zenoh peers on loopback, real time) and in fast lockstep mode:
//! both reach the goal and end in the same place within tolerance.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use newheel_sim_agent::distributed::{Options, run_distributed};
use newheel_sim_agent::run::run_fast;
use newheel_sim_agent::scenario::Scenario;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn omni_4_distributed_ends_where_fast_mode_does() {
    let s = Scenario::load("omni-4").unwrap();
    let (fast, _) = run_fast(&s, &mut |_, _| {}).unwrap();
    let opts = Options {
        listen: "tcp/127.0.0.1:0".to_owned(),
        narrate: false,
        record: Some(std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("omni-4-dist.mcap")),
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
    assert_eq!(dist.modes, fast.modes);
    assert!(trace.samples.len() > 100);
    // Recorded over Zenoh: every channel, closed cleanly.
    let rec = newheel_edge::record::Recording::open(opts.record.as_ref().unwrap()).unwrap();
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
