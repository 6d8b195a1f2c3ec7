//! Display transforms for PNG output: exposure, a tonemapping curve, then the sRGB
//! transfer function (IEC 61966-2-1).

use glam::{Mat3, Vec3};

/// A tonemapping operator, applied to linear scene-referred RGB after exposure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Tonemap {
    /// Clamp to [0, 1] (no curve).
    #[default]
    None,
    /// ACES filmic fit (Stephen Hill's RRT+ODT fit, with its sRGB↔ACES matrices).
    Aces,
    /// AgX (Troy Sobotka), with the common 6th-order polynomial contrast approximation.
    Agx,
    /// Khronos PBR Neutral (Khronos 3D Commerce tone mapper, 2024).
    KhronosNeutral,
}

/// The sRGB encoding of a linear value in [0, 1] (IEC 61966-2-1).
#[inline]
pub fn srgb_encode(x: f32) -> f32 {
    let x = x.clamp(0.0, 1.0);
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// The linear value of an sRGB-encoded value in [0, 1] (IEC 61966-2-1).
#[inline]
pub(crate) fn srgb_decode(x: f32) -> f32 {
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

fn aces(c: Vec3) -> Vec3 {
    // Hill's fit: rows of the matrices below, applied as M · v.
    let input =
        Mat3::from_cols_array(&[0.59719, 0.07600, 0.02840, 0.35458, 0.90834, 0.13383, 0.04823, 0.01566, 0.83777]);
    let output =
        Mat3::from_cols_array(&[1.60475, -0.10208, -0.00327, -0.53108, 1.10813, -0.07276, -0.07367, -0.00605, 1.07602]);
    let v = input * c;
    let a = v * (v + 0.024_578_6) - 0.000_090_537;
    let b = v * (0.983_729 * v + 0.432_951) + 0.238_081;
    (output * (a / b)).clamp(Vec3::ZERO, Vec3::ONE)
}

fn agx(c: Vec3) -> Vec3 {
    // Column-major, as in the GLSL reference.
    let m = Mat3::from_cols_array(&[
        0.842_479_06,
        0.042_328_24,
        0.042_375_655,
        0.078_433_6,
        0.878_468_6,
        0.078_433_6,
        0.079_223_745,
        0.079_166_13,
        0.879_143,
    ]);
    let m_inv = Mat3::from_cols_array(&[
        1.196_879,
        -0.052_896_85,
        -0.052_971_635,
        -0.098_020_88,
        1.151_903_1,
        -0.098_043_45,
        -0.099_029_74,
        -0.098_961_18,
        1.151_073_7,
    ]);
    let (min_ev, max_ev) = (-12.473_93_f32, 4.026_069_f32);
    let v = m * c.max(Vec3::splat(1e-10));
    let v = v.to_array().map(|x| {
        let t = (x.log2().clamp(min_ev, max_ev) - min_ev) / (max_ev - min_ev);
        let (t2, t4) = (t * t, t * t * t * t);
        15.5 * t4 * t2 - 40.14 * t4 * t + 31.96 * t4 - 6.868 * t2 * t + 0.4298 * t2 + 0.1191 * t - 0.00232
    });
    let v = m_inv * Vec3::from_array(v);
    // The curve's output is display-encoded with a 2.2 gamma: return to linear.
    v.max(Vec3::ZERO).powf(2.2).min(Vec3::ONE)
}

fn khronos_neutral(mut c: Vec3) -> Vec3 {
    const START: f32 = 0.8 - 0.04;
    const DESAT: f32 = 0.15;
    let x = c.min_element();
    let offset = if x < 0.08 { x - 6.25 * x * x } else { 0.04 };
    c -= Vec3::splat(offset);
    let peak = c.max_element();
    if peak < START {
        return c.clamp(Vec3::ZERO, Vec3::ONE);
    }
    let d = 1.0 - START;
    let new_peak = 1.0 - d * d / (peak + d - START);
    c *= new_peak / peak;
    let g = 1.0 - 1.0 / (DESAT * (peak - new_peak) + 1.0);
    c.lerp(Vec3::splat(new_peak), g).clamp(Vec3::ZERO, Vec3::ONE)
}

impl Tonemap {
    /// Maps linear scene RGB (after exposure) to linear display RGB in [0, 1].
    pub(crate) fn apply(self, c: Vec3) -> Vec3 {
        let c = c.max(Vec3::ZERO);
        match self {
            Tonemap::None => c.min(Vec3::ONE),
            Tonemap::Aces => aces(c),
            Tonemap::Agx => agx(c),
            Tonemap::KhronosNeutral => khronos_neutral(c),
        }
    }
}

/// Exposure, tonemap and sRGB-encode one pixel to 8-bit.
#[inline]
pub(crate) fn to_srgb8(c: Vec3, exposure_scale: f32, tonemap: Tonemap) -> [u8; 3] {
    let c = if c.is_finite() { c } else { Vec3::ZERO };
    let d = tonemap.apply(c * exposure_scale);
    d.to_array().map(|x| (srgb_encode(x) * 255.0 + 0.5) as u8)
}

/// The luminance a scene's log-average maps to under [`auto_exposure`]: middle grey.
pub const MIDDLE_GREY: f32 = 0.18;

/// The exposure in stops that brings an image's log-average luminance to [`MIDDLE_GREY`]
/// (Reinhard et al. 2002, "Photographic tone reproduction": the key `exp(mean ln Y)`). Only
/// pixels with a finite, positive luminance count, so a black background does not darken the
/// estimate; an image with none gets 0. The result is clamped to ±64 stops.
pub fn auto_exposure(pixels: &[Vec3]) -> f32 {
    let (mut sum, mut n) = (0f64, 0u64);
    for &p in pixels {
        let y = super::luminance(p);
        if y.is_finite() && y > 0.0 {
            sum += (y as f64).ln();
            n += 1;
        }
    }
    if n == 0 {
        return 0.0;
    }
    let key = (sum / n as f64).exp();
    ((MIDDLE_GREY as f64 / key).log2() as f32).clamp(-64.0, 64.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip_and_known_values() {
        // 0.5 linear is 0.7354 in sRGB (IEC 61966-2-1); 0.18 is 0.4613.
        assert!((srgb_encode(0.5) - 0.735_357).abs() < 1e-5);
        assert!((srgb_encode(0.18) - 0.461_356).abs() < 1e-5);
        for i in 0..=100 {
            let x = i as f32 / 100.0;
            assert!((srgb_decode(srgb_encode(x)) - x).abs() < 1e-5);
        }
    }

    #[test]
    fn tonemaps_are_monotone_and_bounded() {
        for t in [Tonemap::None, Tonemap::Aces, Tonemap::Agx, Tonemap::KhronosNeutral] {
            let mut prev = -1.0;
            for i in 0..200 {
                let x = (i as f32 / 20.0 - 6.0).exp2();
                let y = t.apply(Vec3::splat(x)).x;
                assert!((0.0..=1.0).contains(&y), "{t:?} {x} -> {y}");
                assert!(y >= prev - 1e-6, "{t:?} not monotone at {x}");
                prev = y;
            }
        }
        // Khronos neutral leaves mid-grey values below its compression start alone (minus the
        // fixed 0.04 toe offset for x >= 0.08).
        let c = Tonemap::KhronosNeutral.apply(Vec3::splat(0.5));
        assert!((c.x - 0.46).abs() < 1e-6);
    }
}
