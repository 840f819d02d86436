//! Arbitrary text as a ROS parameter file: never panics; what parses validates and
//! round-trips through `to_ros_yaml`.
#![no_main]

use ins_health::params::Params;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(p) = Params::from_yaml_str(text, "fuzz.yaml", "ins_health") else {
        return;
    };
    let yaml = p.to_ros_yaml();
    match Params::from_yaml_str(&yaml, "round-trip.yaml", "ins_health") {
        Ok(q) => assert_eq!(q, p, "to_ros_yaml round trip"),
        Err(e) => panic!("to_ros_yaml output does not parse: {e}\n{yaml}"),
    }
});
