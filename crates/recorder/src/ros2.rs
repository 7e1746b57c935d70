//! ROS logs as input: ROS 2 bags in MCAP (one `.mcap` file, or a rosbag2 directory of
//! `metadata.yaml` + `*.mcap`) with `sensor_msgs/msg/JointState` messages in CDR, as a Kinova
//! arm's driver publishes them (`kinova-ros`: `/<robot>_driver/out/joint_state`, joint torques in
//! `effort`).
//!
//! - The messages are decoded with `cdr-encoding` (RustDDS's serde CDR) into [`JointState`];
//!   [`read_recording`](crate::read_recording) turns them into [`Columns`] like any topic
//!   (`header.stamp.sec`, `name[0]`, `position[0]`, `effort[0]`, ...).
//! - [`JointLog`] picks the JointState topic (given, or the only one), matches the message's joint
//!   names to the robot's (URDF) names in any order, ignores the other joints (the fingers), and
//!   gives the samples in the robot's joint order with a chosen clock ([`TimeSource`]).
//! - What cannot be read is a typed error naming the file and topic: a ROS 1 `.bag`
//!   ([`RecorderError::Ros1Bag`], with the conversion command [`ROS1_CONVERT`]), a rosbag2
//!   directory with sqlite3 storage ([`RecorderError::Sqlite3Bag`], [`SQLITE3_CONVERT`]), a
//!   topic that is not a JointState ([`RecorderError::NotJointState`]), a missing joint
//!   ([`RecorderError::MissingJoint`]).

use std::fmt::Write as _;
use std::io::Read;
use std::path::{Path, PathBuf};

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

use crate::error::RecorderError;
use crate::reader::{Columns, FreeMotionColumns, Recording, TopicData};
use crate::topics;

/// The ROS 2 schema name of joint states.
pub const SCHEMA_ROS2_JOINT_STATE: &str = "sensor_msgs/msg/JointState";
/// The MCAP message encoding of ROS 2 messages.
pub const ENCODING_CDR: &str = "cdr";

/// The one-line conversion of a ROS 1 bag into a ROS 2 bag with MCAP storage, with the PyPI
/// package `rosbags` (`pip install rosbags`); `IN.bag` and `OUT` are placeholders.
pub const ROS1_CONVERT: &str = "rosbags-convert --src IN.bag --dst OUT --dst-storage mcap";
/// The conversion of a rosbag2 directory with sqlite3 storage into MCAP storage, with the same
/// `rosbags` package (ROS 2's own `ros2 bag convert` does it too).
pub const SQLITE3_CONVERT: &str = "rosbags-convert --src IN_DIR --dst OUT_DIR --dst-storage mcap";

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds within the second.
    pub nanosec: u32,
}

impl Time {
    /// The stamp in ns since its epoch, `None` before it (a negative time).
    pub fn to_ns(self) -> Option<u64> {
        let ns = i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec);
        u64::try_from(ns).ok()
    }

    /// A stamp from ns; saturates past 2038 (ROS 2's `int32` seconds).
    pub fn from_ns(ns: u64) -> Self {
        Time {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken.
    pub stamp: Time,
    /// The frame the data is in (empty for joint states).
    pub frame_id: String,
}

/// `sensor_msgs/msg/JointState`: per named joint, position (rad), velocity (rad/s) and effort
/// (N m for revolute joints; the Kinova driver puts the measured joint torques there). Each array
/// is either empty or as long as `name`.
///
/// ```
/// use tg_recorder::ros2::{JointState, Header};
/// let msg = JointState {
///     header: Header::default(),
///     name: vec!["j1".into()],
///     position: vec![0.5],
///     velocity: vec![0.0],
///     effort: vec![-1.25],
/// };
/// let cdr = msg.to_cdr();
/// assert_eq!(&cdr[..4], &[0, 1, 0, 0]); // CDR little endian
/// assert_eq!(JointState::from_cdr(&cdr).unwrap(), msg);
/// ```
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities.
    pub velocity: Vec<f64>,
    /// Efforts.
    pub effort: Vec<f64>,
}

impl JointState {
    /// Decodes a CDR message as ROS 2 writes it: a 4-byte encapsulation header (representation
    /// `0x0000` CDR big endian or `0x0001` little endian, then two option bytes), then the
    /// plain-CDR body, aligned from its own start.
    ///
    /// # Errors
    /// A message shorter than its header, another representation (XCDR2, parameter lists), or
    /// a body that is not a JointState; the text says which.
    pub fn from_cdr(data: &[u8]) -> Result<Self, String> {
        if data.len() < 4 {
            return Err(format!(
                "{} bytes, fewer than the 4-byte CDR encapsulation header",
                data.len()
            ));
        }
        let body = &data[4..];
        let decoded = match (data[0], data[1]) {
            (0, 0) => cdr_encoding::from_bytes::<JointState, BigEndian>(body),
            (0, 1) => cdr_encoding::from_bytes::<JointState, LittleEndian>(body),
            (a, b) => {
                return Err(format!(
                    "CDR representation {a:#04x}{b:02x} is not plain CDR (0x0000 or 0x0001)"
                ))
            }
        };
        decoded
            .map(|(msg, _)| msg)
            .map_err(|e| format!("not a sensor_msgs/msg/JointState in CDR: {e}"))
    }

    /// Encodes as ROS 2 does: CDR little endian with its encapsulation header.
    pub fn to_cdr(&self) -> Vec<u8> {
        let mut out = vec![0, 1, 0, 0];
        // Serialising owned strings and f64 vectors into a Vec cannot fail.
        out.extend(
            cdr_encoding::to_vec::<JointState, LittleEndian>(self)
                .expect("a JointState always serialises"),
        );
        out
    }

    /// Hands every field to `sink` as a column path and a value, in the layout of
    /// [`Columns`]: `header.stamp.sec`, `header.stamp.nanosec`, `header.frame_id`, `name[i]`,
    /// `position[i]`, `velocity[i]`, `effort[i]`.
    pub(crate) fn leaves<E>(
        &self,
        sink: &mut dyn FnMut(&str, crate::reader::Leaf<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        use crate::reader::Leaf;
        sink(
            "header.stamp.sec",
            Leaf::Number(f64::from(self.header.stamp.sec)),
        )?;
        sink(
            "header.stamp.nanosec",
            Leaf::Number(f64::from(self.header.stamp.nanosec)),
        )?;
        sink("header.frame_id", Leaf::Text(&self.header.frame_id))?;
        let mut path = String::with_capacity(16);
        for (i, n) in self.name.iter().enumerate() {
            path.clear();
            let _ = write!(path, "name[{i}]");
            sink(&path, Leaf::Text(n))?;
        }
        for (field, values) in [
            ("position", &self.position),
            ("velocity", &self.velocity),
            ("effort", &self.effort),
        ] {
            for (i, v) in values.iter().enumerate() {
                path.clear();
                let _ = write!(path, "{field}[{i}]");
                sink(&path, Leaf::Number(*v))?;
            }
        }
        Ok(())
    }
}

/// Whether messages of this encoding and schema are decoded into columns.
pub(crate) fn is_ros2_joint_state(message_encoding: &str, schema_name: &str) -> bool {
    message_encoding == ENCODING_CDR && schema_name == SCHEMA_ROS2_JOINT_STATE
}

const ROS1_MAGIC: &[u8] = b"#ROSBAG V";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";

/// Refuses a file that is a ROS 1 bag or a sqlite3 database (a rosbag2 `.db3`), by its first
/// bytes, before anything parses it as MCAP or CSV.
pub(crate) fn check_not_foreign_bag(path: &Path, head: &[u8]) -> Result<(), RecorderError> {
    if head.starts_with(ROS1_MAGIC) {
        return Err(RecorderError::Ros1Bag {
            path: path.to_path_buf(),
        });
    }
    if head.starts_with(SQLITE_MAGIC) {
        return Err(RecorderError::Sqlite3Bag {
            path: path.to_path_buf(),
        });
    }
    Ok(())
}

/// What a path holds, by its content (never by its extension alone).
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum LogFormat {
    /// An MCAP file (the project's recordings, a ROS 2 bag file).
    Mcap,
    /// A rosbag2 directory with MCAP storage: its `.mcap` files in order.
    Rosbag2 {
        /// The files, split order.
        files: Vec<PathBuf>,
    },
    /// Anything else (for the command line: a CSV).
    Other,
}

/// Tells what `path` holds: an MCAP file, a rosbag2 directory, or something else.
///
/// # Errors
/// [`RecorderError::Ros1Bag`] for a ROS 1 bag (magic `#ROSBAG V2.0`, or a `.bag` file of any
/// content), [`RecorderError::Sqlite3Bag`] for a sqlite3 bag (a `.db3` file, or a directory
/// holding only those), [`RecorderError::NotABag`] for a directory without bag files,
/// [`RecorderError::Io`] when the path cannot be read.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("tg_detect_{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let bag = dir.join("old.bag");
/// std::fs::write(&bag, b"#ROSBAG V2.0\n").unwrap();
/// let err = tg_recorder::ros2::detect(&bag).unwrap_err();
/// assert!(err.to_string().contains("rosbags-convert"));
/// # std::fs::remove_dir_all(&dir).ok();
/// ```
pub fn detect(path: &Path) -> Result<LogFormat, RecorderError> {
    let io = |source| RecorderError::Io {
        action: "open",
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Ok(LogFormat::Rosbag2 {
            files: bag_files(path)?,
        });
    }
    if !meta.is_file() {
        // Devices and FIFOs: the reader names what they are.
        return Ok(LogFormat::Mcap);
    }
    let mut head = [0u8; 16];
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut got = 0;
    while got < head.len() {
        match file.read(&mut head[got..]).map_err(io)? {
            0 => break,
            n => got += n,
        }
    }
    let head = &head[..got];
    check_not_foreign_bag(path, head)?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    if head.starts_with(b"\x89MCAP") {
        return Ok(LogFormat::Mcap);
    }
    match ext {
        "bag" => Err(RecorderError::Ros1Bag {
            path: path.to_path_buf(),
        }),
        "db3" => Err(RecorderError::Sqlite3Bag {
            path: path.to_path_buf(),
        }),
        "mcap" => Ok(LogFormat::Mcap), // the reader says why it is not one
        _ => Ok(LogFormat::Other),
    }
}

/// The `.mcap` files of a rosbag2 directory, in split order (`name_0.mcap`, `name_1.mcap`, ...,
/// numerically, so `_10` follows `_9`).
pub(crate) fn bag_files(dir: &Path) -> Result<Vec<PathBuf>, RecorderError> {
    let entries = std::fs::read_dir(dir).map_err(|source| RecorderError::Io {
        action: "list",
        path: dir.to_path_buf(),
        source,
    })?;
    let (mut mcap, mut db3, mut has_metadata) = (Vec::new(), 0usize, false);
    for e in entries.flatten() {
        let p = e.path();
        has_metadata |= p.file_name().is_some_and(|n| n == "metadata.yaml");
        match p.extension().and_then(|e| e.to_str()) {
            Some("mcap") if p.is_file() => mcap.push(p),
            Some("db3") => db3 += 1,
            _ => {}
        }
    }
    if !has_metadata {
        // A crashed recording lacks it: its .mcap file can be read on its own.
        return Err(RecorderError::NotAFile {
            path: dir.to_path_buf(),
            kind: "a directory without metadata.yaml, so not a rosbag2 bag (pass a .mcap file)",
        });
    }
    if mcap.is_empty() {
        if db3 > 0 {
            return Err(RecorderError::Sqlite3Bag {
                path: dir.to_path_buf(),
            });
        }
        return Err(RecorderError::NotABag {
            path: dir.to_path_buf(),
            reason: "its metadata.yaml lists neither .mcap nor .db3 files beside it".into(),
        });
    }
    mcap.sort_by_key(|p| split_key(p));
    Ok(mcap)
}

/// Sorts `bag_3.mcap` before `bag_10.mcap`: the stem without its trailing digits, then their
/// value.
fn split_key(p: &Path) -> (String, u64, String) {
    let stem = p
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("")
        .to_string();
    let digits = stem.len() - stem.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    let (base, num) = stem.split_at(stem.len() - digits);
    (base.to_string(), num.parse().unwrap_or(0), stem.clone())
}

/// Which clock a [`JointLog`]'s times come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TimeSource {
    /// The message's `header.stamp` (when the driver read the sensors). The default; when every
    /// stamp is zero (a driver that does not stamp) the log time is used and
    /// [`JointLog::time_note`] says so.
    #[default]
    Header,
    /// The MCAP log time (when the recorder received the message).
    Log,
}

impl TimeSource {
    /// `"header"` or `"log"`.
    pub fn name(self) -> &'static str {
        match self {
            TimeSource::Header => "header",
            TimeSource::Log => "log",
        }
    }

    /// Parses `"header"` or `"log"`.
    pub fn from_name(name: &str) -> Option<Self> {
        match name {
            "header" => Some(TimeSource::Header),
            "log" => Some(TimeSource::Log),
            _ => None,
        }
    }
}

/// What [`JointLog::read`] takes from a log.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct JointLogOptions {
    /// The topic; `None`: the only JointState topic of the log.
    pub topic: Option<String>,
    /// The clock of the samples.
    pub time: TimeSource,
    /// The robot's joint names (URDF), in chain order: the samples come in this order, other
    /// joints of the messages (the fingers) are ignored. Empty: the message's own names and
    /// order.
    pub joints: Vec<String>,
}

/// Joint samples from a log: a ROS 2 bag's JointState topic or the project's own
/// `/joint_states`, in the robot's joint order.
#[derive(Debug, Clone, PartialEq)]
pub struct JointLog {
    /// The samples; `t` in seconds since [`start_ns`](Self::start_ns).
    pub samples: FreeMotionColumns,
    /// The absolute time of the first sample, ns (the log's epoch: UNIX time for ROS bags).
    pub start_ns: u64,
    /// The topic read.
    pub topic: String,
    /// Its schema name.
    pub schema_name: String,
    /// The clock the times come from (after any fallback).
    pub time_used: TimeSource,
    /// Why the clock differs from the one asked for, if it does.
    pub time_note: Option<String>,
}

/// Joint-state schemas a [`JointLog`] reads.
fn is_joint_state_schema(schema: &str) -> bool {
    schema == SCHEMA_ROS2_JOINT_STATE || schema == topics::SCHEMA_JOINT_STATES
}

fn topic_list(rec: &Recording, filter: impl Fn(&TopicData) -> bool) -> String {
    let v: Vec<String> = rec
        .topics
        .values()
        .filter(|d| filter(d))
        .map(|d| format!("{} ({})", d.info.topic, schema_or_none(&d.info.schema_name)))
        .collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}

fn schema_or_none(s: &str) -> &str {
    if s.is_empty() {
        "no schema"
    } else {
        s
    }
}

impl JointLog {
    /// Reads the joint samples of a log: a ROS 2 bag (MCAP file or rosbag2 directory) or a
    /// recording of this project. Only the chosen topic is decoded.
    ///
    /// # Errors
    /// As [`read_recording`](crate::read_recording) and [`from_recording`](Self::from_recording).
    pub fn read(path: impl AsRef<Path>, options: &JointLogOptions) -> Result<Self, RecorderError> {
        let path = path.as_ref();
        // A first pass without decoding finds the topic, so that only it is decoded.
        let topic = match &options.topic {
            Some(t) => t.clone(),
            None => {
                let index = crate::read_recording_with(
                    path,
                    &crate::ReadOptions {
                        decode: false,
                        topics: None,
                    },
                )?;
                Self::choose_topic(&index, None)?.to_string()
            }
        };
        let mut wanted = vec![topic.clone()];
        if topic == topics::JOINT_STATES {
            wanted.push(topics::JOINT_TORQUES.to_string());
        }
        let rec = crate::read_recording_with(
            path,
            &crate::ReadOptions {
                decode: true,
                topics: Some(wanted),
            },
        )?;
        Self::from_recording(
            &rec,
            &JointLogOptions {
                topic: Some(topic),
                ..options.clone()
            },
        )
    }

    /// The topic to read: `requested`, which must be a joint-state topic, or else the only
    /// ROS 2 JointState topic, or else the project's `/joint_states`.
    fn choose_topic<'r>(
        rec: &'r Recording,
        requested: Option<&str>,
    ) -> Result<&'r str, RecorderError> {
        if let Some(t) = requested {
            let d = rec.require(t)?;
            if !is_joint_state_schema(&d.info.schema_name) {
                return Err(RecorderError::NotJointState {
                    path: rec.path.clone(),
                    topic: t.to_string(),
                    schema: schema_or_none(&d.info.schema_name).to_string(),
                });
            }
            return Ok(&d.info.topic);
        }
        let ros: Vec<&TopicData> = rec
            .topics
            .values()
            .filter(|d| d.info.schema_name == SCHEMA_ROS2_JOINT_STATE)
            .collect();
        if let [only] = ros[..] {
            return Ok(&only.info.topic);
        }
        if ros.is_empty() {
            return match rec.topic(topics::JOINT_STATES) {
                Some(d) if d.info.schema_name == topics::SCHEMA_JOINT_STATES => Ok(&d.info.topic),
                _ => Err(RecorderError::NoJointStateTopic {
                    path: rec.path.clone(),
                    topics: topic_list(rec, |_| true),
                }),
            };
        }
        Err(RecorderError::SeveralJointStateTopics {
            path: rec.path.clone(),
            topics: topic_list(rec, |d| d.info.schema_name == SCHEMA_ROS2_JOINT_STATE),
        })
    }

    /// The joint samples of a recording read with the chosen topic decoded.
    ///
    /// # Errors
    /// [`RecorderError::NotJointState`] for a topic of another schema;
    /// [`RecorderError::NoJointStateTopic`] / [`RecorderError::SeveralJointStateTopics`] without
    /// a topic when there is none or more than one, listing the candidates with their schemas;
    /// [`RecorderError::MissingJoint`] for a robot joint a message lacks;
    /// [`RecorderError::BadTopic`] naming the field for undecoded messages, an array whose
    /// length differs from `name`'s, or no effort.
    pub fn from_recording(
        rec: &Recording,
        options: &JointLogOptions,
    ) -> Result<Self, RecorderError> {
        let topic = Self::choose_topic(rec, options.topic.as_deref())?.to_string();
        let d = rec.require(&topic)?;
        if d.info.schema_name == topics::SCHEMA_JOINT_STATES {
            return Self::from_own_recording(rec, d, options);
        }
        let bad = |message: String| RecorderError::BadTopic {
            path: rec.path.clone(),
            topic: topic.clone(),
            message,
        };
        if !d.info.decoded {
            return Err(if d.info.message_encoding != ENCODING_CDR {
                RecorderError::Undecodable {
                    path: rec.path.clone(),
                    topic: topic.clone(),
                    schema: d.info.schema_name.clone(),
                    encoding: d.info.message_encoding.clone(),
                }
            } else {
                bad("messages were not decoded (read with decoding on for this topic)".into())
            });
        }
        let c = &d.columns;
        let names = text_columns(c, "name");
        let fields = ["position", "velocity", "effort"].map(|f| numeric_columns(c, f));
        let sec = c.get("header.stamp.sec");
        let nsec = c.get("header.stamp.nanosec");
        let stamp_ns = |row: usize| -> Option<u64> {
            let (s, n) = (sec?[row], nsec?[row]);
            (s.is_finite() && n.is_finite() && s >= 0.0)
                .then(|| s as u64 * 1_000_000_000 + n as u64)
        };
        let (time_used, time_note) = match options.time {
            TimeSource::Log => (TimeSource::Log, None),
            TimeSource::Header => {
                if (0..c.len()).all(|r| stamp_ns(r).is_none_or(|t| t == 0)) && !c.is_empty() {
                    (
                        TimeSource::Log,
                        Some(format!(
                            "every header.stamp of {topic} is zero: used the log time instead"
                        )),
                    )
                } else {
                    (TimeSource::Header, None)
                }
            }
        };
        // The joints to take, by name: the robot's, or the first message's own.
        let wanted: Vec<String> = if options.joints.is_empty() {
            (0..names.len())
                .map(|i| names[i].first().cloned().unwrap_or_default())
                .collect()
        } else {
            options.joints.clone()
        };
        let dof = wanted.len();
        let mut out = FreeMotionColumns {
            joint_names: wanted.clone(),
            t: Vec::with_capacity(c.len()),
            q: Vec::with_capacity(c.len() * dof),
            qd: Vec::with_capacity(c.len() * dof),
            tau: Vec::with_capacity(c.len() * dof),
            skipped: 0,
        };
        let mut start_ns = None;
        let mut slots = vec![0usize; dof];
        for row in 0..c.len() {
            let log_ns = c.t_ns()[row];
            let n = names.iter().take_while(|col| !col[row].is_empty()).count();
            for (j, joint) in wanted.iter().enumerate() {
                slots[j] = (0..n).find(|&k| names[k][row] == *joint).ok_or_else(|| {
                    RecorderError::MissingJoint {
                        path: rec.path.clone(),
                        topic: topic.clone(),
                        joint: joint.clone(),
                        log_time_ns: log_ns,
                        available: (0..n)
                            .map(|k| names[k][row].as_str())
                            .collect::<Vec<_>>()
                            .join(", "),
                    }
                })?;
            }
            for (f, cols) in ["position", "velocity", "effort"].iter().zip(&fields) {
                if let Some(j) = (0..dof).find(|&j| slots[j] >= cols.len()) {
                    return Err(bad(format!(
                        "message at log time {log_ns} ns has no {f}[{}] for joint {} ({f} is \
                         required{})",
                        slots[j],
                        wanted[j],
                        if *f == "effort" {
                            ": the measured joint torques"
                        } else {
                            ""
                        }
                    )));
                }
            }
            let t_ns = match time_used {
                TimeSource::Header => stamp_ns(row).ok_or_else(|| {
                    bad(format!(
                        "message at log time {log_ns} ns has a negative or missing header.stamp"
                    ))
                })?,
                TimeSource::Log => log_ns,
            };
            let value = |f: usize, j: usize| fields[f][slots[j]][row];
            if !(0..dof).all(|j| (0..3).all(|f| value(f, j).is_finite())) {
                out.skipped += 1;
                continue;
            }
            let t0 = *start_ns.get_or_insert(t_ns);
            // In integers first: UNIX ns as f64 would be 256 ns coarse.
            out.t.push((t_ns as i128 - t0 as i128) as f64 * 1e-9);
            for j in 0..dof {
                out.q.push(value(0, j));
            }
            for j in 0..dof {
                out.qd.push(value(1, j));
            }
            for j in 0..dof {
                out.tau.push(value(2, j));
            }
        }
        if out.is_empty() && !c.is_empty() {
            return Err(bad(format!(
                "none of its {} messages has finite position, velocity and effort for every \
                 joint of {}",
                c.len(),
                wanted.join(", ")
            )));
        }
        Ok(JointLog {
            samples: out,
            start_ns: start_ns.unwrap_or(0),
            topic,
            schema_name: d.info.schema_name.clone(),
            time_used,
            time_note,
        })
    }

    /// The project's own `/joint_states` (+ `/joint_torques`): log time is the stamp.
    fn from_own_recording(
        rec: &Recording,
        d: &TopicData,
        options: &JointLogOptions,
    ) -> Result<Self, RecorderError> {
        let mut c = FreeMotionColumns::from_recording(rec)?;
        if !options.joints.is_empty() && options.joints != c.joint_names {
            let dof = c.dof();
            let mut slots = Vec::with_capacity(options.joints.len());
            for joint in &options.joints {
                slots.push(
                    c.joint_names
                        .iter()
                        .position(|n| n == joint)
                        .ok_or_else(|| RecorderError::MissingJoint {
                            path: rec.path.clone(),
                            topic: d.info.topic.clone(),
                            joint: joint.clone(),
                            log_time_ns: c.t.first().map_or(0, |t| crate::secs_to_ns(*t)),
                            available: c.joint_names.join(", "),
                        })?,
                );
            }
            let pick = |buf: &[f64]| -> Vec<f64> {
                buf.chunks(dof)
                    .flat_map(|row| slots.iter().map(move |&s| row[s]))
                    .collect()
            };
            c = FreeMotionColumns {
                joint_names: options.joints.clone(),
                q: pick(&c.q),
                qd: pick(&c.qd),
                tau: pick(&c.tau),
                t: c.t,
                skipped: c.skipped,
            };
        }
        let start_ns = c.t.first().map_or(0, |t| crate::secs_to_ns(*t));
        let t0 = c.t.first().copied().unwrap_or(0.0);
        for t in &mut c.t {
            *t -= t0;
        }
        Ok(JointLog {
            samples: c,
            start_ns,
            topic: d.info.topic.clone(),
            schema_name: d.info.schema_name.clone(),
            time_used: TimeSource::Log,
            time_note: (options.time == TimeSource::Header).then(|| {
                "a tactile-grasp recording has no header stamps: its log time is the sample time".into()
            }),
        })
    }
}

fn text_columns<'c>(c: &'c Columns, field: &str) -> Vec<&'c [String]> {
    let mut v = Vec::new();
    while let Some(col) = c.text(&format!("{field}[{}]", v.len())) {
        v.push(col);
    }
    v
}

fn numeric_columns<'c>(c: &'c Columns, field: &str) -> Vec<&'c [f64]> {
    let mut v = Vec::new();
    while let Some(col) = c.get(&format!("{field}[{}]", v.len())) {
        v.push(col);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg() -> JointState {
        JointState {
            header: Header {
                stamp: Time {
                    sec: 1_765_324_800,
                    nanosec: 5,
                },
                frame_id: "base".into(),
            },
            name: vec!["a".into(), "bb".into()],
            position: vec![1.5, -2.0],
            velocity: vec![],
            effort: vec![0.25, 1e-300],
        }
    }

    #[test]
    fn cdr_round_trips_in_both_byte_orders() {
        let m = msg();
        let le = m.to_cdr();
        assert_eq!(JointState::from_cdr(&le).unwrap(), m);
        let mut be = vec![0, 0, 0, 0];
        be.extend(cdr_encoding::to_vec::<JointState, BigEndian>(&m).unwrap());
        assert_ne!(be[4..], le[4..]);
        assert_eq!(JointState::from_cdr(&be).unwrap(), m);
        // The body is aligned from its own start: sec (4), nanosec (4), then the frame id.
        assert_eq!(&le[4..8], &1_765_324_800i32.to_le_bytes());
    }

    #[test]
    fn bad_cdr_is_an_error_not_a_panic() {
        let le = msg().to_cdr();
        assert!(JointState::from_cdr(&le[..3])
            .unwrap_err()
            .contains("4-byte"));
        let mut xcdr2 = le.clone();
        xcdr2[1] = 0x07;
        assert!(JointState::from_cdr(&xcdr2)
            .unwrap_err()
            .contains("not plain CDR"));
        for cut in [5, 12, 20, le.len() - 1] {
            assert!(JointState::from_cdr(&le[..cut]).is_err(), "cut at {cut}");
        }
        // A sequence length far beyond the message.
        let mut huge = le.clone();
        let at: usize = 4 + 8 + 4 + 5; // after the stamp and "base\0"
        let at = at.next_multiple_of(4);
        huge[at..at + 4].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(JointState::from_cdr(&huge).is_err());
    }

    #[test]
    fn split_files_sort_numerically() {
        let mut v: Vec<PathBuf> = ["b_10.mcap", "b_9.mcap", "b_0.mcap", "b_1.mcap"]
            .iter()
            .map(PathBuf::from)
            .collect();
        v.sort_by_key(|p| split_key(p));
        let names: Vec<_> = v.iter().map(|p| p.to_str().unwrap()).collect();
        assert_eq!(names, ["b_0.mcap", "b_1.mcap", "b_9.mcap", "b_10.mcap"]);
    }

    #[test]
    fn time_sources_and_stamps() {
        for t in [TimeSource::Header, TimeSource::Log] {
            assert_eq!(TimeSource::from_name(t.name()), Some(t));
        }
        assert_eq!(TimeSource::from_name("wall"), None);
        let t = Time::from_ns(1_765_324_800_000_000_123);
        assert_eq!(t.to_ns(), Some(1_765_324_800_000_000_123));
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_ns(),
            None
        );
    }
}
