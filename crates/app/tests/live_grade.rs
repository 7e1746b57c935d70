//! `grade_live` on hand-made runs whose outcome is known: a driver's truth, a node's summary
//! and recording with the node's clock 0.5 s behind the simulation's.

use std::path::{Path, PathBuf};

use serde_json::json;
use tg_app::live_grade::grade_live;
use tg_controller::ControllerParams;
use tg_recorder::{secs_to_ns, ControllerStateSample, JointVector, Label, Recorder, WrenchSample};

/// The simulation's t = 0 and the node's first joint state, ROS time.
const RESET: f64 = 1000.0;
const T0: f64 = 1000.5;
/// The true first contact, s of simulation time (1.0 s of the node's).
const CONTACT_SIM: f64 = 1.5;
const F_TRUE: f64 = -3.0;

/// The driver's truth: 3 s at 100 Hz, the hand pushing with 3 N from the contact on.
fn truth(success: bool) -> serde_json::Value {
    let n = 300;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let touching: Vec<bool> = t.iter().map(|t| *t >= CONTACT_SIM - 1e-9).collect();
    let wrench: Vec<[f64; 6]> = touching
        .iter()
        .map(|c| [0.0, 0.0, if *c { F_TRUE } else { 0.0 }, 0.0, 0.0, 0.0])
        .collect();
    json!({
        "object": "soda_can", "seed": 0, "mass_true_kg": 0.35, "control_rate_hz": 100,
        "stamp_at_reset": RESET,
        "metrics": {"success": success, "time_to_first_contact": CONTACT_SIM,
                    "peak_contact_force": 3.2},
        "trace": {"t": t, "stamp": t.iter().map(|t| RESET + t).collect::<Vec<_>>(),
                  "wrench_true_hand": wrench, "contact_true": touching,
                  "fixture_true": vec![false; n], "object_rise": vec![0.0; n],
                  "command_received": vec![true; n]},
    })
}

fn summary(contact: f64, closing: f64) -> serde_json::Value {
    json!({
        "grasp": {}, "loop": {}, "input": {}, "fault": null, "stopped": null,
        "clock": {"t0_stamp": T0},
        "verdict": {"contact_time_s": contact, "closing_time_s": closing,
                    "settled_window_s": null, "regulation_timed_out": false,
                    "mass_estimate_kg": 0.33, "refused_at_start": false},
    })
}

/// The node's recording: 2.5 s of ticks at 100 Hz in its own time; it estimates the truth
/// 0.2 N low, detects at `contact` and closes from `closing` on.
fn recording(dir: &Path, contact: f64, closing: f64) -> PathBuf {
    let path = dir.join("run.mcap");
    let joints = (1..=6).map(|j| format!("m1n6s200_joint_{j}"));
    let mut rec = Recorder::builder(joints)
        .run_info(
            "controller_params",
            ControllerParams::default().to_toml_string(),
        )
        .create(&path)
        .unwrap();
    for k in 0..250 {
        let t = k as f64 * 0.01;
        let touching = t + (T0 - RESET) >= CONTACT_SIM - 1e-9;
        let f = if touching { F_TRUE + 0.2 } else { 0.05 };
        let wrench = WrenchSample {
            t_ns: secs_to_ns(t),
            wrench_hand: [0.0, 0.0, f, 0.0, 0.0, 0.0],
            sigma_hand: Some([0.1; 6]),
        };
        rec.record_wrench_estimated(&wrench).unwrap();
        rec.record_wrench_filtered(&WrenchSample {
            sigma_hand: None,
            ..wrench
        })
        .unwrap();
        let status = if t + 1e-9 < contact {
            "approaching"
        } else if t + 1e-9 < closing {
            "in_contact"
        } else {
            "closing"
        };
        rec.record_controller(&ControllerStateSample {
            t_ns: secs_to_ns(t),
            velocity_state_hand: [0.0; 6],
            twist_command_hand: [0.0; 6],
            joint_velocity_command: JointVector::from_slice("qd", &[0.0; 6]).unwrap(),
            finger_command: if t + 1e-9 < closing {
                0.0
            } else {
                (t - closing) * 0.5 + 0.01
            },
            status: Label::new(status),
            fault: Label::EMPTY,
            manipulability: 0.01,
        })
        .unwrap();
    }
    rec.finish().unwrap();
    path
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg_live_grade_{name}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn a_felt_contact_and_a_closing_on_the_object_are_a_tactile_success() {
    let dir = temp_dir("success");
    let path = recording(&dir, 1.1, 1.2);
    let o = grade_live(&truth(true), &summary(1.1, 1.2), &path).unwrap();
    assert!(o.success && o.tactile_success, "{o:?}");
    assert!(
        !o.false_contact && !o.unfelt_contact && !o.closing_on_air,
        "{o:?}"
    );
    // The truth's contact at 1.5 s of simulation time is 1.0 s of the node's.
    let true_contact = o.true_contact_time_s.unwrap();
    assert!((true_contact - 1.0).abs() < 1e-6, "{true_contact}");
    assert!((o.detection_latency_s.unwrap() - 0.1).abs() < 1e-6);
    assert!((o.true_force_at_detection_n.unwrap() - 3.0).abs() < 1e-12);
    // The window: the last second before closing, after the contact: [1.1, 1.2].
    let w = o.window_s.unwrap();
    assert!(
        (w[0] - 1.1).abs() < 1e-9 && (w[1] - 1.2).abs() < 1e-9,
        "{w:?}"
    );
    assert!((o.window_estimated.unwrap()[2] - (F_TRUE + 0.2)).abs() < 1e-9);
    assert!((o.window_true.unwrap()[2] - F_TRUE).abs() < 1e-9);
    assert!((o.force_estimate_rms_n.unwrap() - 0.2).abs() < 1e-9);
    assert_eq!(
        (o.mass_estimate_kg, o.mass_true_kg),
        (Some(0.33), Some(0.35))
    );
    assert!(!o.force_limit_exceeded);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_detection_before_the_touch_is_a_false_contact() {
    let dir = temp_dir("false");
    // Detected at 0.3 s of the node's time: 0.7 s before the hand touched.
    let path = recording(&dir, 0.3, 0.35);
    let o = grade_live(&truth(true), &summary(0.3, 0.35), &path).unwrap();
    assert!(o.false_contact && o.closing_on_air, "{o:?}");
    assert!(o.success && !o.tactile_success);
    assert_eq!(o.detection_latency_s, None);
    assert!(!o.false_contact_on_fixture);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn runs_that_do_not_belong_together_are_refused() {
    let dir = temp_dir("refused");
    let path = recording(&dir, 1.1, 1.2);
    // Another run's clock: no tick's stamp is in the truth.
    let mut other = summary(1.1, 1.2);
    other["clock"]["t0_stamp"] = json!(5000.0);
    let e = grade_live(&truth(true), &other, &path).unwrap_err();
    assert!(e.to_string().contains("none of the 250 ticks"), "{e}");
    let mut no_clock = summary(1.1, 1.2);
    no_clock["clock"]["t0_stamp"] = serde_json::Value::Null;
    assert!(grade_live(&truth(true), &no_clock, &path)
        .unwrap_err()
        .to_string()
        .contains("t0_stamp"));
    let mut broken = truth(true);
    broken["trace"]["contact_true"] = json!([true]);
    let e = grade_live(&broken, &summary(1.1, 1.2), &path).unwrap_err();
    assert!(
        e.to_string().contains("trace.contact_true has 1 rows"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
