//! Rendering: furnace tests, closed forms, unbiased strategies, BSDF sampling,
//! determinism, bad input.

mod common;

use common::*;
use glam::{Vec2, Vec3, Vec4};
use relight::bsdf::Bsdf;
use relight::image::Image;
use relight::integrator::{Appearance, World};
use relight::integrator::{Background, Strategy};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::edges::pixel_is_edge;
use relight::render::{render, EdgeMask, RenderOptions};
use relight::sampling::chi2::{Chi2Test, SIGNIFICANCE};
use relight::scene::demo::{quad, sphere};
use relight::scene::{Camera, Material, Scene};

/// A unit Lambertian sphere of albedo `albedo` at the origin (32 × 16 segments).
fn lambert_sphere(albedo: f32) -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(lambert(albedo));
    sphere(Vec3::ZERO, 1.0, 32, 16).add_to(&mut scene, 0);
    scene
}

/// Mean of the image and its standard error over `k` independent renders (seeds 0..k).
fn mean_se(k: u64, mut f: impl FnMut(u64) -> Image) -> (f64, f64) {
    seeds_mean_se(k, |s| mean(&f(s)))
}

const ALL: [Strategy; 7] = [
    Strategy::Mis,
    Strategy::MisComp,
    Strategy::MisNormal,
    Strategy::Env,
    Strategy::Bsdf,
    Strategy::Cosine,
    Strategy::Uniform,
];

/// The environment light that strategy `s` renders with (as `relight render` builds it).
fn env_opts(s: Strategy) -> EnvLightOptions {
    s.env_light_options()
}

#[test]
fn white_furnace_every_strategy() {
    // A white Lambertian sphere (albedo 1) in a constant environment of radiance 1: every
    // pixel (sphere or background) has expected value 1.
    let scene = lambert_sphere(1.0);
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.9);
    for s in ALL {
        let env = EnvLight::new(&CubeMap::constant(8, Vec3::ONE), env_opts(s));
        let world = World::build(scene.clone(), env, LightSelect::Power, Background::Probe);
        let img = render(&world, &cam, &opts(16, 16, 64, 1, s, 16)).image;
        let m = mean(&img);
        // 256 pixels × 64 samples; per-sample std ≤ ~1 for these estimators, so the image mean
        // has SE ≤ 1/128 ≈ 0.008; 4 SE = 0.03.
        assert!((m - 1.0).abs() < 0.03, "{}: furnace mean {m}", s.name());
        for p in &img.pixels {
            // Each pixel averages 64 samples: within ±0.6 of 1 (≈ 5 SE of a single pixel).
            assert!((p.x - 1.0).abs() < 0.6, "{}: pixel {}", s.name(), p.x);
        }
    }
    // A GGX metal sphere (base 1, roughness 0.5) loses energy (single scattering) but never gains.
    let mut scene = Scene::default();
    scene.materials.push(Material { base_color: Vec4::ONE, metallic: 1.0, roughness: 0.5, ..Material::default() });
    sphere(Vec3::ZERO, 1.0, 32, 16).add_to(&mut scene, 0);
    let env = EnvLight::new(&CubeMap::constant(8, Vec3::ONE), EnvLightOptions::new());
    let world = World::build(scene, env, LightSelect::Power, Background::Color(Vec3::ZERO));
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.5);
    let img = render(&world, &cam, &opts(16, 16, 64, 2, Strategy::Mis, 16)).image;
    let centre = img.get(8, 8).x;
    assert!(centre <= 1.0 + 0.05 && centre > 0.8, "GGX furnace at the centre {centre}");
    assert!(img.pixels.iter().all(|p| p.x <= 1.1), "a GGX pixel gained energy");
}

/// A 6×16² cube of radiance `ls` over the upper hemisphere and black below.
fn upper_sky(ls: f32) -> CubeMap {
    let c0 = CubeMap::constant(16, Vec3::ZERO);
    CubeMap::from_fn(16, |f, x, y| if c0.texel_dir(f, x, y).y > 0.0 { Vec3::splat(ls) } else { Vec3::ZERO })
}

#[test]
fn lambertian_plane_under_a_constant_sky_matches_the_closed_form() {
    // Sky of radiance Ls = 2 over the upper hemisphere, black below: E = π Ls, so the plane's
    // radiance is ρ Ls = 0.5 · 2 = 1 for every strategy.
    let cube = upper_sky(2.0);
    // The cube's upper hemisphere is made of whole texels of the ±X/±Z faces' upper halves and
    // the +Y face, so the sky is exactly the hemisphere (n even).
    let cam = Camera::look_at("c", Vec3::new(0.0, 5.0, 0.01), Vec3::ZERO, 0.3);
    for s in ALL {
        let env = EnvLight::new(&cube, env_opts(s));
        let world = World::build(plane_scene(0.5), env, LightSelect::Power, Background::Probe);
        let (m, se) = mean_se(6, |seed| render(&world, &cam, &opts(8, 8, 32, seed, s, 2)).image);
        assert!((m - 1.0).abs() < 4.0 * se.max(1e-4), "{}: {m} ± {se} vs 1", s.name());
    }
}

#[test]
fn alpha_mask_and_blend_occluders_let_the_right_share_of_light_through() {
    // The plane of the sky test (ρ = 0.5) under a sky of radiance 1 over the upper hemisphere,
    // with a black sheet (albedo 0) at height 1 covering it, seen from above through the sheet:
    // - MASK with alpha below the cutoff: the sheet is a hole everywhere, so the image is the
    //   plane, ρ Ls = 0.5;
    // - MASK with alpha above it: the sheet is opaque and black, 0;
    // - BLEND with alpha 0.25: camera rays pass with probability 0.75, and so do the plane's
    //   rays to the sky, 0.75 · 0.5 · 0.75 = 0.28125.
    // The sheet is 100 m wide at 1 m: it hides the sky only below 1.2° of elevation, which
    // carries 4e-4 of the irradiance. The BLEND coverage is a hash of the hit point, uniform
    // over the sheet, so its mean is within the stated 2% of 0.75 per crossing.
    let cube = upper_sky(1.0);
    let cam = Camera::look_at("c", Vec3::new(0.0, 5.0, 0.01), Vec3::ZERO, 0.3);
    let cases = [
        (0.2, relight::scene::AlphaMode::Mask(0.5), 0.5),
        (0.8, relight::scene::AlphaMode::Mask(0.5), 0.0),
        (0.25, relight::scene::AlphaMode::Blend, 0.28125),
    ];
    for (alpha, mode, expected) in cases {
        let mut scene = plane_scene(0.5);
        let mut sheet = lambert(0.0);
        sheet.base_color.w = alpha;
        sheet.alpha = mode;
        sheet.double_sided = true;
        scene.materials.push(sheet);
        quad(Vec3::new(-50.0, 1.0, 50.0), Vec3::new(100.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -100.0), 1.0)
            .add_to(&mut scene, 1);
        for s in [Strategy::MisNormal, Strategy::Bsdf] {
            let env = EnvLight::new(&cube, env_opts(s));
            let world = World::build(scene.clone(), env, LightSelect::Power, Background::Probe);
            assert!(!world.opaque, "a scene with alpha counted as opaque");
            let (m, se) = mean_se(4, |seed| render(&world, &cam, &opts(8, 8, 64, seed, s, 2)).image);
            let tol = 4.0 * se.max(1e-4) + 0.02 * expected;
            assert!((m - expected).abs() < tol, "{:?}, {}: {m} ± {se} vs {expected}", mode, s.name());
        }
    }
}

/// `opts` with `split` paths per camera sample.
fn split_opts(w: usize, h: usize, spp: u32, seed: u64, s: Strategy, max_depth: u32, split: u32) -> RenderOptions {
    let mut o = opts(w, h, spp, seed, s, max_depth);
    o.settings.split = split;
    o
}

#[test]
fn split_paths_count_the_first_hit_once_and_keep_the_closed_forms() {
    // Several paths per camera sample (`--split`) share the first hit: its emission and
    // punctual lights count once, and the paths average. Closed forms with 3 paths per sample
    // (a count that is no power of two) in three strategies: the white furnace (expected 1
    // everywhere, within 0.03 as in `white_furnace_every_strategy`) and the sky plane
    // (ρ Ls = 1, within 4 standard errors of six seeds).
    let furnace = lambert_sphere(1.0);
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.9);
    let sky_cam = Camera::look_at("c", Vec3::new(0.0, 5.0, 0.01), Vec3::ZERO, 0.3);
    for s in [Strategy::MisNormal, Strategy::Bsdf, Strategy::Env] {
        let env = EnvLight::new(&CubeMap::constant(8, Vec3::ONE), env_opts(s));
        let world = World::build(furnace.clone(), env, LightSelect::Power, Background::Probe);
        let m = mean(&render(&world, &cam, &split_opts(16, 16, 16, 1, s, 16, 3)).image);
        assert!((m - 1.0).abs() < 0.03, "{}: furnace mean {m} with 3 paths per sample", s.name());
        let env = EnvLight::new(&upper_sky(2.0), env_opts(s));
        let world = World::build(plane_scene(0.5), env, LightSelect::Power, Background::Probe);
        let (m, se) = mean_se(6, |seed| render(&world, &sky_cam, &split_opts(8, 8, 8, seed, s, 2, 3)).image);
        assert!((m - 1.0).abs() < 4.0 * se.max(1e-4), "{}: sky plane {m} ± {se} with 3 paths per sample", s.name());
    }
    // A point light (intensity 8, 2 m above the plane, L = ρ/π · I/d²: exact up to the pixel
    // footprint, 2e-3) and an emissive panel seen directly (its emission, 2, exactly): counted
    // once, not once per path.
    let mut scene = plane_scene(0.5);
    scene.lights.push(relight::scene::PunctualLight {
        kind: relight::scene::PunctualKind::Point,
        position: Vec3::new(0.0, 2.0, 0.0),
        direction: Vec3::NEG_Y,
        intensity: Vec3::splat(8.0),
    });
    let env = EnvLight::new(&CubeMap::constant(4, Vec3::ZERO), EnvLightOptions::new());
    let world = World::build(scene, env, LightSelect::Power, Background::Color(Vec3::ZERO));
    let cam_p = Camera::look_at("c", Vec3::new(0.0, 0.6, 3.0), Vec3::ZERO, 0.002);
    let m = mean(&render(&world, &cam_p, &split_opts(2, 2, 4, 0, Strategy::MisNormal, 2, 4)).image) as f32;
    let expected = 0.5 / std::f32::consts::PI * 8.0 / 4.0;
    assert!((m - expected).abs() < 2e-3 * expected, "point light {m} vs {expected} with 4 paths per sample");
    let mut scene = Scene::default();
    scene.materials.push(Material { emissive: Vec3::splat(2.0), ..lambert(0.0) });
    quad(Vec3::new(-1.0, -1.0, 0.0), Vec3::new(2.0, 0.0, 0.0), Vec3::new(0.0, 2.0, 0.0), 1.0).add_to(&mut scene, 0);
    let env = EnvLight::new(&CubeMap::constant(4, Vec3::ZERO), EnvLightOptions::new());
    let world = World::build(scene, env, LightSelect::Power, Background::Color(Vec3::ZERO));
    let cam_e = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.2);
    let img = render(&world, &cam_e, &split_opts(4, 4, 4, 0, Strategy::MisNormal, 8, 4)).image;
    assert!(img.pixels.iter().all(|p| (p.x - 2.0).abs() < 1e-5), "emitter seen directly: {:?}", img.pixels[0]);
}

/// The Lambertian sphere (albedo 0.8) under a sky over the upper hemisphere (radiance 1),
/// against a black background, for strategy `s`, and a camera 3 m away that frames it.
fn sky_sphere(s: Strategy) -> (World, Camera) {
    let env = EnvLight::new(&upper_sky(1.0), env_opts(s));
    let world = World::build(lambert_sphere(0.8), env, LightSelect::Power, Background::Color(Vec3::ZERO));
    (world, Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.8))
}

#[test]
fn split_paths_cut_the_error_like_more_samples() {
    // A Lambertian sphere (albedo 0.8) under a sky over the upper hemisphere, BSDF sampling
    // alone: the error against a 512-spp render at 8 spp with 4 paths per sample must be near
    // that of 32 spp (the same number of paths; measured 0.97, the silhouette's pixels taking 4
    // camera samples of one path each; 1.24 when every pixel is split alike, since splitting
    // leaves the coverage noise of the camera samples) and well below that of
    // 8 spp with one path (ideal ratio 0.25; the bound 0.45 fails if the paths shared numbers,
    // which would leave the error of one path).
    let (world, cam) = sky_sphere(Strategy::Bsdf);
    let img = |spp: u32, split: u32, seed: u64| {
        render(&world, &cam, &split_opts(16, 16, spp, seed, Strategy::Bsdf, 4, split)).image
    };
    let reference = img(512, 1, 99);
    let mse = |spp: u32, split: u32| -> f64 {
        (0..4u64)
            .map(|seed| {
                let im = img(spp, split, seed);
                im.pixels.iter().zip(&reference.pixels).map(|(a, b)| ((a.x - b.x) as f64).powi(2)).sum::<f64>()
            })
            .sum::<f64>()
    };
    let (one, four, more) = (mse(8, 1), mse(8, 4), mse(32, 1));
    eprintln!("mse: 8 spp {one:.3e}, 8 spp × 4 paths {four:.3e}, 32 spp {more:.3e}");
    assert!(four < 0.45 * one, "4 paths per sample: {four:.3e} against one path {one:.3e}");
    assert!(four < 1.5 * more && more < 1.5 * four, "4 paths per sample {four:.3e} against 32 spp {more:.3e}");
}

#[test]
fn lambertian_plane_under_a_square_panel_matches_the_form_factor() {
    // A square emitter of side 2a = 1 at height h = 1 above the origin, radiance Le = 3,
    // emitting downwards; black environment. The irradiance below its centre is
    // E = π Le F, with F the point-to-rectangle form factor, four times that of an a × a
    // rectangle with a corner above the point (X = Y = a / h):
    // F₁ = 1/(2π) [X/√(1+X²) atan(Y/√(1+X²)) + Y/√(1+Y²) atan(X/√(1+Y²))].
    let (a, h, le, rho) = (0.5f64, 1.0f64, 3.0f32, 0.8f32);
    let x = a / h;
    let f1 = 1.0 / (2.0 * std::f64::consts::PI) * 2.0 * (x / (1.0 + x * x).sqrt() * (x / (1.0 + x * x).sqrt()).atan());
    let expected = rho as f64 * le as f64 * 4.0 * f1; // L = ρ/π · E = ρ Le F
    let mut scene = plane_scene(rho);
    scene.materials.push(Material {
        emissive: Vec3::splat(le),
        base_color: Vec4::new(0.0, 0.0, 0.0, 1.0),
        metallic: 0.0,
        ..Material::default()
    });
    // Normal u × v = -Y (downwards).
    quad(Vec3::new(-0.5, 1.0, -0.5), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0), 1.0).add_to(&mut scene, 1);
    // A narrow camera from the side, aimed at the origin under the panel.
    let cam = Camera::look_at("c", Vec3::new(3.0, 0.6, 0.0), Vec3::ZERO, 0.004);
    for s in [Strategy::Mis, Strategy::Env, Strategy::Bsdf, Strategy::Cosine] {
        let env = EnvLight::new(&CubeMap::constant(4, Vec3::ZERO), EnvLightOptions::new());
        let world = World::build(scene.clone(), env, LightSelect::Power, Background::Color(Vec3::ZERO));
        let (m, se) = mean_se(6, |seed| render(&world, &cam, &opts(4, 4, 64, seed, s, 2)).image);
        assert!((m - expected).abs() < 4.0 * se.max(1e-4), "{}: {m} ± {se} vs form factor {expected}", s.name());
    }
}

#[test]
fn every_strategy_converges_to_the_same_image() {
    // The demo scene's spheres and ground under the soft forest probe: per-image means agree
    // within 4 standard errors with the MIS one. The emissive panel is left out here: found
    // only by chance, it makes the cosine, uniform and BSDF estimators so heavy-tailed that a
    // standard error from a dozen renders is unreliable (measured: cosine 5 "SE" off with
    // plain random numbers). Likewise roughness is kept ≥ 0.3: the polished copper sphere
    // (α = 0.0025) is a near-delta lobe that uniform directions almost never hit.
    // Area lights are tested per strategy by the form-factor test.
    let mut scene = relight::scene::gltf_import::import_gltf_bytes(
        relight::scene::demo::DEMO_GLB,
        std::path::Path::new("demo"),
        &Default::default(),
    )
    .unwrap();
    for m in &mut scene.materials {
        m.emissive = Vec3::ZERO;
        m.roughness = m.roughness.max(0.3);
    }
    let probe = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("probes/forest_256.hdr");
    let cube = relight::probe::read_probe_source(
        &probe,
        relight::probe::InputMapping::Auto,
        &relight::image::Limits::from_env(),
    )
    .unwrap()
    .to_cube(Some(32), 0.0);
    let cam = scene.cameras[0].clone();
    let mut results = Vec::new();
    for s in ALL {
        let env = EnvLight::new(&cube, env_opts(s));
        let world = World::build(scene.clone(), env, LightSelect::Power, Background::Color(Vec3::ZERO));
        let spp =
            if matches!(s, Strategy::Mis | Strategy::MisComp | Strategy::MisNormal | Strategy::Env) { 4 } else { 16 };
        results.push((s, mean_se(12, |seed| render(&world, &cam, &opts(24, 14, spp, seed, s, 4)).image)));
    }
    let (m0, se0) = results[0].1;
    for (s, (m, se)) in &results[1..] {
        let bound = 4.0 * (se0 * se0 + se * se).sqrt();
        assert!((m - m0).abs() < bound, "{}: mean {m} ± {se} vs mis {m0} ± {se0}", s.name());
    }
}

#[test]
fn glossy_reflections_seen_from_the_ground_agree_across_strategies() {
    // Ground paths that bounce off a glossy dielectric sphere (roughness 0.3, where the normal
    // bins mix in the lobe set at secondary vertices) under a sky with a broad sun: the
    // per-normal distributions must give the image of the plain one and of BSDF sampling
    // alone, within 4 standard errors of their difference (12 seeds each). The camera looks at
    // the ground beside and under the sphere, so that most of the indirect light comes through
    // the sphere's glossy lobe. The standard errors are 0.1% of the mean for the normal bins,
    // 0.5% for BSDF sampling: a bias of about 0.6% of the image fails it.
    let mut scene = plane_scene(0.5);
    scene.materials.push(Material {
        base_color: Vec4::new(0.8, 0.3, 0.2, 1.0),
        metallic: 0.0,
        roughness: 0.3,
        ..Material::default()
    });
    sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 48, 24).add_to(&mut scene, 1);
    let sun = Vec3::new(0.6, 0.5, 0.3).normalize();
    let c0 = CubeMap::constant(16, Vec3::ZERO);
    let cube = CubeMap::from_fn(16, |f, x, y| {
        let d = c0.texel_dir(f, x, y);
        let sky = if d.y > 0.0 { Vec3::new(0.3, 0.4, 0.6) } else { Vec3::ZERO };
        sky + Vec3::splat(40.0 * d.dot(sun).max(0.0).powi(64))
    });
    let cam = Camera::look_at("c", Vec3::new(-1.5, 2.5, 3.0), Vec3::new(0.6, 0.0, -0.6), 0.8);
    let run = |s: Strategy| {
        let env = EnvLight::new(&cube, env_opts(s));
        let world = World::build(scene.clone(), env, LightSelect::Power, Background::Color(Vec3::ZERO));
        let spp = if s == Strategy::Bsdf { 32 } else { 8 };
        mean_se(12, |seed| render(&world, &cam, &split_opts(16, 16, spp, seed, s, 3, 4)).image)
    };
    let (m0, se0) = run(Strategy::MisNormal);
    for s in [Strategy::Mis, Strategy::Bsdf] {
        let (m, se) = run(s);
        let bound = 4.0 * (se0 * se0 + se * se).sqrt();
        assert!((m - m0).abs() < bound, "{}: {m} ± {se} against mis-normal {m0} ± {se0}", s.name());
    }
}

#[test]
fn chi2_bsdf_sampling_and_pdf_agreement() {
    let mut rng = relight::sampling::rng::Rng::new(4);
    for (metallic, rough) in [(0.0, 1.0), (0.0, 0.5), (0.5, 0.3), (1.0, 0.3), (1.0, 0.6)] {
        let b = Bsdf::new(Vec3::new(0.8, 0.6, 0.4), metallic, rough, 1.0, Vec3::ONE, 1.5);
        for theta in [10f32, 45.0, 75.0, 87.0] {
            let t = theta.to_radians();
            let wo = Vec3::new(t.sin(), 0.0, t.cos());
            let mut lobe = relight::sampling::rng::Rng::new(9);
            // At θo = 87° the lobes lie along the horizon, where the pdf changes fast within a
            // cell: a 10×10 rule per cell misjudges the expected counts (p < 1e-60 for metallic
            // 0.5, roughness 0.3, with either lobe-selection rule); 40×40 resolves them.
            let r = Chi2Test::new(32, 64).quadrature(if theta > 80.0 { 40 } else { 10 }).run(
                500_000,
                17,
                |u| b.sample(wo, lobe.next_f32(), u).map(|s| s.wi),
                |wi| b.pdf(wo, wi),
            );
            assert!(r.p_value > SIGNIFICANCE, "metallic {metallic} roughness {rough} θo {theta}: {r:?}");
            for _ in 0..2000 {
                if let Some(s) = b.sample(wo, rng.next_f32(), rng.next_vec2()) {
                    assert!((b.pdf(wo, s.wi) - s.pdf).abs() <= 1e-4 * s.pdf.max(1e-6));
                    assert!((b.eval(wo, s.wi) - s.f).abs().max_element() < 1e-6);
                }
            }
        }
    }
    // Reciprocity: f(wo, wi) = f(wi, wo).
    let b = Bsdf::new(Vec3::new(0.8, 0.6, 0.4), 0.3, 0.4, 0.7, Vec3::ONE, 1.5);
    for _ in 0..1000 {
        let a = relight::sampling::warp::cosine_hemisphere(rng.next_vec2());
        let c = relight::sampling::warp::cosine_hemisphere(rng.next_vec2());
        assert!((b.eval(a, c) - b.eval(c, a)).abs().max_element() < 1e-4 * b.eval(a, c).max_element().max(1.0));
    }
    let _ = Vec2::ZERO;
}

/// The lobe choice of a glossy plastic at grazing angles: the second moment of the one-sample
/// estimate of its albedo, `M(p) = ∫ (f cos θi)² / pdf_p dωi` with
/// `pdf_p = p·pdf_GGX + (1 − p)·cos θi / π`, at the BSDF's own `p = p_spec(cos θo)` is within
/// 10% of the best `p` of a scan of 0.05…0.95 (measured: within 2.2% at every angle here).
/// The lobe probability used to be fixed at its normal-incidence value (0.14 here), which at
/// θo ≥ 80° gives 1.7–3.6× the best second moment and made fireflies on the rims of glossy
/// objects; this test fails for it. Every `M(p)` is estimated from the same 400,000 directions
/// drawn from the half-and-half mixture of the two lobes, so the noise of each ratio mostly
/// cancels (the defensive mixture keeps `(f cos)²/(pdf_p q)` bounded); `M` is flat near its
/// minimum (a 0.05 step in `p` changes it by < 2.5%), so the margin is not eaten by the grid.
/// The probability has a floor, `MIN_P_SPEC` = 0.3, for the sake of MIS (the
/// light samples cover the diffuse lobe's direct light; see `LobeSelect`): at θo ≤ 60°, where
/// this plastic's weights give 0.14, the floor decides, and this test bounds what it may cost
/// the albedo estimate (measured: 1.088× the best at roughness 0.2, 1.027× at 0.45; a floor of
/// 0.35 fails).
#[test]
fn glossy_lobe_choice_is_near_the_best_at_grazing_angles() {
    use relight::bsdf::{microfacet, sample_vndf};
    use std::f32::consts::FRAC_1_PI;
    let mut rng = relight::sampling::rng::Rng::new(12);
    for rough in [0.2f32, 0.45] {
        let b = Bsdf::new(Vec3::new(0.8, 0.1, 0.1), 0.0, rough, 1.0, Vec3::ONE, 1.5);
        let alpha = rough * rough;
        for theta in [0f32, 60.0, 80.0, 85.0, 88.0] {
            let t = theta.to_radians();
            let wo = Vec3::new(t.sin(), 0.0, t.cos());
            let grid: Vec<f32> = (1..=19).map(|i| i as f32 * 0.05).collect();
            let own = b.p_spec(wo.z);
            let mut m_grid = vec![0f64; grid.len()];
            let mut m_own = 0f64;
            let n = 400_000;
            for _ in 0..n {
                let (ul, u) = (rng.next_f32(), rng.next_vec2());
                let wi = if ul < 0.5 {
                    microfacet::reflect(wo, sample_vndf(wo, alpha, u))
                } else {
                    relight::sampling::warp::cosine_hemisphere(u)
                };
                if wi.z <= 0.0 {
                    continue;
                }
                let (ps, pd) = (microfacet::pdf_reflect(alpha, wo, wi), wi.z * FRAC_1_PI);
                let q = 0.5 * (ps + pd);
                let g = relight::image::luminance(b.eval(wo, wi)) * wi.z;
                let m = |p: f32| (g * g / ((p * ps + (1.0 - p) * pd) * q)) as f64;
                for (acc, &p) in m_grid.iter_mut().zip(&grid) {
                    *acc += m(p);
                }
                m_own += m(own);
                // The BSDF's own pdf is this mixture at p_spec(cos θo).
                let pdf = b.pdf(wo, wi);
                let mix = own * ps + (1.0 - own) * pd;
                assert!((pdf - mix).abs() <= 1e-4 * mix, "pdf {pdf} vs mixture {mix}");
            }
            let best = m_grid.iter().cloned().fold(f64::INFINITY, f64::min);
            let ratio = m_own / best;
            assert!(ratio < 1.10, "roughness {rough} θo {theta}: p_spec {own} has second moment {ratio:.3}× the best");
            assert!(own >= relight::bsdf::MIN_P_SPEC, "θo {theta}: p_spec {own} below the floor");
        }
    }
}

/// The core BSDF chooses its lobe with the direction's own `u.x` (see `Bsdf::sample`): GGX
/// from `(u.x / p, u.y)` when `u.x < p`, else the diffuse lobe from `((u.x − p)/(1 − p), u.y)`.
/// Each sample must be exactly one of those two directions, and over N = 64 jittered strata
/// of `u.x` exactly `⌊N p⌋` or `⌈N p⌉` must be GGX, where an independent lobe number would
/// give a binomial count (standard deviation `√(N p (1 − p))` = 2.4–4 here) and directions
/// from the unscaled `u`, matching neither. (The chi-square tests check the distribution.)
#[test]
fn lobe_choice_is_stratified_with_the_direction() {
    use relight::bsdf::{microfacet, sample_vndf};
    let mut rng = relight::sampling::rng::Rng::new(5);
    let rough = 0.3f32;
    let b = Bsdf::new(Vec3::new(0.8, 0.1, 0.1), 0.0, rough, 1.0, Vec3::ONE, 1.5);
    let n = 64usize;
    let one_minus = relight::sampling::rng::ONE_MINUS_EPSILON;
    for trial in 0..30 {
        let t = (2.0 + 2.5 * trial as f32).to_radians();
        let wo = Vec3::new(t.sin(), 0.0, t.cos());
        let p = b.p_spec(wo.z);
        let mut ggx = 0;
        for i in 0..n {
            let u = Vec2::new((i as f32 + rng.next_f32()) / n as f32, rng.next_f32());
            let Some(s) = b.sample(wo, rng.next_f32(), u) else { continue };
            let g = microfacet::reflect(wo, sample_vndf(wo, rough * rough, Vec2::new((u.x / p).min(one_minus), u.y)));
            let d = relight::sampling::warp::cosine_hemisphere(Vec2::new(((u.x - p) / (1.0 - p)).min(one_minus), u.y));
            let (is_g, is_d) = (s.wi.distance(g) < 1e-5, s.wi.distance(d) < 1e-5);
            assert!(is_g != is_d, "θo {:.1}°, u {u}: {} is neither lobe's direction for this u", t.to_degrees(), s.wi);
            assert_eq!(is_g, u.x < p, "θo {:.1}°, u {u}: lobe not chosen by u.x < p = {p}", t.to_degrees());
            ggx += usize::from(is_g);
        }
        let (lo, hi) = ((n as f32 * p).floor() as usize, (n as f32 * p).ceil() as usize);
        // GGX directions below the surface are rejected (`None`), so the count may fall short.
        assert!(ggx <= hi && ggx + 2 >= lo, "θo {:.1}°: {ggx} of {n} GGX samples for p_spec {p:.3}", t.to_degrees());
    }
}

#[test]
fn same_image_with_one_and_two_threads() {
    let dir = tempfile::tempdir().unwrap();
    let a = dir.path().join("a.exr");
    let b = dir.path().join("b.exr");
    for (p, t) in [(&a, "1"), (&b, "2")] {
        let r =
            relight(&["render", "--size", "64x36", "--spp", "4", "--threads", t, "--quiet", "-o", p.to_str().unwrap()]);
        assert_eq!(r.0, 0, "{}", r.2);
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "renders differ between 1 and 2 threads");
    // A different seed gives a different image (the comparison can fail).
    let c = dir.path().join("c.exr");
    assert_eq!(
        relight(&["render", "--size", "64x36", "--spp", "4", "--seed", "1", "--quiet", "-o", c.to_str().unwrap()]).0,
        0
    );
    assert_ne!(std::fs::read(&a).unwrap(), std::fs::read(&c).unwrap());
}

/// The demo scene under its shipped probe (resampled to a 64² cube), and its camera.
fn demo_world() -> (World, Camera) {
    let path = std::path::Path::new("demo.glb");
    let scene =
        relight::scene::gltf_import::import_gltf_bytes(relight::scene::demo::DEMO_GLB, path, &Default::default())
            .unwrap();
    let limits = relight::image::Limits::default();
    let (img, info) = relight::image::io::decode_image(relight::scene::demo::DEMO_PROBE_HDR, path, &limits).unwrap();
    let probe = relight::probe::load::probe_from_image(path, img, info, relight::probe::InputMapping::Latlong).unwrap();
    let env = EnvLight::new(&probe.to_cube(Some(64), 0.0), EnvLightOptions::new());
    let cam = scene.cameras[0].clone();
    (World::build(scene, env, LightSelect::Power, Background::Probe), cam)
}

/// Pixel `i`'s mean over `imgs` (its channels summed) and its sample variance.
fn pixel_mean_var(imgs: &[Image], i: usize) -> (f64, f64) {
    let v: Vec<f64> = imgs.iter().map(|m| m.pixels[i].element_sum() as f64).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (mean, v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64)
}

/// What a ray through every pixel corner of a `w × h` image sees, `(w + 1) × (h + 1)`, rows
/// first.
fn every_corner(world: &World, cam: &Camera, w: usize, h: usize) -> Vec<Vec<Appearance>> {
    let rays = cam.rays(w as f32 / h as f32);
    let corner = |x: usize, y: usize| {
        let (o, d) = rays.ray(Vec2::new(x as f32 / w as f32, y as f32 / h as f32));
        world.appearance(o, d)
    };
    (0..=h).map(|y| (0..=w).map(|x| corner(x, y)).collect()).collect()
}

/// Whether each pixel of a `w × h` image is an edge pixel by the rule of `EdgeMask::find`,
/// with a ray through every pixel corner (the mask traces a quarter of them where the image is
/// smooth).
fn edge_pixels_traced_at_every_corner(world: &World, cam: &Camera, w: usize, h: usize) -> Vec<bool> {
    let c = every_corner(world, cam, w, h);
    let mut edge = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let q = [c[y][x], c[y][x + 1], c[y + 1][x], c[y + 1][x + 1]];
            edge.push(pixel_is_edge(&q));
        }
    }
    edge
}

#[test]
fn edge_pixels_are_where_the_corners_differ_and_take_camera_samples() {
    // The mask: on a sphere against the background it is exactly the pixels whose corners see
    // different things; on the demo (textures, creases, thin gaps between spheres) it may miss
    // features that touch no corner of a 2×2 block, at most 2% of the edge pixels, and marks
    // nothing the full rule does not.
    let (world, cam) = sky_sphere(Strategy::MisNormal);
    let (w, h) = (24, 24);
    let at = |m: &EdgeMask| (0..w * h).map(|i| m.is_edge(i % w, i / w)).collect::<Vec<_>>();
    let mask = EdgeMask::find(&world, &cam.rays(1.0), w, h);
    let full = edge_pixels_traced_at_every_corner(&world, &cam, w, h);
    let wrong = at(&mask).iter().zip(&full).filter(|(a, b)| a != b).count();
    assert_eq!(wrong, 0, "sphere: {wrong} pixels differ from the rule traced at every corner");
    let n = mask.count();
    // The silhouette: a ring one to two pixels wide around a disc 14 pixels across.
    assert!(n > 40 && n < 200, "sphere: {n} edge pixels of {}", w * h);
    let (demo, demo_cam) = demo_world();
    let (dw, dh) = (97, 55); // odd sizes: the last block column and row are one pixel wide
    let full = edge_pixels_traced_at_every_corner(&demo, &demo_cam, dw, dh);
    let dm = EdgeMask::find(&demo, &demo_cam.rays(dw as f32 / dh as f32), dw, dh);
    let found: Vec<bool> = (0..dw * dh).map(|i| dm.is_edge(i % dw, i / dw)).collect();
    assert!(found.iter().zip(&full).all(|(f, e)| !f || *e), "demo: the mask marks a pixel the full rule does not");
    let (nf, ne) = (found.iter().filter(|&&e| e).count(), full.iter().filter(|&&e| e).count());
    eprintln!("sphere {n} edge pixels; demo {nf} found, {ne} by every corner");
    assert!(nf as f64 >= 0.98 * ne as f64 && nf < dw * dh, "demo: {nf} edge pixels found, {ne} by every corner");

    // The render: pixels off the mask take the same samples with and without the rule (bit
    // for bit); edge pixels take 4 camera samples of one path instead of one of 4 paths, and
    // their error against a 1024-spp render falls (the silhouette's coverage noise is the
    // camera samples'; measured 0.18 of the uniform split's over 4 seeds, bound 0.5).
    let o = |spp: u32, seed: u64, split: u32, edges: bool| {
        let mut o = split_opts(w, h, spp, seed, Strategy::MisNormal, 4, split);
        o.settings.split_edges = edges;
        o
    };
    let reference = render(&world, &cam, &o(1024, 99, 1, true)).image;
    let (mut err_edges, mut err_uniform) = (0.0f64, 0.0f64);
    for seed in 0..4 {
        let a = render(&world, &cam, &o(4, seed, 4, true));
        let b = render(&world, &cam, &o(4, seed, 4, false));
        assert_eq!(a.edge_pixels, n);
        assert_eq!(b.edge_pixels, 0);
        for i in 0..w * h {
            let (pa, pb, pr) = (a.image.pixels[i], b.image.pixels[i], reference.pixels[i]);
            if mask.is_edge(i % w, i / w) {
                err_edges += ((pa.x - pr.x) as f64).powi(2);
                err_uniform += ((pb.x - pr.x) as f64).powi(2);
            } else {
                assert_eq!(pa.to_array().map(f32::to_bits), pb.to_array().map(f32::to_bits), "pixel {i}");
            }
        }
    }
    eprintln!("edge pixels' squared error: {err_edges:.3e} with camera samples, {err_uniform:.3e} split alike");
    assert!(err_edges < 0.5 * err_uniform, "edge pixels: {err_edges:.3e} against {err_uniform:.3e}");
}

#[test]
fn polished_metal_takes_camera_samples_where_its_reflection_changes_across_the_pixel() {
    // The mirror rule (`LOBE_FOOTPRINT`): on the demo it marks the polished copper sphere
    // (α = 0.0025), whose paths all leave in one direction, and nothing that has a diffuse
    // lobe or a lobe as wide as the rough gold's (α = 0.25). On those pixels 4 camera samples
    // of one path have variance (V_c + V_p) / 4 against V_c + V_p / 4 for one camera sample of
    // 4 paths, V_c being what the pixel reflects changing across it: measured at 1 spp, per
    // pixel over 24 seeds, 0.75 and 0.76 of the uniform split's (two sets of seeds), bound 0.9.
    let (world, cam) = demo_world();
    let (w, h) = (97, 55);
    let c = every_corner(&world, &cam, w, h);
    let material = |name: &str| world.scene.materials.iter().position(|m| m.name == name).unwrap() as u32;
    let (copper, gold) = (material("polished_copper"), material("rough_gold"));
    let no_mirror = |a: Appearance| Appearance { lobe_alpha: f32::INFINITY, ..a };
    let (mut by_mirror, mut copper_inside, mut copper_marked, mut gold_marked) = (vec![false; w * h], 0, 0, 0);
    for y in 0..h {
        for x in 0..w {
            let q = [c[y][x], c[y][x + 1], c[y + 1][x], c[y + 1][x + 1]];
            let mirror_only = pixel_is_edge(&q) && !pixel_is_edge(&q.map(no_mirror));
            by_mirror[y * w + x] = mirror_only;
            if mirror_only {
                assert!(q.iter().all(|a| a.lobe_alpha.is_finite()), "({x}, {y}): marked off a glossy-only surface");
            }
            if q.iter().all(|a| a.material == copper) {
                copper_inside += 1;
                copper_marked += usize::from(pixel_is_edge(&q));
            }
            gold_marked += usize::from(mirror_only && q[0].material == gold);
        }
    }
    eprintln!("copper: {copper_marked} of {copper_inside} inside pixels are edge pixels; gold: {gold_marked} by the mirror rule");
    assert!(copper_inside >= 20 && copper_marked == copper_inside, "copper: {copper_marked} of {copper_inside}");
    assert_eq!(gold_marked, 0);
    let mask = EdgeMask::find(&world, &cam.rays(w as f32 / h as f32), w, h);
    assert!(
        by_mirror.iter().enumerate().all(|(i, &m)| !m || mask.is_edge(i % w, i / w)),
        "the mask misses a mirror-rule pixel"
    );

    let o = |spp: u32, seed: u64, split: u32, edges: bool| {
        let mut o = split_opts(w, h, spp, seed, Strategy::MisNormal, 8, split);
        o.settings.split_edges = edges;
        o
    };
    // Each pixel's variance over seeds, relative to its mean (no reference, whose own noise
    // would be common to both).
    let seeds = 24;
    let variance = |edges: bool| -> f64 {
        let imgs: Vec<Image> = (0..seeds).map(|s| render(&world, &cam, &o(1, 1000 + s, 4, edges)).image).collect();
        (0..w * h)
            .filter(|&i| by_mirror[i])
            .map(|i| {
                let (mean, var) = pixel_mean_var(&imgs, i);
                var / (mean * mean + 0.01)
            })
            .sum()
    };
    let (v_edges, v_uniform) = (variance(true), variance(false));
    eprintln!("mirror-rule pixels' relative variance: {v_edges:.3e} with camera samples, {v_uniform:.3e} split alike");
    assert!(v_edges < 0.9 * v_uniform, "mirror-rule pixels: {v_edges:.3e} against {v_uniform:.3e}");
}

#[test]
fn paths_fork_past_polished_metal_keeping_the_mean_and_cutting_the_noise() {
    // `Settings::fork`: on the demo, the polished copper sphere's pixels (edge pixels, so one
    // path per camera sample) fork into 4 paths at the ground they reflect. The forks carry a
    // quarter of the throughput each, so where the copper reflects the ground its mean over
    // 24 seeds at 1 spp must agree with the unforked paths' (12 seeds at 16 spp) within 4
    // standard errors of the difference (each about 2% of the mean: a missing 1/4, or light
    // sampled once too often at the fork, is many of them), and its per-pixel variance over
    // 24 seeds at 1 spp must fall: measured 0.022 of the unforked (the caustic seen in the
    // copper: rare paths that find the sun through the copper again), bound 0.5.
    let (demo, cam) = demo_world();
    // Under a sky with a sun (of 1/64 of the sky's solid angle), as `relight render` lights
    // it, the sun's caustic off the copper onto the ground is what the copper reflects.
    let sun = Vec3::new(0.5, 0.6, 0.3).normalize();
    let c0 = CubeMap::constant(32, Vec3::ZERO);
    let sky = CubeMap::from_fn(32, |f, x, y| {
        let d = c0.texel_dir(f, x, y);
        Vec3::new(0.4, 0.5, 0.8) * (0.5 + 0.5 * d.y.max(0.0)) + Vec3::splat(2000.0 * d.dot(sun).max(0.0).powi(400))
    });
    let env = EnvLight::new(&sky, env_opts(Strategy::MisNormal));
    let world = World::build(demo.scene.clone(), env, LightSelect::Power, Background::Probe);
    let (w, h) = (97, 55);
    let c = every_corner(&world, &cam, w, h);
    let copper = world.scene.materials.iter().position(|m| m.name == "polished_copper").unwrap() as u32;
    let inside: Vec<usize> = (0..w * h)
        .filter(|&i| {
            let (x, y) = (i % w, i / w);
            // Copper reflecting the ground (mirror directions downwards) at every corner.
            [c[y][x], c[y][x + 1], c[y + 1][x], c[y + 1][x + 1]]
                .iter()
                .all(|a| a.material == copper && a.mirror.y < 0.0)
        })
        .collect();
    assert!(inside.len() >= 20, "{} copper pixels", inside.len());
    let renders = |fork: u32, spp: u32, seeds: u64| -> Vec<Image> {
        (0..seeds)
            .map(|s| {
                let mut o = split_opts(w, h, spp, 2000 + s, Strategy::MisNormal, 8, 4);
                o.settings.fork = fork;
                render(&world, &cam, &o).image
            })
            .collect()
    };
    let (plain, forked) = (renders(1, 1, 24), renders(4, 1, 24));
    let copper_mean = |imgs: &[Image]| {
        seeds_mean_se(imgs.len() as u64, |s| {
            inside.iter().map(|&i| imgs[s as usize].pixels[i].element_sum() as f64).sum::<f64>() / inside.len() as f64
        })
    };
    // The unforked mean from 16 spp, whose standard error is then about the forked one's.
    let ((m1, se1), (m4, se4)) = (copper_mean(&renders(1, 16, 12)), copper_mean(&forked));
    eprintln!("copper mean: {m1:.4} ± {se1:.4} unforked, {m4:.4} ± {se4:.4} forked");
    assert!((m4 - m1).abs() < 4.0 * (se1 * se1 + se4 * se4).sqrt(), "{m4} ± {se4} against {m1} ± {se1}");
    let variance = |imgs: &[Image]| -> f64 { inside.iter().map(|&i| pixel_mean_var(imgs, i).1).sum() };
    let ratio = variance(&forked) / variance(&plain);
    eprintln!("copper pixels' variance forked / unforked: {ratio:.3}");
    assert!(ratio < 0.5, "{ratio}");

    // Nothing forks without a sharp chain: the rough gold (α = 0.25) and the Lambertian
    // ground alone give the same image to the bit.
    let mut scene = plane_scene(0.5);
    scene.materials.push(Material {
        base_color: Vec4::new(1.0, 0.77, 0.34, 1.0),
        metallic: 1.0,
        roughness: 0.5,
        ..Material::default()
    });
    sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 32, 16).add_to(&mut scene, 1);
    let env = EnvLight::new(&tiny_sun(16), env_opts(Strategy::MisNormal));
    let world = World::build(scene, env, LightSelect::Power, Background::Probe);
    let cam = Camera::look_at("c", Vec3::new(0.0, 1.5, 4.0), Vec3::new(0.0, 0.8, 0.0), 0.8);
    let img = |fork: u32| {
        let mut o = split_opts(32, 24, 2, 5, Strategy::MisNormal, 8, 1);
        o.settings.fork = fork;
        render(&world, &cam, &o).image.pixels
    };
    assert_eq!(img(1), img(4));
}

/// The SSE and AVX box tests give the same image bit for bit (the demo: triangles, textures,
/// an area light, the probe), so an image does not depend on the CPU it was rendered on
/// beyond that. With AVX the camera rays go in packets of 8 pixels (`World::camera_hits`),
/// with SSE one by one, so this also checks that packets change nothing in a render (two
/// triangles hit at exactly the same distance could differ; the demo has no such pixel).
#[test]
fn same_image_with_the_sse_and_avx_traversals() {
    use relight::accel::Simd;
    use relight::render::RenderOptions;
    if !Simd::Avx.available() {
        eprintln!("note: this CPU has no AVX; nothing to compare");
        return;
    }
    let (mut world, cam) = demo_world();
    let o = RenderOptions {
        width: 48,
        height: 27,
        spp: 4,
        spp_per_pass: 4,
        time_limit: None,
        seed: 3,
        settings: Default::default(),
        sampler: Default::default(),
        progress: false,
    };
    let mut images = Vec::new();
    for simd in [Simd::Sse, Simd::Avx] {
        assert!(world.accel.set_simd(simd));
        images.push(
            render(&world, &cam, &o).image.pixels.iter().map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>(),
        );
    }
    assert!(mean(&render(&world, &cam, &o).image) > 0.01, "the demo must render something");
    assert_eq!(images[0], images[1], "SSE and AVX renders differ");
}

#[test]
fn render_bad_input_gives_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    std::fs::write(d("bad.glb"), b"glTF\x02\0\0\0garbage").unwrap();
    std::fs::write(d("bad.gltf"), b"{ not json").unwrap();
    std::fs::write(d("req.gltf"), br#"{"asset":{"version":"2.0"},"extensionsRequired":["KHR_draco_mesh_compression"],"extensionsUsed":["KHR_draco_mesh_compression"]}"#).unwrap();
    std::fs::write(
        d("nobuf.gltf"),
        br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"missing.bin","byteLength":12}]}"#,
    )
    .unwrap();
    std::fs::write(
        d("http.gltf"),
        br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"https://example.com/x.bin","byteLength":12}]}"#,
    )
    .unwrap();
    std::fs::write(
        d("escape.gltf"),
        br#"{"asset":{"version":"2.0"},"buffers":[{"uri":"../../etc/passwd","byteLength":12}]}"#,
    )
    .unwrap();
    std::fs::write(d("badidx.gltf"), br#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[5]}],"nodes":[]}"#).unwrap();
    let out = d("out.png");
    for (f, needle) in [
        ("bad.glb", "bad.glb"),
        ("bad.gltf", "invalid glTF JSON"),
        ("req.gltf", "KHR_draco_mesh_compression"),
        ("nobuf.gltf", "missing.bin"),
        ("http.gltf", "network"),
        ("escape.gltf", "outside"),
        ("badidx.gltf", "badidx.gltf"),
        ("nope.glb", "nope.glb"),
    ] {
        let r = relight(&["render", &d(f), "--quiet", "--size", "8x8", "--spp", "1", "-o", &out]);
        assert_clean_error(&r, needle);
    }
    for args in [
        vec!["--size", "0x5"],
        vec!["--spp", "0"],
        vec!["--eye", "1,2"],
        vec!["--camera", "7"],
        vec!["--background", "pink"],
        vec!["--split", "0"],
        vec!["--split", "65"],
        vec!["--uniform-split=yes"],
        vec!["--fork", "0"],
        vec!["--fork", "65"],
        vec!["--split", "65", "--fork", "4"],
        vec!["--fork", "-2"],
        vec!["--photons", "-1"],
        vec!["--photons", "NaN"],
        vec!["--photons", "65"],
        vec!["--photons", "many"],
    ] {
        let mut a = vec!["render", "--quiet", "-o", &out];
        a.extend(args.iter().copied());
        let r = relight(&a);
        assert_ne!(r.0, 0, "{args:?} should fail");
        assert!(!r.2.contains("panicked"), "{}", r.2);
    }
    assert!(!std::path::Path::new(&out).exists());
}

#[test]
fn demo_scene_file_is_what_the_generator_writes() {
    // scenes/demo.glb is generated by `cargo run --example make_demo`; keep them in sync.
    assert_eq!(
        relight::scene::demo::demo_glb(),
        relight::scene::demo::DEMO_GLB,
        "regenerate scenes/demo.glb with `cargo run --example make_demo`"
    );
    let s = relight::scene::gltf_import::import_gltf_bytes(
        relight::scene::demo::DEMO_GLB,
        std::path::Path::new("demo"),
        &Default::default(),
    )
    .unwrap();
    assert_eq!(s.cameras.len(), 1);
    assert_eq!(s.materials.len(), 9); // the default material + 8
    assert!(s.materials.iter().any(|m| m.is_emissive()));
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    // scenes/materials.glb, the showcase of the PBR-next extensions, likewise.
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/materials.glb");
    assert_eq!(
        std::fs::read(&path).unwrap(),
        relight::scene::demo::materials_glb(),
        "regenerate scenes/materials.glb with `cargo run --example make_demo`"
    );
    let s = relight::scene::gltf_import::import_gltf(&path, &Default::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let by = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap();
    assert!(by("clear_glass").has_volume() && !by("frosted_thin_glass").has_volume());
    assert_eq!(by("green_glass").attenuation_distance, 0.4);
    assert_eq!(by("clearcoat_paint").clearcoat, 1.0);
    assert_eq!(by("velvet").sheen_roughness, 0.4);
}

#[test]
fn punctual_lights_match_the_closed_forms_in_every_strategy() {
    use relight::scene::{PunctualKind, PunctualLight};
    let rho = 0.5f32;
    // Point light of intensity 8 at height 2 above the origin: L = ρ/π · I / d².
    let point = PunctualLight {
        kind: PunctualKind::Point,
        position: Vec3::new(0.0, 2.0, 0.0),
        direction: Vec3::NEG_Y,
        intensity: Vec3::splat(8.0),
    };
    // Directional light of irradiance 3 at 60° from the normal: L = ρ/π · E cos 60°.
    let sun = PunctualLight {
        kind: PunctualKind::Directional,
        position: Vec3::ZERO,
        direction: Vec3::new(-(60f32.to_radians().sin()), -(60f32.to_radians().cos()), 0.0),
        intensity: Vec3::splat(3.0),
    };
    // Spot (inner 20°, outer 40°) pointing down from (2·tan 30°, 2, 0): the origin is 30° off axis,
    // so the falloff is t² with t = (cos 30° - cos 40°) / (cos 20° - cos 40°).
    let (ci, co) = (20f32.to_radians().cos(), 40f32.to_radians().cos());
    let off = 2.0 * 30f32.to_radians().tan();
    let spot = PunctualLight {
        kind: PunctualKind::Spot { cos_inner: ci, cos_outer: co },
        position: Vec3::new(off, 2.0, 0.0),
        direction: Vec3::NEG_Y,
        intensity: Vec3::splat(8.0),
    };
    let t = (30f32.to_radians().cos() - co) / (ci - co);
    let d2 = off * off + 4.0;
    let cases = [
        (point, rho / std::f32::consts::PI * 8.0 / 4.0),
        (sun, rho / std::f32::consts::PI * 3.0 * 0.5),
        (spot, rho / std::f32::consts::PI * 8.0 / d2 * t * t * (2.0 / d2.sqrt())),
    ];
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.6, 3.0), Vec3::ZERO, 0.002);
    for (light, expected) in cases {
        for s in ALL {
            let mut scene = plane_scene(rho);
            scene.lights.push(light);
            let env = EnvLight::new(&CubeMap::constant(4, Vec3::ZERO), EnvLightOptions::new());
            let world = World::build(scene, env, LightSelect::Power, Background::Color(Vec3::ZERO));
            let m = mean(&render(&world, &cam, &opts(2, 2, 4, 0, s, 2)).image) as f32;
            // Delta lights are sampled exactly: the only error is the pixel footprint (~1e-3 m).
            assert!((m - expected).abs() < 2e-3 * expected, "{:?} {}: {m} vs {expected}", light.kind, s.name());
        }
    }
}

#[test]
fn khr_lights_punctual_are_imported_with_their_node_transforms() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("lights.gltf");
    std::fs::write(&p, br#"{"asset":{"version":"2.0"},"extensionsUsed":["KHR_lights_punctual"],
        "extensions":{"KHR_lights_punctual":{"lights":[{"type":"spot","color":[1,0.5,0.25],"intensity":4,"spot":{"innerConeAngle":0.2,"outerConeAngle":0.5}}]}},
        "scene":0,"scenes":[{"nodes":[0]}],
        "nodes":[{"translation":[1,2,3],"children":[1]},{"rotation":[-0.7071068,0,0,0.7071068],"extensions":{"KHR_lights_punctual":{"light":0}}}]}"#).unwrap();
    let s = relight::scene::gltf_import::import_gltf(&p, &Default::default()).unwrap();
    assert_eq!(s.lights.len(), 1);
    let l = s.lights[0];
    assert!((l.position - Vec3::new(1.0, 2.0, 3.0)).length() < 1e-6);
    // Rotating -Z by -90° about X points it down.
    assert!((l.direction - Vec3::NEG_Y).length() < 1e-5, "{}", l.direction);
    assert!((l.intensity - Vec3::new(4.0, 2.0, 1.0)).length() < 1e-6);
    assert!(matches!(l.kind, relight::scene::PunctualKind::Spot { .. }));
}

#[test]
fn sobol_samples_beat_random_at_equal_spp() {
    use relight::sampling::sobol::SamplerKind;
    // Error against a 1024-spp reference at 16 spp, the median over 8 seeds, for Owen-scrambled
    // Sobol and independent random numbers: the demo spheres under the forest probe (MIS, 4
    // bounces) and a Lambertian plane under a sky with a sun-like hot region (direct light).
    let mut demo = relight::scene::gltf_import::import_gltf_bytes(
        relight::scene::demo::DEMO_GLB,
        std::path::Path::new("demo"),
        &Default::default(),
    )
    .unwrap();
    for m in &mut demo.materials {
        m.emissive = Vec3::ZERO;
    }
    let probe = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("probes/forest_256.hdr");
    let forest = relight::probe::read_probe_source(
        &probe,
        relight::probe::InputMapping::Auto,
        &relight::image::Limits::from_env(),
    )
    .unwrap()
    .to_cube(Some(32), 0.0);
    let cam_demo = demo.cameras[0].clone();
    let cases = [
        ("demo/forest", demo, forest.clone(), cam_demo, 4u32, 24usize, 14usize, 0.95f64),
        (
            "plane/forest",
            plane_scene(0.7),
            forest,
            Camera::look_at("c", Vec3::new(0.0, 3.0, 3.0), Vec3::ZERO, 0.8),
            2,
            16,
            16,
            0.8,
        ),
    ];
    for (name, scene, cube, cam, depth, w, h, bound) in cases {
        let env = EnvLight::new(&cube, EnvLightOptions::new());
        let world = World::build(scene, env, LightSelect::Power, Background::Color(Vec3::ZERO));
        let run = |spp: u32, seed: u64, sampler: SamplerKind| {
            let mut o = opts(w, h, spp, seed, Strategy::Mis, depth);
            o.sampler = sampler;
            render(&world, &cam, &o).image
        };
        let reference = run(1024, 99, SamplerKind::Sobol);
        let rmse = |img: &Image| {
            (img.pixels.iter().zip(&reference.pixels).map(|(a, b)| (*a - *b).length_squared() as f64).sum::<f64>()
                / img.pixels.len() as f64)
                .sqrt()
        };
        // The median over 8 seeds: the demo's error has a heavy tail (a sun caustic off its
        // polished spheres lands in one seed of 8 or so, in either sampler, and triples that
        // seed's RMSE), which a mean over 4 seeds follows and a median does not.
        let err = |k: SamplerKind| {
            let mut v: Vec<f64> = (0..8).map(|s| rmse(&run(16, s, k))).collect();
            v.sort_by(f64::total_cmp);
            0.5 * (v[3] + v[4])
        };
        let (e_sobol, e_random) = (err(SamplerKind::Sobol), err(SamplerKind::Random));
        eprintln!(
            "{name}: RMSE at 16 spp, Sobol {e_sobol:.5} vs random {e_random:.5} (ratio {:.3})",
            e_sobol / e_random
        );
        assert!(e_sobol < bound * e_random, "{name}: Sobol {e_sobol} vs random {e_random}");
    }
}

/// A glTF with one mesh (a unit quad made of two triangles) in a data: URI, whose positions
/// are `pos`, and the given node list (JSON).
fn quad_gltf(pos: &[Vec3], nodes: &str, roots: &str) -> String {
    let mut bin: Vec<u8> = pos.iter().flat_map(|p| p.to_array()).flat_map(|f| f.to_le_bytes()).collect();
    let idx: [u16; 6] = [0, 1, 2, 0, 2, 3];
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    let (lo, hi) = pos.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":{roots}}}],"nodes":{nodes},
        "materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.8,0.8,0.8,1],"metallicFactor":0,"roughnessFactor":1}},"doubleSided":true}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"material":0}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":{:?},"max":{:?}}},{{"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":12}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}]}}"#,
        lo.to_array(),
        hi.to_array(),
        bin.len(),
        base64(&bin)
    )
}

#[test]
fn node_hierarchy_renders_like_the_same_model_with_transforms_baked_in() {
    use glam::{Mat4, Quat};
    let dir = tempfile::tempdir().unwrap();
    let quad =
        [Vec3::new(-0.5, 0.0, -0.5), Vec3::new(0.5, 0.0, -0.5), Vec3::new(0.5, 0.0, 0.5), Vec3::new(-0.5, 0.0, 0.5)];
    // Parent: translation, rotation, scale (with a mirroring axis, which flips winding);
    // child: a translation and a matrix-free rotation; the mesh used by two nodes (instancing).
    let parent = Mat4::from_scale_rotation_translation(
        Vec3::new(1.5, 1.0, -1.0),
        Quat::from_rotation_y(0.6),
        Vec3::new(0.2, 0.1, -0.3),
    );
    let child = Mat4::from_rotation_translation(Quat::from_rotation_x(-0.3), Vec3::new(0.0, 0.2, 0.0));
    let other = Mat4::from_translation(Vec3::new(-1.2, 0.0, 0.0));
    let q = Quat::from_rotation_y(0.6);
    let cq = Quat::from_rotation_x(-0.3);
    let nodes = format!(
        r#"[{{"translation":[0.2,0.1,-0.3],"rotation":[{},{},{},{}],"scale":[1.5,1,-1],"children":[1]}},{{"translation":[0,0.2,0],"rotation":[{},{},{},{}],"mesh":0}},{{"translation":[-1.2,0,0],"mesh":0}}]"#,
        q.x, q.y, q.z, q.w, cq.x, cq.y, cq.z, cq.w
    );
    let a = dir.path().join("tree.gltf");
    std::fs::write(&a, quad_gltf(&quad, &nodes, "[0,2]")).unwrap();
    // The same two quads with their world transforms applied to the positions.
    let (m1, m2) = (parent * child, other);
    let b1 = dir.path().join("baked1.gltf");
    let baked: Vec<Vec3> = quad.iter().map(|p| m1.transform_point3(*p)).collect();
    std::fs::write(&b1, quad_gltf(&baked, r#"[{"mesh":0}]"#, "[0]")).unwrap();
    let b2 = dir.path().join("baked2.gltf");
    let baked2: Vec<Vec3> = quad.iter().map(|p| m2.transform_point3(*p)).collect();
    std::fs::write(&b2, quad_gltf(&baked2, r#"[{"mesh":0}]"#, "[0]")).unwrap();
    let imp = |p: &std::path::Path| relight::scene::gltf_import::import_gltf(p, &Default::default()).unwrap();
    let tree = imp(&a);
    let mut flat = imp(&b1);
    let f2 = imp(&b2);
    assert!(flat.mesh.append(&f2.mesh));
    assert_eq!(tree.mesh.len(), 4, "two instances of a two-triangle mesh");
    assert_eq!(tree.node_count, 3);
    // Same triangles as sets of vertices (the mirrored instance has its winding flipped, so
    // compare sorted vertex lists).
    let key = |t: &[Vec3; 3]| {
        let mut v: Vec<[f32; 3]> = t.iter().map(|p| p.to_array()).collect();
        v.sort_by(|x, y| x.partial_cmp(y).unwrap());
        v
    };
    for (t, f) in tree.mesh.triangles().zip(flat.mesh.triangles()) {
        for (p, q) in key(&t).iter().zip(key(&f).iter()) {
            assert!((Vec3::from_array(*p) - Vec3::from_array(*q)).length() < 1e-5, "{p:?} vs {q:?}");
        }
    }
    // And the renders agree.
    let cam = Camera::look_at("c", Vec3::new(0.5, 2.5, 3.0), Vec3::ZERO, 0.9);
    let env = EnvLight::new(&CubeMap::constant(4, Vec3::ONE), EnvLightOptions::new());
    let w1 = World::build(tree, env.clone(), LightSelect::Power, Background::Color(Vec3::ZERO));
    let w2 = World::build(flat, env, LightSelect::Power, Background::Color(Vec3::ZERO));
    let i1 = render(&w1, &cam, &opts(32, 32, 8, 0, Strategy::Mis, 4)).image;
    let i2 = render(&w2, &cam, &opts(32, 32, 8, 0, Strategy::Mis, 4)).image;
    let worst = i1.pixels.iter().zip(&i2.pixels).map(|(a, b)| (*a - *b).abs().max_element()).fold(0.0f32, f32::max);
    // Same samples, same geometry up to float rounding of the transforms: identical except on
    // pixels where rounding moves an edge across a sample (none measured).
    let differing = i1.pixels.iter().zip(&i2.pixels).filter(|(a, b)| (**a - **b).abs().max_element() > 1e-4).count();
    assert!(differing <= 2, "{differing} pixels differ (worst {worst})");
    assert!(i1.pixels.iter().any(|p| p.x > 0.1), "the quads are not in view");
}

#[test]
fn nan_positions_and_undecodable_textures_are_skipped_with_warnings() {
    let dir = tempfile::tempdir().unwrap();
    // A quad whose first vertex is NaN: the triangle that uses it is skipped, the other stays.
    let quad =
        [Vec3::new(f32::NAN, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 0.0, 1.0)];
    let p = dir.path().join("nan.gltf");
    let json = quad_gltf(&quad, r#"[{"mesh":0}]"#, "[0]").replace("NaN", "0");
    std::fs::write(&p, json).unwrap();
    let s = relight::scene::gltf_import::import_gltf(&p, &Default::default()).unwrap();
    assert_eq!(s.mesh.len(), 0, "both triangles share vertex 0");
    assert!(s.warnings.iter().any(|w| w.contains("NaN")), "{:?}", s.warnings);
    // A material whose base-colour texture is not an image the decoder knows: a warning, the
    // factor alone is used, and the render still works.
    let quad =
        [Vec3::new(-1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, -1.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 1.0)];
    let json = quad_gltf(&quad, r#"[{"mesh":0}]"#, "[0]")
        .replace(r#""pbrMetallicRoughness":{"#, r#""pbrMetallicRoughness":{"baseColorTexture":{"index":0},"#)
        .replace(
            r#""meshes""#,
            r#""textures":[{"source":0}],"images":[{"uri":"data:image/webp;base64,UklGRgAAAABXRUJQ"}],"meshes""#,
        );
    let p = dir.path().join("tex.gltf");
    std::fs::write(&p, json).unwrap();
    let s = relight::scene::gltf_import::import_gltf(&p, &Default::default()).unwrap();
    assert_eq!(s.mesh.len(), 2);
    assert!(s.materials.iter().all(|m| m.base_color_tex.is_none()));
    assert!(s.warnings.iter().any(|w| w.contains("texture is ignored")), "{:?}", s.warnings);
    let out = dir.path().join("o.png");
    let r = relight(&[
        "render",
        p.to_str().unwrap(),
        "--size",
        "16x16",
        "--spp",
        "1",
        "--quiet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("warning:"), "{}", r.2);
}

#[test]
fn time_limit_stops_after_the_pass_that_crosses_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    let r = relight(&[
        "render",
        "--size",
        "32x18",
        "--spp",
        "64",
        "--pass-spp",
        "4",
        "--time-limit",
        "0",
        "--quiet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains(", 4 spp × 4 paths"), "a zero time limit stops after the first pass of 4 spp: {}", r.2);
    assert!(out.exists());
}

#[test]
fn scene_caps_are_clear_errors_before_any_build() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.png");
    let o = out.to_str().unwrap();
    // The demo's 11,232 triangles need more than 1 MiB at 110 B each (plus 72 B per vertex).
    let r = relight(&["render", "--max-triangles", "1000", "--size", "8x8", "--spp", "1", "--quiet", "-o", o]);
    assert_clean_error(&r, "--max-triangles");
    assert!(r.2.contains("limit: 1000"), "{}", r.2);
    let r = relight(&["render", "--max-memory", "1", "--size", "8x8", "--spp", "1", "--quiet", "-o", o]);
    assert_clean_error(&r, "--max-memory");
    assert!(!out.exists());
    // A hostile accessor count (a billion triangles in a 60-byte buffer) is refused by the
    // cap or by validation, never allocated.
    let quad = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 0.0, 1.0), Vec3::Z];
    let json = quad_gltf(&quad, r#"[{"mesh":0}]"#, "[0]")
        .replace(r#""componentType":5123,"count":6"#, r#""componentType":5123,"count":3000000000"#);
    let p = dir.path().join("huge.gltf");
    std::fs::write(&p, json).unwrap();
    let r = relight(&["render", p.to_str().unwrap(), "--size", "8x8", "--spp", "1", "--quiet", "-o", o]);
    assert_clean_error(&r, "huge.gltf");
    // Caps raised past the BVH's ceiling (2^27 triangles) still stop it, with a message that
    // says why a larger --max-triangles cannot help.
    let huge = ["render", p.to_str().unwrap(), "--max-triangles", "999999999999", "--max-memory", "999999999999"];
    let r = relight(&[&huge[..], &["--size", "8x8", "--spp", "1", "--quiet", "-o", o]].concat());
    assert_clean_error(&r, "huge.gltf");
    assert!(r.2.contains("relight's BVH can hold"), "{}", r.2);
    assert!(!out.exists());
}
