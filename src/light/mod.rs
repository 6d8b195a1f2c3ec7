//! Lights: the environment light (every cube texel a light, importance-sampled in proportion
//! to its power) and, with rendering, area and punctual lights and the light selector.

pub mod env;

pub use env::{EnvLight, EnvLightOptions, EnvSample};
