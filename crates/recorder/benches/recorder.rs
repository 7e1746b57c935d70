//! Tick-side cost of recording, and read speed.
//!
//! `record_tick/logger_thread` is what the control loop pays: all topics of one 1 kHz tick
//! (joint states, torques, both wrenches, controller state, and `/tf` every 10th tick) handed
//! to the logger thread. The channel is drained between batches, outside the timed region, so
//! the figure is the hand-over cost and not the logger's throughput.
//! `record_tick/inline` is the peer: the same serialisation and `mcap::Writer` in the calling
//! thread (`RecorderOptions::threaded = false`), chunk closes included.
//!
//! ```text
//! cargo bench -p tg-recorder --bench recorder -- --warm-up-time 1 --measurement-time 3
//! ```

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, Criterion};
use tg_recorder::*;

const BATCH: u64 = 500;

fn bench_record_tick(c: &mut Criterion) {
    // 10 s of distinct payloads, reused cyclically with increasing time stamps.
    let data: Vec<common::TickData> = (0..10_000).map(common::tick).collect();
    let mut group = c.benchmark_group("record_tick");
    for (name, threaded) in [("logger_thread", true), ("inline", false)] {
        let path = common::temp_path(&format!("bench_{name}"));
        let mut rec = common::builder_threaded(threaded).create(&path).unwrap();
        let mut k = 0u64;
        group.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                let mut done = 0;
                while done < iters {
                    while rec.queued() > 0 {
                        std::thread::yield_now();
                    }
                    let n = BATCH.min(iters - done);
                    let start = Instant::now();
                    for _ in 0..n {
                        let mut d = data[(k % 10_000) as usize].as_tick();
                        // Time must advance for the /tf decimation; patch a copy of the stamps.
                        let mut js = *d.joint_states;
                        js.t_ns = k * common::DT_NS;
                        let mut tf = *d.frames.unwrap();
                        tf.t_ns = js.t_ns;
                        d.joint_states = &js;
                        d.frames = Some(&tf);
                        rec.record_tick(black_box(&d)).unwrap();
                        k += 1;
                    }
                    total += start.elapsed();
                    done += n;
                }
                total
            })
        });
        let stats = rec.finish().unwrap();
        assert_eq!(stats.dropped, 0);
        std::fs::remove_file(&path).ok();
    }
    group.finish();
}

fn bench_read(c: &mut Criterion) {
    let path = common::temp_path("bench_read");
    let mut rec = common::builder().create(&path).unwrap();
    for k in 0..10_000 {
        common::record(&mut rec, k).unwrap();
    }
    let stats = rec.finish().unwrap();
    let mut group = c.benchmark_group("read_recording");
    group.sample_size(10);
    group.bench_function(format!("10s_run_{}_messages", stats.messages), |b| {
        b.iter(|| black_box(read_recording(&path).unwrap()))
    });
    group.bench_function("10s_run_counts_only", |b| {
        b.iter(|| {
            black_box(
                read_recording_with(
                    &path,
                    &ReadOptions {
                        decode: false,
                        topics: None,
                    },
                )
                .unwrap(),
            )
        })
    });
    group.finish();
    std::fs::remove_file(&path).ok();
}

criterion_group!(benches, bench_record_tick, bench_read);
criterion_main!(benches);
