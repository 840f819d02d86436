//! The coupled bank as it was before the cells went into lane blocks (commit 2427deb):
//! one [`CoupledCell`] per grid cell, a `Discrete` per tau row and step, the mixture
//! from a 13x13 per cell. Kept verbatim (tests only) as the reference the blocked bank
//! must reproduce ([`super::tests`]).

use nalgebra::SVector;

use super::bank::{ChannelSteps, CoupledConfig, Mixture, initial_covariance};
use super::filter::{Row, Scalar};
use super::kinematics::FlightStep;
use super::model::{self, ACC, DT, Discrete, GYR, MAX_SUBSTEP_S, Mat, N, SCALE, State, VE, VN};
use crate::estimation::kalman::{Innovation, KalmanError};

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

    /// The known drive of `dV_E`, `dV_N` over the step (internal units).
    pub fn drive(&mut self, d: [f64; 2]) {
        if d != [0.0; 2] {
            self.x[VE] += d[0];
            self.x[VN] += d[1];
        }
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
    /// [`KalmanError::NotPositiveDefinite`] when `S <= 0`; the cell is unchanged then.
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

/// The old bank: a [`CoupledCell`] per cell.
#[derive(Debug, Clone)]
pub struct ReferenceBank {
    cfg: CoupledConfig,
    /// Grid cells row-major over (tau, sigma), then the nominal cell.
    pub cells: Vec<CoupledCell>,
    row: Vec<u16>,
    /// Cumulative log-likelihood.
    pub lc: Vec<f64>,
    /// Forgetting log-likelihood.
    pub lf: Vec<f64>,
    /// The selected cell.
    pub best_f: usize,
    q_fixed: SVector<f64, N>,
    row_tau: Vec<f64>,
}

impl ReferenceBank {
    /// A bank at the initial state.
    pub fn new(cfg: CoupledConfig) -> Self {
        let p0 = |sigma: f64| initial_covariance(&cfg, sigma);
        let mut cells = Vec::new();
        let mut row = Vec::new();
        for (i, _) in cfg.grid.taus.iter().enumerate() {
            for &s in &cfg.grid.sigmas {
                cells.push(CoupledCell::new(State::zeros(), p0(s), s * SCALE[GYR]));
                row.push(i as u16);
            }
        }
        cells.push(CoupledCell::new(
            State::zeros(),
            p0(cfg.grid.nominal.sigma),
            cfg.grid.nominal.sigma * SCALE[GYR],
        ));
        row.push(cfg.grid.taus.len() as u16);
        let n = cells.len();
        let row_tau = cfg
            .grid
            .taus
            .iter()
            .copied()
            .chain(std::iter::once(cfg.grid.nominal.tau))
            .collect();
        Self {
            q_fixed: model::q_fixed(&cfg.model),
            cfg,
            cells,
            row,
            lc: vec![0.0; n],
            lf: vec![0.0; n],
            best_f: n - 1,
            row_tau,
        }
    }

    /// One aid sample (the old `CoupledBank::step`).
    ///
    /// # Errors
    /// As `CoupledBank::step`.
    pub fn step(
        &mut self,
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
        let (discs, drive) = self.discretize(fs);
        let rows =
            model::observation_rows(fs.acceleration).map(|(i, hi, hj)| Row { i, hi, j: DT, hj });
        let mut sel = self.cells[self.best_f].clone();
        if let Some(d) = &discs[self.row[self.best_f] as usize] {
            sel.predict(d);
            sel.drive(drive);
        }
        let selected: [Innovation; 2] = std::array::from_fn(|c| {
            let s = sel.innovation(&rows[c], z[c], r[c]);
            Innovation { nu: s.nu, s: s.s }
        });
        let pass: [bool; 2] = std::array::from_fn(|c| selected[c].normalised().abs() <= gate);
        let lambda = (-fs.dt / self.cfg.grid.forgetting_time).exp();
        let mut failure = None;
        let mut best = (0, f64::NEG_INFINITY);
        for (k, cell) in self.cells.iter_mut().enumerate() {
            if let Some(d) = &discs[self.row[k] as usize] {
                cell.predict(d);
                cell.drive(drive);
            }
            let mut l = 0.0;
            for c in 0..2 {
                if !pass[c] {
                    continue;
                }
                match cell.update(&rows[c], z[c], r[c]) {
                    Ok(s) => l += s.log_likelihood(),
                    Err(e) => failure = Some(e),
                }
            }
            self.lc[k] += l;
            let f = lambda * self.lf[k] + l;
            self.lf[k] = f;
            if f > best.1 {
                best = (k, f);
            }
        }
        self.best_f = best.0;
        match failure {
            Some(e) => Err(e),
            None => Ok([(selected[0], pass[0]), (selected[1], pass[1])]),
        }
    }

    /// Each tau row's step, and the large-angle drive of the step (internal units).
    fn discretize(&self, fs: &FlightStep) -> (Vec<Option<Discrete>>, [f64; 2]) {
        if fs.dt <= 0.0 {
            return (vec![None; self.row_tau.len()], [0.0; 2]);
        }
        let (mut h, mut n) = (fs.dt, 0);
        while h > MAX_SUBSTEP_S && n < 40 {
            h *= 0.5;
            n += 1;
        }
        let (a, drive) = model::linearised_a(&self.cfg.model, fs);
        let base = model::step_base(&a, &self.q_fixed, h);
        let discs = self
            .row_tau
            .iter()
            .map(|&tau| {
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
                Some(d)
            })
            .collect();
        (discs, drive)
    }

    /// Mixture weights (the old `weights`).
    pub fn weights(&self) -> Vec<(usize, f64)> {
        let max = self.lf[self.best_f];
        let floor = self.cfg.grid.weight_floor.ln();
        let mut w: Vec<(usize, f64)> = self
            .lf
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let d = l - max;
                (d >= floor).then(|| (i, d.exp()))
            })
            .collect();
        let sum: f64 = w.iter().map(|p| p.1).sum();
        w.iter_mut().for_each(|p| p.1 /= sum);
        w
    }

    /// The mixture (the old `mixture`).
    pub fn mixture(&self) -> Mixture {
        let w = self.weights();
        let x: State = w.iter().map(|&(i, wi)| self.cells[i].x * wi).sum();
        let mut p = Mat::zeros();
        for &(i, wi) in &w {
            let dx = self.cells[i].x - x;
            p += (self.cells[i].p + dx * dx.transpose()) * wi;
        }
        let p = (p + p.transpose()) * 0.5;
        Mixture {
            x: State::from_fn(|i, _| x[i] / SCALE[i]),
            p: Mat::from_fn(|i, j| p[(i, j)] / (SCALE[i] * SCALE[j])),
        }
    }

    /// Subtracts the maxima from `L_c` and `L_f`.
    pub fn renormalise(&mut self) {
        for l in [&mut self.lc, &mut self.lf] {
            let max = l.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if max.is_finite() {
                l.iter_mut().for_each(|v| *v -= max);
            }
        }
    }
}
