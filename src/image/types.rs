//! The file types every image format shares: which format a file is, what was read from it,
//! and how to write one. The format modules and `io` (which dispatches to them) both use
//! these, so neither imports the other's items.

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
    pub(crate) fn from_extension(path: &Path) -> Option<FileFormat> {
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
    pub(crate) fn from_magic(bytes: &[u8]) -> Option<FileFormat> {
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
