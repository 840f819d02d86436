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
    assert_eq!(r.notes(), s.notes(), "{what}");
    let damage = |d: &[BagError]| d.iter().map(ToString::to_string).collect::<Vec<_>>();
    assert_eq!(damage(r.damage()), damage(s.damage()), "{what}");
    assert_eq!(r.messages().len() as u64, s.message_count(), "{what}");
    assert_eq!(
        r.messages().iter().map(|m| m.log_time).max(),
        s.last_log_time(),
        "{what}"
    );
    let got: Vec<BagMessage> = s.map(|m| m.expect("stream")).collect();
    assert_eq!(got.len(), r.messages().len(), "{what}");
    assert!(got.iter().zip(r.messages()).all(|(a, b)| a == b), "{what}");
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
