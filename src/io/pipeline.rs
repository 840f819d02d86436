//! The message pipeline: serialized ROS messages in, ROS messages and events out. The
//! one place where `replay` and the live node turn topics into estimator inputs.
//!
//! Sans-I/O and deterministic: [`Pipeline::on_message`] takes a topic, a time (a bag's
//! log time, or the node's receive time) and the CDR bytes, and returns what to publish.
//! Nothing reads a clock: the same messages at the same times give the same outputs.
//!
//! # Topic names
//! Parameters may give relative names (`ins/velocity`); bags record absolute ones
//! (`/ins/velocity`). A relative name is resolved in the root namespace, i.e. as
//! `/` + name, which is what a node started without a namespace resolves it to. A
//! node in a namespace resolves its names itself and may pass them absolute.
//!
//! # Diagnostics
//! A `DiagnosticArray` is produced when `diagnostics_period` of message time has passed
//! since the previous one (the time given to [`Pipeline::on_message`] or
//! [`Pipeline::on_time`]) and whenever a channel's level changes.
//!
//! # The unit
//! With a unit ledger ([`Pipeline::load_prior`]), every state carries the unit's drift
//! model, its other flights and this one combined as `ledger show` combines them, and
//! the trend test of this flight against them (`InsHealth.unit_*`, `trend_*`), both
//! refreshed once a `diagnostics_period` of message time (M6 over the grid costs more
//! than a step).
//!
//! # Optional inputs
//! With the coupled model, the IMU (`imu_topic`) and the INS position
//! (`position_topic`) are watched: one that no update has used for more than
//! [`INPUT_UNUSED_WARN_S`] of message time (silent, every sample rejected, or stamped
//! away from the aid samples') makes the inputs status WARN, naming the topic, for how
//! long, what came on it since, and what the model does without it.

use crate::estimation::bank::Identification;
use crate::estimation::estimator::{
    ChannelOutput, Estimator, Event, Input, InputCount, Source, Thresholds, Update,
};
use crate::estimation::health::{Flags, Level};
use crate::estimation::units::{ns_to_s, s_to_ns};
use crate::io::convert::{self, ChannelStatus};
use crate::io::msgs::{DiagnosticArray, InsHealth};
use crate::io::topics::resolve_in_root;
use crate::ledger::{self, Combined, FlightRecord, FlightTracker, History, UnitNow};
use crate::params::{ErrorModel, ParamError, Params, VelocityMsgType};

/// An optional input (IMU, position) that no update has used for longer than this
/// (message time) is reported in the inputs status (WARN), s: ten of the coupled
/// model's 1 s updates, and the age beyond which an INS position is not used.
pub const INPUT_UNUSED_WARN_S: f64 = 10.0;

/// What the pipeline knows of the use of one optional input (IMU, position).
#[derive(Debug, Clone, Default)]
struct InputWatch {
    /// Message time of the last update that used it, ns.
    used_ns: Option<i64>,
    /// Message time of the last message on its topic, ns.
    message_ns: Option<i64>,
    /// Its counts then (what came since is the difference).
    counts_at_use: InputCount,
    /// The last message of its topic that did not decode, and why.
    last_error: Option<String>,
}

/// Something the pipeline produced, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// `/ins_health/state`, at every aid update.
    State(Box<InsHealth>),
    /// `/diagnostics`.
    Diagnostics(DiagnosticArray),
    /// What the estimator reported besides its updates (which become
    /// [`Output::State`]): a level change, a rejected input, a reset.
    Event(Event),
    /// An input message could not be decoded (counted as `decode_error`).
    DecodeError {
        /// Which input.
        source: Source,
        /// Topic, as given.
        topic: String,
        /// Time given with the message, ns.
        time_ns: i64,
        /// What went wrong.
        error: String,
    },
}

/// The pipeline: decoders for the two input topics, the estimator, the message builders.
#[derive(Debug, Clone)]
pub struct Pipeline {
    estimator: Estimator,
    thresholds: Thresholds,
    ins_topic: String,
    aid_topic: String,
    imu_topic: Option<String>,
    position_topic: Option<String>,
    ins_type: VelocityMsgType,
    aid_type: VelocityMsgType,
    params: Params,
    frame_warned: [bool; 2],
    diag_prefix: String,
    diag_period_ns: i64,
    next_diag_ns: Option<i64>,
    last: Option<Box<Update>>,
    levels: [Level; 2],
    reasons: [String; 2],
    reason_key: [Option<(Flags, Identification, Level)>; 2],
    reason_at_ns: [Option<i64>; 2],
    kept: Option<Vec<Update>>,
    /// The flight's stamps, for the unit ledger.
    flight: FlightTracker,
    /// The IMU and position inputs' use (coupled model).
    watch: [InputWatch; 2],
    /// Message time of the first message or tick, ns: an optional input never used is
    /// unused since then.
    start_ns: Option<i64>,
    /// The unit, when a ledger gave its other flights.
    unit: Option<Box<UnitLive>>,
}

/// The unit's other flights per channel and its values with this flight so far.
#[derive(Debug, Clone)]
struct UnitLive {
    history: [History; 2],
    now: [Option<UnitNow>; 2],
    /// Message time of the next refresh, ns.
    next_ns: Option<i64>,
}

impl Pipeline {
    /// A pipeline for `params`.
    ///
    /// # Errors
    /// [`ParamError`] when the parameters do not validate.
    pub fn new(params: &Params) -> Result<Self, ParamError> {
        params.validate()?;
        let mut estimator = Estimator::new(&params.estimator);
        if params.estimator.error_model == ErrorModel::Coupled {
            estimator.expect_optional_inputs(
                !params.io.imu_topic.is_empty(),
                !params.io.position_topic.is_empty(),
            );
        }
        Ok(Self {
            thresholds: estimator.thresholds(),
            estimator,
            ins_topic: resolve_in_root(&params.io.ins_topic),
            aid_topic: resolve_in_root(&params.io.aid_topic),
            imu_topic: (!params.io.imu_topic.is_empty())
                .then(|| resolve_in_root(&params.io.imu_topic)),
            position_topic: (!params.io.position_topic.is_empty())
                .then(|| resolve_in_root(&params.io.position_topic)),
            ins_type: params.io.ins_type,
            aid_type: params.io.aid_type,
            diag_period_ns: s_to_ns(params.io.diagnostics_period).max(1),
            params: params.clone(),
            diag_prefix: convert::DIAGNOSTIC_PREFIX.to_owned(),
            frame_warned: [false; 2],
            next_diag_ns: None,
            last: None,
            levels: [Level::Ok; 2],
            reasons: std::array::from_fn(|_| "no aid update yet".to_string()),
            reason_key: [None; 2],
            reason_at_ns: [None; 2],
            kept: None,
            flight: FlightTracker::new(),
            watch: Default::default(),
            start_ns: None,
            unit: None,
        })
    }

    /// Names the diagnostic statuses after the node `name` (its base name, after
    /// `__node` remapping), as diagnostic_updater does; `ins_health` by default.
    pub fn set_node_name(&mut self, name: &str) {
        name.clone_into(&mut self.diag_prefix);
    }

    /// The node name the diagnostic statuses are named after.
    pub fn node_name(&self) -> &str {
        &self.diag_prefix
    }

    /// The resolved INS topic (absolute).
    pub fn ins_topic(&self) -> &str {
        &self.ins_topic
    }

    /// The resolved aid topic (absolute).
    pub fn aid_topic(&self) -> &str {
        &self.aid_topic
    }

    /// The resolved IMU topic (absolute), when one is configured.
    pub fn imu_topic(&self) -> Option<&str> {
        self.imu_topic.as_deref()
    }

    /// The resolved INS position topic (absolute), when one is configured.
    pub fn position_topic(&self) -> Option<&str> {
        self.position_topic.as_deref()
    }

    /// Every input topic: INS, aid, and the optional IMU and position ones.
    pub fn input_topics(&self) -> impl Iterator<Item = (Source, &str)> {
        [
            (Source::Ins, Some(self.ins_topic.as_str())),
            (Source::Aid, Some(self.aid_topic.as_str())),
            (Source::Imu, self.imu_topic.as_deref()),
            (Source::Position, self.position_topic.as_deref()),
        ]
        .into_iter()
        .filter_map(|(s, t)| t.map(|t| (s, t)))
    }

    /// The estimator (read-only).
    pub fn estimator(&self) -> &Estimator {
        &self.estimator
    }

    /// Loads the unit's prior from its ledger flights (see [`ledger::load_prior`]):
    /// the combination of `flights` on this estimator's grid, the flight `exclude`
    /// left out, `half_life_h` flight hours of half-life (0: all count). From then on
    /// the states carry the unit's values (an empty `flights`: this flight alone).
    pub fn load_prior(
        &mut self,
        flights: &[FlightRecord],
        exclude: Option<&str>,
        half_life_h: f64,
    ) -> [Option<Combined>; 2] {
        let history = ledger::load_prior(flights, &mut self.estimator, exclude, half_life_h);
        let combined = [0, 1].map(|k| history[k].combined().cloned());
        self.unit = Some(Box::new(UnitLive {
            history,
            now: [None; 2],
            next_ns: None,
        }));
        combined
    }

    /// Recomputes the unit's values when a refresh is due at `time_ns`.
    fn refresh_unit(&mut self, time_ns: i64) {
        let Some(unit) = self.unit.as_deref_mut() else {
            return;
        };
        if unit.next_ns.is_some_and(|t| time_ns < t) {
            return;
        }
        unit.next_ns = Some(time_ns.saturating_add(self.diag_period_ns));
        let hours = self.flight.aid_hours();
        for (k, h) in unit.history.iter().enumerate() {
            unit.now[k] = h.with_flight(&self.estimator.surface(k), hours, self.thresholds.budget);
        }
    }

    /// This flight as the unit ledger stores it (`flight_id` `None`: the first
    /// stamp); `None` before the first aid update.
    pub fn flight_record(
        &self,
        hardware_id: &str,
        flight_id: Option<&str>,
    ) -> Option<FlightRecord> {
        let last = self.last.as_deref()?;
        self.flight
            .record(&self.estimator, last, hardware_id, flight_id)
    }

    /// Thresholds quoted in reasons.
    pub(crate) fn thresholds(&self) -> &Thresholds {
        &self.thresholds
    }

    /// The latest update.
    pub(crate) fn last_update(&self) -> Option<&Update> {
        self.last.as_deref()
    }

    /// Keep a copy of every estimator [`Update`] (for [`Pipeline::take_updates`]), or
    /// stop keeping them. Off by default.
    pub(crate) fn keep_updates(&mut self, on: bool) {
        self.kept = on.then(Vec::new);
    }

    /// The updates made since the previous call, in order (empty unless
    /// [`Pipeline::keep_updates`] is on).
    pub(crate) fn take_updates(&mut self) -> Vec<Update> {
        self.kept.as_mut().map(std::mem::take).unwrap_or_default()
    }

    /// Which input `topic` is (relative names resolved as in [`resolve_in_root`]).
    pub fn source_of(&self, topic: &str) -> Option<Source> {
        let matches = |t: &str| topic == t || (!topic.starts_with('/') && topic == &t[1..]);
        self.input_topics()
            .find(|(_, t)| matches(t))
            .map(|(s, _)| s)
    }

    /// Takes one serialized message of `topic` at `time_ns` (log or receive time);
    /// returns what to publish and report. Topics other than the two inputs are ignored.
    pub fn on_message(&mut self, topic: &str, time_ns: i64, cdr: &[u8]) -> Vec<Output> {
        let mut out = Vec::new();
        let Some(source) = self.source_of(topic) else {
            return out;
        };
        self.start_ns.get_or_insert(time_ns);
        if let Some(k) = optional_index(source) {
            self.watch[k].message_ns = Some(time_ns);
        }
        let io = &self.params.io;
        let frame = match source {
            Source::Ins => Some((0, io.ins_frame, "ins_frame")),
            Source::Aid => Some((1, io.aid_frame, "aid_frame")),
            _ => None,
        };
        if let Some((k, frame, key)) = frame
            && !self.frame_warned[k]
            && let Some(id) = convert::header_frame_id(cdr)
            && convert::frame_contradicts(id, frame)
        {
            // REP 103: a `_ned` suffix marks a NED frame. Warned once per input: the
            // velocities are taken in the configured frame all the same.
            self.frame_warned[k] = true;
            tracing::warn!(
                "{topic}: header.frame_id {id:?} says NED (REP 103 '_ned' suffix) but {key} \
                 is {}: check {key}",
                frame.as_str()
            );
        }
        let decoded = match source {
            Source::Ins => {
                convert::decode_velocity(self.ins_type, io.ins_frame, io.odom_twist_frame, cdr)
                    .map(Input::Ins)
            }
            Source::Aid => {
                convert::decode_velocity(self.aid_type, io.aid_frame, io.odom_twist_frame, cdr)
                    .map(Input::Aid)
            }
            Source::Imu => convert::decode_imu(io.imu_frame, cdr).map(Input::Imu),
            Source::Position => convert::decode_position(cdr).map(Input::Position),
        };
        match decoded {
            Ok(input) => {
                let events = self.estimator.push(input);
                self.handle(events, &mut out, time_ns);
            }
            Err(e) => {
                self.estimator.count_decode_error(source);
                if let Some(k) = optional_index(source) {
                    self.watch[k].last_error = Some(e.to_string());
                }
                out.push(Output::DecodeError {
                    source,
                    topic: topic.to_string(),
                    time_ns,
                    error: e.to_string(),
                });
            }
        }
        self.periodic(time_ns, &mut out);
        out
    }

    /// Time has reached `now_ns` (the node's timer) without a message: channels may go
    /// STALE, periodic diagnostics may be due. `now_ns` is in the stamp time base.
    pub fn on_time(&mut self, now_ns: i64) -> Vec<Output> {
        let mut out = Vec::new();
        self.start_ns.get_or_insert(now_ns);
        let events = self.estimator.tick(now_ns);
        self.handle(events, &mut out, now_ns);
        self.periodic(now_ns, &mut out);
        out
    }

    fn handle(&mut self, events: Vec<Event>, out: &mut Vec<Output>, time_ns: i64) {
        let mut changed = false;
        for e in events {
            self.flight.observe(&e);
            match e {
                Event::Update(u) => {
                    for k in 0..2 {
                        let c = &u.channels[k];
                        self.levels[k] = c.level;
                        // Formatting a reason costs more than the estimator's step:
                        // redo it when its flags or identification change, else once
                        // a diagnostics period (the GLR and NIS it quotes lag by at
                        // most that).
                        let key = (c.flags, c.identification, c.level);
                        let due = self.reason_at_ns[k]
                            .is_none_or(|t| time_ns.saturating_sub(t) >= self.diag_period_ns);
                        if due || self.reason_key[k] != Some(key) {
                            self.reasons[k] = c.reason(&self.thresholds);
                            self.reason_key[k] = Some(key);
                            self.reason_at_ns[k] = Some(time_ns);
                        }
                    }
                    if let Some(c) = &u.coupled {
                        let counters = self.estimator.counters();
                        for (k, used, n) in [
                            (0, c.attitude_from_imu, counters.imu),
                            (1, c.position_from_ins, counters.position),
                        ] {
                            if used {
                                self.watch[k].used_ns = Some(time_ns);
                                self.watch[k].counts_at_use = n;
                            }
                        }
                    }
                    self.refresh_unit(time_ns);
                    let mut h = convert::health_msg(&u, &self.thresholds, &self.reasons);
                    h.header.frame_id.clone_from(&self.params.io.frame_id);
                    if let Some(unit) = &self.unit {
                        convert::unit_fields(&mut h, &unit.now);
                    }
                    out.push(Output::State(Box::new(h)));
                    if let Some(k) = &mut self.kept {
                        k.push(*u);
                    }
                    self.last = Some(u);
                }
                Event::LevelChanged {
                    channel,
                    to,
                    ref reason,
                    ..
                } => {
                    changed = true;
                    if let (Some(l), Some(r)) =
                        (self.levels.get_mut(channel), self.reasons.get_mut(channel))
                    {
                        *l = to;
                        r.clone_from(reason);
                    }
                    out.push(Output::Event(e));
                }
                Event::Rejected { .. } | Event::Reset { .. } => out.push(Output::Event(e)),
            }
        }
        if changed {
            // Level changes are reported at once, after the update that carries them.
            out.push(Output::Diagnostics(self.diagnostics(time_ns)));
            self.next_diag_ns = Some(time_ns.saturating_add(self.diag_period_ns));
        }
    }

    fn periodic(&mut self, time_ns: i64, out: &mut Vec<Output>) {
        let next = *self.next_diag_ns.get_or_insert(time_ns);
        if time_ns >= next {
            out.push(Output::Diagnostics(self.diagnostics(time_ns)));
            // Catch up on a gap without a burst: the next one is a period after now.
            let mut n = next.saturating_add(self.diag_period_ns);
            if n <= time_ns {
                n = time_ns.saturating_add(self.diag_period_ns);
            }
            self.next_diag_ns = Some(n);
        }
    }

    /// The diagnostics now, stamped `time_ns`.
    pub(crate) fn diagnostics(&self, time_ns: i64) -> DiagnosticArray {
        let output =
            |k: usize| -> Option<&ChannelOutput> { self.last.as_deref().map(|u| &u.channels[k]) };
        let unit = self.unit.as_deref();
        let channels = [0, 1].map(|k| ChannelStatus {
            level: self.levels[k],
            reason: &self.reasons[k],
            output: output(k),
            thresholds: &self.thresholds,
            unit: unit.and_then(|u| u.now[k].as_ref()),
        });
        let optional = [0, 1].map(|k| convert::OptionalInput {
            configured: [&self.imu_topic, &self.position_topic][k].is_some(),
            unused_s: self.unused_s(k, time_ns),
            warning: self.unused_warning(k, time_ns),
        });
        let coupled = (self.params.estimator.error_model == ErrorModel::Coupled).then(|| {
            let last = self.last.as_deref().and_then(|u| u.coupled.as_ref());
            (last, self.position_source())
        });
        convert::diagnostics_msg(
            (time_ns, &self.diag_prefix),
            &channels,
            self.estimator.counters(),
            (optional, coupled),
            &self.params.io.hardware_id,
        )
    }

    /// How long (message time, s) optional input `k` (0 IMU, 1 position) has gone
    /// unused by the coupled model's updates; None when it is not watched (not
    /// configured, or the paper's model, which uses neither).
    fn unused_s(&self, k: usize, time_ns: i64) -> Option<f64> {
        let configured = [&self.imu_topic, &self.position_topic][k].is_some();
        if !configured || self.params.estimator.error_model != ErrorModel::Coupled {
            return None;
        }
        let since = self.watch[k].used_ns.or(self.start_ns)?;
        Some(ns_to_s(time_ns.saturating_sub(since)).max(0.0))
    }

    /// Where the coupled model's latitude comes from, in words.
    fn position_source(&self) -> &'static str {
        let recent = self.last.as_deref().and_then(|u| u.coupled.as_ref());
        if recent.is_some_and(|c| c.position_from_ins) {
            "INS position"
        } else if self.watch[1].used_ns.is_some() {
            "the last INS position, held (no recent fix)"
        } else if self.params.estimator.site_latitude.is_some() {
            "site parameters (no INS position)"
        } else {
            "none yet (waiting for the INS position)"
        }
    }

    /// The inputs status's warning of optional input `k` when the latest update went
    /// without it and it has gone unused for more than [`INPUT_UNUSED_WARN_S`]: which
    /// topic, for how long, what came on it since it was last used, and what the model
    /// does without it. Before any update only a position is missed (the model waits
    /// for it); an IMU unused then says nothing the STALE channels do not.
    fn unused_warning(&self, k: usize, time_ns: i64) -> Option<String> {
        let unused = self.unused_s(k, time_ns)?;
        let latest = self.last.as_deref().and_then(|u| u.coupled.as_ref());
        let in_use = match (k, latest) {
            (0, None) => true,
            (0, Some(c)) => c.attitude_from_imu,
            (_, c) => c.is_some_and(|c| c.position_from_ins),
        };
        if in_use || unused <= INPUT_UNUSED_WARN_S {
            return None;
        }
        let w = &self.watch[k];
        let counters = self.estimator.counters();
        let (key, topic, now) = match k {
            0 => ("imu_topic", self.imu_topic.as_deref()?, counters.imu),
            _ => (
                "position_topic",
                self.position_topic.as_deref()?,
                counters.position,
            ),
        };
        let came = now.since(&w.counts_at_use);
        let n = came.accepted + came.rejected();
        let what = if n == 0 {
            let since = w.message_ns.or(self.start_ns).unwrap_or(time_ns);
            let silent = ns_to_s(time_ns.saturating_sub(since)).max(0.0);
            format!("silent for {silent:.0} s")
        } else {
            let mut why: Vec<String> = came
                .by_reason()
                .iter()
                .filter(|(_, c)| *c > 0)
                .map(|(r, c)| format!("{c} rejected {r}"))
                .collect();
            if came.decode_error > 0
                && let Some(e) = &w.last_error
            {
                why.push(format!("last: {e}"));
            }
            if came.accepted > 0 {
                // Taken, but none recent at a pair's time: a late input, or stamps on
                // another clock.
                let age = ["1 s before", "10 s of"][k];
                why.push(format!(
                    "{} taken but none within {age} an aid sample's INS time (late, or \
                     stamped on another clock)",
                    came.accepted
                ));
            }
            format!(
                "unusable for {unused:.0} s ({n} messages since: {})",
                why.join(", ")
            )
        };
        let effect = match k {
            0 => "attitude from the flight path (track, flight path, coordinated-turn bank)",
            _ if w.used_ns.is_some() => "latitude held at the last INS fix",
            _ if self.params.estimator.site_latitude.is_some() => "latitude from site_latitude",
            _ => "no latitude: the coupled model waits, aid samples rejected as INS gap",
        };
        Some(format!("{key} {topic} {what}: {effect}"))
    }
}

/// Index of an optional input in [`Pipeline`]'s watch (0 IMU, 1 position).
fn optional_index(source: Source) -> Option<usize> {
    match source {
        Source::Imu => Some(0),
        Source::Position => Some(1),
        Source::Ins | Source::Aid => None,
    }
}

#[cfg(test)]
mod tests;
