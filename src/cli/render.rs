//! `relight render`.

use super::LimitArgs;
use crate::image::io::{decode_image, write_image, WriteOptions};
use crate::image::tonemap::Tonemap;
use crate::integrator::{Background, Settings, Strategy};
use crate::light::{EnvLight, EnvLightOptions, LightSelect};
use crate::probe::load::probe_from_image;
use crate::probe::{read_probe_source, InputMapping};
use crate::render::{build_world, RenderOptions};
use crate::scene::demo::{DEMO_GLB, DEMO_PROBE_HDR};
use crate::scene::gltf_import::{import_gltf, import_gltf_bytes, ImportOptions};
use crate::scene::Camera;
use anyhow::{bail, Context, Result};
use glam::Vec3;
use std::path::{Path, PathBuf};

/// Render a glTF model lit by a light probe and by its emissive surfaces.
///
/// With no SCENE, renders the built-in demo (a row of spheres from rough dielectric to
/// polished metal, a textured box and an emissive panel under a CC0 city probe with a strong
/// sun) to relight.png.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub input: super::SceneArgs,
    /// What camera rays that miss the scene see: probe, black, or a colour R,G,B (lighting is unaffected).
    #[arg(long, default_value = "probe")]
    pub background: String,
    /// Image size WxH.
    #[arg(long, default_value = "960x540")]
    pub size: String,
    /// Output file (.png tonemapped sRGB, .exr/.pfm/.hdr linear).
    #[arg(short, long, default_value = "relight.png")]
    pub output: PathBuf,
    /// Samples per pixel.
    #[arg(long, default_value_t = 16)]
    pub spp: u32,
    /// Stop after the pass (of --pass-spp samples) that crosses this many seconds.
    #[arg(long, value_name = "SECONDS")]
    pub time_limit: Option<f64>,
    /// Samples per pixel per progressive pass.
    #[arg(long, default_value_t = 4)]
    pub pass_spp: u32,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Maximum number of path segments, as Mitsuba 3's max_depth (1: emitters seen directly, 2: direct light).
    #[arg(long, default_value_t = 16)]
    pub max_depth: u32,
    /// Paths per camera sample: each camera ray's first hit is shaded by N paths (N light
    /// samples and N BSDF samples there, each path continued), so that one camera ray, its
    /// traversal and its surface evaluation serve N paths. The lighting noise is that of N times
    /// the samples, for less time (at 4, 1.2-1.4x less than 4x the samples on the refs scenes;
    /// BENCHMARKS.md); --spp still counts camera samples (see --uniform-split for edge pixels).
    #[arg(long, default_value_t = 4, value_name = "N")]
    pub split: u32,
    /// Split every pixel alike. By default a pixel whose corners see different things (a
    /// silhouette against the background, another material, a crease, a texture edge, or on a
    /// polished metal or clear glass mirror directions further apart than its glossy lobe) takes N
    /// camera samples of one path per sample instead of one camera sample of N paths: there the
    /// camera samples carry the noise (BENCHMARKS.md, sessions 11 and 14).
    #[arg(long)]
    pub uniform_split: bool,
    /// Paths per camera sample at the first surface past polished metal or clear glass: a
    /// path that reaches a rougher surface through sharp lobes only (GGX alpha below 0.1, as
    /// --photons counts them) splits there into N paths, or N/--split where the camera's hit
    /// already split, so that the ground seen in a mirror is lit by as many paths as the ground
    /// seen directly. Its light noise (a caustic seen in a mirror) is what the camera samples
    /// of a mirror's edge pixels cannot cut. Default: the --split count; 1 turns it off
    /// (BENCHMARKS.md, session 19).
    #[arg(long, value_name = "N")]
    pub fork: Option<u32>,
    /// Photons per pixel and sample for caustics traced from the light; 0 leaves them to the
    /// path tracer. Environment light that a sharp glossy lobe (GGX alpha below 0.1: polished
    /// metal, glossy plastic) reflects onto a rougher surface the camera sees is traced from
    /// the light, and the path tracer leaves those paths out: the sun's reflection of a glossy
    /// object on the ground arrives as a smooth caustic instead of rare fireflies. At most 64.
    /// A pilot aims the photons at the glossy objects the camera's rougher surfaces see, and
    /// traces none where under 3% of its photons reach the camera (BENCHMARKS.md, session 15).
    #[arg(long, default_value_t = crate::integrator::caustics::PHOTONS_PER_PIXEL, value_name = "N")]
    pub photons: f32,
    /// Estimator. The default, mis-normal, is MIS whose environment distribution leaves the texels
    /// dimmer than the mean to BSDF sampling (MIS compensation, as pbrt-v4 does) and, at a surface
    /// that only reflects, weights the rest by the cosine to the surface normal (on smooth metals,
    /// for most samples, by cos^16 around the mirror direction; one distribution per bin of
    /// directions, with 5% of samples from the whole sphere); mis-comp is the compensation alone,
    /// mis the plain power distribution.
    /// BENCHMARKS.md has the relative MSE of each.
    #[arg(long, value_enum, default_value_t = Strategy::MisNormal)]
    pub strategy: Strategy,
    /// How light sampling chooses between the environment and the area lights.
    #[arg(long, value_enum, default_value_t = LightSelect::Power)]
    pub light_select: LightSelect,
    /// Random numbers: Owen-scrambled Sobol for the 2D dimensions, or independent random.
    #[arg(long, value_enum, default_value_t = crate::sampling::sobol::SamplerKind::Sobol)]
    pub sampler: crate::sampling::sobol::SamplerKind,
    /// Worker threads [default: all cores].
    #[arg(long)]
    pub threads: Option<usize>,
    /// Exposure in stops (PNG output).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Tonemap (PNG output).
    #[arg(long, value_enum, default_value_t = Tonemap::KhronosNeutral)]
    pub tonemap: Tonemap,
    /// Continue an interrupted render from its checkpoint (OUT.ckpt) up to --spp; the result
    /// is bit-identical to an uninterrupted render. The other settings must be the same.
    #[arg(long, value_name = "CHECKPOINT")]
    pub resume: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: LimitArgs,
}

fn parse_vec3(s: &str, what: &str) -> Result<Vec3> {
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
    limits: &crate::image::Limits,
    scene_limits: crate::scene::gltf_import::SceneLimits,
) -> Result<(crate::scene::Scene, crate::probe::CubeMap)> {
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
    scene: &crate::scene::Scene,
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
                format!(
                    "--camera {c}: the scene has {} camera(s): {}",
                    scene.cameras.len(),
                    scene.cameras.iter().map(|k| k.name.as_str()).collect::<Vec<_>>().join(", ")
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
        if !(f > 0.0 && f < 180.0) {
            bail!("--fov must be between 0 and 180 degrees");
        }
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
    let (w, h) = parse_size(&a.size)?;
    if a.spp == 0 {
        bail!("--spp must be at least 1");
    }
    if a.max_depth == 0 {
        bail!("--max-depth must be at least 1");
    }
    if !(1..=MAX_SPLIT).contains(&a.split) {
        bail!("--split must be 1 to {MAX_SPLIT}, not {}", a.split);
    }
    let fork = a.fork.unwrap_or(a.split);
    if !(1..=MAX_SPLIT).contains(&fork) {
        bail!("--fork must be 1 to {MAX_SPLIT}, not {fork}");
    }
    if !(0.0..=MAX_PHOTONS).contains(&a.photons) {
        bail!("--photons must be 0 to {MAX_PHOTONS} per pixel and sample, not {}", a.photons);
    }
    let limits = a.limits.limits();
    let background = match a.background.as_str() {
        "probe" => Background::Probe,
        "black" => Background::Color(Vec3::ZERO),
        s => Background::Color(parse_vec3(s, "--background").context("--background: probe, black or R,G,B")?),
    };
    let (scene, cube) = a.input.load(&limits, a.limits.scene_limits())?;
    let env_opts = EnvLightOptions {
        compensated: matches!(a.strategy, Strategy::MisComp | Strategy::MisNormal),
        normal_bins: a.strategy == Strategy::MisNormal,
        // Inverse CDFs rather than alias tables: the alias method scrambles which random numbers
        // go to which texel, so Sobol points lose their stratification over directions. The CDF
        // had 0.72x (Lambert sphere) and 0.91x (rough metal) the relMSE of the alias tables with
        // mis-comp at 16 spp, for 1% more instructions (BENCHMARKS.md, session 8), though the
        // alias tables sample twice as fast on their own (benches/probe.rs).
        alias: false,
        rotate_y_deg: a.input.rotate_y,
        intensity: a.input.probe_intensity,
    };
    let env = EnvLight::from_shared(std::sync::Arc::new(cube), env_opts);
    let cam = a.input.camera(&scene, w as f32 / h as f32)?;
    let ntris = scene.mesh.len();
    let t0 = std::time::Instant::now();
    let mut world = build_world(scene, env, a.light_select, background);
    let build = t0.elapsed();
    // The caustics' pilot is part of the render, as the edge mask is: its time counts there,
    // and it runs on the render's threads (`--threads`).
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.threads.unwrap_or(0)).build().context("thread pool")?;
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
    crate::image::atomic::check_parent(&a.output)?;
    // Everything that changes the image: a checkpoint only resumes the same render.
    let mut key = serde_json::json!({
        "scene": a.input.scene.as_ref().map(|p| p.display().to_string()), "probe": a.input.probe.as_ref().map(|p| p.display().to_string()),
        "probe_mapping": format!("{:?}", a.input.probe_mapping), "rotate_y": a.input.rotate_y, "probe_intensity": a.input.probe_intensity,
        "background": a.background, "camera": [&a.input.camera, &a.input.eye, &a.input.target], "fov": a.input.fov, "size": [w, h], "seed": a.seed,
        "max_depth": a.max_depth, "strategy": a.strategy.name(), "light_select": format!("{:?}", a.light_select),
        "sampler": format!("{:?}", a.sampler),
    });
    if a.split != 1 {
        // Only when set, so that checkpoints from before the flag still resume.
        key["split"] = a.split.into();
        // Edge pixels take camera samples instead of paths since session 11: a checkpoint of
        // a split render from before resumes only with --uniform-split.
        if !a.uniform_split {
            key["split_edges"] = true.into();
        }
    }
    // What the same settings render changes between versions of relight (session 14: edge
    // pixels on mirrors, the light choice's π; session 15: caustics from the light); a
    // checkpoint resumes only in the relight that made it, or one that renders the same.
    key["estimator"] = crate::integrator::ESTIMATOR_VERSION.into();
    key["photons"] = a.photons.into();
    key["fork"] = fork.into();
    let key = key.to_string();
    let film = match &a.resume {
        Some(p) => {
            let (film, k) = crate::render::checkpoint::load(p)?;
            if k != key {
                bail!("{}: the checkpoint was made with other settings, or by a relight that renders them differently; resume with the same scene, probe and flags as the interrupted render, and the same relight (it has {k})", p.display());
            }
            note!("resuming {} at {} spp", p.display(), film.spp);
            film
        }
        None => crate::render::Film::new(w, h),
    };
    let stop: crate::render::StopFlag = Default::default();
    {
        let stop = stop.clone();
        if let Err(e) = ctrlc::set_handler(move || stop.store(true, std::sync::atomic::Ordering::SeqCst)) {
            note!("warning: cannot catch Ctrl-C ({e}); an interrupted render will not be saved");
        }
    }
    let res = pool.install(|| crate::render::render_from(&world, &cam, &ropts, film, Some(&stop)));
    write_image(
        &a.output,
        &res.image,
        &WriteOptions { exposure: a.exposure, tonemap: a.tonemap, ..Default::default() },
    )?;
    let ckpt = PathBuf::from(format!("{}.ckpt", a.output.display()));
    if res.stopped_early {
        crate::render::checkpoint::save(&ckpt, &res.film, &key)?;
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
        world.area.tris.len(),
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
