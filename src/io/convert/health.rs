//! An [`Update`] as `ins_health_msgs/msg/InsHealth`: the channels as `ChannelHealth`,
//! the coupled model's fields.

use super::Z95;
use crate::estimation::coupled::model::published;
use crate::estimation::estimator::{ChannelOutput, CoupledOutput, Thresholds, Update};
use crate::io::msgs::{self, ChannelHealth, Header, Time};
use crate::ledger::UnitNow;

/// `frame_id` of the `InsHealth` header by default (parameter `frame_id`): the
/// navigation frame the channels are in.
pub(crate) const HEALTH_FRAME_ID: &str = "enu";

/// One channel as a `ChannelHealth`, with `message` its reason (from
/// [`ChannelOutput::reason`]: formatting it is costly, so callers compute it once).
pub(crate) fn channel_msg(
    axis: &str,
    o: &ChannelOutput,
    thresholds: &Thresholds,
    message: String,
) -> ChannelHealth {
    let id = &o.identification;
    ChannelHealth {
        axis: axis.to_string(),
        state: o.state,
        covariance: o.covariance,
        tau_w: id.tau,
        tau_w_lo: id.tau_lo,
        tau_w_hi: id.tau_hi,
        sigma_w: id.sigma,
        sigma_w_lo: id.sigma_lo,
        sigma_w_hi: id.sigma_hi,
        tau_w_nominal: o.nominal_tau,
        sigma_w_nominal: o.nominal_sigma,
        d_tau_w: id.d_tau,
        d_sigma_w: id.d_sigma,
        q_w: id.q,
        q_w_lo: id.q_lo,
        q_w_hi: id.q_hi,
        glr: o.glr,
        glr_threshold: thresholds.glr,
        nis_block: o.nis_block,
        nis_threshold: thresholds.nis_raise,
        innovation: o.innovation,
        innovation_sigma: o.innovation_sigma,
        model_mismatch: o.flags.model_mismatch,
        output_inconsistent: o.flags.output_inconsistent,
        param_at_edge: o.flags.param_at_edge,
        stale: o.flags.stale,
        level: o.level.as_u8(),
        message,
    }
}

/// Index of the worst channel (east on a tie).
fn worst(u: &Update) -> usize {
    usize::from(u.channels[1].level > u.channels[0].level)
}

/// An update as `ins_health_msgs/msg/InsHealth`: header stamp the aid stamp, frame
/// [`HEALTH_FRAME_ID`]; message the worst channel's reason. `reasons` are the
/// channels' [`ChannelOutput::reason`]s.
pub(crate) fn health_msg(
    u: &Update,
    thresholds: &Thresholds,
    reasons: &[String; 2],
) -> msgs::InsHealth {
    let channels: Vec<ChannelHealth> = u
        .channels
        .iter()
        .zip(crate::estimation::estimator::AXES)
        .zip(reasons)
        .map(|((o, axis), r)| channel_msg(axis, o, thresholds, r.clone()))
        .collect();
    let w = worst(u);
    let message = format!(
        "{}: {}",
        crate::estimation::estimator::AXES[w],
        channels[w].message
    );
    msgs::InsHealth {
        header: Header {
            stamp: Time::from_nanos(u.stamp_ns),
            frame_id: HEALTH_FRAME_ID.to_string(),
        },
        level: u.level.as_u8(),
        message,
        channels,
        inputs: u.counters,
        false_alarms_per_hour: thresholds.budget,
        glr_since_start: u.channels.iter().map(|c| c.glr_since_start).collect(),
        edge_statistic: u.channels.iter().map(|c| c.edge_statistic).collect(),
        edge_threshold: thresholds.edge,
        drift_below_box: u.channels.iter().map(|c| c.flags.drift_below_box).collect(),
        ..coupled_fields(u.coupled.as_ref())
    }
}

/// The `InsHealth` fields of the coupled model (the rest default).
fn coupled_fields(c: Option<&CoupledOutput>) -> msgs::InsHealth {
    let Some(c) = c else {
        return msgs::InsHealth {
            error_model: "paper".into(),
            ..msgs::InsHealth::default()
        };
    };
    let pu = crate::estimation::coupled::model::PU;
    msgs::InsHealth {
        error_model: "coupled".into(),
        azimuth_error: c.state[pu],
        azimuth_error_sigma: c.sigma[pu],
        aid_latency_compensated: c.latency_compensated,
        aid_latency: c.latency,
        aid_latency_lo: c.latency - Z95 * c.latency_sigma,
        aid_latency_hi: c.latency + Z95 * c.latency_sigma,
        attitude_from_imu: c.attitude_from_imu,
        position_from_ins: c.position_from_ins,
        coupled_state: published(&c.state).to_vec(),
        coupled_sigma: published(&c.sigma).to_vec(),
        ..msgs::InsHealth::default()
    }
}

/// The unit's fields of an `InsHealth` (a unit ledger is on): one entry per channel,
/// zeros for a channel without a value yet.
pub(crate) fn unit_fields(h: &mut msgs::InsHealth, unit: &[Option<UnitNow>; 2]) {
    let each = |f: &dyn Fn(&UnitNow) -> f64| -> Vec<f64> {
        unit.iter().map(|u| u.as_ref().map_or(0.0, f)).collect()
    };
    h.unit_flights = unit
        .iter()
        .map(|u| {
            u.as_ref()
                .map_or(0, |u| u32::try_from(u.flights).unwrap_or(u32::MAX))
        })
        .collect();
    h.unit_hours = each(&|u| u.hours);
    h.unit_tau_w = each(&|u| u.identification.tau);
    h.unit_tau_w_lo = each(&|u| u.identification.tau_lo);
    h.unit_tau_w_hi = each(&|u| u.identification.tau_hi);
    h.unit_sigma_w = each(&|u| u.identification.sigma);
    h.unit_sigma_w_lo = each(&|u| u.identification.sigma_lo);
    h.unit_sigma_w_hi = each(&|u| u.identification.sigma_hi);
    h.unit_q_w = each(&|u| u.identification.q);
    h.unit_q_w_lo = each(&|u| u.identification.q_lo);
    h.unit_q_w_hi = each(&|u| u.identification.q_hi);
    h.trend_statistic = each(&|u| u.trend_statistic);
    h.trend_threshold = each(&|u| u.trend_threshold);
    h.drift_model_changed = unit
        .iter()
        .map(|u| u.as_ref().is_some_and(UnitNow::drift_model_changed))
        .collect();
}
