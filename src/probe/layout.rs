//! Cube-map layouts on disk: horizontal and vertical crosses, and six face files.
//! Every face is drawn as seen from inside the cube (see [`super::mapping::FACES`]).

use super::mapping::{CrossLayout, FACES};
use super::CubeMap;
use crate::image::Image;
use crate::{Error, Result};
use glam::Vec3;
use std::path::{Path, PathBuf};

/// Draws a cube map into a cross image (unused cells black).
pub fn cube_to_cross(cube: &CubeMap, layout: &CrossLayout) -> Image {
    let n = cube.size();
    let mut img = Image::new(layout.cols * n, layout.rows * n);
    for (f, &(col, row, rot)) in layout.cells.iter().enumerate() {
        for y in 0..n {
            for x in 0..n {
                let (ix, iy) = if rot { (n - 1 - x, n - 1 - y) } else { (x, y) };
                img.set(col * n + ix, row * n + iy, cube.texel(f, x, y));
            }
        }
    }
    img
}

/// Cuts a cross image into a cube map. The image must be exactly `cols·n × rows·n`.
pub(crate) fn cross_to_cube(img: &Image, layout: &CrossLayout, path: &Path) -> Result<CubeMap> {
    if !img.width.is_multiple_of(layout.cols)
        || !img.height.is_multiple_of(layout.rows)
        || img.width / layout.cols != img.height / layout.rows
    {
        return Err(Error::format(
            path,
            format!(
                "a {}×{} cross needs a size of {}n × {}n; this image is {}×{}",
                layout.cols, layout.rows, layout.cols, layout.rows, img.width, img.height
            ),
        ));
    }
    let n = img.width / layout.cols;
    let mut texels = vec![Vec3::ZERO; 6 * n * n];
    for (f, &(col, row, rot)) in layout.cells.iter().enumerate() {
        for y in 0..n {
            for x in 0..n {
                let (ix, iy) = if rot { (n - 1 - x, n - 1 - y) } else { (x, y) };
                texels[(f * n + y) * n + x] = img.get(col * n + ix, row * n + iy);
            }
        }
    }
    Ok(CubeMap::new(n, texels))
}

/// One face of a cube map as an image.
pub fn face_image(cube: &CubeMap, f: usize) -> Image {
    let n = cube.size();
    Image::from_fn(n, n, |x, y| cube.texel(f, x, y))
}

/// Splits `path` into the base that face suffixes attach to and the extension:
/// `sky_px.exr` and `sky.exr` both give `("sky", "exr")` in the same folder.
pub(crate) fn faces_base(path: &Path) -> (PathBuf, String) {
    let ext = path.extension().map(|e| e.to_string_lossy().into_owned()).unwrap_or_default();
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let base = FACES.iter().find_map(|f| stem.strip_suffix(&format!("_{}", f.suffix))).unwrap_or(&stem).to_string();
    (path.with_file_name(base), ext)
}

/// The six face file names of a faces set, in face order.
pub fn face_paths(path: &Path) -> [PathBuf; 6] {
    let (base, ext) = faces_base(path);
    let name = base.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    FACES.map(|f| {
        let file = if ext.is_empty() { format!("{name}_{}", f.suffix) } else { format!("{name}_{}.{ext}", f.suffix) };
        base.with_file_name(file)
    })
}

/// True if the file name ends in a face suffix (`_px`, `_nx`, ...).
pub(crate) fn has_face_suffix(path: &Path) -> bool {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    FACES.iter().any(|f| stem.ends_with(&format!("_{}", f.suffix)))
}
