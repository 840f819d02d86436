//! Health flags of one channel and their level, in `diagnostic_msgs/DiagnosticStatus`
//! terms.
//!
//! | flag | test | level |
//! |---|---|---|
//! | model mismatch (latched) | GLR `2 (max L_c - L_nominal) > 30` | WARN: the INS's drift is not its nominal model; the bank has adapted, a plain filter on the nominal model would diverge |
//! | output inconsistent | block NIS of the selected cell with hysteresis | ERROR: the estimator's own innovations are not explained by any model in the box |
//! | parameter at edge | best cell on the box boundary for longer than `edge_persistence` | WARN: the true parameter may lie outside the box |
//! | stale | no aid update (passing the gate) for longer than `aid_timeout` of message time | STALE |
//!
//! Block NIS: normalised innovations `e = nu / sqrt(S)` are summed over blocks of
//! `nis_block_length`; `m = sum e / sqrt(n)` is N(0, 1) per block for a consistent
//! filter, and `T = sum of the last k m^2` is chi-square with k dof. Summing *within*
//! a block first makes the test sensitive to the slow, correlated innovations that a
//! wrong drift model produces, which a per-sample 3-sigma count misses for an hour.
//! The flag rises after `nis_raise_count` consecutive blocks above the raise
//! threshold and clears after `nis_clear_count` consecutive blocks below the clear one.
//!
//! Time is message time (ns stamps) only.

use std::collections::VecDeque;

use crate::estimation::params::EstimatorParams;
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
    /// GLR threshold.
    pub glr_threshold: f64,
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
    /// Edge persistence, ns.
    pub edge_persistence_ns: i64,
    /// Aid timeout, ns.
    pub aid_timeout_ns: i64,
}

impl From<&EstimatorParams> for HealthConfig {
    fn from(p: &EstimatorParams) -> Self {
        Self {
            glr_threshold: p.glr_threshold,
            nis_block_ns: s_to_ns(p.nis_block_length),
            nis_blocks: p.nis_blocks,
            nis_raise: p.nis_raise_threshold,
            nis_clear: p.nis_clear_threshold,
            nis_raise_count: p.nis_raise_count,
            nis_clear_count: p.nis_clear_count,
            edge_persistence_ns: s_to_ns(p.edge_persistence),
            aid_timeout_ns: s_to_ns(p.aid_timeout),
        }
    }
}

/// The flags of one channel at a moment.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Flags {
    /// GLR above threshold at some time since start or reset (latched).
    pub model_mismatch: bool,
    /// Block NIS raised and not yet cleared.
    pub output_inconsistent: bool,
    /// Best cell on the box boundary for longer than the persistence.
    pub param_at_edge: bool,
    /// No aid update within the timeout.
    pub stale: bool,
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

/// Health monitor of one channel.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Monitor {
    cfg: HealthConfig,
    flags: Flags,
    glr: f64,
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
    edge_since_ns: Option<i64>,
    last_update_ns: Option<i64>,
}

impl Monitor {
    /// A monitor with nothing seen yet.
    pub(crate) fn new(cfg: HealthConfig) -> Self {
        Self {
            cfg,
            flags: Flags::default(),
            glr: 0.0,
            mismatch_since_ns: None,
            block_start_ns: None,
            block_sum: 0.0,
            block_n: 0,
            blocks: VecDeque::with_capacity(cfg.nis_blocks + 1),
            nis: 0.0,
            above: 0,
            below: 0,
            edge_since_ns: None,
            last_update_ns: None,
        }
    }

    /// Current flags.
    pub(crate) fn flags(&self) -> Flags {
        self.flags
    }

    /// Latest GLR statistic.
    pub(crate) fn glr(&self) -> f64 {
        self.glr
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

    #[cfg(test)]
    /// Since when the best cell has been on the boundary, ns.
    pub(crate) fn edge_since_ns(&self) -> Option<i64> {
        self.edge_since_ns
    }

    /// Stamp of the last aid update that passed the gate, ns.
    pub(crate) fn last_update_ns(&self) -> Option<i64> {
        self.last_update_ns
    }

    /// An aid update at `t_ns` with the selected cell's normalised innovation `e` and
    /// the bank's GLR statistic. `e = None` for a gated sample (time advances, the
    /// sample is not evidence).
    ///
    /// Only a sample that updated counts as an aid update for STALE: an aid that is
    /// gated for longer than the timeout (frozen, drifted off, or a filter stuck after a
    /// clock step) makes the channel STALE instead of leaving it at OK. Time without
    /// updates does not count towards the edge persistence.
    pub(crate) fn on_update(&mut self, t_ns: i64, e: Option<f64>, glr: f64) {
        if e.is_some() {
            if let (Some(last), Some(since)) = (self.last_update_ns, self.edge_since_ns.as_mut()) {
                let gap = t_ns.saturating_sub(last);
                if gap > self.cfg.aid_timeout_ns {
                    *since = since.saturating_add(gap);
                }
            }
            self.last_update_ns = Some(t_ns);
            self.flags.stale = false;
        }
        self.glr = glr;
        if glr > self.cfg.glr_threshold && !self.flags.model_mismatch {
            self.flags.model_mismatch = true;
            self.mismatch_since_ns = Some(t_ns);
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
            self.flags.output_inconsistent = true;
        } else if self.below >= self.cfg.nis_clear_count {
            self.flags.output_inconsistent = false;
        }
    }

    /// A new identification at `t_ns`: whether the best cell is on the box boundary.
    pub(crate) fn on_identify(&mut self, t_ns: i64, at_edge: bool) {
        if at_edge {
            let since = *self.edge_since_ns.get_or_insert(t_ns);
            self.flags.param_at_edge = t_ns.saturating_sub(since) > self.cfg.edge_persistence_ns;
        } else {
            self.edge_since_ns = None;
            self.flags.param_at_edge = false;
        }
    }

    /// Message time has reached `t_ns`: STALE when no aid update for the timeout.
    pub fn on_time(&mut self, t_ns: i64) {
        let since = self.last_update_ns.unwrap_or(i64::MIN);
        self.flags.stale = t_ns.saturating_sub(since) > self.cfg.aid_timeout_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> HealthConfig {
        HealthConfig::from(&EstimatorParams::default())
    }

    const S: i64 = 1_000_000_000;

    #[test]
    fn levels_follow_diagnostic_msgs() {
        assert_eq!(Level::Ok.as_u8(), 0);
        assert_eq!(Level::Warn.as_u8(), 1);
        assert_eq!(Level::Error.as_u8(), 2);
        assert_eq!(Level::Stale.as_u8(), 3);
        let mut f = Flags::default();
        assert_eq!(f.level(), Level::Ok);
        f.param_at_edge = true;
        assert_eq!(f.level(), Level::Warn);
        f.output_inconsistent = true;
        assert_eq!(f.level(), Level::Error);
        f.stale = true;
        assert_eq!(f.level(), Level::Stale);
    }

    #[test]
    fn glr_latches() {
        let mut m = Monitor::new(cfg());
        m.on_update(0, Some(0.0), 1.0);
        assert!(!m.flags().model_mismatch);
        m.on_update(S, Some(0.0), 30.5);
        assert!(m.flags().model_mismatch);
        assert_eq!(m.mismatch_since_ns(), Some(S));
        m.on_update(2 * S, Some(0.0), 0.0);
        assert!(m.flags().model_mismatch);
    }

    #[test]
    fn block_nis_raises_with_hysteresis_and_clears() {
        let mut m = Monitor::new(cfg());
        let mut t = 0;
        let mut feed = |m: &mut Monitor, e: f64, seconds: i64| {
            for _ in 0..seconds * 10 {
                m.on_update(t, Some(e), 0.0);
                t += S / 10;
            }
        };
        // White innovations: consistent.
        for k in 0..120 {
            feed(&mut m, if k % 2 == 0 { 1.0 } else { -1.0 }, 1);
        }
        assert!(!m.flags().output_inconsistent);
        // A bias of 0.3 sigma: m = 0.3 sqrt(100) = 3 per block, T = 54 > 27.86.
        feed(&mut m, 0.3, 70);
        assert!(m.flags().output_inconsistent, "T {}", m.nis());
        assert_eq!(m.flags().level(), Level::Error);
        // Back to white: needs the window to flush and then 3 quiet blocks.
        feed(&mut m, 0.0, 60);
        assert!(m.flags().output_inconsistent);
        feed(&mut m, 0.0, 40);
        assert!(!m.flags().output_inconsistent, "T {}", m.nis());
    }

    #[test]
    fn edge_needs_persistence() {
        let mut m = Monitor::new(cfg());
        m.on_identify(0, true);
        m.on_identify(599 * S, true);
        assert!(!m.flags().param_at_edge);
        m.on_identify(601 * S, true);
        assert!(m.flags().param_at_edge);
        m.on_identify(602 * S, false);
        assert!(!m.flags().param_at_edge);
    }

    #[test]
    fn stale_after_timeout_of_message_time() {
        let mut m = Monitor::new(cfg());
        m.on_update(10 * S, Some(0.0), 0.0);
        m.on_time(12 * S);
        assert!(!m.flags().stale);
        m.on_time(12 * S + 1);
        assert!(m.flags().stale);
        assert_eq!(m.flags().level(), Level::Stale);
        m.on_update(13 * S, Some(0.0), 0.0);
        assert!(!m.flags().stale);
    }

    /// An aid that is gated for longer than the timeout is no aid: STALE (it used to
    /// keep the channel OK for as long as every sample was rejected).
    #[test]
    fn gated_samples_do_not_keep_a_channel_fresh() {
        let mut m = Monitor::new(cfg());
        m.on_update(10 * S, Some(0.0), 0.0);
        for k in 1..=30 {
            let t = 10 * S + k * S / 10;
            m.on_update(t, None, 0.0);
            m.on_time(t);
        }
        assert!(m.flags().stale);
        assert_eq!(m.last_update_ns(), Some(10 * S));
        m.on_update(13 * S + 1, Some(0.0), 0.0);
        assert!(!m.flags().stale);
    }

    /// Time without updates does not count towards the edge persistence (a 10 min aid
    /// gap used to raise the edge flag at the first identification after it).
    #[test]
    fn edge_persistence_does_not_run_during_a_gap() {
        let mut m = Monitor::new(cfg());
        // Updates every second, identification at the edge every 10 s.
        let feed = |m: &mut Monitor, from: i64, to: i64| {
            for t in from..=to {
                m.on_update(t * S, Some(0.0), 0.0);
                if t % 10 == 0 {
                    m.on_identify(t * S, true);
                }
            }
        };
        feed(&mut m, 0, 100);
        // A 600 s gap, then 100 s more at the edge: 200 s of data, no flag.
        feed(&mut m, 700, 800);
        assert!(!m.flags().param_at_edge);
        assert_eq!(m.edge_since_ns(), Some(600 * S));
        feed(&mut m, 801, 1210);
        assert!(m.flags().param_at_edge);
    }
}
