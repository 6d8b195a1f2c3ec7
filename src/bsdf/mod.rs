//! The glTF 2.0 material as a BSDF, in a local shading frame where +Z is the shading normal
//! and `wo` (towards the viewer) has `z > 0`.
//!
//! **Core** (glTF spec Appendix B, with KHR_materials_specular and KHR_materials_ior):
//!
//! `f = (1 - m) · [ (1 - s·max(F_d)) · base/π + s · F_d · D · V ] + m · F_m · D · V`
//!
//! with `D` the GGX distribution, `V = G₂ / (4 |n·l| |n·v|)` the height-correlated Smith
//! visibility (Heitz 2014), `F_d = f0_d + (1 - f0_d)(1 - v·h)⁵` (dielectric, `f0_d =
//! min(((ior-1)/(ior+1))² · specularColor, 1)`), `F_m = base + (1 - base)(1 - v·h)⁵` (metal),
//! `s` the specular factor, `m` metallic and `α = roughness²`.
//!
//! **Layers** ([`Layers`], only when a material uses them; the core path is unchanged
//! otherwise):
//! - *KHR_materials_transmission*: a fraction `t` of the dielectric is a rough dielectric
//!   interface (Walter et al. 2007) with the exact Fresnel factor `F(η)`: reflection
//!   `k·F·D·V` and refraction `(1 - k̂F)·base·D·G₂·|wi·h||wo·h| / ((wi·h + wo·h/η)² |wi·n||wo·n|) / η²`
//!   (radiance transport, pbrt-v4 §9.7), `k = min(s·specularColor, 1)`, `k̂ = max(k)`. Thin-walled
//!   (no KHR_materials_volume): the refracted lobe is the reflected one mirrored through the
//!   surface, so light passes straight through a smooth sheet.
//! - *KHR_materials_sheen*: `f = sheenColor · D_charlie · V_charlie + f_base · (1 - max(sheenColor) ·
//!   max(E(μo), E(μi)))`, the extension's albedo scaling in its symmetric (`min`) form.
//! - *KHR_materials_clearcoat*: `f = c · F_c(wo·h) · D_c · V_c + f_below · (1 - c · max(F_c(nc·wo),
//!   F_c(nc·wi)))`, GGX on the coat normal `nc` with `α_c = clearcoatRoughness²` and Schlick
//!   `F_c` with `f0 = 0.04` (ior 1.5): the extension's `fresnel_coat`, made symmetric like
//!   sheen's scaling so that the coated BRDF stays reciprocal.
//!
//! Sampling is a mixture of one strategy per lobe (cosine hemisphere for diffuse and sheen,
//! GGX visible normals for the specular, coat and dielectric lobes, the latter choosing
//! reflection or refraction by `k̂F`), and [`Bsdf::pdf`] is the exact mixture pdf, so MIS
//! weights are right.

mod coat;
pub mod fresnel;
pub mod microfacet;
pub mod sheen;

use crate::sampling::warp::{cosine_hemisphere, orthonormal_basis};
use glam::{Vec2, Vec3};
pub use microfacet::sample_vndf;
use std::f32::consts::FRAC_1_PI;

/// Smallest α: keeps the near-mirror lobe finite in f32.
pub const MIN_ALPHA: f32 = 2e-3;

/// GGX α below which a core BSDF's glossy lobe is a caustic caster ([`Bsdf::caster_alpha`]):
/// roughness ≈ 0.32.
pub const CAUSTIC_ALPHA: f32 = 0.1;

/// How many times wider than a caster's lobe a receiver's must be ([`Bsdf::receives_from`]).
pub const CAUSTIC_RATIO: f32 = 4.0;

/// An evaluated material at a shading point.
#[derive(Clone, Copy, Debug)]
pub struct Bsdf {
    /// Base colour (linear).
    pub base: Vec3,
    /// Metallic in [0, 1].
    pub metallic: f32,
    /// GGX α = roughness².
    pub alpha: f32,
    /// Specular factor (KHR_materials_specular).
    pub specular: f32,
    /// Dielectric F0 colour.
    pub f0: Vec3,
    /// How [`Bsdf::p_spec`] chooses between the GGX and diffuse lobes.
    select: LobeSelect,
    /// The PBR-next layers; `None` for a core material.
    layers: Option<LayerData>,
}

/// The least probability of sampling the GGX lobe of a BSDF that has both lobes
/// ([`Bsdf::p_spec`]). Measured over 200 seeds at 1 spp (relMSE, mean): the plane and sphere
/// 0.0363 / 0.0344 / 0.0330 / 0.0330 / 0.0329 with floors 0.1 / 0.2 / 0.3 / 0.4 / 0.5, the
/// demo 0.124 → 0.098 from 0.1 to 0.3 (its caustic fireflies), for the same time
/// (`docs/design.md`, "BSDF sampling").
pub const MIN_P_SPEC: f32 = 0.3;

/// The lobe-selection weights of the core BSDF: the GGX lobe is sampled with probability
/// `w_spec / (w_spec + w_diff)`, clamped to [[`MIN_P_SPEC`], 0.9], with
///
/// `w_spec = m + (1 − m)·s·max(lum F(cos θo), 0.04·s)`, `w_diff = (1 − m)·lum(base)·(1 − s·max₃ F0)`,
///
/// where `F(cos θo) = F0 + (1 − F0)(1 − cos θo)⁵` is Schlick's Fresnel at the outgoing
/// direction: the specular lobe's albedo grows towards 1 at grazing angles. The diffuse weight
/// stays at its normal-incidence value because the glTF BRDF's diffuse term is damped by
/// `F(v·h)` at each direction pair's half vector, which stays small for the diffuse lobe's
/// directions whatever `wo` is. With a weight fixed at normal incidence (0.14 for a glossy red
/// plastic), specular samples at grazing angles were weighted up to 6× and made fireflies
/// (Mitsuba 3's principled and rough-plastic BSDFs also pick lobes by Fresnel at `wo`). The
/// probability depends on `wo` only, so the pdf over `wi` still integrates to 1.
///
/// The floor, [`MIN_P_SPEC`], is for the integrator: the weights above are those that best
/// estimate the albedo by BSDF sampling alone, but under MIS the light samples already cover
/// the diffuse lobe's direct light, and what BSDF sampling adds is mostly the glossy lobe's
/// narrow reflection of bright light, which light sampling finds poorly. At 0.1 a glossy red
/// plastic took 14% GGX samples at normal incidence.
#[derive(Clone, Copy, Debug)]
enum LobeSelect {
    /// A fixed probability (one lobe only, metals, or no lobe at all).
    Fixed(f32),
    /// Weights that depend on `cos θo`.
    Fresnel {
        /// `m`, the metal part's weight.
        metal: f32,
        /// `(1 − m)·s`.
        spec: f32,
        /// `0.04·s`, the floor of `lum F`.
        floor: f32,
        /// `lum(F0)`.
        f0_lum: f32,
        /// `w_diff`.
        diff: f32,
    },
}

/// The parameters of the layered extensions at a shading point (all off by default).
#[derive(Clone, Copy, Debug)]
pub struct Layers {
    /// KHR_materials_transmission factor × texture.
    pub transmission: f32,
    /// Thin-walled (no KHR_materials_volume, or thickness 0).
    pub thin: bool,
    /// Index below the surface over index above it (the side of `wo`): `ior` when entering
    /// a volume, `1/ior` when leaving it; `ior` for thin walls.
    pub eta: f32,
    /// KHR_materials_clearcoat factor × texture.
    pub clearcoat: f32,
    /// Clearcoat roughness (perceptual; α = r²).
    pub clearcoat_roughness: f32,
    /// Clearcoat normal in the local frame (unit, `z > 0`).
    pub clearcoat_normal: Vec3,
    /// KHR_materials_sheen colour (linear).
    pub sheen_color: Vec3,
    /// Sheen roughness (the Charlie α directly, as the extension defines it).
    pub sheen_roughness: f32,
}

impl Default for Layers {
    fn default() -> Self {
        Layers {
            transmission: 0.0,
            thin: true,
            eta: 1.5,
            clearcoat: 0.0,
            clearcoat_roughness: 0.0,
            clearcoat_normal: Vec3::Z,
            sheen_color: Vec3::ZERO,
            sheen_roughness: 0.0,
        }
    }
}

impl Layers {
    /// True if no layer is active (the BSDF is the core one).
    pub fn is_empty(&self) -> bool {
        self.transmission <= 0.0 && self.clearcoat <= 0.0 && self.sheen_color.max_element() <= 0.0
    }
}

/// Derived per-point data of the layers.
#[derive(Clone, Copy, Debug)]
struct LayerData {
    trans: f32,
    thin: bool,
    eta: f32,
    /// Dielectric interface specular tint `k` and its maximum.
    k: Vec3,
    kmax: f32,
    coat: coat::Coat,
    sheen: Vec3,
    sheen_max: f32,
    sheen_alpha: f32,
    /// Lobe probabilities: coat, sheen, dielectric interface, and the opaque base (split
    /// between the GGX and diffuse lobes by [`Bsdf::p_spec`]).
    q: [f32; 4],
}

/// A sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// Incident direction (local frame, towards the light); `z < 0` for transmission.
    pub wi: Vec3,
    /// BSDF value `f(wo, wi)` (without the cosine).
    pub f: Vec3,
    /// Pdf of `wi` in solid angle.
    pub pdf: f32,
}

#[inline]
fn max3(v: Vec3) -> f32 {
    v.max_element()
}

#[inline]
fn lum(v: Vec3) -> f32 {
    crate::image::luminance(v)
}

impl Bsdf {
    /// The core BSDF of glTF parameters. `roughness` is perceptual (α = roughness²).
    pub fn new(base: Vec3, metallic: f32, roughness: f32, specular: f32, specular_color: Vec3, ior: f32) -> Bsdf {
        let m = metallic.clamp(0.0, 1.0);
        let r = roughness.clamp(0.0, 1.0);
        let alpha = (r * r).max(MIN_ALPHA);
        let s = specular.clamp(0.0, 1.0);
        let r0 = ((ior - 1.0) / (ior + 1.0)).powi(2);
        let f0 = (Vec3::splat(r0) * specular_color).min(Vec3::ONE);
        let base = base.clamp(Vec3::ZERO, Vec3::ONE);
        // The specular weight is largest at grazing incidence (F = 1), the diffuse one is
        // constant: a lobe whose largest weight is zero is never sampled. At normal incidence
        // (F = F0) the probability is the one this BSDF used for every direction before.
        let w_spec_max = m + (1.0 - m) * s;
        let w_diff = (1.0 - m) * lum(base) * (1.0 - s * max3(f0));
        let select = if m >= 1.0 {
            LobeSelect::Fixed(1.0)
        } else if w_diff <= 0.0 && w_spec_max <= 0.0 {
            LobeSelect::Fixed(0.5)
        } else if w_diff <= 0.0 {
            LobeSelect::Fixed(1.0)
        } else if w_spec_max <= 0.0 {
            LobeSelect::Fixed(0.0)
        } else {
            LobeSelect::Fresnel { metal: m, spec: (1.0 - m) * s, floor: 0.04 * s, f0_lum: lum(f0), diff: w_diff }
        };
        Bsdf { base, metallic: m, alpha, specular: s, f0, select, layers: None }
    }

    /// Probability of sampling the GGX lobe rather than the diffuse one, for an outgoing
    /// direction at `cos θo = cos_o` (see `LobeSelect`).
    #[inline]
    pub fn p_spec(&self, cos_o: f32) -> f32 {
        match self.select {
            LobeSelect::Fixed(p) => p,
            LobeSelect::Fresnel { metal, spec, floor, f0_lum, diff } => {
                let c5 = (1.0 - cos_o.clamp(0.0, 1.0)).powi(5);
                let w_spec = metal + spec * (f0_lum + (1.0 - f0_lum) * c5).max(floor);
                (w_spec / (w_spec + diff)).clamp(MIN_P_SPEC, 0.9)
            }
        }
    }

    /// True when the core BSDF samples only its GGX lobe (metals, and dielectrics with no
    /// diffuse weight): [`Self::p_spec`] is 1 for every direction.
    #[inline]
    pub fn only_glossy(&self) -> bool {
        matches!(self.select, LobeSelect::Fixed(p) if p >= 1.0)
    }

    /// A white Lambertian BSDF of albedo `c` (metallic 0, specular 0).
    pub fn lambert(c: Vec3) -> Bsdf {
        Bsdf::new(c, 0.0, 1.0, 0.0, Vec3::ONE, 1.5)
    }

    /// Adds the PBR-next layers; `specular_color` as given to [`Bsdf::new`]. A no-op when
    /// `l` is empty.
    pub fn with_layers(mut self, l: &Layers, specular_color: Vec3) -> Bsdf {
        if l.is_empty() {
            return self;
        }
        let trans = l.transmission.clamp(0.0, 1.0) * (1.0 - self.metallic);
        // η = 1 has no interface: keep a hair of contrast so the half vector stays defined.
        let mut eta = if l.eta.is_finite() && l.eta > 0.0 { l.eta } else { 1.5 };
        if (eta - 1.0).abs() < 1e-3 {
            eta = if eta >= 1.0 { 1.001 } else { 1.0 / 1.001 };
        }
        let k = (self.specular * specular_color.max(Vec3::ZERO)).min(Vec3::ONE);
        let coat = l.clearcoat.clamp(0.0, 1.0);
        let cr = l.clearcoat_roughness.clamp(0.0, 1.0);
        let nc = l.clearcoat_normal.normalize_or(Vec3::Z);
        let nc = if nc.z > 1e-4 { nc } else { Vec3::Z };
        let (ct, cb) = orthonormal_basis(nc);
        let sheen = l.sheen_color.clamp(Vec3::ZERO, Vec3::ONE);
        let sheen_max = max3(sheen);
        // Lobe probabilities: a fixed share for the coat and sheen lobes, the dielectric
        // interface in proportion to its weight, the rest split as in the core BSDF.
        let q_coat = 0.2 * coat;
        let q_sheen = 0.2 * sheen_max;
        let rest = 1.0 - q_coat - q_sheen;
        let q_glass = rest * trans;
        let opaque = rest * (1.0 - trans);
        self.layers = Some(LayerData {
            trans,
            thin: l.thin,
            eta,
            k,
            kmax: max3(k),
            coat: coat::Coat { weight: coat, alpha: (cr * cr).max(MIN_ALPHA), frame: [ct, cb, nc] },
            sheen,
            sheen_max,
            sheen_alpha: l.sheen_roughness.clamp(sheen::MIN_ROUGHNESS, 1.0),
            q: [q_coat, q_sheen, q_glass, opaque],
        });
        self
    }

    /// True if the BSDF transmits light (directions below the surface have `f > 0`).
    #[inline]
    pub fn transmits(&self) -> bool {
        matches!(self.layers, Some(l) if l.trans > 0.0)
    }

    /// GGX normal distribution `D(h)` of the base specular lobe.
    #[inline]
    pub fn d(&self, noh: f32) -> f32 {
        microfacet::d(self.alpha, noh)
    }

    /// Smith G1 of the base specular lobe.
    #[inline]
    pub fn g1(&self, nov: f32) -> f32 {
        microfacet::g1(self.alpha, nov)
    }

    /// Height-correlated Smith visibility of the base specular lobe.
    #[inline]
    pub fn vis(&self, nol: f32, nov: f32) -> f32 {
        microfacet::vis(self.alpha, nol, nov)
    }

    /// The core BRDF split into its dielectric and metal parts (both directions above).
    #[inline]
    fn core_parts(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
        let (fd, fm, dv) = self.core_terms(wo, wi);
        let diel = self.base * FRAC_1_PI * (1.0 - self.specular * max3(fd)) + self.specular * fd * dv;
        (diel, fm * dv)
    }

    /// The core BRDF's shared terms: the dielectric and metal Fresnel factors at the half
    /// vector (Schlick) and `D · V`.
    #[inline]
    fn core_terms(&self, wo: Vec3, wi: Vec3) -> (Vec3, Vec3, f32) {
        let h = (wo + wi).normalize();
        let voh = wo.dot(h).clamp(0.0, 1.0);
        let schlick = (1.0 - voh).powi(5);
        let dv = self.d(h.z) * self.vis(wi.z, wo.z);
        let fd = self.f0 + (Vec3::ONE - self.f0) * schlick;
        let fm = self.base + (Vec3::ONE - self.base) * schlick;
        (fd, fm, dv)
    }

    /// `f(wo, wi)` (no cosine). Zero below the surface unless the BSDF transmits.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if let Some(l) = &self.layers {
            return self.eval_layered(l, wo, wi);
        }
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Vec3::ZERO;
        }
        if self.only_diffuse() {
            // What the general form gives with m = s = 0, to the bit (its GGX terms are finite
            // and multiplied by 0), without computing them: a Lambertian ground's every light
            // sample and BSDF sample evaluates here.
            return self.base * FRAC_1_PI;
        }
        let (diel, metal) = self.core_parts(wo, wi);
        (1.0 - self.metallic) * diel + self.metallic * metal
    }

    /// True for a core BSDF with neither a metal nor a specular weight (`m = s = 0`, a base
    /// colour that is not black): the Lambertian `base / π`, sampled by its cosine alone.
    #[inline]
    pub fn only_diffuse(&self) -> bool {
        self.layers.is_none() && matches!(self.select, LobeSelect::Fixed(p) if p <= 0.0)
    }

    /// The GGX α of this BSDF's glossy lobe when it is a **caustic caster**: a core BSDF (no
    /// layer) with a specular or metal lobe sharper than [`CAUSTIC_ALPHA`]. Light such a lobe
    /// reflects from the environment onto a rough surface seen by the camera is traced from
    /// the light ([`crate::integrator::caustics`]); `None` otherwise.
    #[inline]
    pub fn caster_alpha(&self) -> Option<f32> {
        (self.layers.is_none() && self.lobe_alpha() < CAUSTIC_ALPHA).then_some(self.alpha)
    }

    /// The GGX α of the glossy lobe, infinite for a BSDF without one (no specular or metal
    /// weight): how sharp a lobe a receiver of caustics has.
    #[inline]
    pub fn lobe_alpha(&self) -> f32 {
        let weight = self.metallic + (1.0 - self.metallic) * self.specular;
        if weight > 0.0 {
            self.alpha
        } else {
            f32::INFINITY
        }
    }

    /// True for a core BSDF that is no caster itself and whose lobes are at least
    /// [`CAUSTIC_RATIO`] times wider than a caster's of α `caster_alpha`: a surface on which
    /// the caustics' light paths from that caster end and connect to the camera
    /// ([`crate::integrator::caustics`]). A sharper surface sees the caster's reflections
    /// better by its own BSDF samples: with brushed steel (α = 0.0625) receiving from polished
    /// copper (α = 0.0025) the demo's relMSE at 1 spp rose 0.0508 → 0.0623 (64 seeds; photons
    /// that the steel's lobe sends to the camera became the fireflies).
    #[inline]
    pub fn receives_from(&self, caster_alpha: f32) -> bool {
        self.layers.is_none() && self.lobe_alpha() >= CAUSTIC_ALPHA.max(CAUSTIC_RATIO * caster_alpha)
    }

    /// The core BRDF without its GGX part (both directions above): the diffuse lobe
    /// `(1 − m)·(base/π)·(1 − s·max F_d)`, [`Self::eval`] minus [`Self::eval_glossy`] in one
    /// evaluation.
    #[inline]
    pub fn eval_diffuse(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 || self.layers.is_some() {
            return Vec3::ZERO;
        }
        if self.only_diffuse() {
            return self.base * FRAC_1_PI;
        }
        let (fd, _, _) = self.core_terms(wo, wi);
        (1.0 - self.metallic) * self.base * FRAC_1_PI * (1.0 - self.specular * max3(fd))
    }

    /// The GGX part of the core BRDF (both directions above): `(1 − m)·s·F_d·D·V + m·F_m·D·V`,
    /// the part [`Self::caster_alpha`] names; [`Self::eval`] minus it is the diffuse lobe.
    #[inline]
    pub fn eval_glossy(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z <= 0.0 || self.layers.is_some() {
            return Vec3::ZERO;
        }
        let (fd, fm, dv) = self.core_terms(wo, wi);
        ((1.0 - self.metallic) * self.specular * fd + self.metallic * fm) * dv
    }

    /// Exact pdf of [`Self::sample`] in solid angle.
    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        self.pdf_with(wo, wi, self.p_spec(wo.z))
    }

    /// [`Self::pdf`] with `p_spec(cos θo)` already computed (sampling needs it for the lobe
    /// choice too).
    #[inline]
    fn pdf_with(&self, wo: Vec3, wi: Vec3, p_spec: f32) -> f32 {
        if let Some(l) = &self.layers {
            return self.pdf_layered(l, wo, wi, p_spec);
        }
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let ps = if p_spec > 0.0 { p_spec * microfacet::pdf_reflect(self.alpha, wo, wi) } else { 0.0 };
        let pd = if p_spec < 1.0 { (1.0 - p_spec) * wi.z * FRAC_1_PI } else { 0.0 };
        ps + pd
    }

    /// Samples `wi`: a lobe, then a direction; `None` when the sampled direction is impossible
    /// (below the surface for a reflection lobe, total internal reflection for a refraction).
    ///
    /// The core BSDF (two lobes) chooses its lobe with `u.x` itself and rescales the part of
    /// `u.x` it used back to [0, 1) for the direction: GGX when `u.x < p`, with `u.x / p`, else
    /// the diffuse lobe with `(u.x − p)/(1 − p)`. Each lobe's directions then come from the
    /// points of the pixel's stratified 2D set that fall in its slab of the square, so the lobe
    /// choice is stratified with them (an independent `u_lobe` can give 3 of 4 samples to one
    /// lobe where stratification gives 2 and 2). The distribution is the same; only how the
    /// numbers are spent changes (plane and sphere at 16 spp, relMSE over 8 seeds:
    /// 0.0109 → 0.0095, lower on every seed). Layered materials, which choose among up to five
    /// lobes, use `u_lobe`.
    #[inline]
    pub fn sample(&self, wo: Vec3, u_lobe: f32, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let p_spec = self.p_spec(wo.z);
        let wi = match &self.layers {
            Some(l) => self.sample_layered(l, wo, u_lobe, u, p_spec)?,
            None => {
                use crate::sampling::rng::ONE_MINUS_EPSILON;
                if u.x < p_spec {
                    let u = Vec2::new((u.x / p_spec).min(ONE_MINUS_EPSILON), u.y);
                    let h = sample_vndf(wo, self.alpha, u);
                    let wi = microfacet::reflect(wo, h);
                    if wi.z <= 0.0 {
                        return None;
                    }
                    wi
                } else {
                    cosine_hemisphere(Vec2::new(((u.x - p_spec) / (1.0 - p_spec)).min(ONE_MINUS_EPSILON), u.y))
                }
            }
        };
        let pdf = self.pdf_with(wo, wi, p_spec);
        if pdf <= 0.0 || !pdf.is_finite() {
            return None;
        }
        Some(BsdfSample { wi, f: self.eval(wo, wi), pdf })
    }

    /// The transmission half vector `h = ±normalize(wo + η wi)` facing +Z, or `None` when a
    /// microfacet cannot refract `wo` into `wi` (it would face away from either).
    #[inline]
    fn refraction_half(wo: Vec3, wi: Vec3, eta: f32) -> Option<Vec3> {
        let h = (wo + wi * eta).normalize_or_zero();
        let h = if h.z < 0.0 { -h } else { h };
        (h.z > 0.0 && wo.dot(h) > 0.0 && wi.dot(h) < 0.0).then_some(h)
    }

    fn eval_layered(&self, l: &LayerData, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z <= 0.0 || wi.z == 0.0 {
            return Vec3::ZERO;
        }
        let m = self.metallic;
        let up = wi.z > 0.0;
        let mut f = Vec3::ZERO;
        if up {
            let (diel, metal) = self.core_parts(wo, wi);
            f = (1.0 - m) * (1.0 - l.trans) * diel + m * metal;
            if l.trans > 0.0 {
                let h = (wo + wi).normalize();
                let fr = fresnel::dielectric(wo.dot(h), l.eta);
                f += l.trans * l.k * fr * self.d(h.z) * self.vis(wi.z, wo.z);
            }
        } else if l.trans > 0.0 {
            if l.thin {
                let wr = Vec3::new(wi.x, wi.y, -wi.z);
                let h = (wo + wr).normalize();
                let fr = fresnel::dielectric(wo.dot(h), l.eta);
                f = l.trans * (1.0 - l.kmax * fr) * self.base * self.d(h.z) * self.vis(wr.z, wo.z);
            } else if let Some(h) = Self::refraction_half(wo, wi, l.eta) {
                let (oh, ih) = (wo.dot(h), wi.dot(h));
                let fr = fresnel::dielectric(oh, l.eta);
                let den = ih + oh / l.eta;
                let g2 = 4.0 * self.vis(wi.z, wo.z) * wi.z.abs() * wo.z;
                let ft = self.d(h.z) * g2 * (ih * oh).abs() / (den * den * wi.z.abs() * wo.z) / (l.eta * l.eta);
                f = l.trans * (1.0 - l.kmax * fr) * self.base * ft;
            }
        }
        if l.sheen_max > 0.0 {
            let e = sheen::albedo(l.sheen_alpha, wo.z).max(sheen::albedo(l.sheen_alpha, wi.z));
            f *= (1.0 - l.sheen_max * e).max(0.0);
            if up {
                f += l.sheen * sheen::eval(l.sheen_alpha, wo, wi);
            }
        }
        if l.coat.weight > 0.0 {
            f = l.coat.eval_over(f, wo, wi, up);
        }
        f
    }

    fn pdf_layered(&self, l: &LayerData, wo: Vec3, wi: Vec3, p_spec: f32) -> f32 {
        if wo.z <= 0.0 || wi.z == 0.0 {
            return 0.0;
        }
        let [q_coat, q_sheen, q_glass, opaque] = l.q;
        let q_spec = opaque * p_spec;
        let q_diff = opaque - q_spec;
        let mut pdf = 0.0;
        if wi.z > 0.0 {
            if q_spec > 0.0 {
                pdf += q_spec * microfacet::pdf_reflect(self.alpha, wo, wi);
            }
            pdf += (q_diff + q_sheen) * wi.z * FRAC_1_PI;
            if q_coat > 0.0 {
                if let Some(p) = l.coat.pdf(wo, wi) {
                    pdf += q_coat * p;
                }
            }
        }
        if q_glass > 0.0 {
            if wi.z > 0.0 {
                let h = (wo + wi).normalize();
                let pr = l.kmax * fresnel::dielectric(wo.dot(h), l.eta);
                pdf += q_glass * pr * microfacet::pdf_reflect(self.alpha, wo, wi);
            } else if l.thin {
                let wr = Vec3::new(wi.x, wi.y, -wi.z);
                let h = (wo + wr).normalize();
                let pt = 1.0 - l.kmax * fresnel::dielectric(wo.dot(h), l.eta);
                pdf += q_glass * pt * microfacet::pdf_reflect(self.alpha, wo, wr);
            } else if let Some(h) = Self::refraction_half(wo, wi, l.eta) {
                let (oh, ih) = (wo.dot(h), wi.dot(h));
                let pt = 1.0 - l.kmax * fresnel::dielectric(oh, l.eta);
                let den = ih + oh / l.eta;
                let dwh_dwi = ih.abs() / (den * den);
                pdf += q_glass * pt * microfacet::pdf_vndf(self.alpha, wo, h) * dwh_dwi;
            }
        }
        pdf
    }

    fn sample_layered(&self, l: &LayerData, wo: Vec3, u_lobe: f32, u: Vec2, p_spec: f32) -> Option<Vec3> {
        let [q_coat, q_sheen, q_glass, opaque] = l.q;
        let q_spec = opaque * p_spec;
        let c1 = q_coat;
        let c2 = c1 + q_sheen;
        let c3 = c2 + q_glass;
        let c4 = c3 + q_spec;
        if u_lobe < c1 {
            l.coat.sample(wo, u)
        } else if u_lobe < c2 {
            Some(cosine_hemisphere(u))
        } else if u_lobe < c3 {
            // Reflect or refract by the interface's reflectance, reusing `u_lobe` rescaled.
            let uc = (u_lobe - c2) / q_glass;
            let h = sample_vndf(wo, self.alpha, u);
            let fr = fresnel::dielectric(wo.dot(h), l.eta);
            let r = microfacet::reflect(wo, h);
            if uc < l.kmax * fr {
                (r.z > 0.0).then_some(r)
            } else if l.thin {
                (r.z > 0.0).then(|| Vec3::new(r.x, r.y, -r.z))
            } else {
                fresnel::refract(wo, h, l.eta).filter(|w| w.z < 0.0)
            }
        } else if u_lobe < c4 {
            let h = sample_vndf(wo, self.alpha, u);
            let wi = microfacet::reflect(wo, h);
            (wi.z > 0.0).then_some(wi)
        } else {
            Some(cosine_hemisphere(u))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::rng::Rng;
    use crate::sampling::warp::uniform_hemisphere;

    #[test]
    fn a_lambertian_evaluates_as_the_general_form_to_the_bit() {
        // The shortcut for m = s = 0 must give what the core BRDF's general form gives, for any
        // base colour, roughness and IOR, and apply to nothing else.
        let mut rng = Rng::new(9);
        let mut n = 0;
        for k in 0..200 {
            let base = Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32());
            let (rough, ior) = (rng.next_f32(), 1.0 + rng.next_f32());
            let b = Bsdf::new(base, 0.0, rough, 0.0, Vec3::ONE, ior);
            assert!(b.only_diffuse(), "case {k}");
            for _ in 0..20 {
                let (wo, wi) = (uniform_hemisphere(rng.next_vec2()), uniform_hemisphere(rng.next_vec2()));
                let (diel, metal) = b.core_parts(wo, wi);
                let general = (1.0 - b.metallic) * diel + b.metallic * metal;
                if !general.is_finite() {
                    continue;
                }
                assert_eq!(b.eval(wo, wi).to_array().map(f32::to_bits), general.to_array().map(f32::to_bits));
                let d = (1.0 - b.metallic) * b.base * FRAC_1_PI * (1.0 - b.specular * max3(b.core_terms(wo, wi).0));
                assert_eq!(b.eval_diffuse(wo, wi).to_array().map(f32::to_bits), d.to_array().map(f32::to_bits));
                n += 1;
            }
        }
        assert!(n > 3000, "{n} finite cases");
        for b in [
            Bsdf::new(Vec3::splat(0.5), 0.0, 0.5, 0.01, Vec3::ONE, 1.5),
            Bsdf::new(Vec3::splat(0.5), 0.01, 0.5, 0.0, Vec3::ONE, 1.5),
            Bsdf::new(Vec3::ZERO, 0.0, 0.5, 0.0, Vec3::ONE, 1.5),
            Bsdf::lambert(Vec3::splat(0.5))
                .with_layers(&Layers { sheen_color: Vec3::splat(0.5), ..Layers::default() }, Vec3::ONE),
        ] {
            assert!(!b.only_diffuse(), "{b:?}");
        }
    }
}
