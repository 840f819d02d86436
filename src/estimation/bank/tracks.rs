//! The bank's covariance tracks (M2, M3 and the covariance part of M4 of every cell)
//! as arrays over the cells, stepped a block of [`W`] cells at a time with vector
//! instructions.
//!
//! This is [`crate::estimation::kalman::Track`] for a whole bank: the same recursion,
//! the same freezing rule, the same operations per cell in the same order (a cell's
//! upper triangle of `P` is all it keeps; `P` is exactly symmetric in `Track` too), so
//! the results are bit-identical to one `Track` per cell
//! (`bank::tests::soa_equals_reference`). The only thing that differs is which cells
//! are visited: a row of cells whose gains are all frozen for the step costs nothing.

use nalgebra::Matrix4;

use super::cells::{Cells, RowPhi, Simd};
use crate::estimation::kalman::{Gain, KalmanError, StepKey};
use crate::estimation::model::Discrete;

/// Cells per block: one AVX-512 vector of f64 (two AVX2 vectors, four SSE2 ones).
pub(super) const W: usize = 8;

/// ln(2 pi), as in [`crate::estimation::kalman`].
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Consecutive calm steps before a gain freezes, as in [`crate::estimation::kalman`].
const FREEZE_AFTER: u32 = 20;

/// The upper triangle of a symmetric 4x4 matrix, row by row.
pub(super) const UPPER: [(usize, usize); 10] = [
    (0, 0),
    (0, 1),
    (0, 2),
    (0, 3),
    (1, 1),
    (1, 2),
    (1, 3),
    (2, 2),
    (2, 3),
    (3, 3),
];

/// Index in [`UPPER`] of element `(a, b)` (either order).
const fn upper(a: usize, b: usize) -> usize {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    match a {
        0 => b,
        1 => 3 + b,
        2 => 5 + b,
        _ => 9,
    }
}

/// One discretisation row's process noise, upper triangles: `Qd = qa + qg sigma^2`.
#[derive(Debug, Clone, Copy)]
pub(super) struct RowQ {
    qa: [f64; 10],
    qg: [f64; 10],
}

impl RowQ {
    pub(super) fn new(d: &Discrete) -> Self {
        Self {
            qa: UPPER.map(|(a, b)| d.qd_accel[(a, b)]),
            qg: UPPER.map(|(a, b)| d.qd_gyro_unit[(a, b)]),
        }
    }
}

/// The covariance side of every cell.
#[derive(Debug, Clone)]
pub(super) struct Tracks {
    /// Current P (posterior; while frozen, the steady-state posterior), upper
    /// triangle ([`UPPER`]) per cell: the mixture reads a cell's ten values together.
    p: Vec<[f64; 10]>,
    /// Steady-state prior, valid while frozen.
    p_prior: Vec<[f64; 10]>,
    /// `sigma_scaled^2` of each cell (deg/h)^2: selects its Qd.
    ss: Vec<f64>,
    /// The step each gain is frozen for.
    frozen: Vec<Option<StepKey>>,
    last_key: Vec<Option<StepKey>>,
    last_update_key: Vec<Option<StepKey>>,
    calm_steps: Vec<u32>,
    freeze_tolerance: f64,
}

/// One block's results: prior and posterior P, gain and innovation variance.
#[derive(Debug, Clone)]
pub(super) struct Block {
    prior: [[f64; W]; 10],
    post: [[f64; W]; 10],
    k: [[f64; W]; 4],
    s: [f64; W],
}

/// Working memory of the block loops (one per step, reused across rows).
#[derive(Debug, Clone)]
pub(super) struct Scratch {
    p: [[f64; W]; 10],
    ss: [f64; W],
    out: Block,
}

impl Default for Scratch {
    fn default() -> Self {
        Self {
            p: [[0.0; W]; 10],
            ss: [0.0; W],
            out: Block {
                prior: [[0.0; W]; 10],
                post: [[0.0; W]; 10],
                k: [[0.0; W]; 4],
                s: [0.0; W],
            },
        }
    }
}

impl Tracks {
    /// Tracks at covariances `p0` (internal units) for drift sigmas `sigma_scaled`
    /// (deg/h); `freeze_tolerance` as in [`crate::estimation::kalman::Track::new`].
    pub(super) fn new(p0: &[Matrix4<f64>], sigma_scaled: &[f64], freeze_tolerance: f64) -> Self {
        let n = p0.len();
        let p: Vec<[f64; 10]> = p0.iter().map(|p| UPPER.map(|(a, b)| p[(a, b)])).collect();
        Self {
            p_prior: p.clone(),
            p,
            ss: sigma_scaled.iter().map(|s| s * s).collect(),
            frozen: vec![None; n],
            last_key: vec![None; n],
            last_update_key: vec![None; n],
            calm_steps: vec![0; n],
            freeze_tolerance,
        }
    }

    /// Whether cell `i`'s gain is frozen for `key` (its predict and update would
    /// leave it as it is).
    #[inline]
    pub(super) fn frozen_for(&self, i: usize, key: StepKey) -> bool {
        self.frozen[i] == Some(key)
    }

    /// Covariance of cell `i` (internal units), between steps: its upper triangle,
    /// in the order of [`UPPER`].
    #[inline]
    pub(super) fn p_upper(&self, i: usize) -> &[f64; 10] {
        &self.p[i]
    }

    /// The innovation variance (m/s)^2 that the step would give cell `i` if its gain
    /// is not frozen for the step, without changing anything (`Track::peek_s`).
    pub(super) fn peek_s(&self, i: usize, phi: &RowPhi, q: &RowQ, r: f64) -> f64 {
        let p = |a: usize, b: usize| self.p[i][upper(a, b)];
        let ss = self.ss[i];
        let m: [f64; 4] = std::array::from_fn(|j| {
            phi.r0[0] * p(0, j) + phi.r0[1] * p(1, j) + phi.r0[2] * p(2, j) + phi.r0[3] * p(3, j)
        });
        m[0] * phi.r0[0]
            + m[1] * phi.r0[1]
            + m[2] * phi.r0[2]
            + m[3] * phi.r0[3]
            + (q.qa[0] + q.qg[0] * ss)
            + r
    }

    /// Loads cells `start..start + len` of `src` into a block, the spare lanes
    /// copies of the first cell (finite values keep the spare lanes cheap).
    fn load(src: &[[f64; 10]], start: usize, len: usize, out: &mut [[f64; W]; 10]) {
        for l in 0..W {
            let cell = &src[start + if l < len { l } else { 0 }];
            for (o, v) in out.iter_mut().zip(cell) {
                o[l] = *v;
            }
        }
    }

    /// M2-M4 of the covariance for the cells of one row that are not frozen for
    /// `key`, their new gains stored in `cells`; a cell whose innovation variance is
    /// not positive stays at its prior and is listed in `failed`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn update_row(
        &mut self,
        simd: Simd,
        cells_range: std::ops::Range<usize>,
        phi: &RowPhi,
        q: &RowQ,
        key: StepKey,
        r: f64,
        cells: &mut Cells,
        failed: &mut Vec<(usize, KalmanError)>,
        scratch: &mut Scratch,
    ) {
        if cells_range.clone().all(|i| self.frozen_for(i, key)) {
            return;
        }
        let Scratch { p, ss, out } = scratch;
        let end = cells_range.end;
        for start in cells_range.step_by(W) {
            let len = W.min(end - start);
            if (start..start + len).all(|i| self.frozen_for(i, key)) {
                continue;
            }
            Self::load(&self.p, start, len, p);
            ss[..len].copy_from_slice(&self.ss[start..start + len]);
            let first = ss[0];
            ss[len..].iter_mut().for_each(|v| *v = first);
            run_block(simd, p, ss, phi, q, r, out);
            for l in 0..len {
                let i = start + l;
                if !self.frozen_for(i, key) {
                    self.commit(i, l, out, key, r, cells, failed);
                }
            }
        }
    }

    /// Cell `i` takes lane `l` of a block: `Track::predict_full` then
    /// `Track::update_full` and its convergence test, in their order.
    #[allow(clippy::too_many_arguments)]
    fn commit(
        &mut self,
        i: usize,
        l: usize,
        out: &Block,
        key: StepKey,
        r: f64,
        cells: &mut Cells,
        failed: &mut Vec<(usize, KalmanError)>,
    ) {
        if self.frozen[i].take().is_some() {
            // Thaw: carry on from the steady-state posterior.
            self.calm_steps[i] = 0;
        }
        self.last_key[i] = Some(key);
        let s = out.s[l];
        if !r.is_finite() || r < 0.0 || !s.is_finite() || s <= 0.0 {
            // Left at its prior, as after a skipped update.
            self.p[i] = std::array::from_fn(|e| out.prior[e][l]);
            self.calm_steps[i] = 0;
            failed.push((
                i,
                if !r.is_finite() || r < 0.0 {
                    KalmanError::BadVariance { r }
                } else {
                    KalmanError::NotPositiveDefinite { s }
                },
            ));
            return;
        }
        self.p[i] = std::array::from_fn(|e| out.post[e][l]);
        let gain = Gain {
            k: nalgebra::Vector4::new(out.k[0][l], out.k[1][l], out.k[2][l], out.k[3][l]),
            s,
            half_ln_2pi_s: 0.5 * (LN_2PI + s.ln()),
        };
        let previous = cells.gain(i);
        let tol = self.freeze_tolerance;
        let calm_k = (gain.k - previous.k).abs().max() <= tol * gain.k.abs().max();
        let calm_s = (gain.s - previous.s).abs() <= tol * gain.s;
        let same_step = self.last_update_key[i] == Some(key);
        self.last_update_key[i] = Some(key);
        if same_step && calm_k && calm_s {
            self.calm_steps[i] += 1;
        } else {
            self.calm_steps[i] = 0;
        }
        if tol > 0.0 && self.calm_steps[i] >= FREEZE_AFTER {
            self.p_prior[i] = std::array::from_fn(|e| out.prior[e][l]);
            self.frozen[i] = Some(key);
        }
        cells.set_gain(i, &gain);
    }

    /// A gated (missing) sample for the cells of one row: predicted, no update; a
    /// frozen gain thaws (the covariance now differs from the steady state).
    pub(super) fn skip_row(
        &mut self,
        simd: Simd,
        cells_range: std::ops::Range<usize>,
        phi: &RowPhi,
        q: &RowQ,
        key: StepKey,
        scratch: &mut Scratch,
    ) {
        let Scratch { p, ss, out } = scratch;
        let end = cells_range.end;
        for start in cells_range.step_by(W) {
            let len = W.min(end - start);
            Self::load(&self.p, start, len, p);
            ss[..len].copy_from_slice(&self.ss[start..start + len]);
            let first = ss[0];
            ss[len..].iter_mut().for_each(|v| *v = first);
            run_block(simd, p, ss, phi, q, 1.0, out);
            for l in 0..len {
                let i = start + l;
                self.p[i] = if self.frozen_for(i, key) {
                    // Frozen for this step: the prior is the stored steady state.
                    self.p_prior[i]
                } else {
                    self.last_key[i] = Some(key);
                    std::array::from_fn(|e| out.prior[e][l])
                };
                self.frozen[i] = None;
                self.calm_steps[i] = 0;
            }
        }
    }
}

fn run_block(
    simd: Simd,
    p: &[[f64; W]; 10],
    ss: &[f64; W],
    phi: &RowPhi,
    q: &RowQ,
    r: f64,
    out: &mut Block,
) {
    match simd {
        Simd::Baseline => block(p, ss, phi, q, r, out),
        // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { block_avx2(p, ss, phi, q, r, out) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { block_avx512(p, ss, phi, q, r, out) },
    }
}

/// `P- = Phi P Phi^T + Qd`, `S = P-[0,0] + r`, `K = P-[:,0] (1/S)`, and the Joseph
/// form `P+ = P- - K c^T - c K^T + S K K^T` (`c = P-[:,0]`), lane by lane; the
/// operations of `kalman::propagate_covariance` and `kalman::joseph_update`.
#[inline(always)]
fn block(p: &[[f64; W]; 10], ss: &[f64; W], phi: &RowPhi, q: &RowQ, r: f64, out: &mut Block) {
    let (r0, r1, f22, f33) = (phi.r0, phi.r1, phi.f22, phi.f33);
    let (qa, qg) = (&q.qa, &q.qg);
    // Straight-line code per lane (no closures: they would not be inlined into the
    // vector loop), the lanes the loop the compiler vectorises.
    for l in 0..W {
        let (p00, p01, p02, p03) = (p[0][l], p[1][l], p[2][l], p[3][l]);
        let (p11, p12, p13) = (p[4][l], p[5][l], p[6][l]);
        let (p22, p23, p33) = (p[7][l], p[8][l], p[9][l]);
        let s2 = ss[l];
        // M = Phi P (column j of P is its row j): rows DV, DELTA in full; of the
        // diagonal rows DA, DW only the entries the upper triangle below reads.
        let m00 = r0[0] * p00 + r0[1] * p01 + r0[2] * p02 + r0[3] * p03;
        let m01 = r0[0] * p01 + r0[1] * p11 + r0[2] * p12 + r0[3] * p13;
        let m02 = r0[0] * p02 + r0[1] * p12 + r0[2] * p22 + r0[3] * p23;
        let m03 = r0[0] * p03 + r0[1] * p13 + r0[2] * p23 + r0[3] * p33;
        let m10 = r1[0] * p00 + r1[1] * p01 + r1[2] * p02 + r1[3] * p03;
        let m11 = r1[0] * p01 + r1[1] * p11 + r1[2] * p12 + r1[3] * p13;
        let m12 = r1[0] * p02 + r1[1] * p12 + r1[2] * p22 + r1[3] * p23;
        let m13 = r1[0] * p03 + r1[1] * p13 + r1[2] * p23 + r1[3] * p33;
        let m22 = f22 * p22;
        let m23 = f22 * p23;
        let m33 = f33 * p33;
        // P- = M Phi^T + Qd, Qd = qa + qg sigma^2.
        let a00 = m00 * r0[0] + m01 * r0[1] + m02 * r0[2] + m03 * r0[3] + (qa[0] + qg[0] * s2);
        let a01 = m00 * r1[0] + m01 * r1[1] + m02 * r1[2] + m03 * r1[3] + (qa[1] + qg[1] * s2);
        let a02 = m02 * f22 + (qa[2] + qg[2] * s2);
        let a03 = m03 * f33 + (qa[3] + qg[3] * s2);
        let a11 = m10 * r1[0] + m11 * r1[1] + m12 * r1[2] + m13 * r1[3] + (qa[4] + qg[4] * s2);
        let a12 = m12 * f22 + (qa[5] + qg[5] * s2);
        let a13 = m13 * f33 + (qa[6] + qg[6] * s2);
        let a22 = m22 * f22 + (qa[7] + qg[7] * s2);
        let a23 = m23 * f33 + (qa[8] + qg[8] * s2);
        let a33 = m33 * f33 + (qa[9] + qg[9] * s2);
        let prior = [a00, a01, a02, a03, a11, a12, a13, a22, a23, a33];
        // S, K = c / S with c = P-[:,0], and the Joseph form.
        let s = a00 + r;
        let inv = 1.0 / s;
        let c = [a00, a01, a02, a03];
        let k = [a00 * inv, a01 * inv, a02 * inv, a03 * inv];
        for (u, &(a, b)) in UPPER.iter().enumerate() {
            out.post[u][l] = prior[u] - k[a] * c[b] - c[a] * k[b] + s * k[a] * k[b];
            out.prior[u][l] = prior[u];
        }
        for (o, v) in out.k.iter_mut().zip(k) {
            o[l] = v;
        }
        out.s[l] = s;
    }
}

// The same block compiled for wider vectors; no "fma" (it would round differently).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn block_avx2(p: &[[f64; W]; 10], ss: &[f64; W], phi: &RowPhi, q: &RowQ, r: f64, out: &mut Block) {
    block(p, ss, phi, q, r, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn block_avx512(
    p: &[[f64; W]; 10],
    ss: &[f64; W],
    phi: &RowPhi,
    q: &RowQ,
    r: f64,
    out: &mut Block,
) {
    block(p, ss, phi, q, r, out);
}
