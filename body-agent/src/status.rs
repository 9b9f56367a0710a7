//! The robot's status as the body sees it.

use newheel_core::geom::icr_of;
use newheel_schemas::{PROTOCOL_VERSION, RobotStatus, Vec2, WheelStatus};

use crate::core::BodyCore;

impl BodyCore {
    /// The motion mode in effect.
    pub fn status_mode(&self) -> newheel_schemas::MotionMode {
        self.reconfig.mode()
    }

    /// The last go-to goal was reached.
    pub fn goal_reached(&self) -> bool {
        self.intent.goal_reached()
    }

    /// The go-to goal, if any.
    pub fn status_goal(&self) -> Option<newheel_schemas::Pose2> {
        self.intent.goal()
    }

    /// One status line per known wheel, and the ejected ones.
    fn wheel_statuses(&self) -> (Vec<WheelStatus>, Vec<newheel_schemas::WheelId>) {
        let control = self.reconfig.control();
        let model = control.map(|c| c.model());
        let mut wheels = Vec::new();
        let mut ejected = Vec::new();
        for e in self.discovery.roster().entries() {
            if e.ejected {
                ejected.push(e.info.id.clone());
                continue;
            }
            let f = e.failures();
            let index = model.and_then(|m| m.index_of(&e.info.id));
            let (target_heading, target_speed, residual) = match (control, index) {
                (Some(c), Some(i)) => c.last_outputs(i),
                _ => (f64::NAN, 0.0, 0.0),
            };
            wheels.push(WheelStatus {
                id: e.info.id.clone(),
                online: e.online,
                mount: e.info.mount,
                steer_failed: f.steer_failed,
                drive_failed: f.drive_failed,
                heading: e.state.map_or(f64::NAN, |s| s.heading),
                speed: e.state.map_or(0.0, |s| s.speed),
                target_heading,
                target_speed,
                residual,
            });
        }
        (wheels, ejected)
    }

    /// The status at body time `now` s.
    pub fn status(&self, now: f64) -> RobotStatus {
        let (wheels, ejected) = self.wheel_statuses();
        let solution = self.solution();
        RobotStatus {
            protocol: PROTOCOL_VERSION,
            robot: self.cfg.robot.clone(),
            instance: self.cfg.instance,
            t: now,
            requested_mode: self.reconfig.request(),
            mode: self.reconfig.mode(),
            dof: solution.map_or(0, |s| s.dof()),
            icr: icr_of(self.intent.last_cmd(), 1e-6).map(|c| Vec2 { x: c.x, y: c.y }),
            pose: self.reconfig.pose(),
            twist: self.reconfig.measured(),
            goal: self.intent.goal(),
            goal_reached: self.intent.goal_reached(),
            wheels,
            eject_recommended: solution.map_or_else(Vec::new, |s| {
                s.eject.iter().map(|(w, _)| w.clone()).collect()
            }),
            ejected,
            faults: self.faults.faults().cloned().collect(),
            refused: self.faults.refused(),
            front: solution.and_then(|s| s.front_frame()),
            pose_covariance: self.reconfig.pose_covariance(),
        }
    }
}
