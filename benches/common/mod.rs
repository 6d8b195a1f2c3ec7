//! Helpers shared by the benchmarks.

use std::hint::black_box;
use std::time::Instant;

/// The shortest of `n` timed runs of `f`, in seconds (its result kept from being optimised away).
pub fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> f64 {
    (0..n)
        .map(|_| {
            let t = Instant::now();
            black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}
