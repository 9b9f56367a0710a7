//! Fleet scale: N robots × 4 wheels, every agent its own Zenoh session in
//! this process, a client of one router on loopback (the deployment that
//! scales: peers would mesh by gossip, N² links), all driving at once in
//! real time. Measured on every setpoint the bodies publish, as a
//! peer beside the wheels receives it:
//! - **on time**: delivered within one control period (20 ms) of when it
//!   was computed. The body stamps each setpoint with its own monotonic
//!   clock; the delay is the arrival time minus the stamp, less the
//!   smallest such difference seen for that wheel (the clock offset plus
//!   the transport floor). A setpoint never seen (a sequence gap) counts as
//!   late;
//! - **CPU**: this process's user + system time over the window, as a share
//!   of one core, in total and per agent;
//! - **memory**: this process's resident set, in total and per agent.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use newheel_edge::net::{Mode, ZenohArgs, decode_sample, open_session};
use newheel_schemas::{Command, CommandReply, DriveCommand, WheelSetpoint, WireFormat, keys};

use super::{Figure, Goal, Size, progress};
use crate::net::{Agent, Hub, command, spawn_body_on, spawn_wheel_on, status};

const PERIOD_S: f64 = 0.02;
const MOUNTS: [(f64, f64); 4] = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)];

/// Per wheel: (arrival s, stamp s, seq) of each setpoint seen.
type Seen = Arc<Mutex<HashMap<String, Vec<(f64, f64, u64)>>>>;

/// `(user + system)` CPU seconds of this process.
pub fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // Fields after the parenthesised command name; utime and stime are
    // the 14th and 15th fields overall, in clock ticks (100 Hz on Linux).
    let Some(rest) = stat.rsplit_once(')').map(|(_, r)| r) else {
        return f64::NAN;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        f.get(i)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    (ticks(11) + ticks(12)) / 100.0
}

/// Resident set size of process `pid` (`self` for this one), MB.
pub fn rss_mb(pid: &str) -> f64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

struct Fleet {
    _agents: Vec<Agent>,
}

/// A client session of the hub: at fleet scale every agent is a Zenoh
/// client of the router (as on a real deployment), not a peer: peers
/// would mesh with one another by gossip, N² links.
async fn client(hub: &Hub) -> Result<zenoh::Session> {
    let mut args = ZenohArgs::loopback_test(false, vec![hub.endpoint.clone()]);
    args.mode = Some(Mode::Client);
    open_session(&args)
        .await
        .context("opening a client session")
}

async fn start(hub: &Hub, n: usize) -> Result<Fleet> {
    let mut set = tokio::task::JoinSet::new();
    for r in 0..n {
        let robot = format!("f{r}");
        let h = hub.clone();
        let rb = robot.clone();
        set.spawn(async move { Ok::<_, anyhow::Error>(spawn_body_on(client(&h).await?, &rb)) });
        for (k, (x, y)) in MOUNTS.iter().enumerate() {
            let h = hub.clone();
            let rb = robot.clone();
            let (x, y) = (*x, *y);
            set.spawn(async move {
                Ok::<_, anyhow::Error>(spawn_wheel_on(
                    client(&h).await?,
                    &format!("w{}", k + 1),
                    &rb,
                    (x, y, 0.0),
                ))
            });
        }
    }
    let mut agents = Vec::new();
    while let Some(a) = set.join_next().await {
        agents.push(a.context("starting an agent")??);
    }
    // Wait (bounded) for every robot to see its four wheels; an overloaded
    // machine may never get there, and then the figures say so.
    let deadline = Instant::now() + Duration::from_secs(20);
    let mut ready = 0;
    while ready < n && Instant::now() < deadline {
        let r = ready;
        match status(&hub.session, &format!("f{r}")).await {
            Some(s) if s.wheels.iter().filter(|w| w.online).count() == 4 => ready += 1,
            _ => tokio::time::sleep(Duration::from_millis(50)).await,
        }
    }
    if ready < n {
        progress(
            "fleet",
            &format!("only {ready} of {n} robots saw their 4 wheels within 20 s; measuring anyway"),
        );
    }
    Ok(Fleet { _agents: agents })
}

fn on_time(seen: &HashMap<String, Vec<(f64, f64, u64)>>) -> (u64, u64) {
    let (mut ok, mut expected) = (0u64, 0u64);
    for v in seen.values() {
        let (Some(first), Some(last)) = (v.iter().map(|e| e.2).min(), v.iter().map(|e| e.2).max())
        else {
            continue;
        };
        expected += last - first + 1;
        let floor = v.iter().map(|e| e.0 - e.1).fold(f64::INFINITY, f64::min);
        ok += v.iter().filter(|e| e.0 - e.1 - floor <= PERIOD_S).count() as u64;
    }
    (ok, expected)
}

async fn measure(n: usize, window: Duration) -> Result<Vec<Figure>> {
    progress("fleet", &format!("{n} robot(s): starting {} agents", 5 * n));
    let hub = Hub::start().await;
    let fleet = start(&hub, n).await?;
    for r in 0..n {
        let reply = command(
            &hub.session,
            &format!("f{r}"),
            &Command::Drive(DriveCommand {
                vx: 0.2,
                vy: 0.0,
                wz: 0.1,
                duration: Some(window.as_secs_f64() + 30.0),
            }),
            WireFormat::Postcard,
        )
        .await;
        if !matches!(reply, CommandReply::Ack { .. }) {
            bail!("robot f{r} refused to drive: {reply:?}");
        }
    }
    let seen: Seen = Arc::default();
    let sink = seen.clone();
    let t0 = Instant::now();
    let _sub = hub
        .session
        .declare_subscriber(keys::all_wheel_setpoints())
        .callback(move |s| {
            let at = t0.elapsed().as_secs_f64();
            if let Ok(sp) = decode_sample::<WheelSetpoint>(&s)
                && let Ok(mut m) = sink.lock()
            {
                m.entry(s.key_expr().as_str().to_owned())
                    .or_default()
                    .push((at, sp.stamp, sp.seq));
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)?;
    progress("fleet", &format!("{n} robot(s): measuring for {window:?}"));
    let cpu0 = cpu_seconds();
    let w0 = Instant::now();
    tokio::time::sleep(window).await;
    let cpu = (cpu_seconds() - cpu0) / w0.elapsed().as_secs_f64();
    drop(_sub);
    let rss = rss_mb("self");
    let (ok, expected) = seen.lock().map(|m| on_time(&m)).unwrap_or((0, 0));
    drop(fleet);
    let agents = (5 * n) as f64;
    let frac = if expected > 0 {
        100.0 * ok as f64 / expected as f64
    } else {
        0.0
    };
    let goal = if n == 50 {
        Goal::AtLeast(99.9)
    } else {
        Goal::None
    };
    Ok(vec![
        Figure::new("fleet", &format!("on_time_{n}_robots"), frac, "%", goal),
        Figure::new(
            "fleet",
            &format!("setpoints_{n}_robots"),
            expected as f64,
            "count",
            Goal::None,
        ),
        Figure::new(
            "fleet",
            &format!("cpu_{n}_robots"),
            100.0 * cpu,
            "% of a core",
            Goal::None,
        ),
        Figure::new(
            "fleet",
            &format!("cpu_per_agent_{n}_robots"),
            100.0 * cpu / agents,
            "% of a core",
            Goal::None,
        ),
        Figure::new("fleet", &format!("rss_{n}_robots"), rss, "MB", Goal::None),
        Figure::new(
            "fleet",
            &format!("rss_per_agent_{n}_robots"),
            rss / agents,
            "MB",
            Goal::None,
        ),
    ])
}

/// Runs the benchmark.
pub async fn run(size: Size) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    let ns: &[usize] = match size {
        Size::Quick => &[1, 10],
        Size::Full => &[1, 10, 50],
    };
    for &n in ns {
        out.extend(measure(n, Duration::from_secs(size.pick(3, 10))).await?);
    }
    Ok(out)
}
