//! What a finished recording holds ([`RecordingStats`]), and the tick side's drop counters.

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::logger::N_TOPICS;

/// What a finished recording holds, from [`Recorder::finish`](crate::Recorder::finish).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RecordingStats {
    /// The file.
    pub path: PathBuf,
    /// Messages written, all topics.
    pub messages: u64,
    /// Messages written per topic.
    pub topic_counts: BTreeMap<String, u64>,
    /// Chunks in the file.
    pub chunks: usize,
    /// Explicit chunk closes by the durability timer (wall or simulation time).
    pub flushes: u64,
    /// File size in bytes.
    pub bytes: u64,
    /// Earliest and latest message time (ns), if any message was written.
    pub time_range_ns: Option<(u64, u64)>,
    /// Messages dropped because the channel stayed full for
    /// [`max_block`](crate::RecorderOptions::max_block); always 0 with the default
    /// [`OnFull::Wait`](crate::OnFull::Wait).
    pub dropped: u64,
    /// Dropped messages per topic (only topics with drops appear).
    pub dropped_by_topic: BTreeMap<String, u64>,
    /// `record_*` calls that found the channel full and had to wait.
    pub blocked: u64,
}

/// Tick-side counters: fixed arrays, so counting a drop does not allocate.
#[derive(Debug, Default, Clone, Copy)]
pub(super) struct Counters {
    pub(super) dropped: u64,
    pub(super) dropped_by_topic: [u64; N_TOPICS],
    pub(super) blocked: u64,
}
