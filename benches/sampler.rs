//! relight's Owen-scrambled Sobol points against the `sobol_burley` crate (Burley 2020 too):
//! speed of 2D points and the same stratification checks, in one run.
//!
//!     cargo bench --bench sampler
//!
//! Both give, for a seed, a shuffled and Owen-scrambled (0,2)-sequence in their first two
//! dimensions. relight computes the second dimension from a byte table and reverses each
//! sample's index once; `sobol_burley` computes one dimension per call (or four with SIMD) and
//! takes sample indices below 2^16 only, where relight's path indices (sample × paths per
//! sample, forks past mirrors) may go further.

mod common;

use common::best_of;
use relight::sampling::chi2::chi2_discrete;
use relight::sampling::sobol::sobol_owen_2d;

const POINTS: u32 = 1 << 16;
const SEEDS: u32 = 64;

/// A generator of point `i` of the 2D sequence of a seed.
type Points = fn(u32, u32) -> (f32, f32);

fn ours(i: u32, seed: u32) -> (f32, f32) {
    let p = sobol_owen_2d(i, seed);
    (p.x, p.y)
}

fn burley(i: u32, seed: u32) -> (f32, f32) {
    (sobol_burley::sample(i, 0, seed), sobol_burley::sample(i, 1, seed))
}

fn burley_4d(i: u32, seed: u32) -> (f32, f32) {
    let p = sobol_burley::sample_4d(i, 0, seed);
    (p[0], p[1])
}

/// Whether the first `k²` points of every seed put one point in each cell of a `k × k` grid,
/// and the chi-square p-value of 2,000 seeds' first 64 points on a 16 × 16 grid.
fn stratification(f: Points) -> (bool, f64) {
    let mut stratified = true;
    for seed in [1u32, 77, 123_456, 0xdead_beef] {
        for k in [2usize, 4, 8, 16] {
            let mut cells = vec![0u32; k * k];
            for i in 0..(k * k) as u32 {
                let (x, y) = f(i, seed);
                cells[(y * k as f32) as usize * k + (x * k as f32) as usize] += 1;
            }
            stratified &= cells.iter().all(|&c| c == 1);
        }
    }
    let mut counts = vec![0u64; 256];
    for s in 0..2000u32 {
        for i in 0..64 {
            let (x, y) = f(i, s.wrapping_mul(2_654_435_761));
            counts[(y * 16.0) as usize * 16 + (x * 16.0) as usize] += 1;
        }
    }
    (stratified, chi2_discrete(&counts, &[1.0 / 256.0; 256]).p_value)
}

fn main() {
    println!("2D Sobol points: {POINTS} indices × {SEEDS} seeds per round, 1 thread, best of 5");
    let gens: [(&str, Points); 3] =
        [("relight", ours), ("sobol_burley::sample ×2", burley), ("sobol_burley::sample_4d", burley_4d)];
    let mut base = 0.0;
    for (k, (name, f)) in gens.iter().enumerate() {
        let t = best_of(5, || {
            let mut acc = 0.0;
            for s in 0..SEEDS {
                for i in 0..POINTS {
                    let (x, y) = f(i, s);
                    acc += x + y;
                }
            }
            acc
        });
        if k == 0 {
            base = t;
        }
        let (strat, p) = stratification(*f);
        let rate = (POINTS as f64 * SEEDS as f64) / t / 1e6;
        println!(
            "{name:<26} {rate:7.1} M points/s ({:.2}× relight's time); one point per cell of 2²..16² grids: {strat}; uniformity p = {p:.3}",
            t / base
        );
    }
}
