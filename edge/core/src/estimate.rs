//! Pose estimation: the modules' yaw-rate gyros fused with the wheels'
//! least-squares odometry.
//!
//! Wheel-only odometry ([`crate::kinematics::Odometry`]) assumes no slip.
//! When a dead wheel is dragged (paper V-C, VI) the working wheels slip
//! consistently: the least-squares fit has small residuals and a wrong yaw
//! rate, and the heading drifts. Every module carries a gyro on its
//! steering link; its reading minus the steering rate is the body's yaw
//! rate plus that module's constant bias and white noise.
//!
//! # Model
//!
//! [`PoseFilter`] is an extended Kalman filter with state
//! `s = (x, y, θ, b)`: the pose of the body origin in the odometry frame
//! (m, m, rad) and the bias of the fused gyro consensus (rad/s).
//!
//! - **Gyro consensus** ([`consensus`]): per tick one fused rate `ω_g`
//!   (rad/s) from the gyros not outvoted, each corrected by its learned
//!   bias relative to the others.
//! - **Process**: `θ̇ = ω_g − b`; the origin's velocity is re-derived from
//!   the wheels' centroid velocity (which least squares gets right
//!   whatever ω is): `v_o = v_c − ω × c`, with the fit's
//!   `v_c = v_o,w + ω_w × c`; the position integrates `(v_o, ω)` with the
//!   SE(2) exponential map; `b` is a random walk (`bias_walk`). Process
//!   noise: θ from the fused gyro's reading noise, x and y from a
//!   per-metre translation noise (`translation_variance_per_m`, isotropic).
//! - **Measurements** (scalar, `H = [0 0 0 −1]`, Joseph-form update):
//!   the wheel fit's yaw rate `ω_w` as a measurement of `ω_g − b` with the
//!   caller's variance (see [`wheel_yaw_variance`]) plus the fused gyro's
//!   reading variance; while stationary, a zero-velocity update: `0` as a
//!   measurement of `ω_g − b`, and the pose is held.
//! - The correlation between the gyro noise in the process and in the
//!   measurements is neglected (the measurement variance includes it).
//!
//! Without gyros (none given, all stale or not finite) or with
//! [`FusionConfig::enabled`] false, the pose is integrated from the wheel
//! twist exactly as [`crate::kinematics::Odometry::integrate`] does (bit
//! for bit), and θ's variance grows with the wheel yaw-rate variance.

pub mod consensus;

use nalgebra::{Matrix3, Matrix4, Vector2, Vector4};
use newheel_schemas::{Pose2, Twist2};

use crate::geom::{integrate_pose, rotate};
use consensus::{ConsensusParams, Fused};
pub use consensus::{GyroConsensus, Outvote};

/// Standard deviation floor of the wheel fit's yaw rate, rad/s: encoder
/// quantisation, wheel-radius and mount errors the residuals do not show.
pub const WHEEL_YAW_SIGMA_FLOOR: f64 = 0.02;

/// Variance of the wheel fit's yaw rate while dragging, (rad/s)²:
/// effectively no information. Under drag the wheels slip consistently,
/// so the residuals understate the error and the error is not white but
/// a slip rate held for as long as the drag lasts. Fed as white noise it
/// still leaks into the heading through the heading–bias correlation: a
/// slip `s` over `T` s at a tick `Δt` pulls θ by about
/// `P_bb · s · T² / (2 · R · Δt)`; with the bias prior `P_bb` = 10⁻⁴
/// (rad/s)², `s` = 0.3 rad/s, `T` = 60 s and `Δt` = 0.02 s, `R` = 10³
/// keeps that under 0.003 rad (`R` = 10 gave 0.03 rad in 20 s).
pub const DRAG_YAW_VARIANCE: f64 = 1e3;

/// Cap on the yaw-rate variance used as θ's process noise without gyros,
/// (rad/s)²: an unknown yaw rate (`∞`) would make the covariance infinite.
pub const YAW_VARIANCE_CAP: f64 = 100.0;

/// The filter's configuration. SI units; see [`Default`] for the values
/// and their reasons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionConfig {
    /// Fuse the gyros at all. `false` (the body's `--no-gyro`): wheel-only
    /// odometry, exactly as before.
    pub enabled: bool,
    /// Each gyro's white rate-noise density, rad/s/√Hz.
    pub gyro_noise_density: f64,
    /// The gyros' sample period, s: one reading has a standard deviation
    /// of `gyro_noise_density / √gyro_sample_period_s`.
    pub gyro_sample_period_s: f64,
    /// Initial standard deviation of the fused gyro bias, rad/s.
    pub bias_sigma: f64,
    /// Random walk of the fused gyro bias, rad/s/√s.
    pub bias_walk: f64,
    /// A gyro whose smoothed deviation from the consensus stays above this
    /// is outvoted, rad/s.
    pub outvote_threshold: f64,
    /// ...for this long, s.
    pub outvote_persist_s: f64,
    /// Low-pass time constant of each gyro's deviation, s.
    pub deviation_tau_s: f64,
    /// Time constant of each gyro's bias relative to the consensus, s
    /// (a running mean until it has this much weight): long enough that a
    /// 0.05 rad/s reading noise averages to ~0.001 rad/s, so that the
    /// fused bias does not jump when a gyro drops out.
    pub relative_bias_tau_s: f64,
    /// Variance of the zero-velocity update's "yaw rate is 0", (rad/s)²
    /// (the fused gyro's reading variance is added).
    pub zero_velocity_variance: f64,
    /// Growth of the x and y variances per metre travelled, m²/m.
    pub translation_variance_per_m: f64,
}

impl Default for FusionConfig {
    /// A MEMS gyro per module (0.005 rad/s/√Hz at 100 Hz, bias σ 0.01
    /// rad/s, walk 10⁻⁴ rad/s/√s).
    ///
    /// The outvote threshold, 0.1 rad/s: a healthy gyro's deviation from
    /// the median is its bias difference to the median (the difference of
    /// two biases of σ 0.01 has σ 0.014; the worst of four at 3σ is about
    /// 0.04 rad/s) plus low-passed noise (a 0.05 rad/s reading at 50 Hz
    /// through τ = 0.5 s: σ ≈ 0.007 rad/s, about 0.01 with the median's
    /// own), so at most ~0.07 rad/s; 0.1 keeps a margin and still catches
    /// a bias of 10 module σ, a gyro stuck while turning faster than
    /// 0.1 rad/s, or a 10 % scale error above 1 rad/s. Persistence 0.5 s
    /// (one low-pass time constant): a bias of 0.5 rad/s is outvoted about
    /// 0.6 s after it appears.
    fn default() -> Self {
        FusionConfig {
            enabled: true,
            gyro_noise_density: 0.005,
            gyro_sample_period_s: 0.01,
            bias_sigma: 0.01,
            bias_walk: 1e-4,
            outvote_threshold: 0.1,
            outvote_persist_s: 0.5,
            deviation_tau_s: 0.5,
            relative_bias_tau_s: 20.0,
            zero_velocity_variance: 1e-6,
            translation_variance_per_m: 4e-4,
        }
    }
}

impl FusionConfig {
    fn consensus(&self) -> ConsensusParams {
        ConsensusParams {
            deviation_tau_s: self.deviation_tau_s,
            relative_bias_tau_s: self.relative_bias_tau_s,
            threshold: self.outvote_threshold,
            persist_s: self.outvote_persist_s,
            // 3σ of one reading: 1 % of healthy readings are skipped.
            learn_gate: 3.0 * self.reading_variance().sqrt(),
        }
    }

    /// Variance of one gyro reading, (rad/s)².
    fn reading_variance(&self) -> f64 {
        let v = self.gyro_noise_density.powi(2) / self.gyro_sample_period_s;
        if v.is_finite() && v >= 0.0 { v } else { 0.0 }
    }

    /// Variance of the fused rate of `n` gyros, (rad/s)²: the mean's for
    /// one or two, the median's (π/2 of the mean's) for more.
    fn fused_variance(&self, n: usize) -> f64 {
        let v = self.reading_variance() / n.max(1) as f64;
        if n >= 3 {
            v * std::f64::consts::FRAC_PI_2
        } else {
            v
        }
    }
}

/// What the wheels' forward kinematics gave this tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WheelOdometryInput {
    /// The least-squares twist about the body origin, body frame (m/s,
    /// m/s, rad/s).
    pub twist: Twist2,
    /// Centroid of the wheels used in the fit, body frame, m.
    pub centroid: Vector2<f64>,
    /// Variance of `twist.wz`, (rad/s)² ([`wheel_yaw_variance`]); `∞`
    /// (or NaN, negative) when the fit does not determine ω.
    pub yaw_rate_variance: f64,
    /// The body is standing still (commanded zero and the wheels agree):
    /// a zero-velocity update.
    pub stationary: bool,
    /// The fit used at least one wheel (`FkOutput::used > 0`).
    pub valid: bool,
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FusionOutput {
    /// The pose after the step.
    pub pose: Pose2,
    /// The fused twist about the origin, body frame (m/s, m/s, rad/s).
    pub twist: Twist2,
    /// How many gyros were fused (0: wheel-only).
    pub gyros_used: usize,
    /// A gyro outvoted in this step, reported once.
    pub outvoted: Option<Outvote>,
}

/// The variance of the wheel fit's yaw rate, (rad/s)², from the fit's RMS
/// residual over the wheels used (m/s) and their RMS distance from their
/// centroid (`lever_m`, m): `σ_floor² + (rms / lever)²`, at least
/// [`DRAG_YAW_VARIANCE`] while `dragging`. `∞` when the lever is not
/// positive (one wheel: ω unobservable) or an input is not finite.
pub fn wheel_yaw_variance(residual_rms_mps: f64, lever_m: f64, dragging: bool) -> f64 {
    if !(lever_m > 0.0 && lever_m.is_finite() && residual_rms_mps.is_finite()) {
        return f64::INFINITY;
    }
    let s = residual_rms_mps.abs() / lever_m;
    let v = WHEEL_YAW_SIGMA_FLOOR.powi(2) + s * s;
    if dragging {
        v.max(DRAG_YAW_VARIANCE)
    } else {
        v
    }
}

/// Centroid (body frame, m) and RMS distance from it (m) of the wheel
/// positions `points`; `None` when there are none.
pub fn centroid_and_lever(
    points: impl IntoIterator<Item = Vector2<f64>> + Clone,
) -> Option<(Vector2<f64>, f64)> {
    let (mut n, mut sum) = (0usize, Vector2::zeros());
    for p in points.clone() {
        n += 1;
        sum += p;
    }
    if n == 0 {
        return None;
    }
    let c = sum / n as f64;
    let ss: f64 = points.into_iter().map(|p| (p - c).norm_squared()).sum();
    Some((c, (ss / n as f64).sqrt()))
}

/// The gyro + wheel pose filter. Allocation-free per step.
#[derive(Debug, Clone)]
pub struct PoseFilter {
    cfg: FusionConfig,
    pose: Pose2,
    /// The fused gyro bias, rad/s.
    bias: f64,
    /// Covariance of (x, y, θ, b).
    p: Matrix4<f64>,
    consensus: GyroConsensus,
}

/// The wheel input after sanitising.
#[derive(Debug, Clone, Copy)]
struct Wheels {
    /// The twist, when usable.
    twist: Option<Twist2>,
    centroid: Vector2<f64>,
    /// ∞ when unknown.
    yaw_var: f64,
    stationary: bool,
}

impl Wheels {
    fn from(w: &WheelOdometryInput) -> Self {
        let ok = w.valid && w.twist.is_finite();
        let yaw_var = if w.yaw_rate_variance >= 0.0 {
            w.yaw_rate_variance
        } else {
            f64::INFINITY
        };
        let centroid = if w.centroid.x.is_finite() && w.centroid.y.is_finite() {
            w.centroid
        } else {
            Vector2::zeros()
        };
        Wheels {
            twist: ok.then_some(w.twist),
            centroid,
            yaw_var: if ok { yaw_var } else { f64::INFINITY },
            stationary: w.stationary,
        }
    }
}

impl PoseFilter {
    /// A filter at `pose` (known exactly) for a robot of `wheels` wheels,
    /// its bias 0 with variance `bias_sigma²`.
    pub fn new(cfg: FusionConfig, pose: Pose2, wheels: usize) -> Self {
        let mut p = Matrix4::zeros();
        p[(3, 3)] = finite_or_zero(cfg.bias_sigma.powi(2));
        PoseFilter {
            cfg,
            pose,
            bias: 0.0,
            p,
            consensus: GyroConsensus::new(wheels),
        }
    }

    /// Sets the pose (known exactly); the bias, its variance and the gyros'
    /// tracks (outvotes included) are kept.
    pub fn reset(&mut self, pose: Pose2) {
        self.pose = pose;
        let pbb = self.p[(3, 3)];
        self.p = Matrix4::zeros();
        self.p[(3, 3)] = pbb;
    }

    /// A reconfiguration changed the wheel count: the gyros' tracks (their
    /// relative biases and outvotes) start afresh, since indices may now
    /// name other modules; the pose, the fused bias and the covariance are
    /// kept.
    pub fn resize(&mut self, wheels: usize) {
        self.consensus.resize(wheels);
    }

    /// The configuration.
    pub fn config(&self) -> &FusionConfig {
        &self.cfg
    }

    /// The pose of the body origin in the odometry frame.
    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// The fused gyro bias, rad/s, and its variance, (rad/s)².
    pub fn bias(&self) -> (f64, f64) {
        (self.bias, self.p[(3, 3)])
    }

    /// The gyro consensus (per-gyro deviations, relative biases, outvotes).
    pub fn consensus(&self) -> &GyroConsensus {
        &self.consensus
    }

    /// Covariance of the pose, row-major upper triangle: xx, xy, xθ, yy,
    /// yθ, θθ (m², m², m·rad, m², m·rad, rad²).
    pub fn covariance(&self) -> [f64; 6] {
        let p = &self.p;
        [
            p[(0, 0)],
            p[(0, 1)],
            p[(0, 2)],
            p[(1, 1)],
            p[(1, 2)],
            p[(2, 2)],
        ]
    }

    /// Covariance of the pose (x, y, θ) as a symmetric 3×3 matrix.
    pub fn covariance_matrix(&self) -> Matrix3<f64> {
        self.p.fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// One step of `dt` s (the caller caps it; 0, negative or not finite
    /// moves nothing). `gyros[i]` is the latest body yaw rate from wheel
    /// i's gyro, rad/s (`None`, NaN or ±∞: none).
    pub fn step(
        &mut self,
        dt: f64,
        wheels: &WheelOdometryInput,
        gyros: &[Option<f64>],
    ) -> FusionOutput {
        let dt = if dt > 0.0 && dt.is_finite() { dt } else { 0.0 };
        let w = Wheels::from(wheels);
        if !self.cfg.enabled {
            return self.wheel_only(dt, &w);
        }
        let wheel_ref = match w.twist {
            Some(t) if w.yaw_var < self.cfg.outvote_threshold.powi(2) => Some(t.wz + self.bias),
            _ => None,
        };
        let params = self.cfg.consensus();
        let fused = self.consensus.update(&params, dt, gyros, wheel_ref);
        let mut out = match fused.rate {
            Some(rate) => self.fused(dt, &w, rate, &fused),
            None => self.wheel_only(dt, &w),
        };
        out.outvoted = fused.outvoted;
        out
    }

    /// Wheel-only odometry: exactly `Odometry::integrate` for the pose.
    fn wheel_only(&mut self, dt: f64, w: &Wheels) -> FusionOutput {
        let twist = w.twist.unwrap_or(Twist2::ZERO);
        if let (Some(t), true) = (w.twist, dt > 0.0) {
            let q_theta = w.yaw_var.min(YAW_VARIANCE_CAP) * dt * dt;
            self.propagate(t, dt, q_theta, None);
        } else if dt > 0.0 {
            // Odometry does not move without a fit; only the bias wanders.
            self.p[(3, 3)] += finite_or_zero(self.cfg.bias_walk.powi(2) * dt);
        }
        FusionOutput {
            pose: self.pose,
            twist,
            gyros_used: 0,
            outvoted: None,
        }
    }

    /// The fused step with the consensus rate `rate` (rad/s, biased).
    fn fused(&mut self, dt: f64, w: &Wheels, rate: f64, f: &Fused) -> FusionOutput {
        let sg2 = self.cfg.fused_variance(f.used);
        let mut twist = Twist2::ZERO;
        if dt > 0.0 {
            if w.stationary {
                self.update_rate(0.0, rate, sg2 + self.cfg.zero_velocity_variance);
            } else if let (Some(t), true) = (w.twist, w.yaw_var.is_finite()) {
                self.update_rate(t.wz, rate, sg2 + w.yaw_var);
            }
        }
        if !w.stationary {
            let omega = rate - self.bias;
            twist = match w.twist {
                // v_o = v_c − ω × c with v_c = v_o,w + ω_w × c.
                Some(t) => Twist2 {
                    vx: t.vx - (t.wz - omega) * w.centroid.y,
                    vy: t.vy + (t.wz - omega) * w.centroid.x,
                    wz: omega,
                },
                None => Twist2 {
                    vx: 0.0,
                    vy: 0.0,
                    wz: omega,
                },
            };
        }
        if dt > 0.0 {
            let lever = match (w.twist, w.stationary) {
                (_, true) => None,
                (Some(_), false) => Some(w.centroid),
                (None, false) => Some(Vector2::zeros()),
            };
            let q_theta = if w.stationary { 0.0 } else { sg2 * dt * dt };
            self.propagate(twist, dt, q_theta, lever);
        }
        FusionOutput {
            pose: self.pose,
            twist,
            gyros_used: f.used,
            outvoted: None,
        }
    }

    /// The scalar update: `z` (rad/s) measures `rate − b` with variance
    /// `r`, (rad/s)².
    fn update_rate(&mut self, z: f64, rate: f64, r: f64) {
        if !(z.is_finite() && r.is_finite() && r > 0.0) {
            return;
        }
        let h = Vector4::new(0.0, 0.0, 0.0, -1.0);
        let ph = self.p * h;
        let s = h.dot(&ph) + r;
        if !(s > 0.0 && s.is_finite()) {
            return;
        }
        let k = ph / s;
        let innovation = z - (rate - self.bias);
        let dx = k * innovation;
        self.pose.x += dx.x;
        self.pose.y += dx.y;
        self.pose.theta = crate::geom::wrap_angle(self.pose.theta + dx.z);
        self.bias += dx.w;
        // Joseph form: (I − K H) P (I − K H)ᵀ + K r Kᵀ stays PSD.
        let a = Matrix4::identity() - k * h.transpose();
        self.p = a * self.p * a.transpose() + k * k.transpose() * r;
        self.symmetrise();
    }

    /// Integrates `twist` for `dt` s and propagates the covariance with θ's
    /// process noise `q_theta` (rad²). `lever` is the centroid through
    /// which ω (and so b) enters the translation, `None` when ω does not
    /// come from the gyros.
    fn propagate(&mut self, twist: Twist2, dt: f64, q_theta: f64, lever: Option<Vector2<f64>>) {
        let before = self.pose;
        let after = integrate_pose(before, twist, dt);
        if !after.is_finite() {
            return;
        }
        self.pose = after;
        let (dx, dy) = (after.x - before.x, after.y - before.y);
        let mut f = Matrix4::identity();
        f[(0, 2)] = -dy;
        f[(1, 2)] = dx;
        if let Some(c) = lever {
            f[(2, 3)] = -dt;
            // ∂d/∂ω, body frame: through v_o = v_c − ω × c, and the
            // exponential map's curvature.
            let dd = Vector2::new(
                dt * c.y - 0.5 * dt * dt * twist.vy,
                -dt * c.x + 0.5 * dt * dt * twist.vx,
            );
            let dw = rotate(dd, before.theta);
            f[(0, 3)] = -dw.x;
            f[(1, 3)] = -dw.y;
        }
        let dist = (dx * dx + dy * dy).sqrt();
        let q_xy = finite_or_zero(self.cfg.translation_variance_per_m * dist);
        let q_b = finite_or_zero(self.cfg.bias_walk.powi(2) * dt);
        let q = Matrix4::from_diagonal(&Vector4::new(q_xy, q_xy, finite_or_zero(q_theta), q_b));
        let p = f * self.p * f.transpose() + q;
        if p.iter().all(|v| v.is_finite()) {
            self.p = p;
            self.symmetrise();
        }
    }

    fn symmetrise(&mut self) {
        self.p = 0.5 * (self.p + self.p.transpose());
    }
}

/// `v` when finite and non-negative, else 0.
fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() && v >= 0.0 { v } else { 0.0 }
}

#[cfg(test)]
mod props;
#[cfg(test)]
mod tests;
