//! `relight render`.

use super::heading;
use anyhow::{bail, Context, Result};
use glam::Vec3;
use relight::image::io::{decode_image, WriteOptions};
use relight::integrator::{Background, Settings, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::load::probe_from_image;
use relight::probe::{read_probe_source, InputMapping};
use relight::render::aov::Output;
use relight::render::output::{write_output, OutputOptions};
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
    /// What camera rays that miss the scene see: probe, black, transparent or R,G,B.
    ///
    /// The lighting is the probe's either way. transparent leaves those rays black and gives
    /// the image an alpha, the share of each pixel's camera samples that hit the model
    /// (premultiplied in EXR, straight in PNG), to composite over a plate.
    #[arg(long, default_value = "probe", value_name = "WHAT", allow_hyphen_values = true, help_heading = heading::LIGHTING)]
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
    /// Also write pass NAME or NAME=EXPRESSION as an EXR layer (repeatable, comma-separated).
    ///
    /// Data passes: albedo (base colour at the first hit past mirrors and clear glass, as
    /// denoisers take it), normal (world-space shading normal there), position (world-space
    /// first hit), depth (camera-space depth of the first hit; 1e10 where nothing is hit),
    /// alpha (coverage). Light passes, which add up to the beauty: diffuse_direct (LRDE),
    /// diffuse_indirect (L.+RDE), glossy_direct (L(RG|RS)E), glossy_indirect (L.+(RG|RS)E),
    /// transmission (L.*TE), emission (LareaE), environment (LenvE). NAME=EXPRESSION adds a
    /// light-path expression of your own, read from the light to the eye, e.g.
    /// caustic=LS+DE: events E, L (Lenv, Larea, Lpoint), D, G, S (R or T in front for
    /// reflection or transmission; G and S split at GGX roughness 0.32) and '.' for any, with
    /// the operators *, +, ?, | and parentheses. all: every data and light pass. Layers are
    /// named NAME.R/G/B, NAME.X/Y/Z, depth.Z and alpha.A; the beauty is R, G, B, A.
    #[arg(long, value_name = "NAME", help_heading = heading::OUTPUT)]
    pub aov: Vec<String>,
    /// Write OpenEXR samples as half floats (half the size; 11 bits of precision).
    #[arg(long, help_heading = heading::OUTPUT, hide_short_help = true)]
    pub exr_half: bool,
    /// Rewrite the output with the image so far every SECONDS (between passes).
    ///
    /// Each preview replaces the output atomically, with its passes and metadata (an
    /// accumulation file, resumable, for --shard and --region), so a viewer that reloads the
    /// file shows the render converging.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, help_heading = heading::OUTPUT, hide_short_help = true)]
    pub preview_every: Option<f64>,
    /// Show the render as it converges in the tev HDR viewer at HOST[:PORT] (default port 14158).
    ///
    /// Start tev first; relight connects before loading anything and sends the image with its
    /// passes after each pass (at most twice a second) and at the end, over tev's TCP protocol.
    #[arg(long, value_name = "HOST[:PORT]", help_heading = heading::OUTPUT, hide_short_help = true)]
    pub tev: Option<String>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub display: super::DisplayArgs,
    /// Continue an interrupted render from its checkpoint (OUT.ckpt, or the .rla) up to --spp.
    ///
    /// The result is bit-identical to an uninterrupted render. The other settings must be
    /// the same. `--resume auto` continues from this command's own checkpoint when there is
    /// one and starts afresh otherwise, for scheduler tasks that may run again after a
    /// preemption (a file named auto: give ./auto).
    #[arg(long, value_name = "CHECKPOINT|auto", help_heading = heading::OUTPUT)]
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
    /// Render task K of M (e.g. 3/8): a disjoint share of every pixel's samples.
    ///
    /// Shard K takes samples K·N/M to (K+1)·N/M of each pixel (N: --spp). Write it as an
    /// accumulation file (-o NAME.rla); `relight merge` puts the M files together into the
    /// image a single render gives, bit for bit.
    #[arg(long, value_name = "K/M", help_heading = heading::TASKS)]
    pub shard: Option<String>,
    /// Render only the pixels [X0, X1) × [Y0, Y1) (as pbrt's --pixelbounds).
    ///
    /// Written as an accumulation file (-o NAME.rla) holding that tile alone; `relight merge`
    /// assembles tiles (each possibly in shards) into the full image. For images too large
    /// for one machine's memory.
    #[arg(long, value_name = "X0,Y0,X1,Y1", help_heading = heading::TASKS, hide_short_help = true)]
    pub region: Option<String>,
    /// Render frames A to B, inclusive (e.g. 1..120); -o must hold #### for the number.
    ///
    /// The runs of # in the output name become the frame number, padded with zeros to their
    /// length (out_####.png: out_0001.png). The scene is loaded once for all the frames.
    #[arg(long, value_name = "A..B", help_heading = heading::TASKS, conflicts_with = "frame")]
    pub frames: Option<String>,
    /// Render frame K alone (a job array's task number), as --frames would render it.
    #[arg(long, value_name = "K", allow_negative_numbers = true, help_heading = heading::TASKS, hide_short_help = true)]
    pub frame: Option<u32>,
    /// Turn the probe by DEG degrees about +Y per frame: frame K has --rotate-y + K·DEG.
    #[arg(long, value_name = "DEG", allow_negative_numbers = true, help_heading = heading::TASKS)]
    pub turntable: Option<f32>,
    /// With --turntable, orbit the camera instead, about the vertical axis through the model's centre.
    ///
    /// The probe then stays put: frame K sees the model and its lighting from K·DEG degrees
    /// further round (counter-clockwise seen from above).
    #[arg(long, requires = "turntable", help_heading = heading::TASKS, hide_short_help = true)]
    pub turntable_camera: bool,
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
    pub(crate) fn check(&self, limits: &relight::image::Limits) -> Result<Checked> {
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
        if let Some(t) = self.preview_every {
            super::check_range("--preview-every", t, 0.1, MAX_TIME_LIMIT)?;
        }
        let background = parse_background(&self.background)?;
        let passes = relight::render::aov::parse_passes(&self.aov)?;
        let light = relight::render::aov::LightSet::new(&passes.light)?;
        let layout = relight::render::aov::Layout::new(&passes.data, self.background == "transparent")
            .with_light(light.lpes.len());
        let tasks = self.tasks(size)?;
        self.check_outputs(&tasks, layout)?;
        check_film_memory((tasks.region.width(), tasks.region.height()), layout, limits)?;
        Ok(Checked { size, background, tasks, passes, layout, light })
    }

    /// The shard, region and frames asked for, checked against each other.
    fn tasks(&self, size: (usize, usize)) -> Result<super::tasks::Tasks> {
        use super::tasks::*;
        let shard = match &self.shard {
            Some(s) => parse_shard(s, self.spp)?,
            None => relight::render::checkpoint::Shard::WHOLE,
        };
        let region = match &self.region {
            Some(r) => parse_region(r, size)?,
            None => relight::render::Region::full(size.0, size.1),
        };
        let accumulate = is_accumulation(&self.output);
        if !accumulate && (self.shard.is_some() || self.region.is_some()) {
            bail!(
                "--shard and --region write an accumulation file for `relight merge`: give -o NAME.{ACCUMULATION_EXT}, not {}",
                self.output.display()
            );
        }
        let asked = parse_frames(self.frames.as_deref(), self.frame)?;
        let frames = asked.clone().unwrap_or(0..=0);
        let many = frames.start() != frames.end();
        if many && !has_frame_number(&self.output) {
            bail!("--frames renders several frames: put #### in the output name for the frame number (e.g. -o out_####.png)");
        }
        if many && self.turntable.is_none() {
            bail!("--frames needs --turntable DEG: without it every frame would be the same image");
        }
        if many && self.resume.is_some() && !self.resume_auto() {
            bail!("--resume continues one frame: give --frame K with it, or --resume auto");
        }
        if let Some(t) = self.turntable {
            super::check_range("--turntable", t as f64, -360.0, 360.0)?;
        }
        Ok(Tasks { shard, region, frames, numbered: asked.is_some(), accumulate })
    }

    /// The output of every frame can be written, and is none of the inputs (an accumulation
    /// file may be its own checkpoint: `--resume part.rla -o part.rla`).
    fn check_outputs(&self, tasks: &super::tasks::Tasks, layout: relight::render::aov::Layout) -> Result<()> {
        let (first, last) = (self.output_of(tasks, *tasks.frames.start()), self.output_of(tasks, *tasks.frames.end()));
        for out in [&first, &last] {
            if tasks.accumulate {
                if out.is_dir() {
                    bail!("{}: is a folder; give a file name for the output", out.display());
                }
                relight::image::atomic::check_writable(out)?;
            } else {
                relight::image::io::check_output(out)?;
                relight::render::output::check_format(out, layout)?;
            }
        }
        let own_part = |r: &PathBuf| tasks.accumulate && r == &first;
        let resume = self.resume.as_ref().filter(|r| !(self.resume_auto() || own_part(r)));
        let inputs: Vec<&Path> =
            [&self.input.scene, &self.input.probe].into_iter().flatten().chain(resume).map(|p| p.as_path()).collect();
        for k in tasks.frames.clone() {
            relight::image::io::check_not_input(&self.output_of(tasks, k), &inputs)?;
        }
        Ok(())
    }

    /// Whether `--resume auto` was given.
    fn resume_auto(&self) -> bool {
        self.resume.as_deref() == Some(Path::new("auto"))
    }

    /// The checkpoint to resume the frame written to `output` from: the one `--resume` names,
    /// or with `--resume auto` the frame's own (`OUTPUT.ckpt`, or the `.rla` itself) if it
    /// exists.
    fn resume_of(&self, tasks: &super::tasks::Tasks, output: &Path) -> Option<PathBuf> {
        if !self.resume_auto() {
            return self.resume.clone();
        }
        let own = if tasks.accumulate { output.to_path_buf() } else { checkpoint_of(output) };
        own.is_file().then_some(own)
    }

    /// The output file of frame `k`.
    fn output_of(&self, tasks: &super::tasks::Tasks, k: u32) -> PathBuf {
        if tasks.numbered {
            super::tasks::frame_path(&self.output, k)
        } else {
            self.output.clone()
        }
    }
}

/// What [`RenderArgs::check`] parsed.
pub(crate) struct Checked {
    size: (usize, usize),
    background: Background,
    tasks: super::tasks::Tasks,
    passes: relight::render::aov::Requested,
    layout: relight::render::aov::Layout,
    light: relight::render::aov::LightSet,
}

/// Bytes per pixel the film and its outputs take besides each layer's sums: the edge mask and
/// per-pixel counts (8).
const FILM_BYTES_PER_PIXEL: u64 = 8;

/// Charges the film to the memory budget (`--max-memory`), before the scene is loaded: per
/// pixel, each layer's fixed-point sums (48) and their copy from before the pass in flight
/// (48, kept so that an interrupted pass can be dropped), the outputs twice (the means and the
/// written copy) and [`FILM_BYTES_PER_PIXEL`].
pub(crate) fn check_film_memory(
    size: (usize, usize),
    layout: relight::render::aov::Layout,
    limits: &relight::image::Limits,
) -> Result<()> {
    let per_pixel =
        96 * layout.stride() as u64 + 2 * relight::render::aov::Output::bytes_per_pixel(layout) + FILM_BYTES_PER_PIXEL;
    let need = (size.0 as u64).saturating_mul(size.1 as u64).saturating_mul(per_pixel);
    let what = format!("the {}x{} film", size.0, size.1);
    limits.budget.charge(Path::new("--size"), &what, need)?;
    Ok(())
}

/// The longest `--time-limit`, in seconds (a year).
const MAX_TIME_LIMIT: f64 = 365.0 * 86400.0;

fn parse_background(s: &str) -> Result<Background> {
    Ok(match s {
        "probe" => Background::Probe,
        "black" | "transparent" => Background::Color(Vec3::ZERO),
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
    if src.image.pixels.iter().all(|p| *p == Vec3::ZERO) {
        note!("warning: {}: the probe is black everywhere: it lights nothing", src.path.display());
    }
    src.charge_light(None, &limits.budget)?;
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
    let limits = a.limits.limits();
    let checked = a.check(&limits)?;
    let tev = a.tev.as_deref().map(relight::render::tev::Tev::connect).transpose()?;
    let (w, h) = checked.size;
    let pool = super::thread_pool(a.threads)?;
    let (scene, cube) = a.input.load(&limits, &a.scene_limits)?;
    let env_opts = EnvLightOptions {
        rotate_y_deg: a.input.rotate_y,
        intensity: a.input.probe_intensity,
        ..a.strategy.env_light_options()
    };
    let env = EnvLight::from_shared(std::sync::Arc::new(cube), env_opts);
    let cam = a.input.camera(&scene, w as f32 / h as f32)?;
    let center = scene.bounds().map_or(Vec3::ZERO, |(lo, hi)| 0.5 * (lo + hi));
    let ntris = scene.mesh.len();
    let t0 = std::time::Instant::now();
    let mut world = World::build(scene, env, a.light_select, checked.background);
    let build = t0.elapsed();
    let stop: relight::render::StopFlag = Default::default();
    {
        let stop = stop.clone();
        if let Err(e) = ctrlc::set_handler(move || stop.store(true, std::sync::atomic::Ordering::SeqCst)) {
            note!("warning: cannot catch Ctrl-C ({e}); an interrupted render will not be saved");
        }
    }
    let tev = std::sync::Mutex::new(tev);
    let job = Job { a: &a, checked: &checked, pool: &pool, stop: &stop, ntris, build, tev };
    for k in checked.tasks.frames.clone() {
        let frame = Frame::new(&a, &checked.tasks, k, &cam, center);
        world.set_env_rotation(frame.rotate_y);
        job.render_frame(&mut world, &frame)?;
    }
    Ok(())
}

/// One frame: its view, probe rotation and output file.
struct Frame {
    cam: Camera,
    rotate_y: f32,
    orbit: f32,
    output: PathBuf,
    /// The checkpoint it continues, if any.
    resume: Option<PathBuf>,
}

/// The checkpoint an interrupted render of the image `output` leaves.
fn checkpoint_of(output: &Path) -> PathBuf {
    PathBuf::from(format!("{}.ckpt", output.display()))
}

impl Frame {
    /// Frame `k`: the probe turned by `k · --turntable` past `--rotate-y`, or with
    /// `--turntable-camera` the camera orbited by as much about the model's centre.
    fn new(a: &RenderArgs, tasks: &super::tasks::Tasks, k: u32, cam: &Camera, center: Vec3) -> Frame {
        let turn = a.turntable.map_or(0.0, |t| (k as f64 * t as f64).rem_euclid(360.0) as f32);
        let (rotate_y, orbit) =
            if a.turntable_camera { (a.input.rotate_y, turn) } else { (a.input.rotate_y + turn, 0.0) };
        let cam = if orbit != 0.0 { cam.orbit_y(center, orbit) } else { cam.clone() };
        let output = a.output_of(tasks, k);
        Frame { cam, rotate_y, orbit, resume: a.resume_of(tasks, &output), output }
    }
}

/// How often the image is sent to tev at most: a pass of a small image can take milliseconds.
const TEV_INTERVAL: std::time::Duration = std::time::Duration::from_millis(500);

/// When the preview was last written and sent.
struct Preview {
    /// `--preview-every`; `None` after a preview failed.
    every: Option<std::time::Duration>,
    start: std::time::Instant,
    last_file: std::time::Instant,
    last_tev: std::time::Instant,
}

impl Preview {
    fn new(every: Option<f64>) -> Preview {
        let now = std::time::Instant::now();
        Preview { every: every.map(std::time::Duration::from_secs_f64), start: now, last_file: now, last_tev: now }
    }
}

/// What every frame of a run shares.
struct Job<'a> {
    a: &'a RenderArgs,
    checked: &'a Checked,
    pool: &'a rayon::ThreadPool,
    stop: &'a relight::render::StopFlag,
    ntris: usize,
    build: std::time::Duration,
    /// The tev viewer the image goes to (`--tev`).
    tev: std::sync::Mutex<Option<relight::render::tev::Tev>>,
}

impl Job<'_> {
    /// Renders one frame and writes its output: the image (and a checkpoint if stopped early),
    /// or the accumulation file.
    fn render_frame(&self, world: &mut World, frame: &Frame) -> Result<()> {
        let (a, tasks) = (self.a, &self.checked.tasks);
        let (w, h) = self.checked.size;
        // The caustics' pilot is part of the render, as the edge mask is: its time counts
        // there, and it runs on the render's threads (`--threads`).
        let t1 = std::time::Instant::now();
        if a.photons > 0.0 {
            self.pool.install(|| world.aim_caustics(&frame.cam, w, h, a.seed));
        }
        let pilot = t1.elapsed();
        let share = tasks.shard.share(a.spp);
        let ropts = render_options(a, (w, h), share.len() as u32);
        let key = render_key(a, frame, (w, h), &self.checked.passes);
        let film = self.starting_film(frame, &key, share.start)?;
        // Said once the handler is in place and the scene is ready: from here a signal saves
        // what is done (scripts and tests wait for this line).
        note!(
            "rendering {} ({}×{}, {} spp): Ctrl-C or SIGTERM saves the passes done",
            frame.output.display(),
            tasks.region.width(),
            tasks.region.height(),
            ropts.spp
        );
        let mut preview = Preview::new(a.preview_every);
        let mut after_pass = |film: &relight::render::Film| self.preview(frame, film, &key, &mut preview);
        let res = self.pool.install(|| {
            relight::render::render_observed(world, &frame.cam, &ropts, film, Some(self.stop), &mut after_pass)
        });
        self.send_to_tev(frame, &res.film);
        if res.spp == 0 {
            // Stopped within the first pass: no whole pass to save.
            return Err(
                super::Interrupted("interrupted before the first pass ended: nothing was written".into()).into()
            );
        }
        let saved = self.write_outputs(frame, &res, &key)?;
        self.summary(world, frame, &res, pilot);
        let Some(resume) = saved else { return Ok(()) };
        let msg = format!(
            "saved {} of {} spp to {}; continue with the same command plus --resume {}",
            res.spp,
            share.len(),
            frame.output.display(),
            resume.display()
        );
        if self.stop.load(std::sync::atomic::Ordering::SeqCst) {
            return Err(super::Interrupted(msg).into());
        }
        note!("time limit reached: {msg}");
        Ok(())
    }

    /// An empty film of the task's region and share, or the checkpoint `--resume` names,
    /// checked against the render.
    fn starting_film(&self, frame: &Frame, key: &str, first_sample: u32) -> Result<relight::render::Film> {
        let (a, tasks) = (self.a, &self.checked.tasks);
        let (w, h) = self.checked.size;
        let empty = relight::render::Film::of_region(w, h, tasks.region, first_sample)
            .with_passes(self.checked.layout, self.checked.light.clone());
        let Some(p) = &frame.resume else { return Ok(empty) };
        let acc = relight::render::checkpoint::load(p)?;
        if acc.key != key {
            bail!("{}: the checkpoint was made with other settings, or by a relight that renders them differently; resume with the same scene, probe and flags as the interrupted render, and the same relight (it has {})", p.display(), acc.key);
        }
        relight::render::checkpoint::check_resume(&acc, p, &empty, tasks.shard, a.spp)?;
        note!("resuming {} at {} spp", p.display(), acc.film.spp);
        Ok(acc.film)
    }

    /// Writes the frame's output; returns the file to resume from when the render stopped
    /// early.
    fn write_outputs(&self, frame: &Frame, res: &relight::render::RenderResult, key: &str) -> Result<Option<PathBuf>> {
        let tasks = &self.checked.tasks;
        self.write_film(frame, &res.film, key, Some(res.time))?;
        if tasks.accumulate {
            // The accumulation file is its own checkpoint.
            return Ok(res.stopped_early.then(|| frame.output.clone()));
        }
        let ckpt = checkpoint_of(&frame.output);
        if res.stopped_early {
            relight::render::checkpoint::save(&ckpt, &self.accumulation(&res.film, key))?;
            return Ok(Some(ckpt));
        }
        if frame.resume.as_deref() == Some(ckpt.as_path()) {
            let _ = std::fs::remove_file(&ckpt);
        }
        Ok(None)
    }

    /// After a pass: rewrites the output if `--preview-every` says it is time, and sends the
    /// image to tev at most every [`TEV_INTERVAL`]. A preview that cannot be written or sent
    /// is a warning, and the render goes on without it.
    fn preview(&self, frame: &Frame, film: &relight::render::Film, key: &str, state: &mut Preview) {
        if state.every.is_some_and(|e| state.last_file.elapsed() >= e) {
            if let Err(e) = self.write_film(frame, film, key, Some(state.start.elapsed())) {
                note!("warning: the preview could not be written ({e:#}); rendering on without previews");
                state.every = None;
            }
            state.last_file = std::time::Instant::now();
        }
        if state.last_tev.elapsed() >= TEV_INTERVAL {
            self.send_to_tev(frame, film);
            state.last_tev = std::time::Instant::now();
        }
    }

    /// Sends `film`'s image and passes to tev, if connected; a failure is a warning and ends
    /// the connection.
    fn send_to_tev(&self, frame: &Frame, film: &relight::render::Film) {
        let Ok(mut guard) = self.tev.lock() else { return };
        let Some(tev) = guard.as_mut() else { return };
        if film.spp == 0 {
            return;
        }
        let list = relight::render::output::channels(&Output::of_film(film));
        let chans: Vec<(&str, &[f32])> = list.iter().map(|(n, d)| (n.as_str(), d.as_slice())).collect();
        let size = (film.region.width(), film.region.height());
        if let Err(e) = tev.send(&frame.output.display().to_string(), size, &chans) {
            note!("warning: tev stopped taking the image ({e}); rendering on without it");
            *guard = None;
        }
    }

    /// The film with what it is part of, as an accumulation file holds it.
    fn accumulation(&self, film: &relight::render::Film, key: &str) -> relight::render::checkpoint::Accumulation {
        relight::render::checkpoint::Accumulation {
            film: film.clone(),
            key: key.to_string(),
            shard: self.checked.tasks.shard,
            spp_total: self.a.spp,
        }
    }

    /// Writes `film` to the frame's output, atomically: the image with its passes and
    /// metadata, or the accumulation file. `time`: the render time so far, for the metadata.
    fn write_film(
        &self,
        frame: &Frame,
        film: &relight::render::Film,
        key: &str,
        time: Option<std::time::Duration>,
    ) -> Result<()> {
        if self.checked.tasks.accumulate {
            return Ok(relight::render::checkpoint::save(&frame.output, &self.accumulation(film, key))?);
        }
        let a = self.a;
        let mut metadata = super::metadata(key, film.spp as u64, time);
        metadata.extend(camera_metadata(&frame.cam));
        let opts = OutputOptions {
            write: WriteOptions { exposure: a.display.exposure, tonemap: a.display.tonemap, ..Default::default() },
            half: a.exr_half,
            metadata,
        };
        Ok(write_output(&frame.output, &Output::of_film(film), &opts)?)
    }

    /// The line that says what was written and how fast.
    fn summary(&self, world: &World, frame: &Frame, res: &relight::render::RenderResult, pilot: std::time::Duration) {
        let (a, tasks) = (self.a, &self.checked.tasks);
        let r = tasks.region;
        let secs = (res.time + pilot).as_secs_f64().max(1e-9);
        let part =
            match (tasks.shard.count, r == relight::render::Region::full(self.checked.size.0, self.checked.size.1)) {
                (1, true) => String::new(),
                (1, false) => format!(", region {r}"),
                (_, full) => {
                    let s = tasks.shard.share(a.spp);
                    let region = if full { String::new() } else { format!(" of region {r}") };
                    format!(", shard {} (samples {}..{}){region}", tasks.shard, s.start, s.end)
                }
            };
        note!(
            "wrote {} ({}×{}{part}, {} spp{}, {} strategy): {} triangles, {} area lights, BVH {:.2} s; render {:.3} s, {:.1} M rays, {:.2} Mrays/s, {:.2} M samples/s",
            frame.output.display(),
            r.width(),
            r.height(),
            res.spp,
            split_summary(a.split, res.edge_pixels, r.area()),
            a.strategy.name(),
            self.ntris,
            world.area_lights().tris.len(),
            self.build.as_secs_f64(),
            secs,
            res.rays as f64 / 1e6,
            res.rays as f64 / secs / 1e6,
            r.area() as f64 * res.spp as f64 / secs / 1e6
        );
        if res.dropped > 0 {
            note!("warning: {} samples with NaN or infinite radiance were dropped", res.dropped);
        }
    }
}

/// The camera a frame was rendered with, as OpenEXR header attributes: its position, view
/// axis and up vector in world space (glTF's: metres, +Y up) and its vertical field of view
/// in degrees (or the orthographic half height, metres), whatever flags or glTF camera chose it.
fn camera_metadata(cam: &Camera) -> Vec<(String, String)> {
    let v = |v: Vec3| format!("{},{},{}", v.x, v.y, v.z);
    let mut out = vec![
        ("relight/camera_eye".to_string(), v(cam.eye)),
        ("relight/camera_forward".to_string(), v(cam.forward)),
        ("relight/camera_up".to_string(), v(cam.up)),
    ];
    match cam.ortho {
        None => out.push(("relight/camera_yfov_degrees".into(), format!("{}", cam.yfov.to_degrees()))),
        Some((_, ymag)) => out.push(("relight/camera_ortho_ymag".into(), format!("{ymag}"))),
    }
    out
}

/// The renderer's options for `a` at `size`, `spp` samples per pixel in the film.
fn render_options(a: &RenderArgs, (w, h): (usize, usize), spp: u32) -> RenderOptions {
    RenderOptions {
        width: w,
        height: h,
        spp,
        spp_per_pass: a.pass_spp,
        time_limit: a.time_limit.map(std::time::Duration::from_secs_f64),
        seed: a.seed,
        settings: Settings {
            strategy: a.strategy,
            max_depth: a.max_depth,
            split: a.split,
            split_edges: !a.uniform_split,
            photons: a.photons,
            fork: a.fork.unwrap_or(a.split),
            ..Settings::default()
        },
        sampler: a.sampler,
        progress: !a.quiet,
    }
}

/// Everything that changes the image of `frame`: a checkpoint resumes, and `relight merge`
/// puts together, only parts of the same key.
fn render_key(a: &RenderArgs, frame: &Frame, size: (usize, usize), passes: &relight::render::aov::Requested) -> String {
    let aovs = passes.key_entries();
    relight::render::checkpoint::RenderKey {
        scene: a.input.scene.as_deref(),
        probe: a.input.probe.as_deref(),
        probe_mapping: a.input.probe_mapping,
        rotate_y: frame.rotate_y,
        orbit_y: frame.orbit,
        probe_intensity: a.input.probe_intensity,
        background: &a.background,
        camera: [a.input.camera.as_deref(), a.input.eye.as_deref(), a.input.target.as_deref()],
        fov: a.input.fov,
        size,
        seed: a.seed,
        max_depth: a.max_depth,
        strategy: a.strategy,
        light_select: a.light_select,
        sampler: a.sampler,
        split: a.split,
        split_edges: !a.uniform_split,
        photons: a.photons,
        fork: a.fork.unwrap_or(a.split),
        aovs: &aovs,
    }
    .to_key_string()
}
