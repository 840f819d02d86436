//! The bank as it was before the cells were laid out as arrays (structure of arrays,
//! vectorised loops): the reference that `soa_equals_reference` compares the bank with,
//! bit for bit. A verbatim copy of `Bank` and `kalman::Track` at commit 2cd1c73, with
//! M6 and the health statistics (`identify` on the likelihood surface, `glr_windowed`,
//! `edge_test`) as the bank had them at c8ba5d9; do not "improve" it.

#![allow(dead_code, clippy::all, clippy::pedantic)]

use nalgebra::{Matrix4, Vector4};

use super::{BankConfig, BankStep, CACHE_SLOTS, Identification, MAX_COLUMNS, MAX_OBSERVATION};
use crate::estimation::kalman::{
    Gain, Innovation, KalmanError, StepKey, initial_covariance, propagate_state,
};
use crate::estimation::model::{DV, DW, Discrete, Scaling};
use crate::estimation::surface::{EdgeTest, Grid};

const LN_2PI: f64 = 1.837_877_066_409_345_5;
const FREEZE_AFTER: u32 = 20;

/// Where a track is in its predict/update cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// `p` is posterior (or initial).
    Posterior,
    /// `p` is prior; an update or a skip must follow.
    Prior,
}

/// The covariance side of a Kalman filter: M2 (covariance), M3 (gain) and the
/// covariance part of M4. It does not depend on the data, which is why it is kept
/// apart from the state: channels observed at the same stamps with the same noise
/// share one track, and a converged track freezes its gain.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RefTrack {
    /// Current P (prior or posterior per `phase`); while frozen, the steady-state
    /// posterior.
    p: Matrix4<f64>,
    /// Steady-state prior, valid while frozen.
    p_prior: Matrix4<f64>,
    /// The gain in force: frozen, or of the last update.
    gain: Gain,
    /// The step the gain is frozen for.
    frozen: Option<StepKey>,
    phase: Phase,
    /// Observation variance of the step in progress, (m/s)^2.
    r: f64,
    /// Drift sigma of this track in deg/h (selects Qd from a [`Discrete`]).
    sigma_scaled: f64,
    last_key: Option<StepKey>,
    last_update_key: Option<StepKey>,
    calm_steps: u32,
    freeze_tolerance: f64,
}

impl RefTrack {
    /// A track at covariance `p0` (internal units) for drift sigma `sigma_scaled`
    /// (deg/h). `freeze_tolerance` is the relative change of gain and innovation
    /// variance under which the gain freezes (0 never freezes).
    pub(super) fn new(p0: Matrix4<f64>, sigma_scaled: f64, freeze_tolerance: f64) -> Self {
        Self {
            p: p0,
            p_prior: p0,
            gain: Gain {
                k: Vector4::zeros(),
                s: 0.0,
                half_ln_2pi_s: 0.0,
            },
            frozen: None,
            phase: Phase::Posterior,
            r: 0.0,
            sigma_scaled,
            last_key: None,
            last_update_key: None,
            calm_steps: 0,
            freeze_tolerance,
        }
    }

    /// Covariance of the current estimate (internal units).
    #[inline]
    pub(super) fn p(&self) -> &Matrix4<f64> {
        match (self.frozen, self.phase) {
            (Some(_), Phase::Prior) => &self.p_prior,
            _ => &self.p,
        }
    }

    /// Whether the gain is frozen at its steady state.
    #[inline]
    pub(super) fn is_frozen(&self) -> bool {
        self.frozen.is_some()
    }

    /// Innovation variance of the predicted state, (m/s)^2.
    #[inline]
    pub(super) fn s(&self) -> f64 {
        match self.frozen {
            Some(_) => self.gain.s,
            None => self.p[(DV, DV)] + self.r,
        }
    }

    /// The innovation variance S ((m/s)^2) that predict with these
    /// arguments would give, without changing anything (call it between steps).
    #[inline]
    pub(super) fn peek_s(&self, d: &Discrete, key: StepKey, r: f64) -> f64 {
        if self.frozen == Some(key) {
            return self.gain.s;
        }
        propagate_covariance(&d.phi, &self.p, &d.qd(self.sigma_scaled))[(DV, DV)] + r
    }

    /// M2: `P- = Phi P+ Phi^T + Qd` over step `d`; `key` names the step and the
    /// observation variance `r` ((m/s)^2) the update will use.
    #[inline]
    pub(super) fn predict(&mut self, d: &Discrete, key: StepKey, r: f64) {
        self.r = r;
        self.phase = Phase::Prior;
        if self.frozen != Some(key) {
            self.predict_full(d, key);
        }
    }

    #[inline(never)]
    fn predict_full(&mut self, d: &Discrete, key: StepKey) {
        if self.frozen.take().is_some() {
            // Thaw: carry on from the steady-state posterior.
            self.calm_steps = 0;
        }
        self.p = propagate_covariance(&d.phi, &self.p, &d.qd(self.sigma_scaled));
        self.last_key = Some(key);
    }

    /// M3 and the covariance part of M4: the gain of this step, and `P+`.
    ///
    /// # Errors
    /// [`KalmanError::BadVariance`] for a non-finite or negative observation variance,
    /// [`KalmanError::NotPositiveDefinite`] when `S <= 0`; the track is then left at
    /// its prior, exactly as after [`Track::skip_update`].
    #[inline]
    pub(super) fn update(&mut self) -> Result<Gain, KalmanError> {
        if self.frozen.is_some() {
            self.phase = Phase::Posterior;
            return Ok(self.gain);
        }
        self.update_full()
    }

    #[inline(never)]
    fn update_full(&mut self) -> Result<Gain, KalmanError> {
        let r = self.r;
        if !r.is_finite() || r < 0.0 {
            self.skip_update();
            return Err(KalmanError::BadVariance { r });
        }
        let s = self.p[(DV, DV)] + r;
        if !s.is_finite() || s <= 0.0 {
            self.skip_update();
            return Err(KalmanError::NotPositiveDefinite { s });
        }
        let k = self.p.column(DV).into_owned() * (1.0 / s);
        let p_prior = self.p;
        self.p = joseph_update(&p_prior, &k, s);
        self.phase = Phase::Posterior;
        let previous = self.gain;
        self.gain = Gain {
            k,
            s,
            half_ln_2pi_s: 0.5 * (LN_2PI + s.ln()),
        };
        self.track_convergence(&previous, p_prior);
        Ok(self.gain)
    }

    /// The observation is missing (gated out, invalid): the prior becomes the
    /// posterior. A frozen track thaws, because its covariance now differs from the
    /// steady state.
    pub(super) fn skip_update(&mut self) {
        if self.phase != Phase::Prior {
            return;
        }
        if self.frozen.take().is_some() {
            self.p = self.p_prior;
        }
        self.calm_steps = 0;
        self.phase = Phase::Posterior;
    }

    fn track_convergence(&mut self, previous: &Gain, p_prior: Matrix4<f64>) {
        let Some(key) = self.last_key else { return };
        let g = &self.gain;
        let tol = self.freeze_tolerance;
        let calm_k = (g.k - previous.k).abs().max() <= tol * g.k.abs().max();
        let calm_s = (g.s - previous.s).abs() <= tol * g.s;
        let same_step = self.last_update_key == Some(key);
        self.last_update_key = Some(key);
        if same_step && calm_k && calm_s {
            self.calm_steps += 1;
        } else {
            self.calm_steps = 0;
        }
        if self.freeze_tolerance > 0.0 && self.calm_steps >= FREEZE_AFTER {
            self.p_prior = p_prior;
            self.frozen = Some(key);
        }
    }
}

#[derive(Debug, Clone)]
struct RefCacheSlot {
    dt_ns: i64,
    /// One per tau row, then the nominal tau.
    rows: Vec<Discrete>,
    /// Forgetting factor exp(-dt / T_f).
    lambda: f64,
}

/// The identification bank of one channel, or of several channels that share it.
///
/// The covariance recursion of a cell does not depend on the data, only on the steps
/// and the observation noise. Channels observed at the same stamps with the same noise
/// (east and north from one aid) therefore share each cell's covariance track and keep
/// their own states and likelihoods: a bank with `columns` states per cell. When the
/// channels stop agreeing (different noise, a sample gated on one channel only), the
/// owner splits the bank into one bank per column and carries on; results are the
/// same either way, to the last bit.
#[derive(Debug, Clone)]
pub(super) struct RefBank {
    cfg: BankConfig,
    columns: usize,
    /// Covariance tracks: grid cells row-major over (tau, sigma), then the nominal cell.
    tracks: Vec<RefTrack>,
    /// State of each cell, per column (internal units).
    x: Vec<[Vector4<f64>; MAX_COLUMNS]>,
    /// Discretisation row of each cell.
    row: Vec<u16>,
    /// Cumulative log-likelihood L_c per cell, per column.
    lc: Vec<[f64; MAX_COLUMNS]>,
    /// Forgetting log-likelihood L_f per cell, per column.
    lf: Vec<[f64; MAX_COLUMNS]>,
    /// Per column, the cell with the largest L_f.
    best_f: [usize; MAX_COLUMNS],
    cache: Vec<RefCacheSlot>,
    steps: u64,
}

impl RefBank {
    /// A one-channel bank at the initial state.
    pub(super) fn new(cfg: BankConfig) -> Self {
        Self::with_columns(cfg, 1)
    }

    /// A bank for `columns` channels (1 or [`MAX_COLUMNS`]; clamped) sharing
    /// covariance tracks.
    pub(super) fn with_columns(cfg: BankConfig, columns: usize) -> Self {
        let columns = columns.clamp(1, MAX_COLUMNS);
        let n = cfg.grid.taus.len() * cfg.grid.sigmas.len() + 1;
        let mut tracks = Vec::with_capacity(n);
        let mut row = Vec::with_capacity(n);
        let p0 = |sigma: f64| {
            initial_covariance(
                &cfg.model,
                cfg.initial_velocity_sigma,
                cfg.initial_tilt_sigma,
                sigma,
            )
        };
        let cells = cfg
            .grid
            .taus
            .iter()
            .enumerate()
            .flat_map(|(i, _)| cfg.grid.sigmas.iter().map(move |&s| (i, s)))
            .chain(std::iter::once((
                cfg.grid.taus.len(),
                cfg.grid.nominal.sigma,
            )));
        for (i, sigma) in cells {
            tracks.push(RefTrack::new(
                p0(sigma),
                sigma * Scaling::D[DW],
                cfg.gain_freeze_tolerance,
            ));
            row.push(i as u16);
        }
        Self {
            cfg,
            columns,
            tracks,
            x: vec![[Vector4::zeros(); MAX_COLUMNS]; n],
            row,
            lc: vec![[0.0; MAX_COLUMNS]; n],
            lf: vec![[0.0; MAX_COLUMNS]; n],
            best_f: [n - 1; MAX_COLUMNS],
            cache: Vec::with_capacity(CACHE_SLOTS),
            steps: 0,
        }
    }

    /// One single-column bank per column, each exactly the bank that column would
    /// have had on its own.
    pub(super) fn split(&self) -> Vec<RefBank> {
        (0..self.columns)
            .map(|c| RefBank {
                cfg: self.cfg.clone(),
                columns: 1,
                tracks: self.tracks.clone(),
                x: self.x.iter().map(|x| [x[c], Vector4::zeros()]).collect(),
                row: self.row.clone(),
                lc: self.lc.iter().map(|l| [l[c], 0.0]).collect(),
                lf: self.lf.iter().map(|l| [l[c], 0.0]).collect(),
                best_f: [self.best_f[c], 0],
                cache: self.cache.clone(),
                steps: self.steps,
            })
            .collect()
    }

    /// The configuration.
    pub(super) fn config(&self) -> &BankConfig {
        &self.cfg
    }

    /// Channels carried.
    pub(super) fn columns(&self) -> usize {
        self.columns
    }

    /// Number of cells, the nominal one included.
    pub(super) fn len(&self) -> usize {
        self.tracks.len()
    }

    /// Always false: a bank has at least its nominal cell.
    pub(super) fn is_empty(&self) -> bool {
        false
    }

    /// Index of the nominal cell.
    pub(super) fn nominal_index(&self) -> usize {
        self.tracks.len() - 1
    }

    /// Number of aid samples processed.
    pub(super) fn steps(&self) -> u64 {
        self.steps
    }

    fn slot(&mut self, dt_ns: i64) -> usize {
        if let Some(i) = self.cache.iter().position(|s| s.dt_ns == dt_ns) {
            return i;
        }
        let dt = crate::estimation::units::ns_to_s(dt_ns);
        let model = self.cfg.model;
        let rows = self
            .cfg
            .grid
            .taus
            .iter()
            .chain(std::iter::once(&self.cfg.grid.nominal.tau))
            .map(|&tau| model.discretize(tau, dt))
            .collect();
        let slot = RefCacheSlot {
            dt_ns,
            rows,
            lambda: (-dt / self.cfg.grid.forgetting_time).exp(),
        };
        if self.cache.len() < CACHE_SLOTS {
            self.cache.push(slot);
            self.cache.len() - 1
        } else {
            // Replace the slot used longest ago: slots are kept most-recent-first.
            self.cache.pop();
            self.cache.insert(0, slot);
            0
        }
    }

    /// One aid sample: predict every cell over `dt_ns`, gate each column on its
    /// selected cell, update every cell with `z[c]` (m/s) and the common noise
    /// variance `r` ((m/s)^2), accumulate the likelihoods.
    ///
    /// # Errors
    /// [`KalmanError::TooFewObservations`], [`KalmanError::BadObservation`] (non-finite
    /// or absurd `z`), [`KalmanError::BadVariance`], [`KalmanError::NegativeStep`];
    /// nothing is changed then.
    /// [`KalmanError::NotPositiveDefinite`] if a cell's innovation variance is not
    /// positive (not reachable with `r > 0`: `S >= r`).
    pub(super) fn step(
        &mut self,
        dt_ns: i64,
        z: &[f64],
        r: f64,
        gate: f64,
    ) -> Result<BankStep, KalmanError> {
        let cols = self.columns;
        if z.len() < cols {
            return Err(KalmanError::TooFewObservations {
                got: z.len(),
                want: cols,
            });
        }
        if let Some(&bad) = z[..cols]
            .iter()
            .find(|v| !v.is_finite() || v.abs() > MAX_OBSERVATION)
        {
            return Err(KalmanError::BadObservation { z: bad });
        }
        if !r.is_finite() || r <= 0.0 {
            return Err(KalmanError::BadVariance { r });
        }
        if dt_ns < 0 {
            return Err(KalmanError::NegativeStep { dt_ns });
        }
        let slot_i = self.slot(dt_ns);
        let key = StepKey {
            dt_ns,
            r_bits: r.to_bits(),
        };
        let slot = &self.cache[slot_i];
        // Gate: each column on its selected cell, before anything changes.
        let mut selected = [Innovation { nu: 0.0, s: 1.0 }; MAX_COLUMNS];
        let mut pass = [true; MAX_COLUMNS];
        for c in 0..cols {
            let i = self.best_f[c];
            let d = &slot.rows[self.row[i] as usize];
            let x = propagate_state(&d.phi, &self.x[i][c]);
            selected[c] = Innovation {
                nu: z[c] - x[DV],
                s: self.tracks[i].peek_s(d, key, r),
            };
            pass[c] = selected[c].normalised().abs() <= gate;
        }
        if pass[..cols].iter().any(|&p| p != pass[0]) {
            return Ok(BankStep::NeedsSplit);
        }
        let lambda = slot.lambda;
        if !pass[0] {
            for (i, track) in self.tracks.iter_mut().enumerate() {
                let d = &slot.rows[self.row[i] as usize];
                track.predict(d, key, r);
                track.skip_update();
                for x in &mut self.x[i][..cols] {
                    *x = propagate_state(&d.phi, x);
                }
                // Forgetting is in time: it goes on without evidence (the same factor
                // for every cell keeps the selected cell), so a gated sample amounts
                // to a missing one.
                for f in &mut self.lf[i][..cols] {
                    *f *= lambda;
                }
            }
            return Ok(BankStep::Gated { selected });
        }
        let mut best = [(0usize, f64::NEG_INFINITY); MAX_COLUMNS];
        let mut failure = None;
        for (i, track) in self.tracks.iter_mut().enumerate() {
            let d = &slot.rows[self.row[i] as usize];
            track.predict(d, key, r);
            let gain = match track.update() {
                Ok(g) => g,
                Err(e) => {
                    failure = Some(e);
                    for x in &mut self.x[i][..cols] {
                        *x = propagate_state(&d.phi, x);
                    }
                    continue;
                }
            };
            let (xs, lc, lf) = (&mut self.x[i], &mut self.lc[i], &mut self.lf[i]);
            for c in 0..cols {
                let x = propagate_state(&d.phi, &xs[c]);
                let nu = z[c] - x[DV];
                xs[c] = x + gain.k * nu;
                let l = gain.log_likelihood(nu);
                lc[c] += l;
                let f = lambda * lf[c] + l;
                lf[c] = f;
                if f > best[c].1 {
                    best[c] = (i, f);
                }
            }
        }
        for (b, &(i, _)) in self.best_f.iter_mut().zip(&best[..cols]) {
            *b = i;
        }
        self.steps += 1;
        match failure {
            Some(e) => Err(e),
            None => Ok(BankStep::Updated { selected }),
        }
    }

    /// Mixture weights of column `c`: `w_c ~ exp(L_f,c - max L_f)`, small ones
    /// dropped. Returns `(index, weight)` pairs summing to 1.
    pub(super) fn weights(&self, c: usize) -> Vec<(usize, f64)> {
        let max = self.lf[self.best_f[c]][c];
        let floor = self.cfg.grid.weight_floor.ln();
        let mut w: Vec<(usize, f64)> = self
            .lf
            .iter()
            .enumerate()
            .filter_map(|(i, l)| {
                let d = l[c] - max;
                (d >= floor).then(|| (i, d.exp()))
            })
            .collect();
        let sum: f64 = w.iter().map(|p| p.1).sum();
        w.iter_mut().for_each(|p| p.1 /= sum);
        w
    }

    /// Mixture state and covariance of column `c`, SI:
    /// `x = sum w x_c`, `P = sum w (P_c + (x_c - x)(x_c - x)^T)`.
    pub(super) fn mixture(&self, c: usize) -> (Vector4<f64>, Matrix4<f64>) {
        let w = self.weights(c);
        let x: Vector4<f64> = w.iter().map(|&(i, wi)| self.x[i][c] * wi).sum();
        // Upper triangle only, mirrored: exactly symmetric and half the work.
        let mut p = Matrix4::zeros();
        for &(i, wi) in &w {
            let dx = self.x[i][c] - x;
            let pc = self.tracks[i].p();
            for a in 0..4 {
                for b in a..4 {
                    p[(a, b)] += wi * (pc[(a, b)] + dx[a] * dx[b]);
                }
            }
        }
        for a in 0..4 {
            for b in 0..a {
                p[(a, b)] = p[(b, a)];
            }
        }
        (Scaling::state_to_si(&x), Scaling::cov_to_si(&p))
    }

    /// The GLR statistic of the nominal model for column `c`:
    /// `2 (max L_c - L_nominal)`.
    pub(super) fn glr(&self, c: usize) -> f64 {
        let max = self
            .lc
            .iter()
            .map(|l| l[c])
            .fold(f64::NEG_INFINITY, f64::max);
        2.0 * (max - self.lc[self.nominal_index()][c])
    }

    /// Subtracts the maxima from `L_c` and `L_f`, which leaves every difference (and so
    /// every output) unchanged and keeps the sums in range over long flights.
    pub(super) fn renormalise(&mut self) {
        for l in [&mut self.lc, &mut self.lf] {
            for c in 0..self.columns {
                let max = l.iter().map(|v| v[c]).fold(f64::NEG_INFINITY, f64::max);
                if max.is_finite() {
                    l.iter_mut().for_each(|v| v[c] -= max);
                }
            }
        }
    }

    /// The windowed GLR statistic of column `c`: the same on the forgetting
    /// log-likelihoods, `2 (max L_f - L_f,nominal)`; it forgets with the mixture's
    /// time constant, so it follows a drift model that changes in flight.
    pub(super) fn glr_windowed(&self, c: usize) -> f64 {
        2.0 * (self.lf[self.best_f[c]][c] - self.lf[self.nominal_index()][c])
    }

    /// The box's grid ([`crate::estimation::surface`]).
    fn grid(&self) -> Grid<'_> {
        Grid {
            taus: &self.cfg.grid.taus,
            sigmas: &self.cfg.grid.sigmas,
            nominal: self.cfg.grid.nominal,
            interval_chi2: self.cfg.grid.interval_chi2,
        }
    }

    /// M6: the identified model of column `c` and its interval, from the cumulative
    /// log-likelihoods.
    pub(super) fn identify(&self, c: usize) -> Identification {
        let ns = self.cfg.grid.sigmas.len();
        self.grid().identify(|i, j| self.lc[i * ns + j][c])
    }

    /// The edge test of column `c` on the windowed (forgetting) log-likelihoods, `id`
    /// its current identification.
    pub(super) fn edge_test(&self, c: usize, id: &Identification) -> EdgeTest {
        let ns = self.cfg.grid.sigmas.len();
        self.grid().edge_test(|i, j| self.lf[i * ns + j][c], id)
    }
}

/// M2: `P- = Phi P+ Phi^T + Qd`, computed on the upper triangle and mirrored, so the
/// result is exactly symmetric; the diagonal rows DA, DW of Phi are exploited.
#[inline]
fn propagate_covariance(phi: &Matrix4<f64>, p: &Matrix4<f64>, q: &Matrix4<f64>) -> Matrix4<f64> {
    // M = Phi P.
    let mut m = [[0.0; 4]; 4];
    for (j, col) in p.column_iter().enumerate() {
        for i in 0..2 {
            m[i][j] = phi[(i, 0)] * col[0]
                + phi[(i, 1)] * col[1]
                + phi[(i, 2)] * col[2]
                + phi[(i, 3)] * col[3];
        }
        m[2][j] = phi[(2, 2)] * col[2];
        m[3][j] = phi[(3, 3)] * col[3];
    }
    // P- = M Phi^T + Q.
    let mut out = Matrix4::zeros();
    for i in 0..4 {
        for j in i..4 {
            let v = match j {
                0 | 1 => {
                    m[i][0] * phi[(j, 0)]
                        + m[i][1] * phi[(j, 1)]
                        + m[i][2] * phi[(j, 2)]
                        + m[i][3] * phi[(j, 3)]
                }
                _ => m[i][j] * phi[(j, j)],
            } + q[(i, j)];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}

/// M4: the Joseph form `(I - K H) P (I - K H)^T + K r K^T` expanded for `H = e_0`:
/// `P+ = P - K p^T - p K^T + S K K^T` with `p = P e_0`. Each term keeps its sign
/// structure in floating point (unlike the short form `P - p p^T / S`), and computing
/// the upper triangle and mirroring makes it exactly symmetric.
#[inline]
fn joseph_update(p: &Matrix4<f64>, k: &Vector4<f64>, s: f64) -> Matrix4<f64> {
    let col = p.column(DV);
    let mut out = Matrix4::zeros();
    for i in 0..4 {
        for j in i..4 {
            let v = p[(i, j)] - k[i] * col[j] - col[i] * k[j] + s * k[i] * k[j];
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    }
    out
}
