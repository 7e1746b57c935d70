//! The one error type of the recorder crate.

use std::path::PathBuf;

/// Everything that can go wrong when recording or reading a run.
///
/// Each variant names its culprit: the file, and where it matters the topic, field or frame.
/// Tick-side checks ([`Recorder::record_joint_states`](crate::Recorder::record_joint_states) and
/// friends) return the variants whose fields are `&'static str` or numbers, so that an error on
/// the 1 kHz path does not allocate either.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecorderError {
    /// The recording file could not be created, opened or read.
    #[error("cannot {action} recording {path}: {source}")]
    Io {
        /// What was being done ("create", "open", "read").
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed (disk full, closed file, ...).
    #[error("cannot write recording {path}{}: {source}", topic_suffix(.topic))]
    Write {
        /// The file.
        path: PathBuf,
        /// The topic being written, when the failure happened on a message.
        topic: Option<&'static str>,
        /// What the `mcap` crate said.
        #[source]
        source: mcap::McapError,
    },
    /// The file does not start like an MCAP file, or nothing in it could be read.
    #[error("{path} is not a readable MCAP recording: {reason}")]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        reason: String,
    },
    /// A message on a JSON channel is not valid JSON (a writer bug or a damaged, CRC-less file).
    #[error("recording {path}, topic {topic}: message at log time {log_time_ns} ns is not valid JSON: {source}")]
    Decode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's log time.
        log_time_ns: u64,
        /// What serde_json said.
        #[source]
        source: serde_json::Error,
    },
    /// A topic that the caller needs is not in the recording.
    #[error("recording {path} has no topic {topic} (it has: {available})")]
    MissingTopic {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The topics of the recording, comma separated.
        available: String,
    },
    /// A topic lacks a field the caller needs, or its messages are inconsistent.
    #[error("recording {path}, topic {topic}: {message}")]
    BadTopic {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A per-joint vector does not fit [`MAX_JOINTS`](crate::MAX_JOINTS), or its length differs
    /// from the recording's joint count.
    #[error("{topic}: field {field} has {actual} values, expected {expected}")]
    WrongLength {
        /// The topic the message was for.
        topic: &'static str,
        /// The field.
        field: &'static str,
        /// The length the recording was configured with (or the capacity).
        expected: usize,
        /// The length given.
        actual: usize,
    },
    /// The recorder was configured inconsistently (no joints, too many frames, duplicate names).
    #[error("invalid recorder configuration: {message}")]
    Config {
        /// What is wrong, naming the joint, frame or entity.
        message: String,
    },
    /// The path names something other than a regular file (a device such as `/dev/zero`, a
    /// FIFO, a directory), which could block the reader or never end.
    #[error("{path} is not a regular file ({kind}); a recording must be one")]
    NotAFile {
        /// The path.
        path: PathBuf,
        /// What it is instead, e.g. "character device".
        kind: &'static str,
    },
    /// Something in the file is over one of the [`ReadLimits`](crate::ReadLimits): the file
    /// size, a record or message length, a JSON message's nesting depth or leaf count, a
    /// topic's column count. The reader refuses before allocating for it.
    #[error(
        "recording {path}: {what} is {actual}, over the limit of {limit} \
         (raise ReadLimits::{setting} and use read_recording_limited to read it)"
    )]
    LimitExceeded {
        /// The file.
        path: PathBuf,
        /// What is too large, with its place in the file (topic, log time or byte offset).
        what: String,
        /// Its size (bytes, levels, leaves or columns, as `what` says).
        actual: u64,
        /// The limit.
        limit: u64,
        /// The [`ReadLimits`](crate::ReadLimits) field that sets the limit.
        setting: &'static str,
    },
    /// A ROS 1 bag (magic `#ROSBAG V2.0`): convert it to a ROS 2 bag with MCAP storage first.
    #[error(
        "{path} is a ROS 1 bag, which is not read directly: convert it to a ROS 2 bag with MCAP \
         storage with `pip install rosbags` and `{}` (IN.bag = this file), then pass OUT",
        crate::ros2::ROS1_CONVERT
    )]
    Ros1Bag {
        /// The file.
        path: PathBuf,
    },
    /// A rosbag2 bag with sqlite3 storage (`.db3`): convert it to MCAP storage first.
    #[error(
        "{path} is a rosbag2 bag with sqlite3 storage, which is not read: convert it to MCAP \
         storage with `pip install rosbags` and `{}` (or `ros2 bag convert`), then pass OUT_DIR",
        crate::ros2::SQLITE3_CONVERT
    )]
    Sqlite3Bag {
        /// The file or directory.
        path: PathBuf,
    },
    /// A directory that is not a rosbag2 bag.
    #[error("{path} is a directory but not a rosbag2 bag: {reason}")]
    NotABag {
        /// The directory.
        path: PathBuf,
        /// What it lacks.
        reason: String,
    },
    /// The topic asked for joint states has another schema.
    #[error(
        "recording {path}, topic {topic}: schema {schema} is not sensor_msgs/msg/JointState \
         (or foxglove.JointStates)"
    )]
    NotJointState {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its schema name.
        schema: String,
    },
    /// No topic given, and the log has no joint-state topic.
    #[error(
        "recording {path} has no sensor_msgs/msg/JointState topic; choose one with --topic \
         (topics: {topics})"
    )]
    NoJointStateTopic {
        /// The file.
        path: PathBuf,
        /// Every topic with its schema.
        topics: String,
    },
    /// No topic given, and the log has several JointState topics.
    #[error(
        "recording {path} has several sensor_msgs/msg/JointState topics; choose one with \
         --topic: {topics}"
    )]
    SeveralJointStateTopics {
        /// The file.
        path: PathBuf,
        /// The JointState topics with their schema.
        topics: String,
    },
    /// A joint of the robot is not in a JointState message.
    #[error(
        "recording {path}, topic {topic}: the message at log time {log_time_ns} ns has no joint \
         {joint} (it has: {available})"
    )]
    MissingJoint {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The robot joint (URDF name) not found.
        joint: String,
        /// The message's log time.
        log_time_ns: u64,
        /// The names in the message, comma separated.
        available: String,
    },
    /// A topic whose messages this reader cannot decode (neither JSON nor a CDR JointState).
    #[error(
        "recording {path}, topic {topic}: messages of schema {schema} in encoding {encoding} \
         cannot be decoded (JSON messages and CDR sensor_msgs/msg/JointState can)"
    )]
    Undecodable {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its schema name.
        schema: String,
        /// Its message encoding.
        encoding: String,
    },
    /// A CDR message that is not what its schema says.
    #[error("recording {path}, topic {topic}: message at log time {log_time_ns} ns: {reason}")]
    CdrDecode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's log time.
        log_time_ns: u64,
        /// What the decoder said.
        reason: String,
    },
    /// The logger thread stopped (after a write error or a panic); `finish` reports why.
    #[error("the logger thread of recording {path} has stopped; call finish() for the cause")]
    LoggerStopped {
        /// The file.
        path: PathBuf,
    },
}

fn topic_suffix(topic: &Option<&'static str>) -> String {
    topic.map(|t| format!(", topic {t}")).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_culprit() {
        let e = RecorderError::WrongLength {
            topic: "/joint_states",
            field: "position",
            expected: 6,
            actual: 7,
        };
        assert_eq!(
            e.to_string(),
            "/joint_states: field position has 7 values, expected 6"
        );
        let e = RecorderError::MissingTopic {
            path: "run.mcap".into(),
            topic: "/joint_states".into(),
            available: "/events".into(),
        };
        assert_eq!(
            e.to_string(),
            "recording run.mcap has no topic /joint_states (it has: /events)"
        );
        let e = RecorderError::Write {
            path: "run.mcap".into(),
            topic: Some("/tf"),
            source: mcap::McapError::UnexpectedEof,
        };
        assert!(e
            .to_string()
            .starts_with("cannot write recording run.mcap, topic /tf: "));
    }
}
