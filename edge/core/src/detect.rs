//! The body's failure detectors: a wheel whose measurements disagree with
//! the rest of the robot is flagged even when it reports nothing (a
//! silently dead module). Pure, synchronous, time passed in.
//!
//! - **Forward-kinematics residual, leave one out.** For each candidate
//!   wheel, the rigid-body twist is fitted to the *other* rolling wheels
//!   (the normal-equation sums of [`crate::kinematics`] minus the
//!   candidate's share), the others must agree with that fit, and the
//!   candidate's rim speed is compared with the speed that twist gives its
//!   contact point along its heading. A locked wheel reads zero while the
//!   body carries it along: the along-the-wheel residual is the whole
//!   expected speed. Fitting to the others keeps a bad wheel from dragging
//!   the fit towards itself, and the agreement check keeps a healthy wheel
//!   from being blamed for a bad one in its fit. Classified as a drive
//!   failure.
//! - **Heading tracking.** The measured heading stays more than a
//!   threshold from the heading the body commands while the steering does
//!   not move: the steering motor is not responding. Classified as a
//!   steering failure.
//!
//! Each needs its condition to hold for a persistence time; neither runs on
//! a wheel that is holding (its setpoints lapsed), offline, or already
//! flagged for that failure.

use newheel_schemas::{Detector, Evidence, FailureKind};

use crate::geom::wrap_angle;

/// Thresholds and persistence times of the body's detectors. SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyDetectorConfig {
    /// FK: judged only when the contact point's expected speed along the
    /// wheel is at least this, m/s.
    pub fk_min_speed: f64,
    /// FK: fires when the along-the-wheel residual exceeds this fraction
    /// of the expected speed...
    pub fk_ratio: f64,
    /// ...and this much, m/s.
    pub fk_min_residual: f64,
    /// FK: the other wheels agree with their fit within this, m/s, plus
    /// `fk_agree_ratio` of their own speed.
    pub fk_agree_mps: f64,
    /// FK: see `fk_agree_mps`.
    pub fk_agree_ratio: f64,
    /// FK persistence, s.
    pub fk_persist_s: f64,
    /// FK: judged only while the wheel is within this of its target
    /// heading, rad: a wheel still turning is told not to drive (cosine
    /// scaling, align-first), so its rim rightly lags the body.
    pub fk_max_heading_error: f64,
    /// Heading: judged while the error is at least this, rad.
    pub heading_min_error: f64,
    /// Heading: the steering counts as not moving below this rate, rad/s.
    pub heading_still_rate: f64,
    /// Heading persistence, s.
    pub heading_persist_s: f64,
}

impl Default for BodyDetectorConfig {
    fn default() -> Self {
        BodyDetectorConfig {
            fk_min_speed: 0.06,
            fk_ratio: 0.65,
            fk_min_residual: 0.1,
            fk_agree_mps: 0.05,
            fk_agree_ratio: 0.25,
            fk_persist_s: 0.15,
            fk_max_heading_error: 0.2,
            heading_min_error: 0.06,
            heading_still_rate: 0.15,
            heading_persist_s: 0.12,
        }
    }
}

/// One wheel as the body sees it this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Mount position, body frame, m.
    pub x: f64,
    /// Mount position, body frame, m.
    pub y: f64,
    /// Measured heading, body frame, rad.
    pub heading: f64,
    /// Measured signed rim speed, m/s.
    pub speed: f64,
    /// Measured steering rate, rad/s.
    pub heading_rate: f64,
    /// The heading the body last commanded, rad (NaN: none yet).
    pub target_heading: f64,
    /// The rim speed the body last commanded, m/s.
    pub target_speed: f64,
    /// Fresh measurement, and the wheel is tracking live setpoints.
    pub valid: bool,
    /// Its drive is believed to work (it takes part in the FK fit and the
    /// FK detector watches it).
    pub can_drive: bool,
    /// Its steering is believed to work (the heading detector watches it).
    pub can_steer: bool,
}

/// What fired: the wheel's index in the observations, the failure and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyDetection {
    /// Index of the wheel.
    pub index: usize,
    /// What failed.
    pub kind: FailureKind,
    /// Why.
    pub evidence: Evidence,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Onset {
    fk: Option<f64>,
    heading: Option<f64>,
}

/// The body's detectors for one configuration (recreate them when the
/// model changes: their state is per wheel index).
#[derive(Debug, Clone)]
pub struct BodyDetectors {
    cfg: BodyDetectorConfig,
    onset: Vec<Onset>,
}

/// Normal-equation sums of the rigid-body fit: k, Σx, Σy, Σr², Σbx, Σby,
/// Σ(x·by − y·bx).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Sums {
    k: f64,
    sx: f64,
    sy: f64,
    sr2: f64,
    bx: f64,
    by: f64,
    bw: f64,
}

impl Sums {
    fn of(o: &Observation) -> Sums {
        let (s, c) = o.heading.sin_cos();
        let (ux, uy) = (o.speed * c, o.speed * s);
        Sums {
            k: 1.0,
            sx: o.x,
            sy: o.y,
            sr2: o.x * o.x + o.y * o.y,
            bx: ux,
            by: uy,
            bw: -o.y * ux + o.x * uy,
        }
    }

    fn minus(&self, o: &Sums) -> Sums {
        Sums {
            k: self.k - o.k,
            sx: self.sx - o.sx,
            sy: self.sy - o.sy,
            sr2: self.sr2 - o.sr2,
            bx: self.bx - o.bx,
            by: self.by - o.by,
            bw: self.bw - o.bw,
        }
    }

    fn plus(&self, o: &Sums) -> Sums {
        Sums {
            k: self.k + o.k,
            sx: self.sx + o.sx,
            sy: self.sy + o.sy,
            sr2: self.sr2 + o.sr2,
            bx: self.bx + o.bx,
            by: self.by + o.by,
            bw: self.bw + o.bw,
        }
    }

    /// The least-squares twist (vx, vy, ω), if the points determine it.
    fn solve(&self) -> Option<(f64, f64, f64)> {
        if self.k < 1.5 {
            return None;
        }
        let d = self.sr2 - (self.sx * self.sx + self.sy * self.sy) / self.k;
        if d < 1e-6 {
            return None; // one distinct point: ω unobservable
        }
        let w = (self.bw + (self.sy * self.bx - self.sx * self.by) / self.k) / d;
        Some((
            (self.bx + self.sy * w) / self.k,
            (self.by - self.sx * w) / self.k,
            w,
        ))
    }
}

fn contact_velocity(xi: (f64, f64, f64), o: &Observation) -> (f64, f64) {
    (xi.0 - xi.2 * o.y, xi.1 + xi.2 * o.x)
}

impl BodyDetectors {
    /// Detectors for `n` wheels.
    pub fn new(cfg: BodyDetectorConfig, n: usize) -> Self {
        BodyDetectors {
            cfg,
            onset: vec![Onset::default(); n],
        }
    }

    /// The configuration.
    pub fn config(&self) -> &BodyDetectorConfig {
        &self.cfg
    }

    /// One tick at body time `now` s over `obs` (one per wheel, model
    /// order); appends what fired to `out`.
    pub fn step(&mut self, now: f64, obs: &[Observation], out: &mut Vec<BodyDetection>) {
        self.onset.resize(obs.len(), Onset::default());
        self.heading_step(now, obs, out);
        self.fk_step(now, obs, out);
    }

    fn heading_step(&mut self, now: f64, obs: &[Observation], out: &mut Vec<BodyDetection>) {
        let cfg = self.cfg;
        for (i, o) in obs.iter().enumerate() {
            let error = wrap_angle(o.target_heading - o.heading).abs();
            let stuck = o.valid
                && o.can_steer
                && error.is_finite()
                && error >= cfg.heading_min_error
                && o.heading_rate.abs() < cfg.heading_still_rate;
            let onset = &mut self.onset[i].heading;
            if !stuck {
                *onset = None;
                continue;
            }
            let held = now - *onset.get_or_insert(now);
            if held >= cfg.heading_persist_s {
                out.push(BodyDetection {
                    index: i,
                    kind: FailureKind::Steer,
                    evidence: Evidence {
                        detector: Detector::HeadingTracking,
                        value: error,
                        threshold: cfg.heading_min_error,
                        persisted_s: held,
                    },
                });
                *onset = None;
            }
        }
    }

    fn fk_step(&mut self, now: f64, obs: &[Observation], out: &mut Vec<BodyDetection>) {
        let cfg = self.cfg;
        let rolls = |o: &Observation| {
            o.valid && o.can_drive && o.heading.is_finite() && o.speed.is_finite()
        };
        let sums: Vec<Option<Sums>> = obs.iter().map(|o| rolls(o).then(|| Sums::of(o))).collect();
        let total = sums
            .iter()
            .flatten()
            .fold(Sums::default(), |acc, s| acc.plus(s));
        // The candidate whose exclusion leaves the others most consistent.
        let mut worst: Option<(usize, f64, f64)> = None;
        let mut judged = vec![false; obs.len()];
        for (i, o) in obs.iter().enumerate() {
            let Some(own) = &sums[i] else { continue };
            // Only a wheel told to roll with the body, and aligned to do so.
            let aligned =
                wrap_angle(o.target_heading - o.heading).abs() <= cfg.fk_max_heading_error;
            if !aligned || o.target_speed.abs() < cfg.fk_min_speed {
                continue;
            }
            if total.k - 1.0 < 2.0 {
                continue; // the others must over-determine the twist
            }
            let Some(xi) = total.minus(own).solve() else {
                continue;
            };
            let (px, py) = contact_velocity(xi, o);
            let (s, c) = o.heading.sin_cos();
            let expected = px * c + py * s;
            if expected.abs() < cfg.fk_min_speed {
                continue;
            }
            let Some(disagreement) = others_disagreement(&cfg, xi, i, obs, &sums) else {
                continue;
            };
            judged[i] = true;
            let residual = (o.speed - expected).abs();
            let ratio = residual / expected.abs();
            // Fix (a three-wheeler blamed a healthy wheel for a locked
            // one): the largest residual used to win, but on three wheels
            // the two-wheel fit that keeps the locked wheel still passes
            // the agreement check, and it predicts the healthy third wheel
            // far off. The wheel whose exclusion leaves the others most
            // consistent is the one that explains the data.
            if ratio >= cfg.fk_ratio
                && residual >= cfg.fk_min_residual
                && worst.is_none_or(|(_, _, d)| disagreement < d)
            {
                worst = Some((i, ratio, disagreement));
            }
        }
        for (i, onset) in self.onset.iter_mut().enumerate() {
            match worst {
                Some((w, ratio, _)) if w == i => {
                    let held = now - *onset.fk.get_or_insert(now);
                    if held >= cfg.fk_persist_s {
                        out.push(BodyDetection {
                            index: i,
                            kind: FailureKind::Drive,
                            evidence: Evidence {
                                detector: Detector::FkResidual,
                                value: ratio,
                                threshold: cfg.fk_ratio,
                                persisted_s: held,
                            },
                        });
                        onset.fk = None;
                    }
                }
                // Not judged this tick (too slow, no agreement): the onset
                // stands; judged and fine: it clears.
                _ if judged[i] || sums[i].is_none() => onset.fk = None,
                _ => {}
            }
        }
    }
}

/// How far the other rolling wheels' measured velocities are from the
/// twist `xi` fitted without wheel `skip`: the largest disagreement as a
/// fraction of its allowance, `None` when one exceeds it.
fn others_disagreement(
    cfg: &BodyDetectorConfig,
    xi: (f64, f64, f64),
    skip: usize,
    obs: &[Observation],
    sums: &[Option<Sums>],
) -> Option<f64> {
    let mut worst: f64 = 0.0;
    for (j, oj) in obs.iter().enumerate() {
        if j == skip || sums[j].is_none() {
            continue;
        }
        let (qx, qy) = contact_velocity(xi, oj);
        let (sj, cj) = oj.heading.sin_cos();
        let (ex, ey) = (oj.speed * cj - qx, oj.speed * sj - qy);
        let allowed = cfg.fk_agree_mps + cfg.fk_agree_ratio * (qx * qx + qy * qy).sqrt();
        let d = (ex * ex + ey * ey).sqrt() / allowed.max(1e-12);
        if d.is_nan() || d > 1.0 {
            return None;
        }
        worst = worst.max(d);
    }
    Some(worst)
}
#[cfg(test)]
mod tests {
    use super::*;

    const MOUNTS: [(f64, f64); 4] = [(0.3, 0.3), (-0.3, 0.3), (-0.3, -0.3), (0.3, -0.3)];
    const DT: f64 = 0.02;

    /// Observations of a robot moving at twist `xi` with every wheel
    /// rolling along its contact velocity.
    fn rolling(xi: (f64, f64, f64)) -> Vec<Observation> {
        MOUNTS
            .iter()
            .map(|&(x, y)| {
                let o = Observation {
                    x,
                    y,
                    heading: 0.0,
                    speed: 0.0,
                    heading_rate: 0.0,
                    target_heading: 0.0,
                    target_speed: 0.0,
                    valid: true,
                    can_drive: true,
                    can_steer: true,
                };
                let (px, py) = contact_velocity(xi, &o);
                let h = py.atan2(px);
                Observation {
                    heading: h,
                    target_heading: h,
                    speed: px.hypot(py),
                    target_speed: px.hypot(py),
                    ..o
                }
            })
            .collect()
    }

    fn run(
        n: usize,
        mut obs: impl FnMut(usize) -> Vec<Observation>,
    ) -> Vec<(usize, BodyDetection)> {
        let mut d = BodyDetectors::new(BodyDetectorConfig::default(), 4);
        let mut all = Vec::new();
        for k in 0..n {
            let mut out = Vec::new();
            let o = obs(k);
            d.step(k as f64 * DT, &o, &mut out);
            all.extend(out.into_iter().map(|x| (k, x)));
        }
        all
    }

    #[test]
    fn a_locked_wheel_carried_along_is_a_drive_failure_of_that_wheel() {
        let hits = run(20, |_| {
            let mut o = rolling((0.4, 0.1, 0.3));
            o[2].speed = 0.0;
            o
        });
        let (k, d) = hits.first().copied().expect("detected");
        assert_eq!((d.index, d.kind), (2, FailureKind::Drive));
        assert_eq!(d.evidence.detector, Detector::FkResidual);
        assert!(
            (d.evidence.value - 1.0).abs() < 1e-9,
            "{}",
            d.evidence.value
        );
        assert!(k as f64 * DT <= 0.2);
        assert!(hits.iter().all(|(_, h)| h.index == 2), "{hits:?}");
    }

    /// Regression (a three-wheeler blamed a healthy wheel for a locked
    /// one): triangle3 on sand 0.1 s after w2 (index 1) died, as the body
    /// saw it. The two-wheel fit that keeps the locked w2 still passes the
    /// agreement check and predicts w3 at 2.6 times its residual, so the
    /// largest-residual rule flagged w3.
    #[test]
    fn a_three_wheeler_with_a_locked_wheel_blames_it_not_a_healthy_one() {
        let wheel = |x, y, heading, speed, target_heading, target_speed| Observation {
            x,
            y,
            heading,
            speed,
            heading_rate: 0.2,
            target_heading,
            target_speed,
            valid: true,
            can_drive: true,
            can_steer: true,
        };
        let obs = [
            wheel(0.35, 0.0, 0.99486, 0.41834, 0.99281, 0.43307),
            wheel(-0.175, 0.303109, 1.00911, 0.00176, 1.00571, 0.56759),
            wheel(-0.175, -0.303109, 1.23767, 0.48357, 1.23134, 0.50836),
        ];
        let mut d = BodyDetectors::new(BodyDetectorConfig::default(), 3);
        let mut hits = Vec::new();
        for k in 0..20 {
            d.step(k as f64 * DT, &obs, &mut hits);
        }
        assert!(!hits.is_empty(), "the locked wheel was not found");
        assert!(
            hits.iter()
                .all(|h| h.index == 1 && h.kind == FailureKind::Drive),
            "a healthy wheel was blamed: {hits:?}"
        );
    }

    #[test]
    fn a_healthy_robot_slipping_a_little_is_not_flagged() {
        let hits = run(200, |k| {
            let t = k as f64 * DT;
            let mut o = rolling((0.5 * t.cos(), 0.3 * t.sin(), 0.5 * (2.0 * t).sin()));
            for (i, w) in o.iter_mut().enumerate() {
                w.speed *= 1.0 + 0.03 * ((i as f64) - 1.5); // ±4.5 % slip
            }
            o
        });
        assert!(hits.is_empty(), "{hits:?}");
    }

    #[test]
    fn a_steering_motor_that_does_not_move_towards_its_target_is_flagged() {
        let hits = run(20, |_| {
            let mut o = rolling((0.0, 0.0, 0.0));
            o[1].target_heading = 1.0;
            o
        });
        let (k, d) = hits.first().copied().expect("detected");
        assert_eq!((d.index, d.kind), (1, FailureKind::Steer));
        assert!(k as f64 * DT <= 0.2);
        // The same error while the wheel turns towards it is no failure.
        let hits = run(20, |_| {
            let mut o = rolling((0.0, 0.0, 0.0));
            o[1].target_heading = 1.0;
            o[1].heading_rate = 3.0;
            o
        });
        assert!(hits.is_empty());
    }

    #[test]
    fn three_rolling_wheels_are_the_least_that_can_blame_one() {
        // Two rolling wheels cannot tell which of them is wrong.
        let hits = run(20, |_| {
            let mut o = rolling((0.4, 0.0, 0.0));
            o[0].can_drive = false;
            o[1].can_drive = false;
            o[2].speed = 0.0;
            o
        });
        assert!(hits.is_empty());
    }

    /// Regression (false drive alarms in healthy random driving): a
    /// wheel turning to a new heading is told not to drive while the body
    /// still coasts, so its rim rightly reads near zero.
    #[test]
    fn a_wheel_turning_to_its_target_is_not_judged_on_its_rolling() {
        let hits = run(20, |_| {
            let mut o = rolling((0.4, 0.0, 0.0));
            o[2].speed = 0.02;
            o[2].target_heading = o[2].heading + 0.8;
            o[2].heading_rate = 6.0;
            o[2].target_speed = 0.0;
            o
        });
        assert!(hits.is_empty(), "{hits:?}");
    }

    #[test]
    fn a_holding_or_slow_wheel_is_not_judged() {
        let hits = run(20, |_| {
            let mut o = rolling((0.03, 0.0, 0.0));
            o[2].speed = 0.0;
            o
        });
        assert!(hits.is_empty(), "too slow to judge");
        let hits = run(20, |_| {
            let mut o = rolling((0.4, 0.0, 0.0));
            o[2].speed = 0.0;
            o[2].valid = false;
            o
        });
        assert!(hits.is_empty(), "invalid");
    }
}
