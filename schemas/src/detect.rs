//! Automatic failure detection: what a detector saw, who saw it, and what
//! the robot did about it. A wheel lists its own detections in its
//! [`crate::WheelInfo`]; the body logs every detection (its own and its
//! wheels') in the status `faults` with a [`FaultDetection`].

use serde::{Deserialize, Serialize};

use crate::command::MotionMode;
use crate::wheel::FailureKind;

/// Which detector fired. Each compares a signal against a threshold and
/// fires only when it has stayed past it for a persistence time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detector {
    /// Wheel side: the steering angle does not follow the steering-rate
    /// command. Value: the ratio of measured to commanded angle change.
    SteerTracking,
    /// Wheel side: the drive is commanded but the rim does not turn while
    /// the motor draws high current. Value: the current, A.
    DriveStall,
    /// Wheel side: the rim turns faster than commanded, or the wrong way.
    /// Value: the speed error, m/s.
    DriveRunaway,
    /// Wheel side: the sensor readings stopped changing or are not finite.
    /// Value: the age of the newest fresh reading, s.
    SensorDropout,
    /// Body side: the wheel's measured rolling disagrees with the
    /// rigid-body motion fitted to the other wheels. Value: the
    /// along-the-wheel residual as a fraction of the expected speed.
    FkResidual,
    /// Body side: the wheel's measured heading stays away from its target
    /// and does not move towards it. Value: the heading error, rad.
    HeadingTracking,
    /// Body side: a module's gyro disagrees with the consensus of the
    /// others (it is outvoted and left out of the odometry). Value: its
    /// smoothed deviation from the median, rad/s.
    GyroConsensus,
}

impl Detector {
    /// The snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Detector::SteerTracking => "steer_tracking",
            Detector::DriveStall => "drive_stall",
            Detector::DriveRunaway => "drive_runaway",
            Detector::SensorDropout => "sensor_dropout",
            Detector::FkResidual => "fk_residual",
            Detector::HeadingTracking => "heading_tracking",
            Detector::GyroConsensus => "gyro_consensus",
        }
    }

    /// The unit of [`Evidence::value`] and [`Evidence::threshold`].
    pub fn unit(&self) -> &'static str {
        match self {
            Detector::SteerTracking | Detector::FkResidual => "ratio",
            Detector::DriveStall => "A",
            Detector::DriveRunaway => "m/s",
            Detector::SensorDropout => "s",
            Detector::HeadingTracking => "rad",
            Detector::GyroConsensus => "rad/s",
        }
    }
}

/// What made a detector fire.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Evidence {
    /// The detector.
    pub detector: Detector,
    /// The signal when it fired, in [`Detector::unit`].
    pub value: f64,
    /// The threshold it crossed, same unit.
    pub threshold: f64,
    /// How long the signal stayed past the threshold, s.
    pub persisted_s: f64,
}

/// A failure a module found in itself, listed in its
/// [`crate::WheelInfo::detections`]. Detected failures latch: they stay
/// raised until the module's agent restarts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    /// What failed.
    pub kind: FailureKind,
    /// Wheel time when it was detected, s.
    pub t_s: f64,
    /// Why.
    pub evidence: Evidence,
}

/// Who detected a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DetectedBy {
    /// The wheel module itself.
    Wheel,
    /// The body agent, from the wheels' measurements.
    Body,
}

impl DetectedBy {
    /// The snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            DetectedBy::Wheel => "wheel",
            DetectedBy::Body => "body",
        }
    }
}

/// What the robot did about a detection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Adaptation {
    /// The motion mode before.
    pub mode_before: MotionMode,
    /// The motion mode after.
    pub mode_after: MotionMode,
    /// The drag-aware strategy now shares a dragged wheel's load among the
    /// functional wheels.
    pub drag_strategy: bool,
    /// The strategy recommends ejecting the wheel.
    pub eject_recommended: bool,
    /// The wheel was ejected (`--auto-eject`).
    pub ejected: bool,
}

impl std::fmt::Display for Adaptation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.mode_before == self.mode_after {
            write!(f, "mode stays {}", self.mode_after.as_str())?;
        } else {
            write!(
                f,
                "mode {} -> {}",
                self.mode_before.as_str(),
                self.mode_after.as_str()
            )?;
        }
        if self.drag_strategy {
            f.write_str(", drag strategy")?;
        }
        if self.ejected {
            f.write_str(", ejected")?;
        } else if self.eject_recommended {
            f.write_str(", ejection recommended")?;
        }
        Ok(())
    }
}

/// The detection behind a status fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultDetection {
    /// Who detected it.
    pub by: DetectedBy,
    /// Why.
    pub evidence: Evidence,
    /// What was done.
    pub action: Adaptation,
}

impl Detection {
    /// Checks the numbers under `prefix`: finite, the time a clock reading.
    ///
    /// # Errors
    ///
    /// The first number that is not.
    pub fn check(&self, prefix: &str) -> Result<(), crate::bounds::RangeError> {
        self.evidence.check(prefix)?;
        crate::bounds::time(&crate::bounds::path(prefix, "t_s"), self.t_s)
    }
}

impl Evidence {
    /// Checks the numbers under `prefix`: finite.
    ///
    /// # Errors
    ///
    /// The first number that is not.
    pub fn check(&self, prefix: &str) -> Result<(), crate::bounds::RangeError> {
        use crate::bounds::{finite, path, time};
        finite(&path(prefix, "value"), self.value)?;
        finite(&path(prefix, "threshold"), self.threshold)?;
        time(&path(prefix, "persisted_s"), self.persisted_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adaptation_reads_as_a_sentence() {
        let a = Adaptation {
            mode_before: MotionMode::Omni,
            mode_after: MotionMode::DeadDrag,
            drag_strategy: true,
            eject_recommended: true,
            ejected: false,
        };
        assert_eq!(
            a.to_string(),
            "mode omni -> dead_drag, drag strategy, ejection recommended"
        );
        let b = Adaptation {
            mode_before: MotionMode::Omni,
            mode_after: MotionMode::Omni,
            drag_strategy: false,
            eject_recommended: true,
            ejected: true,
        };
        assert_eq!(b.to_string(), "mode stays omni, ejected");
    }

    #[test]
    fn every_detector_has_a_unit() {
        for d in [
            Detector::SteerTracking,
            Detector::DriveStall,
            Detector::DriveRunaway,
            Detector::SensorDropout,
            Detector::FkResidual,
            Detector::HeadingTracking,
        ] {
            assert!(!d.unit().is_empty());
            let json = serde_json::to_string(&d).unwrap();
            assert_eq!(json, format!("\"{}\"", d.as_str()));
        }
    }
}
