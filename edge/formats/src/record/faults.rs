//! Which faults of a status are new: the robot's fault log is bounded and
//! republished whole in every status, so watchers (`newheel status
//! --watch`, the recorder) must tell the new entries from the known ones,
//! and notice when the body itself restarted.

use std::collections::HashSet;

use newheel_schemas::{Fault, RobotStatus};

/// Finds the faults that appear in a robot's fault log from one status to
/// the next. The log is bounded (oldest dropped first), so a fault is known
/// by its `(t, message)` and only the current log is remembered.
#[derive(Debug, Clone, Default)]
pub struct FaultTracker {
    seen: HashSet<(u64, String)>,
    /// The body agent the faults came from.
    body: Option<newheel_schemas::InstanceId>,
}

impl FaultTracker {
    fn key(f: &Fault) -> (u64, String) {
        (f.t.to_bits(), f.message.clone())
    }

    /// Takes every fault of `status` as already known; returns how many.
    pub fn prime(&mut self, status: &RobotStatus) -> usize {
        self.seen = status.faults.iter().map(Self::key).collect();
        self.body = Some(status.instance);
        self.seen.len()
    }

    /// The faults of `status` not in the previous log, oldest first. When
    /// the status comes from another body agent than the last one, a fault
    /// saying so comes first: the body restarted, and its odometry and
    /// fault log with it.
    ///
    /// Fix (a recording across a body restart had its odometry jump back
    /// to 0 with no event marking it).
    pub fn update(&mut self, status: &RobotStatus) -> Vec<Fault> {
        let mut new = Vec::new();
        if let Some(old) = self.body
            && old != status.instance
        {
            new.push(Fault {
                t: status.t,
                wheel: None,
                kind: None,
                message: format!(
                    "body agent restarted (instance {old} -> {}): odometry and the fault log start again, now at x {:.3} m, y {:.3} m, θ {:.3} rad",
                    status.instance, status.pose.x, status.pose.y, status.pose.theta
                ),
                detection: None,
            });
            self.seen.clear();
        }
        new.extend(
            status
                .faults
                .iter()
                .filter(|f| !self.seen.contains(&Self::key(f)))
                .cloned(),
        );
        self.prime(status);
        new
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use newheel_schemas::{InstanceId, ModeRequest, MotionMode, Pose2, RobotId, Twist2};

    fn sample() -> RobotStatus {
        RobotStatus {
            pose_covariance: [0.0; 6],
            front: None,
            protocol: newheel_schemas::PROTOCOL_VERSION,
            robot: RobotId::new("r1").unwrap(),
            instance: InstanceId(0x2a),
            t: 12.5,
            requested_mode: ModeRequest::Auto,
            mode: MotionMode::Omni,
            dof: 3,
            icr: None,
            pose: Pose2 {
                x: 1.0,
                y: -0.5,
                theta: 0.1,
            },
            twist: Twist2::ZERO,
            goal: None,
            goal_reached: false,
            wheels: vec![],
            eject_recommended: vec![],
            ejected: vec![],
            faults: vec![Fault {
                t: 10.0,
                wheel: None,
                kind: None,
                message: "w3 steering motor stalled".into(),
                detection: None,
            }],
            refused: Default::default(),
        }
    }

    #[test]
    fn only_new_faults_are_reported() {
        let mut s = sample();
        let mut tracker = FaultTracker::default();
        assert_eq!(tracker.prime(&s), 1);
        assert!(tracker.update(&s).is_empty());
        let f2 = Fault {
            t: 11.0,
            wheel: None,
            kind: None,
            message: "odometry residual high".into(),
            detection: None,
        };
        s.faults.push(f2.clone());
        assert_eq!(tracker.update(&s), vec![f2.clone()]);
        assert!(tracker.update(&s).is_empty());
        // The oldest falls out of the bounded log: nothing new.
        s.faults.remove(0);
        assert!(tracker.update(&s).is_empty());
        // Same message, later time: new.
        let f3 = Fault { t: 12.0, ..f2 };
        s.faults.push(f3.clone());
        assert_eq!(tracker.update(&s), vec![f3.clone()]);
    }

    /// Regression (a recording across a body restart had its odometry
    /// jump back to 0 with no event marking it).
    #[test]
    fn a_body_restart_is_reported_as_a_fault() {
        let mut s = sample();
        let mut tracker = FaultTracker::default();
        tracker.prime(&s);
        s.instance = newheel_schemas::InstanceId(0x99);
        s.pose = Pose2::default();
        let new = tracker.update(&s);
        assert!(
            new[0].message.starts_with("body agent restarted"),
            "{new:?}"
        );
        assert!(new[0].message.contains("0000000000000099"), "{new:?}");
        // The new body's own faults count as new, once.
        assert_eq!(new.len(), 1 + s.faults.len());
        assert!(tracker.update(&s).is_empty());
    }
}
