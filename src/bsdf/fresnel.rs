//! Fresnel reflectance: Schlick's approximation (glTF spec Appendix B) and the exact
//! unpolarised dielectric equations (pbrt-v4 §9.3, `FrDielectric`), with refraction.

use glam::Vec3;

/// Schlick's approximation `F = f0 + (1 - f0)(1 - cos)⁵` for a scalar `f0` (the core BRDF
/// evaluates its per-channel form inline, sharing the `(1 - cos)⁵` between its two lobes).
#[inline]
pub(crate) fn schlick1(f0: f32, cos: f32) -> f32 {
    let s = (1.0 - cos.clamp(0.0, 1.0)).powi(5);
    f0 + (1.0 - f0) * s
}

/// Exact Fresnel reflectance of unpolarised light at a smooth dielectric interface, for light
/// arriving at `cos_i` (> 0) from the side whose index is 1 into the side whose index is
/// `eta` (so `eta` = η_t / η_i): with `cos_t = √(1 - (1 - cos_i²)/η²)`,
/// `r∥ = (η cos_i - cos_t)/(η cos_i + cos_t)`, `r⊥ = (cos_i - η cos_t)/(cos_i + η cos_t)`,
/// `F = (r∥² + r⊥²)/2`; 1 under total internal reflection.
#[inline]
pub fn dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let r_par = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_par * r_par + r_perp * r_perp)
}

/// Refraction of `wo` (pointing away from the surface, `wo·n > 0`) through the interface
/// with normal `n` and relative index `eta` = η_t / η_i (Snell: `sin θ_t = sin θ_i / η`):
/// `wt = -wo/η + (cos_i/η - cos_t) n`. `None` under total internal reflection.
#[inline]
pub fn refract(wo: Vec3, n: Vec3, eta: f32) -> Option<Vec3> {
    let cos_i = wo.dot(n);
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some(-wo / eta + (cos_i / eta - cos_t) * n)
}
