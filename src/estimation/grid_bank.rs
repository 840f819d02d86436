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
//!
//! # A known unit's prior
//! A unit's ledger gives the cumulative log-likelihood surface `L_p` of its earlier
//! flights. It is evidence from before the flight, so the mixture forgets it as it
//! forgets the flight's own old data: `w_c ~ exp(L_f,c + a L_p,c)` with `a = 1` at the
//! start and `a *= lambda` at every step (`a = exp(-t / T_f)`). The GLRs, the edge test
//! and the selected cell stay on the flight's own `L_f` (they mean "this flight's
//! data"); once `a` is below [`PRIOR_FORGOTTEN`] the prior is dropped and the weights
//! are again those of a bank without one, to the bit.

use crate::estimation::surface::{EdgeTest, GridConfig, Identification};

/// Most channels one bank carries on one set of cells (the paper's east and north).
pub(crate) const MAX_COLUMNS: usize = 2;

/// A prior's weight `a` below which the mixture has forgotten it (its largest
/// contribution, `a` times a summed surface's depth of at most some 1e5 units, is then
/// below 1e-7 of a log-likelihood unit).
pub const PRIOR_FORGOTTEN: f64 = 1e-12;

/// A unit's prior in the mixture weights: `L_p` per cell (maximum 0; the nominal cell
/// takes the value of the grid cell nearest to it) and its weight `a`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct MixturePrior {
    surface: Vec<f64>,
    weight: f64,
}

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
    /// Per column, the unit's prior in the mixture weights (none by default).
    pub(crate) prior: [Option<MixturePrior>; MAX_COLUMNS],
}

impl<C: CellSet> GridBank<C> {
    /// A bank of `cells` at the start: the nominal cell selected.
    pub(crate) fn from_cells(cells: C) -> Self {
        let nominal = cells.lc(0).len().saturating_sub(1);
        Self {
            cells,
            best_f: [nominal; MAX_COLUMNS],
            prior: [None, None],
        }
    }

    /// Sets column `c`'s mixture prior from a unit's surface over the grid cells
    /// (row-major over (tau, sigma), maximum 0, non-finite cells 0): from now on the
    /// weights are `w ~ exp(L_f + a L_p)`, `a` starting at 1 (see the module doc). A
    /// surface of another length, or a column the bank lacks, is ignored.
    pub(crate) fn set_mixture_prior(&mut self, c: usize, surface: &[f64]) {
        let g = self.cells.grid();
        let (nt, ns) = (g.taus.len(), g.sigmas.len());
        if c >= self.cells.columns() || surface.len() != nt * ns || nt == 0 || ns == 0 {
            return;
        }
        let nearest = |v: &[f64], x: f64| {
            (0..v.len())
                .min_by(|&i, &j| (v[i] / x).ln().abs().total_cmp(&(v[j] / x).ln().abs()))
                .unwrap_or(0)
        };
        let nominal = nearest(&g.taus, g.nominal.tau) * ns + nearest(&g.sigmas, g.nominal.sigma);
        let mut lp: Vec<f64> = surface
            .iter()
            .map(|v| if v.is_finite() { *v } else { 0.0 })
            .collect();
        let max = lp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        lp.iter_mut().for_each(|v| *v -= max);
        lp.push(lp[nominal]);
        self.prior[c] = Some(MixturePrior {
            surface: lp,
            weight: 1.0,
        });
    }

    /// The weight `a` of column `c`'s mixture prior (0 when it has none or has
    /// forgotten it).
    pub fn mixture_prior_weight(&self, c: usize) -> f64 {
        self.prior
            .get(c)
            .and_then(Option::as_ref)
            .map_or(0.0, |p| p.weight)
    }

    /// A step with forgetting factor `lambda` was taken: the priors fade with it.
    pub(crate) fn forget_priors(&mut self, lambda: f64) {
        for p in &mut self.prior {
            if let Some(q) = p {
                q.weight *= lambda;
                // A NaN weight (no finite lambda) is forgotten too.
                if q.weight.is_nan() || q.weight < PRIOR_FORGOTTEN {
                    *p = None;
                }
            }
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
        let floor = self.cells.grid().weight_floor.ln();
        match &self.prior[c] {
            Some(p) => {
                let v = || lf.iter().zip(&p.surface).map(|(l, s)| l + p.weight * s);
                let max = v().fold(f64::NEG_INFINITY, f64::max);
                normalised_exp(w, v(), max, floor);
            }
            None => normalised_exp(w, lf.iter().copied(), lf[self.best_f[c]], floor),
        }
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

/// `w_i ~ exp(v_i - max)` for the cells with `v_i - max >= floor` (ln of the weight
/// floor), as `(cell, weight)` pairs summing to 1.
fn normalised_exp(w: &mut Vec<(usize, f64)>, v: impl Iterator<Item = f64>, max: f64, floor: f64) {
    w.clear();
    w.extend(v.enumerate().filter_map(|(i, l)| {
        let d = l - max;
        (d >= floor).then(|| (i, d.exp()))
    }));
    let sum: f64 = w.iter().map(|p| p.1).sum();
    w.iter_mut().for_each(|p| p.1 /= sum);
}
