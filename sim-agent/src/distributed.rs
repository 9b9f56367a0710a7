//! Running a scenario distributed, in real time, over Zenoh on loopback:
//! the simulator, one body agent and one wheel agent per module, each on its
//! own session (in this process), talking only through the network. The
//! driver commands the robot like any peer (`newheel/<robot>/cmd`) and reads
//! the ground truth from the world.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use newheel_body_agent::{BodyAgentConfig, BodyConfig};
use newheel_formats::record::Recorder;
use newheel_net::query::{Outcome, send_command};
use newheel_net::record::{LiveOptions, record_live};
use newheel_net::{Mode, ZenohArgs, decode_sample, open_listening, open_session, random_instance};
use newheel_schemas::{
    Command, FailureKind, GotoCommand, MotionMode, Pose2, RobotStatus, WheelCommand, WheelId, keys,
};
use newheel_wheel_agent::core::WheelCoreConfig;
use newheel_wheel_agent::{HardwareKind, WheelAgentConfig};
use tokio::sync::watch;
use zenoh::Session;

use crate::physics::{HwFault, Robot};
use crate::run::{
    DetectionResult, ForceStats, PhaseResult, REACH_HEADING_RAD, REACH_POSITION_M, RunResult,
    SAMPLE_PERIOD,
};
use crate::scenario::Scenario;
use crate::server::{self, SharedWorld, World};
use crate::trace::{PhaseMark, Trace};

/// Where and how to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// Where the simulator's router listens, e.g. `tcp/127.0.0.1:7447`
    /// (the demo) or `tcp/127.0.0.1:0` (tests).
    pub listen: String,
    /// Print what happens (mode changes, ejections, goals) to stderr.
    pub narrate: bool,
    /// Record the robot over Zenoh into this MCAP file (as `newheel
    /// record` does), from before discovery to the end of the run.
    pub record: Option<std::path::PathBuf>,
}

struct Agents {
    stop: watch::Sender<bool>,
    tasks: Vec<tokio::task::JoinHandle<Result<()>>>,
    sessions: Vec<Session>,
}

async fn stopped(mut rx: watch::Receiver<bool>) {
    while !*rx.borrow() {
        if rx.changed().await.is_err() {
            return;
        }
    }
}

/// Runs `scenario` distributed. Returns the same results as the fast mode.
pub async fn run_distributed(scenario: &Scenario, opts: &Options) -> Result<(RunResult, Trace)> {
    let model = crate::run::load_robot(&scenario.robot)
        .with_context(|| format!("loading {}", scenario.robot.display()))?;
    let robot_id = model.id().clone();
    let start = scenario.start_pose();
    let world: SharedWorld = Arc::new(Mutex::new(World {
        terrain: scenario.terrain.clone(),
        robots: vec![Robot::from_model(&model, start)],
        t: 0.0,
    }));
    // The simulator's router: everyone connects here.
    let mut hub_args = ZenohArgs::loopback_test(false, vec![]);
    hub_args.mode = Some(Mode::Router);
    hub_args.listen = vec![opts.listen.clone()];
    let (hub, endpoint) = open_listening(&hub_args)
        .await
        .with_context(|| format!("listening on {}", opts.listen))?;
    if opts.narrate {
        eprintln!(
            "simulator listening on {endpoint} (try: newheel status {robot_id} -e {endpoint})"
        );
    }
    let (stop, stop_rx) = watch::channel(false);
    let mut agents = Agents {
        stop,
        tasks: Vec::new(),
        sessions: Vec::new(),
    };
    // Peers listen too (gossip meshes them), with the admin space off.
    let peer_args = ZenohArgs {
        admin_space: false,
        ..ZenohArgs::loopback_test(true, vec![endpoint.clone()])
    };
    let recording = match &opts.record {
        Some(path) => {
            let rec = Recorder::create(path, robot_id.clone())
                .with_context(|| format!("creating {}", path.display()))?;
            let (s, rx) = (hub.clone(), stop_rx.clone());
            Some(tokio::spawn(async move {
                record_live(&s, rec, &LiveOptions::default(), stopped(rx)).await
            }))
        }
        None => None,
    };
    {
        let w = world.clone();
        let s = hub.clone();
        let rx = stop_rx.clone();
        agents.tasks.push(tokio::spawn(async move {
            server::serve(w, s, 1e-3, stopped(rx)).await
        }));
    }
    {
        let mut core = BodyConfig::new(robot_id.clone());
        core.body = model.body().clone();
        core.terrain = scenario.terrain.at(start.x, start.y);
        core.auto_eject = scenario.auto_eject;
        if !scenario.detectors.body() {
            core.detection = None;
        }
        let cfg = BodyAgentConfig::new(core, random_instance());
        let s = open_session(&peer_args).await?;
        agents.sessions.push(s.clone());
        let rx = stop_rx.clone();
        agents.tasks.push(tokio::spawn(async move {
            newheel_body_agent::run(cfg, s, stopped(rx)).await
        }));
    }
    for w in model.wheels() {
        let mut core = WheelCoreConfig::new(w.id.clone(), random_instance(), w.limits);
        if !scenario.detectors.wheel() {
            core.detection = None;
        }
        let cfg = WheelAgentConfig {
            core,
            hardware: HardwareKind::Sim,
            coupling: None,
        };
        let s = open_session(&peer_args).await?;
        agents.sessions.push(s.clone());
        let rx = stop_rx.clone();
        agents.tasks.push(tokio::spawn(async move {
            newheel_wheel_agent::run(cfg, s, stopped(rx)).await
        }));
    }
    // Latest status, from the 10 Hz publication.
    let status: Arc<Mutex<Option<RobotStatus>>> = Arc::default();
    let sink = status.clone();
    let _status_sub = hub
        .declare_subscriber(keys::status(&robot_id))
        .callback(move |s| {
            if let Ok(st) = decode_sample::<RobotStatus>(&s)
                && let Ok(mut g) = sink.lock()
            {
                *g = Some(st);
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)?;
    let latest =
        |status: &Arc<Mutex<Option<RobotStatus>>>| status.lock().ok().and_then(|g| g.clone());
    // Wait for every wheel to be discovered.
    let n = model.len();
    let t0 = tokio::time::Instant::now();
    loop {
        if latest(&status).is_some_and(|s| s.wheels.iter().filter(|w| w.online).count() == n) {
            break;
        }
        if t0.elapsed() > Duration::from_secs(20) {
            bail!("the body did not discover all {n} wheels within 20 s");
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    if opts.narrate {
        eprintln!("robot {robot_id}: {n} wheels discovered");
    }
    let ids: Vec<String> = model.wheels().iter().map(|w| w.id.to_string()).collect();
    let mut trace = Trace::for_model(&scenario.name, &model);
    let mut results: Vec<PhaseResult> = Vec::new();
    let cmd = |c: Command| {
        let hub = hub.clone();
        let r = robot_id.clone();
        async move { send_command(&hub, &r, &c, Duration::from_secs(3)).await }
    };
    for phase in &scenario.phases {
        if opts.narrate {
            eprintln!(
                "phase {:?}: goal ({:.2}, {:.2}, {:.2})",
                phase.name, phase.goal[0], phase.goal[1], phase.goal[2]
            );
        }
        {
            let Ok(mut w) = world.lock() else {
                bail!("world lock poisoned")
            };
            for id in &phase.repairs {
                if let Some((r, k)) = WheelId::new(id.clone())
                    .ok()
                    .and_then(|id| w.module_mut(&id))
                {
                    w.robots[r].modules[k].fault = HwFault::default();
                }
            }
            if phase.reset {
                w.robots[0].reset(start);
            }
        }
        if phase.reset {
            cmd(Command::SetPose(start)).await?;
        }
        let goal = Pose2 {
            x: phase.goal[0],
            y: phase.goal[1],
            theta: phase.goal[2],
        };
        trace.phases.push(PhaseMark {
            name: phase.name.clone(),
            start: trace.samples.len(),
            goal,
        });
        let phase_t0 = tokio::time::Instant::now();
        let mut failures: Vec<_> = phase.failures.clone();
        let mut ejections: Vec<_> = phase.ejections.clone();
        let mut goal_sent = false;
        let mut modes: Vec<MotionMode> = Vec::new();
        let mut eject_advice: Vec<String> = Vec::new();
        let mut path = 0.0;
        let mut last_pose = start;
        let mut forces = ForceStats::new(model.len());
        let energy0: f64 = world
            .lock()
            .map(|w| w.robots[0].modules.iter().map(|m| m.energy).sum())
            .unwrap_or(0.0);
        let mut reached_at = None;
        let mut detections: Vec<DetectionResult> = Vec::new();
        let mut ejected: Vec<String> = Vec::new();
        // The status must first show this goal as not yet reached: the
        // previous phase may have had the same goal.
        let mut seen_unreached = false;
        let mut sample_tick = tokio::time::interval(Duration::from_secs_f64(SAMPLE_PERIOD));
        loop {
            sample_tick.tick().await;
            let tp = phase_t0.elapsed().as_secs_f64();
            let due: Vec<_> = failures.iter().filter(|f| f.at <= tp).cloned().collect();
            failures.retain(|f| f.at > tp);
            for f in due {
                if let Ok(mut w) = world.lock()
                    && let Some((r, k)) = WheelId::new(f.wheel.clone())
                        .ok()
                        .and_then(|id| w.module_mut(&id))
                {
                    let m = &mut w.robots[r].modules[k];
                    m.fault.steer |= matches!(f.kind, FailureKind::Steer | FailureKind::Both);
                    m.fault.drive |= matches!(f.kind, FailureKind::Drive | FailureKind::Both);
                    m.fault.silent = f.silent;
                }
                if opts.narrate {
                    eprintln!(
                        "  t {tp:5.1} s: {} {} motor fails{}",
                        f.wheel,
                        f.kind.as_str(),
                        if f.silent { " (silently)" } else { "" }
                    );
                }
            }
            let due: Vec<_> = ejections.iter().filter(|e| e.at <= tp).cloned().collect();
            ejections.retain(|e| e.at > tp);
            for e in due {
                let wheel = WheelId::new(e.wheel.clone())?;
                let out = cmd(Command::Eject(WheelCommand { wheel })).await?;
                if opts.narrate {
                    eprintln!("  t {tp:5.1} s: eject {}: {out:?}", e.wheel);
                }
            }
            if !goal_sent && tp >= 0.3 {
                match cmd(Command::Goto(GotoCommand {
                    x: goal.x,
                    y: goal.y,
                    theta: goal.theta,
                }))
                .await?
                {
                    Outcome::Ack(_) => goal_sent = true,
                    other => bail!("the body refused the goal: {other:?}"),
                }
            }
            let st = latest(&status);
            if let Some(st) = &st {
                if modes.last() != Some(&st.mode) {
                    modes.push(st.mode);
                    if opts.narrate {
                        eprintln!("  t {tp:5.1} s: mode {} ({} DOF)", st.mode.as_str(), st.dof);
                    }
                }
                // Detections, timed on the phase clock: the status is as of
                // now, so a fault `st.t - f.t` old happened that long ago.
                for f in &st.faults {
                    let (Some(d), Some(wheel)) = (f.detection, &f.wheel) else {
                        continue;
                    };
                    let t_s = tp - (st.t - f.t);
                    let kind = f.kind.unwrap_or(FailureKind::Both);
                    if detections.iter().any(|x| {
                        x.wheel == wheel.as_str()
                            && x.detector == d.evidence.detector
                            && x.kind == kind
                    }) || t_s < 0.0
                    {
                        continue;
                    }
                    if opts.narrate {
                        eprintln!("  t {t_s:5.1} s: {}", f.message);
                    }
                    detections.push(DetectionResult {
                        wheel: wheel.to_string(),
                        kind,
                        t_s,
                        by: d.by,
                        detector: d.evidence.detector,
                        value: d.evidence.value,
                        threshold: d.evidence.threshold,
                        action: d.action.to_string(),
                        latency_s: phase
                            .failures
                            .iter()
                            .filter(|x| x.wheel == wheel.as_str() && x.at <= t_s)
                            .map(|x| t_s - x.at)
                            .reduce(f64::min),
                    });
                }
                for w in &st.ejected {
                    if !ejected.contains(&w.to_string()) {
                        ejected.push(w.to_string());
                    }
                }
                for w in &st.eject_recommended {
                    if !eject_advice.contains(&w.to_string()) {
                        eject_advice.push(w.to_string());
                        if opts.narrate {
                            eprintln!("  t {tp:5.1} s: ejection of {w} recommended");
                        }
                    }
                }
            }
            let Ok(w) = world.lock() else {
                bail!("world lock poisoned")
            };
            let r = &w.robots[0];
            path += (r.pose.x - last_pose.x).hypot(r.pose.y - last_pose.y);
            last_pose = r.pose;
            forces.record(r);
            trace.samples.push(crate::run::sample_of(
                w.t,
                r,
                st.as_ref().map_or(r.pose, |s| s.pose),
                st.as_ref().map_or(MotionMode::Immobile, |s| s.mode),
            ));
            let same_goal = st.as_ref().is_some_and(|s| {
                s.goal
                    .is_some_and(|g| (g.x - goal.x).abs() < 1e-9 && (g.y - goal.y).abs() < 1e-9)
            });
            if goal_sent && same_goal && st.as_ref().is_some_and(|s| !s.goal_reached) {
                seen_unreached = true;
            }
            if seen_unreached && same_goal && st.as_ref().is_some_and(|s| s.goal_reached) {
                reached_at = Some(tp);
                if opts.narrate {
                    eprintln!("  t {tp:5.1} s: goal reached");
                }
                break;
            }
            if tp >= phase.timeout {
                break;
            }
        }
        let Ok(w) = world.lock() else {
            bail!("world lock poisoned")
        };
        let r = &w.robots[0];
        let err = crate::run::pose_error(r.pose, goal);
        results.push(PhaseResult {
            name: phase.name.clone(),
            reached: reached_at.is_some()
                && err.position_m <= REACH_POSITION_M
                && err.heading_rad <= REACH_HEADING_RAD,
            time_s: reached_at.unwrap_or(phase_t0.elapsed().as_secs_f64()),
            final_pose: r.pose,
            pose_error: err,
            path_length_m: path,
            modes,
            wheels: forces.wheels(r),
            energy_j: r.modules.iter().map(|m| m.energy).sum::<f64>() - energy0,
            eject_recommended: eject_advice,
            ejected,
            detections,
        });
    }
    let _ = agents.stop.send(true);
    if let (Some(task), Some(path)) = (recording, &opts.record) {
        let stats = task
            .await
            .context("the recorder task")?
            .with_context(|| format!("recording into {}", path.display()))?;
        if opts.narrate {
            eprintln!(
                "recorded {} messages on {} channels into {}",
                stats.messages,
                stats.channels,
                path.display()
            );
        }
    }
    for t in agents.tasks.drain(..) {
        let _ = tokio::time::timeout(Duration::from_secs(5), t).await;
    }
    for s in agents.sessions.drain(..) {
        let _ = s.close().await;
    }
    let _ = hub.close().await;
    Ok((crate::run::combine(&scenario.name, &ids, results)?, trace))
}
