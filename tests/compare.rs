//! The noise comparison.

mod common;

use common::*;
use glam::{Vec3, Vec4};
use relight::compare::{report_strategy, run_seed, Budget, Reference};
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

/// Every strategy rendered `seeds` times at `spp` against a reference made of two halves of
/// `ref_spp` samples each with MIS.
fn compare(
    cube: &CubeMap,
    w: usize,
    spp: u32,
    seeds: u64,
    ref_spp: u32,
) -> (Reference, Vec<relight::compare::StrategyReport>) {
    let cam = Camera::look_at("c", Vec3::new(0.0, 1.2, 2.6), Vec3::new(0.0, 0.4, 0.0), 0.8);
    let world_for = |compensated: bool, normal_bins: bool| {
        let env = EnvLight::new(cube, EnvLightOptions { compensated, normal_bins, ..EnvLightOptions::new() });
        World::build(diffuse_scene(), env, LightSelect::Power, Background::Probe)
    };
    let (plain, comp, normal) = (world_for(false, false), world_for(true, false), world_for(true, true));
    let b = base(w, spp);
    let half = |seed| render(&plain, &cam, &RenderOptions { spp: ref_spp, seed, ..b.clone() }).image;
    let reference = Reference::from_halves(half(999), half(1999), "test".into());
    let reps = ALL
        .iter()
        .map(|&s| {
            let wld = match s {
                Strategy::MisComp => &comp,
                Strategy::MisNormal => &normal,
                _ => &plain,
            };
            let runs: Vec<_> =
                (0..seeds).map(|i| run_seed(wld, &cam, &b, s, Budget::Spp(spp), 100 + i, &|_| {})).collect();
            report_strategy(s, Budget::Spp(spp), &runs, &reference, "x.exr")
        })
        .collect();
    (reference, reps)
}

#[test]
fn importance_sampling_beats_uniform_by_10x_under_a_sunny_probe() {
    // city_512: a real probe with a small, bright sun (30% of the power in 1% of the sphere).
    let (_, reps) = compare(&shipped("city_512.hdr", 64), 32, 16, 2, 256);
    let rel = |s: &str| reps.iter().find(|r| r.strategy == s).unwrap().rel_mse_median;
    let (u, e, m) = (rel("uniform"), rel("env"), rel("mis"));
    eprintln!("sunny probe, 16 spp: relMSE uniform {u:.3e}, env {e:.3e} ({:.0}×), mis {m:.3e} ({:.0}×)", u / e, u / m);
    assert!(u / e >= 10.0 && u / m >= 10.0, "uniform {u}, env {e}, mis {m}");
}

#[test]
fn every_strategy_is_unbiased_and_converges_at_rate_one() {
    // A smooth sky (gradient plus a broad, moderate sun) and diffuse materials: no estimator
    // here is heavy-tailed, so the standard errors over seeds are meaningful and the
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
    let (reference, reps) = compare(&sky, 48, 32, 4, 1024);
    // The reference's own error (2 × 1024 spp with MIS) is under a tenth of any strategy's.
    let noise = reference.rel_mse().unwrap();
    for r in &reps {
        assert!(noise < 0.1 * r.rel_mse_robust, "{}: reference noise {noise} vs {}", r.strategy, r.rel_mse_robust);
        // Unbiased: the mean image value within 6 combined standard errors (the seeds' and the
        // halves'), the bias test the report uses; with 4 seeds, P(|t₃| > 6) = 0.9%.
        assert!(!r.bias.significant, "{}: {:?}", r.strategy, r.bias);
        eprintln!("{}: slope {:.3}, tail {:.3}", r.strategy, r.slope, r.tail_share);
        assert!((-1.15..=-0.85).contains(&r.slope), "{}: slope {}", r.strategy, r.slope);
        // A smooth sky gives every strategy a thin tail.
        assert!(!r.heavy_tailed, "{}: tail share {}", r.strategy, r.tail_share);
        let [lo, hi] = r.rel_mse_ci95.unwrap();
        assert!(lo <= r.rel_mse_median && r.rel_mse_median <= hi && r.efficiency > 0.0);
    }
}

#[test]
fn compare_cli_writes_consistent_reports() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cmp");
    let o = out.to_str().unwrap();
    let args =
        ["compare", "--size", "24x16", "--spp", "4", "--seeds", "3", "--reference-spp", "64", "--quiet", "-o", o];
    let r = relight(&[&args[..], &["--strategies", "uniform,env,mis,mis-comp"]].concat());
    assert_eq!(r.0, 0, "{}", r.2);
    for f in [
        "report.json",
        "report.md",
        "grid.png",
        "convergence.png",
        "convergence.svg",
        "reference.exr",
        "reference_a.exr",
        "reference_b.exr",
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
    for field in ["reference_rel_mse", "reference_ok", "ranking", "summary"] {
        assert!(!rep[field].is_null(), "report.json has no {field}");
    }
    // Recompute seed 0's relMSE from the EXRs beside the report.
    let lim = Limits::from_env();
    let reference = read_image(&out.join("reference.exr"), &lim).unwrap().0;
    let [ha, hb] = ["reference_a.exr", "reference_b.exr"].map(|f| read_image(&out.join(f), &lim).unwrap().0);
    let noise = relight::compare::stats::reference_noise(&ha, &hb);
    assert!((rep["reference_rel_mse"].as_f64().unwrap() / noise - 1.0).abs() < 1e-9);
    for s in rep["strategies"].as_array().unwrap() {
        for field in [
            "strategy",
            "spp",
            "seeds",
            "rel_mse",
            "rel_mse_median",
            "rel_mse_ci95",
            "rel_mse_robust",
            "tail_share",
            "heavy_tailed",
            "time_s",
            "efficiency",
            "slope",
        ] {
            assert!(!s[field].is_null(), "{}: no {field}", s["strategy"]);
        }
        assert_eq!(s["seeds"], 3);
        let img = read_image(&out.join(s["image"].as_str().unwrap()), &lim).unwrap().0;
        let e = relight::compare::stats::image_error(&img, &reference).rel_mse;
        let first = s["rel_mse_per_seed"][0].as_f64().unwrap();
        assert!((e / first - 1.0).abs() <= 1e-6, "{}: relMSE {first} in the report, {e} from the EXRs", s["strategy"]);
        let per: Vec<f64> = s["rel_mse_per_seed"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let mean = per.iter().sum::<f64>() / per.len() as f64;
        assert!((s["rel_mse"].as_f64().unwrap() / mean - 1.0).abs() < 1e-12);
        assert!(s["convergence"].as_array().unwrap().len() >= 2);
    }
    // The summary says what the figures say: the first sentence names the ranking's winner
    // and the next strategy, with the ratio of their geometric means.
    let ranking: Vec<&str> = rep["ranking"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    let summary: Vec<&str> = rep["summary"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    let by_name = |n: &str| rep["strategies"].as_array().unwrap().iter().find(|s| s["strategy"] == n).unwrap().clone();
    let geo = |n: &str| {
        let v =
            by_name(n)["rel_mse_per_seed"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap().ln()).sum::<f64>();
        (v / 3.0).exp()
    };
    let want = format!("{:.2}×", geo(ranking[1]) / geo(ranking[0]));
    assert!(
        summary[0].starts_with(&format!("At equal samples (4 spp), {} has the lowest error", ranking[0])),
        "{}",
        summary[0]
    );
    assert!(
        summary[0].contains(&format!("the relative MSE of {}, next, is {want}", ranking[1])),
        "{} / {want}",
        summary[0]
    );
    let robust: Vec<f64> = ranking.iter().map(|n| by_name(n)["rel_mse_robust"].as_f64().unwrap()).collect();
    assert!(robust.windows(2).all(|w| w[0] <= w[1]), "ranking not by the robust figure: {robust:?}");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for line in &summary {
        assert!(md.contains(line), "report.md lacks: {line}");
    }
    assert!(md.contains("| mis-comp |") && md.contains("grid.png"));
    // A rerun reuses the cached reference.
    let r = relight(&[&args[..], &["--strategies", "mis"]].concat());
    assert_eq!(r.0, 0, "{}", r.2);
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    assert!(rep["reference_source"].as_str().unwrap().starts_with("cached"), "{}", rep["reference_source"]);
    // A reference given as one image: its noise is unknown, and the report says so; with its
    // second half, known again.
    let given = dir.path().join("given");
    let g = given.to_str().unwrap();
    let ra = out.join("reference_a.exr");
    let one = ["compare", "--size", "24x16", "--spp", "4", "--seeds", "2", "--strategies", "mis", "--quiet"];
    let r = relight(&[&one[..], &["--reference", ra.to_str().unwrap(), "-o", g]].concat());
    assert_eq!(r.0, 0, "{}", r.2);
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(given.join("report.json")).unwrap()).unwrap();
    assert!(rep["reference_rel_mse"].is_null() && rep["reference_ok"] == false);
    assert!(rep["summary"].to_string().contains("its own noise is unknown"), "{}", rep["summary"]);
    let rb = out.join("reference_b.exr");
    let both =
        [&one[..], &["--reference", ra.to_str().unwrap(), "--reference-b", rb.to_str().unwrap(), "-o", g]].concat();
    assert_eq!(relight(&both).0, 0);
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(given.join("report.json")).unwrap()).unwrap();
    assert!((rep["reference_rel_mse"].as_f64().unwrap() / noise - 1.0).abs() < 1e-9);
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
    // A second half of the wrong size, and one without a first.
    let right = dir.path().join("right.exr");
    relight::image::io::write_image(&right, &relight::image::Image::new(16, 16), &Default::default()).unwrap();
    let (r, sm) = (right.to_str().unwrap(), small.to_str().unwrap());
    let base = ["compare", "--size", "16x16", "--spp", "2", "--quiet", "-o", os];
    assert_clean_error(
        &relight(&[&base[..], &["--reference", r, "--reference-b", sm]].concat()),
        "small.exr: the reference is 8×8",
    );
    assert_clean_error(&relight(&[&base[..], &["--reference-b", r]].concat()), "--reference");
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
    assert_clean_error(&relight(&["compare", "--spp", "0", "--quiet", "-o", os]), "--spp");
    assert_clean_error(&relight(&["compare", "--seeds", "0", "--quiet", "-o", os]), "--seeds");
    assert_clean_error(&relight(&["compare", "--budget", "magic", "--quiet", "-o", os]), "--budget");
    assert_clean_error(&relight(&["compare", "--budget", "time", "--quiet", "-o", os]), "--equal-time");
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
        "--seeds",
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
    assert_eq!(rep["equal_time_s"], 0.3);
    for s in rep["strategies"].as_array().unwrap() {
        assert_eq!(s["budget"], "time");
        let t = s["time_s"].as_f64().unwrap();
        // Stops after the pass that crosses 0.3 s; passes are sized by the time left.
        assert!((0.3..0.6).contains(&t), "{}: {t} s", s["strategy"]);
        assert!(s["spp"].as_u64().unwrap() >= 2);
    }
    // Both views: equal samples in `strategies`, equal time (here timed from render's default
    // strategy, absent from the list: the first one) in `strategies_equal_time`.
    let both = dir.path().join("both");
    let r = relight(&[
        "compare",
        "--size",
        "16x16",
        "--spp",
        "4",
        "--seeds",
        "2",
        "--reference-spp",
        "8",
        "--budget",
        "spp,time",
        "--strategies",
        "cosine,mis",
        "--quiet",
        "-o",
        both.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    let rep: serde_json::Value = serde_json::from_slice(&std::fs::read(both.join("report.json")).unwrap()).unwrap();
    let cosine_time = rep["strategies"][0]["time_s"].as_f64().unwrap();
    // (At least a millisecond.)
    assert_eq!(rep["equal_time_s"].as_f64().unwrap(), cosine_time.max(1e-3));
    assert_eq!(rep["strategies_equal_time"].as_array().unwrap().len(), 2);
    assert!(rep["ranking_equal_time"].is_array());
    assert!(rep["summary"][1].as_str().unwrap().starts_with("At equal time"), "{}", rep["summary"]);
}
