//! Damaged bags: truncated and corrupted files, chunks damaged inside, lengths that
//! claim more than the file holds; each a typed error or a dropped chunk, never a
//! panic or an allocation of what a length claims.

use super::*;

#[test]
fn truncated_files_yield_complete_chunks_and_a_typed_error() {
    let path = tmp("trunc_src.mcap");
    write_sample(&path, Compression::Zstd, Layout::Bare);
    let full = std::fs::read(&path).expect("read");
    let whole = BagReader::open(&path).expect("open").into_messages();
    let cut_path = tmp("trunc_cut.mcap");
    let mut saw_partial = false;
    let step = (full.len() / 97).max(1);
    let mut cuts: Vec<usize> = (0..full.len()).step_by(step).collect();
    cuts.extend([1, 7, 8, 9, 16, full.len() - 1, full.len() - 8]);
    for cut in cuts {
        std::fs::write(&cut_path, &full[..cut]).expect("write");
        match BagReader::open_recover(&cut_path) {
            Ok(r) => {
                assert_eq!(r.damage().len(), 1, "cut {cut}");
                let msg = r.damage()[0].to_string();
                assert!(msg.contains("trunc_cut.mcap"), "{msg}");
                assert!(
                    matches!(r.damage()[0], BagError::Truncated { .. }),
                    "cut {cut}: {msg}"
                );
                // the messages read are a prefix (in file order) of the whole bag's
                let n = r.messages().len();
                assert!(n <= whole.len());
                let mut got: Vec<_> = r.messages().to_vec();
                got.sort_by_key(|m| (m.log_time, m.topic.clone()));
                let mut expect: Vec<_> = whole
                    .iter()
                    .filter(|m| got.iter().any(|g| g == *m))
                    .cloned()
                    .collect();
                expect.sort_by_key(|m| (m.log_time, m.topic.clone()));
                assert_eq!(got, expect, "cut {cut}");
                if n > 0 && n < whole.len() {
                    saw_partial = true;
                }
                assert!(BagReader::open(&cut_path).is_err());
            }
            Err(BagError::NotMcap { .. }) => assert!(cut == 0, "cut {cut}"),
            Err(e) => panic!("cut {cut}: unexpected {e}"),
        }
    }
    assert!(saw_partial, "some cut must keep the chunks before it");
}

#[test]
fn corrupt_files_are_typed_errors() {
    let path = tmp("corrupt_src.mcap");
    write_sample(&path, Compression::Zstd, Layout::Bare);
    let full = std::fs::read(&path).expect("read");
    let bad = tmp("corrupt_bad.mcap");
    // flip bytes across the file; never a panic, always Ok-with-damage or a typed error
    let mut damaged = 0;
    for i in (0..full.len()).step_by(37) {
        let mut bytes = full.clone();
        bytes[i] ^= 0xA5;
        std::fs::write(&bad, &bytes).expect("write");
        match BagReader::open_recover(&bad) {
            Ok(r) => {
                if !r.damage().is_empty() {
                    damaged += 1;
                }
                // A chunk damaged half way is dropped whole: the per-topic counts are
                // the messages kept (found by the bag_reader fuzzer).
                let counted: u64 = r.topics().iter().map(|t| t.message_count).sum();
                assert_eq!(counted, r.messages().len() as u64, "offset {i}: counts");
            }
            Err(BagError::NotMcap { .. }) => assert!(i < 8),
            Err(e) => panic!("offset {i}: unexpected {e}"),
        }
    }
    assert!(damaged > 0);
    // garbage and empty input
    std::fs::write(&bad, b"not an mcap file at all").expect("write");
    assert!(matches!(
        BagReader::open(&bad),
        Err(BagError::NotMcap { .. })
    ));
    std::fs::write(&bad, b"").expect("write");
    assert!(matches!(
        BagReader::open(&bad),
        Err(BagError::NotMcap { .. })
    ));
    // a flipped byte inside the first chunk (record #1, right after the header record)
    // is reported with the chunk's offset and record index
    let mut bytes = full.clone();
    let header_len = 9 + u64_at(&bytes, 9) as usize;
    let chunk_at = 8 + header_len;
    assert_eq!(
        bytes[chunk_at], 0x06,
        "first record after the header is a chunk"
    );
    let chunk_len = u64_at(&bytes, chunk_at + 1) as usize;
    bytes[chunk_at + 9 + chunk_len - 10] ^= 0xFF;
    std::fs::write(&bad, &bytes).expect("write");
    let r = BagReader::open_recover(&bad).expect("open");
    match &r.damage()[0] {
        BagError::Corrupt {
            offset,
            record,
            opcode,
            ..
        } => {
            assert_eq!(*offset, chunk_at as u64);
            assert_eq!(*record, 1);
            assert_eq!(*opcode, 0x06);
        }
        other => panic!("unexpected {other}"),
    }
    assert!(
        r.damage()[0]
            .to_string()
            .contains(&format!("offset {chunk_at}"))
    );
}

/// Regression, found by the `bag_reader` fuzzer: a chunk that parsed half way before
/// its damage showed left its messages counted in the topic summary but not kept.
#[test]
fn a_chunk_damaged_half_way_is_dropped_with_its_counts() {
    let bytes = std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fuzz/bag_reader-counts-5924b385.mcap"),
    )
    .expect("fixture");
    let r = BagReader::from_bytes(&bytes, "fuzz.mcap").expect("readable up to the damage");
    let counted: u64 = r.topics().iter().map(|t| t.message_count).sum();
    assert_eq!(counted, r.messages().len() as u64);
    assert!(!r.damage().is_empty());
}

/// A chunk whose header claims far more uncompressed bytes than its data holds is
/// damage, found by decompressing as a stream (the mcap crate's sans-I/O reader
/// decompresses what each record needs): the claimed size is never allocated up
/// front (a 40-byte chunk could otherwise make the reader reserve 1 GiB).
#[test]
fn chunk_claiming_a_huge_uncompressed_size_is_damage() {
    for (compression, name) in [(Compression::Zstd, "zstd"), (Compression::Lz4, "lz4")] {
        let path = tmp(&format!("huge_src_{name}.mcap"));
        write_sample(&path, compression, Layout::Bare);
        let mut bytes = std::fs::read(&path).expect("read");
        let header_len = 9 + u64_at(&bytes, 9) as usize;
        let chunk_at = 8 + header_len;
        assert_eq!(
            bytes[chunk_at], 0x06,
            "first record after the header is a chunk"
        );
        // chunk body: start u64, end u64, uncompressed_size u64, crc u32, ...
        let claimed: u64 = 900 << 20;
        bytes[chunk_at + 9 + 16..chunk_at + 9 + 24].copy_from_slice(&claimed.to_le_bytes());
        let bad = tmp(&format!("huge_bad_{name}.mcap"));
        std::fs::write(&bad, &bytes).expect("write");
        let r = BagReader::open_recover(&bad).expect("open");
        let first = r.damage().first();
        assert!(
            matches!(first, Some(BagError::Corrupt { opcode: 0x06, .. })),
            "{name}: {first:?}"
        );
        let damage = first.map(ToString::to_string).unwrap_or_default();
        assert!(damage.contains("decompress"), "{name}: {damage}");
        assert!(
            r.messages().is_empty(),
            "{name}: the damaged chunk is dropped whole"
        );
    }
}

/// An MCAP file of the header and one chunk of `content` (`compression` "" or "zstd"),
/// cut after the chunk (the linear pass reads it).
fn one_chunk_file(content: &[u8], compression: &str) -> Vec<u8> {
    let data = match compression {
        "zstd" => zstd::bulk::compress(content, 1).expect("zstd"),
        _ => content.to_vec(),
    };
    let mut chunk = Vec::new();
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message start time
    chunk.extend_from_slice(&0u64.to_le_bytes()); // message end time
    chunk.extend_from_slice(&(content.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&0u32.to_le_bytes()); // no CRC
    chunk.extend_from_slice(&(compression.len() as u32).to_le_bytes());
    chunk.extend_from_slice(compression.as_bytes());
    chunk.extend_from_slice(&(data.len() as u64).to_le_bytes());
    chunk.extend_from_slice(&data);
    let mut header = Vec::new();
    for text in ["ros2", "test"] {
        header.extend_from_slice(&(text.len() as u32).to_le_bytes());
        header.extend_from_slice(text.as_bytes());
    }
    let mut file = mcap::MAGIC.to_vec();
    for (opcode, body) in [(0x01u8, &header), (0x06, &chunk)] {
        file.push(opcode);
        file.extend_from_slice(&(body.len() as u64).to_le_bytes());
        file.extend_from_slice(body);
    }
    file
}

fn peak_rss_kib() -> i64 {
    // SAFETY: getrusage writes the struct it is given and nothing else.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let rc = unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    assert_eq!(rc, 0, "getrusage");
    usage.ru_maxrss
}

/// A record inside a chunk whose length runs past the chunk's content is damage (the
/// chunk dropped whole), in a compressed and in an uncompressed chunk, and its claimed
/// length (900 MiB here) is never allocated: the reader's buffer grows with what the
/// decompressor gives.
#[test]
fn a_record_running_past_its_chunk_is_damage_and_not_allocated() {
    let mut content = vec![0x05u8];
    content.extend_from_slice(&(900u64 << 20).to_le_bytes());
    content.extend_from_slice(&[0u8; 22]);
    for compression in ["", "zstd"] {
        let before = peak_rss_kib();
        let file = one_chunk_file(&content, compression);
        let r = BagReader::from_bytes(&file, "chunk.mcap").expect("an MCAP file");
        let first = r.damage().first();
        assert!(
            matches!(first, Some(BagError::Corrupt { opcode: 0x06, .. })),
            "{compression:?}: {first:?}"
        );
        let grown_mib = (peak_rss_kib() - before) / 1024;
        assert!(
            grown_mib < 200,
            "{compression:?}: peak RSS grew by {grown_mib} MiB"
        );
    }
}

/// A fuzzer's input (bag_stream): an uncompressed chunk whose record is longer than the
/// chunk's records (its `compressed_size`) but not than the chunk record. The mcap
/// crate's reader took the record from the bytes after them and then overflowed a
/// subtraction (a panic with debug assertions); it is damage.
#[test]
fn a_record_longer_than_its_uncompressed_chunk_is_damage() {
    let file: [u8; 195] = [
        137, 77, 67, 65, 80, 48, 13, 10, 4, 35, 0, 0, 0, 0, 0, 0, 0, 0, 6, 35, 0, 0, 0, 0, 0, 8, 0,
        0, 0, 32, 0, 16, 0, 0, 0, 41, 0, 0, 0, 0, 0, 0, 12, 12, 137, 77, 67, 65, 80, 49, 13, 10, 4,
        35, 0, 0, 0, 0, 0, 0, 0, 0, 0, 35, 0, 0, 0, 0, 0, 8, 0, 0, 0, 32, 0, 16, 0, 0, 0, 41, 0, 0,
        0, 0, 0, 0, 12, 12, 137, 77, 67, 65, 80, 49, 13, 4, 35, 0, 0, 0, 0, 0, 0, 0, 0, 6, 64, 0,
        0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 35,
        0, 164, 0, 0, 0, 0, 0, 0, 16, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
        0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 12, 64, 0, 250, 2, 243,
    ];
    let reader = BagReader::from_bytes(&file[..], "fuzz.mcap").expect("MCAP magic");
    assert!(
        reader
            .damage()
            .iter()
            .any(|d| matches!(d, BagError::Corrupt { opcode: 0x06, .. })),
        "{:?}",
        reader.damage()
    );
    let mut stream = BagStream::from_bytes(file.to_vec(), "fuzz.mcap").expect("MCAP magic");
    while stream.next_ref().is_some() {}
    assert!(!stream.damage().is_empty());
}

#[test]
fn corrupt_string_lengths_are_rejected_before_parsing() {
    let path = tmp("len_src.mcap");
    write_sample(&path, Compression::None, Layout::Bare);
    let mut bytes = std::fs::read(&path).expect("read");
    // header record: opcode at 8, body at 17; profile string length at 17..21
    assert_eq!(bytes[8], 0x01);
    bytes[17..21].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    let bad = tmp("len_bad.mcap");
    std::fs::write(&bad, &bytes).expect("write");
    match BagReader::open(&bad) {
        Err(BagError::Corrupt {
            offset: 8,
            record: 0,
            opcode: 0x01,
            ..
        }) => {}
        other => panic!("unexpected {other:?}"),
    }
}
