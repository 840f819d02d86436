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
//! `w_c ~ exp(L_f,c - max L_f)`. That part is common to both error models and lives in
//! [`crate::estimation::grid_bank`]; this module brings the paper's cells
//! (`LoopCells`) and their step. The identified parameters are the peak of `L_c`,
//! refined by a separable 3-point parabola in `(ln tau, ln sigma)`, and the 95 %
//! identified interval is the bounding box of the cells with
//! `2 (max L_c - L_c) <= chi2_2(0.95)`, padded by one cell. The interval corrections of
//! the paper are `d_tau = tau_hat - tau_m`, `d_sigma = sigma_hat - sigma_m`.
//!
//! Why a grid and not a gradient method: the likelihood surface has a long ridge
//! (`q = 2 sigma^2 / tau` is identified within an hour, `tau` and `sigma` separately
//! only over tens of hours), and a grid gives the interval directly and cannot diverge.

mod cells;
mod tracks;

use nalgebra::{Matrix4, Vector4};

use self::cells::{Cells, Simd, StepBlock};
use self::tracks::Tracks;
use crate::estimation::grid_bank::{CellSet, GridBank, MAX_COLUMNS};
use crate::estimation::kalman::{
    Innovation, KalmanError, StepKey, initial_covariance, propagate_state,
};
use crate::estimation::model::{DV, DW, Discrete, LoopModel, Scaling};
use crate::estimation::surface::GridConfig;
pub use crate::estimation::surface::Identification;

/// Number of discretisations kept (one per distinct dt seen recently).
const CACHE_SLOTS: usize = 8;

/// Observations beyond this magnitude (m/s) cannot be velocity errors of an INS.
pub(crate) const MAX_OBSERVATION: f64 = 1e4;

/// Configuration of a bank (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct BankConfig {
    /// Shared loop model (g, R, accelerometer).
    pub model: LoopModel,
    /// The grid, the nominal model and the identification settings.
    pub grid: GridConfig,
    /// Initial velocity error SD, m/s.
    pub initial_velocity_sigma: f64,
    /// Initial tilt SD, rad.
    pub initial_tilt_sigma: f64,
    /// Relative per-step change under which a cell freezes its gain.
    pub gain_freeze_tolerance: f64,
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
    /// The columns disagree on the gate: nothing was changed; [`GridBank::split`] the bank
    /// and step each column on its own.
    NeedsSplit,
}

#[derive(Debug, Clone)]
struct CacheSlot {
    dt_ns: i64,
    /// One per tau row, then the nominal tau.
    rows: Vec<Discrete>,
    /// Each cell's `Phi` and process noise, as the loops read them.
    step: Vec<StepBlock>,
    /// Forgetting factor exp(-dt / T_f).
    lambda: f64,
}

/// The paper's bank: the identification bank of one channel, or of several channels
/// that share it.
pub(crate) type Bank = GridBank<LoopCells>;

/// The cells of the paper's bank: one Schuler-loop filter (M1-M4) per grid cell, for
/// one channel or several channels that share them.
///
/// The covariance recursion of a cell does not depend on the data, only on the steps
/// and the observation noise. Channels observed at the same stamps with the same noise
/// (east and north from one aid) therefore share each cell's covariance track and keep
/// their own states and likelihoods: a bank with `columns` states per cell. When the
/// channels stop agreeing (different noise, a sample gated on one channel only), the
/// owner splits the bank into one bank per column and carries on; results are the
/// same either way, to the last bit.
///
/// # Layout
/// The per-sample work of a cell whose gain has frozen is a state step and two
/// likelihoods; the cells keep those quantities in arrays over the cells
/// ([`cells`](self::cells)), and a step runs one loop per discretisation row (the
/// cells of one `tau` share `Phi`), vectorised. Only the covariance tracks that are
/// not frozen for the step's key are visited one by one.
#[derive(Debug, Clone)]
pub(crate) struct LoopCells {
    cfg: BankConfig,
    columns: usize,
    /// Covariance tracks: grid cells row-major over (tau, sigma), then the nominal cell.
    tracks: Tracks,
    /// Number of cells.
    n: usize,
    /// Gains, states and likelihoods per cell, as arrays.
    cells: Cells,
    /// Discretisation row of each cell.
    row: Vec<u16>,
    /// `sigma_scaled^2` of each cell ((deg/h)^2): selects its Qd.
    ss: Vec<f64>,
    cache: Vec<CacheSlot>,
    steps: u64,
    simd: Simd,
}

impl LoopCells {
    /// Cells for `columns` channels (1 or [`MAX_COLUMNS`]; clamped) sharing
    /// covariance tracks, at the initial state.
    fn new(cfg: BankConfig, columns: usize) -> Self {
        let columns = columns.clamp(1, MAX_COLUMNS);
        let (nt, ns) = (cfg.grid.taus.len(), cfg.grid.sigmas.len());
        let n = nt * ns + 1;
        let mut p0s = Vec::with_capacity(n);
        let mut sigmas = Vec::with_capacity(n);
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
            .grid
            .taus
            .iter()
            .enumerate()
            .flat_map(|(i, _)| cfg.grid.sigmas.iter().map(move |&s| (i, s)))
            .chain(std::iter::once((nt, cfg.grid.nominal.sigma)));
        for (i, sigma) in cells {
            p0s.push(p0(sigma));
            sigmas.push(sigma * Scaling::D[DW]);
            row.push(i as u16);
        }
        Self {
            tracks: Tracks::new(&p0s, cfg.gain_freeze_tolerance),
            ss: sigmas.iter().map(|s| s * s).collect(),
            n,
            cfg,
            columns,
            cells: Cells::new(n, columns),
            row,
            cache: Vec::with_capacity(CACHE_SLOTS),
            steps: 0,
            simd: Simd::detect(),
        }
    }

    /// Column `c` alone, exactly the cells that column would have had on its own.
    fn column(&self, c: usize) -> Self {
        LoopCells {
            cfg: self.cfg.clone(),
            columns: 1,
            tracks: self.tracks.clone(),
            n: self.n,
            cells: self.cells.column(c),
            row: self.row.clone(),
            ss: self.ss.clone(),
            cache: self.cache.clone(),
            steps: self.steps,
            simd: self.simd,
        }
    }

    fn slot(&mut self, dt_ns: i64) -> usize {
        if let Some(i) = self.cache.iter().position(|s| s.dt_ns == dt_ns) {
            return i;
        }
        let dt = crate::estimation::units::ns_to_s(dt_ns);
        let model = self.cfg.model;
        let rows: Vec<Discrete> = self
            .cfg
            .grid
            .taus
            .iter()
            .chain(std::iter::once(&self.cfg.grid.nominal.tau))
            .map(|&tau| model.discretize(tau, dt))
            .collect();
        let mut step =
            cells::step_blocks(&rows.iter().map(|d| d.phi).collect::<Vec<_>>(), &self.row);
        tracks::fill_noise(&mut step, &rows, &self.row, &self.ss);
        let slot = CacheSlot {
            dt_ns,
            step,
            rows,
            lambda: (-dt / self.cfg.grid.forgetting_time).exp(),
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

    /// [`GridBank::step`], `best_f` the bank's selected cells.
    fn step(
        &mut self,
        best_f: &mut [usize; MAX_COLUMNS],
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
            let i = best_f[c];
            let row = self.row[i] as usize;
            let x = propagate_state(&slot.rows[row].phi, &self.cells.x(c, i));
            let s = if self.tracks.frozen_for(i, key) {
                self.cells.s(i)
            } else {
                self.tracks.peek_s(i, &slot.step, r)
            };
            selected[c] = Innovation {
                nu: z[c] - x[DV],
                s,
            };
            pass[c] = selected[c].normalised().abs() <= gate;
        }
        if pass[..cols].iter().any(|&p| p != pass[0]) {
            return Ok(BankStep::NeedsSplit);
        }
        let lambda = slot.lambda;
        if !pass[0] {
            self.tracks
                .skip(self.simd, &slot.step, key, self.cells.gains());
            // Forgetting is in time: it goes on without evidence (the same factor
            // for every cell keeps the selected cell), so a gated sample amounts
            // to a missing one.
            for c in 0..cols {
                self.cells.predict(self.simd, c, &slot.step, lambda);
            }
            return Ok(BankStep::Gated { selected });
        }
        // The covariance side: only the tracks not frozen for this key have work (a
        // frozen track's predict and update leave it as it is); their new gains go
        // into the cells' arrays.
        let mut failed: Vec<(usize, KalmanError)> = Vec::new();
        self.tracks.update(
            self.simd,
            &slot.step,
            key,
            r,
            self.cells.gains_mut(),
            &mut failed,
        );
        // The state side, every cell: a cell whose update failed is only predicted
        // and takes no evidence (its values from before are put back around the
        // loop: failures are not reachable with r > 0).
        let before: Vec<_> = failed
            .iter()
            .map(|&(i, _)| {
                let v: [_; MAX_COLUMNS] = std::array::from_fn(|c| {
                    (c < cols)
                        .then(|| (self.cells.x(c, i), self.cells.lc(c)[i], self.cells.lf(c)[i]))
                });
                v
            })
            .collect();
        for (c, &zc) in z[..cols].iter().enumerate() {
            self.cells.update(self.simd, c, &slot.step, zc, lambda);
        }
        for (&(i, _), v) in failed.iter().zip(&before) {
            let d = &slot.rows[self.row[i] as usize];
            for (c, v) in v.iter().enumerate() {
                if let Some((x, lc, lf)) = v {
                    self.cells.set_x(c, i, &propagate_state(&d.phi, x));
                    let [lcs, lfs] = self.cells.likelihoods_mut(c);
                    lcs[i] = *lc;
                    lfs[i] = *lf;
                }
            }
        }
        let skip: Vec<usize> = failed.iter().map(|f| f.0).collect();
        for (c, best) in best_f.iter_mut().enumerate().take(cols) {
            *best = self.cells.best_f(c, &skip);
        }
        self.steps += 1;
        match failed.last() {
            Some(&(_, e)) => Err(e),
            None => Ok(BankStep::Updated { selected }),
        }
    }

    fn mixture_of(&self, c: usize, w: &[(usize, f64)]) -> (Vector4<f64>, Matrix4<f64>) {
        let x: Vector4<f64> = w.iter().map(|&(i, wi)| self.cells.x(c, i) * wi).sum();
        // Upper triangle only, mirrored: exactly symmetric and half the work.
        let mut acc = [0.0; 10];
        for &(i, wi) in w {
            let dx = self.cells.x(c, i) - x;
            let pc = self.tracks.p_upper(i);
            for (u, &(a, b)) in tracks::UPPER.iter().enumerate() {
                acc[u] += wi * (pc[u] + dx[a] * dx[b]);
            }
        }
        let mut p = Matrix4::zeros();
        for (u, &(a, b)) in tracks::UPPER.iter().enumerate() {
            p[(a, b)] = acc[u];
            p[(b, a)] = acc[u];
        }
        (Scaling::state_to_si(&x), Scaling::cov_to_si(&p))
    }
}

impl CellSet for LoopCells {
    type Mixture = (Vector4<f64>, Matrix4<f64>);

    fn grid(&self) -> &GridConfig {
        &self.cfg.grid
    }

    fn columns(&self) -> usize {
        self.columns
    }

    fn lc(&self, c: usize) -> &[f64] {
        self.cells.lc(c)
    }

    fn lf(&self, c: usize) -> &[f64] {
        self.cells.lf(c)
    }

    fn likelihoods_mut(&mut self, c: usize) -> [&mut [f64]; 2] {
        self.cells.likelihoods_mut(c)
    }

    fn mixture(&self, c: usize, w: &[(usize, f64)]) -> Self::Mixture {
        self.mixture_of(c, w)
    }
}

impl GridBank<LoopCells> {
    #[cfg(test)]
    /// A one-channel bank at the initial state.
    pub(crate) fn new(cfg: BankConfig) -> Self {
        Self::with_columns(cfg, 1)
    }

    /// A bank for `columns` channels (1 or [`MAX_COLUMNS`]; clamped) sharing
    /// covariance tracks.
    pub(crate) fn with_columns(cfg: BankConfig, columns: usize) -> Self {
        GridBank::from_cells(LoopCells::new(cfg, columns))
    }

    /// One single-column bank per column, each exactly the bank that column would
    /// have had on its own.
    pub(crate) fn split(&self) -> Vec<Bank> {
        (0..self.cells.columns)
            .map(|c| GridBank {
                cells: self.cells.column(c),
                best_f: [self.best_f[c], 0],
                prior: [self.prior[c].clone(), None],
            })
            .collect()
    }

    /// Runs the loops compiled for `simd` (the tests try every variant).
    #[cfg(test)]
    fn set_simd(&mut self, simd: Simd) {
        self.cells.simd = simd;
    }

    /// The configuration.
    pub(crate) fn config(&self) -> &BankConfig {
        &self.cells.cfg
    }

    #[cfg(test)]
    /// Channels carried.
    pub(crate) fn columns(&self) -> usize {
        self.cells.columns
    }

    #[cfg(test)]
    /// Number of cells, the nominal one included.
    pub(crate) fn len(&self) -> usize {
        self.cells.n
    }

    #[cfg(test)]
    /// Number of aid samples processed.
    pub(crate) fn steps(&self) -> u64 {
        self.cells.steps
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
        let out = self.cells.step(&mut self.best_f, dt_ns, z, r, gate);
        if let Ok(BankStep::Gated { .. } | BankStep::Updated { .. }) = out {
            let dt = dt_ns as f64 * 1e-9;
            self.forget_priors((-dt / self.cells.cfg.grid.forgetting_time).exp());
        }
        out
    }
}

// The bank as it was before its cells became arrays, the bit-for-bit reference of the
// tests: kept with the tests, out of the production tree.
#[cfg(test)]
#[path = "../../tests/reference/paper_bank.rs"]
mod reference;
#[cfg(test)]
mod tests;
