//! Record-level parsing shared by the reader's passes: a chunk's content
//! decompressed and checked, the records inside it, and the length check done before
//! a record is handed to the mcap crate's parser.

use std::io::Read;

use mcap::records::Record;

use super::{MAX_CHUNK, OP_CHANNEL, OP_CHUNK, OP_HEADER, OP_METADATA, OP_SCHEMA};

pub(super) const OP_CHUNK_INDEX: u8 = 0x08;
pub(super) const OP_STATISTICS: u8 = 0x0B;

/// Decompresses chunks, keeping what can be reused from one chunk to the next (the
/// zstd context, the output buffer): a chunk costs no allocation once the first is
/// done.
#[derive(Default)]
pub(in crate::io::bag) struct Inflater {
    zstd: Option<zstd::zstd_safe::DCtx<'static>>,
    out: Vec<u8>,
}

impl std::fmt::Debug for Inflater {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Inflater").finish_non_exhaustive()
    }
}

impl Inflater {
    /// A chunk record's content, decompressed and checked against the header's size
    /// and CRC: borrowed from `body` for an uncompressed chunk, else in the
    /// inflater's buffer (valid until the next call).
    ///
    /// # Errors
    /// What is wrong with the chunk, in words.
    pub(in crate::io::bag) fn chunk<'a>(&'a mut self, body: &'a [u8]) -> Result<&'a [u8], String> {
        let (header, data) = match mcap::parse_record(OP_CHUNK, body) {
            Ok(Record::Chunk { header, data }) => (header, data),
            Ok(_) => return Err("not a chunk".into()),
            Err(e) => return Err(format!("chunk: {e}")),
        };
        if header.uncompressed_size > MAX_CHUNK {
            return Err(format!(
                "chunk claims {} bytes uncompressed (limit {MAX_CHUNK})",
                header.uncompressed_size
            ));
        }
        let size = usize::try_from(header.uncompressed_size).map_err(|e| e.to_string())?;
        // The header's size is a claim, not a fact: a damaged or hostile chunk of a few
        // bytes can say 1 GiB. Decompress as a stream, reading at most size + 1 bytes,
        // into a buffer that grows with what actually comes out.
        let data: &'a [u8] = match data {
            std::borrow::Cow::Borrowed(d) => d,
            // parse_record borrows the body; an owned copy would be a parser change.
            std::borrow::Cow::Owned(_) => return Err("chunk data not borrowed".into()),
        };
        let out = &mut self.out;
        let mut inflate = |reader: &mut dyn Read, what: &str| -> Result<(), String> {
            out.clear();
            out.reserve(size.min(data.len().saturating_mul(16) + 4096));
            reader
                .take(header.uncompressed_size + 1)
                .read_to_end(out)
                .map_err(|e| format!("{what} decompression failed: {e}"))?;
            Ok(())
        };
        let content: &[u8] = match header.compression.as_str() {
            "" => data,
            "zstd" => {
                let dctx = match &mut self.zstd {
                    Some(d) => d,
                    None => self.zstd.insert(
                        zstd::zstd_safe::DCtx::try_create()
                            .ok_or("zstd decompression failed: no context")?,
                    ),
                };
                dctx.reset(zstd::zstd_safe::ResetDirective::SessionOnly)
                    .map_err(|c| {
                        format!(
                            "zstd decompression failed: {}",
                            zstd::zstd_safe::get_error_name(c)
                        )
                    })?;
                let mut decoder = zstd::stream::read::Decoder::with_context(data, dctx);
                inflate(&mut decoder, "zstd")?;
                &self.out
            }
            "lz4" => {
                let mut decoder = lz4::Decoder::new(data)
                    .map_err(|e| format!("lz4 decompression failed: {e}"))?;
                inflate(&mut decoder, "lz4")?;
                &self.out
            }
            other => return Err(format!("unsupported chunk compression {other:?}")),
        };
        if content.len() != size {
            return Err(format!(
                "chunk holds {} bytes uncompressed, header says {size}",
                content.len()
            ));
        }
        if header.uncompressed_crc != 0 {
            let crc = crc32fast::hash(content);
            if crc != header.uncompressed_crc {
                return Err(format!(
                    "chunk CRC mismatch (stored {:08x}, computed {crc:08x})",
                    header.uncompressed_crc
                ));
            }
        }
        Ok(content)
    }
}

/// Checks that every length-prefixed string (and string map) in the fixed part of a record
/// fits in the record, before the record is handed to the mcap crate's parser (which would
/// otherwise reserve memory for a corrupt length).
pub(in crate::io::bag) fn check_lengths(opcode: u8, body: &[u8]) -> Result<(), String> {
    struct Cur<'a> {
        body: &'a [u8],
        pos: usize,
    }
    impl Cur<'_> {
        fn skip(&mut self, n: usize) -> Result<(), String> {
            if self.body.len() - self.pos < n {
                return Err(format!(
                    "field at record byte {} needs {n} bytes, {} left",
                    self.pos,
                    self.body.len() - self.pos
                ));
            }
            self.pos += n;
            Ok(())
        }
        fn u32(&mut self) -> Result<usize, String> {
            let at = self.pos;
            self.skip(4)?;
            let mut b = [0u8; 4];
            b.copy_from_slice(&self.body[at..at + 4]);
            usize::try_from(u32::from_le_bytes(b)).map_err(|e| e.to_string())
        }
        fn string(&mut self) -> Result<(), String> {
            let n = self.u32()?;
            self.skip(n)
        }
        fn map(&mut self) -> Result<(), String> {
            let n = self.u32()?;
            let end = self.pos.checked_add(n).ok_or("map length overflows")?;
            if end > self.body.len() {
                return Err(format!("map of {n} bytes runs past the record end"));
            }
            while self.pos < end {
                self.string()?;
                self.string()?;
            }
            if self.pos != end {
                return Err("map entries run past the map length".into());
            }
            Ok(())
        }
    }
    let mut c = Cur { body, pos: 0 };
    match opcode {
        OP_HEADER => {
            c.string()?;
            c.string()
        }
        OP_SCHEMA => {
            c.skip(2)?;
            c.string()?;
            c.string()
        }
        OP_CHANNEL => {
            c.skip(4)?;
            c.string()?;
            c.string()?;
            c.map()
        }
        OP_CHUNK => {
            c.skip(8 + 8 + 8 + 4)?;
            c.string()
        }
        OP_METADATA => {
            c.string()?;
            c.map()
        }
        // A map of fixed-size entries is a byte length and the bytes.
        OP_STATISTICS => {
            c.skip(8 + 2 + 4 + 4 + 4 + 4 + 8 + 8)?;
            c.string()
        }
        OP_CHUNK_INDEX => {
            c.skip(8 + 8 + 8 + 8)?;
            c.string()?;
            c.skip(8)?;
            c.string()?;
            c.skip(8 + 8)
        }
        _ => Ok(()),
    }
}

/// Calls `f(opcode, offset, body)` for each record of a chunk's content, in order.
///
/// # Errors
/// The content ends inside a record, or a record runs past its end; or what `f`
/// returns.
pub(in crate::io::bag) fn chunk_records(
    content: &[u8],
    mut f: impl FnMut(u8, usize, &[u8]) -> Result<(), String>,
) -> Result<(), String> {
    let mut pos = 0usize;
    while pos < content.len() {
        let rest = content.len() - pos;
        if rest < 9 {
            return Err(format!("chunk ends inside a record at chunk offset {pos}"));
        }
        let opcode = content[pos];
        let mut len_bytes = [0u8; 8];
        len_bytes.copy_from_slice(&content[pos + 1..pos + 9]);
        let len = u64::from_le_bytes(len_bytes);
        if len > (rest - 9) as u64 {
            return Err(format!(
                "record at chunk offset {pos} (opcode {opcode:#04x}) runs past the chunk end"
            ));
        }
        f(opcode, pos, &content[pos + 9..pos + 9 + len as usize])?;
        pos += 9 + len as usize;
    }
    Ok(())
}
