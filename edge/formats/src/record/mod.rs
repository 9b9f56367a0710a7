//! MCAP recordings: [`Recorder`] writes typed [`Event`]s, and [`read`]
//! reads a recording back (whole, or as far as a cut-off file goes) and
//! rebuilds a [`crate::trace::Trace`] from it. What each event becomes on
//! which channel is [`Translator`]'s, which the live view (`newheel viz`)
//! shares, so a recording and the live view carry the same channels.
//!
//! The recorder is pure and synchronous: it takes the log time of each
//! event (ns; sim time in the fast simulator, wall-clock time when
//! recording over Zenoh) and writes to any `Write + Seek`. No Zenoh, no
//! async: `net::record` puts it on the network, the simulator's fast mode
//! calls it from its loop.
//!
//! # What a recording holds
//!
//! Every channel is JSON (`message_encoding = "json"`) with a `jsonschema`
//! schema: newheel's own messages as their JSON codec writes them (schemas
//! from [`newheel_schemas::record::json_schema`]) and three of Foxglove's
//! well-known schemas ([`foxglove`]). JSON keeps a recording readable by any
//! MCAP tool without code generation, and Foxglove draws the well-known
//! types by their schema name. Topics mirror the Zenoh keys
//! ([`newheel_schemas::keys`]):
//!
//! | topic | schema | when |
//! |---|---|---|
//! | `newheel/<robot>/status` | `newheel.RobotStatus` | each status (10 Hz) |
//! | `newheel/<robot>/odom` | `newheel.Odometry` | each status |
//! | `newheel/<robot>/wheel/<wheel>/setpoint` | `newheel.WheelSetpoint` | each setpoint (50 Hz) |
//! | `newheel/<robot>/wheel/<wheel>/state` | `newheel.WheelState` | each state (50 Hz +) |
//! | `newheel/sim/truth/<robot>` | `newheel.Pose2` | each ground-truth pose (20 Hz) |
//! | `newheel/<robot>/events/mode` | `newheel.ModeChange` | on each mode change |
//! | `newheel/<robot>/events/fault` | `newheel.Fault` | on each new fault |
//! | `newheel/<robot>/viz/tf` | `foxglove.FrameTransform` | `world` → `<robot>/base_link`: ground truth, or odometry when there is none |
//! | `newheel/<robot>/viz/odom_pose` | `foxglove.PoseInFrame` | odometry pose in `world`, each status |
//! | `newheel/<robot>/viz/truth_pose` | `foxglove.PoseInFrame` | ground truth in `world` |
//! | `newheel/<robot>/viz/scene` | `foxglove.SceneUpdate` | body, wheels and mode label in `<robot>/base_link`, each status |
//!
//! # Durability
//!
//! Messages go into zstd-compressed chunks of about [`CHUNK_SIZE`] bytes
//! (uncompressed); each completed chunk is written to the file at once
//! (unbuffered), and [`Recorder::flush`] closes the current chunk early
//! (the live recorder does so every second). A process killed mid-run
//! leaves a file that a linear reader ([`read::Recording::read`]) reads up
//! to its last completed chunk; [`Recorder::finish`] writes the summary
//! and the indexes.

mod faults;
pub mod foxglove;
pub mod read;
mod scene;
pub mod translate;

pub use faults::FaultTracker;
pub use translate::{Message, Translator, schema_json};

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

use newheel_schemas::{Pose2, RobotId, RobotStatus, WheelId, WheelSetpoint, WheelState};

pub use read::{ChannelInfo, Recording};

/// Target uncompressed chunk size, bytes.
pub const CHUNK_SIZE: u64 = 256 * 1024;

/// The frame everything is drawn in.
pub const WORLD_FRAME: &str = "world";

/// The body frame of `robot` in the Foxglove scene: `<robot>/base_link`.
pub fn base_frame(robot: &RobotId) -> String {
    format!("{robot}/base_link")
}

/// Why a recording could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created or read.
    #[error("cannot open {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library refused (a write failed, the file is not MCAP).
    #[error("MCAP")]
    Mcap(#[from] mcap::McapError),
    /// The file does not begin with MCAP's magic bytes.
    #[error("not an MCAP file: it does not begin with MCAP's magic bytes ({len} bytes long)")]
    NotMcap {
        /// The file's length, bytes.
        len: usize,
    },
    /// The recording holds no status of the robot asked for.
    #[error("the recording has no status of {robot}")]
    NoStatus {
        /// `robot <id>` or `any robot`.
        robot: String,
    },
    /// A message could not be encoded or decoded as JSON.
    #[error("JSON of a {schema} message")]
    Json {
        /// The schema name.
        schema: String,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
}

/// One thing that happened, to be recorded.
// A status is the big variant (about 300 bytes on the stack): it comes at
// 10 Hz, the small ones at the control rate, and a recorder queue of a few
// hundred events is a few hundred kB; boxing it would buy nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// A status of the recorded robot (also yields odometry, mode changes,
    /// new faults and the scene).
    Status(RobotStatus),
    /// A setpoint the body sent a wheel.
    Setpoint(WheelId, WheelSetpoint),
    /// A state a wheel reported.
    State(WheelId, WheelState),
    /// The simulator's ground-truth pose of the robot.
    Truth(Pose2),
}

/// What was written.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordStats {
    /// Messages written, over all channels.
    pub messages: u64,
    /// Events that arrived but were dropped (the live recorder's queue was
    /// full).
    pub dropped: u64,
    /// Channels.
    pub channels: usize,
}

/// Writes events of one robot to an MCAP file.
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    translator: Translator,
    schemas: HashMap<&'static str, u16>,
    channels: HashMap<String, u16>,
    sequence: u32,
    last_ns: u64,
    stats: RecordStats,
    /// Reused between events.
    messages: Vec<Message>,
}

impl<W: Write + Seek> std::fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("robot", self.translator.robot())
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl Recorder<File> {
    /// Creates (or truncates) `path` and records `robot` into it.
    pub fn create(path: &Path, robot: RobotId) -> Result<Self, RecordError> {
        let file = File::create(path).map_err(|source| RecordError::Io {
            path: path.to_owned(),
            source,
        })?;
        Recorder::new(file, robot)
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// Records `robot` into `w`.
    pub fn new(w: W, robot: RobotId) -> Result<Self, RecordError> {
        let writer = mcap::WriteOptions::new()
            .profile("")
            .library(concat!("newheel ", env!("CARGO_PKG_VERSION")))
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(CHUNK_SIZE))
            .create(w)?;
        Ok(Recorder {
            writer,
            translator: Translator::new(robot),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            sequence: 0,
            last_ns: 0,
            stats: RecordStats::default(),
            messages: Vec::new(),
        })
    }

    /// The recorded robot.
    pub fn robot(&self) -> &RobotId {
        self.translator.robot()
    }

    /// What has been written so far.
    pub fn stats(&self) -> &RecordStats {
        &self.stats
    }

    /// Counts `n` events dropped before they reached the recorder.
    pub fn count_dropped(&mut self, n: u64) {
        self.stats.dropped += n;
    }

    fn channel(&mut self, topic: &str, schema: &'static str) -> Result<u16, RecordError> {
        if let Some(id) = self.channels.get(topic) {
            return Ok(*id);
        }
        let schema_id = match self.schemas.get(schema) {
            Some(id) => *id,
            None => {
                let text = schema_json(schema);
                let id =
                    self.writer
                        .add_schema(schema, "jsonschema", text.to_string().as_bytes())?;
                self.schemas.insert(schema, id);
                id
            }
        };
        let id = self
            .writer
            .add_channel(schema_id, topic, "json", &BTreeMap::new())?;
        self.channels.insert(topic.to_owned(), id);
        self.stats.channels = self.channels.len();
        Ok(id)
    }

    fn put(&mut self, t_ns: u64, m: &Message) -> Result<(), RecordError> {
        let channel_id = self.channel(&m.topic, m.schema)?;
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id,
                sequence: self.sequence,
                log_time: self.last_ns,
                publish_time: t_ns,
            },
            &m.data,
        )?;
        self.stats.messages += 1;
        Ok(())
    }

    /// Records `event` at `t_ns` (ns). Log times never decrease: an event
    /// older than the last one is logged at the last one's time (its
    /// publish time keeps `t_ns`).
    pub fn write(&mut self, t_ns: u64, event: &Event) -> Result<(), RecordError> {
        self.last_ns = self.last_ns.max(t_ns);
        let mut messages = std::mem::take(&mut self.messages);
        messages.clear();
        let result = self
            .translator
            .messages(t_ns, event, &mut messages)
            .and_then(|()| messages.iter().try_for_each(|m| self.put(t_ns, m)));
        self.messages = messages;
        result
    }

    /// Closes the current chunk and writes it out, so that everything
    /// recorded so far survives a crash.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        self.writer.flush()?;
        Ok(())
    }

    /// Writes the last chunk, the summary and the indexes, and returns what
    /// was written.
    pub fn finish(self) -> Result<RecordStats, RecordError> {
        self.finish_into().map(|(stats, _)| stats)
    }

    /// [`Recorder::finish`], also handing back the writer (e.g. an
    /// in-memory `Cursor`).
    pub fn finish_into(mut self) -> Result<(RecordStats, W), RecordError> {
        self.writer.finish()?;
        let mut w = self.writer.into_inner();
        w.flush().map_err(mcap::McapError::from)?;
        Ok((self.stats, w))
    }
}
