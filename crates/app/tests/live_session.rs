//! The live session: the controller ticking a live arm offered joint states from outside, its
//! events, recording and summary, and its steady state without allocation.

use tg_app::live::{LiveGraspSummary, LiveSession};
use tg_app::report::GraspSummary;
use tg_calibration::NoBias;
use tg_controller::{ControllerParams, TactileController};
use tg_kinematics::Robot;
use tg_live::LiveConfig;
use tg_recorder::{read_recording, topics};
use tg_test_support::alloc::{allocations_on_this_thread, counter_is_installed, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// The SRDF home pose of the Mico.
const HOME: [f64; 6] = [4.80469, 2.92482, 1.002, 4.20319, 1.4458, 1.3233];
const RATE: f64 = 100.0;

fn controller() -> TactileController<NoBias> {
    TactileController::new(
        Robot::mico(),
        NoBias::new(vec![0.02; 6]),
        ControllerParams::default(),
        RATE,
    )
    .unwrap()
}

fn names() -> Vec<String> {
    Robot::mico()
        .joints()
        .iter()
        .map(|j| j.name.clone())
        .collect()
}

fn config() -> LiveConfig {
    let limits = Robot::mico()
        .joints()
        .iter()
        .map(|j| j.limits.velocity)
        .collect();
    let mut c = LiveConfig::new(names(), 1.0 / RATE, limits);
    c.finger_joints = vec!["finger_1".into(), "finger_2".into()];
    c.effort_check_time = 0.05;
    c
}

/// A message of the arm at rest at stamp `s`: the home pose, torque sensors that read 1 mN m
/// of deterministic noise (no contact), the fingers open.
struct Message {
    names: Vec<String>,
    position: [f64; 8],
    velocity: [f64; 8],
    effort: [f64; 8],
}

impl Message {
    fn new() -> Self {
        let mut names = names();
        names.extend(["finger_1".to_string(), "finger_2".to_string()]);
        let mut position = [0.0; 8];
        position[..6].copy_from_slice(&HOME);
        Message {
            names,
            position,
            velocity: [0.0; 8],
            effort: [0.0; 8],
        }
    }

    fn offer(&mut self, session: &mut LiveSession, k: u64, stamp: f64) {
        for j in 0..6 {
            self.effort[j] = 1e-3 * (((k * 7 + j as u64 * 3) % 5) as f64 - 2.0);
        }
        let names: Vec<&str> = self.names.iter().map(String::as_str).collect();
        session
            .offer(
                stamp,
                stamp + 0.001,
                &names,
                &self.position,
                &self.velocity,
                &self.effort,
            )
            .unwrap()
            .unwrap();
    }
}

#[test]
fn a_session_waits_checks_then_runs_the_controller_and_the_watchdog_stops_it() {
    let mut ctrl = controller();
    let dir = std::env::temp_dir().join(format!("tg_live_session_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let info = [("object".to_string(), "soda_can".to_string())];
    let mut s = LiveSession::new(&ctrl, config(), Some(&path), &info).unwrap();
    let mut m = Message::new();
    let t0 = 1_767_000_000.0;
    // No sample yet: zero, waiting.
    assert!(s
        .tick(&mut ctrl, t0 - 0.01)
        .joint_velocity
        .iter()
        .all(|v| *v == 0.0));
    assert_eq!(s.status(&ctrl), "waiting");
    let mut moved = false;
    for k in 0..40u64 {
        let stamp = t0 + k as f64 / RATE;
        m.offer(&mut s, k, stamp);
        s.offer_driver_wrench(stamp, [0.1, -0.2, 1.5, 0.0, 0.01, 0.0]);
        let cmd = s.tick(&mut ctrl, stamp + 0.002).clone();
        s.mark_sent(stamp + 0.003);
        if k < 5 {
            // The first 50 ms of samples check the efforts: no motion.
            assert_eq!(s.status(&ctrl), "checking", "tick {k}");
            assert!(cmd.joint_velocity.iter().all(|v| *v == 0.0));
        } else {
            assert_eq!(s.status(&ctrl), "approaching", "tick {k}");
            moved |= cmd.joint_velocity.iter().any(|v| *v != 0.0);
        }
        assert!(cmd.joint_velocity.iter().all(|v| v.is_finite()));
    }
    assert!(moved, "the approach moves the arm");
    // The driver vanishes: the ticks go on without samples.
    let last = t0 + 39.0 / RATE + 0.001;
    let mut zero_at = None;
    for k in 1..10 {
        let now = last + k as f64 * 0.01;
        let cmd = s.tick(&mut ctrl, now);
        if cmd.joint_velocity.iter().all(|v| *v == 0.0) && zero_at.is_none() {
            zero_at = Some(now - last);
        }
    }
    // The first tick past 2 periods (20 ms) is the one at 30 ms.
    assert!((zero_at.unwrap() - 0.03).abs() < 1e-6, "{zero_at:?}");
    assert!(s.done(&ctrl) && s.status(&ctrl) == "fault");
    let events = s.take_events();
    assert_eq!(events.len(), 1, "{events:?}");
    assert_eq!(events[0].kind, "fault");
    assert!(events[0].detail.starts_with("watchdog"), "{events:?}");
    assert!(s.take_events().is_empty());

    s.finish(&ctrl).unwrap();
    s.finish(&ctrl).unwrap();
    let summary = serde_json::to_value(s.summary(&ctrl)).unwrap();
    assert_eq!(summary["input"]["accepted"], 40);
    assert_eq!(summary["loop"]["ticks"], 50);
    assert_eq!(summary["loop"]["acted"], 35);
    assert_eq!(summary["clock"]["t0_stamp"], t0);
    assert_eq!(summary["grasp"]["object"], "soda_can");
    assert!(summary["grasp"]["success"].is_null() && summary["grasp"]["tactile_success"].is_null());
    assert!(summary["fault"].as_str().unwrap().starts_with("watchdog"));
    let latency = summary["loop"]["latency_ms"]["p50"].as_f64().unwrap();
    assert!((latency - 3.0).abs() < 1e-3, "{latency}");
    assert_eq!(summary["recording"], path.display().to_string());

    let run = read_recording(&path).unwrap();
    assert_eq!(
        run.metadata["run_info"]["time_base"],
        tg_app::recording::LIVE_TIME_BASE
    );
    assert_eq!(run.metadata["results"]["t0_stamp"], t0.to_string());
    let est = &run.require(topics::WRENCH_ESTIMATED).unwrap().columns;
    assert_eq!(est.len(), 35, "one estimate per acting tick");
    assert!(run
        .topic(topics::WRENCH_TRUE)
        .is_none_or(|t| t.columns.is_empty()));
    assert_eq!(
        run.require(topics::WRENCH_FILTERED).unwrap().columns.len(),
        35
    );
    let driver = &run.require(topics::WRENCH_DRIVER).unwrap().columns;
    assert_eq!(driver.len(), 40);
    assert_eq!(driver.text("frame_id").unwrap()[0], "m1n6s200_link_base");
    assert_eq!(driver.get("force.z").unwrap()[3], 1.5);
    let timing = &run.require(topics::LOOP_TIMING).unwrap().columns;
    assert_eq!(timing.len(), 50, "one per tick");
    let actions = timing.text("action").unwrap();
    assert_eq!(actions.iter().filter(|a| *a == "act").count(), 35);
    assert_eq!(timing.text("phase").unwrap().last().unwrap(), "fault");
    let events = &run.require(topics::EVENTS).unwrap().columns;
    assert!(events
        .text("detail")
        .unwrap()
        .iter()
        .any(|d| d.starts_with("watchdog")));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_stop_is_an_event_and_zero_from_then_on() {
    let mut ctrl = controller();
    let mut s = LiveSession::new(&ctrl, config(), None, &[]).unwrap();
    let mut m = Message::new();
    for k in 0..10u64 {
        m.offer(&mut s, k, 5.0 + k as f64 * 0.01);
        s.tick(&mut ctrl, 5.001 + k as f64 * 0.01);
    }
    s.stop("SIGTERM");
    for k in 10..20u64 {
        m.offer(&mut s, k, 5.0 + k as f64 * 0.01);
        let cmd = s.tick(&mut ctrl, 5.001 + k as f64 * 0.01);
        assert!(cmd.joint_velocity.iter().all(|v| *v == 0.0));
    }
    assert_eq!(s.status(&ctrl), "stopped");
    let events = s.take_events();
    assert!(
        events
            .iter()
            .any(|e| e.kind == "stopped" && e.detail == "SIGTERM"),
        "{events:?}"
    );
    let summary = s.summary(&ctrl);
    assert_eq!(
        (summary.stopped.as_deref(), summary.fault),
        (Some("SIGTERM"), None)
    );
}

#[test]
fn the_summary_has_the_demo_grasp_keys() {
    let keys = |v: serde_json::Value| -> Vec<String> {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    };
    let demo = keys(serde_json::to_value(GraspSummary::default()).unwrap());
    let live = keys(serde_json::to_value(LiveGraspSummary::default()).unwrap());
    assert_eq!(live, demo);
}

#[test]
fn the_steady_state_allocates_nothing() {
    assert!(counter_is_installed());
    let mut ctrl = controller();
    let dir = std::env::temp_dir().join(format!("tg_live_alloc_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    for record in [None, Some(path.as_path())] {
        let mut s = LiveSession::new(&ctrl, config(), record, &[]).unwrap();
        let mut m = Message::new();
        let owned = m.names.clone();
        let refs: Vec<&str> = owned.iter().map(String::as_str).collect();
        // Warm-up: the names are matched, the check passes, the controller starts.
        for k in 0..20u64 {
            m.offer(&mut s, k, 10.0 + k as f64 * 0.01);
            s.tick(&mut ctrl, 10.001 + k as f64 * 0.01);
        }
        let before = allocations_on_this_thread();
        for k in 20..520u64 {
            let stamp = 10.0 + k as f64 * 0.01;
            for j in 0..6 {
                m.effort[j] = 1e-3 * (((k * 7 + j as u64 * 3) % 5) as f64 - 2.0);
            }
            s.offer(
                stamp,
                stamp + 0.001,
                &refs,
                &m.position,
                &m.velocity,
                &m.effort,
            )
            .unwrap()
            .unwrap();
            s.offer_driver_wrench(stamp, [0.0; 6]);
            s.tick(&mut ctrl, stamp + 0.002);
            s.mark_sent(stamp + 0.003);
        }
        let allocations = allocations_on_this_thread() - before;
        assert_eq!(allocations, 0, "recording: {}", record.is_some());
        assert_eq!(s.status(&ctrl), "approaching");
        s.finish(&ctrl).unwrap();
        ctrl.reset();
    }
    std::fs::remove_dir_all(&dir).ok();
}
