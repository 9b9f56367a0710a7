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
use newheel_net::{decode_sample, encode_payload};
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
    // Control requests, answered from the callback under the world lock.
    let ctl_world = world.clone();
    let _ctl = session
        .declare_queryable(keys::sim_ctl())
        .callback(move |query| {
            use zenoh::Wait as _;
            let reply = match query.payload().map(|p| {
                newheel_net::decode_payload::<newheel_schemas::SimRequest>(
                    p,
                    query
                        .encoding()
                        .unwrap_or(&zenoh::bytes::Encoding::default()),
                )
            }) {
                None => newheel_schemas::SimReply::Error {
                    reason: "the request travels as the query payload".to_owned(),
                },
                Some(Err(e)) => newheel_schemas::SimReply::Error {
                    reason: format!("{e:#}"),
                },
                Some(Ok(req)) => match ctl_world.lock() {
                    Ok(mut w) => match w.apply(req) {
                        Ok(detail) => newheel_schemas::SimReply::Ok { detail },
                        Err(reason) => newheel_schemas::SimReply::Error { reason },
                    },
                    Err(_) => newheel_schemas::SimReply::Error {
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
        .context("declaring the simulator's control queryable")?;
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

impl World {
    /// Carries out a control request; refused requests change nothing.
    pub fn apply(&mut self, req: newheel_schemas::SimRequest) -> Result<String, String> {
        use newheel_schemas::{FailureKind, SimRequest};
        match req {
            SimRequest::Spawn { description, pose } => {
                let d = newheel_formats::description::RobotDescription::parse(
                    &description,
                    "spawn request",
                )
                .map_err(|e| format!("{:#}", anyhow::Error::new(e)))?;
                let model = d
                    .to_model("spawn request")
                    .map_err(|e| format!("{:#}", anyhow::Error::new(e)))?;
                if !pose.is_finite() {
                    return Err("pose must be finite".to_owned());
                }
                if self.robots.iter().any(|r| &r.id == model.id()) {
                    return Err(format!("robot {} already exists", model.id()));
                }
                for w in model.wheels() {
                    if self.module_mut(&w.id).is_some() {
                        return Err(format!("module {} already exists", w.id));
                    }
                }
                self.robots.push(Robot::from_model(&model, pose));
                Ok(format!(
                    "spawned {} with {} modules",
                    model.id(),
                    model.len()
                ))
            }
            SimRequest::Remove { robot } => {
                let before = self.robots.len();
                self.robots.retain(|r| r.id != robot);
                if self.robots.len() == before {
                    return Err(format!("no robot {robot}"));
                }
                Ok(format!("removed {robot}"))
            }
            SimRequest::Attach {
                wheel,
                robot,
                mount,
            } => {
                if !mount.is_finite() {
                    return Err("mount must be finite".to_owned());
                }
                let target = self
                    .robots
                    .iter()
                    .position(|r| r.id == robot)
                    .ok_or_else(|| format!("no robot {robot}"))?;
                let (r, k) = self
                    .module_mut(&wheel)
                    .ok_or_else(|| format!("no module {wheel}"))?;
                let mut m = self.robots[r].modules.remove(k);
                self.robots[r].invalidate_loads();
                self.robots[target].invalidate_loads();
                m.mount = mount;
                m.attached = true;
                m.left_at = None;
                self.robots[target].modules.push(m);
                Ok(format!("{wheel} attached to {robot}"))
            }
            SimRequest::Eject { wheel } => {
                let (r, k) = self
                    .module_mut(&wheel)
                    .ok_or_else(|| format!("no module {wheel}"))?;
                self.robots[r].eject(k);
                Ok(format!("{wheel} released"))
            }
            SimRequest::Fail {
                wheel,
                kind,
                silent,
            } => {
                let (r, k) = self
                    .module_mut(&wheel)
                    .ok_or_else(|| format!("no module {wheel}"))?;
                let f = &mut self.robots[r].modules[k].fault;
                f.steer |= matches!(kind, FailureKind::Steer | FailureKind::Both);
                f.drive |= matches!(kind, FailureKind::Drive | FailureKind::Both);
                f.silent = silent;
                Ok(format!(
                    "{wheel}: {} failure{}",
                    kind.as_str(),
                    if silent { " (silent)" } else { "" }
                ))
            }
            SimRequest::Repair { wheel } => {
                let (r, k) = self
                    .module_mut(&wheel)
                    .ok_or_else(|| format!("no module {wheel}"))?;
                self.robots[r].modules[k].fault = crate::physics::HwFault::default();
                Ok(format!("{wheel} repaired"))
            }
            SimRequest::SetTerrain {
                preset,
                slope,
                downhill,
            } => {
                let p = crate::terrain::Preset::parse(&preset).ok_or_else(|| {
                    format!("{preset:?} is not concrete, gravel, regolith or sand")
                })?;
                if !(slope.is_finite() && slope.abs() < 0.6 && downhill.is_finite()) {
                    return Err("slope must be finite and below 0.6 rad".to_owned());
                }
                self.terrain = Terrain {
                    preset: p,
                    slope,
                    downhill,
                    patches: Vec::new(),
                };
                Ok(format!("terrain {preset}"))
            }
            SimRequest::Reset { robot, pose } => {
                if !pose.is_finite() {
                    return Err("pose must be finite".to_owned());
                }
                let r = self
                    .robots
                    .iter_mut()
                    .find(|r| r.id == robot)
                    .ok_or_else(|| format!("no robot {robot}"))?;
                r.reset(pose);
                Ok(format!("{robot} reset"))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use newheel_schemas::{FailureKind, Pose2, RobotId, SimRequest};

    fn world() -> World {
        let mut w = World {
            terrain: Terrain::default(),
            robots: Vec::new(),
            t: 0.0,
        };
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/robots/square4.toml"),
        )
        .unwrap();
        w.apply(SimRequest::Spawn {
            description: text,
            pose: Pose2::default(),
        })
        .unwrap();
        w
    }

    #[test]
    fn control_requests_change_the_world_and_refusals_do_not() {
        let mut w = world();
        let wid = |s: &str| WheelId::new(s).unwrap();
        assert!(
            w.apply(SimRequest::Fail {
                wheel: wid("w3"),
                kind: FailureKind::Drive,
                silent: true
            })
            .is_ok()
        );
        let (r, k) = w.module_mut(&wid("w3")).unwrap();
        assert!(w.robots[r].modules[k].fault.drive && w.robots[r].modules[k].fault.silent);
        assert!(w.apply(SimRequest::Eject { wheel: wid("w1") }).is_ok());
        assert!(!w.robots[0].modules[0].attached);
        assert!(w.apply(SimRequest::Eject { wheel: wid("nope") }).is_err());
        assert!(
            w.apply(SimRequest::SetTerrain {
                preset: "mud".into(),
                slope: 0.0,
                downhill: 0.0
            })
            .is_err()
        );
        assert_eq!(w.terrain.preset, crate::terrain::Preset::Concrete);
        assert!(
            w.apply(SimRequest::Reset {
                robot: RobotId::new("r1").unwrap(),
                pose: Pose2 {
                    x: 1.0,
                    y: 0.0,
                    theta: 0.0
                }
            })
            .is_ok()
        );
        assert_eq!(w.robots[0].pose.x, 1.0);
        assert!(
            w.apply(SimRequest::Remove {
                robot: RobotId::new("r1").unwrap()
            })
            .is_ok()
        );
        assert!(w.robots.is_empty());
    }
}
