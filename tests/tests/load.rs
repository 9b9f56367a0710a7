//! A flood of `cmd` queries and `cmd_vel` puts (each at 10 kHz, 2.5 s, from
//! another peer on loopback) at a body-agent process with four wheels
//! ([`newheel_tests::bench::flood`]): the control loop goes on, the body's
//! memory stays bounded, and status stays answerable. How fast the flood
//! went and how regular the loop stayed are figures for `newheel-bench
//! flood`, not assertions: this machine is shared.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use newheel_tests::bench::flood::{ROBOT, measure};
use newheel_tests::net::{Hub, wait_status};

/// A wheel holds when its setpoints stop for its lifetime (0.25 s): no gap
/// in the body's setpoints may be that long.
const SETPOINT_LIFETIME_S: f64 = 0.25;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_command_flood_leaves_the_control_loop_and_status_alone() {
    let hub = Hub::start().await;
    let (f, robot) = measure(&hub, Duration::from_millis(2500)).await.unwrap();
    eprintln!("flood: {f:?}");
    assert!(f.sent >= 1_000, "the flood hardly ran: {f:?}");
    assert!(f.answered_during, "status unanswered during the flood");
    assert!(f.answered_after, "status unanswered after the flood");
    assert!(f.setpoints > 0, "no setpoints during the flood");
    assert!(
        f.max_gap_s < SETPOINT_LIFETIME_S,
        "the setpoints stopped for {} s: the wheels would have held",
        f.max_gap_s
    );
    assert!(
        f.rss_kib.1 < f.rss_kib.0 + 64 * 1024,
        "body RSS grew from {} to {} KiB",
        f.rss_kib.0,
        f.rss_kib.1
    );
    // And it still works afterwards: the flood's drive commands hold.
    wait_status(&hub.session, ROBOT, "driving after the flood", |st| {
        st.twist.vx > 0.05
    })
    .await;
    robot.stop().await;
}
