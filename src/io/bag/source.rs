//! Where the bag reader takes its bytes from: a file read record by record (positional
//! reads, so memory holds one record at a time, never the file), or bytes in memory.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::error::BagError;

/// Random access to an MCAP file's bytes.
pub(super) trait Source {
    /// Length in bytes.
    fn len(&self) -> u64;
    /// Fills `buf` from `offset`.
    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()>;
    /// `len` bytes from `offset`, read into `buf` (reused) or borrowed.
    fn body<'a>(
        &'a mut self,
        offset: u64,
        len: usize,
        buf: &'a mut Vec<u8>,
    ) -> std::io::Result<&'a [u8]> {
        buf.resize(len, 0);
        self.read_at(offset, buf)?;
        Ok(&buf[..])
    }
}

/// `len` bytes of `bytes` from `offset`, borrowed; `UnexpectedEof` past the end.
fn slice_at(bytes: &[u8], offset: u64, len: usize) -> std::io::Result<&[u8]> {
    let start = usize::try_from(offset).map_err(std::io::Error::other)?;
    bytes
        .get(start..start.saturating_add(len))
        .ok_or_else(|| std::io::Error::from(std::io::ErrorKind::UnexpectedEof))
}

impl Source for &[u8] {
    fn len(&self) -> u64 {
        <[u8]>::len(self) as u64
    }

    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        buf.copy_from_slice(slice_at(self, offset, buf.len())?);
        Ok(())
    }

    fn body<'a>(
        &'a mut self,
        offset: u64,
        len: usize,
        _buf: &'a mut Vec<u8>,
    ) -> std::io::Result<&'a [u8]> {
        slice_at(self, offset, len)
    }
}

/// A file, with its length taken when opened.
pub(super) struct FileSource {
    file: File,
    len: u64,
}

impl FileSource {
    /// Opens `path` for reading.
    ///
    /// # Errors
    /// [`BagError::Io`].
    pub(super) fn open(path: &Path) -> Result<Self, BagError> {
        let io = BagError::reading(path);
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        Ok(Self { file, len })
    }
}

impl Source for FileSource {
    fn len(&self) -> u64 {
        self.len
    }

    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        self.file.seek(SeekFrom::Start(offset))?;
        self.file.read_exact(buf)
    }
}

/// A source the streaming reader can keep: a file, or bytes it owns.
pub(super) enum Owned {
    /// A file.
    File(FileSource),
    /// Bytes in memory.
    Bytes(std::sync::Arc<[u8]>),
}

impl Source for Owned {
    fn len(&self) -> u64 {
        match self {
            Owned::File(f) => f.len(),
            Owned::Bytes(b) => b.len() as u64,
        }
    }

    fn read_at(&mut self, offset: u64, buf: &mut [u8]) -> std::io::Result<()> {
        match self {
            Owned::File(f) => f.read_at(offset, buf),
            Owned::Bytes(b) => (&b[..]).read_at(offset, buf),
        }
    }

    fn body<'a>(
        &'a mut self,
        offset: u64,
        len: usize,
        buf: &'a mut Vec<u8>,
    ) -> std::io::Result<&'a [u8]> {
        match self {
            Owned::File(f) => f.body(offset, len, buf),
            Owned::Bytes(b) => slice_at(b, offset, len),
        }
    }
}
