//! The one error type of the ROS crate.

use std::path::PathBuf;

use tg_recorder::RecorderError;

use crate::bag::{ROS1_CONVERT, SQLITE3_CONVERT};

/// Everything that can go wrong when reading a ROS log or a joint log, each naming the file and
/// where it matters the topic or joint.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RosError {
    /// Reading the MCAP files themselves (open, limits, damage, a message that does not
    /// decode): the recorder's error, unchanged.
    #[error(transparent)]
    Recorder(#[from] RecorderError),
    /// A ROS 1 bag (magic `#ROSBAG V2.0`): convert it to a ROS 2 bag with MCAP storage first.
    #[error(
        "{path} is a ROS 1 bag, which is not read directly: convert it to a ROS 2 bag with MCAP \
         storage with `pip install rosbags` and `{}` (IN.bag = this file), then pass OUT",
        ROS1_CONVERT
    )]
    Ros1Bag {
        /// The file.
        path: PathBuf,
    },
    /// A rosbag2 bag with sqlite3 storage (`.db3`): convert it to MCAP storage first.
    #[error(
        "{path} is a rosbag2 bag with sqlite3 storage, which is not read: convert it to MCAP \
         storage with `pip install rosbags` and `{}` (or `ros2 bag convert`), then pass OUT_DIR",
        SQLITE3_CONVERT
    )]
    Sqlite3Bag {
        /// The file or directory.
        path: PathBuf,
    },
    /// A small input file (a rosbag2 `metadata.yaml`) that cannot be read: not a regular
    /// file, over its size bound, not UTF-8.
    #[error(transparent)]
    Input(#[from] tg_input::InputFileError),
    /// A rosbag2 `metadata.yaml` that does not say which files the bag has.
    #[error(
        "{path} is not usable rosbag2 metadata: {message}; `ros2 bag reindex` on the bag \
         directory rewrites it from the files"
    )]
    Metadata {
        /// The `metadata.yaml`.
        path: PathBuf,
        /// What is wrong, with the line.
        message: String,
    },
    /// A file the rosbag2 metadata lists (`relative_file_paths`) does not exist.
    #[error(
        "rosbag2 bag {dir}: its metadata.yaml lists {file}, which does not exist (a split \
         that was moved or deleted; `ros2 bag reindex` rewrites the metadata from the files \
         that are there)"
    )]
    MissingSplit {
        /// The bag directory.
        dir: PathBuf,
        /// The name as listed.
        file: String,
    },
    /// A truncated file in which not one message could be read.
    #[error(
        "{path} is truncated after {bytes_read} bytes ({reason}) and holds no complete \
         message: there is nothing to read"
    )]
    NothingReadable {
        /// The file.
        path: PathBuf,
        /// Bytes read before the damage.
        bytes_read: u64,
        /// The MCAP reader's reason.
        reason: String,
    },
    /// Two entries of one JointState message carry the same joint name: which one holds the
    /// joint's values is unknowable.
    #[error(
        "recording {path}, topic {topic}: message {index} (log time {log_time_ns} ns) names \
         joint {joint} twice"
    )]
    DuplicateJoint {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's index in the topic (0-based).
        index: usize,
        /// Its log time.
        log_time_ns: u64,
        /// The repeated name.
        joint: String,
    },
    /// The time stamps of a joint-state topic cannot be the sample times: not strictly
    /// increasing, partly zero, negative, in another unit than the log time, or at a rate no
    /// arm driver publishes at. The message says which and the option that fixes it.
    #[error("recording {path}, topic {topic}: {message}")]
    Stamps {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What is wrong, with the message index, the values and the fix (`--time`).
        message: String,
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hints_carry_their_conversion_command() {
        let e = RosError::Ros1Bag {
            path: "old.bag".into(),
        };
        assert_eq!(
            e.to_string(),
            "old.bag is a ROS 1 bag, which is not read directly: convert it to a ROS 2 bag with \
             MCAP storage with `pip install rosbags` and `rosbags-convert --src IN.bag --dst OUT \
             --dst-storage mcap` (IN.bag = this file), then pass OUT"
        );
        let e = RosError::Sqlite3Bag {
            path: "bag_dir".into(),
        };
        assert!(e
            .to_string()
            .contains("`rosbags-convert --src IN_DIR --dst OUT_DIR --dst-storage mcap`"));
        // The recorder's errors pass through unchanged.
        let e = RosError::from(RecorderError::NotMcap {
            path: "x.mcap".into(),
            reason: "no header record".into(),
        });
        assert_eq!(
            e.to_string(),
            "x.mcap is not a readable MCAP recording: no header record"
        );
    }
}
