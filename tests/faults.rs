//! Fault injection: a clean simulated flight of the paper's scenario
//! (`ins_health::sim`, 10 Hz INS and aid, fixed seed, [`EstimatorParams::paper`]) is run through the estimator with one fault injected into its inputs, and
//! compared with the clean run: during the fault the level, the flags and the rejection
//! counters (exactly); outside it the output, bit for bit before the fault and
//! converged back to the clean run after it. Two faults also go through a bag and
//! [`replay::replay`], so the replay adapter is covered too. The ramp-rate sweep is
//! `#[ignore]`d (`cargo test --release --test faults -- --ignored --nocapture`).

mod common;

use common::scratch;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ins_health::bag::{BagReader, BagWriter, Compression, Layout, Options};
use ins_health::estimator::{Estimator, Event, Input, InputCounters, RejectReason, Update};
use ins_health::health::Level;
use ins_health::msgs::InsHealth;
use ins_health::params::{EstimatorParams, Params};
use ins_health::replay::{self, BagOutput, ReplayOptions, ReplaySummary};
use ins_health::sim::{SimConfig, Simulator};
use ins_health::simulate::{self, SimulateOptions};

/// One second, ns.
const S: i64 = 1_000_000_000;
/// The clean flight, s (the vehicle flies straight from about 100 s to 746 s, then
/// manoeuvres).
const FLIGHT: f64 = 1500.0;

fn sim_config(duration: f64) -> SimConfig {
    let mut c = SimConfig::paper(duration, 7);
    c.ins_rate = 10.0;
    c.aid_rate = 10.0;
    c
}

/// Stamp of the first sample, ns.
fn t0() -> i64 {
    sim_config(1.0).start_ns
}

/// Stamp `s` seconds into the flight, ns.
fn at(s: f64) -> i64 {
    t0() + (s * 1e9).round() as i64
}

/// Seconds into the flight of a stamp.
fn secs(t: i64) -> f64 {
    (t - t0()) as f64 / 1e9
}

fn simulate(duration: f64) -> Vec<Input> {
    Simulator::new(sim_config(duration))
        .map(|e| e.input())
        .collect()
}

fn stamp(i: &Input) -> i64 {
    i.stamp_ns()
}

fn is_aid(i: &Input) -> bool {
    matches!(i, Input::Aid(_))
}

/// What a run produced.
struct Run {
    updates: Vec<Update>,
    events: Vec<Event>,
    counters: InputCounters,
    level: Level,
}

impl Run {
    /// Level changes as (s into the flight, channel, from, to).
    fn changes(&self) -> Vec<(f64, usize, Level, Level)> {
        self.events
            .iter()
            .filter_map(|e| match e {
                Event::LevelChanged {
                    stamp_ns,
                    channel,
                    from,
                    to,
                    ..
                } => Some((secs(*stamp_ns), *channel, *from, *to)),
                _ => None,
            })
            .collect()
    }

    fn rejections(&self) -> usize {
        self.events
            .iter()
            .filter(|e| matches!(e, Event::Rejected { .. }))
            .count()
    }

    fn resets(&self) -> Vec<(f64, f64)> {
        self.events
            .iter()
            .filter_map(|e| match e {
                Event::Reset { stamp_ns, jump_s } => Some((secs(*stamp_ns), *jump_s)),
                _ => None,
            })
            .collect()
    }

    /// The update at `t`, ns.
    fn at(&self, t: i64) -> &Update {
        let i = self
            .updates
            .binary_search_by_key(&t, |u| u.stamp_ns)
            .unwrap_or_else(|_| panic!("no update at {} s", secs(t)));
        &self.updates[i]
    }
}

fn run(inputs: &[Input]) -> Run {
    let mut est = Estimator::new(&EstimatorParams::paper());
    let mut updates = Vec::new();
    let mut events = Vec::new();
    for i in inputs {
        for e in est.push(*i) {
            if let Event::Update(u) = &e {
                updates.push(**u);
            }
            events.push(e);
        }
    }
    Run {
        updates,
        events,
        counters: *est.counters(),
        level: est.level(),
    }
}

/// The clean flight's inputs and run (shared; a shorter flight is a prefix of it).
fn clean() -> &'static (Vec<Input>, Run) {
    static C: OnceLock<(Vec<Input>, Run)> = OnceLock::new();
    C.get_or_init(|| {
        let inputs = simulate(FLIGHT);
        let r = run(&inputs);
        (inputs, r)
    })
}

fn clean_inputs() -> Vec<Input> {
    clean().0.clone()
}

fn clean_run() -> &'static Run {
    &clean().1
}

/// The first `seconds` of the clean flight.
fn prefix(seconds: f64) -> Vec<Input> {
    let end = at(seconds);
    clean()
        .0
        .iter()
        .filter(|i| stamp(i) <= end)
        .copied()
        .collect()
}

/// The bits of an update's channel outputs (Debug prints every f64 exactly).
fn bits(u: &Update) -> String {
    format!("{:?}", (u.stamp_ns, u.channels))
}

/// Every update before `t` is bit-identical to the clean run's.
fn assert_identical_before(r: &Run, t: i64) {
    let clean = clean_run();
    let n = r.updates.iter().take_while(|u| u.stamp_ns < t).count();
    assert!(n > 100, "{n} updates before the fault");
    for (a, b) in r.updates[..n].iter().zip(&clean.updates) {
        assert_eq!(bits(a), bits(b), "at {} s", secs(a.stamp_ns));
    }
}

/// Largest |x - x_clean| / sd_clean over the states of both channels at `t`.
fn distance(r: &Run, t: i64) -> f64 {
    let (a, b) = (r.at(t), clean_run().at(t));
    let mut d: f64 = 0.0;
    for c in 0..2 {
        for j in 0..4 {
            let sd = b.channels[c].covariance[5 * j].sqrt();
            d = d.max((a.channels[c].state[j] - b.channels[c].state[j]).abs() / sd);
        }
    }
    d
}

/// Every update from `t` on has the clean run's level.
fn assert_levels_as_clean_from(r: &Run, t: i64) {
    let clean = clean_run();
    let after: Vec<&Update> = r.updates.iter().filter(|u| u.stamp_ns >= t).collect();
    assert!(!after.is_empty());
    for u in after {
        assert_eq!(
            u.level,
            clean.at(u.stamp_ns).level,
            "at {} s",
            secs(u.stamp_ns)
        );
    }
}

fn without(inputs: &[Input], drop: impl Fn(&Input) -> bool) -> Vec<Input> {
    inputs.iter().filter(|i| !drop(i)).copied().collect()
}

/// Delivers `inputs` in the order of `stamp + delay(input)` (stable).
fn deliver(inputs: &[Input], delay: impl Fn(usize, &Input) -> i64) -> Vec<Input> {
    let mut v: Vec<(i64, Input)> = inputs
        .iter()
        .enumerate()
        .map(|(k, i)| (stamp(i) + delay(k, i), *i))
        .collect();
    v.sort_by_key(|e| e.0);
    v.into_iter().map(|e| e.1).collect()
}

fn stale_then_ok(stale: f64, ok: f64) -> Vec<(f64, usize, Level, Level)> {
    vec![
        (stale, 0, Level::Ok, Level::Stale),
        (stale, 1, Level::Ok, Level::Stale),
        (ok, 0, Level::Stale, Level::Ok),
        (ok, 1, Level::Stale, Level::Ok),
    ]
}

// ---------------------------------------------------------------------------------------
// 1. Aid dropout

#[test]
fn the_clean_flight_is_ok_throughout() {
    let c = clean_run();
    assert!(c.changes().is_empty(), "{:?}", c.changes());
    assert_eq!(c.rejections(), 0);
    assert_eq!(c.updates.len(), 15001);
    assert!(c.updates.iter().all(|u| u.level == Level::Ok));
}

#[test]
fn aid_dropout_10_s_is_stale_within_the_timeout_then_as_clean() {
    let input = without(&prefix(600.0), |i| {
        is_aid(i) && (at(200.0)..at(210.0)).contains(&stamp(i))
    });
    let r = run(&input);
    assert_identical_before(&r, at(200.0));
    // Last update 199.9 s; STALE at the first INS more than aid_timeout (2 s) later.
    assert_eq!(r.changes(), stale_then_ok(202.0, 210.0));
    assert_eq!(r.counters.gaps, 1);
    assert_eq!(r.counters.resets, 0);
    assert_eq!(r.rejections(), 0);
    assert_eq!(r.counters.aid.accepted, 6001 - 100);
    assert_levels_as_clean_from(&r, at(210.0));
    // The first update after the gap is predicted across 10.1 s and consistent.
    let u = r.at(at(210.0));
    for c in &u.channels {
        assert!(c.updated && (c.innovation / c.innovation_sigma).abs() < 3.0);
    }
    let d = distance(&r, at(600.0));
    assert!(d < 0.01, "{d} sd from the clean run at the end");
}

#[test]
fn aid_dropout_10_min_is_predicted_across() {
    let input = without(&clean_inputs(), |i| {
        is_aid(i) && (at(200.0)..at(800.0)).contains(&stamp(i))
    });
    let r = run(&input);
    assert_identical_before(&r, at(200.0));
    assert_eq!(r.changes(), stale_then_ok(202.0, 800.0));
    assert_eq!(r.counters.gaps, 1);
    assert_eq!(r.counters.resets, 0);
    assert_eq!(r.rejections(), 0);
    // Predicted across 600.1 s (a restart is only for more than a day): the covariance
    // grew, the innovation is consistent with it.
    let (before, after) = (r.at(at(199.9)), r.at(at(800.0)));
    for c in 0..2 {
        let (s0, s1) = (
            before.channels[c].innovation_sigma,
            after.channels[c].innovation_sigma,
        );
        assert!(s1 > 10.0 * s0, "sqrt(S) {s0} -> {s1} m/s");
        let o = &after.channels[c];
        assert!(o.updated && (o.innovation / o.innovation_sigma).abs() < 3.0);
    }
    // No false flag after the recovery: every update OK (as in the clean run), NIS
    // below the raise threshold, GLR below the mismatch threshold.
    assert_levels_as_clean_from(&r, at(800.0));
    for u in r.updates.iter().filter(|u| u.stamp_ns >= at(800.0)) {
        for c in &u.channels {
            assert!(!c.flags.model_mismatch && !c.flags.output_inconsistent);
            assert!(!c.flags.param_at_edge, "at {} s", secs(u.stamp_ns));
            assert!(c.nis_block < 27.86 && c.glr < 30.0);
        }
    }
    let d = distance(&r, at(FLIGHT));
    assert!(d < 0.1, "{d} sd from the clean run at the end");
}

// ---------------------------------------------------------------------------------------
// 2. INS dropout

#[test]
fn ins_dropout_rejects_the_unpaired_aids_as_ins_gap() {
    // 5 s without INS: the 50 aids in it wait (queue of 64), then are rejected.
    let input = without(&prefix(600.0), |i| {
        !is_aid(i) && (at(300.0)..at(305.0)).contains(&stamp(i))
    });
    let r = run(&input);
    assert_identical_before(&r, at(300.0));
    assert_eq!(r.counters.aid.ins_gap, 50);
    assert_eq!(r.counters.aid.rejected(), 50);
    assert_eq!(r.counters.ins.rejected(), 0);
    assert_eq!(r.counters.aid.accepted, 6001 - 50);
    assert_eq!(r.counters.gaps, 1);
    // Time goes on with the aid stamps: STALE 2 s after the last update (299.9 s).
    assert_eq!(r.changes(), stale_then_ok(302.0, 305.0));
    assert_levels_as_clean_from(&r, at(305.0));
    let d = distance(&r, at(600.0));
    assert!(d < 0.01, "{d} sd from the clean run at the end");

    // 10 s: 100 aids for a queue of 64; the 36 oldest overflow, every aid is counted once.
    let input = without(&prefix(600.0), |i| {
        !is_aid(i) && (at(300.0)..at(310.0)).contains(&stamp(i))
    });
    let r = run(&input);
    assert_eq!(r.counters.aid.overflow, 36);
    assert_eq!(r.counters.aid.ins_gap, 64);
    assert_eq!(r.counters.aid.accepted + r.counters.aid.rejected(), 6001);
    assert_eq!(r.changes(), stale_then_ok(302.0, 310.0));
    let d = distance(&r, at(600.0));
    assert!(d < 0.01, "{d} sd from the clean run at the end");
}

// ---------------------------------------------------------------------------------------
// 3. Stamp jumps

#[test]
fn a_bag_loop_resets_once_and_the_second_pass_is_a_fresh_run() {
    let pass = prefix(120.0);
    let mut looped = pass.clone();
    looped.extend(pass.iter().copied());
    let r = run(&looped);
    assert_eq!(r.counters.resets, 1);
    assert_eq!(r.resets(), vec![(0.0, 120.0)]);
    assert_eq!(r.rejections(), 0);
    assert_eq!(r.counters.aid.accepted, 2 * 1201);
    assert_eq!(r.updates.len(), 2 * 1201);
    let fresh = run(&pass);
    for (a, b) in r.updates[1201..].iter().zip(&fresh.updates) {
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!(r.changes(), fresh.changes());
}

/// The flight with every stamp from `from` s on moved forward by `by` ns.
fn clock_step(inputs: &[Input], from: f64, by: i64) -> Vec<Input> {
    inputs
        .iter()
        .map(|i| {
            let mut i = *i;
            if let Input::Ins(s) | Input::Aid(s) = &mut i
                && s.stamp_ns >= at(from)
            {
                s.stamp_ns += by;
            }
            i
        })
        .collect()
}

#[test]
fn a_clock_step_of_1_h_is_predicted_across() {
    let input = clock_step(&clean_inputs(), 300.0, 3600 * S);
    let r = run(&input);
    assert_identical_before(&r, at(300.0));
    assert_eq!(r.counters.gaps, 1);
    assert_eq!(r.counters.resets, 0);
    // STALE at the first INS after the step (no update for 3600 s), OK at the next aid.
    assert_eq!(r.changes(), stale_then_ok(3900.0, 3900.0));
    assert_eq!(r.rejections(), 0);
    // Predicted across 3600.1 s: the covariance grew, the innovation fits it.
    let (before, after) = (r.at(at(299.9)), r.at(at(3900.0)));
    for c in 0..2 {
        let (s0, s1) = (
            before.channels[c].innovation_sigma,
            after.channels[c].innovation_sigma,
        );
        assert!(s1 > 50.0 * s0, "sqrt(S) {s0} -> {s1} m/s");
        let o = &after.channels[c];
        assert!(o.updated && (o.innovation / o.innovation_sigma).abs() < 3.0);
    }
    // No false flag after it, and back to the clean run's estimates (shifted by 1 h).
    for u in r.updates.iter().filter(|u| u.stamp_ns >= at(3900.0)) {
        assert_eq!(u.level, Level::Ok, "at {} s", secs(u.stamp_ns));
    }
    let d: Vec<f64> = [600.0, 1000.0, FLIGHT]
        .iter()
        .map(|&t| {
            let (a, b) = (r.at(at(t + 3600.0)), clean_run().at(at(t)));
            let mut d: f64 = 0.0;
            for c in 0..2 {
                for j in 0..4 {
                    let sd = b.channels[c].covariance[5 * j].sqrt();
                    d = d.max((a.channels[c].state[j] - b.channels[c].state[j]).abs() / sd);
                }
            }
            d
        })
        .collect();
    assert!(
        d[0] < 1.0 && d[1] < d[0] && d[2] < d[1] && d[2] < 0.25,
        "{d:?}"
    );
}

#[test]
fn a_clock_step_of_2_days_restarts() {
    let input = clock_step(&prefix(600.0), 300.0, 2 * 86_400 * S);
    let r = run(&input);
    assert_identical_before(&r, at(300.0));
    assert_eq!(r.counters.resets, 1);
    assert_eq!(r.counters.gaps, 0);
    assert_eq!(r.rejections(), 0);
    assert_eq!(r.resets(), vec![(300.0 + 172_800.0, -172_800.1)]);
    // STALE at the first INS after the step, back to OK at the restart's first update.
    let t = 300.0 + 172_800.0;
    assert_eq!(r.changes(), stale_then_ok(t, t));
    // After the restart: what a fresh estimator makes of the rest of the flight.
    let rest: Vec<Input> = input
        .iter()
        .filter(|i| stamp(i) >= at(t))
        .copied()
        .collect();
    let fresh = run(&rest);
    let after: Vec<&Update> = r.updates.iter().filter(|u| u.stamp_ns >= at(t)).collect();
    assert_eq!(after.len(), fresh.updates.len());
    for (a, b) in after.iter().zip(&fresh.updates) {
        assert_eq!(bits(a), bits(b));
    }
    assert_eq!(r.level, Level::Ok);
}

// ---------------------------------------------------------------------------------------
// 4. Duplicates and reordering

#[test]
fn duplicates_are_counted_and_have_no_effect() {
    let clean = prefix(300.0);
    let mut input = Vec::new();
    for (k, i) in clean.iter().enumerate() {
        input.push(*i);
        if k % 7 == 0 {
            input.push(*i);
        }
    }
    let r = run(&input);
    let c = &r.counters;
    let dup_aid = clean.iter().step_by(7).filter(|i| is_aid(i)).count() as u64;
    let dup_ins = clean.len().div_ceil(7) as u64 - dup_aid;
    assert_eq!((c.ins.duplicate, c.aid.duplicate), (dup_ins, dup_aid));
    assert_eq!(c.ins.rejected() + c.aid.rejected(), dup_ins + dup_aid);
    assert_eq!(r.updates.len(), 3001);
    for (a, b) in r.updates.iter().zip(&clean_run().updates) {
        assert_eq!(bits(a), bits(b));
    }
    assert!(r.changes().is_empty());
}

#[test]
fn reordering_within_the_alignment_window_has_no_effect() {
    let clean = prefix(300.0);
    // Aid 1.5 s late (inside the 2 s INS buffer); INS pairs swapped (jitter).
    let input = deliver(&clean, |k, i| {
        if is_aid(i) {
            3 * S / 2
        } else if k % 4 == 0 {
            15 * S / 100
        } else {
            0
        }
    });
    assert_ne!(input, clean);
    let r = run(&input);
    assert_eq!(r.rejections(), 0);
    assert_eq!(r.updates.len(), 3001);
    for (a, b) in r.updates.iter().zip(&clean_run().updates) {
        assert_eq!(bits(a), bits(b));
    }
    assert!(r.changes().is_empty());
}

#[test]
fn reordering_beyond_the_alignment_window_is_counted() {
    let clean = prefix(300.0);
    // Every 50th INS sample 0.35 s late: older than the aid already used -> backwards.
    let late_ins = |k: usize, i: &Input| !is_aid(i) && k % 100 == 2;
    let input = deliver(&clean, |k, i| if late_ins(k, i) { 35 * S / 100 } else { 0 });
    let n = clean
        .iter()
        .enumerate()
        .filter(|(k, i)| late_ins(*k, i))
        .count() as u64;
    let r = run(&input);
    assert_eq!(r.counters.ins.backwards, n);
    assert_eq!(r.rejections() as u64, n);
    assert_eq!(r.counters.ins.accepted, 3001 - n);
    assert_eq!(r.updates.len(), 3001);
    // Those aids are interpolated across the missing INS sample instead: a small effect.
    let d = distance(&r, at(300.0));
    assert!(d > 0.0 && d < 0.01, "{d} sd from the clean run at the end");

    // One aid 0.5 s late: backwards.
    let late = at(150.0);
    let input = deliver(&clean, |_, i| {
        if is_aid(i) && stamp(i) == late {
            S / 2
        } else {
            0
        }
    });
    let r = run(&input);
    assert_eq!(r.counters.aid.backwards, 1);
    assert_eq!(r.rejections(), 1);
    assert_identical_before(&r, late);

    // One aid 1.5 s late: more than time_jump_reset (1 s) behind the newest stamp, so
    // it could be the start of a loop; it is held, the next sample on the old timeline
    // refutes the jump, and it is rejected as backwards: no reset, nothing else lost.
    let input = deliver(&clean, |_, i| {
        if is_aid(i) && stamp(i) == late {
            3 * S / 2
        } else {
            0
        }
    });
    let r = run(&input);
    assert!(r.resets().is_empty(), "{:?}", r.resets());
    assert_eq!(r.counters.resets, 0);
    assert_eq!(r.counters.aid.backwards, 1);
    assert_eq!(r.rejections(), 1);
    assert_eq!(r.counters.aid.accepted, 3000);
    assert_identical_before(&r, late);

    // A backlog of 0.5 s of samples (both inputs) delivered 3 s late, on top of a
    // normal stream: behind by more than time_jump_reset but spanning less than it: a
    // backlog, not a loop. Rejected (backwards or out of the buffer), no reset.
    let (b0, b1) = (at(200.0), at(200.5));
    let input = deliver(&clean, |_, i| {
        if (b0..b1).contains(&stamp(i)) {
            3 * S
        } else {
            0
        }
    });
    let r = run(&input);
    assert_eq!(r.counters.resets, 0);
    assert_eq!(r.rejections(), 10);
    assert_identical_before(&r, b0);

    // The whole aid stream 2.5 s late (beyond the 2 s INS buffer): out_of_buffer, STALE
    // from the timeout after the first input; only the aids still inside the buffer
    // when the INS ends (297.9 s on) are used.
    let input = deliver(&clean, |_, i| if is_aid(i) { 5 * S / 2 } else { 0 });
    let r = run(&input);
    assert_eq!(r.counters.aid.out_of_buffer, 2979);
    assert_eq!(r.counters.aid.accepted, 22);
    assert_eq!(r.rejections(), 2979);
    assert_eq!(r.counters.resets, 0);
    assert_eq!(r.changes(), stale_then_ok(2.1, 297.9));
}

// ---------------------------------------------------------------------------------------
// 5. Frozen aid

/// The flight with the aid repeating its sample at `from` s from then on.
fn frozen_from(from: f64) -> Vec<Input> {
    let mut input = clean_inputs();
    let mut held = None;
    for i in &mut input {
        if let Input::Aid(s) = i
            && s.stamp_ns >= at(from)
        {
            s.velocity = *held.get_or_insert(s.velocity);
        }
    }
    input
}

#[test]
fn a_frozen_aid_on_a_straight_leg_goes_stale_when_the_vehicle_manoeuvres() {
    // Frozen at 700 s on a straight leg: the held value is the truth (plus one noise
    // sample) until the vehicle manoeuvres at 746 s; from then on the aid is gated
    // (|nu| > 6 sqrt(S)) and the channels go STALE 2 s after their last update.
    let r = run(&frozen_from(700.0));
    assert_identical_before(&r, at(700.0));
    let first = r.events.iter().find_map(|e| match e {
        Event::Rejected {
            stamp_ns, reason, ..
        } => Some((secs(*stamp_ns), *reason)),
        _ => None,
    });
    assert_eq!(first, Some((746.2, RejectReason::Outlier)));
    let changes = r.changes();
    assert_eq!(
        changes[..2],
        [
            (748.2, 1, Level::Ok, Level::Stale),
            (748.3, 0, Level::Ok, Level::Stale)
        ]
    );
    // It stays STALE: no sample from 746.2 s on passes the gate on both channels (each
    // counted once as an outlier); the east one passes once, at 1151.0 s, by then with
    // the identification pulled to an edge of its grid by the frozen aid (WARN).
    assert_eq!(r.counters.aid.outlier, 7539);
    assert_eq!(r.counters.aid.accepted, 7462);
    assert_eq!(r.rejections(), 7539);
    assert_eq!(
        changes[2..],
        [
            (1151.0, 0, Level::Stale, Level::Warn),
            (1153.4, 0, Level::Warn, Level::Stale)
        ]
    );
    assert_eq!(r.level, Level::Stale);
}

#[test]
fn a_frozen_aid_in_a_manoeuvre_is_an_error_within_20_s() {
    // Frozen at 1000 s while the velocity changes slowly: the block NIS (10 s blocks)
    // raises output_inconsistent (ERROR) on the north channel at 1020 s, before the
    // innovations reach the gate (1128.5 s); STALE then follows.
    let r = run(&frozen_from(1000.0));
    assert_identical_before(&r, at(1000.0));
    let changes = r.changes();
    assert_eq!(changes[0], (1020.0, 1, Level::Ok, Level::Error));
    let u = r.at(at(1020.0));
    assert!(u.channels[1].flags.output_inconsistent && !u.channels[1].flags.model_mismatch);
    assert_eq!(
        changes[1..3],
        [
            (1130.5, 1, Level::Error, Level::Stale),
            (1130.6, 0, Level::Ok, Level::Stale)
        ]
    );
    assert_eq!(r.counters.aid.outlier, 3716);
    assert_eq!(r.rejections(), 3716);
    assert_eq!(r.level, Level::Stale);
}

// ---------------------------------------------------------------------------------------
// 6. Step outlier

/// Largest relative difference of the states (relative to max(|b|, sd_b)).
fn rel_diff(
    a: &ins_health::estimator::ChannelOutput,
    b: &ins_health::estimator::ChannelOutput,
) -> f64 {
    (0..4)
        .map(|j| {
            let sd = b.covariance[5 * j].sqrt();
            (a.state[j] - b.state[j]).abs() / b.state[j].abs().max(sd)
        })
        .fold(0.0, f64::max)
}

#[test]
fn a_100_m_s_step_outlier_is_gated_and_has_no_effect() {
    let clean = prefix(600.0);
    let t = at(300.3); // not an identification instant (every 10 s)
    let k = clean
        .iter()
        .position(|i| is_aid(i) && stamp(i) == t)
        .unwrap();
    // The clean flight without that sample: what gating it must amount to.
    let mut dropped = clean.clone();
    dropped.remove(k);
    let dropped = run(&dropped);
    for both in [false, true] {
        let mut input = clean.clone();
        if let Input::Aid(s) = &mut input[k] {
            s.velocity[0] += 100.0;
            if both {
                s.velocity[1] += 100.0;
            }
        }
        let r = run(&input);
        assert_identical_before(&r, t);
        assert_eq!(r.counters.aid.outlier, 1);
        assert_eq!(r.rejections(), 1);
        assert_eq!(r.counters.aid.accepted, 6000);
        assert!(r.changes().is_empty());
        assert_eq!(r.updates.len(), 6001);
        let u = r.at(t);
        assert!(
            !u.channels[0].updated
                && u.channels[0].innovation / u.channels[0].innovation_sigma < -500.0
        );
        assert_eq!(u.channels[1].updated, !both);
        // Every later estimate: the gated channel as without the sample, the other as
        // in the clean run, within 1e-7 relative: both thaw the frozen gains at that
        // step, and the cells freeze again 20 calm steps later at gains that may differ
        // within gain_freeze_tolerance (1e-8) of the changing exact gain.
        for u in r.updates.iter().filter(|u| u.stamp_ns > t) {
            let (c, d) = (clean_run().at(u.stamp_ns), dropped.at(u.stamp_ns));
            let e = rel_diff(&u.channels[0], &d.channels[0]);
            assert!(
                e < 1e-7,
                "east at {} s: {e} (both {both}); vs clean {}",
                secs(u.stamp_ns),
                rel_diff(&u.channels[0], &c.channels[0])
            );
            let other = if both { &d.channels[1] } else { &c.channels[1] };
            assert!(
                rel_diff(&u.channels[1], other) < 1e-7,
                "{}",
                rel_diff(&u.channels[1], other)
            );
            assert_eq!(u.level, c.level);
        }
        // And one sample fewer is no visible change: within 0.01 sd of the clean run.
        let d = distance(&r, at(600.0));
        assert!(d < 0.01, "{d}");
    }
}

// ---------------------------------------------------------------------------------------
// 7. Slow ramp in the aid velocity

/// Start of the ramp, s.
const RAMP_START: f64 = 600.0;

/// The flight `inputs` with the east aid velocity drifting at `rate` m/s^2 from
/// [`RAMP_START`] on.
fn ramp(inputs: &[Input], rate: f64) -> Vec<Input> {
    let t0 = at(RAMP_START);
    let mut v = inputs.to_vec();
    for i in &mut v {
        if let Input::Aid(s) = i
            && s.stamp_ns >= t0
        {
            s.velocity[0] += rate * ((s.stamp_ns - t0) as f64 / 1e9);
        }
    }
    v
}

/// What a ramp did to the east channel.
#[derive(Debug)]
struct RampOutcome {
    /// First level change of the east channel after the ramp start: (s after the
    /// start, level, flags at that update).
    flagged: Option<(f64, Level, String)>,
    /// Gated samples.
    outliers: u64,
    /// End of flight, east, (x - x_clean) / sd_clean for [dV, delta, da, dw].
    shift: [f64; 4],
    /// Identified sigma_w at the end, deg/h, and the clean run's.
    sigma_w: (f64, f64),
}

fn ramp_outcome(r: &Run, clean: &Run) -> RampOutcome {
    let flagged = r.events.iter().find_map(|e| match e {
        Event::LevelChanged {
            stamp_ns,
            channel: 0,
            to,
            ..
        } if *stamp_ns >= at(RAMP_START) => {
            let f = r
                .updates
                .iter()
                .rev()
                .find(|u| u.stamp_ns <= *stamp_ns)
                .map(|u| u.channels[0].flags)
                .unwrap_or_default();
            let names = [
                (f.model_mismatch, "mismatch"),
                (f.output_inconsistent, "inconsistent"),
                (f.param_at_edge, "edge"),
                (f.stale, "stale"),
            ];
            let names: Vec<&str> = names.iter().filter(|n| n.0).map(|n| n.1).collect();
            Some((secs(*stamp_ns) - RAMP_START, *to, names.join("+")))
        }
        _ => None,
    });
    let (a, b) = (r.updates.last().unwrap(), clean.updates.last().unwrap());
    assert_eq!(a.stamp_ns, b.stamp_ns);
    let (a, b) = (&a.channels[0], &b.channels[0]);
    let shift = std::array::from_fn(|j| (a.state[j] - b.state[j]) / b.covariance[5 * j].sqrt());
    let dph = ins_health::units::DEG_PER_HOUR;
    RampOutcome {
        flagged,
        outliers: r.counters.aid.outlier,
        shift,
        sigma_w: (a.identification.sigma / dph, b.identification.sigma / dph),
    }
}

#[test]
fn a_fast_aid_ramp_is_flagged_a_slow_one_is_absorbed() {
    let clean = clean_run();
    // 1e-2 m/s^2 (twice the threshold the sweep finds): model mismatch (WARN) 14.2 s (the windowed GLR)
    // into the ramp, 0.16 m/s of drift; nothing gated.
    let r = run(&ramp(&clean_inputs(), 1e-2));
    assert_identical_before(&r, at(RAMP_START));
    let o = ramp_outcome(&r, clean);
    let (t, level, flags) = o.flagged.clone().expect("flagged");
    assert!((t - 14.2).abs() < 1e-6, "{o:?}");
    assert_eq!((level, flags.as_str()), (Level::Warn, "mismatch"));
    assert_eq!(o.outliers, 0);
    // 1e-4 m/s^2 (30 times below it): never flagged, nothing gated: absorbed as INS
    // velocity error (the dV estimate follows the aid's 0.09 m/s), not as an
    // accelerometer error.
    let r = run(&ramp(&clean_inputs(), 1e-4));
    let o = ramp_outcome(&r, clean);
    assert!(o.flagged.is_none() && o.outliers == 0, "{o:?}");
    assert_levels_as_clean_from(&r, at(RAMP_START));
    let (a, b) = (r.updates.last().unwrap(), clean.updates.last().unwrap());
    let followed = a.channels[0].state[0] - b.channels[0].state[0];
    let drift = 1e-4 * (FLIGHT - RAMP_START);
    assert!(
        (followed + drift).abs() < 0.1 * drift,
        "{followed} vs {drift}"
    );
    assert!(o.shift[2].abs() < 0.01, "{o:?}");
}

/// The ramp-rate sweep on 2 h of flight (prints the table).
#[test]
#[ignore = "long: run in release"]
fn ramp_rate_sweep() {
    let base = simulate(7200.0);
    let clean = run(&base);
    assert!(clean.changes().is_empty(), "{:?}", clean.changes());
    let rates: Vec<f64> = (0..=16)
        .map(|k| 1e-6 * 10f64.powf(k as f64 / 4.0))
        .collect();
    println!("ramp of the east aid velocity from {RAMP_START} s, 2 h flight");
    println!(
        "rate m/s^2 | flagged after s | level | flags | drift at flag m/s | gated | end shift dV delta da dw (sd) | sigma_w deg/h (clean)"
    );
    let mut flagged = Vec::new();
    for &rate in &rates {
        let o = ramp_outcome(&run(&ramp(&base, rate)), &clean);
        let f = match &o.flagged {
            Some((t, l, names)) => format!("{t:8.1} | {l} | {names} | {:.3}", rate * t),
            None => "       - | - | - | -".to_string(),
        };
        println!(
            "{rate:9.2e} | {f} | {} | {:+.2} {:+.2} {:+.2} {:+.2} | {:.3} ({:.3})",
            o.outliers, o.shift[0], o.shift[1], o.shift[2], o.shift[3], o.sigma_w.0, o.sigma_w.1
        );
        flagged.push(o.flagged.is_some());
    }
    // Monotone: once flagged at some rate, flagged at every larger one.
    let first = flagged
        .iter()
        .position(|&f| f)
        .expect("the largest rate is flagged");
    assert!(flagged[first..].iter().all(|&f| f), "{flagged:?}");
    assert!(!flagged[0] && flagged[flagged.len() - 1]);
}

// ---------------------------------------------------------------------------------------
// Through a bag and `replay`

fn bare(path: PathBuf) -> BagOutput {
    BagOutput {
        path,
        compression: Compression::Zstd,
        layout: Layout::Bare,
    }
}

/// The clean flight's first `seconds` as a bag (the simulator's topics and messages).
fn clean_bag(dir: &Path, seconds: f64) -> PathBuf {
    let path = dir.join("clean.mcap");
    simulate::simulate(&SimulateOptions {
        sim: sim_config(seconds),
        params: Params::paper(),
        output: bare(path.clone()),
    })
    .unwrap();
    path
}

/// Rewrites `bag` into `out`: every message replaced by what `fault` returns for it
/// (topic, log time, payload), topics copied.
fn inject(
    bag: &Path,
    out: &Path,
    mut fault: impl FnMut(&ins_health::bag::BagMessage) -> Vec<(u64, Vec<u8>)>,
) -> PathBuf {
    let reader = BagReader::open(bag).unwrap();
    let mut w = BagWriter::create(
        out,
        Options {
            layout: Layout::Bare,
            ..Options::default()
        },
    )
    .unwrap();
    let mut ids = std::collections::HashMap::new();
    for t in reader.topics() {
        let id = w.copy_topic(t).unwrap();
        ids.insert(t.name.clone(), id);
    }
    for m in reader.messages() {
        for (log_time, data) in fault(m) {
            w.write(ids[&*m.topic], log_time, log_time, &data).unwrap();
        }
    }
    w.finish().unwrap();
    out.to_path_buf()
}

/// Replays `bag`; the summary and the `/ins_health/state` messages written.
fn replay_states(bag: &Path, out: &Path) -> (ReplaySummary, Vec<InsHealth>) {
    let summary = replay::replay(
        bag,
        &ReplayOptions {
            params: Params::paper(),
            output: bare(out.to_path_buf()),
            progress: false,
            with_nominal: false,
        },
    )
    .unwrap();
    let states = BagReader::open(out)
        .unwrap()
        .messages()
        .iter()
        .filter(|m| &*m.topic == ins_health::topics::STATE_IN_BAG)
        .map(|m| InsHealth::from_cdr(&m.data).unwrap())
        .collect();
    (summary, states)
}

/// A state message without its counters (they run on across a reset).
fn state_bits(h: &InsHealth) -> String {
    format!("{:?}", (&h.header, h.level, &h.message, &h.channels))
}

#[test]
fn replay_of_a_looping_bag_resets_once_and_repeats_the_first_pass() {
    let dir = scratch("loop");
    let clean = clean_bag(&dir, 60.0);
    let pass_ns = 60_100_000_000u64;
    // The bag played twice and recorded: log times go on, header stamps start over.
    let looped = inject(&clean, &dir.join("looped.mcap"), |m| {
        (0..2)
            .map(|k| (m.log_time + k * pass_ns, m.data.clone()))
            .collect()
    });
    let (s, states) = replay_states(&looped, &dir.join("out.mcap"));
    assert_eq!(s.counters.resets, 1);
    assert_eq!(s.counters.aid.accepted, 2 * 601);
    assert_eq!(s.counters.aid.rejected() + s.counters.ins.rejected(), 0);
    assert_eq!(s.states, 2 * 601);
    assert!(s.level_changes.is_empty(), "{:?}", s.level_changes);
    assert_eq!(states.len(), 2 * 601);
    for (a, b) in states[601..].iter().zip(&states[..601]) {
        assert_eq!(state_bits(a), state_bits(b));
    }
    assert_eq!(states.last().unwrap().inputs.resets, 1);
    assert_eq!(states[600].inputs.resets, 0);
}

#[test]
fn replay_of_an_ins_dropout_with_duplicated_aid() {
    let dir = scratch("ins-dropout");
    let clean = clean_bag(&dir, 120.0);
    let start = u64::try_from(t0()).unwrap();
    let dropout = start + 60_000_000_000..start + 65_000_000_000;
    let faulty = inject(&clean, &dir.join("faulty.mcap"), |m| {
        let one = vec![(m.log_time, m.data.clone())];
        match &*m.topic {
            "/ins/velocity" if dropout.contains(&m.log_time) => vec![],
            "/aid/velocity" => [one.clone(), one].concat(),
            _ => one,
        }
    });
    let (s, states) = replay_states(&faulty, &dir.join("out.mcap"));
    let (cs, clean_states) = replay_states(&clean, &dir.join("clean-out.mcap"));
    assert!(cs.level_changes.is_empty());
    let c = &s.counters;
    assert_eq!(c.aid.ins_gap, 50);
    assert_eq!(c.aid.duplicate, 1201);
    assert_eq!(c.aid.rejected(), 50 + 1201);
    assert_eq!(c.aid.accepted, 1201 - 50);
    assert_eq!(c.ins.accepted, 1201 - 50);
    assert_eq!((c.gaps, c.resets), (1, 0));
    assert_eq!(s.states, 1201 - 50);
    let changes: Vec<(f64, &str, Level, Level)> = s
        .level_changes
        .iter()
        .map(|l| (l.t_s, l.channel, l.from, l.to))
        .collect();
    assert_eq!(
        changes,
        [
            (62.0, "east", Level::Ok, Level::Stale),
            (62.0, "north", Level::Ok, Level::Stale),
            (65.0, "east", Level::Stale, Level::Ok),
            (65.0, "north", Level::Stale, Level::Ok),
        ]
    );
    // Before the dropout the states are the clean replay's, bit for bit.
    for (a, b) in states[..600].iter().zip(&clean_states) {
        assert_eq!(format!("{:?}", a.channels), format!("{:?}", b.channels));
    }
    let last = states.last().unwrap();
    assert_eq!(last.inputs.aid.ins_gap, 50);
    assert_eq!(last.level, InsHealth::OK);
    assert!(s.channels.iter().all(|ch| ch.level == Level::Ok));
}
