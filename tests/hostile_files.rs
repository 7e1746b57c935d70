//! Every file argument of the command line handed something that is not a file of its kind: a
//! device that never ends (`/dev/zero`), a FIFO (opening it blocks until a writer comes), a
//! directory, a file over its size bound, a CSV line without end. Each must end promptly in a
//! non-zero exit whose message names the file, never in a panic, a hang or an allocation of the
//! device's length (each command runs under a 2 GiB address-space limit). Output paths are held
//! to the same: a FIFO, a device or an input named as an output is refused before the work.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The longest a refused command may run: one that opened a FIFO would wait for ever.
const TIMEOUT: Duration = Duration::from_secs(30);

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

/// Runs the command and returns its stderr, asserting a clean failure within [`TIMEOUT`].
fn fails(mut cmd: Command, needles: &[&str]) -> String {
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut pipe = child.stderr.take().unwrap();
    // Read aside: a child blocked on a full pipe would never exit.
    let reader = std::thread::spawn(move || {
        let mut bytes = Vec::new();
        pipe.read_to_end(&mut bytes).unwrap();
        bytes
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > TIMEOUT {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("{cmd:?} still ran after {TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stderr = String::from_utf8_lossy(&reader.join().unwrap()).into_owned();
    assert!(!status.success(), "{cmd:?} succeeded");
    assert_eq!(
        status.code(),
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

#[test]
fn outputs_refuse_fifos_inputs_and_other_commands_folders() {
    let dir = scratch("outputs");
    let data = dir.join("data.csv");
    csv(&data, 1200);
    let d = data.to_str().unwrap();
    // A model for estimate: model-based is a least-squares fit, quick on 1200 rows.
    let model = dir.join("model.safetensors");
    let trained = bin()
        .args(["train", "--kind", "model-based", "--data", d, "--out"])
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        trained.status.success(),
        "{}",
        String::from_utf8_lossy(&trained.stderr)
    );
    let m = model.to_str().unwrap();
    // A FIFO as the output of each command: refused before the work, not blocked after it.
    for (name, args) in [
        ("pipe.csv", &["collect", "--duration", "1"][..]),
        (
            "pipe.safetensors",
            &["train", "--kind", "model-based", "--data", d],
        ),
        ("pipe", &["estimate", "--data", d, "--model", m]),
    ] {
        let pipe = fifo(&dir, name);
        let mut c = bin();
        c.args(args).arg("--out").arg(&pipe);
        fails(c, &[pipe.to_str().unwrap(), "a FIFO"]);
    }
    // The training data as the model's output, by name or by a hard link: refused, untouched.
    let before = std::fs::read(&data).unwrap();
    let link = dir.join("link.csv");
    std::fs::hard_link(&data, &link).unwrap();
    for out in [d, link.to_str().unwrap()] {
        let mut c = bin();
        c.args(["train", "--kind", "model-based", "--data", d, "--out", out]);
        fails(c, &[out, "the training data given with --data"]);
    }
    assert_eq!(std::fs::read(&data).unwrap(), before, "the data changed");
    // estimate claims its folder as grasp does: a demo's outputs are not mixed with its files.
    let demo = dir.join("demo");
    std::fs::create_dir_all(&demo).unwrap();
    std::fs::write(demo.join(tg_app::output::RUN_MARKER), "demo\n").unwrap();
    let mut c = bin();
    c.args(["estimate", "--data", d, "--model", m, "--out"])
        .arg(&demo);
    fails(c, &[demo.to_str().unwrap(), "`demo` run"]);
    assert!(!demo.join("estimate.csv").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
