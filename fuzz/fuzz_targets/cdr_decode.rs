//! Every message type the crate reads or writes, picked by the first byte: decoding
//! arbitrary bytes never panics, and what decodes re-encodes to bytes that decode to
//! the same encoding (a fixed point after one round trip). The INS's `Imu` and
//! `NavSatFix` also go through their conversion to estimator samples, which must never
//! panic either (a typed error or a sample, whatever the values).
#![no_main]

use ins_health::Frame;
use ins_health::convert::{decode_imu, decode_position};
use ins_health::msgs::{
    self, DiagnosticArray, Imu, InsHealth, NavSatFix, Odometry, SimTruth, TwistStamped,
    TwistWithCovarianceStamped, Vector3Stamped,
};
use libfuzzer_sys::fuzz_target;
use serde::Serialize;
use serde::de::DeserializeOwned;

fn check<T: Serialize + DeserializeOwned>(bytes: &[u8]) {
    let Ok(v) = msgs::decode_cdr::<T>(bytes) else {
        return;
    };
    let Ok(once) = msgs::encode_cdr(&v) else {
        return;
    };
    let again: T = match msgs::decode_cdr(&once) {
        Ok(a) => a,
        Err(e) => panic!("re-encoded message does not decode: {e}"),
    };
    let twice = msgs::encode_cdr(&again).ok();
    assert_eq!(
        twice.as_deref(),
        Some(&once[..]),
        "round trip not a fixed point"
    );
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, bytes)) = data.split_first() else {
        return;
    };
    match which % 9 {
        0 => check::<TwistStamped>(bytes),
        1 => check::<TwistWithCovarianceStamped>(bytes),
        2 => check::<Vector3Stamped>(bytes),
        3 => check::<Odometry>(bytes),
        4 => check::<InsHealth>(bytes),
        5 => check::<DiagnosticArray>(bytes),
        6 => check::<SimTruth>(bytes),
        7 => {
            check::<Imu>(bytes);
            for frame in [Frame::Enu, Frame::Ned] {
                if let Ok(s) = decode_imu(frame, bytes) {
                    // What decodes keeps its bits: the estimator judges the values.
                    assert_eq!(s.frame, frame);
                }
            }
        }
        _ => {
            check::<NavSatFix>(bytes);
            if let (Ok(s), Ok(m)) = (decode_position(bytes), msgs::decode_cdr::<NavSatFix>(bytes)) {
                // A fix without a fix status is never a position.
                assert!(m.status.status >= 0, "status {} taken", m.status.status);
                assert_eq!(s.stamp_ns, m.header.stamp.as_nanos());
            }
        }
    }
});
