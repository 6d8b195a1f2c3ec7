//! The world a render traces: the scene, its BVH, its lights, and what a ray sees first.

use super::caustics;
use super::shading::{bary, base_colour, emission, metallic_roughness, transmission};
use super::Background;
use crate::accel::{Accel, Hit};
use crate::light::area::AreaLights;
use crate::light::{env_probability, EnvLight, LightSelect};
use crate::scene::{AlphaMode, Material, Scene, TexRef};
use glam::{Vec3, Vec4};

/// Everything the integrator needs, built once per render.
pub struct World {
    /// The scene.
    pub(crate) scene: Scene,
    /// Its BVH.
    pub(crate) accel: Accel,
    /// The environment light.
    pub(crate) env: EnvLight,
    /// The emissive triangles.
    pub(crate) area: AreaLights,
    /// Probability of choosing the environment in light sampling.
    pub(crate) p_env: f32,
    /// Background for camera rays.
    pub(crate) background: Background,
    /// Ray-offset scale (relative to the scene's size).
    pub(crate) eps: f32,
    /// True when no material has alpha (MASK or BLEND): every hit then counts, and the hit tests
    /// skip the per-triangle material lookup. Derived from `scene` when the world is built, as
    /// `accel` and `area` are.
    pub(crate) opaque: bool,
    /// Where the caustics' photons are aimed ([`caustics`], [`World::aim_caustics`]); `None`
    /// (no photons) until aimed, and when no caster is in sight of a receiver.
    pub(crate) casters: Option<caustics::Casters>,
    /// The scene's box, `None` without triangles: computed once when the world is built.
    pub(crate) bounds: Option<(Vec3, Vec3)>,
}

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

impl World {
    /// Builds the world of `scene` lit by `env` and the scene's emitters: the BVH (whose
    /// triangle order becomes the scene's, so hit indices need no mapping), the area lights,
    /// the light-selection probability, the ray-offset scale. No caustics until
    /// [`World::aim_caustics`].
    pub fn build(mut scene: Scene, env: EnvLight, select: LightSelect, background: Background) -> World {
        let (accel, order) = Accel::build(&scene.mesh.triangles().collect::<Vec<_>>());
        scene.mesh.reorder_tris(&order);
        let area = AreaLights::new(&scene);
        let bounds = scene.bounds();
        let (radius, size) = match bounds {
            Some((lo, hi)) => (0.5 * (hi - lo).length(), (hi - lo).abs().max_element()),
            None => (1.0, 1.0),
        };
        let p_env = env_probability(select, crate::image::luminance(env.power()) as f64, area.power, radius);
        let opaque = scene.materials.iter().all(|m| m.alpha == AlphaMode::Opaque);
        let casters = None;
        let eps = 1e-5 * size.max(1e-3) / (1.0 + size) + 1e-6;
        World { scene, accel, env, area, p_env, background, eps, opaque, casters, bounds }
    }

    /// Rotates the environment about +Y by `rotate_y_deg` and scales it by `intensity`, without
    /// rebuilding its distributions (a turntable's frames). Light selection keeps its
    /// probabilities: rotation does not change the probe's power, and they were made for the
    /// intensity the world was built with.
    pub fn set_env_rotation(&mut self, rotate_y_deg: f32) {
        let scale = self.env.intensity();
        self.env.set_transform(rotate_y_deg, scale);
    }

    /// The probability that light sampling picks the environment rather than an area light.
    pub fn env_probability(&self) -> f32 {
        self.p_env
    }

    /// The scene, its triangles in the BVH's order.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The BVH.
    pub fn accel(&self) -> &Accel {
        &self.accel
    }

    /// Chooses the BVH's traversal kernel (see [`Accel::set_simd`]); false when this CPU
    /// lacks it.
    pub fn set_simd(&mut self, simd: crate::accel::Simd) -> bool {
        self.accel.set_simd(simd)
    }

    /// The emissive triangles.
    pub fn area_lights(&self) -> &AreaLights {
        &self.area
    }

    /// True when no material has alpha (MASK or BLEND).
    pub fn is_opaque(&self) -> bool {
        self.opaque
    }

    /// Where the caustics' photons are aimed; `None` without photons.
    pub fn casters(&self) -> Option<&caustics::Casters> {
        self.casters.as_ref()
    }

    /// Aims the caustics' photons at `casters` instead of what [`World::aim_caustics`] found
    /// (`None`: no photons).
    pub fn set_casters(&mut self, casters: Option<caustics::Casters>) {
        self.casters = casters;
    }

    /// Alpha of the material at a hit (base colour alpha × texture alpha × vertex alpha).
    #[inline]
    pub(crate) fn alpha_at(&self, tri: u32, u: f32, v: f32) -> f32 {
        let mesh = &self.scene.mesh;
        let t = mesh.tri(tri);
        let m = &self.scene.materials[t.material as usize];
        let w = Vec3::new(1.0 - u - v, u, v);
        let c = t.v.map(|k| mesh.color(k).w);
        let mut a = m.base_color.w * bary(c, w);
        if let Some(tx) = &m.base_color_tex {
            a *= self.texture_at(t.v, w, tx).w;
        }
        a
    }

    /// Texture `t` at barycentric weights `w` of the triangle with vertices `vi`: its UV set
    /// interpolated, its transform applied, then sampled.
    #[inline]
    pub(super) fn texture_at(&self, vi: [u32; 3], w: Vec3, t: &TexRef) -> Vec4 {
        let uv = bary(vi.map(|k| self.scene.mesh.uv_set(t.texcoord, k)), w);
        self.scene.textures[t.texture as usize].sample(t.uv(uv))
    }

    /// Whether a hit counts (alpha MASK and BLEND; opaque always). In a scene without alpha
    /// ([`World::is_opaque`]) every hit counts, without the per-triangle material lookup.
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

    pub(crate) fn material(&self, tri: u32) -> &Material {
        &self.scene.materials[self.scene.mesh.material(tri) as usize]
    }

    /// Ray origin offset off a surface along the geometric normal, on the side of `dir`.
    #[inline]
    pub(crate) fn offset(&self, p: Vec3, ng: Vec3, dir: Vec3) -> Vec3 {
        let e = self.eps * (1.0 + p.abs().max_element());
        if dir.dot(ng) >= 0.0 {
            p + ng * e
        } else {
            p - ng * e
        }
    }

    /// The closest hit of a camera ray, as [`World::li`] takes it. Camera rays are traced in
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
        let tex = |t: &TexRef| self.texture_at(vi, w, t);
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
}

/// A cheap deterministic hash to [0, 1) of a hit (stochastic alpha blending).
#[inline]
fn hash01(tri: u32, u: f32, v: f32) -> f32 {
    let h = crate::sampling::rng::mix64(((tri as u64) << 32) ^ ((u.to_bits() as u64) << 16) ^ v.to_bits() as u64);
    (h >> 40) as f32 / (1u64 << 24) as f32
}
