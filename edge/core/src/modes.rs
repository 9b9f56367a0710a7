//! Motion modes as linear constraints on the body twist (paper Fig. 6).
//!
//! Every mode and every failure is expressed the same way: a *line
//! constraint* says that body point `p` may only move along direction `h`
//! (a wheel with a fixed heading cannot move sideways; an Ackermann axle
//! line through `p` perpendicular to `h` must hold the ICR). For the twist
//! ξ = (vx, vy, ω) about the origin that is one linear equation,
//!
//! ```text
//! −sin h · (vx − ω p_y) + cos h · (vy + ω p_x) = 0
//! ⇔ [−sin h, cos h, p_x cos h + p_y sin h] · ξ = 0.
//! ```
//!
//! The feasible twists are the null space of the stacked rows. One
//! mechanism gives every case: no rows is omnidirectional (3 DOF); rows
//! that all describe one line are Ackermann, tricycle or diff-drive (2 DOF,
//! ICR on that line); two parallel distinct lines leave translation only,
//! two crossing lines rotation about their crossing only (1 DOF); three
//! independent rows leave the robot immobile.
//!
//! The null space is computed once per configuration from the symmetric
//! eigen-decomposition of CᵀC, in coordinates where ω is scaled by the
//! robot's characteristic radius L so that metres per second and radians
//! per second weigh alike. A tick then only applies the 3×3 projector.

use nalgebra::{Matrix3, SymmetricEigen, Vector2, Vector3};
use newheel_schemas::Twist2;

use crate::geom::{cross, unit, wrap_angle};

/// Body point `point` may move only along body-frame direction `heading`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineConstraint {
    /// The constrained body point, m.
    pub point: Vector2<f64>,
    /// The only direction it may move in, rad (body frame).
    pub heading: f64,
}

impl LineConstraint {
    /// The constraint row in unscaled twist coordinates.
    pub fn row(&self) -> Vector3<f64> {
        let (s, c) = self.heading.sin_cos();
        Vector3::new(-s, c, self.point.x * c + self.point.y * s)
    }

    /// The constraint's violation by `twist`: the sideways velocity of the
    /// point, m/s.
    pub fn violation(&self, twist: Twist2) -> f64 {
        self.row().dot(&Vector3::new(twist.vx, twist.vy, twist.wz))
    }
}

/// The structure of a feasible set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Feasible {
    /// Every twist (no constraints).
    Omni,
    /// ICR on one line: `point` may move only along `heading`, and the body
    /// may rotate about any point of the axle line through `point`
    /// perpendicular to `heading`.
    Line {
        /// A point on the axle line, m.
        point: Vector2<f64>,
        /// The allowed direction of travel at the point, rad.
        heading: f64,
    },
    /// Translation along `heading` only.
    Translate {
        /// Direction, rad (body frame).
        heading: f64,
    },
    /// Rotation about `centre` only.
    Rotate {
        /// The fixed ICR, m.
        centre: Vector2<f64>,
    },
    /// Nothing.
    Immobile,
}

/// The set of twists a configuration allows.
#[derive(Debug, Clone, PartialEq)]
pub struct FeasibleSet {
    constraints: Vec<LineConstraint>,
    /// Orthogonal projector onto the null space, scaled coordinates.
    projector: Matrix3<f64>,
    /// Length that scales ω, m.
    scale: f64,
    dof: u8,
    shape: Feasible,
}

/// Relative tolerance below which a singular value counts as zero.
const RANK_TOL: f64 = 1e-9;

impl FeasibleSet {
    /// The feasible set of `constraints` for a robot of characteristic
    /// radius `scale` m.
    pub fn new(constraints: Vec<LineConstraint>, scale: f64) -> Self {
        let scale = if scale.is_finite() && scale > 0.0 {
            scale
        } else {
            1.0
        };
        let mut ctc = Matrix3::zeros();
        for c in &constraints {
            let mut r = c.row();
            r.z /= scale;
            let n = r.norm();
            if n > 0.0 {
                let u = r / n;
                ctc += u * u.transpose();
            }
        }
        let eig = SymmetricEigen::new(ctc);
        let top = eig.eigenvalues.iter().cloned().fold(0.0, f64::max).max(1.0);
        let mut projector = Matrix3::zeros();
        let mut dof = 0u8;
        let mut null = Vec::new();
        for k in 0..3 {
            if eig.eigenvalues[k] <= RANK_TOL * top {
                let v: Vector3<f64> = eig.eigenvectors.column(k).into();
                projector += v * v.transpose();
                null.push(v);
                dof += 1;
            }
        }
        let shape = classify(&constraints, &null, scale, dof);
        FeasibleSet {
            constraints,
            projector,
            scale,
            dof,
            shape,
        }
    }

    /// No constraints: 3 DOF.
    pub fn omni(scale: f64) -> Self {
        Self::new(Vec::new(), scale)
    }

    /// Feasible degrees of freedom, 0 to 3.
    pub fn dof(&self) -> u8 {
        self.dof
    }

    /// The structure.
    pub fn shape(&self) -> Feasible {
        self.shape
    }

    /// The stacked constraints.
    pub fn constraints(&self) -> &[LineConstraint] {
        &self.constraints
    }

    /// The feasible twist closest to `twist` (least squares with ω weighed
    /// by the characteristic radius). A feasible twist comes back as it is.
    pub fn project(&self, twist: Twist2) -> Twist2 {
        if self.dof == 3 {
            return twist;
        }
        let z = Vector3::new(twist.vx, twist.vy, twist.wz * self.scale);
        let p = self.projector * z;
        Twist2 {
            vx: p.x,
            vy: p.y,
            wz: p.z / self.scale,
        }
    }

    /// How many of the feasible degrees of freedom the actuators can
    /// drive: the rank of the actuator rows (each a linear map from the
    /// unscaled twist to one wheel velocity component) on the feasible
    /// set. Below [`FeasibleSet::dof`] some feasible motion moves no
    /// actuated wheel: one steerable wheel alone cannot turn the body
    /// about itself, so it cannot do omni.
    pub fn actuated_dof(&self, rows: &[Vector3<f64>]) -> u8 {
        let mut gram = Matrix3::zeros();
        for r in rows {
            let mut u = *r;
            u.z /= self.scale;
            let v = self.projector * u;
            let n = v.norm();
            if n > 0.0 {
                let v = v / n;
                gram += v * v.transpose();
            }
        }
        let eig = SymmetricEigen::new(gram);
        let top = eig.eigenvalues.iter().cloned().fold(0.0, f64::max);
        if top <= 0.0 {
            return 0;
        }
        let rank = eig.eigenvalues.iter().filter(|&&e| e > 1e-6 * top).count() as u8;
        rank.min(self.dof)
    }

    /// The largest constraint violation of `twist`, m/s.
    pub fn max_violation(&self, twist: Twist2) -> f64 {
        self.constraints
            .iter()
            .map(|c| c.violation(twist).abs())
            .fold(0.0, f64::max)
    }
}

fn classify(cs: &[LineConstraint], null: &[Vector3<f64>], scale: f64, dof: u8) -> Feasible {
    match dof {
        3 => Feasible::Omni,
        2 => {
            // All rows describe one line; take the first (they agree).
            let c = cs[0];
            Feasible::Line {
                point: c.point,
                heading: wrap_angle(c.heading),
            }
        }
        1 => {
            let v = null[0];
            let w = v.z / scale;
            if w.abs() < 1e-9 * (v.x.abs() + v.y.abs()).max(1e-300) {
                Feasible::Translate {
                    heading: v.y.atan2(v.x),
                }
            } else {
                // ICR of (vx, vy, w): (−vy/w, vx/w).
                Feasible::Rotate {
                    centre: Vector2::new(-v.y / w, v.x / w),
                }
            }
        }
        _ => Feasible::Immobile,
    }
}

/// The point of the axle line of `(point, heading)` closest to `q`.
pub fn closest_on_axle(point: Vector2<f64>, heading: f64, q: Vector2<f64>) -> Vector2<f64> {
    let axle = unit(heading + std::f64::consts::FRAC_PI_2);
    point + axle * (q - point).dot(&axle)
}

/// The lateral-to-yaw remap of the constrained 2-DOF modes (paper V-B):
/// a twist given at the axle point `pivot` (m) with `heading` as the front
/// keeps its forward component, and its lateral component becomes extra
/// yaw rate, `ω += v_lat / radius`, `radius` in m. The result is exactly
/// feasible: the pivot moves along the front only.
pub fn remap_lateral_to_yaw(twist_at_pivot: Twist2, heading: f64, radius: f64) -> (f64, f64) {
    let f = unit(heading);
    let v = Vector2::new(twist_at_pivot.vx, twist_at_pivot.vy);
    let forward = v.dot(&f);
    let lateral = cross(f, v);
    (forward, twist_at_pivot.wz + lateral / radius)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn lc(x: f64, y: f64, h: f64) -> LineConstraint {
        LineConstraint {
            point: Vector2::new(x, y),
            heading: h,
        }
    }

    #[test]
    fn no_constraints_is_omni() {
        let f = FeasibleSet::omni(0.4);
        assert_eq!(f.dof(), 3);
        assert_eq!(f.shape(), Feasible::Omni);
    }

    #[test]
    fn one_stuck_wheel_is_a_line() {
        let f = FeasibleSet::new(vec![lc(-0.3, 0.3, 0.0)], 0.4);
        assert_eq!(f.dof(), 2);
        assert!(matches!(f.shape(), Feasible::Line { .. }));
        // A lateral twist projects to something that respects the row.
        let p = f.project(Twist2 {
            vx: 0.2,
            vy: 0.3,
            wz: 0.1,
        });
        assert!(f.max_violation(p) < 1e-12);
    }

    #[test]
    fn collinear_parallel_wheels_keep_two_dof() {
        // Two wheels on one axle (x = −0.3), both heading forward.
        let f = FeasibleSet::new(vec![lc(-0.3, 0.3, 0.0), lc(-0.3, -0.3, 0.0)], 0.4);
        assert_eq!(f.dof(), 2);
    }

    #[test]
    fn parallel_distinct_lines_translate_only() {
        let f = FeasibleSet::new(vec![lc(-0.3, 0.3, 0.0), lc(0.3, 0.3, 0.0)], 0.4);
        assert_eq!(f.dof(), 1);
        match f.shape() {
            Feasible::Translate { heading } => {
                assert_relative_eq!(wrap_angle(heading * 2.0), 0.0, epsilon = 1e-9)
            }
            s => panic!("{s:?}"),
        }
    }

    #[test]
    fn crossing_lines_rotate_about_the_crossing() {
        // Wheel at (0.3, 0) heading forward, wheel at (0, 0.3) heading left:
        // axles x = 0.3... no: axle of the first is the line x = 0.3, of the
        // second y = 0.3; they cross at (0.3, 0.3).
        let f = FeasibleSet::new(
            vec![lc(0.3, 0.0, 0.0), lc(0.0, 0.3, std::f64::consts::FRAC_PI_2)],
            0.4,
        );
        assert_eq!(f.dof(), 1);
        match f.shape() {
            Feasible::Rotate { centre } => {
                assert_relative_eq!(centre, Vector2::new(0.3, 0.3), epsilon = 1e-9)
            }
            s => panic!("{s:?}"),
        }
    }

    #[test]
    fn three_independent_rows_immobilise() {
        let f = FeasibleSet::new(
            vec![
                lc(0.3, 0.0, 0.0),
                lc(0.0, 0.3, 1.5707963),
                lc(-0.3, -0.3, 0.7),
            ],
            0.4,
        );
        assert_eq!(f.dof(), 0);
        assert_eq!(f.shape(), Feasible::Immobile);
        let p = f.project(Twist2 {
            vx: 1.0,
            vy: 1.0,
            wz: 1.0,
        });
        assert!(p.vx.abs() + p.vy.abs() + p.wz.abs() < 1e-9);
    }

    #[test]
    fn one_steerable_wheel_drives_two_of_three_dof() {
        let f = FeasibleSet::omni(0.4);
        // One steerable wheel at (0.3, 0): its contact velocity.
        let (px, py) = (0.3, 0.0);
        let rows = [Vector3::new(1.0, 0.0, -py), Vector3::new(0.0, 1.0, px)];
        assert_eq!(f.actuated_dof(&rows), 2);
        // A second one elsewhere drives all three.
        let more = [
            rows[0],
            rows[1],
            Vector3::new(1.0, 0.0, 0.3),
            Vector3::new(0.0, 1.0, -0.3),
        ];
        assert_eq!(f.actuated_dof(&more), 3);
        assert_eq!(f.actuated_dof(&[]), 0);
    }

    #[test]
    fn remap_turns_lateral_into_yaw() {
        let (fwd, w) = remap_lateral_to_yaw(
            Twist2 {
                vx: 0.0,
                vy: 0.5,
                wz: 0.0,
            },
            0.0,
            0.5,
        );
        assert_relative_eq!(fwd, 0.0);
        assert_relative_eq!(w, 1.0);
    }
}
