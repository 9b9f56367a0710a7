//! Distributed, real-time mode: the simulator's Zenoh shell. It steps the
//! physics against the wall clock and serves each module's hardware
//! interface, keyed by module id: it takes `newheel/hw/<wheel>/command`
//! (latest wins), publishes `sensors` at 100 Hz and `coupling` (on change
//! and every 500 ms, for late joiners), honours `release` (ejection), and
//! publishes ground truth on `newheel/sim/truth/<robot>`. What a tick does
//! lives in [`world`]; this file only moves it to and from Zenoh.

use std::collections::HashMap;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use newheel_net::{decode_payload, decode_sample, encode_payload};
use newheel_schemas::{ActuatorCommand, SimReply, SimRequest, WheelId, WireFormat, keys};
use tokio::time::MissedTickBehavior;
use zenoh::Session;
use zenoh::bytes::Encoding;
use zenoh::pubsub::Subscriber;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::Queryable;

pub mod world;

pub use world::{Outbox, Schedule, SharedWorld, World};

async fn put<T: serde::Serialize>(session: &Session, key: String, value: &T, realtime: bool) {
    let Ok((payload, encoding)) = encode_payload(value, WireFormat::Postcard) else {
        return;
    };
    let mut b = session
        .put(key, payload)
        .encoding(encoding)
        .congestion_control(CongestionControl::Drop);
    if realtime {
        b = b.priority(Priority::RealTime).express(true);
    }
    if let Err(e) = b.await {
        tracing::debug!("sim put failed: {e}");
    }
}

/// Serves `world` on `session` until `shutdown`, stepping physics every
/// `dt` s of wall time.
pub async fn serve(
    world: SharedWorld,
    session: Session,
    dt: f64,
    shutdown: impl Future<Output = ()>,
) -> Result<()> {
    let inputs = Inputs::declare(&session).await?;
    let _ctl = declare_control(&session, world.clone()).await?;
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(2));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut schedule = Schedule::default();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => {}
        }
        let wall = start.elapsed().as_secs_f64();
        let (commands, releases) = inputs.take();
        let out = {
            let Ok(mut w) = world.lock() else { break };
            w.tick(wall, dt, commands, releases, &mut schedule)
        };
        for (id, s) in &out.sensors {
            put(&session, keys::hw_sensors(id), s, true).await;
        }
        for (id, c) in &out.couplings {
            put(&session, keys::hw_coupling(id), c, false).await;
        }
        for (robot, pose) in &out.truth {
            put(&session, keys::sim_truth(robot), pose, false).await;
        }
    }
    Ok(())
}

/// Most releases held between two ticks (more are dropped).
const MAX_PENDING_RELEASES: usize = 1024;

/// The hardware inputs: the latest actuator command per module and the
/// release requests, filled by Zenoh callbacks and taken each tick.
struct Inputs {
    commands: Arc<Mutex<HashMap<WheelId, ActuatorCommand>>>,
    releases: Arc<Mutex<Vec<WheelId>>>,
    _subs: [Subscriber<()>; 2],
}

impl Inputs {
    async fn declare(session: &Session) -> Result<Inputs> {
        let commands: Arc<Mutex<HashMap<WheelId, ActuatorCommand>>> = Arc::default();
        let sink = commands.clone();
        let cmd = session
            .declare_subscriber(keys::hw_command_all())
            .callback(move |s| {
                let Some(w) = keys::parse_hw_leaf(s.key_expr().as_str(), "command") else {
                    return;
                };
                if let Ok(c) = decode_sample::<ActuatorCommand>(&s)
                    && let Ok(mut m) = sink.lock()
                {
                    m.insert(w, c);
                }
            })
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("declaring the actuator command subscriber")?;
        let releases: Arc<Mutex<Vec<WheelId>>> = Arc::default();
        let rel = releases.clone();
        let release = session
            .declare_subscriber(keys::hw_release_all())
            .callback(move |s| {
                if let Some(w) = keys::parse_hw_leaf(s.key_expr().as_str(), "release")
                    && let Ok(mut v) = rel.lock()
                    && v.len() < MAX_PENDING_RELEASES
                {
                    v.push(w);
                }
            })
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("declaring the release subscriber")?;
        Ok(Inputs {
            commands,
            releases,
            _subs: [cmd, release],
        })
    }

    fn take(&self) -> (Vec<(WheelId, ActuatorCommand)>, Vec<WheelId>) {
        let commands = self
            .commands
            .lock()
            .map(|mut m| m.drain().collect())
            .unwrap_or_default();
        let releases = self
            .releases
            .lock()
            .map(|mut v| std::mem::take(&mut *v))
            .unwrap_or_default();
        (commands, releases)
    }
}

/// The simulator's control queryable: each request is applied from the
/// callback under the world lock and answered.
async fn declare_control(session: &Session, world: SharedWorld) -> Result<Queryable<()>> {
    session
        .declare_queryable(keys::sim_ctl())
        .callback(move |query| {
            use zenoh::Wait as _;
            let request = query.payload().map(|p| {
                decode_payload::<SimRequest>(p, query.encoding().unwrap_or(&Encoding::default()))
            });
            let reply = match request {
                None => SimReply::Error {
                    reason: "the request travels as the query payload".to_owned(),
                },
                Some(Err(e)) => SimReply::Error {
                    reason: format!("{e:#}"),
                },
                Some(Ok(req)) => match world.lock() {
                    Ok(mut w) => match w.apply(req) {
                        Ok(detail) => SimReply::Ok { detail },
                        Err(reason) => SimReply::Error { reason },
                    },
                    Err(_) => SimReply::Error {
                        reason: "world lock poisoned".to_owned(),
                    },
                },
            };
            let format = newheel_net::reply_format(&query);
            if let Ok((payload, encoding)) = encode_payload(&reply, format)
                && let Err(e) = query
                    .reply(keys::sim_ctl(), payload)
                    .encoding(encoding)
                    .wait()
            {
                tracing::warn!("sim control reply failed: {e}");
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the simulator's control queryable")
}
