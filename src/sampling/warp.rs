//! Warps from the unit square to directions, each with its exact pdf in solid angle.
//! Local frame: the hemisphere is around +Z.

use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// Uniform direction on the unit sphere: `z = 1 - 2u₁`, `φ = 2π u₂`; pdf `1 / 4π`.
#[inline]
pub fn uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Pdf of [`uniform_sphere`].
pub const UNIFORM_SPHERE_PDF: f32 = 1.0 / (4.0 * PI);

/// Uniform direction on the hemisphere `z ≥ 0`: `z = u₁`, `φ = 2π u₂`; pdf `1 / 2π`.
#[inline]
pub fn uniform_hemisphere(u: Vec2) -> Vec3 {
    let z = u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Pdf of [`uniform_hemisphere`] (for `z ≥ 0`).
pub const UNIFORM_HEMISPHERE_PDF: f32 = 1.0 / (2.0 * PI);

/// Shirley–Chiu concentric map from the square to the unit disk (area preserving).
#[inline]
pub(crate) fn concentric_disk(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, theta) = if o.x.abs() > o.y.abs() {
        (o.x, (PI / 4.0) * (o.y / o.x))
    } else {
        (o.y, PI / 2.0 - (PI / 4.0) * (o.x / o.y))
    };
    let (s, c) = theta.sin_cos();
    Vec2::new(r * c, r * s)
}

/// Cosine-weighted hemisphere by Malley's method (project the concentric disk up);
/// pdf `cos θ / π`.
#[inline]
pub fn cosine_hemisphere(u: Vec2) -> Vec3 {
    let d = concentric_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    Vec3::new(d.x, d.y, z)
}

/// Pdf of [`cosine_hemisphere`] for a local direction `w`.
#[inline]
#[cfg(test)]
pub(crate) fn cosine_hemisphere_pdf(w: Vec3) -> f32 {
    w.z.max(0.0) * std::f32::consts::FRAC_1_PI
}

/// Uniform point on a triangle (Turk 1990 / pbrt's square-root parameterisation),
/// returned as barycentrics `(b0, b1)` of vertices 0 and 1.
#[inline]
pub(crate) fn uniform_triangle(u: Vec2) -> Vec2 {
    let su = u.x.sqrt();
    Vec2::new(1.0 - su, u.y * su)
}

/// An orthonormal basis around a unit normal (Duff et al. 2017, "Building an orthonormal basis,
/// revisited"). Returns `(tangent, bitangent)`.
#[inline]
pub fn orthonormal_basis(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1.0f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (Vec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x), Vec3::new(b, sign + n.y * n.y * a, -n.y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{Chi2Test, SIGNIFICANCE};

    #[test]
    fn chi2_uniform_sphere() {
        let r = Chi2Test::new(32, 64).run(1_000_000, 11, |u| Some(uniform_sphere(u)), |_| UNIFORM_SPHERE_PDF);
        assert!(r.p_value > SIGNIFICANCE, "{r:?}");
    }

    #[test]
    fn chi2_uniform_hemisphere() {
        let pdf = |w: Vec3| {
            if w.z >= 0.0 {
                UNIFORM_HEMISPHERE_PDF
            } else {
                0.0
            }
        };
        let r = Chi2Test::new(32, 64).run(1_000_000, 12, |u| Some(uniform_hemisphere(u)), pdf);
        assert!(r.p_value > SIGNIFICANCE, "{r:?}");
    }

    #[test]
    fn chi2_cosine_hemisphere() {
        let r = Chi2Test::new(32, 64).run(1_000_000, 13, |u| Some(cosine_hemisphere(u)), cosine_hemisphere_pdf);
        assert!(r.p_value > SIGNIFICANCE, "{r:?}");
    }

    #[test]
    fn chi2_detects_a_wrong_pdf() {
        // The test must be able to fail: cosine samples against the uniform-hemisphere pdf.
        let pdf = |w: Vec3| {
            if w.z >= 0.0 {
                UNIFORM_HEMISPHERE_PDF
            } else {
                0.0
            }
        };
        let r = Chi2Test::new(16, 32).run(200_000, 14, |u| Some(cosine_hemisphere(u)), pdf);
        assert!(r.p_value < 1e-6, "{r:?}");
    }

    #[test]
    fn basis_is_orthonormal() {
        let mut rng = crate::sampling::rng::Rng::new(3);
        for _ in 0..1000 {
            let n = uniform_sphere(rng.next_vec2());
            let (t, b) = orthonormal_basis(n);
            assert!((t.length() - 1.0).abs() < 1e-5 && (b.length() - 1.0).abs() < 1e-5);
            assert!(t.dot(n).abs() < 1e-5 && b.dot(n).abs() < 1e-5 && t.dot(b).abs() < 1e-5);
            assert!((t.cross(b) - n).length() < 1e-4);
        }
    }
}
