//! System tests of the simulator: exactness, textbook error responses,
//! azimuth x specific force, profile, GNSS latency, determinism, speed.
//!
//! The analytic responses are those of the linearised error equations for a
//! vehicle at rest with the vertical channel held (Titterton & Weston ch.
//! 12.3; Groves ch. 14.2), with phi and dV as defined in the crate doc:
//!
//! ```text
//! dV_N' = g phi_E + b_N,  phi_E' = -dV_N/(R_N+h) - eps_E
//! dV_E' = -g phi_N + b_E, phi_N' =  dV_E/(R_E+h) - eps_N
//! ```

use super::earth::{G0_STANDARD_M_S2, Local, OMEGA_IE_RAD_S};
use super::imu::{ConstantBias, DEG_PER_H};
use super::profile::Profile;
use super::*;
use std::f64::consts::PI;

const LAT_55: f64 = 55.0 * PI / 180.0;

/// Stationary at 55 N, 10 km, heading north (body x = N, y = E, z = D):
/// body-axis errors are NED errors.
fn stationary_config(duration_s: f64, earth_rotation: bool) -> SimConfig {
    let mut cfg = SimConfig::reference().error_free();
    cfg.duration_s = duration_s;
    cfg.earth_rotation = earth_rotation;
    cfg.profile = ProfileConfig::stationary(LAT_55, 10_000.0, 0.0);
    cfg
}

fn truths(cfg: SimConfig) -> Vec<TruthSample> {
    Simulator::new(cfg).unwrap().truths(1).collect()
}

fn time_s(cfg: &SimConfig, stamp_ns: i64) -> f64 {
    (stamp_ns - cfg.start_ns) as f64 * 1e-9
}

/// Schuler frequencies (rad/s) of the north and east channels at the
/// stationary position of `stationary_config`.
fn schuler(cfg: &SimConfig) -> (f64, f64, f64) {
    let p = &cfg.profile;
    let loc = Local::new(p.lat_rad);
    let g = loc.gravity(p.altitude_m);
    let rn = loc.r_n_m + p.altitude_m;
    let re = loc.r_e_m + p.altitude_m;
    ((g / rn).sqrt(), (g / re).sqrt(), g)
}

/// max |sim - model| / max |model| over the samples.
fn rel_dev(sim: impl Iterator<Item = f64>, model: impl Iterator<Item = f64>) -> f64 {
    let (mut dev, mut amp) = (0.0f64, 0.0f64);
    for (s, m) in sim.zip(model) {
        dev = dev.max((s - m).abs());
        amp = amp.max(m.abs());
    }
    dev / amp
}

#[test]
fn exactness_reference_profile_2h() {
    let cfg = SimConfig::reference().error_free();
    let (mut dv, mut phi, mut pos) = (0.0f64, 0.0f64, 0.0f64);
    let (mut max_bank, mut h_lo, mut h_hi, mut v_lo, mut v_hi) =
        (0.0f64, 1e9f64, 0.0f64, 1e9f64, 0.0f64);
    for t in truths(cfg) {
        dv = dv.max(t.velocity_error_ned.norm());
        phi = phi.max(t.attitude_error_ned.norm());
        pos = pos.max(t.position_error_ned_m.norm());
        max_bank = max_bank.max(t.attitude.euler_angles().0.abs());
        h_lo = h_lo.min(t.height_m);
        h_hi = h_hi.max(t.height_m);
        v_lo = v_lo.min(t.velocity_ned.norm());
        v_hi = v_hi.max(t.velocity_ned.norm());
    }
    println!("exactness 2 h: max |dV| = {dv:.2e} m/s, |phi| = {phi:.2e} rad, |dp| = {pos:.2e} m");
    // The run did manoeuvre: turns, climbs, speed changes.
    assert!(max_bank > 15f64.to_radians() && h_hi - h_lo > 100.0 && v_hi - v_lo > 10.0);
    assert!(dv < 1e-8, "{dv}");
    assert!(phi < 1e-10, "{phi}");
    assert!(pos < 1e-4, "{pos}");
}

#[test]
fn north_accel_bias_schuler_and_period() {
    let b = 1e-3; // m/s^2, about 0.1 mg
    let mut cfg = stationary_config(3.0 * 3600.0, false);
    cfg.imu.accel_bias = ConstantBias::Fixed([b, 0.0, 0.0]);
    let (ws, _, _) = schuler(&cfg);
    let ts = truths(cfg.clone());
    let t: Vec<f64> = ts.iter().map(|s| time_s(&cfg, s.stamp_ns)).collect();
    let dev = rel_dev(
        ts.iter().map(|s| s.velocity_error_ned.x),
        t.iter().map(|t| b / ws * (ws * t).sin()),
    );
    let east = ts
        .iter()
        .map(|s| s.velocity_error_ned.y.abs())
        .fold(0.0, f64::max);
    println!(
        "north accel bias: rel. deviation from (b/ws) sin(ws t) = {dev:.2e}, max |dV_E| = {east:.1e}"
    );
    assert!(dev < 0.01, "{dev}");
    assert!(east < 1e-9, "{east}");

    // Zero crossings of dV_N (linear interpolation between 10 Hz samples).
    let mut crossings = Vec::new();
    for i in 1..ts.len() {
        let (a, c) = (ts[i - 1].velocity_error_ned.x, ts[i].velocity_error_ned.x);
        if t[i - 1] > 100.0 && a.signum() != c.signum() {
            crossings.push(t[i - 1] + (t[i] - t[i - 1]) * a / (a - c));
        }
    }
    assert_eq!(crossings.len(), 4, "{crossings:?}");
    let period = (crossings[3] - crossings[1] + crossings[2] - crossings[0]) / 2.0;
    let expected = 2.0 * PI / ws;
    println!(
        "Schuler period from zero crossings: {:.2} s = {:.3} min (2 pi sqrt((R_N+h)/g) = {:.2} s; 84.4 min = 5064 s)",
        period,
        period / 60.0,
        expected
    );
    assert!((period / expected - 1.0).abs() < 0.005);
    assert!((period / 5064.0 - 1.0).abs() < 0.005);
}

#[test]
fn gyro_bias_east_and_north_responses() {
    let eps = 0.1 * DEG_PER_H;
    // East gyro (body y): north channel.
    let mut cfg = stationary_config(7200.0, false);
    cfg.imu.gyro_bias = ConstantBias::Fixed([0.0, eps, 0.0]);
    let (ws_n, ws_e, g) = schuler(&cfg);
    let rn = g / (ws_n * ws_n);
    let re = g / (ws_e * ws_e);
    let ts = truths(cfg.clone());
    let t: Vec<f64> = ts.iter().map(|s| time_s(&cfg, s.stamp_ns)).collect();
    let dv = rel_dev(
        ts.iter().map(|s| s.velocity_error_ned.x),
        t.iter().map(|t| -rn * eps * (1.0 - (ws_n * t).cos())),
    );
    let tilt = rel_dev(
        ts.iter().map(|s| s.attitude_error_ned.y),
        t.iter().map(|t| -eps / ws_n * (ws_n * t).sin()),
    );
    println!("east gyro bias: rel. dev. dV_N {dv:.2e}, phi_E {tilt:.2e}");
    assert!(dv < 0.01 && tilt < 0.01);

    // North gyro (body x): east channel.
    cfg.imu.gyro_bias = ConstantBias::Fixed([eps, 0.0, 0.0]);
    let ts = truths(cfg.clone());
    let dv = rel_dev(
        ts.iter().map(|s| s.velocity_error_ned.y),
        t.iter().map(|t| re * eps * (1.0 - (ws_e * t).cos())),
    );
    let tilt = rel_dev(
        ts.iter().map(|s| s.attitude_error_ned.x),
        t.iter().map(|t| -eps / ws_e * (ws_e * t).sin()),
    );
    println!("north gyro bias: rel. dev. dV_E {dv:.2e}, phi_N {tilt:.2e}");
    assert!(dv < 0.01 && tilt < 0.01);
}

#[test]
fn initial_tilt_response() {
    let phi0 = 0.3e-3;
    let mut cfg = stationary_config(7200.0, false);
    cfg.initial.tilt_east_rad = InitialError::Fixed(phi0);
    let (ws, _, g) = schuler(&cfg);
    let ts = truths(cfg.clone());
    let t: Vec<f64> = ts.iter().map(|s| time_s(&cfg, s.stamp_ns)).collect();
    let dv = rel_dev(
        ts.iter().map(|s| s.velocity_error_ned.x),
        t.iter().map(|t| g * phi0 / ws * (ws * t).sin()),
    );
    let tilt = rel_dev(
        ts.iter().map(|s| s.attitude_error_ned.y),
        t.iter().map(|t| phi0 * (ws * t).cos()),
    );
    println!("initial east tilt: rel. dev. dV_N {dv:.2e}, phi_E {tilt:.2e}");
    assert!(dv < 0.01 && tilt < 0.01);
}

/// Linearised stationary error model with Earth rate (test reference only):
/// x = [dL, dlambda, dV_N, dV_E, phi_N, phi_E, phi_D], vertical held.
fn linear_stationary_rates(x: &[f64; 7], lat: f64, h: f64, b_ned: &Vector3<f64>) -> [f64; 7] {
    let loc = Local::new(lat);
    let g = loc.gravity(h);
    let (rn, re) = (loc.r_n_m + h, loc.r_e_m + h);
    let (sl, cl) = lat.sin_cos();
    let w_ie = Vector3::new(OMEGA_IE_RAD_S * cl, 0.0, -OMEGA_IE_RAD_S * sl);
    let dv = Vector3::new(x[2], x[3], 0.0);
    let phi = Vector3::new(x[4], x[5], x[6]);
    let f = Vector3::new(0.0, 0.0, -g);
    let dv_dot = f.cross(&phi) + b_ned - 2.0 * w_ie.cross(&dv);
    let d_w_ie = Vector3::new(
        -OMEGA_IE_RAD_S * sl * x[0],
        0.0,
        -OMEGA_IE_RAD_S * cl * x[0],
    );
    let d_w_en = Vector3::new(x[3] / re, -x[2] / rn, -x[3] * sl / (cl * re));
    let phi_dot = -w_ie.cross(&phi) + d_w_ie + d_w_en;
    [
        x[2] / rn,
        x[3] / (re * cl),
        dv_dot.x,
        dv_dot.y,
        phi_dot.x,
        phi_dot.y,
        phi_dot.z,
    ]
}

#[test]
fn earth_rate_couples_north_and_east() {
    let b = 1e-3;
    let mut cfg = stationary_config(7200.0, true);
    cfg.imu.accel_bias = ConstantBias::Fixed([b, 0.0, 0.0]);
    let ts = truths(cfg.clone());

    // RK4 of the linear model at 0.1 s, sampled at the truth stamps (10 Hz).
    let b_ned = Vector3::new(b, 0.0, 0.0);
    let (lat, h) = (cfg.profile.lat_rad, cfg.profile.altitude_m);
    let mut x = [0.0; 7];
    let dt = 0.1;
    let mut model = Vec::with_capacity(ts.len());
    for _ in 0..ts.len() {
        let add = |x: &[f64; 7], k: &[f64; 7], s: f64| std::array::from_fn(|i| x[i] + s * k[i]);
        let k1 = linear_stationary_rates(&x, lat, h, &b_ned);
        let k2 = linear_stationary_rates(&add(&x, &k1, dt / 2.0), lat, h, &b_ned);
        let k3 = linear_stationary_rates(&add(&x, &k2, dt / 2.0), lat, h, &b_ned);
        let k4 = linear_stationary_rates(&add(&x, &k3, dt), lat, h, &b_ned);
        x = std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        model.push(x);
    }
    let dev_n = rel_dev(
        ts.iter().map(|s| s.velocity_error_ned.x),
        model.iter().map(|m| m[2]),
    );
    let dev_e = rel_dev(
        ts.iter().map(|s| s.velocity_error_ned.y),
        model.iter().map(|m| m[3]),
    );
    let max_e = ts
        .iter()
        .map(|s| s.velocity_error_ned.y.abs())
        .fold(0.0, f64::max);
    println!(
        "Earth rate 55 N, north accel bias: max |dV_E| = {max_e:.3} m/s; rel. dev. from the linear model N {dev_n:.2e}, E {dev_e:.2e}"
    );
    assert!(max_e > 0.1, "the coupling must be visible: {max_e}");
    assert!(dev_n < 0.02 && dev_e < 0.02);

    // Early growth: dV_E ~ Omega sin L b t^2 (from the Coriolis term
    // 2 Omega sin L dV_N with dV_N ~ b t), (1 - (ws t)^2/12) close to 1.
    let s = &ts[1199]; // t = 120 s
    let t = time_s(&cfg, s.stamp_ns);
    let early = OMEGA_IE_RAD_S * lat.sin() * b * t * t;
    let ratio = s.velocity_error_ned.y / early;
    println!("dV_E(120 s) / (Omega sin L b t^2) = {ratio:.4}");
    assert!((ratio - 1.0).abs() < 0.02, "{ratio}");

    // Without Earth rotation the east channel stays at rounding level
    // (see north_accel_bias_schuler_and_period).
}

#[test]
fn azimuth_error_times_specific_force_in_turn() {
    let mut cfg = SimConfig::reference().error_free();
    cfg.duration_s = 400.0;
    cfg.profile.speed_changes = false;
    cfg.profile.climbs = false;
    cfg.profile.leg_duration_s = [30.0, 40.0];
    cfg.profile.initial_heading = Some(0.3);
    cfg.profile.initial_speed_m_s = Some(200.0);
    cfg.initial.azimuth_rad = InitialError::Fixed(1e-3);
    let ts = truths(cfg.clone());
    let banked: Vec<bool> = ts
        .iter()
        .map(|s| s.attitude.euler_angles().0.abs() > 1f64.to_radians())
        .collect();
    let start = banked.iter().position(|&b| b).unwrap();
    let end = start + banked[start..].iter().position(|&b| !b).unwrap() - 1;
    let dt = 0.1;
    let mut predicted = Vector3::zeros();
    for i in start..end {
        let r = |s: &TruthSample| s.specific_force_ned.cross(&s.attitude_error_ned);
        predicted += 0.5 * dt * (r(&ts[i]) + r(&ts[i + 1]));
    }
    let mut actual = ts[end].velocity_error_ned - ts[start].velocity_error_ned;
    predicted.z = 0.0;
    actual.z = 0.0;
    let rel = (actual - predicted).norm() / predicted.norm();
    println!(
        "turn of {:.1} s: change of dV_h = [{:.4}, {:.4}] m/s, int (f^n x phi)_h = [{:.4}, {:.4}] m/s, rel. diff {rel:.2e}",
        (end - start) as f64 * dt,
        actual.x,
        actual.y,
        predicted.x,
        predicted.y
    );
    assert!(predicted.norm() > 0.05);
    assert!(rel < 0.03, "{rel}");

    // Mid-turn rate over 2 s against (f^n x phi)_h at the centre.
    let m = (start + end) / 2;
    let rate = (ts[m + 10].velocity_error_ned - ts[m - 10].velocity_error_ned) / 2.0;
    let pred = ts[m].specific_force_ned.cross(&ts[m].attitude_error_ned);
    let rel_rate = (rate.xy() - pred.xy()).norm() / pred.xy().norm();
    println!("mid-turn dV rate rel. diff from f^n x phi: {rel_rate:.2e}");
    assert!(rel_rate < 0.03, "{rel_rate}");
}

#[test]
fn profile_properties_2h() {
    let cfg = SimConfig::reference();
    let dt = 1.0 / cfg.imu_rate_hz;
    let p = &cfg.profile;
    let eps = 1e-9;
    let states: Vec<_> = Profile::new(p, dt, cfg.seed).take(720_001).collect();
    let (mut turns, mut leg_start, mut max_leg, mut turn_start) = (0, 0.0, 0.0f64, 0usize);
    let mut max_bank_in_turn = 0.0f64;
    let (mut turn_min, mut turn_max) = (f64::MAX, 0.0f64);
    let (mut h_lo, mut h_hi, mut w_max) = (f64::MAX, f64::MIN, 0.0f64);
    let (mut v_lo, mut v_hi, mut a_max) = (f64::MAX, f64::MIN, 0.0f64);
    for (i, s) in states.iter().enumerate() {
        assert!(s.speed_m_s >= 180.0 - eps && s.speed_m_s <= 235.0 + eps);
        v_lo = v_lo.min(s.speed_m_s);
        v_hi = v_hi.max(s.speed_m_s);
        h_lo = h_lo.min(s.nav.pos.h_m);
        h_hi = h_hi.max(s.nav.pos.h_m);
        w_max = w_max.max(s.climb_rate_m_s.abs());
        let (roll, pitch, _) = s.nav.att.euler_angles();
        assert!((pitch - s.flight_path_rad).abs() < 1e-9);
        assert!((roll - s.bank_rad).abs() < 1e-9);
        if i > 0 {
            a_max = a_max.max((s.speed_m_s - states[i - 1].speed_m_s).abs() / dt);
            let was = states[i - 1].turning;
            if s.turning && !was {
                turns += 1;
                turn_start = i;
                max_leg = max_leg.max(s.t_s - leg_start);
                max_bank_in_turn = 0.0;
            } else if !s.turning && was {
                leg_start = s.t_s;
                let bank = max_bank_in_turn.to_degrees();
                assert!((15.0 - 1e-6..=30.0 + 1e-6).contains(&bank), "bank {bank}");
                // Heading change of the turn.
                let mut dpsi = 0.0;
                for j in turn_start..i {
                    dpsi += earth::wrap_pi(states[j + 1].heading_rad - states[j].heading_rad);
                }
                let dpsi = dpsi.abs().to_degrees();
                assert!((29.0..=181.0).contains(&dpsi), "turn {dpsi} deg");
                turn_min = turn_min.min(dpsi);
                turn_max = turn_max.max(dpsi);
            }
        }
        if s.turning {
            max_bank_in_turn = max_bank_in_turn.max(s.bank_rad.abs());
        } else {
            assert_eq!(s.bank_rad, 0.0);
        }
    }
    println!(
        "profile 2 h: {turns} turns of {turn_min:.1}-{turn_max:.1} deg, longest leg {max_leg:.1} s, speed {v_lo:.1}-{v_hi:.1} m/s, |dV/dt| <= {a_max:.3} m/s^2, h {h_lo:.0}-{h_hi:.0} m, |w| <= {w_max:.2} m/s"
    );
    assert!(turns >= 12, "{turns}");
    assert!(max_leg <= 300.0 + 2.0 * dt, "{max_leg}");
    assert!(a_max <= 1.0 + 1e-6);
    assert!(v_hi - v_lo > 20.0);
    assert!(w_max <= 10.0 + 1e-9 && w_max > 3.0);
    assert!(h_lo > 9_400.0 && h_hi < 10_600.0);

    // Coordinated: the body lateral specific force is only the Coriolis and
    // transport part (< 0.05 m/s^2); f_z ~ -g / cos(bank) up to the
    // vertical acceleration (<= 0.3 m/s^2, 3 %) and the flight-path angle.
    let (mut fy_max, mut fz_dev) = (0.0f64, 0.0f64);
    for t in truths(SimConfig::reference().error_free()) {
        fy_max = fy_max.max(t.specific_force_body.y.abs());
        let roll = t.attitude.euler_angles().0;
        let g = earth::gravity(t.lat_rad, t.height_m);
        fz_dev = fz_dev.max((t.specific_force_body.z * roll.cos() / -g - 1.0).abs());
    }
    println!("max |f_y body| = {fy_max:.4} m/s^2, max |f_z cos(bank) / -g - 1| = {fz_dev:.4}");
    assert!(fy_max < 0.05, "{fy_max}");
    assert!(fz_dev < 0.04, "{fz_dev}");
}

fn latency_config(latency_s: f64) -> SimConfig {
    let mut cfg = SimConfig::reference().error_free();
    cfg.duration_s = 300.0;
    cfg.profile.leg_duration_s = [20.0, 30.0];
    cfg.gnss.latency_s = latency_s;
    cfg
}

#[test]
fn gnss_latency_is_delayed_truth() {
    // Latency of two GNSS periods: the GNSS equals the truth 2 epochs back.
    let cfg = latency_config(0.2);
    let (mut gnss, mut truth) = (Vec::new(), Vec::new());
    for e in Simulator::new(cfg.clone()).unwrap() {
        match e {
            Event::Gnss(g) => gnss.push(g),
            Event::Truth(t) => truth.push(*t),
            Event::Ins(_) => {}
        }
    }
    assert_eq!(gnss.len(), 3000);
    for i in 2..gnss.len() {
        assert_eq!(gnss[i].velocity_ned, truth[i - 2].velocity_ned);
        assert_eq!(truth[i].gnss_latency_s, 0.2);
    }

    // A latency that is not a multiple of the IMU step: compare with the
    // true trajectory at t - d interpolated from the profile.
    let d = 0.137;
    let cfg = latency_config(d);
    let dt = 1.0 / cfg.imu_rate_hz;
    let states: Vec<_> = Profile::new(&cfg.profile, dt, cfg.seed)
        .take(30_001)
        .collect();
    let mut max_err = 0.0f64;
    let mut max_lag_effect = 0.0f64;
    for e in Simulator::new(cfg.clone()).unwrap() {
        if let Event::Gnss(g) = e {
            let tau = (time_s(&cfg, g.stamp_ns) - d) / dt;
            let j = tau.floor() as usize;
            let fr = tau - j as f64;
            let v = states[j].nav.vel * (1.0 - fr) + states[j + 1].nav.vel * fr;
            max_err = max_err.max((g.velocity_ned - v).norm());
            let now = states[(time_s(&cfg, g.stamp_ns) / dt).round() as usize]
                .nav
                .vel;
            max_lag_effect = max_lag_effect.max((g.velocity_ned - now).norm());
        }
    }
    println!(
        "latency {d} s: max |V_gnss - V_true(t - d)| = {max_err:.1e} m/s (lag effect up to {max_lag_effect:.3} m/s)"
    );
    assert!(max_err < 1e-9);
    assert!(max_lag_effect > 0.05);
}

#[test]
fn gnss_noise_and_outliers() {
    let mut cfg = SimConfig::reference().error_free();
    cfg.duration_s = 600.0;
    cfg.gnss.velocity_sd_m_s = 0.1;
    cfg.gnss.outlier_probability = 0.05;
    let (mut gnss, mut truth) = (Vec::new(), Vec::new());
    for e in Simulator::new(cfg).unwrap() {
        match e {
            Event::Gnss(g) => gnss.push(g),
            Event::Truth(t) => truth.push(*t),
            Event::Ins(_) => {}
        }
    }
    let (mut n_out, mut sum2, mut n) = (0, 0.0, 0);
    for (g, t) in gnss.iter().zip(&truth) {
        let e = g.velocity_ned - t.velocity_ned;
        if t.gnss_outlier {
            n_out += 1;
            let m = e.xy().norm();
            assert!((4.5..=20.5).contains(&m), "{m}");
        } else {
            sum2 += e.norm_squared();
            n += 1;
        }
    }
    let sd = (sum2 / (3.0 * f64::from(n))).sqrt();
    let frac = f64::from(n_out) / gnss.len() as f64;
    println!("GNSS noise sd {sd:.4} m/s, outlier fraction {frac:.4}");
    assert!((sd / 0.1 - 1.0).abs() < 0.05);
    assert!((frac - 0.05).abs() < 0.015);
}

#[test]
fn determinism_and_stream_independence() {
    let mut cfg = SimConfig::reference();
    cfg.duration_s = 300.0;
    let a: Vec<Event> = Simulator::new(cfg.clone()).unwrap().collect();
    let b: Vec<Event> = Simulator::new(cfg.clone()).unwrap().collect();
    assert_eq!(a, b);
    assert!(a.windows(2).all(|w| w[0].stamp_ns() <= w[1].stamp_ns()));
    let n_ins = a.iter().filter(|e| matches!(e, Event::Ins(_))).count();
    let n_gnss = a.iter().filter(|e| matches!(e, Event::Gnss(_))).count();
    let n_truth = a.iter().filter(|e| matches!(e, Event::Truth(_))).count();
    assert_eq!((n_ins, n_gnss, n_truth), (15_000, 3_000, 3_000));
    assert_eq!(a[0].stamp_ns(), cfg.start_ns + 20_000_000);

    let mut other = cfg.clone();
    other.seed = 2;
    let c: Vec<Event> = Simulator::new(other).unwrap().collect();
    assert_ne!(a, c);

    // Only the GNSS noise changes: INS outputs and INS errors identical.
    let mut noisy = cfg.clone();
    noisy.gnss.velocity_sd_m_s = 0.5;
    noisy.gnss.outlier_probability = 0.1;
    let d: Vec<Event> = Simulator::new(noisy).unwrap().collect();
    let mut gnss_differ = false;
    for (x, y) in a.iter().zip(&d) {
        match (x, y) {
            (Event::Ins(p), Event::Ins(q)) => assert_eq!(p, q),
            (Event::Truth(p), Event::Truth(q)) => {
                assert_eq!(p.velocity_error_ned, q.velocity_error_ned);
                assert_eq!(p.attitude_error_ned, q.attitude_error_ned);
                assert_eq!(p.gyro_gm_body, q.gyro_gm_body);
            }
            (Event::Gnss(p), Event::Gnss(q)) => gnss_differ |= p != q,
            _ => panic!("event order differs"),
        }
    }
    assert!(gnss_differ);

    // Every 5th truth only.
    let every5: Vec<TruthSample> = Simulator::new(cfg).unwrap().truths(5).collect();
    let all: Vec<&TruthSample> = a
        .iter()
        .filter_map(|e| match e {
            Event::Truth(t) => Some(t.as_ref()),
            _ => None,
        })
        .collect();
    assert_eq!(every5.len(), 600);
    assert_eq!(&every5[0], all[4]);
}

#[test]
fn initial_errors_and_ins_output() {
    let mut cfg = SimConfig::reference().error_free();
    cfg.duration_s = 10.0;
    cfg.initial.azimuth_rad = InitialError::Fixed(1e-3);
    cfg.initial.velocity_north_m_s = InitialError::Fixed(0.2);
    let sim = Simulator::new(cfg).unwrap();
    let drawn = *sim.drawn_errors();
    assert_eq!(drawn.attitude_error_ned, Vector3::new(0.0, 0.0, 1e-3));
    let events: Vec<Event> = sim.collect();
    for e in &events {
        if let Event::Truth(t) = e {
            assert!((t.attitude_error_ned.z - 1e-3).abs() < 1e-5);
            assert!(t.attitude_error_ned.xy().norm() < 1e-6);
        }
    }
    // INS IMU averages against the true specific force and rate (error-free
    // IMU, steady flight): equal to the interval-average accuracy.
    let mut pairs = 0;
    for w in events.windows(3) {
        if let (Event::Ins(i), Event::Gnss(_), Event::Truth(t)) = (&w[0], &w[1], &w[2]) {
            assert!((i.specific_force_body - t.specific_force_body).norm() < 1e-3);
            assert!((i.angular_rate_body - t.angular_rate_body).norm() < 1e-5);
            // phi_D = +1 mrad: the computed heading is the true one - 1 mrad.
            let heading_err =
                earth::wrap_pi(i.attitude.euler_angles().2 - t.attitude.euler_angles().2);
            assert!((heading_err + 1e-3).abs() < 1e-5, "{heading_err}");
            pairs += 1;
        }
    }
    assert_eq!(pairs, 100);
}

#[test]
fn gyro_drift_change_in_flight() {
    let mut cfg = SimConfig::reference().error_free();
    cfg.duration_s = 100.0;
    cfg.imu.gyro_gm_sigma_rad_s = [DEG_PER_H; 3];
    cfg.imu.gyro_change_at = Some(50.0);
    cfg.imu.gyro_change_sigma_rad_s = [5.0 * DEG_PER_H; 3];
    cfg.imu.gyro_change_tau_s = [600.0; 3];
    for t in truths(cfg.clone()) {
        let ts = time_s(&cfg, t.stamp_ns);
        // The truth at t reports the interval ending at t; the change applies
        // to the intervals starting at or after 50 s.
        let (s, tau) = if ts <= 50.0 + 1e-9 {
            (DEG_PER_H, 3600.0)
        } else {
            (5.0 * DEG_PER_H, 600.0)
        };
        assert_eq!(t.gyro_gm_sigma_rad_s, [s; 3], "t = {ts}");
        assert_eq!(t.gyro_gm_tau_s, [tau; 3]);
        assert_eq!(t.gyro_error_body, t.gyro_gm_body);
    }
}

#[test]
fn validation_rejects_bad_configs() {
    assert!(SimConfig::reference().validate().is_ok());
    let bad: [fn(&mut SimConfig); 15] = [
        |c| c.imu_rate_hz = 0.0,
        |c| c.ins_rate_hz = 30.0,
        |c| c.gnss_rate_hz = 200.0,
        |c| c.gnss_rate_hz = f64::NAN,
        |c| c.duration_s = -1.0,
        |c| c.profile.lat_rad = 86f64.to_radians(),
        |c| c.profile.speed_range_m_s = [235.0, 180.0],
        |c| c.profile.initial_speed_m_s = Some(0.0),
        |c| c.imu.gyro_gm_tau_s = [0.0; 3],
        |c| c.imu.accel_gm_sigma_m_s2 = [-1.0; 3],
        |c| c.gnss.latency_s = 11.0,
        |c| c.gnss.outlier_probability = 1.5,
        |c| c.output.truth_every = 0,
        |c| c.initial.azimuth_rad = InitialError::Random { sd: -1.0 },
        |c| c.start_ns = i64::MAX - 10,
    ];
    for (i, f) in bad.iter().enumerate() {
        let mut c = SimConfig::reference();
        f(&mut c);
        assert!(c.validate().is_err(), "case {i}");
        assert!(Simulator::new(c).is_err(), "case {i}");
    }
    // Stationary is fine with straight_and_level.
    assert!(stationary_config(10.0, true).validate().is_ok());
}

#[test]
fn specific_force_units() {
    // At rest the accelerometers read -g in body z (up is -z).
    let cfg = stationary_config(1.0, true);
    let t = truths(cfg).pop().unwrap();
    let g = earth::gravity(LAT_55, 10_000.0);
    assert!((t.specific_force_body - Vector3::new(0.0, 0.0, -g)).norm() < 1e-9);
    assert!((t.angular_rate_body.norm() - OMEGA_IE_RAD_S).abs() < 1e-12);
    assert!(g < G0_STANDARD_M_S2);
}

#[test]
fn timing_reference_2h() {
    let cfg = SimConfig::reference();
    let t0 = std::time::Instant::now();
    let n = Simulator::new(cfg).unwrap().count();
    let full = t0.elapsed();
    let t0 = std::time::Instant::now();
    let m = Simulator::new(SimConfig::reference())
        .unwrap()
        .truths(10)
        .count();
    println!(
        "2 h reference run: {n} events in {:.3} s; truth every 10th epoch only ({m} samples): {:.3} s",
        full.as_secs_f64(),
        t0.elapsed().as_secs_f64()
    );
    assert_eq!(n, 360_000 + 72_000 + 72_000);
}
