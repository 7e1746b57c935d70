//! The counting allocator counts what it should: this thread's allocations, not another's, and
//! the process's live heap.

use tg_test_support::alloc::{
    count_allocations, counter_is_installed, largest_request, live_bytes, peak_bytes, reset_peaks,
    CountingAllocator,
};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn counts_this_threads_allocations_only() {
    assert!(counter_is_installed());
    let ((), none) = count_allocations(|| {
        let x = std::hint::black_box(3.0_f64).sqrt();
        std::hint::black_box(x);
    });
    assert_eq!(none, 0);
    let ((), two) = count_allocations(|| {
        // black_box: the vector must really be made with room for one, then grown.
        let mut v: Vec<u64> = std::hint::black_box(Vec::with_capacity(1));
        v.push(1);
        v.push(2); // grows: a realloc
        std::hint::black_box(&v);
    });
    assert_eq!(two, 2);
    // Spawning allocates on this thread; what the spawned thread allocates is not counted.
    let ((), with_work) = count_allocations(|| {
        std::thread::scope(|s| {
            s.spawn(|| {
                for _ in 0..100 {
                    drop(std::hint::black_box(vec![0u8; 1024]));
                }
            });
        });
    });
    let ((), spawn_only) = count_allocations(|| {
        std::thread::scope(|s| {
            s.spawn(|| {});
        });
    });
    assert!(with_work < 100, "{with_work} allocations counted");
    assert_eq!(with_work, spawn_only);
}

#[test]
fn tracks_the_live_heap_and_the_largest_request() {
    // The only test here reading process-wide figures; the other, running alongside, allocates
    // and frees blocks of a few kB at most, so the live heap may move by that much either way
    // around the 8 MiB checked (exact bounds failed about one run in three on a loaded machine).
    let slack = 1 << 20;
    let base = reset_peaks();
    let block = std::hint::black_box(vec![7u8; 8 << 20]);
    assert!(live_bytes() + slack >= base + (8 << 20));
    assert!(largest_request() >= 8 << 20);
    drop(block);
    assert!(peak_bytes() + slack >= base + (8 << 20));
    assert!(live_bytes() < base + (8 << 20) - slack);
}
