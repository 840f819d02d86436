//! The estimator: two channels (east, north) fed by time-stamped INS and aid velocity
//! samples; the pure core that `replay`, the live node and `evaluate` drive.
//!
//! Sans-I/O, like a protocol state machine: [`Estimator::push`] takes one input and
//! returns what it produced ([`Event`]s); there is no clock and no I/O. All time comes
//! from sample stamps (ns), so the same inputs in the same order give the same outputs
//! bit for bit, live or from a bag.
//!
//! # Alignment
//! INS samples are kept for `ins_buffer` seconds. An aid sample waits (at most
//! `max_pending_aid` of them) until the INS has a sample at or after its stamp; the
//! INS velocity is then interpolated linearly at the aid stamp and
//! `z = V_INS - V_aid` (eq. 5) steps each channel's bank. INS samples may arrive out
//! of order as long as they are newer than the last aid already used.
//!
//! # Rejections
//! Every input that is not used is counted by reason ([`InputCounters`]) and reported as
//! an [`Event::Rejected`]: non-finite values, duplicate and backward stamps, an aid
//! outside the INS buffer or across an INS gap, a queue overflow, an innovation beyond
//! the gate. Stamps that go back by more than `time_jump_reset` (a bag looping, a
//! simulator restarting) reset the estimator, as `robot_localization` does with
//! `reset_on_time_jump`, once confirmed: the samples behind are held until they span
//! `time_jump_reset` themselves (then the reset, and they are used), and a sample on
//! the old timeline before that makes them late messages, rejected as backwards: one
//! delayed message never wipes the identification. Aid gaps are predicted across; past `aid_timeout` the channel
//! is STALE (samples beyond the gate do not count as updates). Memory is bounded
//! whatever the input: the INS buffer by time and count, the aid queue by count.

use std::collections::VecDeque;

use nalgebra::{Matrix4, Vector4};

use crate::bank::{Bank, BankConfig, BankStep, Identification, log_grid};
use crate::health::{Flags, HealthConfig, Level, Monitor};
use crate::kalman::Innovation;
use crate::model::{GyroModel, LoopModel};
use crate::params::{EstimatorParams, Frame};
use crate::units::{DEG_PER_HOUR, ns_to_s, s_to_ns};

/// An aid gap longer than this (one day, ns) is not predicted across: the filters
/// restart, counted as a reset.
pub const MAX_PREDICTION_NS: i64 = 86_400_000_000_000;

/// A backward jump is confirmed when the samples behind the newest stamp span
/// `time_jump_reset` of their own time, or when this many have come in a row.
pub const MAX_JUMP_HOLD: usize = 1024;

/// Largest number of INS samples buffered, whatever their stamps (a 2 s buffer at
/// 1 kHz is 2000).
pub const MAX_INS_SAMPLES: usize = 8192;

/// A velocity sample from the INS or the aid.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct VelocitySample {
    /// Stamp, ns (ROS time).
    pub stamp_ns: i64,
    /// Velocity in `frame`, m/s.
    pub velocity: [f64; 3],
    /// Frame of `velocity`.
    pub frame: Frame,
    /// Variances of the two horizontal components in `frame` order ((m/s)^2), when the
    /// message carried a covariance.
    pub variance: Option<[f64; 2]>,
}

impl VelocitySample {
    /// East and north components, m/s.
    pub fn east_north(&self) -> [f64; 2] {
        match self.frame {
            Frame::Enu => [self.velocity[0], self.velocity[1]],
            Frame::Ned => [self.velocity[1], self.velocity[0]],
        }
    }

    /// East and north variances when valid (finite, positive), (m/s)^2.
    pub fn east_north_variance(&self) -> Option<[f64; 2]> {
        let v = self.variance?;
        let v = match self.frame {
            Frame::Enu => v,
            Frame::Ned => [v[1], v[0]],
        };
        v.iter().all(|x| x.is_finite() && *x > 0.0).then_some(v)
    }
}

/// Which input a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The INS velocity.
    Ins,
    /// The aid velocity.
    Aid,
}

/// An input to the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// INS velocity.
    Ins(VelocitySample),
    /// Aid velocity.
    Aid(VelocitySample),
}

impl Input {
    /// The sample's stamp, ns.
    #[must_use]
    pub fn stamp_ns(&self) -> i64 {
        match self {
            Input::Ins(s) | Input::Aid(s) => s.stamp_ns,
        }
    }
}

/// Why an input was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// A velocity or stamp is NaN, infinite or out of range.
    #[error("non-finite or out-of-range value")]
    NonFinite,
    /// The same stamp was seen already.
    #[error("duplicate stamp")]
    Duplicate,
    /// The stamp is older than what was already used, by less than the reset jump.
    #[error("stamp goes backwards")]
    Backwards,
    /// The aid stamp is older than the INS buffer (or was dropped by a reset).
    #[error("aid stamp outside the INS buffer")]
    OutOfBuffer,
    /// The INS samples around the aid stamp are further apart than `ins_max_gap`.
    #[error("INS gap around the aid stamp")]
    InsGap,
    /// The innovation exceeds the gate.
    #[error("innovation beyond the gate")]
    Outlier,
    /// The aid queue was full; the oldest waiting aid was dropped.
    #[error("aid queue overflow")]
    Overflow,
    /// The message could not be decoded (counted by the adapters).
    #[error("message does not decode")]
    DecodeError,
}

/// Accepted and rejected counts of one input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct InputCount {
    /// Samples used.
    pub accepted: u64,
    /// Non-finite values.
    pub non_finite: u64,
    /// Duplicate stamps.
    pub duplicate: u64,
    /// Backward stamps.
    pub backwards: u64,
    /// Outside the INS buffer.
    pub out_of_buffer: u64,
    /// Across an INS gap.
    pub ins_gap: u64,
    /// Beyond the innovation gate.
    pub outlier: u64,
    /// Dropped from a full queue.
    pub overflow: u64,
    /// Undecodable messages.
    pub decode_error: u64,
}

impl InputCount {
    /// Counts one rejection.
    pub fn reject(&mut self, reason: RejectReason) {
        *match reason {
            RejectReason::NonFinite => &mut self.non_finite,
            RejectReason::Duplicate => &mut self.duplicate,
            RejectReason::Backwards => &mut self.backwards,
            RejectReason::OutOfBuffer => &mut self.out_of_buffer,
            RejectReason::InsGap => &mut self.ins_gap,
            RejectReason::Outlier => &mut self.outlier,
            RejectReason::Overflow => &mut self.overflow,
            RejectReason::DecodeError => &mut self.decode_error,
        } += 1;
    }

    /// Rejection counts by reason, with a human-readable name each.
    pub fn by_reason(&self) -> [(&'static str, u64); 8] {
        [
            ("non-finite", self.non_finite),
            ("duplicate", self.duplicate),
            ("backwards", self.backwards),
            ("out of buffer", self.out_of_buffer),
            ("INS gap", self.ins_gap),
            ("outlier", self.outlier),
            ("overflow", self.overflow),
            ("decode error", self.decode_error),
        ]
    }

    /// All rejections.
    pub fn rejected(&self) -> u64 {
        self.non_finite
            + self.duplicate
            + self.backwards
            + self.out_of_buffer
            + self.ins_gap
            + self.outlier
            + self.overflow
            + self.decode_error
    }
}

/// Counts of both inputs since start (kept across resets).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct InputCounters {
    /// INS input.
    pub ins: InputCount,
    /// Aid input.
    pub aid: InputCount,
    /// Resets on a backward time jump.
    pub resets: u64,
    /// Aid gaps longer than `aid_timeout` predicted across.
    pub gaps: u64,
}

impl InputCounters {
    /// The count of `source`.
    pub fn of(&mut self, source: Source) -> &mut InputCount {
        match source {
            Source::Ins => &mut self.ins,
            Source::Aid => &mut self.aid,
        }
    }
}

/// Channel names.
pub const AXES: [&str; 2] = ["east", "north"];

/// What one channel reports at an aid update (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ChannelOutput {
    /// Mixture state `[dV m/s, delta rad, da m/s^2, dw rad/s]`.
    pub state: [f64; 4],
    /// Mixture covariance, row-major, SI.
    pub covariance: [f64; 16],
    /// Observation `z = V_INS - V_aid` used, m/s.
    pub observation: f64,
    /// Observation noise variance used, (m/s)^2.
    pub observation_variance: f64,
    /// Innovation of the selected cell, m/s.
    pub innovation: f64,
    /// Its predicted SD sqrt(S), m/s.
    pub innovation_sigma: f64,
    /// The sample passed the gate and updated the bank.
    pub updated: bool,
    /// Identified model and interval.
    pub identification: Identification,
    /// The nominal (a-priori) model.
    pub nominal_tau: f64,
    /// The nominal sigma, rad/s.
    pub nominal_sigma: f64,
    /// GLR statistic.
    pub glr: f64,
    /// Block-NIS statistic.
    pub nis_block: f64,
    /// Flags.
    pub flags: Flags,
    /// Level.
    pub level: Level,
}

impl ChannelOutput {
    /// The state as a vector.
    pub fn state_vector(&self) -> Vector4<f64> {
        Vector4::from_column_slice(&self.state)
    }

    /// The covariance as a matrix.
    pub fn covariance_matrix(&self) -> Matrix4<f64> {
        Matrix4::from_row_slice(&self.covariance)
    }

    /// Human-readable reason for the level.
    pub fn reason(&self, thresholds: &Thresholds) -> String {
        let id = &self.identification;
        let mut parts = Vec::new();
        if self.flags.stale {
            parts.push(format!(
                "no aid update for more than {:.1} s",
                thresholds.aid_timeout
            ));
        }
        if self.flags.output_inconsistent {
            parts.push(format!(
                "output inconsistent: block NIS {:.1} > {:.2}",
                self.nis_block, thresholds.nis_raise
            ));
        }
        if self.flags.model_mismatch {
            parts.push(format!(
                "gyro drift differs from the nominal model (GLR {:.1} > {:.1}): identified sigma_w {:.3} deg/h [{:.3}, {:.3}], tau_w {:.0} s [{:.0}, {:.0}] vs nominal {:.3} deg/h, {:.0} s",
                self.glr,
                thresholds.glr,
                id.sigma / DEG_PER_HOUR,
                id.sigma_lo / DEG_PER_HOUR,
                id.sigma_hi / DEG_PER_HOUR,
                id.tau,
                id.tau_lo,
                id.tau_hi,
                self.nominal_sigma / DEG_PER_HOUR,
                self.nominal_tau,
            ));
        }
        if self.flags.param_at_edge {
            parts.push(format!(
                "identified model at the edge of the box (sigma_w {:.3} deg/h, tau_w {:.0} s): the truth may lie outside it",
                id.sigma / DEG_PER_HOUR,
                id.tau
            ));
        }
        if parts.is_empty() {
            "consistent with the nominal gyro model".into()
        } else {
            parts.join("; ")
        }
    }
}

/// Thresholds quoted in reasons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// s.
    pub aid_timeout: f64,
    /// GLR threshold.
    pub glr: f64,
    /// Block-NIS raise threshold.
    pub nis_raise: f64,
}

/// Both channels at one aid update.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Update {
    /// Aid stamp, ns.
    pub stamp_ns: i64,
    /// East, north.
    pub channels: [ChannelOutput; 2],
    /// Worst channel level.
    pub level: Level,
    /// Counters at this update.
    pub counters: InputCounters,
}

/// Something the estimator produced.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// An aid sample was processed.
    Update(Box<Update>),
    /// An input was not used.
    Rejected {
        /// Which input.
        source: Source,
        /// Its stamp, ns.
        stamp_ns: i64,
        /// Why.
        reason: RejectReason,
    },
    /// A channel's level changed (`channel` 0 east, 1 north).
    LevelChanged {
        /// Message time of the change, ns.
        stamp_ns: i64,
        /// Channel index.
        channel: usize,
        /// Previous level.
        from: Level,
        /// New level.
        to: Level,
        /// Why, in words.
        reason: String,
    },
    /// A backward time jump reset the estimator.
    Reset {
        /// Stamp that caused it, ns.
        stamp_ns: i64,
        /// How far back it jumped, s.
        jump_s: f64,
    },
}

/// The channels' banks: one bank with a column per channel while the channels see
/// the same steps and noise (they share the covariance tracks, half the cost), one
/// bank each once they do not.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one value per estimator; boxing would cost a hop per step
enum Banks {
    Shared(Box<Bank>),
    Split(Box<[Bank; 2]>),
}

impl Banks {
    fn new(cfg: &BankConfig) -> Self {
        Banks::Shared(Box::new(Bank::with_columns(cfg.clone(), 2)))
    }

    fn get(&self, k: usize) -> (&Bank, usize) {
        match self {
            Banks::Shared(b) => (b, k),
            Banks::Split(bs) => (&bs[k], 0),
        }
    }

    fn split(&mut self) {
        if let Banks::Shared(b) = self {
            let mut v = b.split().into_iter();
            if let (Some(e), Some(n)) = (v.next(), v.next()) {
                *self = Banks::Split(Box::new([e, n]));
            }
        }
    }

    /// Steps both channels; per channel the selected innovation and whether it updated.
    fn step(&mut self, dt_ns: i64, z: [f64; 2], r: [f64; 2], gate: f64) -> [(Innovation, bool); 2] {
        if let Banks::Shared(b) = self
            && r[0].to_bits() == r[1].to_bits()
        {
            match b.step(dt_ns, &z, r[0], gate) {
                Ok(BankStep::Updated { selected }) => {
                    return [(selected[0], true), (selected[1], true)];
                }
                Ok(BankStep::Gated { selected }) => {
                    return [(selected[0], false), (selected[1], false)];
                }
                Ok(BankStep::NeedsSplit) | Err(_) => {}
            }
        }
        self.split();
        let missing = (
            Innovation {
                nu: f64::NAN,
                s: f64::NAN,
            },
            false,
        );
        let Banks::Split(bs) = self else {
            return [missing; 2];
        };
        std::array::from_fn(|k| match bs[k].step(dt_ns, &z[k..=k], r[k], gate) {
            Ok(BankStep::Updated { selected }) => (selected[0], true),
            Ok(BankStep::Gated { selected }) => (selected[0], false),
            Ok(BankStep::NeedsSplit) | Err(_) => missing,
        })
    }

    fn renormalise(&mut self) {
        match self {
            Banks::Shared(b) => b.renormalise(),
            Banks::Split(bs) => bs.iter_mut().for_each(Bank::renormalise),
        }
    }
}

#[derive(Debug, Clone)]
struct Channel {
    monitor: Monitor,
    ident: Identification,
    level: Level,
    /// First message time seen, ns: STALE before any update counts from here.
    first_seen_ns: Option<i64>,
}

/// The two-channel estimator.
#[derive(Debug, Clone)]
pub struct Estimator {
    params: EstimatorParams,
    bank_cfg: BankConfig,
    health_cfg: HealthConfig,
    banks: Banks,
    channels: [Channel; 2],
    ins: VecDeque<(i64, [f64; 2])>,
    pending: VecDeque<VelocitySample>,
    /// Samples more than `time_jump_reset` behind the newest stamp, held until the jump
    /// is confirmed (a loop: reset, then they are used) or refuted (a late message:
    /// rejected as backwards). At most [`MAX_JUMP_HOLD`].
    held: Vec<Input>,
    last_aid_ns: Option<i64>,
    newest_ns: Option<i64>,
    next_identify_ns: i64,
    counters: InputCounters,
    ins_buffer_ns: i64,
    ins_max_gap_ns: i64,
    time_jump_ns: i64,
    aid_timeout_ns: i64,
    identify_ns: i64,
    default_r: f64,
}

impl Estimator {
    /// An estimator with validated parameters (see [`EstimatorParams::validate`]).
    pub fn new(params: &EstimatorParams) -> Self {
        let bank_cfg = BankConfig {
            model: LoopModel {
                gravity: params.gravity,
                earth_radius: params.earth_radius,
                accel_sigma: params.accel_sigma,
                accel_tau: params.accel_tau,
            },
            nominal: GyroModel {
                tau: params.tau_w_nominal,
                sigma: params.sigma_w_nominal,
            },
            taus: log_grid(params.tau_w_min, params.tau_w_max, params.tau_w_cells),
            sigmas: log_grid(params.sigma_w_min, params.sigma_w_max, params.sigma_w_cells),
            initial_velocity_sigma: params.initial_velocity_sigma,
            initial_tilt_sigma: params.initial_tilt_sigma,
            forgetting_time: params.forgetting_time,
            interval_chi2: params.interval_chi2,
            gain_freeze_tolerance: params.gain_freeze_tolerance,
            weight_floor: params.weight_floor,
        };
        let health_cfg = HealthConfig::from(params);
        let banks = Banks::new(&bank_cfg);
        let channel = Channel::new(&banks, health_cfg);
        Self {
            channels: [channel.clone(), channel],
            banks,
            bank_cfg,
            health_cfg,
            ins: VecDeque::new(),
            pending: VecDeque::new(),
            held: Vec::new(),
            last_aid_ns: None,
            newest_ns: None,
            next_identify_ns: i64::MIN,
            counters: InputCounters::default(),
            ins_buffer_ns: s_to_ns(params.ins_buffer),
            ins_max_gap_ns: s_to_ns(params.ins_max_gap),
            time_jump_ns: s_to_ns(params.time_jump_reset),
            aid_timeout_ns: s_to_ns(params.aid_timeout),
            identify_ns: s_to_ns(params.identify_period),
            default_r: params.aid_velocity_sigma * params.aid_velocity_sigma,
            params: params.clone(),
        }
    }

    /// The parameters.
    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }

    /// Counters since start.
    pub fn counters(&self) -> &InputCounters {
        &self.counters
    }

    /// Thresholds quoted in reasons.
    pub fn thresholds(&self) -> Thresholds {
        Thresholds {
            aid_timeout: self.params.aid_timeout,
            glr: self.params.glr_threshold,
            nis_raise: self.params.nis_raise_threshold,
        }
    }

    /// Cells of channel `i` (0 east, 1 north) that run on a frozen gain.
    pub fn frozen_cells(&self, i: usize) -> usize {
        self.banks.get(i).0.frozen_cells()
    }

    /// Whether the channels still share their covariance tracks.
    pub fn channels_share_covariance(&self) -> bool {
        matches!(self.banks, Banks::Shared(_))
    }

    /// Current level of channel `i`.
    pub fn channel_level(&self, i: usize) -> Level {
        self.channels[i].level
    }

    /// Worst level over the channels.
    pub fn level(&self) -> Level {
        self.channels[0].level.max(self.channels[1].level)
    }

    /// Samples held: INS buffer and aid queue lengths.
    pub fn buffered(&self) -> (usize, usize) {
        (self.ins.len(), self.pending.len())
    }

    /// Inputs taken but not yet accepted or rejected: `(INS, aid)`. Aid samples waiting
    /// for their INS partner, and samples behind a suspected backward jump.
    pub fn waiting(&self) -> (usize, usize) {
        let held_aid = self
            .held
            .iter()
            .filter(|i| matches!(i, Input::Aid(_)))
            .count();
        (self.held.len() - held_aid, self.pending.len() + held_aid)
    }

    /// Counts an input that an adapter could not decode.
    pub fn count_decode_error(&mut self, source: Source) {
        self.counters.of(source).reject(RejectReason::DecodeError);
    }

    /// Takes one input; returns what it produced, in order.
    pub fn push(&mut self, input: Input) -> Vec<Event> {
        let mut out = Vec::new();
        self.push_into(input, &mut out);
        out
    }

    fn push_into(&mut self, input: Input, out: &mut Vec<Event>) {
        match input {
            Input::Ins(s) => self.push_ins(s, out),
            Input::Aid(s) => self.push_aid(s, out),
        }
    }

    /// Message time has reached `now_ns` without input (the live node's timer, in the
    /// node's stamp time base): channels whose aid is older than `aid_timeout` go STALE.
    pub fn tick(&mut self, now_ns: i64) -> Vec<Event> {
        let mut out = Vec::new();
        self.advance_time(now_ns, &mut out);
        out
    }

    fn reject(
        &mut self,
        out: &mut Vec<Event>,
        source: Source,
        stamp_ns: i64,
        reason: RejectReason,
    ) {
        self.counters.of(source).reject(reason);
        out.push(Event::Rejected {
            source,
            stamp_ns,
            reason,
        });
    }

    /// Screens a sample against the newest stamp `reference`: true when the caller goes
    /// on with it, false when it was taken here.
    ///
    /// A sample more than `time_jump_reset` behind is either late (one delayed message,
    /// a short backlog) or the start of a new timeline (a bag looping, a simulator
    /// restarting). One late message must not wipe hours of identification, so such
    /// samples are held: when the held ones span `time_jump_reset` of their own time (or
    /// [`MAX_JUMP_HOLD`] of them came in a row) the jump is confirmed, the estimator
    /// resets, as `robot_localization` does with `reset_on_time_jump`, and the held
    /// samples are used in the new timeline; a sample on the old timeline refutes it and
    /// the held ones are rejected as `backwards`.
    fn screen_jump(&mut self, input: Input, reference: Option<i64>, out: &mut Vec<Event>) -> bool {
        let stamp_ns = input.stamp_ns();
        let behind = reference.is_some_and(|r| stamp_ns < r.saturating_sub(self.time_jump_ns));
        if !behind {
            for late in std::mem::take(&mut self.held) {
                let (source, t) = match late {
                    Input::Ins(s) => (Source::Ins, s.stamp_ns),
                    Input::Aid(s) => (Source::Aid, s.stamp_ns),
                };
                self.reject(out, source, t, RejectReason::Backwards);
            }
            return true;
        }
        self.held.push(input);
        let (lo, hi) = self
            .held
            .iter()
            .map(Input::stamp_ns)
            .fold((i64::MAX, i64::MIN), |(lo, hi), t| (lo.min(t), hi.max(t)));
        if hi.saturating_sub(lo) < self.time_jump_ns && self.held.len() < MAX_JUMP_HOLD {
            return false;
        }
        let held = std::mem::take(&mut self.held);
        let first = held[0].stamp_ns();
        let reported = self.levels();
        self.reset();
        self.counters.resets += 1;
        out.push(Event::Reset {
            stamp_ns: first,
            jump_s: ns_to_s(reference.unwrap_or(first).saturating_sub(first)),
        });
        self.report_fresh_levels(first, reported, out);
        for i in held {
            self.push_into(i, out);
        }
        false
    }

    fn levels(&self) -> [Level; 2] {
        self.channels.each_ref().map(|c| c.level)
    }

    /// After a reset or restart the fresh channels are at OK: report the change from
    /// the levels reported before, so that the level changes stay complete (a STALE
    /// before a restart used to be the last change ever reported).
    fn report_fresh_levels(&mut self, t: i64, reported: [Level; 2], out: &mut Vec<Event>) {
        let thresholds = self.thresholds();
        let nan = Innovation {
            nu: f64::NAN,
            s: f64::NAN,
        };
        for (k, from) in reported.into_iter().enumerate() {
            let ch = &self.channels[k];
            if from != ch.level {
                let o = ch.output(self.banks.get(k), f64::NAN, f64::NAN, nan, false);
                out.push(Event::LevelChanged {
                    stamp_ns: t,
                    channel: k,
                    from,
                    to: ch.level,
                    reason: o.reason(&thresholds),
                });
            }
        }
    }

    /// Back to the initial state (counters kept). Aid samples still waiting are dropped
    /// and counted as `out_of_buffer`, so every input stays counted.
    pub fn reset(&mut self) {
        self.counters.aid.out_of_buffer += self.pending.len() as u64;
        for i in std::mem::take(&mut self.held) {
            match i {
                Input::Ins(_) => self.counters.ins.out_of_buffer += 1,
                Input::Aid(_) => self.counters.aid.out_of_buffer += 1,
            }
        }
        self.restart_filters();
        self.ins.clear();
        self.pending.clear();
        self.newest_ns = None;
    }

    /// Fresh banks and monitors; the buffers stay.
    fn restart_filters(&mut self) {
        self.banks = Banks::new(&self.bank_cfg);
        let channel = Channel::new(&self.banks, self.health_cfg);
        self.channels = [channel.clone(), channel];
        self.last_aid_ns = None;
        self.next_identify_ns = i64::MIN;
    }

    fn push_ins(&mut self, s: VelocitySample, out: &mut Vec<Event>) {
        let t = s.stamp_ns;
        if !s
            .velocity
            .iter()
            .all(|v| v.is_finite() && v.abs() < crate::bank::MAX_OBSERVATION)
        {
            return self.reject(out, Source::Ins, t, RejectReason::NonFinite);
        }
        let newest_ins = self.ins.back().map(|e| e.0);
        if !self.screen_jump(Input::Ins(s), newest_ins.max(self.last_aid_ns), out) {
            return;
        }
        let v = s.east_north();
        match self.ins.back() {
            Some(&(last, _)) if t == last => {
                return self.reject(out, Source::Ins, t, RejectReason::Duplicate);
            }
            Some(&(last, _)) if t < last => {
                if self.last_aid_ns.is_some_and(|a| t <= a) {
                    return self.reject(out, Source::Ins, t, RejectReason::Backwards);
                }
                match self.ins.binary_search_by_key(&t, |e| e.0) {
                    Ok(_) => return self.reject(out, Source::Ins, t, RejectReason::Duplicate),
                    Err(i) => self.ins.insert(i, (t, v)),
                }
            }
            _ => self.ins.push_back((t, v)),
        }
        self.counters.ins.accepted += 1;
        self.trim_ins();
        self.process_pending(out);
        self.advance_time(t, out);
    }

    fn trim_ins(&mut self) {
        let Some(&(newest, _)) = self.ins.back() else {
            return;
        };
        // Keep one sample older than the window so an aid at its start can still be
        // interpolated.
        while self.ins.len() > 2 && self.ins[1].0 < newest.saturating_sub(self.ins_buffer_ns) {
            self.ins.pop_front();
        }
        while self.ins.len() > MAX_INS_SAMPLES {
            self.ins.pop_front();
        }
    }

    fn push_aid(&mut self, s: VelocitySample, out: &mut Vec<Event>) {
        let t = s.stamp_ns;
        if !s
            .velocity
            .iter()
            .all(|v| v.is_finite() && v.abs() < crate::bank::MAX_OBSERVATION)
        {
            return self.reject(out, Source::Aid, t, RejectReason::NonFinite);
        }
        let newest_aid = self
            .pending
            .back()
            .map(|p| p.stamp_ns)
            .max(self.last_aid_ns);
        if !self.screen_jump(Input::Aid(s), newest_aid, out) {
            return;
        }
        if let Some(last) = self.last_aid_ns {
            if t == last {
                return self.reject(out, Source::Aid, t, RejectReason::Duplicate);
            }
            if t < last {
                return self.reject(out, Source::Aid, t, RejectReason::Backwards);
            }
        }
        match self.pending.binary_search_by_key(&t, |p| p.stamp_ns) {
            Ok(_) => return self.reject(out, Source::Aid, t, RejectReason::Duplicate),
            Err(i) => self.pending.insert(i, s),
        }
        if self.pending.len() > self.params.max_pending_aid
            && let Some(old) = self.pending.pop_front()
        {
            self.reject(out, Source::Aid, old.stamp_ns, RejectReason::Overflow);
        }
        self.process_pending(out);
        self.advance_time(t, out);
    }

    fn process_pending(&mut self, out: &mut Vec<Event>) {
        while let Some(&aid) = self.pending.front() {
            let t = aid.stamp_ns;
            let (Some(&(first, _)), Some(&(newest, _))) = (self.ins.front(), self.ins.back())
            else {
                return;
            };
            if newest < t {
                return;
            }
            self.pending.pop_front();
            if t < first {
                self.reject(out, Source::Aid, t, RejectReason::OutOfBuffer);
                continue;
            }
            let Some(v_ins) = self.interpolate(t) else {
                self.reject(out, Source::Aid, t, RejectReason::InsGap);
                continue;
            };
            self.update(aid, v_ins, out);
        }
    }

    /// INS east/north velocity at `t` (within the buffer), or None across a gap.
    fn interpolate(&self, t: i64) -> Option<[f64; 2]> {
        let i = match self.ins.binary_search_by_key(&t, |e| e.0) {
            Ok(i) => return Some(self.ins[i].1),
            Err(i) => i,
        };
        let (t0, v0) = self.ins[i - 1];
        let (t1, v1) = self.ins[i];
        if t1.saturating_sub(t0) > self.ins_max_gap_ns {
            return None;
        }
        // Both differences fit: t0 < t < t1 and t1 - t0 <= ins_max_gap.
        let a = (t - t0) as f64 / (t1 - t0) as f64;
        Some([v0[0] + a * (v1[0] - v0[0]), v0[1] + a * (v1[1] - v0[1])])
    }

    fn update(&mut self, aid: VelocitySample, v_ins: [f64; 2], out: &mut Vec<Event>) {
        let t = aid.stamp_ns;
        let mut dt_ns = self.last_aid_ns.map_or(0, |l| t.saturating_sub(l));
        if dt_ns > MAX_PREDICTION_NS {
            // Not a gap but another flight (or a clock set by years): start afresh
            // rather than predict the error model across it. The INS buffer stays.
            let reported = self.levels();
            self.restart_filters();
            self.counters.resets += 1;
            out.push(Event::Reset {
                stamp_ns: t,
                jump_s: -ns_to_s(dt_ns),
            });
            self.report_fresh_levels(t, reported, out);
            dt_ns = 0;
        } else if dt_ns > self.aid_timeout_ns {
            self.counters.gaps += 1;
        }
        let v_aid = aid.east_north();
        let r = aid.east_north_variance().unwrap_or([self.default_r; 2]);
        let identify = t >= self.next_identify_ns;
        let z = [v_ins[0] - v_aid[0], v_ins[1] - v_aid[1]];
        let results = self.banks.step(dt_ns, z, r, self.params.innovation_gate);
        if identify {
            self.banks.renormalise();
        }
        let mut gated = false;
        for (k, ch) in self.channels.iter_mut().enumerate() {
            let (selected, updated) = results[k];
            gated |= !updated;
            let (bank, c) = self.banks.get(k);
            ch.monitor
                .on_update(t, updated.then(|| selected.normalised()), bank.glr(c));
            if identify {
                ch.ident = bank.identify(c);
                ch.monitor.on_identify(t, ch.ident.at_edge);
            }
        }
        if identify {
            self.next_identify_ns = t.saturating_add(self.identify_ns);
        }
        self.last_aid_ns = Some(t);
        if gated {
            self.reject(out, Source::Aid, t, RejectReason::Outlier);
        } else {
            self.counters.aid.accepted += 1;
        }
        let channels = std::array::from_fn(|k| {
            let (sel, updated) = results[k];
            self.channels[k].output(self.banks.get(k), z[k], r[k], sel, updated)
        });
        self.emit_level_changes(t, &channels, out);
        out.push(Event::Update(Box::new(Update {
            stamp_ns: t,
            level: channels[0].level.max(channels[1].level),
            channels,
            counters: self.counters,
        })));
    }

    fn advance_time(&mut self, t: i64, out: &mut Vec<Event>) {
        if self.newest_ns.is_some_and(|n| n >= t) {
            return;
        }
        self.newest_ns = Some(t);
        let thresholds = self.thresholds();
        for (k, ch) in self.channels.iter_mut().enumerate() {
            if ch.monitor.last_update_ns().is_none() && ch.level != Level::Stale {
                // Nothing processed yet: STALE only once the timeout has passed since
                // the first input.
                let first = *ch.first_seen_ns.get_or_insert(t);
                if t.saturating_sub(first) <= self.aid_timeout_ns {
                    continue;
                }
            }
            ch.monitor.on_time(t);
            let level = ch.monitor.flags().level();
            if level != ch.level {
                let from = ch.level;
                ch.level = level;
                let o = ch.output(
                    self.banks.get(k),
                    f64::NAN,
                    f64::NAN,
                    Innovation {
                        nu: f64::NAN,
                        s: f64::NAN,
                    },
                    false,
                );
                out.push(Event::LevelChanged {
                    stamp_ns: t,
                    channel: k,
                    from,
                    to: level,
                    reason: o.reason(&thresholds),
                });
            }
        }
    }

    fn emit_level_changes(&mut self, t: i64, channels: &[ChannelOutput; 2], out: &mut Vec<Event>) {
        let thresholds = self.thresholds();
        for (k, o) in channels.iter().enumerate() {
            let ch = &mut self.channels[k];
            if o.level != ch.level {
                out.push(Event::LevelChanged {
                    stamp_ns: t,
                    channel: k,
                    from: ch.level,
                    to: o.level,
                    reason: o.reason(&thresholds),
                });
                ch.level = o.level;
            }
        }
    }
}

impl Channel {
    fn new(banks: &Banks, health_cfg: HealthConfig) -> Self {
        let (bank, c) = banks.get(0);
        let ident = bank.identify(c);
        Self {
            monitor: Monitor::new(health_cfg),
            ident,
            level: Level::Ok,
            first_seen_ns: None,
        }
    }

    fn output(
        &self,
        (bank, c): (&Bank, usize),
        z: f64,
        r: f64,
        sel: Innovation,
        updated: bool,
    ) -> ChannelOutput {
        let (x, p) = bank.mixture(c);
        let flags = self.monitor.flags();
        let nominal = bank.config().nominal;
        let mut covariance = [0.0; 16];
        for i in 0..4 {
            for j in 0..4 {
                covariance[i * 4 + j] = p[(i, j)];
            }
        }
        ChannelOutput {
            state: [x[0], x[1], x[2], x[3]],
            covariance,
            observation: z,
            observation_variance: r,
            innovation: sel.nu,
            innovation_sigma: sel.s.sqrt(),
            updated,
            identification: self.ident,
            nominal_tau: nominal.tau,
            nominal_sigma: nominal.sigma,
            glr: self.monitor.glr(),
            nis_block: self.monitor.nis(),
            flags,
            level: flags.level(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;
    const T0: i64 = 1_000_000_000_000;

    fn sample(stamp_ns: i64, v: [f64; 3]) -> VelocitySample {
        VelocitySample {
            stamp_ns,
            velocity: v,
            frame: Frame::Enu,
            variance: None,
        }
    }

    fn ins(t: i64, v: [f64; 3]) -> Input {
        Input::Ins(sample(t, v))
    }

    fn aid(t: i64, v: [f64; 3]) -> Input {
        Input::Aid(sample(t, v))
    }

    fn updates(events: &[Event]) -> Vec<&Update> {
        events
            .iter()
            .filter_map(|e| match e {
                Event::Update(u) => Some(&**u),
                _ => None,
            })
            .collect()
    }

    fn rejections(events: &[Event]) -> Vec<(Source, RejectReason)> {
        events
            .iter()
            .filter_map(|e| match e {
                Event::Rejected { source, reason, .. } => Some((*source, *reason)),
                _ => None,
            })
            .collect()
    }

    /// Feeds INS at 50 Hz and aid at 10 Hz for `seconds` from `start`; returns events.
    fn feed(est: &mut Estimator, start: i64, seconds: i64) -> Vec<Event> {
        let mut out = Vec::new();
        for k in 0..seconds * 50 {
            let t = start + k * 20 * MS;
            out.extend(est.push(ins(t, [100.0, 50.0, 1.0])));
            if k % 5 == 0 {
                out.extend(est.push(aid(t, [100.0, 50.0, 1.0])));
            }
        }
        out
    }

    #[test]
    fn aligned_inputs_update_at_every_aid_sample() {
        let mut est = Estimator::new(&EstimatorParams::default());
        let ev = feed(&mut est, T0, 10);
        let u = updates(&ev);
        assert_eq!(u.len(), 100);
        assert!(rejections(&ev).is_empty());
        assert_eq!(est.counters().ins.accepted, 500);
        assert_eq!(est.counters().aid.accepted, 100);
        assert!(u.iter().all(|u| u.level == Level::Ok));
        assert!(u.iter().all(|u| u.channels[0].observation == 0.0));
    }

    #[test]
    fn ins_is_interpolated_at_the_aid_stamp() {
        let mut est = Estimator::new(&EstimatorParams::default());
        est.push(ins(T0, [10.0, 20.0, 0.0]));
        // The aid waits until the INS covers its stamp.
        assert!(updates(&est.push(aid(T0 + 5 * MS, [10.0, 20.0, 0.0]))).is_empty());
        let ev = est.push(ins(T0 + 20 * MS, [12.0, 24.0, 0.0]));
        let u = updates(&ev);
        assert_eq!(u.len(), 1);
        // 1/4 of the way: 10.5 and 21.
        assert!((u[0].channels[0].observation - 0.5).abs() < 1e-12);
        assert!((u[0].channels[1].observation - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ned_input_is_converted_to_enu() {
        let s = VelocitySample {
            stamp_ns: 0,
            velocity: [1.0, 2.0, 3.0],
            frame: Frame::Ned,
            variance: Some([0.04, 0.09]),
        };
        assert_eq!(s.east_north(), [2.0, 1.0]);
        assert_eq!(s.east_north_variance(), Some([0.09, 0.04]));
        let bad = VelocitySample {
            variance: Some([-1.0, 0.1]),
            ..s
        };
        assert_eq!(bad.east_north_variance(), None);
    }

    #[test]
    fn a_valid_input_covariance_is_the_aid_noise() {
        let mut est = Estimator::new(&EstimatorParams::default());
        est.push(ins(T0, [0.0; 3]));
        let ev = est.push(Input::Aid(VelocitySample {
            variance: Some([0.25, 0.04]),
            ..sample(T0, [0.0; 3])
        }));
        let u = updates(&ev);
        assert_eq!(u[0].channels[0].observation_variance, 0.25);
        assert_eq!(u[0].channels[1].observation_variance, 0.04);
        // Different noise per channel: the channels stop sharing covariances.
        assert!(!est.channels_share_covariance());
        let ev = est.push(aid(T0 + 100 * MS, [0.0; 3]));
        assert!(updates(&ev).is_empty(), "waits for INS");
    }

    #[test]
    fn every_rejection_reason_is_counted_and_reported() {
        let p = EstimatorParams {
            max_pending_aid: 4,
            ..EstimatorParams::default()
        };
        let mut est = Estimator::new(&p);
        feed(&mut est, T0, 2);
        let t = T0 + 2000 * MS;
        let check = |ev: Vec<Event>, want: (Source, RejectReason)| {
            assert_eq!(rejections(&ev), vec![want]);
        };
        // Non-finite values, either input.
        check(
            est.push(ins(t, [f64::NAN, 0.0, 0.0])),
            (Source::Ins, RejectReason::NonFinite),
        );
        check(
            est.push(aid(t, [0.0, f64::INFINITY, 0.0])),
            (Source::Aid, RejectReason::NonFinite),
        );
        check(
            est.push(ins(t, [1e300, 0.0, 0.0])),
            (Source::Ins, RejectReason::NonFinite),
        );
        // Duplicates.
        let last_ins = T0 + 1980 * MS;
        check(
            est.push(ins(last_ins, [100.0, 50.0, 1.0])),
            (Source::Ins, RejectReason::Duplicate),
        );
        let last_aid = T0 + 1900 * MS;
        check(
            est.push(aid(last_aid, [100.0, 50.0, 1.0])),
            (Source::Aid, RejectReason::Duplicate),
        );
        // Backwards by less than the reset jump.
        check(
            est.push(aid(last_aid - 300 * MS, [0.0; 3])),
            (Source::Aid, RejectReason::Backwards),
        );
        check(
            est.push(ins(last_aid - 10 * MS, [0.0; 3])),
            (Source::Ins, RejectReason::Backwards),
        );
        // An INS sample older than the newest but newer than the last aid is used.
        assert!(rejections(&est.push(ins(T0 + 1950 * MS, [100.0, 50.0, 1.0]))).is_empty());
        // Outlier beyond the gate.
        est.push(ins(t, [100.0, 50.0, 1.0]));
        check(
            est.push(aid(t, [0.0, 50.0, 1.0])),
            (Source::Aid, RejectReason::Outlier),
        );
        // Across an INS gap: the next INS is 1 s later (> ins_max_gap 0.5 s).
        est.push(aid(t + 500 * MS, [100.0, 50.0, 1.0]));
        check(
            est.push(ins(t + 1000 * MS, [100.0, 50.0, 1.0])),
            (Source::Aid, RejectReason::InsGap),
        );
        // Overflow: aid far ahead of the INS fills the queue of 4.
        let ahead = t + 10_000 * MS;
        for k in 0..4 {
            assert!(rejections(&est.push(aid(ahead + k * 100 * MS, [0.0; 3]))).is_empty());
        }
        check(
            est.push(aid(ahead + 400 * MS, [0.0; 3])),
            (Source::Aid, RejectReason::Overflow),
        );
        // Out of buffer: INS jumps ahead past the waiting aids' stamps... they are then
        // older than the buffer's start.
        let ev = est.push(ins(ahead + 3000 * MS, [100.0, 50.0, 1.0]));
        let r = rejections(&ev);
        assert_eq!(r.len(), 4, "{r:?}");
        assert!(r.iter().all(|&x| x == (Source::Aid, RejectReason::InsGap)));
        let mut est2 = Estimator::new(&p);
        est2.push(ins(T0 + 1000 * MS, [0.0; 3]));
        check(
            est2.push(aid(T0, [0.0; 3])),
            (Source::Aid, RejectReason::OutOfBuffer),
        );
        // Decode errors are counted for the adapters.
        est.count_decode_error(Source::Ins);
        let c = est.counters();
        assert_eq!(c.ins.non_finite, 2);
        assert_eq!(c.aid.non_finite, 1);
        assert_eq!(c.ins.duplicate, 1);
        assert_eq!(c.aid.duplicate, 1);
        assert_eq!(c.aid.backwards, 1);
        assert_eq!(c.ins.backwards, 1);
        assert_eq!(c.aid.outlier, 1);
        assert_eq!(c.aid.ins_gap, 5);
        assert_eq!(c.aid.overflow, 1);
        assert_eq!(c.ins.decode_error, 1);
        assert_eq!(est2.counters().aid.out_of_buffer, 1);
    }

    #[test]
    fn a_large_backward_jump_resets_to_a_fresh_estimator() {
        let mut est = Estimator::new(&EstimatorParams::default());
        feed(&mut est, T0, 60);
        let ev = feed(&mut est, T0 - 3_600_000 * MS, 60);
        assert!(matches!(ev[0], Event::Reset { jump_s, .. } if (jump_s - 3660.0).abs() < 1.0));
        assert_eq!(est.counters().resets, 1);
        // After the reset it behaves exactly as a fresh estimator on the same input.
        let mut fresh = Estimator::new(&EstimatorParams::default());
        let a = updates(&ev).last().map(|u| u.channels);
        let b = updates(&feed(&mut fresh, T0 - 3_600_000 * MS, 60))
            .last()
            .map(|u| u.channels);
        assert_eq!(a, b);
    }

    #[test]
    fn gaps_are_predicted_across_and_go_stale_after_the_timeout() {
        let mut est = Estimator::new(&EstimatorParams::default());
        feed(&mut est, T0, 10);
        // INS continues without aid: STALE once 2 s have passed.
        let mut changes = Vec::new();
        for k in 0..200 {
            let t = T0 + 10_000 * MS + k * 20 * MS;
            for e in est.push(ins(t, [100.0, 50.0, 1.0])) {
                if let Event::LevelChanged { stamp_ns, to, .. } = e {
                    changes.push((stamp_ns, to));
                }
            }
        }
        assert_eq!(changes.len(), 2);
        assert!(changes.iter().all(|&(_, to)| to == Level::Stale));
        let stale_after = ns_to_s(changes[0].0 - (T0 + 9_900 * MS));
        assert!(stale_after > 2.0 && stale_after <= 2.03, "{stale_after}");
        // The aid comes back: one update predicted across the 4 s gap, level back.
        let t = T0 + 14_000 * MS;
        est.push(ins(t, [100.0, 50.0, 1.0]));
        let ev = est.push(aid(t, [100.0, 50.0, 1.0]));
        assert_eq!(updates(&ev).len(), 1);
        assert_eq!(est.counters().gaps, 1);
        assert_eq!(est.level(), Level::Ok);
        // With no input at all, the node's timer makes it stale.
        assert!(
            !est.tick(t + 1_000 * MS)
                .iter()
                .any(|e| matches!(e, Event::LevelChanged { .. }))
        );
        assert_eq!(est.tick(t + 2_100 * MS).len(), 2);
        assert_eq!(est.level(), Level::Stale);
    }

    /// A restart (a gap of more than a day) after STALE reports the way back to OK: the
    /// fresh channels used to start at OK silently, leaving STALE as the last change.
    #[test]
    fn a_restart_reports_the_way_back_from_stale() {
        let mut est = Estimator::new(&EstimatorParams::default());
        feed(&mut est, T0, 10);
        let ev = feed(&mut est, T0 + 2 * MAX_PREDICTION_NS, 1);
        let changes: Vec<(Level, Level)> = ev
            .iter()
            .filter_map(|e| match e {
                Event::LevelChanged { from, to, .. } => Some((*from, *to)),
                _ => None,
            })
            .collect();
        assert_eq!(
            changes,
            [
                (Level::Ok, Level::Stale),
                (Level::Ok, Level::Stale),
                (Level::Stale, Level::Ok),
                (Level::Stale, Level::Ok)
            ]
        );
        assert_eq!(est.counters().resets, 1);
        assert_eq!(est.level(), Level::Ok);
        // And a reset on a backward jump after STALE.
        est.tick(T0 + 2 * MAX_PREDICTION_NS + 10_000 * MS);
        assert_eq!(est.level(), Level::Stale);
        // One sample back is held (it could be a late message): no reset yet.
        assert!(est.push(ins(T0, [0.0; 3])).is_empty());
        assert!(est.push(ins(T0 + 500 * MS, [0.0; 3])).is_empty());
        assert_eq!(est.waiting(), (2, 0));
        // Samples behind spanning time_jump_reset confirm the jump.
        let ev = est.push(ins(T0 + 1_000 * MS, [0.0; 3]));
        assert!(matches!(ev[0], Event::Reset { .. }), "{ev:?}");
        assert_eq!(est.waiting(), (0, 0));
        assert_eq!(est.buffered().0, 3, "the held samples are used");
        assert!(ev[1..].iter().all(|e| matches!(
            e,
            Event::LevelChanged {
                from: Level::Stale,
                to: Level::Ok,
                ..
            }
        )));
        assert_eq!(ev.len(), 3);
        assert_eq!(est.level(), Level::Ok);
    }

    #[test]
    fn memory_is_bounded_whatever_the_input() {
        let mut est = Estimator::new(&EstimatorParams::default());
        // 100 kHz INS for 3 s: the buffer keeps 2 s by time but never more than the cap.
        for k in 0..300_000 {
            est.push(ins(T0 + k * 10_000, [0.0; 3]));
        }
        assert!(est.buffered().0 <= MAX_INS_SAMPLES);
        // Aid without INS coverage: the queue stays at its limit.
        for k in 0..10_000 {
            est.push(aid(T0 + 10_000 * MS + k * MS, [0.0; 3]));
        }
        assert_eq!(est.buffered().1, est.params().max_pending_aid);
        assert_eq!(
            est.counters().aid.overflow,
            10_000 - est.params().max_pending_aid as u64
        );
    }
}
