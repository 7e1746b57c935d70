//! A recording read back: its topics, metadata, truncation and clock.

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::error::RecorderError;
use crate::topics;

use super::columns::Columns;

/// A recording read back by [`read_recording`](super::read_recording).
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The file.
    pub path: PathBuf,
    /// The writing library from the MCAP header (e.g. `tg-recorder/0.1.0`).
    pub library: String,
    /// Metadata records by name, e.g. `metadata["run_info"]["seed"]`.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Every topic, by name.
    pub topics: BTreeMap<String, TopicData>,
    /// Set when the file ends early (a killed run) or is damaged: everything before that
    /// point is in `topics`.
    pub truncated: Option<Truncation>,
}

/// Where and why reading stopped early.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Truncation {
    /// The file cut short: for a log of several files (a rosbag2 directory's splits), the one
    /// where reading stopped.
    pub file: PathBuf,
    /// What the MCAP reader said, e.g. "MCAP file ended in the middle of a record".
    pub reason: String,
    /// Bytes of the file consumed before the stop.
    pub bytes_read: u64,
    /// Whether the stop came after the data section ended (then no message is lost, only the
    /// summary or footer is damaged).
    pub after_data_end: bool,
}

/// One topic: its description and its decoded messages.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicData {
    /// Channel, schema, count and time range.
    pub info: TopicInfo,
    /// The decoded messages (empty when not decoded).
    pub columns: Columns,
}

/// The description of a topic, as `inspect` shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// The topic name.
    pub topic: String,
    /// The schema's registered name, e.g. `foxglove.JointStates`.
    pub schema_name: String,
    /// The schema encoding, e.g. `jsonschema`.
    pub schema_encoding: String,
    /// The message encoding, e.g. `json`.
    pub message_encoding: String,
    /// The channel's metadata (units, frames).
    pub channel_metadata: BTreeMap<String, String>,
    /// Messages read.
    pub count: u64,
    /// Earliest and latest log time (ns).
    pub time_range_ns: Option<(u64, u64)>,
    /// Whether the reader could decode the messages: JSON (the project's recordings), or an
    /// encoding one of its [`MessageDecoder`](super::MessageDecoder)s reads (the CDR
    /// `sensor_msgs/msg/JointState` of ROS 2 bags, through `tg-ros`). Others are only counted.
    pub decodable: bool,
    /// Whether the messages were decoded into columns.
    pub decoded: bool,
}

impl TopicInfo {
    /// Mean message rate over the time range (Hz), if there are at least two messages.
    pub fn rate_hz(&self) -> Option<f64> {
        let (a, b) = self.time_range_ns?;
        (self.count > 1 && b > a).then(|| (self.count - 1) as f64 / ((b - a) as f64 * 1e-9))
    }
}

impl Recording {
    /// A topic, if present.
    pub fn topic(&self, name: &str) -> Option<&TopicData> {
        self.topics.get(name)
    }

    /// A topic that must be present.
    ///
    /// # Errors
    /// [`RecorderError::MissingTopic`] naming the file, the topic and the topics there are.
    pub fn require(&self, name: &str) -> Result<&TopicData, RecorderError> {
        self.topics
            .get(name)
            .ok_or_else(|| RecorderError::MissingTopic {
                path: self.path.clone(),
                topic: name.to_string(),
                available: self.topics.keys().cloned().collect::<Vec<_>>().join(", "),
            })
    }

    /// Schema name of each topic.
    pub fn schema_names(&self) -> BTreeMap<&str, &str> {
        self.topics
            .iter()
            .map(|(t, d)| (t.as_str(), d.info.schema_name.as_str()))
            .collect()
    }

    /// Earliest and latest log time over all topics (ns).
    pub fn time_range_ns(&self) -> Option<(u64, u64)> {
        self.topics
            .values()
            .filter_map(|d| d.info.time_range_ns)
            .reduce(|(a0, b0), (a1, b1)| (a0.min(a1), b0.max(b1)))
    }

    /// Messages over all topics.
    pub fn message_count(&self) -> u64 {
        self.topics.values().map(|d| d.info.count).sum()
    }

    /// What the timestamps count: the `run_info` record's `time_base` when the writer said
    /// (tg-recorder files do: "simulation time, ns", or a wall clock for estimates of real
    /// logs), else judged from the values: stamps after 2001 (above 1e18 ns) are a UNIX wall
    /// clock, as ROS bags have; smaller ones a clock that starts near zero.
    pub fn clock(&self) -> Clock {
        if let Some(base) = self
            .metadata
            .get(topics::RUN_INFO)
            .and_then(|m| m.get("time_base"))
        {
            if base.starts_with("simulation") {
                return Clock::Simulation;
            }
            if base.starts_with("wall") || base.starts_with("UNIX") {
                return Clock::Wall;
            }
        }
        match self.time_range_ns() {
            Some((a, _)) if a >= 1_000_000_000_000_000_000 => Clock::Wall,
            _ => Clock::Relative,
        }
    }
}

/// What a recording's timestamps count ([`Recording::clock`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Simulated time from the episode's start.
    Simulation,
    /// A UNIX wall clock (ns since 1970, UTC): ROS bags, estimates of real logs.
    Wall,
    /// Neither said nor recognisable: a clock starting near zero.
    Relative,
}

impl Clock {
    /// `"simulation"`, `"wall"` or `"relative"`.
    pub fn name(self) -> &'static str {
        match self {
            Clock::Simulation => "simulation",
            Clock::Wall => "wall",
            Clock::Relative => "relative",
        }
    }
}
