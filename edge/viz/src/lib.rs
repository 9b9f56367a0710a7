//! # newheel-viz: the live view in Foxglove
//!
//! [`run`] serves robots on the network to the Foxglove app, on the
//! `foxglove` SDK's WebSocket server (protocol `foxglove.sdk.v1`, the one
//! the app's "Open connection" speaks). It follows the robots' body tokens
//! (`newheel/*/body/*`): a robot that appears gets its channels, one that
//! leaves loses them (the app sees them unadvertised).
//!
//! The channels are the MCAP recorder's own (topics, schema names, JSON
//! schemas and messages all come from
//! [`newheel_formats::record::Translator`], fed by the same subscribers as
//! `newheel record`): status, odometry, setpoints and states, mode changes
//! and faults as JSON, and `foxglove.SceneUpdate`, `foxglove.FrameTransform`
//! and `foxglove.PoseInFrame`. A recording and the live view look the same.
//!
//! Zenoh's callbacks only decode and `try_send` into a bounded queue (a
//! full queue drops the event and counts it); one task translates and
//! logs. The server binds to loopback unless told otherwise (the CLI
//! refuses another address without `--expose`; see SECURITY.md).
//!
//! A network shell: it may import zenoh, tokio, foxglove and newheel's
//! crates, and must never import clap (the CLI and the simulator parse
//! their own flags).

use std::collections::{BTreeSet, HashMap};
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use newheel_formats::record::{Event, Message, Translator, schema_json};
use newheel_net::record::{now_ns, subscribe_events};
use newheel_net::{NetError, watch_tokens};
use newheel_schemas::{InstanceId, RobotId, keys};
use tokio::sync::mpsc;
use zenoh::Session;
use zenoh::pubsub::Subscriber;

/// Events queued between Zenoh's callbacks and the live view's task:
/// about 20 s of a four-wheel robot's traffic.
pub const QUEUE: usize = 8192;

/// What to serve, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct VizConfig {
    /// The robots to show; empty: every robot that appears.
    pub robots: Vec<RobotId>,
    /// The address the WebSocket server binds to (`127.0.0.1` by default).
    pub host: String,
    /// Its port (0: any free one; the port taken is reported).
    pub port: u16,
}

impl Default for VizConfig {
    /// Every robot, on `127.0.0.1:8765` (the Foxglove app's default).
    fn default() -> Self {
        VizConfig {
            robots: Vec::new(),
            host: "127.0.0.1".to_owned(),
            port: 8765,
        }
    }
}

/// Why the live view stopped.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// The WebSocket server did not start (the port is taken, say).
    #[error("the Foxglove WebSocket server on {host}:{port} did not start")]
    Server {
        /// Where.
        host: String,
        /// Which port.
        port: u16,
        /// Why.
        #[source]
        source: foxglove::FoxgloveError,
    },
    /// A subscription could not be declared.
    #[error("subscribing")]
    Net(#[from] NetError),
}

/// A robot's body token came or went.
#[derive(Debug)]
struct Presence {
    robot: RobotId,
    instance: InstanceId,
    alive: bool,
}

/// One robot on show.
struct Shown {
    translator: Translator,
    bodies: BTreeSet<InstanceId>,
    channels: HashMap<String, Arc<RawChannel>>,
    _subs: Vec<Subscriber<()>>,
}

impl Shown {
    fn close(self) {
        for ch in self.channels.values() {
            ch.close();
        }
    }
}

/// The live view's state: the robots on show and where their events go.
struct View {
    cfg: VizConfig,
    ctx: Arc<Context>,
    session: Session,
    shown: HashMap<RobotId, Shown>,
    events: mpsc::Sender<(RobotId, u64, Event)>,
    dropped: Arc<AtomicU64>,
    messages: Vec<Message>,
}

/// Serves the robots on `session` to Foxglove until `shutdown` completes.
/// `listening` is told the port the server took, once it accepts
/// connections.
///
/// # Errors
///
/// The server does not start, or a subscription cannot be declared.
pub async fn run<F, L>(
    cfg: VizConfig,
    session: Session,
    shutdown: F,
    listening: L,
) -> Result<(), VizError>
where
    F: Future<Output = ()>,
    L: FnOnce(u16),
{
    let ctx = Context::new();
    let server = WebSocketServer::new()
        .name("newheel")
        .bind(cfg.host.clone(), cfg.port)
        .context(&ctx)
        .start()
        .await
        .map_err(|source| VizError::Server {
            host: cfg.host.clone(),
            port: cfg.port,
            source,
        })?;
    listening(server.port());
    let (ptx, mut presence) = mpsc::channel::<Presence>(256);
    let _tokens = watch_tokens(
        &session,
        keys::all_bodies(),
        ptx,
        "live view",
        |key, alive| {
            let (robot, instance) = keys::parse_body_alive(key)?;
            Some(Presence {
                robot,
                instance,
                alive,
            })
        },
    )
    .await?;
    let (etx, mut events) = mpsc::channel(QUEUE);
    let mut view = View {
        cfg,
        ctx,
        session,
        shown: HashMap::new(),
        events: etx,
        dropped: Arc::default(),
        messages: Vec::new(),
    };
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            Some(p) = presence.recv() => view.presence(p).await?,
            Some((robot, t, e)) = events.recv() => view.show(&robot, t, &e),
        }
    }
    for (_, s) in view.shown.drain() {
        s.close();
    }
    let dropped = view.dropped.load(Ordering::Relaxed);
    if dropped > 0 {
        tracing::warn!("live view: {dropped} events dropped (queue full)");
    }
    server.stop().wait().await;
    Ok(())
}

impl View {
    fn wanted(&self, robot: &RobotId) -> bool {
        self.cfg.robots.is_empty() || self.cfg.robots.contains(robot)
    }

    /// A body token came or went: a robot appears (its subscriptions and
    /// translator) or, with its last body gone, leaves (its channels
    /// closed).
    async fn presence(&mut self, p: Presence) -> Result<(), VizError> {
        if !self.wanted(&p.robot) {
            return Ok(());
        }
        if !p.alive {
            if let Some(s) = self.shown.get_mut(&p.robot) {
                s.bodies.remove(&p.instance);
                if s.bodies.is_empty()
                    && let Some(s) = self.shown.remove(&p.robot)
                {
                    tracing::info!("live view: {} left", p.robot);
                    s.close();
                }
            }
            return Ok(());
        }
        if let Some(s) = self.shown.get_mut(&p.robot) {
            s.bodies.insert(p.instance);
            return Ok(());
        }
        let (tx, dropped, robot) = (self.events.clone(), self.dropped.clone(), p.robot.clone());
        let subs = subscribe_events(&self.session, &p.robot, move |e| {
            if tx.try_send((robot.clone(), now_ns(), e)).is_err() {
                dropped.fetch_add(1, Ordering::Relaxed);
            }
        })
        .await?;
        tracing::info!("live view: {} appeared", p.robot);
        self.shown.insert(
            p.robot.clone(),
            Shown {
                translator: Translator::new(p.robot.clone()),
                bodies: BTreeSet::from([p.instance]),
                channels: HashMap::new(),
                _subs: subs,
            },
        );
        Ok(())
    }

    /// Translates one event and logs its messages on their channels
    /// (advertised at their first message).
    fn show(&mut self, robot: &RobotId, t_ns: u64, event: &Event) {
        let Some(s) = self.shown.get_mut(robot) else {
            return;
        };
        self.messages.clear();
        if let Err(e) = s.translator.messages(t_ns, event, &mut self.messages) {
            tracing::warn!("live view: {robot}: {e}");
            return;
        }
        for m in &self.messages {
            let ch = match s.channels.get(&m.topic) {
                Some(ch) => ch.clone(),
                None => match channel(&self.ctx, m) {
                    Ok(ch) => {
                        s.channels.insert(m.topic.clone(), ch.clone());
                        ch
                    }
                    Err(e) => {
                        tracing::warn!("live view: channel {}: {e}", m.topic);
                        continue;
                    }
                },
            };
            ch.log_with_meta(&m.data, PartialMetadata::with_log_time(t_ns));
        }
    }
}

/// The channel of `m`'s topic: JSON messages, its JSON schema.
fn channel(ctx: &Arc<Context>, m: &Message) -> Result<Arc<RawChannel>, foxglove::FoxgloveError> {
    let schema = schema_json(m.schema).to_string().into_bytes();
    ChannelBuilder::new(m.topic.clone())
        .message_encoding("json")
        .schema(Schema::new(m.schema, "jsonschema", schema))
        .context(ctx)
        .build_raw()
}
