//! The film and its samples: edge pixels, forks past mirrors, and the same image bit for bit
//! whatever the thread count or SIMD width, with time limits between passes.

mod common;

use common::render::*;
use common::*;
use glam::{Vec3, Vec4};
use relight::image::Image;
use relight::integrator::{Appearance, World};
use relight::integrator::{Background, Strategy};
use relight::light::{EnvLight, LightSelect};
use relight::probe::CubeMap;
use relight::render::edges::pixel_is_edge;
use relight::render::{render, EdgeMask};
use relight::scene::demo::sphere;
use relight::scene::{Camera, Material};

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
    assert_eq!(exr_channels(&a), exr_channels(&b), "renders differ between 1 and 2 threads");
    // A different seed gives a different image (the comparison can fail).
    let c = dir.path().join("c.exr");
    assert_eq!(
        relight(&["render", "--size", "64x36", "--spp", "4", "--seed", "1", "--quiet", "-o", c.to_str().unwrap()]).0,
        0
    );
    assert_ne!(exr_channels(&a), exr_channels(&c));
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
    let material = |name: &str| world.scene().materials.iter().position(|m| m.name == name).unwrap() as u32;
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
    let world = World::build(demo.scene().clone(), env, LightSelect::Power, Background::Probe);
    let (w, h) = (97, 55);
    let c = every_corner(&world, &cam, w, h);
    let copper = world.scene().materials.iter().position(|m| m.name == "polished_copper").unwrap() as u32;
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
        assert!(world.set_simd(simd));
        images.push(
            render(&world, &cam, &o).image.pixels.iter().map(|p| p.to_array().map(f32::to_bits)).collect::<Vec<_>>(),
        );
    }
    assert!(mean(&render(&world, &cam, &o).image) > 0.01, "the demo must render something");
    assert_eq!(images[0], images[1], "SSE and AVX renders differ");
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
