//! What a run measures, and the pieces every runner shares: reached, time
//! to goal, final pose error (ground truth), path length, modes,
//! per-functional-wheel peak and mean force, drive energy, detections.

use newheel_core::geom::wrap_angle;
use newheel_core::model::RobotModel;
use newheel_formats::description::RobotDescription;
use newheel_formats::trace::Sample;
use newheel_schemas::{DetectedBy, Detector, FailureKind, MotionMode, Pose2};
use serde::Serialize;

use crate::physics::Robot;

/// Position tolerance for "reached", m.
pub const REACH_POSITION_M: f64 = 0.1;
/// Heading tolerance for "reached", rad.
pub const REACH_HEADING_RAD: f64 = 0.1;
/// Trace sampling period, s.
pub const SAMPLE_PERIOD: f64 = 0.05;

/// Pose error against a goal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseError {
    /// Distance, m.
    pub position_m: f64,
    /// Heading difference, rad.
    pub heading_rad: f64,
}

/// Force statistics of one functional wheel.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WheelForces {
    /// Wheel id.
    pub id: String,
    /// Largest horizontal contact force, N.
    pub peak_force_n: f64,
    /// Mean horizontal contact force while the robot moved, N.
    pub mean_force_n: f64,
    /// Mean drive-force feed-forward the body planned for it while the
    /// robot moved (its share of a dragged wheel's load, eqs. 15-16, as it
    /// reached the motor), N, along the wheel.
    pub planned_force_n: f64,
    /// Mean longitudinal contact force it made while the robot moved, N,
    /// along the wheel: compare with `planned_force_n`.
    pub longitudinal_force_n: f64,
}

/// One automatic failure detection during a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionResult {
    /// The wheel.
    pub wheel: String,
    /// What it was found to have failed.
    pub kind: FailureKind,
    /// When, s after its phase started.
    pub t_s: f64,
    /// Who found it.
    pub by: DetectedBy,
    /// The detector.
    pub detector: Detector,
    /// The signal when it fired, in the detector's unit.
    pub value: f64,
    /// The threshold it crossed.
    pub threshold: f64,
    /// What the robot did.
    pub action: String,
    /// Time since the wheel's hardware failed in this phase, s (`None`:
    /// nothing was injected on it, a false alarm).
    pub latency_s: Option<f64>,
}

/// One thing that happened in a run, timed from its phase's start: the
/// run's timeline in the JSON (`{"t_s": 4.0, "phase": "…", "event":
/// "attached", "wheel": "w5", "replaces": "w1"}`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TimelineEntry {
    /// s after the phase started.
    pub t_s: f64,
    /// The phase.
    pub phase: String,
    /// What happened.
    #[serde(flatten)]
    pub event: TimelineEvent,
}

/// What a timeline entry records.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum TimelineEvent {
    /// The body's mode, or the number of wheels its model has, changed.
    Mode {
        /// The mode now.
        mode: MotionMode,
        /// Wheels in the model now.
        wheels: usize,
    },
    /// A module's hardware failed (the scenario's event).
    Failed {
        /// The module.
        wheel: String,
        /// What failed.
        kind: FailureKind,
    },
    /// A detector found a failure.
    Detected {
        /// The module.
        wheel: String,
        /// What it found.
        kind: FailureKind,
    },
    /// An ejection was asked for (by the scenario).
    EjectRequested {
        /// The module.
        wheel: String,
    },
    /// A fresh module was plugged in.
    Attached {
        /// The fresh module.
        wheel: String,
        /// The module whose mount it took.
        replaces: String,
    },
    /// The body reported the goal reached.
    Reached,
}

/// What one phase (or a whole single-phase run) measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseResult {
    /// Phase name.
    pub name: String,
    /// Goal reached within tolerance (ground truth).
    pub reached: bool,
    /// Time to goal (or the phase's duration), s.
    pub time_s: f64,
    /// Final ground-truth pose.
    pub final_pose: Pose2,
    /// Final pose error against the goal.
    pub pose_error: PoseError,
    /// Ground-truth path length, m.
    pub path_length_m: f64,
    /// Modes in effect, in order.
    pub modes: Vec<MotionMode>,
    /// Functional wheels' forces.
    pub wheels: Vec<WheelForces>,
    /// Drive energy, J.
    pub energy_j: f64,
    /// Wheels the strategy recommended ejecting during the phase.
    pub eject_recommended: Vec<String>,
    /// Wheels ejected during the phase (by a scenario event or
    /// `--auto-eject`).
    pub ejected: Vec<String>,
    /// Failures detected during the phase.
    pub detections: Vec<DetectionResult>,
    /// The robot tipped over (its centre of mass left the support
    /// polygon): the phase failed.
    pub tipped: bool,
    /// What happened, in order.
    pub timeline: Vec<TimelineEntry>,
}

/// A whole run.
///
/// Its measured fields repeat [`PhaseResult`]'s on purpose: both are the
/// flat JSON that `sim-agent run --json` prints and `newheel-bench` and
/// BENCHMARKS.md read, and the run's figures are totals (time, path, energy
/// over every phase), not one phase's.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunResult {
    /// Scenario name.
    pub scenario: String,
    /// Every phase reached its goal.
    pub reached: bool,
    /// Total time, s.
    pub time_s: f64,
    /// Final ground-truth pose.
    pub final_pose: Pose2,
    /// Final pose error against the last goal.
    pub pose_error: PoseError,
    /// Total path length, m.
    pub path_length_m: f64,
    /// Every mode seen, in order.
    pub modes: Vec<MotionMode>,
    /// Functional wheels' forces over the run.
    pub wheels: Vec<WheelForces>,
    /// Total drive energy, J.
    pub energy_j: f64,
    /// Wheels the strategy recommended ejecting, over all phases.
    pub eject_recommended: Vec<String>,
    /// Wheels ejected, over all phases.
    pub ejected: Vec<String>,
    /// Failures detected, over all phases (times from each phase's start).
    pub detections: Vec<DetectionResult>,
    /// The robot tipped over in some phase.
    pub tipped: bool,
    /// What happened, over all phases (times from each phase's start).
    pub timeline: Vec<TimelineEntry>,
    /// Per phase, for multi-phase scenarios.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub phases: Option<Vec<PhaseResult>>,
}

/// Why a run could not start.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The robot description.
    #[error("scenario {scenario}: robot description")]
    Robot {
        /// Scenario.
        scenario: String,
        /// Why.
        #[source]
        source: Box<newheel_formats::description::DescriptionError>,
    },
    /// The robot file could not be read.
    #[error("scenario {scenario}: robot: {reason}")]
    Urdf {
        /// Scenario.
        scenario: String,
        /// Why, with its causes.
        reason: String,
    },
    /// An event names a wheel the robot does not have.
    #[error("scenario {scenario}: no wheel {wheel:?} on the robot")]
    UnknownWheel {
        /// Scenario.
        scenario: String,
        /// The wheel.
        wheel: String,
    },
    /// The recording could not be written.
    #[error("scenario {scenario}: recording")]
    Record {
        /// Scenario.
        scenario: String,
        /// Why.
        #[source]
        source: newheel_formats::record::RecordError,
    },
    /// The body could not be reached, or refused what the runner needed.
    #[error("the body: {0}")]
    Remote(String),
    /// The body refused the goal.
    #[error("scenario {scenario}, phase {phase}: the body refused the goal: {reason}")]
    Refused {
        /// Scenario.
        scenario: String,
        /// Phase.
        phase: String,
        /// Why.
        reason: String,
    },
}

/// Loads a robot from a description file (`.toml`) or from URDF following
/// newheel's convention (`.urdf`, see `newheel_formats::urdf`).
pub fn load_robot(path: &std::path::Path) -> anyhow::Result<RobotModel> {
    use anyhow::Context as _;
    if path.extension().is_some_and(|e| e == "urdf") {
        newheel_formats::urdf::load_urdf(path)
            .with_context(|| format!("reading {}", path.display()))
    } else {
        Ok(RobotDescription::load_model(path)?)
    }
}

/// The error of pose `p` against goal `g`.
pub fn pose_error(p: Pose2, g: Pose2) -> PoseError {
    PoseError {
        position_m: (p.x - g.x).hypot(p.y - g.y),
        heading_rad: wrap_angle(p.theta - g.theta).abs(),
    }
}

/// Per-module force statistics over a phase: the peak, and the mean while
/// the robot moves, of each functional (attached, driving) module.
#[derive(Debug, Clone)]
pub struct ForceStats {
    peak: Vec<f64>,
    sum: Vec<f64>,
    planned: Vec<f64>,
    longitudinal: Vec<f64>,
    n: Vec<u64>,
}

impl ForceStats {
    /// Statistics for a robot with `n` modules.
    pub fn new(n: usize) -> Self {
        ForceStats {
            peak: vec![0.0; n],
            sum: vec![0.0; n],
            planned: vec![0.0; n],
            longitudinal: vec![0.0; n],
            n: vec![0; n],
        }
    }

    /// Records one sample of `robot`'s contact forces (a module plugged
    /// in since gets its slots).
    pub fn record(&mut self, robot: &Robot) {
        let n = robot.modules.len().max(self.n.len());
        for v in [
            &mut self.peak,
            &mut self.sum,
            &mut self.planned,
            &mut self.longitudinal,
        ] {
            v.resize(n, 0.0);
        }
        self.n.resize(n, 0);
        let moving = robot.velocity.norm() > 1e-3 || robot.omega.abs() > 1e-3;
        for (k, m) in robot.modules.iter().enumerate() {
            if m.attached && m.drives() {
                let f = m.force.norm();
                self.peak[k] = self.peak[k].max(f);
                if moving {
                    self.sum[k] += f;
                    self.planned[k] += m.cmd.drive_force;
                    self.longitudinal[k] += m.drive_force;
                    self.n[k] += 1;
                }
            }
        }
    }

    /// The statistics of every module that was functional at some point.
    pub fn wheels(&self, robot: &Robot) -> Vec<WheelForces> {
        robot
            .modules
            .iter()
            .enumerate()
            .filter(|(k, m)| {
                self.peak.get(*k).is_some_and(|p| *p > 0.0) || (m.attached && m.drives())
            })
            .map(|(k, m)| {
                let samples = self.n.get(k).copied().unwrap_or(0);
                let mean = |v: &[f64]| {
                    if samples > 0 {
                        v[k] / samples as f64
                    } else {
                        0.0
                    }
                };
                WheelForces {
                    id: m.id.to_string(),
                    peak_force_n: self.peak.get(k).copied().unwrap_or(0.0),
                    mean_force_n: mean(&self.sum),
                    planned_force_n: mean(&self.planned),
                    longitudinal_force_n: mean(&self.longitudinal),
                }
            })
            .collect()
    }
}

/// A sample of `robot`'s ground truth at time `t`, with the body's
/// odometry pose and mode.
pub fn sample_of(t: f64, robot: &Robot, odom: Pose2, mode: MotionMode) -> Sample {
    Sample {
        t,
        pose: robot.pose,
        odom,
        mode,
        wheel_headings: robot
            .modules
            .iter()
            .map(|m| {
                if m.attached {
                    wrap_angle(m.mount.yaw + m.steer)
                } else {
                    f64::NAN
                }
            })
            .collect(),
        wheel_forces: robot.modules.iter().map(|m| m.force.norm()).collect(),
    }
}

/// Combines per-phase results into a run result.
pub fn combine(
    scenario: &str,
    ids: &[String],
    results: Vec<PhaseResult>,
) -> Result<RunResult, RunError> {
    let last = results.last().cloned();
    let total = |f: &dyn Fn(&PhaseResult) -> f64| results.iter().map(f).sum::<f64>();
    let mut modes: Vec<MotionMode> = Vec::new();
    for m in results.iter().flat_map(|p| p.modes.iter()) {
        if modes.last() != Some(m) {
            modes.push(*m);
        }
    }
    let mut wheels: Vec<WheelForces> = Vec::new();
    for id in ids {
        let of: Vec<&WheelForces> = results
            .iter()
            .flat_map(|p| p.wheels.iter())
            .filter(|w| &w.id == id)
            .collect();
        if !of.is_empty() {
            let mean = |f: &dyn Fn(&WheelForces) -> f64| {
                of.iter().map(|w| f(w)).sum::<f64>() / of.len() as f64
            };
            wheels.push(WheelForces {
                id: id.clone(),
                peak_force_n: of.iter().map(|w| w.peak_force_n).fold(0.0, f64::max),
                mean_force_n: mean(&|w| w.mean_force_n),
                planned_force_n: mean(&|w| w.planned_force_n),
                longitudinal_force_n: mean(&|w| w.longitudinal_force_n),
            });
        }
    }
    let last = last.ok_or_else(|| RunError::Refused {
        scenario: scenario.to_owned(),
        phase: String::new(),
        reason: "no phases".to_owned(),
    })?;
    let mut eject: Vec<String> = Vec::new();
    for w in results.iter().flat_map(|p| p.eject_recommended.iter()) {
        if !eject.contains(w) {
            eject.push(w.clone());
        }
    }
    let mut ejected: Vec<String> = Vec::new();
    for w in results.iter().flat_map(|p| p.ejected.iter()) {
        if !ejected.contains(w) {
            ejected.push(w.clone());
        }
    }
    let result = RunResult {
        eject_recommended: eject,
        ejected,
        detections: results
            .iter()
            .flat_map(|p| p.detections.iter().cloned())
            .collect(),
        scenario: scenario.to_owned(),
        tipped: results.iter().any(|p| p.tipped),
        timeline: results
            .iter()
            .flat_map(|p| p.timeline.iter().cloned())
            .collect(),
        reached: results.iter().all(|p| p.reached),
        time_s: total(&|p| p.time_s),
        final_pose: last.final_pose,
        pose_error: last.pose_error,
        path_length_m: total(&|p| p.path_length_m),
        modes,
        wheels,
        energy_j: total(&|p| p.energy_j),
        phases: (results.len() > 1).then_some(results),
    };
    Ok(result)
}
