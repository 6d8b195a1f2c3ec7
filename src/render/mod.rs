//! Rendering: builds the [`World`], then renders progressive passes of samples over the whole
//! image (or a region of it) in parallel rows. Each pixel sample's random numbers depend only
//! on (seed, pixel, sample index) and each pixel sums its samples exactly ([`film`]), so the
//! image is bit-identical whatever the thread count, the scheduling, the passes, or how the
//! samples and pixels were shared among separate renders that are then merged. Non-finite
//! samples are dropped and counted.

use crate::accel::PACKET;
use crate::image::Image;
use crate::integrator::observe::{LightPasses, Observer, MAX_LIGHT_PASSES};
use crate::integrator::{CameraRay, Settings, World};
use crate::render::lpe::Event;
use crate::sampling::sobol::{PixelSampler, SamplerKind};
use crate::scene::Camera;
use glam::{Vec2, Vec3};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

pub mod aov;
pub mod edges;
pub mod film;
pub mod lpe;
pub use edges::EdgeMask;
pub use film::{Film, FixedRgb, Region};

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

/// A request to stop (set by a signal handler): acted on within a pass, which is then dropped.
pub type StopFlag = std::sync::Arc<std::sync::atomic::AtomicBool>;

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
    /// True if the render stopped before `spp` (stop request or time limit).
    pub stopped_early: bool,
    /// The accumulated film (for checkpoints).
    pub film: Film,
    /// Pixels that took camera samples instead of paths ([`edges`]); 0 when none did.
    pub edge_pixels: usize,
}

/// The edge pixels of an image of `opts`' size, where a split render takes camera samples
/// instead of paths ([`edges`]); `None` when every pixel is split alike (one path per camera
/// sample, or `split_edges` off).
pub(crate) fn edge_mask(world: &World, cam: &Camera, opts: &RenderOptions) -> Option<EdgeMask> {
    let (w, h) = (opts.width, opts.height);
    (opts.settings.split > 1 && opts.settings.split_edges)
        .then(|| EdgeMask::find(world, &cam.rays(w as f32 / h as f32), w, h))
}

/// Adds samples `[film.spp, film.spp + n)` of every pixel to the film, splitting each camera
/// ray into `opts.settings.split` paths except in the pixels of `edges`, which take that many
/// camera samples of one path instead (from [`edge_mask`]; `None`: no such pixel). Returns
/// (rays, dropped).
pub(crate) fn render_pass(
    world: &World,
    cam: &Camera,
    film: &mut Film,
    n: u32,
    opts: &RenderOptions,
    pass: &Pass,
) -> Option<(u64, u64)> {
    let Pass { edges, bar, stop } = *pass;
    let (w, h) = (film.width, film.height);
    let region = film.region;
    let camera = cam.rays(w as f32 / h as f32);
    let first = film.first_sample + film.spp;
    let rays = AtomicU64::new(0);
    let dropped = AtomicU64::new(0);
    let split = opts.settings.split.max(1);
    let caustics = world.traces_caustics(&opts.settings, &camera);
    let st = &Settings { caustics, ..opts.settings };
    let skipped = AtomicBool::new(false);
    let layout = film.layout;
    let stride = layout.stride();
    let film_light = film.light.clone();
    // The labels of a path leaving the camera: the same for every sample of the pass.
    let eye = LightPasses::eye_of(&film_light.lpes);
    film.sum.par_chunks_mut(region.width() * stride).enumerate().for_each(|(row_index, row)| {
        let y = region.y0 + row_index;
        let (mut r, mut dr) = (0u64, 0u64);
        let film_point = |x: usize, j: Vec2| Vec2::new((x as f32 + j.x) / w as f32, (y as f32 + j.y) / h as f32);
        // A sample's camera rays for up to `PACKET` neighbouring pixels at a time, traced as
        // packets ([`World::camera_hits`]), then shaded pixel by pixel in the order of the
        // rays: each pixel adds the same numbers in the same order as one traced alone.
        let mut cam_rays: Vec<(Vec3, Vec3)> = Vec::with_capacity(PACKET * split as usize);
        let mut samplers = Vec::with_capacity(PACKET * split as usize);
        let mut hits = vec![None; PACKET * split as usize];
        for (x0, accs) in (region.x0..region.x1).step_by(PACKET).zip(row.chunks_mut(PACKET * stride)) {
            // Each pixel's samplers, camera samples and paths per camera sample: one camera
            // sample of `split` paths per sample, or in an edge pixel `split` camera samples
            // (samples `s · split + k` whole, as stratified as the other pixels' paths) of one
            // path each. (Slots past the row's end repeat its last pixel and go unused.)
            let pixels: [(PixelSampler, u32, u32); PACKET] = std::array::from_fn(|i| {
                let x = (x0 + i).min(region.x1 - 1);
                let (cams, paths) = if edges.is_some_and(|e| e.is_edge(x, y)) { (split, 1) } else { (1, split) };
                (PixelSampler::new(opts.sampler, opts.seed, (y * w + x) as u64), cams, paths)
            });
            let pixels = &pixels[..accs.len() / stride];
            for s in first..first + n {
                // A stop request ends the row here, before its next sample (a row of a long pass
                // can take minutes); the caller then drops the whole pass.
                if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                    skipped.store(true, Ordering::Relaxed);
                    return;
                }
                cam_rays.clear();
                samplers.clear();
                for (i, &(pixel, cams, _)) in pixels.iter().enumerate() {
                    for k in 0..cams {
                        let ci = s.wrapping_mul(cams).wrapping_add(k);
                        let mut rng = pixel.sample(ci);
                        cam_rays.push(camera.ray(film_point(x0 + i, rng.next_2d())));
                        samplers.push((ci, rng));
                    }
                }
                for (rays, out) in cam_rays.chunks(PACKET).zip(hits.chunks_mut(PACKET)) {
                    world.camera_hits(rays, out);
                }
                let mut next = 0;
                for (acc, &(pixel, cams, paths)) in accs.chunks_mut(stride).zip(pixels.iter()) {
                    // The camera samples of this pixel's sample, shaded with observer `$obs`.
                    macro_rules! shade {
                        ($obs:expr) => {{
                            let obs = $obs;
                            let mut l = Vec3::ZERO;
                            for j in next..next + cams as usize {
                                let (ci, rng) = &samplers[j];
                                // One path: the sample's own stream goes on (it is
                                // `pixel.split(ci, 0, 1)`).
                                let sampler = |k| if paths == 1 { rng.clone() } else { pixel.split(*ci, k, paths) };
                                let ray = CameraRay { d: cam_rays[j].1, first: hits[j] };
                                l += world.li_seen(ray, paths, sampler, st, &mut r, obs);
                            }
                            l
                        }};
                    }
                    let k = 1.0 / cams as f32;
                    let l = if layout.light() > 0 {
                        let mut obs = SampleObserver::<true>::new(&film_light.lpes, eye, layout, cam.forward);
                        let l = shade!(&mut obs) * k;
                        obs.record(acc, layout, k, l.is_finite());
                        l
                    } else if layout.has_data() {
                        let mut obs = SampleObserver::<false>::new(&[], eye, layout, cam.forward);
                        let l = shade!(&mut obs) * k;
                        obs.record(acc, layout, k, l.is_finite());
                        l
                    } else {
                        shade!(&mut crate::integrator::observe::Unobserved) * k
                    };
                    next += cams as usize;
                    if l.is_finite() {
                        acc[0].add(l);
                    } else {
                        dr += 1;
                    }
                }
            }
        }
        rays.fetch_add(r, Ordering::Relaxed);
        dropped.fetch_add(dr, Ordering::Relaxed);
        if let Some(b) = bar {
            b.inc(n as u64);
        }
    });
    if skipped.into_inner() {
        return None;
    }
    let mut rays = rays.into_inner();
    if caustics {
        rays += caustic_pass(world, &camera, film, first, n, opts);
    }
    film.spp += n;
    Some((rays, dropped.into_inner()))
}

/// What a pixel's sample records besides its radiance: the data passes (when its layout has
/// them) and, with `LABELS`, the light-path passes.
struct SampleObserver<'a, const LABELS: bool> {
    forward: Vec3,
    record_data: bool,
    data: aov::DataSample,
    light: LightPasses<'a>,
}

impl<'a, const LABELS: bool> SampleObserver<'a, LABELS> {
    fn new(
        lpes: &'a [crate::render::lpe::Lpe],
        eye: [u8; MAX_LIGHT_PASSES],
        layout: aov::Layout,
        forward: Vec3,
    ) -> Self {
        let light = LightPasses::new(lpes, eye);
        SampleObserver { forward, record_data: layout.has_data(), data: Default::default(), light }
    }

    /// Adds what the camera samples recorded, times `k` (1 / their count), to the pixel's
    /// layers `acc`; the light-path passes only with a finite beauty (`finite`), as the beauty
    /// drops the others.
    fn record(&self, acc: &mut [FixedRgb], layout: aov::Layout, k: f32, finite: bool) {
        if self.record_data {
            add_data(acc, layout, &self.data.scaled(k));
        }
        if LABELS && finite {
            for (i, s) in self.light.sums.iter().take(layout.light()).enumerate() {
                // Most passes take nothing from most samples: adding zero changes no sum.
                if *s != Vec3::ZERO {
                    acc[layout.light_layer(i)].add(*s * k);
                }
            }
        }
    }
}

impl<const LABELS: bool> Observer for SampleObserver<'_, LABELS> {
    const LABELS: bool = LABELS;
    type Labels = [u8; MAX_LIGHT_PASSES];
    #[inline]
    fn first_hit(&mut self, world: &World, sf: &crate::integrator::Surface, ray: &CameraRay) {
        if self.record_data {
            let t = ray.first.map_or(0.0, |h| h.t);
            self.data.add(&world.data_at(sf, ray.d, t, self.forward));
        }
    }
    #[inline]
    fn eye(&self) -> Self::Labels {
        if LABELS {
            self.light.eye()
        } else {
            Default::default()
        }
    }
    #[inline]
    fn scatter(&self, s: &Self::Labels, e: crate::render::lpe::Event) -> Self::Labels {
        if LABELS {
            self.light.step(s, e)
        } else {
            *s
        }
    }
    #[inline]
    fn add(&mut self, s: &Self::Labels, light: crate::render::lpe::Event, c: Vec3) {
        if LABELS {
            self.light.add(s, light, c);
        }
    }
    #[inline]
    fn set_scale(&mut self, k: f32) {
        self.light.set_scale(k);
    }
    #[inline]
    fn add_split(
        &mut self,
        s: &Self::Labels,
        light: crate::render::lpe::Event,
        c: Vec3,
        cd: Vec3,
        other: crate::render::lpe::Event,
    ) {
        if LABELS {
            self.light.add_split(s, light, c, cd, other);
        }
    }
}

/// Adds a camera sample's data-pass record to its pixel's layers `acc`, laid out as `layout`.
#[inline]
fn add_data(acc: &mut [FixedRgb], layout: aov::Layout, d: &aov::DataSample) {
    let mut put = |k: Option<usize>, v: Vec3| {
        if let Some(k) = k {
            acc[k].add(v);
        }
    };
    put(layout.albedo(), d.albedo);
    put(layout.normal(), d.normal);
    put(layout.position(), d.position);
    put(layout.coverage(), Vec3::new(d.hit, d.depth, 0.0));
}

/// What a pass reports to and listens for, besides the film.
#[derive(Clone, Copy, Default)]
pub(crate) struct Pass<'a> {
    /// Pixels whose samples split into camera samples ([`edges`]).
    pub edges: Option<&'a EdgeMask>,
    /// Progress, a row at a time.
    pub bar: Option<&'a indicatif::ProgressBar>,
    /// A stop request: rows not yet begun are skipped and the pass returns `None`.
    pub stop: Option<&'a StopFlag>,
}

/// Photons per sample of a `w × h` render at `per_pixel` photons per pixel and sample
/// ([`crate::integrator::caustics`]).
pub(crate) fn photons_per_sample(w: usize, h: usize, per_pixel: f32) -> u32 {
    ((per_pixel.max(0.0) as f64 * (w * h) as f64).ceil().min(u32::MAX as f64) as u32).max(1)
}

/// Photons traced per rayon task. Splats are added chunk after chunk, each in photon order,
/// so the film gets the same additions in the same order whatever the thread count and
/// whatever this size. 256 rather than 1024: a 1-spp demo at 256×144 traces 9,216 photons,
/// only 9 chunks of 1024 for 2 threads to share.
const PHOTON_CHUNK: u32 = 256;

/// A caustic photon's splat: the film pixel (of the region), its value, and the share of it
/// (per channel) that the receiver's diffuse lobe carries, for the light-path passes.
struct Splat {
    pixel: usize,
    value: Vec3,
    diffuse_share: Vec3,
}

/// Photon chunks traced before their splats are added to the film: bounds the splats held at
/// once (about 4M photons, under 40 MB of splats at the yields measured) whatever the image
/// size, photon density and pass length.
const PHOTON_BATCH: u64 = 16384;

/// Adds the caustics of samples `[first, first + n)` to the film: `M` photons per sample
/// (`photons_per_sample`), photon `j` of sample `s` with the numbers of point `s · M + j` of
/// one Owen-scrambled Sobol stream (so that a pass's photons are stratified together), each
/// splat divided by `M`. Splats are collected per chunk of photons and added in chunk order, a
/// batch of chunks at a time, so the sums are the same whatever the thread count. Returns rays.
fn caustic_pass(
    world: &World,
    camera: &crate::scene::CameraRays,
    film: &mut Film,
    first: u32,
    n: u32,
    opts: &RenderOptions,
) -> u64 {
    let (w, h) = (film.width, film.height);
    let region = film.region;
    let m = photons_per_sample(w, h, opts.settings.photons);
    let pixels = (w * h) as f32;
    let total = m as u64 * n as u64;
    let chunks = total.div_ceil(PHOTON_CHUNK as u64);
    let seed = opts.seed ^ 0x6361_7573_7469_6373; // "caustics"
    let inv = 1.0 / m as f64;
    // The stream's hashes of (seed, pixel 0), computed once rather than once per photon.
    let stream = PixelSampler::new(opts.sampler, seed, 0);
    let mut rays = 0;
    for batch in (0..chunks).step_by(PHOTON_BATCH as usize) {
        let out: Vec<(u64, Vec<Splat>)> = (batch..(batch + PHOTON_BATCH).min(chunks))
            .into_par_iter()
            .map(|c| {
                let mut rays = 0;
                let mut splats = Vec::new();
                for i in c * PHOTON_CHUNK as u64..((c + 1) * PHOTON_CHUNK as u64).min(total) {
                    let (s, j) = (first + (i / m as u64) as u32, i % m as u64);
                    let index = (s as u64).wrapping_mul(m as u64).wrapping_add(j) as u32;
                    let mut rng = stream.sample(index);
                    rays += world.caustic_photon(camera, pixels, &mut rng, |p, v, share| {
                        let x = ((p.x * w as f32) as usize).min(w - 1);
                        let y = ((p.y * h as f32) as usize).min(h - 1);
                        // A region's film keeps the splats that land in it.
                        if let Some(i) = region.index(x, y) {
                            splats.push(Splat { pixel: i, value: v, diffuse_share: share });
                        }
                    });
                }
                (rays, splats)
            })
            .collect();
        let layout = film.layout;
        // A photon's path is `L S D E` for the share its receiver's diffuse lobe carries and
        // `L S G E` for the rest: which passes take each.
        let takes = |e: Event| -> Vec<bool> {
            let path = [Event::Lenv, Event::RS, e, Event::E];
            film.light.lpes.iter().map(|l| l.matches(&path)).collect()
        };
        let (diffuse, glossy) = (takes(Event::RD), takes(Event::RG));
        for (r, splats) in out {
            rays += r;
            for Splat { pixel: i, value: v, diffuse_share: share } in splats {
                let px = &mut film.sum[i * layout.stride()..(i + 1) * layout.stride()];
                let v = v.as_dvec3() * inv;
                px[0].add_f64(v);
                for k in 0..layout.light() {
                    let part = match (diffuse[k], glossy[k]) {
                        (true, true) => v,
                        (true, false) => v * share.as_dvec3(),
                        (false, true) => v - v * share.as_dvec3(),
                        (false, false) => continue,
                    };
                    px[layout.light_layer(k)].add_f64(part);
                }
            }
        }
    }
    rays
}

/// Renders the image: progressive passes until `spp` or the time limit.
pub fn render(world: &World, cam: &Camera, opts: &RenderOptions) -> RenderResult {
    render_from(world, cam, opts, Film::new(opts.width, opts.height), None)
}

/// Continues `film` (e.g. from a checkpoint) with progressive passes until `opts.spp`, the time
/// limit, or a stop request. A stop request ends the pass in flight at the next row, and that
/// pass is dropped: the film keeps only whole passes.
pub fn render_from(
    world: &World,
    cam: &Camera,
    opts: &RenderOptions,
    film: Film,
    stop: Option<&StopFlag>,
) -> RenderResult {
    render_observed(world, cam, opts, film, stop, &mut |_| {})
}

/// [`render_from`], calling `after_pass` with the film after each whole pass (for previews),
/// but the last.
pub fn render_observed(
    world: &World,
    cam: &Camera,
    opts: &RenderOptions,
    film: Film,
    stop: Option<&StopFlag>,
    after_pass: &mut dyn FnMut(&Film),
) -> RenderResult {
    let mut film = film;
    let bar = opts.progress.then(|| {
        let b = indicatif::ProgressBar::new(film.region.height() as u64 * opts.spp.saturating_sub(film.spp) as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {percent}% {msg} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let start = Instant::now();
    let (mut rays, mut dropped) = (0u64, 0u64);
    let edges = if film.spp < opts.spp { edge_mask(world, cam, opts) } else { None };
    let pass = Pass { edges: edges.as_ref(), bar: bar.as_ref(), stop };
    while film.spp < opts.spp {
        let n = opts.spp_per_pass.max(1).min(opts.spp - film.spp);
        // With a stop request possible, the sums before the pass are kept, so that a pass
        // stopped part-way is dropped whole and the film stays what `n` fewer samples give
        // (a resumed render then redoes it and ends bit-identical).
        let before = stop.map(|_| film.sum.clone());
        let Some((r, d)) = render_pass(world, cam, &mut film, n, opts, &pass) else {
            if let Some(sum) = before {
                film.sum = sum;
            }
            break;
        };
        rays += r;
        dropped += d;
        if let Some(b) = &bar {
            let secs = start.elapsed().as_secs_f64().max(1e-9);
            b.set_message(format!("{} spp, {:.2} Mrays/s", film.spp, rays as f64 / secs / 1e6));
        }
        if opts.time_limit.is_some_and(|t| start.elapsed() >= t) {
            break;
        }
        if stop.is_some_and(|s| s.load(Ordering::SeqCst)) {
            break;
        }
        if film.spp < opts.spp {
            after_pass(&film);
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let stopped_early = film.spp < opts.spp;
    let edge_pixels = edges.map_or(0, |e| e.count());
    RenderResult {
        image: film.image(),
        spp: film.spp,
        rays,
        dropped,
        time: start.elapsed(),
        stopped_early,
        film,
        edge_pixels,
    }
}

pub mod checkpoint;
pub mod merge;
pub mod output;
pub mod tev;
