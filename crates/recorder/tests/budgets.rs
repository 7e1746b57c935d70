//! Decoding budgets and reading that is fast on garbage and stoppable (issue 34, items 1-2):
//! compression bombs of long strings, sequences and decoded bytes end in a `LimitExceeded`
//! naming the topic, the message index and the bound; a file of zeros after its header is
//! recognised at once; a stop predicate ends a read inside it; the size limit holds for the
//! files of one log together.
//!
//! The hostile files are written into cargo's `CARGO_TARGET_TMPDIR`; the large ones are sparse.

mod common;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use tg_recorder::read::Reader;
use tg_recorder::*;

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("tg-recorder-budgets");
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(format!("{}-{name}", std::process::id()))
}

/// A complete zstd-compressed file whose JSON channel `/x` carries these messages.
fn json_file(path: &Path, messages: &[Vec<u8>]) {
    let file = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    common::write_json_mcap(file, messages);
}

fn read_with(path: &Path, limits: &ReadLimits) -> Result<Recording, RecorderError> {
    read_recording_limited(path, &ReadOptions::default(), limits)
}

/// The error is `LimitExceeded` from `setting`, naming the topic, the message and the bound.
fn assert_limit(got: Result<Recording, RecorderError>, setting: &str, message: u64, limit: u64) {
    let e = got.expect_err("the read must be refused");
    let text = e.to_string();
    match e {
        RecorderError::LimitExceeded {
            setting: s,
            limit: l,
            ..
        } => {
            assert_eq!(s, setting, "{text}");
            assert_eq!(l, limit, "{text}");
        }
        other => panic!("expected LimitExceeded({setting}), got {other:?}"),
    }
    assert!(text.contains("topic /x"), "{text}");
    assert!(text.contains(&format!("message {message} ")), "{text}");
    assert!(text.contains(&format!("limit of {limit}")), "{text}");
    assert!(text.contains(setting), "{text}");
}

#[test]
fn a_40_mb_string_is_refused_before_it_is_copied() {
    let path = tmp("string.mcap");
    let long = "a".repeat(40 << 20);
    let fine = b"{\"s\":\"ok\",\"v\":1}".to_vec();
    let bomb = format!("{{\"s\":\"{long}\",\"v\":1}}").into_bytes();
    json_file(&path, &[fine.clone(), fine, bomb.clone(), bomb]);
    let size = std::fs::metadata(&path).unwrap().len();
    assert!(size < 1 << 20, "a compression bomb: {size} bytes on disk");
    assert_limit(
        read_with(&path, &ReadLimits::default()),
        "max_string_bytes",
        2,
        64 << 10,
    );
    std::fs::remove_file(&path).ok();
}

#[test]
fn sequences_and_message_bytes_are_bounded() {
    let path = tmp("seq.mcap");
    let array = |n: usize| format!("{{\"v\":[{}]}}", vec!["1"; n].join(",")).into_bytes();
    json_file(&path, &[array(10), array(11)]);
    let mut limits = ReadLimits::default();
    limits.max_sequence_len = 10;
    assert_limit(read_with(&path, &limits), "max_sequence_len", 1, 10);
    // Ten elements are within a limit of ten.
    json_file(&path, &[array(10)]);
    assert_eq!(
        read_with(&path, &limits).unwrap().topics["/x"].info.count,
        1
    );

    // 20 numbers are 160 decoded bytes.
    json_file(&path, &[array(10), array(20)]);
    let mut limits = ReadLimits::default();
    limits.max_message_decoded_bytes = 100;
    assert_limit(
        read_with(&path, &limits),
        "max_message_decoded_bytes",
        1,
        100,
    );
    std::fs::remove_file(&path).ok();
}

#[test]
fn decoded_bytes_of_a_whole_read_are_bounded() {
    let path = tmp("total.mcap");
    // 60 KB strings, under the string limit: 100 of them decode into 6 MB from a tiny file.
    let s = format!("{{\"s\":\"{}\"}}", "b".repeat(60_000)).into_bytes();
    json_file(&path, &vec![s; 100]);
    let mut limits = ReadLimits::default();
    limits.max_decoded_bytes = 1_000_000;
    // 16 messages fit in 1 MB, the 17th does not.
    assert_limit(
        read_with(&path, &limits),
        "max_decoded_bytes",
        16,
        1_000_000,
    );
    assert_eq!(
        read_with(&path, &ReadLimits::default()).unwrap().topics["/x"]
            .columns
            .len(),
        100
    );
    std::fs::remove_file(&path).ok();
}

/// The MCAP magic and a header record, then `len` bytes in all (zeros: a sparse file).
fn zeros_file(path: &Path, len: u64) {
    std::fs::write(path, magic_and_header()).unwrap();
    std::fs::OpenOptions::new()
        .write(true)
        .open(path)
        .unwrap()
        .set_len(len)
        .unwrap();
}

/// The MCAP magic and a header record of library "test".
fn magic_and_header() -> Vec<u8> {
    let mut v = b"\x89MCAP0\r\n".to_vec();
    // Profile "" and library "test", each a u32 length and its bytes.
    let mut body = 0u32.to_le_bytes().to_vec();
    body.extend(4u32.to_le_bytes());
    body.extend_from_slice(b"test");
    v.push(0x01);
    v.extend((body.len() as u64).to_le_bytes());
    v.extend(body);
    v
}

#[test]
fn zeros_after_the_header_are_recognised_at_once() {
    let path = tmp("zeros.mcap");
    zeros_file(&path, 64 << 20);
    let start = Instant::now();
    let rec = read_recording(&path).unwrap();
    let took = start.elapsed();
    // Was 8.4 s (7.5 MB/s, one system call per 9-byte record of opcode 0).
    assert!(
        took < Duration::from_secs(2),
        "64 MB of zeros took {took:?}"
    );
    let t = rec.truncated.expect("zeros are not a complete file");
    assert!(t.reason.contains("opcode 0x00"), "{}", t.reason);
    assert!(t.bytes_read < 1 << 20, "stopped at byte {}", t.bytes_read);
    assert_eq!(rec.library, "test");
    std::fs::remove_file(&path).ok();
}

/// The header, then `n` empty records of an application opcode (0x80): valid MCAP that a
/// reader must skip one by one.
fn tiny_records_file(path: &Path, n: usize) {
    let mut v = magic_and_header();
    let mut r = vec![0x80u8];
    r.extend(0u64.to_le_bytes());
    v.extend(r.repeat(n));
    std::fs::write(path, &v).unwrap();
}

#[test]
fn runs_of_tiny_records_are_read_without_a_system_call_each() {
    let path = tmp("tiny.mcap");
    tiny_records_file(&path, 2_000_000); // 18 MB
    let start = Instant::now();
    let rec = read_recording(&path).unwrap();
    let took = start.elapsed();
    assert!(
        took < Duration::from_secs(4),
        "18 MB of 9-byte records took {took:?}"
    );
    assert!(rec.truncated.is_some(), "no footer");
    std::fs::remove_file(&path).ok();
}

#[test]
fn a_stop_predicate_ends_a_read_inside_the_file() {
    let path = tmp("stop.mcap");
    tiny_records_file(&path, 2_000_000);
    let len = std::fs::metadata(&path).unwrap().len();
    let (options, limits) = (ReadOptions::default(), ReadLimits::default());
    let asked = std::cell::Cell::new(0u32);
    let stop = || {
        asked.set(asked.get() + 1);
        asked.get() > 3
    };
    let e = Reader::new(&options, &limits)
        .stop(&stop)
        .read(&path)
        .unwrap_err();
    match &e {
        RecorderError::Cancelled {
            path: p,
            bytes_read,
        } => {
            assert_eq!(p, &path);
            assert!(*bytes_read < len / 2, "stopped at {bytes_read} of {len}");
        }
        other => panic!("expected Cancelled, got {other:?}"),
    }
    assert!(e.to_string().contains("cancelled"), "{e}");
    // Never asked: the read completes.
    let never = || false;
    assert!(Reader::new(&options, &limits)
        .stop(&never)
        .read(&path)
        .is_ok());
    std::fs::remove_file(&path).ok();
}

#[test]
fn the_size_limit_holds_for_the_files_of_one_log_together() {
    let (a, b) = (tmp("split_0.mcap"), tmp("split_1.mcap"));
    for p in [&a, &b] {
        zeros_file(p, 9 << 30); // sparse: 9 GiB each, under the 16 GiB limit alone
    }
    let (options, limits) = (ReadOptions::default(), ReadLimits::default());
    let log = tmp("split");
    let e = Reader::new(&options, &limits)
        .read_parts(&log, &[a.clone(), b.clone()], |_, _| {
            Ok::<(), RecorderError>(())
        })
        .unwrap_err();
    let text = e.to_string();
    match e {
        RecorderError::LimitExceeded {
            setting,
            actual,
            limit,
            ..
        } => {
            assert_eq!(setting, "max_file_bytes");
            assert_eq!(actual, 18 << 30);
            assert_eq!(limit, 16 << 30);
        }
        other => panic!("expected LimitExceeded, got {other:?}"),
    }
    assert!(text.contains(&*log.to_string_lossy()), "{text}");
    assert!(text.contains("total size of its 2 files"), "{text}");
    for p in [a, b] {
        std::fs::remove_file(p).ok();
    }
}
