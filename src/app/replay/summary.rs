//! The summary of a replay: level changes, final identification, counters, and what
//! went wrong with the bag, printed as text or serialised as JSON.

use std::fmt::Write as _;
use std::path::PathBuf;

use crate::estimation::estimator::InputCounters;
use crate::estimation::health::Level;
use crate::io::topics;

/// A level change, for the summary.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LevelChange {
    /// Seconds from the first message's log time to the change's stamp.
    pub t_s: f64,
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// "east" or "north".
    pub channel: &'static str,
    /// Previous level.
    pub from: Level,
    /// New level.
    pub to: Level,
    /// Why.
    pub reason: String,
}

/// One channel's identified model at the end, with its interval.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FinalChannel {
    /// "east" or "north".
    pub channel: &'static str,
    /// Level.
    pub level: Level,
    /// Identified sigma_w, deg/h.
    pub sigma_w_deg_h: f64,
    /// Its interval, deg/h.
    pub sigma_w_interval_deg_h: [f64; 2],
    /// Identified tau_w, s.
    pub tau_w_s: f64,
    /// Its interval, s.
    pub tau_w_interval_s: [f64; 2],
    /// Nominal sigma_w, deg/h.
    pub nominal_sigma_w_deg_h: f64,
    /// Nominal tau_w, s.
    pub nominal_tau_w_s: f64,
    /// GLR statistic.
    pub glr: f64,
    /// Reason for the level.
    pub reason: String,
}

/// What [`super::replay`] did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ReplaySummary {
    /// Input bag.
    pub input: PathBuf,
    /// The `.mcap` written.
    pub output: PathBuf,
    /// INS topic used.
    pub ins_topic: String,
    /// Aid topic used.
    pub aid_topic: String,
    /// IMU topic configured (`imu_topic`), if any.
    pub imu_topic: Option<String>,
    /// INS position topic configured (`position_topic`), if any.
    pub position_topic: Option<String>,
    /// The error model run (`error_model`: "coupled" or "paper").
    pub error_model: &'static str,
    /// Messages read from the bag (all topics).
    pub messages_read: u64,
    /// Messages on the input topics.
    pub input_messages: u64,
    /// `/ins_health/state` messages written.
    pub states: u64,
    /// `/diagnostics` messages written.
    pub diagnostics: u64,
    /// `/ins_health/nominal` messages written (0 without `with_nominal`).
    pub nominal: u64,
    /// Message time covered, s.
    pub duration_s: f64,
    /// Level changes, in order.
    pub level_changes: Vec<LevelChange>,
    /// Final identification per channel.
    pub channels: Vec<FinalChannel>,
    /// Input counters at the end.
    pub counters: InputCounters,
    /// Inputs still waiting when the bag ended, neither accepted nor rejected: INS
    /// samples after the last aid sample, and aid samples of the coupled model's last,
    /// open update period (`coupled_update_period`). With the counters, every input
    /// message is accounted for.
    pub waiting_at_end: WaitingAtEnd,
    /// Undecodable messages (the first few quoted, with file, topic and position).
    pub decode_errors: Vec<String>,
    /// Problems with the bag: damage and notes from the reader.
    pub bag_notes: Vec<String>,
}

/// Inputs taken but not processed when the bag ended ([`ReplaySummary::waiting_at_end`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct WaitingAtEnd {
    /// INS velocity samples.
    pub ins: u64,
    /// Aid velocity samples.
    pub aid: u64,
}

/// The overall level over a replay: the channels' levels combined as
/// `diagnostic_aggregator` does ([`Level::combine`]), the same rule as `InsHealth.level`
/// and the `ins_health: overall` status.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct OverallLevel {
    /// At the end.
    pub last: Level,
    /// Fraction of the message time at OK, WARN, ERROR, STALE.
    pub time: [f64; 4],
    /// Changes.
    pub changes: u64,
}

impl ReplaySummary {
    /// The summary as pretty JSON, with the overall level ([`Self::overall`]) as the
    /// key `overall`.
    ///
    /// # Errors
    /// When a value cannot be represented in JSON (not expected: every field is plain).
    pub fn to_json(&self) -> serde_json::Result<String> {
        let mut v = serde_json::to_value(self)?;
        if let serde_json::Value::Object(m) = &mut v {
            m.insert("overall".into(), serde_json::to_value(self.overall())?);
        }
        serde_json::to_string_pretty(&v)
    }

    /// The overall level's history, from the channels' level changes (both channels
    /// start at OK).
    pub fn overall(&self) -> OverallLevel {
        let mut channels = [Level::Ok; 2];
        let mut level = Level::Ok;
        let (mut time, mut changes, mut t0) = ([0.0; 4], 0, 0.0);
        for c in &self.level_changes {
            let k = usize::from(c.channel != crate::estimation::estimator::AXES[0]);
            channels[k] = c.to;
            let now = Level::combine(channels);
            if now != level {
                time[level.as_u8() as usize] += (c.t_s - t0).max(0.0);
                t0 = c.t_s;
                level = now;
                changes += 1;
            }
        }
        time[level.as_u8() as usize] += (self.duration_s - t0).max(0.0);
        let total: f64 = time.iter().sum();
        OverallLevel {
            last: level,
            time: time.map(|x| if total > 0.0 { x / total } else { 0.0 }),
            changes,
        }
    }
}

fn fmt_t(t: f64) -> String {
    let s = t.max(0.0);
    format!(
        "{:02}:{:02}:{:06.3}",
        (s / 3600.0) as u64,
        ((s % 3600.0) / 60.0) as u64,
        s % 60.0
    )
}

impl std::fmt::Display for ReplaySummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "replay of {} -> {}",
            self.input.display(),
            self.output.display()
        )?;
        let mut inputs = format!("INS {}, aid {}", self.ins_topic, self.aid_topic);
        for (name, topic) in [("IMU", &self.imu_topic), ("position", &self.position_topic)] {
            if let Some(t) = topic {
                write!(inputs, ", {name} {t}")?;
            }
        }
        writeln!(
            f,
            "  {} messages read, {} on the inputs ({inputs}), {:.1} s of message time; {} model; wrote {} states, {} diagnostics",
            self.messages_read,
            self.input_messages,
            self.duration_s,
            self.error_model,
            self.states,
            self.diagnostics
        )?;
        if self.nominal > 0 {
            writeln!(
                f,
                "  wrote {} plain nominal filter estimates ({})",
                self.nominal,
                topics::NOMINAL
            )?;
        }
        writeln!(
            f,
            "level changes (time from start, channel, from -> to, reason):"
        )?;
        if self.level_changes.is_empty() {
            writeln!(f, "  none")?;
        }
        for c in &self.level_changes {
            writeln!(
                f,
                "  {} {:5} {} -> {}: {}",
                fmt_t(c.t_s),
                c.channel,
                c.from,
                c.to,
                c.reason
            )?;
        }
        let o = self.overall();
        let pct = |x: f64| 100.0 * x;
        writeln!(
            f,
            "overall level (worst channel; STALE counts as ERROR unless both are STALE): {} at the end; OK {:.1} %, WARN {:.1} %, ERROR {:.1} %, STALE {:.1} % of the time; {} change(s)",
            o.last,
            pct(o.time[0]),
            pct(o.time[1]),
            pct(o.time[2]),
            pct(o.time[3]),
            o.changes
        )?;
        writeln!(f, "final identified gyro drift (95% intervals):")?;
        for c in &self.channels {
            writeln!(
                f,
                "  {:5} {:5} sigma_w {:.3} deg/h [{:.3}, {:.3}], tau_w {:.0} s [{:.0}, {:.0}] (nominal {:.3} deg/h, {:.0} s; GLR {:.1})",
                c.channel,
                c.level.name(),
                c.sigma_w_deg_h,
                c.sigma_w_interval_deg_h[0],
                c.sigma_w_interval_deg_h[1],
                c.tau_w_s,
                c.tau_w_interval_s[0],
                c.tau_w_interval_s[1],
                c.nominal_sigma_w_deg_h,
                c.nominal_tau_w_s,
                c.glr
            )?;
        }
        writeln!(f, "inputs:")?;
        let c = &self.counters;
        let optional = |n: &crate::estimation::estimator::InputCount| n.accepted + n.rejected() > 0;
        let inputs = [
            ("INS", &c.ins, true),
            ("aid", &c.aid, true),
            ("IMU", &c.imu, optional(&c.imu)),
            ("position", &c.position, optional(&c.position)),
        ];
        for (name, n, _) in inputs.into_iter().filter(|i| i.2) {
            write!(
                f,
                "  {name}: {} accepted, {} rejected",
                n.accepted,
                n.rejected()
            )?;
            let reasons = n.by_reason();
            let parts: Vec<String> = reasons
                .iter()
                .filter(|r| r.1 > 0)
                .map(|(r, v)| format!("{r} {v}"))
                .collect();
            if parts.is_empty() {
                writeln!(f)?;
            } else {
                writeln!(f, " ({})", parts.join(", "))?;
            }
        }
        writeln!(
            f,
            "  resets {}, aid gaps {}",
            self.counters.resets, self.counters.gaps
        )?;
        let w = self.waiting_at_end;
        if w.ins + w.aid > 0 {
            writeln!(
                f,
                "  waiting when the bag ended (not processed): INS {}, aid {}",
                w.ins, w.aid
            )?;
        }
        if !self.decode_errors.is_empty() {
            writeln!(f, "undecodable messages:")?;
            for e in &self.decode_errors {
                writeln!(f, "  {e}")?;
            }
        }
        if !self.bag_notes.is_empty() {
            writeln!(f, "bag reader notes:")?;
            for n in &self.bag_notes {
                writeln!(f, "  {n}")?;
            }
        }
        Ok(())
    }
}
