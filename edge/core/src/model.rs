//! The robot model: a body and N wheel modules mounted anywhere on it.
//!
//! A model is built once per configuration (every join, leave, failure and
//! ejection builds a new one) and checked on construction, so the
//! kinematics can assume it is sane.

use nalgebra::Vector2;
use newheel_schemas::{FailureFlags, Mount, RobotId, Vec2, WheelId, WheelLimits};
use serde::{Deserialize, Serialize};

use crate::geom::{v2, wrap_angle};

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.80665;

/// Two wheels whose steering axes are closer than this, m, are "on one spot".
pub const MIN_WHEEL_SPACING: f64 = 1e-3;

/// Most wheels a model may have. Far above any NeWheel build; it bounds
/// memory for models built from network announcements.
pub const MAX_WHEELS: usize = 256;

/// One wheel module as the body sees it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wheel {
    /// The module id.
    pub id: WheelId,
    /// Where it is mounted, body frame.
    pub mount: Mount,
    /// What it can do.
    pub limits: WheelLimits,
    /// Which actuators have failed.
    pub failures: FailureFlags,
}

impl Wheel {
    /// A healthy wheel with default limits at `(x, y)` and mount yaw 0.
    pub fn new(id: WheelId, x: f64, y: f64) -> Self {
        Wheel {
            id,
            mount: Mount { x, y, yaw: 0.0 },
            limits: WheelLimits::default(),
            failures: FailureFlags::HEALTHY,
        }
    }

    /// The steering-axis position, body frame, m.
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.mount.x, self.mount.y)
    }

    /// It has a drive motor that works.
    pub fn can_drive(&self) -> bool {
        !self.limits.passive && !self.failures.drive_failed
    }

    /// It has a steering motor that works.
    pub fn can_steer(&self) -> bool {
        !self.limits.passive && !self.failures.steer_failed
    }

    /// Its heading is fixed relative to the body (failed steering).
    pub fn heading_fixed(&self) -> bool {
        !self.limits.passive && self.failures.steer_failed
    }

    /// The body-frame heading of a stuck wheel, rad.
    pub fn stuck_heading(&self) -> f64 {
        wrap_angle(self.mount.yaw + self.failures.steer_angle)
    }
}

/// Body parameters used by the failure strategy and the simulator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyParams {
    /// Mass of the body without modules, kg.
    pub mass: f64,
    /// Yaw inertia of the body without modules about its centre of mass,
    /// kg·m². `None` derives it from the footprint as a uniform plate.
    pub inertia: Option<f64>,
    /// Centre of mass of the body without modules, body frame, m.
    pub cog: Vec2,
    /// Outline of the body, body frame, m; empty derives it from the wheels.
    pub footprint: Vec<Vec2>,
    /// The least margin an ejection may leave between the centre of mass
    /// and the support polygon of the other wheels, m (0 to
    /// [`MAX_STABILITY_MARGIN_M`]; default
    /// [`crate::stability::STABILITY_MARGIN_M`]). Larger for a tall body
    /// or rough ground, where a bump tips what is barely inside.
    pub stability_margin_m: f64,
}

/// The largest stability margin a robot may ask for, m.
pub const MAX_STABILITY_MARGIN_M: f64 = 1.0;

impl Default for BodyParams {
    /// A 10 kg body with its centre of mass at the body origin.
    fn default() -> Self {
        BodyParams {
            mass: 10.0,
            inertia: None,
            cog: Vec2::default(),
            footprint: Vec::new(),
            stability_margin_m: crate::stability::STABILITY_MARGIN_M,
        }
    }
}

/// Why a model was refused. Each variant names the offending field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// No wheels.
    #[error("robot {robot}: a robot needs at least one wheel")]
    NoWheels {
        /// The robot.
        robot: RobotId,
    },
    /// More than [`MAX_WHEELS`] wheels.
    #[error("robot {robot}: {count} wheels; the limit is {MAX_WHEELS}")]
    TooManyWheels {
        /// The robot.
        robot: RobotId,
        /// How many were given.
        count: usize,
    },
    /// A number is NaN or infinite.
    #[error("{field} is not a finite number ({value})")]
    NotFinite {
        /// Dotted path of the field, e.g. `wheels.w1.radius`.
        field: String,
        /// The value.
        value: f64,
    },
    /// A number that must be positive is not.
    #[error("{field} must be > 0, got {value}")]
    NotPositive {
        /// Dotted path of the field.
        field: String,
        /// The value.
        value: f64,
    },
    /// Two wheels share an id.
    #[error("wheels.{id}: duplicate wheel id")]
    DuplicateId {
        /// The id.
        id: WheelId,
    },
    /// Two wheels are mounted on one spot.
    #[error("wheels.{a} and wheels.{b} are mounted on one spot ({x:.4}, {y:.4}) m")]
    SameSpot {
        /// First wheel.
        a: WheelId,
        /// Second wheel.
        b: WheelId,
        /// Where, m.
        x: f64,
        /// Where, m.
        y: f64,
    },
    /// Steering limits are not ordered.
    #[error("wheels.{id}.steer_limits: min {min} must be below max {max}")]
    BadSteerLimits {
        /// The wheel.
        id: WheelId,
        /// The lower limit, rad.
        min: f64,
        /// The upper limit, rad.
        max: f64,
    },
    /// A stuck steering angle lies outside the steering limits.
    #[error("wheels.{id}.steer_angle {angle} rad is outside its steer_limits")]
    StuckOutsideLimits {
        /// The wheel.
        id: WheelId,
        /// The angle, rad.
        angle: f64,
    },
    /// A body field is wrong.
    #[error("body.{field}: {reason}")]
    Body {
        /// The field.
        field: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// A checked robot model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotModel {
    id: RobotId,
    body: BodyParams,
    wheels: Vec<Wheel>,
}

fn finite(field: impl FnOnce() -> String, value: f64) -> Result<(), ModelError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(ModelError::NotFinite {
            field: field(),
            value,
        })
    }
}

fn positive(field: impl Fn() -> String, value: f64) -> Result<(), ModelError> {
    finite(&field, value)?;
    if value > 0.0 {
        Ok(())
    } else {
        Err(ModelError::NotPositive {
            field: field(),
            value,
        })
    }
}

fn check_wheel(w: &Wheel) -> Result<(), ModelError> {
    let f = |name: &str| {
        let id = w.id.clone();
        let name = name.to_owned();
        move || format!("wheels.{id}.{name}")
    };
    finite(f("x"), w.mount.x)?;
    finite(f("y"), w.mount.y)?;
    finite(f("yaw"), w.mount.yaw)?;
    positive(f("radius"), w.limits.radius)?;
    positive(f("max_speed"), w.limits.max_speed)?;
    positive(f("max_accel"), w.limits.max_accel)?;
    positive(f("max_steer_rate"), w.limits.max_steer_rate)?;
    positive(f("max_drive_force"), w.limits.max_drive_force)?;
    positive(f("mass"), w.limits.mass)?;
    finite(f("steer_angle"), w.failures.steer_angle)?;
    if let Some([lo, hi]) = w.limits.steer_limits {
        finite(f("steer_limits"), lo)?;
        finite(f("steer_limits"), hi)?;
        if lo >= hi {
            return Err(ModelError::BadSteerLimits {
                id: w.id.clone(),
                min: lo,
                max: hi,
            });
        }
        let a = w.failures.steer_angle;
        if w.failures.steer_failed && (a < lo - 1e-9 || a > hi + 1e-9) {
            return Err(ModelError::StuckOutsideLimits {
                id: w.id.clone(),
                angle: a,
            });
        }
    }
    Ok(())
}

impl RobotModel {
    /// Checks and builds a model.
    pub fn new(id: RobotId, body: BodyParams, wheels: Vec<Wheel>) -> Result<Self, ModelError> {
        if wheels.is_empty() {
            return Err(ModelError::NoWheels { robot: id });
        }
        if wheels.len() > MAX_WHEELS {
            return Err(ModelError::TooManyWheels {
                robot: id,
                count: wheels.len(),
            });
        }
        positive(|| "body.mass".to_owned(), body.mass)?;
        if let Some(i) = body.inertia {
            positive(|| "body.inertia".to_owned(), i)?;
        }
        finite(|| "body.cog".to_owned(), body.cog.x)?;
        finite(|| "body.cog".to_owned(), body.cog.y)?;
        let margin = body.stability_margin_m;
        if !(0.0..=MAX_STABILITY_MARGIN_M).contains(&margin) {
            return Err(ModelError::Body {
                field: "stability_margin",
                reason: format!("{margin} m is not within 0 to {MAX_STABILITY_MARGIN_M} m"),
            });
        }
        for (k, p) in body.footprint.iter().enumerate() {
            if !p.is_finite() {
                return Err(ModelError::Body {
                    field: "footprint",
                    reason: format!("point {k} is not finite"),
                });
            }
        }
        if !body.footprint.is_empty() && body.footprint.len() < 3 {
            return Err(ModelError::Body {
                field: "footprint",
                reason: "a footprint needs at least 3 points".to_owned(),
            });
        }
        for w in &wheels {
            check_wheel(w)?;
        }
        for (i, a) in wheels.iter().enumerate() {
            for b in &wheels[i + 1..] {
                if a.id == b.id {
                    return Err(ModelError::DuplicateId { id: a.id.clone() });
                }
                if (a.position() - b.position()).norm() < MIN_WHEEL_SPACING {
                    return Err(ModelError::SameSpot {
                        a: a.id.clone(),
                        b: b.id.clone(),
                        x: a.mount.x,
                        y: a.mount.y,
                    });
                }
            }
        }
        Ok(RobotModel { id, body, wheels })
    }

    /// The robot id.
    pub fn id(&self) -> &RobotId {
        &self.id
    }

    /// The body parameters.
    pub fn body(&self) -> &BodyParams {
        &self.body
    }

    /// The wheels, in a stable order (the order given).
    pub fn wheels(&self) -> &[Wheel] {
        &self.wheels
    }

    /// Number of wheels.
    pub fn len(&self) -> usize {
        self.wheels.len()
    }

    /// Always false: a model has at least one wheel.
    pub fn is_empty(&self) -> bool {
        self.wheels.is_empty()
    }

    /// The index of a wheel.
    pub fn index_of(&self, id: &WheelId) -> Option<usize> {
        self.wheels.iter().position(|w| &w.id == id)
    }

    /// A wheel by id.
    pub fn wheel(&self, id: &WheelId) -> Option<&Wheel> {
        self.wheels.iter().find(|w| &w.id == id)
    }

    /// A copy with one wheel's failure flags replaced.
    pub fn with_failures(&self, id: &WheelId, failures: FailureFlags) -> Result<Self, ModelError> {
        let mut wheels = self.wheels.clone();
        if let Some(w) = wheels.iter_mut().find(|w| &w.id == id) {
            w.failures = failures;
        }
        RobotModel::new(self.id.clone(), self.body.clone(), wheels)
    }

    /// A copy without one wheel (an ejection or a leave); `None` if it was
    /// the last wheel or is not there.
    pub fn without(&self, id: &WheelId) -> Option<Self> {
        let wheels: Vec<Wheel> = self
            .wheels
            .iter()
            .filter(|w| &w.id != id)
            .cloned()
            .collect();
        if wheels.len() == self.wheels.len() {
            return None;
        }
        RobotModel::new(self.id.clone(), self.body.clone(), wheels).ok()
    }

    /// Centroid of the wheel mounts, body frame, m.
    pub fn centroid(&self) -> Vector2<f64> {
        let sum: Vector2<f64> = self.wheels.iter().map(Wheel::position).sum();
        sum / self.wheels.len() as f64
    }

    /// Centroid of the mounts of the wheels that can drive; the wheel
    /// centroid if none can.
    pub fn driven_centroid(&self) -> Vector2<f64> {
        let driven: Vec<Vector2<f64>> = self
            .wheels
            .iter()
            .filter(|w| w.can_drive())
            .map(Wheel::position)
            .collect();
        if driven.is_empty() {
            self.centroid()
        } else {
            driven.iter().sum::<Vector2<f64>>() / driven.len() as f64
        }
    }

    /// Largest distance of a wheel from the wheel centroid, m (at least
    /// 0.05 m). The length that makes a yaw rate comparable to a speed.
    pub fn characteristic_radius(&self) -> f64 {
        let c = self.centroid();
        self.wheels
            .iter()
            .map(|w| (w.position() - c).norm())
            .fold(0.05, f64::max)
    }

    /// Total mass including modules, kg.
    pub fn total_mass(&self) -> f64 {
        self.body.mass + self.wheels.iter().map(|w| w.limits.mass).sum::<f64>()
    }

    /// Centre of mass including modules, body frame, m.
    pub fn total_cog(&self) -> Vector2<f64> {
        let m = self.total_mass();
        let body = v2(self.body.cog) * self.body.mass;
        let wheels: Vector2<f64> = self
            .wheels
            .iter()
            .map(|w| w.position() * w.limits.mass)
            .sum();
        (body + wheels) / m
    }

    /// Yaw inertia of the whole robot about its centre of mass, kg·m².
    pub fn total_inertia(&self) -> f64 {
        let cog = self.total_cog();
        let body_i = self.body.inertia.unwrap_or_else(|| {
            // Uniform rectangle over the footprint's (or the wheels')
            // bounding box.
            let pts: Vec<Vector2<f64>> = if self.body.footprint.is_empty() {
                self.wheels.iter().map(Wheel::position).collect()
            } else {
                self.body.footprint.iter().map(|p| v2(*p)).collect()
            };
            let (mut lo, mut hi) = (pts[0], pts[0]);
            for p in &pts {
                lo = lo.inf(p);
                hi = hi.sup(p);
            }
            let d = hi - lo;
            self.body.mass * (d.x * d.x + d.y * d.y) / 12.0
        });
        let body_offset = (v2(self.body.cog) - cog).norm_squared() * self.body.mass;
        let wheels: f64 = self
            .wheels
            .iter()
            .map(|w| w.limits.mass * (w.position() - cog).norm_squared())
            .sum();
        body_i + body_offset + wheels
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wid(s: &str) -> WheelId {
        WheelId::new(s).unwrap()
    }

    fn square() -> Vec<Wheel> {
        vec![
            Wheel::new(wid("w1"), 0.3, 0.3),
            Wheel::new(wid("w2"), -0.3, 0.3),
            Wheel::new(wid("w3"), -0.3, -0.3),
            Wheel::new(wid("w4"), 0.3, -0.3),
        ]
    }

    fn rid() -> RobotId {
        RobotId::new("r1").unwrap()
    }

    #[test]
    fn accepts_a_square() {
        let m = RobotModel::new(rid(), BodyParams::default(), square()).unwrap();
        assert_eq!(m.len(), 4);
        assert!(m.centroid().norm() < 1e-12);
        assert!((m.characteristic_radius() - 0.3 * 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn refuses_nan_naming_the_field() {
        let mut w = square();
        w[1].mount.x = f64::NAN;
        let e = RobotModel::new(rid(), BodyParams::default(), w).unwrap_err();
        assert!(
            matches!(&e, ModelError::NotFinite { field, .. } if field == "wheels.w2.x"),
            "{e}"
        );
    }

    #[test]
    fn refuses_bad_radius_duplicates_and_one_spot() {
        let mut w = square();
        w[0].limits.radius = 0.0;
        let e = RobotModel::new(rid(), BodyParams::default(), w).unwrap_err();
        assert!(matches!(&e, ModelError::NotPositive { field, .. } if field == "wheels.w1.radius"));

        let mut w = square();
        w[3].id = wid("w1");
        assert!(matches!(
            RobotModel::new(rid(), BodyParams::default(), w),
            Err(ModelError::DuplicateId { .. })
        ));

        let mut w = square();
        w[3].mount.x = -0.3;
        w[3].mount.y = 0.3;
        assert!(matches!(
            RobotModel::new(rid(), BodyParams::default(), w),
            Err(ModelError::SameSpot { .. })
        ));
        assert!(matches!(
            RobotModel::new(rid(), BodyParams::default(), vec![]),
            Err(ModelError::NoWheels { .. })
        ));
    }

    #[test]
    fn refuses_unordered_steer_limits() {
        let mut w = square();
        w[2].limits.steer_limits = Some([1.0, -1.0]);
        assert!(matches!(
            RobotModel::new(rid(), BodyParams::default(), w),
            Err(ModelError::BadSteerLimits { .. })
        ));
    }

    #[test]
    fn mass_properties_of_a_symmetric_robot() {
        let m = RobotModel::new(rid(), BodyParams::default(), square()).unwrap();
        assert!((m.total_mass() - 22.0).abs() < 1e-12);
        assert!(m.total_cog().norm() < 1e-12);
        // plate 0.6 × 0.6 m of 10 kg plus four 3 kg points at r² = 0.18.
        let expect = 10.0 * 0.72 / 12.0 + 4.0 * 3.0 * 0.18;
        assert!((m.total_inertia() - expect).abs() < 1e-12);
    }

    #[test]
    fn without_removes_one_wheel() {
        let m = RobotModel::new(rid(), BodyParams::default(), square()).unwrap();
        let n = m.without(&wid("w2")).unwrap();
        assert_eq!(n.len(), 3);
        assert!(n.wheel(&wid("w2")).is_none());
        assert!(m.without(&wid("nope")).is_none());
    }
}
