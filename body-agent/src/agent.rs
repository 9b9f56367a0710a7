//! The body agent's Zenoh shell. It only translates between the network
//! and [`BodyCore`]: one merged stream of inputs becomes events, and each
//! action the core returns is carried out by [`perform`]. What it listens
//! on is declared in [`crate::wiring`].

use std::collections::HashMap;
use std::future::Future;
use std::time::Duration;

use anyhow::{Result, bail};
use newheel_schemas::keys;
use tokio::time::MissedTickBehavior;
use zenoh::Session;
use zenoh::query::Query;

use crate::core::{BodyConfig, BodyCore};
use crate::event::{BodyAction, BodyEvent};
use crate::wiring::{
    Clock, Setpoints, Wiring, command_event, probe_bodies, release, reply, spawn_fetch,
};

/// Everything a body agent runs with.
#[derive(Debug, Clone)]
pub struct BodyAgentConfig {
    /// The core's configuration.
    pub core: BodyConfig,
    /// How long to look for another body of the same robot at start.
    pub duplicate_probe: Duration,
    /// The ROS 2 face (`--ros2`), if on.
    pub ros: Option<crate::ros_shell::RosConfig>,
}

impl BodyAgentConfig {
    /// Defaults around `core`, for process `instance`.
    pub fn new(mut core: BodyConfig, instance: newheel_schemas::InstanceId) -> Self {
        core.instance = instance;
        BodyAgentConfig {
            core,
            duplicate_probe: Duration::from_millis(300),
            ros: None,
        }
    }
}

/// How often the watchdog looks for silent wheels between control ticks.
const WATCHDOG_CHECK: Duration = Duration::from_millis(5);

/// What the shell holds besides the core.
struct Shell {
    session: Session,
    io: Wiring,
    setpoints: Setpoints,
    queries: HashMap<u64, Query>,
    next_query: u64,
}

fn secs(s: f64) -> Duration {
    Duration::from_secs_f64(s.max(0.0))
}

/// Resolves at agent time `at` (s); never when `None`.
async fn at(clock: Clock, at: Option<f64>) {
    match at {
        Some(t) => tokio::time::sleep(Duration::from_secs_f64((t - clock.now()).max(0.0))).await,
        None => std::future::pending::<()>().await,
    }
}

/// Runs a body agent on `session` until `shutdown` resolves, or until the
/// robot turns out to have an older body agent.
pub async fn run(
    config: BodyAgentConfig,
    session: Session,
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    let (robot, me) = (config.core.robot.clone(), config.core.instance);
    if !keys::robot_id_allowed(&robot) {
        bail!("robot id {robot:?} is reserved");
    }
    let clock = Clock::start();
    let mut core = BodyCore::new(config.core.clone());
    let mut actions = Vec::new();
    for other in probe_bodies(&session, &robot, me, config.duplicate_probe).await? {
        core.handle(clock.now(), BodyEvent::OtherBody(other), &mut actions);
    }
    if let Some(BodyAction::RefuseToRun(why)) = actions
        .iter()
        .find(|a| matches!(a, BodyAction::RefuseToRun(_)))
    {
        bail!("{why}");
    }
    let io = Wiring::declare(&session, &robot, me, clock, core.status(0.0)).await?;
    tracing::info!("body agent for robot {robot} running (instance {me})");
    let period = Duration::from_secs_f64(config.core.tick_period.max(1e-3));
    let (mut tick, mut watch) = (
        tokio::time::interval(period),
        tokio::time::interval(WATCHDOG_CHECK),
    );
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    watch.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut shell = Shell {
        session,
        io,
        setpoints: Setpoints::default(),
        queries: HashMap::new(),
        next_query: 0,
    };
    let mut ros = match &config.ros {
        Some(cfg) => Some(crate::ros_shell::RosShell::declare(&shell.session, cfg.clone()).await?),
        None => None,
    };
    tokio::pin!(shutdown);
    loop {
        // One input: the timers drain the states first, so the core sees
        // every state before the tick or check that follows it.
        let events = tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => shell.with_states(BodyEvent::Tick, clock.now()),
            _ = at(clock, core.extra_tick_at()) => shell.with_states(BodyEvent::Tick, clock.now()),
            _ = watch.tick() => shell.with_states(BodyEvent::Watchdog, clock.now()),
            Some(ev) = shell.io.events.recv() => vec![(clock.now(), ev)],
            Some(query) = shell.io.commands.recv() => vec![(clock.now(), shell.command(query))],
            _ = shell.io.cmd_vel.wake.notified() => match shell.io.cmd_vel.take() {
                Some(d) => vec![(clock.now(), BodyEvent::CmdVel(d))],
                None => vec![],
            },
            _ = ros_cmd_vel(ros.as_ref()) => match ros.as_mut().and_then(|r| r.drive_command(&core)) {
                Some(d) => vec![(clock.now(), BodyEvent::CmdVel(d))],
                None => vec![],
            },
        };
        let ticked = events.iter().any(|(_, e)| matches!(e, BodyEvent::Tick));
        for (t, ev) in events {
            core.handle(t, ev, &mut actions);
        }
        for action in actions.drain(..) {
            shell.perform(&config.core, action).await?;
        }
        if ticked && let Some(r) = ros.as_mut() {
            r.tick(&core, clock.now());
        }
    }
    Ok(())
}

/// Resolves when the ROS face has a new `cmd_vel`; never without one.
async fn ros_cmd_vel(ros: Option<&crate::ros_shell::RosShell>) {
    match ros {
        Some(r) => r.cmd_vel.wake.notified().await,
        None => std::future::pending().await,
    }
}

impl Shell {
    fn with_states(&self, then: BodyEvent, now: f64) -> Vec<(f64, BodyEvent)> {
        let mut events = self.io.drain_states();
        events.push((now, then));
        events
    }

    /// A command query as an event; the query waits for its reply.
    fn command(&mut self, query: Query) -> BodyEvent {
        self.next_query += 1;
        let ev = command_event(self.next_query, &query);
        self.queries.insert(self.next_query, query);
        ev
    }

    async fn perform(&mut self, cfg: &BodyConfig, action: BodyAction) -> Result<()> {
        let robot = &cfg.robot;
        match action {
            BodyAction::FetchInfo {
                wheel,
                instance,
                attempt,
                timeout_s,
                delay_s,
            } => spawn_fetch(
                &self.session,
                robot,
                (wheel, instance, attempt),
                (secs(timeout_s), secs(delay_s)),
                self.io.events_tx.clone(),
            ),
            BodyAction::Setpoint { wheel, setpoint } => {
                self.setpoints
                    .send(&self.session, robot, &wheel, &setpoint)
                    .await;
            }
            BodyAction::PublishStatus(status) => self.io.publish(*status).await,
            BodyAction::Reply { id, reply: answer } => {
                if let Some(q) = self.queries.remove(&id) {
                    reply(&q, &keys::cmd(robot), &answer);
                }
            }
            BodyAction::Release { wheel } => release(&self.session, robot, &wheel).await,
            BodyAction::RefuseToRun(why) => bail!("{why}"),
            BodyAction::Log(m) => tracing::info!("{robot}: {m}"),
            BodyAction::Warn(m) => tracing::warn!("{robot}: {m}"),
        }
        Ok(())
    }
}
