//! Probe statistics for `relight info`: radiance range, power `∫ L dω`, upward irradiance
//! `∫ L cos⁺θ dω`, the brightest direction and how much power the brightest 1% of the sphere
//! holds. All integrals use each texel's solid angle in the probe's own mapping.

use super::load::ProbeSource;
use super::mapping;
use super::{CubeMap, Mapping};
use crate::image::luminance;
use glam::{Vec2, Vec3};
use std::f64::consts::PI;

/// Texels of a probe with their directions and solid angles.
pub struct TexelSet {
    /// Radiance of each texel (sanitised).
    pub radiance: Vec<Vec3>,
    /// Unit direction of each texel's centre.
    pub dir: Vec<Vec3>,
    /// Solid angle of each texel (sr).
    pub solid_angle: Vec<f64>,
}

impl TexelSet {
    /// The texels of a cube map (exact solid angles).
    pub(crate) fn of_cube(c: &CubeMap) -> TexelSet {
        let n = c.size();
        let mut t = TexelSet { radiance: c.texels().to_vec(), dir: Vec::new(), solid_angle: Vec::new() };
        for f in 0..6 {
            for y in 0..n {
                for x in 0..n {
                    t.dir.push(c.texel_dir(f, x, y));
                    t.solid_angle.push(c.texel_solid_angle(x, y) as f64);
                }
            }
        }
        t
    }

    /// The texels of a probe in its own mapping: exact rows for lat-long, 4×4-supersampled
    /// Jacobians (zero outside the disk) for angular and mirror-ball maps, exact for cube
    /// layouts; an OpenEXR strip goes through its cube map.
    pub fn of_source(src: &ProbeSource) -> TexelSet {
        if let Some(c) = &src.cube {
            return TexelSet::of_cube(c);
        }
        let img = &src.image;
        let (w, h) = (img.width, img.height);
        match src.mapping {
            Mapping::Latlong => {
                let mut t = TexelSet {
                    radiance: img.pixels.clone(),
                    dir: Vec::with_capacity(w * h),
                    solid_angle: Vec::with_capacity(w * h),
                };
                for y in 0..h {
                    let (t0, t1) = (PI * y as f64 / h as f64, PI * (y + 1) as f64 / h as f64);
                    let dw = 2.0 * PI / w as f64 * (t0.cos() - t1.cos());
                    for x in 0..w {
                        let uv = Vec2::new((x as f32 + 0.5) / w as f32, (y as f32 + 0.5) / h as f32);
                        t.dir.push(mapping::latlong_uv_to_dir(uv));
                        t.solid_angle.push(dw);
                    }
                }
                t
            }
            Mapping::Angular | Mapping::Sphere => {
                let ang = src.mapping == Mapping::Angular;
                let mut t = TexelSet { radiance: Vec::new(), dir: Vec::new(), solid_angle: Vec::new() };
                let k = 4;
                for y in 0..h {
                    for x in 0..w {
                        let mut jac = 0.0f64;
                        let mut dsum = Vec3::ZERO;
                        for j in 0..k {
                            for i in 0..k {
                                let uv = Vec2::new(
                                    (x as f32 + (i as f32 + 0.5) / k as f32) / w as f32,
                                    (y as f32 + (j as f32 + 0.5) / k as f32) / h as f32,
                                );
                                let (d, jv) = if ang {
                                    (mapping::angular_uv_to_dir(uv), mapping::angular_jacobian(uv))
                                } else {
                                    (mapping::sphere_uv_to_dir(uv), mapping::sphere_jacobian(uv))
                                };
                                if let Some(d) = d {
                                    jac += jv as f64;
                                    dsum += d;
                                }
                            }
                        }
                        if jac > 0.0 {
                            t.radiance.push(img.get(x, y));
                            t.dir.push(dsum.normalize_or(Vec3::Z));
                            t.solid_angle.push(jac / (k * k) as f64 / (w * h) as f64);
                        }
                    }
                }
                t
            }
            _ => TexelSet::of_cube(&src.to_cube(None, 0.0)),
        }
    }

    /// `∫ L dω` per channel.
    pub fn power(&self) -> [f64; 3] {
        let mut p = [0.0; 3];
        for (l, w) in self.radiance.iter().zip(&self.solid_angle) {
            for c in 0..3 {
                p[c] += l[c] as f64 * w;
            }
        }
        p
    }
}

/// Everything `relight info` reports, serialisable as its `--json` output.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ProbeInfo {
    /// The file read.
    pub file: String,
    /// File format.
    pub format: crate::image::io::FileFormat,
    /// Stored width.
    pub width: usize,
    /// Stored height.
    pub height: usize,
    /// Mapping (decided or given).
    pub mapping: Mapping,
    /// Channels and sample type, e.g. `"RGB half"`.
    pub channels: String,
    /// File compression.
    pub compression: String,
    /// Minimum finite value per channel, as stored.
    pub min: [f64; 3],
    /// Maximum finite value per channel, as stored.
    pub max: [f64; 3],
    /// Mean finite value per channel, as stored (per pixel, unweighted).
    pub mean: [f64; 3],
    /// NaN channel values (replaced by 0).
    pub nan_count: u64,
    /// Infinite channel values (replaced by 0).
    pub inf_count: u64,
    /// Negative channel values (replaced by 0).
    pub negative_count: u64,
    /// Dynamic range in stops, `log2(luminance_high / luminance_low)`.
    pub dynamic_range_stops: f64,
    /// The 1st percentile of the luminance of the texels that are not black, weighted by solid
    /// angle: the dark end of the range, robust to a few near-black texels.
    pub luminance_low: f64,
    /// The 99.999th percentile of the same: the bright end, robust to a few hot texels. The
    /// brightest 0.001% of the sphere is 1.3e-4 sr, about twice the sun's disc, so a sun of
    /// the real sun's size still sets it.
    pub luminance_high: f64,
    /// `∫ L dω` over the sphere per channel (radiance units × sr).
    pub power: [f64; 3],
    /// Irradiance on an upward-facing surface, `∫ L max(0, d·Y) dω`, per channel.
    pub irradiance_up: [f64; 3],
    /// Unit direction of the brightest texel (world frame, +Y up).
    pub brightest_direction: [f32; 3],
    /// Azimuth of the brightest direction in degrees: 0 = -Z (forward), 90 = +X, clockwise seen from above.
    pub brightest_azimuth_deg: f64,
    /// Elevation of the brightest direction in degrees above the horizon.
    pub brightest_elevation_deg: f64,
    /// Fraction of the luminous power in the brightest 1% of the sphere's solid angle.
    pub sun_fraction: f64,
}

/// The percentile of the non-black texels' luminance that [`ProbeInfo::luminance_low`] reports.
pub const LOW_PERCENTILE: f64 = 1.0;
/// The percentile that [`ProbeInfo::luminance_high`] reports.
pub const HIGH_PERCENTILE: f64 = 99.999;

/// The `p`th percentile (0–100) of the positive luminances in `order` (luminance, solid angle;
/// sorted brightest first), each weighted by its solid angle; 0 when no texel is positive.
fn weighted_percentile(order: &[(f32, f64)], p: f64) -> f64 {
    let positive = || order.iter().rev().filter(|(y, _)| *y > 0.0);
    let total: f64 = positive().map(|(_, w)| w).sum();
    let target = total * p / 100.0;
    let mut acc = 0.0;
    let mut last = 0.0;
    for &(y, w) in positive() {
        acc += w;
        last = y as f64;
        if acc >= target {
            break;
        }
    }
    last
}

/// Computes the report for a probe source.
pub fn probe_info(src: &ProbeSource) -> ProbeInfo {
    let t = TexelSet::of_source(src);
    let power = t.power();
    let mut irr = [0.0; 3];
    let mut best = (f32::NEG_INFINITY, Vec3::Y);
    let mut order: Vec<(f32, f64)> = Vec::with_capacity(t.radiance.len());
    for ((l, d), w) in t.radiance.iter().zip(&t.dir).zip(&t.solid_angle) {
        let cos = d.y.max(0.0) as f64;
        for c in 0..3 {
            irr[c] += l[c] as f64 * cos * w;
        }
        let y = luminance(*l);
        if y > best.0 {
            best = (y, *d);
        }
        order.push((y, *w));
    }
    // Brightest 1% of the sphere: sort by radiance, take texels until their solid angle
    // reaches 4π/100 (the last one partially).
    order.sort_by(|a, b| b.0.total_cmp(&a.0));
    let total: f64 = order.iter().map(|(y, w)| *y as f64 * w).sum();
    let target = 4.0 * PI / 100.0;
    let (mut acc_w, mut acc_p) = (0.0, 0.0);
    for &(y, w) in &order {
        let take = w.min(target - acc_w);
        if take <= 0.0 {
            break;
        }
        acc_w += take;
        acc_p += y as f64 * take;
    }
    let (low, high) = (weighted_percentile(&order, LOW_PERCENTILE), weighted_percentile(&order, HIGH_PERCENTILE));
    let d = best.1;
    let az = (d.x as f64).atan2(-d.z as f64).to_degrees().rem_euclid(360.0);
    let el = (d.y as f64).clamp(-1.0, 1.0).asin().to_degrees();
    ProbeInfo {
        file: src.path.display().to_string(),
        format: src.file.format,
        width: src.file.width,
        height: src.file.height,
        mapping: src.mapping,
        channels: src.file.channels.clone(),
        compression: src.file.compression.clone(),
        min: src.raw.min,
        max: src.raw.max,
        mean: src.raw.mean,
        nan_count: src.raw.bad.nan,
        inf_count: src.raw.bad.inf,
        negative_count: src.raw.bad.negative,
        dynamic_range_stops: if low > 0.0 { (high / low).log2() } else { 0.0 },
        luminance_low: low,
        luminance_high: high,
        power,
        irradiance_up: irr,
        brightest_direction: d.to_array(),
        brightest_azimuth_deg: az,
        brightest_elevation_deg: el,
        sun_fraction: if total > 0.0 { acc_p / total } else { 0.0 },
    }
}
