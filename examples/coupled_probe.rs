//! The coupled bank alone on the strapdown simulator: consistency, identification and
//! time per step, for exploring the model outside the estimator.
//!
//! `cargo run --release --example coupled_probe -- [HOURS] [SEED] [SIGMA_DEG_H] [TAU_S] [TAU_CELLS] [SIGMA_CELLS]`

use std::time::Instant;

use ins_health::estimation::bank::log_grid;
use ins_health::estimation::coupled::bank::{CoupledBank, CoupledConfig, InitialSigmas};
use ins_health::estimation::coupled::kinematics::enu_from_ned;
use ins_health::estimation::coupled::model::{CoupledModel, PE, PN, PU, Terms, VE, VN};
use ins_health::estimation::model::GyroModel;
use ins_health::estimation::surface::GridConfig;
use ins_health::sim::coupled_feed::{CoupledFeed, Fed};
use ins_health::sim::strapdown::SimConfig;
use ins_health::units::{DEG_PER_HOUR, MILLI_G};

fn arg(i: usize, default: f64) -> f64 {
    std::env::args()
        .nth(i)
        .and_then(|a| a.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let hours = arg(1, 2.0);
    let seed = arg(2, 1.0) as u64;
    let sigma = arg(3, 1.0) * DEG_PER_HOUR;
    let tau = arg(4, 3600.0);
    let nt = arg(5, 13.0) as usize;
    let ns = arg(6, 17.0) as usize;
    let mut cfg = SimConfig::reference();
    cfg.duration_s = hours * 3600.0;
    cfg.seed = seed;
    cfg.imu.gyro_gm_sigma_rad_s = [sigma; 3];
    cfg.imu.gyro_gm_tau_s = [tau; 3];
    let model = CoupledModel {
        accel_sigma: 0.1 * MILLI_G,
        accel_tau: 1200.0,
        velocity_random_walk: 0.01 / 60.0,
        angle_random_walk: 0.005 * DEG_PER_HOUR * 60.0,
        latency_random_walk: 0.0,
        terms: Terms::default(),
    };
    let bank_cfg = CoupledConfig {
        model,
        grid: GridConfig {
            nominal: GyroModel { tau, sigma },
            taus: log_grid(60.0, 36000.0, nt),
            sigmas: log_grid(0.001 * DEG_PER_HOUR, 10.0 * DEG_PER_HOUR, ns),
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
    };
    let mut bank = CoupledBank::new(bank_cfg);
    let ned = enu_from_ned();
    let start = cfg.start_ns;
    let (mut inside, mut n) = ([0u64; 5], 0u64);
    let mut gated = 0u64;
    let mut steps = 0u64;
    let mut bank_time = 0.0;
    let mut sq_tilt = 0.0;
    let mut n_tilt = 0u64;
    for fed in CoupledFeed::new(cfg).expect("valid config") {
        match fed {
            Fed::Step(fs, z) => {
                let t0 = Instant::now();
                let r = bank.step(&fs, z, [0.01; 2], 6.0).expect("finite input");
                bank_time += t0.elapsed().as_secs_f64();
                steps += 1;
                gated += u64::from(!r[0].1 || !r[1].1);
                if steps.is_multiple_of(100) {
                    bank.renormalise();
                }
            }
            Fed::Truth(t) => {
                let ts = (t.stamp_ns - start) as f64 * 1e-9;
                if ts < 600.0 {
                    continue;
                }
                let dv = t.velocity_error_ned;
                let phi = ned * t.attitude_error_ned;
                let m = bank.mixture(0);
                let est = [m.x[VE], m.x[VN], m.x[PE], m.x[PN], m.x[PU]];
                let sd = [VE, VN, PE, PN, PU].map(|i| m.p[(i, i)].sqrt());
                let truth = [dv.y, dv.x, phi.x, phi.y, phi.z];
                for k in 0..5 {
                    inside[k] += u64::from((est[k] - truth[k]).abs() <= 3.0 * sd[k]);
                }
                if ts >= 3600.0 {
                    sq_tilt += (est[2] - truth[2]).powi(2) + (est[3] - truth[3]).powi(2);
                    n_tilt += 2;
                }
                n += 1;
                if n.is_multiple_of(6000) {
                    let id = bank.identify(0);
                    println!(
                        "t {:6.0} s  GLR {:7.1}  sigma {:.3} [{:.3}, {:.3}] deg/h  tau {:.0} [{:.0}, {:.0}] s  q/q_true {:.2}  azimuth err {:+.3} mrad (sd {:.3})",
                        ts,
                        bank.glr(0),
                        id.sigma / DEG_PER_HOUR,
                        id.sigma_lo / DEG_PER_HOUR,
                        id.sigma_hi / DEG_PER_HOUR,
                        id.tau,
                        id.tau_lo,
                        id.tau_hi,
                        id.q / GyroModel { tau, sigma }.q(),
                        (est[4] - truth[4]) * 1e3,
                        sd[4] * 1e3
                    );
                }
            }
        }
    }
    let frac = inside.map(|i| i as f64 / n as f64);
    println!(
        "within 3 sigma after 10 min: dV_E {:.4} dV_N {:.4} phi_E {:.4} phi_N {:.4} phi_U {:.4}",
        frac[0], frac[1], frac[2], frac[3], frac[4]
    );
    println!(
        "RMS tilt error after 1 h: {:.1} urad",
        (sq_tilt / n_tilt.max(1) as f64).sqrt() * 1e6
    );
    println!("aid samples gated: {gated} of {steps}");
    println!(
        "bank: {} cells, {:.1} us per step, {:.2} s for {hours} h",
        bank.config().grid.taus.len() * bank.config().grid.sigmas.len() + 1,
        bank_time / steps as f64 * 1e6,
        bank_time
    );
}
