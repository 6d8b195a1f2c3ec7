//! Pixel buffers and image file I/O: OpenEXR, PFM, Radiance HDR, PNG/JPEG, tonemapping,
//! and atomic writes. This module knows nothing of probes or scenes.

pub mod atomic;
pub mod exr_io;
pub mod hdr;
pub mod io;
pub mod ldr;
pub mod pfm;
pub mod tonemap;
pub mod types;

use glam::Vec3;

/// Rec. 709 / sRGB luminance weights (ITU-R BT.709, Y = 0.2126 R + 0.7152 G + 0.0722 B).
pub const LUMINANCE: Vec3 = Vec3::new(0.2126, 0.7152, 0.0722);

/// Luminance of a linear Rec. 709 RGB value.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    c.dot(LUMINANCE)
}

/// A linear RGB f32 image, row 0 at the top, stored row-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height` pixels, row-major, top row first.
    pub pixels: Vec<Vec3>,
}

impl Image {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Image { width, height, pixels: vec![Vec3::ZERO; width * height] }
    }

    /// An image from a function of the pixel coordinates.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> Vec3) -> Self {
        let mut pixels = Vec::with_capacity(width * height);
        for y in 0..height {
            for x in 0..width {
                pixels.push(f(x, y));
            }
        }
        Image { width, height, pixels }
    }

    /// The pixel at `(x, y)`.
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> Vec3 {
        self.pixels[y * self.width + x]
    }

    /// Sets the pixel at `(x, y)`.
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: Vec3) {
        self.pixels[y * self.width + x] = v;
    }

    /// Replaces NaN, infinite and negative channel values by 0 and counts them.
    pub fn sanitize(&mut self) -> SanitizeCounts {
        let mut counts = SanitizeCounts::default();
        for p in &mut self.pixels {
            for c in 0..3 {
                let v = p[c];
                if v.is_nan() {
                    counts.nan += 1;
                    p[c] = 0.0;
                } else if v.is_infinite() || v > MAX_VALUE {
                    counts.inf += 1;
                    p[c] = 0.0;
                } else if v < 0.0 {
                    counts.negative += 1;
                    p[c] = 0.0;
                }
            }
        }
        counts
    }

    /// Multiplies every pixel by `s`.
    pub fn scale(&mut self, s: f32) {
        for p in &mut self.pixels {
            *p *= s;
        }
    }
}

/// The largest channel value kept: larger ones count as infinite. A radiance above it times a
/// throughput, a solid angle or an inverse pdf could overflow f32 (3.4e38) in the integrator
/// and turn a whole render black or NaN; real probes stay below 1e10 (the sun's disk, in
/// W/(sr·m²), is about 2e7).
pub const MAX_VALUE: f32 = 1e20;

/// Numbers of channel values that `Image::sanitize` replaced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct SanitizeCounts {
    /// NaN channel values.
    pub nan: u64,
    /// Infinite channel values.
    pub inf: u64,
    /// Negative (finite) channel values.
    pub negative: u64,
}

impl SanitizeCounts {
    /// Total of all counts.
    pub fn total(&self) -> u64 {
        self.nan + self.inf + self.negative
    }
}

/// Limits that protect against hostile headers. Checked before any pixel allocation.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Maximum number of pixels (width × height) of any image read.
    pub max_pixels: u64,
    /// The run's memory budget, which every decoded image is charged to
    /// ([`DECODED_BYTES_PER_PIXEL`] each pixel).
    pub budget: std::sync::Arc<crate::budget::MemoryBudget>,
}

/// Memory a decoded image takes per pixel at its peak: the f32 RGB [`Image`] (12 B) and the
/// decoder's own buffer until it is converted (at most RGBA f32, 16 B).
pub const DECODED_BYTES_PER_PIXEL: u64 = 28;

impl Limits {
    /// The default pixel cap: 2^27 = 134,217,728 pixels (a 16384 × 8192 lat-long, 1.5 GiB as f32 RGB).
    /// Override with `--max-pixels` or the `RELIGHT_MAX_PIXELS` environment variable.
    pub const DEFAULT_MAX_PIXELS: u64 = 1 << 27;

    /// The limits in force: the default, or `RELIGHT_MAX_PIXELS` if set to a number, with the
    /// budget of [`MemoryBudget::from_env`](crate::budget::MemoryBudget::from_env).
    pub fn from_env() -> Self {
        let max_pixels = std::env::var("RELIGHT_MAX_PIXELS")
            .ok()
            .and_then(|s| s.trim().parse().ok())
            .unwrap_or(Self::DEFAULT_MAX_PIXELS);
        Limits { max_pixels, budget: crate::budget::MemoryBudget::from_env() }
    }

    /// A pixel cap of `max_pixels` with a budget of its own of `max_bytes`.
    pub fn new(max_pixels: u64, max_bytes: u64) -> Self {
        Limits { max_pixels, budget: crate::budget::MemoryBudget::new(max_bytes) }
    }

    /// Checks a claimed image size against the pixel cap, and charges its decoding to the
    /// memory budget.
    pub fn check(&self, path: &std::path::Path, width: u64, height: u64) -> crate::Result<()> {
        if width == 0 || height == 0 {
            return Err(crate::Error::format(path, format!("image is empty ({width}×{height})")));
        }
        let n = width.saturating_mul(height);
        if n > self.max_pixels {
            return Err(crate::Error::Limit {
                path: path.to_path_buf(),
                msg: format!("image claims {width}×{height} = {n} pixels"),
                limit: self.max_pixels,
                flag: "--max-pixels or RELIGHT_MAX_PIXELS",
            });
        }
        let what = format!("decoding the {width}×{height} image");
        self.budget.charge(path, &what, n.saturating_mul(DECODED_BYTES_PER_PIXEL))
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self::from_env()
    }
}
