//! Errors of bag writing and reading.

use std::path::{Path, PathBuf};

/// Errors of [`super::BagWriter`] and [`super::BagReader`]. Each names the file and, where
/// it applies, the byte offset in the file and the record index.
#[derive(Debug, thiserror::Error)]
pub enum BagError {
    /// A file system operation failed.
    #[error("{path}: {what}: {source}")]
    Io {
        /// File or directory.
        path: PathBuf,
        /// What was being done.
        what: &'static str,
        /// Cause.
        source: std::io::Error,
    },
    /// The output exists already.
    #[error("{path}: already exists")]
    Exists {
        /// Path.
        path: PathBuf,
    },
    /// The file does not start with the MCAP magic.
    #[error("{path}: not an MCAP file (bad magic at offset 0)")]
    NotMcap {
        /// File.
        path: PathBuf,
    },
    /// The file ends inside a record.
    #[error(
        "{path}: truncated: record #{record} at byte offset {offset} needs {}, {available} left",
        needed_text(*needed)
    )]
    Truncated {
        /// File.
        path: PathBuf,
        /// Byte offset of the record's opcode.
        offset: u64,
        /// Index of the record in the data section (0 = header).
        record: u64,
        /// Bytes the record needs (opcode, length, body).
        needed: u64,
        /// Bytes left in the file.
        available: u64,
    },
    /// A record or chunk is malformed.
    #[error(
        "{path}: corrupt record #{record} (opcode {opcode:#04x}) at byte offset {offset}: {what}"
    )]
    Corrupt {
        /// File.
        path: PathBuf,
        /// Byte offset of the record (of the enclosing chunk record for chunk contents).
        offset: u64,
        /// Index of the record in the data section.
        record: u64,
        /// Opcode of the record.
        opcode: u8,
        /// What is wrong.
        what: String,
    },
    /// A directory holds no `.mcap` file.
    #[error("{path}: no .mcap file found")]
    NoMcapFiles {
        /// Directory.
        path: PathBuf,
    },
    /// The MCAP library failed while writing.
    #[error("{path}: MCAP write failed: {source}")]
    Write {
        /// File.
        path: PathBuf,
        /// Cause.
        source: mcap::McapError,
    },
    /// A message names a topic id this writer did not hand out.
    #[error("{path}: unknown topic id {id}")]
    UnknownTopic {
        /// File.
        path: PathBuf,
        /// Topic id.
        id: u16,
    },
    /// A topic was added twice with different types.
    #[error("{path}: topic {topic} added twice (types {first} and {second})")]
    TopicConflict {
        /// File.
        path: PathBuf,
        /// Topic name.
        topic: String,
        /// First type.
        first: String,
        /// Second type.
        second: String,
    },
    /// A message could not be encoded.
    #[error("{path}: topic {topic}: {source}")]
    Encode {
        /// File.
        path: PathBuf,
        /// Topic name.
        topic: String,
        /// Cause.
        source: crate::io::msgs::CdrError,
    },
}

impl BagError {
    /// The [`BagError::Io`] of a failed read of the MCAP file `path`, for `map_err`.
    pub(super) fn reading(path: &Path) -> impl Fn(std::io::Error) -> BagError + Copy + '_ {
        move |source| BagError::Io {
            path: path.to_path_buf(),
            what: "reading MCAP file",
            source,
        }
    }
}

/// A record's length as a reader wants to see it: the mcap writer streams a chunk and
/// fills in its length when the chunk closes, so a chunk torn by a kill says "all bytes".
fn needed_text(needed: u64) -> String {
    if needed >= u64::MAX - 9 {
        "its length, never filled in (a chunk still being written when the file stopped)"
            .to_string()
    } else {
        format!("{needed} bytes")
    }
}
