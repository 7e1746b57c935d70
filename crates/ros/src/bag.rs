//! ROS 2 bags read as recordings: one `.mcap` file, or a rosbag2 directory of a
//! `metadata.yaml` and split `*.mcap` files, with their CDR `sensor_msgs/msg/JointState` topics decoded
//! ([`read_log`]); and the bags that are not read, refused by their content with the command
//! that converts them: ROS 1 bags ([`ROS1_CONVERT`]) and rosbag2 sqlite3 storage
//! ([`SQLITE3_CONVERT`]).
//!
//! [`read_log`] reads the project's own recordings too (they are MCAP files of JSON messages),
//! so it is the one reader of any log a user hands in.

use std::io::Read;
use std::path::{Path, PathBuf};

use tg_recorder::read::{MessageDecoder, Reader};
use tg_recorder::{ReadLimits, ReadOptions, RecorderError, Recording};

use crate::error::RosError;
use crate::msg::JointStateDecoder;

/// The one-line conversion of a ROS 1 bag into a ROS 2 bag with MCAP storage, with the PyPI
/// package `rosbags` (`pip install rosbags`); `IN.bag` and `OUT` are placeholders.
pub const ROS1_CONVERT: &str = "rosbags-convert --src IN.bag --dst OUT --dst-storage mcap";
/// The conversion of a rosbag2 directory with sqlite3 storage into MCAP storage, with the same
/// `rosbags` package (ROS 2's own `ros2 bag convert` does it too).
pub const SQLITE3_CONVERT: &str = "rosbags-convert --src IN_DIR --dst OUT_DIR --dst-storage mcap";

const ROS1_MAGIC: &[u8] = b"#ROSBAG V";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";
const MCAP_MAGIC: &[u8] = b"\x89MCAP";

/// The message decoders of ROS 2 bags, beside the recorder's JSON.
const DECODERS: &[&dyn MessageDecoder] = &[&JointStateDecoder];

/// Reads a log: a recording of this project or a ROS 2 bag (an MCAP file, or a rosbag2
/// directory whose split files are read in order into one recording), with the CDR
/// `sensor_msgs/msg/JointState` topics decoded as `header.stamp.sec`, `name[0]`,
/// `position[0]`, `effort[0]`, ... beside the JSON ones, within the default [`ReadLimits`]
/// (for larger files, the same with other limits:
/// `bag::reader(options, &limits).read_parts(path, &bag::parts(path)?, bag::check_head)`).
///
/// # Errors
/// [`RosError::Ros1Bag`] / [`RosError::Sqlite3Bag`] for a file whose first bytes are a ROS 1
/// bag or a sqlite3 database, with the conversion command; for a directory, as [`detect`];
/// otherwise the recorder's errors ([`RosError::Recorder`]), as
/// [`tg_recorder::read_recording_with`].
pub fn read_log(path: impl AsRef<Path>, options: &ReadOptions) -> Result<Recording, RosError> {
    read_log_cancellable(path, options, &|| false)
}

/// [`read_log`] that ends with [`RecorderError::Cancelled`] once `stop` returns `true` (Ctrl-C,
/// a cancellation token's `is_cancelled`), asked every few thousand records while the files are
/// read ([`Reader::stop`]).
///
/// # Errors
/// As [`read_log`], and [`RecorderError::Cancelled`].
pub fn read_log_cancellable(
    path: impl AsRef<Path>,
    options: &ReadOptions,
    stop: &dyn Fn() -> bool,
) -> Result<Recording, RosError> {
    let path = path.as_ref();
    reader(options, &ReadLimits::default())
        .stop(stop)
        .read_parts(path, &parts(path)?, check_head)
}

/// The MCAP files of a log: the file itself, or the split files of a rosbag2 directory in
/// order.
///
/// # Errors
/// For a directory, as [`detect`].
pub fn parts(path: &Path) -> Result<Vec<PathBuf>, RosError> {
    if std::fs::metadata(path).is_ok_and(|m| m.is_dir()) {
        bag_files(path)
    } else {
        Ok(vec![path.to_path_buf()])
    }
}

/// The recorder's reader with the decoders of ROS 2 messages: what [`read_log`] reads with.
pub fn reader<'a>(options: &'a ReadOptions, limits: &'a ReadLimits) -> Reader<'a> {
    Reader::new(options, limits).decoders(DECODERS)
}

/// Refuses a file that is a ROS 1 bag or a sqlite3 database (a rosbag2 `.db3`), by its first
/// bytes, before anything parses it as MCAP or CSV: the check of
/// [`Reader::read_parts`](tg_recorder::read::Reader::read_parts).
///
/// # Errors
/// [`RosError::Ros1Bag`], [`RosError::Sqlite3Bag`].
pub fn check_head(path: &Path, head: &[u8]) -> Result<(), RosError> {
    if head.starts_with(ROS1_MAGIC) {
        return Err(RosError::Ros1Bag {
            path: path.to_path_buf(),
        });
    }
    if head.starts_with(SQLITE_MAGIC) {
        return Err(RosError::Sqlite3Bag {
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
/// [`RosError::Ros1Bag`] for a ROS 1 bag (magic `#ROSBAG V2.0`, or a `.bag` file of any
/// content), [`RosError::Sqlite3Bag`] for a sqlite3 bag (a `.db3` file, or a directory
/// holding only those), [`RosError::NotABag`] for a directory without bag files,
/// [`RecorderError::Io`] when the path cannot be read.
///
/// ```
/// let dir = std::env::temp_dir().join(format!("tg_detect_{}", std::process::id()));
/// std::fs::create_dir_all(&dir).unwrap();
/// let bag = dir.join("old.bag");
/// std::fs::write(&bag, b"#ROSBAG V2.0\n").unwrap();
/// let err = tg_ros::bag::detect(&bag).unwrap_err();
/// assert!(err.to_string().contains("rosbags-convert"));
/// # std::fs::remove_dir_all(&dir).ok();
/// ```
pub fn detect(path: &Path) -> Result<LogFormat, RosError> {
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
    check_head(path, head)?;
    if head.starts_with(MCAP_MAGIC) {
        return Ok(LogFormat::Mcap);
    }
    match path.extension().and_then(|e| e.to_str()).unwrap_or("") {
        "bag" => Err(RosError::Ros1Bag {
            path: path.to_path_buf(),
        }),
        "db3" => Err(RosError::Sqlite3Bag {
            path: path.to_path_buf(),
        }),
        "mcap" => Ok(LogFormat::Mcap), // the reader says why it is not one
        _ => Ok(LogFormat::Other),
    }
}

/// The `.mcap` files of a rosbag2 directory, in split order (`name_0.mcap`, `name_1.mcap`, ...,
/// numerically, so `_10` follows `_9`).
fn bag_files(dir: &Path) -> Result<Vec<PathBuf>, RosError> {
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
        }
        .into());
    }
    if mcap.is_empty() {
        if db3 > 0 {
            return Err(RosError::Sqlite3Bag {
                path: dir.to_path_buf(),
            });
        }
        return Err(RosError::NotABag {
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

#[cfg(test)]
mod tests {
    use super::*;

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
    fn foreign_bags_are_told_by_their_first_bytes() {
        let p = Path::new("x");
        assert!(matches!(
            check_head(p, b"#ROSBAG V2.0\n"),
            Err(RosError::Ros1Bag { .. })
        ));
        assert!(matches!(
            check_head(p, b"SQLite format 3\0"),
            Err(RosError::Sqlite3Bag { .. })
        ));
        assert!(check_head(p, b"\x89MCAP0\r\n").is_ok());
        assert!(check_head(p, b"").is_ok());
    }
}
