//! The linear pass: a file read from its start record by record (no summary or index
//! needed), so a truncated file still yields every complete chunk before the damage.
//! Each chunk is decompressed and checked, its schemas and channels are taken in
//! file order, and its messages are kept (or, in index mode, their place) only once
//! the whole chunk has been read.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;

use mcap::records::{Record, op};

use super::records::{check_lengths, chunk_records};
use super::{
    BagMessage, BagReader, ChannelRec, FileState, NoteKind, RecordRef, SchemaRec, Source,
    TopicSummary,
};
use crate::io::bag::BagError;
use crate::io::msgs::normalize_type_name;

impl BagReader {
    #[allow(clippy::too_many_lines)]
    pub(super) fn read_file(
        &mut self,
        path: &Path,
        file_index: usize,
        src: &mut dyn Source,
        topics: &mut BTreeMap<String, TopicSummary>,
    ) -> Result<(), BagError> {
        let io = BagError::reading(path);
        let magic = mcap::MAGIC;
        let file_len = src.len();
        let mut head = [0u8; 9];
        let n = file_len.min(magic.len() as u64) as usize;
        src.read_at(0, &mut head[..n]).map_err(io)?;
        if n < magic.len() {
            if n > 0 && magic.starts_with(&head[..n]) {
                return Err(BagError::Truncated {
                    path: path.to_path_buf(),
                    offset: 0,
                    record: 0,
                    needed: magic.len() as u64,
                    available: n as u64,
                });
            }
            return Err(BagError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        if &head[..magic.len()] != magic {
            return Err(BagError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        let mut state = FileState {
            path,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            warned_unknown: Vec::new(),
            keep_data: self.index.is_none(),
        };
        let result = self.read_records(&mut state, file_index, src, topics);
        if let Some(index) = &mut self.index {
            index.channels.push(state.channels);
        }
        result
    }

    /// The records after the magic, up to the footer or the first damage.
    pub(super) fn read_records(
        &mut self,
        state: &mut FileState<'_>,
        file_index: usize,
        src: &mut dyn Source,
        topics: &mut BTreeMap<String, TopicSummary>,
    ) -> Result<(), BagError> {
        let path = state.path;
        let io = BagError::reading(path);
        let magic = mcap::MAGIC;
        let file_len = src.len();
        let mut head = [0u8; 9];
        let mut pos = magic.len() as u64;
        let mut record: u64 = 0;
        let mut buf = Vec::new();
        loop {
            let remaining = file_len - pos;
            if remaining < 9 {
                return Err(BagError::Truncated {
                    path: path.to_path_buf(),
                    offset: pos,
                    record,
                    needed: 9,
                    available: remaining,
                });
            }
            src.read_at(pos, &mut head).map_err(io)?;
            let opcode = head[0];
            let mut len_bytes = [0u8; 8];
            len_bytes.copy_from_slice(&head[1..9]);
            let len = u64::from_le_bytes(len_bytes);
            if len > remaining - 9 {
                return Err(BagError::Truncated {
                    path: path.to_path_buf(),
                    offset: pos,
                    record,
                    needed: len.saturating_add(9),
                    available: remaining,
                });
            }
            // len fits in the file; a record is read whole (at most the largest chunk)
            let body = src.body(pos + 9, len as usize, &mut buf).map_err(io)?;
            let corrupt = |what: String| BagError::Corrupt {
                path: path.to_path_buf(),
                offset: pos,
                record,
                opcode,
                what,
            };
            check_lengths(opcode, body).map_err(corrupt)?;
            let at = RecordRef {
                file: file_index,
                offset: pos,
                len,
                record,
                chunk: opcode == op::CHUNK,
                start: 0,
            };
            match opcode {
                op::HEADER => match mcap::parse_record(opcode, body) {
                    Ok(Record::Header(h)) => {
                        if h.profile != "ros2" {
                            self.note(
                                path,
                                None,
                                NoteKind::NotRos2Profile,
                                format!("profile is {:?}, not \"ros2\"", h.profile),
                            );
                        }
                    }
                    Ok(_) => {}
                    Err(e) => return Err(corrupt(format!("header: {e}"))),
                },
                op::FOOTER => {
                    let end = pos + 9 + len;
                    let available = file_len - end;
                    if available < magic.len() as u64 {
                        return Err(BagError::Truncated {
                            path: path.to_path_buf(),
                            offset: end,
                            record: record + 1,
                            needed: magic.len() as u64,
                            available,
                        });
                    }
                    let mut tail = [0u8; 8];
                    src.read_at(end, &mut tail).map_err(io)?;
                    if &tail[..] != magic {
                        return Err(corrupt("footer not followed by the MCAP magic".into()));
                    }
                    return Ok(());
                }
                op::SCHEMA | op::CHANNEL | op::MESSAGE => {
                    let mut pending = Vec::new();
                    self.handle_record(state, opcode, body, topics, &mut pending, (record, 0))
                        .map_err(corrupt)?;
                    self.commit(topics, pending, at);
                }
                op::CHUNK => {
                    let mut pending = Vec::new();
                    self.handle_chunk(state, body, topics, &mut pending, record)
                        .map_err(corrupt)?;
                    self.commit(topics, pending, at);
                }
                op::METADATA => match mcap::parse_record(opcode, body) {
                    Ok(Record::Metadata(m)) => {
                        if m.name == "rosbag2"
                            && let Some(text) = m.metadata.get("serialized_metadata")
                        {
                            self.embedded_metadata.push(text.clone());
                        }
                    }
                    Ok(_) => {}
                    Err(e) => return Err(corrupt(format!("metadata: {e}"))),
                },
                _ => {}
            }
            pos += 9 + len;
            record += 1;
        }
    }

    /// Keeps the messages of a record or chunk that was read whole, and counts them. A
    /// chunk damaged half way is dropped whole, counts included (they used to be
    /// counted as they were parsed, so a damaged chunk left counts without messages).
    /// In index mode the record's place is kept instead of its messages.
    pub(super) fn commit(
        &mut self,
        topics: &mut BTreeMap<String, TopicSummary>,
        pending: Vec<BagMessage>,
        mut at: RecordRef,
    ) {
        for m in &pending {
            if let Some(t) = topics.get_mut(&*m.topic) {
                t.message_count += 1;
            }
        }
        match &mut self.index {
            None => self.messages.extend(pending),
            Some(index) => {
                if let Some(start) = pending.iter().map(|m| m.log_time).min() {
                    at.start = start;
                    let end = pending.iter().map(|m| m.log_time).max();
                    index.last_log_time = index.last_log_time.max(end);
                    index.messages += pending.len() as u64;
                    index.records.push(at);
                }
            }
        }
    }

    pub(super) fn handle_chunk(
        &mut self,
        state: &mut FileState<'_>,
        body: &[u8],
        topics: &mut BTreeMap<String, TopicSummary>,
        pending: &mut Vec<BagMessage>,
        record: u64,
    ) -> Result<(), String> {
        chunk_records(body, |opcode, pos, inner| {
            if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                self.handle_record(state, opcode, inner, topics, pending, (record, pos as u64))
                    .map_err(|e| format!("at chunk offset {pos}: {e}"))?;
            }
            Ok(())
        })
    }

    pub(super) fn handle_record(
        &mut self,
        state: &mut FileState<'_>,
        opcode: u8,
        body: &[u8],
        topics: &mut BTreeMap<String, TopicSummary>,
        pending: &mut Vec<BagMessage>,
        at: (u64, u64),
    ) -> Result<(), String> {
        check_lengths(opcode, body)?;
        let rec = mcap::parse_record(opcode, body).map_err(|e| e.to_string())?;
        match rec {
            Record::Schema { header, data } => {
                state.schemas.entry(header.id).or_insert(SchemaRec {
                    name: header.name,
                    encoding: header.encoding,
                    data: data.into_owned(),
                });
            }
            Record::Channel(ch) => {
                if state.channels.contains_key(&ch.id) {
                    return Ok(());
                }
                let usable = self.channel_usable(state, &ch, topics);
                state.channels.insert(ch.id, ChannelRec { usable, at });
            }
            Record::Message { header, data } => match state.channels.get(&header.channel_id) {
                Some(ChannelRec {
                    usable: Some((topic, type_name)),
                    ..
                }) => {
                    pending.push(BagMessage {
                        topic: topic.clone(),
                        type_name: type_name.clone(),
                        log_time: header.log_time,
                        publish_time: header.publish_time,
                        sequence: header.sequence,
                        data: if state.keep_data {
                            data.into_owned()
                        } else {
                            Vec::new()
                        },
                    });
                }
                Some(ChannelRec { usable: None, .. }) => {}
                None => {
                    if !state.warned_unknown.contains(&header.channel_id) {
                        state.warned_unknown.push(header.channel_id);
                        let path = state.path.to_path_buf();
                        self.note(
                            &path,
                            None,
                            NoteKind::UnknownChannel,
                            format!(
                                "message(s) on undefined channel {} skipped",
                                header.channel_id
                            ),
                        );
                    }
                }
            },
            _ => {}
        }
        Ok(())
    }

    pub(super) fn channel_usable(
        &mut self,
        state: &FileState<'_>,
        ch: &mcap::records::Channel,
        topics: &mut BTreeMap<String, TopicSummary>,
    ) -> Option<(Arc<str>, Arc<str>)> {
        let path = state.path.to_path_buf();
        let skip = |reader: &mut Self, why: String| {
            reader.skipped_topics.push(ch.topic.clone());
            reader.note(&path, Some(&ch.topic), NoteKind::ChannelSkipped, why);
            None
        };
        if ch.message_encoding != "cdr" {
            return skip(
                self,
                format!(
                    "message encoding {:?} is not cdr; skipped",
                    ch.message_encoding
                ),
            );
        }
        let Some(schema) = state.schemas.get(&ch.schema_id) else {
            return skip(
                self,
                format!("schema {} is not defined; channel skipped", ch.schema_id),
            );
        };
        if schema.encoding != "ros2msg" {
            return skip(
                self,
                format!(
                    "schema encoding {:?} is not ros2msg (only .msg text is supported); skipped",
                    schema.encoding
                ),
            );
        }
        if schema.name.contains("/srv/")
            || schema.name.contains("/action/")
            || ch.topic.ends_with("/_service_event")
        {
            return skip(
                self,
                format!("service/action channel ({}); skipped", schema.name),
            );
        }
        let type_name = normalize_type_name(&schema.name);
        if type_name.split('/').count() != 3 {
            return skip(
                self,
                format!("type name {:?} is not pkg/msg/Type", schema.name),
            );
        }
        if type_name != schema.name {
            self.note(
                &path,
                Some(&ch.topic),
                NoteKind::TypeNameNormalized,
                format!("old-style type name {} read as {type_name}", schema.name),
            );
        }
        let entry = topics
            .entry(ch.topic.clone())
            .or_insert_with(|| TopicSummary {
                name: ch.topic.clone(),
                type_name: type_name.clone(),
                message_count: 0,
                schema_text: String::from_utf8_lossy(&schema.data).into_owned(),
                offered_qos_profiles: ch
                    .metadata
                    .get("offered_qos_profiles")
                    .cloned()
                    .unwrap_or_default(),
                type_hash: ch
                    .metadata
                    .get("topic_type_hash")
                    .cloned()
                    .unwrap_or_default(),
            });
        if entry.type_name != type_name {
            let first = entry.type_name.clone();
            return skip(
                self,
                format!("type {type_name} differs from {first} seen before on the topic"),
            );
        }
        Some((Arc::from(ch.topic.as_str()), Arc::from(type_name.as_str())))
    }
}
