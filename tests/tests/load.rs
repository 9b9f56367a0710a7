//! A flood of `cmd` queries and `cmd_vel` puts (each at 10 kHz, 2.5 s, from
//! another peer on loopback) at a body-agent process with four wheels: the
//! control loop keeps its 50 Hz period (setpoint stamps seen by a wheel),
//! the body's RSS stays bounded, and status stays answerable.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use newheel_net::{decode_sample, encode_payload};
use newheel_schemas::{Command, DriveCommand, RobotId, WheelId, WheelSetpoint, WireFormat, keys};
use newheel_tests::net::{Hub, spawn_body_process, spawn_wheel, wait_status};

const ROBOT: &str = "flood";
/// The body's control period, s.
const PERIOD: f64 = 0.02;
/// Messages per second of each kind.
const RATE: u64 = 10_000;
const FLOOD: Duration = Duration::from_millis(2500);
/// How long a status query may take during the flood.
const STATUS_TIMEOUT: Duration = Duration::from_secs(2);

/// One status query with its own timeout; `None` if unanswered.
async fn status_within(
    s: &zenoh::Session,
    robot: &str,
    timeout: Duration,
) -> Option<newheel_schemas::RobotStatus> {
    let robot = RobotId::new(robot).ok()?;
    let replies = s.get(keys::status(&robot)).timeout(timeout).await.ok()?;
    let reply = replies.recv_async().await.ok()?;
    decode_sample(reply.result().ok()?).ok()
}

/// Resident set size of `pid`, KiB.
fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_command_flood_leaves_the_control_loop_and_status_alone() {
    let hub = Hub::start().await;
    let body = spawn_body_process(&hub, ROBOT, &[]);
    let mut wheels = Vec::new();
    for (k, m) in [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)]
        .iter()
        .enumerate()
    {
        wheels.push(spawn_wheel(&hub, &format!("w{k}"), ROBOT, (m.0, m.1, 0.0)).await);
    }
    let s = &hub.session;
    wait_status(s, ROBOT, "4 wheels", |st| {
        st.wheels.iter().filter(|w| w.online).count() == 4
    })
    .await;
    let robot = RobotId::new(ROBOT).unwrap();
    let setpoints = s
        .declare_subscriber(keys::wheel_setpoint(&robot, &WheelId::new("w0").unwrap()))
        .await
        .unwrap();
    // Let memory settle after start-up.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let rss_before = rss_kib(body.pid());
    while setpoints.try_recv().unwrap().is_some() {}

    let flooder = hub.peer().await;
    let drive = DriveCommand {
        vx: 0.1,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    };
    let (twist, twist_enc) = encode_payload(&drive, WireFormat::Postcard).unwrap();
    let (cmd, cmd_enc) = encode_payload(&Command::Drive(drive), WireFormat::Postcard).unwrap();
    let flood = tokio::spawn(async move {
        let start = Instant::now();
        let mut sent = 0u64;
        while start.elapsed() < FLOOD {
            let due = (start.elapsed().as_secs_f64() * RATE as f64) as u64;
            while sent < due {
                flooder
                    .put(keys::cmd_vel(&robot), twist.clone())
                    .encoding(twist_enc.clone())
                    .await
                    .unwrap();
                flooder
                    .get(keys::cmd(&robot))
                    .payload(cmd.clone())
                    .encoding(cmd_enc.clone())
                    .callback(|_| {})
                    .timeout(Duration::from_millis(500))
                    .await
                    .unwrap();
                sent += 1;
            }
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
        let secs = start.elapsed().as_secs_f64();
        let _ = flooder.close().await;
        (sent, secs)
    });

    // During the flood: a status query from a third peer (in its own task),
    // and the setpoints keep coming.
    let probe = hub.peer().await;
    let status_probe = tokio::spawn(async move {
        tokio::time::sleep(Duration::from_millis(800)).await;
        let asked = Instant::now();
        let st = status_within(&probe, ROBOT, STATUS_TIMEOUT).await;
        (st.is_some(), asked.elapsed())
    });
    let mut stamps = Vec::new();
    while !flood.is_finished() {
        if let Ok(Ok(sample)) =
            tokio::time::timeout(Duration::from_millis(200), setpoints.recv_async()).await
        {
            stamps.push(decode_sample::<WheelSetpoint>(&sample).unwrap().stamp);
        }
    }
    let (sent, secs) = flood.await.unwrap();
    let rss_after = rss_kib(body.pid());
    let (answered, status_latency) = status_probe.await.unwrap();
    // Right after the flood, status answers again within the timeout.
    let asked = Instant::now();
    let after = status_within(s, ROBOT, STATUS_TIMEOUT).await;
    let after_latency = asked.elapsed();

    let rate = sent as f64 / secs;
    let mut dts: Vec<f64> = stamps.windows(2).map(|w| w[1] - w[0]).collect();
    dts.sort_by(f64::total_cmp);
    // Setpoints go out on every tick and after every accepted command:
    // count the control periods that saw at least one.
    let mut periods: Vec<i64> = stamps.iter().map(|t| (t / PERIOD).floor() as i64).collect();
    periods.dedup();
    let ticks = periods.len();
    let max_dt = dts.last().copied().unwrap_or(f64::INFINITY);
    eprintln!(
        "flood: {sent} cmd + {sent} cmd_vel in {secs:.2} s ({rate:.0}/s each); \
         setpoints seen {}, control periods {ticks}, longest gap {:.1} ms; \
         status during the flood: answered {answered} after {status_latency:?}; \
         after it: {after_latency:?}; body RSS {rss_before} -> {rss_after} KiB",
        stamps.len(),
        max_dt * 1e3,
    );
    assert!(rate >= 0.9 * RATE as f64, "flooded at only {rate:.0}/s");
    assert!(answered, "status unanswered during the flood");
    assert!(status_latency < STATUS_TIMEOUT, "{status_latency:?}");
    assert!(after.is_some(), "status unanswered after the flood");
    assert!(
        ticks as f64 >= 0.8 * secs / PERIOD,
        "setpoints in only {ticks} control periods in {secs:.1} s"
    );
    assert!(max_dt < 5.0 * PERIOD, "longest setpoint gap {max_dt} s");
    assert!(
        rss_after < rss_before + 64 * 1024,
        "body RSS grew from {rss_before} to {rss_after} KiB"
    );
    // And it still works afterwards.
    wait_status(s, ROBOT, "driving after the flood", |st| st.twist.vx > 0.05).await;
    for w in wheels {
        w.stop().await;
    }
    drop(body);
}
