//! Helpers shared by the integration tests.
#![allow(dead_code)]

use glam::Vec3;
use relight::image::Image;
use std::path::PathBuf;
use std::process::Command;

pub mod render;

/// The colour of the dominant axis of `d`, as in the reference scripts' `make_test_env.py`:
/// +X red, -X cyan, +Y green, -Y magenta, +Z blue, -Z yellow.
pub fn axis_colour(d: Vec3) -> Vec3 {
    let a = d.abs();
    if a.x >= a.y && a.x >= a.z {
        if d.x > 0.0 {
            Vec3::new(1.0, 0.0, 0.0)
        } else {
            Vec3::new(0.0, 1.0, 1.0)
        }
    } else if a.y >= a.z {
        if d.y > 0.0 {
            Vec3::new(0.0, 1.0, 0.0)
        } else {
            Vec3::new(1.0, 0.0, 1.0)
        }
    } else if d.z > 0.0 {
        Vec3::new(0.0, 0.0, 1.0)
    } else {
        Vec3::new(1.0, 1.0, 0.0)
    }
}

/// A smooth, positive function of direction, for seam and round-trip tests.
pub fn smooth(d: Vec3) -> Vec3 {
    Vec3::new(1.0 + 0.5 * d.x, 1.0 + 0.4 * d.y * d.y + 0.2 * d.z, 1.2 - 0.3 * d.z * d.x)
}

/// Runs the relight binary; returns (exit code, stdout, stderr).
pub fn relight(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_relight")).args(args).output().expect("run relight");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Asserts a failed run: non-zero exit, an `error:` line naming `needle`, no panic.
pub fn assert_clean_error(r: &(i32, String, String), needle: &str) {
    assert_ne!(r.0, 0, "expected failure, got success: {}", r.2);
    assert!(!r.2.contains("panicked"), "panic: {}", r.2);
    assert!(r.2.contains("error:"), "no error line: {}", r.2);
    assert!(r.2.contains(needle), "error does not mention {needle:?}: {}", r.2);
    // Each cause once: `path: No such file or directory (os error 2)`, not that with the I/O
    // error repeated after it (an error that shows its source and also returns it as `source()`).
    for line in r.2.lines().filter(|l| l.starts_with("error:")) {
        let parts: Vec<&str> = line.split(": ").collect();
        assert!(parts.windows(2).all(|w| w[0] != w[1]), "a cause printed twice: {line}");
    }
}

/// Relative RMSE of two images of the same size: sqrt(Σ|a-b|² / Σ|b|²).
pub fn rel_rmse(a: &Image, b: &Image) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (x, y) in a.pixels.iter().zip(&b.pixels) {
        num += (*x - *y).length_squared() as f64;
        den += y.length_squared() as f64;
    }
    (num / den).sqrt()
}

/// The shared real-data folder, from `RELIGHT_DATA`. Panics loudly when it is not set, so
/// the real-data suite can never pass silently without its data.
pub fn data_dir() -> PathBuf {
    let d = std::env::var("RELIGHT_DATA").unwrap_or_else(|_| {
        panic!("RELIGHT_DATA is not set: the real-data suite needs it, e.g. RELIGHT_DATA=DIR cargo test --release -- --ignored")
    });
    let p = PathBuf::from(d);
    assert!(p.join("MANIFEST.md").is_file(), "RELIGHT_DATA={} has no MANIFEST.md", p.display());
    p
}

/// Standard base64 (for data: URIs in generated glTF files).
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in bytes.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= c.len() {
                out.push(T[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// Render options for a test: `w`×`h`, `spp` in one pass, fixed `seed`, no progress bar.
pub fn opts(
    w: usize,
    h: usize,
    spp: u32,
    seed: u64,
    strategy: relight::integrator::Strategy,
    max_depth: u32,
) -> relight::render::RenderOptions {
    relight::render::RenderOptions {
        width: w,
        height: h,
        spp,
        spp_per_pass: spp,
        time_limit: None,
        seed,
        settings: relight::integrator::Settings { strategy, max_depth, ..Default::default() },
        sampler: Default::default(),
        progress: false,
    }
}

/// A shipped probe (`probes/NAME`) resampled to a cube of `n`² texels a face.
pub fn shipped_cube(name: &str, n: usize) -> relight::probe::CubeMap {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("probes").join(name);
    relight::probe::read_probe_source(
        &p,
        relight::probe::InputMapping::Auto,
        &relight::image::Limits::new(1 << 27, 16 << 30),
    )
    .unwrap()
    .to_cube(Some(n), 0.0)
}

/// Sky of radiance (0.5, 0.7, 1) plus one texel of radiance 2e4 (the "sun") on face +Y.
pub fn tiny_sun(n: usize) -> relight::probe::CubeMap {
    let mut t = relight::probe::CubeMap::constant(n, Vec3::new(0.5, 0.7, 1.0)).texels().to_vec();
    t[(2 * n + n / 3) * n + n / 2] = Vec3::splat(2e4);
    relight::probe::CubeMap::new(n, t)
}

/// A cube of `n`² texels a face, black but for a dim red texel (`dim`) every `step` texels and
/// one bright white one (`hot`) at index `hot_at`: a wide dynamic range with many zeros.
pub fn sparse_cube(n: usize, step: usize, dim: f32, hot_at: usize, hot: f32) -> relight::probe::CubeMap {
    let mut t = vec![Vec3::ZERO; 6 * n * n];
    for i in (0..t.len()).step_by(step) {
        t[i] = Vec3::new(dim, 0.0, 0.0);
    }
    t[hot_at] = Vec3::splat(hot);
    relight::probe::CubeMap::new(n, t)
}

/// Each texel's probability under solid-angle density `pdf`, indexed `(face · n + y) · n + x`:
/// exact for a pdf that is piecewise constant in texels up to the cube Jacobian, since
/// `pdf · dω/da db` is then constant in a texel and its centre gives it.
pub fn texel_probs(cube: &relight::probe::CubeMap, pdf: impl Fn(Vec3) -> f32) -> Vec<f64> {
    use relight::probe::mapping::{cube_face_to_dir, cube_jacobian};
    let n = cube.size();
    let area = (2.0 / n as f64).powi(2);
    let mut p = vec![0.0; 6 * n * n];
    for f in 0..6 {
        for y in 0..n {
            for x in 0..n {
                let (a, b) = cube.texel_center_ab(x, y);
                let d = cube_face_to_dir(f, a, b).normalize();
                p[(f * n + y) * n + x] = pdf(d) as f64 * cube_jacobian(a, b) as f64 * area;
            }
        }
    }
    p
}

/// `E = ∫ luminance(L) max(0, n·ω) dω` over a cube's texels, by an 8 × 8 midpoint rule in
/// every texel.
pub fn exact_irradiance(cube: &relight::probe::CubeMap, nrm: Vec3) -> f64 {
    use relight::probe::mapping::{cube_face_to_dir, cube_jacobian};
    let n = cube.size();
    let m = 8;
    let mut e = 0.0f64;
    for f in 0..6 {
        for y in 0..n {
            for x in 0..n {
                let l = relight::image::luminance(cube.texel(f, x, y)) as f64;
                for j in 0..m {
                    for i in 0..m {
                        let a = 2.0 * (x as f32 + (i as f32 + 0.5) / m as f32) / n as f32 - 1.0;
                        let b = 2.0 * (y as f32 + (j as f32 + 0.5) / m as f32) / n as f32 - 1.0;
                        let d = cube_face_to_dir(f, a, b).normalize();
                        e += l
                            * d.dot(nrm).max(0.0) as f64
                            * cube_jacobian(a, b) as f64
                            * (2.0 / (n * m) as f64).powi(2);
                    }
                }
            }
        }
    }
    e
}

/// A Lambertian material of albedo `c` (metallic 0, specular 0, roughness 1).
pub fn lambert(c: f32) -> relight::scene::Material {
    relight::scene::Material {
        base_color: glam::Vec4::new(c, c, c, 1.0),
        metallic: 0.0,
        roughness: 1.0,
        specular: 0.0,
        ..Default::default()
    }
}

/// A Lambertian ground of albedo `albedo`: a 100 m square at y = 0, material 0.
pub fn plane_scene(albedo: f32) -> relight::scene::Scene {
    let mut scene = relight::scene::Scene::default();
    scene.materials.push(lambert(albedo));
    relight::scene::demo::quad(
        Vec3::new(-50.0, 0.0, 50.0),
        Vec3::new(100.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -100.0),
        1.0,
    )
    .add_to(&mut scene, 0);
    scene
}

/// Mean of an image's red channel.
pub fn mean(img: &Image) -> f64 {
    img.pixels.iter().map(|p| p.x as f64).sum::<f64>() / img.pixels.len() as f64
}

/// Mean of `f(seed)` over seeds `0..k` and its standard error.
pub fn seeds_mean_se(k: u64, mut f: impl FnMut(u64) -> f64) -> (f64, f64) {
    let ms: Vec<f64> = (0..k).map(&mut f).collect();
    let m = ms.iter().sum::<f64>() / k as f64;
    let var = ms.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1) as f64;
    (m, (var / k as f64).sqrt())
}

/// A running `relight` whose stderr has said it is rendering (its signal handler is in place).
pub struct Ready {
    /// The process.
    pub child: std::process::Child,
    /// The rest of its stderr.
    pub stderr: std::io::BufReader<std::process::ChildStderr>,
    /// What it printed before.
    pub before: String,
}

/// Starts relight with `args` and waits until it prints its `rendering …` line. (The child is
/// returned, and [`Ready::signal_and_wait`] waits for it.)
#[allow(clippy::zombie_processes)]
pub fn spawn_ready(args: &[&str]) -> Ready {
    use std::io::BufRead;
    let mut child = Command::new(env!("CARGO_BIN_EXE_relight"))
        .args(args)
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run relight");
    let mut stderr = std::io::BufReader::new(child.stderr.take().expect("stderr"));
    let mut before = String::new();
    loop {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap_or(0) == 0 {
            let status = child.wait();
            panic!("relight ended ({status:?}) before it said it was rendering: {before}");
        }
        before.push_str(&line);
        if line.starts_with("rendering ") {
            return Ready { child, stderr, before };
        }
    }
}

impl Ready {
    /// Sends `signal` (`INT`, `TERM`), then waits: the exit code and all of stderr.
    pub fn signal_and_wait(mut self, signal: &str) -> (Option<i32>, String) {
        use std::io::Read;
        let ok = Command::new("kill").args([&format!("-{signal}"), &self.child.id().to_string()]).status();
        assert!(ok.is_ok_and(|s| s.success()), "kill -{signal}");
        let mut rest = String::new();
        let _ = self.stderr.read_to_string(&mut rest);
        let status = self.child.wait().expect("wait");
        (status.code(), self.before + &rest)
    }
}

/// An OpenEXR file's channels (name, sample bits) as `relight` wrote them: what two renders
/// must agree on bit for bit (the header differs in the render time).
pub fn exr_channels(path: &std::path::Path) -> Vec<(String, Vec<u32>)> {
    let img = exr::prelude::read_all_flat_layers_from_file(path).expect("the EXR reads back");
    img.layer_data[0]
        .channel_data
        .list
        .iter()
        .map(|c| (c.name.to_string(), c.sample_data.values_as_f32().map(f32::to_bits).collect()))
        .collect()
}
