//! Unidirectional path tracing with next-event estimation and multiple importance sampling
//! (power heuristic, Veach 1997) between light sampling (environment texels and emissive
//! triangles) and BSDF sampling, with Russian roulette. Depth follows Mitsuba 3's `max_depth`:
//! the number of path segments, so 1 shows only emitters seen directly and 2 is direct
//! lighting. A camera ray's first hit may be shared by several paths ([`Settings::split`],
//! `--split`; splitting as in Arvo and Kirk, "Particle Transport and Image Synthesis",
//! SIGGRAPH 1990): its traversal and surface evaluation, a quarter to two fifths of a one-path
//! sample on the refs scenes, are then paid once for all of them.
//!
//! Every [`Strategy`] is an unbiased estimator of the same image:
//! - `mis`: light sampling + BSDF sampling, power heuristic; `mis-comp` the same with the
//!   MIS-compensated environment distribution; `mis-normal` with that distribution weighted by
//!   the cosine to the surface normal's bin, on metals mixed with one weighted by `cos¹⁶`
//!   around the mirror direction's bin ([`metal_lobe_share`], [`crate::light::env_bins`]), at
//!   surfaces that only reflect;
//! - `env`: light sampling only for emitters (BSDF sampling only extends paths);
//! - `bsdf`: BSDF sampling only; emitters are found by chance;
//! - `cosine`: cosine-weighted hemisphere directions; `uniform`: uniform hemisphere directions.

pub mod caustics;

use crate::accel::{Accel, Hit};
use crate::bsdf::{Bsdf, Layers};
use crate::light::area::AreaLights;
use crate::light::{EnvLight, EnvSample, Facing};
use crate::sampling::power_heuristic;
use crate::sampling::sobol::Sampler;
use crate::sampling::warp::{cosine_hemisphere, orthonormal_basis, uniform_hemisphere, UNIFORM_HEMISPHERE_PDF};
use crate::scene::{AlphaMode, Material, Scene};
use glam::{Vec2, Vec3, Vec4};

/// Share of a smooth metal's environment light samples drawn from the lobe set of its mirror
/// direction (the rest from the cosine set of its normal; [`crate::light::env_bins`]); see
/// [`metal_lobe_share`].
pub const METAL_LOBE_SHARE: f32 = 0.85;

/// The share of a metal's environment light samples drawn from the lobe set, by GGX `α`
/// (roughness `r = √α`): [`METAL_LOBE_SHARE`] up to `r = 0.3`, falling smoothly to 0 at
/// `r = 0.7`, where the BSDF lobe is as wide as the cosine set's. Measured on metal spheres
/// under the forest probe (relMSE at 16 spp over 4 seeds, lobe power 16; `docs/design.md`,
/// "Environment sampling"), the best shares were about 0.9 at `r = 0.1`, 0.8 at `r = 0.3` and 0.15 at
/// `r = 0.6`: a fixed share of 0.8 had 3.3× the error of 0.15 at `r = 0.6`.
#[inline]
pub fn metal_lobe_share(alpha: f32) -> f32 {
    let t = ((alpha.sqrt() - 0.3) / 0.4).clamp(0.0, 1.0);
    METAL_LOBE_SHARE * (1.0 - t * t * (3.0 - 2.0 * t))
}

/// The estimator used for each pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Light and BSDF sampling combined by MIS (power heuristic).
    #[default]
    Mis,
    /// MIS with the MIS-compensated environment distribution.
    MisComp,
    /// MIS with the compensated environment distribution weighted per normal bin by the cosine.
    MisNormal,
    /// Light sampling only (environment texels and area lights by their power).
    Env,
    /// BSDF sampling only.
    Bsdf,
    /// Cosine-weighted hemisphere sampling.
    Cosine,
    /// Uniform hemisphere sampling.
    Uniform,
}

impl Strategy {
    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Strategy::Mis => "mis",
            Strategy::MisComp => "mis-comp",
            Strategy::MisNormal => "mis-normal",
            Strategy::Env => "env",
            Strategy::Bsdf => "bsdf",
            Strategy::Cosine => "cosine",
            Strategy::Uniform => "uniform",
        }
    }
    fn nee(self) -> bool {
        matches!(self, Strategy::Mis | Strategy::MisComp | Strategy::MisNormal | Strategy::Env)
    }

    /// How the environment light is built for this strategy (no rotation, intensity 1): the
    /// MIS-compensated distribution for `mis-comp` and `mis-normal`, the per-normal tables for
    /// `mis-normal`.
    ///
    /// Inverse CDFs rather than alias tables: the alias method sends neighbouring random numbers
    /// to unrelated texels, so Sobol points lose their stratification over directions. With
    /// `mis-comp` at 16 spp the CDF had 0.72× (Lambert sphere) and 0.91× (rough metal) the
    /// relMSE of alias tables, for 1% more instructions, though alias tables sample twice as
    /// fast on their own (`benches/probe.rs`; docs/design.md).
    pub fn env_light_options(self) -> crate::light::EnvLightOptions {
        crate::light::EnvLightOptions {
            compensated: matches!(self, Strategy::MisComp | Strategy::MisNormal),
            normal_bins: self == Strategy::MisNormal,
            ..crate::light::EnvLightOptions::new()
        }
    }
}

/// What camera rays that miss the scene see.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Background {
    /// The probe itself.
    Probe,
    /// A constant colour (black included).
    Color(Vec3),
}

/// Everything the integrator needs, built once per render.
pub struct World {
    /// The scene.
    pub scene: Scene,
    /// Its BVH.
    pub accel: Accel,
    /// The environment light.
    pub env: EnvLight,
    /// The emissive triangles.
    pub area: AreaLights,
    /// Probability of choosing the environment in light sampling.
    pub p_env: f32,
    /// Background for camera rays.
    pub background: Background,
    /// Ray-offset scale (relative to the scene's size).
    pub eps: f32,
    /// True when no material has alpha (MASK or BLEND): every hit then counts, and the hit tests
    /// skip the per-triangle material lookup. Derived from `scene` when the world is built, as
    /// `accel` and `area` are.
    pub opaque: bool,
    /// Where the caustics' photons are aimed ([`caustics`], [`World::aim_caustics`]); `None`
    /// (no photons) until aimed, and when no caster is in sight of a receiver.
    pub casters: Option<caustics::Casters>,
    /// The scene's box, `None` without triangles: computed once when the world is built.
    pub bounds: Option<(Vec3, Vec3)>,
}

/// The version of what relight's estimators compute: raised whenever the same scene, settings
/// and seed give another image, so that a render's checkpoint resumes only in a relight that
/// continues it to the same image (`relight render --resume`). 14: the mirror rule for edge
/// pixels and the light choice's factor π; a key without a version is older. 15: caustics
/// traced from the light ([`caustics`]); 16: light sampling at their casters for the diffuse
/// lobe alone; 17: paths fork past sharp chains (`Settings::fork`).
pub const ESTIMATOR_VERSION: u32 = 17;

/// What a camera ray sees first (from [`World::appearance`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Appearance {
    /// Material index of the hit triangle; `u32::MAX` for a miss.
    pub material: u32,
    /// Distance to the hit; infinite for a miss.
    pub t: f32,
    /// Shading normal, turned towards the ray's origin; zero for a miss.
    pub n: Vec3,
    /// Base colour plus emission at the hit; zero for a miss.
    pub color: Vec3,
    /// The ray's mirror direction about `n`; zero for a miss.
    pub mirror: Vec3,
    /// GGX α at the hit when its BSDF is mostly glossy lobes (metallic or transmission above ½:
    /// a metal, or a mostly transmitting dielectric), so that most paths from the hit leave
    /// within about `2α` of one direction; infinite where the diffuse lobe carries most of the
    /// light, and for a miss.
    pub lobe_alpha: f32,
}

impl Appearance {
    /// What a ray that hits nothing sees.
    pub const MISS: Appearance = Appearance {
        material: u32::MAX,
        t: f32::INFINITY,
        n: Vec3::ZERO,
        color: Vec3::ZERO,
        mirror: Vec3::ZERO,
        lobe_alpha: f32::INFINITY,
    };
}

/// Integrator settings.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// Estimator.
    pub strategy: Strategy,
    /// Maximum number of path segments (Mitsuba's `max_depth`).
    pub max_depth: u32,
    /// Path segments from which Russian roulette may end paths: the segment `rr_depth` and later
    /// ones are traced with probability `min(max(β), 0.95)`. The default, 6, leaves the first
    /// five bounces alone, as Mitsuba 3's default `rr_depth = 5` does (it counts bounces).
    /// Starting at 4 made fireflies (β/q of paths that survive with small q); 6 had 0.65×
    /// (demo) and 0.92× (plane and sphere) the relMSE of 4 at 64 spp for 2–4% more rays.
    pub rr_depth: u32,
    /// Paths per camera sample: each camera ray's first hit is shaded by this many paths (see
    /// [`World::li`]); at least 1. 1 here; `relight render` defaults to 4 (`--split`).
    pub split: u32,
    /// With `split > 1`: pixels whose footprint holds an edge ([`crate::render::edges`]) take
    /// `split` camera samples of one path each per sample instead of one camera sample of
    /// `split` paths, so that the same paths also cut their coverage noise. On by default;
    /// `relight render --uniform-split` turns it off.
    pub split_edges: bool,
    /// Photons per pixel and sample for the caustics traced from the light ([`caustics`]); 0:
    /// none, the path tracer counts every path. 0 here; `relight render` defaults to
    /// [`caustics::PHOTONS_PER_PIXEL`] (`--photons`). Photons need [`World::aim_caustics`].
    pub photons: f32,
    /// The path tracer leaves the caustics' paths (`camera → receiver → caster's glossy lobe →
    /// environment`) to the photons. The renderer sets it when it traces them
    /// ([`World::traces_caustics`]); set by hand, without photons, the image lacks those paths.
    pub caustics: bool,
    /// Paths at the first vertex past a chain of sharp lobes from the camera: a path whose
    /// every bounce so far took a glossy-only lobe sharper than [`crate::bsdf::CAUSTIC_ALPHA`]
    /// (polished metal, clear glass) forks, at the first surface that is not glossy-only, into
    /// `k = fork / n` paths (at least 1; `n` the paths that share its camera hit: `split`, or 1
    /// in an edge pixel), each carrying `1/k` of the throughput; their average is the path's
    /// estimate, so the image's expectation is unchanged. The ground seen in a
    /// mirror is then lit by `fork` paths per camera sample, as the ground seen directly is by
    /// `split`: its light noise (the sun's caustic off the mirror itself, `camera → mirror →
    /// ground → mirror → sun`) is what the camera samples of a mirror's edge pixels cannot
    /// cut. 1 (no fork) here; `relight render` takes `--split` (`--fork`). On the demo at 4
    /// spp, 128 seeds paired: relMSE 0.0153 → 0.0102 for 10% more time (`docs/design.md`,
    /// "Forks past mirrors").
    pub fork: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            strategy: Strategy::Mis,
            max_depth: 16,
            rr_depth: 6,
            split: 1,
            split_edges: true,
            photons: 0.0,
            caustics: false,
            fork: 1,
        }
    }
}

/// Material `m`'s base colour at a point: its factor × the vertex colour `col` × its texture,
/// read through `tex` (glTF 2.0 §3.9.2).
#[inline]
fn base_colour(m: &Material, col: Vec4, tex: &impl Fn(&crate::scene::TexRef) -> Vec4) -> Vec3 {
    let base = m.base_color.truncate() * col.truncate();
    match &m.base_color_tex {
        Some(t) => base * tex(t).truncate(),
        None => base,
    }
}

/// Material `m`'s emission at a point: its emissive factor × its texture, read through `tex`.
#[inline]
fn emission(m: &Material, tex: &impl Fn(&crate::scene::TexRef) -> Vec4) -> Vec3 {
    match &m.emissive_tex {
        Some(t) => m.emissive * tex(t).truncate(),
        None => m.emissive,
    }
}

/// Material `m`'s metallic and roughness factors at a point, each × its channel of the
/// metallic-roughness texture (B and G), read through `tex` (glTF 2.0 §3.9.2).
#[inline]
fn metallic_roughness(m: &Material, tex: &impl Fn(&crate::scene::TexRef) -> Vec4) -> (f32, f32) {
    match &m.metallic_roughness_tex {
        Some(t) => {
            let c = tex(t);
            (m.metallic * c.z, m.roughness * c.y)
        }
        None => (m.metallic, m.roughness),
    }
}

/// Material `m`'s transmission factor at a point, × the R channel of its texture
/// (KHR_materials_transmission), read through `tex`.
#[inline]
fn transmission(m: &Material, tex: &impl Fn(&crate::scene::TexRef) -> Vec4) -> f32 {
    match &m.transmission_tex {
        Some(t) if m.transmission > 0.0 => m.transmission * tex(t).x,
        _ => m.transmission,
    }
}

/// A surface point with its material evaluated.
#[derive(Clone)]
struct Surface {
    p: Vec3,
    ng: Vec3,
    /// Shading frame: tangent, bitangent, normal (facing `wo`).
    t: Vec3,
    b: Vec3,
    n: Vec3,
    emission: Vec3,
    bsdf: Bsdf,
    /// Whether the ray hit the front face (the side the geometric normal points to).
    front: bool,
    /// KHR_materials_unlit: shows `emission` and reflects nothing.
    unlit: bool,
    /// Absorption coefficient of the volume behind this surface, if it bounds one.
    volume: Option<Vec3>,
}

impl Surface {
    #[inline]
    fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.t), v.dot(self.b), v.dot(self.n))
    }

    #[inline]
    fn to_world(&self, v: Vec3) -> Vec3 {
        self.t * v.x + self.b * v.y + self.n * v.z
    }

    /// Whether world direction `wi` (local `wi_l`) leaves on a side the BSDF allows, with the
    /// geometric and shading normals agreeing (no light leaks through the shading normal).
    #[inline]
    fn side_ok(&self, wi: Vec3, wi_l: Vec3) -> bool {
        let g = wi.dot(self.ng);
        (g > 0.0 && wi_l.z > 0.0) || (g < 0.0 && wi_l.z < 0.0 && self.bsdf.transmits())
    }

    /// The absorption coefficient of the medium a ray leaving in `wi` travels through, given
    /// the medium `current` of the ray that arrived: crossing into a volume enters it,
    /// crossing out of one leaves it (to the outside, σ = 0), reflection stays.
    #[inline]
    fn medium_after(&self, wi: Vec3, current: Vec3) -> Vec3 {
        match self.volume {
            Some(sigma) if wi.dot(self.ng) < 0.0 => {
                if self.front {
                    sigma
                } else {
                    Vec3::ZERO
                }
            }
            _ => current,
        }
    }
}

/// Beer–Lambert transmittance `exp(-σ d)` per channel (1 where σ = 0, also for d = ∞).
#[inline]
fn transmittance(sigma: Vec3, d: f32) -> Vec3 {
    let tr = |s: f32| if s > 0.0 { (-s * d).exp() } else { 1.0 };
    Vec3::new(tr(sigma.x), tr(sigma.y), tr(sigma.z))
}

/// The value at barycentric weights `w` of per-vertex values `a`: `a₀w₀ + a₁w₁ + a₂w₂`.
#[inline(always)]
fn bary<T: Copy + std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>>(a: [T; 3], w: Vec3) -> T {
    a[0] * w.x + a[1] * w.y + a[2] * w.z
}

/// A cheap deterministic hash to [0, 1) of a hit (stochastic alpha blending).
#[inline]
fn hash01(tri: u32, u: f32, v: f32) -> f32 {
    let h = crate::sampling::rng::mix64(((tri as u64) << 32) ^ ((u.to_bits() as u64) << 16) ^ v.to_bits() as u64);
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Most split paths whose first light samples [`World::li`] draws ahead of the paths.
const MAX_STAGED: usize = 8;

/// A path's first light sample, drawn ahead by [`World::li`]: its numbers, the distribution it
/// was drawn from (the same for every path of the camera hit) and, when the numbers chose the
/// environment, the sample.
#[derive(Clone, Copy)]
struct FirstNee {
    u_sel: f32,
    u: Vec2,
    env: Option<EnvSample>,
    facing: Facing,
}

impl World {
    /// Alpha of the material at a hit (base colour alpha × texture alpha × vertex alpha).
    #[inline]
    fn alpha_at(&self, tri: u32, u: f32, v: f32) -> f32 {
        let mesh = &self.scene.mesh;
        let t = mesh.tri(tri);
        let m = &self.scene.materials[t.material as usize];
        let w = Vec3::new(1.0 - u - v, u, v);
        let c = t.v.map(|k| mesh.color(k).w);
        let mut a = m.base_color.w * bary(c, w);
        if let Some(tx) = m.base_color_tex {
            let set = t.v.map(|k| mesh.uv_set(tx.texcoord, k));
            let uv = bary(set, w);
            a *= self.scene.textures[tx.texture as usize].sample(tx.uv(uv)).w;
        }
        a
    }

    /// Whether a hit counts (alpha MASK and BLEND; opaque always). In a scene without alpha
    /// ([`World::opaque`]) every hit counts, without the per-triangle material lookup.
    #[inline]
    pub fn accept(&self, tri: u32, u: f32, v: f32) -> bool {
        if self.opaque {
            return true;
        }
        let m = &self.scene.materials[self.scene.mesh.material(tri) as usize];
        match m.alpha {
            AlphaMode::Opaque => true,
            AlphaMode::Mask(c) => self.alpha_at(tri, u, v) >= c,
            AlphaMode::Blend => self.alpha_at(tri, u, v) > hash01(tri, u, v),
        }
    }

    fn material(&self, tri: u32) -> &Material {
        &self.scene.materials[self.scene.mesh.material(tri) as usize]
    }

    /// Evaluates the material at a hit, with normals turned towards `wo`.
    fn surface(&self, tri: u32, uv: Vec2, wo: Vec3) -> Surface {
        let mesh = &self.scene.mesh;
        let vi = mesh.tri(tri).v;
        let pos = vi.map(|k| mesh.position(k));
        let m = self.material(tri);
        let w = Vec3::new(1.0 - uv.x - uv.y, uv.x, uv.y);
        let p = bary(pos, w);
        let mut ng = (pos[1] - pos[0]).cross(pos[2] - pos[0]).normalize();
        let front = ng.dot(wo) >= 0.0;
        let n_vertex = bary(vi.map(|k| mesh.normal(k)), w).normalize_or(ng);
        let uv0 = vi.map(|k| mesh.uv(k));
        let tuv = bary(uv0, w);
        let tuv1 = bary(vi.map(|k| mesh.uv_set(1, k)), w);
        let col: Vec4 = bary(vi.map(|k| mesh.color(k)), w);
        let tex = |t: &crate::scene::TexRef| {
            self.scene.textures[t.texture as usize].sample(t.uv(if t.texcoord == 1 { tuv1 } else { tuv }))
        };
        // A tangent-space normal map applied around `n`. Tangent frame: the mesh's own
        // tangents when it has them (glTF: B = (N × T) · w), otherwise the triangle's UV
        // gradients (T = ∂p/∂u, B = -∂p/∂v, since glTF's V grows downwards while the normal
        // map's +Y points up the texture).
        let map_normal = |n: Vec3, t: &crate::scene::TexRef, scale: f32| -> Vec3 {
            let tw: Vec4 = bary(vi.map(|k| mesh.tangent(k)), w);
            let frame = if tw.truncate().length_squared() > 1e-12 {
                let tg = (tw.truncate() - n * n.dot(tw.truncate())).normalize_or_zero();
                Some((tg, n.cross(tg) * if tw.w < 0.0 { -1.0 } else { 1.0 }))
            } else {
                let (e1, e2) = (pos[1] - pos[0], pos[2] - pos[0]);
                let (d1, d2) = (uv0[1] - uv0[0], uv0[2] - uv0[0]);
                let det = d1.x * d2.y - d2.x * d1.y;
                (det.abs() > 1e-12).then(|| {
                    let tg = ((e1 * d2.y - e2 * d1.y) / det).normalize_or_zero();
                    let bt = ((e2 * d1.x - e1 * d2.x) / det).normalize_or_zero();
                    (tg, -bt)
                })
            };
            match frame {
                Some((tg, bt)) => {
                    let c = tex(t).truncate() * 2.0 - Vec3::ONE;
                    (tg * (c.x * scale) + bt * (c.y * scale) + n * c.z).normalize_or(n)
                }
                None => n,
            }
        };
        let mut n = match &m.normal_tex {
            Some((t, scale)) => map_normal(n_vertex, t, *scale),
            None => n_vertex,
        };
        let flip = if front { 1.0 } else { -1.0 };
        ng *= flip;
        n *= flip;
        if n.dot(ng) <= 0.0 {
            n = ng;
        }
        let (t, b) = orthonormal_basis(n);
        let base = base_colour(m, col, &tex);
        let visible_side = front || m.double_sided;
        if m.unlit {
            let emission = if visible_side { base } else { Vec3::ZERO };
            let bsdf = Bsdf::lambert(Vec3::ZERO);
            return Surface { p, ng, t, b, n, emission, bsdf, front, unlit: true, volume: None };
        }
        let (metallic, rough) = metallic_roughness(m, &tex);
        let emission = if visible_side { emission(m, &tex) } else { Vec3::ZERO };
        let (mut specular, mut specular_color) = (m.specular, m.specular_color);
        if let Some(t) = &m.specular_tex {
            specular *= tex(t).w;
        }
        if let Some(t) = &m.specular_color_tex {
            specular_color *= tex(t).truncate();
        }
        let mut bsdf = Bsdf::new(base, metallic, rough, specular, specular_color, m.ior);
        let mut volume = None;
        if m.transmission > 0.0 || m.clearcoat > 0.0 || m.sheen_color.max_element() > 0.0 {
            let mut l = Layers { transmission: transmission(m, &tex), ..Layers::default() };
            l.thin = !m.has_volume();
            l.eta = if l.thin || front { m.ior } else { 1.0 / m.ior };
            if !l.thin {
                volume = Some(m.absorption());
            }
            if m.clearcoat > 0.0 {
                l.clearcoat = m.clearcoat;
                if let Some(t) = &m.clearcoat_tex {
                    l.clearcoat *= tex(t).x;
                }
                l.clearcoat_roughness = m.clearcoat_roughness;
                if let Some(t) = &m.clearcoat_roughness_tex {
                    l.clearcoat_roughness *= tex(t).y;
                }
                // Without its own normal map the coat follows the vertex normal, not the base
                // layer's normal map (KHR_materials_clearcoat).
                let nc = match &m.clearcoat_normal_tex {
                    Some((t, scale)) => map_normal(n_vertex, t, *scale),
                    None => n_vertex,
                } * flip;
                l.clearcoat_normal = Vec3::new(nc.dot(t), nc.dot(b), nc.dot(n));
            }
            l.sheen_color = m.sheen_color;
            if let Some(t) = &m.sheen_color_tex {
                l.sheen_color *= tex(t).truncate();
            }
            l.sheen_roughness = m.sheen_roughness;
            if let Some(t) = &m.sheen_roughness_tex {
                l.sheen_roughness *= tex(t).w;
            }
            bsdf = bsdf.with_layers(&l, specular_color);
        }
        Surface { p, ng, t, b, n, emission, bsdf, front, unlit: false, volume }
    }

    /// Ray origin offset off a surface along the geometric normal, on the side of `dir`.
    #[inline]
    fn offset(&self, p: Vec3, ng: Vec3, dir: Vec3) -> Vec3 {
        let e = self.eps * (1.0 + p.abs().max_element());
        if dir.dot(ng) >= 0.0 {
            p + ng * e
        } else {
            p - ng * e
        }
    }

    /// Pdf (solid angle) with which light sampling picks direction `wi` towards an emissive
    /// triangle point `q` with normal `nq`, seen from `p`.
    #[inline]
    fn area_pdf_solid(&self, tri: u32, p: Vec3, q: Vec3, nq: Vec3) -> f32 {
        let d = q - p;
        let dist2 = d.length_squared();
        let cos = (d.normalize().dot(nq)).abs();
        if cos <= 0.0 {
            return 0.0;
        }
        (1.0 - self.p_env) * self.area.pdf_area(tri) * dist2 / cos
    }

    /// Radiance arriving along a camera ray of direction `d` whose closest hit is `first` (from
    /// [`Self::camera_hit`]), averaged over `paths` paths that share that hit: the first hit's
    /// emission and punctual lights are counted once, and each path `k` samples a light and a
    /// BSDF direction there and goes on from it, with the numbers of `sampler(k)` (splitting,
    /// as Arnold's per-hit sample counts: one camera ray, its traversal and its surface
    /// evaluation serve `paths` estimates of the light leaving the hit). `rays` counts rays
    /// traced.
    pub fn li(
        &self,
        d: Vec3,
        first: Option<Hit>,
        paths: u32,
        sampler: impl Fn(u32) -> Sampler,
        st: &Settings,
        rays: &mut u64,
    ) -> Vec3 {
        *rays += 1;
        let Some(hit) = first else {
            return match self.background {
                Background::Probe => self.env.radiance_smooth(d),
                Background::Color(c) => c,
            };
        };
        let wo = -d;
        let sf = self.surface(hit.tri, hit.uv, wo);
        // Seen directly: light sampling never competes for it.
        let mut l = sf.emission;
        if st.max_depth <= 1 || sf.unlit {
            return l;
        }
        let wo_l = sf.to_local(wo);
        if wo_l.z <= 0.0 {
            return l;
        }
        // The camera is outside every volume.
        l += self.punctual(&sf, wo_l, Vec3::ZERO, rays);
        let paths = paths.max(1);
        let sum = self.split_paths(&sf, wo, wo_l, paths, sampler, st, true, rays);
        l + sum / paths as f32
    }

    /// The sum of `paths` paths from the camera ray's hit `sf` (seen along `-wo`, local `wo_l`),
    /// path `k` with the numbers of `sampler(k)`; with `staged` (at most [`MAX_STAGED`] paths)
    /// their first light samples are drawn ahead, which gives the same sum to the bit.
    #[allow(clippy::too_many_arguments)]
    fn split_paths(
        &self,
        sf: &Surface,
        wo: Vec3,
        wo_l: Vec3,
        paths: u32,
        sampler: impl Fn(u32) -> Sampler,
        st: &Settings,
        staged: bool,
        rays: &mut u64,
    ) -> Vec3 {
        let staged = staged && paths as usize <= MAX_STAGED;
        // The split paths already share the first vertex: together they make at least
        // `st.fork` paths at the first vertex past a sharp chain.
        let fork = (st.fork / paths).max(1);
        let mut sum = Vec3::ZERO;
        if staged && st.strategy.nee() {
            // Every path's first light sample is drawn before any path goes on: each waits on
            // memory (its cell's CDF rows, then its texel), and drawn together the samples'
            // loads overlap instead of one sample's chain following another's. Each path draws
            // its numbers in the same order as when it draws them itself, so the image is the
            // same to the bit. One core, min (median) of 8 rounds: plane and sphere 1.54 (1.57) →
            // 1.45 (1.54) s, rough metal 1.26 (1.28) → 1.20 (1.24) s, demo 1.55 (1.64) → 1.51
            // (1.61) s.
            let facing = self.facing_at(sf, wo, st.strategy, None);
            let mut rngs: [Option<Sampler>; MAX_STAGED] = std::array::from_fn(|_| None);
            let mut first = [FirstNee { u_sel: 0.0, u: Vec2::ZERO, env: None, facing }; MAX_STAGED];
            for (k, (rng, first)) in rngs.iter_mut().zip(&mut first).take(paths as usize).enumerate() {
                let mut r = sampler(k as u32);
                let (u_sel, u) = self.light_numbers(&mut r);
                let env = if u_sel < self.p_env { self.env.sample_facing(facing, u_sel / self.p_env, u) } else { None };
                *first = FirstNee { u_sel, u, env, facing };
                *rng = Some(r);
            }
            for (rng, first) in rngs.iter_mut().flatten().zip(&first) {
                sum += self.path_or_forks(sf, wo, wo_l, rng, st, Some(first), fork, rays);
            }
        } else {
            for k in 0..paths {
                sum += self.path_or_forks(sf, wo, wo_l, &mut sampler(k), st, None, fork, rays);
            }
        }
        sum
    }

    /// The closest hit of a camera ray, as [`Self::li`] takes it. Camera rays are traced in
    /// pixel order, so as a coherent batch ([`Accel::closest_coherent`]).
    #[inline]
    pub fn camera_hit(&self, o: Vec3, d: Vec3) -> Option<Hit> {
        self.accel.closest_coherent(o, d, |t, u, v| self.accept(t, u, v))
    }

    /// The closest hits of up to [`crate::accel::PACKET`] camera rays `(o, d)` through
    /// neighbouring pixels, into `out[i]` for ray `i`: traced as one packet where they can be
    /// ([`Accel::closest_packet`]). Each ray gets the hit [`Self::camera_hit`] gives it, except
    /// that of two triangles hit at exactly the same distance either may be named.
    #[inline]
    pub fn camera_hits(&self, rays: &[(Vec3, Vec3)], out: &mut [Option<Hit>]) {
        self.accel.closest_packet(rays, |t, u, v| self.accept(t, u, v), out);
    }

    /// What a ray from `o` along `d` sees first, cheaply: the hit's material, distance,
    /// interpolated normal (without normal maps) and colour (base colour and emission with
    /// their textures), or a miss. [`crate::render::edges`] compares it between a pixel's
    /// corners to find the footprints that hold an edge.
    pub fn appearance(&self, o: Vec3, d: Vec3) -> Appearance {
        let Some(hit) = self.camera_hit(o, d) else {
            return Appearance::MISS;
        };
        let mesh = &self.scene.mesh;
        let vi = mesh.tri(hit.tri).v;
        let w = Vec3::new(1.0 - hit.uv.x - hit.uv.y, hit.uv.x, hit.uv.y);
        let pos = vi.map(|k| mesh.position(k));
        let ng = (pos[1] - pos[0]).cross(pos[2] - pos[0]).normalize_or_zero();
        let n = bary(vi.map(|k| mesh.normal(k)), w).normalize_or(ng);
        let n = if n.dot(d) > 0.0 { -n } else { n };
        let material = mesh.material(hit.tri);
        let m = &self.scene.materials[material as usize];
        let tex = |t: &crate::scene::TexRef| {
            let uv = bary(vi.map(|k| mesh.uv_set(t.texcoord, k)), w);
            self.scene.textures[t.texture as usize].sample(t.uv(uv))
        };
        let col: Vec4 = bary(vi.map(|k| mesh.color(k)), w);
        let color = base_colour(m, col, &tex) + emission(m, &tex);
        // The same textured factors as `surface`'s.
        let (metallic, rough) = metallic_roughness(m, &tex);
        let glossy_only = !m.unlit && (metallic > 0.5 || transmission(m, &tex) > 0.5);
        let lobe_alpha = if glossy_only { rough * rough } else { f32::INFINITY };
        let d = d.normalize_or_zero();
        let mirror = d - n * (2.0 * d.dot(n));
        Appearance { material, t: hit.t, n, color, mirror, lobe_alpha }
    }

    /// A light sample's numbers, in the order every path draws them: the choice between the
    /// environment and the area lights, then the point. Starts loading an alias-table light's
    /// first bin (nothing for the inverse CDFs `relight render` builds).
    #[inline(always)]
    fn light_numbers(&self, rng: &mut Sampler) -> (f32, Vec2) {
        let u_sel = rng.next_1d();
        let u = rng.next_2d();
        if u_sel < self.p_env {
            self.env.prefetch_sample(u);
        }
        (u_sel, u)
    }

    /// The environment distribution light sampling draws from at `sf` (seen along `-wo`);
    /// `secondary`: `cos θo` at a vertex the path reached by a BSDF sample, `None` at the camera
    /// ray's hit.
    #[inline]
    fn facing_at(&self, sf: &Surface, wo: Vec3, strategy: Strategy, secondary: Option<f32>) -> Facing {
        if strategy != Strategy::MisNormal || sf.bsdf.transmits() {
            return Facing::ANY;
        }
        // Metals (a BSDF that samples only its glossy lobe) draw from the lobe set around the
        // mirror direction mixed with the cosine set of the normal, by roughness
        // (`metal_lobe_share`). On the rough-metal sphere: 0.73× the relMSE of the cosine set
        // with the lobe set alone, 0.53× with the mixture.
        //
        // Dielectrics with a glossy and a diffuse lobe use the cosine set where the camera sees
        // them: mixing in the lobe set there made the plane and sphere and the demo worse.
        // At secondary vertices they mix it in with weight
        // `p_spec(cos θo) · metal_lobe_share(α)`. Those are the glints seen from a diffuse
        // surface (ground → glossy sphere → sun), where the cosine set gives a sun near the
        // sphere's horizon little probability while its Fresnel reflection is strongest.
        // Plane and sphere, 1 spp, 200 seeds, paired: relMSE 0.0330 → 0.0312 (difference
        // −0.0018 ± 0.0008), the part in pixels over 100 0.0067 → 0.0049, median unchanged; the
        // demo 0.0975 → 0.0945 (± 0.0028); time +0–3% (`docs/design.md`, "Environment
        // sampling").
        let w = match secondary {
            _ if sf.bsdf.only_glossy() => metal_lobe_share(sf.bsdf.alpha),
            Some(cos_o) => sf.bsdf.p_spec(cos_o) * metal_lobe_share(sf.bsdf.alpha),
            None => 0.0,
        };
        self.env.facing_lobe(sf.n, sf.n * (2.0 * wo.dot(sf.n)) - wo, w)
    }

    /// Light from punctual lights (delta: only explicit sampling reaches them, in every
    /// strategy) reflected at `sf` towards local `wo_l`, `sigma` the medium on the `wo` side.
    fn punctual(&self, sf: &Surface, wo_l: Vec3, sigma: Vec3, rays: &mut u64) -> Vec3 {
        let mut sum = Vec3::ZERO;
        for pl in &self.scene.lights {
            let (wi, dist, li) = pl.incident(sf.p);
            let wi_l = sf.to_local(wi);
            if li == Vec3::ZERO || !sf.side_ok(wi, wi_l) {
                continue;
            }
            let f = sf.bsdf.eval(wo_l, wi_l);
            if f == Vec3::ZERO {
                continue;
            }
            *rays += 1;
            let org = self.offset(sf.p, sf.ng, wi);
            let tmax = if dist.is_finite() { dist * (1.0 - 1e-4) } else { f32::INFINITY };
            if !self.accel.occluded(org, wi, 0.0, tmax, |t, u, v| self.accept(t, u, v)) {
                let tr = transmittance(sf.medium_after(wi, sigma), dist);
                sum += f * tr * wi_l.z.abs() * li;
            }
        }
        sum
    }

    /// [`Self::path_from`], compiled without the forks where `fork` is 1.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn path_or_forks(
        &self,
        sf0: &Surface,
        wo: Vec3,
        wo_l: Vec3,
        rng: &mut Sampler,
        st: &Settings,
        first: Option<&FirstNee>,
        fork: u32,
        rays: &mut u64,
    ) -> Vec3 {
        match fork {
            1 => self.path_from::<false>(sf0, wo, wo_l, rng, st, first, 1, rays),
            _ => self.path_from::<true>(sf0, wo, wo_l, rng, st, first, fork, rays),
        }
    }

    /// The rest of a path from the camera ray's hit `sf0` (seen along `-wo`, local `wo_l`):
    /// light sampling and BSDF sampling there, then segment after segment as far as
    /// `st.max_depth`, with throughput 1 at `sf0`. `first`: the path's first light sample, if
    /// [`Self::li`] drew it ahead. With `FORKS`, a path whose bounces so far all took sharp
    /// lobes forks into `fork` paths at its first vertex that is not glossy-only
    /// ([`Settings::fork`]): the state there is kept, and each fork restarts from it with
    /// `β / fork` and numbers of its own ([`Sampler::fork`]) once the one before has ended.
    #[allow(clippy::too_many_arguments)]
    fn path_from<const FORKS: bool>(
        &self,
        sf0: &Surface,
        wo: Vec3,
        wo_l: Vec3,
        rng: &mut Sampler,
        st: &Settings,
        first: Option<&FirstNee>,
        fork: u32,
        rays: &mut u64,
    ) -> Vec3 {
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        // Set at every bounce before they are read.
        let mut prev_pdf = 0.0; // BSDF/direction pdf of the last bounce (for MIS)
        let mut prev_facing = Facing::ANY; // the environment distribution light sampling used there
        let mut prev_p = Vec3::ZERO;
        // Absorption coefficient of the medium the current segment runs through (the camera is
        // outside every volume).
        let mut sigma = Vec3::ZERO;
        let strategy = st.strategy;
        let accept = |t: u32, u: f32, v: f32| self.accept(t, u, v);
        let occluded = |org: Vec3, dir: Vec3, tmax: f32| self.accel.occluded(org, dir, 0.0, tmax, accept);
        // A bounce's light-sample numbers, drawn where they are used: `relight render` builds
        // inverse CDFs, for which `prefetch_sample` is a no-op, so nothing is gained by drawing
        // them ahead of the surface evaluation.
        let draw_nee = |rng: &mut Sampler| strategy.nee().then(|| self.light_numbers(rng));
        let (mut o, mut d);
        let (mut wo, mut wo_l) = (wo, wo_l);
        let mut owned;
        let mut sf = sf0;
        let mut depth = 1;
        // Caustics traced from the light: where the second vertex is a caster and the first a
        // receiver of its caustics, the caster's glossy lobe lights nothing directly here
        // ([`caustics`]). `escape` is the share of the BSDF sample's throughput its other lobes
        // carry, for the ray that leaves the caster.
        let mut escape;
        // Whether every bounce so far took a sharp lobe (glossy-only, sharper than
        // `CAUSTIC_ALPHA`): the first vertex past such a chain splits into `fork` paths.
        let mut sharp = FORKS && fork > 1;
        let mut forked: Option<Fork> = None;
        loop {
            loop {
                if FORKS && sharp && depth >= 2 && !sf.bsdf.only_glossy() {
                    sharp = false;
                    forked = Some(Fork {
                        beta,
                        prev_pdf,
                        prev_facing,
                        prev_p,
                        sigma,
                        wo,
                        wo_l,
                        surface: sf.clone(),
                        depth,
                        rng: rng.clone(),
                        next: 1,
                    });
                    beta /= fork as f32;
                    *rng = rng.fork(0, fork);
                }
                let cut = st.caustics
                    && depth == 2
                    && sf.bsdf.caster_alpha().is_some_and(|a| sf0.bsdf.receives_from(a))
                    && self.casters.as_ref().is_some_and(|c| c.contains(sf.p));
                // At the surface of segment `depth`, its emission and punctual lights counted.
                // Next-event estimation.
                let staged = first.filter(|_| depth == 1);
                let facing = match staged {
                    Some(f) => f.facing,
                    // Where the photons carry the caster's glossy lobe, light sampling is for its
                    // diffuse lobe alone: the cosine set, as at a camera hit.
                    None => self.facing_at(sf, wo, strategy, (depth >= 2 && !cut).then_some(wo_l.z)),
                };
                let nee = match staged {
                    Some(f) => Some((f.u_sel, f.u)),
                    None => draw_nee(rng),
                };
                if let Some((u_sel, u)) = nee {
                    let mis = strategy != Strategy::Env;
                    if u_sel < self.p_env {
                        let s = match staged {
                            Some(f) => f.env,
                            None => self.env.sample_facing(facing, u_sel / self.p_env, u),
                        };
                        if let Some(s) = s {
                            let wi_l = sf.to_local(s.dir);
                            if sf.side_ok(s.dir, wi_l) {
                                let f = if cut { sf.bsdf.eval_diffuse(wo_l, wi_l) } else { sf.bsdf.eval(wo_l, wi_l) };
                                if f != Vec3::ZERO {
                                    *rays += 1;
                                    let org = self.offset(sf.p, sf.ng, s.dir);
                                    if !occluded(org, s.dir, f32::INFINITY) {
                                        let pl = self.p_env * s.pdf;
                                        let w = if mis { power_heuristic(pl, sf.bsdf.pdf(wo_l, wi_l)) } else { 1.0 };
                                        let tr = transmittance(sf.medium_after(s.dir, sigma), f32::INFINITY);
                                        l += beta * f * tr * wi_l.z.abs() * s.radiance * (w / pl);
                                    }
                                }
                            }
                        }
                    } else if let Some(s) = self.area.sample(&self.scene, (u_sel - self.p_env) / (1.0 - self.p_env), u)
                    {
                        let dvec = s.p - sf.p;
                        let dist2 = dvec.length_squared();
                        let dir = dvec / dist2.sqrt();
                        let cos_l = -dir.dot(s.n);
                        let m = self.material(s.tri);
                        let facing = cos_l > 0.0 || m.double_sided;
                        let wi_l = sf.to_local(dir);
                        if facing && sf.side_ok(dir, wi_l) {
                            let mut le = m.emissive;
                            if let Some(tx) = &m.emissive_tex {
                                let mesh = &self.scene.mesh;
                                let set = mesh.tri(s.tri).v.map(|k| mesh.uv_set(tx.texcoord, k));
                                let uv = bary(set, Vec3::new(1.0 - s.uv.x - s.uv.y, s.uv.x, s.uv.y));
                                le *= self.scene.textures[tx.texture as usize].sample(tx.uv(uv)).truncate();
                            }
                            let f = sf.bsdf.eval(wo_l, wi_l);
                            if f != Vec3::ZERO && le != Vec3::ZERO {
                                *rays += 1;
                                let org = self.offset(sf.p, sf.ng, dir);
                                let dist = dist2.sqrt();
                                let tmax = dist * (1.0 - 1e-4) - self.eps;
                                if !occluded(org, dir, tmax) {
                                    let pl = (1.0 - self.p_env) * s.pdf_area * dist2 / cos_l.abs();
                                    let w = if mis { power_heuristic(pl, sf.bsdf.pdf(wo_l, wi_l)) } else { 1.0 };
                                    let tr = transmittance(sf.medium_after(dir, sigma), dist);
                                    l += beta * f * tr * wi_l.z.abs() * le * (w / pl);
                                }
                            }
                        }
                    }
                }
                // Continue the path. The cosine and uniform strategies sample both hemispheres (each
                // with probability ½) when the surface transmits.
                let u_lobe = rng.next_1d();
                let u = rng.next_2d();
                let both = sf.bsdf.transmits();
                let (wi_l, f, pdf) = match strategy {
                    Strategy::Cosine | Strategy::Uniform => {
                        let (mut wi, mut pdf) = if strategy == Strategy::Cosine {
                            let wi = cosine_hemisphere(u);
                            (wi, wi.z / std::f32::consts::PI)
                        } else {
                            (uniform_hemisphere(u), UNIFORM_HEMISPHERE_PDF)
                        };
                        if both {
                            pdf *= 0.5;
                            if u_lobe < 0.5 {
                                wi.z = -wi.z;
                            }
                        }
                        (wi, sf.bsdf.eval(wo_l, wi), pdf)
                    }
                    _ => match sf.bsdf.sample(wo_l, u_lobe, u) {
                        Some(s) => (s.wi, s.f, s.pdf),
                        None => break,
                    },
                };
                if pdf <= 0.0 || wi_l.z == 0.0 {
                    break;
                }
                let wi = sf.to_world(wi_l);
                if !sf.side_ok(wi, wi_l) {
                    break;
                }
                escape = cut.then(|| {
                    let d = sf.bsdf.eval_diffuse(wo_l, wi_l);
                    let share = |f: f32, d: f32| if f > 0.0 { (d / f).min(1.0) } else { 0.0 };
                    Vec3::new(share(f.x, d.x), share(f.y, d.y), share(f.z, d.z))
                });
                beta *= f * (wi_l.z.abs() / pdf);
                if beta == Vec3::ZERO || !beta.is_finite() {
                    break;
                }
                sharp = FORKS && sharp && sf.bsdf.only_glossy() && sf.bsdf.caster_alpha().is_some();
                if depth + 1 >= st.rr_depth {
                    let q = beta.max_element().min(0.95);
                    if rng.next_1d() >= q {
                        break;
                    }
                    beta /= q;
                }
                sigma = sf.medium_after(wi, sigma);
                prev_pdf = pdf;
                prev_facing = facing;
                prev_p = sf.p;
                o = self.offset(sf.p, sf.ng, wi);
                d = wi;
                // If the ray escapes, its radiance and pdf are read from here: start loading them
                // while the ray is traced.
                self.env.prefetch(d);
                depth += 1;
                // Segment `depth`.
                *rays += 1;
                let Some(hit) = self.accel.closest(o, d, 0.0, f32::INFINITY, accept) else {
                    if sigma != Vec3::ZERO {
                        // Escaping from inside an open volume: absorbed over an infinite path.
                        beta *= transmittance(sigma, f32::INFINITY);
                    }
                    let (le, pdf) = self.env.radiance_pdf_facing(d, prev_facing);
                    let w = match strategy {
                        Strategy::Mis | Strategy::MisComp | Strategy::MisNormal => {
                            power_heuristic(prev_pdf, self.p_env * pdf)
                        }
                        Strategy::Env => 0.0,
                        _ => 1.0,
                    };
                    if w > 0.0 {
                        l += beta * le * w * escape.unwrap_or(Vec3::ONE);
                    }
                    break;
                };
                if sigma != Vec3::ZERO {
                    beta *= transmittance(sigma, hit.t);
                }
                wo = -d;
                owned = self.surface(hit.tri, hit.uv, wo);
                sf = &owned;
                if sf.emission != Vec3::ZERO {
                    // Emitters that light sampling cannot pick (unlit surfaces) always count in full.
                    let pl = self.area_pdf_solid(hit.tri, prev_p, sf.p, sf.ng);
                    let w = if pl <= 0.0 {
                        1.0
                    } else {
                        match strategy {
                            Strategy::Mis | Strategy::MisComp | Strategy::MisNormal => power_heuristic(prev_pdf, pl),
                            Strategy::Env => 0.0,
                            _ => 1.0,
                        }
                    };
                    l += beta * sf.emission * w;
                }
                if depth >= st.max_depth || sf.unlit {
                    break;
                }
                wo_l = sf.to_local(wo);
                if wo_l.z <= 0.0 {
                    break;
                }
                l += beta * self.punctual(sf, wo_l, sigma, rays);
            }
            // A path ended: the next of the fork's paths, if any, from the fork's vertex.
            let Some(f) = forked.as_mut().filter(|f| FORKS && f.next < fork) else { break };
            beta = f.beta / fork as f32;
            (prev_pdf, prev_facing, prev_p, sigma, wo, wo_l, depth) =
                (f.prev_pdf, f.prev_facing, f.prev_p, f.sigma, f.wo, f.wo_l, f.depth);
            owned = f.surface.clone();
            sf = &owned;
            *rng = f.rng.fork(f.next, fork);
            f.next += 1;
        }
        l
    }
}

/// The state of a path at the vertex where it forks ([`World::path_from`]), for each of the
/// fork's paths to start from.
struct Fork {
    beta: Vec3,
    prev_pdf: f32,
    prev_facing: Facing,
    prev_p: Vec3,
    sigma: Vec3,
    wo: Vec3,
    wo_l: Vec3,
    surface: Surface,
    depth: u32,
    rng: Sampler,
    next: u32,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{EnvLightOptions, LightSelect};
    use crate::probe::mapping::cube_face_to_dir;
    use crate::probe::CubeMap;
    use crate::sampling::sobol::{PixelSampler, SamplerKind};
    use crate::scene::demo::DEMO_GLB;
    use crate::scene::gltf_import::{import_gltf_bytes, ImportOptions};

    #[test]
    fn light_samples_drawn_ahead_give_the_same_paths_to_the_bit() {
        // The demo scene (area lights, metals, dielectrics, a textured floor) under a sky with a
        // sun, as `relight render` lights it (compensated distribution with normal bins): every
        // camera hit's split paths must sum to the same bits whether their first light samples
        // are drawn ahead or by each path, for every strategy that samples lights and for 1 to 8
        // paths.
        let n = 32;
        let sun = Vec3::new(0.5, 0.6, 0.3).normalize();
        let texels = (0..6 * n * n)
            .map(|i| {
                let (f, y, x) = (i / (n * n), (i / n) % n, i % n);
                let c = |k: usize| 2.0 * (k as f32 + 0.5) / n as f32 - 1.0;
                let d = cube_face_to_dir(f, c(x), c(y)).normalize();
                Vec3::new(0.4, 0.5, 0.8) * (0.5 + 0.5 * d.y.max(0.0))
                    + Vec3::splat(2000.0 * d.dot(sun).max(0.0).powi(400))
            })
            .collect();
        let cube = CubeMap::new(n, texels);
        let scene = import_gltf_bytes(DEMO_GLB, std::path::Path::new("demo"), &ImportOptions::default()).unwrap();
        assert!(!scene.mesh.is_empty());
        let mut rays = 0;
        for strategy in [Strategy::MisNormal, Strategy::Mis, Strategy::Env] {
            let opts = EnvLightOptions {
                compensated: strategy == Strategy::MisNormal,
                normal_bins: strategy == Strategy::MisNormal,
                ..EnvLightOptions::new()
            };
            let env = EnvLight::new(&cube, opts);
            let world = crate::render::build_world(scene.clone(), env, LightSelect::Power, Background::Probe);
            let st = Settings { strategy, max_depth: 8, ..Settings::default() };
            let mut hits = 0;
            for i in 0..400u32 {
                let a = i as f32 * 0.618_034;
                let d = Vec3::new((a.fract() - 0.5) * 1.2, (i as f32 / 400.0 - 0.7) * 0.8, -1.0).normalize();
                let o = Vec3::new(0.0, 1.0, 5.0);
                let Some(hit) = world.camera_hit(o, d) else { continue };
                let sf = world.surface(hit.tri, hit.uv, -d);
                let wo_l = sf.to_local(-d);
                if sf.unlit || wo_l.z <= 0.0 {
                    continue;
                }
                hits += 1;
                let pixel = PixelSampler::new(SamplerKind::Sobol, 7, i as u64);
                let paths = 1 + i % MAX_STAGED as u32;
                let sum = |staged: bool, rays: &mut u64| {
                    world.split_paths(&sf, -d, wo_l, paths, |k| pixel.split(3, k, paths), &st, staged, rays)
                };
                let (mut r1, mut r2) = (0, 0);
                let (a, b) = (sum(true, &mut r1), sum(false, &mut r2));
                assert_eq!(a.to_array().map(f32::to_bits), b.to_array().map(f32::to_bits), "{strategy:?} ray {i}");
                assert_eq!(r1, r2);
                rays += r1;
            }
            assert!(hits > 100, "{strategy:?}: {hits} hits");
        }
        assert!(rays > 1000, "{rays} rays");
    }
}
