//! An interrupted grasp knows it was interrupted, and its summary and report say so first; a
//! complete one says `"interrupted": null`.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use tg_app::grasp::{grasp_with_run_info, GraspSetup};
use tg_app::report::{self, Interruption, Summary};
use tg_app::Cancel;
use tg_calibration::{AnyBiasModel, NoBias};
use tg_sim::ObjectSpec;

fn setup(max_time: f64) -> GraspSetup {
    GraspSetup {
        max_time,
        ..GraspSetup::new(ObjectSpec::bundled("soda_can").unwrap())
    }
}

fn no_bias() -> AnyBiasModel {
    AnyBiasModel::None(NoBias::new(vec![0.0; 6]))
}

fn outputs(run: &tg_app::grasp::GraspRun, setup: &GraspSetup, name: &str) -> (String, String) {
    let summary = Summary {
        grasp: report::grasp_summary(run, setup),
        interrupted: Interruption::of_grasp(run, 1.25),
        ..Default::default()
    };
    let dir = std::env::temp_dir().join(format!("tg-int-report-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    report::write_summary(&dir.join("summary.json"), &summary).unwrap();
    report::write_report(&dir.join("report.md"), &summary).unwrap();
    let json = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    (json, md)
}

#[test]
fn a_cancelled_grasp_is_interrupted_at_its_stop_and_its_outputs_say_so_first() {
    let setup = setup(30.0);
    let checks = Arc::new(AtomicU64::new(0));
    let counter = checks.clone();
    let cancel = Cancel::with_poll(move || counter.fetch_add(1, Ordering::SeqCst) + 1 >= 500);
    let run = grasp_with_run_info(&setup, no_bias(), None, &[], &cancel).unwrap();
    let t = run.interrupted_at_s.expect("stopped by the token");
    assert!((t - 0.5).abs() < 0.002, "{t}");
    let (json, md) = outputs(&run, &setup, "cut");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(v["interrupted"]["signal"], "SIGINT");
    assert_eq!(v["interrupted"]["at_wall_s"], 1.25);
    assert_eq!(v["interrupted"]["at_sim_time_s"].as_f64(), Some(t));
    let phase = format!("grasp (controller {})", run.final_status);
    assert_eq!(v["interrupted"]["phase"], phase.as_str());
    assert_eq!(v["grasp"]["success"], false);
    let opening: Vec<&str> = md.lines().take(3).collect();
    assert_eq!(opening[0], "# tactile-grasp run report");
    assert!(
        opening[2].starts_with(&format!(
            "**Interrupted (Ctrl-C) at t = {t:.3} s, during {phase}: the results below are partial.**"
        )),
        "{opening:?}"
    );
    assert!(md.contains("| lifted and held 2 s | not judged: interrupted |"));
}

#[test]
fn a_grasp_that_ends_by_itself_is_not_interrupted() {
    // Ends at its time limit, with a token nobody cancels.
    let setup = setup(0.3);
    let run = grasp_with_run_info(&setup, no_bias(), None, &[], &Cancel::new()).unwrap();
    assert_eq!(run.interrupted_at_s, None);
    let (json, md) = outputs(&run, &setup, "whole");
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v.as_object().unwrap().contains_key("interrupted"));
    assert!(v["interrupted"].is_null());
    assert!(!md.contains("Interrupted"));
    assert!(md.contains("| lifted and held 2 s | no |"));
}
