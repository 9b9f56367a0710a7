//! Reading a recording back: every message in file order with its
//! channel, whether the file was closed cleanly (summary present) or cut
//! off, and the trajectory [`Trace`] it holds.

use std::collections::BTreeMap;
use std::path::Path;

use newheel_schemas::{MotionMode, Pose2, RobotId, keys};
use serde::Deserialize;

use super::RecordError;
use crate::trace::{PhaseMark, Sample, Trace};

/// One channel of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    /// Topic.
    pub topic: String,
    /// Schema name (empty for none).
    pub schema: String,
    /// Schema encoding, e.g. `jsonschema`.
    pub schema_encoding: String,
    /// Message encoding, e.g. `json`.
    pub encoding: String,
    /// Messages read.
    pub count: u64,
}

/// One message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Message {
    /// Its channel's topic.
    pub topic: String,
    /// Log time, ns.
    pub log_time: u64,
    /// Publish time, ns.
    pub publish_time: u64,
    /// The payload.
    pub data: Vec<u8>,
}

/// A whole recording, as far as it could be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recording {
    /// Channels by topic.
    pub channels: BTreeMap<String, ChannelInfo>,
    /// Messages in file order.
    pub messages: Vec<Message>,
    /// The file ends with a summary and footer (a clean stop).
    pub complete: bool,
    /// Why reading stopped early (a file cut off mid-chunk), if it did.
    pub truncated: Option<String>,
}

impl Recording {
    /// Reads `path`.
    pub fn open(path: &Path) -> Result<Self, RecordError> {
        let bytes = std::fs::read(path).map_err(|source| RecordError::Io {
            path: path.to_owned(),
            source,
        })?;
        Recording::read(&bytes)
    }

    /// Reads a recording from its bytes with a linear (streaming) reader
    /// that needs no summary: a cut-off file yields every message up to
    /// its last complete chunk. Fails only when the file is not MCAP.
    ///
    /// Fix (replay of a file that is not MCAP exited 0): a file without
    /// MCAP's leading magic read as an empty, cut-off recording.
    pub fn read(bytes: &[u8]) -> Result<Self, RecordError> {
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RecordError::NotMcap { len: bytes.len() });
        }
        let complete = matches!(mcap::Summary::read(bytes), Ok(Some(_)));
        let stream = mcap::MessageStream::new_with_options(
            bytes,
            enumset::EnumSet::only(mcap::read::Options::IgnoreEndMagic),
        )?;
        let mut channels: BTreeMap<String, ChannelInfo> = BTreeMap::new();
        let mut messages = Vec::new();
        let mut truncated = None;
        for m in stream {
            let m = match m {
                Ok(m) => m,
                Err(e) => {
                    truncated = Some(e.to_string());
                    break;
                }
            };
            let topic = m.channel.topic.clone();
            channels
                .entry(topic.clone())
                .or_insert_with(|| ChannelInfo {
                    topic: topic.clone(),
                    schema: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.name.clone())
                        .unwrap_or_default(),
                    schema_encoding: m
                        .channel
                        .schema
                        .as_ref()
                        .map(|s| s.encoding.clone())
                        .unwrap_or_default(),
                    encoding: m.channel.message_encoding.clone(),
                    count: 0,
                })
                .count += 1;
            messages.push(Message {
                topic,
                log_time: m.log_time,
                publish_time: m.publish_time,
                data: m.data.into_owned(),
            });
        }
        Ok(Recording {
            channels,
            messages,
            complete,
            truncated,
        })
    }

    /// Messages on `topic`.
    pub fn count(&self, topic: &str) -> u64 {
        self.channels.get(topic).map_or(0, |c| c.count)
    }

    /// The robots whose status was recorded.
    pub fn robots(&self) -> Vec<RobotId> {
        self.channels
            .keys()
            .filter_map(|t| keys::parse_status(t))
            .collect()
    }

    /// Log times of the first and last message, ns.
    pub fn span_ns(&self) -> Option<(u64, u64)> {
        let first = self.messages.iter().map(|m| m.log_time).min()?;
        let last = self.messages.iter().map(|m| m.log_time).max()?;
        Some((first, last))
    }

    /// The trajectory of `robot` (the only recorded robot when `None`):
    /// a sample at each ground-truth pose (or each status when the
    /// recording has no ground truth), with the latest status's odometry,
    /// mode and wheel headings; a phase for each new goal. Times are
    /// seconds from the first message; contact forces are not recorded
    /// (NaN).
    pub fn trace(&self, robot: Option<&RobotId>) -> Result<Trace, RecordError> {
        let robot = match robot {
            Some(r) => r.clone(),
            None => self
                .robots()
                .into_iter()
                .next()
                .ok_or_else(|| no_status(None))?,
        };
        let status_topic = keys::status(&robot);
        let truth_topic = keys::sim_truth(&robot);
        let has_truth = self.count(&truth_topic) > 0;
        let t0 = self.span_ns().map_or(0, |s| s.0);
        let mut trace = Trace {
            scenario: format!("recording of {robot}"),
            wheel_ids: Vec::new(),
            wheel_mounts: Vec::new(),
            samples: Vec::new(),
            phases: Vec::new(),
        };
        let mut latest: Option<StatusView> = None;
        for m in &self.messages {
            let truth = if m.topic == status_topic {
                let st: StatusView = decode(m, "newheel.RobotStatus")?;
                note_status(&mut trace, &st);
                latest = Some(st);
                if has_truth {
                    continue;
                }
                None
            } else if m.topic == truth_topic {
                Some(Pose2::from(decode::<PoseView>(m, "newheel.Pose2")?))
            } else {
                continue;
            };
            let Some(st) = &latest else { continue };
            let headings = trace
                .wheel_ids
                .iter()
                .map(|id| {
                    st.wheels
                        .iter()
                        .find(|w| w.id == *id && w.online)
                        .map_or(f64::NAN, |w| w.heading)
                })
                .collect();
            trace.samples.push(Sample {
                t: (m.log_time.saturating_sub(t0)) as f64 * 1e-9,
                pose: truth.unwrap_or(st.pose.into()),
                odom: st.pose.into(),
                mode: st.mode,
                wheel_headings: headings,
                wheel_forces: vec![f64::NAN; trace.wheel_ids.len()],
            });
        }
        if latest.is_none() {
            return Err(no_status(Some(&robot)));
        }
        if trace.phases.is_empty() {
            let nan = Pose2 {
                x: f64::NAN,
                y: f64::NAN,
                theta: f64::NAN,
            };
            trace.phases.push(PhaseMark {
                name: "recording".to_owned(),
                start: 0,
                goal: nan,
            });
        }
        Ok(trace)
    }
}

/// Adds the wheels `st` names for the first time and, when its goal is new,
/// a phase.
fn note_status(trace: &mut Trace, st: &StatusView) {
    for w in &st.wheels {
        if !trace.wheel_ids.contains(&w.id) {
            trace.wheel_ids.push(w.id.clone());
            trace.wheel_mounts.push((w.mount.x, w.mount.y));
        }
    }
    if let Some(goal) = st.goal.map(Pose2::from)
        && trace.phases.last().is_none_or(|p| p.goal != goal)
    {
        trace.phases.push(PhaseMark {
            name: format!("goal {}", trace.phases.len() + 1),
            start: trace.samples.len(),
            goal,
        });
    }
}

fn no_status(robot: Option<&RobotId>) -> RecordError {
    RecordError::NoStatus {
        robot: robot.map_or("any robot".to_owned(), |r| format!("robot {r}")),
    }
}

fn decode<T: serde::de::DeserializeOwned>(m: &Message, schema: &str) -> Result<T, RecordError> {
    serde_json::from_slice(&m.data).map_err(|source| RecordError::Json {
        schema: schema.to_owned(),
        source,
    })
}

/// JSON writes a NaN (e.g. the heading of a wheel not yet heard from) as
/// `null`; replay reads it back as NaN.
fn nan_if_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The parts of a recorded `RobotStatus` that a trace needs, read
/// leniently (NaN written as `null`).
#[derive(Debug, Deserialize)]
struct StatusView {
    mode: MotionMode,
    pose: PoseView,
    goal: Option<PoseView>,
    wheels: Vec<WheelView>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
struct PoseView {
    #[serde(deserialize_with = "nan_if_null")]
    x: f64,
    #[serde(deserialize_with = "nan_if_null")]
    y: f64,
    #[serde(deserialize_with = "nan_if_null")]
    theta: f64,
}

impl From<PoseView> for Pose2 {
    fn from(p: PoseView) -> Self {
        Pose2 {
            x: p.x,
            y: p.y,
            theta: p.theta,
        }
    }
}

#[derive(Debug, Deserialize)]
struct WheelView {
    id: String,
    online: bool,
    mount: MountView,
    #[serde(deserialize_with = "nan_if_null")]
    heading: f64,
}

#[derive(Debug, Deserialize)]
struct MountView {
    #[serde(deserialize_with = "nan_if_null")]
    x: f64,
    #[serde(deserialize_with = "nan_if_null")]
    y: f64,
}
