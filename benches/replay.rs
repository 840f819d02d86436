//! Speed of the replay's I/O (criterion, release):
//!
//! - `replay/paper_1h`: `replay` of the committed 1 h bag (`bags/paper_mismatch_1h`,
//!   108 003 messages), output to a temporary directory: reading, estimation and
//!   writing on their three threads;
//! - `stream/paper_1h`: the same bag's messages through [`BagStream::next_ref`] alone
//!   (first pass from the summary, chunks inflated and merged);
//! - `reader/paper_1h`: the in-memory [`BagReader`] on the same bag, for comparison;
//! - `side_by_side/estimator_8h` and `side_by_side/replay_8h`: the 8 h paper flight
//!   (50 Hz INS, 10 Hz aid, simulated into a temporary bag first) through the
//!   estimator alone (the simulator's inputs, decoded already) and through `replay`
//!   of its bag, with the same parameters (`config/paper_mismatch.yaml`), in one run:
//!   their ratio is the cost of the replay's I/O (goal: at most 1.5).
//!
//! The 8 h figures of the README come from `benches/speed_table.sh` (one run of each
//! row, with its command).

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use ins_health::bag::{BagReader, BagStream, Compression, Layout};
use ins_health::estimator::{Estimator, Input};
use ins_health::params::Params;
use ins_health::replay::{BagOutput, ReplayOptions, replay};
use ins_health::sim::{SimConfig, Simulator};
use ins_health::simulate::{SimulateOptions, simulate};

fn bag() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("bags/paper_mismatch_1h")
}

fn bare(path: PathBuf) -> BagOutput {
    BagOutput {
        path,
        compression: Compression::Zstd,
        layout: Layout::Bare,
    }
}

/// `replay` of `input` into `dir/out.mcap`: the states written.
fn replay_once(input: &std::path::Path, params: &Params, dir: &std::path::Path) -> u64 {
    let out = dir.join("out.mcap");
    let _ = std::fs::remove_file(&out);
    let s = replay(
        input,
        &ReplayOptions {
            params: params.clone(),
            output: bare(out),
            progress: false,
            with_nominal: false,
        },
    );
    s.map(|s| s.states).unwrap_or(0)
}

fn benches(c: &mut Criterion) {
    let params = Params::from_yaml_file(
        &PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/paper_mismatch.yaml"),
        "ins_health",
    )
    .unwrap_or_default();
    // tmpfs where there is one: disk write-back is not the replay's cost.
    let base = PathBuf::from("/dev/shm");
    let base = if base.is_dir() {
        base
    } else {
        std::env::temp_dir()
    };
    let dir = base.join(format!("ins-health-bench-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let mut g = c.benchmark_group("replay");
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    g.bench_function("paper_1h", |b| {
        b.iter(|| black_box(replay_once(&bag(), &params, &dir)))
    });
    g.finish();

    let sim = SimConfig::paper(8.0 * 3600.0, 1);
    let flight = dir.join("paper_8h.mcap");
    let written = simulate(&SimulateOptions {
        sim: sim.clone(),
        params: params.clone(),
        output: bare(flight.clone()),
    });
    let inputs: Vec<Input> = Simulator::new(sim).map(|e| e.input()).collect();
    let mut g = c.benchmark_group("side_by_side");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    g.bench_function("estimator_8h", |b| {
        b.iter(|| {
            let mut est = Estimator::new(&params.estimator);
            let events: usize = inputs.iter().map(|i| est.push(*i).len()).sum();
            black_box(events)
        })
    });
    match written {
        Ok(_) => {
            g.bench_function("replay_8h", |b| {
                b.iter(|| black_box(replay_once(&flight, &params, &dir)))
            });
        }
        Err(e) => eprintln!("side_by_side/replay_8h skipped: simulating the flight failed: {e}"),
    }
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
