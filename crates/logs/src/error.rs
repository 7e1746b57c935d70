//! The readers' error: every variant names the file and the field at fault.

use std::path::PathBuf;

/// Why a log could not be read. Each variant names the file; the field is the text file's
/// quantity (`positions`, `time`) or the archive's array (`torques`), with the line, sample or
/// joint where one applies.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file is missing, unreadable, not a regular file or too large.
    #[error(transparent)]
    Input(#[from] tg_input::InputFileError),
    /// A line of a text file is not a number.
    #[error("{path}: line {line} ({field}): '{text}' is not a number")]
    Number {
        /// The file.
        path: PathBuf,
        /// What the file holds.
        field: String,
        /// 1-based line.
        line: usize,
        /// The text of the line.
        text: String,
    },
    /// A file or array holds another number of values than the log needs.
    #[error("{path}: {field}: {actual} values, expected {expected} ({why})")]
    Count {
        /// The file.
        path: PathBuf,
        /// The file's quantity or the array.
        field: String,
        /// Values needed.
        expected: usize,
        /// Values found.
        actual: usize,
        /// Where the expectation comes from.
        why: String,
    },
    /// A value is NaN or infinite.
    #[error("{path}: {field}: sample {sample}, joint {joint}: {value} is not finite")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// The quantity or the array.
        field: String,
        /// 0-based sample.
        sample: usize,
        /// 1-based joint (0 for a time stamp).
        joint: usize,
        /// The value.
        value: f64,
    },
    /// The time stamps do not strictly increase.
    #[error(
        "{path}: {field}: sample {sample} (t = {t} s) does not come after sample {} (t = {previous} s): \
         the stamps must strictly increase",
        sample - 1
    )]
    TimeNotIncreasing {
        /// The file.
        path: PathBuf,
        /// The quantity or the array.
        field: String,
        /// 0-based sample whose stamp is not above the one before.
        sample: usize,
        /// Its stamp, s.
        t: f64,
        /// The stamp before, s.
        previous: f64,
    },
    /// An `.npy` array of an archive is malformed or of another dtype or shape.
    #[error("{path}: array '{array}': {message}")]
    Npy {
        /// The archive.
        path: PathBuf,
        /// The array's name.
        array: String,
        /// What is wrong.
        message: String,
    },
    /// An array the log needs is not in the archive.
    #[error("{path}: no array '{array}' in the archive (it holds: {present})")]
    MissingArray {
        /// The archive.
        path: PathBuf,
        /// The array's name.
        array: String,
        /// The arrays it has, comma-separated.
        present: String,
    },
    /// The file is not a readable zip archive.
    #[error("{path}: not a readable .npz (zip) archive: {message}")]
    Archive {
        /// The file.
        path: PathBuf,
        /// The zip reader's message.
        message: String,
    },
    /// A path of no supported format.
    #[error("{path}: {message}")]
    UnknownFormat {
        /// The path.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The values were read but the data set refused them (a CSV's errors, values outside the
    /// physical ranges of [`tg_calibration::limits`]).
    #[error("{path}: {source}")]
    Dataset {
        /// The file or folder.
        path: PathBuf,
        /// The data set's error (naming the field, sample and joint).
        #[source]
        source: Box<tg_calibration::CalibrationError>,
    },
}

impl LogError {
    /// The file or folder at fault.
    pub fn path(&self) -> &std::path::Path {
        match self {
            LogError::Input(e) => e.path(),
            LogError::Number { path, .. }
            | LogError::Count { path, .. }
            | LogError::NonFinite { path, .. }
            | LogError::TimeNotIncreasing { path, .. }
            | LogError::Npy { path, .. }
            | LogError::MissingArray { path, .. }
            | LogError::Archive { path, .. }
            | LogError::UnknownFormat { path, .. }
            | LogError::Dataset { path, .. } => path,
        }
    }
}
