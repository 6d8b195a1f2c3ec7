//! Radiance RGBE `.hdr` files (Greg Ward's format), through the `image` crate's codec.

use super::types::{FileFormat, FileInfo};
use super::{atomic, Image, Limits};
use crate::{Error, Result};
use glam::Vec3;
use image::ImageDecoder;
use std::path::Path;

/// Decodes a Radiance HDR file held in memory.
pub fn decode_hdr(bytes: &[u8], path: &Path, limits: &Limits) -> Result<(Image, FileInfo)> {
    let dec = image::codecs::hdr::HdrDecoder::new(std::io::Cursor::new(bytes))
        .map_err(|e| Error::format(path, format!("Radiance HDR: {e}")))?;
    let (w, h) = dec.dimensions();
    limits.check(path, w as u64, h as u64)?;
    let mut buf = vec![0f32; w as usize * h as usize * 3];
    dec.read_image(bytemuck::cast_slice_mut(&mut buf))
        .map_err(|e| Error::format(path, format!("Radiance HDR: {e}")))?;
    let img = Image {
        width: w as usize,
        height: h as usize,
        pixels: buf.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect(),
    };
    let info = FileInfo {
        format: FileFormat::Hdr,
        width: w as usize,
        height: h as usize,
        channels: "RGB rgbe".into(),
        compression: "rle".into(),
        envmap: None,
    };
    Ok((img, info))
}

/// Writes a Radiance HDR file atomically (negative values become 0).
pub(crate) fn write_hdr(path: &Path, img: &Image) -> Result<()> {
    let px: Vec<image::Rgb<f32>> =
        img.pixels.iter().map(|p| image::Rgb([p.x.max(0.0), p.y.max(0.0), p.z.max(0.0)])).collect();
    atomic::write_atomic(path, |w| {
        image::codecs::hdr::HdrEncoder::new(w)
            .encode(&px, img.width, img.height)
            .map_err(|e| Error::format(path, format!("Radiance HDR encoder: {e}")))
    })
}
