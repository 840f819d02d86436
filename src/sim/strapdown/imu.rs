//! IMU error model: per axis constant bias, first-order Gauss-Markov bias
//! instability, white noise on the increments (angle / velocity random
//! walk) and scale-factor error, for 3 gyros and 3 accelerometers.
//!
//! Over an IMU interval k of length dt (s), for each axis (Groves 2nd ed.
//! ch. 4.4 and 14.2.2; IEEE Std 952 for the random walk coefficients):
//!
//! ```text
//! dtheta_meas = (1 + s_g) dtheta_true + (b_g + x_g(k)) dt + N_g sqrt(dt) w
//! dv_meas     = (1 + s_a) dv_true     + (b_a + x_a(k)) dt + N_a sqrt(dt) w
//! x(k+1)      = exp(-dt/tau) x(k) + sigma sqrt(1 - exp(-2 dt/tau)) w,
//!               x(0) ~ N(0, sigma^2)                (stationary start)
//! ```
//!
//! with `w ~ N(0, 1)` independent, `s` the scale-factor error (ppm * 1e-6),
//! `b` the constant bias, `x` the Gauss-Markov (GM) bias of standard
//! deviation `sigma` and correlation time `tau`, `N` the ARW (rad/sqrt(s))
//! or VRW (m/s/sqrt(s)) coefficient. The GM recursion is the exact
//! discretisation of dx/dt = -x/tau + sqrt(2 sigma^2/tau) w(t).
//!
//! Every source of every axis draws from its own ChaCha8 stream (seed, stream
//! number), so that switching one source on or off or changing its value does
//! not change the numbers drawn by any other. A source is off when its
//! magnitude is zero (it then draws nothing).
//!
//! Gyro drift change: from the first interval starting at or after
//! `gyro_change_at` (s) the gyro GM uses the new (sigma, tau). With
//! [`GmChangeMode::Continue`] (default) the process continues from its
//! current value (its variance relaxes to the new sigma^2 with time constant
//! tau_new/2); with [`GmChangeMode::Restart`] it is redrawn from the new
//! stationary distribution N(0, sigma_new^2) (own stream).

use super::earth::G0_STANDARD_M_S2;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::Serialize;

/// 1 deg/h in rad/s.
pub const DEG_PER_H: f64 = std::f64::consts::PI / 180.0 / 3600.0;
/// 1 mg in m/s^2.
pub const MILLI_G: f64 = 1e-3 * G0_STANDARD_M_S2;
/// 1 deg/sqrt(h) in rad/sqrt(s).
pub const DEG_PER_SQRT_H: f64 = std::f64::consts::PI / 180.0 / 60.0;
/// 1 m/s/sqrt(h) in m/s/sqrt(s).
pub const M_S_PER_SQRT_H: f64 = 1.0 / 60.0;

/// Constant (turn-on) bias of a sensor triad.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum ConstantBias {
    /// No constant bias.
    Off,
    /// Drawn once per axis from N(0, sd^2); sd per axis (rad/s or m/s^2).
    Random {
        /// Standard deviation per axis (rad/s for gyros, m/s^2 for accelerometers).
        sd: [f64; 3],
    },
    /// Given per axis (rad/s for gyros, m/s^2 for accelerometers).
    Fixed([f64; 3]),
}

/// What the gyro GM process does at the drift change.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub enum GmChangeMode {
    /// Continue from the current value with the new (sigma, tau).
    #[default]
    Continue,
    /// Redraw from the new stationary distribution N(0, sigma_new^2).
    Restart,
}

/// IMU error configuration. Arrays are per body axis (x fwd, y right, z down).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ImuErrorConfig {
    /// Gyro constant bias (rad/s).
    pub gyro_bias: ConstantBias,
    /// Gyro GM bias instability standard deviation sigma (rad/s); 0 = off.
    pub gyro_gm_sigma_rad_s: [f64; 3],
    /// Gyro GM correlation time tau (s).
    pub gyro_gm_tau_s: [f64; 3],
    /// Angle random walk (rad/sqrt(s)); 0 = off.
    pub gyro_arw_rad_sqrt_s: [f64; 3],
    /// Gyro scale-factor error (ppm); 0 = off.
    pub gyro_scale_factor_ppm: [f64; 3],
    /// Time of the gyro drift change (s since the start); None = no change.
    pub gyro_change_at: Option<f64>,
    /// Gyro GM sigma after the change (rad/s).
    pub gyro_change_sigma_rad_s: [f64; 3],
    /// Gyro GM tau after the change (s).
    pub gyro_change_tau_s: [f64; 3],
    /// Continue or restart the GM process at the change.
    pub gyro_change_mode: GmChangeMode,
    /// Accelerometer constant bias (m/s^2).
    pub accel_bias: ConstantBias,
    /// Accelerometer GM sigma (m/s^2); 0 = off.
    pub accel_gm_sigma_m_s2: [f64; 3],
    /// Accelerometer GM tau (s).
    pub accel_gm_tau_s: [f64; 3],
    /// Velocity random walk (m/s/sqrt(s)); 0 = off.
    pub accel_vrw_m_s_sqrt_s: [f64; 3],
    /// Accelerometer scale-factor error (ppm); 0 = off.
    pub accel_scale_factor_ppm: [f64; 3],
}

impl Default for ImuErrorConfig {
    /// A "1 deg/h" navigation-grade unit: gyro GM 1 deg/h, 3600 s; ARW
    /// 0.005 deg/sqrt(h); accelerometer GM 0.1 mg, 1200 s; VRW 0.01
    /// m/s/sqrt(h); no constant bias, no scale-factor error, no change.
    fn default() -> Self {
        Self {
            gyro_bias: ConstantBias::Off,
            gyro_gm_sigma_rad_s: [DEG_PER_H; 3],
            gyro_gm_tau_s: [3600.0; 3],
            gyro_arw_rad_sqrt_s: [0.005 * DEG_PER_SQRT_H; 3],
            gyro_scale_factor_ppm: [0.0; 3],
            gyro_change_at: None,
            gyro_change_sigma_rad_s: [3.0 * DEG_PER_H; 3],
            gyro_change_tau_s: [3600.0; 3],
            gyro_change_mode: GmChangeMode::Continue,
            accel_bias: ConstantBias::Off,
            accel_gm_sigma_m_s2: [0.1 * MILLI_G; 3],
            accel_gm_tau_s: [1200.0; 3],
            accel_vrw_m_s_sqrt_s: [0.01 * M_S_PER_SQRT_H; 3],
            accel_scale_factor_ppm: [0.0; 3],
        }
    }
}

impl ImuErrorConfig {
    /// A perfect IMU: every source off.
    #[must_use]
    pub fn none() -> Self {
        Self {
            gyro_bias: ConstantBias::Off,
            gyro_gm_sigma_rad_s: [0.0; 3],
            gyro_arw_rad_sqrt_s: [0.0; 3],
            gyro_change_at: None,
            accel_bias: ConstantBias::Off,
            accel_gm_sigma_m_s2: [0.0; 3],
            accel_vrw_m_s_sqrt_s: [0.0; 3],
            ..Self::default()
        }
    }

    /// Checks signs and finiteness.
    ///
    /// # Errors
    /// A message naming the first offending field.
    pub fn validate(&self) -> Result<(), String> {
        fn nonneg(name: &str, a: &[f64; 3]) -> Result<(), String> {
            if a.iter().all(|x| x.is_finite() && *x >= 0.0) {
                Ok(())
            } else {
                Err(format!("imu.{name} must be finite and >= 0, got {a:?}"))
            }
        }
        fn finite(name: &str, a: &[f64; 3]) -> Result<(), String> {
            if a.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(format!("imu.{name} must be finite, got {a:?}"))
            }
        }
        fn tau(name: &str, sigma: &[f64; 3], tau: &[f64; 3]) -> Result<(), String> {
            for (s, t) in sigma.iter().zip(tau) {
                if *s > 0.0 && !(t.is_finite() && *t > 0.0) {
                    return Err(format!("imu.{name} must be finite and > 0, got {tau:?}"));
                }
            }
            Ok(())
        }
        fn bias(name: &str, b: &ConstantBias) -> Result<(), String> {
            match b {
                ConstantBias::Off => Ok(()),
                ConstantBias::Random { sd } => nonneg(name, sd),
                ConstantBias::Fixed(v) => finite(name, v),
            }
        }
        bias("gyro_bias", &self.gyro_bias)?;
        nonneg("gyro_gm_sigma_rad_s", &self.gyro_gm_sigma_rad_s)?;
        tau(
            "gyro_gm_tau_s",
            &self.gyro_gm_sigma_rad_s,
            &self.gyro_gm_tau_s,
        )?;
        nonneg("gyro_arw_rad_sqrt_s", &self.gyro_arw_rad_sqrt_s)?;
        finite("gyro_scale_factor_ppm", &self.gyro_scale_factor_ppm)?;
        if let Some(t) = self.gyro_change_at {
            if !(t.is_finite() && t >= 0.0) {
                return Err(format!(
                    "imu.gyro_change_at must be finite and >= 0, got {t}"
                ));
            }
            nonneg("gyro_change_sigma_rad_s", &self.gyro_change_sigma_rad_s)?;
            // tau is needed after the change even when the new sigma is 0 in
            // Continue mode (the old value decays with it).
            tau("gyro_change_tau_s", &[1.0; 3], &self.gyro_change_tau_s)?;
        }
        bias("accel_bias", &self.accel_bias)?;
        nonneg("accel_gm_sigma_m_s2", &self.accel_gm_sigma_m_s2)?;
        tau(
            "accel_gm_tau_s",
            &self.accel_gm_sigma_m_s2,
            &self.accel_gm_tau_s,
        )?;
        nonneg("accel_vrw_m_s_sqrt_s", &self.accel_vrw_m_s_sqrt_s)?;
        finite("accel_scale_factor_ppm", &self.accel_scale_factor_ppm)?;
        Ok(())
    }
}

/// Stream numbers of the IMU sources (axis i adds i). Other modules use
/// numbers below 100.
mod stream {
    pub const GYRO_BIAS: u64 = 100;
    pub const GYRO_GM: u64 = 110;
    pub const GYRO_WHITE: u64 = 120;
    pub const GYRO_RESTART: u64 = 130;
    pub const ACCEL_BIAS: u64 = 140;
    pub const ACCEL_GM: u64 = 150;
    pub const ACCEL_WHITE: u64 = 160;
}

/// A ChaCha8 generator on stream `stream` of `seed`.
#[must_use]
pub fn rng_stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// One first-order Gauss-Markov process, exactly discretised at `dt`.
#[derive(Clone, Debug)]
struct GaussMarkov {
    x: f64,
    sigma: f64,
    tau_s: f64,
    phi: f64,
    q_sd: f64,
    rng: ChaCha8Rng,
}

impl GaussMarkov {
    fn new(sigma: f64, tau_s: f64, dt_s: f64, mut rng: ChaCha8Rng) -> Self {
        let x = if sigma > 0.0 {
            sigma * normal(&mut rng)
        } else {
            0.0
        };
        let mut gm = Self {
            x,
            sigma,
            tau_s,
            phi: 0.0,
            q_sd: 0.0,
            rng,
        };
        gm.set_params(sigma, tau_s, dt_s);
        gm
    }

    fn set_params(&mut self, sigma: f64, tau_s: f64, dt_s: f64) {
        self.sigma = sigma;
        self.tau_s = tau_s;
        if tau_s > 0.0 {
            self.phi = (-dt_s / tau_s).exp();
            // 1 - phi^2 via expm1 keeps precision for dt << tau.
            self.q_sd = sigma * (-(-2.0 * dt_s / tau_s).exp_m1()).sqrt();
        } else {
            self.phi = 0.0;
            self.q_sd = 0.0;
        }
    }

    fn advance(&mut self) {
        if self.q_sd > 0.0 {
            self.x = self.phi * self.x + self.q_sd * normal(&mut self.rng);
        } else {
            self.x *= self.phi;
        }
    }
}

/// Error sources of one sensor axis.
#[derive(Clone, Debug)]
struct Axis {
    bias: f64,
    scale: f64,
    gm: GaussMarkov,
    white_sd: f64,
    white_rng: ChaCha8Rng,
    /// Total rate error of the last interval (bias + GM + scale part).
    last_error: f64,
    /// GM part of the last interval.
    last_gm: f64,
}

impl Axis {
    /// Corrupts one increment `inc` (rad or m/s) over `dt_s`.
    fn apply(&mut self, inc: f64, dt_s: f64) -> f64 {
        let rate_err = self.bias + self.gm.x;
        self.last_gm = self.gm.x;
        self.last_error = rate_err + self.scale * inc / dt_s;
        let mut out = inc + self.scale * inc + rate_err * dt_s;
        if self.white_sd > 0.0 {
            out += self.white_sd * normal(&mut self.white_rng);
        }
        self.gm.advance();
        out
    }
}

/// Per-axis parameters of one triad, for [`Triad::new`].
struct TriadSpec<'a> {
    bias: &'a ConstantBias,
    gm_sigma: &'a [f64; 3],
    gm_tau: &'a [f64; 3],
    white: &'a [f64; 3],
    scale_ppm: &'a [f64; 3],
    streams: [u64; 3],
}

#[derive(Clone, Debug)]
struct Triad([Axis; 3]);

impl Triad {
    fn new(spec: &TriadSpec<'_>, seed: u64, dt_s: f64) -> Self {
        let [s_bias, s_gm, s_white] = spec.streams;
        Self(std::array::from_fn(|i| {
            let bias = match spec.bias {
                ConstantBias::Off => 0.0,
                ConstantBias::Fixed(v) => v[i],
                ConstantBias::Random { sd } => {
                    sd[i] * normal(&mut rng_stream(seed, s_bias + i as u64))
                }
            };
            Axis {
                bias,
                scale: spec.scale_ppm[i] * 1e-6,
                gm: GaussMarkov::new(
                    spec.gm_sigma[i],
                    spec.gm_tau[i],
                    dt_s,
                    rng_stream(seed, s_gm + i as u64),
                ),
                white_sd: spec.white[i] * dt_s.sqrt(),
                white_rng: rng_stream(seed, s_white + i as u64),
                last_error: bias,
                last_gm: 0.0,
            }
        }))
    }

    fn apply(&mut self, inc: &Vector3<f64>, dt_s: f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| self.0[i].apply(inc[i], dt_s))
    }

    fn field(&self, f: impl Fn(&Axis) -> f64) -> Vector3<f64> {
        Vector3::from_fn(|i, _| f(&self.0[i]))
    }
}

/// Deterministic IMU error generator at a fixed step.
#[derive(Clone, Debug)]
pub struct ImuErrorModel {
    dt_s: f64,
    steps: u64,
    gyro: Triad,
    accel: Triad,
    change_at_step: Option<u64>,
    change_sigma: [f64; 3],
    change_tau: [f64; 3],
    change_mode: GmChangeMode,
    restart_rngs: [ChaCha8Rng; 3],
}

impl ImuErrorModel {
    /// Builds the model for IMU step `dt_s` (s), drawing the constant biases
    /// and the GM initial values. `cfg` should have passed
    /// [`ImuErrorConfig::validate`]; invalid values give meaningless (but
    /// not panicking) output.
    #[must_use]
    pub fn new(cfg: &ImuErrorConfig, seed: u64, dt_s: f64) -> Self {
        let gyro = Triad::new(
            &TriadSpec {
                bias: &cfg.gyro_bias,
                gm_sigma: &cfg.gyro_gm_sigma_rad_s,
                gm_tau: &cfg.gyro_gm_tau_s,
                white: &cfg.gyro_arw_rad_sqrt_s,
                scale_ppm: &cfg.gyro_scale_factor_ppm,
                streams: [stream::GYRO_BIAS, stream::GYRO_GM, stream::GYRO_WHITE],
            },
            seed,
            dt_s,
        );
        let accel = Triad::new(
            &TriadSpec {
                bias: &cfg.accel_bias,
                gm_sigma: &cfg.accel_gm_sigma_m_s2,
                gm_tau: &cfg.accel_gm_tau_s,
                white: &cfg.accel_vrw_m_s_sqrt_s,
                scale_ppm: &cfg.accel_scale_factor_ppm,
                streams: [stream::ACCEL_BIAS, stream::ACCEL_GM, stream::ACCEL_WHITE],
            },
            seed,
            dt_s,
        );
        // First interval whose start time k dt is >= the change time.
        let change_at_step = cfg
            .gyro_change_at
            .map(|t| (t / dt_s - 1e-9).ceil().max(0.0) as u64);
        Self {
            dt_s,
            steps: 0,
            gyro,
            accel,
            change_at_step,
            change_sigma: cfg.gyro_change_sigma_rad_s,
            change_tau: cfg.gyro_change_tau_s,
            change_mode: cfg.gyro_change_mode,
            restart_rngs: std::array::from_fn(|i| {
                rng_stream(seed, stream::GYRO_RESTART + i as u64)
            }),
        }
    }

    /// Corrupts the ideal increments of the next interval: returns the
    /// measured (gyro rad, accelerometer m/s) increments.
    pub fn step(
        &mut self,
        dtheta: &Vector3<f64>,
        dv: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        if self.change_at_step == Some(self.steps) {
            for (i, axis) in self.gyro.0.iter_mut().enumerate() {
                axis.gm
                    .set_params(self.change_sigma[i], self.change_tau[i], self.dt_s);
                if self.change_mode == GmChangeMode::Restart {
                    axis.gm.x = self.change_sigma[i] * normal(&mut self.restart_rngs[i]);
                }
            }
        }
        self.steps += 1;
        (
            self.gyro.apply(dtheta, self.dt_s),
            self.accel.apply(dv, self.dt_s),
        )
    }

    /// Gyro rate error of the last interval (rad/s, body): bias + GM +
    /// scale factor x true rate (white noise excluded).
    #[must_use]
    pub fn gyro_error(&self) -> Vector3<f64> {
        self.gyro.field(|a| a.last_error)
    }

    /// Gyro GM bias of the last interval (rad/s, body).
    #[must_use]
    pub fn gyro_gm(&self) -> Vector3<f64> {
        self.gyro.field(|a| a.last_gm)
    }

    /// Accelerometer error of the last interval (m/s^2, body): bias + GM +
    /// scale factor x true specific force (white noise excluded).
    #[must_use]
    pub fn accel_error(&self) -> Vector3<f64> {
        self.accel.field(|a| a.last_error)
    }

    /// Accelerometer GM bias of the last interval (m/s^2, body).
    #[must_use]
    pub fn accel_gm(&self) -> Vector3<f64> {
        self.accel.field(|a| a.last_gm)
    }

    /// Gyro GM parameters of the last interval (before the first step: the
    /// initial ones): (sigma rad/s, tau s) per axis. The change applies from
    /// the first interval starting at or after `gyro_change_at`.
    #[must_use]
    pub fn gyro_gm_params(&self) -> ([f64; 3], [f64; 3]) {
        (
            std::array::from_fn(|i| self.gyro.0[i].gm.sigma),
            std::array::from_fn(|i| self.gyro.0[i].gm.tau_s),
        )
    }

    /// Constant gyro bias drawn or given (rad/s, body).
    #[must_use]
    pub fn gyro_bias(&self) -> Vector3<f64> {
        self.gyro.field(|a| a.bias)
    }

    /// Constant accelerometer bias drawn or given (m/s^2, body).
    #[must_use]
    pub fn accel_bias(&self) -> Vector3<f64> {
        self.accel.field(|a| a.bias)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn only_gm(sigma: f64, tau_s: f64) -> ImuErrorConfig {
        ImuErrorConfig {
            gyro_gm_sigma_rad_s: [sigma; 3],
            gyro_gm_tau_s: [tau_s; 3],
            accel_gm_sigma_m_s2: [sigma; 3],
            accel_gm_tau_s: [tau_s; 3],
            ..ImuErrorConfig::none()
        }
    }

    /// Sample sd and lag-`lag` autocorrelation coefficient.
    fn sd_and_autocorr(x: &[f64], lag: usize) -> (f64, f64) {
        let n = x.len() as f64;
        let mean = x.iter().sum::<f64>() / n;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        let cov = x
            .windows(lag + 1)
            .map(|w| (w[0] - mean) * (w[lag] - mean))
            .sum::<f64>()
            / (x.len() - lag) as f64;
        (var.sqrt(), cov / var)
    }

    fn gm_series(cfg: &ImuErrorConfig, seed: u64, dt_s: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
        let mut m = ImuErrorModel::new(cfg, seed, dt_s);
        let z = Vector3::zeros();
        (0..n)
            .map(|_| {
                m.step(&z, &z);
                (m.gyro_gm()[0], m.accel_gm()[2])
            })
            .unzip()
    }

    #[test]
    fn gauss_markov_sd_and_autocorrelation() {
        // 1000 correlation times: sd to ~3 %, autocorrelation to ~0.03.
        let (g, a) = gm_series(&only_gm(2.0, 10.0), 7, 0.01, 1_000_000);
        for x in [&g, &a] {
            let (sd, rho) = sd_and_autocorr(x, 1000);
            println!("GM sigma 2, tau 10 s: sd {sd:.3}, rho(tau) {rho:.3} (e^-1 = 0.368)");
            assert!((sd / 2.0 - 1.0).abs() < 0.1, "{sd}");
            assert!((rho - (-1.0f64).exp()).abs() < 0.06, "{rho}");
        }
    }

    #[test]
    fn default_gyro_gm_long_run() {
        // The default 1 deg/h, 3600 s gyro GM over 1e6 s (~280 tau) at dt 1 s.
        let cfg = ImuErrorConfig::default();
        let (g, _) = gm_series(&cfg, 3, 1.0, 1_000_000);
        let (sd, rho) = sd_and_autocorr(&g, 3600);
        println!(
            "default gyro GM: sd {:.3} deg/h, rho(3600 s) {rho:.3}",
            sd / DEG_PER_H
        );
        assert!((sd / DEG_PER_H - 1.0).abs() < 0.2);
        assert!((rho - (-1.0f64).exp()).abs() < 0.1);
        // Stationary start: across seeds the first value has sd sigma.
        let (mut s2g, mut s2a) = (0.0, 0.0);
        let n = 2000;
        for seed in 0..n {
            let m = ImuErrorModel::new(&cfg, seed, 0.01);
            s2g += m.gyro.0[1].gm.x.powi(2);
            s2a += m.accel.0[2].gm.x.powi(2);
        }
        let sg = (s2g / n as f64).sqrt() / DEG_PER_H;
        let sa = (s2a / n as f64).sqrt() / MILLI_G;
        println!("initial GM over {n} seeds: gyro {sg:.3} deg/h, accel {sa:.4} mg");
        assert!((sg - 1.0).abs() < 0.05 && (sa / 0.1 - 1.0).abs() < 0.05);
    }

    #[test]
    fn random_walks_scale_with_sqrt_t() {
        let n_arw = 1e-3; // rad/sqrt(s)
        let n_vrw = 2e-3; // m/s/sqrt(s)
        let cfg = ImuErrorConfig {
            gyro_arw_rad_sqrt_s: [n_arw; 3],
            accel_vrw_m_s_sqrt_s: [n_vrw; 3],
            ..ImuErrorConfig::none()
        };
        let dt = 0.01;
        let mut m = ImuErrorModel::new(&cfg, 11, dt);
        let z = Vector3::zeros();
        let (g, a): (Vec<f64>, Vec<f64>) = (0..1_000_000)
            .map(|_| {
                let (dth, dv) = m.step(&z, &z);
                (dth[2], dv[0])
            })
            .unzip();
        for (x, coef, name) in [(&g, n_arw, "ARW"), (&a, n_vrw, "VRW")] {
            let mut sds = Vec::new();
            for window_s in [1.0, 16.0] {
                let len = (window_s / dt) as usize;
                let sums: Vec<f64> = x.chunks_exact(len).map(|c| c.iter().sum()).collect();
                let sd = (sums.iter().map(|s| s * s).sum::<f64>() / sums.len() as f64).sqrt();
                let expected = coef * f64::sqrt(window_s);
                println!("{name}: sd over {window_s} s = {sd:.3e} (N sqrt(t) = {expected:.3e})");
                assert!((sd / expected - 1.0).abs() < 0.1, "{name} {window_s}");
                sds.push(sd);
            }
            assert!((sds[1] / sds[0] / 4.0 - 1.0).abs() < 0.1);
        }
    }

    #[test]
    fn sources_use_independent_streams() {
        let a_cfg = ImuErrorConfig::default();
        let b_cfg = ImuErrorConfig {
            gyro_arw_rad_sqrt_s: [0.05 * DEG_PER_SQRT_H; 3],
            accel_gm_sigma_m_s2: [0.0; 3],
            gyro_bias: ConstantBias::Random { sd: [DEG_PER_H; 3] },
            ..ImuErrorConfig::default()
        };
        let (ga, _) = gm_series(&a_cfg, 5, 0.01, 10_000);
        let (gb, _) = gm_series(&b_cfg, 5, 0.01, 10_000);
        assert_eq!(ga, gb);
        // Each axis has its own stream.
        let m = ImuErrorModel::new(&a_cfg, 5, 0.01);
        let x = m.gyro_gm_params();
        assert_eq!(x.0, [DEG_PER_H; 3]);
        assert_ne!(m.gyro.0[0].gm.x, m.gyro.0[1].gm.x);
    }

    #[test]
    fn bias_and_scale_factor() {
        let cfg = ImuErrorConfig {
            gyro_bias: ConstantBias::Fixed([1e-6, 0.0, 0.0]),
            gyro_scale_factor_ppm: [100.0, 0.0, 0.0],
            accel_bias: ConstantBias::Fixed([0.0, 0.0, 1e-3]),
            accel_scale_factor_ppm: [0.0, 0.0, -50.0],
            ..ImuErrorConfig::none()
        };
        let dt = 0.01;
        let mut m = ImuErrorModel::new(&cfg, 1, dt);
        let dth = Vector3::new(1e-3, 0.0, 0.0); // 0.1 rad/s
        let dv = Vector3::new(0.0, 0.0, -0.0981); // -9.81 m/s^2
        let (mt, mv) = m.step(&dth, &dv);
        assert!((mt.x - (1e-3 * (1.0 + 1e-4) + 1e-6 * dt)).abs() < 1e-18);
        assert!((mv.z - (-0.0981 * (1.0 - 50e-6) + 1e-3 * dt)).abs() < 1e-16);
        assert!((m.gyro_error().x - (1e-6 + 1e-4 * 0.1)).abs() < 1e-18);
        assert!((m.accel_error().z - (1e-3 + 50e-6 * 9.81)).abs() < 1e-15);
        assert_eq!(m.gyro_gm(), Vector3::zeros());
        assert_eq!(m.gyro_bias(), Vector3::new(1e-6, 0.0, 0.0));
    }

    #[test]
    fn drift_change_continue_and_restart() {
        let mut cfg = ImuErrorConfig {
            gyro_gm_sigma_rad_s: [DEG_PER_H; 3],
            gyro_change_at: Some(1.0),
            gyro_change_sigma_rad_s: [10.0 * DEG_PER_H; 3],
            gyro_change_tau_s: [100.0; 3],
            ..ImuErrorConfig::none()
        };
        let z = Vector3::zeros();
        for mode in [GmChangeMode::Continue, GmChangeMode::Restart] {
            cfg.gyro_change_mode = mode;
            let mut m = ImuErrorModel::new(&cfg, 9, 0.01);
            let mut prev = 0.0;
            let mut jump = 0.0;
            for k in 0..200 {
                m.step(&z, &z);
                let x = m.gyro_gm()[0];
                if k == 100 {
                    jump = (x - prev).abs();
                    assert_eq!(m.gyro_gm_params().1, [100.0; 3]);
                } else if k == 99 {
                    assert_eq!(m.gyro_gm_params().1, [3600.0; 3]);
                }
                prev = x;
            }
            println!(
                "{mode:?}: GM jump at the change {:.3} deg/h",
                jump / DEG_PER_H
            );
            match mode {
                // One step of the old process moves by ~sigma sqrt(2 dt/tau).
                GmChangeMode::Continue => assert!(jump < 0.2 * DEG_PER_H),
                GmChangeMode::Restart => assert!(jump > 0.5 * DEG_PER_H),
            }
        }
    }
}
