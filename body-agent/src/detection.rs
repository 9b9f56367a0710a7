//! Automatic failure detection and adaptation in the body.
//!
//! Two sources feed the same decision tree:
//! - **the wheel's own detectors**: its flags arrive with its state (the
//!   body reconfigures at once) and the evidence with its info, fetched
//!   right after;
//! - **the body's detectors** ([`newheel_core::detect`]) run every tick on
//!   what the wheels measure against what the body commanded, and flag a
//!   wheel that reports nothing (a silently dead module).
//!
//! Either way the body reconfigures (mode change, drag strategy) and, with
//! `auto_eject`, ejects a wheel the strategy calls a liability (more drag
//! than the others can carry, or no feasible motion with it). Each
//! detection is logged in the status `faults` with who found it, the
//! evidence and what was done, and kept in [`BodyCore::detections`].

use newheel_core::detect::{BodyDetectors, Observation};
use newheel_core::geom::wrap_angle;
use newheel_schemas::{
    Adaptation, DetectedBy, Detection, Evidence, FailureKind, FaultDetection, WheelId,
};

use crate::core::{BodyAction, BodyCore};

/// How many detections [`BodyCore::detections`] keeps.
pub const DETECTION_LOG_LEN: usize = 64;

/// One detection as the body logged it.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectionRecord {
    /// Body time when the body learned of it, s.
    pub t: f64,
    /// The wheel.
    pub wheel: WheelId,
    /// What failed.
    pub kind: FailureKind,
    /// Who detected it.
    pub by: DetectedBy,
    /// Why.
    pub evidence: Evidence,
    /// What was done.
    pub action: Adaptation,
}

impl BodyCore {
    /// Every detection logged, oldest first.
    pub fn detections(&self) -> impl Iterator<Item = &DetectionRecord> {
        self.detections.iter()
    }

    /// New detectors for the model in use (their state is per index).
    pub(crate) fn reset_detectors(&mut self) {
        let n = self.model().map_or(0, |m| m.len());
        self.detectors = self.cfg.detection.map(|c| BodyDetectors::new(c, n));
    }

    /// Fills the observations for this tick, before the control tick: the
    /// targets are those of the last tick, which the wheels are tracking.
    pub(crate) fn observe(&mut self) {
        let mut obs = std::mem::take(&mut self.observations);
        obs.clear();
        if self.detectors.is_some()
            && let Some(control) = self.control.as_ref()
        {
            for (i, w) in control.model().wheels().iter().enumerate() {
                let (target, target_speed, _) = control.last_outputs(i);
                let e = self.roster.get(&w.id);
                let state = e.filter(|e| e.online).and_then(|e| e.state);
                obs.push(Observation {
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
        self.observations = obs;
    }

    /// Runs the body's detectors on this tick's observations and adapts to
    /// what they find.
    pub(crate) fn run_detectors(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        let Some(detectors) = self.detectors.as_mut() else {
            return;
        };
        self.fired.clear();
        detectors.step(now, &self.observations, &mut self.fired);
        if self.fired.is_empty() {
            return;
        }
        let Some(model) = self.model() else { return };
        let fired: Vec<(WheelId, FailureKind, Evidence)> = self
            .fired
            .iter()
            .filter_map(|d| {
                model
                    .wheels()
                    .get(d.index)
                    .map(|w| (w.id.clone(), d.kind, d.evidence))
            })
            .collect();
        for (wheel, kind, evidence) in fired {
            let Some(e) = self.roster.get_mut(&wheel) else {
                continue;
            };
            let angle = e
                .state
                .map_or(0.0, |s| wrap_angle(s.heading - e.info.mount.yaw));
            let before = e.failures();
            let keep = if e.detected.steer_failed {
                e.detected.steer_angle
            } else {
                angle
            };
            kind.apply(&mut e.detected, keep);
            if e.failures() == before {
                continue;
            }
            let action = self.adapt(
                &wheel,
                out,
                &format!("{wheel} {} failure detected", kind.as_str()),
            );
            self.log_detection(wheel, kind, DetectedBy::Body, evidence, action, out);
        }
    }

    /// Reconfigures for a wheel's new flags and says what changed.
    pub(crate) fn adapt(
        &mut self,
        wheel: &WheelId,
        out: &mut Vec<BodyAction>,
        reason: &str,
    ) -> Adaptation {
        let mode_before = self.mode;
        self.reconfigure(out, reason);
        self.adaptation(wheel, mode_before)
    }

    /// What the configuration in use does about `wheel`, against the mode
    /// before.
    pub(crate) fn adaptation(
        &self,
        wheel: &WheelId,
        mode_before: newheel_schemas::MotionMode,
    ) -> Adaptation {
        let sol = self.solution();
        Adaptation {
            mode_before,
            mode_after: self.mode,
            drag_strategy: sol.is_some_and(|s| s.drag.is_some()),
            eject_recommended: sol.is_some_and(|s| s.eject.iter().any(|(w, _)| w == wheel)),
            ejected: self.roster.get(wheel).is_some_and(|e| e.ejected),
        }
    }

    /// Logs a wheel's own detections that are not logged yet (they arrive
    /// with its info, after its flags have already reconfigured the body).
    pub(crate) fn log_wheel_detections(
        &mut self,
        wheel: &WheelId,
        detections: &[Detection],
        out: &mut Vec<BodyAction>,
    ) {
        for d in detections {
            let Some(e) = self.roster.get_mut(wheel) else {
                return;
            };
            let key = (d.evidence.detector, d.kind);
            if e.logged.contains(&key) {
                continue;
            }
            e.logged.push(key);
            let action = match e.adaptation {
                Some(a) => a,
                None => self.adaptation(wheel, self.mode),
            };
            self.log_detection(
                wheel.clone(),
                d.kind,
                DetectedBy::Wheel,
                d.evidence,
                action,
                out,
            );
        }
    }

    fn log_detection(
        &mut self,
        wheel: WheelId,
        kind: FailureKind,
        by: DetectedBy,
        evidence: Evidence,
        action: Adaptation,
        out: &mut Vec<BodyAction>,
    ) {
        let message = format!(
            "{wheel} {} failure detected by the {} ({} {:.3} {} past {:.3} for {:.0} ms): {action}",
            kind.as_str(),
            by.as_str(),
            evidence.detector.as_str(),
            evidence.value,
            evidence.detector.unit(),
            evidence.threshold,
            evidence.persisted_s * 1e3,
        );
        out.push(BodyAction::Warn(message.clone()));
        self.log_fault_with(
            Some(wheel.clone()),
            Some(kind),
            message,
            Some(FaultDetection {
                by,
                evidence,
                action,
            }),
        );
        if self.detections.len() == DETECTION_LOG_LEN {
            self.detections.pop_front();
        }
        self.detections.push_back(DetectionRecord {
            t: self.now,
            wheel,
            kind,
            by,
            evidence,
            action,
        });
    }

    /// With `auto_eject`, ejects the wheels the strategy in use recommends
    /// ejecting (never the last one). Returns whether it ejected any.
    pub(crate) fn auto_eject(&mut self, out: &mut Vec<BodyAction>) -> bool {
        if !self.cfg.auto_eject {
            return false;
        }
        let Some(sol) = self.solution() else {
            return false;
        };
        let advice: Vec<(WheelId, String)> = sol
            .eject
            .iter()
            .map(|(w, why)| (w.clone(), why.to_string()))
            .collect();
        let mut any = false;
        for (wheel, why) in advice {
            let remaining = self
                .roster
                .entries()
                .filter(|e| !e.ejected && e.info.id != wheel)
                .count();
            let Some(e) = self.roster.get_mut(&wheel) else {
                continue;
            };
            if e.ejected || remaining == 0 {
                continue;
            }
            e.ejected = true;
            any = true;
            out.push(BodyAction::Warn(format!("{wheel}: auto-ejected: {why}")));
            self.log_fault_with(
                Some(wheel.clone()),
                None,
                format!("{wheel} auto-ejected: {why}"),
                None,
            );
            out.push(BodyAction::Release { wheel });
        }
        any
    }
}
