//! Rendering: builds the [`World`], then renders progressive passes of samples over the whole
//! image in parallel rows. Each pixel sample's random numbers depend only on (seed, pixel,
//! sample index) and each pixel sums its samples in order (in f64), so the image is
//! bit-identical whatever the thread count or scheduling. Non-finite samples are dropped and
//! counted.

use crate::accel::Accel;
use crate::image::Image;
use crate::integrator::{Background, Settings, World};
use crate::light::area::AreaLights;
use crate::light::{env_probability, EnvLight, LightSelect};
use crate::sampling::sobol::{Sampler, SamplerKind};
use crate::scene::{Camera, Scene};
use glam::{DVec3, Vec2};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// Builds the world: BVH, area lights, light-selection probability.
pub fn build_world(scene: Scene, env: EnvLight, select: LightSelect, background: Background) -> World {
    let accel = Accel::build(&scene.positions);
    let area = AreaLights::new(&scene);
    let (radius, size) = match scene.bounds() {
        Some((lo, hi)) => (0.5 * (hi - lo).length(), (hi - lo).abs().max_element()),
        None => (1.0, 1.0),
    };
    let p_env = env_probability(select, crate::image::luminance(env.power()) as f64, area.power, radius);
    World { scene, accel, env, area, p_env, background, eps: 1e-5 * size.max(1e-3) / (1.0 + size) + 1e-6 }
}

/// Render settings.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Samples per pixel.
    pub spp: u32,
    /// Samples per pixel per progressive pass.
    pub spp_per_pass: u32,
    /// Stop after the pass that crosses this time.
    pub time_limit: Option<Duration>,
    /// Seed.
    pub seed: u64,
    /// Integrator settings.
    pub settings: Settings,
    /// Random or Owen-scrambled Sobol numbers.
    pub sampler: SamplerKind,
    /// Show a progress bar on stderr.
    pub progress: bool,
}

/// The result of a render.
pub struct RenderResult {
    /// Mean radiance per pixel.
    pub image: Image,
    /// Samples per pixel actually taken.
    pub spp: u32,
    /// Rays traced.
    pub rays: u64,
    /// Non-finite samples dropped.
    pub dropped: u64,
    /// Wall time of the sampling.
    pub time: Duration,
}

/// Accumulated sums per pixel.
pub struct Film {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// Sum of samples per pixel.
    pub sum: Vec<DVec3>,
    /// Samples taken per pixel.
    pub spp: u32,
    /// Index of the first sample this film holds (films of disjoint sample ranges are
    /// independent estimates of the same image).
    pub first_sample: u32,
}

impl Film {
    /// An empty film.
    pub fn new(width: usize, height: usize) -> Film {
        Film::starting_at(width, height, 0)
    }

    /// An empty film whose samples start at index `first_sample`.
    pub fn starting_at(width: usize, height: usize, first_sample: u32) -> Film {
        Film { width, height, sum: vec![DVec3::ZERO; width * height], spp: 0, first_sample }
    }

    /// The mean image.
    pub fn image(&self) -> Image {
        let inv = 1.0 / self.spp.max(1) as f64;
        Image {
            width: self.width,
            height: self.height,
            pixels: self.sum.iter().map(|s| (*s * inv).as_vec3()).collect(),
        }
    }
}

/// Adds samples `[film.spp, film.spp + n)` of every pixel to the film. Returns (rays, dropped).
pub fn render_pass(
    world: &World,
    cam: &Camera,
    film: &mut Film,
    n: u32,
    opts: &RenderOptions,
    bar: Option<&indicatif::ProgressBar>,
) -> (u64, u64) {
    let (w, h) = (film.width, film.height);
    let aspect = w as f32 / h as f32;
    let first = film.first_sample + film.spp;
    let rays = AtomicU64::new(0);
    let dropped = AtomicU64::new(0);
    film.sum.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        let (mut r, mut dr) = (0u64, 0u64);
        for (x, acc) in row.iter_mut().enumerate() {
            let pix = (y * w + x) as u64;
            for s in first..first + n {
                let mut rng = Sampler::new(opts.sampler, opts.seed, pix, s);
                let j = rng.next_2d();
                let p = Vec2::new((x as f32 + j.x) / w as f32, (y as f32 + j.y) / h as f32);
                let (o, d) = cam.ray(p, aspect);
                let l = world.li(o, d, &mut rng, &opts.settings, &mut r);
                if l.is_finite() {
                    *acc += l.as_dvec3();
                } else {
                    dr += 1;
                }
            }
        }
        rays.fetch_add(r, Ordering::Relaxed);
        dropped.fetch_add(dr, Ordering::Relaxed);
        if let Some(b) = bar {
            b.inc(n as u64);
        }
    });
    film.spp += n;
    (rays.into_inner(), dropped.into_inner())
}

/// Renders the image: progressive passes until `spp` or the time limit.
pub fn render(world: &World, cam: &Camera, opts: &RenderOptions) -> RenderResult {
    let mut film = Film::new(opts.width, opts.height);
    let bar = opts.progress.then(|| {
        let b = indicatif::ProgressBar::new(opts.height as u64 * opts.spp as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {percent}% {msg} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let start = Instant::now();
    let (mut rays, mut dropped) = (0u64, 0u64);
    while film.spp < opts.spp {
        let n = opts.spp_per_pass.max(1).min(opts.spp - film.spp);
        let (r, d) = render_pass(world, cam, &mut film, n, opts, bar.as_ref());
        rays += r;
        dropped += d;
        if let Some(b) = &bar {
            let secs = start.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("{} spp, {:.2} Mrays/s", film.spp, rays as f64 / secs / 1e6));
        }
        if opts.time_limit.is_some_and(|t| start.elapsed() >= t) {
            break;
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    RenderResult { image: film.image(), spp: film.spp, rays, dropped, time: start.elapsed() }
}
