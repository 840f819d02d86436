//! The Kalman filter of the coupled model with a fixed gyro-drift model `(tau_w,
//! sigma_w)` (the paper's M1-M4 for the 13-state model), run on blocks of `W` cells at
//! once: a [`Block`] holds `W` cells' states and covariances with the cell index
//! innermost (structure of arrays), so every operation below is one vector operation
//! over the cells of a block, and the compiler turns `[f64; W]` into SIMD registers.
//!
//! Each lane does exactly the floating-point operations of one scalar filter, in the
//! same order; only products that are zero by the structure of `Phi` and `Qd` are left
//! out (adding an exact zero changes nothing), so a lane equals the scalar filter to
//! the bit, on any instruction set. The structure: the sensor rows of `Phi` are diagonal
//! (Gauss-Markov states, turn-on biases and the latency do not depend on the navigation
//! errors), the latency column of the navigation rows is zero, `qd_fixed` is zero on the
//! drift and bias rows and off the latency diagonal, `qd_drift` is zero outside [`DRIFT_BLOCK`]. The two
//! observations are processed one after the other (their noise is uncorrelated), each
//! row `H` having two nonzeros.
//!
//! The coefficients of a step ([`Shared`], [`LaneCoef`]): all cells share `Phi` but for
//! its drift columns and `qd_fixed`; the drift columns, the drift decay and `qd_drift`
//! depend on the cell's `tau_w`, and the cells of a block may have different ones.
//!
//! Joseph form, expanded for a scalar update with gain `K = P h / S`:
//! `P+ = P - K p^T - p K^T + S K K^T` with `p = P h`, on the upper triangle and
//! mirrored, so `P` stays exactly symmetric (Brown & Hwang, 4th ed., eq. 4.2.18).

use super::model::{ACC, BIAS, DRIFT_BLOCK, DT, DriftPart, GYR, Mat, N, State};

/// ln(2 pi).
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// The rows of `Phi` that are dense (navigation errors); the rest are diagonal.
pub const KIN: usize = ACC;

/// One value per lane (cell) of a block.
pub type Lanes<const W: usize> = [f64; W];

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

/// `W` cells: states and covariances in internal units, lane innermost. Aligned to a
/// cache line, so that no vector load of a lane group straddles two.
#[derive(Debug, Clone, PartialEq)]
#[repr(C, align(64))]
pub struct Block<const W: usize> {
    /// State estimates.
    pub x: [Lanes<W>; N],
    /// Covariances, row-major, exactly symmetric.
    pub p: [[Lanes<W>; N]; N],
    /// Squared drift SD of each cell, (deg/h)^2 (scales `qd_drift`).
    pub s2: Lanes<W>,
}

/// The coefficients of a step that every cell shares (internal units).
#[derive(Debug, Clone, PartialEq)]
pub struct Shared {
    /// `Phi[(i, k)]` of the navigation rows `i < ACC`, columns `k < GYR`.
    pub phi: [[f64; GYR]; KIN],
    /// `Phi`'s diagonal (used on the accelerometer and latency rows).
    pub diag: [f64; N],
    /// `qd_fixed`, row-major.
    pub qf: [[f64; N]; N],
}

impl Shared {
    /// The shared part of a step of transition `phi` and fixed noise `qd_fixed`.
    pub fn of(phi: &Mat, qd_fixed: &Mat) -> Self {
        Self {
            phi: std::array::from_fn(|i| std::array::from_fn(|k| phi[(i, k)])),
            diag: std::array::from_fn(|k| phi[(k, k)]),
            qf: std::array::from_fn(|i| std::array::from_fn(|j| qd_fixed[(i, j)])),
        }
    }
}

/// The coefficients of a step that depend on each lane's `tau_w`: a [`DriftPart`] per
/// lane.
#[derive(Debug, Clone, PartialEq)]
#[repr(C, align(64))]
pub struct LaneCoef<const W: usize> {
    /// `Phi[(i, GYR + g)]`, `i < ACC`.
    pub phi: [[Lanes<W>; 3]; KIN],
    /// `Phi`'s drift diagonal.
    pub decay: Lanes<W>,
    /// `qd_drift` on [`DRIFT_BLOCK`].
    pub qd: [[Lanes<W>; 9]; 9],
}

impl<const W: usize> LaneCoef<W> {
    /// All zero (filled by [`LaneCoef::set`]).
    pub fn zeros() -> Self {
        Self {
            phi: [[[0.0; W]; 3]; KIN],
            decay: [0.0; W],
            qd: [[[0.0; W]; 9]; 9],
        }
    }

    /// `d` on every lane.
    pub fn set_all(&mut self, d: &DriftPart) {
        for (row, src) in self.phi.iter_mut().zip(&d.phi) {
            for (v, &s) in row.iter_mut().zip(src) {
                *v = [s; W];
            }
        }
        self.decay = [d.decay; W];
        for a in 0..9 {
            for b in a..9 {
                self.qd[a][b] = [d.qd[a][b]; W];
            }
        }
    }

    /// `d` on lane `l`.
    pub fn set(&mut self, l: usize, d: &DriftPart) {
        for (row, src) in self.phi.iter_mut().zip(&d.phi) {
            for (v, &s) in row.iter_mut().zip(src) {
                v[l] = s;
            }
        }
        self.decay[l] = d.decay;
        for a in 0..9 {
            for b in a..9 {
                self.qd[a][b][l] = d.qd[a][b];
            }
        }
    }
}

/// `[e(0), .., e(W - 1)]` for the expression `e` of the lane `l`. A plain loop rather
/// than `std::array::from_fn`, which the compiler stops inlining in the large kernels.
macro_rules! lanes {
    (|$l:ident| $e:expr) => {{
        let mut out = [0.0; W];
        for $l in 0..W {
            out[$l] = $e;
        }
        out
    }};
}

#[inline(always)]
fn add<const W: usize>(a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
    lanes!(|l| a[l] + b[l])
}

#[inline(always)]
fn mul<const W: usize>(a: Lanes<W>, b: Lanes<W>) -> Lanes<W> {
    lanes!(|l| a[l] * b[l])
}

/// `s + t[l]` for each `l` of `lanes`, one after the other (a sequential sum, not a
/// tree: the order of the scalar code); all lanes unrolled when `lanes` is every lane
/// in order.
#[inline(always)]
fn add_lanes<const W: usize>(s: f64, t: &Lanes<W>, lanes: &[usize]) -> f64 {
    let mut s = s;
    if lanes.len() == W {
        for &v in t {
            s += v;
        }
    } else {
        for &l in lanes {
            s += t[l];
        }
    }
    s
}

/// `c * a` lane by lane.
#[inline(always)]
fn scale<const W: usize>(c: f64, a: Lanes<W>) -> Lanes<W> {
    lanes!(|l| c * a[l])
}

/// `$body` once for each of the literal values of `$j`, bound to `$j`: an unrolled
/// loop, so that loops inside it over `0..=$j` have constant trip counts.
macro_rules! each_index {
    ($j:ident in [$($n:literal),*] $body:block) => {
        $({
            let $j: usize = $n;
            $body
        })*
    };
}

/// Index in [`DRIFT_BLOCK`] of state `i`, if it is there.
const fn drift_index(i: usize) -> Option<usize> {
    if i < ACC {
        Some(i)
    } else if i >= GYR && i < DT {
        Some(i - GYR + 6)
    } else {
        None
    }
}

/// Whether `qd_fixed[(i, j)]` may be nonzero: not on a drift or turn-on bias row or
/// column (no noise reaches them but their own, and the biases have none), and on the
/// latency row only its diagonal.
const fn has_fixed_noise(i: usize, j: usize) -> bool {
    let sensor = (i >= BIAS && i < DT) || (j >= BIAS && j < DT);
    let latency_off = (i == DT) != (j == DT);
    !sensor && !latency_off
}

impl<const W: usize> Block<W> {
    /// A block whose lane `l` is the cell `cell(l) = (x, P, sigma^2)`.
    pub fn new(cell: impl Fn(usize) -> (State, Mat, f64)) -> Self {
        let mut b = Self {
            x: [[0.0; W]; N],
            p: [[[0.0; W]; N]; N],
            s2: [0.0; W],
        };
        for l in 0..W {
            let (x, p, s2) = cell(l);
            for i in 0..N {
                b.x[i][l] = x[i];
                for j in 0..N {
                    b.p[i][j][l] = p[(i, j)];
                }
            }
            b.s2[l] = s2;
        }
        b
    }

    /// Lane `l`'s state and covariance.
    pub fn lane(&self, l: usize) -> (State, Mat) {
        (
            State::from_fn(|i, _| self.x[i][l]),
            Mat::from_fn(|i, j| self.p[i][j][l]),
        )
    }

    #[inline(always)]
    fn set_p(&mut self, i: usize, j: usize, v: Lanes<W>) {
        self.p[i][j] = v;
        self.p[j][i] = v;
    }

    /// `Phi`'s diagonal entry `k >= ACC` per lane.
    #[inline(always)]
    fn diag(sh: &Shared, lc: &LaneCoef<W>, k: usize) -> Lanes<W> {
        if (GYR..DT).contains(&k) {
            lc.decay
        } else {
            [sh.diag[k]; W]
        }
    }

    /// `v + qd_fixed[(i, j)] + s2 qd_drift[(i, j)]`, the terms zero by structure left
    /// out; the order of the scalar filter.
    #[inline(always)]
    fn add_noise(
        &self,
        sh: &Shared,
        lc: &LaneCoef<W>,
        i: usize,
        j: usize,
        v: Lanes<W>,
    ) -> Lanes<W> {
        let mut v = v;
        if has_fixed_noise(i, j) {
            let q = sh.qf[i][j];
            v = lanes!(|l| v[l] + q);
        }
        if let (Some(a), Some(b)) = (drift_index(i), drift_index(j)) {
            v = add(v, mul(self.s2, lc.qd[a][b]));
        }
        v
    }

    /// M1-M2 over one step: `x- = Phi x+`, `P- = Phi P+ Phi^T + Qd`, in the parts
    /// the kernels of `super::lanes` run as separate functions: [`Self::phi_p_row`]
    /// for each navigation row, then [`Self::predict_nav`], [`Self::predict_sensor`]
    /// and [`Self::predict_state`].
    ///
    /// The loops over state indices are unrolled (`each_index!`): what is left are
    /// the loops over lanes, which become SIMD instructions. Left as loops, the
    /// compiler vectorises some across the state index instead (with gathers); all in
    /// one function, the unrolled code is too long for it to vectorise at all.
    #[inline(always)]
    pub fn predict(&mut self, sh: &Shared, lc: &LaneCoef<W>) {
        let m = [0, 1, 2, 3, 4, 5].map(|i| self.phi_p_row(sh, lc, i));
        self.predict_nav(sh, lc, &m);
        self.predict_sensor(sh, lc, &m);
        self.predict_state(sh, lc);
    }

    /// `x- = Phi x+`.
    #[inline(always)]
    pub fn predict_state(&mut self, sh: &Shared, lc: &LaneCoef<W>) {
        let x0 = self.x;
        each_index!(i in [0, 1, 2, 3, 4, 5] {
            let mut acc = [0.0; W];
            each_index!(k in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11] {
                acc = add(acc, scale(sh.phi[i][k], x0[k]));
            });
            each_index!(g in [0, 1, 2] {
                acc = add(acc, mul(lc.phi[i][g], x0[GYR + g]));
            });
            self.x[i] = acc;
        });
        each_index!(k in [6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
            self.x[k] = mul(Self::diag(sh, lc, k), x0[k]);
        });
    }

    /// Row `i < ACC` of `M = Phi P` (the latency column of `Phi` is zero there).
    #[inline(always)]
    pub fn phi_p_row(&self, sh: &Shared, lc: &LaneCoef<W>, i: usize) -> [Lanes<W>; N] {
        let mut acc = [[0.0; W]; N];
        each_index!(k in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11] {
            let c = sh.phi[i][k];
            each_index!(j in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
                acc[j] = add(acc[j], scale(c, self.p[k][j]));
            });
        });
        each_index!(g in [0, 1, 2] {
            let c = lc.phi[i][g];
            each_index!(j in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
                acc[j] = add(acc[j], mul(c, self.p[GYR + g][j]));
            });
        });
        acc
    }

    /// `P- = M Phi^T + Qd` on the navigation block (upper triangle, mirrored), `m`
    /// the navigation rows of `M = Phi P`.
    #[inline(always)]
    pub fn predict_nav(&mut self, sh: &Shared, lc: &LaneCoef<W>, m: &[[Lanes<W>; N]; KIN]) {
        each_index!(j in [0, 1, 2, 3, 4, 5] {
            each_index!(i in [0, 1, 2, 3, 4, 5] {
                if i <= j {
                    let mut mp = [0.0; W];
                    each_index!(k in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11] {
                        mp = add(mp, scale(sh.phi[j][k], m[i][k]));
                    });
                    each_index!(g in [0, 1, 2] {
                        mp = add(mp, mul(m[i][GYR + g], lc.phi[j][g]));
                    });
                    let v = self.add_noise(sh, lc, i, j, mp);
                    self.set_p(i, j, v);
                }
            });
        });
    }

    /// `P- = M Phi^T + Qd` on the sensor columns (`Phi`'s sensor rows are diagonal);
    /// `m` as in [`Self::predict_nav`]. Reads only the entries it writes.
    #[inline(always)]
    pub fn predict_sensor(&mut self, sh: &Shared, lc: &LaneCoef<W>, m: &[[Lanes<W>; N]; KIN]) {
        each_index!(j in [6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
            let dj = Self::diag(sh, lc, j);
            each_index!(i in [0, 1, 2, 3, 4, 5] {
                let v = self.add_noise(sh, lc, i, j, mul(m[i][j], dj));
                self.set_p(i, j, v);
            });
            each_index!(i in [6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
                if i <= j {
                    let mp = mul(mul(Self::diag(sh, lc, i), self.p[i][j]), dj);
                    let v = self.add_noise(sh, lc, i, j, mp);
                    self.set_p(i, j, v);
                }
            });
        });
    }

    /// Adds `w[l] x` of each lane `l` of `lanes`, one lane after the other in that
    /// order, to `sum` (the old mixture's sum over the cells in cell order).
    #[inline(always)]
    pub fn add_weighted_state(&self, w: &Lanes<W>, lanes: &[usize], sum: &mut [f64; N]) {
        each_index!(i in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
            let xi = self.x[i];
            let t = mul(xi, *w);
            sum[i] = add_lanes(sum[i], &t, lanes);
        });
    }

    /// Adds `w[l] (P + dx dx^T)`, `dx = x - mean`, of each lane `l` of `lanes`, one
    /// lane after the other in that order, to the upper triangle of `sum`.
    #[inline(always)]
    pub fn add_weighted_spread(
        &self,
        w: &Lanes<W>,
        lanes: &[usize],
        mean: &[f64; N],
        sum: &mut [[f64; N]; N],
    ) {
        let mut dx = [[0.0; W]; N];
        each_index!(i in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
            let (xi, mi) = (self.x[i], mean[i]);
            dx[i] = lanes!(|l| xi[l] - mi);
        });
        each_index!(j in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
            each_index!(i in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
                if i <= j {
                    let (pij, di, dj) = (self.p[i][j], dx[i], dx[j]);
                    let t = lanes!(|l| (pij[l] + di[l] * dj[l]) * w[l]);
                    sum[i][j] = add_lanes(sum[i][j], &t, lanes);
                }
            });
        });
    }

    /// The innovation `(nu, S)` of `z` (m/s) with noise variance `r` ((m/s)^2) on `row`,
    /// per lane, without changing anything.
    #[inline(always)]
    pub fn innovation(&self, row: &Row, z: f64, r: f64) -> (Lanes<W>, Lanes<W>) {
        let (i, j) = (row.i, row.j);
        let hx = add(scale(row.hi, self.x[i]), scale(row.hj, self.x[j]));
        let (cii, cij, cjj) = (row.hi * row.hi, 2.0 * row.hi * row.hj, row.hj * row.hj);
        let s =
            lanes!(|l| cii * self.p[i][i][l] + cij * self.p[i][j][l] + cjj * self.p[j][j][l] + r);
        (lanes!(|l| z - hx[l]), s)
    }

    /// M3-M4: the update with `z` on `row` of the lanes where `S > 0`; returns the
    /// innovation per lane and which lanes updated (the others are unchanged: their
    /// covariance has lost definiteness).
    #[inline(always)]
    pub fn update(&mut self, row: &Row, z: f64, r: f64) -> (Lanes<W>, Lanes<W>, [bool; W]) {
        let (nu, s) = self.innovation(row, z, r);
        let mut ok = [false; W];
        for l in 0..W {
            ok[l] = s[l].is_finite() && s[l] > 0.0;
        }
        if ok.iter().all(|&o| o) {
            self.apply_update::<false>(row, nu, s, &ok);
        } else {
            self.apply_update::<true>(row, nu, s, &ok);
        }
        (nu, s, ok)
    }

    /// The update proper; with `MASKED`, only on the lanes `ok`.
    #[inline(always)]
    fn apply_update<const MASKED: bool>(
        &mut self,
        row: &Row,
        nu: Lanes<W>,
        s: Lanes<W>,
        ok: &[bool; W],
    ) {
        let keep = |new: Lanes<W>, old: Lanes<W>| -> Lanes<W> {
            if MASKED {
                lanes!(|l| if ok[l] { new[l] } else { old[l] })
            } else {
                new
            }
        };
        let mut ph = [[0.0; W]; N];
        let mut k = [[0.0; W]; N];
        // s k_i too: the scalar filter's `s * k_i * k_j` is `(s * k_i) * k_j`.
        let mut sk = [[0.0; W]; N];
        each_index!(i in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
            let pi = &self.p[i];
            let phi = add(scale(row.hi, pi[row.i]), scale(row.hj, pi[row.j]));
            let ki = lanes!(|l| phi[l] / s[l]);
            ph[i] = phi;
            k[i] = ki;
            sk[i] = mul(s, ki);
            self.x[i] = keep(add(self.x[i], mul(ki, nu)), self.x[i]);
        });
        each_index!(j in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
            let (kj, phj) = (k[j], ph[j]);
            each_index!(i in [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15] {
                if i <= j {
                    let pij = self.p[i][j];
                    let (ki, phi, ski) = (k[i], ph[i], sk[i]);
                    let v = lanes!(|l| pij[l] - ki[l] * phj[l] - phi[l] * kj[l] + ski[l] * kj[l]);
                    let v = keep(v, self.p[i][j]);
                    self.set_p(i, j, v);
                }
            });
        });
    }
}

/// The states in [`DRIFT_BLOCK`] order, for the docs' sake checked here once.
const _: () = {
    let mut a = 0;
    while a < 9 {
        match drift_index(DRIFT_BLOCK[a]) {
            Some(i) => assert!(i == a),
            None => panic!(),
        }
        a += 1;
    }
};
