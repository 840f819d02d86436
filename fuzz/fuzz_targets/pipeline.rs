//! Arbitrary topics, times and bytes into the message pipeline (both input types,
//! ticks): never panics; every input message is counted.
#![no_main]

use arbitrary::Arbitrary;
use ins_health::params::{Frame, Params, VelocityMsgType};
use ins_health::pipeline::Pipeline;
use libfuzzer_sys::fuzz_target;

#[derive(Debug, Arbitrary)]
enum Topic {
    Ins,
    Aid,
    Other(String),
}

#[derive(Debug, Arbitrary)]
enum Op {
    Message { topic: Topic, time_ns: i64, cdr: Vec<u8> },
    Time(i64),
}

#[derive(Debug, Arbitrary)]
struct Case {
    ins_type: u8,
    aid_type: u8,
    ned: bool,
    ops: Vec<Op>,
}

const TYPES: [VelocityMsgType; 4] = [
    VelocityMsgType::TwistStamped,
    VelocityMsgType::TwistWithCovarianceStamped,
    VelocityMsgType::Vector3Stamped,
    VelocityMsgType::Odometry,
];

fuzz_target!(|case: Case| {
    let mut params = Params::paper();
    params.estimator.tau_w_cells = 3;
    params.estimator.sigma_w_cells = 3;
    params.io.ins_type = TYPES[usize::from(case.ins_type) % TYPES.len()];
    params.io.aid_type = TYPES[usize::from(case.aid_type) % TYPES.len()];
    if case.ned {
        params.io.aid_frame = Frame::Ned;
    }
    let Ok(mut p) = Pipeline::new(&params) else {
        return;
    };
    let ins = p.ins_topic().to_string();
    let aid = p.aid_topic().to_string();
    let mut inputs = 0u64;
    for op in case.ops.iter().take(2048) {
        match op {
            Op::Message { topic, time_ns, cdr } => {
                let t = match topic {
                    Topic::Ins => ins.as_str(),
                    Topic::Aid => aid.as_str(),
                    Topic::Other(s) => s.as_str(),
                };
                if p.source_of(t).is_some() {
                    inputs += 1;
                }
                let _ = p.on_message(t, *time_ns, cdr);
            }
            Op::Time(t) => {
                let _ = p.on_time(*t);
            }
        }
    }
    let c = p.estimator().counters();
    // Accepted, rejected, or still waiting (an aid for its INS partner, either behind a
    // suspected backward time jump).
    let (wait_ins, wait_aid) = p.estimator().waiting();
    assert_eq!(
        c.ins.accepted + c.ins.rejected() + c.aid.accepted + c.aid.rejected()
            + (wait_ins + wait_aid) as u64,
        inputs,
        "every input message counted"
    );
});
