//! The walk over a file's record headers that checks every length before the `mcap` reader
//! trusts it.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};

use super::options::ReadLimits;

const OP_CHUNK: u8 = 0x06;
const OP_FOOTER: u8 = 0x02;
/// The opcode MCAP reserves as invalid: a record of it is zeros (a preallocated or zero-filled
/// file) or damage, never data.
const OP_INVALID: u8 = 0x00;
/// Records walked between two polls of the stop predicate.
const POLL_EVERY: u32 = 4096;

/// The readable prefix of a file by its top-level record headers.
#[derive(Debug)]
pub(crate) struct Scan {
    /// Where the first record that does not fit in the file starts (else the file length).
    pub(crate) end: u64,
    /// Why the prefix ends early, if it does.
    pub(crate) stop: Option<String>,
}

/// Why the walk stopped with an error: reading failed, or a record is over
/// [`ReadLimits::max_record_bytes`].
#[derive(Debug)]
pub(crate) enum ScanError {
    Io(std::io::Error),
    TooLarge {
        offset: u64,
        opcode: u8,
        len: u64,
    },
    /// The stop predicate asked to end at this byte.
    Cancelled {
        offset: u64,
    },
}

/// Walks the top-level records: opcode u8 + length u64 LE, from byte 8 (after the magic) to
/// the footer. Not a parser: it only checks each length against the bytes left in the file
/// and, for records the `mcap` reader loads whole (all but chunks), against
/// [`ReadLimits::max_record_bytes`]. A record of the invalid opcode 0x00 ends the readable
/// prefix at once, so that a file of zeros after its header is not walked 9 bytes at a time.
/// Checking the magic and the contents is the reader's job. `stop` is asked every
/// [`POLL_EVERY`] records.
pub(crate) fn scan_records(
    file: &mut File,
    file_len: u64,
    limits: &ReadLimits,
    stop: &dyn Fn() -> bool,
) -> Result<Scan, ScanError> {
    const MAGIC_LEN: u64 = 8;
    const HEADER_LEN: u64 = 9;
    let mut r = BufReader::with_capacity(64 * 1024, &*file);
    let mut pos = MAGIC_LEN;
    r.seek(SeekFrom::Start(pos)).map_err(ScanError::Io)?;
    let mut until_poll = POLL_EVERY;
    while pos + HEADER_LEN <= file_len {
        until_poll -= 1;
        if until_poll == 0 {
            until_poll = POLL_EVERY;
            if stop() {
                return Err(ScanError::Cancelled { offset: pos });
            }
        }
        let mut h = [0u8; HEADER_LEN as usize];
        r.read_exact(&mut h).map_err(ScanError::Io)?;
        let opcode = h[0];
        let len = u64::from_le_bytes(h[1..].try_into().expect("8 bytes"));
        if opcode == OP_INVALID {
            return Ok(Scan {
                end: pos,
                stop: Some(format!(
                    "record at byte {pos} has opcode 0x00, which MCAP reserves as invalid: the \
                     rest of the file ({} bytes) is zeros or damage (a writer killed before it \
                     wrote there, or a damaged copy)",
                    file_len - pos
                )),
            });
        }
        let left = file_len - pos - HEADER_LEN;
        if len > left {
            let what = if opcode == OP_CHUNK {
                "chunk"
            } else {
                "record"
            };
            return Ok(Scan {
                end: pos,
                stop: Some(format!(
                    "{what} at byte {pos} (opcode {opcode:#04x}) claims {len} bytes, but the file \
                     has {left} left: the file was cut short (a killed writer) or is damaged"
                )),
            });
        }
        if opcode != OP_CHUNK && len > limits.max_record_bytes {
            return Err(ScanError::TooLarge {
                offset: pos,
                opcode,
                len,
            });
        }
        if opcode == OP_FOOTER {
            break; // followed by the end magic only
        }
        let body_start = pos + HEADER_LEN;
        let mut consumed = 0u64;
        if opcode == OP_CHUNK {
            let (read, damage) = scan_chunk(&mut r, body_start, len, limits)?;
            consumed = read;
            if let Some(reason) = damage {
                return Ok(Scan {
                    end: pos,
                    stop: Some(reason),
                });
            }
        }
        // len <= left < file_len <= i64::MAX for any real file.
        let skip = i64::try_from(len - consumed)
            .map_err(|_| ScanError::Io(std::io::Error::other("length")))?;
        r.seek_relative(skip).map_err(ScanError::Io)?;
        pos = body_start + len;
    }
    Ok(Scan {
        end: file_len,
        stop: None,
    })
}

/// Checks a chunk's header, and the records of an uncompressed chunk: the `mcap` reader
/// trusts those lengths (a record longer than what is left of the chunk panics it with an
/// overflow). Compressed chunks' records are bounded by the reader's record limit and by the
/// decompressed size. Returns the bytes of the chunk body read, and why the chunk is damaged.
fn scan_chunk(
    r: &mut BufReader<&File>,
    start: u64,
    len: u64,
    limits: &ReadLimits,
) -> Result<(u64, Option<String>), ScanError> {
    // message start and end time, uncompressed size, uncompressed crc, compression length.
    const FIXED: u64 = 8 + 8 + 8 + 4 + 4;
    let damaged = |what: String| format!("chunk at byte {}: {what}", start - 9);
    if len < FIXED + 8 {
        return Ok((
            0,
            Some(damaged(format!("{len} bytes are too few for a header"))),
        ));
    }
    let mut fixed = [0u8; FIXED as usize];
    r.read_exact(&mut fixed).map_err(ScanError::Io)?;
    let compression_len = u64::from(u32::from_le_bytes(fixed[28..32].try_into().expect("4")));
    if FIXED + compression_len + 8 > len {
        return Ok((
            FIXED,
            Some(damaged(format!(
                "its compression name claims {compression_len} bytes of a {len}-byte chunk"
            ))),
        ));
    }
    // Only the empty name (uncompressed) matters here; others are skipped unread.
    r.seek_relative(compression_len as i64)
        .map_err(ScanError::Io)?;
    let mut size = [0u8; 8];
    r.read_exact(&mut size).map_err(ScanError::Io)?;
    let compressed_size = u64::from_le_bytes(size);
    let mut read = FIXED + compression_len + 8;
    let records_left = len - read;
    if compressed_size > records_left {
        return Ok((
            read,
            Some(damaged(format!(
                "it claims {compressed_size} bytes of records, {records_left} are there"
            ))),
        ));
    }
    if compression_len > 0 {
        return Ok((read, None));
    }
    let mut left = compressed_size;
    while left > 0 {
        let at = start + read;
        if left < 9 {
            return Ok((
                read,
                Some(damaged(format!("{left} stray bytes after its last record"))),
            ));
        }
        let mut h = [0u8; 9];
        r.read_exact(&mut h).map_err(ScanError::Io)?;
        read += 9;
        let inner = u64::from_le_bytes(h[1..].try_into().expect("8 bytes"));
        if inner > limits.max_record_bytes {
            return Err(ScanError::TooLarge {
                offset: at,
                opcode: h[0],
                len: inner,
            });
        }
        if inner > left - 9 {
            return Ok((
                read,
                Some(damaged(format!(
                    "the record at byte {at} (opcode {:#04x}) claims {inner} bytes, the chunk has {} left",
                    h[0],
                    left - 9
                ))),
            ));
        }
        r.seek_relative(inner as i64).map_err(ScanError::Io)?;
        read += inner;
        left -= 9 + inner;
    }
    Ok((read, None))
}
