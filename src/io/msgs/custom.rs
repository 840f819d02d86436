//! Messages of the `ins_health_msgs` package. The `.msg` files in `msg/msg/` are the source
//! of truth: they are included here verbatim, and a test proves each struct's field names,
//! order and types equal its `.msg` file.

use serde::{Deserialize, Serialize};

use super::std::Header;
use super::{CdrError, RosMsg, decode_cdr, decode_cdr_counted, fixed_array};

/// `ins_health_msgs/msg/InsHealth` definition (`msg/msg/InsHealth.msg`).
pub(crate) const INS_HEALTH_MSG: &str = include_str!("../../../msg/msg/InsHealth.msg");
/// `ins_health_msgs/msg/ChannelHealth` definition.
pub(crate) const CHANNEL_HEALTH_MSG: &str = include_str!("../../../msg/msg/ChannelHealth.msg");
/// `ins_health_msgs/msg/InputCounters` definition.
pub(crate) const INPUT_COUNTERS_MSG: &str = include_str!("../../../msg/msg/InputCounters.msg");
/// `ins_health_msgs/msg/InputCount` definition.
pub(crate) const INPUT_COUNT_MSG: &str = include_str!("../../../msg/msg/InputCount.msg");
/// `ins_health_msgs/msg/SimTruth` definition.
pub(crate) const SIM_TRUTH_MSG: &str = include_str!("../../../msg/msg/SimTruth.msg");
/// `ins_health_msgs/msg/ChannelTruth` definition.
pub(crate) const CHANNEL_TRUTH_MSG: &str = include_str!("../../../msg/msg/ChannelTruth.msg");

/// `ins_health_msgs/msg/NominalEstimate` definition.
pub(crate) const NOMINAL_ESTIMATE_MSG: &str = include_str!("../../../msg/msg/NominalEstimate.msg");
/// `ins_health_msgs/msg/NominalChannel` definition.
pub(crate) const NOMINAL_CHANNEL_MSG: &str = include_str!("../../../msg/msg/NominalChannel.msg");

/// `ins_health_msgs/msg/InsHealth`: overall health with per-channel details.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct InsHealth {
    /// Stamp of the latest INS sample used; navigation frame.
    pub header: Header,
    /// Overall level ([`InsHealth::OK`], `WARN`, `ERROR`, `STALE`).
    pub level: u8,
    /// Human-readable summary.
    pub message: String,
    /// Per-channel health, "east" then "north".
    pub channels: Vec<ChannelHealth>,
    /// Input counters.
    pub inputs: InputCounters,
    /// `"paper"` or `"coupled"`.
    pub error_model: String,
    /// Azimuth error, rad (coupled model; 0 otherwise).
    pub azimuth_error: f64,
    /// Its SD, rad.
    pub azimuth_error_sigma: f64,
    /// Aid latency compensated, s.
    pub aid_latency_compensated: f64,
    /// Identified aid latency, s.
    pub aid_latency: f64,
    /// Its 95 % interval, s.
    pub aid_latency_lo: f64,
    /// Its 95 % interval, s.
    pub aid_latency_hi: f64,
    /// The attitude came from the INS's IMU.
    pub attitude_from_imu: bool,
    /// The latitude and height came from the INS.
    pub position_from_ins: bool,
    /// The coupled model's state (13 values; empty with the paper's model).
    pub coupled_state: Vec<f64>,
    /// Its standard deviations.
    pub coupled_sigma: Vec<f64>,
    /// The false-alarm budget, per channel-hour.
    pub false_alarms_per_hour: f64,
    /// GLR since start per channel.
    pub glr_since_start: Vec<f64>,
    /// Edge statistic per channel.
    pub edge_statistic: Vec<f64>,
    /// Its threshold.
    pub edge_threshold: f64,
    /// Drift below the box per channel (information).
    pub drift_below_box: Vec<bool>,
    /// The unit's other flights combined, per channel (empty without a ledger).
    pub unit_flights: Vec<u32>,
    /// Aid hours of the unit's combination, this flight's included, h.
    pub unit_hours: Vec<f64>,
    /// The unit's tau_w, s.
    pub unit_tau_w: Vec<f64>,
    /// Its 95 % interval, s.
    pub unit_tau_w_lo: Vec<f64>,
    /// Its 95 % interval, s.
    pub unit_tau_w_hi: Vec<f64>,
    /// The unit's sigma_w, rad/s.
    pub unit_sigma_w: Vec<f64>,
    /// Its 95 % interval, rad/s.
    pub unit_sigma_w_lo: Vec<f64>,
    /// Its 95 % interval, rad/s.
    pub unit_sigma_w_hi: Vec<f64>,
    /// The unit's q_w, rad^2/s^3.
    pub unit_q_w: Vec<f64>,
    /// Its 95 % interval, rad^2/s^3.
    pub unit_q_w_lo: Vec<f64>,
    /// Its 95 % interval, rad^2/s^3.
    pub unit_q_w_hi: Vec<f64>,
    /// Trend statistic of this flight against the unit's other flights.
    pub trend_statistic: Vec<f64>,
    /// Its threshold.
    pub trend_threshold: Vec<f64>,
    /// Above it: the unit's drift model changed.
    pub drift_model_changed: Vec<bool>,
}

/// Zero bytes appended to a message of an older `InsHealth` layout so that it decodes
/// as the current one: every field appended since is a sequence, and a zero length
/// (4 bytes, after at most 3 of alignment) reads as empty.
const APPENDED_SEQUENCES_PAD: usize = 7 * 14;
ros_msg!(InsHealth, "ins_health_msgs/msg/InsHealth", INS_HEALTH_MSG);

impl InsHealth {
    /// Decodes any layout this type has had: the current one, the one before the
    /// unit's fields, or the one of ins-health 0.1 (up to `inputs`, before the coupled
    /// model's fields were appended); fields a layout lacks take their defaults. Use it
    /// for bags of any age.
    ///
    /// # Errors
    /// [`CdrError`] when the bytes are neither.
    pub fn from_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        decode_cdr::<Self>(bytes).or_else(|e| {
            // The layout of ins-health 0.2-0.3 (before the unit's fields): it ends where
            // they begin, so each reads as empty. A message cut inside them is not
            // that layout and stays an error.
            let mut padded = Vec::with_capacity(bytes.len() + APPENDED_SEQUENCES_PAD);
            padded.extend_from_slice(bytes);
            padded.resize(bytes.len() + APPENDED_SEQUENCES_PAD, 0);
            // (0.1's bytes, shorter still, would read zeros as its later fields: an
            // error model it names tells the two apart.)
            if let Ok(m) = decode_cdr::<Self>(&padded)
                && m.unit_flights.is_empty()
                && m.drift_model_changed.is_empty()
                && matches!(m.error_model.as_str(), "paper" | "coupled")
            {
                return Ok(m);
            }
            // 0.1's layout ends at inputs.gaps: a longer message (a current one cut
            // short) is not it.
            // (A writer may pad the end to 4 bytes.)
            let counted: Result<(legacy::InsHealthV1, usize), _> = decode_cdr_counted(bytes);
            let Ok((v1, read)) = counted else {
                return Err(e);
            };
            if bytes.len().saturating_sub(read + 4) > 3 {
                return Err(e);
            }
            Ok(Self {
                header: v1.header,
                level: v1.level,
                message: v1.message,
                channels: v1.channels,
                inputs: InputCounters {
                    ins: v1.inputs.ins,
                    aid: v1.inputs.aid,
                    resets: v1.inputs.resets,
                    gaps: v1.inputs.gaps,
                    ..InputCounters::default()
                },
                error_model: "paper".into(),
                ..Self::default()
            })
        })
    }

    /// Level OK.
    pub const OK: u8 = 0;
    /// Level WARN.
    pub const WARN: u8 = 1;
    /// Level ERROR.
    pub const ERROR: u8 = 2;
    /// Level STALE.
    pub const STALE: u8 = 3;
}

/// `ins_health_msgs/msg/ChannelHealth`: health estimate of one horizontal channel (SI).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ChannelHealth {
    /// "east" or "north".
    pub axis: String,
    /// [dV (m/s), delta (rad), da (m/s^2), dw (rad/s)].
    #[serde(with = "fixed_array")]
    pub state: [f64; 4],
    /// 4x4 row-major state covariance.
    #[serde(with = "fixed_array")]
    pub covariance: [f64; 16],
    /// Drift correlation time estimate (s).
    pub tau_w: f64,
    /// Lower bound of `tau_w` (s).
    pub tau_w_lo: f64,
    /// Upper bound of `tau_w` (s).
    pub tau_w_hi: f64,
    /// Drift standard deviation estimate (rad/s).
    pub sigma_w: f64,
    /// Lower bound of `sigma_w` (rad/s).
    pub sigma_w_lo: f64,
    /// Upper bound of `sigma_w` (rad/s).
    pub sigma_w_hi: f64,
    /// Nominal correlation time (s).
    pub tau_w_nominal: f64,
    /// Nominal standard deviation (rad/s).
    pub sigma_w_nominal: f64,
    /// `tau_w - tau_w_nominal` (s).
    pub d_tau_w: f64,
    /// `sigma_w - sigma_w_nominal` (rad/s).
    pub d_sigma_w: f64,
    /// Driving-noise intensity `2 sigma^2 / tau` (rad^2/s^3).
    pub q_w: f64,
    /// Lower bound of `q_w` (rad^2/s^3).
    pub q_w_lo: f64,
    /// Upper bound of `q_w` (rad^2/s^3).
    pub q_w_hi: f64,
    /// GLR statistic.
    pub glr: f64,
    /// GLR threshold.
    pub glr_threshold: f64,
    /// Block NIS.
    pub nis_block: f64,
    /// NIS threshold.
    pub nis_threshold: f64,
    /// Latest velocity innovation (m/s).
    pub innovation: f64,
    /// Predicted standard deviation of the innovation (m/s).
    pub innovation_sigma: f64,
    /// Drift model mismatch detected.
    pub model_mismatch: bool,
    /// Innovations inconsistent with their covariance.
    pub output_inconsistent: bool,
    /// An identified parameter is at the edge of its interval.
    pub param_at_edge: bool,
    /// No recent input.
    pub stale: bool,
    /// Channel level (`InsHealth::OK` ...).
    pub level: u8,
    /// Human-readable reason.
    pub message: String,
}
ros_msg!(
    ChannelHealth,
    "ins_health_msgs/msg/ChannelHealth",
    CHANNEL_HEALTH_MSG
);

impl ChannelHealth {
    /// The names of the flags that are set, in the message's order.
    pub fn flag_names(&self) -> Vec<&'static str> {
        [
            (self.model_mismatch, "model mismatch"),
            (self.output_inconsistent, "output inconsistent"),
            (self.param_at_edge, "parameter at edge"),
            (self.stale, "stale"),
        ]
        .into_iter()
        .filter_map(|(on, name)| on.then_some(name))
        .collect()
    }
}

/// `ins_health_msgs/msg/InputCounters` and `InputCount` are the estimator's own
/// counters ([`crate::estimation::estimator::InputCounters`]): the message layout is
/// theirs, field for field (a test checks it against the `.msg` files).
pub use crate::estimation::estimator::{InputCount, InputCounters};
ros_msg!(
    InputCounters,
    "ins_health_msgs/msg/InputCounters",
    INPUT_COUNTERS_MSG
);
ros_msg!(
    InputCount,
    "ins_health_msgs/msg/InputCount",
    INPUT_COUNT_MSG
);

/// `ins_health_msgs/msg/SimTruth`: simulation ground truth.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct SimTruth {
    /// Simulated time; navigation frame.
    pub header: Header,
    /// Per-channel truth, "east" then "north".
    pub channels: Vec<ChannelTruth>,
    /// The true errors in the coupled model's order (strapdown simulation; else empty).
    pub coupled_state: Vec<f64>,
    /// The true aid latency, s.
    pub aid_latency: f64,
}
ros_msg!(SimTruth, "ins_health_msgs/msg/SimTruth", SIM_TRUTH_MSG);

impl SimTruth {
    /// Decodes the current layout or the one of ins-health 0.1 (without the coupled
    /// truth), as [`InsHealth::from_cdr`].
    ///
    /// # Errors
    /// [`CdrError`] when the bytes are neither.
    pub fn from_cdr(bytes: &[u8]) -> Result<Self, CdrError> {
        decode_cdr::<Self>(bytes).or_else(|e| {
            let v1: legacy::SimTruthV1 = decode_cdr(bytes).map_err(|_| e)?;
            Ok(Self {
                header: v1.header,
                channels: v1.channels,
                coupled_state: Vec::new(),
                aid_latency: 0.0,
            })
        })
    }
}

/// The layouts of ins-health 0.1, for reading its bags.
mod legacy {
    use serde::Deserialize;

    use super::{ChannelHealth, ChannelTruth, Header, InputCount};

    #[derive(Deserialize)]
    pub(super) struct InputCountersV1 {
        pub(super) ins: InputCount,
        pub(super) aid: InputCount,
        pub(super) resets: u64,
        pub(super) gaps: u64,
    }

    #[derive(Deserialize)]
    pub(super) struct InsHealthV1 {
        pub(super) header: Header,
        pub(super) level: u8,
        pub(super) message: String,
        pub(super) channels: Vec<ChannelHealth>,
        pub(super) inputs: InputCountersV1,
    }

    #[derive(Deserialize)]
    pub(super) struct SimTruthV1 {
        pub(super) header: Header,
        pub(super) channels: Vec<ChannelTruth>,
    }
}

/// `ins_health_msgs/msg/ChannelTruth`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct ChannelTruth {
    /// "east" or "north".
    pub axis: String,
    /// True [dV (m/s), delta (rad), da (m/s^2), dw (rad/s)].
    #[serde(with = "fixed_array")]
    pub state: [f64; 4],
    /// True drift correlation time (s).
    pub tau_w: f64,
    /// True drift standard deviation (rad/s).
    pub sigma_w: f64,
}
ros_msg!(
    ChannelTruth,
    "ins_health_msgs/msg/ChannelTruth",
    CHANNEL_TRUTH_MSG
);

/// `ins_health_msgs/msg/NominalEstimate`: the plain nominal filter's estimates.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NominalEstimate {
    /// The aid sample's stamp; navigation frame.
    pub header: Header,
    /// Per-channel estimates, "east" then "north".
    pub channels: Vec<NominalChannel>,
}
ros_msg!(
    NominalEstimate,
    "ins_health_msgs/msg/NominalEstimate",
    NOMINAL_ESTIMATE_MSG
);

/// `ins_health_msgs/msg/NominalChannel`: one channel of the plain nominal filter (SI).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct NominalChannel {
    /// "east" or "north".
    pub axis: String,
    /// [dV (m/s), delta (rad), da (m/s^2), dw (rad/s)].
    #[serde(with = "fixed_array")]
    pub state: [f64; 4],
    /// 4x4 row-major state covariance.
    #[serde(with = "fixed_array")]
    pub covariance: [f64; 16],
    /// Velocity innovation (m/s).
    pub innovation: f64,
    /// Its predicted standard deviation (m/s).
    pub innovation_sigma: f64,
    /// Gyro-drift correlation time of the filter (s).
    pub tau_w: f64,
    /// Gyro-drift standard deviation of the filter (rad/s).
    pub sigma_w: f64,
}
ros_msg!(
    NominalChannel,
    "ins_health_msgs/msg/NominalChannel",
    NOMINAL_CHANNEL_MSG
);
