//! Caustics traced from the light: environment light that a sharp glossy lobe (a polished
//! metal, a glossy plastic) reflects onto a rough surface the camera sees.
//!
//! A path tracer finds such light only when the rough surface's BSDF sample happens to hit the
//! small patch of the glossy object that mirrors the sun towards it; the rest of its samples
//! see nothing there, so the light arrives as rare, bright samples (ground → polished copper →
//! sun on the demo; the glossy sphere's reflections on the ground in the refs plane-and-sphere
//! scene). From
//! the light the same paths are easy: a photon from the sun that hits the glossy object and
//! is reflected by its lobe lands on the ground, and connects to the camera there.
//!
//! **The partition** (Veach 1997, §10.2: any split of path space between estimators is
//! unbiased if each path is counted by exactly one). Paths `camera → x₁ → x₂ → environment`
//! where
//! - `x₂` is a *caster* ([`crate::bsdf::Bsdf::caster_alpha`]: a core BSDF whose GGX lobe has
//!   `α₂ <` [`crate::bsdf::CAUSTIC_ALPHA`]), and
//! - `x₁`, the camera ray's hit, is a *receiver* of its caustics
//!   ([`crate::bsdf::Bsdf::receives_from`]: a core BSDF that is no caster and whose lobes
//!   are at least [`crate::bsdf::CAUSTIC_RATIO`] times wider, `α₁ ≥ max(0.1, 4 α₂)`, or with
//!   no glossy lobe: the ground), and
//! - `x₂` lies in one of the spheres photons are aimed at ([`Casters::contains`]),
//!
//! carry `f₁ · f₂ᵍ` through this module, with `f₂ᵍ` the caster's glossy lobe
//! ([`crate::bsdf::Bsdf::eval_glossy`]); the path tracer counts the rest of `f₂` (its diffuse
//! lobe) on those paths, and every other path in full (`World::path_from`). Area and
//! punctual lights are the path tracer's alone.
//!
//! **Aiming** ([`World::aim_caustics`]). Before a render a pilot of up to 64² camera rays, one
//! BSDF sample from each hit, finds the caster points that receivers the camera sees look at.
//! Per caster material photons are aimed at the material's bounding sphere, or, when that is
//! more than twice the size of the points' own, at 1.5 times the points' sphere. A pilot of
//! 1024 photons then checks that at least 3% of them reach the camera ([`MIN_YIELD`]). A caster's points
//! outside every sphere stay with the path tracer, so aiming only where receivers look
//! (rather than at the whole caster: a glossy floor) costs no bias. The pilot's numbers are
//! its own, so the spheres depend on the scene, camera and seed only, as the edge mask does.
//!
//! **A photon** (`World::caustic_photon`):
//! 1. A direction `ω` towards the environment with pdf `p(ω) = (1 − u) p_env(ω) + u / 4π`,
//!    `u =` [`UNIFORM_SHARE`] (the light's own distribution may leave dim texels out when it is
//!    MIS-compensated; the uniform share keeps every direction possible).
//! 2. A caster's bounding sphere `k` with probability `P_k ∝ r_k²`, a point `q` uniform on its
//!    disk across `ω`, and the ray from far beyond `q` along `−ω`. Its line density on the
//!    plane across `ω` is `ρ = Σ_i P_i / (π r_i²)` over the disks it crosses (they may
//!    overlap). The first hit `x₂` must be a caster.
//! 3. A direction `ω₁` from the glossy lobe's visible normals at `x₂` (Heitz 2018), pdf `p_g`,
//!    then `x₁`, the first hit along it, which must be a receiver the camera sees.
//!
//! With `G`-less area measures, the photon's estimate of pixel `j` is (derived from the path
//! integral of the path tracer's measure: film point, `dω₁` at `x₁`, `dω` at `x₂`)
//!
//! `L(ω) f₂ᵍ f₁ · [cosₛ(x₂, ω) cos_g(x₂, ω₁) / cos_g(x₂, ω)] · [cosₛ(x₁, ω₁) / cos_g(x₁, ω₁)]
//!   · cos_g(x₁, eye) / (d² A cos³θ) · 1/(ρ p(ω) p_g) · W H`,
//!
//! `cosₛ` against the shading normal, `cos_g` against the geometric one (the two ratios are
//! Veach's shading-normal corrections, §5.3, and are 1 on flat triangles), `d` the distance
//! from `x₁` to the eye and `1 / (A cos³θ)` the film's importance
//! ([`crate::scene::CameraRays::film_point_of`]). A pass of `n` samples traces `n · M`
//! photons, `M = photons · W H` ([`Settings::photons`], [`PHOTONS_PER_PIXEL`] by default), and
//! adds each one's estimate divided by `M` to its pixel's sum of samples; the photons of a pass
//! are consecutive points of one Owen-scrambled Sobol sequence, so that their directions and
//! disk points are stratified together. Every side and visibility test of the path tracer on
//! the same path is made here too, so the two estimators meet exactly (tests/caustics.rs).

use super::{Settings, World};
use crate::bsdf::microfacet;
use crate::sampling::distrib::Distribution1D;
use crate::sampling::sobol::Sampler;
use crate::sampling::warp::{concentric_disk, orthonormal_basis, uniform_sphere};
use crate::scene::CameraRays;
use glam::{Vec2, Vec3};

/// Share of photon directions drawn uniformly over the sphere.
pub const UNIFORM_SHARE: f32 = 0.1;

/// Photons per pixel and sample by default (`relight render --photons`).
pub const PHOTONS_PER_PIXEL: f32 = 0.25;

/// Where photons are aimed: spheres around the caster points that receivers the camera sees
/// look at ([`World::aim_caustics`]). The partition counts only paths whose caster vertex lies
/// in one of them ([`Self::contains`]), so a caster reflecting light where no receiver looks
/// (a glossy floor 100 m wide under a small ceiling) costs no photons.
#[derive(Clone, Debug)]
pub struct Casters {
    /// Centre and radius of each sphere (one per caster material the pilot saw).
    spheres: Vec<(Vec3, f32)>,
    /// Each sphere's probability, `∝ r²`.
    choice: Distribution1D,
    /// Centre and radius of the whole scene's bounding sphere (photons start outside it).
    scene: (Vec3, f32),
}

/// Most camera rays of the pilot per film edge ([`World::aim_caustics`]): 64, or one per 4 × 4
/// pixels on smaller images (48 at 256 × 144), at least 16.
pub const PILOT_RAYS: usize = 64;

/// BSDF samples per pilot camera ray. One aims as 4 do: the same images to the bit on the
/// refs plane and sphere (40 seeds), the demo at 256 × 144 (80 seeds), 256² and 960 × 540,
/// the materials scene, the Cornell box, ClearCoatTest, DamagedHelmet and FlightHelmet, for a
/// quarter of the pilot's BSDF rays (`docs/design.md`, "Caustics from the light"). Fewer
/// camera rays do not: at one per 8 × 8 pixels a caster can get so few points that their
/// sphere replaces its material's (demo seed 28: 4 points instead of 26).
pub const PILOT_PATHS: u32 = 1;

/// Photons of the pilot ([`World::aim_caustics`]).
pub const PILOT_PHOTONS: u32 = 1024;

/// Pilot photons traced between checks of whether the count has decided
/// ([`World::aim_caustics`]).
const PILOT_BLOCK: u32 = 128;

/// The least share of the pilot's photons that must reach the camera for a render to trace
/// photons. Measured (8192 pilot photons under the forest probe): the refs plane and sphere
/// 18.7%, the demo 16.5%, DamagedHelmet 0.8% (where photons cost 17% more time for the same
/// error; `docs/design.md`, "Caustics from the light").
pub const MIN_YIELD: f32 = 0.03;

impl Casters {
    /// Casters of the given bounding spheres (centre, radius), in a scene bounded by sphere
    /// `scene`; `None` without a sphere of positive radius.
    pub fn from_spheres(spheres: Vec<(Vec3, f32)>, scene: (Vec3, f32)) -> Option<Casters> {
        let area: Vec<f32> = spheres.iter().map(|s| s.1 * s.1).collect();
        let total: f32 = area.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return None;
        }
        Some(Casters { choice: Distribution1D::new(&area), spheres, scene })
    }

    /// A line along `dir` (unit) aimed at the casters: sphere `k` chosen by `u_k` with
    /// probability `P_k ∝ r_k²`, a point `q` uniform on its disk across `dir` (concentric map
    /// of `u`). Returns `q` and the line's density per unit area of the plane across `dir`,
    /// [`Self::line_density`].
    pub(crate) fn sample_line(&self, dir: Vec3, u_k: f32, u: Vec2) -> (Vec3, f32) {
        let k = self.choice.sample_discrete(u_k).index;
        let (c, r) = self.spheres[k];
        let (e1, e2) = orthonormal_basis(dir);
        let disk = concentric_disk(u) * r;
        let q = c + e1 * disk.x + e2 * disk.y;
        (q, self.line_density(q, dir))
    }

    /// Whether `p` lies in one of the spheres: a caster vertex there belongs to the photons.
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        self.spheres.iter().any(|&(c, r)| p.distance_squared(c) <= r * r)
    }

    /// The spheres (centre, radius).
    pub fn spheres(&self) -> &[(Vec3, f32)] {
        &self.spheres
    }

    /// Density, per unit area of the plane across `dir`, of the line through `q` along `dir`:
    /// `Σ P_i / (π r_i²)` over the disks it crosses.
    pub(crate) fn line_density(&self, q: Vec3, dir: Vec3) -> f32 {
        let mut rho = 0.0;
        for (i, &(c, r)) in self.spheres.iter().enumerate() {
            let v = c - q;
            let off = v - dir * v.dot(dir);
            if off.length_squared() < r * r {
                rho += self.choice.pmf(i) / (std::f32::consts::PI * r * r);
            }
        }
        rho
    }
}

impl World {
    /// Aims the caustics' photons for renders through `cam` at `w × h` (and turns them on;
    /// `casters` is `None` after it when no caster is in sight of a receiver): a pilot of up to
    /// [`PILOT_RAYS`]² camera rays, each with [`PILOT_PATHS`] BSDF samples from its hit, records
    /// the caster points that receivers see. Per caster material photons are aimed at the
    /// material's bounding sphere, or at 1.5 times the sphere of the points seen when the
    /// material's is more than twice that (a caster larger than what receivers see of it: a
    /// glossy floor). Then [`PILOT_PHOTONS`] photons are traced at them (in blocks, until the
    /// count decides); if fewer than [`MIN_YIELD`] of them reach the camera, none will be. The
    /// pilot's numbers are its own (from `seed`), so the spheres, like the edge mask, depend
    /// on the scene, camera and seed only: each render's estimate is unbiased for them, and a
    /// resumed render aims the same.
    pub fn aim_caustics(&mut self, cam: &crate::scene::Camera, w: usize, h: usize, seed: u64) {
        let edge = (((w * h) as f64 / 16.0).sqrt() as usize).clamp(16, PILOT_RAYS);
        self.casters = self.caustic_targets(&cam.rays(w as f32 / h.max(1) as f32), edge, seed);
    }

    fn caustic_targets(&self, cam: &CameraRays, edge: usize, seed: u64) -> Option<Casters> {
        use crate::sampling::rng::{mix64, Rng};
        use rayon::prelude::*;
        if !cam.is_perspective() || self.env.is_black() {
            return None;
        }
        let accept = |t: u32, u: f32, v: f32| self.accept(t, u, v);
        let seen: Vec<(u32, Vec3)> = (0..edge * edge)
            .into_par_iter()
            .flat_map_iter(|i| {
                let mut rng = Rng::new(mix64(seed ^ 0x7069_6c6f_7400_0000 ^ i as u64));
                let film = (Vec2::new((i % edge) as f32, (i / edge) as f32) + rng.next_vec2()) / edge as f32;
                let (o, d) = cam.ray(film);
                let mut out = Vec::new();
                let Some(hit) = self.camera_hit(o, d) else { return out };
                let x1 = self.surface(hit.tri, hit.uv, -d);
                let wo = x1.to_local(-d);
                // Only a hit that could receive from the sharpest caster.
                if x1.unlit || wo.z <= 0.0 || !x1.bsdf.receives_from(crate::bsdf::MIN_ALPHA) {
                    return out;
                }
                for _ in 0..PILOT_PATHS {
                    let (u_lobe, u) = (rng.next_f32(), rng.next_vec2());
                    let Some(s) = x1.bsdf.sample(wo, u_lobe, u) else { continue };
                    let wi = x1.to_world(s.wi);
                    if !x1.side_ok(wi, s.wi) {
                        continue;
                    }
                    let org = self.offset(x1.p, x1.ng, wi);
                    let Some(h2) = self.accel.closest(org, wi, 0.0, f32::INFINITY, accept) else { continue };
                    let x2 = self.surface(h2.tri, h2.uv, -wi);
                    if !x2.unlit && x2.bsdf.caster_alpha().is_some_and(|a| x1.bsdf.receives_from(a)) {
                        out.push((self.scene.mesh.material(h2.tri), x2.p));
                    }
                }
                out
            })
            .collect();
        let mut by_material: std::collections::BTreeMap<u32, Vec<Vec3>> = Default::default();
        for (m, p) in seen {
            by_material.entry(m).or_default().push(p);
        }
        // The whole caster (its material's bounding sphere) when the pilot's points span much
        // of it, else a sphere 1.5 times that of the points (a caster far larger than what
        // receivers see of it: a glossy floor).
        let mesh = &self.scene.mesh;
        let spheres = by_material
            .iter()
            .map(|(&m, pts)| {
                let (pc, pr) = bounding_sphere(pts.iter().copied());
                let corners = (0..mesh.len() as u32)
                    .filter(move |&t| mesh.material(t) == m)
                    .flat_map(move |t| mesh.tri(t).v.map(|k| mesh.position(k)));
                match bounding_sphere(corners) {
                    (c, r) if r <= 2.0 * pr => (c, r),
                    _ => (pc, 1.5 * pr),
                }
            })
            .collect();
        let (lo, hi) = self.bounds?;
        let casters = Casters::from_spheres(spheres, (0.5 * (lo + hi), 0.5 * (hi - lo).length() + 1e-3))?;
        // A pilot of photons: where too few reach the camera (a caster reflecting light where
        // the receivers it faces are out of view), photons would cost more than they save.
        // Traced in blocks, in photon order, until the count decides: the verdict is the one
        // all `PILOT_PHOTONS` give (a count only grows), for one or two blocks on the demo and
        // the plane (their 31st hit within 256 photons, seeds 0–3).
        let need = (MIN_YIELD * PILOT_PHOTONS as f32).ceil() as u32;
        let mut hits = 0u32;
        for block in (0..PILOT_PHOTONS).step_by(PILOT_BLOCK as usize) {
            if hits >= need || hits + (PILOT_PHOTONS - block) < need {
                break;
            }
            hits += (block..(block + PILOT_BLOCK).min(PILOT_PHOTONS))
                .into_par_iter()
                .map(|j| {
                    let mut rng =
                        Sampler::new(crate::sampling::sobol::SamplerKind::Random, seed ^ 0x7068_6f74, j as u64, 0);
                    let mut hit = 0;
                    self.trace_photon(&casters, cam, 1.0, &mut rng, |_, _, _| hit = 1);
                    hit
                })
                .sum::<u32>();
        }
        if hits < need {
            return None;
        }
        Some(casters)
    }

    /// Whether a render with settings `st` through `cam` traces caustics from the light: asked
    /// for (`st.photons > 0`), photons aimed (`casters`), a scene with casters and receivers, paths long enough to hold
    /// `camera → x₁ → x₂ → environment` (`max_depth ≥ 3`), a lit environment and a perspective
    /// camera. The path tracer leaves the caustics' paths out exactly when this holds.
    pub(crate) fn traces_caustics(&self, st: &Settings, cam: &CameraRays) -> bool {
        st.photons > 0.0 && self.casters.is_some() && st.max_depth >= 3 && !self.env.is_black() && cam.is_perspective()
    }

    /// Traces one photon with the numbers of `rng` and calls `splat(film point, estimate,
    /// diffuse share)` if it reaches the camera, the estimate as in the module's formula
    /// without the `1/M`, the share (per channel) the receiver's diffuse lobe carries of it
    /// (for the light-path passes: the path is `L S D E` for that share, `L S G E` for the
    /// rest). Returns the rays traced.
    pub(crate) fn caustic_photon(
        &self,
        cam: &CameraRays,
        pixels: f32,
        rng: &mut Sampler,
        splat: impl FnMut(Vec2, Vec3, Vec3),
    ) -> u64 {
        match &self.casters {
            Some(c) => self.trace_photon(c, cam, pixels, rng, splat),
            None => 0,
        }
    }

    /// [`Self::caustic_photon`] aimed at `casters`.
    fn trace_photon(
        &self,
        casters: &Casters,
        cam: &CameraRays,
        pixels: f32,
        rng: &mut Sampler,
        mut splat: impl FnMut(Vec2, Vec3, Vec3),
    ) -> u64 {
        let accept = |t: u32, u: f32, v: f32| self.accept(t, u, v);
        // 1. The direction towards the light.
        let u_mix = rng.next_1d();
        let u_dir = rng.next_2d();
        let dir = if u_mix < UNIFORM_SHARE {
            uniform_sphere(u_dir)
        } else {
            match self.env.sample(u_dir) {
                Some(s) => s.dir,
                None => return 0,
            }
        };
        let (le, pdf_env) = self.env.radiance_pdf(dir);
        let p_dir = (1.0 - UNIFORM_SHARE) * pdf_env + UNIFORM_SHARE / (4.0 * std::f32::consts::PI);
        if le == Vec3::ZERO || p_dir <= 0.0 {
            return 0;
        }
        // 2. The line towards a caster.
        let u_k = rng.next_1d();
        let (q, rho) = casters.sample_line(dir, u_k, rng.next_2d());
        if rho <= 0.0 {
            return 0;
        }
        let (sc, sr) = casters.scene;
        let far = (q - sc).length() + 2.0 * sr;
        let mut rays = 1;
        let Some(h2) = self.accel.closest(q + dir * far, -dir, 0.0, f32::INFINITY, accept) else { return rays };
        let x2 = self.surface(h2.tri, h2.uv, dir);
        if x2.unlit {
            return rays;
        }
        let Some(alpha) = x2.bsdf.caster_alpha() else { return rays };
        if !casters.contains(x2.p) {
            return rays;
        }
        let wl = x2.to_local(dir);
        // The path tracer's test for a light sample at x₂.
        if !x2.side_ok(dir, wl) {
            return rays;
        }
        // 3. The glossy lobe's direction towards x₁.
        let h = microfacet::sample_vndf(wl, alpha, rng.next_2d());
        let w1l = microfacet::reflect(wl, h);
        let to_x1 = x2.to_world(w1l);
        // x₂ seen from x₁ on the same side as the light (the path tracer's `wo_l.z > 0` there).
        if w1l.z <= 0.0 || to_x1.dot(x2.ng) <= 0.0 {
            return rays;
        }
        let p_g = microfacet::pdf_reflect(alpha, wl, w1l);
        let f2 = x2.bsdf.eval_glossy(w1l, wl);
        if p_g <= 0.0 || f2 == Vec3::ZERO {
            return rays;
        }
        let at_x2 = wl.z * to_x1.dot(x2.ng) / dir.dot(x2.ng);
        let beta = le * f2 * (at_x2 / (rho * p_dir * p_g));
        rays += 1;
        let org = self.offset(x2.p, x2.ng, to_x1);
        let Some(h1) = self.accel.closest(org, to_x1, 0.0, f32::INFINITY, accept) else { return rays };
        // Towards x₂ from x₁: the path tracer's BSDF sample there.
        let to_x2 = -to_x1;
        let x1 = self.surface(h1.tri, h1.uv, to_x2);
        if x1.unlit || !x1.bsdf.receives_from(alpha) {
            return rays;
        }
        let to_eye = cam.eye() - x1.p;
        let dist2 = to_eye.length_squared();
        let dist = dist2.sqrt();
        let to_eye = to_eye / dist;
        let cos_eye = to_eye.dot(x1.ng);
        let wo1 = x1.to_local(to_eye);
        let wi1 = x1.to_local(to_x2);
        // The camera on x₂'s side of x₁ (the same `front`), seen by the shading normal, and
        // the path tracer's test for its BSDF sample at x₁.
        if cos_eye <= 0.0 || wo1.z <= 0.0 || !x1.side_ok(to_x2, wi1) {
            return rays;
        }
        let Some((film, importance)) = cam.film_point_of(-to_eye) else { return rays };
        let f1 = x1.bsdf.eval(wo1, wi1);
        if f1 == Vec3::ZERO {
            return rays;
        }
        rays += 1;
        let org = self.offset(x1.p, x1.ng, to_eye);
        if self.accel.occluded(org, to_eye, 0.0, dist * (1.0 - 1e-4), accept) {
            return rays;
        }
        let at_x1 = wi1.z / to_x2.dot(x1.ng);
        let value = beta * f1 * (at_x1 * cos_eye * importance * pixels / dist2);
        if value.is_finite() {
            splat(film, value, super::observe::diffuse_share(x1.bsdf.diffuse_part(wo1, wi1), f1));
        }
        rays
    }
}

/// A sphere around points (at least one): the centre of their box, radius the farthest
/// point's distance from it (for a sphere's vertices, the sphere; half the box's diagonal
/// would be √3 times that), padded by 1% and a hair.
fn bounding_sphere(pts: impl Iterator<Item = Vec3> + Clone) -> (Vec3, f32) {
    let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
    for p in pts.clone() {
        lo = lo.min(p);
        hi = hi.max(p);
    }
    let c = 0.5 * (lo + hi);
    let r = pts.map(|p| p.distance_squared(c)).fold(0.0f32, f32::max).sqrt();
    (c, r * 1.01 + 1e-4 * (1.0 + hi.abs().max_element()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::chi2::{chi2_discrete, SIGNIFICANCE};
    use crate::sampling::rng::Rng;

    /// Two overlapping bounding spheres (radii 1 and ½, centres 0.8 apart) seen along a tilted
    /// direction.
    fn two_spheres() -> (Casters, Vec3) {
        let c = Casters::from_spheres(vec![(Vec3::ZERO, 1.0), (Vec3::new(0.8, 0.0, 0.0), 0.5)], (Vec3::ZERO, 3.0));
        (c.unwrap(), Vec3::new(0.1, 0.3, 1.0).normalize())
    }

    #[test]
    fn aimed_lines_follow_their_density() {
        // Chi-square of where 400k lines cross the plane across `dir` (24 × 24 cells) against
        // the density `line_density` claims, integrated over each cell by 64 × 64 midpoints
        // (edge cells are cut by the disks' rims, which the midpoints resolve to about 1/64 of
        // a cell: far inside the test's resolution at these counts).
        let (c, dir) = two_spheres();
        let (e1, e2) = orthonormal_basis(dir);
        let (n, lo, size) = (24usize, Vec2::new(-1.1, -1.1), 2.6f32);
        let cell = size / n as f32;
        let mut expected = vec![0.0f64; n * n];
        for (i, e) in expected.iter_mut().enumerate() {
            let (cx, cy) = ((i % n) as f32, (i / n) as f32);
            for s in 0..64 * 64 {
                let p =
                    lo + (Vec2::new(cx, cy) + Vec2::new((s % 64) as f32 + 0.5, (s / 64) as f32 + 0.5) / 64.0) * cell;
                *e += c.line_density(e1 * p.x + e2 * p.y, dir) as f64 * (cell * cell) as f64 / 4096.0;
            }
        }
        // A rim can clip a cell's corner between midpoints: such a cell, empty by the midpoints
        // but next to one that is not, gets half a midpoint's worth of the least density (the
        // big disk's alone, at its centre).
        let least = c.line_density(Vec3::ZERO, dir) as f64 * (cell * cell) as f64 / 4096.0;
        let covered: Vec<bool> = expected.iter().map(|&e| e > 0.0).collect();
        for (i, e) in expected.iter_mut().enumerate() {
            let (x, y) = (i % n, i / n);
            let near = [(0, 1), (2, 1), (1, 0), (1, 2)].iter().any(|&(dx, dy)| {
                (x + dx)
                    .checked_sub(1)
                    .zip((y + dy).checked_sub(1))
                    .is_some_and(|(a, b)| a < n && b < n && covered[b * n + a])
            });
            if *e == 0.0 && near {
                *e = 0.5 * least;
            }
        }
        let total: f64 = expected.iter().sum();
        assert!((total - 1.0).abs() < 0.01, "the density integrates to {total}");
        let mut rng = Rng::new(3);
        let mut counts = vec![0u64; n * n];
        for _ in 0..400_000 {
            let (q, rho) = c.sample_line(dir, rng.next_f32(), rng.next_vec2());
            assert!(rho > 0.0);
            let p = (Vec2::new(q.dot(e1), q.dot(e2)) - lo) / cell;
            assert!(p.x >= 0.0 && p.y >= 0.0 && p.x < n as f32 && p.y < n as f32, "{p}");
            counts[p.y as usize * n + p.x as usize] += 1;
        }
        let probs: Vec<f64> = expected.iter().map(|e| e / total).collect();
        let r = chi2_discrete(&counts, &probs);
        assert!(r.p_value > SIGNIFICANCE, "{r:?}");
    }

    #[test]
    fn aimed_lines_estimate_the_area_they_cover() {
        // E[1/ρ] over sampled lines is the area of the union of the two disks, in closed form
        // π r₁² + π r₂² minus their lens; within 4 standard errors (200k lines, about 0.1%).
        // Counting a point of the overlap with one disk's density only (a missed overlap)
        // overestimates it by 18%.
        let (c, dir) = two_spheres();
        let (r1, r2, d) = (1.0f64, 0.5f64, 0.8f64);
        let lens = r1 * r1 * ((d * d + r1 * r1 - r2 * r2) / (2.0 * d * r1)).acos()
            + r2 * r2 * ((d * d + r2 * r2 - r1 * r1) / (2.0 * d * r2)).acos()
            - 0.5 * ((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2)).sqrt();
        let area = std::f64::consts::PI * (r1 * r1 + r2 * r2) - lens;
        let mut rng = Rng::new(5);
        let n = 200_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let (_, rho) = c.sample_line(dir, rng.next_f32(), rng.next_vec2());
            let v = 1.0 / rho as f64;
            s += v;
            s2 += v * v;
        }
        let m = s / n as f64;
        let se = ((s2 / n as f64 - m * m) / n as f64).sqrt();
        assert!((m - area).abs() < 4.0 * se, "{m} ± {se} against {area}");
    }
}
