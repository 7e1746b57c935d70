//! ROS for tactile-grasp: the messages of a ROS arm in CDR, and ROS logs read as recordings.
//!
//! - **Messages** ([`msg`]): `sensor_msgs/msg/JointState` with its header and stamp, decoded
//!   from and encoded to CDR as ROS 2 does, as a Kinova arm's driver publishes them
//!   (`kinova-ros`: `/<robot>_driver/out/joint_state`, joint torques in `effort`).
//! - **Bags** ([`bag`]): ROS 2 bags in MCAP (one `.mcap` file, or a rosbag2 directory of
//!   `metadata.yaml` + the split `*.mcap` files it lists, in its order) read like the project's recordings, with the
//!   JointState topics decoded into columns ([`read_log`]: it extends `tg-recorder`'s reader
//!   with the CDR decoder and the split files). What cannot be read is refused by its content
//!   with the command that converts it: a ROS 1 `.bag` ([`RosError::Ros1Bag`],
//!   [`bag::ROS1_CONVERT`]) or a rosbag2 directory with sqlite3 storage
//!   ([`RosError::Sqlite3Bag`], [`bag::SQLITE3_CONVERT`]).
//! - **Joint logs** ([`JointLog`]): the robot's joint samples, by its joint names, from a ROS 2
//!   bag's JointState topic or from a recording's `/joint_states`, with a chosen clock
//!   ([`TimeSource`]). This is the one reader that accepts either kind of log, so it lives
//!   here, above the recorder: `tg-ros` depends on `tg-recorder`, never the reverse.
//!
//! Live ROS 1 and ROS 2 nodes (a real arm's sensor stream and commands) belong here too, beside
//! the messages they exchange.
//!
//! ```
//! use tg_ros::msg::{Header, JointState};
//! use tg_ros::{JointLog, JointLogOptions, TimeSource};
//!
//! // A ROS 2 bag with one JointState message, written as rosbag2 writes it.
//! let path = std::env::temp_dir().join(format!("tg_ros_lib_{}.mcap", std::process::id()));
//! let mut w = mcap::WriteOptions::new()
//!     .profile("ros2")
//!     .create(std::io::BufWriter::new(std::fs::File::create(&path)?))?;
//! let schema = w.add_schema("sensor_msgs/msg/JointState", "ros2msg", b"")?;
//! let channel = w.add_channel(schema, "/joint_states", "cdr", &Default::default())?;
//! let msg = JointState {
//!     header: Header::default(),
//!     name: vec!["j2".into(), "j1".into(), "finger".into()],
//!     position: vec![0.2, 0.1, 0.0],
//!     velocity: vec![0.0; 3],
//!     effort: vec![-1.5, 0.5, 0.0],
//! };
//! let header = mcap::records::MessageHeader {
//!     channel_id: channel,
//!     sequence: 0,
//!     log_time: 1_000,
//!     publish_time: 1_000,
//! };
//! w.write_to_known_channel(&header, &msg.to_cdr())?;
//! w.finish()?;
//!
//! let options = JointLogOptions {
//!     topic: None,
//!     time: TimeSource::Header,
//!     joints: vec!["j1".into(), "j2".into()],
//! };
//! let log = JointLog::read(&path, &options)?;
//! assert_eq!(log.samples.q, [0.1, 0.2]); // in the robot's joint order
//! assert_eq!(log.samples.tau, [0.5, -1.5]);
//! assert_eq!(log.time_used, TimeSource::Log); // the stamp is zero: the log time is used
//! # std::fs::remove_file(&path).ok();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![warn(missing_docs)]
#![warn(unreachable_pub)]

pub mod bag;
mod error;
pub mod joint_log;
pub mod metadata;
pub mod msg;

pub use bag::{
    detect, read_log, read_log_cancellable, read_log_with_warnings, LogFormat, LogWarning,
};
pub use error::RosError;
pub use joint_log::{JointLog, JointLogOptions, TimeSource};
