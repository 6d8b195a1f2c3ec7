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

mod compare;
mod convert;
mod info;
mod render;

use clap::{Parser, Subcommand};

/// relight: a CPU path tracer for image-based lighting.
#[derive(Parser, Debug)]
#[command(name = "relight", version, about, long_about = None, propagate_version = true)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a glTF model lit by a light probe (no arguments: the built-in demo).
    Render(render::RenderArgs),
    /// Compare sampling strategies: noise, error, time and convergence against a reference.
    Compare(compare::CompareArgs),
    /// Convert a light probe between mappings and file formats.
    Convert(convert::ConvertArgs),
    /// Print facts about a light probe: size, mapping, range, power, brightest direction.
    Info(info::InfoArgs),
}

/// The scene, probe and camera flags shared by `render` and `compare`.
#[derive(clap::Args, Debug, Clone)]
pub struct SceneArgs {
    /// The glTF model (.gltf or .glb) [default: the built-in demo scene].
    pub scene: Option<std::path::PathBuf>,
    /// The light probe [default: the built-in city probe].
    #[arg(long, value_name = "FILE")]
    pub probe: Option<std::path::PathBuf>,
    /// The probe's mapping (see `relight convert --help`).
    #[arg(long, value_enum, default_value_t = crate::probe::InputMapping::Auto)]
    pub probe_mapping: crate::probe::InputMapping,
    /// Rotate the probe about +Y by DEG degrees (counter-clockwise seen from above).
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_negative_numbers = true)]
    pub rotate_y: f32,
    /// Multiply the probe's radiance by X.
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub probe_intensity: f32,
    /// A glTF camera by index or name [default: the first; if none, frame the model].
    #[arg(long, value_name = "INDEX|NAME")]
    pub camera: Option<String>,
    /// Camera position X,Y,Z (overrides the glTF camera).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub eye: Option<String>,
    /// Point looked at X,Y,Z (with --eye; default: the model's centre).
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    pub target: Option<String>,
    /// Vertical field of view in degrees (overrides the camera's).
    #[arg(long, value_name = "DEG")]
    pub fov: Option<f32>,
    /// Allow buffer and texture files outside the model's folder.
    #[arg(long)]
    pub allow_outside_files: bool,
}

impl SceneArgs {
    /// Loads the scene and the probe (the built-in ones by default).
    pub fn load(
        &self,
        limits: &crate::image::Limits,
        scene_limits: crate::scene::gltf_import::SceneLimits,
    ) -> anyhow::Result<(crate::scene::Scene, crate::probe::CubeMap)> {
        render::load_scene_and_probe(
            self.scene.as_deref(),
            self.probe.as_deref(),
            self.probe_mapping,
            self.allow_outside_files,
            limits,
            scene_limits,
        )
    }

    /// The camera these flags choose for `scene` at image aspect `aspect`.
    pub fn camera(&self, scene: &crate::scene::Scene, aspect: f32) -> anyhow::Result<crate::scene::Camera> {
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

/// Limits shared by all subcommands.
#[derive(clap::Args, Debug, Clone)]
pub struct LimitArgs {
    /// Largest image (width × height) any input may claim, checked before allocating
    /// [default: 134217728, or RELIGHT_MAX_PIXELS].
    #[arg(long, value_name = "PIXELS")]
    pub max_pixels: Option<u64>,
    /// Most triangles a scene may have, up to 134217728 (2^27, the BVH's ceiling)
    /// [default: 67108864, or RELIGHT_MAX_TRIANGLES].
    #[arg(long, value_name = "N")]
    pub max_triangles: Option<u64>,
    /// Most memory the scene may need, in MiB, estimated at 110 B per triangle and 72 B per
    /// vertex before it is built [default: 16384, or RELIGHT_MAX_MEMORY_MB].
    #[arg(long, value_name = "MIB")]
    pub max_memory: Option<u64>,
}

impl LimitArgs {
    /// The scene caps in force.
    pub fn scene_limits(&self) -> crate::scene::gltf_import::SceneLimits {
        let mut l = crate::scene::gltf_import::SceneLimits::from_env();
        if let Some(t) = self.max_triangles {
            l.max_triangles = t;
        }
        if let Some(m) = self.max_memory {
            l.max_bytes = m.saturating_mul(1 << 20);
        }
        l
    }

    /// The limits in force.
    pub fn limits(&self) -> crate::image::Limits {
        let mut l = crate::image::Limits::from_env();
        if let Some(m) = self.max_pixels {
            l.max_pixels = m;
        }
        l
    }
}

/// Prints a warning about sanitised values, if any.
pub(crate) fn warn_sanitized(path: &std::path::Path, c: crate::image::SanitizeCounts) {
    if c.total() > 0 {
        note!(
            "warning: {}: replaced {} NaN, {} infinite and {} negative channel values by 0",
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
pub fn run() -> i32 {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(a) => render::run(a),
        Command::Compare(a) => compare::run(a),
        Command::Convert(a) => convert::run(a),
        Command::Info(a) => info::run(a),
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
