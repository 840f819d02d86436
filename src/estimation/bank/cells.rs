//! The bank's cells laid out for the CPU: one array per quantity over the cells
//! (structure of arrays), so that the per-sample work of the cells — the state step
//! with the gain in force and the two likelihoods — runs as loops over contiguous
//! arrays that the compiler vectorises (2 lanes of f64 on any x86-64, 4 with AVX2, 8
//! with AVX-512, chosen at run time).
//!
//! Every loop does, per cell, exactly the operations of the scalar code it replaces,
//! in the same order, with no fused multiply-add: lanes of a vector instruction round
//! like scalar ones, so the results are the same to the last bit
//! (`bank::tests::soa_equals_reference` checks it against a copy of the old code).

use std::ops::Range;

use nalgebra::{Matrix4, Vector4};

use super::MAX_COLUMNS;
use crate::estimation::kalman::Gain;

/// The entries of one discretisation's `Phi` that are not structurally zero: rows DV
/// and DELTA in full, the diagonal of the Gauss-Markov rows DA and DW.
#[derive(Debug, Clone, Copy)]
pub(super) struct RowPhi {
    pub(super) r0: [f64; 4],
    pub(super) r1: [f64; 4],
    pub(super) f22: f64,
    pub(super) f33: f64,
}

impl RowPhi {
    pub(super) fn new(phi: &Matrix4<f64>) -> Self {
        Self {
            r0: [phi[(0, 0)], phi[(0, 1)], phi[(0, 2)], phi[(0, 3)]],
            r1: [phi[(1, 0)], phi[(1, 1)], phi[(1, 2)], phi[(1, 3)]],
            f22: phi[(2, 2)],
            f33: phi[(3, 3)],
        }
    }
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
}

/// Per-cell arrays: the gain in force (frozen, or of the last update), the state of
/// each column (internal units) and its two log-likelihoods.
#[derive(Debug, Clone)]
pub(super) struct Cells {
    /// Gain K, one array per component.
    k: [Vec<f64>; 4],
    /// Innovation variance S, (m/s)^2.
    s: Vec<f64>,
    /// `1/2 ln(2 pi S)`.
    h: Vec<f64>,
    /// State per column, one array per component.
    x: [[Vec<f64>; 4]; MAX_COLUMNS],
    /// Cumulative log-likelihood L_c per column.
    pub(super) lc: [Vec<f64>; MAX_COLUMNS],
    /// Forgetting log-likelihood L_f per column.
    pub(super) lf: [Vec<f64>; MAX_COLUMNS],
}

/// The arguments of one column's loop over a row of cells.
struct Column<'a> {
    k: [&'a [f64]; 4],
    s: &'a [f64],
    h: &'a [f64],
    x: [&'a mut [f64]; 4],
    lc: &'a mut [f64],
    lf: &'a mut [f64],
}

/// Calls `$kernel` on a [`Column`] with every array a separate argument: `&mut`
/// arguments are what tells the compiler that the arrays do not overlap (a struct of
/// slices does not), and without that it does not vectorise.
macro_rules! with_arrays {
    ($kernel:ident, $col:expr $(, $extra:expr)*) => {{
        let Column { k: [k0, k1, k2, k3], s, h, x: [x0, x1, x2, x3], lc, lf } = $col;
        $kernel(k0, k1, k2, k3, s, h, x0, x1, x2, x3, lc, lf $(, $extra)*)
    }};
}

impl Cells {
    /// `n` cells at state zero with zero likelihoods, for `columns` columns (the other
    /// columns' arrays stay empty).
    pub(super) fn new(n: usize, columns: usize) -> Self {
        let col = |c: usize| {
            if c < columns {
                vec![0.0; n]
            } else {
                Vec::new()
            }
        };
        Self {
            k: std::array::from_fn(|_| vec![0.0; n]),
            s: vec![0.0; n],
            h: vec![0.0; n],
            x: std::array::from_fn(|c| std::array::from_fn(|_| col(c))),
            lc: std::array::from_fn(col),
            lf: std::array::from_fn(col),
        }
    }

    /// Column `c` alone, as column 0 of a one-column set.
    pub(super) fn column(&self, c: usize) -> Self {
        let first = |v: &Vec<f64>, i: usize| if i == 0 { v.clone() } else { Vec::new() };
        let x = std::array::from_fn(|i| std::array::from_fn(|j| first(&self.x[c][j], i)));
        let lc = std::array::from_fn(|i| first(&self.lc[c], i));
        let lf = std::array::from_fn(|i| first(&self.lf[c], i));
        Self {
            k: self.k.clone(),
            s: self.s.clone(),
            h: self.h.clone(),
            x,
            lc,
            lf,
        }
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

    /// The gain in force of cell `i`.
    #[inline]
    pub(super) fn gain(&self, i: usize) -> Gain {
        Gain {
            k: Vector4::new(self.k[0][i], self.k[1][i], self.k[2][i], self.k[3][i]),
            s: self.s[i],
            half_ln_2pi_s: self.h[i],
        }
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

    fn column_mut(&mut self, c: usize, cells: Range<usize>) -> Column<'_> {
        let [x0, x1, x2, x3] = &mut self.x[c];
        let r = cells;
        Column {
            k: [
                &self.k[0][r.clone()],
                &self.k[1][r.clone()],
                &self.k[2][r.clone()],
                &self.k[3][r.clone()],
            ],
            s: &self.s[r.clone()],
            h: &self.h[r.clone()],
            x: [
                &mut x0[r.clone()],
                &mut x1[r.clone()],
                &mut x2[r.clone()],
                &mut x3[r.clone()],
            ],
            lc: &mut self.lc[c][r.clone()],
            lf: &mut self.lf[c][r],
        }
    }

    /// M1 and the state part of M4 for the cells of one discretisation row, column
    /// `c`: `x- = Phi x`, `nu = z - x-[DV]`, `x = x- + K nu`, `l = -(1/2 ln 2 pi S +
    /// nu^2 / 2S)`, `L_c += l`, `L_f = lambda L_f + l`.
    pub(super) fn update(
        &mut self,
        simd: Simd,
        c: usize,
        cells: Range<usize>,
        phi: &RowPhi,
        z: f64,
        lambda: f64,
    ) {
        let col = self.column_mut(c, cells);
        match simd {
            Simd::Baseline => with_arrays!(update_column, col, phi, z, lambda),
            // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { with_arrays!(update_column_avx2, col, phi, z, lambda) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { with_arrays!(update_column_avx512, col, phi, z, lambda) },
        }
    }

    /// M1 alone, for a gated (missing) sample: `x = Phi x`, `L_f = lambda L_f`.
    pub(super) fn predict(
        &mut self,
        simd: Simd,
        c: usize,
        cells: Range<usize>,
        phi: &RowPhi,
        lambda: f64,
    ) {
        let col = self.column_mut(c, cells);
        match simd {
            Simd::Baseline => with_arrays!(predict_column, col, phi, lambda),
            // SAFETY: `Simd::detect` found the CPU feature the function is compiled for.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { with_arrays!(predict_column_avx2, col, phi, lambda) },
            // SAFETY: as above.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { with_arrays!(predict_column_avx512, col, phi, lambda) },
        }
    }

    /// The first cell with the largest `L_f` of column `c` among those not in `skip`
    /// (0 if none compares larger than -inf), as a sequential `>` scan finds it.
    pub(super) fn best_f(&self, c: usize, skip: &[usize]) -> usize {
        let lf = &self.lf[c];
        if !skip.is_empty() {
            let mut best = (0, f64::NEG_INFINITY);
            for (i, &f) in lf.iter().enumerate() {
                if f > best.1 && !skip.contains(&i) {
                    best = (i, f);
                }
            }
            return best.0;
        }
        // Eight running maxima (`if f > m` is one vector max instruction per eight
        // cells), then the first index holding the maximum: the same cell as one
        // sequential scan, NaNs skipped alike because `>` is false for them.
        let mut m = [f64::NEG_INFINITY; 8];
        let mut chunks = lf.chunks_exact(8);
        for q in &mut chunks {
            for l in 0..8 {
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

macro_rules! kernels {
    ($(#[$attr:meta])* $update:ident, $predict:ident) => {
        $(#[$attr])*
        #[allow(clippy::too_many_arguments)]
        fn $update(
            k0: &[f64], k1: &[f64], k2: &[f64], k3: &[f64], s: &[f64], h: &[f64],
            x0: &mut [f64], x1: &mut [f64], x2: &mut [f64], x3: &mut [f64],
            lc: &mut [f64], lf: &mut [f64], phi: &RowPhi, z: f64, lambda: f64,
        ) {
            let n = s.len();
            let (k0, k1, k2, k3, h) = (&k0[..n], &k1[..n], &k2[..n], &k3[..n], &h[..n]);
            let (x0, x1, x2, x3) = (&mut x0[..n], &mut x1[..n], &mut x2[..n], &mut x3[..n]);
            let (lc, lf) = (&mut lc[..n], &mut lf[..n]);
            let (r0, r1, f22, f33) = (phi.r0, phi.r1, phi.f22, phi.f33);
            for i in 0..n {
                let (a, b, c, d) = (x0[i], x1[i], x2[i], x3[i]);
                let p0 = r0[0] * a + r0[1] * b + r0[2] * c + r0[3] * d;
                let p1 = r1[0] * a + r1[1] * b + r1[2] * c + r1[3] * d;
                let nu = z - p0;
                x0[i] = p0 + k0[i] * nu;
                x1[i] = p1 + k1[i] * nu;
                x2[i] = f22 * c + k2[i] * nu;
                x3[i] = f33 * d + k3[i] * nu;
                let l = -(h[i] + 0.5 * nu * nu / s[i]);
                lc[i] += l;
                lf[i] = lambda * lf[i] + l;
            }
        }

        $(#[$attr])*
        #[allow(clippy::too_many_arguments)]
        fn $predict(
            _k0: &[f64], _k1: &[f64], _k2: &[f64], _k3: &[f64], _s: &[f64], _h: &[f64],
            x0: &mut [f64], x1: &mut [f64], x2: &mut [f64], x3: &mut [f64],
            _lc: &mut [f64], lf: &mut [f64], phi: &RowPhi, lambda: f64,
        ) {
            let n = lf.len();
            let (x0, x1, x2, x3) = (&mut x0[..n], &mut x1[..n], &mut x2[..n], &mut x3[..n]);
            let (r0, r1, f22, f33) = (phi.r0, phi.r1, phi.f22, phi.f33);
            for i in 0..n {
                let (a, b, c, d) = (x0[i], x1[i], x2[i], x3[i]);
                x0[i] = r0[0] * a + r0[1] * b + r0[2] * c + r0[3] * d;
                x1[i] = r1[0] * a + r1[1] * b + r1[2] * c + r1[3] * d;
                x2[i] = f22 * c;
                x3[i] = f33 * d;
                lf[i] *= lambda;
            }
        }
    };
}

kernels!(update_column, predict_column);
// The same loops compiled for wider vectors. No "fma" in the features: a fused
// multiply-add rounds once where the scalar code rounds twice.
kernels!(
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    update_column_avx2,
    predict_column_avx2
);
kernels!(
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    update_column_avx512,
    predict_column_avx512
);
