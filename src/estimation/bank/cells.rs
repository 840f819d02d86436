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
use crate::estimation::kalman::Gain;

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

/// The entries of `Phi` that are not structurally zero, per cell (rows DV and DELTA
/// in full, then the diagonal of the Gauss-Markov rows DA and DW), for one step
/// length: `e[0..4]` row 0, `e[4..8]` row 1, `e[8]` = `Phi[2,2]`, `e[9]` = `Phi[3,3]`.
#[derive(Debug, Clone)]
pub(super) struct CellPhi {
    pub(super) e: [Vec<f64>; 10],
}

impl CellPhi {
    /// Each cell's entries from its row's `Phi` (`phis[row[i]]`), padded with zeros.
    pub(super) fn new(phis: &[Matrix4<f64>], row: &[u16]) -> Self {
        let np = padded(row.len());
        let at = |e: usize, phi: &Matrix4<f64>| match e {
            0..4 => phi[(0, e)],
            4..8 => phi[(1, e - 4)],
            8 => phi[(2, 2)],
            _ => phi[(3, 3)],
        };
        Self {
            e: std::array::from_fn(|e| {
                let mut v: Vec<f64> = row.iter().map(|&r| at(e, &phis[r as usize])).collect();
                v.resize(np, 0.0);
                v
            }),
        }
    }
}

/// Per-cell arrays: the gain in force (frozen, or of the last update), the state of
/// each column (internal units) and its two log-likelihoods.
#[derive(Debug, Clone)]
pub(super) struct Cells {
    n: usize,
    /// Gain K, one array per component.
    k: [Vec<f64>; 4],
    /// Innovation variance S, (m/s)^2.
    s: Vec<f64>,
    /// `1/2 ln(2 pi S)`.
    h: Vec<f64>,
    /// State per column, one array per component.
    x: [[Vec<f64>; 4]; MAX_COLUMNS],
    /// Cumulative log-likelihood L_c per column.
    lc: [Vec<f64>; MAX_COLUMNS],
    /// Forgetting log-likelihood L_f per column.
    lf: [Vec<f64>; MAX_COLUMNS],
}

#[inline(always)]
fn ld(v: &[f64], b: usize) -> [f64; W] {
    let mut a = [0.0; W];
    a.copy_from_slice(&v[b..b + W]);
    a
}

#[inline(always)]
fn st(v: &mut [f64], b: usize, a: &[f64; W]) {
    v[b..b + W].copy_from_slice(a);
}

impl Cells {
    /// `n` cells at state zero with zero likelihoods, for `columns` columns (the other
    /// columns' arrays stay empty).
    pub(super) fn new(n: usize, columns: usize) -> Self {
        let np = padded(n);
        let col = |c: usize| {
            if c < columns {
                vec![0.0; np]
            } else {
                Vec::new()
            }
        };
        Self {
            n,
            k: std::array::from_fn(|_| vec![0.0; np]),
            s: vec![1.0; np],
            h: vec![0.0; np],
            x: std::array::from_fn(|c| std::array::from_fn(|_| col(c))),
            lc: std::array::from_fn(col),
            lf: std::array::from_fn(col),
        }
    }

    /// Column `c` alone, as column 0 of a one-column set.
    pub(super) fn column(&self, c: usize) -> Self {
        let first = |v: &Vec<f64>, i: usize| if i == 0 { v.clone() } else { Vec::new() };
        Self {
            n: self.n,
            k: self.k.clone(),
            s: self.s.clone(),
            h: self.h.clone(),
            x: std::array::from_fn(|i| std::array::from_fn(|j| first(&self.x[c][j], i))),
            lc: std::array::from_fn(|i| first(&self.lc[c], i)),
            lf: std::array::from_fn(|i| first(&self.lf[c], i)),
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

    /// Stores the gain cell `i` will use from now on.
    #[inline]
    pub(super) fn set_gain(&mut self, i: usize, g: &Gain) {
        for (k, v) in self.k.iter_mut().zip(g.k.iter()) {
            k[i] = *v;
        }
        self.s[i] = g.s;
        self.h[i] = g.half_ln_2pi_s;
    }

    /// The gains of block `b` (its first cell): K and S.
    #[inline]
    pub(super) fn gain_block(&self, b: usize) -> ([&[f64; W]; 4], &[f64; W]) {
        fn view(v: &[f64], b: usize) -> &[f64; W] {
            v.get(b..)
                .and_then(<[f64]>::first_chunk::<W>)
                .unwrap_or(&[0.0; W])
        }
        (
            std::array::from_fn(|j| view(&self.k[j], b)),
            view(&self.s, b),
        )
    }

    /// Innovation variance of cell `i`'s gain in force, (m/s)^2.
    #[inline]
    pub(super) fn s(&self, i: usize) -> f64 {
        self.s[i]
    }

    /// State of cell `i`, column `c`.
    #[inline]
    pub(super) fn x(&self, c: usize, i: usize) -> Vector4<f64> {
        let x = &self.x[c];
        Vector4::new(x[0][i], x[1][i], x[2][i], x[3][i])
    }

    /// Sets the state of cell `i`, column `c`.
    #[inline]
    pub(super) fn set_x(&mut self, c: usize, i: usize, v: &Vector4<f64>) {
        for (x, v) in self.x[c].iter_mut().zip(v.iter()) {
            x[i] = *v;
        }
    }

    /// M1 and the state part of M4 of every cell, column `c`: `x- = Phi x`,
    /// `nu = z - x-[DV]`, `x = x- + K nu`, `l = -(1/2 ln 2 pi S + nu^2 / 2S)`,
    /// `L_c += l`, `L_f = lambda L_f + l`.
    pub(super) fn update(&mut self, simd: Simd, c: usize, phi: &CellPhi, z: f64, lambda: f64) {
        match simd {
            Simd::Baseline => update_all(self, c, phi, z, lambda),
            // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { update_all_avx2(self, c, phi, z, lambda) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { update_all_avx512(self, c, phi, z, lambda) },
        }
    }

    /// M1 alone, for a gated (missing) sample: `x = Phi x`, `L_f = lambda L_f`.
    pub(super) fn predict(&mut self, simd: Simd, c: usize, phi: &CellPhi, lambda: f64) {
        match simd {
            Simd::Baseline => predict_all(self, c, phi, lambda),
            // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { predict_all_avx2(self, c, phi, lambda) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { predict_all_avx512(self, c, phi, lambda) },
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
        // W running maxima (`if f > m` is one vector max instruction per block),
        // then the first index holding the maximum: the same cell as one sequential
        // scan, NaNs skipped alike because `>` is false for them.
        let mut m = [f64::NEG_INFINITY; W];
        let mut chunks = lf.chunks_exact(W);
        for q in &mut chunks {
            for l in 0..W {
                m[l] = if q[l] > m[l] { q[l] } else { m[l] };
            }
        }
        let mut max = f64::NEG_INFINITY;
        for &f in m.iter().chain(chunks.remainder()) {
            if f > max {
                max = f;
            }
        }
        if max == f64::NEG_INFINITY {
            return 0;
        }
        lf.iter().position(|&f| f == max).unwrap_or(0)
    }
}

#[inline(always)]
fn update_all(cells: &mut Cells, c: usize, phi: &CellPhi, z: f64, lambda: f64) {
    let Cells {
        k, s, h, x, lc, lf, ..
    } = cells;
    let [x0, x1, x2, x3] = &mut x[c];
    let (lc, lf) = (&mut lc[c], &mut lf[c]);
    let e = &phi.e;
    for b in (0..s.len()).step_by(W) {
        let (a0, a1, a2, a3) = (ld(x0, b), ld(x1, b), ld(x2, b), ld(x3, b));
        let (k0, k1, k2, k3) = (ld(&k[0], b), ld(&k[1], b), ld(&k[2], b), ld(&k[3], b));
        let (sv, hv, mut cv, mut fv) = (ld(s, b), ld(h, b), ld(lc, b), ld(lf, b));
        let f: [[f64; W]; 10] = std::array::from_fn(|j| ld(&e[j], b));
        let (mut n0, mut n1, mut n2, mut n3) = ([0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        for l in 0..W {
            let p0 = f[0][l] * a0[l] + f[1][l] * a1[l] + f[2][l] * a2[l] + f[3][l] * a3[l];
            let p1 = f[4][l] * a0[l] + f[5][l] * a1[l] + f[6][l] * a2[l] + f[7][l] * a3[l];
            let nu = z - p0;
            n0[l] = p0 + k0[l] * nu;
            n1[l] = p1 + k1[l] * nu;
            n2[l] = f[8][l] * a2[l] + k2[l] * nu;
            n3[l] = f[9][l] * a3[l] + k3[l] * nu;
            let ll = -(hv[l] + 0.5 * nu * nu / sv[l]);
            cv[l] += ll;
            fv[l] = lambda * fv[l] + ll;
        }
        st(x0, b, &n0);
        st(x1, b, &n1);
        st(x2, b, &n2);
        st(x3, b, &n3);
        st(lc, b, &cv);
        st(lf, b, &fv);
    }
}

#[inline(always)]
fn predict_all(cells: &mut Cells, c: usize, phi: &CellPhi, lambda: f64) {
    let Cells { x, lf, .. } = cells;
    let [x0, x1, x2, x3] = &mut x[c];
    let lf = &mut lf[c];
    let e = &phi.e;
    for b in (0..lf.len()).step_by(W) {
        let (a0, a1, a2, a3) = (ld(x0, b), ld(x1, b), ld(x2, b), ld(x3, b));
        let mut fv = ld(lf, b);
        let f: [[f64; W]; 10] = std::array::from_fn(|j| ld(&e[j], b));
        let (mut n0, mut n1, mut n2, mut n3) = ([0.0; W], [0.0; W], [0.0; W], [0.0; W]);
        for l in 0..W {
            n0[l] = f[0][l] * a0[l] + f[1][l] * a1[l] + f[2][l] * a2[l] + f[3][l] * a3[l];
            n1[l] = f[4][l] * a0[l] + f[5][l] * a1[l] + f[6][l] * a2[l] + f[7][l] * a3[l];
            n2[l] = f[8][l] * a2[l];
            n3[l] = f[9][l] * a3[l];
            fv[l] *= lambda;
        }
        st(x0, b, &n0);
        st(x1, b, &n1);
        st(x2, b, &n2);
        st(x3, b, &n3);
        st(lf, b, &fv);
    }
}

// The same loops compiled for wider vectors. No "fma" in the features: a fused
// multiply-add rounds once where the scalar code rounds twice.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn update_all_avx2(cells: &mut Cells, c: usize, phi: &CellPhi, z: f64, lambda: f64) {
    update_all(cells, c, phi, z, lambda);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn update_all_avx512(cells: &mut Cells, c: usize, phi: &CellPhi, z: f64, lambda: f64) {
    update_all(cells, c, phi, z, lambda);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn predict_all_avx2(cells: &mut Cells, c: usize, phi: &CellPhi, lambda: f64) {
    predict_all(cells, c, phi, lambda);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
fn predict_all_avx512(cells: &mut Cells, c: usize, phi: &CellPhi, lambda: f64) {
    predict_all(cells, c, phi, lambda);
}
