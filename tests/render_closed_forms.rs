//! Rendering against closed forms: white furnaces, a plane under a sky and under a square panel,
//! alpha-tested occluders, split paths and punctual lights, by every strategy.

mod common;

use common::render::*;
use common::*;
use glam::{Vec3, Vec4};
use relight::integrator::World;
use relight::integrator::{Background, Strategy};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::render;
use relight::scene::demo::{quad, sphere};
use relight::scene::{Camera, Material, Scene};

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
            assert!(!world.is_opaque(), "a scene with alpha counted as opaque");
            let (m, se) = mean_se(4, |seed| render(&world, &cam, &opts(8, 8, 64, seed, s, 2)).image);
            let tol = 4.0 * se.max(1e-4) + 0.02 * expected;
            assert!((m - expected).abs() < tol, "{:?}, {}: {m} ± {se} vs {expected}", mode, s.name());
        }
    }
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
