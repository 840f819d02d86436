//! The bank's cells in [`Block`]s of `W` lanes, and which instructions run them.
//!
//! Layout: the cells of one tau row share every coefficient of a step, so each row fills
//! whole blocks first; the rows' remainders (and the nominal cell) are packed together
//! into mixed blocks, whose lanes take their drift coefficients each from its own row.
//! The last block is padded with copies of its last cell, computed and ignored. One
//! [`LaneCoef`] is built per distinct lane pattern and step (one per row for the whole
//! blocks, one per mixed block).
//!
//! Width and instructions: `W = 8` with AVX-512F, `4` with AVX2, else `2` (SSE2 on
//! x86-64, NEON on aarch64), chosen at run time (the crate is built for the generic
//! target). The kernels are the same generic code compiled with and without the target
//! feature; a lane does the scalar filter's operations in its order whichever is used,
//! so results do not depend on the machine. No FMA: it would change the rounding.
//! Measured (the default 222-cell bank on a Xeon with AVX-512): AVX-512 with `W = 8`
//! about 12 % faster per step than AVX2 with `W = 4`; left out: `W = 8` with AVX2 and
//! `W = 4` with AVX-512 (both slower than AVX2 with 4), `W = 16` with AVX-512 (the
//! step slower than with 8, the mixture much slower).

use super::filter::{Block, LaneCoef, Row, Scalar, Shared};
use super::model::{DriftPart, Mat, N, State, VE, VN};
use crate::estimation::kalman::{Innovation, KalmanError};

/// Instruction set the kernels run with.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    /// Whatever the build target has (SSE2 on x86-64).
    Portable,
    /// AVX2 (x86-64, detected at run time).
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// AVX-512F (x86-64, detected at run time).
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Isa {
    /// Whether this machine can run `self`.
    pub fn available(self) -> bool {
        match self {
            Isa::Portable => true,
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
        }
    }
}

/// The kernels compiled for one instruction set: `$feature` enabled in each, or none.
/// The prediction is split into functions of moderate size that are not inlined into
/// each other (see [`Block::predict`]).
macro_rules! kernels {
    ($isa:ident $(, $feature:literal)?) => {
        mod $isa {
            use super::super::filter::{Block, KIN, LaneCoef, Lanes, Row, Shared};
            use super::super::model::N;

            /// Row `i` of `M = Phi P` (one row unrolled is as much as the compiler
            /// vectorises well).
            $(#[target_feature(enable = $feature)])?
            #[inline(never)]
            fn row<const W: usize>(
                b: &Block<W>,
                sh: &Shared,
                lc: &LaneCoef<W>,
                i: usize,
                out: &mut [Lanes<W>; N],
            ) {
                *out = b.phi_p_row(sh, lc, i);
            }

            $(#[target_feature(enable = $feature)])?
            #[inline(never)]
            fn nav<const W: usize>(
                b: &mut Block<W>,
                sh: &Shared,
                lc: &LaneCoef<W>,
                m: &[[Lanes<W>; N]; KIN],
            ) {
                b.predict_nav(sh, lc, m)
            }

            $(#[target_feature(enable = $feature)])?
            #[inline(never)]
            fn sensor<const W: usize>(
                b: &mut Block<W>,
                sh: &Shared,
                lc: &LaneCoef<W>,
                m: &[[Lanes<W>; N]; KIN],
            ) {
                b.predict_sensor(sh, lc, m);
                b.predict_state(sh, lc);
            }

            /// [`Block::predict`].
            $(#[target_feature(enable = $feature)])?
            pub(super) fn predict<const W: usize>(b: &mut Block<W>, sh: &Shared, lc: &LaneCoef<W>) {
                let mut m = [[[0.0; W]; N]; KIN];
                for (i, mi) in m.iter_mut().enumerate() {
                    row(b, sh, lc, i, mi);
                }
                nav(b, sh, lc, &m);
                sensor(b, sh, lc, &m);
            }

            /// [`Block::add_weighted_state`].
            $(#[target_feature(enable = $feature)])?
            pub(super) fn mix_state<const W: usize>(
                b: &Block<W>,
                w: &Lanes<W>,
                lanes: &[usize],
                sum: &mut [f64; N],
            ) {
                b.add_weighted_state(w, lanes, sum)
            }

            /// [`Block::add_weighted_spread`].
            $(#[target_feature(enable = $feature)])?
            pub(super) fn mix_spread<const W: usize>(
                b: &Block<W>,
                w: &Lanes<W>,
                lanes: &[usize],
                mean: &[f64; N],
                sum: &mut [[f64; N]; N],
            ) {
                b.add_weighted_spread(w, lanes, mean, sum)
            }

            /// [`Block::update`].
            $(#[target_feature(enable = $feature)])?
            pub(super) fn update<const W: usize>(
                b: &mut Block<W>,
                row: &Row,
                z: f64,
                r: f64,
            ) -> (Lanes<W>, Lanes<W>, [bool; W]) {
                b.update(row, z, r)
            }
        }
    };
}

kernels!(portable);
#[cfg(target_arch = "x86_64")]
kernels!(avx2, "avx2");
#[cfg(target_arch = "x86_64")]
kernels!(avx512, "avx512f");

/// The innovations of one channel per lane and which lanes updated.
type Updated<const W: usize> = ([f64; W], [f64; W], [bool; W]);

fn predict<const W: usize>(isa: Isa, b: &mut Block<W>, sh: &Shared, lc: &LaneCoef<W>) {
    match isa {
        Isa::Portable => portable::predict(b, sh, lc),
        // SAFETY: `Cells::new` takes only an available `isa`.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { avx2::predict(b, sh, lc) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { avx512::predict(b, sh, lc) },
    }
}

fn update<const W: usize>(isa: Isa, b: &mut Block<W>, row: &Row, z: f64, r: f64) -> Updated<W> {
    match isa {
        Isa::Portable => portable::update(b, row, z, r),
        // SAFETY: `Cells::new` takes only an available `isa`.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { avx2::update(b, row, z, r) },
        // SAFETY: as above.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { avx512::update(b, row, z, r) },
    }
}

/// One aid sample as the cells take it: per channel (E, N) the observation row, the
/// measurement and its variance, and the gate on the selected cell's normalised
/// innovation.
#[derive(Debug, Clone, Copy)]
pub struct Aid {
    /// Observation rows.
    pub rows: [Row; 2],
    /// Measurements.
    pub z: [f64; 2],
    /// Measurement variances.
    pub r: [f64; 2],
    /// Gate.
    pub gate: f64,
}

/// A step's coefficients: shared, and the drift part of each tau row.
#[derive(Debug, Clone)]
pub struct StepCoef {
    /// What every cell shares.
    pub shared: Shared,
    /// Per tau row.
    pub rows: Vec<DriftPart>,
    /// Known drive of `dV_E`, `dV_N` over the step (m/s), added to every cell after
    /// its prediction ([`super::model::add_large_angle_terms`]).
    pub drive: [f64; 2],
}

/// What one step of the cells gives the bank.
#[derive(Debug, Clone, Copy)]
pub struct StepOut {
    /// The selected cell's innovations before the update, per channel.
    pub selected: [Innovation; 2],
    /// Whether each channel passed the gate.
    pub pass: [bool; 2],
    /// The last cell and channel (in cell, then channel order) whose update failed,
    /// with its `S`.
    pub failure: Option<(usize, usize, f64)>,
}

/// The cells in blocks of `W`.
#[derive(Debug, Clone)]
pub struct Cells<const W: usize> {
    isa: Isa,
    blocks: Vec<Block<W>>,
    /// Cell of each slot (`block * W + lane`); padding slots repeat a cell.
    slot_cell: Vec<usize>,
    /// Whether a slot is its cell's own (not padding).
    real: Vec<bool>,
    cell_slot: Vec<usize>,
    /// The cells in cell order as runs `(block, first lane, end lane)` of consecutive
    /// lanes of one block.
    runs: Vec<(usize, usize, usize)>,
    /// The tau row of each lane of each coefficient set.
    pattern: Vec<[usize; W]>,
    /// Coefficient set of each block.
    block_coef: Vec<usize>,
    coef: Vec<LaneCoef<W>>,
    /// Log-likelihood of the last step per slot.
    ll: Vec<f64>,
}

impl<const W: usize> Cells<W> {
    /// `cells[k] = (x, P, sigma^2, tau row)` laid out in blocks, run with `isa`.
    ///
    /// # Panics
    /// If `isa` is not available on this machine or there are no cells.
    pub fn new(isa: Isa, cells: &[(State, Mat, f64, usize)]) -> Self {
        assert!(isa.available(), "{isa:?} not available");
        assert!(!cells.is_empty());
        let rows = cells.iter().map(|c| c.3).max().unwrap_or(0) + 1;
        let mut order = Vec::with_capacity(cells.len() + W);
        let mut rest = Vec::new();
        let mut pattern = Vec::new();
        let mut block_coef = Vec::new();
        for r in 0..rows {
            let members: Vec<usize> = (0..cells.len()).filter(|&k| cells[k].3 == r).collect();
            let whole = members.len() / W * W;
            if whole > 0 {
                pattern.push([r; W]);
                block_coef.extend(std::iter::repeat_n(pattern.len() - 1, whole / W));
            }
            order.extend_from_slice(&members[..whole]);
            rest.extend_from_slice(&members[whole..]);
        }
        let mut real = vec![true; order.len() + rest.len()];
        order.extend_from_slice(&rest);
        while !order.len().is_multiple_of(W) {
            order.push(*order.last().expect("not empty"));
            real.push(false);
        }
        for chunk in order[order.len() - rest.len().next_multiple_of(W)..].chunks(W) {
            pattern.push(std::array::from_fn(|l| cells[chunk[l]].3));
            block_coef.push(pattern.len() - 1);
        }
        let mut cell_slot = vec![0; cells.len()];
        for (slot, &k) in order.iter().enumerate() {
            if real[slot] {
                cell_slot[k] = slot;
            }
        }
        let mut runs: Vec<(usize, usize, usize)> = Vec::new();
        for &slot in &cell_slot {
            let (b, l) = (slot / W, slot % W);
            match runs.last_mut() {
                Some(run) if run.0 == b && run.2 == l => run.2 += 1,
                _ => runs.push((b, l, l + 1)),
            }
        }
        let blocks = order
            .chunks(W)
            .map(|ch| {
                Block::new(|l| {
                    let c = &cells[ch[l]];
                    (c.0, c.1, c.2)
                })
            })
            .collect();
        Self {
            isa,
            blocks,
            ll: vec![0.0; order.len()],
            coef: vec![LaneCoef::zeros(); pattern.len()],
            slot_cell: order,
            real,
            cell_slot,
            runs,
            pattern,
            block_coef,
        }
    }

    /// Cell `k`'s state and covariance.
    pub fn cell(&self, k: usize) -> (State, Mat) {
        let s = self.cell_slot[k];
        self.blocks[s / W].lane(s % W)
    }

    /// The log-likelihood of cell `k` in the last step.
    pub fn ll(&self, k: usize) -> f64 {
        self.ll[self.cell_slot[k]]
    }

    /// Component `i` of cell `k`'s state (internal units).
    pub fn x(&self, k: usize, i: usize) -> f64 {
        let s = self.cell_slot[k];
        self.blocks[s / W].x[i][s % W]
    }

    fn build_coef(&mut self, c: &StepCoef) {
        for (lc, pat) in self.coef.iter_mut().zip(&self.pattern) {
            if pat.iter().all(|&r| r == pat[0]) {
                lc.set_all(&c.rows[pat[0]]);
            } else {
                for (l, &r) in pat.iter().enumerate() {
                    lc.set(l, &c.rows[r]);
                }
            }
        }
    }

    /// Block `b`: predicted (with `c`, if any), then updated on the channels that pass;
    /// the log-likelihoods into `ll`, a failure into `failure`.
    fn update_block(
        &mut self,
        b: usize,
        aid: &Aid,
        pass: [bool; 2],
        failure: &mut Option<(usize, usize, f64)>,
    ) {
        let block = &mut self.blocks[b];
        let mut l_sum = [0.0; W];
        for (c, &pass) in pass.iter().enumerate() {
            if !pass {
                continue;
            }
            let (nu, s, ok) = update(self.isa, block, &aid.rows[c], aid.z[c], aid.r[c]);
            for l in 0..W {
                let slot = b * W + l;
                if !self.real[slot] {
                    continue;
                }
                if ok[l] {
                    l_sum[l] += Scalar { nu: nu[l], s: s[l] }.log_likelihood();
                } else {
                    let key = (self.slot_cell[slot], c, s[l]);
                    if failure.is_none_or(|f| (f.0, f.1) < (key.0, key.1)) {
                        *failure = Some(key);
                    }
                }
            }
        }
        self.ll[b * W..(b + 1) * W].copy_from_slice(&l_sum);
    }

    /// One aid sample: every cell predicted with `c` (none for a step of zero length),
    /// each channel gated on cell `selected` and updated with `aid`.
    pub fn step(&mut self, c: Option<&StepCoef>, aid: &Aid, selected: usize) -> StepOut {
        if let Some(c) = c {
            self.build_coef(c);
        }
        let slot = self.cell_slot[selected];
        let (sb, sl) = (slot / W, slot % W);
        let isa = self.isa;
        let predict_block = |cells: &mut Self, b: usize| {
            if let Some(c) = c {
                let lc = &cells.coef[cells.block_coef[b]];
                let block = &mut cells.blocks[b];
                predict(isa, block, &c.shared, lc);
                if c.drive != [0.0; 2] {
                    for (i, d) in [(VE, c.drive[0]), (VN, c.drive[1])] {
                        block.x[i].iter_mut().for_each(|x| *x += d);
                    }
                }
            }
        };
        // The selected cell's block first: the gate needs its prediction.
        predict_block(self, sb);
        let selected: [Innovation; 2] = std::array::from_fn(|ch| {
            let (nu, s) = self.blocks[sb].innovation(&aid.rows[ch], aid.z[ch], aid.r[ch]);
            Innovation {
                nu: nu[sl],
                s: s[sl],
            }
        });
        let pass: [bool; 2] = std::array::from_fn(|ch| selected[ch].normalised().abs() <= aid.gate);
        let mut failure = None;
        self.update_block(sb, aid, pass, &mut failure);
        for b in (0..self.blocks.len()).filter(|&b| b != sb) {
            predict_block(self, b);
            self.update_block(b, aid, pass, &mut failure);
        }
        StepOut {
            selected,
            pass,
            failure,
        }
    }

    /// `sum w x` and `sum w (P + dx dx^T)` (`dx = x - sum w x`, internal units) over the
    /// cells, `weight[k]` of cell `k` (cells of weight 0 left out). Each sum runs over
    /// the cells in cell order, one after the other, as the mixture of the scalar cells
    /// did, so the values are the same to the bit; the terms of a run of lanes are
    /// computed in SIMD.
    pub fn mixture(&self, weight: &[f64]) -> (State, Mat) {
        let isa = self.isa;
        // Each run's weights per lane, and its lanes of nonzero weight in order.
        let active = self.runs.iter().filter_map(|&(b, l0, l1)| {
            let mut w = [0.0; W];
            let mut lanes = [0; W];
            let mut n = 0;
            for l in l0..l1 {
                let wl = weight[self.slot_cell[b * W + l]];
                if wl != 0.0 {
                    w[l] = wl;
                    lanes[n] = l;
                    n += 1;
                }
            }
            (n > 0).then_some((b, w, lanes, n))
        });
        let mut mean = [0.0; N];
        for (b, w, lanes, n) in active.clone() {
            let (blk, lanes) = (&self.blocks[b], &lanes[..n]);
            match isa {
                Isa::Portable => portable::mix_state(blk, &w, lanes, &mut mean),
                // SAFETY: `Cells::new` takes only an available `isa`.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx2 => unsafe { avx2::mix_state(blk, &w, lanes, &mut mean) },
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx512 => unsafe { avx512::mix_state(blk, &w, lanes, &mut mean) },
            }
        }
        let mut ps = [[0.0; N]; N];
        for (b, w, lanes, n) in active {
            let (blk, lanes) = (&self.blocks[b], &lanes[..n]);
            match isa {
                Isa::Portable => portable::mix_spread(blk, &w, lanes, &mean, &mut ps),
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx2 => unsafe { avx2::mix_spread(blk, &w, lanes, &mean, &mut ps) },
                // SAFETY: as above.
                #[cfg(target_arch = "x86_64")]
                Isa::Avx512 => unsafe { avx512::mix_spread(blk, &w, lanes, &mean, &mut ps) },
            }
        }
        let mut p = Mat::zeros();
        for j in 0..N {
            for i in 0..=j {
                p[(i, j)] = ps[i][j];
                p[(j, i)] = ps[i][j];
            }
        }
        (State::from(mean), p)
    }
}

/// [`Cells`] of the width the machine runs best.
#[derive(Debug, Clone)]
pub enum AnyCells {
    /// Two lanes.
    W2(Cells<2>),
    /// Four lanes.
    W4(Cells<4>),
    /// Eight lanes.
    W8(Cells<8>),
}

/// Width and instructions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Lanes per block: 2, 4 or 8.
    pub width: usize,
    /// Instructions.
    pub isa: Isa,
}

impl Layout {
    /// The fastest this machine runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if Isa::Avx512.available() {
            return Self {
                width: 8,
                isa: Isa::Avx512,
            };
        }
        #[cfg(target_arch = "x86_64")]
        if Isa::Avx2.available() {
            return Self {
                width: 4,
                isa: Isa::Avx2,
            };
        }
        Self {
            width: 2,
            isa: Isa::Portable,
        }
    }
}

macro_rules! each {
    ($self:expr, $c:ident => $e:expr) => {
        match $self {
            AnyCells::W2($c) => $e,
            AnyCells::W4($c) => $e,
            AnyCells::W8($c) => $e,
        }
    };
}

impl AnyCells {
    /// [`Cells::new`] in `layout`.
    ///
    /// # Panics
    /// If the layout's width is not 2, 4 or 8, or its instructions are not available.
    pub fn new(layout: Layout, cells: &[(State, Mat, f64, usize)]) -> Self {
        match layout.width {
            2 => AnyCells::W2(Cells::new(layout.isa, cells)),
            4 => AnyCells::W4(Cells::new(layout.isa, cells)),
            8 => AnyCells::W8(Cells::new(layout.isa, cells)),
            w => panic!("no block width {w}"),
        }
    }

    /// [`Cells::cell`].
    pub fn cell(&self, k: usize) -> (State, Mat) {
        each!(self, c => c.cell(k))
    }

    /// [`Cells::ll`].
    pub fn ll(&self, k: usize) -> f64 {
        each!(self, c => c.ll(k))
    }

    /// [`Cells::x`].
    pub fn x(&self, k: usize, i: usize) -> f64 {
        each!(self, c => c.x(k, i))
    }

    /// [`Cells::step`].
    pub fn step(&mut self, coef: Option<&StepCoef>, aid: &Aid, selected: usize) -> StepOut {
        each!(self, c => c.step(coef, aid, selected))
    }

    /// [`Cells::mixture`].
    pub fn mixture(&self, weight: &[f64]) -> (State, Mat) {
        each!(self, c => c.mixture(weight))
    }
}

/// The error of a failed update.
pub fn failure_error(f: (usize, usize, f64)) -> KalmanError {
    KalmanError::NotPositiveDefinite { s: f.2 }
}
