//! The paper's modules M5-M6: on-line interval identification of the gyro-drift model
//! `(tau_w, sigma_w)` by a bank of fixed-parameter Kalman cells.
//!
//! The paper adds correction matrices `dA(tau)`, `dG(tau, sigma)` to the a-priori model
//! (eq. 11) and identifies them from the observations. Here the interval box
//! `[tau_min, tau_max] x [sigma_min, sigma_max]` is covered by a log-spaced grid of
//! cells, each an ordinary M1-M4 filter ([`crate::estimation::kalman::Cell`]) with its own fixed
//! model, plus one cell with the nominal model. Per aid sample every cell yields the
//! innovation log-likelihood `l = -1/2 (ln 2 pi S + nu^2 / S)`, accumulated as
//!
//! - `L_c += l` (cumulative: identification, GLR against the nominal cell), and
//! - `L_f = lambda L_f + l`, `lambda = exp(-dt / T_f)` (forgetting: mixture weights
//!   that follow a drift model that changes in flight).
//!
//! The output state is the mixture `x = sum w x_c`, `P = sum w (P_c + dx dx^T)` with
//! `w_c ~ exp(L_f,c - max L_f)`. The identified parameters are the peak of `L_c`,
//! refined by a separable 3-point parabola in `(ln tau, ln sigma)`, and the 95 %
//! identified interval is the bounding box of the cells with
//! `2 (max L_c - L_c) <= chi2_2(0.95)`, padded by one cell. The interval corrections of
//! the paper are `d_tau = tau_hat - tau_m`, `d_sigma = sigma_hat - sigma_m`.
//!
//! Why a grid and not a gradient method: the likelihood surface has a long ridge
//! (`q = 2 sigma^2 / tau` is identified within an hour, `tau` and `sigma` separately
//! only over tens of hours), and a grid gives the interval directly and cannot diverge.

use nalgebra::{Matrix4, Vector4};

use crate::estimation::kalman::{
    Innovation, KalmanError, StepKey, Track, initial_covariance, propagate_state,
};
use crate::estimation::model::{DV, DW, Discrete, GyroModel, LoopModel, Scaling};
pub use crate::estimation::surface::Identification;
use crate::estimation::surface::{EdgeTest, Grid};

/// Number of discretisations kept (one per distinct dt seen recently).
const CACHE_SLOTS: usize = 8;

/// Observations beyond this magnitude (m/s) cannot be velocity errors of an INS.
pub(crate) const MAX_OBSERVATION: f64 = 1e4;

/// Configuration of a bank (SI).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct BankConfig {
    /// Shared loop model (g, R, accelerometer).
    pub model: LoopModel,
    /// The a-priori gyro model (the nominal cell).
    pub nominal: GyroModel,
    /// Grid of correlation times, s, increasing.
    pub taus: Vec<f64>,
    /// Grid of drift standard deviations, rad/s, increasing.
    pub sigmas: Vec<f64>,
    /// Initial velocity error SD, m/s.
    pub initial_velocity_sigma: f64,
    /// Initial tilt SD, rad.
    pub initial_tilt_sigma: f64,
    /// Forgetting time constant T_f, s.
    pub forgetting_time: f64,
    /// Interval threshold on `2 (max L_c - L_c)`.
    pub interval_chi2: f64,
    /// Relative per-step change under which a cell freezes its gain.
    pub gain_freeze_tolerance: f64,
    /// Mixture weights below this are dropped.
    pub weight_floor: f64,
}

/// `n` log-spaced values from `lo` to `hi` inclusive.
pub fn log_grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let (a, b) = (lo.ln(), hi.ln());
    (0..n)
        .map(|i| match i {
            0 => lo,
            i if i + 1 == n => hi,
            i => (a + (b - a) * i as f64 / (n - 1) as f64).exp(),
        })
        .collect()
}

/// Most channels one bank carries on one set of covariance tracks.
pub(crate) const MAX_COLUMNS: usize = 2;

/// The outcome of one aid sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum BankStep {
    /// Every cell updated. `selected[c]` is the innovation of column c's selected cell
    /// (largest forgetting likelihood before the step).
    Updated {
        /// Per column.
        selected: [Innovation; MAX_COLUMNS],
    },
    /// The selected cells' normalised innovations exceeded the gate: every cell was
    /// predicted and none updated.
    Gated {
        /// Per column.
        selected: [Innovation; MAX_COLUMNS],
    },
    /// The columns disagree on the gate: nothing was changed; [`Bank::split`] the bank
    /// and step each column on its own.
    NeedsSplit,
}

#[derive(Debug, Clone)]
struct CacheSlot {
    dt_ns: i64,
    /// One per tau row, then the nominal tau.
    rows: Vec<Discrete>,
    /// Forgetting factor exp(-dt / T_f).
    lambda: f64,
}

/// The identification bank of one channel, or of several channels that share it.
///
/// The covariance recursion of a cell does not depend on the data, only on the steps
/// and the observation noise. Channels observed at the same stamps with the same noise
/// (east and north from one aid) therefore share each cell's covariance track and keep
/// their own states and likelihoods: a bank with `columns` states per cell. When the
/// channels stop agreeing (different noise, a sample gated on one channel only), the
/// owner splits the bank into one bank per column and carries on; results are the
/// same either way, to the last bit.
#[derive(Debug, Clone)]
pub(crate) struct Bank {
    cfg: BankConfig,
    columns: usize,
    /// Covariance tracks: grid cells row-major over (tau, sigma), then the nominal cell.
    tracks: Vec<Track>,
    /// State of each cell, per column (internal units).
    x: Vec<[Vector4<f64>; MAX_COLUMNS]>,
    /// Discretisation row of each cell.
    row: Vec<u16>,
    /// Cumulative log-likelihood L_c per cell, per column.
    lc: Vec<[f64; MAX_COLUMNS]>,
    /// Forgetting log-likelihood L_f per cell, per column.
    lf: Vec<[f64; MAX_COLUMNS]>,
    /// Per column, the cell with the largest L_f.
    best_f: [usize; MAX_COLUMNS],
    cache: Vec<CacheSlot>,
    steps: u64,
}

impl Bank {
    #[cfg(test)]
    /// A one-channel bank at the initial state.
    pub(crate) fn new(cfg: BankConfig) -> Self {
        Self::with_columns(cfg, 1)
    }

    /// A bank for `columns` channels (1 or [`MAX_COLUMNS`]; clamped) sharing
    /// covariance tracks.
    pub(crate) fn with_columns(cfg: BankConfig, columns: usize) -> Self {
        let columns = columns.clamp(1, MAX_COLUMNS);
        let n = cfg.taus.len() * cfg.sigmas.len() + 1;
        let mut tracks = Vec::with_capacity(n);
        let mut row = Vec::with_capacity(n);
        let p0 = |sigma: f64| {
            initial_covariance(
                &cfg.model,
                cfg.initial_velocity_sigma,
                cfg.initial_tilt_sigma,
                sigma,
            )
        };
        let cells = cfg
            .taus
            .iter()
            .enumerate()
            .flat_map(|(i, _)| cfg.sigmas.iter().map(move |&s| (i, s)))
            .chain(std::iter::once((cfg.taus.len(), cfg.nominal.sigma)));
        for (i, sigma) in cells {
            tracks.push(Track::new(
                p0(sigma),
                sigma * Scaling::D[DW],
                cfg.gain_freeze_tolerance,
            ));
            row.push(i as u16);
        }
        Self {
            cfg,
            columns,
            tracks,
            x: vec![[Vector4::zeros(); MAX_COLUMNS]; n],
            row,
            lc: vec![[0.0; MAX_COLUMNS]; n],
            lf: vec![[0.0; MAX_COLUMNS]; n],
            best_f: [n - 1; MAX_COLUMNS],
            cache: Vec::with_capacity(CACHE_SLOTS),
            steps: 0,
        }
    }

    /// One single-column bank per column, each exactly the bank that column would
    /// have had on its own.
    pub(crate) fn split(&self) -> Vec<Bank> {
        (0..self.columns)
            .map(|c| Bank {
                cfg: self.cfg.clone(),
                columns: 1,
                tracks: self.tracks.clone(),
                x: self.x.iter().map(|x| [x[c], Vector4::zeros()]).collect(),
                row: self.row.clone(),
                lc: self.lc.iter().map(|l| [l[c], 0.0]).collect(),
                lf: self.lf.iter().map(|l| [l[c], 0.0]).collect(),
                best_f: [self.best_f[c], 0],
                cache: self.cache.clone(),
                steps: self.steps,
            })
            .collect()
    }

    /// The configuration.
    pub(crate) fn config(&self) -> &BankConfig {
        &self.cfg
    }

    #[cfg(test)]
    /// Channels carried.
    pub(crate) fn columns(&self) -> usize {
        self.columns
    }

    #[cfg(test)]
    /// Number of cells, the nominal one included.
    pub(crate) fn len(&self) -> usize {
        self.tracks.len()
    }

    /// Index of the nominal cell.
    pub(crate) fn nominal_index(&self) -> usize {
        self.tracks.len() - 1
    }

    #[cfg(test)]
    /// Number of aid samples processed.
    pub(crate) fn steps(&self) -> u64 {
        self.steps
    }

    fn slot(&mut self, dt_ns: i64) -> usize {
        if let Some(i) = self.cache.iter().position(|s| s.dt_ns == dt_ns) {
            return i;
        }
        let dt = crate::estimation::units::ns_to_s(dt_ns);
        let model = self.cfg.model;
        let rows = self
            .cfg
            .taus
            .iter()
            .chain(std::iter::once(&self.cfg.nominal.tau))
            .map(|&tau| model.discretize(tau, dt))
            .collect();
        let slot = CacheSlot {
            dt_ns,
            rows,
            lambda: (-dt / self.cfg.forgetting_time).exp(),
        };
        if self.cache.len() < CACHE_SLOTS {
            self.cache.push(slot);
            self.cache.len() - 1
        } else {
            // Replace the slot used longest ago: slots are kept most-recent-first.
            self.cache.pop();
            self.cache.insert(0, slot);
            0
        }
    }

    /// One aid sample: predict every cell over `dt_ns`, gate each column on its
    /// selected cell, update every cell with `z[c]` (m/s) and the common noise
    /// variance `r` ((m/s)^2), accumulate the likelihoods.
    ///
    /// # Errors
    /// [`KalmanError::TooFewObservations`], [`KalmanError::BadObservation`] (non-finite
    /// or absurd `z`), [`KalmanError::BadVariance`], [`KalmanError::NegativeStep`];
    /// nothing is changed then.
    /// [`KalmanError::NotPositiveDefinite`] if a cell's innovation variance is not
    /// positive (not reachable with `r > 0`: `S >= r`).
    pub(crate) fn step(
        &mut self,
        dt_ns: i64,
        z: &[f64],
        r: f64,
        gate: f64,
    ) -> Result<BankStep, KalmanError> {
        let cols = self.columns;
        if z.len() < cols {
            return Err(KalmanError::TooFewObservations {
                got: z.len(),
                want: cols,
            });
        }
        if let Some(&bad) = z[..cols]
            .iter()
            .find(|v| !v.is_finite() || v.abs() > MAX_OBSERVATION)
        {
            return Err(KalmanError::BadObservation { z: bad });
        }
        if !r.is_finite() || r <= 0.0 {
            return Err(KalmanError::BadVariance { r });
        }
        if dt_ns < 0 {
            return Err(KalmanError::NegativeStep { dt_ns });
        }
        let slot_i = self.slot(dt_ns);
        let key = StepKey {
            dt_ns,
            r_bits: r.to_bits(),
        };
        let slot = &self.cache[slot_i];
        // Gate: each column on its selected cell, before anything changes.
        let mut selected = [Innovation { nu: 0.0, s: 1.0 }; MAX_COLUMNS];
        let mut pass = [true; MAX_COLUMNS];
        for c in 0..cols {
            let i = self.best_f[c];
            let d = &slot.rows[self.row[i] as usize];
            let x = propagate_state(&d.phi, &self.x[i][c]);
            selected[c] = Innovation {
                nu: z[c] - x[DV],
                s: self.tracks[i].peek_s(d, key, r),
            };
            pass[c] = selected[c].normalised().abs() <= gate;
        }
        if pass[..cols].iter().any(|&p| p != pass[0]) {
            return Ok(BankStep::NeedsSplit);
        }
        let lambda = slot.lambda;
        if !pass[0] {
            for (i, track) in self.tracks.iter_mut().enumerate() {
                let d = &slot.rows[self.row[i] as usize];
                track.predict(d, key, r);
                track.skip_update();
                for x in &mut self.x[i][..cols] {
                    *x = propagate_state(&d.phi, x);
                }
                // Forgetting is in time: it goes on without evidence (the same factor
                // for every cell keeps the selected cell), so a gated sample amounts
                // to a missing one.
                for f in &mut self.lf[i][..cols] {
                    *f *= lambda;
                }
            }
            return Ok(BankStep::Gated { selected });
        }
        let mut best = [(0usize, f64::NEG_INFINITY); MAX_COLUMNS];
        let mut failure = None;
        for (i, track) in self.tracks.iter_mut().enumerate() {
            let d = &slot.rows[self.row[i] as usize];
            track.predict(d, key, r);
            let gain = match track.update() {
                Ok(g) => g,
                Err(e) => {
                    failure = Some(e);
                    for x in &mut self.x[i][..cols] {
                        *x = propagate_state(&d.phi, x);
                    }
                    continue;
                }
            };
            let (xs, lc, lf) = (&mut self.x[i], &mut self.lc[i], &mut self.lf[i]);
            for c in 0..cols {
                let x = propagate_state(&d.phi, &xs[c]);
                let nu = z[c] - x[DV];
                xs[c] = x + gain.k * nu;
                let l = gain.log_likelihood(nu);
                lc[c] += l;
                let f = lambda * lf[c] + l;
                lf[c] = f;
                if f > best[c].1 {
                    best[c] = (i, f);
                }
            }
        }
        for (b, &(i, _)) in self.best_f.iter_mut().zip(&best[..cols]) {
            *b = i;
        }
        self.steps += 1;
        match failure {
            Some(e) => Err(e),
            None => Ok(BankStep::Updated { selected }),
        }
    }

    /// Mixture weights of column `c`: `w_c ~ exp(L_f,c - max L_f)`, small ones
    /// dropped. Returns `(index, weight)` pairs summing to 1.
    pub(crate) fn weights(&self, c: usize) -> Vec<(usize, f64)> {
        let max = self.lf[self.best_f[c]][c];
        let floor = self.cfg.weight_floor.ln();
        let mut w: Vec<(usize, f64)> = self
            .lf
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let d = l[c] - max;
                (d >= floor).then(|| (i, d.exp()))
            })
            .collect();
        let sum: f64 = w.iter().map(|p| p.1).sum();
        w.iter_mut().for_each(|p| p.1 /= sum);
        w
    }

    /// Mixture state and covariance of column `c`, SI:
    /// `x = sum w x_c`, `P = sum w (P_c + (x_c - x)(x_c - x)^T)`.
    pub(crate) fn mixture(&self, c: usize) -> (Vector4<f64>, Matrix4<f64>) {
        let w = self.weights(c);
        let x: Vector4<f64> = w.iter().map(|&(i, wi)| self.x[i][c] * wi).sum();
        // Upper triangle only, mirrored: exactly symmetric and half the work.
        let mut p = Matrix4::zeros();
        for &(i, wi) in &w {
            let dx = self.x[i][c] - x;
            let pc = self.tracks[i].p();
            for a in 0..4 {
                for b in a..4 {
                    p[(a, b)] += wi * (pc[(a, b)] + dx[a] * dx[b]);
                }
            }
        }
        for a in 0..4 {
            for b in 0..a {
                p[(a, b)] = p[(b, a)];
            }
        }
        (Scaling::state_to_si(&x), Scaling::cov_to_si(&p))
    }

    /// The GLR statistic of the nominal model for column `c`:
    /// `2 (max L_c - L_nominal)`.
    pub(crate) fn glr(&self, c: usize) -> f64 {
        let max = self
            .lc
            .iter()
            .map(|l| l[c])
            .fold(f64::NEG_INFINITY, f64::max);
        2.0 * (max - self.lc[self.nominal_index()][c])
    }

    /// The windowed GLR statistic of column `c`: the same on the forgetting
    /// log-likelihoods, `2 (max L_f - L_f,nominal)`; it forgets with the mixture's
    /// time constant, so it follows a drift model that changes in flight.
    pub(crate) fn glr_windowed(&self, c: usize) -> f64 {
        2.0 * (self.lf[self.best_f[c]][c] - self.lf[self.nominal_index()][c])
    }

    /// Subtracts the maxima from `L_c` and `L_f`, which leaves every difference (and so
    /// every output) unchanged and keeps the sums in range over long flights.
    pub(crate) fn renormalise(&mut self) {
        for l in [&mut self.lc, &mut self.lf] {
            for c in 0..self.columns {
                let max = l.iter().map(|v| v[c]).fold(f64::NEG_INFINITY, f64::max);
                if max.is_finite() {
                    l.iter_mut().for_each(|v| v[c] -= max);
                }
            }
        }
    }

    /// The box's grid ([`crate::estimation::surface`]).
    fn grid(&self) -> Grid<'_> {
        Grid {
            taus: &self.cfg.taus,
            sigmas: &self.cfg.sigmas,
            nominal: self.cfg.nominal,
            interval_chi2: self.cfg.interval_chi2,
        }
    }

    /// M6: the identified model of column `c` and its interval, from the cumulative
    /// log-likelihoods.
    pub(crate) fn identify(&self, c: usize) -> Identification {
        let ns = self.cfg.sigmas.len();
        self.grid().identify(|i, j| self.lc[i * ns + j][c])
    }

    /// The edge test of column `c` on the windowed (forgetting) log-likelihoods, `id`
    /// its current identification.
    pub(crate) fn edge_test(&self, c: usize, id: &Identification) -> EdgeTest {
        let ns = self.cfg.sigmas.len();
        self.grid().edge_test(|i, j| self.lf[i * ns + j][c], id)
    }
}

#[cfg(test)]
mod tests;
