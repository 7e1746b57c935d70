//! Latency tail of `record_tick` in a loop paced at 1 kHz of wall time, logger thread against
//! inline writing. Criterion reports typical costs; this shows the stalls a control loop would
//! see at chunk closes.
//!
//! ```text
//! cargo run --release -p tg-recorder --example diag_tick_latency -- [seconds, default 10]
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::{Duration, Instant};

use tg_recorder::*;

fn run(seconds: u64, threaded: bool) -> (Vec<f64>, RecordingStats) {
    let path = common::temp_path(&format!("latency_{threaded}"));
    let mut rec = common::builder_threaded(threaded)
        .create(&path)
        .expect("create the recording");
    let ticks = seconds * 1000;
    let data: Vec<common::TickData> = (0..ticks).map(common::tick).collect();
    let mut cost_us = Vec::with_capacity(ticks as usize);
    let start = Instant::now();
    for (k, d) in data.iter().enumerate() {
        let due = start + Duration::from_micros(k as u64 * 1000);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let t0 = Instant::now();
        rec.record_tick(&d.as_tick()).expect("record");
        cost_us.push(t0.elapsed().as_secs_f64() * 1e6);
    }
    let stats = rec.finish().expect("finish");
    std::fs::remove_file(&path).ok();
    (cost_us, stats)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let seconds: u64 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    println!("record_tick, all topics, paced at 1 kHz for {seconds} s (µs per tick)");
    println!(
        "{:14} {:>8} {:>8} {:>8} {:>9} {:>9} {:>7} {:>8}",
        "mode", "p50", "p99", "p99.9", "max", "chunks", "dropped", "MB"
    );
    for (name, threaded) in [("logger_thread", true), ("inline", false)] {
        let (mut c, stats) = run(seconds, threaded);
        c.sort_by(f64::total_cmp);
        println!(
            "{name:14} {:8.2} {:8.2} {:8.2} {:9.1} {:9} {:7} {:8.2}",
            percentile(&c, 0.5),
            percentile(&c, 0.99),
            percentile(&c, 0.999),
            c[c.len() - 1],
            stats.chunks,
            stats.dropped,
            stats.bytes as f64 / 1e6
        );
    }
}
