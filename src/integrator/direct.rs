//! Direct lighting: next-event estimation of the environment, the area lights and the
//! punctual lights, the distribution light sampling draws from at a surface, and the MIS
//! weights of every strategy in one place ([`mis_weight`]).

use super::observe::{add_split, Lobes, Observer};
use super::shading::{transmittance, Surface};
use super::{Strategy, World};
use crate::light::{EnvSample, Facing};
use crate::render::lpe::Event;
use crate::sampling::power_heuristic;
use crate::sampling::sobol::Sampler;
use crate::sampling::warp::{cosine_hemisphere, uniform_hemisphere, UNIFORM_HEMISPHERE_PDF};
use glam::{Vec2, Vec3};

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

/// How a direction was found, for [`mis_weight`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Technique {
    /// Light sampling (next-event estimation).
    Light,
    /// BSDF sampling (or the cosine and uniform strategies' hemisphere sampling), whose ray hit
    /// an emitter.
    Bsdf,
}

/// The weight of a sample found by `technique` with pdf `p_this`, where the other technique
/// would have found it with pdf `p_other` (both in solid angle, light selection included):
/// the power heuristic (Veach 1997) for the MIS strategies; for `env`, which finds emitters by
/// light sampling only, 1 for light samples and 0 for BSDF samples; 1 for the strategies that
/// only sample the BSDF or the hemisphere.
#[inline]
pub(super) fn mis_weight(strategy: Strategy, technique: Technique, p_this: f32, p_other: f32) -> f32 {
    match (strategy, technique) {
        (Strategy::Mis | Strategy::MisComp | Strategy::MisNormal, _) => power_heuristic(p_this, p_other),
        (Strategy::Env, Technique::Bsdf) => 0.0,
        _ => 1.0,
    }
}

/// Most split paths whose first light samples [`World::li`] draws ahead of the paths.
pub(super) const MAX_STAGED: usize = 8;

/// A path's first light sample, drawn ahead by [`World::li`]: its numbers, the distribution it
/// was drawn from (the same for every path of the camera hit) and, when the numbers chose the
/// environment, the sample.
#[derive(Clone, Copy)]
pub(super) struct FirstNee {
    pub u_sel: f32,
    pub u: Vec2,
    pub env: Option<EnvSample>,
    pub facing: Facing,
}

/// A path vertex as direct lighting sees it.
pub(super) struct Shading<'a> {
    /// The surface.
    pub sf: &'a Surface,
    /// The direction towards the previous vertex, in the shading frame.
    pub wo_l: Vec3,
    /// Absorption coefficient of the medium on the `wo` side.
    pub sigma: Vec3,
    /// Light sampling is for the diffuse lobe alone: the photons carry the glossy lobe's
    /// caustics here ([`super::caustics`]).
    pub cut: bool,
    /// The estimator.
    pub strategy: Strategy,
}

/// A light sample's numbers ([`World::light_numbers`]) and, when [`World::li`] drew the
/// environment sample ahead, that sample.
#[derive(Clone, Copy)]
pub(super) struct LightNumbers {
    pub u_sel: f32,
    pub u: Vec2,
    pub env: Option<Option<EnvSample>>,
}

/// A light sample's contribution, with what the light-path passes need of it.
#[derive(Clone, Copy)]
pub(super) struct Lit {
    pub c: Vec3,
    /// The light: `Lenv` or `Larea`.
    pub light: Event,
    /// The BSDF value split by lobe (only when asked for; else zero).
    pub lobes: Lobes,
}

impl Lit {
    const NONE: Lit = Lit { c: Vec3::ZERO, light: Event::Lenv, lobes: Lobes::ZERO };

    /// Contribution `c` of `light` through `f` (whose diffuse part is `fd`) at `sf`, towards
    /// `wi_l`, split by lobe when `O` takes labels.
    #[inline(always)]
    fn new<O: Observer>(c: Vec3, light: Event, sf: &Surface, wi_l: Vec3, f: Vec3, fd: Vec3) -> Lit {
        let lobes = if O::LABELS {
            Lobes { f, diffuse: fd, other: super::observe::other_lobes(&sf.bsdf, wi_l.z < 0.0) }
        } else {
            Lobes::ZERO
        };
        Lit { c, light, lobes }
    }
}

/// `bsdf`'s value at (`wo`, `wi`) and, when `O` takes labels, its diffuse part.
#[inline(always)]
fn eval<O: Observer>(bsdf: &crate::bsdf::Bsdf, wo: Vec3, wi: Vec3) -> (Vec3, Vec3) {
    if O::LABELS {
        bsdf.eval_split(wo, wi)
    } else {
        (bsdf.eval(wo, wi), Vec3::ZERO)
    }
}

/// A sampled direction at a surface, in its shading frame.
pub(super) struct DirectionSample {
    pub wi_l: Vec3,
    /// BSDF value.
    pub f: Vec3,
    /// Pdf in solid angle.
    pub pdf: f32,
}

impl World {
    /// A light sample's numbers, in the order every path draws them: the choice between the
    /// environment and the area lights, then the point. Starts loading an alias-table light's
    /// first bin (nothing for the inverse CDFs `relight render` builds).
    #[inline(always)]
    pub(super) fn light_numbers(&self, rng: &mut Sampler) -> (f32, Vec2) {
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
    pub(super) fn facing_at(&self, sf: &Surface, wo: Vec3, strategy: Strategy, secondary: Option<f32>) -> Facing {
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
    pub(super) fn punctual<O: Observer>(
        &self,
        v: &Shading,
        beta: Vec3,
        rays: &mut u64,
        labels: &O::Labels,
        obs: &mut O,
    ) -> Vec3 {
        let (sf, wo_l, sigma) = (v.sf, v.wo_l, v.sigma);
        let mut sum = Vec3::ZERO;
        for pl in &self.scene.lights {
            let crate::light::punctual::Incident { wi, dist, li } = pl.incident(sf.p);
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
            if !self.occluded(org, wi, tmax) {
                let tr = transmittance(sf.medium_after(wi, sigma), dist);
                let c = beta * f * tr * wi_l.z.abs() * li;
                sum += c;
                if O::LABELS {
                    add_split(obs, labels, Event::Lpoint, c, Lobes::of(&sf.bsdf, wo_l, wi_l, f));
                }
            }
        }
        sum
    }

    /// Pdf (solid angle) with which light sampling picks direction `wi` towards an emissive
    /// triangle point `q` with normal `nq`, seen from `p`.
    #[inline]
    pub(super) fn area_pdf_solid(&self, tri: u32, p: Vec3, q: Vec3, nq: Vec3) -> f32 {
        let d = q - p;
        let dist2 = d.length_squared();
        let cos = (d.normalize().dot(nq)).abs();
        if cos <= 0.0 {
            return 0.0;
        }
        (1.0 - self.p_env) * self.area.pdf_area(tri) * dist2 / cos
    }

    /// Next-event estimation at vertex `v` with throughput `beta`: the light `n` chooses
    /// (the environment from distribution `facing`, or a point on an area light), weighted by
    /// MIS against BSDF sampling; `rays` counts the shadow ray.
    #[inline(always)]
    pub(super) fn light_sample<O: Observer>(
        &self,
        v: &Shading,
        beta: Vec3,
        facing: Facing,
        n: LightNumbers,
        rays: &mut u64,
    ) -> Lit {
        if n.u_sel < self.p_env {
            let s = match n.env {
                Some(s) => s,
                None => self.env.sample_facing(facing, n.u_sel / self.p_env, n.u),
            };
            match s {
                Some(s) => self.env_light_sample::<O>(v, beta, s, rays),
                None => Lit::NONE,
            }
        } else {
            self.area_light_sample::<O>(v, beta, (n.u_sel - self.p_env) / (1.0 - self.p_env), n.u, rays)
        }
    }

    /// The environment sample `s` at `v`.
    #[inline(always)]
    fn env_light_sample<O: Observer>(&self, v: &Shading, beta: Vec3, s: EnvSample, rays: &mut u64) -> Lit {
        let sf = v.sf;
        let wi_l = sf.to_local(s.dir);
        if !sf.side_ok(s.dir, wi_l) {
            return Lit::NONE;
        }
        let (f, fd) = if v.cut {
            let f = sf.bsdf.eval_diffuse(v.wo_l, wi_l);
            (f, f)
        } else {
            eval::<O>(&sf.bsdf, v.wo_l, wi_l)
        };
        if f == Vec3::ZERO {
            return Lit::NONE;
        }
        *rays += 1;
        let org = self.offset(sf.p, sf.ng, s.dir);
        if self.occluded(org, s.dir, f32::INFINITY) {
            return Lit::NONE;
        }
        let pl = self.p_env * s.pdf;
        let w = mis_weight(v.strategy, Technique::Light, pl, sf.bsdf.pdf(v.wo_l, wi_l));
        let tr = transmittance(sf.medium_after(s.dir, v.sigma), f32::INFINITY);
        let c = beta * f * tr * wi_l.z.abs() * s.radiance * (w / pl);
        Lit::new::<O>(c, Event::Lenv, sf, wi_l, f, fd)
    }

    /// A point on an area light, chosen by numbers `u_sel` (rescaled to [0, 1)) and `u`, at `v`.
    #[inline(always)]
    fn area_light_sample<O: Observer>(&self, v: &Shading, beta: Vec3, u_sel: f32, u: Vec2, rays: &mut u64) -> Lit {
        let sf = v.sf;
        let Some(s) = self.area.sample(&self.scene, u_sel, u) else {
            return Lit::NONE;
        };
        let dvec = s.p - sf.p;
        let dist2 = dvec.length_squared();
        let dir = dvec / dist2.sqrt();
        let cos_l = -dir.dot(s.n);
        let m = self.material(s.tri);
        let facing = cos_l > 0.0 || m.double_sided;
        let wi_l = sf.to_local(dir);
        if !(facing && sf.side_ok(dir, wi_l)) {
            return Lit::NONE;
        }
        let mut le = m.emissive;
        if let Some(tx) = &m.emissive_tex {
            let vi = self.scene.mesh.tri(s.tri).v;
            le *= self.texture_at(vi, Vec3::new(1.0 - s.uv.x - s.uv.y, s.uv.x, s.uv.y), tx).truncate();
        }
        let (f, fd) = eval::<O>(&sf.bsdf, v.wo_l, wi_l);
        if f == Vec3::ZERO || le == Vec3::ZERO {
            return Lit::NONE;
        }
        *rays += 1;
        let org = self.offset(sf.p, sf.ng, dir);
        let dist = dist2.sqrt();
        let tmax = dist * (1.0 - 1e-4) - self.eps;
        if self.occluded(org, dir, tmax) {
            return Lit::NONE;
        }
        let pl = (1.0 - self.p_env) * s.pdf_area * dist2 / cos_l.abs();
        let w = mis_weight(v.strategy, Technique::Light, pl, sf.bsdf.pdf(v.wo_l, wi_l));
        let tr = transmittance(sf.medium_after(dir, v.sigma), dist);
        let c = beta * f * tr * wi_l.z.abs() * le * (w / pl);
        Lit::new::<O>(c, Event::Larea, sf, wi_l, f, fd)
    }

    /// Whether anything that counts blocks the segment from `org` along `dir` up to `tmax`.
    #[inline(always)]
    pub(super) fn occluded(&self, org: Vec3, dir: Vec3, tmax: f32) -> bool {
        self.accel.occluded(org, dir, 0.0, tmax, |t, u, v| self.accept(t, u, v))
    }

    /// The direction a path continues in from `sf` (towards local `wo_l`), with numbers from
    /// `rng`: the BSDF's own sampling, or for the cosine and uniform strategies a hemisphere
    /// direction (both hemispheres, each with probability ½, where the surface transmits).
    /// `None` where the path ends.
    #[inline(always)]
    pub(super) fn continue_direction(
        &self,
        sf: &Surface,
        wo_l: Vec3,
        strategy: Strategy,
        rng: &mut Sampler,
    ) -> Option<DirectionSample> {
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
            _ => {
                let s = sf.bsdf.sample(wo_l, u_lobe, u)?;
                (s.wi, s.f, s.pdf)
            }
        };
        (pdf > 0.0 && wi_l.z != 0.0).then_some(DirectionSample { wi_l, f, pdf })
    }
}
