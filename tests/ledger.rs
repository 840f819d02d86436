//! The unit ledger across flights: identification from many flights of
//! one unit, the prior of a known unit, the trend between flights, the cost, and the
//! fault cases of the SQLite file.
//!
//! The long scenarios drive the sans-I/O estimator directly (no bags) and are
//! `#[ignore]`d: `cargo test --release --test ledger -- --ignored --nocapture`
//! (`.ci/run` does, with fewer units). `INS_HEALTH_FULL=1` runs the README's figures:
//! 20 units x 8 flights x 6 h for the identification, 100 units (800 flights) for the
//! false trend flags, 10 units for the trend.

mod common;
use common::{full, median};

use std::path::Path;

use ins_health::estimation::model::GyroModel;
use ins_health::estimation::units::DEG_PER_HOUR;
use ins_health::ledger::{
    CHANNELS, FlightRecord, FlightTracker, GridDef, Ledger, SCHEMA_VERSION, combine, trend,
    trend_threshold,
};
use ins_health::sim::{SimConfig, SimEvent, Simulator};
use ins_health::{Estimator, EstimatorParams, Event, Update};
use rayon::prelude::*;

const TRUTH: GyroModel = GyroModel {
    tau: 3600.0,
    sigma: DEG_PER_HOUR,
};
const FLIGHT_HOURS: f64 = 6.0;
/// Stamps of flight `f` of a unit start this far apart (a day).
const FLIGHT_SPACING_NS: i64 = 86_400_000_000_000;

/// One simulated flight of a unit, `hours` long, its truth `gyro`, INS at the aid's
/// 10 Hz (the estimator interpolates nothing then; the physics is the paper's). With
/// `prior` the unit's earlier flights are loaded first; `check` sees every update.
fn fly(
    unit: u64,
    flight: u64,
    hours: f64,
    gyro: GyroModel,
    prior: &[FlightRecord],
    mut check: impl FnMut(&Update),
) -> FlightRecord {
    let mut est = unit_estimator(prior);
    let sim = unit_flight(unit, flight, hours, gyro);
    let mut tracker = FlightTracker::new();
    let mut last = None;
    for ev in Simulator::new(sim) {
        for e in est.push(ev.input()) {
            tracker.observe(&e);
            if let Event::Update(u) = e {
                check(&u);
                last = Some(u);
            }
        }
    }
    let last = last.unwrap_or_else(|| panic!("no update in flight {flight} of unit {unit}"));
    tracker
        .record(&est, &last, &format!("unit-{unit}"), None)
        .unwrap_or_else(|| panic!("no record"))
}

/// The paper model's estimator, the unit's earlier flights `prior` loaded (if any).
fn unit_estimator(prior: &[FlightRecord]) -> Estimator {
    let mut est = Estimator::new(&EstimatorParams::paper());
    if !prior.is_empty() {
        let loaded = ins_health::ledger::load_prior(prior, &mut est, None, 0.0);
        assert!(
            loaded.iter().all(|h| h.combined().is_some()),
            "prior not loaded"
        );
    }
    est
}

/// Flight `flight` of `unit`: `hours` long, truth `gyro`, INS at the aid's 10 Hz, its
/// own seed and day.
fn unit_flight(unit: u64, flight: u64, hours: f64, gyro: GyroModel) -> SimConfig {
    let mut sim = SimConfig::paper(hours * 3600.0, 1_000_003 * unit + 7919 * flight + 11);
    sim.ins_rate = 10.0;
    sim.gyro = gyro;
    sim.start_ns += flight as i64 * FLIGHT_SPACING_NS;
    sim
}

fn ln_ratio(a: f64, b: f64) -> f64 {
    (a / b).ln()
}

fn grid() -> GridDef {
    GridDef::from_params(&EstimatorParams::paper())
}

/// The units' flights, in parallel over the units.
fn fly_units(
    units: u64,
    flights: u64,
    gyro_of: impl Fn(u64) -> GyroModel + Sync,
) -> Vec<Vec<FlightRecord>> {
    (0..units)
        .into_par_iter()
        .map(|u| {
            (0..flights)
                .map(|f| fly(u, f, FLIGHT_HOURS, gyro_of(f), &[], |_| {}))
                .collect()
        })
        .collect()
}

#[test]
#[ignore = "long: 288-4800 flight hours; run in release"]
fn identification_across_flights_and_no_false_trend_over_stable_flights() {
    let t0 = std::time::Instant::now();
    // Identification: 20 units (CI 6); false trends: 100 units, 800 flights (CI 6).
    let (units, trend_units) = if full() { (20, 100) } else { (6, 6) };
    let all = fly_units(units.max(trend_units), 8, |_| TRUTH);
    let flown = t0.elapsed().as_secs_f64();
    // Through every ledger (SQLite, and PostgreSQL when the tests have a server) and
    // back: what is combined is what was stored, the same from both.
    let ledgers: Vec<Ledger> = common::ledgers("identification")
        .iter()
        .map(|location| {
            let mut l = Ledger::open(location).unwrap_or_else(|e| panic!("{e}"));
            for f in all.iter().flatten() {
                l.write_flight(f)
                    .unwrap_or_else(|e| panic!("{location}: {e}"));
            }
            l
        })
        .collect();
    let ledger = ledgers.last().unwrap_or_else(|| panic!("no ledger"));
    for other in &ledgers {
        for (u, flown) in all.iter().enumerate() {
            let back = other
                .flights(&format!("unit-{u}"))
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                &back,
                flown,
                "{}: gives back what was written",
                other.location()
            );
        }
    }
    println!(
        "figures through {}",
        ledgers
            .iter()
            .map(Ledger::location)
            .collect::<Vec<_>>()
            .join(" and ")
    );
    let g = grid();
    println!(
        "{} units x 8 flights x {FLIGHT_HOURS} h flown in {flown:.1} s; truth tau {} s, sigma 1 deg/h",
        all.len(),
        TRUTH.tau
    );
    println!(
        "| flights | hours | median abs ln(tau/tau0) | median abs ln(sigma/sigma0) | median 95 % width ln(tau_hi/tau_lo) | ln(sigma_hi/sigma_lo) | holds the truth | tau within +-25 % |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut last_row = (0.0, 0.0, 0usize, 0usize);
    let mut widths = vec![];
    for n in [1usize, 2, 4, 8] {
        let (mut et, mut es, mut wt, mut ws) = (vec![], vec![], vec![], vec![]);
        let (mut holds, mut within, mut total) = (0, 0, 0);
        for u in 0..units as usize {
            let flights = ledger
                .flights(&format!("unit-{u}"))
                .unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(flights.len(), 8);
            for ch in CHANNELS {
                let c = combine(&flights[..n], ch, &g, 0.0).unwrap_or_else(|| panic!("combine"));
                let id = c.identification;
                et.push(ln_ratio(id.tau, TRUTH.tau).abs());
                es.push(ln_ratio(id.sigma, TRUTH.sigma).abs());
                wt.push(ln_ratio(id.tau_hi, id.tau_lo));
                ws.push(ln_ratio(id.sigma_hi, id.sigma_lo));
                let inside = id.tau_lo <= TRUTH.tau
                    && TRUTH.tau <= id.tau_hi
                    && id.sigma_lo <= TRUTH.sigma
                    && TRUTH.sigma <= id.sigma_hi;
                holds += usize::from(inside);
                within += usize::from((id.tau / TRUTH.tau - 1.0).abs() <= 0.25);
                total += 1;
            }
        }
        let row = (median(et.clone()), median(es.clone()), holds, within);
        let (width_tau, width_sigma) = (median(wt), median(ws));
        println!(
            "| {n} | {} | {:.3} | {:.3} | {width_tau:.2} | {width_sigma:.2} | {holds}/{total} | {within}/{total} |",
            n as f64 * FLIGHT_HOURS,
            row.0,
            row.1,
        );
        widths.push((n, width_tau, width_sigma));
        last_row = row;
    }
    // The intervals narrow with the evidence, about as 1/sqrt(hours): from 1 to 8
    // flights the median widths shrink to at most 1.5 / sqrt(8) of the first flight's.
    let (first, last) = (widths[0], widths[widths.len() - 1]);
    let most = 1.5 / ((last.0 / first.0) as f64).sqrt();
    for (name, a, b) in [("tau", first.1, last.1), ("sigma", first.2, last.2)] {
        assert!(
            b <= most * a,
            "median ln({name}_hi/{name}_lo) {b:.2} after {} flights > {most:.2} x {a:.2} after {}",
            last.0,
            first.0
        );
    }
    // The bars, over channel-units (each channel of a unit is its own unit of the
    // physics: its own drift and noise). 20 units = 40 channel-units; 18 of 20 is 90 %.
    let channel_units = 2 * units as usize;
    let (tau_err, sigma_err, holds, within) = last_row;
    println!(
        "after 8 flights: median |ln tau ratio| {tau_err:.3} (bar 0.20), median |ln sigma ratio| {sigma_err:.3} (bar 0.12), 95 % interval holds the truth in {holds}/{channel_units} (bar 90 %), tau within +-25 % in {within}/{channel_units}"
    );
    assert!(
        tau_err <= 0.20,
        "median |ln(tau_hat/tau)| {tau_err:.3} > 0.20"
    );
    assert!(
        sigma_err <= 0.12,
        "median |ln(sigma_hat/sigma)| {sigma_err:.3} > 0.12"
    );
    assert!(
        holds * 10 >= channel_units * 9,
        "the interval holds the truth in {holds}/{channel_units} < 90 %"
    );
    // And narrow enough to act on: the 95 % interval of tau within a factor e (the
    // issue's bar 1.0; 0.99 over 20 units, 0.87 over CI's 6; the cells' padded box
    // stopped at 2.13).
    assert!(
        last.1 <= 1.0,
        "median ln(tau_hi/tau_lo) {:.2} after {} flights > 1.0",
        last.1,
        last.0
    );

    // No false trend over stable flights: every flight tested against the ones
    // before it, each channel; the count against the budget's 99 % Poisson quantile,
    // and the statistic's law against chi-square(2) where it has mass (5 % above 5.99),
    // which tells a miscalibrated statistic from luck long before the flags do.
    let budget = EstimatorParams::paper().false_alarms_per_hour;
    let (mut flags, mut expected, mut largest) = (0u64, 0.0, 0.0_f64);
    let mut statistics = vec![];
    for flown in all.iter().take(trend_units as usize) {
        for ch in CHANNELS {
            let t = trend(flown, ch, budget);
            for test in &t.tests {
                statistics.push(test.statistic);
                expected += budget * FLIGHT_HOURS;
                largest = largest.max(test.statistic - test.threshold);
                flags += u64::from(test.statistic > test.threshold);
            }
        }
    }
    let tests = statistics.len() as u64;
    let allowed = common::poisson_quantile_99(expected);
    let above = |x: f64| statistics.iter().filter(|s| **s > x).count() as u64;
    let mean = statistics.iter().sum::<f64>() / tests as f64;
    println!(
        "trend statistic over {tests} stable tests: mean {mean:.2} (chi-square(2): 2), above 4.61 / 5.99 / 10.2 / 13.8: {} / {} / {} / {} (expected {:.1} / {:.1} / {:.1} / {:.1})",
        above(4.61),
        above(5.99),
        above(10.2),
        above(13.8),
        0.1 * tests as f64,
        0.05 * tests as f64,
        0.006 * tests as f64,
        0.001 * tests as f64,
    );
    println!(
        "false trend flags over {} stable flights: {flags} in {tests} tests (expected {expected:.2} at {budget}/h x {FLIGHT_HOURS} h, 99 % quantile {allowed}); threshold {:.2}; largest statistic - threshold {largest:.2}",
        trend_units * 8,
        trend_threshold(budget, FLIGHT_HOURS)
    );
    assert!(
        flags <= allowed,
        "{flags} false trend flags in {tests} tests > {allowed}, the 99 % Poisson quantile of the budget's {expected:.2}"
    );
    let tail = common::binomial_quantile_99(tests, 0.05);
    assert!(
        above(5.99) <= tail,
        "{} of {tests} trend statistics above 5.99 > {tail}, the 99 % quantile of chi-square(2)'s 5 %",
        above(5.99)
    );
    println!("total {:.1} s", t0.elapsed().as_secs_f64());
}

#[test]
#[ignore = "long: 360 flight hours (CI 108); run in release"]
fn a_drift_that_doubles_is_flagged_by_the_flight_that_changed() {
    let t0 = std::time::Instant::now();
    let units = if full() { 10 } else { 3 };
    // sigma doubles from flight 5 (index 4) on.
    let doubled = GyroModel {
        tau: TRUTH.tau,
        sigma: 2.0 * TRUTH.sigma,
    };
    let all = fly_units(units, 6, |f| if f >= 4 { doubled } else { TRUTH });
    let budget = EstimatorParams::paper().false_alarms_per_hour;
    let (mut caught, mut early_flags) = (0, 0);
    for (u, flights) in all.iter().enumerate() {
        let at: Vec<Option<String>> = CHANNELS
            .iter()
            .map(|ch| trend(flights, ch, budget).changed_at)
            .collect();
        let expected = [&flights[4].flight_id, &flights[5].flight_id];
        // Flagged by the end of flight 5 or 6 (either channel): the criterion.
        // A flag before flight 5 is a false one (stable flights): counted and printed
        // here, bounded by the budget in the stable-flights test.
        let early = at.iter().flatten().any(|id| !expected.contains(&id));
        let ok = at.iter().flatten().next().is_some();
        early_flags += usize::from(early);
        let stats: Vec<String> = CHANNELS
            .iter()
            .map(|ch| {
                trend(flights, ch, budget)
                    .tests
                    .iter()
                    .map(|t| format!("{:.1}", t.statistic))
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .collect();
        println!(
            "unit {u}: changed at {at:?}; statistics east [{}] north [{}]",
            stats[0], stats[1]
        );
        caught += usize::from(ok);
    }
    println!(
        "drift_model_changed by the end of flight 6 in {caught}/{units} units, {early_flags} of them flagged (falsely) before flight 5 ({:.1} s)",
        t0.elapsed().as_secs_f64()
    );
    // 9 of 10 (CI: all 3 but at most one miss would be 2 of 3; the bar scales as 90 %).
    assert!(caught * 10 >= units as usize * 9, "{caught}/{units}");
}

#[test]
#[ignore = "long: 24 flight hours per unit; run in release"]
fn a_known_unit_is_identified_from_the_first_minutes() {
    let t0 = std::time::Instant::now();
    let units = if full() { 10 } else { 3 };
    let results: Vec<(f64, f64, f64)> = (0..units)
        .into_par_iter()
        .map(|u| {
            let history: Vec<FlightRecord> = (0..4)
                .map(|f| fly(100 + u, f, FLIGHT_HOURS, TRUTH, &[], |_| {}))
                .collect();
            let (mut with, mut own, mut own_1h) = (f64::NAN, f64::NAN, f64::NAN);
            let start = std::cell::Cell::new(None);
            // A fresh flight with the prior: the unit's q at 5 min, and the flight's
            // own q at 5 min and 1 h.
            fly(100 + u, 4, 1.0, TRUTH, &history, |up| {
                let t0 = *start.get().get_or_insert(up.stamp_ns);
                start.set(Some(t0));
                let t = (up.stamp_ns - t0) as f64 * 1e-9;
                let c = &up.channels[0];
                if t <= 300.0 {
                    with = c.unit.map_or(f64::NAN, |i| i.q);
                    own = c.identification.q;
                }
                if t <= 3600.0 {
                    own_1h = c.identification.q;
                }
            });
            (with, own, own_1h)
        })
        .collect();
    let q = TRUTH.q();
    let mut good = 0;
    for (u, (with, own, own_1h)) in results.iter().enumerate() {
        println!(
            "unit {u}: q / q_true after 5 min: {:.2} with the prior (4 x 6 h), {:.2} without; {:.2} without after 1 h",
            with / q,
            own / q,
            own_1h / q
        );
        good += usize::from(with / q <= 2.0 && with / q >= 0.5);
    }
    println!(
        "q within x2 after 5 min with the prior: {good}/{units} ({:.1} s)",
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(good, units as usize);
}

/// A flight record of realistic size (the default grid's cells per channel), for the
/// cost figures.
fn synthetic(unit: &str, k: i64) -> FlightRecord {
    let g = grid();
    let surface: Vec<f64> = (0..g.cells())
        .map(|i| -((i as f64 - g.cells() as f64 / 2.0) / 30.0).powi(2) - k as f64 * 1e-3)
        .collect();
    let id = g.identify(&surface).unwrap_or_else(|| panic!("identify"));
    FlightRecord {
        hardware_id: unit.into(),
        flight_id: format!("stamp:{k}"),
        start_ns: k * FLIGHT_SPACING_NS,
        end_ns: k * FLIGHT_SPACING_NS + 21_600_000_000_000,
        aid_hours: 6.0,
        grid: g,
        channels: CHANNELS
            .iter()
            .map(|c| ins_health::ledger::ChannelRecord {
                channel: (*c).into(),
                surface: surface.clone(),
                identification: id,
                flags: serde_json::json!({"model_mismatch": false, "output_inconsistent": false}),
                alarms: serde_json::json!({"model_mismatch": 0}),
            })
            .collect(),
        counters: serde_json::json!({"resets": 0}),
        software_version: env!("CARGO_PKG_VERSION").into(),
        params_digest: "0".repeat(64),
    }
}

#[test]
#[ignore = "cost figures; run in release"]
fn cost_of_writing_and_loading() {
    for location in common::ledgers("cost") {
        let mut l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
        let mut writes = Vec::new();
        for k in 0..1000 {
            let f = synthetic("unit-cost", k);
            let t = std::time::Instant::now();
            l.write_flight(&f).unwrap_or_else(|e| panic!("{e}"));
            writes.push(t.elapsed().as_secs_f64() * 1e3);
        }
        drop(l);
        let t = std::time::Instant::now();
        let l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
        let flights = l.flights("unit-cost").unwrap_or_else(|e| panic!("{e}"));
        let load_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = std::time::Instant::now();
        let c = combine(&flights, "east", &grid(), 0.0);
        let combine_ms = t.elapsed().as_secs_f64() * 1e3;
        assert!(c.is_some());
        assert_eq!(flights.len(), 1000);
        drop(l);
        let write_ms = median(writes.clone());
        let worst = writes.iter().copied().fold(0.0, f64::max);
        // Times are printed (docs/ledger.md has them), never asserted; the size is.
        print!(
            "{location}: write one flight (2 channels): median {write_ms:.2} ms, worst {worst:.2} ms; open + load 1000 flights {load_ms:.1} ms, combine them {combine_ms:.1} ms"
        );
        if !ins_health::ledger::is_postgres_url(&location) {
            let dir = Path::new(&location)
                .parent()
                .unwrap_or_else(|| panic!("{location}"));
            let size: u64 = std::fs::read_dir(dir)
                .unwrap_or_else(|e| panic!("{e}"))
                .flatten()
                .filter_map(|e| e.metadata().ok())
                .map(|m| m.len())
                .sum();
            let mb = size as f64 / 1e6;
            print!("; file {mb:.2} MB");
            assert!(mb < 10.0, "{mb} MB");
        }
        println!();
    }
}

// ---- faults -------------------------------------------------------------------

/// The child of the SIGKILL test: writes flights until killed.
#[test]
#[ignore = "child process of a_killed_writer_loses_at_most_its_open_flight"]
fn writer_child() {
    let Some(path) = std::env::var_os("INS_HEALTH_LEDGER_CHILD") else {
        return;
    };
    let mut l = Ledger::open(&path).unwrap_or_else(|e| panic!("{e}"));
    let ready = std::env::var_os("INS_HEALTH_LEDGER_CHILD_READY");
    for k in 0.. {
        l.write_flight(&synthetic("unit-kill", k))
            .unwrap_or_else(|e| panic!("{e}"));
        if k == 0
            && let Some(r) = &ready
        {
            std::fs::write(r, b"").unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

/// A writer killed (SIGKILL) while it writes loses at most the flight it was writing:
/// every flight it committed is there, whole, and nothing else.
#[test]
fn a_killed_writer_loses_at_most_its_open_flight() {
    for location in common::ledgers("kill") {
        let mut most = 0;
        let ready = common::scratch("kill-ready").join("child-ready");
        for round in 0..3 {
            let _ = std::fs::remove_file(&ready);
            let mut child = std::process::Command::new(
                std::env::current_exe().unwrap_or_else(|e| panic!("{e}")),
            )
            .args(["--exact", "writer_child", "--ignored", "--nocapture"])
            .env("INS_HEALTH_LEDGER_CHILD", &location)
            .env("INS_HEALTH_LEDGER_CHILD_READY", &ready)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("{e}"));
            // Killed while it writes, some writes after its first (however slowly the
            // machine starts it): at most 60 s of waiting for the first.
            for _ in 0..600 {
                if ready.exists() {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(100));
            }
            assert!(
                ready.exists(),
                "{location}: the child wrote nothing in 60 s"
            );
            std::thread::sleep(std::time::Duration::from_millis(100 + 150 * round));
            // SIGKILL: no chance to finish the transaction.
            child.kill().unwrap_or_else(|e| panic!("{e}"));
            let _ = child.wait();
            let l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(l.integrity_check().unwrap_or_default(), "ok", "{location}");
            let flights = l.flights("unit-kill").unwrap_or_else(|e| panic!("{e}"));
            assert!(
                !flights.is_empty(),
                "{location} round {round}: the child wrote nothing in the time"
            );
            // The child writes flights 0, 1, 2, ... in order, each in one transaction
            // (each round from 0 again, replacing): what is there is flights 0..n, whole.
            for (k, f) in flights.iter().enumerate() {
                assert_eq!(
                    f,
                    &synthetic("unit-kill", k as i64),
                    "{location}: flight {k}"
                );
            }
            most = most.max(flights.len());
            assert_eq!(
                flights.len(),
                most,
                "{location}: a committed flight was lost"
            );
            println!(
                "{location} round {round}: {} flights, all whole",
                flights.len()
            );
        }
    }
}

/// Many processes (here threads) opening a ledger that does not exist yet, at once
/// (nodes of a rig starting together): every open succeeds. SQLite answered the loser
/// of the race to switch the new file to WAL "database is locked" (2 in 400 rounds of
/// 16 before the open retried it).
#[test]
fn many_openers_of_a_new_ledger_all_succeed() {
    for round in 0..20 {
        for location in common::ledgers(&format!("openers{round}")) {
            if round > 0 && ins_health::ledger::is_postgres_url(&location) {
                continue; // one fresh database is enough there; creating one costs 0.1 s
            }
            std::thread::scope(|s| {
                for _ in 0..16 {
                    let location = &location;
                    s.spawn(move || {
                        let l =
                            Ledger::open(location).unwrap_or_else(|e| panic!("round {round}: {e}"));
                        assert_eq!(l.schema_version().unwrap_or(-1), SCHEMA_VERSION);
                    });
                }
            });
        }
    }
}

/// Four writers at once on one ledger (not created before: they also race to create
/// the schema), 25 flights each, and every writer also writes one flight that all of
/// them write: 101 flights stored, each once, each whole.
#[test]
fn concurrent_writers_store_every_flight_once() {
    for location in common::ledgers("writers") {
        std::thread::scope(|s| {
            for w in 0..4_i64 {
                let location = &location;
                s.spawn(move || {
                    let mut l = Ledger::open(location).unwrap_or_else(|e| panic!("{e}"));
                    for k in 0..25 {
                        l.write_flight(&synthetic("unit-fleet", 1 + w * 25 + k))
                            .unwrap_or_else(|e| panic!("writer {w}: {e}"));
                        if k % 5 == w {
                            l.write_flight(&synthetic("unit-fleet", 0))
                                .unwrap_or_else(|e| panic!("writer {w}: {e}"));
                        }
                    }
                });
            }
        });
        let l = Ledger::open(&location).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(l.integrity_check().unwrap_or_default(), "ok", "{location}");
        let flights = l.flights("unit-fleet").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(flights.len(), 101, "{location}");
        for (k, f) in flights.iter().enumerate() {
            // Doubled rows would show as a flight with four channels.
            assert_eq!(
                f,
                &synthetic("unit-fleet", k as i64),
                "{location}: flight {k}"
            );
        }
    }
}

fn bin() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_ins-health"))
}

/// The last `/ins_health/state` of the bag at `path`.
fn last_state(path: &Path) -> ins_health::msgs::InsHealth {
    let reader = ins_health::bag::BagReader::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let m = reader
        .messages()
        .iter()
        .rev()
        .find(|m| &*m.topic == "/ins_health/state")
        .unwrap_or_else(|| panic!("{}: no state", path.display()));
    ins_health::msgs::InsHealth::from_cdr(&m.data).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs `cmd`, which must succeed; its output.
fn run_ok(cmd: &mut std::process::Command) -> std::process::Output {
    let out = cmd.output().unwrap_or_else(|e| panic!("{cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

#[test]
fn replay_into_a_ledger_twice_stores_the_flight_once_and_a_corrupt_ledger_is_a_clear_error() {
    let dir = common::scratch("replay");
    let bag = dir.join("flight.mcap");
    let out = bin()
        .args([
            "simulate", "--hours", "0.05", "--seed", "3", "--bare", "--output",
        ])
        .arg(&bag)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for ledger in common::ledgers("replay-ledger") {
        for i in 0..2 {
            let out = run_ok(
                bin()
                    .args(["replay", "--json", "--bare", "--ledger"])
                    .arg(&ledger)
                    .arg("--params-file")
                    .arg(common::root().join("config/paper_matched.yaml"))
                    .arg("--output")
                    .arg(dir.join(format!("out{i}.mcap")))
                    .arg(&bag),
            );
            let v: serde_json::Value =
                serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}"));
            assert!(
                v["ledger"]["flight_id"]
                    .as_str()
                    .is_some_and(|s| s.starts_with("sha256:")),
                "{v}"
            );
            // The bag is not its own prior when replayed again.
            assert_eq!(v["ledger"]["prior_flights"], 0, "{v}");
            assert_eq!(v["ledger"]["combined"]["east"]["flights"], 1, "{v}");
        }
        // The states carry the unit: no other flight, so this flight alone, no trend.
        let last = last_state(&dir.join("out1.mcap"));
        assert_eq!(last.unit_flights, vec![0, 0], "{last:?}");
        assert_eq!(last.trend_statistic, vec![0.0, 0.0]);
        assert_eq!(last.drift_model_changed, vec![false, false]);
        let out = run_ok(
            bin()
                .args(["ledger", "show", "ins", "--json", "--ledger"])
                .arg(&ledger),
        );
        let v: serde_json::Value =
            serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(v["hardware_id"], "ins");
        assert_eq!(
            v["flights"].as_array().map(Vec::len),
            Some(1),
            "stored once: {v}"
        );
        for (k, ch) in CHANNELS.iter().enumerate() {
            let c = &v["combined"][ch];
            // The last refresh of the unit in the states is the ledger's combination
            // of this flight, short of its last diagnostics period (1 s of 180).
            let tau = c["tau_w"].as_f64().unwrap_or(f64::NAN);
            assert!(
                (last.unit_tau_w[k] / tau - 1.0).abs() < 0.05
                    && last.unit_tau_w_lo[k] <= tau
                    && tau <= last.unit_tau_w_hi[k],
                "{ch}: state {} [{}, {}], ledger {tau}",
                last.unit_tau_w[k],
                last.unit_tau_w_lo[k],
                last.unit_tau_w_hi[k]
            );
            for key in [
                "tau_w",
                "tau_w_lo",
                "tau_w_hi",
                "sigma_w",
                "sigma_w_lo",
                "sigma_w_hi",
                "q_w",
                "hours",
            ] {
                assert!(
                    c[key].as_f64().is_some_and(f64::is_finite),
                    "{ch}.{key}: {v}"
                );
            }
            assert!(v["flights"][0]["channels"][ch]["tau_w"].is_number());
            assert!(v["drift_model_changed"][ch].is_null());
        }
        let csv = bin()
            .args(["ledger", "export", "--format", "csv", "--ledger"])
            .arg(&ledger)
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(csv.status.success());
        assert_eq!(
            String::from_utf8_lossy(&csv.stdout).lines().count(),
            3,
            "header + 2 channels"
        );
    }
    // A corrupt ledger: a clear error naming the file, exit code 1.
    let bad = dir.join("bad.sqlite");
    std::fs::write(
        &bad,
        b"this is not a database, just some bytes ".repeat(200),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let out = bin()
        .args(["ledger", "show", "ins", "--ledger"])
        .arg(&bad)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.sqlite") && err.contains("not a database"),
        "{err}"
    );
}

/// `ledger plot` of a 12-flight unit whose drift doubles from flight 7: a figure per
/// channel (PNG and SVG) and a page whose values are the ledger's. With
/// `INS_HEALTH_LEDGER_PLOT_DIR` the output stays there (`.ci/run` loads the page in
/// headless Chromium).
#[test]
#[ignore = "12 flights of 1 h; run in release"]
fn ledger_plot_draws_a_units_history() {
    let doubled = GyroModel {
        sigma: 2.0 * TRUTH.sigma,
        ..TRUTH
    };
    let flights: Vec<FlightRecord> = (0..12u64)
        .into_par_iter()
        .map(|f| {
            fly(
                900,
                f,
                1.0,
                if f < 6 { TRUTH } else { doubled },
                &[],
                |_| {},
            )
        })
        .collect();
    let dir = common::scratch("plot");
    let path = dir.join("ledger.sqlite");
    let mut ledger = Ledger::open(&path).unwrap_or_else(|e| panic!("{e}"));
    for f in &flights {
        ledger.write_flight(f).unwrap_or_else(|e| panic!("{e}"));
    }
    drop(ledger);
    let out_dir = std::env::var_os("INS_HEALTH_LEDGER_PLOT_DIR")
        .map_or_else(|| dir.join("plot"), std::path::PathBuf::from);
    let out = run_ok(
        bin()
            .args(["ledger", "plot", "unit-900", "--ledger"])
            .arg(&path)
            .arg("--output")
            .arg(&out_dir),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("12 flight(s)"), "{stdout}");

    // Each figure: a PNG of the stated size with something drawn, an SVG with the
    // four panels' titles.
    for ch in CHANNELS {
        let png_path = out_dir.join(format!("ledger_{ch}.png"));
        let file = std::fs::File::open(&png_path).unwrap_or_else(|e| panic!("{e}"));
        let mut reader = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap_or_else(|e| panic!("{}: {e}", png_path.display()));
        let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
        let info = reader
            .next_frame(&mut buf)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((info.width, info.height), (1400, 1000));
        let drawn = buf.iter().filter(|&&b| b < 200).count();
        assert!(drawn > 10_000, "{}: almost blank", png_path.display());
        let svg_path = out_dir.join(format!("ledger_{ch}.svg"));
        let svg = std::fs::read_to_string(&svg_path).unwrap_or_else(|e| panic!("{e}"));
        let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{e}"));
        let text: String = doc
            .descendants()
            .filter_map(|n| n.text())
            .collect::<Vec<_>>()
            .join(" ");
        for title in [
            "tau_w",
            "sigma_w",
            "q_w",
            "trend",
            "combined up to the flight",
        ] {
            assert!(text.contains(title), "{}: no {title:?}", svg_path.display());
        }
    }

    // The page: both figures, a row per flight and channel, and the combination's
    // values equal to what `ledger show` computes.
    let html =
        std::fs::read_to_string(out_dir.join("index.html")).unwrap_or_else(|e| panic!("{e}"));
    let xml = html.replace("<!DOCTYPE html>", "");
    let doc = roxmltree::Document::parse(&xml)
        .unwrap_or_else(|e| panic!("index.html is not well-formed: {e}"));
    for ch in CHANNELS {
        assert!(html.contains(&format!("data-figure=\"ledger_{ch}\"")));
    }
    let rows = doc
        .descendants()
        .filter(|n| n.attribute("data-flight").is_some())
        .count();
    assert_eq!(rows, 24, "a row per flight and channel");
    let history = ins_health::app::ledger::UnitHistory::of(
        "unit-900",
        flights.clone(),
        0.0,
        EstimatorParams::paper().false_alarms_per_hour,
    );
    for (k, ch) in CHANNELS.iter().enumerate() {
        let row = doc
            .descendants()
            .find(|n| {
                n.attribute("data-channel") == Some(ch) && n.attribute("data-flight").is_none()
            })
            .unwrap_or_else(|| panic!("no combined row for {ch}"));
        let tau: f64 = row
            .descendants()
            .find(|n| n.attribute("data-key") == Some("tau_w_s"))
            .and_then(|n| n.attribute("data-value"))
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no combined tau_w for {ch}"));
        let want = history.combined[k]
            .as_ref()
            .map(|c| c.identification.tau)
            .unwrap_or(f64::NAN);
        assert!(
            (tau / want - 1.0).abs() < 1e-12,
            "{ch}: page tau_w {tau} against the ledger's {want}"
        );
        let changed = row
            .descendants()
            .find(|n| n.attribute("data-key") == Some("drift_model_changed"))
            .and_then(|n| n.text())
            .unwrap_or("");
        assert_eq!(
            changed,
            history.trend[k].changed_at.as_deref().unwrap_or("no"),
            "{ch}: the page's verdict is the trend test's"
        );
    }
    // Failures are clear: a unit the ledger lacks exits 1, an output directory that
    // cannot be created (it is a file) 3.
    for (unit, output, says, code) in [
        (
            "unit-none",
            out_dir.clone(),
            "no flights of hardware_id \"unit-none\"",
            1,
        ),
        ("unit-900", path.clone(), "creating", 3),
    ] {
        let out = bin()
            .args(["ledger", "plot", unit, "--ledger"])
            .arg(&path)
            .arg("--output")
            .arg(&output)
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{stderr}");
        assert!(stderr.contains(says), "{stderr}");
    }
    // `ledger copy` through every other backend and back: the flights read back equal,
    // and the page drawn from the copy is the same page.
    for (i, other) in common::ledgers("plot-copy").iter().enumerate().skip(1) {
        let back = dir.join(format!("back{i}.sqlite"));
        for (from, to) in [
            (path.as_os_str(), other.as_ref()),
            (other.as_ref(), back.as_os_str()),
        ] {
            let out = run_ok(
                bin()
                    .args(["ledger", "copy", "--from"])
                    .arg(from)
                    .arg("--to")
                    .arg(to),
            );
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                stdout.contains("unit unit-900: 12 flight(s) copied and read back"),
                "{stdout}"
            );
        }
        let l = Ledger::open(&back).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            l.flights("unit-900").unwrap_or_default(),
            flights,
            "{other} and back"
        );
        let copy_dir = dir.join(format!("plot-copy{i}"));
        run_ok(
            bin()
                .args(["ledger", "plot", "unit-900", "--ledger"])
                .arg(other)
                .arg("--output")
                .arg(&copy_dir),
        );
        let page =
            std::fs::read_to_string(copy_dir.join("index.html")).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            page, html,
            "the page from {other} is the page from the file"
        );
        // A unit the source lacks: exit 1, nothing written.
        let out = bin()
            .args(["ledger", "copy", "unit-none", "--from"])
            .arg(&path)
            .arg("--to")
            .arg(other)
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(out.status.code(), Some(1));
        assert!(String::from_utf8_lossy(&out.stderr).contains("unit-none"));
    }
    println!(
        "ledger plot of 12 flights in {}: trend changed at east {:?}, north {:?}",
        out_dir.display(),
        history.trend[0].changed_at,
        history.trend[1].changed_at
    );
}

/// RMS error of the drift estimate (state `dw`, both channels), deg/h, over the first
/// `minutes` of flight `flight` of `unit` (`hours` long), with the unit's `prior`.
fn drift_error_early(
    unit: u64,
    flight: u64,
    hours: f64,
    prior: &[FlightRecord],
    minutes: f64,
) -> f64 {
    let mut est = unit_estimator(prior);
    let sim = unit_flight(unit, flight, hours, TRUTH);
    let end_ns = sim.start_ns + (minutes * 60e9) as i64;
    let (mut se, mut n) = (0.0, 0.0);
    for ev in Simulator::new(sim) {
        let truth = match &ev {
            SimEvent::Aid(_, t) => Some(*t),
            SimEvent::Ins(_) => None,
        };
        for e in est.push(ev.input()) {
            if let (Event::Update(u), Some(t)) = (e, truth)
                && u.stamp_ns <= end_ns
            {
                for (c, x) in u.channels.iter().zip([t.east, t.north]) {
                    se += (c.state[3] - x[3]).powi(2);
                    n += 1.0;
                }
            }
        }
    }
    (se / n).sqrt() / DEG_PER_HOUR
}

/// The prior in the mixture: over the first 20 min of a flight of a known unit (4
/// earlier flights of 6 h), the drift estimate is closer to the truth than without it.
#[test]
#[ignore = "8 units x 4 flights of 6 h; run in release"]
fn a_known_units_prior_improves_the_first_minutes_of_the_estimate() {
    let units = if full() { 20 } else { 8 };
    let rows: Vec<(f64, f64)> = (0..units)
        .into_par_iter()
        .map(|u| {
            let history: Vec<FlightRecord> = (0..4)
                .map(|f| fly(u, f, FLIGHT_HOURS, TRUTH, &[], |_| {}))
                .collect();
            (
                drift_error_early(u, 4, 0.5, &history, 20.0),
                drift_error_early(u, 4, 0.5, &[], 20.0),
            )
        })
        .collect();
    let mean = |f: fn(&(f64, f64)) -> f64| rows.iter().map(f).sum::<f64>() / rows.len() as f64;
    let (with, without) = (mean(|r| r.0), mean(|r| r.1));
    let better = rows.iter().filter(|r| r.0 < r.1).count();
    println!(
        "drift estimate RMS error over the first 20 min, {units} units: {with:.3} deg/h with the prior, {without:.3} without; better in {better}/{units}"
    );
    assert!(
        with < 0.9 * without,
        "the prior gains less than 10 %: {with:.3} against {without:.3} deg/h"
    );
    assert!(
        better * 2 > units as usize,
        "better in only {better}/{units}"
    );
}
