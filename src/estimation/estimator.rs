//! The estimator: two channels (east, north) fed by time-stamped INS and aid velocity
//! samples; the pure core that `replay`, the live node and `evaluate` drive.
//!
//! Sans-I/O, like a protocol state machine: [`Estimator::push`] takes one input and
//! returns what it produced ([`Event`]s); there is no clock and no I/O. All time comes
//! from sample stamps (ns), so the same inputs in the same order give the same outputs
//! bit for bit, live or from a bag.
//!
//! Three parts, one file each:
//! - [`align`]: inputs in any order to aid samples paired with the INS velocity at their
//!   stamps, with every unusable sample rejected (duplicates, late and backward stamps,
//!   gaps, overflow) and backward time jumps confirmed before they reset anything.
//! - `banks`: the channels' identification banks (M1-M6), sharing their covariance
//!   tracks while the channels see the same steps and noise.
//! - this file: each paired sample `z = V_INS - V_aid` (eq. 5) through the banks and the
//!   health monitors, and the events that come out (updates, level changes, resets).
//!
//! # Rejections
//! Every input that is not used is counted by reason ([`InputCounters`]) and reported as
//! an [`Event::Rejected`]: non-finite values, duplicate and backward stamps, an aid
//! outside the INS buffer or across an INS gap, a queue overflow, an innovation beyond
//! the gate. Stamps that go back by more than `time_jump_reset` (a bag looping, a
//! simulator restarting) reset the estimator, as `robot_localization` does with
//! `reset_on_time_jump`, once confirmed (see [`align`]). Aid gaps are predicted
//! across; past `aid_timeout` the channel is STALE (samples beyond the gate do not count
//! as updates). Memory is bounded whatever the input: the INS buffer by time and count,
//! the aid queue by count.

pub mod align;
mod banks;
mod filters;
#[cfg(test)]
mod tests;
mod types;

use crate::estimation::bank::{BankConfig, Identification, log_grid};
use crate::estimation::health::{HealthConfig, Level, Monitor};
use crate::estimation::kalman::Innovation;
use crate::estimation::params::EstimatorParams;
use crate::estimation::surface::GridConfig;
use crate::estimation::units::{ns_to_s, s_to_ns};

use crate::estimation::coupled::Fate;
use align::{Aligner, Paired, Step};
pub use align::{MAX_GROUND_SPEED, MAX_INS_SAMPLES, MAX_JUMP_HOLD};
use filters::{ChannelView, FilterConfig, FilterUpdate, Filters};
pub use types::{
    AXES, ChannelOutput, CoupledOutput, Event, ImuSample, Input, InputCount, InputCounters,
    PositionSample, QUATERNION_NORM_TOLERANCE, RejectReason, Source, Thresholds, Update,
    VelocitySample,
};

/// An aid gap longer than this (one day, ns) is not predicted across: the filters
/// restart, counted as a reset.
pub(crate) const MAX_PREDICTION_NS: i64 = 86_400_000_000_000;

/// The innovation of a sample that did not reach a bank (a reset, a level report).
const NO_INNOVATION: Innovation = Innovation {
    nu: f64::NAN,
    s: f64::NAN,
};

#[derive(Debug, Clone)]
struct Channel {
    monitor: Monitor,
    ident: Identification,
    /// The unit's combined identification: this flight's surface plus the prior.
    unit: Option<Identification>,
    level: Level,
    /// First message time seen, ns: STALE before any update counts from here.
    first_seen_ns: Option<i64>,
}

/// The two-channel estimator.
#[derive(Debug, Clone)]
pub struct Estimator {
    params: EstimatorParams,
    filter_cfg: FilterConfig,
    health_cfg: HealthConfig,
    aligner: Aligner,
    /// Steps of the input being pushed (kept to reuse its allocation).
    steps: Vec<Step>,
    filters: Filters,
    channels: [Channel; 2],
    /// Stamp of the last aid update, ns (None after a restart).
    last_update_ns: Option<i64>,
    newest_ns: Option<i64>,
    next_identify_ns: i64,
    counters: InputCounters,
    aid_timeout_ns: i64,
    identify_ns: i64,
    default_r: f64,
    /// Per channel, the unit's log-likelihood surface from earlier flights (the
    /// ledger's combination), over the grid cells; kept across restarts.
    priors: [Option<Vec<f64>>; 2],
}

/// A prior surface that does not fit the estimator's grid.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("prior surface for channel {channel} has {got} cells, the grid has {want}")]
pub struct PriorMismatch {
    /// Channel index (0 east, 1 north).
    pub channel: usize,
    /// Cells given.
    pub got: usize,
    /// Cells of the grid (`tau_w_cells x sigma_w_cells`).
    pub want: usize,
}

impl GridConfig {
    /// The nominal model, the log grid over the box and the identification settings
    /// of `p`, for either error model's bank.
    pub fn from_params(p: &EstimatorParams) -> Self {
        Self {
            nominal: p.nominal_gyro(),
            taus: log_grid(p.tau_w_min, p.tau_w_max, p.tau_w_cells),
            sigmas: log_grid(p.sigma_w_min, p.sigma_w_max, p.sigma_w_cells),
            forgetting_time: p.forgetting_time,
            interval_chi2: p.interval_chi2,
            weight_floor: p.weight_floor,
        }
    }
}

impl BankConfig {
    /// The bank of `p`: the loop model, the grid ([`GridConfig::from_params`]) and the
    /// initial uncertainty.
    pub fn from_params(p: &EstimatorParams) -> Self {
        Self {
            model: p.loop_model(),
            grid: GridConfig::from_params(p),
            initial_velocity_sigma: p.initial_velocity_sigma,
            initial_tilt_sigma: p.initial_tilt_sigma,
            gain_freeze_tolerance: p.gain_freeze_tolerance,
        }
    }
}

impl Estimator {
    /// An estimator with validated parameters (see [`EstimatorParams::validate`]).
    pub fn new(params: &EstimatorParams) -> Self {
        let filter_cfg = FilterConfig::from_params(params);
        let health_cfg = HealthConfig::from(params);
        let filters = Filters::new(&filter_cfg, params.aid_latency);
        let channel = Channel::new(&filters, health_cfg);
        Self {
            channels: [channel.clone(), channel],
            filters,
            filter_cfg,
            health_cfg,
            aligner: Aligner::new(params),
            steps: Vec::new(),
            last_update_ns: None,
            newest_ns: None,
            next_identify_ns: i64::MIN,
            counters: InputCounters::default(),
            aid_timeout_ns: s_to_ns(params.aid_timeout),
            identify_ns: s_to_ns(params.identify_period),
            default_r: params.aid_velocity_sigma * params.aid_velocity_sigma,
            params: params.clone(),
            priors: [None, None],
        }
    }

    /// Loads channel `k`'s prior: the unit's cumulative log-likelihood surface from
    /// earlier flights over the grid cells (row-major over (tau, sigma), the grid of
    /// the parameters). From the next identification on, each channel's
    /// [`ChannelOutput::unit`] is the identification on this flight's surface plus
    /// the prior; the flight's own identification, GLR and flags are unchanged (they
    /// mean "this flight's data"). The mixture (the state estimate) starts from the
    /// prior too and forgets it with the forgetting time, as it forgets the flight's
    /// own old data. Non-finite cells count as no evidence (0).
    ///
    /// # Errors
    /// [`PriorMismatch`] when the length is not the grid's; nothing changes then.
    pub fn set_prior(&mut self, k: usize, surface: &[f64]) -> Result<(), PriorMismatch> {
        let want = self.params.tau_w_cells * self.params.sigma_w_cells;
        if k >= 2 || surface.len() != want {
            return Err(PriorMismatch {
                channel: k,
                got: surface.len(),
                want,
            });
        }
        let max = surface
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(f64::NEG_INFINITY, f64::max);
        let max = if max.is_finite() { max } else { 0.0 };
        self.priors[k] = Some(
            surface
                .iter()
                .map(|v| if v.is_finite() { v - max } else { 0.0 })
                .collect(),
        );
        let prior = self.priors[k].as_deref().unwrap_or(&[]);
        self.filters.set_mixture_prior(k, prior);
        self.channels[k].unit = Some(self.filters.identify_with_prior(k, prior));
        Ok(())
    }

    /// The weight of channel `k`'s prior in its mixture: 1 when loaded, falling as
    /// `exp(-t / forgetting_time)` over the flight, 0 once forgotten or without one.
    pub fn mixture_prior_weight(&self, k: usize) -> f64 {
        self.filters.mixture_prior_weight(k)
    }

    /// Channel `k`'s cumulative log-likelihood surface of this flight's data over the
    /// grid cells (row-major over (tau, sigma), `tau_w_cells x sigma_w_cells`; the
    /// maximum subtracted from time to time: only differences mean anything). What the
    /// unit ledger stores per flight.
    pub fn surface(&self, k: usize) -> Vec<f64> {
        self.filters.surface(k.min(1))
    }

    /// The parameters the estimator runs with.
    pub fn params(&self) -> &EstimatorParams {
        &self.params
    }

    /// Counters since start.
    pub fn counters(&self) -> &InputCounters {
        &self.counters
    }

    /// Thresholds quoted in reasons.
    pub(crate) fn thresholds(&self) -> Thresholds {
        Thresholds {
            aid_timeout: self.params.aid_timeout,
            glr: self.health_cfg.glr_threshold,
            nis_raise: self.health_cfg.nis_raise,
            edge: self.health_cfg.edge_threshold,
            budget: self.health_cfg.budget,
            waiting_for_position: self.filters.waits_for_position(),
        }
    }

    #[cfg(test)]
    /// Whether the channels still share their covariance tracks.
    pub(crate) fn channels_share_covariance(&self) -> bool {
        matches!(self.filters.paper(), Some(banks::Banks::Shared(_)))
    }

    /// Current level of channel `i`.
    pub(crate) fn channel_level(&self, i: usize) -> Level {
        self.channels[i].level
    }

    /// The overall level, the channels' combined as diagnostic_aggregator does
    /// ([`Level::combine`]).
    pub fn level(&self) -> Level {
        Level::combine(self.channels.iter().map(|c| c.level))
    }

    /// Samples held: INS buffer and aid queue lengths.
    pub fn buffered(&self) -> (usize, usize) {
        self.aligner.buffered()
    }

    /// Declares which optional inputs come (the IMU, the INS position: configured
    /// topics of the coupled model). Each aid pair then waits for their samples at its
    /// time, so that the result does not depend on the order in which the topics'
    /// messages arrive: the live node computes what `replay` of its recording does.
    pub fn expect_optional_inputs(&mut self, imu: bool, position: bool) {
        self.aligner.expect(imu, position);
    }

    /// Inputs taken but not yet accepted or rejected: `(INS, aid)`. Aid samples waiting
    /// for their INS partner or (coupled model) in the open update period, and samples
    /// behind a suspected backward jump.
    pub fn waiting(&self) -> (usize, usize) {
        let (ins, aid) = self.aligner.waiting();
        (ins, aid + self.filters.held())
    }

    /// Counts an input that an adapter could not decode.
    pub(crate) fn count_decode_error(&mut self, source: Source) {
        self.counters.of(source).reject(RejectReason::DecodeError);
    }

    /// Takes one input; returns what it produced, in order.
    pub fn push(&mut self, input: Input) -> Vec<Event> {
        let mut out = Vec::new();
        let mut steps = std::mem::take(&mut self.steps);
        steps.clear();
        self.aligner.push(input, &mut steps);
        for step in steps.drain(..) {
            self.apply(step, &mut out);
        }
        self.steps = steps;
        out
    }

    /// Message time has reached `now_ns` without input (the live node's timer, in the
    /// node's stamp time base): channels whose aid is older than `aid_timeout` go STALE.
    pub fn tick(&mut self, now_ns: i64) -> Vec<Event> {
        let mut out = Vec::new();
        self.advance_time(now_ns, &mut out);
        out
    }

    /// Back to the initial state (counters kept). Samples still waiting are dropped
    /// and counted as `out_of_buffer`, so every input stays counted.
    pub fn reset(&mut self) {
        let (ins, aid) = self.aligner.reset();
        self.counters.ins.out_of_buffer += ins;
        self.counters.aid.out_of_buffer += aid;
        self.drop_held();
        self.restart_filters();
        self.newest_ns = None;
    }

    fn apply(&mut self, step: Step, out: &mut Vec<Event>) {
        match step {
            Step::Accepted(source) => self.counters.of(source).accepted += 1,
            Step::Pair(pair) => self.update(&pair, out),
            Step::Rejected {
                source,
                stamp_ns,
                reason,
            } => self.reject(out, source, stamp_ns, reason),
            Step::Time(t) => self.advance_time(t, out),
            Step::Reset {
                stamp_ns,
                jump_s,
                dropped_aid,
            } => {
                let reported = self.levels();
                self.counters.aid.out_of_buffer += dropped_aid;
                self.drop_held();
                self.restart_filters();
                self.newest_ns = None;
                self.counters.resets += 1;
                out.push(Event::Reset { stamp_ns, jump_s });
                self.report_fresh_levels(stamp_ns, reported, out);
            }
        }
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

    fn levels(&self) -> [Level; 2] {
        self.channels.each_ref().map(|c| c.level)
    }

    /// After a reset or restart the fresh channels are at OK: report the change from
    /// the levels reported before, so that the level changes stay complete (a STALE
    /// before a restart used to be the last change ever reported).
    fn report_fresh_levels(&mut self, t: i64, reported: [Level; 2], out: &mut Vec<Event>) {
        for (k, from) in reported.into_iter().enumerate() {
            if from != self.channels[k].level {
                self.level_changed(t, k, from, out);
            }
        }
    }

    /// Reports channel `k`'s change from `from` to its current level, outside an update.
    fn level_changed(&self, t: i64, k: usize, from: Level, out: &mut Vec<Event>) {
        let ch = &self.channels[k];
        let (views, _) = self.filters.views();
        let o = ch.output(&views[k], f64::NAN, f64::NAN, NO_INNOVATION, false);
        out.push(Event::LevelChanged {
            stamp_ns: t,
            channel: k,
            from,
            to: ch.level,
            reason: o.reason(&self.thresholds()),
        });
    }

    /// Counts the aid samples of the coupled filter's open period as dropped
    /// (`out_of_buffer`, like those waiting at a reset): the filters are about to
    /// restart without them.
    fn drop_held(&mut self) {
        self.counters.aid.out_of_buffer += self.filters.held() as u64;
    }

    /// Fresh banks and monitors; the alignment buffers stay.
    fn restart_filters(&mut self) {
        self.filters = Filters::new(&self.filter_cfg, self.params.aid_latency);
        let channel = Channel::new(&self.filters, self.health_cfg);
        self.channels = [channel.clone(), channel];
        for (k, prior) in self.priors.iter().enumerate() {
            if let Some(prior) = prior {
                self.channels[k].unit = Some(self.filters.identify_with_prior(k, prior));
            }
        }
        self.last_update_ns = None;
        self.next_identify_ns = i64::MIN;
    }

    /// One aid sample paired with the INS velocity at its stamp: the filters' step,
    /// then for each update it gave the monitors, the identification when due, the
    /// events.
    fn update(&mut self, pair: &Paired, out: &mut Vec<Event>) {
        let aid = pair.aid;
        let v_ins = pair.ins;
        let t = aid.stamp_ns;
        let mut dt_ns = self.last_update_ns.map_or(0, |l| t.saturating_sub(l));
        if dt_ns > MAX_PREDICTION_NS {
            // Not a gap but another flight (or a clock set by years): start afresh
            // rather than predict the error model across it. The INS buffer stays.
            let reported = self.levels();
            self.drop_held();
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
        let z = [v_ins[0] - v_aid[0], v_ins[1] - v_aid[1]];
        let stepped = self
            .filters
            .step(pair, dt_ns, z, r, self.params.innovation_gate);
        self.last_update_ns = Some(t);
        if let Some(u) = stepped.before {
            self.filter_update(u, out);
        }
        match stepped.fate {
            Fate::Held => {}
            Fate::Gated => self.reject(out, Source::Aid, t, RejectReason::Outlier),
            // The pair lacks the INS data the model needs: like an INS gap.
            Fate::NoLatitude => self.reject(out, Source::Aid, t, RejectReason::InsGap),
        }
        if let Some(u) = stepped.after {
            self.filter_update(u, out);
        }
    }

    /// One update of the filters: the monitors, the identification when due, the
    /// counts of its aid samples, the events.
    fn filter_update(&mut self, u: FilterUpdate, out: &mut Vec<Event>) {
        let t = u.stamp_ns;
        let identify = t >= self.next_identify_ns;
        if identify {
            self.filters.renormalise();
        }
        let mut gated = false;
        for (k, ch) in self.channels.iter_mut().enumerate() {
            let (selected, updated) = u.steps[k];
            gated |= !updated;
            let (glr_windowed, glr_since_start) = self.filters.glr(k);
            ch.monitor.on_update(
                t,
                updated.then(|| selected.normalised()),
                glr_windowed,
                glr_since_start,
            );
            if identify {
                ch.ident = self.filters.identify(k);
                if let Some(prior) = &self.priors[k] {
                    ch.unit = Some(self.filters.identify_with_prior(k, prior));
                }
                let edge = self.filters.edge_test(k, &ch.ident);
                ch.monitor.on_identify(t, &edge);
            }
        }
        if identify {
            self.next_identify_ns = t.saturating_add(self.identify_ns);
        }
        if gated {
            for &s in &u.samples {
                self.reject(out, Source::Aid, s, RejectReason::Outlier);
            }
        } else {
            self.counters.aid.accepted += u.samples.len() as u64;
        }
        let (views, coupled) = self.filters.views();
        let channels = std::array::from_fn(|k| {
            let (sel, updated) = u.steps[k];
            self.channels[k].output(&views[k], u.z[k], u.r[k], sel, updated)
        });
        self.emit_level_changes(t, &channels, out);
        out.push(Event::Update(Box::new(Update {
            stamp_ns: t,
            level: Level::combine(channels.iter().map(|c| c.level)),
            channels,
            counters: self.counters,
            coupled,
        })));
    }

    fn advance_time(&mut self, t: i64, out: &mut Vec<Event>) {
        if self.newest_ns.is_some_and(|n| n >= t) {
            return;
        }
        self.newest_ns = Some(t);
        for k in 0..self.channels.len() {
            let ch = &mut self.channels[k];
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
                let from = std::mem::replace(&mut ch.level, level);
                self.level_changed(t, k, from, out);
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
    fn new(filters: &Filters, health_cfg: HealthConfig) -> Self {
        let ident = filters.identify(0);
        Self {
            monitor: Monitor::new(health_cfg),
            ident,
            unit: None,
            level: Level::Ok,
            first_seen_ns: None,
        }
    }

    fn output(
        &self,
        view: &ChannelView,
        z: f64,
        r: f64,
        sel: Innovation,
        updated: bool,
    ) -> ChannelOutput {
        let (x, p) = (view.x, view.p);
        let flags = self.monitor.flags();
        let nominal = view.nominal;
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
            unit: self.unit,
            nominal_tau: nominal.tau,
            nominal_sigma: nominal.sigma,
            glr: self.monitor.glr(),
            glr_since_start: self.monitor.glr_since_start(),
            edge_statistic: self.monitor.edge_statistic(),
            alarms: self.monitor.alarms(),
            nis_block: self.monitor.nis(),
            flags,
            level: flags.level(),
        }
    }
}
