//! The body agent's Zenoh shell. It only translates between the network
//! and [`BodyCore`]:
//! - wheel liveliness (subscriber with history) and info fetches (queries
//!   with retries) become events through one bounded channel;
//! - wheel states land in a latest-wins map, with their arrival times,
//!   drained every tick and every 5 ms watchdog check;
//! - `cmd_vel` is a latest-wins slot with a wake-up;
//! - `cmd` queries wait in a small bounded queue; when it is full the
//!   query is answered `busy` at once rather than blocking Zenoh;
//! - `status` queries are answered from the latest snapshot straight from
//!   the callback, so they stay answerable under load.

use std::collections::HashMap;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use newheel_net::{
    NetError, decode_payload, decode_sample, encode_payload, format_of, parameters_want_json,
};
use newheel_core::refusals::RefusalLog;
use newheel_schemas::{
    CodecError, Command, CommandReply, DriveCommand, ErrorCode, InstanceId, Refusals, RobotStatus,
    WheelId, WheelInfo, WheelState, WireFormat, keys,
};
use tokio::sync::{Notify, mpsc};
use tokio::time::MissedTickBehavior;
use zenoh::Session;
use zenoh::Wait;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Query;
use zenoh::sample::SampleKind;

use crate::core::{BodyAction, BodyConfig, BodyCore, BodyEvent, RefusalKind};

/// Everything a body agent runs with.
#[derive(Debug, Clone)]
pub struct BodyAgentConfig {
    /// The core's configuration.
    pub core: BodyConfig,
    /// Status publication period.
    pub status_period: Duration,
    /// Attempts at fetching a wheel's info.
    pub info_attempts: u32,
    /// Timeout of the first info query; each retry doubles it.
    pub info_timeout: Duration,
    /// How long to look for another body of the same robot at start.
    pub duplicate_probe: Duration,
}

impl BodyAgentConfig {
    /// Defaults around `core`.
    pub fn new(mut core: BodyConfig, instance: InstanceId) -> Self {
        core.instance = instance;
        BodyAgentConfig {
            core,
            status_period: Duration::from_millis(100),
            info_attempts: 5,
            // 100, 200, 400, 800, 1600 ms: a wheel whose queryable was not
            // yet reachable when its token arrived joins ~100 ms later, not
            // 500 ms later (the join-time tail in newheel-bench).
            info_timeout: Duration::from_millis(100),
            duplicate_probe: Duration::from_millis(300),
        }
    }
}

/// Depth of the command queue; beyond it commands are answered `busy`.
pub const COMMAND_QUEUE: usize = 64;
/// Depth of the discovery event queue.
pub const EVENT_QUEUE: usize = 1024;

#[derive(Debug, Clone, Copy)]
struct Clock(Instant);

/// How often the watchdog looks for silent wheels between control ticks.
const WATCHDOG_CHECK: Duration = Duration::from_millis(5);

/// The latest state of each wheel process, with its arrival time (s on the
/// agent's clock): the watchdog counts from when a state arrived, not from
/// the tick that read it.
type StateMap = HashMap<(WheelId, InstanceId), (WheelState, f64)>;

/// Resolves at agent time `at` (s); never when `None`.
async fn extra_tick(clock: &Clock, at: Option<f64>) {
    match at {
        Some(at) => {
            let wait = (at - clock.now()).max(0.0);
            tokio::time::sleep(Duration::from_secs_f64(wait)).await;
        }
        None => std::future::pending::<()>().await,
    }
}

/// Hands the states that arrived since the last call to the core, each at
/// its arrival time.
fn drain_states(states: &Mutex<StateMap>, core: &mut BodyCore, actions: &mut Vec<BodyAction>) {
    let drained: Vec<((WheelId, InstanceId), (WheelState, f64))> = states
        .lock()
        .map(|mut m| m.drain().collect())
        .unwrap_or_default();
    for ((wheel, _), (state, at)) in drained {
        core.handle(at, BodyEvent::WheelState { wheel, state }, actions);
    }
}

impl Clock {
    fn now(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

#[derive(Debug, Default)]
struct CmdVelSlot {
    latest: Mutex<Option<DriveCommand>>,
    wake: Notify,
}

/// What the shell refused before the core saw it (payloads that did not
/// decode or were out of range), counted and logged at most once a second
/// per kind. The status adds these to the core's own counts.
#[derive(Debug)]
struct ShellRefusals {
    counts: Mutex<(Refusals, RefusalLog)>,
    clock: Clock,
}

impl ShellRefusals {
    fn new(clock: Clock) -> Self {
        ShellRefusals {
            counts: Mutex::new((Refusals::default(), RefusalLog::new())),
            clock,
        }
    }

    fn note(&self, kind: RefusalKind, why: impl std::fmt::Display) {
        let now = self.clock.now();
        let line = self.counts.lock().ok().and_then(|mut g| {
            let c = kind.counter(&mut g.0);
            *c = c.saturating_add(1);
            g.1.note(now, kind.what(), why)
        });
        if let Some(line) = line {
            tracing::warn!("{line}");
        }
    }

    fn flush(&self) {
        let now = self.clock.now();
        let lines = self
            .counts
            .lock()
            .map(|mut g| g.1.flush(now))
            .unwrap_or_default();
        for line in lines {
            tracing::warn!("{line}");
        }
    }

    /// `core` plus what the shell refused.
    fn add_to(&self, core: Refusals) -> Refusals {
        let shell = self.counts.lock().map(|g| g.0).unwrap_or_default();
        Refusals {
            states: core.states.saturating_add(shell.states),
            cmd_vel: core.cmd_vel.saturating_add(shell.cmd_vel),
            commands: core.commands.saturating_add(shell.commands),
            announcements: core.announcements.saturating_add(shell.announcements),
        }
    }
}

/// Answers a command query on the robot's own `cmd` key (a wildcard query
/// gets the concrete key back, as Zenoh expects).
fn reply(query: &Query, key: &str, reply: &CommandReply, json: bool) {
    let format = if json {
        WireFormat::Json
    } else {
        WireFormat::Postcard
    };
    match encode_payload(reply, format) {
        Ok((payload, encoding)) => {
            if let Err(e) = query.reply(key, payload).encoding(encoding).wait() {
                tracing::warn!("command reply failed: {e}");
            }
        }
        Err(e) => tracing::warn!("command reply not encoded: {e:#}"),
    }
}

/// The query asked in JSON (payload or `format=json`): answer in JSON.
fn wants_json(query: &Query) -> bool {
    parameters_want_json(query.parameters())
        || query
            .encoding()
            .is_some_and(|e| format_of(e) == WireFormat::Json)
}

async fn other_bodies(session: &Session, cfg: &BodyAgentConfig) -> Result<Vec<InstanceId>> {
    let replies = session
        .liveliness()
        .get(keys::body_alive_all(&cfg.core.robot))
        .timeout(cfg.duplicate_probe)
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("looking for other body agents")?;
    let mut found = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(sample) = r.result()
            && let Some((_, inst)) = keys::parse_body_alive(sample.key_expr().as_str())
            && inst != cfg.core.instance
        {
            found.push(inst);
        }
    }
    Ok(found)
}

fn spawn_fetch(
    session: &Session,
    cfg: &BodyAgentConfig,
    wheel: WheelId,
    instance: InstanceId,
    tx: mpsc::Sender<BodyEvent>,
    refusals: Arc<ShellRefusals>,
) {
    let session = session.clone();
    let key = keys::wheel_info(&cfg.core.robot, &wheel);
    let (attempts, timeout) = (cfg.info_attempts, cfg.info_timeout);
    tokio::spawn(async move {
        let mut timeout = timeout;
        for attempt in 1..=attempts {
            // No consolidation: the one reply we want streams in at once
            // rather than waiting for every route to finish.
            let replies = match session
                .get(key.as_str())
                .consolidation(zenoh::query::ConsolidationMode::None)
                .timeout(timeout)
                .await
            {
                Ok(r) => r,
                Err(e) => {
                    tracing::warn!("{wheel}: info query failed: {e}");
                    return;
                }
            };
            while let Ok(r) = replies.recv_async().await {
                match r.result() {
                    Ok(sample) => match decode_sample::<WheelInfo>(sample) {
                        Ok(info) if info.instance == instance => {
                            let _ = tx.send(BodyEvent::WheelInfo(info)).await;
                            return;
                        }
                        Ok(info) => tracing::debug!(
                            "{wheel}: info from instance {} (want {instance})",
                            info.instance
                        ),
                        Err(e) => {
                            refusals
                                .note(RefusalKind::Announcement, format_args!("{wheel}: {e:#}"));
                        }
                    },
                    Err(e) => tracing::debug!(
                        "{wheel}: info error reply: {:?}",
                        e.payload().try_to_string()
                    ),
                }
            }
            tracing::debug!("{wheel}: no info on attempt {attempt}");
            timeout *= 2;
            // Replies may end at once when no route to the queryable exists
            // yet; give the declarations a moment to propagate.
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        refusals.note(
            RefusalKind::Announcement,
            format_args!("{wheel}: no info after {attempts} attempts; ignoring its token"),
        );
    });
}

/// Runs a body agent on `session` until `shutdown` resolves.
pub async fn run(
    config: BodyAgentConfig,
    session: Session,
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    let robot = config.core.robot.clone();
    if !keys::robot_id_allowed(&robot) {
        bail!("robot id {robot:?} is reserved");
    }
    let others = other_bodies(&session, &config).await?;
    if let Some(other) = others.first() {
        bail!(
            "robot {robot} already has a body agent (instance {other}, started earlier); this one (instance {}) refuses to start a second one",
            config.core.instance
        );
    }
    let clock = Clock(Instant::now());
    let mut core = BodyCore::new(config.core.clone());
    let _token = session
        .liveliness()
        .declare_token(keys::body_alive(&robot, config.core.instance))
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the body token")?;

    // Discovery events: liveliness and info results share one bounded queue.
    let (ev_tx, mut ev_rx) = mpsc::channel::<BodyEvent>(EVENT_QUEUE);
    let live_tx = ev_tx.clone();
    let _wheels = session
        .liveliness()
        .declare_subscriber(keys::wheel_alive_all(&robot))
        .history(true)
        .callback(move |sample| {
            let Some(k) = keys::parse_wheel_alive(sample.key_expr().as_str()) else {
                return;
            };
            let ev = match sample.kind() {
                SampleKind::Put => BodyEvent::WheelAlive {
                    wheel: k.wheel,
                    instance: k.instance,
                },
                SampleKind::Delete => BodyEvent::WheelGone {
                    wheel: k.wheel,
                    instance: k.instance,
                },
            };
            if live_tx.try_send(ev).is_err() {
                tracing::error!("discovery queue full: a liveliness event was dropped");
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the wheel liveliness subscriber")?;

    // Other bodies of this robot appearing later: the higher instance id
    // (the later start to the microsecond, see `random_instance`) refuses
    // to run, so exactly one body drives the wheels and it is the one that
    // started first. The wheels follow the same one (the oldest token).
    let (dup_tx, mut dup_rx) = mpsc::channel::<InstanceId>(8);
    let me = config.core.instance;
    let _bodies = session
        .liveliness()
        .declare_subscriber(keys::body_alive_all(&robot))
        // With history: a body already running when this one starts is
        // reported too, even if the start-up probe missed it.
        .history(true)
        .callback(move |sample| {
            if sample.kind() == SampleKind::Put
                && let Some((_, inst)) = keys::parse_body_alive(sample.key_expr().as_str())
                && inst != me
            {
                let _ = dup_tx.try_send(inst);
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the body liveliness subscriber")?;

    let refusals = Arc::new(ShellRefusals::new(clock));
    // Wheel states: latest wins per wheel process (a refused duplicate id
    // must not overwrite the admitted wheel's state). Drained every tick.
    let states: Arc<Mutex<StateMap>> = Arc::default();
    let sink = states.clone();
    let arrival = Clock(clock.0);
    let refused = refusals.clone();
    let _states = session
        .declare_subscriber(keys::wheel_state_all(&robot))
        .callback(move |sample| {
            let Some((_, wheel)) = keys::parse_wheel_leaf(sample.key_expr().as_str(), "state")
            else {
                return;
            };
            match decode_sample::<WheelState>(&sample) {
                Ok(s) => {
                    if let Ok(mut m) = sink.lock() {
                        m.insert((wheel, s.instance), (s, arrival.now()));
                    }
                }
                Err(e) => refused.note(
                    RefusalKind::State,
                    format_args!("{wheel}: {}", newheel_net::error_chain(&e)),
                ),
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the state subscriber")?;

    // Teleop: latest wins.
    let cmd_vel = Arc::new(CmdVelSlot::default());
    let slot = cmd_vel.clone();
    let refused = refusals.clone();
    let _cmd_vel = session
        .declare_subscriber(keys::cmd_vel(&robot))
        .callback(move |sample| match decode_sample::<DriveCommand>(&sample) {
            Ok(d) => {
                if let Ok(mut g) = slot.latest.lock() {
                    *g = Some(d);
                }
                slot.wake.notify_one();
            }
            Err(e) => refused.note(RefusalKind::CmdVel, newheel_net::error_chain(&e)),
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the cmd_vel subscriber")?;

    // Commands: a bounded queue; answered `busy` when full.
    let (cmd_tx, mut cmd_rx) = mpsc::channel::<Query>(COMMAND_QUEUE);
    let cmd_key = keys::cmd(&robot);
    let busy_key = cmd_key.clone();
    let _cmd = session
        .declare_queryable(keys::cmd(&robot))
        .callback(move |query| {
            if let Err(mpsc::error::TrySendError::Full(q) | mpsc::error::TrySendError::Closed(q)) =
                cmd_tx.try_send(query)
            {
                let json = wants_json(&q);
                reply(
                    &q,
                    &busy_key,
                    &CommandReply::error(ErrorCode::Busy, "command queue full; try again"),
                    json,
                );
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the command queryable")?;

    // Status: answered from the latest snapshot.
    let snapshot: Arc<Mutex<RobotStatus>> = Arc::new(Mutex::new(core.status(0.0)));
    let served = snapshot.clone();
    let status_key = keys::status(&robot);
    let _status_q = session
        .declare_queryable(keys::status(&robot))
        .callback(move |query| {
            let status = served.lock().ok().map(|g| g.clone());
            let Some(status) = status else { return };
            let format = if wants_json(&query) {
                WireFormat::Json
            } else {
                WireFormat::Postcard
            };
            match encode_payload(&status, format) {
                Ok((payload, encoding)) => {
                    if let Err(e) = query
                        .reply(status_key.as_str(), payload)
                        .encoding(encoding)
                        .wait()
                    {
                        tracing::warn!("status reply failed: {e}");
                    }
                }
                Err(e) => tracing::warn!("status not encoded: {e:#}"),
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the status queryable")?;
    let status_pub = session
        .declare_publisher(keys::status(&robot))
        .congestion_control(CongestionControl::Drop)
        .priority(Priority::Data)
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the status publisher")?;

    tracing::info!(
        "body agent for robot {robot} running (instance {})",
        config.core.instance
    );
    let mut setpoints: HashMap<WheelId, Publisher<'static>> = HashMap::new();
    let mut actions: Vec<BodyAction> = Vec::new();
    let mut tick =
        tokio::time::interval(Duration::from_secs_f64(config.core.tick_period.max(1e-3)));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut watch = tokio::time::interval(WATCHDOG_CHECK);
    watch.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut status_tick = tokio::time::interval(config.status_period);
    status_tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    let mut published_revision = core.revision();
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => {
                drain_states(&states, &mut core, &mut actions);
                core.handle(clock.now(), BodyEvent::Tick, &mut actions);
            }
            _ = extra_tick(&clock, core.extra_tick_at()) => {
                // A cmd_vel that came too soon after a tick: tick for it
                // now that it is allowed.
                drain_states(&states, &mut core, &mut actions);
                core.handle(clock.now(), BodyEvent::Tick, &mut actions);
            }
            _ = watch.tick() => {
                // The watchdog between ticks: a silent wheel is dropped
                // within a few ms of its deadline, not at the next tick.
                drain_states(&states, &mut core, &mut actions);
                core.handle(clock.now(), BodyEvent::Watchdog, &mut actions);
            }
            _ = status_tick.tick() => {
                refusals.flush();
                let status = full_status(&core, &refusals, clock.now());
                publish_status(&status_pub, &status).await;
                if let Ok(mut g) = snapshot.lock() {
                    *g = status;
                }
            }
            Some(ev) = ev_rx.recv() => {
                core.handle(clock.now(), ev, &mut actions);
            }
            Some(query) = cmd_rx.recv() => {
                let json = wants_json(&query);
                let answer = match query.payload() {
                    None => CommandReply::error(ErrorCode::Malformed, "the command travels as the query payload; none was given"),
                    Some(p) => match decode_payload::<Command>(p, query.encoding().unwrap_or(&zenoh::bytes::Encoding::default())) {
                        Ok(cmd) => core.command(clock.now(), cmd, &mut actions),
                        Err(e) => {
                            refusals.note(RefusalKind::Command, newheel_net::error_chain(&e));
                            let code = match &e {
                                NetError::Codec(CodecError::Range(_)) => ErrorCode::OutOfRange,
                                _ => ErrorCode::Malformed,
                            };
                            CommandReply::error(code, newheel_net::error_chain(&e))
                        }
                    },
                };
                reply(&query, &cmd_key, &answer, json);
                if let Ok(mut g) = snapshot.lock() {
                    *g = full_status(&core, &refusals, clock.now());
                }
            }
            _ = cmd_vel.wake.notified() => {
                let d = cmd_vel.latest.lock().ok().and_then(|mut g| g.take());
                if let Some(d) = d {
                    let now = clock.now();
                    core.handle(now, BodyEvent::CmdVel(d), &mut actions);
                }
            }
            Some(other) = dup_rx.recv() => {
                if other < config.core.instance {
                    bail!("robot {robot} already has a body agent (instance {other}, started earlier); this one (instance {}) refuses to run", config.core.instance);
                }
                tracing::warn!("robot {robot}: another body agent (instance {other}, started later) appeared; it will refuse to run");
            }
        }
        perform(
            &session,
            &config,
            &mut actions,
            &mut setpoints,
            &ev_tx,
            &refusals,
        )
        .await;
        if core.revision() != published_revision {
            // A join, a loss, a failure or a mode change: tell watchers now.
            published_revision = core.revision();
            let status = full_status(&core, &refusals, clock.now());
            publish_status(&status_pub, &status).await;
            if let Ok(mut g) = snapshot.lock() {
                *g = status;
            }
        }
    }
    Ok(())
}

/// The core's status, with what the shell refused added.
fn full_status(core: &BodyCore, refusals: &ShellRefusals, now: f64) -> RobotStatus {
    let mut status = core.status(now);
    status.refused = refusals.add_to(status.refused);
    status
}

async fn publish_status(publisher: &Publisher<'static>, status: &RobotStatus) {
    match encode_payload(status, WireFormat::Postcard) {
        Ok((payload, encoding)) => {
            if let Err(e) = publisher.put(payload).encoding(encoding).await {
                tracing::warn!("status not published: {e}");
            }
        }
        Err(e) => tracing::warn!("status not encoded: {e:#}"),
    }
}

async fn perform(
    session: &Session,
    cfg: &BodyAgentConfig,
    actions: &mut Vec<BodyAction>,
    setpoints: &mut HashMap<WheelId, Publisher<'static>>,
    ev_tx: &mpsc::Sender<BodyEvent>,
    refusals: &Arc<ShellRefusals>,
) {
    for action in actions.drain(..) {
        match action {
            BodyAction::FetchInfo { wheel, instance } => spawn_fetch(
                session,
                cfg,
                wheel,
                instance,
                ev_tx.clone(),
                refusals.clone(),
            ),
            BodyAction::Setpoint { wheel, setpoint } => {
                if !setpoints.contains_key(&wheel) {
                    match session
                        .declare_publisher(keys::wheel_setpoint(&cfg.core.robot, &wheel))
                        .priority(Priority::RealTime)
                        .express(true)
                        .congestion_control(CongestionControl::Drop)
                        .await
                    {
                        Ok(p) => {
                            setpoints.insert(wheel.clone(), p);
                        }
                        Err(e) => {
                            tracing::warn!("{wheel}: setpoint publisher: {e}");
                            continue;
                        }
                    }
                }
                if let (Some(p), Ok((payload, encoding))) = (
                    setpoints.get(&wheel),
                    encode_payload(&setpoint, WireFormat::Postcard),
                ) && let Err(e) = p.put(payload).encoding(encoding).await
                {
                    tracing::warn!("{wheel}: setpoint not sent: {e}");
                }
            }
            BodyAction::Release { wheel } => {
                match encode_payload(&cfg.core.robot, WireFormat::Postcard) {
                    Ok((payload, encoding)) => {
                        if let Err(e) = session
                            .put(keys::hw_release(&wheel), payload)
                            .encoding(encoding)
                            .await
                        {
                            tracing::warn!("{wheel}: release request not sent: {e}");
                        }
                    }
                    Err(e) => tracing::warn!("{wheel}: release request not encoded: {e:#}"),
                }
            }
            BodyAction::Log(m) => tracing::info!("{}: {m}", cfg.core.robot),
            BodyAction::Warn(m) => tracing::warn!("{}: {m}", cfg.core.robot),
        }
    }
}
