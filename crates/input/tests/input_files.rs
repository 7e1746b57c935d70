//! Every kind of path a user can hand a loader: the rule of `tg_input` on each.

use std::io::Write;
use std::path::{Path, PathBuf};

use tg_input::{open_bounded, read_bytes, read_text, BoundedLines, InputFileError};

fn scratch(name: &str) -> PathBuf {
    // Cargo's scratch directory for tests (under target/), emptied per case on the next run.
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("tg-input-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn a_regular_file_within_its_bound_is_read_whole() {
    let dir = scratch("regular");
    let file = dir.join("object.toml");
    std::fs::write(&file, "radius = 0.033\n").unwrap();
    assert_eq!(
        read_text(&file, 15, "object file").unwrap(),
        "radius = 0.033\n"
    );
    assert_eq!(read_bytes(&file, 1 << 20, "object file").unwrap().len(), 15);
}

#[test]
fn a_file_over_its_bound_is_refused_before_reading_naming_file_and_bound() {
    let dir = scratch("large");
    let file = dir.join("params.toml");
    std::fs::write(&file, vec![b'#'; 1001]).unwrap();
    let err = read_text(&file, 1000, "parameter file").unwrap_err();
    match &err {
        InputFileError::TooLarge { size, max, .. } => assert_eq!((*size, *max), (1001, 1000)),
        other => panic!("expected TooLarge, got {other:?}"),
    }
    let text = err.to_string();
    assert!(
        text.contains("params.toml")
            && text.contains("1000 bytes")
            && text.contains("parameter file"),
        "{text}"
    );
    assert!(matches!(
        open_bounded(&file, 1000, "parameter file"),
        Err(InputFileError::TooLarge { .. })
    ));
}

#[test]
fn a_directory_is_not_a_file() {
    let dir = scratch("dir");
    let err = read_text(&dir, 1000, "object file").unwrap_err();
    assert!(
        matches!(
            err,
            InputFileError::NotARegularFile {
                kind: "a directory",
                ..
            }
        ),
        "{err:?}"
    );
    assert_eq!(err.path(), dir.as_path());
}

#[cfg(unix)]
#[test]
fn an_endless_device_is_refused_without_reading_it() {
    // /dev/zero would fill memory if read to the end.
    let err = read_bytes(Path::new("/dev/zero"), u64::MAX, "bias-model file").unwrap_err();
    assert!(
        matches!(
            err,
            InputFileError::NotARegularFile {
                kind: "a character device",
                ..
            }
        ),
        "{err:?}"
    );
    assert!(err.to_string().contains("/dev/zero"));
}

#[cfg(unix)]
#[test]
fn a_fifo_is_refused_without_blocking() {
    // Opening a FIFO for reading blocks until a writer comes: this test would hang.
    let dir = scratch("fifo");
    let fifo = dir.join("data.csv");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let err = tg_input::open_regular(&fifo, "CSV dataset").unwrap_err();
    assert!(
        matches!(err, InputFileError::NotARegularFile { kind: "a FIFO", .. }),
        "{err:?}"
    );
}

#[test]
fn a_missing_file_is_an_os_error_naming_it() {
    let dir = scratch("missing");
    let err = read_text(&dir.join("nope.toml"), 1000, "object file").unwrap_err();
    assert_eq!(
        err.io_error().map(std::io::Error::kind),
        Some(std::io::ErrorKind::NotFound)
    );
    assert!(err.to_string().contains("nope.toml"));
}

#[test]
fn text_that_is_not_utf8_is_refused() {
    let dir = scratch("utf8");
    let file = dir.join("config.toml");
    std::fs::File::create(&file)
        .unwrap()
        .write_all(b"epochs = 5\n\xff\n")
        .unwrap();
    assert!(matches!(
        read_text(&file, 1000, "training configuration"),
        Err(InputFileError::NotUtf8 { .. })
    ));
    // The same bytes are a valid binary file.
    assert_eq!(
        read_bytes(&file, 1000, "bias-model file").unwrap().len(),
        13
    );
}

#[test]
fn bounded_lines_split_like_lines_and_stop_at_an_overlong_line() {
    let text = "a,b\r\n\n1,2\nlast";
    let lines: Vec<String> = BoundedLines::new(text.as_bytes(), 4)
        .collect::<Result<_, _>>()
        .unwrap();
    let std_lines: Vec<String> = std::io::BufRead::lines(text.as_bytes())
        .collect::<Result<_, _>>()
        .unwrap();
    assert_eq!(lines, std_lines);
    // A line of exactly the bound passes, one byte more does not, and nothing follows it.
    let mut it = BoundedLines::new("abcd\r\nabcde\nok\n".as_bytes(), 4);
    assert_eq!(it.next().unwrap().unwrap(), "abcd");
    let err = it.next().unwrap().unwrap_err();
    assert_eq!(err.kind(), std::io::ErrorKind::InvalidData);
    assert!(err.to_string().contains("longer than 4 bytes"));
    assert!(it.next().is_none());
}

#[test]
fn bounded_lines_never_hold_more_than_the_bound_of_an_endless_line() {
    // An endless stream without a line break: the reader stops after the bound.
    let endless = std::io::repeat(b'0');
    let mut it = BoundedLines::new(std::io::BufReader::new(endless), 1 << 16);
    assert_eq!(
        it.next().unwrap().unwrap_err().kind(),
        std::io::ErrorKind::InvalidData
    );
}
