//! Messages of the `ins_health_msgs` package. The `.msg` files in `msg/msg/` are the source
//! of truth: they are included here verbatim, and a test proves each struct's field names,
//! order and types equal its `.msg` file.

use serde::{Deserialize, Serialize};

use super::std::Header;
use super::{RosMsg, fixed_array};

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
}
ros_msg!(InsHealth, "ins_health_msgs/msg/InsHealth", INS_HEALTH_MSG);

impl InsHealth {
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
}
ros_msg!(SimTruth, "ins_health_msgs/msg/SimTruth", SIM_TRUTH_MSG);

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
