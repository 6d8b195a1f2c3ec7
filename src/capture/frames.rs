//! Bracketed photographs as the camera stored them: 8- or 16-bit code values (not decoded
//! from sRGB: the recovered response curve replaces that), and their exposures from EXIF or
//! from the user.

use crate::image::Limits;
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Code values on the response's scale run from 0 to this (an 8-bit code; a 16-bit code is
/// scaled by 255/65535 and falls between levels).
pub const Z_MAX: f32 = 255.0;

/// The exposure settings a frame's EXIF records.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExifExposure {
    /// `ExposureTime`, in seconds.
    pub time: Option<f64>,
    /// `FNumber`.
    pub f_number: Option<f64>,
    /// `PhotographicSensitivity` (ISOSpeedRatings).
    pub iso: Option<f64>,
}

/// One photograph of a bracket.
#[derive(Clone, Debug)]
pub struct Frame {
    /// The file it came from.
    pub path: PathBuf,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Bits per channel of the file (8 or 16).
    pub bits: u32,
    /// RGB code values, row-major, top row first, on the file's own scale (0..=255 or
    /// 0..=65535).
    pub codes: Vec<[u16; 3]>,
    /// What the file's EXIF says of its exposure.
    pub exif: ExifExposure,
}

impl Frame {
    /// Channel `c` of pixel `i` on the response's scale, `[0, Z_MAX]`.
    #[inline]
    pub fn level(&self, i: usize, c: usize) -> f32 {
        let z = self.codes[i][c] as f32;
        if self.bits == 8 {
            z
        } else {
            z * (Z_MAX / 65535.0)
        }
    }

    /// A frame made in memory (tests, synthetic brackets), 8-bit.
    pub fn from_codes8(path: impl Into<PathBuf>, width: usize, height: usize, codes: Vec<[u8; 3]>) -> Frame {
        let codes = codes.into_iter().map(|c| c.map(u16::from)).collect();
        Frame { path: path.into(), width, height, bits: 8, codes, exif: ExifExposure::default() }
    }
}

/// Reads a JPEG, PNG (8 or 16 bit) or TIFF photograph and its EXIF exposure; the size is
/// checked against `limits` before any pixel is decoded.
pub fn read_frame(path: &Path, limits: &Limits) -> Result<Frame> {
    let bytes = crate::input::read_input(path)?;
    let reader = || {
        image::ImageReader::new(std::io::Cursor::new(&bytes[..])).with_guessed_format().map_err(|e| Error::io(path, e))
    };
    let r = reader()?;
    match r.format() {
        Some(image::ImageFormat::Jpeg | image::ImageFormat::Png | image::ImageFormat::Tiff) => {}
        Some(f) => return Err(Error::format(path, format!("{f:?} is not a bracket format (JPEG, PNG or TIFF)"))),
        None => return Err(Error::format(path, "not a JPEG, PNG or TIFF file")),
    }
    let (w, h) = r.into_dimensions().map_err(|e| Error::format(path, e.to_string()))?;
    limits.check(path, w as u64, h as u64)?;
    let mut r = reader()?;
    let mut lim = image::Limits::default();
    lim.max_alloc = Some(limits.max_pixels.saturating_mul(16));
    r.limits(lim);
    let img = r.decode().map_err(|e| Error::format(path, e.to_string()))?;
    let sixteen = matches!(
        img.color(),
        image::ColorType::L16 | image::ColorType::La16 | image::ColorType::Rgb16 | image::ColorType::Rgba16
    );
    let (bits, codes): (u32, Vec<[u16; 3]>) = if sixteen {
        (16, img.into_rgb16().pixels().map(|p| p.0).collect())
    } else if matches!(img.color(), image::ColorType::Rgb32F | image::ColorType::Rgba32F) {
        return Err(Error::format(path, "a floating-point image is already a radiance map, not a bracket"));
    } else {
        (8, img.into_rgb8().pixels().map(|p| p.0.map(u16::from)).collect())
    };
    let exif = read_exif(&bytes);
    Ok(Frame { path: path.to_path_buf(), width: w as usize, height: h as usize, bits, codes, exif })
}

/// The exposure fields of a file's EXIF; all `None` when it has none.
fn read_exif(bytes: &[u8]) -> ExifExposure {
    let Ok(exif) = exif::Reader::new().read_from_container(&mut std::io::Cursor::new(bytes)) else {
        return ExifExposure::default();
    };
    let number = |tag: exif::Tag| -> Option<f64> {
        let f = exif.get_field(tag, exif::In::PRIMARY)?;
        let v = match &f.value {
            exif::Value::Rational(r) => r.first().map(|r| r.to_f64()),
            exif::Value::SRational(r) => r.first().map(|r| r.to_f64()),
            _ => f.value.get_uint(0).map(f64::from),
        }?;
        (v.is_finite() && v > 0.0).then_some(v)
    };
    ExifExposure {
        time: number(exif::Tag::ExposureTime),
        f_number: number(exif::Tag::FNumber),
        iso: number(exif::Tag::PhotographicSensitivity),
    }
}

/// Parses `--times`: comma-separated seconds, each a number or a fraction `1/250`.
pub fn parse_times(s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|t| {
            let t = t.trim();
            let v = match t.split_once('/') {
                Some((a, b)) => a.trim().parse::<f64>().ok().zip(b.trim().parse::<f64>().ok()).map(|(a, b)| a / b),
                None => t.parse::<f64>().ok(),
            };
            match v {
                Some(v) if v.is_finite() && v > 0.0 => Ok(v),
                _ => Err(Error::Invalid(format!("--times: {t:?} is not a positive time in seconds (e.g. 1/250)"))),
            }
        })
        .collect()
}

/// Checks a bracket and returns each frame's relative exposure: the given `times` if any
/// (one per frame), else EXIF's `ExposureTime`, scaled by `ISO/ISO₀` and `(N₀/N)²` when the
/// sensitivity or the aperture differ between frames (the exposure a sensor integrates is
/// `t·ISO/N²`, up to a constant). Errors: fewer than two frames, frames of different sizes, a
/// frame without a time, two frames with the same exposure.
pub fn exposures(frames: &[Frame], times: Option<&[f64]>) -> Result<Vec<f64>> {
    let Some(first) = frames.first() else {
        return Err(Error::Invalid("assemble: no frames given".into()));
    };
    if frames.len() < 2 {
        return Err(Error::format(&first.path, "one frame is no bracket: give two or more exposures"));
    }
    for f in frames {
        if (f.width, f.height) != (first.width, first.height) {
            return Err(Error::format(
                &f.path,
                format!(
                    "{}×{}, but {} is {}×{}: brackets must be one view",
                    f.width,
                    f.height,
                    first.path.display(),
                    first.width,
                    first.height
                ),
            ));
        }
    }
    let t: Vec<f64> = match times {
        Some(t) if t.len() != frames.len() => {
            return Err(Error::Invalid(format!("--times gives {} times for {} frames", t.len(), frames.len())))
        }
        Some(t) => t.to_vec(),
        None => {
            let mut t = Vec::with_capacity(frames.len());
            for f in frames {
                let Some(s) = f.exif.time else {
                    return Err(Error::format(
                        &f.path,
                        "no EXIF ExposureTime: give the times with --times 1/1000,1/250,...",
                    ));
                };
                t.push(s * exif_factor(frames, f));
            }
            t
        }
    };
    for (i, a) in t.iter().enumerate() {
        for (j, b) in t.iter().enumerate().skip(i + 1) {
            if (a / b - 1.0).abs() < 1e-6 {
                return Err(Error::format(
                    &frames[j].path,
                    format!(
                        "the same exposure as {} ({a} s): a bracket needs different exposures",
                        frames[i].path.display()
                    ),
                ));
            }
        }
    }
    Ok(t)
}

/// The factor `ISO/ISO₀ · (N₀/N)²` of frame `f` relative to the first frame, where every
/// frame records the setting and they differ; 1 otherwise.
fn exif_factor(frames: &[Frame], f: &Frame) -> f64 {
    let first = &frames[0].exif;
    let differs = |get: fn(&ExifExposure) -> Option<f64>| {
        frames.iter().all(|g| get(&g.exif).is_some()) && frames.iter().any(|g| get(&g.exif) != get(first))
    };
    let mut k = 1.0;
    if differs(|e| e.iso) {
        k *= f.exif.iso.unwrap_or(1.0) / first.iso.unwrap_or(1.0);
    }
    if differs(|e| e.f_number) {
        k *= (first.f_number.unwrap_or(1.0) / f.exif.f_number.unwrap_or(1.0)).powi(2);
    }
    k
}

/// An error unless some pixel is neither black nor saturated in some frame: a bracket
/// clipped everywhere holds no measurement.
pub fn check_exposed(frames: &[Frame]) -> Result<()> {
    let n = frames[0].width * frames[0].height;
    let exposed = (0..n).any(|i| frames.iter().any(|f| (0..3).any(|c| super::response::hat(f.level(i, c)) > 0.0)));
    if exposed {
        Ok(())
    } else {
        Err(Error::format(&frames[0].path, "every frame is saturated or black everywhere: nothing to measure"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(exif: ExifExposure) -> Frame {
        Frame { path: "f.jpg".into(), width: 1, height: 1, bits: 8, codes: vec![[0; 3]], exif }
    }

    #[test]
    fn exif_exposures_count_iso_and_aperture_only_when_they_differ() {
        let e = |time, f_number, iso| ExifExposure { time: Some(time), f_number: Some(f_number), iso: Some(iso) };
        // Same aperture and ISO: the times as they are.
        let same = [frame(e(0.01, 8.0, 100.0)), frame(e(0.04, 8.0, 100.0))];
        assert_eq!(exposures(&same, None).unwrap(), vec![0.01, 0.04]);
        // ISO 400 collects 4× the light of ISO 100; f/4 collects 4× that of f/8.
        let iso = [frame(e(0.01, 8.0, 100.0)), frame(e(0.01, 8.0, 400.0))];
        assert_eq!(exposures(&iso, None).unwrap(), vec![0.01, 0.04]);
        let ap = [frame(e(0.01, 8.0, 100.0)), frame(e(0.01, 4.0, 100.0))];
        assert_eq!(exposures(&ap, None).unwrap(), vec![0.01, 0.04]);
        // A setting missing from one frame is not used for any.
        let mut partial = [frame(e(0.01, 8.0, 100.0)), frame(e(0.02, 4.0, 100.0))];
        partial[1].exif.f_number = None;
        assert_eq!(exposures(&partial, None).unwrap(), vec![0.01, 0.02]);
        // Given times win.
        assert_eq!(exposures(&same, Some(&[1.0, 2.0])).unwrap(), vec![1.0, 2.0]);
    }

    #[test]
    fn times_parse_as_numbers_and_fractions() {
        assert_eq!(parse_times("1/1000, 0.25,2").unwrap(), vec![0.001, 0.25, 2.0]);
        for bad in ["", "1/0", "0", "-1", "a", "1/x", "inf"] {
            assert!(parse_times(bad).is_err(), "{bad:?}");
        }
    }
}
