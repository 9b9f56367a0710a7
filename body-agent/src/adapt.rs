//! Adapting to failures: whatever found them (the body's detectors, a
//! wheel's own, an operator), the body reconfigures through the same
//! decision tree, logs what it did with the evidence, and with
//! `auto_eject` ejects a wheel the strategy calls a liability.

use newheel_schemas::{Adaptation, DetectedBy, Detection, FailureKind, MotionMode, WheelId};

use crate::core::BodyCore;
use crate::event::BodyAction;
use crate::faults::DetectionRecord;

/// How far the body turns a wheel's steering off its target to check it,
/// rad, once the wheel's drive has been found dead: a dead module draws
/// no current and reports nothing, and under a steered drag it is asked
/// to steer only as fast as the body turns, which can be too little to
/// tell a stuck steering from a working one for seconds (square4 on sand:
/// 0.52 s). A stuck steering now shows within about 0.3 s (2 windows of
/// the wheel's tracking detector); a working one turns 0.15 rad and back,
/// which raises the drag of a wheel being dragged anyway by a few percent
/// for that time.
pub const STEER_PROBE_RAD: f64 = 0.15;
/// How long the probe lasts, s.
pub const STEER_PROBE_S: f64 = 0.3;

impl BodyCore {
    /// Starts or ends the steering probe for this tick: the probed wheel's
    /// target heading is offset by [`STEER_PROBE_RAD`] in the control core
    /// (so the body's own heading detector judges it against the offset
    /// target), until [`STEER_PROBE_S`] has passed or its steering is
    /// known to have failed.
    pub(crate) fn update_steer_probe(&mut self, now: f64) {
        let probe = self.steer_probe.as_ref().and_then(|(wheel, until)| {
            let model = self.reconfig.model()?;
            let i = model.index_of(wheel)?;
            (now < *until && model.wheels()[i].can_steer()).then_some((i, STEER_PROBE_RAD))
        });
        if probe.is_none() {
            self.steer_probe = None;
        }
        if let Some(c) = self.reconfig.control_mut() {
            c.set_heading_offset(probe);
        }
    }

    /// Reconfigures for a wheel's new flags and records what it did for
    /// the wheel, for the log entry of the detection behind it.
    pub(crate) fn adapt(
        &mut self,
        wheel: &WheelId,
        out: &mut Vec<BodyAction>,
        reason: &str,
    ) -> Adaptation {
        let mode_before = self.reconfig.mode();
        self.reconfigure(out, reason);
        let a = self.adaptation(wheel, mode_before);
        if let Some(e) = self.discovery.roster_mut().get_mut(wheel) {
            e.adaptation = Some(a);
        }
        a
    }

    /// What the configuration in use does about `wheel`, against the mode
    /// before.
    pub(crate) fn adaptation(&self, wheel: &WheelId, mode_before: MotionMode) -> Adaptation {
        let sol = self.solution();
        Adaptation {
            mode_before,
            mode_after: self.reconfig.mode(),
            drag_strategy: sol.is_some_and(|s| s.drag.is_some()),
            eject_recommended: sol.is_some_and(|s| s.eject.iter().any(|(w, _)| w == wheel)),
            ejected: self
                .discovery
                .roster()
                .get(wheel)
                .is_some_and(|e| e.ejected),
        }
    }

    /// Runs the body's detectors and adapts to what they find.
    pub(crate) fn run_detectors(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        for f in self.detect.run(now, self.reconfig.control()) {
            let Some(e) = self.discovery.roster_mut().get_mut(&f.wheel) else {
                continue;
            };
            let angle = e.state.map_or(0.0, |s| {
                newheel_core::geom::wrap_angle(s.heading - e.info.mount.yaw)
            });
            let before = e.failures();
            let keep = if e.detected.steer_failed {
                e.detected.steer_angle
            } else {
                angle
            };
            f.kind.apply(&mut e.detected, keep);
            if e.failures() == before {
                continue;
            }
            let probe = f.kind == FailureKind::Drive && !e.failures().steer_failed;
            let reason = format!("{} {} failure detected", f.wheel, f.kind.as_str());
            let action = self.adapt(&f.wheel, out, &reason);
            if probe {
                self.steer_probe = Some((f.wheel.clone(), now + STEER_PROBE_S));
            }
            let line = self.faults.log_detection(DetectionRecord {
                t: self.now,
                wheel: f.wheel,
                kind: f.kind,
                by: DetectedBy::Body,
                evidence: f.evidence,
                action,
            });
            out.push(BodyAction::Warn(line));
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
            let mode = self.reconfig.mode();
            let Some(e) = self.discovery.roster_mut().get_mut(wheel) else {
                return;
            };
            let key = (d.evidence.detector, d.kind);
            if e.logged.contains(&key) {
                continue;
            }
            e.logged.push(key);
            let logged = e.adaptation;
            let action = logged.unwrap_or_else(|| self.adaptation(wheel, mode));
            let line = self.faults.log_detection(DetectionRecord {
                t: self.now,
                wheel: wheel.clone(),
                kind: d.kind,
                by: DetectedBy::Wheel,
                evidence: d.evidence,
                action,
            });
            out.push(BodyAction::Warn(line));
        }
    }

    /// With `auto_eject`, ejects the wheels the strategy in use recommends
    /// ejecting (never the last one). Returns whether it ejected any.
    pub(crate) fn auto_eject(&mut self, out: &mut Vec<BodyAction>) -> bool {
        if !self.cfg.auto_eject {
            return false;
        }
        let advice: Vec<(WheelId, String)> = self.solution().map_or_else(Vec::new, |s| {
            s.eject
                .iter()
                .map(|(w, why)| (w.clone(), why.to_string()))
                .collect()
        });
        let mut any = false;
        for (wheel, why) in advice {
            let roster = self.discovery.roster_mut();
            let remaining = roster
                .entries()
                .filter(|e| !e.ejected && e.info.id != wheel)
                .count();
            let Some(e) = roster.get_mut(&wheel) else {
                continue;
            };
            if e.ejected || remaining == 0 {
                continue;
            }
            e.ejected = true;
            any = true;
            out.push(BodyAction::Warn(format!("{wheel}: auto-ejected: {why}")));
            self.log_fault(
                Some(wheel.clone()),
                None,
                format!("{wheel} auto-ejected: {why}"),
            );
            out.push(BodyAction::Release { wheel });
        }
        any
    }
}
