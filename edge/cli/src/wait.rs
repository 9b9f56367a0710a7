//! `goto --wait`: following a robot's status stream until it reports the
//! commanded goal reached.
//!
//! [`GoalJudge`] decides what each status says of the goal, [`Progress`]
//! shows at most two lines a second (one line rewritten in place on a
//! terminal), and [`wait_for_goal`] runs them on a status subscription until
//! the goal is reached, replaced, the wait times out or Ctrl-C.

use std::future::Future;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Result;
use tokio::time::Instant;
use zenoh::handlers::FifoChannelHandler;
use zenoh::pubsub::Subscriber;
use zenoh::sample::Sample;

use newheel_schemas::{Pose2, RobotId, RobotStatus};

use super::remote::{print_inline, print_line, secs};
use super::status::{StatusDecoder, pose_error};
use newheel_core::geom::wrap_angle;

/// How long `goto --wait` waits.
#[derive(Debug, Clone, Copy)]
pub struct WaitLimits {
    /// Give up after this long.
    pub wait_timeout: Duration,
    /// Give up when no status has arrived for this long.
    pub silence: Duration,
    /// Give up when the robot has been immobile for this long.
    pub immobile: Duration,
}

impl WaitLimits {
    /// Gives up on a silent robot after 3 s, on an immobile one after 1 s.
    pub fn new(wait_timeout: Duration) -> Self {
        WaitLimits {
            wait_timeout,
            silence: Duration::from_secs(3),
            immobile: Duration::from_secs(1),
        }
    }
}

/// How a `goto --wait` ended.
#[derive(Debug, Clone, PartialEq)]
pub enum WaitOutcome {
    /// The robot reported the goal reached.
    Reached {
        /// The status that said so.
        status: Box<RobotStatus>,
        /// Time since the wait started.
        elapsed: Duration,
    },
    /// The robot's goal changed before it was reached: another goal, or
    /// none (a stop, a drive).
    Replaced(Option<Pose2>),
    /// `wait_timeout` lapsed; the last status, if any.
    TimedOut(Option<Box<RobotStatus>>),
    /// The robot stayed immobile (no wheels, or none that can move it) for
    /// `limits.immobile`: it will not get there.
    Immobile(Box<RobotStatus>),
    /// The robot's body agent withdrew its liveliness token.
    BodyGone,
    /// No status for `after`; the last one, if any.
    Silent {
        /// The last status.
        last: Option<Box<RobotStatus>>,
        /// How long it was silent.
        after: Duration,
    },
    /// Ctrl-C.
    Interrupted,
}

/// How long statuses with another goal are taken for ones published before
/// the command was applied.
pub const SETTLE: Duration = Duration::from_secs(1);

/// Two goals are the same if they agree within this (m, and rad after
/// wrapping).
pub const SAME_GOAL_EPS: f64 = 1e-9;

/// `a` and `b` are the same goal (headings compared modulo 2π).
pub fn same_goal(a: Pose2, b: Pose2) -> bool {
    (a.x - b.x).abs() <= SAME_GOAL_EPS
        && (a.y - b.y).abs() <= SAME_GOAL_EPS
        && wrap_angle(a.theta - b.theta).abs() <= SAME_GOAL_EPS
}

/// Judges statuses against the commanded goal.
#[derive(Debug, Clone)]
pub struct GoalJudge {
    goal: Pose2,
    started: Instant,
    seen_ours: bool,
}

/// What one status says of the goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Verdict {
    /// Still going (or a status from before the command).
    Pending,
    /// Reached.
    Reached,
    /// Another goal, or none.
    Replaced(Option<Pose2>),
}

impl GoalJudge {
    /// A judge for `goal`, commanded at `started`.
    pub fn new(goal: Pose2, started: Instant) -> Self {
        Self {
            goal,
            started,
            seen_ours: false,
        }
    }

    /// Reached when `goal_reached` is set and the status's goal is ours.
    /// A goal cleared with `goal_reached` set, once ours was seen, also
    /// counts as reached (a body may drop the goal on arrival). Another
    /// goal, or none, is a replacement, except during the first [`SETTLE`]
    /// before ours has been seen (statuses published before the command
    /// was applied may still be in flight).
    pub fn judge(&mut self, status: &RobotStatus, now: Instant) -> Verdict {
        if status.goal.is_some_and(|g| same_goal(g, self.goal)) {
            self.seen_ours = true;
            return if status.goal_reached {
                Verdict::Reached
            } else {
                Verdict::Pending
            };
        }
        if status.goal.is_none() && status.goal_reached && self.seen_ours {
            return Verdict::Reached;
        }
        if !self.seen_ours && now.saturating_duration_since(self.started) < SETTLE {
            return Verdict::Pending;
        }
        Verdict::Replaced(status.goal)
    }
}

/// The progress display of `goto --wait`: at most one line every
/// [`Progress::PERIOD`], rewritten in place on a terminal.
#[derive(Debug)]
pub struct Progress {
    inline: bool,
    last: Option<Instant>,
    dirty: bool,
    closed: bool,
}

impl Progress {
    /// The shortest time between two progress lines.
    pub const PERIOD: Duration = Duration::from_millis(500);

    /// `inline`: rewrite one line with carriage returns (for a terminal).
    pub fn new(inline: bool) -> Self {
        Self {
            inline,
            last: None,
            dirty: false,
            closed: false,
        }
    }

    /// The progress text for `status` towards `goal`.
    pub fn text(status: &RobotStatus, goal: Pose2) -> String {
        let (distance, heading) = pose_error(status.pose, goal);
        format!(
            "distance {distance:.2} m, heading error {heading:.2} rad, mode {}",
            status.mode.as_str()
        )
    }

    /// Shows `status` unless a line was shown less than [`Self::PERIOD`] ago.
    pub fn show(&mut self, status: &RobotStatus, goal: Pose2, now: Instant) -> Result<()> {
        if self.closed
            || self
                .last
                .is_some_and(|t| now.saturating_duration_since(t) < Self::PERIOD)
        {
            return Ok(());
        }
        self.last = Some(now);
        let text = Self::text(status, goal);
        let written = if self.inline {
            self.dirty = true;
            print_inline(&text)?
        } else {
            print_line(&text)?
        };
        self.closed = !written;
        Ok(())
    }

    /// Ends an in-place line with a newline.
    pub fn finish(&mut self) -> Result<()> {
        if self.dirty && !self.closed {
            print_line("")?;
        }
        self.dirty = false;
        Ok(())
    }
}

/// Follows the statuses on `subscriber` until the commanded `goal` is
/// reached or replaced, or the wait gives up: `limits.wait_timeout`
/// lapses, the robot stays immobile, its body's token (on `bodies`, if
/// given) goes, no status arrives for `limits.silence`, or `interrupt`
/// resolves (Ctrl-C in the CLI).
///
/// Fix (`goto --wait` kept waiting on a robot that cannot move): it waited
/// the whole 120 s for a robot with no wheels or no body, printing "mode
/// immobile" hundreds of times, and ended with "it keeps going".
///
/// # Errors
///
/// The subscription ends, stdout fails, or `interrupt` fails.
pub async fn wait_for_goal<S, I>(
    source: &mut S,
    goal: Pose2,
    limits: WaitLimits,
    progress: &mut Progress,
    interrupt: I,
) -> Result<WaitOutcome>
where
    S: StatusSource,
    I: Future<Output = Result<()>>,
{
    let started = Instant::now();
    let give_up = started + limits.wait_timeout;
    let mut judge = GoalJudge::new(goal, started);
    let mut last: Option<Box<RobotStatus>> = None;
    let mut silence_deadline = started + limits.silence;
    let mut immobile_since: Option<Instant> = None;
    tokio::pin!(interrupt);
    loop {
        let status = tokio::select! {
            result = &mut interrupt => {
                result?;
                return Ok(WaitOutcome::Interrupted);
            }
            () = tokio::time::sleep_until(give_up) => {
                return Ok(WaitOutcome::TimedOut(last));
            }
            () = tokio::time::sleep_until(silence_deadline) => {
                return Ok(WaitOutcome::Silent { last, after: limits.silence });
            }
            input = source.next() => match input? {
                Heard::BodyGone => return Ok(WaitOutcome::BodyGone),
                Heard::Nothing => continue,
                Heard::Status(status) => status,
            },
        };
        let now = Instant::now();
        silence_deadline = now + limits.silence;
        if status.dof == 0 {
            // The body drops a goal it cannot reach at once; a passing
            // immobile configuration gets `limits.immobile`.
            let since = *immobile_since.get_or_insert(now);
            if status.goal.is_none() || now.saturating_duration_since(since) >= limits.immobile {
                return Ok(WaitOutcome::Immobile(status));
            }
        } else {
            immobile_since = None;
        }
        match judge.judge(&status, now) {
            Verdict::Reached => {
                return Ok(WaitOutcome::Reached {
                    status,
                    elapsed: now.saturating_duration_since(started),
                });
            }
            Verdict::Replaced(by) => return Ok(WaitOutcome::Replaced(by)),
            Verdict::Pending => {
                progress.show(&status, goal, now)?;
                last = Some(status);
            }
        }
    }
}

/// What a [`StatusSource`] heard.
#[derive(Debug)]
pub enum Heard {
    /// A status of the robot.
    Status(Box<RobotStatus>),
    /// Something that was not a status (an undecodable sample, another
    /// body's token): keep waiting.
    Nothing,
    /// The robot's body agent withdrew its liveliness token.
    BodyGone,
}

/// Where `goto --wait` hears from the robot: its status stream and its
/// body's liveliness.
pub trait StatusSource {
    /// The next thing heard.
    ///
    /// # Errors
    ///
    /// The stream ended.
    fn next(&mut self) -> impl Future<Output = Result<Heard>>;
}

/// The robot's status subscription, with the JSON fallback decoder and
/// (when given) a subscription to its body's liveliness tokens.
pub struct ZenohStatus<'a> {
    /// The status subscription.
    pub statuses: &'a Subscriber<FifoChannelHandler<Sample>>,
    /// The body liveliness subscription.
    pub bodies: Option<&'a Subscriber<FifoChannelHandler<Sample>>>,
    /// Decodes a status sample, falling back on a JSON query.
    pub decoder: &'a mut StatusDecoder,
}

impl StatusSource for ZenohStatus<'_> {
    async fn next(&mut self) -> Result<Heard> {
        tokio::select! {
            Some(token) = next_token(self.bodies) => {
                Ok(if token.kind() == zenoh::sample::SampleKind::Delete {
                    Heard::BodyGone
                } else {
                    Heard::Nothing
                })
            }
            sample = self.statuses.recv_async() => {
                let sample = sample.map_err(|_| anyhow::anyhow!("the status subscription ended"))?;
                Ok(match self.decoder.decode(&sample).await {
                    Some(status) => Heard::Status(Box::new(status)),
                    None => Heard::Nothing,
                })
            }
        }
    }
}

/// The next liveliness sample of `bodies`; never, without one.
async fn next_token(bodies: Option<&Subscriber<FifoChannelHandler<Sample>>>) -> Option<Sample> {
    match bodies {
        Some(b) => b.recv_async().await.ok(),
        None => std::future::pending().await,
    }
}

pub(crate) fn report_wait(
    robot: &RobotId,
    goal: Pose2,
    outcome: &WaitOutcome,
    wait_timeout: Duration,
) -> ExitCode {
    let pose = |p: Pose2| format!("x {:.3} m, y {:.3} m, θ {:.3} rad", p.x, p.y, p.theta);
    match outcome {
        WaitOutcome::Reached { status, elapsed } => {
            let (distance, heading) = pose_error(status.pose, goal);
            let line = format!(
                "{robot} reached the goal ({}) in {:.1} s; final error {distance:.3} m, {heading:.3} rad",
                pose(goal),
                elapsed.as_secs_f64()
            );
            // A closed stdout does not change the outcome.
            let _ = print_line(&line);
            ExitCode::SUCCESS
        }
        WaitOutcome::Replaced(Some(other)) => {
            eprintln!(
                "the goal of {robot} was replaced by another ({}) before it was reached",
                pose(*other)
            );
            ExitCode::from(1)
        }
        WaitOutcome::Replaced(None) => {
            eprintln!(
                "{robot} dropped the goal before reaching it (stopped, or given another command)"
            );
            ExitCode::from(1)
        }
        WaitOutcome::TimedOut(last) => {
            let left = match last {
                Some(s) => {
                    let (distance, heading) = pose_error(s.pose, goal);
                    format!("still {distance:.2} m and {heading:.2} rad away")
                }
                None => "no status received".to_owned(),
            };
            eprintln!(
                "{robot} did not reach the goal within {} ({left}); it keeps going: `newheel stop {robot}` stops it",
                secs(wait_timeout)
            );
            ExitCode::from(1)
        }
        WaitOutcome::Immobile(s) => {
            eprintln!(
                "{robot} cannot reach the goal: it is immobile (mode {}, {} of its wheels online); giving up",
                s.mode.as_str(),
                s.wheels.iter().filter(|w| w.online).count()
            );
            ExitCode::from(1)
        }
        WaitOutcome::BodyGone => {
            eprintln!("{robot}'s body agent went away (its liveliness token vanished); giving up");
            ExitCode::from(1)
        }
        WaitOutcome::Silent { last, after } => {
            eprintln!(
                "no status from {robot} for {}{}; giving up (is its body agent still running?)",
                secs(*after),
                match last {
                    Some(s) => {
                        let (d, _) = pose_error(s.pose, goal);
                        format!(", last seen {d:.2} m from the goal")
                    }
                    None => String::new(),
                }
            );
            ExitCode::from(1)
        }
        WaitOutcome::Interrupted => {
            eprintln!(
                "interrupted; {robot} keeps going to its goal: `newheel stop {robot}` stops it"
            );
            ExitCode::from(130)
        }
    }
}

#[cfg(test)]
mod tests;
