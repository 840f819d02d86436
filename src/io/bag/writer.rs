//! Bag writer.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::error::BagError;
use super::metadata::{BagMetadata, FileInfo, TopicInfo};
use super::qos::{Qos, qos_channel_metadata};
use super::{DEFAULT_ROS_DISTRO, metadata_version, since};
use crate::io::msgs::{self, RosMsg};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// Uncompressed chunks.
    None,
    /// LZ4 frames.
    Lz4,
    /// Zstandard (rosbag2's default for MCAP).
    #[default]
    Zstd,
}

/// On-disk layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Layout {
    /// A single `.mcap` file at the given path.
    Bare,
    /// A rosbag2 directory `OUT/` with `OUT/OUT_0.mcap` and `OUT/metadata.yaml`.
    #[default]
    Rosbag2Dir,
}

/// Writer options.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Options {
    /// Chunk compression.
    pub compression: Compression,
    /// Layout.
    pub layout: Layout,
    /// `ros_distro` / `ROS_DISTRO` written.
    pub ros_distro: String,
    /// Target uncompressed chunk size in bytes (`None`: the mcap crate's default).
    pub chunk_size: Option<u64>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            layout: Layout::Rosbag2Dir,
            ros_distro: DEFAULT_ROS_DISTRO.to_string(),
            chunk_size: None,
        }
    }
}

/// A topic handed out by [`BagWriter::add_topic`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct TopicId(u16);

/// What a finished bag holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The `.mcap` file written.
    pub mcap_path: PathBuf,
    /// The bag directory (for [`Layout::Rosbag2Dir`]).
    pub dir: Option<PathBuf>,
    /// The metadata written (to `metadata.yaml` and the `rosbag2` record).
    pub metadata: BagMetadata,
}

enum QosSpec<'a> {
    Profiles(&'a [Qos]),
    Text(&'a str),
}

struct Topic {
    info: TopicInfo,
    channel_id: u16,
    sequence: u32,
}

/// Writes an MCAP bag in rosbag2's conventions.
pub struct BagWriter {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    mcap_path: PathBuf,
    dir: Option<PathBuf>,
    options: Options,
    topics: Vec<Topic>,
    start: Option<u64>,
    end: u64,
    count: u64,
}

impl BagWriter {
    /// Creates a bag: for [`Layout::Bare`] the file `path`; for [`Layout::Rosbag2Dir`] the
    /// directory `path` (which must not exist) holding `<name>_0.mcap`.
    ///
    /// # Errors
    /// [`BagError::Exists`] if a directory output exists, [`BagError::Io`] if it cannot be
    /// created, [`BagError::Write`] if the MCAP header cannot be written.
    pub fn create(path: impl AsRef<Path>, options: Options) -> Result<Self, BagError> {
        let path = path.as_ref();
        let (mcap_path, dir) = match options.layout {
            Layout::Bare => (path.to_path_buf(), None),
            Layout::Rosbag2Dir => {
                if path.exists() {
                    return Err(BagError::Exists {
                        path: path.to_path_buf(),
                    });
                }
                std::fs::create_dir_all(path).map_err(|source| BagError::Io {
                    path: path.to_path_buf(),
                    what: "creating bag directory",
                    source,
                })?;
                let name = path
                    .file_name()
                    .map_or_else(|| "bag".into(), |n| n.to_string_lossy().into_owned());
                (
                    path.join(format!("{name}_0.mcap")),
                    Some(path.to_path_buf()),
                )
            }
        };
        let file = File::create(&mcap_path).map_err(|source| BagError::Io {
            path: mcap_path.clone(),
            what: "creating MCAP file",
            source,
        })?;
        let compression = match options.compression {
            Compression::None => None,
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::Zstd => Some(mcap::Compression::Zstd),
        };
        let mut write_options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(format!("ins-health {}", env!("CARGO_PKG_VERSION")))
            .compression(compression)
            // Single-threaded zstd: the same bytes on every machine whatever its core
            // count (replay is byte-deterministic), and no worker threads on a node.
            .compression_threads(0)
            // zstd's fastest positive level, as rosbag2's `zstd_fast` preset: replaying
            // a flight copies its inputs into the output, and at the default level (3)
            // compressing them cost more than the estimation (an 8 h strapdown bag:
            // 6 s of 17); level 1 halves that for files some 10 % larger.
            .compression_level(1);
        if options.chunk_size.is_some() {
            write_options = write_options.chunk_size(options.chunk_size);
        }
        let writer = write_options
            .create(BufWriter::new(file))
            .map_err(|source| BagError::Write {
                path: mcap_path.clone(),
                source,
            })?;
        Ok(Self {
            writer: Some(writer),
            mcap_path,
            dir,
            options,
            topics: Vec::new(),
            start: None,
            end: 0,
            count: 0,
        })
    }

    fn err(&self, source: mcap::McapError) -> BagError {
        BagError::Write {
            path: self.mcap_path.clone(),
            source,
        }
    }

    /// Adds a topic with its full type name, `ros2msg` schema text and offered QoS. The type
    /// hash is computed when the type is known to [`crate::io::msgs`], else left empty. Adding the
    /// same topic and type again returns the same id.
    ///
    /// # Errors
    /// [`BagError::TopicConflict`] for the same topic with another type, [`BagError::Write`]
    /// if the MCAP library refuses the schema or channel.
    pub fn add_topic(
        &mut self,
        name: &str,
        type_name: &str,
        schema_text: &str,
        qos: &[Qos],
    ) -> Result<TopicId, BagError> {
        let hash = msgs::type_hash(type_name).unwrap_or_default();
        self.add_topic_with_hash(name, type_name, schema_text, qos, &hash)
    }

    /// [`Self::add_topic`] with an explicit type hash (`RIHS01_…` or empty).
    ///
    /// # Errors
    /// As [`Self::add_topic`].
    pub fn add_topic_with_hash(
        &mut self,
        name: &str,
        type_name: &str,
        schema_text: &str,
        qos: &[Qos],
        type_hash: &str,
    ) -> Result<TopicId, BagError> {
        self.add_topic_inner(
            name,
            type_name,
            schema_text,
            QosSpec::Profiles(qos),
            type_hash,
        )
    }

    /// Adds a topic as another bag recorded it (a [`BagReader`](super::BagReader)'s
    /// summary): name, type, schema and hash, and the `offered_qos_profiles` text
    /// written back unchanged.
    ///
    /// # Errors
    /// As [`Self::add_topic`].
    pub fn copy_topic(&mut self, t: &super::TopicSummary) -> Result<TopicId, BagError> {
        self.add_topic_inner(
            &t.name,
            &t.type_name,
            &t.schema_text,
            QosSpec::Text(&t.offered_qos_profiles),
            &t.type_hash,
        )
    }

    fn add_topic_inner(
        &mut self,
        name: &str,
        type_name: &str,
        schema_text: &str,
        qos: QosSpec<'_>,
        type_hash: &str,
    ) -> Result<TopicId, BagError> {
        if let Some((i, t)) = self
            .topics
            .iter()
            .enumerate()
            .find(|(_, t)| t.info.name == name)
        {
            if t.info.type_name == type_name {
                return Ok(TopicId(u16::try_from(i).unwrap_or(u16::MAX)));
            }
            return Err(BagError::TopicConflict {
                path: self.mcap_path.clone(),
                topic: name.to_string(),
                first: t.info.type_name.clone(),
                second: type_name.to_string(),
            });
        }
        let Some(writer) = self.writer.as_mut() else {
            return Err(self.err(mcap::McapError::AttemptedWriteAfterFailure));
        };
        let schema_id = writer
            .add_schema(type_name, "ros2msg", schema_text.as_bytes())
            .map_err(|e| BagError::Write {
                path: self.mcap_path.clone(),
                source: e,
            })?;
        let mut metadata = BTreeMap::new();
        let version = metadata_version(&self.options.ros_distro);
        let (profiles, qos_text) = match qos {
            QosSpec::Profiles(q) => (q.to_vec(), qos_channel_metadata(q, version)),
            QosSpec::Text(t) => (Vec::new(), t.to_string()),
        };
        metadata.insert("offered_qos_profiles".to_string(), qos_text.clone());
        // Type hashes arrived with Iron: Humble's storage writes none.
        let type_hash = if version >= since::TYPE_HASH {
            metadata.insert("topic_type_hash".to_string(), type_hash.to_string());
            type_hash
        } else {
            ""
        };
        let channel_id = writer
            .add_channel(schema_id, name, "cdr", &metadata)
            .map_err(|e| BagError::Write {
                path: self.mcap_path.clone(),
                source: e,
            })?;
        let id = u16::try_from(self.topics.len())
            .map_err(|_| self.err(mcap::McapError::TooManyChannels))?;
        self.topics.push(Topic {
            info: TopicInfo {
                name: name.to_string(),
                type_name: type_name.to_string(),
                serialization_format: "cdr".to_string(),
                offered_qos_text: if profiles.is_empty() {
                    qos_text
                } else {
                    String::new()
                },
                offered_qos_profiles: profiles,
                type_description_hash: type_hash.to_string(),
                message_count: 0,
            },
            channel_id,
            sequence: 0,
        });
        Ok(TopicId(id))
    }

    /// Adds a topic of a known message type (schema text and hash built from its
    /// definitions).
    ///
    /// # Errors
    /// As [`Self::add_topic`].
    pub fn add_topic_for<T: RosMsg>(
        &mut self,
        name: &str,
        qos: &[Qos],
    ) -> Result<TopicId, BagError> {
        // Every type implementing RosMsg in this crate has its dependencies registered.
        let schema = msgs::schema_text(T::TYPE_NAME).unwrap_or_else(|_| T::DEFINITION.to_string());
        self.add_topic(name, T::TYPE_NAME, &schema, qos)
    }

    /// Writes one CDR-encoded message (with its encapsulation header).
    ///
    /// # Errors
    /// [`BagError::UnknownTopic`] for an id not from this writer, [`BagError::Write`] on an
    /// I/O or MCAP error.
    pub fn write(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        publish_time_ns: u64,
        cdr: &[u8],
    ) -> Result<(), BagError> {
        // The path is cloned only for an error: this runs once per message.
        let path = &self.mcap_path;
        let Some(t) = self.topics.get_mut(usize::from(topic.0)) else {
            return Err(BagError::UnknownTopic {
                path: path.clone(),
                id: topic.0,
            });
        };
        let Some(writer) = self.writer.as_mut() else {
            return Err(BagError::Write {
                path: path.clone(),
                source: mcap::McapError::AttemptedWriteAfterFailure,
            });
        };
        let header = mcap::records::MessageHeader {
            channel_id: t.channel_id,
            sequence: t.sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        writer
            .write_to_known_channel(&header, cdr)
            .map_err(|source| BagError::Write {
                path: path.clone(),
                source,
            })?;
        t.sequence = t.sequence.wrapping_add(1);
        t.info.message_count += 1;
        self.count += 1;
        self.start = Some(self.start.map_or(log_time_ns, |s| s.min(log_time_ns)));
        self.end = self.end.max(log_time_ns);
        Ok(())
    }

    /// Encodes `msg` as CDR and writes it.
    ///
    /// # Errors
    /// [`BagError::Encode`] if encoding fails, else as [`Self::write`].
    pub fn write_msg<T: RosMsg>(
        &mut self,
        topic: TopicId,
        log_time_ns: u64,
        publish_time_ns: u64,
        msg: &T,
    ) -> Result<(), BagError> {
        let bytes = msgs::encode_cdr(msg).map_err(|source| BagError::Encode {
            path: self.mcap_path.clone(),
            topic: self
                .topics
                .get(usize::from(topic.0))
                .map(|t| t.info.name.clone())
                .unwrap_or_default(),
            source,
        })?;
        self.write(topic, log_time_ns, publish_time_ns, &bytes)
    }

    fn metadata(&self) -> BagMetadata {
        let file_name = self
            .mcap_path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let (start, duration) = match self.start {
            Some(s) => (s, self.end - s),
            None => (i64::MAX.unsigned_abs(), 0),
        };
        BagMetadata {
            version: metadata_version(&self.options.ros_distro),
            storage_identifier: "mcap".to_string(),
            duration_ns: duration,
            starting_time_ns: start,
            message_count: self.count,
            topics: self.topics.iter().map(|t| t.info.clone()).collect(),
            relative_file_paths: vec![file_name.clone()],
            files: vec![FileInfo {
                path: file_name,
                starting_time_ns: start,
                duration_ns: duration,
                message_count: self.count,
            }],
            ros_distro: self.options.ros_distro.clone(),
        }
    }

    /// Ends the current chunk (if any) and flushes it to the file, so that a process
    /// killed afterwards leaves everything written so far readable
    /// ([`super::BagReader::open_recover`]).
    ///
    /// # Errors
    /// [`BagError::Write`].
    pub fn flush(&mut self) -> Result<(), BagError> {
        let path = self.mcap_path.clone();
        match self.writer.as_mut() {
            Some(w) => w.flush().map_err(|source| BagError::Write { path, source }),
            None => Err(BagError::Write {
                path,
                source: mcap::McapError::AttemptedWriteAfterFailure,
            }),
        }
    }

    /// Writes the `rosbag2` metadata record and the summary, closes the file and, for a
    /// directory bag, writes `metadata.yaml`.
    ///
    /// # Errors
    /// [`BagError::Write`] or [`BagError::Io`].
    pub fn finish(mut self) -> Result<Summary, BagError> {
        let metadata = self.metadata();
        let Some(mut writer) = self.writer.take() else {
            return Err(self.err(mcap::McapError::AttemptedWriteAfterFailure));
        };
        let mut record = BTreeMap::new();
        record.insert("serialized_metadata".to_string(), metadata.body_yaml(""));
        record.insert("ROS_DISTRO".to_string(), self.options.ros_distro.clone());
        writer
            .write_metadata(&mcap::records::Metadata {
                name: "rosbag2".to_string(),
                metadata: record,
            })
            .map_err(|e| self.err(e))?;
        writer.finish().map_err(|e| self.err(e))?;
        let mut inner = writer.into_inner();
        std::io::Write::flush(&mut inner).map_err(|source| BagError::Io {
            path: self.mcap_path.clone(),
            what: "flushing MCAP file",
            source,
        })?;
        if let Some(dir) = &self.dir {
            let path = dir.join("metadata.yaml");
            std::fs::write(&path, metadata.to_yaml()).map_err(|source| BagError::Io {
                path: path.clone(),
                what: "writing metadata.yaml",
                source,
            })?;
        }
        Ok(Summary {
            mcap_path: self.mcap_path.clone(),
            dir: self.dir.clone(),
            metadata,
        })
    }
}
