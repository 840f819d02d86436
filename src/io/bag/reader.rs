//! Bag reader: a bare `.mcap` file or a rosbag2 directory, read from the start record by
//! record (no summary or index needed: `linear.rs`), so a truncated file still yields
//! every complete chunk before the damage. The file is read a record at a time, never
//! whole.
//!
//! [`BagReader`] keeps the messages in memory. In index mode it keeps their places
//! instead (for [`super::BagStream`]), and takes them from a file's summary where the
//! file has one that can be trusted (`summary.rs`).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::error::BagError;
use super::metadata::BagMetadata;
use super::source::{FileSource, Source};

mod linear;
mod records;
mod summary;

use crate::io::msgs::normalize_type_name;
pub(super) use records::{check_lengths, chunk_records};

/// Largest uncompressed chunk accepted (bags here are tens of MB).
const MAX_CHUNK: u64 = 1 << 30;

/// One message, in log-time order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BagMessage {
    /// Topic name.
    pub topic: Arc<str>,
    /// Full type name (`pkg/msg/Type`, normalised).
    pub type_name: Arc<str>,
    /// Log time (ns since epoch).
    pub log_time: u64,
    /// Publish time (ns since epoch).
    pub publish_time: u64,
    /// Sequence number of the MCAP message record.
    pub sequence: u32,
    /// CDR payload with its encapsulation header.
    pub data: Vec<u8>,
}

/// A topic found in the bag.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicSummary {
    /// Topic name.
    pub name: String,
    /// Full type name (`pkg/msg/Type`, normalised).
    pub type_name: String,
    /// Messages read.
    pub message_count: u64,
    /// The `ros2msg` schema text.
    pub schema_text: String,
    /// `offered_qos_profiles` channel metadata (YAML text).
    pub offered_qos_profiles: String,
    /// `topic_type_hash` channel metadata (may be empty).
    pub type_hash: String,
}

/// Kind of a [`ReadNote`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoteKind {
    /// A directory has no `metadata.yaml`.
    MetadataMissing,
    /// `metadata.yaml` could not be parsed.
    MetadataUnreadable,
    /// `metadata.yaml` disagrees with the MCAP content (topics, types, counts, files).
    MetadataMismatch,
    /// An old-style type name `pkg/Type` was normalised to `pkg/msg/Type`.
    TypeNameNormalized,
    /// A channel was skipped (service events, unknown schema or message encoding, no
    /// schema).
    ChannelSkipped,
    /// A message referenced a channel that was never defined; skipped.
    UnknownChannel,
    /// The header's profile is not `ros2`.
    NotRos2Profile,
}

/// Something the reader skipped or normalised, and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadNote {
    /// File concerned.
    pub file: PathBuf,
    /// Topic concerned, if any.
    pub topic: Option<String>,
    /// Kind.
    pub kind: NoteKind,
    /// Human-readable explanation.
    pub message: String,
}

impl std::fmt::Display for ReadNote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: ", self.file.display())?;
        if let Some(t) = &self.topic {
            write!(f, "{t}: ")?;
        }
        f.write_str(&self.message)
    }
}

/// A bag read into memory.
#[derive(Debug, Default)]
pub struct BagReader {
    files: Vec<PathBuf>,
    topics: Vec<TopicSummary>,
    messages: Vec<BagMessage>,
    notes: Vec<ReadNote>,
    pub(super) damage: Vec<BagError>,
    metadata: Option<BagMetadata>,
    embedded_metadata: Vec<String>,
    skipped_topics: Vec<String>,
    /// In index mode (the streaming reader's first pass): where the kept messages
    /// are, instead of the messages.
    pub(super) index: Option<Index>,
}

/// Where the messages of a bag are, for [`super::BagStream`]: one entry per record
/// kept whole (a chunk, or a loose message record), and each file's channels.
#[derive(Debug, Default)]
pub(super) struct Index {
    /// Kept records, in file order (files in order).
    pub(super) records: Vec<RecordRef>,
    /// Per file, its channels as the first pass found them.
    pub(super) channels: Vec<HashMap<u16, ChannelRec>>,
    /// Messages kept.
    pub(super) messages: u64,
    /// The largest log time among them.
    pub(super) last_log_time: Option<u64>,
    /// Files whose places came from their summary.
    pub(super) from_summary: usize,
}

/// A record whose messages were kept.
#[derive(Debug, Clone, Copy)]
pub(super) struct RecordRef {
    /// Index of the file in [`BagReader::files`].
    pub(super) file: usize,
    /// Byte offset of the record's opcode.
    pub(super) offset: u64,
    /// Record body length.
    pub(super) len: u64,
    /// Index of the record in the file's data section.
    pub(super) record: u64,
    /// A chunk (else one loose message record).
    pub(super) chunk: bool,
    /// Earliest log time of its messages.
    pub(super) start: u64,
}

struct SchemaRec {
    name: String,
    encoding: String,
    data: Vec<u8>,
}

#[derive(Debug, Clone)]
pub(super) struct ChannelRec {
    /// `None` when the channel is skipped.
    pub(super) usable: Option<(Arc<str>, Arc<str>)>,
    /// Where it was defined: record index, offset inside the chunk (0 outside one).
    /// A message before that position does not see it.
    pub(super) at: (u64, u64),
}

struct FileState<'a> {
    path: &'a Path,
    schemas: HashMap<u16, SchemaRec>,
    channels: HashMap<u16, ChannelRec>,
    warned_unknown: Vec<u16>,
    /// Copy message payloads (not in index mode: only counts and times are needed).
    keep_data: bool,
}

impl BagReader {
    /// Opens a bag and fails on any damage (truncation, corrupt record).
    ///
    /// # Errors
    /// The first [`BagError`] met; see also [`Self::open_recover`].
    pub fn open(path: impl AsRef<Path>) -> Result<Self, BagError> {
        let mut reader = Self::open_recover(path)?;
        if reader.damage.is_empty() {
            Ok(reader)
        } else {
            Err(reader.damage.remove(0))
        }
    }

    /// Opens a bag and keeps what is readable: messages of every complete chunk (and loose
    /// message record) before damage in a file. The damage is listed in [`Self::damage`].
    ///
    /// # Errors
    /// [`BagError::Io`] if a file cannot be read, [`BagError::NotMcap`] for a file that is
    /// not MCAP, [`BagError::NoMcapFiles`] for a directory without `.mcap` files.
    pub fn open_recover(path: impl AsRef<Path>) -> Result<Self, BagError> {
        Self::open_with(path.as_ref(), None)
    }

    /// [`Self::open_recover`] in index mode: the messages' places instead of the
    /// messages (for [`super::BagStream`]).
    pub(super) fn open_index(path: &Path) -> Result<Self, BagError> {
        Self::open_with(path, Some(Index::default()))
    }

    fn open_with(path: &Path, index: Option<Index>) -> Result<Self, BagError> {
        let mut reader = Self {
            index,
            ..Self::default()
        };
        if path.is_dir() {
            reader.files = reader.find_files(path)?;
        } else {
            reader.files = vec![path.to_path_buf()];
        }
        let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
        for (k, file) in reader.files.clone().into_iter().enumerate() {
            let mut src = FileSource::open(&file)?;
            // The streaming reader's first pass takes a file's summary where it has one
            // that can be trusted (nothing decompressed), else reads it linearly.
            if reader.index.is_some()
                && reader.read_file_summary(&file, k, &mut src, &mut topics)?
            {
                continue;
            }
            if let Err(e) = reader.read_file(&file, k, &mut src, &mut topics) {
                if matches!(e, BagError::NotMcap { .. }) {
                    return Err(e);
                }
                reader.damage.push(e);
            }
        }
        reader.topics = topics.into_values().collect();
        reader.messages.sort_by_key(|m| m.log_time);
        reader.check_metadata();
        Ok(reader)
    }

    /// Reads one MCAP file held in memory, keeping what is readable (as
    /// [`Self::open_recover`] does for a file): `label` names it in notes and errors.
    ///
    /// # Errors
    /// [`BagError::NotMcap`] for bytes that are not MCAP; other damage is listed in
    /// [`Self::damage`].
    pub fn from_bytes(bytes: &[u8], label: impl AsRef<Path>) -> Result<Self, BagError> {
        Self::from_bytes_with(bytes, label.as_ref(), None)
    }

    /// [`Self::from_bytes`] in index mode (for [`super::BagStream::from_bytes`]).
    pub(super) fn from_bytes_index(bytes: &[u8], label: &Path) -> Result<Self, BagError> {
        Self::from_bytes_with(bytes, label, Some(Index::default()))
    }

    fn from_bytes_with(bytes: &[u8], file: &Path, index: Option<Index>) -> Result<Self, BagError> {
        let mut reader = Self {
            files: vec![file.to_path_buf()],
            index,
            ..Self::default()
        };
        let mut topics: BTreeMap<String, TopicSummary> = BTreeMap::new();
        let summary = reader.index.is_some()
            && reader.read_file_summary(file, 0, &mut &bytes[..], &mut topics)?;
        if !summary && let Err(e) = reader.read_file(file, 0, &mut &bytes[..], &mut topics) {
            if matches!(e, BagError::NotMcap { .. }) {
                return Err(e);
            }
            reader.damage.push(e);
        }
        reader.topics = topics.into_values().collect();
        reader.messages.sort_by_key(|m| m.log_time);
        Ok(reader)
    }

    fn note(&mut self, file: &Path, topic: Option<&str>, kind: NoteKind, message: String) {
        self.notes.push(ReadNote {
            file: file.to_path_buf(),
            topic: topic.map(str::to_string),
            kind,
            message,
        });
    }

    fn find_files(&mut self, dir: &Path) -> Result<Vec<PathBuf>, BagError> {
        let meta_path = dir.join("metadata.yaml");
        let mut files = Vec::new();
        if meta_path.is_file() {
            let text = std::fs::read_to_string(&meta_path).map_err(|source| BagError::Io {
                path: meta_path.clone(),
                what: "reading metadata.yaml",
                source,
            })?;
            match BagMetadata::parse(&text) {
                Ok(meta) => {
                    for rel in &meta.relative_file_paths {
                        let p = dir.join(rel);
                        if p.is_file() {
                            files.push(p);
                        } else {
                            self.note(
                                &meta_path,
                                None,
                                NoteKind::MetadataMismatch,
                                format!("listed file {rel} does not exist"),
                            );
                        }
                    }
                    self.metadata = Some(meta);
                }
                Err(e) => self.note(
                    &meta_path,
                    None,
                    NoteKind::MetadataUnreadable,
                    format!("cannot parse metadata.yaml ({e}); reading the .mcap files found"),
                ),
            }
        } else {
            self.note(
                dir,
                None,
                NoteKind::MetadataMissing,
                "no metadata.yaml; reading the .mcap files found".to_string(),
            );
        }
        if files.is_empty() {
            let entries = std::fs::read_dir(dir).map_err(|source| BagError::Io {
                path: dir.to_path_buf(),
                what: "listing bag directory",
                source,
            })?;
            let mut found: Vec<PathBuf> = entries
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "mcap") && p.is_file())
                .collect();
            found.sort();
            if self.metadata.is_some() && !found.is_empty() {
                self.note(
                    &meta_path,
                    None,
                    NoteKind::MetadataMismatch,
                    "metadata.yaml names no existing file; reading the .mcap files found"
                        .to_string(),
                );
            }
            files = found;
        }
        if files.is_empty() {
            return Err(BagError::NoMcapFiles {
                path: dir.to_path_buf(),
            });
        }
        Ok(files)
    }

    fn check_metadata(&mut self) {
        let Some(meta) = self.metadata.clone() else {
            return;
        };
        let file = self
            .files
            .first()
            .and_then(|f| f.parent())
            .map_or_else(PathBuf::new, |d| d.join("metadata.yaml"));
        for t in &meta.topics {
            if self.skipped_topics.contains(&t.name) {
                continue;
            }
            let found = self.topics.iter().find(|s| s.name == t.name);
            let msg = match found {
                None if t.message_count > 0 => Some(format!(
                    "lists {} message(s) of {} but the MCAP has none readable",
                    t.message_count, t.type_name
                )),
                Some(s) if normalize_type_name(&t.type_name) != s.type_name => Some(format!(
                    "type {} in metadata.yaml, {} in the MCAP",
                    t.type_name, s.type_name
                )),
                Some(s) if s.message_count != t.message_count => Some(format!(
                    "{} message(s) in metadata.yaml, {} read",
                    t.message_count, s.message_count
                )),
                _ => None,
            };
            if let Some(msg) = msg {
                self.note(&file, Some(&t.name), NoteKind::MetadataMismatch, msg);
            }
        }
        for s in self.topics.clone() {
            if !meta.topics.iter().any(|t| t.name == s.name) {
                self.note(
                    &file,
                    Some(&s.name),
                    NoteKind::MetadataMismatch,
                    "topic is in the MCAP but not in metadata.yaml".to_string(),
                );
            }
        }
    }

    /// The `.mcap` files read.
    #[must_use]
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    /// Topics with readable messages' counts, sorted by name.
    #[must_use]
    pub fn topics(&self) -> &[TopicSummary] {
        &self.topics
    }

    /// The topic named `name`.
    #[must_use]
    pub fn topic(&self, name: &str) -> Option<&TopicSummary> {
        self.topics.iter().find(|t| t.name == name)
    }

    /// Messages in log-time order (file order among equal times).
    #[must_use]
    pub fn messages(&self) -> &[BagMessage] {
        &self.messages
    }

    /// Takes the messages.
    #[must_use]
    pub fn into_messages(self) -> Vec<BagMessage> {
        self.messages
    }

    /// What was skipped or normalised.
    #[must_use]
    pub fn notes(&self) -> &[ReadNote] {
        &self.notes
    }

    /// Damage met (empty for an intact bag); only [`Self::open_recover`] returns a reader
    /// with damage.
    #[must_use]
    pub fn damage(&self) -> &[BagError] {
        &self.damage
    }

    /// The parsed `metadata.yaml` of a directory bag.
    #[must_use]
    pub fn metadata(&self) -> Option<&BagMetadata> {
        self.metadata.as_ref()
    }

    /// `serialized_metadata` texts of the MCAP `rosbag2` metadata records.
    #[must_use]
    pub fn embedded_metadata(&self) -> &[String] {
        &self.embedded_metadata
    }
}
