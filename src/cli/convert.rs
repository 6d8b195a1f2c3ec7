//! `relight convert`.

use super::warn_sanitized;
use anyhow::Result;
use relight::image::io::{write_image, EnvmapAttr, WriteOptions};
use relight::image::tonemap::Tonemap;
use relight::probe::layout::{cube_to_cross, face_image, face_paths};
use relight::probe::mapping::{HCROSS, VCROSS};
use relight::probe::resample::{cube_to_image, cube_to_strip, to_cube};
use relight::probe::source::Source;
use relight::probe::{read_probe_source, CubeMap, InputMapping, Mapping};
use std::path::{Path, PathBuf};

/// Convert a light probe between mappings and file formats
///
/// Any input mapping converts to any output mapping through an in-memory cube map, with
/// area-correct resampling (total power is preserved). The output format follows OUT's
/// extension: .exr (linear float, ZIP), .pfm, .hdr (Radiance RGBE) or .png (tonemapped sRGB
/// preview).
///
/// Conventions (glTF world, +Y up): the lat-long centre is +X and u = 0.25 is -Z (as Blender
/// shows a glTF scene); angular maps and mirror balls look along -Z. HDRShop-style lat-long
/// panoramas made from an angular probe put the probe's forward direction at the image
/// centre; relight puts forward (-Z) at u = 0.25, so such a pair differs by `--rotate-y 90`.
///
/// Examples:
///   relight convert probes/city_512.hdr --to cross -o city_cross.exr
///   relight convert probe.exr --from angular --to latlong --rotate-y 90 -o probe_ll.hdr
///   relight convert cube.exr --to faces -o stage.exr      # stage_px.exr ... stage_nz.exr
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct ConvertArgs {
    /// Input probe (.exr, .pfm, .hdr, .png, .jpg; for faces any one of the six files).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// Output mapping.
    #[arg(long, value_enum)]
    pub to: Mapping,
    /// Input mapping.
    ///
    /// auto uses the OpenEXR envmap attribute, a _px-style name, then the aspect ratio (2:1
    /// latlong, 4:3 cross whose unused cells are black, 3:4 vcross likewise, 1:6 strip).
    #[arg(long, value_enum, default_value_t = InputMapping::Auto)]
    pub from: InputMapping,
    /// Cube face size N of the intermediate cube map.
    ///
    /// Output sizes follow: latlong 4N×2N,
    /// angular/sphere 4N×4N, cross 4N×3N, vcross 3N×4N, strip N×6N) [default: keeps the input's
    /// texel density, e.g. lat-long width / 4].
    #[arg(allow_negative_numbers = true, long, value_name = "N")]
    pub size: Option<usize>,
    /// Rotate the environment about +Y by DEG degrees, counter-clockwise seen from above.
    ///
    /// A direction at +X moves towards -Z for +90.
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_negative_numbers = true)]
    pub rotate_y: f32,
    /// Scale radiance by 2^EV (all output formats).
    #[arg(long, value_name = "EV", default_value_t = 0.0, allow_negative_numbers = true)]
    pub exposure: f32,
    /// Tonemap for .png output.
    #[arg(long, value_enum, default_value_t = Tonemap::KhronosNeutral)]
    pub tonemap: Tonemap,
    /// Output file; with --to faces, the base name that _px ... _nz are added to.
    #[arg(short, long, value_name = "OUT")]
    pub output: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
}

/// Writes `cube` to `out` in mapping `to` (already rotated and scaled).
pub fn write_probe(cube: &CubeMap, to: Mapping, out: &Path, tonemap: Tonemap) -> relight::Result<Vec<PathBuf>> {
    let n = cube.size();
    let opts = WriteOptions { tonemap, ..Default::default() };
    match to {
        Mapping::Latlong | Mapping::Angular | Mapping::Sphere => {
            let (w, h) = to.image_size(n);
            let img = cube_to_image(cube, to, w, h, 0.0);
            let envmap = (to == Mapping::Latlong).then_some(EnvmapAttr::LatLong);
            write_image(out, &img, &WriteOptions { envmap, ..opts })?;
            Ok(vec![out.to_path_buf()])
        }
        Mapping::Cross | Mapping::Vcross => {
            let img = cube_to_cross(cube, if to == Mapping::Cross { &HCROSS } else { &VCROSS });
            write_image(out, &img, &opts)?;
            Ok(vec![out.to_path_buf()])
        }
        Mapping::Strip => {
            let img = cube_to_strip(cube, n, 0.0);
            let o = WriteOptions { envmap: Some(EnvmapAttr::Cube), exr_display_window: Some((n, n)), ..opts };
            write_image(out, &img, &o)?;
            Ok(vec![out.to_path_buf()])
        }
        Mapping::Faces => {
            let paths = face_paths(out);
            for (f, p) in paths.iter().enumerate() {
                write_image(p, &face_image(cube, f), &opts)?;
            }
            Ok(paths.to_vec())
        }
    }
}

/// Refuses, before any work, an output of mapping `to` at face size `n` (or the cube map
/// behind it) with more pixels than `--max-pixels`: the cap on what is read holds for what is
/// written (a face of 4096 makes a 16384×12288 cross, 2.4 GB as f32).
pub(crate) fn check_output_size(out: &Path, to: Mapping, n: usize, limits: &relight::image::Limits) -> Result<()> {
    let (w, h) = to.image_size(n);
    for (what, w, h) in [("the output", w, h), ("its cube map", n, 6 * n)] {
        let pixels = (w as u64).saturating_mul(h as u64);
        if pixels > limits.max_pixels {
            return Err(relight::Error::Limit {
                path: out.to_path_buf(),
                msg: format!("{what} would be {w}×{h} = {pixels} pixels at face size {n}"),
                limit: limits.max_pixels,
                flag: "--max-pixels or RELIGHT_MAX_PIXELS",
            }
            .into());
        }
    }
    Ok(())
}

/// Largest cube face `--size` accepts: a 16384² face makes a 64k × 32k lat-long.
const MAX_FACE: usize = 16384;

impl ConvertArgs {
    /// Checks every flag, and that the outputs can be written, before the input is read.
    pub(crate) fn check(&self, limits: &relight::image::Limits) -> Result<()> {
        if let Some(n) = self.size {
            if !(1..=MAX_FACE).contains(&n) {
                anyhow::bail!("--size must be 1 to {MAX_FACE}, not {n}");
            }
        }
        super::check_finite("--rotate-y", self.rotate_y as f64)?;
        super::check_range("--exposure", self.exposure as f64, -super::MAX_EV, super::MAX_EV)?;
        let outputs = match self.to {
            Mapping::Faces => face_paths(&self.output).to_vec(),
            _ => vec![self.output.clone()],
        };
        for o in &outputs {
            relight::image::io::check_output(o)?;
            relight::image::io::check_not_input(o, &[&self.input])?;
        }
        if let Some(n) = self.size {
            check_output_size(&self.output, self.to, n, limits)?;
        }
        Ok(())
    }
}

/// Runs `relight convert`.
pub fn run(a: ConvertArgs) -> Result<()> {
    let limits = a.limits.limits();
    a.check(&limits)?;
    let src = read_probe_source(&a.input, a.from, &limits)?;
    warn_sanitized(&src.path, src.raw.bad);
    let n = a.size.unwrap_or_else(|| src.default_face_size());
    check_output_size(&a.output, a.to, n, &limits)?;
    let mut cube = src.to_cube(Some(n), 0.0);
    if a.rotate_y != 0.0 {
        cube = to_cube(&Source::Cube(&cube), n, a.rotate_y);
    }
    if a.exposure != 0.0 {
        let s = a.exposure.exp2();
        cube.map(|c| c * s);
    }
    let written = write_probe(&cube, a.to, &a.output, a.tonemap)?;
    for p in written {
        note!("wrote {} ({} → {}, face size {n})", p.display(), src.mapping.name(), a.to.name());
    }
    Ok(())
}
