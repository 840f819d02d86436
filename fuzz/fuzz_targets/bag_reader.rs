//! Arbitrary bytes as an MCAP file (in memory): never panics, memory bounded.
#![no_main]

use ins_health::bag::BagReader;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(r) = BagReader::from_bytes(data, "fuzz.mcap") {
        let n: u64 = r.topics().iter().map(|t| t.message_count).sum();
        assert_eq!(n, r.messages().len() as u64, "topic counts vs messages");
    }
});
