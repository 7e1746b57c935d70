//! `tactile-grasp train` on data that cannot train (issue 34, item 5): refused with a non-zero
//! exit and a message naming the file or the fault, or trained with `warning:` lines on stderr;
//! never a "NaN" figure; `--epochs` means the epochs of the kind trained. On `00ec0f1` every
//! case exited 0 (constant data: "calibrated 0.0000"; zeros: "force NaN N"; shuffled stamps:
//! the inertia dropped; `--kind residual-mlp --epochs 1`: 30 epochs).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("tg-train-degenerate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// One sample: t, q, qd, tau of six joints.
type Row = (f64, [f64; 6], [f64; 6], [f64; 6]);

/// A file name, how its rows are made, and what the refusal must say.
type Case = (&'static str, Box<dyn Fn(usize) -> Row>, &'static str);

/// A six-joint CSV of `rows` samples from `row(k)`.
fn csv(path: &Path, rows: usize, row: impl Fn(usize) -> Row) {
    let mut text = String::from("t,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6,");
    text += "tau1,tau2,tau3,tau4,tau5,tau6\n";
    for k in 0..rows {
        let (t, q, qd, tau) = row(k);
        let cells: Vec<String> = std::iter::once(t)
            .chain(q)
            .chain(qd)
            .chain(tau)
            .map(|v| v.to_string())
            .collect();
        text += &cells.join(",");
        text.push('\n');
    }
    std::fs::write(path, text).unwrap();
}

/// A torque sensor's reading never repeats exactly, even at rest: a deterministic 1 mN m of
/// "noise" per sample and joint, so that these fixtures are refused (or warned about) for their
/// motion and not as an unfilled effort field, which `tg_calibration::plausibility` refuses first.
fn sensor_noise(k: usize, j: usize) -> f64 {
    1e-3 * ((k * 7919 + j * 104_729) % 1000) as f64 / 1000.0
}

/// Free motion of every joint about the Mico's home pose, 1 kHz; joint `still` (if any) held.
fn motion(k: usize, still: Option<usize>) -> Row {
    let t = k as f64 * 1e-3;
    let home = [0.0, 2.9, 1.3, -2.1, 1.4, 0.0];
    let (mut q, mut qd, mut tau) = ([0.0; 6], [0.0; 6], [0.0; 6]);
    for j in 0..6 {
        let w = 0.7 * (j + 1) as f64;
        q[j] = home[j] + 0.5 * (w * t + j as f64).sin();
        qd[j] = 0.5 * w * (w * t + j as f64).cos();
        if still == Some(j) {
            (q[j], qd[j]) = (home[j], 0.0);
        }
        tau[j] = 0.3 * q[j].sin() + 0.1 * qd[j].signum() + sensor_noise(k, j);
    }
    (t, q, qd, tau)
}

fn train(dir: &Path, data: &Path, extra: &[&str]) -> (Output, PathBuf) {
    let out = dir.join("model.safetensors");
    let _ = std::fs::remove_file(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args(["train", "--quiet"])
        .arg("--data")
        .arg(data)
        .arg("--out")
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    (o, out)
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn data_that_cannot_train_is_refused_with_a_message() {
    let dir = scratch("refused");
    let cases: [Case; 3] = [
        (
            "constant.csv",
            Box::new(|k| {
                let tau = std::array::from_fn(|j| 0.5 + sensor_noise(k, j));
                (k as f64 * 1e-3, [0.1; 6], [0.0; 6], tau)
            }),
            "no joint moves",
        ),
        (
            // Every column zero: the efforts are refused first, as an unfilled driver field.
            "zeros.csv",
            Box::new(|k| (k as f64 * 1e-3, [0.0; 6], [0.0; 6], [0.0; 6])),
            "which no torque sensor reads",
        ),
        (
            // Two neighbouring rows swapped: the stamps go back once.
            "swapped.csv",
            Box::new(|k| {
                let m = match k {
                    700 => 701,
                    701 => 700,
                    k => k,
                };
                motion(m, None)
            }),
            "do not increase at sample 701",
        ),
    ];
    for (name, row, needle) in cases {
        let data = dir.join(name);
        csv(&data, 3000, row);
        for kind in ["model-based", "paper-mlp", "residual-mlp"] {
            let (o, out) = train(&dir, &data, &["--kind", kind]);
            let (stdout, stderr) = text(&o);
            assert_eq!(o.status.code(), Some(1), "{name} {kind}: {stdout}{stderr}");
            assert!(
                stderr.contains(name) && stderr.contains(needle),
                "{name} {kind}: {stderr}"
            );
            assert!(
                !stdout.contains("NaN") && !out.exists(),
                "{name} {kind}: {stdout}"
            );
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_still_joint_trains_with_a_warning_on_stderr() {
    let dir = scratch("warned");
    let data = dir.join("still.csv");
    csv(&data, 3000, |k| motion(k, Some(2)));
    let (o, out) = train(&dir, &data, &["--kind", "model-based"]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr
            .lines()
            .any(|l| l.starts_with("warning: joint 3 ") && l.contains("does not move")),
        "{stderr}"
    );
    assert!(!stderr.contains("warning: joint 1 "), "{stderr}");
    assert!(!stdout.contains("NaN") && out.exists(), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn epochs_mean_the_epochs_of_the_kind_trained() {
    let dir = scratch("epochs");
    let data = dir.join("free.csv");
    csv(&data, 3000, |k| motion(k, None));
    // The residual kind runs the epochs asked for (and its pilot ensemble as many), not 30.
    let (o, _) = train(&dir, &data, &["--kind", "residual-mlp", "--epochs", "1"]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stdout.contains(" 1 epochs in")
            || stdout.contains(" 2 epochs (1 of a pilot ensemble for the residual gain, then 1)"),
        "{stdout}"
    );
    // No epochs in a least-squares fit: the flag is refused, not ignored.
    let (o, out) = train(&dir, &data, &["--kind", "model-based", "--epochs", "3"]);
    let (_, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("--epochs does not apply to --kind model-based"),
        "{stderr}"
    );
    assert!(!out.exists());
    // A configuration field the kind does not read is a warning.
    let config = dir.join("train.toml");
    std::fs::write(&config, "epochs = 7\n").unwrap();
    let cfg = config.to_str().unwrap();
    let (o, _) = train(&dir, &data, &["--kind", "model-based", "--config", cfg]);
    let (_, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(
        stderr.contains("warning: setting 'epochs' does not apply to the model-based kind"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
