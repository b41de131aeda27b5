//! Shared by the in-process benchmarks: the allocator the tools use, and median timing.

#![allow(dead_code)]

use std::time::Instant;

#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// Runs `f` `repeats` times; returns the median wall time in seconds and the last result.
pub fn median<T>(repeats: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut times = Vec::with_capacity(repeats);
    let mut last = None;
    for _ in 0..repeats.max(1) {
        let t = Instant::now();
        let r = f();
        times.push(t.elapsed().as_secs_f64());
        last = Some(r);
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], last.expect("at least one repeat"))
}

extern "C" {
    /// mimalloc's `mi_option_set` (the C library the `mimalloc` crate links).
    fn mi_option_set(option: std::os::raw::c_int, value: std::os::raw::c_long);
}

/// Tells mimalloc never to return freed memory to the OS (`mi_option_purge_delay` = −1;
/// the option's index is 15 in mimalloc.h of both v2 and v3). Candle frees and reallocates
/// `[N,256]` buffers at every step; with the default 10 ms purge delay each reallocation
/// faults fresh zeroed pages in again (18,019 page faults for a 10K-point model benchmark
/// against 411 with this set, and 13 % less CPU time; docs/benchmarks.md).
pub fn keep_freed_memory() {
    // SAFETY: a plain setter of a global option; called before any other thread exists.
    unsafe { mi_option_set(15, -1) }
}
