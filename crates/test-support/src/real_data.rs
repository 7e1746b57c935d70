//! Where the real arms' logs are (the real logs' folder, `TG_REAL_DATA`; read from there, never
//! copied into the repository), and the rule for tests that read them: when the folder is
//! missing such a test FAILS under `CI=true` and prints a loud skip message otherwise.
//!
//! The folder is `$TG_REAL_DATA` when set (and not empty), else the first `shared/data/real`
//! that exists in an ancestor of the repository root (the workspace root, its parent, ...), so
//! a worktree nested a few folders deep and a clone beside the shared folder both find it.
//! `tests/python/conftest.py` applies the same rule for the Python tests.

use std::path::{Path, PathBuf};

/// The environment variable that overrides the folder.
pub const REAL_DATA_ENV: &str = "TG_REAL_DATA";

/// The folder's path below an ancestor of the repository root.
const BELOW_ANCESTOR: [&str; 3] = ["shared", "data", "real"];

/// The repository root: this crate is `<root>/crates/test-support`.
fn repository_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .components()
        .collect()
}

/// `$TG_REAL_DATA`, else the first existing `shared/data/real` in an ancestor of the repository
/// root (the root itself first), else `<root>/../shared/data/real` (missing: for the messages).
pub fn real_data_root() -> PathBuf {
    if let Some(dir) = std::env::var_os(REAL_DATA_ENV).filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    let root = repository_root();
    let below = |a: &Path| {
        BELOW_ANCESTOR
            .iter()
            .fold(a.to_path_buf(), |p, s| p.join(s))
    };
    root.ancestors()
        .map(below)
        .find(|p| p.is_dir())
        .unwrap_or_else(|| below(root.parent().unwrap_or(&root)))
}

/// The file or folder `relative` under [`real_data_root`], or `None` after a loud skip
/// message on stderr when it is missing, for the test to return.
///
/// # Panics
/// When it is missing and `CI=true`: a test on the real logs must not pass by skipping in CI.
pub fn real_data(relative: &str) -> Option<PathBuf> {
    let path = real_data_root().join(relative);
    if path.exists() {
        return Some(path);
    }
    let message = format!(
        "the real-data file {} is missing (set {REAL_DATA_ENV} to the folder holding \
         franka-panda-gaz2019/ and kuka-lwr4-flobaroid/)",
        path.display()
    );
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{message}; under CI=true this is a failure, not a skip");
    }
    eprintln!("\n*** SKIPPED: {message} ***\n");
    None
}
