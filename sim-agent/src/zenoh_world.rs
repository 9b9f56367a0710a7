//! The Zenoh world: the driver's [`World`] for a distributed run. The
//! robot's agents run on their own sessions and the driver reaches the
//! body only as any peer would, over the network: commands as queries,
//! what the body says from its published status. The ground truth is the
//! simulator's world, read directly. Time is real time.
//!
//! The driver is synchronous; this world runs on a blocking thread and
//! waits for the network with the runtime's handle.

use std::time::{Duration, Instant};

use newheel_net::query::{Outcome, send_command};
use newheel_schemas::{Command, CommandReply, Pose2, RobotId, RobotStatus, WheelId};
use tokio::sync::watch;
use zenoh::Session;

use crate::driver::{BodyView, Detected, World};
use crate::physics::{HwFault, Robot};
use crate::result::{RunError, SAMPLE_PERIOD};
use crate::server::SharedWorld;

/// How long a command may take to be answered.
const COMMAND_TIMEOUT: Duration = Duration::from_secs(3);

/// A distributed run as the driver's world.
#[derive(Debug)]
pub struct ZenohWorld {
    handle: tokio::runtime::Handle,
    session: Session,
    robot: RobotId,
    world: SharedWorld,
    /// The body's latest published status.
    status: watch::Receiver<Option<RobotStatus>>,
    started: Instant,
    /// Every detection seen in a status, timed on this world's clock.
    detections: Vec<Detected>,
}

impl ZenohWorld {
    /// The world of `robot`, simulated in `world`, reached through
    /// `session`, its status landing in `status`.
    pub fn new(
        handle: tokio::runtime::Handle,
        session: Session,
        robot: RobotId,
        world: SharedWorld,
        status: watch::Receiver<Option<RobotStatus>>,
    ) -> Self {
        ZenohWorld {
            handle,
            session,
            robot,
            world,
            status,
            started: Instant::now(),
            detections: Vec::new(),
        }
    }

    fn latest(&self) -> Option<RobotStatus> {
        self.status.borrow().clone()
    }

    /// Takes the detections of the latest status that are new. A fault is
    /// known by its body time and its wheel and detector; its world time
    /// is now, less how long before the status it happened.
    fn harvest(&mut self) {
        let Some(st) = self.latest() else { return };
        let now = self.now();
        for f in &st.faults {
            let (Some(d), Some(wheel)) = (f.detection, &f.wheel) else {
                continue;
            };
            let t = now - (st.t - f.t);
            let kind = f.kind.unwrap_or(newheel_schemas::FailureKind::Both);
            let known = self
                .detections
                .iter()
                .any(|x| &x.wheel == wheel && x.kind == kind && x.detection.evidence == d.evidence);
            if !known {
                self.detections.push(Detected {
                    t,
                    wheel: wheel.clone(),
                    kind,
                    detection: d,
                });
            }
        }
    }
}

impl World for ZenohWorld {
    fn now(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn observe_period(&self) -> f64 {
        SAMPLE_PERIOD
    }

    fn advance_to(&mut self, t: f64) -> Result<(), RunError> {
        let wait = t - self.now();
        if wait > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(wait));
        }
        self.harvest();
        Ok(())
    }

    fn with_robot<R>(&self, f: impl FnOnce(&Robot) -> R) -> R {
        match self.world.lock() {
            Ok(w) => f(&w.robots[0]),
            Err(poisoned) => f(&poisoned.into_inner().robots[0]),
        }
    }

    fn fail(&mut self, wheel: &WheelId, fault: HwFault) {
        if let Ok(mut w) = self.world.lock()
            && let Some((r, k)) = w.module_mut(wheel)
        {
            let m = &mut w.robots[r].modules[k];
            m.fault.steer |= fault.steer;
            m.fault.drive |= fault.drive;
            m.fault.silent = fault.silent;
        }
    }

    fn repair(&mut self, wheel: &WheelId) {
        if let Ok(mut w) = self.world.lock()
            && let Some((r, k)) = w.module_mut(wheel)
        {
            w.robots[r].modules[k].fault = HwFault::default();
        }
    }

    /// The fresh module goes into the simulator's world; its agent has
    /// been running since the start (`distributed::Agents`), waiting for a
    /// coupling, and joins the robot once the simulator reports one.
    fn attach(&mut self, wheel: &WheelId, replaces: &WheelId) -> Result<(), RunError> {
        let mut w = self
            .world
            .lock()
            .map_err(|_| RunError::Remote("the simulator's world is poisoned".to_owned()))?;
        let unknown = || RunError::UnknownWheel {
            scenario: String::new(),
            wheel: format!("{wheel} (replacing {replaces})"),
        };
        if w.module_mut(wheel).is_some() {
            return Err(unknown());
        }
        let (r, k) = w.module_mut(replaces).ok_or_else(unknown)?;
        let robot = &mut w.robots[r];
        let (limits, mount) = (robot.modules[k].limits, robot.modules[k].mount);
        robot.add_module(wheel.clone(), limits, mount);
        Ok(())
    }

    fn reset(&mut self, pose: Pose2) -> Result<(), RunError> {
        if let Ok(mut w) = self.world.lock() {
            w.robots[0].reset(pose);
        }
        match self.command(Command::SetPose(pose))? {
            CommandReply::Ack { .. } => Ok(()),
            CommandReply::Error { reason, .. } => Err(RunError::Remote(reason)),
        }
    }

    fn command(&mut self, cmd: Command) -> Result<CommandReply, RunError> {
        let outcome = self.handle.block_on(send_command(
            &self.session,
            &self.robot,
            &cmd,
            COMMAND_TIMEOUT,
        ));
        match outcome {
            Ok(Outcome::Ack(detail)) => Ok(CommandReply::Ack { detail }),
            Ok(Outcome::Refused(code, reason)) => Ok(CommandReply::Error { code, reason }),
            Ok(Outcome::NoAnswer) => Err(RunError::Remote(format!(
                "the body of {} did not answer within {COMMAND_TIMEOUT:?}",
                self.robot
            ))),
            Err(e) => Err(RunError::Remote(newheel_net::error_chain(&e))),
        }
    }

    fn body(&self) -> BodyView {
        match self.latest() {
            Some(s) => BodyView {
                mode: s.mode,
                goal: s.goal,
                goal_reached: s.goal_reached,
                odom: s.pose,
                wheels: s
                    .wheels
                    .iter()
                    .filter(|w| w.online && !s.ejected.contains(&w.id))
                    .count(),
                eject_recommended: s.eject_recommended,
            },
            None => BodyView {
                mode: newheel_schemas::MotionMode::Immobile,
                goal: None,
                goal_reached: false,
                odom: self.with_robot(|r| r.pose),
                eject_recommended: Vec::new(),
                wheels: 0,
            },
        }
    }

    fn detections_since(&self, since: f64) -> Vec<Detected> {
        self.detections
            .iter()
            .filter(|d| d.t >= since)
            .cloned()
            .collect()
    }
}
