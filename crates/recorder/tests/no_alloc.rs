//! The tick-side `record_*` calls allocate nothing.
//!
//! The shared counting allocator counts the allocations made by the calling thread only: the
//! logger thread allocates freely (JSON buffers, zstd), which is the point of having it.

mod common;

use common::*;
use tg_recorder::*;
use tg_test_support::alloc::{count_allocations, counter_is_installed, CountingAllocator};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// Allocations made by this thread while running `f`.
fn allocations(f: impl FnOnce()) -> u64 {
    count_allocations(f).1
}

#[test]
fn record_calls_do_not_allocate() {
    // The counter must see allocations at all, or the test proves nothing.
    assert!(counter_is_installed());

    let path = temp_path("no_alloc");
    let mut rec = builder().create(&path).unwrap();
    // Precompute the payloads: building them is the caller's business (and allocation-free
    // too, see below), the test is about the record calls.
    let ticks: Vec<TickData> = (0..3000).map(tick).collect();
    let events: Vec<GraspEvent> = (0..3000)
        .map(|k| GraspEvent {
            t_ns: k * DT_NS,
            kind: GraspEventKind::Info,
            detail: Detail::new("tick"),
        })
        .collect();
    let n = allocations(|| {
        for (d, e) in ticks.iter().zip(&events) {
            rec.record_tick(&d.as_tick()).unwrap();
            rec.record_event(e).unwrap();
            // Stay below the channel capacity so that no call has to block.
            while rec.queued() > 3000 {
                std::thread::yield_now();
            }
        }
    });
    assert_eq!(n, 0, "record_* allocated {n} times over 3000 ticks");

    // Building payloads from slices does not allocate either.
    let q = [0.1; 6];
    let n = allocations(|| {
        let m = JointStatesSample::new(0, &q, &q, &q).unwrap();
        let c = ControllerStateSample {
            t_ns: 0,
            velocity_state_hand: [0.0; 6],
            twist_command_hand: [0.0; 6],
            joint_velocity_command: JointVector::from_slice("qd", &q).unwrap(),
            finger_command: 0.0,
            status: Label::new("Closing"),
            fault: Label::new("force limit exceeded on joint 3"),
            manipulability: 0.1,
        };
        std::hint::black_box((m, c));
    });
    assert_eq!(n, 0);

    let stats = rec.finish().unwrap();
    assert_eq!(stats.topic_counts["/joint_states"], 3000);
    assert_eq!(stats.dropped, 0);
    std::fs::remove_file(&path).ok();
}
