//! Small planar-geometry helpers shared by the control core: angle
//! wrapping, the SE(2) exponential map and conversions between the wire
//! types of `newheel-schemas` and nalgebra vectors.

use nalgebra::Vector2;
use newheel_schemas::{Pose2, Twist2, Vec2};
use std::f64::consts::{PI, TAU};

/// Wraps an angle to (−π, π], rad.
pub fn wrap_angle(a: f64) -> f64 {
    // Fast path for the common case of an angle within one turn of the
    // range (sums and differences of wrapped angles); fmod otherwise.
    let r = if a > PI && a <= 3.0 * PI {
        a - TAU
    } else if a <= -PI && a > -3.0 * PI {
        a + TAU
    } else if a > -PI && a <= PI {
        a
    } else {
        (a + PI).rem_euclid(TAU) - PI
    };
    if r <= -PI { r + TAU } else { r }
}

/// `v` as a nalgebra vector.
pub fn v2(v: Vec2) -> Vector2<f64> {
    Vector2::new(v.x, v.y)
}

/// The unit vector at `angle` rad.
pub fn unit(angle: f64) -> Vector2<f64> {
    let (s, c) = angle.sin_cos();
    Vector2::new(c, s)
}

/// The 2-D cross product `a × b` (the z component).
pub fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Rotates `v` by `angle` rad.
pub fn rotate(v: Vector2<f64>, angle: f64) -> Vector2<f64> {
    let (s, c) = angle.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Velocity in the body frame of the body point `p` (m) under `twist`
/// (about the body origin): `v + ω × p` (eq. 1).
pub fn point_velocity(twist: Twist2, p: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(twist.vx - twist.wz * p.y, twist.vy + twist.wz * p.x)
}

/// Moves a twist given at body point `c` (its (vx, vy) is the velocity of
/// `c`) to the body origin.
pub fn twist_at_origin(twist_at_c: Twist2, c: Vector2<f64>) -> Twist2 {
    // v_o = v_c + ω × (0 − c)
    Twist2 {
        vx: twist_at_c.vx + twist_at_c.wz * c.y,
        vy: twist_at_c.vy - twist_at_c.wz * c.x,
        wz: twist_at_c.wz,
    }
}

/// The instantaneous centre of rotation of a twist about the origin, body
/// frame, m; `None` when |ω| is below `eps` rad/s (pure translation or
/// standing still).
pub fn icr_of(twist: Twist2, eps: f64) -> Option<Vector2<f64>> {
    if twist.wz.abs() < eps {
        None
    } else {
        Some(Vector2::new(-twist.vy / twist.wz, twist.vx / twist.wz))
    }
}

/// Integrates a body twist held for `dt` s from `pose` with the SE(2)
/// exponential map (exact for a constant twist; no Euler drift when
/// driving while rotating).
pub fn integrate_pose(pose: Pose2, twist: Twist2, dt: f64) -> Pose2 {
    let dth = twist.wz * dt;
    let (dx, dy) = if dth.abs() < 1e-9 {
        // Second-order series of the exact map.
        let half = 0.5 * dth;
        (
            (twist.vx - half * twist.vy) * dt,
            (twist.vy + half * twist.vx) * dt,
        )
    } else {
        let (s, c) = dth.sin_cos();
        (
            (s * twist.vx - (1.0 - c) * twist.vy) / twist.wz,
            ((1.0 - c) * twist.vx + s * twist.vy) / twist.wz,
        )
    };
    let d = rotate(Vector2::new(dx, dy), pose.theta);
    Pose2 {
        x: pose.x + d.x,
        y: pose.y + d.y,
        theta: wrap_angle(pose.theta + dth),
    }
}

/// The world position of body point `p` at `pose`.
pub fn body_to_world(pose: Pose2, p: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(pose.x, pose.y) + rotate(p, pose.theta)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn wrap_is_half_open() {
        assert_relative_eq!(wrap_angle(PI), PI);
        assert_relative_eq!(wrap_angle(-PI), PI);
        assert_relative_eq!(wrap_angle(3.0 * PI / 2.0), -PI / 2.0, epsilon = 1e-12);
        assert_relative_eq!(wrap_angle(-7.0), -7.0 + TAU, epsilon = 1e-12);
    }

    proptest::proptest! {
        /// The fast path agrees with the plain fmod definition.
        #[test]
        fn wrap_matches_fmod(a in -100.0..100.0f64) {
            let slow = {
                let r = (a + PI).rem_euclid(TAU) - PI;
                if r <= -PI { r + TAU } else { r }
            };
            let fast = wrap_angle(a);
            proptest::prop_assert!((fast - slow).abs() < 1e-12 || (fast - slow).abs() > TAU - 1e-12);
            proptest::prop_assert!(fast > -PI && fast <= PI);
        }
    }

    #[test]
    fn exp_map_of_a_quarter_circle() {
        // 1 m/s forward at 1 rad/s for π/2 s: a quarter circle of radius 1.
        let p = integrate_pose(
            Pose2::default(),
            Twist2 {
                vx: 1.0,
                vy: 0.0,
                wz: 1.0,
            },
            PI / 2.0,
        );
        assert_relative_eq!(p.x, 1.0, epsilon = 1e-12);
        assert_relative_eq!(p.y, 1.0, epsilon = 1e-12);
        assert_relative_eq!(p.theta, PI / 2.0, epsilon = 1e-12);
    }

    #[test]
    fn exp_map_small_step_matches_many_steps() {
        let t = Twist2 {
            vx: 0.4,
            vy: -0.2,
            wz: 0.7,
        };
        let one = integrate_pose(Pose2::default(), t, 2.0);
        let mut many = Pose2::default();
        for _ in 0..2000 {
            many = integrate_pose(many, t, 0.001);
        }
        assert_relative_eq!(one.x, many.x, epsilon = 1e-9);
        assert_relative_eq!(one.y, many.y, epsilon = 1e-9);
        assert_relative_eq!(one.theta, many.theta, epsilon = 1e-9);
    }

    #[test]
    fn icr_has_zero_velocity() {
        let t = Twist2 {
            vx: 0.3,
            vy: 0.1,
            wz: -0.5,
        };
        let c = icr_of(t, 1e-9).unwrap();
        assert_relative_eq!(point_velocity(t, c).norm(), 0.0, epsilon = 1e-12);
        let moved = twist_at_origin(
            Twist2 {
                vx: 0.0,
                vy: 0.0,
                wz: 1.0,
            },
            Vector2::new(1.0, 2.0),
        );
        assert_relative_eq!(
            icr_of(moved, 1e-9).unwrap(),
            Vector2::new(1.0, 2.0),
            epsilon = 1e-12
        );
    }
}
