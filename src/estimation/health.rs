//! Health flags of one channel, their level in `diagnostic_msgs/DiagnosticStatus` terms,
//! and the false-alarm budget their thresholds come from ([`budget`]).
//!
//! | flag | test | false alarms on a healthy unit | level | hysteresis | what the operator does |
//! |---|---|---|---|---|---|
//! | model mismatch | windowed GLR: `2 (max L_f - L_f,nominal)` on the forgetting log-likelihoods (time constant `forgetting_time`), normalised to chi-square(2) | `false_alarms_per_hour` per channel-hour (calibrated law, [`budget::glr_threshold`]) | WARN | latched for the flight (until a reset); its crossings are counted, re-armed below half the threshold | the unit's drift is not its nominal model: the estimator has adapted and its outputs hold, a filter on the nominal model would not; look at the identified model, plan maintenance if it is worse |
//! | output inconsistent | block NIS: the last `nis_blocks` block sums of normalised innovations, chi-square(`nis_blocks`) for a consistent filter | `false_alarms_per_hour` (exact, [`budget::nis_raise_threshold`]) | ERROR | raises after `nis_raise_count` consecutive windows above, clears after `nis_clear_count` below `nis_clear_threshold` | no model in the box explains the innovations: an aid or INS fault, a wrong aid noise, a manoeuvre the model misses; do not trust the outputs |
//! | parameter at edge | the likelihood still rises outward at an edge of the box that matters: one-step gain of the windowed profile likelihood at the edge ([`crate::estimation::surface::EdgeTest`]), for a drift larger than the box, or a `tau_w` outside it when `sigma_w` is identified | `false_alarms_per_hour` for a truth right at the edge if its score were Gaussian (a bound, [`budget::edge_threshold`]); the measured tail is heavier on the edges, far lighter inside (`tests/health.rs`, `calibrate`) | WARN | above its threshold for `edge_persistence` to raise, below for as long to clear | the drift lies outside the box: widen it (`tau_w_*`, `sigma_w_*`) |
//! | drift below the box | the same test at the smallest `sigma_w` | - | OK (information) | as the edge | the unit is better than the box's best model; nothing to do |
//! | stale | no aid update (passing the gate) for `aid_timeout` of message time | - (a fact, not a test) | STALE | none: clears at the next update | check the aid and the INS topics |
//!
//! Why the windowed GLR: the GLR since start (cumulative log-likelihoods, shown beside
//! it in the outputs) weighs the first hour of a flight as much as the last ten
//! minutes, so a unit that degrades after an hour of health is flagged late, and its
//! chance of ever crossing a level grows with the flight's length; the windowed
//! statistic has a constant false-alarm rate per hour and sees a change within minutes.
//!
//! Why not "the best cell is on the boundary": a drift smaller than the box can tell
//! from none, or a `tau_w` that a flight cannot identify, puts the best cell on the
//! boundary of a healthy unit; only a likelihood that rises beyond the edge says the
//! truth is outside.
//!
//! Block NIS: normalised innovations `e = nu / sqrt(S)` are summed over blocks of
//! `nis_block_length`; `m = sum e / sqrt(n)` is N(0, 1) per block for a consistent
//! filter, and `T = sum of the last k m^2` is chi-square with k dof. Summing *within*
//! a block first makes the test sensitive to the slow, correlated innovations that a
//! wrong drift model produces, which a per-sample 3-sigma count misses for an hour.
//!
//! The overall level of several channels is combined as `diagnostic_aggregator` does
//! ([`Level::combine`]): the worst level, but STALE only when every channel is STALE,
//! otherwise a STALE channel counts as ERROR (STALE never hides an ERROR).
//!
//! Time is message time (ns stamps) only.

pub mod budget;

use std::collections::VecDeque;

use crate::estimation::params::{ErrorModel, EstimatorParams};
use crate::estimation::surface::EdgeTest;
use crate::estimation::units::s_to_ns;

/// Level of a status, numerically equal to `diagnostic_msgs/DiagnosticStatus`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, serde::Serialize)]
#[repr(u8)]
pub enum Level {
    /// Everything consistent.
    #[default]
    Ok = 0,
    /// A finding that needs attention; outputs remain valid.
    Warn = 1,
    /// Outputs are not to be trusted.
    Error = 2,
    /// No recent data.
    Stale = 3,
}

impl Level {
    /// Every level, in increasing byte order.
    pub(crate) const ALL: [Level; 4] = [Level::Ok, Level::Warn, Level::Error, Level::Stale];

    /// The level of a `diagnostic_msgs` byte, None for an unknown one.
    pub(crate) fn from_u8(b: u8) -> Option<Level> {
        Self::ALL.into_iter().find(|l| l.as_u8() == b)
    }

    /// The `diagnostic_msgs` byte.
    pub(crate) fn as_u8(self) -> u8 {
        self as u8
    }

    /// The level of several statuses as `diagnostic_aggregator` combines them: the
    /// highest, except that STALE is reported as ERROR unless every status is STALE.
    /// OK for none.
    pub fn combine(levels: impl IntoIterator<Item = Level>) -> Level {
        let (mut worst, mut all_stale, mut any) = (Level::Ok, true, false);
        for l in levels {
            worst = worst.max(l);
            all_stale &= l == Level::Stale;
            any = true;
        }
        if worst == Level::Stale && !(all_stale && any) {
            Level::Error
        } else {
            worst
        }
    }

    /// Upper-case name as diagnostic tools print it.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Level::Ok => "OK",
            Level::Warn => "WARN",
            Level::Error => "ERROR",
            Level::Stale => "STALE",
        }
    }
}

impl std::fmt::Display for Level {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Thresholds of the monitor, ns where a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HealthConfig {
    /// The false-alarm budget the derived thresholds come from, per channel-hour.
    pub budget: f64,
    /// Threshold of the normalised windowed GLR.
    pub glr_threshold: f64,
    /// Forgetting time of the windowed statistics, ns.
    pub forgetting_ns: i64,
    /// Block length, ns.
    pub nis_block_ns: i64,
    /// Blocks in the statistic.
    pub nis_blocks: usize,
    /// Raise threshold.
    pub nis_raise: f64,
    /// Clear threshold.
    pub nis_clear: f64,
    /// Consecutive blocks to raise.
    pub nis_raise_count: usize,
    /// Consecutive blocks to clear.
    pub nis_clear_count: usize,
    /// Threshold of the normalised edge statistic (`Z^2`).
    pub edge_threshold: f64,
    /// Edge persistence, ns.
    pub edge_persistence_ns: i64,
    /// Aid timeout, ns.
    pub aid_timeout_ns: i64,
}

/// A threshold parameter: its value when set (> 0), else derived from the budget.
fn given_or(value: f64, derived: impl FnOnce() -> f64) -> f64 {
    if value > 0.0 { value } else { derived() }
}

impl From<&EstimatorParams> for HealthConfig {
    fn from(p: &EstimatorParams) -> Self {
        let budget = p.false_alarms_per_hour;
        Self {
            budget,
            glr_threshold: given_or(p.glr_threshold, || {
                let law = match p.error_model {
                    ErrorModel::Paper => budget::GLR_RATE_LAW,
                    ErrorModel::Coupled => budget::GLR_RATE_LAW_COUPLED,
                };
                budget::glr_threshold_of(law, budget, p.forgetting_time)
            }),
            forgetting_ns: s_to_ns(p.forgetting_time),
            nis_block_ns: s_to_ns(p.nis_block_length),
            nis_blocks: p.nis_blocks,
            nis_raise: given_or(p.nis_raise_threshold, || {
                budget::nis_raise_threshold(
                    budget,
                    p.nis_block_length,
                    p.nis_blocks,
                    p.nis_raise_count,
                )
                .max(p.nis_clear_threshold * (1.0 + 1e-9))
            }),
            nis_clear: p.nis_clear_threshold,
            nis_raise_count: p.nis_raise_count,
            nis_clear_count: p.nis_clear_count,
            edge_threshold: given_or(p.edge_threshold, || {
                budget::edge_threshold(budget, p.edge_persistence)
            }),
            edge_persistence_ns: s_to_ns(p.edge_persistence),
            aid_timeout_ns: s_to_ns(p.aid_timeout),
        }
    }
}

/// The flags of one channel at a moment.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Flags {
    /// The windowed GLR rose above its threshold at some time since start or reset
    /// (latched).
    pub model_mismatch: bool,
    /// Block NIS raised and not yet cleared.
    pub output_inconsistent: bool,
    /// The likelihood rises outward at an edge of the box that matters (a drift larger
    /// than the box, or its tau outside it), for longer than the persistence.
    pub param_at_edge: bool,
    /// No aid update within the timeout.
    pub stale: bool,
    /// Information, no level: the drift is smaller than the box's smallest sigma (a
    /// better unit than the box's best model).
    pub drift_below_box: bool,
}

impl Flags {
    /// The level these flags mean.
    pub(crate) fn level(&self) -> Level {
        if self.stale {
            Level::Stale
        } else if self.output_inconsistent {
            Level::Error
        } else if self.model_mismatch || self.param_at_edge {
            Level::Warn
        } else {
            Level::Ok
        }
    }
}

/// How often each test crossed its threshold since start: the false-alarm rate of a
/// healthy unit, counted whether or not the flag was already up (a latched flag
/// shows the first crossing only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Alarms {
    /// Windowed GLR above its threshold (re-armed once back below half of it).
    pub mismatch: u32,
    /// Block-NIS flag raised.
    pub inconsistent: u32,
    /// Edge flag raised.
    pub edge: u32,
}

/// A condition that a flag follows once it has held for a dwell time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Dwell {
    on: bool,
    /// Since when the condition has differed from `on`, ns.
    since_ns: Option<i64>,
}

impl Dwell {
    /// The condition at `t_ns`; true when the flag rose now.
    fn observe(&mut self, t_ns: i64, condition: bool, dwell_ns: i64) -> bool {
        if condition == self.on {
            self.since_ns = None;
            return false;
        }
        let since = *self.since_ns.get_or_insert(t_ns);
        if t_ns.saturating_sub(since) >= dwell_ns {
            self.on = condition;
            self.since_ns = None;
            return condition;
        }
        false
    }

    /// Time without data does not count towards the dwell.
    fn pause(&mut self, gap_ns: i64) {
        if let Some(s) = self.since_ns.as_mut() {
            *s = s.saturating_add(gap_ns);
        }
    }
}

/// The weights of the forgetting log-likelihoods, `sum w` and `sum w^2`, whose ratio
/// normalises the windowed statistics (see [`budget`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Weights {
    w1: f64,
    w2: f64,
    last_ns: Option<i64>,
}

impl Weights {
    fn step(&mut self, t_ns: i64, forgetting_ns: i64, sample: bool) {
        if let Some(last) = self.last_ns {
            let lambda = (-(t_ns.saturating_sub(last).max(0) as f64) / forgetting_ns as f64).exp();
            self.w1 *= lambda;
            self.w2 *= lambda * lambda;
        }
        self.last_ns = Some(t_ns);
        if sample {
            self.w1 += 1.0;
            self.w2 += 1.0;
        }
    }

    /// `sum w / sum w^2`: 1 early, about 2 after several forgetting times. Evenly
    /// spaced samples never take it above 2; uneven weights do (the samples before a
    /// long gap are discounted, the ones after it are not), and there the normaliser's
    /// assumption, the same information in every sample, fails: the first update after
    /// a gap carries far more. Capped at 2, the safe side (a 1 h clock step otherwise
    /// raised a false mismatch seconds after it).
    fn normaliser(&self) -> f64 {
        if self.w2 > 0.0 {
            (self.w1 / self.w2).min(2.0)
        } else {
            1.0
        }
    }
}

/// Health monitor of one channel.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Monitor {
    cfg: HealthConfig,
    flags: Flags,
    alarms: Alarms,
    /// Normalised windowed GLR.
    glr: f64,
    /// GLR on the cumulative log-likelihoods (since start).
    glr_since_start: f64,
    glr_armed: bool,
    weights: Weights,
    /// Time the mismatch flag rose, ns.
    mismatch_since_ns: Option<i64>,
    block_start_ns: Option<i64>,
    block_sum: f64,
    block_n: u32,
    /// `m^2` of the last completed blocks.
    blocks: VecDeque<f64>,
    nis: f64,
    above: usize,
    below: usize,
    /// Normalised edge statistic of the sides that matter, and below the box.
    edge: f64,
    below_box: f64,
    edge_dwell: Dwell,
    below_dwell: Dwell,
    last_update_ns: Option<i64>,
}

impl Monitor {
    /// A monitor with nothing seen yet.
    pub(crate) fn new(cfg: HealthConfig) -> Self {
        Self {
            cfg,
            flags: Flags::default(),
            alarms: Alarms::default(),
            glr: 0.0,
            glr_since_start: 0.0,
            glr_armed: true,
            weights: Weights::default(),
            mismatch_since_ns: None,
            block_start_ns: None,
            block_sum: 0.0,
            block_n: 0,
            blocks: VecDeque::with_capacity(cfg.nis_blocks + 1),
            nis: 0.0,
            above: 0,
            below: 0,
            edge: 0.0,
            below_box: 0.0,
            edge_dwell: Dwell::default(),
            below_dwell: Dwell::default(),
            last_update_ns: None,
        }
    }

    /// Current flags.
    pub(crate) fn flags(&self) -> Flags {
        self.flags
    }

    /// Alarms since start.
    pub(crate) fn alarms(&self) -> Alarms {
        self.alarms
    }

    /// Latest normalised windowed GLR (the mismatch flag's statistic).
    pub(crate) fn glr(&self) -> f64 {
        self.glr
    }

    /// Latest GLR since start (cumulative log-likelihoods), shown beside the windowed.
    pub(crate) fn glr_since_start(&self) -> f64 {
        self.glr_since_start
    }

    /// Latest normalised edge statistic of the sides that matter.
    pub(crate) fn edge_statistic(&self) -> f64 {
        self.edge
    }

    /// Latest block-NIS statistic T (0 until enough blocks).
    pub(crate) fn nis(&self) -> f64 {
        self.nis
    }

    #[cfg(test)]
    /// When the mismatch flag rose, ns.
    pub(crate) fn mismatch_since_ns(&self) -> Option<i64> {
        self.mismatch_since_ns
    }

    /// Stamp of the last aid update that passed the gate, ns.
    pub(crate) fn last_update_ns(&self) -> Option<i64> {
        self.last_update_ns
    }

    /// An aid update at `t_ns` with the selected cell's normalised innovation `e`, the
    /// bank's windowed GLR `glr_windowed` (`2 (max L_f - L_f,nominal)`, not yet
    /// normalised) and its GLR since start. `e = None` for a gated sample (time
    /// advances, the sample is not evidence).
    ///
    /// Only a sample that updated counts as an aid update for STALE: an aid that is
    /// gated for longer than the timeout (frozen, drifted off, or a filter stuck after a
    /// clock step) makes the channel STALE instead of leaving it at OK. Time without
    /// updates does not count towards the edge dwell.
    pub(crate) fn on_update(
        &mut self,
        t_ns: i64,
        e: Option<f64>,
        glr_windowed: f64,
        glr_since_start: f64,
    ) {
        if e.is_some() {
            if let Some(last) = self.last_update_ns {
                let gap = t_ns.saturating_sub(last);
                if gap > self.cfg.aid_timeout_ns {
                    self.edge_dwell.pause(gap);
                    self.below_dwell.pause(gap);
                }
            }
            self.last_update_ns = Some(t_ns);
            self.flags.stale = false;
        }
        self.weights.step(t_ns, self.cfg.forgetting_ns, e.is_some());
        self.glr = glr_windowed * self.weights.normaliser();
        self.glr_since_start = glr_since_start;
        let h = self.cfg.glr_threshold;
        if self.glr_armed && self.glr > h {
            self.glr_armed = false;
            self.alarms.mismatch += 1;
            if !self.flags.model_mismatch {
                self.flags.model_mismatch = true;
                self.mismatch_since_ns = Some(t_ns);
            }
        } else if !self.glr_armed && self.glr < 0.5 * h {
            self.glr_armed = true;
        }
        let start = *self.block_start_ns.get_or_insert(t_ns);
        if t_ns.saturating_sub(start) >= self.cfg.nis_block_ns {
            self.close_block();
            self.block_start_ns = Some(t_ns);
        }
        if let Some(e) = e {
            self.block_sum += e;
            self.block_n += 1;
        }
    }

    fn close_block(&mut self) {
        if self.block_n == 0 {
            return;
        }
        let m = self.block_sum / f64::from(self.block_n).sqrt();
        self.block_sum = 0.0;
        self.block_n = 0;
        if self.blocks.len() == self.cfg.nis_blocks {
            self.blocks.pop_front();
        }
        self.blocks.push_back(m * m);
        if self.blocks.len() < self.cfg.nis_blocks {
            return;
        }
        self.nis = self.blocks.iter().sum();
        if self.nis > self.cfg.nis_raise {
            self.above += 1;
        } else {
            self.above = 0;
        }
        if self.nis < self.cfg.nis_clear {
            self.below += 1;
        } else {
            self.below = 0;
        }
        if self.above >= self.cfg.nis_raise_count {
            if !self.flags.output_inconsistent {
                self.alarms.inconsistent += 1;
            }
            self.flags.output_inconsistent = true;
        } else if self.below >= self.cfg.nis_clear_count {
            self.flags.output_inconsistent = false;
        }
    }

    /// A new identification at `t_ns` with the edge test of the windowed likelihood
    /// surface (statistics not yet normalised).
    pub(crate) fn on_identify(&mut self, t_ns: i64, edge: &EdgeTest) {
        let n = self.weights.normaliser();
        let (c, dwell) = (self.cfg.edge_threshold, self.cfg.edge_persistence_ns);
        self.edge = edge.matters() * n;
        self.below_box = edge.sigma_low * n;
        if self.edge_dwell.observe(t_ns, self.edge > c, dwell) {
            self.alarms.edge += 1;
        }
        self.flags.param_at_edge = self.edge_dwell.on;
        self.below_dwell.observe(t_ns, self.below_box > c, dwell);
        self.flags.drift_below_box = self.below_dwell.on;
    }

    /// Message time has reached `t_ns`: STALE when no aid update for the timeout.
    pub fn on_time(&mut self, t_ns: i64) {
        let since = self.last_update_ns.unwrap_or(i64::MIN);
        self.flags.stale = t_ns.saturating_sub(since) > self.cfg.aid_timeout_ns;
    }
}

#[cfg(test)]
mod tests;
