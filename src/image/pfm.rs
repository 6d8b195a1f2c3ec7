//! Portable Float Map (PFM): `PF` (RGB) or `Pf` (grey), a width/height line, a scale
//! whose sign gives the byte order (negative: little-endian), then raw f32 rows stored
//! bottom-to-top. (Paul Debevec's PFM description.)

use super::types::{FileFormat, FileInfo};
use super::{atomic, Image, Limits};
use crate::{Error, Result};
use glam::Vec3;
use std::io::Write;
use std::path::Path;

/// Reads one whitespace-delimited token from `bytes` starting at `*pos`.
fn token<'a>(bytes: &'a [u8], pos: &mut usize, path: &Path, what: &str) -> Result<&'a str> {
    while *pos < bytes.len() && bytes[*pos].is_ascii_whitespace() {
        *pos += 1;
    }
    let start = *pos;
    while *pos < bytes.len() && !bytes[*pos].is_ascii_whitespace() && *pos - start < 64 {
        *pos += 1;
    }
    if start == *pos {
        return Err(Error::format(path, format!("PFM header truncated: missing {what}")));
    }
    std::str::from_utf8(&bytes[start..*pos]).map_err(|_| Error::format(path, format!("PFM header: {what} is not text")))
}

/// Decodes a PFM file held in memory.
pub fn decode_pfm(bytes: &[u8], path: &Path, limits: &Limits) -> Result<(Image, FileInfo)> {
    let mut pos = 0;
    let magic = token(bytes, &mut pos, path, "magic")?;
    let channels = match magic {
        "PF" => 3,
        "Pf" => 1,
        _ => return Err(Error::format(path, format!("not a PFM file (magic {magic:?})"))),
    };
    let w: u64 = token(bytes, &mut pos, path, "width")?
        .parse()
        .map_err(|_| Error::format(path, "PFM header: width is not a number"))?;
    let h: u64 = token(bytes, &mut pos, path, "height")?
        .parse()
        .map_err(|_| Error::format(path, "PFM header: height is not a number"))?;
    let scale: f32 = token(bytes, &mut pos, path, "scale")?
        .parse()
        .map_err(|_| Error::format(path, "PFM header: scale is not a number"))?;
    if !scale.is_finite() || scale == 0.0 {
        return Err(Error::format(path, "PFM header: scale must be a finite non-zero number"));
    }
    limits.check(path, w, h)?;
    // Exactly one whitespace byte separates the header from the data.
    if pos >= bytes.len() {
        return Err(Error::format(path, "PFM truncated: no pixel data"));
    }
    pos += 1;
    let little = scale < 0.0;
    let (w, h) = (w as usize, h as usize);
    let need = w * h * channels * 4;
    let data = &bytes[pos..];
    if data.len() < need {
        return Err(Error::format(
            path,
            format!("PFM truncated: {w}×{h}×{channels} needs {need} bytes of pixels, found {}", data.len()),
        ));
    }
    let read = |i: usize| {
        let b = [data[4 * i], data[4 * i + 1], data[4 * i + 2], data[4 * i + 3]];
        if little {
            f32::from_le_bytes(b)
        } else {
            f32::from_be_bytes(b)
        }
    };
    let img = Image::from_fn(w, h, |x, y| {
        let row = h - 1 - y; // stored bottom-to-top
        let i = (row * w + x) * channels;
        if channels == 3 {
            Vec3::new(read(i), read(i + 1), read(i + 2))
        } else {
            Vec3::splat(read(i))
        }
    });
    let info = FileInfo {
        format: FileFormat::Pfm,
        width: w,
        height: h,
        channels: if channels == 3 { "RGB float".into() } else { "Y float".into() },
        compression: "none".into(),
        envmap: None,
    };
    Ok((img, info))
}

/// Encodes an image as an RGB little-endian PFM (scale -1).
pub(crate) fn encode_pfm(img: &Image) -> Vec<u8> {
    let mut out = format!("PF\n{} {}\n-1.0\n", img.width, img.height).into_bytes();
    out.reserve(img.width * img.height * 12);
    for y in (0..img.height).rev() {
        for x in 0..img.width {
            let p = img.get(x, y);
            for c in 0..3 {
                out.extend_from_slice(&p[c].to_le_bytes());
            }
        }
    }
    out
}

/// Writes an RGB little-endian PFM atomically.
pub(crate) fn write_pfm(path: &Path, img: &Image) -> Result<()> {
    let bytes = encode_pfm(img);
    atomic::write_atomic(path, |w| w.write_all(&bytes).map_err(|e| Error::io(path, e)))
}
