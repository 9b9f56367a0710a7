//! Recording one robot over Zenoh: subscribers on its status, its wheels'
//! setpoints and states and its ground truth feed a [`Recorder`] on a
//! thread of its own.
//!
//! Zenoh's callbacks only decode, stamp (wall clock, ns since the Unix
//! epoch) and `try_send` into a bounded queue; a full queue drops the event
//! and counts it, so a slow disk never blocks Zenoh's receive threads. The
//! writer thread closes a chunk every `flush_every`, so a killed recorder
//! loses at most that much. On shutdown the subscribers are undeclared, the
//! queue drained, and the summary and indexes written.

use std::future::Future;
use std::io::{Seek, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use newheel_schemas::{Pose2, RobotId, RobotStatus, WheelSetpoint, WheelState, keys};
use zenoh::Session;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use super::{NetError, decode_sample};
use newheel_formats::record::{Event, RecordError, RecordStats, Recorder};

/// How the live recorder runs.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Close the current chunk this often (bounds what a crash loses).
    pub flush_every: Duration,
    /// Events queued between Zenoh's callbacks and the writer.
    pub queue: usize,
}

impl Default for LiveOptions {
    /// A flush a second, 16 384 queued events (about 40 s of a
    /// four-wheel robot's traffic).
    fn default() -> Self {
        LiveOptions {
            flush_every: Duration::from_secs(1),
            queue: 16_384,
        }
    }
}

/// Why a live recording failed.
#[derive(Debug, thiserror::Error)]
pub enum LiveRecordError {
    /// Declaring a subscriber failed.
    #[error("subscribing")]
    Net(#[from] NetError),
    /// Writing the file failed.
    #[error("writing the recording")]
    Record(#[from] RecordError),
    /// The writer thread panicked or was cancelled.
    #[error("the recording's writer thread died: {0}")]
    Writer(String),
}

/// Wall-clock time, ns since the Unix epoch.
pub fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

type Queue = SyncSender<Option<(u64, Event)>>;

fn push(tx: &Queue, dropped: &AtomicU64, event: Event) {
    match tx.try_send(Some((now_ns(), event))) {
        Ok(()) => {}
        Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
            dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

fn writer_loop<W: Write + Seek>(
    mut rec: Recorder<W>,
    rx: std::sync::mpsc::Receiver<Option<(u64, Event)>>,
    flush_every: Duration,
) -> Result<Recorder<W>, RecordError> {
    let mut last_flush = Instant::now();
    loop {
        match rx.recv_timeout(flush_every) {
            Ok(Some((t, e))) => rec.write(t, &e)?,
            Ok(None) | Err(RecvTimeoutError::Disconnected) => return Ok(rec),
            Err(RecvTimeoutError::Timeout) => {}
        }
        if last_flush.elapsed() >= flush_every {
            rec.flush()?;
            last_flush = Instant::now();
        }
    }
}

/// Records the recorder's robot from `session` until `shutdown` completes
/// (or the writer fails), then finishes the file.
pub async fn record_live<W, F>(
    session: &Session,
    recorder: Recorder<W>,
    opts: &LiveOptions,
    shutdown: F,
) -> Result<RecordStats, LiveRecordError>
where
    W: Write + Seek + Send + 'static,
    F: Future<Output = ()>,
{
    let robot = recorder.robot().clone();
    let (tx, rx) = sync_channel::<Option<(u64, Event)>>(opts.queue.max(1));
    let dropped = Arc::new(AtomicU64::new(0));
    let flush_every = opts.flush_every;
    let mut writer = tokio::task::spawn_blocking(move || writer_loop(recorder, rx, flush_every));

    let (sink_tx, sink_dropped) = (tx.clone(), dropped.clone());
    let subs = subscribe_events(session, &robot, move |e| push(&sink_tx, &sink_dropped, e)).await?;
    let early = tokio::select! {
        () = shutdown => None,
        r = &mut writer => Some(r),
    };
    for s in subs {
        let _ = s.undeclare().await;
    }
    let rec = match early {
        Some(r) => r,
        None => {
            // Everything queued before the stop marker is still written.
            let _ = tokio::task::spawn_blocking(move || tx.send(None).is_ok()).await;
            writer.await
        }
    };
    let mut rec = rec.map_err(|e| LiveRecordError::Writer(e.to_string()))??;
    rec.count_dropped(dropped.load(Ordering::Relaxed));
    let finish = tokio::task::spawn_blocking(move || rec.finish());
    Ok(finish
        .await
        .map_err(|e| LiveRecordError::Writer(e.to_string()))??)
}

/// Turns one sample of a recorded key into an event (`None`: not ours or
/// not decodable, so not recorded).
type Parse = fn(&Sample) -> Option<Event>;

fn parse_status(s: &Sample) -> Option<Event> {
    decode_sample::<RobotStatus>(s).ok().map(Event::Status)
}

fn parse_setpoint(s: &Sample) -> Option<Event> {
    let (_, w) = keys::parse_wheel_leaf(s.key_expr().as_str(), "setpoint")?;
    let sp = decode_sample::<WheelSetpoint>(s).ok()?;
    Some(Event::Setpoint(w, sp))
}

fn parse_state(s: &Sample) -> Option<Event> {
    let (_, w) = keys::parse_wheel_leaf(s.key_expr().as_str(), "state")?;
    let st = decode_sample::<WheelState>(s).ok()?;
    Some(Event::State(w, st))
}

fn parse_truth(s: &Sample) -> Option<Event> {
    decode_sample::<Pose2>(s).ok().map(Event::Truth)
}

/// Subscribes to everything recorded about `robot`: its status, its wheels'
/// setpoints and states, and its ground truth. Each sample that decodes
/// goes to `sink` as an [`Event`], from Zenoh's callback thread: `sink`
/// must not block (queue with `try_send`, and count what does not fit).
/// The live recorder and the live view (`newheel viz`) share it, so what
/// they see is the same.
///
/// # Errors
///
/// [`NetError`] if a subscriber cannot be declared.
pub async fn subscribe_events<F>(
    session: &Session,
    robot: &RobotId,
    sink: F,
) -> Result<Vec<Subscriber<()>>, NetError>
where
    F: Fn(Event) + Clone + Send + Sync + 'static,
{
    let feeds: [(String, Parse); 4] = [
        (keys::status(robot), parse_status),
        (keys::wheel_setpoint_all(robot), parse_setpoint),
        (keys::wheel_state_all(robot), parse_state),
        (keys::sim_truth(robot), parse_truth),
    ];
    let mut subs = Vec::with_capacity(feeds.len());
    for (key, parse) in feeds {
        let sink = sink.clone();
        let sub = session
            .declare_subscriber(key.clone())
            .callback(move |s| {
                if let Some(e) = parse(&s) {
                    sink(e);
                }
            })
            .await
            .map_err(|e| NetError::zenoh(format!("subscribing to {key}"), e))?;
        subs.push(sub);
    }
    Ok(subs)
}
