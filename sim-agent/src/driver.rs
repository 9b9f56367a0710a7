//! The one scenario runner: phases, failures at their times, goals,
//! ejections, arrival and what each phase measured. It does no I/O of its
//! own; it acts on a [`World`], of which there are two: the in-process
//! lockstep world (`crate::run`, fast mode) and the Zenoh world
//! (`crate::distributed`, real agents over the network). Every rule of a
//! run is here, so the two modes cannot drift apart.

use newheel_formats::trace::{PhaseMark, Sample, Trace};
use newheel_schemas::{
    Command, CommandReply, FailureKind, GotoCommand, MotionMode, Pose2, WheelCommand, WheelId,
};

use crate::physics::{HwFault, Robot};
use crate::result::{
    DetectionResult, ForceStats, PhaseResult, REACH_HEADING_RAD, REACH_POSITION_M, RunError,
    SAMPLE_PERIOD, TimelineEntry, TimelineEvent, pose_error, sample_of,
};
use crate::scenario::{Phase, Scenario};

/// The goal goes out this long after a phase starts, s: once the events
/// at t = 0 have reached the body (a control period and a bit), as an
/// operator would send it.
pub const GOAL_DELAY_S: f64 = 0.1;

/// What the body says, as the driver reads it each observation.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyView {
    /// The motion mode in effect.
    pub mode: MotionMode,
    /// The go-to goal, if any.
    pub goal: Option<Pose2>,
    /// The last goal was reached.
    pub goal_reached: bool,
    /// The odometry pose.
    pub odom: Pose2,
    /// Wheels the strategy recommends ejecting.
    pub eject_recommended: Vec<WheelId>,
    /// Wheels in the body's model now.
    pub wheels: usize,
}

/// One automatic detection, timed on the world's clock.
#[derive(Debug, Clone, PartialEq)]
pub struct Detected {
    /// World time, s.
    pub t: f64,
    /// The wheel.
    pub wheel: WheelId,
    /// What it was found to have failed.
    pub kind: FailureKind,
    /// Who found it, the evidence and what was done.
    pub detection: newheel_schemas::FaultDetection,
}

/// Something worth telling a person as the run goes (with the time into
/// the phase, s).
#[derive(Debug, Clone, PartialEq)]
pub enum Note<'a> {
    /// A phase starts.
    Phase(&'a Phase),
    /// About once a simulated second, the phase's name.
    Progress(&'a str),
    /// A module's hardware fails now.
    Fails(&'a crate::scenario::FailureEvent),
    /// An ejection was asked for, and the answer.
    Ejected(&'a str, &'a CommandReply),
    /// The mode changed.
    Mode(MotionMode),
    /// The strategy recommends ejecting this wheel.
    EjectAdvised(&'a WheelId),
    /// A detection, as the body logged it.
    Detected(&'a Detected),
    /// A fresh module was plugged in.
    Attached(&'a crate::scenario::AttachEvent),
    /// The goal was reached.
    Reached,
}

/// A robot in a world the driver can act on.
pub trait World {
    /// The world's clock, s.
    fn now(&self) -> f64;

    /// How often the driver looks at the body, s.
    fn observe_period(&self) -> f64;

    /// Lets the world run until its clock reads `t`.
    ///
    /// # Errors
    ///
    /// The world cannot go on (a recording failed, a session closed).
    fn advance_to(&mut self, t: f64) -> Result<(), RunError>;

    /// Runs `f` on the robot's physical state (ground truth).
    fn with_robot<R>(&self, f: impl FnOnce(&Robot) -> R) -> R;

    /// Makes a module's hardware fail.
    fn fail(&mut self, wheel: &WheelId, fault: HwFault);

    /// Repairs a module's hardware.
    fn repair(&mut self, wheel: &WheelId);

    /// Plugs a fresh module `wheel` in at the mount of `replaces`, of the
    /// same kind (its limits); its agent joins the robot as any module
    /// does.
    ///
    /// # Errors
    ///
    /// `replaces` is not a module of the robot, or `wheel` is one already.
    fn attach(&mut self, wheel: &WheelId, replaces: &WheelId) -> Result<(), RunError>;

    /// Puts the robot back at `pose`, at rest, its odometry reset too.
    ///
    /// # Errors
    ///
    /// The body did not take the new pose.
    fn reset(&mut self, pose: Pose2) -> Result<(), RunError>;

    /// Sends a command to the body.
    ///
    /// # Errors
    ///
    /// The command could not reach the body.
    fn command(&mut self, cmd: Command) -> Result<CommandReply, RunError>;

    /// What the body says now.
    fn body(&self) -> BodyView;

    /// The detections the body has made since world time `since`.
    fn detections_since(&self, since: f64) -> Vec<Detected>;
}

/// Runs every phase of `scenario` on `world`, appending to `trace`.
///
/// # Errors
///
/// The world cannot go on, or the body refused a goal.
pub fn run_phases<W: World>(
    world: &mut W,
    scenario: &Scenario,
    trace: &mut Trace,
    note: &mut dyn FnMut(f64, Note<'_>),
) -> Result<Vec<PhaseResult>, RunError> {
    let mut results = Vec::new();
    for phase in &scenario.phases {
        for id in &phase.repairs {
            if let Ok(w) = WheelId::new(id.clone()) {
                world.repair(&w);
            }
        }
        if phase.reset {
            world.reset(scenario.start_pose())?;
        }
        if phase.reset || !phase.repairs.is_empty() {
            let t = world.now() + 0.1;
            world.advance_to(t)?;
        }
        note(0.0, Note::Phase(phase));
        let (result, samples) = PhaseRun::new(world, scenario, phase, trace).run(world, note)?;
        trace.samples.extend(samples);
        results.push(result);
        // Fresh modules plugged in during the phase join the trace's
        // wheels, in the physics' order (their headings' slots).
        world.with_robot(|r| {
            for m in r.modules.iter().skip(trace.wheel_ids.len()) {
                trace.wheel_ids.push(m.id.to_string());
                trace.wheel_mounts.push((m.mount.x, m.mount.y));
            }
        });
    }
    Ok(results)
}

/// One phase in progress.
struct PhaseRun<'a> {
    scenario: &'a Scenario,
    phase: &'a Phase,
    goal: Pose2,
    t0: f64,
    failures: Vec<&'a crate::scenario::FailureEvent>,
    ejections: Vec<&'a crate::scenario::EjectEvent>,
    attachments: Vec<&'a crate::scenario::AttachEvent>,
    timeline: Vec<TimelineEntry>,
    /// The mode and model size last put on the timeline.
    shape: Option<(MotionMode, usize)>,
    goal_sent: bool,
    /// The body has shown this goal not yet reached: the previous phase
    /// may have had the same goal, reached.
    seen_unreached: bool,
    reached_at: Option<f64>,
    modes: Vec<MotionMode>,
    eject_advice: Vec<WheelId>,
    path: f64,
    last_pose: Pose2,
    forces: ForceStats,
    energy0: f64,
    ejected_before: Vec<String>,
    next_sample: f64,
    next_progress: f64,
    samples: Vec<Sample>,
    detections_told: usize,
}

fn energy(r: &Robot) -> f64 {
    r.modules.iter().map(|m| m.energy).sum()
}

fn detached(r: &Robot) -> Vec<String> {
    r.modules
        .iter()
        .filter(|m| !m.attached)
        .map(|m| m.id.to_string())
        .collect()
}

impl<'a> PhaseRun<'a> {
    fn new<W: World>(
        world: &W,
        scenario: &'a Scenario,
        phase: &'a Phase,
        trace: &mut Trace,
    ) -> Self {
        let goal = Pose2 {
            x: phase.goal[0],
            y: phase.goal[1],
            theta: phase.goal[2],
        };
        trace.phases.push(PhaseMark {
            name: phase.name.clone(),
            start: trace.samples.len(),
            goal,
        });
        let t0 = world.now();
        let (n, energy0, last_pose, ejected_before) =
            world.with_robot(|r| (r.modules.len(), energy(r), r.pose, detached(r)));
        PhaseRun {
            scenario,
            phase,
            goal,
            t0,
            failures: phase.failures.iter().collect(),
            ejections: phase.ejections.iter().collect(),
            attachments: phase.attachments.iter().collect(),
            timeline: Vec::new(),
            shape: None,
            goal_sent: false,
            seen_unreached: false,
            reached_at: None,
            modes: Vec::new(),
            eject_advice: Vec::new(),
            path: 0.0,
            last_pose,
            forces: ForceStats::new(n),
            energy0,
            ejected_before,
            next_sample: t0,
            next_progress: t0 + 1.0,
            samples: Vec::new(),
            detections_told: 0,
        }
    }

    /// The next time the driver must act, world time.
    fn next_wake<W: World>(&self, world: &W) -> f64 {
        let mut t = world.now() + world.observe_period();
        t = t.min(self.next_sample);
        for f in &self.failures {
            t = t.min(self.t0 + f.at);
        }
        for e in &self.ejections {
            t = t.min(self.t0 + e.at);
        }
        for a in &self.attachments {
            t = t.min(self.t0 + a.at);
        }
        if !self.goal_sent {
            t = t.min(self.t0 + GOAL_DELAY_S);
        }
        t
    }

    fn run<W: World>(
        mut self,
        world: &mut W,
        note: &mut dyn FnMut(f64, Note<'_>),
    ) -> Result<(PhaseResult, Vec<Sample>), RunError> {
        loop {
            self.timed_events(world, note)?;
            if self.observe(world, note) {
                let tp = world.now() - self.t0;
                self.mark(tp, TimelineEvent::Reached);
                note(tp, Note::Reached);
                break;
            }
            if world.now() - self.t0 >= self.phase.timeout {
                break;
            }
            let wake = self.next_wake(world);
            world.advance_to(wake)?;
        }
        Ok(self.finish(world))
    }

    /// Failures, ejections and the goal that are due.
    fn timed_events<W: World>(
        &mut self,
        world: &mut W,
        note: &mut dyn FnMut(f64, Note<'_>),
    ) -> Result<(), RunError> {
        // Due with a hair's margin; marked at the phase time itself.
        let tp = world.now() - self.t0 + 1e-9;
        let at = world.now() - self.t0;
        let (due, later): (Vec<_>, Vec<_>) = self.failures.iter().partition(|f| f.at <= tp);
        self.failures = later;
        for f in due {
            let fault = HwFault {
                steer: matches!(f.kind, FailureKind::Steer | FailureKind::Both),
                drive: matches!(f.kind, FailureKind::Drive | FailureKind::Both),
                silent: f.silent,
            };
            if let Ok(w) = WheelId::new(f.wheel.clone()) {
                world.fail(&w, fault);
            }
            self.mark(
                at,
                TimelineEvent::Failed {
                    wheel: f.wheel.clone(),
                    kind: f.kind,
                },
            );
            note(tp, Note::Fails(f));
        }
        let (due, later): (Vec<_>, Vec<_>) = self.ejections.iter().partition(|e| e.at <= tp);
        self.ejections = later;
        for e in due {
            if let Ok(wheel) = WheelId::new(e.wheel.clone()) {
                let reply = world.command(Command::Eject(WheelCommand { wheel }))?;
                self.mark(
                    at,
                    TimelineEvent::EjectRequested {
                        wheel: e.wheel.clone(),
                    },
                );
                note(tp, Note::Ejected(&e.wheel, &reply));
            }
        }
        self.attach_due(world, tp, at, note)?;
        if !self.goal_sent && tp >= GOAL_DELAY_S {
            let g = self.goal;
            let reply = world.command(Command::Goto(GotoCommand {
                x: g.x,
                y: g.y,
                theta: g.theta,
            }))?;
            if let CommandReply::Error { reason, .. } = reply {
                return Err(RunError::Refused {
                    scenario: self.scenario.name.clone(),
                    phase: self.phase.name.clone(),
                    reason,
                });
            }
            self.goal_sent = true;
        }
        Ok(())
    }

    /// The fresh modules due by `tp`, plugged in and marked at `at`.
    fn attach_due<W: World>(
        &mut self,
        world: &mut W,
        tp: f64,
        at: f64,
        note: &mut dyn FnMut(f64, Note<'_>),
    ) -> Result<(), RunError> {
        let (due, later): (Vec<_>, Vec<_>) = self.attachments.iter().partition(|a| a.at <= tp);
        self.attachments = later;
        for a in due {
            let ids = (
                WheelId::new(a.wheel.clone()),
                WheelId::new(a.replaces.clone()),
            );
            let (Ok(wheel), Ok(replaces)) = ids else {
                return Err(RunError::UnknownWheel {
                    scenario: self.scenario.name.clone(),
                    wheel: a.wheel.clone(),
                });
            };
            world.attach(&wheel, &replaces)?;
            self.mark(
                at,
                TimelineEvent::Attached {
                    wheel: a.wheel.clone(),
                    replaces: a.replaces.clone(),
                },
            );
            note(tp, Note::Attached(a));
        }
        Ok(())
    }

    /// Reads the body and the ground truth; true once the goal is reached.
    fn observe<W: World>(&mut self, world: &W, note: &mut dyn FnMut(f64, Note<'_>)) -> bool {
        let now = world.now();
        let tp = now - self.t0;
        let view = world.body();
        if self.modes.last() != Some(&view.mode) {
            self.modes.push(view.mode);
            note(tp, Note::Mode(view.mode));
        }
        if self.shape != Some((view.mode, view.wheels)) {
            self.shape = Some((view.mode, view.wheels));
            let (mode, wheels) = (view.mode, view.wheels);
            self.mark(tp, TimelineEvent::Mode { mode, wheels });
        }
        for w in &view.eject_recommended {
            if !self.eject_advice.contains(w) {
                self.eject_advice.push(w.clone());
                note(tp, Note::EjectAdvised(w));
            }
        }
        let found = world.detections_since(self.t0);
        for d in found.iter().skip(self.detections_told) {
            let event = TimelineEvent::Detected {
                wheel: d.wheel.to_string(),
                kind: d.kind,
            };
            self.mark(d.t - self.t0, event);
            note(d.t - self.t0, Note::Detected(d));
        }
        self.detections_told = self.detections_told.max(found.len());
        let (pose, sample, tipped) = world.with_robot(|r| {
            let s = (now >= self.next_sample - 1e-9).then(|| {
                self.forces.record(r);
                sample_of(now, r, view.odom, view.mode)
            });
            (r.pose, s, r.tipped)
        });
        if tipped {
            // A robot on its side goes nowhere: the phase ends, failed.
            return true;
        }
        self.path += (pose.x - self.last_pose.x).hypot(pose.y - self.last_pose.y);
        self.last_pose = pose;
        if let Some(s) = sample {
            self.next_sample += SAMPLE_PERIOD;
            self.samples.push(s);
        }
        if now >= self.next_progress {
            self.next_progress += 1.0;
            note(tp, Note::Progress(&self.phase.name));
        }
        let ours = view
            .goal
            .is_some_and(|g| (g.x - self.goal.x).abs() < 1e-9 && (g.y - self.goal.y).abs() < 1e-9);
        if self.goal_sent && ours && !view.goal_reached {
            self.seen_unreached = true;
        }
        if self.seen_unreached && ours && view.goal_reached {
            self.reached_at = Some(now - self.t0);
            return true;
        }
        false
    }

    fn finish<W: World>(self, world: &W) -> (PhaseResult, Vec<Sample>) {
        let detections = world
            .detections_since(self.t0)
            .into_iter()
            .map(|d| detection_result(&d, self.t0, self.phase))
            .collect();
        let (final_pose, energy1, wheels, ejected, tipped) = world.with_robot(|r| {
            let ejected: Vec<String> = detached(r)
                .into_iter()
                .filter(|id| !self.ejected_before.contains(id))
                .collect();
            (r.pose, energy(r), self.forces.wheels(r), ejected, r.tipped)
        });
        let err = pose_error(final_pose, self.goal);
        let result = PhaseResult {
            name: self.phase.name.clone(),
            tipped,
            reached: !tipped
                && self.reached_at.is_some()
                && err.position_m <= REACH_POSITION_M
                && err.heading_rad <= REACH_HEADING_RAD,
            time_s: self.reached_at.unwrap_or(world.now() - self.t0),
            final_pose,
            pose_error: err,
            path_length_m: self.path,
            modes: self.modes,
            wheels,
            energy_j: energy1 - self.energy0,
            eject_recommended: self.eject_advice.iter().map(|w| w.to_string()).collect(),
            ejected,
            detections,
            timeline: self.timeline,
        };
        (result, self.samples)
    }

    /// Puts `event` on the phase's timeline at `tp` s into the phase.
    fn mark(&mut self, tp: f64, event: TimelineEvent) {
        self.timeline.push(TimelineEntry {
            t_s: tp,
            phase: self.phase.name.clone(),
            event,
        });
    }
}

/// A detection as a phase's result, timed from the phase's start, with
/// the latency from the failure injected on its wheel.
fn detection_result(d: &Detected, t0: f64, phase: &Phase) -> DetectionResult {
    let t_s = d.t - t0;
    let latency_s = phase
        .failures
        .iter()
        .filter(|f| f.wheel == d.wheel.as_str() && f.at <= t_s + 1e-9)
        .map(|f| t_s - f.at)
        .reduce(f64::min);
    let e = d.detection.evidence;
    DetectionResult {
        wheel: d.wheel.to_string(),
        kind: d.kind,
        t_s,
        by: d.detection.by,
        detector: e.detector,
        value: e.value,
        threshold: e.threshold,
        action: d.detection.action.to_string(),
        latency_s,
    }
}
