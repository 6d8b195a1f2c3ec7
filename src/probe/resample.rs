//! Area-correct resampling. Every output texel is the solid-angle-weighted average of the
//! bilinearly reconstructed source over the texel's footprint, estimated with a K × K
//! stratified grid of points inside the texel, each weighted by the output mapping's Jacobian
//! dω/(du dv) at that point (in the spirit of pbrt-v4's `imgtool makeequiarea`). K grows with
//! the ratio of output to source texel size, so a small sun is always hit by several points
//! and a down-sampled probe keeps its power.

use super::mapping::{self, cube_face_to_dir, cube_jacobian, exr_strip, rotate_y, x4};
use super::source::Source;
use super::{CubeMap, Mapping};
use crate::image::Image;
use glam::{Vec2, Vec3, Vec4};
use rayon::prelude::*;
use std::f32::consts::PI;

/// Points per axis inside one output texel: about 1.5 per source texel across the output
/// texel, at least 2, at most 32, and at most 2^28 lookups in all.
pub(crate) fn supersampling(dst_angle: f32, src_angle: f32, dst_texels: usize) -> usize {
    let k = (1.5 * dst_angle / src_angle).ceil().clamp(2.0, 32.0) as usize;
    let budget = ((1usize << 28) / dst_texels.max(1)) as f64;
    k.min(budget.sqrt().floor().max(1.0) as usize).max(1)
}

/// Estimates `∫ L w / ∫ w` over one output texel with a `k × k` grid of points, four at a
/// time: `points(fx, fy, n)` gives the radiance and weight at the offsets `(fx[i], fy[i])` ∈
/// [0, 1]² inside the texel for `i < n` (or `None` outside the map; lanes `n..4` are padding
/// and ignored). The points are visited row by row and summed in that order whatever the
/// batching, so four-wide and one-by-one evaluation ([`one_by_one`]) give the same bits.
///
/// A texel whose samples or corners disagree strongly (an edge or a small sun: max luminance
/// above 1.25 times the minimum plus `floor`, 5% of the probe's mean luminance, so that faint
/// texture does not trigger it) is integrated again with
/// `2k × 2k` points; and if the two estimates' luminances differ by more than 2% plus a fifth
/// of `floor`, a third time with `4k × 4k` (at most 64): the adaptive-quadrature rule, under
/// which a textured texel (whose estimates agree) stops at `2k` and a sun's texel does not.
/// The corners matter: the bilinear footprint of even a one-texel sun is wider than the
/// largest gap between the grid points and the corners, so no bright feature can hide inside a
/// texel whose points all miss (or all hit) it.
///
/// Against the one-step rule (straight to `4k`), on the forest probe (1024×512 to 6×256²,
/// where 43% of the texels show contrast): 0.44× the time on one core, with a texel-wise
/// relative RMS error of 0.0066 against 0.0057 (both against 16×16 points everywhere) and the
/// power within 0.02%. `cargo bench --bench probe` prints the same accuracy figures for its
/// probes.
#[inline]
fn integrate(k: usize, corners: [f32; 4], floor: f32, points: impl Fn([f32; 4], [f32; 4], usize) -> Points4) -> Vec3 {
    let run = |k: usize, detect: bool| {
        let mut acc = Vec3::ZERO;
        let mut wsum = 0.0;
        let (mut lo, mut hi) = (f32::INFINITY, 0.0f32);
        let total = k * k;
        let mut first = 0;
        while first < total {
            let n = (total - first).min(4);
            let (mut fx, mut fy) = ([0.5f32; 4], [0.5f32; 4]);
            for l in 0..n {
                let (i, j) = ((first + l) % k, (first + l) / k);
                fx[l] = (i as f32 + 0.5) / k as f32;
                fy[l] = (j as f32 + 0.5) / k as f32;
            }
            for &(l, w) in points(fx, fy, n)[..n].iter().flatten() {
                acc += w * l;
                wsum += w;
                let y = crate::image::luminance(l);
                lo = lo.min(y);
                hi = hi.max(y);
            }
            first += n;
        }
        if detect {
            // Corners outside the map are NaN and ignored by min/max.
            for y in corners {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
        (if wsum > 0.0 { acc / wsum } else { Vec3::ZERO }, hi > 1.25 * lo + floor)
    };
    let (v, contrast) = run(k, true);
    if !contrast || k >= 64 {
        return v;
    }
    let v2 = run((2 * k).min(64), false).0;
    let (l1, l2) = (crate::image::luminance(v), crate::image::luminance(v2));
    if 2 * k >= 64 || (l2 - l1).abs() <= 0.02 * l2 + 0.2 * floor {
        v2
    } else {
        run((4 * k).min(64), false).0
    }
}

/// Radiance and weight of up to four points (see [`integrate`]).
type Points4 = [Option<(Vec3, f32)>; 4];

/// [`integrate`]'s four-point interface over a one-point function, called for the `n` points
/// only.
#[inline(always)]
fn one_by_one(point: impl Fn(f32, f32) -> Option<(Vec3, f32)>) -> impl Fn([f32; 4], [f32; 4], usize) -> Points4 {
    move |fx, fy, n| std::array::from_fn(|i| if i < n { point(fx[i], fy[i]) } else { None })
}

/// Luminance at the `(w + 1) × (h + 1)` texel corners of a grid, computed once and shared by
/// the four texels that meet there (NaN outside the map).
fn corner_grid(w: usize, h: usize, at: impl Fn(usize, usize) -> Option<Vec3> + Sync) -> Vec<f32> {
    (0..(w + 1) * (h + 1))
        .into_par_iter()
        .map(|i| at(i % (w + 1), i / (w + 1)).map_or(f32::NAN, crate::image::luminance))
        .collect()
}

#[inline]
fn corners_of(grid: &[f32], w: usize, x: usize, y: usize) -> [f32; 4] {
    let r = w + 1;
    [grid[y * r + x], grid[y * r + x + 1], grid[(y + 1) * r + x], grid[(y + 1) * r + x + 1]]
}

/// Resamples any source to a cube map of face size `n`, rotated by `rotate_y_deg` about +Y
/// (the environment turns counter-clockwise seen from above).
pub fn to_cube(src: &Source, n: usize, rotate_y_deg: f32) -> CubeMap {
    to_cube_with(src, n, rotate_y_deg, true)
}

/// [`to_cube`], with the texels' points evaluated four at a time ([`mapping::x4`],
/// [`Source::lookup4`]) or one by one: the same bits either way (test
/// `four_wide_resampling_gives_the_same_cube`); four at a time is the faster.
fn to_cube_with(src: &Source, n: usize, rotate_y_deg: f32, four_wide: bool) -> CubeMap {
    let k = supersampling(2.0 / n as f32, src.texel_angle(), 6 * n * n);
    let floor = 0.05 * src.mean_luminance() + 1e-6;
    let inv = -rotate_y_deg;
    let look = |f: usize, a: f32, b: f32| {
        let d = cube_face_to_dir(f, a, b).normalize();
        src.lookup(if inv != 0.0 { rotate_y(d, inv) } else { d })
    };
    let look4 = |f: usize, a: Vec4, b: Vec4| {
        let d = x4::cube_face_to_unit_dir(f, a, b);
        src.lookup4(if inv != 0.0 { x4::rotate_y(d, inv) } else { d })
    };
    let nf = Vec4::splat(n as f32);
    let grids: Vec<Vec<f32>> = (0..6)
        .map(|f| {
            if four_wide {
                // Four corners of a row at a time (the last group padded with repeats).
                let r = n + 1;
                let mut g = vec![0f32; r * r];
                g.par_chunks_mut(r).enumerate().for_each(|(j, row)| {
                    let b = Vec4::splat(2.0 * j as f32 / n as f32 - 1.0);
                    for i0 in (0..r).step_by(4) {
                        let lane = |l: usize| (i0 + l).min(n) as f32;
                        let a = Vec4::splat(2.0) * Vec4::new(lane(0), lane(1), lane(2), lane(3)) / nf - Vec4::ONE;
                        for (out, v) in row[i0..].iter_mut().zip(look4(f, a, b)) {
                            *out = crate::image::luminance(v);
                        }
                    }
                });
                g
            } else {
                corner_grid(n, n, |i, j| {
                    Some(look(f, 2.0 * i as f32 / n as f32 - 1.0, 2.0 * j as f32 / n as f32 - 1.0))
                })
            }
        })
        .collect();
    CubeMap::from_fn(n, |f, x, y| {
        let corners = corners_of(&grids[f], n, x, y);
        if four_wide {
            integrate(k, corners, floor, |fx, fy, _| {
                let a = Vec4::splat(2.0) * (Vec4::splat(x as f32) + Vec4::from_array(fx)) / nf - Vec4::ONE;
                let b = Vec4::splat(2.0) * (Vec4::splat(y as f32) + Vec4::from_array(fy)) / nf - Vec4::ONE;
                let (l, w) = (look4(f, a, b), x4::cube_jacobian(a, b));
                std::array::from_fn(|i| Some((l[i], w[i])))
            })
        } else {
            integrate(
                k,
                corners,
                floor,
                one_by_one(|fx, fy| {
                    let a = 2.0 * (x as f32 + fx) / n as f32 - 1.0;
                    let b = 2.0 * (y as f32 + fy) / n as f32 - 1.0;
                    Some((look(f, a, b), cube_jacobian(a, b)))
                }),
            )
        }
    })
}

/// The direction and Jacobian `dω/(du dv)` of the point `uv` of a lat-long, angular or
/// mirror-ball image; `None` outside the map.
fn uv_to_dir(m: Mapping, uv: Vec2) -> Option<(Vec3, f32)> {
    match m {
        Mapping::Latlong => Some((mapping::latlong_uv_to_dir(uv), mapping::latlong_jacobian(uv))),
        Mapping::Angular => mapping::angular_uv_to_dir(uv).map(|d| (d, mapping::angular_jacobian(uv))),
        Mapping::Sphere => mapping::sphere_uv_to_dir(uv).map(|d| (d, mapping::sphere_jacobian(uv))),
        _ => None,
    }
}

/// Renders a cube map into a lat-long, angular or mirror-ball image of `w × h`, rotated by
/// `rotate_y_deg`. Texels outside the disk of angular and mirror-ball maps are black; a texel
/// straddling the rim averages over its part inside the disk.
pub fn cube_to_image(cube: &CubeMap, m: Mapping, w: usize, h: usize, rotate_y_deg: f32) -> Image {
    let dst_angle = match m {
        Mapping::Latlong => PI / h as f32,
        Mapping::Angular => 2.0 * PI / w as f32,
        _ => 4.0 / w as f32,
    };
    let k = supersampling(dst_angle, 2.0 / cube.size() as f32, w * h);
    let floor = 0.05 * Source::Cube(cube).mean_luminance() + 1e-6;
    let inv = -rotate_y_deg;
    let look =
        |uv: Vec2| uv_to_dir(m, uv).map(|(d, jac)| (cube.lookup(if inv != 0.0 { rotate_y(d, inv) } else { d }), jac));
    let grid = corner_grid(w, h, |i, j| look(Vec2::new(i as f32 / w as f32, j as f32 / h as f32)).map(|v| v.0));
    let mut img = Image::new(w, h);
    img.pixels.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            *out = integrate(
                k,
                corners_of(&grid, w, x, y),
                floor,
                one_by_one(|fx, fy| look(Vec2::new((x as f32 + fx) / w as f32, (y as f32 + fy) / h as f32))),
            );
        }
    });
    img
}

/// Renders a cube map into an OpenEXR strip with face size `sof`, in OpenEXR's own pixel
/// positions (face pixel centres run from edge to edge of the face). Each pixel averages the
/// cube over its footprint `[x - ½, x + ½]²` in those positions, clipped to the face (the
/// part that a bilinear reader attributes to it), weighted by the gnomonic Jacobian.
pub fn cube_to_strip(cube: &CubeMap, sof: usize, rotate_y_deg: f32) -> Image {
    let k = supersampling(2.0 / sof as f32, 2.0 / cube.size() as f32, 6 * sof * sof);
    let floor = 0.05 * Source::Cube(cube).mean_luminance() + 1e-6;
    let inv = -rotate_y_deg;
    let top = (sof as f32 - 1.0).max(0.0);
    let mut img = Image::new(sof, 6 * sof);
    img.pixels.par_chunks_mut(sof).enumerate().for_each(|(y, row)| {
        let face = (y / sof).min(5);
        let ly = (y - face * sof) as f32;
        let (y0, y1) = ((ly - 0.5).max(0.0), (ly + 0.5).min(top));
        for (x, out) in row.iter_mut().enumerate() {
            let lx = x as f32;
            let (x0, x1) = ((lx - 0.5).max(0.0), (lx + 0.5).min(top));
            let point = |fx: f32, fy: f32| {
                let (d, jac) = exr_strip::face_point_to_dir(face, x0 + fx * (x1 - x0), y0 + fy * (y1 - y0), sof);
                let d = d.normalize();
                Some((cube.lookup(if inv != 0.0 { rotate_y(d, inv) } else { d }), jac))
            };
            let corners = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)]
                .map(|(fx, fy)| point(fx, fy).map_or(f32::NAN, |(l, _)| crate::image::luminance(l)));
            *out = integrate(k, corners, floor, one_by_one(point));
        }
    });
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    /// Runs [`integrate`] at `k = 2` on `l(fx, fy)` with unit weights and its true corners;
    /// returns the estimate's luminance and the number of points it looked up.
    fn run(l: impl Fn(f32, f32) -> f32) -> (f32, usize) {
        let calls = Cell::new(0);
        let corners = [l(0.0, 0.0), l(1.0, 0.0), l(0.0, 1.0), l(1.0, 1.0)];
        let v = integrate(
            2,
            corners,
            0.05,
            one_by_one(|fx, fy| {
                calls.set(calls.get() + 1);
                Some((Vec3::splat(l(fx, fy)), 1.0))
            }),
        );
        (crate::image::luminance(v), calls.get())
    }

    /// The four-wide path of `to_cube` gives the cube of the one-by-one path bit for bit, on
    /// a lat-long with texture, a sun (refined to the finest level) and a rotation.
    #[test]
    fn four_wide_resampling_gives_the_same_cube() {
        let (w, h) = (64, 32);
        let mut img = Image::new(w, h);
        let mut rng = crate::sampling::rng::Rng::new(3);
        for p in img.pixels.iter_mut() {
            *p = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 0.5;
        }
        img.pixels[10 * w + 40] = Vec3::splat(5000.0);
        let src = Source::LatLong(&img);
        for rot in [0.0, 30.0] {
            let a = to_cube_with(&src, 16, rot, true);
            let b = to_cube_with(&src, 16, rot, false);
            assert!(
                a.texels()
                    .iter()
                    .zip(b.texels())
                    .all(|(p, q)| p.to_array().map(f32::to_bits) == q.to_array().map(f32::to_bits)),
                "rotation {rot}"
            );
        }
    }

    #[test]
    fn refinement_stops_where_the_estimates_agree() {
        // Flat: no contrast, 2×2 points.
        let (v, n) = run(|_, _| 3.0);
        assert_eq!(n, 4);
        assert!((v - 3.0).abs() < 1e-5);
        // A strong linear ramp: contrast, but the midpoint rule is exact for it at 2×2 and
        // 4×4, so the estimates agree and it stops at the second level (4 + 16 points).
        let (v, n) = run(|fx, fy| 1.0 + 10.0 * fx + 4.0 * fy);
        assert_eq!(n, 20);
        assert!((v - 8.0).abs() < 1e-4, "{v}");
        // A small sun (radiance 1000 on a disk of radius 0.06 about (0.4, 0.4), area 0.0113)
        // that the 2×2 grid misses, with a corner brightened by its bilinear footprint (the
        // contrast that starts refinement): one of the 4×4 points hits it, so that estimate
        // (63) disagrees with the 2×2 one (1) and the 8×8 level runs too (4 + 16 + 64 points),
        // where one point of 64 hits: 1 + 999/64 = 16.6 against the exact 12.3.
        let sun = |fx: f32, fy: f32| {
            let d2 = (fx - 0.4).powi(2) + (fy - 0.4).powi(2);
            let corner = if fx == 1.0 && fy == 1.0 { 20.0 } else { 0.0 };
            if d2 < 0.06 * 0.06 {
                1000.0
            } else {
                1.0 + corner
            }
        };
        let (v, n) = run(sun);
        assert_eq!(n, 84);
        assert!((v - 16.6).abs() < 0.1, "{v}");
    }
}
