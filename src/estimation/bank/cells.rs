//! The bank's cells laid out for the CPU: one array per quantity over the cells
//! (structure of arrays, padded to a whole number of blocks of [`W`] cells), so that
//! the per-sample work of the cells — the state step with the gain in force and the
//! two likelihoods — runs block by block as vector instructions (8 lanes of f64 with
//! AVX-512, 4 with AVX2, 2 with the SSE2 of any x86-64, chosen at run time).
//!
//! Every loop does, per cell, exactly the operations of the scalar code it replaces,
//! in the same order, with no fused multiply-add: lanes of a vector instruction round
//! like scalar ones, so the results are the same to the last bit
//! (`bank::tests::soa_equals_reference` checks it against a copy of the old code).
//! Padding cells hold zeros (and S = 1) and are never read.

use nalgebra::{Matrix4, Vector4};

use super::MAX_COLUMNS;

/// Cells per block: one AVX-512 vector of f64 (two AVX2 vectors, four SSE2 ones).
pub(super) const W: usize = 8;

/// `n` rounded up to a whole number of blocks.
pub(super) const fn padded(n: usize) -> usize {
    n.div_ceil(W) * W
}

/// Which vector instructions the loops are compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Simd {
    /// SSE2, every x86-64 (and whatever the target has elsewhere).
    Baseline,
    /// AVX2: 4 lanes.
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F: 8 lanes.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Simd {
    pub(super) fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Simd::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                return Simd::Avx2;
            }
        }
        Simd::Baseline
    }

    /// Every variant this CPU runs (for the tests).
    #[cfg(test)]
    pub(super) fn available() -> Vec<Self> {
        let mut v = vec![Simd::Baseline];
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                v.push(Simd::Avx2);
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                v.push(Simd::Avx512);
            }
        }
        v
    }
}

/// What a step of one length gives each cell, a block of [`W`] cells together: the
/// entries of `Phi` that are not structurally zero (`phi[0..4]` row DV, `phi[4..8]`
/// row DELTA, `phi[8]` = `Phi[DA,DA]`, `phi[9]` = `Phi[DW,DW]`), and the upper
/// triangle of the process noise `Qd` (filled in by the tracks).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct StepBlock {
    pub(super) phi: [[f64; W]; 10],
    pub(super) q: [[f64; W]; 10],
}

/// Each cell's `Phi` from its row's (`phis[row[i]]`), padding cells zero.
pub(super) fn step_blocks(phis: &[Matrix4<f64>], row: &[u16]) -> Vec<StepBlock> {
    let at = |e: usize, phi: &Matrix4<f64>| match e {
        0..4 => phi[(0, e)],
        4..8 => phi[(1, e - 4)],
        8 => phi[(2, 2)],
        _ => phi[(3, 3)],
    };
    let mut blocks = vec![StepBlock::default(); padded(row.len()) / W];
    for (i, &r) in row.iter().enumerate() {
        let b = &mut blocks[i / W];
        for (e, v) in b.phi.iter_mut().enumerate() {
            v[i % W] = at(e, &phis[r as usize]);
        }
    }
    blocks
}

/// The gains in force of a block of cells (frozen, or of the last update).
#[derive(Debug, Clone, Copy)]
pub(super) struct GainBlock {
    /// Gain K, one array per component.
    pub(super) k: [[f64; W]; 4],
    /// Innovation variance S, (m/s)^2.
    pub(super) s: [f64; W],
    /// `1/2 ln(2 pi S)`.
    pub(super) h: [f64; W],
}

/// The states of a block of cells, one column (internal units).
#[derive(Debug, Clone, Copy, Default)]
struct StateBlock {
    x: [[f64; W]; 4],
}

/// Per-cell data: the gains in force, the state of each column and its two
/// log-likelihoods (these as plain arrays over the cells: the bank scans them).
#[derive(Debug, Clone)]
pub(super) struct Cells {
    n: usize,
    gains: Vec<GainBlock>,
    x: [Vec<StateBlock>; MAX_COLUMNS],
    /// Cumulative log-likelihood L_c per column.
    lc: [Vec<f64>; MAX_COLUMNS],
    /// Forgetting log-likelihood L_f per column.
    lf: [Vec<f64>; MAX_COLUMNS],
}

impl Cells {
    /// `n` cells at state zero with zero likelihoods, for `columns` columns (the other
    /// columns' arrays stay empty).
    pub(super) fn new(n: usize, columns: usize) -> Self {
        let np = padded(n);
        let on = |c: usize| c < columns;
        Self {
            n,
            gains: vec![
                GainBlock {
                    k: [[0.0; W]; 4],
                    s: [1.0; W],
                    h: [0.0; W],
                };
                np / W
            ],
            x: std::array::from_fn(|c| {
                if on(c) {
                    vec![StateBlock::default(); np / W]
                } else {
                    Vec::new()
                }
            }),
            lc: std::array::from_fn(|c| if on(c) { vec![0.0; np] } else { Vec::new() }),
            lf: std::array::from_fn(|c| if on(c) { vec![0.0; np] } else { Vec::new() }),
        }
    }

    /// Column `c` alone, as column 0 of a one-column set.
    pub(super) fn column(&self, c: usize) -> Self {
        Self {
            n: self.n,
            gains: self.gains.clone(),
            x: std::array::from_fn(|i| {
                if i == 0 {
                    self.x[c].clone()
                } else {
                    Vec::new()
                }
            }),
            lc: std::array::from_fn(|i| {
                if i == 0 {
                    self.lc[c].clone()
                } else {
                    Vec::new()
                }
            }),
            lf: std::array::from_fn(|i| {
                if i == 0 {
                    self.lf[c].clone()
                } else {
                    Vec::new()
                }
            }),
        }
    }

    /// `L_c` of column `c`, one per cell.
    #[inline]
    pub(super) fn lc(&self, c: usize) -> &[f64] {
        &self.lc[c][..self.n]
    }

    /// `L_f` of column `c`, one per cell.
    #[inline]
    pub(super) fn lf(&self, c: usize) -> &[f64] {
        &self.lf[c][..self.n]
    }

    /// `L_c` and `L_f` of column `c`, to change.
    pub(super) fn likelihoods_mut(&mut self, c: usize) -> [&mut [f64]; 2] {
        let n = self.n;
        [&mut self.lc[c][..n], &mut self.lf[c][..n]]
    }

    /// The gain blocks, to read.
    #[inline]
    pub(super) fn gains(&self) -> &[GainBlock] {
        &self.gains
    }

    /// The gain blocks, to change.
    #[inline]
    pub(super) fn gains_mut(&mut self) -> &mut [GainBlock] {
        &mut self.gains
    }

    /// Innovation variance of cell `i`'s gain in force, (m/s)^2.
    #[inline]
    pub(super) fn s(&self, i: usize) -> f64 {
        self.gains[i / W].s[i % W]
    }

    /// State of cell `i`, column `c`.
    #[inline]
    pub(super) fn x(&self, c: usize, i: usize) -> Vector4<f64> {
        let x = &self.x[c][i / W].x;
        let l = i % W;
        Vector4::new(x[0][l], x[1][l], x[2][l], x[3][l])
    }

    /// Sets the state of cell `i`, column `c`.
    #[inline]
    pub(super) fn set_x(&mut self, c: usize, i: usize, v: &Vector4<f64>) {
        let x = &mut self.x[c][i / W].x;
        for (x, v) in x.iter_mut().zip(v.iter()) {
            x[i % W] = *v;
        }
    }

    /// What the per-column loops take: the shared gains and column `c`'s states and
    /// likelihoods, with the step's blocks.
    fn column_args<'a>(&'a mut self, c: usize, step: &'a [StepBlock]) -> ColumnArgs<'a> {
        let Cells {
            gains, x, lc, lf, ..
        } = self;
        (
            &gains[..],
            &mut x[c][..],
            &mut lc[c][..],
            &mut lf[c][..],
            step,
        )
    }

    /// M1 and the state part of M4 of every cell, column `c`: `x- = Phi x`,
    /// `nu = z - x-[DV]`, `x = x- + K nu`, `l = -(1/2 ln 2 pi S + nu^2 / 2S)`,
    /// `L_c += l`, `L_f = lambda L_f + l`.
    pub(super) fn update(&mut self, simd: Simd, c: usize, step: &[StepBlock], z: f64, lambda: f64) {
        let args = self.column_args(c, step);
        match simd {
            Simd::Baseline => update_all(args, z, lambda),
            // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { update_all_avx2(args, z, lambda) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { update_all_avx512(args, z, lambda) },
        }
    }

    /// M1 alone, for a gated (missing) sample: `x = Phi x`, `L_f = lambda L_f`.
    pub(super) fn predict(&mut self, simd: Simd, c: usize, step: &[StepBlock], lambda: f64) {
        let args = self.column_args(c, step);
        match simd {
            Simd::Baseline => predict_all(args, lambda),
            // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { predict_all_avx2(args, lambda) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { predict_all_avx512(args, lambda) },
        }
    }

    /// The first cell with the largest `L_f` of column `c` among those not in `skip`
    /// (0 if none compares larger than -inf), as a sequential `>` scan finds it.
    pub(super) fn best_f(&self, c: usize, skip: &[usize]) -> usize {
        let lf = self.lf(c);
        if !skip.is_empty() {
            let mut best = (0, f64::NEG_INFINITY);
            for (i, &f) in lf.iter().enumerate() {
                if f > best.1 && !skip.contains(&i) {
                    best = (i, f);
                }
            }
            return best.0;
        }
        // W running maxima and where each was first met (`if f > m` is one vector
        // compare per block), then the earliest of the lanes holding the maximum: the
        // same cell as one sequential scan, NaNs skipped alike because `>` is false
        // for them.
        let mut m = [f64::NEG_INFINITY; W];
        let mut at = [usize::MAX; W];
        let mut chunks = lf.chunks_exact(W);
        for (b, q) in (&mut chunks).enumerate() {
            for l in 0..W {
                if q[l] > m[l] {
                    m[l] = q[l];
                    at[l] = b * W + l;
                }
            }
        }
        let base = lf.len() - chunks.remainder().len();
        let mut best = (usize::MAX, f64::NEG_INFINITY);
        for l in 0..W {
            if m[l] > best.1 || (m[l] == best.1 && at[l] < best.0) {
                best = (at[l], m[l]);
            }
        }
        for (j, &f) in chunks.remainder().iter().enumerate() {
            if f > best.1 {
                best = (base + j, f);
            }
        }
        if best.0 == usize::MAX { 0 } else { best.0 }
    }
}

/// The arrays one column's loop reads and writes.
type ColumnArgs<'a> = (
    &'a [GainBlock],
    &'a mut [StateBlock],
    &'a mut [f64],
    &'a mut [f64],
    &'a [StepBlock],
);

/// One block of one column: new states and likelihoods, computed into locals (which
/// nothing else can alias, so the lane loop vectorises).
#[inline(always)]
fn update_block(
    g: &GainBlock,
    a: &[[f64; W]; 4],
    f: &[[f64; W]; 10],
    lc: &[f64; W],
    lf: &[f64; W],
    z: f64,
    lambda: f64,
) -> ([[f64; W]; 4], [f64; W], [f64; W]) {
    let mut x = [[0.0; W]; 4];
    let (mut cv, mut fv) = ([0.0; W], [0.0; W]);
    for l in 0..W {
        let p0 = f[0][l] * a[0][l] + f[1][l] * a[1][l] + f[2][l] * a[2][l] + f[3][l] * a[3][l];
        let p1 = f[4][l] * a[0][l] + f[5][l] * a[1][l] + f[6][l] * a[2][l] + f[7][l] * a[3][l];
        let nu = z - p0;
        x[0][l] = p0 + g.k[0][l] * nu;
        x[1][l] = p1 + g.k[1][l] * nu;
        x[2][l] = f[8][l] * a[2][l] + g.k[2][l] * nu;
        x[3][l] = f[9][l] * a[3][l] + g.k[3][l] * nu;
        let ll = -(g.h[l] + 0.5 * nu * nu / g.s[l]);
        cv[l] = lc[l] + ll;
        fv[l] = lambda * lf[l] + ll;
    }
    (x, cv, fv)
}

#[inline(always)]
fn update_all((gains, x, lc, lf, step): ColumnArgs<'_>, z: f64, lambda: f64) {
    let blocks = gains
        .iter()
        .zip(x.iter_mut())
        .zip(
            lc.as_chunks_mut::<W>()
                .0
                .iter_mut()
                .zip(lf.as_chunks_mut::<W>().0),
        )
        .zip(step);
    for (((g, xb), (cv, fv)), st) in blocks {
        let (nx, ncv, nfv) = update_block(g, &xb.x, &st.phi, cv, fv, z, lambda);
        xb.x = nx;
        *cv = ncv;
        *fv = nfv;
    }
}

#[inline(always)]
fn predict_block(
    a: &[[f64; W]; 4],
    f: &[[f64; W]; 10],
    lf: &[f64; W],
    lambda: f64,
) -> ([[f64; W]; 4], [f64; W]) {
    let mut x = [[0.0; W]; 4];
    let mut fv = [0.0; W];
    for l in 0..W {
        x[0][l] = f[0][l] * a[0][l] + f[1][l] * a[1][l] + f[2][l] * a[2][l] + f[3][l] * a[3][l];
        x[1][l] = f[4][l] * a[0][l] + f[5][l] * a[1][l] + f[6][l] * a[2][l] + f[7][l] * a[3][l];
        x[2][l] = f[8][l] * a[2][l];
        x[3][l] = f[9][l] * a[3][l];
        fv[l] = lf[l] * lambda;
    }
    (x, fv)
}

#[inline(always)]
fn predict_all((_, x, _, lf, step): ColumnArgs<'_>, lambda: f64) {
    for ((xb, fv), st) in x.iter_mut().zip(lf.as_chunks_mut::<W>().0).zip(step) {
        let (nx, nfv) = predict_block(&xb.x, &st.phi, fv, lambda);
        xb.x = nx;
        *fv = nfv;
    }
}

// The same loops compiled for wider vectors. No "fma" in the features: a fused
// multiply-add rounds once where the scalar code rounds twice.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn update_all_avx2(args: ColumnArgs<'_>, z: f64, lambda: f64) {
    update_all(args, z, lambda);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn update_all_avx512(args: ColumnArgs<'_>, z: f64, lambda: f64) {
    update_all(args, z, lambda);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn predict_all_avx2(args: ColumnArgs<'_>, lambda: f64) {
    predict_all(args, lambda);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn predict_all_avx512(args: ColumnArgs<'_>, lambda: f64) {
    predict_all(args, lambda);
}
