//! The ROS 2 face's Zenoh shell (`body-agent --ros2`): a ROS node
//! `newheel_body` on rmw_zenoh's wire format, with no ROS installation.
//! It declares the node's and its entities' graph tokens, publishes what
//! [`crate::ros::RosFace`] translates (each sample with rmw_zenoh's
//! attachment), and turns `cmd_vel` (Twist and TwistStamped) into the same
//! [`BodyEvent::CmdVel`] that `newheel/<robot>/cmd_vel` raises. Samples
//! without an attachment, with bad CDR or with out-of-range numbers are
//! dropped and counted, and logged at most once a second.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use newheel_schemas::ros2::msg::{
    DiagnosticArray, JointState, Odometry, StringMsg, TfMessage, Time, Twist, TwistStamped,
};
use newheel_schemas::ros2::types::{self, RosType};
use newheel_schemas::ros2::{
    Attachment, EntityKind, Qos, data_key, entity_token, gid_of, node_token,
};
use newheel_schemas::{DriveCommand, RobotStatus, Validate};
use tokio::sync::Notify;
use zenoh::Session;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::qos::{CongestionControl, Reliability};
use zenoh_ext::{AdvancedPublisher, AdvancedPublisherBuilderExt, CacheConfig, MissDetectionConfig};

use crate::core::BodyCore;
use crate::ros::{RosFace, RosNames};

/// The node's name.
pub const NODE_NAME: &str = "newheel_body";

/// How the ROS face is set up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RosConfig {
    /// ROS domain (`ROS_DOMAIN_ID`).
    pub domain: u32,
    /// Namespace and frame prefix.
    pub names: RosNames,
}

impl RosConfig {
    /// Namespace `/<robot>`, no frame prefix, domain `$ROS_DOMAIN_ID` (0
    /// when unset or not a number).
    pub fn for_robot(robot: &newheel_schemas::RobotId) -> RosConfig {
        let domain = std::env::var("ROS_DOMAIN_ID")
            .ok()
            .and_then(|d| d.parse().ok())
            .filter(|d| *d <= 232)
            .unwrap_or(0);
        RosConfig {
            domain,
            names: RosNames {
                namespace: format!("/{robot}"),
                frame_prefix: String::new(),
            },
        }
    }
}

/// One ROS publisher: its advanced publisher, graph token, GID and
/// sequence.
struct RosPub {
    publisher: AdvancedPublisher<'static>,
    _token: LivelinessToken,
    gid: [u8; 16],
    seq: i64,
}

impl RosPub {
    async fn put<T: serde::Serialize>(&mut self, msg: &T) {
        let Ok(bytes) = newheel_schemas::ros2::encode(msg) else {
            return;
        };
        self.seq += 1;
        let att = Attachment {
            sequence: self.seq,
            source_time_ns: now_ns(),
            gid: self.gid,
        };
        if let Err(e) = self
            .publisher
            .put(bytes)
            .attachment(att.to_bytes().to_vec())
            .await
        {
            tracing::debug!("ROS publish failed: {e}");
        }
    }
}

fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

fn stamp() -> Time {
    let ns = now_ns();
    Time {
        sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
        nanosec: u32::try_from(ns % 1_000_000_000).unwrap_or(0),
    }
}

/// What `cmd_vel` delivered, latest wins.
#[derive(Debug, Default)]
pub struct RosCmdVel {
    latest: Mutex<Option<Twist>>,
    /// Woken on each accepted twist.
    pub wake: Notify,
    refused: AtomicU64,
}

impl RosCmdVel {
    /// Samples refused so far (no attachment, bad CDR, out of range).
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }

    /// Takes the newest twist.
    pub fn take(&self) -> Option<Twist> {
        self.latest.lock().ok().and_then(|mut g| g.take())
    }
}

/// The ROS face's live part.
pub struct RosShell {
    cfg: RosConfig,
    face: RosFace,
    _node: LivelinessToken,
    /// Batches for the publisher task (it owns the publishers, so the
    /// control loop never waits on a put).
    out: tokio::sync::mpsc::Sender<Vec<Out>>,
    _publisher: tokio::task::JoinHandle<()>,
    _cmd_vel: [Subscriber<()>; 2],
    _cmd_tokens: Vec<LivelinessToken>,
    /// `cmd_vel` as it arrives.
    pub cmd_vel: Arc<RosCmdVel>,
    last_model: Option<newheel_core::model::RobotModel>,
    last_diag: Option<(Instant, String)>,
    /// Refusals logged so far, and when last.
    logged: (u64, f64),
    last_tick: Option<f64>,
}

impl std::fmt::Debug for RosShell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosShell")
            .field("cfg", &self.cfg)
            .finish_non_exhaustive()
    }
}

/// A per-process node id: rmw_zenoh numbers nodes and entities per
/// context; one node per body agent, so 0 serves.
const NODE_ID: u64 = 0;

impl RosShell {
    /// Declares the node, its publishers and its `cmd_vel` subscriptions.
    ///
    /// # Errors
    ///
    /// A declaration failed.
    pub async fn declare(session: &Session, cfg: RosConfig) -> Result<RosShell> {
        let face = RosFace::new(cfg.names.clone());
        let zid = session.zid().to_string();
        let node = session
            .liveliness()
            .declare_token(node_token(
                cfg.domain,
                &zid,
                NODE_ID,
                &cfg.names.namespace,
                NODE_NAME,
            ))
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("declaring the ROS node's graph token")?;
        let cmd_vel = Arc::new(RosCmdVel::default());
        let mut shell_ids = 1u64;
        let mut publisher = |topic: String, ty: RosType, qos: Qos| {
            let id = shell_ids;
            shell_ids += 1;
            declare_pub(session.clone(), cfg.clone(), topic, ty, qos, id)
        };
        let odom = publisher(face.topic("odom"), types::ODOMETRY, Qos::reliable(10)).await?;
        let tf = publisher(face.topic("tf"), types::TF_MESSAGE, Qos::reliable(100)).await?;
        let tf_static =
            publisher(face.topic("tf_static"), types::TF_MESSAGE, Qos::latched(1)).await?;
        let joints = publisher(
            face.topic("joint_states"),
            types::JOINT_STATE,
            Qos::reliable(10),
        )
        .await?;
        let description = publisher(
            face.topic("robot_description"),
            types::STRING,
            Qos::latched(1),
        )
        .await?;
        let diagnostics = publisher(
            "/diagnostics".to_owned(),
            types::DIAGNOSTIC_ARRAY,
            Qos::reliable(10),
        )
        .await?;
        let (subs, tokens) = declare_cmd_vel(session, &cfg, &face, &cmd_vel, shell_ids).await?;
        let pubs = Pubs {
            odom,
            tf,
            tf_static,
            joints,
            description,
            diagnostics,
        };
        let (out, rx) = tokio::sync::mpsc::channel(OUT_BATCHES);
        Ok(RosShell {
            cfg,
            face,
            _node: node,
            out,
            _publisher: tokio::spawn(pubs.run(rx)),
            _cmd_vel: subs,
            _cmd_tokens: tokens,
            cmd_vel,
            last_model: None,
            last_diag: None,
            logged: (0, f64::NEG_INFINITY),
            last_tick: None,
        })
    }

    /// The drive command for the newest ROS twist, in the current mode.
    pub fn drive_command(&mut self, core: &BodyCore) -> Option<DriveCommand> {
        let twist = self.cmd_vel.take()?;
        let centre = core
            .solution()
            .map_or(nalgebra::Vector2::zeros(), |s| s.centre);
        self.face.cmd_vel(&twist, centre).ok()
    }

    /// Publishes one control tick's worth: odom, tf and joint_states; the
    /// description and static transforms when the model changed;
    /// diagnostics each second and on change. The messages are built here
    /// and handed to the publisher task; a batch that finds the task
    /// behind is dropped (newest wins), except that a new description is
    /// offered again on the next tick.
    pub fn tick(&mut self, core: &BodyCore, now: f64) {
        // At most the control rate: the extra ticks a cmd_vel flood
        // causes (every 2 ms) do not multiply the ROS traffic.
        if self
            .last_tick
            .is_some_and(|t| now - t < MIN_PUBLISH_PERIOD_S)
        {
            return;
        }
        self.last_tick = Some(now);
        let st = core.status(now);
        let s = stamp();
        let mut batch = vec![
            Out::Odom(Box::new(self.face.odometry(&st, s))),
            Out::Tf(self.face.tf(&st, s)),
        ];
        let mut new_model = None;
        if let Some(model) = core.model() {
            batch.push(Out::Joints(self.face.joint_states(&st, model, now, s)));
            if self.last_model.as_ref() != Some(model)
                && let Ok(urdf) = newheel_formats::urdf::to_urdf_string(model)
            {
                batch.push(Out::Description(
                    StringMsg { data: urdf },
                    self.face.tf_static(model, s),
                ));
                new_model = Some(model.clone());
            }
        }
        if let Some(d) = self.diagnostics_if_due(&st, s) {
            batch.push(Out::Diagnostics(d));
        }
        if self.out.try_send(batch).is_ok()
            && let Some(m) = new_model
        {
            self.last_model = Some(m);
        }
        self.log_refusals(now);
    }

    fn log_refusals(&mut self, now: f64) {
        let refused = self.cmd_vel.refused.load(Ordering::Relaxed);
        let (logged, at) = self.logged;
        if refused > logged && now - at >= 1.0 {
            tracing::warn!(
                "ROS cmd_vel: refused {} samples (no attachment, bad CDR or out of range); {refused} since start",
                refused - logged
            );
            self.logged = (refused, now);
        }
    }

    fn diagnostics_if_due(&mut self, st: &RobotStatus, s: Time) -> Option<DiagnosticArray> {
        let mut d = self.face.diagnostics(st, Time::default());
        let key = format!("{:?}", d.status);
        let due = match &self.last_diag {
            None => true,
            Some((at, last)) => at.elapsed() >= Duration::from_secs(1) || *last != key,
        };
        if !due {
            return None;
        }
        d.header.stamp = s;
        self.last_diag = Some((Instant::now(), key));
        Some(d)
    }
}

/// The shortest time between two publications of odom, tf and
/// joint_states, s (about 50 Hz, the control rate, with some slack for
/// the tick's jitter).
const MIN_PUBLISH_PERIOD_S: f64 = 0.018;

/// Batches in flight to the publisher task.
const OUT_BATCHES: usize = 4;

/// One message for the publisher task.
#[derive(Debug)]
enum Out {
    Odom(Box<Odometry>),
    Tf(TfMessage),
    Joints(JointState),
    /// The URDF and the mounts, together.
    Description(StringMsg, TfMessage),
    Diagnostics(DiagnosticArray),
}

/// The face's publishers, owned by the publisher task.
struct Pubs {
    odom: RosPub,
    tf: RosPub,
    tf_static: RosPub,
    joints: RosPub,
    description: RosPub,
    diagnostics: RosPub,
}

impl Pubs {
    async fn run(mut self, mut rx: tokio::sync::mpsc::Receiver<Vec<Out>>) {
        while let Some(batch) = rx.recv().await {
            for out in batch {
                match out {
                    Out::Odom(m) => self.odom.put(&m).await,
                    Out::Tf(m) => self.tf.put(&m).await,
                    Out::Joints(m) => self.joints.put(&m).await,
                    Out::Description(urdf, mounts) => {
                        self.description.put(&urdf).await;
                        self.tf_static.put(&mounts).await;
                    }
                    Out::Diagnostics(m) => self.diagnostics.put(&m).await,
                }
            }
        }
    }
}

async fn declare_pub(
    session: Session,
    cfg: RosConfig,
    topic: String,
    ty: RosType,
    qos: Qos,
    entity: u64,
) -> Result<RosPub> {
    let zid = session.zid().to_string();
    let token_key = entity_token(
        cfg.domain,
        &zid,
        NODE_ID,
        entity,
        EntityKind::Publisher,
        &cfg.names.namespace,
        NODE_NAME,
        &topic,
        &ty,
        &qos,
    );
    let key = data_key(cfg.domain, &topic, &ty);
    let mut builder = session
        .declare_publisher(key.clone())
        .congestion_control(CongestionControl::Drop)
        .reliability(if qos.best_effort {
            Reliability::BestEffort
        } else {
            Reliability::Reliable
        })
        .advanced();
    if qos.transient_local {
        // As rmw_zenoh: detectable, a cache of `depth`, and sporadic
        // heartbeats so reliable subscribers notice a missed last sample.
        builder = builder
            .publisher_detection()
            .cache(CacheConfig::default().max_samples(qos.depth as usize))
            .sample_miss_detection(
                MissDetectionConfig::default().sporadic_heartbeat(Duration::from_millis(500)),
            );
    }
    let publisher = builder
        .await
        .map_err(anyhow::Error::from_boxed)
        .with_context(|| format!("declaring the ROS publisher on {key}"))?;
    let token = session
        .liveliness()
        .declare_token(token_key.clone())
        .await
        .map_err(anyhow::Error::from_boxed)
        .context("declaring a ROS publisher's graph token")?;
    Ok(RosPub {
        publisher,
        _token: token,
        gid: gid_of(&token_key),
        seq: 0,
    })
}

/// Subscribes `/<ns>/cmd_vel` as Twist and as TwistStamped.
async fn declare_cmd_vel(
    session: &Session,
    cfg: &RosConfig,
    face: &RosFace,
    sink: &Arc<RosCmdVel>,
    first_entity: u64,
) -> Result<([Subscriber<()>; 2], Vec<LivelinessToken>)> {
    let topic = face.topic("cmd_vel");
    let zid = session.zid().to_string();
    let mut subs = Vec::new();
    let mut tokens = Vec::new();
    for (i, (ty, stamped)) in [(types::TWIST, false), (types::TWIST_STAMPED, true)]
        .into_iter()
        .enumerate()
    {
        let s = sink.clone();
        let sub = session
            .declare_subscriber(data_key(cfg.domain, &topic, &ty))
            .callback(move |sample| {
                let twist = sample
                    .attachment()
                    .and_then(|a| Attachment::from_bytes(&a.to_bytes()).ok())
                    .and_then(|_| {
                        let bytes = sample.payload().to_bytes();
                        if stamped {
                            newheel_schemas::ros2::decode::<TwistStamped>(&bytes)
                                .ok()
                                .map(|t| t.twist)
                        } else {
                            newheel_schemas::ros2::decode::<Twist>(&bytes).ok()
                        }
                    })
                    .filter(|t| t.validate().is_ok());
                match twist {
                    Some(t) => {
                        if let Ok(mut g) = s.latest.lock() {
                            *g = Some(t);
                        }
                        s.wake.notify_one();
                    }
                    None => {
                        s.refused.fetch_add(1, Ordering::Relaxed);
                    }
                }
            })
            .await
            .map_err(anyhow::Error::from_boxed)
            .context("subscribing to the ROS cmd_vel")?;
        subs.push(sub);
        let token = entity_token(
            cfg.domain,
            &zid,
            NODE_ID,
            first_entity + i as u64,
            EntityKind::Subscription,
            &cfg.names.namespace,
            NODE_NAME,
            &topic,
            &ty,
            &Qos::best_effort(10),
        );
        tokens.push(
            session
                .liveliness()
                .declare_token(token)
                .await
                .map_err(anyhow::Error::from_boxed)
                .context("declaring the cmd_vel graph token")?,
        );
    }
    let subs: [Subscriber<()>; 2] = subs
        .try_into()
        .map_err(|_| anyhow::anyhow!("two cmd_vel subscriptions"))?;
    Ok((subs, tokens))
}
