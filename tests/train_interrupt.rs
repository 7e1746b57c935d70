//! `tactile-grasp train` and Ctrl-C: a real SIGINT to the child process stops the training
//! within an epoch, exits with the interrupt's code 130 and "interrupted", and leaves no model
//! file behind (a file at `--out` is always a finished training).

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longer than any epoch of the test's data on a loaded machine (one takes about 0.2 s).
const STOP_WITHIN: Duration = Duration::from_secs(20);
/// The longest the training may take to start (loading 20 000 rows, the split, the inertia).
const START_WITHIN: Duration = Duration::from_secs(60);
/// Epochs asked for: at about 0.2 s each, a run that ignored the signal would take minutes.
const EPOCHS: usize = 2000;

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("tg-train-interrupt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// 20 s of six-joint free motion at 1 kHz, every joint swept in both directions.
fn free_motion_csv(path: &PathBuf) {
    let mut text = String::from("t,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6,");
    text += "tau1,tau2,tau3,tau4,tau5,tau6\n";
    let home = [0.0, 2.9, 1.3, -2.1, 1.4, 0.0];
    for k in 0..20_000 {
        let t = k as f64 * 1e-3;
        let mut q = [0.0; 6];
        let mut qd = [0.0; 6];
        for j in 0..6 {
            let w = 0.7 * (j + 1) as f64;
            q[j] = home[j] + 0.5 * (w * t + j as f64).sin();
            qd[j] = 0.5 * w * (w * t + j as f64).cos();
        }
        let tau: Vec<f64> = (0..6)
            .map(|j| 0.3 * q[j].sin() + 0.1 * qd[j].signum())
            .collect();
        let row: Vec<String> = std::iter::once(t)
            .chain(q)
            .chain(qd)
            .chain(tau)
            .map(|v| v.to_string())
            .collect();
        text += &row.join(",");
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn sigint_stops_training_within_an_epoch_and_writes_no_model() {
    let dir = scratch("sigint");
    let (data, out) = (dir.join("free.csv"), dir.join("model.safetensors"));
    free_motion_csv(&data);
    let mut child = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args([
            "train",
            "--kind",
            "paper-mlp",
            "--epochs",
            &EPOCHS.to_string(),
        ])
        .arg("--data")
        .arg(&data)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    // The line printed as training starts: the signal must reach the epoch loop, not the load.
    let started = Instant::now();
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut line = String::new();
        let _ = stderr.read_line(&mut line);
        let _ = tx.send(line.clone());
        let mut rest = String::new();
        let _ = stderr.read_to_string(&mut rest);
        line + &rest
    });
    let first = rx.recv_timeout(START_WITHIN);
    let Ok(first) = first else {
        let _ = child.kill();
        let _ = child.wait();
        panic!("training did not start within {START_WITHIN:?}");
    };
    assert!(first.starts_with("training paper-mlp on"), "{first}");
    // Into the epochs: the first one has finished or is under way.
    std::thread::sleep(Duration::from_millis(500));
    // SAFETY: a signal to our own child, which has not been waited for (its pid is not reused).
    assert_eq!(unsafe { libc::kill(pid, libc::SIGINT) }, 0);
    let signalled = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if signalled.elapsed() > STOP_WITHIN {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("train still ran {STOP_WITHIN:?} after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stopped_after = signalled.elapsed();
    let stderr = reader.join().unwrap();
    assert_eq!(status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted after epoch") && stderr.contains("no model written"),
        "{stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    // The epoch count of the message is below the plan: the loop stopped, not finished.
    let done: usize = stderr
        .split("interrupted after epoch ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no epoch count in {stderr}"));
    assert!(done < EPOCHS, "{done} epochs: {stderr}");
    assert!(!out.exists(), "a model was written at {}", out.display());
    eprintln!(
        "stopped {:.2} s after SIGINT, after {done} epochs, {:.1} s after start",
        stopped_after.as_secs_f64(),
        started.elapsed().as_secs_f64()
    );
    let _ = std::fs::remove_dir_all(&dir);
}
