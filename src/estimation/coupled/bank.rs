//! Modules M5-M6 on the coupled model: a bank of coupled filters over the
//! `(tau_w, sigma_w)` box, one gyro-drift model shared by the three gyro axes.
//!
//! Why shared: the gyros of one IMU are usually of one type and their drift models are
//! alike, and a bank per axis would need the product of three grids (10^7 cells at
//! 13 x 33 each); the data of a flight do not separate three drift models anyway, since
//! the vertical gyro shows only through the azimuth in manoeuvres. Each cell is one
//! 13-state filter of both horizontal channels, so its likelihood is the joint one of
//! both channels' innovations; the GLR, the mixture and the identification are the
//! grid bank's ([`crate::estimation::grid_bank`]), the same code as the paper's bank, on
//! that joint likelihood.
//!
//! The covariances depend on the data here, so neither the gain freezing nor the
//! east/north sharing of the paper bank apply; the cost is kept down by the structure
//! of `Phi` ([`super::filter`]), by running the cells in SIMD blocks
//! (`super::lanes`) and by discretising once per `tau_w` row per step, only what
//! depends on `tau_w` ([`model::StepBase::drift_part`]).

use nalgebra::{Matrix4, SVector, Vector3, Vector4};

use super::filter::{Row, Shared};
use super::kinematics::FlightStep;
use super::lanes::{Aid, AnyCells, Layout, StepCoef, failure_error};
use super::model::{
    self, ACC, BIAS, CoupledModel, DT, Discrete, DriftPart, GYR, LAT, MAX_SUBSTEP_S, Mat, N, PE,
    PN, PU, SCALE, State, VE, VN,
};
use crate::estimation::grid_bank::{CellSet, GridBank};
use crate::estimation::kalman::{Innovation, KalmanError};
use crate::estimation::surface::GridConfig;

/// Initial standard deviations of the navigation errors (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct InitialSigmas {
    /// Horizontal velocity error, m/s.
    pub velocity: f64,
    /// Tilt error (east and north), rad.
    pub tilt: f64,
    /// Azimuth error, rad.
    pub azimuth: f64,
    /// Latitude error, rad.
    pub latitude: f64,
    /// Aid latency error, s.
    pub latency: f64,
    /// Gyro turn-on bias per axis, rad/s.
    pub gyro_bias: f64,
}

/// Configuration of a coupled bank (SI).
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledConfig {
    /// The error model.
    pub model: CoupledModel,
    /// The grid, the nominal model and the identification settings.
    pub grid: GridConfig,
    /// Initial uncertainty.
    pub initial: InitialSigmas,
}

/// The outcome of one aid sample, per channel (E, N): the selected cell's innovation
/// before the update, and whether the channel passed the gate and updated.
pub type ChannelSteps = [(Innovation, bool); 2];

/// The mixture estimate in SI: state and covariance of the 13-state model.
#[derive(Debug, Clone, PartialEq)]
pub struct Mixture {
    /// State, SI.
    pub x: State,
    /// Covariance, SI.
    pub p: Mat,
}

/// The coupled bank: one column (both channels are in each cell's state).
pub type CoupledBank = GridBank<CoupledCells>;

/// The cells of the coupled bank: one 13-state filter of both channels per grid cell.
#[derive(Debug, Clone)]
pub struct CoupledCells {
    cfg: CoupledConfig,
    /// Grid cells row-major over (tau, sigma), then the nominal cell, in SIMD lanes.
    lanes: AnyCells,
    /// Number of cells.
    n: usize,
    /// The step's coefficients (kept to reuse the allocation).
    coef: StepCoef,
    /// Cumulative log-likelihood.
    lc: Vec<f64>,
    /// Forgetting log-likelihood.
    lf: Vec<f64>,
    q_fixed: SVector<f64, N>,
    /// The tau of each discretisation row: the grid's, then the nominal's.
    row_tau: Vec<f64>,
}

impl CoupledCells {
    /// The cells at the initial state in `layout`.
    ///
    /// # Panics
    /// If the layout is not available on this machine.
    fn new(cfg: CoupledConfig, layout: Layout) -> Self {
        let cell = |sigma: f64, row: usize| {
            let s = sigma * SCALE[GYR];
            (State::zeros(), initial_covariance(&cfg, sigma), s * s, row)
        };
        let mut cells = Vec::new();
        for (i, _) in cfg.grid.taus.iter().enumerate() {
            for &s in &cfg.grid.sigmas {
                cells.push(cell(s, i));
            }
        }
        cells.push(cell(cfg.grid.nominal.sigma, cfg.grid.taus.len()));
        let n = cells.len();
        let row_tau: Vec<f64> = cfg
            .grid
            .taus
            .iter()
            .copied()
            .chain(std::iter::once(cfg.grid.nominal.tau))
            .collect();
        let zero = Discrete {
            phi: Mat::zeros(),
            qd_fixed: Mat::zeros(),
            qd_drift: Mat::zeros(),
        };
        Self {
            q_fixed: model::q_fixed(&cfg.model),
            coef: StepCoef {
                shared: Shared::of(&zero.phi, &zero.qd_fixed),
                rows: vec![DriftPart::of(&zero); row_tau.len()],
                drive: [0.0; 2],
            },
            cfg,
            lanes: AnyCells::new(layout, &cells),
            n,
            lc: vec![0.0; n],
            lf: vec![0.0; n],
            row_tau,
        }
    }

    /// [`GridBank::step`] of the coupled cells, `best_f` the selected cell.
    fn step(
        &mut self,
        best_f: &mut usize,
        fs: &FlightStep,
        z: [f64; 2],
        r: [f64; 2],
        gate: f64,
    ) -> Result<ChannelSteps, KalmanError> {
        if let Some(&bad) = z
            .iter()
            .find(|v| !v.is_finite() || v.abs() > crate::estimation::bank::MAX_OBSERVATION)
        {
            return Err(KalmanError::BadObservation { z: bad });
        }
        if let Some(&bad) = r.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
            return Err(KalmanError::BadVariance { r: bad });
        }
        let moved = self.discretize(fs);
        let aid = Aid {
            rows: model::observation_rows(fs.acceleration).map(|(i, hi, hj)| Row {
                i,
                hi,
                j: DT,
                hj,
            }),
            z,
            r,
            gate,
        };
        let coef = moved.then_some(&self.coef);
        let out = self.lanes.step(coef, &aid, *best_f);
        let lambda = (-fs.dt / self.cfg.grid.forgetting_time).exp();
        let mut best = (0, f64::NEG_INFINITY);
        for k in 0..self.n {
            let l = self.lanes.ll(k);
            self.lc[k] += l;
            let f = lambda * self.lf[k] + l;
            self.lf[k] = f;
            if f > best.1 {
                best = (k, f);
            }
        }
        *best_f = best.0;
        match out.failure {
            Some(f) => Err(failure_error(f)),
            None => Ok([
                (out.selected[0], out.pass[0]),
                (out.selected[1], out.pass[1]),
            ]),
        }
    }

    /// The step's discretisation into `self.coef`: the shared part and each tau row's
    /// drift part; false for a step of zero length (nothing moves). A step longer than
    /// [`MAX_SUBSTEP_S`] (an aid gap) is the composition of `2^n` equal pieces of at
    /// most that, the flight state held: `Phi(2h) = Phi(h)^2`,
    /// `Qd(2h) = Phi(h) Qd(h) Phi(h)^T + Qd(h)` (dense, per row: gaps are rare).
    fn discretize(&mut self, fs: &FlightStep) -> bool {
        if fs.dt <= 0.0 {
            return false;
        }
        let (mut h, mut n) = (fs.dt, 0);
        while h > MAX_SUBSTEP_S && n < 40 {
            h *= 0.5;
            n += 1;
        }
        let (a, drive) = model::linearised_a(&self.cfg.model, fs);
        self.coef.drive = drive;
        let base = model::step_base(&a, &self.q_fixed, h);
        if n == 0 {
            // The shared part is the base's: for_tau changes only the drift columns.
            self.coef.shared = Shared::of(base.phi(), base.qd_fixed());
            for (out, &tau) in self.coef.rows.iter_mut().zip(&self.row_tau) {
                *out = base.drift_part(tau);
            }
            return true;
        }
        for (r, &tau) in self.row_tau.iter().enumerate() {
            let mut d = base.for_tau(tau);
            for _ in 0..n {
                let square = |q: &Mat| {
                    let q2 = d.phi * q * d.phi.transpose() + q;
                    (q2 + q2.transpose()) * 0.5
                };
                d = Discrete {
                    qd_fixed: square(&d.qd_fixed),
                    qd_drift: square(&d.qd_drift),
                    phi: d.phi * d.phi,
                };
            }
            // The squares keep the shared part the same for every row (the drift
            // columns meet only zeros of qd_fixed and of Phi's sensor rows).
            if r == 0 {
                self.coef.shared = Shared::of(&d.phi, &d.qd_fixed);
            }
            self.coef.rows[r] = DriftPart::of(&d);
        }
        true
    }
}

impl CellSet for CoupledCells {
    type Mixture = Mixture;

    fn grid(&self) -> &GridConfig {
        &self.cfg.grid
    }

    fn columns(&self) -> usize {
        1
    }

    fn lc(&self, _c: usize) -> &[f64] {
        &self.lc
    }

    fn lf(&self, _c: usize) -> &[f64] {
        &self.lf
    }

    fn likelihoods_mut(&mut self, _c: usize) -> [&mut [f64]; 2] {
        [&mut self.lc, &mut self.lf]
    }

    fn mixture(&self, _c: usize, w: &[(usize, f64)]) -> Mixture {
        let mut dense = vec![0.0; self.n];
        for &(k, wk) in w {
            dense[k] = wk;
        }
        let (x, p) = self.lanes.mixture(&dense);
        Mixture {
            x: State::from_fn(|i, _| x[i] / SCALE[i]),
            p: Mat::from_fn(|i, j| p[(i, j)] / (SCALE[i] * SCALE[j])),
        }
    }
}

impl GridBank<CoupledCells> {
    /// A bank at the initial state, its cells in the fastest layout of this machine.
    pub fn new(cfg: CoupledConfig) -> Self {
        Self::with_layout(cfg, Layout::detect())
    }

    /// A bank at the initial state in `layout`.
    ///
    /// # Panics
    /// If the layout is not available on this machine.
    pub(super) fn with_layout(cfg: CoupledConfig, layout: Layout) -> Self {
        GridBank::from_cells(CoupledCells::new(cfg, layout))
    }

    /// The configuration.
    pub fn config(&self) -> &CoupledConfig {
        &self.cells.cfg
    }

    /// The error model.
    pub fn model(&self) -> &CoupledModel {
        &self.cells.cfg.model
    }

    /// The selected cell (largest forgetting likelihood): its state and covariance
    /// (internal units), its `tau_w` (s) and its squared drift SD ((deg/h)^2).
    pub fn selected_cell(&self) -> (State, Mat, f64, f64) {
        let k = self.best_f[0];
        let g = &self.cells.cfg.grid;
        let ns = g.sigmas.len();
        let (tau, sigma) = if k == self.nominal_index() {
            (g.nominal.tau, g.nominal.sigma)
        } else {
            (g.taus[k / ns], g.sigmas[k % ns])
        };
        let (x, p) = self.cells.lanes.cell(k);
        let s = sigma * SCALE[GYR];
        (x, p, tau, s * s)
    }

    /// One aid sample: every cell predicted over the flight step, each channel gated on
    /// the selected cell (largest forgetting likelihood) and updated with `z` (m/s,
    /// E and N) of noise variance `r` ((m/s)^2).
    ///
    /// # Errors
    /// [`KalmanError::BadObservation`], [`KalmanError::BadVariance`] for bad `z` or
    /// `r` (nothing changed); [`KalmanError::NotPositiveDefinite`] if a cell lost
    /// definiteness (that cell skips the update).
    pub fn step(
        &mut self,
        fs: &FlightStep,
        z: [f64; 2],
        r: [f64; 2],
        gate: f64,
    ) -> Result<ChannelSteps, KalmanError> {
        let out = self.cells.step(&mut self.best_f[0], fs, z, r, gate);
        if out.is_ok() {
            self.forget_priors((-fs.dt / self.cells.cfg.grid.forgetting_time).exp());
        }
        out
    }

    /// The selected cell's attitude error `phi` (ENU, rad): the point at which the
    /// next step linearises the large-angle terms
    /// ([`model::add_large_angle_terms`]).
    pub fn attitude_error(&self) -> Vector3<f64> {
        Vector3::from_fn(|k, _| self.cells.lanes.x(self.best_f[0], PE + k) / SCALE[PE + k])
    }

    /// The selected cell's velocity error `dV_E, dV_N` (ENU, m/s, up 0) and latitude
    /// error (rad): where the next step evaluates `A`
    /// ([`super::kinematics::FlightStep::linearisation_point`]).
    pub fn velocity_latitude_error(&self) -> (Vector3<f64>, f64) {
        let x = |i: usize| self.cells.lanes.x(self.best_f[0], i) / SCALE[i];
        (Vector3::new(x(VE), x(VN), 0.0), x(LAT))
    }

    /// Cell `k`'s state and covariance (internal units) and its likelihoods `L_c`,
    /// `L_f` (tests).
    #[cfg(test)]
    pub(super) fn cell(&self, k: usize) -> (State, Mat, f64, f64) {
        let (x, p) = self.cells.lanes.cell(k);
        (x, p, self.cells.lc[k], self.cells.lf[k])
    }
}

/// `P0` of a cell with drift SD `sigma` (rad/s), internal units: the navigation errors
/// from [`InitialSigmas`], the sensor errors from their stationary distribution.
pub(super) fn initial_covariance(cfg: &CoupledConfig, sigma: f64) -> Mat {
    let i = &cfg.initial;
    let mut sd = [0.0; N];
    sd[VE] = i.velocity;
    sd[VN] = i.velocity;
    sd[PE] = i.tilt;
    sd[PN] = i.tilt;
    sd[PU] = i.azimuth;
    sd[LAT] = i.latitude;
    for k in 0..3 {
        sd[ACC + k] = cfg.model.accel_sigma;
        sd[BIAS + k] = i.gyro_bias;
        sd[GYR + k] = sigma;
    }
    sd[DT] = i.latency;
    Mat::from_diagonal(&SVector::<f64, N>::from_fn(|k, _| {
        (sd[k] * SCALE[k]).powi(2)
    }))
}

/// The paper's one-channel state `[dV, delta, da, dw]` of channel `c` (0 east, 1 north)
/// seen in the coupled state, as a linear map of it (SI), for a body-to-ENU attitude
/// `att`: east `[dV_E, phi_N, (C nabla)_E, -(C (b + eps))_N]`, north
/// `[dV_N, -phi_E, (C nabla)_N, (C (b + eps))_E]`: `dw` is the whole gyro error, turn-on
/// bias and drift. With the Earth rate and the transport rate off, `f = [0, 0, g]` and
/// `C = I`, each channel of the coupled model is the paper's eqs. 4-10 in these
/// coordinates (a test checks it).
pub fn channel_map(c: usize, att: &nalgebra::Matrix3<f64>) -> nalgebra::SMatrix<f64, 4, N> {
    let mut t = nalgebra::SMatrix::<f64, 4, N>::zeros();
    let (v, tilt, tilt_sign, acc_row, gyro_row, gyro_sign) = match c {
        0 => (VE, PN, 1.0, 0, 1, -1.0),
        _ => (VN, PE, -1.0, 1, 0, 1.0),
    };
    t[(0, v)] = 1.0;
    t[(1, tilt)] = tilt_sign;
    for j in 0..3 {
        t[(2, ACC + j)] = att[(acc_row, j)];
        t[(3, BIAS + j)] = gyro_sign * att[(gyro_row, j)];
        t[(3, GYR + j)] = gyro_sign * att[(gyro_row, j)];
    }
    t
}

/// Channel `c`'s paper state and its covariance from the mixture (SI).
pub fn channel_view(
    m: &Mixture,
    c: usize,
    att: &nalgebra::Matrix3<f64>,
) -> (Vector4<f64>, Matrix4<f64>) {
    let t = channel_map(c, att);
    let p = t * m.p * t.transpose();
    (t * m.x, (p + p.transpose()) * 0.5)
}
