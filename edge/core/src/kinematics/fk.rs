//! Forward kinematics and odometry (paper eqs. 3, 4 and 7).
//!
//! Each measured wheel gives its velocity vector `s_i (cos β_i, sin β_i)`
//! (rim speed from the drive encoder times the wheel radius, eq. 7). A
//! rigid body moving with twist ξ = (vx, vy, ω) about the origin gives
//! wheel i the velocity `A_i ξ` with `A_i = [[1, 0, −y_i], [0, 1, x_i]]`.
//! The body twist is the least-squares solution over any subset of wheels,
//! `ξ = (AᵀA)⁻¹ Aᵀ b`: the pseudo-inverse of eq. 3, valid for any layout.
//! (The averaging formula some controllers use is right only when the
//! wheels are centred on the origin.) AᵀA depends on the mounts only, so it
//! is a 3×3 sum; no SVD is needed per tick.
//!
//! Each wheel's residual `|b_i − A_i ξ|` is the slip and fault signal: a
//! wheel whose measured motion disagrees with the rigid-body motion of the
//! rest stands out.

use nalgebra::{Matrix3, Vector3};
use newheel_schemas::{Pose2, Twist2};

use crate::geom::integrate_pose;
use crate::model::RobotModel;

/// One wheel's measurement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelMeasurement {
    /// Measured heading in the body frame, rad.
    pub heading: f64,
    /// Measured signed rim speed, m/s.
    pub speed: f64,
    /// Use this wheel in the fit (online, drive working, fresh data).
    pub valid: bool,
}

/// The fit.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FkOutput {
    /// Least-squares body twist about the origin.
    pub twist: Twist2,
    /// Per-wheel residual, m/s (0 for wheels left out).
    pub residuals: Vec<f64>,
    /// How many wheels were used.
    pub used: usize,
    /// The used wheels determine all three twist components (at least two
    /// distinct points); otherwise the twist is the minimum-norm solution.
    pub full_rank: bool,
    /// Unit vector (cos, sin) of each measured heading, NaN where the
    /// measurement is not finite. Shared with the IK's cosine scaling so
    /// each heading's sine and cosine are computed once per tick.
    pub dirs: Vec<(f64, f64)>,
}

/// Forward kinematics for one model.
#[derive(Debug, Clone)]
pub struct ForwardKinematics {
    pos: Vec<(f64, f64)>,
    /// Wheels that can measure rolling at all (drive works, not passive).
    usable: Vec<bool>,
}

impl ForwardKinematics {
    /// Forward kinematics for `model`. Wheels whose drive has failed or
    /// that are passive are always left out: a locked wheel's zero speed
    /// says nothing about how the body moves.
    pub fn new(model: &RobotModel) -> Self {
        ForwardKinematics {
            pos: model
                .wheels()
                .iter()
                .map(|w| (w.mount.x, w.mount.y))
                .collect(),
            usable: model.wheels().iter().map(|w| w.can_drive()).collect(),
        }
    }

    /// Fits the body twist into `out` (reusing its allocation).
    pub fn solve_into(&self, m: &[WheelMeasurement], out: &mut FkOutput) {
        let n = self.pos.len();
        out.residuals.clear();
        out.residuals.resize(n, 0.0);
        out.dirs.clear();
        out.dirs.extend(m.iter().take(n).map(|meas| {
            if meas.heading.is_finite() && meas.speed.is_finite() {
                let (s, c) = meas.heading.sin_cos();
                (c, s)
            } else {
                (f64::NAN, f64::NAN)
            }
        }));
        out.dirs.resize(n, (f64::NAN, f64::NAN));
        // Normal equations, accumulated directly.
        let (mut k, mut sx, mut sy, mut sr2) = (0usize, 0.0, 0.0, 0.0);
        let (mut bx, mut by, mut bw) = (0.0, 0.0, 0.0);
        let mut first: Option<(f64, f64)> = None;
        let mut distinct = false;
        for (i, (&(x, y), meas)) in self.pos.iter().zip(m).enumerate() {
            let (c, s) = out.dirs[i];
            if !(self.usable[i] && meas.valid && c.is_finite()) {
                continue;
            }
            let (ux, uy) = (meas.speed * c, meas.speed * s);
            k += 1;
            sx += x;
            sy += y;
            sr2 += x * x + y * y;
            bx += ux;
            by += uy;
            bw += -y * ux + x * uy;
            match first {
                None => first = Some((x, y)),
                Some((fx, fy)) => distinct |= (fx - x).abs() + (fy - y).abs() > 1e-9,
            }
        }
        out.used = k;
        out.full_rank = distinct;
        if k == 0 {
            out.twist = Twist2::ZERO;
            return;
        }
        let kf = k as f64;
        let xi = if distinct {
            // AᵀA = [[k, 0, −Σy], [0, k, Σx], [−Σy, Σx, Σr²]], solved in
            // closed form by the Schur complement of the 2×2 identity block.
            let d = sr2 - (sx * sx + sy * sy) / kf;
            let w = (bw + (sy * bx - sx * by) / kf) / d;
            Vector3::new((bx + sy * w) / kf, (by - sx * w) / kf, w)
        } else {
            // One distinct point: ω is unobservable. Minimum-norm solution.
            let ata = Matrix3::new(kf, 0.0, -sy, 0.0, kf, sx, -sy, sx, sr2);
            let pinv = ata
                .pseudo_inverse(1e-12)
                .unwrap_or_else(|_| Matrix3::zeros());
            pinv * Vector3::new(bx, by, bw)
        };
        out.twist = Twist2 {
            vx: xi.x,
            vy: xi.y,
            wz: xi.z,
        };
        for (i, (&(x, y), meas)) in self.pos.iter().zip(m).enumerate() {
            let (c, s) = out.dirs[i];
            if !c.is_finite() {
                continue;
            }
            let px = xi.x - xi.z * y;
            let py = xi.y + xi.z * x;
            // sqrt of squares, not `hypot`: speeds are a few m/s, far from
            // overflow, and glibc's careful hypot was 6 % of a tick.
            let (ex, ey) = (meas.speed * c - px, meas.speed * s - py);
            out.residuals[i] = (ex * ex + ey * ey).sqrt();
        }
    }

    /// Fits the body twist.
    pub fn solve(&self, m: &[WheelMeasurement]) -> FkOutput {
        let mut out = FkOutput::default();
        self.solve_into(m, &mut out);
        out
    }
}

/// Dead-reckoning odometry: integrates fitted twists with the SE(2)
/// exponential map.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// Current pose of the body origin in the odometry frame.
    pub pose: Pose2,
}

impl Odometry {
    /// Odometry starting at `pose`.
    pub fn at(pose: Pose2) -> Self {
        Odometry { pose }
    }

    /// Advances by `twist` held for `dt` s.
    pub fn integrate(&mut self, twist: Twist2, dt: f64) -> Pose2 {
        if dt > 0.0 && dt.is_finite() && twist.is_finite() {
            self.pose = integrate_pose(self.pose, twist, dt);
        }
        self.pose
    }
}

/// Forward kinematics the textbook way, kept as the benchmark baseline:
/// builds the 2N×3 matrix and takes its SVD pseudo-inverse every call.
pub fn fk_svd_baseline(model: &RobotModel, m: &[WheelMeasurement]) -> Twist2 {
    use nalgebra::{DMatrix, DVector};
    let rows: Vec<usize> = (0..model.len())
        .filter(|&i| m[i].valid && model.wheels()[i].can_drive())
        .collect();
    let mut a = DMatrix::<f64>::zeros(2 * rows.len(), 3);
    let mut b = DVector::<f64>::zeros(2 * rows.len());
    for (r, &i) in rows.iter().enumerate() {
        let w = &model.wheels()[i];
        a[(2 * r, 0)] = 1.0;
        a[(2 * r, 2)] = -w.mount.y;
        a[(2 * r + 1, 1)] = 1.0;
        a[(2 * r + 1, 2)] = w.mount.x;
        b[2 * r] = m[i].speed * m[i].heading.cos();
        b[2 * r + 1] = m[i].speed * m[i].heading.sin();
    }
    match a.pseudo_inverse(1e-12) {
        Ok(p) => {
            let xi = p * b;
            Twist2 {
                vx: xi[0],
                vy: xi[1],
                wz: xi[2],
            }
        }
        Err(_) => Twist2::ZERO,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::ik::InverseKinematics;
    use crate::model::{BodyParams, Wheel};
    use approx::assert_relative_eq;
    use newheel_schemas::{RobotId, WheelId};

    fn model(pts: &[(f64, f64)]) -> RobotModel {
        let wheels = pts
            .iter()
            .enumerate()
            .map(|(i, &(x, y))| Wheel::new(WheelId::new(format!("w{}", i + 1)).unwrap(), x, y))
            .collect();
        RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), wheels).unwrap()
    }

    fn measure(out: &crate::kinematics::ik::IkOutput) -> Vec<WheelMeasurement> {
        out.wheels
            .iter()
            .map(|t| WheelMeasurement {
                heading: t.heading,
                speed: t.speed,
                valid: true,
            })
            .collect()
    }

    #[test]
    fn off_centre_layout_recovers_the_twist_where_averaging_fails() {
        // All wheels on one side of the origin: averaging wheel
        // velocities would report a lateral drift that is not there.
        let m = model(&[(1.0, 0.2), (1.5, -0.3), (2.0, 0.4)]);
        let tw = Twist2 {
            vx: 0.1,
            vy: 0.0,
            wz: 0.3,
        };
        let mut ik = InverseKinematics::new(&m);
        let fk = ForwardKinematics::new(&m);
        let out = fk.solve(&measure(&ik.solve(tw, None)));
        assert_relative_eq!(out.twist.vx, 0.1, epsilon = 1e-12);
        assert_relative_eq!(out.twist.vy, 0.0, epsilon = 1e-12);
        assert_relative_eq!(out.twist.wz, 0.3, epsilon = 1e-12);
        assert!(out.residuals.iter().all(|r| *r < 1e-12));
        let base = fk_svd_baseline(&m, &measure(&ik.solve(tw, None)));
        assert_relative_eq!(base.wz, 0.3, epsilon = 1e-9);
    }

    #[test]
    fn a_slipping_wheel_has_the_largest_residual() {
        let m = model(&[(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)]);
        let mut ik = InverseKinematics::new(&m);
        let fk = ForwardKinematics::new(&m);
        let mut meas = measure(&ik.solve(
            Twist2 {
                vx: 0.5,
                vy: 0.0,
                wz: 0.0,
            },
            None,
        ));
        meas[2].speed = 0.0; // w3 stalls while the others roll
        let out = fk.solve(&meas);
        let worst = (0..4).max_by(|&a, &b| out.residuals[a].total_cmp(&out.residuals[b]));
        assert_eq!(worst, Some(2));
    }

    #[test]
    fn failed_drive_is_left_out() {
        let mut wheels = model(&[(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)])
            .wheels()
            .to_vec();
        wheels[1].failures.drive_failed = true;
        let m = RobotModel::new(RobotId::new("r").unwrap(), BodyParams::default(), wheels).unwrap();
        let fk = ForwardKinematics::new(&m);
        let meas = [
            WheelMeasurement {
                heading: 0.0,
                speed: 0.2,
                valid: true,
            },
            WheelMeasurement {
                heading: 0.0,
                speed: 0.0,
                valid: true,
            },
            WheelMeasurement {
                heading: 0.0,
                speed: 0.2,
                valid: true,
            },
            WheelMeasurement {
                heading: 0.0,
                speed: 0.2,
                valid: true,
            },
        ];
        let out = fk.solve(&meas);
        assert_eq!(out.used, 3);
        assert_relative_eq!(out.twist.vx, 0.2, epsilon = 1e-12);
    }

    #[test]
    fn single_wheel_gives_minimum_norm_translation() {
        let m = model(&[(0.0, 0.0)]);
        let fk = ForwardKinematics::new(&m);
        let out = fk.solve(&[WheelMeasurement {
            heading: 0.5,
            speed: 0.2,
            valid: true,
        }]);
        assert!(!out.full_rank);
        assert_relative_eq!(out.twist.vx, 0.2 * 0.5f64.cos(), epsilon = 1e-9);
        assert_relative_eq!(out.twist.wz, 0.0, epsilon = 1e-9);
    }
}
