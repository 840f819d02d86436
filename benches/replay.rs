//! Speed of the replay's I/O (criterion, release):
//!
//! - `replay/paper_1h`: `replay` of the committed 1 h bag (`bags/paper_mismatch_1h`,
//!   108 003 messages), output to a temporary directory: reading, estimation and
//!   writing on their three threads;
//! - `stream/paper_1h`: the same bag's messages through [`BagStream::next_ref`] alone
//!   (first pass from the summary, chunks inflated and merged);
//! - `reader/paper_1h`: the in-memory [`BagReader`] on the same bag, for comparison.
//!
//! The 8 h figures of the README come from `benches/speed_table.sh` (one run of each
//! row, with its command).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ins_health::bag::{BagReader, BagStream, Compression, Layout};
use ins_health::params::Params;
use ins_health::replay::{BagOutput, ReplayOptions, replay};

fn bag() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bags/paper_mismatch_1h")
}

fn benches(c: &mut Criterion) {
    let params = Params::from_yaml_file(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/paper_mismatch.yaml"),
        "ins_health",
    )
    .unwrap_or_default();
    let dir = std::env::temp_dir().join(format!("ins-health-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let mut g = c.benchmark_group("replay");
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    g.bench_function("paper_1h", |b| {
        b.iter(|| {
            let out = dir.join("out.mcap");
            let _ = std::fs::remove_file(&out);
            let s = replay(
                &bag(),
                &ReplayOptions {
                    params: params.clone(),
                    output: BagOutput {
                        path: out,
                        compression: Compression::Zstd,
                        layout: Layout::Bare,
                    },
                    progress: false,
                    with_nominal: false,
                },
            );
            black_box(s.map(|s| s.states).unwrap_or(0))
        })
    });
    g.finish();
    let mut g = c.benchmark_group("read");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("stream/paper_1h", |b| {
        b.iter(|| {
            let Ok(mut s) = BagStream::open(bag()) else {
                return 0;
            };
            let mut bytes = 0usize;
            while let Some(Ok(m)) = s.next_ref() {
                bytes += m.data.len();
            }
            black_box(bytes)
        })
    });
    g.bench_function("reader/paper_1h", |b| {
        b.iter(|| {
            black_box(
                BagReader::open(bag())
                    .map(|r| r.messages().len())
                    .unwrap_or(0),
            )
        })
    });
    g.finish();
    let _ = std::fs::remove_dir_all(&dir);
}

criterion_group! {
    name = replay_benches;
    // No plots: criterion's plotters backend needs system fonts (see estimator.rs).
    config = Criterion::default().without_plots();
    targets = benches
}
criterion_main!(replay_benches);
