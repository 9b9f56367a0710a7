//! Running a scenario in fast lockstep mode and measuring it: reached,
//! time to goal, final pose error (ground truth), path length, modes,
//! per-functional-wheel peak and mean force, and drive energy.

use newheel_body_agent::BodyConfig;
use newheel_core::geom::wrap_angle;
use newheel_core::model::RobotModel;
use newheel_formats::description::RobotDescription;
use newheel_formats::record::{Event, RecordError, Recorder};
use newheel_schemas::{
    Command, CommandReply, DetectedBy, Detector, FailureKind, GotoCommand, MotionMode, Pose2,
    WheelCommand, WheelId,
};
use serde::Serialize;
use std::io::{Seek, Write};

use crate::fast::FastSim;
use crate::physics::{HwFault, Robot};
use crate::scenario::{Phase, Scenario};
use crate::trace::{PhaseMark, Sample, Trace};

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
}

/// A whole run.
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
    n: Vec<u64>,
}

impl ForceStats {
    /// Statistics for a robot with `n` modules.
    pub fn new(n: usize) -> Self {
        ForceStats {
            peak: vec![0.0; n],
            sum: vec![0.0; n],
            n: vec![0; n],
        }
    }

    /// Records one sample of `robot`'s contact forces.
    pub fn record(&mut self, robot: &Robot) {
        let moving = robot.velocity.norm() > 1e-3 || robot.omega.abs() > 1e-3;
        for (k, m) in robot.modules.iter().enumerate() {
            if m.attached && m.drives() {
                let f = m.force.norm();
                self.peak[k] = self.peak[k].max(f);
                if moving {
                    self.sum[k] += f;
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
            .filter(|(k, m)| self.peak[*k] > 0.0 || (m.attached && m.drives()))
            .map(|(k, m)| WheelForces {
                id: m.id.to_string(),
                peak_force_n: self.peak[k],
                mean_force_n: if self.n[k] > 0 {
                    self.sum[k] / self.n[k] as f64
                } else {
                    0.0
                },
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

/// Status period of the recording in fast mode, s (the body agent's 10 Hz).
pub const RECORD_STATUS_PERIOD: f64 = 0.1;
/// Ground-truth period of the recording in fast mode, s (the simulator's
/// 20 Hz).
pub const RECORD_TRUTH_PERIOD: f64 = 0.05;

/// Called after every physics step with the world and the robot's index.
type StepHook<'a> = dyn FnMut(&mut FastSim, usize) -> Result<(), RecordError> + 'a;

/// Runs `scenario` in fast mode. `progress` is called with (phase, sim
/// time) about once per simulated second.
pub fn run_fast(
    scenario: &Scenario,
    progress: &mut dyn FnMut(&str, f64),
) -> Result<(RunResult, Trace), RunError> {
    run_fast_with(scenario, progress, &mut |_, _| Ok(()), false)
}

/// [`run_fast`], recording into `recorder` as the distributed agents would
/// publish: every setpoint and wheel state, the status at 10 Hz and the
/// ground truth at 20 Hz, stamped with simulation time (ns from 0).
pub fn run_fast_recorded<W: Write + Seek>(
    scenario: &Scenario,
    progress: &mut dyn FnMut(&str, f64),
    recorder: &mut Recorder<W>,
) -> Result<(RunResult, Trace), RunError> {
    let (mut next_status, mut next_truth) = (0.0, 0.0);
    let mut hook = |sim: &mut FastSim, r: usize| -> Result<(), RecordError> {
        let t_ns = (sim.t * 1e9).round() as u64;
        for (_, e) in sim.taps.as_mut().map(std::mem::take).unwrap_or_default() {
            recorder.write(t_ns, &e)?;
        }
        if sim.t + 1e-9 >= next_truth {
            next_truth = sim.t + RECORD_TRUTH_PERIOD;
            recorder.write(t_ns, &Event::Truth(sim.robots[r].physics.pose))?;
        }
        if sim.t + 1e-9 >= next_status {
            next_status = sim.t + RECORD_STATUS_PERIOD;
            let st = sim.robots[r].cores.body.status(sim.t);
            recorder.write(t_ns, &Event::Status(st))?;
        }
        Ok(())
    };
    run_fast_with(scenario, progress, &mut hook, true)
}

fn run_fast_with(
    scenario: &Scenario,
    progress: &mut dyn FnMut(&str, f64),
    hook: &mut StepHook<'_>,
    tap: bool,
) -> Result<(RunResult, Trace), RunError> {
    let model = load_robot(&scenario.robot).map_err(|e| RunError::Urdf {
        scenario: scenario.name.clone(),
        reason: format!("{e:#}"),
    })?;
    let ids: Vec<String> = model.wheels().iter().map(|w| w.id.to_string()).collect();
    for p in &scenario.phases {
        for w in p
            .failures
            .iter()
            .map(|f| &f.wheel)
            .chain(p.ejections.iter().map(|e| &e.wheel))
            .chain(&p.repairs)
        {
            if !ids.contains(w) {
                return Err(RunError::UnknownWheel {
                    scenario: scenario.name.clone(),
                    wheel: w.clone(),
                });
            }
        }
    }
    let start = scenario.start_pose();
    let mut sim = FastSim::new(scenario.terrain.clone(), 1e-3);
    if !scenario.detectors.wheel() {
        sim.wheel_detectors = None;
    }
    if tap {
        sim.taps = Some(Vec::new());
    }
    if let Some(noise) = scenario.noise {
        sim.set_noise(noise, scenario.seed);
    }
    let mut body = BodyConfig::new(model.id().clone());
    body.terrain = scenario.terrain.at(start.x, start.y);
    body.auto_eject = scenario.auto_eject;
    if !scenario.detectors.body() {
        body.detection = None;
    }
    let r = sim.add_robot(&model, start, body);
    sim.run_for(0.2); // discovery settles
    let mut trace = Trace::for_model(&scenario.name, &model);
    let mut results = Vec::new();
    for phase in &scenario.phases {
        results.push(run_phase(
            &mut sim, r, scenario, phase, &mut trace, progress, hook,
        )?);
    }
    let result = combine(&scenario.name, &ids, results)?;
    Ok((result, trace))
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
            wheels.push(WheelForces {
                id: id.clone(),
                peak_force_n: of.iter().map(|w| w.peak_force_n).fold(0.0, f64::max),
                mean_force_n: of.iter().map(|w| w.mean_force_n).sum::<f64>() / of.len() as f64,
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

fn run_phase(
    sim: &mut FastSim,
    r: usize,
    scenario: &Scenario,
    phase: &Phase,
    trace: &mut Trace,
    progress: &mut dyn FnMut(&str, f64),
    hook: &mut StepHook<'_>,
) -> Result<PhaseResult, RunError> {
    for w in &phase.repairs {
        if let Ok(w) = WheelId::new(w.clone()) {
            sim.repair(r, &w);
        }
    }
    if phase.reset {
        sim.reset(r, scenario.start_pose());
    }
    if phase.reset || !phase.repairs.is_empty() {
        sim.run_for(0.1);
    }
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
    let mut forces = ForceStats::new(sim.robots[r].physics.modules.len());
    let ejected_before: Vec<String> = sim.robots[r]
        .physics
        .modules
        .iter()
        .filter(|m| !m.attached)
        .map(|m| m.id.to_string())
        .collect();
    let energy0: f64 = sim.robots[r].physics.modules.iter().map(|m| m.energy).sum();
    let t0 = sim.t;
    let mut failures: Vec<_> = phase.failures.iter().collect();
    let mut ejections: Vec<_> = phase.ejections.iter().collect();
    let mut goal_sent = false;
    let mut modes: Vec<MotionMode> = Vec::new();
    let mut path = 0.0;
    let mut last_pose = sim.robots[r].physics.pose;
    let mut next_sample = sim.t;
    let mut next_progress = sim.t + 1.0;
    let mut reached_at: Option<f64> = None;
    let mut eject: Vec<String> = Vec::new();
    loop {
        let tp = sim.t - t0;
        // Timed events (checked only while some are pending).
        if !failures.is_empty() || !ejections.is_empty() {
            let due: Vec<_> = failures
                .iter()
                .filter(|f| f.at <= tp)
                .map(|f| (*f).clone())
                .collect();
            failures.retain(|f| f.at > tp);
            for f in due {
                let fault = HwFault {
                    steer: matches!(f.kind, FailureKind::Steer | FailureKind::Both),
                    drive: matches!(f.kind, FailureKind::Drive | FailureKind::Both),
                    silent: f.silent,
                };
                if let Ok(w) = WheelId::new(f.wheel.clone()) {
                    sim.fail(r, &w, fault);
                }
            }
            let due: Vec<_> = ejections
                .iter()
                .filter(|e| e.at <= tp)
                .map(|e| e.wheel.clone())
                .collect();
            ejections.retain(|e| e.at > tp);
            for w in due {
                if let Ok(wheel) = WheelId::new(w) {
                    let _ = sim.command(r, Command::Eject(WheelCommand { wheel }));
                }
            }
        }
        // The goal goes out once the events at t = 0 have been seen by the
        // body (one control period later), as an operator would send it.
        if !goal_sent && tp >= 0.1 {
            let reply = sim.command(
                r,
                Command::Goto(GotoCommand {
                    x: goal.x,
                    y: goal.y,
                    theta: goal.theta,
                }),
            );
            if let CommandReply::Error { reason, .. } = reply {
                return Err(RunError::Refused {
                    scenario: scenario.name.clone(),
                    phase: phase.name.clone(),
                    reason,
                });
            }
            goal_sent = true;
        }
        sim.step();
        hook(sim, r).map_err(|source| RunError::Record {
            scenario: scenario.name.clone(),
            source,
        })?;
        let sr = &sim.robots[r];
        let pose = sr.physics.pose;
        path += (pose.x - last_pose.x).hypot(pose.y - last_pose.y);
        last_pose = pose;
        let mode = sr.cores.body.status_mode();
        if modes.last() != Some(&mode) {
            modes.push(mode);
            if let Some(sol) = sr.cores.body.solution() {
                for (w, _) in &sol.eject {
                    if !eject.contains(&w.to_string()) {
                        eject.push(w.to_string());
                    }
                }
            }
        }
        if sim.t >= next_sample {
            next_sample += SAMPLE_PERIOD;
            forces.record(&sr.physics);
            trace
                .samples
                .push(sample_of(sim.t, &sr.physics, sr.cores.body.pose(), mode));
        }
        if sim.t >= next_progress {
            next_progress += 1.0;
            progress(&phase.name, sim.t - t0);
        }
        let st_reached = goal_sent && sr.cores.body.goal_reached();
        if st_reached && reached_at.is_none() {
            reached_at = Some(sim.t - t0);
        }
        if st_reached || sim.t - t0 >= phase.timeout {
            break;
        }
    }
    let sr = &sim.robots[r];
    let final_pose = sr.physics.pose;
    let err = pose_error(final_pose, goal);
    let detections = sr
        .cores
        .body
        .detections()
        .filter(|d| d.t >= t0)
        .map(|d| {
            let t_s = d.t - t0;
            let latency_s = phase
                .failures
                .iter()
                .filter(|f| f.wheel == d.wheel.as_str() && f.at <= t_s + 1e-9)
                .map(|f| t_s - f.at)
                .reduce(f64::min);
            DetectionResult {
                wheel: d.wheel.to_string(),
                kind: d.kind,
                t_s,
                by: d.by,
                detector: d.evidence.detector,
                value: d.evidence.value,
                threshold: d.evidence.threshold,
                action: d.action.to_string(),
                latency_s,
            }
        })
        .collect();
    let ejected = sr
        .physics
        .modules
        .iter()
        .filter(|m| !m.attached && !ejected_before.contains(&m.id.to_string()))
        .map(|m| m.id.to_string())
        .collect();
    let energy1: f64 = sr.physics.modules.iter().map(|m| m.energy).sum();
    let wheels = forces.wheels(&sr.physics);
    Ok(PhaseResult {
        name: phase.name.clone(),
        reached: reached_at.is_some()
            && err.position_m <= REACH_POSITION_M
            && err.heading_rad <= REACH_HEADING_RAD,
        time_s: reached_at.unwrap_or(sim.t - t0),
        final_pose,
        pose_error: err,
        path_length_m: path,
        modes,
        wheels,
        energy_j: energy1 - energy0,
        eject_recommended: eject,
        ejected,
        detections,
    })
}
