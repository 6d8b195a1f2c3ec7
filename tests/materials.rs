//! The PBR-next material extensions: every lobe's sampling routine against its pdf
//! (chi-square), sampled values against `eval`/`pdf`, reciprocity, white-furnace energy
//! bounds, Beer–Lambert absorption through a slab, unlit surfaces, and the import of every
//! extension's values (and of unknown extensions) from glTF.

mod common;

use common::*;
use glam::{Vec2, Vec3, Vec4};
use relight::bsdf::{fresnel, microfacet, sheen, Bsdf, Layers};
use relight::image::Image;
use relight::integrator::{Background, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::render;
use relight::sampling::chi2::{Chi2Test, SIGNIFICANCE};
use relight::sampling::rng::Rng;
use relight::sampling::warp::{uniform_sphere, UNIFORM_SPHERE_PDF};
use relight::scene::demo::{cuboid, quad, sphere};
use relight::scene::gltf_import::{import_gltf_bytes, ImportOptions};
use relight::scene::{Camera, Material, Scene};
use std::path::Path;

/// A named BSDF configuration.
struct Case {
    name: &'static str,
    bsdf: Bsdf,
}

fn dielectric(rough: f32, layers: Layers) -> Bsdf {
    Bsdf::new(Vec3::new(0.9, 0.8, 0.7), 0.0, rough, 1.0, Vec3::ONE, 1.5).with_layers(&layers, Vec3::ONE)
}

/// One case per lobe and the layered combination, at several parameter values.
fn cases() -> Vec<Case> {
    let tilted = Vec3::new(0.3, -0.2, 1.0).normalize();
    let mut v = Vec::new();
    for (rough, eta, name) in [
        (0.5, 1.5, "rough glass r=0.5 entering"),
        (0.8, 1.5, "rough glass r=0.8 entering"),
        (0.5, 1.0 / 1.5, "rough glass r=0.5 leaving"),
        (0.7, 1.33, "rough water r=0.7 entering"),
    ] {
        let l = Layers { transmission: 1.0, thin: false, eta, ..Layers::default() };
        v.push(Case { name, bsdf: dielectric(rough, l) });
    }
    let thin = Layers { transmission: 1.0, thin: true, eta: 1.5, ..Layers::default() };
    v.push(Case { name: "thin-walled r=0.5", bsdf: dielectric(0.5, thin) });
    let half = Layers { transmission: 0.5, thin: false, eta: 1.5, ..Layers::default() };
    v.push(Case { name: "half transmission r=0.6", bsdf: dielectric(0.6, half) });
    for (cr, n, name) in [(0.3, Vec3::Z, "clearcoat r=0.3"), (0.5, tilted, "clearcoat r=0.5, tilted normal")] {
        let l = Layers { clearcoat: 1.0, clearcoat_roughness: cr, clearcoat_normal: n, ..Layers::default() };
        v.push(Case { name, bsdf: dielectric(0.7, l) });
    }
    for (sr, name) in [(0.3, "sheen r=0.3"), (0.8, "sheen r=0.8")] {
        let l = Layers { sheen_color: Vec3::new(1.0, 0.7, 0.5), sheen_roughness: sr, ..Layers::default() };
        v.push(Case { name, bsdf: dielectric(0.6, l) });
    }
    let all = Layers {
        transmission: 0.6,
        thin: false,
        eta: 1.5,
        clearcoat: 0.7,
        clearcoat_roughness: 0.4,
        clearcoat_normal: tilted,
        sheen_color: Vec3::splat(0.5),
        sheen_roughness: 0.5,
    };
    let base = Bsdf::new(Vec3::new(0.8, 0.5, 0.3), 0.3, 0.6, 0.8, Vec3::new(1.0, 0.9, 0.8), 1.45);
    v.push(Case { name: "all layers, metallic 0.3", bsdf: base.with_layers(&all, Vec3::new(1.0, 0.9, 0.8)) });
    v
}

#[test]
fn chi2_of_a_lobe_fails_with_a_wrong_pdf() {
    // The negative control of the lobe tests: the same sampler against its pdf reshaped by a
    // factor from 0.7 to 1.3 with the direction's height (a 30% error in the pdf's shape) must
    // fail at the suite's level, for a reflecting and a refracting lobe.
    for (name, b) in [
        ("rough plastic r=0.5", Bsdf::new(Vec3::new(0.9, 0.8, 0.7), 0.0, 0.5, 1.0, Vec3::ONE, 1.5)),
        (
            "rough glass r=0.5",
            dielectric(0.5, Layers { transmission: 1.0, thin: false, eta: 1.5, ..Layers::default() }),
        ),
    ] {
        let wo = Vec3::new(0.5f32.sin(), 0.0, 0.5f32.cos());
        let mut lobe = Rng::new(31);
        let quad = if b.transmits() { 80 } else { 12 };
        let r = Chi2Test::new(24, 48).quadrature(quad).run(
            400_000,
            23,
            |u| b.sample(wo, lobe.next_f32(), u).map(|s| s.wi),
            |wi| b.pdf(wo, wi) * (1.0 + 0.3 * wi.z),
        );
        assert!(r.p_value < SIGNIFICANCE, "{name}: a wrong pdf passed: {r:?}");
    }
}

#[test]
fn chi2_of_every_lobe_and_the_layered_combination() {
    // 400k samples into a 24×48 θφ grid over the whole sphere (transmission included); p above
    // the suite's Šidák-corrected level is required. The pdf is integrated per cell with a 12×12 midpoint rule, or 80×80 for
    // lobes that refract: the refracted pdf has an integrable pile-up at the edge of the
    // transmitted cone (directions near the critical angle), which a coarse rule misses
    // (p < 1e-20 at 40×40 for rough water at θo = 70°, p = 0.34 at 80×80).
    let mut rng = Rng::new(5);
    for c in cases() {
        for theta in [15f32, 50.0, 80.0] {
            let t = theta.to_radians();
            let wo = Vec3::new(t.sin(), 0.0, t.cos());
            let mut lobe = Rng::new(31);
            let b = c.bsdf;
            let quad = if b.transmits() { 80 } else { 12 };
            let r = Chi2Test::new(24, 48).quadrature(quad).run(
                400_000,
                23,
                |u| b.sample(wo, lobe.next_f32(), u).map(|s| s.wi),
                |wi| b.pdf(wo, wi),
            );
            assert!(r.p_value > SIGNIFICANCE, "{} θo {theta}: {r:?}", c.name);
            // The sample's pdf and value are pdf() and eval() of its direction.
            for _ in 0..2000 {
                if let Some(s) = b.sample(wo, rng.next_f32(), rng.next_vec2()) {
                    let p = b.pdf(wo, s.wi);
                    assert!((p - s.pdf).abs() <= 1e-4 * s.pdf.max(1e-6), "{}: pdf {p} vs {}", c.name, s.pdf);
                    assert!((b.eval(wo, s.wi) - s.f).abs().max_element() < 1e-6, "{}", c.name);
                    assert!(s.f.is_finite() && s.f.min_element() >= 0.0, "{}: f = {}", c.name, s.f);
                }
            }
        }
    }
}

#[test]
fn pdf_integrates_to_at_most_one_and_sampling_is_exhaustive() {
    // ∫ pdf dω over the sphere by uniform sampling (1M directions, SE ≈ 1e-3·√(E[p²]/…)), compared
    // with the fraction of `sample` calls that return a direction: the two must agree (the pdf
    // integrates to the probability that sampling succeeds, which is < 1 only through
    // below-surface reflections and total internal reflection).
    let mut rng = Rng::new(8);
    for c in cases() {
        let wo = Vec3::new(0.6, 0.0, 0.8);
        let n = 1_000_000;
        let (mut s1, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let wi = uniform_sphere(rng.next_vec2());
            let p = (c.bsdf.pdf(wo, wi) / UNIFORM_SPHERE_PDF) as f64;
            s1 += p;
            s2 += p * p;
        }
        let m = s1 / n as f64;
        let se = ((s2 / n as f64 - m * m) / n as f64).sqrt();
        let ok = (0..200_000).filter(|_| c.bsdf.sample(wo, rng.next_f32(), rng.next_vec2()).is_some()).count();
        let frac = ok as f64 / 200_000.0;
        let bound = 4.0 * se + 4.0 * (frac * (1.0 - frac) / 200_000.0).sqrt() + 1e-3;
        assert!((m - frac).abs() < bound, "{}: ∫pdf = {m} ± {se}, sampling succeeds {frac}", c.name);
        assert!(m < 1.0 + 4.0 * se, "{}: ∫pdf = {m}", c.name);
    }
}

#[test]
fn reciprocity_of_the_reflection_lobes_and_of_refraction() {
    let mut rng = Rng::new(3);
    for c in cases() {
        // Reflection: f(wo, wi) = f(wi, wo) (every lobe and layer is symmetric by construction).
        for _ in 0..2000 {
            let a = relight::sampling::warp::cosine_hemisphere(rng.next_vec2());
            let b = relight::sampling::warp::cosine_hemisphere(rng.next_vec2());
            let (fab, fba) = (c.bsdf.eval(a, b), c.bsdf.eval(b, a));
            let tol = 2e-4 * fab.max_element().max(1.0);
            assert!((fab - fba).abs().max_element() < tol, "{}: {fab} vs {fba} at {a} {b}", c.name);
        }
    }
    // Refraction obeys the generalised reciprocity f(wo→wi)/η_i² = f(wi→wo)/η_o² (Veach 1997,
    // eq. 5.14): seen from below (index η relative to above), the same interface is the BSDF
    // with η' = 1/η and the frame flipped.
    let flip = |v: Vec3| Vec3::new(v.x, v.y, -v.z);
    for rough in [0.4, 0.8] {
        let eta = 1.5;
        let above = dielectric(rough, Layers { transmission: 1.0, thin: false, eta, ..Layers::default() });
        let below = dielectric(rough, Layers { transmission: 1.0, thin: false, eta: 1.0 / eta, ..Layers::default() });
        for _ in 0..2000 {
            let wo = relight::sampling::warp::cosine_hemisphere(rng.next_vec2());
            let wi = flip(relight::sampling::warp::cosine_hemisphere(rng.next_vec2()));
            let f1 = above.eval(wo, wi).x;
            let f2 = below.eval(flip(wi), flip(wo)).x;
            // f1 carries light from wi (index η) to wo (index 1): f1 / 1 = f2 / η² · … in
            // radiance units: f1 · η² = f2.
            let tol = 1e-3 * f2.abs().max(1e-3);
            assert!((f1 * eta * eta - f2).abs() < tol, "rough {rough}: {f1}·η² vs {f2}");
        }
    }
}

/// Albedo `∫ f |cos θi| L(wi) dω` for `wo` in a furnace by uniform sphere sampling
/// (independent of the BSDF's own sampling routine), with its standard error. The furnace's
/// radiance is 1 above the surface and `below` under it: for an interface into a medium of
/// relative index η the equilibrium radiance there is η² (radiance scales with η², pbrt-v4
/// §9.5.2), so the BTDF in radiance units conserves energy when this albedo is ≤ 1.
fn albedo_uniform(b: &Bsdf, wo: Vec3, below: f32, n: usize, rng: &mut Rng) -> (f64, f64) {
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let wi = uniform_sphere(rng.next_vec2());
        let l = if wi.z < 0.0 { below } else { 1.0 };
        let x = (b.eval(wo, wi).x * wi.z.abs() * l / UNIFORM_SPHERE_PDF) as f64;
        s1 += x;
        s2 += x * x;
    }
    let m = s1 / n as f64;
    (m, ((s2 / n as f64 - m * m) / n as f64).sqrt())
}

/// The same furnace albedo estimated with the BSDF's own sampling (`f |cos| L / pdf`), whose
/// agreement with `pdf` and `eval` the chi-square test establishes; far lower variance than
/// uniform sampling for the sharper lobes.
fn albedo_sampled(b: &Bsdf, wo: Vec3, below: f32, n: usize, rng: &mut Rng) -> (f64, f64) {
    let (mut s1, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        if let Some(s) = b.sample(wo, rng.next_f32(), rng.next_vec2()) {
            let l = if s.wi.z < 0.0 { below } else { 1.0 };
            let x = (s.f.x * s.wi.z.abs() * l / s.pdf) as f64;
            s1 += x;
            s2 += x * x;
        }
    }
    let m = s1 / n as f64;
    (m, ((s2 / n as f64 - m * m) / n as f64).sqrt())
}

/// The single-scattering albedo of a rough dielectric interface (no absorption, `k = 1`),
/// computed without `Bsdf`: `E_h[F·G₂(wo, wr)/G₁(wo) + (1 - F)·G₂(wo, wt)/G₁(wo)]` over visible
/// normals `h`, with `wr`/`wt` the reflected and refracted directions. `1 - this` is the
/// energy the microfacet model loses to single scattering (no inter-reflection between
/// microfacets).
fn dielectric_single_scattering(alpha: f32, eta: f32, wo: Vec3, n: usize, rng: &mut Rng) -> f64 {
    let g2 = |wi: Vec3| {
        let l = |c: f32| {
            let c2 = c * c;
            let t2 = (1.0 - c2).max(0.0) / c2.max(1e-12);
            (-1.0 + (1.0 + alpha * alpha * t2).sqrt()) * 0.5
        };
        1.0 / (1.0 + l(wo.z) + l(wi.z.abs()))
    };
    let g1o = microfacet::g1(alpha, wo.z);
    let mut s = 0.0f64;
    for _ in 0..n {
        let h = microfacet::sample_vndf(wo, alpha, rng.next_vec2());
        let f = fresnel::dielectric(wo.dot(h), eta);
        let wr = microfacet::reflect(wo, h);
        let mut e = if wr.z > 0.0 { f * g2(wr) } else { 0.0 };
        if let Some(wt) = fresnel::refract(wo, h, eta) {
            if wt.z < 0.0 {
                e += (1.0 - f) * g2(wt);
            }
        }
        s += (e / g1o) as f64;
    }
    s / n as f64
}

#[test]
fn white_furnace_energy_of_every_lobe() {
    // Directional albedo by uniform sampling (400k directions, SE stated per case) at three
    // angles. A white, non-absorbing rough dielectric must match its microfacet
    // single-scattering albedo (computed independently above) within 4 SE + 0.5%, which is ≤ 1:
    // no gain, and no loss beyond the microfacet model's. Layered materials over a white base
    // must not exceed 1 (+4 SE).
    let mut rng = Rng::new(12);
    let mut worst_loss = 0.0f64;
    for (rough, eta) in [(0.3, 1.5), (0.6, 1.5), (0.9, 1.5), (0.6, 1.0 / 1.5), (0.6, 1.33)] {
        let l = Layers { transmission: 1.0, thin: false, eta, ..Layers::default() };
        let b = Bsdf::new(Vec3::ONE, 0.0, rough, 1.0, Vec3::ONE, 1.5).with_layers(&l, Vec3::ONE);
        for theta in [10f32, 45.0, 75.0] {
            let t = theta.to_radians();
            let wo = Vec3::new(t.sin(), 0.0, t.cos());
            let (a, se) = albedo_sampled(&b, wo, eta * eta, 200_000, &mut rng);
            let (au, seu) = albedo_uniform(&b, wo, eta * eta, 200_000, &mut rng);
            let ss = dielectric_single_scattering(b.alpha, eta, wo, 200_000, &mut rng);
            worst_loss = worst_loss.max(1.0 - ss);
            println!("glass r={rough} η={eta:.3} θ={theta}: albedo {a:.4} ± {se:.4} (uniform {au:.4} ± {seu:.4}), single scattering {ss:.4}");
            let what = format!("glass r={rough} η={eta:.3} θ={theta}");
            // The single-scattering estimate has its own MC error (~1e-3 at 200k).
            assert!((a - ss).abs() < 4.0 * se + 3e-3, "{what}: albedo {a} ± {se} vs single scattering {ss}");
            assert!((au - ss).abs() < 4.0 * seu + 3e-3, "{what}: uniform albedo {au} ± {seu} vs {ss}");
            assert!(a < 1.0 + 4.0 * se, "{what}: albedo {a} ± {se} gains energy");
        }
    }
    // Stated in the test output: the largest single-scattering loss over these cases.
    println!("largest rough-dielectric single-scattering loss: {:.2}%", worst_loss * 100.0);
    assert!(worst_loss < 0.35, "loss {worst_loss}");
    let thin = Layers { transmission: 1.0, thin: true, eta: 1.5, ..Layers::default() };
    let coat = Layers { clearcoat: 1.0, clearcoat_roughness: 0.3, ..Layers::default() };
    let sheen = Layers { sheen_color: Vec3::ONE, sheen_roughness: 0.5, ..Layers::default() };
    let sheen_sharp = Layers { sheen_color: Vec3::ONE, sheen_roughness: 0.1, ..Layers::default() };
    let all = Layers { clearcoat: 1.0, clearcoat_roughness: 0.2, sheen_color: Vec3::ONE, sheen_roughness: 0.4, ..thin };
    for (name, l, rough) in [
        ("thin", thin, 0.5),
        ("coat", coat, 1.0),
        ("sheen", sheen, 1.0),
        ("sheen r=0.1", sheen_sharp, 1.0),
        ("all", all, 0.4),
    ] {
        // White diffuse base (specular 1): the core's own albedo is ≤ 1.
        let b = Bsdf::new(Vec3::ONE, 0.0, rough, 1.0, Vec3::ONE, 1.5).with_layers(&l, Vec3::ONE);
        for theta in [5f32, 45.0, 80.0] {
            let t = theta.to_radians();
            let wo = Vec3::new(t.sin(), 0.0, t.cos());
            let (a, se) = albedo_uniform(&b, wo, 1.0, 400_000, &mut rng);
            assert!(a < 1.0 + 4.0 * se + 2e-3, "{name} θ={theta}: albedo {a} ± {se}");
            assert!(a > 0.6, "{name} θ={theta}: albedo {a} (lost too much)");
        }
    }
}

#[test]
fn sheen_albedo_table_matches_a_monte_carlo_estimate() {
    // The table is the quadrature of the same lobe; an independent uniform-hemisphere estimate
    // (200k samples) must agree within 4 SE + 2% relative (the table's bilinear
    // interpolation and midpoint rule).
    let mut rng = Rng::new(2);
    for (alpha, mu) in [(0.1f32, 0.3f32), (0.3, 0.9), (0.5, 0.5), (0.9, 0.15), (1.0, 0.7)] {
        let wo = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
        let (mut s1, mut s2, n) = (0.0f64, 0.0f64, 200_000);
        for _ in 0..n {
            let wi = relight::sampling::warp::uniform_hemisphere(rng.next_vec2());
            let x = (sheen::eval(alpha, wo, wi) * wi.z * 2.0 * std::f32::consts::PI) as f64;
            s1 += x;
            s2 += x * x;
        }
        let m = s1 / n as f64;
        let se = ((s2 / n as f64 - m * m) / n as f64).sqrt();
        let e = sheen::albedo(alpha, mu) as f64;
        assert!((e - m).abs() < 4.0 * se + 0.02 * m, "α {alpha} μ {mu}: table {e} vs {m} ± {se}");
        assert!(e <= 1.0);
    }
}

fn mean(img: &Image) -> Vec3 {
    img.pixels.iter().fold(Vec3::ZERO, |a, p| a + *p) / img.pixels.len() as f32
}

/// Mean red channel over `k` renders and its standard error.
fn mean_se(k: u64, mut f: impl FnMut(u64) -> Image) -> (Vec3, Vec3) {
    let ms: Vec<Vec3> = (0..k).map(|s| mean(&f(s))).collect();
    let m = ms.iter().fold(Vec3::ZERO, |a, x| a + *x) / k as f32;
    let var = ms.iter().fold(Vec3::ZERO, |a, x| a + (*x - m) * (*x - m)) / (k - 1) as f32;
    (m, (var / k as f32).sqrt())
}

fn glass(rough: f32, thickness: f32) -> Material {
    Material {
        base_color: Vec4::ONE,
        metallic: 0.0,
        roughness: rough,
        transmission: 1.0,
        thickness,
        ..Material::default()
    }
}

#[test]
fn glass_sphere_in_a_white_furnace() {
    // A non-absorbing glass sphere (ior 1.5) in a constant environment of radiance 1. Smooth:
    // every path ends in the environment with weight 1 (Fresnel reflection and refraction sum
    // to 1), so the image is 1 within 4 SE. Rough (r = 0.5): the microfacet model loses its
    // single-scattering energy at every interface, never gains: mean ≤ 1 + 4 SE, and the
    // measured loss is printed.
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 2.6), Vec3::ZERO, 0.7);
    for (rough, thin) in [(0.0, false), (0.5, false), (0.5, true)] {
        let mut scene = Scene::default();
        scene.materials.push(glass(rough, if thin { 0.0 } else { 1.0 }));
        sphere(Vec3::ZERO, 1.0, 48, 24).add_to(&mut scene, 0);
        let env = EnvLight::new(&CubeMap::constant(8, Vec3::ONE), EnvLightOptions::new());
        let world = World::build(scene, env, LightSelect::Power, Background::Probe);
        let (m, se) = mean_se(6, |seed| render(&world, &cam, &opts(16, 16, 32, seed, Strategy::Mis, 64)).image);
        println!("glass sphere r={rough} thin={thin}: furnace mean {:.4} ± {:.4}", m.x, se.x);
        if rough == 0.0 {
            assert!((m.x - 1.0).abs() < 4.0 * se.x + 2e-3, "smooth glass furnace {m} ± {se}");
        } else {
            assert!(m.x < 1.0 + 4.0 * se.x + 1e-3, "rough glass gains energy: {m} ± {se}");
            // Measured 0.80 (r = 0.5, volume) and 0.95 (thin): a path meets the interface about
            // 2-6 times inside the sphere, each losing the 1-15% single-scattering share.
            assert!(m.x > 0.7, "rough glass lost too much: {m}");
        }
    }
}

#[test]
fn glass_slab_transmits_the_beer_lambert_fraction() {
    // A slab of thickness d = 0.5 (ior 1.5, smooth) with attenuationColor c at distance 1, so
    // τ = c^d per channel, seen head-on by an orthographic camera in a constant environment
    // of radiance 1. With normal-incidence reflectance F = 0.04 the radiance leaving towards
    // the camera sums every path that escapes: F + (1-F)² τ / (1 - F τ) (reflection, then
    // transmission with any number of internal bounces). Tolerance: 4 SE + 0.2% (the lobe's
    // α = 0.002 spread leaves F and τ unchanged to ~1e-5).
    let c = Vec3::new(0.2, 0.5, 0.9);
    let d = 0.5;
    let mut scene = Scene::default();
    scene.materials.push(Material { attenuation_color: c, attenuation_distance: 1.0, ..glass(0.0, d) });
    cuboid(Vec3::ZERO, Vec3::new(20.0, 20.0, d * 0.5)).add_to(&mut scene, 0);
    let mut cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.5);
    cam.ortho = Some((0.5, 0.5));
    let env = EnvLight::new(&CubeMap::constant(8, Vec3::ONE), EnvLightOptions::new());
    let world = World::build(scene, env, LightSelect::Power, Background::Probe);
    let (m, se) = mean_se(4, |seed| render(&world, &cam, &opts(8, 8, 64, seed, Strategy::Mis, 32)).image);
    let f = ((1.5f32 - 1.0) / 2.5).powi(2);
    for ch in 0..3 {
        let tau = c[ch].powf(d);
        let expect = f + (1.0 - f) * (1.0 - f) * tau / (1.0 - f * tau);
        assert!(
            (m[ch] - expect).abs() < 4.0 * se[ch] + 2e-3 * expect,
            "channel {ch}: {} ± {} vs Beer–Lambert {expect}",
            m[ch],
            se[ch]
        );
    }
}

#[test]
fn unlit_surfaces_show_their_base_colour_in_every_strategy() {
    // An unlit quad of colour (0.3, 0.5, 0.7) fills the view under a bright environment: every
    // pixel is exactly its colour (no lighting, no noise), whatever the strategy. A Lambertian
    // plane seen via one bounce off it is lit by it like any emitter (BSDF-sampled hits count
    // in full, since light sampling cannot pick it).
    let col = Vec3::new(0.3, 0.5, 0.7);
    let mut scene = Scene::default();
    scene.materials.push(Material { base_color: col.extend(1.0), unlit: true, ..Material::default() });
    quad(Vec3::new(-5.0, -5.0, 0.0), Vec3::new(10.0, 0.0, 0.0), Vec3::new(0.0, 10.0, 0.0), 1.0).add_to(&mut scene, 0);
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.5);
    for s in [Strategy::Mis, Strategy::Env, Strategy::Bsdf, Strategy::Uniform] {
        let env = EnvLight::new(&CubeMap::constant(8, Vec3::splat(10.0)), EnvLightOptions::new());
        let world = World::build(scene.clone(), env, LightSelect::Power, Background::Probe);
        let img = render(&world, &cam, &opts(8, 8, 4, 1, s, 8)).image;
        for p in &img.pixels {
            assert!((*p - col).abs().max_element() < 1e-6, "{}: {p}", s.name());
        }
    }
    // A white Lambertian floor (y = 0) under an unlit "sky" box of radiance 1 and a black
    // environment: a furnace, so the floor's radiance is 1 in every strategy that can find the
    // unlit surface (not `env`, which samples only lights and the environment).
    let mut scene = Scene::default();
    scene.materials.push(Material { base_color: Vec4::ONE, unlit: true, double_sided: true, ..Material::default() });
    scene.materials.push(Material { base_color: Vec4::ONE, metallic: 0.0, specular: 0.0, ..Material::default() });
    cuboid(Vec3::ZERO, Vec3::splat(50.0)).add_to(&mut scene, 0);
    quad(Vec3::new(-5.0, 0.0, 5.0), Vec3::new(10.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -10.0), 1.0).add_to(&mut scene, 1);
    let cam = Camera::look_at("c", Vec3::new(0.0, 3.0, 0.01), Vec3::ZERO, 0.3);
    for s in [Strategy::Mis, Strategy::Bsdf, Strategy::Cosine] {
        let env = EnvLight::new(&CubeMap::constant(8, Vec3::ZERO), EnvLightOptions::new());
        let world = World::build(scene.clone(), env, LightSelect::Power, Background::Probe);
        let (m, se) = mean_se(4, |seed| render(&world, &cam, &opts(8, 8, 16, seed, s, 2)).image);
        assert!((m.x - 1.0).abs() < 4.0 * se.x + 1e-3, "{}: floor {} ± {}", s.name(), m.x, se.x);
    }
}

/// A one-quad glTF with `material` (JSON) and two 1×1 PNG textures (white, and RGBA
/// (255, 128, 64, 32)), and the file's top-level `extra` members.
fn material_gltf(material: &str, extra: &str) -> String {
    let pos: Vec<f32> = vec![0., 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.];
    let uv: Vec<f32> = vec![0., 1., 1., 1., 1., 0., 0., 0.];
    let idx: Vec<u16> = vec![0, 1, 2, 0, 2, 3];
    let mut buf: Vec<u8> = Vec::new();
    buf.extend(pos.iter().flat_map(|f| f.to_le_bytes()));
    buf.extend(uv.iter().flat_map(|f| f.to_le_bytes()));
    buf.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    let png = |c: [u8; 4]| {
        let mut out = Vec::new();
        use image::ImageEncoder;
        image::codecs::png::PngEncoder::new(&mut out).write_image(&c, 1, 1, image::ExtendedColorType::Rgba8).unwrap();
        format!("data:image/png;base64,{}", base64(&out))
    };
    format!(
        r#"{{"asset":{{"version":"2.0"}},{extra}"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"indices":2,"material":0}}]}}],
        "materials":[{material}],
        "textures":[{{"source":0}},{{"source":1}}],
        "images":[{{"uri":"{}"}},{{"uri":"{}"}}],
        "accessors":[
          {{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
          {{"bufferView":1,"componentType":5126,"count":4,"type":"VEC2"}},
          {{"bufferView":2,"componentType":5123,"count":6,"type":"SCALAR"}}],
        "bufferViews":[{{"buffer":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":32}},
          {{"buffer":0,"byteOffset":80,"byteLength":12}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}]}}"#,
        png([255, 255, 255, 255]),
        png([255, 128, 64, 32]),
        buf.len(),
        base64(&buf)
    )
}

#[test]
fn every_extension_is_imported_with_its_values_and_textures() {
    let mat = r#"{"name":"all","pbrMetallicRoughness":{"metallicFactor":0},
      "normalTexture":{"index":0,"extensions":{"KHR_texture_transform":{"scale":[2,2]}}},
      "extensions":{
        "KHR_materials_ior":{"ior":1.33},
        "KHR_materials_specular":{"specularFactor":0.7,"specularColorFactor":[0.9,0.8,0.7],
           "specularTexture":{"index":1},"specularColorTexture":{"index":0}},
        "KHR_materials_transmission":{"transmissionFactor":0.8,"transmissionTexture":{"index":1}},
        "KHR_materials_volume":{"thicknessFactor":0.25,"attenuationDistance":2.5,"attenuationColor":[0.5,0.6,0.7]},
        "KHR_materials_clearcoat":{"clearcoatFactor":0.9,"clearcoatRoughnessFactor":0.2,
           "clearcoatTexture":{"index":1,"extensions":{"KHR_texture_transform":{"offset":[0.5,0],"rotation":0.5}}},
           "clearcoatRoughnessTexture":{"index":0,"texCoord":1},
           "clearcoatNormalTexture":{"index":0,"scale":0.5}},
        "KHR_materials_sheen":{"sheenColorFactor":[0.3,0.2,0.1],"sheenRoughnessFactor":0.6,
           "sheenColorTexture":{"index":0},"sheenRoughnessTexture":{"index":1}},
        "KHR_materials_emissive_strength":{"emissiveStrength":4}},
      "emissiveFactor":[0.5,0.5,0.5]}"#;
    let used = r#""extensionsUsed":["KHR_materials_ior","KHR_materials_specular","KHR_materials_transmission",
      "KHR_materials_volume","KHR_materials_clearcoat","KHR_materials_sheen","KHR_texture_transform",
      "KHR_materials_emissive_strength"],"extensionsRequired":["KHR_materials_clearcoat","KHR_materials_sheen"],"#;
    let g = material_gltf(mat, used);
    let s = import_gltf_bytes(g.as_bytes(), Path::new("all.gltf"), &ImportOptions::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let m = &s.materials[1];
    assert_eq!(m.ior, 1.33);
    assert_eq!((m.specular, m.specular_color), (0.7, Vec3::new(0.9, 0.8, 0.7)));
    assert!(m.specular_tex.is_some() && m.specular_color_tex.is_some());
    assert_eq!(m.transmission, 0.8);
    assert!(m.transmission_tex.is_some());
    assert_eq!((m.thickness, m.attenuation_distance, m.attenuation_color), (0.25, 2.5, Vec3::new(0.5, 0.6, 0.7)));
    assert!(m.has_volume());
    let sigma = m.absorption();
    assert!((sigma.x - (-(0.5f32).ln() / 2.5)).abs() < 1e-6);
    assert_eq!((m.clearcoat, m.clearcoat_roughness), (0.9, 0.2));
    let ct = m.clearcoat_tex.expect("clearcoat texture");
    // KHR_texture_transform on a raw (clearcoat) slot: T(0.5, 0) · R(0.5) applied to (0, 0).
    assert!((ct.transform * Vec3::new(0.0, 0.0, 1.0) - Vec3::new(0.5, 0.0, 1.0)).length() < 1e-6);
    assert!(
        (ct.transform * Vec3::new(1.0, 0.0, 1.0) - Vec3::new(0.5 + 0.5f32.cos(), -0.5f32.sin(), 1.0)).length() < 1e-6
    );
    assert_eq!(m.clearcoat_roughness_tex.map(|t| t.texcoord), Some(1));
    assert_eq!(m.clearcoat_normal_tex.map(|t| t.1), Some(0.5));
    assert_eq!((m.sheen_color, m.sheen_roughness), (Vec3::new(0.3, 0.2, 0.1), 0.6));
    assert!(m.sheen_color_tex.is_some() && m.sheen_roughness_tex.is_some());
    // The normal texture's transform (scale 2) is read from its raw extension JSON.
    let nt = m.normal_tex.expect("normal texture").0;
    assert!((nt.transform * Vec3::new(1.0, 1.0, 1.0) - Vec3::new(2.0, 2.0, 1.0)).length() < 1e-6);
    assert_eq!(m.emissive, Vec3::splat(2.0));
    // It renders: finite, non-negative.
    let env = EnvLight::new(&CubeMap::constant(8, Vec3::ONE), EnvLightOptions::new());
    let world = World::build(s, env, LightSelect::Power, Background::Probe);
    let cam = Camera::look_at("c", Vec3::new(0.5, 0.5, 2.0), Vec3::new(0.5, 0.5, 0.0), 0.6);
    let img = render(&world, &cam, &opts(8, 8, 8, 1, Strategy::Mis, 8)).image;
    assert!(img.pixels.iter().all(|p| p.is_finite() && p.min_element() >= 0.0));

    // Unlit.
    let g =
        material_gltf(r#"{"extensions":{"KHR_materials_unlit":{}}}"#, r#""extensionsUsed":["KHR_materials_unlit"],"#);
    let s = import_gltf_bytes(g.as_bytes(), Path::new("unlit.gltf"), &ImportOptions::default()).unwrap();
    assert!(s.materials[1].unlit && !s.materials[1].is_emissive());
}

#[test]
fn malformed_raw_extensions_are_warnings_and_unknown_ones_are_named() {
    // A clearcoat texture that does not exist, a sheen colour of the wrong shape and a
    // factor that is a string: the slot is ignored with a warning, the factors take their
    // defaults, and the import succeeds.
    let mat = r#"{"extensions":{"KHR_materials_clearcoat":{"clearcoatFactor":"lots","clearcoatTexture":{"index":7}},
      "KHR_materials_sheen":{"sheenColorFactor":[1,2],"sheenRoughnessTexture":{"texCoord":0}}}}"#;
    let used =
        r#""extensionsUsed":["KHR_materials_clearcoat","KHR_materials_sheen","EXT_made_up","KHR_materials_variants"],"#;
    let g = material_gltf(mat, used);
    let s = import_gltf_bytes(g.as_bytes(), Path::new("bad.gltf"), &ImportOptions::default()).unwrap();
    let m = &s.materials[1];
    assert_eq!((m.clearcoat, m.sheen_color), (0.0, Vec3::ZERO));
    assert!(m.clearcoat_tex.is_none() && m.sheen_roughness_tex.is_none());
    let w = s.warnings.join("\n");
    assert!(w.contains("texture 7, which does not exist"), "{w}");
    assert!(w.contains("sheenRoughnessTexture has no valid texture index"), "{w}");
    // Unknown optional extensions: one warning each, naming them.
    assert_eq!(s.warnings.iter().filter(|x| x.contains("EXT_made_up")).count(), 1, "{w}");
    assert_eq!(s.warnings.iter().filter(|x| x.contains("KHR_materials_variants")).count(), 1, "{w}");
    // Unknown required extensions: an error naming every one of them.
    let req = r#""extensionsRequired":["KHR_draco_mesh_compression","KHR_materials_sheen","KHR_texture_basisu"],"#;
    let g = material_gltf("{}", req);
    let e = import_gltf_bytes(g.as_bytes(), Path::new("req.gltf"), &ImportOptions::default()).unwrap_err().to_string();
    assert!(
        e.contains("req.gltf") && e.contains("KHR_draco_mesh_compression") && e.contains("KHR_texture_basisu"),
        "{e}"
    );
    assert!(!e.contains("KHR_materials_sheen"), "{e}");
}

#[test]
fn fresnel_and_refraction_closed_forms() {
    // Normal incidence: ((η-1)/(η+1))²; TIR beyond the critical angle; Snell's law.
    assert!((fresnel::dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
    assert!((fresnel::dielectric(1.0, 1.0 / 1.5) - 0.04).abs() < 1e-6);
    let crit = (1.0f32 / 1.5).asin();
    assert_eq!(fresnel::dielectric((crit + 0.01).cos(), 1.0 / 1.5), 1.0);
    assert!(fresnel::dielectric((crit - 0.01).cos(), 1.0 / 1.5) < 1.0);
    let wo = Vec3::new(0.6, 0.0, 0.8);
    let wt = fresnel::refract(wo, Vec3::Z, 1.5).unwrap();
    assert!((wt.length() - 1.0).abs() < 1e-6 && wt.z < 0.0);
    assert!((wt.x.abs() * 1.5 - wo.x).abs() < 1e-6, "Snell: {wt}");
    assert!(fresnel::refract(Vec3::new(0.9, 0.0, 0.4359), Vec3::Z, 1.0 / 1.5).is_none());
    let _ = Vec2::ZERO;
}
