//! Tests that would catch a bias every strategy shares: the core BRDF against formulas
//! written here from the published ones, a multi-bounce closed form, and light selection
//! between the environment and an area light. Statistical bounds use t critical values for
//! the seeds' degrees of freedom; each test's false-alarm probability is stated.

mod common;

use common::render::*;
use common::*;
use glam::{Vec3, Vec4};
use relight::bsdf::Bsdf;
use relight::integrator::{Background, Settings, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::{render, RenderOptions};
use relight::scene::demo::{quad, sphere};
use relight::scene::{Camera, Material, Scene};
use std::f64::consts::PI;

/// The glTF 2.0 BRDF (Appendix B, with KHR_materials_specular's `fresnel_mix`), written out
/// from the specification for this test: GGX `D = α² / (π ((n·h)²(α² − 1) + 1)²)`, the
/// height-correlated Smith visibility `V = 0.5 / (n·l √((n·v)²(1 − α²) + α²) + n·v √((n·l)²(1
/// − α²) + α²))`, Schlick's `F = F0 + (1 − F0)(1 − |v·h|)⁵`, the dielectric part `(1 −
/// s·max F)·c/π + s·F·D·V` with `F0 = ((ior − 1)/(ior + 1))²`, the metal part `F(c)·D·V`.
fn gltf_brdf(c: [f64; 3], metallic: f64, roughness: f64, v: [f64; 3], l: [f64; 3]) -> [f64; 3] {
    gltf_brdf_scaled(c, metallic, roughness, v, l, 1.0)
}

/// [`gltf_brdf`] with `D` scaled by `d_scale` (for the negative control).
fn gltf_brdf_scaled(c: [f64; 3], metallic: f64, roughness: f64, v: [f64; 3], l: [f64; 3], d_scale: f64) -> [f64; 3] {
    let (nv, nl) = (v[2], l[2]);
    if nv <= 0.0 || nl <= 0.0 {
        return [0.0; 3];
    }
    let hv = [v[0] + l[0], v[1] + l[1], v[2] + l[2]];
    let len = (hv[0] * hv[0] + hv[1] * hv[1] + hv[2] * hv[2]).sqrt();
    let h = hv.map(|x| x / len);
    let (nh, vh) = (h[2], (v[0] * h[0] + v[1] * h[1] + v[2] * h[2]).abs());
    let a = roughness * roughness;
    let a2 = a * a;
    let d = d_scale * a2 / (PI * (nh * nh * (a2 - 1.0) + 1.0).powi(2));
    let vis = 0.5 / (nl * (nv * nv * (1.0 - a2) + a2).sqrt() + nv * (nl * nl * (1.0 - a2) + a2).sqrt());
    let schlick = |f0: f64| f0 + (1.0 - f0) * (1.0 - vh).powi(5);
    let f_diel = schlick(((1.5f64 - 1.0) / (1.5 + 1.0)).powi(2));
    std::array::from_fn(|k| {
        let dielectric = (1.0 - f_diel) * c[k] / PI + f_diel * d * vis;
        let metal = schlick(c[k]) * d * vis;
        (1.0 - metallic) * dielectric + metallic * metal
    })
}

/// Directional albedo `∫ f cos θ dω` of `f(l)` (for one view direction), by the midpoint rule on a
/// `n × 4n` grid in (θ, φ): resolves lobes down to α = 0.04 (a grid step of 0.003 rad).
fn albedo(n: usize, mut f: impl FnMut([f64; 3]) -> [f64; 3]) -> [f64; 3] {
    let (dt, dp) = (0.5 * PI / n as f64, 2.0 * PI / (4 * n) as f64);
    let mut sum = [0.0; 3];
    for i in 0..n {
        let t = (i as f64 + 0.5) * dt;
        let (st, ct) = t.sin_cos();
        for j in 0..4 * n {
            let p = (j as f64 + 0.5) * dp;
            let l = [st * p.cos(), st * p.sin(), ct];
            let fl = f(l);
            for k in 0..3 {
                sum[k] += fl[k] * ct * st * dt * dp;
            }
        }
    }
    sum
}

/// `bsdf`'s directional albedo seen from `v` (the grid of [`albedo`]) and its largest relative
/// difference from `reference` wherever the reference is over 1e-3.
fn albedo_against(bsdf: &Bsdf, v: [f64; 3], reference: impl Fn([f64; 3]) -> [f64; 3]) -> ([f64; 3], f64) {
    let vv = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
    let mut worst = 0.0f64;
    let ours = albedo(512, |l| {
        let f = bsdf.eval(vv, Vec3::new(l[0] as f32, l[1] as f32, l[2] as f32));
        let want = reference(l);
        for k in 0..3 {
            if want[k] > 1e-3 {
                worst = worst.max((f[k] as f64 / want[k] - 1.0).abs());
            }
        }
        [f.x as f64, f.y as f64, f.z as f64]
    });
    (ours, worst)
}

/// relight's core BRDF has the magnitude of the specification's: its directional albedo,
/// integrated on the same grid, agrees with that of the formulas above to 0.5% for metals and
/// dielectrics of roughness 0.2 to 1 seen from 0 to 78 degrees, and pointwise to 1e-3 relative
/// wherever the reference is not tiny. (A 20% error in D or G, which the sampling tests cancel
/// because they compare the BSDF with itself, moves the albedo by far more than 0.5%.)
#[test]
fn the_core_brdf_matches_the_published_formulas() {
    let c = [0.9, 0.6, 0.3];
    for (metallic, roughness) in [(1.0, 0.2), (1.0, 0.5), (1.0, 1.0), (0.0, 0.2), (0.0, 0.5), (0.0, 1.0)] {
        let bsdf = Bsdf::new(Vec3::new(0.9, 0.6, 0.3), metallic as f32, roughness as f32, 1.0, Vec3::ONE, 1.5);
        for cos_v in [1.0f64, 0.7, 0.4, 0.2] {
            let v = [(1.0 - cos_v * cos_v).sqrt(), 0.0, cos_v];
            let (ours, worst) = albedo_against(&bsdf, v, |l| gltf_brdf(c, metallic, roughness, v, l));
            let theirs = albedo(512, |l| gltf_brdf(c, metallic, roughness, v, l));
            for k in 0..3 {
                let r = ours[k] / theirs[k];
                assert!(
                    (r - 1.0).abs() < 5e-3,
                    "metallic {metallic}, roughness {roughness}, cos {cos_v}, channel {k}: albedo {} vs {}",
                    ours[k],
                    theirs[k]
                );
            }
            assert!(worst < 1e-3, "metallic {metallic}, roughness {roughness}, cos {cos_v}: pointwise {worst}");
            if cos_v == 0.4 {
                // The negative control: a reference with D 20% too large is told apart.
                let wrong = albedo(512, |l| gltf_brdf_scaled(c, metallic, roughness, v, l, 1.2));
                assert!((ours[0] / wrong[0] - 1.0).abs() > 5e-3, "the bound cannot see D 20% too large");
            }
        }
    }
}

/// The clearcoat layering of KHR_materials_clearcoat as relight documents it (`bsdf/coat.rs`),
/// written out here from the published pieces: the core BRDF above (`gltf_brdf`) seen through
/// the coat, `base · (1 − c·F)` with `F` the larger of Schlick's terms (f0 0.04) of the two
/// directions, plus the coat's own GGX lobe `c · F(v·h) · D · V` of α = clearcoatRoughness².
fn coated_brdf(base: [f64; 3], c: f64, coat_roughness: f64, v: [f64; 3], l: [f64; 3]) -> [f64; 3] {
    let schlick = |x: f64| 0.04 + 0.96 * (1.0 - x.abs()).powi(5);
    let through = 1.0 - c * schlick(v[2]).max(schlick(l[2]));
    let hv = [v[0] + l[0], v[1] + l[1], v[2] + l[2]];
    let len = (hv[0] * hv[0] + hv[1] * hv[1] + hv[2] * hv[2]).sqrt();
    let h = hv.map(|x| x / len);
    let (nv, nl, nh) = (v[2], l[2], h[2]);
    let a2 = (coat_roughness * coat_roughness).powi(2);
    let d = a2 / (PI * (nh * nh * (a2 - 1.0) + 1.0).powi(2));
    let vis = 0.5 / (nl * (nv * nv * (1.0 - a2) + a2).sqrt() + nv * (nl * nl * (1.0 - a2) + a2).sqrt());
    let coat = c * schlick(v[0] * h[0] + v[1] * h[1] + v[2] * h[2]) * d * vis;
    base.map(|b| b * through + coat)
}

/// relight's clearcoat over dielectric and metal bases has the directional albedo of the
/// formula above to 0.5%, from 0 to 78 degrees, and agrees with it pointwise to 1e-3 relative;
/// a coat 1.5 times as strong is told apart. (The furnace test's floor of 0.6 would pass a
/// coat 1.5 times too dark.)
#[test]
fn the_clearcoat_layer_matches_its_formula() {
    use relight::bsdf::Layers;
    let c = [0.9, 0.6, 0.3];
    for (metallic, roughness, coat, coat_roughness) in
        [(0.0, 0.8, 1.0, 0.2), (0.0, 0.4, 0.6, 0.5), (1.0, 0.5, 1.0, 0.3)]
    {
        let l = Layers { clearcoat: coat as f32, clearcoat_roughness: coat_roughness as f32, ..Layers::default() };
        let bsdf = Bsdf::new(Vec3::new(0.9, 0.6, 0.3), metallic as f32, roughness as f32, 1.0, Vec3::ONE, 1.5)
            .with_layers(&l, Vec3::ONE);
        let reference = |v: [f64; 3], w: [f64; 3], k: f64| {
            coated_brdf(gltf_brdf(c, metallic, roughness, v, w), k * coat, coat_roughness, v, w)
        };
        for cos_v in [1.0f64, 0.7, 0.4, 0.2] {
            let v = [(1.0 - cos_v * cos_v).sqrt(), 0.0, cos_v];
            let (ours, worst) = albedo_against(&bsdf, v, |w| reference(v, w, 1.0));
            let theirs = albedo(512, |w| reference(v, w, 1.0));
            let what =
                format!("metallic {metallic}, roughness {roughness}, coat {coat} r={coat_roughness}, cos {cos_v}");
            for k in 0..3 {
                assert!((ours[k] / theirs[k] - 1.0).abs() < 5e-3, "{what}, channel {k}: {} vs {}", ours[k], theirs[k]);
            }
            assert!(worst < 1e-3, "{what}: pointwise {worst}");
            if cos_v == 0.7 {
                let stronger = albedo(512, |w| reference(v, w, 1.5));
                assert!((ours[0] / stronger[0] - 1.0).abs() > 5e-3, "{what}: a 1.5× coat passes");
            }
        }
    }
}

/// A closed sphere of inward-looking emissive Lambertian walls: every wall point has radiance
/// `L = Le + ρ·L`, so `L = Le / (1 − ρ)` everywhere, at any depth, with Russian roulette on.
fn closed_sphere(rho: f32, le: f32) -> Scene {
    let mut s = Scene::default();
    s.materials.push(Material {
        base_color: Vec4::new(rho, rho, rho, 1.0),
        metallic: 0.0,
        roughness: 1.0,
        specular: 0.0,
        emissive: Vec3::splat(le),
        double_sided: true,
        ..Material::default()
    });
    flat(sphere(Vec3::ZERO, 1.0, 24, 12)).add_to(&mut s, 0);
    s
}

/// `m` with every triangle's own vertices and its face normal (no smoothing).
fn flat(m: relight::scene::demo::MeshData) -> relight::scene::demo::MeshData {
    let mut out = relight::scene::demo::MeshData { pos: vec![], nrm: vec![], uv: vec![], idx: vec![] };
    for t in m.idx.chunks_exact(3) {
        let [a, b, c] = [0, 1, 2].map(|k| m.pos[t[k] as usize]);
        let n = (b - a).cross(c - a).normalize_or_zero();
        if n == Vec3::ZERO {
            continue; // the poles' degenerate triangles
        }
        for &i in t {
            out.idx.push(out.pos.len() as u32);
            out.pos.push(m.pos[i as usize]);
            out.nrm.push(n);
            out.uv.push(m.uv[i as usize]);
        }
    }
    out
}

/// Student's t at 0.9995 (two-sided 0.1%) for 7 degrees of freedom.
const T_0999_7: f64 = 5.408;

#[test]
fn a_closed_sphere_holds_le_over_one_minus_rho_by_every_strategy() {
    // 8 seeds: the image mean of each within t₇(0.9995) = 5.41 standard errors of the closed
    // form (a false alarm has probability 0.1% each, 22 cases: under 2.2% in all). The walls
    // are flat-shaded: interpolated normals on a faceted sphere lose the directions above the
    // shading hemisphere but below the facet, 0.35% of the light per bounce here, which is
    // the mesh's property, not the estimator's (with them every strategy read 6.5% low at ρ =
    // 0.95).
    let cam = Camera::look_at("c", Vec3::ZERO, Vec3::new(0.0, 0.0, -1.0), 1.2);
    let le = 0.5;
    for rho in [0.5f32, 0.8, 0.95] {
        let want = le as f64 / (1.0 - rho as f64);
        let black = CubeMap::constant(8, Vec3::ZERO);
        // Uniform hemisphere sampling weights a Lambertian bounce by 2ρ·cos θ, whose second
        // moment over Russian roulette's survival (at most 0.95) is 4ρ²/(3 · 0.95): from ρ =
        // 0.84 on, the estimator's variance is infinite here, so no standard error bounds it
        // (at 0.95 its mean over 8 seeds reads 23% low). It is tested at ρ = 0.5 only.
        let strategies = ALL.iter().filter(|&&s| s != Strategy::Uniform || rho <= 0.5);
        let cases: Vec<(Strategy, u32, f32)> =
            strategies.map(|&s| (s, 1, 0.0)).chain([(Strategy::MisNormal, 4, 0.25)]).collect();
        for (s, split, photons) in cases {
            let env = EnvLight::new(&black, s.env_light_options());
            let mut world =
                World::build(closed_sphere(rho, le), env, LightSelect::Power, Background::Color(Vec3::ZERO));
            if photons > 0.0 {
                world.aim_caustics(&cam, 16, 16, 1);
            }
            let (m, se) = mean_se(8, |seed| {
                let o = RenderOptions {
                    width: 16,
                    height: 16,
                    spp: 16,
                    spp_per_pass: 16,
                    time_limit: None,
                    seed,
                    settings: Settings {
                        strategy: s,
                        max_depth: 100_000,
                        split,
                        fork: split,
                        photons,
                        ..Settings::default()
                    },
                    sampler: relight::sampling::sobol::SamplerKind::Sobol,
                    progress: false,
                };
                render(&world, &cam, &o).image
            });
            eprintln!(
                "ρ {rho}, {} (split {split}): {m:.5} ± {se:.5}, want {want} ({:+.1} SE)",
                s.name(),
                (m - want) / se
            );
            assert!(
                (m - want).abs() < T_0999_7 * se.max(1e-4 * want),
                "ρ {rho}, {} (split {split}): {m} ± {se}, want {want}",
                s.name()
            );
        }
    }
}

/// Light selection between the probe and an area light, each strictly possible: the render of
/// both equals the render of the probe alone (the panel dark) plus the panel alone (the probe
/// black), in expectation, for every strategy and both selection rules.
#[test]
fn light_selection_between_the_probe_and_an_area_light_is_unbiased() {
    let scene = |emit: f32| {
        let mut s = lambert_sphere(0.7);
        s.materials.push(Material { emissive: Vec3::splat(emit), double_sided: true, ..lambert(0.5) });
        quad(Vec3::new(-0.5, 1.6, -0.5), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0), 1.0).add_to(&mut s, 1);
        s
    };
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.5, 3.5), Vec3::ZERO, 0.8);
    let (sky, black) = (upper_sky(1.0), CubeMap::constant(16, Vec3::ZERO));
    for select in [LightSelect::Power, LightSelect::Uniform] {
        for s in ALL {
            let world = |emit: f32, probe: &CubeMap| {
                let env = EnvLight::new(probe, EnvLightOptions { ..s.env_light_options() });
                World::build(scene(emit), env, select, Background::Color(Vec3::ZERO))
            };
            let (both, probe_only, panel_only) = (world(8.0, &sky), world(0.0, &sky), world(8.0, &black));
            let p = both.env_probability();
            assert!(p > 0.05 && p < 0.95, "{select:?}: the probe's probability {p} is not strictly inside (0, 1)");
            let go = |w: &World| mean_se(8, |seed| render(w, &cam, &opts(24, 24, 16, seed, s, 8)).image);
            let ((a, sa), (b, sb), (c, sc)) = (go(&both), go(&probe_only), go(&panel_only));
            let se = (sa * sa + sb * sb + sc * sc).sqrt();
            // Within t₇(0.9995) combined SE: each comparison false-alarms with probability
            // under 0.1% (14 comparisons: under 1.4% in all).
            assert!(
                (a - (b + c)).abs() < T_0999_7 * se,
                "{select:?}, {}: both {a} vs probe {b} + panel {c} (SE {se})",
                s.name()
            );
        }
    }
}

/// Area lights of unequal size, radiance and sidedness: each is chosen in proportion to its
/// power `π · A · lum(Le)` (twice that when double-sided), computed here independently, and the
/// sample's `pdf_area` is that probability over the area; a χ² of the choice at the suite's
/// level, and the estimate `mean(Le / pdf_area)` of `∫ Le dA` within 6 SE of the exact sum.
#[test]
fn area_lights_are_chosen_by_power_and_sampled_by_area() {
    use relight::sampling::chi2::{chi2_discrete, SIGNIFICANCE};
    use relight::sampling::rng::Rng;
    let mut s = Scene::default();
    // (radiance, double-sided, quad side lengths)
    let lights =
        [(1.0f32, false, 1.0f32, 1.0f32), (4.0, false, 0.5, 0.5), (2.0, true, 2.0, 1.0), (0.5, false, 3.0, 0.2)];
    for (i, &(le, two, a, b)) in lights.iter().enumerate() {
        s.materials.push(Material { emissive: Vec3::splat(le), double_sided: two, ..lambert(0.5) });
        let o = Vec3::new(4.0 * i as f32, 0.0, 0.0);
        quad(o, Vec3::new(a, 0.0, 0.0), Vec3::new(0.0, 0.0, b), 1.0).add_to(&mut s, i as u32);
    }
    s.materials.push(lambert(0.5));
    quad(Vec3::new(0.0, -1.0, 0.0), Vec3::new(5.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 5.0), 1.0).add_to(&mut s, 4);
    let area = relight::light::area::AreaLights::new(&s);
    let power: Vec<f64> =
        lights.iter().map(|&(le, two, a, b)| PI * (a * b) as f64 * le as f64 * if two { 2.0 } else { 1.0 }).collect();
    let total: f64 = power.iter().sum();
    let probs: Vec<f64> = power.iter().map(|p| p / total).collect();
    let mut counts = [0u64; 4];
    let mut rng = Rng::new(9);
    let n = 200_000;
    let mut sum = 0.0f64;
    let mut sum2 = 0.0f64;
    for _ in 0..n {
        let smp = area.sample(&s, rng.next_f32(), rng.next_vec2()).expect("a light");
        let m = s.mesh.material(smp.tri) as usize;
        counts[m] += 1;
        let (le, _, a, b) = lights[m];
        // The pdf in area measure: the light's probability over its area (both triangles).
        let want = probs[m] / (a * b) as f64;
        assert!((smp.pdf_area as f64 / want - 1.0).abs() < 1e-4, "light {m}: pdf {} vs {want}", smp.pdf_area);
        let est = le as f64 / smp.pdf_area as f64;
        sum += est;
        sum2 += est * est;
    }
    let r = chi2_discrete(&counts, &probs);
    assert!(r.p_value > SIGNIFICANCE, "light choice: {counts:?} vs {probs:?}: {r:?}");
    let exact: f64 = lights.iter().map(|&(le, _, a, b)| le as f64 * (a * b) as f64).sum();
    let mean = sum / n as f64;
    let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
    assert!((mean - exact).abs() < 6.0 * se.max(1e-9 * exact), "∫ Le dA: {mean} ± {se}, exact {exact}");
}

/// The cell of barycentrics `(b1, b2)` among the `n²` congruent triangles that cut a triangle
/// into an `n × n` grid: `(i, j)` = floor of `n·b1`, `n·b2`, and whether the point is in the
/// upright or the inverted triangle of that square. Every cell has the same area.
fn triangle_cell(b1: f32, b2: f32, n: usize) -> usize {
    let (x, y) = (b1.clamp(0.0, 1.0) * n as f32, b2.clamp(0.0, 1.0) * n as f32);
    let (i, j) = ((x as usize).min(n - 1), (y as usize).min(n - 1));
    let inverted = (x - i as f32) + (y - j as f32) > 1.0;
    // Upright cells have i + j ≤ n − 1, inverted ones i + j ≤ n − 2: index both in one list.
    (2 * (i * n + j) + inverted as usize).min(2 * n * n - 1)
}

/// Points on an area light are uniform over its triangle: a χ² over the 144 congruent cells of
/// a skewed triangle at the suite's level, with the sample's point at its barycentrics; the
/// naive warp `(u, (1 − u)·v)`, which crowds vertex 2, fails the same test.
#[test]
fn points_on_an_area_light_are_uniform_over_the_triangle() {
    use relight::sampling::chi2::{chi2_discrete, SIGNIFICANCE};
    use relight::sampling::rng::Rng;
    let mut s = Scene::default();
    s.materials.push(Material { emissive: Vec3::ONE, ..lambert(0.5) });
    let v = [Vec3::ZERO, Vec3::new(3.0, 0.0, 0.5), Vec3::new(1.0, 0.0, 2.0)];
    let mesh = relight::scene::demo::MeshData {
        pos: v.to_vec(),
        nrm: vec![Vec3::Y; 3],
        uv: vec![glam::Vec2::ZERO; 3],
        idx: vec![0, 2, 1],
    };
    mesh.add_to(&mut s, 0);
    let area = relight::light::area::AreaLights::new(&s);
    let n = 12;
    // The cells of the grid that lie inside the triangle: n² of the 2n² indices.
    let inside = |c: usize| {
        let (ij, inverted) = (c / 2, c % 2 == 1);
        let (i, j) = (ij / n, ij % n);
        if inverted {
            i + j + 2 <= n
        } else {
            i + j < n
        }
    };
    let probs: Vec<f64> = (0..2 * n * n).map(|c| if inside(c) { 1.0 / (n * n) as f64 } else { 0.0 }).collect();
    let mut rng = Rng::new(17);
    let samples = 100_000;
    let mut counts = vec![0u64; 2 * n * n];
    let p = s.mesh.positions(0);
    for _ in 0..samples {
        let smp = area.sample(&s, rng.next_f32(), rng.next_vec2()).expect("the light");
        let (b1, b2) = (smp.uv.x, smp.uv.y);
        let at = p[0] * (1.0 - b1 - b2) + p[1] * b1 + p[2] * b2;
        assert!((at - smp.p).length() < 1e-5, "the point is not at its barycentrics");
        counts[triangle_cell(b1, b2, n)] += 1;
    }
    let r = chi2_discrete(&counts, &probs);
    assert!(r.p_value > SIGNIFICANCE, "points on the triangle: {r:?}");
    // The negative control.
    let mut wrong = vec![0u64; 2 * n * n];
    for _ in 0..samples {
        let u = rng.next_vec2();
        wrong[triangle_cell(u.x, (1.0 - u.x) * u.y, n)] += 1;
    }
    let r = chi2_discrete(&wrong, &probs);
    assert!(r.p_value < SIGNIFICANCE, "the naive warp passed: {r:?}");
}

/// `scene`'s triangles (positions only, one vertex per corner) as a glTF document with one
/// emissive Lambertian material (KHR_materials_specular at 0: no specular lobe).
fn closed_sphere_gltf(rho: f32, le: f32) -> String {
    let m = flat(sphere(Vec3::ZERO, 1.0, 24, 12));
    let bin: Vec<u8> = m.pos.iter().flat_map(|p| p.to_array()).flat_map(|f| f.to_le_bytes()).collect();
    let n = m.pos.len();
    format!(
        r#"{{"asset":{{"version":"2.0"}},"extensionsUsed":["KHR_materials_specular"],"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[{rho},{rho},{rho},1],"metallicFactor":0,"roughnessFactor":1}},"emissiveFactor":[{le},{le},{le}],"doubleSided":true,"extensions":{{"KHR_materials_specular":{{"specularFactor":0}}}}}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"material":0}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":{n},"type":"VEC3","min":[-1,-1,-1],"max":[1,1,1]}}],
        "bufferViews":[{{"buffer":0,"byteLength":{}}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}]}}"#,
        bin.len(),
        bin.len(),
        base64(&bin)
    )
}

/// The closed sphere through the binary with every default of `relight render` (mis-normal,
/// 4 paths per sample with edge pixels, caustic photons, forks), the camera at its centre and
/// a black probe: the image mean within t₇(0.9995) standard errors of the closed form at the
/// default depth over 8 seeds (a false alarm has probability 0.1%).
#[test]
fn the_cli_defaults_hold_the_closed_form() {
    let dir = tempfile::tempdir().unwrap();
    let (rho, le) = (0.8f32, 0.5f32);
    let g = dir.path().join("closed.gltf");
    std::fs::write(&g, closed_sphere_gltf(rho, le)).unwrap();
    let probe = dir.path().join("black.pfm");
    relight::image::io::write_image(&probe, &relight::image::Image::new(8, 4), &Default::default()).unwrap();
    let limits = relight::image::Limits::from_env();
    let means: Vec<f64> = (0..8)
        .map(|seed| {
            let out = dir.path().join(format!("o{seed}.pfm"));
            let seed = seed.to_string();
            let r = relight(&[
                "render",
                g.to_str().unwrap(),
                "--probe",
                probe.to_str().unwrap(),
                "--background",
                "black",
                "--eye",
                "0,0,0",
                "--target",
                "0,0,-1",
                "--size",
                "16x16",
                "--spp",
                "16",
                "--seed",
                &seed,
                "--quiet",
                "-o",
                out.to_str().unwrap(),
            ]);
            assert_eq!(r.0, 0, "{}", r.2);
            assert!(r.2.contains("× 4 paths"), "the defaults split: {}", r.2);
            mean(&relight::image::io::read_image(&out, &limits).unwrap().0)
        })
        .collect();
    let m = means.iter().sum::<f64>() / 8.0;
    let se = (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 7.0 / 8.0).sqrt();
    // The default --max-depth of 16 segments keeps the emission of the first 16 vertices:
    // `Le · (1 − ρ^16) / (1 − ρ)`, 2.8% under the untruncated 2.5 (which this bound tells
    // apart: the SE is about 0.2%).
    let want = le as f64 * (1.0 - (rho as f64).powi(16)) / (1.0 - rho as f64);
    assert!((m - want).abs() < T_0999_7 * se.max(1e-4 * want), "{m} ± {se}, want {want}");
}

/// The Charlie sheen lobe of KHR_materials_sheen against the extension's implementation notes,
/// written out here: `D = (2 + 1/α) sin(θh)^(1/α) / 2π` with `α = sheenRoughness`, and the
/// visibility `1 / ((1 + Λ(n·v) + Λ(n·l)) 4 n·v n·l)` with the notes' fitted `Λ`; pointwise to
/// 1e-4 relative. (glTF Sample Viewer and Filament square the roughness, `α = r²`; relight
/// follows the notes' text.)
#[test]
fn the_sheen_lobe_matches_the_extension() {
    fn l(x: f64, a: f64) -> f64 {
        let t = (1.0 - a) * (1.0 - a);
        let mix = |p: f64, q: f64| p + (q - p) * t;
        mix(21.5473, 25.3245) / (1.0 + mix(3.82987, 3.32435) * x.powf(mix(0.19823, 0.16801)))
            + mix(-1.97760, -1.27393) * x
            + mix(-4.32054, -4.85967)
    }
    let lambda = |c: f64, a: f64| if c.abs() < 0.5 { l(c, a).exp() } else { (2.0 * l(0.5, a) - l(1.0 - c, a)).exp() };
    let charlie = |a: f64, v: [f64; 3], w: [f64; 3]| {
        let h = [v[0] + w[0], v[1] + w[1], v[2] + w[2]];
        let nh = h[2] / (h[0] * h[0] + h[1] * h[1] + h[2] * h[2]).sqrt();
        let d = (2.0 + 1.0 / a) * (1.0 - nh * nh).max(0.0).powf(0.5 / a) / (2.0 * PI);
        d / ((1.0 + lambda(v[2], a) + lambda(w[2], a)) * 4.0 * v[2] * w[2])
    };
    let dir = |t: f64, p: f64| [t.sin() * p.cos(), t.sin() * p.sin(), t.cos()];
    let mut checked = 0;
    for a in [0.3, 0.5, 0.8, 1.0] {
        for tv in [0.1, 0.6, 1.2, 1.45] {
            for tl in [0.05, 0.5, 1.0, 1.4] {
                for pl in [0.0, 1.0, 2.5] {
                    let (v, w) = (dir(tv, 0.0), dir(tl, pl));
                    let want = charlie(a, v, w);
                    let f = |x: [f64; 3]| Vec3::new(x[0] as f32, x[1] as f32, x[2] as f32);
                    let got = relight::bsdf::sheen::eval(a as f32, f(v), f(w)) as f64;
                    if want > 1e-6 {
                        checked += 1;
                        assert!((got / want - 1.0).abs() < 1e-4, "α {a}, θv {tv}, θl {tl}, φ {pl}: {got} vs {want}");
                    }
                }
            }
        }
    }
    assert!(checked > 150, "only {checked} directions checked");
}
