//! Discovery and loss, with real wheel-agent processes on loopback:
//! - **join**: from spawning a wheel-agent process until the body has put it
//!   in its model and the wheel has applied a setpoint (its state echoes a
//!   setpoint sequence number);
//! - **crash**: from `kill -9` of a joined wheel until the body has
//!   reconfigured without it (its status, published at once on every
//!   reconfiguration, shows the wheel offline);
//! - **freeze**: from `SIGSTOP` of a joined wheel until the watchdog has
//!   dropped it (the goal: 3 state periods + 20 ms).
//!
//! The body agent runs in this process on its own session; three more
//! wheels stay joined throughout, as on a real robot.

use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use newheel_net::decode_sample;
use newheel_schemas::{RobotId, RobotStatus, WheelId, WheelLimits, WheelState, keys};
use newheel_wheel_agent::core::WheelCoreConfig;

use super::{Figure, Goal, Size, Sub, progress, quantile, subscribe};
use crate::ChildGuard;
use crate::net::{Hub, spawn_body, spawn_wheel, spawn_wheel_process};

const ROBOT: &str = "disc";
const TRIAL_TIMEOUT: Duration = Duration::from_secs(5);
/// Joins slower than this are reported on stderr with their breakdown.
const SLOW_JOIN_MS: f64 = 150.0;

/// Waits for a status in which `pred` holds; the instant it arrived.
async fn status_until(
    sub: &Sub,
    timeout: Duration,
    pred: impl Fn(&RobotStatus) -> bool,
) -> Result<Instant> {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let s = tokio::time::timeout(left, sub.recv_async())
            .await
            .context("timed out waiting for the body's status")?
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let at = Instant::now();
        if let Ok(st) = decode_sample::<RobotStatus>(&s)
            && pred(&st)
        {
            return Ok(at);
        }
    }
}

fn online(st: &RobotStatus, wheel: &str) -> bool {
    st.wheels.iter().any(|w| w.id.as_str() == wheel && w.online)
}

/// Spawns the trial wheel; returns it and the join time, ms.
async fn join(hub: &Hub, states: &Sub) -> Result<(ChildGuard, f64)> {
    while states.try_recv().ok().flatten().is_some() {}
    let t0 = Instant::now();
    let child = spawn_wheel_process(hub, "w4", ROBOT, (0.3, -0.3, 0.0));
    let deadline = t0 + TRIAL_TIMEOUT;
    // When its first state (no setpoint yet) arrived: the process is up
    // and publishing; the rest of the join is the body's discovery.
    let mut first_state_ms = None;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        let s = tokio::time::timeout(left, states.recv_async())
            .await
            .context("the new wheel never applied a setpoint")?
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        if !s.key_expr().as_str().contains("/wheel/w4/") {
            continue;
        }
        let Ok(st) = decode_sample::<WheelState>(&s) else {
            continue;
        };
        let ms = t0.elapsed().as_secs_f64() * 1e3;
        if st.setpoint_seq == 0 {
            first_state_ms.get_or_insert(ms);
            continue;
        }
        if ms > SLOW_JOIN_MS {
            let up = first_state_ms.map_or("none".to_owned(), |t| format!("{t:.0} ms"));
            progress(
                "discovery",
                &format!("slow join: {ms:.0} ms (first state without a setpoint: {up})"),
            );
        }
        return Ok((child, ms));
    }
}

fn signal(pid: u32, sig: &str) -> Result<()> {
    let ok = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .context("running kill")?
        .success();
    if !ok {
        bail!("kill {sig} {pid} failed");
    }
    Ok(())
}

/// Runs the benchmark.
pub async fn run(size: Size) -> Result<Vec<Figure>> {
    let trials = size.pick(10, 50);
    let hub = Hub::start().await;
    let probe = hub.peer().await;
    let robot = RobotId::new(ROBOT)?;
    let status = subscribe(&probe, keys::status(&robot), 4096).await?;
    let states = subscribe(&probe, keys::wheel_state_all(&robot), 16_384).await?;
    let _body = spawn_body(&hub, ROBOT).await;
    let mut others = Vec::new();
    for (id, x, y) in [("w1", 0.3, 0.3), ("w2", -0.3, 0.3), ("w3", -0.3, -0.3)] {
        others.push(spawn_wheel(&hub, id, ROBOT, (x, y, 0.0)).await);
    }
    status_until(&status, TRIAL_TIMEOUT, |s| {
        ["w1", "w2", "w3"].iter().all(|w| online(s, w))
    })
    .await?;
    let period_ms = WheelCoreConfig::new(
        WheelId::new("w4")?,
        newheel_schemas::InstanceId(0),
        WheelLimits::default(),
    )
    .state_period
        * 1e3;
    let (mut joins, mut crashes, mut freezes) = (Vec::new(), Vec::new(), Vec::new());
    progress(
        "discovery",
        &format!("{trials} crash and {trials} freeze trials"),
    );
    for i in 0..2 * trials {
        let (child, ms) = join(&hub, &states).await?;
        joins.push(ms);
        status_until(&status, TRIAL_TIMEOUT, |s| online(s, "w4")).await?;
        // Let it settle into its steady rhythm.
        tokio::time::sleep(Duration::from_millis(30 + (i as u64 * 13) % 40)).await;
        while status.try_recv().ok().flatten().is_some() {}
        let pid = child.pid();
        if i % 2 == 0 {
            let t0 = Instant::now();
            signal(pid, "-KILL")?;
            let at = status_until(&status, TRIAL_TIMEOUT, |s| !online(s, "w4")).await?;
            crashes.push(at.duration_since(t0).as_secs_f64() * 1e3);
        } else {
            let t0 = Instant::now();
            signal(pid, "-STOP")?;
            let at = status_until(&status, TRIAL_TIMEOUT, |s| !online(s, "w4")).await?;
            freezes.push(at.duration_since(t0).as_secs_f64() * 1e3);
            signal(pid, "-KILL")?;
        }
        drop(child);
        // Gone for good (its token withdrawn) before the next trial.
        // (A lost wheel may stay listed, offline; then this just waits a
        // little for its token's withdrawal to settle.)
        status_until(&status, Duration::from_millis(300), |s| {
            !s.wheels.iter().any(|w| w.id.as_str() == "w4")
        })
        .await
        .ok();
        if (i + 1) % 20 == 0 {
            progress("discovery", &format!("{} / {}", i + 1, 2 * trials));
        }
    }
    let freeze_goal = 3.0 * period_ms + 20.0;
    let mut out = Vec::new();
    for (case, samples, goal) in [
        ("join", &joins, 150.0),
        ("crash", &crashes, 50.0),
        ("freeze", &freezes, freeze_goal),
    ] {
        let n = samples.len();
        let max = samples.iter().copied().fold(f64::NAN, f64::max);
        for (stat, value, goal) in [
            ("p50", quantile(samples, 0.5), Goal::None),
            ("p99", quantile(samples, 0.99), Goal::AtMost(goal)),
            ("max", max, Goal::None),
        ] {
            let mut f = Figure::new("discovery", &format!("{case}_{stat}_ms"), value, "ms", goal);
            f.goal = f.goal.take().map(|g| format!("{g} (n = {n})"));
            out.push(f);
        }
    }
    drop(others);
    Ok(out)
}
