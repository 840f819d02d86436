//! The live view: the node's inputs and outputs served to Foxglove (or any client of the
//! Foxglove WebSocket protocol) by Foxglove's own SDK, with no ROS installation on either
//! side.
//!
//! Each topic is a channel with the `ros2msg` schema that the bags carry
//! ([`crate::io::msgs::schema_text`]) and `cdr` messages: the same bytes the node
//! receives and publishes, with the 4-byte encapsulation header, exactly as in an MCAP
//! bag, so one Foxglove layout serves a bag and a live unit. The log time of every
//! message is its message time (the header stamp), the time base of the bags.
//!
//! # A slow viewer never slows the estimator
//! The node hands a message over only when a client subscribes to its channel, with a
//! non-blocking `try_send` into a bounded queue ([`QUEUE`] messages) read by a thread of
//! its own, which encodes and gives the messages to the SDK. When that queue is full the
//! message is dropped and counted ([`LiveView::dropped`]; the node reports the count in
//! its inputs status as `foxglove_dropped`). Behind the thread the SDK keeps a bounded
//! backlog per client ([`CLIENT_BACKLOG`] messages) and drops a stuck client's oldest
//! messages when it is full; SDK 0.30 does not expose that count (it logs
//! "outbox for client ... full", throttled to once per 30 s).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use foxglove::{ChannelBuilder, Context, PartialMetadata, RawChannel, Schema, WebSocketServer};
use tokio::sync::mpsc;

use crate::io::msgs::{self, DiagnosticArray, InsHealth, RosMsg, header_stamp_ns};
use crate::io::pipeline::Output;

/// Messages waiting between the node and the server thread.
pub const QUEUE: usize = 4096;
/// Messages the SDK buffers per client before it drops the oldest.
pub const CLIENT_BACKLOG: usize = 1024;
/// How long the node waits for the server to bind at start.
const START_TIMEOUT: Duration = Duration::from_secs(10);

/// Errors of the Foxglove server.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The server could not start (address in use, bad address).
    #[error("Foxglove server on {address}:{port}: {reason}")]
    Start {
        /// Address asked for.
        address: String,
        /// Port asked for.
        port: u16,
        /// Why.
        reason: String,
    },
    /// A channel could not be created.
    #[error("Foxglove channel {topic}: {reason}")]
    Channel {
        /// Topic.
        topic: String,
        /// Why.
        reason: String,
    },
    /// A type without a known `.msg` definition.
    #[error("no ros2msg schema for {type_name}: {reason}")]
    Schema {
        /// The type.
        type_name: String,
        /// Why.
        reason: String,
    },
}

/// A `cdr` channel of `type_name` (full `pkg/msg/Type`) with its `ros2msg` schema, on
/// `topic` in `ctx`.
///
/// # Errors
/// [`ViewError::Schema`] for a type without definition, [`ViewError::Channel`].
pub fn ros2_channel(
    ctx: &Arc<Context>,
    topic: &str,
    type_name: &str,
    schema_text: Option<&str>,
) -> Result<Arc<RawChannel>, ViewError> {
    let text = match schema_text {
        Some(t) => t.to_owned(),
        None => msgs::schema_text(type_name).map_err(|e| ViewError::Schema {
            type_name: type_name.to_owned(),
            reason: e.to_string(),
        })?,
    };
    ChannelBuilder::new(topic)
        .message_encoding("cdr")
        .schema(Schema::new(type_name, "ros2msg", text.into_bytes()))
        .context(ctx)
        .build_raw()
        .map_err(|e| ViewError::Channel {
            topic: topic.to_owned(),
            reason: e.to_string(),
        })
}

/// What the node hands to the server thread.
enum Item {
    /// An input message (index into the input channels), CDR with its header.
    Input(usize, Vec<u8>),
    /// A state to encode.
    State(Box<InsHealth>),
    /// Diagnostics to encode.
    Diagnostics(DiagnosticArray),
}

/// The channels the node serves (and their context: dropping it closes them).
struct Channels {
    _ctx: Arc<Context>,
    inputs: Vec<Arc<RawChannel>>,
    state: Arc<RawChannel>,
    diagnostics: Arc<RawChannel>,
}

/// The live view of a running node: a Foxglove WebSocket server on its own thread.
pub(crate) struct LiveView {
    tx: Option<mpsc::Sender<Item>>,
    dropped: Arc<AtomicU64>,
    channels: Arc<Channels>,
    port: u16,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for LiveView {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveView")
            .field("port", &self.port)
            .field("dropped", &self.dropped())
            .finish_non_exhaustive()
    }
}

fn meta(stamp_ns: i64) -> PartialMetadata {
    PartialMetadata {
        log_time: u64::try_from(stamp_ns).ok(),
    }
}

impl LiveView {
    /// Starts the server on `address:port` (`port` 0: any free port) serving
    /// `inputs` (resolved topic name, full type name) and the node's outputs on
    /// `state_topic` and `diagnostics_topic`.
    ///
    /// # Errors
    /// [`ViewError`] if a schema is missing or the server cannot bind.
    pub(crate) fn start(
        address: &str,
        port: u16,
        inputs: &[(String, &'static str)],
        state_topic: &str,
        diagnostics_topic: &str,
    ) -> Result<LiveView, ViewError> {
        let ctx = Context::new();
        let channels = Arc::new(Channels {
            _ctx: Arc::clone(&ctx),
            inputs: inputs
                .iter()
                .map(|(t, ty)| ros2_channel(&ctx, t, ty, None))
                .collect::<Result<_, _>>()?,
            state: ros2_channel(&ctx, state_topic, InsHealth::TYPE_NAME, None)?,
            diagnostics: ros2_channel(&ctx, diagnostics_topic, DiagnosticArray::TYPE_NAME, None)?,
        });
        let (tx, rx) = mpsc::channel::<Item>(QUEUE);
        let (started_tx, started_rx) = std::sync::mpsc::channel::<Result<u16, String>>();
        let server = WebSocketServer::new()
            .name("ins_health")
            .bind(address, port)
            .message_backlog_size(CLIENT_BACKLOG)
            .context(&ctx);
        let ch = Arc::clone(&channels);
        let thread = std::thread::Builder::new()
            .name("foxglove".into())
            .spawn(move || serve_thread(server, ch, rx, &started_tx))
            .map_err(|e| ViewError::Start {
                address: address.to_owned(),
                port,
                reason: format!("thread: {e}"),
            })?;
        let bound = started_rx
            .recv_timeout(START_TIMEOUT)
            .map_err(|e| e.to_string())
            .and_then(|r| r);
        match bound {
            Ok(bound) => Ok(LiveView {
                tx: Some(tx),
                dropped: Arc::new(AtomicU64::new(0)),
                channels,
                port: bound,
                thread: Some(thread),
            }),
            Err(reason) => Err(ViewError::Start {
                address: address.to_owned(),
                port,
                reason,
            }),
        }
    }

    /// The port the server listens on.
    pub(crate) fn port(&self) -> u16 {
        self.port
    }

    /// Messages dropped because the queue to the server thread was full.
    pub(crate) fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    fn offer(&self, item: Item) {
        if let Some(tx) = &self.tx
            && tx.try_send(item).is_err()
        {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// An input message, as the node hands it to the pipeline (empty: did not decode,
    /// not served).
    pub(crate) fn input(&self, index: usize, cdr: &[u8]) {
        if cdr.is_empty() {
            return;
        }
        if let Some(c) = self.channels.inputs.get(index)
            && c.has_sinks()
        {
            self.offer(Item::Input(index, cdr.to_vec()));
        }
    }

    /// Adds the drop count to the inputs status (`foxglove_dropped`) of every
    /// diagnostics array in `outputs`.
    pub(crate) fn annotate(&self, outputs: &mut [Output]) {
        for o in outputs {
            if let Output::Diagnostics(d) = o
                && let Some(s) = d.status.iter_mut().find(|s| s.name.ends_with(": inputs"))
            {
                s.values.push(msgs::KeyValue {
                    key: "foxglove_dropped".into(),
                    value: self.dropped().to_string(),
                });
            }
        }
    }

    /// The node's outputs, before it publishes them.
    pub(crate) fn outputs(&self, outputs: &[Output]) {
        for o in outputs {
            match o {
                Output::State(s) if self.channels.state.has_sinks() => {
                    self.offer(Item::State(s.clone()));
                }
                Output::Diagnostics(d) if self.channels.diagnostics.has_sinks() => {
                    self.offer(Item::Diagnostics(d.clone()));
                }
                _ => {}
            }
        }
    }
}

impl Drop for LiveView {
    fn drop(&mut self) {
        // Closing the queue ends the thread, which stops the server.
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn serve_thread(
    server: WebSocketServer,
    channels: Arc<Channels>,
    mut rx: mpsc::Receiver<Item>,
    started: &std::sync::mpsc::Sender<Result<u16, String>>,
) {
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            let _ = started.send(Err(format!("runtime: {e}")));
            return;
        }
    };
    rt.block_on(async move {
        let handle = match server.start().await {
            Ok(h) => h,
            Err(e) => {
                let _ = started.send(Err(e.to_string()));
                return;
            }
        };
        let _ = started.send(Ok(handle.port()));
        while let Some(item) = rx.recv().await {
            forward(&channels, item);
        }
        let _ = handle.stop().wait().await;
    });
}

fn forward(channels: &Channels, item: Item) {
    match item {
        Item::Input(i, cdr) => {
            if let (Some(c), Some(t)) = (
                channels.inputs.get(i),
                header_stamp_ns(&cdr).and_then(|t| u64::try_from(t).ok()),
            ) {
                c.log_with_meta(&cdr, PartialMetadata { log_time: Some(t) });
            }
        }
        Item::State(s) => match msgs::encode_cdr(&*s) {
            Ok(b) => channels
                .state
                .log_with_meta(&b, meta(s.header.stamp.as_nanos())),
            Err(e) => tracing::warn!("Foxglove: encoding a state failed: {e}"),
        },
        Item::Diagnostics(d) => match msgs::encode_cdr(&d) {
            Ok(b) => channels
                .diagnostics
                .log_with_meta(&b, meta(d.header.stamp.as_nanos())),
            Err(e) => tracing::warn!("Foxglove: encoding diagnostics failed: {e}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::msgs::{DiagnosticStatus, Header, KeyValue, Time};

    fn start(port: u16) -> Result<LiveView, ViewError> {
        LiveView::start(
            "127.0.0.1",
            port,
            &[(
                "/ins/velocity".into(),
                crate::io::msgs::TwistStamped::TYPE_NAME,
            )],
            "/ins_health/state",
            "/diagnostics",
        )
    }

    #[test]
    fn serves_on_a_free_port_and_refuses_a_taken_one() {
        let view = start(0).unwrap();
        assert_ne!(view.port(), 0);
        let again = start(view.port());
        assert!(
            matches!(again, Err(ViewError::Start { port, .. }) if port == view.port()),
            "{again:?}"
        );
        // Nobody subscribed: nothing is queued, nothing dropped.
        let d = DiagnosticArray {
            header: Header {
                stamp: Time::from_nanos(1_000_000_000),
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                name: "ins_health: inputs".into(),
                ..DiagnosticStatus::default()
            }],
        };
        let mut out = vec![Output::Diagnostics(d)];
        view.outputs(&out);
        view.input(0, &[0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]);
        assert_eq!(view.dropped(), 0);
        view.annotate(&mut out);
        let Output::Diagnostics(d) = &out[0] else {
            panic!("not diagnostics")
        };
        assert_eq!(
            d.status[0].values,
            vec![KeyValue {
                key: "foxglove_dropped".into(),
                value: "0".into()
            }]
        );
    }

    #[test]
    fn a_type_without_definition_is_an_error() {
        let r = LiveView::start(
            "127.0.0.1",
            0,
            &[("/x".into(), "nope_msgs/msg/Nope")],
            "/ins_health/state",
            "/diagnostics",
        );
        assert!(matches!(r, Err(ViewError::Schema { .. })), "{r:?}");
    }

    #[test]
    fn stamps_of_both_byte_orders() {
        let mut le = vec![0, 1, 0, 0];
        le.extend_from_slice(&2i32.to_le_bytes());
        le.extend_from_slice(&5u32.to_le_bytes());
        assert_eq!(header_stamp_ns(&le), Some(2_000_000_005));
        let mut be = vec![0, 0, 0, 0];
        be.extend_from_slice(&2i32.to_be_bytes());
        be.extend_from_slice(&5u32.to_be_bytes());
        assert_eq!(header_stamp_ns(&be), Some(2_000_000_005));
        assert_eq!(header_stamp_ns(&le[..10]), None);
    }
}

#[cfg(test)]
mod layout;
