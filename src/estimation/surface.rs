//! Module M6 on a likelihood surface: the identified gyro-drift model and its interval
//! from the cumulative log-likelihoods of a grid of cells over `(tau_w, sigma_w)`.
//!
//! The identified parameters are the peak of `L`, refined by a separable 3-point
//! parabola in `(ln tau, ln sigma)`; the 95 % interval is the bounding box of the cells
//! with `2 (max L - L) <= chi2_2(0.95)`, padded by one cell. The interval corrections of
//! the paper are `d_tau = tau_hat - tau_m`, `d_sigma = sigma_hat - sigma_m`. Both error
//! models (the paper's one-channel banks and the coupled bank) identify this way.

use crate::estimation::model::GyroModel;

/// Identified gyro-drift model and its 95 % interval (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Identification {
    /// Identified correlation time, s.
    pub tau: f64,
    /// Interval on tau, s.
    pub tau_lo: f64,
    /// Interval on tau, s.
    pub tau_hi: f64,
    /// Identified drift SD, rad/s.
    pub sigma: f64,
    /// Interval on sigma, rad/s.
    pub sigma_lo: f64,
    /// Interval on sigma, rad/s.
    pub sigma_hi: f64,
    /// Identified q = 2 sigma^2 / tau, rad^2/s^3.
    pub q: f64,
    /// Interval on q over the cells of the region, rad^2/s^3.
    pub q_lo: f64,
    /// Interval on q, rad^2/s^3.
    pub q_hi: f64,
    /// Correction to the nominal tau, `tau_hat - tau_m`, s.
    pub d_tau: f64,
    /// Correction to the nominal sigma, `sigma_hat - sigma_m`, rad/s.
    pub d_sigma: f64,
    /// The best cell lies on the boundary of the box.
    pub at_edge: bool,
    /// The identified region touches the boundary of the box: the interval is open
    /// on that side.
    pub region_at_edge: bool,
}

/// The grid a surface is defined on.
#[derive(Debug, Clone, Copy)]
pub struct Grid<'a> {
    /// Correlation times, s, increasing.
    pub taus: &'a [f64],
    /// Drift SDs, rad/s, increasing.
    pub sigmas: &'a [f64],
    /// The a-priori model.
    pub nominal: GyroModel,
    /// Interval threshold on `2 (max L - L)`.
    pub interval_chi2: f64,
}

impl Grid<'_> {
    /// M6 on the surface `l(i, j)` (cumulative log-likelihood of tau row `i`, sigma
    /// column `j`).
    pub fn identify(&self, l: impl Fn(usize, usize) -> f64) -> Identification {
        let (nt, ns) = (self.taus.len(), self.sigmas.len());
        let (mut bi, mut bj, mut best) = (0, 0, f64::NEG_INFINITY);
        for i in 0..nt {
            for j in 0..ns {
                if l(i, j) > best {
                    (bi, bj, best) = (i, j, l(i, j));
                }
            }
        }
        let tau = parabolic_peak(self.taus, bi, |k| l(k, bj));
        let sigma = parabolic_peak(self.sigmas, bj, |k| l(bi, k));
        // Region: cells within the chi-square threshold, dilated by one cell.
        let inside: Vec<bool> = (0..nt * ns)
            .map(|c| 2.0 * (best - l(c / ns, c % ns)) <= self.interval_chi2)
            .collect();
        let (mut i_lo, mut i_hi, mut j_lo, mut j_hi) = (bi, bi, bj, bj);
        let (mut q_lo, mut q_hi) = (f64::INFINITY, 0.0_f64);
        for i in 0..nt {
            for j in 0..ns {
                let near = (i.saturating_sub(1)..=(i + 1).min(nt - 1)).any(|a| {
                    (j.saturating_sub(1)..=(j + 1).min(ns - 1)).any(|b| inside[a * ns + b])
                });
                if !near {
                    continue;
                }
                i_lo = i_lo.min(i);
                i_hi = i_hi.max(i);
                j_lo = j_lo.min(j);
                j_hi = j_hi.max(j);
                let q = GyroModel {
                    tau: self.taus[i],
                    sigma: self.sigmas[j],
                }
                .q();
                q_lo = q_lo.min(q);
                q_hi = q_hi.max(q);
            }
        }
        let q = GyroModel { tau, sigma }.q();
        Identification {
            tau,
            tau_lo: self.taus[i_lo].min(tau),
            tau_hi: self.taus[i_hi].max(tau),
            sigma,
            sigma_lo: self.sigmas[j_lo].min(sigma),
            sigma_hi: self.sigmas[j_hi].max(sigma),
            q,
            q_lo: q_lo.min(q),
            q_hi: q_hi.max(q),
            d_tau: tau - self.nominal.tau,
            d_sigma: sigma - self.nominal.sigma,
            at_edge: bi == 0 || bi == nt - 1 || bj == 0 || bj == ns - 1,
            region_at_edge: i_lo == 0 || i_hi == nt - 1 || j_lo == 0 || j_hi == ns - 1,
        }
    }
}

/// Peak of a log-spaced 1-D profile: a parabola through the best point and its two
/// neighbours in the log of the grid value; the grid value itself at an edge.
pub(crate) fn parabolic_peak(grid: &[f64], k: usize, value: impl Fn(usize) -> f64) -> f64 {
    if k == 0 || k + 1 >= grid.len() {
        return grid[k];
    }
    let (lm, l0, lp) = (value(k - 1), value(k), value(k + 1));
    let (um, u0, up) = (grid[k - 1].ln(), grid[k].ln(), grid[k + 1].ln());
    let curvature = lm - 2.0 * l0 + lp;
    if !curvature.is_finite() || curvature >= 0.0 {
        return grid[k];
    }
    // Uniform spacing in ln: offset in units of the half-step.
    let h = 0.5 * (up - um);
    let offset = (0.5 * h * (lm - lp) / curvature).clamp(-0.5 * (u0 - um), 0.5 * (up - u0));
    (u0 + offset).exp()
}
