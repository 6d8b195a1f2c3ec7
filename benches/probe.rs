//! Probe conversion and environment-sampling benchmarks.
//! `cargo bench --bench probe` prints best-of-N times and, because these machines are shared
//! and noisy, ratios against a baseline measured in the same run (uniform-sphere sampling).

mod common;

use common::best_of;
use glam::{Vec2, Vec3};
use relight::light::{EnvLight, EnvLightOptions};
use relight::probe::resample::{cube_to_image, to_cube};
use relight::probe::source::Source;
use relight::probe::{CubeMap, Mapping};
use relight::sampling::rng::Rng;
use relight::sampling::warp::uniform_sphere;

/// One cube texel by brute force: 16×16 points weighted by the cube Jacobian (the accuracy
/// reference for the adaptive quadrature of `to_cube`).
fn brute_force_texel(src: &Source, n: usize, f: usize, x: usize, y: usize) -> Vec3 {
    use relight::probe::mapping::{cube_face_to_dir, cube_jacobian};
    let (mut acc, mut wsum) = (Vec3::ZERO, 0.0);
    for j in 0..16 {
        for i in 0..16 {
            let a = 2.0 * (x as f32 + (i as f32 + 0.5) / 16.0) / n as f32 - 1.0;
            let b = 2.0 * (y as f32 + (j as f32 + 0.5) / 16.0) / n as f32 - 1.0;
            let w = cube_jacobian(a, b);
            acc += w * src.lookup(cube_face_to_dir(f, a, b).normalize());
            wsum += w;
        }
    }
    acc / wsum
}

/// Prints how close `to_cube`'s texels are to 16×16 points per texel, on every 61st texel:
/// the relative RMS error (luminance, floored at 5% of the mean) and the error of their power.
fn resampling_accuracy(name: &str, src: &Source, cube: &CubeMap) {
    use relight::image::luminance;
    let n = cube.size();
    let sa = cube.solid_angles();
    let mean = src.mean_luminance();
    let (mut e2, mut count, mut p_ref, mut p_cube) = (0f64, 0usize, 0f64, 0f64);
    for i in (0..6 * n * n).step_by(61) {
        let (f, r) = (i / (n * n), i % (n * n));
        let (x, y) = (r % n, r / n);
        let reference = luminance(brute_force_texel(src, n, f, x, y)) as f64;
        let got = luminance(cube.texel(f, x, y)) as f64;
        let scale = reference.abs() + 0.05 * mean as f64;
        e2 += ((got - reference) / scale).powi(2);
        count += 1;
        p_ref += reference * sa[r] as f64;
        p_cube += got * sa[r] as f64;
    }
    println!(
        "resampling accuracy, {name} → 6×{n}²: texel relative RMS {:.4}, power {:+.3}% (against 16×16 points per texel, {count} texels)",
        (e2 / count as f64).sqrt(),
        100.0 * (p_cube - p_ref) / p_ref
    );
}

fn main() {
    let threads = rayon::current_num_threads();
    println!("relight probe benchmarks ({threads} rayon threads; best of N)");
    // A 2048×1024 lat-long with a sun, made in memory.
    let (w, h) = (2048, 1024);
    let sun = Vec3::new(0.4, 0.7, -0.6).normalize();
    let ll = relight::image::Image::from_fn(w, h, |x, y| {
        let d = relight::probe::mapping::latlong_uv_to_dir(Vec2::new(
            (x as f32 + 0.5) / w as f32,
            (y as f32 + 0.5) / h as f32,
        ));
        let sky = Vec3::new(0.3, 0.5, 1.0) * (0.3 + d.y.max(0.0)) + Vec3::splat(0.05 * (13.0 * d.x).sin().abs());
        if d.dot(sun) > 0.9998 {
            sky + Vec3::splat(3e4)
        } else {
            sky
        }
    });
    let t_to_cube = best_of(3, || to_cube(&Source::LatLong(&ll), 512, 0.0));
    let cube = to_cube(&Source::LatLong(&ll), 512, 0.0);
    resampling_accuracy("synthetic 2048×1024 (textured sky, sun)", &Source::LatLong(&ll), &cube);
    let t_back = best_of(3, || cube_to_image(&cube, Mapping::Latlong, w, h, 0.0));
    println!("convert 2048×1024 lat-long → 6×512² cube: {:.3} s; cube → lat-long: {:.3} s; round trip {:.3} s (target < 1 s on 2 cores)", t_to_cube, t_back, t_to_cube + t_back);

    let shared = std::sync::Arc::new(cube.clone());
    // The renderer's default (mis-normal): compensated CDF plus the per-normal tables.
    let normal = EnvLightOptions { compensated: true, normal_bins: true, ..EnvLightOptions::new() };
    for (name, o) in [
        ("cdf", EnvLightOptions::new()),
        ("alias", EnvLightOptions { alias: true, ..EnvLightOptions::new() }),
        ("compensated cdf + normal bins (renderer)", normal),
    ] {
        let t_build = best_of(7, || EnvLight::from_shared(shared.clone(), o));
        println!(
            "env light build (distribution over a shared cube), 6×512² texels, {name}: {:.1} ms (target < 30 ms)",
            t_build * 1e3
        );
    }

    let n = 4_000_000usize;
    let mut rng = Rng::new(1);
    let us: Vec<Vec2> = (0..n).map(|_| rng.next_vec2()).collect();
    let t_base = best_of(5, || us.iter().map(|&u| uniform_sphere(u).x).sum::<f32>());
    println!("baseline: uniform_sphere {:.1} M/s (1 thread)", n as f64 / t_base / 1e6);
    // One line of sampling and pdf rates for `n` calls each, with their times against the baseline.
    let rates = |what: &str, pdf: &str, ts: f64, tp: f64, note: &str| {
        println!(
            "env {what} {:.1} M/s ({:.2}× baseline time), {pdf} {:.1} M/s ({:.2}× baseline time), 1 thread{note}",
            n as f64 / ts / 1e6,
            ts / t_base,
            n as f64 / tp / 1e6,
            tp / t_base
        );
    };
    let dirs: Vec<Vec3> = us.iter().map(|&u| uniform_sphere(u)).collect();
    for (name, o) in
        [("cdf", EnvLightOptions::new()), ("alias", EnvLightOptions { alias: true, ..EnvLightOptions::new() })]
    {
        let light = EnvLight::new(&cube, o);
        let ts = best_of(5, || us.iter().map(|&u| light.sample(u).map_or(0.0, |s| s.pdf)).sum::<f32>());
        let tp = best_of(5, || dirs.iter().map(|&d| light.pdf(d)).sum::<f32>());
        rates(&format!("{name}: sample"), "pdf", ts, tp, " (target > 20 M/s per core)");
    }
    // Per-normal sampling, each sample for its own normal (as at successive shading points).
    let light = EnvLight::new(&cube, normal);
    let facings: Vec<_> = dirs.iter().map(|&d| light.facing(d)).collect();
    let vs: Vec<f32> = (0..n).map(|_| rng.next_f32()).collect();
    let ts = best_of(5, || {
        (0..n).map(|i| light.sample_facing(facings[i], vs[i], us[i]).map_or(0.0, |s| s.pdf)).sum::<f32>()
    });
    let tp = best_of(5, || (0..n).map(|i| light.pdf_facing(dirs[(i + 1) % n], facings[i])).sum::<f32>());
    rates("normal bins: sample_facing", "pdf_facing", ts, tp, "");
    // The same on a 6×64² cube, whose tables fit in L2: the compute-bound rate.
    let small = to_cube(&Source::LatLong(&ll), 64, 0.0);
    for (name, o) in
        [("cdf", EnvLightOptions::new()), ("alias", EnvLightOptions { alias: true, ..EnvLightOptions::new() })]
    {
        let light = EnvLight::new(&small, o);
        let ts = best_of(5, || us.iter().map(|&u| light.sample(u).map_or(0.0, |s| s.pdf)).sum::<f32>());
        let tp = best_of(5, || dirs.iter().map(|&d| light.pdf(d)).sum::<f32>());
        println!(
            "env {name} on 6×64²: sample {:.1} M/s, pdf {:.1} M/s, 1 thread",
            n as f64 / ts / 1e6,
            n as f64 / tp / 1e6
        );
    }
    // A shipped, captured probe (textured foliage: 43% of its texels trigger refinement).
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("probes/forest_256.hdr");
    match relight::probe::load::read_probe_source(&path, relight::probe::InputMapping::Auto, &Default::default()) {
        Ok(p) => {
            let t = best_of(3, || p.to_cube(None, 0.0));
            let c = p.to_cube(None, 0.0);
            println!(
                "convert {} ({}×{}) → 6×{}² cube: {:.3} s",
                path.display(),
                p.image.width,
                p.image.height,
                c.size(),
                t
            );
            resampling_accuracy("forest_256.hdr", &p.source(), &c);
        }
        Err(e) => println!("{}: {e}", path.display()),
    }
    let _ = CubeMap::constant(1, Vec3::ONE);
}
