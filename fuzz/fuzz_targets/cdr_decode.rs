//! Every message type the crate reads or writes, picked by the first byte: decoding
//! arbitrary bytes never panics, and what decodes re-encodes to bytes that decode to
//! the same encoding (a fixed point after one round trip).
#![no_main]

use ins_health::msgs::{
    self, DiagnosticArray, InsHealth, Odometry, SimTruth, TwistStamped,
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
    assert_eq!(twice.as_deref(), Some(&once[..]), "round trip not a fixed point");
}

fuzz_target!(|data: &[u8]| {
    let Some((&which, bytes)) = data.split_first() else {
        return;
    };
    match which % 7 {
        0 => check::<TwistStamped>(bytes),
        1 => check::<TwistWithCovarianceStamped>(bytes),
        2 => check::<Vector3Stamped>(bytes),
        3 => check::<Odometry>(bytes),
        4 => check::<InsHealth>(bytes),
        5 => check::<DiagnosticArray>(bytes),
        _ => check::<SimTruth>(bytes),
    }
});
