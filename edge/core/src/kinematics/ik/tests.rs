use super::*;
use crate::model::{BodyParams, Wheel};
use approx::assert_relative_eq;
use newheel_schemas::{RobotId, WheelId};
use std::f64::consts::FRAC_PI_4;

fn model(pts: &[(f64, f64)]) -> RobotModel {
    let wheels = pts
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
        .collect();
    RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), wheels).unwrap()
}

fn square() -> RobotModel {
    model(&[(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)])
}

#[test]
fn square_forward_all_wheels_ahead() {
    let mut ik = InverseKinematics::new(&square());
    let out = ik.solve(
        Twist2 {
            vx: 0.5,
            vy: 0.0,
            wz: 0.0,
        },
        None,
    );
    for t in &out.wheels {
        assert_relative_eq!(t.heading, 0.0);
        assert_relative_eq!(t.speed, 0.5);
    }
}

#[test]
fn square_spin_in_place_tangent_with_flips() {
    // ω = 1 rad/s: each wheel at r = 0.3√2 m moves tangentially at
    // 0.4243 m/s. From heading 0 the nearer of (tangent, tangent+π).
    let mut ik = InverseKinematics::new(&square());
    let out = ik.solve(
        Twist2 {
            vx: 0.0,
            vy: 0.0,
            wz: 1.0,
        },
        None,
    );
    let r = 0.3 * 2f64.sqrt();
    let expect = [-FRAC_PI_4, FRAC_PI_4, -FRAC_PI_4, FRAC_PI_4];
    let sign = [-1.0, -1.0, 1.0, 1.0];
    for (k, t) in out.wheels.iter().enumerate() {
        assert_relative_eq!(t.heading, expect[k], epsilon = 1e-12);
        assert_relative_eq!(t.speed, sign[k] * r, epsilon = 1e-12);
    }
}

#[test]
fn zero_command_holds_headings() {
    let mut ik = InverseKinematics::new(&square());
    let a = ik.solve(
        Twist2 {
            vx: 0.0,
            vy: 0.3,
            wz: 0.0,
        },
        None,
    );
    let b = ik.solve(Twist2::ZERO, None);
    for (x, y) in a.wheels.iter().zip(&b.wheels) {
        assert_relative_eq!(x.heading, y.heading);
        assert!(y.held);
        assert_eq!(y.speed, 0.0);
    }
}

#[test]
fn rotation_about_a_wheel_holds_that_wheel() {
    let m = square();
    let mut ik = InverseKinematics::new(&m);
    ik.solve(
        Twist2 {
            vx: 0.2,
            vy: 0.2,
            wz: 0.0,
        },
        None,
    );
    // Rotate about w1 at (0.3, 0.3).
    let tw = crate::geom::twist_at_origin(
        Twist2 {
            vx: 0.0,
            vy: 0.0,
            wz: 0.5,
        },
        nalgebra::Vector2::new(0.3, 0.3),
    );
    let out = ik.solve(tw, None);
    assert!(out.wheels[0].held);
    assert_eq!(out.wheels[0].speed, 0.0);
    assert_relative_eq!(out.wheels[0].heading, FRAC_PI_4, epsilon = 1e-12);
}

#[test]
fn desaturation_scales_everything_by_one_factor() {
    let mut ik = InverseKinematics::new(&square());
    let out = ik.solve(
        Twist2 {
            vx: 2.0,
            vy: 0.0,
            wz: 3.0,
        },
        None,
    );
    let peak = out.wheels.iter().map(|t| t.speed.abs()).fold(0.0, f64::max);
    assert_relative_eq!(peak, 1.0, epsilon = 1e-12);
    assert!(out.scale < 1.0);
    assert_relative_eq!(out.twist.wz / out.twist.vx, 1.5, epsilon = 1e-12);
}

#[test]
fn cosine_scaling_slows_a_turning_wheel() {
    let mut ik = InverseKinematics::new(&square());
    ik.set_cosine_scaling(CosineScaling::PerWheel);
    let measured = [0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_3];
    let out = ik.solve(
        Twist2 {
            vx: 0.4,
            vy: 0.0,
            wz: 0.0,
        },
        Some(&measured),
    );
    assert_relative_eq!(out.wheels[0].speed, 0.4, epsilon = 1e-12);
    assert_relative_eq!(out.wheels[3].speed, 0.2, epsilon = 1e-12);
    // Robot-wide: everyone slows by the worst wheel's factor, so the
    // ICR (here: none, a translation) does not move.
    ik.set_cosine_scaling(CosineScaling::RobotWide);
    let out = ik.solve(
        Twist2 {
            vx: 0.4,
            vy: 0.0,
            wz: 0.0,
        },
        Some(&measured),
    );
    for t in &out.wheels {
        assert_relative_eq!(t.speed, 0.2, epsilon = 1e-12);
    }
    assert_relative_eq!(out.alignment, 0.5, epsilon = 1e-12);
    assert_relative_eq!(out.twist.vx, 0.2, epsilon = 1e-12);
}

/// Regression: with plain robot-wide cosine scaling, a wheel 50° off
/// still drove at 64 % and pushed sideways against the others (the
/// friction limit at the start of a turn about a dragged wheel).
#[test]
fn align_first_holds_the_drive_until_the_wheels_are_near_their_targets() {
    let mut ik = InverseKinematics::new(&square());
    assert_eq!(ik.cosine, CosineScaling::AlignFirst, "the default");
    let twist = Twist2 {
        vx: 0.4,
        vy: 0.0,
        wz: 0.0,
    };
    let speed_with = |ik: &mut InverseKinematics, off: f64| {
        let out = ik.solve(twist, Some(&[0.0, 0.0, 0.0, off]));
        out.wheels.iter().map(|t| t.speed).fold(f64::MIN, f64::max)
    };
    assert_eq!(speed_with(&mut ik, 0.9), 0.0);
    assert_eq!(speed_with(&mut ik, ALIGN_GATE_RAD + 0.01), 0.0);
    assert_relative_eq!(
        speed_with(&mut ik, ALIGN_FULL_RAD - 0.01),
        0.4,
        epsilon = 1e-12
    );
    let mid = speed_with(&mut ik, 0.3);
    assert!(mid > 0.0 && mid < 0.4, "{mid}");
}

#[test]
fn steering_limits_pick_the_reachable_representative() {
    let mut m = square();
    let mut wheels = m.wheels().to_vec();
    wheels[0].limits.steer_limits = Some([-1.0, 1.0]);
    m = RobotModel::new(m.id().clone(), m.body().clone(), wheels).unwrap();
    let mut ik = InverseKinematics::new(&m);
    // Straight left: π/2 is outside ±1 rad, −π/2 too; nothing reaches.
    let out = ik.solve(
        Twist2 {
            vx: 0.0,
            vy: 0.5,
            wz: 0.0,
        },
        None,
    );
    assert!(out.wheels[0].steer_limited);
    assert!(out.wheels[0].steer_angle.abs() <= 1.0 + 1e-12);
    // Backwards-left at 135°: the flipped −45° is inside the limits.
    let out = ik.solve(
        Twist2 {
            vx: -0.5,
            vy: 0.5,
            wz: 0.0,
        },
        None,
    );
    assert!(!out.wheels[0].steer_limited);
    assert!(out.wheels[0].flipped);
    assert_relative_eq!(out.wheels[0].steer_angle, -FRAC_PI_4, epsilon = 1e-12);
}
