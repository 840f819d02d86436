//! Quick Monte Carlo of the estimator on the strapdown simulator (the figures of
//! `ins-health evaluate --scenario strapdown` without the CLI).
//!
//! `cargo run --release --example strapdown_eval -- RUNS HOURS [SIGMA_DEG_H TAU_S [NOMINAL_SIGMA NOMINAL_TAU]]`
use ins_health::evaluate::strapdown::{StrapdownScenario, monte_carlo};
use ins_health::model::GyroModel;
use ins_health::units::DEG_PER_HOUR;

fn arg(i: usize) -> Option<f64> {
    std::env::args().nth(i).and_then(|a| a.parse().ok())
}

fn main() {
    let runs = arg(1).unwrap_or(2.0) as usize;
    let hours = arg(2).unwrap_or(2.0);
    let sigma = arg(3).unwrap_or(1.0);
    let tau = arg(4).unwrap_or(3600.0);
    let nominal = (arg(5), arg(6));
    let imu = std::env::var_os("IMU").is_some();
    let latency = arg(7).unwrap_or(0.0);
    let out = monte_carlo(
        |seed| {
            let mut s = StrapdownScenario::reference(hours, seed);
            s.set_truth(GyroModel {
                tau,
                sigma: sigma * DEG_PER_HOUR,
            });
            if let (Some(ns), Some(nt)) = nominal {
                s.params.sigma_w_nominal = ns * DEG_PER_HOUR;
                s.params.tau_w_nominal = nt;
            }
            s.inputs.imu = imu;
            s.sim.gnss.latency_s = latency;
            s
        },
        1,
        runs,
    );
    for r in &out {
        println!("{}", serde_json::to_string(r).unwrap_or_default());
    }
}
