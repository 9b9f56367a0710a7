//! Tyre slip under a drag plan: the slip a rolling tyre needs to carry its
//! planned force, and the measurements corrected for it.
//!
//! A tyre passes force to the ground only by slipping (the model of
//! [`TerrainParams::cornering_stiffness`] and
//! [`TerrainParams::slip_damping`]):
//! - **lengthwise** the rim runs faster than the ground by
//!   `F_l / (slip_damping·N)`;
//! - **sideways** the contact moves at a slip angle α to the wheel's
//!   heading, `F_t = cornering_stiffness·N·|v|·sin α / max(|v|, floor)`.
//!
//! The drag allocation ([`super::ForceAllocator`]) shares a dragged
//! wheel's load among the functional wheels as force *vectors*: a wheel
//! in front of an off-centre dead wheel must also push sideways to hold
//! the body's heading (dead-drag-3: about 15 N of 58.8 N of load). A wheel
//! pointed exactly along its velocity gives no side force, so the body
//! crabs until the slip angles appear by themselves: the body moves
//! where the wheels do not say (2 cm/s at 0.5 m/s), and the front wheel's
//! drive, left to carry the moment alone, saturates. Steering each
//! functional wheel by its slip angle makes the tyres carry the plan while
//! the body moves as commanded; the odometry then takes the slip back out
//! of what the wheels measure (the heading it set, the rim speed the
//! force costs), so the fit sees the body's motion, not the tyres'.
//!
//! The compliances are a model: on a real robot they are calibrated on
//! the ground (a wheel driven against a known force, or the side slip
//! measured on a circle). An error in them leaves part of the slip
//! unexplained, as wheel odometry did before, in proportion.

use nalgebra::Vector2;

use crate::geom::{unit, wrap_angle};
use crate::kinematics::WheelMeasurement;

use super::drag::{TYRE_SLIP_SPEED_FLOOR_MPS, TerrainParams};

/// The largest slip angle the plan steers into, rad: beyond ~0.15 rad
/// (8.6°) a tyre's side force no longer grows linearly with it.
pub const MAX_SLIP_ANGLE_RAD: f64 = 0.15;

/// Below this rim speed, m/s, no slip angle is steered: the contact is
/// about still and the heading is held.
pub const MIN_SLIP_SPEED_MPS: f64 = 0.05;

/// One wheel's planned slip.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TyreSlip {
    /// Heading minus the direction the contact moves (its sign taken along
    /// the signed rim speed), rad: added to the target heading.
    pub angle: f64,
    /// Rim speed minus ground speed along the heading, m/s (signed like the
    /// rim speed's force).
    pub speed: f64,
}

impl TyreSlip {
    /// No slip.
    pub const ZERO: TyreSlip = TyreSlip {
        angle: 0.0,
        speed: 0.0,
    };
}

/// The slip with which a tyre at body-frame `heading` rad, rolling at
/// signed rim speed `speed` m/s under normal load `load` N, carries the
/// body-frame contact force `force` N on `terrain`. `steerable`: the slip
/// angle can be steered (otherwise it is 0: a stuck wheel's side force
/// comes from the body's own crab).
pub fn slip_for(
    terrain: &TerrainParams,
    force: Vector2<f64>,
    heading: f64,
    speed: f64,
    load: f64,
    steerable: bool,
) -> TyreSlip {
    let finite = force.x.is_finite() && force.y.is_finite() && heading.is_finite();
    if !finite || !speed.is_finite() || load <= 0.0 || !load.is_finite() {
        return TyreSlip::ZERO;
    }
    let along = unit(heading);
    let across = Vector2::new(-along.y, along.x);
    let longitudinal = if terrain.slip_damping > 0.0 {
        force.dot(&along) / (terrain.slip_damping * load)
    } else {
        0.0
    };
    let angle =
        if steerable && speed.abs() >= MIN_SLIP_SPEED_MPS && terrain.cornering_stiffness > 0.0 {
            let sin = force.dot(&across) * speed.abs().max(TYRE_SLIP_SPEED_FLOOR_MPS)
                / (terrain.cornering_stiffness * load * speed);
            sin.clamp(-1.0, 1.0)
                .asin()
                .clamp(-MAX_SLIP_ANGLE_RAD, MAX_SLIP_ANGLE_RAD)
        } else {
            0.0
        };
    TyreSlip {
        angle,
        speed: longitudinal,
    }
}

/// `m` with the planned slip taken out: the heading the contact moves
/// along and the ground speed under the rim.
pub fn compensate(m: WheelMeasurement, slip: TyreSlip) -> WheelMeasurement {
    WheelMeasurement {
        heading: wrap_angle(m.heading - slip.angle),
        speed: m.speed - slip.speed,
        valid: m.valid,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ground() -> TerrainParams {
        TerrainParams::default()
    }

    /// The tyre law of the module doc, as the simulator applies it.
    fn tyre_force(
        t: &TerrainParams,
        heading: f64,
        v: Vector2<f64>,
        rim: f64,
        load: f64,
    ) -> Vector2<f64> {
        let along = unit(heading);
        let across = Vector2::new(-along.y, along.x);
        let fl = t.slip_damping * load * (rim - v.dot(&along));
        let ft = -t.cornering_stiffness * load * v.dot(&across)
            / v.norm().max(TYRE_SLIP_SPEED_FLOOR_MPS);
        along * fl + across * ft
    }

    #[test]
    fn a_tyre_steered_by_its_slip_carries_the_planned_force() {
        let t = ground();
        let load = 58.8;
        for (heading, speed) in [(0.3, 0.5), (0.3, -0.5), (-2.0, 0.2), (1.0, 0.06)] {
            let force = Vector2::new(20.0, -12.0);
            let s = slip_for(&t, force, heading, speed, load, true);
            // The contact moves along the plan's heading at the plan's
            // speed; the wheel points α off it and its rim runs s faster.
            let v = unit(heading) * speed;
            let got = tyre_force(
                &t,
                heading + s.angle,
                v,
                speed * s.angle.cos() + s.speed,
                load,
            );
            assert!(
                (got - force).norm() < 0.05 * force.norm(),
                "{heading} {speed}: {got:?}"
            );
        }
    }

    #[test]
    fn a_stuck_or_still_wheel_steers_no_slip_angle() {
        let t = ground();
        let f = Vector2::new(0.0, 10.0);
        assert_eq!(slip_for(&t, f, 0.0, 0.5, 50.0, false).angle, 0.0);
        assert_eq!(slip_for(&t, f, 0.0, 0.001, 50.0, true).angle, 0.0);
        assert_eq!(slip_for(&t, f, 0.0, 0.5, 0.0, true), TyreSlip::ZERO);
        assert_eq!(
            slip_for(&t, Vector2::new(f64::NAN, 0.0), 0.0, 0.5, 50.0, true),
            TyreSlip::ZERO
        );
    }

    #[test]
    fn the_compensated_measurement_is_the_contact_motion() {
        let m = WheelMeasurement {
            heading: 0.52,
            speed: 0.51,
            valid: true,
        };
        let c = compensate(
            m,
            TyreSlip {
                angle: 0.02,
                speed: 0.01,
            },
        );
        assert!((c.heading - 0.5).abs() < 1e-12 && (c.speed - 0.5).abs() < 1e-12);
        assert!(c.valid);
    }

    proptest! {
        /// The slip angle is bounded and its side force has the planned sign.
        #[test]
        fn the_slip_angle_is_bounded_and_pushes_the_right_way(
            fx in -60.0f64..60.0, fy in -60.0f64..60.0, heading in -3.1f64..3.1,
            speed in -1.0f64..1.0, load in 1.0f64..100.0,
        ) {
            let t = ground();
            let force = Vector2::new(fx, fy);
            let s = slip_for(&t, force, heading, speed, load, true);
            prop_assert!(s.angle.abs() <= MAX_SLIP_ANGLE_RAD + 1e-12);
            prop_assert!(s.speed.is_finite());
            if speed.abs() >= MIN_SLIP_SPEED_MPS {
                let v = unit(heading) * speed;
                let side = tyre_force(&t, heading + s.angle, v, speed, load);
                let across = Vector2::new(-heading.sin(), heading.cos());
                let planned = force.dot(&across);
                if planned.abs() > 1e-6 {
                    prop_assert!(side.dot(&across) * planned > 0.0);
                }
            }
        }
    }
}
