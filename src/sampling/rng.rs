//! Counter-based random numbers: every sample's stream is a pure function of
//! (seed, pixel, sample index), so any thread can compute any sample and the image does not
//! depend on scheduling.

use glam::Vec2;

/// SplitMix64's finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mix.
#[inline]
pub(crate) fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A small, fast generator: SplitMix64 over a 64-bit counter.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Rng { state: mix64(seed ^ 0x9e37_79b9_7f4a_7c15) }
    }

    /// The stream of sample `sample` of pixel `pixel` under `seed`.
    #[cfg(test)]
    pub(crate) fn for_sample(seed: u64, pixel: u64, sample: u64) -> Self {
        Rng::for_pixel_sample(Rng::pixel_key(seed, pixel), sample)
    }

    /// The part of [`Self::for_sample`]'s state that depends on the pixel only, so that it is
    /// hashed once per pixel rather than once per sample.
    #[inline]
    pub(crate) fn pixel_key(seed: u64, pixel: u64) -> u64 {
        mix64(seed ^ mix64(pixel))
    }

    /// [`Self::for_sample`] from the pixel's [`Self::pixel_key`].
    #[inline]
    pub(crate) fn for_pixel_sample(key: u64, sample: u64) -> Self {
        Rng { state: mix64(key ^ sample.wrapping_mul(0x2545_f491_4f6c_dd1d)) }
    }

    /// An independent stream `j` branching from this one's state (the state itself is left
    /// as it is).
    #[inline]
    pub fn fork(&self, j: u64) -> Rng {
        Rng { state: mix64(self.state ^ mix64(j.wrapping_add(1).wrapping_mul(0xd1b5_4a32_d192_ed03))) }
    }

    /// The next 64 random bits.
    #[inline]
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9e37_79b9_7f4a_7c15);
        mix64(self.state)
    }

    /// A uniform f32 in [0, 1) (24 random bits).
    #[inline]
    pub fn next_f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
    }

    /// Two uniform f32 in [0, 1).
    #[inline]
    pub fn next_vec2(&mut self) -> Vec2 {
        Vec2::new(self.next_f32(), self.next_f32())
    }
}

/// The largest f32 below 1, so that `u * n` never rounds up to `n`.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_moments_and_determinism() {
        let mut r = Rng::new(7);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let x = r.next_f32() as f64;
            assert!((0.0..1.0).contains(&x));
            s += x;
            s2 += x * x;
        }
        // Mean 1/2 with standard error sqrt(1/12 / n) = 6.5e-4; 5 sigma = 3.2e-3.
        assert!((s / n as f64 - 0.5).abs() < 3.2e-3);
        assert!((s2 / n as f64 - 1.0 / 3.0).abs() < 3.2e-3);
        let a: Vec<u64> = (0..4).map(|_| Rng::for_sample(1, 2, 3).next_u64()).collect();
        assert!(a.windows(2).all(|w| w[0] == w[1]));
        assert_ne!(Rng::for_sample(1, 2, 3).next_u64(), Rng::for_sample(1, 2, 4).next_u64());
        assert_ne!(Rng::for_sample(1, 2, 3).next_u64(), Rng::for_sample(1, 3, 3).next_u64());
    }
}
