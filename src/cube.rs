//! Cube-map geometry, the one place for it: the face frames, direction ↔ face coordinates,
//! the texel a face coordinate falls in, and the solid-angle element. Used by the probe
//! module (cube maps, layouts, resampling), the environment light (texel pdfs) and the
//! sampling tests; it depends on nothing but glam.
//!
//! Face coordinates `(a, b) ∈ [-1, 1]²` run along image-right and image-down of the face as it
//! is drawn on disk, seen from inside the cube (`docs/conventions.md`).

use glam::Vec3;

/// One cube face: outward axis `n`, and the world directions of image-right and image-down
/// as the face is drawn on disk (seen from inside the cube).
#[derive(Clone, Copy, Debug)]
pub struct FaceFrame {
    /// Outward axis of the face.
    pub n: Vec3,
    /// World direction of increasing image x.
    pub right: Vec3,
    /// World direction of increasing image y.
    pub down: Vec3,
    /// File-name suffix of the face (`px`, `nx`, ...).
    pub suffix: &'static str,
}

/// The one table of cube face frames, in face order +X, -X, +Y, -Y, +Z, -Z. Side faces have
/// +Y up and image-right `n × (+Y)`; +Y has right +X and down -Z; -Y has right +X and down +Z.
pub const FACES: [FaceFrame; 6] = [
    FaceFrame { n: Vec3::X, right: Vec3::Z, down: Vec3::NEG_Y, suffix: "px" },
    FaceFrame { n: Vec3::NEG_X, right: Vec3::NEG_Z, down: Vec3::NEG_Y, suffix: "nx" },
    FaceFrame { n: Vec3::Y, right: Vec3::X, down: Vec3::NEG_Z, suffix: "py" },
    FaceFrame { n: Vec3::NEG_Y, right: Vec3::X, down: Vec3::Z, suffix: "ny" },
    FaceFrame { n: Vec3::Z, right: Vec3::NEG_X, down: Vec3::NEG_Y, suffix: "pz" },
    FaceFrame { n: Vec3::NEG_Z, right: Vec3::X, down: Vec3::NEG_Y, suffix: "nz" },
];

/// Face index of +X, -X, +Y, -Y, +Z, -Z in [`FACES`].
pub mod face {
    /// +X
    pub const PX: usize = 0;
    /// -X
    pub const NX: usize = 1;
    /// +Y
    pub const PY: usize = 2;
    /// -Y
    pub const NY: usize = 3;
    /// +Z
    pub const PZ: usize = 4;
    /// -Z
    pub const NZ: usize = 5;
}

/// Face and face coordinates `(a, b)` in [-1, 1]² (a = image-right, b = image-down) of a direction.
#[inline]
pub(crate) fn cube_dir_to_face(d: Vec3) -> (usize, f32, f32) {
    let a = d.abs();
    let f = if a.x >= a.y && a.x >= a.z {
        if d.x >= 0.0 {
            face::PX
        } else {
            face::NX
        }
    } else if a.y >= a.z {
        if d.y >= 0.0 {
            face::PY
        } else {
            face::NY
        }
    } else if d.z >= 0.0 {
        face::PZ
    } else {
        face::NZ
    };
    let fr = &FACES[f];
    let m = d.dot(fr.n);
    if m <= 0.0 {
        return (face::PX, 0.0, 0.0); // zero vector
    }
    (f, d.dot(fr.right) / m, d.dot(fr.down) / m)
}

/// The (unnormalised) direction of face coordinates `(a, b)` on face `f`: `n + a·right + b·down`.
#[inline]
pub fn cube_face_to_dir(f: usize, a: f32, b: f32) -> Vec3 {
    let fr = &FACES[f];
    fr.n + a * fr.right + b * fr.down
}

/// Cube-face Jacobian in face coordinates: `dω = da db / (1 + a² + b²)^{3/2}`.
#[inline]
pub fn cube_jacobian(a: f32, b: f32) -> f32 {
    let q = 1.0 + a * a + b * b;
    1.0 / (q * q.sqrt())
}

/// Exact solid angle of texel `(x, y)` of an `n × n` face:
/// `F(a1,b1) - F(a0,b1) - F(a1,b0) + F(a0,b0)` with `F(a, b) = atan2(a b, sqrt(a² + b² + 1))`.
#[cfg(test)]
pub(crate) fn cube_texel_solid_angle(n: usize, x: usize, y: usize) -> f64 {
    let f = |a: f64, b: f64| (a * b).atan2((a * a + b * b + 1.0).sqrt());
    let c = |i: usize| 2.0 * i as f64 / n as f64 - 1.0;
    let (a0, a1, b0, b1) = (c(x), c(x + 1), c(y), c(y + 1));
    f(a1, b1) - f(a0, b1) - f(a1, b0) + f(a0, b0)
}

/// The texel row or column that face coordinate `a ∈ [-1, 1]` falls in on a face of `n`
/// texels per edge (the last one for `a = 1`).
#[inline(always)]
pub(crate) fn texel_coord(a: f32, n: usize) -> usize {
    (((a + 1.0) * 0.5 * n as f32) as usize).min(n - 1)
}

/// The factor that turns a texel's probability into a solid-angle density at face coordinates
/// `(a, b)` of a face of `n` texels per edge: the texel's area in face coordinates is `4/n²`, so
/// `pdf = pmf · (n²/4) · (1 + a² + b²)^{3/2}`, the inverse of [`cube_jacobian`] (pbrt-v4
/// §12.5.3).
#[inline(always)]
pub(crate) fn texel_pdf_factor(n: f32, a: f32, b: f32) -> f32 {
    let q = 1.0 + a * a + b * b;
    0.25 * n * n * q * q.sqrt()
}

/// [`cube_jacobian`] in f64, for tests that integrate over cube cells.
#[inline]
pub(crate) fn cube_jacobian_f64(a: f64, b: f64) -> f64 {
    let q = 1.0 + a * a + b * b;
    1.0 / (q * q.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texel_solid_angles_match_the_jacobian() {
        // (That the 6n² texels sum to 4π is pinned with the mappings, `probe::mapping`.) At a texel's centre the Jacobian times its face area approximates its solid angle,
        // to second order in the texel size (0.2% at n = 64).
        let n = 64;
        for (x, y) in [(0, 0), (10, 40), (31, 32), (63, 5)] {
            let c = |i: usize| 2.0 * (i as f64 + 0.5) / n as f64 - 1.0;
            let approx = cube_jacobian_f64(c(x), c(y)) * 4.0 / (n * n) as f64;
            let exact = cube_texel_solid_angle(n, x, y);
            assert!((approx / exact - 1.0).abs() < 2e-3, "({x}, {y}): {approx} vs {exact}");
            let f32_factor = texel_pdf_factor(n as f32, c(x) as f32, c(y) as f32) as f64;
            assert!((f32_factor * approx - 1.0).abs() < 1e-5);
        }
    }

    #[test]
    fn directions_round_trip_through_face_coordinates_and_texels() {
        for f in 0..6 {
            for (a, b) in [(-0.9f32, 0.3f32), (0.0, 0.0), (0.7, -0.99)] {
                let (g, a2, b2) = cube_dir_to_face(cube_face_to_dir(f, a, b).normalize() * 3.0);
                assert_eq!(g, f);
                assert!((a2 - a).abs() < 1e-6 && (b2 - b).abs() < 1e-6);
            }
        }
        assert_eq!(texel_coord(-1.0, 8), 0);
        assert_eq!(texel_coord(1.0, 8), 7);
        assert_eq!(texel_coord(-0.75 + 1e-6, 8), 1);
        assert_eq!(texel_coord(-0.75 - 1e-6, 8), 0);
    }
}
