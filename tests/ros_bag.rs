//! ROS 2 bags as input: a simulated free-motion collection and a grasp episode written as the
//! Kinova driver would log them (sensor_msgs/msg/JointState in CDR on
//! `/m1n6s200_driver/out/joint_state`, wall-clock stamps, finger joints included, the joints in
//! a different order in every message), written here with the `mcap` crate and `cdr-encoding`
//! independently of the reader's own message types. Then: training from the bag equals training
//! from the CSV of the same samples; offline estimation reproduces the in-loop estimate and the
//! simulation's truth; rosbag2 directories, and the typed errors.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use byteorder::LittleEndian;
use serde::Serialize;
use tg_app::estimate::{estimate, read_joint_log};
use tg_app::oracle::OracleBias;
use tg_app::{grasp::GraspRun, grasp::GraspSetup};
use tg_calibration::{AnyBiasModel, BiasModel};
use tg_controller::ControllerParams;
use tg_kinematics::Robot;
use tg_recorder::{FreeMotionColumns, ReadOptions, RecorderError};
use tg_ros::{RosError, TimeSource};
use tg_sim::{collect_free_motion, ExcitationPlan, ObjectSpec, SimConfig};

const TOPIC: &str = "/m1n6s200_driver/out/joint_state";
/// 2025-12-10 UTC: the bags carry a UNIX wall clock, as ROS does.
const EPOCH_NS: u64 = 1_765_324_800_000_000_000;
/// The driver's stamp precedes the bag's receive (log) time by this much.
const LATENCY_NS: u64 = 2_000_000;

#[derive(Serialize)]
struct RosTime {
    sec: i32,
    nanosec: u32,
}

#[derive(Serialize)]
struct RosHeader {
    stamp: RosTime,
    frame_id: String,
}

#[derive(Serialize)]
struct RosJointState {
    header: RosHeader,
    name: Vec<String>,
    position: Vec<f64>,
    velocity: Vec<f64>,
    effort: Vec<f64>,
}

const JOINT_STATE_MSG: &str = "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort\n\
================================================================================\nMSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";

/// One bag message: header stamp, log time, and the arm's q, qd, tau in URDF order.
#[derive(Clone)]
struct Sample {
    stamp_ns: u64,
    log_ns: u64,
    q: Vec<f64>,
    qd: Vec<f64>,
    tau: Vec<f64>,
}

fn samples_of(c: &FreeMotionColumns, t_ns: impl Fn(usize) -> u64) -> Vec<Sample> {
    let n = c.dof();
    (0..c.len())
        .map(|k| {
            let stamp_ns = EPOCH_NS + t_ns(k);
            Sample {
                stamp_ns,
                log_ns: stamp_ns + LATENCY_NS,
                q: c.q[k * n..(k + 1) * n].to_vec(),
                qd: c.qd[k * n..(k + 1) * n].to_vec(),
                tau: c.tau[k * n..(k + 1) * n].to_vec(),
            }
        })
        .collect()
}

fn cdr(msg: &RosJointState) -> Vec<u8> {
    let mut out = vec![0, 1, 0, 0];
    out.extend(cdr_encoding::to_vec::<_, LittleEndian>(msg).unwrap());
    out
}

/// The message of sample `k`: the six arm joints and two finger joints, rotated by `k` so
/// that no two consecutive messages share an order.
fn message(s: &Sample, k: usize) -> RosJointState {
    let mut joints: Vec<(String, f64, f64, f64)> = (0..6)
        .map(|j| {
            (
                format!("m1n6s200_joint_{}", j + 1),
                s.q[j],
                s.qd[j],
                s.tau[j],
            )
        })
        .collect();
    joints.push(("m1n6s200_joint_finger_1".into(), 0.3, 0.0, 0.05));
    joints.push(("m1n6s200_joint_finger_2".into(), 0.3, 0.0, -0.05));
    let len = joints.len();
    joints.rotate_left(k % len);
    if k % 2 == 1 {
        joints.swap(0, 7);
    }
    RosJointState {
        header: RosHeader {
            stamp: RosTime {
                sec: (s.stamp_ns / 1_000_000_000) as i32,
                nanosec: (s.stamp_ns % 1_000_000_000) as u32,
            },
            frame_id: String::new(),
        },
        name: joints.iter().map(|j| j.0.clone()).collect(),
        position: joints.iter().map(|j| j.1).collect(),
        velocity: joints.iter().map(|j| j.2).collect(),
        effort: joints.iter().map(|j| j.3).collect(),
    }
}

/// What a bag holds besides the joint states.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Extra {
    /// A `/rosout` topic of another schema (rcl_interfaces/msg/Log).
    Rosout,
    /// A second JointState topic.
    SecondJointState,
    /// Nothing.
    None,
}

/// Writes a ROS 2 bag file as rosbag2's MCAP storage does (profile `ros2`, `ros2msg` schemas,
/// `cdr` messages). `edit` may change each message before it is encoded.
fn write_bag(
    path: &Path,
    samples: &[Sample],
    extra: Extra,
    edit: &dyn Fn(usize, &mut RosJointState),
) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library("rosbag2 (test)")
        .create(file)
        .unwrap();
    let qos = BTreeMap::from([("offered_qos_profiles".to_string(), String::new())]);
    let js = w
        .add_schema(
            "sensor_msgs/msg/JointState",
            "ros2msg",
            JOINT_STATE_MSG.as_bytes(),
        )
        .unwrap();
    let ch = w.add_channel(js, TOPIC, "cdr", &qos).unwrap();
    let second = (extra == Extra::SecondJointState)
        .then(|| w.add_channel(js, "/joint_states", "cdr", &qos).unwrap());
    let rosout = (extra == Extra::Rosout).then(|| {
        let log = w
            .add_schema(
                "rcl_interfaces/msg/Log",
                "ros2msg",
                b"uint8 level\nstring msg\n",
            )
            .unwrap();
        w.add_channel(log, "/rosout", "cdr", &qos).unwrap()
    });
    for (k, s) in samples.iter().enumerate() {
        let mut msg = message(s, k);
        edit(k, &mut msg);
        let header = |channel_id| mcap::records::MessageHeader {
            channel_id,
            sequence: k as u32,
            log_time: s.log_ns,
            publish_time: s.log_ns,
        };
        w.write_to_known_channel(&header(ch), &cdr(&msg)).unwrap();
        if let Some(c) = second {
            w.write_to_known_channel(&header(c), &cdr(&msg)).unwrap();
        }
        if let (Some(c), 0) = (rosout, k % 100) {
            w.write_to_known_channel(
                &header(c),
                &[0, 1, 0, 0, 20, 0, 0, 0, 3, 0, 0, 0, b'h', b'i', 0],
            )
            .unwrap();
        }
    }
    w.finish().unwrap();
}

fn no_edit(_: usize, _: &mut RosJointState) {}

struct Fixture {
    dir: PathBuf,
    free_csv: PathBuf,
    free_bag: PathBuf,
    free: FreeMotionColumns,
    grasp_bag: PathBuf,
    grasp_samples: Vec<Sample>,
    run: GraspRun,
    setup: GraspSetup,
}

fn oracle() -> OracleBias {
    OracleBias::new(Robot::mico(), SimConfig::default().bias).unwrap()
}

/// The simulations, once for all tests: 3 s of free motion at 1 kHz, and a grasp of the soda
/// can at the real Mico's 100 Hz with the oracle calibration (the physical floor, so that the
/// comparison with the truth tests the replay, not a calibration's error).
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        // Cargo's scratch directory for tests (under target/), emptied first: 4 MB of logs
        // per run stay out of the system's temporary directory.
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("tg_ros_bag");
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let log = collect_free_motion(
            &SimConfig::default(),
            &ExcitationPlan {
                duration: 3.0,
                ..ExcitationPlan::default()
            },
        )
        .unwrap();
        let dataset = tg_app::collect::dataset_from_log(&log).unwrap();
        let free_csv = dir.join("free.csv");
        dataset.save_csv(&free_csv).unwrap();
        let free = FreeMotionColumns {
            joint_names: dataset.joint_names().unwrap().to_vec(),
            t: dataset.t().to_vec(),
            q: dataset.q().to_vec(),
            qd: dataset.qd().to_vec(),
            tau: dataset.tau().to_vec(),
            skipped: 0,
        };
        let free_bag = dir.join("free.mcap");
        let free_samples = samples_of(&free, |k| tg_recorder::secs_to_ns(free.t[k]));
        write_bag(&free_bag, &free_samples, Extra::Rosout, &no_edit);

        let object = ObjectSpec::bundled("soda_can").unwrap();
        let setup = GraspSetup {
            object,
            seed: 1,
            sim: SimConfig {
                control_rate_hz: 100,
                ..SimConfig::default()
            },
            params: ControllerParams::default(),
            max_time: 10.0,
        };
        let recording = dir.join("grasp_run.mcap");
        let run = tg_app::grasp::grasp(&setup, oracle(), Some(&recording)).unwrap();
        // The joint data the controller saw, from the episode's own recording.
        let seen = FreeMotionColumns::read(&recording).unwrap();
        assert_eq!(seen.len(), run.trace.t.len());
        let grasp_samples = samples_of(&seen, |k| tg_recorder::secs_to_ns(seen.t[k]));
        let grasp_bag = dir.join("grasp.mcap");
        write_bag(&grasp_bag, &grasp_samples, Extra::None, &no_edit);
        Fixture {
            dir,
            free_csv,
            free_bag,
            free,
            grasp_bag,
            grasp_samples,
            run,
            setup,
        }
    })
}

fn cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_tactile-grasp"))
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn a_bag_gives_the_samples_and_the_model_of_its_csv() {
    let f = fixture();
    // Read back by name despite the shuffled order and the finger joints, header time.
    let log = read_joint_log(&f.free_bag, None, TimeSource::Header).unwrap();
    assert_eq!(
        log.topic, TOPIC,
        "the only JointState topic (beside /rosout)"
    );
    assert_eq!(log.samples.joint_names, f.free.joint_names);
    assert_eq!(log.samples.q, f.free.q);
    assert_eq!(log.samples.qd, f.free.qd);
    assert_eq!(log.samples.tau, f.free.tau);
    let first = tg_recorder::secs_to_ns(f.free.t[0]);
    assert_eq!(log.start_ns, EPOCH_NS + first);
    assert_eq!(log.time_used, TimeSource::Header);
    assert!(log.time_note.is_none());
    for (a, b) in log.samples.t.iter().zip(&f.free.t) {
        assert!((a - (b - f.free.t[0])).abs() < 1e-9, "{a} vs {b}");
    }
    let by_log_time = read_joint_log(&f.free_bag, Some(TOPIC), TimeSource::Log).unwrap();
    assert_eq!(by_log_time.start_ns, EPOCH_NS + first + LATENCY_NS);

    // The command line trains the same model from both.
    let from_bag = f.dir.join("from_bag.safetensors");
    let from_csv = f.dir.join("from_csv.safetensors");
    for (data, out, topic) in [
        (&f.free_bag, &from_bag, Some(TOPIC)),
        (&f.free_csv, &from_csv, None),
    ] {
        let mut args = vec![
            "train",
            "--kind",
            "model-based",
            "--data",
            s(data),
            "--out",
            s(out),
        ];
        if let Some(t) = topic {
            args.extend(["--topic", t]);
        }
        let o = cli(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let robot = Robot::mico();
    let a = AnyBiasModel::load_with_robot(&from_bag, &robot).unwrap();
    let b = AnyBiasModel::load_with_robot(&from_csv, &robot).unwrap();
    let (mut ta, mut tb) = ([0.0; 6], [0.0; 6]);
    let (mut wa, mut wb) = (a.workspace(), b.workspace());
    for k in (0..f.free.len()).step_by(97) {
        let q = &f.free.q[k * 6..k * 6 + 6];
        let qd = &f.free.qd[k * 6..k * 6 + 6];
        a.predict(q, qd, &mut wa, &mut ta);
        b.predict(q, qd, &mut wb, &mut tb);
        // Equal up to round-off: the bag's stamps are integer nanoseconds and the CSV's times
        // decimal text, and training differentiates q̇ over them (the inertia removal).
        for j in 0..6 {
            assert!(
                (ta[j] - tb[j]).abs() <= 1e-9 * (1.0 + ta[j].abs()),
                "sample {k}: {ta:?} vs {tb:?}"
            );
        }
    }
    assert!(
        ta.iter().any(|v| v.abs() > 0.1),
        "a real prediction: {ta:?}"
    );
}

#[test]
fn estimate_on_the_grasp_bag_matches_the_loop_and_the_truth() {
    let f = fixture();
    let log = read_joint_log(&f.grasp_bag, Some(TOPIC), TimeSource::Header).unwrap();
    let run = estimate(&log, oracle(), Robot::mico(), &f.setup.params).unwrap();
    // The stamps are the simulation's times rounded to ns: 100 Hz within 0.01 %.
    assert!((run.rate_hz - 100.0).abs() < 0.01, "{}", run.rate_hz);
    let tr = &f.run.trace;
    assert_eq!(run.wrench_hand.len(), tr.t.len());
    // The same estimator on the same samples: equal but for the rate, which the replay takes
    // from the ns stamps (so the low-pass gain may differ in the last digits; measured 5e-14 N).
    let mut worst: f64 = 0.0;
    for (a, b) in run.wrench_hand.iter().zip(&tr.wrench_estimated) {
        for k in 0..6 {
            worst = worst.max((a[k] - b[k]).abs());
        }
    }
    eprintln!("offline vs in-loop: worst difference {worst:.3e}");
    assert!(worst < 1e-9, "offline vs in-loop: {worst}");
    for (a, b) in run.sigma_hand.iter().zip(&tr.wrench_sigma) {
        for k in 0..6 {
            assert!((a[k] - b[k]).abs() < 1e-9);
        }
    }
    // The contact test is the controller's: the first contact event is its detection.
    let t_contact = f
        .run
        .outcome
        .detected_contact_time_s
        .expect("the hand reaches the can within 10 s");
    let first = run.events.first().expect("a contact event");
    assert_eq!(first.kind, tg_recorder::GraspEventKind::Contact);
    let t0 = tr.t[0];
    assert!(
        (first.t + t0 - t_contact).abs() < 1e-6,
        "event at {} vs controller {t_contact}",
        first.t + t0
    );
    // Against the truth, after the contact has settled (0.3 s: the low-pass and the approach
    // law's transient): the mean force error over the rest of the episode. The oracle misses
    // the sensor drift, vibration, noise and the inertial torque, and the contact torques'
    // gain error (docs/CALIBRATION.md); those stay within 0.3 N on the mean.
    let start = t_contact + 0.3 - t0;
    let rows: Vec<usize> = (0..run.t.len()).filter(|&k| run.t[k] >= start).collect();
    assert!(rows.len() > 20, "{} rows after contact", rows.len());
    let mean = |w: &dyn Fn(usize) -> [f64; 6], i: usize| {
        rows.iter().map(|&k| w(k)[i]).sum::<f64>() / rows.len() as f64
    };
    let mut err2 = 0.0;
    let mut truth2 = 0.0;
    for i in 0..3 {
        let e = mean(&|k| run.wrench_filtered[k], i);
        let t = mean(&|k| tr.wrench_true[k], i);
        err2 += (e - t).powi(2);
        truth2 += t * t;
    }
    let (err, truth) = (err2.sqrt(), truth2.sqrt());
    eprintln!("mean force after contact: truth {truth:.3} N, error {err:.3} N");
    assert!(truth > 0.5, "a real contact force: {truth} N");
    assert!(err < 0.3, "force error {err} N against a {truth} N contact");
}

#[test]
fn the_cli_estimate_writes_a_recording_and_a_csv() {
    let f = fixture();
    let model = f.dir.join("cli_model.safetensors");
    let o = cli(&[
        "train",
        "--kind",
        "model-based",
        "--data",
        s(&f.free_csv),
        "--out",
        s(&model),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = f.dir.join("estimate_out");
    let o = cli(&[
        "estimate",
        "--data",
        s(&f.grasp_bag),
        "--model",
        s(&model),
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = tg_recorder::read_recording(out.join("estimate.mcap")).unwrap();
    let n = f.grasp_samples.len() as u64;
    for topic in ["/joint_states", "/joint_torques", "/wrench/estimated"] {
        assert_eq!(rec.require(topic).unwrap().info.count, n, "{topic}");
    }
    assert_eq!(
        rec.require("/wrench/estimated").unwrap().info.schema_name,
        "tactile_grasp.Wrench"
    );
    assert_eq!(rec.clock(), tg_recorder::Clock::Wall);
    assert_eq!(
        rec.time_range_ns().unwrap().0,
        EPOCH_NS,
        "the log's own clock"
    );
    assert!(rec
        .describe()
        .contains("wall-clock time from 2025-12-10 00:00:00.000 UTC"));
    let csv = std::fs::read_to_string(out.join("estimate.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("t,t_ns,force_x,"));
    assert_eq!(lines.count() as u64, n);
    // inspect: a human summary and JSON.
    let o = cli(&["inspect", s(&f.grasp_bag)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success());
    assert!(
        text.contains("wall-clock time") && !text.contains("simulation time"),
        "{text}"
    );
    assert!(text.contains("sensor_msgs/msg/JointState"), "{text}");
    let o = cli(&["inspect", "--json", s(&f.grasp_bag)]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["clock"], "wall");
    assert_eq!(v["topics"][TOPIC]["count"], n);
    assert_eq!(v["topics"][TOPIC]["decodable"], true);
}

#[test]
fn a_rosbag2_directory_reads_like_its_files() {
    let f = fixture();
    let dir = f.dir.join("rosbag2_dir");
    std::fs::create_dir_all(&dir).unwrap();
    let half = f.grasp_samples.len() / 2;
    write_bag(
        &dir.join("rosbag2_dir_0.mcap"),
        &f.grasp_samples[..half],
        Extra::None,
        &no_edit,
    );
    write_bag(
        &dir.join("rosbag2_dir_1.mcap"),
        &f.grasp_samples[half..],
        Extra::None,
        &no_edit,
    );
    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  relative_file_paths:\n    - rosbag2_dir_0.mcap\n    - rosbag2_dir_1.mcap\n",
    )
    .unwrap();
    let whole = read_joint_log(&f.grasp_bag, None, TimeSource::Header).unwrap();
    let split = read_joint_log(&dir, None, TimeSource::Header).unwrap();
    assert_eq!(split.samples, whole.samples);

    // sqlite3 storage: the conversion command.
    let db = f.dir.join("sqlite_bag");
    std::fs::create_dir_all(&db).unwrap();
    std::fs::write(db.join("metadata.yaml"), "storage_identifier: sqlite3\n").unwrap();
    std::fs::write(db.join("sqlite_bag_0.db3"), b"SQLite format 3\0rest").unwrap();
    let e = read_joint_log(&db, None, TimeSource::Header).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, tg_app::PipelineError::Ros(RosError::Sqlite3Bag { .. })),
        "{text}"
    );
    assert!(text.contains("rosbags-convert --src") && text.contains("--dst-storage mcap"));
}

fn ros_error(e: tg_app::PipelineError) -> RosError {
    match e {
        tg_app::PipelineError::Ros(r) => r,
        other => panic!("not a log-reading error: {other}"),
    }
}

#[test]
fn bad_bags_are_typed_errors_naming_the_culprit() {
    let f = fixture();
    let few = &f.grasp_samples[..20];
    // A topic of another schema.
    let e =
        ros_error(read_joint_log(&f.free_bag, Some("/rosout"), TimeSource::Header).unwrap_err());
    assert!(matches!(e, RosError::NotJointState { .. }), "{e}");
    let text = e.to_string();
    assert!(
        text.contains("/rosout") && text.contains("rcl_interfaces/msg/Log"),
        "{text}"
    );
    let o = cli(&[
        "train",
        "--data",
        s(&f.free_bag),
        "--topic",
        "/rosout",
        "--out",
        "x.safetensors",
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("rcl_interfaces/msg/Log"));

    // Two JointState topics and no --topic: both listed with their schema.
    let two = f.dir.join("two.mcap");
    write_bag(&two, few, Extra::SecondJointState, &no_edit);
    let e = ros_error(read_joint_log(&two, None, TimeSource::Header).unwrap_err());
    let text = e.to_string();
    assert!(
        matches!(e, RosError::SeveralJointStateTopics { .. }),
        "{text}"
    );
    assert!(
        text.contains(TOPIC) && text.contains("/joint_states (sensor_msgs/msg/JointState)"),
        "{text}"
    );

    // A missing arm joint.
    let missing = f.dir.join("missing.mcap");
    write_bag(&missing, few, Extra::None, &|_, m| {
        let i = m.name.iter().position(|n| n == "m1n6s200_joint_3").unwrap();
        for v in [&mut m.position, &mut m.velocity, &mut m.effort] {
            v.remove(i);
        }
        m.name.remove(i);
    });
    let e = ros_error(read_joint_log(&missing, None, TimeSource::Header).unwrap_err());
    assert!(
        matches!(&e, RosError::MissingJoint { joint, .. } if joint == "m1n6s200_joint_3"),
        "{e}"
    );

    // No efforts: the torques are required, by field name.
    let no_effort = f.dir.join("no_effort.mcap");
    write_bag(&no_effort, few, Extra::None, &|_, m| m.effort.clear());
    let e = ros_error(read_joint_log(&no_effort, None, TimeSource::Header).unwrap_err());
    assert!(e.to_string().contains("effort"), "{e}");

    // A message that is not CDR of its schema: the reader raises, naming topic and time.
    let broken = f.dir.join("broken.mcap");
    write_bag(&broken, few, Extra::None, &|k, m| {
        if k == 5 {
            m.name = vec!["x".repeat(3); 1]; // arrays of other lengths: still valid CDR
            m.position.clear();
        }
    });
    assert!(read_joint_log(&broken, None, TimeSource::Header).is_err());
    let garbage = f.dir.join("garbage.mcap");
    {
        let file = std::fs::File::create(&garbage).unwrap();
        let mut w = mcap::WriteOptions::new()
            .profile("ros2")
            .create(std::io::BufWriter::new(file))
            .unwrap();
        let js = w
            .add_schema(
                "sensor_msgs/msg/JointState",
                "ros2msg",
                JOINT_STATE_MSG.as_bytes(),
            )
            .unwrap();
        let ch = w.add_channel(js, TOPIC, "cdr", &BTreeMap::new()).unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 7,
            publish_time: 7,
        };
        w.write_to_known_channel(&header, &[0, 1, 0, 0, 1, 2])
            .unwrap();
        w.finish().unwrap();
    }
    let e = tg_ros::read_log(&garbage, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(e, RosError::Recorder(RecorderError::MessageDecode { .. })),
        "{e}"
    );
    assert!(
        e.to_string().contains(TOPIC) && e.to_string().contains("log time 7 ns"),
        "{e}"
    );

    // Zero header stamps: the log time, said.
    let unstamped = f.dir.join("unstamped.mcap");
    write_bag(&unstamped, few, Extra::None, &|_, m| {
        m.header.stamp = RosTime { sec: 0, nanosec: 0 };
    });
    let log = read_joint_log(&unstamped, None, TimeSource::Header).unwrap();
    assert_eq!(log.time_used, TimeSource::Log);
    assert!(log.time_note.unwrap().contains("zero"));
    assert_eq!(log.start_ns, few[0].log_ns);

    // A ROS 1 bag is never parsed as CSV, whatever its name.
    for name in ["old.bag", "old.csv"] {
        let bag = f.dir.join(name);
        std::fs::write(&bag, b"#ROSBAG V2.0\nE\0\0\0").unwrap();
        let e = tg_ros::read_log(&bag, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, RosError::Ros1Bag { .. }), "{e}");
        let o = cli(&["train", "--data", s(&bag), "--out", "x.safetensors"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(
            err.contains("ROS 1 bag")
                && err.contains("rosbags-convert --src IN.bag --dst OUT --dst-storage mcap"),
            "{err}"
        );
    }
}

#[test]
fn collect_writes_a_recording_for_mcap_and_refuses_other_names() {
    let f = fixture();
    let out = f.dir.join("collected.mcap");
    let o = cli(&["collect", "--duration", "0.5", "--out", s(&out)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec = tg_recorder::read_recording(&out).unwrap();
    assert_eq!(rec.clock(), tg_recorder::Clock::Simulation);
    let data = FreeMotionColumns::from_recording(&rec).unwrap();
    assert_eq!(data.len(), 500);
    assert!(rec.describe().contains("simulation time"));
    let o = cli(&[
        "collect",
        "--duration",
        "0.5",
        "--out",
        s(&f.dir.join("x.bag")),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("neither .csv nor .mcap"));
}

/// A change to message `k` before it is encoded.
type Edit = dyn Fn(usize, &mut RosJointState);

/// The command line refuses implausible logs with a non-zero exit and the fix on stderr, and
/// prints the estimator's rate (issue 34, item 4).
#[test]
fn the_cli_refuses_implausible_logs_and_prints_the_rate() {
    let f = fixture();
    let model = f.dir.join("plausible_model.safetensors");
    let o = cli(&[
        "train",
        "--kind",
        "model-based",
        "--data",
        s(&f.free_csv),
        "--out",
        s(&model),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The grasp bag as it is: the rate in the summary (100 Hz, the real Mico's).
    let out = f.dir.join("plausible_ok");
    let o = cli(&[
        "estimate",
        "--data",
        s(&f.grasp_bag),
        "--model",
        s(&model),
        "--out",
        s(&out),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && stdout.contains("samples at 100.0 Hz"),
        "{stdout}"
    );
    let cases: [(&str, &Edit, &str); 3] = [
        // Header stamps in microseconds: the old estimator ran at 1 MHz.
        (
            "us.mcap",
            &|k, m| {
                m.header.stamp = RosTime {
                    sec: 1_765_324_800,
                    nanosec: (k * 10_000) as u32,
                };
            },
            "sampling rate of 100000.000000 Hz",
        ),
        // kinova-ros's placeholder.
        (
            "zero_effort.mcap",
            &|_, m| m.effort.iter_mut().for_each(|e| *e = 0.0),
            "the effort of joint m1n6s200_joint_1 is 0 N m",
        ),
        // A joint named twice.
        (
            "twice.mcap",
            &|k, m| {
                if k == 3 {
                    let arm = m.name.iter().position(|n| n == "m1n6s200_joint_2").unwrap();
                    let finger = m.name.iter().position(|n| n.contains("finger")).unwrap();
                    m.name[finger] = m.name[arm].clone();
                }
            },
            "message 3 (log time",
        ),
    ];
    for (name, edit, says) in cases {
        let bag = f.dir.join(name);
        write_bag(&bag, &f.grasp_samples, Extra::None, edit);
        let out = f.dir.join(format!("plausible_{name}"));
        let o = cli(&[
            "estimate",
            "--data",
            s(&bag),
            "--model",
            s(&model),
            "--out",
            s(&out),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}");
        assert!(err.contains(says) && err.contains(TOPIC), "{name}: {err}");
        assert!(!out.join("estimate.csv").exists(), "{name}");
        // `train` refuses the same log before it fits anything.
        let m = f.dir.join(format!("{name}.safetensors"));
        let o = cli(&[
            "train",
            "--kind",
            "model-based",
            "--data",
            s(&bag),
            "--out",
            s(&m),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && !m.exists(), "{name}: {err}");
        assert!(
            err.contains(says.split(" of joint").next().unwrap()),
            "{name}: {err}"
        );
    }
    // A truncated bag: used, with a warning naming it and the bytes read. Four times the free
    // motion, so that the bag has several chunks and the cut keeps some.
    let cut = f.dir.join("cut.mcap");
    let span = f.free.t.len() as u64 * 1_000_000;
    let long: Vec<Sample> = (0..4u64)
        .flat_map(|rep| {
            samples_of(&f.free, |k| tg_recorder::secs_to_ns(f.free.t[k]))
                .into_iter()
                .map(move |mut s| {
                    s.stamp_ns += rep * span;
                    s.log_ns += rep * span;
                    s
                })
        })
        .collect();
    write_bag(&cut, &long, Extra::None, &no_edit);
    let len = std::fs::metadata(&cut).unwrap().len();
    std::fs::OpenOptions::new()
        .write(true)
        .open(&cut)
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    let m = f.dir.join("cut.safetensors");
    let o = cli(&[
        "train",
        "--kind",
        "model-based",
        "--data",
        s(&cut),
        "--topic",
        TOPIC,
        "--out",
        s(&m),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!("warning: {} is truncated: read ", cut.display()))
            && err.contains(&format!("of its {} bytes", len / 2)),
        "{err}"
    );
}
