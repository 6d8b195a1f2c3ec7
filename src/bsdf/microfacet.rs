//! The GGX (Trowbridge–Reitz) microfacet distribution, isotropic, in a local frame where +Z
//! is the (macro) normal: distribution, Smith masking, height-correlated visibility and
//! visible-normal sampling. Formulas from Walter et al. 2007 ("Microfacet Models for
//! Refraction through Rough Surfaces", EGSR) and Heitz 2014/2018 (JCGT 3(2), 7(4)).

use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// GGX normal distribution `D(h) = α² / (π ((n·h)²(α² - 1) + 1)²)`.
#[inline]
pub fn d(alpha: f32, noh: f32) -> f32 {
    let a2 = alpha * alpha;
    let k = noh * noh * (a2 - 1.0) + 1.0;
    a2 / (PI * k * k)
}

/// Smith G1 for GGX: `2 |n·v| / (|n·v| + sqrt(α² + (1 - α²)(n·v)²))`.
#[inline]
pub fn g1(alpha: f32, nov: f32) -> f32 {
    let a2 = alpha * alpha;
    let nov = nov.abs();
    2.0 * nov / (nov + (a2 + (1.0 - a2) * nov * nov).sqrt())
}

/// Height-correlated Smith visibility `V = G₂ / (4 |n·l| |n·v|)
/// = 0.5 / (|n·l| √(n·v²(1-α²)+α²) + |n·v| √(n·l²(1-α²)+α²))` (Heitz 2014, eq. 99).
#[inline]
pub(crate) fn vis(alpha: f32, nol: f32, nov: f32) -> f32 {
    let a2 = alpha * alpha;
    let (nol, nov) = (nol.abs(), nov.abs());
    let gv = nol * (nov * nov * (1.0 - a2) + a2).sqrt();
    let gl = nov * (nol * nol * (1.0 - a2) + a2).sqrt();
    0.5 / (gv + gl)
}

/// Density of visible normals `D_wo(h) = G1(wo) max(0, wo·h) D(h) / (n·wo)` (Heitz 2018, eq. 1),
/// the pdf of [`sample_vndf`] in solid angle of `h`.
#[inline]
pub(crate) fn pdf_vndf(alpha: f32, wo: Vec3, h: Vec3) -> f32 {
    if h.z <= 0.0 || wo.z <= 0.0 {
        return 0.0;
    }
    g1(alpha, wo.z) * wo.dot(h).max(0.0) * d(alpha, h.z) / wo.z
}

/// Pdf in solid angle of the mirror direction `wi = reflect(wo, h)` when `h` is drawn by
/// [`sample_vndf`]: `D_wo(h) / (4 wo·h) = G1(wo) D(h) / (4 n·wo)`.
#[inline]
pub fn pdf_reflect(alpha: f32, wo: Vec3, wi: Vec3) -> f32 {
    let h = (wo + wi).normalize_or_zero();
    if h.z <= 0.0 || wo.dot(h) <= 0.0 || wo.z <= 0.0 {
        return 0.0;
    }
    g1(alpha, wo.z) * d(alpha, h.z) / (4.0 * wo.z)
}

/// The mirror reflection of `wo` about `h`: `2 (wo·h) h - wo`.
#[inline]
pub fn reflect(wo: Vec3, h: Vec3) -> Vec3 {
    2.0 * wo.dot(h) * h - wo
}

/// GGX visible-normal sampling (Heitz 2018, "Sampling the GGX Distribution of Visible
/// Normals", JCGT 7(4)), isotropic α, `wo.z > 0`; returns the microfacet normal.
#[inline]
pub fn sample_vndf(wo: Vec3, alpha: f32, u: Vec2) -> Vec3 {
    let vh = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    let lensq = vh.x * vh.x + vh.y * vh.y;
    let t1 = if lensq > 0.0 { Vec3::new(-vh.y, vh.x, 0.0) / lensq.sqrt() } else { Vec3::X };
    let t2 = vh.cross(t1);
    let r = u.x.sqrt();
    let phi = 2.0 * PI * u.y;
    let (sp, cp) = phi.sin_cos();
    let p1 = r * cp;
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * r * sp;
    let nh = p1 * t1 + p2 * t2 + (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt() * vh;
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(1e-7)).normalize()
}
