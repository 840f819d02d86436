//! Tests of the health monitor: levels, thresholds from the budget, and each flag's
//! raise, latch, hysteresis and staleness in message time.

use super::*;

fn cfg() -> HealthConfig {
    HealthConfig::from(&EstimatorParams::paper())
}

const S: i64 = 1_000_000_000;

fn edge(sigma_high: f64) -> EdgeTest {
    EdgeTest {
        sigma_high,
        sigma_identified: true,
        ..EdgeTest::default()
    }
}

#[test]
fn levels_follow_diagnostic_msgs() {
    assert_eq!(Level::Ok.as_u8(), 0);
    assert_eq!(Level::Warn.as_u8(), 1);
    assert_eq!(Level::Error.as_u8(), 2);
    assert_eq!(Level::Stale.as_u8(), 3);
    let mut f = Flags {
        drift_below_box: true,
        ..Flags::default()
    };
    assert_eq!(f.level(), Level::Ok);
    f.param_at_edge = true;
    assert_eq!(f.level(), Level::Warn);
    f.output_inconsistent = true;
    assert_eq!(f.level(), Level::Error);
    f.stale = true;
    assert_eq!(f.level(), Level::Stale);
}

/// diagnostic_aggregator's rule: STALE is ERROR unless everything is STALE.
#[test]
fn levels_combine_as_diagnostic_aggregator() {
    use Level::*;
    assert_eq!(Level::combine([]), Ok);
    assert_eq!(Level::combine([Ok, Warn]), Warn);
    assert_eq!(Level::combine([Stale, Error]), Error);
    assert_eq!(Level::combine([Stale, Ok]), Error);
    assert_eq!(Level::combine([Stale, Stale]), Stale);
    assert_eq!(Level::combine([Warn, Error]), Error);
}

#[test]
fn derived_thresholds_follow_the_budget_and_given_ones_win() {
    let mut p = EstimatorParams::paper();
    let base = HealthConfig::from(&p);
    p.false_alarms_per_hour = 0.5;
    let loose = HealthConfig::from(&p);
    assert!(loose.glr_threshold < base.glr_threshold);
    assert!(loose.nis_raise < base.nis_raise);
    assert!(loose.edge_threshold < base.edge_threshold);
    p.glr_threshold = 42.0;
    p.nis_raise_threshold = 33.0;
    p.edge_threshold = 12.0;
    let given = HealthConfig::from(&p);
    assert_eq!(
        (given.glr_threshold, given.nis_raise, given.edge_threshold),
        (42.0, 33.0, 12.0)
    );
}

#[test]
fn glr_latches_and_counts_alarms_with_rearm() {
    let c = cfg();
    let h = c.glr_threshold;
    let mut m = Monitor::new(c);
    m.on_update(0, Some(0.0), 0.5 * h, 0.0);
    assert!(!m.flags().model_mismatch);
    m.on_update(S, Some(0.0), 1.01 * h, 0.0);
    assert!(m.flags().model_mismatch);
    assert_eq!(m.mismatch_since_ns(), Some(S));
    // Still above, then just below: one alarm; below half re-arms.
    m.on_update(2 * S, Some(0.0), 1.2 * h, 0.0);
    m.on_update(3 * S, Some(0.0), 0.9 * h, 0.0);
    m.on_update(4 * S, Some(0.0), 1.1 * h, 0.0);
    assert_eq!(m.alarms().mismatch, 1);
    m.on_update(5 * S, Some(0.0), 0.3 * h, 0.0);
    m.on_update(6 * S, Some(0.0), 1.1 * h, 0.0);
    assert_eq!(m.alarms().mismatch, 2);
    m.on_update(7 * S, Some(0.0), 0.0, 0.0);
    assert!(m.flags().model_mismatch, "latched");
    assert_eq!(m.mismatch_since_ns(), Some(S));
}

/// The windowed statistic is normalised by sum w / sum w^2: 1 at the start, about
/// 2 after many forgetting times.
#[test]
fn windowed_glr_is_normalised_by_the_weights() {
    let c = cfg();
    let mut m = Monitor::new(c);
    m.on_update(0, Some(0.0), 1.0, 0.0);
    assert!((m.glr() - 1.0).abs() < 1e-12);
    let dt = S / 10;
    let n = 10 * c.forgetting_ns / dt;
    for k in 1..=n {
        m.on_update(k * dt, Some(0.0), 1.0, 0.0);
    }
    // n + 1 samples of weights lambda^k: (1 + lambda) (1 - lambda^N) / (1 - lambda^2N).
    let lambda = (-(dt as f64) / c.forgetting_ns as f64).exp();
    let big_n = (n + 1) as i32;
    let expected = (1.0 + lambda) * (1.0 - lambda.powi(big_n)) / (1.0 - lambda.powi(2 * big_n));
    assert!(
        (m.glr() - expected).abs() < 1e-6,
        "{} vs {expected}",
        m.glr()
    );
    // After a 1 h gap the weights are uneven: the normaliser stays at most 2.
    m.on_update((n + 1) * dt + 3600 * S, Some(0.0), 1.0, 0.0);
    assert!(m.glr() <= 2.0, "{}", m.glr());
}

#[test]
fn block_nis_raises_with_hysteresis_and_clears() {
    let p = EstimatorParams {
        nis_raise_threshold: 27.86,
        ..EstimatorParams::paper()
    };
    let mut m = Monitor::new(HealthConfig::from(&p));
    let mut t = 0;
    let mut feed = |m: &mut Monitor, e: f64, seconds: i64| {
        for _ in 0..seconds * 10 {
            m.on_update(t, Some(e), 0.0, 0.0);
            t += S / 10;
        }
    };
    // White innovations: consistent.
    for k in 0..120 {
        feed(&mut m, if k % 2 == 0 { 1.0 } else { -1.0 }, 1);
    }
    assert!(!m.flags().output_inconsistent);
    // A bias of 0.3 sigma: m = 0.3 sqrt(100) = 3 per block, T = 54 > 27.86.
    feed(&mut m, 0.3, 70);
    assert!(m.flags().output_inconsistent, "T {}", m.nis());
    assert_eq!(m.flags().level(), Level::Error);
    assert_eq!(m.alarms().inconsistent, 1);
    // Back to white: needs the window to flush and then 3 quiet blocks.
    feed(&mut m, 0.0, 60);
    assert!(m.flags().output_inconsistent);
    feed(&mut m, 0.0, 40);
    assert!(!m.flags().output_inconsistent, "T {}", m.nis());
}

/// The edge flag rises and clears only after the statistic has stayed on one side
/// of its threshold for the persistence; a drift below the box is information.
#[test]
fn edge_has_a_dwell_both_ways_and_below_box_is_information() {
    let c = cfg();
    let hi = 2.0 * c.edge_threshold;
    let mut m = Monitor::new(c);
    m.on_update(0, Some(0.0), 0.0, 0.0);
    m.on_identify(0, &edge(hi));
    m.on_identify(599 * S, &edge(hi));
    assert!(!m.flags().param_at_edge);
    m.on_identify(600 * S, &edge(hi));
    assert!(m.flags().param_at_edge);
    assert_eq!(m.alarms().edge, 1);
    // A dip below does not clear it at once; below for the persistence does.
    m.on_identify(610 * S, &edge(0.0));
    m.on_identify(620 * S, &edge(hi));
    m.on_identify(700 * S, &edge(0.0));
    assert!(m.flags().param_at_edge);
    m.on_identify(1300 * S, &edge(0.0));
    assert!(!m.flags().param_at_edge);
    assert_eq!(m.alarms().edge, 1);
    // Tau at the edge while sigma is not identified: no edge.
    let tau_only = EdgeTest {
        tau_high: hi,
        sigma_identified: false,
        ..EdgeTest::default()
    };
    m.on_identify(1400 * S, &tau_only);
    m.on_identify(2100 * S, &tau_only);
    assert!(!m.flags().param_at_edge);
    let below = EdgeTest {
        sigma_low: hi,
        ..EdgeTest::default()
    };
    m.on_identify(2200 * S, &below);
    m.on_identify(2800 * S, &below);
    assert!(m.flags().drift_below_box);
    assert_eq!(m.flags().level(), Level::Ok);
}

#[test]
fn stale_after_timeout_of_message_time() {
    let mut m = Monitor::new(cfg());
    m.on_update(10 * S, Some(0.0), 0.0, 0.0);
    m.on_time(12 * S);
    assert!(!m.flags().stale);
    m.on_time(12 * S + 1);
    assert!(m.flags().stale);
    assert_eq!(m.flags().level(), Level::Stale);
    m.on_update(13 * S, Some(0.0), 0.0, 0.0);
    assert!(!m.flags().stale);
}

/// An aid that is gated for longer than the timeout is no aid: STALE (it used to
/// keep the channel OK for as long as every sample was rejected).
#[test]
fn gated_samples_do_not_keep_a_channel_fresh() {
    let mut m = Monitor::new(cfg());
    m.on_update(10 * S, Some(0.0), 0.0, 0.0);
    for k in 1..=30 {
        let t = 10 * S + k * S / 10;
        m.on_update(t, None, 0.0, 0.0);
        m.on_time(t);
    }
    assert!(m.flags().stale);
    assert_eq!(m.last_update_ns(), Some(10 * S));
    m.on_update(13 * S + 1, Some(0.0), 0.0, 0.0);
    assert!(!m.flags().stale);
}

/// Time without updates does not count towards the edge persistence (a 10 min aid
/// gap used to raise the edge flag at the first identification after it).
#[test]
fn edge_persistence_does_not_run_during_a_gap() {
    let c = cfg();
    let hi = 2.0 * c.edge_threshold;
    let mut m = Monitor::new(c);
    // Updates every second, identification at the edge every 10 s.
    let feed = |m: &mut Monitor, from: i64, to: i64| {
        for t in from..=to {
            m.on_update(t * S, Some(0.0), 0.0, 0.0);
            if t % 10 == 0 {
                m.on_identify(t * S, &edge(hi));
            }
        }
    };
    feed(&mut m, 0, 100);
    // A 600 s gap, then 100 s more at the edge: 200 s of data, no flag.
    feed(&mut m, 700, 800);
    assert!(!m.flags().param_at_edge);
    feed(&mut m, 801, 1210);
    assert!(m.flags().param_at_edge);
}
