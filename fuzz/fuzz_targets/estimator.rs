//! Arbitrary sample sequences into the estimator: any stamps (extremes included), any
//! f64 bit patterns, both inputs, ticks and resets. Never panics; counters add up;
//! buffers stay within their bounds.
#![no_main]

use arbitrary::Arbitrary;
use ins_health::estimator::{
    Estimator, Event, Input, MAX_INS_SAMPLES, MAX_JUMP_HOLD, VelocitySample,
};
use ins_health::health::Level;
use ins_health::params::{EstimatorParams, Frame};
use libfuzzer_sys::fuzz_target;

#[derive(Debug, Arbitrary)]
struct Sample {
    /// Stamp as an offset from the previous one (small steps are likelier to reach
    /// the filter), or absolute when `absolute`.
    stamp: i64,
    absolute: bool,
    velocity: [u64; 3],
    small: bool,
    ned: bool,
    variance: Option<[u64; 2]>,
}

#[derive(Debug, Arbitrary)]
enum Op {
    Ins(Sample),
    Aid(Sample),
    Tick(i64),
    Reset,
}

fn sample(s: &Sample, last: &mut i64) -> VelocitySample {
    let stamp = if s.absolute {
        s.stamp
    } else {
        // Steps of up to ~65 s either way.
        last.saturating_add(s.stamp % 65_536_000_000)
    };
    *last = stamp;
    let velocity = s.velocity.map(|b| {
        if s.small {
            // A plausible value: +-32 m/s.
            (b as i16) as f64 / 1024.0
        } else {
            f64::from_bits(b)
        }
    });
    VelocitySample {
        stamp_ns: stamp,
        velocity,
        frame: if s.ned { Frame::Ned } else { Frame::Enu },
        variance: s.variance.map(|v| v.map(f64::from_bits)),
    }
}

fuzz_target!(|ops: Vec<Op>| {
    let params = EstimatorParams {
        tau_w_cells: 3,
        sigma_w_cells: 3,
        max_pending_aid: 8,
        ..EstimatorParams::paper()
    };
    let mut est = Estimator::new(&params);
    let (mut pushed_ins, mut pushed_aid) = (0u64, 0u64);
    let mut last = 0i64;
    for op in ops.iter().take(4096) {
        let events = match op {
            Op::Ins(s) => {
                pushed_ins += 1;
                est.push(Input::Ins(sample(s, &mut last)))
            }
            Op::Aid(s) => {
                pushed_aid += 1;
                est.push(Input::Aid(sample(s, &mut last)))
            }
            Op::Tick(t) => est.tick(*t),
            Op::Reset => {
                est.reset();
                Vec::new()
            }
        };
        for e in &events {
            if let Event::Update(u) = e {
                // The overall level is the channels' as diagnostic_aggregator combines them.
                assert_eq!(u.level, Level::combine(u.channels.iter().map(|c| c.level)));
            }
        }
        let c = est.counters();
        let (ins, pending) = est.buffered();
        assert!(ins <= MAX_INS_SAMPLES, "INS buffer {ins}");
        assert!(pending <= params.max_pending_aid, "aid queue {pending}");
        // Every input pushed is accepted, rejected, or still waiting (an aid for its INS
        // partner, either behind a suspected time jump, at most MAX_JUMP_HOLD).
        let (wait_ins, wait_aid) = est.waiting();
        assert!(wait_ins + wait_aid <= MAX_JUMP_HOLD + params.max_pending_aid);
        assert_eq!(
            c.ins.accepted + c.ins.rejected() + wait_ins as u64,
            pushed_ins,
            "INS counts"
        );
        assert_eq!(
            c.aid.accepted + c.aid.rejected() + wait_aid as u64,
            pushed_aid,
            "aid counts"
        );
    }
});
