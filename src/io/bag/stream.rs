//! The streaming bag reader: the messages of a bag in log-time order with memory
//! bounded by its largest chunk (times the number of chunks that overlap in time),
//! never by the bag's size.
//!
//! Two passes. The first is [`BagReader`]'s own, in index mode: it reads the files
//! record by record, decompresses and checks every chunk, and keeps the places of the
//! records it would have kept (and their earliest log time) instead of their
//! messages, so topics, counts, notes and damage are exactly the in-memory reader's.
//! The second reads those records again, a chunk when the log time reaches its
//! earliest message, and merges the chunks open at once: the same messages in the
//! same order as [`BagReader::messages`] (a stable sort by log time of the files'
//! messages in file order). A bag with a summary is read the same way: the linear
//! pass is what finds damage, and it costs one more decompression of the input.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap, VecDeque};
use std::path::{Path, PathBuf};

use mcap::records::Record;

use super::error::BagError;
use super::metadata::BagMetadata;
use super::reader::{
    BagMessage, BagReader, ChannelRec, ReadNote, RecordRef, TopicSummary, decompress_chunk,
};
use super::source::{FileSource, Source};

const OP_MESSAGE: u8 = 0x05;

/// Merge key of a message: log time, then its place in the files.
type Key = (u64, usize, u64, u64, usize);

/// A bag read as a stream of messages in log-time order; see the module docs.
pub struct BagStream {
    info: BagReader,
    /// Kept records, by earliest log time (then file order).
    records: Vec<RecordRef>,
    next: usize,
    channels: Vec<HashMap<u16, ChannelRec>>,
    sources: Vec<Option<FileSource>>,
    /// Open records' messages, each sorted by log time, and their merge heads.
    open: Vec<Option<VecDeque<(u64, BagMessage)>>>,
    heap: BinaryHeap<Reverse<Key>>,
    buf: Vec<u8>,
    messages: u64,
    last_log_time: Option<u64>,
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
        let mut info = BagReader::open_index(path.as_ref())?;
        let index = info.index.take().unwrap_or_default();
        let mut records = index.records;
        // Stable: equal start times keep file order.
        records.sort_by_key(|r| r.start);
        Ok(Self {
            sources: info.files().iter().map(|_| None).collect(),
            info,
            records,
            next: 0,
            channels: index.channels,
            open: Vec::new(),
            heap: BinaryHeap::new(),
            buf: Vec::new(),
            messages: index.messages,
            last_log_time: index.last_log_time,
            failed: false,
        })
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

    /// Damage met in the first pass (empty for an intact bag).
    #[must_use]
    pub fn damage(&self) -> &[BagError] {
        self.info.damage()
    }

    /// The parsed `metadata.yaml` of a directory bag.
    #[must_use]
    pub fn metadata(&self) -> Option<&BagMetadata> {
        self.info.metadata()
    }

    /// Messages the stream yields in all.
    #[must_use]
    pub fn message_count(&self) -> u64 {
        self.messages
    }

    /// The smallest log time among them, ns.
    #[must_use]
    pub fn first_log_time(&self) -> Option<u64> {
        self.records.first().map(|r| r.start)
    }

    /// The largest log time among them, ns.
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
            opcode: if r.chunk { 0x06 } else { OP_MESSAGE },
            what: format!("changed since it was first read: {what}"),
        };
        let len = usize::try_from(r.len).map_err(|e| corrupt(e.to_string()))?;
        let mut src = match self.sources[r.file].take() {
            Some(src) => src,
            None => FileSource::open(&path)?,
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
        let mut take = |pos: (u64, u64), body: &[u8]| -> Result<(), String> {
            let Ok(Record::Message { header, data }) = mcap::parse_record(OP_MESSAGE, body) else {
                return Err("message record unreadable".into());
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
        if r.chunk {
            let content = decompress_chunk(body).map_err(corrupt)?;
            let mut pos = 0usize;
            while content.len() - pos >= 9 {
                let opcode = content[pos];
                let mut len_bytes = [0u8; 8];
                len_bytes.copy_from_slice(&content[pos + 1..pos + 9]);
                let len = usize::try_from(u64::from_le_bytes(len_bytes))
                    .ok()
                    .filter(|&l| l <= content.len() - pos - 9)
                    .ok_or_else(|| corrupt("record runs past the chunk end".into()))?;
                if opcode == OP_MESSAGE {
                    take((r.record, pos as u64), &content[pos + 9..pos + 9 + len])
                        .map_err(corrupt)?;
                }
                pos += 9 + len;
            }
        } else {
            take((r.record, 0), body).map_err(corrupt)?;
        }
        self.buf = buf;
        self.sources[r.file] = Some(src);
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

    /// The next message in log-time order. After an error (the file changed or became
    /// unreadable since the first pass) the stream ends.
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
            if let Err(e) = self.load(r) {
                self.failed = true;
                return Some(Err(e));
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
        Some(Ok(m))
    }
}
