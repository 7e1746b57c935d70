//! The walk over one MCAP file: opened and size-checked, its record lengths checked by
//! `scan`, then streamed through the `mcap` crate's linear reader into the recording's
//! columns.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::records::{Channel, MessageHeader, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;

use crate::error::RecorderError;

use super::columns::{Columns, PushError, RowCaps};
use super::decode::{DecodeError, Decoder, MessageDecoder};
use super::options::{Budget, ReadLimits, ReadOptions};
use super::recording::{Recording, TopicData, TopicInfo, Truncation};
use super::scan::{scan_records, Scan, ScanError};

/// Size of the pieces the file is read in: the reader's buffer grows with the data that is
/// actually there, never with a length the file merely claims.
const READ_PIECE: usize = 256 * 1024;

/// Events of the `mcap` reader (records and read requests) between two polls of the stop
/// predicate: a poll may take a lock (Python's signal check), a record is a few hundred ns.
const POLL_EVERY: u32 = 1024;

/// How many first bytes a [`Reader::read_parts`](super::Reader::read_parts) check sees.
const HEAD_LEN: usize = 16;

/// A file opened for reading: a regular file within the size limit, with its first bytes.
#[derive(Debug)]
pub(crate) struct Opened {
    path: PathBuf,
    file: File,
    len: u64,
    head: [u8; HEAD_LEN],
    head_len: usize,
}

impl Opened {
    /// Opens `path` as a regular file (never a device or a FIFO, which could block or never
    /// end) within [`ReadLimits::max_file_bytes`], and reads its first bytes.
    pub(crate) fn open(path: &Path, limits: &ReadLimits) -> Result<Self, RecorderError> {
        let path = path.to_path_buf();
        let (mut file, len) = tg_input::open_regular(&path, "recording").map_err(|e| match e {
            tg_input::InputFileError::NotARegularFile { path, kind, .. } => {
                RecorderError::NotAFile { path, kind }
            }
            tg_input::InputFileError::Io { source, .. } => io(&path, "open", source),
            other => io(&path, "open", std::io::Error::other(other.to_string())),
        })?;
        if len > limits.max_file_bytes {
            return Err(RecorderError::LimitExceeded {
                path,
                what: "file size (bytes)".into(),
                actual: len,
                limit: limits.max_file_bytes,
                setting: "max_file_bytes",
            });
        }
        let mut head = [0u8; HEAD_LEN];
        let head_len = file
            .by_ref()
            .take(HEAD_LEN as u64)
            .read(&mut head)
            .map_err(|e| io(&path, "read", e))?;
        Ok(Opened {
            path,
            file,
            len,
            head,
            head_len,
        })
    }

    /// The first bytes of the file (fewer for a shorter file).
    pub(crate) fn head(&self) -> &[u8] {
        &self.head[..self.head_len]
    }
}

fn io(path: &Path, action: &'static str, source: std::io::Error) -> RecorderError {
    RecorderError::Io {
        action,
        path: path.to_path_buf(),
        source,
    }
}

/// Reading one file into a recording (topics of the same name merge, for split bags).
pub(crate) struct FileWalk<'w, 'd> {
    pub(crate) rec: &'w mut Recording,
    pub(crate) options: &'w ReadOptions,
    pub(crate) limits: &'w ReadLimits,
    pub(crate) decoders: &'w [&'d dyn MessageDecoder],
    pub(crate) budget: &'w mut Budget,
    /// The decoded-bytes budget of the whole read.
    pub(crate) bytes_budget: &'w mut Budget,
    /// Asked before every [`POLL_EVERY`] events: `true` ends the read with
    /// [`RecorderError::Cancelled`].
    pub(crate) stop: &'w dyn Fn() -> bool,
}

/// What the walk has seen of one file.
struct Seen<'d> {
    schemas: HashMap<u16, (String, String)>,
    channels: HashMap<u16, (String, Option<Decoder<'d>>)>,
    header: bool,
    data_end: bool,
}

impl<'d> FileWalk<'_, 'd> {
    /// Reads the file, returning where it stopped early.
    pub(crate) fn read(&mut self, opened: Opened) -> Result<Option<Truncation>, RecorderError> {
        let Opened {
            path,
            mut file,
            len,
            ..
        } = opened;
        let scan = scan_records(&mut file, len, self.limits, self.stop)
            .map_err(|e| self.scan_error(&path, e))?;
        file.seek(SeekFrom::Start(0))
            .map_err(|e| io(&path, "read", e))?;
        // Buffered: the reader asks for a record header (9 bytes) at a time, and a run of
        // small records would otherwise cost a system call each.
        let mut file = BufReader::with_capacity(READ_PIECE, file.take(scan.end));
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_validate_chunk_crcs(true)
                .with_validate_data_section_crc(false)
                .with_record_length_limit(
                    usize::try_from(self.limits.max_record_bytes).unwrap_or(usize::MAX),
                ),
        );
        let mut seen = Seen {
            schemas: HashMap::new(),
            channels: HashMap::new(),
            header: false,
            data_end: false,
        };
        let mut bytes_read = 0u64;
        let mut until_poll = POLL_EVERY;
        let stop = loop {
            until_poll -= 1;
            if until_poll == 0 {
                until_poll = POLL_EVERY;
                if (self.stop)() {
                    return Err(RecorderError::Cancelled { path, bytes_read });
                }
            }
            let event = match reader.next_event() {
                None => break None,
                Some(Ok(e)) => e,
                Some(Err(e)) => break Some(self.reader_error(&path, e, bytes_read, &scan)?),
            };
            let (opcode, data) = match event {
                LinearReadEvent::ReadRequest(n) => {
                    let got = file
                        .read(reader.insert(n.min(READ_PIECE)))
                        .map_err(|e| io(&path, "read", e))?;
                    reader.notify_read(got);
                    bytes_read += got as u64;
                    continue;
                }
                LinearReadEvent::Record { opcode, data } => (opcode, data),
            };
            let record = match mcap::parse_record(opcode, data) {
                Ok(r) => r,
                Err(e) => break Some(e.to_string()),
            };
            if let Some(stop) = self.on_record(&path, &mut seen, record)? {
                break Some(stop);
            }
        };
        if !seen.header {
            return Err(RecorderError::NotMcap {
                path,
                reason: stop.unwrap_or_else(|| "no header record".into()),
            });
        }
        Ok(stop.map(|reason| Truncation {
            file: path,
            reason,
            bytes_read,
            after_data_end: seen.data_end,
        }))
    }

    /// The typed error of the length walk.
    fn scan_error(&self, path: &Path, e: ScanError) -> RecorderError {
        match e {
            ScanError::Io(e) => io(path, "read", e),
            ScanError::Cancelled { offset } => RecorderError::Cancelled {
                path: path.to_path_buf(),
                bytes_read: offset,
            },
            ScanError::TooLarge {
                offset,
                opcode,
                len,
            } => RecorderError::LimitExceeded {
                path: path.to_path_buf(),
                what: format!("record at byte {offset} (opcode {opcode:#04x}) length (bytes)"),
                actual: len,
                limit: self.limits.max_record_bytes,
                setting: "max_record_bytes",
            },
        }
    }

    /// What an error of the `mcap` reader means: a limit (an error), or where the readable
    /// prefix ends (the reason, a truncation).
    fn reader_error(
        &self,
        path: &Path,
        e: McapError,
        bytes_read: u64,
        scan: &Scan,
    ) -> Result<String, RecorderError> {
        let limit = |what: String, actual: u64| RecorderError::LimitExceeded {
            path: path.to_path_buf(),
            what,
            actual,
            limit: self.limits.max_record_bytes,
            setting: "max_record_bytes",
        };
        match e {
            McapError::RecordTooLarge { opcode, len } => Err(limit(
                format!("record (opcode {opcode:#04x}) before byte {bytes_read} length (bytes)"),
                len,
            )),
            McapError::ChunkTooLarge(len) => Err(limit(
                format!("chunk before byte {bytes_read} buffered data (bytes)"),
                len,
            )),
            McapError::UnexpectedEof if bytes_read == scan.end => Ok(scan
                .stop
                .clone()
                .unwrap_or_else(|| McapError::UnexpectedEof.to_string())),
            e => Ok(e.to_string()),
        }
    }

    /// Takes one record in; `Some(reason)` ends the readable prefix.
    fn on_record(
        &mut self,
        path: &Path,
        seen: &mut Seen<'d>,
        record: Record<'_>,
    ) -> Result<Option<String>, RecorderError> {
        match record {
            Record::Header(h) => {
                seen.header = true;
                if self.rec.library.is_empty() {
                    self.rec.library = h.library;
                }
            }
            Record::Schema { header, .. } => {
                seen.schemas
                    .insert(header.id, (header.name, header.encoding));
            }
            Record::Channel(c) => self.on_channel(seen, c),
            Record::Message { header, data } => {
                let Some((topic, decoder)) = seen.channels.get(&header.channel_id) else {
                    return Ok(Some(format!(
                        "message on channel {} that has no channel record",
                        header.channel_id
                    )));
                };
                self.on_message(path, topic, *decoder, &header, &data)?;
            }
            Record::Metadata(m) => {
                self.rec.metadata.insert(m.name, m.metadata);
            }
            Record::DataEnd(_) => seen.data_end = true,
            _ => {}
        }
        Ok(None)
    }

    /// A channel: its decoder (when its topic is to be decoded), and its topic when new.
    fn on_channel(&mut self, seen: &mut Seen<'d>, c: Channel) {
        let (schema_name, schema_encoding) =
            seen.schemas.get(&c.schema_id).cloned().unwrap_or_default();
        let decoder = Decoder::of(&c.message_encoding, &schema_name, self.decoders);
        let wanted = self.options.decode
            && self
                .options
                .topics
                .as_ref()
                .is_none_or(|t| t.contains(&c.topic));
        let decoder_used = decoder.filter(|_| wanted);
        seen.channels.insert(c.id, (c.topic.clone(), decoder_used));
        self.rec
            .topics
            .entry(c.topic.clone())
            .or_insert_with(|| TopicData {
                info: TopicInfo {
                    topic: c.topic.clone(),
                    schema_name,
                    schema_encoding,
                    decodable: decoder.is_some(),
                    decoded: decoder_used.is_some(),
                    message_encoding: c.message_encoding,
                    channel_metadata: c.metadata,
                    count: 0,
                    time_range_ns: None,
                },
                columns: Columns::default(),
            });
    }

    /// A message: counted, and decoded into its topic's columns within the limits.
    fn on_message(
        &mut self,
        path: &Path,
        topic: &str,
        decoder: Option<Decoder<'d>>,
        header: &MessageHeader,
        data: &[u8],
    ) -> Result<(), RecorderError> {
        let d = self
            .rec
            .topics
            .get_mut(topic)
            .expect("channel records create topics");
        let t = header.log_time;
        d.info.count += 1;
        d.info.time_range_ns = Some(match d.info.time_range_ns {
            None => (t, t),
            Some((a, b)) => (a.min(t), b.max(t)),
        });
        // A split bag's channel of the same topic but another encoding is not mixed in.
        let Some(decoder) = decoder.filter(|_| d.info.decoded) else {
            return Ok(());
        };
        let (max_cells, cells_setting) = (self.budget.max, self.budget.setting);
        let before = d.columns.cells();
        let caps = RowCaps {
            cells: max_cells.saturating_sub(self.budget.used - before),
            bytes: self.bytes_budget.max.saturating_sub(self.bytes_budget.used),
            bytes_used: self.bytes_budget.used,
            bytes_setting: self.bytes_budget.setting,
        };
        // The message's place in its topic (from 0, over every file of the log).
        let index = d.info.count - 1;
        let undecodable = |reason| RecorderError::MessageDecode {
            path: path.to_path_buf(),
            topic: topic.to_string(),
            log_time_ns: t,
            reason,
        };
        let pushed = match decoder {
            Decoder::Json => d.columns.push_limited(t, data, self.limits, caps),
            Decoder::Other(dec) => {
                match d.columns.push_with(t, self.limits, caps, |sink| {
                    dec.decode(data, self.limits, sink)
                }) {
                    Ok(bytes) => Ok(bytes),
                    Err(DecodeError::Limit(hit)) => Err(PushError::Limit(hit)),
                    Err(DecodeError::Invalid(reason)) => return Err(undecodable(reason)),
                }
            }
        };
        let in_message =
            |what: &str| format!("topic {topic}, message {index} at log time {t} ns: {what}");
        match pushed {
            Ok(bytes) => self.bytes_budget.used += bytes,
            Err(PushError::Json(source)) => {
                return Err(RecorderError::Decode {
                    path: path.to_path_buf(),
                    topic: topic.to_string(),
                    log_time_ns: t,
                    source,
                })
            }
            Err(PushError::Limit(hit)) => {
                return Err(RecorderError::LimitExceeded {
                    path: path.to_path_buf(),
                    what: in_message(hit.what),
                    actual: hit.actual,
                    limit: hit.limit,
                    setting: if hit.setting == "max_cells" {
                        cells_setting
                    } else {
                        hit.setting
                    },
                });
            }
        }
        self.budget.used = self.budget.used - before + d.columns.cells();
        if self.budget.used > max_cells {
            return Err(RecorderError::LimitExceeded {
                path: path.to_path_buf(),
                what: in_message("decoded values (rows x columns, all topics)"),
                actual: self.budget.used,
                limit: max_cells,
                setting: cells_setting,
            });
        }
        Ok(())
    }
}
