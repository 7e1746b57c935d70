//! The output folder of a workflow: claimed once, so that two workflows never mix their files.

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
/// [`PipelineError::Invalid`] for a path that is not a directory, a folder of another command or
/// a foreign non-empty folder; [`PipelineError::Io`] when the folder or its marker cannot be
/// made.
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
    if dir.exists() {
        if !dir.is_dir() {
            return Err(PipelineError::Invalid(format!(
                "the output path {} exists and is not a directory",
                dir.display()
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
