//! The yaw-rate gyro on each simulated module (paper IV-A: the module's
//! computer, and so its IMU, rides on the steering link). It reads the
//! body's yaw rate plus the steering rate, with a constant bias and white
//! rate noise, drawn from a generator seeded per module so that a run is
//! reproducible.

use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

/// A gyro's error model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GyroModel {
    /// White rate-noise density, rad/s/√Hz. A reading sampled every Δt s
    /// has a standard deviation of `noise_density / √Δt`.
    #[serde(default = "GyroModel::default_density")]
    pub noise_density: f64,
    /// Standard deviation of each module's constant bias, rad/s: each
    /// module draws its own at start.
    #[serde(default = "GyroModel::default_bias")]
    pub bias: f64,
}

impl GyroModel {
    fn default_density() -> f64 {
        0.005
    }
    fn default_bias() -> f64 {
        0.01
    }
    /// No noise and no bias: the true rate.
    pub const PERFECT: GyroModel = GyroModel {
        noise_density: 0.0,
        bias: 0.0,
    };
}

impl Default for GyroModel {
    /// A MEMS gyro: 0.005 rad/s/√Hz of rate noise and 0.01 rad/s of bias.
    fn default() -> Self {
        GyroModel {
            noise_density: Self::default_density(),
            bias: Self::default_bias(),
        }
    }
}

/// One module's gyro.
#[derive(Debug, Clone, PartialEq)]
pub struct Gyro {
    model: GyroModel,
    /// This module's bias, rad/s.
    pub bias: f64,
    rng: StdRng,
    last: Option<f64>,
}

impl Gyro {
    /// A gyro with `model`, its bias and noise drawn from `seed`.
    pub fn new(model: GyroModel, seed: u64) -> Self {
        let mut rng = StdRng::seed_from_u64(seed);
        let bias = Normal::new(0.0, model.bias.max(0.0)).map_or(0.0, |n| n.sample(&mut rng));
        Gyro {
            model,
            bias,
            rng,
            last: None,
        }
    }

    /// The reading at time `t` s of a true rate `rate` rad/s.
    pub fn read(&mut self, t: f64, rate: f64) -> f64 {
        let dt = match self.last {
            Some(l) if t > l => t - l,
            _ => 0.01,
        };
        self.last = Some(t);
        let sigma = self.model.noise_density.max(0.0) / dt.sqrt();
        let noise = Normal::new(0.0, sigma).map_or(0.0, |n| n.sample(&mut self.rng));
        rate + self.bias + noise
    }
}

/// A seed for module `id` in a world seeded with `world`: FNV-1a of the id,
/// mixed with the world's seed.
pub fn module_seed(id: &str, world: u64) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in id.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h ^ world.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_gyro_reads_the_rate_plus_its_bias_on_average() {
        let mut g = Gyro::new(GyroModel::default(), 7);
        let n = 20_000;
        let mean: f64 = (0..n).map(|k| g.read(k as f64 * 0.01, 0.3)).sum::<f64>() / n as f64;
        assert!(
            (mean - 0.3 - g.bias).abs() < 0.002,
            "{mean} vs bias {}",
            g.bias
        );
        assert!(g.bias.abs() < 0.05);
    }

    #[test]
    fn the_same_seed_gives_the_same_readings() {
        let mut a = Gyro::new(GyroModel::default(), module_seed("w1", 3));
        let mut b = Gyro::new(GyroModel::default(), module_seed("w1", 3));
        let mut c = Gyro::new(GyroModel::default(), module_seed("w2", 3));
        let ra: Vec<f64> = (0..10).map(|k| a.read(k as f64 * 0.01, 0.0)).collect();
        let rb: Vec<f64> = (0..10).map(|k| b.read(k as f64 * 0.01, 0.0)).collect();
        let rc: Vec<f64> = (0..10).map(|k| c.read(k as f64 * 0.01, 0.0)).collect();
        assert_eq!(ra, rb);
        assert_ne!(ra, rc);
    }

    #[test]
    fn a_perfect_gyro_reads_the_true_rate() {
        let mut g = Gyro::new(GyroModel::PERFECT, 1);
        assert_eq!(g.read(0.0, 0.25), 0.25);
        assert_eq!(g.read(0.01, -0.5), -0.5);
    }
}
