//! Reading recordings back: per-topic columns, metadata, and files cut short by a crash.
//!
//! One concern per module: what a read decodes and may allocate ([`options`]), the recording
//! read back ([`recording`], its summary in `describe`), the columns a topic decodes into
//! ([`columns`], fed by the JSON walk of `json` or by a [`MessageDecoder`] of another encoding,
//! [`decode`]), the walk over one file (`file`, after the length checks of `scan`), and the
//! free-motion samples the calibration trains on ([`free_motion`]).
//!
//! The reader knows MCAP and the project's JSON messages. Other message encodings (the CDR of
//! ROS 2 bags) and other containers (a rosbag2 directory of split files) are added by the
//! crate that knows them (`tg-ros`) through [`Reader`]: its decoders, and the parts of one
//! log read in order.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::RecorderError;

pub mod columns;
pub mod decode;
mod describe;
mod file;
pub mod free_motion;
mod json;
pub mod options;
pub mod recording;
mod scan;

pub use columns::{Columns, Leaf, LeafSink, LimitHit};
pub use decode::{DecodeError, MessageDecoder};
pub use free_motion::FreeMotionColumns;
pub use options::{ReadLimits, ReadOptions};
pub use recording::{Clock, Recording, TopicData, TopicInfo, Truncation};

use options::Budget;

/// Reads a recording, decoding every JSON topic into [`Columns`].
///
/// The file is read linearly, so a file cut short by a crash or a kill reads up to the damaged
/// chunk: [`Recording::truncated`] then says where and why, instead of an error. The summary
/// section is not needed.
///
/// # Errors
/// [`RecorderError::Io`] when the file cannot be opened or read; [`RecorderError::NotMcap`]
/// when it does not start with an MCAP header; [`RecorderError::Decode`] for a message on a
/// JSON channel that is not JSON.
///
/// ```no_run
/// let run = tg_recorder::read_recording("out/run.mcap")?;
/// let fz = run.require("/wrench/estimated")?.columns.get("force.z");
/// # Ok::<(), tg_recorder::RecorderError>(())
/// ```
pub fn read_recording(path: impl AsRef<Path>) -> Result<Recording, RecorderError> {
    read_recording_with(path, &ReadOptions::default())
}

/// [`read_recording`] with options (skip decoding, or decode only some topics).
///
/// # Errors
/// As [`read_recording`].
pub fn read_recording_with(
    path: impl AsRef<Path>,
    options: &ReadOptions,
) -> Result<Recording, RecorderError> {
    read_recording_limited(path, options, &ReadLimits::default())
}

/// [`read_recording_with`] with explicit [`ReadLimits`], to read files larger than the
/// defaults allow.
///
/// Before the `mcap` crate sees a byte, the file must be a regular file within
/// [`ReadLimits::max_file_bytes`], and a walk over the top-level record headers (opcode u8 +
/// length u64 LE after the 8-byte magic, skipped with buffered seeks) checks every record
/// length against what is left of the file and every non-chunk record against
/// [`ReadLimits::max_record_bytes`]. A record claiming more than the file holds ends the
/// readable prefix (a [`Truncation`], as for a killed run); the `mcap` reader's own record
/// length limit bounds the records inside chunks. The file is streamed in pieces: memory is the
/// decoded columns plus about one chunk and one record.
///
/// # Errors
/// As [`read_recording`], plus [`RecorderError::NotAFile`] for a device, FIFO or directory and
/// [`RecorderError::LimitExceeded`] naming the file, the limit and the [`ReadLimits`] field.
pub fn read_recording_limited(
    path: impl AsRef<Path>,
    options: &ReadOptions,
    limits: &ReadLimits,
) -> Result<Recording, RecorderError> {
    Reader::new(options, limits).read(path.as_ref())
}

/// The reader with what another crate adds: decoders of other message encodings
/// ([`decoders`](Self::decoders)), and logs made of several MCAP files checked by their first
/// bytes ([`read_parts`](Self::read_parts)). [`read_recording_limited`] is
/// `Reader::new(options, limits).read(path)`.
#[derive(Clone, Copy)]
pub struct Reader<'a> {
    options: &'a ReadOptions,
    limits: &'a ReadLimits,
    decoders: &'a [&'a dyn MessageDecoder],
    stop: &'a dyn Fn() -> bool,
}

impl std::fmt::Debug for Reader<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Reader")
            .field("options", self.options)
            .field("limits", self.limits)
            .field("decoders", &self.decoders)
            .finish_non_exhaustive()
    }
}

impl<'a> Reader<'a> {
    /// A reader of JSON messages with these options and limits.
    pub fn new(options: &'a ReadOptions, limits: &'a ReadLimits) -> Self {
        Reader {
            options,
            limits,
            decoders: &[],
            stop: &|| false,
        }
    }

    /// Ends the read with [`RecorderError::Cancelled`] once `stop` returns `true` (Ctrl-C, a
    /// cancellation token). It is asked while the file is read, every few thousand records
    /// (well under a millisecond of reading apart), so it must be cheap or rate-limit itself.
    ///
    /// ```
    /// use tg_recorder::{read::Reader, ReadLimits, ReadOptions, RecorderError};
    /// let path = std::env::temp_dir().join(format!("tg_stop_{}.mcap", std::process::id()));
    /// let mut rec = tg_recorder::Recorder::builder(["j1"]).create(&path)?;
    /// for k in 0..5000u64 {
    ///     let s = tg_recorder::JointStatesSample::new(k * 1_000_000, &[0.0], &[0.0], &[0.0])?;
    ///     rec.record_joint_states(&s)?;
    /// }
    /// rec.finish()?;
    /// let (options, limits) = (ReadOptions::default(), ReadLimits::default());
    /// let err = Reader::new(&options, &limits).stop(&|| true).read(&path).unwrap_err();
    /// assert!(matches!(err, RecorderError::Cancelled { .. }));
    /// # std::fs::remove_file(&path).ok();
    /// # Ok::<(), RecorderError>(())
    /// ```
    pub fn stop(self, stop: &'a dyn Fn() -> bool) -> Self {
        Reader { stop, ..self }
    }

    /// Decodes also the channels that one of `decoders` accepts (the first that does).
    pub fn decoders(self, decoders: &'a [&'a dyn MessageDecoder]) -> Self {
        Reader { decoders, ..self }
    }

    /// Reads one MCAP file.
    ///
    /// # Errors
    /// As [`read_recording_limited`].
    pub fn read(&self, path: &Path) -> Result<Recording, RecorderError> {
        self.read_parts(path, &[path.to_path_buf()], |_, _| Ok(()))
    }

    /// Reads the MCAP files of one log (a rosbag2 directory's splits, in order) into one
    /// recording named `path`: topics of the same name merge, and the size limit
    /// ([`ReadLimits::max_file_bytes`]) and the decoded-values and decoded-bytes budgets are
    /// those of the files' total size. Each file is opened as [`read`](Self::read) opens
    /// one (a regular file within the size limit); then `check_head` sees its first bytes (up
    /// to 16) before anything parses them, and may refuse the file with its own error. A file
    /// cut short ends the read there: the later files would leave a hole in the time line.
    ///
    /// # Errors
    /// As [`read_recording_limited`], or what `check_head` returns.
    pub fn read_parts<E: From<RecorderError>>(
        &self,
        path: &Path,
        files: &[PathBuf],
        check_head: impl Fn(&Path, &[u8]) -> Result<(), E>,
    ) -> Result<Recording, E> {
        let mut rec = Recording {
            path: path.to_path_buf(),
            library: String::new(),
            metadata: BTreeMap::new(),
            topics: BTreeMap::new(),
            truncated: None,
        };
        let total: u64 = files
            .iter()
            .filter_map(|f| std::fs::metadata(f).ok())
            .map(|m| m.len())
            .sum();
        // One file is checked as it is opened, naming it.
        if files.len() > 1 && total > self.limits.max_file_bytes {
            return Err(RecorderError::LimitExceeded {
                path: path.to_path_buf(),
                what: format!("total size of its {} files (bytes)", files.len()),
                actual: total,
                limit: self.limits.max_file_bytes,
                setting: "max_file_bytes",
            }
            .into());
        }
        let mut budget = Budget::cells(self.limits, total);
        let mut bytes_budget = Budget::decoded_bytes(self.limits, total);
        for part in files {
            if (self.stop)() {
                return Err(RecorderError::Cancelled {
                    path: part.clone(),
                    bytes_read: 0,
                }
                .into());
            }
            let opened = file::Opened::open(part, self.limits)?;
            check_head(part, opened.head())?;
            let mut walk = file::FileWalk {
                rec: &mut rec,
                options: self.options,
                limits: self.limits,
                decoders: self.decoders,
                budget: &mut budget,
                bytes_budget: &mut bytes_budget,
                stop: self.stop,
            };
            let truncated = walk.read(opened)?;
            if truncated.is_some() {
                rec.truncated = truncated;
                break;
            }
        }
        Ok(rec)
    }
}
