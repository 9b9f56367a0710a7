//! Distributed, real-time mode: the simulator's Zenoh shell. It steps the
//! physics against the wall clock and serves each module's hardware
//! interface, keyed by module id: it takes `newheel/hw/<wheel>/command`
//! (latest wins), publishes `sensors` at 100 Hz and `coupling` (on change
//! and every 500 ms, for late joiners), honours `release` (ejection), and
//! publishes ground truth on `newheel/sim/truth/<robot>`.

use std::collections::HashMap;
use std::future::Future;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use newheel_edge::net::{decode_sample, encode_payload};
use newheel_schemas::{ActuatorCommand, Coupling, Mount, WheelId, WireFormat, keys};
use tokio::time::MissedTickBehavior;
use zenoh::Session;
use zenoh::qos::{CongestionControl, Priority};

use crate::physics::{self, Robot};
use crate::terrain::Terrain;

/// The world the server steps; shared with whoever drives a scenario.
#[derive(Debug)]
pub struct World {
    /// Ground.
    pub terrain: Terrain,
    /// Robots.
    pub robots: Vec<Robot>,
    /// Simulation time, s.
    pub t: f64,
}

/// A world shared between the server and a scenario driver.
pub type SharedWorld = Arc<Mutex<World>>;

impl World {
    /// Finds a module.
    pub fn module_mut(&mut self, wheel: &WheelId) -> Option<(usize, usize)> {
        for (r, robot) in self.robots.iter().enumerate() {
            if let Some(k) = robot.modules.iter().position(|m| &m.id == wheel) {
                return Some((r, k));
            }
        }
        None
    }

    fn couplings(&self) -> Vec<(WheelId, Coupling)> {
        let mut v = Vec::new();
        for r in &self.robots {
            for m in &r.modules {
                v.push((
                    m.id.clone(),
                    Coupling {
                        robot: m.attached.then(|| r.id.clone()),
                        mount: if m.attached {
                            m.mount
                        } else {
                            Mount::default()
                        },
                    },
                ));
            }
        }
        v
    }
}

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
    let commands: Arc<Mutex<HashMap<WheelId, ActuatorCommand>>> = Arc::default();
    let sink = commands.clone();
    let _cmd = session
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
    let _rel = session
        .declare_subscriber(keys::hw_release_all())
        .callback(move |s| {
            if let Some(w) = keys::parse_hw_leaf(s.key_expr().as_str(), "release")
                && let Ok(mut v) = rel.lock()
                && v.len() < 1024
            {
                v.push(w);
            }
        })
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring the release subscriber")?;
    let start = Instant::now();
    let mut tick = tokio::time::interval(Duration::from_millis(2));
    tick.set_missed_tick_behavior(MissedTickBehavior::Skip);
    let mut next_sensors = 0.0;
    let mut next_coupling = 0.0;
    let mut next_truth = 0.0;
    let mut last_couplings: HashMap<WheelId, Coupling> = HashMap::new();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            _ = tick.tick() => {}
        }
        let wall = start.elapsed().as_secs_f64();
        let (sensors, couplings, truth) = {
            let Ok(mut w) = world.lock() else { break };
            let cmds: Vec<(WheelId, ActuatorCommand)> = commands
                .lock()
                .map(|mut m| m.drain().collect())
                .unwrap_or_default();
            for (id, c) in cmds {
                if let Some((r, k)) = w.module_mut(&id) {
                    w.robots[r].modules[k].cmd = c;
                }
            }
            let rels: Vec<WheelId> = releases
                .lock()
                .map(|mut v| std::mem::take(&mut *v))
                .unwrap_or_default();
            for id in rels {
                if let Some((r, k)) = w.module_mut(&id) {
                    w.robots[r].eject(k);
                }
            }
            // Catch up with the wall clock in fixed steps (bounded per tick).
            let mut n = 0;
            while w.t + dt <= wall && n < 200 {
                let World { terrain, robots, t } = &mut *w;
                for r in robots.iter_mut() {
                    physics::step(r, terrain, dt);
                }
                *t += dt;
                n += 1;
            }
            let now = w.t;
            let sensors = if now >= next_sensors {
                next_sensors = now + 0.01;
                let mut v = Vec::new();
                for r in w.robots.iter_mut() {
                    for m in r.modules.iter_mut() {
                        v.push((m.id.clone(), m.sensors(now)));
                    }
                }
                v
            } else {
                Vec::new()
            };
            let all = w.couplings();
            let periodic = now >= next_coupling;
            if periodic {
                next_coupling = now + 0.5;
            }
            let couplings: Vec<(WheelId, Coupling)> = all
                .into_iter()
                .filter(|(id, c)| periodic || last_couplings.get(id) != Some(c))
                .collect();
            let truth = if now >= next_truth {
                next_truth = now + 0.05;
                w.robots.iter().map(|r| (r.id.clone(), r.pose)).collect()
            } else {
                Vec::new()
            };
            (sensors, couplings, truth)
        };
        for (id, s) in &sensors {
            put(&session, keys::hw_sensors(id), s, true).await;
        }
        for (id, c) in couplings {
            put(&session, keys::hw_coupling(&id), &c, false).await;
            last_couplings.insert(id, c);
        }
        for (robot, pose) in truth {
            put(&session, keys::sim_truth(&robot), &pose, false).await;
        }
    }
    Ok(())
}
