//! Property tests of the kinematic invariants on random, non-symmetric
//! layouts. Floats are compared with explicit tolerances.

use approx::assert_abs_diff_eq;
use nalgebra::Vector2;
use newheel_schemas::{FailureFlags, ModeRequest, RobotId, Twist2, Vec2, WheelId};
use proptest::prelude::*;

use super::fk::{ForwardKinematics, WheelMeasurement};
use super::ik::InverseKinematics;
use crate::geom::{icr_of, point_velocity, unit};
use crate::model::{BodyParams, RobotModel, Wheel};
use crate::strategy::{TerrainParams, solve_mode};

/// Random layouts: 2 to 16 wheels in a 2 m square, at least 5 cm apart,
/// random mount yaw.
fn layout(max_speed: f64) -> impl Strategy<Value = RobotModel> {
    prop::collection::vec((-1.0..1.0f64, -1.0..1.0f64, -3.1..3.1f64), 2..16).prop_filter_map(
        "wheels too close",
        move |pts| {
            let wheels: Vec<Wheel> = pts
                .iter()
                .enumerate()
                .map(|(i, &(x, y, yaw))| {
                    let mut w = Wheel::new(WheelId::new(format!("w{i}")).ok()?, x, y);
                    w.mount.yaw = yaw;
                    w.limits.max_speed = max_speed;
                    Some(w)
                })
                .collect::<Option<_>>()?;
            for (i, a) in wheels.iter().enumerate() {
                for b in &wheels[i + 1..] {
                    if (a.position() - b.position()).norm() < 0.05 {
                        return None;
                    }
                }
            }
            RobotModel::new(RobotId::new("p").ok()?, BodyParams::default(), wheels).ok()
        },
    )
}

fn twist() -> impl Strategy<Value = Twist2> {
    (-2.0..2.0f64, -2.0..2.0f64, -3.0..3.0f64).prop_map(|(vx, vy, wz)| Twist2 { vx, vy, wz })
}

fn measure(out: &super::ik::IkOutput) -> Vec<WheelMeasurement> {
    out.wheels
        .iter()
        .map(|t| WheelMeasurement {
            heading: t.heading,
            speed: t.speed,
            valid: true,
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// FK ∘ IK is the identity for every feasible twist (no desaturation).
    #[test]
    fn fk_of_ik_is_identity(m in layout(1e6), t in twist(), prev in prop::collection::vec(-3.1..3.1f64, 16)) {
        let mut ik = InverseKinematics::new(&m);
        ik.set_last_angles(prev.iter().copied().take(m.len()));
        let out = ik.solve(t, None);
        prop_assert!((out.scale - 1.0).abs() < 1e-15);
        let fk = ForwardKinematics::new(&m).solve(&measure(&out));
        assert_abs_diff_eq!(fk.twist.vx, t.vx, epsilon = 1e-9);
        assert_abs_diff_eq!(fk.twist.vy, t.vy, epsilon = 1e-9);
        assert_abs_diff_eq!(fk.twist.wz, t.wz, epsilon = 1e-9);
        for r in &fk.residuals {
            prop_assert!(*r < 1e-9, "residual {r}");
        }
    }

    /// Desaturation scales every wheel by one factor: the ICR does not move
    /// and no wheel exceeds its own limit.
    #[test]
    fn desaturation_never_moves_the_icr(m in layout(0.3), t in twist()) {
        let mut ik = InverseKinematics::new(&m);
        let out = ik.solve(t, None);
        for (w, target) in m.wheels().iter().zip(&out.wheels) {
            prop_assert!(target.speed.abs() <= w.limits.max_speed * (1.0 + 1e-12));
            // Each wheel's velocity is the scaled twist's velocity there.
            let v = point_velocity(out.twist, w.position());
            let got = unit(target.heading) * target.speed;
            assert_abs_diff_eq!(got.x, v.x, epsilon = 1e-9);
            assert_abs_diff_eq!(got.y, v.y, epsilon = 1e-9);
        }
        match (icr_of(t, 1e-6), icr_of(out.twist, 1e-6 * out.scale)) {
            (Some(a), Some(b)) => {
                assert_abs_diff_eq!(a.x, b.x, epsilon = 1e-6 * (1.0 + a.norm()));
                assert_abs_diff_eq!(a.y, b.y, epsilon = 1e-6 * (1.0 + a.norm()));
            }
            (None, None) => {}
            (a, b) => prop_assert!(false, "ICR changed from {a:?} to {b:?}"),
        }
    }

    /// A flipped and an unflipped command give the same wheel velocity.
    #[test]
    fn flipped_and_unflipped_give_the_same_velocity(m in layout(1e6), t in twist()) {
        let n = m.len();
        let mut a = InverseKinematics::new(&m);
        let mut b = InverseKinematics::new(&m);
        a.set_last_angles(vec![0.0; n]);
        b.set_last_angles(vec![std::f64::consts::PI; n]);
        let (oa, ob) = (a.solve(t, None), b.solve(t, None));
        for (x, y) in oa.wheels.iter().zip(&ob.wheels) {
            let va = unit(x.heading) * x.speed;
            let vb = unit(y.heading) * y.speed;
            assert_abs_diff_eq!(va.x, vb.x, epsilon = 1e-9);
            assert_abs_diff_eq!(va.y, vb.y, epsilon = 1e-9);
        }
    }

    /// Every constrained mode's output meets every constraint to 1e-9:
    /// random stuck wheels, forced modes, random operator twists.
    #[test]
    fn constrained_outputs_meet_every_constraint(
        m in layout(0.8),
        t in twist(),
        stuck in prop::collection::vec((0usize..16, -3.1..3.1f64), 0..3),
        mode in prop::sample::select(vec![ModeRequest::Auto, ModeRequest::Ackermann, ModeRequest::Diff, ModeRequest::Tricycle, ModeRequest::Omni]),
        icr in prop::option::of((-1.0..1.0f64, -1.0..1.0f64)),
    ) {
        let mut wheels = m.wheels().to_vec();
        for (i, a) in &stuck {
            if let Some(w) = wheels.get_mut(i % m.len()) {
                w.failures = FailureFlags { steer_failed: true, steer_angle: *a, drive_failed: false };
            }
        }
        let m = RobotModel::new(m.id().clone(), BodyParams::default(), wheels).unwrap();
        let icr = icr.map(|(x, y)| Vec2 { x, y });
        let Ok(sol) = solve_mode(&m, mode, icr, TerrainParams::default()) else { return Ok(()) };
        let wanted = sol.command_twist(t, icr.map(|p| Vector2::new(p.x, p.y)));
        prop_assert!(sol.feasible.max_violation(wanted) < 1e-9, "command violates by {}", sol.feasible.max_violation(wanted));
        let out = InverseKinematics::new(&m).solve(wanted, None);
        prop_assert!(sol.feasible.max_violation(out.twist) < 1e-9);
        for (w, target) in m.wheels().iter().zip(&out.wheels) {
            if w.heading_fixed() {
                prop_assert!(target.lateral_error < 1e-9, "{}: lateral {}", w.id, target.lateral_error);
            }
        }
        let n_fixed = m.wheels().iter().filter(|w| w.heading_fixed()).count();
        prop_assert!(sol.dof() <= 3 && (n_fixed > 0 || mode != ModeRequest::Auto || sol.dof() == 3));
    }
}
