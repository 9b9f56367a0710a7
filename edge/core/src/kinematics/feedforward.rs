//! Second-order feed-forward (paper eq. 2).
//!
//! In the inertial frame eq. 2 reads `a_i = a_B + α × r_i − ω² r_i`. A
//! wheel module steers relative to the body, so what it needs is the rate
//! of change of its *body-frame* velocity `v_i = v + ω × r_i`:
//! `d/dt v_i = v̇ + α × r_i`, where `v̇` is the derivative of the body-frame
//! velocity components (the inertial acceleration minus `ω × v`; the
//! centripetal `−ω² r_i` term is what the rotating frame absorbs). From it:
//! - rim acceleration `ṡ_i = (v_i · v̇_i) / |v_i|` (sign follows a flip);
//! - steering rate `β̇_i = (v_i × v̇_i) / |v_i|²`.

use newheel_schemas::Twist2;

use super::ik::ZERO_SPEED;

/// Feed-forward for one wheel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelFeedForward {
    /// Rim acceleration along the commanded (possibly flipped) heading, m/s².
    pub accel: f64,
    /// Steering rate, rad/s.
    pub heading_rate: f64,
}

/// Feed-forward of a wheel at body point `(x, y)` for body twist `twist`
/// and its time derivative `dtwist` (both about the origin, body frame;
/// `dtwist` in m/s² and rad/s²). `flipped` says the wheel drives backwards
/// along its heading.
pub fn wheel_feedforward(
    twist: Twist2,
    dtwist: Twist2,
    x: f64,
    y: f64,
    flipped: bool,
) -> WheelFeedForward {
    let vx = twist.vx - twist.wz * y;
    let vy = twist.vy + twist.wz * x;
    let ax = dtwist.vx - dtwist.wz * y;
    let ay = dtwist.vy + dtwist.wz * x;
    let v2 = vx * vx + vy * vy;
    if v2 <= ZERO_SPEED * ZERO_SPEED {
        return WheelFeedForward::default();
    }
    let v = v2.sqrt();
    let accel = (vx * ax + vy * ay) / v;
    WheelFeedForward {
        accel: if flipped { -accel } else { accel },
        heading_rate: (vx * ay - vy * ax) / v2,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn matches_finite_differences() {
        let tw = Twist2 {
            vx: 0.4,
            vy: -0.1,
            wz: 0.6,
        };
        let dtw = Twist2 {
            vx: 0.3,
            vy: 0.2,
            wz: -0.5,
        };
        let (x, y) = (0.25, -0.4);
        let h = 1e-6;
        let at = |t: f64| {
            let tw = Twist2 {
                vx: tw.vx + dtw.vx * t,
                vy: tw.vy + dtw.vy * t,
                wz: tw.wz + dtw.wz * t,
            };
            let vx = tw.vx - tw.wz * y;
            let vy = tw.vy + tw.wz * x;
            (vx.hypot(vy), vy.atan2(vx))
        };
        let (s0, b0) = at(0.0);
        let (s1, b1) = at(h);
        let ff = wheel_feedforward(tw, dtw, x, y, false);
        assert_relative_eq!(ff.accel, (s1 - s0) / h, epsilon = 1e-5);
        assert_relative_eq!(ff.heading_rate, (b1 - b0) / h, epsilon = 1e-5);
        let flipped = wheel_feedforward(tw, dtw, x, y, true);
        assert_relative_eq!(flipped.accel, -ff.accel);
    }

    #[test]
    fn zero_speed_wheel_gets_no_feedforward() {
        let ff = wheel_feedforward(
            Twist2::ZERO,
            Twist2 {
                vx: 1.0,
                vy: 0.0,
                wz: 0.0,
            },
            0.3,
            0.3,
            false,
        );
        assert_eq!(ff, WheelFeedForward::default());
    }
}
