//! Where the real arms' logs are (`../shared/data/real/`, never copied into the repository),
//! and the rule for tests that read them: when the folder is missing such a test FAILS under
//! `CI=true` and prints a loud skip message otherwise.

use std::path::PathBuf;

/// The environment variable that overrides the folder.
pub const REAL_DATA_ENV: &str = "TG_REAL_DATA";

/// `$TG_REAL_DATA`, else `<workspace root>/../shared/data/real`.
pub fn real_data_root() -> PathBuf {
    if let Some(dir) = std::env::var_os(REAL_DATA_ENV) {
        return PathBuf::from(dir);
    }
    // This crate is `<root>/crates/test-support`.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("..");
    root.join("..").join("shared").join("data").join("real")
}

/// The file or folder `relative` under [`real_data_root`], or `None` after a loud skip
/// message on stderr when it is missing.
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
