//! `collect_to_file` writes the samples while it collects: a complete run's CSV is what
//! `save_csv` writes, byte for byte; a stop keeps a complete file up to the stop, exactly as many
//! samples as it reports, and an MCAP file records the interruption.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use tg_app::collect::{
    collect_to_file, dataset_from_log, CollectFormat, COLLECT_FLUSH_SAMPLES, INTERRUPTED_METADATA,
};
use tg_app::Cancel;
use tg_calibration::FreeMotionDataset;
use tg_sim::{ExcitationPlan, SimConfig};

fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("tg-collect-stream-{}-{name}", std::process::id()))
}

/// A token that fires at its `n`-th check: the collection checks every 0.1 s of simulated time.
fn cancel_at_check(n: u64) -> Cancel {
    let checks = Arc::new(AtomicU64::new(0));
    Cancel::with_poll(move || checks.fetch_add(1, Ordering::SeqCst) + 1 >= n)
}

#[test]
fn a_complete_streamed_csv_is_what_save_csv_writes() {
    // 0.35 s: three whole batches of 0.1 s and a part one.
    let plan = ExcitationPlan {
        duration: 0.35,
        ..Default::default()
    };
    let path = temp("complete.csv");
    let done = collect_to_file(
        &SimConfig::default(),
        &plan,
        &Cancel::new(),
        &path,
        CollectFormat::Csv,
        &[],
    )
    .unwrap();
    assert!(!done.interrupted);
    assert_eq!(done.samples, 350);
    let log = done.log.expect("a complete run keeps its log");
    let mut expected = Vec::new();
    dataset_from_log(&log)
        .unwrap()
        .write_csv(&mut expected)
        .unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), expected);
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_stop_keeps_a_complete_csv_up_to_it() {
    let plan = ExcitationPlan {
        duration: 30.0,
        ..Default::default()
    };
    let path = temp("stopped.csv");
    // Checked at rows 0, 100, ..., so the 5th check stops it after 400 samples.
    let done = collect_to_file(
        &SimConfig::default(),
        &plan,
        &cancel_at_check(5),
        &path,
        CollectFormat::Csv,
        &[],
    )
    .unwrap();
    assert!(done.interrupted);
    assert!(done.log.is_none());
    assert_eq!(done.samples, 400);
    assert!((done.seconds - 0.4).abs() < 1e-9, "{}", done.seconds);
    assert_eq!(done.planned_s, 30.0);
    let (data, warnings) = FreeMotionDataset::load_csv_with_warnings(&path).unwrap();
    assert!(warnings.is_empty());
    assert_eq!(data.len(), 400);
    assert!((data.t()[399] - 0.4).abs() < 1e-9);
    // The batch the docs quote as the most a kill loses: 4 batches before the 5th check.
    assert_eq!(done.samples, 4 * COLLECT_FLUSH_SAMPLES);
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_stopped_mcap_is_finished_and_records_the_interruption() {
    let plan = ExcitationPlan {
        duration: 30.0,
        ..Default::default()
    };
    let path = temp("stopped.mcap");
    let done = collect_to_file(
        &SimConfig::default(),
        &plan,
        &cancel_at_check(4),
        &path,
        CollectFormat::Mcap,
        &[("seed", "0".to_string())],
    )
    .unwrap();
    assert!(done.interrupted);
    assert_eq!(done.samples, 300);
    let rec = tg_recorder::read_recording(&path).unwrap();
    assert!(rec.truncated.is_none());
    let info = &rec.metadata[INTERRUPTED_METADATA];
    assert_eq!(info["signal"], "SIGINT");
    assert_eq!(info["samples"], "300");
    assert_eq!(info["at_sim_time_s"], "0.300000");
    assert_eq!(rec.metadata["run_info"]["seed"], "0");
    let js = rec.topic("/joint_states").unwrap();
    assert_eq!(js.columns.get("joints[0].position").unwrap().len(), 300);
    let _ = std::fs::remove_file(&path);

    // A complete collection has no such record.
    let short = ExcitationPlan {
        duration: 0.2,
        ..Default::default()
    };
    let done = collect_to_file(
        &SimConfig::default(),
        &short,
        &Cancel::new(),
        &path,
        CollectFormat::Mcap,
        &[],
    )
    .unwrap();
    assert!(!done.interrupted);
    let rec = tg_recorder::read_recording(&path).unwrap();
    assert!(!rec.metadata.contains_key(INTERRUPTED_METADATA));
    assert_eq!(
        rec.topic("/joint_states")
            .unwrap()
            .columns
            .get("joints[0].position")
            .unwrap()
            .len(),
        200
    );
    let _ = std::fs::remove_file(&path);
}

#[test]
fn a_collection_that_fails_leaves_no_file_that_would_pass_for_data() {
    // The plan is refused after the file was opened.
    let plan = ExcitationPlan {
        duration: -1.0,
        ..Default::default()
    };
    let path = temp("failed.csv");
    let result = collect_to_file(
        &SimConfig::default(),
        &plan,
        &Cancel::new(),
        &path,
        CollectFormat::Csv,
        &[],
    );
    assert!(result.is_err());
    assert!(!path.exists());
}
