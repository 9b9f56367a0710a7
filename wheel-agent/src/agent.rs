//! The wheel agent's Zenoh shell: it only translates between the network
//! and [`WheelCore`]. Control data is latest-wins (a setpoint slot with a
//! wake-up, a watch channel for the coupling); nothing queues.

use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use newheel_core::refusals::RefusalLog;
use newheel_net::{decode_sample, encode_payload, reply_format, watch_tokens};
use newheel_schemas::{
    Coupling, InstanceId, RobotId, WheelId, WheelInfo, WheelLimits, WheelSetpoint, WireFormat, keys,
};
use tokio::sync::{Notify, mpsc, watch};
use tokio::time::MissedTickBehavior;
use zenoh::Session;
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Queryable;

use crate::core::{WheelAction, WheelCore, WheelCoreConfig, WheelEvent};
use crate::hardware::can::config::{HwConfig, Protocol};
use crate::hardware::can::{self, bus::BusSpec};
use crate::hardware::{Hardware, IdealHardware, SimHardware};

/// Which hardware the agent drives.
#[derive(Debug, Clone, PartialEq)]
pub enum HardwareKind {
    /// The built-in ideal actuator model.
    Ideal,
    /// The simulator over Zenoh (`newheel/hw/<wheel>/...`).
    Sim,
    /// Motor controllers on a CAN bus.
    Can(Box<CanSetup>),
}

/// A module's motor controllers on a CAN bus, as the flags give them.
#[derive(Debug, Clone, PartialEq)]
pub struct CanSetup {
    /// ODrive or CiA 402.
    pub protocol: Protocol,
    /// The bus.
    pub bus: BusSpec,
    /// The axes and their gearing.
    pub modules: HwConfig,
    /// How long start-up may take.
    pub startup_timeout: Duration,
}

/// Everything a wheel agent runs with.
#[derive(Debug, Clone)]
pub struct WheelAgentConfig {
    /// The core's configuration.
    pub core: WheelCoreConfig,
    /// The hardware.
    pub hardware: HardwareKind,
    /// The coupling to start with (hardware that cannot sense it, such as
    /// the ideal model, is told by the command line). Later couplings arrive
    /// on `newheel/hw/<wheel>/coupling`.
    pub coupling: Option<Coupling>,
}

/// Seconds since the agent started: the core's clock.
#[derive(Debug, Clone, Copy)]
struct Clock(Instant);

impl Clock {
    fn now(&self) -> f64 {
        self.0.elapsed().as_secs_f64()
    }
}

/// The newest setpoint and a wake-up for the control loop.
#[derive(Debug)]
struct SetpointSlot {
    latest: Mutex<Option<WheelSetpoint>>,
    wake: Notify,
    /// Setpoint payloads that did not decode (or were out of range):
    /// added to the core's own count in every published state.
    undecodable: AtomicU64,
    /// Their rate-limited log.
    log: Mutex<RefusalLog>,
    clock: Clock,
}

impl SetpointSlot {
    fn new(clock: Clock) -> Self {
        SetpointSlot {
            latest: Mutex::new(None),
            wake: Notify::new(),
            undecodable: AtomicU64::new(0),
            log: Mutex::new(RefusalLog::new()),
            clock,
        }
    }

    fn refuse(&self, id: &newheel_schemas::WheelId, why: impl std::fmt::Display) {
        self.undecodable.fetch_add(1, Ordering::Relaxed);
        let line = self
            .log
            .lock()
            .ok()
            .and_then(|mut l| l.note(self.clock.now(), "setpoint payloads", why));
        if let Some(line) = line {
            tracing::warn!("{id}: {line}");
        }
    }
}

/// Depth of the body-liveliness event queue (tokens are rare; beyond it
/// they are dropped and logged).
const BODY_EVENTS: usize = 64;

/// A body agent's token came or went.
#[derive(Debug, Clone, Copy)]
enum BodyToken {
    Alive(InstanceId),
    Gone(InstanceId),
}

/// What the agent declared on its robot.
struct Joined {
    robot: RobotId,
    info: Arc<Mutex<WheelInfo>>,
    token: LivelinessToken,
    _queryable: Queryable<()>,
    _setpoints: Subscriber<()>,
    _bodies: Subscriber<()>,
    state: Publisher<'static>,
}

/// Subscribes to the robot's body tokens, with history (the body that is
/// already running), as events for the core.
async fn watch_bodies(
    session: &Session,
    robot: &RobotId,
    tx: mpsc::Sender<BodyToken>,
) -> Result<Subscriber<()>> {
    let sub = watch_tokens(
        session,
        keys::body_alive_all(robot),
        tx,
        "body-token",
        |key, alive| {
            let (_, inst) = keys::parse_body_alive(key)?;
            Some(if alive {
                BodyToken::Alive(inst)
            } else {
                BodyToken::Gone(inst)
            })
        },
    );
    sub.await
        .context("declaring the body liveliness subscriber")
}

async fn join(
    session: &Session,
    robot: RobotId,
    info: WheelInfo,
    slot: &Arc<SetpointSlot>,
    bodies: mpsc::Sender<BodyToken>,
) -> Result<Joined> {
    let id = info.id.clone();
    let instance = info.instance;
    let info = Arc::new(Mutex::new(info));
    // The info queryable is declared before the token, so a body that
    // queries on the token's arrival always finds it (zenoh #588).
    let served = info.clone();
    let info_key = keys::wheel_info(&robot, &id);
    let reply_key = info_key.clone();
    let queryable = session
        .declare_queryable(info_key)
        .callback(move |query| {
            let current = served.lock().ok().map(|g| g.clone());
            let Some(current) = current else { return };
            match encode_payload(&current, reply_format(&query)) {
                Ok((payload, encoding)) => {
                    if let Err(e) = query
                        .reply(reply_key.as_str(), payload)
                        .encoding(encoding)
                        .wait()
                    {
                        tracing::warn!("info reply failed: {e}");
                    }
                }
                Err(e) => tracing::warn!("info not encoded: {e:#}"),
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the info queryable")?;
    let sink = slot.clone();
    let wheel = id.clone();
    let setpoints = session
        .declare_subscriber(keys::wheel_setpoint(&robot, &id))
        .callback(
            move |sample| match decode_sample::<WheelSetpoint>(&sample) {
                Ok(sp) => {
                    if let Ok(mut g) = sink.latest.lock() {
                        *g = Some(sp);
                    }
                    sink.wake.notify_one();
                }
                Err(e) => sink.refuse(&wheel, newheel_net::error_chain(&e)),
            },
        )
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the setpoint subscriber")?;
    let state = session
        .declare_publisher(keys::wheel_state(&robot, &id))
        .priority(Priority::RealTime)
        .express(true)
        .congestion_control(CongestionControl::Drop)
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the state publisher")?;
    let bodies = watch_bodies(session, &robot, bodies).await?;
    let token = session
        .liveliness()
        .declare_token(keys::wheel_alive(&robot, &id, instance))
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the liveliness token")?;
    tracing::info!("{id}: announced on robot {robot}");
    Ok(Joined {
        robot,
        info,
        token,
        _queryable: queryable,
        _setpoints: setpoints,
        _bodies: bodies,
        state,
    })
}

async fn leave(joined: Joined) {
    let Joined {
        robot,
        token,
        info,
        _queryable,
        _setpoints,
        _bodies,
        state,
    } = joined;
    // Token first: the body sees the wheel go before anything else does.
    if let Err(e) = token.undeclare().await {
        tracing::warn!("undeclaring the token on {robot}: {e}");
    }
    drop((info, _queryable, _setpoints, _bodies, state));
    tracing::info!("withdrew from robot {robot}");
}

/// The motors behind `kind`.
async fn open_hardware(
    kind: HardwareKind,
    epoch: Instant,
    limits: &WheelLimits,
    session: &Session,
    id: &WheelId,
) -> Result<Box<dyn Hardware>> {
    Ok(match kind {
        HardwareKind::Ideal => Box::new(IdealHardware::new(*limits)),
        HardwareKind::Sim => Box::new(
            SimHardware::declare(session, id)
                .await
                .context("connecting to the simulator's hardware interface")?,
        ),
        HardwareKind::Can(setup) => Box::new(
            can::open(&setup, limits, epoch)
                .await
                .with_context(|| format!("starting the motor controllers on {}", setup.bus))?,
        ),
    })
}

/// Follows the module's coupling (which robot it is plugged into, where),
/// latest wins.
async fn watch_coupling(
    session: &Session,
    id: &WheelId,
) -> Result<(Subscriber<()>, watch::Receiver<Option<Coupling>>)> {
    let (coupling_tx, coupling_rx) = watch::channel::<Option<Coupling>>(None);
    let sub = session
        .declare_subscriber(keys::hw_coupling(id))
        .callback(move |sample| match decode_sample::<Coupling>(&sample) {
            Ok(c) => {
                coupling_tx.send_replace(Some(c));
            }
            Err(e) => tracing::warn!("bad coupling on {}: {e:#}", sample.key_expr()),
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the coupling subscriber")?;
    Ok((sub, coupling_rx))
}

/// Runs a wheel agent on `session` until `shutdown` resolves.
pub async fn run(
    config: WheelAgentConfig,
    session: Session,
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    let clock = Clock(Instant::now());
    let id = config.core.id.clone();
    let period = Duration::from_secs_f64(config.core.state_period.max(1e-3));
    let mut core = WheelCore::new(config.core.clone());
    let mut hw =
        open_hardware(config.hardware, clock.0, &config.core.limits, &session, &id).await?;
    let (_coupling_sub, mut coupling_rx) = watch_coupling(&session, &id).await?;
    let slot = Arc::new(SetpointSlot::new(clock));
    let (body_tx, mut body_rx) = mpsc::channel::<BodyToken>(BODY_EVENTS);
    let mut joined: Option<Joined> = None;
    let mut actions = Vec::new();
    if let Some(c) = config.coupling.clone() {
        core.handle(clock.now(), WheelEvent::Coupling(c), &mut actions);
    }
    let mut interval = tokio::time::interval(period);
    interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    loop {
        perform(
            &session,
            &mut actions,
            &mut joined,
            hw.as_mut(),
            &slot,
            &body_tx,
            clock.now(),
        )
        .await?;
        tokio::select! {
            _ = &mut shutdown => break,
            _ = interval.tick() => {
                let now = clock.now();
                let s = hw.read(now);
                core.handle(now, WheelEvent::Sensors(s), &mut actions);
            }
            _ = slot.wake.notified() => {
                let sp = slot.latest.lock().ok().and_then(|mut g| g.take());
                if let Some(sp) = sp {
                    let now = clock.now();
                    core.handle(now, WheelEvent::Setpoint(sp), &mut actions);
                }
            }
            Some(token) = body_rx.recv() => {
                let ev = match token {
                    BodyToken::Alive(b) => WheelEvent::BodyAlive(b),
                    BodyToken::Gone(b) => WheelEvent::BodyGone(b),
                };
                core.handle(clock.now(), ev, &mut actions);
            }
            changed = coupling_rx.changed() => {
                if changed.is_err() {
                    continue;
                }
                let c = coupling_rx.borrow_and_update().clone();
                if let Some(c) = c {
                    core.handle(clock.now(), WheelEvent::Coupling(c), &mut actions);
                }
            }
        }
    }
    if let Some(j) = joined.take() {
        leave(j).await;
    }
    Ok(())
}

async fn perform(
    session: &Session,
    actions: &mut Vec<WheelAction>,
    joined: &mut Option<Joined>,
    hw: &mut dyn Hardware,
    slot: &Arc<SetpointSlot>,
    bodies: &mpsc::Sender<BodyToken>,
    now: f64,
) -> Result<()> {
    for action in actions.drain(..) {
        match action {
            WheelAction::Actuate(cmd) => hw.write(&cmd, now),
            WheelAction::Warn(line) => tracing::warn!("{line}"),
            WheelAction::PublishState { robot, mut state } => {
                state.refused = state
                    .refused
                    .saturating_add(slot.undecodable.load(Ordering::Relaxed));
                if let Some(j) = joined.as_ref().filter(|j| j.robot == robot) {
                    match encode_payload(&state, WireFormat::Postcard) {
                        Ok((payload, encoding)) => {
                            if let Err(e) = j.state.put(payload).encoding(encoding).await {
                                tracing::warn!("state not published: {e}");
                            }
                        }
                        Err(e) => tracing::warn!("state not encoded: {e:#}"),
                    }
                }
            }
            WheelAction::UpdateInfo(info) => {
                if let Some(j) = joined.as_ref()
                    && let Ok(mut g) = j.info.lock()
                {
                    *g = info;
                }
            }
            WheelAction::Leave { robot } => {
                if let Some(j) = joined.take() {
                    if j.robot != robot {
                        tracing::warn!("asked to leave {robot} but announced on {}", j.robot);
                    }
                    leave(j).await;
                }
            }
            WheelAction::Join { robot, info } => {
                if let Some(j) = joined.take() {
                    leave(j).await;
                }
                if let Ok(mut g) = slot.latest.lock() {
                    *g = None;
                }
                *joined = Some(join(session, robot, info, slot, bodies.clone()).await?);
            }
        }
    }
    Ok(())
}
