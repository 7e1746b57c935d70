//! Reading files that users hand to tactile-grasp: configuration files, datasets, model files,
//! URDFs and logs.
//!
//! Every loader of the workspace opens its file through [`open_regular`] or reads it whole
//! through [`read_bytes`] / [`read_text`], so that one rule holds everywhere:
//!
//! - only regular files are read: a directory, a FIFO (opening it would block until a writer
//!   appears) or a device such as `/dev/zero` (an endless stream) is refused before a byte is
//!   read;
//! - a whole-file read is bounded: the size is checked before reading and the read stops one
//!   byte past the bound, so a file that grows in between cannot slip through;
//! - the error names the file, what was wrong and the bound in force.
//!
//! The bounds for each kind of file are the constants of this crate, so that the CLI, the
//! Python module and the libraries refuse the same files.
//!
//! ```
//! use tg_input::limits::MAX_CONFIG_BYTES;
//! use tg_input::{read_text, InputFileError};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = std::env::temp_dir().join(format!("tg-input-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let file = dir.join("params.toml");
//! std::fs::write(&file, "v_dz = 0.01\n")?;
//! assert_eq!(read_text(&file, MAX_CONFIG_BYTES, "a parameter file")?, "v_dz = 0.01\n");
//! // A directory is not a parameter file.
//! let err = read_text(&dir, MAX_CONFIG_BYTES, "a parameter file").unwrap_err();
//! assert!(matches!(err, InputFileError::NotARegularFile { kind: "a directory", .. }));
//! std::fs::remove_dir_all(&dir)?;
//! # Ok(()) }
//! ```
#![warn(missing_docs)]
#![warn(unreachable_pub)]

use std::fs::{File, Metadata};
use std::io::{self, BufRead, Read};
use std::path::{Path, PathBuf};

/// The size bounds, one per kind of file users hand in.
pub mod limits {
    /// Bound on a TOML file: object scenes, object sets, controller parameters, training
    /// configurations. The largest bundled one is under 4 KiB.
    pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

    /// Bound on a bias-model file (safetensors). The largest model the trainer accepts (64 joints,
    /// 4096-wide hidden layers, see `tg_calibration::limits`) is far below it; an ensemble of such
    /// models is not.
    pub const MAX_MODEL_BYTES: u64 = 1 << 30;

    /// Bound on a CSV dataset: about 10 million rows of a 6-joint arm (nearly 3 hours at 1 kHz,
    /// 1.5 GB once parsed).
    pub const MAX_CSV_BYTES: u64 = 2 << 30;

    /// Bound on one line of a CSV dataset. A row of the widest accepted arm (64 joints, 193
    /// columns) of 17-significant-digit numbers is under 5 KiB.
    pub const MAX_CSV_LINE_BYTES: usize = 64 << 10;
}

/// Why a file could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum InputFileError {
    /// The operating system refused: missing file, permissions, read error.
    #[error("cannot read {what} {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the file was expected to be ("an object file", ...).
        what: &'static str,
        /// The operating system's error.
        source: io::Error,
    },
    /// The path names a directory, a device or a FIFO.
    #[error("cannot read {what} {path}: it is {kind}, not a regular file")]
    NotARegularFile {
        /// The path.
        path: PathBuf,
        /// What the file was expected to be.
        what: &'static str,
        /// What it is instead ("a directory", "a character device", ...).
        kind: &'static str,
    },
    /// The file is larger than the bound for its kind.
    #[error("cannot read {what} {path}: it has {size} bytes, over the limit of {max} bytes")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// What the file was expected to be.
        what: &'static str,
        /// Its size in bytes (or the bytes read before stopping, if it grew while read).
        size: u64,
        /// The bound in force.
        max: u64,
    },
    /// A text file is not UTF-8.
    #[error("cannot read {what} {path}: not UTF-8 text ({source})")]
    NotUtf8 {
        /// The file.
        path: PathBuf,
        /// What the file was expected to be.
        what: &'static str,
        /// Where the first invalid byte is.
        source: std::str::Utf8Error,
    },
}

impl InputFileError {
    /// The file at fault.
    pub fn path(&self) -> &Path {
        match self {
            Self::Io { path, .. }
            | Self::NotARegularFile { path, .. }
            | Self::TooLarge { path, .. }
            | Self::NotUtf8 { path, .. } => path,
        }
    }

    /// The operating system's error, for [`InputFileError::Io`].
    pub fn io_error(&self) -> Option<&io::Error> {
        match self {
            Self::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

/// Opens `path` for reading if it is a regular file, returning the file and its length.
///
/// The type is checked before opening (opening a FIFO blocks until a writer appears) and again
/// on the opened file (the path may have been replaced in between). For readers that stream
/// the file and bound what they keep themselves (CSV, MCAP).
///
/// # Errors
/// [`InputFileError::Io`] or [`InputFileError::NotARegularFile`], naming the file and `what` it
/// was expected to be.
pub fn open_regular(path: &Path, what: &'static str) -> Result<(File, u64), InputFileError> {
    let io = |source| InputFileError::Io {
        path: path.to_path_buf(),
        what,
        source,
    };
    let check = |meta: &Metadata| {
        if meta.is_file() {
            Ok(())
        } else {
            Err(InputFileError::NotARegularFile {
                path: path.to_path_buf(),
                what,
                kind: file_kind(meta),
            })
        }
    };
    check(&std::fs::metadata(path).map_err(io)?)?;
    let file = File::open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    check(&meta)?;
    Ok((file, meta.len()))
}

/// [`open_regular`], refusing a file longer than `max_bytes` before reading it.
///
/// # Errors
/// As [`open_regular`], and [`InputFileError::TooLarge`].
pub fn open_bounded(
    path: &Path,
    max_bytes: u64,
    what: &'static str,
) -> Result<(File, u64), InputFileError> {
    let (file, len) = open_regular(path, what)?;
    if len > max_bytes {
        return Err(InputFileError::TooLarge {
            path: path.to_path_buf(),
            what,
            size: len,
            max: max_bytes,
        });
    }
    Ok((file, len))
}

/// Reads a regular file of at most `max_bytes` bytes whole.
///
/// # Errors
/// As [`open_regular`], and [`InputFileError::TooLarge`] before reading when the file is
/// larger, or after reading one byte past the bound when it grew while being read.
pub fn read_bytes(
    path: &Path,
    max_bytes: u64,
    what: &'static str,
) -> Result<Vec<u8>, InputFileError> {
    let (file, len) = open_bounded(path, max_bytes, what)?;
    // `len <= max_bytes`, which the caller chose to hold in memory.
    let mut bytes = Vec::with_capacity(usize::try_from(len).unwrap_or(0));
    file.take(max_bytes.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|source| InputFileError::Io {
            path: path.to_path_buf(),
            what,
            source,
        })?;
    if bytes.len() as u64 > max_bytes {
        return Err(InputFileError::TooLarge {
            path: path.to_path_buf(),
            what,
            size: bytes.len() as u64,
            max: max_bytes,
        });
    }
    Ok(bytes)
}

/// Reads a regular UTF-8 text file of at most `max_bytes` bytes whole.
///
/// # Errors
/// As [`read_bytes`], and [`InputFileError::NotUtf8`].
pub fn read_text(
    path: &Path,
    max_bytes: u64,
    what: &'static str,
) -> Result<String, InputFileError> {
    let bytes = read_bytes(path, max_bytes, what)?;
    String::from_utf8(bytes).map_err(|e| InputFileError::NotUtf8 {
        path: path.to_path_buf(),
        what,
        source: e.utf8_error(),
    })
}

/// What a file that is not a regular file is, in words for an error message.
pub fn file_kind(meta: &Metadata) -> &'static str {
    let t = meta.file_type();
    if t.is_file() {
        return "a regular file";
    }
    if t.is_dir() {
        return "a directory";
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    "not a regular file"
}

/// The lines of a text stream, each at most `max_line_bytes` long (without its `\n` or
/// `\r\n`), so that a file without line breaks cannot grow one line without bound.
///
/// Yields `Err` of kind [`io::ErrorKind::InvalidData`] for a line that is too long or not
/// UTF-8, and stops after it.
///
/// ```
/// let text = "t,q1\n0.0,1.0\r\n";
/// let lines: Vec<String> = tg_input::BoundedLines::new(text.as_bytes(), 64)
///     .collect::<Result<_, _>>()
///     .unwrap();
/// assert_eq!(lines, ["t,q1", "0.0,1.0"]);
/// let long = "x".repeat(65);
/// let mut lines = tg_input::BoundedLines::new(long.as_bytes(), 64);
/// assert_eq!(lines.next().unwrap().unwrap_err().kind(), std::io::ErrorKind::InvalidData);
/// assert!(lines.next().is_none());
/// ```
#[derive(Debug)]
pub struct BoundedLines<R> {
    reader: R,
    max_line_bytes: usize,
    buf: Vec<u8>,
    done: bool,
}

impl<R: BufRead> BoundedLines<R> {
    /// Lines of `reader`, each at most `max_line_bytes` long.
    pub fn new(reader: R, max_line_bytes: usize) -> Self {
        Self {
            reader,
            max_line_bytes,
            buf: Vec::new(),
            done: false,
        }
    }
}

impl<R: BufRead> Iterator for BoundedLines<R> {
    type Item = io::Result<String>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        self.buf.clear();
        // Room for the line, a `\r` and the `\n`, plus one byte to see that it is too long.
        let cap = (self.max_line_bytes as u64).saturating_add(3);
        let result = (&mut self.reader)
            .take(cap)
            .read_until(b'\n', &mut self.buf);
        match result {
            Err(e) => {
                self.done = true;
                return Some(Err(e));
            }
            Ok(0) => {
                self.done = true;
                return None;
            }
            Ok(_) => {}
        }
        let had_newline = self.buf.last() == Some(&b'\n');
        if had_newline {
            self.buf.pop();
            if self.buf.last() == Some(&b'\r') {
                self.buf.pop();
            }
        }
        if self.buf.len() > self.max_line_bytes {
            self.done = true;
            return Some(Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("line longer than {} bytes", self.max_line_bytes),
            )));
        }
        match String::from_utf8(std::mem::take(&mut self.buf)) {
            Ok(line) => Some(Ok(line)),
            Err(e) => {
                self.done = true;
                Some(Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!("not UTF-8 text: {}", e.utf8_error()),
                )))
            }
        }
    }
}
