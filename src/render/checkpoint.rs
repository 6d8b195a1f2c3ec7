//! Checkpoints: the film's sums and sample count with a key of the render settings, so that a
//! resumed render continues exactly where it stopped. Format (little-endian): `RLCKPT02`,
//! key length u32, key bytes (UTF-8 JSON), width u32, height u32, spp u32, first sample u32,
//! `3 · width · height` f64 sums, then a u64 checksum (FNV-1a, 64 bits) of every byte before
//! it, so that a damaged or edited file is refused rather than resumed into a wrong image.
use super::Film;
use crate::integrator::{Strategy, ESTIMATOR_VERSION};
use crate::light::LightSelect;
use crate::probe::InputMapping;
use crate::sampling::sobol::SamplerKind;
use crate::{Error, Result};
use glam::DVec3;
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 8] = b"RLCKPT02";

/// The checkpoint format before it had a checksum.
const MAGIC_V1: &[u8; 8] = b"RLCKPT01";

/// FNV-1a, 64 bits (Fowler, Noll and Vo; offset basis 0xcbf29ce484222325, prime
/// 0x100000001b3): the checkpoint's checksum. Not cryptographic: it catches damage and edits
/// that forget it.
pub fn checksum(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// Writes a checkpoint atomically.
pub fn save(path: &Path, film: &Film, key: &str) -> Result<()> {
    crate::image::atomic::write_atomic(path, |w| {
        let mut b = Vec::with_capacity(32 + key.len() + film.sum.len() * 24);
        b.extend_from_slice(MAGIC);
        b.extend_from_slice(&(key.len() as u32).to_le_bytes());
        b.extend_from_slice(key.as_bytes());
        for v in [film.width as u32, film.height as u32, film.spp, film.first_sample] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for s in &film.sum {
            for c in s.to_array() {
                b.extend_from_slice(&c.to_le_bytes());
            }
        }
        b.extend_from_slice(&checksum(&b).to_le_bytes());
        w.write_all(&b).map_err(|e| Error::io(path, e))
    })
}

/// Reads a checkpoint; returns the film and its key. Sizes are checked against the file's
/// length before anything is allocated.
pub fn load(path: &Path) -> Result<(Film, String)> {
    let b = crate::input::read_input(path)?;
    load_bytes(&b, path)
}

/// Reads a checkpoint held in memory; `path` is used in messages.
pub fn load_bytes(b: &[u8], path: &Path) -> Result<(Film, String)> {
    let bad = |m: &str| Error::format(path, format!("not a relight checkpoint: {m}"));
    if b.len() >= 8 && &b[..8] == MAGIC_V1 {
        return Err(bad("made by an older relight (no checksum): render again without --resume"));
    }
    if b.len() < 12 || &b[..8] != MAGIC {
        return Err(bad("wrong magic"));
    }
    let u32_at = |o: usize| -> Result<u32> {
        b.get(o..o + 4).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]])).ok_or_else(|| bad("truncated"))
    };
    let klen = u32_at(8)? as usize;
    let key = b.get(12..12 + klen).ok_or_else(|| bad("truncated key"))?;
    let key = String::from_utf8(key.to_vec()).map_err(|_| bad("key is not UTF-8"))?;
    let o = 12 + klen;
    let (w, h, spp, first) = (u32_at(o)? as usize, u32_at(o + 4)? as usize, u32_at(o + 8)?, u32_at(o + 12)?);
    // Checked: a hostile size whose byte count wraps around must not pass the length test
    // (found by fuzzing: 2^31 × 0x72758080 pixels × 24 bytes wrapped to the file's length).
    let need = w.checked_mul(h).and_then(|n| n.checked_mul(24)).ok_or_else(|| bad("size overflows"))?;
    let n = need / 24;
    let data = b.get(o + 16..).unwrap_or(&[]);
    if n == 0 || data.len() != need + 8 {
        return Err(bad(&format!("{w}×{h} needs {need} bytes of sums and 8 of checksum, the file has {}", data.len())));
    }
    let (data, stored) = data.split_at(need);
    let sealed = b.len() - 8;
    if checksum(&b[..sealed]).to_le_bytes() != stored {
        return Err(bad("the checksum does not match: the file is damaged or was edited"));
    }
    let f = |i: usize| f64::from_le_bytes(data[i * 8..i * 8 + 8].try_into().unwrap_or([0; 8]));
    let sum: Vec<DVec3> = (0..n).map(|i| DVec3::new(f(3 * i), f(3 * i + 1), f(3 * i + 2))).collect();
    if let Some(i) = sum.iter().position(|s| !s.is_finite()) {
        return Err(bad(&format!("pixel {i} has a sum that is not finite")));
    }
    if spp == 0 {
        return Err(bad("it holds no samples"));
    }
    Ok((Film { width: w, height: h, sum, spp, first_sample: first }, key))
}

/// Checks that a loaded checkpoint continues the render asked for: the same image size, and
/// fewer samples than `--spp` (more would not be a continuation).
pub fn check_resume(film: &Film, path: &Path, width: usize, height: usize, spp: u32) -> Result<()> {
    if (film.width, film.height) != (width, height) {
        return Err(Error::format(
            path,
            format!("the checkpoint is {}×{}, the render is {width}×{height} (--size)", film.width, film.height),
        ));
    }
    if film.spp > spp {
        return Err(Error::format(
            path,
            format!("the checkpoint already holds {} spp, more than --spp {spp}", film.spp),
        ));
    }
    Ok(())
}

/// Everything that changes a render's image, as a checkpoint's key records it: a checkpoint
/// resumes only a render whose key is the same, in a relight whose estimators render those
/// settings the same way ([`ESTIMATOR_VERSION`]).
#[derive(Clone, Debug)]
pub struct RenderKey<'a> {
    /// The scene file (`None`: the built-in demo).
    pub scene: Option<&'a Path>,
    /// The probe file (`None`: the built-in probe).
    pub probe: Option<&'a Path>,
    /// The probe's mapping as given.
    pub probe_mapping: InputMapping,
    /// Probe rotation about +Y, degrees.
    pub rotate_y: f32,
    /// Probe radiance scale.
    pub probe_intensity: f32,
    /// The background as given (`probe`, `black`, `R,G,B`).
    pub background: &'a str,
    /// The camera as given: glTF camera, eye, target.
    pub camera: [Option<&'a str>; 3],
    /// Field of view override, degrees.
    pub fov: Option<f32>,
    /// Image size.
    pub size: (usize, usize),
    /// Seed.
    pub seed: u64,
    /// Maximum path segments.
    pub max_depth: u32,
    /// Estimator.
    pub strategy: Strategy,
    /// Light selection.
    pub light_select: LightSelect,
    /// Random numbers.
    pub sampler: SamplerKind,
    /// Paths per camera sample.
    pub split: u32,
    /// Whether edge pixels take camera samples instead of paths.
    pub split_edges: bool,
    /// Caustic photons per pixel and sample.
    pub photons: f32,
    /// Paths past sharp chains.
    pub fork: u32,
}

impl RenderKey<'_> {
    /// The key as stored in a checkpoint: one JSON object, its keys sorted.
    pub fn to_key_string(&self) -> String {
        let path = |p: Option<&Path>| p.map(|p| p.display().to_string());
        let mut key = serde_json::json!({
            "scene": path(self.scene), "probe": path(self.probe),
            "probe_mapping": format!("{:?}", self.probe_mapping), "rotate_y": self.rotate_y,
            "probe_intensity": self.probe_intensity, "background": self.background, "camera": self.camera,
            "fov": self.fov, "size": [self.size.0, self.size.1], "seed": self.seed, "max_depth": self.max_depth,
            "strategy": self.strategy.name(), "light_select": format!("{:?}", self.light_select),
            "sampler": format!("{:?}", self.sampler),
        });
        if self.split != 1 {
            // Only when set, so that the key of a render without splitting keeps its old form.
            key["split"] = self.split.into();
            if self.split_edges {
                key["split_edges"] = true.into();
            }
        }
        key["estimator"] = ESTIMATOR_VERSION.into();
        key["photons"] = self.photons.into();
        key["fork"] = self.fork.into();
        key.to_string()
    }
}
