//! Every file argument of the command line handed something that is not a file of its kind: a
//! device that never ends (`/dev/zero`), a FIFO (opening it blocks until a writer comes), a
//! directory, a file over its size bound, a CSV line without end. Each must end promptly in a
//! non-zero exit whose message names the file, never in a panic, a hang or an allocation of the
//! device's length (each command runs under a 2 GiB address-space limit).

use std::path::{Path, PathBuf};
use std::process::Command;

/// The address space each command may use: a loader that read `/dev/zero` or an endless line
/// would hit it and abort instead of passing after filling memory.
const ADDRESS_SPACE_BYTES: u64 = 2 << 30;

fn bin() -> Command {
    use std::os::unix::process::CommandExt;
    let mut c = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"));
    c.arg("--quiet");
    // SAFETY: the hook only makes the setrlimit system call between fork and exec.
    unsafe {
        c.pre_exec(|| tg_test_support::set_address_space_limit(ADDRESS_SPACE_BYTES));
    }
    c
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-hostile-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn fifo(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(name);
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    path
}

/// Runs the command and returns its stderr, asserting a clean failure.
fn fails(mut cmd: Command, needles: &[&str]) -> String {
    let out = cmd.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{cmd:?} succeeded");
    assert_eq!(
        out.status.code(),
        Some(1),
        "{cmd:?}: not a clean error exit\n{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{cmd:?} panicked:\n{stderr}");
    for n in needles {
        assert!(stderr.contains(n), "{cmd:?}: stderr lacks '{n}':\n{stderr}");
    }
    stderr
}

/// A bundled object file.
fn can() -> String {
    format!(
        "{}/crates/sim/data/objects/soda_can.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// A valid free-motion CSV of a 6-joint arm with `rows` samples.
fn csv(path: &Path, rows: usize) {
    let mut text = String::from("t");
    for b in ["q", "qd", "tau"] {
        for j in 1..=6 {
            text += &format!(",{b}{j}");
        }
    }
    text.push('\n');
    for i in 0..rows {
        text += &format!("{}", i as f64 * 1e-3);
        for k in 0..18 {
            text += &format!(",{}", ((i * 7 + k) % 13) as f64 * 0.01);
        }
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn devices_and_fifos_are_refused_wherever_a_file_is_read() {
    let dir = scratch("devices");
    let out = dir.join("out");
    let data = dir.join("data.csv");
    csv(&data, 1200);
    let pipe = fifo(&dir, "pipe.toml");
    for bad in [Path::new("/dev/zero"), pipe.as_path(), dir.as_path()] {
        let which = bad.to_str().unwrap();
        let arg = |args: &[&str]| {
            let mut c = bin();
            c.args(args).arg("--out").arg(&out);
            c
        };
        // Object scenes, controller parameters, models, training configurations, object sets.
        fails(arg(&["grasp", "--object", which]), &[which]);
        fails(
            arg(&["grasp", "--object", &can(), "--params", which]),
            &[which],
        );
        fails(
            arg(&["grasp", "--object", &can(), "--model", which]),
            &[which],
        );
        fails(
            arg(&["train", "--data", data.to_str().unwrap(), "--config", which]),
            &[which],
        );
        fails(
            arg(&["bench", "--objects", which, "--trials", "1"]),
            &[which],
        );
        // Data: CSV, recordings and bags are told by content; a directory is read as a
        // rosbag2 directory and refused as one without metadata.
        let data_err = fails(arg(&["train", "--data", which]), &[which]);
        if bad != dir {
            assert!(data_err.contains("not a regular file"), "{data_err}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn files_over_their_bound_are_refused_naming_the_bound() {
    let dir = scratch("large");
    let out = dir.join("out");
    // A TOML object file of 1 MiB + 1 byte: a comment, so only the size is wrong.
    let big = dir.join("big.toml");
    let mut text = "#".repeat((1 << 20) + 1);
    text.push('\n');
    std::fs::write(&big, text).unwrap();
    let big_name = big.to_str().unwrap();
    for args in [
        ["--object", big_name, "--params", "default"],
        ["--object", &can(), "--params", big_name],
    ] {
        let mut c = bin();
        c.current_dir(env!("CARGO_MANIFEST_DIR"))
            .arg("grasp")
            .args(args)
            .arg("--out")
            .arg(&out);
        fails(c, &[big_name, "1048576 bytes"]);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_csv_line_without_end_is_refused_at_its_line() {
    let dir = scratch("csv");
    let data = dir.join("data.csv");
    csv(&data, 1200);
    // Append 1 MB without a line break after the valid rows.
    let mut bytes = std::fs::read(&data).unwrap();
    bytes.extend(std::iter::repeat_n(b'1', 1 << 20));
    std::fs::write(&data, bytes).unwrap();
    let mut c = bin();
    c.args(["train", "--data", data.to_str().unwrap(), "--out"])
        .arg(dir.join("model.safetensors"));
    fails(c, &["data.csv:1202", "longer than 65536 bytes"]);
    std::fs::remove_dir_all(&dir).unwrap();
}
