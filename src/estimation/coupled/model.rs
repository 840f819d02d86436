//! The coupled error model of a strapdown INS in the local-level navigation frame
//! (ENU), the phi-angle (true-frame) perturbation form, and its discretisation.
//!
//! State `x` (SI), [`N`] = 16:
//!
//! ```text
//! x = [dV_E, dV_N, phi_E, phi_N, phi_U, dL, nabla_x, nabla_y, nabla_z,
//!      b_x, b_y, b_z, eps_x, eps_y, eps_z, dt_aid]
//! ```
//!
//! `dV` the horizontal velocity error (m/s; the vertical channel is aided: `dV_U = 0`,
//! `dh = 0`); `phi` the attitude error (rad) defined by
//! `C_b^n(INS) = (I - [phi x]) C_b^n(true)`, `phi_U` the azimuth error; `dL` the
//! latitude error (rad); `nabla` the accelerometer errors (first-order Gauss-Markov);
//! `b` the gyros' turn-on biases (rad/s, random constants of the flight) and `eps` their
//! in-run drifts (first-order Gauss-Markov each, the paper's eqs. 6-7 per axis), in body
//! axes; `dt_aid` the error of the compensated aid latency (s, a random constant). The
//! gyro error is `b + eps`; the interval identification (M5-M6) is over the drift model
//! `(tau_w, sigma_w)`, the biases are estimated as states.
//!
//! Continuous model (Titterton & Weston, ch. 12; Groves, ch. 14):
//!
//! ```text
//! dV'   = f x phi + C nabla - (2 w_ie + w_en) x dV - (2 dw_ie + dw_en) x V     (E, N rows)
//! phi'  = -w_in x phi + dw_in - C (b + eps)
//! dL'   = dV_N / (R_M + h)
//! nabla' = -nabla / tau_a + w_a,   b' = 0,   eps' = -eps / tau_w + w_w,   dt_aid' = 0
//! dw_ie = [0, -Omega sin L, Omega cos L] dL
//! dw_en = [-dV_N / (R_M + h), dV_E / (R_N + h), dV_E tan L / (R_N + h) + V_E sec^2 L / (R_N + h) dL]
//! ```
//!
//! with `f` the specific force, `V` the velocity, `C` the body-to-ENU attitude, all in
//! ENU, `w_ie = [0, Omega cos L, Omega sin L]`,
//! `w_en = [-V_N / (R_M + h), V_E / (R_N + h), V_E tan L / (R_N + h)]`, WGS-84 radii.
//! Velocity random walk and angle random walk drive `dV` and `phi` as white noise.
//! Observation of one horizontal channel `i` (E or N):
//!
//! ```text
//! z_i = V_INS,i(t - d0) - V_aid,i(t) = dV_i + a_i dt_aid + theta_i
//! ```
//!
//! where `d0` is the compensated aid latency and `a` the horizontal acceleration: an aid
//! late by `d` reports the velocity of `t - d`, which differs from the one at
//! `t - d0` by `a (d - d0)` to first order.
//!
//! Neglected (stated, not forgotten): the height error (aided), the gravity error of the
//! latitude error, the variation of the radii with latitude (3e-7 /s per unit of `dL` at
//! 200 m/s north), products of errors except two kinds. The products in the kinematic
//! terms (transport rate, Earth rate, `tan L`, e.g. `dw_en(dV) x dV`, 0.2 mg at 100 m/s
//! of east velocity error at 55 deg N) are exact to the second order because `A` is
//! evaluated at the midpoint between the INS and the estimated true state
//! ([`super::kinematics::FlightStep::linearisation_point`]). The other is the second
//! order of the specific-force coupling, in the specific force as the INS resolves it,
//! `f = C_INS f_b` (what the estimator has, from the INS velocity or its IMU):
//! `f x phi` is the first order of `(C_INS - C_true) f_b = (I - R(phi)) f`,
//! `R(phi) = C_true C_INS^T = exp([phi x])`, and without
//! heading aiding the azimuth error of a 1 deg/h unit reaches 3 degrees in 2 h, where
//! `1/2 phi x (phi x f)` is `|phi_U| |phi_h| g / 2` (0.1 mg at 50 mrad and 5 mrad) and
//! more in turns: the accelerometer's whole error budget. It is linearised at the
//! bank's estimate `phi_ref` (one extended-Kalman step shared by every cell,
//! [`add_large_angle_terms`]); without it the filter's tilt was outside its 3 sigma up to
//! 6 % of a 2 h flight on such a unit.
//!
//! # Discretisation
//! `A` changes at every step with `f`, `V`, `C` and `L`; over one aid interval
//! (0.1 s) it is taken constant at the step's mean values, and eqs. 13-14 are summed as
//! Taylor series:
//!
//! ```text
//! Phi = sum_(k<=4) (A dt)^k / k!
//! Qd  = sum_k T_k dt^(k+1) / (k+1)!,   T_0 = Q,   T_k = A T_(k-1) + T_(k-1) A^T
//! ```
//!
//! (`Qd = int_0^dt e^(As) Q e^(A^T s) ds` expanded), the fixed noise to `T_3`. Only the
//! drift rows of `A` depend on a cell's `tau_w`, so the step is computed once
//! ([`step_base`]) and each `tau_w` row adds its drift columns from `U_k = A^k E`
//! ([`StepBase::for_tau`]). The Gauss-Markov rows are exact (`exp(-dt / tau)`). Against
//! a fine integration (a test) `Phi` is within 1e-9 relative, and the covariance one
//! step later within 1e-9 at 0.1 s and 1e-7 at 1 s. Longer steps are cut into pieces of
//! at most [`MAX_SUBSTEP_S`].
//!
//! # Scaled units
//! Inside the filters the state is in `[m/s, m/s, mrad x 3, mrad, mg x 3, deg/h x 6, s]`
//! ([`SCALE`]), which keeps the covariance between about 1e-8 and 1e4.
//!
//! References: D. H. Titterton, J. L. Weston, *Strapdown Inertial Navigation
//! Technology*, 2nd ed., 2004, ch. 12.3 (phi-angle error equations); P. D. Groves,
//! *Principles of GNSS, Inertial, and Multisensor Integrated Navigation Systems*, 2nd
//! ed., 2013, ch. 14.2 (local-navigation-frame error propagation), ch. 2.4 (WGS-84).

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

pub use super::frame::{Flight, Rates, Terms, earth};
use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

/// State dimension.
pub const N: usize = 16;
/// State vector.
pub type State = SVector<f64, N>;
/// Square matrix of the state dimension.
pub type Mat = SMatrix<f64, N, N>;

/// East velocity error, m/s.
pub const VE: usize = 0;
/// North velocity error, m/s.
pub const VN: usize = 1;
/// Attitude error about east, rad.
pub const PE: usize = 2;
/// Attitude error about north, rad.
pub const PN: usize = 3;
/// Azimuth error (about up), rad.
pub const PU: usize = 4;
/// Latitude error, rad.
pub const LAT: usize = 5;
/// First accelerometer error (body x), m/s^2; then y, z.
pub const ACC: usize = 6;
/// First gyro turn-on bias (body x), rad/s; then y, z.
pub const BIAS: usize = 9;
/// First gyro drift (body x), rad/s; then y, z.
pub const GYR: usize = 12;
/// Aid latency error, s.
pub const DT: usize = 15;

/// The published order of the state (`InsHealth.coupled_state`, `SimTruth.coupled_state`):
/// the 13 states of the first layout (`dV_E, dV_N, phi_E, phi_N, phi_U, dL, nabla x3,
/// eps x3, dt_aid`), then what later versions added at the end (the turn-on biases), so
/// that readers of the first layout keep their indices. `PUBLISHED[k]` is the state
/// index of published entry `k`.
pub const PUBLISHED: [usize; N] = [
    VE,
    VN,
    PE,
    PN,
    PU,
    LAT,
    ACC,
    ACC + 1,
    ACC + 2,
    GYR,
    GYR + 1,
    GYR + 2,
    DT,
    BIAS,
    BIAS + 1,
    BIAS + 2,
];

/// Indices of the states in the published order ([`PUBLISHED`]): what a reader of
/// `coupled_state` indexes with.
pub mod published {
    /// East velocity error.
    pub const VE: usize = 0;
    /// North velocity error.
    pub const VN: usize = 1;
    /// Attitude error about east.
    pub const PE: usize = 2;
    /// Attitude error about north.
    pub const PN: usize = 3;
    /// Azimuth error.
    pub const PU: usize = 4;
    /// Latitude error.
    pub const LAT: usize = 5;
    /// First accelerometer error.
    pub const ACC: usize = 6;
    /// First gyro drift.
    pub const GYR: usize = 9;
    /// Aid latency error.
    pub const DT: usize = 12;
    /// First gyro turn-on bias.
    pub const BIAS: usize = 13;
}

const _: () = {
    use published as p;
    assert!(PUBLISHED[p::VE] == VE && PUBLISHED[p::VN] == VN && PUBLISHED[p::PE] == PE);
    assert!(PUBLISHED[p::PN] == PN && PUBLISHED[p::PU] == PU && PUBLISHED[p::LAT] == LAT);
    assert!(PUBLISHED[p::ACC] == ACC && PUBLISHED[p::GYR] == GYR && PUBLISHED[p::DT] == DT);
    assert!(PUBLISHED[p::BIAS] == BIAS);
};

/// `x` in the published order ([`PUBLISHED`]).
pub fn published(x: &[f64; N]) -> [f64; N] {
    std::array::from_fn(|k| x[PUBLISHED[k]])
}

/// Internal units per SI unit.
pub const SCALE: [f64; N] = [
    1.0,
    1.0,
    1.0 / MILLIRAD,
    1.0 / MILLIRAD,
    1.0 / MILLIRAD,
    1.0 / MILLIRAD,
    1.0 / MILLI_G,
    1.0 / MILLI_G,
    1.0 / MILLI_G,
    1.0 / DEG_PER_HOUR,
    1.0 / DEG_PER_HOUR,
    1.0 / DEG_PER_HOUR,
    1.0 / DEG_PER_HOUR,
    1.0 / DEG_PER_HOUR,
    1.0 / DEG_PER_HOUR,
    1.0,
];

/// Steps longer than this (an aid gap) are propagated in pieces, s.
pub const MAX_SUBSTEP_S: f64 = 1.0;

/// The error model's fixed parameters (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CoupledModel {
    /// Accelerometer error SD per axis, m/s^2.
    pub accel_sigma: f64,
    /// Accelerometer error correlation time, s.
    pub accel_tau: f64,
    /// Velocity random walk, m/s/sqrt(s).
    pub velocity_random_walk: f64,
    /// Angle random walk, rad/sqrt(s).
    pub angle_random_walk: f64,
    /// Random walk of the aid latency, s/sqrt(s) (0: a constant).
    pub latency_random_walk: f64,
    /// Terms on.
    pub terms: Terms,
}

/// `A` in internal units for a flight state, without the gyro-drift decay (which is
/// the only part that depends on a cell's `tau_w`, added by [`with_drift_decay`]).
pub fn a_matrix(m: &CoupledModel, fl: &Flight) -> Mat {
    let mut a = Mat::zeros();
    let t = &m.terms;
    let r = t.rates(&fl.velocity, fl.latitude, fl.height);
    let (v, f, c) = (&fl.velocity, &fl.specific_force, &fl.attitude);
    let (s, co) = fl.latitude.sin_cos();
    let omega = r.w_ie.norm();
    let tan = fl.latitude.tan();
    let sec2 = 1.0 / (co * co);
    let tr = if t.transport_rate { 1.0 } else { 0.0 };
    // Velocity rows: f x phi, C nabla, -w x dV, -(2 dw_ie + dw_en) x V.
    a[(VE, PN)] = -f.z;
    a[(VE, PU)] = f.y;
    a[(VN, PE)] = f.z;
    a[(VN, PU)] = -f.x;
    for j in 0..3 {
        a[(VE, ACC + j)] = c[(0, j)];
        a[(VN, ACC + j)] = c[(1, j)];
    }
    let w_u = 2.0 * r.w_ie.z + r.w_en.z;
    a[(VE, VN)] = w_u;
    a[(VN, VE)] = -w_u;
    // dw = 2 dw_ie + dw_en: d(dw_N)/d(dV_E) = 1/rn, d(dw_N)/d(dL) = -2 Omega sin L,
    // d(dw_U)/d(dV_E) = tan L / rn, d(dw_U)/d(dL) = 2 Omega cos L + V_E sec^2 L / rn,
    // d(dw_E)/d(dV_N) = -1/rm (transport terms only with the transport rate).
    let dwn_dve = tr / r.rn;
    let dwn_dl = -2.0 * omega * s;
    let dwu_dve = tr * tan / r.rn;
    let dwu_dl = 2.0 * omega * co + tr * v.x * sec2 / r.rn;
    let dwe_dvn = -tr / r.rm;
    // dV_E' += -V_U dw_N + V_N dw_U;  dV_N' += -V_E dw_U + V_U dw_E.
    a[(VE, VE)] += -v.z * dwn_dve + v.y * dwu_dve;
    a[(VE, LAT)] += -v.z * dwn_dl + v.y * dwu_dl;
    a[(VN, VE)] += -v.x * dwu_dve;
    a[(VN, LAT)] += -v.x * dwu_dl;
    a[(VN, VN)] += v.z * dwe_dvn;
    // Attitude rows: -w_in x phi, dw_in, -C (b + eps).
    let w = r.w_ie + r.w_en;
    a[(PE, PN)] = w.z;
    a[(PE, PU)] = -w.y;
    a[(PN, PE)] = -w.z;
    a[(PN, PU)] = w.x;
    a[(PU, PE)] = w.y;
    a[(PU, PN)] = -w.x;
    a[(PE, VN)] = -1.0 / r.rm;
    a[(PN, VE)] = 1.0 / r.rn;
    a[(PN, LAT)] = -omega * s;
    a[(PU, VE)] = tr * tan / r.rn;
    a[(PU, LAT)] = omega * co + tr * v.x * sec2 / r.rn;
    for i in 0..3 {
        for j in 0..3 {
            a[(PE + i, BIAS + j)] = -c[(i, j)];
            a[(PE + i, GYR + j)] = -c[(i, j)];
        }
    }
    a[(LAT, VN)] = 1.0 / r.rm;
    for k in 0..3 {
        a[(ACC + k, ACC + k)] = -1.0 / m.accel_tau;
    }
    scale(&a)
}

/// The second-order specific-force terms at a large attitude error, linearised at
/// `phi_ref` (ENU, rad), `f` the specific force as the INS resolves it (`C_INS f_b`;
/// in the true one, `C_true f_b`, the second order has the other sign): with
/// `M = 1/2 (phi_ref f^T + (phi_ref . f) I - 2 f phi_ref^T)`,
///
/// ```text
/// (I - R(phi)) f = f x phi - 1/2 phi x (phi x f) + O(phi^3)
///                ~ (f x - M) phi + 1/2 phi_ref x (phi_ref x f)
/// ```
///
/// (exact at `phi = phi_ref` to second order, its slope there too). Adds `-M` to the
/// horizontal velocity rows of `a` (internal units, as [`a_matrix`] returns it) and
/// returns the known drive `1/2 phi_ref x (phi_ref x f)` of `dV_E`, `dV_N` (m/s^2).
/// `phi_ref = 0` leaves `a` as it is and drives nothing.
pub fn add_large_angle_terms(a: &mut Mat, f: &Vector3<f64>, phi_ref: &Vector3<f64>) -> [f64; 2] {
    if *phi_ref == Vector3::zeros() {
        return [0.0; 2];
    }
    let p = phi_ref;
    let m = (p * f.transpose() + Matrix3::identity() * p.dot(f) - 2.0 * f * p.transpose()) * 0.5;
    for (row, i) in [VE, VN].into_iter().enumerate() {
        for k in 0..3 {
            a[(i, PE + k)] -= m[(row, k)] * SCALE[i] / SCALE[PE + k];
        }
    }
    let u = p.cross(&p.cross(f)) * 0.5;
    [u.x, u.y]
}

/// `A` of a flight step (internal units) at its linearisation point
/// ([`super::kinematics::FlightStep::linearisation_point`]: the kinematic terms at the
/// midpoint between the INS and the estimated true state) with the large-angle terms
/// at the step's `attitude_error_ref`, and their drive of `dV_E`, `dV_N` over the whole
/// step (m/s, the drive held over it).
pub fn linearised_a(m: &CoupledModel, fs: &super::kinematics::FlightStep) -> (Mat, [f64; 2]) {
    let mut a = a_matrix(m, &fs.linearisation_point());
    let u = add_large_angle_terms(&mut a, &fs.flight.specific_force, &fs.attitude_error_ref);
    (a, [u[0] * fs.dt * SCALE[VE], u[1] * fs.dt * SCALE[VN]])
}

/// SI matrix to internal units: `D A D^-1`.
fn scale(a: &Mat) -> Mat {
    Mat::from_fn(|i, j| a[(i, j)] * SCALE[i] / SCALE[j])
}

/// `a` with the gyro-drift decay `-1 / tau_w` on the drift rows.
pub fn with_drift_decay(a: &Mat, tau_w: f64) -> Mat {
    let mut a = *a;
    for k in 0..3 {
        a[(GYR + k, GYR + k)] = -1.0 / tau_w;
    }
    a
}

/// Diagonal of the continuous process noise `G G^T` (internal units) of everything but
/// the gyro drift: velocity and angle random walk, accelerometer errors, latency.
pub fn q_fixed(m: &CoupledModel) -> SVector<f64, N> {
    let mut q = SVector::<f64, N>::zeros();
    let vrw = m.velocity_random_walk * SCALE[VE];
    let arw = m.angle_random_walk * SCALE[PE];
    let acc = m.accel_sigma * SCALE[ACC];
    q[VE] = vrw * vrw;
    q[VN] = vrw * vrw;
    for k in 0..3 {
        q[PE + k] = arw * arw;
        q[ACC + k] = 2.0 * acc * acc / m.accel_tau;
    }
    q[DT] = (m.latency_random_walk * SCALE[DT]).powi(2);
    q
}

/// Diagonal of `G G^T` of a gyro drift of unit SD (1 deg/h) with correlation time
/// `tau_w`: `2 / tau_w` (deg/h)^2/s on the drift rows.
pub fn q_drift_unit(tau_w: f64) -> SVector<f64, N> {
    let mut q = SVector::<f64, N>::zeros();
    for k in 0..3 {
        q[GYR + k] = 2.0 / tau_w;
    }
    q
}

/// One step's transition and process noise for one `tau_w` (internal units): `phi`,
/// and `Qd = qd_fixed + sigma^2 qd_drift` for a drift of `sigma` deg/h.
#[derive(Debug, Clone, PartialEq)]
pub struct Discrete {
    /// Transition matrix.
    pub phi: Mat,
    /// Process noise of everything but the drift.
    pub qd_fixed: Mat,
    /// Process noise of a unit drift.
    pub qd_drift: Mat,
}

/// The part of a step's discretisation that no cell's `tau_w` changes: `A` without the
/// drift decay, `Phi` except its drift columns, and the process noise of everything
/// but the drift (that noise never reaches the drift states).
#[derive(Debug, Clone, PartialEq)]
pub struct StepBase {
    a: Mat,
    phi: Mat,
    qd_fixed: Mat,
    dt: f64,
    /// The nonzeros `(index in DRIFT_BLOCK, value)` of each navigation row of `A` in
    /// the columns of [`DRIFT_BLOCK`], in column order (what `U_k` needs), and their
    /// number.
    nav_nz: [[(usize, f64); 9]; ACC],
    nav_nz_len: [usize; ACC],
}

/// The series `sum_k (A dt)^k / k!` to the fourth power, and
/// `Qd = sum_k T_k dt^(k+1) / (k+1)!` with `T_0 = Q`, `T_k = A T_(k-1) + T_(k-1) A^T`
/// (the Taylor series of `int_0^dt e^(As) Q e^(A^T s) ds`) to `T_3`.
pub fn step_base(a: &Mat, q_fixed: &SVector<f64, N>, dt: f64) -> StepBase {
    let ad = a * dt;
    let ad2 = ad * ad;
    let ad3 = ad2 * ad;
    let phi = Mat::identity() + ad + ad2 * 0.5 + ad3 * (1.0 / 6.0) + ad3 * ad * (1.0 / 24.0);
    let mut t = Mat::from_diagonal(q_fixed);
    let mut qd = t * dt;
    let mut coef = dt;
    for k in 1..=3 {
        let at = a * t;
        t = at + at.transpose();
        coef *= dt / (k + 1) as f64;
        qd += t * coef;
    }
    let mut qd = (qd + qd.transpose()) * 0.5;
    let mut phi = phi;
    for k in ACC..N {
        let d = a[(k, k)];
        for j in 0..N {
            phi[(k, j)] = 0.0;
        }
        phi[(k, k)] = (d * dt).exp();
        // The sensor state's own variance exactly: q (1 - exp(-2 dt / tau)) tau / 2.
        if d != 0.0 {
            qd[(k, k)] = q_fixed[k] * (1.0 - (2.0 * d * dt).exp()) / (-2.0 * d);
        }
    }
    let mut nav_nz = [[(0, 0.0); 9]; ACC];
    let mut nav_nz_len = [0; ACC];
    for r in 0..ACC {
        for (ma, &m) in DRIFT_BLOCK.iter().enumerate() {
            if a[(r, m)] != 0.0 {
                nav_nz[r][nav_nz_len[r]] = (ma, a[(r, m)]);
                nav_nz_len[r] += 1;
            }
        }
    }
    StepBase {
        a: *a,
        phi,
        qd_fixed: qd,
        dt,
        nav_nz,
        nav_nz_len,
    }
}

impl StepBase {
    /// `Phi` but for its drift columns (those of `tau_w = infinity`).
    pub fn phi(&self) -> &Mat {
        &self.phi
    }

    /// The process noise of everything but the drift.
    pub fn qd_fixed(&self) -> &Mat {
        &self.qd_fixed
    }

    /// The step for drift correlation time `tau_w` (s): the drift columns of `Phi`
    /// from `U_k = A^k E` (`E` the drift columns of the identity, `A` with the decay),
    /// and the unit-drift noise `(2 / tau_w) sum_(i+j<=3) dt^(i+j+1) / ((i+j+1) i! j!)
    /// U_i U_j^T`, its drift block exact.
    pub fn for_tau(&self, tau_w: f64) -> Discrete {
        let a = with_drift_decay(&self.a, tau_w);
        let dt = self.dt;
        let mut u = [SMatrix::<f64, N, 3>::zeros(); 4];
        for k in 0..3 {
            u[0][(GYR + k, k)] = 1.0;
        }
        for k in 1..4 {
            u[k] = a * u[k - 1];
        }
        let mut phi = self.phi;
        let mut cols = SMatrix::<f64, N, 3>::zeros();
        let mut c = 1.0;
        for (k, uk) in u.iter().enumerate() {
            if k > 0 {
                c *= dt / k as f64;
            }
            cols += uk * c;
        }
        let decay = (-dt / tau_w).exp();
        for k in 0..3 {
            for i in 0..N {
                phi[(i, GYR + k)] = cols[(i, k)];
            }
            for i in ACC..N {
                phi[(i, GYR + k)] = 0.0;
            }
            phi[(GYR + k, GYR + k)] = decay;
        }
        let fact = [1.0, 1.0, 2.0, 6.0];
        let mut qd = Mat::zeros();
        for i in 0..4 {
            for j in i..4 - i {
                let m = (i + j + 1) as f64;
                let c = dt.powi((i + j + 1) as i32) / (m * fact[i] * fact[j]);
                let uu = u[i] * u[j].transpose() * c;
                qd += uu;
                if j != i {
                    qd += uu.transpose();
                }
            }
        }
        let mut qd = (qd + qd.transpose()) * (1.0 / tau_w);
        for k in 0..3 {
            qd[(GYR + k, GYR + k)] = 1.0 - (-2.0 * dt / tau_w).exp();
        }
        Discrete {
            phi,
            qd_fixed: self.qd_fixed,
            qd_drift: qd,
        }
    }
}

/// The states a gyro drift reaches through `U_k = A^k E` (`k <= 3`): the navigation
/// errors and the drifts. `qd_drift` and the drift columns of `Phi` are zero elsewhere.
pub const DRIFT_BLOCK: [usize; 9] = [VE, VN, PE, PN, PU, LAT, GYR, GYR + 1, GYR + 2];

/// What of one step's discretisation depends on `tau_w` (internal units), in the form
/// the bank's filters take it; the rest of [`Discrete`] is the same for every `tau_w`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriftPart {
    /// `Phi[(i, GYR + g)]` of the navigation rows `i < ACC`.
    pub phi: [[f64; 3]; ACC],
    /// `exp(-dt / tau_w)`, `Phi`'s drift diagonal.
    pub decay: f64,
    /// `qd_drift[(DRIFT_BLOCK[a], DRIFT_BLOCK[b])]`.
    pub qd: [[f64; 9]; 9],
}

impl DriftPart {
    /// The part of `d` that depends on `tau_w`.
    pub fn of(d: &Discrete) -> Self {
        Self {
            phi: std::array::from_fn(|i| std::array::from_fn(|g| d.phi[(i, GYR + g)])),
            decay: d.phi[(GYR, GYR)],
            qd: std::array::from_fn(|a| {
                std::array::from_fn(|b| d.qd_drift[(DRIFT_BLOCK[a], DRIFT_BLOCK[b])])
            }),
        }
    }
}

impl StepBase {
    /// [`StepBase::for_tau`] reduced to its [`DriftPart`], without the dense products:
    /// `U_k` only on [`DRIFT_BLOCK`] and `qd_drift` only there. Every entry is the same
    /// sequence of floating-point operations as in `for_tau` with the products that are
    /// zero by structure left out, so the values are identical.
    pub fn drift_part(&self, tau_w: f64) -> DriftPart {
        let dt = self.dt;
        // U_k on DRIFT_BLOCK: U_0 = E, U_k = A U_(k-1) (A with the decay; rows of A
        // outside the block never reach it, and U_(k-1) is zero outside it).
        let decay_rate = -1.0 / tau_w;
        let mut u = [[[0.0; 3]; 9]; 4];
        for (g, row) in u[0][6..].iter_mut().enumerate() {
            row[g] = 1.0;
        }
        for k in 1..4 {
            let prev = u[k - 1];
            for (r, ur) in u[k][..ACC].iter_mut().enumerate() {
                let mut acc = [0.0; 3];
                for &(ma, a) in &self.nav_nz[r][..self.nav_nz_len[r]] {
                    for g in 0..3 {
                        acc[g] += a * prev[ma][g];
                    }
                }
                *ur = acc;
            }
            // The drift rows of A have only the decay.
            for ra in 6..9 {
                for g in 0..3 {
                    u[k][ra][g] = decay_rate * prev[ra][g];
                }
            }
        }
        // Phi's drift columns: sum_k U_k dt^k / k!, the coefficient built as in for_tau.
        let mut c = [1.0; 4];
        for k in 1..4 {
            c[k] = c[k - 1] * (dt / k as f64);
        }
        let phi = std::array::from_fn(|i| {
            std::array::from_fn(|g| {
                let mut v = 0.0;
                for k in 1..4 {
                    v += u[k][i][g] * c[k];
                }
                v
            })
        });
        // qd: the terms (i, j) of for_tau in its order, T_ij = U_i U_j^T c_ij, each
        // left out where it is zero by structure. U_0 U_j^T is U_j's row as a column:
        // (U_0 U_j^T)[a][b] = U_j[b][a - GYR] when a is a drift state, else 0.
        let fact = [1.0, 1.0, 2.0, 6.0];
        let coef = |i: usize, j: usize| {
            let m = (i + j + 1) as f64;
            dt.powi((i + j + 1) as i32) / (m * fact[i] * fact[j])
        };
        let (c01, c02, c03, c11, c12) =
            (coef(0, 1), coef(0, 2), coef(0, 3), coef(1, 1), coef(1, 2));
        let live1: [bool; 9] = std::array::from_fn(|a| u[1][a] != [0.0; 3]);
        let t = |ui: &[[f64; 3]; 9], uj: &[[f64; 3]; 9], a: usize, b: usize, c: f64| {
            (ui[a][0] * uj[b][0] + ui[a][1] * uj[b][1] + ui[a][2] * uj[b][2]) * c
        };
        // `q` plus the terms of U_1 (T_11, T_12, T_12^T) of entry (a, b), one by one.
        let t1 = |q: f64, a: usize, b: usize| {
            let mut q = q;
            if live1[a] && live1[b] {
                q += t(&u[1], &u[1], a, b, c11);
            }
            if live1[a] {
                q += t(&u[1], &u[2], a, b, c12);
            }
            if live1[b] {
                q += t(&u[1], &u[2], b, a, c12);
            }
            q
        };
        let mut raw = [[0.0; 9]; 9];
        // The drift block's off-diagonal is zero (U_k's drift rows are diagonal), its
        // diagonal set exactly below.
        for a in 0..6 {
            for (b, v) in raw[a][..6].iter_mut().enumerate() {
                *v = t1(0.0, a, b);
            }
            for g in 6..9 {
                // (a, g) and (g, a): the T_0j terms (U_j[a][g - GYR] c_0j), then U_1's.
                let t0 = u[1][a][g - 6] * c01 + u[2][a][g - 6] * c02 + u[3][a][g - 6] * c03;
                raw[a][g] = t1(t0, a, g);
                raw[g][a] = t1(t0, g, a);
            }
        }
        let inv = 1.0 / tau_w;
        let mut qd: [[f64; 9]; 9] =
            std::array::from_fn(|a| std::array::from_fn(|b| (raw[a][b] + raw[b][a]) * inv));
        for g in 0..3 {
            qd[6 + g][6 + g] = 1.0 - (-2.0 * dt / tau_w).exp();
        }
        DriftPart {
            phi,
            decay: (-dt / tau_w).exp(),
            qd,
        }
    }
}

/// `Phi` and `Qd` for `A` (with its drift decay `tau_w` (s)) over `dt`: [`step_base`]
/// then [`StepBase::for_tau`].
pub fn discretize(a: &Mat, q_fixed: &SVector<f64, N>, tau_w: f64, dt: f64) -> Discrete {
    step_base(a, q_fixed, dt).for_tau(tau_w)
}

/// The two observation rows (internal units): `z_E = dV_E + a_E dt_aid`,
/// `z_N = dV_N + a_N dt_aid`, with the horizontal acceleration `acc` (m/s^2).
pub fn observation_rows(acc: [f64; 2]) -> [(usize, f64, f64); 2] {
    // Each row has two nonzeros: 1 on its velocity, a_i / SCALE[DT] on the latency.
    [(VE, 1.0, acc[0] / SCALE[DT]), (VN, 1.0, acc[1] / SCALE[DT])]
}
