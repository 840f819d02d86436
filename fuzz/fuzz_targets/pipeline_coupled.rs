//! Arbitrary topics, times and bytes into the message pipeline with the coupled model
//! (the default): INS and aid velocities of every type, `Imu` and `NavSatFix` on their
//! topics, other topics, ticks; with or without a site latitude. Never panics; every
//! input message is counted (accepted, rejected, decode error or waiting); the
//! diagnostics always carry the inputs status.
#![no_main]

use arbitrary::Arbitrary;
use ins_health::params::{Frame, Params, VelocityMsgType};
use ins_health::pipeline::{Output, Pipeline};
use libfuzzer_sys::fuzz_target;

#[derive(Debug, Arbitrary)]
enum Topic {
    Ins,
    Aid,
    Imu,
    Position,
    Other(String),
}

#[derive(Debug, Arbitrary)]
enum Op {
    Message {
        topic: Topic,
        time_ns: i64,
        cdr: Vec<u8>,
    },
    Time(i64),
}

#[derive(Debug, Arbitrary)]
struct Case {
    ins_type: u8,
    aid_type: u8,
    ned: bool,
    imu_ned: bool,
    /// Site latitude, as a fraction of +-pi/2; None: wait for the INS position.
    site: Option<i16>,
    ops: Vec<Op>,
}

const TYPES: [VelocityMsgType; 4] = [
    VelocityMsgType::TwistStamped,
    VelocityMsgType::TwistWithCovarianceStamped,
    VelocityMsgType::Vector3Stamped,
    VelocityMsgType::Odometry,
];

fuzz_target!(|case: Case| {
    let mut params = Params::default();
    let e = &mut params.estimator;
    e.tau_w_cells = 3;
    e.sigma_w_cells = 3;
    e.site_latitude = case
        .site
        .map(|s| f64::from(s) / 32768.0 * std::f64::consts::FRAC_PI_2);
    params.io.ins_type = TYPES[usize::from(case.ins_type) % TYPES.len()];
    params.io.aid_type = TYPES[usize::from(case.aid_type) % TYPES.len()];
    if case.ned {
        params.io.aid_frame = Frame::Ned;
    }
    if case.imu_ned {
        params.io.imu_frame = Frame::Ned;
    }
    params.io.imu_topic = "/ins/imu".into();
    params.io.position_topic = "/ins/fix".into();
    let Ok(mut p) = Pipeline::new(&params) else {
        return;
    };
    let topics = [
        p.ins_topic().to_string(),
        p.aid_topic().to_string(),
        p.imu_topic().unwrap_or_default().to_string(),
        p.position_topic().unwrap_or_default().to_string(),
    ];
    let mut inputs = 0u64;
    for op in case.ops.iter().take(2048) {
        let out = match op {
            Op::Message {
                topic,
                time_ns,
                cdr,
            } => {
                let t = match topic {
                    Topic::Ins => topics[0].as_str(),
                    Topic::Aid => topics[1].as_str(),
                    Topic::Imu => topics[2].as_str(),
                    Topic::Position => topics[3].as_str(),
                    Topic::Other(s) => s.as_str(),
                };
                if p.source_of(t).is_some() {
                    inputs += 1;
                }
                p.on_message(t, *time_ns, cdr)
            }
            Op::Time(t) => p.on_time(*t),
        };
        for o in &out {
            if let Output::Diagnostics(d) = o {
                assert!(
                    d.status.iter().any(|s| s.name.ends_with(": inputs")),
                    "diagnostics without the inputs status"
                );
            }
        }
    }
    let c = p.estimator().counters();
    let (wait_ins, wait_aid) = p.estimator().waiting();
    let counted: u64 = [c.ins, c.aid, c.imu, c.position]
        .iter()
        .map(|n| n.accepted + n.rejected())
        .sum();
    assert_eq!(
        counted + (wait_ins + wait_aid) as u64,
        inputs,
        "every input message counted"
    );
});
