//! The body and wheel state machines stepped together in one process, with
//! no network: discovery, reconfiguration, commands, the watchdog. The
//! same wiring the simulator's fast mode uses.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashSet;

use newheel_body_agent::{BodyAction, BodyConfig, BodyCore, BodyEvent};
use newheel_schemas::{
    Command, CommandReply, Coupling, DriveCommand, ErrorCode, FailCommand, FailureKind,
    GotoCommand, InstanceId, ModeCommand, ModeRequest, MotionMode, Mount, RobotId, SensorReading,
    WheelCommand, WheelId, WheelLimits,
};
use newheel_wheel_agent::core::{WheelAction, WheelCore, WheelCoreConfig, WheelEvent};
use newheel_wheel_agent::hardware::{Hardware, IdealHardware};

struct Module {
    core: WheelCore,
    hw: IdealHardware,
    /// Deliver this module's states to the body (false = frozen).
    talking: bool,
    /// The sensors stopped updating: this reading repeats.
    stale: Option<SensorReading>,
}

struct World {
    body: BodyCore,
    modules: Vec<Module>,
    t: f64,
    dt: f64,
    body_out: Vec<BodyAction>,
}

fn robot() -> RobotId {
    RobotId::new("r1").unwrap()
}

const SQUARE: [(f64, f64); 4] = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)];

impl World {
    fn new() -> Self {
        World {
            body: BodyCore::new(BodyConfig::new(robot())),
            modules: Vec::new(),
            t: 0.0,
            dt: 0.02,
            body_out: Vec::new(),
        }
    }

    fn plug(&mut self, id: &str, x: f64, y: f64) {
        let cfg = WheelCoreConfig::new(
            WheelId::new(id).unwrap(),
            InstanceId(self.modules.len() as u64 + 1),
            WheelLimits::default(),
        );
        let mut m = Module {
            core: WheelCore::new(cfg),
            hw: IdealHardware::new(WheelLimits::default()),
            talking: true,
            stale: None,
        };
        let mut acts = Vec::new();
        m.core.handle(
            self.t,
            WheelEvent::Coupling(Coupling {
                robot: Some(robot()),
                mount: Mount { x, y, yaw: 0.0 },
            }),
            &mut acts,
        );
        self.modules.push(m);
        let i = self.modules.len() - 1;
        self.route_wheel(i, acts);
    }

    fn unplug(&mut self, id: &str) {
        let i = self.index(id);
        let mut acts = Vec::new();
        self.modules[i].core.handle(
            self.t,
            WheelEvent::Coupling(Coupling {
                robot: None,
                mount: Mount::default(),
            }),
            &mut acts,
        );
        self.route_wheel(i, acts);
    }

    fn index(&self, id: &str) -> usize {
        self.modules
            .iter()
            .position(|m| m.core.id().as_str() == id)
            .unwrap()
    }

    fn route_wheel(&mut self, i: usize, acts: Vec<WheelAction>) {
        let t = self.t;
        let mut joined = false;
        for a in acts {
            match a {
                WheelAction::Warn(_) => {}
                WheelAction::Join { info, .. } => {
                    joined = true;
                    self.body.handle(
                        t,
                        BodyEvent::WheelAlive {
                            wheel: info.id.clone(),
                            instance: info.instance,
                        },
                        &mut self.body_out,
                    );
                }
                WheelAction::Leave { .. } => {
                    let id = self.modules[i].core.id().clone();
                    let inst = self.modules[i].core.config().instance;
                    self.body.handle(
                        t,
                        BodyEvent::WheelGone {
                            wheel: id,
                            instance: inst,
                        },
                        &mut self.body_out,
                    );
                }
                WheelAction::Actuate(cmd) => self.modules[i].hw.write(&cmd, t),
                WheelAction::PublishState { state, .. } => {
                    if self.modules[i].talking {
                        let wheel = self.modules[i].core.id().clone();
                        self.body.handle(
                            t,
                            BodyEvent::WheelState { wheel, state },
                            &mut self.body_out,
                        );
                    }
                }
                WheelAction::UpdateInfo(_) => {}
            }
        }
        if joined {
            let body = self.body.config().instance;
            let mut acts = Vec::new();
            self.modules[i]
                .core
                .handle(t, WheelEvent::BodyAlive(body), &mut acts);
            self.route_wheel(i, acts);
        }
        self.route_body();
    }

    fn route_body(&mut self) {
        while !self.body_out.is_empty() {
            let acts: Vec<BodyAction> = std::mem::take(&mut self.body_out);
            for a in acts {
                match a {
                    BodyAction::FetchInfo { wheel, .. } => {
                        if let Some(info) = self
                            .modules
                            .iter()
                            .find(|m| m.core.id() == &wheel)
                            .and_then(|m| m.core.info())
                        {
                            self.body.handle(
                                self.t,
                                BodyEvent::WheelInfo(info),
                                &mut self.body_out,
                            );
                        }
                    }
                    BodyAction::Setpoint { wheel, setpoint } => {
                        if let Some(i) = self.modules.iter().position(|m| m.core.id() == &wheel) {
                            let mut acts = Vec::new();
                            self.modules[i].core.handle(
                                self.t,
                                WheelEvent::Setpoint(setpoint),
                                &mut acts,
                            );
                            for act in acts {
                                if let WheelAction::Actuate(cmd) = act {
                                    self.modules[i].hw.write(&cmd, self.t);
                                }
                            }
                        }
                    }
                    BodyAction::Log(_) | BodyAction::Warn(_) | BodyAction::Release { .. } => {}
                }
            }
        }
    }

    fn step(&mut self) {
        self.t += self.dt;
        for i in 0..self.modules.len() {
            let fresh = self.modules[i].hw.read(self.t);
            let s = self.modules[i].stale.unwrap_or(fresh);
            let mut acts = Vec::new();
            self.modules[i]
                .core
                .handle(self.t, WheelEvent::Sensors(s), &mut acts);
            self.route_wheel(i, acts);
        }
        self.body
            .handle(self.t, BodyEvent::Tick, &mut self.body_out);
        self.route_body();
    }

    fn run_for(&mut self, secs: f64) {
        let n = (secs / self.dt).round() as usize;
        for _ in 0..n {
            self.step();
        }
    }

    fn command(&mut self, cmd: Command) -> CommandReply {
        let r = self.body.command(self.t, cmd, &mut self.body_out);
        self.route_body();
        r
    }

    fn wheels_in_model(&self) -> HashSet<String> {
        self.body
            .model()
            .map(|m| m.wheels().iter().map(|w| w.id.to_string()).collect())
            .unwrap_or_default()
    }

    fn square() -> Self {
        let mut w = World::new();
        for (k, (x, y)) in SQUARE.iter().enumerate() {
            w.plug(&format!("w{}", k + 1), *x, *y);
        }
        w.run_for(0.2);
        w
    }
}

fn goto(x: f64, y: f64, theta: f64) -> Command {
    Command::Goto(GotoCommand { x, y, theta })
}

fn wheel(id: &str) -> WheelId {
    WheelId::new(id).unwrap()
}

#[test]
fn four_wheels_join_and_the_robot_reaches_a_goal() {
    let mut w = World::square();
    assert_eq!(w.wheels_in_model().len(), 4);
    assert_eq!(w.body.solution().unwrap().mode, MotionMode::Omni);
    let mount = w.body.model().unwrap().wheel(&wheel("w2")).unwrap().mount;
    assert_eq!((mount.x, mount.y), (-0.3, 0.3));
    assert!(matches!(
        w.command(goto(1.0, 0.5, 1.0)),
        CommandReply::Ack { .. }
    ));
    for _ in 0..1500 {
        w.step();
        if w.body.status(w.t).goal_reached {
            break;
        }
    }
    let s = w.body.status(w.t);
    assert!(s.goal_reached, "pose {:?}", s.pose);
    assert!((s.pose.x - 1.0).hypot(s.pose.y - 0.5) < 0.05);
}

#[test]
fn reconfigures_on_join_leave_failure_and_ejection() {
    let mut w = World::square();
    w.plug("w5", 0.0, 0.45);
    w.run_for(0.1);
    assert_eq!(w.wheels_in_model().len(), 5);
    w.unplug("w5");
    w.run_for(0.1);
    assert_eq!(w.wheels_in_model().len(), 4);
    let r = w.command(Command::Fail(FailCommand {
        wheel: wheel("w3"),
        kind: FailureKind::Steer,
    }));
    assert!(matches!(r, CommandReply::Ack { .. }), "{r:?}");
    assert_eq!(w.body.solution().unwrap().mode, MotionMode::Ackermann);
    w.command(Command::Repair(WheelCommand { wheel: wheel("w3") }));
    assert_eq!(w.body.solution().unwrap().mode, MotionMode::Omni);
    w.command(Command::Eject(WheelCommand { wheel: wheel("w1") }));
    assert_eq!(w.wheels_in_model().len(), 3);
    assert!(w.body.status(w.t).ejected.contains(&wheel("w1")));
    // The ejected wheel gets no more setpoints: it goes to holding.
    w.run_for(0.5);
    let i = w.index("w1");
    let s = w.modules[i].hw.read(w.t);
    assert!(s.wheel_speed.abs() < 1e-3);
}

#[test]
fn a_wheel_whose_sensors_freeze_flags_itself_and_the_body_logs_the_evidence() {
    let mut w = World::square();
    w.command(goto(2.0, 0.0, 0.0));
    w.run_for(1.0);
    let t = w.t;
    w.modules[1].stale = Some(w.modules[1].hw.read(t));
    w.run_for(0.3);
    let s = w.body.status(w.t);
    let w2 = s.wheels.iter().find(|x| x.id.as_str() == "w2").unwrap();
    assert!(w2.steer_failed && w2.drive_failed, "{w2:?}");
    let fault = s
        .faults
        .iter()
        .find(|f| f.detection.is_some())
        .expect("a detection in the faults");
    let d = fault.detection.unwrap();
    assert_eq!(fault.wheel.as_ref().map(|x| x.as_str()), Some("w2"));
    assert_eq!(fault.kind, Some(FailureKind::Both));
    assert_eq!(d.by, newheel_schemas::DetectedBy::Wheel);
    assert_eq!(
        d.evidence.detector,
        newheel_schemas::Detector::SensorDropout
    );
    assert!(d.evidence.value > d.evidence.threshold);
    assert_eq!(d.action.mode_before, MotionMode::Omni);
    assert_eq!(d.action.mode_after, MotionMode::DeadDrag);
    // What `newheel status --watch` prints: the evidence and the action.
    assert!(
        fault.message.contains("sensor_dropout") && fault.message.contains("omni -> dead_drag"),
        "{}",
        fault.message
    );
    // Logged once, however many states and infos follow.
    w.run_for(0.5);
    let n = w
        .body
        .status(w.t)
        .faults
        .iter()
        .filter(|f| f.detection.is_some())
        .count();
    assert_eq!(n, 1);
    assert_eq!(w.body.detections().count(), 1);
}

#[test]
fn keeps_driving_through_a_failure_mid_run() {
    let mut w = World::square();
    w.command(goto(1.5, 0.0, 0.0));
    w.run_for(1.0);
    w.command(Command::Fail(FailCommand {
        wheel: wheel("w2"),
        kind: FailureKind::Steer,
    }));
    // The goal survives the mode change: re-issue is not needed.
    assert_eq!(w.body.solution().unwrap().mode, MotionMode::Ackermann);
    for _ in 0..3000 {
        w.step();
        if w.body.status(w.t).goal_reached {
            break;
        }
    }
    let s = w.body.status(w.t);
    assert!(s.goal_reached, "{:?}", s.pose);
}

#[test]
fn watchdog_drops_a_silent_wheel_and_takes_it_back() {
    let mut w = World::square();
    let i = w.index("w4");
    w.modules[i].talking = false;
    // 3 periods of 20 ms, checked every 20 ms tick: lost within 80 ms.
    w.run_for(0.08);
    assert_eq!(
        w.wheels_in_model().len(),
        3,
        "lost within 3 periods + a tick"
    );
    w.modules[i].talking = true;
    w.run_for(0.04);
    assert_eq!(w.wheels_in_model().len(), 4);
}

#[test]
fn bad_commands_are_refused_and_change_nothing() {
    let mut w = World::square();
    w.command(Command::Drive(DriveCommand {
        vx: 0.2,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    }));
    w.run_for(0.2);
    let before_mode = w.body.solution().unwrap().mode;
    let bad = [
        (
            Command::Drive(DriveCommand {
                vx: f64::NAN,
                vy: 0.0,
                wz: 0.0,
                duration: None,
            }),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Drive(DriveCommand {
                vx: 50.0,
                vy: 0.0,
                wz: 0.0,
                duration: None,
            }),
            ErrorCode::OutOfRange,
        ),
        (goto(f64::INFINITY, 0.0, 0.0), ErrorCode::OutOfRange),
        (
            Command::Fail(FailCommand {
                wheel: wheel("nope"),
                kind: FailureKind::Drive,
            }),
            ErrorCode::UnknownWheel,
        ),
        (
            Command::Mode(ModeCommand {
                mode: ModeRequest::Omni,
                icr: Some(newheel_schemas::Vec2 {
                    x: f64::NAN,
                    y: 0.0,
                }),
            }),
            ErrorCode::OutOfRange,
        ),
    ];
    for (cmd, code) in bad {
        let r = w.command(cmd.clone());
        assert!(
            matches!(&r, CommandReply::Error { code: c, .. } if *c == code),
            "{cmd:?} -> {r:?}"
        );
    }
    assert_eq!(w.body.solution().unwrap().mode, before_mode);
    // Still driving the accepted twist.
    w.run_for(0.2);
    assert!(w.body.status(w.t).twist.vx > 0.15);
}

/// Regression: a `cmd_vel` waited for the next periodic tick (up to one
/// control period, 20 ms) before any wheel heard of it. It now ticks at
/// once, or as soon as 2 ms have passed since the last tick, never more
/// often however fast `cmd_vel` comes.
#[test]
fn cmd_vel_acts_at_once_but_a_flood_does_not_flood_setpoints() {
    let mut w = World::square();
    let drive = |vx: f64| DriveCommand {
        vx,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    };
    // Half a period after the last tick: setpoints go out at once.
    w.t += 0.01;
    let mut out = Vec::new();
    w.body.handle(w.t, BodyEvent::CmdVel(drive(0.2)), &mut out);
    let setpoints = |out: &[BodyAction]| {
        out.iter()
            .filter(|a| matches!(a, BodyAction::Setpoint { .. }))
            .count()
    };
    assert_eq!(setpoints(&out), 4, "{out:?}");
    // 1 ms later: accepted, but no extra tick yet: one is due 2 ms after
    // the last.
    out.clear();
    w.body
        .handle(w.t + 0.001, BodyEvent::CmdVel(drive(0.3)), &mut out);
    assert_eq!(setpoints(&out), 0, "{out:?}");
    let due = w.body.extra_tick_at().expect("an extra tick is due");
    assert!((due - (w.t + 0.002)).abs() < 1e-12, "{due}");
    w.body.handle(due, BodyEvent::Tick, &mut out);
    assert_eq!(setpoints(&out), 4, "{out:?}");
    assert_eq!(w.body.extra_tick_at(), None);
    w.t = due;
    // 2 ms after that tick: at once again.
    out.clear();
    w.body
        .handle(w.t + 0.0021, BodyEvent::CmdVel(drive(0.4)), &mut out);
    assert_eq!(setpoints(&out), 4, "{out:?}");
    // Right after a periodic tick, teleop still acts at once: only extra
    // ticks are rate-bound.
    w.t += 0.1;
    w.step();
    out.clear();
    w.body
        .handle(w.t + 0.0001, BodyEvent::CmdVel(drive(0.2)), &mut out);
    assert_eq!(setpoints(&out), 4, "{out:?}");
}

/// The boundary cases `bad_commands_are_refused_and_change_nothing` does not
/// cover: yaw rate and duration bounds, infinities, a pose or goal out of
/// range, unknown wheels for repair and eject, and the `cmd_vel` stream
/// (no reply there: a logged refusal, and the accepted twist stays).
#[test]
fn more_out_of_range_inputs_are_refused_and_change_nothing() {
    let mut w = World::square();
    let d = |vx: f64, vy: f64, wz: f64, duration: Option<f64>| DriveCommand {
        vx,
        vy,
        wz,
        duration,
    };
    w.command(Command::Drive(d(0.2, 0.0, 0.0, None)));
    w.run_for(0.2);
    let before = w.body.status(w.t);
    let bad = [
        (
            Command::Drive(d(0.0, f64::NEG_INFINITY, 0.0, None)),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Drive(d(0.0, 0.0, 1e3, None)),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Drive(d(0.0, 0.0, f64::NAN, None)),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Drive(d(0.1, 0.0, 0.0, Some(-1.0))),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Drive(d(0.1, 0.0, 0.0, Some(0.0))),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Drive(d(0.1, 0.0, 0.0, Some(f64::INFINITY))),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Drive(d(0.1, 0.0, 0.0, Some(1e9))),
            ErrorCode::OutOfRange,
        ),
        (goto(0.0, f64::NAN, 0.0), ErrorCode::OutOfRange),
        (goto(1e9, 0.0, 0.0), ErrorCode::OutOfRange),
        (
            Command::SetPose(newheel_schemas::Pose2 {
                x: 0.0,
                y: 0.0,
                theta: f64::NAN,
            }),
            ErrorCode::OutOfRange,
        ),
        (
            Command::Repair(WheelCommand {
                wheel: wheel("w42"),
            }),
            ErrorCode::UnknownWheel,
        ),
        (
            Command::Eject(WheelCommand {
                wheel: wheel("w42"),
            }),
            ErrorCode::UnknownWheel,
        ),
    ];
    for (cmd, code) in bad {
        let r = w.command(cmd.clone());
        assert!(
            matches!(&r, CommandReply::Error { code: c, .. } if *c == code),
            "{cmd:?} -> {r:?}"
        );
    }
    // An unknown wheel's refusal names the wheels there are.
    let r = w.command(Command::Eject(WheelCommand {
        wheel: wheel("w42"),
    }));
    assert!(
        matches!(&r, CommandReply::Error { reason, .. } if reason.contains("w1")),
        "{r:?}"
    );
    // Bad cmd_vel twists: each is counted, the first logged (the rest
    // within the second are rate-limited), none replaces the twist.
    let refused_before = w.body.refused().cmd_vel;
    let mut warned = 0;
    for bad in [
        d(f64::NAN, 0.0, 0.0, None),
        d(f64::INFINITY, 0.0, 0.0, None),
        d(50.0, 0.0, 0.0, None),
        d(0.0, 0.0, -1e3, None),
    ] {
        let mut out = Vec::new();
        w.body.handle(w.t, BodyEvent::CmdVel(bad), &mut out);
        warned += out
            .iter()
            .filter(|a| matches!(a, BodyAction::Warn(m) if m.contains("refused cmd_vel twists")))
            .count();
    }
    assert_eq!(warned, 1, "one line, then rate-limited");
    assert_eq!(w.body.refused().cmd_vel, refused_before + 4);
    w.run_for(0.2);
    let after = w.body.status(w.t);
    assert_eq!(after.mode, before.mode);
    assert_eq!(after.ejected, before.ejected);
    assert_eq!(w.wheels_in_model().len(), 4);
    assert!(after.pose.x > before.pose.x, "still driving forward");
    assert!((after.twist.vx - 0.2).abs() < 0.05, "{:?}", after.twist);
}

/// Regression (forged-state lock-out): three states carrying w1's admitted
/// instance, seq 2^63 and a stamp far ahead made the body drop every later
/// real state of w1, which then counted as lost for good. They are refused
/// (seq jump) without moving the order, and w1 stays online and followed.
#[test]
fn forged_state_lockout_far_jumps_are_refused_and_the_real_stream_goes_on() {
    let mut w = World::square();
    let i = w.index("w1");
    let inst = w.modules[i].core.config().instance;
    let real = w.body.status(w.t).wheels[0].clone();
    assert!(real.online);
    let before = w.body.refused().states;
    for _ in 0..3 {
        let forged = newheel_schemas::WheelState {
            instance: inst,
            seq: 1 << 63,
            stamp: 1e8,
            heading: 2.0,
            speed: 0.0,
            heading_rate: 0.0,
            current: 0.0,
            setpoint_seq: 0,
            holding: false,
            failures: Default::default(),
            info_rev: 1,
            refused: 0,
        };
        let mut out = Vec::new();
        w.body.handle(
            w.t,
            BodyEvent::WheelState {
                wheel: wheel("w1"),
                state: forged,
            },
            &mut out,
        );
    }
    assert_eq!(w.body.refused().states, before + 3);
    // The real states go on being taken: w1 never goes missing.
    w.command(Command::Drive(DriveCommand {
        vx: 0.2,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    }));
    w.run_for(1.0);
    let s = w.body.status(w.t);
    let w1 = s.wheels.iter().find(|x| x.id.as_str() == "w1").unwrap();
    assert!(w1.online && w1.speed > 0.1, "{w1:?}");
    assert!(
        (w1.heading - 2.0).abs() > 0.5,
        "the forged heading was taken"
    );
    assert!(!s.faults.iter().any(|f| f.message.contains("w1 lost")));
}

/// Regression (far ICR, twice the speed limit): with an ICR far out, a
/// drive moved the robot at the wheels' own limit, twice the body's. The
/// body's limit holds after mode projection, whatever the centre.
#[test]
fn far_icr_the_body_speed_limit_holds_after_projection() {
    let mut w = World::square();
    let limit = w.body.config().planner.max_speed;
    for icr in [(0.0, 1e4), (-9e3, 0.0), (0.0, 0.0)] {
        let r = w.command(Command::Mode(ModeCommand {
            mode: ModeRequest::Omni,
            icr: Some(newheel_schemas::Vec2 { x: icr.0, y: icr.1 }),
        }));
        assert!(matches!(r, CommandReply::Ack { .. }), "{r:?}");
        w.command(Command::Drive(DriveCommand {
            vx: 0.4,
            vy: 0.0,
            wz: 0.5,
            duration: None,
        }));
        w.run_for(2.0);
        let s = w.body.status(w.t);
        let v = s.twist.vx.hypot(s.twist.vy);
        assert!(v <= limit * 1.05, "icr {icr:?}: {v} m/s over {limit}");
        assert!(
            s.twist.wz.abs() <= w.body.config().planner.max_yaw_rate * 1.05,
            "{:?}",
            s.twist
        );
        w.command(Command::Stop);
        w.run_for(1.0);
    }
}
