//! Conversions between the estimator's types and ROS messages: input messages to
//! [`VelocitySample`]s, an [`Update`] to `InsHealth` and to `diagnostic_msgs`.
//!
//! Pure functions, shared by `replay` and the live node (through
//! [`crate::io::pipeline::Pipeline`]), and the other way for `simulate` and tests:
//! samples to input messages ([`encode_velocity`]), the simulator's truth to `SimTruth`.

use crate::estimation::estimator::{
    AXES, ChannelOutput, CoupledOutput, ImuSample, InputCounters, PositionSample, Thresholds,
    Update, VelocitySample,
};
use crate::estimation::health::Level;
use crate::estimation::units::DEG_PER_HOUR;
use crate::io::msgs::{
    self, ChannelHealth, ChannelTruth, DiagnosticArray, DiagnosticStatus, Header, Imu, KeyValue,
    NavSatFix, Odometry, RosMsg, SimTruth, Time, Twist, TwistStamped, TwistWithCovariance,
    TwistWithCovarianceStamped, Vector3, Vector3Stamped,
};
use crate::params::{Frame, OdomTwistFrame, VelocityMsgType};
use crate::sim::{SimConfig, Truth};

/// `frame_id` of the `InsHealth` header by default (parameter `frame_id`): the
/// navigation frame the channels are in.
pub(crate) const HEALTH_FRAME_ID: &str = "enu";

/// The `header.frame_id` of a serialized message that starts with a `std_msgs/Header`
/// (every velocity input type), without decoding the rest; `None` if the bytes are too
/// short or not UTF-8.
pub(crate) fn header_frame_id(cdr: &[u8]) -> Option<&str> {
    let len: [u8; 4] = cdr.get(12..16)?.try_into().ok()?;
    let len = match cdr.get(1)? {
        1 | 3 => u32::from_le_bytes(len),
        0 | 2 => u32::from_be_bytes(len),
        _ => return None,
    };
    let len = usize::try_from(len).ok()?;
    // The CDR string length counts its terminating NUL.
    let bytes = cdr.get(16..16 + len.checked_sub(1)?)?;
    std::str::from_utf8(bytes).ok()
}

/// Whether an input's `frame_id` contradicts the configured frame: REP 103 marks NED
/// frames with a `_ned` suffix, so one on an input configured as ENU is a mistake in the
/// configuration or the publisher (nothing can be said of a frame without the suffix).
pub(crate) fn frame_contradicts(frame_id: &str, frame: Frame) -> bool {
    frame == Frame::Enu && frame_id.ends_with("_ned")
}

/// Name prefix of every diagnostic status by default: the node's name. As
/// diagnostic_updater does, a node renamed with `__node` names its statuses after its
/// real name (`Pipeline::set_node_name`), so two instances do not collide.
pub(crate) const DIAGNOSTIC_PREFIX: &str = "ins_health";

/// An input message that could not be turned into a sample.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    /// The bytes are not a CDR message of the type.
    #[error("cannot decode {type_name}: {source}")]
    Cdr {
        /// ROS type the bytes were decoded as.
        type_name: &'static str,
        /// Cause.
        source: msgs::CdrError,
    },
    /// The message decodes but lacks what the estimator needs.
    #[error("{type_name} {what}")]
    Incomplete {
        /// ROS type.
        type_name: &'static str,
        /// What is missing.
        what: &'static str,
    },
}

/// Variances of the x and y velocities from a 6x6 row-major twist covariance, when both
/// are known: finite and > 0 (ROS marks an unknown covariance with -1 or all zeros).
fn xy_variance(cov: &[f64; 36]) -> Option<[f64; 2]> {
    let v = [cov[0], cov[7]];
    v.iter().all(|x| x.is_finite() && *x > 0.0).then_some(v)
}

fn sample(
    header: &Header,
    v: &Vector3,
    frame: Frame,
    variance: Option<[f64; 2]>,
) -> VelocitySample {
    VelocitySample {
        stamp_ns: header.stamp.as_nanos(),
        velocity: [v.x, v.y, v.z],
        frame,
        variance,
    }
}

/// How far a quaternion's norm may be from 1 before it is refused rather than
/// normalised: a float32 round trip or a few digits printed lose about 1e-7; a
/// zero quaternion (an orientation never filled in) is far outside.
const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// The navigation-frame velocity and x,y variances of an `Odometry` whose twist is in
/// `child_frame_id` (the body): `v_nav = R(q) v_body`, `Sigma_nav = R Sigma_body R^T` on
/// the 3x3 linear block of the twist covariance (known when its diagonal is finite,
/// the x and y variances > 0 and every element finite).
fn odometry_in_nav_frame(m: &Odometry) -> Result<(Vector3, Option<[f64; 2]>), DecodeError> {
    use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3 as V3};
    let o = m.pose.pose.orientation;
    let q = Quaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    if !(norm.is_finite() && (norm - 1.0).abs() <= QUATERNION_NORM_TOLERANCE) {
        return Err(DecodeError::Incomplete {
            type_name: Odometry::TYPE_NAME,
            what: "with a pose.pose.orientation that is not a unit quaternion (the twist \
                   is in child_frame_id and cannot be rotated; odom_twist_frame: header \
                   takes it as a navigation-frame velocity)",
        });
    }
    let r = UnitQuaternion::from_quaternion(q)
        .to_rotation_matrix()
        .into_inner();
    let l = m.twist.twist.linear;
    let v = r * V3::new(l.x, l.y, l.z);
    let c = &m.twist.covariance;
    let body = Matrix3::from_fn(|i, j| c[6 * i + j]);
    let known = body.iter().all(|x| x.is_finite()) && c[0] > 0.0 && c[7] > 0.0 && c[14] >= 0.0;
    let variance = known
        .then(|| {
            let nav = r * body * r.transpose();
            [nav[(0, 0)], nav[(1, 1)]]
        })
        .filter(|v| v.iter().all(|x| x.is_finite() && *x > 0.0));
    Ok((
        Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        },
        variance,
    ))
}

/// Decodes a CDR message of type `ty` into a velocity sample in `frame`: the linear
/// twist of a `TwistStamped` or `TwistWithCovarianceStamped` (with the x,y covariance
/// when valid), the vector of a `Vector3Stamped`, and for an `Odometry` its twist
/// rotated from `child_frame_id` into the navigation frame by `pose.pose.orientation`
/// (`odom` [`OdomTwistFrame::Child`], the message's definition) or taken as it is
/// ([`OdomTwistFrame::Header`]). The stamp is the header's.
///
/// # Errors
/// [`DecodeError::Cdr`] when the bytes are not a CDR message of that type,
/// [`DecodeError::Incomplete`] for an `Odometry` to rotate whose orientation is not a
/// unit quaternion.
pub(crate) fn decode_velocity(
    ty: VelocityMsgType,
    frame: Frame,
    odom: OdomTwistFrame,
    cdr: &[u8],
) -> Result<VelocitySample, DecodeError> {
    let err = |source| DecodeError::Cdr {
        type_name: ty.ros_name(),
        source,
    };
    Ok(match ty {
        VelocityMsgType::TwistStamped => {
            let m: TwistStamped = msgs::decode_cdr(cdr).map_err(err)?;
            sample(&m.header, &m.twist.linear, frame, None)
        }
        VelocityMsgType::TwistWithCovarianceStamped => {
            let m: TwistWithCovarianceStamped = msgs::decode_cdr(cdr).map_err(err)?;
            sample(
                &m.header,
                &m.twist.twist.linear,
                frame,
                xy_variance(&m.twist.covariance),
            )
        }
        VelocityMsgType::Vector3Stamped => {
            let m: Vector3Stamped = msgs::decode_cdr(cdr).map_err(err)?;
            sample(&m.header, &m.vector, frame, None)
        }
        VelocityMsgType::Odometry => {
            let m: Odometry = msgs::decode_cdr(cdr).map_err(err)?;
            match odom {
                OdomTwistFrame::Child => {
                    let (v, variance) = odometry_in_nav_frame(&m)?;
                    sample(&m.header, &v, frame, variance)
                }
                OdomTwistFrame::Header => sample(
                    &m.header,
                    &m.twist.twist.linear,
                    frame,
                    xy_variance(&m.twist.covariance),
                ),
            }
        }
    })
}

/// Decodes a `sensor_msgs/msg/Imu` whose orientation is in the world frame `frame`
/// (REP 103/145: ENU, or NED for an `_ned` frame). A covariance whose first element is
/// -1 marks its quantity as absent (REP 145): no orientation makes the message useless
/// here (an error), no linear acceleration leaves the specific force out.
///
/// # Errors
/// [`DecodeError::Cdr`] for bytes that are not an `Imu`, [`DecodeError::Incomplete`]
/// for one without an orientation.
pub fn decode_imu(frame: Frame, cdr: &[u8]) -> Result<ImuSample, DecodeError> {
    let m: Imu = msgs::decode_cdr(cdr).map_err(|source| DecodeError::Cdr {
        type_name: Imu::TYPE_NAME,
        source,
    })?;
    if m.orientation_covariance[0] == -1.0 {
        return Err(DecodeError::Incomplete {
            type_name: Imu::TYPE_NAME,
            what: "without orientation (orientation_covariance[0] = -1)",
        });
    }
    let q = m.orientation;
    let a = m.linear_acceleration;
    Ok(ImuSample {
        stamp_ns: m.header.stamp.as_nanos(),
        orientation: [q.x, q.y, q.z, q.w],
        specific_force: (m.linear_acceleration_covariance[0] != -1.0).then_some([a.x, a.y, a.z]),
        frame,
    })
}

/// Decodes a `sensor_msgs/msg/NavSatFix` into a position (degrees to radians).
///
/// # Errors
/// [`DecodeError::Cdr`] for bytes that are not a `NavSatFix`, [`DecodeError::Incomplete`]
/// for one without a fix (`status < STATUS_FIX`).
pub fn decode_position(cdr: &[u8]) -> Result<PositionSample, DecodeError> {
    let m: NavSatFix = msgs::decode_cdr(cdr).map_err(|source| DecodeError::Cdr {
        type_name: NavSatFix::TYPE_NAME,
        source,
    })?;
    if m.status.status < 0 {
        return Err(DecodeError::Incomplete {
            type_name: NavSatFix::TYPE_NAME,
            what: "without a fix (status < 0)",
        });
    }
    Ok(PositionSample {
        stamp_ns: m.header.stamp.as_nanos(),
        latitude: m.latitude.to_radians(),
        longitude: m.longitude.to_radians(),
        height: m.altitude,
    })
}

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

/// The 95 % interval half-width in standard deviations.
const Z95: f64 = 1.959_963_984_540_054;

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
        coupled_state: c.state.to_vec(),
        coupled_sigma: c.sigma.to_vec(),
        ..msgs::InsHealth::default()
    }
}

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
            kv("sigma_w_deg_h", format!("{:.6}", dh(id.sigma))),
            kv("sigma_w_lo_deg_h", format!("{:.6}", dh(id.sigma_lo))),
            kv("sigma_w_hi_deg_h", format!("{:.6}", dh(id.sigma_hi))),
            kv("tau_w_s", format!("{:.1}", id.tau)),
            kv("tau_w_lo_s", format!("{:.1}", id.tau_lo)),
            kv("tau_w_hi_s", format!("{:.1}", id.tau_hi)),
            kv(
                "sigma_w_nominal_deg_h",
                format!("{:.6}", dh(o.nominal_sigma)),
            ),
            kv("tau_w_nominal_s", format!("{:.1}", o.nominal_tau)),
            kv("glr", format!("{:.3}", o.glr)),
            kv("glr_threshold", format!("{:.3}", s.thresholds.glr)),
            kv("glr_since_start", format!("{:.3}", o.glr_since_start)),
            kv("block_nis", format!("{:.3}", o.nis_block)),
            kv(
                "block_nis_threshold",
                format!("{:.3}", s.thresholds.nis_raise),
            ),
            kv("edge_statistic", format!("{:.3}", o.edge_statistic)),
            kv("edge_threshold", format!("{:.3}", s.thresholds.edge)),
            kv("tilt_mrad", format!("{:.6}", o.state[1] * 1e3)),
            kv(
                "tilt_sigma_mrad",
                format!("{:.6}", o.covariance[5].max(0.0).sqrt() * 1e3),
            ),
            kv("gyro_drift_deg_h", format!("{:.6}", dh(o.state[3]))),
            kv("innovation_m_s", format!("{:.6}", o.innovation)),
            kv("innovation_sigma_m_s", format!("{:.6}", o.innovation_sigma)),
            kv("model_mismatch", o.flags.model_mismatch),
            kv("output_inconsistent", o.flags.output_inconsistent),
            kv("param_at_edge", o.flags.param_at_edge),
            kv("drift_below_box", o.flags.drift_below_box),
            kv("stale", s.level == Level::Stale),
            kv("alarms_model_mismatch", o.alarms.mismatch),
            kv("alarms_output_inconsistent", o.alarms.inconsistent),
            kv("alarms_param_at_edge", o.alarms.edge),
            kv("false_alarms_per_hour", format!("{}", s.thresholds.budget)),
        ]);
        // The unit's combined identification (this flight plus the ledger's prior),
        // plain numbers: present only with a unit ledger.
        if let Some(u) = &o.unit {
            values.extend([
                kv("unit_tau_w_s", format!("{:.1}", u.tau)),
                kv("unit_tau_w_lo_s", format!("{:.1}", u.tau_lo)),
                kv("unit_tau_w_hi_s", format!("{:.1}", u.tau_hi)),
                kv("unit_sigma_w_deg_h", format!("{:.5}", dh(u.sigma))),
                kv("unit_sigma_w_lo_deg_h", format!("{:.5}", dh(u.sigma_lo))),
                kv("unit_sigma_w_hi_deg_h", format!("{:.5}", dh(u.sigma_hi))),
                kv("unit_q_w_rad2_s3", format!("{:e}", u.q)),
            ]);
        }
    }
    DiagnosticStatus {
        level: s.level.as_u8(),
        name: format!("{prefix}: {axis} channel"),
        message: s.reason.to_string(),
        hardware_id: hardware_id.to_string(),
        values,
    }
}

fn inputs_status(
    prefix: &str,
    c: &InputCounters,
    optional: [bool; 2],
    hardware_id: &str,
) -> DiagnosticStatus {
    let mut values = Vec::new();
    let inputs = [
        ("INS", &c.ins, true),
        ("aid", &c.aid, true),
        ("IMU", &c.imu, optional[0]),
        ("position", &c.position, optional[1]),
    ];
    for (name, n, _) in inputs.into_iter().filter(|i| i.2) {
        values.push(kv(&key(&format!("{name} accepted")), n.accepted));
        for (reason, v) in n.by_reason() {
            values.push(kv(&key(&format!("{name} rejected {reason}")), v));
        }
    }
    values.push(kv("resets", c.resets));
    values.push(kv("aid_gaps", c.gaps));
    let rejected = c.ins.rejected() + c.aid.rejected();
    let level = if rejected > 0 && c.aid.accepted == 0 {
        Level::Error
    } else {
        Level::Ok
    };
    DiagnosticStatus {
        level: level.as_u8(),
        name: format!("{prefix}: inputs"),
        message: format!(
            "INS {} accepted, {} rejected; aid {} accepted, {} rejected",
            c.ins.accepted,
            c.ins.rejected(),
            c.aid.accepted,
            c.aid.rejected()
        ),
        hardware_id: hardware_id.to_string(),
        values,
    }
}

/// The coupled model's own status: azimuth, aid latency, where the attitude and the
/// position come from. Its level is OK: what it reports is information; the channels
/// carry the verdict.
fn coupled_status(prefix: &str, c: &CoupledOutput, hardware_id: &str) -> DiagnosticStatus {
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
    let position = if c.position_from_ins {
        "INS position"
    } else {
        "site parameters (no INS position)"
    };
    DiagnosticStatus {
        level: Level::Ok.as_u8(),
        name: format!("{prefix}: coupled model"),
        message: format!(
            "azimuth error {:.3} mrad (sd {:.3}); aid latency {:.3} s [{lo:.3}, {hi:.3}]; attitude from {attitude}; latitude from {position}",
            c.state[pu] * 1e3,
            c.sigma[pu] * 1e3,
            c.latency
        ),
        hardware_id: hardware_id.to_string(),
        values: vec![
            kv("azimuth_error_mrad", format!("{:.6}", c.state[pu] * 1e3)),
            kv(
                "azimuth_error_sigma_mrad",
                format!("{:.6}", c.sigma[pu] * 1e3),
            ),
            kv("aid_latency_s", format!("{:.6}", c.latency)),
            kv("aid_latency_lo_s", format!("{lo:.6}")),
            kv("aid_latency_hi_s", format!("{hi:.6}")),
            kv(
                "aid_latency_compensated_s",
                format!("{:.6}", c.latency_compensated),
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
/// and with the coupled model `ins_health: coupled model`; last `ins_health: overall`,
/// the channels combined. Values are one plain number, `true`/`false` or word per key,
/// the unit in the key (`tau_w_s`, `sigma_w_lo_deg_h`).
pub(crate) fn diagnostics_msg(
    (stamp_ns, prefix): (i64, &str),
    channels: &[ChannelStatus<'_>; 2],
    counters: &InputCounters,
    (optional, coupled): ([bool; 2], Option<&CoupledOutput>),
    hardware_id: &str,
) -> DiagnosticArray {
    let mut status: Vec<DiagnosticStatus> = channels
        .iter()
        .zip(crate::estimation::estimator::AXES)
        .map(|(s, axis)| channel_status(prefix, axis, s, hardware_id))
        .collect();
    status.push(inputs_status(prefix, counters, optional, hardware_id));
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

// ---------------------------------------------------------------------------------------
// Core samples to messages (simulate, tests)

/// A header with `stamp_ns` and `frame_id`.
pub(crate) fn header(stamp_ns: i64, frame_id: &str) -> Header {
    Header {
        stamp: Time::from_nanos(stamp_ns),
        frame_id: frame_id.to_string(),
    }
}

/// A sample as a CDR message of type `ty`, the velocity expressed in `frame` (the
/// simulator's samples are ENU). The covariance, where the type has one, is unknown
/// (-1), as the simulator's aid noise is the estimator's `aid_velocity_sigma`. An
/// `Odometry` is written as its definition says, with the body axes those of `frame`
/// (orientation the identity), so its twist in `child_frame_id` is the sample's
/// velocity; `odometry_msg` writes one for a body with any attitude.
///
/// # Errors
/// [`msgs::CdrError`] if encoding fails.
pub fn encode_velocity(
    ty: VelocityMsgType,
    frame: Frame,
    s: &VelocitySample,
) -> Result<Vec<u8>, msgs::CdrError> {
    let v = s.velocity;
    let linear = match frame {
        Frame::Enu => Vector3 {
            x: v[0],
            y: v[1],
            z: v[2],
        },
        Frame::Ned => Vector3 {
            x: v[1],
            y: v[0],
            z: -v[2],
        },
    };
    let h = header(s.stamp_ns, frame.as_str());
    let twist = Twist {
        linear,
        ..Twist::default()
    };
    let mut cov = [0.0; 36];
    cov[0] = -1.0;
    let twc = TwistWithCovariance {
        twist,
        covariance: cov,
    };
    match ty {
        VelocityMsgType::TwistStamped => msgs::encode_cdr(&TwistStamped { header: h, twist }),
        VelocityMsgType::TwistWithCovarianceStamped => {
            msgs::encode_cdr(&TwistWithCovarianceStamped {
                header: h,
                twist: twc,
            })
        }
        VelocityMsgType::Vector3Stamped => msgs::encode_cdr(&Vector3Stamped {
            header: h,
            vector: linear,
        }),
        VelocityMsgType::Odometry => {
            let v = nalgebra::Vector3::new(linear.x, linear.y, linear.z);
            let mut m = odometry_msg(
                s.stamp_ns,
                (frame.as_str(), "base_link"),
                &nalgebra::UnitQuaternion::identity(),
                &v,
                &nalgebra::Matrix3::zeros(),
            );
            m.twist.covariance = twc.covariance;
            msgs::encode_cdr(&m)
        }
    }
}

/// A `nav_msgs/msg/Odometry` as a standard-conforming publisher writes it: the body's
/// attitude `orientation` (body to the navigation frame `frame_id`) in
/// `pose.pose.orientation`, and the navigation-frame velocity `v_nav` (m/s) and its 3x3
/// covariance `cov_nav` (m^2/s^2) expressed in the body frame `child_frame_id`
/// (`v_body = R^T v_nav`, `Sigma_body = R^T Sigma_nav R`); the angular part unknown.
pub(crate) fn odometry_msg(
    stamp_ns: i64,
    (frame_id, child_frame_id): (&str, &str),
    orientation: &nalgebra::UnitQuaternion<f64>,
    v_nav: &nalgebra::Vector3<f64>,
    cov_nav: &nalgebra::Matrix3<f64>,
) -> Odometry {
    let r = orientation.to_rotation_matrix().into_inner();
    let v = r.transpose() * v_nav;
    let c = r.transpose() * cov_nav * r;
    let mut covariance = [0.0; 36];
    for i in 0..3 {
        for j in 0..3 {
            covariance[6 * i + j] = c[(i, j)];
        }
        covariance[6 * (i + 3) + i + 3] = -1.0;
    }
    Odometry {
        header: header(stamp_ns, frame_id),
        child_frame_id: child_frame_id.to_string(),
        pose: msgs::PoseWithCovariance {
            pose: msgs::Pose {
                orientation: msgs::Quaternion {
                    x: orientation.i,
                    y: orientation.j,
                    z: orientation.k,
                    w: orientation.w,
                },
                ..msgs::Pose::default()
            },
            ..msgs::PoseWithCovariance::default()
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: v.x,
                    y: v.y,
                    z: v.z,
                },
                ..Twist::default()
            },
            covariance,
        },
    }
}

/// The truth at an aid sample as a `SimTruth`.
pub(crate) fn truth_msg(t: &Truth, cfg: &SimConfig) -> SimTruth {
    let ch = |axis: &str, x: &nalgebra::Vector4<f64>| ChannelTruth {
        axis: axis.to_string(),
        state: [x[0], x[1], x[2], x[3]],
        tau_w: cfg.gyro.tau,
        sigma_w: cfg.gyro.sigma,
    };
    SimTruth {
        header: header(t.stamp_ns, "enu"),
        channels: vec![ch(AXES[0], &t.east), ch(AXES[1], &t.north)],
        coupled_state: Vec::new(),
        aid_latency: 0.0,
    }
}

/// The INS's IMU output as a `sensor_msgs/msg/Imu`, from the strapdown simulator's
/// body (forward-right-down) and NED: in `frame` NED as it is, in ENU with the body
/// forward-left-up (REP 103/145). Attitude, angular rate and specific force given; the
/// covariances unknown (0, not -1: the quantities are there).
pub(crate) fn imu_msg(s: &crate::sim::strapdown::InsSample, frame: Frame) -> Imu {
    use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
    let (c, flip) = match frame {
        Frame::Ned => (
            s.attitude.to_rotation_matrix().into_inner(),
            Matrix3::identity(),
        ),
        Frame::Enu => {
            // Forward-left-up body: C_enu_flu = T C_ned_frd F, F = diag(1, -1, -1).
            let f = Matrix3::from_diagonal(&nalgebra::Vector3::new(1.0, -1.0, -1.0));
            (
                crate::estimation::coupled::kinematics::enu_from_ned()
                    * s.attitude.to_rotation_matrix().into_inner()
                    * f,
                f,
            )
        }
    };
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(c));
    let w = flip * s.angular_rate_body;
    let a = flip * s.specific_force_body;
    Imu {
        header: header(s.stamp_ns, "imu"),
        orientation: msgs::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
        orientation_covariance: [0.0; 9],
        angular_velocity: Vector3 {
            x: w.x,
            y: w.y,
            z: w.z,
        },
        angular_velocity_covariance: [0.0; 9],
        linear_acceleration: Vector3 {
            x: a.x,
            y: a.y,
            z: a.z,
        },
        linear_acceleration_covariance: [0.0; 9],
    }
}

/// The INS's position as a `sensor_msgs/msg/NavSatFix` (degrees, ellipsoidal height).
pub(crate) fn fix_msg(s: &crate::sim::strapdown::InsSample) -> NavSatFix {
    NavSatFix {
        header: header(s.stamp_ns, "ins"),
        status: msgs::NavSatStatus {
            status: 0,
            service: 1,
        },
        latitude: s.lat_rad.to_degrees(),
        longitude: s.lon_rad.to_degrees(),
        altitude: s.height_m,
        position_covariance: [0.0; 9],
        position_covariance_type: 0,
    }
}

/// The strapdown simulator's truth as a `SimTruth`: per channel in the paper's
/// coordinates (the coupled state seen through
/// [`crate::estimation::coupled::bank::channel_map`] with the true attitude), and the
/// whole coupled state (body axes forward-right-down).
pub(crate) fn strapdown_truth_msg(t: &crate::sim::strapdown::TruthSample) -> SimTruth {
    use crate::estimation::coupled::bank::channel_map;
    use crate::estimation::coupled::kinematics::enu_from_ned;
    use crate::estimation::coupled::model::{ACC, DT, GYR, LAT, N, PE, VE, VN};
    let ned = enu_from_ned();
    let phi = ned * t.attitude_error_ned;
    let mut x = nalgebra::SVector::<f64, N>::zeros();
    x[VE] = t.velocity_error_ned.y;
    x[VN] = t.velocity_error_ned.x;
    for k in 0..3 {
        x[PE + k] = phi[k];
        x[ACC + k] = t.accel_error_body[k];
        x[GYR + k] = t.gyro_error_body[k];
    }
    let rm = crate::estimation::coupled::model::earth::meridian_radius(t.lat_rad) + t.height_m;
    x[LAT] = t.position_error_ned_m.x / rm;
    x[DT] = t.gnss_latency_s;
    let attitude = ned * t.attitude.to_rotation_matrix().into_inner();
    let channels = AXES
        .iter()
        .enumerate()
        .map(|(c, axis)| {
            let s = channel_map(c, &attitude) * x;
            ChannelTruth {
                axis: (*axis).to_string(),
                state: [s[0], s[1], s[2], s[3]],
                tau_w: t.gyro_gm_tau_s[0],
                sigma_w: t.gyro_gm_sigma_rad_s[0],
            }
        })
        .collect();
    SimTruth {
        header: header(t.stamp_ns, "enu"),
        channels,
        coupled_state: x.iter().copied().collect(),
        aid_latency: t.gnss_latency_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::msgs::{Twist, TwistWithCovariance, encode_cdr};

    #[test]
    fn decodes_each_type_and_covariance_rules() {
        let header = Header {
            stamp: Time::from_nanos(1_500_000_000),
            frame_id: "enu".into(),
        };
        let lin = Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        };
        let ts = TwistStamped {
            header: header.clone(),
            twist: Twist {
                linear: lin,
                ..Twist::default()
            },
        };
        let s = decode_velocity(
            VelocityMsgType::TwistStamped,
            Frame::Ned,
            OdomTwistFrame::Child,
            &encode_cdr(&ts).unwrap(),
        )
        .unwrap();
        assert_eq!(s.stamp_ns, 1_500_000_000);
        assert_eq!(s.velocity, [1.0, 2.0, 3.0]);
        assert_eq!(s.frame, Frame::Ned);
        let mut cov = [0.0; 36];
        cov[0] = 0.04;
        cov[7] = 0.09;
        let tc = TwistWithCovarianceStamped {
            header: header.clone(),
            twist: TwistWithCovariance {
                twist: Twist {
                    linear: lin,
                    ..Twist::default()
                },
                covariance: cov,
            },
        };
        let bytes = encode_cdr(&tc).unwrap();
        let s = decode_velocity(
            VelocityMsgType::TwistWithCovarianceStamped,
            Frame::Enu,
            OdomTwistFrame::Child,
            &bytes,
        )
        .unwrap();
        assert_eq!(s.variance, Some([0.04, 0.09]));
        let mut unknown = tc.clone();
        unknown.twist.covariance[0] = -1.0;
        let bytes = encode_cdr(&unknown).unwrap();
        let s = decode_velocity(
            VelocityMsgType::TwistWithCovarianceStamped,
            Frame::Enu,
            OdomTwistFrame::Child,
            &bytes,
        )
        .unwrap();
        assert_eq!(s.variance, None);
        let v3 = Vector3Stamped {
            header,
            vector: lin,
        };
        let s = decode_velocity(
            VelocityMsgType::Vector3Stamped,
            Frame::Enu,
            OdomTwistFrame::Child,
            &encode_cdr(&v3).unwrap(),
        )
        .unwrap();
        assert_eq!(s.velocity, [1.0, 2.0, 3.0]);
        let err = decode_velocity(
            VelocityMsgType::Odometry,
            Frame::Enu,
            OdomTwistFrame::Child,
            &[0, 1, 0, 0, 1],
        )
        .unwrap_err();
        assert!(err.to_string().contains("nav_msgs/msg/Odometry"), "{err}");
    }

    /// A body turning at 0.3 rad/s and rocking in roll and pitch, its navigation-frame
    /// velocity and covariance known (the truth), published as `Odometry` by a
    /// standard-conforming encoder: the decoder returns the truth.
    #[test]
    fn odometry_twist_of_a_rotating_body_is_rotated_into_the_navigation_frame() {
        use nalgebra::{Matrix3, UnitQuaternion, Vector3 as V3};
        let truth_cov = Matrix3::new(0.04, 0.01, 0.0, 0.01, 0.09, 0.002, 0.0, 0.002, 0.25);
        let mut max_err = 0.0_f64;
        let mut max_body_gap = 0.0_f64;
        for frame in [Frame::Enu, Frame::Ned] {
            for k in 0..200 {
                let t = f64::from(k) * 0.1;
                let att = UnitQuaternion::from_euler_angles(
                    0.2 * (0.5 * t).sin(),
                    0.1 * (0.3 * t).cos(),
                    0.3 * t,
                );
                let v = V3::new(10.0 * (0.05 * t).cos(), 5.0 * (0.07 * t).sin(), 0.5);
                let m = odometry_msg(k.into(), ("odom", "base_link"), &att, &v, &truth_cov);
                let bytes = encode_cdr(&m).unwrap();
                let s = decode_velocity(
                    VelocityMsgType::Odometry,
                    frame,
                    OdomTwistFrame::Child,
                    &bytes,
                )
                .unwrap();
                assert_eq!(s.frame, frame);
                for i in 0..3 {
                    max_err = max_err.max((s.velocity[i] - v[i]).abs());
                }
                let var = s.variance.unwrap();
                max_err = max_err.max((var[0] - truth_cov[(0, 0)]).abs());
                max_err = max_err.max((var[1] - truth_cov[(1, 1)]).abs());
                // Read as a navigation-frame velocity, the body-frame twist is wrong.
                let h = decode_velocity(
                    VelocityMsgType::Odometry,
                    frame,
                    OdomTwistFrame::Header,
                    &bytes,
                )
                .unwrap();
                max_body_gap = max_body_gap.max((h.velocity[0] - v[0]).abs());
            }
        }
        assert!(
            max_err < 1e-12,
            "rotated twist differs from the truth by {max_err}"
        );
        assert!(max_body_gap > 5.0, "{max_body_gap}");
    }

    /// `odom_twist_frame: header` takes the twist as it is, whatever the orientation; a
    /// twist to rotate with no valid orientation is a decode error, not a guess.
    #[test]
    fn odometry_header_frame_and_invalid_orientation() {
        use nalgebra::{Matrix3, UnitQuaternion, Vector3 as V3};
        let v = V3::new(3.0, -4.0, 0.0);
        let att = UnitQuaternion::from_euler_angles(0.0, 0.0, 1.0);
        let mut m = odometry_msg(5, ("odom", "base_link"), &att, &v, &Matrix3::identity());
        // A publisher that writes the navigation-frame velocity into the twist.
        m.twist.twist.linear = Vector3 {
            x: 3.0,
            y: -4.0,
            z: 0.0,
        };
        let bytes = encode_cdr(&m).unwrap();
        let s = decode_velocity(
            VelocityMsgType::Odometry,
            Frame::Enu,
            OdomTwistFrame::Header,
            &bytes,
        )
        .unwrap();
        assert_eq!(s.velocity, [3.0, -4.0, 0.0]);
        m.pose.pose.orientation = msgs::Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 0.0,
        };
        let bytes = encode_cdr(&m).unwrap();
        let err = decode_velocity(
            VelocityMsgType::Odometry,
            Frame::Enu,
            OdomTwistFrame::Child,
            &bytes,
        )
        .unwrap_err();
        assert!(err.to_string().contains("unit quaternion"), "{err}");
        assert!(
            decode_velocity(
                VelocityMsgType::Odometry,
                Frame::Enu,
                OdomTwistFrame::Header,
                &bytes
            )
            .is_ok()
        );
        // An unknown covariance (-1) stays unknown after the rotation.
        let mut m = odometry_msg(5, ("odom", "base_link"), &att, &v, &Matrix3::identity());
        m.twist.covariance[0] = -1.0;
        let s = decode_velocity(
            VelocityMsgType::Odometry,
            Frame::Enu,
            OdomTwistFrame::Child,
            &encode_cdr(&m).unwrap(),
        )
        .unwrap();
        assert_eq!(s.variance, None);
        assert!((s.velocity[0] - 3.0).abs() < 1e-12 && (s.velocity[1] + 4.0).abs() < 1e-12);
    }

    #[test]
    fn header_frame_id_and_the_ned_suffix() {
        let m = TwistStamped {
            header: header(7, "odom_ned"),
            twist: Twist::default(),
        };
        let bytes = encode_cdr(&m).unwrap();
        assert_eq!(header_frame_id(&bytes), Some("odom_ned"));
        assert!(frame_contradicts("odom_ned", Frame::Enu));
        assert!(!frame_contradicts("odom_ned", Frame::Ned));
        assert!(!frame_contradicts("odom", Frame::Enu));
        assert_eq!(header_frame_id(&bytes[..14]), None);
        let empty = encode_cdr(&TwistStamped::default()).unwrap();
        assert_eq!(header_frame_id(&empty), Some(""));
    }
}
