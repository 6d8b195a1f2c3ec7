//! Writing a render's [`Output`]: a multi-layer OpenEXR (beauty `R G B A`, then each data
//! pass as `NAME.C`, with the render's settings as header attributes), a PNG of the beauty
//! (with alpha over a transparent background), or a PFM or Radiance HDR of the beauty alone.

use super::aov::{Layout, Output};
use crate::image::exr_io::{write_exr_channels, ExrChannel};
use crate::image::io::{write_image, FileFormat, WriteOptions};
use crate::{Error, Result};
use std::path::Path;

/// How to write an output besides the display settings.
#[derive(Clone, Debug, Default)]
pub struct OutputOptions {
    /// Exposure and tonemap, for PNG.
    pub write: WriteOptions,
    /// OpenEXR samples as half floats instead of floats.
    pub half: bool,
    /// OpenEXR header attributes (name, text).
    pub metadata: Vec<(String, String)>,
}

/// Checks, before any work, that `path`'s format can hold what `layout` asks for: data passes
/// need OpenEXR; an alpha needs OpenEXR or PNG.
pub fn check_format(path: &Path, layout: Layout) -> Result<()> {
    let format = FileFormat::from_extension(path);
    if (!layout.passes().is_empty() || layout.light() > 0) && format != Some(FileFormat::Exr) {
        return Err(Error::format(
            path,
            "data passes (--aov) are written as layers of an OpenEXR file: give an .exr output",
        ));
    }
    if layout.has_alpha() && !matches!(format, Some(FileFormat::Exr | FileFormat::Png)) {
        return Err(Error::format(
            path,
            "a transparent background needs an output with alpha: give an .exr or .png output",
        ));
    }
    Ok(())
}

/// The channels of `out` as an OpenEXR file or tev names them: the beauty `R G B A` (A is 1
/// where the beauty has no alpha), then each pass's `NAME.C`; each channel's samples row by
/// row.
pub fn channels(out: &Output) -> Vec<(String, Vec<f32>)> {
    let img = &out.beauty;
    let mut list: Vec<(String, Vec<f32>)> = ["R", "G", "B"]
        .iter()
        .enumerate()
        .map(|(c, n)| (n.to_string(), img.pixels.iter().map(|p| p[c]).collect()))
        .collect();
    list.push(("A".into(), out.alpha.clone().unwrap_or_else(|| vec![1.0; img.pixels.len()])));
    for p in &out.passes {
        for (c, d) in p.pass.channels().iter().zip(&p.planes) {
            list.push((format!("{}.{c}", p.pass.name()), d.clone()));
        }
    }
    for p in &out.light {
        for (c, d) in ["R", "G", "B"].iter().zip(&p.planes) {
            list.push((format!("{}.{c}", p.name), d.clone()));
        }
    }
    list
}

/// Writes `out` to `path` atomically, in the format of its extension.
pub fn write_output(path: &Path, out: &Output, o: &OutputOptions) -> Result<()> {
    let img = &out.beauty;
    match FileFormat::from_extension(path) {
        Some(FileFormat::Exr) => {
            let list = channels(out);
            let exr: Vec<ExrChannel> =
                list.iter().map(|(name, data)| ExrChannel { name: name.clone(), data }).collect();
            write_exr_channels(path, (img.width, img.height), &exr, o.half, &o.metadata)
        }
        Some(FileFormat::Png) if out.alpha.is_some() => {
            let alpha = out.alpha.as_deref().unwrap_or(&[]);
            crate::image::ldr::write_png_rgba(path, img, alpha, o.write.exposure, o.write.tonemap)
        }
        _ => write_image(path, img, &o.write),
    }
}
