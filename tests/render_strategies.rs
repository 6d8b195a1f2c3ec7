//! The estimators against each other: every strategy converges to the same image, split paths
//! and Sobol points cut the error as they should, and BSDF sampling matches its pdf.

mod common;

use common::render::*;
use common::*;
use glam::{Vec2, Vec3, Vec4};
use relight::bsdf::Bsdf;
use relight::image::Image;
use relight::integrator::World;
use relight::integrator::{Background, Strategy};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::render;
use relight::sampling::chi2::{Chi2Test, SIGNIFICANCE};
use relight::scene::demo::sphere;
use relight::scene::{Camera, Material};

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
