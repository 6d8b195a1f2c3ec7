//! The "Charlie" sheen lobe of KHR_materials_sheen (Conty Estevez & Kulla 2017, "Production
//! Friendly Microfacet Sheen BRDF"), as the extension's implementation notes define it, and
//! the directional albedo `E(μ, α)` its albedo scaling needs, tabulated once by quadrature of
//! this very lobe (so the scaling matches what is rendered).

use glam::Vec3;
use std::f32::consts::PI;
use std::sync::OnceLock;

/// Smallest sheen roughness used: the Charlie fit is only defined down to about here.
pub const MIN_ROUGHNESS: f32 = 0.07;

/// Charlie distribution `D(h) = (2 + 1/α) sin(θ_h)^{1/α} / (2π)`, with `α` = sheenRoughness.
#[inline]
pub fn d(alpha: f32, noh: f32) -> f32 {
    let inv = 1.0 / alpha;
    let sin2 = (1.0 - noh * noh).max(0.0);
    (2.0 + inv) * sin2.powf(0.5 * inv) / (2.0 * PI)
}

/// The fitted `L(x)` of the Charlie masking term (extension spec, "Sheen visibility").
#[inline]
fn l(x: f32, alpha: f32) -> f32 {
    let t = (1.0 - alpha) * (1.0 - alpha);
    let mix = |a: f32, b: f32| a + (b - a) * t;
    let a = mix(21.5473, 25.3245);
    let b = mix(3.82987, 3.32435);
    let c = mix(0.19823, 0.16801);
    let dd = mix(-1.97760, -1.27393);
    let e = mix(-4.32054, -4.85967);
    a / (1.0 + b * x.powf(c)) + dd * x + e
}

/// `Λ(cos θ)`: `exp(L(cos))` below 0.5, `exp(2 L(0.5) - L(1 - cos))` above.
#[inline]
fn lambda(cos: f32, alpha: f32) -> f32 {
    let c = cos.abs();
    if c < 0.5 {
        l(c, alpha).exp()
    } else {
        (2.0 * l(0.5, alpha) - l(1.0 - c, alpha)).exp()
    }
}

/// Charlie visibility `V = 1 / ((1 + Λ(n·v) + Λ(n·l)) · 4 |n·v| |n·l|)`.
#[inline]
pub(crate) fn vis(alpha: f32, nol: f32, nov: f32) -> f32 {
    let den = (1.0 + lambda(nov, alpha) + lambda(nol, alpha)) * 4.0 * nov.abs() * nol.abs();
    if den > 0.0 {
        1.0 / den
    } else {
        0.0
    }
}

/// The lobe without its colour, `D(h) V(wo, wi)`, for `wo`, `wi` above the surface.
#[inline]
pub fn eval(alpha: f32, wo: Vec3, wi: Vec3) -> f32 {
    if wo.z <= 0.0 || wi.z <= 0.0 {
        return 0.0;
    }
    let h = (wo + wi).normalize();
    d(alpha, h.z) * vis(alpha, wi.z, wo.z)
}

const MU_N: usize = 32;
const ALPHA_N: usize = 24;

/// Directional albedo table: `E[a][m]` at `α_a = MIN + (1 - MIN) a/(ALPHA_N-1)` and
/// `μ_m = (m + ½)/MU_N`.
fn table() -> &'static [[f32; MU_N]; ALPHA_N] {
    static T: OnceLock<Box<[[f32; MU_N]; ALPHA_N]>> = OnceLock::new();
    T.get_or_init(|| {
        let mut t = Box::new([[0.0f32; MU_N]; ALPHA_N]);
        // E(μ) = ∫ D V cos θ_i dω_i, midpoint rule in (cos θ_i, φ) on the half sphere φ ∈ [0, π)
        // (the lobe is symmetric about the plane of wo), doubled.
        const NC: usize = 48;
        const NP: usize = 32;
        for (a, row) in t.iter_mut().enumerate() {
            let alpha = MIN_ROUGHNESS + (1.0 - MIN_ROUGHNESS) * a as f32 / (ALPHA_N - 1) as f32;
            for (m, e) in row.iter_mut().enumerate() {
                let mu = (m as f32 + 0.5) / MU_N as f32;
                let wo = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
                let mut s = 0.0f64;
                for i in 0..NC {
                    let ci = (i as f32 + 0.5) / NC as f32;
                    let si = (1.0 - ci * ci).sqrt();
                    for j in 0..NP {
                        let phi = PI * (j as f32 + 0.5) / NP as f32;
                        let wi = Vec3::new(si * phi.cos(), si * phi.sin(), ci);
                        s += (eval(alpha, wo, wi) * ci) as f64;
                    }
                }
                *e = (s * 2.0 * (1.0 / NC as f64) * (PI as f64 / NP as f64)) as f32;
            }
        }
        t
    })
}

/// Directional albedo `E(μ, α) = ∫ D V cos θ_i dω_i` of the lobe, bilinear in the table.
pub fn albedo(alpha: f32, mu: f32) -> f32 {
    let t = table();
    let fa = ((alpha - MIN_ROUGHNESS) / (1.0 - MIN_ROUGHNESS) * (ALPHA_N - 1) as f32).clamp(0.0, (ALPHA_N - 1) as f32);
    let fm = (mu.abs() * MU_N as f32 - 0.5).clamp(0.0, (MU_N - 1) as f32);
    let (a0, m0) = (fa.floor() as usize, fm.floor() as usize);
    let (a1, m1) = ((a0 + 1).min(ALPHA_N - 1), (m0 + 1).min(MU_N - 1));
    let (ta, tm) = (fa - a0 as f32, fm - m0 as f32);
    let r0 = t[a0][m0] * (1.0 - tm) + t[a0][m1] * tm;
    let r1 = t[a1][m0] * (1.0 - tm) + t[a1][m1] * tm;
    r0 * (1.0 - ta) + r1 * ta
}

/// A sheen layer at a shading point: the lobe of colour `color` over the layers below, which
/// it dims by its albedo, `f = color · D V + f_below · (1 − max(color) · max(E(μo), E(μi)))`
/// (the extension's albedo scaling, made symmetric so that the layered BRDF stays reciprocal).
#[derive(Clone, Copy, Debug)]
pub(super) struct Sheen {
    /// Sheen colour (linear), in [0, 1].
    pub color: Vec3,
    /// Its largest component.
    pub max: f32,
    /// The Charlie α (sheen roughness, at least [`MIN_ROUGHNESS`]).
    pub alpha: f32,
}

impl Sheen {
    /// The layers below seen through the sheen, `below`, plus the sheen's own lobe where `wi`
    /// is above the surface (`up`).
    #[inline]
    pub(crate) fn eval_over(&self, below: Vec3, wo: Vec3, wi: Vec3, up: bool) -> Vec3 {
        let e = albedo(self.alpha, wo.z).max(albedo(self.alpha, wi.z));
        let mut f = below * (1.0 - self.max * e).max(0.0);
        if up {
            f += self.color * eval(self.alpha, wo, wi);
        }
        f
    }
}
