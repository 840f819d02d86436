//! The estimator's API types: inputs, rejection reasons and counters, what a channel
//! reports at an aid update (with the reason text of its level), and the events.

use nalgebra::{Matrix4, Vector4};

use crate::estimation::bank::Identification;
use crate::estimation::health::{Alarms, Flags, Level};
use crate::estimation::params::Frame;
use crate::estimation::units::DEG_PER_HOUR;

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
    pub(crate) fn east_north(&self) -> [f64; 2] {
        match self.frame {
            Frame::Enu => [self.velocity[0], self.velocity[1]],
            Frame::Ned => [self.velocity[1], self.velocity[0]],
        }
    }

    /// East, north and up components, m/s.
    pub(crate) fn enu(&self) -> [f64; 3] {
        let v = self.velocity;
        match self.frame {
            Frame::Enu => v,
            Frame::Ned => [v[1], v[0], -v[2]],
        }
    }

    /// East and north variances when valid (finite, positive), (m/s)^2.
    pub(crate) fn east_north_variance(&self) -> Option<[f64; 2]> {
        let v = self.variance?;
        let v = match self.frame {
            Frame::Enu => v,
            Frame::Ned => [v[1], v[0]],
        };
        v.iter().all(|x| x.is_finite() && *x > 0.0).then_some(v)
    }
}

/// How far a quaternion's norm may be from 1 before it is refused rather than
/// normalised: a float32 round trip or a few digits printed lose about 1e-7; a
/// quaternion of norm 0.7 or 1.4 is no rotation anyone meant (a zero one: an
/// orientation never filled in).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// The INS's attitude and specific force (`sensor_msgs/Imu` with orientation), used
/// by the coupled model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ImuSample {
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// Orientation of the body in `frame`, a quaternion `[x, y, z, w]` with
    /// `v_frame = q v_body`; one whose norm is further than [`QUATERNION_NORM_TOLERANCE`]
    /// from 1 (a zero one: never filled in) is rejected as `non_finite`.
    pub orientation: [f64; 4],
    /// Specific force in body axes, m/s^2, when the message carries it.
    pub specific_force: Option<[f64; 3]>,
    /// World frame of the orientation.
    pub frame: Frame,
}

impl ImuSample {
    /// Body-to-ENU rotation, or None for a quaternion that is not finite or not of
    /// unit length within [`QUATERNION_NORM_TOLERANCE`].
    pub(crate) fn attitude_enu(&self) -> Option<nalgebra::Matrix3<f64>> {
        let [x, y, z, w] = self.orientation;
        let n = (x * x + y * y + z * z + w * w).sqrt();
        if !(n.is_finite() && (n - 1.0).abs() <= QUATERNION_NORM_TOLERANCE) {
            return None;
        }
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let c = q.to_rotation_matrix().into_inner();
        Some(match self.frame {
            Frame::Enu => c,
            Frame::Ned => crate::estimation::coupled::kinematics::enu_from_ned() * c,
        })
    }
}

/// The INS's position (`sensor_msgs/NavSatFix`), used by the coupled model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PositionSample {
    /// Stamp, ns.
    pub stamp_ns: i64,
    /// Latitude, rad.
    pub latitude: f64,
    /// Longitude, rad.
    pub longitude: f64,
    /// Ellipsoidal height, m.
    pub height: f64,
}

/// Which input a sample came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The INS velocity.
    Ins,
    /// The aid velocity.
    Aid,
    /// The INS's IMU (attitude, specific force).
    Imu,
    /// The INS's position.
    Position,
}

/// An input to the estimator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// INS velocity.
    Ins(VelocitySample),
    /// Aid velocity.
    Aid(VelocitySample),
    /// INS attitude and specific force.
    Imu(ImuSample),
    /// INS position.
    Position(PositionSample),
}

impl Input {
    /// The sample's stamp, ns.
    #[must_use]
    pub fn stamp_ns(&self) -> i64 {
        match self {
            Input::Ins(s) | Input::Aid(s) => s.stamp_ns,
            Input::Imu(s) => s.stamp_ns,
            Input::Position(s) => s.stamp_ns,
        }
    }

    /// Which input it is.
    #[must_use]
    pub fn source(&self) -> Source {
        match self {
            Input::Ins(_) => Source::Ins,
            Input::Aid(_) => Source::Aid,
            Input::Imu(_) => Source::Imu,
            Input::Position(_) => Source::Position,
        }
    }
}

/// Why an input was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    /// A velocity or stamp is NaN, infinite or out of range (an IMU orientation: also
    /// one not of unit norm; a position: a latitude beyond +-90 deg).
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
    /// The innovation exceeds the gate (an INS position: its latitude jumped further
    /// than `MAX_GROUND_SPEED` allows).
    #[error("innovation beyond the gate")]
    Outlier,
    /// The aid queue was full; the oldest waiting aid was dropped.
    #[error("aid queue overflow")]
    Overflow,
    /// The message could not be decoded (counted by the adapters).
    #[error("message does not decode")]
    DecodeError,
}

/// Accepted and rejected counts of one input (also the message
/// `ins_health_msgs/msg/InputCount`, field for field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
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
    /// What was counted since `then` (an earlier copy), field by field.
    pub fn since(&self, then: &InputCount) -> InputCount {
        InputCount {
            accepted: self.accepted.saturating_sub(then.accepted),
            non_finite: self.non_finite.saturating_sub(then.non_finite),
            duplicate: self.duplicate.saturating_sub(then.duplicate),
            backwards: self.backwards.saturating_sub(then.backwards),
            out_of_buffer: self.out_of_buffer.saturating_sub(then.out_of_buffer),
            ins_gap: self.ins_gap.saturating_sub(then.ins_gap),
            outlier: self.outlier.saturating_sub(then.outlier),
            overflow: self.overflow.saturating_sub(then.overflow),
            decode_error: self.decode_error.saturating_sub(then.decode_error),
        }
    }

    /// Counts one rejection.
    pub(crate) fn reject(&mut self, reason: RejectReason) {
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
    pub(crate) fn by_reason(&self) -> [(&'static str, u64); 8] {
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

/// Counts of both inputs since start (kept across resets; also the message
/// `ins_health_msgs/msg/InputCounters`, field for field).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct InputCounters {
    /// INS input.
    pub ins: InputCount,
    /// Aid input.
    pub aid: InputCount,
    /// Resets on a backward time jump.
    pub resets: u64,
    /// Aid gaps longer than `aid_timeout` predicted across.
    pub gaps: u64,
    /// IMU input (coupled model; counted after the older fields, so that the message
    /// keeps their layout).
    pub imu: InputCount,
    /// Position input (coupled model).
    pub position: InputCount,
}

impl InputCounters {
    /// The count of `source`.
    pub(crate) fn of(&mut self, source: Source) -> &mut InputCount {
        match source {
            Source::Ins => &mut self.ins,
            Source::Aid => &mut self.aid,
            Source::Imu => &mut self.imu,
            Source::Position => &mut self.position,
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
    /// The unit's combined identification (this flight's data plus the prior from the
    /// unit ledger, [`crate::Estimator::set_prior`]); `None` without a prior.
    pub unit: Option<Identification>,
    /// The nominal (a-priori) model.
    pub nominal_tau: f64,
    /// The nominal sigma, rad/s.
    pub nominal_sigma: f64,
    /// Windowed GLR, normalised to chi-square(2) (the mismatch flag's statistic).
    pub glr: f64,
    /// GLR since start (cumulative log-likelihoods), for comparison.
    pub glr_since_start: f64,
    /// Block-NIS statistic.
    pub nis_block: f64,
    /// Edge statistic of the sides that matter, normalised to chi-square(1).
    pub edge_statistic: f64,
    /// Flags.
    pub flags: Flags,
    /// Threshold crossings of each test since start.
    pub alarms: Alarms,
    /// Level.
    pub level: Level,
}

impl ChannelOutput {
    /// The state as a vector.
    pub(crate) fn state_vector(&self) -> Vector4<f64> {
        Vector4::from_column_slice(&self.state)
    }

    /// The covariance as a matrix.
    pub(crate) fn covariance_matrix(&self) -> Matrix4<f64> {
        Matrix4::from_row_slice(&self.covariance)
    }

    /// Human-readable reason for the level.
    pub(crate) fn reason(&self, thresholds: &Thresholds) -> String {
        let id = &self.identification;
        let mut parts = Vec::new();
        if self.flags.stale {
            parts.push(format!(
                "no aid update for more than {:.1} s",
                thresholds.aid_timeout
            ));
            if thresholds.waiting_for_position {
                parts.push(
                    "waiting for the INS position (position_topic): the coupled error model \
                     needs the latitude, and site_latitude is not set"
                        .into(),
                );
            }
        }
        if self.flags.output_inconsistent {
            parts.push(format!(
                "output inconsistent: block NIS {:.1} > {:.2}",
                self.nis_block, thresholds.nis_raise
            ));
        }
        if self.flags.model_mismatch {
            parts.push(format!(
                "gyro drift differs from the nominal model (windowed GLR {:.1}, threshold {:.1}): identified sigma_w {:.3} deg/h [{:.3}, {:.3}], tau_w {:.0} s [{:.0}, {:.0}] vs nominal {:.3} deg/h, {:.0} s",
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
                "gyro drift outside the box: the likelihood still rises beyond its edge (edge statistic {:.1}, threshold {:.1}; identified sigma_w {:.3} deg/h, tau_w {:.0} s)",
                self.edge_statistic,
                thresholds.edge,
                id.sigma / DEG_PER_HOUR,
                id.tau
            ));
        }
        if parts.is_empty() {
            parts.push("consistent with the nominal gyro model".into());
        }
        if self.flags.drift_below_box {
            parts.push(format!(
                "drift below the box (information): smaller than its smallest sigma_w, {:.4} deg/h",
                id.sigma / DEG_PER_HOUR
            ));
        }
        parts.join("; ")
    }
}

/// Thresholds quoted in reasons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// s.
    pub aid_timeout: f64,
    /// Windowed-GLR threshold (normalised statistic).
    pub glr: f64,
    /// Block-NIS raise threshold.
    pub nis_raise: f64,
    /// Edge threshold (normalised statistic).
    pub edge: f64,
    /// The false-alarm budget the derived thresholds come from, per channel-hour.
    pub budget: f64,
    /// The coupled model waits for the INS position (no site latitude): said with a
    /// STALE level.
    pub waiting_for_position: bool,
}

/// What the coupled error model reports besides the channels (SI).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CoupledOutput {
    /// The mixture state in the order of [`crate::estimation::coupled::model`]:
    /// `dV_E, dV_N (m/s), phi_E, phi_N, phi_U (rad), dL (rad), nabla_xyz (m/s^2),
    /// b_xyz (rad/s), eps_xyz (rad/s), dt_aid (s)` (the messages publish it in
    /// [`crate::estimation::coupled::model::PUBLISHED`] order).
    pub state: [f64; crate::estimation::coupled::model::N],
    /// Their standard deviations.
    pub sigma: [f64; crate::estimation::coupled::model::N],
    /// The aid latency compensated (the parameter `aid_latency`), s.
    pub latency_compensated: f64,
    /// The identified aid latency: compensated plus the estimated error, s.
    pub latency: f64,
    /// Its standard deviation, s.
    pub latency_sigma: f64,
    /// The attitude came from the INS's IMU (else from the flight: track, flight path,
    /// coordinated-turn bank).
    pub attitude_from_imu: bool,
    /// The latitude and height came from the INS (else the site parameters).
    pub position_from_ins: bool,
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
    /// The coupled model's own outputs (None with the paper's model).
    pub coupled: Option<CoupledOutput>,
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
