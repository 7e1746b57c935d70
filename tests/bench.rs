//! `tactile-grasp bench` at the process boundary: a scene whose `far` start cannot be reached
//! is said before the play and reported as "cannot start" in the tables, and the rest of the
//! benchmark runs and is written (tables and figures).

use std::path::PathBuf;
use std::process::Command;

use tg_test_support::scenes::edge_of_reach_set;

#[test]
fn an_unreachable_far_start_does_not_abort_the_benchmark() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bench-unreachable");
    let _ = std::fs::remove_dir_all(&dir);
    let set = edge_of_reach_set(&dir.join("scenes"));
    // An empty model folder: the kind "none" needs no file, so nothing is collected or trained.
    let models = dir.join("models");
    std::fs::create_dir_all(&models).unwrap();
    let out = dir.join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .args([
            "bench",
            "--quiet",
            "--calibration",
            "none",
            "--rule",
            "latched",
        ])
        .args([
            "--condition",
            "near,far",
            "--rate",
            "100",
            "--max-time",
            "2",
        ])
        .arg("--objects")
        .arg(&set)
        .arg("--models")
        .arg(&models)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("the binary runs");
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert!(
        stderr.contains("'can_at_the_edge' seed 0 cannot start under the far condition"),
        "{stderr}"
    );
    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench.json")).unwrap()).unwrap();
    let episodes = doc["episodes"].as_array().unwrap();
    assert_eq!(episodes.len(), 4);
    let played = episodes.iter().filter(|e| e["outcome"].is_object()).count();
    assert_eq!(played, 3, "{doc}");
    assert_eq!(doc["cannot_start"][0]["object"], "can_at_the_edge");
    assert_eq!(doc["cannot_start"][0]["condition"], "far");
    let md = std::fs::read_to_string(out.join("bench.md")).unwrap();
    assert!(md.contains("## Could not start") && md.contains("| cannot start |"));
    // stdout is the same table
    assert_eq!(String::from_utf8_lossy(&run.stdout), md);
    for figure in ["tactile_success.svg", "success_rates.svg"] {
        let svg = std::fs::read_to_string(out.join(figure)).unwrap();
        assert!(svg.starts_with("<svg"), "{figure}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
