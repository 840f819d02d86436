//! The paper's one-channel INS error model (eqs. 4-10) and its exact discretisation
//! (eqs. 12-14).
//!
//! Continuous model, state `x = [dV, delta, da, dw]` (eq. 8):
//!
//! ```text
//! x' = A x + G xi                     (4)        z = H x + theta     (5)
//! A = [ 0    -g   1         0                    H = [1 0 0 0]
//!       1/R   0   0         1
//!       0     0  -1/tau_a   0                                        (9)
//!       0     0   0        -1/tau_w ]
//! G = diag(0, 0, sigma_a sqrt(2/tau_a), sigma_w sqrt(2/tau_w))       (10)
//! ```
//!
//! `dV` velocity error (m/s), `delta` tilt / vertical deflection (rad), `da`
//! accelerometer error (m/s^2, first-order Gauss-Markov, eq. 6), `dw` gyro drift
//! (rad/s, eq. 7). The discrete form `x_i = Phi_i x_{i-1} + Gamma_i xi` (eq. 12) is
//! computed exactly for any step with Van Loan's method instead of integrating
//! eqs. 13-14:
//!
//! ```text
//! E = expm([[-A, G G^T], [0, A^T]] dt);   Phi = E22^T;   Qd = Phi E12
//! ```
//!
//! # Scaled units
//! Inside the filters the state is `[dV m/s, delta mrad, da mg, dw deg/h]`: in SI the
//! diagonal of P spans about 1e-2 .. 1e-16, in these units 1e-2 .. 1, which keeps the
//! Riccati recursion well conditioned. [`Scaling`] is the only place that knows the
//! factors; everything at the API is SI.
//!
//! Reference: C. F. Van Loan, "Computing integrals involving the matrix exponential",
//! IEEE Trans. AC 23(3), 1978.

use nalgebra::{Matrix4, SMatrix, Vector4};

use crate::estimation::units::{DEG_PER_HOUR, MILLI_G, MILLIRAD};

/// State dimension of one channel.
pub(crate) const N: usize = 4;

/// Index of the velocity error dV in the state.
pub(crate) const DV: usize = 0;
/// Index of the tilt delta in the state.
pub(crate) const DELTA: usize = 1;
/// Index of the accelerometer error da in the state.
pub(crate) const DA: usize = 2;
/// Index of the gyro drift dw in the state.
pub const DW: usize = 3;

/// Conversion between SI and the filters' internal units.
///
/// `x_scaled = D x_si` with `D = diag(1, 1e3, 1/mg, 1/(deg/h))`.
#[derive(Debug, Clone, Copy)]
pub struct Scaling;

impl Scaling {
    /// Diagonal of D (internal units per SI unit).
    pub const D: [f64; N] = [1.0, 1.0 / MILLIRAD, 1.0 / MILLI_G, 1.0 / DEG_PER_HOUR];

    /// Internal state to SI.
    pub(crate) fn state_to_si(x: &Vector4<f64>) -> Vector4<f64> {
        Vector4::from_fn(|i, _| x[i] / Self::D[i])
    }

    /// Internal covariance to SI: `D^-1 P D^-1`.
    pub(crate) fn cov_to_si(p: &Matrix4<f64>) -> Matrix4<f64> {
        Matrix4::from_fn(|i, j| p[(i, j)] / (Self::D[i] * Self::D[j]))
    }
}

/// The parts of the model every cell of a channel shares (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LoopModel {
    /// Gravity g, m/s^2.
    pub gravity: f64,
    /// Earth radius R, m.
    pub earth_radius: f64,
    /// Accelerometer error standard deviation sigma_a, m/s^2.
    pub accel_sigma: f64,
    /// Accelerometer error correlation time tau_a, s.
    pub accel_tau: f64,
}

/// Gyro-drift model of one cell (eq. 7), SI.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GyroModel {
    /// Correlation time tau_w, s.
    pub tau: f64,
    /// Standard deviation sigma_w, rad/s.
    pub sigma: f64,
}

impl GyroModel {
    /// Spectral parameter q = 2 sigma^2 / tau of the drift, rad^2/s^3: what a few
    /// hours of velocity data identify well.
    pub fn q(&self) -> f64 {
        2.0 * self.sigma * self.sigma / self.tau
    }
}

/// One step of the discrete model at a fixed dt and tau_w, internal units.
///
/// The process noise is linear in `G G^T`, so it is kept as two parts and a cell with
/// drift sigma `s` (deg/h) uses `Qd = qd_accel + s^2 qd_gyro_unit`: one discretisation
/// serves every sigma of a tau row of the bank.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discrete {
    /// Transition matrix Phi (eq. 12).
    pub phi: Matrix4<f64>,
    /// Process noise from the accelerometer error.
    pub qd_accel: Matrix4<f64>,
    /// Process noise from a gyro drift of unit sigma (1 deg/h).
    pub qd_gyro_unit: Matrix4<f64>,
}

impl Discrete {
    /// Process noise covariance for a drift of `sigma_scaled` deg/h.
    #[inline]
    pub(crate) fn qd(&self, sigma_scaled: f64) -> Matrix4<f64> {
        self.qd_accel + self.qd_gyro_unit * (sigma_scaled * sigma_scaled)
    }
}

impl LoopModel {
    #[cfg(test)]
    /// Schuler angular frequency w0 = sqrt(g / R), rad/s (eq. 1).
    pub(crate) fn schuler_frequency(&self) -> f64 {
        (self.gravity / self.earth_radius).sqrt()
    }

    /// Continuous A (eq. 9) in SI.
    pub(crate) fn a_si(&self, tau_w: f64) -> Matrix4<f64> {
        let mut a = Matrix4::zeros();
        a[(DV, DELTA)] = -self.gravity;
        a[(DV, DA)] = 1.0;
        a[(DELTA, DV)] = 1.0 / self.earth_radius;
        a[(DELTA, DW)] = 1.0;
        a[(DA, DA)] = -1.0 / self.accel_tau;
        a[(DW, DW)] = -1.0 / tau_w;
        a
    }

    /// Diagonal of `G G^T` (eq. 10) in SI.
    pub(crate) fn ggt_diag_si(&self, gyro: GyroModel) -> Vector4<f64> {
        Vector4::new(
            0.0,
            0.0,
            2.0 * self.accel_sigma * self.accel_sigma / self.accel_tau,
            2.0 * gyro.sigma * gyro.sigma / gyro.tau,
        )
    }

    /// Continuous A in internal units: `D A D^-1`.
    pub(crate) fn a_scaled(&self, tau_w: f64) -> Matrix4<f64> {
        let a = self.a_si(tau_w);
        Matrix4::from_fn(|i, j| a[(i, j)] * Scaling::D[i] / Scaling::D[j])
    }

    /// Exact discretisation at step `dt` (s) for drift correlation time `tau_w` (s).
    pub fn discretize(&self, tau_w: f64, dt: f64) -> Discrete {
        let a = self.a_scaled(tau_w);
        let d = Scaling::D;
        let mut ggt_accel = Matrix4::zeros();
        ggt_accel[(DA, DA)] =
            2.0 * self.accel_sigma * self.accel_sigma / self.accel_tau * d[DA] * d[DA];
        let mut ggt_gyro = Matrix4::zeros();
        // Unit sigma in internal units is 1 deg/h, so G G^T = 2 / tau_w (deg/h)^2 / s.
        ggt_gyro[(DW, DW)] = 2.0 / tau_w;
        let (mut phi, qd_accel) = van_loan(&a, &ggt_accel, dt);
        let (_, qd_gyro_unit) = van_loan(&a, &ggt_gyro, dt);
        // The sensor-error rows are exactly exp(-dt / tau) on the diagonal and zero
        // elsewhere; the cells' structured products rely on it, so make it exact.
        for j in 0..N {
            phi[(DA, j)] = 0.0;
            phi[(DW, j)] = 0.0;
        }
        phi[(DA, DA)] = (-dt / self.accel_tau).exp();
        phi[(DW, DW)] = (-dt / tau_w).exp();
        Discrete {
            phi,
            qd_accel,
            qd_gyro_unit,
        }
    }

    /// Exact discretisation returned in SI, for the simulator and for tests.
    pub fn discretize_si(&self, gyro: GyroModel, dt: f64) -> (Matrix4<f64>, Matrix4<f64>) {
        let a = self.a_si(gyro.tau);
        let ggt = Matrix4::from_diagonal(&self.ggt_diag_si(gyro));
        van_loan(&a, &ggt, dt)
    }
}

/// Van Loan's method: `(Phi, Qd)` for `x' = A x + w`, `E[w w^T] = W delta(t)`, over `dt`.
///
/// `E11 = expm(-A dt)` grows as `exp(dt / tau)` for every decay time `tau` of `A`, and
/// `Qd = Phi E12` cancels that growth: over many `tau` (an aid gap of an hour with a
/// `tau_w` of a minute) only rounding is left and `Qd` is not even positive
/// semi-definite. Such a step is composed of `2^n` equal steps of at most one decay
/// time each: `Phi(2h) = Phi(h)^2`, `Qd(2h) = Phi(h) Qd(h) Phi(h)^T + Qd(h)`. Steps of
/// at most one decay time (every aid interval) are computed directly, as before.
pub(crate) fn van_loan(
    a: &Matrix4<f64>,
    w: &Matrix4<f64>,
    dt: f64,
) -> (Matrix4<f64>, Matrix4<f64>) {
    let rate = (0..4).map(|i| a[(i, i)].abs()).fold(0.0, f64::max);
    let (mut h, mut n) = (dt, 0);
    while h * rate > 1.0 && n < 64 {
        h *= 0.5;
        n += 1;
    }
    let (mut phi, mut qd) = van_loan_step(a, w, h);
    for _ in 0..n {
        let q = phi * qd * phi.transpose() + qd;
        qd = (q + q.transpose()) * 0.5;
        phi *= phi;
    }
    (phi, qd)
}

/// One step of Van Loan's method (accurate while `dt` is at most about one decay time).
fn van_loan_step(a: &Matrix4<f64>, w: &Matrix4<f64>, dt: f64) -> (Matrix4<f64>, Matrix4<f64>) {
    let mut m = SMatrix::<f64, 8, 8>::zeros();
    m.fixed_view_mut::<4, 4>(0, 0).copy_from(&(-a * dt));
    m.fixed_view_mut::<4, 4>(0, 4).copy_from(&(w * dt));
    m.fixed_view_mut::<4, 4>(4, 4)
        .copy_from(&(a.transpose() * dt));
    let e = m.exp();
    let phi: Matrix4<f64> = e.fixed_view::<4, 4>(4, 4).transpose();
    let e12: Matrix4<f64> = e.fixed_view::<4, 4>(0, 4).into();
    let qd = phi * e12;
    (phi, (qd + qd.transpose()) * 0.5)
}

#[cfg(test)]
impl LoopModel {
    /// The paper's loop for tests: g 9.80665 m/s^2, R 6371 km, accelerometer 0.1 mg, 1200 s.
    pub(crate) fn paper() -> Self {
        LoopModel {
            gravity: 9.80665,
            earth_radius: 6.371e6,
            accel_sigma: 1e-4 * 9.80665,
            accel_tau: 1200.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A step of many decay times (a 1 h aid gap, tau_w 60 s) is positive semi-definite
    /// and the composition of its halves; a short step is computed as before.
    #[test]
    fn long_steps_stay_exact_and_positive() {
        let m = LoopModel::paper();
        let a = m.a_scaled(60.0);
        let mut w = Matrix4::zeros();
        w[(DW, DW)] = 2.0 / 60.0;
        w[(DA, DA)] = 1.0 / 600.0;
        let (phi, qd) = van_loan(&a, &w, 3600.0);
        let (p2, q2) = van_loan(&a, &w, 1800.0);
        let composed = p2 * q2 * p2.transpose() + q2;
        assert!(max_rel_diff(&(p2 * p2), &phi) < 1e-12);
        assert!(max_rel_diff(&composed, &qd) < 1e-9, "{qd} vs {composed}");
        let eig = qd.symmetric_eigen().eigenvalues;
        assert!(eig.iter().all(|&e| e >= -1e-12 * eig.max()), "{eig}");
        // Over one decay time or less: Van Loan directly (every aid interval).
        assert_eq!(van_loan(&a, &w, 0.1), van_loan_step(&a, &w, 0.1));
    }

    fn max_rel_diff(a: &Matrix4<f64>, b: &Matrix4<f64>) -> f64 {
        let scale = a.abs().max().max(b.abs().max());
        (a - b).abs().max() / scale
    }

    #[test]
    fn schuler_block_is_a_rotation_at_w0() {
        let m = LoopModel::paper();
        let w0 = m.schuler_frequency();
        // Schuler period 84.4 min.
        assert!((2.0 * std::f64::consts::PI / w0 / 60.0 - 84.4).abs() < 0.1);
        for dt in [0.1, 10.0, 1000.0, 5063.0] {
            let (phi, _) = m.discretize_si(
                GyroModel {
                    tau: 3600.0,
                    sigma: DEG_PER_HOUR,
                },
                dt,
            );
            let (c, s) = ((w0 * dt).cos(), (w0 * dt).sin());
            let g = m.gravity;
            let r = m.earth_radius;
            let want = [[c, -g / w0 * s], [s / (r * w0), c]];
            // Amplitude of each entry, so the error is relative to its own scale.
            let amp = [[1.0, g / w0], [1.0 / (r * w0), 1.0]];
            for i in 0..2 {
                for j in 0..2 {
                    let err = (phi[(i, j)] - want[i][j]).abs() / amp[i][j];
                    assert!(
                        err < 1e-9,
                        "dt {dt} Phi[{i},{j}] {} vs {}",
                        phi[(i, j)],
                        want[i][j]
                    );
                }
            }
            // The drift and accelerometer states decay exponentially.
            assert!((phi[(DW, DW)] - (-dt / 3600.0).exp()).abs() < 1e-12);
            assert!((phi[(DA, DA)] - (-dt / 1200.0).exp()).abs() < 1e-12);
        }
    }

    /// Eqs. 13-14 integrated by a fine explicit scheme: Phi' = A Phi and
    /// Q' = A Q + Q A^T + G G^T must agree with the exact discretisation.
    #[test]
    fn discretisation_matches_fine_integration() {
        let m = LoopModel::paper();
        let gyro = GyroModel {
            tau: 360.0,
            sigma: 0.5 * DEG_PER_HOUR,
        };
        let a = m.a_si(gyro.tau);
        let ggt = Matrix4::from_diagonal(&m.ggt_diag_si(gyro));
        let dt = 60.0;
        let steps = 60_000;
        let h = dt / steps as f64;
        let mut phi = Matrix4::identity();
        let mut q = Matrix4::zeros();
        // Heun's method (second order) keeps the reference error near 1e-9.
        for _ in 0..steps {
            let dphi1 = a * phi;
            let dq1 = a * q + q * a.transpose() + ggt;
            let phi_e = phi + dphi1 * h;
            let q_e = q + dq1 * h;
            let dphi2 = a * phi_e;
            let dq2 = a * q_e + q_e * a.transpose() + ggt;
            phi += (dphi1 + dphi2) * (0.5 * h);
            q += (dq1 + dq2) * (0.5 * h);
        }
        let (phi_x, q_x) = m.discretize_si(gyro, dt);
        assert!(max_rel_diff(&phi, &phi_x) < 1e-8, "Phi {phi} vs {phi_x}");
        // Compare Q elementwise relative to the diagonal scale of each entry.
        for i in 0..N {
            for j in 0..N {
                let scale = (q_x[(i, i)] * q_x[(j, j)]).sqrt();
                assert!(
                    (q[(i, j)] - q_x[(i, j)]).abs() <= 1e-7 * scale,
                    "Q[{i},{j}] {} vs {}",
                    q[(i, j)],
                    q_x[(i, j)]
                );
            }
        }
    }

    #[test]
    fn scaled_discretisation_equals_si() {
        let m = LoopModel::paper();
        let gyro = GyroModel {
            tau: 3600.0,
            sigma: 2.0 * DEG_PER_HOUR,
        };
        let dt = 0.1;
        let (phi_si, q_si) = m.discretize_si(gyro, dt);
        let d = m.discretize(gyro.tau, dt);
        let sigma_scaled = gyro.sigma * Scaling::D[DW];
        let q_back = Scaling::cov_to_si(&d.qd(sigma_scaled));
        let phi_back = Matrix4::from_fn(|i, j| d.phi[(i, j)] / Scaling::D[i] * Scaling::D[j]);
        assert!(max_rel_diff(&phi_si, &phi_back) < 1e-12);
        for i in 0..N {
            for j in 0..N {
                let scale = (q_si[(i, i)] * q_si[(j, j)]).sqrt();
                assert!((q_si[(i, j)] - q_back[(i, j)]).abs() <= 1e-9 * scale);
            }
        }
        // Qd is symmetric and positive semi-definite.
        assert_eq!(q_si, q_si.transpose());
        assert!(q_si.symmetric_eigenvalues().iter().all(|&e| e > -1e-30));
    }

    #[test]
    fn q_is_two_sigma_squared_over_tau() {
        let g = GyroModel {
            tau: 3600.0,
            sigma: DEG_PER_HOUR,
        };
        assert!((g.q() - 2.0 * DEG_PER_HOUR * DEG_PER_HOUR / 3600.0).abs() < 1e-30);
    }
}
