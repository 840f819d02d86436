//! `ins-health play` and `ins-health record`: bags to and from DDS, on ros2-client /
//! RustDDS, with the node's discovery settings (loopback only unless told otherwise).
//!
//! Messages travel as raw CDR (`RawCdr`, `ros/session.rs`): play publishes the recorded
//! bytes of any type under the recorded type name, record stores the received bytes as
//! they are.
//! RustDDS writes its own encapsulation header (CDR little-endian); a recorded message
//! whose header is not little-endian CDR is skipped with a note (re-encoding it would
//! need the type). Record assumes received samples are little-endian CDR (what every
//! DDS implementation on x86/ARM writes) and stores them with the `00 01 00 00` header.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use futures::stream::{LocalBoxStream, SelectAll, StreamExt};
use ros2_client::{
    Context, NodeOptions, Publisher, QosProfile,
    qos::{History, Reliability},
};

use crate::io::bag::{BagError, BagReader, BagWriter, Compression, Layout, Options, Qos};
use crate::io::msgs::{self, RosMsg};
use crate::ros::discovery::DiscoveryConfig;
use crate::ros::session::{
    RELIABLE, RawCdr, RawSeed, Session, SessionError, dds, qos_from_recorded, ros_name,
};

/// A session of its own for `play` or `record`, node `name` in the root namespace.
fn open_session(name: &str) -> Result<Session, LiveError> {
    let discovery = DiscoveryConfig::from_env()?;
    Ok(Session::open(
        &discovery,
        ("/", name),
        NodeOptions::new().enable_rosout(false),
    )?)
}

/// Errors of `play` and `record`.
#[derive(Debug, thiserror::Error)]
pub(crate) enum LiveError {
    /// The bag cannot be read or written.
    #[error(transparent)]
    Bag(#[from] BagError),
    /// A DDS entity or a name could not be created.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// Bad usage (option values, unknown topic types).
    #[error("{0}")]
    Usage(String),
    /// The runtime or the signal handlers could not be set up.
    #[error("runtime: {0}")]
    Runtime(#[from] std::io::Error),
    /// Bad discovery environment.
    #[error(transparent)]
    Discovery(#[from] crate::ros::discovery::DiscoveryError),
    /// `--wait-for-subscribers`: not enough subscriptions matched in time.
    #[error(
        "no {wanted} matched subscription(s) within {timeout_s} s on: {}",
        short.join(", ")
    )]
    NoSubscribers {
        /// Subscriptions asked for, per topic.
        wanted: usize,
        /// The wait, s.
        timeout_s: f64,
        /// `topic (n matched)` for each topic short of `wanted`.
        short: Vec<String>,
    },
}

fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

// ---------------------------------------------------------------------------------------
// play

/// How to play a bag.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct PlayOptions {
    /// Speed factor on the recorded timing; `0` = as fast as `max_rate` allows.
    pub rate: f64,
    /// Messages per second at most (every mode; bounds `rate 0`).
    pub max_rate: f64,
    /// Publish `/clock` (`rosgraph_msgs/msg/Clock`) at `clock_hz` of bag time.
    pub clock: bool,
    /// `/clock` rate, Hz of bag time.
    pub clock_hz: f64,
    /// Play again from the start at the end (until killed).
    pub repeat: bool,
    /// Play only messages with a log time within this many seconds of the first.
    pub until_s: Option<f64>,
    /// Seconds between creating the publishers (or, with `wait_subscribers`, their
    /// matching) and the first message.
    pub delay_s: f64,
    /// Before the first message, wait until every played topic has at least this many
    /// matched subscriptions (0: do not wait; as `ros2 topic pub -w N`).
    pub wait_subscribers: usize,
    /// How long to wait for them at most, s; then `play` fails naming the topics short
    /// of subscribers.
    pub wait_timeout_s: f64,
    /// Play only these topics (empty: all).
    pub topics: Vec<String>,
    /// Publish every topic reliable with a history of [`RELIABLE_DEPTH`], whatever
    /// the recorded QoS (for reliable subscribers: they match only reliable writers).
    pub reliable: bool,
}

/// `--reliable`'s keep-last depth: a lost sample can be repaired while it is among the
/// last this many (2 s of a 500 Hz topic).
pub(crate) const RELIABLE_DEPTH: usize = 1000;

impl Default for PlayOptions {
    fn default() -> Self {
        PlayOptions {
            rate: 1.0,
            max_rate: 5000.0,
            clock: false,
            clock_hz: 100.0,
            repeat: false,
            until_s: None,
            delay_s: 2.0,
            wait_subscribers: 0,
            wait_timeout_s: 30.0,
            topics: Vec::new(),
            reliable: false,
        }
    }
}

/// What `play` did.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct PlaySummary {
    /// Messages published per topic.
    pub published: BTreeMap<String, u64>,
    /// Clock messages published.
    pub clock: u64,
    /// Notes (skipped topics or messages).
    pub notes: Vec<String>,
    /// Wall time of the publishing, s.
    pub wall_s: f64,
}

/// Plays `bag`: every topic under its recorded type, with its recorded QoS (or sensor
/// data QoS when none is recorded), at the recorded timing scaled by `rate`.
///
/// # Errors
/// [`LiveError::Bag`] if the bag cannot be read, [`LiveError::Usage`] for bad options, [`LiveError::Session`].
pub(crate) fn play(bag: &Path, opts: &PlayOptions) -> Result<PlaySummary, LiveError> {
    if !(opts.rate.is_finite() && opts.rate >= 0.0) {
        return Err(LiveError::Usage(format!(
            "--rate must be >= 0, got {}",
            opts.rate
        )));
    }
    if !(opts.max_rate.is_finite() && opts.max_rate > 0.0) {
        return Err(LiveError::Usage("--max-rate must be > 0".into()));
    }
    let reader = BagReader::open_recover(bag)?;
    let mut summary = PlaySummary::default();
    summary
        .notes
        .extend(reader.damage().iter().map(ToString::to_string));
    if let Some(missing) = opts
        .topics
        .iter()
        .find(|w| !reader.topics().iter().any(|t| &t.name == *w))
    {
        return Err(LiveError::Usage(format!(
            "--topics: {missing} is not in {}",
            bag.display()
        )));
    }
    let mut session = open_session("ins_health_play")?;
    let mut pubs: BTreeMap<String, Publisher<RawCdr>> = BTreeMap::new();
    for t in reader.topics() {
        if !opts.topics.is_empty() && !opts.topics.contains(&t.name) {
            continue;
        }
        if t.type_name.split('/').count() != 3 {
            summary.notes.push(format!(
                "{}: type '{}' is not pkg/msg/Type: skipped",
                t.name, t.type_name
            ));
            continue;
        }
        let mut qos = qos_from_recorded(&t.offered_qos_profiles);
        if opts.reliable {
            qos = qos.reliability(RELIABLE).history(History::KeepLast {
                depth: RELIABLE_DEPTH,
            });
        }
        let name = ros_name(&crate::io::topics::resolve_in_root(&t.name))?;
        pubs.insert(t.name.clone(), session.writer(&name, &t.type_name, &qos)?);
    }
    let clock_pub: Option<Publisher<crate::ros::Clock>> = if opts.clock {
        let qos = QosProfile::publisher_default().reliability(Reliability::BestEffort);
        Some(session.writer(&ros_name("/clock")?, crate::ros::Clock::TYPE_NAME, &qos)?)
    } else {
        None
    };

    // Samples written before a reader matched are not delivered to it (volatile
    // durability): wait for the subscriptions when asked to, then the fixed delay (a
    // reader matches the writer a moment after the writer matched the reader; reliable
    // writers repair that gap, best-effort ones do not).
    let spinner = if opts.wait_subscribers > 0 {
        let spinner = start_spinner(&mut session)?;
        if let Err(e) = wait_for_subscribers(&session, &pubs, opts) {
            drop(pubs);
            drop(clock_pub);
            close(session, Some(spinner));
            return Err(e);
        }
        Some(spinner)
    } else {
        None
    };
    std::thread::sleep(Duration::from_secs_f64(opts.delay_s.clamp(0.0, 600.0)));

    let messages = reader.messages();
    let first = messages.first().map_or(0, |m| m.log_time);
    let limit = opts
        .until_s
        .map(|s| first.saturating_add((s.max(0.0) * 1e9) as u64));
    let min_gap = Duration::from_secs_f64(1.0 / opts.max_rate);
    let clock_period = (1e9 / opts.clock_hz.max(0.001)) as u64;
    let start = Instant::now();
    let mut skipped_header = 0u64;
    loop {
        let round = Instant::now();
        let mut next_at = round;
        let mut last_clock: Option<u64> = None;
        for m in messages {
            if limit.is_some_and(|l| m.log_time > l) {
                break;
            }
            let Some(p) = pubs.get(&*m.topic) else {
                continue;
            };
            // Pacing: recorded timing scaled, at most max_rate.
            let mut at = next_at;
            if opts.rate > 0.0 {
                let rel = Duration::from_secs_f64(
                    m.log_time.saturating_sub(first) as f64 / 1e9 / opts.rate,
                );
                at = at.max(round + rel);
            }
            let now = Instant::now();
            if at > now {
                std::thread::sleep(at - now);
            }
            next_at = at.max(Instant::now()) + min_gap;
            if let Some(c) = &clock_pub
                && last_clock.is_none_or(|l| m.log_time >= l.saturating_add(clock_period))
            {
                let t = i64::try_from(m.log_time).unwrap_or(i64::MAX);
                let clock = crate::ros::Clock {
                    clock: msgs::Time::from_nanos(t),
                };
                if c.publish(clock).is_ok() {
                    summary.clock += 1;
                }
                last_clock = Some(m.log_time);
            }
            let Some((head, body)) = m.data.split_at_checked(4) else {
                skipped_header += 1;
                continue;
            };
            if head[..2] != [0, 1] {
                skipped_header += 1;
                continue;
            }
            match p.publish(RawCdr(body.to_vec())) {
                Ok(()) => *summary.published.entry(m.topic.to_string()).or_default() += 1,
                Err(e) => tracing::warn!("{}: publish failed: {e:?}", m.topic),
            }
        }
        if !opts.repeat || messages.is_empty() {
            break;
        }
    }
    if skipped_header > 0 {
        summary.notes.push(format!(
            "{skipped_header} message(s) not in little-endian CDR were skipped"
        ));
    }
    summary.wall_s = start.elapsed().as_secs_f64();
    // Reliable writers: give the last samples time to be acknowledged.
    std::thread::sleep(Duration::from_millis(300));
    drop(pubs);
    drop(clock_pub);
    close(session, spinner);
    Ok(summary)
}

/// Ends `session` as the node does at shutdown: dropping the node tells the spinner to
/// stop, which removes its entities while the participant still runs (dropped with the
/// context first, RustDDS logs an ERROR for each).
fn close(session: Session, spinner: Option<std::thread::JoinHandle<()>>) {
    let Session { context, node } = session;
    drop(node);
    if let Some(h) = spinner
        && h.join().is_err()
    {
        tracing::warn!("ros2-client spinner panicked");
    }
    drop(context);
}

/// The node's spinner on a thread of its own (ros2-client's match table and graph are
/// kept by it); it stops when the node is dropped.
///
/// # Errors
/// [`LiveError::Runtime`], [`LiveError::Session`] if the runtime or the spinner cannot
/// be made.
fn start_spinner(session: &mut Session) -> Result<std::thread::JoinHandle<()>, LiveError> {
    let spinner = session.node.spinner().map_err(dds("spinner"))?;
    let spin_rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()?;
    Ok(std::thread::spawn(move || {
        if let Err(e) = spin_rt.block_on(spinner.spin()) {
            tracing::warn!("ros2-client spinner stopped: {e}");
        }
    }))
}

/// Blocks until every publisher in `pubs` has matched `opts.wait_subscribers`
/// subscriptions (ros2-client's match table: the spinner must run).
///
/// # Errors
/// [`LiveError::NoSubscribers`] after `opts.wait_timeout_s`; [`LiveError::Runtime`] if
/// the runtime cannot be made.
fn wait_for_subscribers(
    session: &Session,
    pubs: &BTreeMap<String, Publisher<RawCdr>>,
    opts: &PlayOptions,
) -> Result<(), LiveError> {
    let timeout = Duration::from_secs_f64(opts.wait_timeout_s.clamp(0.0, 3600.0));
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()?;
    let node = &session.node;
    let short: Vec<String> = rt.block_on(async {
        let deadline = tokio::time::Instant::now() + timeout;
        // The first match first (asking the count of a writer nothing matched yet
        // logs an ERROR in ros2-client), then the count.
        let mut unmatched = Vec::new();
        for (topic, p) in pubs {
            if tokio::time::timeout_at(deadline, p.wait_for_subscription(node))
                .await
                .is_err()
            {
                unmatched.push(format!("{topic} (0 matched)"));
            }
        }
        if !unmatched.is_empty() {
            return unmatched;
        }
        loop {
            let short: Vec<String> = pubs
                .iter()
                .map(|(topic, p)| (topic, p.get_subscription_count(node)))
                .filter(|(_, n)| *n < opts.wait_subscribers)
                .map(|(topic, n)| format!("{topic} ({n} matched)"))
                .collect();
            if short.is_empty() || tokio::time::Instant::now() >= deadline {
                return short;
            }
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    });
    if !short.is_empty() {
        return Err(LiveError::NoSubscribers {
            wanted: opts.wait_subscribers,
            timeout_s: timeout.as_secs_f64(),
            short,
        });
    }
    tracing::info!(
        "{} matched subscription(s) on each of {} topic(s)",
        opts.wait_subscribers,
        pubs.len()
    );
    Ok(())
}

// ---------------------------------------------------------------------------------------
// record

/// Types of the topics `record` knows without `--type`.
pub(crate) const KNOWN_TOPICS: &[(&str, &str)] = &[
    ("/ins_health/state", crate::io::msgs::InsHealth::TYPE_NAME),
    ("/diagnostics", crate::io::msgs::DiagnosticArray::TYPE_NAME),
    ("/ins/velocity", crate::io::msgs::TwistStamped::TYPE_NAME),
    ("/aid/velocity", crate::io::msgs::TwistStamped::TYPE_NAME),
    ("/ins/imu", crate::io::msgs::Imu::TYPE_NAME),
    ("/ins/fix", crate::io::msgs::NavSatFix::TYPE_NAME),
    ("/sim/truth", crate::io::msgs::SimTruth::TYPE_NAME),
    ("/clock", crate::ros::Clock::TYPE_NAME),
];

/// How long `record` waits for the graph to show the type of a topic given without one.
pub(crate) const DISCOVERY_WAIT: Duration = Duration::from_secs(5);

/// `pkg::msg::dds_::Type_` (the DDS type name of a ROS 2 message) as `pkg/msg/Type`.
#[must_use]
pub(crate) fn ros_type_from_dds(dds: &str) -> Option<String> {
    let (pkg, rest) = dds.split_once("::msg::dds_::")?;
    let name = rest.strip_suffix('_')?;
    (!pkg.is_empty() && !name.is_empty() && !name.contains("::"))
        .then(|| format!("{pkg}/msg/{name}"))
}

/// The types of `topics` as the DDS graph announces them (the publishers' SEDP), polled
/// until all are known or `wait` has passed.
///
/// # Errors
/// [`LiveError::Usage`] naming the topics still unknown after `wait`, or announced with
/// two different types.
async fn types_from_graph(
    context: &Context,
    topics: &[String],
    wait: Duration,
) -> Result<Vec<(String, String)>, LiveError> {
    let deadline = tokio::time::Instant::now() + wait;
    loop {
        let graph = context.discovered_topics();
        let mut found = Vec::new();
        let mut missing = Vec::new();
        for name in topics {
            let dds_name = format!("rt{name}");
            let mut types: Vec<String> = graph
                .iter()
                .filter(|t| t.name == dds_name)
                .filter_map(|t| ros_type_from_dds(&t.type_name))
                .collect();
            types.sort();
            types.dedup();
            match types.as_slice() {
                [ty] => found.push((name.clone(), ty.clone())),
                [] => missing.push(name.clone()),
                many => {
                    return Err(LiveError::Usage(format!(
                        "{name} is published with several types ({}): give --type {name}=pkg/msg/Type",
                        many.join(", ")
                    )));
                }
            }
        }
        if missing.is_empty() {
            for (name, ty) in &found {
                tracing::info!("{name}: type {ty} (from the graph)");
            }
            return Ok(found);
        }
        if tokio::time::Instant::now() >= deadline {
            return Err(LiveError::Usage(format!(
                "type of {} unknown: no publisher seen within {} s; give --type TOPIC=pkg/msg/Type",
                missing.join(", "),
                wait.as_secs_f64()
            )));
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// How to record.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RecordOptions {
    /// Output rosbag2 directory (must not exist).
    pub output: PathBuf,
    /// Topics.
    pub topics: Vec<String>,
    /// `TOPIC=TYPE` for topics not in [`KNOWN_TOPICS`] (or to override them).
    pub types: Vec<(String, String)>,
    /// Target uncompressed chunk size, bytes.
    pub chunk_size: u64,
    /// A chunk is closed and flushed at least this often, s.
    pub flush_s: f64,
    /// Stop by itself after this long, s (else at SIGINT/SIGTERM).
    pub duration_s: Option<f64>,
    /// Subscribe every topic reliable (sensor topics too): it matches only reliable
    /// writers (`play --reliable`) and gets a datagram the socket dropped sent again.
    pub reliable: bool,
}

/// What `record` wrote.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RecordSummary {
    /// The `.mcap` file.
    pub mcap_path: PathBuf,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
}

fn sensor_like(type_name: &str, topic: &str) -> bool {
    topic == "/clock"
        || matches!(
            type_name,
            "geometry_msgs/msg/TwistStamped"
                | "geometry_msgs/msg/TwistWithCovarianceStamped"
                | "geometry_msgs/msg/Vector3Stamped"
                | "nav_msgs/msg/Odometry"
                | "sensor_msgs/msg/Imu"
                | "sensor_msgs/msg/NavSatFix"
        )
}

/// Records `opts.topics` into a rosbag2 directory (MCAP, zstd, chunks of
/// `chunk_size` flushed at least every `flush_s`), log time = receive time, until
/// SIGINT/SIGTERM (or `duration_s`). Velocity topics and `/clock` are subscribed best
/// effort (they are published so), the others reliable with a deep history; with
/// `reliable`, every topic reliable.
///
/// # Errors
/// [`LiveError::Usage`] for a topic of unknown type, [`LiveError::Bag`] when the bag
/// cannot be written, [`LiveError::Session`], [`LiveError::Runtime`].
pub(crate) fn record(opts: &RecordOptions) -> Result<RecordSummary, LiveError> {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    rt.block_on(record_async(opts))
}

async fn record_async(opts: &RecordOptions) -> Result<RecordSummary, LiveError> {
    use tokio::signal::unix::{SignalKind, signal};
    let mut sigint = signal(SignalKind::interrupt())?;
    let mut sigterm = signal(SignalKind::terminate())?;
    if opts.topics.is_empty() {
        return Err(LiveError::Usage("no topic to record".into()));
    }
    // Before joining DDS: a recorder that cannot write is said so at once.
    if opts.output.exists() {
        return Err(LiveError::Bag(BagError::Exists {
            path: opts.output.clone(),
        }));
    }
    let mut session = open_session("ins_health_record")?;
    let mut typed = Vec::new();
    let mut unknown = Vec::new();
    for t in &opts.topics {
        let name = crate::io::topics::resolve_in_root(t);
        let ty = opts
            .types
            .iter()
            .find(|(n, _)| crate::io::topics::resolve_in_root(n) == name)
            .map(|(_, ty)| msgs::normalize_type_name(ty))
            .or_else(|| {
                KNOWN_TOPICS
                    .iter()
                    .find(|(n, _)| *n == name)
                    .map(|(_, ty)| (*ty).to_string())
            });
        match ty {
            Some(ty) => typed.push((name, ty)),
            None => unknown.push(name),
        }
    }
    if !unknown.is_empty() {
        typed.extend(types_from_graph(&session.context, &unknown, DISCOVERY_WAIT).await?);
    }
    let mut w = BagWriter::create(
        &opts.output,
        Options {
            compression: Compression::Zstd,
            layout: Layout::Rosbag2Dir,
            chunk_size: Some(opts.chunk_size.max(1024)),
            ..Options::default()
        },
    )?;
    let mut subs = Vec::new();
    let mut ids = Vec::new();
    for (name, ty) in &typed {
        let sensor = sensor_like(ty, name) && !opts.reliable;
        let qos = if sensor {
            QosProfile::subscription_default()
                .reliability(Reliability::BestEffort)
                // Deep enough for the loop's longest pause (a chunk compressed and
                // written at a flush on a slow disk): 5000 samples are 5 s of a 1 kHz
                // topic, ~1 MB of TwistStamped.
                .history(History::KeepLast { depth: 5000 })
        } else {
            QosProfile::subscription_default()
                .reliability(RELIABLE)
                .history(History::KeepLast { depth: 1000 })
        };
        let sub = session.raw_reader(&ros_name(name)?, ty, &qos)?;
        let schema = msgs::schema_text(ty).unwrap_or_default();
        let recorded_qos = if sensor {
            crate::io::bag::Qos::sensor_data()
        } else {
            Qos::default()
        };
        ids.push(w.add_topic(name, ty, &schema, &[recorded_qos])?);
        subs.push(sub);
    }
    let mut streams: SelectAll<LocalBoxStream<'_, (usize, Option<RawCdr>)>> = SelectAll::new();
    for (i, s) in subs.iter().enumerate() {
        streams.push(
            s.async_stream_seed(RawSeed)
                .map(move |r| (i, r.ok().map(|(m, _)| m)))
                .boxed_local(),
        );
    }
    let mut flush = tokio::time::interval(Duration::from_secs_f64(opts.flush_s.max(0.05)));
    let stop = async {
        match opts.duration_s {
            Some(d) => tokio::time::sleep(Duration::from_secs_f64(d.max(0.0))).await,
            None => futures::future::pending::<()>().await,
        }
    };
    tokio::pin!(stop);
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    tracing::info!(
        "recording {} topic(s) to {}",
        typed.len(),
        opts.output.display()
    );
    loop {
        tokio::select! {
            Some((i, m)) = streams.next() => {
                let (Some(m), Some(id), Some((name, _))) = (m, ids.get(i), typed.get(i)) else {
                    continue;
                };
                let t = now_ns();
                w.write(*id, t, t, &m.into_cdr())?;
                *counts.entry(name.clone()).or_default() += 1;
            }
            _ = flush.tick() => w.flush()?,
            _ = sigint.recv() => break,
            _ = sigterm.recv() => break,
            () = &mut stop => break,
        }
    }
    drop(streams);
    let summary = w.finish()?;
    drop(subs);
    drop(session);
    Ok(RecordSummary {
        mcap_path: summary.mcap_path,
        messages: counts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_type_names_back_to_ros() {
        assert_eq!(
            ros_type_from_dds("geometry_msgs::msg::dds_::TwistStamped_").as_deref(),
            Some("geometry_msgs/msg/TwistStamped")
        );
        for bad in [
            "",
            "geometry_msgs::msg::TwistStamped",
            "::msg::dds_::X_",
            "a::msg::dds_::_",
            "a::msg::dds_::b::c_",
        ] {
            assert_eq!(ros_type_from_dds(bad), None, "{bad}");
        }
    }
}
