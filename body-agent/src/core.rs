//! The body agent's logic as a synchronous state machine: events in,
//! actions out, time passed in (seconds of body time). The Zenoh shell
//! ([`crate::agent`]) and the simulator's fast mode both drive it.
//!
//! Every join, leave, loss, return, failure-flag change, mode change and
//! ejection calls [`BodyCore::reconfigure`], which rebuilds the model, the
//! mode and the control core from what the wheels advertise; nothing
//! restarts. Each tick runs planner → mode projection → IK → setpoints, and
//! integrates the forward-kinematics odometry.

use std::collections::VecDeque;

use newheel_core::refusals::RefusalLog;
use newheel_schemas::Refusals;
use newheel_schemas::bounds::{MAX_SEQ_JUMP, SETPOINT_LIFETIME_S};

use newheel_core::detect::{BodyDetection, BodyDetectorConfig, BodyDetectors, Observation};
use newheel_core::kinematics::{Odometry, WheelMeasurement, wheel_feedforward};
use newheel_core::model::{BodyParams, RobotModel};
use newheel_core::planner::{Planner, PlannerConfig, limit_speed, rate_limit};
use newheel_core::strategy::{ModeSolution, TerrainParams, solve_mode};
use newheel_core::tick::ControlCore;
use newheel_schemas::{
    CommandReply, DriveCommand, FailureKind, Fault, FaultDetection, InstanceId, ModeRequest,
    MotionMode, Pose2, RobotId, Twist2, Vec2, WheelId, WheelInfo, WheelSetpoint, WheelState,
};

use crate::detection::DetectionRecord;
use crate::roster::{Refusal, Roster};

/// How many fault-log entries the status keeps.
pub const FAULT_LOG_LEN: usize = 32;

/// A `cmd_vel` ticks the control at once (for teleop latency) unless the
/// last such extra tick is more recent than this, s; then as soon as this
/// much time has passed. At most 500 extra ticks a second however fast
/// `cmd_vel` arrives; teleop at its usual 10–100 Hz always acts at once.
pub const EXTRA_TICK_MIN_INTERVAL_S: f64 = 0.002;

/// Tuning of one body agent. SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct BodyConfig {
    /// The robot.
    pub robot: RobotId,
    /// This body agent's process: it goes into every setpoint, and wheels
    /// follow only the body whose token they see.
    pub instance: InstanceId,
    /// Control period, s (50 Hz).
    pub tick_period: f64,
    /// A wheel whose state is older than this many of its periods is lost.
    pub watchdog_periods: f64,
    /// Lifetime stamped on every setpoint, s, within
    /// [`SETPOINT_LIFETIME_S`] (the wheel grants no more than its own
    /// maximum either).
    pub setpoint_lifetime: f64,
    /// A `cmd_vel` twist older than this stops the robot, s.
    pub cmd_vel_timeout: f64,
    /// Body acceleration limits for teleop and drive commands, m/s².
    pub max_accel: f64,
    /// Body yaw acceleration limit for teleop and drive commands, rad/s².
    pub max_yaw_accel: f64,
    /// Largest accepted commanded speed, m/s: a drive or `cmd_vel` over it
    /// is refused. What the robot then does is further limited to the
    /// planner's `max_speed`, the body's speed limit in every mode.
    pub max_speed: f64,
    /// Largest accepted commanded yaw rate, rad/s (likewise limited to the
    /// planner's `max_yaw_rate`).
    pub max_yaw_rate: f64,
    /// Go-to planner tuning.
    pub planner: PlannerConfig,
    /// Ground assumed by the failure strategy.
    pub terrain: TerrainParams,
    /// Body mass properties.
    pub body: BodyParams,
    /// The body's failure detectors; `None` turns them off (wheels' own
    /// detections are still acted on).
    pub detection: Option<BodyDetectorConfig>,
    /// Eject a wheel as soon as the strategy recommends it (more drag than
    /// the others can carry, or no feasible motion with it).
    pub auto_eject: bool,
}

impl BodyConfig {
    /// Defaults for `robot`.
    pub fn new(robot: RobotId) -> Self {
        BodyConfig {
            robot,
            instance: InstanceId(1),
            tick_period: 0.02,
            watchdog_periods: 3.0,
            setpoint_lifetime: 0.25,
            cmd_vel_timeout: 0.5,
            max_accel: 1.0,
            max_yaw_accel: 3.0,
            max_speed: 5.0,
            max_yaw_rate: 10.0,
            planner: PlannerConfig::default(),
            terrain: TerrainParams::default(),
            body: BodyParams::default(),
            detection: Some(BodyDetectorConfig::default()),
            auto_eject: false,
        }
    }
}

/// An input to the body core.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyEvent {
    /// A wheel's liveliness token appeared.
    WheelAlive {
        /// The wheel.
        wheel: WheelId,
        /// Its process.
        instance: InstanceId,
    },
    /// A wheel's liveliness token vanished (graceful leave or crash).
    WheelGone {
        /// The wheel.
        wheel: WheelId,
        /// Its process.
        instance: InstanceId,
    },
    /// A wheel's info arrived.
    WheelInfo(WheelInfo),
    /// A wheel's state arrived.
    WheelState {
        /// The wheel.
        wheel: WheelId,
        /// The state.
        state: WheelState,
    },
    /// A teleop twist on `cmd_vel`.
    CmdVel(DriveCommand),
    /// Check for silent wheels now, between control ticks (the shell runs
    /// this every few ms so a frozen wheel is dropped close to its
    /// deadline).
    Watchdog,
    /// The control period elapsed.
    Tick,
}

/// What the shell must do.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyAction {
    /// Query this wheel instance's info.
    FetchInfo {
        /// The wheel.
        wheel: WheelId,
        /// The instance.
        instance: InstanceId,
    },
    /// Send a setpoint.
    Setpoint {
        /// The wheel.
        wheel: WheelId,
        /// The setpoint.
        setpoint: WheelSetpoint,
    },
    /// Ask the module's coupling to release it (an ejection).
    Release {
        /// The wheel.
        wheel: WheelId,
    },
    /// Something worth an info log line happened.
    Log(String),
    /// Something worth a warning happened (a refusal, a loss).
    Warn(String),
}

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

/// What the robot is doing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Motion {
    Idle,
    Goal,
    Drive { twist: Twist2, until: Option<f64> },
    CmdVel { twist: Twist2, at: f64 },
}

/// The body agent's state machine.
#[derive(Debug, Clone)]
pub struct BodyCore {
    pub(crate) cfg: BodyConfig,
    pub(crate) roster: Roster,
    pub(crate) control: Option<ControlCore>,
    pub(crate) request: ModeRequest,
    pub(crate) icr: Option<Vec2>,
    pub(crate) planner: Planner,
    pub(crate) goal: Option<Pose2>,
    pub(crate) goal_reached: bool,
    pub(crate) motion: Motion,
    pub(crate) odom: Odometry,
    /// Bumped on every reconfiguration: the shell publishes the status at
    /// once when it changes, so watchers see joins, losses and mode changes
    /// without waiting for the next periodic status.
    revision: u64,
    /// A `cmd_vel` came too soon after a tick to tick at once: when the
    /// shell should tick for it, s.
    extra_tick_at: Option<f64>,
    /// When the last extra tick for a `cmd_vel` ran, s.
    last_extra_tick: Option<f64>,
    pub(crate) twist: Twist2,
    pub(crate) last_cmd: Twist2,
    pub(crate) last_tick: Option<f64>,
    pub(crate) seq: u64,
    pub(crate) faults: VecDeque<Fault>,
    pub(crate) mode: MotionMode,
    pub(crate) now: f64,
    pub(crate) detectors: Option<BodyDetectors>,
    pub(crate) observations: Vec<Observation>,
    pub(crate) fired: Vec<BodyDetection>,
    pub(crate) detections: VecDeque<DetectionRecord>,
    /// What was refused from the network, by kind.
    pub(crate) refused: Refusals,
    /// Rate-limits the log lines of refusals.
    pub(crate) refusal_log: RefusalLog,
}

impl BodyCore {
    /// A body with no wheels yet.
    pub fn new(cfg: BodyConfig) -> Self {
        let planner = Planner::new(cfg.planner);
        BodyCore {
            cfg,
            roster: Roster::new(),
            control: None,
            request: ModeRequest::Auto,
            icr: None,
            planner,
            goal: None,
            goal_reached: false,
            motion: Motion::Idle,
            odom: Odometry::default(),
            revision: 0,
            extra_tick_at: None,
            last_extra_tick: None,
            twist: Twist2::ZERO,
            last_cmd: Twist2::ZERO,
            last_tick: None,
            seq: 0,
            faults: VecDeque::new(),
            mode: MotionMode::Immobile,
            now: 0.0,
            detectors: None,
            observations: Vec::new(),
            fired: Vec::new(),
            detections: VecDeque::new(),
            refused: Refusals::default(),
            refusal_log: RefusalLog::new(),
        }
    }

    /// Notes a refusal and warns, rate-limited.
    pub(crate) fn refuse(
        &mut self,
        kind: RefusalKind,
        why: impl std::fmt::Display,
        out: &mut Vec<BodyAction>,
    ) {
        let counter = kind.counter(&mut self.refused);
        *counter = counter.saturating_add(1);
        if let Some(line) = self.refusal_log.note(self.now, kind.what(), why) {
            out.push(BodyAction::Warn(line));
        }
    }

    /// What was refused from the network so far.
    pub fn refused(&self) -> Refusals {
        self.refused
    }

    /// The configuration.
    pub fn config(&self) -> &BodyConfig {
        &self.cfg
    }

    /// The model in use, if any wheel is.
    pub fn model(&self) -> Option<&RobotModel> {
        self.control.as_ref().map(ControlCore::model)
    }

    /// The mode solution in use.
    pub fn solution(&self) -> Option<&ModeSolution> {
        self.control.as_ref().map(ControlCore::solution)
    }

    /// The odometry pose.
    pub fn pose(&self) -> Pose2 {
        self.odom.pose
    }

    /// Resets the odometry to `pose` (the simulator's start pose).
    pub fn set_pose(&mut self, pose: Pose2) {
        self.odom = Odometry::at(pose);
    }

    pub(crate) fn log_fault(
        &mut self,
        wheel: Option<WheelId>,
        kind: Option<FailureKind>,
        message: String,
    ) {
        self.log_fault_with(wheel, kind, message, None);
    }

    pub(crate) fn log_fault_with(
        &mut self,
        wheel: Option<WheelId>,
        kind: Option<FailureKind>,
        message: String,
        detection: Option<FaultDetection>,
    ) {
        if self.faults.len() == FAULT_LOG_LEN {
            self.faults.pop_front();
        }
        self.faults.push_back(Fault {
            t: self.now,
            wheel,
            kind,
            message,
            detection,
        });
    }

    /// Handles one event at body time `now` s, appending actions to `out`.
    pub fn handle(&mut self, now: f64, event: BodyEvent, out: &mut Vec<BodyAction>) {
        self.now = now;
        match event {
            BodyEvent::WheelAlive { wheel, instance } => {
                if self.roster.token_put(&wheel, instance) {
                    out.push(BodyAction::FetchInfo { wheel, instance });
                }
            }
            BodyEvent::WheelGone { wheel, instance } => {
                let (removed, next) = self.roster.token_delete(&wheel, instance);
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
                if let Some(instance) = next {
                    out.push(BodyAction::FetchInfo { wheel, instance });
                }
            }
            BodyEvent::WheelInfo(info) => self.on_info(info, out),
            BodyEvent::WheelState { wheel, state } => self.on_state(wheel, state, out),
            BodyEvent::CmdVel(d) => {
                if self.check_drive(&d).is_ok() {
                    self.goal = None;
                    self.goal_reached = false;
                    self.motion = Motion::CmdVel {
                        twist: d.twist(),
                        at: now,
                    };
                    // Teleop latency: act at once rather than at the next
                    // periodic tick, but at most every
                    // EXTRA_TICK_MIN_INTERVAL_S, so a flood of cmd_vel
                    // cannot turn into a flood of setpoints.
                    match self.last_extra_tick {
                        Some(t) if now - t < EXTRA_TICK_MIN_INTERVAL_S => {
                            // Too soon after the last extra tick: tick as
                            // soon as allowed instead (the shell arms a
                            // timer for it).
                            self.extra_tick_at = Some(t + EXTRA_TICK_MIN_INTERVAL_S);
                        }
                        _ => {
                            self.last_extra_tick = Some(now);
                            self.tick(now, out);
                        }
                    }
                } else if let Err(CommandReply::Error { reason, .. }) = self.check_drive(&d) {
                    self.refuse(RefusalKind::CmdVel, reason, out);
                }
            }
            BodyEvent::Tick => self.tick(now, out),
            BodyEvent::Watchdog => self.watchdog(now, out),
        }
    }

    fn on_info(&mut self, info: WheelInfo, out: &mut Vec<BodyAction>) {
        let id = info.id.clone();
        match self.roster.check(&self.cfg.robot, &self.cfg.body, &info) {
            Ok(()) => {
                let known = self.roster.get(&id).is_some();
                let detections = info.detections.clone();
                let changed = self.roster.admit(info, self.now);
                if !known {
                    out.push(BodyAction::Log(format!("{id}: joined")));
                    self.log_fault(Some(id.clone()), None, format!("{id} joined"));
                }
                if changed {
                    let before = self.mode;
                    self.reconfigure(
                        out,
                        &format!("{id} {}", if known { "changed" } else { "joined" }),
                    );
                    let a = self.adaptation(&id, before);
                    if let Some(e) = self.roster.get_mut(&id) {
                        e.adaptation = Some(a);
                    }
                }
                if !detections.is_empty() {
                    self.log_wheel_detections(&id, &detections, out);
                }
            }
            Err(Refusal::Stale) => {}
            Err(r) => {
                let first = !self.faults.iter().any(|f| {
                    f.wheel.as_ref() == Some(&id) && f.message.starts_with("announcement refused")
                });
                if first {
                    self.log_fault(Some(id.clone()), None, format!("announcement refused: {r}"));
                }
                self.refuse(RefusalKind::Announcement, format_args!("{id}: {r}"), out);
            }
        }
    }

    fn on_state(&mut self, wheel: WheelId, state: WheelState, out: &mut Vec<BodyAction>) {
        let now = self.now;
        let Some(e) = self.roster.get_mut(&wheel) else {
            return;
        };
        if state.instance != e.info.instance {
            // A refused duplicate, or a previous process: counted, not
            // logged (the refused announcement was).
            self.refused.states = self.refused.states.saturating_add(1);
            return;
        }
        // Fix (forged-state lock-out): states were ordered by seq and
        // stamp, so three forged states with seq 2^63 and stamp 1e300 made
        // the body drop every later real state for good. Order is by seq
        // alone, a jump far ahead is refused without moving the order, and
        // once the newest accepted state is older than the watchdog's
        // limit any valid state starts a new stream.
        let expired = now - e.heard_at > self.cfg.watchdog_periods * e.state_period();
        if let Some(last) = e.state.filter(|_| !expired) {
            let why = if state.seq <= last.seq {
                Some(format!(
                    "{wheel}: seq {} is not after {} (reordered, repeated or forged)",
                    state.seq, last.seq
                ))
            } else if state.seq - last.seq > MAX_SEQ_JUMP {
                Some(format!(
                    "{wheel}: seq {} jumps more than {MAX_SEQ_JUMP} past {} (forged or corrupt)",
                    state.seq, last.seq
                ))
            } else {
                None
            };
            if let Some(why) = why {
                self.refuse(RefusalKind::State, why, out);
                return;
            }
        }
        let fetch = state.info_rev != e.info.rev;
        let flags_changed = state.failures != e.info.failures;
        if flags_changed {
            e.info.failures = state.failures;
        }
        e.state = Some(state);
        e.heard_at = now;
        let back = !e.online;
        e.online = true;
        let instance = e.info.instance;
        if fetch {
            out.push(BodyAction::FetchInfo {
                wheel: wheel.clone(),
                instance,
            });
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
        }
        if back || flags_changed {
            let before = self.mode;
            self.reconfigure(
                out,
                &format!("{wheel} {}", if back { "back" } else { "flags changed" }),
            );
            if flags_changed {
                let a = self.adaptation(&wheel, before);
                if let Some(e) = self.roster.get_mut(&wheel) {
                    e.adaptation = Some(a);
                }
            }
        }
    }

    /// Rebuilds the model, the mode and the control core from the roster.
    pub fn reconfigure(&mut self, out: &mut Vec<BodyAction>, reason: &str) {
        self.revision = self.revision.wrapping_add(1);
        let wheels = self.roster.model_wheels();
        let old_mode = self.mode;
        let old_n = self.model().map_or(0, RobotModel::len);
        if wheels.is_empty() {
            self.control = None;
            self.mode = MotionMode::Immobile;
            self.reset_detectors();
            out.push(BodyAction::Log(format!(
                "reconfigured ({reason}): no wheels"
            )));
            if old_n > 0 {
                self.log_fault(None, None, format!("no wheels left ({reason})"));
            }
            self.abandon_motion();
            return;
        }
        let model = match RobotModel::new(self.cfg.robot.clone(), self.cfg.body.clone(), wheels) {
            Ok(m) => m,
            Err(e) => {
                out.push(BodyAction::Warn(format!(
                    "reconfiguration ({reason}) refused: {e}; keeping the old model"
                )));
                return;
            }
        };
        let solution = match solve_mode(&model, self.request, self.icr, self.cfg.terrain) {
            Ok(s) => s,
            Err(e) => {
                out.push(BodyAction::Warn(format!(
                    "mode {} no longer applies ({e}); falling back to auto",
                    self.request.as_str()
                )));
                self.request = ModeRequest::Auto;
                self.icr = None;
                match solve_mode(&model, ModeRequest::Auto, None, self.cfg.terrain) {
                    Ok(s) => s,
                    Err(e) => {
                        out.push(BodyAction::Warn(format!("auto mode failed: {e}")));
                        return;
                    }
                }
            }
        };
        let headings: Vec<f64> = model
            .wheels()
            .iter()
            .map(|w| {
                self.roster
                    .get(&w.id)
                    .and_then(|e| e.state)
                    .map_or(f64::NAN, |s| s.heading)
            })
            .collect();
        self.mode = solution.mode;
        let dof = solution.dof();
        if dof == 0 {
            self.abandon_motion();
        }
        let eject: Vec<String> = solution.eject.iter().map(|(w, _)| w.to_string()).collect();
        let mut control = ControlCore::new(model, solution, self.cfg.terrain);
        control.ik_mut().set_last_headings(&headings);
        let n = control.model().len();
        self.control = Some(control);
        let summary = format!(
            "reconfigured ({reason}): {old_n} -> {n} wheels, mode {} ({dof} DOF){}",
            self.mode.as_str(),
            if eject.is_empty() {
                String::new()
            } else {
                format!(", eject recommended: {}", eject.join(", "))
            }
        );
        if old_mode != self.mode || old_n != n || !eject.is_empty() {
            self.log_fault(None, None, summary.clone());
        }
        out.push(BodyAction::Log(summary));
        self.reset_detectors();
        if self.auto_eject(out) {
            self.reconfigure(out, "auto-ejection");
        }
    }

    /// The robot cannot move: a goal or a drive is dropped rather than
    /// resumed, unasked, when wheels come back.
    fn abandon_motion(&mut self) {
        if let Some(g) = self.goal.take() {
            self.log_fault(
                None,
                None,
                format!(
                    "goal ({:.2}, {:.2}, {:.2}) abandoned: the robot is immobile",
                    g.x, g.y, g.theta
                ),
            );
        }
        self.goal_reached = false;
        self.motion = Motion::Idle;
    }

    fn watchdog(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        let limit = self.cfg.watchdog_periods;
        let mut lost = Vec::new();
        for e in self.roster.entries_mut() {
            if e.online && now - e.heard_at > limit * e.state_period() {
                e.online = false;
                lost.push((e.info.id.clone(), now - e.heard_at));
            }
        }
        for (id, silent) in lost {
            out.push(BodyAction::Warn(format!(
                "{id}: lost (no state for {:.0} ms)",
                silent * 1e3
            )));
            self.log_fault(
                Some(id.clone()),
                None,
                format!("{id} lost: no state for {:.0} ms", silent * 1e3),
            );
            self.reconfigure(out, &format!("{id} lost"));
        }
    }

    /// The twist to realise this tick, within the body's speed limit.
    fn wanted_twist(&mut self, now: f64, dt: f64) -> Twist2 {
        let Some(control) = self.control.as_ref() else {
            return Twist2::ZERO;
        };
        let centroid = control.model().centroid();
        let wanted = self.motion_twist(now, dt);
        // Fix (far ICR twice the speed limit): with an ICR of 1e300 (now
        // refused beyond 1e4 m) the projected twist moved the robot at the
        // wheels' own limit, twice the body's. The body's limit now holds
        // after projection, whatever the mode and the centre.
        limit_speed(
            wanted,
            centroid,
            self.cfg.planner.max_speed,
            self.cfg.planner.max_yaw_rate,
        )
    }

    fn motion_twist(&mut self, now: f64, dt: f64) -> Twist2 {
        let Some(sol) = self.control.as_ref().map(ControlCore::solution) else {
            return Twist2::ZERO;
        };
        let sol = sol.clone();
        let limited = |last: Twist2, t: Twist2, cfg: &BodyConfig| {
            rate_limit(last, t, cfg.max_accel, cfg.max_yaw_accel, dt)
        };
        match self.motion {
            Motion::Idle => limited(self.last_cmd, Twist2::ZERO, &self.cfg),
            Motion::Goal => match self.goal {
                Some(goal) => {
                    let step = self.planner.step(self.odom.pose, goal, &sol, dt);
                    if step.reached() {
                        self.goal_reached = true;
                        self.motion = Motion::Idle;
                        self.log_fault(
                            None,
                            None,
                            format!(
                                "goal ({:.2}, {:.2}, {:.2}) reached",
                                goal.x, goal.y, goal.theta
                            ),
                        );
                    }
                    step.twist
                }
                None => Twist2::ZERO,
            },
            Motion::Drive { twist, until } => {
                if until.is_some_and(|u| now >= u) {
                    self.motion = Motion::Idle;
                    limited(self.last_cmd, Twist2::ZERO, &self.cfg)
                } else {
                    limited(self.last_cmd, sol.command_twist(twist, None), &self.cfg)
                }
            }
            Motion::CmdVel { twist, at } => {
                if now - at > self.cfg.cmd_vel_timeout {
                    self.motion = Motion::Idle;
                    limited(self.last_cmd, Twist2::ZERO, &self.cfg)
                } else {
                    limited(self.last_cmd, sol.command_twist(twist, None), &self.cfg)
                }
            }
        }
    }

    fn tick(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        let dt = match self.last_tick {
            Some(t) if now > t => (now - t).min(0.1),
            Some(_) => return,
            None => 0.0,
        };
        self.last_tick = Some(now);
        if self.extra_tick_at.take().is_some() {
            self.last_extra_tick = Some(now);
        }
        self.watchdog(now, out);
        let wanted = self.wanted_twist(now, dt);
        self.observe();
        let lifetime = self
            .cfg
            .setpoint_lifetime
            .clamp(SETPOINT_LIFETIME_S.min, SETPOINT_LIFETIME_S.max);
        let Some(control) = self.control.as_mut() else {
            self.last_cmd = Twist2::ZERO;
            return;
        };
        let measured: Vec<WheelMeasurement> = control
            .model()
            .wheels()
            .iter()
            .map(|w| match self.roster.get(&w.id) {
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
            .collect();
        let result = control.tick(wanted, &measured);
        let realised = result.ik.twist;
        if result.fk.used > 0 {
            self.twist = result.fk.twist;
            self.odom.integrate(result.fk.twist, dt);
        }
        if matches!(self.motion, Motion::Goal) {
            self.planner.set_last(realised);
        }
        let dtwist = if dt > 0.0 {
            Twist2 {
                vx: (realised.vx - self.last_cmd.vx) / dt,
                vy: (realised.vy - self.last_cmd.vy) / dt,
                wz: (realised.wz - self.last_cmd.wz) / dt,
            }
        } else {
            Twist2::ZERO
        };
        self.last_cmd = realised;
        self.seq += 1;
        let seq = self.seq;
        let instances: std::collections::HashMap<WheelId, InstanceId> = self
            .roster
            .entries()
            .map(|e| (e.info.id.clone(), e.info.instance))
            .collect();
        let body = self.cfg.instance;
        let targets: Vec<(WheelId, WheelSetpoint)> = result
            .model
            .wheels()
            .iter()
            .zip(&result.ik.wheels)
            .zip(result.forces)
            .map(|((w, t), force)| {
                let ff = wheel_feedforward(realised, dtwist, w.mount.x, w.mount.y, t.flipped);
                (
                    w.id.clone(),
                    WheelSetpoint {
                        instance: instances.get(&w.id).copied().unwrap_or(InstanceId(0)),
                        body,
                        seq,
                        stamp: now,
                        heading: t.heading,
                        speed: t.speed,
                        heading_rate: if w.can_steer() { ff.heading_rate } else { 0.0 },
                        accel: if w.can_drive() { ff.accel } else { 0.0 },
                        force: *force,
                        lifetime,
                    },
                )
            })
            .collect();
        for (wheel, setpoint) in targets {
            out.push(BodyAction::Setpoint { wheel, setpoint });
        }
        self.run_detectors(now, out);
    }

    /// When the shell should run an extra tick for a `cmd_vel` that came
    /// too soon after the last one, s (`None`: nothing pending). Ticking
    /// (with [`BodyEvent::Tick`]) clears it.
    pub fn extra_tick_at(&self) -> Option<f64> {
        self.extra_tick_at
    }

    /// How many times the body has reconfigured (wraps).
    pub fn revision(&self) -> u64 {
        self.revision
    }

    /// Runs one control tick now, outside the period (after a command, so
    /// that its effect reaches the wheels at once).
    pub fn tick_now(&mut self, now: f64, out: &mut Vec<BodyAction>) {
        self.now = now;
        self.tick(now, out);
    }
}
