//! The body's side of gyro fusion: each wheel's gyro yaw rate for the
//! odometry filter, and the detection logged when the consensus outvotes
//! one (the filter itself is `newheel_core::estimate`).

use crate::core::BodyCore;
use crate::event::BodyAction;

impl BodyCore {
    /// Each model wheel's latest gyro yaw rate, rad/s (`None` offline or
    /// without a gyro).
    pub(crate) fn gyros(&self) -> Vec<Option<f64>> {
        let roster = self.discovery.roster();
        self.model()
            .map(|m| m.wheels())
            .unwrap_or_default()
            .iter()
            .map(|w| match roster.get(&w.id) {
                Some(e) if e.online => e.state.and_then(|s| s.yaw_rate),
                _ => None,
            })
            .collect()
    }

    /// Logs a gyro the consensus outvoted: a body-side detection with its
    /// evidence; the odometry goes on without it.
    pub(crate) fn log_outvote(
        &mut self,
        now: f64,
        o: newheel_core::estimate::Outvote,
        out: &mut Vec<BodyAction>,
    ) {
        let Some(wheel) = self
            .model()
            .and_then(|m| m.wheels().get(o.index))
            .map(|w| w.id.clone())
        else {
            return;
        };
        let mode = self.reconfig.mode();
        let evidence = newheel_schemas::Evidence {
            detector: newheel_schemas::Detector::GyroConsensus,
            value: o.deviation,
            threshold: o.threshold,
            persisted_s: o.persisted_s,
        };
        let message = format!(
            "{wheel} gyro outvoted: {:.3} rad/s from the others' median past {:.3} for {:.0} ms; odometry goes on without it",
            o.deviation,
            o.threshold,
            o.persisted_s * 1e3
        );
        out.push(BodyAction::Warn(message.clone()));
        self.faults.log_with(
            now,
            Some(wheel),
            None,
            message,
            Some(newheel_schemas::FaultDetection {
                by: newheel_schemas::DetectedBy::Body,
                evidence,
                action: newheel_schemas::Adaptation {
                    mode_before: mode,
                    mode_after: mode,
                    drag_strategy: false,
                    eject_recommended: false,
                    ejected: false,
                },
            }),
        );
    }
}
