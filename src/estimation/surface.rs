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

/// Whether the likelihood still rises at the edges of the box, per side: the one-sided
/// score statistic of the profile likelihood at that edge (see [`Grid::edge_test`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct EdgeTest {
    /// At the smallest tau: the data want a faster drift.
    pub tau_low: f64,
    /// At the largest tau: a drift more constant than the box allows.
    pub tau_high: f64,
    /// At the smallest sigma: a drift smaller than the box's smallest (a better unit:
    /// information, not a fault).
    pub sigma_low: f64,
    /// At the largest sigma: a drift larger than the box allows.
    pub sigma_high: f64,
    /// The identified sigma interval stays off the box's lower edge: the drift is told
    /// from none, so tau means something.
    pub sigma_identified: bool,
}

impl EdgeTest {
    /// The statistic of the sides that matter for the unit's health: a drift larger
    /// than the box, and a tau outside it when sigma is identified (an edge in tau of a
    /// drift that cannot be told from none is no edge).
    pub fn matters(&self) -> f64 {
        let tau = if self.sigma_identified {
            self.tau_low.max(self.tau_high)
        } else {
            0.0
        };
        self.sigma_high.max(tau)
    }
}

/// The edge statistic of a profile `p` (log-likelihood) at its last point, on a grid
/// uniform in the log of the parameter: twice what the likelihood would gain going
/// outward by at most one grid step, `2 max_{0 <= x <= 1} (s x + c x^2 / 2)`, with the
/// slope `s` and curvature `c` at the edge from the parabola through the last three
/// points. For a well-identified parameter whose truth is right at the edge that is the
/// one-sided score test, chi-square(1) on the outward side (`s^2 / -c` while the peak is
/// within a step). A profile that falls onto the edge is never rising outward, however
/// it bends; a convex one is extrapolated along its last secant only (a parabola
/// through a convex profile turns up beyond its minimum, which is no evidence), and the
/// one-step cap keeps a flat profile (a parameter the data hardly tell, `c` near 0)
/// from extrapolating without bound.
fn score_at_edge(p: [f64; 3]) -> f64 {
    // p[2] is the edge, p[1] and p[0] inward; unit spacing.
    let [a, b, e] = p;
    if !(a.is_finite() && b.is_finite() && e.is_finite()) || e <= b {
        return 0.0;
    }
    let c = a - 2.0 * b + e;
    if c >= 0.0 {
        return 2.0 * (e - b);
    }
    let s = (e - b) + 0.5 * c;
    if s <= 0.0 {
        return 0.0;
    }
    let x = (s / -c).min(1.0);
    2.0 * (s * x + 0.5 * c * x * x)
}

/// The largest of `f(0..n)` refined by the parabola through the best point and its
/// neighbours (its peak, within half a step of the best point; the best value itself at
/// an end).
fn interpolated_max(f: impl Fn(usize) -> f64, n: usize) -> f64 {
    let (mut best, mut k) = (f64::NEG_INFINITY, 0);
    for i in 0..n {
        let v = f(i);
        if v > best {
            (best, k) = (v, i);
        }
    }
    if k == 0 || k + 1 >= n || !best.is_finite() {
        return best;
    }
    let (a, c) = (f(k - 1), f(k + 1));
    let curvature = a - 2.0 * best + c;
    // Not strictly concave (or NaN): no parabola through the three points.
    if curvature.is_nan() || curvature >= 0.0 {
        return best;
    }
    let x = (0.5 * (a - c) / curvature).clamp(-0.5, 0.5);
    best + 0.5 * (c - a) * x + 0.5 * curvature * x * x
}

/// The largest value of the surface `l(i, j)` (`nt x ns` cells), refined between
/// cells: the interpolated maximum over tau of the interpolated maxima over sigma.
pub(crate) fn interpolated_peak(l: impl Fn(usize, usize) -> f64, nt: usize, ns: usize) -> f64 {
    interpolated_max(|i| interpolated_max(|j| l(i, j), ns), nt)
}

/// What a bank identifies on, the same for both error models: the grid over the box, the
/// nominal model, and the settings of the likelihoods and the mixture (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct GridConfig {
    /// The a-priori gyro model (the nominal cell).
    pub nominal: GyroModel,
    /// Grid of correlation times, s, increasing.
    pub taus: Vec<f64>,
    /// Grid of drift standard deviations, rad/s, increasing.
    pub sigmas: Vec<f64>,
    /// Forgetting time constant T_f, s.
    pub forgetting_time: f64,
    /// Interval threshold on `2 (max L_c - L_c)`.
    pub interval_chi2: f64,
    /// Mixture weights below this are dropped.
    pub weight_floor: f64,
}

impl GridConfig {
    /// The grid the banks' surfaces are defined on.
    pub fn as_grid(&self) -> Grid<'_> {
        Grid {
            taus: &self.taus,
            sigmas: &self.sigmas,
            nominal: self.nominal,
            interval_chi2: self.interval_chi2,
        }
    }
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
    /// The edge test of the surface `l(i, j)`, from its profiles: over tau (the maximum
    /// over sigma of each tau row) and over sigma (the maximum over tau of each sigma
    /// column). The maxima are interpolated between cells: the ridge of equal drift
    /// intensity `2 sigma^2 / tau` runs across the grid, and the maximum over cells
    /// alone would be a sawtooth along it whose steps look like a slope.
    pub fn edge_test(&self, l: impl Fn(usize, usize) -> f64, id: &Identification) -> EdgeTest {
        let (nt, ns) = (self.taus.len(), self.sigmas.len());
        let tau_profile = |i: usize| interpolated_max(|j| l(i, j), ns);
        let sigma_profile = |j: usize| interpolated_max(|i| l(i, j), nt);
        let hi = |f: &dyn Fn(usize) -> f64, n: usize| score_at_edge([f(n - 3), f(n - 2), f(n - 1)]);
        let lo = |f: &dyn Fn(usize) -> f64| score_at_edge([f(2), f(1), f(0)]);
        EdgeTest {
            tau_low: lo(&tau_profile),
            tau_high: hi(&tau_profile, nt),
            sigma_low: lo(&sigma_profile),
            sigma_high: hi(&sigma_profile, ns),
            sigma_identified: id.sigma_lo > self.sigmas[0],
        }
    }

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

#[cfg(test)]
mod tests {
    use super::score_at_edge;

    #[test]
    fn edge_statistic_is_the_one_step_likelihood_gain() {
        // A parabola peaking half a step beyond the edge, curvature 4: gain 0.5, the
        // score statistic s^2 / -c = 1.
        let p = |x: f64| -2.0 * (x - 0.5) * (x - 0.5);
        let z2 = score_at_edge([p(-2.0), p(-1.0), p(0.0)]);
        assert!((z2 - 1.0).abs() < 1e-12, "{z2}");
        // Peaking 3 steps beyond: capped at one step, 2 (p(1) - p(0)).
        let q = |x: f64| -0.5 * (x - 3.0) * (x - 3.0);
        let capped = score_at_edge([q(-2.0), q(-1.0), q(0.0)]);
        assert!((capped - 2.0 * (q(1.0) - q(0.0))).abs() < 1e-12, "{capped}");
        // Falling onto the edge, concave or convex: nothing rises outward.
        assert_eq!(score_at_edge([0.0, -1.0, -3.0]), 0.0);
        assert_eq!(score_at_edge([0.0, -900.0, -1000.0]), 0.0);
        // Linear or convex and rising: the last secant, one step.
        assert_eq!(score_at_edge([0.0, 1.0, 2.0]), 2.0);
        assert_eq!(score_at_edge([0.0, 0.1, 2.0]), 3.8);
        assert_eq!(score_at_edge([f64::NAN, 0.0, 1.0]), 0.0);
    }

    #[test]
    fn profile_maxima_are_interpolated() {
        use super::interpolated_max;
        // A parabola peaking at 2.3 on the points 0..5: its peak value.
        let f = |i: usize| -(i as f64 - 2.3).powi(2);
        assert!(interpolated_max(f, 6).abs() < 1e-12);
        // At an end: the value there.
        assert_eq!(interpolated_max(|i| i as f64, 4), 3.0);
    }
}
