//! Static stability: the support polygon of a robot's wheel contacts and
//! how far inside it the centre of mass lies.
//!
//! A body on wheels stands while its centre of mass projects inside the
//! convex hull of the contacts (passive casters included). The margin is
//! the signed distance from the centre of mass to the hull's boundary:
//! positive inside, negative outside, and never positive for fewer than
//! three non-collinear contacts (two wheels are a line, and a line cannot
//! hold a body up). An ejection that would leave less than
//! [`STABILITY_MARGIN_M`] is refused: the robot would tip, or be one bump
//! from it.

use nalgebra::Vector2;
use newheel_schemas::WheelId;

use crate::geom::cross;
use crate::model::RobotModel;

/// The least margin an ejection may leave between the centre of mass and
/// the support polygon's boundary, m.
pub const STABILITY_MARGIN_M: f64 = 0.05;

/// The convex hull of `points`, counter-clockwise, without collinear
/// points (Andrew's monotone chain). Fewer than three points, or collinear
/// ones, give the extreme points only.
pub fn convex_hull(points: &[Vector2<f64>]) -> Vec<Vector2<f64>> {
    let mut p: Vec<Vector2<f64>> = points
        .iter()
        .copied()
        .filter(|q| q.x.is_finite() && q.y.is_finite())
        .collect();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup_by(|a, b| (*a - *b).norm() < 1e-12);
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Vector2<f64>>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in iter {
            while hull.len() >= start + 2 {
                let (a, b) = (hull[hull.len() - 2], hull[hull.len() - 1]);
                if cross(b - a, *q - a) <= 1e-12 {
                    hull.pop();
                } else {
                    break;
                }
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

/// Distance from `p` to the segment `a`–`b`, m.
fn segment_distance(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let len2 = ab.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Signed distance from `p` to the boundary of the counter-clockwise convex
/// polygon `hull`, m: positive inside, negative outside. A hull of fewer
/// than three points has no inside: the result is minus the distance to
/// it (0 on it). An empty hull gives −∞.
pub fn signed_margin(hull: &[Vector2<f64>], p: Vector2<f64>) -> f64 {
    match hull.len() {
        0 => f64::NEG_INFINITY,
        1 => -(p - hull[0]).norm(),
        2 => -segment_distance(p, hull[0], hull[1]),
        n => {
            let mut inside = true;
            let mut nearest = f64::INFINITY;
            for i in 0..n {
                let (a, b) = (hull[i], hull[(i + 1) % n]);
                if cross(b - a, p - a) < 0.0 {
                    inside = false;
                }
                nearest = nearest.min(segment_distance(p, a, b));
            }
            if inside { nearest } else { -nearest }
        }
    }
}

/// Why an ejection was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "ejecting {wheel} would tip the robot: the centre of mass ({cog_x:.3}, {cog_y:.3}) m would be {margin_m:.3} m inside the other wheels' support polygon (negative is outside), and {required_m:.3} m is needed"
)]
pub struct Unstable {
    /// The wheel.
    pub wheel: WheelId,
    /// The margin it would leave, m (negative: outside).
    pub margin_m: f64,
    /// The margin needed, m.
    pub required_m: f64,
    /// The centre of mass without it, body frame, m.
    pub cog_x: f64,
    /// The centre of mass without it, body frame, m.
    pub cog_y: f64,
}

impl RobotModel {
    /// The support polygon: the convex hull of every wheel's contact
    /// (passive casters included), body frame, counter-clockwise, m.
    pub fn support_polygon(&self) -> Vec<Vector2<f64>> {
        let pts: Vec<Vector2<f64>> = self.wheels().iter().map(|w| w.position()).collect();
        convex_hull(&pts)
    }

    /// How far inside the support polygon the centre of mass lies, m
    /// (negative: outside; never positive on fewer than three wheels).
    pub fn stability_margin(&self) -> f64 {
        signed_margin(&self.support_polygon(), self.total_cog())
    }
}

/// Checks that the robot still stands, with at least `required_m` of
/// margin, once wheel `id` is gone; returns the margin it would leave, m.
///
/// # Errors
///
/// [`Unstable`] with the numbers, also when `id` is the last wheel.
pub fn check_ejection(model: &RobotModel, id: &WheelId, required_m: f64) -> Result<f64, Unstable> {
    let refuse = |margin_m: f64, cog: Vector2<f64>| Unstable {
        wheel: id.clone(),
        margin_m,
        required_m,
        cog_x: cog.x,
        cog_y: cog.y,
    };
    let Some(rest) = model.without(id) else {
        return Err(refuse(f64::NEG_INFINITY, model.total_cog()));
    };
    let margin = rest.stability_margin();
    if margin >= required_m {
        Ok(margin)
    } else {
        Err(refuse(margin, rest.total_cog()))
    }
}

#[cfg(test)]
mod tests;
