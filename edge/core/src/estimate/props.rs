//! Property tests of the pose filter: wheel-only equivalence and a sound
//! covariance whatever comes in.

use super::*;
use crate::kinematics::Odometry;
use proptest::prelude::*;

const CENTROID: Vector2<f64> = Vector2::new(0.3, 0.0);

fn input(twist: Twist2) -> WheelOdometryInput {
    WheelOdometryInput {
        twist,
        centroid: CENTROID,
        yaw_rate_variance: 1e-3,
        stationary: false,
        valid: true,
    }
}

fn twist_strategy() -> impl Strategy<Value = Twist2> {
    (-2.0..2.0f64, -2.0..2.0f64, -3.0..3.0f64).prop_map(|(vx, vy, wz)| Twist2 { vx, vy, wz })
}

fn dt_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(-0.01),
        Just(f64::NAN),
        1e-6..0.1f64,
        0.1..500.0f64
    ]
}

proptest! {
    /// Without gyros, or disabled, the pose is `Odometry::integrate`'s,
    /// bit for bit.
    #[test]
    fn without_gyros_or_disabled_the_pose_is_wheel_odometry_exactly(
        steps in proptest::collection::vec((twist_strategy(), dt_strategy(), any::<bool>(), -0.5..0.5f64), 1..60),
        start in (-5.0..5.0f64, -5.0..5.0f64, -3.1..3.1f64),
    ) {
        let pose = Pose2 { x: start.0, y: start.1, theta: start.2 };
        let mut odom = Odometry::at(pose);
        let mut none = PoseFilter::new(FusionConfig::default(), pose, 4);
        let off = FusionConfig { enabled: false, ..FusionConfig::default() };
        let mut disabled = PoseFilter::new(off, pose, 4);
        for (tw, dt, valid, g) in steps {
            let w = WheelOdometryInput { valid, ..input(tw) };
            if valid {
                odom.integrate(tw, dt);
            }
            let a = none.step(dt, &w, &[None, Some(f64::NAN), None, None]);
            let b = disabled.step(dt, &w, &[Some(g), Some(g), Some(g), Some(g)]);
            prop_assert_eq!(a.pose, odom.pose);
            prop_assert_eq!(b.pose, odom.pose);
            prop_assert_eq!(a.gyros_used + b.gyros_used, 0);
            if valid {
                prop_assert_eq!(a.twist, tw);
            }
        }
    }

    /// The covariance is finite, symmetric and positive semi-definite
    /// whatever comes in.
    #[test]
    fn covariance_stays_finite_symmetric_and_psd(
        steps in proptest::collection::vec((
            twist_strategy(),
            dt_strategy(),
            proptest::collection::vec(prop_oneof![Just(None), Just(Some(f64::NAN)), (-3.0..3.0f64).prop_map(Some)], 0..6),
            prop_oneof![Just(f64::INFINITY), Just(f64::NAN), Just(-1.0), Just(0.0), 1e-6..20.0f64],
            any::<bool>(),
            any::<bool>(),
        ), 1..80),
    ) {
        let mut f = PoseFilter::new(FusionConfig::default(), Pose2::default(), 4);
        for (tw, dt, gyros, var, stationary, valid) in steps {
            let w = WheelOdometryInput { twist: tw, centroid: CENTROID, yaw_rate_variance: var, stationary, valid };
            let out = f.step(dt, &w, &gyros);
            prop_assert!(out.pose.is_finite() && out.twist.is_finite());
            let p = f.covariance_matrix();
            prop_assert!(p.iter().all(|v| v.is_finite()));
            prop_assert_eq!(p, p.transpose());
            let scale = p.diagonal().max().max(1.0);
            let min = p.symmetric_eigen().eigenvalues.min();
            prop_assert!(min >= -1e-9 * scale, "eigenvalue {} of {}", min, p);
            let (b, vb) = f.bias();
            prop_assert!(b.is_finite() && vb.is_finite() && vb >= 0.0);
        }
    }
}
