//! `relight assemble`.

use super::heading;
use anyhow::{bail, Context, Result};
use relight::capture::align::{align, Shift};
use relight::capture::ball::{crop_ball, find_ball, merge_views, Circle};
use relight::capture::frames::{exposures, parse_times, read_frame, Frame};
use relight::capture::merge::merge;
use relight::capture::plot::plot_response;
use relight::capture::response::{debevec, robertson, Response, DEFAULT_SMOOTHNESS, LEVELS};
use relight::image::io::{read_image, write_image, WriteOptions};
use relight::image::{Image, Limits};
use relight::probe::load::probe_from_image;
use relight::probe::{CubeMap, InputMapping, Mapping};
use std::path::{Path, PathBuf};

/// Make an HDR light probe from bracketed photographs
///
/// Recovers the camera's response from photos of one view taken at different exposures
/// (Debevec & Malik 1997, or Robertson et al. 1999), merges them into one radiance map, and
/// with --ball crops a photographed mirror ball to a mirror-ball probe, which --to converts
/// to any mapping. Exposure times come from the photos' EXIF (ExposureTime; FNumber and ISO
/// when they differ between frames) unless --times gives them. Radiance is relative: a
/// mid-grey code (128) exposed 1 s is 1.
///
/// Examples:
///   relight assemble ball_*.jpg --ball auto --to latlong -o place.exr
///   relight assemble a.jpg b.jpg c.jpg --times 1/1000,1/125,1/15 -o merged.exr
///   relight assemble ball_*.jpg --save-response camera.json --ball 812,604,377 -o ball.exr
///   relight assemble more_*.jpg --response camera.json --align -o merged.hdr
///   relight assemble --ball-views front.exr,side.exr --ball-angle 90 --to latlong -o place.exr
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct AssembleArgs {
    /// The bracket: JPEG, PNG (8 or 16 bit) or TIFF photos of one view.
    #[arg(value_name = "IMG")]
    pub inputs: Vec<PathBuf>,
    /// Output radiance map (.exr, .hdr or .pfm; with --to faces, the base name).
    #[arg(short, long, value_name = "OUT", help_heading = heading::OUTPUT)]
    pub output: PathBuf,
    /// Exposure times in seconds, one per IMG (wins over EXIF).
    ///
    /// Comma separated, in the order of the IMG arguments; each a number or a fraction, e.g.
    /// 1/1000,1/250,1/60.
    #[arg(long, value_name = "T,T,...", help_heading = RESPONSE)]
    pub times: Option<String>,
    /// Camera response: debevec, robertson, linear, or a saved FILE.
    ///
    /// debevec: Debevec & Malik's least-squares fit (SVD) of the curve at sampled pixels, the
    /// recommended method. robertson: Robertson et al.'s iteration (less robust to noise).
    /// linear: photos developed linearly from RAW. FILE: a curve written by --save-response,
    /// since a camera's curve is recovered once and reused.
    #[arg(long, value_name = "METHOD|FILE", default_value = "debevec", help_heading = RESPONSE)]
    pub response: String,
    /// Smoothness λ of Debevec & Malik's fit (larger: smoother).
    #[arg(long, value_name = "LAMBDA", default_value_t = DEFAULT_SMOOTHNESS, allow_negative_numbers = true, help_heading = RESPONSE)]
    pub smoothness: f64,
    /// Pixels sampled for Debevec & Malik's fit [default: 768/(frames − 1), at least 100].
    ///
    /// One pixel from each of N bins of brightness (the mean code over the frames), the
    /// smoothest of its bin in the middle frame.
    #[arg(long, value_name = "N", allow_negative_numbers = true, help_heading = RESPONSE)]
    pub samples: Option<usize>,
    /// Most rounds of Robertson's iteration (it stops sooner once the curve settles).
    #[arg(long, value_name = "N", default_value_t = 30, allow_negative_numbers = true, help_heading = RESPONSE)]
    pub iterations: usize,
    /// Save the response curve as JSON, with plots beside it.
    ///
    /// FILE.json holds `method` and `g`: three lists (R, G, B) of 256 numbers, the natural log
    /// of the exposure that gives each code value (0 at code 128). The plots are FILE.png and
    /// FILE.svg.
    #[arg(long, value_name = "FILE.json", help_heading = heading::OUTPUT)]
    pub save_response: Option<PathBuf>,
    /// Align hand-held frames to the middle one before merging.
    ///
    /// Median threshold bitmaps (Ward 2003): translation in whole pixels, up to ±63. Each
    /// frame's shift is reported.
    #[arg(long, help_heading = RESPONSE)]
    pub align: bool,
    /// Crop to a mirror ball: `auto` finds it, or its circle CX,CY,R.
    ///
    /// CX,CY,R in pixels from the image's top-left corner. `auto` fits a circle to the
    /// merged image's edges (RANSAC, then least squares) and reports it.
    #[arg(long, value_name = "auto|CX,CY,R", help_heading = BALL)]
    pub ball: Option<String>,
    /// Side of the cropped mirror-ball map in pixels [default: the ball's diameter].
    #[arg(long, value_name = "N", allow_negative_numbers = true, help_heading = BALL)]
    pub ball_size: Option<usize>,
    /// Merge two mirror-ball maps A,B of one place instead of a bracket.
    ///
    /// A and B are mirror-ball maps (as --ball writes them) seen from two sides. Each
    /// direction is weighted by how well each view sees it, (1 − z²)(1 + z)/2 with z its
    /// cosine to the view's camera, which removes the photographer (the ball's centre) and
    /// the smeared rim.
    #[arg(long, value_name = "A,B", help_heading = BALL)]
    pub ball_views: Option<String>,
    /// Degrees view B's camera moved about the vertical from view A's.
    ///
    /// Right-handed about +Y: at 90, A's camera is on +Z and B's on +X, both looking at the
    /// ball.
    #[arg(long, value_name = "DEG", default_value_t = 90.0, allow_negative_numbers = true, help_heading = BALL)]
    pub ball_angle: f32,
    /// Convert the result to this mapping (as `relight convert --to`).
    ///
    /// Without it the result is written as assembled: a mirror ball with --ball or
    /// --ball-views, else the photos' own view.
    #[arg(long, value_enum, value_name = "MAPPING", help_heading = heading::OUTPUT)]
    pub to: Option<Mapping>,
    /// Cube face size for --to [default: keeps the input's texel density].
    #[arg(long, value_name = "N", allow_negative_numbers = true, help_heading = heading::OUTPUT)]
    pub size: Option<usize>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
}

/// Help headings of `assemble`.
const RESPONSE: &str = "Exposure and response";
const BALL: &str = "Mirror ball";

/// Largest side of a cropped ball and largest cube face.
const MAX_SIDE: usize = 16384;

/// How the response is obtained.
enum Method {
    Debevec,
    Robertson,
    Linear,
    File(Response),
}

/// Everything checked before the frames are read.
struct Plan {
    times: Option<Vec<f64>>,
    ball: Option<Option<Circle>>,
    method: Method,
    outputs: Vec<PathBuf>,
}

/// Checks the flags and the outputs; reads a response file.
fn plan(a: &AssembleArgs) -> Result<Plan> {
    let ext = a.output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    if !matches!(ext.as_str(), "exr" | "hdr" | "pfm") {
        bail!("{}: assemble writes a radiance map: .exr, .hdr or .pfm", a.output.display());
    }
    if !(a.smoothness >= 0.0 && a.smoothness.is_finite()) {
        bail!("--smoothness must be a number ≥ 0");
    }
    if a.samples.is_some_and(|n| !(2..=5000).contains(&n)) {
        bail!("--samples must be 2 to 5000");
    }
    if !(1..=1000).contains(&a.iterations) {
        bail!("--iterations must be 1 to 1000");
    }
    for (flag, v) in [("--ball-size", a.ball_size), ("--size", a.size)] {
        if v.is_some_and(|n| !(1..=MAX_SIDE).contains(&n)) {
            bail!("{flag} must be 1 to {MAX_SIDE}");
        }
    }
    super::check_finite("--ball-angle", a.ball_angle as f64)?;
    if a.ball_views.is_some() && (!a.inputs.is_empty() || a.ball.is_some()) {
        bail!("--ball-views merges two mirror-ball maps: give no bracket and no --ball with it");
    }
    if a.ball_views.is_none() && a.inputs.is_empty() {
        bail!("give the bracket's photos (IMG...), or --ball-views A,B");
    }
    let outputs = match a.to {
        Some(Mapping::Faces) => relight::probe::layout::face_paths(&a.output).to_vec(),
        _ => vec![a.output.clone()],
    };
    let mut inputs: Vec<&Path> = a.inputs.iter().map(PathBuf::as_path).collect();
    let views: Vec<PathBuf> = a.ball_views.iter().flat_map(|v| v.split(',').map(|s| PathBuf::from(s.trim()))).collect();
    inputs.extend(views.iter().map(PathBuf::as_path));
    for o in &outputs {
        relight::image::io::check_output(o)?;
        relight::image::io::check_not_input(o, &inputs)?;
    }
    if let Some(p) = &a.save_response {
        for q in [p.clone(), p.with_extension("png"), p.with_extension("svg")] {
            relight::image::atomic::check_writable(&q)?;
        }
    }
    let times = a.times.as_deref().map(parse_times).transpose()?;
    let ball = match a.ball.as_deref() {
        None => None,
        Some("auto") => Some(None),
        Some(s) => Some(Some(Circle::parse(s)?)),
    };
    let method = match a.response.as_str() {
        "debevec" => Method::Debevec,
        "robertson" => Method::Robertson,
        "linear" => Method::Linear,
        f => Method::File(Response::load(Path::new(f)).context("--response")?),
    };
    Ok(Plan { times, ball, method, outputs })
}

/// Runs `relight assemble`.
pub fn run(a: AssembleArgs) -> Result<()> {
    let plan = plan(&a)?;
    let limits = a.limits.limits();
    if let Some(views) = &a.ball_views {
        return run_views(&a, views, &limits);
    }
    let frames = a.inputs.iter().map(|p| read_frame(p, &limits)).collect::<relight::Result<Vec<Frame>>>()?;
    let times = exposures(&frames, plan.times.as_deref())?;
    if let Some(Some(c)) = &plan.ball {
        c.check_inside(&frames[0].path, frames[0].width, frames[0].height)?;
    }
    relight::capture::frames::check_exposed(&frames)?;
    let response = recover(&a, &plan.method, &frames, &times)?;
    let shifts = if a.align { aligned(&frames) } else { vec![Shift::default(); frames.len()] };
    let (img, stats) = merge(&frames, &times, &response, &shifts);
    let n = img.pixels.len() as f64;
    for (count, what) in [(stats.saturated, "saturated"), (stats.black, "black")] {
        if count > 0 {
            note!("warning: {count} pixels ({:.2}%) are {what} in every frame: their radiance is an estimate from the nearest exposure", 100.0 * count as f64 / n);
        }
    }
    let (img, mapping) = match plan.ball {
        None => (img, InputMapping::Auto),
        Some(given) => {
            let c = match given {
                Some(c) => c,
                None => find_ball(&img, &frames[0].path)?,
            };
            note!("mirror ball at ({:.2}, {:.2}), radius {:.2} pixels", c.cx, c.cy, c.r);
            let side = a.ball_size.unwrap_or(((2.0 * c.r).round() as usize).clamp(1, MAX_SIDE));
            (crop_ball(&img, &c, side), InputMapping::Sphere)
        }
    };
    write_result(&a, &plan.outputs, img, mapping, &frames[0].path)?;
    if let Some(p) = &a.save_response {
        save_response(&response, p)?;
    }
    Ok(())
}

/// The response by the chosen method.
fn recover(a: &AssembleArgs, method: &Method, frames: &[Frame], times: &[f64]) -> Result<Response> {
    Ok(match method {
        Method::Debevec => {
            let need = (3 * LEVELS).div_ceil(frames.len() - 1).max(100);
            debevec(frames, times, a.samples.unwrap_or(need.min(5000)), a.smoothness)?
        }
        Method::Robertson => robertson(frames, times, a.iterations)?,
        Method::Linear => Response::linear(),
        Method::File(r) => r.clone(),
    })
}

/// The frames' shifts against the middle one, reported.
fn aligned(frames: &[Frame]) -> Vec<Shift> {
    let shifts = align(frames, frames.len() / 2, 6);
    for (f, s) in frames.iter().zip(&shifts) {
        note!("aligned {}: shift ({:+}, {:+}) pixels", f.path.display(), s.dx, s.dy);
    }
    shifts
}

/// Writes the radiance map as it is, or converted to `--to` through a cube map.
fn write_result(a: &AssembleArgs, outputs: &[PathBuf], img: Image, mapping: InputMapping, from: &Path) -> Result<()> {
    let (w, h) = (img.width, img.height);
    let range = dynamic_range(&img);
    match a.to {
        None => {
            let envmap = None;
            write_image(&a.output, &img, &WriteOptions { envmap, ..Default::default() })?;
        }
        Some(to) => {
            let info = relight::image::io::FileInfo {
                format: relight::image::io::FileFormat::Exr,
                width: w,
                height: h,
                channels: "RGB".into(),
                compression: String::new(),
                envmap: None,
            };
            let src = probe_from_image(from, img, info, mapping)?;
            let n = a.size.unwrap_or_else(|| src.default_face_size());
            write_cube(&src.to_cube(Some(n), 0.0), to, &a.output)?;
        }
    }
    for o in outputs {
        note!(
            "wrote {} ({w}×{h} assembled{}, {range})",
            o.display(),
            a.to.map(|m| format!(", as {}", m.name())).unwrap_or_default()
        );
    }
    Ok(())
}

/// Writes `cube` in mapping `to`.
fn write_cube(cube: &CubeMap, to: Mapping, out: &Path) -> Result<()> {
    super::convert::write_probe(cube, to, out, relight::image::tonemap::Tonemap::KhronosNeutral)?;
    Ok(())
}

/// `"range 2^a to 2^b (c stops)"` of the non-black pixels' luminance.
fn dynamic_range(img: &Image) -> String {
    let lum = img.pixels.iter().map(|&p| relight::image::luminance(p)).filter(|&l| l > 0.0 && l.is_finite());
    let (lo, hi) = lum.fold((f32::MAX, 0.0f32), |(a, b), l| (a.min(l), b.max(l)));
    if hi <= 0.0 {
        return "all black".into();
    }
    format!("luminance {lo:.3e} to {hi:.3e}, {:.1} stops", (hi / lo).log2())
}

/// Saves the response as JSON and its plots beside it.
fn save_response(r: &Response, p: &Path) -> Result<()> {
    r.save(p)?;
    let (png, svg) = (p.with_extension("png"), p.with_extension("svg"));
    plot_response(r, &png, &svg)?;
    note!("wrote {} ({} response) and its plots {}, {}", p.display(), r.method, png.display(), svg.display());
    Ok(())
}

/// `--ball-views A,B`: merges two mirror-ball maps.
fn run_views(a: &AssembleArgs, views: &str, limits: &Limits) -> Result<()> {
    let paths: Vec<PathBuf> = views.split(',').map(|s| PathBuf::from(s.trim())).collect();
    let [pa, pb] = &paths[..] else { bail!("--ball-views: give two files, A,B") };
    let (ia, _) = read_image(pa, limits)?;
    let (ib, _) = read_image(pb, limits)?;
    for (p, i) in [(pa, &ia), (pb, &ib)] {
        if i.width != i.height {
            bail!("{}: a mirror-ball map is square, this is {}×{}", p.display(), i.width, i.height);
        }
    }
    let n = a.size.unwrap_or((ia.width.max(ib.width) / 4).max(8));
    let cube = merge_views(&ia, &ib, a.ball_angle, n);
    let to = a.to.unwrap_or(Mapping::Sphere);
    write_cube(&cube, to, &a.output)?;
    note!(
        "wrote {} ({} and {} merged, {}° apart, as {}, face size {n})",
        a.output.display(),
        pa.display(),
        pb.display(),
        a.ball_angle,
        to.name()
    );
    Ok(())
}
