//! Static normal load on each wheel from the layout (a rigid plate on N
//! supports).
//!
//! With more than three wheels the problem is statically indeterminate; we
//! take the minimum-norm distribution that satisfies force and moment
//! balance (the pseudo-inverse of the 3×N equilibrium matrix), which is the
//! equal-stiffness-suspension answer. A wheel that would need a negative
//! (pulling) load is given zero and the rest re-solved, so the result is
//! always physical while the centre of mass is inside the support polygon.

use nalgebra::{Matrix3, Vector2, Vector3};

use crate::model::{GRAVITY, RobotModel};

/// Normal loads in model wheel order, N, for gravity `g` m/s² normal to the
/// ground. Sums to the robot's weight.
pub fn static_loads(model: &RobotModel, g: f64) -> Vec<f64> {
    static_loads_at(model, model.total_cog(), model.total_mass() * g)
}

/// Loads for standard gravity on level ground.
pub fn level_loads(model: &RobotModel) -> Vec<f64> {
    static_loads(model, GRAVITY)
}

/// Loads for a total weight `weight` N acting at body point `cog` m.
pub fn static_loads_at(model: &RobotModel, cog: Vector2<f64>, weight: f64) -> Vec<f64> {
    let pos: Vec<Vector2<f64>> = model.wheels().iter().map(|w| w.position()).collect();
    let n = pos.len();
    let mut active = vec![true; n];
    let mut loads = vec![0.0; n];
    for _ in 0..n {
        // Equilibrium rows: Σ N_i = W, Σ N_i x_i = W c_x, Σ N_i y_i = W c_y.
        // Minimum norm: N = Aᵀ (A Aᵀ)⁻¹ b, with A Aᵀ a 3×3 of sums.
        let mut aat = Matrix3::zeros();
        for (p, _) in pos.iter().zip(&active).filter(|(_, a)| **a) {
            let a = Vector3::new(1.0, p.x, p.y);
            aat += a * a.transpose();
        }
        let b = Vector3::new(weight, weight * cog.x, weight * cog.y);
        let lambda = match aat.try_inverse() {
            Some(inv) => inv * b,
            None => aat
                .pseudo_inverse(1e-12)
                .map(|p| p * b)
                .unwrap_or_else(|_| {
                    let k = active.iter().filter(|a| **a).count().max(1) as f64;
                    Vector3::new(weight / k, 0.0, 0.0)
                }),
        };
        let mut negative = false;
        for i in 0..n {
            loads[i] = if active[i] {
                lambda.dot(&Vector3::new(1.0, pos[i].x, pos[i].y))
            } else {
                0.0
            };
            if loads[i] < -1e-9 {
                negative = true;
            }
        }
        if !negative {
            break;
        }
        // Drop the most negative support and re-solve.
        if let Some(worst) = (0..n)
            .filter(|&i| active[i])
            .min_by(|&a, &b| loads[a].total_cmp(&loads[b]))
        {
            active[worst] = false;
        }
    }
    for l in &mut loads {
        *l = l.max(0.0);
    }
    loads
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{BodyParams, Wheel};
    use approx::assert_relative_eq;
    use newheel_schemas::{RobotId, WheelId};

    fn model(pts: &[(f64, f64)]) -> RobotModel {
        let wheels = pts
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{i}")).unwrap(), x, y))
            .collect();
        RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), wheels).unwrap()
    }

    #[test]
    fn symmetric_square_shares_equally() {
        let m = model(&[(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)]);
        let l = level_loads(&m);
        let w = m.total_mass() * GRAVITY;
        for x in &l {
            assert_relative_eq!(*x, w / 4.0, epsilon = 1e-9);
        }
    }

    #[test]
    fn loads_balance_force_and_moment_for_any_layout() {
        let m = model(&[
            (0.5, 0.1),
            (-0.2, 0.4),
            (-0.3, -0.35),
            (0.25, -0.3),
            (0.0, 0.05),
        ]);
        let l = level_loads(&m);
        let w = m.total_mass() * GRAVITY;
        let c = m.total_cog();
        let sum: f64 = l.iter().sum();
        let mx: f64 = l.iter().zip(m.wheels()).map(|(n, wh)| n * wh.mount.x).sum();
        let my: f64 = l.iter().zip(m.wheels()).map(|(n, wh)| n * wh.mount.y).sum();
        assert_relative_eq!(sum, w, epsilon = 1e-9);
        assert_relative_eq!(mx, w * c.x, epsilon = 1e-9);
        assert_relative_eq!(my, w * c.y, epsilon = 1e-9);
        assert!(l.iter().all(|n| *n >= 0.0));
    }
}
