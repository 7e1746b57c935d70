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
/// directory whose split files, as its `metadata.yaml` lists them, are read in that order into
/// one recording), with the CDR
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
    Ok(read_log_with_warnings(path, options, stop)?.0)
}

/// The MCAP files of a log: the file itself, or the split files of a rosbag2 directory in
/// the order its `metadata.yaml` lists them ([`rosbag2_layout`]).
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
    /// A rosbag2 directory with MCAP storage: the files its `metadata.yaml` lists.
    Rosbag2 {
        /// The files, in the metadata's order.
        files: Vec<PathBuf>,
    },
    /// Anything else (for the command line: a CSV).
    Other,
}

/// Tells what `path` holds: an MCAP file, a rosbag2 directory, or something else.
///
/// # Errors
/// [`RosError::Ros1Bag`] for a ROS 1 bag (magic `#ROSBAG V2.0`, or a `.bag` file of any
/// content), [`RosError::Sqlite3Bag`] for a sqlite3 bag (a `.db3` file, or a directory whose
/// metadata says sqlite3), for a directory the errors of [`rosbag2_layout`],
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

/// The split files of a rosbag2 directory as its `metadata.yaml` lists them, and the `.mcap`
/// files beside it that it does not list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Rosbag2Layout {
    /// `relative_file_paths`, in its order, resolved against the directory.
    pub files: Vec<PathBuf>,
    /// `.mcap` and `.db3` files in the directory that the metadata does not list: not read.
    pub unlisted: Vec<PathBuf>,
}

/// Reads a rosbag2 directory's `metadata.yaml` (within
/// [`metadata::MAX_METADATA_BYTES`](crate::metadata::MAX_METADATA_BYTES)): the files it lists
/// in `relative_file_paths`, in that order, as rosbag2's reader uses them, and the bag files
/// beside them it does not list. A listed name is relative to the directory; the
/// `DIR/name` form older rosbag2 releases (Foxy) wrote is accepted too.
///
/// # Errors
/// [`RecorderError::NotAFile`] for a directory without `metadata.yaml` (a crashed recording:
/// pass its `.mcap` file); [`RosError::Input`] when it cannot be read (not a regular file,
/// too large, not UTF-8); [`RosError::Metadata`] when it is not rosbag2 metadata, lists a path
/// outside the directory, or lists nothing; [`RosError::Sqlite3Bag`] for sqlite3 storage;
/// [`RosError::MissingSplit`] for a listed file that does not exist.
pub fn rosbag2_layout(dir: &Path) -> Result<Rosbag2Layout, RosError> {
    let meta_path = dir.join("metadata.yaml");
    if std::fs::symlink_metadata(&meta_path).is_err() {
        // A crashed recording lacks it: its .mcap file can be read on its own.
        return Err(RecorderError::NotAFile {
            path: dir.to_path_buf(),
            kind: "a directory without metadata.yaml, so not a rosbag2 bag (pass a .mcap file)",
        }
        .into());
    }
    let text = tg_input::read_text(
        &meta_path,
        crate::metadata::MAX_METADATA_BYTES,
        "rosbag2 metadata",
    )?;
    let bad = |message: String| RosError::Metadata {
        path: meta_path.clone(),
        message,
    };
    let meta = match crate::metadata::parse(&text) {
        Ok(m) => m,
        // Whatever its metadata says, .db3 files beside it are sqlite3 storage: say how to
        // convert them rather than what the metadata lacks.
        Err(_) if has_db3(dir) => {
            return Err(RosError::Sqlite3Bag {
                path: dir.to_path_buf(),
            })
        }
        Err(message) => return Err(bad(message)),
    };
    let listed_db3 = meta.relative_file_paths.iter().any(|f| f.ends_with(".db3"));
    if meta.storage_identifier.as_deref() == Some("sqlite3") || listed_db3 {
        return Err(RosError::Sqlite3Bag {
            path: dir.to_path_buf(),
        });
    }
    if meta.relative_file_paths.is_empty() {
        return Err(bad(
            "its relative_file_paths lists no files (an empty bag, or metadata written before \
             the first split)"
                .into(),
        ));
    }
    let mut files = Vec::with_capacity(meta.relative_file_paths.len());
    for name in &meta.relative_file_paths {
        let rel = Path::new(name);
        if !rel
            .components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
        {
            return Err(bad(format!(
                "it lists {name}, which is not a path inside the bag directory"
            )));
        }
        let inside = dir.join(rel);
        // Foxy wrote `DIR/DIR_0.db3`: relative to the directory's parent.
        let foxy = dir.file_name().and_then(|own| {
            let rest = rel.strip_prefix(own).ok()?;
            (!rest.as_os_str().is_empty()).then(|| dir.join(rest))
        });
        let file = match foxy {
            Some(f) if std::fs::symlink_metadata(&inside).is_err() => f,
            _ => inside,
        };
        if std::fs::symlink_metadata(&file).is_err() {
            return Err(RosError::MissingSplit {
                dir: dir.to_path_buf(),
                file: name.clone(),
            });
        }
        if files.contains(&file) {
            return Err(bad(format!("it lists {name} twice")));
        }
        files.push(file);
    }
    let entries = std::fs::read_dir(dir).map_err(|source| RecorderError::Io {
        action: "list",
        path: dir.to_path_buf(),
        source,
    })?;
    let mut unlisted: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            matches!(p.extension().and_then(|e| e.to_str()), Some("mcap" | "db3"))
                && !files.contains(p)
        })
        .take(crate::metadata::MAX_SPLIT_FILES)
        .collect();
    unlisted.sort();
    Ok(Rosbag2Layout { files, unlisted })
}

/// Whether `dir` holds a `.db3` file (sqlite3 storage).
fn has_db3(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries
            .flatten()
            .any(|e| e.path().extension().is_some_and(|x| x == "db3"))
    })
}

/// The `.mcap` files of a rosbag2 directory, in the order its `metadata.yaml` lists them.
fn bag_files(dir: &Path) -> Result<Vec<PathBuf>, RosError> {
    Ok(rosbag2_layout(dir)?.files)
}

/// What a read of a log used less of than it was given: said (on stderr, as a Python
/// warning), not refused, because what was read is still a log.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum LogWarning {
    /// A file ends early (a killed recorder) or is damaged: the log ends there.
    Truncated {
        /// The file cut short (for a rosbag2 directory, the split).
        file: PathBuf,
        /// Bytes of it read.
        bytes_read: u64,
        /// Its size.
        file_bytes: u64,
        /// Whether the stop came after its data section (then no message is lost).
        after_data_end: bool,
        /// The MCAP reader's reason.
        reason: String,
        /// The later split files, not read (the time line would have a hole).
        unread: Vec<PathBuf>,
    },
    /// Bag files in a rosbag2 directory that its `metadata.yaml` does not list: not read.
    Unlisted {
        /// The directory.
        dir: PathBuf,
        /// The files.
        files: Vec<PathBuf>,
    },
}

impl LogWarning {
    /// Whether this is [`LogWarning::Truncated`] (Python's `TruncatedInputWarning`).
    pub fn is_truncation(&self) -> bool {
        matches!(self, LogWarning::Truncated { .. })
    }
}

impl std::fmt::Display for LogWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names = |v: &[PathBuf]| {
            v.iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        };
        match self {
            LogWarning::Truncated {
                file,
                bytes_read,
                file_bytes,
                after_data_end,
                reason,
                unread,
            } => {
                write!(
                    f,
                    "{} is truncated: read {bytes_read} of its {file_bytes} bytes ({reason}); ",
                    file.display()
                )?;
                if *after_data_end {
                    write!(f, "only its summary is damaged, no message is lost")?;
                } else {
                    write!(
                        f,
                        "the messages after that point are lost (`mcap recover` rewrites what \
                         is left)"
                    )?;
                }
                if !unread.is_empty() {
                    write!(
                        f,
                        "; the {} later split file(s) are not read: {}",
                        unread.len(),
                        names(unread)
                    )?;
                }
                Ok(())
            }
            LogWarning::Unlisted { dir, files } => write!(
                f,
                "{}: {} file(s) not listed in its metadata.yaml's relative_file_paths are \
                 ignored: {}",
                dir.display(),
                files.len(),
                names(files)
            ),
        }
    }
}

/// [`read_log_cancellable`] that also returns what the read used less of than it was given
/// ([`LogWarning`]): a file cut short and the split files after it, files of a rosbag2
/// directory its metadata does not list. The readers of the command line and of Python say
/// them; [`read_log`] alone drops them ([`Recording::truncated`] still tells a truncation).
///
/// # Errors
/// As [`read_log_cancellable`].
pub fn read_log_with_warnings(
    path: impl AsRef<Path>,
    options: &ReadOptions,
    stop: &dyn Fn() -> bool,
) -> Result<(Recording, Vec<LogWarning>), RosError> {
    let path = path.as_ref();
    let (files, mut warnings) = if std::fs::metadata(path).is_ok_and(|m| m.is_dir()) {
        let layout = rosbag2_layout(path)?;
        let w = (!layout.unlisted.is_empty()).then(|| LogWarning::Unlisted {
            dir: path.to_path_buf(),
            files: layout.unlisted,
        });
        (layout.files, w.into_iter().collect())
    } else {
        (vec![path.to_path_buf()], Vec::new())
    };
    let rec = reader(options, &ReadLimits::default())
        .stop(stop)
        .read_parts(path, &files, check_head)?;
    if let Some(t) = &rec.truncated {
        let at = files.iter().position(|f| *f == t.file);
        warnings.push(LogWarning::Truncated {
            file: t.file.clone(),
            bytes_read: t.bytes_read,
            file_bytes: std::fs::metadata(&t.file).map_or(0, |m| m.len()),
            after_data_end: t.after_data_end,
            reason: t.reason.clone(),
            unread: at.map_or(Vec::new(), |k| files[k + 1..].to_vec()),
        });
    }
    Ok((rec, warnings))
}

/// Refuses a recording read from a truncated file that holds no message at all: an empty
/// result would read as a log without topics. (`inspect` and `recording_info` still describe
/// such a file: they do not call this.)
///
/// # Errors
/// [`RosError::NothingReadable`].
pub fn require_messages(rec: &Recording) -> Result<(), RosError> {
    match &rec.truncated {
        Some(t) if rec.topics.values().all(|d| d.info.count == 0) => {
            Err(RosError::NothingReadable {
                path: t.file.clone(),
                bytes_read: t.bytes_read,
                reason: t.reason.clone(),
            })
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
