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
//!
//! This file holds the outputs, the pipeline trait, the errors and the event loop
//! (`run`); beside it:
//! - `setup`: parameters from the ROS arguments, discovery, logging;
//! - `transport`: parameter declarations, QoS, subscriptions, publishers, `/rosout`, the
//!   Foxglove view;
//! - `pipeline`: [`LivePipeline`] (node time onto the stamps);
//! - `ledger`: the unit ledger of a node with `ledger_path`.

use std::time::Duration;

use futures::stream::{LocalBoxStream, SelectAll, StreamExt};
use ros2_client::{Name, NodeOptions, QosProfile};

use crate::io::msgs::{self, DiagnosticArray, Imu, InsHealth, NavSatFix, RosMsg};
use crate::io::topics;
use crate::params::{ParamError, Params};
use crate::ros::Clock;
use crate::ros::args::RosArgsError;
use crate::ros::discovery::DiscoveryError;
use crate::ros::session::{Session, SessionError, input_qos, ros_name, state_qos};

mod ledger;
mod pipeline;
mod setup;
mod transport;

pub use pipeline::LivePipeline;
pub(crate) use setup::{NodeSetup, init_logging};
use transport::{CdrSource, Outputs, Rosout, declare_parameters, start_view, subscribe};

/// Default node name.
pub(crate) const NODE_NAME: &str = "ins_health";
/// Period of [`NodePipeline::on_time`] calls (wall clock).
pub const TICK: Duration = Duration::from_millis(100);
/// After a signal, the process exits at the latest this long after it.
pub const SHUTDOWN_DEADLINE: Duration = Duration::from_millis(900);
/// Time given to RustDDS to send the final outputs before the node is dropped.
const FLUSH: Duration = Duration::from_millis(150);

/// What the pipeline gives the node: the one output type of every sink (the DDS
/// publishers, the Foxglove view, the Prometheus endpoint); the node publishes the states and the diagnostics,
/// and logs the events and the decode errors.
pub use crate::io::pipeline::Output;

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

/// What wakes the node's event loop.
#[derive(Debug)]
enum Wake {
    /// A message (CDR) on input `index` of the subscribed inputs.
    Input(usize, Vec<u8>),
    /// A `/clock` message (with `use_sim_time`).
    Clock(Vec<u8>),
    /// The timer ([`TICK`]): STALE detection, periodic diagnostics, `/rosout`.
    Tick,
    /// SIGINT or SIGTERM (its name): shut down.
    Stop(&'static str),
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
    /// Creating a DDS entity or a name failed.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The spinner could not start.
    #[error("DDS: {0}")]
    Dds(String),
    /// The Foxglove live view could not start.
    #[error("{0}")]
    Foxglove(String),
    /// The Prometheus endpoint could not start.
    #[error("{0}")]
    Metrics(String),
    /// The async runtime or the signal handlers could not be set up.
    #[error("runtime: {0}")]
    Runtime(#[from] std::io::Error),
}

fn dds<E: std::fmt::Display>(what: &str) -> impl FnOnce(E) -> NodeError + '_ {
    move |e| NodeError::Dds(format!("{what}: {e}"))
}

/// With `use_sim_time`, `/clock` silent for this long (wall time) is logged as a WARN:
/// the node's time stands still, so no aid goes STALE and no periodic diagnostics
/// come until it moves again.
pub const CLOCK_SILENT: Duration = Duration::from_secs(3);

/// The node's notion of time: the system clock, or the latest `/clock` value.
#[derive(Debug, Clone, Copy)]
struct NodeClock {
    sim: bool,
    sim_now_ns: i64,
    /// Wall time of the last `/clock` message (or of the start, before the first).
    heard: std::time::Instant,
    /// A WARN about a silent `/clock` was logged and not yet answered.
    silent: bool,
}

impl NodeClock {
    fn new(sim: bool) -> NodeClock {
        NodeClock {
            sim,
            sim_now_ns: 0,
            heard: std::time::Instant::now(),
            silent: false,
        }
    }

    /// A `/clock` message: the node's time.
    fn set(&mut self, ns: i64) {
        if self.silent {
            tracing::info!("/clock resumed at {:.3} s", ns as f64 * 1e-9);
            self.silent = false;
        }
        self.sim_now_ns = ns;
        self.heard = std::time::Instant::now();
    }

    /// At each tick: says once when `/clock` has been silent for [`CLOCK_SILENT`].
    fn watch(&mut self) {
        if self.sim && !self.silent && self.heard.elapsed() >= CLOCK_SILENT {
            self.silent = true;
            tracing::warn!(
                "use_sim_time: no /clock for {} s (the node's time stands at {:.3} s): no \
                 periodic diagnostics and no STALE until it moves",
                CLOCK_SILENT.as_secs(),
                self.sim_now_ns as f64 * 1e-9
            );
        }
    }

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
    let options = declare_parameters(NodeOptions::new().enable_rosout(true), &params);
    let mut session = Session::open(
        &discovery,
        (ros_args.namespace(), ros_args.node_name(NODE_NAME)),
        options,
    )?;

    let resolve = |name: &str| -> Result<Name, NodeError> {
        Ok(ros_name(&ros_args.resolve_topic(NODE_NAME, name)?)?)
    };
    let ins_name = resolve(&params.io.ins_topic)?;
    let aid_name = resolve(&params.io.aid_topic)?;
    let state_name = resolve(topics::STATE)?;
    let diag_name = resolve(topics::DIAGNOSTICS)?;

    let input_qos = input_qos(params.io.input_reliability);
    let mut inputs: Vec<(String, Box<dyn CdrSource>)> = vec![
        (
            params.io.ins_topic.clone(),
            subscribe(
                &mut session,
                &ins_name,
                params.io.ins_type.ros_name(),
                &input_qos,
            )?,
        ),
        (
            params.io.aid_topic.clone(),
            subscribe(
                &mut session,
                &aid_name,
                params.io.aid_type.ros_name(),
                &input_qos,
            )?,
        ),
    ];
    // The coupled model's optional inputs, when configured.
    if !params.io.imu_topic.is_empty() {
        let name = resolve(&params.io.imu_topic)?;
        inputs.push((
            params.io.imu_topic.clone(),
            subscribe(&mut session, &name, Imu::TYPE_NAME, &input_qos)?,
        ));
    }
    if !params.io.position_topic.is_empty() {
        let name = resolve(&params.io.position_topic)?;
        inputs.push((
            params.io.position_topic.clone(),
            subscribe(&mut session, &name, NavSatFix::TYPE_NAME, &input_qos)?,
        ));
    }
    let clock_sub: Option<Box<dyn CdrSource>> = if params.io.use_sim_time {
        Some(subscribe(
            &mut session,
            &ros_name("/clock")?,
            Clock::TYPE_NAME,
            &QosProfile::subscription_default(),
        )?)
    } else {
        None
    };

    let qos = state_qos();
    let outputs = Outputs {
        state: session.writer(&state_name, InsHealth::TYPE_NAME, &qos)?,
        diagnostics: session.writer(&diag_name, DiagnosticArray::TYPE_NAME, &qos)?,
    };

    // Dashboards: the Foxglove live view, when foxglove_port is set.
    let view = start_view(
        &params,
        &[
            (ins_name.to_string(), params.io.ins_type.ros_name()),
            (aid_name.to_string(), params.io.aid_type.ros_name()),
        ],
        &state_name.to_string(),
        &diag_name.to_string(),
    )?;

    // Fleet dashboards: the Prometheus endpoint, when metrics_port is set.
    let metrics = crate::ros::metrics::Metrics::start(&params)
        .map_err(|e| NodeError::Metrics(e.to_string()))?;
    if let Some(m) = &metrics {
        tracing::info!(
            "Prometheus metrics on http://{}:{}/metrics",
            params.io.metrics_address,
            m.port()
        );
    }

    let spinner = session.node.spinner().map_err(dds("spinner"))?;
    let mut spin = tokio::task::spawn_local(async move {
        if let Err(e) = spinner.spin().await {
            tracing::warn!("ros2-client spinner stopped: {e}");
        }
    });

    let mut pipeline = make_pipeline(&params);
    let mut clock = NodeClock::new(params.io.use_sim_time);
    let mut streams: SelectAll<LocalBoxStream<'_, Wake>> = SelectAll::new();
    for (i, (_, s)) in inputs.iter().enumerate() {
        streams.push(s.cdr_stream().map(move |b| Wake::Input(i, b)).boxed_local());
    }
    if let Some(c) = &clock_sub {
        streams.push(c.cdr_stream().map(Wake::Clock).boxed_local());
    }
    let rosout = Rosout {
        writer: ros2_client::RosoutRaw::rosout_writer(&session.node.logging_handle()),
        name: ros_args.node_name(NODE_NAME).to_owned(),
    };
    let mut tick = tokio::time::interval(TICK);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    tracing::info!(
        "node {} up: {} [{}] and {} [{}] -> {}, {}",
        session.node.fully_qualified_name(),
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
        let wake = tokio::select! {
            Some(w) = streams.next() => w,
            _ = tick.tick() => Wake::Tick,
            _ = sigint.recv() => Wake::Stop("SIGINT"),
            _ = sigterm.recv() => Wake::Stop("SIGTERM"),
        };
        let received = std::time::Instant::now();
        let (from_input, tick) = (matches!(wake, Wake::Input(..)), matches!(wake, Wake::Tick));
        let mut out = match wake {
            Wake::Stop(name) => break name,
            Wake::Clock(bytes) => {
                match msgs::decode_cdr::<Clock>(&bytes) {
                    Ok(c) => clock.set(c.clock.as_nanos()),
                    Err(e) => tracing::debug!("bad /clock message: {e}"),
                }
                continue;
            }
            Wake::Input(i, bytes) => {
                let Some((topic, _)) = inputs.get(i) else {
                    continue;
                };
                if let Some(v) = &view {
                    v.input(i, &bytes);
                }
                pipeline.on_message(topic, clock.now_ns(), &bytes)
            }
            Wake::Tick => {
                clock.watch();
                pipeline.on_time(clock.now_ns())
            }
        };
        if let Some(v) = &view {
            v.annotate(&mut out);
            v.outputs(&out);
        }
        if let Some(m) = &metrics {
            m.observe(&out);
        }
        let state = from_input && out.iter().any(|o| matches!(o, Output::State(_)));
        outputs.publish(out).await;
        if state {
            let elapsed = received.elapsed();
            if let Some(h) = processing.as_mut() {
                let us = u64::try_from(elapsed.as_micros()).unwrap_or(u64::MAX);
                h.saturating_record(us.max(1));
            }
            if let Some(m) = &metrics {
                m.latency(elapsed.as_secs_f64());
            }
        }
        if tick {
            rosout.publish();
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
    drop(metrics);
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
    let Session { context, node } = session;
    drop(node);
    if tokio::time::timeout(FLUSH, &mut spin).await.is_err() {
        spin.abort();
        let _ = spin.await;
    }
    drop(context);
    tracing::info!("node stopped");
    Ok(())
}

#[cfg(test)]
mod tests;
