//! What a read decodes ([`ReadOptions`]) and what a file may make it allocate ([`ReadLimits`]).

/// What [`read_recording_with`](super::read_recording_with) decodes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReadOptions {
    /// Decode JSON messages into [`Columns`](super::Columns) (default true). With `false` only counts, time
    /// ranges, schemas and metadata are gathered, which is what `inspect` needs.
    pub decode: bool,
    /// Decode only these topics (default: all). Others are still counted.
    pub topics: Option<Vec<String>>,
}

impl Default for ReadOptions {
    fn default() -> Self {
        Self {
            decode: true,
            topics: None,
        }
    }
}

/// Bounds on what a file may make the reader allocate, checked before allocating, so that a
/// damaged or hostile file ends in
/// [`RecorderError::LimitExceeded`](crate::RecorderError::LimitExceeded) (or a
/// [`Truncation`](super::Truncation)) instead of an out-of-memory abort. The defaults are far
/// above what the recorder writes (1 MiB chunks, messages under 64 KiB, 100-odd leaves, depth
/// 6); raise a field and call [`read_recording_limited`](super::read_recording_limited) for
/// larger foreign files. `docs/RELIABILITY.md` lists them.
///
/// ```
/// let mut limits = tg_recorder::ReadLimits::default();
/// limits.max_file_bytes = 1 << 40; // a 1 TiB recording
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub struct ReadLimits {
    /// Largest file accepted, in bytes (default 16 GiB; a 300 s run at 1 kHz is about 0.3 GB).
    pub max_file_bytes: u64,
    /// Largest record accepted, in bytes: a message, schema, channel or metadata record, in or
    /// out of a chunk (default 64 MiB). Chunks themselves are streamed, so their size is only
    /// checked against the file size. This bounds the reader's buffers.
    pub max_record_bytes: u64,
    /// Deepest nesting of arrays and objects in a JSON message (default 64; serde_json stops
    /// at 128 anyway).
    pub max_json_depth: usize,
    /// Most leaves (numbers, strings, booleans, nulls) in one JSON message (default 100 000).
    pub max_json_leaves: usize,
    /// Most columns in one topic (default 10 000): every new leaf path is a column, and a
    /// column is back-filled with a value per earlier message.
    pub max_columns: usize,
    /// Longest column name (path in the message), in bytes (default 1024).
    pub max_column_name_bytes: usize,
    /// Most decoded values (rows x columns, all topics; default 2^30, 8 GiB of `f64`): bounds
    /// the decoded output when messages keep adding new fields.
    pub max_cells: u64,
    /// Most decoded values per byte of the file (default 16, and never below 2^20 in all):
    /// a small file whose every message adds a field would otherwise decode into
    /// rows x columns values, quadratic in its size. The recorder's files decode into about
    /// 0.12 value per byte (measured on a 300 s run); constant signals compress better and
    /// decode into more values per byte, so raise this for a file it refuses.
    /// The smaller of this and [`max_cells`](Self::max_cells) applies.
    pub max_cells_per_file_byte: u64,
    /// Longest decoded string, in bytes (default 64 KiB): a JSON string or a CDR string (a
    /// ROS `frame_id` or joint name). Checked on the message's own bytes, before the string is
    /// copied into a column: a well-compressed chunk can hold a string of tens of MB.
    pub max_string_bytes: usize,
    /// Most elements of one decoded sequence (default 100 000): a JSON array or a CDR
    /// sequence, checked on its count before any element is read.
    pub max_sequence_len: usize,
    /// Most decoded bytes of one message (default 16 MiB): 8 per number plus the bytes of
    /// every string, as they go into columns.
    pub max_message_decoded_bytes: u64,
    /// Most decoded bytes of a whole read, all topics and files (default 8 GiB, as
    /// [`max_cells`](Self::max_cells) of `f64`), counted as for
    /// [`max_message_decoded_bytes`](Self::max_message_decoded_bytes).
    pub max_decoded_bytes: u64,
    /// Most decoded bytes per byte of the files (default 256, and never below 256 MiB in all):
    /// a small compressed file of long repeated strings would otherwise decode into far more
    /// memory than it takes on disk. The smaller of this and
    /// [`max_decoded_bytes`](Self::max_decoded_bytes) applies. Numbers meet
    /// [`max_cells_per_file_byte`](Self::max_cells_per_file_byte) first (16 values, 128 bytes).
    pub max_decoded_bytes_per_file_byte: u64,
}

impl Default for ReadLimits {
    fn default() -> Self {
        Self {
            max_file_bytes: 16 << 30,
            max_record_bytes: 64 << 20,
            max_json_depth: 64,
            max_json_leaves: 100_000,
            max_columns: 10_000,
            max_column_name_bytes: 1024,
            max_cells: 1 << 30,
            max_cells_per_file_byte: 16,
            max_string_bytes: 64 << 10,
            max_sequence_len: 100_000,
            max_message_decoded_bytes: 16 << 20,
            max_decoded_bytes: 8 << 30,
            max_decoded_bytes_per_file_byte: 256,
        }
    }
}

/// A budget of a read: an absolute limit, or a per-byte limit of the files' total size,
/// whichever is smaller, with the [`ReadLimits`] field that set it.
pub(crate) struct Budget {
    pub(crate) used: u64,
    pub(crate) max: u64,
    pub(crate) setting: &'static str,
}

impl Budget {
    fn new(
        total_bytes: u64,
        (absolute, absolute_setting): (u64, &'static str),
        (per_byte, per_byte_setting): (u64, &'static str),
        floor: u64,
    ) -> Self {
        let by_size = per_byte.saturating_mul(total_bytes).max(floor);
        let (max, setting) = if absolute <= by_size {
            (absolute, absolute_setting)
        } else {
            (by_size, per_byte_setting)
        };
        Budget {
            used: 0,
            max,
            setting,
        }
    }

    /// The decoded-values budget: [`ReadLimits::max_cells`] or
    /// [`ReadLimits::max_cells_per_file_byte`].
    pub(crate) fn cells(limits: &ReadLimits, total_bytes: u64) -> Self {
        Self::new(
            total_bytes,
            (limits.max_cells, "max_cells"),
            (limits.max_cells_per_file_byte, "max_cells_per_file_byte"),
            1 << 20,
        )
    }

    /// The decoded-bytes budget: [`ReadLimits::max_decoded_bytes`] or
    /// [`ReadLimits::max_decoded_bytes_per_file_byte`].
    pub(crate) fn decoded_bytes(limits: &ReadLimits, total_bytes: u64) -> Self {
        Self::new(
            total_bytes,
            (limits.max_decoded_bytes, "max_decoded_bytes"),
            (
                limits.max_decoded_bytes_per_file_byte,
                "max_decoded_bytes_per_file_byte",
            ),
            256 << 20,
        )
    }
}
