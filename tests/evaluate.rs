//! `tactile-grasp evaluate` end to end: a model trained by `train` scored on a CSV, with
//! `evaluation.json`'s keys; a malformed real-arm log is a non-zero exit naming the file and the
//! field.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"));
    c.arg("--quiet");
    c
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-evaluate-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// 20 s of Mico free motion at 200 Hz: URDF gravity plus an offset and Coulomb friction.
fn write_csv(path: &std::path::Path) {
    let robot = tg_kinematics::Robot::mico();
    let mut ws = robot.workspace();
    let mut text = String::from("t");
    for prefix in ["q", "qd", "tau"] {
        for j in 1..=6 {
            text += &format!(",{prefix}{j}");
        }
    }
    text += "\n";
    for k in 0..4000 {
        let s = k as f64 / 200.0;
        let q: Vec<f64> = (0..6)
            .map(|j| 2.8 + 0.5 * (0.4 * s + j as f64).sin())
            .collect();
        let qd: Vec<f64> = (0..6).map(|j| 0.2 * (0.4 * s + j as f64).cos()).collect();
        let mut g = [0.0; 6];
        robot.gravity_torques(&q, &mut ws, &mut g).unwrap();
        let tau: Vec<f64> = (0..6)
            .map(|j| g[j] + 0.1 + 0.05 * (qd[j] / 0.01).tanh())
            .collect();
        text += &format!("{s}");
        for v in q.iter().chain(&qd).chain(&tau) {
            text += &format!(",{v}");
        }
        text += "\n";
    }
    std::fs::write(path, text).unwrap();
}

#[test]
fn a_trained_model_is_scored_on_its_held_out_time() {
    let dir = scratch("ok");
    let csv = dir.join("free.csv");
    write_csv(&csv);
    let model = dir.join("m.safetensors");
    let train = bin()
        .args(["train", "--kind", "model-based", "--data"])
        .arg(&csv)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        train.status.success(),
        "{}",
        String::from_utf8_lossy(&train.stderr)
    );
    let out = dir.join("eval");
    let run = bin()
        .args(["evaluate", "--subset", "validation", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(&csv)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("lambda = 1e-3"), "{stdout}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("evaluation.json")).unwrap())
            .unwrap();
    for key in [
        "torque_rms_nm",
        "nmse",
        "hand_force_rms_n",
        "hand_torque_rms_nm",
        "coverage_1sigma",
        "coverage_2sigma",
        "damping",
        "samples",
        "model_kind",
        "robot",
        "tip_link",
    ] {
        assert!(json.get(key).is_some(), "{key} missing: {json}");
    }
    // 20 % of 20 s in 1 s blocks: 4 blocks of 200 samples.
    assert_eq!(json["samples"], 800);
    assert_eq!(json["model_kind"], "model-based");
    // The baseline can express these torques exactly.
    for r in json["torque_rms_nm"].as_array().unwrap() {
        assert!(r.as_f64().unwrap() < 0.02, "{json}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_malformed_log_is_an_error_naming_the_file_and_the_field() {
    let dir = scratch("bad");
    let franka = dir.join("franka");
    std::fs::create_dir_all(&franka).unwrap();
    std::fs::write(franka.join("exciting_traj_time.txt"), "0\n0.001\n").unwrap();
    for name in ["positions", "torques"] {
        std::fs::write(
            franka.join(format!("exciting_traj_{name}.txt")),
            "0.1\n".repeat(14),
        )
        .unwrap();
    }
    std::fs::write(
        franka.join("exciting_traj_velocity.txt"),
        "0.1\n".repeat(13),
    )
    .unwrap();
    let run = bin()
        .args(["evaluate", "--model", "urdf", "--urdf"])
        .arg(dir.join("absent.urdf"))
        .args(["--tip", "hand", "--data"])
        .arg(&franka)
        .arg("--out")
        .arg(dir.join("e"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.contains("absent.urdf"), "{stderr}");
    // A model file whose joints the log does not have is refused after the log is read.
    let model = dir.join("none.safetensors");
    tg_calibration::AnyBiasModel::from(tg_calibration::NoBias::new(vec![0.0; 6]))
        .save(&model)
        .unwrap();
    let run = bin()
        .args(["evaluate", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(&franka)
        .arg("--out")
        .arg(dir.join("e2"))
        .output()
        .unwrap();
    assert!(!run.status.success());
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("exciting_traj_velocity.txt") && stderr.contains("velocities"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
