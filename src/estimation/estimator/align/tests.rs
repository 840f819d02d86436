//! Tests of the input alignment.

use super::*;
use crate::estimation::estimator::QUATERNION_NORM_TOLERANCE;
use crate::estimation::params::Frame;

const MS: i64 = 1_000_000;
const T0: i64 = 1_000_000_000_000;

fn sample(stamp_ns: i64, v: f64) -> VelocitySample {
    VelocitySample {
        stamp_ns,
        velocity: [v, 2.0 * v, 0.0],
        frame: Frame::Enu,
        variance: None,
    }
}

fn push(a: &mut Aligner, input: Input) -> Vec<Step> {
    let mut out = Vec::new();
    a.push(input, &mut out);
    out
}

fn pairs(steps: &[Step]) -> Vec<(i64, [f64; 2])> {
    steps
        .iter()
        .filter_map(|s| match s {
            Step::Pair(p) => Some((p.aid.stamp_ns, [p.ins[0], p.ins[1]])),
            _ => None,
        })
        .collect()
}

fn rejected(steps: &[Step]) -> Vec<(Source, RejectReason)> {
    steps
        .iter()
        .filter_map(|s| match s {
            Step::Rejected { source, reason, .. } => Some((*source, *reason)),
            _ => None,
        })
        .collect()
}

/// An aid sample waits for the INS to pass its stamp, then pairs with the velocity
/// interpolated there; the steps come in the order the estimator must apply them.
#[test]
fn an_aid_waits_for_the_ins_and_pairs_interpolated() {
    let mut a = Aligner::new(&EstimatorParams::paper());
    assert_eq!(
        push(&mut a, Input::Ins(sample(T0, 10.0))),
        [Step::Accepted(Source::Ins), Step::Time(T0)]
    );
    let s = push(&mut a, Input::Aid(sample(T0 + 5 * MS, 0.0)));
    assert_eq!(s, [Step::Time(T0 + 5 * MS)]);
    assert_eq!(a.waiting(), (0, 1));
    let s = push(&mut a, Input::Ins(sample(T0 + 20 * MS, 12.0)));
    assert_eq!(s[0], Step::Accepted(Source::Ins));
    assert_eq!(pairs(&s), [(T0 + 5 * MS, [10.5, 21.0])]);
    assert_eq!(s.last(), Some(&Step::Time(T0 + 20 * MS)));
    assert_eq!(a.waiting(), (0, 0));
}

/// Late INS samples are inserted where they belong until an aid has used the time.
#[test]
fn out_of_order_ins_is_inserted_until_an_aid_used_the_time() {
    let mut a = Aligner::new(&EstimatorParams::paper());
    push(&mut a, Input::Ins(sample(T0, 0.0)));
    push(&mut a, Input::Ins(sample(T0 + 40 * MS, 4.0)));
    // Between the two, before any aid: inserted.
    let s = push(&mut a, Input::Ins(sample(T0 + 20 * MS, 100.0)));
    assert_eq!(s[0], Step::Accepted(Source::Ins));
    let s = push(&mut a, Input::Aid(sample(T0 + 30 * MS, 0.0)));
    assert_eq!(pairs(&s), [(T0 + 30 * MS, [52.0, 104.0])]);
    // Now older than the last aid: backwards.
    let s = push(&mut a, Input::Ins(sample(T0 + 25 * MS, 0.0)));
    assert_eq!(rejected(&s), [(Source::Ins, RejectReason::Backwards)]);
    let s = push(&mut a, Input::Ins(sample(T0 + 20 * MS, 0.0)));
    assert_eq!(rejected(&s), [(Source::Ins, RejectReason::Backwards)]);
}

/// One late message is rejected without a reset; a timeline that really went back
/// (samples behind spanning `time_jump_reset`) resets and is then aligned afresh.
#[test]
fn a_late_message_is_rejected_and_a_real_jump_resets() {
    let mut a = Aligner::new(&EstimatorParams::paper());
    for k in 0..100 {
        push(&mut a, Input::Ins(sample(T0 + k * 20 * MS, 1.0)));
    }
    let late = push(&mut a, Input::Ins(sample(T0 - 5_000 * MS, 1.0)));
    assert!(late.is_empty(), "held, not yet judged: {late:?}");
    assert_eq!(a.waiting(), (1, 0));
    let s = push(&mut a, Input::Ins(sample(T0 + 2_000 * MS, 1.0)));
    assert_eq!(rejected(&s), [(Source::Ins, RejectReason::Backwards)]);
    assert_eq!(s[1], Step::Accepted(Source::Ins));
    // A loop: one hour back, for longer than time_jump_reset.
    let back = T0 - 3_600_000 * MS;
    push(&mut a, Input::Aid(sample(T0 + 2_010 * MS, 0.0)));
    let mut steps = Vec::new();
    for k in 0..=50 {
        a.push(Input::Ins(sample(back + k * 20 * MS, 3.0)), &mut steps);
    }
    let resets: Vec<&Step> = steps
        .iter()
        .filter(|s| matches!(s, Step::Reset { .. }))
        .collect();
    assert_eq!(resets.len(), 1, "{steps:?}");
    assert!(matches!(
        resets[0],
        Step::Reset { stamp_ns, dropped_aid: 1, jump_s }
            if *stamp_ns == back && (*jump_s - 3602.0).abs() < 0.1
    ));
    // Every held sample is used on the new timeline.
    let accepted = steps
        .iter()
        .filter(|s| **s == Step::Accepted(Source::Ins))
        .count();
    assert_eq!(accepted, 51);
    assert_eq!(a.buffered(), (51, 0));
}

/// An aid across an INS gap, outside the buffer, or beyond the queue is rejected;
/// nothing is lost silently.
#[test]
fn gaps_buffer_and_queue_limits() {
    let p = EstimatorParams {
        max_pending_aid: 2,
        ..EstimatorParams::paper()
    };
    let mut a = Aligner::new(&p);
    push(&mut a, Input::Ins(sample(T0, 0.0)));
    push(&mut a, Input::Aid(sample(T0 + 100 * MS, 0.0)));
    let s = push(&mut a, Input::Ins(sample(T0 + 1_000 * MS, 0.0)));
    assert_eq!(rejected(&s), [(Source::Aid, RejectReason::InsGap)]);
    for k in 0..3 {
        let s = push(&mut a, Input::Aid(sample(T0 + (5_000 + k) * MS, 0.0)));
        let want = if k == 2 {
            vec![(Source::Aid, RejectReason::Overflow)]
        } else {
            vec![]
        };
        assert_eq!(rejected(&s), want);
    }
    let mut b = Aligner::new(&p);
    push(&mut b, Input::Ins(sample(T0 + 1_000 * MS, 0.0)));
    let s = push(&mut b, Input::Aid(sample(T0, 0.0)));
    assert_eq!(rejected(&s), [(Source::Aid, RejectReason::OutOfBuffer)]);
    assert_eq!(a.reset(), (0, 2));
    assert_eq!(a.buffered(), (0, 0));
}

fn imu(stamp_ns: i64) -> Input {
    Input::Imu(ImuSample {
        stamp_ns,
        orientation: [0.0, 0.0, 0.0, 1.0],
        specific_force: Some([0.0, 0.0, 9.8]),
        frame: Frame::Enu,
    })
}

fn fix(stamp_ns: i64, lat_deg: f64) -> Input {
    Input::Position(PositionSample {
        stamp_ns,
        latitude: lat_deg.to_radians(),
        longitude: 0.0,
        height: 100.0,
    })
}

/// A late IMU sample is inserted until a pair has used its time, then rejected;
/// a quaternion off unit norm by more than the tolerance is refused.
#[test]
fn late_imu_is_inserted_until_a_pair_used_the_time() {
    let mut a = Aligner::new(&EstimatorParams::default());
    push(&mut a, imu(T0 + 40 * MS));
    let s = push(&mut a, imu(T0 + 20 * MS));
    assert_eq!(s, [Step::Accepted(Source::Imu)]);
    assert_eq!(
        a.imu.iter().map(|e| e.0).collect::<Vec<_>>(),
        [T0 + 20 * MS, T0 + 40 * MS]
    );
    let s = push(&mut a, imu(T0 + 20 * MS));
    assert_eq!(rejected(&s), [(Source::Imu, RejectReason::Duplicate)]);
    push(&mut a, Input::Ins(sample(T0, 0.0)));
    push(&mut a, Input::Aid(sample(T0 + 30 * MS, 0.0)));
    push(&mut a, Input::Ins(sample(T0 + 50 * MS, 0.0)));
    let s = push(&mut a, imu(T0 + 25 * MS));
    assert_eq!(rejected(&s), [(Source::Imu, RejectReason::Backwards)]);
    let s = push(&mut a, imu(T0 + 35 * MS));
    assert_eq!(s, [Step::Accepted(Source::Imu)]);
    for q in [[0.0; 4], [0.0, 0.0, 0.0, 1.01], [0.0, 0.0, 0.0, f64::NAN]] {
        let mut bad = ImuSample {
            stamp_ns: T0 + 60 * MS,
            orientation: q,
            specific_force: None,
            frame: Frame::Enu,
        };
        let s = push(&mut a, Input::Imu(bad));
        assert_eq!(
            rejected(&s),
            [(Source::Imu, RejectReason::NonFinite)],
            "{q:?}"
        );
        bad.orientation = [0.0, 0.0, 0.0, 1.0 + 0.5 * QUATERNION_NORM_TOLERANCE];
        assert_eq!(push(&mut a, Input::Imu(bad)), [Step::Accepted(Source::Imu)]);
        a.imu.pop_back();
    }
}

/// A fix that jumps beyond what MAX_GROUND_SPEED allows is an outlier; a step that
/// stays is taken once its fixes agree for 10 s; a long silence allows a long way.
#[test]
fn a_position_jump_is_an_outlier_and_a_step_that_stays_is_taken() {
    let mut a = Aligner::new(&EstimatorParams::default());
    const S: i64 = 1_000 * MS;
    push(&mut a, fix(T0, 55.0));
    let s = push(&mut a, fix(T0 + S, 56.0));
    assert_eq!(rejected(&s), [(Source::Position, RejectReason::Outlier)]);
    // 1 km/s for 1 s plus the 1 km margin: 0.017 deg is within.
    let s = push(&mut a, fix(T0 + 2 * S, 55.017));
    assert_eq!(s, [Step::Accepted(Source::Position)]);
    // A step that stays: rejected for 10 s, taken then.
    for k in 3..13 {
        let s = push(&mut a, fix(T0 + k * S, 56.0));
        assert_eq!(
            rejected(&s),
            [(Source::Position, RejectReason::Outlier)],
            "{k}"
        );
    }
    let s = push(&mut a, fix(T0 + 13 * S, 56.0));
    assert_eq!(s, [Step::Accepted(Source::Position)]);
    assert_eq!(a.fixes.back().map(|p| p.1), Some(56f64.to_radians()));
    // After 10 min without a fix, 1 deg (111 km) is within 1 km/s.
    let s = push(&mut a, fix(T0 + 613 * S, 57.0));
    assert_eq!(s, [Step::Accepted(Source::Position)]);
}

/// 10 s of a coupled unit's inputs, stamp by stamp: INS and IMU at 100 Hz, the INS
/// position and the aid at 10 Hz (the aid 5 ms after a fix), each sample a little
/// different from the one before.
fn coupled_inputs() -> Vec<Input> {
    let mut v = Vec::new();
    for k in 0..1000i64 {
        let t = T0 + k * 10 * MS;
        let a = k as f64 * 1e-3;
        v.push(Input::Ins(sample(t, 100.0 + a)));
        v.push(Input::Imu(ImuSample {
            stamp_ns: t,
            orientation: [0.0, 0.0, (a / 2.0).sin(), (a / 2.0).cos()],
            specific_force: Some([a.sin(), 0.0, 9.8]),
            frame: Frame::Enu,
        }));
        if k % 10 == 0 {
            v.push(Input::Position(PositionSample {
                stamp_ns: t,
                latitude: 0.9 + a * 1e-3,
                longitude: 0.1,
                height: 1000.0 + a,
            }));
        }
        if k % 10 == 5 {
            v.push(Input::Aid(sample(t, 100.0)));
        }
    }
    v
}

/// The same inputs as DDS may deliver them: each topic in order, but the IMU three
/// samples and the position two fixes behind the INS and the aid.
fn late_optional_topics(inputs: &[Input]) -> Vec<Input> {
    let (mut out, mut imu, mut fix) = (Vec::new(), VecDeque::new(), VecDeque::new());
    for &i in inputs {
        match i {
            Input::Imu(_) => imu.push_back(i),
            Input::Position(_) => fix.push_back(i),
            _ => out.push(i),
        }
        if imu.len() > 3 {
            out.extend(imu.pop_front());
        }
        if fix.len() > 2 {
            out.extend(fix.pop_front());
        }
    }
    out.extend(imu);
    out.extend(fix);
    out
}

fn all_pairs(expect: bool, inputs: &[Input]) -> Vec<Paired> {
    let mut a = Aligner::new(&EstimatorParams::default());
    a.expect(expect, expect);
    let mut out = Vec::new();
    for &i in inputs {
        a.push(i, &mut out);
    }
    out.iter()
        .filter_map(|s| match s {
            Step::Pair(p) => Some(**p),
            _ => None,
        })
        .collect()
}

/// With the IMU and the position expected, every pair holds the same attitude,
/// specific force and fix whatever the order across topics: the node and the replay
/// of its recording agree. Without the expectation the late topics change the pairs
/// (what the rule is for).
#[test]
fn pairs_do_not_depend_on_the_order_across_topics() {
    let inputs = coupled_inputs();
    let late = late_optional_topics(&inputs);
    assert_eq!(late.len(), inputs.len());
    let (a, b) = (all_pairs(true, &inputs), all_pairs(true, &late));
    // The last aid waits for a fix after it, which never comes in these 10 s.
    assert_eq!(a.len(), 99);
    assert_eq!(a, b);
    assert!(
        a.iter()
            .all(|p| p.attitude.is_some() && p.position.is_some())
    );
    // The fix taken is the newest at or before the pair's time (5 ms after it).
    assert_eq!(a[3].position, Some((0.9 + 0.03 * 1e-3, 1000.0 + 0.03)));
    assert_ne!(all_pairs(false, &inputs), all_pairs(false, &late));
}

/// A configured IMU that stops: the pairs wait for it at most MAX_OPTIONAL_WAIT_NS of
/// INS time, then go on without it (no attitude), none lost.
#[test]
fn a_stalled_optional_input_delays_pairs_by_at_most_the_wait() {
    let inputs: Vec<Input> = coupled_inputs()
        .into_iter()
        .filter(|i| !matches!(i, Input::Imu(s) if s.stamp_ns > T0 + 3_000 * MS))
        .collect();
    let mut a = Aligner::new(&EstimatorParams::default());
    a.expect(true, true);
    let mut released = Vec::new();
    let mut newest_ins = 0;
    for i in inputs {
        if let Input::Ins(s) = i {
            newest_ins = s.stamp_ns;
        }
        let mut out = Vec::new();
        a.push(i, &mut out);
        for s in out {
            if let Step::Pair(p) = s {
                assert!(newest_ins - p.t_ns <= MAX_OPTIONAL_WAIT_NS + 10 * MS);
                released.push(*p);
            }
        }
    }
    let waiting = a.waiting().1;
    assert_eq!(released.len() + waiting, 100, "no aid lost");
    assert!(
        waiting <= 6,
        "{waiting} aid samples still waiting at the end"
    );
    let late = released.iter().filter(|p| p.t_ns > T0 + 4_000 * MS);
    assert!(late.clone().count() > 0 && late.clone().all(|p| p.attitude.is_none()));
}
