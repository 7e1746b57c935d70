//! Where the real arms' logs are: the real logs' folder, read from where it is and never copied
//! into a repository.
//!
//! The folder is `$TG_REAL_DATA` when set (and not empty), else the first `shared/data/real`
//! that exists in an ancestor of one of the start folders, tried in order (the folder itself
//! first, then its parent, ...). The command line starts from the current directory and the
//! executable's folder; the tests (`tg-test-support`) from the repository root, so a worktree
//! nested a few folders deep and a clone beside the shared folder both find it.

use std::path::{Path, PathBuf};

/// The environment variable that names the folder.
pub const REAL_DATA_ENV: &str = "TG_REAL_DATA";

/// The folder's path below an ancestor of a start folder.
pub const BELOW_ANCESTOR: [&str; 3] = ["shared", "data", "real"];

/// The real logs' folder could not be found.
#[derive(Debug, thiserror::Error)]
#[error(
    "the real logs' folder {path} does not exist ({how}); set {REAL_DATA_ENV} or give the \
     folder holding franka-panda-gaz2019/ and kuka-lwr4-flobaroid/"
)]
pub struct RealDataMissing {
    /// The folder looked for (the given one, or the last candidate of the search).
    pub path: PathBuf,
    /// How it was chosen, in words.
    pub how: String,
}

/// `dir/shared/data/real`.
fn below(dir: &Path) -> PathBuf {
    BELOW_ANCESTOR
        .iter()
        .fold(dir.to_path_buf(), |p, s| p.join(s))
}

/// The first existing `shared/data/real` in an ancestor of the `starts`, in order.
pub fn find_in_ancestors(starts: &[PathBuf]) -> Option<PathBuf> {
    starts
        .iter()
        .flat_map(|s| s.ancestors().map(below))
        .find(|p| p.is_dir())
}

/// `$TG_REAL_DATA` when set and not empty.
pub fn from_env() -> Option<PathBuf> {
    std::env::var_os(REAL_DATA_ENV)
        .filter(|d| !d.is_empty())
        .map(PathBuf::from)
}

/// `$TG_REAL_DATA`, else [`find_in_ancestors`] of `starts`, else `None`.
pub fn real_data_root(starts: &[PathBuf]) -> Option<PathBuf> {
    from_env().or_else(|| find_in_ancestors(starts))
}

/// The folder to read: `explicit` when given, else `$TG_REAL_DATA`, else the search from the
/// current directory and the executable's folder; it must be a directory.
///
/// # Errors
/// [`RealDataMissing`] naming the folder (or the search) and [`REAL_DATA_ENV`].
pub fn locate(explicit: Option<&Path>) -> Result<PathBuf, RealDataMissing> {
    let (path, how) = if let Some(dir) = explicit {
        (dir.to_path_buf(), "given with --data".to_string())
    } else if let Some(dir) = from_env() {
        (dir, format!("from {REAL_DATA_ENV}"))
    } else {
        let starts: Vec<PathBuf> = std::env::current_dir()
            .ok()
            .into_iter()
            .chain(
                std::env::current_exe()
                    .ok()
                    .and_then(|e| e.parent().map(Path::to_path_buf)),
            )
            .collect();
        match find_in_ancestors(&starts) {
            Some(dir) => (dir, String::new()),
            None => (
                below(starts.first().map_or(Path::new("."), PathBuf::as_path)),
                format!(
                    "no shared/data/real in an ancestor of the current directory or the \
                     executable's folder, and {REAL_DATA_ENV} is not set"
                ),
            ),
        }
    };
    if path.is_dir() {
        Ok(path)
    } else {
        Err(RealDataMissing { path, how })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("tg-real-data-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn the_search_finds_the_nearest_ancestors_folder_and_nothing_else() {
        let dir = scratch("search");
        let deep = dir.join("a/b/c");
        std::fs::create_dir_all(&deep).unwrap();
        // Nothing under `dir` yet (the machine may have one above the temp folder).
        assert!(!matches!(
            find_in_ancestors(std::slice::from_ref(&deep)),
            Some(p) if p.starts_with(&dir)
        ));
        let near = dir.join("a/shared/data/real");
        std::fs::create_dir_all(&near).unwrap();
        std::fs::create_dir_all(dir.join("shared/data/real")).unwrap();
        assert_eq!(
            find_in_ancestors(std::slice::from_ref(&deep)),
            Some(near.clone())
        );
        // The first start that finds one wins.
        let other = scratch("search-other");
        std::fs::create_dir_all(other.join("shared/data/real")).unwrap();
        assert_eq!(
            find_in_ancestors(&[other.clone(), deep]),
            Some(other.join("shared/data/real"))
        );
        std::fs::remove_dir_all(&dir).unwrap();
        std::fs::remove_dir_all(&other).unwrap();
    }

    #[test]
    fn a_missing_given_folder_is_an_error_naming_it_and_the_variable() {
        let dir = scratch("missing");
        let missing = dir.join("nope");
        let e = locate(Some(&missing)).unwrap_err();
        assert_eq!(e.path, missing);
        let text = e.to_string();
        assert!(
            text.contains("nope") && text.contains(REAL_DATA_ENV),
            "{text}"
        );
        assert_eq!(locate(Some(&dir)).unwrap(), dir);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
