//! Times the bare estimator on a simulated flight (the baseline of
//! `notes/replay-perf.md`): the samples are simulated first, then only
//! `Estimator::push` is timed.
//!
//! `cargo run --release --example estimator_only -- HOURS [INS_RATE] [PARAMS_FILE]`
//!
//! With a parameters file, its values apply (e.g. `gain_freeze_tolerance`) and the
//! nominal model is still the paper's.

use std::time::Instant;

use ins_health::estimator::{Estimator, Input};
use ins_health::params::Params;
use ins_health::sim::{SimConfig, Simulator};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let hours: f64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(8.0);
    let rate: f64 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(50.0);
    let mut cfg = SimConfig::paper(hours * 3600.0, 1);
    cfg.ins_rate = rate;
    let inputs: Vec<Input> = Simulator::new(cfg).map(|e| e.input()).collect();
    let mut p = match args.get(3) {
        Some(f) => match Params::from_yaml_file(std::path::Path::new(f), "ins_health") {
            Ok(p) => p,
            Err(e) => {
                eprintln!("{e}");
                std::process::exit(2);
            }
        },
        None => Params::paper(),
    };
    p.estimator.tau_w_nominal = 360.0;
    p.estimator.sigma_w_nominal = 0.01 * ins_health::units::DEG_PER_HOUR;
    let mut est = Estimator::new(&p.estimator);
    let started = Instant::now();
    let mut updates = 0u64;
    for i in &inputs {
        updates += est
            .push(*i)
            .iter()
            .filter(|e| matches!(e, ins_health::estimator::Event::Update(_)))
            .count() as u64;
    }
    let wall = started.elapsed().as_secs_f64();
    println!(
        "estimator alone: {} inputs ({updates} updates) in {wall:.2} s = {:.0} inputs/s",
        inputs.len(),
        inputs.len() as f64 / wall
    );
}
