//! The replay's I/O on threads of its own: one reads and decompresses the input bag,
//! one encodes and compresses the output, while the caller's thread decodes, runs the
//! estimator and builds the messages. Bounded channels between them (a few batches of
//! messages each), so memory stays flat whatever the bag's length, and the output is
//! written in exactly the order the caller hands it over: the same bytes as a replay
//! on one thread.

use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::{Scope, ScopedJoinHandle};

use crate::io::bag::{BagError, BagMessage, BagStream, BagWriter, Summary, TopicId};
use crate::io::msgs::{DiagnosticArray, InsHealth, NominalEstimate};

/// Messages per batch handed between threads.
const BATCH: usize = 4096;

/// Batches in flight per channel.
const DEPTH: usize = 4;

/// What the reader thread sends: messages in log-time order, or the error that ended
/// the stream.
pub(super) type Batch = Result<Vec<BagMessage>, BagError>;

/// Starts the reader thread on `stream`; it hands the stream back when done (for
/// the damage it met and what it yielded).
pub(super) fn spawn_reader<'s>(
    scope: &'s Scope<'s, '_>,
    mut stream: BagStream,
) -> (Receiver<Batch>, ScopedJoinHandle<'s, BagStream>) {
    let (tx, rx) = sync_channel::<Batch>(DEPTH);
    let handle = scope.spawn(move || {
        let mut batch = Vec::with_capacity(BATCH);
        for m in stream.by_ref() {
            match m {
                Ok(m) => {
                    batch.push(m);
                    if batch.len() == BATCH {
                        let full = std::mem::replace(&mut batch, Vec::with_capacity(BATCH));
                        if tx.send(Ok(full)).is_err() {
                            return stream; // the replay stopped listening
                        }
                    }
                }
                Err(e) => {
                    let _ = tx.send(Ok(std::mem::take(&mut batch)));
                    let _ = tx.send(Err(e));
                    return stream;
                }
            }
        }
        let _ = tx.send(Ok(batch));
        stream
    });
    (rx, handle)
}

/// One write of the output bag.
pub(super) enum Op {
    /// An input message copied as it is.
    Copy {
        /// Its topic in the output.
        topic: TopicId,
        /// Log time, ns.
        log_time: u64,
        /// Publish time, ns.
        publish_time: u64,
        /// CDR payload.
        data: Vec<u8>,
    },
    /// `/ins_health/state` at log time `.0`.
    State(u64, Box<InsHealth>),
    /// `/diagnostics` at log time `.0`.
    Diagnostics(u64, DiagnosticArray),
    /// The plain nominal filter's estimate at log time `.0`.
    Nominal(u64, NominalEstimate),
}

/// The output topics the writer thread writes [`Op`]s to.
#[derive(Debug, Clone, Copy)]
pub(super) struct OutputTopics {
    pub(super) state: TopicId,
    pub(super) diagnostics: TopicId,
    pub(super) nominal: Option<TopicId>,
}

/// The writer thread, and the batch being filled for it.
pub(super) struct Writer<'s> {
    tx: Option<SyncSender<Vec<Op>>>,
    handle: ScopedJoinHandle<'s, Result<Summary, BagError>>,
    batch: Vec<Op>,
}

impl<'s> Writer<'s> {
    /// Starts the writer thread on `w`. It writes every [`Op`] in order; after a
    /// failed write it drops the rest (so that the caller never blocks) and reports
    /// the first error when finished.
    pub(super) fn spawn(scope: &'s Scope<'s, '_>, mut w: BagWriter, topics: OutputTopics) -> Self {
        let (tx, rx) = sync_channel::<Vec<Op>>(DEPTH);
        let handle = scope.spawn(move || {
            let mut failure = None;
            for batch in rx {
                if failure.is_some() {
                    continue;
                }
                for op in batch {
                    let written = match op {
                        Op::Copy {
                            topic,
                            log_time,
                            publish_time,
                            data,
                        } => w.write(topic, log_time, publish_time, &data),
                        Op::State(t, h) => w.write_msg(topics.state, t, t, &*h),
                        Op::Diagnostics(t, d) => w.write_msg(topics.diagnostics, t, t, &d),
                        Op::Nominal(t, n) => match topics.nominal {
                            Some(id) => w.write_msg(id, t, t, &n),
                            None => Ok(()),
                        },
                    };
                    if let Err(e) = written {
                        failure = Some(e);
                        break;
                    }
                }
            }
            match failure {
                Some(e) => Err(e),
                None => w.finish(),
            }
        });
        Self {
            tx: Some(tx),
            handle,
            batch: Vec::with_capacity(BATCH),
        }
    }

    /// Queues one write.
    pub(super) fn push(&mut self, op: Op) {
        self.batch.push(op);
        if self.batch.len() >= BATCH {
            self.send();
        }
    }

    fn send(&mut self) {
        let batch = std::mem::replace(&mut self.batch, Vec::with_capacity(BATCH));
        if let Some(tx) = &self.tx
            && tx.send(batch).is_err()
        {
            // The thread is gone (it panicked): finish() reports it.
            self.tx = None;
        }
    }

    /// Writes what is queued, finishes the bag and waits for the thread.
    ///
    /// # Errors
    /// The first failed write, or the failure to finish the bag.
    pub(super) fn finish(mut self, path: &std::path::Path) -> Result<Summary, BagError> {
        self.send();
        drop(self.tx.take());
        self.handle.join().unwrap_or_else(|_| {
            Err(BagError::Io {
                path: path.to_path_buf(),
                what: "writing the output bag",
                source: std::io::Error::other("the writer thread panicked"),
            })
        })
    }
}
