//! 8/16-bit images: PNG and JPEG in (sRGB decoded to linear), PNG out (tonemapped, sRGB encoded).

use super::tonemap::{srgb_decode, to_srgb8, Tonemap};
use super::types::{FileFormat, FileInfo};
use super::{atomic, Image, Limits};
use crate::{Error, Result};
use glam::Vec3;
use image::ImageEncoder;
use std::path::Path;

/// Decodes a PNG or JPEG held in memory to linear RGB (alpha is dropped).
pub(crate) fn decode_ldr(bytes: &[u8], path: &Path, limits: &Limits, format: FileFormat) -> Result<(Image, FileInfo)> {
    let fmt = match format {
        FileFormat::Png => image::ImageFormat::Png,
        _ => image::ImageFormat::Jpeg,
    };
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), fmt);
    let mut lim = image::Limits::default();
    lim.max_alloc = Some(limits.max_pixels.saturating_mul(16));
    reader.limits(lim);
    let (w, h) = reader.into_dimensions().map_err(|e| Error::format(path, format!("{fmt:?}: {e}")))?;
    limits.check(path, w as u64, h as u64)?;
    let mut reader = image::ImageReader::with_format(std::io::Cursor::new(bytes), fmt);
    let mut lim = image::Limits::default();
    lim.max_alloc = Some(limits.max_pixels.saturating_mul(16));
    reader.limits(lim);
    let dynimg = reader.decode().map_err(|e| Error::format(path, format!("{fmt:?}: {e}")))?;
    let channels = format!("{:?}", dynimg.color());
    let rgb = dynimg.into_rgb32f();
    let pixels = rgb.pixels().map(|p| Vec3::new(srgb_decode(p[0]), srgb_decode(p[1]), srgb_decode(p[2]))).collect();
    let info = FileInfo {
        format,
        width: w as usize,
        height: h as usize,
        channels,
        compression: if format == FileFormat::Png { "deflate".into() } else { "jpeg".into() },
        envmap: None,
    };
    Ok((Image { width: w as usize, height: h as usize, pixels }, info))
}

/// Encodes an image to 8-bit sRGB RGB bytes with exposure (stops) and a tonemap.
pub(crate) fn encode_srgb8(img: &Image, exposure: f32, tonemap: Tonemap) -> Vec<u8> {
    let s = exposure.exp2();
    img.pixels.iter().flat_map(|&p| to_srgb8(p, s, tonemap)).collect()
}

/// Writes a tonemapped, sRGB-encoded 8-bit PNG atomically.
pub(crate) fn write_png(path: &Path, img: &Image, exposure: f32, tonemap: Tonemap) -> Result<()> {
    let bytes = encode_srgb8(img, exposure, tonemap);
    write_png_rgb8(path, img.width, img.height, &bytes)
}

/// Writes 8-bit RGB bytes as a PNG atomically.
pub(crate) fn write_png_rgb8(path: &Path, width: usize, height: usize, rgb: &[u8]) -> Result<()> {
    write_png_bytes(path, (width, height), rgb, image::ExtendedColorType::Rgb8)
}

/// Writes 8-bit bytes of colour type `color` as a PNG atomically.
fn write_png_bytes(path: &Path, (w, h): (usize, usize), bytes: &[u8], color: image::ExtendedColorType) -> Result<()> {
    atomic::write_atomic(path, |out| {
        image::codecs::png::PngEncoder::new(out)
            .write_image(bytes, w as u32, h as u32, color)
            .map_err(|e| Error::format(path, format!("PNG encoder: {e}")))
    })
}

/// Writes a tonemapped, sRGB-encoded 8-bit PNG with alpha atomically. `img` is premultiplied
/// by `alpha` (as a render over a transparent background is); PNG's alpha is straight, so each
/// colour is divided by its alpha before it is tonemapped.
pub(crate) fn write_png_rgba(path: &Path, img: &Image, alpha: &[f32], exposure: f32, tonemap: Tonemap) -> Result<()> {
    let s = exposure.exp2();
    let bytes: Vec<u8> = img
        .pixels
        .iter()
        .zip(alpha)
        .flat_map(|(&p, &a)| {
            let a = if a.is_finite() { a.clamp(0.0, 1.0) } else { 0.0 };
            let c = if a > 0.0 { p / a } else { Vec3::ZERO };
            let [r, g, b] = to_srgb8(c, s, tonemap);
            [r, g, b, (a * 255.0 + 0.5) as u8]
        })
        .collect();
    write_png_bytes(path, (img.width, img.height), &bytes, image::ExtendedColorType::Rgba8)
}
