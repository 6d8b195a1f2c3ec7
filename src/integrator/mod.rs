//! Unidirectional path tracing with next-event estimation and multiple importance sampling
//! (power heuristic, Veach 1997) between light sampling (environment texels and emissive
//! triangles) and BSDF sampling, with Russian roulette. Depth follows Mitsuba 3's `max_depth`:
//! the number of path segments, so 1 shows only emitters seen directly and 2 is direct
//! lighting.
//!
//! Every [`Strategy`] is an unbiased estimator of the same image:
//! - `mis`: light sampling + BSDF sampling, power heuristic; `mis-comp` the same with the
//!   MIS-compensated environment distribution;
//! - `env`: light sampling only for emitters (BSDF sampling only extends paths);
//! - `bsdf`: BSDF sampling only; emitters are found by chance;
//! - `cosine`: cosine-weighted hemisphere directions; `uniform`: uniform hemisphere directions.

use crate::accel::Accel;
use crate::bsdf::Bsdf;
use crate::light::area::AreaLights;
use crate::light::EnvLight;
use crate::sampling::power_heuristic;
use crate::sampling::sobol::Sampler;
use crate::sampling::warp::{cosine_hemisphere, orthonormal_basis, uniform_hemisphere, UNIFORM_HEMISPHERE_PDF};
use crate::scene::{AlphaMode, Material, Scene};
use glam::{Vec2, Vec3, Vec4};

/// The estimator used for each pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Strategy {
    /// Light and BSDF sampling combined by MIS (power heuristic).
    #[default]
    Mis,
    /// MIS with the MIS-compensated environment distribution.
    MisComp,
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
            Strategy::Env => "env",
            Strategy::Bsdf => "bsdf",
            Strategy::Cosine => "cosine",
            Strategy::Uniform => "uniform",
        }
    }
    fn nee(self) -> bool {
        matches!(self, Strategy::Mis | Strategy::MisComp | Strategy::Env)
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
}

/// Integrator settings.
#[derive(Clone, Copy, Debug)]
pub struct Settings {
    /// Estimator.
    pub strategy: Strategy,
    /// Maximum number of path segments (Mitsuba's `max_depth`).
    pub max_depth: u32,
    /// Depth from which Russian roulette may end paths.
    pub rr_depth: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Settings { strategy: Strategy::Mis, max_depth: 16, rr_depth: 4 }
    }
}

/// A surface point with its material evaluated.
struct Surface {
    p: Vec3,
    ng: Vec3,
    n: Vec3,
    emission: Vec3,
    bsdf: Bsdf,
}

/// A cheap deterministic hash to [0, 1) of a hit (stochastic alpha blending).
#[inline]
fn hash01(tri: u32, u: f32, v: f32) -> f32 {
    let h = crate::sampling::rng::mix64(((tri as u64) << 32) ^ ((u.to_bits() as u64) << 16) ^ v.to_bits() as u64);
    (h >> 40) as f32 / (1u64 << 24) as f32
}

impl World {
    /// Alpha of the material at a hit (base colour alpha × texture alpha × vertex alpha).
    #[inline]
    fn alpha_at(&self, tri: u32, u: f32, v: f32) -> f32 {
        let s = &self.scene.shading[tri as usize];
        let m = &self.scene.materials[s.material as usize];
        let w = Vec3::new(1.0 - u - v, u, v);
        let mut a = m.base_color.w * (s.color[0].w * w.x + s.color[1].w * w.y + s.color[2].w * w.z);
        if let Some(t) = m.base_color_tex {
            let set = if t.texcoord == 1 { &s.uv1 } else { &s.uv };
            let uv = set[0] * w.x + set[1] * w.y + set[2] * w.z;
            a *= self.scene.textures[t.texture as usize].sample(t.uv(uv)).w;
        }
        a
    }

    /// Whether a hit counts (alpha MASK and BLEND; opaque always).
    #[inline]
    pub fn accept(&self, tri: u32, u: f32, v: f32) -> bool {
        let m = &self.scene.materials[self.scene.shading[tri as usize].material as usize];
        match m.alpha {
            AlphaMode::Opaque => true,
            AlphaMode::Mask(c) => self.alpha_at(tri, u, v) >= c,
            AlphaMode::Blend => self.alpha_at(tri, u, v) > hash01(tri, u, v),
        }
    }

    fn material(&self, tri: u32) -> &Material {
        &self.scene.materials[self.scene.shading[tri as usize].material as usize]
    }

    /// Evaluates the material at a hit, with normals turned towards `wo`.
    fn surface(&self, tri: u32, uv: Vec2, wo: Vec3) -> Surface {
        let pos = self.scene.positions[tri as usize];
        let s = &self.scene.shading[tri as usize];
        let m = self.material(tri);
        let w = Vec3::new(1.0 - uv.x - uv.y, uv.x, uv.y);
        let p = pos[0] * w.x + pos[1] * w.y + pos[2] * w.z;
        let mut ng = (pos[1] - pos[0]).cross(pos[2] - pos[0]).normalize();
        let front = ng.dot(wo) >= 0.0;
        let mut n = (s.n[0] * w.x + s.n[1] * w.y + s.n[2] * w.z).normalize_or(ng);
        let tuv = s.uv[0] * w.x + s.uv[1] * w.y + s.uv[2] * w.z;
        let tuv1 = s.uv1[0] * w.x + s.uv1[1] * w.y + s.uv1[2] * w.z;
        let col: Vec4 = s.color[0] * w.x + s.color[1] * w.y + s.color[2] * w.z;
        let tex = |t: &crate::scene::TexRef| {
            self.scene.textures[t.texture as usize].sample(t.uv(if t.texcoord == 1 { tuv1 } else { tuv }))
        };
        if let Some((t, scale)) = &m.normal_tex {
            // Tangent frame: the mesh's own tangents when it has them (glTF: B = (N × T) · w),
            // otherwise the triangle's UV gradients (T = ∂p/∂u, B = -∂p/∂v, since glTF's V grows
            // downwards while the normal map's +Y points up the texture).
            let tw: Vec4 = s.tangent[0] * w.x + s.tangent[1] * w.y + s.tangent[2] * w.z;
            let frame = if tw.truncate().length_squared() > 1e-12 {
                let tg = (tw.truncate() - n * n.dot(tw.truncate())).normalize_or_zero();
                Some((tg, n.cross(tg) * if tw.w < 0.0 { -1.0 } else { 1.0 }))
            } else {
                let (e1, e2) = (pos[1] - pos[0], pos[2] - pos[0]);
                let (d1, d2) = (s.uv[1] - s.uv[0], s.uv[2] - s.uv[0]);
                let det = d1.x * d2.y - d2.x * d1.y;
                (det.abs() > 1e-12).then(|| {
                    let tg = ((e1 * d2.y - e2 * d1.y) / det).normalize_or_zero();
                    let bt = ((e2 * d1.x - e1 * d2.x) / det).normalize_or_zero();
                    (tg, -bt)
                })
            };
            if let Some((tg, bt)) = frame {
                let c = tex(t).truncate() * 2.0 - Vec3::ONE;
                let nn = (tg * (c.x * scale) + bt * (c.y * scale) + n * c.z).normalize_or_zero();
                if nn != Vec3::ZERO {
                    n = nn;
                }
            }
        }
        if !front {
            ng = -ng;
            n = -n;
        }
        if n.dot(ng) <= 0.0 {
            n = ng;
        }
        let mut base = m.base_color.truncate() * col.truncate();
        if let Some(t) = &m.base_color_tex {
            base *= tex(t).truncate();
        }
        let (mut metallic, mut rough) = (m.metallic, m.roughness);
        if let Some(t) = &m.metallic_roughness_tex {
            let c = tex(t);
            rough *= c.y;
            metallic *= c.z;
        }
        let mut emission = if front || m.double_sided { m.emissive } else { Vec3::ZERO };
        if let Some(t) = &m.emissive_tex {
            emission *= tex(t).truncate();
        }
        Surface { p, ng, n, emission, bsdf: Bsdf::new(base, metallic, rough, m.specular, m.specular_color, m.ior) }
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

    /// Radiance along a camera ray; `rays` counts rays traced.
    pub fn li(&self, mut o: Vec3, mut d: Vec3, rng: &mut Sampler, st: &Settings, rays: &mut u64) -> Vec3 {
        let mut l = Vec3::ZERO;
        let mut beta = Vec3::ONE;
        let mut prev_pdf = 0.0f32; // BSDF/direction pdf of the last bounce (for MIS)
        let mut prev_p = o;
        let strategy = st.strategy;
        for depth in 1..=st.max_depth {
            *rays += 1;
            let hit = self.accel.closest(o, d, 0.0, f32::INFINITY, |t, u, v| self.accept(t, u, v));
            let Some(hit) = hit else {
                if depth == 1 {
                    l += beta
                        * match self.background {
                            Background::Probe => self.env.radiance_smooth(d),
                            Background::Color(c) => c,
                        };
                } else {
                    let w = match strategy {
                        Strategy::Mis | Strategy::MisComp => power_heuristic(prev_pdf, self.p_env * self.env.pdf(d)),
                        Strategy::Env => 0.0,
                        _ => 1.0,
                    };
                    if w > 0.0 {
                        l += beta * self.env.radiance(d) * w;
                    }
                }
                break;
            };
            let wo = -d;
            let sf = self.surface(hit.tri, hit.uv, wo);
            if sf.emission != Vec3::ZERO {
                let w = if depth == 1 {
                    1.0
                } else {
                    match strategy {
                        Strategy::Mis | Strategy::MisComp => {
                            power_heuristic(prev_pdf, self.area_pdf_solid(hit.tri, prev_p, sf.p, sf.ng))
                        }
                        Strategy::Env => 0.0,
                        _ => 1.0,
                    }
                };
                l += beta * sf.emission * w;
            }
            if depth >= st.max_depth {
                break;
            }
            let (t, b) = orthonormal_basis(sf.n);
            let to_local = |v: Vec3| Vec3::new(v.dot(t), v.dot(b), v.dot(sf.n));
            let to_world = |v: Vec3| t * v.x + b * v.y + sf.n * v.z;
            let wo_l = to_local(wo);
            if wo_l.z <= 0.0 {
                break;
            }
            // Punctual lights (delta: only explicit sampling reaches them, in every strategy).
            for pl in &self.scene.lights {
                let (wi, dist, li) = pl.incident(sf.p);
                let wi_l = to_local(wi);
                if li == Vec3::ZERO || wi.dot(sf.ng) <= 0.0 || wi_l.z <= 0.0 {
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
                    l += beta * f * wi_l.z * li;
                }
            }
            // Next-event estimation.
            if strategy.nee() {
                let u_sel = rng.next_1d();
                let u = rng.next_2d();
                let mis = strategy != Strategy::Env;
                if u_sel < self.p_env {
                    if let Some(s) = self.env.sample(u) {
                        let cos_g = s.dir.dot(sf.ng);
                        let wi_l = to_local(s.dir);
                        if cos_g > 0.0 && wi_l.z > 0.0 {
                            let f = sf.bsdf.eval(wo_l, wi_l);
                            if f != Vec3::ZERO {
                                *rays += 1;
                                let org = self.offset(sf.p, sf.ng, s.dir);
                                if !self.accel.occluded(org, s.dir, 0.0, f32::INFINITY, |t, u, v| self.accept(t, u, v))
                                {
                                    let pl = self.p_env * s.pdf;
                                    let w = if mis { power_heuristic(pl, sf.bsdf.pdf(wo_l, wi_l)) } else { 1.0 };
                                    l += beta * f * wi_l.z * s.radiance * (w / pl);
                                }
                            }
                        }
                    }
                } else if let Some(s) = self.area.sample(&self.scene, (u_sel - self.p_env) / (1.0 - self.p_env), u) {
                    let dvec = s.p - sf.p;
                    let dist2 = dvec.length_squared();
                    let dir = dvec / dist2.sqrt();
                    let cos_l = -dir.dot(s.n);
                    let m = self.material(s.tri);
                    let facing = cos_l > 0.0 || m.double_sided;
                    let wi_l = to_local(dir);
                    if facing && dir.dot(sf.ng) > 0.0 && wi_l.z > 0.0 {
                        let mut le = m.emissive;
                        if let Some(tx) = &m.emissive_tex {
                            let sh = &self.scene.shading[s.tri as usize];
                            let set = if tx.texcoord == 1 { &sh.uv1 } else { &sh.uv };
                            let uv = set[0] * (1.0 - s.uv.x - s.uv.y) + set[1] * s.uv.x + set[2] * s.uv.y;
                            le *= self.scene.textures[tx.texture as usize].sample(tx.uv(uv)).truncate();
                        }
                        let f = sf.bsdf.eval(wo_l, wi_l);
                        if f != Vec3::ZERO && le != Vec3::ZERO {
                            *rays += 1;
                            let org = self.offset(sf.p, sf.ng, dir);
                            let dist = dist2.sqrt();
                            let tmax = dist * (1.0 - 1e-4) - self.eps;
                            if !self.accel.occluded(org, dir, 0.0, tmax, |t, u, v| self.accept(t, u, v)) {
                                let pl = (1.0 - self.p_env) * s.pdf_area * dist2 / cos_l.abs();
                                let w = if mis { power_heuristic(pl, sf.bsdf.pdf(wo_l, wi_l)) } else { 1.0 };
                                l += beta * f * wi_l.z * le * (w / pl);
                            }
                        }
                    }
                }
            }
            // Continue the path.
            let u_lobe = rng.next_1d();
            let u = rng.next_2d();
            let (wi_l, f, pdf) = match strategy {
                Strategy::Cosine => {
                    let wi = cosine_hemisphere(u);
                    (wi, sf.bsdf.eval(wo_l, wi), wi.z / std::f32::consts::PI)
                }
                Strategy::Uniform => {
                    let wi = uniform_hemisphere(u);
                    (wi, sf.bsdf.eval(wo_l, wi), UNIFORM_HEMISPHERE_PDF)
                }
                _ => match sf.bsdf.sample(wo_l, u_lobe, u) {
                    Some(s) => (s.wi, s.f, s.pdf),
                    None => break,
                },
            };
            if pdf <= 0.0 || wi_l.z <= 0.0 {
                break;
            }
            let wi = to_world(wi_l);
            if wi.dot(sf.ng) <= 0.0 {
                break;
            }
            beta *= f * (wi_l.z / pdf);
            if beta == Vec3::ZERO || !beta.is_finite() {
                break;
            }
            if depth + 1 >= st.rr_depth {
                let q = beta.max_element().min(0.95);
                if rng.next_1d() >= q {
                    break;
                }
                beta /= q;
            }
            prev_pdf = pdf;
            prev_p = sf.p;
            o = self.offset(sf.p, sf.ng, wi);
            d = wi;
        }
        l
    }
}
