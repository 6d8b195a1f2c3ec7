//! The path loop: a camera ray's first hit shared by split paths ([`World::li`]), then each
//! path vertex by vertex, with forks past sharp chains and Russian roulette.

use super::direct::{mis_weight, FirstNee, LightNumbers, Shading, Technique, MAX_STAGED};
use super::observe::{add_split, Lobes, Observer, Unobserved};
use super::shading::{transmittance, Surface};
use super::{Background, Settings, World};
use crate::accel::Hit;
use crate::light::Facing;
use crate::render::lpe::Event;
use crate::sampling::sobol::Sampler;
use glam::{Vec2, Vec3};

/// Where a path starts: the camera ray's hit, seen along `-wo` (local `wo_l`).
pub(super) struct PathStart<'a> {
    pub sf: &'a Surface,
    pub wo: Vec3,
    pub wo_l: Vec3,
}

/// Where a path's rays are counted and what it tells its observer.
pub(super) struct Sink<'a, O> {
    pub rays: &'a mut u64,
    pub obs: &'a mut O,
}

/// A camera ray's unit direction and its closest hit ([`World::camera_hit`]).
#[derive(Clone, Copy)]
pub(crate) struct CameraRay {
    pub d: Vec3,
    pub first: Option<Hit>,
}

/// The state of a path between vertices: what the next vertex needs from the ones before. A
/// fork keeps a copy for each of its paths to start from.
#[derive(Clone)]
struct PathState<L: Copy> {
    /// Throughput.
    beta: Vec3,
    /// The labels of the events so far ([`super::observe`]).
    labels: L,
    /// Pdf of the last BSDF sample (for MIS at the emitter it hits).
    prev_pdf: f32,
    /// The environment distribution light sampling used at the last vertex.
    prev_facing: Facing,
    /// The last vertex.
    prev_p: Vec3,
    /// Absorption coefficient of the medium the current segment runs through.
    sigma: Vec3,
    /// Direction towards the last vertex, world and shading frame.
    wo: Vec3,
    wo_l: Vec3,
    /// The segment that reached the current vertex (1: the camera ray).
    depth: u32,
}

/// The state of a path at the vertex where it forks ([`World::path_from`]).
struct Fork<L: Copy> {
    state: PathState<L>,
    surface: Surface,
    rng: Sampler,
    /// The next of the fork's paths to start.
    next: u32,
}

impl World {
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
        self.li_seen(CameraRay { d, first }, paths, sampler, st, rays, &mut Unobserved)
    }

    /// [`Self::li`], telling `obs` what the path sees: the first hit's surface (for the data
    /// passes, which then need no surface evaluation of their own) and each contribution with
    /// its labels (for the light-path passes).
    #[inline]
    pub(crate) fn li_seen<O: Observer>(
        &self,
        ray: CameraRay,
        paths: u32,
        sampler: impl Fn(u32) -> Sampler,
        st: &Settings,
        rays: &mut u64,
        obs: &mut O,
    ) -> Vec3 {
        let CameraRay { d, first } = ray;
        *rays += 1;
        let eye = obs.eye();
        let Some(hit) = first else {
            let c = match self.background {
                Background::Probe => self.env.radiance_smooth(d),
                Background::Color(c) => c,
            };
            if O::LABELS {
                obs.add(&eye, Event::Lenv, c);
            }
            return c;
        };
        let wo = -d;
        let sf = self.surface(hit.tri, hit.uv, wo);
        obs.first_hit(self, &sf, &ray);
        // Seen directly: light sampling never competes for it.
        let mut l = sf.emission;
        if O::LABELS && l != Vec3::ZERO {
            obs.add(&eye, Event::Larea, l);
        }
        if st.max_depth <= 1 || sf.unlit {
            return l;
        }
        let wo_l = sf.to_local(wo);
        if wo_l.z <= 0.0 {
            return l;
        }
        // The camera is outside every volume.
        let v = Shading { sf: &sf, wo_l, sigma: Vec3::ZERO, cut: false, strategy: st.strategy };
        l += self.punctual(&v, Vec3::ONE, rays, &eye, obs);
        let paths = paths.max(1);
        obs.set_scale(1.0 / paths as f32);
        let sum = self.split_paths(&PathStart { sf: &sf, wo, wo_l }, paths, sampler, st, true, &mut Sink { rays, obs });
        obs.set_scale(1.0);
        l + sum / paths as f32
    }

    /// The sum of `paths` paths from the camera ray's hit, path `k` with the numbers of
    /// `sampler(k)`; with `staged` (at most [`MAX_STAGED`] paths) their first light samples are
    /// drawn ahead, which gives the same sum to the bit.
    pub(super) fn split_paths<O: Observer>(
        &self,
        start: &PathStart,
        paths: u32,
        sampler: impl Fn(u32) -> Sampler,
        st: &Settings,
        staged: bool,
        out: &mut Sink<O>,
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
            let facing = self.facing_at(start.sf, start.wo, st.strategy, None);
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
                sum += self.path_or_forks(start, rng, st, Some(first), fork, out);
            }
        } else {
            for k in 0..paths {
                sum += self.path_or_forks(start, &mut sampler(k), st, None, fork, out);
            }
        }
        sum
    }

    /// [`Self::path_from`], compiled without the forks where `fork` is 1.
    #[inline(always)]
    fn path_or_forks<O: Observer>(
        &self,
        start: &PathStart,
        rng: &mut Sampler,
        st: &Settings,
        first: Option<&FirstNee>,
        fork: u32,
        out: &mut Sink<O>,
    ) -> Vec3 {
        match fork {
            1 => self.path_from::<false, O>(start, rng, st, first, 1, out),
            _ => self.path_from::<true, O>(start, rng, st, first, fork, out),
        }
    }

    /// The rest of a path from the camera ray's hit: light sampling and BSDF sampling there,
    /// then segment after segment as far as `st.max_depth`, with throughput 1 at the hit.
    /// `first`: the path's first light sample, if [`Self::li`] drew it ahead. With `FORKS`, a
    /// path whose bounces so far all took sharp lobes forks into `fork` paths at its first
    /// vertex that is not glossy-only ([`Settings::fork`]): the state there is kept, and each
    /// fork restarts from it with `β / fork` and numbers of its own ([`Sampler::fork`]) once the
    /// one before has ended.
    fn path_from<const FORKS: bool, O: Observer>(
        &self,
        start: &PathStart,
        rng: &mut Sampler,
        st: &Settings,
        first: Option<&FirstNee>,
        fork: u32,
        out: &mut Sink<O>,
    ) -> Vec3 {
        let mut l = Vec3::ZERO;
        // `prev_*` are set at every bounce before they are read; the camera is outside every
        // volume.
        let mut ps = PathState {
            beta: Vec3::ONE,
            labels: out.obs.eye(),
            prev_pdf: 0.0,
            prev_facing: Facing::ANY,
            prev_p: Vec3::ZERO,
            sigma: Vec3::ZERO,
            wo: start.wo,
            wo_l: start.wo_l,
            depth: 1,
        };
        let strategy = st.strategy;
        let mut owned;
        let mut sf = start.sf;
        // Caustics traced from the light: where the second vertex is a caster and the first a
        // receiver of its caustics, the caster's glossy lobe lights nothing directly here
        // ([`super::caustics`]). `escape` is the share of the BSDF sample's throughput its other
        // lobes carry, for the ray that leaves the caster.
        let mut escape;
        // Whether every bounce so far took a sharp lobe (glossy-only, sharper than
        // `CAUSTIC_ALPHA`): the first vertex past such a chain splits into `fork` paths.
        let mut sharp = FORKS && fork > 1;
        let mut forked: Option<Fork<O::Labels>> = None;
        loop {
            loop {
                if FORKS && sharp && ps.depth >= 2 && !sf.bsdf.only_glossy() {
                    sharp = false;
                    forked = Some(Fork { state: ps.clone(), surface: sf.clone(), rng: rng.clone(), next: 1 });
                    ps.beta /= fork as f32;
                    *rng = rng.fork(0, fork);
                }
                let cut = st.caustics && ps.depth == 2 && self.photons_carry_lobe(sf, start.sf);
                // At the surface of segment `depth`, its emission and punctual lights counted.
                // Next-event estimation.
                let staged = first.filter(|_| ps.depth == 1);
                let facing = match staged {
                    Some(f) => f.facing,
                    // Where the photons carry the caster's glossy lobe, light sampling is for its
                    // diffuse lobe alone: the cosine set, as at a camera hit.
                    None => self.facing_at(sf, ps.wo, strategy, (ps.depth >= 2 && !cut).then_some(ps.wo_l.z)),
                };
                let numbers = match staged {
                    Some(f) => Some(LightNumbers { u_sel: f.u_sel, u: f.u, env: Some(f.env) }),
                    None => strategy.nee().then(|| {
                        let (u_sel, u) = self.light_numbers(rng);
                        LightNumbers { u_sel, u, env: None }
                    }),
                };
                if let Some(n) = numbers {
                    let v = Shading { sf, wo_l: ps.wo_l, sigma: ps.sigma, cut, strategy };
                    let lit = self.light_sample::<O>(&v, ps.beta, facing, n, out.rays);
                    l += lit.c;
                    if O::LABELS && lit.c != Vec3::ZERO {
                        add_split(out.obs, &ps.labels, lit.light, lit.c, lit.lobes);
                    }
                }
                // Continue the path.
                let Some(s) = self.continue_direction(sf, ps.wo_l, strategy, rng) else { break };
                let wi = sf.to_world(s.wi_l);
                if !sf.side_ok(wi, s.wi_l) {
                    break;
                }
                escape = cut.then(|| escape_share(sf, ps.wo_l, &s));
                if O::LABELS {
                    let e = Lobes::of(&sf.bsdf, ps.wo_l, s.wi_l, s.f).sampled(s.wi_l, ps.depth);
                    ps.labels = out.obs.scatter(&ps.labels, e);
                }
                ps.beta *= s.f * (s.wi_l.z.abs() / s.pdf);
                if ps.beta == Vec3::ZERO || !ps.beta.is_finite() {
                    break;
                }
                sharp = FORKS && sharp && sf.bsdf.only_glossy() && sf.bsdf.caster_alpha().is_some();
                if ps.depth + 1 >= st.rr_depth && !survives_roulette(&mut ps.beta, rng) {
                    break;
                }
                ps.sigma = sf.medium_after(wi, ps.sigma);
                ps.prev_pdf = s.pdf;
                ps.prev_facing = facing;
                ps.prev_p = sf.p;
                let o = self.offset(sf.p, sf.ng, wi);
                let d = wi;
                // If the ray escapes, its radiance and pdf are read from here: start loading them
                // while the ray is traced.
                self.env.prefetch(d);
                ps.depth += 1;
                // Segment `depth`.
                *out.rays += 1;
                let Some(hit) = self.accel.closest(o, d, 0.0, f32::INFINITY, |t, u, v| self.accept(t, u, v)) else {
                    let c = self.escaped(&mut ps, d, strategy) * escape.unwrap_or(Vec3::ONE);
                    l += c;
                    if O::LABELS {
                        out.obs.add(&ps.labels, Event::Lenv, c);
                    }
                    break;
                };
                if ps.sigma != Vec3::ZERO {
                    ps.beta *= transmittance(ps.sigma, hit.t);
                }
                ps.wo = -d;
                owned = self.surface(hit.tri, hit.uv, ps.wo);
                sf = &owned;
                if sf.emission != Vec3::ZERO {
                    let c = self.emission_found(hit.tri, sf, &ps, strategy);
                    l += c;
                    if O::LABELS {
                        out.obs.add(&ps.labels, Event::Larea, c);
                    }
                }
                if ps.depth >= st.max_depth || sf.unlit {
                    break;
                }
                ps.wo_l = sf.to_local(ps.wo);
                if ps.wo_l.z <= 0.0 {
                    break;
                }
                let v = Shading { sf, wo_l: ps.wo_l, sigma: ps.sigma, cut: false, strategy };
                l += self.punctual(&v, ps.beta, out.rays, &ps.labels, out.obs);
            }
            // A path ended: the next of the fork's paths, if any, from the fork's vertex.
            let Some(f) = forked.as_mut().filter(|f| FORKS && f.next < fork) else { break };
            ps = f.state.clone();
            ps.beta = f.state.beta / fork as f32;
            owned = f.surface.clone();
            sf = &owned;
            *rng = f.rng.fork(f.next, fork);
            f.next += 1;
        }
        l
    }

    /// Whether the photons carry the light that caster `sf`'s glossy lobe reflects onto the
    /// camera ray's hit `receiver` ([`super::caustics`]): then light sampling at `sf` is for
    /// its other lobes, and a ray that leaves it brings back only their share.
    #[inline]
    fn photons_carry_lobe(&self, sf: &Surface, receiver: &Surface) -> bool {
        sf.bsdf.caster_alpha().is_some_and(|a| receiver.bsdf.receives_from(a))
            && self.casters.as_ref().is_some_and(|c| c.contains(sf.p))
    }

    /// The emission of the surface `sf` a BSDF sample's ray hit (triangle `tri`), with the
    /// path's throughput and its MIS weight against light sampling. Emitters that light sampling
    /// cannot pick (unlit surfaces) always count in full.
    #[inline(always)]
    fn emission_found<L: Copy>(&self, tri: u32, sf: &Surface, ps: &PathState<L>, strategy: super::Strategy) -> Vec3 {
        let pl = self.area_pdf_solid(tri, ps.prev_p, sf.p, sf.ng);
        let w = if pl <= 0.0 { 1.0 } else { mis_weight(strategy, Technique::Bsdf, ps.prev_pdf, pl) };
        ps.beta * sf.emission * w
    }

    /// What a path's ray that escapes along `d` brings back, before the caustics' `escape`
    /// share: the environment's radiance with the path's throughput (after absorption over an
    /// infinite path, from inside an open volume), weighted by MIS against light sampling.
    #[inline(always)]
    fn escaped<L: Copy>(&self, ps: &mut PathState<L>, d: Vec3, strategy: super::Strategy) -> Vec3 {
        if ps.sigma != Vec3::ZERO {
            ps.beta *= transmittance(ps.sigma, f32::INFINITY);
        }
        let (le, pdf) = self.env.radiance_pdf_facing(d, ps.prev_facing);
        let w = mis_weight(strategy, Technique::Bsdf, ps.prev_pdf, self.p_env * pdf);
        if w > 0.0 {
            ps.beta * le * w
        } else {
            Vec3::ZERO
        }
    }
}

/// Russian roulette: the path goes on with probability `q = min(max(β), 0.95)` and its
/// throughput is divided by `q`; `false` ends it.
#[inline(always)]
fn survives_roulette(beta: &mut Vec3, rng: &mut Sampler) -> bool {
    let q = beta.max_element().min(0.95);
    if rng.next_1d() >= q {
        return false;
    }
    *beta /= q;
    true
}

/// The share of BSDF sample `s`'s throughput at a caster that its lobes other than the glossy
/// one carry, per channel: what a ray leaving the caster brings back where the photons carry
/// the glossy lobe's caustic.
#[inline]
fn escape_share(sf: &Surface, wo_l: Vec3, s: &super::direct::DirectionSample) -> Vec3 {
    let d = sf.bsdf.eval_diffuse(wo_l, s.wi_l);
    let share = |f: f32, d: f32| if f > 0.0 { (d / f).min(1.0) } else { 0.0 };
    Vec3::new(share(s.f.x, d.x), share(s.f.y, d.y), share(s.f.z, d.z))
}
