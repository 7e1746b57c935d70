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
    /// A per-joint vector does not fit [`MAX_JOINTS`](crate::messages::MAX_JOINTS), or its length differs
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
    /// A message that a [`MessageDecoder`](crate::read::MessageDecoder) found not to be what
    /// its schema says (a CDR message of ROS 2 bags, in `tg-ros`).
    #[error("recording {path}, topic {topic}: message at log time {log_time_ns} ns: {reason}")]
    MessageDecode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's log time.
        log_time_ns: u64,
        /// What the decoder said.
        reason: String,
    },
    /// The caller's stop predicate ([`Reader::stop`](crate::read::Reader::stop): Ctrl-C, a
    /// cancellation token) asked the read to end before the file was read.
    #[error("reading recording {path} was cancelled after {bytes_read} bytes")]
    Cancelled {
        /// The file being read.
        path: PathBuf,
        /// Bytes of it read before the stop.
        bytes_read: u64,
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
