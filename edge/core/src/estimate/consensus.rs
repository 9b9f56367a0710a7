//! Gyro consensus with outvoting: one fused yaw rate from the modules'
//! gyros, robust to a bad one.
//!
//! Each module's gyro reads the body's yaw rate plus its own bias and
//! noise. Per tick, for every gyro with a reading:
//!
//! - its **deviation** from a reference is low-passed (time constant
//!   `deviation_tau_s`). With three or more gyros voting the reference is
//!   the median of the voting gyros' raw readings (the median of *all*
//!   voters, not of the others: with three gyros, the "others" of a
//!   healthy gyro are one healthy and one bad, whose mean is off by half
//!   the fault). With exactly two voting the median is their mean and
//!   cannot tell which is wrong; the reference is then the wheel fit's yaw
//!   rate (in gyro units, plus the fused bias), when the caller trusts it
//!   enough (its standard deviation below the threshold);
//! - a voter whose smoothed deviation stays above `outvote_threshold` for
//!   `outvote_persist_s` is **outvoted**: left out of the fused rate until
//!   the consensus is rebuilt ([`GyroConsensus::resize`]), and reported
//!   once. At most one gyro is outvoted per tick, so the reference is
//!   re-formed without it before another is judged. With two voters, the
//!   one farther from the wheel rate is outvoted only when the two also
//!   disagree with each other by more than the threshold (two gyros
//!   agreeing against a slipping wheel are both kept);
//! - its **relative bias** (to the fused rate) is learned while it votes
//!   with at least one other: the running mean of its reading minus the
//!   fused rate, an exponential one (time constant `relative_bias_tau_s`)
//!   once that has more weight, so that it converges from the first
//!   reading and then follows slow drift. Readings more than
//!   `learn_gate` from the fused rate are not learned from. The agreeing
//!   voters' updates
//!   sum to zero, which pins the fused rate's common bias to their mean
//!   bias (otherwise it is a free direction that the first readings' noise
//!   would set).
//!
//! The fused rate is the median of the voters' readings minus their
//! relative biases: a common bias remains (the filter's state `b`), and it
//! does not jump when a gyro drops out or is outvoted. The median keeps a
//! faulty gyro from pulling the fused rate even before it is outvoted.
//!
//! The deviation is taken on raw readings, not bias-corrected ones: a gyro
//! with a large constant bias would otherwise learn its way back into the
//! consensus.

/// A gyro newly outvoted: reported once, in the tick it happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outvote {
    /// Model wheel index of the module whose gyro was outvoted.
    pub index: usize,
    /// Its smoothed, signed deviation from the reference (the consensus
    /// median, or the wheel yaw rate with two gyros), rad/s.
    pub deviation: f64,
    /// The threshold it exceeded, rad/s.
    pub threshold: f64,
    /// How long it stayed above the threshold, s.
    pub persisted_s: f64,
}

/// The consensus's parameters (from the filter's configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ConsensusParams {
    /// Low-pass time constant of the deviation, s.
    pub deviation_tau_s: f64,
    /// Low-pass time constant of each gyro's relative bias, s.
    pub relative_bias_tau_s: f64,
    /// Outvote threshold on the smoothed deviation, rad/s.
    pub threshold: f64,
    /// How long the deviation must stay above the threshold, s.
    pub persist_s: f64,
    /// A reading farther than this from the fused rate (after its relative
    /// bias) is not learned from, rad/s.
    pub learn_gate: f64,
}

/// One gyro's track.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Track {
    /// Smoothed deviation from the reference, rad/s.
    dev: f64,
    /// Time the deviation has stayed above the threshold, s.
    over_s: f64,
    /// Bias relative to the fused rate, rad/s.
    rel_bias: f64,
    /// Readings averaged into `rel_bias` (saturates).
    rel_samples: u32,
    outvoted: bool,
    reported: bool,
}

/// What the consensus gives for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fused {
    /// The fused yaw rate (still carrying the common bias), rad/s; `None`
    /// without any voting gyro reading.
    pub rate: Option<f64>,
    /// How many gyros were fused.
    pub used: usize,
    /// A gyro outvoted this tick (or earlier and not reported yet).
    pub outvoted: Option<Outvote>,
}

/// The consensus over one robot's gyros, indexed by model wheel index.
/// Allocation-free per tick (a scratch buffer is kept).
#[derive(Debug, Clone, Default)]
pub struct GyroConsensus {
    tracks: Vec<Track>,
    /// Readings of this tick, sanitised (NaN and ±∞ are `None`).
    readings: Vec<Option<f64>>,
    scratch: Vec<f64>,
}

/// The exact first-order low-pass gain for a step of `dt` s with time
/// constant `tau` s: 0 for `dt` = 0, 1 for a huge step.
pub(crate) fn lowpass_gain(dt: f64, tau: f64) -> f64 {
    if dt.is_nan() || dt <= 0.0 {
        0.0
    } else if tau.is_nan() || tau <= 0.0 {
        1.0
    } else {
        1.0 - (-dt / tau).exp()
    }
}

/// The median of `v` (sorted in place); `None` when empty.
fn median(v: &mut [f64]) -> Option<f64> {
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some(0.5 * (v[n / 2 - 1] + v[n / 2])),
    }
}

impl GyroConsensus {
    /// A consensus over `gyros` gyros (one per model wheel).
    pub fn new(gyros: usize) -> Self {
        let mut c = GyroConsensus::default();
        c.resize(gyros);
        c
    }

    /// A reconfiguration changed the wheel count (and perhaps the order):
    /// every gyro's track starts afresh. Allocates only when the count
    /// grows beyond any earlier one.
    pub fn resize(&mut self, gyros: usize) {
        self.tracks.clear();
        self.tracks.resize(gyros, Track::default());
        self.readings.clear();
        self.readings.resize(gyros, None);
        self.scratch.clear();
        self.scratch.reserve(gyros);
    }

    /// How many gyros are tracked.
    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    /// No gyro is tracked.
    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }

    /// Gyro `index` has been outvoted.
    pub fn is_outvoted(&self, index: usize) -> bool {
        self.tracks.get(index).is_some_and(|t| t.outvoted)
    }

    /// Gyro `index`'s smoothed deviation from the reference, rad/s.
    pub fn deviation(&self, index: usize) -> Option<f64> {
        self.tracks.get(index).map(|t| t.dev)
    }

    /// Gyro `index`'s learned bias relative to the fused rate, rad/s.
    pub fn relative_bias(&self, index: usize) -> Option<f64> {
        self.tracks.get(index).map(|t| t.rel_bias)
    }

    fn voting(&self, i: usize) -> Option<f64> {
        match (self.readings[i], self.tracks[i].outvoted) {
            (Some(r), false) => Some(r),
            _ => None,
        }
    }

    fn voters(&self) -> usize {
        (0..self.tracks.len())
            .filter(|&i| self.voting(i).is_some())
            .count()
    }

    /// One tick of `dt` s. `gyros[i]` is the latest yaw rate of wheel i's
    /// gyro (rad/s; `None`, NaN or ±∞ when it has none); entries beyond
    /// the tracked count are ignored. `wheel_ref` is the wheel fit's yaw
    /// rate plus the fused bias, rad/s, when precise enough to judge two
    /// disagreeing gyros.
    pub(crate) fn update(
        &mut self,
        p: &ConsensusParams,
        dt: f64,
        gyros: &[Option<f64>],
        wheel_ref: Option<f64>,
    ) -> Fused {
        for (i, r) in self.readings.iter_mut().enumerate() {
            *r = gyros.get(i).copied().flatten().filter(|v| v.is_finite());
        }
        let n = self.voters();
        let reference = if n >= 3 {
            self.scratch.clear();
            for i in 0..self.tracks.len() {
                if let Some(r) = self.voting(i) {
                    self.scratch.push(r);
                }
            }
            median(&mut self.scratch)
        } else if n == 2 {
            wheel_ref.filter(|w| w.is_finite())
        } else {
            None
        };
        if let Some(reference) = reference {
            let a = lowpass_gain(dt, p.deviation_tau_s);
            for (t, r) in self.tracks.iter_mut().zip(&self.readings) {
                if let Some(r) = r {
                    t.dev += a * ((r - reference) - t.dev);
                }
            }
        }
        self.judge(p, dt, n, reference.is_some());
        let (rate, used) = self.fuse(p, dt);
        Fused {
            rate,
            used,
            outvoted: self.report(p),
        }
    }

    /// Advances the voters' persistence timers and outvotes at most one.
    fn judge(&mut self, p: &ConsensusParams, dt: f64, n: usize, have_ref: bool) {
        let pair = if n == 2 && have_ref {
            let mut devs = (0..self.tracks.len())
                .filter(|&i| self.voting(i).is_some())
                .map(|i| self.tracks[i].dev);
            match (devs.next(), devs.next()) {
                (Some(a), Some(b)) => Some((a, b)),
                _ => None,
            }
        } else {
            None
        };
        let mut worst: Option<(usize, f64)> = None;
        for i in 0..self.tracks.len() {
            if self.voting(i).is_none() {
                continue;
            }
            let t = &mut self.tracks[i];
            let dev = t.dev.abs();
            let over = match pair {
                _ if n >= 3 => dev > p.threshold,
                Some((a, b)) => {
                    dev > p.threshold && (a - b).abs() > p.threshold && dev >= a.abs().max(b.abs())
                }
                None => false,
            };
            t.over_s = if over { t.over_s + dt } else { 0.0 };
            if over && t.over_s >= p.persist_s && worst.is_none_or(|(_, d)| dev > d) {
                worst = Some((i, dev));
            }
        }
        if let Some((i, _)) = worst {
            self.tracks[i].outvoted = true;
        }
    }

    /// The fused rate (median of the voters' bias-corrected readings) and
    /// the relative-bias update.
    fn fuse(&mut self, p: &ConsensusParams, dt: f64) -> (Option<f64>, usize) {
        self.scratch.clear();
        for i in 0..self.tracks.len() {
            if let Some(r) = self.voting(i) {
                self.scratch.push(r - self.tracks[i].rel_bias);
            }
        }
        let used = self.scratch.len();
        let rate = median(&mut self.scratch);
        if let (Some(fused), true) = (rate, used >= 2 && dt > 0.0) {
            self.learn_relative_biases(p, dt, fused);
        }
        (rate, used)
    }

    /// Moves each voter's relative bias towards its reading minus the
    /// fused rate. The steps of the voters that agree (smoothed deviation
    /// within the threshold, not persisting above it) sum to zero: their
    /// relative biases keep a zero sum, so the fused rate's common bias is
    /// their mean bias, anchored to the hardware rather than drifting with
    /// the noise, and a suspect gyro cannot shift the others.
    fn learn_relative_biases(&mut self, p: &ConsensusParams, dt: f64, fused: f64) {
        let a = lowpass_gain(dt, p.relative_bias_tau_s);
        let (mut sum, mut agreeing) = (0.0, 0usize);
        self.scratch.clear();
        for i in 0..self.tracks.len() {
            let Some(r) = self.voting(i) else { continue };
            let t = &mut self.tracks[i];
            t.rel_samples = t.rel_samples.saturating_add(1);
            let g = a.max(1.0 / f64::from(t.rel_samples));
            let innovation = (r - fused) - t.rel_bias;
            // An outlier (a fault starting, a spike) is not learned from:
            // through the zero sum it would shift the others.
            let step = if innovation.abs() <= p.learn_gate {
                g * innovation
            } else {
                0.0
            };
            self.scratch.push(step);
            if t.dev.abs() <= p.threshold && t.over_s == 0.0 {
                sum += step;
                agreeing += 1;
            }
        }
        let mean = if agreeing >= 2 {
            sum / agreeing as f64
        } else {
            0.0
        };
        let mut steps = self.scratch.iter();
        for i in 0..self.tracks.len() {
            if self.voting(i).is_none() {
                continue;
            }
            let t = &mut self.tracks[i];
            let step = steps.next().copied().unwrap_or(0.0);
            let agrees = agreeing >= 2 && t.dev.abs() <= p.threshold && t.over_s == 0.0;
            t.rel_bias += if agrees { step - mean } else { step };
        }
    }

    /// The first outvoted gyro not reported yet, marked reported.
    fn report(&mut self, p: &ConsensusParams) -> Option<Outvote> {
        let (index, t) = self
            .tracks
            .iter_mut()
            .enumerate()
            .find(|(_, t)| t.outvoted && !t.reported)?;
        t.reported = true;
        Some(Outvote {
            index,
            deviation: t.dev,
            threshold: p.threshold,
            persisted_s: t.over_s,
        })
    }
}
