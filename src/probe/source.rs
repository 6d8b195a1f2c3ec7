//! Lookups into a probe image in its own mapping: the source side of resampling.

use super::mapping::{self, exr_strip};
use super::{CubeMap, Mapping};
use crate::image::Image;
use glam::{Vec2, Vec3, Vec4};
use std::f32::consts::PI;

/// A probe image and its mapping, ready for direction lookups.
#[derive(Clone, Copy)]
pub enum Source<'a> {
    /// Lat-long image.
    LatLong(&'a Image),
    /// Angular map.
    Angular(&'a Image),
    /// Mirror ball.
    Sphere(&'a Image),
    /// OpenEXR strip of six faces.
    Strip(&'a Image),
    /// A cube map.
    Cube(&'a CubeMap),
}

/// Bilinear lookup at continuous pixel position `p` (centres at `i + 0.5`), wrapping in x if
/// `wrap_x`, clamping otherwise. Written without `floor` and integer remainders: this is the
/// inner loop of every conversion.
#[inline(always)]
pub(crate) fn bilinear(img: &Image, p: Vec2, wrap_x: bool) -> Vec3 {
    let (w, h) = (img.width as i64, img.height as i64);
    // p ≥ 0, so x, y ≥ -0.5 and truncating x + 1 is the floor.
    let x = p.x - 0.5;
    let y = p.y - 0.5;
    let xi = (x + 1.0) as i64 - 1;
    let yi = (y + 1.0) as i64 - 1;
    let (fx, fy) = (x - xi as f32, y - yi as f32);
    let (mut x0, mut x1) = (xi, xi + 1);
    if wrap_x {
        if x0 < 0 {
            x0 += w;
        }
        if x0 >= w {
            x0 -= w;
        }
        if x1 >= w {
            x1 -= w;
        }
    } else {
        x0 = x0.clamp(0, w - 1);
        x1 = x1.clamp(0, w - 1);
    }
    let (y0, y1) = (yi.clamp(0, h - 1) as usize, (yi + 1).clamp(0, h - 1) as usize);
    let (x0, x1) = (x0.clamp(0, w - 1) as usize, x1.clamp(0, w - 1) as usize);
    let wi = img.width;
    let px = &img.pixels;
    let top = px[y0 * wi + x0].lerp(px[y0 * wi + x1], fx);
    let bot = px[y1 * wi + x0].lerp(px[y1 * wi + x1], fx);
    top.lerp(bot, fy)
}

/// Bilinear lookup in a disk-shaped map (angular, mirror ball): texels whose centre lies
/// outside the unit disk are not part of the map, so they are left out and the remaining
/// weights renormalised.
fn bilinear_disk(img: &Image, p: Vec2) -> Vec3 {
    let (w, h) = (img.width as i64, img.height as i64);
    let x = p.x - 0.5;
    let y = p.y - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let (x0, y0) = (x0 as i64, y0 as i64);
    let mut acc = Vec3::ZERO;
    let mut wsum = 0.0;
    for (dx, dy, wt) in
        [(0, 0, (1.0 - fx) * (1.0 - fy)), (1, 0, fx * (1.0 - fy)), (0, 1, (1.0 - fx) * fy), (1, 1, fx * fy)]
    {
        let (xi, yi) = (x0 + dx, y0 + dy);
        if xi < 0 || yi < 0 || xi >= w || yi >= h || wt <= 0.0 {
            continue;
        }
        let s = 2.0 * (xi as f32 + 0.5) / w as f32 - 1.0;
        let t = 2.0 * (yi as f32 + 0.5) / h as f32 - 1.0;
        if s * s + t * t > 1.0 {
            continue;
        }
        acc += wt * img.get(xi as usize, yi as usize);
        wsum += wt;
    }
    if wsum > 0.0 {
        acc / wsum
    } else {
        Vec3::ZERO
    }
}

impl Source<'_> {
    /// Bilinearly filtered radiance arriving from direction `d` (unit).
    pub fn lookup(&self, d: Vec3) -> Vec3 {
        match *self {
            Source::LatLong(img) => {
                let uv = mapping::latlong_dir_to_uv_fast(d);
                bilinear(img, uv * Vec2::new(img.width as f32, img.height as f32), true)
            }
            Source::Angular(img) => {
                let uv = mapping::angular_dir_to_uv(d);
                bilinear_disk(img, uv * Vec2::new(img.width as f32, img.height as f32))
            }
            Source::Sphere(img) => {
                let uv = mapping::sphere_dir_to_uv(d);
                bilinear_disk(img, uv * Vec2::new(img.width as f32, img.height as f32))
            }
            Source::Strip(img) => {
                let sof = img.width;
                let p = exr_strip::dir_to_pixel(d, sof);
                // Clamp to the face's own block so faces do not bleed into each other.
                let face = ((p.y / sof as f32) as usize).min(5);
                let local = Vec2::new(p.x, p.y - (face * sof) as f32);
                let block = FaceBlock { img, y0: face * sof, n: sof };
                block.bilinear(local)
            }
            Source::Cube(c) => c.lookup(d),
        }
    }

    /// [`Self::lookup`] of four directions (one coordinate per `Vec4`, a lane per direction):
    /// the lat-long mapping four lanes at a time ([`mapping::x4`]), the texel reads and the
    /// other mappings one lane at a time. Every lane equals `lookup` of its direction bit for
    /// bit.
    #[inline]
    pub(crate) fn lookup4(&self, d: [Vec4; 3]) -> [Vec3; 4] {
        match *self {
            Source::LatLong(img) => {
                let (u, v) = mapping::x4::latlong_dir_to_uv_fast(d);
                let (px, py) = (u * img.width as f32, v * img.height as f32);
                let at = |i: usize| bilinear(img, Vec2::new(px[i], py[i]), true);
                [at(0), at(1), at(2), at(3)]
            }
            _ => std::array::from_fn(|i| self.lookup(Vec3::new(d[0][i], d[1][i], d[2][i]))),
        }
    }

    /// The angular size (radians) of the source's finest texels, to choose supersampling rates.
    pub(crate) fn texel_angle(&self) -> f32 {
        match *self {
            Source::LatLong(img) => PI / img.height as f32,
            Source::Angular(img) => 2.0 * PI / img.width as f32,
            Source::Sphere(img) => 4.0 / img.width as f32,
            Source::Strip(img) => 2.0 / img.width as f32,
            Source::Cube(c) => 2.0 / c.size() as f32,
        }
    }

    /// The mean luminance of the stored texels (unweighted): a scale for "bright" in
    /// adaptive resampling.
    pub fn mean_luminance(&self) -> f32 {
        let px: &[Vec3] = match *self {
            Source::LatLong(i) | Source::Angular(i) | Source::Sphere(i) | Source::Strip(i) => &i.pixels,
            Source::Cube(c) => c.texels(),
        };
        (px.iter().map(|&p| crate::image::luminance(p) as f64).sum::<f64>() / px.len().max(1) as f64) as f32
    }

    /// The mapping of this source.
    pub fn mapping(&self) -> Mapping {
        match self {
            Source::LatLong(_) => Mapping::Latlong,
            Source::Angular(_) => Mapping::Angular,
            Source::Sphere(_) => Mapping::Sphere,
            Source::Strip(_) => Mapping::Strip,
            Source::Cube(_) => Mapping::Cross,
        }
    }
}

struct FaceBlock<'a> {
    img: &'a Image,
    y0: usize,
    n: usize,
}

impl FaceBlock<'_> {
    fn bilinear(&self, p: Vec2) -> Vec3 {
        let n = self.n as i64;
        let x = p.x - 0.5;
        let y = p.y - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let c = |v: i64| v.clamp(0, n - 1) as usize;
        let t = |x: i64, y: i64| self.img.get(c(x), self.y0 + c(y));
        let top = t(x0, y0).lerp(t(x0 + 1, y0), fx);
        let bot = t(x0, y0 + 1).lerp(t(x0 + 1, y0 + 1), fx);
        top.lerp(bot, fy)
    }
}
