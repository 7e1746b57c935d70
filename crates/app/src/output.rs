//! The outputs of a workflow: its folder claimed once, so that two workflows never mix their
//! files, and its output files checked before the work starts, so that none blocks on a FIFO or
//! overwrites an input.

use std::fs::Metadata;
use std::path::Path;

use crate::error::PipelineError;

/// The file that marks a folder as one workflow's outputs, so that another never mixes its
/// files into it.
pub const RUN_MARKER: &str = ".tactile-grasp-run";

/// Creates (or reuses) `dir` as the output folder of `command` ("demo", "bench", "grasp", ...).
///
/// A folder is reused only if it is empty or if the same command wrote it (its [`RUN_MARKER`]
/// names `command`): re-running a workflow refreshes its own outputs, but a `grasp` never lands
/// among a `demo`'s files, nor in a folder that tactile-grasp did not make.
///
/// # Errors
/// [`PipelineError::Invalid`] for a path that is not a directory (a file, a FIFO, a device: the
/// message says which), a folder of another command or a foreign non-empty folder;
/// [`PipelineError::Io`] when the folder or its marker cannot be made.
pub fn claim_out_dir(dir: &Path, command: &str) -> Result<(), PipelineError> {
    let marker = dir.join(RUN_MARKER);
    let io = |action, path: &Path| {
        let path = path.to_path_buf();
        move |source| PipelineError::Io {
            action,
            path,
            source,
        }
    };
    if let Ok(meta) = std::fs::metadata(dir) {
        if !meta.is_dir() {
            return Err(PipelineError::Invalid(format!(
                "the output path {} exists and is {}, not a directory",
                dir.display(),
                tg_input::file_kind(&meta)
            )));
        }
        match std::fs::read_to_string(&marker) {
            Ok(text) => {
                let owner = text.trim();
                if owner != command {
                    return Err(PipelineError::Invalid(format!(
                        "{} holds the outputs of a `{owner}` run: `{command}` would mix its files \
                         into them; give another --out",
                        dir.display()
                    )));
                }
            }
            Err(_) => {
                let mut entries = std::fs::read_dir(dir).map_err(io("list", dir))?;
                if entries.next().is_some() {
                    return Err(PipelineError::Invalid(format!(
                        "the output directory {} is not empty and was not written by \
                         tactile-grasp; give an empty or new --out",
                        dir.display()
                    )));
                }
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(io("create", dir))?;
    std::fs::write(&marker, format!("{command}\n")).map_err(io("write", &marker))
}

/// Refuses `path` as the output file of `what` ("the model", "the samples", ...) before any work
/// starts, as the inputs refuse what is not a regular file.
///
/// A new path is fine, and so is an existing regular file (it is replaced). Refused: a path that
/// exists (following symlinks) as a FIFO (writing would block until a reader came), a device, a
/// socket or a directory, and a path that is the same file as one of `inputs` (same device and
/// inode, or the same canonical path), each given with what it is, e.g. `(data, "the training
/// data given with --data")`: writing there would destroy the input.
///
/// # Errors
/// [`PipelineError::Invalid`] naming the path and why.
pub fn check_out_file(
    path: &Path,
    what: &str,
    inputs: &[(&Path, &str)],
) -> Result<(), PipelineError> {
    let Ok(meta) = std::fs::metadata(path) else {
        // A new path; one that cannot be inspected fails when written, naming the error.
        return Ok(());
    };
    if !meta.is_file() {
        return Err(PipelineError::Invalid(format!(
            "the output path {} is {}: an output must be a regular file or a new path",
            path.display(),
            tg_input::file_kind(&meta)
        )));
    }
    match inputs
        .iter()
        .find(|(input, _)| same_file(path, &meta, input))
    {
        Some((_, role)) => Err(PipelineError::Invalid(format!(
            "the output path {} is {role}: writing {what} there would overwrite it; give \
             another --out",
            path.display()
        ))),
        None => Ok(()),
    }
}

/// Whether the existing `out` (of metadata `out_meta`) and `input` are one file: by device and
/// inode (hard links, bind mounts), else by canonical path.
fn same_file(out: &Path, out_meta: &Metadata, input: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let Ok(m) = std::fs::metadata(input) {
            if (m.dev(), m.ino()) == (out_meta.dev(), out_meta.ino()) {
                return true;
            }
        }
    }
    #[cfg(not(unix))]
    let _ = out_meta;
    matches!((out.canonicalize(), input.canonicalize()), (Ok(a), Ok(b)) if a == b)
}

/// Writes `text` to `path`, naming the file in the error.
///
/// # Errors
/// [`PipelineError::Io`].
pub fn write_file(path: &Path, text: impl AsRef<[u8]>) -> Result<(), PipelineError> {
    std::fs::write(path, text).map_err(|source| PipelineError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })
}
