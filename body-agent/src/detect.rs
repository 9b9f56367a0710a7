//! The body's own failure detectors, run each tick on what the wheels
//! measure against what the body commanded ([`newheel_core::detect`]): a
//! wheel whose rolling disagrees with the others' rigid-body fit (drive),
//! a wheel that does not follow its heading (steering), and a wheel that
//! reports nothing while the others move (a silently dead module).
//!
//! This module only watches; the body reconfigures on what it finds,
//! exactly as for a wheel's own detections or an operator's declaration.

use newheel_core::detect::{BodyDetection, BodyDetectorConfig, BodyDetectors, Observation};
use newheel_core::tick::ControlCore;
use newheel_schemas::{Evidence, FailureKind, WheelId};

use crate::roster::Roster;

/// One finding of the body's detectors.
#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    /// The wheel.
    pub wheel: WheelId,
    /// What it is found to have failed.
    pub kind: FailureKind,
    /// Why.
    pub evidence: Evidence,
}

/// The detectors of the configuration in use.
#[derive(Debug, Clone)]
pub struct BodyDetect {
    cfg: Option<BodyDetectorConfig>,
    detectors: Option<BodyDetectors>,
    observations: Vec<Observation>,
    fired: Vec<BodyDetection>,
}

impl BodyDetect {
    /// Detectors tuned by `cfg`; `None` turns them off.
    pub fn new(cfg: Option<BodyDetectorConfig>) -> Self {
        BodyDetect {
            cfg,
            detectors: None,
            observations: Vec::new(),
            fired: Vec::new(),
        }
    }

    /// New detectors for a model of `n` wheels (their state is per index).
    pub fn reset(&mut self, n: usize) {
        self.detectors = self.cfg.map(|c| BodyDetectors::new(c, n));
    }

    /// Fills this tick's observations before the control tick: the targets
    /// are those of the last tick, which the wheels are tracking.
    pub fn observe(&mut self, control: Option<&ControlCore>, roster: &Roster) {
        self.observations.clear();
        let (Some(_), Some(control)) = (&self.detectors, control) else {
            return;
        };
        for (i, w) in control.model().wheels().iter().enumerate() {
            let (target, target_speed, _) = control.last_outputs(i);
            let state = roster.get(&w.id).filter(|e| e.online).and_then(|e| e.state);
            self.observations.push(Observation {
                x: w.mount.x,
                y: w.mount.y,
                heading: state.map_or(f64::NAN, |s| s.heading),
                speed: state.map_or(f64::NAN, |s| s.speed),
                heading_rate: state.map_or(f64::NAN, |s| s.heading_rate),
                target_heading: target,
                target_speed,
                valid: state.is_some_and(|s| !s.holding),
                can_drive: w.can_drive(),
                can_steer: w.can_steer(),
            });
        }
    }

    /// Runs the detectors on the observations at `now`.
    pub fn run(&mut self, now: f64, control: Option<&ControlCore>) -> Vec<Finding> {
        let (Some(detectors), Some(control)) = (self.detectors.as_mut(), control) else {
            return Vec::new();
        };
        self.fired.clear();
        detectors.step(now, &self.observations, &mut self.fired);
        let wheels = control.model().wheels();
        self.fired
            .iter()
            .filter_map(|d| {
                wheels.get(d.index).map(|w| Finding {
                    wheel: w.id.clone(),
                    kind: d.kind,
                    evidence: d.evidence,
                })
            })
            .collect()
    }
}
