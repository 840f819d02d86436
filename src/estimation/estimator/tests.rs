//! Tests of the two-channel estimator: alignment through to updates, rejections,
//! resets, gaps and bounded memory.

use super::*;
use crate::estimation::params::Frame;

const MS: i64 = 1_000_000;
const T0: i64 = 1_000_000_000_000;

fn sample(stamp_ns: i64, v: [f64; 3]) -> VelocitySample {
    VelocitySample {
        stamp_ns,
        velocity: v,
        frame: Frame::Enu,
        variance: None,
    }
}

fn ins(t: i64, v: [f64; 3]) -> Input {
    Input::Ins(sample(t, v))
}

fn aid(t: i64, v: [f64; 3]) -> Input {
    Input::Aid(sample(t, v))
}

fn updates(events: &[Event]) -> Vec<&Update> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Update(u) => Some(&**u),
            _ => None,
        })
        .collect()
}

fn rejections(events: &[Event]) -> Vec<(Source, RejectReason)> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Rejected { source, reason, .. } => Some((*source, *reason)),
            _ => None,
        })
        .collect()
}

/// Feeds INS at 50 Hz and aid at 10 Hz for `seconds` from `start`; returns events.
fn feed(est: &mut Estimator, start: i64, seconds: i64) -> Vec<Event> {
    let mut out = Vec::new();
    for k in 0..seconds * 50 {
        let t = start + k * 20 * MS;
        out.extend(est.push(ins(t, [100.0, 50.0, 1.0])));
        if k % 5 == 0 {
            out.extend(est.push(aid(t, [100.0, 50.0, 1.0])));
        }
    }
    out
}

#[test]
fn aligned_inputs_update_at_every_aid_sample() {
    let mut est = Estimator::new(&EstimatorParams::paper());
    let ev = feed(&mut est, T0, 10);
    let u = updates(&ev);
    assert_eq!(u.len(), 100);
    assert!(rejections(&ev).is_empty());
    assert_eq!(est.counters().ins.accepted, 500);
    assert_eq!(est.counters().aid.accepted, 100);
    assert!(u.iter().all(|u| u.level == Level::Ok));
    assert!(u.iter().all(|u| u.channels[0].observation == 0.0));
}

#[test]
fn ins_is_interpolated_at_the_aid_stamp() {
    let mut est = Estimator::new(&EstimatorParams::paper());
    est.push(ins(T0, [10.0, 20.0, 0.0]));
    // The aid waits until the INS covers its stamp.
    assert!(updates(&est.push(aid(T0 + 5 * MS, [10.0, 20.0, 0.0]))).is_empty());
    let ev = est.push(ins(T0 + 20 * MS, [12.0, 24.0, 0.0]));
    let u = updates(&ev);
    assert_eq!(u.len(), 1);
    // 1/4 of the way: 10.5 and 21.
    assert!((u[0].channels[0].observation - 0.5).abs() < 1e-12);
    assert!((u[0].channels[1].observation - 1.0).abs() < 1e-12);
}

#[test]
fn ned_input_is_converted_to_enu() {
    let s = VelocitySample {
        stamp_ns: 0,
        velocity: [1.0, 2.0, 3.0],
        frame: Frame::Ned,
        variance: Some([0.04, 0.09]),
    };
    assert_eq!(s.east_north(), [2.0, 1.0]);
    assert_eq!(s.east_north_variance(), Some([0.09, 0.04]));
    let bad = VelocitySample {
        variance: Some([-1.0, 0.1]),
        ..s
    };
    assert_eq!(bad.east_north_variance(), None);
}

#[test]
fn a_valid_input_covariance_is_the_aid_noise() {
    let mut est = Estimator::new(&EstimatorParams::paper());
    est.push(ins(T0, [0.0; 3]));
    let ev = est.push(Input::Aid(VelocitySample {
        variance: Some([0.25, 0.04]),
        ..sample(T0, [0.0; 3])
    }));
    let u = updates(&ev);
    assert_eq!(u[0].channels[0].observation_variance, 0.25);
    assert_eq!(u[0].channels[1].observation_variance, 0.04);
    // Different noise per channel: the channels stop sharing covariances.
    assert!(!est.channels_share_covariance());
    let ev = est.push(aid(T0 + 100 * MS, [0.0; 3]));
    assert!(updates(&ev).is_empty(), "waits for INS");
}

#[test]
fn every_rejection_reason_is_counted_and_reported() {
    let p = EstimatorParams {
        max_pending_aid: 4,
        ..EstimatorParams::paper()
    };
    let mut est = Estimator::new(&p);
    feed(&mut est, T0, 2);
    let t = T0 + 2000 * MS;
    let check = |ev: Vec<Event>, want: (Source, RejectReason)| {
        assert_eq!(rejections(&ev), vec![want]);
    };
    // Non-finite values, either input.
    check(
        est.push(ins(t, [f64::NAN, 0.0, 0.0])),
        (Source::Ins, RejectReason::NonFinite),
    );
    check(
        est.push(aid(t, [0.0, f64::INFINITY, 0.0])),
        (Source::Aid, RejectReason::NonFinite),
    );
    check(
        est.push(ins(t, [1e300, 0.0, 0.0])),
        (Source::Ins, RejectReason::NonFinite),
    );
    // Duplicates.
    let last_ins = T0 + 1980 * MS;
    check(
        est.push(ins(last_ins, [100.0, 50.0, 1.0])),
        (Source::Ins, RejectReason::Duplicate),
    );
    let last_aid = T0 + 1900 * MS;
    check(
        est.push(aid(last_aid, [100.0, 50.0, 1.0])),
        (Source::Aid, RejectReason::Duplicate),
    );
    // Backwards by less than the reset jump.
    check(
        est.push(aid(last_aid - 300 * MS, [0.0; 3])),
        (Source::Aid, RejectReason::Backwards),
    );
    check(
        est.push(ins(last_aid - 10 * MS, [0.0; 3])),
        (Source::Ins, RejectReason::Backwards),
    );
    // An INS sample older than the newest but newer than the last aid is used.
    assert!(rejections(&est.push(ins(T0 + 1950 * MS, [100.0, 50.0, 1.0]))).is_empty());
    // Outlier beyond the gate.
    est.push(ins(t, [100.0, 50.0, 1.0]));
    check(
        est.push(aid(t, [0.0, 50.0, 1.0])),
        (Source::Aid, RejectReason::Outlier),
    );
    // Across an INS gap: the next INS is 1 s later (> ins_max_gap 0.5 s).
    est.push(aid(t + 500 * MS, [100.0, 50.0, 1.0]));
    check(
        est.push(ins(t + 1000 * MS, [100.0, 50.0, 1.0])),
        (Source::Aid, RejectReason::InsGap),
    );
    // Overflow: aid far ahead of the INS fills the queue of 4.
    let ahead = t + 10_000 * MS;
    for k in 0..4 {
        assert!(rejections(&est.push(aid(ahead + k * 100 * MS, [0.0; 3]))).is_empty());
    }
    check(
        est.push(aid(ahead + 400 * MS, [0.0; 3])),
        (Source::Aid, RejectReason::Overflow),
    );
    // Out of buffer: INS jumps ahead past the waiting aids' stamps... they are then
    // older than the buffer's start.
    let ev = est.push(ins(ahead + 3000 * MS, [100.0, 50.0, 1.0]));
    let r = rejections(&ev);
    assert_eq!(r.len(), 4, "{r:?}");
    assert!(r.iter().all(|&x| x == (Source::Aid, RejectReason::InsGap)));
    let mut est2 = Estimator::new(&p);
    est2.push(ins(T0 + 1000 * MS, [0.0; 3]));
    check(
        est2.push(aid(T0, [0.0; 3])),
        (Source::Aid, RejectReason::OutOfBuffer),
    );
    // Decode errors are counted for the adapters.
    est.count_decode_error(Source::Ins);
    let c = est.counters();
    assert_eq!(c.ins.non_finite, 2);
    assert_eq!(c.aid.non_finite, 1);
    assert_eq!(c.ins.duplicate, 1);
    assert_eq!(c.aid.duplicate, 1);
    assert_eq!(c.aid.backwards, 1);
    assert_eq!(c.ins.backwards, 1);
    assert_eq!(c.aid.outlier, 1);
    assert_eq!(c.aid.ins_gap, 5);
    assert_eq!(c.aid.overflow, 1);
    assert_eq!(c.ins.decode_error, 1);
    assert_eq!(est2.counters().aid.out_of_buffer, 1);
}

#[test]
fn a_large_backward_jump_resets_to_a_fresh_estimator() {
    let mut est = Estimator::new(&EstimatorParams::paper());
    feed(&mut est, T0, 60);
    let ev = feed(&mut est, T0 - 3_600_000 * MS, 60);
    assert!(matches!(ev[0], Event::Reset { jump_s, .. } if (jump_s - 3660.0).abs() < 1.0));
    assert_eq!(est.counters().resets, 1);
    // After the reset it behaves exactly as a fresh estimator on the same input.
    let mut fresh = Estimator::new(&EstimatorParams::paper());
    let a = updates(&ev).last().map(|u| u.channels);
    let b = updates(&feed(&mut fresh, T0 - 3_600_000 * MS, 60))
        .last()
        .map(|u| u.channels);
    assert_eq!(a, b);
}

#[test]
fn gaps_are_predicted_across_and_go_stale_after_the_timeout() {
    let mut est = Estimator::new(&EstimatorParams::paper());
    feed(&mut est, T0, 10);
    // INS continues without aid: STALE once 2 s have passed.
    let mut changes = Vec::new();
    for k in 0..200 {
        let t = T0 + 10_000 * MS + k * 20 * MS;
        for e in est.push(ins(t, [100.0, 50.0, 1.0])) {
            if let Event::LevelChanged { stamp_ns, to, .. } = e {
                changes.push((stamp_ns, to));
            }
        }
    }
    assert_eq!(changes.len(), 2);
    assert!(changes.iter().all(|&(_, to)| to == Level::Stale));
    let stale_after = ns_to_s(changes[0].0 - (T0 + 9_900 * MS));
    assert!(stale_after > 2.0 && stale_after <= 2.03, "{stale_after}");
    // The aid comes back: one update predicted across the 4 s gap, level back.
    let t = T0 + 14_000 * MS;
    est.push(ins(t, [100.0, 50.0, 1.0]));
    let ev = est.push(aid(t, [100.0, 50.0, 1.0]));
    assert_eq!(updates(&ev).len(), 1);
    assert_eq!(est.counters().gaps, 1);
    assert_eq!(est.level(), Level::Ok);
    // With no input at all, the node's timer makes it stale.
    assert!(
        !est.tick(t + 1_000 * MS)
            .iter()
            .any(|e| matches!(e, Event::LevelChanged { .. }))
    );
    assert_eq!(est.tick(t + 2_100 * MS).len(), 2);
    assert_eq!(est.level(), Level::Stale);
}

/// A restart (a gap of more than a day) after STALE reports the way back to OK: the
/// fresh channels used to start at OK silently, leaving STALE as the last change.
#[test]
fn a_restart_reports_the_way_back_from_stale() {
    let mut est = Estimator::new(&EstimatorParams::paper());
    feed(&mut est, T0, 10);
    let ev = feed(&mut est, T0 + 2 * MAX_PREDICTION_NS, 1);
    let changes: Vec<(Level, Level)> = ev
        .iter()
        .filter_map(|e| match e {
            Event::LevelChanged { from, to, .. } => Some((*from, *to)),
            _ => None,
        })
        .collect();
    assert_eq!(
        changes,
        [
            (Level::Ok, Level::Stale),
            (Level::Ok, Level::Stale),
            (Level::Stale, Level::Ok),
            (Level::Stale, Level::Ok)
        ]
    );
    assert_eq!(est.counters().resets, 1);
    assert_eq!(est.level(), Level::Ok);
    // And a reset on a backward jump after STALE.
    est.tick(T0 + 2 * MAX_PREDICTION_NS + 10_000 * MS);
    assert_eq!(est.level(), Level::Stale);
    // One sample back is held (it could be a late message): no reset yet.
    assert!(est.push(ins(T0, [0.0; 3])).is_empty());
    assert!(est.push(ins(T0 + 500 * MS, [0.0; 3])).is_empty());
    assert_eq!(est.waiting(), (2, 0));
    // Samples behind spanning time_jump_reset confirm the jump.
    let ev = est.push(ins(T0 + 1_000 * MS, [0.0; 3]));
    assert!(matches!(ev[0], Event::Reset { .. }), "{ev:?}");
    assert_eq!(est.waiting(), (0, 0));
    assert_eq!(est.buffered().0, 3, "the held samples are used");
    assert!(ev[1..].iter().all(|e| matches!(
        e,
        Event::LevelChanged {
            from: Level::Stale,
            to: Level::Ok,
            ..
        }
    )));
    assert_eq!(ev.len(), 3);
    assert_eq!(est.level(), Level::Ok);
}

#[test]
fn memory_is_bounded_whatever_the_input() {
    let mut est = Estimator::new(&EstimatorParams::paper());
    // 100 kHz INS for 3 s: the buffer keeps 2 s by time but never more than the cap.
    for k in 0..300_000 {
        est.push(ins(T0 + k * 10_000, [0.0; 3]));
    }
    assert!(est.buffered().0 <= MAX_INS_SAMPLES);
    // Aid without INS coverage: the queue stays at its limit.
    for k in 0..10_000 {
        est.push(aid(T0 + 10_000 * MS + k * MS, [0.0; 3]));
    }
    let max_pending = EstimatorParams::paper().max_pending_aid;
    assert_eq!(est.buffered().1, max_pending);
    assert_eq!(est.counters().aid.overflow, 10_000 - max_pending as u64);
}

/// The coupled model's aid samples in the open update period are waiting (not yet
/// accepted); a restart of the filters drops them counted (`out_of_buffer`), so every
/// aid sample stays counted: here a reset and a day's gap (a confirmed backward jump
/// takes the same path).
#[test]
fn aid_samples_in_the_open_coupled_period_are_waiting_and_counted_when_dropped() {
    let p = EstimatorParams {
        site_latitude: Some(0.9),
        tau_w_cells: 3,
        sigma_w_cells: 3,
        ..EstimatorParams::default()
    };
    let counted = |est: &Estimator, pushed: u64| {
        let c = est.counters().aid;
        assert_eq!(c.accepted + c.rejected() + est.waiting().1 as u64, pushed);
    };
    // 2 s of aid at 10 Hz (two 1 s periods, closed), then 2.1 and 2.2 s: a third
    // period open.
    let two_periods_and_an_open_one = |est: &mut Estimator| {
        feed(est, T0, 2);
        for k in 0..=25 {
            est.push(ins(T0 + 2_000 * MS + k * 20 * MS, [100.0, 50.0, 1.0]));
        }
        est.push(aid(T0 + 2_100 * MS, [100.0, 50.0, 1.0]));
        est.push(aid(T0 + 2_200 * MS, [100.0, 50.0, 1.0]));
    };
    let mut est = Estimator::new(&p);
    two_periods_and_an_open_one(&mut est);
    let held = est.waiting().1;
    assert!(held > 0, "an open period");
    counted(&est, 22);
    est.reset();
    assert_eq!(est.waiting(), (0, 0));
    assert_eq!(est.counters().aid.out_of_buffer, held as u64);
    counted(&est, 22);
    // A day's gap restarts the filters: the open period's samples are dropped counted.
    two_periods_and_an_open_one(&mut est);
    let held = est.waiting().1 as u64;
    let before = est.counters().aid.out_of_buffer;
    let later = T0 + 2 * 86_400_000 * MS;
    est.push(ins(later, [100.0, 50.0, 1.0]));
    est.push(aid(later, [100.0, 50.0, 1.0]));
    assert!(held > 0);
    assert_eq!(est.counters().aid.out_of_buffer, before + held);
    counted(&est, 22 + 22 + 1);
}
