//! Lights: the environment light (every cube texel a light, importance-sampled in proportion
//! to its power) and, with rendering, area and punctual lights and the light selector.

pub mod area;
pub mod env;
pub mod env_bins;

pub use env::{EnvLight, EnvLightOptions, EnvSample, Facing};

/// How the renderer chooses between the environment and the area lights.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LightSelect {
    /// In proportion to their estimated power, with a floor of 10% for each.
    #[default]
    Power,
    /// Half and half.
    Uniform,
}

/// Probability of choosing the environment (the area lights get the rest).
///
/// The environment's power is estimated as the flux it sends through a disc of the scene's
/// bounding radius, `π R² · luminance(∫ L dω) / (4π) · 4` (i.e. `R² · luminance(∫L dω)`), the
/// area lights' as `Σ π A luminance(Le)`.
pub fn env_probability(select: LightSelect, env_power_lum: f64, area_power: f64, scene_radius: f32) -> f32 {
    let has_env = env_power_lum > 0.0;
    let has_area = area_power > 0.0;
    match (has_env, has_area) {
        (false, false) => 0.0,
        (true, false) => 1.0,
        (false, true) => 0.0,
        (true, true) => match select {
            LightSelect::Uniform => 0.5,
            LightSelect::Power => {
                let pe = env_power_lum * (scene_radius as f64).powi(2);
                ((pe / (pe + area_power)) as f32).clamp(0.1, 0.9)
            }
        },
    }
}
