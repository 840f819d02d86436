//! The coupled error model (`estimation::coupled::model`) against the strapdown
//! simulator's nonlinear navigation equations (`sim::strapdown::mechanization`), which
//! share no code with it.
//!
//! 1. Numerical linearisation: at points along manoeuvring flights (turns, climbs,
//!    speed changes; several latitudes and first headings) the INS state is perturbed
//!    (velocity, attitude about E/N/U, latitude) and the IMU increments are corrupted
//!    (accelerometer and gyro error per body axis), the mechanization is stepped
//!    forward, and the error rates are taken by central differences in the error and
//!    Richardson extrapolation in the step (`2 r(h) - r(2h)`: exact to `O(h^2)`).
//!    They are converted to the model's state (ENU, `phi` of
//!    `C_INS = (I - [phi x]) C_true`, `dV = V_INS - V_true`, `dL`) and compared with
//!    `a_matrix` at the same flight state, entry by entry, and, at a large attitude
//!    error, with `a_matrix` plus the large-angle terms.
//! 2. Open-loop propagation: the simulator flies with one error source at a time, and
//!    its INS error trajectory is compared with the model's own propagation
//!    (`Phi` as the bank builds it, from the flight state `Kinematics` derives from the
//!    INS outputs: velocity only, or with the IMU attitude and specific force).
//!
//! References: P. D. Groves, *Principles of GNSS, Inertial, and Multisensor Integrated
//! Navigation Systems*, 2nd ed., 2013, ch. 5.4 (NED mechanization) and ch. 14.2 (error
//! propagation); D. H. Titterton, J. L. Weston, *Strapdown Inertial Navigation
//! Technology*, 2nd ed., 2004, ch. 12.3 (phi-angle error equations).

use ins_health::estimation::coupled::kinematics::{
    FlightStep, Kinematics, NavSample, enu_from_ned,
};
use ins_health::estimation::coupled::model::{
    self, ACC, CoupledModel, Flight, LAT, Mat, N, PE, PU, SCALE, State, Terms, VE, VN,
};
use ins_health::sim::strapdown::earth::{Earth, Position, meridian_radius};
use ins_health::sim::strapdown::imu::{ConstantBias, DEG_PER_H, ImuErrorConfig, MILLI_G};
use ins_health::sim::strapdown::mechanization::{
    NavState, Vertical, apply_attitude_error, attitude_error, forward_step, inverse_step,
};
use ins_health::sim::strapdown::profile::{Profile, ProfileConfig};
use ins_health::sim::strapdown::{
    Event, InitialError, InitialErrorConfig, InsSample, SimConfig, Simulator, TruthSample,
};
use nalgebra::{Matrix3, SMatrix, Vector3};

/// The navigation errors compared: `dV_E, dV_N, phi_E, phi_N, phi_U, dL` (the model's
/// indices `VE..=LAT`).
const NAV: usize = 6;
/// The columns compared: the navigation errors, then the accelerometer and gyro
/// errors per body axis (the model's `ACC..GYR + 3`).
const COLS: usize = 12;
/// IMU step of the simulator, s.
const DT: f64 = 0.01;

/// The model with constant sensor errors (the open-loop runs hold them).
fn model() -> CoupledModel {
    CoupledModel {
        accel_sigma: 0.1 * MILLI_G,
        accel_tau: 1e15,
        velocity_random_walk: 0.0,
        angle_random_walk: 0.0,
        latency_random_walk: 0.0,
        terms: Terms::default(),
    }
}

/// `dV_E, dV_N, phi_E, phi_N, phi_U, dL` of an INS state against the truth (SI).
fn nav_error(ins: &NavState, truth: &NavState) -> [f64; NAV] {
    let t = enu_from_ned();
    let dv = t * (ins.vel - truth.vel);
    let phi = t * attitude_error(&ins.att, &truth.att);
    [
        dv.x,
        dv.y,
        phi.x,
        phi.y,
        phi.z,
        ins.pos.lat_rad - truth.pos.lat_rad,
    ]
}

/// The INS state that carries the errors `e` (SI, the order of [`nav_error`]).
fn perturbed(truth: &NavState, e: &[f64; NAV]) -> NavState {
    // enu_from_ned is its own inverse.
    let t = enu_from_ned();
    NavState {
        att: apply_attitude_error(&truth.att, &(t * Vector3::new(e[2], e[3], e[4]))),
        vel: truth.vel + t * Vector3::new(e[0], e[1], 0.0),
        pos: Position {
            lat_rad: truth.pos.lat_rad + e[5],
            ..truth.pos
        },
    }
}

/// The INS errors after flying `truth[0] -> truth[last]` from the errors `e0` with the
/// accelerometer error `sensor[..3]` (m/s^2) and the gyro error `sensor[3..]` (rad/s)
/// in body axes, the vertical channel held.
fn fly(earth: &Earth, truth: &[NavState], e0: &[f64; NAV], sensor: &[f64; 6]) -> [f64; NAV] {
    let nabla = Vector3::new(sensor[0], sensor[1], sensor[2]);
    let eps = Vector3::new(sensor[3], sensor[4], sensor[5]);
    let mut ins = perturbed(&truth[0], e0);
    for w in truth.windows(2) {
        let inc = inverse_step(earth, &w[0], &w[1], DT);
        let vertical = Vertical::Held {
            v_down_m_s: w[1].vel.z,
            h_m: w[1].pos.h_m,
        };
        ins = forward_step(
            earth,
            &ins,
            &(inc.dtheta + eps * DT),
            &(inc.dv + nabla * DT),
            DT,
            vertical,
        )
        .state;
    }
    nav_error(&ins, &truth[truth.len() - 1])
}

/// Perturbation per column for the central differences (SI): 1 m/s, 1 mrad, 1e-4 rad
/// of latitude (640 m), 0.1 mg, 2 deg/h.
const DELTA: [f64; COLS] = [
    1.0, 1.0, 1e-3, 1e-3, 1e-3, 1e-4, 1e-3, 1e-3, 1e-3, 1e-5, 1e-5, 1e-5,
];

/// The numerical `A` (rows `VE..=LAT`, SI) at `truth[0]`, linearised about the
/// navigation error `base` (zero errors but the attitude's): central differences of
/// [`fly`] over one and two steps, Richardson-extrapolated to the instant.
fn numerical_a(earth: &Earth, truth: &[NavState; 3], base: &[f64; NAV]) -> SMatrix<f64, NAV, COLS> {
    let rate = |steps: usize, j: usize| {
        let (mut ep, mut em) = (*base, *base);
        let (mut sp, mut sm) = ([0.0; 6], [0.0; 6]);
        if j < NAV {
            ep[j] += DELTA[j];
            em[j] -= DELTA[j];
        } else {
            sp[j - NAV] = DELTA[j];
            sm[j - NAV] = -DELTA[j];
        }
        let p = fly(earth, &truth[..=steps], &ep, &sp);
        let m = fly(earth, &truth[..=steps], &em, &sm);
        let h = steps as f64 * DT;
        std::array::from_fn::<f64, NAV, _>(|i| {
            let d = (p[i] - m[i]) / (2.0 * DELTA[j]);
            (d - f64::from(u8::from(i == j))) / h
        })
    };
    let mut a = SMatrix::<f64, NAV, COLS>::zeros();
    for j in 0..COLS {
        let (r1, r2) = (rate(1, j), rate(2, j));
        for i in 0..NAV {
            a[(i, j)] = 2.0 * r1[i] - r2[i];
        }
    }
    a
}

/// The flight state at `truth[0]` in the model's terms (ENU): the true velocity,
/// attitude and position at the instant, the specific force extrapolated to it from
/// the increments of the two steps (each their step's mean, that is at mid-step).
fn true_flight(earth: &Earth, truth: &[NavState; 3]) -> Flight {
    let t = enu_from_ned();
    let f01 = inverse_step(earth, &truth[0], &truth[1], DT).dv_ned / DT;
    let f12 = inverse_step(earth, &truth[1], &truth[2], DT).dv_ned / DT;
    Flight {
        velocity: t * truth[0].vel,
        specific_force: t * (1.5 * f01 - 0.5 * f12),
        attitude: t * truth[0].att.to_rotation_matrix().into_inner(),
        latitude: truth[0].pos.lat_rad,
        height: truth[0].pos.h_m,
    }
}

/// `A` (internal units) restricted to the compared rows and columns, in SI.
fn si(a: &Mat) -> SMatrix<f64, NAV, COLS> {
    SMatrix::from_fn(|i, j| a[(i, j)] * SCALE[j] / SCALE[i])
}

/// What a flight point is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Straight,
    Turn,
    Climb,
    SpeedChange,
}

/// Points every `every_s` of a flight (after the first 5 s): three consecutive true
/// states and what the aircraft is doing.
fn flight_points(
    cfg: &ProfileConfig,
    seed: u64,
    duration_s: f64,
    every_s: f64,
) -> Vec<([NavState; 3], Phase)> {
    let every = (every_s / DT).round() as u64;
    let n = (duration_s / DT).round() as u64;
    let mut out = Vec::new();
    let mut window: Vec<(NavState, f64, bool, f64, f64)> = Vec::new();
    for (k, s) in Profile::new(cfg, DT, seed).take(n as usize).enumerate() {
        window.push((s.nav, s.speed_m_s, s.turning, s.bank_rad, s.climb_rate_m_s));
        if window.len() > 3 {
            window.remove(0);
        }
        let Some(k0) = (k as u64).checked_sub(2) else {
            continue;
        };
        if window.len() == 3 && k0 >= 500 && k0.is_multiple_of(every) {
            let (_, v0, turning, bank, climb) = window[0];
            let accel = (window[2].1 - v0) / (2.0 * DT);
            let phase = if turning && bank.abs() > 5f64.to_radians() {
                Phase::Turn
            } else if climb.abs() > 1.0 {
                Phase::Climb
            } else if accel.abs() > 0.1 {
                Phase::SpeedChange
            } else {
                Phase::Straight
            };
            out.push(([window[0].0, window[1].0, window[2].0], phase));
        }
    }
    out
}

/// The flights of the linearisation check: latitude (deg), first heading (deg), seed.
const FLIGHTS: [(f64, f64, u64); 4] = [
    (55.0, 0.0, 1),
    (70.0, 90.0, 2),
    (0.0, 270.0, 3),
    (-40.0, 135.0, 4),
];

fn profile(lat_deg: f64, heading_deg: f64) -> ProfileConfig {
    ProfileConfig {
        lat_rad: lat_deg.to_radians(),
        initial_heading: Some(heading_deg.to_radians()),
        // Short legs: many turns, climbs and speed changes in a short flight.
        leg_duration_s: [40.0, 80.0],
        level_hold_s: [20.0, 60.0],
        speed_hold_s: [20.0, 60.0],
        ..ProfileConfig::default()
    }
}

const NAMES: [&str; COLS] = [
    "dV_E", "dV_N", "phi_E", "phi_N", "phi_U", "dL", "nabla_x", "nabla_y", "nabla_z", "eps_x",
    "eps_y", "eps_z",
];

/// Largest difference of each entry (internal units, per s) over the points, with the
/// size of the model's entry there.
struct Worst {
    diff: SMatrix<f64, NAV, COLS>,
    model_at: SMatrix<f64, NAV, COLS>,
    where_: Vec<String>,
}

impl Worst {
    fn new() -> Self {
        Self {
            diff: SMatrix::zeros(),
            model_at: SMatrix::zeros(),
            where_: vec![String::new(); NAV * COLS],
        }
    }

    fn add(&mut self, num: &SMatrix<f64, NAV, COLS>, modl: &SMatrix<f64, NAV, COLS>, label: &str) {
        for i in 0..NAV {
            for j in 0..COLS {
                // Internal units: what the filter integrates.
                let s = SCALE[i] / SCALE[j];
                let d = (num[(i, j)] - modl[(i, j)]).abs() * s;
                if d > self.diff[(i, j)] {
                    self.diff[(i, j)] = d;
                    self.model_at[(i, j)] = modl[(i, j)] * s;
                    self.where_[i * COLS + j] =
                        format!("{label} (numerical {:.4e})", num[(i, j)] * s);
                }
            }
        }
    }

    fn print(&self, floor: f64) {
        for (i, row) in NAMES.iter().enumerate().take(NAV) {
            for (j, col) in NAMES.iter().enumerate() {
                if self.diff[(i, j)] > floor {
                    println!(
                        "  d({row})/dt by {col}: |diff| {:.3e}, model {:.4e}, at {}",
                        self.diff[(i, j)],
                        self.model_at[(i, j)],
                        self.where_[i * COLS + j]
                    );
                }
            }
        }
    }
}

/// Tolerance of an entry (internal units, per s): 1e-3 of the entry, plus 5e-8 for
/// the mechanization's first-order scheme (its rates are those of the state at the
/// start of each step, so two steps differ from the instantaneous rate by about
/// `(A^2)_ij h / 2`, up to 4e-8 here), plus 5e-7 in the latitude column for the
/// variation of the radii with latitude, which the model neglects (up to 3.3e-7
/// mrad/s per mrad here: 2.4 urad in 2 h at 1 mrad of latitude error).
fn tolerance(model_entry: f64, column: usize) -> f64 {
    let radii = if column == LAT { 5e-7 } else { 0.0 };
    1e-3 * model_entry.abs() + 5e-8 + radii
}

/// `a_matrix` is the mechanization's Jacobian along manoeuvring flights at 0, -40, 55
/// and 70 deg of latitude, entry by entry, in turns, climbs, speed changes and on
/// straight legs.
#[test]
fn a_matrix_is_the_mechanization_jacobian() {
    let earth = Earth::wgs84();
    let m = model();
    let mut worst = Worst::new();
    let mut phases = [0usize; 4];
    let mut failures = Vec::new();
    for (lat, heading, seed) in FLIGHTS {
        for (truth, phase) in flight_points(&profile(lat, heading), seed, 400.0, 4.0) {
            phases[phase as usize] += 1;
            let num = numerical_a(&earth, &truth, &[0.0; NAV]);
            let modl = si(&model::a_matrix(&m, &true_flight(&earth, &truth)));
            let label = format!("{lat} deg, {phase:?}, V {:.0?}", truth[0].vel.as_slice());
            worst.add(&num, &modl, &label);
            for i in 0..NAV {
                for j in 0..COLS {
                    let s = SCALE[i] / SCALE[j];
                    let d = (num[(i, j)] - modl[(i, j)]).abs() * s;
                    if d > tolerance(modl[(i, j)] * s, j) {
                        failures.push(format!("{} by {} at {label}: {d:.3e}", NAMES[i], NAMES[j]));
                    }
                }
            }
        }
    }
    println!(
        "points: straight {}, turn {}, climb {}, speed change {}",
        phases[0], phases[1], phases[2], phases[3]
    );
    println!("largest differences above 1e-10 (internal units per s):");
    worst.print(1e-10);
    assert!(phases.iter().all(|&n| n >= 10), "{phases:?}");
    assert!(
        failures.is_empty(),
        "{} entries off:\n{}",
        failures.len(),
        failures[..failures.len().min(40)].join("\n")
    );
}

/// At a large attitude error (50 mrad of azimuth, 5 mrad of tilt) the velocity-error
/// rate of the mechanization is `(C_INS - C_true) f_b`. In the true specific force
/// `f = C_true f_b` that is `f x phi + 1/2 phi x (phi x f) + O(phi^3)`
/// (`C_INS = exp(-[phi x]) C_true`); in the INS's own, `f_INS = C_INS f_b`, which is
/// what the estimator has, it is `(I - exp([phi x])) f_INS
/// = f_INS x phi - 1/2 phi x (phi x f_INS) + O(phi^3)`. `a_matrix` at `f_INS` with the
/// large-angle terms linearised at that `phi` gives the rate (their slope at a given
/// `f_INS` is checked against the exact rotation by the model's unit tests).
#[test]
fn large_angle_terms_are_the_mechanization_second_order() {
    let earth = Earth::wgs84();
    let m = model();
    let (mut worst_rate, mut worst_first) = (0.0_f64, 0.0_f64);
    let mut n = 0;
    for (lat, heading, seed) in FLIGHTS {
        for (truth, phase) in flight_points(&profile(lat, heading), seed, 400.0, 20.0) {
            for phi in [
                Vector3::new(4e-3, -3e-3, 50e-3),
                Vector3::new(-3e-3, 2e-3, -40e-3),
            ] {
                let base = [0.0, 0.0, phi.x, phi.y, phi.z, 0.0];
                // The rate of dV at `base` (dV starts at 0): Richardson over 1 and 2 steps.
                let r1 = fly(&earth, &truth[..2], &base, &[0.0; 6]);
                let r2 = fly(&earth, &truth[..3], &base, &[0.0; 6]);
                let rate = |i: usize| 2.0 * r1[i] / DT - r2[i] / (2.0 * DT);
                let sim = nalgebra::Vector2::new(rate(VE), rate(VN));
                // The model is given the specific force as the INS resolves it,
                // `C_INS f_b = exp(-[phi x]) f` (what the estimator derives from the
                // INS velocity or its IMU), which differs from the true one by `f x phi`:
                // in it the second order is `-1/2 phi x (phi x f)`.
                let mut fl = true_flight(&earth, &truth);
                fl.specific_force = nalgebra::Rotation3::new(-phi) * fl.specific_force;
                let a0 = model::a_matrix(&m, &fl);
                let mut a = a0;
                let u = model::add_large_angle_terms(&mut a, &fl.specific_force, &phi);
                let x = State::from_fn(|i, _| {
                    if (PE..=PU).contains(&i) {
                        phi[i - PE] * SCALE[i]
                    } else {
                        0.0
                    }
                });
                let (ax, a0x) = (a * x, a0 * x);
                let lin = nalgebra::Vector2::new(ax[VE] + u[0], ax[VN] + u[1]);
                let first = nalgebra::Vector2::new(a0x[VE], a0x[VN]);
                worst_rate = worst_rate.max((lin - sim).norm());
                worst_first = worst_first.max((first - sim).norm());
                n += 1;
                if n <= 4 {
                    println!(
                        "{lat} deg {phase:?}: sim {sim:.5?}, linearised {lin:.5?}, first order {first:.5?} m/s^2"
                    );
                }
            }
        }
    }
    println!(
        "{n} points: rate off by {worst_rate:.2e} m/s^2 (first order alone {worst_first:.2e})"
    );
    // The third order, |phi|^2 |phi x f| / 6, is up to 1.4e-4 m/s^2 in a 30 degree bank.
    // (The second order with the other sign would be off by 1.5e-2.)
    assert!(worst_rate < 2e-4, "{worst_rate:e}");
    assert!(worst_first > 5e-3, "{worst_first:e}");
}

/// The model's state (internal units) of the simulator's truth sample: the conversion
/// `evaluate` makes (ENU, `[dV_E, dV_N, phi_E, phi_N, phi_U]`) and the latitude error.
fn truth_state(t: &TruthSample) -> [f64; NAV] {
    let e = enu_from_ned();
    let dv = e * t.velocity_error_ned;
    let phi = e * t.attitude_error_ned;
    let dl = t.position_error_ned_m.x / (meridian_radius(t.lat_rad) + t.height_m);
    let si = [dv.x, dv.y, phi.x, phi.y, phi.z, dl];
    std::array::from_fn(|i| si[i] * SCALE[i])
}

/// How the model is given the flight.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Inputs {
    /// The INS velocity and position only: the flight attitude, the specific force from
    /// the velocity's rate.
    Velocity,
    /// With the IMU's attitude and mean specific force.
    Imu,
}

/// An open-loop run: the simulator's INS errors and the model's propagation of the
/// same initial errors and sensor errors (internal units), at the 10 Hz epochs.
struct OpenLoop {
    t_s: Vec<f64>,
    sim: Vec<[f64; NAV]>,
    modl: Vec<[f64; NAV]>,
}

impl OpenLoop {
    /// Per state: the largest |sim| and the largest |sim - model| over the run.
    fn deviation(&self, i: usize) -> (f64, f64) {
        let amp = self.sim.iter().map(|s| s[i].abs()).fold(0.0, f64::max);
        let dev = self
            .sim
            .iter()
            .zip(&self.modl)
            .map(|(s, m)| (s[i] - m[i]).abs())
            .fold(0.0, f64::max);
        (amp, dev)
    }
}

/// Flies `cfg` and propagates the model along it with `Phi` of each 0.1 s step as the
/// bank builds it (`linearised_a`, `step_base`, `for_tau`), the large-angle terms
/// linearised at the model's own attitude error, from the simulator's errors at the
/// first epoch and the constant sensor errors `sensor` (accelerometer m/s^2, gyro
/// rad/s, body axes).
fn open_loop(cfg: SimConfig, sensor: [f64; 6], inputs: Inputs) -> OpenLoop {
    let m = model();
    let e = enu_from_ned();
    let site = (Some(cfg.profile.lat_rad), cfg.profile.altitude_m);
    let mut kin = Kinematics::new(Terms::default(), site);
    let mut out = OpenLoop {
        t_s: Vec::new(),
        sim: Vec::new(),
        modl: Vec::new(),
    };
    let start = cfg.start_ns;
    let mut x: Option<State> = None;
    let mut ins: Option<InsSample> = None;
    let (mut f_sum, mut f_n) = (Vector3::zeros(), 0.0);
    let q = nalgebra::SVector::<f64, N>::zeros();
    for ev in Simulator::new(cfg).unwrap() {
        match ev {
            Event::Ins(s) => {
                let c: Matrix3<f64> = e * s.attitude.to_rotation_matrix().into_inner();
                f_sum += c * s.specific_force_body;
                f_n += 1.0;
                ins = Some(s);
            }
            Event::Truth(t) => {
                let s = ins.as_ref().filter(|s| s.stamp_ns == t.stamp_ns).unwrap();
                let imu = inputs == Inputs::Imu;
                let mut fs = kin
                    .step(&NavSample {
                        t_ns: s.stamp_ns,
                        velocity: e * s.velocity_ned,
                        attitude: imu.then(|| e * s.attitude.to_rotation_matrix().into_inner()),
                        specific_force: imu.then(|| f_sum / f_n),
                        position: Some((s.lat_rad, s.height_m)),
                    })
                    .expect("the INS position is given");
                (f_sum, f_n) = (Vector3::zeros(), 0.0);
                let truth = truth_state(&t);
                let x = x.get_or_insert_with(|| {
                    State::from_fn(|i, _| match i {
                        VE..=LAT => truth[i],
                        ACC..=11 => sensor[i - ACC] * SCALE[i],
                        _ => 0.0,
                    })
                });
                if fs.dt > 0.0 {
                    // As the estimator does, at the model's own estimate of the errors.
                    fs.attitude_error_ref = Vector3::from_fn(|k, _| x[PE + k] / SCALE[PE + k]);
                    fs.velocity_error_ref = Vector3::new(x[VE] / SCALE[VE], x[VN] / SCALE[VN], 0.0);
                    fs.latitude_error_ref = x[LAT] / SCALE[LAT];
                    let (a, drive) = model::linearised_a(&m, &fs);
                    let d = model::step_base(&a, &q, fs.dt).for_tau(1e15);
                    *x = d.phi * *x;
                    x[VE] += drive[0];
                    x[VN] += drive[1];
                }
                out.t_s.push((t.stamp_ns - start) as f64 * 1e-9);
                out.sim.push(truth);
                out.modl.push(std::array::from_fn(|i| x[i]));
            }
            Event::Gnss(_) => {}
        }
    }
    out
}

/// A manoeuvring flight of `duration_s` with no error at all.
fn clean_flight(lat_deg: f64, heading_deg: f64, seed: u64, duration_s: f64) -> SimConfig {
    let mut cfg = SimConfig::reference().error_free();
    cfg.seed = seed;
    cfg.duration_s = duration_s;
    cfg.profile.lat_rad = lat_deg.to_radians();
    cfg.profile.initial_heading = Some(heading_deg.to_radians());
    cfg.output.gnss = false;
    cfg
}

/// One error source: its name, the simulator's configuration of it, and the model's
/// constant sensor errors (accelerometer m/s^2, gyro rad/s, body axes).
fn sources() -> Vec<(&'static str, InitialErrorConfig, ImuErrorConfig, [f64; 6])> {
    let none = InitialErrorConfig::none;
    let initial = |f: fn(&mut InitialErrorConfig) -> &mut InitialError, v: f64| {
        let mut c = none();
        *f(&mut c) = InitialError::Fixed(v);
        c
    };
    let gyro = |axis: usize| {
        let mut b = [0.0; 3];
        b[axis] = DEG_PER_H;
        let mut s = [0.0; 6];
        s[3 + axis] = DEG_PER_H;
        (
            ImuErrorConfig {
                gyro_bias: ConstantBias::Fixed(b),
                ..ImuErrorConfig::none()
            },
            s,
        )
    };
    let accel = |axis: usize| {
        let mut b = [0.0; 3];
        b[axis] = 0.1 * MILLI_G;
        let mut s = [0.0; 6];
        s[axis] = 0.1 * MILLI_G;
        (
            ImuErrorConfig {
                accel_bias: ConstantBias::Fixed(b),
                ..ImuErrorConfig::none()
            },
            s,
        )
    };
    let mut v = vec![
        (
            "azimuth 30 mrad",
            initial(|c| &mut c.azimuth_rad, 30e-3),
            ImuErrorConfig::none(),
            [0.0; 6],
        ),
        (
            "tilt E 0.5 mrad",
            initial(|c| &mut c.tilt_east_rad, 0.5e-3),
            ImuErrorConfig::none(),
            [0.0; 6],
        ),
        (
            "tilt N 0.5 mrad",
            initial(|c| &mut c.tilt_north_rad, 0.5e-3),
            ImuErrorConfig::none(),
            [0.0; 6],
        ),
        (
            "dV E 0.5 m/s",
            initial(|c| &mut c.velocity_east_m_s, 0.5),
            ImuErrorConfig::none(),
            [0.0; 6],
        ),
        (
            "dV N 0.5 m/s",
            initial(|c| &mut c.velocity_north_m_s, 0.5),
            ImuErrorConfig::none(),
            [0.0; 6],
        ),
    ];
    for (axis, name) in ["gyro x 1 deg/h", "gyro y 1 deg/h", "gyro z 1 deg/h"]
        .into_iter()
        .enumerate()
    {
        let (imu, s) = gyro(axis);
        v.push((name, none(), imu, s));
    }
    for (axis, name) in ["accel x 0.1 mg", "accel y 0.1 mg", "accel z 0.1 mg"]
        .into_iter()
        .enumerate()
    {
        let (imu, s) = accel(axis);
        v.push((name, none(), imu, s));
    }
    v
}

const STATE_NAMES: [&str; NAV] = [
    "dV_E m/s",
    "dV_N m/s",
    "phi_E mrad",
    "phi_N mrad",
    "phi_U mrad",
    "dL mrad",
];

/// Runs the sources named in `only` (all when empty) on `cfg`'s flight with `inputs`
/// and prints, per source and state, the largest error and the largest deviation of the
/// model from it; returns the largest relative deviation over the sources and states
/// whose error is significant (above 5 % of the largest of its kind over the sources).
fn compare(label: &str, cfg: &SimConfig, inputs: Inputs, only: &[&str]) -> f64 {
    println!("== {label}, {inputs:?}");
    let mut runs = Vec::new();
    for (name, initial, imu, sensor) in sources() {
        if !only.is_empty() && !only.contains(&name) {
            continue;
        }
        let mut c = cfg.clone();
        c.initial = initial;
        c.imu = imu;
        runs.push((name, open_loop(c, sensor, inputs)));
    }
    let mut worst = 0.0_f64;
    for (name, r) in &runs {
        let mut line = format!("  {name:16}");
        for (i, state) in STATE_NAMES.iter().enumerate() {
            let (amp, dev) = r.deviation(i);
            line += &format!(
                " | {state} {amp:.3e} dev {:.1} %",
                100.0 * dev / amp.max(1e-300)
            );
            if amp > 1e-9 {
                // Relative to the error's own size where it is significant.
                let significant = amp
                    > 0.05
                        * runs
                            .iter()
                            .map(|(_, o)| o.deviation(i).0)
                            .fold(0.0, f64::max);
                if significant {
                    worst = worst.max(dev / amp);
                }
            }
        }
        println!("{line}");
    }
    worst
}

/// Flies `flights` (latitude deg, first heading deg, seed) for `duration_s` with the
/// sources `only` (all when empty) and asserts the open-loop deviations: within 1 %
/// with the IMU's attitude, within 5 % with the flight attitude. That one's roll
/// balances the whole lateral specific force, Coriolis included, while the
/// simulator's bank balances the kinematic one only: up to 5 mrad apart, which shows
/// on the small tilt and velocity errors of a vertical gyro's drift (4.5 % of 0.1 mrad).
fn assert_open_loop(flights: &[(f64, f64, u64)], duration_s: f64, only: &[&str]) {
    for &(lat, heading, seed) in flights {
        let cfg = clean_flight(lat, heading, seed, duration_s);
        for (inputs, bound) in [(Inputs::Velocity, 0.05), (Inputs::Imu, 0.01)] {
            let label = format!("{lat} deg, heading {heading}");
            let worst = compare(&label, &cfg, inputs, only);
            println!("largest relative deviation {:.2} %", 100.0 * worst);
            assert!(worst < bound, "{lat} deg, {inputs:?}: {worst}");
        }
    }
}

/// The model propagates an azimuth error, a tilt, a horizontal and a vertical gyro
/// bias and an accelerometer bias as the mechanization does, on 10 min of a
/// manoeuvring flight at 70 deg N on an east first heading, with the flight state
/// from the INS velocity only and from the IMU (the model linearised at its own
/// estimate of the errors, as the estimator does).
#[test]
fn open_loop_errors_follow_the_mechanization() {
    let only = [
        "azimuth 30 mrad",
        "tilt E 0.5 mrad",
        "gyro y 1 deg/h",
        "gyro z 1 deg/h",
        "accel x 0.1 mg",
    ];
    assert_open_loop(&[(70.0, 90.0, 2)], 600.0, &only);
}

/// Every source (initial azimuth, tilts and velocity errors, gyro and accelerometer
/// biases per body axis) on 20 min at 55 deg N on a west first heading and at
/// 70 deg N on an east one (long: `cargo test --release --test linearisation --
/// --ignored`).
#[test]
#[ignore = "long: 10 s in release"]
fn open_loop_every_source_follows_the_mechanization() {
    assert_open_loop(&[(55.0, 270.0, 6), (70.0, 90.0, 2)], 1200.0, &[]);
}

/// A free INS on a 1 deg/h unit is off by 30-100 m/s in velocity and 10 mrad in
/// latitude within 2 h, and then the products of errors in the kinematic terms matter:
/// linearised at the INS's own velocity and latitude, `A` misses
/// `dw_en(dV) x dV = (-dV_E dV_N tan L / R_N, dV_E^2 tan L / R_N)` in the velocity rows
/// (0.2 mg at 100 m/s, 55 deg N: an east tilt of 0.2 mrad) and `1/2 dw_in x phi` in the
/// attitude rows. At the midpoint between the INS and the true state the rates are
/// exact to the second order. The mechanization's rates of all the navigation errors
/// against `a_matrix` (with the large-angle terms) at the INS state and at the midpoint.
#[test]
fn kinematic_terms_at_the_midpoint_are_exact_to_second_order() {
    let earth = Earth::wgs84();
    let m = model();
    let mut worst = [[0.0_f64; NAV]; 2];
    let mut n = 0;
    for (lat, heading, seed) in FLIGHTS {
        for (truth, _) in flight_points(&profile(lat, heading), seed, 400.0, 20.0) {
            for base in [
                [80.0, -40.0, 5e-3, -3e-3, 30e-3, 10e-3],
                [-30.0, 90.0, -2e-3, 4e-3, -20e-3, -15e-3],
            ] {
                let r1 = fly(&earth, &truth[..2], &base, &[0.0; 6]);
                let r2 = fly(&earth, &truth[..3], &base, &[0.0; 6]);
                let sim: [f64; NAV] = std::array::from_fn(|i| {
                    2.0 * (r1[i] - base[i]) / DT - (r2[i] - base[i]) / (2.0 * DT)
                });
                let phi = Vector3::new(base[2], base[3], base[4]);
                // What the estimator knows: the INS velocity and latitude, the specific
                // force the INS resolves.
                let ins = perturbed(&truth[0], &base);
                let mut fl = true_flight(&earth, &truth);
                fl.velocity = enu_from_ned() * ins.vel;
                fl.latitude = ins.pos.lat_rad;
                fl.specific_force = nalgebra::Rotation3::new(-phi) * fl.specific_force;
                let x = State::from_fn(|i, _| if i < NAV { base[i] * SCALE[i] } else { 0.0 });
                for (k, at_mid) in [false, true].into_iter().enumerate() {
                    // The step as the estimator gives it (1 s long: the drive is then the
                    // rate), its references at the errors or, for the INS state, none
                    // but the attitude's.
                    let fs = FlightStep {
                        dt: 1.0,
                        flight: fl,
                        acceleration: [0.0; 2],
                        from_imu: true,
                        attitude_error_ref: phi,
                        velocity_error_ref: if at_mid {
                            Vector3::new(base[0], base[1], 0.0)
                        } else {
                            Vector3::zeros()
                        },
                        latitude_error_ref: if at_mid { base[5] } else { 0.0 },
                    };
                    let (a, drive) = model::linearised_a(&m, &fs);
                    let ax = a * x;
                    for i in 0..NAV {
                        let d = match i {
                            VE => drive[0],
                            VN => drive[1],
                            _ => 0.0,
                        };
                        // In internal units: m/s^2, mrad/s.
                        worst[k][i] = worst[k][i].max((ax[i] + d - sim[i] * SCALE[i]).abs());
                    }
                }
                n += 1;
            }
        }
    }
    println!(
        "{n} points; largest |model - mechanization| of the rates of dV_E, dV_N (m/s^2), phi_E, phi_N, phi_U, dL (mrad/s):"
    );
    let show = |w: &[f64; NAV]| w.map(|v| format!("{v:.2e}")).join(" ");
    println!("  at the INS state: {}", show(&worst[0]));
    println!("  at the midpoint:  {}", show(&worst[1]));
    // At the INS state the velocity rows are off by dV^2 tan L / R (up to 3.4e-3 m/s^2
    // here) and the azimuth rate by 1.2e-6 rad/s (0.26 deg/h); at the midpoint they are
    // off by the third order, and the tilt and latitude rates by the variation of the
    // radii with latitude (3.2e-7 /s at 200 m/s north, 15 mrad of latitude error).
    assert!(worst[0][VN] > 1e-3 && worst[0][PU] > 5e-4, "{:?}", worst[0]);
    let tolerance = [1e-4, 1e-4, 2e-5, 2e-5, 2e-5, 1e-5];
    for i in 0..NAV {
        assert!(worst[1][i] < tolerance[i], "{}: {:?}", NAMES[i], worst[1]);
    }
}
