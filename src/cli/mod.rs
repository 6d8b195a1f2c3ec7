//! The command line: clap definitions and reporting. Every subcommand calls the library and
//! turns its typed errors into a message on stderr and a non-zero exit code.

/// `println!` that returns the write's error instead of panicking: stdout may be a pipe whose
/// reader has gone (`relight info probe.exr | head -1`), which [`run`] then treats as the end.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($t)*)
    }};
}

/// `eprintln!` that never panics: a message stderr cannot take (a closed pipe) is dropped. The
/// work it reports is done either way, and the exit code still says how it went.
macro_rules! note {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr().lock(), $($t)*);
    }};
}

mod assemble;
mod compare;
mod convert;
mod info;
mod merge;
mod render;
mod tasks;
mod tonemap;

use anyhow::bail;
use clap::{Parser, Subcommand};

/// Help headings that group the options of `render` and `compare`.
pub(crate) mod heading {
    /// The model and the view of it.
    pub const SCENE: &str = "Scene and camera";
    /// The probe and how it lights the scene.
    pub const LIGHTING: &str = "Lighting";
    /// What is written, how many samples, and how it looks.
    pub const OUTPUT: &str = "Output";
    /// Caps on what an input may claim.
    pub const LIMITS: &str = "Limits";
    /// The estimator's knobs: their defaults are what the benchmarks chose.
    pub const ADVANCED: &str = "Advanced sampling";
    /// Cutting a render into tasks, and animation.
    pub const TASKS: &str = "Shards, tiles and frames";
}

/// relight: a CPU path tracer for image-based lighting.
///
/// Lights glTF models with captured light probes (HDR photos of a place), converts probes
/// between mappings and formats, and measures how much noise importance sampling removes.
/// Run `relight render` with no arguments for the built-in demo.
#[derive(Parser, Debug)]
#[command(name = "relight", version, about, propagate_version = true)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands. Each one's help is its arguments struct's doc comment: the first
/// paragraph is the one line `relight -h` lists, the rest shows in `relight VERB --help`.
#[derive(Subcommand, Debug)]
#[allow(missing_docs)]
pub enum Command {
    Render(render::RenderArgs),
    Compare(compare::CompareArgs),
    Convert(convert::ConvertArgs),
    Info(info::InfoArgs),
    Tonemap(tonemap::TonemapArgs),
    Assemble(assemble::AssembleArgs),
    Merge(merge::MergeArgs),
}

/// The scene, probe and camera flags shared by `render` and `compare`.
#[derive(clap::Args, Debug, Clone)]
pub struct SceneArgs {
    /// The glTF model (.gltf or .glb) [default: the built-in demo scene].
    #[arg(value_name = "SCENE", help_heading = heading::SCENE)]
    pub scene: Option<std::path::PathBuf>,
    /// A glTF camera by index or name [default: the first; if none, frame the model].
    #[arg(long, value_name = "INDEX|NAME", help_heading = heading::SCENE)]
    pub camera: Option<String>,
    /// Camera position X,Y,Z, in metres (overrides the glTF camera).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true, help_heading = heading::SCENE)]
    pub eye: Option<String>,
    /// Point looked at X,Y,Z (with --eye) [default: the model's centre].
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true, help_heading = heading::SCENE)]
    pub target: Option<String>,
    /// Vertical field of view in degrees, above 0 and below 180 (overrides the camera's).
    #[arg(long, value_name = "DEG", allow_negative_numbers = true, help_heading = heading::SCENE)]
    pub fov: Option<f32>,
    /// The light probe [default: the built-in city probe].
    #[arg(long, value_name = "FILE", help_heading = heading::LIGHTING)]
    pub probe: Option<std::path::PathBuf>,
    /// The probe's mapping (see `relight convert --help`).
    #[arg(long, value_enum, value_name = "MAPPING", default_value_t = relight::probe::InputMapping::Auto, help_heading = heading::LIGHTING)]
    pub probe_mapping: relight::probe::InputMapping,
    /// Rotate the probe about +Y by DEG degrees (counter-clockwise seen from above).
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_negative_numbers = true, help_heading = heading::LIGHTING)]
    pub rotate_y: f32,
    /// Multiply the probe's radiance by X (0 or more).
    #[arg(long, value_name = "X", default_value_t = 1.0, allow_negative_numbers = true, help_heading = heading::LIGHTING)]
    pub probe_intensity: f32,
}

impl SceneArgs {
    /// Checks the flags that need no file: the camera's numbers and the probe's rotation and
    /// intensity. Called before anything is loaded.
    pub fn check(&self) -> anyhow::Result<()> {
        check_finite("--rotate-y", self.rotate_y as f64)?;
        if !(self.probe_intensity.is_finite() && self.probe_intensity >= 0.0) {
            bail!("--probe-intensity must be a finite number, 0 or more, not {}", self.probe_intensity);
        }
        if let Some(f) = self.fov {
            if !(f > 0.0 && f < 180.0) {
                bail!("--fov must be above 0 and below 180 degrees, not {f}");
            }
        }
        match (&self.eye, &self.target) {
            (Some(e), Some(t)) => {
                let (e, t) = (render::parse_vec3(e, "--eye")?, render::parse_vec3(t, "--target")?);
                if e == t {
                    bail!("--eye and --target are the same point ({e}): the camera would look nowhere");
                }
            }
            (Some(e), None) => {
                render::parse_vec3(e, "--eye")?;
            }
            (None, Some(_)) => bail!("--target needs --eye"),
            (None, None) => {}
        }
        Ok(())
    }

    /// Loads the scene and the probe (the built-in ones by default).
    pub fn load(
        &self,
        limits: &relight::image::Limits,
        scene_limits: &SceneLimitArgs,
    ) -> anyhow::Result<(relight::scene::Scene, relight::probe::CubeMap)> {
        render::load_scene_and_probe(
            self.scene.as_deref(),
            self.probe.as_deref(),
            self.probe_mapping,
            scene_limits.allow_outside_files,
            limits,
            scene_limits.scene_limits(limits),
        )
    }

    /// The camera these flags choose for `scene` at image aspect `aspect`.
    pub fn camera(&self, scene: &relight::scene::Scene, aspect: f32) -> anyhow::Result<relight::scene::Camera> {
        render::choose_camera(
            scene,
            self.camera.as_deref(),
            self.eye.as_deref(),
            self.target.as_deref(),
            self.fov,
            aspect,
        )
    }
}

/// Exposure and tonemap of PNG output, the same in every verb that writes one.
#[derive(clap::Args, Debug, Clone)]
pub struct DisplayArgs {
    /// Exposure in stops for PNG output (EXR, PFM and HDR stay linear).
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_negative_numbers = true, help_heading = heading::OUTPUT)]
    pub exposure: f32,
    /// Tonemap for PNG output.
    #[arg(long, value_enum, default_value_t = relight::image::tonemap::Tonemap::KhronosNeutral, help_heading = heading::OUTPUT)]
    pub tonemap: relight::image::tonemap::Tonemap,
}

impl DisplayArgs {
    /// Checks the exposure.
    pub fn check(&self) -> anyhow::Result<()> {
        check_range("--exposure", self.exposure as f64, -MAX_EV, MAX_EV)
    }
}

/// The largest exposure change in stops any verb accepts (2^64 covers every real range).
pub const MAX_EV: f64 = 64.0;

/// The image size cap shared by every subcommand that reads an image.
#[derive(clap::Args, Debug, Clone)]
pub struct ImageLimitArgs {
    /// Largest image (width × height) any input may claim, checked before allocating
    /// [default: 134217728, or RELIGHT_MAX_PIXELS].
    #[arg(allow_negative_numbers = true, long, value_name = "PIXELS", help_heading = heading::LIMITS, hide_short_help = true)]
    pub max_pixels: Option<u64>,
    /// Most memory the command may take, in MiB [default: 16384, or RELIGHT_MAX_MEMORY_MB].
    ///
    /// Every large allocation is charged to it before it is made, in total: decoded images
    /// (28 B per pixel), textures (32 B per pixel), the scene (110 B per triangle and 72 B per
    /// vertex, estimated from the file's counts), the probe's cube map and light
    /// distributions (60 B per texel) and the film (128 B per pixel). Past it, the command
    /// stops with a message naming what needed the memory.
    #[arg(allow_negative_numbers = true, long, value_name = "MIB", help_heading = heading::LIMITS, hide_short_help = true)]
    pub max_memory: Option<u64>,
}

impl ImageLimitArgs {
    /// The limits in force, with a fresh memory budget for the command.
    pub fn limits(&self) -> relight::image::Limits {
        let mut l = relight::image::Limits::from_env();
        if let Some(m) = self.max_pixels {
            l.max_pixels = m;
        }
        if let Some(m) = self.max_memory {
            l.budget = relight::budget::MemoryBudget::new(m.saturating_mul(1 << 20));
        }
        l
    }
}

/// The scene caps of `render` and `compare`.
#[derive(clap::Args, Debug, Clone)]
pub struct SceneLimitArgs {
    /// Most triangles a scene may have, up to 134217728 (2^27, the BVH's ceiling)
    /// [default: 67108864, or RELIGHT_MAX_TRIANGLES].
    #[arg(allow_negative_numbers = true, long, value_name = "N", help_heading = heading::LIMITS, hide_short_help = true)]
    pub max_triangles: Option<u64>,
    /// Allow buffer and texture files outside the model's folder.
    #[arg(long, help_heading = heading::LIMITS, hide_short_help = true)]
    pub allow_outside_files: bool,
}

impl SceneLimitArgs {
    /// The scene caps in force, with the image limits and memory budget `images`.
    pub fn scene_limits(&self, images: &relight::image::Limits) -> relight::scene::gltf_import::SceneLimits {
        let mut l = relight::scene::gltf_import::SceneLimits::from_env();
        if let Some(t) = self.max_triangles {
            l.max_triangles = t;
        }
        l.images = images.clone();
        l
    }
}

/// Checks that a number given with `flag` is finite.
/// The OpenEXR header attributes of a render whose settings' key is `key` (JSON, from
/// [`relight::render::checkpoint::RenderKey`]): each setting as `relight/NAME` (scene and probe
/// files, seed, strategy, probe rotation and intensity, camera, ...), the relight version, the
/// samples per pixel `spp` and the render time when known.
pub(crate) fn metadata(key: &str, spp: u64, time: Option<std::time::Duration>) -> Vec<(String, String)> {
    let mut out = vec![
        ("relight/version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ("relight/spp".to_string(), spp.to_string()),
    ];
    if let Ok(serde_json::Value::Object(m)) = serde_json::from_str::<serde_json::Value>(key) {
        for (k, v) in m {
            let text = match v {
                serde_json::Value::String(s) => s,
                serde_json::Value::Null => continue,
                v => v.to_string(),
            };
            out.push((format!("relight/{k}"), text));
        }
    }
    if let Some(t) = time {
        out.push(("relight/render_seconds".into(), format!("{:.3}", t.as_secs_f64())));
    }
    out
}

pub(crate) fn check_finite(flag: &str, v: f64) -> anyhow::Result<()> {
    if !v.is_finite() {
        bail!("{flag} must be a finite number, not {v}");
    }
    Ok(())
}

/// Checks that a number given with `flag` is finite and within `lo..=hi`.
pub(crate) fn check_range(flag: &str, v: f64, lo: f64, hi: f64) -> anyhow::Result<()> {
    if !(v.is_finite() && v >= lo && v <= hi) {
        bail!("{flag} must be a number from {lo} to {hi}, not {v}");
    }
    Ok(())
}

/// Checks `--threads` against [`MAX_THREADS`].
fn check_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        if n > MAX_THREADS {
            bail!("--threads must be at most {MAX_THREADS} (0: all cores), not {n}");
        }
    }
    Ok(())
}

/// The worker-thread pool for `--threads` (all cores when `None`).
pub(crate) fn thread_pool(threads: Option<usize>) -> anyhow::Result<rayon::ThreadPool> {
    check_threads(threads)?;
    use anyhow::Context as _;
    rayon::ThreadPoolBuilder::new().num_threads(threads.unwrap_or(0)).build().context("thread pool")
}

/// Most worker threads `--threads` accepts.
pub const MAX_THREADS: usize = 1024;

/// Prints a warning about sanitised values, if any.
pub(crate) fn warn_sanitized(path: &std::path::Path, c: relight::image::SanitizeCounts) {
    if c.total() > 0 {
        note!(
            "warning: {}: replaced {} NaN, {} infinite (or over 1e20) and {} negative channel values by 0",
            path.display(),
            c.nan,
            c.inf,
            c.negative
        );
    }
}

/// A render stopped by SIGINT or SIGTERM after saving its work; exit code [`EXIT_INTERRUPTED`].
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted: {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// True if `e` is, or was caused by, a write to a pipe that has no reader.
fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe))
}

/// Exit code of an interrupted render (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: i32 = 130;

/// Runs the command line; returns the process exit code.
/// Parses a command line (`args` without the program's name) and makes every check that
/// `render` and `convert` make before they read a file, then stops: nothing is loaded,
/// rendered or written (the output checks create and remove a temporary file beside the
/// output). What the command-line fuzz target drives; the other verbs are only parsed.
#[allow(dead_code)]
pub fn check_flags(args: &[String]) -> anyhow::Result<()> {
    let cli = Cli::try_parse_from(std::iter::once("relight").chain(args.iter().map(String::as_str)))?;
    match cli.command {
        Command::Render(a) => {
            a.check(&a.limits.limits())?;
            check_threads(a.threads)
        }
        Command::Convert(a) => a.check(&a.limits.limits()),
        Command::Tonemap(a) => a.display.check(),
        _ => Ok(()),
    }
}

/// Runs the command line of this process.
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => render::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Info(a) => info::run(a),
        Command::Tonemap(a) => tonemap::run(a),
        Command::Assemble(a) => assemble::run(a),
        Command::Merge(a) => merge::run(a),
    };
    match result {
        Ok(()) => 0,
        // The reader of stdout has gone (`| head`): nothing more can be shown, nothing failed.
        Err(e) if is_broken_pipe(&e) => 0,
        Err(e) if e.downcast_ref::<Interrupted>().is_some() => {
            note!("{e}");
            EXIT_INTERRUPTED
        }
        Err(e) => {
            note!("error: {e:#}");
            1
        }
    }
}

#[cfg(test)]
mod tests {
    use super::check_flags;

    /// Hostile flags each fail with their own message before any file is read (what the fuzz
    /// target `cli` explores at random); good ones pass.
    #[test]
    fn flags_are_checked_before_any_file() {
        let dir = std::env::temp_dir();
        let out = dir.join("relight-check-flags.png");
        let o = out.to_str().unwrap_or("o.png");
        for (args, needle) in [
            (vec!["render", "--time-limit", "NaN"], "--time-limit"),
            (vec!["render", "--time-limit", "1e300"], "--time-limit"),
            (vec!["render", "--size", "18446744073709551615x1"], "--size"),
            (vec!["render", "--exposure", "1e308"], "--exposure"),
            (vec!["render", "--rotate-y", "NaN"], "--rotate-y"),
            (vec!["render", "--probe-intensity", "inf"], "--probe-intensity"),
            (vec!["render", "--eye", "1,2,3", "--target", "1,2,3"], "the same point"),
            (vec!["render", "--threads", "100000"], "--threads"),
            (vec!["render", "--size", "16384x8192", "--max-memory", "100"], "film needs"),
            (vec!["convert", "p.hdr", "--to", "cross", "--size", "18446744073709551615"], "--size"),
            (vec!["convert", "p.hdr", "--to", "cross", "--rotate-y", "NaN"], "--rotate-y"),
            (vec!["convert", "p.hdr", "--to", "cross", "--size", "4096", "--max-pixels", "1000"], "--max-pixels"),
        ] {
            let mut v: Vec<String> = args.iter().map(|s| s.to_string()).collect();
            v.extend(["-o".to_string(), o.to_string()]);
            let e = check_flags(&v).expect_err(&format!("{args:?} passed"));
            assert!(format!("{e:#}").contains(needle), "{args:?}: {e:#}");
        }
        check_flags(&["render".into(), "--size".into(), "64x32".into(), "-o".into(), o.into()]).unwrap();
        assert!(!out.exists());
    }
}
