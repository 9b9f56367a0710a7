use super::*;
use newheel_schemas::{FaultBits, Mount};

fn core() -> WheelCore {
    WheelCore::new(WheelCoreConfig::new(
        WheelId::new("w1").unwrap(),
        InstanceId(7),
        WheelLimits::default(),
    ))
}

fn coupling(robot: &str, x: f64) -> Coupling {
    Coupling {
        robot: Some(RobotId::new(robot).unwrap()),
        mount: Mount {
            x,
            y: 0.0,
            yaw: 0.0,
        },
    }
}

#[test]
fn moving_between_robots_leaves_then_joins() {
    let mut c = core();
    let mut out = Vec::new();
    c.handle(0.0, WheelEvent::Coupling(coupling("a", 0.3)), &mut out);
    assert!(matches!(&out[..], [WheelAction::Join { robot, .. }] if robot.as_str() == "a"));
    out.clear();
    c.handle(1.0, WheelEvent::Coupling(coupling("b", 0.3)), &mut out);
    assert!(matches!(&out[0], WheelAction::Leave { robot } if robot.as_str() == "a"));
    assert!(matches!(&out[1], WheelAction::Join { robot, .. } if robot.as_str() == "b"));
    out.clear();
    // Same robot, new mount: info update only.
    c.handle(2.0, WheelEvent::Coupling(coupling("b", 0.5)), &mut out);
    assert!(matches!(&out[..], [WheelAction::UpdateInfo(i)] if i.mount.x == 0.5));
    out.clear();
    // Unplugged.
    c.handle(
        3.0,
        WheelEvent::Coupling(Coupling {
            robot: None,
            mount: Mount::default(),
        }),
        &mut out,
    );
    assert!(matches!(&out[..], [WheelAction::Leave { .. }]));
    assert!(c.info().is_none());
}

fn setpoint(seq: u64, body: u64) -> WheelSetpoint {
    WheelSetpoint {
        instance: InstanceId(7),
        body: InstanceId(body),
        seq,
        stamp: 0.0,
        heading: 0.0,
        speed: 0.5,
        heading_rate: 0.0,
        accel: 0.0,
        force: 0.0,
        lifetime: 0.25,
    }
}

fn driving(out: &[WheelAction]) -> bool {
    out.iter()
        .any(|a| matches!(a, WheelAction::Actuate(cmd) if cmd.drive_speed > 0.0))
}

/// Regression (forged setpoint runaway, binding): setpoints carrying
/// the wheel's instance id from anyone were followed. Now only the
/// body whose token the wheel sees for its robot (the oldest) drives
/// it; the rest are refused, counted and logged once.
#[test]
fn only_the_coupled_body_drives_the_wheel() {
    let mut c = core();
    let mut out = Vec::new();
    let mut all = Vec::new();
    c.handle(0.0, WheelEvent::Coupling(coupling("a", 0.3)), &mut out);
    c.handle(0.0, WheelEvent::Sensors(SensorReading::default()), &mut out);
    out.clear();
    c.handle(0.01, WheelEvent::Setpoint(setpoint(1, 5)), &mut out);
    assert!(!driving(&out), "no body seen yet");
    c.handle(0.02, WheelEvent::BodyAlive(InstanceId(5)), &mut out);
    all.append(&mut out);
    c.handle(0.03, WheelEvent::Setpoint(setpoint(1, 9)), &mut out);
    assert!(!driving(&out), "a body the wheel does not follow");
    all.append(&mut out);
    c.handle(0.04, WheelEvent::Setpoint(setpoint(2, 5)), &mut out);
    assert!(driving(&out));
    all.append(&mut out);
    assert_eq!(c.refused(), 2);
    let warns = all
        .iter()
        .filter(|a| matches!(a, WheelAction::Warn(_)))
        .count();
    assert_eq!(warns, 1, "one line, then rate-limited: {all:?}");
    // Its body vanishes: the wheel holds at once.
    out.clear();
    c.handle(0.05, WheelEvent::BodyGone(InstanceId(5)), &mut out);
    c.handle(
        0.06,
        WheelEvent::Sensors(SensorReading::default()),
        &mut out,
    );
    let state = out.iter().find_map(|a| match a {
        WheelAction::PublishState { state, .. } => Some(*state),
        _ => None,
    });
    assert!(
        state.is_some_and(|s| s.holding && s.refused == 2),
        "{state:?}"
    );
}

#[test]
fn a_setpoint_is_applied_at_once() {
    let mut c = core();
    let mut out = Vec::new();
    c.handle(0.0, WheelEvent::Coupling(coupling("a", 0.3)), &mut out);
    c.handle(0.0, WheelEvent::BodyAlive(InstanceId(3)), &mut out);
    c.handle(0.0, WheelEvent::Sensors(SensorReading::default()), &mut out);
    out.clear();
    let sp = WheelSetpoint {
        instance: InstanceId(7),
        body: InstanceId(3),
        seq: 1,
        stamp: 0.0,
        heading: 0.0,
        speed: 0.5,
        heading_rate: 0.0,
        accel: 0.0,
        force: 0.0,
        lifetime: 0.25,
    };
    c.handle(0.005, WheelEvent::Setpoint(sp), &mut out);
    assert!(
        out.iter()
            .any(|a| matches!(a, WheelAction::Actuate(cmd) if cmd.drive_speed > 0.0))
    );
    let state = out.iter().find_map(|a| match a {
        WheelAction::PublishState { state, .. } => Some(state),
        _ => None,
    });
    assert_eq!(state.map(|s| s.setpoint_seq), Some(1));
}

#[test]
fn hardware_faults_raise_failure_flags_and_new_info() {
    let mut c = core();
    let mut out = Vec::new();
    c.handle(0.0, WheelEvent::Coupling(coupling("a", 0.3)), &mut out);
    out.clear();
    let s = SensorReading {
        steer_angle: 0.4,
        faults: FaultBits {
            steer: true,
            drive: false,
        },
        ..SensorReading::default()
    };
    c.handle(0.02, WheelEvent::Sensors(s), &mut out);
    let info = out.iter().find_map(|a| match a {
        WheelAction::UpdateInfo(i) => Some(i.clone()),
        _ => None,
    });
    let info = info.unwrap();
    assert!(info.failures.steer_failed);
    assert_eq!(info.failures.steer_angle, 0.4);
}

#[test]
fn uncoupled_wheel_publishes_nothing() {
    let mut c = core();
    let mut out = Vec::new();
    c.handle(0.0, WheelEvent::Sensors(SensorReading::default()), &mut out);
    assert!(out.iter().all(|a| matches!(a, WheelAction::Actuate(_))));
}
