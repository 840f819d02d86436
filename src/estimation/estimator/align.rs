//! Input alignment: INS and aid samples in any order in, aid samples paired with the
//! INS velocity interpolated at their stamps out, and every sample that cannot be used
//! rejected with its reason.
//!
//! This is the part of the estimator that deals with time as real inputs bring it:
//! rates that differ, messages that arrive late, out of order, twice or not at all,
//! and clocks that jump. It knows nothing of the filters: it turns each input into a
//! sequence of [`Step`]s that the estimator then applies in order.
//!
//! # Rules
//! - INS samples are kept for `ins_buffer` (and at most [`MAX_INS_SAMPLES`]). An INS
//!   sample older than the newest may still be inserted while it is newer than the last
//!   aid already paired.
//! - An aid sample waits (at most `max_pending_aid`, the oldest dropped beyond) until
//!   the INS has a sample at or after its stamp; the INS velocity is then interpolated
//!   linearly at the aid stamp, unless the two INS samples around it are more than
//!   `ins_max_gap` apart (an INS gap) or the stamp is older than the buffer.
//! - Duplicate stamps and stamps older than what was already used are rejected.
//! - A sample more than `time_jump_reset` behind the newest stamp is *held*: either a
//!   late message (one delayed sample, a short backlog) or the start of a new timeline
//!   (a bag looping, a simulator restarting). When the held samples span
//!   `time_jump_reset` of their own time, or [`MAX_JUMP_HOLD`] came in a row, the jump
//!   is confirmed: a [`Step::Reset`], then the held samples are aligned on the new
//!   timeline. A sample on the old timeline before that refutes the jump and the held
//!   ones are rejected as late (`backwards`): one delayed message never wipes the
//!   identification.
//! - IMU samples (coupled model) are kept like the INS's: a late one is inserted while
//!   it is newer than the last pair's INS time, else rejected (`backwards`).
//! - With the IMU and the INS position configured (`Aligner::expect`), a pair also
//!   waits until each of them that is flowing has a sample at or after its time: a
//!   pair takes the newest attitude and fix at or before its time and the specific
//!   force up to it, so what it holds depends on the stamps only, not on the order in
//!   which the topics' messages arrived (the live node and `replay` of its recording
//!   agree bit for bit). A stream whose newest sample is more than
//!   [`MAX_OPTIONAL_WAIT_NS`] of INS time behind is not waited for (stalled, or slower
//!   than 2 Hz: for those the order across topics can still matter), and a full aid
//!   queue releases its oldest: the wait delays an update by at most that, well inside
//!   `aid_timeout`.
//! - An INS position whose latitude moved further from the last one taken than
//!   [`MAX_GROUND_SPEED`] allows is rejected as an `outlier` (a jump); when the fixes
//!   that followed it agree with each other for 10 s (the age beyond which a fix is
//!   not used), the step is taken (the INS re-set its position).

use std::collections::VecDeque;

use nalgebra::{Matrix3, Vector3};

use super::{ImuSample, Input, PositionSample, RejectReason, Source, VelocitySample};
use crate::estimation::bank::MAX_OBSERVATION;
use crate::estimation::params::EstimatorParams;
use crate::estimation::units::{ns_to_s, s_to_ns};

/// A backward jump is confirmed when the samples behind the newest stamp span
/// `time_jump_reset` of their own time, or when this many have come in a row.
pub const MAX_JUMP_HOLD: usize = 1024;

/// Largest number of INS samples buffered, whatever their stamps (a 2 s buffer at
/// 1 kHz is 2000); the same bound holds for the IMU samples.
pub const MAX_INS_SAMPLES: usize = 8192;

/// An IMU attitude older than this at the pair's time is not used, ns.
const MAX_ATTITUDE_AGE_NS: i64 = 1_000_000_000;

/// A position older than this at the pair's time is not used, ns.
const MAX_POSITION_AGE_NS: i64 = 10_000_000_000;

/// A configured IMU or position stream whose newest sample is further behind the INS
/// than this is not waited for (stalled), ns: the longest a pair waits for it.
pub const MAX_OPTIONAL_WAIT_NS: i64 = 500_000_000;

/// Largest IMU specific force taken, m/s^2 (50 g).
const MAX_SPECIFIC_FORCE: f64 = 500.0;

/// The fastest the INS position may move between two fixes, m/s (three times an
/// airliner's ground speed): a latitude moving faster is a jump of the fix.
pub const MAX_GROUND_SPEED: f64 = 1000.0;

/// What a latitude may move between two fixes beyond [`MAX_GROUND_SPEED`], m: a GNSS
/// fix's noise, and the latitude the model needs is good to far more than this
/// (1 km is 0.009 deg).
const POSITION_JUMP_MARGIN: f64 = 1000.0;

/// Meridian radius used to turn a latitude change into metres, m (the smallest on
/// WGS-84, at the equator, so that the bound errs towards taking a fix).
const MERIDIAN_RADIUS_MIN: f64 = 6_335_439.0;

/// An aid sample with what the INS says at its time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Paired {
    /// The aid sample.
    pub aid: VelocitySample,
    /// The INS time it is compared at: the aid stamp minus the compensated latency, ns.
    pub t_ns: i64,
    /// INS velocity interpolated at `t_ns`, ENU, m/s.
    pub ins: [f64; 3],
    /// The INS attitude (body to ENU) at `t_ns`, from its IMU, when recent.
    pub attitude: Option<Matrix3<f64>>,
    /// The mean specific force (ENU, m/s^2) of the IMU samples since the previous
    /// pair, when there were any.
    pub specific_force: Option<Vector3<f64>>,
    /// The INS latitude (rad) and height (m), when recent.
    pub position: Option<(f64, f64)>,
}

/// What aligning one input produced, in the order the estimator must apply it.
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// A sample of an input other than the aid was taken (the aid counts at its update).
    Accepted(Source),
    /// An aid sample paired with the INS at its time.
    Pair(Box<Paired>),
    /// A sample was not used.
    Rejected {
        /// Which input.
        source: Source,
        /// Its stamp, ns.
        stamp_ns: i64,
        /// Why.
        reason: RejectReason,
    },
    /// Message time reached `t_ns` (after an accepted sample).
    Time(i64),
    /// A backward time jump was confirmed: everything before it is gone (the waiting
    /// aid samples counted in `dropped_aid`); the filters must restart.
    Reset {
        /// Stamp of the first sample of the new timeline, ns.
        stamp_ns: i64,
        /// How far back it jumped, s.
        jump_s: f64,
        /// Aid samples that were waiting and are dropped.
        dropped_aid: u64,
    },
}

/// The alignment state: INS history, waiting aid samples, samples behind a suspected
/// jump.
#[derive(Debug, Clone)]
pub(crate) struct Aligner {
    /// INS velocity, ENU.
    ins: VecDeque<(i64, [f64; 3])>,
    /// IMU: attitude (body to ENU) and specific force in ENU.
    imu: VecDeque<(i64, Matrix3<f64>, Option<Vector3<f64>>)>,
    /// The INS positions taken (stamp, latitude, height), oldest first, back to one
    /// older than [`MAX_POSITION_AGE_NS`] before the newest: a pair takes the newest at
    /// or before its time; the newest is what a new fix is screened against.
    fixes: VecDeque<(i64, f64, f64)>,
    /// IMU and position configured: pairs wait for their samples (see the rules).
    expect: [bool; 2],
    /// Stamp of the first INS sample since the start or the last reset, ns: a stream
    /// that has not come yet is waited for only in the first [`MAX_OPTIONAL_WAIT_NS`].
    first_ins_ns: Option<i64>,
    /// Fixes that jumped away from the newest taken and agree with each other: the first's
    /// stamp and the newest (stamp, latitude, height). Taken once they span
    /// `MAX_POSITION_AGE_NS`.
    jumped: Option<(i64, (i64, f64, f64))>,
    /// The aid latency compensated, ns.
    latency_ns: i64,
    /// INS time of the last pair, ns.
    last_pair_t_ns: Option<i64>,
    pending: VecDeque<VelocitySample>,
    /// Samples more than `time_jump_reset` behind the newest stamp, held until the jump
    /// is confirmed or refuted. At most [`MAX_JUMP_HOLD`].
    held: Vec<Input>,
    /// Stamp of the last aid sample paired, ns.
    last_aid_ns: Option<i64>,
    ins_buffer_ns: i64,
    ins_max_gap_ns: i64,
    time_jump_ns: i64,
    max_pending: usize,
}

impl Aligner {
    /// An empty aligner with the buffer, gap, jump and queue limits of `p`.
    pub(crate) fn new(p: &EstimatorParams) -> Self {
        Self {
            ins: VecDeque::new(),
            imu: VecDeque::new(),
            fixes: VecDeque::new(),
            expect: [false; 2],
            first_ins_ns: None,
            jumped: None,
            latency_ns: s_to_ns(p.aid_latency),
            last_pair_t_ns: None,
            pending: VecDeque::new(),
            held: Vec::new(),
            last_aid_ns: None,
            ins_buffer_ns: s_to_ns(p.ins_buffer),
            ins_max_gap_ns: s_to_ns(p.ins_max_gap),
            time_jump_ns: s_to_ns(p.time_jump_reset),
            max_pending: p.max_pending_aid,
        }
    }

    /// Whether the IMU and the INS position are configured inputs: pairs then wait for
    /// their samples at their time (see the module's rules).
    pub(crate) fn expect(&mut self, imu: bool, position: bool) {
        self.expect = [imu, position];
    }

    /// Samples held: INS buffer and aid queue lengths.
    pub(crate) fn buffered(&self) -> (usize, usize) {
        (self.ins.len(), self.pending.len())
    }

    /// Inputs taken but not yet used or rejected: `(INS, aid)`. Aid samples waiting for
    /// their INS partner, and samples behind a suspected backward jump.
    pub(crate) fn waiting(&self) -> (usize, usize) {
        let held_aid = self
            .held
            .iter()
            .filter(|i| matches!(i, Input::Aid(_)))
            .count();
        (self.held.len() - held_aid, self.pending.len() + held_aid)
    }

    /// Forgets everything; returns how many samples were still waiting (INS, aid), so
    /// that the caller can count them as dropped.
    pub(crate) fn reset(&mut self) -> (u64, u64) {
        let (ins, aid) = self.waiting();
        self.ins.clear();
        self.imu.clear();
        self.fixes.clear();
        self.first_ins_ns = None;
        self.jumped = None;
        self.pending.clear();
        self.held.clear();
        self.last_aid_ns = None;
        self.last_pair_t_ns = None;
        (ins as u64, aid as u64)
    }

    /// Aligns one input, appending what it produced to `out`.
    pub(crate) fn push(&mut self, input: Input, out: &mut Vec<Step>) {
        match input {
            Input::Ins(s) => self.push_ins(s, out),
            Input::Aid(s) => self.push_aid(s, out),
            Input::Imu(s) => self.push_imu(s, out),
            Input::Position(s) => self.push_position(s, out),
        }
    }

    /// IMU samples are not held across a suspected time jump: they come with the INS.
    /// A late one is inserted where it belongs while it is newer than the last pair's
    /// INS time (it may still be used), else rejected; after a reset they start afresh.
    fn push_imu(&mut self, s: ImuSample, out: &mut Vec<Step>) {
        let t = s.stamp_ns;
        let force_ok = s.specific_force.is_none_or(|f| {
            f.iter()
                .all(|v| v.is_finite() && v.abs() < MAX_SPECIFIC_FORCE)
        });
        let Some(c) = s.attitude_enu().filter(|_| force_ok) else {
            return reject(out, Source::Imu, t, RejectReason::NonFinite);
        };
        let f = s.specific_force.map(|f| c * Vector3::from(f));
        match self.imu.back() {
            Some(&(last, ..)) if t == last => {
                return reject(out, Source::Imu, t, RejectReason::Duplicate);
            }
            Some(&(last, ..)) if t < last => {
                if self.last_pair_t_ns.is_some_and(|p| t <= p) {
                    return reject(out, Source::Imu, t, RejectReason::Backwards);
                }
                match self.imu.binary_search_by_key(&t, |e| e.0) {
                    Ok(_) => return reject(out, Source::Imu, t, RejectReason::Duplicate),
                    Err(i) => self.imu.insert(i, (t, c, f)),
                }
            }
            _ => self.imu.push_back((t, c, f)),
        }
        let t = self.imu.back().map_or(t, |e| e.0);
        while self.imu.len() > 2
            && (self.imu[1].0 < t.saturating_sub(self.ins_buffer_ns)
                || self.imu.len() > MAX_INS_SAMPLES)
        {
            self.imu.pop_front();
        }
        out.push(Step::Accepted(Source::Imu));
        self.release_pending(out);
    }

    fn push_position(&mut self, s: PositionSample, out: &mut Vec<Step>) {
        let t = s.stamp_ns;
        let ok = s.latitude.is_finite()
            && s.latitude.abs() <= std::f64::consts::FRAC_PI_2
            && s.longitude.is_finite()
            && s.height.is_finite()
            && s.height.abs() < 1e6;
        if !ok {
            return reject(out, Source::Position, t, RejectReason::NonFinite);
        }
        let newest = self.fixes.back().copied();
        match newest {
            Some((last, ..)) if t == last => {
                return reject(out, Source::Position, t, RejectReason::Duplicate);
            }
            Some((last, ..)) if t < last => {
                return reject(out, Source::Position, t, RejectReason::Backwards);
            }
            _ => {}
        }
        let fix = (t, s.latitude, s.height);
        if let Some(last) = newest
            && jumps(last, fix)
        {
            // A jump, or the first fix of a step that stays: taken once the fixes after
            // it agree with each other for MAX_POSITION_AGE_NS.
            let first = match self.jumped {
                Some((first, newest)) if !jumps(newest, fix) => first,
                _ => t,
            };
            if t.saturating_sub(first) < MAX_POSITION_AGE_NS {
                self.jumped = Some((first, fix));
                return reject(out, Source::Position, t, RejectReason::Outlier);
            }
        }
        self.jumped = None;
        self.fixes.push_back(fix);
        while self.fixes.len() > 2
            && (self.fixes[1].0 < t.saturating_sub(MAX_POSITION_AGE_NS)
                || self.fixes.len() > MAX_INS_SAMPLES)
        {
            self.fixes.pop_front();
        }
        out.push(Step::Accepted(Source::Position));
        self.release_pending(out);
    }

    fn push_ins(&mut self, s: VelocitySample, out: &mut Vec<Step>) {
        let t = s.stamp_ns;
        if !finite(&s) {
            return reject(out, Source::Ins, t, RejectReason::NonFinite);
        }
        let newest_ins = self.ins.back().map(|e| e.0);
        if !self.screen_jump(Input::Ins(s), newest_ins.max(self.last_aid_ns), out) {
            return;
        }
        let v = s.enu();
        match self.ins.back() {
            Some(&(last, _)) if t == last => {
                return reject(out, Source::Ins, t, RejectReason::Duplicate);
            }
            Some(&(last, _)) if t < last => {
                if self.last_aid_ns.is_some_and(|a| t <= a) {
                    return reject(out, Source::Ins, t, RejectReason::Backwards);
                }
                match self.ins.binary_search_by_key(&t, |e| e.0) {
                    Ok(_) => return reject(out, Source::Ins, t, RejectReason::Duplicate),
                    Err(i) => self.ins.insert(i, (t, v)),
                }
            }
            _ => self.ins.push_back((t, v)),
        }
        self.first_ins_ns.get_or_insert(t);
        out.push(Step::Accepted(Source::Ins));
        self.trim_ins();
        self.release_pending(out);
        out.push(Step::Time(t));
    }

    fn push_aid(&mut self, s: VelocitySample, out: &mut Vec<Step>) {
        let t = s.stamp_ns;
        if !finite(&s) {
            return reject(out, Source::Aid, t, RejectReason::NonFinite);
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
                return reject(out, Source::Aid, t, RejectReason::Duplicate);
            }
            if t < last {
                return reject(out, Source::Aid, t, RejectReason::Backwards);
            }
        }
        match self.pending.binary_search_by_key(&t, |p| p.stamp_ns) {
            Ok(_) => return reject(out, Source::Aid, t, RejectReason::Duplicate),
            Err(i) => self.pending.insert(i, s),
        }
        if self.pending.len() > self.max_pending
            && let Some(old) = self.pending.pop_front()
        {
            reject(out, Source::Aid, old.stamp_ns, RejectReason::Overflow);
        }
        self.release_pending(out);
        out.push(Step::Time(t));
    }

    /// Screens a sample against the newest stamp `reference`: true when the caller goes
    /// on with it, false when it was taken here (held, or the jump it confirmed has
    /// been handled and the held samples re-aligned).
    fn screen_jump(&mut self, input: Input, reference: Option<i64>, out: &mut Vec<Step>) -> bool {
        let stamp_ns = input.stamp_ns();
        let behind = reference.is_some_and(|r| stamp_ns < r.saturating_sub(self.time_jump_ns));
        if !behind {
            for late in std::mem::take(&mut self.held) {
                reject(out, late.source(), late.stamp_ns(), RejectReason::Backwards);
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
        let (_, dropped_aid) = self.reset();
        out.push(Step::Reset {
            stamp_ns: first,
            jump_s: ns_to_s(reference.unwrap_or(first).saturating_sub(first)),
            dropped_aid,
        });
        for i in held {
            self.push(i, out);
        }
        false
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

    /// Pairs every waiting aid sample the INS now covers, oldest first.
    fn release_pending(&mut self, out: &mut Vec<Step>) {
        while let Some(&aid) = self.pending.front() {
            let t = aid.stamp_ns.saturating_sub(self.latency_ns);
            let (Some(&(first, _)), Some(&(newest, _))) = (self.ins.front(), self.ins.back())
            else {
                return;
            };
            if newest < t {
                return;
            }
            // A full queue releases its oldest rather than dropping it.
            if self.pending.len() < self.max_pending && !self.optional_inputs_cover(t, newest) {
                return;
            }
            self.pending.pop_front();
            if t < first {
                reject(out, Source::Aid, aid.stamp_ns, RejectReason::OutOfBuffer);
                continue;
            }
            let Some(ins) = self.interpolate(t) else {
                reject(out, Source::Aid, aid.stamp_ns, RejectReason::InsGap);
                continue;
            };
            self.last_aid_ns = Some(aid.stamp_ns);
            let since = self.last_pair_t_ns.replace(t);
            let (attitude, specific_force) = self.imu_at(t, since);
            let position = self
                .fixes
                .iter()
                .rev()
                .find(|(s, ..)| *s <= t)
                .filter(|(s, ..)| t.saturating_sub(*s) <= MAX_POSITION_AGE_NS)
                .map(|&(_, lat, h)| (lat, h));
            out.push(Step::Pair(Box::new(Paired {
                aid,
                t_ns: t,
                ins,
                attitude,
                specific_force,
                position,
            })));
        }
    }

    /// Whether every configured optional input (IMU, position) that is flowing has a
    /// sample at or after `t`. One whose newest sample is more than
    /// [`MAX_OPTIONAL_WAIT_NS`] behind the INS (at `newest_ins`) is not waited for, nor
    /// one that has not come once the INS has run that long.
    fn optional_inputs_cover(&self, t: i64, newest_ins: i64) -> bool {
        let stalled_before = newest_ins.saturating_sub(MAX_OPTIONAL_WAIT_NS);
        let started_before = self.first_ins_ns.is_some_and(|f| f < stalled_before);
        let newest = [self.imu.back().map(|e| e.0), self.fixes.back().map(|p| p.0)];
        self.expect
            .iter()
            .zip(newest)
            .all(|(&expected, n)| match n {
                _ if !expected => true,
                Some(n) => n >= t || n < stalled_before,
                None => started_before,
            })
    }

    /// The IMU attitude at `t` (the newest sample at or before it, if recent) and the
    /// mean specific force of the samples in `(since, t]`.
    fn imu_at(&self, t: i64, since: Option<i64>) -> (Option<Matrix3<f64>>, Option<Vector3<f64>>) {
        let attitude = self
            .imu
            .iter()
            .rev()
            .find(|(s, ..)| *s <= t)
            .filter(|(s, ..)| t.saturating_sub(*s) <= MAX_ATTITUDE_AGE_NS)
            .map(|(_, c, _)| *c);
        let force = since.and_then(|since| {
            let (sum, n) = self
                .imu
                .iter()
                .filter(|(s, ..)| *s > since && *s <= t)
                .filter_map(|(_, _, f)| *f)
                .fold((Vector3::zeros(), 0u32), |(sum, n), f| (sum + f, n + 1));
            (n > 0).then(|| sum / f64::from(n))
        });
        (attitude, force)
    }

    /// INS velocity (ENU) at `t` (within the buffer), or None across a gap.
    fn interpolate(&self, t: i64) -> Option<[f64; 3]> {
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
        Some(std::array::from_fn(|k| v0[k] + a * (v1[k] - v0[k])))
    }
}

/// Whether the latitude moved from fix `a` to fix `b` (stamp ns, latitude rad, height
/// m) by more than [`MAX_GROUND_SPEED`] over their time apart, plus
/// [`POSITION_JUMP_MARGIN`].
fn jumps(a: (i64, f64, f64), b: (i64, f64, f64)) -> bool {
    let dt = ns_to_s(b.0.saturating_sub(a.0)).abs();
    let moved = (b.1 - a.1).abs() * MERIDIAN_RADIUS_MIN;
    moved > MAX_GROUND_SPEED * dt + POSITION_JUMP_MARGIN
}

fn finite(s: &VelocitySample) -> bool {
    s.velocity
        .iter()
        .all(|v| v.is_finite() && v.abs() < MAX_OBSERVATION)
}

fn reject(out: &mut Vec<Step>, source: Source, stamp_ns: i64, reason: RejectReason) {
    out.push(Step::Rejected {
        source,
        stamp_ns,
        reason,
    });
}

#[cfg(test)]
mod tests;
