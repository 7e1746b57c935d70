//! A CSV cut mid-line by a killed writer: its last, incomplete line is dropped with a warning
//! naming the file and the line, and every complete row before it is used; the same fault
//! anywhere else is still an error naming the line.

use tg_calibration::{CalibrationError, FreeMotionDataset};

/// `rows` samples of a 2-joint data set, as `write_csv` writes them.
fn csv_text(rows: usize) -> String {
    let n = rows;
    let t: Vec<f64> = (0..n).map(|k| 0.001 * (k + 1) as f64).collect();
    let q: Vec<f64> = (0..2 * n).map(|k| 0.1 + 1e-4 * k as f64).collect();
    let qd: Vec<f64> = (0..2 * n).map(|k| -0.0123456789 * (k % 7) as f64).collect();
    let tau: Vec<f64> = (0..2 * n).map(|k| 1.5e-3 * k as f64 - 0.25).collect();
    let data = FreeMotionDataset::from_columns(2, t, q, qd, tau).unwrap();
    let mut buf = Vec::new();
    data.write_csv(&mut buf).unwrap();
    String::from_utf8(buf).unwrap()
}

#[test]
fn every_cut_inside_the_last_line_keeps_the_complete_rows() {
    let text = csv_text(20);
    let last_start = text[..text.len() - 1].rfind('\n').unwrap() + 1;
    let whole = FreeMotionDataset::read_csv(text.as_bytes(), "whole.csv").unwrap();
    assert_eq!(whole.len(), 20);
    // Every cut from the line's first byte to just before its line break (bounded: one line).
    for cut in last_start + 1..text.len() - 1 {
        let cut_text = &text[..cut];
        let (data, warnings) =
            FreeMotionDataset::read_csv_with_warnings(cut_text.as_bytes(), "cut.csv")
                .unwrap_or_else(|e| {
                    panic!("cut at byte {cut} ({:?}): {e}", &text[last_start..cut])
                });
        match data.len() {
            // The cut line was dropped, and said so with the file and the line (header = 1).
            19 => {
                assert_eq!(warnings.len(), 1, "cut at {cut}");
                assert_eq!(warnings[0].line, 21);
                assert!(
                    warnings[0]
                        .to_string()
                        .starts_with("cut.csv:21: the last line is cut short"),
                    "{}",
                    warnings[0]
                );
                assert_eq!(data.t(), &whole.t()[..19]);
            }
            // Cut inside the last number, which still parses: a complete-looking row, kept.
            20 => {
                assert!(warnings.is_empty(), "cut at {cut}");
                assert_eq!(data.t(), whole.t());
                assert_eq!(&data.tau()[..38], &whole.tau()[..38]);
            }
            n => panic!("cut at {cut}: {n} rows"),
        }
    }
}

#[test]
fn a_cut_number_in_the_last_line_is_dropped() {
    // "1.5e" and "-" do not parse; a row of too few fields.
    for tail in [
        "0.021,0.1,0.2,0.0,0.0,1.5e",
        "0.021,-",
        "0.021,0.1,0.2",
        "0.0",
    ] {
        let text = format!("{}{tail}", csv_text(20));
        let (data, warnings) =
            FreeMotionDataset::read_csv_with_warnings(text.as_bytes(), "cut.csv").unwrap();
        assert_eq!(data.len(), 20, "{tail}");
        assert_eq!(warnings.len(), 1, "{tail}");
        assert_eq!(warnings[0].line, 22, "{tail}");
        // load_csv keeps the same rows.
        assert_eq!(
            FreeMotionDataset::read_csv(text.as_bytes(), "cut.csv")
                .unwrap()
                .len(),
            20
        );
    }
}

fn csv_line_of(err: CalibrationError) -> usize {
    match err {
        CalibrationError::Csv { line, .. } => line,
        other => panic!("not a CSV error: {other}"),
    }
}

#[test]
fn the_same_fault_elsewhere_is_still_an_error_naming_the_line() {
    let text = csv_text(20);
    let mut lines: Vec<&str> = text.lines().collect();
    // In the middle: a short row.
    lines[5] = "0.005,0.1";
    let middle = lines.join("\n");
    let err = FreeMotionDataset::read_csv(middle.as_bytes(), "mid.csv").unwrap_err();
    assert_eq!(csv_line_of(err), 6);
    // A short last line that ends with its line break is not a cut: bad data.
    let short_last = format!("{}0.021,0.1\n", csv_text(20));
    let err = FreeMotionDataset::read_csv(short_last.as_bytes(), "last.csv").unwrap_err();
    assert_eq!(csv_line_of(err), 22);
    // A last line with too many fields, or a non-finite or out-of-range value, is not what a
    // cut leaves either.
    for tail in [
        "0.021,0.1,0.2,0.0,0.0,1.0,2.0,3.0",
        "0.021,0.1,0.2,0.0,0.0,1.0,inf",
        "0.021,0.1,0.2,0.0,0.0,1.0,1e9",
    ] {
        let text = format!("{}{tail}", csv_text(20));
        let err = FreeMotionDataset::read_csv(text.as_bytes(), "bad.csv").unwrap_err();
        assert_eq!(csv_line_of(err), 22, "{tail}");
    }
}

#[test]
fn a_file_cut_on_disk_loads_with_the_warning_naming_it() {
    let dir = std::env::temp_dir().join(format!("tg-cut-csv-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("killed.csv");
    let text = csv_text(50);
    std::fs::write(&path, &text[..text.len() - 7]).unwrap();
    let (data, warnings) = FreeMotionDataset::load_csv_with_warnings(&path).unwrap();
    assert_eq!(data.len(), 49);
    assert!(warnings[0]
        .to_string()
        .starts_with(&format!("{}:51:", path.display())));
    let _ = std::fs::remove_dir_all(&dir);
}
