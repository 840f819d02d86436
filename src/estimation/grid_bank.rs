//! Modules M5-M6 for every error model: one bank of fixed-parameter Kalman cells over
//! the `(tau_w, sigma_w)` grid, its likelihoods, mixture, GLRs, identification and
//! edge test.
//!
//! What a bank does with its cells' evidence does not depend on the error model: per
//! aid sample every cell yields the innovation log-likelihood
//! `l = -1/2 (ln det 2 pi S + nu^T S^-1 nu)`, accumulated as
//!
//! - `L_c += l` (cumulative: the identification, M6, and the GLR of the nominal cell),
//! - `L_f = lambda L_f + l`, `lambda = exp(-dt / T_f)` (forgetting: the mixture
//!   weights `w_c ~ exp(L_f,c - max L_f)`, the windowed GLR and the edge test, which
//!   follow a drift model that changes in flight).
//!
//! [`GridBank`] owns that part once. What differs between the models is the cells:
//! their state and its size, the discretisation over a step, the observation, and how
//! a mixture of them is formed; a model brings those as a [`CellSet`] and its own
//! `step` (the paper's cells share covariance tracks between the two channels and
//! freeze their gains; the coupled model's covariances depend on the flight, so its
//! step takes the flight's kinematics). See [`crate::estimation::bank`] (the paper's
//! Schuler loop) and [`crate::estimation::coupled::bank`] (the coupled 13-state model).
//!
//! Cells are numbered row-major over `(tau, sigma)` of the grid, then the nominal cell
//! (the a-priori model) last.

use crate::estimation::surface::{EdgeTest, GridConfig, Identification};

/// Most channels one bank carries on one set of cells (the paper's east and north).
pub(crate) const MAX_COLUMNS: usize = 2;

/// A model's cells, as the bank sees them: their likelihoods and their mixture.
pub trait CellSet {
    /// What a mixture of cells is: the model's state and covariance, SI.
    type Mixture;

    /// The grid the cells cover, the nominal model and the identification settings.
    fn grid(&self) -> &GridConfig;

    /// Channels (columns) carried: 1 or 2 (the paper's east and north).
    fn columns(&self) -> usize;

    /// Cumulative log-likelihoods `L_c` of column `c`, one per cell, the nominal last.
    fn lc(&self, c: usize) -> &[f64];

    /// Forgetting log-likelihoods `L_f` of column `c`, one per cell.
    fn lf(&self, c: usize) -> &[f64];

    /// `L_c` and `L_f` of column `c`, to change.
    fn likelihoods_mut(&mut self, c: usize) -> [&mut [f64]; 2];

    /// The mixture of column `c` with weights `w`: `(cell, weight)` pairs summing to 1,
    /// `x = sum w x_c`, `P = sum w (P_c + (x_c - x)(x_c - x)^T)`.
    fn mixture(&self, c: usize, w: &[(usize, f64)]) -> Self::Mixture;
}

/// The bank of one error model's cells `C`: the selection, the mixture, the GLRs, the
/// identification (M6) and the edge test, on the cells' likelihoods.
#[derive(Debug, Clone)]
pub struct GridBank<C> {
    /// The model's cells.
    pub(crate) cells: C,
    /// Per column, the selected cell: the largest `L_f` (the gate's and the
    /// linearisation's reference).
    pub(crate) best_f: [usize; MAX_COLUMNS],
}

impl<C: CellSet> GridBank<C> {
    /// A bank of `cells` at the start: the nominal cell selected.
    pub(crate) fn from_cells(cells: C) -> Self {
        let nominal = cells.lc(0).len().saturating_sub(1);
        Self {
            cells,
            best_f: [nominal; MAX_COLUMNS],
        }
    }

    /// Index of the nominal cell.
    pub fn nominal_index(&self) -> usize {
        self.cells.lc(0).len().saturating_sub(1)
    }

    /// The selected cell of column `c` (largest `L_f`).
    pub fn selected(&self, c: usize) -> usize {
        self.best_f[c]
    }

    /// Mixture weights of column `c`: `w_c ~ exp(L_f,c - max L_f)`, those below the
    /// grid's `weight_floor` dropped; `(cell, weight)` pairs summing to 1.
    pub fn weights(&self, c: usize) -> Vec<(usize, f64)> {
        let mut w = Vec::new();
        self.weights_into(c, &mut w);
        w
    }

    fn weights_into(&self, c: usize, w: &mut Vec<(usize, f64)>) {
        let lf = self.cells.lf(c);
        let max = lf[self.best_f[c]];
        let floor = self.cells.grid().weight_floor.ln();
        w.clear();
        w.extend(lf.iter().enumerate().filter_map(|(i, l)| {
            let d = l - max;
            (d >= floor).then(|| (i, d.exp()))
        }));
        let sum: f64 = w.iter().map(|p| p.1).sum();
        w.iter_mut().for_each(|p| p.1 /= sum);
    }

    /// The mixture estimate of column `c` ([`CellSet::mixture`] with [`Self::weights`]).
    pub fn mixture(&self, c: usize) -> C::Mixture {
        thread_local! {
            // The weights of one call, kept between calls (one or two per aid
            // update) so that a call does not allocate.
            static WEIGHTS: std::cell::RefCell<Vec<(usize, f64)>> =
                const { std::cell::RefCell::new(Vec::new()) };
        }
        WEIGHTS.with_borrow_mut(|w| {
            self.weights_into(c, w);
            self.cells.mixture(c, w)
        })
    }

    /// The GLR statistic of the nominal model for column `c`:
    /// `2 (max L_c - L_c,nominal)`.
    pub fn glr(&self, c: usize) -> f64 {
        let lc = self.cells.lc(c);
        let max = lc.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        2.0 * (max - lc[self.nominal_index()])
    }

    /// The windowed GLR statistic of column `c`: the same on the forgetting
    /// log-likelihoods, `2 (max L_f - L_f,nominal)`; it forgets with the mixture's
    /// time constant, so it follows a drift model that changes in flight.
    pub fn glr_windowed(&self, c: usize) -> f64 {
        let lf = self.cells.lf(c);
        2.0 * (lf[self.best_f[c]] - lf[self.nominal_index()])
    }

    /// Subtracts the maxima from `L_c` and `L_f`, which leaves every difference (and so
    /// every output) unchanged and keeps the sums in range over long flights.
    pub fn renormalise(&mut self) {
        for c in 0..self.cells.columns() {
            for l in self.cells.likelihoods_mut(c) {
                let max = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                if max.is_finite() {
                    l.iter_mut().for_each(|v| *v -= max);
                }
            }
        }
    }

    /// M6: the identified model of column `c` and its interval, from `L_c`.
    pub fn identify(&self, c: usize) -> Identification {
        self.identify_on(c, None)
    }

    /// M6 on `L_c` of column `c` plus a prior surface over the grid cells (row-major
    /// over (tau, sigma); cells it does not cover add nothing).
    pub fn identify_with_prior(&self, c: usize, prior: &[f64]) -> Identification {
        self.identify_on(c, Some(prior))
    }

    fn identify_on(&self, c: usize, prior: Option<&[f64]>) -> Identification {
        let grid = self.cells.grid();
        let ns = grid.sigmas.len();
        let lc = self.cells.lc(c);
        grid.as_grid().identify(|i, j| {
            let k = i * ns + j;
            match prior {
                None => lc[k],
                Some(p) => lc[k] + p.get(k).copied().unwrap_or(0.0),
            }
        })
    }

    /// `L_c` of column `c` over the grid cells (the nominal cell left out), row-major
    /// over (tau, sigma).
    pub fn surface(&self, c: usize) -> Vec<f64> {
        self.cells.lc(c)[..self.nominal_index()].to_vec()
    }

    /// The edge test of column `c` on the forgetting log-likelihoods, `id` its current
    /// identification.
    pub fn edge_test(&self, c: usize, id: &Identification) -> EdgeTest {
        let grid = self.cells.grid();
        let ns = grid.sigmas.len();
        let lf = self.cells.lf(c);
        grid.as_grid().edge_test(|i, j| lf[i * ns + j], id)
    }
}
