//! Agents as child processes, for tests that need real processes (kill,
//! stop, continue, their memory, their logs), and the subscriptions they
//! are watched through. Every child is held by a [`ChildGuard`], killed by
//! pid when the guard drops, including when a test fails.
//!
//! Set `NEWHEEL_TEST_LOGS=1` to see the agents' logs.

use std::process::{Command as Process, Stdio};
use std::time::Instant;

use newheel_net::decode_sample;
use newheel_schemas::{
    Command, CommandReply, DriveCommand, RobotId, RobotStatus, WheelState, keys,
};
use zenoh::Session;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use crate::net::{Hub, STEP, within};
use crate::{ChildGuard, bin};

pub const SQUARE: [(&str, (f64, f64, f64)); 4] = [
    ("w1", (0.3, 0.3, 0.0)),
    ("w2", (-0.3, 0.3, 0.0)),
    ("w3", (-0.3, -0.3, 0.0)),
    ("w4", (0.3, -0.3, 0.0)),
];

pub type Sub = Subscriber<FifoChannelHandler<Sample>>;

/// Starts workspace binary `name` with `args` as a child process, its
/// stderr inherited with `NEWHEEL_TEST_LOGS` set.
pub fn spawn(name: &str, args: &[String]) -> ChildGuard {
    let logs = std::env::var_os("NEWHEEL_TEST_LOGS").is_some();
    let child = Process::new(bin(name))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(if logs {
            Stdio::inherit()
        } else {
            Stdio::null()
        })
        .spawn()
        .unwrap_or_else(|e| panic!("spawning {name}: {e}"));
    ChildGuard(child)
}

/// Starts workspace binary `name` with `args`, its stderr (the agent's
/// log) written to `log`.
pub fn spawn_logged(name: &str, args: &[String], log: &std::path::Path) -> ChildGuard {
    let file = std::fs::File::create(log).unwrap_or_else(|e| panic!("creating {log:?}: {e}"));
    let child = Process::new(bin(name))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(file)
        .spawn()
        .unwrap_or_else(|e| panic!("spawning {name}: {e}"));
    ChildGuard(child)
}

/// Resident memory of process `pid`, MiB (Linux `/proc`).
pub fn rss_mib(pid: u32) -> f64 {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    text.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

/// The instance id in the first liveliness token on `selector` (a wheel's
/// `newheel/<r>/wheel/<w>/alive/*`, a body's `newheel/<r>/body/*`): public
/// to anyone on the network, as an attacker would read it.
pub async fn token_instance(session: &Session, selector: &str) -> newheel_schemas::InstanceId {
    let deadline = Instant::now() + STEP;
    while Instant::now() < deadline {
        let replies = within("a liveliness query", session.liveliness().get(selector))
            .await
            .expect("liveliness get");
        while let Ok(r) = replies.recv_async().await {
            if let Ok(sample) = r.result()
                && let Some(inst) = sample
                    .key_expr()
                    .as_str()
                    .rsplit('/')
                    .next()
                    .and_then(newheel_schemas::InstanceId::from_chunk)
            {
                return inst;
            }
        }
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
    }
    panic!("no liveliness token on {selector} within {STEP:?}");
}

pub fn wheel(id: &str, robot: &str, mount: (f64, f64, f64), zenoh: &[String]) -> ChildGuard {
    let mut args: Vec<String> = [
        "--id",
        id,
        "--robot",
        robot,
        "--mount",
        &format!("{},{},{}", mount.0, mount.1, mount.2),
    ]
    .map(String::from)
    .to_vec();
    args.extend_from_slice(zenoh);
    spawn("wheel-agent", &args)
}

pub fn body(robot: &str, zenoh: &[String]) -> ChildGuard {
    let mut args = vec!["--robot".to_owned(), robot.to_owned()];
    args.extend_from_slice(zenoh);
    spawn("body-agent", &args)
}

/// Peer-mode flags: connect to the test's hub, listen on loopback port 0.
pub fn peer_flags(hub: &Hub) -> Vec<String> {
    ["-e", &hub.endpoint, "-l", "tcp/127.0.0.1:0"]
        .map(String::from)
        .to_vec()
}

/// The four square wheels of `robot`, as processes.
pub fn square(robot: &str, zenoh: &[String]) -> Vec<ChildGuard> {
    SQUARE
        .iter()
        .map(|(id, m)| wheel(id, robot, *m, zenoh))
        .collect()
}

pub fn signal(pid: u32, sig: &str) {
    let ok = Process::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .expect("running kill")
        .success();
    assert!(ok, "kill {sig} {pid} failed");
}

pub fn drive(vx: f64) -> Command {
    Command::Drive(DriveCommand {
        vx,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    })
}

pub fn acked(r: &CommandReply) -> bool {
    matches!(r, CommandReply::Ack { .. })
}

pub fn is_online(s: &RobotStatus, wheel: &str) -> bool {
    s.wheels.iter().any(|w| w.id.as_str() == wheel && w.online)
}

pub async fn subscribe(session: &Session, key: String) -> Sub {
    within(
        "declaring a subscriber",
        session
            .declare_subscriber(key)
            .with(FifoChannel::new(16_384)),
    )
    .await
    .unwrap()
}

pub async fn status_sub(session: &Session, robot: &str) -> Sub {
    subscribe(session, keys::status(&RobotId::new(robot).unwrap())).await
}

pub async fn state_sub(session: &Session, robot: &str) -> Sub {
    subscribe(
        session,
        keys::wheel_state_all(&RobotId::new(robot).unwrap()),
    )
    .await
}

pub fn drain(sub: &Sub) {
    while sub.try_recv().ok().flatten().is_some() {}
}

/// The first status publication in which `pred` holds, and when it
/// arrived; panics after [`STEP`].
pub async fn next_status(
    sub: &Sub,
    what: &str,
    pred: impl Fn(&RobotStatus) -> bool,
) -> (Instant, RobotStatus) {
    let deadline = Instant::now() + STEP;
    let mut last = None;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, sub.recv_async()).await {
            Ok(Ok(s)) => {
                let at = Instant::now();
                if let Ok(st) = decode_sample::<RobotStatus>(&s) {
                    if pred(&st) {
                        return (at, st);
                    }
                    last = Some(st);
                }
            }
            _ => panic!("no status with {what} within {STEP:?}; last: {last:#?}"),
        }
    }
}

/// Waits for a wheel state for which `pred(wheel, state)` holds; the
/// wheel, the state and when it arrived. Panics after [`STEP`].
pub async fn next_state(
    sub: &Sub,
    what: &str,
    mut pred: impl FnMut(&str, &WheelState) -> bool,
) -> (String, WheelState, Instant) {
    let deadline = Instant::now() + STEP;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match tokio::time::timeout(left, sub.recv_async()).await {
            Ok(Ok(s)) => {
                let at = Instant::now();
                let Some((_, wheel)) = keys::parse_wheel_leaf(s.key_expr().as_str(), "state")
                else {
                    continue;
                };
                if let Ok(st) = decode_sample::<WheelState>(&s)
                    && pred(wheel.as_str(), &st)
                {
                    return (wheel.to_string(), st, at);
                }
            }
            _ => panic!("no wheel state with {what} within {STEP:?}"),
        }
    }
}

/// Waits until every wheel of the square has sent a state for which
/// `pred` holds; when the last one did.
pub async fn all_wheels(sub: &Sub, what: &str, pred: impl Fn(&WheelState) -> bool) -> Instant {
    let mut seen = std::collections::BTreeSet::new();
    loop {
        let (w, _, at) = next_state(sub, what, |w, st| !seen.contains(w) && pred(st)).await;
        seen.insert(w);
        if seen.len() == SQUARE.len() {
            return at;
        }
    }
}
