//! Format detection and the read/write entry points for every image format.

pub use super::types::{EnvmapAttr, FileFormat, FileInfo, WriteOptions};
use super::{exr_io, hdr, ldr, pfm, Image, Limits};
use crate::{Error, Result};
use std::path::Path;

/// Reads any supported image file. The format comes from the file's magic number
/// (its extension is only a fallback), sizes are checked against `limits` before any
/// pixel buffer is allocated.
pub fn read_image(path: &Path, limits: &Limits) -> Result<(Image, FileInfo)> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::format(path, "is a folder, not an image file"));
    }
    let bytes = crate::input::read_input(path)?;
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

/// Refuses an output that is one of the inputs (the same file by its canonical path, so
/// links and `./` do not hide it): writing it would replace the input, and with a failed
/// render lose it.
pub fn check_not_input(output: &Path, inputs: &[&Path]) -> Result<()> {
    let Ok(out) = std::fs::canonicalize(output) else {
        return Ok(()); // an output that does not exist yet is no input
    };
    for input in inputs {
        if std::fs::canonicalize(input).is_ok_and(|i| i == out) {
            return Err(Error::format(
                output,
                format!("is also an input ({}): write the output to another file", input.display()),
            ));
        }
    }
    Ok(())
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
