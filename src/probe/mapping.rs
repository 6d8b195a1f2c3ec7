//! Every environment-map mapping of the project, in one place: direction ↔ image
//! coordinates and the Jacobians dω/(du dv). The formulas are the project's conventions
//! (`docs/conventions.md`, which match Blender after a glTF import); the tests at the bottom
//! pin them.
//!
//! Directions point from the scene towards the environment, in glTF world space
//! (right-handed, +Y up). Image coordinates `(u, v)` are in [0, 1]², `u` to the right,
//! `v` down, texel `(x, y)` centred at `((x + 0.5) / W, (y + 0.5) / H)`.

use glam::{Vec2, Vec3, Vec4};
use std::f32::consts::PI;

/// Lat-long (equirectangular): `u = 0.5 + atan2(dz, dx) / 2π`, `v = acos(dy) / π`.
/// The image centre is +X, `u = 0.25` is -Z, `u = 0.75` is +Z, the top row is +Y.
#[inline]
#[cfg(test)]
pub(crate) fn latlong_dir_to_uv(d: Vec3) -> Vec2 {
    let u = 0.5 + d.z.atan2(d.x) / (2.0 * PI);
    let v = d.y.clamp(-1.0, 1.0).acos() / PI;
    Vec2::new(u, v)
}

/// `atan2(y, x)` to within 1e-5 rad, by an 11th-order odd minimax polynomial for atan on
/// [0, 1] and the usual octant reductions (about 3× faster than `f32::atan2`).
#[inline]
pub(crate) fn fast_atan2(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let (mn, mx) = (ax.min(ay), ax.max(ay));
    if mx == 0.0 {
        return 0.0;
    }
    let a = mn / mx;
    let s = a * a;
    let mut r = a
        * (0.999_977_26
            + s * (-0.332_623_47 + s * (0.193_543_46 + s * (-0.116_432_87 + s * (0.052_653_32 + s * -0.011_721_2)))));
    if ay > ax {
        r = std::f32::consts::FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// [`latlong_dir_to_uv`] with [`fast_atan2`] for both angles (`acos(y) = atan2(√(1-y²), y)`):
/// the same mapping to within 2e-5 rad, used for resampling lookups.
#[inline]
pub(crate) fn latlong_dir_to_uv_fast(d: Vec3) -> Vec2 {
    let u = 0.5 + fast_atan2(d.z, d.x) / (2.0 * PI);
    let y = d.y.clamp(-1.0, 1.0);
    let v = fast_atan2((1.0 - y * y).max(0.0).sqrt(), y) / PI;
    Vec2::new(u, v)
}

/// Four-lane forms of the mappings that resampling evaluates at every point (`x4` suffix:
/// one coordinate per `Vec4`, a lane per point). Each is the scalar function operation for
/// operation (the same IEEE operations in the same order, selects for the branches), so every
/// lane equals the scalar result bit for bit; the test `four_lane_forms_equal_the_scalar_ones`
/// pins that, so the formulas still live in one place, the scalar functions.
pub mod x4 {
    use super::{Vec4, FACES, PI};

    /// [`super::fast_atan2`] on four lanes.
    #[inline]
    pub(crate) fn fast_atan2(y: Vec4, x: Vec4) -> Vec4 {
        let (ax, ay) = (x.abs(), y.abs());
        let (mn, mx) = (ax.min(ay), ax.max(ay));
        let a = mn / mx;
        let s = a * a;
        let c = Vec4::splat;
        let mut r = a
            * (c(0.999_977_26)
                + s * (c(-0.332_623_47)
                    + s * (c(0.193_543_46) + s * (c(-0.116_432_87) + s * (c(0.052_653_32) + s * c(-0.011_721_2))))));
        r = Vec4::select(ay.cmpgt(ax), c(std::f32::consts::FRAC_PI_2) - r, r);
        r = Vec4::select(x.cmplt(Vec4::ZERO), c(PI) - r, r);
        r = Vec4::select(y.cmplt(Vec4::ZERO), -r, r);
        Vec4::select(mx.cmpeq(Vec4::ZERO), Vec4::ZERO, r)
    }

    /// [`super::latlong_dir_to_uv_fast`] of four directions `(dx, dy, dz)`: `(u, v)`.
    #[inline]
    pub(crate) fn latlong_dir_to_uv_fast([dx, dy, dz]: [Vec4; 3]) -> (Vec4, Vec4) {
        let u = Vec4::splat(0.5) + fast_atan2(dz, dx) / Vec4::splat(2.0 * PI);
        let y = dy.clamp(Vec4::splat(-1.0), Vec4::ONE);
        let v = fast_atan2((Vec4::ONE - y * y).max(Vec4::ZERO).sqrt(), y) / Vec4::splat(PI);
        (u, v)
    }

    /// `cube_face_to_dir(f, a, b).normalize()` ([`super::cube_face_to_dir`]) at four points
    /// of face `f`.
    #[inline]
    pub(crate) fn cube_face_to_unit_dir(f: usize, a: Vec4, b: Vec4) -> [Vec4; 3] {
        let fr = &FACES[f];
        let axis = |k: usize| Vec4::splat(fr.n[k]) + a * Vec4::splat(fr.right[k]) + b * Vec4::splat(fr.down[k]);
        let (x, y, z) = (axis(0), axis(1), axis(2));
        let inv = Vec4::ONE / (x * x + y * y + z * z).sqrt();
        [x * inv, y * inv, z * inv]
    }

    /// [`super::cube_jacobian`] at four points.
    #[inline]
    pub fn cube_jacobian(a: Vec4, b: Vec4) -> Vec4 {
        let q = Vec4::ONE + a * a + b * b;
        Vec4::ONE / (q * q.sqrt())
    }

    /// [`super::rotate_y`] of four directions.
    #[inline]
    pub fn rotate_y([x, y, z]: [Vec4; 3], degrees: f32) -> [Vec4; 3] {
        let (s, c) = degrees.to_radians().sin_cos();
        let (s, c) = (Vec4::splat(s), Vec4::splat(c));
        [x * c + z * s, y, -x * s + z * c]
    }
}

/// Inverse lat-long: `φ = 2π (u - 0.5)`, `θ = π v`, `d = (sin θ cos φ, cos θ, sin θ sin φ)`.
#[inline]
pub fn latlong_uv_to_dir(uv: Vec2) -> Vec3 {
    let phi = 2.0 * PI * (uv.x - 0.5);
    let theta = PI * uv.y;
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    Vec3::new(st * cp, ct, st * sp)
}

/// Lat-long Jacobian `dω / (du dv) = 2π² sin θ`.
#[inline]
pub(crate) fn latlong_jacobian(uv: Vec2) -> f32 {
    2.0 * PI * PI * (PI * uv.y).sin()
}

/// Angular map (Debevec light probe): `α = acos(-dz)`, `(s, t) = (dx, dy)/hypot(dx, dy) · α/π`,
/// `u = (s + 1)/2`, `v = (1 - t)/2`. Centre = -Z (forward), rim = +Z.
#[inline]
pub(crate) fn angular_dir_to_uv(d: Vec3) -> Vec2 {
    let alpha = (-d.z).clamp(-1.0, 1.0).acos();
    let h = (d.x * d.x + d.y * d.y).sqrt();
    let (s, t) = if h > 0.0 {
        let r = alpha / PI;
        (d.x / h * r, d.y / h * r)
    } else if d.z <= 0.0 {
        (0.0, 0.0)
    } else {
        (1.0, 0.0) // straight backwards: any point of the rim
    };
    Vec2::new((s + 1.0) * 0.5, (1.0 - t) * 0.5)
}

/// Inverse angular map; `None` outside the unit disk.
#[inline]
pub fn angular_uv_to_dir(uv: Vec2) -> Option<Vec3> {
    let s = 2.0 * uv.x - 1.0;
    let t = 1.0 - 2.0 * uv.y;
    let r = (s * s + t * t).sqrt();
    if r > 1.0 {
        return None;
    }
    if r == 0.0 {
        return Some(Vec3::NEG_Z);
    }
    let (sa, ca) = (PI * r).sin_cos();
    Some(Vec3::new(s / r * sa, t / r * sa, -ca))
}

/// Angular-map Jacobian `dω/(du dv) = 4 · π sin(π r) / r` (0 outside the disk).
#[inline]
pub(crate) fn angular_jacobian(uv: Vec2) -> f32 {
    let s = 2.0 * uv.x - 1.0;
    let t = 1.0 - 2.0 * uv.y;
    let r = (s * s + t * t).sqrt();
    if r > 1.0 {
        0.0
    } else if r < 1e-6 {
        4.0 * PI * PI
    } else {
        4.0 * PI * (PI * r).sin() / r
    }
}

/// Mirror ball seen along -Z: `(s, t) = (dx, dy) / sqrt(2 (1 + dz))`. Centre = +Z, rim = -Z.
#[inline]
pub(crate) fn sphere_dir_to_uv(d: Vec3) -> Vec2 {
    let k = (2.0 * (1.0 + d.z)).max(0.0).sqrt();
    let (s, t) = if k > 1e-12 { (d.x / k, d.y / k) } else { (1.0, 0.0) };
    Vec2::new((s + 1.0) * 0.5, (1.0 - t) * 0.5)
}

/// Inverse mirror ball: `dz = 1 - 2r²`, `(dx, dy) = (s, t) · 2 sqrt(1 - r²)`; `None` outside the disk.
#[inline]
pub(crate) fn sphere_uv_to_dir(uv: Vec2) -> Option<Vec3> {
    let s = 2.0 * uv.x - 1.0;
    let t = 1.0 - 2.0 * uv.y;
    let r2 = s * s + t * t;
    if r2 > 1.0 {
        return None;
    }
    let k = 2.0 * (1.0 - r2).sqrt();
    Some(Vec3::new(s * k, t * k, 1.0 - 2.0 * r2))
}

/// Mirror-ball Jacobian: the map is equal-area, `dω = 4 ds dt = 16 du dv` inside the disk.
#[inline]
pub(crate) fn sphere_jacobian(uv: Vec2) -> f32 {
    let s = 2.0 * uv.x - 1.0;
    let t = 1.0 - 2.0 * uv.y;
    if s * s + t * t > 1.0 {
        0.0
    } else {
        16.0
    }
}

pub(crate) use crate::cube::cube_dir_to_face;
#[cfg(test)]
pub(crate) use crate::cube::cube_texel_solid_angle;
pub use crate::cube::{cube_face_to_dir, cube_jacobian, face, FaceFrame, FACES};

/// A cross layout: the grid cell `(column, row)` of each face (in [`FACES`] order) and whether
/// it is drawn rotated by 180°.
#[derive(Clone, Copy, Debug)]
pub struct CrossLayout {
    /// Grid columns.
    pub cols: usize,
    /// Grid rows.
    pub rows: usize,
    /// `(column, row, rotated_180)` per face.
    pub cells: [(usize, usize, bool); 6],
}

/// Horizontal cross, 4:3: row 0 `. +Y . .`, row 1 `-X -Z +X +Z`, row 2 `. -Y . .`.
pub const HCROSS: CrossLayout = CrossLayout {
    cols: 4,
    rows: 3,
    cells: [(2, 1, false), (0, 1, false), (1, 0, false), (1, 2, false), (3, 1, false), (1, 1, false)],
};

/// Vertical cross, 3:4: the horizontal cross's first three columns, with +Z below -Y rotated 180°.
pub const VCROSS: CrossLayout = CrossLayout {
    cols: 3,
    rows: 4,
    cells: [(2, 1, false), (0, 1, false), (1, 0, false), (1, 2, false), (1, 3, true), (1, 1, false)],
};

/// The rotation `R_y(θ)` about +Y, counter-clockwise seen from above (+X goes to -Z for +90°):
/// `x' = x cos θ + z sin θ`, `z' = -x sin θ + z cos θ`.
#[inline]
pub fn rotate_y(d: Vec3, degrees: f32) -> Vec3 {
    let (s, c) = degrees.to_radians().sin_cos();
    Vec3::new(d.x * c + d.z * s, d.y, -d.x * s + d.z * c)
}

/// OpenEXR's cube-map face order in its strip: +X, -X, +Y, -Y, +Z, -Z (`ImfEnvmap.h`).
/// OpenEXR's frame is ours rotated: `d_relight = R_y(+90°) d_exr`.
pub mod exr_strip {
    use super::rotate_y;
    use glam::{Vec2, Vec3};

    /// Continuous pixel position (x right, y down, pixel centres at `i + 0.5`) in a strip of
    /// six `sof × sof` faces of the relight direction `d`, following OpenEXR's
    /// `CubeMap::faceAndPixelPosition` and `CubeMap::pixelPosition`.
    pub(crate) fn dir_to_pixel(d: Vec3, sof: usize) -> Vec2 {
        let e = rotate_y(d, -90.0); // relight → OpenEXR frame
        let a = e.abs();
        let s = (sof as f32 - 1.0).max(0.0);
        let (face, px, py) = if a.x >= a.y && a.x >= a.z {
            let m = a.x.max(1e-30);
            (if e.x > 0.0 { 0 } else { 1 }, (e.y / m + 1.0) / 2.0 * s, (e.z / m + 1.0) / 2.0 * s)
        } else if a.y >= a.z {
            (if e.y > 0.0 { 2 } else { 3 }, (e.x / a.y + 1.0) / 2.0 * s, (e.z / a.y + 1.0) / 2.0 * s)
        } else {
            (if e.z > 0.0 { 4 } else { 5 }, (e.x / a.z + 1.0) / 2.0 * s, (e.y / a.z + 1.0) / 2.0 * s)
        };
        let (min_y, max_x, max_y) = ((face * sof) as f32, s, (face * sof) as f32 + s);
        let (x, y) = match face {
            0 => (py, max_y - px),
            1 => (max_x - py, max_y - px),
            2 => (px, max_y - py),
            3 => (px, min_y + py),
            4 => (max_x - px, max_y - py),
            _ => (px, max_y - py),
        };
        Vec2::new(x + 0.5, y + 0.5)
    }

    /// The relight direction of the strip pixel centre `(x, y)` (OpenEXR's `CubeMap::direction`
    /// with the inverse of `pixelPosition`), unnormalised.
    #[cfg(test)]
    pub(crate) fn pixel_to_dir(x: usize, y: usize, sof: usize) -> Vec3 {
        let face = (y / sof).min(5);
        face_point_to_dir(face, x as f32, (y - face * sof) as f32, sof).0
    }

    /// The relight direction (unnormalised) and the Jacobian `dω / dx dy` of the continuous
    /// position `(lx, ly)` inside face `face` of the strip, in OpenEXR pixel positions (pixel
    /// centres at integers, 0 ..= sof - 1 from edge to edge of the face).
    pub(crate) fn face_point_to_dir(face: usize, lx: f32, ly: f32, sof: usize) -> (Vec3, f32) {
        let s = (sof as f32 - 1.0).max(0.0);
        // Invert pixelPosition: position in face (px, py).
        let (px, py) = match face {
            0 => (s - ly, lx),
            1 => (s - ly, s - lx),
            2 => (lx, s - ly),
            3 => (lx, ly),
            4 => (s - lx, s - ly),
            _ => (lx, s - ly),
        };
        let (p, q) = if sof > 1 { (px / s * 2.0 - 1.0, py / s * 2.0 - 1.0) } else { (0.0, 0.0) };
        let jac = if sof > 1 { super::cube_jacobian(p, q) * 4.0 / (s * s) } else { 1.0 };
        let e = match face {
            0 => Vec3::new(1.0, p, q),
            1 => Vec3::new(-1.0, p, q),
            2 => Vec3::new(p, 1.0, q),
            3 => Vec3::new(p, -1.0, q),
            4 => Vec3::new(p, q, 1.0),
            _ => Vec3::new(p, q, -1.0),
        };
        (rotate_y(e, 90.0), jac)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: Vec3) -> bool {
        (a - b).length() < 1e-5
    }

    /// Every four-lane form equals its scalar function bit for bit, on random points and on
    /// the special cases of the branches (axes, zeros of both signs, octant boundaries).
    #[test]
    fn four_lane_forms_equal_the_scalar_ones() {
        let mut rng = crate::sampling::rng::Rng::new(17);
        let special = [0.0f32, -0.0, 1.0, -1.0, 0.5, -0.5, 1e-30, -1e-30, 2.0, -3.0];
        let mut vals: Vec<f32> = special.to_vec();
        vals.extend((0..4000).map(|_| 4.0 * rng.next_f32() - 2.0));
        let lanes = |i: usize| {
            Vec4::new(
                vals[i % vals.len()],
                vals[(i + 1) % vals.len()],
                vals[(i + 3) % vals.len()],
                vals[(i + 7) % vals.len()],
            )
        };
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits() || (a == 0.0 && b == 0.0);
        for i in 0..vals.len() {
            let (y, x) = (lanes(i), lanes(i * 7 + 5));
            let r = x4::fast_atan2(y, x);
            for l in 0..4 {
                assert!(same(r[l], fast_atan2(y[l], x[l])), "atan2({}, {})", y[l], x[l]);
            }
        }
        for f in 0..6 {
            for i in 0..vals.len() {
                let (a, b) =
                    (lanes(i).clamp(Vec4::NEG_ONE, Vec4::ONE), lanes(i * 3 + 1).clamp(Vec4::NEG_ONE, Vec4::ONE));
                let d = x4::cube_face_to_unit_dir(f, a, b);
                let j = x4::cube_jacobian(a, b);
                let rd = x4::rotate_y(d, 37.5);
                let (u, v) = x4::latlong_dir_to_uv_fast(d);
                for l in 0..4 {
                    let ds = cube_face_to_dir(f, a[l], b[l]).normalize();
                    assert_eq!([d[0][l], d[1][l], d[2][l]].map(f32::to_bits), ds.to_array().map(f32::to_bits));
                    assert_eq!(j[l].to_bits(), cube_jacobian(a[l], b[l]).to_bits());
                    let rs = rotate_y(ds, 37.5);
                    assert_eq!([rd[0][l], rd[1][l], rd[2][l]].map(f32::to_bits), rs.to_array().map(f32::to_bits));
                    let uv = latlong_dir_to_uv_fast(ds);
                    assert!(same(u[l], uv.x) && same(v[l], uv.y), "face {f}, {ds}: ({}, {}) vs {uv}", u[l], v[l]);
                }
            }
        }
    }

    #[test]
    fn latlong_pins_conventions() {
        // conventions.md: centre = +X, u = 0.25 = -Z, u = 0.75 = +Z, top row = +Y, seam = -X.
        assert!(close(latlong_uv_to_dir(Vec2::new(0.5, 0.5)), Vec3::X));
        assert!(close(latlong_uv_to_dir(Vec2::new(0.25, 0.5)), Vec3::NEG_Z));
        assert!(close(latlong_uv_to_dir(Vec2::new(0.75, 0.5)), Vec3::Z));
        assert!(close(latlong_uv_to_dir(Vec2::new(0.0, 0.5)), Vec3::NEG_X));
        assert!(close(latlong_uv_to_dir(Vec2::new(0.3, 0.0)), Vec3::Y));
        assert!(close(latlong_uv_to_dir(Vec2::new(0.3, 1.0)), Vec3::NEG_Y));
        assert!((latlong_dir_to_uv(Vec3::NEG_Z) - Vec2::new(0.25, 0.5)).length() < 1e-6);
        assert!((latlong_dir_to_uv(Vec3::Z) - Vec2::new(0.75, 0.5)).length() < 1e-6);
    }

    #[test]
    fn fast_latlong_agrees_with_the_exact_formula() {
        let mut rng = crate::sampling::rng::Rng::new(8);
        let mut worst = 0.0f32;
        for _ in 0..200_000 {
            let d = crate::sampling::warp::uniform_sphere(rng.next_vec2());
            let (e, f) = (latlong_dir_to_uv(d), latlong_dir_to_uv_fast(d));
            let mut du = (e.x - f.x).abs();
            du = du.min(1.0 - du); // the seam
            worst = worst.max(du * 2.0 * PI).max((e.y - f.y).abs() * PI);
        }
        assert!(worst < 2e-5, "fast lat-long differs by {worst} rad");
        for d in [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z] {
            let (e, f) = (latlong_dir_to_uv(d), latlong_dir_to_uv_fast(d));
            assert!((e - f).abs().max_element() < 1e-5 || (e.x - f.x).abs() > 0.99, "{d}: {e} vs {f}");
        }
    }

    #[test]
    fn angular_pins_conventions() {
        assert!(close(angular_uv_to_dir(Vec2::new(0.5, 0.5)).unwrap(), Vec3::NEG_Z));
        // Half-way to the right edge is 90° from forward: +X. Half-way up: +Y.
        assert!(close(angular_uv_to_dir(Vec2::new(0.75, 0.5)).unwrap(), Vec3::X));
        assert!(close(angular_uv_to_dir(Vec2::new(0.5, 0.25)).unwrap(), Vec3::Y));
        assert!(close(angular_uv_to_dir(Vec2::new(1.0, 0.5)).unwrap(), Vec3::Z));
        assert!(angular_uv_to_dir(Vec2::new(0.99, 0.99)).is_none());
    }

    #[test]
    fn sphere_pins_conventions() {
        assert!(close(sphere_uv_to_dir(Vec2::new(0.5, 0.5)).unwrap(), Vec3::Z));
        assert!(close(sphere_uv_to_dir(Vec2::new(1.0, 0.5)).unwrap(), Vec3::NEG_Z));
        // (s, t) = (1/√2, 0) is +X: (dx, dy) / sqrt(2 (1 + 0)).
        let u = (1.0 / 2f32.sqrt() + 1.0) / 2.0;
        assert!(close(sphere_uv_to_dir(Vec2::new(u, 0.5)).unwrap(), Vec3::X));
        assert!(close(sphere_uv_to_dir(Vec2::new(0.5, 1.0 - u)).unwrap(), Vec3::Y));
    }

    #[test]
    fn round_trips() {
        let mut rng = crate::sampling::rng::Rng::new(1);
        for _ in 0..2000 {
            let d = crate::sampling::warp::uniform_sphere(rng.next_vec2());
            assert!(close(latlong_uv_to_dir(latlong_dir_to_uv(d)), d), "{d}");
            if d.z < 0.999 {
                assert!(close(angular_uv_to_dir(angular_dir_to_uv(d)).unwrap(), d), "{d}");
            }
            if d.z > -0.999 {
                assert!((sphere_uv_to_dir(sphere_dir_to_uv(d)).unwrap() - d).length() < 1e-4, "{d}");
            }
            let (f, a, b) = cube_dir_to_face(d);
            assert!(a.abs() <= 1.0 && b.abs() <= 1.0);
            assert!(close(cube_face_to_dir(f, a, b).normalize(), d));
            let p = exr_strip::dir_to_pixel(d, 64);
            let back = exr_strip::pixel_to_dir(p.x as usize, p.y as usize, 64).normalize();
            assert!(back.dot(d) > 0.99, "strip {d} {back}");
        }
    }

    #[test]
    fn cube_faces_pin_conventions() {
        // Side faces: +Y up; right = n × Y. Up face: right +X, down -Z. Down face: right +X, up -Z.
        for f in [face::PX, face::NX, face::PZ, face::NZ] {
            let fr = FACES[f];
            assert_eq!(fr.down, Vec3::NEG_Y);
            assert!(close(fr.right, fr.n.cross(Vec3::Y)));
        }
        assert_eq!((FACES[face::PY].right, FACES[face::PY].down), (Vec3::X, Vec3::NEG_Z));
        assert_eq!((FACES[face::NY].right, -FACES[face::NY].down), (Vec3::X, Vec3::NEG_Z));
        assert_eq!(FACES[face::NZ].right, Vec3::X);
        assert_eq!(FACES[face::PX].right, Vec3::Z);
        assert_eq!(FACES[face::PZ].right, Vec3::NEG_X);
        assert_eq!(FACES[face::NX].right, Vec3::NEG_Z);
    }

    #[test]
    fn cube_solid_angles_sum_to_4pi() {
        for n in [1, 2, 7, 64, 256] {
            let mut sum = 0.0;
            for y in 0..n {
                for x in 0..n {
                    sum += cube_texel_solid_angle(n, x, y);
                }
            }
            let total = 6.0 * sum;
            let rel = (total - 4.0 * std::f64::consts::PI).abs() / (4.0 * std::f64::consts::PI);
            assert!(rel < 1e-6, "n={n}: {total}");
        }
    }

    #[test]
    fn rotation_sign() {
        assert!(close(rotate_y(Vec3::X, 90.0), Vec3::NEG_Z));
        assert!(close(rotate_y(Vec3::NEG_Z, 90.0), Vec3::NEG_X));
    }

    #[test]
    fn exr_strip_faces_follow_openexr() {
        // OpenEXR's +X face (first in the strip) is relight's R_y(90°)(+X) = -Z, and OpenEXR's
        // +Z face (fifth) is relight's +X: the lat-long centre of both conventions.
        let sof = 8;
        let c0 = exr_strip::pixel_to_dir(4, 4, sof).normalize();
        assert!(c0.dot(Vec3::NEG_Z) > 0.95, "{c0}");
        let c4 = exr_strip::pixel_to_dir(4, 4 * sof + 4, sof).normalize();
        assert!(c4.dot(Vec3::X) > 0.95, "{c4}");
        let c2 = exr_strip::pixel_to_dir(4, 2 * sof + 4, sof).normalize();
        assert!(c2.dot(Vec3::Y) > 0.95, "{c2}");
    }
}
