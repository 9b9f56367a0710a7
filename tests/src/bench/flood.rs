//! A flood of `cmd` queries and `cmd_vel` puts (each at 10 kHz for 2.5 s,
//! from another peer on loopback) at a body-agent process with four
//! wheels. [`measure`] runs it and reports what the body kept doing: its
//! setpoints (stamps seen by one wheel), a status query during the flood
//! and one after, and its resident memory. `tests/tests/load.rs` checks
//! the behaviour; [`run`] reports the figures against their goals (the
//! flood's achieved rate, the share of control periods with setpoints,
//! the longest gap), which only a quiet machine can judge.

use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use newheel_net::{decode_sample, encode_payload};
use newheel_schemas::{Command, DriveCommand, RobotId, WheelId, WheelSetpoint, WireFormat, keys};

use super::{Figure, Goal, Size, progress};
use crate::net::{Hub, spawn_body_process, spawn_wheel, wait_status};

/// The flooded robot.
pub const ROBOT: &str = "flood";
/// The body's control period, s.
pub const PERIOD: f64 = 0.02;
/// Messages per second of each kind.
pub const RATE: u64 = 10_000;
/// How long a status query may take during the flood.
pub const STATUS_TIMEOUT: Duration = Duration::from_secs(2);

/// What one flood showed.
#[derive(Debug, Clone)]
pub struct Flood {
    /// Commands (and as many `cmd_vel` puts) sent.
    pub sent: u64,
    /// How long the flood lasted, s.
    pub secs: f64,
    /// Setpoints seen by one wheel during the flood.
    pub setpoints: usize,
    /// Control periods (by setpoint stamp) with at least one setpoint.
    pub periods: usize,
    /// The longest gap between two setpoint stamps, s.
    pub max_gap_s: f64,
    /// A status query from a third peer during the flood was answered.
    pub answered_during: bool,
    /// How long it took, s.
    pub status_during_s: f64,
    /// A status query right after the flood was answered.
    pub answered_after: bool,
    /// The body's resident memory before and after, KiB.
    pub rss_kib: (u64, u64),
}

/// One status query with its own timeout; `None` if unanswered.
async fn status_within(
    s: &zenoh::Session,
    robot: &RobotId,
    timeout: Duration,
) -> Option<newheel_schemas::RobotStatus> {
    let replies = s.get(keys::status(robot)).timeout(timeout).await.ok()?;
    let reply = replies.recv_async().await.ok()?;
    decode_sample(reply.result().ok()?).ok()
}

/// Resident set size of `pid`, KiB.
pub fn rss_kib(pid: u32) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// Floods `robot`'s `cmd` and `cmd_vel` from a new peer for `length`.
async fn send_flood(flooder: zenoh::Session, robot: RobotId, length: Duration) -> (u64, f64) {
    let drive = DriveCommand {
        vx: 0.1,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    };
    let Ok((twist, twist_enc)) = encode_payload(&drive, WireFormat::Postcard) else {
        return (0, 0.0);
    };
    let Ok((cmd, cmd_enc)) = encode_payload(&Command::Drive(drive), WireFormat::Postcard) else {
        return (0, 0.0);
    };
    let start = Instant::now();
    let mut sent = 0u64;
    while start.elapsed() < length {
        let due = (start.elapsed().as_secs_f64() * RATE as f64) as u64;
        while sent < due {
            let put = flooder
                .put(keys::cmd_vel(&robot), twist.clone())
                .encoding(twist_enc.clone())
                .await;
            let get = flooder
                .get(keys::cmd(&robot))
                .payload(cmd.clone())
                .encoding(cmd_enc.clone())
                .callback(|_| {})
                .timeout(Duration::from_millis(500))
                .await;
            if put.is_err() || get.is_err() {
                break;
            }
            sent += 1;
        }
        tokio::time::sleep(Duration::from_millis(1)).await;
    }
    let secs = start.elapsed().as_secs_f64();
    let _ = flooder.close().await;
    (sent, secs)
}

/// Starts a body process with four wheels on `hub`, floods it for
/// `length`, and reports what it kept doing. The robot is left running.
///
/// # Errors
///
/// The set-up failed (a subscription, the robot never came up).
pub async fn measure(hub: &Hub, length: Duration) -> Result<(Flood, Running)> {
    let body = spawn_body_process(hub, ROBOT, &[]);
    let mut wheels = Vec::new();
    for (k, m) in [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)]
        .iter()
        .enumerate()
    {
        wheels.push(spawn_wheel(hub, &format!("w{k}"), ROBOT, (m.0, m.1, 0.0)).await);
    }
    let s = &hub.session;
    wait_status(s, ROBOT, "4 wheels", |st| {
        st.wheels.iter().filter(|w| w.online).count() == 4
    })
    .await;
    let robot = RobotId::new(ROBOT).context("robot id")?;
    let w0 = WheelId::new("w0").context("wheel id")?;
    let setpoints = s
        .declare_subscriber(keys::wheel_setpoint(&robot, &w0))
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let rss_before = rss_kib(body.pid());
    while setpoints.try_recv().ok().flatten().is_some() {}
    let flood = tokio::spawn(send_flood(hub.peer().await, robot.clone(), length));
    // During the flood: a status query from a third peer, in its own task.
    let probe = hub.peer().await;
    let r = robot.clone();
    let status_probe = tokio::spawn(async move {
        tokio::time::sleep(length / 3).await;
        let asked = Instant::now();
        let st = status_within(&probe, &r, STATUS_TIMEOUT).await;
        (st.is_some(), asked.elapsed().as_secs_f64())
    });
    let mut stamps = Vec::new();
    while !flood.is_finished() {
        if let Ok(Ok(sample)) =
            tokio::time::timeout(Duration::from_millis(200), setpoints.recv_async()).await
            && let Ok(sp) = decode_sample::<WheelSetpoint>(&sample)
        {
            stamps.push(sp.stamp);
        }
    }
    let (sent, secs) = flood.await.context("the flood task")?;
    let rss_after = rss_kib(body.pid());
    let (answered_during, status_during_s) = status_probe.await.context("the probe")?;
    let answered_after = status_within(s, &robot, STATUS_TIMEOUT).await.is_some();
    let mut periods: Vec<i64> = stamps.iter().map(|t| (t / PERIOD).floor() as i64).collect();
    periods.dedup();
    let max_gap_s = stamps.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    let f = Flood {
        sent,
        secs,
        setpoints: stamps.len(),
        periods: periods.len(),
        max_gap_s,
        answered_during,
        status_during_s,
        answered_after,
        rss_kib: (rss_before, rss_after),
    };
    Ok((f, Running { body, wheels }))
}

/// The flooded robot, still running: the body process (killed when
/// dropped) and its in-process wheels.
#[derive(Debug)]
pub struct Running {
    /// The body agent's process.
    pub body: crate::ChildGuard,
    /// The wheel agents.
    pub wheels: Vec<crate::net::Agent>,
}

impl Running {
    /// Stops the wheels, then the body.
    pub async fn stop(self) {
        for w in self.wheels {
            w.stop().await;
        }
        drop(self.body);
    }
}

/// The flood's figures against their goals.
///
/// # Errors
///
/// As [`measure`].
pub async fn run(size: Size) -> Result<Vec<Figure>> {
    let length = size.pick(Duration::from_millis(1000), Duration::from_millis(2500));
    progress(
        "flood",
        &format!("{} kHz of cmd and of cmd_vel for {length:?}", RATE / 1000),
    );
    let hub = Hub::start().await;
    let (f, robot) = measure(&hub, length).await?;
    robot.stop().await;
    let rate = f.sent as f64 / f.secs.max(1e-9);
    let share = f.periods as f64 / (f.secs / PERIOD);
    Ok(vec![
        Figure::new(
            "flood",
            "rate_per_s",
            rate,
            "1/s",
            Goal::AtLeast(0.9 * RATE as f64),
        ),
        Figure::new(
            "flood",
            "control_periods_with_setpoints",
            share,
            "share",
            Goal::AtLeast(0.8),
        ),
        Figure::new(
            "flood",
            "longest_setpoint_gap_ms",
            f.max_gap_s * 1e3,
            "ms",
            Goal::AtMost(100.0),
        ),
        Figure::new(
            "flood",
            "status_during_ms",
            f.status_during_s * 1e3,
            "ms",
            Goal::AtMost(2000.0),
        ),
        Figure::new(
            "flood",
            "rss_growth_mib",
            f.rss_kib.1.saturating_sub(f.rss_kib.0) as f64 / 1024.0,
            "MiB",
            Goal::AtMost(64.0),
        ),
    ])
}
