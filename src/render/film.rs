//! The film: each pixel's sum of samples, kept exactly, so that films of disjoint sample
//! ranges or pixel regions add up to the very bits one render of them all would give.
//!
//! Floating-point addition is not associative: `(a + b) + c` and `a + (b + c)` can differ in
//! the last bit, so a pixel summed as one run of samples and the same pixel summed as two
//! shards then added would not agree. The sums are therefore kept in fixed point, as
//! integer counts of 2^-[`FIXED_BITS`] in an `i128` per channel, where addition is exact,
//! associative and commutative (wrapping, so that even an overflow could not depend on the
//! order). Each sample is rounded to the grid once, when it is added; the grid is fine enough
//! that this never shows: a channel value of at least 2^-17 (7.6e-6, far below what an f32
//! image or a display resolves next to any visible value) is on the grid already and is
//! added exactly, and a smaller one moves by under 4.6e-13. Values are clamped to
//! ±[`MAX_SAMPLE`] (radiance 1.8e16; a probe's texels are capped at 1e20 and real ones stay
//! below 1e10), which, with at most 2^32 samples, keeps every sum within an `i128`.

use super::aov::Layout;
use crate::image::Image;
use glam::{DVec3, Vec3};

/// Fractional bits of the fixed-point sums: the grid is 2^-40 (9.1e-13).
pub const FIXED_BITS: i32 = 40;

/// The largest sample channel value kept: 2^54. With up to 2^32 samples a sum stays under
/// 2^(54 + 32 + 40) = 2^126 grid steps, inside an `i128`.
pub const MAX_SAMPLE: f64 = (1u64 << 54) as f64;

/// One pixel's sum of samples: per channel, a count of 2^-[`FIXED_BITS`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FixedRgb(pub [i128; 3]);

/// `x` on the fixed-point grid, rounded to nearest (ties to even), clamped to
/// ±[`MAX_SAMPLE`].
#[inline]
fn to_fixed(x: f64) -> i128 {
    const SCALE: f64 = (1u64 << FIXED_BITS) as f64;
    // 1.5 · 2^52: adding it to a value under 2^51 in magnitude leaves a number whose unit in
    // the last place is 1, so the addition rounds to an integer (IEEE round-to-nearest-even)
    // and subtracting it gives that integer exactly, without a call to `round`.
    const ROUND: f64 = 6_755_399_441_055_744.0;
    let y = (x.clamp(-MAX_SAMPLE, MAX_SAMPLE)) * SCALE;
    if y.abs() < (1u64 << 51) as f64 {
        ((y + ROUND) - ROUND) as i64 as i128
    } else {
        // At 2^51 and above every f64 is an integer already: the cast is exact.
        y as i128
    }
}

impl FixedRgb {
    /// Adds one sample.
    #[inline]
    pub fn add(&mut self, v: Vec3) {
        self.add_f64(v.as_dvec3());
    }

    /// Adds one sample given in f64 (a photon's splat, already divided by the photon count).
    #[inline]
    pub fn add_f64(&mut self, v: DVec3) {
        for (s, c) in self.0.iter_mut().zip(v.to_array()) {
            *s = s.wrapping_add(to_fixed(c));
        }
    }

    /// Adds another pixel's sum: exact, in any order.
    #[inline]
    pub fn merge(&mut self, o: &FixedRgb) {
        for (s, c) in self.0.iter_mut().zip(o.0) {
            *s = s.wrapping_add(c);
        }
    }

    /// The sum as f64 (rounded once, to nearest).
    pub fn to_dvec3(self) -> DVec3 {
        let inv = (-FIXED_BITS as f64).exp2();
        DVec3::new(self.0[0] as f64 * inv, self.0[1] as f64 * inv, self.0[2] as f64 * inv)
    }

    /// Whether the sum is one a film of at most 2^32 samples of at most [`MAX_SAMPLE`] each
    /// can hold (a damaged or edited file may hold others).
    pub fn is_plausible(self) -> bool {
        self.0.iter().all(|c| c.unsigned_abs() <= 1u128 << 126)
    }
}

/// A rectangle of pixels `[x0, x1) × [y0, y1)`, as pbrt-v4's `--pixelbounds`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Region {
    /// First column.
    pub x0: usize,
    /// First row.
    pub y0: usize,
    /// One past the last column.
    pub x1: usize,
    /// One past the last row.
    pub y1: usize,
}

impl Region {
    /// The whole of a `width × height` image.
    pub fn full(width: usize, height: usize) -> Region {
        Region { x0: 0, y0: 0, x1: width, y1: height }
    }
    /// Columns.
    pub fn width(&self) -> usize {
        self.x1 - self.x0
    }
    /// Rows.
    pub fn height(&self) -> usize {
        self.y1 - self.y0
    }
    /// Pixels.
    pub fn area(&self) -> usize {
        self.width() * self.height()
    }
    /// Whether the region holds a pixel and lies inside a `width × height` image.
    pub fn is_inside(&self, width: usize, height: usize) -> bool {
        self.x0 < self.x1 && self.y0 < self.y1 && self.x1 <= width && self.y1 <= height
    }
    /// Whether the two share a pixel.
    pub fn overlaps(&self, o: &Region) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
    /// The index in this region's row-major pixels of image pixel `(x, y)`, if inside.
    #[inline]
    pub fn index(&self, x: usize, y: usize) -> Option<usize> {
        (x >= self.x0 && x < self.x1 && y >= self.y0 && y < self.y1)
            .then(|| (y - self.y0) * self.width() + (x - self.x0))
    }
}

impl std::fmt::Display for Region {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x0, self.y0, self.x1, self.y1)
    }
}

/// Accumulated sums per pixel of a region of the image.
#[derive(Clone, Debug)]
pub struct Film {
    /// Width of the whole image.
    pub width: usize,
    /// Height of the whole image.
    pub height: usize,
    /// The pixels this film holds (the whole image unless a region was asked for).
    pub region: Region,
    /// Sum of samples per pixel of the region, row by row: [`Layout::stride`] layers per
    /// pixel, the beauty first ([`super::aov`]).
    pub sum: Vec<FixedRgb>,
    /// The layers each pixel holds.
    pub layout: Layout,
    /// The light-path passes among them (their layers are the last [`Layout::light`]).
    pub light: std::sync::Arc<super::aov::LightSet>,
    /// Samples taken per pixel.
    pub spp: u32,
    /// Index of the first sample this film holds: its samples are
    /// `[first_sample, first_sample + spp)` of every pixel.
    pub first_sample: u32,
}

impl Film {
    /// An empty film of the whole image.
    pub fn new(width: usize, height: usize) -> Film {
        Film::starting_at(width, height, 0)
    }

    /// An empty film of the whole image whose samples start at index `first_sample`.
    pub fn starting_at(width: usize, height: usize, first_sample: u32) -> Film {
        Film::of_region(width, height, Region::full(width, height), first_sample)
    }

    /// An empty film of `region` of a `width × height` image, from sample `first_sample`.
    pub fn of_region(width: usize, height: usize, region: Region, first_sample: u32) -> Film {
        let sum = vec![FixedRgb::default(); region.area()];
        Film { width, height, region, sum, layout: Layout::BEAUTY, light: Default::default(), spp: 0, first_sample }
    }

    /// The film with the layers of `layout`, empty.
    pub fn with_layout(self, layout: Layout) -> Film {
        let sum = vec![FixedRgb::default(); self.region.area() * layout.stride()];
        Film { sum, layout, ..self }
    }

    /// The film with the data layers of `layout` and the light-path passes of `light`, empty.
    pub fn with_passes(self, layout: Layout, light: super::aov::LightSet) -> Film {
        let film = self.with_layout(layout.with_light(light.lpes.len()));
        Film { light: std::sync::Arc::new(light), ..film }
    }

    /// The mean image of the region: the beauty.
    pub fn image(&self) -> Image {
        let inv = 1.0 / self.spp.max(1) as f64;
        Image {
            width: self.region.width(),
            height: self.region.height(),
            pixels: self.sum.iter().step_by(self.layout.stride()).map(|s| (s.to_dvec3() * inv).as_vec3()).collect(),
        }
    }

    /// The means of the data passes, and the beauty's alpha if it has one.
    pub fn passes(&self) -> super::aov::Passes {
        super::aov::pass_images(&self.sum, self.layout, self.spp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::Rng;

    /// Sums of the same samples agree to the bit however they are grouped and ordered, for
    /// values across the whole range a render makes (1e-12 to 1e9, and zero).
    #[test]
    fn sums_do_not_depend_on_grouping_or_order() {
        let mut rng = Rng::new(7);
        let samples: Vec<Vec3> = (0..997)
            .map(|_| {
                let e = rng.next_f32() * 21.0 - 12.0;
                Vec3::new(10f32.powf(e), rng.next_f32(), if rng.next_f32() < 0.2 { 0.0 } else { 3e9 })
            })
            .collect();
        let mut whole = FixedRgb::default();
        samples.iter().for_each(|&s| whole.add(s));
        for parts in [2usize, 3, 7] {
            let mut shards = vec![FixedRgb::default(); parts];
            for (i, &s) in samples.iter().enumerate() {
                shards[i * parts / samples.len()].add(s);
            }
            let mut merged = FixedRgb::default();
            for k in (0..parts).rev() {
                merged.merge(&shards[k]);
            }
            assert_eq!(merged, whole, "{parts} shards");
        }
        let mut backwards = FixedRgb::default();
        samples.iter().rev().for_each(|&s| backwards.add(s));
        assert_eq!(backwards, whole);
    }

    /// The grid's error: exact from 2^-17 up; under half a step (4.6e-13) below; clamped at
    /// 2^54.
    #[test]
    fn samples_land_on_the_grid_as_documented() {
        for x in [2f64.powi(-17), 0.18f32 as f64, 1.0, 12345.678f32 as f64, 2f64.powi(50), -3.5] {
            assert_eq!(to_fixed(x) as f64 * 2f64.powi(-FIXED_BITS), x, "{x}");
        }
        for x in [1e-12, 3.3e-9, 1e-15] {
            let back = to_fixed(x) as f64 * 2f64.powi(-FIXED_BITS);
            assert!((back - x).abs() <= 2f64.powi(-FIXED_BITS - 1), "{x} -> {back}");
        }
        assert_eq!(to_fixed(1e300), to_fixed(MAX_SAMPLE));
        assert_eq!(to_fixed(-1e300), -to_fixed(MAX_SAMPLE));
        // Ties round to even, like IEEE arithmetic.
        assert_eq!(to_fixed(2.5 * 2f64.powi(-FIXED_BITS)), 2);
        assert_eq!(to_fixed(3.5 * 2f64.powi(-FIXED_BITS)), 4);
        // 2^32 samples at the clamp fit.
        let big = FixedRgb([to_fixed(MAX_SAMPLE) * (1i128 << 32); 3]);
        assert!(big.is_plausible());
    }
}
