//! One Kalman filter of the coupled model with a fixed gyro-drift model `(tau_w,
//! sigma_w)`: the paper's M1-M4 for the 13-state model, a cell of the coupled bank.
//!
//! The covariance now depends on the data (the specific force, the attitude and the
//! velocity enter `Phi`), so nothing is shared between channels or frozen: every cell
//! carries its own covariance, and the products exploit the structure instead. The
//! sensor rows of `Phi` are diagonal (Gauss-Markov states and the latency do not depend
//! on the navigation errors), so `Phi P Phi^T` costs about a third of a dense product;
//! the two observations are processed one after the other (their noise is
//! uncorrelated), each row `H` having two nonzeros.
//!
//! Joseph form, expanded for a scalar update with gain `K = P h / S`:
//! `P+ = P - K p^T - p K^T + S K K^T` with `p = P h`, on the upper triangle and
//! mirrored, so `P` stays exactly symmetric (Brown & Hwang, 4th ed., eq. 4.2.18).

use super::model::{ACC, Discrete, Mat, N, State};
use crate::estimation::kalman::KalmanError;

/// ln(2 pi).
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// The rows of `Phi` that are dense (navigation errors); the rest are diagonal.
const KIN: usize = ACC;

/// A cell: state and covariance in internal units, and its drift SD (deg/h).
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledCell {
    /// State estimate.
    pub x: State,
    /// Covariance (exactly symmetric).
    pub p: Mat,
    /// Drift SD of this cell, deg/h (selects `Qd`).
    pub sigma_scaled: f64,
}

/// A scalar observation row with two nonzeros `h[i] = hi`, `h[j] = hj`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// First nonzero index and value.
    pub i: usize,
    /// Its coefficient.
    pub hi: f64,
    /// Second nonzero index.
    pub j: usize,
    /// Its coefficient.
    pub hj: f64,
}

/// Innovation and its variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scalar {
    /// `nu = z - h x`, m/s.
    pub nu: f64,
    /// `S = h P h^T + r`, (m/s)^2.
    pub s: f64,
}

impl Scalar {
    /// `nu / sqrt(S)`.
    pub fn normalised(&self) -> f64 {
        self.nu / self.s.sqrt()
    }

    /// `-1/2 (ln 2 pi S + nu^2 / S)`.
    pub fn log_likelihood(&self) -> f64 {
        -0.5 * (LN_2PI + self.s.ln() + self.nu * self.nu / self.s)
    }
}

impl CoupledCell {
    /// A cell at `x0`, `p0` (internal units) for drift SD `sigma_scaled` (deg/h).
    pub fn new(x0: State, p0: Mat, sigma_scaled: f64) -> Self {
        Self {
            x: x0,
            p: p0,
            sigma_scaled,
        }
    }

    /// M1-M2 over one step: `x- = Phi x+`, `P- = Phi P+ Phi^T + Qd`.
    pub fn predict(&mut self, d: &Discrete) {
        self.x = propagate_state(&d.phi, &self.x);
        let s2 = self.sigma_scaled * self.sigma_scaled;
        self.p = propagate_covariance(&d.phi, &self.p, &d.qd_fixed, &d.qd_drift, s2);
    }

    /// The innovation of `z` (m/s) with noise variance `r` ((m/s)^2) on `row`, without
    /// changing anything.
    pub fn innovation(&self, row: &Row, z: f64, r: f64) -> Scalar {
        let hx = row.hi * self.x[row.i] + row.hj * self.x[row.j];
        let p = &self.p;
        let s = row.hi * row.hi * p[(row.i, row.i)]
            + 2.0 * row.hi * row.hj * p[(row.i, row.j)]
            + row.hj * row.hj * p[(row.j, row.j)]
            + r;
        Scalar { nu: z - hx, s }
    }

    /// M3-M4: the update with `z` on `row`; returns the innovation.
    ///
    /// # Errors
    /// [`KalmanError::NotPositiveDefinite`] when `S <= 0` (not reachable with `r > 0`
    /// and a positive semi-definite `P`); the cell is unchanged then.
    pub fn update(&mut self, row: &Row, z: f64, r: f64) -> Result<Scalar, KalmanError> {
        let inn = self.innovation(row, z, r);
        if !(inn.s.is_finite() && inn.s > 0.0) {
            return Err(KalmanError::NotPositiveDefinite { s: inn.s });
        }
        let p = &self.p;
        let ph: State = State::from_fn(|k, _| row.hi * p[(k, row.i)] + row.hj * p[(k, row.j)]);
        let k = ph / inn.s;
        self.x += k * inn.nu;
        let mut out = Mat::zeros();
        for j in 0..N {
            for i in 0..=j {
                let v = p[(i, j)] - k[i] * ph[j] - ph[i] * k[j] + inn.s * k[i] * k[j];
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        self.p = out;
        Ok(inn)
    }
}

/// `Phi x`, the sensor rows of `Phi` diagonal.
pub fn propagate_state(phi: &Mat, x: &State) -> State {
    State::from_fn(|i, _| {
        if i < KIN {
            (0..N).map(|k| phi[(i, k)] * x[k]).sum()
        } else {
            phi[(i, i)] * x[i]
        }
    })
}

/// `Phi P Phi^T + qd_fixed + s2 qd_drift` on the upper triangle, mirrored; the sensor
/// rows of `Phi` diagonal.
fn propagate_covariance(phi: &Mat, p: &Mat, qf: &Mat, qd: &Mat, s2: f64) -> Mat {
    // M = Phi P, row by row.
    let mut m = Mat::zeros();
    for i in 0..KIN {
        for j in 0..N {
            let mut acc = 0.0;
            for k in 0..N {
                acc += phi[(i, k)] * p[(k, j)];
            }
            m[(i, j)] = acc;
        }
    }
    for i in KIN..N {
        let d = phi[(i, i)];
        for j in 0..N {
            m[(i, j)] = d * p[(i, j)];
        }
    }
    // P- = M Phi^T + Q.
    let mut out = Mat::zeros();
    for j in 0..N {
        for i in 0..=j {
            let mp = if j < KIN {
                let mut acc = 0.0;
                for k in 0..N {
                    acc += m[(i, k)] * phi[(j, k)];
                }
                acc
            } else {
                m[(i, j)] * phi[(j, j)]
            };
            let v = mp + qf[(i, j)] + s2 * qd[(i, j)];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}
