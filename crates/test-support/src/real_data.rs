//! Where the real arms' logs are (the real logs' folder, `TG_REAL_DATA`; read from there, never
//! copied into the repository), and the rule for tests that read them: when the folder is
//! missing such a test FAILS under `CI=true` and prints a loud skip message otherwise.
//!
//! The folder is found by `tg_logs::real_data` (the command line's rule) from the repository
//! root: `$TG_REAL_DATA` when set (and not empty), else the first `shared/data/real` that exists
//! in an ancestor of the repository root (the workspace root, its parent, ...), so a worktree
//! nested a few folders deep and a clone beside the shared folder both find it.
//! `tests/python/conftest.py` applies the same rule for the Python tests.

use std::path::{Path, PathBuf};

/// The environment variable that overrides the folder ([`tg_logs::real_data::REAL_DATA_ENV`]).
pub use tg_logs::real_data::REAL_DATA_ENV;

/// The repository root: this crate is `<root>/crates/test-support`.
fn repository_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .components()
        .collect()
}

/// [`tg_logs::real_data::real_data_root`] from the repository root, else
/// `<root>/../shared/data/real` (missing: for the messages).
pub fn real_data_root() -> PathBuf {
    let root = repository_root();
    tg_logs::real_data::real_data_root(std::slice::from_ref(&root)).unwrap_or_else(|| {
        tg_logs::real_data::BELOW_ANCESTOR
            .iter()
            .fold(root.parent().unwrap_or(&root).to_path_buf(), |p, s| {
                p.join(s)
            })
    })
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
