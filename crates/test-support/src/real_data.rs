//! The real arms' logs of `../shared/data/real/` (read from there, never copied into the
//! repository): where they are, and what a test does when they are not there.

use std::path::{Path, PathBuf};

/// The environment variable that names the folder of the real logs, overriding the default.
pub const REAL_DATA_ENV: &str = "TG_REAL_DATA";

/// The folder of the real logs: `$TG_REAL_DATA`, else `<repository>/../shared/data/real`.
pub fn real_data_dir() -> PathBuf {
    match std::env::var_os(REAL_DATA_ENV) {
        Some(dir) if !dir.is_empty() => PathBuf::from(dir),
        _ => Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../../shared/data/real")
            .components()
            .collect(),
    }
}

/// `relative` inside [`real_data_dir`] when it exists. When it does not, the test FAILS under
/// `CI=true` (a CI run must not pass without the data) and otherwise prints a loud skip
/// message and returns `None`, for the test to return.
pub fn real_data(test: &str, relative: &str) -> Option<PathBuf> {
    let path = real_data_dir().join(relative);
    if path.exists() {
        return Some(path);
    }
    let ci = std::env::var("CI").is_ok_and(|v| v == "true");
    let message = format!(
        "{test}: the real log {} is missing (set {REAL_DATA_ENV} to the folder of \
         ../shared/data/real)",
        path.display()
    );
    assert!(!ci, "{message}; CI=true, so this fails instead of skipping");
    eprintln!("\n*** SKIPPED *** {message}\n");
    None
}
