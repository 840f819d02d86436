//! An update's channels, input counters and coupled model as
//! `diagnostic_msgs/DiagnosticArray`: one status per task, plain-number values.

use super::Z95;
use crate::estimation::estimator::{ChannelOutput, CoupledOutput, InputCounters, Thresholds};
use crate::estimation::health::Level;
use crate::estimation::units::DEG_PER_HOUR;
use crate::io::msgs::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};
use crate::ledger::UnitNow;

/// Name prefix of every diagnostic status by default: the node's name. As
/// diagnostic_updater does, a node renamed with `__node` names its statuses after its
/// real name (`Pipeline::set_node_name`), so two instances do not collide.
pub(crate) const DIAGNOSTIC_PREFIX: &str = "ins_health";

fn kv(key: &str, value: impl std::fmt::Display) -> KeyValue {
    KeyValue {
        key: key.to_string(),
        value: value.to_string(),
    }
}

/// What the diagnostics report of one channel: its current level and reason (they can
/// change without an update, e.g. STALE) and its latest update, if any.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChannelStatus<'a> {
    /// Current level.
    pub level: Level,
    /// Current reason.
    pub reason: &'a str,
    /// Latest output.
    pub output: Option<&'a ChannelOutput>,
    /// The thresholds in force.
    pub thresholds: &'a Thresholds,
    /// The unit with this flight (a unit ledger is on).
    pub unit: Option<&'a UnitNow>,
}

/// A diagnostics key from words: lower case, spaces and dashes to underscores.
fn key(words: &str) -> String {
    words
        .chars()
        .map(|c| match c {
            ' ' | '-' => '_',
            c => c.to_ascii_lowercase(),
        })
        .collect()
}

fn channel_status(
    prefix: &str,
    axis: &str,
    s: &ChannelStatus<'_>,
    hardware_id: &str,
) -> DiagnosticStatus {
    let mut values = Vec::new();
    if let Some(o) = s.output {
        let id = &o.identification;
        let dh = |x: f64| x / DEG_PER_HOUR;
        // One plain number (or true/false) per key, the unit in the key's suffix, so
        // that dashboards (Foxglove, PlotJuggler, rqt_plot) plot them as they are.
        values.extend([
            kv("sigma_w_deg_h", format_args!("{:.6}", dh(id.sigma))),
            kv("sigma_w_lo_deg_h", format_args!("{:.6}", dh(id.sigma_lo))),
            kv("sigma_w_hi_deg_h", format_args!("{:.6}", dh(id.sigma_hi))),
            kv("tau_w_s", format_args!("{:.1}", id.tau)),
            kv("tau_w_lo_s", format_args!("{:.1}", id.tau_lo)),
            kv("tau_w_hi_s", format_args!("{:.1}", id.tau_hi)),
            kv(
                "sigma_w_nominal_deg_h",
                format_args!("{:.6}", dh(o.nominal_sigma)),
            ),
            kv("tau_w_nominal_s", format_args!("{:.1}", o.nominal_tau)),
            kv("glr", format_args!("{:.3}", o.glr)),
            kv("glr_threshold", format_args!("{:.3}", s.thresholds.glr)),
            kv("glr_since_start", format_args!("{:.3}", o.glr_since_start)),
            kv("block_nis", format_args!("{:.3}", o.nis_block)),
            kv(
                "block_nis_threshold",
                format_args!("{:.3}", s.thresholds.nis_raise),
            ),
            kv("edge_statistic", format_args!("{:.3}", o.edge_statistic)),
            kv("edge_threshold", format_args!("{:.3}", s.thresholds.edge)),
            kv("tilt_mrad", format_args!("{:.6}", o.state[1] * 1e3)),
            kv(
                "tilt_sigma_mrad",
                format_args!("{:.6}", o.covariance[5].max(0.0).sqrt() * 1e3),
            ),
            kv("gyro_drift_deg_h", format_args!("{:.6}", dh(o.state[3]))),
            kv("innovation_m_s", format_args!("{:.6}", o.innovation)),
            kv(
                "innovation_sigma_m_s",
                format_args!("{:.6}", o.innovation_sigma),
            ),
            kv("model_mismatch", o.flags.model_mismatch),
            kv("output_inconsistent", o.flags.output_inconsistent),
            kv("param_at_edge", o.flags.param_at_edge),
            kv("drift_below_box", o.flags.drift_below_box),
            kv("stale", s.level == Level::Stale),
            kv("alarms_model_mismatch", o.alarms.mismatch),
            kv("alarms_output_inconsistent", o.alarms.inconsistent),
            kv("alarms_param_at_edge", o.alarms.edge),
            kv(
                "false_alarms_per_hour",
                format_args!("{}", s.thresholds.budget),
            ),
        ]);
    }
    // The unit's combined identification (its other flights in the ledger and this
    // one) and the trend test: present only with a unit ledger.
    if let Some(u) = s.unit {
        let (id, dh) = (&u.identification, |x: f64| x / DEG_PER_HOUR);
        values.extend([
            kv("unit_flights", u.flights),
            kv("unit_hours", format_args!("{:.3}", u.hours)),
            kv("unit_tau_w_s", format_args!("{:.1}", id.tau)),
            kv("unit_tau_w_lo_s", format_args!("{:.1}", id.tau_lo)),
            kv("unit_tau_w_hi_s", format_args!("{:.1}", id.tau_hi)),
            kv("unit_sigma_w_deg_h", format_args!("{:.5}", dh(id.sigma))),
            kv(
                "unit_sigma_w_lo_deg_h",
                format_args!("{:.5}", dh(id.sigma_lo)),
            ),
            kv(
                "unit_sigma_w_hi_deg_h",
                format_args!("{:.5}", dh(id.sigma_hi)),
            ),
            kv("unit_q_w_rad2_s3", format_args!("{:e}", id.q)),
            kv("trend_statistic", format_args!("{:.3}", u.trend_statistic)),
            kv("trend_threshold", format_args!("{:.3}", u.trend_threshold)),
            kv("drift_model_changed", u.drift_model_changed()),
        ]);
    }
    DiagnosticStatus {
        level: s.level.as_u8(),
        name: format!("{prefix}: {axis} channel"),
        message: s.reason.to_string(),
        hardware_id: hardware_id.to_string(),
        values,
    }
}

/// What the inputs status says of one optional input (IMU, position).
#[derive(Debug, Clone, Default)]
pub(crate) struct OptionalInput {
    /// Its topic is configured (its counts are reported).
    pub configured: bool,
    /// How long the coupled model's updates have not used it, s (None: not watched).
    pub unused_s: Option<f64>,
    /// Why it is unused and what the model does without it, when that has lasted
    /// long enough to report (the status is WARN then).
    pub warning: Option<String>,
}

fn inputs_status(
    prefix: &str,
    c: &InputCounters,
    optional: &[OptionalInput; 2],
    hardware_id: &str,
) -> DiagnosticStatus {
    let mut values = Vec::new();
    let inputs = [
        ("INS", &c.ins, true),
        ("aid", &c.aid, true),
        ("IMU", &c.imu, optional[0].configured),
        ("position", &c.position, optional[1].configured),
    ];
    for (name, n, _) in inputs.into_iter().filter(|i| i.2) {
        values.push(kv(&key(&format!("{name} accepted")), n.accepted));
        for (reason, v) in n.by_reason() {
            values.push(kv(&key(&format!("{name} rejected {reason}")), v));
        }
    }
    values.push(kv("resets", c.resets));
    values.push(kv("aid_gaps", c.gaps));
    for (name, o) in ["imu", "position"].iter().zip(optional) {
        if let Some(s) = o.unused_s {
            values.push(kv(&format!("{name}_unused_s"), format_args!("{s:.1}")));
        }
    }
    let rejected = c.ins.rejected() + c.aid.rejected();
    let warnings: Vec<&str> = optional
        .iter()
        .filter_map(|o| o.warning.as_deref())
        .collect();
    let level = if rejected > 0 && c.aid.accepted == 0 {
        Level::Error
    } else if !warnings.is_empty() {
        Level::Warn
    } else {
        Level::Ok
    };
    let mut message = format!(
        "INS {} accepted, {} rejected; aid {} accepted, {} rejected",
        c.ins.accepted,
        c.ins.rejected(),
        c.aid.accepted,
        c.aid.rejected()
    );
    for (name, n, _) in inputs[2..].iter().filter(|i| i.2) {
        message.push_str(&format!(
            "; {name} {} accepted, {} rejected",
            n.accepted,
            n.rejected()
        ));
    }
    for w in warnings {
        message.push_str("; ");
        message.push_str(w);
    }
    DiagnosticStatus {
        level: level.as_u8(),
        name: format!("{prefix}: inputs"),
        message,
        hardware_id: hardware_id.to_string(),
        values,
    }
}

/// The coupled model's own status: azimuth, aid latency, where the attitude and the
/// position come from. Its level is OK: what it reports is information; the channels
/// carry the verdict. Before the model's first update it is there too (a dashboard
/// sees the same statuses in every message), saying so, with only the position source.
fn coupled_status(
    prefix: &str,
    (c, position): (Option<&CoupledOutput>, &str),
    hardware_id: &str,
) -> DiagnosticStatus {
    let name = format!("{prefix}: coupled model");
    let Some(c) = c else {
        return DiagnosticStatus {
            level: Level::Ok.as_u8(),
            name,
            message: format!("no update yet; latitude from {position}"),
            hardware_id: hardware_id.to_string(),
            values: vec![kv("position_source", position)],
        };
    };
    let pu = crate::estimation::coupled::model::PU;
    let (lo, hi) = (
        c.latency - Z95 * c.latency_sigma,
        c.latency + Z95 * c.latency_sigma,
    );
    let attitude = if c.attitude_from_imu {
        "INS IMU"
    } else {
        "flight path (no IMU attitude)"
    };
    DiagnosticStatus {
        level: Level::Ok.as_u8(),
        name,
        message: format!(
            "azimuth error {:.3} mrad (sd {:.3}); aid latency {:.3} s [{lo:.3}, {hi:.3}]; attitude from {attitude}; latitude from {position}",
            c.state[pu] * 1e3,
            c.sigma[pu] * 1e3,
            c.latency
        ),
        hardware_id: hardware_id.to_string(),
        values: vec![
            kv(
                "azimuth_error_mrad",
                format_args!("{:.6}", c.state[pu] * 1e3),
            ),
            kv(
                "azimuth_error_sigma_mrad",
                format_args!("{:.6}", c.sigma[pu] * 1e3),
            ),
            kv("aid_latency_s", format_args!("{:.6}", c.latency)),
            kv("aid_latency_lo_s", format_args!("{lo:.6}")),
            kv("aid_latency_hi_s", format_args!("{hi:.6}")),
            kv(
                "aid_latency_compensated_s",
                format_args!("{:.6}", c.latency_compensated),
            ),
            kv("attitude_source", attitude),
            kv("position_source", position),
        ],
    }
}

/// The channels' levels combined as `diagnostic_aggregator` does ([`Level::combine`]),
/// the same level as `InsHealth.level`; the message is the worst channel's reason.
fn overall_status(
    prefix: &str,
    channels: &[ChannelStatus<'_>; 2],
    hardware_id: &str,
) -> DiagnosticStatus {
    let level = Level::combine(channels.iter().map(|c| c.level));
    let w = usize::from(channels[1].level > channels[0].level);
    DiagnosticStatus {
        level: level.as_u8(),
        name: format!("{prefix}: overall"),
        message: format!(
            "{}: {}",
            crate::estimation::estimator::AXES[w],
            channels[w].reason
        ),
        hardware_id: hardware_id.to_string(),
        values: vec![kv(
            "rule",
            "worst channel level; STALE counts as ERROR unless every channel is STALE",
        )],
    }
}

/// A `diagnostic_msgs/DiagnosticArray` at `stamp_ns`, statuses named
/// `<prefix>: <task>` as diagnostic_updater names them (`prefix` the node's name): one
/// per channel (`ins_health: east channel`, `ins_health: north channel`),
/// `ins_health: inputs` (with the IMU and position inputs when they are configured),
/// and with the coupled model `ins_health: coupled model` (from the first message on,
/// before its first update too); last `ins_health: overall`, the channels combined. Values are one plain number, `true`/`false` or word per key,
/// the unit in the key (`tau_w_s`, `sigma_w_lo_deg_h`). The coupled model's output
/// comes with where its latitude comes from, in words.
pub(crate) fn diagnostics_msg(
    (stamp_ns, prefix): (i64, &str),
    channels: &[ChannelStatus<'_>; 2],
    counters: &InputCounters,
    (optional, coupled): ([OptionalInput; 2], Option<(Option<&CoupledOutput>, &str)>),
    hardware_id: &str,
) -> DiagnosticArray {
    let mut status: Vec<DiagnosticStatus> = channels
        .iter()
        .zip(crate::estimation::estimator::AXES)
        .map(|(s, axis)| channel_status(prefix, axis, s, hardware_id))
        .collect();
    status.push(inputs_status(prefix, counters, &optional, hardware_id));
    if let Some(c) = coupled {
        status.push(coupled_status(prefix, c, hardware_id));
    }
    status.push(overall_status(prefix, channels, hardware_id));
    DiagnosticArray {
        header: Header {
            stamp: Time::from_nanos(stamp_ns),
            frame_id: String::new(),
        },
        status,
    }
}
