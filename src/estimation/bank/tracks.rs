//! The bank's covariance tracks (M2, M3 and the covariance part of M4 of every cell)
//! as arrays over the cells, stepped a block of [`W`] cells at a time with vector
//! instructions.
//!
//! This is [`crate::estimation::kalman::Track`] for a whole bank: the same recursion,
//! the same freezing rule, the same operations per cell in the same order (a cell's
//! upper triangle of `P` is all it keeps; `P` is exactly symmetric in `Track` too), so
//! the results are bit-identical to one `Track` per cell
//! (`bank::tests::soa_equals_reference`). What differs is which cells are visited: a
//! block of cells whose gains are all frozen for the step costs a few comparisons.

use nalgebra::Matrix4;

use super::cells::{GainBlock, Simd, StepBlock, W, padded};
use crate::estimation::kalman::{KalmanError, StepKey};
use crate::estimation::model::Discrete;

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

/// Fills in each cell's process noise in `blocks`: the upper triangle of
/// `Qd = qd_accel + qd_gyro_unit sigma^2` from its row's discretisation
/// (`rows[row[i]]`) and its drift sigma squared (`ss[i]`), as [`Discrete::qd`]
/// computes it.
pub(super) fn fill_noise(blocks: &mut [StepBlock], rows: &[Discrete], row: &[u16], ss: &[f64]) {
    for (i, (&r, &s2)) in row.iter().zip(ss).enumerate() {
        let d = &rows[r as usize];
        for (u, &(a, b)) in UPPER.iter().enumerate() {
            blocks[i / W].q[u][i % W] = d.qd_accel[(a, b)] + d.qd_gyro_unit[(a, b)] * s2;
        }
    }
}

/// The covariances of a block of cells, upper triangles ([`UPPER`]).
#[derive(Debug, Clone, Copy, Default)]
struct TrackBlock {
    /// Current P (posterior; while frozen, the steady-state posterior).
    p: [[f64; W]; 10],
    /// Steady-state prior, valid while frozen.
    p_prior: [[f64; W]; 10],
}

/// The covariance side of every cell.
#[derive(Debug, Clone)]
pub(super) struct Tracks {
    n: usize,
    blocks: Vec<TrackBlock>,
    /// The step each gain is frozen for.
    frozen: Vec<Option<StepKey>>,
    last_key: Vec<Option<StepKey>>,
    last_update_key: Vec<Option<StepKey>>,
    calm_steps: Vec<u32>,
    freeze_tolerance: f64,
}

/// One block's results.
#[derive(Debug, Clone, Copy, Default)]
struct Block {
    /// The prior P of every lane.
    prior: [[f64; W]; 10],
    /// What each lane's P becomes: the posterior where the update is taken, the
    /// prior where it is active but the update fails, else unchanged.
    p: [[f64; W]; 10],
    /// Each lane's gain and S after the step (unchanged where no update is taken).
    k: [[f64; W]; 4],
    s: [f64; W],
    /// The update is taken (active, S finite and positive, r valid).
    ok: [bool; W],
    /// The gain changed by less than the tolerance against the gain in force.
    calm: [bool; W],
}

impl Tracks {
    /// Tracks at covariances `p0` (internal units); `freeze_tolerance` as in
    /// [`crate::estimation::kalman::Track::new`].
    pub(super) fn new(p0: &[Matrix4<f64>], freeze_tolerance: f64) -> Self {
        let n = p0.len();
        let mut blocks = vec![TrackBlock::default(); padded(n) / W];
        for (i, p) in p0.iter().enumerate() {
            let b = &mut blocks[i / W];
            for (u, &(r, c)) in UPPER.iter().enumerate() {
                b.p[u][i % W] = p[(r, c)];
                b.p_prior[u][i % W] = p[(r, c)];
            }
        }
        Self {
            n,
            blocks,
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

    /// Cell `i`'s covariance (internal units) between steps, upper triangle in the
    /// order of [`UPPER`].
    #[inline]
    pub(super) fn p_upper(&self, i: usize) -> [f64; 10] {
        let b = &self.blocks[i / W];
        std::array::from_fn(|u| b.p[u][i % W])
    }

    /// The innovation variance (m/s)^2 that the step would give cell `i` if its gain
    /// is not frozen for the step, without changing anything (`RefTrack::peek_s` in
    /// the reference copy).
    pub(super) fn peek_s(&self, i: usize, step: &[StepBlock], r: f64) -> f64 {
        let (b, l) = (i / W, i % W);
        let (st, p) = (&step[b], &self.blocks[b].p);
        let e = |a: usize, c: usize| p[upper(a, c)][l];
        let r0 = [st.phi[0][l], st.phi[1][l], st.phi[2][l], st.phi[3][l]];
        let m: [f64; 4] = std::array::from_fn(|j| {
            r0[0] * e(0, j) + r0[1] * e(1, j) + r0[2] * e(2, j) + r0[3] * e(3, j)
        });
        m[0] * r0[0] + m[1] * r0[1] + m[2] * r0[2] + m[3] * r0[3] + st.q[0][l] + r
    }

    /// Lanes of block `b` that hold a cell not frozen for `key`.
    #[inline]
    fn active(&self, b: usize, key: StepKey) -> [bool; W] {
        let base = b * W;
        std::array::from_fn(|l| base + l < self.n && self.frozen[base + l] != Some(key))
    }

    /// M2-M4 of the covariance for the cells not frozen for `key`, their new gains
    /// stored in `gains`; a cell whose innovation variance is not positive stays at
    /// its prior and is listed in `failed`.
    pub(super) fn update(
        &mut self,
        simd: Simd,
        step: &[StepBlock],
        key: StepKey,
        r: f64,
        gains: &mut [GainBlock],
        failed: &mut Vec<(usize, KalmanError)>,
    ) {
        let bad_r = !r.is_finite() || r < 0.0;
        let mut out = Block::default();
        for b in 0..self.blocks.len() {
            let active = self.active(b, key);
            if !active.contains(&true) {
                continue;
            }
            let (tb, st, g) = (&mut self.blocks[b], &step[b], &mut gains[b]);
            let args = (&tb.p, st, r, &g.k, &g.s, &active);
            run_block(simd, args, self.freeze_tolerance, &mut out);
            tb.p = out.p;
            g.k = out.k;
            g.s = out.s;
            let ok = out.ok;
            for l in 0..W {
                let i = b * W + l;
                if !active[l] {
                    continue;
                }
                // Track::predict_full: a frozen gain thaws.
                if self.frozen[i].take().is_some() {
                    self.calm_steps[i] = 0;
                }
                self.last_key[i] = Some(key);
                if !ok[l] {
                    self.calm_steps[i] = 0;
                    failed.push((
                        i,
                        if bad_r {
                            KalmanError::BadVariance { r }
                        } else {
                            KalmanError::NotPositiveDefinite {
                                s: out.prior[0][l] + r,
                            }
                        },
                    ));
                    continue;
                }
                // Track::update_full's convergence test.
                let same_step = self.last_update_key[i] == Some(key);
                self.last_update_key[i] = Some(key);
                if same_step && out.calm[l] {
                    self.calm_steps[i] += 1;
                } else {
                    self.calm_steps[i] = 0;
                }
                if self.freeze_tolerance > 0.0 && self.calm_steps[i] >= FREEZE_AFTER {
                    for u in 0..10 {
                        tb.p_prior[u][l] = out.prior[u][l];
                    }
                    self.frozen[i] = Some(key);
                }
                g.h[l] = 0.5 * (LN_2PI + out.s[l].ln());
            }
        }
    }

    /// A gated (missing) sample: every cell predicted, none updated; a frozen gain
    /// thaws (the covariance now differs from the steady state).
    pub(super) fn skip(
        &mut self,
        simd: Simd,
        step: &[StepBlock],
        key: StepKey,
        gains: &[GainBlock],
    ) {
        let mut out = Block::default();
        for b in 0..self.blocks.len() {
            let (tb, st, g) = (&mut self.blocks[b], &step[b], &gains[b]);
            run_block(
                simd,
                (&tb.p, st, 1.0, &g.k, &g.s, &[false; W]),
                0.0,
                &mut out,
            );
            for l in 0..W.min(self.n.saturating_sub(b * W)) {
                let i = b * W + l;
                let frozen = self.frozen[i] == Some(key);
                for u in 0..10 {
                    // Frozen for this step: the prior is the stored steady state.
                    tb.p[u][l] = if frozen {
                        tb.p_prior[u][l]
                    } else {
                        out.prior[u][l]
                    };
                }
                if !frozen {
                    self.last_key[i] = Some(key);
                }
                self.frozen[i] = None;
                self.calm_steps[i] = 0;
            }
        }
    }
}

fn run_block(simd: Simd, args: BlockIn<'_>, tol: f64, out: &mut Block) {
    match simd {
        Simd::Baseline => block(args, tol, out),
        // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx2 => unsafe { block_avx2(args, tol, out) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Simd::Avx512 => unsafe { block_avx512(args, tol, out) },
    }
}

/// The inputs of one block: P, the step (Phi, Qd), r, the gains in force (K, S),
/// and which lanes are active (not frozen for the step).
type BlockIn<'a> = (
    &'a [[f64; W]; 10],
    &'a StepBlock,
    f64,
    &'a [[f64; W]; 4],
    &'a [f64; W],
    &'a [bool; W],
);

/// `P- = Phi P Phi^T + Qd`, `S = P-[0,0] + r`, `K = P-[:,0] (1/S)`, the Joseph form
/// `P+ = P- - K c^T - c K^T + S K K^T` (`c = P-[:,0]`), and the convergence test
/// against the gain in force, lane by lane: the operations of
/// `kalman::propagate_covariance`, `kalman::joseph_update` and
/// `Track::track_convergence`.
#[inline(always)]
fn block((p, st, r, pk, ps, active): BlockIn<'_>, tol: f64, out: &mut Block) {
    let bad_r = !r.is_finite() || r < 0.0;
    let (f, q) = (&st.phi, &st.q);
    // Straight-line code per lane (no closures: they would not be inlined into the
    // vector loop), the lanes the loop the compiler vectorises.
    for l in 0..W {
        let (p00, p01, p02, p03) = (p[0][l], p[1][l], p[2][l], p[3][l]);
        let (p11, p12, p13) = (p[4][l], p[5][l], p[6][l]);
        let (p22, p23, p33) = (p[7][l], p[8][l], p[9][l]);
        let r0 = [f[0][l], f[1][l], f[2][l], f[3][l]];
        let r1 = [f[4][l], f[5][l], f[6][l], f[7][l]];
        let (f22, f33) = (f[8][l], f[9][l]);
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
        // P- = M Phi^T + Qd.
        let a00 = m00 * r0[0] + m01 * r0[1] + m02 * r0[2] + m03 * r0[3] + q[0][l];
        let a01 = m00 * r1[0] + m01 * r1[1] + m02 * r1[2] + m03 * r1[3] + q[1][l];
        let a02 = m02 * f22 + q[2][l];
        let a03 = m03 * f33 + q[3][l];
        let a11 = m10 * r1[0] + m11 * r1[1] + m12 * r1[2] + m13 * r1[3] + q[4][l];
        let a12 = m12 * f22 + q[5][l];
        let a13 = m13 * f33 + q[6][l];
        let a22 = m22 * f22 + q[7][l];
        let a23 = m23 * f33 + q[8][l];
        let a33 = m33 * f33 + q[9][l];
        let prior = [a00, a01, a02, a03, a11, a12, a13, a22, a23, a33];
        // S, K = c / S with c = P-[:,0], and the Joseph form.
        let s = a00 + r;
        let inv = 1.0 / s;
        let c = [a00, a01, a02, a03];
        let k = [a00 * inv, a01 * inv, a02 * inv, a03 * inv];
        // Taken where active and S is a finite positive number (Track::update_full);
        // an active lane that fails stays at its prior, as after a skipped update.
        let ok = active[l] && !bad_r && s.is_finite() && s > 0.0;
        out.ok[l] = ok;
        for (u, &(a, b)) in UPPER.iter().enumerate() {
            let post = prior[u] - k[a] * c[b] - c[a] * k[b] + s * k[a] * k[b];
            out.p[u][l] = if ok {
                post
            } else if active[l] {
                prior[u]
            } else {
                p[u][l]
            };
            out.prior[u][l] = prior[u];
        }
        // max |K - K_prev| <= tol max |K| and |S - S_prev| <= tol S.
        let dk = [
            (k[0] - pk[0][l]).abs(),
            (k[1] - pk[1][l]).abs(),
            (k[2] - pk[2][l]).abs(),
            (k[3] - pk[3][l]).abs(),
        ];
        let max_dk = dk[0].max(dk[1]).max(dk[2]).max(dk[3]);
        let max_k = k[0].abs().max(k[1].abs()).max(k[2].abs()).max(k[3].abs());
        out.calm[l] = max_dk <= tol * max_k && (s - ps[l]).abs() <= tol * s;
        for j in 0..4 {
            out.k[j][l] = if ok { k[j] } else { pk[j][l] };
        }
        out.s[l] = if ok { s } else { ps[l] };
    }
}

// The same block compiled for wider vectors; no "fma" (it would round differently).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn block_avx2(args: BlockIn<'_>, tol: f64, out: &mut Block) {
    block(args, tol, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn block_avx512(args: BlockIn<'_>, tol: f64, out: &mut Block) {
    block(args, tol, out);
}
