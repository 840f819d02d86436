//! The paper's experiment, Monte Carlo: the acceptance figures of the estimation core.
//!
//! Long: run in release with `cargo test --release --test paper -- --include-ignored`
//! (`.ci/run` does). Each figure is asserted against the bar in
//! `../shared/design/estimator.md` and the issue that asked for it; the printed tables
//! are what the README quotes.

use ins_health::evaluate::{Scenario, Summary, monte_carlo, summarise};

mod common;

fn filter<'a>(s: &'a Summary, name: &str) -> &'a ins_health::evaluate::FilterSummary {
    s.filters
        .iter()
        .find(|f| f.name == name)
        .unwrap_or_else(|| panic!("no filter {name}"))
}

/// Quick smoke check of the machinery (not ignored): one short run has the expected
/// shape and the nominal filter is already worse than the estimator.
#[test]
fn short_paper_run_has_all_figures() {
    let runs = monte_carlo(|seed| Scenario::paper(0.5, seed), 1, 1);
    let s = summarise(&runs);
    assert_eq!(s.channel_runs, 2);
    assert_eq!(s.filters.len(), 3);
    assert_eq!(s.ident.len(), 1, "only the end mark in a 30 min run");
    let est = filter(&s, "estimator");
    let nominal = filter(&s, "nominal");
    assert!(est.outside_all < 0.01, "{}", est.outside_all);
    assert!(nominal.outside_all > est.outside_all);
    assert_eq!(s.runs_flagged, 1, "{s}");
}

/// 10 runs x 8 h of the paper's scenario (true 1 deg/h, 3600 s; nominal 0.01 deg/h,
/// 360 s).
#[test]
#[ignore = "long: 10 x 8 h Monte Carlo, run in release by .ci/run"]
fn paper_scenario_ten_runs_of_eight_hours() {
    let runs = monte_carlo(|seed| Scenario::paper(8.0, seed), 1, 10);
    let s = summarise(&runs);
    println!("{s}");
    let est = filter(&s, "estimator");
    let nominal = filter(&s, "nominal");
    let clair = filter(&s, "clairvoyant");

    // Figs. 3-4: the plain nominal filter diverges.
    assert!(
        nominal.outside_settled > 0.90,
        "nominal outside 3 sigma {}",
        nominal.outside_settled
    );

    // Figs. 5-6: the estimator stays consistent and as accurate as the clairvoyant one.
    assert!(
        est.rms_settled <= 1.02 * clair.rms_settled,
        "RMS {} vs clairvoyant {}",
        est.rms_settled,
        clair.rms_settled
    );
    assert!(
        est.outside_all <= 0.005,
        "outside 3 sigma {}",
        est.outside_all
    );
    assert!(
        est.nees_in_band >= 0.90,
        "NEES in band {}",
        est.nees_in_band
    );
    assert!((2.44..=2.45).contains(&s.nees_band[0]) && (5.93..=5.94).contains(&s.nees_band[1]));

    // Identification at 1 h, 2 h and 8 h.
    let at = |h: f64| {
        s.ident
            .iter()
            .find(|i| (i.t / 3600.0 - h).abs() < 0.01)
            .unwrap_or_else(|| panic!("no identification at {h} h"))
    };
    assert!(
        at(1.0).q_within_2x >= 0.8,
        "q within x2 at 1 h: {}",
        at(1.0).q_within_2x
    );
    assert!(
        at(2.0).sigma_within_2x >= 0.8,
        "sigma within x2 at 2 h: {}",
        at(2.0).sigma_within_2x
    );
    assert!(
        at(8.0).interval_coverage >= 0.85,
        "interval coverage at 8 h: {}",
        at(8.0).interval_coverage
    );

    // Health: the mismatch flag (either channel: the node's overall level) rises within
    // 10 min in every run, and in every channel eventually.
    assert_eq!(s.runs_flagged, s.runs);
    let worst = s.run_mismatch_time_max.unwrap_or(f64::INFINITY);
    assert!(worst <= 600.0, "mismatch flagged after {worst} s");
    assert_eq!(s.mismatch_flagged, s.channel_runs);
}

/// 22 runs x 8 h (176 h, two channels each) with a nominal model equal to the truth:
/// the mismatch flag rises at most as often as the default false-alarm budget allows
/// (its 99 % Poisson quantile over the channel-hours) and the block NIS false-alarm
/// rate stays low.
#[test]
#[ignore = "long: 22 x 8 h Monte Carlo, run in release by .ci/run"]
fn matched_nominal_model_flags_only_as_the_budget_allows() {
    let runs = monte_carlo(|seed| Scenario::matched(8.0, seed), 101, 22);
    let s = summarise(&runs);
    println!("{s}");
    assert!(s.runs as f64 * s.hours >= 170.0);
    let budget = ins_health::EstimatorParams::paper().false_alarms_per_hour;
    let allowed = common::poisson_quantile_99(budget * 2.0 * s.runs as f64 * s.hours);
    assert!(
        s.mismatch_flagged as u64 <= allowed,
        "{} channel-runs flagged, the budget allows {allowed}; largest GLR {}",
        s.mismatch_flagged,
        s.glr_max
    );
    assert!(
        s.nis_raises_per_hour <= 0.02,
        "block NIS {} per channel-hour",
        s.nis_raises_per_hour
    );
    // Consistency with a correct model: 0.27 % of Gaussian samples lie outside 3 sigma;
    // the errors are slow, so a 176 h set still scatters around that (0.51 % here).
    let est = filter(&s, "estimator");
    assert!(
        est.outside_all <= 0.01,
        "outside 3 sigma {}",
        est.outside_all
    );
    assert!(
        est.nees_in_band >= 0.85,
        "NEES in band {}",
        est.nees_in_band
    );
}
