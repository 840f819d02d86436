//! Speed of the estimation core (criterion, release).
//!
//! - `aid_update/*`: one aid update of both channels with the 222-cell bank, fresh (every
//!   cell propagating its covariance) and after 2 h (most gains frozen); measured over
//!   an hour of samples, reported per update.
//! - `scenario_8h`: the whole 8 h, 10 Hz, two-channel paper scenario through a fresh
//!   estimator (inputs generated beforehand, so only the estimator is timed).
//! - `van_loan`: one exact discretisation (8x8 matrix exponential).

use std::hint::black_box;
use std::time::Duration;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use ins_health::estimator::{Estimator, Input};
use ins_health::evaluate::Scenario;
use ins_health::sim::Simulator;

fn inputs(hours: f64, seed: u64) -> (Scenario, Vec<Input>) {
    let s = Scenario::paper(hours, seed);
    let v = Simulator::new(s.sim.clone()).map(|e| e.input()).collect();
    (s, v)
}

fn aid_updates(c: &mut Criterion) {
    let (s, all) = inputs(3.0, 1);
    let per_hour = all.len() / 3;
    let aid_per_hour = all
        .iter()
        .take(per_hour)
        .filter(|i| matches!(i, Input::Aid(_)))
        .count();
    let mut warm = Estimator::new(&s.params);
    for i in &all[..2 * per_hour] {
        warm.push(*i);
    }
    let mut g = c.benchmark_group("aid_update");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    g.throughput(Throughput::Elements(aid_per_hour as u64));
    g.bench_function("fresh_first_hour", |b| {
        b.iter_batched(
            || Estimator::new(&s.params),
            |mut e| {
                for i in &all[..per_hour] {
                    black_box(e.push(*i));
                }
                e
            },
            BatchSize::LargeInput,
        )
    });
    g.bench_function("converged_third_hour", |b| {
        b.iter_batched(
            || warm.clone(),
            |mut e| {
                for i in &all[2 * per_hour..] {
                    black_box(e.push(*i));
                }
                e
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

fn scenario(c: &mut Criterion) {
    let (s, all) = inputs(8.0, 1);
    let mut g = c.benchmark_group("scenario_8h");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    g.bench_function("estimator", |b| {
        b.iter(|| {
            let mut e = Estimator::new(&s.params);
            for i in &all {
                black_box(e.push(*i));
            }
            e.counters().aid.accepted
        })
    });
    g.finish();
}

fn van_loan(c: &mut Criterion) {
    let s = Scenario::paper(1.0, 1);
    c.bench_function("van_loan", |b| {
        b.iter(|| black_box(s.sim.model.discretize(black_box(3600.0), black_box(0.1))))
    });
}

criterion_group! {
    name = benches;
    // No plots: criterion's plotters backend needs system fonts, which a CI machine or a
    // rig may not have (it panicked here with FontUnavailable); the numbers are printed.
    config = Criterion::default().without_plots();
    targets = aid_updates, scenario, van_loan
}
criterion_main!(benches);
