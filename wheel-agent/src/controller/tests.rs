use super::*;
use crate::hardware::{Hardware, IdealHardware};
use approx::assert_abs_diff_eq;

fn sp(seq: u64, heading: f64, speed: f64) -> WheelSetpoint {
    WheelSetpoint {
        instance: newheel_schemas::InstanceId(1),
        body: newheel_schemas::InstanceId(2),
        seq,
        stamp: seq as f64 * 0.02,
        heading,
        speed,
        heading_rate: 0.0,
        accel: 0.0,
        force: 0.0,
        lifetime: 0.25,
    }
}

/// Runs the controller against the ideal actuator model for `secs`,
/// refreshing the setpoint every 20 ms while `fresh(t)`.
fn run(
    secs: f64,
    target: (f64, f64),
    fresh: impl Fn(f64) -> bool,
) -> (IdealHardware, Vec<(f64, SensorReading)>) {
    let limits = WheelLimits::default();
    let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
    let mut hw = IdealHardware::new(limits);
    let mut log = Vec::new();
    let dt = 0.005;
    let mut seq = 0;
    let mut next_sp = 0.0;
    let mut t = 0.0;
    while t < secs {
        if t >= next_sp && fresh(t) {
            seq += 1;
            let _ = c.set_setpoint(sp(seq, target.0, target.1), t);
            next_sp += 0.02;
        } else if t >= next_sp {
            next_sp += 0.02;
        }
        let s = hw.read(t);
        let out = c.step(t, &s, &FailureFlags::HEALTHY);
        hw.write(&LocalController::command(&out, seq, t), t);
        log.push((t, s));
        t += dt;
    }
    (hw, log)
}

/// Regression (acceleration limit bypassed at dt = 0): a stop applied
/// at the same instant as the last step cut the drive command from
/// 0.6 m/s to 0 at once.
#[test]
fn a_stop_at_the_instant_of_the_last_step_keeps_the_acceleration_limit() {
    let limits = WheelLimits::default();
    let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
    let mut hw = IdealHardware::new(limits);
    let mut t = 0.0;
    for k in 1..=50 {
        t = k as f64 * 0.02;
        let _ = c.set_setpoint(sp(k, 0.0, 0.6), t);
        let out = c.step(t, &hw.read(t), &FailureFlags::HEALTHY);
        hw.write(&LocalController::command(&out, k, t), t);
    }
    let before = c.last_drive;
    assert!(before > 0.55, "{before}");
    // The stop arrives at the instant of the last step (dt = 0).
    let _ = c.set_setpoint(sp(51, 0.0, 0.0), t);
    let out = c.step(t, &hw.read(t), &FailureFlags::HEALTHY);
    assert_abs_diff_eq!(out.drive_speed, before, epsilon = 1e-12);
    let out = c.step(t + 0.02, &hw.read(t + 0.02), &FailureFlags::HEALTHY);
    assert_abs_diff_eq!(
        out.drive_speed,
        before - limits.max_accel * 0.02,
        epsilon = 1e-9
    );
}

#[test]
fn tracks_heading_and_speed() {
    let (mut hw, _) = run(3.0, (1.2, 0.6), |_| true);
    let s = hw.read(3.0);
    assert_abs_diff_eq!(s.steer_angle, 1.2, epsilon = 1e-3);
    assert_abs_diff_eq!(s.wheel_speed, 0.6, epsilon = 5e-3);
}

#[test]
fn cosine_scaling_holds_the_drive_while_turning() {
    // Asked to go 90° sideways at once: while the error is large the
    // drive stays near zero.
    let (_, log) = run(0.1, (std::f64::consts::FRAC_PI_2, 0.8), |_| true);
    let early = log.iter().find(|(t, _)| *t > 0.03).unwrap().1;
    assert!(early.wheel_speed.abs() < 0.05, "{early:?}");
}

/// Regression: after its body died, a wheel ignored a restarted body
/// (sequence and stamps from zero again) as stale.
#[test]
fn restarted_body_is_not_ignored_as_stale_after_expiry() {
    let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
    assert!(c.set_setpoint(sp(5000, 0.0, 0.5), 100.0).is_ok());
    // While it is live, an older setpoint is still refused.
    assert!(c.set_setpoint(sp(4999, 0.0, 0.5), 100.1).is_err());
    // Expired (lifetime 0.25 s): a new body's first setpoints are taken.
    assert!(c.set_setpoint(sp(1, 0.0, 0.3), 100.3).is_ok());
    assert_eq!(c.setpoint_seq(), 1);
    assert!(c.set_setpoint(sp(2, 0.0, 0.3), 100.32).is_ok());
    assert_eq!(c.setpoint_seq(), 2);
}

/// Regression (forged setpoint runaway): three forged setpoints with
/// seq = 2^64 - 1, a huge stamp and a long lifetime drove the wheel for
/// good and locked out the body. Now the far jump is refused while the
/// body's stream is live, and even a forgery taken after a gap lives
/// only the wheel's own lifetime, after which the body's next setpoint
/// is taken whatever its number.
#[test]
fn forged_setpoint_runaway_cannot_outlive_the_wheels_lifetime() {
    let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
    assert!(c.set_setpoint(sp(10, 0.0, 0.1), 0.0).is_ok());
    let mut forged = sp(u64::MAX, 0.0, 0.6);
    forged.stamp = 1e9;
    forged.lifetime = 1.0;
    assert!(matches!(
        c.set_setpoint(forged, 0.01),
        Err(SetpointRefusal::SeqJump { .. })
    ));
    // The body's stream goes on.
    assert!(c.set_setpoint(sp(11, 0.0, 0.1), 0.02).is_ok());
    // After a gap (the stream expired) a forgery is taken...
    assert!(c.set_setpoint(forged, 1.0).is_ok());
    assert_eq!(
        c.granted_lifetime(&forged),
        0.25,
        "clamped to the wheel's maximum"
    );
    // ...but the wheel holds once the wheel's lifetime has passed...
    let s = SensorReading::default();
    assert!(!c.step(1.2, &s, &FailureFlags::HEALTHY).holding);
    assert!(c.step(1.26, &s, &FailureFlags::HEALTHY).holding);
    // ...and the body's next setpoint is taken.
    assert!(c.set_setpoint(sp(12, 0.0, 0.1), 1.27).is_ok());
    assert_eq!(c.setpoint_seq(), 12);
}

/// Regression (lifetime bound): `--setpoint-lifetime 3600` was
/// accepted and wheels drove on after their body was killed. The
/// wheel grants at most its own maximum, counted from arrival.
#[test]
fn lifetime_bound_is_the_wheels_own_counted_from_arrival() {
    let mut cfg = ControllerConfig {
        max_lifetime: 0.5,
        ..ControllerConfig::default()
    };
    let c = LocalController::new(cfg, WheelLimits::default(), 0.0);
    let mut s = sp(1, 0.0, 0.5);
    s.lifetime = 3600.0;
    assert_eq!(c.granted_lifetime(&s), 0.5);
    s.lifetime = 0.1;
    assert_eq!(c.granted_lifetime(&s), 0.1);
    s.lifetime = 0.0;
    assert_eq!(c.granted_lifetime(&s), 0.5, "none given: the maximum");
    cfg.max_lifetime = 1e6;
    let c = LocalController::new(cfg, WheelLimits::default(), 0.0);
    assert_eq!(
        c.granted_lifetime(&s),
        SETPOINT_LIFETIME_S.max,
        "never over 1 s"
    );
    // A stamp from the far future or past changes nothing.
    let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
    let mut late = sp(1, 0.0, 0.5);
    late.stamp = -1e6;
    assert!(c.set_setpoint(late, 5.0).is_ok());
    assert!(
        !c.step(5.2, &SensorReading::default(), &FailureFlags::HEALTHY)
            .holding
    );
}

#[test]
fn a_setpoint_from_another_body_is_refused_while_one_is_live() {
    let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
    assert!(c.set_setpoint(sp(5, 0.0, 0.1), 0.0).is_ok());
    let mut other = sp(6, 0.0, 0.1);
    other.body = newheel_schemas::InstanceId(99);
    assert!(matches!(
        c.set_setpoint(other, 0.01),
        Err(SetpointRefusal::OtherBody { .. })
    ));
}

#[test]
fn expired_setpoint_stops_drive_and_holds_steering() {
    // Setpoints stop at t = 1 s; within lifetime + ramp-down the wheel
    // is stopped and its steering has not moved.
    let (mut hw, log) = run(2.0, (0.7, 0.8), |t| t < 1.0);
    let at_expiry = log.iter().find(|(t, _)| *t >= 1.0).unwrap().1.steer_angle;
    let s = hw.read(2.0);
    assert!(s.wheel_speed.abs() < 1e-3, "{s:?}");
    assert_abs_diff_eq!(s.steer_angle, at_expiry, epsilon = 2e-2);
    // Below 1 cm/s no later than: last setpoint (0.98 s) + lifetime
    // (0.25 s) + ramp-down at the acceleration limit (0.8 / 2.0 s) +
    // three time constants of the actuator (3 × 0.05 s).
    let stopped = log
        .iter()
        .find(|(t, s)| *t > 1.0 && s.wheel_speed.abs() < 1e-2)
        .unwrap()
        .0;
    assert!(stopped <= 0.98 + 0.25 + 0.4 + 0.15, "stopped at {stopped}");
    // And it was still driving before the lifetime ran out.
    let before = log.iter().find(|(t, _)| *t >= 1.2).unwrap().1;
    assert!(before.wheel_speed > 0.7, "{before:?}");
}

/// Regression: asked for zero speed, the drive PI kept correcting the
/// wheel's creep with its P and I terms; wheels at different headings
/// then crept against each other (and against a dragged wheel) while
/// they steered at a standstill.
#[test]
fn zero_speed_reference_stops_the_motor_instead_of_correcting_creep() {
    let limits = WheelLimits::default();
    let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
    // Drive a while, so the integrator holds something.
    let mut t = 0.0;
    for k in 0..100 {
        let _ = c.set_setpoint(sp(k, 0.0, 0.5), t);
        let s = SensorReading {
            wheel_speed: 0.45,
            ..SensorReading::default()
        };
        c.step(t, &s, &FailureFlags::HEALTHY);
        t += 0.01;
    }
    // Now zero speed, with the wheel still creeping backwards.
    let mut last = f64::NAN;
    for k in 100..400 {
        let _ = c.set_setpoint(sp(k, 1.0, 0.0), t);
        let s = SensorReading {
            wheel_speed: -0.003,
            ..SensorReading::default()
        };
        last = c.step(t, &s, &FailureFlags::HEALTHY).drive_speed;
        t += 0.01;
    }
    assert_eq!(last, 0.0, "no push against the creep");
}

#[test]
fn continuous_rotation_takes_the_short_way() {
    let limits = WheelLimits::default();
    let mut c = LocalController::new(ControllerConfig::default(), limits, 0.0);
    let _ = c.set_setpoint(sp(1, -3.0, 0.0), 0.0);
    let s = SensorReading {
        steer_angle: 3.0,
        ..SensorReading::default()
    };
    let out = c.step(0.0, &s, &FailureFlags::HEALTHY);
    // From 3.0 to −3.0 rad the short way is +0.28 rad, not −6 rad.
    assert!(out.steer_rate > 0.0);
    assert_abs_diff_eq!(
        out.steer_error,
        std::f64::consts::TAU - 6.0,
        epsilon = 1e-12
    );
}

#[test]
fn stale_or_non_finite_setpoints_are_ignored() {
    let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
    assert!(c.set_setpoint(sp(5, 0.1, 0.1), 0.0).is_ok());
    assert!(c.set_setpoint(sp(4, 0.1, 0.1), 0.01).is_err());
    assert!(c.set_setpoint(sp(6, f64::NAN, 0.1), 0.02).is_err());
    assert_eq!(c.setpoint_seq(), 5);
}

#[test]
fn failed_actuators_do_not_move() {
    let mut c = LocalController::new(ControllerConfig::default(), WheelLimits::default(), 0.0);
    let _ = c.set_setpoint(sp(1, 1.0, 0.5), 0.0);
    let f = FailureFlags {
        steer_failed: true,
        steer_angle: 0.0,
        drive_failed: true,
    };
    let out = c.step(0.0, &SensorReading::default(), &f);
    assert_eq!((out.steer_rate, out.drive_speed), (0.0, 0.0));
}
