//! One plain (dense, single-model) coupled Kalman filter with the true drift model on the
//! strapdown simulator, for telling the error model, the flight-state derivation and
//! the bank apart when the estimator is inconsistent (the bank's clairvoyant filter
//! gives the same figures).
//!
//! `cargo run --release --example lin_probe -- SEED [LAT_DEG] [HEADING_DEG|-] [HOURS]`
//!
//! Environment: `ATT=flight|imu|true` (the attitude of `A`: from the INS velocity, the
//! INS's IMU, the truth), `REF=1|0` (`A` at the estimated errors, as the estimator
//! does, or at the INS state), `LARGE=1|0` (the large-angle terms), `SIMIMU=all|gyro|
//! accel` (the simulator's IMU errors), `BIAS_SD_DEG_H` (the turn-on gyro bias's prior sd,
//! deg/h, default 1), `SYN=1` (a synthetic truth drawn from the
//! filter's own linear model along the same flight: the figures of an exactly
//! consistent filter), `PRINT=s` (a line every `s` seconds). The last line gives, per
//! state (dV_E, dV_N, phi_E, phi_N, phi_U, dL) after the first 10 min, the share
//! within 3 and 2 sigma and the mean squared normalised error.

use ins_health::estimation::coupled::kinematics::{Kinematics, NavSample, enu_from_ned};
use ins_health::estimation::coupled::model::{
    self, ACC, BIAS, CoupledModel, DT, GYR, LAT, Mat, N, PE, PU, SCALE, State, Terms, VE, VN,
};
use ins_health::sim::strapdown::earth::meridian_radius;
use ins_health::sim::strapdown::{Event, InsSample, SimConfig, Simulator, TruthSample};
use ins_health::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};

fn arg(i: usize) -> Option<f64> {
    std::env::args().nth(i).and_then(|a| a.parse().ok())
}

fn env(name: &str, default: &str) -> String {
    std::env::var(name).unwrap_or_else(|_| default.to_string())
}

/// The truth in the model's state (SI): dV_E, dV_N, phi_E, phi_N, phi_U, dL.
fn truth_si(t: &TruthSample) -> [f64; 6] {
    let e = enu_from_ned();
    let dv = e * t.velocity_error_ned;
    let phi = e * t.attitude_error_ned;
    let dl = t.position_error_ned_m.x / (meridian_radius(t.lat_rad) + t.height_m);
    [dv.x, dv.y, phi.x, phi.y, phi.z, dl]
}

fn main() {
    let seed = arg(1).unwrap_or(6.0) as u64;
    let lat = arg(2).unwrap_or(55.0);
    let heading = arg(3);
    let hours = arg(4).unwrap_or(2.0);
    let att_src = env("ATT", "flight");
    let at_ref = env("REF", "1") == "1";
    let large = env("LARGE", "1") == "1";
    let every: f64 = env("PRINT", "0").parse().unwrap_or(0.0);
    let syn = env("SYN", "0") == "1";
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed + 1000);
    let mut normal = move || -> f64 { StandardNormal.sample(&mut rng) };
    let mut cfg = SimConfig::reference();
    cfg.seed = seed;
    cfg.duration_s = hours * 3600.0;
    cfg.profile.lat_rad = lat.to_radians();
    cfg.profile.initial_heading = heading.map(f64::to_radians);
    match env("SIMIMU", "all").as_str() {
        "gyro" => {
            cfg.imu.accel_gm_sigma_m_s2 = [0.0; 3];
            cfg.imu.accel_vrw_m_s_sqrt_s = [0.0; 3];
        }
        "accel" => {
            cfg.imu.gyro_gm_sigma_rad_s = [0.0; 3];
            cfg.imu.gyro_arw_rad_sqrt_s = [0.0; 3];
        }
        _ => {}
    }
    // The filter's drift model is the reference unit's whatever the simulator flies.
    let (sigma, tau) = (DEG_PER_HOUR, 3600.0);
    let m = CoupledModel {
        accel_sigma: 0.1 * MILLI_G,
        accel_tau: 1200.0,
        velocity_random_walk: 0.01 / 60.0,
        angle_random_walk: 0.005 * DEG_PER_HOUR * 60.0,
        latency_random_walk: 0.0,
        terms: Terms::default(),
    };
    let q = model::q_fixed(&m);
    let s2 = (sigma * SCALE[GYR]).powi(2);
    let site = (Some(cfg.profile.lat_rad), cfg.profile.altitude_m);
    let mut kin_ins = Kinematics::new(Terms::default(), site);
    let mut kin_true = Kinematics::new(Terms::default(), site);
    // The estimator's initial uncertainty (aid latency included, 0.1 s).
    let mut sd = [0.0; N];
    sd[VE] = 0.3;
    sd[VN] = 0.3;
    sd[PE] = 0.3 * MILLIRAD;
    sd[PE + 1] = 0.3 * MILLIRAD;
    sd[PU] = 2.0 * MILLIRAD;
    sd[LAT] = 1e-5;
    // The turn-on gyro bias's prior (the estimator's `gyro_bias_sigma`, 1 deg/h).
    let bias_sd: f64 = env("BIAS_SD_DEG_H", "1").parse().unwrap_or(1.0);
    for k in 0..3 {
        sd[ACC + k] = m.accel_sigma;
        sd[BIAS + k] = bias_sd * DEG_PER_HOUR;
        sd[GYR + k] = sigma;
    }
    sd[DT] = 0.1;
    let mut x = State::zeros();
    let mut p = Mat::from_diagonal(&State::from_fn(|k, _| (sd[k] * SCALE[k]).powi(2)));
    let mut x_syn: Option<State> = None;
    let e = enu_from_ned();
    let start = cfg.start_ns;
    let mut ins: Option<InsSample> = None;
    let mut aid: Option<Vector3<f64>> = None;
    let (mut f_sum, mut f_n) = (Vector3::zeros(), 0.0);
    let (mut in3, mut in2, mut z2, mut n) = ([0u64; 6], [0u64; 6], [0.0; 6], 0u64);
    let mut next_print = 0.0;
    for ev in Simulator::new(cfg).expect("valid config") {
        match ev {
            Event::Ins(s) => {
                let c: Matrix3<f64> = e * s.attitude.to_rotation_matrix().into_inner();
                f_sum += c * s.specific_force_body;
                f_n += 1.0;
                ins = Some(s);
            }
            Event::Gnss(g) => aid = Some(e * g.velocity_ned),
            Event::Truth(t) => {
                let (Some(s), Some(va)) = (ins.as_ref(), aid.take()) else {
                    continue;
                };
                let imu = att_src == "imu";
                let fs = kin_ins.step(&NavSample {
                    t_ns: s.stamp_ns,
                    velocity: e * s.velocity_ned,
                    attitude: imu.then(|| e * s.attitude.to_rotation_matrix().into_inner()),
                    specific_force: imu.then(|| f_sum / f_n),
                    position: Some((s.lat_rad, s.height_m)),
                });
                (f_sum, f_n) = (Vector3::zeros(), 0.0);
                let fs_true = kin_true.step(&NavSample {
                    t_ns: t.stamp_ns,
                    velocity: e * t.velocity_ned,
                    attitude: Some(e * t.attitude.to_rotation_matrix().into_inner()),
                    specific_force: None,
                    position: Some((t.lat_rad, t.height_m)),
                });
                // Both are given their position, so neither waits for one.
                let (Some(mut fs), Some(fs_true)) = (fs, fs_true) else {
                    continue;
                };
                if att_src == "true" {
                    fs.flight.attitude = fs_true.flight.attitude;
                    fs.from_imu = true;
                }
                if fs.dt > 0.0 {
                    if large {
                        fs.attitude_error_ref = Vector3::from_fn(|k, _| x[PE + k] / SCALE[PE + k]);
                    }
                    if at_ref {
                        fs.velocity_error_ref =
                            Vector3::new(x[VE] / SCALE[VE], x[VN] / SCALE[VN], 0.0);
                        fs.latitude_error_ref = x[LAT] / SCALE[LAT];
                    }
                    let (a, drive) = model::linearised_a(&m, &fs);
                    let d = model::step_base(&a, &q, fs.dt).for_tau(tau);
                    let qd = d.qd_fixed + d.qd_drift * s2;
                    x = d.phi * x;
                    x[VE] += drive[0];
                    x[VN] += drive[1];
                    if let Some(xs) = x_syn.as_mut() {
                        let eig = nalgebra::SymmetricEigen::new((qd + qd.transpose()) * 0.5);
                        let w =
                            State::from_fn(|k, _| eig.eigenvalues[k].max(0.0).sqrt() * normal());
                        *xs = d.phi * *xs + eig.eigenvectors * w;
                        xs[VE] += drive[0];
                        xs[VN] += drive[1];
                    }
                    p = d.phi * p * d.phi.transpose() + qd;
                    p = (p + p.transpose()) * 0.5;
                }
                if syn && x_syn.is_none() {
                    let l = p.cholesky().expect("P0 positive definite").l();
                    x_syn = Some(l * State::from_fn(|_, _| normal()));
                }
                let v = e * s.velocity_ned;
                let mut z = [v.x - va.x, v.y - va.y];
                let rows = model::observation_rows(fs.acceleration);
                if let Some(xs) = &x_syn {
                    for (ch, (i, hi, hj)) in rows.into_iter().enumerate() {
                        z[ch] = hi * xs[i] + hj * xs[DT] + 0.1 * normal();
                    }
                }
                for (ch, (i, hi, hj)) in rows.into_iter().enumerate() {
                    let mut h = State::zeros();
                    h[i] = hi;
                    h[DT] = hj;
                    let ph = p * h;
                    let k = ph / (h.dot(&ph) + 0.01);
                    x += k * (z[ch] - h.dot(&x));
                    let ikh = Mat::identity() - k * h.transpose();
                    p = ikh * p * ikh.transpose() + k * k.transpose() * 0.01;
                }
                let ts = (t.stamp_ns - start) as f64 * 1e-9;
                if ts < 600.0 {
                    continue;
                }
                let tr = match &x_syn {
                    Some(xs) => std::array::from_fn(|k| xs[k] / SCALE[k]),
                    None => truth_si(&t),
                };
                let nsig: [f64; 6] =
                    std::array::from_fn(|k| (x[k] - tr[k] * SCALE[k]) / p[(k, k)].sqrt());
                for k in 0..6 {
                    in3[k] += u64::from(nsig[k].abs() <= 3.0);
                    in2[k] += u64::from(nsig[k].abs() <= 2.0);
                    z2[k] += nsig[k] * nsig[k];
                }
                n += 1;
                if every > 0.0 && ts >= next_print {
                    next_print = ts + every;
                    println!(
                        "t {ts:6.0} s V_NED [{:5.0} {:5.0}] m/s | true dV [{:+.1} {:+.1}] m/s phi [{:+.2} {:+.2} {:+.2}] mrad dL {:+.2} mrad | normalised error dV {:+.1} {:+.1} phi {:+.1} {:+.1} {:+.1} | drift est [{:+.2} {:+.2} {:+.2}] true [{:+.2} {:+.2} {:+.2}] sd [{:.2} {:.2} {:.2}] deg/h",
                        t.velocity_ned.x,
                        t.velocity_ned.y,
                        tr[0],
                        tr[1],
                        tr[2] / MILLIRAD,
                        tr[3] / MILLIRAD,
                        tr[4] / MILLIRAD,
                        tr[5] / MILLIRAD,
                        nsig[0],
                        nsig[1],
                        nsig[2],
                        nsig[3],
                        nsig[4],
                        x[GYR],
                        x[GYR + 1],
                        x[GYR + 2],
                        t.gyro_gm_body.x / DEG_PER_HOUR,
                        t.gyro_gm_body.y / DEG_PER_HOUR,
                        t.gyro_gm_body.z / DEG_PER_HOUR,
                        p[(GYR, GYR)].sqrt(),
                        p[(GYR + 1, GYR + 1)].sqrt(),
                        p[(GYR + 2, GYR + 2)].sqrt(),
                    );
                }
            }
        }
    }
    let pct = |c: [u64; 6]| c.map(|i| format!("{:.2}", 100.0 * i as f64 / n.max(1) as f64));
    let z2 = z2.map(|v| format!("{:.3}", v / n.max(1) as f64));
    println!(
        "seed {seed} lat {lat} ATT={att_src} REF={at_ref} LARGE={large} SYN={syn}: within 3 sigma {} % | within 2 sigma {} % | mean z^2 {}",
        pct(in3).join(" "),
        pct(in2).join(" "),
        z2.join(" ")
    );
}
