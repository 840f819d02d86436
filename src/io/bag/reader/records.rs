//! Record-level parsing shared by the reader's passes: a chunk's records through the
//! mcap crate's sans-I/O reader, and the length check done before a record is handed
//! to the mcap crate's parser.

use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::MAX_CHUNK;

/// Calls `f(opcode, offset, body)` for each record of the chunk record `body` (the
/// record after its opcode and length), in order; `offset` is the record's place in the
/// chunk's uncompressed content. The chunk is read by the mcap crate's sans-I/O
/// [`LinearReader`]: decompression (zstd, lz4), the uncompressed size and CRC checks,
/// the records inside. A reader per chunk, given the chunk and then the end of input,
/// so that a chunk whose content ends inside a record is damage, not a shorter chunk.
///
/// # Errors
/// What is wrong with the chunk, in words (decompression, size, CRC, a record that
/// runs past the content's end), or what `f` returns.
pub(in crate::io::bag) fn chunk_records(
    body: &[u8],
    mut f: impl FnMut(u8, usize, &[u8]) -> Result<(), String>,
) -> Result<(), String> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            // The header's sizes are claims: a damaged chunk of a few bytes can say
            // 1 GiB. The reader buffers what actually comes, up to this.
            .with_record_length_limit(usize::try_from(MAX_CHUNK).unwrap_or(usize::MAX)),
    );
    let mut head = [0u8; 9];
    head[0] = op::CHUNK;
    head[1..].copy_from_slice(&(body.len() as u64).to_le_bytes());
    let mut parts: [&[u8]; 2] = [&head, body];
    let mut offset = 0usize;
    loop {
        match reader.next_event() {
            Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                match parts.iter_mut().find(|p| !p.is_empty()) {
                    Some(part) => {
                        let n = n.min(part.len());
                        reader.insert(n).copy_from_slice(&part[..n]);
                        reader.notify_read(n);
                        *part = &part[n..];
                    }
                    // The end of input: the reader says whether it fell inside a record.
                    None => reader.notify_read(0),
                }
            }
            Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                f(opcode, offset, data)?;
                offset += 9 + data.len();
            }
            Some(Err(mcap::McapError::UnexpectedEof)) => {
                return Err(format!(
                    "chunk ends inside a record at chunk offset {offset}"
                ));
            }
            Some(Err(e)) => return Err(format!("chunk: {e}")),
            None => return Ok(()),
        }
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
        op::HEADER => {
            c.string()?;
            c.string()
        }
        op::SCHEMA => {
            c.skip(2)?;
            c.string()?;
            c.string()
        }
        op::CHANNEL => {
            c.skip(4)?;
            c.string()?;
            c.string()?;
            c.map()
        }
        op::CHUNK => {
            c.skip(8 + 8 + 8 + 4)?;
            c.string()
        }
        op::METADATA => {
            c.string()?;
            c.map()
        }
        // A map of fixed-size entries is a byte length and the bytes.
        op::STATISTICS => {
            c.skip(8 + 2 + 4 + 4 + 4 + 4 + 8 + 8)?;
            c.string()
        }
        op::CHUNK_INDEX => {
            c.skip(8 + 8 + 8 + 8)?;
            c.string()?;
            c.skip(8)?;
            c.string()?;
            c.skip(8 + 8)
        }
        _ => Ok(()),
    }
}
