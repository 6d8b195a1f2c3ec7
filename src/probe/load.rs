//! Reading a probe file (or six face files), deciding its mapping, sanitising it and
//! converting it to the in-memory cube map.

use super::layout::{cross_to_cube, face_paths, has_face_suffix};
use super::mapping::{CrossLayout, HCROSS, VCROSS};
use super::resample::to_cube;
use super::source::Source;
use super::{CubeMap, InputMapping, Mapping};
use crate::image::io::{read_image, EnvmapAttr, FileInfo};
use crate::image::{luminance, Image, Limits, SanitizeCounts};
use crate::{Error, Result};
use std::path::{Path, PathBuf};

/// Per-channel statistics of the file's values as stored (before sanitising; NaN and Inf
/// are left out of min/max/mean).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RawStats {
    /// Minimum finite value per channel.
    pub min: [f64; 3],
    /// Maximum finite value per channel.
    pub max: [f64; 3],
    /// Mean finite value per channel.
    pub mean: [f64; 3],
    /// NaN, Inf and negative counts (channel values), which sanitising replaced by 0.
    pub bad: SanitizeCounts,
}

impl RawStats {
    fn of(images: &[&Image]) -> RawStats {
        RawStats::of_domain(images, |_, _| true)
    }

    /// The statistics of the texels for which `inside(x, y)` holds: the map's own domain,
    /// without the black outside an angular map's or a mirror ball's disk or a cross's faces.
    fn of_domain(images: &[&Image], inside: impl Fn(usize, usize) -> bool) -> RawStats {
        let mut s = RawStats { min: [f64::INFINITY; 3], max: [f64::NEG_INFINITY; 3], ..Default::default() };
        let mut n = [0u64; 3];
        for img in images {
            for (i, p) in img.pixels.iter().enumerate() {
                if !inside(i % img.width.max(1), i / img.width.max(1)) {
                    continue;
                }
                for c in 0..3 {
                    let v = p[c];
                    if v.is_nan() {
                        s.bad.nan += 1;
                    } else if v.is_infinite() || v > crate::image::MAX_VALUE {
                        s.bad.inf += 1;
                    } else {
                        if v < 0.0 {
                            s.bad.negative += 1;
                        }
                        let v = v as f64;
                        s.min[c] = s.min[c].min(v);
                        s.max[c] = s.max[c].max(v);
                        s.mean[c] += v;
                        n[c] += 1;
                    }
                }
            }
        }
        for c in 0..3 {
            if n[c] > 0 {
                s.mean[c] /= n[c] as f64;
            } else {
                s.min[c] = 0.0;
                s.max[c] = 0.0;
            }
        }
        s
    }
}

/// A probe as read from disk: the sanitised image in its own mapping, plus facts for `info`.
#[derive(Clone, Debug)]
pub struct ProbeSource {
    /// The file (for faces: the first face file).
    pub path: PathBuf,
    /// The mapping that was decided or given.
    pub mapping: Mapping,
    /// File facts (format, size, channels, compression).
    pub file: FileInfo,
    /// Statistics of the stored values.
    pub raw: RawStats,
    /// The sanitised image (for faces: unused and empty).
    pub image: Image,
    /// For cube layouts (cross, vcross, faces): the exact cube map.
    pub cube: Option<CubeMap>,
}

fn decide_mapping(path: &Path, img: &Image, info: &FileInfo) -> Result<Mapping> {
    if info.envmap == Some(EnvmapAttr::LatLong) {
        return Ok(Mapping::Latlong);
    }
    if info.envmap == Some(EnvmapAttr::Cube) {
        return Ok(Mapping::Strip);
    }
    let (w, h) = (img.width, img.height);
    if w == 2 * h {
        Ok(Mapping::Latlong)
    } else if 3 * w == 4 * h {
        check_cross_cells(path, img, &HCROSS, "4:3", Mapping::Cross)
    } else if 4 * w == 3 * h {
        check_cross_cells(path, img, &VCROSS, "3:4", Mapping::Vcross)
    } else if h == 6 * w {
        Ok(Mapping::Strip)
    } else if w == h {
        Err(Error::format(
            path,
            format!("{w}×{h} is square: an angular map or a mirror ball? {NAME_IT}: angular or sphere"),
        ))
    } else {
        Err(Error::format(
            path,
            format!(
                "cannot tell the mapping of a {w}×{h} image (expected 2:1 lat-long, 4:3 cross, \
                 3:4 vertical cross or 1:6 strip); {NAME_IT}"
            ),
        ))
    }
}

/// Most of the image's luminance that the cells outside a cross may hold for the image to be
/// taken for a cross by its shape alone: 0.1%, which lets the noise of a JPEG or a
/// compressed EXR through but no picture.
const CROSS_UNUSED_SHARE: f64 = 1e-3;

/// `mapping` if the cells of `layout` that hold no face are black (or nearly: see
/// [`CROSS_UNUSED_SHARE`]); otherwise an error asking for `--from`, since any 4:3 or 3:4
/// image (a render, a photo) has a cross's shape.
fn check_cross_cells(path: &Path, img: &Image, layout: &CrossLayout, shape: &str, mapping: Mapping) -> Result<Mapping> {
    let n = img.width / layout.cols;
    debug_assert!(matches!(mapping, Mapping::Cross | Mapping::Vcross));
    if n == 0 || n * layout.cols != img.width || n * layout.rows != img.height {
        return Ok(mapping); // cross_to_cube names the size problem
    }
    let (mut unused, mut total) = (0f64, 0f64);
    for y in 0..img.height {
        for x in 0..img.width {
            let l = luminance(img.get(x, y));
            // NaN, infinite and negative texels are sanitised later; they carry no light here.
            let l = if l.is_finite() && l > 0.0 { l as f64 } else { 0.0 };
            total += l;
            if !in_domain(mapping, img, x, y) {
                unused += l;
            }
        }
    }
    if unused > CROSS_UNUSED_SHARE * total {
        return Err(Error::format(
            path,
            format!(
                "{}×{} has the {shape} shape of a cube cross, but the cells outside the cross are not black \
                 ({:.1}% of its light), so it is not one; pass --from (convert, info) or --probe-mapping \
                 (render, compare) to say what it is",
                img.width,
                img.height,
                100.0 * unused / total
            ),
        ));
    }
    Ok(mapping)
}

/// How the user names a probe's mapping, in each command that reads one.
const NAME_IT: &str = "name it with --from (convert, info) or --probe-mapping (render, compare)";

fn check_shape(path: &Path, m: Mapping, img: &Image) -> Result<()> {
    let (w, h) = (img.width, img.height);
    let bad = |msg: String| Err(Error::format(path, msg));
    match m {
        Mapping::Angular | Mapping::Sphere if w != h => {
            bad(format!("{} maps must be square; this image is {w}×{h}", m.name()))
        }
        Mapping::Strip if h != 6 * w => bad(format!("a strip must be n × 6n; this image is {w}×{h}")),
        _ => Ok(()),
    }
}

/// Reads a probe file and decides its mapping (`from = Auto`: OpenEXR `envmap` attribute, a
/// `_px`-style file name, then the aspect ratio). NaN, Inf and negative values are replaced
/// by 0 and counted in `raw.bad`.
pub fn read_probe_source(path: &Path, from: InputMapping, limits: &Limits) -> Result<ProbeSource> {
    let faces = from == InputMapping::Faces || (from == InputMapping::Auto && has_face_suffix(path));
    if faces {
        return read_faces(path, limits);
    }
    let (img, file) = read_image(path, limits)?;
    probe_from_image(path, img, file, from)
}

/// Makes a probe source from a decoded image (e.g. one embedded in the binary).
pub fn probe_from_image(path: &Path, mut img: Image, file: FileInfo, from: InputMapping) -> Result<ProbeSource> {
    let mapping = match from.fixed() {
        Some(m) => m,
        None => decide_mapping(path, &img, &file)?,
    };
    check_shape(path, mapping, &img)?;
    let raw = RawStats::of_domain(&[&img], |x, y| in_domain(mapping, &img, x, y));
    img.sanitize();
    let cube = match mapping {
        Mapping::Cross => Some(cross_to_cube(&img, &HCROSS, path)?),
        Mapping::Vcross => Some(cross_to_cube(&img, &VCROSS, path)?),
        _ => None,
    };
    Ok(ProbeSource { path: path.to_path_buf(), mapping, file, raw, image: img, cube })
}

/// Whether pixel `(x, y)` of `img` is part of the map in `mapping`: inside the disk (pixel
/// centre) for angular maps and mirror balls, on a face's cell for crosses; everywhere else.
fn in_domain(mapping: Mapping, img: &Image, x: usize, y: usize) -> bool {
    let (w, h) = (img.width, img.height);
    let cell = |l: &CrossLayout| {
        let n = (w / l.cols).max(1);
        l.cells.iter().any(|&(c, r, _)| (c, r) == (x / n, y / n))
    };
    match mapping {
        Mapping::Angular | Mapping::Sphere => {
            let u = 2.0 * (x as f64 + 0.5) / w as f64 - 1.0;
            let v = 2.0 * (y as f64 + 0.5) / h as f64 - 1.0;
            u * u + v * v <= 1.0
        }
        Mapping::Cross => cell(&HCROSS),
        Mapping::Vcross => cell(&VCROSS),
        _ => true,
    }
}

fn read_faces(path: &Path, limits: &Limits) -> Result<ProbeSource> {
    let paths = face_paths(path);
    let mut faces = Vec::with_capacity(6);
    let mut first_info = None;
    for p in &paths {
        if !p.exists() {
            return Err(Error::format(p, "face file is missing (a faces set needs _px _nx _py _ny _pz _nz)"));
        }
        let (img, info) = read_image(p, limits)?;
        if img.width != img.height {
            return Err(Error::format(
                p,
                format!("cube faces must be square; this one is {}×{}", img.width, img.height),
            ));
        }
        if let Some(f) = faces.first() {
            let f: &Image = f;
            if f.width != img.width {
                return Err(Error::format(
                    p,
                    format!("face size {} differs from the first face's {}", img.width, f.width),
                ));
            }
        }
        first_info.get_or_insert(info);
        faces.push(img);
    }
    let refs: Vec<&Image> = faces.iter().collect();
    let raw = RawStats::of(&refs);
    let n = faces[0].width;
    let mut texels = Vec::with_capacity(6 * n * n);
    for mut f in faces {
        f.sanitize();
        texels.extend_from_slice(&f.pixels);
    }
    let mut file = first_info.ok_or_else(|| Error::format(path, "no face files"))?;
    file.height *= 6;
    Ok(ProbeSource {
        path: paths[0].clone(),
        mapping: Mapping::Faces,
        file,
        raw,
        image: Image::new(0, 0),
        cube: Some(CubeMap::new(n, texels)),
    })
}

impl ProbeSource {
    /// A lookup view of the source in its own mapping.
    pub fn source(&self) -> Source<'_> {
        if let Some(c) = &self.cube {
            return Source::Cube(c);
        }
        match self.mapping {
            Mapping::Latlong => Source::LatLong(&self.image),
            Mapping::Angular => Source::Angular(&self.image),
            Mapping::Sphere => Source::Sphere(&self.image),
            _ => Source::Strip(&self.image),
        }
    }

    /// Charges the cube map of face size `size` (default: [`Self::default_face_size`]) and the
    /// environment light built over it to `budget`, before either is made.
    pub fn charge_light(&self, size: Option<usize>, budget: &crate::budget::MemoryBudget) -> Result<()> {
        let n = size.unwrap_or_else(|| self.default_face_size()).max(1) as u64;
        let texels = 6 * n * n;
        let per_texel = std::mem::size_of::<glam::Vec3>() as u64 + crate::light::env::ENV_BYTES_PER_TEXEL;
        let what = format!("the {n}×{n}×6 cube map and its light distributions");
        budget.charge(&self.path, &what, texels.saturating_mul(per_texel))
    }

    /// The cube face size that keeps the source's texel density (lat-long width / 4, etc.).
    pub fn default_face_size(&self) -> usize {
        if let Some(c) = &self.cube {
            return c.size();
        }
        let w = self.image.width;
        match self.mapping {
            Mapping::Strip => w,
            _ => (w / 4).max(1),
        }
    }

    /// Converts to a cube map of face size `size` (default: [`Self::default_face_size`]).
    /// Cube layouts at their own size convert exactly; everything else is resampled.
    pub fn to_cube(&self, size: Option<usize>, rotate_y_deg: f32) -> CubeMap {
        let n = size.unwrap_or_else(|| self.default_face_size()).max(1);
        if let Some(c) = &self.cube {
            if c.size() == n && rotate_y_deg == 0.0 {
                return c.clone();
            }
        }
        to_cube(&self.source(), n, rotate_y_deg)
    }
}

/// Reads a probe and converts it to a cube map in one step.
pub fn load_probe(
    path: &Path,
    from: InputMapping,
    size: Option<usize>,
    limits: &Limits,
) -> Result<(ProbeSource, CubeMap)> {
    let src = read_probe_source(path, from, limits)?;
    let cube = src.to_cube(size, 0.0);
    Ok((src, cube))
}
