//! Fleet scale: N robots × 4 wheels in this process, every session a Zenoh
//! client of one router on loopback (the deployment that scales: peers
//! would mesh by gossip, N² links), all driving at once in real time. Two
//! layouts, each measured ([`Layout`]):
//! - **a session per agent**: every setpoint and every wheel state crosses
//!   loopback TCP twice, through the router;
//! - **a session per robot**: the body and its four wheels share one
//!   session (each agent's `run` takes the session it is given, as one
//!   process per robot would); body ↔ wheel traffic stays in the session,
//!   the setpoints reach the probe through the router;
//! - **two routers**: a session per robot, every other robot on a second
//!   router connected to the first (two sites of a fleet); half the
//!   setpoints reach the probe over the router-to-router link.
//!
//! Measured on every setpoint the bodies publish, as a peer at the router
//! receives it:
//! - **on time**: delivered within one control period (20 ms) of when it
//!   was computed. The body stamps each setpoint with its own monotonic
//!   clock; the delay is the arrival time minus the stamp, less the
//!   smallest such difference seen for that wheel (the clock offset plus
//!   the transport floor). A setpoint never seen (a sequence gap) counts as
//!   late;
//! - **CPU**: the process's user + system time over the window, as a share
//!   of one core, in total and per agent; beside it, what the rest of the
//!   machine's busy time meanwhile (`/proc/stat`, tick-sampled, so only
//!   roughly), since the machine is shared;
//! - **memory**: this process's resident set, in total and per agent.
//!
//! Each size and layout runs in a fresh child `newheel-bench` process, so
//! that its CPU and memory are its own.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use newheel_net::{Mode, ZenohArgs, decode_sample, open_session};
use newheel_schemas::{Command, CommandReply, DriveCommand, WheelSetpoint, WireFormat, keys};

use super::{Figure, Goal, Size, progress};
use crate::net::{Agent, Hub, command, spawn_body_on, spawn_wheel_on, status};

const PERIOD_S: f64 = 0.02;
/// Overrides the robot counts measured, e.g. `NEWHEEL_BENCH_FLEET=50` (for
/// profiling one size).
pub const ROBOTS_ENV: &str = "NEWHEEL_BENCH_FLEET";
/// Measures one layout only: `agent` (a session per agent) or `robot` (a
/// session per robot).
pub const LAYOUT_ENV: &str = "NEWHEEL_BENCH_FLEET_LAYOUT";
/// Set in the child process that measures one size and layout.
const CHILD_ENV: &str = "NEWHEEL_BENCH_FLEET_CHILD";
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
    status_mb(pid, "VmRSS:")
}

/// A memory line of `/proc/<pid>/status` (`VmRSS:`, `RssAnon:`, …) in MB;
/// NaN if the process or the line is gone.
pub fn status_mb(pid: &str, field: &str) -> f64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with(field))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// Extra `--cfg KEY:VALUE` overrides for every session (experiments),
/// `;`-separated.
pub const CFG_ENV: &str = "NEWHEEL_BENCH_FLEET_CFG";

fn extra_cfg() -> Vec<String> {
    std::env::var(CFG_ENV)
        .map(|v| {
            v.split(';')
                .filter(|s| !s.trim().is_empty())
                .map(str::to_owned)
                .collect()
        })
        .unwrap_or_default()
}

/// Busy jiffies of the whole machine, summed over its cores
/// (`/proc/stat`: everything but idle and iowait; 100 a second per core).
fn machine_busy_jiffies() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/stat") else {
        return f64::NAN;
    };
    let v: Vec<f64> = stat
        .lines()
        .next()
        .unwrap_or_default()
        .split_whitespace()
        .skip(1)
        .take(8)
        .filter_map(|x| x.parse().ok())
        .collect();
    let idle = v.get(3).copied().unwrap_or(f64::NAN) + v.get(4).copied().unwrap_or(0.0);
    v.iter().sum::<f64>() - idle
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
    args.cfg = extra_cfg();
    open_session(&args)
        .await
        .context("opening a client session")
}

/// How the agents of the fleet map onto Zenoh sessions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Every agent its own client session: every setpoint and every state
    /// crosses loopback TCP twice (agent → router → agent).
    SessionPerAgent,
    /// The body and the four wheel agents of a robot share one client
    /// session (every agent's `run` takes the session it is given): body ↔
    /// wheel traffic stays inside the session, only what a remote
    /// subscriber (the probe) asks for crosses to the router.
    SessionPerRobot,
    /// A session per robot, the robots split across two routers (every
    /// other robot on the second, which connects to the first, as two
    /// sites of a fleet would be): the setpoints of half the fleet reach
    /// the probe, at the first router, over the router-to-router link.
    TwoRouters,
}

impl Layout {
    /// What the layout adds to a metric's name.
    fn suffix(self) -> &'static str {
        match self {
            Layout::SessionPerAgent => "",
            Layout::SessionPerRobot => "_robot_sessions",
            Layout::TwoRouters => "_two_routers",
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Layout::SessionPerAgent => "one session per agent",
            Layout::SessionPerRobot => "one session per robot",
            Layout::TwoRouters => "one session per robot, split across two routers",
        }
    }

    fn env_name(self) -> &'static str {
        match self {
            Layout::SessionPerAgent => "agent",
            Layout::SessionPerRobot => "robot",
            Layout::TwoRouters => "routers",
        }
    }
}

/// The second router of [`Layout::TwoRouters`]: a router session that
/// connects to `hub`'s, listening on a loopback port of its own.
async fn second_router(hub: &Hub) -> Result<Hub> {
    let mut args = ZenohArgs::loopback_test(true, vec![hub.endpoint.clone()]);
    args.mode = Some(Mode::Router);
    args.cfg = extra_cfg();
    let session = open_session(&args)
        .await
        .context("opening the second router")?;
    let endpoint = newheel_net::listening_locators(&session)
        .await
        .context("the second router's locators")?
        .into_iter()
        .find(|l| l.starts_with("tcp/127.0.0.1:"))
        .context("the second router listens on no loopback tcp locator")?;
    Ok(Hub { session, endpoint })
}

async fn start(hubs: &[Hub], n: usize, layout: Layout) -> Result<Fleet> {
    let hub = &hubs[0];
    let mut set = tokio::task::JoinSet::new();
    for r in 0..n {
        let robot = format!("f{r}");
        let h = hubs[r % hubs.len()].clone();
        set.spawn(async move {
            let body = client(&h).await?;
            let mut agents = vec![spawn_body_on(body.clone(), &robot)];
            for (k, (x, y)) in MOUNTS.iter().enumerate() {
                let session = match layout {
                    Layout::SessionPerRobot | Layout::TwoRouters => body.clone(),
                    Layout::SessionPerAgent => client(&h).await?,
                };
                agents.push(spawn_wheel_on(
                    session,
                    &format!("w{}", k + 1),
                    &robot,
                    (*x, *y, 0.0),
                ));
            }
            Ok::<_, anyhow::Error>(agents)
        });
    }
    let mut agents = Vec::new();
    while let Some(a) = set.join_next().await {
        agents.extend(a.context("starting a robot")??);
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

/// Of the setpoints expected (every sequence number from the first seen to
/// the last, per wheel): how many arrived on time, how many at all.
fn on_time(seen: &HashMap<String, Vec<(f64, f64, u64)>>) -> Delivery {
    let mut d = Delivery::default();
    for v in seen.values() {
        let (Some(first), Some(last)) = (v.iter().map(|e| e.2).min(), v.iter().map(|e| e.2).max())
        else {
            continue;
        };
        d.expected += last - first + 1;
        d.arrived += v.len() as u64;
        let floor = v.iter().map(|e| e.0 - e.1).fold(f64::INFINITY, f64::min);
        d.on_time += v.iter().filter(|e| e.0 - e.1 - floor <= PERIOD_S).count() as u64;
    }
    d
}

/// Setpoint counts over a measuring window.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
struct Delivery {
    expected: u64,
    arrived: u64,
    on_time: u64,
}

async fn measure(n: usize, window: Duration, layout: Layout) -> Result<Vec<Figure>> {
    progress(
        "fleet",
        &format!(
            "{n} robot(s), {}: starting {} agents",
            layout.describe(),
            5 * n
        ),
    );
    let hub = Hub::start_with(extra_cfg()).await;
    let mut hubs = vec![hub.clone()];
    if layout == Layout::TwoRouters {
        hubs.push(second_router(&hub).await?);
    }
    let fleet = start(&hubs, n, layout).await?;
    let drive = Command::Drive(DriveCommand {
        vx: 0.2,
        vy: 0.0,
        wz: 0.1,
        duration: Some(window.as_secs_f64() + 60.0),
    });
    // A robot whose wheels the watchdog dropped while 250 sessions were
    // starting refuses to drive until their states resume: ask again, for
    // a bounded time.
    let deadline = Instant::now() + Duration::from_secs(20);
    for r in 0..n {
        loop {
            let reply = command(&hub.session, &format!("f{r}"), &drive, WireFormat::Postcard).await;
            if matches!(reply, CommandReply::Ack { .. }) {
                break;
            }
            if Instant::now() > deadline {
                bail!("robot f{r} refused to drive: {reply:?}");
            }
            tokio::time::sleep(Duration::from_millis(100)).await;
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
    let busy0 = machine_busy_jiffies();
    let w0 = Instant::now();
    tokio::time::sleep(window).await;
    let elapsed = w0.elapsed().as_secs_f64();
    let cpu = (cpu_seconds() - cpu0) / elapsed;
    let machine = (machine_busy_jiffies() - busy0) / 100.0 / elapsed;
    drop(_sub);
    let rss = rss_mb("self");
    let d = seen.lock().map(|m| on_time(&m)).unwrap_or_default();
    let (ok, expected) = (d.on_time, d.expected);
    drop(fleet);
    let agents = (5 * n) as f64;
    let frac = if expected > 0 {
        100.0 * ok as f64 / expected as f64
    } else {
        0.0
    };
    let goal = if n >= 50 {
        Goal::AtLeast(99.9)
    } else {
        Goal::None
    };
    let sfx = layout.suffix();
    Ok(vec![
        Figure::new(
            "fleet",
            &format!("on_time_{n}_robots{sfx}"),
            frac,
            "%",
            goal,
        ),
        Figure::new(
            "fleet",
            &format!("setpoints_{n}_robots{sfx}"),
            expected as f64,
            "count",
            Goal::None,
        ),
        // Late setpoints split: never seen (a sequence gap) vs. seen late.
        Figure::new(
            "fleet",
            &format!("missing_{n}_robots{sfx}"),
            (d.expected - d.arrived.min(d.expected)) as f64,
            "count",
            Goal::None,
        ),
        Figure::new(
            "fleet",
            &format!("cpu_{n}_robots{sfx}"),
            100.0 * cpu,
            "% of a core",
            Goal::None,
        ),
        Figure::new(
            "fleet",
            &format!("cpu_per_agent_{n}_robots{sfx}"),
            100.0 * cpu / agents,
            "% of a core",
            Goal::None,
        ),
        Figure::new(
            "fleet",
            &format!("machine_cpu_{n}_robots{sfx}"),
            100.0 * machine,
            "% of a core",
            Goal::None,
        ),
        Figure::new(
            "fleet",
            &format!("rss_{n}_robots{sfx}"),
            rss,
            "MB",
            Goal::None,
        ),
        Figure::new(
            "fleet",
            &format!("rss_per_agent_{n}_robots{sfx}"),
            rss / agents,
            "MB",
            Goal::None,
        ),
    ])
}

/// Runs the benchmark.
pub async fn run(size: Size) -> Result<Vec<Figure>> {
    let mut out = Vec::new();
    let ns: Vec<usize> = match std::env::var(ROBOTS_ENV) {
        Ok(v) => v
            .split(',')
            .map(|n| n.trim().parse::<usize>())
            .collect::<Result<_, _>>()
            .with_context(|| format!("{ROBOTS_ENV}={v:?}: want robot counts, e.g. 50 or 1,10"))?,
        Err(_) => match size {
            Size::Quick => vec![1, 10],
            Size::Full => vec![1, 10, 50, 100],
        },
    };
    // Only the named layout when the variable is set (for profiling).
    let layouts: Vec<Layout> = match std::env::var(LAYOUT_ENV).as_deref() {
        Ok("agent") => vec![Layout::SessionPerAgent],
        Ok("robot") => vec![Layout::SessionPerRobot],
        Ok("routers") => vec![Layout::TwoRouters],
        Ok(v) => bail!("{LAYOUT_ENV}={v:?}: want agent, robot or routers"),
        Err(_) => vec![
            Layout::SessionPerAgent,
            Layout::SessionPerRobot,
            Layout::TwoRouters,
        ],
    };
    let child = std::env::var_os(CHILD_ENV).is_some();
    for layout in layouts {
        for &n in &ns {
            // --quick: the shared-session layout only at 10 robots.
            let chosen = std::env::var(ROBOTS_ENV).is_ok();
            if size == Size::Quick && layout != Layout::SessionPerAgent && !chosen && n != 10 {
                continue;
            }
            // Two routers: at fleet sizes only, unless sizes were chosen.
            if layout == Layout::TwoRouters && !chosen && size == Size::Full && n < 50 {
                continue;
            }
            let window = Duration::from_secs(size.pick(3, 10));
            if child {
                out.extend(measure(n, window, layout).await?);
            } else {
                out.extend(in_child(n, layout, size).await?);
            }
        }
    }
    Ok(out)
}

/// Runs one size and layout in a fresh `newheel-bench` process, so that its
/// CPU and memory are its own (an allocator keeps what an earlier, larger
/// fleet used), and returns its figures.
async fn in_child(n: usize, layout: Layout, size: Size) -> Result<Vec<Figure>> {
    let exe = std::env::current_exe().context("locating newheel-bench")?;
    let mut cmd = tokio::process::Command::new(exe);
    if size == Size::Quick {
        cmd.arg("--quick");
    }
    let out = cmd
        .arg("fleet")
        .env(CHILD_ENV, "1")
        .env(ROBOTS_ENV, n.to_string())
        .env(LAYOUT_ENV, layout.env_name())
        .stdin(std::process::Stdio::null())
        .stderr(std::process::Stdio::inherit())
        .kill_on_drop(true)
        .output()
        .await
        .context("running a fleet measurement in a child process")?;
    if !out.status.success() {
        bail!("the fleet child for {n} robot(s) failed: {}", out.status);
    }
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str::<Figure>(l).context("reading a child's figure"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gap_is_missing_and_a_late_arrival_is_not_on_time() {
        // (arrival s, stamp s, seq): a constant 1 ms offset, seq 3 never
        // arrives, seq 4 arrives 30 ms later than the floor.
        let mut seen = HashMap::new();
        seen.insert(
            "w1".to_owned(),
            vec![(0.001, 0.0, 1), (0.021, 0.02, 2), (0.091, 0.06, 4)],
        );
        assert_eq!(
            on_time(&seen),
            Delivery {
                expected: 4,
                arrived: 3,
                on_time: 2
            }
        );
    }
}
