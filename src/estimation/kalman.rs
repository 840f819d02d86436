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
//! All quantities here are in the internal units of [`crate::estimation::model::Scaling`]; `z` and
//! `r` are m/s and (m/s)^2 because `dV` is not scaled.
//!
//! Reference: R. G. Brown, P. Y. C. Hwang, "Introduction to Random Signals and Applied
//! Kalman Filtering", 4th ed., ch. 4 (Joseph form, eq. 4.2.18).

use nalgebra::{Matrix4, Vector4};

use crate::estimation::model::{DA, DELTA, DV, DW, Discrete, GyroModel, LoopModel, Scaling};
use crate::estimation::params::EstimatorParams;

/// ln(2 pi).
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Number of consecutive steps under the tolerance before a cell freezes its gain.
const FREEZE_AFTER: u32 = 20;

/// A Kalman step could not be taken; the cell's state is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KalmanError {
    /// The observation is NaN or infinite, or beyond what an INS velocity error can be
    /// (1e4 m/s, the bank's `MAX_OBSERVATION`).
    #[error("observation z = {z} m/s is not finite or out of range")]
    BadObservation {
        /// Observation, m/s.
        z: f64,
    },
    /// The observation noise variance is not a finite number > 0.
    #[error("observation variance r = {r} (m/s)^2 is not a finite number > 0")]
    BadVariance {
        /// Observation noise variance, (m/s)^2.
        r: f64,
    },
    /// The step goes back in time.
    #[error("step of {dt_ns} ns goes back in time")]
    NegativeStep {
        /// Step, ns.
        dt_ns: i64,
    },
    /// Fewer observations than the channels a bank carries.
    #[error("{got} observation(s) for {want} channel(s)")]
    TooFewObservations {
        /// Observations given.
        got: usize,
        /// Channels.
        want: usize,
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
pub(crate) struct StepKey {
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
    #[cfg(test)]
    /// Gaussian log-likelihood of the innovation, `-1/2 (ln 2 pi S + nu^2 / S)`.
    #[inline]
    pub(crate) fn log_likelihood(&self) -> f64 {
        -0.5 * (LN_2PI + self.s.ln() + self.nu * self.nu / self.s)
    }

    /// Normalised innovation `nu / sqrt(S)`.
    #[inline]
    pub(crate) fn normalised(&self) -> f64 {
        self.nu / self.s.sqrt()
    }
}

/// Where a track is in its predict/update cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// `p` is posterior (or initial).
    Posterior,
    /// `p` is prior; an update or a skip must follow.
    Prior,
}

/// The gain of one update: what a state needs from its covariance track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Gain {
    /// Kalman gain K (internal units per m/s).
    pub k: Vector4<f64>,
    /// Innovation variance S, (m/s)^2.
    pub s: f64,
    /// `1/2 ln(2 pi S)`.
    pub half_ln_2pi_s: f64,
}

impl Gain {
    /// Log-likelihood of innovation `nu` (m/s): `-1/2 (ln 2 pi S + nu^2 / S)`.
    #[inline]
    pub(crate) fn log_likelihood(&self, nu: f64) -> f64 {
        -(self.half_ln_2pi_s + 0.5 * nu * nu / self.s)
    }
}

/// The covariance side of a Kalman filter: M2 (covariance), M3 (gain) and the
/// covariance part of M4. It does not depend on the data, which is why it is kept
/// apart from the state: channels observed at the same stamps with the same noise
/// share one track, and a converged track freezes its gain.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Track {
    /// Current P (prior or posterior per `phase`); while frozen, the steady-state
    /// posterior.
    p: Matrix4<f64>,
    /// Steady-state prior, valid while frozen.
    p_prior: Matrix4<f64>,
    /// The gain in force: frozen, or of the last update.
    gain: Gain,
    /// The step the gain is frozen for.
    frozen: Option<StepKey>,
    phase: Phase,
    /// Observation variance of the step in progress, (m/s)^2.
    r: f64,
    /// Drift sigma of this track in deg/h (selects Qd from a [`Discrete`]).
    sigma_scaled: f64,
    last_key: Option<StepKey>,
    last_update_key: Option<StepKey>,
    calm_steps: u32,
    freeze_tolerance: f64,
}

impl Track {
    /// A track at covariance `p0` (internal units) for drift sigma `sigma_scaled`
    /// (deg/h). `freeze_tolerance` is the relative change of gain and innovation
    /// variance under which the gain freezes (0 never freezes).
    pub(crate) fn new(p0: Matrix4<f64>, sigma_scaled: f64, freeze_tolerance: f64) -> Self {
        Self {
            p: p0,
            p_prior: p0,
            gain: Gain {
                k: Vector4::zeros(),
                s: 0.0,
                half_ln_2pi_s: 0.0,
            },
            frozen: None,
            phase: Phase::Posterior,
            r: 0.0,
            sigma_scaled,
            last_key: None,
            last_update_key: None,
            calm_steps: 0,
            freeze_tolerance,
        }
    }

    /// Covariance of the current estimate (internal units).
    #[inline]
    pub(crate) fn p(&self) -> &Matrix4<f64> {
        match (self.frozen, self.phase) {
            (Some(_), Phase::Prior) => &self.p_prior,
            _ => &self.p,
        }
    }

    /// Whether the gain is frozen at its steady state.
    #[inline]
    #[cfg(test)]
    pub(crate) fn is_frozen(&self) -> bool {
        self.frozen.is_some()
    }

    /// M2: `P- = Phi P+ Phi^T + Qd` over step `d`; `key` names the step and the
    /// observation variance `r` ((m/s)^2) the update will use.
    #[inline]
    pub(crate) fn predict(&mut self, d: &Discrete, key: StepKey, r: f64) {
        self.r = r;
        self.phase = Phase::Prior;
        if self.frozen != Some(key) {
            self.predict_full(d, key);
        }
    }

    #[inline(never)]
    fn predict_full(&mut self, d: &Discrete, key: StepKey) {
        if self.frozen.take().is_some() {
            // Thaw: carry on from the steady-state posterior.
            self.calm_steps = 0;
        }
        self.p = propagate_covariance(&d.phi, &self.p, &d.qd(self.sigma_scaled));
        self.last_key = Some(key);
    }

    /// M3 and the covariance part of M4: the gain of this step, and `P+`.
    ///
    /// # Errors
    /// [`KalmanError::BadVariance`] for a non-finite or negative observation variance,
    /// [`KalmanError::NotPositiveDefinite`] when `S <= 0`; the track is then left at
    /// its prior, exactly as after [`Track::skip_update`].
    #[inline]
    pub(crate) fn update(&mut self) -> Result<Gain, KalmanError> {
        if self.frozen.is_some() {
            self.phase = Phase::Posterior;
            return Ok(self.gain);
        }
        self.update_full()
    }

    #[inline(never)]
    fn update_full(&mut self) -> Result<Gain, KalmanError> {
        let r = self.r;
        if !r.is_finite() || r < 0.0 {
            self.skip_update();
            return Err(KalmanError::BadVariance { r });
        }
        let s = self.p[(DV, DV)] + r;
        if !s.is_finite() || s <= 0.0 {
            self.skip_update();
            return Err(KalmanError::NotPositiveDefinite { s });
        }
        let k = self.p.column(DV).into_owned() * (1.0 / s);
        let p_prior = self.p;
        self.p = joseph_update(&p_prior, &k, s);
        self.phase = Phase::Posterior;
        let previous = self.gain;
        self.gain = Gain {
            k,
            s,
            half_ln_2pi_s: 0.5 * (LN_2PI + s.ln()),
        };
        self.track_convergence(&previous, p_prior);
        Ok(self.gain)
    }

    /// The observation is missing (gated out, invalid): the prior becomes the
    /// posterior. A frozen track thaws, because its covariance now differs from the
    /// steady state.
    pub(crate) fn skip_update(&mut self) {
        if self.phase != Phase::Prior {
            return;
        }
        if self.frozen.take().is_some() {
            self.p = self.p_prior;
        }
        self.calm_steps = 0;
        self.phase = Phase::Posterior;
    }

    fn track_convergence(&mut self, previous: &Gain, p_prior: Matrix4<f64>) {
        let Some(key) = self.last_key else { return };
        let g = &self.gain;
        let tol = self.freeze_tolerance;
        let calm_k = (g.k - previous.k).abs().max() <= tol * g.k.abs().max();
        let calm_s = (g.s - previous.s).abs() <= tol * g.s;
        let same_step = self.last_update_key == Some(key);
        self.last_update_key = Some(key);
        if same_step && calm_k && calm_s {
            self.calm_steps += 1;
        } else {
            self.calm_steps = 0;
        }
        if self.freeze_tolerance > 0.0 && self.calm_steps >= FREEZE_AFTER {
            self.p_prior = p_prior;
            self.frozen = Some(key);
        }
    }
}

/// One fixed-parameter Kalman filter (modules M1-M4), internal units: a state and its
/// covariance track.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    x: Vector4<f64>,
    track: Track,
}

impl Cell {
    /// A cell at state `x0` with covariance `p0` (internal units) and drift sigma
    /// `sigma_scaled` (deg/h); see [`Track::new`] for `freeze_tolerance`.
    pub(crate) fn new(
        x0: Vector4<f64>,
        p0: Matrix4<f64>,
        sigma_scaled: f64,
        freeze_tolerance: f64,
    ) -> Self {
        Self {
            x: x0,
            track: Track::new(p0, sigma_scaled, freeze_tolerance),
        }
    }

    /// State estimate (internal units).
    #[inline]
    pub(crate) fn x(&self) -> &Vector4<f64> {
        &self.x
    }

    /// Covariance of the current estimate (internal units).
    #[inline]
    pub(crate) fn p(&self) -> &Matrix4<f64> {
        self.track.p()
    }

    #[cfg(test)]
    /// Whether the cell runs on a frozen steady-state gain.
    pub(crate) fn is_frozen(&self) -> bool {
        self.track.is_frozen()
    }

    /// M1-M2: propagate state and covariance over one step `d`; `key` names the step
    /// and the observation variance `r` ((m/s)^2) the update will use.
    pub(crate) fn predict(&mut self, d: &Discrete, key: StepKey, r: f64) {
        self.x = propagate_state(&d.phi, &self.x);
        self.track.predict(d, key, r);
    }

    /// M3-M4: gain and update with observation `z` (m/s); returns the innovation and
    /// the step's log-likelihood.
    ///
    /// # Errors
    /// [`KalmanError::BadObservation`] for a non-finite `z`,
    /// [`KalmanError::BadVariance`] for a bad observation variance, and
    /// [`KalmanError::NotPositiveDefinite`] when `S <= 0`; the cell is then left at its
    /// prior, exactly as after [`Cell::skip_update`].
    pub(crate) fn update(&mut self, z: f64) -> Result<(Innovation, f64), KalmanError> {
        if !z.is_finite() {
            self.track.skip_update();
            return Err(KalmanError::BadObservation { z });
        }
        let gain = self.track.update()?;
        let nu = z - self.x[DV];
        self.x += gain.k * nu;
        Ok((Innovation { nu, s: gain.s }, gain.log_likelihood(nu)))
    }

    #[cfg(test)]
    /// The observation is missing: the prior becomes the posterior.
    pub(crate) fn skip_update(&mut self) {
        self.track.skip_update();
    }
}

/// M1: `x- = Phi x+`. Rows DA and DW of Phi are diagonal (the sensor errors are
/// Gauss-Markov, eqs. 6-7), which [`crate::estimation::model::LoopModel::discretize`] guarantees.
#[inline]
pub(crate) fn propagate_state(phi: &Matrix4<f64>, x: &Vector4<f64>) -> Vector4<f64> {
    let row = |i: usize| {
        phi[(i, 0)] * x[0] + phi[(i, 1)] * x[1] + phi[(i, 2)] * x[2] + phi[(i, 3)] * x[3]
    };
    Vector4::new(row(0), row(1), phi[(2, 2)] * x[2], phi[(3, 3)] * x[3])
}

/// Initial covariance of a cell (internal units):
/// `P0 = diag(sV0^2, sdelta0^2, sigma_a^2, sigma_w^2)`, the sensor errors from their
/// steady-state distribution.
pub fn initial_covariance(
    model: &LoopModel,
    initial_velocity_sigma: f64,
    initial_tilt_sigma: f64,
    gyro_sigma: f64,
) -> Matrix4<f64> {
    let d = Scaling::D;
    Matrix4::from_diagonal(&Vector4::new(
        (initial_velocity_sigma * d[DV]).powi(2),
        (initial_tilt_sigma * d[DELTA]).powi(2),
        (model.accel_sigma * d[DA]).powi(2),
        (gyro_sigma * d[DW]).powi(2),
    ))
}

/// The paper's M1-M4 alone: one filter with a fixed gyro model, discretisation cached
/// for the last step length. This is the "traditional" filter of the paper's Figs. 3-4
/// when given the nominal model, and the clairvoyant bound when given the truth.
#[derive(Debug, Clone)]
pub(crate) struct FixedFilter {
    model: LoopModel,
    gyro: GyroModel,
    cell: Cell,
    disc: Option<(i64, Discrete)>,
    last_ns: Option<i64>,
}

impl FixedFilter {
    /// A filter at the initial state.
    pub(crate) fn new(
        model: LoopModel,
        gyro: GyroModel,
        initial_velocity_sigma: f64,
        initial_tilt_sigma: f64,
        freeze_tolerance: f64,
    ) -> Self {
        let p0 = initial_covariance(
            &model,
            initial_velocity_sigma,
            initial_tilt_sigma,
            gyro.sigma,
        );
        Self {
            cell: Cell::new(
                Vector4::zeros(),
                p0,
                gyro.sigma * Scaling::D[DW],
                freeze_tolerance,
            ),
            model,
            gyro,
            disc: None,
            last_ns: None,
        }
    }

    /// A reference filter for comparisons (the paper's plain filter on the nominal
    /// model, the clairvoyant filter on the truth): the estimator's loop model and
    /// initial uncertainty from `p`, drift model `gyro`, and exact (its gain never
    /// freezes: one cell, so it costs nothing).
    pub(crate) fn reference(p: &EstimatorParams, gyro: GyroModel) -> Self {
        Self::new(
            p.loop_model(),
            gyro,
            p.initial_velocity_sigma,
            p.initial_tilt_sigma,
            0.0,
        )
    }

    /// The gyro model.
    pub(crate) fn gyro(&self) -> GyroModel {
        self.gyro
    }

    /// One observation `z` (m/s) with variance `r` ((m/s)^2) at `stamp_ns`.
    ///
    /// # Errors
    /// As [`Cell::update`]; also [`KalmanError::NegativeStep`] for a stamp before the
    /// previous one. The filter is left at its prior (or unchanged) then.
    pub(crate) fn step(
        &mut self,
        stamp_ns: i64,
        z: f64,
        r: f64,
    ) -> Result<Innovation, KalmanError> {
        let dt_ns = self.last_ns.map_or(0, |l| stamp_ns.saturating_sub(l));
        if dt_ns < 0 {
            return Err(KalmanError::NegativeStep { dt_ns });
        }
        if !z.is_finite() {
            return Err(KalmanError::BadObservation { z });
        }
        if !r.is_finite() || r <= 0.0 {
            return Err(KalmanError::BadVariance { r });
        }
        let d = match self.disc {
            Some((k, d)) if k == dt_ns => d,
            _ => {
                let d = self
                    .model
                    .discretize(self.gyro.tau, crate::estimation::units::ns_to_s(dt_ns));
                self.disc = Some((dt_ns, d));
                d
            }
        };
        self.last_ns = Some(stamp_ns);
        self.cell.predict(
            &d,
            StepKey {
                dt_ns,
                r_bits: r.to_bits(),
            },
            r,
        );
        self.cell.update(z).map(|(inn, _)| inn)
    }

    /// State and covariance, SI.
    pub(crate) fn estimate(&self) -> (Vector4<f64>, Matrix4<f64>) {
        (
            Scaling::state_to_si(self.cell.x()),
            Scaling::cov_to_si(self.cell.p()),
        )
    }
}
/// M2: `P- = Phi P+ Phi^T + Qd`, computed on the upper triangle and mirrored, so the
/// result is exactly symmetric; the diagonal rows DA, DW of Phi are exploited.
#[inline]
fn propagate_covariance(phi: &Matrix4<f64>, p: &Matrix4<f64>, q: &Matrix4<f64>) -> Matrix4<f64> {
    // M = Phi P.
    let mut m = [[0.0; 4]; 4];
    for (j, col) in p.column_iter().enumerate() {
        for i in 0..2 {
            m[i][j] = phi[(i, 0)] * col[0]
                + phi[(i, 1)] * col[1]
                + phi[(i, 2)] * col[2]
                + phi[(i, 3)] * col[3];
        }
        m[2][j] = phi[(2, 2)] * col[2];
        m[3][j] = phi[(3, 3)] * col[3];
    }
    // P- = M Phi^T + Q.
    let mut out = Matrix4::zeros();
    for i in 0..4 {
        for j in i..4 {
            let v = match j {
                0 | 1 => {
                    m[i][0] * phi[(j, 0)]
                        + m[i][1] * phi[(j, 1)]
                        + m[i][2] * phi[(j, 2)]
                        + m[i][3] * phi[(j, 3)]
                }
                _ => m[i][j] * phi[(j, j)],
            } + q[(i, j)];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// M4: the Joseph form `(I - K H) P (I - K H)^T + K r K^T` expanded for `H = e_0`:
/// `P+ = P - K p^T - p K^T + S K K^T` with `p = P e_0`. Each term keeps its sign
/// structure in floating point (unlike the short form `P - p p^T / S`), and computing
/// the upper triangle and mirroring makes it exactly symmetric.
#[inline]
fn joseph_update(p: &Matrix4<f64>, k: &Vector4<f64>, s: f64) -> Matrix4<f64> {
    let col = p.column(DV);
    let mut out = Matrix4::zeros();
    for i in 0..4 {
        for j in i..4 {
            let v = p[(i, j)] - k[i] * col[j] - col[i] * k[j] + s * k[i] * k[j];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

#[cfg(test)]
mod tests;
