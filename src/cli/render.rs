//! `relight render`.

use super::heading;
use anyhow::{bail, Context, Result};
use glam::Vec3;
use relight::image::io::{decode_image, write_image, WriteOptions};
use relight::integrator::{Background, Settings, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::load::probe_from_image;
use relight::probe::{read_probe_source, InputMapping};
use relight::render::RenderOptions;
use relight::scene::demo::{DEMO_GLB, DEMO_PROBE_HDR};
use relight::scene::gltf_import::{import_gltf, import_gltf_bytes, ImportOptions};
use relight::scene::Camera;
use std::path::{Path, PathBuf};

/// Render a glTF model lit by a light probe (no arguments: the built-in demo)
///
/// The probe and the model's emissive surfaces light it together. With no SCENE, renders
/// the built-in demo (a row of spheres from rough dielectric to polished metal, a textured
/// box and an emissive panel under a CC0 city probe with a strong sun) to relight.png.
///
/// Examples:
///   relight render model.glb --probe place.exr -o model.png
///   relight render model.glb --probe place.hdr --rotate-y 90 --spp 256 -o model.exr
///   relight render model.glb --probe place.hdr --eye 2,1.5,3 --target 0,0.5,0 --fov 35
#[derive(clap::Args, Debug)]
#[command(
    verbatim_doc_comment,
    after_help = "Run `relight render --help` for every option, with details.",
    after_long_help = "World space is glTF's: right-handed, metres, +Y up. Exit codes: 0 done, 1 error, \
                       130 interrupted (the image so far and a checkpoint OUT.ckpt are saved)."
)]
pub struct RenderArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub input: super::SceneArgs,
    /// What camera rays that miss the scene see: probe, black, or a colour R,G,B.
    ///
    /// The lighting is the probe's either way.
    #[arg(long, default_value = "probe", value_name = "probe|black|R,G,B", allow_hyphen_values = true, help_heading = heading::LIGHTING)]
    pub background: String,
    /// Output file: .png (tonemapped sRGB) or .exr, .pfm, .hdr (linear).
    #[arg(short, long, default_value = "relight.png", value_name = "FILE", help_heading = heading::OUTPUT)]
    pub output: PathBuf,
    /// Image size WxH in pixels.
    #[arg(long, default_value = "960x540", value_name = "WxH", help_heading = heading::OUTPUT)]
    pub size: String,
    /// Samples per pixel.
    #[arg(allow_negative_numbers = true, long, default_value_t = 16, value_name = "N", help_heading = heading::OUTPUT)]
    pub spp: u32,
    /// Stop after the pass that crosses this many seconds, keeping a checkpoint.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, help_heading = heading::OUTPUT)]
    pub time_limit: Option<f64>,
    /// Random seed: the same seed, scene and spp give the same image, bit for bit.
    #[arg(allow_negative_numbers = true, long, default_value_t = 0, value_name = "N", help_heading = heading::OUTPUT)]
    pub seed: u64,
    /// Worker threads [default: all cores].
    ///
    /// The image does not depend on it.
    #[arg(allow_negative_numbers = true, long, value_name = "N", help_heading = heading::OUTPUT)]
    pub threads: Option<usize>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub display: super::DisplayArgs,
    /// Continue an interrupted render from its checkpoint (OUT.ckpt) up to --spp.
    ///
    /// The result is bit-identical to an uninterrupted render. The other settings must be
    /// the same.
    #[arg(long, value_name = "CHECKPOINT", help_heading = heading::OUTPUT)]
    pub resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long, help_heading = heading::OUTPUT)]
    pub quiet: bool,
    /// Estimator: mis-normal (default) is the least noisy; the others are for comparison.
    ///
    /// Every strategy is unbiased. mis-normal is MIS whose environment distribution leaves the
    /// texels dimmer than the mean to BSDF sampling (MIS compensation, as pbrt-v4 does) and, at
    /// a surface that only reflects, weights the rest by the cosine to the surface normal (on
    /// smooth metals, by cos^16 around the mirror direction); mis-comp is the compensation
    /// alone, mis the plain power distribution, env light sampling alone, bsdf BSDF sampling
    /// alone, cosine and uniform hemisphere sampling. `relight compare` measures them.
    #[arg(long, value_enum, default_value_t = Strategy::MisNormal, help_heading = heading::ADVANCED)]
    pub strategy: Strategy,
    /// Maximum number of path segments (1: emitters seen directly, 2: direct light).
    ///
    /// Counted as Mitsuba 3's max_depth is.
    #[arg(allow_negative_numbers = true, long, default_value_t = 16, value_name = "N", help_heading = heading::ADVANCED)]
    pub max_depth: u32,
    /// How light sampling chooses between the environment and the area lights.
    #[arg(long, value_enum, default_value_t = LightSelect::Power, help_heading = heading::ADVANCED, hide_short_help = true)]
    pub light_select: LightSelect,
    /// Random numbers: Owen-scrambled Sobol for the 2D dimensions, or independent random.
    #[arg(long, value_enum, default_value_t = relight::sampling::sobol::SamplerKind::Sobol, help_heading = heading::ADVANCED, hide_short_help = true)]
    pub sampler: relight::sampling::sobol::SamplerKind,
    /// Paths per camera sample (1 to 64).
    ///
    /// Each camera ray's first hit is shaded by N paths (N light samples and N BSDF samples
    /// there, each path continued), so one camera ray, its traversal and its surface
    /// evaluation serve N paths: the lighting noise of N times the samples, for less time.
    /// --spp still counts camera samples. Edge pixels take camera samples instead (see
    /// --uniform-split).
    #[arg(allow_negative_numbers = true, long, default_value_t = 4, value_name = "N", help_heading = heading::ADVANCED, hide_short_help = true)]
    pub split: u32,
    /// Split every pixel alike.
    ///
    /// By default a pixel whose corners see different things (a silhouette, another
    /// material, a crease, a texture edge, or mirror directions further apart than a polished
    /// lobe) takes N camera samples of one path instead of one camera sample of N paths: there
    /// the camera samples carry the noise.
    #[arg(long, help_heading = heading::ADVANCED, hide_short_help = true)]
    pub uniform_split: bool,
    /// Paths at the first rough surface seen through polished metal or clear glass (1: off).
    ///
    /// A path that reaches a rougher surface through sharp lobes only (GGX alpha below 0.1)
    /// splits there into N paths, or N/--split where the camera's hit already split, so the
    /// ground seen in a mirror is lit by as many paths as the ground seen directly.
    /// [default: the --split count]
    #[arg(allow_negative_numbers = true, long, value_name = "N", help_heading = heading::ADVANCED, hide_short_help = true)]
    pub fork: Option<u32>,
    /// Photons per pixel and sample for caustics off polished surfaces (0 to 64; 0: off).
    ///
    /// Environment light that a sharp glossy lobe (GGX alpha below 0.1: polished metal,
    /// glossy plastic) reflects onto a rougher surface the camera sees is traced from the
    /// light, and the path tracer leaves those paths out, so the sun's reflection on the
    /// ground arrives as a smooth caustic instead of fireflies. A pilot aims the photons and
    /// turns them off where under 3% of them reach the camera.
    #[arg(long, default_value_t = relight::integrator::caustics::PHOTONS_PER_PIXEL, value_name = "N", allow_negative_numbers = true, help_heading = heading::ADVANCED, hide_short_help = true)]
    pub photons: f32,
    /// Samples per pixel per progressive pass (time limits act between passes; Ctrl-C drops the pass in flight).
    #[arg(allow_negative_numbers = true, long, default_value_t = 4, value_name = "N", help_heading = heading::ADVANCED, hide_short_help = true)]
    pub pass_spp: u32,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub scene_limits: super::SceneLimitArgs,
}

impl RenderArgs {
    /// Checks every flag that needs no file, and that the output can be written: a bad flag
    /// or an unwritable output fails before anything is loaded or rendered.
    fn check(&self) -> Result<Checked> {
        let size = parse_size(&self.size)?;
        self.input.check()?;
        self.display.check()?;
        if self.spp == 0 {
            bail!("--spp must be at least 1");
        }
        if self.pass_spp == 0 {
            bail!("--pass-spp must be at least 1");
        }
        if self.max_depth == 0 {
            bail!("--max-depth must be at least 1");
        }
        if !(1..=MAX_SPLIT).contains(&self.split) {
            bail!("--split must be 1 to {MAX_SPLIT}, not {}", self.split);
        }
        let fork = self.fork.unwrap_or(self.split);
        if !(1..=MAX_SPLIT).contains(&fork) {
            bail!("--fork must be 1 to {MAX_SPLIT}, not {fork}");
        }
        super::check_range("--photons", self.photons as f64, 0.0, MAX_PHOTONS as f64)?;
        if let Some(t) = self.time_limit {
            if !(0.0..=MAX_TIME_LIMIT).contains(&t) {
                bail!("--time-limit must be 0 (one pass) to {MAX_TIME_LIMIT} seconds, not {t:e}");
            }
        }
        let background = parse_background(&self.background)?;
        relight::image::io::check_output(&self.output)?;
        let inputs: Vec<&std::path::Path> =
            [&self.input.scene, &self.input.probe, &self.resume].into_iter().flatten().map(|p| p.as_path()).collect();
        relight::image::io::check_not_input(&self.output, &inputs)?;
        check_film_memory(size, &self.scene_limits)?;
        Ok(Checked { size, background })
    }
}

/// What [`RenderArgs::check`] parsed.
struct Checked {
    size: (usize, usize),
    background: Background,
}

/// Bytes per pixel the film and its outputs take: the f64 sums (24) and their copy from before
/// the pass in flight (24, kept so that an interrupted pass can be dropped), the mean image
/// (12), the written copy (12) and the edge mask and per-pixel counts (8).
const FILM_BYTES_PER_PIXEL: u64 = 80;

/// Refuses an image whose film would not fit the memory budget (`--max-memory`), before the
/// scene is loaded.
fn check_film_memory(size: (usize, usize), limits: &super::SceneLimitArgs) -> Result<()> {
    let budget = limits.scene_limits().max_bytes;
    let need = (size.0 as u64).saturating_mul(size.1 as u64).saturating_mul(FILM_BYTES_PER_PIXEL);
    if need > budget {
        bail!(
            "--size {}x{}: the film needs {} MiB, over the memory budget of {} MiB (raise it with --max-memory or RELIGHT_MAX_MEMORY_MB)",
            size.0,
            size.1,
            need >> 20,
            budget >> 20
        );
    }
    Ok(())
}

/// The longest `--time-limit`, in seconds (a year).
const MAX_TIME_LIMIT: f64 = 365.0 * 86400.0;

fn parse_background(s: &str) -> Result<Background> {
    Ok(match s {
        "probe" => Background::Probe,
        "black" => Background::Color(Vec3::ZERO),
        s => {
            let c = parse_vec3(s, "--background").context("--background: probe, black or R,G,B")?;
            if c.min_element() < 0.0 {
                bail!("--background {s}: a colour's channels must be 0 or more");
            }
            Background::Color(c)
        }
    })
}

pub(crate) fn parse_vec3(s: &str, what: &str) -> Result<Vec3> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("{what}: expected X,Y,Z, got {s:?}"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!("{what}: expected three finite numbers X,Y,Z, got {s:?}");
    }
    Ok(Vec3::new(v[0], v[1], v[2]))
}

pub(crate) fn parse_size(s: &str) -> Result<(usize, usize)> {
    let (w, h) = s.split_once(['x', 'X']).with_context(|| format!("--size: expected WxH, got {s:?}"))?;
    let (w, h): (usize, usize) =
        (w.trim().parse().context("--size width")?, h.trim().parse().context("--size height")?);
    if w == 0 || h == 0 || w.saturating_mul(h) > 1 << 28 {
        bail!("--size {s}: width and height must be positive and at most 2^28 pixels in all");
    }
    Ok((w, h))
}

/// Loads the scene (the built-in demo when `None`) and the probe (the built-in city probe
/// when `None`) as a cube map, printing the import warnings.
pub(crate) fn load_scene_and_probe(
    scene: Option<&Path>,
    probe: Option<&Path>,
    mapping: InputMapping,
    allow_outside: bool,
    limits: &relight::image::Limits,
    scene_limits: relight::scene::gltf_import::SceneLimits,
) -> Result<(relight::scene::Scene, relight::probe::CubeMap)> {
    let opts = ImportOptions { allow_outside, limits: Some(scene_limits) };
    let scene = match scene {
        Some(p) => import_gltf(p, &opts)?,
        None => import_gltf_bytes(DEMO_GLB, Path::new("<built-in demo scene>"), &opts)?,
    };
    for wmsg in &scene.warnings {
        note!("warning: {wmsg}");
    }
    let src = match probe {
        Some(p) => read_probe_source(p, mapping, limits)?,
        None => {
            let name = Path::new("<built-in city probe>");
            let (img, info) = decode_image(DEMO_PROBE_HDR, name, limits)?;
            probe_from_image(name, img, info, InputMapping::Latlong)?
        }
    };
    super::warn_sanitized(&src.path, src.raw.bad);
    Ok((scene, src.to_cube(None, 0.0)))
}

/// The camera: `--camera` by index or name, else the scene's first, else one that frames the
/// model; then `--eye/--target` and `--fov` overrides.
pub(crate) fn choose_camera(
    scene: &relight::scene::Scene,
    camera: Option<&str>,
    eye: Option<&str>,
    target: Option<&str>,
    fov: Option<f32>,
    aspect: f32,
) -> Result<Camera> {
    let (center, radius) = match scene.bounds() {
        Some((lo, hi)) => (0.5 * (lo + hi), 0.5 * (hi - lo).length()),
        None => (Vec3::ZERO, 1.0),
    };
    let mut cam = match camera {
        Some(c) => {
            let found = c
                .parse::<usize>()
                .ok()
                .and_then(|i| scene.cameras.get(i))
                .or_else(|| scene.cameras.iter().find(|k| k.name == c));
            found.cloned().with_context(|| {
                if scene.cameras.is_empty() {
                    return format!("--camera {c}: the scene has no camera");
                }
                let list: Vec<String> = scene
                    .cameras
                    .iter()
                    .enumerate()
                    .map(|(i, k)| if k.name.is_empty() { format!("{i}") } else { format!("{i} ({})", k.name) })
                    .collect();
                format!(
                    "--camera {c}: the scene has {} camera(s), by index (name): {}",
                    scene.cameras.len(),
                    list.join(", ")
                )
            })?
        }
        None => scene.cameras.first().cloned().unwrap_or_else(|| Camera::framing(center, radius, aspect)),
    };
    if let Some(e) = eye {
        let eye = parse_vec3(e, "--eye")?;
        let target = match target {
            Some(t) => parse_vec3(t, "--target")?,
            None => center,
        };
        cam = Camera::look_at("cli", eye, target, cam.yfov);
    } else if target.is_some() {
        bail!("--target needs --eye");
    }
    if let Some(f) = fov {
        cam.yfov = f.to_radians();
    }
    Ok(cam)
}

/// Most paths per camera sample (`--split`).
pub const MAX_SPLIT: u32 = 64;

/// How the samples were split, for the summary line: "× 4 paths (28% edge pixels: 4 camera
/// samples)", or nothing for one path per sample.
fn split_summary(split: u32, edge_pixels: usize, pixels: usize) -> String {
    match (split, edge_pixels) {
        (1, _) => String::new(),
        (n, 0) => format!(" × {n} paths"),
        (n, e) => {
            format!(" × {n} paths ({:.0}% edge pixels: {n} camera samples)", 100.0 * e as f64 / pixels.max(1) as f64)
        }
    }
}

/// Most photons per pixel and sample (`--photons`): 64 costs about 30 paths' time.
const MAX_PHOTONS: f32 = 64.0;

/// Runs `relight render`.
pub fn run(a: RenderArgs) -> Result<()> {
    let Checked { size: (w, h), background } = a.check()?;
    let fork = a.fork.unwrap_or(a.split);
    let pool = super::thread_pool(a.threads)?;
    let limits = a.limits.limits();
    let (scene, cube) = a.input.load(&limits, &a.scene_limits)?;
    let env_opts = EnvLightOptions {
        rotate_y_deg: a.input.rotate_y,
        intensity: a.input.probe_intensity,
        ..a.strategy.env_light_options()
    };
    let env = EnvLight::from_shared(std::sync::Arc::new(cube), env_opts);
    let cam = a.input.camera(&scene, w as f32 / h as f32)?;
    let ntris = scene.mesh.len();
    let t0 = std::time::Instant::now();
    let mut world = World::build(scene, env, a.light_select, background);
    let build = t0.elapsed();
    // The caustics' pilot is part of the render, as the edge mask is: its time counts there,
    // and it runs on the render's threads (`--threads`).
    let t1 = std::time::Instant::now();
    if a.photons > 0.0 {
        pool.install(|| world.aim_caustics(&cam, w, h, a.seed));
    }
    let pilot = t1.elapsed();
    let ropts = RenderOptions {
        width: w,
        height: h,
        spp: a.spp,
        spp_per_pass: a.pass_spp,
        time_limit: a.time_limit.map(std::time::Duration::from_secs_f64),
        seed: a.seed,
        settings: Settings {
            strategy: a.strategy,
            max_depth: a.max_depth,
            split: a.split,
            split_edges: !a.uniform_split,
            photons: a.photons,
            fork,
            ..Settings::default()
        },
        sampler: a.sampler,
        progress: !a.quiet,
    };
    // Everything that changes the image: a checkpoint only resumes the same render.
    let key = relight::render::checkpoint::RenderKey {
        scene: a.input.scene.as_deref(),
        probe: a.input.probe.as_deref(),
        probe_mapping: a.input.probe_mapping,
        rotate_y: a.input.rotate_y,
        probe_intensity: a.input.probe_intensity,
        background: &a.background,
        camera: [a.input.camera.as_deref(), a.input.eye.as_deref(), a.input.target.as_deref()],
        fov: a.input.fov,
        size: (w, h),
        seed: a.seed,
        max_depth: a.max_depth,
        strategy: a.strategy,
        light_select: a.light_select,
        sampler: a.sampler,
        split: a.split,
        split_edges: !a.uniform_split,
        photons: a.photons,
        fork,
    }
    .to_key_string();
    let film = match &a.resume {
        Some(p) => {
            let (film, k) = relight::render::checkpoint::load(p)?;
            if k != key {
                bail!("{}: the checkpoint was made with other settings, or by a relight that renders them differently; resume with the same scene, probe and flags as the interrupted render, and the same relight (it has {k})", p.display());
            }
            relight::render::checkpoint::check_resume(&film, p, w, h, a.spp)?;
            note!("resuming {} at {} spp", p.display(), film.spp);
            film
        }
        None => relight::render::Film::new(w, h),
    };
    let stop: relight::render::StopFlag = Default::default();
    {
        let stop = stop.clone();
        if let Err(e) = ctrlc::set_handler(move || stop.store(true, std::sync::atomic::Ordering::SeqCst)) {
            note!("warning: cannot catch Ctrl-C ({e}); an interrupted render will not be saved");
        }
    }
    let res = pool.install(|| relight::render::render_from(&world, &cam, &ropts, film, Some(&stop)));
    if res.spp == 0 {
        // Stopped within the first pass: no whole pass to save.
        return Err(super::Interrupted("interrupted before the first pass ended: nothing was written".into()).into());
    }
    write_image(
        &a.output,
        &res.image,
        &WriteOptions { exposure: a.display.exposure, tonemap: a.display.tonemap, ..Default::default() },
    )?;
    let ckpt = PathBuf::from(format!("{}.ckpt", a.output.display()));
    if res.stopped_early {
        relight::render::checkpoint::save(&ckpt, &res.film, &key)?;
    } else if a.resume.as_deref() == Some(ckpt.as_path()) {
        let _ = std::fs::remove_file(&ckpt);
    }
    let secs = (res.time + pilot).as_secs_f64().max(1e-9);
    note!(
        "wrote {} ({}×{}, {} spp{}, {} strategy): {} triangles, {} area lights, BVH {:.2} s; render {:.3} s, {:.1} M rays, {:.2} Mrays/s, {:.2} M samples/s",
        a.output.display(),
        w,
        h,
        res.spp,
        split_summary(a.split, res.edge_pixels, w * h),
        a.strategy.name(),
        ntris,
        world.area_lights().tris.len(),
        build.as_secs_f64(),
        secs,
        res.rays as f64 / 1e6,
        res.rays as f64 / secs / 1e6,
        (w * h) as f64 * res.spp as f64 / secs / 1e6
    );
    if res.dropped > 0 {
        note!("warning: {} samples with NaN or infinite radiance were dropped", res.dropped);
    }
    if res.stopped_early {
        let msg = format!(
            "saved {} of {} spp to {} and a checkpoint to {}; continue with the same command plus --resume {}",
            res.spp,
            a.spp,
            a.output.display(),
            ckpt.display(),
            ckpt.display()
        );
        if stop.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(super::Interrupted(msg).into());
        }
        note!("time limit reached: {msg}");
    }
    Ok(())
}
