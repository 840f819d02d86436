//! The live ROS 2 node `ins_health` on ros2-client / RustDDS: transport, ROS arguments,
//! clock and signals. The estimator glue is a [`NodePipeline`] that the caller passes
//! in; [`LivePipeline`] puts the replay's [`crate::io::pipeline::Pipeline`] behind it, so the
//! node and `replay` turn the same messages into the same states.
//!
//! Topics (names resolved against the namespace and the `-r` rules):
//! - subscribes `ins_topic` and `aid_topic` (default `ins/velocity`, `aid/velocity`)
//!   with the types of `ins_type`/`aid_type`, QoS sensor data (best effort, keep last 5);
//! - subscribes `/clock` (`rosgraph_msgs/msg/Clock`, best effort) when `use_sim_time`;
//! - publishes `ins_health/state` (`ins_health_msgs/msg/InsHealth`, reliable, keep last
//!   10) and `/diagnostics` (`diagnostic_msgs/msg/DiagnosticArray`, reliable, keep last
//!   10) with what the pipeline returns.
//!
//! The pipeline gets every input message as CDR bytes (with the encapsulation header)
//! and the node's time (ROS time: `/clock` with `use_sim_time`, else the system clock),
//! and a call to [`NodePipeline::on_time`] every [`TICK`]. A message that does not
//! decode reaches it as an empty slice, so it can count a decode error.
//!
//! SIGINT/SIGTERM: [`NodePipeline::on_shutdown`]'s outputs (final diagnostics) are
//! published, the node leaves the graph, and the process exits 0 within 1 s (a watchdog
//! ends it at [`SHUTDOWN_DEADLINE`] if RustDDS is slow to stop).

use std::time::Duration;

use futures::stream::{LocalBoxStream, SelectAll, StreamExt};
use ros2_client::{
    Context, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher, QosProfile,
    Subscription,
    qos::{History, Reliability, WhenFull},
};

use crate::estimation::estimator::{AXES, Event};
use crate::io::msgs::{
    self, DiagnosticArray, Imu, InsHealth, NavSatFix, Odometry, RosMsg, TwistStamped,
    TwistWithCovarianceStamped, Vector3Stamped,
};
use crate::io::pipeline::{self, Pipeline};
use crate::io::topics;
use crate::params::{ParamError, Params, RosValue, VelocityMsgType};
use crate::ros::args::{ParamSource, RosArgs, RosArgsError};
use crate::ros::discovery::{DiscoveryConfig, DiscoveryError};
use crate::ros::{Clock, message_type_name};

/// Default node name.
pub(crate) const NODE_NAME: &str = "ins_health";
/// Period of [`NodePipeline::on_time`] calls (wall clock).
pub const TICK: Duration = Duration::from_millis(100);
/// After a signal, the process exits at the latest this long after it.
pub const SHUTDOWN_DEADLINE: Duration = Duration::from_millis(900);
/// Time given to RustDDS to send the final outputs before the node is dropped.
const FLUSH: Duration = Duration::from_millis(150);

/// Something the pipeline wants published.
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// On `ins_health/state`.
    State(Box<InsHealth>),
    /// On `/diagnostics`.
    Diagnostics(DiagnosticArray),
}

/// The estimator glue the node drives; sans-I/O.
pub trait NodePipeline {
    /// One message on an input topic. `topic` is the name as configured in the
    /// parameters (`params.io.ins_topic` or `params.io.aid_topic`, before namespace
    /// and remapping); `time_ns` the node's ROS time at receipt; `cdr` the serialized
    /// message with its 4-byte encapsulation header, empty if it did not decode.
    fn on_message(&mut self, topic: &str, time_ns: i64, cdr: &[u8]) -> Vec<Output>;
    /// Called every [`TICK`] with the node's ROS time.
    fn on_time(&mut self, now_ns: i64) -> Vec<Output>;
    /// Called once at SIGINT/SIGTERM; returns the final outputs (e.g. diagnostics).
    fn on_shutdown(&mut self, now_ns: i64) -> Vec<Output> {
        let _ = now_ns;
        Vec::new()
    }
}

/// Errors of the node.
#[derive(Debug, thiserror::Error)]
pub(crate) enum NodeError {
    /// Bad ROS arguments.
    #[error(transparent)]
    RosArgs(#[from] RosArgsError),
    /// Bad parameters.
    #[error(transparent)]
    Params(#[from] ParamError),
    /// Bad discovery environment.
    #[error(transparent)]
    Discovery(#[from] DiscoveryError),
    /// A name ros2-client does not accept.
    #[error("invalid ROS name '{name}': {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// Creating a DDS entity failed.
    #[error("DDS: {0}")]
    Dds(String),
    /// The Foxglove live view could not start.
    #[error("{0}")]
    Foxglove(String),
    /// The async runtime or the signal handlers could not be set up.
    #[error("runtime: {0}")]
    Runtime(#[from] std::io::Error),
}

fn dds<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e}"))
}

/// Everything the node needs to start.
#[derive(Debug, Clone)]
pub(crate) struct NodeSetup {
    /// Parameters (files, then `-p`, validated).
    pub params: Params,
    /// ROS arguments (names, remaps).
    pub ros_args: RosArgs,
    /// Discovery settings.
    pub discovery: DiscoveryConfig,
}

impl NodeSetup {
    /// Builds the setup from ROS arguments and the process environment: loads every
    /// `--params-file` in order for the node's fully qualified name, then applies each
    /// `-p`, then validates.
    ///
    /// # Errors
    /// [`NodeError::Params`] or [`NodeError::Discovery`].
    pub(crate) fn from_ros_args(ros_args: RosArgs) -> Result<NodeSetup, NodeError> {
        let params = load_params(&ros_args)?;
        let discovery = DiscoveryConfig::from_env()?;
        Ok(NodeSetup {
            params,
            ros_args,
            discovery,
        })
    }
}

/// Parameters from the ROS arguments: defaults, then each `--params-file` and `-p` that
/// applies to the node, in command-line order.
///
/// # Errors
/// [`NodeError::Params`] naming the file or `-p` at fault.
pub(crate) fn load_params(ros_args: &RosArgs) -> Result<Params, NodeError> {
    let fqn = ros_args.node_fqn(NODE_NAME);
    let mut params = Params::default();
    for source in ros_args.param_sources(&fqn) {
        match source {
            ParamSource::File(f) => params.apply_yaml_file(f, &fqn)?,
            ParamSource::Override { name, value, .. } => {
                params.apply_override(name, value, "-p")?;
            }
        }
    }
    params.validate()?;
    Ok(params)
}

/// Sets up `tracing` with RustDDS's `log` records bridged in. The filter is `RUST_LOG`
/// when set, else the `--log-level` settings, else `info`; unless the filter names them,
/// RustDDS is held at `error` (it warns about every same-host reader proxy it cannot
/// route to yet; its spurious `leave_multicast_group` error at shutdown is dropped) and
/// ros2-client at `warn`.
pub(crate) fn init_logging(ros_args: &RosArgs) {
    use tracing_subscriber::EnvFilter;
    let base = std::env::var("RUST_LOG")
        .ok()
        .filter(|s| !s.trim().is_empty())
        .or_else(|| ros_args.log_filter())
        .unwrap_or_else(|| "info".into());
    let mut directives = Vec::new();
    // RustDDS 0.15 leaves the multicast group when a UDP listener drops even if it never
    // joined one (loopback only: no multicast), and logs the failure at error level at
    // every clean shutdown; that `error!` is the only one in its module, whose warnings
    // are held back anyway, so the module is silenced unless the filter names RustDDS.
    for (target, level, unless) in [
        ("rustdds", "error", "rustdds"),
        ("rustdds::network::udp_listener", "off", "rustdds"),
        ("ros2_client", "warn", "ros2_client"),
        (
            "ros2_client::distributions",
            "error",
            "ros2_client::distributions",
        ),
    ] {
        if !base.contains(unless) {
            directives.push(format!("{target}={level}"));
        }
    }
    directives.push(base);
    let filter = EnvFilter::try_new(directives.join(","))
        .unwrap_or_else(|_| EnvFilter::new("info,rustdds=warn,ros2_client=warn"));
    // A second call (tests) keeps the first subscriber.
    // Colours only on a terminal: journald, log files and pipes get plain text.
    use tracing_subscriber::{layer::SubscriberExt, util::SubscriberInitExt};
    let fmt = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    // The same filter for stderr and /rosout (which keeps INFO and above of it).
    let _ = tracing_subscriber::registry()
        .with(filter)
        .with(fmt)
        .with(crate::ros::rosout::RosoutLayer)
        .try_init();
}

/// Declares every parameter with its value and descriptor, read-only: `ros2 param
/// list/get/describe/dump` show them all, `ros2 param set` is refused with the reason.
fn declare_parameters(mut options: NodeOptions, params: &Params) -> NodeOptions {
    use ros2_client::parameters::{NumericRange, ParameterDescriptor};
    for p in crate::params::ros_parameters(params) {
        let value = match p.value {
            RosValue::Double(x) => ParameterValue::Double(x),
            RosValue::Integer(n) => ParameterValue::Integer(n),
            RosValue::Bool(b) => ParameterValue::Boolean(b),
            RosValue::Str(s) => ParameterValue::String(s),
        };
        let range = match (p.float_range, p.integer_range) {
            (Some((from_value, to_value)), _) => NumericRange::FloatingPointRange {
                from_value,
                to_value,
                step: 0.0,
            },
            (None, Some((from_value, to_value))) => NumericRange::IntegerRange {
                from_value,
                to_value,
                step: 1,
            },
            (None, None) => NumericRange::NotSpecified,
        };
        let descriptor = ParameterDescriptor {
            name: p.key.to_owned(),
            param_type: value.to_parameter_type(),
            description: p.description,
            additional_constraints: p.constraints,
            read_only: true,
            dynamic_typing: false,
            range,
        };
        options = options.declare_parameter_with_descriptor(descriptor, value);
    }
    options
}

fn sensor_qos() -> QosProfile {
    QosProfile::subscription_default().history(History::KeepLast { depth: 5 })
}

fn state_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability(Reliability::Reliable {
            when_full: WhenFull::DEFAULT,
        })
        .history(History::KeepLast { depth: 10 })
}

fn ros_name(absolute: &str) -> Result<Name, NodeError> {
    Name::parse(absolute).map_err(|e| NodeError::Name {
        name: absolute.to_owned(),
        reason: format!("{e:?}"),
    })
}

/// A subscription of any message type, read as re-encoded CDR.
trait CdrSource {
    fn cdr_stream(&self) -> LocalBoxStream<'_, Vec<u8>>;
}

impl<M: RosMsg + 'static> CdrSource for Subscription<M> {
    fn cdr_stream(&self) -> LocalBoxStream<'_, Vec<u8>> {
        self.async_stream()
            .map(|r| match r {
                Ok((m, _info)) => msgs::encode_cdr(&m).unwrap_or_else(|e| {
                    tracing::warn!("re-encoding a received message failed: {e}");
                    Vec::new()
                }),
                Err(e) => {
                    tracing::debug!("received a message that does not decode: {e:?}");
                    Vec::new()
                }
            })
            .boxed_local()
    }
}

fn subscribe<M: RosMsg + 'static>(
    node: &mut Node,
    name: &Name,
    qos: &QosProfile,
) -> Result<Box<dyn CdrSource>, NodeError> {
    let topic = node
        .create_topic(name, message_type_name(M::TYPE_NAME), qos)
        .map_err(dds("create topic"))?;
    let sub = node
        .create_subscription::<M>(&topic, Some(qos.clone()))
        .map_err(dds("create subscription"))?;
    Ok(Box::new(sub))
}

fn subscribe_velocity(
    node: &mut Node,
    name: &Name,
    ty: VelocityMsgType,
) -> Result<Box<dyn CdrSource>, NodeError> {
    let qos = sensor_qos();
    match ty {
        VelocityMsgType::TwistStamped => subscribe::<TwistStamped>(node, name, &qos),
        VelocityMsgType::TwistWithCovarianceStamped => {
            subscribe::<TwistWithCovarianceStamped>(node, name, &qos)
        }
        VelocityMsgType::Vector3Stamped => subscribe::<Vector3Stamped>(node, name, &qos),
        VelocityMsgType::Odometry => subscribe::<Odometry>(node, name, &qos),
    }
}

/// The node's notion of time: the system clock, or the latest `/clock` value.
#[derive(Debug, Clone, Copy)]
struct NodeClock {
    sim: bool,
    sim_now_ns: i64,
}

impl NodeClock {
    fn now_ns(&self) -> i64 {
        if self.sim {
            self.sim_now_ns
        } else {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        }
    }
}

struct Outputs {
    state: Publisher<InsHealth>,
    diagnostics: Publisher<DiagnosticArray>,
}

impl Outputs {
    async fn publish(&self, outputs: Vec<Output>) {
        for o in outputs {
            let r = match o {
                Output::State(m) => self
                    .state
                    .async_publish(*m)
                    .await
                    .map_err(|e| e.to_string()),
                Output::Diagnostics(m) => self
                    .diagnostics
                    .async_publish(m)
                    .await
                    .map_err(|e| e.to_string()),
            };
            if let Err(e) = r {
                tracing::warn!("publish failed: {e}");
            }
        }
    }
}

/// The node's `/rosout` writer and logger name, publishing the queued records.
struct Rosout {
    writer: std::sync::Arc<Option<Publisher<ros2_client::log::Log>>>,
    name: String,
}

impl Rosout {
    /// Publishes what `tracing` queued since the last call (every [`TICK`]).
    fn publish(&self) {
        let Some(w) = self.writer.as_ref() else {
            return;
        };
        for r in crate::ros::rosout::take() {
            let log = ros2_client::log::Log {
                stamp: ros2_client::builtin_interfaces::Time::from_nanos(r.stamp_ns),
                level: r.level,
                name: r.logger(&self.name),
                msg: r.msg,
                file: r.file,
                function: String::new(),
                line: r.line,
            };
            // Not logged through tracing: it would queue another record.
            if let Err(e) = w.publish(log) {
                eprintln!("rosout: publish failed: {e}");
            }
        }
    }
}

/// The Foxglove live view of `params` (`None` when `foxglove_port` is 0).
fn start_view(
    params: &Params,
    inputs: &[(String, &'static str)],
    state: &str,
    diagnostics: &str,
) -> Result<Option<crate::ros::foxglove::LiveView>, NodeError> {
    let io = &params.io;
    if io.foxglove_port == 0 {
        return Ok(None);
    }
    let port = u16::try_from(io.foxglove_port).map_err(|_| {
        NodeError::Foxglove(format!(
            "foxglove_port {} is not a TCP port",
            io.foxglove_port
        ))
    })?;
    let view = crate::ros::foxglove::LiveView::start(
        &io.foxglove_address,
        port,
        inputs,
        state,
        diagnostics,
    )
    .map_err(|e| NodeError::Foxglove(e.to_string()))?;
    tracing::info!(
        "Foxglove live view on ws://{}:{}",
        io.foxglove_address,
        view.port()
    );
    Ok(Some(view))
}

/// Runs the node until SIGINT or SIGTERM. `make_pipeline` gets the final parameters.
///
/// # Errors
/// [`NodeError`] if the participant, the node, a topic or the signal handlers cannot be
/// created. Once running, problems are logged and the node goes on.
pub(crate) fn run<P, F>(setup: NodeSetup, make_pipeline: F) -> Result<(), NodeError>
where
    P: NodePipeline,
    F: FnOnce(&Params) -> P,
{
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let local = tokio::task::LocalSet::new();
    local.block_on(&rt, run_async(setup, make_pipeline))
}

async fn run_async<P, F>(setup: NodeSetup, make_pipeline: F) -> Result<(), NodeError>
where
    P: NodePipeline,
    F: FnOnce(&Params) -> P,
{
    use tokio::signal::unix::{SignalKind, signal};
    // Signal handlers first, so that an early Ctrl-C is not the default kill.
    let mut sigint = signal(SignalKind::interrupt())?;
    let mut sigterm = signal(SignalKind::terminate())?;

    let NodeSetup {
        params,
        ros_args,
        discovery,
    } = setup;
    for w in &discovery.warnings {
        tracing::warn!("{w}");
    }
    tracing::info!(
        "{}; ROS {} wire conventions",
        discovery.describe(),
        ros2_client::COMPILED_ROS_DISTRO
    );
    let participant = discovery
        .participant_builder()
        .build()
        .map_err(dds("domain participant"))?;
    let context = Context::from_domain_participant(participant).map_err(dds("context"))?;
    let node_name =
        NodeName::new(ros_args.namespace(), ros_args.node_name(NODE_NAME)).map_err(|e| {
            NodeError::Name {
                name: ros_args.node_fqn(NODE_NAME),
                reason: format!("{e:?}"),
            }
        })?;
    let options = declare_parameters(NodeOptions::new().enable_rosout(true), &params);
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| NodeError::Dds(format!("node: {e:?}")))?;

    let resolve = |name: &str| -> Result<Name, NodeError> {
        ros_name(&ros_args.resolve_topic(NODE_NAME, name)?)
    };
    let ins_name = resolve(&params.io.ins_topic)?;
    let aid_name = resolve(&params.io.aid_topic)?;
    let state_name = resolve(topics::STATE)?;
    let diag_name = resolve(topics::DIAGNOSTICS)?;

    let mut inputs: Vec<(String, Box<dyn CdrSource>)> = vec![
        (
            params.io.ins_topic.clone(),
            subscribe_velocity(&mut node, &ins_name, params.io.ins_type)?,
        ),
        (
            params.io.aid_topic.clone(),
            subscribe_velocity(&mut node, &aid_name, params.io.aid_type)?,
        ),
    ];
    // The coupled model's optional inputs, when configured.
    if !params.io.imu_topic.is_empty() {
        let name = resolve(&params.io.imu_topic)?;
        inputs.push((
            params.io.imu_topic.clone(),
            subscribe::<Imu>(&mut node, &name, &sensor_qos())?,
        ));
    }
    if !params.io.position_topic.is_empty() {
        let name = resolve(&params.io.position_topic)?;
        inputs.push((
            params.io.position_topic.clone(),
            subscribe::<NavSatFix>(&mut node, &name, &sensor_qos())?,
        ));
    }
    let clock_sub: Option<Box<dyn CdrSource>> = if params.io.use_sim_time {
        Some(subscribe::<Clock>(
            &mut node,
            &ros_name("/clock")?,
            &QosProfile::subscription_default(),
        )?)
    } else {
        None
    };

    let qos = state_qos();
    let state_topic = node
        .create_topic(&state_name, message_type_name(InsHealth::TYPE_NAME), &qos)
        .map_err(dds("create topic"))?;
    let diag_topic = node
        .create_topic(
            &diag_name,
            message_type_name(DiagnosticArray::TYPE_NAME),
            &qos,
        )
        .map_err(dds("create topic"))?;
    let outputs = Outputs {
        state: node
            .create_publisher(&state_topic, Some(qos.clone()))
            .map_err(dds("create publisher"))?,
        diagnostics: node
            .create_publisher(&diag_topic, Some(qos.clone()))
            .map_err(dds("create publisher"))?,
    };

    // Dashboards (issue 16): the Foxglove live view, when foxglove_port is set.
    let view = start_view(
        &params,
        &[
            (ins_name.to_string(), params.io.ins_type.ros_name()),
            (aid_name.to_string(), params.io.aid_type.ros_name()),
        ],
        &state_name.to_string(),
        &diag_name.to_string(),
    )?;

    let spinner = node.spinner().map_err(dds("spinner"))?;
    let mut spin = tokio::task::spawn_local(async move {
        if let Err(e) = spinner.spin().await {
            tracing::warn!("ros2-client spinner stopped: {e}");
        }
    });

    let mut pipeline = make_pipeline(&params);
    let mut clock = NodeClock {
        sim: params.io.use_sim_time,
        sim_now_ns: 0,
    };
    // Input index (into `inputs`) or usize::MAX for /clock.
    let mut streams: SelectAll<LocalBoxStream<'_, (usize, Vec<u8>)>> = SelectAll::new();
    for (i, (_, s)) in inputs.iter().enumerate() {
        streams.push(s.cdr_stream().map(move |b| (i, b)).boxed_local());
    }
    if let Some(c) = &clock_sub {
        streams.push(c.cdr_stream().map(|b| (usize::MAX, b)).boxed_local());
    }
    let rosout = Rosout {
        writer: ros2_client::RosoutRaw::rosout_writer(&node.logging_handle()),
        name: ros_args.node_name(NODE_NAME).to_owned(),
    };
    let mut tick = tokio::time::interval(TICK);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tracing::info!(
        "node {} up: {} [{}] and {} [{}] -> {}, {}",
        node.fully_qualified_name(),
        ins_name,
        params.io.ins_type.ros_name(),
        aid_name,
        params.io.aid_type.ros_name(),
        state_name,
        diag_name
    );

    // From a sample handed to this task to its state handed to DDS, us: the node's own
    // share of the end-to-end latency (the rest is the DDS transport), logged at exit.
    let mut processing = hdrhistogram::Histogram::<u64>::new(3).ok();
    let signal_name = loop {
        tokio::select! {
            Some((i, bytes)) = streams.next() => {
                let received = std::time::Instant::now();
                if i == usize::MAX {
                    match msgs::decode_cdr::<Clock>(&bytes) {
                        Ok(c) => clock.sim_now_ns = c.clock.as_nanos(),
                        Err(e) => tracing::debug!("bad /clock message: {e}"),
                    }
                    continue;
                }
                let now = clock.now_ns();
                if let Some((topic, _)) = inputs.get(i) {
                    if let Some(v) = &view {
                        v.input(i, &bytes);
                    }
                    let mut out = pipeline.on_message(topic, now, &bytes);
                    if let Some(v) = &view {
                        v.annotate(&mut out);
                        v.outputs(&out);
                    }
                    let state = out.iter().any(|o| matches!(o, Output::State(_)));
                    outputs.publish(out).await;
                    if let (true, Some(h)) = (state, processing.as_mut()) {
                        let us = u64::try_from(received.elapsed().as_micros()).unwrap_or(u64::MAX);
                        h.saturating_record(us.max(1));
                    }
                }
            }
            _ = tick.tick() => {
                let mut out = pipeline.on_time(clock.now_ns());
                if let Some(v) = &view {
                    v.annotate(&mut out);
                    v.outputs(&out);
                }
                outputs.publish(out).await;
                rosout.publish();
            }
            _ = sigint.recv() => break "SIGINT",
            _ = sigterm.recv() => break "SIGTERM",
        }
    };

    // Whatever happens below, the process is gone within the deadline.
    std::thread::spawn(|| {
        std::thread::sleep(SHUTDOWN_DEADLINE);
        std::process::exit(0);
    });
    tracing::info!("{signal_name}: shutting down");
    if let Some(h) = processing.filter(|h| !h.is_empty()) {
        tracing::info!(
            "{} states; sample received -> state published, in the node: p50 {} us, p99 {} us, max {} us",
            h.len(),
            h.value_at_quantile(0.5),
            h.value_at_quantile(0.99),
            h.max()
        );
    }
    let mut out = pipeline.on_shutdown(clock.now_ns());
    if let Some(v) = &view {
        v.annotate(&mut out);
    }
    outputs.publish(out).await;
    rosout.publish();
    drop(view);
    tokio::time::sleep(FLUSH).await;
    drop(streams);
    drop(outputs);
    drop(inputs);
    drop(clock_sub);
    // The /rosout writer too, while the participant is alive (dropped after it, RustDDS
    // logs an error: its writer removal channel is closed).
    drop(rosout);
    // Dropping the node tells its spinner to stop; let the spinner drop its readers while
    // the participant is still alive (aborting it first made the node's drop log an
    // error: the spinner's stop channel was already closed).
    drop(node);
    if tokio::time::timeout(FLUSH, &mut spin).await.is_err() {
        spin.abort();
        let _ = spin.await;
    }
    drop(context);
    tracing::info!("node stopped");
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The pipeline behind the node.

/// [`Pipeline`] as the node's [`NodePipeline`].
///
/// # Time
/// The pipeline works in the stamp time base (replay passes a bag's log time, which for
/// our bags is the stamp). So that the node gives the same states as `replay` for the
/// same messages, the time passed with a message is **the newest input stamp seen so
/// far** (including this message's; a stamp more than `time_jump_reset` older than it
/// starts the count again, as the estimator resets then), not the receive time.
///
/// The timer ([`NodePipeline::on_time`], every [`TICK`]) needs a "now" in the stamp
/// base for STALE detection when inputs stop:
/// - with `use_sim_time`, the node's time is `/clock` and is passed as it is (nothing
///   happens before the first `/clock`);
/// - otherwise the node's time is the system clock and is mapped onto the stamps:
///   `now = newest stamp + (wall now - wall time at which that stamp arrived)`. While
///   inputs flow this is the newest stamp plus less than a tick; when the aid stalls but
///   the INS goes on the newest stamp still advances, and when everything stops wall
///   time carries it on, so a channel goes STALE `aid_timeout` after its last aid
///   either way (give or take a tick). Played faster than real time, wall time between
///   messages is smaller still, so the mapping never runs ahead of the stamps by more
///   than a tick of wall time.
#[derive(Debug)]
pub struct LivePipeline {
    pipeline: Pipeline,
    sim_time: bool,
    jump_ns: i64,
    /// Newest input stamp, and the node time (wall or sim) at which it arrived.
    newest: Option<(i64, i64)>,
    /// The unit ledger (`ledger_path`), when one is configured.
    ledger: Option<NodeLedger>,
}

/// The node's unit ledger: the prior loaded at start, the flight written every
/// `ledger_period` of message time and at shutdown. A ledger that cannot be opened or
/// written is reported (WARN status `<node name>: ledger` in every `/diagnostics`)
/// and the node runs on without it: nothing else is lost.
#[derive(Debug)]
struct NodeLedger {
    file: Option<crate::ledger::Ledger>,
    hardware_id: String,
    period_ns: i64,
    next_write_ns: Option<i64>,
    /// The last problem, for `/diagnostics`.
    problem: Option<String>,
    /// Flights of the unit in the prior.
    prior_flights: usize,
}

impl NodeLedger {
    fn open(params: &Params, pipeline: &mut Pipeline) -> Option<Self> {
        let io = &params.io;
        if io.ledger_path.is_empty() {
            return None;
        }
        let mut l = NodeLedger {
            file: None,
            hardware_id: io.hardware_id.clone(),
            period_ns: crate::estimation::units::s_to_ns(io.ledger_period).max(1),
            next_write_ns: None,
            problem: None,
            prior_flights: 0,
        };
        let opened = crate::ledger::Ledger::open(std::path::Path::new(&io.ledger_path))
            .and_then(|f| f.flights(&io.hardware_id).map(|fl| (f, fl)));
        match opened {
            Ok((file, flights)) => {
                let prior = pipeline.load_prior(&flights, None, io.ledger_half_life);
                l.prior_flights = prior.iter().flatten().map(|c| c.flights).max().unwrap_or(0);
                tracing::info!(
                    "ledger {}: unit {} has {} earlier flight(s) in the prior",
                    io.ledger_path,
                    io.hardware_id,
                    l.prior_flights
                );
                l.file = Some(file);
            }
            Err(e) => {
                tracing::warn!("{e}; running without the unit's prior and ledger");
                l.problem = Some(format!("{e}; running without the unit's prior and ledger"));
            }
        }
        Some(l)
    }

    /// Writes the flight when due (`force`: now).
    fn write(&mut self, pipeline: &Pipeline, now_ns: i64, force: bool) {
        let due = force || self.next_write_ns.is_none_or(|t| now_ns >= t);
        if !due {
            return;
        }
        let Some(file) = &mut self.file else { return };
        let Some(record) = pipeline.flight_record(&self.hardware_id, None) else {
            return;
        };
        self.next_write_ns = Some(now_ns.saturating_add(self.period_ns));
        match file.write_flight(&record) {
            Ok(()) => self.problem = None,
            Err(e) => {
                tracing::warn!("{e}");
                self.problem = Some(format!("cannot write the flight: {e}"));
            }
        }
    }

    fn status(&self, node_name: &str) -> msgs::DiagnosticStatus {
        let (level, message) = match &self.problem {
            Some(p) => (msgs::DiagnosticStatus::WARN, p.clone()),
            None => (
                msgs::DiagnosticStatus::OK,
                format!("{} earlier flight(s) in the prior", self.prior_flights),
            ),
        };
        msgs::DiagnosticStatus {
            level,
            name: format!("{node_name}: ledger"),
            message,
            hardware_id: self.hardware_id.clone(),
            values: vec![msgs::KeyValue {
                key: "prior_flights".into(),
                value: self.prior_flights.to_string(),
            }],
        }
    }
}

impl LivePipeline {
    /// The pipeline for `params` of a node with the default name.
    ///
    /// # Errors
    /// [`ParamError`] when the parameters do not validate.
    #[cfg(test)]
    pub(crate) fn new(params: &Params) -> Result<Self, ParamError> {
        Self::named(params, NODE_NAME)
    }

    /// The pipeline for `params` of the node named `node_name` (after `__node`
    /// remapping): the diagnostic statuses are named after it.
    ///
    /// # Errors
    /// [`ParamError`] when the parameters do not validate.
    pub(crate) fn named(params: &Params, node_name: &str) -> Result<Self, ParamError> {
        let mut pipeline = Pipeline::new(params)?;
        pipeline.set_node_name(node_name);
        let ledger = NodeLedger::open(params, &mut pipeline);
        Ok(LivePipeline {
            pipeline,
            sim_time: params.io.use_sim_time,
            jump_ns: crate::estimation::units::s_to_ns(params.estimator.time_jump_reset).max(1),
            newest: None,
            ledger,
        })
    }

    /// The time in the stamp base that [`NodePipeline::on_time`] maps `now_ns` to, if any.
    #[must_use]
    pub(crate) fn stamp_time(&self, now_ns: i64) -> Option<i64> {
        if self.sim_time {
            return (now_ns > 0).then_some(now_ns);
        }
        let (stamp, at) = self.newest?;
        Some(stamp.saturating_add(now_ns.saturating_sub(at).max(0)))
    }

    fn convert(&self, outputs: Vec<pipeline::Output>) -> Vec<Output> {
        let mut out = Vec::new();
        for o in outputs {
            match o {
                pipeline::Output::State(h) => out.push(Output::State(h)),
                pipeline::Output::Diagnostics(mut d) => {
                    if let Some(l) = &self.ledger {
                        d.status.push(l.status(self.pipeline.node_name()));
                    }
                    out.push(Output::Diagnostics(d));
                }
                pipeline::Output::Event(Event::LevelChanged {
                    channel,
                    from,
                    to,
                    reason,
                    ..
                }) => tracing::info!(
                    "{} channel: {from} -> {to}: {reason}",
                    AXES.get(channel).copied().unwrap_or("?")
                ),
                pipeline::Output::Event(Event::Rejected {
                    source,
                    stamp_ns,
                    reason,
                }) => tracing::debug!("{source:?} input at {stamp_ns} ns rejected: {reason:?}"),
                pipeline::Output::Event(Event::Reset { stamp_ns, jump_s }) => {
                    tracing::warn!(
                        "time jumped back {jump_s:.3} s at {stamp_ns} ns: estimator reset"
                    );
                }
                pipeline::Output::Event(Event::Update(_)) => {}
                pipeline::Output::DecodeError { topic, error, .. } => {
                    tracing::debug!("{topic}: message does not decode: {error}");
                }
            }
        }
        out
    }
}

/// The header stamp of a serialized input (every velocity type starts with a
/// `std_msgs/Header`): the `Time` right after the 4-byte encapsulation header.
fn header_stamp_ns(cdr: &[u8]) -> Option<i64> {
    let sec: [u8; 4] = cdr.get(4..8)?.try_into().ok()?;
    let nsec: [u8; 4] = cdr.get(8..12)?.try_into().ok()?;
    let (sec, nsec) = match cdr.get(1)? {
        1 | 3 => (i32::from_le_bytes(sec), u32::from_le_bytes(nsec)),
        0 | 2 => (i32::from_be_bytes(sec), u32::from_be_bytes(nsec)),
        _ => return None,
    };
    Some(i64::from(sec) * 1_000_000_000 + i64::from(nsec))
}

impl NodePipeline for LivePipeline {
    fn on_message(&mut self, topic: &str, time_ns: i64, cdr: &[u8]) -> Vec<Output> {
        let stamp = header_stamp_ns(cdr);
        if let Some(s) = stamp {
            let advance = match self.newest {
                None => true,
                Some((n, _)) => s > n || s < n.saturating_sub(self.jump_ns),
            };
            if advance {
                self.newest = Some((s, time_ns));
            }
        }
        // An undecodable message still counts, at the newest stamp (or the node's time).
        let t = self.newest.map_or(time_ns, |(n, _)| n);
        let out = self.pipeline.on_message(topic, t, cdr);
        if let Some(l) = &mut self.ledger {
            l.write(&self.pipeline, t, false);
        }
        self.convert(out)
    }

    fn on_time(&mut self, now_ns: i64) -> Vec<Output> {
        match self.stamp_time(now_ns) {
            Some(t) => {
                let out = self.pipeline.on_time(t);
                self.convert(out)
            }
            None => Vec::new(),
        }
    }

    fn on_shutdown(&mut self, now_ns: i64) -> Vec<Output> {
        let t = self
            .stamp_time(now_ns)
            .or(self.newest.map(|(n, _)| n))
            .unwrap_or(now_ns);
        if let Some(l) = &mut self.ledger {
            l.write(&self.pipeline, t, true);
        }
        let mut d = self.pipeline.diagnostics(t);
        if let Some(l) = &self.ledger {
            d.status.push(l.status(self.pipeline.node_name()));
        }
        for s in &mut d.status {
            s.message.push_str(" (node shutting down)");
        }
        vec![Output::Diagnostics(d)]
    }
}

#[cfg(test)]
mod tests;
