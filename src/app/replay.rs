//! `replay`: a bag run through the [`Pipeline`] into a new bag with the estimator's
//! outputs, and a summary.
//!
//! Deterministic: the same input bag and parameters give the same bytes out. Nothing
//! here reads a clock.

mod fleet;
mod nominal;
mod summary;
mod threads;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::estimation::estimator::{AXES, Event, Source};
use crate::estimation::units::{DEG_PER_HOUR, ns_to_s};
use crate::io::bag::{BagError, BagStream, BagWriter, Compression, Layout, Options, Qos, TopicId};
use crate::io::msgs::{DiagnosticArray, InsHealth, NominalEstimate};
use crate::io::pipeline::{Output, Pipeline};
use crate::io::topics;
use crate::params::{ParamError, Params, VelocityMsgType};

pub use fleet::{FleetItem, FleetSummary, expand_inputs, fleet_json, is_fleet_dir, replay_fleet};
use nominal::NominalFilters;
pub use summary::{FinalChannel, LevelChange, OverallLevel, ReplaySummary, WaitingAtEnd};
use threads::{Item, Reader, Writer};

/// Decode errors quoted one by one in a summary; the rest are only counted.
const MAX_QUOTED_ERRORS: usize = 20;

/// Bags with more messages than this get a progress bar (when asked for).
const PROGRESS_MIN_MESSAGES: usize = 200_000;

/// Errors of [`replay`] and [`crate::app::simulate::simulate`].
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
    /// Process exit code ([`crate::app::cli::exit`]): 2 for parameter and usage errors
    /// (an output that exists already is one), 3 when the output cannot be written, 1
    /// for the rest.
    pub fn exit_code(&self) -> u8 {
        match self {
            ReplayError::Params(_) | ReplayError::Usage(_) => 2,
            ReplayError::Write(BagError::Exists { .. }) => 2,
            ReplayError::Write(_) => 3,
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
    pub(crate) fn create(&self) -> Result<BagWriter, ReplayError> {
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
    /// [`topics::NOMINAL`].
    pub with_nominal: bool,
}

/// Replays `input` (a rosbag2 directory or a bare `.mcap`, read as a [`BagStream`]:
/// messages in log-time order, memory bounded by the bag's chunks) through the
/// [`Pipeline`], writing the input topics it used (copied as they are),
/// [`topics::TRUTH`] if present, [`topics::STATE_IN_BAG`] and [`topics::DIAGNOSTICS`].
///
/// Reading, estimation and writing run on three threads joined by bounded channels
/// (see `threads.rs`); the output is written in the order a single thread would
/// write it, so the same bag and parameters give the same bytes.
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
    replay_on(input, opts, true, None)
}

/// One flight of a unit replayed with its ledger (`replay --ledger`, `ledger import`):
/// what the replay takes from the unit's ledger and what it leaves for it.
#[derive(Debug, Clone, Default)]
pub struct LedgerSession {
    /// The unit (the parameter `hardware_id`).
    pub hardware_id: String,
    /// The unit's flights already in the ledger.
    pub flights: Vec<crate::ledger::FlightRecord>,
    /// This flight's id (the bag digest; `None`: its first stamp). Left out of the
    /// prior: a bag replayed again is not its own prior.
    pub flight_id: Option<String>,
    /// Half-life of the prior in flight hours (0: every flight counts).
    pub half_life_h: f64,
    /// The prior loaded, per channel (set by the replay).
    pub prior: [Option<crate::ledger::Combined>; 2],
    /// The flight's record (set by the replay at its end).
    pub record: Option<crate::ledger::FlightRecord>,
}

/// [`replay`] of one flight of a unit with its ledger: the unit's earlier flights
/// are the estimator's prior before the first message, and the flight's record is
/// left in `session` at the end (the caller writes it).
///
/// # Errors
/// As [`replay`].
pub fn replay_with_ledger(
    input: &Path,
    opts: &ReplayOptions,
    session: &mut LedgerSession,
) -> Result<ReplaySummary, ReplayError> {
    replay_on(input, opts, true, Some(session))
}

/// [`replay`], with reading and writing on threads of their own or (`threaded`
/// false) all on the caller's thread; the same bytes either way.
pub(crate) fn replay_on(
    input: &Path,
    opts: &ReplayOptions,
    threaded: bool,
    mut session: Option<&mut LedgerSession>,
) -> Result<ReplaySummary, ReplayError> {
    opts.params.require_latitude()?;
    let mut pipeline = Pipeline::new(&opts.params)?;
    if let Some(s) = session.as_deref_mut() {
        s.prior = pipeline.load_prior(&s.flights, s.flight_id.as_deref(), s.half_life_h);
    }
    let stream = BagStream::open(input).map_err(ReplayError::Open)?;
    let bag_notes = reader_notes(&stream);
    check_input_topics(input, &stream, &pipeline, &opts.params, &bag_notes)?;
    // Optional inputs the bag lacks: noted (after the reader's notes) in the summary.
    let mut missing_inputs = Vec::new();
    for (key, name, instead) in [
        (
            "imu_topic",
            pipeline.imu_topic(),
            "the attitude comes from the flight path and the specific force from the INS velocity",
        ),
        (
            "position_topic",
            pipeline.position_topic(),
            "the site parameters give the latitude and height",
        ),
    ] {
        if let Some(n) = name.filter(|n| stream.topic(n).is_none()) {
            missing_inputs.push(format!("{key} {n} is not in the bag: {instead}"));
        }
    }
    let (w, mut out) = Outputs::create(&stream, &mut pipeline, opts)?;
    let total = stream.message_count();
    let file = stream
        .files()
        .first()
        .cloned()
        .unwrap_or_else(|| input.to_path_buf());
    let mut summary = ReplaySummary {
        input: input.to_path_buf(),
        output: PathBuf::new(),
        ins_topic: pipeline.ins_topic().to_string(),
        aid_topic: pipeline.aid_topic().to_string(),
        imu_topic: pipeline.imu_topic().map(str::to_string),
        position_topic: pipeline.position_topic().map(str::to_string),
        error_model: opts.params.estimator.error_model.as_str(),
        messages_read: 0,
        input_messages: 0,
        states: 0,
        diagnostics: 0,
        nominal: 0,
        duration_s: 0.0,
        level_changes: Vec::new(),
        channels: Vec::new(),
        counters: Default::default(),
        waiting_at_end: Default::default(),
        decode_errors: Vec::new(),
        bag_notes: Vec::new(),
    };
    let bar = progress_bar(opts.progress, usize::try_from(total).unwrap_or(usize::MAX));
    let output_path = opts.output.path.clone();
    let (written, stream, errors, stopped) = std::thread::scope(|scope| {
        let (mut reader, mut writer) = if threaded {
            (Reader::spawn(scope, stream), Writer::spawn(scope, w))
        } else {
            (Reader::inline(stream), Writer::inline(w))
        };
        let mut errors: Option<DecodeErrors> = None;
        let mut stopped = None;
        let mut i = 0u64;
        while let Some(batch) = reader.next() {
            let batch = match batch {
                Ok(b) => b,
                Err(e) => {
                    stopped = Some(e);
                    break;
                }
            };
            for (m, data) in batch.iter() {
                if let Some(b) = &bar
                    && i.is_multiple_of(4096)
                {
                    b.set_position(i);
                }
                i += 1;
                // Times are quoted from the first message's (the earliest) log time.
                let errors = errors.get_or_insert_with(|| DecodeErrors {
                    file: file.clone(),
                    start_ns: m.log_time,
                    index: [0; 2],
                    count: 0,
                });
                out.message(m, data, &mut pipeline, &mut summary, errors, &mut writer);
            }
            reader.recycle(batch);
        }
        let written = writer.finish(&output_path);
        (written, reader.finish(), errors, stopped)
    });
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let stream = stream.ok_or_else(|| {
        ReplayError::Open(BagError::Io {
            path: input.to_path_buf(),
            what: "reading the input bag",
            source: std::io::Error::other("the reader thread panicked"),
        })
    })?;
    let (read, first, last) = stream.yielded();
    summary.messages_read = read;
    summary.duration_s = match (first, last) {
        (Some(a), Some(b)) => ns_to_s(i64::try_from(b - a).unwrap_or(i64::MAX)),
        _ => 0.0,
    };
    summary.bag_notes = reader_notes(&stream);
    summary.bag_notes.extend(missing_inputs);
    if let Some(e) = stopped {
        summary.bag_notes.push(format!(
            "reading stopped: {e}; the messages before were replayed"
        ));
    }
    if let Some(errors) = &errors {
        errors.close(&mut summary);
    }
    summary.output = written.map_err(ReplayError::Write)?.mcap_path;
    summary.counters = *pipeline.estimator().counters();
    let (ins, aid) = pipeline.estimator().waiting();
    summary.waiting_at_end = WaitingAtEnd {
        ins: ins as u64,
        aid: aid as u64,
    };
    summary.channels = final_channels(&pipeline);
    if let Some(s) = session {
        s.record = pipeline.flight_record(&s.hardware_id, s.flight_id.as_deref());
    }
    if summary.states == 0 {
        return Err(no_update(input, &summary));
    }
    Ok(summary)
}

/// The reader's damage and notes, as the summary quotes them.
/// Before the replay, from the first pass; after it, with what the stream found and
/// yielded.
fn reader_notes(reader: &BagStream) -> Vec<String> {
    let mut notes: Vec<String> = reader.damage().iter().map(ToString::to_string).collect();
    if !notes.is_empty() {
        let (read, _, last) = reader.yielded();
        let (read, last) = match last {
            Some(_) => (read, last),
            None => (reader.message_count(), reader.last_log_time()),
        };
        notes.push(match last {
            Some(t) => format!(
                "{read} message(s) before the damage were read (up to log time {t} ns) and replayed"
            ),
            None => "no message could be read before the damage".to_string(),
        });
    }
    notes.extend(reader.notes().iter().map(ToString::to_string));
    notes
}

fn topic_problem(reader: &BagStream, key: &str, name: &str, ty: VelocityMsgType) -> Option<String> {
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

/// Both input topics must be in the bag with the configured types and some messages;
/// otherwise nothing is written and the error lists what the bag does have.
fn check_input_topics(
    input: &Path,
    reader: &BagStream,
    pipeline: &Pipeline,
    params: &Params,
    bag_notes: &[String],
) -> Result<(), ReplayError> {
    let io = &params.io;
    // The coupled model's latitude, when only the INS position can give it.
    let no_latitude = (params.estimator.error_model == crate::params::ErrorModel::Coupled
        && params.estimator.site_latitude.is_none())
    .then(|| pipeline.position_topic())
    .flatten()
    .filter(|n| reader.topic(n).is_none())
    .map(|n| {
        format!(
            "position_topic {n} is not in the bag and site_latitude is not set: the coupled \
             error model needs the latitude"
        )
    });
    let problems: Vec<String> = [
        topic_problem(reader, "ins_topic", pipeline.ins_topic(), io.ins_type),
        topic_problem(reader, "aid_topic", pipeline.aid_topic(), io.aid_type),
        no_latitude,
    ]
    .into_iter()
    .flatten()
    .collect();
    if problems.is_empty() {
        return Ok(());
    }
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
    Err(ReplayError::NothingToProcess {
        file: input.to_path_buf(),
        reason,
    })
}

fn progress_bar(wanted: bool, messages: usize) -> Option<indicatif::ProgressBar> {
    (wanted && messages >= PROGRESS_MIN_MESSAGES).then(|| {
        let b = indicatif::ProgressBar::new(messages as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{spinner} replay [{elapsed_precise}] {wide_bar} {pos}/{len} msgs ({per_sec}, eta {eta})",
        ) {
            b.set_style(style);
        }
        b
    })
}

/// The results bag's topics: the copied input topics, the outputs, and the optional
/// plain nominal filter.
struct Outputs {
    copied: Vec<(String, TopicId)>,
    state: TopicId,
    diagnostics: TopicId,
    nominal: Option<(TopicId, NominalFilters)>,
    /// Named in an encoding error.
    path: PathBuf,
}

impl Outputs {
    fn create(
        reader: &BagStream,
        pipeline: &mut Pipeline,
        opts: &ReplayOptions,
    ) -> Result<(BagWriter, Self), ReplayError> {
        let mut w = opts.output.create()?;
        // Copy the topics used, as recorded (schema, QoS, hash).
        let mut copied = Vec::new();
        let inputs: Vec<&str> = pipeline.input_topics().map(|(_, t)| t).collect();
        for name in inputs.into_iter().chain([topics::TRUTH]) {
            if let Some(t) = reader.topic(name) {
                let id = w.copy_topic(t).map_err(ReplayError::Write)?;
                copied.push((t.name.clone(), id));
            }
        }
        let state = w
            .add_topic_for::<InsHealth>(topics::STATE_IN_BAG, &[Qos::default()])
            .map_err(ReplayError::Write)?;
        let diagnostics = w
            .add_topic_for::<DiagnosticArray>(topics::DIAGNOSTICS, &[Qos::default()])
            .map_err(ReplayError::Write)?;
        let nominal = if opts.with_nominal {
            pipeline.keep_updates(true);
            let id = w
                .add_topic_for::<NominalEstimate>(topics::NOMINAL, &[Qos::default()])
                .map_err(ReplayError::Write)?;
            Some((id, NominalFilters::new(&opts.params.estimator)))
        } else {
            None
        };
        Ok((
            w,
            Self {
                copied,
                state,
                diagnostics,
                nominal,
                path: opts.output.path.clone(),
            },
        ))
    }

    /// One message of the input bag: copied if its topic is kept, through the pipeline
    /// if it is an input, and what that produced queued for writing or summarised.
    fn message(
        &mut self,
        m: &Item<std::sync::Arc<str>>,
        data: &[u8],
        pipeline: &mut Pipeline,
        summary: &mut ReplaySummary,
        errors: &mut DecodeErrors,
        w: &mut Writer<'_>,
    ) {
        let Some(&(_, id)) = self.copied.iter().find(|(n, _)| **n == *m.topic) else {
            return;
        };
        // The input itself is written before what it produced, as it always was.
        w.push(id, m.log_time, m.publish_time, data);
        let Some(source) = pipeline.source_of(&m.topic) else {
            return;
        };
        let time_ns = i64::try_from(m.log_time).unwrap_or(i64::MAX);
        let log_time = m.log_time;
        summary.input_messages += 1;
        for o in pipeline.on_message(&m.topic, time_ns, data) {
            match o {
                Output::State(h) => {
                    w.push_msg(self.state, topics::STATE_IN_BAG, log_time, &*h, &self.path);
                    summary.states += 1;
                }
                Output::Diagnostics(d) => {
                    w.push_msg(
                        self.diagnostics,
                        topics::DIAGNOSTICS,
                        log_time,
                        &d,
                        &self.path,
                    );
                    summary.diagnostics += 1;
                }
                Output::Event(Event::LevelChanged {
                    stamp_ns,
                    channel,
                    from,
                    to,
                    reason,
                }) => summary.level_changes.push(LevelChange {
                    t_s: ns_to_s(stamp_ns - i64::try_from(errors.start_ns).unwrap_or(0)),
                    stamp_ns,
                    channel: AXES.get(channel).copied().unwrap_or("?"),
                    from,
                    to,
                    reason,
                }),
                Output::DecodeError { topic, error, .. } => {
                    errors.quote(summary, source, log_time, &topic, &error);
                }
                Output::Event(_) => {}
            }
        }
        if let Some((id, filters)) = &mut self.nominal {
            for u in pipeline.take_updates() {
                w.push_msg(
                    *id,
                    topics::NOMINAL,
                    log_time,
                    &filters.step(&u),
                    &self.path,
                );
                summary.nominal += 1;
            }
        }
        errors.index[usize::from(source == Source::Aid)] += 1;
    }
}

/// Undecodable input messages: the first [`MAX_QUOTED_ERRORS`] quoted with file, topic
/// and position, the rest counted.
struct DecodeErrors {
    file: PathBuf,
    start_ns: u64,
    /// Messages seen per input (INS, aid), for the position.
    index: [u64; 2],
    count: usize,
}

impl DecodeErrors {
    fn quote(
        &mut self,
        summary: &mut ReplaySummary,
        source: Source,
        log_time: u64,
        topic: &str,
        error: &str,
    ) {
        self.count += 1;
        if summary.decode_errors.len() < MAX_QUOTED_ERRORS {
            summary.decode_errors.push(format!(
                "{}: topic {topic}: message #{} of the topic at log time {} ns ({:.3} s from start): {error}",
                self.file.display(),
                self.index[usize::from(source == Source::Aid)],
                log_time,
                ns_to_s(i64::try_from(log_time - self.start_ns).unwrap_or(0)),
            ));
        }
    }

    fn close(&self, summary: &mut ReplaySummary) {
        if self.count > summary.decode_errors.len() {
            let more = self.count - summary.decode_errors.len();
            summary
                .decode_errors
                .push(format!("... and {more} more undecodable message(s)"));
        }
    }
}

/// Each channel's level and identified model after the last update.
fn final_channels(pipeline: &Pipeline) -> Vec<FinalChannel> {
    let Some(u) = pipeline.last_update() else {
        return Vec::new();
    };
    let th = *pipeline.thresholds();
    u.channels
        .iter()
        .zip(AXES)
        .enumerate()
        .map(|(k, (c, channel))| {
            let id = &c.identification;
            FinalChannel {
                channel,
                level: pipeline.estimator().channel_level(k),
                sigma_w_deg_h: id.sigma / DEG_PER_HOUR,
                sigma_w_interval_deg_h: [id.sigma_lo / DEG_PER_HOUR, id.sigma_hi / DEG_PER_HOUR],
                tau_w_s: id.tau,
                tau_w_interval_s: [id.tau_lo, id.tau_hi],
                nominal_sigma_w_deg_h: c.nominal_sigma / DEG_PER_HOUR,
                nominal_tau_w_s: c.nominal_tau,
                glr: c.glr,
                reason: c.reason(&th),
            }
        })
        .collect()
}

fn no_update(input: &Path, summary: &ReplaySummary) -> ReplayError {
    let c = &summary.counters;
    ReplayError::NothingToProcess {
        file: input.to_path_buf(),
        reason: format!(
            "no aid update could be made from {} message(s) on {} and {} \
             (INS accepted {}, rejected {}; aid rejected {}; undecodable {}); output written to {}",
            summary.input_messages,
            summary.ins_topic,
            summary.aid_topic,
            c.ins.accepted,
            c.ins.rejected(),
            c.aid.rejected(),
            c.ins.decode_error + c.aid.decode_error,
            summary.output.display()
        ),
    }
}
