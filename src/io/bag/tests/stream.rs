//! The streaming reader yields exactly what the in-memory reader holds: the same
//! messages in the same order, topics, notes and damage, for every bag here, cut at
//! many places, with flipped bytes, and with chunks that overlap in time.

use super::*;

/// Opens `path` both ways and compares everything.
fn same(path: &Path) {
    let (r, s) = (BagReader::open_recover(path), BagStream::open(path));
    let (r, s) = match (r, s) {
        (Ok(r), Ok(s)) => (r, s),
        (Err(a), Err(b)) => {
            assert_eq!(a.to_string(), b.to_string(), "{}", path.display());
            return;
        }
        (r, s) => panic!(
            "{}: reader {:?}, stream {:?}",
            path.display(),
            r.err(),
            s.err()
        ),
    };
    let what = path.display();
    assert_eq!(r.topics(), s.topics(), "{what}");
    // A file read from its summary notes its channels in id order, not file order.
    let sorted = |n: &[ReadNote]| {
        let mut v: Vec<String> = n.iter().map(|n| format!("{n:?}")).collect();
        v.sort();
        v
    };
    assert_eq!(sorted(r.notes()), sorted(s.notes()), "{what}");
    let damage = |d: &[BagError]| d.iter().map(ToString::to_string).collect::<Vec<_>>();
    let mut s = s;
    let got: Vec<BagMessage> = s.by_ref().map(|m| m.expect("stream")).collect();
    // Damage inside a chunk of a file read from its summary shows once streamed.
    assert_eq!(damage(r.damage()), damage(s.damage()), "{what}");
    assert_eq!(got.len(), r.messages().len(), "{what}");
    assert!(got.iter().zip(r.messages()).all(|(a, b)| a == b), "{what}");
    let times = r.messages().iter().map(|m| m.log_time);
    assert_eq!(
        s.yielded(),
        (got.len() as u64, times.clone().min(), times.max()),
        "{what}"
    );
    if r.damage().is_empty() {
        assert_eq!(r.messages().len() as u64, s.message_count(), "{what}");
    }
}

#[test]
fn committed_bags_and_fixtures_stream_as_they_read() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for bag in ["paper_mismatch_1h", "matched_1h", "live_paper_10min"] {
        same(&root.join("bags").join(bag));
    }
    same(&root.join("tests/fixtures/python_twist.mcap"));
    same(&root.join("tests/fixtures/fuzz/bag_reader-counts-5924b385.mcap"));
    for f in FIXTURES {
        same(&fixtures().join(f.path));
    }
}

#[test]
fn intact_bags_are_indexed_from_their_summary_damaged_ones_linearly() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let s = BagStream::open(root.join("bags/paper_mismatch_1h")).expect("open");
    assert_eq!(s.files_from_summary(), 1);
    let path = tmp("stream_summary.mcap");
    write_sample(&path, Compression::Zstd, Layout::Bare);
    assert_eq!(
        BagStream::open(&path).expect("open").files_from_summary(),
        1
    );
    let mut bytes = std::fs::read(&path).expect("read");
    let n = bytes.len();
    bytes[n / 3] ^= 0x10; // anywhere in the data section: its CRC no longer matches
    let s = BagStream::from_bytes(bytes, "flipped.mcap").expect("open");
    assert_eq!(s.files_from_summary(), 0);
}

/// A writer that stores no data CRC is trusted as far as its summary: a chunk found
/// damaged while streaming is dropped with the rest of the file, as the linear pass
/// drops it, and listed as the same damage.
#[test]
fn damage_found_while_streaming_is_what_the_linear_pass_reports() {
    let path = tmp("stream_nocrc.mcap");
    write_sample(&path, Compression::Zstd, Layout::Bare);
    let mut bytes = std::fs::read(&path).expect("read");
    // The DataEnd record sits just before the summary; zero its CRC.
    let n = bytes.len();
    let summary_start = u64_at(&bytes, n - 8 - 20) as usize;
    assert_eq!(
        bytes[summary_start - 13],
        0x0F,
        "DataEnd before the summary"
    );
    bytes[summary_start - 4..summary_start].copy_from_slice(&[0; 4]);
    // Damage the third chunk's compressed data.
    let mut at = 8 + 9 + u64_at(&bytes, 9) as usize;
    let mut chunks = 0;
    loop {
        if bytes[at] == 0x06 {
            chunks += 1;
            if chunks == 3 {
                break;
            }
        }
        at += 9 + u64_at(&bytes, at + 1) as usize;
    }
    let len = u64_at(&bytes, at + 1) as usize;
    bytes[at + 9 + len - 20] ^= 0xFF;
    let r = BagReader::from_bytes(&bytes, "nocrc.mcap").expect("open");
    let mut s = BagStream::from_bytes(bytes.clone(), "nocrc.mcap").expect("open");
    assert_eq!(s.files_from_summary(), 1);
    assert!(s.damage().is_empty(), "not found before streaming");
    let got: Vec<BagMessage> = s.by_ref().map(|m| m.expect("stream")).collect();
    assert!(!got.is_empty() && got.len() < 220, "{}", got.len());
    assert_eq!(got, r.messages());
    let text = |d: &[BagError]| d.iter().map(ToString::to_string).collect::<Vec<_>>();
    assert_eq!(text(s.damage()), text(r.damage()));
}

#[test]
fn cut_and_corrupted_bags_stream_as_they_read() {
    let path = tmp("stream_src.mcap");
    write_sample(&path, Compression::Zstd, Layout::Bare);
    let full = std::fs::read(&path).expect("read");
    let bad = tmp("stream_bad.mcap");
    for cut in (0..full.len()).step_by(full.len() / 61 + 1) {
        std::fs::write(&bad, &full[..cut]).expect("write");
        same(&bad);
    }
    for i in (0..full.len()).step_by(53) {
        let mut bytes = full.clone();
        bytes[i] ^= 0xA5;
        std::fs::write(&bad, &bytes).expect("write");
        same(&bad);
    }
}

/// Log times out of order across small chunks: many chunks open at once, merged.
#[test]
fn chunks_that_overlap_in_time_are_merged() {
    for compression in [Compression::None, Compression::Lz4, Compression::Zstd] {
        let path = tmp("stream_overlap.mcap");
        let mut w = BagWriter::create(
            &path,
            Options {
                compression,
                layout: Layout::Bare,
                chunk_size: Some(700),
                ..Options::default()
            },
        )
        .expect("create");
        let vel = w
            .add_topic_for::<TwistStamped>("/ins/velocity", &[Qos::default()])
            .expect("topic");
        for i in 0..400u64 {
            // A sawtooth with repeats: equal log times in different chunks too.
            let t = T0 + ((i * 7919) % 150) * 1_000_000 + (i / 100) * 40_000_000;
            w.write_msg(vel, t, t, &twist(i)).expect("write");
        }
        w.finish().expect("finish");
        same(&path);
    }
}
