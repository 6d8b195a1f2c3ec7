//! Light probes: the mappings (lat-long, angular, mirror ball, cube layouts), the in-memory
//! [`CubeMap`] every input is converted to, area-correct resampling, loading with mapping
//! detection, and the statistics `relight info` prints. Knows nothing of rendering.

pub mod cubemap;
pub mod layout;
pub mod load;
pub mod mapping;
pub mod resample;
pub mod source;
pub mod stats;

pub use cubemap::CubeMap;
pub use load::{load_probe, read_probe_source, ProbeSource};

/// An environment-map mapping (layout of directions in an image).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mapping {
    /// Equirectangular, 2:1.
    Latlong,
    /// Debevec angular map (light probe), square.
    Angular,
    /// Mirror ball (sphere map) seen along -Z, square.
    Sphere,
    /// Horizontal cube cross, 4:3.
    Cross,
    /// Vertical cube cross, 3:4.
    Vcross,
    /// OpenEXR cube map: six faces stacked vertically (+X, -X, +Y, -Y, +Z, -Z in OpenEXR's frame), 1:6.
    Strip,
    /// Six files with suffixes `_px _nx _py _ny _pz _nz`.
    Faces,
}

impl Mapping {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Mapping::Latlong => "latlong",
            Mapping::Angular => "angular",
            Mapping::Sphere => "sphere",
            Mapping::Cross => "cross",
            Mapping::Vcross => "vcross",
            Mapping::Strip => "strip",
            Mapping::Faces => "faces",
        }
    }

    /// The image size `(width, height)` of this mapping for cube face size `n`.
    pub fn image_size(self, n: usize) -> (usize, usize) {
        match self {
            Mapping::Latlong => (4 * n, 2 * n),
            Mapping::Angular | Mapping::Sphere => (4 * n, 4 * n),
            Mapping::Cross => (4 * n, 3 * n),
            Mapping::Vcross => (3 * n, 4 * n),
            Mapping::Strip => (n, 6 * n),
            Mapping::Faces => (n, n),
        }
    }
}

/// The input mapping: a fixed one, or `auto` (OpenEXR `envmap` attribute, then aspect ratio).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum InputMapping {
    /// Decide from the `envmap` attribute, the file name (`_px` etc.) or the aspect ratio.
    #[default]
    Auto,
    /// Equirectangular, 2:1.
    Latlong,
    /// Debevec angular map, square.
    Angular,
    /// Mirror ball, square.
    Sphere,
    /// Horizontal cross, 4:3.
    Cross,
    /// Vertical cross, 3:4.
    Vcross,
    /// OpenEXR vertical strip of six faces, 1:6.
    Strip,
    /// Six files `_px _nx _py _ny _pz _nz`.
    Faces,
}

impl InputMapping {
    /// The fixed mapping, or `None` for auto.
    pub fn fixed(self) -> Option<Mapping> {
        Some(match self {
            InputMapping::Auto => return None,
            InputMapping::Latlong => Mapping::Latlong,
            InputMapping::Angular => Mapping::Angular,
            InputMapping::Sphere => Mapping::Sphere,
            InputMapping::Cross => Mapping::Cross,
            InputMapping::Vcross => Mapping::Vcross,
            InputMapping::Strip => Mapping::Strip,
            InputMapping::Faces => Mapping::Faces,
        })
    }
}
