//! The wheel agent's logic as a synchronous state machine: events in,
//! actions out, time passed in. The Zenoh shell ([`crate::agent`]) and the
//! simulator's fast mode both drive it.

use std::collections::BTreeSet;

use newheel_core::refusals::RefusalLog;
use newheel_schemas::{
    ActuatorCommand, Coupling, Detection, Detector, FailureFlags, FailureKind, InstanceId,
    PROTOCOL_VERSION, RobotId, SensorReading, WheelId, WheelInfo, WheelLimits, WheelSetpoint,
    WheelState,
};

use crate::controller::{ControlOutput, ControllerConfig, LocalController, SetpointRefusal};
use crate::detect::{DetectorConfig, Detectors, Inputs};

/// Default state period: 50 Hz.
pub const DEFAULT_STATE_PERIOD: f64 = 0.02;

/// What a wheel core is configured with.
#[derive(Debug, Clone, PartialEq)]
pub struct WheelCoreConfig {
    /// The module id.
    pub id: WheelId,
    /// This process's instance id.
    pub instance: InstanceId,
    /// The hardware's capabilities.
    pub limits: WheelLimits,
    /// State publication period, s.
    pub state_period: f64,
    /// Controller gains.
    pub controller: ControllerConfig,
    /// The module's own failure detectors; `None` turns them off (the
    /// body's detectors still watch it).
    pub detection: Option<DetectorConfig>,
}

impl WheelCoreConfig {
    /// Defaults for module `id`.
    pub fn new(id: WheelId, instance: InstanceId, limits: WheelLimits) -> Self {
        WheelCoreConfig {
            id,
            instance,
            limits,
            state_period: DEFAULT_STATE_PERIOD,
            controller: ControllerConfig::default(),
            detection: Some(DetectorConfig::default()),
        }
    }
}

/// An input to the wheel core.
#[derive(Debug, Clone, PartialEq)]
pub enum WheelEvent {
    /// A setpoint from the body, received at the event's time.
    Setpoint(WheelSetpoint),
    /// A body agent's liveliness token for the robot the module is
    /// coupled to appeared. The wheel follows the oldest live body (the
    /// lowest instance id, the one the body election keeps).
    BodyAlive(InstanceId),
    /// That token vanished: the wheel stops driving at once if it was the
    /// body it followed.
    BodyGone(InstanceId),
    /// The hardware reports a (new) coupling.
    Coupling(Coupling),
    /// A sensor reading: run a control step. Also the periodic tick.
    Sensors(SensorReading),
    /// The module was repaired: forget the latched detections.
    ClearDetections,
}

/// What the shell must do.
#[derive(Debug, Clone, PartialEq)]
pub enum WheelAction {
    /// Announce on `robot`: declare the info queryable serving `info`, then
    /// the liveliness token, then subscribe to setpoints.
    Join {
        /// The robot.
        robot: RobotId,
        /// What to serve.
        info: WheelInfo,
    },
    /// Withdraw from `robot`: undeclare token, queryable and subscriber.
    Leave {
        /// The robot.
        robot: RobotId,
    },
    /// Serve new info from now on (the state's `info_rev` says it changed).
    UpdateInfo(WheelInfo),
    /// Command the motors.
    Actuate(ActuatorCommand),
    /// Publish the state on `robot`.
    PublishState {
        /// The robot.
        robot: RobotId,
        /// The state.
        state: WheelState,
    },
    /// Something worth a warning (refusals, rate-limited).
    Warn(String),
}

/// Why the core did not pass a setpoint to its controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Refused {
    /// Addressed to another process of this wheel id.
    #[error("addressed to instance {0}, not this one")]
    OtherInstance(InstanceId),
    /// The module is not coupled to a robot.
    #[error("the module is not coupled to a robot")]
    Uncoupled,
    /// No body token of the robot has been seen.
    #[error("from body {0}, but no body agent of the robot is alive")]
    NoBody(InstanceId),
    /// From a body other than the one the wheel follows.
    #[error("from body {got}, but the wheel follows body {follows}")]
    OtherBody {
        /// Who sent it.
        got: InstanceId,
        /// Whom the wheel follows.
        follows: InstanceId,
    },
    /// The controller refused it.
    #[error("{0}")]
    Controller(#[from] SetpointRefusal),
}

/// The wheel agent's state machine.
#[derive(Debug, Clone)]
pub struct WheelCore {
    cfg: WheelCoreConfig,
    controller: LocalController,
    coupling: Option<Coupling>,
    failures: FailureFlags,
    /// Hardware fault bits as last read (they follow the hardware).
    reported: FailureFlags,
    /// What the detectors raised (latched).
    detected: FailureFlags,
    detectors: Option<Detectors>,
    detections: Vec<Detection>,
    fired: Vec<Detection>,
    /// Time of the event being handled, s.
    now: f64,
    info_rev: u32,
    cmd_seq: u64,
    state_seq: u64,
    last_sensors: Option<SensorReading>,
    last_output: ControlOutput,
    /// Live body tokens of the robot the module is coupled to.
    bodies: BTreeSet<InstanceId>,
    /// Setpoints refused since the start.
    refused: u64,
    refusal_log: RefusalLog,
}

impl WheelCore {
    /// A core not yet coupled to any robot.
    pub fn new(cfg: WheelCoreConfig) -> Self {
        let controller = LocalController::new(cfg.controller, cfg.limits, 0.0);
        let detectors = cfg.detection.map(|d| Detectors::new(d, cfg.limits));
        WheelCore {
            cfg,
            controller,
            coupling: None,
            failures: FailureFlags::HEALTHY,
            reported: FailureFlags::HEALTHY,
            detected: FailureFlags::HEALTHY,
            detectors,
            detections: Vec::new(),
            fired: Vec::new(),
            now: 0.0,
            info_rev: 1,
            cmd_seq: 0,
            state_seq: 0,
            last_sensors: None,
            last_output: ControlOutput::default(),
            bodies: BTreeSet::new(),
            refused: 0,
            refusal_log: RefusalLog::new(),
        }
    }

    /// The body instance the wheel follows: the oldest live one.
    pub fn followed_body(&self) -> Option<InstanceId> {
        self.bodies.first().copied()
    }

    /// Setpoints refused since the start.
    pub fn refused(&self) -> u64 {
        self.refused
    }

    /// Checks who a setpoint is from, then hands it to the controller.
    fn take_setpoint(&mut self, sp: WheelSetpoint, now: f64) -> Result<(), Refused> {
        if sp.instance != self.cfg.instance {
            return Err(Refused::OtherInstance(sp.instance));
        }
        if self.robot().is_none() {
            return Err(Refused::Uncoupled);
        }
        match self.followed_body() {
            None => return Err(Refused::NoBody(sp.body)),
            Some(b) if b != sp.body => {
                return Err(Refused::OtherBody {
                    got: sp.body,
                    follows: b,
                });
            }
            Some(_) => {}
        }
        Ok(self.controller.set_setpoint(sp, now)?)
    }

    /// The module id.
    pub fn id(&self) -> &WheelId {
        &self.cfg.id
    }

    /// The configuration.
    pub fn config(&self) -> &WheelCoreConfig {
        &self.cfg
    }

    /// The robot it is announced on.
    pub fn robot(&self) -> Option<&RobotId> {
        self.coupling.as_ref().and_then(|c| c.robot.as_ref())
    }

    /// The current failure flags.
    pub fn failures(&self) -> FailureFlags {
        self.failures
    }

    /// The info it serves, if coupled.
    pub fn info(&self) -> Option<WheelInfo> {
        let c = self.coupling.as_ref()?;
        Some(WheelInfo {
            protocol: PROTOCOL_VERSION,
            id: self.cfg.id.clone(),
            instance: self.cfg.instance,
            robot: c.robot.clone()?,
            mount: c.mount,
            limits: self.cfg.limits,
            failures: self.failures,
            state_period: self.cfg.state_period,
            rev: self.info_rev,
            detections: self.detections.clone(),
        })
    }

    /// What the detectors found, oldest first.
    pub fn detections(&self) -> &[Detection] {
        &self.detections
    }

    /// Handles one event at time `now` s, appending actions to `out`.
    pub fn handle(&mut self, now: f64, event: WheelEvent, out: &mut Vec<WheelAction>) {
        self.now = now;
        match event {
            WheelEvent::Setpoint(sp) => match self.take_setpoint(sp, now) {
                Ok(()) => {
                    // Apply at once rather than at the next tick.
                    if let Some(s) = self.last_sensors {
                        self.control(now, &s, out);
                    }
                }
                Err(why) => {
                    self.refused = self.refused.saturating_add(1);
                    if let Some(line) = self.refusal_log.note(now, "setpoints", why) {
                        out.push(WheelAction::Warn(format!("{}: {line}", self.cfg.id)));
                    }
                }
            },
            WheelEvent::BodyAlive(b) => {
                if self.bodies.insert(b) && self.followed_body() == Some(b) && self.bodies.len() > 1
                {
                    out.push(WheelAction::Warn(format!(
                        "{}: two body agents for one robot; following the older, {b}",
                        self.cfg.id
                    )));
                    self.controller.clear_setpoint();
                }
            }
            WheelEvent::BodyGone(b) => {
                let followed = self.followed_body() == Some(b);
                self.bodies.remove(&b);
                if followed {
                    // Its body is gone: stop now, not a lifetime later.
                    self.controller.clear_setpoint();
                }
            }
            WheelEvent::Coupling(c) => self.couple(c, out),
            WheelEvent::Sensors(s) => {
                for line in self.refusal_log.flush(now) {
                    out.push(WheelAction::Warn(format!("{}: {line}", self.cfg.id)));
                }
                self.detect(now, &s);
                self.update_failures(&s, out);
                self.last_sensors = Some(s);
                self.control(now, &s, out);
            }
            WheelEvent::ClearDetections => {
                self.detected = FailureFlags::HEALTHY;
                self.detections.clear();
                if let Some(d) = &mut self.detectors {
                    d.reset();
                }
                self.set_failures(self.reported, out);
            }
        }
    }

    /// Runs the detectors on a reading, latching what fires.
    fn detect(&mut self, now: f64, s: &SensorReading) {
        let Some(d) = &mut self.detectors else {
            return;
        };
        if self
            .coupling
            .as_ref()
            .and_then(|c| c.robot.as_ref())
            .is_none()
        {
            return;
        }
        self.fired.clear();
        d.step(
            Inputs {
                now,
                sensors: s,
                applied: &self.last_output,
                failures: self.failures,
            },
            &mut self.fired,
        );
        for f in &self.fired {
            let logged = self
                .detections
                .iter()
                .any(|d| d.evidence.detector == f.evidence.detector && d.kind == f.kind);
            if f.evidence.detector == Detector::SensorDropout && f.kind == FailureKind::Both {
                // Stale readings: dead while they last, not latched (see
                // `Detectors::dropped_out`).
                if !logged {
                    self.detections.push(*f);
                }
                continue;
            }
            // A stuck steering motor is stuck where it reads now (an
            // earlier detection keeps its angle).
            let angle = if self.detected.steer_failed {
                self.detected.steer_angle
            } else if s.steer_angle.is_finite() {
                s.steer_angle
            } else {
                0.0
            };
            let before = self.detected;
            f.kind.apply(&mut self.detected, angle);
            if self.detected != before && !logged {
                self.detections.push(*f);
            }
        }
    }

    fn couple(&mut self, c: Coupling, out: &mut Vec<WheelAction>) {
        if self.coupling.as_ref() == Some(&c) {
            return;
        }
        let old_robot = self.robot().cloned();
        let same_robot = old_robot.is_some() && old_robot == c.robot;
        if !same_robot {
            // Another robot's bodies: the shell subscribes anew on join.
            self.bodies.clear();
        }
        self.controller.set_mount_yaw(c.mount.yaw);
        self.coupling = Some(c);
        self.info_rev = self.info_rev.wrapping_add(1);
        if same_robot {
            // Moved on the same body: same token, new info.
            if let Some(info) = self.info() {
                out.push(WheelAction::UpdateInfo(info));
            }
            return;
        }
        if let Some(robot) = old_robot {
            out.push(WheelAction::Leave { robot });
        }
        if let (Some(robot), Some(info)) = (self.robot().cloned(), self.info()) {
            out.push(WheelAction::Join { robot, info });
        }
    }

    fn update_failures(&mut self, s: &SensorReading, out: &mut Vec<WheelAction>) {
        let mut r = self.reported;
        if s.faults.steer && !r.steer_failed {
            r.steer_failed = true;
            r.steer_angle = s.steer_angle;
        }
        if !s.faults.steer {
            r.steer_failed = false;
            r.steer_angle = 0.0;
        }
        r.drive_failed = s.faults.drive;
        self.reported = r;
        self.set_failures(r, out);
    }

    /// The flags are what the hardware reports or the detectors latched,
    /// and both while the readings have dropped out.
    fn set_failures(&mut self, reported: FailureFlags, out: &mut Vec<WheelAction>) {
        let mut d = self.detected;
        if self
            .detectors
            .as_ref()
            .is_some_and(|x| x.dropped_out(self.now))
        {
            let angle = if d.steer_failed {
                d.steer_angle
            } else {
                self.last_sensors
                    .map(|s| s.steer_angle)
                    .filter(|a| a.is_finite())
                    .unwrap_or(0.0)
            };
            FailureKind::Both.apply(&mut d, angle);
        }
        let f = FailureFlags {
            steer_failed: reported.steer_failed || d.steer_failed,
            steer_angle: if reported.steer_failed {
                reported.steer_angle
            } else {
                d.steer_angle
            },
            drive_failed: reported.drive_failed || d.drive_failed,
        };
        if f != self.failures {
            self.failures = f;
            self.info_rev = self.info_rev.wrapping_add(1);
            if let Some(info) = self.info() {
                out.push(WheelAction::UpdateInfo(info));
            }
        }
    }

    fn control(&mut self, now: f64, s: &SensorReading, out: &mut Vec<WheelAction>) {
        let o = if s.steer_angle.is_finite() && s.wheel_speed.is_finite() {
            self.controller.step(now, s, &self.failures)
        } else {
            // A reading the loops cannot use: stop both motors rather than
            // command NaN (the dropout detector flags it if it persists).
            ControlOutput {
                holding: true,
                ..ControlOutput::default()
            }
        };
        self.cmd_seq += 1;
        if let Some(d) = &mut self.detectors {
            d.commanded(now, &o);
        }
        self.last_output = o;
        out.push(WheelAction::Actuate(LocalController::command(
            &o,
            self.cmd_seq,
            now,
        )));
        // Every step publishes the state: the periodic one at the state
        // rate, and the one right after a new setpoint so the body (and a
        // latency probe) sees it applied at once.
        if let Some(c) = &self.coupling
            && let Some(robot) = c.robot.clone()
        {
            self.state_seq += 1;
            out.push(WheelAction::PublishState {
                robot,
                state: WheelState {
                    hw_ignored: s.ignored,
                    instance: self.cfg.instance,
                    seq: self.state_seq,
                    stamp: now,
                    heading: newheel_core::geom::wrap_angle(c.mount.yaw + s.steer_angle),
                    speed: s.wheel_speed,
                    heading_rate: s.steer_rate,
                    current: s.current,
                    setpoint_seq: self.controller.setpoint_seq(),
                    holding: o.holding,
                    failures: self.failures,
                    info_rev: self.info_rev,
                    refused: self.refused,
                    // The gyro rides on the steering link: it reads the
                    // body's yaw rate plus the steering rate.
                    yaw_rate: s.gyro_z.map(|g| g - s.steer_rate).filter(|w| w.is_finite()),
                },
            });
        }
    }
}

#[cfg(test)]
mod tests;
