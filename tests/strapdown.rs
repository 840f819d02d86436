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
use common::poisson_quantile_99;

/// Seeds per case: 10 for the README's figures, fewer in CI.
fn seeds(full: usize, ci: usize) -> usize {
    if std::env::var_os("INS_HEALTH_FULL").is_some() {
        full
    } else {
        ci
    }
}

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

/// A healthy unit read as one: OK (in every flight without a flag; a flight with a
/// budgeted false alarm is WARN after it, the mismatch being latched), no flicker,
/// consistent, few gated samples. The flags are counted over all the cases of a test
/// ([`assert_flags_within_budget`]).
fn assert_healthy(label: &str, runs: &[StrapdownRun], s: &StrapdownSummary) {
    let ok = runs
        .iter()
        .filter(|r| r.mismatch_at.is_none() && r.nis_raises == 0 && r.edge_at.is_none())
        .map(|r| r.level_time[0])
        .fold(1.0, f64::min);
    assert!(
        ok >= 0.99,
        "{label}: OK {ok:.4} in a flight without a flag; {s}"
    );
    assert!(s.changes_per_hour_max <= 2.0, "{label}: flicker {s}");
    for (k, name) in ["dV_E", "dV_N", "tilt E", "tilt N", "azimuth"]
        .iter()
        .enumerate()
    {
        assert!(
            s.within_3sigma_min[k] >= 0.99,
            "{label}: {name} within 3 sigma {}",
            s.within_3sigma_min[k]
        );
    }
    assert!(s.aid_gated_max < 0.005, "{label}: gated {s}");
}

/// Nominal = truth, 1 deg/h / 3600 s and 0.01 deg/h / 360 s: OK, consistent, flags only
/// as the budget allows; RMS tilt within 1.1 x the clairvoyant coupled filter's after
/// 1 h; q within x2 by 1 h in at least 8 of 10 runs.
#[test]
#[ignore = "long: strapdown Monte Carlo, run in release"]
fn a_healthy_unit_reads_ok_and_matches_the_clairvoyant_filter() {
    let n = seeds(10, 3);
    let mut all = Vec::new();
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
        assert_healthy(&label, &r, &s);
        assert!(s.rms_ratio_max <= 1.1, "{label}: RMS tilt {s}");
        // q is identifiable by 1 h for the 1 deg/h unit (a 0.01 deg/h drift is below
        // what a flight can tell from none).
        if g.sigma > 0.5 * DEG_PER_HOUR {
            assert!(
                s.q_within_2_at_1h as f64 >= 0.8 * s.runs as f64,
                "{label}: q within x2 at 1 h in {} of {}",
                s.q_within_2_at_1h,
                s.runs
            );
        }
        all.extend(r);
    }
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
        s
    });
    assert_eq!(s.mismatch.0, s.runs, "{s}");
    for r in &runs {
        let at = r.mismatch_at.unwrap_or(f64::INFINITY);
        assert!(at <= 600.0, "seed {}: mismatch at {at} s", r.seed);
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
    for lat in [0.0f64, 45.0, 70.0] {
        let label = format!("latitude {lat} deg");
        let (r, s) = flights(&label, n, |seed| {
            let mut s = StrapdownScenario::reference(HOURS, seed);
            s.sim.profile.lat_rad = lat.to_radians();
            s
        });
        assert_healthy(&label, &r, &s);
        assert!(s.rms_ratio_max <= 1.1, "{label}: RMS tilt {s}");
        all.extend(r);
    }
    for (name, heading) in [("north", 0.0f64), ("east", 90.0), ("diagonal", 45.0)] {
        let label = format!("first heading {name}");
        let (r, s) = flights(&label, n, |seed| {
            let mut s = StrapdownScenario::reference(HOURS, seed);
            s.sim.profile.initial_heading = Some(heading.to_radians());
            s
        });
        assert_healthy(&label, &r, &s);
        assert!(s.rms_ratio_max <= 1.1, "{label}: RMS tilt {s}");
        all.extend(r);
    }
    let s = summarise(&all);
    println!("== latitudes and headings, all\n{s}");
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
    assert_healthy(label, &r, &s);
    assert!(s.rms_ratio_max <= 1.1, "{label}: RMS tilt {s}");
    assert_flags_within_budget(label, &s);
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
