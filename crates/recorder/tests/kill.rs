//! A recording process killed with SIGKILL mid-run: everything older than about a second must
//! read back.
//!
//! The test re-executes its own binary as the child (`current_exe` with an environment
//! variable), so no extra binary target is needed. The child records the fixture run paced at
//! 1 kHz of wall time and prints the simulation time it has handed to the recorder; the parent
//! kills it after 3 s of simulated (= wall) time and reads the file back.

mod common;

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::*;
use tg_recorder::*;

const CHILD_ENV: &str = "TG_RECORDER_KILL_CHILD";
const KILL_AFTER_S: f64 = 3.0;

fn child(path: &str) -> ! {
    let mut rec = builder().create(path).unwrap();
    let start = Instant::now();
    // Bounded, in case the parent dies without killing us.
    for k in 0u64..60_000 {
        // Pace the loop at 1 kHz of wall time, like a real-time control loop.
        let due = start + Duration::from_micros(k * 1000);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        record(&mut rec, k).unwrap();
        if k % 50 == 0 {
            println!("recorded-up-to-ns {}", k * DT_NS);
        }
    }
    std::process::exit(2)
}

#[test]
fn sigkill_loses_at_most_the_last_second() {
    if let Ok(path) = std::env::var(CHILD_ENV) {
        child(&path);
    }
    let path = temp_path("killed");
    let mut proc = Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "sigkill_loses_at_most_the_last_second",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = proc.stdout.take().unwrap();
    let mut last_handed_ns = 0u64;
    for line in BufReader::new(stdout).lines() {
        let line = line.unwrap();
        if let Some(v) = line.strip_prefix("recorded-up-to-ns ") {
            last_handed_ns = v.trim().parse().unwrap();
            if last_handed_ns as f64 * 1e-9 >= KILL_AFTER_S {
                break;
            }
        }
    }
    // Child::kill sends SIGKILL on Unix: no destructor, no finish().
    proc.kill().unwrap();
    let status = proc.wait().unwrap();
    assert!(!status.success(), "the child must have been killed");
    assert!(
        last_handed_ns as f64 * 1e-9 >= KILL_AFTER_S,
        "child stopped early"
    );

    let run = read_recording(&path).unwrap();
    let t = run
        .truncated
        .as_ref()
        .expect("a killed recording has no footer");
    assert!(!t.after_data_end);
    assert_eq!(
        run.metadata["run_info"]["seed"], "42",
        "metadata is in the first chunk"
    );
    for topic in [
        "/joint_states",
        "/joint_torques",
        "/wrench/estimated",
        "/wrench/true",
        "/controller",
    ] {
        let c = &run.require(topic).unwrap().columns;
        let n = c.len() as u64;
        // Contiguous from t = 0: nothing lost in the middle.
        assert!(
            c.t_ns()
                .iter()
                .enumerate()
                .all(|(k, &t)| t == k as u64 * DT_NS),
            "{topic} has a gap"
        );
        let last = n.saturating_sub(1) * DT_NS;
        let lost_s = (last_handed_ns - last.min(last_handed_ns)) as f64 * 1e-9;
        println!(
            "{topic}: {n} messages, last at {:.3} s, {lost_s:.3} s lost",
            last as f64 * 1e-9
        );
        assert!(
            lost_s <= 1.0,
            "{topic}: lost {lost_s:.3} s of data (last at {last} ns, handed {last_handed_ns} ns)"
        );
    }
    // The values of what survived are intact.
    let js = &run.require("/joint_states").unwrap().columns;
    let q3 = js.get("joints[3].position").unwrap();
    for (k, v) in q3.iter().enumerate() {
        assert_eq!(*v, value(k as u64, 3, 0));
    }
    let fm = FreeMotionColumns::from_recording(&run).unwrap();
    assert_eq!(fm.len(), js.len());
    std::fs::remove_file(&path).ok();
}
