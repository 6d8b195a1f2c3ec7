//! The noise comparison.

mod common;

use common::*;
use glam::{Vec3, Vec4};
use relight::compare::{errors, report_strategy, run_strategy, Budget};
use relight::image::io::read_image;
use relight::image::Limits;
use relight::integrator::{Background, Settings, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::{read_probe_source, CubeMap, InputMapping};
use relight::render::{render, RenderOptions};
use relight::scene::demo::{quad, sphere};
use relight::scene::{Camera, Material, Scene};

/// A Lambertian sphere on a Lambertian plane.
fn diffuse_scene() -> Scene {
    let mut s = Scene::default();
    s.materials.push(Material {
        base_color: Vec4::new(0.7, 0.5, 0.4, 1.0),
        metallic: 0.0,
        roughness: 1.0,
        specular: 0.0,
        ..Material::default()
    });
    s.materials.push(Material {
        base_color: Vec4::new(0.6, 0.6, 0.6, 1.0),
        metallic: 0.0,
        roughness: 1.0,
        specular: 0.0,
        ..Material::default()
    });
    sphere(Vec3::new(0.0, 0.5, 0.0), 0.5, 32, 16).add_to(&mut s, 0);
    quad(Vec3::new(-3.0, 0.0, 3.0), Vec3::new(6.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -6.0), 1.0).add_to(&mut s, 1);
    s
}

fn shipped(name: &str, n: usize) -> CubeMap {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("probes").join(name);
    read_probe_source(&p, InputMapping::Auto, &Limits::from_env()).unwrap().to_cube(Some(n), 0.0)
}

fn base(w: usize, spp: u32) -> RenderOptions {
    RenderOptions {
        width: w,
        height: w,
        spp,
        spp_per_pass: spp,
        time_limit: None,
        seed: 3,
        settings: Settings { strategy: Strategy::Mis, max_depth: 4, ..Settings::default() },
        // Independent random numbers, as `relight compare` uses by default: plain Monte Carlo.
        sampler: relight::sampling::sobol::SamplerKind::Random,
        progress: false,
    }
}

const ALL: [Strategy; 7] = [
    Strategy::Uniform,
    Strategy::Cosine,
    Strategy::Bsdf,
    Strategy::Env,
    Strategy::Mis,
    Strategy::MisComp,
    Strategy::MisNormal,
];

fn compare(
    cube: &CubeMap,
    w: usize,
    spp: u32,
    ref_spp: u32,
) -> (relight::image::Image, Vec<relight::compare::StrategyReport>) {
    let cam = Camera::look_at("c", Vec3::new(0.0, 1.2, 2.6), Vec3::new(0.0, 0.4, 0.0), 0.8);
    let world_for = |compensated: bool, normal_bins: bool| {
        let env = EnvLight::new(cube, EnvLightOptions { compensated, normal_bins, ..EnvLightOptions::new() });
        World::build(diffuse_scene(), env, LightSelect::Power, Background::Probe)
    };
    let (plain, comp, normal) = (world_for(false, false), world_for(true, false), world_for(true, true));
    let b = base(w, spp);
    let reference = render(&plain, &cam, &RenderOptions { spp: ref_spp, seed: 999, ..b.clone() }).image;
    let reps = ALL
        .iter()
        .map(|&s| {
            let wld = match s {
                Strategy::MisComp => &comp,
                Strategy::MisNormal => &normal,
                _ => &plain,
            };
            let run = run_strategy(wld, &cam, &b, s, Budget::Spp(spp), &|_| {});
            report_strategy(s, &run, &reference, "x.exr")
        })
        .collect();
    (reference, reps)
}

#[test]
fn importance_sampling_beats_uniform_by_10x_under_a_sunny_probe() {
    // city_512: a real probe with a small, bright sun (30% of the power in 1% of the sphere).
    let (_, reps) = compare(&shipped("city_512.hdr", 64), 32, 16, 512);
    let rel = |s: &str| reps.iter().find(|r| r.strategy == s).unwrap().errors.rel_mse;
    let (u, e, m) = (rel("uniform"), rel("env"), rel("mis"));
    eprintln!("sunny probe, 16 spp: relMSE uniform {u:.3e}, env {e:.3e} ({:.0}×), mis {m:.3e} ({:.0}×)", u / e, u / m);
    assert!(u / e >= 10.0 && u / m >= 10.0, "uniform {u}, env {e}, mis {m}");
}

#[test]
fn every_strategy_is_unbiased_and_converges_at_rate_one() {
    // A smooth sky (gradient plus a broad, moderate sun) and diffuse materials: no estimator
    // here is heavy-tailed, so the standard errors from the half images are meaningful and the
    // error curves follow their expectation, relMSE ∝ 1/spp. (Under a probe with small bright
    // glints, such as forest's, low-spp realisations usually miss them and read low, which
    // flattens the fitted slope of the chance-hit strategies to about -0.8.)
    let sun = Vec3::new(0.4, 0.7, 0.3).normalize();
    let c0 = CubeMap::constant(32, Vec3::ZERO);
    let sky = CubeMap::from_fn(32, |f, x, y| {
        let d = c0.texel_dir(f, x, y);
        Vec3::new(0.4, 0.5, 0.8) * (0.5 + 0.5 * d.y.max(0.0))
            + Vec3::new(1.0, 0.9, 0.8) * 3.0 * (-(1.0 - d.dot(sun)) / 0.05).exp()
    });
    let (reference, reps) = compare(&sky, 48, 64, 2048);
    let ref_mean = relight::compare::image_mean(&reference);
    for r in &reps {
        // The reference's own error (2048 spp with MIS) is far below the strategies' SE.
        assert!(
            (r.mean - ref_mean).abs() < 4.0 * r.mean_se,
            "{}: mean {} vs reference {ref_mean} (se {})",
            r.strategy,
            r.mean,
            r.mean_se
        );
        eprintln!("{}: slope {:.3}", r.strategy, r.slope);
        assert!((-1.15..=-0.85).contains(&r.slope), "{}: slope {}", r.strategy, r.slope);
        assert!(r.pixel_variance > 0.0 && r.efficiency > 0.0);
    }
}

#[test]
fn compare_cli_writes_consistent_reports() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let o = out.to_str().unwrap();
    let r = relight(&[
        "compare",
        "--size",
        "24x16",
        "--spp",
        "4",
        "--reference-spp",
        "16",
        "--strategies",
        "uniform,env,mis,mis-comp",
        "--quiet",
        "-o",
        o,
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    for f in [
        "report.json",
        "report.md",
        "grid.png",
        "convergence.png",
        "convergence.svg",
        "reference.exr",
        "uniform.exr",
        "env.exr",
        "mis.exr",
        "mis-comp.exr",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let strategies: Vec<&str> =
        rep["strategies"].as_array().unwrap().iter().map(|s| s["strategy"].as_str().unwrap()).collect();
    assert_eq!(strategies, ["uniform", "env", "mis", "mis-comp"]);
    // Recompute one metric from the EXRs beside the report.
    let lim = Limits::from_env();
    let reference = read_image(&out.join("reference.exr"), &lim).unwrap().0;
    for s in rep["strategies"].as_array().unwrap() {
        let img = read_image(&out.join(s["image"].as_str().unwrap()), &lim).unwrap().0;
        let e = errors(&img, &reference);
        let rmse = s["errors"]["rmse"].as_f64().unwrap();
        assert!(
            (e.rmse - rmse).abs() <= 1e-6 * rmse.max(1e-9),
            "{}: RMSE {} in the report, {} from the EXRs",
            s["strategy"],
            rmse,
            e.rmse
        );
        assert!(s["convergence"].as_array().unwrap().len() >= 2);
        assert!(s["slope"].as_f64().is_some());
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| mis-comp |") && md.contains("grid.png"));
    // A rerun reuses the cached reference.
    let r = relight(&[
        "compare",
        "--size",
        "24x16",
        "--spp",
        "4",
        "--reference-spp",
        "16",
        "--strategies",
        "mis",
        "--quiet",
        "-o",
        o,
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert!(rep["reference_source"].as_str().unwrap().starts_with("cached"), "{}", rep["reference_source"]);
}

#[test]
fn compare_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("c");
    let os = o.to_str().unwrap();
    // Unknown strategy: clap's error names it.
    let r = relight(&["compare", "--strategies", "mis,magic", "--quiet", "-o", os]);
    assert_ne!(r.0, 0);
    assert!(r.2.contains("magic") && !r.2.contains("panicked"), "{}", r.2);
    // A reference of the wrong size.
    let small = dir.path().join("small.exr");
    relight::image::io::write_image(&small, &relight::image::Image::new(8, 8), &Default::default()).unwrap();
    assert_clean_error(
        &relight(&[
            "compare",
            "--size",
            "16x16",
            "--spp",
            "2",
            "--reference",
            small.to_str().unwrap(),
            "--quiet",
            "-o",
            os,
        ]),
        "8×8",
    );
    // An unreadable reference.
    let junk = dir.path().join("junk.exr");
    std::fs::write(&junk, b"not an exr").unwrap();
    assert_clean_error(
        &relight(&[
            "compare",
            "--size",
            "16x16",
            "--spp",
            "2",
            "--reference",
            junk.to_str().unwrap(),
            "--quiet",
            "-o",
            os,
        ]),
        "junk.exr",
    );
    assert_clean_error(&relight(&["compare", "--spp", "1", "--quiet", "-o", os]), "--spp");
}

#[test]
fn equal_time_gives_every_strategy_the_same_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t");
    let r = relight(&[
        "compare",
        "--size",
        "16x16",
        "--spp",
        "2",
        "--reference-spp",
        "8",
        "--equal-time",
        "0.3",
        "--strategies",
        "cosine,mis",
        "--quiet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(rep["budget"], "time");
    for s in rep["strategies"].as_array().unwrap() {
        let t = s["time_s"].as_f64().unwrap();
        // Stops after the pass that crosses 0.3 s; passes are sized by the time left.
        assert!((0.3..0.6).contains(&t), "{}: {t} s", s["strategy"]);
        assert!(s["spp"].as_u64().unwrap() >= 2);
    }
}
