//! Property tests of the estimator core: reset, split replays, hostile input.

use ins_health::estimator::{
    Estimator, Event, ImuSample, Input, MAX_INS_SAMPLES, MAX_JUMP_HOLD, PositionSample,
    VelocitySample,
};
use ins_health::params::{ErrorModel, EstimatorParams, Frame};
use proptest::prelude::*;

fn params() -> EstimatorParams {
    EstimatorParams {
        tau_w_cells: 3,
        sigma_w_cells: 3,
        max_pending_aid: 8,
        ..EstimatorParams::paper()
    }
}

/// Both error models, on small grids.
fn both_models() -> impl Strategy<Value = EstimatorParams> {
    prop_oneof![Just(ErrorModel::Paper), Just(ErrorModel::Coupled)].prop_map(|error_model| {
        EstimatorParams {
            error_model,
            ..params()
        }
    })
}

/// A valid sequence: INS at 10 Hz, aid at 1 Hz, small velocity errors, from `t0`.
fn valid(t0: i64, errs: &[(f64, f64)]) -> Vec<Input> {
    let mut v = Vec::new();
    for (k, &(e, n)) in errs.iter().enumerate() {
        let base = t0 + k as i64 * 1_000_000_000;
        for j in 0..10 {
            v.push(Input::Ins(VelocitySample {
                stamp_ns: base + j * 100_000_000,
                velocity: [e, n, 0.0],
                frame: Frame::Enu,
                variance: None,
            }));
        }
        v.push(Input::Aid(VelocitySample {
            stamp_ns: base + 50_000_000,
            velocity: [0.0, 0.0, 0.0],
            frame: Frame::Enu,
            variance: None,
        }));
    }
    v
}

/// Outputs without the counters (which are kept across resets by design).
fn run(est: &mut Estimator, inputs: &[Input]) -> Vec<Event> {
    inputs
        .iter()
        .flat_map(|i| est.push(*i))
        .map(|e| match e {
            Event::Update(mut u) => {
                u.counters = Default::default();
                Event::Update(u)
            }
            e => e,
        })
        .collect()
}

fn hostile_sample() -> impl Strategy<Value = VelocitySample> {
    let value = prop_oneof![
        -50.0f64..50.0,
        any::<u64>().prop_map(f64::from_bits),
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(1e300),
    ];
    let stamp = prop_oneof![
        0i64..20_000_000_000,
        any::<i64>(),
        Just(i64::MIN),
        Just(i64::MAX),
    ];
    (
        stamp,
        [value.clone(), value.clone(), value.clone()],
        any::<bool>(),
        proptest::option::of([value.clone(), value]),
    )
        .prop_map(|(stamp_ns, velocity, ned, variance)| VelocitySample {
            stamp_ns,
            velocity,
            frame: if ned { Frame::Ned } else { Frame::Enu },
            variance,
        })
}

fn hostile_input() -> impl Strategy<Value = Input> {
    let value = || {
        prop_oneof![
            -20.0f64..20.0,
            any::<u64>().prop_map(f64::from_bits),
            Just(f64::NAN),
            Just(1e300),
        ]
    };
    let imu = (
        0i64..20_000_000_000,
        [value(), value(), value(), value()],
        proptest::option::of([value(), value(), value()]),
        any::<bool>(),
    )
        .prop_map(|(stamp_ns, orientation, specific_force, ned)| ImuSample {
            stamp_ns,
            orientation,
            specific_force,
            frame: if ned { Frame::Ned } else { Frame::Enu },
        });
    let position = (0i64..20_000_000_000, value(), value(), value()).prop_map(
        |(stamp_ns, latitude, longitude, height)| PositionSample {
            stamp_ns,
            latitude,
            longitude,
            height,
        },
    );
    prop_oneof![
        4 => hostile_sample().prop_map(Input::Ins),
        4 => hostile_sample().prop_map(Input::Aid),
        1 => imu.prop_map(Input::Imu),
        1 => position.prop_map(Input::Position),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Push A, reset, push B: the same outputs as a fresh estimator fed B.
    #[test]
    fn reset_equals_fresh(
        p in both_models(),
        a in proptest::collection::vec((-0.5f64..0.5, -0.5f64..0.5), 0..40),
        b in proptest::collection::vec((-0.5f64..0.5, -0.5f64..0.5), 1..40),
        t0 in 0i64..1_000_000_000_000,
    ) {
        let params = || p.clone();
        let mut used = Estimator::new(&params());
        run(&mut used, &valid(t0, &a));
        used.reset();
        let before = *used.counters();
        let mut fresh = Estimator::new(&params());
        let b_in = valid(t0 + 1_000_000_000_000, &b);
        prop_assert_eq!(run(&mut used, &b_in), run(&mut fresh, &b_in));
        prop_assert_eq!(used.counters().aid.accepted - before.aid.accepted, fresh.counters().aid.accepted);
        prop_assert_eq!(used.counters().ins.accepted - before.ins.accepted, fresh.counters().ins.accepted);
        prop_assert_eq!(used.level(), fresh.level());
    }

    /// One run equals a run split anywhere, the clone carrying the state on.
    #[test]
    fn split_run_equals_one_run(
        p in both_models(),
        errs in proptest::collection::vec((-0.5f64..0.5, -0.5f64..0.5), 1..60),
        split in any::<prop::sample::Index>(),
    ) {
        let params = || p.clone();
        let inputs = valid(0, &errs);
        let at = split.index(inputs.len() + 1);
        let mut one = Estimator::new(&params());
        let whole: Vec<Event> = inputs.iter().flat_map(|i| one.push(*i)).collect();
        let mut first = Estimator::new(&params());
        let mut parts: Vec<Event> = inputs[..at].iter().flat_map(|i| first.push(*i)).collect();
        let mut carried = first.clone();
        drop(first);
        parts.extend(inputs[at..].iter().flat_map(|i| carried.push(*i)));
        prop_assert_eq!(whole, parts);
        prop_assert_eq!(one.counters(), carried.counters());
    }

    /// Hostile input: no panic, every input counted, buffers bounded.
    #[test]
    fn hostile_input_counted_and_bounded(
        p in both_models(),
        inputs in proptest::collection::vec(hostile_input(), 0..300),
        ticks in proptest::collection::vec(any::<i64>(), 0..4),
    ) {
        let mut est = Estimator::new(&p);
        let (mut ins, mut aid, mut imu, mut position) = (0u64, 0u64, 0u64, 0u64);
        for (k, i) in inputs.iter().enumerate() {
            match i {
                Input::Ins(_) => ins += 1,
                Input::Aid(_) => aid += 1,
                Input::Imu(_) => imu += 1,
                Input::Position(_) => position += 1,
            }
            for e in est.push(*i) {
                // Whatever came in, what goes out is finite.
                if let Event::Update(u) = e {
                    let finite = u
                        .channels
                        .iter()
                        .all(|c| c.state.iter().chain(&c.covariance).all(|x| x.is_finite()));
                    prop_assert!(finite, "non-finite output: {:?}", u);
                }
            }
            if let Some(t) = ticks.get(k % 16) {
                est.tick(*t);
            }
            let c = est.counters();
            let (buf, pending) = est.buffered();
            prop_assert!(buf <= MAX_INS_SAMPLES);
            prop_assert!(pending <= p.max_pending_aid);
            // Every input is accepted, rejected, or still waiting (aid for its INS
            // partner, either behind a suspected time jump).
            let (wait_ins, wait_aid) = est.waiting();
            prop_assert!(wait_ins + wait_aid <= MAX_JUMP_HOLD + p.max_pending_aid);
            prop_assert_eq!(c.ins.accepted + c.ins.rejected() + wait_ins as u64, ins);
            prop_assert_eq!(c.aid.accepted + c.aid.rejected() + wait_aid as u64, aid);
            prop_assert_eq!(c.imu.accepted + c.imu.rejected(), imu);
            prop_assert_eq!(c.position.accepted + c.position.rejected(), position);
        }
    }
}
