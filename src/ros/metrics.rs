//! The node's Prometheus endpoint (`metrics_port`, `metrics_address`): `GET /metrics`
//! in the Prometheus text format 0.0.4, or OpenMetrics 1.0 when the scraper's `Accept`
//! asks for it. The metric names, types and labels are docs/metrics.md's contract.
//!
//! The node's event loop never waits for a scraper: per batch of outputs it takes a
//! mutex for the time of one `InsHealth` clone ([`Metrics::observe`]); a scrape clones
//! that snapshot and formats it on the endpoint's own thread ([`prometheus_client`]'s
//! encoders through a [`Collector`]). The metric set is fixed by the two channels and
//! the four input sources, so a scrape's work is bounded; so is what a client can hold:
//! at most [`MAX_CONNECTIONS`] at once, each for [`CONNECTION_LIFETIME`] (hyper, one
//! task per connection, so a client that never reads its socket stalls only its own).
//!
//! References: <https://prometheus.io/docs/instrumenting/exposition_formats/>,
//! <https://prometheus.io/docs/practices/naming/>, OpenMetrics 1.0
//! <https://github.com/prometheus/OpenMetrics/blob/main/specification/OpenMetrics.md>.

use std::borrow::Cow;
use std::sync::{Arc, Mutex, PoisonError};

use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric};
use prometheus_client::metrics::MetricType;
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::metrics::histogram::Histogram;
use prometheus_client::metrics::info::Info;
use prometheus_client::registry::Registry;

use crate::estimation::estimator::{AXES, Event, InputCount};
use crate::estimation::health::Level;
use crate::io::msgs::{ChannelHealth, InsHealth};
use crate::io::pipeline::Output;
use crate::params::Params;

/// Upper bounds of the latency histogram's buckets, s: 25 us to 250 ms, as the node's
/// share of the latency is a few hundred us and a stall is tens of ms.
pub(crate) const LATENCY_BUCKETS_S: [f64; 13] = [
    25e-6, 50e-6, 100e-6, 250e-6, 500e-6, 1e-3, 2.5e-3, 5e-3, 10e-3, 25e-3, 50e-3, 100e-3, 250e-3,
];

/// What a scrape shows: the latest state and what happened since the start.
#[derive(Debug, Clone, Default)]
struct Snapshot {
    /// The latest published state.
    state: Option<InsHealth>,
    /// States published.
    states: u64,
    /// Each channel's level, following the states and every level change (a STALE is
    /// decided at a tick, between states).
    levels: [Option<u8>; 2],
    /// Level changes per channel into each level (index = level).
    changes: [[u64; 4]; 2],
}

/// The snapshot the node writes and the scrapes read.
#[derive(Debug, Default)]
struct Shared {
    snapshot: Mutex<Snapshot>,
}

impl Shared {
    fn read(&self) -> Snapshot {
        self.snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

/// A running endpoint. Dropping it stops its thread.
pub(crate) struct Metrics {
    shared: Arc<Shared>,
    latency: Histogram,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
    port: u16,
}

impl std::fmt::Debug for Metrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Metrics").field("port", &self.port).finish()
    }
}

/// The endpoint could not start.
#[derive(Debug, thiserror::Error)]
#[error("metrics endpoint on {address}:{port}: {reason}")]
pub(crate) struct MetricsError {
    address: String,
    port: usize,
    reason: String,
}

impl Metrics {
    /// Starts the endpoint of `params` (`metrics_port`; 0 is off: `Ok(None)`).
    ///
    /// # Errors
    /// [`MetricsError`] when the port is not a TCP port or the address cannot be bound.
    pub(crate) fn start(params: &Params) -> Result<Option<Metrics>, MetricsError> {
        let io = &params.io;
        if io.metrics_port == 0 {
            return Ok(None);
        }
        let port = u16::try_from(io.metrics_port).map_err(|_| MetricsError {
            address: io.metrics_address.clone(),
            port: io.metrics_port,
            reason: "not a TCP port".into(),
        })?;
        Self::start_on(params, port).map(Some)
    }

    /// Starts the endpoint on `metrics_address` and `port` (0: a free port the system
    /// picks, for tests).
    fn start_on(params: &Params, port: u16) -> Result<Metrics, MetricsError> {
        let io = &params.io;
        let error = |reason: String| MetricsError {
            address: io.metrics_address.clone(),
            port: usize::from(port),
            reason,
        };
        let ip: std::net::IpAddr = io
            .metrics_address
            .parse()
            .map_err(|e| error(format!("not an IP address: {e}")))?;
        // Bound here, so that a port in use is the node's error at start.
        let listener = std::net::TcpListener::bind((ip, port)).map_err(|e| error(e.to_string()))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| error(e.to_string()))?;
        let port = listener.local_addr().map_or(port, |a| a.port());

        let shared = Arc::new(Shared::default());
        let latency = Histogram::new(LATENCY_BUCKETS_S);
        let mut registry = Registry::with_labels(
            [(
                Cow::Borrowed("hardware_id"),
                Cow::Owned(io.hardware_id.clone()),
            )]
            .into_iter(),
        );
        registry.register(
            "ins_health_build",
            "The build and the error model in use",
            Info::new(vec![
                ("version", env!("CARGO_PKG_VERSION")),
                ("error_model", params.estimator.error_model.as_str()),
            ]),
        );
        registry.register(
            "ins_health_processing_latency_seconds",
            "Sample received to its state handed to DDS, in the node",
            latency.clone(),
        );
        registry.register_collector(Box::new(StateCollector(Arc::clone(&shared))));

        let (stop, stopped) = tokio::sync::oneshot::channel();
        let registry = Arc::new(registry);
        let thread = std::thread::Builder::new()
            .name("metrics".into())
            .spawn(move || serve(listener, &registry, stopped))
            .map_err(|e| error(format!("thread: {e}")))?;
        Ok(Metrics {
            shared,
            latency,
            stop: Some(stop),
            thread: Some(thread),
            port,
        })
    }

    /// The port it listens on.
    pub(crate) fn port(&self) -> u16 {
        self.port
    }

    /// One batch of the pipeline's outputs: the latest state, the levels, the changes.
    pub(crate) fn observe(&self, outputs: &[Output]) {
        let relevant = |o: &Output| {
            matches!(
                o,
                Output::State(_) | Output::Event(Event::LevelChanged { .. })
            )
        };
        if !outputs.iter().any(relevant) {
            return;
        }
        let mut s = self
            .shared
            .snapshot
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        for o in outputs {
            match o {
                Output::State(h) => {
                    for (level, c) in s.levels.iter_mut().zip(&h.channels) {
                        *level = Some(c.level);
                    }
                    s.states += 1;
                    s.state = Some(InsHealth::clone(h));
                }
                Output::Event(Event::LevelChanged { channel, to, .. }) => {
                    if let Some(level) = s.levels.get_mut(*channel) {
                        *level = Some(to.as_u8());
                    }
                    if let Some(n) = s
                        .changes
                        .get_mut(*channel)
                        .and_then(|c| c.get_mut(usize::from(to.as_u8())))
                    {
                        *n += 1;
                    }
                }
                _ => {}
            }
        }
    }

    /// One sample's latency in the node, s.
    pub(crate) fn latency(&self, seconds: f64) {
        self.latency.observe(seconds);
    }
}

impl Drop for Metrics {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// At most this many connections at once; one more is closed at once (a scraper
/// retries at its next interval).
const MAX_CONNECTIONS: usize = 16;
/// A connection is closed after this long (gracefully: the response under way is
/// finished first), so that a client that stops reading holds a slot for a bounded time.
const CONNECTION_LIFETIME: std::time::Duration = std::time::Duration::from_secs(60);
/// Time given to the response under way at that close, and to a request's head.
const GRACE: std::time::Duration = std::time::Duration::from_secs(5);

/// Serves HTTP/1.1 on `listener` until `stopped`: one current-thread runtime on the
/// endpoint's thread, a task per connection (hyper), each bounded in time.
fn serve(
    listener: std::net::TcpListener,
    registry: &Arc<Registry>,
    stopped: tokio::sync::oneshot::Receiver<()>,
) {
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            tracing::error!("metrics endpoint: no runtime: {e}");
            return;
        }
    };
    rt.block_on(async move {
        let listener = match tokio::net::TcpListener::from_std(listener) {
            Ok(l) => l,
            Err(e) => {
                tracing::error!("metrics endpoint: {e}");
                return;
            }
        };
        let slots = Arc::new(tokio::sync::Semaphore::new(MAX_CONNECTIONS));
        let mut stopped = std::pin::pin!(stopped);
        loop {
            let stream = tokio::select! {
                _ = &mut stopped => break,
                accepted = listener.accept() => match accepted {
                    Ok((stream, _)) => stream,
                    Err(e) => {
                        tracing::debug!("metrics endpoint: accept: {e}");
                        continue;
                    }
                },
            };
            let Ok(slot) = Arc::clone(&slots).try_acquire_owned() else {
                tracing::debug!("metrics endpoint: {MAX_CONNECTIONS} connections open: one closed");
                continue;
            };
            let registry = Arc::clone(registry);
            tokio::spawn(async move {
                connection(stream, registry).await;
                drop(slot);
            });
        }
    });
}

/// One connection: requests answered until the client closes it, or
/// [`CONNECTION_LIFETIME`] (then [`GRACE`] for the response under way).
async fn connection(stream: tokio::net::TcpStream, registry: Arc<Registry>) {
    use hyper_util::rt::{TokioIo, TokioTimer};
    let service = hyper::service::service_fn(move |request| {
        let response = respond(&request, &registry);
        async move { Ok::<_, std::convert::Infallible>(response) }
    });
    let mut conn = std::pin::pin!(
        hyper::server::conn::http1::Builder::new()
            .timer(TokioTimer::new())
            .header_read_timeout(GRACE)
            .serve_connection(TokioIo::new(stream), service)
    );
    tokio::select! {
        _ = conn.as_mut() => return,
        () = tokio::time::sleep(CONNECTION_LIFETIME) => {}
    }
    conn.as_mut().graceful_shutdown();
    let _ = tokio::time::timeout(GRACE, conn).await;
}

type Body = http_body_util::Full<hyper::body::Bytes>;

/// The answer to one request: `/metrics` in the format the `Accept` header asks for.
fn respond<B>(request: &hyper::Request<B>, registry: &Registry) -> hyper::Response<Body> {
    use hyper::{Method, StatusCode};
    if request.uri().path() != "/metrics" {
        return text_response(
            StatusCode::NOT_FOUND,
            "text/plain; charset=utf-8",
            "not found: try /metrics\n".into(),
        );
    }
    if request.method() != Method::GET && request.method() != Method::HEAD {
        return text_response(
            StatusCode::METHOD_NOT_ALLOWED,
            "text/plain; charset=utf-8",
            "only GET\n".into(),
        );
    }
    let openmetrics = request
        .headers()
        .get_all(hyper::header::ACCEPT)
        .iter()
        .any(|v| {
            v.to_str()
                .is_ok_and(|v| v.contains("application/openmetrics-text"))
        });
    let mut body = String::with_capacity(16 * 1024);
    let (encoded, content_type) = if openmetrics {
        (
            prometheus_client::encoding::text::encode(&mut body, registry),
            "application/openmetrics-text; version=1.0.0; charset=utf-8",
        )
    } else {
        (
            prometheus_client::encoding::prometheus_text::encode(&mut body, registry),
            prometheus_client::encoding::prometheus_text::CONTENT_TYPE,
        )
    };
    match encoded {
        Ok(()) => text_response(StatusCode::OK, content_type, body),
        Err(_) => text_response(
            StatusCode::INTERNAL_SERVER_ERROR,
            "text/plain; charset=utf-8",
            "encoding failed\n".into(),
        ),
    }
}

fn text_response(
    status: hyper::StatusCode,
    content_type: &'static str,
    body: String,
) -> hyper::Response<Body> {
    let mut r = hyper::Response::new(Body::new(body.into()));
    *r.status_mut() = status;
    r.headers_mut().insert(
        hyper::header::CONTENT_TYPE,
        hyper::header::HeaderValue::from_static(content_type),
    );
    r
}

/// The snapshot's metrics, formatted at each scrape.
#[derive(Debug)]
struct StateCollector(Arc<Shared>);

/// One metric family being written: a descriptor, then its series.
struct Family<'a, 'e> {
    encoder: &'a mut DescriptorEncoder<'e>,
}

impl Family<'_, '_> {
    /// A gauge family: `series` of (labels, value); non-finite values are left out.
    fn gauge(
        &mut self,
        name: &str,
        help: &str,
        series: &[(Vec<(&str, &str)>, f64)],
    ) -> Result<(), std::fmt::Error> {
        let series: Vec<_> = series.iter().filter(|(_, v)| v.is_finite()).collect();
        if series.is_empty() {
            return Ok(());
        }
        let mut m = self
            .encoder
            .encode_descriptor(name, help, None, MetricType::Gauge)?;
        for (labels, v) in series {
            ConstGauge::new(*v).encode(m.encode_family(labels)?)?;
        }
        Ok(())
    }

    /// A counter family (`name` without `_total`, which the encoders add).
    fn counter(
        &mut self,
        name: &str,
        help: &str,
        series: &[(Vec<(&str, &str)>, u64)],
    ) -> Result<(), std::fmt::Error> {
        if series.is_empty() {
            return Ok(());
        }
        let mut m = self
            .encoder
            .encode_descriptor(name, help, None, MetricType::Counter)?;
        for (labels, v) in series {
            ConstCounter::new(*v).encode(m.encode_family(labels)?)?;
        }
        Ok(())
    }

    /// A per-channel gauge of the state's channels.
    fn channels(
        &mut self,
        name: &str,
        help: &str,
        channels: &[ChannelHealth],
        value: impl Fn(&ChannelHealth) -> f64,
    ) -> Result<(), std::fmt::Error> {
        let values: Vec<f64> = channels.iter().map(value).collect();
        self.per_channel(name, help, &values)
    }

    /// A per-channel gauge of one of the state's per-channel arrays (empty: left out).
    fn per_channel(
        &mut self,
        name: &str,
        help: &str,
        values: &[f64],
    ) -> Result<(), std::fmt::Error> {
        let series: Vec<_> = AXES
            .iter()
            .zip(values)
            .map(|(axis, v)| (vec![("channel", *axis)], *v))
            .collect();
        self.gauge(name, help, &series)
    }
}

/// The input sources as the metrics name them, with the state's counts.
fn sources(h: &InsHealth) -> [(&'static str, &InputCount); 4] {
    let i = &h.inputs;
    [
        ("ins", &i.ins),
        ("aid", &i.aid),
        ("imu", &i.imu),
        ("position", &i.position),
    ]
}

/// A rejection reason as a label value: `non-finite` -> `non_finite`, `INS gap` ->
/// `ins_gap`.
fn reason_label(name: &str) -> String {
    name.to_ascii_lowercase().replace([' ', '-'], "_")
}

impl Collector for StateCollector {
    fn encode(&self, mut encoder: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let s = self.0.read();
        let mut f = Family {
            encoder: &mut encoder,
        };
        f.counter(
            "ins_health_states",
            "States published on ins_health/state",
            &[(vec![], s.states)],
        )?;
        let levels: Vec<_> = AXES
            .iter()
            .zip(s.levels)
            .filter_map(|(axis, l)| Some((vec![("channel", *axis)], f64::from(l?))))
            .collect();
        f.gauge(
            "ins_health_level",
            "The channel's level: 0 OK, 1 WARN, 2 ERROR, 3 STALE",
            &levels,
        )?;
        let mut changes = Vec::new();
        for (axis, c) in AXES.iter().zip(&s.changes) {
            for (to, n) in Level::ALL.iter().zip(c) {
                changes.push((vec![("channel", *axis), ("to", to.name())], *n));
            }
        }
        f.counter(
            "ins_health_level_changes",
            "Level changes of the channel into the level `to`",
            &changes,
        )?;
        let Some(h) = &s.state else {
            return Ok(());
        };
        f.gauge(
            "ins_health_state_timestamp_seconds",
            "Header stamp of the latest state (message time)",
            &[(vec![], h.header.stamp.as_nanos() as f64 * 1e-9)],
        )?;
        let unit_level = Level::combine(
            s.levels
                .iter()
                .flatten()
                .map(|&l| Level::from_u8(l).unwrap_or(Level::Error)),
        );
        f.gauge(
            "ins_health_unit_level",
            "The unit's level: 0 OK, 1 WARN, 2 ERROR, 3 STALE",
            &[(vec![], f64::from(unit_level.as_u8()))],
        )?;
        let mut flags = Vec::new();
        for ((axis, c), level) in AXES.iter().zip(&h.channels).zip(s.levels) {
            for (flag, raised) in [
                ("model_mismatch", c.model_mismatch),
                ("output_inconsistent", c.output_inconsistent),
                ("param_at_edge", c.param_at_edge),
                ("stale", c.stale || level == Some(Level::Stale.as_u8())),
            ] {
                flags.push((
                    vec![("channel", *axis), ("flag", flag)],
                    f64::from(u8::from(raised)),
                ));
            }
        }
        f.gauge(
            "ins_health_flag",
            "1 when the health flag is raised",
            &flags,
        )?;
        let ch = &h.channels;
        for (name, help, value) in CHANNEL_GAUGES {
            f.channels(name, help, ch, value)?;
        }
        f.per_channel(
            "ins_health_edge_statistic",
            "Edge score test at the identification box's edge (chi-square(1) scale)",
            &h.edge_statistic,
        )?;
        f.per_channel(
            "ins_health_edge_threshold",
            "Threshold of the edge score test",
            &vec![h.edge_threshold; h.edge_statistic.len()],
        )?;
        if h.error_model == "coupled" {
            for (name, help, v) in [
                (
                    "ins_health_azimuth_error_radians",
                    "Coupled model: azimuth error phi_U",
                    h.azimuth_error,
                ),
                (
                    "ins_health_azimuth_error_sigma_radians",
                    "Its standard deviation",
                    h.azimuth_error_sigma,
                ),
                (
                    "ins_health_aid_latency_seconds",
                    "Coupled model: identified aid latency",
                    h.aid_latency,
                ),
                (
                    "ins_health_aid_latency_lower_seconds",
                    "Lower bound of its 95 % interval",
                    h.aid_latency_lo,
                ),
                (
                    "ins_health_aid_latency_upper_seconds",
                    "Upper bound of its 95 % interval",
                    h.aid_latency_hi,
                ),
            ] {
                f.gauge(name, help, &[(vec![], v)])?;
            }
        }
        let mut accepted = Vec::new();
        let mut rejected = Vec::new();
        let reasons: Vec<String> = InputCount::default()
            .by_reason()
            .iter()
            .map(|(name, _)| reason_label(name))
            .collect();
        for (source, n) in sources(h) {
            accepted.push((vec![("source", source)], n.accepted));
            for ((_, v), reason) in n.by_reason().into_iter().zip(&reasons) {
                rejected.push((vec![("source", source), ("reason", reason.as_str())], v));
            }
        }
        f.counter(
            "ins_health_inputs_accepted",
            "Input samples accepted",
            &accepted,
        )?;
        f.counter(
            "ins_health_inputs_rejected",
            "Input samples rejected, by reason",
            &rejected,
        )?;
        f.counter(
            "ins_health_estimator_resets",
            "Estimator resets (time jumped back)",
            &[(vec![], h.inputs.resets)],
        )?;
        f.counter(
            "ins_health_aid_gaps",
            "Aid gaps longer than aid_timeout",
            &[(vec![], h.inputs.gaps)],
        )?;
        let flights: Vec<f64> = h.unit_flights.iter().map(|&n| f64::from(n)).collect();
        let changed: Vec<f64> = h
            .drift_model_changed
            .iter()
            .map(|&b| f64::from(u8::from(b)))
            .collect();
        for (name, help, values) in [
            (
                "ins_health_unit_flights",
                "Ledger: earlier flights combined",
                &flights,
            ),
            (
                "ins_health_unit_hours",
                "Ledger: aid hours of them and this flight",
                &h.unit_hours,
            ),
            (
                "ins_health_unit_tau_w_seconds",
                "Ledger: the unit's combined tau_w",
                &h.unit_tau_w,
            ),
            (
                "ins_health_unit_tau_w_lower_seconds",
                "Ledger: lower bound of its 95 % interval",
                &h.unit_tau_w_lo,
            ),
            (
                "ins_health_unit_tau_w_upper_seconds",
                "Ledger: upper bound of its 95 % interval",
                &h.unit_tau_w_hi,
            ),
            (
                "ins_health_unit_sigma_w_radians_per_second",
                "Ledger: the unit's combined sigma_w",
                &h.unit_sigma_w,
            ),
            (
                "ins_health_unit_sigma_w_lower_radians_per_second",
                "Ledger: lower bound of its 95 % interval",
                &h.unit_sigma_w_lo,
            ),
            (
                "ins_health_unit_sigma_w_upper_radians_per_second",
                "Ledger: upper bound of its 95 % interval",
                &h.unit_sigma_w_hi,
            ),
            (
                "ins_health_unit_q_w_radians_squared_per_second_cubed",
                "Ledger: the unit's combined q_w",
                &h.unit_q_w,
            ),
            (
                "ins_health_unit_q_w_lower_radians_squared_per_second_cubed",
                "Ledger: lower bound of its 95 % interval",
                &h.unit_q_w_lo,
            ),
            (
                "ins_health_unit_q_w_upper_radians_squared_per_second_cubed",
                "Ledger: upper bound of its 95 % interval",
                &h.unit_q_w_hi,
            ),
            (
                "ins_health_unit_trend_statistic",
                "Ledger: the trend test's statistic",
                &h.trend_statistic,
            ),
            (
                "ins_health_unit_trend_threshold",
                "Ledger: its threshold",
                &h.trend_threshold,
            ),
            (
                "ins_health_unit_drift_model_changed",
                "Ledger: 1 when the trend test says the drift model changed",
                &changed,
            ),
        ] {
            // A channel without the unit's value yet (no hours) sends none, not zeros.
            let known: Vec<f64> = values
                .iter()
                .zip(&h.unit_hours)
                .map(|(&v, &hours)| if hours > 0.0 { v } else { f64::NAN })
                .collect();
            f.per_channel(name, help, &known)?;
        }
        Ok(())
    }
}

type ChannelValue = fn(&ChannelHealth) -> f64;

/// The per-channel gauges read from a channel's state.
const CHANNEL_GAUGES: [(&str, &str, ChannelValue); 15] = [
    (
        "ins_health_glr",
        "Windowed generalised likelihood ratio of model mismatch",
        |c| c.glr,
    ),
    (
        "ins_health_glr_threshold",
        "Threshold of the windowed GLR",
        |c| c.glr_threshold,
    ),
    (
        "ins_health_nis_block",
        "Block normalised innovation squared",
        |c| c.nis_block,
    ),
    (
        "ins_health_nis_threshold",
        "Threshold of the block NIS",
        |c| c.nis_threshold,
    ),
    (
        "ins_health_tau_w_seconds",
        "Identified gyro-drift correlation time",
        |c| c.tau_w,
    ),
    (
        "ins_health_tau_w_lower_seconds",
        "Lower bound of its interval",
        |c| c.tau_w_lo,
    ),
    (
        "ins_health_tau_w_upper_seconds",
        "Upper bound of its interval",
        |c| c.tau_w_hi,
    ),
    (
        "ins_health_sigma_w_radians_per_second",
        "Identified gyro-drift standard deviation",
        |c| c.sigma_w,
    ),
    (
        "ins_health_sigma_w_lower_radians_per_second",
        "Lower bound of its interval",
        |c| c.sigma_w_lo,
    ),
    (
        "ins_health_sigma_w_upper_radians_per_second",
        "Upper bound of its interval",
        |c| c.sigma_w_hi,
    ),
    (
        "ins_health_q_w_radians_squared_per_second_cubed",
        "Drift intensity q = 2 sigma^2 / tau",
        |c| c.q_w,
    ),
    (
        "ins_health_q_w_lower_radians_squared_per_second_cubed",
        "Lower bound of its interval",
        |c| c.q_w_lo,
    ),
    (
        "ins_health_q_w_upper_radians_squared_per_second_cubed",
        "Upper bound of its interval",
        |c| c.q_w_hi,
    ),
    (
        "ins_health_innovation_meters_per_second",
        "Latest velocity innovation",
        |c| c.innovation,
    ),
    (
        "ins_health_innovation_sigma_meters_per_second",
        "Its predicted standard deviation",
        |c| c.innovation_sigma,
    ),
];

#[cfg(test)]
mod tests;
