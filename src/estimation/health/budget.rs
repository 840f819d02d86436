//! Thresholds from a false-alarm budget: the rate (per channel and flight hour) at
//! which each flag may rise on a healthy unit, turned into that flag's threshold.
//!
//! Every statistic is normalised so that its law on a healthy unit does not depend on
//! the flight: the forgetting log-likelihoods weigh the samples by `w_k = lambda^age`,
//! so a likelihood-ratio statistic of them is `(sum w^2 / sum w) chi-square` rather
//! than chi-square; the monitor multiplies by `sum w / sum w^2` (about 1 early in the
//! flight, 2 after several forgetting times) and the thresholds below are on the
//! normalised statistics.
//!
//! - **Block NIS** (exact, by analysis). Under a consistent filter the block sums `m`
//!   are independent N(0, 1), so the window `T_j` (the last `k` of them squared) is
//!   chi-square(k), and the flag rises at block `j` when `T_{j-1} <= h < T_j, T_{j+1}`
//!   (for `nis_raise_count` = 2). The three windows share `k - 2` blocks; integrating
//!   over them and the four others gives the rate exactly ([`nis_raise_probability`]).
//!   A count above 2 uses the rate of 2, which is an upper bound (safe side).
//! - **Windowed GLR** (law by analysis, coefficients measured). The normalised
//!   statistic is chi-square(2) at any instant (the maximum over the box of a
//!   quadratic in two parameters), a smooth functional of Ornstein-Uhlenbeck scores
//!   with the forgetting time `T_f` as correlation time, so its excursions above `h`
//!   (re-armed once back below `h / 2`, as the monitor does) come at a rate
//!   `p(x) e^(-x) / T_f` with `x = h / 2` and `p` a low polynomial (the Euler
//!   characteristic heuristic for the maximum of a two-parameter field: `e^(-x)`
//!   times powers of `x`). `p`'s coefficients ([`GLR_RATE_LAW`]) are fitted to the
//!   excursions of healthy flights; `tests/health.rs` (`calibrate`) measures them
//!   again at every level and checks the law.
//! - **Parameter at the edge** (a bound, by analysis). For a truth right at an edge
//!   of the box the normalised edge statistic is about chi-square(1) on the outward
//!   side, and the flag needs it above `c` for `edge_persistence` `P`: every raise
//!   takes at least `P` of time above `c`, so the raises per hour are at most
//!   `P(Z > sqrt c) 3600 / P`. The threshold makes that bound the budget. It is a bound
//!   and not the rate: the statistic stays above a level for far less than `P` on most
//!   visits, and for a truth inside the box it rises far less often still
//!   (`tests/health.rs` measures both).

use statrs::function::erf::{erf, erfc};
use statrs::function::gamma::ln_gamma;

/// Coefficients `[p0, p1, p2]` of the windowed GLR's excursion rate on healthy
/// flights (see the module docs): `rate = (p0 + p1 x + p2 x^2) e^(-x) / T_f`,
/// `x = h / 2`. A Poisson maximum-likelihood fit to the excursions above 1 to 14 in
/// 138-276 forgetting windows of healthy units inside the box (truths 0.03-1 deg/h,
/// 600-3600 s; two seed sets), 1700 excursions in all. Truths near an edge of the
/// box cross less often (a third less at low levels: the maximum is constrained), so
/// the law is the safe side for them. Decreasing in `h` for every `h >= 0`. `cargo test --release --test health -- --ignored calibrate`
/// measures the rate again.
pub const GLR_RATE_LAW: [f64; 3] = [4.6, -0.48, 0.115];

/// The same law measured on the coupled model (`tests/health.rs`, `calibrate_coupled`,
/// a Poisson fit of the excursion counts at h = 1..18): healthy 8 h strapdown flights,
/// 0.1 deg/h units at 3600 s and 600 s, 219 channel-hours, 839 excursions. Its tail is
/// heavier than the paper model's (the bank's cells share one 16-state covariance
/// track and the drift couples both channels): at the default budget the threshold is
/// 21.0 against the paper model's 18.4; with the paper's law the coupled model's rate
/// was 1.17 x the law over all levels and 3-10 x at h 14-18.
pub const GLR_RATE_LAW_COUPLED: [f64; 3] = [5.0, -0.64, 0.347];

/// `int_a^b f` by tanh-sinh quadrature (exact to about 1e-7 relative here, also with
/// integrable singularities at the ends, which the chi-square(1) densities have).
/// `f` takes the point and its distances to `a` and to `b` (accurate near the ends).
fn integrate(f: impl Fn(f64, f64, f64) -> f64, a: f64, b: f64) -> f64 {
    const H: f64 = 1.0 / 6.0;
    const N: i32 = 20;
    if b <= a {
        return 0.0;
    }
    let half_pi = std::f64::consts::FRAC_PI_2;
    let len = b - a;
    let mut sum = 0.0;
    for k in -N..=N {
        let t = f64::from(k) * H;
        let u = half_pi * t.sinh();
        let w = half_pi * t.cosh() / u.cosh().powi(2);
        // Distances to the ends: len (1 + tanh u) / 2 and len (1 - tanh u) / 2.
        let from_a = len / (1.0 + (-2.0 * u).exp());
        let to_b = len / (1.0 + (2.0 * u).exp());
        if from_a <= 0.0 || to_b <= 0.0 || w == 0.0 {
            continue;
        }
        let x = if u < 0.0 { a + from_a } else { b - to_b };
        sum += w * f(x, from_a, to_b);
    }
    0.5 * len * H * sum
}

/// Density of chi-square(1).
fn chi2_1_pdf(x: f64) -> f64 {
    if x <= 0.0 {
        0.0
    } else {
        (-x / 2.0).exp() / (2.0 * std::f64::consts::PI * x).sqrt()
    }
}

/// Distribution of chi-square(1): `P(X <= x)`.
fn chi2_1_cdf(x: f64) -> f64 {
    if x <= 0.0 { 0.0 } else { erf((x / 2.0).sqrt()) }
}

/// Survival of chi-square(1): `P(X > x)`.
fn chi2_1_sf(x: f64) -> f64 {
    if x <= 0.0 {
        1.0
    } else {
        erfc((x / 2.0).sqrt())
    }
}

/// Density of chi-square(`k`), `k >= 1`.
fn chi2_pdf(k: usize, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    let h = k as f64 / 2.0;
    ((h - 1.0) * x.ln() - x / 2.0 - h * std::f64::consts::LN_2 - ln_gamma(h)).exp()
}

/// `G(r) = P(u + v <= r < v + w, w + x)` for four independent chi-square(1): the part
/// of the raise probability that the three windows' own blocks carry, given what they
/// share leaves `r`.
fn raise_kernel(r: f64) -> f64 {
    if r <= 0.0 {
        return 0.0;
    }
    let tail = chi2_1_sf(r);
    integrate(
        |v, from_0, to_r| {
            // Given v: u <= r - v, and w > r - v with x > r - w.
            let m = to_r;
            let inner = integrate(|w, _, to_r_w| chi2_1_pdf(w) * chi2_1_sf(to_r_w), m, r);
            chi2_1_pdf(from_0.min(v)) * chi2_1_cdf(m) * (tail + inner)
        },
        0.0,
        r,
    )
}

/// The probability, per block, that the block-NIS flag rises under a consistent filter:
/// windows of `k` blocks, threshold `h`, `raise_count` consecutive windows above it.
pub fn nis_raise_probability(k: usize, raise_count: usize, h: f64) -> f64 {
    let k = k.max(1);
    if raise_count <= 1 {
        // T_{j-1} <= h < T_j: the shared k - 1 blocks S, then u <= h - S < w.
        return match k {
            1 => chi2_1_cdf(h) * chi2_1_sf(h),
            _ => integrate(
                |s, _, rest| chi2_pdf(k - 1, s) * chi2_1_cdf(rest) * chi2_1_sf(rest),
                0.0,
                h,
            ),
        };
    }
    match k {
        1 => chi2_1_cdf(h) * chi2_1_sf(h).powi(2),
        2 => raise_kernel(h),
        _ => integrate(|s, _, rest| chi2_pdf(k - 2, s) * raise_kernel(rest), 0.0, h),
    }
}

/// Solves `ln f(h) = ln target` for a decreasing `f` by bisection on `[lo, hi]`.
fn solve_decreasing(f: impl Fn(f64) -> f64, target: f64, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-4 {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The block-NIS raise threshold for `budget` raises per hour with blocks of
/// `block_s`, `k` blocks in the statistic and `raise_count` windows to raise.
///
/// Solving it takes ~50 ms (a bisection over a triple quadrature), and every estimator
/// derives it for each channel: the values solved are kept for the process, keyed by
/// the exact arguments, so building an estimator costs microseconds after the first
/// (a fleet replay, the fuzzers, the tests build thousands).
pub fn nis_raise_threshold(budget: f64, block_s: f64, k: usize, raise_count: usize) -> f64 {
    use std::sync::{Mutex, OnceLock};
    type Key = (u64, u64, usize, usize);
    static SOLVED: OnceLock<Mutex<Vec<(Key, f64)>>> = OnceLock::new();
    let key = (budget.to_bits(), block_s.to_bits(), k, raise_count);
    let solved = SOLVED.get_or_init(|| Mutex::new(Vec::new()));
    // A poisoned lock only means another thread panicked mid-push: the values are
    // still whole (each entry is pushed complete).
    let lookup = |v: &Vec<(Key, f64)>| v.iter().find(|(k, _)| *k == key).map(|e| e.1);
    if let Some(h) = lookup(&solved.lock().unwrap_or_else(|e| e.into_inner())) {
        return h;
    }
    let per_block = (budget * block_s / 3600.0).min(0.1);
    let h = solve_decreasing(
        |h| nis_raise_probability(k, raise_count, h),
        per_block,
        0.0,
        (40.0 * k as f64).max(200.0),
    );
    let mut v = solved.lock().unwrap_or_else(|e| e.into_inner());
    // Bounded: a process that asks for ever new budgets keeps only the latest 64.
    if v.len() >= 64 {
        v.remove(0);
    }
    v.push((key, h));
    h
}

/// The windowed GLR's alarm rate per hour at threshold `h` on the normalised statistic,
/// the paper's model ([`GLR_RATE_LAW`]).
pub fn glr_rate(h: f64, forgetting_s: f64) -> f64 {
    glr_rate_of(GLR_RATE_LAW, h, forgetting_s)
}

/// The alarm rate per hour of the excursion law `law` (see [`GLR_RATE_LAW`]) at `h`.
pub fn glr_rate_of(law: [f64; 3], h: f64, forgetting_s: f64) -> f64 {
    let x = 0.5 * h.max(0.0);
    let [p0, p1, p2] = law;
    3600.0 / forgetting_s * (p0 + x * (p1 + x * p2)) * (-x).exp()
}

/// The windowed-GLR threshold (normalised statistic) for `budget` alarms per hour, the
/// paper's model.
pub fn glr_threshold(budget: f64, forgetting_s: f64) -> f64 {
    glr_threshold_of(GLR_RATE_LAW, budget, forgetting_s)
}

/// The threshold of the excursion law `law` for `budget` alarms per hour.
pub fn glr_threshold_of(law: [f64; 3], budget: f64, forgetting_s: f64) -> f64 {
    solve_decreasing(|h| glr_rate_of(law, h, forgetting_s), budget, 0.0, 400.0)
}

/// The bound on the edge flag's raises per hour at threshold `c` on the normalised
/// `Z^2`, for a truth at the edge: `P(Z > sqrt c) 3600 / persistence`.
pub fn edge_rate_bound(c: f64, persistence_s: f64) -> f64 {
    let z = c.max(0.0).sqrt();
    0.5 * erfc(z / std::f64::consts::SQRT_2) * 3600.0 / persistence_s.max(1.0)
}

/// The edge threshold on the normalised `Z^2` for at most `budget` raises per hour.
pub fn edge_threshold(budget: f64, persistence_s: f64) -> f64 {
    solve_decreasing(|c| edge_rate_bound(c, persistence_s), budget, 0.0, 400.0)
}

/// The one-sided normal quantile `z` with `P(Z > z) = p`.
#[cfg(test)]
fn normal_upper_quantile(p: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    -Normal::standard().inverse_cdf(p)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    use statrs::distribution::{ChiSquared, Continuous};

    use super::*;

    #[test]
    fn quadrature_handles_end_singularities() {
        // int_0^1 x^-1/2 = 2; int_0^4 chi2_1 pdf = P(X <= 4).
        let a = integrate(|_, d, _| d.powf(-0.5), 0.0, 1.0);
        assert!((a - 2.0).abs() < 1e-7, "{a}");
        let b = integrate(|_, d, _| chi2_1_pdf(d), 0.0, 4.0);
        assert!((b - chi2_1_cdf(4.0)).abs() < 1e-7, "{b}");
        let c = ChiSquared::new(5.0).map(|d| d.pdf(3.0)).unwrap_or(f64::NAN);
        assert!((chi2_pdf(5, 3.0) / c - 1.0).abs() < 1e-12);
        assert!((normal_upper_quantile(0.025) - 1.959_964).abs() < 1e-5);
    }

    /// The raise probability against a simulation of the rule itself (window sums of
    /// squared normals; a raise is the start of a run of two windows above `h`).
    #[test]
    fn nis_raise_probability_matches_a_simulation() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 3_000_000;
        let m2: Vec<f64> = (0..n)
            .map(|_| {
                let x: f64 = StandardNormal.sample(&mut rng);
                x * x
            })
            .collect();
        for (k, count, h) in [(6, 2, 16.0), (6, 1, 16.0), (2, 2, 9.0), (1, 2, 5.0)] {
            let windows: Vec<bool> = m2.windows(k).map(|w| w.iter().sum::<f64>() > h).collect();
            let raises = match count {
                1 => windows.windows(2).filter(|w| !w[0] && w[1]).count(),
                _ => windows.windows(3).filter(|w| !w[0] && w[1] && w[2]).count(),
            };
            let sim = raises as f64 / windows.len() as f64;
            let p = nis_raise_probability(k, count, h);
            let se = (sim / windows.len() as f64).sqrt();
            assert!(
                (sim - p).abs() < 4.0 * se + 1e-3 * p,
                "k {k} count {count} h {h}: simulated {sim:e}, analysis {p:e}"
            );
        }
    }

    #[test]
    fn thresholds_fall_as_the_budget_rises_and_invert_their_rates() {
        let budgets = [1e-4, 1e-3, 1e-2, 0.5];
        let nis: Vec<f64> = budgets
            .iter()
            .map(|&b| nis_raise_threshold(b, 10.0, 6, 2))
            .collect();
        assert!(nis.windows(2).all(|w| w[0] > w[1]), "{nis:?}");
        for (&b, &h) in budgets.iter().zip(&nis) {
            let rate = nis_raise_probability(6, 2, h) * 360.0;
            assert!((rate / b - 1.0).abs() < 1e-3, "{b}: {rate}");
        }
        for &b in &budgets {
            let g = glr_threshold(b, 3600.0);
            assert!((glr_rate(g, 3600.0) / b - 1.0).abs() < 1e-3, "{b}: {g}");
            let e = edge_threshold(b, 600.0);
            assert!(
                (edge_rate_bound(e, 600.0) / b - 1.0).abs() < 1e-3,
                "{b}: {e}"
            );
        }
        // A shorter window has more independent windows per hour: a higher threshold.
        assert!(glr_threshold(1e-3, 600.0) > glr_threshold(1e-3, 3600.0));
        // The law decreases everywhere, so every budget has one threshold.
        let rates: Vec<f64> = (0..600).map(|i| glr_rate(0.1 * i as f64, 3600.0)).collect();
        assert!(rates.windows(2).all(|w| w[0] > w[1]));
        // The coupled model's law: decreasing too, a heavier tail, so a higher
        // threshold at every small budget (21.0 against 18.4 at the default).
        let coupled: Vec<f64> = (0..600)
            .map(|i| glr_rate_of(GLR_RATE_LAW_COUPLED, 0.1 * i as f64, 3600.0))
            .collect();
        assert!(coupled.windows(2).all(|w| w[0] > w[1]));
        for &b in &budgets[..3] {
            let g = glr_threshold_of(GLR_RATE_LAW_COUPLED, b, 3600.0);
            assert!(g > glr_threshold(b, 3600.0), "{b}: {g}");
            assert!((glr_rate_of(GLR_RATE_LAW_COUPLED, g, 3600.0) / b - 1.0).abs() < 1e-3);
        }
        let g = glr_threshold_of(GLR_RATE_LAW_COUPLED, 1e-3, 3600.0);
        assert!((g - 21.0).abs() < 0.1, "{g}");
        // The default edge threshold: P(Z > z) = 0.001 x 600 / 3600, z = 3.59.
        assert!((edge_threshold(1e-3, 600.0).sqrt() - 3.588).abs() < 0.01);
    }
}
