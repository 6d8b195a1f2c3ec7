//! Lights: the environment light (every cube texel a light, importance-sampled in proportion
//! to its power) and, with rendering, area and punctual lights and the light selector.

pub mod area;
pub mod env;
pub mod env_bins;
pub mod punctual;

pub use env::{EnvLight, EnvLightOptions, EnvSample, Facing};

/// How the renderer chooses between the environment and the area lights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LightSelect {
    /// In proportion to their estimated power, with a floor of 5% for each.
    #[default]
    Power,
    /// Half and half.
    Uniform,
}

/// The least share of light samples that [`LightSelect::Power`] leaves to the environment or to
/// the area lights when both are present (defensive, like the environment's own
/// [`env_bins::DEFENSIVE`]: the flux is a scene-wide estimate, and some points see mostly the
/// light it ranks lower).
pub const MIN_SHARE: f32 = 0.05;

/// Probability of choosing the environment (the area lights get the rest).
///
/// [`LightSelect::Power`] weighs each by the flux it sends into the scene, as pbrt-v4's
/// power light sampler does (pbrt-v4 `ImageInfiniteLight::Phi`, `DiffuseAreaLight::Phi`): the
/// environment's through the scene's bounding sphere of radius `R`, whose cross-section
/// `π R²` faces every direction, `Φ_env = π R² · luminance(∫ L dω)`; the area lights'
/// `Σ π A luminance(Le)` (twice for two-sided ones). Each keeps at least [`MIN_SHARE`].
///
/// Without the factor π in the environment's flux the area lights would get π times their
/// share. With it, at equal spp (the same seeds with and without, relMSE against 2048-spp
/// references): the demo (its emissive panel under the forest probe, 256×144, 1 spp × 4
/// paths, 64 seeds) p_env 0.88 → 0.95, relMSE 0.0729 → 0.0666 (difference −0.0063 ± 0.0002),
/// the same time; the real-data Cornell box (under the same probe, 128², 4 spp) p_env 0.155 →
/// 0.366, 0.0292 → 0.0213 (−0.0079 ± 0.0001) for 10% more time, where 0.55 gave the same error
/// for 16% more time (`docs/design.md`, "Light selection").
pub(crate) fn env_probability(select: LightSelect, env_power_lum: f64, area_power: f64, scene_radius: f32) -> f32 {
    let has_env = env_power_lum > 0.0;
    let has_area = area_power > 0.0;
    match (has_env, has_area) {
        (false, false) => 0.0,
        (true, false) => 1.0,
        (false, true) => 0.0,
        (true, true) => match select {
            LightSelect::Uniform => 0.5,
            LightSelect::Power => {
                let pe = std::f64::consts::PI * env_power_lum * (scene_radius as f64).powi(2);
                ((pe / (pe + area_power)) as f32).clamp(MIN_SHARE, 1.0 - MIN_SHARE)
            }
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn the_power_choice_weighs_each_light_by_its_flux_into_the_scene() {
        // A uniform environment of radiance 1 (∫ L dω = 4π) around a scene of radius 2 sends
        // π R² · 4π = 16π² through the bounding sphere; an area light of the same flux gets half.
        let env = 4.0 * PI;
        let p = env_probability(LightSelect::Power, env, 16.0 * PI * PI, 2.0);
        assert!((p - 0.5).abs() < 1e-6, "{p}");
        let p = env_probability(LightSelect::Power, env, 48.0 * PI * PI, 2.0);
        assert!((p - 0.25).abs() < 1e-6, "{p}");
        // The floor for each, and the cases with one kind of light or none.
        assert_eq!(env_probability(LightSelect::Power, env, 1e-9, 2.0), 1.0 - MIN_SHARE);
        assert_eq!(env_probability(LightSelect::Power, 1e-9, 1e9, 2.0), MIN_SHARE);
        assert_eq!(env_probability(LightSelect::Power, env, 0.0, 2.0), 1.0);
        assert_eq!(env_probability(LightSelect::Power, 0.0, 1.0, 2.0), 0.0);
        assert_eq!(env_probability(LightSelect::Power, 0.0, 0.0, 2.0), 0.0);
        assert_eq!(env_probability(LightSelect::Uniform, env, 1e-9, 2.0), 0.5);
    }
}
