//! Splits the cost of a replay (for `notes/replay-perf.md`): reading the bag, the
//! pipeline (decode + estimator + message building) without writing, encoding the
//! outputs as CDR, and the whole replay.
//!
//! `cargo run --release --example replay_phases -- IN.mcap PARAMS.yaml OUT.mcap`

use std::path::PathBuf;
use std::time::Instant;

use ins_health::bag::{BagReader, Compression, Layout};
use ins_health::msgs::encode_cdr;
use ins_health::params::Params;
use ins_health::pipeline::{Output, Pipeline};
use ins_health::replay::{BagOutput, ReplayOptions, replay};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let [_, input, params, out] = args.as_slice() else {
        return Err("usage: replay_phases IN.mcap PARAMS.yaml OUT.mcap".into());
    };
    let params = Params::from_yaml_file(params.as_ref(), "ins_health")?;
    let t = Instant::now();
    let reader = BagReader::open_recover(input)?;
    let read_s = t.elapsed().as_secs_f64();
    let n = reader.messages().len();
    let t = Instant::now();
    let mut p = Pipeline::new(&params)?;
    let mut outputs = Vec::new();
    for m in reader.messages() {
        outputs.extend(p.on_message(&m.topic, m.log_time as i64, &m.data));
    }
    let pipeline_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let mut bytes = 0usize;
    for o in &outputs {
        bytes += match o {
            Output::State(h) => encode_cdr(&**h)?.len(),
            Output::Diagnostics(d) => encode_cdr(d)?.len(),
            _ => 0,
        };
    }
    let encode_s = t.elapsed().as_secs_f64();
    drop(outputs);
    drop(reader);
    let t = Instant::now();
    let s = replay(
        input.as_ref(),
        &ReplayOptions {
            params,
            output: BagOutput {
                path: PathBuf::from(out),
                compression: Compression::Zstd,
                layout: Layout::Bare,
            },
            progress: false,
            with_nominal: false,
        },
    )?;
    let total_s = t.elapsed().as_secs_f64();
    println!(
        "messages {n}, states {}, diagnostics {}, output CDR {} MB",
        s.states,
        s.diagnostics,
        bytes / 1_000_000
    );
    println!("read (decompress, index) {read_s:.2} s");
    println!("pipeline (decode, estimator, build messages) {pipeline_s:.2} s");
    println!("encode outputs as CDR {encode_s:.2} s");
    println!(
        "whole replay {total_s:.2} s = {:.0} msgs/s",
        n as f64 / total_s
    );
    Ok(())
}
