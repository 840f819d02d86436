//! The paper's modules M1-M4: one sequential Kalman filter of the channel model with
//! fixed gyro-drift parameters (a "cell").
//!
//! M1 predict `x- = Phi x+`; M2 covariance `P- = Phi P+ Phi^T + Qd`; M3 gain
//! `S = H P- H^T + r`, `K = P- H^T / S`; M4 update `x+ = x- + K nu`, `nu = z - H x-`,
//! and the Joseph form `P+ = (I - K H) P- (I - K H)^T + K r K^T`, which stays symmetric
//! positive definite in floating point where the short form `(I - K H) P-` does not.
//!
//! # Steady-state gain
//! The covariance recursion does not depend on the data. Once the gain and innovation
//! variance stop changing (relative change below a tolerance for several steps at the
//! same `dt` and `r`), the cell freezes them and a step costs a 4x4 matrix-vector
//! product. Any change of `dt` or `r`, or a skipped update, thaws the cell, which then
//! carries on from the stored steady-state covariance: freezing never changes the
//! filter's equations, only when they are evaluated.
//!
//! All quantities here are in the internal units of [`crate::model::Scaling`]; `z` and
//! `r` are m/s and (m/s)^2 because `dV` is not scaled.
//!
//! Reference: R. G. Brown, P. Y. C. Hwang, "Introduction to Random Signals and Applied
//! Kalman Filtering", 4th ed., ch. 4 (Joseph form, eq. 4.2.18).

use nalgebra::{Matrix4, Vector4};

use crate::model::{DV, Discrete};

/// ln(2 pi).
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Number of consecutive steps under the tolerance before a cell freezes its gain.
const FREEZE_AFTER: u32 = 20;

/// A Kalman step could not be taken; the cell's state is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KalmanError {
    /// The observation or its variance is NaN or infinite.
    #[error("non-finite observation z = {z} m/s or variance r = {r} (m/s)^2")]
    NonFinite {
        /// Observation, m/s.
        z: f64,
        /// Observation noise variance, (m/s)^2.
        r: f64,
    },
    /// The innovation variance is not positive: the covariance has lost definiteness.
    #[error("innovation variance S = {s} (m/s)^2 is not positive")]
    NotPositiveDefinite {
        /// Innovation variance, (m/s)^2.
        s: f64,
    },
}

/// Identifies a discretisation: step in ns and the observation variance's bits.
/// Frozen gains are valid only for the key they converged under.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepKey {
    /// Step length, ns.
    pub dt_ns: i64,
    /// `r.to_bits()`.
    pub r_bits: u64,
}

/// Innovation of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// `nu = z - H x-`, m/s.
    pub nu: f64,
    /// `S = H P- H^T + r`, (m/s)^2.
    pub s: f64,
}

impl Innovation {
    /// Gaussian log-likelihood of the innovation, `-1/2 (ln 2 pi S + nu^2 / S)`.
    #[inline]
    pub fn log_likelihood(&self) -> f64 {
        -0.5 * (LN_2PI + self.s.ln() + self.nu * self.nu / self.s)
    }

    /// Normalised innovation `nu / sqrt(S)`.
    #[inline]
    pub fn normalised(&self) -> f64 {
        self.nu / self.s.sqrt()
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Frozen {
    key: StepKey,
    gain: Vector4<f64>,
    s: f64,
    half_ln_2pi_s: f64,
    p_prior: Matrix4<f64>,
    p_post: Matrix4<f64>,
}

/// Where the cell is in its predict/update cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// `x`, `p` are posterior (or initial).
    Posterior,
    /// `x`, `p` are prior; an update or a skip must follow.
    Prior,
}

/// One fixed-parameter Kalman filter (modules M1-M4), internal units.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    x: Vector4<f64>,
    p: Matrix4<f64>,
    /// Drift sigma of this cell in deg/h (selects Qd from a [`Discrete`]).
    sigma_scaled: f64,
    frozen: Option<Frozen>,
    last_key: Option<StepKey>,
    last_update_key: Option<StepKey>,
    last_gain: Vector4<f64>,
    last_s: f64,
    calm_steps: u32,
    phase: Phase,
    /// Observation variance of the step in progress, (m/s)^2.
    r: f64,
    freeze_tolerance: f64,
}

impl Cell {
    /// A cell at state `x0` with covariance `p0` (internal units) and drift sigma
    /// `sigma_scaled` (deg/h). `freeze_tolerance` is the relative change of gain and
    /// innovation variance under which the gain freezes (0 never freezes).
    pub fn new(
        x0: Vector4<f64>,
        p0: Matrix4<f64>,
        sigma_scaled: f64,
        freeze_tolerance: f64,
    ) -> Self {
        Self {
            x: x0,
            p: p0,
            sigma_scaled,
            frozen: None,
            last_key: None,
            last_update_key: None,
            last_gain: Vector4::zeros(),
            last_s: 0.0,
            calm_steps: 0,
            phase: Phase::Posterior,
            r: 0.0,
            freeze_tolerance,
        }
    }

    /// State estimate (internal units).
    #[inline]
    pub fn x(&self) -> &Vector4<f64> {
        &self.x
    }

    /// Covariance of the current estimate (internal units).
    #[inline]
    pub fn p(&self) -> &Matrix4<f64> {
        match (&self.frozen, self.phase) {
            (Some(f), Phase::Posterior) => &f.p_post,
            (Some(f), Phase::Prior) => &f.p_prior,
            (None, _) => &self.p,
        }
    }

    /// Whether the cell runs on a frozen steady-state gain.
    pub fn is_frozen(&self) -> bool {
        self.frozen.is_some()
    }

    /// M1-M2: propagate state and covariance over one step `d`; `key` names the step
    /// and the observation variance `r` ((m/s)^2) the update will use.
    pub fn predict(&mut self, d: &Discrete, key: StepKey, r: f64) {
        self.x = d.phi * self.x;
        self.r = r;
        if let Some(f) = &self.frozen {
            if f.key == key {
                self.phase = Phase::Prior;
                return;
            }
            self.p = f.p_post;
            self.frozen = None;
            self.calm_steps = 0;
        }
        let p = d.phi * self.p * d.phi.transpose() + d.qd(self.sigma_scaled);
        self.p = symmetrised(&p);
        self.last_key = Some(key);
        self.phase = Phase::Prior;
    }

    /// M3: innovation of observation `z` (m/s) against the predicted state.
    #[inline]
    pub fn innovation(&self, z: f64) -> Innovation {
        let s = match &self.frozen {
            Some(f) => f.s,
            None => self.p[(DV, DV)] + self.r,
        };
        Innovation {
            nu: z - self.x[DV],
            s,
        }
    }

    /// M3-M4: gain and update with observation `z` (m/s); returns the innovation and
    /// the step's log-likelihood.
    ///
    /// # Errors
    /// [`KalmanError::NonFinite`] for a non-finite `z` or observation variance, and
    /// [`KalmanError::NotPositiveDefinite`] when `S <= 0`; the cell is then left at its
    /// prior, exactly as after [`Cell::skip_update`].
    pub fn update(&mut self, z: f64) -> Result<(Innovation, f64), KalmanError> {
        let r = self.r;
        if !z.is_finite() || !r.is_finite() || r < 0.0 {
            self.skip_update();
            return Err(KalmanError::NonFinite { z, r });
        }
        if let Some(f) = &self.frozen {
            let nu = z - self.x[DV];
            self.x += f.gain * nu;
            self.phase = Phase::Posterior;
            let ll = -(f.half_ln_2pi_s + 0.5 * nu * nu / f.s);
            return Ok((Innovation { nu, s: f.s }, ll));
        }
        let inn = self.innovation(z);
        if !(inn.s > 0.0) || !inn.s.is_finite() {
            self.skip_update();
            return Err(KalmanError::NotPositiveDefinite { s: inn.s });
        }
        let pht = self.p.column(DV).into_owned();
        let gain = pht / inn.s;
        self.x += gain * inn.nu;
        // Joseph form with H = [1 0 0 0]: (I - K H) P (I - K H)^T + K r K^T.
        let mut ikh = Matrix4::<f64>::identity();
        for i in 0..4 {
            ikh[(i, DV)] -= gain[i];
        }
        let p_prior = self.p;
        let p = ikh * p_prior * ikh.transpose() + gain * gain.transpose() * r;
        self.p = symmetrised(&p);
        self.phase = Phase::Posterior;
        self.track_convergence(gain, inn.s, p_prior);
        Ok((inn, inn.log_likelihood()))
    }

    /// The observation is missing (gated out, invalid): the prior becomes the
    /// posterior. A frozen cell thaws, because its covariance now differs from the
    /// steady state.
    pub fn skip_update(&mut self) {
        if self.phase != Phase::Prior {
            return;
        }
        if let Some(f) = self.frozen.take() {
            self.p = f.p_prior;
        }
        self.calm_steps = 0;
        self.phase = Phase::Posterior;
    }

    fn track_convergence(&mut self, gain: Vector4<f64>, s: f64, p_prior: Matrix4<f64>) {
        let Some(key) = self.last_key else { return };
        let dk = (gain - self.last_gain).abs().max() / gain.abs().max().max(f64::MIN_POSITIVE);
        let ds = (s - self.last_s).abs() / s;
        let same_step = self.last_update_key == Some(key);
        self.last_gain = gain;
        self.last_s = s;
        self.last_update_key = Some(key);
        if same_step && dk <= self.freeze_tolerance && ds <= self.freeze_tolerance {
            self.calm_steps += 1;
        } else {
            self.calm_steps = 0;
        }
        if self.freeze_tolerance > 0.0 && self.calm_steps >= FREEZE_AFTER {
            self.frozen = Some(Frozen {
                key,
                gain,
                s,
                half_ln_2pi_s: 0.5 * (LN_2PI + s.ln()),
                p_prior,
                p_post: self.p,
            });
        }
    }
}

/// Forces exact symmetry: `(P + P^T) / 2`.
#[inline]
fn symmetrised(p: &Matrix4<f64>) -> Matrix4<f64> {
    (p + p.transpose()) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(dt_ns: i64, r: f64) -> StepKey {
        StepKey {
            dt_ns,
            r_bits: r.to_bits(),
        }
    }

    /// phi couples dV to delta with 0.5; Q = 0; P0 = I; r = 1: every number below is
    /// worked by hand.
    #[test]
    fn hand_computed_step() {
        let mut phi = Matrix4::identity();
        phi[(0, 1)] = 0.5;
        let d = Discrete {
            phi,
            qd_accel: Matrix4::zeros(),
            qd_gyro_unit: Matrix4::zeros(),
        };
        let mut c = Cell::new(Vector4::new(1.0, 2.0, 0.0, 0.0), Matrix4::identity(), 1.0, 0.0);
        c.predict(&d, key(1, 1.0), 1.0);
        assert_eq!(*c.x(), Vector4::new(2.0, 2.0, 0.0, 0.0));
        assert_eq!(c.p()[(0, 0)], 1.25);
        assert_eq!(c.p()[(0, 1)], 0.5);
        let (inn, ll) = c.update(3.5).unwrap();
        assert_eq!(inn.nu, 1.5);
        assert_eq!(inn.s, 2.25);
        // K = [5/9, 2/9, 0, 0]
        let x = c.x();
        assert!((x[0] - (2.0 + 1.5 * 5.0 / 9.0)).abs() < 1e-15);
        assert!((x[1] - (2.0 + 1.5 * 2.0 / 9.0)).abs() < 1e-15);
        let p = c.p();
        assert!((p[(0, 0)] - 5.0 / 9.0).abs() < 1e-15);
        assert!((p[(0, 1)] - 2.0 / 9.0).abs() < 1e-15);
        assert!((p[(1, 1)] - 8.0 / 9.0).abs() < 1e-15);
        assert_eq!(p[(2, 2)], 1.0);
        assert_eq!(*p, p.transpose());
        let want = -0.5 * ((2.0 * std::f64::consts::PI * 2.25).ln() + 1.0);
        assert!((ll - want).abs() < 1e-14);
        assert!((inn.log_likelihood() - want).abs() < 1e-14);
    }

    #[test]
    fn non_finite_observation_is_an_error_and_leaves_the_prior() {
        let d = Discrete {
            phi: Matrix4::identity(),
            qd_accel: Matrix4::identity() * 0.1,
            qd_gyro_unit: Matrix4::zeros(),
        };
        let mut c = Cell::new(Vector4::zeros(), Matrix4::identity(), 1.0, 0.0);
        for z in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            c.predict(&d, key(1, 1.0), 1.0);
            let prior = (*c.x(), *c.p());
            assert!(matches!(c.update(z), Err(KalmanError::NonFinite { .. })));
            assert_eq!((*c.x(), *c.p()), prior);
        }
        let mut c = Cell::new(Vector4::zeros(), Matrix4::identity(), 1.0, 0.0);
        c.predict(&d, key(1, f64::NAN), f64::NAN);
        assert!(matches!(c.update(0.0), Err(KalmanError::NonFinite { .. })));
        assert!(c.p().iter().all(|v| v.is_finite()));
    }

    #[test]
    fn not_positive_innovation_variance_is_an_error() {
        let d = Discrete {
            phi: Matrix4::identity(),
            qd_accel: Matrix4::zeros(),
            qd_gyro_unit: Matrix4::zeros(),
        };
        let mut c = Cell::new(Vector4::zeros(), Matrix4::zeros(), 1.0, 0.0);
        c.predict(&d, key(1, 0.0), 0.0);
        assert!(matches!(c.update(1.0), Err(KalmanError::NotPositiveDefinite { .. })));
        assert_eq!(*c.x(), Vector4::zeros());
    }

    /// A frozen cell gives the same estimates as one that keeps propagating P.
    #[test]
    fn frozen_gain_equals_full_recursion() {
        let m = crate::model::LoopModel {
            gravity: 9.80665,
            earth_radius: 6.371e6,
            accel_sigma: 1e-4 * 9.80665,
            accel_tau: 1200.0,
        };
        let d = m.discretize(360.0, 1.0);
        let p0 = Matrix4::from_diagonal(&Vector4::new(0.09, 0.09, 0.01, 1.0));
        let mut full = Cell::new(Vector4::zeros(), p0, 1.0, 0.0);
        let mut fast = Cell::new(Vector4::zeros(), p0, 1.0, 1e-9);
        let r = 0.01;
        let mut z = 0.0_f64;
        let mut froze_at: Vec<(usize, bool)> = Vec::new();
        for i in 0..60_000 {
            z = 0.999 * z + 0.01 * ((i as f64) * 0.37).sin();
            // A different step now and then thaws the cell.
            let (dt_ns, dd) = if i == 25_000 { (2, m.discretize(360.0, 2.0)) } else { (1, d) };
            full.predict(&dd, key(dt_ns, r), r);
            fast.predict(&dd, key(dt_ns, r), r);
            if i == 20_000 {
                full.skip_update();
                fast.skip_update();
                continue;
            }
            let a = full.update(z).unwrap();
            let b = fast.update(z).unwrap();
            assert!((a.1 - b.1).abs() < 1e-6, "step {i}: {} vs {}", a.1, b.1);
            if fast.is_frozen() && froze_at.last().is_none_or(|&(_, f)| !f) {
                froze_at.push((i, true));
            } else if !fast.is_frozen() && froze_at.last().is_some_and(|&(_, f)| f) {
                froze_at.push((i, false));
            }
        }
        // Froze, thawed at the skipped update, froze, thawed at the new dt, froze.
        let kinds: Vec<bool> = froze_at.iter().map(|&(_, f)| f).collect();
        assert_eq!(kinds, [true, false, true, false, true], "{froze_at:?}");
        assert!(!full.is_frozen());
        assert!(fast.is_frozen());
        let dx = (full.x() - fast.x()).abs().max();
        assert!(dx < 1e-6, "dx {dx}");
        let dp = (full.p() - fast.p()).abs().max() / full.p().abs().max();
        assert!(dp < 1e-4, "dp {dp}");
    }
}
