//! What the body agent's shell listens on, and how each input reaches the
//! core without blocking Zenoh:
//! - wheel and body liveliness, info fetch results and commands become
//!   [`BodyEvent`]s through bounded channels (a full command queue is
//!   answered `busy` at once);
//! - wheel states land in a latest-wins map with their arrival times,
//!   drained before every tick and every 5 ms watchdog check;
//! - `cmd_vel` is a latest-wins slot with a wake-up;
//! - `status` queries are answered from the latest published snapshot
//!   straight from the callback, so they stay answerable under load.
//!
//! Payloads that do not decode are counted and logged (at most once a
//! second per kind) here, before the core sees them.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use newheel_core::refusals::RefusalLog;
use newheel_net::{
    NetError, decode_payload, decode_sample, encode_payload, error_chain, format_of,
    parameters_want_json, watch_tokens,
};
use newheel_schemas::{
    CodecError, Command, CommandReply, DriveCommand, ErrorCode, InstanceId, Refusals, RobotId,
    RobotStatus, WheelId, WheelInfo, WheelSetpoint, WheelState, WireFormat, keys,
};
use tokio::sync::{Notify, mpsc};
use zenoh::Session;
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Queryable};

use crate::event::BodyEvent;
use crate::faults::RefusalKind;

/// Depth of the command queue; beyond it commands are answered `busy`.
pub const COMMAND_QUEUE: usize = 64;
/// Depth of the event queue (liveliness, info results).
pub const EVENT_QUEUE: usize = 1024;

/// Seconds since the agent started: the core's clock.
#[derive(Debug, Clone, Copy)]
pub struct Clock(Instant);

impl Clock {
    /// Starts now.
    pub fn start() -> Self {
        Clock(Instant::now())
    }

    /// Seconds since the start.
    pub fn now(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// The latest state of each wheel process, with its arrival time (s on the
/// agent's clock): the watchdog counts from when a state arrived, not from
/// the tick that read it.
type StateMap = HashMap<(WheelId, InstanceId), (WheelState, f64)>;

/// The newest `cmd_vel` and a wake-up.
#[derive(Debug, Default)]
pub struct CmdVelSlot {
    latest: Mutex<Option<DriveCommand>>,
    /// Woken on every new `cmd_vel`.
    pub wake: Notify,
}

impl CmdVelSlot {
    /// Takes the newest `cmd_vel`, if one came since the last take.
    pub fn take(&self) -> Option<DriveCommand> {
        self.latest.lock().ok().and_then(|mut g| g.take())
    }
}

/// What the shell refused before the core saw it, counted and logged at
/// most once a second per kind; the status adds it to the core's counts.
#[derive(Debug)]
pub struct ShellRefusals {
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

    /// Counts one refusal of `kind` and logs it, rate-limited.
    pub fn note(&self, kind: RefusalKind, why: impl std::fmt::Display) {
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

    /// `status` with what the shell refused added to its counts.
    pub fn add_to(&self, mut status: RobotStatus) -> RobotStatus {
        let (shell, lines) = match self.counts.lock() {
            Ok(mut g) => (g.0, g.1.flush(self.clock.now())),
            Err(_) => (Refusals::default(), Vec::new()),
        };
        for line in lines {
            tracing::warn!("{line}");
        }
        let r = &mut status.refused;
        r.states = r.states.saturating_add(shell.states);
        r.cmd_vel = r.cmd_vel.saturating_add(shell.cmd_vel);
        r.commands = r.commands.saturating_add(shell.commands);
        r.announcements = r.announcements.saturating_add(shell.announcements);
        status
    }
}

/// The query asked in JSON (payload or `format=json`): answer in JSON.
pub fn wants_json(query: &Query) -> bool {
    parameters_want_json(query.parameters())
        || query
            .encoding()
            .is_some_and(|e| format_of(e) == WireFormat::Json)
}

/// Answers `query` with `value` on `key`, in the format it asked for.
pub fn reply<T: serde::Serialize>(query: &Query, key: &str, value: &T) {
    let format = if wants_json(query) {
        WireFormat::Json
    } else {
        WireFormat::Postcard
    };
    match encode_payload(value, format) {
        Ok((payload, encoding)) => {
            if let Err(e) = query.reply(key, payload).encoding(encoding).wait() {
                tracing::warn!("reply on {key} failed: {e}");
            }
        }
        Err(e) => tracing::warn!("reply on {key} not encoded: {e:#}"),
    }
}

/// Everything the shell declared, and the queues its callbacks fill.
#[allow(missing_debug_implementations)]
pub struct Wiring {
    /// Liveliness, info results and other bodies, in order.
    pub events: mpsc::Receiver<BodyEvent>,
    /// A sender for the fetch tasks.
    pub events_tx: mpsc::Sender<BodyEvent>,
    /// Command queries.
    pub commands: mpsc::Receiver<Query>,
    /// The newest `cmd_vel`.
    pub cmd_vel: Arc<CmdVelSlot>,
    /// The refusals counted here.
    pub refusals: Arc<ShellRefusals>,
    /// The status that status queries are answered with.
    pub snapshot: Arc<Mutex<RobotStatus>>,
    /// The periodic status publisher.
    pub status: Publisher<'static>,
    states: Arc<Mutex<StateMap>>,
    _held: Vec<Subscriber<()>>,
    _queryables: Vec<Queryable<()>>,
    _token: LivelinessToken,
}

impl Wiring {
    /// Declares the body's token and everything it listens on.
    ///
    /// # Errors
    ///
    /// A declaration Zenoh refused.
    pub async fn declare(
        session: &Session,
        robot: &RobotId,
        me: InstanceId,
        clock: Clock,
        first: RobotStatus,
    ) -> Result<Wiring> {
        let _token = session
            .liveliness()
            .declare_token(keys::body_alive(robot, me))
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("declaring the body token")?;
        let (events_tx, events) = mpsc::channel(EVENT_QUEUE);
        let refusals = Arc::new(ShellRefusals::new(clock));
        let states: Arc<Mutex<StateMap>> = Arc::default();
        let cmd_vel = Arc::new(CmdVelSlot::default());
        let (cmd_tx, commands) = mpsc::channel(COMMAND_QUEUE);
        let snapshot = Arc::new(Mutex::new(first));
        let held = vec![
            wheel_tokens(session, robot, events_tx.clone()).await?,
            body_tokens(session, robot, me, events_tx.clone()).await?,
            wheel_states(session, robot, states.clone(), clock, refusals.clone()).await?,
            teleop(session, robot, cmd_vel.clone(), refusals.clone()).await?,
        ];
        let queryables = vec![
            command_queue(session, robot, cmd_tx).await?,
            status_queries(session, robot, snapshot.clone()).await?,
        ];
        let status = session
            .declare_publisher(keys::status(robot))
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::Data)
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("declaring the status publisher")?;
        Ok(Wiring {
            events,
            events_tx,
            commands,
            cmd_vel,
            refusals,
            snapshot,
            status,
            states,
            _held: held,
            _queryables: queryables,
            _token,
        })
    }

    /// Publishes `status` (with the shell's refusal counts) and answers
    /// status queries with it from now on.
    pub async fn publish(&self, status: RobotStatus) {
        let status = self.refusals.add_to(status);
        if let Ok((payload, encoding)) = encode_payload(&status, WireFormat::Postcard)
            && let Err(e) = self.status.put(payload).encoding(encoding).await
        {
            tracing::warn!("status not published: {e}");
        }
        if let Ok(mut g) = self.snapshot.lock() {
            *g = status;
        }
    }

    /// The states that arrived since the last call, each with its arrival
    /// time, as events.
    pub fn drain_states(&self) -> Vec<(f64, BodyEvent)> {
        let drained: Vec<_> = self
            .states
            .lock()
            .map(|mut m| m.drain().collect())
            .unwrap_or_default();
        drained
            .into_iter()
            .map(|((wheel, _), (state, at))| (at, BodyEvent::WheelState { wheel, state }))
            .collect()
    }
}

async fn wheel_tokens(
    session: &Session,
    robot: &RobotId,
    tx: mpsc::Sender<BodyEvent>,
) -> Result<Subscriber<()>> {
    let sub = watch_tokens(
        session,
        keys::wheel_alive_all(robot),
        tx,
        "discovery",
        |key, alive| {
            let k = keys::parse_wheel_alive(key)?;
            let (wheel, instance) = (k.wheel, k.instance);
            Some(if alive {
                BodyEvent::WheelAlive { wheel, instance }
            } else {
                BodyEvent::WheelGone { wheel, instance }
            })
        },
    );
    sub.await
        .context("declaring the wheel liveliness subscriber")
}

/// Other bodies of this robot, with history (one already running when
/// this one starts is reported too, even if the start-up probe missed it).
async fn body_tokens(
    session: &Session,
    robot: &RobotId,
    me: InstanceId,
    tx: mpsc::Sender<BodyEvent>,
) -> Result<Subscriber<()>> {
    let sub = watch_tokens(
        session,
        keys::body_alive_all(robot),
        tx,
        "body-token",
        move |key, alive| {
            let (_, other) = keys::parse_body_alive(key)?;
            (alive && other != me).then_some(BodyEvent::OtherBody(other))
        },
    );
    sub.await
        .context("declaring the body liveliness subscriber")
}

/// Latest wins per wheel process (a refused duplicate id must not
/// overwrite the admitted wheel's state).
async fn wheel_states(
    session: &Session,
    robot: &RobotId,
    states: Arc<Mutex<StateMap>>,
    clock: Clock,
    refusals: Arc<ShellRefusals>,
) -> Result<Subscriber<()>> {
    session
        .declare_subscriber(keys::wheel_state_all(robot))
        .callback(move |sample| {
            let Some((_, wheel)) = keys::parse_wheel_leaf(sample.key_expr().as_str(), "state")
            else {
                return;
            };
            match decode_sample::<WheelState>(&sample) {
                Ok(s) => {
                    if let Ok(mut m) = states.lock() {
                        m.insert((wheel, s.instance), (s, clock.now()));
                    }
                }
                Err(e) => refusals.note(
                    RefusalKind::State,
                    format_args!("{wheel}: {}", error_chain(&e)),
                ),
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the state subscriber")
}

async fn teleop(
    session: &Session,
    robot: &RobotId,
    slot: Arc<CmdVelSlot>,
    refusals: Arc<ShellRefusals>,
) -> Result<Subscriber<()>> {
    session
        .declare_subscriber(keys::cmd_vel(robot))
        .callback(move |sample| match decode_sample::<DriveCommand>(&sample) {
            Ok(d) => {
                if let Ok(mut g) = slot.latest.lock() {
                    *g = Some(d);
                }
                slot.wake.notify_one();
            }
            Err(e) => refusals.note(RefusalKind::CmdVel, error_chain(&e)),
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the cmd_vel subscriber")
}

/// Commands wait in a bounded queue; when it is full the query is
/// answered `busy` at once rather than blocking Zenoh.
async fn command_queue(
    session: &Session,
    robot: &RobotId,
    tx: mpsc::Sender<Query>,
) -> Result<Queryable<()>> {
    let key = keys::cmd(robot);
    let busy_key = key.clone();
    session
        .declare_queryable(key)
        .callback(move |query| {
            if let Err(mpsc::error::TrySendError::Full(q) | mpsc::error::TrySendError::Closed(q)) =
                tx.try_send(query)
            {
                let busy = CommandReply::error(ErrorCode::Busy, "command queue full; try again");
                reply(&q, &busy_key, &busy);
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the command queryable")
}

async fn status_queries(
    session: &Session,
    robot: &RobotId,
    snapshot: Arc<Mutex<RobotStatus>>,
) -> Result<Queryable<()>> {
    let key = keys::status(robot);
    let reply_key = key.clone();
    session
        .declare_queryable(key)
        .callback(move |query| {
            if let Some(status) = snapshot.lock().ok().map(|g| g.clone()) {
                reply(&query, &reply_key, &status);
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the status queryable")
}

/// The other body agents of `robot` already alive, found within `wait`.
///
/// # Errors
///
/// The liveliness query cannot be sent.
pub async fn probe_bodies(
    session: &Session,
    robot: &RobotId,
    me: InstanceId,
    wait: Duration,
) -> Result<Vec<InstanceId>> {
    let replies = session
        .liveliness()
        .get(keys::body_alive_all(robot))
        .timeout(wait)
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("looking for other body agents")?;
    let mut found = Vec::new();
    while let Ok(r) = replies.recv_async().await {
        if let Ok(sample) = r.result()
            && let Some((_, inst)) = keys::parse_body_alive(sample.key_expr().as_str())
            && inst != me
        {
            found.push(inst);
        }
    }
    Ok(found)
}

/// One info query: after `delay`, the first reply from process `instance`
/// becomes [`BodyEvent::WheelInfo`]; undecodable replies
/// [`BodyEvent::InfoRefused`]; none within `timeout`
/// [`BodyEvent::InfoTimeout`] for the core to retry.
pub fn spawn_fetch(
    session: &Session,
    robot: &RobotId,
    (wheel, instance, attempt): (WheelId, InstanceId, u32),
    (timeout, delay): (Duration, Duration),
    tx: mpsc::Sender<BodyEvent>,
) {
    let session = session.clone();
    let key = keys::wheel_info(robot, &wheel);
    tokio::spawn(async move {
        tokio::time::sleep(delay).await;
        // No consolidation: the one reply wanted streams in at once rather
        // than waiting for every route to finish.
        let replies = session
            .get(key.as_str())
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(timeout)
            .await;
        if let Ok(replies) = replies {
            while let Ok(r) = replies.recv_async().await {
                let Ok(sample) = r.result() else { continue };
                let event = match decode_sample::<WheelInfo>(sample) {
                    Ok(info) if info.instance == instance => BodyEvent::WheelInfo(info),
                    Ok(_) => continue,
                    Err(e) => BodyEvent::InfoRefused {
                        wheel: wheel.clone(),
                        reason: error_chain(&e),
                    },
                };
                let done = matches!(event, BodyEvent::WheelInfo(_));
                let _ = tx.send(event).await;
                if done {
                    return;
                }
            }
        }
        let _ = tx
            .send(BodyEvent::InfoTimeout {
                wheel,
                instance,
                attempt,
            })
            .await;
    });
}

/// A command query as an event: the command, or why it did not decode.
pub fn command_event(id: u64, query: &Query) -> BodyEvent {
    let Some(payload) = query.payload() else {
        return BodyEvent::BadCommand {
            id,
            code: ErrorCode::Malformed,
            reason: "the command travels as the query payload; none was given".to_owned(),
        };
    };
    let encoding = query.encoding().cloned().unwrap_or_default();
    match decode_payload::<Command>(payload, &encoding) {
        Ok(cmd) => BodyEvent::Command { id, cmd },
        Err(e) => BodyEvent::BadCommand {
            id,
            code: match &e {
                NetError::Codec(CodecError::Range(_)) => ErrorCode::OutOfRange,
                _ => ErrorCode::Malformed,
            },
            reason: error_chain(&e),
        },
    }
}

/// One setpoint publisher per wheel, declared on first use: real-time,
/// express, dropped rather than queued.
#[derive(Default)]
#[allow(missing_debug_implementations)]
pub struct Setpoints(HashMap<WheelId, Publisher<'static>>);

impl Setpoints {
    /// Sends `sp` to `wheel` of `robot`.
    pub async fn send(
        &mut self,
        session: &Session,
        robot: &RobotId,
        wheel: &WheelId,
        sp: &WheelSetpoint,
    ) {
        if !self.0.contains_key(wheel) {
            let declared = session
                .declare_publisher(keys::wheel_setpoint(robot, wheel))
                .priority(Priority::RealTime)
                .express(true)
                .congestion_control(CongestionControl::Drop)
                .await;
            match declared {
                Ok(p) => {
                    self.0.insert(wheel.clone(), p);
                }
                Err(e) => {
                    tracing::warn!("{wheel}: setpoint publisher: {e}");
                    return;
                }
            }
        }
        if let (Some(p), Ok((payload, encoding))) =
            (self.0.get(wheel), encode_payload(sp, WireFormat::Postcard))
            && let Err(e) = p.put(payload).encoding(encoding).await
        {
            tracing::warn!("{wheel}: setpoint not sent: {e}");
        }
    }
}

/// Asks `wheel`'s coupling to release it from `robot` (an ejection).
pub async fn release(session: &Session, robot: &RobotId, wheel: &WheelId) {
    if let Ok((payload, encoding)) = encode_payload(robot, WireFormat::Postcard)
        && let Err(e) = session
            .put(keys::hw_release(wheel), payload)
            .encoding(encoding)
            .await
    {
        tracing::warn!("{wheel}: release request not sent: {e}");
    }
}
