//! Interruptions at the process boundary: a real SIGINT (Ctrl-C) or SIGKILL sent to the command
//! line while it works keeps what was done and says so. `collect` streams its samples, so the
//! file is readable after either signal (and trains); an interrupted `grasp` or `demo` writes a
//! summary and a report that say they were interrupted, and when. Every wait is bounded in
//! time, every loop in count.
#![cfg(unix)]

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use tg_calibration::FreeMotionDataset;

const BIN: &str = env!("CARGO_BIN_EXE_tactile-grasp");

/// The longest a test waits for a file, a progress line or an exit.
const WAIT: Duration = Duration::from_secs(120);
const POLL: Duration = Duration::from_millis(10);

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-interrupted-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A child with its stderr read line by line on a thread, so that a test can wait for a
/// progress line and still see every line afterwards.
struct Run {
    child: Child,
    lines: mpsc::Receiver<String>,
    seen: Vec<String>,
}

impl Run {
    fn spawn(args: &[&str]) -> Self {
        let mut child = Command::new(BIN)
            .args(args)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("the binary runs");
        let stderr = child.stderr.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Run {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// Waits until `ready` holds, checked every few ms; panics after [`WAIT`] or if the child
    /// ended first (the work it should be interrupted in is over).
    fn wait_until(&mut self, what: &str, mut ready: impl FnMut(&[String]) -> bool) {
        let start = Instant::now();
        while start.elapsed() < WAIT {
            self.seen.extend(self.lines.try_iter());
            if ready(&self.seen) {
                return;
            }
            if let Some(status) = self.child.try_wait().unwrap() {
                panic!(
                    "the command ended ({status}) before {what}; stderr: {:?}",
                    self.seen
                );
            }
            std::thread::sleep(POLL);
        }
        let _ = self.child.kill();
        panic!("no {what} within {WAIT:?}; stderr: {:?}", self.seen);
    }

    fn signal(&self, signal: libc::c_int) {
        let pid = self.child.id() as libc::pid_t;
        // SAFETY: kill(2) on our own child's pid, which has not been reaped yet.
        assert_eq!(
            unsafe { libc::kill(pid, signal) },
            0,
            "kill({pid}, {signal})"
        );
    }

    /// Waits for the exit (bounded), and returns it with all of stderr.
    fn finish(mut self) -> (ExitStatus, String) {
        let start = Instant::now();
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            if start.elapsed() > WAIT {
                let _ = self.child.kill();
                panic!("no exit within {WAIT:?} after the signal");
            }
            std::thread::sleep(POLL);
        };
        // The reader thread ends at EOF, shortly after the exit.
        let deadline = Instant::now() + Duration::from_secs(10);
        while Instant::now() < deadline {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok(line) => self.seen.push(line),
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
        }
        (status, self.seen.join("\n"))
    }
}

fn file_len(path: &Path) -> u64 {
    std::fs::metadata(path).map_or(0, |m| m.len())
}

/// Starts a collection far longer than the test, and waits until `bytes` of samples are on
/// disk: the signal lands in the simulation phase.
fn collect_until(out: &Path, bytes: u64) -> Run {
    let mut run = Run::spawn(&[
        "collect",
        "--duration",
        "1800",
        "--out",
        out.to_str().unwrap(),
    ]);
    run.wait_until("samples in the file", |_| file_len(out) >= bytes);
    run
}

/// The samples of a CSV the collection kept: readable, consecutive control periods from 1 ms.
fn check_csv_samples(path: &Path) -> (FreeMotionDataset, Vec<String>) {
    let (data, warnings) = FreeMotionDataset::load_csv_with_warnings(path)
        .unwrap_or_else(|e| panic!("{} does not read: {e}", path.display()));
    assert!(data.len() >= 100, "{} samples", data.len());
    for (k, t) in data.t().iter().enumerate() {
        assert!(
            (t - 0.001 * (k + 1) as f64).abs() < 1e-9,
            "sample {k} at {t} s"
        );
    }
    let warnings = warnings.iter().map(ToString::to_string).collect();
    (data, warnings)
}

/// "interrupted after N samples": N.
fn samples_said(stderr: &str) -> usize {
    let rest = stderr
        .split("interrupted after ")
        .nth(1)
        .unwrap_or_else(|| panic!("no 'interrupted after' in: {stderr}"));
    rest.split(' ').next().unwrap().parse().unwrap()
}

#[test]
fn ctrl_c_during_collect_keeps_a_complete_csv_and_says_how_much() {
    let dir = temp_dir("collect-int-csv");
    let out = dir.join("free.csv");
    let run = collect_until(&out, 200_000);
    run.signal(libc::SIGINT);
    let (status, stderr) = run.finish();
    assert_eq!(status.code(), Some(130), "stderr: {stderr}");
    assert!(
        stderr.contains(&format!("the samples so far are in {}", out.display())),
        "{stderr}"
    );
    let (data, warnings) = check_csv_samples(&out);
    // Complete up to the stop: every row whole, exactly as many as the message says.
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(data.len(), samples_said(&stderr), "{stderr}");
    assert!(std::fs::read(&out).unwrap().ends_with(b"\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_during_collect_keeps_a_finished_mcap_that_says_it_was_interrupted() {
    let dir = temp_dir("collect-int-mcap");
    let out = dir.join("free.mcap");
    let run = collect_until(&out, 200_000);
    run.signal(libc::SIGINT);
    let (status, stderr) = run.finish();
    assert_eq!(status.code(), Some(130), "stderr: {stderr}");
    let n = samples_said(&stderr);
    let rec = tg_recorder::read_recording(&out).unwrap();
    assert!(rec.truncated.is_none(), "{:?}", rec.truncated);
    let info = &rec.metadata["interrupted"];
    assert_eq!(info["signal"], "SIGINT");
    assert_eq!(info["samples"], n.to_string());
    assert_eq!(info["of_s"], "1800");
    let js = rec.topic("/joint_states").unwrap();
    assert_eq!(js.columns.get("joints[0].position").unwrap().len(), n);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn kill_9_during_collect_leaves_a_csv_that_reads_and_trains() {
    let dir = temp_dir("collect-kill-csv");
    let out = dir.join("free.csv");
    let run = collect_until(&out, 3_000_000);
    run.signal(libc::SIGKILL);
    let (status, _) = run.finish();
    assert_eq!(status.code(), None, "killed by a signal");
    // A kill can cut the last line (then dropped with a warning naming the file and line).
    let (data, warnings) = check_csv_samples(&out);
    assert!(warnings.len() <= 1, "{warnings:?}");
    assert!(warnings
        .iter()
        .all(|w| w.starts_with(&format!("{}:", out.display()))));
    assert!(data.len() > 1000, "{} samples", data.len());
    let model = dir.join("model.safetensors");
    let train = Command::new(BIN)
        .args(["train", "--quiet", "--epochs", "2", "--data"])
        .arg(&out)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        train.status.success(),
        "train --data on the kept file: {}",
        String::from_utf8_lossy(&train.stderr)
    );
    assert!(model.exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn kill_9_during_collect_leaves_an_mcap_that_reads_up_to_the_last_chunk_and_trains() {
    let dir = temp_dir("collect-kill-mcap");
    let out = dir.join("free.mcap");
    let run = collect_until(&out, 2_000_000);
    run.signal(libc::SIGKILL);
    let (status, _) = run.finish();
    assert_eq!(status.code(), None, "killed by a signal");
    let rec = tg_recorder::read_recording(&out).unwrap();
    assert!(rec.truncated.is_some(), "no index after a kill");
    let q = rec
        .topic("/joint_states")
        .unwrap()
        .columns
        .get("joints[0].position")
        .unwrap()
        .len();
    assert!(q > 1000, "{q} samples kept");
    let model = dir.join("model.safetensors");
    let train = Command::new(BIN)
        .args(["train", "--quiet", "--epochs", "2", "--data"])
        .arg(&out)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        train.status.success(),
        "train --data on the kept file: {}",
        String::from_utf8_lossy(&train.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `summary.json`'s `interrupted`, and the report's opening, of a run in `dir` stopped by
/// Ctrl-C during its grasp.
fn check_interrupted_outputs(dir: &Path, phase_prefix: &str) {
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let i = &summary["interrupted"];
    assert_eq!(i["signal"], "SIGINT", "{summary}");
    let t = i["at_sim_time_s"].as_f64().unwrap();
    assert!((0.0..60.0).contains(&t), "{t}");
    assert!(i["at_wall_s"].as_f64().unwrap() > 0.0);
    let phase = i["phase"].as_str().unwrap();
    assert!(phase.starts_with(phase_prefix), "{phase}");
    // The existing keys stay.
    assert!(summary["grasp"]["final_status"].is_string());
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let opening: String = report.lines().take(3).collect::<Vec<_>>().join("\n");
    assert!(
        opening.contains(&format!(
            "Interrupted (Ctrl-C) at t = {t:.3} s, during {phase}"
        )) && opening.contains("the results below are partial"),
        "{opening}"
    );
    assert!(report.contains("not judged: interrupted"), "{report}");
    assert!(!report.contains("controller ended"), "{report}");
}

#[test]
fn ctrl_c_during_grasp_writes_a_summary_and_report_that_say_interrupted() {
    let dir = temp_dir("grasp-int");
    let out = dir.join("run");
    let mut run = Run::spawn(&[
        "grasp",
        "--object",
        "soda_can",
        "--calibration",
        "none",
        "--out",
        out.to_str().unwrap(),
    ]);
    // The recording is created when the episode starts.
    let mcap = out.join("run.mcap");
    run.wait_until("the episode's recording", |_| mcap.exists());
    run.signal(libc::SIGINT);
    let (status, stderr) = run.finish();
    assert_eq!(status.code(), Some(130), "stderr: {stderr}");
    assert!(stderr.contains("interrupted (Ctrl-C) at t = "), "{stderr}");
    check_interrupted_outputs(&out, "grasp (controller ");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_complete_grasp_says_interrupted_null() {
    let dir = temp_dir("grasp-complete");
    let out = dir.join("run");
    let status = Command::new(BIN)
        .args([
            "grasp",
            "--object",
            "soda_can",
            "--calibration",
            "none",
            "--max-time",
            "3",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert!(summary.as_object().unwrap().contains_key("interrupted"));
    assert!(summary["interrupted"].is_null(), "{summary}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!report.contains("Interrupted"), "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ctrl_c_during_the_demos_grasp_writes_a_summary_and_report_that_say_interrupted() {
    let dir = temp_dir("demo-int");
    let out = dir.join("demo");
    let mut run = Run::spawn(&[
        "demo",
        "--quick",
        "--collect-seconds",
        "12",
        "--epochs",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    let mcap = out.join("run.mcap");
    run.wait_until("stage 4 and its recording", |lines| {
        lines.iter().any(|l| l.starts_with("[4/4]")) && mcap.exists()
    });
    run.signal(libc::SIGINT);
    let (status, stderr) = run.finish();
    assert_eq!(status.code(), Some(130), "stderr: {stderr}");
    assert!(stderr.contains("interrupted (Ctrl-C) at t = "), "{stderr}");
    check_interrupted_outputs(&out, "stage 4/4, the grasp (controller ");
    let _ = std::fs::remove_dir_all(&dir);
}
