//! Hostile and damaged MCAP files, built here byte by byte, must each end in a typed error or a
//! correct result, without allocating for the sizes they claim.
//!
//! Two guards, so that a regression fails loudly rather than taking the machine down:
//! - the shared counting allocator records the largest single allocation and the peak of live
//!   heap bytes while each case is read (process-wide figures: this binary's tests run one at a
//!   time, under `SERIAL`);
//! - on Linux the whole corpus is read once more in a child process (this binary re-executed)
//!   under `setrlimit(RLIMIT_AS)` of 1 GiB, where an attempt to allocate a claimed terabyte
//!   aborts the child instead of swapping.

mod common;

use std::path::Path;
use std::sync::Mutex;

use common::temp_path;
use tg_recorder::*;
use tg_test_support::alloc::{largest_request, peak_bytes, reset_peaks, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// The tests of this binary measure allocations process-wide: one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// No single allocation and no growth of the live heap while reading a hostile case may
/// exceed this; the files are at most a few MB.
const ALLOC_BOUND: usize = 32 << 20;

const MAGIC: &[u8] = b"\x89MCAP0\r\n";
const OP_HEADER: u8 = 0x01;
const OP_FOOTER: u8 = 0x02;
const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;
const OP_METADATA: u8 = 0x0C;
const OP_DATA_END: u8 = 0x0F;

fn string(s: &str) -> Vec<u8> {
    let mut v = (s.len() as u32).to_le_bytes().to_vec();
    v.extend_from_slice(s.as_bytes());
    v
}

/// A record whose length field says `len`, whatever the body's real length.
fn record_claiming(op: u8, len: u64, body: &[u8]) -> Vec<u8> {
    let mut v = vec![op];
    v.extend_from_slice(&len.to_le_bytes());
    v.extend_from_slice(body);
    v
}

fn record(op: u8, body: &[u8]) -> Vec<u8> {
    record_claiming(op, body.len() as u64, body)
}

fn header() -> Vec<u8> {
    record(OP_HEADER, &[string(""), string("hostile")].concat())
}

/// Magic, header, a JSON schema and channel 1 on `/x`.
fn preamble() -> Vec<u8> {
    let mut v = MAGIC.to_vec();
    v.extend(header());
    let mut schema = 1u16.to_le_bytes().to_vec();
    schema.extend(string("x.X"));
    schema.extend(string("jsonschema"));
    schema.extend(string("{}")); // data: u32 length + bytes, like a string
    v.extend(record(OP_SCHEMA, &schema));
    let mut channel = 1u16.to_le_bytes().to_vec();
    channel.extend(1u16.to_le_bytes());
    channel.extend(string("/x"));
    channel.extend(string("json"));
    channel.extend(0u32.to_le_bytes()); // empty metadata map
    v.extend(record(OP_CHANNEL, &channel));
    v
}

fn message_body(data: &[u8]) -> Vec<u8> {
    let mut m = 1u16.to_le_bytes().to_vec();
    m.extend(1u32.to_le_bytes());
    m.extend(5u64.to_le_bytes());
    m.extend(5u64.to_le_bytes());
    m.extend_from_slice(data);
    m
}

/// An uncompressed chunk holding `records` (CRC 0: unchecked), with the sizes it claims.
fn chunk(records: &[u8], uncompressed_size: u64, compressed_size: u64) -> Vec<u8> {
    let mut c = 0u64.to_le_bytes().to_vec();
    c.extend(10u64.to_le_bytes());
    c.extend(uncompressed_size.to_le_bytes());
    c.extend(0u32.to_le_bytes());
    c.extend(string(""));
    c.extend(compressed_size.to_le_bytes());
    c.extend_from_slice(records);
    record(OP_CHUNK, &c)
}

/// Data end and a footer without summary, then the end magic.
fn ending() -> Vec<u8> {
    let mut v = record(OP_DATA_END, &0u32.to_le_bytes());
    v.extend(record(OP_FOOTER, &[0u8; 20]));
    v.extend_from_slice(MAGIC);
    v
}

/// A complete file whose JSON channel `/x` carries these messages (written by the mcap crate).
fn json_file(messages: &[Vec<u8>]) -> Vec<u8> {
    let mut buf = std::io::Cursor::new(Vec::new());
    common::write_json_mcap(&mut buf, messages);
    buf.into_inner()
}

/// What a case must end in.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// `NotMcap`.
    NotMcap,
    /// Read, reported as truncated, with this many messages on `/x`.
    Truncated(u64),
    /// Read completely, with this many messages on `/x`.
    Complete(u64),
    /// `LimitExceeded` from this `ReadLimits` field.
    Limit(&'static str),
    /// `Decode` (not JSON).
    Decode,
}

struct Case {
    name: String,
    bytes: Vec<u8>,
    limits: ReadLimits,
    expect: Expect,
}

fn case(name: impl Into<String>, bytes: Vec<u8>, expect: Expect) -> Case {
    Case {
        name: name.into(),
        bytes,
        limits: ReadLimits::default(),
        expect,
    }
}

/// Every hostile case, with what it must end in.
fn corpus() -> Vec<Case> {
    let mut cases = Vec::new();
    let huge = [
        1u64 << 40,
        (1 << 40) + 1,
        1 << 62,
        1 << 63,
        (1 << 63) + 1,
        u64::MAX - 9,
        u64::MAX - 8,
        u64::MAX - 1,
        u64::MAX,
    ];
    // The 38-byte file of the issue and its neighbours: the very first record claims a length
    // that the file cannot hold. Nothing was read, so not an MCAP recording.
    for len in huge {
        let mut f = MAGIC.to_vec();
        f.extend(record_claiming(OP_HEADER, len, &[0u8; 21]));
        assert_eq!(f.len(), 38);
        cases.push(case(format!("header claims {len}"), f, Expect::NotMcap));
    }
    // The same after a valid preamble and one message: a prefix reads, then a truncation.
    let ok_msg = record(OP_MESSAGE, &message_body(b"{\"a\":1}"));
    for op in [
        OP_MESSAGE,
        OP_CHUNK,
        OP_METADATA,
        OP_DATA_END,
        OP_FOOTER,
        0x7f,
    ] {
        for len in huge {
            let mut f = preamble();
            f.extend(&ok_msg);
            f.extend(record_claiming(op, len, &[0u8; 40]));
            // A claimed footer stops the header walk; the mcap reader must still refuse it.
            let expect = Expect::Truncated(1);
            cases.push(case(format!("op {op:#04x} claims {len}"), f, expect));
        }
    }
    // Lengths one past what is left, exactly what is left (garbage body), and zero.
    {
        let mut f = preamble();
        f.extend(record_claiming(OP_MESSAGE, 41, &[0u8; 40]));
        cases.push(case(
            "message one byte past the end",
            f,
            Expect::Truncated(0),
        ));
        let mut f = preamble();
        f.extend(record_claiming(OP_MESSAGE, 3, &[0u8; 3]));
        cases.push(case("message too short to parse", f, Expect::Truncated(0)));
        let mut f = preamble();
        f.extend(record(OP_MESSAGE, &[]));
        cases.push(case("zero-length message", f, Expect::Truncated(0)));
        let mut f = MAGIC.to_vec();
        f.extend(record(OP_HEADER, &[]));
        cases.push(case("zero-length header", f, Expect::NotMcap));
    }
    // Truncated and empty files.
    cases.push(case("empty file", Vec::new(), Expect::NotMcap));
    cases.push(case("magic only", MAGIC.to_vec(), Expect::NotMcap));
    cases.push(case("half a magic", MAGIC[..4].to_vec(), Expect::NotMcap));
    {
        let mut full = preamble();
        full.extend(&ok_msg);
        full.extend(ending());
        cases.push(case(
            "complete hand-built file",
            full.clone(),
            Expect::Complete(1),
        ));
        let n = full.len();
        for cut in [n - 1, n - 8, n - 20, n - 30, n - ok_msg.len() - 30 + 4] {
            let expect = if cut >= n - 30 {
                Expect::Truncated(1)
            } else {
                Expect::Truncated(0)
            };
            cases.push(case(
                format!("cut at {cut} of {n}"),
                full[..cut].to_vec(),
                expect,
            ));
        }
    }
    // Records inside a chunk claiming huge lengths: the chunk fits the file, its records do
    // not fit anything. The reader's record limit refuses them before allocating.
    for len in huge {
        let inner = record_claiming(OP_MESSAGE, len, &message_body(b"{}"));
        let mut f = preamble();
        f.extend(chunk(&inner, inner.len() as u64, inner.len() as u64));
        f.extend(ending());
        cases.push(case(
            format!("record in a chunk claims {len}"),
            f,
            Expect::Limit("max_record_bytes"),
        ));
    }
    // Chunk headers with lying sizes.
    for (uncompressed, compressed, expect) in [
        // The uncompressed size is not trusted for an allocation.
        (1u64 << 40, 38, Expect::Complete(1)),
        (u64::MAX, 38, Expect::Complete(1)),
        (38, 39, Expect::Truncated(0)),
        (38, 1 << 40, Expect::Truncated(0)),
        (38, u64::MAX, Expect::Truncated(0)),
        // Records end inside the chunk: a record cut by the chunk's end, stray bytes.
        (38, 37, Expect::Truncated(0)),
        (38, 30, Expect::Truncated(0)),
        (38, 5, Expect::Truncated(0)),
        // No records, the rest is padding, which the format allows.
        (0, 0, Expect::Complete(0)),
    ] {
        let inner = record(OP_MESSAGE, &message_body(b"{\"a\":1}"));
        assert_eq!(inner.len(), 38);
        let mut f = preamble();
        f.extend(chunk(&inner, uncompressed, compressed));
        f.extend(ending());
        cases.push(case(
            format!("chunk claims {uncompressed} uncompressed, {compressed} compressed"),
            f,
            expect,
        ));
    }
    // A record over a lowered limit that does fit in the file: a limit error, not truncation.
    {
        let big = "v".repeat(100_000);
        let mut md = string("big");
        let mut entries = string("k");
        entries.extend(string(&big));
        md.extend((entries.len() as u32).to_le_bytes());
        md.extend(entries);
        let mut f = preamble();
        f.extend(record(OP_METADATA, &md));
        f.extend(ending());
        let mut c = case(
            "metadata over max_record_bytes",
            f,
            Expect::Limit("max_record_bytes"),
        );
        c.limits.max_record_bytes = 64 * 1024;
        cases.push(c);
        let f = json_file(&[format!("{{\"s\":\"{big}\"}}").into_bytes()]);
        let mut c = case(
            "message over max_record_bytes",
            f,
            Expect::Limit("max_record_bytes"),
        );
        c.limits.max_record_bytes = 64 * 1024;
        cases.push(c);
    }
    // The file size limit.
    {
        let mut c = case(
            "file over max_file_bytes",
            json_file(&[]),
            Expect::Limit("max_file_bytes"),
        );
        c.limits.max_file_bytes = 100;
        cases.push(c);
    }
    // JSON: the 200,000-leaf message of the issue (89 KB compressed) and its neighbours.
    {
        let key = "k".repeat(5000);
        let leaves = vec!["0"; 200_000].join(",");
        cases.push(case(
            "200k leaves under a 5000-byte key",
            json_file(&[format!("{{\"{key}\":[{leaves}]}}").into_bytes()]),
            Expect::Limit("max_column_name_bytes"),
        ));
        cases.push(case(
            "200k leaves in one array",
            json_file(&[format!("[{leaves}]").into_bytes()]),
            Expect::Limit("max_columns"),
        ));
        let same_key = vec!["\"a\":0"; 200_000].join(",");
        cases.push(case(
            "200k leaves on one key",
            json_file(&[format!("{{{same_key}}}").into_bytes()]),
            Expect::Limit("max_json_leaves"),
        ));
        for depth in [65usize, 127, 128, 129, 100_000] {
            let deep = format!("{}0{}", "[".repeat(depth), "]".repeat(depth));
            cases.push(case(
                format!("array nesting {depth}"),
                json_file(&[deep.into_bytes()]),
                Expect::Limit("max_json_depth"),
            ));
            let deep = format!("{}0{}", "{\"a\":".repeat(depth), "}".repeat(depth));
            cases.push(case(
                format!("object nesting {depth}"),
                json_file(&[deep.into_bytes()]),
                Expect::Limit("max_json_depth"),
            ));
        }
        let fine = format!("{}0{}", "[".repeat(64), "]".repeat(64));
        cases.push(case(
            "array nesting 64",
            json_file(&[fine.into_bytes()]),
            Expect::Complete(1),
        ));
        // Every message a new field: columns x rows grows quadratically.
        let msgs: Vec<Vec<u8>> = (0..3000)
            .map(|i| format!("{{\"f{i}\":1}}").into_bytes())
            .collect();
        let mut c = case(
            "a new field per message",
            json_file(&msgs),
            Expect::Limit("max_cells"),
        );
        c.limits.max_cells = 100_000;
        cases.push(c);
        cases.push(case(
            "a new field per message, default limits",
            json_file(&msgs),
            Expect::Limit("max_cells_per_file_byte"),
        ));
        cases.push(case(
            "a new field in each of 300 messages",
            json_file(&msgs[..300]),
            Expect::Complete(300),
        ));
        cases.push(case(
            "not JSON",
            json_file(&[b"{\"a\":".to_vec()]),
            Expect::Decode,
        ));
        cases.push(case(
            "empty message",
            json_file(&[Vec::new()]),
            Expect::Decode,
        ));
    }
    cases
}

/// Reads one case from `path` and checks its outcome.
fn check(c: &Case, path: &Path) -> Result<(), String> {
    let got = read_recording_limited(path, &ReadOptions::default(), &c.limits);
    let x = |r: &Recording| r.topic("/x").map_or(0, |t| t.info.count);
    let ok = match (&got, c.expect) {
        (Err(RecorderError::NotMcap { .. }), Expect::NotMcap) => true,
        (Err(RecorderError::Decode { .. }), Expect::Decode) => true,
        (Err(RecorderError::LimitExceeded { setting, .. }), Expect::Limit(s)) => *setting == s,
        (Ok(r), Expect::Truncated(n)) => r.truncated.is_some() && x(r) == n,
        (Ok(r), Expect::Complete(n)) => r.truncated.is_none() && x(r) == n,
        _ => false,
    };
    if !ok {
        return Err(match &got {
            Ok(r) => format!(
                "{}: expected {:?}, read {} messages on /x, truncated: {:?}",
                c.name,
                c.expect,
                x(r),
                r.truncated
            ),
            Err(e) => format!("{}: expected {:?}, got {e:?}", c.name, c.expect),
        });
    }
    if let Err(e) = &got {
        // Typed errors name the file.
        let text = e.to_string();
        if !text.contains(&*path.to_string_lossy()) {
            return Err(format!("{}: error does not name the file: {text}", c.name));
        }
    }
    Ok(())
}

/// Writes every case to a file and reads it back, measuring allocations per case.
fn run_corpus(measure: bool) -> Vec<String> {
    let path = temp_path(if measure { "hostile" } else { "hostile_child" });
    let mut failures = Vec::new();
    for c in corpus() {
        std::fs::write(&path, &c.bytes).unwrap();
        let base = reset_peaks();
        // A panic (in the mcap crate, say) is a failure of this case, not of the run.
        match std::panic::catch_unwind(|| check(&c, &path)) {
            Ok(Ok(())) => {}
            Ok(Err(e)) => failures.push(e),
            Err(_) => failures.push(format!("{}: panicked", c.name)),
        }
        if measure {
            let (largest, peak) = (largest_request(), peak_bytes().saturating_sub(base));
            if largest > ALLOC_BOUND || peak > ALLOC_BOUND {
                failures.push(format!(
                    "{}: allocated {largest} bytes at once, {peak} bytes live at peak (bound {ALLOC_BOUND})",
                    c.name
                ));
            }
        }
    }
    std::fs::remove_file(&path).ok();
    failures
}

#[test]
fn hostile_files_end_in_typed_errors_without_large_allocations() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let n = corpus().len();
    let failures = run_corpus(true);
    assert!(
        failures.is_empty(),
        "{} of {n} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn the_counting_allocator_sees_large_allocations() {
    // Otherwise the bound above proves nothing.
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    reset_peaks();
    drop(std::hint::black_box(vec![0u8; ALLOC_BOUND + 1]));
    assert!(largest_request() > ALLOC_BOUND);
}

#[test]
fn devices_fifos_and_directories_are_refused() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir();
    let mut paths = vec![dir.clone()];
    if Path::new("/dev/zero").exists() {
        paths.push("/dev/zero".into());
    }
    #[cfg(unix)]
    {
        let fifo = temp_path("fifo");
        std::fs::remove_file(&fifo).ok();
        let c = std::ffi::CString::new(fifo.to_string_lossy().as_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        paths.push(fifo);
    }
    for p in &paths {
        // A FIFO without a writer would block an open(): the check must come first.
        let e = read_recording(p).unwrap_err();
        assert!(
            matches!(e, RecorderError::NotAFile { .. })
                && e.to_string().contains(&*p.to_string_lossy()),
            "{}: {e}",
            p.display()
        );
    }
    #[cfg(unix)]
    std::fs::remove_file(paths.last().unwrap()).ok();
}

#[test]
fn limit_errors_say_how_to_raise_the_limit() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let path = temp_path("limit_message");
    std::fs::write(&path, json_file(&[b"{\"a\":1}".to_vec()])).unwrap();
    let mut limits = ReadLimits::default();
    limits.max_file_bytes = 10;
    let e = read_recording_limited(&path, &ReadOptions::default(), &limits).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("max_file_bytes") && text.contains("limit of 10"),
        "{text}"
    );
    // Raised, the same file reads.
    limits.max_file_bytes = 1 << 20;
    let run = read_recording_limited(&path, &ReadOptions::default(), &limits).unwrap();
    assert_eq!(run.topic("/x").unwrap().columns.get("a"), Some(&[1.0][..]));
    std::fs::remove_file(&path).ok();
}

/// The corpus once more in a child process whose address space is capped at 1 GiB: a
/// claimed-length allocation that slipped past the guards aborts the child.
#[cfg(target_os = "linux")]
#[test]
fn hostile_files_under_an_address_space_limit() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    tg_test_support::in_child_under_address_limit(
        "hostile_files_under_an_address_space_limit",
        tg_test_support::HOSTILE_ADDRESS_SPACE_BYTES,
        || {
            let failures = run_corpus(false);
            assert!(failures.is_empty(), "{}", failures.join("\n"));
        },
    );
}
