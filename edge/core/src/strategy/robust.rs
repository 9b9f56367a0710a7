//! A rotation centre that stays cheap when the body does not turn exactly
//! about it (paper V-D, Fig. 11b, eq. 16).
//!
//! The centre of rotation with the least nominal peak wheel force sits on
//! a dead (steer and drive failed) wheel: it only pivots there. That is a
//! knife edge: a few millimetres of ICR error (wheel slip, a misjudged
//! stuck heading, odometry) make the locked wheel slide sideways, and the
//! peak force jumps by an order of magnitude. The paper's rule is the
//! opposite: shift the ICR away from the failed wheel, so that it is
//! dragged along its rolling direction with a lever the functional wheels
//! can balance.
//!
//! This module picks the centre that minimises the worst-case peak force
//! over an ICR error disc of radius ρ ([`ICR_ERROR_M`] by default):
//! `worst(c) = max_{|δ| ≤ ρ} peak_rotate(c + δ)`, with the disc sampled at
//! its centre, [`RING_SAMPLES`] angles on its boundary and as many on the
//! half-radius ring, turned by half a step (see [`disc_offsets`]). It also
//! reports the knife-edge (least nominal force) centre and the paper's
//! "away from the failed wheel" centre (the functional wheels' centroid,
//! projected on the axle line in the line modes) for comparison. Worst
//! cases within [`ROBUST_TOLERANCE`] of the least count as equal, and the
//! centre nearest the wheels wins among them.

use nalgebra::Vector2;

use super::drag::DragProblem;

/// The default radius of the ICR error disc, m: about the error of a
/// wheel-odometry ICR estimate on a half-metre robot.
pub const ICR_ERROR_M: f64 = 0.05;

/// Worst-case peaks within this fraction of the least one count as equal,
/// and the centre nearest the wheels among them wins. Away from a dead
/// wheel the worst case is nearly flat along its axle and creeps down
/// towards the translation peak as the centre goes to infinity (a far
/// centre is almost a translation): without a tolerance the "best" centre
/// would sit at the edge of the search, far outside the body, for a
/// gain of about 1 N, while the yaw rate is capped by its reach. 5 % is
/// well inside the uncertainty of the friction coefficients.
pub const ROBUST_TOLERANCE: f64 = 0.05;

/// Samples on each ring of the error disc (the boundary and the
/// half-radius ring).
pub const RING_SAMPLES: usize = 16;

/// One rule's centre of rotation and what rotating about it costs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentreChoice {
    /// The centre, body frame, m.
    pub centre: Vector2<f64>,
    /// Peak functional-wheel force rotating exactly about `centre`, N.
    pub peak_n: f64,
    /// Largest peak functional-wheel force rotating about any point of the
    /// ICR error disc around `centre` (as sampled by [`disc_offsets`]), N.
    pub worst_peak_n: f64,
}

/// The three rules side by side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentreComparison {
    /// Least worst-case peak force over the error disc (to within
    /// [`ROBUST_TOLERANCE`], nearest the wheels): the one to use.
    pub robust: CentreChoice,
    /// Least nominal peak force (on a dead wheel: the wheel itself).
    pub knife_edge: CentreChoice,
    /// The paper's rule: the functional wheels' centroid (projected on the
    /// axle line in the line modes).
    pub away: CentreChoice,
    /// Radius of the ICR error disc, m.
    pub icr_error_m: f64,
}

/// The offsets (m) at which the error disc of radius `rho` m is sampled:
/// its centre first, then [`RING_SAMPLES`] evenly spaced points on the
/// boundary (from angle 0), then as many on the half-radius ring, turned by
/// half a step so the two rings interleave. 33 points; the worst case of a
/// peak that grows with the error is on the boundary, the inner ring
/// catches a peak inside.
pub fn disc_offsets(rho: f64) -> Vec<Vector2<f64>> {
    let step = std::f64::consts::TAU / RING_SAMPLES as f64;
    let ring = |r: f64, phase: f64| {
        (0..RING_SAMPLES).map(move |k| {
            let a = phase + step * k as f64;
            Vector2::new(a.cos(), a.sin()) * r
        })
    };
    std::iter::once(Vector2::zeros())
        .chain(ring(rho, 0.0))
        .chain(ring(0.5 * rho, 0.5 * step))
        .collect()
}

impl DragProblem {
    /// Worst-case peak force rotating about `c` m under an ICR error of up
    /// to `rho` m ([`disc_offsets`] sampling), N. Never below
    /// [`DragProblem::peak_rotate`] at `c`.
    pub fn worst_rotate(&self, c: Vector2<f64>, rho: f64) -> f64 {
        worst_below(self, c, &disc_offsets(rho), f64::INFINITY).unwrap_or(f64::INFINITY)
    }

    /// The [`CentreChoice`] for centre `c` m and error radius `rho` m.
    pub fn choose_centre(&self, c: Vector2<f64>, rho: f64) -> CentreChoice {
        CentreChoice {
            centre: c,
            peak_n: self.peak_rotate(c),
            worst_peak_n: self.worst_rotate(c, rho),
        }
    }

    /// Compares the rules over the candidate centres `candidates` (body
    /// frame, m) for an error radius `rho` m; `away` m is the paper's
    /// centre. The robust centre is the candidate with the least worst
    /// case to within [`ROBUST_TOLERANCE`], and of those the one with the
    /// least reach ([`DragProblem::reach`]). Exact over the candidates:
    /// the least worst case is found visiting them by increasing nominal
    /// peak (a lower bound of the worst case) and stopping once it exceeds
    /// the best worst case so far; a disc evaluation stops as soon as it
    /// exceeds that too.
    pub fn compare_centres(
        &self,
        candidates: &[Vector2<f64>],
        away: Vector2<f64>,
        rho: f64,
    ) -> CentreComparison {
        let mut nominal: Vec<(Vector2<f64>, f64)> = candidates
            .iter()
            .map(|&c| (c, self.peak_rotate(c)))
            .filter(|(_, p)| p.is_finite())
            .collect();
        // Stable: ties keep the candidates' order.
        nominal.sort_by(|a, b| a.1.total_cmp(&b.1));
        let offsets = disc_offsets(rho);
        let unusable = CentreChoice {
            centre: candidates.first().copied().unwrap_or(away),
            peak_n: f64::INFINITY,
            worst_peak_n: f64::INFINITY,
        };
        let mut least = f64::INFINITY;
        for &(c, p) in &nominal {
            if p >= least {
                break;
            }
            if let Some(w) = worst_below(self, c, &offsets, least) {
                least = w;
            }
        }
        // Within the tolerance, the nearest to the wheels.
        let bound = least * (1.0 + ROBUST_TOLERANCE) + 1e-9;
        let mut near: Vec<(Vector2<f64>, f64, f64)> = nominal
            .iter()
            .filter(|(_, p)| *p < bound)
            .map(|&(c, p)| (c, p, self.reach(c)))
            .collect();
        near.sort_by(|a, b| a.2.total_cmp(&b.2));
        let robust = near
            .iter()
            .find_map(|&(c, p, _)| {
                worst_below(self, c, &offsets, bound).map(|w| CentreChoice {
                    centre: c,
                    peak_n: p,
                    worst_peak_n: w,
                })
            })
            .unwrap_or(unusable);
        let knife_edge = nominal
            .first()
            .map_or(unusable, |&(c, _)| self.choose_centre(c, rho));
        CentreComparison {
            robust,
            knife_edge,
            away: self.choose_centre(away, rho),
            icr_error_m: rho,
        }
    }

    /// Distance from `c` m to the farthest dragged or functional wheel, m:
    /// the yaw rate turning about `c` is capped by it, so a far centre
    /// turns slowly (it is nearly a translation).
    pub fn reach(&self, c: Vector2<f64>) -> f64 {
        self.dragged
            .iter()
            .map(|d| d.position)
            .chain(self.functional.iter().map(|f| f.1))
            .map(|p| (p - c).norm())
            .fold(0.0, f64::max)
    }
}

/// The paper's "away from the failed wheel" centre, body frame, m: the
/// functional wheels' centroid, projected on the axle line through `point`
/// m with travel heading `heading` rad when `line` is given. `None`
/// without functional wheels.
pub fn away_centre(
    problem: &DragProblem,
    line: Option<(Vector2<f64>, f64)>,
) -> Option<Vector2<f64>> {
    if problem.functional.is_empty() {
        return None;
    }
    let sum: Vector2<f64> = problem.functional.iter().map(|f| f.1).sum();
    let centroid = sum / problem.functional.len() as f64;
    Some(match line {
        Some((point, heading)) => {
            let axle = Vector2::new(-heading.sin(), heading.cos());
            point + axle * axle.dot(&(centroid - point))
        }
        None => centroid,
    })
}

/// The worst peak over `c + offsets`, or `None` as soon as one reaches
/// `bound` N.
fn worst_below(
    problem: &DragProblem,
    c: Vector2<f64>,
    offsets: &[Vector2<f64>],
    bound: f64,
) -> Option<f64> {
    let mut worst = 0.0f64;
    for d in offsets {
        let p = problem.peak_rotate(c + d);
        if p >= bound || p.is_nan() {
            return None;
        }
        worst = worst.max(p);
    }
    Some(worst)
}

#[cfg(test)]
mod tests;
