//! Division by a divisor fixed at build time, by multiplication.

/// `x / d` and `x % d` for any `u32` numerator `x` and a fixed divisor `d`, by two 64×64-bit
/// multiplications instead of a `div` (26 cycles or more on the project machine, and on the
/// critical path from a sampled row to its texel): with `c = ⌈2⁶⁴ / d⌉`,
/// `x / d = ⌊c·x / 2⁶⁴⌋` and `x % d = ⌊(c·x mod 2⁶⁴)·d / 2⁶⁴⌋`, exact for every 32-bit `x` and
/// `d` (Lemire, Kaser and Kurz 2019, "Faster Remainder by Direct Computation: Applications to
/// Compilers and Software Libraries", Software: Practice and Experience 49(6), Theorem 1).
#[derive(Clone, Copy, Debug)]
pub struct DivU32 {
    d: u32,
    /// `⌈2⁶⁴ / d⌉`; 0 for `d = 1`, whose quotient is `x` itself.
    c: u64,
}

impl DivU32 {
    /// The divisor `d`.
    ///
    /// # Panics
    /// If `d` is 0.
    pub fn new(d: u32) -> DivU32 {
        assert!(d > 0, "division by zero");
        DivU32 { d, c: if d == 1 { 0 } else { u64::MAX / d as u64 + 1 } }
    }

    /// `(x / d, x % d)`.
    #[inline(always)]
    pub(crate) fn div_rem(self, x: u32) -> (u32, u32) {
        if self.d == 1 {
            return (x, 0);
        }
        let low = self.c.wrapping_mul(x as u64);
        let q = ((self.c as u128 * x as u128) >> 64) as u32;
        let r = ((low as u128 * self.d as u128) >> 64) as u32;
        (q, r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::Rng;

    #[test]
    fn quotient_and_remainder_equal_the_division() {
        let mut rng = Rng::new(17);
        let mut divisors: Vec<u32> = (1..=1100).collect();
        divisors.extend([4096, 4097, 65535, 65536, 1 << 31, (1 << 31) + 1, u32::MAX - 1, u32::MAX]);
        divisors.extend((0..200).map(|_| rng.next_u64() as u32 | 1));
        for d in divisors {
            let f = DivU32::new(d);
            let mut xs =
                vec![0, 1, d - 1, d, d.wrapping_add(1), u32::MAX - 1, u32::MAX, d.wrapping_mul(6).wrapping_sub(1)];
            xs.extend((0..300).map(|_| rng.next_u64() as u32));
            xs.extend((0..300).map(|_| (rng.next_u64() % (7 * d as u64 + 1)) as u32));
            for x in xs {
                assert_eq!(f.div_rem(x), (x / d, x % d), "{x} / {d}");
            }
        }
    }
}
