//! Speed of the coupled bank (criterion, release): the probe's bank of 13 x 17 cells and
//! the nominal (222 cells) on the strapdown simulator's reference flight.
//!
//! - `coupled/aid_step_turn`: one aid step (both channels) in a turn, the bank after
//!   10 min of flight (the step of the largest horizontal specific force in the next
//!   minute, repeated).
//! - `coupled/mixture`: the mixture estimate of that bank (the estimator takes it at
//!   every step).
//! - `coupled/flight_30min`: a whole 30 min flight (18 000 aid steps, 10 Hz) through a
//!   fresh bank, renormalised every 100 steps (inputs generated beforehand, so only the
//!   bank is timed); reported per step.
//! - `coupled/estimator_20min`: the estimator with the coupled model (default grid,
//!   `evaluate --scenario strapdown`'s parameters and inputs) over 20 min of the
//!   reference flight (12 000 aid samples at 10 Hz, inputs generated beforehand), the
//!   mixture and the health outputs of every aid sample included; reported per aid
//!   sample.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use ins_health::estimation::bank::log_grid;
use ins_health::estimation::coupled::bank::{CoupledBank, CoupledConfig, InitialSigmas};
use ins_health::estimation::coupled::kinematics::FlightStep;
use ins_health::estimation::coupled::model::{CoupledModel, Terms};
use ins_health::estimation::model::GyroModel;
use ins_health::estimation::surface::GridConfig;
use ins_health::evaluate::strapdown::StrapdownScenario;
use ins_health::sim::coupled_feed::CoupledFeed;
use ins_health::sim::strapdown::Simulator;
use ins_health::units::{DEG_PER_HOUR, MILLI_G};
use ins_health::{Estimator, Input};

/// The probe's bank (`examples/coupled_probe.rs`).
fn config() -> CoupledConfig {
    CoupledConfig {
        model: CoupledModel {
            accel_sigma: 0.1 * MILLI_G,
            accel_tau: 1200.0,
            velocity_random_walk: 0.01 / 60.0,
            angle_random_walk: 0.005 * DEG_PER_HOUR * 60.0,
            latency_random_walk: 0.0,
            terms: Terms::default(),
        },
        grid: GridConfig {
            nominal: GyroModel {
                tau: 3600.0,
                sigma: DEG_PER_HOUR,
            },
            taus: log_grid(60.0, 36000.0, 13),
            sigmas: log_grid(0.001 * DEG_PER_HOUR, 10.0 * DEG_PER_HOUR, 17),
            forgetting_time: 3600.0,
            interval_chi2: 5.99,
            weight_floor: 1e-12,
        },
        initial: InitialSigmas {
            velocity: 0.3,
            tilt: 0.3e-3,
            azimuth: 2e-3,
            latitude: 1e-6,
            latency: 0.1,
            gyro_bias: 0.0,
        },
    }
}

/// The reference flight's aid steps and observations (m/s), `seconds` long.
fn flight(seconds: f64) -> Vec<(FlightStep, [f64; 2])> {
    CoupledFeed::reference_steps(seconds).expect("valid config")
}

fn run(bank: &mut CoupledBank, steps: &[(FlightStep, [f64; 2])]) {
    for (k, (fs, z)) in steps.iter().enumerate() {
        black_box(bank.step(fs, *z, [0.01; 2], 6.0).expect("finite input"));
        if k % 100 == 99 {
            bank.renormalise();
        }
    }
}

fn coupled(c: &mut Criterion) {
    let steps = flight(1800.0);
    let mut warm = CoupledBank::new(config());
    run(&mut warm, &steps[..6000]);
    let turn = steps[6000..6600]
        .iter()
        .max_by(|a, b| {
            let h = |s: &(FlightStep, [f64; 2])| s.0.flight.specific_force.xy().norm();
            h(a).total_cmp(&h(b))
        })
        .expect("steps");
    let mut g = c.benchmark_group("coupled");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let mut bank = warm.clone();
    g.bench_function("aid_step_turn", |b| {
        b.iter(|| black_box(bank.step(&turn.0, turn.1, [0.01; 2], 6.0)))
    });
    g.bench_function("mixture", |b| b.iter(|| black_box(warm.mixture(0))));
    g.throughput(Throughput::Elements(steps.len() as u64));
    g.bench_function("flight_30min", |b| {
        b.iter(|| {
            let mut bank = CoupledBank::new(config());
            run(&mut bank, &steps);
            bank.glr(0)
        })
    });
    let scenario = StrapdownScenario::reference(20.0 / 60.0, 1);
    let inputs: Vec<Input> = Simulator::new(scenario.sim.clone())
        .expect("valid config")
        .flat_map(|e| scenario.inputs.inputs(&e))
        .collect();
    let aid = inputs.iter().filter(|i| matches!(i, Input::Aid(_))).count();
    g.throughput(Throughput::Elements(aid as u64));
    g.bench_function("estimator_20min", |b| {
        b.iter_batched(
            || Estimator::new(&scenario.params),
            |mut e| {
                for i in &inputs {
                    black_box(e.push(*i));
                }
                e
            },
            BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group! {
    name = benches;
    // No plots: see benches/estimator.rs.
    config = Criterion::default().without_plots();
    targets = coupled
}
criterion_main!(benches);
