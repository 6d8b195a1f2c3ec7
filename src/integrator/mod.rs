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
mod data;
mod direct;
pub(crate) mod observe;
mod path;
mod shading;
mod world;

pub use direct::{metal_lobe_share, METAL_LOBE_SHARE};
pub(crate) use path::CameraRay;
pub(crate) use shading::Surface;
pub use world::{Appearance, World};

use glam::Vec3;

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
    pub(crate) fn nee(self) -> bool {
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

/// The version of what relight's estimators compute: raised whenever the same scene, settings
/// and seed give another image, so that a render's checkpoint resumes only in a relight that
/// continues it to the same image (`relight render --resume`). 14: the mirror rule for edge
/// pixels and the light choice's factor π; a key without a version is older. 15: caustics
/// traced from the light ([`caustics`]); 16: light sampling at their casters for the diffuse
/// lobe alone; 17: paths fork past sharp chains (`Settings::fork`).
pub const ESTIMATOR_VERSION: u32 = 17;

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
    /// (`World::traces_caustics`); set by hand, without photons, the image lacks those paths.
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

#[cfg(test)]
mod tests {
    use super::direct::MAX_STAGED;
    use super::*;
    use crate::light::{EnvLight, LightSelect};
    use crate::probe::mapping::cube_face_to_dir;
    use crate::probe::CubeMap;
    use crate::sampling::sobol::{PixelSampler, SamplerKind};
    use crate::scene::demo::DEMO_GLB;
    use crate::scene::gltf_import::{import_gltf_bytes, ImportOptions};

    /// A sky with a sun (32² texels a face) and the demo scene (area lights, metals,
    /// dielectrics, a textured floor).
    fn sky_and_demo() -> (CubeMap, crate::scene::Scene) {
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
        let scene = import_gltf_bytes(DEMO_GLB, std::path::Path::new("demo"), &ImportOptions::default()).unwrap();
        assert!(!scene.mesh.is_empty());
        (CubeMap::new(n, texels), scene)
    }

    /// At light-sampled points the two techniques' MIS weights sum to one, for each MIS
    /// strategy, the environment and an area light both possible (`0 < p_env < 1`), at
    /// camera hits and at later vertices: the pdf a light sample is weighted with is the one a
    /// BSDF sample reaching the same point recomputes (the environment's from the same
    /// distribution `facing_at` chose, with its radiance; an area light's from its
    /// selection, its triangle's area and the geometry). A mismatch there biases every MIS
    /// render, and the cross-strategy tests cannot see it where all strategies share it.
    #[test]
    fn mis_weights_of_the_two_techniques_sum_to_one() {
        use direct::{mis_weight, Technique};
        let (cube, scene) = sky_and_demo();
        let mut rng = crate::sampling::rng::Rng::new(5);
        for strategy in [Strategy::Mis, Strategy::MisComp, Strategy::MisNormal] {
            let env = EnvLight::new(&cube, strategy.env_light_options());
            let world = World::build(scene.clone(), env, LightSelect::Power, Background::Probe);
            assert!(world.p_env > 0.0 && world.p_env < 1.0, "{}", world.p_env);
            let (mut env_checked, mut area_checked) = (0, 0);
            for i in 0..300u32 {
                let a = i as f32 * 0.618_034;
                let d = Vec3::new((a.fract() - 0.5) * 1.2, (i as f32 / 300.0 - 0.7) * 0.8, -1.0).normalize();
                let Some(hit) = world.camera_hit(Vec3::new(0.0, 1.0, 5.0), d) else { continue };
                let sf = world.surface(hit.tri, hit.uv, -d);
                let wo_l = sf.to_local(-d);
                if sf.unlit || wo_l.z <= 0.0 {
                    continue;
                }
                for secondary in [None, Some(wo_l.z)] {
                    let facing = world.facing_at(&sf, -d, strategy, secondary);
                    for _ in 0..8 {
                        let (u_sel, u) = (rng.next_f32(), rng.next_vec2());
                        let sum = if u_sel < world.p_env {
                            let Some(s) = world.env.sample_facing(facing, u_sel / world.p_env, u) else { continue };
                            let wi_l = sf.to_local(s.dir);
                            let pb = sf.bsdf.pdf(wo_l, wi_l);
                            // What `escaped` reads for a BSDF sample leaving along `s.dir`.
                            let (le, pdf) = world.env.radiance_pdf_facing(s.dir, facing);
                            assert_eq!(le, s.radiance);
                            env_checked += 1;
                            mis_weight(strategy, Technique::Light, world.p_env * s.pdf, pb)
                                + mis_weight(strategy, Technique::Bsdf, pb, world.p_env * pdf)
                        } else {
                            let v = (u_sel - world.p_env) / (1.0 - world.p_env);
                            let Some(s) = world.area.sample(&world.scene, v, u) else { continue };
                            let dvec = s.p - sf.p;
                            let (dist2, dir) = (dvec.length_squared(), dvec.normalize());
                            let cos_l = dir.dot(s.n).abs();
                            if cos_l < 1e-3 {
                                continue;
                            }
                            let pl = (1.0 - world.p_env) * s.pdf_area * dist2 / cos_l;
                            let pb = sf.bsdf.pdf(wo_l, sf.to_local(dir));
                            // What `emission_found` computes when a BSDF sample hits that point.
                            let p_found = world.area_pdf_solid(s.tri, sf.p, s.p, s.n);
                            assert!((p_found / pl - 1.0).abs() < 1e-3, "{strategy:?}: area pdf {p_found} vs {pl}");
                            area_checked += 1;
                            mis_weight(strategy, Technique::Light, pl, pb)
                                + mis_weight(strategy, Technique::Bsdf, pb, p_found)
                        };
                        assert!((sum - 1.0).abs() < 1e-3, "{strategy:?} ray {i}: weights sum to {sum}");
                    }
                }
            }
            assert!(env_checked > 1000 && area_checked > 100, "{strategy:?}: {env_checked} env, {area_checked} area");
        }
    }

    #[test]
    fn light_samples_drawn_ahead_give_the_same_paths_to_the_bit() {
        // The demo scene (area lights, metals, dielectrics, a textured floor) under a sky with a
        // sun, as `relight render` lights it (compensated distribution with normal bins): every
        // camera hit's split paths must sum to the same bits whether their first light samples
        // are drawn ahead or by each path, for every strategy that samples lights and for 1 to 8
        // paths.
        let (cube, scene) = sky_and_demo();
        let mut rays = 0;
        for strategy in [Strategy::MisNormal, Strategy::Mis, Strategy::Env] {
            let env = EnvLight::new(&cube, strategy.env_light_options());
            let world = World::build(scene.clone(), env, LightSelect::Power, Background::Probe);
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
                let start = path::PathStart { sf: &sf, wo: -d, wo_l };
                let sum = |staged: bool, rays: &mut u64| {
                    let mut out = path::Sink { rays, obs: &mut observe::Unobserved };
                    world.split_paths(&start, paths, |k| pixel.split(3, k, paths), &st, staged, &mut out)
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
