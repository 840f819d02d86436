//! `tracing` events to `/rosout` (`rcl_interfaces/msg/Log`), so that rqt_console and
//! Foxglove's Log panel show what the node logs.
//!
//! A [`RosoutLayer`] takes every event at INFO and above (level changes of the channels
//! are INFO events) and queues it as a [`Record`]; the node drains the queue onto its
//! `/rosout` writer. Events before the node exists (start-up) wait in the queue and go
//! out once it does; the queue is bounded ([`QUEUE`] records; beyond, the oldest are
//! dropped rather than blocking the logging thread: `play` and `record` have no
//! `/rosout` and just keep the last ones). Severity maps as rcutils'
//! (INFO 20, WARN 30, ERROR 40); the logger name is the node's name for this crate's
//! events and the event's target, dots for `::`, for a library's, as rclcpp names
//! loggers.

use std::sync::{Mutex, OnceLock};

use tracing::{Event, Level, Subscriber, field::Visit};
use tracing_subscriber::layer::{Context, Layer};

/// Most records waiting for the node.
pub(crate) const QUEUE: usize = 1024;

/// One log record for `/rosout`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Record {
    /// When it was logged, ns since the Unix epoch (system clock).
    pub stamp_ns: i64,
    /// rcutils severity: 20 INFO, 30 WARN, 40 ERROR.
    pub level: u8,
    /// `tracing` target (module path).
    pub target: String,
    /// The message with the event's other fields.
    pub msg: String,
    /// Source file, when known.
    pub file: String,
    /// Source line, when known.
    pub line: u32,
}

impl Record {
    /// The ROS logger name: `node` for this crate's events, else the target with dots.
    pub(crate) fn logger(&self, node: &str) -> String {
        if self.target == "ins_health" || self.target.starts_with("ins_health::") {
            node.to_owned()
        } else {
            self.target.replace("::", ".")
        }
    }
}

type Queue = Mutex<std::collections::VecDeque<Record>>;

static RECORDS: OnceLock<Queue> = OnceLock::new();

fn queue() -> &'static Queue {
    RECORDS.get_or_init(|| Mutex::new(std::collections::VecDeque::new()))
}

/// Takes the queued records (the node publishes them).
pub(crate) fn take() -> Vec<Record> {
    queue()
        .lock()
        .map(|mut q| q.drain(..).collect())
        .unwrap_or_default()
}

/// rcutils severity of a `tracing` level (`None` below INFO).
fn severity(level: Level) -> Option<u8> {
    match level {
        Level::ERROR => Some(40),
        Level::WARN => Some(30),
        Level::INFO => Some(20),
        _ => None,
    }
}

#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write as _;
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else if !field.name().starts_with("log.") {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }
}

/// The layer that queues INFO-and-above events for `/rosout`.
#[derive(Debug, Default)]
pub(crate) struct RosoutLayer;

impl<S: Subscriber> Layer<S> for RosoutLayer {
    fn on_event(&self, event: &Event<'_>, _ctx: Context<'_, S>) {
        let meta = event.metadata();
        let Some(level) = severity(*meta.level()) else {
            return;
        };
        // RustDDS and ros2-client below warnings are noise (see `init_logging`).
        let target = meta.target();
        if level < 30 && !(target == "ins_health" || target.starts_with("ins_health::")) {
            return;
        }
        let mut msg = Message::default();
        event.record(&mut msg);
        let record = Record {
            stamp_ns: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX)),
            level,
            target: target.to_owned(),
            msg: msg.0,
            file: meta.file().unwrap_or_default().to_owned(),
            line: meta.line().unwrap_or(0),
        };
        if let Ok(mut q) = queue().lock() {
            if q.len() >= QUEUE {
                q.pop_front();
            }
            q.push_back(record);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tracing_subscriber::layer::SubscriberExt;

    #[test]
    fn info_and_above_with_severity_and_logger() {
        let subscriber = tracing_subscriber::registry().with(RosoutLayer);
        tracing::subscriber::with_default(subscriber, || {
            take();
            tracing::debug!("not forwarded");
            tracing::info!("east channel: OK -> WARN: model mismatch");
            tracing::warn!(target: "rustdds::discovery", "a warning from a library");
            tracing::info!(target: "rustdds::discovery", "library chatter");
            tracing::error!(code = 3, "an error");
        });
        let r = take();
        assert_eq!(r.len(), 3, "{r:?}");
        assert_eq!(
            (r[0].level, r[0].logger("health")),
            (20, "health".to_owned())
        );
        assert_eq!(r[0].msg, "east channel: OK -> WARN: model mismatch");
        assert!(r[0].file.ends_with("rosout.rs") && r[0].line > 0);
        assert_eq!(
            (r[1].level, r[1].logger("health")),
            (30, "rustdds.discovery".to_owned())
        );
        assert_eq!(r[2].level, 40);
        assert_eq!(r[2].msg, "an error code=3");
    }
}
