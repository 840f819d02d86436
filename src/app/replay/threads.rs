//! The replay's I/O on threads of its own: one reads and decompresses the input bag,
//! one compresses and writes the output, while the caller's thread decodes, runs the
//! estimator, builds the messages and encodes them. Bounded channels between them (a
//! few batches each), so memory stays flat whatever the bag's length, and the output
//! is written in exactly the order the caller hands it over: the same bytes as a
//! replay on one thread.
//!
//! A batch is one byte buffer with the payloads end to end and a list of where each
//! message lies in it, and the buffers travel back to be refilled: no allocation per
//! message crosses a thread (a `free` on another thread than the `malloc` is what
//! made the first version of this slower than one thread).

use std::ops::Range;
use std::sync::Arc;
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::{Scope, ScopedJoinHandle};

use crate::io::bag::{BagError, BagStream, BagWriter, Summary, TopicId};
use crate::io::msgs::CDR_LE_HEADER;

/// Messages per batch handed between threads.
const BATCH: usize = 2048;

/// Batches in flight per channel.
const DEPTH: usize = 2;

/// One message of a batch: where its payload lies in the batch's bytes.
#[derive(Debug, Clone)]
pub(super) struct Item<T> {
    /// Topic (input) or output topic id.
    pub(super) topic: T,
    /// Log time, ns.
    pub(super) log_time: u64,
    /// Publish time, ns.
    pub(super) publish_time: u64,
    range: Range<usize>,
}

/// Messages and their payloads, end to end.
#[derive(Debug)]
pub(super) struct Batch<T> {
    bytes: Vec<u8>,
    items: Vec<Item<T>>,
}

impl<T> Default for Batch<T> {
    /// Room for a whole batch from the start (pages are only taken as they are
    /// written): buffers that never grow by reallocation keep the heap from
    /// fragmenting over a long replay.
    fn default() -> Self {
        Self {
            bytes: Vec::with_capacity(BATCH * 512),
            items: Vec::with_capacity(BATCH),
        }
    }
}

impl<T> Batch<T> {
    fn clear(&mut self) {
        self.bytes.clear();
        self.items.clear();
    }

    fn push(&mut self, topic: T, log_time: u64, publish_time: u64, data: &[u8]) {
        let start = self.bytes.len();
        self.bytes.extend_from_slice(data);
        self.items.push(Item {
            topic,
            log_time,
            publish_time,
            range: start..self.bytes.len(),
        });
    }

    /// The messages, each with its payload.
    pub(super) fn iter(&self) -> impl Iterator<Item = (&Item<T>, &[u8])> {
        self.items.iter().map(|m| (m, &self.bytes[m.range.clone()]))
    }
}

/// A batch of input messages (topic names shared with the stream).
pub(super) type InBatch = Batch<Arc<str>>;

/// What the reader thread sends: messages in log-time order, or the error that ended
/// the stream.
pub(super) type FromReader = Result<InBatch, BagError>;

/// The reader thread's ends at the caller (batches in, empty buffers back), or the
/// stream read on the caller's thread (a fleet's workers: the parallelism is across
/// bags there, and a thread less per bag is less overhead).
pub(super) enum Reader<'s> {
    /// On a thread of its own.
    Thread {
        rx: Receiver<FromReader>,
        back: SyncSender<InBatch>,
        handle: ScopedJoinHandle<'s, BagStream>,
    },
    /// On the caller's thread.
    Inline {
        stream: Box<BagStream>,
        spare: Option<InBatch>,
        /// The error that ended the stream, after the batch before it.
        pending: Option<BagError>,
        done: bool,
    },
}

impl<'s> Reader<'s> {
    /// Reads `stream` on the caller's thread, a batch at a time.
    pub(super) fn inline(stream: BagStream) -> Self {
        Reader::Inline {
            stream: Box::new(stream),
            spare: None,
            pending: None,
            done: false,
        }
    }

    /// Starts the reader thread on `stream`.
    pub(super) fn spawn(scope: &'s Scope<'s, '_>, mut stream: BagStream) -> Self {
        let (tx, rx) = sync_channel::<FromReader>(DEPTH);
        let (back, recycled) = sync_channel::<InBatch>(DEPTH + 1);
        let handle = scope.spawn(move || {
            let fresh = |recycled: &Receiver<InBatch>| {
                let mut b = recycled.try_recv().unwrap_or_default();
                b.clear();
                b
            };
            let mut batch = fresh(&recycled);
            while let Some(m) = stream.next_ref() {
                match m {
                    Ok(m) => {
                        batch.push(m.topic.clone(), m.log_time, m.publish_time, m.data);
                        if batch.items.len() == BATCH {
                            let full = std::mem::replace(&mut batch, fresh(&recycled));
                            if tx.send(Ok(full)).is_err() {
                                return stream; // the replay stopped listening
                            }
                        }
                    }
                    Err(e) => {
                        let _ = tx.send(Ok(batch));
                        let _ = tx.send(Err(e));
                        return stream;
                    }
                }
            }
            let _ = tx.send(Ok(batch));
            stream
        });
        Reader::Thread { rx, back, handle }
    }

    /// The next batch (`None` at the end).
    pub(super) fn next(&mut self) -> Option<FromReader> {
        match self {
            Reader::Thread { rx, .. } => rx.recv().ok(),
            Reader::Inline {
                stream,
                spare,
                pending,
                done,
            } => {
                if let Some(e) = pending.take() {
                    return Some(Err(e));
                }
                if *done {
                    return None;
                }
                let mut batch = spare.take().unwrap_or_default();
                batch.clear();
                while batch.items.len() < BATCH {
                    match stream.next_ref() {
                        Some(Ok(m)) => {
                            batch.push(m.topic.clone(), m.log_time, m.publish_time, m.data);
                        }
                        Some(Err(e)) => {
                            *done = true;
                            if batch.items.is_empty() {
                                return Some(Err(e));
                            }
                            // The messages before it first, the error next time.
                            *pending = Some(e);
                            break;
                        }
                        None => {
                            *done = true;
                            break;
                        }
                    }
                }
                Some(Ok(batch))
            }
        }
    }

    /// Hands a batch's buffers back for refilling.
    pub(super) fn recycle(&mut self, batch: InBatch) {
        match self {
            Reader::Thread { back, .. } => {
                let _ = back.try_send(batch);
            }
            Reader::Inline { spare, .. } => *spare = Some(batch),
        }
    }

    /// Waits for the thread and takes the stream back (for the damage it met and
    /// what it yielded); `None` if the thread panicked.
    pub(super) fn finish(self) -> Option<BagStream> {
        match self {
            Reader::Thread { rx, handle, .. } => {
                drop(rx);
                handle.join().ok()
            }
            Reader::Inline { stream, .. } => Some(*stream),
        }
    }
}

/// Where a full batch goes: to the writer thread, or into the bag at once.
enum Sink<'s> {
    Thread {
        tx: Option<SyncSender<Batch<TopicId>>>,
        recycled: Receiver<Batch<TopicId>>,
        handle: ScopedJoinHandle<'s, Result<Summary, BagError>>,
    },
    Inline {
        w: Box<BagWriter>,
        failure: Option<BagError>,
    },
}

/// The writer (a thread of its own, or inline), and the batch being filled for it.
pub(super) struct Writer<'s> {
    sink: Sink<'s>,
    batch: Batch<TopicId>,
    /// The first message that could not be encoded.
    failure: Option<BagError>,
}

impl<'s> Writer<'s> {
    /// Writes into `w` on the caller's thread, a batch at a time.
    pub(super) fn inline(w: BagWriter) -> Self {
        Self {
            sink: Sink::Inline {
                w: Box::new(w),
                failure: None,
            },
            batch: Batch::default(),
            failure: None,
        }
    }

    /// Starts the writer thread on `w`. It writes every message in order; after a
    /// failed write it drops the rest (so that the caller never blocks) and reports
    /// the first error when finished.
    pub(super) fn spawn(scope: &'s Scope<'s, '_>, mut w: BagWriter) -> Self {
        let (tx, rx) = sync_channel::<Batch<TopicId>>(DEPTH);
        let (back, recycled) = sync_channel::<Batch<TopicId>>(DEPTH + 1);
        let handle = scope.spawn(move || {
            let mut failure = None;
            for batch in rx {
                if failure.is_none() {
                    for (m, data) in batch.iter() {
                        if let Err(e) = w.write(m.topic, m.log_time, m.publish_time, data) {
                            failure = Some(e);
                            break;
                        }
                    }
                }
                let _ = back.try_send(batch);
            }
            match failure {
                Some(e) => Err(e),
                None => w.finish(),
            }
        });
        Self {
            sink: Sink::Thread {
                tx: Some(tx),
                recycled,
                handle,
            },
            batch: Batch::default(),
            failure: None,
        }
    }

    /// Queues a message already encoded.
    pub(super) fn push(&mut self, topic: TopicId, log_time: u64, publish_time: u64, data: &[u8]) {
        self.batch.push(topic, log_time, publish_time, data);
        self.full();
    }

    /// Encodes `msg` as CDR (as [`crate::io::msgs::encode_cdr`] does, straight into the
    /// batch) and queues it, stamped `time` (log and publish time).
    pub(super) fn push_msg<T: serde::Serialize>(
        &mut self,
        topic: TopicId,
        name: &str,
        time: u64,
        msg: &T,
        path: &std::path::Path,
    ) {
        let start = self.batch.bytes.len();
        self.batch.bytes.extend_from_slice(&CDR_LE_HEADER);
        let encoded =
            cdr_encoding::to_writer::<T, byteorder::LittleEndian, _>(&mut self.batch.bytes, msg);
        if let Err(source) = encoded {
            self.batch.bytes.truncate(start);
            self.failure.get_or_insert(BagError::Encode {
                path: path.to_path_buf(),
                topic: name.to_string(),
                source: crate::io::msgs::CdrError::Encode {
                    type_name: std::any::type_name::<T>(),
                    source,
                },
            });
            return;
        }
        self.batch.items.push(Item {
            topic,
            log_time: time,
            publish_time: time,
            range: start..self.batch.bytes.len(),
        });
        self.full();
    }

    fn full(&mut self) {
        if self.batch.items.len() >= BATCH {
            self.send();
        }
    }

    fn send(&mut self) {
        match &mut self.sink {
            Sink::Thread { tx, recycled, .. } => {
                let mut next = recycled.try_recv().unwrap_or_default();
                next.clear();
                let batch = std::mem::replace(&mut self.batch, next);
                if let Some(t) = tx
                    && t.send(batch).is_err()
                {
                    // The thread is gone (it panicked): finish() reports it.
                    *tx = None;
                }
            }
            Sink::Inline { w, failure } => {
                if failure.is_none() {
                    for (m, data) in self.batch.iter() {
                        if let Err(e) = w.write(m.topic, m.log_time, m.publish_time, data) {
                            *failure = Some(e);
                            break;
                        }
                    }
                }
                self.batch.clear();
            }
        }
    }

    /// Writes what is queued, finishes the bag and waits for the thread.
    ///
    /// # Errors
    /// The first message that could not be encoded, the first failed write, or the
    /// failure to finish the bag.
    pub(super) fn finish(mut self, path: &std::path::Path) -> Result<Summary, BagError> {
        self.send();
        let written = match self.sink {
            Sink::Thread { tx, handle, .. } => {
                drop(tx);
                handle.join().unwrap_or_else(|_| {
                    Err(BagError::Io {
                        path: path.to_path_buf(),
                        what: "writing the output bag",
                        source: std::io::Error::other("the writer thread panicked"),
                    })
                })
            }
            Sink::Inline { w, failure } => match failure {
                Some(e) => Err(e),
                None => w.finish(),
            },
        };
        match self.failure {
            Some(e) => Err(e),
            None => written,
        }
    }
}
