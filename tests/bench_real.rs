//! `tactile-grasp bench-real` end to end: the command of docs/REAL_DATA.md (after its
//! `<!-- real-data-bench -->` marker) run with `--quick` on the real logs, and `bench_real.json`'s
//! keys and sanity; a missing data folder and a bad URDF are non-zero exits naming them. The
//! real logs are found by `tg_test_support::real_data` (TG_REAL_DATA, else an ancestor's
//! shared/data/real); when they are missing the test FAILS under `CI=true`, else skips loudly.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use serde_json::Value;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tactile-grasp"));
    c.arg("--quiet");
    c
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-bench-real-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The arguments after `cargo run --release --` of the documented command, `{out}` filled in.
fn documented(out: &Path) -> Vec<String> {
    let page = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/REAL_DATA.md");
    let text = std::fs::read_to_string(page).unwrap();
    let marker = "<!-- real-data-bench -->\n";
    let at = text.find(marker).expect("docs/REAL_DATA.md has the marker") + marker.len();
    let mut lines = text[at..].lines();
    assert!(
        lines.next().unwrap().starts_with("```"),
        "a code block follows the marker"
    );
    let line = lines.next().unwrap();
    assert_eq!(lines.next(), Some("```"), "the command is one line");
    let words: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(words[..4], ["cargo", "run", "--release", "--"], "{line}");
    assert_eq!(words[4], "bench-real", "{line}");
    words[4..]
        .iter()
        .map(|w| w.replace("{out}", out.to_str().unwrap()))
        .collect()
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned() + &String::from_utf8_lossy(&o.stdout)
}

fn nums(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("{v} is not an array"))
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn the_documented_benchmark_runs_quick_on_the_real_logs() {
    let Some(root) = tg_test_support::real_data::real_data("franka-panda-gaz2019") else {
        return;
    };
    let root = root.parent().unwrap().to_path_buf();
    let dir = scratch("quick");
    let out = dir.join("out");
    let start = Instant::now();
    let o = bin()
        .args(documented(&out))
        .arg("--quick")
        .env("TG_REAL_DATA", &root)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        start.elapsed() < Duration::from_secs(120),
        "--quick took {:?}",
        start.elapsed()
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("published anchors"), "{stdout}");
    let report: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("bench_real.json")).unwrap())
            .unwrap();
    for key in [
        "command",
        "damping",
        "seeds",
        "sigma_calibration",
        "arms",
        "best_kind",
        "anchors",
        "kuka_non_repeatability",
        "learning_curve",
        "figures",
        "wall_seconds",
    ] {
        assert!(report.get(key).is_some(), "no key {key}");
    }
    assert_eq!(report["damping"], 1e-3);
    assert!(report["command"].as_str().unwrap().contains("bench-real"));
    let arms = report["arms"].as_array().unwrap();
    assert_eq!(arms.len(), 2);
    for arm in arms {
        let models = arm["models"].as_array().unwrap();
        let find = |label: &str| {
            models
                .iter()
                .find(|m| m["label"].as_str().unwrap() == label)
                .unwrap_or_else(|| panic!("{}: no model {label}", arm["arm"]))
        };
        for m in models {
            let rms = nums(&m["torque_rms_nm"]);
            assert_eq!(rms.len(), 7);
            assert!(rms.iter().all(|v| v.is_finite() && *v >= 0.0), "{m}");
            assert!(nums(&m["nmse"]).iter().all(|v| v.is_finite()));
            assert!(m["hand_force_rms_n"].as_f64().unwrap().is_finite());
            for c in ["coverage_1sigma", "coverage_2sigma"] {
                let c = m[c].as_f64().unwrap();
                assert!((0.0..=1.0).contains(&c), "{m}");
            }
        }
        // The physics baseline beats the URDF alone on held-out data.
        let urdf = models
            .iter()
            .find(|m| m["kind"] == "urdf" && m["urdf"] == arm["urdf"])
            .unwrap();
        let baseline = find("identified");
        assert!(
            mean(&nums(&baseline["torque_rms_nm"])) < mean(&nums(&urdf["torque_rms_nm"])),
            "{}: baseline {} against the URDF {}",
            arm["arm"],
            baseline["torque_rms_nm"],
            urdf["torque_rms_nm"]
        );
        assert!(baseline["coverage_2sigma"].as_f64().unwrap() > 0.5);
    }
    let anchors = report["anchors"].as_array().unwrap();
    assert!(anchors.len() >= 5);
    assert!(anchors.iter().all(|a| a["provenance"] == "published"));
    let nr = nums(&report["kuka_non_repeatability"]["torque_rms_nm"]);
    assert!(nr.len() == 7 && nr.iter().all(|v| v.is_finite() && *v > 0.0));
    let curve = report["learning_curve"].as_array().unwrap();
    assert!(curve
        .iter()
        .any(|p| p["arm"] == "franka" && p["figures"].is_object()));
    assert!(curve
        .iter()
        .any(|p| p["arm"] == "kuka" && p["figures"].is_object()));
    for f in report["figures"].as_array().unwrap() {
        let svg = std::fs::read_to_string(out.join(f.as_str().unwrap())).unwrap();
        assert!(svg.starts_with("<svg"), "{f}");
    }
    assert_eq!(report["figures"].as_array().unwrap().len(), 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_data_folder_is_a_non_zero_exit_naming_it_and_the_variable() {
    let dir = scratch("missing");
    let missing = dir.join("no-such-folder");
    for (args, env) in [
        (vec!["--data", missing.to_str().unwrap()], None),
        (vec![], Some(missing.to_str().unwrap())),
    ] {
        let mut c = bin();
        c.args(["bench-real", "--out", dir.join("out").to_str().unwrap()])
            .args(&args);
        if let Some(e) = env {
            c.env("TG_REAL_DATA", e);
        }
        let o = c.output().unwrap();
        assert!(!o.status.success());
        let t = text(&o);
        assert!(t.contains("no-such-folder"), "{t}");
        assert!(t.contains("TG_REAL_DATA"), "{t}");
        assert!(!t.contains("panicked"), "{t}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_panda_urdf_is_a_non_zero_exit_naming_it() {
    let Some(franka) = tg_test_support::real_data::real_data("franka-panda-gaz2019") else {
        return;
    };
    let dir = scratch("urdf");
    let broken = dir.join("broken.urdf");
    std::fs::write(&broken, "<robot name='x'><link name='a'>").unwrap();
    for urdf in [dir.join("absent.urdf"), broken] {
        let o = bin()
            .args([
                "bench-real",
                "--quick",
                "--out",
                dir.join("out").to_str().unwrap(),
            ])
            .args(["--data", franka.parent().unwrap().to_str().unwrap()])
            .args(["--panda-urdf", urdf.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(!o.status.success());
        let t = text(&o);
        let name = urdf.file_name().unwrap().to_str().unwrap();
        assert!(t.contains(name), "{t}");
        assert!(!t.contains("panicked"), "{t}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
