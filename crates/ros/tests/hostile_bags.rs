//! Hostile ROS 2 bags (issue 34, items 1-2): a zstd bag of JointState messages whose
//! `header.frame_id` is 40 MB of one letter, a sequence claiming more elements than any arm
//! has, and a rosbag2 directory whose split files pass the size limit together. Each ends in
//! the recorder's `LimitExceeded` naming the topic, the message index and the bound, before
//! anything is allocated for what the message claims.
//!
//! The bags are written into cargo's `CARGO_TARGET_TMPDIR`; the large splits are sparse.

mod common;

use std::path::{Path, PathBuf};

use common::TOPIC;
use tg_recorder::{ReadOptions, RecorderError};
use tg_ros::msg::{Header, JointState, Time};
use tg_ros::{JointLog, JointLogOptions, RosError};

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("tg-ros-hostile-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A bag (zstd, as rosbag2 writes it) of these CDR payloads on `TOPIC`.
fn write_bag(path: &Path, payloads: &[Vec<u8>]) {
    let (mut w, ch) = common::bag_writer(path);
    for (k, p) in payloads.iter().enumerate() {
        let t = 1_765_324_800_000_000_000 + k as u64 * 1_000_000;
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: k as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, p).unwrap();
    }
    w.finish().unwrap();
}

fn joint_state(k: u64, frame_id: String) -> JointState {
    JointState {
        header: Header {
            stamp: Time::from_ns(1_765_324_800_000_000_000 + k * 1_000_000),
            frame_id,
        },
        name: vec!["j1".into(), "j2".into()],
        position: vec![0.1, 0.2],
        velocity: vec![0.0, 0.0],
        effort: vec![1.0, -1.0],
    }
}

/// `LimitExceeded` from `setting`, naming the topic, message `index` and the bound.
fn assert_limit(e: RosError, setting: &str, index: u64, limit: u64) {
    let text = e.to_string();
    match e {
        RosError::Recorder(RecorderError::LimitExceeded {
            setting: s,
            limit: l,
            ..
        }) => assert_eq!((s, l), (setting, limit), "{text}"),
        other => panic!("expected LimitExceeded({setting}), got {other:?}"),
    }
    assert!(text.contains(&format!("topic {TOPIC}")), "{text}");
    assert!(text.contains(&format!("message {index} ")), "{text}");
    assert!(text.contains(&format!("limit of {limit}")), "{text}");
    assert!(text.contains(setting), "{text}");
}

#[test]
fn a_40_mb_frame_id_is_an_error_not_an_abort() {
    let dir = scratch("frame-id");
    let bag = dir.join("bomb.mcap");
    let long = "x".repeat(40 << 20);
    let payloads = vec![
        joint_state(0, String::new()).to_cdr(),
        joint_state(1, long.clone()).to_cdr(),
        joint_state(2, long).to_cdr(),
    ];
    write_bag(&bag, &payloads);
    drop(payloads);
    let size = std::fs::metadata(&bag).unwrap().len();
    assert!(size < 1 << 20, "a compression bomb: {size} bytes");
    let e = tg_ros::read_log(&bag, &ReadOptions::default()).unwrap_err();
    assert_limit(e, "max_string_bytes", 1, 64 << 10);
    let options = JointLogOptions {
        joints: vec!["j1".into(), "j2".into()],
        ..Default::default()
    };
    let e = JointLog::read(&bag, &options).unwrap_err();
    assert_limit(e, "max_string_bytes", 1, 64 << 10);
    // Not decoding (inspect) reads it: only counts and times.
    let index = tg_ros::read_log(
        &bag,
        &ReadOptions {
            decode: false,
            topics: None,
        },
    )
    .unwrap();
    assert_eq!(index.topics[TOPIC].info.count, 3);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_sequence_count_is_checked_before_its_elements_are_read() {
    let dir = scratch("sequence");
    let bag = dir.join("claims.mcap");
    // Stamp, an empty frame id, then a name sequence claiming 200,000 strings that are not
    // there: refused by its count, not by running out of bytes.
    let mut cdr = vec![0, 1, 0, 0];
    cdr.extend(5i32.to_le_bytes());
    cdr.extend(0u32.to_le_bytes());
    cdr.extend(1u32.to_le_bytes());
    cdr.push(0);
    cdr.resize(cdr.len().next_multiple_of(4), 0);
    cdr.extend(200_000u32.to_le_bytes());
    write_bag(&bag, &[joint_state(0, String::new()).to_cdr(), cdr]);
    let e = tg_ros::read_log(&bag, &ReadOptions::default()).unwrap_err();
    assert_limit(e, "max_sequence_len", 1, 100_000);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn split_files_share_the_size_limit() {
    let dir = scratch("split");
    std::fs::write(
        dir.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  relative_file_paths: [split_0.mcap, split_1.mcap]\n",
    )
    .unwrap();
    for i in 0..2 {
        let p = dir.join(format!("split_{i}.mcap"));
        write_bag(&p, &[joint_state(0, String::new()).to_cdr()]);
        // Sparse: 9 GiB each, under the 16 GiB limit alone.
        std::fs::OpenOptions::new()
            .write(true)
            .open(&p)
            .unwrap()
            .set_len(9 << 30)
            .unwrap();
    }
    let e = tg_ros::read_log(&dir, &ReadOptions::default()).unwrap_err();
    let text = e.to_string();
    match e {
        RosError::Recorder(RecorderError::LimitExceeded {
            setting, actual, ..
        }) => assert_eq!((setting, actual), ("max_file_bytes", 18 << 30)),
        other => panic!("expected LimitExceeded, got {other:?}"),
    }
    assert!(text.contains(&*dir.to_string_lossy()), "{text}");
    assert!(text.contains("total size of its 2 files"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_read_stops_when_asked() {
    let dir = scratch("stop");
    let bag = dir.join("long.mcap");
    let payloads: Vec<Vec<u8>> = (0..20_000)
        .map(|k| joint_state(k, String::new()).to_cdr())
        .collect();
    write_bag(&bag, &payloads);
    let e = tg_ros::read_log_cancellable(&bag, &ReadOptions::default(), &|| true).unwrap_err();
    assert!(
        matches!(e, RosError::Recorder(RecorderError::Cancelled { .. })),
        "{e:?}"
    );
    let options = JointLogOptions::default();
    let e = JointLog::read_cancellable(&bag, &options, &|| true).unwrap_err();
    assert!(
        matches!(e, RosError::Recorder(RecorderError::Cancelled { .. })),
        "{e:?}"
    );
    assert_eq!(
        JointLog::read(&bag, &options).unwrap().samples.len(),
        20_000
    );
    std::fs::remove_dir_all(&dir).ok();
}
