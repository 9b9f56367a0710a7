//! What a run records, for the results table, the JSON and the SVG plot:
//! filled by the simulator as it runs, or rebuilt from an MCAP recording
//! (`newheel replay`).

use newheel_schemas::{MotionMode, Pose2};
use serde::Serialize;

use newheel_core::model::RobotModel;

/// One recorded instant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    /// Simulation time, s.
    pub t: f64,
    /// Ground-truth pose of the body origin (world frame).
    pub pose: Pose2,
    /// The body's odometry pose.
    pub odom: Pose2,
    /// The motion mode in effect.
    pub mode: MotionMode,
    /// Each wheel's heading relative to the body, rad (same order as
    /// [`Trace::wheel_ids`]; NaN for a wheel no longer attached).
    pub wheel_headings: Vec<f64>,
    /// Each wheel's horizontal contact force magnitude, N.
    pub wheel_forces: Vec<f64>,
}

/// A phase of a run (single-phase scenarios have one).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PhaseMark {
    /// Phase name.
    pub name: String,
    /// Index of its first sample in [`Trace::samples`].
    pub start: usize,
    /// The phase's goal.
    pub goal: Pose2,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Trace {
    /// Scenario name.
    pub scenario: String,
    /// Wheel ids, in sample order.
    pub wheel_ids: Vec<String>,
    /// Wheel mounts (x, y) in the body frame, m, in the same order.
    pub wheel_mounts: Vec<(f64, f64)>,
    /// Samples, in time order (typically every 50 ms).
    pub samples: Vec<Sample>,
    /// Phases.
    pub phases: Vec<PhaseMark>,
}

impl Trace {
    /// An empty trace of `scenario` for the wheels of `model`.
    pub fn for_model(scenario: &str, model: &RobotModel) -> Self {
        Trace {
            scenario: scenario.to_owned(),
            wheel_ids: model.wheels().iter().map(|w| w.id.to_string()).collect(),
            wheel_mounts: model
                .wheels()
                .iter()
                .map(|w| (w.mount.x, w.mount.y))
                .collect(),
            samples: Vec::new(),
            phases: Vec::new(),
        }
    }
}
