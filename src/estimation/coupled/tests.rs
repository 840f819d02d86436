//! Tests of the coupled model: its discretisation against a fine integration, its
//! reduction to the paper's model, and one filter against the strapdown simulator
//! (which integrates the navigation equations and shares no code with this model).

use nalgebra::{Matrix3, Vector3};

use super::bank::{CoupledBank, CoupledConfig, InitialSigmas, channel_map};
use super::kinematics::enu_from_ned;
use super::model::*;
use crate::estimation::model::{GyroModel, LoopModel};
use crate::estimation::surface::GridConfig;
use crate::estimation::units::{DEG_PER_HOUR, MILLI_G};
use crate::sim::coupled_feed::{CoupledFeed, Fed};
use crate::sim::strapdown;

fn model() -> CoupledModel {
    CoupledModel {
        accel_sigma: 0.1 * MILLI_G,
        accel_tau: 1200.0,
        velocity_random_walk: 0.01 / 60.0,
        angle_random_walk: 0.005 * DEG_PER_HOUR * 60.0,
        latency_random_walk: 0.0,
        terms: Terms::default(),
    }
}

/// A banked turn at 55 deg N, 10 km, 220 m/s.
fn turning() -> Flight {
    let bank = 25f64.to_radians();
    let yaw = 40f64.to_radians();
    let g = earth::gravity(55f64.to_radians(), 1e4);
    let v = 220.0;
    let turn_rate = g * bank.tan() / v;
    let (sy, cy) = yaw.sin_cos();
    // Centripetal to the right of the track, plus gravity's reaction.
    let right = Vector3::new(cy, -sy, 0.0);
    Flight {
        velocity: Vector3::new(v * sy, v * cy, 3.0),
        specific_force: right * (v * turn_rate) + Vector3::new(0.0, 0.0, g),
        attitude: enu_from_ned() * super::kinematics::ned_from_body(yaw, 0.01, bank),
        latitude: 55f64.to_radians(),
        height: 1e4,
    }
}

fn max_rel(a: &Mat, b: &Mat) -> f64 {
    let scale = a.abs().max().max(b.abs().max());
    (a - b).abs().max() / scale
}

/// Eqs. 13-14 integrated finely (Heun, 20 000 steps) agree with the series
/// discretisation. `Phi` is compared entry by entry; `Qd` through what it is for: the
/// covariance one step later, `Phi P Phi^T + Qd`, from a cell's initial covariance,
/// against the fine integration of `P' = A P + P A^T + Q` (entries of `Qd` that first
/// appear beyond the truncated order, such as the drift's share of `dV` after one
/// step, are smaller than 1e-12 of that covariance).
#[test]
fn discretisation_matches_fine_integration() {
    let m = model();
    let a0 = a_matrix(&m, &turning());
    let qf = q_fixed(&m);
    let p0 = {
        let cfg = bank_config(
            GyroModel {
                tau: 60.0,
                sigma: DEG_PER_HOUR,
            },
            vec![60.0],
            vec![DEG_PER_HOUR],
        );
        CoupledBank::new(cfg).mixture(0)
    };
    // Internal units.
    let p0 = Mat::from_fn(|i, j| p0.p[(i, j)] * SCALE[i] * SCALE[j]);
    for tau in [60.0, 3600.0] {
        let a = with_drift_decay(&a0, tau);
        let s2 = 1.0; // a drift of 1 deg/h
        let qc = Mat::from_diagonal(&(qf + q_drift_unit(tau) * s2));
        for dt in [0.1, 1.0] {
            let d = discretize(&a0, &qf, tau, dt);
            let steps = 20_000;
            let h = dt / steps as f64;
            let (mut phi, mut p) = (Mat::identity(), p0);
            for _ in 0..steps {
                let (dp1, dq1) = (a * phi, a * p + p * a.transpose() + qc);
                let (pe, qe) = (phi + dp1 * h, p + dq1 * h);
                let (dp2, dq2) = (a * pe, a * qe + qe * a.transpose() + qc);
                phi += (dp1 + dp2) * (0.5 * h);
                p += (dq1 + dq2) * (0.5 * h);
            }
            let err_phi = max_rel(&phi, &d.phi);
            assert!(err_phi < 1e-9, "tau {tau} dt {dt}: Phi error {err_phi:e}");
            let px = d.phi * p0 * d.phi.transpose() + d.qd_fixed + d.qd_drift * s2;
            let mut worst = 0.0_f64;
            for i in 0..N {
                for j in 0..N {
                    let scale = (p[(i, i)] * p[(j, j)]).sqrt();
                    worst = worst.max((p[(i, j)] - px[(i, j)]).abs() / scale);
                }
            }
            let bound = if dt <= 0.1 { 1e-9 } else { 1e-7 };
            assert!(worst < bound, "tau {tau} dt {dt}: P- error {worst:e}");
        }
    }
}

/// With the Earth rate and the transport rate off, level unaccelerated flight
/// (`f = [0, 0, g]`), body axes along ENU and a spherical Earth, each horizontal
/// channel of the coupled model is the paper's model (eqs. 4-10) in the coordinates of
/// [`channel_map`]: `T Phi = Phi_paper T` on the states but the turn-on biases (the
/// paper's model has none: it is the coupled one with `b = 0`) and `T Qd T^T =
/// Qd_paper`.
#[test]
fn reduces_to_the_paper_model() {
    let paper = LoopModel::paper();
    let mut m = model();
    m.velocity_random_walk = 0.0;
    m.angle_random_walk = 0.0;
    m.terms = Terms {
        earth_rate: false,
        transport_rate: false,
        sphere: Some((paper.earth_radius, paper.gravity)),
    };
    let gyro = GyroModel {
        tau: 3600.0,
        sigma: DEG_PER_HOUR,
    };
    for speed in [0.0, 200.0] {
        let flight = Flight {
            velocity: Vector3::new(0.0, speed, 0.0),
            specific_force: Vector3::new(0.0, 0.0, paper.gravity),
            attitude: Matrix3::identity(),
            latitude: 0.0,
            height: 0.0,
        };
        let dt = 0.1;
        let d = discretize(&a_matrix(&m, &flight), &q_fixed(&m), gyro.tau, dt);
        // Back to SI.
        let si = |x: &Mat| Mat::from_fn(|i, j| x[(i, j)] / SCALE[i] * SCALE[j]);
        let si_q = |x: &Mat| Mat::from_fn(|i, j| x[(i, j)] / (SCALE[i] * SCALE[j]));
        let phi = si(&d.phi);
        let s = gyro.sigma * SCALE[GYR];
        let qd = si_q(&(d.qd_fixed + d.qd_drift * (s * s)));
        let (phi_p, qd_p) = paper.discretize_si(gyro, dt);
        let no_bias = Mat::from_diagonal(&nalgebra::SVector::<f64, N>::from_fn(|i, _| {
            if (BIAS..BIAS + 3).contains(&i) {
                0.0
            } else {
                1.0
            }
        }));
        for c in 0..2 {
            let t = channel_map(c, &Matrix3::identity());
            let lhs = t * phi * no_bias;
            let rhs = phi_p * t * no_bias;
            let e = (lhs - rhs).abs().max() / rhs.abs().max();
            assert!(
                e < 1e-9,
                "speed {speed} channel {c}: T Phi vs Phi_paper T: {e:e}"
            );
            let q_c = t * qd * t.transpose();
            for i in 0..4 {
                for j in 0..4 {
                    // The drift's share of dV first appears at dt^5 (drift -> tilt ->
                    // velocity): 1e-6 of the accelerometer's there, and dropped.
                    let scale = (qd_p[(i, i)] * qd_p[(j, j)]).sqrt();
                    let e = (q_c[(i, j)] - qd_p[(i, j)]).abs() / scale;
                    assert!(e < 2e-6, "speed {speed} channel {c}: Qd[{i},{j}] {e:e}");
                }
            }
        }
    }
}

/// WGS-84 normal gravity and radii at the equator and the pole.
#[test]
fn earth_model() {
    assert!((earth::gravity(0.0, 0.0) - 9.780_325_335_9).abs() < 1e-9);
    let pole = std::f64::consts::FRAC_PI_2;
    assert!((earth::gravity(pole, 0.0) - 9.832_184_937_8).abs() < 1e-7);
    assert!((earth::meridian_radius(0.0) - 6_335_439.327).abs() < 1e-3);
    assert!((earth::transverse_radius(0.0) - 6_378_137.0).abs() < 1e-6);
    // Free-air gradient about -3.086e-6 /s^2 per m near the surface.
    let grad = (earth::gravity(0.7, 100.0) - earth::gravity(0.7, 0.0)) / 100.0;
    assert!((grad + 3.086e-6).abs() < 0.01e-6, "{grad:e}");
}

/// The flight attitude of a coordinated turn is the body attitude the simulator flies.
#[test]
fn flight_attitude_follows_a_coordinated_turn() {
    let fl = turning();
    let c = super::kinematics::flight_attitude(&fl.velocity, &fl.specific_force).unwrap();
    let e = (c - fl.attitude).abs().max();
    // The pitch differs: the climb of 3 m/s (0.8 mrad) against the 10 mrad given.
    assert!(e < 0.02, "{c} vs {}", fl.attitude);
    // The specific force in body axes points along -z (no sideslip).
    let fb = c.transpose() * fl.specific_force;
    assert!(fb.y.abs() < 1e-9 * fb.norm(), "{fb}");
}

/// `A` is evaluated at the midpoint between the INS and the estimated true state, the
/// flight attitude along the estimated true track; with no error estimate it is the
/// step's flight state, bit for bit.
#[test]
fn linearisation_point_is_the_midpoint_and_the_true_track() {
    use super::kinematics::FlightStep;
    let fl = turning();
    let mut fs = FlightStep {
        dt: 0.1,
        flight: fl,
        acceleration: [0.0; 2],
        from_imu: false,
        attitude_error_ref: Vector3::new(1e-3, 0.0, 0.03),
        velocity_error_ref: Vector3::zeros(),
        latitude_error_ref: 0.0,
    };
    assert_eq!(fs.linearisation_point(), fl);
    // The INS 60 m/s too fast east, 20 m/s too slow north, 10 mrad too far north.
    fs.velocity_error_ref = Vector3::new(60.0, -20.0, 0.0);
    fs.latitude_error_ref = 0.01;
    let p = fs.linearisation_point();
    assert_eq!(p.velocity, fl.velocity - Vector3::new(30.0, -10.0, 0.0));
    assert_eq!(p.latitude, fl.latitude - 0.005);
    assert_eq!((p.specific_force, p.height), (fl.specific_force, fl.height));
    let true_v = fl.velocity - fs.velocity_error_ref;
    let c = super::kinematics::flight_attitude(&true_v, &fl.specific_force).unwrap();
    assert_eq!(p.attitude, c);
    // Its body x axis is along the true track, not the INS's.
    let x = p.attitude.column(0);
    assert!((x.x.atan2(x.y) - true_v.x.atan2(true_v.y)).abs() < 1e-12);
    // With the IMU's attitude, the attitude stays.
    fs.from_imu = true;
    assert_eq!(fs.linearisation_point().attitude, fl.attitude);
}

/// The truth of the strapdown simulator in the coupled state's terms (ENU, SI).
struct Truth {
    dv: [f64; 2],
    phi: Vector3<f64>,
}

fn truth_enu(t: &strapdown::TruthSample) -> Truth {
    let dv = t.velocity_error_ned;
    let p = enu_from_ned() * t.attitude_error_ned;
    Truth {
        dv: [dv.y, dv.x],
        phi: p,
    }
}

fn bank_config(nominal: GyroModel, taus: Vec<f64>, sigmas: Vec<f64>) -> CoupledConfig {
    CoupledConfig {
        model: model(),
        grid: GridConfig {
            nominal,
            taus,
            sigmas,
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
            gyro_bias: 0.5 * DEG_PER_HOUR,
        },
    }
}

/// Fraction of samples after `settle_s` with |error| <= 3 sigma, per quantity
/// (dV_E, dV_N, phi_E, phi_N, phi_U).
fn consistency(cfg: strapdown::SimConfig, bank: CoupledConfig, settle_s: f64) -> [f64; 5] {
    let start_ns = cfg.start_ns;
    let mut bank = CoupledBank::new(bank);
    let (mut inside, mut n) = ([0u32; 5], 0u32);
    for fed in CoupledFeed::new(cfg).unwrap() {
        match fed {
            Fed::Step(fs, z) => {
                bank.step(&fs, z, [0.01; 2], 1e9).unwrap();
            }
            Fed::Truth(t) => {
                if ((t.stamp_ns - start_ns) as f64) < settle_s * 1e9 {
                    continue;
                }
                let tr = truth_enu(&t);
                let m = bank.mixture(0);
                let est = [m.x[VE], m.x[VN], m.x[PE], m.x[PN], m.x[PU]];
                let sd = [VE, VN, PE, PN, PU].map(|i| m.p[(i, i)].sqrt());
                let truth = [tr.dv[0], tr.dv[1], tr.phi.x, tr.phi.y, tr.phi.z];
                for k in 0..5 {
                    inside[k] += u32::from((est[k] - truth[k]).abs() <= 3.0 * sd[k]);
                }
                n += 1;
            }
        }
    }
    inside.map(|i| f64::from(i) / f64::from(n))
}

/// A clairvoyant coupled filter (the true drift model, one cell) on 30 min of the
/// strapdown simulator's reference flight (turns, climbs, speed changes, 55 deg N, a
/// 1 deg/h unit, 1 mrad initial azimuth error): the velocity, tilt and azimuth errors
/// stay within 3 sigma.
#[test]
fn clairvoyant_filter_is_consistent_on_the_strapdown_simulator() {
    let mut cfg = strapdown::SimConfig::reference();
    cfg.duration_s = 1800.0;
    let truth = GyroModel {
        tau: 3600.0,
        sigma: DEG_PER_HOUR,
    };
    let frac = consistency(
        cfg,
        bank_config(truth, vec![3600.0], vec![DEG_PER_HOUR]),
        120.0,
    );
    for (k, f) in frac.iter().enumerate() {
        assert!(*f >= 0.97, "quantity {k}: {frac:?}");
    }
}

/// An aid gap of an hour is one step composed of halvings: its covariance equals 4096
/// steps of 1/4096 of it, to rounding, and stays positive definite.
#[test]
fn a_long_gap_is_composed_of_short_steps() {
    use super::kinematics::FlightStep;
    let cfg = bank_config(
        GyroModel {
            tau: 60.0,
            sigma: DEG_PER_HOUR,
        },
        vec![60.0],
        vec![DEG_PER_HOUR],
    );
    let step = |dt: f64| FlightStep {
        dt,
        flight: turning(),
        acceleration: [0.0; 2],
        from_imu: false,
        attitude_error_ref: nalgebra::Vector3::zeros(),
        velocity_error_ref: nalgebra::Vector3::zeros(),
        latitude_error_ref: 0.0,
    };
    let mut long = CoupledBank::new(cfg.clone());
    let mut short = CoupledBank::new(cfg);
    let gate = 1e9;
    // Both see the same first sample, then one hour: at once, or in 4096 steps of which
    // only the last updates.
    long.step(&step(0.0), [0.0; 2], [0.01; 2], gate).unwrap();
    short.step(&step(0.0), [0.0; 2], [0.01; 2], gate).unwrap();
    long.step(&step(3600.0), [0.3, -0.2], [0.01; 2], gate)
        .unwrap();
    let h = 3600.0 / 4096.0;
    for _ in 0..4095 {
        short.step(&step(h), [0.0; 2], [0.01; 2], -1.0).unwrap();
    }
    short.step(&step(h), [0.3, -0.2], [0.01; 2], gate).unwrap();
    let (a, b) = (long.mixture(0), short.mixture(0));
    for i in 0..N {
        for j in 0..N {
            let scale = (b.p[(i, i)] * b.p[(j, j)]).sqrt();
            assert!(
                (a.p[(i, j)] - b.p[(i, j)]).abs() <= 1e-6 * scale,
                "P[{i},{j}] {} vs {}",
                a.p[(i, j)],
                b.p[(i, j)]
            );
        }
    }
    assert!(a.p.cholesky().is_some());
}

/// Every block layout this machine can run: widths 2, 4 and 8 with each instruction
/// set (the one `Layout::detect` picks among them).
/// The large-angle terms against the exact `(I - R(phi)) f` of a rotation: at 50 mrad
/// of azimuth error and 5 mrad of tilt in a 25 degree bank the first-order model is
/// off by ~0.5 mg (five times the accelerometer's error), the model linearised at a
/// nearby `phi_ref` by less than 0.015 mg.
#[test]
fn large_angle_terms_follow_the_exact_rotation() {
    use nalgebra::Rotation3;
    let f = Vector3::new(4.1, -1.3, 9.81);
    let phi_ref = Vector3::new(0.004, -0.003, 0.05);
    let exact = |phi: &Vector3<f64>| {
        let r = Rotation3::new(*phi);
        (f - r * f).xy()
    };
    let m = model();
    let fl = Flight {
        specific_force: f,
        ..turning()
    };
    let a0 = super::model::a_matrix(&m, &fl);
    let mut a1 = a0;
    let u = super::model::add_large_angle_terms(&mut a1, &f, &phi_ref);
    let rate = |a: &Mat, phi: &Vector3<f64>, drive: [f64; 2]| {
        let x = State::from_fn(|i, _| match i {
            PE..=PU => phi[i - PE] * SCALE[i],
            _ => 0.0,
        });
        let dx = a * x;
        nalgebra::Vector2::new(dx[VE] + drive[0], dx[VN] + drive[1])
    };
    let (mut first, mut linear) = (0.0_f64, 0.0_f64);
    for d in [
        Vector3::zeros(),
        Vector3::new(1e-3, 0.0, 0.0),
        Vector3::new(0.0, -1e-3, 2e-3),
        Vector3::new(-5e-4, 5e-4, -2e-3),
    ] {
        let phi = phi_ref + d;
        first = first.max((rate(&a0, &phi, [0.0; 2]) - exact(&phi)).norm());
        linear = linear.max((rate(&a1, &phi, u) - exact(&phi)).norm());
    }
    assert!(first > 4e-3, "first order off by {first:e} m/s^2");
    assert!(linear < 1.5e-4, "linearised off by {linear:e} m/s^2");
    // No attitude error: the model is the first-order one, bit for bit.
    let mut a2 = a0;
    assert_eq!(
        super::model::add_large_angle_terms(&mut a2, &f, &Vector3::zeros()),
        [0.0; 2]
    );
    assert_eq!(a2, a0);
}

// The blocked bank against the frozen reference, bit for bit.
mod bank;
