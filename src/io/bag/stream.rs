//! The streaming bag reader: the messages of a bag in log-time order with memory
//! bounded by its largest chunk (times the number of chunks that overlap in time),
//! never by the bag's size.
//!
//! Two passes. The first is [`BagReader`]'s own, in index mode: where a file has a
//! summary (footer, chunk indexes, statistics) it takes topics, counts and the
//! chunks' places from it and from the data section's record headers, without
//! decompressing; otherwise (no summary, a truncated or damaged file) it reads the
//! file record by record, decompresses and checks every chunk, and keeps the places
//! of the records it would have kept instead of their messages, so topics, counts,
//! notes and damage are exactly the in-memory reader's. The second pass reads those
//! records, a chunk when the log time reaches its earliest message, and merges the
//! chunks open at once: the same messages in the same order as
//! [`BagReader::messages`] (a stable sort by log time of the files' messages in file
//! order).
//!
//! Damage that only reading a chunk shows (its CRC, a record inside it) is found by
//! the second pass in a file read from its summary: the chunk is dropped whole and
//! the file's later chunks are not read, as the linear pass does; it is listed in
//! [`BagStream::damage`] once the stream has passed it.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, VecDeque};
use std::path::{Path, PathBuf};

use mcap::records::Record;

use super::error::BagError;
use super::metadata::BagMetadata;
use super::reader::{
    BagMessage, BagReader, ChannelRec, ReadNote, RecordRef, TopicSummary, check_lengths,
    chunk_records, decompress_chunk,
};
use super::source::{FileSource, Owned, Source};

const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;

/// Merge key of a message: log time, then its place in the files.
type Key = (u64, usize, u64, u64, usize);

/// A bag read as a stream of messages in log-time order; see the module docs.
pub struct BagStream {
    info: BagReader,
    /// Kept records, by earliest log time (then file order).
    records: Vec<RecordRef>,
    next: usize,
    channels: Vec<HashMap<u16, ChannelRec>>,
    sources: Vec<Option<Owned>>,
    /// Files whose reading stopped at damage the second pass found.
    stopped: Vec<bool>,
    /// Damage of the first pass, then of the second.
    damage: Vec<BagError>,
    /// Messages yielded so far, and the log times of the first and last.
    yielded: u64,
    first: Option<u64>,
    last: Option<u64>,
    /// Open records' messages, each sorted by log time, and their merge heads.
    open: Vec<Option<VecDeque<(u64, BagMessage)>>>,
    heap: BinaryHeap<Reverse<Key>>,
    buf: Vec<u8>,
    messages: u64,
    last_log_time: Option<u64>,
    from_summary: usize,
    failed: bool,
}

impl BagStream {
    /// Opens a bag (a bare `.mcap` or a rosbag2 directory) and makes the first pass.
    ///
    /// # Errors
    /// As [`BagReader::open_recover`]: a file that cannot be read, is not MCAP, or a
    /// directory without `.mcap` files. Damage is reported in [`Self::damage`], and the
    /// stream yields what lies before it.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, BagError> {
        Ok(Self::new(BagReader::open_index(path.as_ref())?, None))
    }

    /// The same for one MCAP file held in memory (`label` names it in notes and
    /// errors).
    ///
    /// # Errors
    /// [`BagError::NotMcap`] for bytes that are not MCAP.
    pub fn from_bytes(
        bytes: impl Into<std::sync::Arc<[u8]>>,
        label: impl AsRef<Path>,
    ) -> Result<Self, BagError> {
        let bytes: std::sync::Arc<[u8]> = bytes.into();
        let info = BagReader::from_bytes_index(&bytes, label.as_ref())?;
        Ok(Self::new(info, Some(bytes)))
    }

    fn new(mut info: BagReader, bytes: Option<std::sync::Arc<[u8]>>) -> Self {
        let index = info.index.take().unwrap_or_default();
        let mut records = index.records;
        // Stable: equal start times keep file order.
        records.sort_by_key(|r| r.start);
        let files = info.files().len();
        Self {
            sources: (0..files)
                .map(|_| bytes.clone().map(Owned::Bytes))
                .collect(),
            stopped: vec![false; files],
            damage: std::mem::take(&mut info.damage),
            yielded: 0,
            first: None,
            last: None,
            info,
            records,
            next: 0,
            channels: index.channels,
            open: Vec::new(),
            heap: BinaryHeap::new(),
            buf: Vec::new(),
            messages: index.messages,
            last_log_time: index.last_log_time,
            from_summary: index.from_summary,
            failed: false,
        }
    }

    /// The `.mcap` files read.
    #[must_use]
    pub fn files(&self) -> &[PathBuf] {
        self.info.files()
    }

    /// Topics with readable messages' counts, sorted by name.
    #[must_use]
    pub fn topics(&self) -> &[TopicSummary] {
        self.info.topics()
    }

    /// The topic named `name`.
    #[must_use]
    pub fn topic(&self, name: &str) -> Option<&TopicSummary> {
        self.info.topic(name)
    }

    /// What was skipped or normalised.
    #[must_use]
    pub fn notes(&self) -> &[ReadNote] {
        self.info.notes()
    }

    /// Damage met: by the first pass, and by the second as far as the stream has
    /// gone (empty for an intact bag).
    #[must_use]
    pub fn damage(&self) -> &[BagError] {
        &self.damage
    }

    /// How many of the files were indexed from their summary (the others by the
    /// linear pass).
    #[must_use]
    pub fn files_from_summary(&self) -> usize {
        self.from_summary
    }

    /// Messages yielded so far, and the log times (ns) of the first and the last.
    #[must_use]
    pub fn yielded(&self) -> (u64, Option<u64>, Option<u64>) {
        (self.yielded, self.first, self.last)
    }

    /// The parsed `metadata.yaml` of a directory bag.
    #[must_use]
    pub fn metadata(&self) -> Option<&BagMetadata> {
        self.info.metadata()
    }

    /// Messages the stream yields in all: as the first pass counted them (or the
    /// summary's statistics say; fewer when the second pass finds damage).
    #[must_use]
    pub fn message_count(&self) -> u64 {
        self.messages
    }

    /// The largest log time the linear pass saw, ns (`None` for a file read from its
    /// summary: see [`Self::yielded`]).
    #[must_use]
    pub fn last_log_time(&self) -> Option<u64> {
        self.last_log_time
    }

    /// Reads record `r` again and opens its messages for the merge.
    fn load(&mut self, r: RecordRef) -> Result<(), BagError> {
        let path = self.info.files()[r.file].clone();
        let corrupt = |what: String| BagError::Corrupt {
            path: path.clone(),
            offset: r.offset,
            record: r.record,
            opcode: if r.chunk { OP_CHUNK } else { OP_MESSAGE },
            what,
        };
        let len = usize::try_from(r.len).map_err(|e| corrupt(e.to_string()))?;
        let mut src = match self.sources[r.file].take() {
            Some(src) => src,
            None => Owned::File(FileSource::open(&path)?),
        };
        let mut buf = std::mem::take(&mut self.buf);
        let body = src
            .body(r.offset + 9, len, &mut buf)
            .map_err(|source| BagError::Io {
                path: path.clone(),
                what: "reading MCAP file",
                source,
            })?;
        let channels = &self.channels[r.file];
        let mut out = Vec::new();
        let mut take = |pos: (u64, u64), opcode: u8, body: &[u8]| -> Result<(), String> {
            // Checked as the linear pass checks them: a bad record damages the chunk.
            check_lengths(opcode, body)?;
            let rec = mcap::parse_record(opcode, body).map_err(|e| e.to_string())?;
            let Record::Message { header, data } = rec else {
                return Ok(());
            };
            if let Some(ChannelRec {
                usable: Some((topic, type_name)),
                at,
            }) = channels.get(&header.channel_id)
                && *at < pos
            {
                out.push((
                    pos.1,
                    BagMessage {
                        topic: topic.clone(),
                        type_name: type_name.clone(),
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        sequence: header.sequence,
                        data: data.into_owned(),
                    },
                ));
            }
            Ok(())
        };
        let read = if r.chunk {
            decompress_chunk(body).and_then(|content| {
                chunk_records(&content, |opcode, pos, inner| {
                    if matches!(opcode, OP_SCHEMA | OP_CHANNEL | OP_MESSAGE) {
                        take((r.record, pos as u64), opcode, inner)
                            .map_err(|e| format!("at chunk offset {pos}: {e}"))?;
                    }
                    Ok(())
                })
            })
        } else {
            take((r.record, 0), OP_MESSAGE, body)
        };
        self.buf = buf;
        self.sources[r.file] = Some(src);
        read.map_err(corrupt)?;
        if out.iter().any(|(_, m)| m.log_time < r.start) {
            // A file read from its summary: the header's earliest time is a claim.
            return Err(corrupt(format!(
                "a message is older than the chunk header's start time {} ns",
                r.start
            )));
        }
        // Stable: equal log times keep their order in the record.
        out.sort_by_key(|(_, m)| m.log_time);
        let slot = match self.open.iter().position(Option::is_none) {
            Some(i) => i,
            None => {
                self.open.push(None);
                self.open.len() - 1
            }
        };
        if let Some((at, m)) = out.first() {
            self.heap
                .push(Reverse((m.log_time, r.file, r.offset, *at, slot)));
        }
        self.open[slot] = Some(out.into());
        Ok(())
    }
}

impl Iterator for BagStream {
    type Item = Result<BagMessage, BagError>;

    /// The next message in log-time order. Damage in a chunk is listed in
    /// [`BagStream::damage`] and its file's later chunks are skipped; after an I/O
    /// error the stream yields it and ends.
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        // Open every record that may hold a message before the earliest one open.
        while let Some(&r) = self.records.get(self.next) {
            if self
                .heap
                .peek()
                .is_some_and(|Reverse(head)| r.start > head.0)
            {
                break;
            }
            self.next += 1;
            if self.stopped[r.file] {
                continue;
            }
            match self.load(r) {
                Ok(()) => {}
                Err(e @ BagError::Corrupt { .. }) => {
                    // As the linear pass: the chunk dropped whole, the file ends here.
                    self.stopped[r.file] = true;
                    self.damage.push(e);
                }
                Err(e) => {
                    self.failed = true;
                    return Some(Err(e));
                }
            }
        }
        let Reverse((_, file, offset, _, slot)) = self.heap.pop()?;
        let queue = self.open[slot].as_mut()?;
        let (_, m) = queue.pop_front()?;
        match queue.front() {
            Some((at, n)) => self
                .heap
                .push(Reverse((n.log_time, file, offset, *at, slot))),
            None => self.open[slot] = None,
        }
        self.yielded += 1;
        self.first.get_or_insert(m.log_time);
        self.last = Some(m.log_time);
        Some(Ok(m))
    }
}
