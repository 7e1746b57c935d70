//! ROS 2 bags read as recordings, on small bags written here as rosbag2 writes them: the CDR
//! JointState topic decodes into columns through tg-ros (and only through it: the recorder
//! alone counts it), a rosbag2 directory reads like its files, and what cannot be read is a
//! typed error naming the file. The full pipeline on bags (training, estimation, the command
//! line) is the workspace's `tests/ros_bag.rs`.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use common::TOPIC;
use tg_recorder::{ReadOptions, RecorderError};
use tg_ros::msg::{Header, JointState, Time};
use tg_ros::{JointLog, JointLogOptions, LogFormat, RosError, TimeSource};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tg-ros-bag-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Message `k`: two arm joints in reverse order and a finger, stamped 1 ms apart.
fn message(k: u64) -> JointState {
    let x = k as f64;
    JointState {
        header: Header {
            stamp: Time::from_ns(1_765_324_800_000_000_000 + k * 1_000_000),
            frame_id: String::new(),
        },
        name: vec!["j2".into(), "j1".into(), "finger_1".into()],
        position: vec![0.2 * x, 0.1 * x, 0.5],
        velocity: vec![0.02, 0.01, 0.0],
        effort: vec![-2.0 - x, 1.0 + x, 0.0],
    }
}

/// A bag of messages `ks` on `TOPIC` (CDR), plus a `/chatter` string topic it cannot decode.
fn write_bag(path: &Path, ks: std::ops::Range<u64>, payload: impl Fn(u64) -> Vec<u8>) {
    let (mut w, ch) = common::bag_writer(path);
    let st = w.add_schema("std_msgs/msg/String", "ros2msg", b"").unwrap();
    let chatter = w
        .add_channel(st, "/chatter", "cdr", &BTreeMap::new())
        .unwrap();
    for k in ks {
        let t = 1_765_324_800_000_000_000 + k * 1_000_000 + 500;
        let header = |channel_id| mcap::records::MessageHeader {
            channel_id,
            sequence: k as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header(ch), &payload(k)).unwrap();
        w.write_to_known_channel(&header(chatter), &[0, 1, 0, 0, 1, 0, 0, 0, 0])
            .unwrap();
    }
    w.finish().unwrap();
}

fn cdr(k: u64) -> Vec<u8> {
    message(k).to_cdr()
}

/// A scratch directory holding `bag.mcap` of messages `0..n`.
fn bag_of(name: &str, n: u64) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let bag = dir.join("bag.mcap");
    write_bag(&bag, 0..n, cdr);
    (dir, bag)
}

#[test]
fn a_bag_decodes_its_joint_states_into_columns() {
    let (dir, bag) = bag_of("columns", 5);
    let rec = tg_ros::read_log(&bag, &ReadOptions::default()).unwrap();
    let js = rec.require(TOPIC).unwrap();
    assert!(js.info.decodable && js.info.decoded);
    assert_eq!(js.columns.len(), 5);
    assert_eq!(js.columns.text("name[1]").unwrap()[0], "j1");
    assert_eq!(js.columns.get("position[0]").unwrap()[3], 0.2 * 3.0);
    assert_eq!(js.columns.get("header.stamp.nanosec").unwrap()[2], 2e6);
    let chatter = &rec.topics["/chatter"].info;
    assert!(!chatter.decodable && !chatter.decoded);
    assert_eq!(chatter.count, 5);

    // The recorder alone reads the same file, but decodes only JSON: CDR is tg-ros's.
    let plain = tg_recorder::read_recording(&bag).unwrap();
    let info = &plain.topics[TOPIC].info;
    assert!(!info.decodable && !info.decoded);
    assert_eq!(info.count, 5);
    assert_eq!(tg_ros::detect(&bag).unwrap(), LogFormat::Mcap);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_joint_log_takes_the_robots_joints_by_name() {
    let (dir, bag) = bag_of("joint_log", 4);
    let options = JointLogOptions {
        topic: None,
        time: TimeSource::Header,
        joints: vec!["j1".into(), "j2".into()],
    };
    let log = JointLog::read(&bag, &options).unwrap();
    assert_eq!(log.topic, TOPIC);
    assert_eq!(log.time_used, TimeSource::Header);
    assert_eq!(log.start_ns, 1_765_324_800_000_000_000);
    assert_eq!(log.samples.t, [0.0, 0.001, 0.002, 0.003]);
    assert_eq!(&log.samples.q[2..4], &[0.1, 0.2]); // row 1: j1, j2
    assert_eq!(&log.samples.tau[2..4], &[2.0, -3.0]);

    let refused = |o: JointLogOptions| JointLog::read(&bag, &o).unwrap_err();
    let e = refused(JointLogOptions {
        joints: vec!["j1".into(), "j7".into()],
        ..options.clone()
    });
    assert!(
        matches!(&e, RosError::MissingJoint { joint, .. } if joint == "j7"),
        "{e}"
    );
    assert!(e.to_string().contains("(it has: j2, j1, finger_1)"), "{e}");
    let e = refused(JointLogOptions {
        topic: Some("/chatter".into()),
        ..options
    });
    assert!(matches!(e, RosError::NotJointState { .. }), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_rosbag2_directory_reads_as_one_recording() {
    let (dir, whole) = bag_of("split", 12);
    let split = dir.join("bag_dir");
    std::fs::create_dir_all(&split).unwrap();
    // Written out of order; the metadata's order is the split order.
    write_bag(&split.join("bag_10.mcap"), 8..12, cdr);
    write_bag(&split.join("bag_1.mcap"), 4..8, cdr);
    write_bag(&split.join("bag_0.mcap"), 0..4, cdr);
    std::fs::write(
        split.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  storage_identifier: mcap\n  relative_file_paths:\n  \
         - bag_0.mcap\n  - bag_1.mcap\n  - bag_10.mcap\n",
    )
    .unwrap();
    assert!(matches!(
        tg_ros::detect(&split).unwrap(),
        LogFormat::Rosbag2 { files } if files.len() == 3
    ));
    let a = tg_ros::read_log(&whole, &ReadOptions::default()).unwrap();
    let b = tg_ros::read_log(&split, &ReadOptions::default()).unwrap();
    assert_eq!(b.path, split);
    assert_eq!(b.topics[TOPIC].columns, a.topics[TOPIC].columns);
    assert_eq!(b.topics[TOPIC].info.count, 12);

    // Without metadata.yaml a directory is not a bag; with only .db3 files it is sqlite3.
    std::fs::remove_file(split.join("metadata.yaml")).unwrap();
    let e = tg_ros::read_log(&split, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(e, RosError::Recorder(RecorderError::NotAFile { .. })),
        "{e}"
    );
    let db = dir.join("sqlite");
    std::fs::create_dir_all(&db).unwrap();
    std::fs::write(db.join("metadata.yaml"), "storage_identifier: sqlite3\n").unwrap();
    std::fs::write(db.join("sqlite_0.db3"), b"SQLite format 3\0rest").unwrap();
    let e = tg_ros::read_log(&db, &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, RosError::Sqlite3Bag { .. }), "{e}");
    assert!(e.to_string().contains(tg_ros::bag::SQLITE3_CONVERT), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn what_cannot_be_read_is_a_typed_error_naming_the_file() {
    let dir = scratch("errors");
    // A message that is not CDR of its schema: the topic and the log time are named.
    let garbage = dir.join("garbage.mcap");
    write_bag(&garbage, 0..3, |k| {
        if k == 1 {
            vec![0, 1, 0, 0, 1, 2]
        } else {
            cdr(k)
        }
    });
    let e = tg_ros::read_log(&garbage, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(e, RosError::Recorder(RecorderError::MessageDecode { .. })),
        "{e}"
    );
    let text = e.to_string();
    assert!(
        text.contains(TOPIC)
            && text.contains("log time 1765324800001000500 ns")
            && text.contains("not a sensor_msgs/msg/JointState in CDR"),
        "{text}"
    );
    // Not decoding that topic reads the rest.
    let only_chatter = ReadOptions {
        decode: true,
        topics: Some(vec!["/chatter".into()]),
    };
    assert!(tg_ros::read_log(&garbage, &only_chatter).is_ok());

    // A ROS 1 bag, whatever its name, before anything parses it.
    for name in ["old.bag", "old.mcap", "old.csv"] {
        let bag = dir.join(name);
        std::fs::write(&bag, b"#ROSBAG V2.0\nE\0\0\0").unwrap();
        let e = tg_ros::read_log(&bag, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, RosError::Ros1Bag { .. }), "{name}: {e}");
        assert!(e.to_string().contains(tg_ros::bag::ROS1_CONVERT), "{e}");
        assert!(matches!(
            tg_ros::detect(&bag),
            Err(RosError::Ros1Bag { .. })
        ));
    }
    // A .bag name with other content is still refused as ROS 1; a .csv is not a log.
    let csv = dir.join("data.csv");
    std::fs::write(&csv, "t,q1\n0,0\n").unwrap();
    assert_eq!(tg_ros::detect(&csv).unwrap(), LogFormat::Other);
    let named = dir.join("named.bag");
    std::fs::write(&named, "t,q1\n").unwrap();
    assert!(matches!(
        tg_ros::detect(&named),
        Err(RosError::Ros1Bag { .. })
    ));
    std::fs::remove_dir_all(&dir).unwrap();
}
