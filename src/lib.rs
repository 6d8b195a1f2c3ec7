//! relight: a CPU path tracer for image-based lighting.
//!
//! The library does the work; the `relight` binary (`src/main.rs`, `src/cli/`) parses
//! arguments and reports.
//! Data flow: probe file → [`image`] → [`probe`] (cube map) → [`light`] (environment light with
//! importance sampling over every texel) → integrator.

// Index loops over colour channels and CDF entries read better than iterator chains here.
#![allow(clippy::needless_range_loop)]
#![warn(missing_docs)]

pub mod error;
pub mod image;
pub mod input;

pub use error::{Error, Result};
pub mod accel;
pub mod bsdf;
pub mod budget;
pub mod capture;
pub mod compare;
pub mod cube;
pub mod intdiv;
pub mod integrator;
pub mod light;
pub mod mem;
pub mod probe;
pub mod render;
pub mod sampling;
pub mod scene;
