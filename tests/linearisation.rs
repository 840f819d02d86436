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
//!
//! References: P. D. Groves, *Principles of GNSS, Inertial, and Multisensor Integrated
//! Navigation Systems*, 2nd ed., 2013, ch. 5.4 (NED mechanization) and ch. 14.2 (error
//! propagation); D. H. Titterton, J. L. Weston, *Strapdown Inertial Navigation
//! Technology*, 2nd ed., 2004, ch. 12.3 (phi-angle error equations).

use ins_health::estimation::coupled::kinematics::enu_from_ned;
use ins_health::estimation::coupled::model::{
    self, CoupledModel, Flight, LAT, Mat, PE, PU, SCALE, State, Terms, VE, VN,
};
use ins_health::sim::strapdown::earth::{Earth, Position};
use ins_health::sim::strapdown::imu::MILLI_G;
use ins_health::sim::strapdown::mechanization::{
    NavState, Vertical, apply_attitude_error, attitude_error, forward_step, inverse_step,
};
use ins_health::sim::strapdown::profile::{Profile, ProfileConfig};
use nalgebra::{SMatrix, Vector3};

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
        let k0 = k as u64 - 2;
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
