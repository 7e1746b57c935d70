//! A counting global allocator for the allocation tests, one copy for every suite.
//!
//! It counts two things:
//! - per thread, the allocations (`alloc`, `alloc_zeroed`, `realloc`) it made
//!   ([`allocations_on_this_thread`], [`count_allocations`]): "this call allocates nothing",
//!   unaffected by the test harness's other threads;
//! - process-wide, the live heap, its peak and the largest single request: "memory stays
//!   bounded". These are shared by every thread, so the tests that read them must not run beside
//!   other allocating tests (their own test binary, or a lock).
//!
//! A test binary installs it with
//!
//! ```ignore
//! #[global_allocator]
//! static GLOBAL: tg_test_support::alloc::CountingAllocator = tg_test_support::alloc::CountingAllocator;
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The counting allocator: [`System`] plus the counters of this module.
#[derive(Debug)]
pub struct CountingAllocator;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);
static LARGEST: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // `const` and without a destructor, so touching it from inside the allocator never allocates.
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note_request(bytes: usize) {
    // `try_with`: the allocator also runs while a thread's locals are torn down.
    let _ = COUNT.try_with(|c| c.set(c.get() + 1));
    let live = LIVE.fetch_add(bytes, Ordering::Relaxed) + bytes;
    PEAK.fetch_max(live, Ordering::Relaxed);
    LARGEST.fetch_max(bytes, Ordering::Relaxed);
}

// SAFETY: every call is forwarded unchanged to `System`; the bookkeeping never allocates.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_request(layout.size());
        // SAFETY: the caller's contract for `GlobalAlloc::alloc`, passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_request(layout.size());
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        note_request(new_size);
        // SAFETY: the caller's contract for `GlobalAlloc::realloc`, passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract for `GlobalAlloc::dealloc`, passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
}

/// How many allocations this thread has made so far: take the difference around the code under
/// test. Stays at zero unless the binary installed [`CountingAllocator`]: check
/// [`counter_is_installed`] first.
pub fn allocations_on_this_thread() -> u64 {
    COUNT.with(Cell::get)
}

/// Runs `f` and returns its result with the number of allocations this thread made meanwhile
/// (other threads are not counted).
pub fn count_allocations<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let before = allocations_on_this_thread();
    let out = f();
    (out, allocations_on_this_thread() - before)
}

/// True when [`CountingAllocator`] is this binary's global allocator and counts (a test that
/// asserts "no allocation" must first see the counter work, or it proves nothing).
pub fn counter_is_installed() -> bool {
    count_allocations(|| drop(std::hint::black_box(vec![1u8; 64]))).1 >= 1
}

/// Bytes currently allocated by the whole process.
pub fn live_bytes() -> usize {
    LIVE.load(Ordering::Relaxed)
}

/// The largest [`live_bytes`] since the last [`reset_peaks`].
pub fn peak_bytes() -> usize {
    PEAK.load(Ordering::Relaxed)
}

/// The largest single request (`alloc` or `realloc` size) since the last [`reset_peaks`].
pub fn largest_request() -> usize {
    LARGEST.load(Ordering::Relaxed)
}

/// Restarts [`peak_bytes`] at the current live heap and [`largest_request`] at zero; returns the
/// live heap, the baseline to measure growth from.
pub fn reset_peaks() -> usize {
    let live = LIVE.load(Ordering::Relaxed);
    PEAK.store(live, Ordering::Relaxed);
    LARGEST.store(0, Ordering::Relaxed);
    live
}
