//! The live ROS 2 node `ins_health` on ros2-client / RustDDS: transport, ROS arguments,
//! clock and signals. The estimator glue is a [`NodePipeline`] that the caller passes
//! in; [`StandIn`] is a temporary one until `Pipeline` lands.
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

use crate::estimator::{Estimator, Event, Input, VelocitySample};
use crate::health::Level;
use crate::msgs::{
    self, DiagnosticArray, DiagnosticStatus, Header, InsHealth, KeyValue, Odometry, RosMsg, Time,
    TwistStamped, TwistWithCovarianceStamped, Vector3Stamped,
};
use crate::params::{Frame, ParamError, Params, VelocityMsgType};
use crate::ros::args::{RosArgs, RosArgsError};
use crate::ros::discovery::{DiscoveryConfig, DiscoveryError};
use crate::ros::{Clock, message_type_name};

/// Default node name.
pub const NODE_NAME: &str = "ins_health";
/// State topic (relative: under the node's namespace).
pub const STATE_TOPIC: &str = "ins_health/state";
/// Diagnostics topic.
pub const DIAGNOSTICS_TOPIC: &str = "/diagnostics";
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
    State(InsHealth),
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
pub enum NodeError {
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
    /// The async runtime or the signal handlers could not be set up.
    #[error("runtime: {0}")]
    Runtime(#[from] std::io::Error),
}

fn dds<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e}"))
}

/// Everything the node needs to start.
#[derive(Debug, Clone)]
pub struct NodeSetup {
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
    pub fn from_ros_args(ros_args: RosArgs) -> Result<NodeSetup, NodeError> {
        let params = load_params(&ros_args)?;
        let discovery = DiscoveryConfig::from_env()?;
        Ok(NodeSetup {
            params,
            ros_args,
            discovery,
        })
    }
}

/// Parameters from the ROS arguments: defaults, each `--params-file`, each `-p`.
///
/// # Errors
/// [`NodeError::Params`] naming the file or `-p` at fault.
pub fn load_params(ros_args: &RosArgs) -> Result<Params, NodeError> {
    let fqn = ros_args.node_fqn(NODE_NAME);
    let mut params = Params::default();
    for f in &ros_args.params_files {
        params.apply_yaml_file(f, &fqn)?;
    }
    for (k, v) in &ros_args.params {
        params.apply_override(k, v, "-p")?;
    }
    params.validate()?;
    Ok(params)
}

/// Sets up `tracing` with RustDDS's `log` records bridged in. The filter is `RUST_LOG`
/// when set, else the `--log-level` settings, else `info`; unless the filter names them,
/// RustDDS is held at `error` (it warns about every same-host reader proxy it cannot
/// route to yet) and ros2-client at `warn`.
pub fn init_logging(ros_args: &RosArgs) {
    use tracing_subscriber::EnvFilter;
    let base = std::env::var("RUST_LOG")
        .ok()
        .filter(|s| !s.trim().is_empty())
        .or_else(|| ros_args.log_filter())
        .unwrap_or_else(|| "info".into());
    let mut directives = Vec::new();
    for (target, level) in [
        ("rustdds", "error"),
        ("ros2_client", "warn"),
        ("ros2_client::distributions", "error"),
    ] {
        if !base.contains(target) {
            directives.push(format!("{target}={level}"));
        }
    }
    directives.push(base);
    let filter = EnvFilter::try_new(directives.join(","))
        .unwrap_or_else(|_| EnvFilter::new("info,rustdds=warn,ros2_client=warn"));
    // A second call (tests) keeps the first subscriber.
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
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
                Output::State(m) => self.state.async_publish(m).await.map_err(|e| e.to_string()),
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

/// Runs the node until SIGINT or SIGTERM. `make_pipeline` gets the final parameters.
///
/// # Errors
/// [`NodeError`] if the participant, the node, a topic or the signal handlers cannot be
/// created. Once running, problems are logged and the node goes on.
pub fn run<P, F>(setup: NodeSetup, make_pipeline: F) -> Result<(), NodeError>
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
    let options = NodeOptions::new().enable_rosout(true).declare_parameter(
        "use_sim_time",
        ParameterValue::Boolean(params.io.use_sim_time),
    );
    let mut node = context
        .new_node(node_name, options)
        .map_err(|e| NodeError::Dds(format!("node: {e:?}")))?;

    let resolve = |name: &str| -> Result<Name, NodeError> {
        ros_name(&ros_args.resolve_topic(NODE_NAME, name)?)
    };
    let ins_name = resolve(&params.io.ins_topic)?;
    let aid_name = resolve(&params.io.aid_topic)?;
    let state_name = resolve(STATE_TOPIC)?;
    let diag_name = resolve(DIAGNOSTICS_TOPIC)?;

    let inputs: Vec<(String, Box<dyn CdrSource>)> = vec![
        (
            params.io.ins_topic.clone(),
            subscribe_velocity(&mut node, &ins_name, params.io.ins_type)?,
        ),
        (
            params.io.aid_topic.clone(),
            subscribe_velocity(&mut node, &aid_name, params.io.aid_type)?,
        ),
    ];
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

    let spinner = node.spinner().map_err(dds("spinner"))?;
    let spin = tokio::task::spawn_local(async move {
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

    let signal_name = loop {
        tokio::select! {
            Some((i, bytes)) = streams.next() => {
                if i == usize::MAX {
                    match msgs::decode_cdr::<Clock>(&bytes) {
                        Ok(c) => clock.sim_now_ns = c.clock.as_nanos(),
                        Err(e) => tracing::debug!("bad /clock message: {e}"),
                    }
                    continue;
                }
                let now = clock.now_ns();
                if let Some((topic, _)) = inputs.get(i) {
                    let out = pipeline.on_message(topic, now, &bytes);
                    outputs.publish(out).await;
                }
            }
            _ = tick.tick() => {
                let out = pipeline.on_time(clock.now_ns());
                outputs.publish(out).await;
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
    let out = pipeline.on_shutdown(clock.now_ns());
    outputs.publish(out).await;
    tokio::time::sleep(FLUSH).await;
    drop(streams);
    spin.abort();
    // Let the aborted spinner drop its readers while the participant is still alive.
    let _ = spin.await;
    drop(outputs);
    drop(inputs);
    drop(clock_sub);
    drop(node);
    drop(context);
    tracing::info!("node stopped");
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Stand-in pipeline. TO BE REPLACED by `pipeline::Pipeline` (issue 4 integration): it
// decodes the four input types, feeds the estimator and publishes a minimal InsHealth
// and a one-status DiagnosticArray; it is only here so that the node runs end to end.

/// Minimal [`NodePipeline`] over [`Estimator`]; to be replaced by `Pipeline`.
pub struct StandIn {
    estimator: Estimator,
    params: Params,
    level: Level,
    message: String,
    last_diag_ns: Option<i64>,
    latest_stamp_ns: i64,
}

impl StandIn {
    /// A stand-in for these parameters.
    #[must_use]
    pub fn new(params: &Params) -> Self {
        StandIn {
            estimator: Estimator::new(&params.estimator),
            params: params.clone(),
            level: Level::Stale,
            message: "waiting for data".into(),
            last_diag_ns: None,
            latest_stamp_ns: 0,
        }
    }

    fn sample(ty: VelocityMsgType, frame: Frame, cdr: &[u8]) -> Option<VelocitySample> {
        let (header, v, cov): (Header, msgs::Vector3, Option<[f64; 2]>) = match ty {
            VelocityMsgType::TwistStamped => {
                let m: TwistStamped = msgs::decode_cdr(cdr).ok()?;
                (m.header, m.twist.linear, None)
            }
            VelocityMsgType::TwistWithCovarianceStamped => {
                let m: TwistWithCovarianceStamped = msgs::decode_cdr(cdr).ok()?;
                let c = m.twist.covariance;
                (m.header, m.twist.twist.linear, Some([c[0], c[7]]))
            }
            VelocityMsgType::Vector3Stamped => {
                let m: Vector3Stamped = msgs::decode_cdr(cdr).ok()?;
                (m.header, m.vector, None)
            }
            VelocityMsgType::Odometry => {
                let m: Odometry = msgs::decode_cdr(cdr).ok()?;
                let c = m.twist.covariance;
                (m.header, m.twist.twist.linear, Some([c[0], c[7]]))
            }
        };
        Some(VelocitySample {
            stamp_ns: header.stamp.as_nanos(),
            velocity: [v.x, v.y, v.z],
            frame,
            variance: cov,
        })
    }

    fn diagnostics(&mut self, now_ns: i64) -> Output {
        self.last_diag_ns = Some(now_ns);
        Output::Diagnostics(DiagnosticArray {
            header: Header {
                stamp: Time::from_nanos(now_ns),
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level: self.level.as_u8(),
                name: "ins_health: INS health".into(),
                message: self.message.clone(),
                hardware_id: self.params.io.hardware_id.clone(),
                values: vec![KeyValue {
                    key: "stand_in".into(),
                    value: "true".into(),
                }],
            }],
        })
    }

    fn handle(&mut self, events: Vec<Event>, now_ns: i64) -> Vec<Output> {
        let mut out = Vec::new();
        let mut changed = false;
        for e in events {
            match e {
                Event::Update(u) => {
                    self.latest_stamp_ns = u.stamp_ns;
                    if u.level != self.level {
                        changed = true;
                        self.level = u.level;
                    }
                    self.message = format!("{} (stand-in)", u.level);
                    out.push(Output::State(InsHealth {
                        header: Header {
                            stamp: Time::from_nanos(u.stamp_ns),
                            frame_id: "enu".into(),
                        },
                        level: u.level.as_u8(),
                        message: self.message.clone(),
                        ..InsHealth::default()
                    }));
                }
                Event::LevelChanged { reason, .. } => {
                    self.message = reason;
                    changed = true;
                }
                Event::Rejected { .. } | Event::Reset { .. } => {}
            }
        }
        let level = self.estimator.level();
        if level != self.level {
            self.level = level;
            changed = true;
        }
        if changed {
            out.push(self.diagnostics(now_ns));
        }
        out
    }
}

impl NodePipeline for StandIn {
    fn on_message(&mut self, topic: &str, time_ns: i64, cdr: &[u8]) -> Vec<Output> {
        let io = &self.params.io;
        let (is_ins, ty, frame) = if topic == io.ins_topic {
            (true, io.ins_type, io.ins_frame)
        } else if topic == io.aid_topic {
            (false, io.aid_type, io.aid_frame)
        } else {
            return Vec::new();
        };
        let source = if is_ins {
            crate::estimator::Source::Ins
        } else {
            crate::estimator::Source::Aid
        };
        let Some(sample) = Self::sample(ty, frame, cdr) else {
            self.estimator.count_decode_error(source);
            return Vec::new();
        };
        let events = self.estimator.push(if is_ins {
            Input::Ins(sample)
        } else {
            Input::Aid(sample)
        });
        self.handle(events, time_ns)
    }

    fn on_time(&mut self, now_ns: i64) -> Vec<Output> {
        let mut out = Vec::new();
        if self.latest_stamp_ns > 0 {
            let events = self.estimator.tick(now_ns);
            out = self.handle(events, now_ns);
        }
        let period = crate::units::s_to_ns(self.params.io.diagnostics_period);
        let due = self
            .last_diag_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= period || now_ns < t);
        if due && !out.iter().any(|o| matches!(o, Output::Diagnostics(_))) {
            out.push(self.diagnostics(now_ns));
        }
        out
    }

    fn on_shutdown(&mut self, now_ns: i64) -> Vec<Output> {
        self.message = format!("{} (node shutting down)", self.message);
        vec![self.diagnostics(now_ns)]
    }
}
