//! The first pass of the streaming reader from a file's summary: where the file ends
//! with a footer and a summary section (schemas, channels, statistics and chunk
//! indexes), the topics, counts and chunk places come from it and from the record
//! headers of the data section (a few hundred small reads), without decompressing
//! anything.
//!
//! Only a file that is as it was written takes this path: the summary's CRC and the
//! data section's CRC (one sequential read of the compressed bytes, a few tens of ms
//! for 100 MB) must match where the writer stored them. Anything unexpected — no
//! summary, a CRC that does not match, a loose message or channel record, a record
//! that does not fit, chunk indexes that do not name the chunks found — and the file
//! is read by the linear pass instead, which reports the damage. (A writer that
//! stores no data CRC is trusted as far as its summary's; damage inside a chunk is
//! then found when the stream reads the chunk, and reported as the linear pass
//! would.) Channel notes come in channel-id order here, in file order there.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::Path;

use mcap::records::{Record, op};

use super::records::check_lengths;
use super::{
    BagReader, ChannelRec, FileState, NoteKind, RecordRef, SchemaRec, Source, TopicSummary,
};
use crate::io::bag::BagError;

/// Largest summary section read (chunk indexes of a very long bag are well under).
const MAX_SUMMARY: u64 = 64 << 20;

/// Footer record: opcode, length, summary start, summary offset start, CRC.
const FOOTER_LEN: u64 = 1 + 8 + 8 + 8 + 4;

/// What the data section's record headers gave.
struct DataScan {
    chunks: Vec<RecordRef>,
    profile: Option<String>,
    embedded: Vec<String>,
    /// Offset of the DataEnd record and the CRC it stores.
    data_end: Option<(u64, u32)>,
}

/// CRC-32 of `src[start..end]`, read in blocks.
fn crc_of(src: &mut dyn Source, start: u64, end: u64) -> std::io::Result<u32> {
    let mut hasher = crc32fast::Hasher::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut pos = start;
    while pos < end {
        let n = usize::try_from((end - pos).min(buf.len() as u64)).unwrap_or(buf.len());
        src.read_at(pos, &mut buf[..n])?;
        hasher.update(&buf[..n]);
        pos += n as u64;
    }
    Ok(hasher.finalize())
}

fn u64_at(b: &[u8], at: usize) -> Option<u64> {
    b.get(at..at + 8)
        .and_then(|s| s.try_into().ok())
        .map(u64::from_le_bytes)
}

impl BagReader {
    /// Index mode from the summary; `Ok(false)` when the file has none that can be
    /// trusted (then nothing here was changed and the linear pass reads it).
    ///
    /// # Errors
    /// [`BagError::Io`] when the file cannot be read.
    pub(super) fn read_file_summary(
        &mut self,
        path: &Path,
        file_index: usize,
        src: &mut dyn Source,
        topics: &mut BTreeMap<String, TopicSummary>,
    ) -> Result<bool, BagError> {
        let io = BagError::reading(path);
        let magic = mcap::MAGIC;
        let len = src.len();
        let m = magic.len() as u64;
        if len < 2 * m + FOOTER_LEN {
            return Ok(false);
        }
        let mut head = [0u8; 8];
        src.read_at(0, &mut head).map_err(io)?;
        let mut tail = [0u8; 8];
        src.read_at(len - m, &mut tail).map_err(io)?;
        if &head[..] != magic || &tail[..] != magic {
            return Ok(false);
        }
        let footer_at = len - m - FOOTER_LEN;
        let mut footer = [0u8; FOOTER_LEN as usize];
        src.read_at(footer_at, &mut footer).map_err(io)?;
        let (Some(flen), Some(summary_start)) = (u64_at(&footer, 1), u64_at(&footer, 9)) else {
            return Ok(false);
        };
        if footer[0] != op::FOOTER
            || flen != FOOTER_LEN - 9
            || summary_start < m
            || summary_start >= footer_at
            || footer_at - summary_start > MAX_SUMMARY
        {
            return Ok(false);
        }
        let stored_crc = u32::from_le_bytes([footer[25], footer[26], footer[27], footer[28]]);
        if stored_crc != 0 && crc_of(src, summary_start, footer_at + 25).map_err(io)? != stored_crc
        {
            return Ok(false);
        }
        let Some(data) = data_scan(src, summary_start, file_index).map_err(io)? else {
            return Ok(false);
        };
        match data.data_end {
            Some((at, crc)) if crc == 0 || crc_of(src, 0, at).map_err(io)? == crc => {}
            _ => return Ok(false),
        }
        let mut buf = Vec::new();
        let summary_len = usize::try_from(footer_at - summary_start).unwrap_or(usize::MAX);
        let section = src.body(summary_start, summary_len, &mut buf).map_err(io)?;
        let Some((schemas, channels, counts, indexed)) = parse_summary(section) else {
            return Ok(false);
        };
        let found: BTreeSet<u64> = data.chunks.iter().map(|c| c.offset).collect();
        if found != indexed {
            return Ok(false);
        }
        // Trusted: commit, in the order the linear pass would note things.
        if let Some(profile) = data.profile
            && profile != "ros2"
        {
            self.note(
                path,
                None,
                NoteKind::NotRos2Profile,
                format!("profile is {profile:?}, not \"ros2\""),
            );
        }
        self.embedded_metadata.extend(data.embedded);
        let mut state = FileState {
            path,
            schemas,
            channels: HashMap::new(),
            warned_unknown: Vec::new(),
            keep_data: false,
        };
        let mut messages = 0;
        for ch in &channels {
            if state.channels.contains_key(&ch.id) {
                continue;
            }
            let usable = self.channel_usable(&state, ch, topics);
            if let Some((topic, _)) = &usable {
                let n = counts.get(&ch.id).copied().unwrap_or(0);
                if let Some(t) = topics.get_mut(&**topic) {
                    t.message_count += n;
                }
                messages += n;
            }
            // Defined before every message: the summary does not say where.
            state
                .channels
                .insert(ch.id, ChannelRec { usable, at: (0, 0) });
        }
        if let Some(index) = &mut self.index {
            index.messages += messages;
            index.from_summary += 1;
            index.records.extend(data.chunks);
            index.channels.push(state.channels);
        }
        Ok(true)
    }
}

/// The data section's records from the first after the magic to `end` (the summary
/// start), by their headers: chunks (place and earliest log time), the header's
/// profile, `rosbag2` metadata. `None` for anything the summary path does not take.
fn data_scan(src: &mut dyn Source, end: u64, file: usize) -> std::io::Result<Option<DataScan>> {
    let mut scan = DataScan {
        chunks: Vec::new(),
        profile: None,
        embedded: Vec::new(),
        data_end: None,
    };
    let mut pos = mcap::MAGIC.len() as u64;
    let mut record = 0u64;
    let mut head = [0u8; 9];
    let mut buf = Vec::new();
    while pos < end {
        if end - pos < 9 {
            return Ok(None);
        }
        src.read_at(pos, &mut head)?;
        let opcode = head[0];
        let Some(len) = u64_at(&head, 1).filter(|&l| l <= end - pos - 9) else {
            return Ok(None);
        };
        match opcode {
            op::CHUNK => {
                if len < 8 {
                    return Ok(None);
                }
                let mut start = [0u8; 8];
                src.read_at(pos + 9, &mut start)?;
                scan.chunks.push(RecordRef {
                    file,
                    offset: pos,
                    len,
                    record,
                    chunk: true,
                    start: u64::from_le_bytes(start),
                });
            }
            op::HEADER | op::METADATA => {
                let n = usize::try_from(len).unwrap_or(usize::MAX);
                let body = src.body(pos + 9, n, &mut buf)?;
                if check_lengths(opcode, body).is_err() {
                    return Ok(None);
                }
                match mcap::parse_record(opcode, body) {
                    Ok(Record::Header(h)) => scan.profile = Some(h.profile),
                    Ok(Record::Metadata(m)) => {
                        if m.name == "rosbag2"
                            && let Some(text) = m.metadata.get("serialized_metadata")
                        {
                            scan.embedded.push(text.clone());
                        }
                    }
                    _ => return Ok(None),
                }
            }
            op::DATA_END => {
                if len < 4 {
                    return Ok(None);
                }
                let mut crc = [0u8; 4];
                src.read_at(pos + 9, &mut crc)?;
                scan.data_end = Some((pos, u32::from_le_bytes(crc)));
            }
            // Loose schemas, channels and messages: the linear pass knows their order.
            op::SCHEMA | op::CHANNEL | op::MESSAGE | op::FOOTER => return Ok(None),
            _ => {}
        }
        pos += 9 + len;
        record += 1;
    }
    Ok(Some(scan))
}

type Summary = (
    HashMap<u16, SchemaRec>,
    Vec<mcap::records::Channel>,
    BTreeMap<u16, u64>,
    BTreeSet<u64>,
);

/// Schemas, channels, per-channel message counts and chunk offsets of a summary
/// section; `None` unless every record parses and the statistics are there.
fn parse_summary(section: &[u8]) -> Option<Summary> {
    let mut schemas = HashMap::new();
    let mut channels = Vec::new();
    let mut counts = None;
    let mut chunks = BTreeSet::new();
    let mut pos = 0usize;
    while pos < section.len() {
        let opcode = *section.get(pos)?;
        let len = usize::try_from(u64_at(section, pos + 1)?).ok()?;
        let body = section.get(pos + 9..pos.checked_add(9)?.checked_add(len)?)?;
        if matches!(
            opcode,
            op::SCHEMA | op::CHANNEL | op::STATISTICS | op::CHUNK_INDEX
        ) {
            check_lengths(opcode, body).ok()?;
            match mcap::parse_record(opcode, body).ok()? {
                Record::Schema { header, data } => {
                    schemas.entry(header.id).or_insert(SchemaRec {
                        name: header.name,
                        encoding: header.encoding,
                        data: data.into_owned(),
                    });
                }
                Record::Channel(ch) => channels.push(ch),
                Record::Statistics(s) => counts = Some(s.channel_message_counts),
                Record::ChunkIndex(c) => {
                    chunks.insert(c.chunk_start_offset);
                }
                _ => {}
            }
        }
        pos += 9 + len;
    }
    channels.sort_by_key(|c| c.id);
    Some((schemas, channels, counts?, chunks))
}
