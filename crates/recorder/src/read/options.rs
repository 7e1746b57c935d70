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
        }
    }
}

/// The decoded-values budget of a read: [`ReadLimits::max_cells`], or the per-byte limit of the
/// files' total size, whichever is smaller.
pub(crate) struct CellBudget {
    pub(crate) used: u64,
    pub(crate) max: u64,
    pub(crate) setting: &'static str,
}

impl CellBudget {
    pub(crate) fn new(limits: &ReadLimits, total_bytes: u64) -> Self {
        let by_size = limits
            .max_cells_per_file_byte
            .saturating_mul(total_bytes)
            .max(1 << 20);
        let (max, setting) = if limits.max_cells <= by_size {
            (limits.max_cells, "max_cells")
        } else {
            (by_size, "max_cells_per_file_byte")
        };
        CellBudget {
            used: 0,
            max,
            setting,
        }
    }
}
