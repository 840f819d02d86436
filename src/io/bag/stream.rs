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
use std::collections::{BinaryHeap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mcap::records::{Record, op};

use super::error::BagError;
use super::metadata::BagMetadata;
use super::reader::{
    BagMessage, BagReader, ChannelRec, ReadNote, RecordRef, TopicSummary, check_lengths,
    chunk_records,
};
use super::source::{FileSource, Owned, Source};

/// Merge key of an open record's next message: log time, then its place in the
/// files (file, record offset, offset in the record), then the slot holding it.
type Key = (u64, usize, u64, u64, usize);

/// One message of an open record.
#[derive(Debug, Clone)]
struct Entry {
    /// Offset in the record (for the merge's tie-break).
    at: u64,
    log_time: u64,
    publish_time: u64,
    sequence: u32,
    /// Index in [`BagStream::names`].
    name: u32,
    data: std::ops::Range<usize>,
}

/// An open record: its messages' payloads end to end and the messages by log time,
/// reused from record to record.
#[derive(Debug, Default)]
struct Slot {
    bytes: Vec<u8>,
    entries: Vec<Entry>,
    next: usize,
    file: usize,
    offset: u64,
}

/// A message as the stream holds it, borrowed until the next call.
#[derive(Debug, Clone, Copy)]
pub struct MessageRef<'a> {
    /// Topic name.
    pub topic: &'a Arc<str>,
    /// Full type name (`pkg/msg/Type`, normalised).
    pub type_name: &'a Arc<str>,
    /// Log time (ns since epoch).
    pub log_time: u64,
    /// Publish time (ns since epoch).
    pub publish_time: u64,
    /// Sequence number of the MCAP message record.
    pub sequence: u32,
    /// CDR payload with its encapsulation header.
    pub data: &'a [u8],
}

impl MessageRef<'_> {
    /// An owned copy.
    #[must_use]
    pub fn to_message(self) -> BagMessage {
        BagMessage {
            topic: self.topic.clone(),
            type_name: self.type_name.clone(),
            log_time: self.log_time,
            publish_time: self.publish_time,
            sequence: self.sequence,
            data: self.data.to_vec(),
        }
    }
}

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
    /// Open records' messages (slots free once read), and their merge heads.
    slots: Vec<Slot>,
    free: Vec<usize>,
    heap: BinaryHeap<Reverse<Key>>,
    /// (topic, type) of each usable channel met, by index.
    names: Vec<(Arc<str>, Arc<str>)>,
    name_of: HashMap<(usize, u16), u32>,
    /// The slot of the message last handed out, freed at the next call.
    last_slot: Option<usize>,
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
            slots: Vec::new(),
            free: Vec::new(),
            heap: BinaryHeap::new(),
            names: Vec::new(),
            name_of: HashMap::new(),
            last_slot: None,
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
            opcode: if r.chunk { op::CHUNK } else { op::MESSAGE },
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
            .map_err(BagError::reading(&path))?;
        let slot_i = self.free.pop().unwrap_or_else(|| {
            self.slots.push(Slot::default());
            self.slots.len() - 1
        });
        let mut slot = std::mem::take(&mut self.slots[slot_i]);
        slot.bytes.clear();
        slot.entries.clear();
        slot.next = 0;
        slot.file = r.file;
        slot.offset = r.offset;
        let channels = &self.channels[r.file];
        let (names, name_of) = (&mut self.names, &mut self.name_of);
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
                let name = *name_of
                    .entry((r.file, header.channel_id))
                    .or_insert_with(|| {
                        names.push((topic.clone(), type_name.clone()));
                        u32::try_from(names.len() - 1).unwrap_or(u32::MAX)
                    });
                let start = slot.bytes.len();
                slot.bytes.extend_from_slice(&data);
                slot.entries.push(Entry {
                    at: pos.1,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    sequence: header.sequence,
                    name,
                    data: start..slot.bytes.len(),
                });
            }
            Ok(())
        };
        let read = if r.chunk {
            chunk_records(body, |opcode, pos, inner| {
                if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                    take((r.record, pos as u64), opcode, inner)
                        .map_err(|e| format!("at chunk offset {pos}: {e}"))?;
                }
                Ok(())
            })
        } else {
            take((r.record, 0), op::MESSAGE, body)
        };
        self.buf = buf;
        self.sources[r.file] = Some(src);
        let checked = read.map_err(&corrupt).and_then(|()| {
            if slot.entries.iter().any(|m| m.log_time < r.start) {
                // A file read from its summary: the header's earliest time is a claim.
                return Err(corrupt(format!(
                    "a message is older than the chunk header's start time {} ns",
                    r.start
                )));
            }
            Ok(())
        });
        if let Err(e) = checked {
            self.slots[slot_i] = slot;
            self.free.push(slot_i);
            return Err(e);
        }
        // Stable: equal log times keep their order in the record.
        slot.entries.sort_by_key(|m| m.log_time);
        match slot.entries.first() {
            Some(m) => self
                .heap
                .push(Reverse((m.log_time, r.file, r.offset, m.at, slot_i))),
            None => self.free.push(slot_i),
        }
        self.slots[slot_i] = slot;
        Ok(())
    }

    /// The next message in log-time order, borrowed from the stream until the next
    /// call (no copy of its payload): what the iterator yields, owned. Damage in a
    /// chunk is listed in [`BagStream::damage`] and its file's later chunks are
    /// skipped; after an I/O error the stream yields it and ends.
    pub fn next_ref(&mut self) -> Option<Result<MessageRef<'_>, BagError>> {
        if let Some(s) = self.last_slot.take() {
            // The previous message's record is read out: its slot can be reused now.
            self.free.push(s);
        }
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
        let Reverse((_, file, offset, _, slot_i)) = self.heap.pop()?;
        let slot = &mut self.slots[slot_i];
        let k = slot.next;
        slot.next += 1;
        match slot.entries.get(slot.next) {
            Some(n) => self
                .heap
                .push(Reverse((n.log_time, file, offset, n.at, slot_i))),
            None => self.last_slot = Some(slot_i),
        }
        let m = slot.entries.get(k)?;
        self.yielded += 1;
        self.first.get_or_insert(m.log_time);
        self.last = Some(m.log_time);
        let (topic, type_name) = self.names.get(m.name as usize)?;
        Some(Ok(MessageRef {
            topic,
            type_name,
            log_time: m.log_time,
            publish_time: m.publish_time,
            sequence: m.sequence,
            data: slot.bytes.get(m.data.clone())?,
        }))
    }
}

impl Iterator for BagStream {
    type Item = Result<BagMessage, BagError>;

    /// [`BagStream::next_ref`], owned.
    fn next(&mut self) -> Option<Self::Item> {
        self.next_ref().map(|m| m.map(MessageRef::to_message))
    }
}
