//! Owen-scrambled Sobol points for the 2D dimensions of a path (Burley 2020, "Practical
//! Hash-based Owen Scrambling", JCGT 9(4)): the first two Sobol dimensions (van der Corput
//! and the Pascal-matrix dimension), each pair shuffled (a nested uniform scramble of the
//! sample index) and Owen-scrambled with its own hash seed per pixel and dimension pair.
//! Any sample of any pixel is a pure function of (seed, pixel, pair, index).

use super::rng::{mix64, Rng};
use glam::Vec2;

/// Laine–Karras-style hash permutation that only carries bits upwards (Burley 2020, Listing 1).
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x = x.wrapping_add(seed);
    x ^= x.wrapping_mul(0x6c50_b47c);
    x ^= x.wrapping_mul(0xb82f_1e52);
    x ^= x.wrapping_mul(0xc7af_e638);
    x ^= x.wrapping_mul(0x8d22_f6e6);
    x
}

/// Nested uniform (Owen) scramble of the bits of `x`, most significant bit first. The
/// reference for the reversal-saving form in [`sobol_owen_2d_rev`].
#[cfg_attr(not(test), allow(dead_code))]
fn nested_uniform_scramble(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

/// Sobol dimension 1 (generator: the Pascal matrix mod 2), as 32 fraction bits, one index bit
/// at a time: bit `k` of `i` XORs in column `v_k`, with `v_0 = 2^31` and `v_{k+1} = v_k ^ (v_k >> 1)`.
/// The reference for [`sobol_dim1_reversed`].
#[cfg_attr(not(test), allow(dead_code))]
const fn sobol_dim1_bitwise(mut i: u32) -> u32 {
    let mut v = 1u32 << 31;
    let mut r = 0u32;
    while i != 0 {
        if i & 1 != 0 {
            r ^= v;
        }
        i >>= 1;
        v ^= v >> 1;
    }
    r
}

/// [`sobol_dim1_bitwise`] of each byte value at each of the four byte positions, bit-reversed:
/// the XOR over the set bits of a byte of the (reversed) generator columns for its bit
/// positions.
const SOBOL_DIM1_BYTES_REV: [[u32; 256]; 4] = {
    let mut t = [[0u32; 256]; 4];
    let mut k = 0;
    while k < 4 {
        let mut b = 0;
        while b < 256 {
            t[k][b] = sobol_dim1_bitwise((b as u32) << (8 * k)).reverse_bits();
            b += 1;
        }
        k += 1;
    }
    t
};

/// Sobol dimension 1 of index `i`, bit-reversed. The generator matrix is linear over GF(2),
/// and so is bit reversal, so the result is the XOR of the four bytes' table entries (four
/// loads instead of a 32-step loop; the scrambled indices use all 32 bits).
#[inline]
fn sobol_dim1_reversed(i: u32) -> u32 {
    let t = &SOBOL_DIM1_BYTES_REV;
    t[0][(i & 255) as usize] ^ t[1][(i >> 8 & 255) as usize] ^ t[2][(i >> 16 & 255) as usize] ^ t[3][(i >> 24) as usize]
}

#[inline]
fn to_unit(bits: u32) -> f32 {
    // 24 bits, so the result is strictly below 1.
    (bits >> 8) as f32 * (1.0 / (1u32 << 24) as f32)
}

/// The three hash seeds of one dimension pair (the index shuffle's, then each dimension's
/// scramble), from a 64-bit key: the two halves of `mix64(key)` and the low half of `mix64` of
/// that (two SplitMix64 finalisers for three independent 32-bit seeds).
#[inline]
fn pair_seeds(key: u64) -> [u32; 3] {
    let a = mix64(key);
    [a as u32, (a >> 32) as u32, mix64(a) as u32]
}

/// The `index`-th point of the shuffled, Owen-scrambled 2D Sobol sequence for `seed`.
#[inline]
pub fn sobol_owen_2d(index: u32, seed: u32) -> Vec2 {
    sobol_owen_2d_rev(index.reverse_bits(), pair_seeds(seed as u64))
}

/// [`sobol_owen_2d`] of the index whose bit reversal is `rindex` (a sample's index is reversed
/// once, not once per dimension pair), with the pair's seeds `[shuffle, x, y]`. With
/// `NUS(x) = rev(LK(rev(x)))` (the nested uniform scramble), the shuffled index is
/// `i = rev(LK(rindex))`, the van der Corput dimension `NUS(rev(i)) = rev(LK(i))`, and the
/// second dimension `rev(LK(rev(sobol_dim1(i))))`, whose inner reversal comes from a reversed
/// table: three reversals per point instead of seven.
#[inline]
fn sobol_owen_2d_rev(rindex: u32, [hs, hx, hy]: [u32; 3]) -> Vec2 {
    let i = laine_karras(rindex, hs).reverse_bits();
    let x = laine_karras(i, hx).reverse_bits();
    let y = laine_karras(sobol_dim1_reversed(i), hy).reverse_bits();
    Vec2::new(to_unit(x), to_unit(y))
}

/// Where a path's random numbers come from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// Independent uniform numbers for every dimension.
    Random,
    /// Owen-scrambled Sobol for the 2D dimensions (pixel, light and BSDF samples per bounce),
    /// independent numbers for 1D choices.
    #[default]
    Sobol,
}

/// The random numbers of one pixel sample.
#[derive(Clone, Debug)]
pub struct Sampler {
    rng: Rng,
    kind: SamplerKind,
    pixel_seed: u64,
    /// The sample index, bit-reversed.
    rindex: u32,
    pair: u32,
}

/// What the samplers of one pixel share: the hashes of (seed, pixel), computed once per
/// pixel instead of once per sample.
#[derive(Clone, Copy, Debug)]
pub struct PixelSampler {
    kind: SamplerKind,
    rng_key: u64,
    pixel_seed: u64,
}

impl PixelSampler {
    /// The samplers of pixel `pixel` under `seed`.
    #[inline]
    pub fn new(kind: SamplerKind, seed: u64, pixel: u64) -> PixelSampler {
        PixelSampler {
            kind,
            rng_key: Rng::pixel_key(seed, pixel),
            pixel_seed: mix64(seed ^ mix64(pixel ^ 0x5bd1_e995)),
        }
    }

    /// The stream of sample `index` of this pixel.
    #[inline]
    pub fn sample(&self, index: u32) -> Sampler {
        Sampler {
            rng: Rng::for_pixel_sample(self.rng_key, index as u64),
            kind: self.kind,
            pixel_seed: self.pixel_seed,
            rindex: index.reverse_bits(),
            pair: 0,
        }
    }

    /// The numbers of path `k` of the `n` that share sample `index`'s camera ray (see
    /// [`crate::integrator::World::li`]): everything after the pixel position, which is the
    /// first pair of sample `index`, comes from sample `index · n + k` past its own first pair.
    /// The `n` paths of a pixel's `spp` samples are then `n · spp` consecutive Sobol points for
    /// every later pair, as stratified as that many samples. For `n = 1` this is sample `index`
    /// after its pixel position, exactly.
    #[inline]
    pub fn split(&self, index: u32, k: u32, n: u32) -> Sampler {
        let mut s = self.sample(index.wrapping_mul(n).wrapping_add(k));
        s.next_2d();
        s
    }
}

impl Sampler {
    /// The numbers of path `j` of the `k` a path splits into where it stands: from its next
    /// dimension pair on, the pairs of sample `index · k + j` (so that the `k` paths of every
    /// sample are consecutive Sobol points, stratified together), and a 1D stream of its own.
    /// A fork and the pixel's own sample `index · k + j` draw the same numbers where both
    /// draw the same pair (a fork past a sharp chain of one bounce and a path still on a
    /// longer one): each is uniform, so the estimate stays unbiased, and scrambling the
    /// forks apart (the pixel seed salted) measured no better, +1.7% ± 1.9% relMSE on the
    /// demo at 4 spp.
    #[inline]
    pub fn fork(&self, j: u32, k: u32) -> Sampler {
        let index = self.rindex.reverse_bits().wrapping_mul(k).wrapping_add(j);
        Sampler { rng: self.rng.fork(j as u64), rindex: index.reverse_bits(), ..self.clone() }
    }

    /// The stream of sample `index` of pixel `pixel` under `seed`.
    #[inline]
    pub fn new(kind: SamplerKind, seed: u64, pixel: u64, index: u32) -> Sampler {
        PixelSampler::new(kind, seed, pixel).sample(index)
    }

    /// A uniform number in [0, 1) for a 1D choice.
    #[inline]
    pub(crate) fn next_1d(&mut self) -> f32 {
        self.rng.next_f32()
    }

    /// A uniform point of [0, 1)² for the next 2D dimension pair.
    #[inline(always)]
    pub(crate) fn next_2d(&mut self) -> Vec2 {
        match self.kind {
            SamplerKind::Random => self.rng.next_vec2(),
            SamplerKind::Sobol => {
                let seeds = pair_seeds(self.pixel_seed ^ (self.pair as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
                self.pair += 1;
                sobol_owen_2d_rev(self.rindex, seeds)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::chi2_discrete;

    #[test]
    fn byte_tables_equal_the_bitwise_generator() {
        let mut rng = Rng::new(3);
        for i in (0..4096u32).chain((0..100_000).map(|_| rng.next_u64() as u32)).chain([u32::MAX, 1 << 31]) {
            assert_eq!(sobol_dim1_reversed(i), sobol_dim1_bitwise(i).reverse_bits(), "index {i:#x}");
        }
    }

    #[test]
    fn points_equal_the_nested_uniform_scramble_formulation() {
        // Burley's Listing 2 written out: shuffle the index, then scramble the van der Corput
        // and Pascal-matrix dimensions of the shuffled index. sobol_owen_2d_rev cancels the
        // reversal pairs; the points must be the same bits.
        let reference = |index: u32, seed: u32| {
            let [hs, hx, hy] = pair_seeds(seed as u64);
            let i = nested_uniform_scramble(index, hs);
            let x = nested_uniform_scramble(i.reverse_bits(), hx);
            let y = nested_uniform_scramble(sobol_dim1_bitwise(i), hy);
            Vec2::new(to_unit(x), to_unit(y))
        };
        let mut rng = Rng::new(11);
        for _ in 0..20_000 {
            let (index, seed) = (rng.next_u64() as u32 >> (rng.next_u64() % 32), rng.next_u64() as u32);
            assert_eq!(sobol_owen_2d(index, seed), reference(index, seed), "index {index} seed {seed}");
        }
    }

    /// For each of the next `pairs` dimension pairs, the 64 samplers' points fall one in each
    /// cell of an 8×8 grid.
    fn assert_one_per_cell(samplers: &mut [Sampler], pairs: usize) {
        assert_eq!(samplers.len(), 64);
        for pair in 0..pairs {
            let mut cells = [0u32; 64];
            for p in samplers.iter_mut() {
                let u = p.next_2d();
                cells[(u.y * 8.0) as usize * 8 + (u.x * 8.0) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| c == 1), "pair {pair}: {cells:?}");
        }
    }

    #[test]
    fn split_paths_continue_their_sample_and_stratify_together() {
        for kind in [SamplerKind::Sobol, SamplerKind::Random] {
            let px = PixelSampler::new(kind, 5, 77);
            // One path per sample: the sample's own numbers after its pixel position.
            for s in 0..8 {
                let (mut a, mut b) = (px.sample(s), px.split(s, 0, 1));
                a.next_2d();
                for _ in 0..6 {
                    assert_eq!(a.next_2d(), b.next_2d(), "{kind:?} sample {s}");
                    assert_eq!(a.next_1d(), b.next_1d(), "{kind:?} sample {s}");
                }
            }
        }
        // Four paths per sample, 16 samples: the pairs after the pixel position of the 64
        // paths are 64 consecutive points of one shuffled, scrambled Sobol sequence, so each
        // cell of an 8×8 grid holds exactly one (for every later pair, with its own scramble).
        let px = PixelSampler::new(SamplerKind::Sobol, 9, 1234);
        let mut paths: Vec<Sampler> = (0..16).flat_map(|s| (0..4).map(move |k| px.split(s, k, 4))).collect();
        assert_one_per_cell(&mut paths, 3);
        // The paths' 1D numbers are distinct streams.
        let firsts: std::collections::HashSet<u32> = paths.iter_mut().map(|p| p.next_1d().to_bits()).collect();
        assert_eq!(firsts.len(), 64);
    }

    #[test]
    fn forked_paths_continue_as_consecutive_samples_and_stratify_together() {
        // Path `j` of the 4 that sample `s` forks into, after 3 pairs, draws the later pairs of
        // sample `4 s + j`; the 4 forks of 16 samples are then 64 consecutive Sobol points of
        // each later pair, one per cell of an 8×8 grid, and their 1D streams are distinct and
        // unlike the parent's.
        let px = PixelSampler::new(SamplerKind::Sobol, 9, 1234);
        let mut forks = Vec::new();
        let mut parents = std::collections::HashSet::new();
        for s in 0..16 {
            let mut p = px.sample(s);
            for _ in 0..3 {
                p.next_2d();
            }
            for j in 0..4 {
                let (mut f, mut same) = (p.fork(j, 4), px.sample(4 * s + j));
                for _ in 0..3 {
                    same.next_2d();
                }
                assert_eq!(f.clone().next_2d(), same.next_2d(), "sample {s}, fork {j}");
                forks.push(f.clone());
                assert_ne!(f.next_1d(), p.clone().next_1d());
            }
            parents.insert(p.next_1d().to_bits());
        }
        assert_one_per_cell(&mut forks, 3);
        let firsts: std::collections::HashSet<u32> = forks.iter_mut().map(|f| f.next_1d().to_bits()).collect();
        assert_eq!(firsts.len(), 64);
        assert!(firsts.is_disjoint(&parents));
    }

    #[test]
    fn sobol_points_are_uniform_and_stratified() {
        // Uniformity over many seeds (chi-square on a 16×16 grid).
        let mut counts = vec![0u64; 256];
        for s in 0..2000u32 {
            for i in 0..64 {
                let p = sobol_owen_2d(i, s.wrapping_mul(2654435761));
                counts[(p.y * 16.0) as usize * 16 + (p.x * 16.0) as usize] += 1;
            }
        }
        assert!(chi2_discrete(&counts, &[1.0 / 256.0; 256]).p_value > crate::sampling::chi2::SIGNIFICANCE);
        // Stratification: the first 16 points of any seed put exactly one point in each cell
        // of a 4×4 grid (a (0,2)-sequence property, kept by Owen scrambling).
        for s in [1u32, 77, 123456] {
            let mut cells = [0u32; 16];
            for i in 0..16 {
                let p = sobol_owen_2d(i, s);
                cells[(p.y * 4.0) as usize * 4 + (p.x * 4.0) as usize] += 1;
            }
            assert!(cells.iter().all(|&c| c == 1), "seed {s}: {cells:?}");
        }
    }
}
