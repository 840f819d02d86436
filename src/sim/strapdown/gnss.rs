//! GNSS velocity measurements: delayed truth plus white noise and outliers.
//!
//! ```text
//! V_gnss(t) = V_true(t - d) + n + o,   n ~ N(0, sd^2 I3)
//! o = m [cos a, sin a, 0] with probability p (else 0),
//!     m ~ U[m_min, m_max] (m/s), a ~ U[0, 2 pi)
//! ```
//!
//! The message is stamped at its nominal time t; its content is the truth at
//! t - d (latency d, s), linearly interpolated between IMU steps of a short
//! truth history kept by the simulator. Before the start of the run the
//! first true velocity is used. Noise (one stream per axis) and outliers
//! (one stream, three draws per sample whether or not it is an outlier) use
//! their own random streams, so the GNSS settings never change the INS.

use super::imu::rng_stream;
use nalgebra::Vector3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;
use std::f64::consts::TAU;

/// Longest latency accepted (s).
pub const MAX_LATENCY_S: f64 = 10.0;

/// GNSS velocity configuration.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GnssConfig {
    /// White noise standard deviation per NED axis (m/s).
    pub velocity_sd_m_s: f64,
    /// Latency d (s): content is the truth at stamp - d.
    pub latency_s: f64,
    /// Probability that a sample is an outlier (-).
    pub outlier_probability: f64,
    /// Range of the outlier magnitude (m/s), horizontal, random direction.
    pub outlier_magnitude_m_s: [f64; 2],
}

impl Default for GnssConfig {
    /// 0.1 m/s per axis, no latency, no outliers (5-20 m/s when enabled).
    fn default() -> Self {
        Self {
            velocity_sd_m_s: 0.1,
            latency_s: 0.0,
            outlier_probability: 0.0,
            outlier_magnitude_m_s: [5.0, 20.0],
        }
    }
}

impl GnssConfig {
    /// Noise-free, latency-free, outlier-free GNSS.
    #[must_use]
    pub fn perfect() -> Self {
        Self {
            velocity_sd_m_s: 0.0,
            ..Self::default()
        }
    }

    /// Checks the ranges.
    ///
    /// # Errors
    /// A message naming the first offending field.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.velocity_sd_m_s.is_finite() && self.velocity_sd_m_s >= 0.0) {
            return Err(format!(
                "gnss.velocity_sd_m_s must be >= 0, got {}",
                self.velocity_sd_m_s
            ));
        }
        if !(self.latency_s.is_finite() && (0.0..=MAX_LATENCY_S).contains(&self.latency_s)) {
            return Err(format!(
                "gnss.latency_s must be in [0, {MAX_LATENCY_S}], got {}",
                self.latency_s
            ));
        }
        if !(0.0..=1.0).contains(&self.outlier_probability) {
            return Err(format!(
                "gnss.outlier_probability must be in [0, 1], got {}",
                self.outlier_probability
            ));
        }
        let [lo, hi] = self.outlier_magnitude_m_s;
        if !(lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo <= hi) {
            return Err(format!(
                "gnss.outlier_magnitude_m_s must satisfy 0 <= min <= max, got {:?}",
                self.outlier_magnitude_m_s
            ));
        }
        Ok(())
    }
}

/// Stream numbers of the GNSS sources (below the IMU's, above the profile's).
mod stream {
    pub const NOISE: u64 = 50;
    pub const OUTLIER: u64 = 60;
}

/// Deterministic GNSS error generator.
#[derive(Clone, Debug)]
pub struct GnssModel {
    cfg: GnssConfig,
    noise: [ChaCha8Rng; 3],
    outlier: ChaCha8Rng,
}

impl GnssModel {
    /// The generator for `cfg` (should have passed [`GnssConfig::validate`]).
    #[must_use]
    pub fn new(cfg: &GnssConfig, seed: u64) -> Self {
        Self {
            cfg: cfg.clone(),
            noise: std::array::from_fn(|i| rng_stream(seed, stream::NOISE + i as u64)),
            outlier: rng_stream(seed, stream::OUTLIER),
        }
    }

    /// Measurement of the (already delayed) true velocity `v_true` (m/s,
    /// NED); returns the measured velocity and whether it is an outlier.
    pub fn measure(&mut self, v_true: &Vector3<f64>) -> (Vector3<f64>, bool) {
        let sd = self.cfg.velocity_sd_m_s;
        let mut v = *v_true;
        if sd > 0.0 {
            for (i, rng) in self.noise.iter_mut().enumerate() {
                let n: f64 = StandardNormal.sample(rng);
                v[i] += sd * n;
            }
        }
        let mut outlier = false;
        if self.cfg.outlier_probability > 0.0 {
            let u: f64 = self.outlier.random();
            let [lo, hi] = self.cfg.outlier_magnitude_m_s;
            let m = lo + (hi - lo) * self.outlier.random::<f64>();
            let a = TAU * self.outlier.random::<f64>();
            if u < self.cfg.outlier_probability {
                outlier = true;
                v.x += m * a.cos();
                v.y += m * a.sin();
            }
        }
        (v, outlier)
    }
}
