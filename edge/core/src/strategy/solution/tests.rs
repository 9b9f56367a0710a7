use super::*;
use crate::model::BodyParams;
use approx::assert_relative_eq;
use newheel_schemas::RobotId;

fn square() -> Vec<Wheel> {
    [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)]
        .iter()
        .enumerate()
        .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
        .collect()
}

fn build(w: Vec<Wheel>) -> RobotModel {
    RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), w).unwrap()
}

fn auto(m: &RobotModel) -> ModeSolution {
    solve_mode(m, ModeRequest::Auto, None, TerrainParams::default()).unwrap()
}

#[test]
fn healthy_is_omni_with_three_dof() {
    let s = auto(&build(square()));
    assert_eq!(s.mode, MotionMode::Omni);
    assert_eq!(s.dof(), 3);
    assert!(s.eject.is_empty());
}

#[test]
fn failed_steering_is_ackermann_about_that_wheel() {
    let mut w = square();
    w[2].failures.steer_failed = true;
    w[2].failures.steer_angle = 0.3;
    let s = auto(&build(w));
    assert_eq!(s.mode, MotionMode::Ackermann);
    assert_eq!(s.dof(), 2);
    assert_relative_eq!(s.front, 0.3, epsilon = 1e-12);
    assert_relative_eq!(s.centre, Vector2::new(-0.3, -0.3), epsilon = 1e-12);
    // A lateral command becomes a yaw rate and stays feasible.
    let t = s.command_twist(
        Twist2 {
            vx: 0.0,
            vy: 0.4,
            wz: 0.0,
        },
        None,
    );
    assert!(t.wz > 0.0);
    assert!(s.feasible.max_violation(t) < 1e-12);
}

#[test]
fn failed_drive_is_steered_drag() {
    let mut w = square();
    w[0].failures.drive_failed = true;
    let s = auto(&build(w));
    assert_eq!(s.mode, MotionMode::SteeredDrag);
    assert_eq!(s.dof(), 3);
    let d = s.drag.unwrap();
    assert!(d.peak_force_translate < d.naive_peak_force);
}

#[test]
fn both_failed_is_dead_drag() {
    let mut w = square();
    w[3].failures = newheel_schemas::FailureFlags {
        steer_failed: true,
        steer_angle: 0.0,
        drive_failed: true,
    };
    let s = auto(&build(w));
    assert_eq!(s.mode, MotionMode::DeadDrag);
    assert_eq!(s.dof(), 2);
    assert!(s.drag.is_some());
}

#[test]
fn two_stuck_wheels_crossing_recommend_an_ejection() {
    let mut w = square();
    w[0].failures.steer_failed = true;
    w[0].failures.steer_angle = 0.0;
    w[2].failures.steer_failed = true;
    w[2].failures.steer_angle = 1.0;
    let s = auto(&build(w));
    assert_eq!(s.dof(), 1);
    assert_eq!(s.mode, MotionMode::RotateOnly);
    assert_eq!(s.eject.len(), 1);
    assert!(matches!(
        s.eject[0].1,
        EjectReason::Immobilises {
            dof: 1,
            dof_without: 2
        }
    ));
}

#[test]
fn forced_modes_on_a_healthy_robot() {
    let m = build(square());
    for (req, mode) in [
        (ModeRequest::Ackermann, MotionMode::Ackermann),
        (ModeRequest::Tricycle, MotionMode::Tricycle),
        (ModeRequest::Diff, MotionMode::Diff),
        (ModeRequest::Omni, MotionMode::Omni),
    ] {
        let s = solve_mode(&m, req, None, TerrainParams::default()).unwrap();
        assert_eq!(s.mode, mode, "{req:?}");
        assert_eq!(s.dof(), if mode == MotionMode::Omni { 3 } else { 2 });
    }
    let s = solve_mode(&m, ModeRequest::Diff, None, TerrainParams::default()).unwrap();
    // Diff turns in place about the centroid.
    let t = s.command_twist(
        Twist2 {
            vx: 0.0,
            vy: 0.0,
            wz: 1.0,
        },
        None,
    );
    assert_relative_eq!(t.vx, 0.0, epsilon = 1e-12);
    assert_relative_eq!(t.vy, 0.0, epsilon = 1e-12);
}

/// Regression (far ICR): 1e154 turned ackermann into omni and 1.7e308
/// into immobile; an ICR beyond 1e4 m is refused with the reason.
#[test]
fn far_icr_is_refused_with_the_reason() {
    let m = build(square());
    for (x, y) in [(1e300, 0.0), (0.0, 1e154), (1.7e308, 0.0), (1e4 + 1.0, 0.0)] {
        for req in [ModeRequest::Omni, ModeRequest::Ackermann, ModeRequest::Diff] {
            let e = solve_mode(&m, req, Some(Vec2 { x, y }), TerrainParams::default()).unwrap_err();
            let text = e.to_string();
            assert!(text.contains("within 10000 m"), "{text}");
            assert!(text.len() < 200, "{text}");
        }
    }
    assert!(
        solve_mode(
            &m,
            ModeRequest::Ackermann,
            Some(Vec2 { x: -0.3, y: 1e3 }),
            TerrainParams::default()
        )
        .is_ok()
    );
}

/// Regression (one wheel reported as omni with 3 DOF).
#[test]
fn one_steerable_wheel_alone_cannot_do_omni() {
    let one = build(vec![square().remove(0)]);
    let s = auto(&one);
    assert_eq!(s.mode, MotionMode::Immobile);
    assert_eq!(s.dof(), 0);
    // Two are enough.
    let two = build(square().into_iter().take(2).collect());
    assert_eq!(auto(&two).dof(), 3);
}

#[test]
fn all_drives_failed_is_immobile() {
    let mut w = square();
    for x in &mut w {
        x.failures.drive_failed = true;
    }
    let s = auto(&build(w));
    assert_eq!(s.mode, MotionMode::Immobile);
    assert_eq!(s.dof(), 0);
    assert_eq!(
        s.command_twist(
            Twist2 {
                vx: 1.0,
                vy: 0.0,
                wz: 0.0
            },
            None
        ),
        Twist2::ZERO
    );
}

/// Regression (the y→ω remap in the body frame): with w3 stuck at 0.3 rad
/// a pure forward command answered wz = −0.348 rad/s and turned the robot.
/// In the front frame it moves every wheel parallel to the stuck one.
#[test]
fn a_forward_command_with_a_stuck_wheel_turns_nothing() {
    let mut w = square();
    w[2].failures.steer_failed = true;
    w[2].failures.steer_angle = 0.3;
    let m = build(w);
    let s = auto(&m);
    let t = s.command_twist(
        Twist2 {
            vx: 0.5,
            vy: 0.0,
            wz: 0.0,
        },
        None,
    );
    assert_relative_eq!(t.wz, 0.0, epsilon = 1e-12);
    for wheel in m.wheels() {
        let v = crate::geom::point_velocity(t, wheel.position());
        assert_relative_eq!(v.y.atan2(v.x), 0.3, epsilon = 1e-9);
        assert_relative_eq!(v.norm(), 0.5, epsilon = 1e-9);
    }
    let f = s.front_frame().unwrap();
    assert_relative_eq!(f.heading, 0.3, epsilon = 1e-12);
    assert!(f.remap_radius > 0.8, "reach from w3 to w1 is 0.85 m");
}

/// A wheel stuck pointing backwards keeps "forward" forward: the front is
/// the direction of its line nearer the body's own +x.
#[test]
fn a_wheel_stuck_backwards_keeps_the_front_forward() {
    let mut w = square();
    w[2].failures.steer_failed = true;
    w[2].failures.steer_angle = 2.8;
    let s = auto(&build(w));
    assert!(s.front.cos() > 0.0, "{}", s.front);
    let t = s.command_twist(
        Twist2 {
            vx: 0.5,
            vy: 0.0,
            wz: 0.0,
        },
        None,
    );
    assert!(t.vx > 0.0);
}

proptest::proptest! {
    /// In the front frame ω = wz + vy / L: a positive wz alone never turns
    /// the robot the other way, a lateral command turns it its own way, and
    /// the result is always feasible.
    #[test]
    fn front_frame_yaw_keeps_the_sign_of_the_command(
        stuck in -3.1f64..3.1,
        wheel in 0usize..4,
        vx in -1.0f64..1.0,
        vy in -1.0f64..1.0,
        wz in -1.0f64..1.0,
    ) {
        let mut w = square();
        w[wheel].failures.steer_failed = true;
        w[wheel].failures.steer_angle = stuck;
        let s = auto(&build(w));
        let only_wz = s.command_twist(Twist2 { vx, vy: 0.0, wz }, None);
        proptest::prop_assert!(only_wz.wz * wz >= 0.0);
        proptest::prop_assert!((only_wz.wz - wz).abs() < 1e-9);
        let lateral = s.command_twist(Twist2 { vx: 0.0, vy, wz: 0.0 }, None);
        proptest::prop_assert!(lateral.wz * vy >= 0.0);
        let any = s.command_twist(Twist2 { vx, vy, wz }, None);
        proptest::prop_assert!(s.feasible.max_violation(any) < 1e-9);
    }
}
