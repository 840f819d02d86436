//! Health levels an operator can trust: level occupancy and flicker on
//! healthy units across the box, detection of the paper's mismatch, of a unit that
//! degrades in flight and of a drift outside the box, and the false-alarm rates that
//! the budget promises; on the paper's model and on the strapdown simulator.
//!
//! Long: run in release with `cargo test --release --test health -- --include-ignored`
//! (`.ci/run` does, with fewer seeds). `INS_HEALTH_FULL=1` runs the README's figures
//! (10 seeds per cell). The tables printed are the README's.

use ins_health::evaluate::health::{
    HealthRun, HealthScenario, HealthSummary, PAPER_DRIFT, SMALL_DRIFT, SeriesPoint, monte_carlo,
    summarise,
};
use ins_health::health::budget;
use ins_health::model::GyroModel;
use ins_health::units::DEG_PER_HOUR;

mod common;
use common::{full, poisson_quantile_99, seeds};

fn gyro(sigma_deg_h: f64, tau: f64) -> GyroModel {
    GyroModel {
        tau,
        sigma: sigma_deg_h * DEG_PER_HOUR,
    }
}

/// Excursions of a series above `h`, re-armed once back below `h / 2` (the monitor's
/// rule for the GLR).
fn excursions(series: &[SeriesPoint], k: usize, h: f64) -> u64 {
    let (mut n, mut armed) = (0, true);
    for p in series {
        if armed && p.glr[k] > h {
            n += 1;
            armed = false;
        } else if p.glr[k] < 0.5 * h {
            armed = true;
        }
    }
    n
}

/// Raises of a dwell flag on the edge series: above `c` for `dwell` s raises, below for
/// as long clears (the monitor's rule).
fn dwell_raises(series: &[SeriesPoint], k: usize, c: f64, dwell: f64) -> u64 {
    let (mut n, mut on, mut since) = (0, false, None::<f64>);
    for p in series {
        let cond = p.edge[k] > c;
        if cond == on {
            since = None;
            continue;
        }
        let s = *since.get_or_insert(p.t);
        if p.t - s >= dwell {
            on = cond;
            since = None;
            n += u64::from(cond);
        }
    }
    n
}

/// Measures the windowed GLR's excursion rate on healthy flights (the paper's model:
/// nominal = truth, inside the box) at levels 2-14 against `budget::GLR_RATE_LAW`,
/// each within its counting error; and the
/// edge flag's raises for truths at the box's edges against their bound.
#[test]
#[ignore = "long: calibration flights, run in release"]
fn calibrate() {
    let forgetting = 3600.0;
    let dwell = 600.0;
    let hours = 4.0;
    let n = seeds(12, 6);
    let interior = [gyro(0.1, 600.0), gyro(1.0, 3600.0), gyro(0.03, 3600.0)];
    let edges = [gyro(10.0, 600.0), gyro(1.0, 36000.0), gyro(1.0, 60.0)];
    let flights = |truths: &[GyroModel]| -> Vec<HealthRun> {
        truths
            .iter()
            .enumerate()
            .flat_map(|(i, &g)| {
                monte_carlo(
                    |seed| {
                        let mut s = HealthScenario::healthy(g, 10.0, hours, seed);
                        s.record = true;
                        s
                    },
                    100 * i as u64 + 1,
                    n,
                )
            })
            .collect()
    };
    let channel_hours =
        |runs: &[HealthRun]| -> f64 { runs.iter().map(|r| 2.0 * r.watched_hours()).sum() };
    let watched = |r: &HealthRun| -> Vec<SeriesPoint> {
        r.series
            .iter()
            .filter(|p| p.t >= ins_health::evaluate::health::SETTLE_S)
            .copied()
            .collect()
    };
    let runs = flights(&interior);
    let w = channel_hours(&runs) * 3600.0 / forgetting;
    println!("GLR: {w:.0} forgetting windows of healthy interior units");
    let (mut counted, mut modelled) = (0u64, 0.0);
    for h in [2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 14.0] {
        let count: u64 = runs
            .iter()
            .map(|r| {
                let s = watched(r);
                excursions(&s, 0, h) + excursions(&s, 1, h)
            })
            .sum();
        let expected = w * budget::glr_rate(h, forgetting) * forgetting / 3600.0;
        println!("  h {h:5.1}: {count:5} excursions, the law {expected:7.1}");
        // Each level within its counting error (4 sigma: nine levels) or 25 % (the
        // excursions of one flight are correlated: seed sets differ by ~15 %).
        assert!(
            (count as f64 - expected).abs()
                <= (4.0 * expected.max(1.0).sqrt()).max(0.25 * expected),
            "h {h}: {count} excursions against the law's {expected:.1}"
        );
        counted += count;
        modelled += expected;
    }
    let a = counted as f64 / modelled;
    println!(
        "GLR: measured / law {a:.3} over {counted} excursions (law {:?})",
        budget::GLR_RATE_LAW
    );
    // All levels together, by the same rule as each level: a real check, the bound on
    // the sum is tighter than the sum of the levels' bounds.
    assert!(
        (counted as f64 - modelled).abs() <= (4.0 * modelled.sqrt()).max(0.25 * modelled),
        "GLR: measured / law {a:.3}"
    );
    let edge_runs = flights(&edges);
    let ch = channel_hours(&edge_runs);
    println!("edge: {ch:.0} channel-hours of healthy units at the box's edges");
    for c in [2.0, 4.0, 6.0, 9.0, 12.0] {
        let count: u64 = edge_runs
            .iter()
            .map(|r| {
                let s = watched(r);
                dwell_raises(&s, 0, c, dwell) + dwell_raises(&s, 1, c, dwell)
            })
            .sum();
        let rate = count as f64 / ch;
        let bound = budget::edge_rate_bound(c, dwell);
        println!("  c {c:5.1}: {count:5} raises, {rate:.4}/h, bound {bound:.4}/h");
        assert!(
            count as f64 <= (1.5 * bound * ch).max(3.0),
            "c {c}: {count} raises above the bound {bound}/h"
        );
    }
}

/// The paper's drift (1 deg/h, 3600 s) watched by the paper's nominal model: the flag
/// rises within 10 min in every run, as it always has.
#[test]
#[ignore = "long: Monte Carlo, run in release"]
fn paper_mismatch_is_flagged_within_ten_minutes() {
    let runs = monte_carlo(
        |seed| HealthScenario::mismatched(PAPER_DRIFT, SMALL_DRIFT, 1.0, seed),
        1,
        seeds(10, 10),
    );
    let s = summarise(&runs);
    println!("paper mismatch: {s}");
    for r in &runs {
        let at = r.mismatch_at.unwrap_or(f64::INFINITY);
        assert!(at <= 600.0, "seed {}: mismatch at {at} s", r.seed);
    }
}

fn print_row(label: &str, s: &HealthSummary) {
    println!("| {label} | {s} |");
}

/// The smallest share of time at OK over the flights that raised no flag. A flight
/// with a false alarm (as many as the budget allows, checked apart) is WARN from it on:
/// the mismatch flag is latched for the flight, as it must be.
fn ok_min_unflagged(runs: &[HealthRun]) -> f64 {
    runs.iter()
        .filter(|r| {
            r.alarms
                .iter()
                .all(|a| a.mismatch + a.inconsistent + a.edge == 0)
        })
        .map(|r| r.level_time[0])
        .fold(1.0, f64::min)
}

/// The occupancy figures every healthy cell must meet.
fn assert_healthy(label: &str, runs: &[HealthRun], budget_per_hour: f64) {
    let s = summarise(runs);
    let ok = ok_min_unflagged(runs);
    assert!(ok >= 0.99, "{label}: OK {ok:.4} in a flight without a flag");
    assert!(
        s.changes_per_hour_max <= 2.0,
        "{label}: {} level changes per hour",
        s.changes_per_hour_max
    );
    // Flags only as the budget allows: at most its 99 % Poisson quantile per test.
    let allowed = poisson_quantile_99(budget_per_hour * s.channel_hours);
    for (name, n) in ["mismatch", "inconsistent", "edge"].iter().zip(s.alarms) {
        assert!(
            n <= allowed,
            "{label}: {n} {name} crossings in {:.0} channel-hours (allowed {allowed})",
            s.channel_hours
        );
    }
}

#[test]
fn poisson_quantiles() {
    assert_eq!(poisson_quantile_99(0.17), 2);
    assert_eq!(poisson_quantile_99(0.0), 0);
    assert_eq!(poisson_quantile_99(10.0), 18);
}

/// Runs every cell of truths x aid rates (`n` flights each, each cell its own noise and
/// drift streams, so that the counts pooled over the cells are independent), prints the
/// occupancy table and asserts each cell's occupancy and flicker; returns all flights.
fn healthy_grid(
    truths: &[(f64, f64)],
    n: usize,
    make: impl Fn(GyroModel, f64, u64) -> HealthScenario + Sync,
) -> Vec<HealthRun> {
    println!("| truth, aid | level occupancy after 10 min, flags |");
    println!("|---|---|");
    let mut all = Vec::new();
    let cells = truths.iter().flat_map(|&t| [5.0, 10.0].map(|aid| (t, aid)));
    for (cell, ((sigma, tau), aid)) in (1u64..).zip(cells) {
        let g = gyro(sigma, tau);
        let runs = monte_carlo(|seed| make(g, aid, seed), 1000 * cell, n);
        let s = summarise(&runs);
        let label = format!("{sigma} deg/h, {tau} s, {aid} Hz");
        print_row(&label, &s);
        let ok = ok_min_unflagged(&runs);
        assert!(
            ok >= 0.99,
            "{label}: OK {ok:.4} in a flight without a flag; {s}"
        );
        assert!(s.changes_per_hour_max <= 2.0, "{label}: {s}");
        all.extend(runs);
    }
    all
}

/// Healthy units across the box (nominal = truth), 2 h each, aid 5 and 10 Hz: OK at
/// least 99 % of the time after 10 min in every flight, at most 2 level changes per
/// hour, flags only as the default budget allows.
#[test]
#[ignore = "long: Monte Carlo over the box, run in release"]
fn healthy_units_across_the_box_read_ok() {
    let budget = ins_health::EstimatorParams::paper().false_alarms_per_hour;
    let truths: Vec<(f64, f64)> = [0.001, 0.01, 0.1, 1.0, 10.0]
        .into_iter()
        .flat_map(|sigma| [60.0, 600.0, 3600.0, 36000.0].map(|tau| (sigma, tau)))
        .collect();
    let all = healthy_grid(&truths, seeds(10, 2), |g, aid, seed| {
        HealthScenario::healthy(g, aid, 2.0, seed)
    });
    let s = summarise(&all);
    println!("all healthy cells: {s}");
    assert_healthy("all healthy cells", &all, budget);
}

/// A unit that degrades in flight (the nominal 0.01 deg/h, 360 s for the first hour,
/// then 1 deg/h, 3600 s): OK before the change, WARN within 10 min after it.
#[test]
#[ignore = "long: Monte Carlo, run in release"]
fn a_degrading_unit_turns_warn_within_ten_minutes() {
    let runs = monte_carlo(
        |seed| HealthScenario::degrading(3600.0, 2.0, seed),
        1,
        seeds(10, 10),
    );
    let s = summarise(&runs);
    println!("degradation at 1 h: {s}");
    for r in &runs {
        assert!(
            r.ok_before_change >= 0.99,
            "seed {}: OK {:.4} before the change",
            r.seed,
            r.ok_before_change
        );
        let after = r.warn_after_change.unwrap_or(f64::INFINITY);
        assert!(
            after <= 600.0,
            "seed {}: WARN {after} s after the change",
            r.seed
        );
    }
}

/// A drift outside the box: what the data can tell is the drift's intensity
/// `q = 2 sigma^2 / tau` and its spectrum up to periods of the flight's length, so a
/// drift outside the box is one whose spectrum no model in it produces. sigma 30 deg/h
/// at tau 60 s (q nine times the box's largest) raises the edge flag within 30 min.
/// sigma 30 deg/h at 3600 s (q inside the box's range) and 1 deg/h at 200 000 s (a
/// drift more constant than the box, q of 0.42 deg/h at 36 000 s) are explained by a
/// model in the box to within 3 log-likelihood units after an hour (measured with a
/// box widened to hold them): no test can raise a flag on them in 30 min at the
/// default budget, and the times are printed, not asserted.
#[test]
#[ignore = "long: Monte Carlo, run in release"]
fn a_drift_outside_the_box_raises_the_edge_flag() {
    let outside = gyro(30.0, 60.0);
    let runs = monte_carlo(
        |seed| HealthScenario::mismatched(outside, outside, 1.0, seed),
        1,
        seeds(10, 4),
    );
    println!("outside the box, 30 deg/h at 60 s: {}", summarise(&runs));
    for r in &runs {
        let at = r.edge_at.unwrap_or(f64::INFINITY);
        assert!(at <= 1800.0, "seed {}: edge at {at} s", r.seed);
    }
    for g in [gyro(30.0, 3600.0), gyro(1.0, 200_000.0)] {
        let runs = monte_carlo(
            |seed| HealthScenario::mismatched(g, g, 2.0, seed),
            1,
            seeds(10, 2),
        );
        println!(
            "outside the box, not identifiable in a flight, {} deg/h at {} s: {}",
            g.sigma / DEG_PER_HOUR,
            g.tau,
            summarise(&runs)
        );
    }
}

/// At a deliberately high budget (0.5 per channel-hour) the measured rate of the
/// mismatch and block-NIS tests on healthy units inside the box is within x1.5 of it;
/// the edge test's budget is a bound (see `health::budget`), met by units at the
/// box's edges, its least favourable healthy case.
#[test]
#[ignore = "long: Monte Carlo, run in release"]
fn the_budget_is_a_real_rate() {
    let budget = 0.5;
    let hours = 6.0;
    let n = seeds(10, 5);
    let with_budget = |mut s: HealthScenario| {
        s.params.false_alarms_per_hour = budget;
        s
    };
    let interior: Vec<HealthRun> = [gyro(0.1, 600.0), gyro(1.0, 3600.0)]
        .into_iter()
        .enumerate()
        .flat_map(|(i, g)| {
            monte_carlo(
                |seed| with_budget(HealthScenario::healthy(g, 10.0, hours, seed)),
                1000 * i as u64 + 1,
                n,
            )
        })
        .collect();
    let s = summarise(&interior);
    let rates = s.alarm_rates();
    println!("budget {budget}/h, interior units: {s}; rates {rates:?} per channel-hour");
    assert!(s.channel_hours >= 100.0);
    for (name, r) in [("mismatch", rates[0]), ("inconsistent", rates[1])] {
        assert!(
            r >= budget / 1.5 && r <= budget * 1.5,
            "{name}: {r} per channel-hour against a budget of {budget}"
        );
    }
    let edges: Vec<HealthRun> = [gyro(10.0, 600.0), gyro(1.0, 36000.0), gyro(1.0, 60.0)]
        .into_iter()
        .enumerate()
        .flat_map(|(i, g)| {
            monte_carlo(
                |seed| with_budget(HealthScenario::healthy(g, 10.0, hours, seed)),
                1000 * i as u64 + 1,
                n,
            )
        })
        .collect();
    let e = summarise(&edges);
    let r = e.alarm_rates()[2];
    println!("budget {budget}/h, units at the edges: {e}; edge rate {r}");
    assert!(
        r <= budget * 1.5,
        "edge: {r} per channel-hour against a budget of {budget}"
    );
}

/// At the default budget over at least 170 channel-hours of healthy units the count of
/// each test is at most the budget's 99 % Poisson quantile.
#[test]
#[ignore = "long: Monte Carlo, run in release"]
fn the_default_budget_holds_over_many_hours() {
    let budget = ins_health::EstimatorParams::paper().false_alarms_per_hour;
    let n = seeds(20, 12);
    // Each truth its own seeds: flights sharing a seed share the aid noise, and a rare
    // stretch of it would be counted once per truth.
    let runs: Vec<HealthRun> = [gyro(0.1, 600.0), gyro(1.0, 3600.0), gyro(10.0, 36000.0)]
        .into_iter()
        .enumerate()
        .flat_map(|(i, g)| {
            monte_carlo(
                |seed| HealthScenario::healthy(g, 10.0, 4.0, seed),
                1000 * i as u64 + 1,
                n,
            )
        })
        .collect();
    let s = summarise(&runs);
    println!(
        "default budget {budget}/h over {:.0} channel-hours: counts mismatch {}, inconsistent {}, edge {} (99 % quantile {})",
        s.channel_hours,
        s.alarms[0],
        s.alarms[1],
        s.alarms[2],
        poisson_quantile_99(budget * s.channel_hours)
    );
    assert!(
        s.channel_hours >= 170.0,
        "{} channel-hours",
        s.channel_hours
    );
    assert_healthy("default budget", &runs, budget);
}

/// The same on the strapdown simulator (turns, Earth rate, WGS-84; the coupled error
/// model): healthy units read OK, the paper's mismatch and a degrading unit turn WARN
/// within 10 min. The healthy truths stop at 1 deg/h (and 0.3 deg/h at 36000 s): a unit
/// flown unaided in azimuth drifts by sigma x 2 h in heading, and beyond some degrees
/// the coupled model's small-angle linearisation no longer holds (10 deg/h, 36000 s
/// reads ERROR, inconsistent, for half of the flight: the right verdict on outputs
/// that a linear model cannot explain, but not a healthy reading).
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn on_the_strapdown_simulator() {
    let budget = ins_health::EstimatorParams::paper().false_alarms_per_hour;
    let truths = [(0.01, 360.0), (0.1, 600.0), (1.0, 3600.0), (0.3, 36000.0)];
    let healthy = healthy_grid(&truths, seeds(10, 1), |g, aid, seed| {
        HealthScenario::strapdown(g, aid, 2.0, seed)
    });
    let s = summarise(&healthy);
    println!("strapdown, all healthy: {s}");
    assert_healthy("strapdown healthy", &healthy, budget);

    let runs = monte_carlo(
        |seed| HealthScenario::strapdown_mismatched(PAPER_DRIFT, SMALL_DRIFT, 1.0, seed),
        1,
        seeds(10, 2),
    );
    println!("strapdown, paper mismatch: {}", summarise(&runs));
    for r in &runs {
        let at = r.mismatch_at.unwrap_or(f64::INFINITY);
        assert!(at <= 600.0, "seed {}: mismatch at {at} s", r.seed);
    }

    let runs = monte_carlo(
        |seed| HealthScenario::strapdown_degrading(3600.0, 2.0, seed),
        1,
        seeds(10, 2),
    );
    println!("strapdown, degradation at 1 h: {}", summarise(&runs));
    for r in &runs {
        assert!(r.ok_before_change >= 0.99, "seed {}: {r:?}", r.seed);
        let per_hour = r.level_changes as f64 / r.watched_hours();
        assert!(
            per_hour <= 2.0,
            "seed {}: {per_hour} level changes per hour",
            r.seed
        );
        let after = r.warn_after_change.unwrap_or(f64::INFINITY);
        assert!(
            after <= 600.0,
            "seed {}: WARN {after} s after the change",
            r.seed
        );
    }
}

/// The excursion law `(p0 + p1 x + p2 x^2) e^(-x)` per forgetting window, `x = h / 2`,
/// fitted to the excursion counts `counts[i]` above `levels[i]` in `windows` forgetting
/// windows by Poisson maximum likelihood (the rate is linear in `p`: iteratively
/// reweighted least squares, weights `1 / lambda`). The counts of nested levels are not
/// independent; this is the fit `budget::GLR_RATE_LAW` came from.
fn fit_glr_law(levels: &[f64], counts: &[u64], windows: f64) -> [f64; 3] {
    use nalgebra::{Matrix3, Vector3};
    let basis = |h: f64| {
        let x = h / 2.0;
        Vector3::new(1.0, x, x * x) * ((-x).exp() * windows)
    };
    let mut p = Vector3::new(4.6, -0.48, 0.115);
    for _ in 0..50 {
        let (mut m, mut v) = (Matrix3::zeros(), Vector3::zeros());
        for (&h, &n) in levels.iter().zip(counts) {
            let b = basis(h);
            let lambda = b.dot(&p).max(1e-9);
            m += b * b.transpose() / lambda;
            v += b * (n as f64 / lambda);
        }
        match m.try_inverse() {
            Some(inv) => p = inv * v,
            None => break,
        }
    }
    [p.x, p.y, p.z]
}

/// Healthy 8 h flights on the strapdown simulator with the coupled model (the nominal
/// model the truth), statistics recorded: `n` flights of each truth, each truth its own
/// seeds.
fn coupled_flights(truths: &[GyroModel], n: usize, budget: Option<f64>) -> Vec<HealthRun> {
    truths
        .iter()
        .enumerate()
        .flat_map(|(i, &g)| {
            monte_carlo(
                |seed| {
                    let mut s = HealthScenario::strapdown(g, 10.0, COUPLED_HOURS, seed);
                    s.record = true;
                    if let Some(b) = budget {
                        s.params.false_alarms_per_hour = b;
                    }
                    s
                },
                5000 + 100 * i as u64,
                n,
            )
        })
        .collect()
}

/// Flight length of the coupled calibration, h.
const COUPLED_HOURS: f64 = 8.0;

/// The healthy units of the coupled calibration: inside the box, units whose free
/// inertial errors stay small over 8 h (0.1 deg/h: tilt within a few mrad). A 1 deg/h
/// unit flown 8 h without heading aiding reaches tilts of 40 mrad and velocity errors
/// of 300 m/s, beyond any small-error model (see the README); it is flown 2 h.
const COUPLED_TRUTHS: [GyroModel; 2] = [
    GyroModel {
        tau: 3600.0,
        sigma: 0.1 * DEG_PER_HOUR,
    },
    GyroModel {
        tau: 600.0,
        sigma: 0.1 * DEG_PER_HOUR,
    },
];

/// The coupled model's statistics are joint (one 16-state filter of both channels):
/// its windowed GLR and edge statistic are the same on both channels, so a raise is
/// one event per flight-hour of both channels, and the block NIS is each channel's
/// own. The events per flight hour of each test: GLR and edge counted once (east), the
/// NIS on both channels per channel-hour.
fn coupled_events(runs: &[HealthRun]) -> ([u64; 3], f64) {
    let hours: f64 = runs.iter().map(HealthRun::watched_hours).sum();
    let mut n = [0u64; 3];
    for r in runs {
        n[0] += u64::from(r.alarms[0].mismatch);
        n[1] += u64::from(r.alarms[0].inconsistent + r.alarms[1].inconsistent);
        n[2] += u64::from(r.alarms[0].edge);
    }
    (n, hours)
}

/// The coupled model's false-alarm law, on healthy 8 h strapdown flights: the windowed
/// GLR's excursions at levels 1-18 against `budget::GLR_RATE_LAW_COUPLED` (the law the thresholds
/// are solved from), each within its counting error; at least 200 channel-hours with
/// `INS_HEALTH_FULL=1` (13 flights of each truth), fewer in CI.
#[test]
#[ignore = "long: coupled calibration flights, run in release"]
fn calibrate_coupled() {
    let forgetting = 3600.0;
    let runs = coupled_flights(&COUPLED_TRUTHS, seeds(7, 1), None);
    let hours: f64 = runs.iter().map(HealthRun::watched_hours).sum();
    let w = hours * 3600.0 / forgetting;
    println!(
        "coupled GLR: {:.0} channel-hours, {w:.0} forgetting windows of healthy units",
        2.0 * hours
    );
    let (mut counted, mut modelled) = (0u64, 0.0);
    let mut far = Vec::new();
    let levels = [
        1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0,
    ];
    let mut counts = Vec::new();
    for h in levels {
        let count: u64 = runs
            .iter()
            .map(|r| {
                let s: Vec<SeriesPoint> = r
                    .series
                    .iter()
                    .filter(|p| p.t >= ins_health::evaluate::health::SETTLE_S)
                    .copied()
                    .collect();
                excursions(&s, 0, h)
            })
            .sum();
        counts.push(count);
        let expected =
            w * budget::glr_rate_of(budget::GLR_RATE_LAW_COUPLED, h, forgetting) * forgetting
                / 3600.0;
        println!("  h {h:5.1}: {count:5} excursions, the law {expected:7.1}");
        if (count as f64 - expected).abs() > (4.0 * expected.max(1.0).sqrt()).max(0.25 * expected) {
            far.push(format!(
                "h {h}: {count} excursions against the law's {expected:.1}"
            ));
        }
        counted += count;
        modelled += expected;
    }
    println!(
        "coupled GLR: the law fitted to these counts {:?}",
        fit_glr_law(&levels, &counts, w)
    );
    assert!(far.is_empty(), "{far:?}");
    let a = counted as f64 / modelled;
    println!("coupled GLR: measured / law {a:.3} over {counted} excursions");
    assert!(
        (counted as f64 - modelled).abs() <= (4.0 * modelled.sqrt()).max(0.25 * modelled),
        "coupled GLR: measured / law {a:.3}"
    );
}

/// At a deliberate budget of 0.5 per channel-hour the coupled model's mismatch and
/// block-NIS tests raise within x1.5 of it on healthy 8 h flights; at the default
/// budget no test raises more than its 99 % Poisson quantile allows; the level OK and
/// without flicker. At least 200 channel-hours each with `INS_HEALTH_FULL=1`.
#[test]
#[ignore = "long: coupled calibration flights, run in release"]
fn the_budget_holds_on_the_coupled_model() {
    let n = seeds(7, 1);
    let budget = 0.5;
    let runs = coupled_flights(&COUPLED_TRUTHS, n, Some(budget));
    let (events, hours) = coupled_events(&runs);
    let rates = [
        events[0] as f64 / hours,
        events[1] as f64 / (2.0 * hours),
        events[2] as f64 / hours,
    ];
    println!(
        "coupled, budget {budget}/h over {:.0} channel-hours: mismatch {:.3}/h ({}), \
         inconsistent {:.3}/h ({}), edge {:.3}/h ({})",
        2.0 * hours,
        rates[0],
        events[0],
        rates[1],
        events[1],
        rates[2],
        events[2]
    );
    // The counting error of the CI's few hours is larger than x1.5: there, a
    // regression bound (x2.5) with the goal (x1.5) beside it.
    let factor = if full() { 1.5 } else { 2.5 };
    for (name, r) in [("mismatch", rates[0]), ("inconsistent", rates[1])] {
        assert!(
            r >= budget / factor && r <= budget * factor,
            "{name}: {r} per channel-hour against a budget of {budget} (goal x1.5)"
        );
    }
    assert!(rates[2] <= budget * factor, "edge: {} per hour", rates[2]);

    let default = ins_health::EstimatorParams::default().false_alarms_per_hour;
    let runs = coupled_flights(&COUPLED_TRUTHS, n, None);
    let (events, hours) = coupled_events(&runs);
    let joint = poisson_quantile_99(default * hours);
    let per_channel = poisson_quantile_99(default * 2.0 * hours);
    println!(
        "coupled, default budget {default}/h over {:.0} channel-hours: mismatch {}, \
         inconsistent {}, edge {} (99 % quantiles {joint} joint, {per_channel} per channel)",
        2.0 * hours,
        events[0],
        events[1],
        events[2]
    );
    if full() {
        assert!(2.0 * hours >= 200.0, "{:.0} channel-hours", 2.0 * hours);
    }
    assert!(events[0] <= joint, "mismatch {} > {joint}", events[0]);
    assert!(
        events[1] <= per_channel,
        "inconsistent {} > {per_channel}",
        events[1]
    );
    assert!(events[2] <= joint, "edge {} > {joint}", events[2]);
    let s = summarise(&runs);
    assert!(
        ok_min_unflagged(&runs) >= 0.99,
        "coupled default budget: {s}"
    );
    assert!(s.changes_per_hour_max <= 2.0, "coupled default budget: {s}");
}
