//! A 300 s episode at 1 kHz (the fixture's messages, the shapes the pipeline writes) keeps
//! every message, with the writer's memory bounded by its queue and chunk, not by the run.
//!
//! The shared counting allocator tracks the live heap bytes of the whole process, logger thread
//! included (a process-wide figure, hence this binary's single test).
//!
//! `TG_RECORDER_LONG_SECONDS=3600 cargo test -p tg-recorder --release --test long_episode`
//! runs it longer.

mod common;

use common::*;
use tg_recorder::*;
use tg_test_support::alloc::{peak_bytes, reset_peaks, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Heap the writer may hold beyond its preallocated queue: the open chunk (1 MiB
/// uncompressed), its compressed copy, zstd's context, the JSON buffer and the indexes of a
/// few hundred chunks. Measured about 6 MiB; a leak per message (1.5 M of them) would be far
/// above.
const WRITER_HEAP_BOUND: usize = 24 << 20;

#[test]
fn a_300_s_episode_at_1_khz_keeps_every_message_in_bounded_memory() {
    let seconds: u64 = std::env::var("TG_RECORDER_LONG_SECONDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    let ticks = seconds * 1000;
    let path = temp_path("long_episode");
    let base = reset_peaks();
    let mut rec = builder().create(&path).unwrap();
    let queue = rec.queue_bytes();
    let mut peak_at_30s = 0;
    for k in 0..ticks {
        record(&mut rec, k).unwrap();
        if k == 30_000 {
            peak_at_30s = peak_bytes() - base;
        }
    }
    let stats = rec.finish().unwrap();
    let peak = peak_bytes() - base;
    println!(
        "{seconds} s: {} messages, {} bytes, {} chunks, {} waits; writer heap peak {:.1} MiB \
         (queue {:.1} MiB; {:.1} MiB after 30 s)",
        stats.messages,
        stats.bytes,
        stats.chunks,
        stats.blocked,
        peak as f64 / 1048576.0,
        queue as f64 / 1048576.0,
        peak_at_30s as f64 / 1048576.0,
    );
    assert!(
        peak <= queue + WRITER_HEAP_BOUND,
        "writer heap peaked at {peak} bytes, bound {} (queue {queue})",
        queue + WRITER_HEAP_BOUND
    );
    assert_eq!(stats.dropped, 0);
    for topic in [
        topics::JOINT_STATES,
        topics::JOINT_TORQUES,
        topics::WRENCH_ESTIMATED,
        topics::WRENCH_TRUE,
        topics::CONTROLLER,
    ] {
        assert_eq!(stats.topic_counts[topic], ticks, "{topic}");
    }
    assert_eq!(stats.topic_counts[topics::TF], ticks / 10);

    // Every message is in the file: counts and time ranges of all topics, and every time
    // stamp of one 1 kHz topic decoded.
    let run = read_recording_with(
        &path,
        &ReadOptions {
            decode: true,
            topics: Some(vec![topics::WRENCH_TRUE.into()]),
        },
    )
    .unwrap();
    assert!(run.truncated.is_none(), "{:?}", run.truncated);
    for (topic, d) in &run.topics {
        assert_eq!(d.info.count, stats.topic_counts[topic], "{topic}");
    }
    assert_eq!(
        run.topic(topics::JOINT_STATES).unwrap().info.time_range_ns,
        Some((0, (ticks - 1) * DT_NS))
    );
    let wt = &run.require(topics::WRENCH_TRUE).unwrap().columns;
    assert!(wt
        .t_ns()
        .iter()
        .enumerate()
        .all(|(k, &t)| t == k as u64 * DT_NS));
    let fz = wt.get("force.z").unwrap();
    for k in (0..ticks).step_by(997) {
        assert_eq!(fz[k as usize], wrench(k, 7)[2]);
    }
    assert_eq!(run.metadata[topics::RECORDER_STATS]["dropped"], "0");
    assert_eq!(run.metadata[topics::RECORDER_STATS]["on_full"], "wait");
    std::fs::remove_file(&path).ok();
}
