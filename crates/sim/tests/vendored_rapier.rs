//! `vendor/rapier3d/` against the published rapier3d crate, through the checksum list
//! `vendor/rapier3d/UPSTREAM.sha256` (the published files' SHA-256, written by
//! `scripts/rapier-checksums.sh`): every file meant to be untouched still equals the published
//! one, every file of the vendored tree is either such a file or one of the changed files named
//! in the list's `# patched:` / `# edited:` lines, and every changed file still differs from the
//! published one (a patch that was lost, e.g. by copying a new release over it, shows).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

/// Files of `vendor/rapier3d/` that are this repository's own, not rapier's.
const LOCAL_FILES: [&str; 2] = ["PATCHES.md", "UPSTREAM.sha256"];

fn vendor_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../vendor/rapier3d")
}

/// The checksum list: `untouched` maps a path (relative to `vendor/rapier3d/`) to the published
/// file's SHA-256; `changed` does so for the files changed on purpose.
#[derive(Debug)]
struct Checksums {
    untouched: BTreeMap<String, String>,
    changed: BTreeMap<String, String>,
}

/// `HASH  PATH` (`sha256sum`'s text mode) or `HASH *PATH` (its binary mode).
fn parse_entry(entry: &str) -> Option<(String, String)> {
    let (hash, rest) = entry.split_once(' ')?;
    let path = rest.strip_prefix(' ').or_else(|| rest.strip_prefix('*'))?;
    let hash_ok = hash.len() == 64
        && hash
            .bytes()
            .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
    let path_ok = !path.is_empty()
        && !path.starts_with('/')
        && path
            .split('/')
            .all(|part| !part.is_empty() && part != "." && part != "..")
        && !path.contains('\\');
    (hash_ok && path_ok).then(|| (hash.to_owned(), path.to_owned()))
}

fn read_checksums() -> Checksums {
    let list = vendor_dir().join("UPSTREAM.sha256");
    let text =
        fs::read_to_string(&list).unwrap_or_else(|e| panic!("cannot read {}: {e}", list.display()));
    let mut untouched = BTreeMap::new();
    let mut changed = BTreeMap::new();
    for (number, line) in text.lines().enumerate() {
        let number = number + 1;
        let (entry, is_changed) = if let Some(rest) = line
            .strip_prefix("# patched: ")
            .or_else(|| line.strip_prefix("# edited: "))
        {
            (rest, true)
        } else if line.starts_with('#') || line.trim().is_empty() {
            continue;
        } else {
            (line, false)
        };
        let (hash, path) = parse_entry(entry).unwrap_or_else(|| {
            panic!("UPSTREAM.sha256 line {number}: not `SHA256  relative/path`: {line:?}")
        });
        if untouched.contains_key(&path) || changed.contains_key(&path) {
            panic!("UPSTREAM.sha256 line {number}: {path} is listed twice");
        }
        if is_changed {
            changed.insert(path, hash);
        } else {
            untouched.insert(path, hash);
        }
    }
    assert!(
        untouched.contains_key("src/lib.rs") && !changed.is_empty(),
        "UPSTREAM.sha256 lists no untouched src/lib.rs or no changed file: is it a checksum list \
         of rapier3d written by scripts/rapier-checksums.sh?"
    );
    Checksums { untouched, changed }
}

/// SHA-256 of a vendored file, in lower-case hex; `None` if it cannot be read.
fn sha256_of(path: &str) -> Option<String> {
    let bytes = fs::read(vendor_dir().join(path)).ok()?;
    let mut hex = String::with_capacity(64);
    for byte in Sha256::digest(&bytes) {
        write!(hex, "{byte:02x}").unwrap();
    }
    Some(hex)
}

/// Every non-directory under `dir`, as a `/`-separated path relative to `root`.
fn collect_files(root: &Path, dir: &Path, out: &mut BTreeSet<String>) {
    let entries =
        fs::read_dir(dir).unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()));
    for entry in entries {
        let entry = entry.unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()));
        let path = entry.path();
        let file_type = entry
            .file_type()
            .unwrap_or_else(|e| panic!("cannot stat {}: {e}", path.display()));
        if file_type.is_dir() {
            collect_files(root, &path, out);
        } else {
            let relative = path.strip_prefix(root).unwrap();
            let parts: Vec<String> = relative
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            out.insert(parts.join("/"));
        }
    }
}

fn fail_if_any(problems: &[String], what: &str) {
    assert!(
        problems.is_empty(),
        "{} vendored rapier3d file(s) {what} (regenerate the list with \
         scripts/rapier-checksums.sh only on an upgrade; see vendor/rapier3d/PATCHES.md):\n  {}",
        problems.len(),
        problems.join("\n  ")
    );
}

#[test]
fn untouched_files_equal_the_published_crate() {
    let checksums = read_checksums();
    let mut problems = Vec::new();
    for (path, published) in &checksums.untouched {
        match sha256_of(path) {
            None => problems.push(format!("vendor/rapier3d/{path}: missing or unreadable")),
            Some(actual) if actual != *published => problems.push(format!(
                "vendor/rapier3d/{path}: SHA-256 {actual}, the published file's is {published}"
            )),
            Some(_) => {}
        }
    }
    fail_if_any(&problems, "differ from the published crate");
}

#[test]
fn patched_files_differ_from_the_published_crate() {
    let checksums = read_checksums();
    let mut problems = Vec::new();
    for (path, published) in &checksums.changed {
        match sha256_of(path) {
            None => problems.push(format!("vendor/rapier3d/{path}: missing or unreadable")),
            Some(actual) if actual == *published => problems.push(format!(
                "vendor/rapier3d/{path}: equals the published file (SHA-256 {published}), \
                 but UPSTREAM.sha256 names it as changed: was the patch lost?"
            )),
            Some(_) => {}
        }
    }
    fail_if_any(&problems, "named as patched lost their changes");
}

#[test]
fn every_vendored_file_is_listed() {
    let checksums = read_checksums();
    let root = vendor_dir();
    let mut files = BTreeSet::new();
    collect_files(&root, &root, &mut files);
    assert!(
        files.iter().any(|f| f.starts_with("src/")),
        "no file under {}/src",
        root.display()
    );
    let problems: Vec<String> = files
        .iter()
        .filter(|f| {
            !checksums.untouched.contains_key(*f)
                && !checksums.changed.contains_key(*f)
                && !LOCAL_FILES.contains(&f.as_str())
        })
        .map(|f| {
            format!(
                "vendor/rapier3d/{f}: neither in UPSTREAM.sha256 nor named there as patched \
                 (a new or stray file)"
            )
        })
        .collect();
    fail_if_any(&problems, "are not accounted for");
}
