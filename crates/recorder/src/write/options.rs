//! How a [`Recorder`](super::Recorder) queues and flushes: [`RecorderOptions`], [`OnFull`].

use std::time::Duration;

/// Tuning of a [`Recorder`](crate::Recorder). The defaults suit a 1 kHz loop.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderOptions {
    /// Capacity of the channel to the logger thread, in messages (default 4096, about 0.7 s of
    /// a 1 kHz run with all topics). Preallocated: about 1 kB per slot, so this is the bound of
    /// the writer's queue memory ([`Recorder::queue_bytes`](crate::Recorder::queue_bytes)).
    pub channel_capacity: usize,
    /// What a `record_*` call does when the channel is full (default [`OnFull::Wait`]: it waits
    /// for room, however long that takes, so no message is ever lost).
    pub on_full: OnFull,
    /// With [`OnFull::Drop`] only: how long a `record_*` call waits for room before it drops
    /// the message and counts it (default 20 ms). Ignored with [`OnFull::Wait`].
    pub max_block: Duration,
    /// Close the open chunk at least this often in wall time (default 0.5 s), so that a kill
    /// loses at most this much of what the logger has received.
    pub flush_interval_wall: Duration,
    /// Close the open chunk at least every this much simulation time (default 1 s), which
    /// bounds the loss when the simulation runs faster than real time.
    pub flush_interval_sim_ns: u64,
    /// Target uncompressed chunk size in bytes (default 1 MiB).
    pub chunk_size: u64,
    /// Minimum simulation time between two `/tf` messages (default 10 ms = 100 Hz): the 3D
    /// view needs no more, and transforms are the largest topic. 0 records every call.
    pub tf_period_ns: u64,
    /// Simulation time between re-publications of `/scene` (default 2 s), so that seeking in
    /// Foxglove shows the table and the object.
    pub scene_period_ns: u64,
    /// Write on a logger thread (default). `false` serialises and writes inside each
    /// `record_*` call instead: deterministic, but every chunk close then stalls the caller
    /// for milliseconds. Meant for tests, tools and the benchmark's comparison.
    pub threaded: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            channel_capacity: 4096,
            on_full: OnFull::Wait,
            max_block: Duration::from_millis(20),
            flush_interval_wall: Duration::from_millis(500),
            flush_interval_sim_ns: 1_000_000_000,
            chunk_size: 1024 * 1024,
            tf_period_ns: 10_000_000,
            scene_period_ns: 2_000_000_000,
            threaded: true,
        }
    }
}

/// What a `record_*` call does when the logger thread has fallen behind and the channel is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnFull {
    /// Wait for room (back-pressure): the caller, i.e. the simulation, slows down to the
    /// logger's pace and the file holds every message. Memory stays bounded by the channel
    /// capacity; time is not bounded. The default.
    #[default]
    Wait,
    /// Real-time mode, opt-in: wait at most [`RecorderOptions::max_block`], then drop the
    /// message. Drops are counted per topic in
    /// [`RecordingStats::dropped`](crate::RecordingStats::dropped) and
    /// [`RecordingStats::dropped_by_topic`](crate::RecordingStats::dropped_by_topic), and
    /// written to the file's `recorder_stats` metadata record, so a lossy file says so.
    Drop,
}
