//! `simulate` and `replay`: the paper's scenario written to a bag, and a bag run
//! through the [`Pipeline`] into a new bag with the estimator's outputs.
//!
//! Both are deterministic: the same arguments (and, for replay, the same input bag)
//! give the same bytes out. Nothing here reads a clock except the wall time reported
//! in the summary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::bag::{BagError, BagReader, BagWriter, Compression, Layout, Options, Qos, Reliability};
use crate::estimator::{AXES, InputCounters, Update, VelocitySample};
use crate::health::Level;
use crate::kalman::FixedFilter;
use crate::model::{GyroModel, LoopModel};
use crate::msgs::{
    self, ChannelTruth, DiagnosticArray, Header, InsHealth, NominalChannel, NominalEstimate,
    Odometry, SimTruth, Time, Twist, TwistStamped, TwistWithCovariance, TwistWithCovarianceStamped,
    Vector3, Vector3Stamped,
};
use crate::params::{EstimatorParams, Frame, ParamError, Params, VelocityMsgType};
use crate::pipeline::{Output, Pipeline, resolve_topic};
use crate::sim::{SimConfig, SimEvent, Simulator, Truth};
use crate::units::{DEG_PER_HOUR, ns_to_s};

/// Topic of the simulation truth.
pub const TRUTH_TOPIC: &str = "/sim/truth";
/// Topic of the health state.
pub const STATE_TOPIC: &str = "/ins_health/state";
/// Topic of the plain nominal filter's estimates (`replay --with-nominal`).
pub const NOMINAL_TOPIC: &str = "/ins_health/nominal";
/// Topic of the diagnostics.
pub const DIAGNOSTICS_TOPIC: &str = "/diagnostics";

/// Decode errors quoted one by one in a summary; the rest are only counted.
const MAX_QUOTED_ERRORS: usize = 20;

/// Bags with more messages than this get a progress bar (when asked for).
const PROGRESS_MIN_MESSAGES: usize = 200_000;

/// Errors of [`simulate`] and [`replay`].
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Bad parameters.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// Bad command-line values.
    #[error("{0}")]
    Usage(String),
    /// The input bag cannot be opened at all.
    #[error("cannot read input bag: {0}")]
    Open(BagError),
    /// The output bag cannot be written.
    #[error("cannot write output bag: {0}")]
    Write(BagError),
    /// Nothing in the input could be processed.
    #[error("{file}: nothing to process: {reason}")]
    NothingToProcess {
        /// Input bag.
        file: PathBuf,
        /// Why.
        reason: String,
    },
}

impl ReplayError {
    /// Process exit code: 2 for parameter and usage errors, 1 for the rest.
    pub fn exit_code(&self) -> u8 {
        match self {
            ReplayError::Params(_) | ReplayError::Usage(_) => 2,
            ReplayError::Write(BagError::Exists { .. }) => 2,
            _ => 1,
        }
    }
}

/// Where and how to write a bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagOutput {
    /// A directory (rosbag2) or a `.mcap` file (bare).
    pub path: PathBuf,
    /// Chunk compression.
    pub compression: Compression,
    /// Layout.
    pub layout: Layout,
}

impl BagOutput {
    fn create(&self) -> Result<BagWriter, ReplayError> {
        BagWriter::create(
            &self.path,
            Options {
                compression: self.compression,
                layout: self.layout,
                ..Options::default()
            },
        )
        .map_err(ReplayError::Write)
    }
}

/// QoS of sensor inputs (rclcpp's `SensorDataQoS`: best effort, keep last 5).
pub fn sensor_qos() -> Qos {
    Qos {
        depth: 5,
        reliability: Reliability::BestEffort,
        ..Qos::default()
    }
}

// ---------------------------------------------------------------------------------------
// simulate

/// What to simulate.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateOptions {
    /// Scenario (truth, rates, seed).
    pub sim: SimConfig,
    /// Topics, types and frames of the inputs.
    pub params: Params,
    /// Output.
    pub output: BagOutput,
}

/// What [`simulate`] wrote.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SimulateSummary {
    /// The `.mcap` written.
    pub mcap_path: PathBuf,
    /// INS messages.
    pub ins_messages: u64,
    /// Aid messages.
    pub aid_messages: u64,
    /// Truth messages.
    pub truth_messages: u64,
}

fn header(stamp_ns: i64, frame_id: &str) -> Header {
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
pub fn truth_msg(t: &Truth, cfg: &SimConfig) -> SimTruth {
    let ch = |axis: &str, x: &nalgebra::Vector4<f64>| ChannelTruth {
        axis: axis.to_string(),
        state: [x[0], x[1], x[2], x[3]],
        tau_w: cfg.gyro.tau,
        sigma_w: cfg.gyro.sigma,
    };
    SimTruth {
        header: header(t.stamp_ns, "enu"),
        channels: vec![ch(AXES[0], &t.east), ch(AXES[1], &t.north)],
    }
}

fn add_velocity_topic(
    w: &mut BagWriter,
    name: &str,
    ty: VelocityMsgType,
) -> Result<crate::bag::TopicId, ReplayError> {
    let schema = msgs::schema_text(ty.ros_name()).unwrap_or_default();
    w.add_topic(name, ty.ros_name(), &schema, &[sensor_qos()])
        .map_err(ReplayError::Write)
}

/// Writes the simulated flight: INS and aid velocities on the configured topics, types
/// and frames (header stamp = log time = publish time = sample time) and
/// [`TRUTH_TOPIC`] at the aid rate.
///
/// # Errors
/// [`ReplayError::Usage`] for rates or a duration that are not positive,
/// [`ReplayError::Write`] when the bag cannot be written.
pub fn simulate(opts: &SimulateOptions) -> Result<SimulateSummary, ReplayError> {
    let cfg = &opts.sim;
    let positive = |x: f64| x.is_finite() && x > 0.0;
    if !(positive(cfg.duration) && positive(cfg.ins_rate) && positive(cfg.aid_rate)) {
        return Err(ReplayError::Usage(
            "duration and rates must be positive numbers".into(),
        ));
    }
    if cfg.aid_rate > cfg.ins_rate {
        return Err(ReplayError::Usage(format!(
            "the aid rate ({} Hz) must not exceed the INS rate ({} Hz)",
            cfg.aid_rate, cfg.ins_rate
        )));
    }
    if !(positive(cfg.gyro.sigma) && positive(cfg.gyro.tau)) {
        return Err(ReplayError::Usage(
            "the true sigma and tau must be positive numbers".into(),
        ));
    }
    let io = &opts.params.io;
    let mut w = opts.output.create()?;
    let ins = add_velocity_topic(&mut w, &resolve_topic(&io.ins_topic), io.ins_type)?;
    let aid = add_velocity_topic(&mut w, &resolve_topic(&io.aid_topic), io.aid_type)?;
    let truth = w
        .add_topic_for::<SimTruth>(TRUTH_TOPIC, &[Qos::default()])
        .map_err(ReplayError::Write)?;
    let mut n = [0u64; 3];
    let enc = |e: msgs::CdrError, topic: &str| {
        ReplayError::Write(BagError::Encode {
            path: opts.output.path.clone(),
            topic: topic.to_string(),
            source: e,
        })
    };
    for ev in Simulator::new(cfg.clone()) {
        match ev {
            SimEvent::Ins(s) => {
                let t = s.stamp_ns.max(0).unsigned_abs();
                let b = encode_velocity(io.ins_type, io.ins_frame, &s)
                    .map_err(|e| enc(e, &io.ins_topic))?;
                w.write(ins, t, t, &b).map_err(ReplayError::Write)?;
                n[0] += 1;
            }
            SimEvent::Aid(s, tr) => {
                let t = s.stamp_ns.max(0).unsigned_abs();
                let b = encode_velocity(io.aid_type, io.aid_frame, &s)
                    .map_err(|e| enc(e, &io.aid_topic))?;
                w.write(aid, t, t, &b).map_err(ReplayError::Write)?;
                w.write_msg(truth, t, t, &truth_msg(&tr, cfg))
                    .map_err(ReplayError::Write)?;
                n[1] += 1;
                n[2] += 1;
            }
        }
    }
    let summary = w.finish().map_err(ReplayError::Write)?;
    Ok(SimulateSummary {
        mcap_path: summary.mcap_path,
        ins_messages: n[0],
        aid_messages: n[1],
        truth_messages: n[2],
    })
}

// ---------------------------------------------------------------------------------------
// replay

/// How to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// Parameters (estimator and topics).
    pub params: Params,
    /// Output.
    pub output: BagOutput,
    /// Show a progress bar on stderr for long bags.
    pub progress: bool,
    /// Also run the plain nominal filter (the paper's M1-M4 with the nominal gyro
    /// model, per channel, on the estimator's observations) and write its estimates to
    /// [`NOMINAL_TOPIC`].
    pub with_nominal: bool,
}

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

/// What [`replay`] did.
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
    /// Undecodable messages (the first few quoted, with file, topic and position).
    pub decode_errors: Vec<String>,
    /// Problems with the bag: damage and notes from the reader.
    pub bag_notes: Vec<String>,
}

fn topic_problem(reader: &BagReader, key: &str, name: &str, ty: VelocityMsgType) -> Option<String> {
    match reader.topic(name) {
        None => Some(format!("topic {name} ({key}) is not in the bag")),
        Some(t) if t.type_name != ty.ros_name() => Some(format!(
            "topic {name} has type {}, but {key} expects {} (set {}_type to read it)",
            t.type_name,
            ty.ros_name(),
            key.trim_end_matches("_topic"),
        )),
        Some(t) if t.message_count == 0 => Some(format!("topic {name} ({key}) has no messages")),
        Some(_) => None,
    }
}

/// Replays `input` (a rosbag2 directory or a bare `.mcap`, read with
/// [`BagReader::open_recover`], messages in log-time order) through the
/// [`Pipeline`], writing the input topics it used (copied as they are), [`TRUTH_TOPIC`]
/// if present, [`STATE_TOPIC`] and [`DIAGNOSTICS_TOPIC`].
///
/// Damage in the bag (truncation, a corrupt record) and undecodable messages are
/// reported in the summary, naming file, topic and position; what is valid is still
/// processed.
///
/// # Errors
/// [`ReplayError::Params`] for invalid parameters; [`ReplayError::Open`] when the bag
/// cannot be read at all; [`ReplayError::NothingToProcess`] when an input topic is
/// missing, has another type or no messages (no output is written), or when no aid
/// update could be made (the output is written); [`ReplayError::Write`].
pub fn replay(input: &Path, opts: &ReplayOptions) -> Result<ReplaySummary, ReplayError> {
    let mut pipeline = Pipeline::new(&opts.params)?;
    let reader = BagReader::open_recover(input).map_err(ReplayError::Open)?;
    let io = &opts.params.io;
    let ins_topic = pipeline.ins_topic().to_string();
    let aid_topic = pipeline.aid_topic().to_string();
    let mut bag_notes: Vec<String> = reader.damage().iter().map(ToString::to_string).collect();
    if !bag_notes.is_empty() {
        let last = reader.messages().iter().map(|m| m.log_time).max();
        bag_notes.push(match last {
            Some(t) => format!(
                "{} message(s) before the damage were read (up to log time {t} ns) and replayed",
                reader.messages().len()
            ),
            None => "no message could be read before the damage".to_string(),
        });
    }
    bag_notes.extend(reader.notes().iter().map(ToString::to_string));
    let problems: Vec<String> = [
        topic_problem(&reader, "ins_topic", &ins_topic, io.ins_type),
        topic_problem(&reader, "aid_topic", &aid_topic, io.aid_type),
    ]
    .into_iter()
    .flatten()
    .collect();
    if !problems.is_empty() {
        let mut reason = problems.join("; ");
        let have: Vec<String> = reader
            .topics()
            .iter()
            .map(|t| format!("{} ({})", t.name, t.type_name))
            .collect();
        if have.is_empty() {
            reason.push_str("; the bag has no readable topics");
        } else {
            let _ = write!(reason, "; the bag has: {}", have.join(", "));
        }
        if !bag_notes.is_empty() {
            let _ = write!(reason, " (bag reader: {})", bag_notes.join("; "));
        }
        return Err(ReplayError::NothingToProcess {
            file: input.to_path_buf(),
            reason,
        });
    }
    let mut w = opts.output.create()?;
    // Copy the topics used, as recorded (schema, QoS, hash).
    let mut copied: Vec<(String, crate::bag::TopicId)> = Vec::new();
    for name in [&ins_topic, &aid_topic, &TRUTH_TOPIC.to_string()] {
        if let Some(t) = reader.topic(name) {
            let id = w.copy_topic(t).map_err(ReplayError::Write)?;
            copied.push((t.name.clone(), id));
        }
    }
    let state_topic = w
        .add_topic_for::<InsHealth>(STATE_TOPIC, &[Qos::default()])
        .map_err(ReplayError::Write)?;
    let diag_topic = w
        .add_topic_for::<DiagnosticArray>(DIAGNOSTICS_TOPIC, &[Qos::default()])
        .map_err(ReplayError::Write)?;
    let mut nominal = if opts.with_nominal {
        pipeline.keep_updates(true);
        let id = w
            .add_topic_for::<NominalEstimate>(NOMINAL_TOPIC, &[Qos::default()])
            .map_err(ReplayError::Write)?;
        Some((id, NominalFilters::new(&opts.params.estimator)))
    } else {
        None
    };

    let messages = reader.messages();
    let start_ns = messages.first().map_or(0, |m| m.log_time);
    let end_ns = messages.last().map_or(0, |m| m.log_time);
    let file = reader
        .files()
        .first()
        .cloned()
        .unwrap_or_else(|| input.to_path_buf());
    let bar = (opts.progress && messages.len() >= PROGRESS_MIN_MESSAGES).then(|| {
        let b = indicatif::ProgressBar::new(messages.len() as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{spinner} replay [{elapsed_precise}] {wide_bar} {pos}/{len} msgs ({per_sec}, eta {eta})",
        ) {
            b.set_style(style);
        }
        b
    });
    let mut summary = ReplaySummary {
        input: input.to_path_buf(),
        output: PathBuf::new(),
        ins_topic: ins_topic.clone(),
        aid_topic: aid_topic.clone(),
        messages_read: messages.len() as u64,
        input_messages: 0,
        states: 0,
        diagnostics: 0,
        nominal: 0,
        duration_s: ns_to_s(i64::try_from(end_ns - start_ns).unwrap_or(i64::MAX)),
        level_changes: Vec::new(),
        channels: Vec::new(),
        counters: InputCounters::default(),
        decode_errors: Vec::new(),
        bag_notes,
    };
    let mut index = [0u64; 2];
    let mut decode_errors = 0usize;
    for (i, m) in messages.iter().enumerate() {
        if let Some(b) = &bar
            && i % 4096 == 0
        {
            b.set_position(i as u64);
        }
        let Some(&(_, id)) = copied.iter().find(|(n, _)| **n == *m.topic) else {
            continue;
        };
        w.write(id, m.log_time, m.publish_time, &m.data)
            .map_err(ReplayError::Write)?;
        let Some(source) = pipeline.source_of(&m.topic) else {
            continue;
        };
        let k = usize::from(source == crate::estimator::Source::Aid);
        let time_ns = i64::try_from(m.log_time).unwrap_or(i64::MAX);
        summary.input_messages += 1;
        for o in pipeline.on_message(&m.topic, time_ns, &m.data) {
            match o {
                Output::State(h) => {
                    w.write_msg(state_topic, m.log_time, m.log_time, &*h)
                        .map_err(ReplayError::Write)?;
                    summary.states += 1;
                }
                Output::Diagnostics(d) => {
                    w.write_msg(diag_topic, m.log_time, m.log_time, &d)
                        .map_err(ReplayError::Write)?;
                    summary.diagnostics += 1;
                }
                Output::LevelChanged {
                    stamp_ns,
                    channel,
                    from,
                    to,
                    reason,
                } => summary.level_changes.push(LevelChange {
                    t_s: ns_to_s(stamp_ns - i64::try_from(start_ns).unwrap_or(0)),
                    stamp_ns,
                    channel: AXES.get(channel).copied().unwrap_or("?"),
                    from,
                    to,
                    reason,
                }),
                Output::DecodeError { topic, error, .. } => {
                    decode_errors += 1;
                    if summary.decode_errors.len() < MAX_QUOTED_ERRORS {
                        summary.decode_errors.push(format!(
                            "{}: topic {topic}: message #{} of the topic at log time {} ns ({:.3} s from start): {error}",
                            file.display(),
                            index[k],
                            m.log_time,
                            ns_to_s(i64::try_from(m.log_time - start_ns).unwrap_or(0)),
                        ));
                    }
                }
                Output::Rejected { .. } | Output::Reset { .. } => {}
            }
        }
        if let Some((id, filters)) = &mut nominal {
            for u in pipeline.take_updates() {
                let msg = filters.step(&u);
                w.write_msg(*id, m.log_time, m.log_time, &msg)
                    .map_err(ReplayError::Write)?;
                summary.nominal += 1;
            }
        }
        index[k] += 1;
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    if decode_errors > summary.decode_errors.len() {
        let more = decode_errors - summary.decode_errors.len();
        summary
            .decode_errors
            .push(format!("... and {more} more undecodable message(s)"));
    }
    let written = w.finish().map_err(ReplayError::Write)?;
    summary.output = written.mcap_path;
    summary.counters = *pipeline.estimator().counters();
    if let Some(u) = pipeline.last_update() {
        let th = *pipeline.thresholds();
        summary.channels = u
            .channels
            .iter()
            .zip(AXES)
            .enumerate()
            .map(|(k, (c, channel))| {
                let id = &c.identification;
                FinalChannel {
                    channel,
                    level: pipeline.estimator().channel_level(k),
                    sigma_w_deg_h: id.sigma / DEG_PER_HOUR,
                    sigma_w_interval_deg_h: [
                        id.sigma_lo / DEG_PER_HOUR,
                        id.sigma_hi / DEG_PER_HOUR,
                    ],
                    tau_w_s: id.tau,
                    tau_w_interval_s: [id.tau_lo, id.tau_hi],
                    nominal_sigma_w_deg_h: c.nominal_sigma / DEG_PER_HOUR,
                    nominal_tau_w_s: c.nominal_tau,
                    glr: c.glr,
                    reason: c.reason(&th),
                }
            })
            .collect();
    }
    if summary.states == 0 {
        let c = &summary.counters;
        return Err(ReplayError::NothingToProcess {
            file: input.to_path_buf(),
            reason: format!(
                "no aid update could be made from {} message(s) on {ins_topic} and {aid_topic} \
                 (INS accepted {}, rejected {}; aid rejected {}; undecodable {}); output written to {}",
                summary.input_messages,
                c.ins.accepted,
                c.ins.rejected(),
                c.aid.rejected(),
                c.ins.decode_error + c.aid.decode_error,
                summary.output.display()
            ),
        });
    }
    Ok(summary)
}

/// The plain nominal filter of both channels: [`FixedFilter`] with the nominal gyro
/// model, fed the estimator's `z` and `r`.
struct NominalFilters {
    filters: [FixedFilter; 2],
}

impl NominalFilters {
    fn new(p: &EstimatorParams) -> Self {
        let model = LoopModel {
            gravity: p.gravity,
            earth_radius: p.earth_radius,
            accel_sigma: p.accel_sigma,
            accel_tau: p.accel_tau,
        };
        let gyro = GyroModel {
            tau: p.tau_w_nominal,
            sigma: p.sigma_w_nominal,
        };
        let f = || {
            FixedFilter::new(
                model,
                gyro,
                p.initial_velocity_sigma,
                p.initial_tilt_sigma,
                // A reference filter: exact (never frozen); one cell, so it costs nothing.
                0.0,
            )
        };
        Self {
            filters: [f(), f()],
        }
    }

    /// One aid update: each channel's filter takes the observation the estimator used.
    /// A sample the filter refuses (non-finite, stamp backwards) leaves it at its prior;
    /// the innovation is then NaN.
    fn step(&mut self, u: &Update) -> NominalEstimate {
        let channels = self
            .filters
            .iter_mut()
            .zip(&u.channels)
            .zip(AXES)
            .map(|((f, c), axis)| {
                let inn = f.step(u.stamp_ns, c.observation, c.observation_variance);
                let (x, p) = f.estimate();
                let (innovation, innovation_sigma) =
                    inn.map_or((f64::NAN, f64::NAN), |i| (i.nu, i.s.sqrt()));
                let mut covariance = [0.0; 16];
                for (i, v) in covariance.iter_mut().enumerate() {
                    *v = p[(i / 4, i % 4)];
                }
                NominalChannel {
                    axis: axis.to_string(),
                    state: [x[0], x[1], x[2], x[3]],
                    covariance,
                    innovation,
                    innovation_sigma,
                    tau_w: f.gyro().tau,
                    sigma_w: f.gyro().sigma,
                }
            })
            .collect();
        NominalEstimate {
            header: header(u.stamp_ns, "enu"),
            channels,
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
        writeln!(
            f,
            "  {} messages read, {} on {} and {}, {:.1} s of message time; wrote {} states, {} diagnostics",
            self.messages_read,
            self.input_messages,
            self.ins_topic,
            self.aid_topic,
            self.duration_s,
            self.states,
            self.diagnostics
        )?;
        if self.nominal > 0 {
            writeln!(
                f,
                "  wrote {} plain nominal filter estimates ({NOMINAL_TOPIC})",
                self.nominal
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
        for (name, n) in [("INS", &self.counters.ins), ("aid", &self.counters.aid)] {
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
