//! Arbitrary bytes as an MCAP file, streamed: never panics, memory bounded, messages
//! in log-time order, and for bytes the in-memory reader reads without damage, the
//! same messages in the same order.
#![no_main]

use ins_health::bag::{BagReader, BagStream};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(mut s) = BagStream::from_bytes(data.to_vec(), "fuzz.mcap") else {
        return;
    };
    let mut got = Vec::new();
    let mut last = 0u64;
    while let Some(m) = s.next_ref() {
        let Ok(m) = m else { break };
        assert!(m.log_time >= last, "log-time order");
        last = m.log_time;
        got.push(m.to_message());
    }
    if let Ok(r) = BagReader::from_bytes(data, "fuzz.mcap")
        && r.damage().is_empty()
    {
        assert_eq!(got.as_slice(), r.messages(), "stream vs reader");
    }
});
