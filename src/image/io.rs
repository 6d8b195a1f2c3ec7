//! Format detection and the read/write entry points for every image format.

use super::{exr_io, hdr, ldr, pfm, Image, Limits};
use crate::{Error, Result};
use std::path::Path;

/// An image file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum FileFormat {
    /// OpenEXR (linear float).
    Exr,
    /// Portable Float Map (linear float).
    Pfm,
    /// Radiance RGBE `.hdr` (linear float, 8-bit shared exponent).
    Hdr,
    /// PNG (8/16-bit, sRGB-encoded on write).
    Png,
    /// JPEG (read only; sRGB decoded).
    Jpeg,
}

impl FileFormat {
    /// The format implied by a file name's extension.
    pub fn from_extension(path: &Path) -> Option<FileFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match ext.as_str() {
            "exr" => FileFormat::Exr,
            "pfm" => FileFormat::Pfm,
            "hdr" | "rgbe" | "pic" => FileFormat::Hdr,
            "png" => FileFormat::Png,
            "jpg" | "jpeg" => FileFormat::Jpeg,
            _ => return None,
        })
    }

    /// The format identified by a file's first bytes (its magic number).
    pub fn from_magic(bytes: &[u8]) -> Option<FileFormat> {
        if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
            Some(FileFormat::Exr)
        } else if bytes.starts_with(b"PF") || bytes.starts_with(b"Pf") {
            Some(FileFormat::Pfm)
        } else if bytes.starts_with(b"#?") {
            Some(FileFormat::Hdr)
        } else if bytes.starts_with(b"\x89PNG") {
            Some(FileFormat::Png)
        } else if bytes.starts_with(&[0xff, 0xd8]) {
            Some(FileFormat::Jpeg)
        } else {
            None
        }
    }
}

/// What the OpenEXR `envmap` attribute says about a file, if present.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum EnvmapAttr {
    /// `envmap` = latlong.
    LatLong,
    /// `envmap` = cube (six faces stacked vertically).
    Cube,
}

/// Facts about a file read from disk, reported by `relight info`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct FileInfo {
    /// The file format.
    pub format: FileFormat,
    /// Pixel width of the stored data.
    pub width: usize,
    /// Pixel height of the stored data.
    pub height: usize,
    /// Channel description, e.g. `"RGB half"`.
    pub channels: String,
    /// Compression, e.g. `"zip"`, `"dwab"`, `"rle"`, `"none"`.
    pub compression: String,
    /// The OpenEXR `envmap` attribute, if present.
    pub envmap: Option<EnvmapAttr>,
}

/// Reads any supported image file. The format comes from the file's magic number
/// (its extension is only a fallback), sizes are checked against `limits` before any
/// pixel buffer is allocated.
pub fn read_image(path: &Path, limits: &Limits) -> Result<(Image, FileInfo)> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::format(path, "is a folder, not an image file"));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    decode_image(&bytes, path, limits)
}

/// Decodes an image held in memory; `path` is only used in messages.
pub fn decode_image(bytes: &[u8], path: &Path, limits: &Limits) -> Result<(Image, FileInfo)> {
    if bytes.is_empty() {
        return Err(Error::format(path, "file is empty"));
    }
    let format = FileFormat::from_magic(bytes).ok_or_else(|| {
        Error::format(path, "not a recognised image (expected OpenEXR, PFM, Radiance HDR, PNG or JPEG magic bytes)")
    })?;
    match format {
        FileFormat::Exr => exr_io::decode_exr(bytes, path, limits),
        FileFormat::Pfm => pfm::decode_pfm(bytes, path, limits),
        FileFormat::Hdr => hdr::decode_hdr(bytes, path, limits),
        FileFormat::Png | FileFormat::Jpeg => ldr::decode_ldr(bytes, path, limits, format),
    }
}

/// Options for writing an image.
#[derive(Clone, Copy, Debug)]
pub struct WriteOptions {
    /// Exposure in stops, applied to PNG output only (EXR, PFM and HDR stay linear).
    pub exposure: f32,
    /// Tonemapping operator for PNG output.
    pub tonemap: super::tonemap::Tonemap,
    /// The OpenEXR `envmap` attribute to store (EXR output only).
    pub envmap: Option<EnvmapAttr>,
    /// For an OpenEXR cube strip: the face size, stored as the display window.
    pub exr_display_window: Option<(usize, usize)>,
}

impl Default for WriteOptions {
    fn default() -> Self {
        WriteOptions { exposure: 0.0, tonemap: super::tonemap::Tonemap::None, envmap: None, exr_display_window: None }
    }
}

/// The format an output file will be written in, from its extension.
fn output_format(path: &Path) -> Result<FileFormat> {
    match FileFormat::from_extension(path) {
        Some(FileFormat::Jpeg) => Err(Error::format(path, "JPEG output is not supported; use .png")),
        Some(f) => Ok(f),
        None => Err(Error::format(path, "unknown output extension (use .exr, .pfm, .hdr or .png)")),
    }
}

/// Checks, before any work, that an image can be written to `path`: a known output extension,
/// an existing folder, not a folder itself, and a temporary file can be created beside it.
pub fn check_output(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::format(path, "is a folder; give a file name for the output"));
    }
    output_format(path)?;
    super::atomic::check_writable(path)
}

/// Writes an image atomically, in the format given by `path`'s extension.
pub fn write_image(path: &Path, img: &Image, opts: &WriteOptions) -> Result<()> {
    let format = output_format(path)?;
    if img.width == 0 || img.height == 0 {
        return Err(Error::format(path, "refusing to write an empty image"));
    }
    match format {
        FileFormat::Exr => exr_io::write_exr(path, img, opts),
        FileFormat::Pfm => pfm::write_pfm(path, img),
        FileFormat::Hdr => hdr::write_hdr(path, img),
        FileFormat::Png => ldr::write_png(path, img, opts.exposure, opts.tonemap),
        FileFormat::Jpeg => Err(Error::format(path, "JPEG output is not supported; use .png")),
    }
}
