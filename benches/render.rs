//! Renderer benchmarks: primary, secondary and shadow rays per second, and samples
//! per second of the full integrator, on the demo scene and (with RELIGHT_DATA set) the
//! largest shared model, FlightHelmet. `cargo bench --bench render`. Figures are best of 3,
//! one thread unless stated, with ratios against the demo's primary-ray rate in the same run.

use glam::{Vec2, Vec3};
use relight::integrator::World;
use relight::integrator::{Background, Settings, Strategy};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::render::{render, RenderOptions};
use relight::sampling::rng::Rng;
use relight::sampling::warp::{cosine_hemisphere, orthonormal_basis};
use relight::scene::{Camera, Scene};
use std::time::Instant;

fn best<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = None;
    let mut bestt = f64::INFINITY;
    for _ in 0..n {
        let t = Instant::now();
        let v = f();
        bestt = bestt.min(t.elapsed().as_secs_f64());
        out = Some(v);
    }
    (bestt, out.expect("n > 0"))
}

struct Rates {
    primary: f64,
    secondary: f64,
    shadow: f64,
    samples: f64,
    samples_all: f64,
}

fn measure(name: &str, scene: Scene, cam: Camera, env: &relight::probe::CubeMap) -> Rates {
    let ntris = scene.mesh.len();
    let light = EnvLight::from_shared(
        std::sync::Arc::new(env.clone()),
        EnvLightOptions { alias: true, ..EnvLightOptions::new() },
    );
    let world = World::build(scene, light.clone(), LightSelect::Power, Background::Probe);
    let scene_bytes = world.scene().mesh.memory_bytes();
    let accel_bytes = world.accel().memory_bytes();
    println!(
        "{name}: memory per triangle: BVH + intersection data {:.0} B, shading data {:.0} B, {:.0} B in all (flattened instances)",
        accel_bytes as f64 / ntris as f64,
        scene_bytes as f64 / ntris as f64,
        (accel_bytes + scene_bytes) as f64 / ntris as f64
    );
    let (w, h) = (256usize, 256usize);
    let aspect = 1.0;
    let prim: Vec<(Vec3, Vec3)> = (0..w * h)
        .map(|i| cam.ray(Vec2::new(((i % w) as f32 + 0.5) / w as f32, ((i / w) as f32 + 0.5) / h as f32), aspect))
        .collect();
    let (tp, hits) = best(3, || {
        prim.iter()
            .filter_map(|&(o, d)| {
                world.accel().closest(o, d, 0.0, f32::INFINITY, |_, _, _| true).map(|hh| (o + d * hh.t, hh.tri))
            })
            .collect::<Vec<_>>()
    });
    // Secondary rays: cosine directions about each hit's geometric normal, from just above it.
    let mut rng = Rng::new(1);
    let sec: Vec<(Vec3, Vec3)> = hits
        .iter()
        .map(|&(p, tri)| {
            let q = world.scene().mesh.positions(tri);
            let n = (q[1] - q[0]).cross(q[2] - q[0]).normalize();
            let (t, b) = orthonormal_basis(n);
            let l = cosine_hemisphere(rng.next_vec2());
            (p + n * 1e-4, t * l.x + b * l.y + n * l.z)
        })
        .collect();
    let (ts, nsec) = best(3, || {
        sec.iter().filter(|&&(o, d)| world.accel().closest(o, d, 0.0, f32::INFINITY, |_, _, _| true).is_some()).count()
    });
    let shadow: Vec<(Vec3, Vec3)> =
        sec.iter().map(|&(o, _)| (o, light.sample(rng.next_vec2()).map_or(Vec3::Y, |s| s.dir))).collect();
    let (tsh, _) = best(3, || {
        shadow.iter().filter(|&&(o, d)| world.accel().occluded(o, d, 0.0, f32::INFINITY, |_, _, _| true)).count()
    });
    let opts = RenderOptions {
        width: 128,
        height: 128,
        spp: 4,
        spp_per_pass: 4,
        time_limit: None,
        seed: 0,
        settings: Settings { strategy: Strategy::Mis, max_depth: 16, ..Settings::default() },
        sampler: Default::default(),
        progress: false,
    };
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let (ti, _) = best(3, || one.install(|| render(&world, &cam, &opts)));
    let (ta, _) = best(3, || render(&world, &cam, &opts));
    let n = (w * h) as f64;
    let r = Rates {
        primary: n / tp / 1e6,
        secondary: sec.len() as f64 / ts / 1e6,
        shadow: shadow.len() as f64 / tsh / 1e6,
        samples: (128 * 128 * 4) as f64 / ti / 1e6,
        samples_all: (128 * 128 * 4) as f64 / ta / 1e6,
    };
    println!(
        "{name} ({ntris} triangles): primary {:.2} Mrays/s ({} hits of {}), secondary {:.2} Mrays/s ({nsec} hits), shadow {:.2} Mrays/s, integrator {:.3} M samples/s (1 thread), {:.3} (all {} threads, ×{:.2})",
        r.primary, hits.len(), w * h, r.secondary, r.shadow, r.samples, r.samples_all, rayon::current_num_threads(), r.samples_all / r.samples
    );
    r
}

fn main() {
    let limits = relight::image::Limits::from_env();
    let (img, info) =
        relight::image::io::decode_image(relight::scene::demo::DEMO_PROBE_HDR, std::path::Path::new("probe"), &limits)
            .expect("demo probe");
    let probe = relight::probe::load::probe_from_image(
        std::path::Path::new("probe"),
        img,
        info,
        relight::probe::InputMapping::Latlong,
    )
    .expect("probe")
    .to_cube(None, 0.0);
    let demo = relight::scene::gltf_import::import_gltf_bytes(
        relight::scene::demo::DEMO_GLB,
        std::path::Path::new("demo"),
        &Default::default(),
    )
    .expect("demo");
    let cam = demo.cameras[0].clone();
    let base = measure("demo", demo, cam, &probe);
    match std::env::var("RELIGHT_DATA") {
        Ok(d) => {
            let p = std::path::Path::new(&d).join("models/FlightHelmet/FlightHelmet.gltf");
            let s = relight::scene::gltf_import::import_gltf(&p, &Default::default()).expect("FlightHelmet");
            let (lo, hi) = s.bounds().expect("bounds");
            let cam = Camera::framing(0.5 * (lo + hi), 0.5 * (hi - lo).length(), 1.0);
            let r = measure("FlightHelmet", s, cam, &probe);
            println!(
                "FlightHelmet / demo: primary ×{:.2}, secondary ×{:.2}, samples ×{:.2}",
                r.primary / base.primary,
                r.secondary / base.secondary,
                r.samples / base.samples
            );
        }
        Err(_) => {
            println!("FlightHelmet: skipped (set RELIGHT_DATA=DIR to include the largest shared model)")
        }
    }
}
