//! The body and wheel state machines stepped together in one process, with
//! no network: discovery, reconfiguration, commands, the watchdog. The
//! same router ([`Lockstep`]) the simulator's fast mode uses, on ideal
//! actuators instead of the physics.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::collections::HashSet;

use newheel_body_agent::{BodyAction, BodyConfig, BodyCore, BodyEvent};
use newheel_schemas::ActuatorCommand;
use newheel_schemas::{
    Command, CommandReply, DriveCommand, ErrorCode, FailCommand, FailureKind, GotoCommand,
    InstanceId, ModeCommand, ModeRequest, MotionMode, Mount, RobotId, SensorReading, WheelCommand,
    WheelId, WheelLimits,
};
use newheel_sim_agent::lockstep::{Lockstep, Plant};
use newheel_wheel_agent::core::{WheelCore, WheelCoreConfig, WheelEvent};
use newheel_wheel_agent::hardware::{Hardware, IdealHardware};

/// A module's ideal actuators, and how its link and sensors misbehave.
struct Module {
    hw: IdealHardware,
    /// Deliver this module's states to the body (false = frozen).
    talking: bool,
    /// The sensors stopped updating: this reading repeats.
    stale: Option<SensorReading>,
}

/// Ideal actuators as the router's plant.
struct Ideal {
    modules: Vec<Module>,
}

impl Plant for Ideal {
    fn actuate(&mut self, k: usize, cmd: ActuatorCommand, t: f64) {
        self.modules[k].hw.write(&cmd, t);
    }

    fn delivers(&self, k: usize) -> bool {
        self.modules[k].talking
    }
}

/// The body and its wheels in lockstep, on ideal actuators.
struct World {
    cores: Lockstep,
    plant: Ideal,
    t: f64,
    dt: f64,
}

fn robot() -> RobotId {
    RobotId::new("r1").unwrap()
}

const SQUARE: [(f64, f64); 4] = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)];

impl World {
    fn new() -> Self {
        let mut cfg = BodyConfig::new(robot());
        cfg.status_period = None;
        World {
            cores: Lockstep::new(BodyCore::new(cfg), Vec::new()),
            plant: Ideal {
                modules: Vec::new(),
            },
            t: 0.0,
            dt: 0.02,
        }
    }

    fn plug(&mut self, id: &str, x: f64, y: f64) {
        let cfg = WheelCoreConfig::new(
            WheelId::new(id).unwrap(),
            InstanceId(self.cores.wheels.len() as u64 + 1),
            WheelLimits::default(),
        );
        self.cores.wheels.push(WheelCore::new(cfg));
        self.plant.modules.push(Module {
            hw: IdealHardware::new(WheelLimits::default()),
            talking: true,
            stale: None,
        });
        let k = self.cores.wheels.len() - 1;
        let mount = Mount { x, y, yaw: 0.0 };
        self.cores.couple(&mut self.plant, self.t, k, mount);
    }

    fn unplug(&mut self, id: &str) {
        let k = self.index(id);
        self.cores.decouple(&mut self.plant, self.t, k);
    }

    fn index(&self, id: &str) -> usize {
        self.cores.index(&WheelId::new(id).unwrap()).unwrap()
    }

    fn step(&mut self) {
        self.t += self.dt;
        for k in 0..self.cores.wheels.len() {
            let fresh = self.plant.modules[k].hw.read(self.t);
            let s = self.plant.modules[k].stale.unwrap_or(fresh);
            self.cores
                .wheel_event(&mut self.plant, self.t, k, WheelEvent::Sensors(s));
        }
        self.cores
            .body_event(&mut self.plant, self.t, BodyEvent::Tick);
    }

    /// Hands the body an event directly (a forged input, say).
    fn body_event(&mut self, ev: BodyEvent) {
        self.cores.body_event(&mut self.plant, self.t, ev);
    }

    fn run_for(&mut self, secs: f64) {
        let n = (secs / self.dt).round() as usize;
        for _ in 0..n {
            self.step();
        }
    }

    fn command(&mut self, cmd: Command) -> CommandReply {
        self.cores.command(&mut self.plant, self.t, cmd)
    }

    fn wheels_in_model(&self) -> HashSet<String> {
        self.cores
            .body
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
    assert_eq!(w.cores.body.solution().unwrap().mode, MotionMode::Omni);
    let mount = w
        .cores
        .body
        .model()
        .unwrap()
        .wheel(&wheel("w2"))
        .unwrap()
        .mount;
    assert_eq!((mount.x, mount.y), (-0.3, 0.3));
    assert!(matches!(
        w.command(goto(1.0, 0.5, 1.0)),
        CommandReply::Ack { .. }
    ));
    for _ in 0..1500 {
        w.step();
        if w.cores.body.status(w.t).goal_reached {
            break;
        }
    }
    let s = w.cores.body.status(w.t);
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
    assert_eq!(w.cores.body.solution().unwrap().mode, MotionMode::Ackermann);
    w.command(Command::Repair(WheelCommand { wheel: wheel("w3") }));
    assert_eq!(w.cores.body.solution().unwrap().mode, MotionMode::Omni);
    w.command(Command::Eject(WheelCommand { wheel: wheel("w1") }));
    assert_eq!(w.wheels_in_model().len(), 3);
    assert!(w.cores.body.status(w.t).ejected.contains(&wheel("w1")));
    // The ejected wheel gets no more setpoints: it goes to holding.
    w.run_for(0.5);
    let i = w.index("w1");
    let s = w.plant.modules[i].hw.read(w.t);
    assert!(s.wheel_speed.abs() < 1e-3);
}

#[test]
fn a_wheel_whose_sensors_freeze_flags_itself_and_the_body_logs_the_evidence() {
    let mut w = World::square();
    w.command(goto(2.0, 0.0, 0.0));
    w.run_for(1.0);
    let t = w.t;
    w.plant.modules[1].stale = Some(w.plant.modules[1].hw.read(t));
    w.run_for(0.3);
    let s = w.cores.body.status(w.t);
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
        .cores
        .body
        .status(w.t)
        .faults
        .iter()
        .filter(|f| f.detection.is_some())
        .count();
    assert_eq!(n, 1);
    assert_eq!(w.cores.body.detections().count(), 1);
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
    assert_eq!(w.cores.body.solution().unwrap().mode, MotionMode::Ackermann);
    for _ in 0..3000 {
        w.step();
        if w.cores.body.status(w.t).goal_reached {
            break;
        }
    }
    let s = w.cores.body.status(w.t);
    assert!(s.goal_reached, "{:?}", s.pose);
}

#[test]
fn watchdog_drops_a_silent_wheel_and_takes_it_back() {
    let mut w = World::square();
    let i = w.index("w4");
    w.plant.modules[i].talking = false;
    // 3 periods of 20 ms, checked every 20 ms tick: lost within 80 ms.
    w.run_for(0.08);
    assert_eq!(
        w.wheels_in_model().len(),
        3,
        "lost within 3 periods + a tick"
    );
    w.plant.modules[i].talking = true;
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
    let before_mode = w.cores.body.solution().unwrap().mode;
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
    assert_eq!(w.cores.body.solution().unwrap().mode, before_mode);
    // Still driving the accepted twist.
    w.run_for(0.2);
    assert!(w.cores.body.status(w.t).twist.vx > 0.15);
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
    w.cores
        .body
        .handle(w.t, BodyEvent::CmdVel(drive(0.2)), &mut out);
    let setpoints = |out: &[BodyAction]| {
        out.iter()
            .filter(|a| matches!(a, BodyAction::Setpoint { .. }))
            .count()
    };
    assert_eq!(setpoints(&out), 4, "{out:?}");
    // 1 ms later: accepted, but no extra tick yet: one is due 2 ms after
    // the last.
    out.clear();
    w.cores
        .body
        .handle(w.t + 0.001, BodyEvent::CmdVel(drive(0.3)), &mut out);
    assert_eq!(setpoints(&out), 0, "{out:?}");
    let due = w.cores.body.extra_tick_at().expect("an extra tick is due");
    assert!((due - (w.t + 0.002)).abs() < 1e-12, "{due}");
    w.cores.body.handle(due, BodyEvent::Tick, &mut out);
    assert_eq!(setpoints(&out), 4, "{out:?}");
    assert_eq!(w.cores.body.extra_tick_at(), None);
    w.t = due;
    // 2 ms after that tick: at once again.
    out.clear();
    w.cores
        .body
        .handle(w.t + 0.0021, BodyEvent::CmdVel(drive(0.4)), &mut out);
    assert_eq!(setpoints(&out), 4, "{out:?}");
    // Right after a periodic tick, teleop still acts at once: only extra
    // ticks are rate-bound.
    w.t += 0.1;
    w.step();
    out.clear();
    w.cores
        .body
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
    let before = w.cores.body.status(w.t);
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
    let refused_before = w.cores.body.refused().cmd_vel;
    let mut warned = 0;
    for bad in [
        d(f64::NAN, 0.0, 0.0, None),
        d(f64::INFINITY, 0.0, 0.0, None),
        d(50.0, 0.0, 0.0, None),
        d(0.0, 0.0, -1e3, None),
    ] {
        let mut out = Vec::new();
        w.cores.body.handle(w.t, BodyEvent::CmdVel(bad), &mut out);
        warned += out
            .iter()
            .filter(|a| matches!(a, BodyAction::Warn(m) if m.contains("refused cmd_vel twists")))
            .count();
    }
    assert_eq!(warned, 1, "one line, then rate-limited");
    assert_eq!(w.cores.body.refused().cmd_vel, refused_before + 4);
    w.run_for(0.2);
    let after = w.cores.body.status(w.t);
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
    let inst = w.cores.wheels[i].config().instance;
    let real = w.cores.body.status(w.t).wheels[0].clone();
    assert!(real.online);
    let before = w.cores.body.refused().states;
    for _ in 0..3 {
        let forged = newheel_schemas::WheelState {
            yaw_rate: None,
            hw_ignored: 0,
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
        w.body_event(BodyEvent::WheelState {
            wheel: wheel("w1"),
            state: forged,
        });
    }
    assert_eq!(w.cores.body.refused().states, before + 3);
    // The real states go on being taken: w1 never goes missing.
    w.command(Command::Drive(DriveCommand {
        vx: 0.2,
        vy: 0.0,
        wz: 0.0,
        duration: None,
    }));
    w.run_for(1.0);
    let s = w.cores.body.status(w.t);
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
    let limit = w.cores.body.config().planner.max_speed;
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
        let s = w.cores.body.status(w.t);
        let v = s.twist.vx.hypot(s.twist.vy);
        assert!(v <= limit * 1.05, "icr {icr:?}: {v} m/s over {limit}");
        assert!(
            s.twist.wz.abs() <= w.cores.body.config().planner.max_yaw_rate * 1.05,
            "{:?}",
            s.twist
        );
        w.command(Command::Stop);
        w.run_for(1.0);
    }
}
