//! Caustics traced from the light (`relight::integrator::caustics`): the parts they are made of
//! (the BSDF's glossy lobe, the camera's inverse and importance) and the whole, which must give
//! the path tracer's image.

mod common;

use common::*;
use glam::{Vec2, Vec3, Vec4};
use relight::bsdf::Bsdf;
use relight::integrator::caustics::Casters;
use relight::integrator::{Background, Settings, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::render;
use relight::sampling::rng::Rng;
use relight::sampling::sobol::{PixelSampler, SamplerKind};
use relight::sampling::warp::uniform_sphere;
use relight::scene::demo::{quad, sphere};
use relight::scene::{Camera, Material, Scene};

fn material(base: f32, metallic: f32, roughness: f32) -> Material {
    Material { base_color: Vec4::new(base, base, base, 1.0), metallic, roughness, ..Material::default() }
}

/// A Lambertian ground (albedo ½) and a unit sphere of `sphere_material` standing on it.
fn ground_and_sphere(sphere_material: Material) -> Scene {
    let mut scene = plane_scene(0.5);
    scene.materials.push(sphere_material);
    sphere(Vec3::new(0.0, 1.0, 0.0), 1.0, 48, 24).add_to(&mut scene, 1);
    scene
}

#[test]
fn the_glossy_lobe_is_the_bsdf_less_its_diffuse_lobe() {
    // `eval_glossy` is the GGX part of the core BRDF: all of a metal's, and for a dielectric
    // `eval` minus the diffuse lobe `(base/π)(1 − s·max F)` with Schlick's F at the half
    // vector, to 1e-5 relative.
    let mut rng = Rng::new(1);
    for (metallic, rough) in [(1.0, 0.2), (0.0, 0.2), (0.4, 0.25), (0.0, 0.05)] {
        let b = Bsdf::new(Vec3::new(0.8, 0.5, 0.2), metallic, rough, 1.0, Vec3::ONE, 1.5);
        assert!(b.caster_alpha() == Some(b.alpha) && !b.receives_from(b.alpha), "{metallic} {rough}");
        for _ in 0..200 {
            let (mut wo, mut wi) = (uniform_sphere(rng.next_vec2()), uniform_sphere(rng.next_vec2()));
            wo.z = wo.z.abs();
            wi.z = wi.z.abs();
            let (f, g) = (b.eval(wo, wi), b.eval_glossy(wo, wi));
            let h = (wo + wi).normalize();
            let fd = b.f0 + (Vec3::ONE - b.f0) * (1.0 - wo.dot(h)).powi(5);
            let diffuse = (1.0 - metallic) * b.base / std::f32::consts::PI * (1.0 - fd.max_element());
            let err = (f - g - diffuse).abs().max_element() / f.max_element().max(1e-6);
            assert!(err < 1e-5, "{metallic} {rough}: f {f} glossy {g} diffuse {diffuse}");
        }
    }
    // Rough lobes, no lobe, and layered materials are not casters; core BSDFs that are no
    // casters receive from casters whose lobe is at least 4 times sharper: rough gold (α =
    // 0.25) from polished copper (α = 0.0025), not brushed steel (α = 0.0625, a caster).
    let metal = |r: f32| Bsdf::new(Vec3::ONE, 1.0, r, 1.0, Vec3::ONE, 1.5);
    let (gold, steel, copper) = (metal(0.5), metal(0.25), metal(0.05));
    assert!(gold.receives_from(copper.alpha) && gold.receives_from(steel.alpha));
    assert!(!steel.receives_from(copper.alpha) && !copper.receives_from(steel.alpha));
    assert!(!metal(0.4).receives_from(steel.alpha), "α = 0.16 < 4 × 0.0625");
    assert!(Bsdf::new(Vec3::ONE, 1.0, 0.4, 1.0, Vec3::ONE, 1.5).caster_alpha().is_none());
    assert!(Bsdf::lambert(Vec3::ONE).receives_from(0.099) && Bsdf::lambert(Vec3::ONE).caster_alpha().is_none());
    assert!(Bsdf::new(Vec3::ONE, 0.0, 0.1, 0.0, Vec3::ONE, 1.5).caster_alpha().is_none());
    let glass = relight::bsdf::Layers { transmission: 1.0, ..Default::default() };
    let glass = Bsdf::new(Vec3::ONE, 0.0, 0.05, 1.0, Vec3::ONE, 1.5).with_layers(&glass, Vec3::ONE);
    assert!(glass.caster_alpha().is_none() && !glass.receives_from(0.0025));
}

#[test]
fn film_points_invert_camera_rays_and_the_importance_integrates_to_one() {
    // `film_point_of` undoes `ray` to 1e-5, and the film's importance `1/(A cos³θ)` integrates
    // to 1 over the directions the film sees: the mean of `4π · importance` over 400k uniform
    // directions, within 4 standard errors (about 2%); a cos² instead of cos³ is about 10% off
    // here, the film's mean cosine being about 0.9.
    let cam = Camera::look_at("c", Vec3::new(1.0, 2.0, 3.0), Vec3::ZERO, 1.1);
    let rays = cam.rays(16.0 / 9.0);
    let mut rng = Rng::new(2);
    for _ in 0..1000 {
        let p = rng.next_vec2();
        let (o, d) = rays.ray(p);
        let (q, _) = rays.film_point_of(d * 3.0).unwrap();
        assert!((q - p).abs().max_element() < 1e-5 && o == rays.eye(), "{p} {q}");
    }
    assert!(rays.film_point_of(-cam.forward).is_none());
    let n = 400_000;
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let d = uniform_sphere(rng.next_vec2());
        let v = rays.film_point_of(d).map_or(0.0, |(_, w)| 4.0 * std::f64::consts::PI * w as f64);
        s += v;
        s2 += v * v;
    }
    let m = s / n as f64;
    let se = ((s2 / n as f64 - m * m) / n as f64).sqrt();
    assert!((m - 1.0).abs() < 4.0 * se, "{m} ± {se}");
    assert!(se < 0.006, "{se}");
    let ortho = Camera { ortho: Some((1.0, 1.0)), ..cam.clone() };
    assert!(!ortho.rays(1.0).is_perspective() && ortho.rays(1.0).film_point_of(cam.forward).is_none());
}

/// `scene` under a sky with a sun, its photons aimed for a 64² view from `eye` at the origin.
fn aimed(scene: Scene, eye: Vec3) -> (World, Camera) {
    let env = EnvLight::new(&tiny_sun(16), EnvLightOptions::new());
    let mut world = World::build(scene, env, LightSelect::Power, Background::Color(Vec3::ZERO));
    let cam = Camera::look_at("c", eye, Vec3::ZERO, 0.9);
    world.aim_caustics(&cam, 64, 64, 1);
    (world, cam)
}

#[test]
fn photons_are_aimed_only_where_receivers_see_casters() {
    // A Lambert sphere has no caster, a polished metal sphere alone no receiver, a rough metal
    // (roughness 0.4) is a receiver but no caster: none of them traces photons, so the refs
    // scenes of those kinds render as before. The ground and a polished sphere do, aimed at a
    // sphere about the polished one. Brushed steel (a caster itself) beside polished copper
    // does not: steel receives nothing.

    let one = |m: Material| {
        let mut s = Scene::default();
        s.materials.push(m);
        sphere(Vec3::ZERO, 1.0, 16, 8).add_to(&mut s, 0);
        s
    };
    let eye = Vec3::new(0.0, 3.0, 6.0);
    assert!(aimed(one(material(0.8, 0.0, 1.0)), eye).0.casters().is_none());
    assert!(aimed(one(material(0.8, 1.0, 0.1)), eye).0.casters().is_none());
    assert!(aimed(ground_and_sphere(material(0.9, 1.0, 0.4)), eye).0.casters().is_none());
    let (world, _) = aimed(ground_and_sphere(material(0.9, 1.0, 0.2)), eye);
    let spheres = world.casters().map(|c| c.spheres().to_vec()).unwrap_or_default();
    assert_eq!(spheres.len(), 1);
    let (c, r) = spheres[0];
    assert!(c.distance(Vec3::new(0.0, 1.0, 0.0)) < 0.5 && r > 0.5 && r < 1.8, "{c} {r}");
    // Lit only from below the ground, the polished sphere casts nothing the camera sees: the
    // pilot's photons all stop at the ground's underside, and none are traced.
    let below = CubeMap::from_fn(16, |f, x, y| {
        let d = CubeMap::constant(16, Vec3::ZERO).texel_dir(f, x, y);
        Vec3::splat(if d.y < -0.5 { 5.0 } else { 0.0 })
    });
    let mut dark = World::build(
        ground_and_sphere(material(0.9, 1.0, 0.2)),
        EnvLight::new(&below, EnvLightOptions::new()),
        LightSelect::Power,
        Background::Color(Vec3::ZERO),
    );
    dark.aim_caustics(&Camera::look_at("c", eye, Vec3::ZERO, 0.9), 64, 64, 1);
    assert!(dark.casters().is_none(), "photons that cannot reach the camera");
    let mut two = one(material(0.9, 1.0, 0.25));
    two.materials.push(material(0.9, 1.0, 0.05));
    sphere(Vec3::new(2.5, 0.0, 0.0), 1.0, 16, 8).add_to(&mut two, 1);
    assert!(aimed(two, eye).0.casters().is_none(), "brushed steel beside polished copper");
}

/// A glossy metal floor (roughness 0.2, α = 0.04; 4.5 × 5 m, the part that mirrors the sun
/// into the ceiling) under a Lambertian ceiling (albedo ½, 4 m square, 2 m up) and a sun 40°
/// high: the camera, under the ceiling, sees its underside, lit almost only by the sun and the
/// sky that the floor reflects: a caustic through and through.
/// With `dome`, the floor is the top of a sphere of radius 3 below that part (48 × 24 facets,
/// smooth normals),
/// so that the caster's shading normals differ from its facets' and the photon weight's
/// shading-normal factor counts.
fn caustic_scene(dome: bool) -> (World, Camera) {
    let mut scene = Scene::default();
    scene.materials.push(material(0.9, 1.0, 0.2));
    if dome {
        sphere(Vec3::new(2.4, -3.0, 0.0), 3.0, 48, 24).add_to(&mut scene, 0);
    } else {
        quad(Vec3::new(0.0, 0.0, 2.5), Vec3::new(4.5, 0.0, 0.0), Vec3::new(0.0, 0.0, -5.0), 1.0).add_to(&mut scene, 0);
    }
    scene.materials.push(lambert(0.5));
    quad(Vec3::new(-2.0, 2.0, 2.0), Vec3::new(4.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -4.0), 1.0).add_to(&mut scene, 1);
    let sun = Vec3::new(40f32.to_radians().cos(), 40f32.to_radians().sin(), 0.0);
    let c0 = CubeMap::constant(16, Vec3::ZERO);
    let cube = CubeMap::from_fn(16, |f, x, y| {
        let d = c0.texel_dir(f, x, y);
        let sky = if d.y > 0.0 { Vec3::new(0.03, 0.04, 0.06) } else { Vec3::ZERO };
        sky + Vec3::splat(40.0 * d.dot(sun).max(0.0).powi(64))
    });
    let opts = EnvLightOptions { compensated: true, normal_bins: true, ..EnvLightOptions::new() };
    let mut world = World::build(scene, EnvLight::new(&cube, opts), LightSelect::Power, Background::Color(Vec3::ZERO));
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.6, 1.5), Vec3::new(0.0, 2.0, 0.0), 0.8);
    world.aim_caustics(&cam, 24, 24, 0);
    if dome {
        // The dome spreads the sun's reflection: about 1% of the pilot's photons reach the
        // camera, under `MIN_YIELD`, so the aim is set here, at the dome's bounding sphere.
        assert!(world.casters().is_none());
        world.set_casters(Casters::from_spheres(vec![(Vec3::new(2.4, -3.0, 0.0), 3.05)], (Vec3::ZERO, 8.0)));
    }
    (world, cam)
}

#[test]
fn caustics_traced_from_the_light_give_the_path_tracers_image() {
    // The default renderer (the path tracer leaving the caustics' paths to the photons) against
    // the path tracer alone, image means over 16 seeds within 4 standard errors of their
    // difference. The test has the power to see a wrong photon weight: the caustics' paths,
    // which the path tracer leaves out, carry over half the image and more than 10 of those
    // standard errors (measured by the path tracer with and without them, `World::li`).
    for dome in [false, true] {
        caustics_agree(dome);
    }
}

fn caustics_agree(dome: bool) {
    let (world, cam) = caustic_scene(dome);
    assert!(world.casters().is_some());
    let (w, h) = (24, 24);
    let run = |caustics: bool, spp: u32| {
        seeds_mean_se(16, |seed| {
            let mut o = opts(w, h, spp, seed, Strategy::MisNormal, 8);
            o.settings.split = 4;
            o.settings.photons = if caustics { 16.0 } else { 0.0 };
            mean(&render(&world, &cam, &o).image)
        })
    };
    let (m1, se1) = run(true, 8);
    let (m0, se0) = run(false, 32);
    let bound = 4.0 * (se0 * se0 + se1 * se1).sqrt();
    eprintln!("dome {dome}: with photons {m1} ± {se1}, path tracer alone {m0} ± {se0}");
    assert!((m1 - m0).abs() < bound, "dome {dome}: with photons {m1} ± {se1}, path tracer alone {m0} ± {se0}");
    // The path tracer's share of those paths: the same camera rays and numbers with and
    // without them left out.
    let rays = cam.rays(w as f32 / h as f32);
    let share = seeds_mean_se(16, |seed| {
        let mut sum = 0.0;
        for i in 0..w * h {
            let pixel = PixelSampler::new(SamplerKind::Sobol, seed, i as u64);
            let p = Vec2::new(((i % w) as f32 + 0.5) / w as f32, ((i / w) as f32 + 0.5) / h as f32);
            let (o, d) = rays.ray(p);
            let hit = world.camera_hit(o, d);
            let li = |caustics: bool| {
                let st = Settings { strategy: Strategy::MisNormal, max_depth: 8, caustics, ..Settings::default() };
                let mut n = 0;
                (0..8).map(|s| world.li(d, hit, 4, |k| pixel.split(s, k, 4), &st, &mut n).x as f64).sum::<f64>() / 8.0
            };
            sum += li(false) - li(true);
        }
        sum / (w * h) as f64
    });
    eprintln!("dome {dome}: caustics {share:?} of {m0}, bound {bound}");
    assert!(
        share.0 > 0.5 * m0 && share.0 > 10.0 * bound / 4.0,
        "dome {dome}: caustics {share:?} of {m0}, bound {bound}"
    );
}
