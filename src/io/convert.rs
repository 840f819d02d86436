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
use crate::params::{Frame, VelocityMsgType};
use crate::sim::{SimConfig, Truth};

/// `frame_id` of the `InsHealth` header: the navigation frame the channels are in.
pub(crate) const HEALTH_FRAME_ID: &str = "enu";

/// Name prefix of every diagnostic status.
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

/// Decodes a CDR message of type `ty` into a velocity sample in `frame`: the linear
/// twist of a `TwistStamped`, `TwistWithCovarianceStamped` or `Odometry` (with the x,y
/// covariance when valid), the vector of a `Vector3Stamped`. The stamp is the header's.
///
/// # Errors
/// [`DecodeError`] when the bytes are not a CDR message of that type.
pub(crate) fn decode_velocity(
    ty: VelocityMsgType,
    frame: Frame,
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
            sample(
                &m.header,
                &m.twist.twist.linear,
                frame,
                xy_variance(&m.twist.covariance),
            )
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

fn channel_status(axis: &str, s: &ChannelStatus<'_>, hardware_id: &str) -> DiagnosticStatus {
    let mut values = Vec::new();
    if let Some(o) = s.output {
        let id = &o.identification;
        let dh = |x: f64| x / DEG_PER_HOUR;
        values.extend([
            kv("sigma_w [deg/h]", format!("{:.4}", dh(id.sigma))),
            kv(
                "sigma_w 95% interval [deg/h]",
                format!("[{:.4}, {:.4}]", dh(id.sigma_lo), dh(id.sigma_hi)),
            ),
            kv("tau_w [s]", format!("{:.0}", id.tau)),
            kv(
                "tau_w 95% interval [s]",
                format!("[{:.0}, {:.0}]", id.tau_lo, id.tau_hi),
            ),
            kv(
                "nominal sigma_w [deg/h]",
                format!("{:.4}", dh(o.nominal_sigma)),
            ),
            kv("nominal tau_w [s]", format!("{:.0}", o.nominal_tau)),
            kv("GLR", format!("{:.2}", o.glr)),
            kv("GLR threshold", format!("{:.2}", s.thresholds.glr)),
            kv("GLR since start", format!("{:.2}", o.glr_since_start)),
            kv("block NIS", format!("{:.2}", o.nis_block)),
            kv(
                "block NIS threshold",
                format!("{:.2}", s.thresholds.nis_raise),
            ),
            kv("edge statistic", format!("{:.2}", o.edge_statistic)),
            kv("edge threshold", format!("{:.2}", s.thresholds.edge)),
            kv("tilt [mrad]", format!("{:.4}", o.state[1] * 1e3)),
            kv(
                "tilt sigma [mrad]",
                format!("{:.4}", o.covariance[5].max(0.0).sqrt() * 1e3),
            ),
            kv("gyro drift [deg/h]", format!("{:.4}", dh(o.state[3]))),
            kv("innovation [m/s]", format!("{:.4}", o.innovation)),
            kv(
                "innovation sigma [m/s]",
                format!("{:.4}", o.innovation_sigma),
            ),
            kv("model mismatch", o.flags.model_mismatch),
            kv("output inconsistent", o.flags.output_inconsistent),
            kv("param at edge", o.flags.param_at_edge),
            kv("drift below box", o.flags.drift_below_box),
            kv("stale", s.level == Level::Stale),
            kv("alarms: model mismatch", o.alarms.mismatch),
            kv("alarms: output inconsistent", o.alarms.inconsistent),
            kv("alarms: param at edge", o.alarms.edge),
            kv(
                "false alarms per hour (budget)",
                format!("{}", s.thresholds.budget),
            ),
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
        name: format!("{DIAGNOSTIC_PREFIX}: {axis} channel"),
        message: s.reason.to_string(),
        hardware_id: hardware_id.to_string(),
        values,
    }
}

fn inputs_status(c: &InputCounters, optional: [bool; 2], hardware_id: &str) -> DiagnosticStatus {
    let mut values = Vec::new();
    let inputs = [
        ("INS", &c.ins, true),
        ("aid", &c.aid, true),
        ("IMU", &c.imu, optional[0]),
        ("position", &c.position, optional[1]),
    ];
    for (name, n, _) in inputs.into_iter().filter(|i| i.2) {
        values.push(kv(&format!("{name} accepted"), n.accepted));
        for (reason, v) in n.by_reason() {
            values.push(kv(&format!("{name} rejected: {reason}"), v));
        }
    }
    values.push(kv("resets", c.resets));
    values.push(kv("aid gaps", c.gaps));
    let rejected = c.ins.rejected() + c.aid.rejected();
    let level = if rejected > 0 && c.aid.accepted == 0 {
        Level::Error
    } else {
        Level::Ok
    };
    DiagnosticStatus {
        level: level.as_u8(),
        name: format!("{DIAGNOSTIC_PREFIX}: inputs"),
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
fn coupled_status(c: &CoupledOutput, hardware_id: &str) -> DiagnosticStatus {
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
        name: format!("{DIAGNOSTIC_PREFIX}: coupled model"),
        message: format!(
            "azimuth error {:.3} mrad (sd {:.3}); aid latency {:.3} s [{lo:.3}, {hi:.3}]; attitude from {attitude}; latitude from {position}",
            c.state[pu] * 1e3,
            c.sigma[pu] * 1e3,
            c.latency
        ),
        hardware_id: hardware_id.to_string(),
        values: vec![
            kv("azimuth error [mrad]", format!("{:.4}", c.state[pu] * 1e3)),
            kv(
                "azimuth error sigma [mrad]",
                format!("{:.4}", c.sigma[pu] * 1e3),
            ),
            kv("aid latency [s]", format!("{:.4}", c.latency)),
            kv("aid latency lo [s]", format!("{lo:.4}")),
            kv("aid latency hi [s]", format!("{hi:.4}")),
            kv(
                "aid latency compensated [s]",
                format!("{:.4}", c.latency_compensated),
            ),
            kv("attitude source", attitude),
            kv("position source", position),
        ],
    }
}

/// The channels' levels combined as `diagnostic_aggregator` does ([`Level::combine`]),
/// the same level as `InsHealth.level`; the message is the worst channel's reason.
fn overall_status(channels: &[ChannelStatus<'_>; 2], hardware_id: &str) -> DiagnosticStatus {
    let level = Level::combine(channels.iter().map(|c| c.level));
    let w = usize::from(channels[1].level > channels[0].level);
    DiagnosticStatus {
        level: level.as_u8(),
        name: format!("{DIAGNOSTIC_PREFIX}: overall"),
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

/// A `diagnostic_msgs/DiagnosticArray` at `stamp_ns`: one status per channel
/// (`ins_health: east channel`, `ins_health: north channel`), `ins_health: inputs`
/// (with the IMU and position inputs when they are configured), and with the coupled
/// model `ins_health: coupled model`; last `ins_health: overall`, the channels combined.
pub(crate) fn diagnostics_msg(
    stamp_ns: i64,
    channels: &[ChannelStatus<'_>; 2],
    counters: &InputCounters,
    (optional, coupled): ([bool; 2], Option<&CoupledOutput>),
    hardware_id: &str,
) -> DiagnosticArray {
    let mut status: Vec<DiagnosticStatus> = channels
        .iter()
        .zip(crate::estimation::estimator::AXES)
        .map(|(s, axis)| channel_status(axis, s, hardware_id))
        .collect();
    status.push(inputs_status(counters, optional, hardware_id));
    if let Some(c) = coupled {
        status.push(coupled_status(c, hardware_id));
    }
    status.push(overall_status(channels, hardware_id));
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
/// (-1), as the simulator's aid noise is the estimator's `aid_velocity_sigma`.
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
        VelocityMsgType::Odometry => msgs::encode_cdr(&Odometry {
            header: h,
            child_frame_id: "base_link".into(),
            twist: twc,
            ..Odometry::default()
        }),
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
            &encode_cdr(&v3).unwrap(),
        )
        .unwrap();
        assert_eq!(s.velocity, [1.0, 2.0, 3.0]);
        let err =
            decode_velocity(VelocityMsgType::Odometry, Frame::Enu, &[0, 1, 0, 0, 1]).unwrap_err();
        assert!(err.to_string().contains("nav_msgs/msg/Odometry"), "{err}");
    }
}
