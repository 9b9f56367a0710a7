//! `newheel status ROBOT [--watch] [--json]`, and the human formatting of a
//! [`RobotStatus`] that other commands reuse.
//!
//! Once: a query on `newheel/<robot>/status?format=json`, printed as a
//! report ([`format_status`]) or as the status JSON. `--watch`: a
//! subscriber on the same key (the body publishes at 10 Hz) printing one
//! compact line per update ([`format_update`]), or one JSON object per
//! line, with each fault that appears in the robot's bounded fault log
//! printed on its own `FAULT` line ([`FaultTracker`]), until Ctrl-C.

use newheel_formats::record::FaultTracker;
use std::fmt::Write as _;
use std::future::Future;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;
use tokio::time::Instant;
use zenoh::Session;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use newheel_schemas::{Fault, Pose2, RobotId, RobotStatus, keys};

use super::remote::{
    RemoteArgs, error_chain, print_line, query_status, secs, status_or_exit, unreachable_hint,
    with_session,
};
use newheel_core::geom::wrap_angle;
use newheel_net::parse::parse_robot;
use newheel_net::{NetError, decode_sample};

/// How many of the most recent faults the report shows.
pub const FAULTS_SHOWN: usize = 10;

/// Arguments of `newheel status`.
#[derive(Debug, Clone, Args)]
pub struct StatusArgs {
    /// The robot id (e.g. r1).
    #[arg(value_name = "ROBOT", value_parser = parse_robot)]
    pub robot: RobotId,

    /// Keep printing: one line per status update (the body publishes 10
    /// per second) and a FAULT line for each new fault, until Ctrl-C (exit
    /// status 0).
    /// Exits with status 1 if no status arrives within --timeout.
    #[arg(long)]
    pub watch: bool,

    /// Print the status as JSON (the RobotStatus message: metres, radians,
    /// seconds) instead of a report; with --watch, one JSON object per line.
    #[arg(long)]
    pub json: bool,

    /// Timeout and Zenoh connection.
    #[command(flatten)]
    pub remote: RemoteArgs,
}

/// Runs `newheel status`.
pub fn run(args: &StatusArgs) -> Result<ExitCode> {
    with_session(&args.remote.zenoh, |session| async move {
        if args.watch {
            watch(&session, args).await
        } else {
            once(&session, args).await
        }
    })
}

async fn once(session: &Session, args: &StatusArgs) -> Result<ExitCode> {
    let robot = &args.robot;
    let timeout = args.remote.timeout;
    let status = match status_or_exit(session, robot, timeout).await? {
        Ok(status) => status,
        Err(code) => return Ok(code),
    };
    if args.json {
        print_line(&serde_json::to_string_pretty(&status).context("encoding the status")?)?;
    } else {
        print_line(format_status(&status).trim_end())?;
    }
    Ok(ExitCode::SUCCESS)
}

async fn watch(session: &Session, args: &StatusArgs) -> Result<ExitCode> {
    let key = keys::status(&args.robot);
    let subscriber = session
        .declare_subscriber(key.as_str())
        .await
        .map_err(|e| NetError::zenoh(format!("subscribing to {key}"), e))?;
    let ctrl_c = async { tokio::signal::ctrl_c().await.context("waiting for Ctrl-C") };
    let mut decoder =
        StatusDecoder::with_fallback(session.clone(), args.robot.clone(), args.remote.timeout);
    watch_loop(&subscriber, &mut decoder, args, ctrl_c, &mut |l| {
        print_line(l)
    })
    .await
}

/// The `--watch` loop on a subscription to the robot's status, each line
/// going to `out` (stdout; `Ok(false)` when it closed): until `interrupt`
/// resolves (Ctrl-C: status 0), the output closes (status 0), or no first
/// status arrives within the timeout (status 1).
async fn watch_loop<I>(
    subscriber: &Subscriber<FifoChannelHandler<Sample>>,
    decoder: &mut StatusDecoder,
    args: &StatusArgs,
    interrupt: I,
    out: &mut dyn FnMut(&str) -> Result<bool>,
) -> Result<ExitCode>
where
    I: Future<Output = Result<()>>,
{
    let robot = &args.robot;
    let timeout = args.remote.timeout;
    tokio::pin!(interrupt);
    let mut faults = FaultTracker::default();
    let mut first = true;
    let mut silent = false;
    let mut deadline = Instant::now() + timeout;
    loop {
        tokio::select! {
            result = &mut interrupt => {
                result?;
                return Ok(ExitCode::SUCCESS);
            }
            () = tokio::time::sleep_until(deadline), if !silent => {
                if first {
                    eprintln!("no status from {robot} within {}: {}", secs(timeout), unreachable_hint());
                    return Ok(ExitCode::from(1));
                }
                eprintln!("(no status from {robot} for {}; still watching)", secs(timeout));
                silent = true;
            }
            sample = subscriber.recv_async() => {
                let sample = sample.map_err(|_| anyhow::anyhow!("the status subscription of {robot} ended"))?;
                let Some(status) = decoder.decode(&sample).await else { continue };
                deadline = Instant::now() + timeout;
                silent = false;
                let new = if first {
                    let earlier = faults.prime(&status);
                    if earlier > 0 && !args.json {
                        let s = if earlier == 1 { "" } else { "s" };
                        if !out(&format!(
                            "({earlier} earlier fault{s} in the log: newheel status {robot})"
                        ))? {
                            return Ok(ExitCode::SUCCESS);
                        }
                    }
                    Vec::new()
                } else {
                    faults.update(&status)
                };
                first = false;
                let mut lines = Vec::with_capacity(1 + new.len());
                if args.json {
                    lines.push(serde_json::to_string(&status).context("encoding the status")?);
                } else {
                    lines.push(format_update(&status));
                    lines.extend(new.iter().map(|f| format!("FAULT {}", format_fault(f))));
                }
                for line in lines {
                    if !out(&line)? {
                        // stdout closed (`| head`): nobody is watching.
                        return Ok(ExitCode::SUCCESS);
                    }
                }
            }
        }
    }
}

/// Decodes the samples of a status subscription.
///
/// A sample that does not decode (a body agent whose postcard a field
/// skipped when `None` made unreadable, another protocol version, ...) is
/// replaced, when a fallback is set, by the robot's status queried as JSON
/// (`status?format=json`). If that fails too, stderr is told once per run
/// of bad samples, not ten times a second.
#[derive(Debug, Default)]
pub struct StatusDecoder {
    fallback: Option<(Session, RobotId, Duration)>,
    failing: bool,
}

impl StatusDecoder {
    /// A decoder that queries `robot`'s status as JSON on `session`
    /// (waiting at most `timeout`) when a sample does not decode.
    pub fn with_fallback(session: Session, robot: RobotId, timeout: Duration) -> Self {
        Self {
            fallback: Some((session, robot, timeout)),
            failing: false,
        }
    }

    /// The status in `sample` (or, failing that, from the JSON fallback);
    /// `None` if neither gives one.
    pub async fn decode(&mut self, sample: &Sample) -> Option<RobotStatus> {
        let err = match decode_sample::<RobotStatus>(sample) {
            Ok(status) => {
                self.failing = false;
                return Some(status);
            }
            Err(e) => e,
        };
        if let Some((session, robot, timeout)) = &self.fallback {
            match query_status(session, robot, *timeout).await {
                Ok(Some(status)) => {
                    tracing::debug!(
                        "a status sample did not decode ({}); used the JSON query instead",
                        error_chain(&err)
                    );
                    self.failing = false;
                    return Some(status);
                }
                Ok(None) => tracing::debug!("the JSON status fallback got no answer"),
                Err(e) => tracing::debug!("the JSON status fallback failed: {}", error_chain(&e)),
            }
        }
        if !self.failing {
            eprintln!(
                "ignoring statuses on {} that do not decode: {}",
                sample.key_expr(),
                error_chain(&err)
            );
        }
        self.failing = true;
        None
    }
}

/// Distance (m) and absolute heading error (rad, wrapped to [0, π]) from
/// `pose` to `goal`.
pub fn pose_error(pose: Pose2, goal: Pose2) -> (f64, f64) {
    let distance = (goal.x - pose.x).hypot(goal.y - pose.y);
    (distance, wrap_angle(goal.theta - pose.theta).abs())
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

fn online_count(s: &RobotStatus) -> usize {
    s.wheels.iter().filter(|w| w.online).count()
}

fn pose_text(p: Pose2) -> String {
    format!("x {:.3} m, y {:.3} m, θ {:.3} rad", p.x, p.y, p.theta)
}

/// One fault for people: `t 10.00 s  w3 steer: message`.
pub fn format_fault(f: &Fault) -> String {
    let mut o = format!("t {:.2} s ", f.t);
    if let Some(w) = &f.wheel {
        let _ = write!(o, " {w}");
    }
    if let Some(k) = f.kind {
        let _ = write!(o, " {}", k.as_str());
    }
    if f.wheel.is_some() || f.kind.is_some() {
        o.push(':');
    }
    let _ = write!(o, " {}", f.message);
    o
}

/// The compact one-line form `status --watch` prints per update.
pub fn format_update(s: &RobotStatus) -> String {
    let mut o = format!(
        "t {:.2} s  {} {} DOF  pose {:+.3} {:+.3} {:+.3}  wheels {}/{}",
        s.t,
        s.mode.as_str(),
        s.dof,
        s.pose.x,
        s.pose.y,
        s.pose.theta,
        online_count(s),
        s.wheels.len()
    );
    if let Some(goal) = s.goal {
        let (distance, heading) = pose_error(s.pose, goal);
        let _ = write!(o, "  goal {distance:.2} m {heading:.2} rad");
        if s.goal_reached {
            o.push_str(" reached");
        }
    }
    if !s.eject_recommended.is_empty() {
        let ids: Vec<&str> = s.eject_recommended.iter().map(|w| w.as_str()).collect();
        let _ = write!(o, "  EJECT {}", ids.join(","));
    }
    o
}

/// The full report `newheel status` prints: mode, DOF, ICR, pose, twist,
/// goal, a wheel table, ejection advice and the last faults.
pub fn format_status(s: &RobotStatus) -> String {
    let mut o = String::new();
    let _ = write!(o, "robot {}  (body time {:.2} s", s.robot, s.t);
    if s.protocol != newheel_schemas::PROTOCOL_VERSION {
        let _ = write!(
            o,
            ", protocol {} but this CLI speaks {}",
            s.protocol,
            newheel_schemas::PROTOCOL_VERSION
        );
    }
    let _ = writeln!(o, ")");
    let _ = writeln!(
        o,
        "mode      {} (requested {}), {} DOF",
        s.mode.as_str(),
        s.requested_mode.as_str(),
        s.dof
    );
    motion_lines(&mut o, s);
    wheel_table(&mut o, s);
    if !s.eject_recommended.is_empty() {
        let _ = writeln!(o);
        for w in &s.eject_recommended {
            let _ = writeln!(o, "EJECT RECOMMENDED: {w} (newheel eject {} {w})", s.robot);
        }
    }
    if !s.faults.is_empty() {
        let _ = writeln!(o);
        let shown = s.faults.len().min(FAULTS_SHOWN);
        let _ = writeln!(
            o,
            "faults (last {shown} of {}, oldest first):",
            s.faults.len()
        );
        for f in &s.faults[s.faults.len() - shown..] {
            let _ = writeln!(o, "  {}", format_fault(f));
        }
    }
    o
}

/// The ICR, pose, twist and goal lines of [`format_status`].
fn motion_lines(o: &mut String, s: &RobotStatus) {
    match s.icr {
        Some(c) => {
            let _ = writeln!(o, "ICR       x {:.3} m, y {:.3} m (body frame)", c.x, c.y);
        }
        None => {
            let _ = writeln!(o, "ICR       none (translating or standing still)");
        }
    }
    let _ = writeln!(o, "pose      {} (odometry frame)", pose_text(s.pose));
    let _ = writeln!(
        o,
        "twist     vx {:.3} m/s, vy {:.3} m/s, wz {:.3} rad/s (body frame)",
        s.twist.vx, s.twist.vy, s.twist.wz
    );
    match s.goal {
        Some(goal) => {
            let (distance, heading) = pose_error(s.pose, goal);
            let state = if s.goal_reached {
                "reached".to_owned()
            } else {
                format!("not reached: {distance:.3} m, {heading:.3} rad away")
            };
            let _ = writeln!(o, "goal      {}: {state}", pose_text(goal));
        }
        None if s.goal_reached => {
            let _ = writeln!(o, "goal      none (the last goal was reached)");
        }
        None => {
            let _ = writeln!(o, "goal      none");
        }
    }
}

/// The wheel count line and the per-wheel table of [`format_status`].
fn wheel_table(o: &mut String, s: &RobotStatus) {
    let _ = write!(o, "wheels    {}/{} online", online_count(s), s.wheels.len());
    if !s.ejected.is_empty() {
        let ids: Vec<&str> = s.ejected.iter().map(|w| w.as_str()).collect();
        let _ = write!(o, "; ejected: {}", ids.join(", "));
    }
    let _ = writeln!(o);
    if !s.wheels.is_empty() {
        let _ = writeln!(o);
        let _ = writeln!(
            o,
            "{:<12} {:<6} {:>7} {:>7} {:>7}  {:<5} {:<5} {:>8} {:>8} {:>8} {:>8} {:>8}",
            "wheel",
            "online",
            "mount x",
            "y",
            "yaw",
            "steer",
            "drive",
            "heading",
            "speed",
            "tgt hdg",
            "tgt spd",
            "residual"
        );
        let _ = writeln!(
            o,
            "{:<12} {:<6} {:>7} {:>7} {:>7}  {:<5} {:<5} {:>8} {:>8} {:>8} {:>8} {:>8}",
            "", "", "m", "m", "rad", "", "", "rad", "m/s", "rad", "m/s", "m/s"
        );
        for w in &s.wheels {
            let failed = |f: bool| if f { "FAIL" } else { "ok" };
            let _ = writeln!(
                o,
                "{:<12} {:<6} {:>7.3} {:>7.3} {:>7.3}  {:<5} {:<5} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.4}",
                w.id.as_str(),
                yes(w.online),
                w.mount.x,
                w.mount.y,
                w.mount.yaw,
                failed(w.steer_failed),
                failed(w.drive_failed),
                w.heading,
                w.speed,
                w.target_heading,
                w.target_speed,
                w.residual
            );
        }
    }
}

#[cfg(test)]
mod tests;
