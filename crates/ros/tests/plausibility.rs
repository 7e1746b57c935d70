//! Plausibility of real logs (issue 34, item 4): header stamps in another unit, out of order,
//! partly zero or negative; a joint named twice; a rosbag2 directory read as its
//! `metadata.yaml` lists it; truncated files said, not used silently. Then generators of stamp
//! units and orders and of string and sequence lengths around the decoder's bounds, whose
//! every log must end in a typed error naming the topic or in samples whose times strictly
//! increase at a plausible rate.
//!
//! The bags are written into cargo's `CARGO_TARGET_TMPDIR` with the mcap crate, as rosbag2
//! writes them (`common::bag_writer`).

mod common;

use std::path::{Path, PathBuf};

use common::TOPIC;
use proptest::prelude::*;
use tg_recorder::{ReadOptions, RecorderError};
use tg_ros::joint_log::PLAUSIBLE_RATE_HZ;
use tg_ros::msg::{Header, JointState, Time};
use tg_ros::{JointLog, JointLogOptions, LogWarning, RosError, TimeSource};

/// The bags' epoch: 2025-12-10, in ns.
const EPOCH: u64 = 1_765_324_800_000_000_000;

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("tg-ros-plausibility-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Message `k` of a log: joints j1, j2 and a finger, stamped `stamp`.
fn message(k: usize, stamp: Time) -> JointState {
    let s = k as f64 * 0.001;
    JointState {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        name: vec!["j1".into(), "j2".into(), "finger".into()],
        position: vec![0.1 + s, 0.2 - s, 0.0],
        velocity: vec![1.0, -1.0, 0.0],
        effort: vec![1.0 + (s * 7.0).sin(), -1.0 + s, 0.0],
    }
}

/// A bag of `msgs` on `TOPIC`, message `k` logged at `log_ns(k)`.
fn write_bag(path: &Path, msgs: &[JointState], log_ns: impl Fn(usize) -> u64) {
    let (mut w, ch) = common::bag_writer(path);
    for (k, m) in msgs.iter().enumerate() {
        let t = log_ns(k);
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: k as u32,
            log_time: t,
            publish_time: t,
        };
        w.write_to_known_channel(&header, &m.to_cdr()).unwrap();
    }
    w.finish().unwrap();
}

/// `n` messages at 1 kHz of log time, header stamps `stamp(k)`.
fn bag_with_stamps(path: &Path, n: usize, stamp: impl Fn(usize) -> Time) {
    let msgs: Vec<JointState> = (0..n).map(|k| message(k, stamp(k))).collect();
    write_bag(path, &msgs, |k| EPOCH + k as u64 * 1_000_000);
}

fn options(time: TimeSource) -> JointLogOptions {
    JointLogOptions {
        topic: None,
        time,
        joints: vec!["j1".into(), "j2".into()],
    }
}

/// The `Stamps` error's text, checked to name the file and the topic.
fn stamps_error(path: &Path, time: TimeSource) -> String {
    let e = JointLog::read(path, &options(time)).unwrap_err();
    let text = e.to_string();
    assert!(matches!(e, RosError::Stamps { .. }), "{e:?}");
    assert!(
        text.contains(&format!("recording {}, topic {TOPIC}", path.display())),
        "{text}"
    );
    text
}

#[test]
fn stamps_in_another_unit_are_refused_with_the_option_that_fixes_them() {
    let dir = scratch("units");
    let bag = dir.join("b.mcap");
    // Microseconds read as ns: the old reader ran the estimator at 1 MHz.
    bag_with_stamps(&bag, 200, |k| Time::from_ns(EPOCH + k as u64 * 1_000));
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(
        text.contains("sampling rate of 1000000.000000 Hz") && text.contains("--time log"),
        "{text}"
    );
    // The option it names works: the log time is 1 kHz.
    let log = JointLog::read(&bag, &options(TimeSource::Log)).unwrap();
    assert!((log.checked_rate_hz().unwrap() - 1000.0).abs() < 1e-6);
    // Milliseconds written as seconds: 1 Hz.
    bag_with_stamps(&bag, 200, |k| Time {
        sec: k as i32 + 1,
        nanosec: 0,
    });
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(text.contains("sampling rate of 1.000000 Hz"), "{text}");
    // A plausible rate in the stamps that the log time contradicts by 1000: a 5 kHz header
    // over a log logged at 5 Hz.
    let msgs: Vec<JointState> = (0..50)
        .map(|k| message(k, Time::from_ns(EPOCH + k as u64 * 200_000)))
        .collect();
    write_bag(&bag, &msgs, |k| EPOCH + k as u64 * 200_000_000);
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(
        text.contains("1000 times too short") && text.contains("messages 0..49"),
        "{text}"
    );
    // A nanosec past 1e9: a time in another unit written into it.
    bag_with_stamps(&bag, 20, |k| Time {
        sec: 5,
        nanosec: 999_000_000 + k as u32 * 1_000_000,
    });
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(
        text.contains("message 1 has header.stamp.nanosec = 1000000000"),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn stamps_out_of_order_repeated_partly_zero_or_negative_are_refused() {
    let dir = scratch("order");
    let bag = dir.join("b.mcap");
    let ms = |k: usize| Time::from_ns(EPOCH + k as u64 * 1_000_000);
    // Two messages swapped.
    bag_with_stamps(&bag, 100, |k| match k {
        40 => ms(41),
        41 => ms(40),
        _ => ms(k),
    });
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(
        text.contains("not strictly increasing: message 41")
            && text.contains("message 40 before it")
            && text.contains("1 of the 99 intervals"),
        "{text}"
    );
    // Every stamp repeated: half the intervals are zero.
    bag_with_stamps(&bag, 100, |k| ms(k / 2));
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(text.contains("50 of the 99 intervals"), "{text}");
    // Partly zero (the old reader ran at 0.0 Hz).
    bag_with_stamps(&bag, 100, |k| if k >= 30 { Time::default() } else { ms(k) });
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(
        text.contains("70 of its 100 header stamps are zero, the first in message 30"),
        "{text}"
    );
    // Negative: called negative, not zero (the old reader said "every header.stamp is zero").
    bag_with_stamps(&bag, 10, |k| Time {
        sec: k as i32 - 3,
        nanosec: 0,
    });
    let text = stamps_error(&bag, TimeSource::Header);
    assert!(
        text.contains("message 0 has a negative header.stamp (sec = -3") && !text.contains("zero"),
        "{text}"
    );
    // Every stamp zero: the log time, said.
    bag_with_stamps(&bag, 10, |_| Time::default());
    let log = JointLog::read(&bag, &options(TimeSource::Header)).unwrap();
    assert_eq!(log.time_used, TimeSource::Log);
    assert!(log.time_note.unwrap().contains("every header.stamp"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_joint_named_twice_is_refused_naming_the_message() {
    let dir = scratch("duplicate");
    let bag = dir.join("b.mcap");
    let msgs: Vec<JointState> = (0..10)
        .map(|k| {
            let mut m = message(k, Time::from_ns(EPOCH + k as u64 * 1_000_000));
            if k == 4 {
                m.name[2] = "j1".into(); // the finger's slot says j1 again
            }
            m
        })
        .collect();
    write_bag(&bag, &msgs, |k| EPOCH + k as u64 * 1_000_000);
    let e = JointLog::read(&bag, &options(TimeSource::Header)).unwrap_err();
    let text = e.to_string();
    assert!(
        matches!(e, RosError::DuplicateJoint { index: 4, ref joint, .. } if joint == "j1"),
        "{e:?}"
    );
    assert!(
        text.contains(&format!("topic {TOPIC}: message 4"))
            && text.contains("names joint j1 twice"),
        "{text}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A rosbag2 `metadata.yaml` listing `files`.
fn metadata(files: &[&str]) -> String {
    let mut s = String::from(
        "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n  \
         relative_file_paths:\n",
    );
    for f in files {
        s.push_str(&format!("    - {f}\n"));
    }
    s
}

/// Messages `ks` of a 1 kHz log into `path`.
fn split(path: &Path, ks: std::ops::Range<usize>) {
    let msgs: Vec<JointState> = ks
        .clone()
        .map(|k| message(k, Time::from_ns(EPOCH + k as u64 * 1_000_000)))
        .collect();
    write_bag(path, &msgs, |i| EPOCH + (ks.start + i) as u64 * 1_000_000);
}

#[test]
fn a_rosbag2_directory_is_read_as_its_metadata_lists_it() {
    let dir = scratch("metadata").join("run");
    std::fs::create_dir_all(&dir).unwrap();
    // Name order (a, b, c) is not the split order the metadata gives (c, a).
    split(&dir.join("c.mcap"), 0..5);
    split(&dir.join("a.mcap"), 5..10);
    split(&dir.join("b.mcap"), 100..120); // not listed: a leftover of another run
    std::fs::write(dir.join("metadata.yaml"), metadata(&["c.mcap", "a.mcap"])).unwrap();
    let log = JointLog::read(&dir, &options(TimeSource::Header)).unwrap();
    assert_eq!(log.samples.len(), 10);
    assert!(log.samples.t.windows(2).all(|w| w[1] > w[0]));
    assert_eq!(log.warnings.len(), 1, "{:?}", log.warnings);
    let w = log.warnings[0].to_string();
    assert!(
        matches!(&log.warnings[0], LogWarning::Unlisted { files, .. } if files == &[dir.join("b.mcap")]),
        "{w}"
    );
    assert!(w.contains("b.mcap") && w.contains("not listed"), "{w}");

    // Foxy's form `run/c.mcap` is the same file.
    std::fs::write(
        dir.join("metadata.yaml"),
        metadata(&["run/c.mcap", "run/a.mcap", "b.mcap"]),
    )
    .unwrap();
    let (rec, warnings) =
        tg_ros::read_log_with_warnings(&dir, &ReadOptions::default(), &|| false).unwrap();
    assert_eq!(rec.topics[TOPIC].info.count, 30);
    assert!(warnings.is_empty(), "{warnings:?}");

    // A listed file missing is an error naming it.
    std::fs::write(
        dir.join("metadata.yaml"),
        metadata(&["c.mcap", "gone.mcap"]),
    )
    .unwrap();
    let e = tg_ros::read_log(&dir, &ReadOptions::default()).unwrap_err();
    assert!(
        matches!(e, RosError::MissingSplit { ref file, .. } if file == "gone.mcap"),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("lists gone.mcap, which does not exist"),
        "{e}"
    );
    // A path out of the directory, an empty list, a file that is not rosbag2 metadata.
    for (text, says) in [
        (
            metadata(&["../c.mcap"]),
            "not a path inside the bag directory",
        ),
        (metadata(&[]), "lists no files"),
        ("storage_identifier: mcap\n".to_string(), "no top-level"),
    ] {
        std::fs::write(dir.join("metadata.yaml"), &text).unwrap();
        let e = tg_ros::read_log(&dir, &ReadOptions::default()).unwrap_err();
        assert!(matches!(e, RosError::Metadata { .. }), "{e:?}");
        assert!(e.to_string().contains(says), "{e}");
        assert!(e.to_string().contains("metadata.yaml"), "{e}");
    }
    // sqlite3 storage by its identifier.
    std::fs::write(
        dir.join("metadata.yaml"),
        metadata(&["c.mcap"]).replace("mcap\n  relative", "sqlite3\n  relative"),
    )
    .unwrap();
    let e = tg_ros::read_log(&dir, &ReadOptions::default()).unwrap_err();
    assert!(matches!(e, RosError::Sqlite3Bag { .. }), "{e:?}");
    std::fs::remove_dir_all(dir.parent().unwrap()).ok();
}

#[cfg(unix)]
#[test]
fn a_fifo_named_mcap_is_called_a_fifo() {
    let dir = scratch("fifo");
    let fifo = dir.join("x.mcap");
    let made = std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap();
    assert!(made.success());
    // Listed or not, the message says what it is (the old one: "metadata.yaml lists neither
    // .mcap nor .db3").
    for listed in [true, false] {
        let files = if listed { vec!["x.mcap"] } else { vec![] };
        std::fs::write(dir.join("metadata.yaml"), metadata(&files)).unwrap();
        let text = tg_ros::read_log(&dir, &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(!text.contains("neither"), "{text}");
        if listed {
            assert!(text.contains("x.mcap") && text.contains("a FIFO"), "{text}");
        } else {
            assert!(text.contains("lists no files"), "{text}");
        }
    }
    let text = tg_ros::read_log(&fifo, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(text.contains("a FIFO"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_truncated_file_or_split_is_said_with_how_much_was_read() {
    let dir = scratch("truncated").join("run");
    std::fs::create_dir_all(&dir).unwrap();
    let (first, second) = (dir.join("run_0.mcap"), dir.join("run_1.mcap"));
    // Several chunks (zstd, the mcap crate's default chunk size), so a cut keeps the first.
    split(&first, 0..30_000);
    split(&second, 30_000..30_100);
    let len = std::fs::metadata(&first).unwrap().len();
    let cut = len * 2 / 3;
    std::fs::OpenOptions::new()
        .write(true)
        .open(&first)
        .unwrap()
        .set_len(cut)
        .unwrap();
    // One file.
    let log = JointLog::read(&first, &options(TimeSource::Header)).unwrap();
    assert!(!log.samples.is_empty() && log.samples.len() < 30_000);
    let [LogWarning::Truncated {
        file,
        bytes_read,
        file_bytes,
        unread,
        ..
    }] = &log.warnings[..]
    else {
        panic!("{:?}", log.warnings);
    };
    assert_eq!((file, *file_bytes), (&first, cut));
    assert!(*bytes_read > 0 && *bytes_read <= cut && unread.is_empty());
    let text = log.warnings[0].to_string();
    assert!(
        text.contains(&format!("{} is truncated: read ", first.display()))
            && text.contains(&format!("of its {cut} bytes")),
        "{text}"
    );
    // A split: the later one is not read, and said.
    std::fs::write(
        dir.join("metadata.yaml"),
        metadata(&["run_0.mcap", "run_1.mcap"]),
    )
    .unwrap();
    let log = JointLog::read(&dir, &options(TimeSource::Header)).unwrap();
    assert!(
        matches!(&log.warnings[..], [LogWarning::Truncated { unread, .. }] if unread == std::slice::from_ref(&second))
    );
    assert!(log.warnings[0]
        .to_string()
        .contains("1 later split file(s) are not read"));
    // Cut right after the header: nothing to read is an error where a result is wanted.
    let head = dir.join("head.mcap");
    split(&head, 0..10);
    std::fs::OpenOptions::new()
        .write(true)
        .open(&head)
        .unwrap()
        .set_len(60) // the header record ends at byte 45
        .unwrap();
    let (rec, warnings) =
        tg_ros::read_log_with_warnings(&head, &ReadOptions::default(), &|| false).unwrap();
    assert!(warnings.iter().any(LogWarning::is_truncation));
    let e = tg_ros::bag::require_messages(&rec).unwrap_err();
    assert!(matches!(e, RosError::NothingReadable { .. }), "{e:?}");
    assert!(e.to_string().contains("holds no complete message"), "{e}");
    std::fs::remove_dir_all(dir.parent().unwrap()).ok();
}

/// How a generated log's header stamps are ordered.
#[derive(Debug, Clone, Copy)]
enum Order {
    Sorted,
    Shuffled,
    Duplicated,
    PartlyZero,
    Negative,
}

/// A generated log: `n` messages, intervals of `dt` in `unit` ns per header tick, ordered.
#[derive(Debug, Clone)]
struct Stamps {
    n: usize,
    /// ns per unit the stamps claim: 1 (ns), 1e3 (us), 1e6 (ms), 1e9 (s).
    unit: u64,
    /// The sample interval in that unit.
    dt: u64,
    order: Order,
    seed: u64,
    time: TimeSource,
}

fn stamps() -> impl Strategy<Value = Stamps> {
    (
        2usize..120,
        prop_oneof![
            Just(1u64),
            Just(1_000),
            Just(1_000_000),
            Just(1_000_000_000)
        ],
        1u64..2_000,
        prop_oneof![
            Just(Order::Sorted),
            Just(Order::Shuffled),
            Just(Order::Duplicated),
            Just(Order::PartlyZero),
            Just(Order::Negative)
        ],
        any::<u64>(),
        prop_oneof![Just(TimeSource::Header), Just(TimeSource::Log)],
    )
        .prop_map(|(n, unit, dt, order, seed, time)| Stamps {
            n,
            unit,
            dt,
            order,
            seed,
            time,
        })
}

impl Stamps {
    /// The stamps as written, ns since the epoch (signed: `Negative` goes before it).
    fn values(&self) -> Vec<i64> {
        let base = 1_700_000_000i64 * 1_000_000_000;
        let mut v: Vec<i64> = (0..self.n as i64)
            .map(|k| base + k * (self.dt * self.unit) as i64)
            .collect();
        let mut r = self.seed | 1;
        let mut next = move || {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            r
        };
        match self.order {
            Order::Sorted => {}
            Order::Shuffled => {
                for i in (1..v.len()).rev() {
                    v.swap(i, (next() % (i as u64 + 1)) as usize);
                }
            }
            Order::Duplicated => {
                let k = (next() % (v.len() as u64 - 1)) as usize;
                v[k + 1] = v[k];
            }
            Order::PartlyZero => {
                for x in v.iter_mut().skip(1) {
                    if next() % 3 == 0 {
                        *x = 0;
                    }
                }
            }
            Order::Negative => {
                let k = (next() % v.len() as u64) as usize;
                v[k] = -v[k].min(5_000_000_000);
            }
        }
        v
    }
}

/// A stamp in ns (signed) as ROS 2's `Time`.
fn time_of(ns: i64) -> Time {
    Time {
        sec: ns
            .div_euclid(1_000_000_000)
            .clamp(i32::MIN as i64, i32::MAX as i64) as i32,
        nanosec: ns.rem_euclid(1_000_000_000) as u32,
    }
}

/// The property: a typed error naming the topic, or samples whose times strictly increase at
/// a plausible rate.
fn assert_plausible_or_refused(result: Result<JointLog, RosError>) -> Result<(), TestCaseError> {
    match result {
        Ok(log) => {
            prop_assert!(
                log.samples.t.windows(2).all(|w| w[1] > w[0]),
                "{:?}",
                log.samples.t
            );
            if log.samples.len() >= 2 {
                let rate = log.checked_rate_hz().unwrap();
                prop_assert!(PLAUSIBLE_RATE_HZ.contains(&rate), "{rate}");
            }
        }
        Err(e) => {
            let text = e.to_string();
            prop_assert!(text.contains(TOPIC), "{text}");
            prop_assert!(
                matches!(
                    e,
                    RosError::Stamps { .. }
                        | RosError::Recorder(RecorderError::LimitExceeded { .. })
                ),
                "{e:?}"
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, max_shrink_iters: 64, ..ProptestConfig::default() })]

    /// Stamp units (ns, us, ms, s per tick) and orders (sorted, shuffled, one duplicated,
    /// partly zero, one negative), read with either clock; the log time is the header's true
    /// time in ns (so `--time log` of a unit error still gives the written rate).
    #[test]
    fn every_stamp_unit_and_order_is_plausible_or_refused(s in stamps()) {
        let dir = scratch("prop-stamps");
        let bag = dir.join("b.mcap");
        let values = s.values();
        let msgs: Vec<JointState> = values
            .iter()
            .enumerate()
            .map(|(k, &ns)| message(k, time_of(ns)))
            .collect();
        let log_dt = s.dt * s.unit;
        write_bag(&bag, &msgs, |k| EPOCH + k as u64 * log_dt);
        let result = JointLog::read(&bag, &options(s.time));
        std::fs::remove_dir_all(&dir).ok();
        assert_plausible_or_refused(result)?;
    }

}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, max_shrink_iters: 16, ..ProptestConfig::default() })]

    /// Names and frame ids around the decoder's string bound (64 KiB), and name sequences
    /// around the topic's column bound (10 000 columns: 4 per joint) and past the sequence
    /// bound (100 000 elements): read, or `LimitExceeded` naming the topic; never an abort.
    #[test]
    fn string_and_sequence_lengths_around_the_bounds(
        frame in prop_oneof![Just(0usize), Just((64 << 10) - 1), Just(64 << 10), Just((64 << 10) + 1)],
        name in prop_oneof![Just(1usize), Just(64 << 10), Just((64 << 10) + 1)],
        extra in prop_oneof![Just(0usize), Just(2_496), Just(2_497), Just(99_998)],
    ) {
        let dir = scratch("prop-lengths");
        let bag = dir.join("b.mcap");
        let msgs: Vec<JointState> = (0..3)
            .map(|k| {
                let mut m = message(k, Time::from_ns(EPOCH + k as u64 * 1_000_000));
                m.header.frame_id = "f".repeat(frame);
                m.name[2] = "n".repeat(name);
                for i in 0..extra {
                    m.name.push(format!("x{i}"));
                }
                let len = m.name.len();
                m.position.resize(len, 0.0);
                m.velocity.resize(len, 0.0);
                m.effort.resize(len, 0.0);
                m
            })
            .collect();
        write_bag(&bag, &msgs, |k| EPOCH + k as u64 * 1_000_000);
        let result = JointLog::read(&bag, &options(TimeSource::Header));
        std::fs::remove_dir_all(&dir).ok();
        if frame > 64 << 10 || name > 64 << 10 || extra > 2_496 {
            prop_assert!(result.is_err(), "{frame} {name} {extra}");
        } else {
            prop_assert!(result.is_ok(), "{:?}", result.as_ref().err());
        }
        assert_plausible_or_refused(result)?;
    }
}
