//! The whole pipeline at the process boundary: a shortened `tactile-grasp demo` writes its
//! summary, figures and recording, and the recording reads back with the expected topics.

use std::path::Path;
use std::process::Command;

fn run_demo(out: &Path) {
    let status = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args([
            "demo",
            "--quick",
            "--quiet",
            "--collect-seconds",
            "12",
            "--epochs",
            "3",
            "--out",
        ])
        .arg(out)
        .status()
        .expect("the binary runs");
    assert!(status.success(), "demo exited with {status}");
}

fn number_array(v: &serde_json::Value, len: usize, what: &str) -> Vec<f64> {
    let a = v
        .as_array()
        .unwrap_or_else(|| panic!("{what} is not an array: {v}"));
    assert_eq!(a.len(), len, "{what}");
    a.iter()
        .map(|x| x.as_f64().unwrap_or_else(|| panic!("{what}: {x}")))
        .collect()
}

#[test]
fn shortened_demo_writes_summary_figures_and_a_readable_recording() {
    let out = std::env::temp_dir().join(format!("tg-demo-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    run_demo(&out);

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let raw = number_array(&summary["calibration"]["rmse_raw_Nm"], 6, "rmse_raw_Nm");
    let cal = number_array(
        &summary["calibration"]["rmse_calibrated_Nm"],
        6,
        "rmse_calibrated_Nm",
    );
    // The calibration must remove most of the bias: gravity on joint 2 alone is several N m.
    assert!(raw[1] > 1.0, "raw joint-2 RMS {raw:?}");
    for j in 0..6 {
        assert!(
            cal[j] < raw[j],
            "joint {j}: calibrated {} >= raw {}",
            cal[j],
            raw[j]
        );
    }
    // A grasp never mixes its files into the demo's folder: it is refused, naming the folder.
    let mixed = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args(["grasp", "--quiet", "--calibration", "none", "--object"])
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/crates/sim/data/objects/soda_can.toml"
        ))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&mixed.stderr);
    assert_eq!(mixed.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("`demo` run") && !stderr.contains("panicked"),
        "{stderr}"
    );
    let grasp = &summary["grasp"];
    assert!(grasp["success"].is_boolean());
    assert!(grasp["contact_time_s"].is_number(), "no contact: {grasp}");
    number_array(&grasp["final_force_N"], 3, "final_force_N");
    number_array(&grasp["final_torque_Nm"], 3, "final_torque_Nm");
    assert!(grasp["estimate_error_rms_N"]
        .as_f64()
        .is_some_and(f64::is_finite));
    assert!(summary["sim"]["real_time_factor"]
        .as_f64()
        .is_some_and(|r| r > 0.0));

    for figure in ["calibration_fits.svg", "grasp_profiles.svg"] {
        let svg = std::fs::read_to_string(out.join(figure)).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("</svg>") && svg.contains("<polyline"),
            "{figure}"
        );
    }
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(
        report.contains("-2.50 N") && report.contains("0.0625"),
        "report compares with the paper"
    );

    let recording = tg_recorder::read_recording(out.join("run.mcap")).unwrap();
    let schemas = recording.schema_names();
    for (topic, schema) in [
        ("/joint_states", "foxglove.JointStates"),
        ("/tf", "foxglove.FrameTransforms"),
        ("/scene", "foxglove.SceneUpdate"),
        ("/wrench/estimated", "tactile_grasp.Wrench"),
        ("/wrench/true", "tactile_grasp.Wrench"),
        ("/joint_torques", "tactile_grasp.JointTorques"),
        ("/controller", "tactile_grasp.ControllerState"),
        ("/events", "tactile_grasp.GraspEvent"),
    ] {
        assert_eq!(
            schemas.get(topic).copied(),
            Some(schema),
            "topic {topic}: {schemas:?}"
        );
    }
    let states = recording.topic("/joint_states").unwrap();
    assert!(
        states.columns.len() > 100,
        "joint states recorded at the control rate"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_arguments_and_files_fail_cleanly() {
    let bin = env!("CARGO_BIN_EXE_tactile-grasp");
    let usage = Command::new(bin)
        .args(["grasp", "--rate", "fast"])
        .output()
        .unwrap();
    assert_eq!(
        usage.status.code(),
        Some(2),
        "clap usage errors exit with 2"
    );
    let missing = Command::new(bin)
        .args([
            "grasp",
            "--object",
            "/nonexistent/can.toml",
            "--calibration",
            "none",
        ])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&missing.stderr);
    assert!(
        stderr.contains("/nonexistent/can.toml") && !stderr.contains("panicked"),
        "{stderr}"
    );
    let dir = std::env::temp_dir().join(format!("tg-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("bad.csv");
    std::fs::write(&csv, "t,q1\n0.0,abc\n").unwrap();
    let bad = Command::new(bin)
        .args(["train", "--kind", "paper-mlp", "--out"])
        .arg(dir.join("m.safetensors"))
        .arg("--data")
        .arg(&csv)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        stderr.contains("bad.csv") && !stderr.contains("panicked"),
        "{stderr}"
    );
    let model = dir.join("model.safetensors");
    std::fs::write(&model, b"not a safetensors file").unwrap();
    let bad = Command::new(bin)
        .args(["grasp", "--object"])
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/crates/sim/data/objects/soda_can.toml"
        ))
        .arg("--model")
        .arg(&model)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("model.safetensors"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ctrl-C during a recorded grasp ends the episode at the next control period and finishes the
/// recording: it reads back complete (not truncated), and the exit status says "interrupted".
#[test]
fn ctrl_c_finishes_the_recording() {
    let bin = env!("CARGO_BIN_EXE_tactile-grasp");
    let dir = std::env::temp_dir().join(format!("tg-sigint-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("free.csv");
    let model = dir.join("model.safetensors");
    let ok = |args: &[&str]| {
        let out = Command::new(bin).args(args).output().unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    };
    ok(&[
        "collect",
        "--quiet",
        "--duration",
        "20",
        "--out",
        csv.to_str().unwrap(),
    ]);
    ok(&[
        "train",
        "--quiet",
        "--kind",
        "model-based",
        "--data",
        csv.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
    ]);
    // Closing disabled and limits out of the way: the episode would run its full minute of
    // simulated time (the approach timeout).
    let params = dir.join("params.toml");
    let mut p = tg_controller::ControllerParams::default();
    p.closing.rule = tg_controller::ClosingRule::Disabled;
    p.safety.force_limit = tg_controller::limits::MAX_FORCE_LIMIT;
    p.safety.torque_limit = tg_controller::limits::MAX_TORQUE_LIMIT;
    let text = p.to_toml_string();
    std::fs::write(&params, text).unwrap();
    let out_dir = dir.join("run");
    let mut child = Command::new(bin)
        .args(["grasp", "--quiet", "--max-time", "600", "--object"])
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/crates/sim/data/objects/soda_can_heavy.toml"
        ))
        .arg("--model")
        .arg(&model)
        .arg("--params")
        .arg(&params)
        .arg("--out")
        .arg(&out_dir)
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(3));
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "interrupted runs exit with 130");
    let recording = tg_recorder::read_recording(out_dir.join("run.mcap")).unwrap();
    assert!(
        recording.truncated.is_none(),
        "the recording was finished: {:?}",
        recording.truncated
    );
    assert!(recording
        .topic("/joint_states")
        .is_some_and(|t| t.columns.len() > 100));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Ctrl-C during a long collection stops it within a fraction of a second of simulated time:
/// the samples so far are kept in a whole file (`tests/interrupted.rs` checks it in detail), the
/// message says it was interrupted, and the exit status is the interrupt's.
#[test]
fn ctrl_c_stops_a_collection_quickly_and_keeps_the_samples() {
    let dir = std::env::temp_dir().join(format!("tg-sigint-collect-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("free.csv");
    let child = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args(["collect", "--quiet", "--duration", "1800", "--out"])
        .arg(&csv)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_secs(2));
    let started = std::time::Instant::now();
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    // 1800 s of collection take minutes; the stop comes at the next 0.1 s of simulated time.
    assert!(
        started.elapsed() < std::time::Duration::from_secs(10),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(
        out.status.code(),
        Some(130),
        "interrupted runs exit with 130"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("interrupted"));
    let kept = tg_calibration::FreeMotionDataset::load_csv(&csv).unwrap();
    assert!(!kept.is_empty(), "a cancelled collection keeps its samples");
    let _ = std::fs::remove_dir_all(&dir);
}
