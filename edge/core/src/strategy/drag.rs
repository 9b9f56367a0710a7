//! Dragging a wheel whose drive has failed (paper sections V-C and V-D).
//!
//! A locked wheel slides on the ground with anisotropic Coulomb friction:
//! least when dragged along its rolling direction, most sideways (Fig. 10).
//! The functional wheels must carry that force (eq. 15) and its torque
//! (eq. 16). This module computes:
//! - the friction of a locked wheel for a sliding direction;
//! - how the functional wheels share a set of external forces: the
//!   minimum-norm contact forces that balance force and moment;
//! - the body-frame travel direction that needs the least peak wheel force
//!   (for a steered dragged wheel it puts the drag line through the
//!   functional wheels' centroid, Fig. 11a);
//! - the centre of rotation that needs the least peak wheel force
//!   (eqs. 15-16, Fig. 11b).

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::geom::{cross, unit};
use crate::model::RobotModel;

/// Ground parameters the failure strategy needs. Dimensionless coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TerrainParams {
    /// Peak tyre-ground friction coefficient of a rolling wheel (friction
    /// circle radius / normal load).
    pub mu: f64,
    /// Rolling-resistance coefficient c_rr.
    pub rolling: f64,
    /// Sliding friction of a locked wheel dragged along its rolling
    /// direction.
    pub drag_long: f64,
    /// Sliding friction of a locked wheel dragged sideways (≥ `drag_long`).
    pub drag_lat: f64,
}

impl Default for TerrainParams {
    /// Firm ground (concrete-like): μ 0.8, c_rr 0.015, locked-wheel drag
    /// 0.5 lengthwise and 0.8 sideways.
    fn default() -> Self {
        TerrainParams {
            mu: 0.8,
            rolling: 0.015,
            drag_long: 0.5,
            drag_lat: 0.8,
        }
    }
}

/// Friction force on a locked wheel with body-frame heading `heading` rad,
/// normal load `load` N, sliding with velocity `v` (any frame consistent
/// with `heading`), N. Anisotropic Coulomb: the components along and across
/// the wheel oppose the matching velocity components, weighted by
/// `drag_long` and `drag_lat`; magnitude `N·√(μl² cos²ψ + μt² sin²ψ)` for
/// a slide at angle ψ to the wheel. Zero when not sliding.
pub fn locked_wheel_force(
    t: &TerrainParams,
    heading: f64,
    load: f64,
    v: Vector2<f64>,
) -> Vector2<f64> {
    let speed = v.norm();
    if speed < 1e-9 {
        return Vector2::zeros();
    }
    let along = unit(heading);
    let across = Vector2::new(-along.y, along.x);
    let (vl, vt) = (v.dot(&along) / speed, v.dot(&across) / speed);
    -(along * (t.drag_long * vl) + across * (t.drag_lat * vt)) * load
}

/// Shares external forces among a set of functional wheels: the
/// minimum-norm contact forces `f_i` with `Σ f_i + F = 0` and
/// `Σ r_i × f_i + τ = 0`.
#[derive(Debug, Clone)]
pub struct ForceAllocator {
    pos: Vec<Vector2<f64>>,
    /// (B Bᵀ)⁻¹ for B = [[1, 0, −y_i], [0, 1, x_i]]ᵀ stacked.
    inv: Option<Matrix3<f64>>,
}

impl ForceAllocator {
    /// An allocator over the wheels at `pos` (body frame, m).
    pub fn new(pos: Vec<Vector2<f64>>) -> Self {
        let mut bbt = Matrix3::zeros();
        for p in &pos {
            bbt += Matrix3::new(
                1.0,
                0.0,
                -p.y,
                0.0,
                1.0,
                p.x,
                -p.y,
                p.x,
                p.x * p.x + p.y * p.y,
            );
        }
        let inv = if pos.len() >= 2 {
            bbt.try_inverse()
        } else {
            None
        };
        ForceAllocator { pos, inv }
    }

    /// Number of wheels.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True if there are none.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The contact forces balancing external force `force` N and moment
    /// `moment` N·m about the origin. `None` if the wheels cannot balance a
    /// moment (fewer than two).
    pub fn allocate(&self, force: Vector2<f64>, moment: f64) -> Option<Vec<Vector2<f64>>> {
        let inv = self.inv?;
        let lambda = inv * Vector3::new(-force.x, -force.y, -moment);
        Some(
            self.pos
                .iter()
                .map(|p| Vector2::new(lambda.x - p.y * lambda.z, lambda.y + p.x * lambda.z))
                .collect(),
        )
    }

    /// The largest contact force of [`ForceAllocator::allocate`], N;
    /// infinite when it cannot balance.
    pub fn peak(&self, force: Vector2<f64>, moment: f64) -> f64 {
        match self.allocate(force, moment) {
            Some(f) => f.iter().map(|x| x.norm()).fold(0.0, f64::max),
            None => f64::INFINITY,
        }
    }
}

/// A wheel being dragged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DraggedWheel {
    /// Its index in the model.
    pub index: usize,
    /// Its steering still works: it is turned along its velocity.
    pub steerable: bool,
    /// Its fixed body-frame heading if it cannot steer, rad.
    pub heading: f64,
    /// Its normal load, N.
    pub load: f64,
    /// Its position, body frame, m.
    pub position: Vector2<f64>,
}

/// Everything needed to evaluate drag for a configuration.
#[derive(Debug, Clone)]
pub struct DragProblem {
    /// The dragged wheels.
    pub dragged: Vec<DraggedWheel>,
    /// Functional (driving) wheels: (index, position, load).
    pub functional: Vec<(usize, Vector2<f64>, f64)>,
    /// Allocator over the functional wheels.
    pub allocator: ForceAllocator,
    /// The ground.
    pub terrain: TerrainParams,
}

impl DragProblem {
    /// The problem for `model` with normal loads `loads` N.
    pub fn new(model: &RobotModel, loads: &[f64], terrain: TerrainParams) -> Self {
        let mut dragged = Vec::new();
        let mut functional = Vec::new();
        for (i, w) in model.wheels().iter().enumerate() {
            if w.limits.passive {
                continue;
            }
            if w.failures.drive_failed {
                dragged.push(DraggedWheel {
                    index: i,
                    steerable: !w.failures.steer_failed,
                    heading: w.stuck_heading(),
                    load: loads[i],
                    position: w.position(),
                });
            } else {
                functional.push((i, w.position(), loads[i]));
            }
        }
        let allocator = ForceAllocator::new(functional.iter().map(|f| f.1).collect());
        DragProblem {
            dragged,
            functional,
            allocator,
            terrain,
        }
    }

    /// External force and moment about the origin (drag of the dragged
    /// wheels plus rolling resistance of the functional ones) when each body
    /// point p moves with velocity `vel(p)`.
    pub fn external(&self, vel: impl Fn(Vector2<f64>) -> Vector2<f64>) -> (Vector2<f64>, f64) {
        let mut force = Vector2::zeros();
        let mut moment = 0.0;
        for d in &self.dragged {
            let v = vel(d.position);
            let f = if d.steerable {
                // Steered along its own velocity: lengthwise drag.
                let n = v.norm();
                if n < 1e-9 {
                    Vector2::zeros()
                } else {
                    -v / n * (self.terrain.drag_long * d.load)
                }
            } else {
                locked_wheel_force(&self.terrain, d.heading, d.load, v)
            };
            force += f;
            moment += cross(d.position, f);
        }
        for (_, p, load) in &self.functional {
            let v = vel(*p);
            let n = v.norm();
            if n > 1e-9 {
                let f = -v / n * (self.terrain.rolling * load);
                force += f;
                moment += cross(*p, f);
            }
        }
        (force, moment)
    }

    /// Peak functional-wheel force to translate along body direction `dir`
    /// rad, N.
    pub fn peak_translate(&self, dir: f64) -> f64 {
        let u = unit(dir);
        let (f, m) = self.external(|_| u);
        self.allocator.peak(f, m)
    }

    /// Peak functional-wheel force to rotate about body point `c`, N.
    pub fn peak_rotate(&self, c: Vector2<f64>) -> f64 {
        let (f, m) = self.external(|p| {
            let r = p - c;
            let n = r.norm();
            if n < 1e-9 {
                Vector2::zeros()
            } else {
                Vector2::new(-r.y, r.x) / n
            }
        });
        self.allocator.peak(f, m)
    }

    /// The travel direction (rad, body frame, in [0, π); its opposite is as
    /// good) with the least peak force, searched over `allowed` if given.
    pub fn best_translation(&self) -> (f64, f64) {
        let mut best = (0.0, f64::INFINITY);
        let steps = 360;
        for k in 0..steps {
            let a = std::f64::consts::PI * k as f64 / steps as f64;
            let p = self.peak_translate(a);
            if p < best.1 - 1e-12 {
                best = (a, p);
            }
        }
        // Golden-section refinement around the best sample.
        let h = std::f64::consts::PI / steps as f64;
        let refined = golden(|a| self.peak_translate(a), best.0 - h, best.0 + h, 40);
        let pr = self.peak_translate(refined);
        if pr < best.1 {
            (refined.rem_euclid(std::f64::consts::PI), pr)
        } else {
            best
        }
    }

    /// The centre of rotation with the least peak force, searched over the
    /// points `candidates` (body frame, m). Returns (centre, peak).
    pub fn best_rotation(
        &self,
        candidates: impl IntoIterator<Item = Vector2<f64>>,
    ) -> (Vector2<f64>, f64) {
        let mut best = (Vector2::zeros(), f64::INFINITY);
        for c in candidates {
            let p = self.peak_rotate(c);
            if p < best.1 - 1e-12 {
                best = (c, p);
            }
        }
        best
    }
}

fn golden(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64, iters: usize) -> f64 {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..iters {
        if fc < fd {
            b = d;
            d = c;
            fd = fc;
            c = b - g * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + g * (b - a);
            fd = f(d);
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{BodyParams, Wheel};
    use crate::strategy::loads::level_loads;
    use approx::assert_relative_eq;
    use newheel_schemas::{RobotId, WheelId};

    fn square_with(fail: usize, steer_too: bool) -> RobotModel {
        let pts = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)];
        let mut wheels: Vec<Wheel> = pts
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
            .collect();
        wheels[fail].failures.drive_failed = true;
        wheels[fail].failures.steer_failed = steer_too;
        RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), wheels).unwrap()
    }

    #[test]
    fn sideways_drag_costs_more_than_lengthwise() {
        let t = TerrainParams::default();
        let long = locked_wheel_force(&t, 0.0, 100.0, Vector2::new(1.0, 0.0));
        let lat = locked_wheel_force(&t, 0.0, 100.0, Vector2::new(0.0, 1.0));
        assert_relative_eq!(long.norm(), 50.0, epsilon = 1e-9);
        assert_relative_eq!(lat.norm(), 80.0, epsilon = 1e-9);
        assert!(long.x < 0.0 && lat.y < 0.0);
    }

    #[test]
    fn allocation_balances_force_and_moment() {
        let a = ForceAllocator::new(vec![
            Vector2::new(0.3, 0.3),
            Vector2::new(-0.3, 0.3),
            Vector2::new(-0.3, -0.3),
        ]);
        let f = Vector2::new(-10.0, 3.0);
        let m = 1.5;
        let fs = a.allocate(f, m).unwrap();
        let sum: Vector2<f64> = fs.iter().sum();
        assert_relative_eq!(sum, -f, epsilon = 1e-9);
        let mom: f64 = fs.iter().zip(&a.pos).map(|(fi, p)| cross(*p, *fi)).sum();
        assert_relative_eq!(mom, -m, epsilon = 1e-9);
    }

    #[test]
    fn best_translation_puts_the_drag_line_through_the_functional_centroid() {
        // w1 at (0.3, 0.3) dead; functional centroid at (−0.1, −0.1): the
        // line through both runs at 45°.
        let m = square_with(0, false);
        let p = DragProblem::new(&m, &level_loads(&m), TerrainParams::default());
        let (dir, peak) = p.best_translation();
        assert_relative_eq!(dir, std::f64::consts::FRAC_PI_4, epsilon = 1e-3);
        assert!(peak < p.peak_translate(0.0) - 1e-6);
    }

    #[test]
    fn rotating_about_a_steered_dead_wheel_needs_least_force() {
        let m = square_with(0, false);
        let p = DragProblem::new(&m, &level_loads(&m), TerrainParams::default());
        let at_wheel = p.peak_rotate(Vector2::new(0.3, 0.3));
        let at_centre = p.peak_rotate(Vector2::zeros());
        assert!(at_wheel < 0.5 * at_centre, "{at_wheel} vs {at_centre}");
    }
}
