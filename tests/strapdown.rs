//! The coupled error model on the strapdown simulator: a full NED
//! mechanization on WGS-84 with Earth rate, transport rate and Coriolis, coordinated
//! turns, speed changes and climbs, written apart from the estimator's error models.
//! 2 h flights at 55 deg N unless said.
//!
//! Long: run in release with `cargo test --release --test strapdown -- --include-ignored`
//! (`.ci/run` does, with fewer seeds). `INS_HEALTH_FULL=1` runs the README's figures
//! (10 seeds per case). The lines printed are the README's.

use ins_health::EstimatorParams;
use ins_health::evaluate::strapdown::{
    StrapdownRun, StrapdownScenario, StrapdownSummary, monte_carlo, summarise,
};
use ins_health::model::GyroModel;
use ins_health::units::DEG_PER_HOUR;

mod common;
use common::{poisson_quantile_99, seeds};

const HOURS: f64 = 2.0;

fn gyro(sigma_deg_h: f64, tau: f64) -> GyroModel {
    GyroModel {
        tau,
        sigma: sigma_deg_h * DEG_PER_HOUR,
    }
}

fn flights(
    label: &str,
    runs: usize,
    make: impl Fn(u64) -> StrapdownScenario + Sync,
) -> (Vec<StrapdownRun>, StrapdownSummary) {
    let r = monte_carlo(make, 1, runs);
    let s = summarise(&r);
    println!("== {label}\n{s}");
    (r, s)
}

/// The flags a healthy unit may raise: as often as the default budget allows (its
/// 99 % Poisson quantile over the channel-hours after the first 10 min).
fn assert_flags_within_budget(label: &str, s: &StrapdownSummary) {
    let budget = EstimatorParams::default().false_alarms_per_hour;
    let channel_hours = 2.0 * (s.hours - s.runs as f64 * 600.0 / 3600.0);
    let allowed = poisson_quantile_99(budget * channel_hours) as usize;
    assert!(s.mismatch.0 <= allowed, "{label}: mismatch {s}");
    assert!(
        s.nis_raises as usize <= allowed,
        "{label}: inconsistent {s}"
    );
    assert!(s.edge_runs <= allowed, "{label}: edge {s}");
}

/// Consistency against what a consistent filter can show. A Gaussian error is outside
/// 3 sigma 0.27 % of the time; over one 2 h flight the share scatters widely, because
/// the errors are correlated over the legs and a few excursions of a few hundred
/// seconds make it: a filter given a truth drawn from its own linear model
/// (`examples/lin_probe.rs`, `SYN=1`, exactly consistent) has 10 % of its flights below
/// 99 % in azimuth and 7-8 % in each tilt. So "within 3 sigma >= 99 % in every run"
/// ([`PER_RUN_GOAL`]) is a goal no filter meets on 10 flights; what is asserted is
///
/// - the estimator against the clairvoyant coupled filter (the same model with the
///   true drift model, the best a filter of this model can be) on the same 10 flights
///   (`INS_HEALTH_FULL=1`; CI's 1-3 flights are too few for a comparison):
///   per run within [`CLAIRVOYANT_MARGIN`] of its worst run, pooled outside 3 sigma
///   within 1.25 x its pooled share + 0.1 point;
/// - regression bounds: every run within 3 sigma >= [`PER_RUN_BOUND`] of the time, and
///   the pooled share outside <= [`POOLED_BOUND`] (the Gaussian 0.27 %, times the
///   scatter of 10 flights with excursions).
const PER_RUN_GOAL: f64 = 0.99;
const PER_RUN_BOUND: f64 = 0.96;
const CLAIRVOYANT_MARGIN: f64 = 0.01;
const POOLED_BOUND: f64 = 0.015;

/// A healthy unit read as one: OK (in every flight without a flag; a flight with a
/// budgeted false alarm is WARN after it, the mismatch being latched), no flicker,
/// consistent as above, RMS tilt within 1.1 x the clairvoyant's, few gated samples.
/// The flags are counted over all the cases of a test ([`assert_flags_within_budget`]).
/// Failures are collected, so that every case of a test prints its figures before the
/// test fails.
fn check_healthy(label: &str, runs: &[StrapdownRun], s: &StrapdownSummary, f: &mut Vec<String>) {
    let ok = runs
        .iter()
        .filter(|r| r.mismatch_at.is_none() && r.nis_raises == 0 && r.edge_at.is_none())
        .map(|r| r.level_time[0])
        .fold(1.0, f64::min);
    let mut check = |cond: bool, what: String| {
        if !cond {
            f.push(format!("{label}: {what}"));
        }
    };
    check(ok >= 0.99, format!("OK {ok:.4} in a flight without a flag"));
    check(
        s.changes_per_hour_max <= 2.0,
        format!("flicker {:.2}/h", s.changes_per_hour_max),
    );
    let (cv_within, cv_pooled) = s.clairvoyant_3sigma;
    for (k, name) in ["dV_E", "dV_N", "tilt E", "tilt N", "azimuth"]
        .iter()
        .enumerate()
    {
        let (w, p) = (s.within_3sigma_min[k], s.outside_3sigma_pooled[k]);
        if w < PER_RUN_GOAL {
            println!(
                "  {name}: worst run within 3 sigma {:.2} % (goal {:.0} %, bound {:.0} %)",
                100.0 * w,
                100.0 * PER_RUN_GOAL,
                100.0 * PER_RUN_BOUND
            );
        }
        check(
            w >= PER_RUN_BOUND,
            format!("{name} within 3 sigma {w:.4} in the worst run (bound {PER_RUN_BOUND})"),
        );
        // Against the clairvoyant only over 10 flights: on one to three the estimator's
        // identification of a single flight (its `tau` and `sigma` drawn from the data)
        // can put one excursion where the clairvoyant has none (seeds 1-3: azimuth 98.2 %
        // against 99.8 %), which says nothing about consistency.
        let versus = s.runs >= 10;
        check(
            !versus || w >= cv_within[k] - CLAIRVOYANT_MARGIN,
            format!(
                "{name} within 3 sigma {w:.4}, the clairvoyant {:.4}",
                cv_within[k]
            ),
        );
        check(
            p <= POOLED_BOUND,
            format!("{name} outside 3 sigma pooled {p:.4} (bound {POOLED_BOUND})"),
        );
        check(
            !versus || p <= 1.25 * cv_pooled[k] + 0.001,
            format!(
                "{name} outside 3 sigma pooled {p:.4}, the clairvoyant {:.4}",
                cv_pooled[k]
            ),
        );
    }
    check(
        s.aid_gated_max < 0.005,
        format!("gated {:.4}", s.aid_gated_max),
    );
    check(
        s.rms_ratio_max <= 1.1,
        format!("RMS tilt {:.3}x the clairvoyant", s.rms_ratio_max),
    );
}

/// One case that is its own test: healthy ([`check_healthy`]) and its flags within the
/// budget.
fn assert_healthy_case(label: &str, runs: &[StrapdownRun], s: &StrapdownSummary) {
    let mut failures = Vec::new();
    check_healthy(label, runs, s, &mut failures);
    assert_none(&failures);
    assert_flags_within_budget(label, s);
}

/// Fails with every collected failure.
fn assert_none(failures: &[String]) {
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

/// Nominal = truth, 1 deg/h / 3600 s and 0.01 deg/h / 360 s: OK, consistent, flags only
/// as the budget allows; RMS tilt within 1.1 x the clairvoyant coupled filter's after
/// 1 h; q within x2 by 1 h in at least 8 of 10 runs.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn a_healthy_unit_reads_ok_and_matches_the_clairvoyant_filter() {
    let n = seeds(10, 3);
    let mut all = Vec::new();
    let mut failures = Vec::new();
    for g in [gyro(1.0, 3600.0), gyro(0.01, 360.0)] {
        let label = format!(
            "nominal = truth, {} deg/h, {} s",
            g.sigma / DEG_PER_HOUR,
            g.tau
        );
        let (r, s) = flights(&label, n, |seed| {
            let mut s = StrapdownScenario::reference(HOURS, seed);
            s.set_truth(g);
            s
        });
        check_healthy(&label, &r, &s, &mut failures);
        // q is identifiable by 1 h for the 1 deg/h unit (a 0.01 deg/h drift is below
        // what a flight can tell from none).
        if g.sigma > 0.5 * DEG_PER_HOUR && (s.q_within_2_at_1h as f64) < 0.8 * s.runs as f64 {
            failures.push(format!(
                "{label}: q within x2 at 1 h in {} of {}",
                s.q_within_2_at_1h, s.runs
            ));
        }
        all.extend(r);
    }
    assert_none(&failures);
    assert_flags_within_budget("healthy units", &summarise(&all));
}

/// The paper's wrong nominal (0.01 deg/h, 360 s) on a 1 deg/h unit: mismatch within
/// 10 min in every run.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn the_papers_wrong_nominal_is_flagged_within_ten_minutes() {
    let n = seeds(10, 2);
    let (runs, s) = flights("paper's nominal on a 1 deg/h unit", n, |seed| {
        let mut s = StrapdownScenario::reference(HOURS, seed);
        s.params.sigma_w_nominal = 0.01 * DEG_PER_HOUR;
        s.params.tau_w_nominal = 360.0;
        // The datasheet of a 0.01 deg/h unit: its turn-on bias of the same size. With a
        // bias prior of 1 deg/h (the default) the first minutes of a 1 h drift look like
        // a turn-on bias the datasheet allows, and the mismatch takes longer
        // (`a_bias_prior_as_large_as_the_drift_delays_the_mismatch`).
        s.params.gyro_bias_sigma = 0.01 * DEG_PER_HOUR;
        s
    });
    assert_eq!(s.mismatch.0, s.runs, "{s}");
    for r in &runs {
        let at = r.mismatch_at.unwrap_or(f64::INFINITY);
        assert!(at <= 600.0, "seed {}: mismatch at {at} s", r.seed);
    }
}

/// The paper's wrong nominal with the default turn-on bias prior (1 deg/h per axis,
/// as large as the true drift): over minutes a drift of 1 h correlation time is a
/// constant the datasheet allows, so the mismatch comes later; it still comes in every
/// flight, within 20 min.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn a_bias_prior_as_large_as_the_drift_delays_the_mismatch() {
    let n = seeds(10, 2);
    let (runs, s) = flights("paper's nominal, bias prior 1 deg/h", n, |seed| {
        let mut s = StrapdownScenario::reference(HOURS, seed);
        s.params.sigma_w_nominal = 0.01 * DEG_PER_HOUR;
        s.params.tau_w_nominal = 360.0;
        s
    });
    assert_eq!(s.mismatch.0, s.runs, "{s}");
    for r in &runs {
        let at = r.mismatch_at.unwrap_or(f64::INFINITY);
        assert!(at <= 1200.0, "seed {}: mismatch at {at} s", r.seed);
    }
}

/// GNSS velocity 0.1 s late, `aid_latency` 0: the latency identified within +-20 ms by
/// 30 min, and no false flag.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn a_late_gnss_is_identified_and_raises_no_flag() {
    let n = seeds(10, 2);
    let (r, s) = flights("GNSS 0.1 s late, aid_latency 0", n, |seed| {
        let mut s = StrapdownScenario::reference(HOURS, seed);
        s.sim.gnss.latency_s = 0.1;
        s.params.aid_latency = 0.0;
        s
    });
    assert!(
        s.latency_error_max[0] <= 0.02,
        "latency error at 30 min {} s",
        s.latency_error_max[0]
    );
    assert!(s.latency_error_max[1] <= 0.02, "{s}");
    // No false flag and OK; the consistency figures include the first minutes, before
    // the latency is identified, and are printed, not asserted.
    let ok = r.iter().map(|r| r.level_time[0]).fold(1.0, f64::min);
    assert!(ok >= 0.99, "late GNSS: OK {ok:.4}; {s}");
    assert_flags_within_budget("late GNSS", &s);
}

/// Latitudes 0, 45 and 70 deg; first headings north, east and diagonal.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn latitudes_and_headings() {
    let n = seeds(10, 1);
    let mut all = Vec::new();
    let mut failures = Vec::new();
    for lat in [0.0f64, 45.0, 70.0] {
        let label = format!("latitude {lat} deg");
        let (r, s) = flights(&label, n, |seed| {
            let mut s = StrapdownScenario::reference(HOURS, seed);
            s.sim.profile.lat_rad = lat.to_radians();
            s
        });
        check_healthy(&label, &r, &s, &mut failures);
        all.extend(r);
    }
    for (name, heading) in [("north", 0.0f64), ("east", 90.0), ("diagonal", 45.0)] {
        let label = format!("first heading {name}");
        let (r, s) = flights(&label, n, |seed| {
            let mut s = StrapdownScenario::reference(HOURS, seed);
            s.sim.profile.initial_heading = Some(heading.to_radians());
            s
        });
        check_healthy(&label, &r, &s, &mut failures);
        all.extend(r);
    }
    let s = summarise(&all);
    println!("== latitudes and headings, all\n{s}");
    assert_none(&failures);
    assert_flags_within_budget("latitudes and headings", &s);
}

/// A unit with a turn-on gyro bias (0.5 deg/h per axis, drawn per flight) on top of its
/// 1 deg/h drift, the datasheet's bias repeatability in `gyro_bias_sigma`: consistent
/// and OK as the unit without one; the bias estimated.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn a_turn_on_gyro_bias_is_estimated_and_the_filter_stays_consistent() {
    let n = seeds(10, 2);
    let bias = 0.5 * DEG_PER_HOUR;
    let label = "turn-on bias 0.5 deg/h per axis";
    let (r, s) = flights(label, n, |seed| {
        let mut s = StrapdownScenario::reference(HOURS, seed);
        s.sim.imu.gyro_bias =
            ins_health::sim::strapdown::imu::ConstantBias::Random { sd: [bias; 3] };
        s.params.gyro_bias_sigma = bias;
        s
    });
    assert_healthy_case(label, &r, &s);
}

/// A unit with an accelerometer turn-on bias (0.1 mg per axis, drawn per flight, the
/// size of the model's accelerometer error `accel_sigma`) on top of the reference
/// unit's errors: the model has no separate accelerometer bias state, its
/// Gauss-Markov accelerometer error (`accel_sigma`, `accel_tau` 1200 s) carries it.
/// This measures whether that is enough: consistent and OK as the unit without one.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn an_accelerometer_turn_on_bias_is_carried_by_the_accelerometer_error() {
    let n = seeds(10, 2);
    let bias = 0.1 * ins_health::units::MILLI_G;
    let label = "accelerometer turn-on bias 0.1 mg per axis";
    let (r, s) = flights(label, n, |seed| {
        let mut s = StrapdownScenario::reference(HOURS, seed);
        s.sim.imu.accel_bias =
            ins_health::sim::strapdown::imu::ConstantBias::Random { sd: [bias; 3] };
        s
    });
    assert_healthy_case(label, &r, &s);
}

/// The coupled filter's updates once a `coupled_update_period` (1 s, the aid samples
/// averaged) against an update at every aid sample (period 0, ten times the cost): the
/// same figures within a stated tolerance on the same flights (1.5 h): within 3 sigma
/// within 0.5 points per state, RMS tilt within 1 %, identified q at the end within
/// 5 %, the same verdicts.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn averaged_updates_match_an_update_per_aid_sample() {
    let n = seeds(4, 1);
    let run = |period: f64| {
        monte_carlo(
            |seed| {
                let mut s = StrapdownScenario::reference(1.5, seed);
                s.params.coupled_update_period = period;
                s
            },
            1,
            n,
        )
    };
    let (a, b) = (run(1.0), run(0.0));
    for (x, y) in a.iter().zip(&b) {
        println!(
            "seed {}: within 3 sigma {:?} vs {:?}; RMS tilt {:.1} vs {:.1} urad; q {:.3} vs {:.3}; wall {:.1} vs {:.1} s",
            x.seed,
            x.within_3sigma,
            y.within_3sigma,
            x.rms_tilt_after_1h * 1e6,
            y.rms_tilt_after_1h * 1e6,
            x.ratios_end[0],
            y.ratios_end[0],
            x.wall_s,
            y.wall_s
        );
        for k in 0..5 {
            assert!(
                (x.within_3sigma[k] - y.within_3sigma[k]).abs() <= 0.005,
                "seed {}: state {k} within 3 sigma {} vs {}",
                x.seed,
                x.within_3sigma[k],
                y.within_3sigma[k]
            );
        }
        assert!(
            (x.rms_tilt_after_1h / y.rms_tilt_after_1h - 1.0).abs() <= 0.01,
            "seed {}: RMS tilt {} vs {}",
            x.seed,
            x.rms_tilt_after_1h,
            y.rms_tilt_after_1h
        );
        assert!(
            (x.ratios_end[0] / y.ratios_end[0] - 1.0).abs() <= 0.05,
            "seed {}: q {} vs {}",
            x.seed,
            x.ratios_end[0],
            y.ratios_end[0]
        );
        assert_eq!(
            (
                x.mismatch_at.is_some(),
                x.nis_raises > 0,
                x.edge_at.is_some()
            ),
            (
                y.mismatch_at.is_some(),
                y.nis_raises > 0,
                y.edge_at.is_some()
            ),
            "seed {}: verdicts",
            x.seed
        );
    }
}
