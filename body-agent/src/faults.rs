//! The body's fault log: what happened to the robot and what it did about
//! it (the status's `faults`), every automatic detection, and the counts
//! of what was refused from the network, with their rate-limited log.

use std::collections::VecDeque;

use newheel_core::refusals::RefusalLog;
use newheel_schemas::{
    Adaptation, DetectedBy, Evidence, FailureKind, Fault, FaultDetection, Refusals, WheelId,
};

/// How many fault-log entries the status keeps.
pub const FAULT_LOG_LEN: usize = 32;

/// How many detections [`FaultLog::detections`] keeps.
pub const DETECTION_LOG_LEN: usize = 64;

/// What kind of network input was refused ([`Refusals`] counts each).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefusalKind {
    /// A wheel state.
    State,
    /// A `cmd_vel` twist.
    CmdVel,
    /// A command.
    Command,
    /// A wheel token or announcement.
    Announcement,
}

impl RefusalKind {
    /// Its plural, for log lines.
    pub fn what(self) -> &'static str {
        match self {
            RefusalKind::State => "wheel states",
            RefusalKind::CmdVel => "cmd_vel twists",
            RefusalKind::Command => "commands",
            RefusalKind::Announcement => "wheel announcements",
        }
    }

    /// Its counter in `r`.
    pub fn counter(self, r: &mut Refusals) -> &mut u64 {
        match self {
            RefusalKind::State => &mut r.states,
            RefusalKind::CmdVel => &mut r.cmd_vel,
            RefusalKind::Command => &mut r.commands,
            RefusalKind::Announcement => &mut r.announcements,
        }
    }
}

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

/// The log.
#[derive(Debug, Clone, Default)]
pub struct FaultLog {
    /// Recent faults, oldest first, at most [`FAULT_LOG_LEN`].
    faults: VecDeque<Fault>,
    /// Recent detections, oldest first, at most [`DETECTION_LOG_LEN`].
    detections: VecDeque<DetectionRecord>,
    /// What was refused from the network, by kind.
    refused: Refusals,
    /// Rate-limits the log lines of refusals.
    refusal_log: RefusalLog,
}

impl FaultLog {
    /// Logs a fault at body time `t`.
    pub fn log(
        &mut self,
        t: f64,
        wheel: Option<WheelId>,
        kind: Option<FailureKind>,
        message: String,
    ) {
        self.log_with(t, wheel, kind, message, None);
    }

    /// Logs a fault with the detection behind it.
    pub fn log_with(
        &mut self,
        t: f64,
        wheel: Option<WheelId>,
        kind: Option<FailureKind>,
        message: String,
        detection: Option<FaultDetection>,
    ) {
        if self.faults.len() == FAULT_LOG_LEN {
            self.faults.pop_front();
        }
        self.faults.push_back(Fault {
            t,
            wheel,
            kind,
            message,
            detection,
        });
    }

    /// Logs a detection (as a fault too) and returns the line to warn with.
    pub fn log_detection(&mut self, record: DetectionRecord) -> String {
        let e = record.evidence;
        let message = format!(
            "{} {} failure detected by the {} ({} {:.3} {} past {:.3} for {:.0} ms): {}",
            record.wheel,
            record.kind.as_str(),
            record.by.as_str(),
            e.detector.as_str(),
            e.value,
            e.detector.unit(),
            e.threshold,
            e.persisted_s * 1e3,
            record.action,
        );
        self.log_with(
            record.t,
            Some(record.wheel.clone()),
            Some(record.kind),
            message.clone(),
            Some(FaultDetection {
                by: record.by,
                evidence: e,
                action: record.action,
            }),
        );
        if self.detections.len() == DETECTION_LOG_LEN {
            self.detections.pop_front();
        }
        self.detections.push_back(record);
        message
    }

    /// Counts a refusal at `t`; the line to warn with, when one is due.
    pub fn refuse(
        &mut self,
        t: f64,
        kind: RefusalKind,
        why: impl std::fmt::Display,
    ) -> Option<String> {
        self.count(kind);
        self.refusal_log.note(t, kind.what(), why)
    }

    /// Counts a refusal that is not logged (a refused duplicate's states).
    pub fn count(&mut self, kind: RefusalKind) {
        let c = kind.counter(&mut self.refused);
        *c = c.saturating_add(1);
    }

    /// The refusal summaries due at `t` (a flood that stopped).
    pub fn flush(&mut self, t: f64) -> Vec<String> {
        self.refusal_log.flush(t)
    }

    /// Recent faults, oldest first.
    pub fn faults(&self) -> impl Iterator<Item = &Fault> {
        self.faults.iter()
    }

    /// Every detection kept, oldest first.
    pub fn detections(&self) -> impl Iterator<Item = &DetectionRecord> {
        self.detections.iter()
    }

    /// What was refused so far.
    pub fn refused(&self) -> Refusals {
        self.refused
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_log_is_bounded_and_refusals_are_counted_by_kind() {
        let mut log = FaultLog::default();
        for k in 0..FAULT_LOG_LEN + 5 {
            log.log(k as f64, None, None, format!("f{k}"));
        }
        assert_eq!(log.faults().count(), FAULT_LOG_LEN);
        assert_eq!(log.faults().next().map(|f| f.message.as_str()), Some("f5"));
        assert!(log.refuse(0.0, RefusalKind::CmdVel, "nan").is_some());
        assert!(log.refuse(0.1, RefusalKind::CmdVel, "nan").is_none());
        log.count(RefusalKind::State);
        assert_eq!(log.refused().cmd_vel, 2);
        assert_eq!(log.refused().states, 1);
        assert_eq!(log.flush(2.0).len(), 1);
    }
}
