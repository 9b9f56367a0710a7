//! The body agent's logic as a synchronous state machine: events in,
//! actions out, time passed in (seconds of body time). The Zenoh shell
//! ([`crate::agent`]) and the simulator's fast mode both drive it.
//!
//! [`BodyCore`] is four owned parts and the rules that join them:
//! - [`Discovery`]: the roster, info fetches and their back-off, state
//!   ordering, the watchdog;
//! - [`Intent`]: goal, drive and teleop, and the twist each tick asks for;
//! - [`Reconfig`]: model, mode, the control tick and the odometry;
//! - [`FaultLog`]: what happened, detections, refusals.
//!
//! Every join, leave, loss, return, failure-flag change, mode change and
//! ejection calls [`BodyCore::reconfigure`]; nothing restarts.

use newheel_core::kinematics::WheelMeasurement;
use newheel_core::model::RobotModel;
use newheel_core::strategy::ModeSolution;
use newheel_schemas::bounds::SETPOINT_LIFETIME_S;
use newheel_schemas::{
    CommandReply, FailureKind, InstanceId, Pose2, Refusals, Twist2, WheelId, WheelSetpoint,
};

pub use crate::config::BodyConfig;
use crate::detect::BodyDetect;
use crate::discovery::{Discovery, Fetch, Timeout};
use crate::event::{BodyAction, BodyEvent};
use crate::faults::{DetectionRecord, FaultLog, RefusalKind};
use crate::intent::{Intent, IntentLimits};
use crate::reconfig::{Rebuilt, Reconfig};

/// The body agent's state machine.
#[derive(Debug, Clone)]
pub struct BodyCore {
    pub(crate) cfg: BodyConfig,
    pub(crate) discovery: Discovery,
    pub(crate) intent: Intent,
    pub(crate) reconfig: Reconfig,
    pub(crate) faults: FaultLog,
    pub(crate) detect: BodyDetect,
    /// Time of the event being handled, s.
    pub(crate) now: f64,
    /// Sequence number of the last setpoints.
    seq: u64,
    /// The revision the last published status showed.
    published_revision: u64,
    /// When the next periodic status is due, s.
    next_status: f64,
    /// A wheel whose steering is being checked, and until when, s.
    pub(crate) steer_probe: Option<(WheelId, f64)>,
}

impl BodyCore {
    /// A body with no wheels yet.
    pub fn new(cfg: BodyConfig) -> Self {
        let limits = IntentLimits {
            max_accel: cfg.max_accel,
            max_yaw_accel: cfg.max_yaw_accel,
            cmd_vel_timeout: cfg.cmd_vel_timeout,
        };
        BodyCore {
            discovery: Discovery::new(cfg.fetch, cfg.watchdog_periods),
            intent: Intent::new(cfg.planner, limits),
            reconfig: Reconfig::new(cfg.robot.clone(), cfg.body.clone(), cfg.terrain, cfg.gyro),
            faults: FaultLog::default(),
            detect: BodyDetect::new(cfg.detection),
            now: 0.0,
            seq: 0,
            published_revision: 0,
            next_status: 0.0,
            steer_probe: None,
            cfg,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &BodyConfig {
        &self.cfg
    }

    /// The model in use, if any wheel is.
    pub fn model(&self) -> Option<&RobotModel> {
        self.reconfig.model()
    }

    /// The mode solution in use.
    pub fn solution(&self) -> Option<&ModeSolution> {
        self.reconfig.solution()
    }

    /// The control core of the configuration in use (its last tick's fit
    /// and planned tyre slip), if any.
    pub fn control(&self) -> Option<&newheel_core::tick::ControlCore> {
        self.reconfig.control()
    }

    /// The odometry pose.
    pub fn pose(&self) -> Pose2 {
        self.reconfig.pose()
    }

    /// Resets the odometry to `pose` (the simulator's start pose).
    pub fn set_pose(&mut self, pose: Pose2) {
        self.reconfig.set_pose(pose);
    }

    /// How many times the body has reconfigured (wraps).
    pub fn revision(&self) -> u64 {
        self.reconfig.revision()
    }

    /// When the shell should run an extra tick for a `cmd_vel` that came
    /// too soon after the last one, s (`None`: nothing pending).
    pub fn extra_tick_at(&self) -> Option<f64> {
        self.intent.extra_tick_at()
    }

    /// Every detection logged, oldest first.
    pub fn detections(&self) -> impl Iterator<Item = &DetectionRecord> {
        self.faults.detections()
    }

    /// What was refused from the network so far.
    pub fn refused(&self) -> Refusals {
        self.faults.refused()
    }

    pub(crate) fn log_fault(
        &mut self,
        wheel: Option<WheelId>,
        kind: Option<FailureKind>,
        m: String,
    ) {
        self.faults.log(self.now, wheel, kind, m);
    }

    /// Counts a refusal, warning at most once a second per kind.
    pub(crate) fn refuse(
        &mut self,
        kind: RefusalKind,
        why: impl std::fmt::Display,
        out: &mut Vec<BodyAction>,
    ) {
        if let Some(line) = self.faults.refuse(self.now, kind, why) {
            out.push(BodyAction::Warn(line));
        }
    }

    /// Handles one event at body time `now` s, appending actions to `out`.
    pub fn handle(&mut self, now: f64, event: BodyEvent, out: &mut Vec<BodyAction>) {
        self.now = now;
        let answered = matches!(
            event,
            BodyEvent::Command { .. } | BodyEvent::BadCommand { .. }
        );
        match event {
            BodyEvent::WheelAlive { wheel, instance } => {
                if let Some(f) = self.discovery.token_put(&wheel, instance) {
                    out.push(fetch_action(f));
                }
            }
            BodyEvent::WheelGone { wheel, instance } => self.on_gone(wheel, instance, out),
            BodyEvent::WheelInfo(info) => self.on_info(info, out),
            BodyEvent::InfoRefused { wheel, reason } => {
                self.refuse(
                    RefusalKind::Announcement,
                    format_args!("{wheel}: {reason}"),
                    out,
                );
            }
            BodyEvent::InfoTimeout {
                wheel,
                instance,
                attempt,
            } => self.on_info_timeout(wheel, instance, attempt, out),
            BodyEvent::WheelState { wheel, state } => self.on_state(wheel, state, out),
            BodyEvent::Command { id, cmd } => {
                let reply = self.command(now, cmd, out);
                out.push(BodyAction::Reply { id, reply });
            }
            BodyEvent::BadCommand { id, code, reason } => {
                self.faults.count(RefusalKind::Command);
                out.push(BodyAction::Reply {
                    id,
                    reply: CommandReply::error(code, reason),
                });
            }
            BodyEvent::CmdVel(d) => self.on_cmd_vel(d, out),
            BodyEvent::OtherBody(other) => self.on_other_body(other, out),
            BodyEvent::Tick => self.tick(now, out),
            BodyEvent::Watchdog => self.watchdog(now, out),
        }
        self.publish_if_due(answered, out);
    }

    fn on_gone(&mut self, wheel: WheelId, instance: InstanceId, out: &mut Vec<BodyAction>) {
        let (removed, next) = self.discovery.token_gone(&wheel, instance);
        if let Some(e) = removed {
            let why = if e.ejected {
                "ejected wheel left"
            } else {
                "left"
            };
            self.log_fault(
                Some(wheel.clone()),
                None,
                format!("{wheel} {why} (token gone)"),
            );
            out.push(BodyAction::Warn(format!("{wheel}: {why}")));
            self.reconfigure(out, &format!("{wheel} left"));
        }
        if let Some(f) = next {
            out.push(fetch_action(f));
        }
    }

    fn on_info_timeout(
        &mut self,
        wheel: WheelId,
        instance: InstanceId,
        attempt: u32,
        out: &mut Vec<BodyAction>,
    ) {
        match self.discovery.info_timeout(&wheel, instance, attempt) {
            Timeout::Retry(f) => out.push(fetch_action(f)),
            Timeout::GiveUp { attempts } => self.refuse(
                RefusalKind::Announcement,
                format_args!("{wheel}: no info after {attempts} attempts; ignoring its token"),
                out,
            ),
            Timeout::Moot => {}
        }
    }

    /// The election: the body with the lower instance id (the earlier
    /// start) keeps the robot; the other refuses to run.
    fn on_other_body(&mut self, other: InstanceId, out: &mut Vec<BodyAction>) {
        let (robot, me) = (&self.cfg.robot, self.cfg.instance);
        if other == me {
            return;
        }
        if other < me {
            out.push(BodyAction::RefuseToRun(format!(
                "robot {robot} already has a body agent (instance {other}, started earlier); this one (instance {me}) refuses to run"
            )));
        } else {
            out.push(BodyAction::Warn(format!(
                "robot {robot}: another body agent (instance {other}, started later) appeared; it will refuse to run"
            )));
        }
    }

    fn on_cmd_vel(&mut self, d: newheel_schemas::DriveCommand, out: &mut Vec<BodyAction>) {
        match self.check_drive(&d) {
            Ok(()) => {
                if self.intent.cmd_vel(d.twist(), self.now) {
                    self.tick(self.now, out);
                }
            }
            Err(CommandReply::Error { reason, .. }) => {
                self.refuse(RefusalKind::CmdVel, reason, out);
            }
            Err(CommandReply::Ack { .. }) => {}
        }
    }

    /// Publishes the status when it is due: periodically, after every
    /// reconfiguration and after every command.
    fn publish_if_due(&mut self, answered: bool, out: &mut Vec<BodyAction>) {
        let Some(period) = self.cfg.status_period else {
            return;
        };
        let changed = self.revision() != self.published_revision;
        if !(answered || changed || self.now >= self.next_status) {
            return;
        }
        if self.now >= self.next_status {
            self.next_status = self.now + period;
            for line in self.faults.flush(self.now) {
                out.push(BodyAction::Warn(line));
            }
        }
        self.published_revision = self.revision();
        out.push(BodyAction::PublishStatus(Box::new(self.status(self.now))));
    }

    fn on_info(&mut self, info: newheel_schemas::WheelInfo, out: &mut Vec<BodyAction>) {
        let id = info.id.clone();
        let known = self.discovery.roster().get(&id).is_some();
        let detections = info.detections.clone();
        let (robot, body) = (&self.cfg.robot, self.reconfig.body());
        match self.discovery.admit(robot, body, info, self.now) {
            Ok(changed) => {
                if !known {
                    out.push(BodyAction::Log(format!("{id}: joined")));
                    self.log_fault(Some(id.clone()), None, format!("{id} joined"));
                }
                if changed {
                    let verb = if known { "changed" } else { "joined" };
                    self.adapt(&id, out, &format!("{id} {verb}"));
                }
                if !detections.is_empty() {
                    self.log_wheel_detections(&id, &detections, out);
                }
            }
            Err(crate::roster::Refusal::Stale) => {}
            Err(r) => {
                let first = !self.faults.faults().any(|f| {
                    f.wheel.as_ref() == Some(&id) && f.message.starts_with("announcement refused")
                });
                if first {
                    self.log_fault(Some(id.clone()), None, format!("announcement refused: {r}"));
                }
                self.refuse(RefusalKind::Announcement, format_args!("{id}: {r}"), out);
            }
        }
    }

    fn on_state(
        &mut self,
        wheel: WheelId,
        state: newheel_schemas::WheelState,
        out: &mut Vec<BodyAction>,
    ) {
        use crate::discovery::StateTaken;
        match self.discovery.state(&wheel, state, self.now) {
            StateTaken::Unknown => {}
            // A refused duplicate, or a previous process: counted, not
            // logged (the refused announcement was).
            StateTaken::OtherInstance => self.faults.count(RefusalKind::State),
            StateTaken::Refused(why) => self.refuse(RefusalKind::State, why, out),
            StateTaken::Taken {
                fetch,
                back,
                flags_changed,
            } => {
                if let Some(f) = fetch {
                    out.push(fetch_action(f));
                }
                if back {
                    out.push(BodyAction::Log(format!("{wheel}: state resumed")));
                    self.log_fault(Some(wheel.clone()), None, format!("{wheel} back online"));
                }
                if flags_changed {
                    let f = state.failures;
                    self.log_fault(
                        Some(wheel.clone()),
                        None,
                        format!(
                            "{wheel} reports steer_failed={} drive_failed={}",
                            f.steer_failed, f.drive_failed
                        ),
                    );
                    self.adapt(&wheel, out, &format!("{wheel} flags changed"));
                } else if back {
                    self.reconfigure(out, &format!("{wheel} back"));
                }
            }
        }
    }

    /// Rebuilds the model, the mode and the control core from the roster.
    pub fn reconfigure(&mut self, out: &mut Vec<BodyAction>, reason: &str) {
        let wheels = self.discovery.roster().model_wheels();
        let roster = self.discovery.roster();
        let heading = |id: &WheelId| {
            roster
                .get(id)
                .and_then(|e| e.state)
                .map_or(f64::NAN, |s| s.heading)
        };
        match self.reconfig.rebuild(wheels, heading, reason) {
            Rebuilt::NoWheels { had } => {
                self.detect.reset(0);
                out.push(BodyAction::Log(format!(
                    "reconfigured ({reason}): no wheels"
                )));
                if had > 0 {
                    self.log_fault(None, None, format!("no wheels left ({reason})"));
                }
                self.abandon_motion();
            }
            Rebuilt::Refused(why) => out.push(BodyAction::Warn(why)),
            Rebuilt::Built {
                summary,
                notable,
                fell_back,
            } => {
                if let Some(why) = fell_back {
                    out.push(BodyAction::Warn(why));
                }
                if notable {
                    self.log_fault(None, None, summary.clone());
                }
                out.push(BodyAction::Log(summary));
                self.detect.reset(self.model().map_or(0, RobotModel::len));
                // Each reconfiguration says which ejections it refused
                // because the robot would tip, and what it does instead.
                let refused: Vec<(WheelId, String)> = self.solution().map_or_else(Vec::new, |s| {
                    s.eject_refused
                        .iter()
                        .map(|u| {
                            (
                                u.wheel.clone(),
                                format!("ejection refused: {u}; mode {}", s.mode.as_str()),
                            )
                        })
                        .collect()
                });
                for (wheel, why) in refused {
                    out.push(BodyAction::Warn(format!("{wheel}: {why}")));
                    self.log_fault(Some(wheel), None, why);
                }
                if self.solution().is_some_and(|s| s.dof() == 0) {
                    self.abandon_motion();
                }
                if self.auto_eject(out) {
                    self.reconfigure(out, "auto-ejection");
                }
            }
        }
    }

    /// The robot cannot move: a goal or a drive is dropped rather than
    /// resumed, unasked, when wheels come back.
    fn abandon_motion(&mut self) {
        if let Some(g) = self.intent.abandon() {
            self.log_fault(
                None,
                None,
                format!(
                    "goal ({:.2}, {:.2}, {:.2}) abandoned: the robot is immobile",
                    g.x, g.y, g.theta
                ),
            );
        }
    }

    /// One control tick: watchdog, the wanted twist, the control core,
    /// one setpoint per wheel, the body's detectors.
    fn tick(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        let Some(dt) = self.reconfig.begin_tick(now) else {
            return;
        };
        self.intent.ticked(now);
        self.watchdog(now, out);
        if self.discovery.stalled() {
            self.hold(dt, now, out);
            return;
        }
        let wanted = match (self.reconfig.solution(), self.reconfig.model()) {
            (Some(sol), Some(model)) => {
                self.intent
                    .wanted(now, dt, sol, self.reconfig.pose(), model.centroid())
            }
            _ => {
                self.intent.realised(Twist2::ZERO);
                return;
            }
        };
        if let Some(g) = wanted.reached {
            self.log_fault(
                None,
                None,
                format!("goal ({:.2}, {:.2}, {:.2}) reached", g.x, g.y, g.theta),
            );
        }
        self.detect
            .observe(self.reconfig.control(), self.discovery.roster());
        let measured = self.measurements();
        let gyros = self.gyros();
        let previous = self.intent.last_cmd();
        self.update_steer_probe(now);
        let Some(tick) = self
            .reconfig
            .step(wanted.twist, &measured, &gyros, previous, dt)
        else {
            return;
        };
        if let Some(o) = tick.outvoted {
            self.log_outvote(now, o, out);
        }
        self.intent.realised(tick.realised);
        self.send_setpoints(now, tick.demands, out);
        self.run_detectors(now, out);
    }

    /// What each wheel of the model measures now.
    pub(crate) fn measurements(&self) -> Vec<WheelMeasurement> {
        let roster = self.discovery.roster();
        self.model()
            .map(|m| m.wheels())
            .unwrap_or_default()
            .iter()
            .map(|w| match roster.get(&w.id) {
                Some(e) if e.online => {
                    e.state
                        .map_or(WheelMeasurement::default(), |s| WheelMeasurement {
                            heading: s.heading,
                            speed: s.speed,
                            valid: true,
                        })
                }
                _ => WheelMeasurement::default(),
            })
            .collect()
    }

    pub(crate) fn send_setpoints(
        &mut self,
        now: f64,
        demands: Vec<(WheelId, newheel_core::tick::WheelDemand)>,
        out: &mut Vec<BodyAction>,
    ) {
        self.seq += 1;
        let lifetime = self
            .cfg
            .setpoint_lifetime
            .clamp(SETPOINT_LIFETIME_S.min, SETPOINT_LIFETIME_S.max);
        let roster = self.discovery.roster();
        for (wheel, d) in demands {
            let instance = roster
                .get(&wheel)
                .map_or(InstanceId(0), |e| e.info.instance);
            let setpoint = WheelSetpoint {
                instance,
                body: self.cfg.instance,
                seq: self.seq,
                stamp: now,
                heading: d.heading,
                speed: d.speed,
                heading_rate: d.heading_rate,
                accel: d.accel,
                force: d.force,
                lifetime,
            };
            out.push(BodyAction::Setpoint { wheel, setpoint });
        }
    }

    /// Runs one control tick now, outside the period (after a command, so
    /// that its effect reaches the wheels at once).
    pub fn tick_now(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        self.now = now;
        self.tick(now, out);
    }
}

fn fetch_action(f: Fetch) -> BodyAction {
    BodyAction::FetchInfo {
        wheel: f.wheel,
        instance: f.instance,
        attempt: f.attempt,
        timeout_s: f.timeout_s,
        delay_s: f.delay_s,
    }
}

#[cfg(test)]
mod tests;
