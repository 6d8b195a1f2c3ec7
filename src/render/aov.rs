//! Data passes (arbitrary output variables) for compositing and denoising: what each camera
//! sample sees first, averaged over the pixel's samples beside the beauty.
//!
//! | pass | channels | value per pixel |
//! |---|---|---|
//! | `albedo` | `albedo.R G B` | mean base colour at the first hit that is not sharp glass or a mirror (0 where a sample misses) |
//! | `normal` | `normal.X Y Z` | mean world-space shading normal there, facing the camera (0 where a sample misses) |
//! | `position` | `position.X Y Z` | mean world-space point of the first hit, over the samples that hit |
//! | `depth` | `depth.Z` | mean camera-space depth of the first hit (distance along the view axis), over the samples that hit; [`NO_DEPTH`] where none does |
//! | `alpha` | `alpha.A` | the share of camera samples that hit geometry (coverage) |
//!
//! Albedo and normal follow sharp chains (a mirror-like metal or smooth glass, GGX α below
//! [`crate::bsdf::CAUSTIC_ALPHA`]) to the first surface past them, the albedo tinted by
//! them, as denoisers such as Open Image Denoise expect: the guide then shows what the noisy
//! image shows through the glass. Position and depth are of the first hit itself, as Cycles'
//! passes are.
//!
//! The film holds each pass as exact sums ([`super::film`]), so passes merge across shards
//! and resume from checkpoints bit for bit like the beauty. Layer 0 of every pixel is the
//! beauty; the others follow in the order of [`Layout`].

use crate::{Error, Result};
use glam::Vec3;

/// One data pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum DataPass {
    /// Base colour at the first hit past sharp chains.
    Albedo,
    /// Shading normal there.
    Normal,
    /// World-space position of the first hit.
    Position,
    /// Camera-space depth of the first hit.
    Depth,
    /// Coverage: the share of camera samples that hit.
    Alpha,
}

impl DataPass {
    /// Every pass, in output order.
    pub const ALL: [DataPass; 5] =
        [DataPass::Albedo, DataPass::Normal, DataPass::Position, DataPass::Depth, DataPass::Alpha];

    /// The pass's name, as `--aov` takes it and as the EXR layer is called.
    pub fn name(self) -> &'static str {
        match self {
            DataPass::Albedo => "albedo",
            DataPass::Normal => "normal",
            DataPass::Position => "position",
            DataPass::Depth => "depth",
            DataPass::Alpha => "alpha",
        }
    }

    /// The pass's channel names in an EXR file (`layer.channel`).
    pub fn channels(self) -> &'static [&'static str] {
        match self {
            DataPass::Albedo => &["R", "G", "B"],
            DataPass::Normal | DataPass::Position => &["X", "Y", "Z"],
            DataPass::Depth => &["Z"],
            DataPass::Alpha => &["A"],
        }
    }

    fn bit(self) -> u32 {
        1 << (self as u32)
    }
}

/// Depth written where no camera sample of a pixel hits anything: 10^10 m, as Cycles writes
/// for the background (an infinity would break compositors' depth-of-field nodes).
pub const NO_DEPTH: f32 = 1e10;

/// Bit of [`Layout::mask`] for a coverage layer kept for a transparent background's alpha.
const COVERAGE_BIT: u32 = 1 << 8;

/// Where [`Layout::mask`] keeps the number of light-path passes.
const LIGHT_SHIFT: u32 = 16;

/// Most light-path passes a render takes.
pub const MAX_LIGHT_PASSES: usize = crate::integrator::observe::MAX_LIGHT_PASSES;

/// The light-path passes of a render: their names and expressions, compiled.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LightSet {
    /// Each pass's name (its EXR layer).
    pub names: Vec<String>,
    /// Each pass's expression as given.
    pub exprs: Vec<String>,
    /// The compiled expressions.
    pub lpes: Vec<crate::render::lpe::Lpe>,
}

impl LightSet {
    /// The passes `(name, expression)`; an invalid expression is an error naming the pass.
    pub fn new(passes: &[(String, String)]) -> Result<LightSet> {
        if passes.len() > MAX_LIGHT_PASSES {
            return Err(Error::Invalid(format!("at most {MAX_LIGHT_PASSES} light-path passes, not {}", passes.len())));
        }
        let mut set = LightSet::default();
        for (name, expr) in passes {
            let lpe = crate::render::lpe::Lpe::compile(expr)
                .map_err(|e| Error::Invalid(format!("--aov {name}={expr}: {e}")))?;
            set.names.push(name.clone());
            set.exprs.push(expr.clone());
            set.lpes.push(lpe);
        }
        Ok(set)
    }

    /// The passes a settings' key lists (`name=expression` entries of its `aovs`).
    pub fn from_key(key: &str) -> Result<LightSet> {
        let v: serde_json::Value = serde_json::from_str(key).unwrap_or_default();
        let passes: Vec<(String, String)> = v["aovs"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|e| e.as_str()?.split_once('=').map(|(n, x)| (n.to_string(), x.to_string())))
                    .collect()
            })
            .unwrap_or_default();
        LightSet::new(&passes)
    }
}

/// What `--aov` asked for.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Requested {
    /// The data passes, in output order.
    pub data: Vec<DataPass>,
    /// The light-path passes `(name, expression)`, in the order given.
    pub light: Vec<(String, String)>,
}

impl Requested {
    /// The entries a settings' key records: the data passes' names, then `name=expression`.
    pub fn key_entries(&self) -> Vec<String> {
        let data = self.data.iter().map(|p| p.name().to_string());
        data.chain(self.light.iter().map(|(n, e)| format!("{n}={e}"))).collect()
    }
}

/// Parses `--aov` values, each a comma-separated list of data passes, built-in light-path
/// passes ([`crate::render::lpe::BUILT_IN`]), `NAME=EXPRESSION` for a light-path expression of
/// one's own, or `all` (every data and built-in pass). Unknown names, bad names and invalid
/// expressions are errors naming the entry.
pub fn parse_passes(values: &[String]) -> Result<Requested> {
    use crate::render::lpe::BUILT_IN;
    let mut out = Requested::default();
    let light = |name: &str, expr: &str, out: &mut Requested| {
        if out.light.iter().all(|(n, _)| n != name) {
            out.light.push((name.to_string(), expr.to_string()));
        }
    };
    for entry in values.iter().flat_map(|v| v.split(',')).map(str::trim) {
        if entry == "all" {
            out.data.extend(DataPass::ALL);
            for (n, e) in BUILT_IN {
                light(n, e, &mut out);
            }
        } else if let Some((name, expr)) = entry.split_once('=') {
            let ok = name.chars().next().is_some_and(|c| c.is_ascii_alphabetic())
                && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
            let taken = DataPass::ALL.iter().any(|p| p.name() == name) || BUILT_IN.iter().any(|(n, _)| *n == name);
            if !ok || taken {
                return Err(Error::Invalid(format!(
                    "--aov {entry}: a pass name is a letter then letters, digits or _, and not a built-in pass's"
                )));
            }
            crate::render::lpe::Lpe::compile(expr).map_err(|e| Error::Invalid(format!("--aov {entry}: {e}")))?;
            if out.light.iter().any(|(n, _)| n == name) {
                return Err(Error::Invalid(format!("--aov {entry}: the pass {name} is given twice")));
            }
            light(name, expr, &mut out);
        } else if let Some(p) = DataPass::ALL.into_iter().find(|p| p.name() == entry) {
            out.data.push(p);
        } else if let Some((n, e)) = BUILT_IN.iter().find(|(n, _)| *n == entry) {
            light(n, e, &mut out);
        } else {
            let mut names: Vec<&str> = DataPass::ALL.iter().map(|p| p.name()).collect();
            names.extend(BUILT_IN.iter().map(|(n, _)| *n));
            return Err(Error::Invalid(format!(
                "--aov {entry:?}: unknown pass; the passes are {} (or all, or NAME=EXPRESSION)",
                names.join(", ")
            )));
        }
    }
    out.data.sort();
    out.data.dedup();
    if out.light.len() > MAX_LIGHT_PASSES {
        return Err(Error::Invalid(format!(
            "--aov: at most {MAX_LIGHT_PASSES} light-path passes, not {}",
            out.light.len()
        )));
    }
    Ok(out)
}

/// Which layers a film holds per pixel, and where: the beauty at 0, then albedo, normal,
/// position (each a sum of RGB or XYZ), then coverage `(hits, depth sum, 0)`, which the
/// position, depth and alpha passes and a transparent background's alpha divide by.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Layout {
    mask: u32,
}

impl Layout {
    /// The beauty alone.
    pub const BEAUTY: Layout = Layout { mask: 0 };

    /// The layout for `passes`, with a coverage layer if `alpha` (a transparent background)
    /// asks for one.
    pub fn new(passes: &[DataPass], alpha: bool) -> Layout {
        let mask = passes.iter().fold(0, |m, p| m | p.bit());
        Layout { mask: mask | if alpha { COVERAGE_BIT } else { 0 } }
    }

    /// This layout with `n` light-path passes (at most [`MAX_LIGHT_PASSES`]) after the data.
    pub fn with_light(self, n: usize) -> Layout {
        Layout { mask: (self.mask & !(0x1f << LIGHT_SHIFT)) | ((n.min(MAX_LIGHT_PASSES) as u32) << LIGHT_SHIFT) }
    }

    /// The layout a stored mask describes; `None` for bits no layout has.
    pub fn from_mask(mask: u32) -> Option<Layout> {
        let known = DataPass::ALL.iter().fold(COVERAGE_BIT | (0x1f << LIGHT_SHIFT), |m, p| m | p.bit());
        let light = (mask >> LIGHT_SHIFT) & 0x1f;
        (mask & !known == 0 && light as usize <= MAX_LIGHT_PASSES).then_some(Layout { mask })
    }

    /// Number of light-path passes.
    pub fn light(self) -> usize {
        ((self.mask >> LIGHT_SHIFT) & 0x1f) as usize
    }

    /// Index of light-path pass `k`'s layer.
    pub fn light_layer(self, k: usize) -> usize {
        self.stride() - self.light() + k
    }

    /// The mask stored in accumulation files.
    pub fn mask(self) -> u32 {
        self.mask
    }

    /// Whether pass `p` was asked for.
    pub fn has(self, p: DataPass) -> bool {
        self.mask & p.bit() != 0
    }

    /// The passes asked for, in output order.
    pub fn passes(self) -> Vec<DataPass> {
        DataPass::ALL.into_iter().filter(|&p| self.has(p)).collect()
    }

    /// Whether the beauty gets an alpha from coverage (a transparent background, or the alpha
    /// pass): otherwise its alpha is 1.
    pub fn has_alpha(self) -> bool {
        self.coverage().is_some() && (self.mask & COVERAGE_BIT != 0 || self.has(DataPass::Alpha))
    }

    /// Whether any data layer is held: only then do camera samples record what they hit.
    pub fn has_data(self) -> bool {
        self.mask & !(0x1f << LIGHT_SHIFT) != 0
    }

    /// Layers per pixel.
    pub fn stride(self) -> usize {
        1 + [self.albedo(), self.normal(), self.position(), self.coverage()].iter().flatten().count() + self.light()
    }

    /// Index of the albedo layer.
    pub fn albedo(self) -> Option<usize> {
        self.has(DataPass::Albedo).then_some(1)
    }

    /// Index of the normal layer.
    pub fn normal(self) -> Option<usize> {
        self.has(DataPass::Normal).then(|| 1 + self.albedo().is_some() as usize)
    }

    /// Index of the position layer.
    pub fn position(self) -> Option<usize> {
        self.has(DataPass::Position).then(|| 1 + self.albedo().is_some() as usize + self.normal().is_some() as usize)
    }

    /// Index of the coverage layer `(hits, depth sum, 0)`.
    pub fn coverage(self) -> Option<usize> {
        let needed =
            self.mask & (COVERAGE_BIT | DataPass::Position.bit() | DataPass::Depth.bit() | DataPass::Alpha.bit());
        (needed != 0).then(|| 1 + [self.albedo(), self.normal(), self.position()].iter().flatten().count())
    }
}

/// What one camera sample records for the data passes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DataSample {
    /// Base colour past sharp chains, tinted by them.
    pub albedo: Vec3,
    /// Shading normal there, facing the ray.
    pub normal: Vec3,
    /// First hit point.
    pub position: Vec3,
    /// Camera-space depth of the first hit.
    pub depth: f32,
    /// 1 if the sample hit geometry, else 0.
    pub hit: f32,
}

impl DataSample {
    /// The record times `s` (the mean of several camera samples' records, summed).
    pub fn scaled(self, s: f32) -> DataSample {
        DataSample {
            albedo: self.albedo * s,
            normal: self.normal * s,
            position: self.position * s,
            depth: self.depth * s,
            hit: self.hit * s,
        }
    }

    /// Adds another sample's record.
    pub fn add(&mut self, o: &DataSample) {
        self.albedo += o.albedo;
        self.normal += o.normal;
        self.position += o.position;
        self.depth += o.depth;
        self.hit += o.hit;
    }
}

/// A pass's pixels, ready to write: each channel as its own plane.
#[derive(Clone, Debug, PartialEq)]
pub struct PassImage {
    /// The pass.
    pub pass: DataPass,
    /// One plane per channel of [`DataPass::channels`], row by row.
    pub planes: Vec<Vec<f32>>,
}

/// A film's data passes and the beauty's alpha (`None`: opaque), as [`pass_images`] gives
/// them.
pub type Passes = (Vec<PassImage>, Option<Vec<f32>>);

/// The mean of each pass of a film's sums: `sum` is the film's, [`Layout::stride`] layers per
/// pixel laid out as `layout`, over `spp` samples per pixel.
pub fn pass_images(sum: &[super::FixedRgb], layout: Layout, spp: u32) -> Passes {
    let n = sum.len() / layout.stride();
    let inv = 1.0 / spp.max(1) as f64;
    let layer = |k: usize| sum.iter().skip(k).step_by(layout.stride()).map(|s| s.to_dvec3());
    let planes3 = |k: usize, per_hit: bool| -> Vec<Vec<f32>> {
        let hits: Vec<f64> = match (per_hit, layout.coverage()) {
            (true, Some(c)) => layer(c).map(|v| v.x).collect(),
            _ => vec![spp.max(1) as f64; n],
        };
        let v: Vec<glam::DVec3> = layer(k).zip(&hits).map(|(s, &h)| if h > 0.0 { s / h } else { s * 0.0 }).collect();
        (0..3).map(|c| v.iter().map(|p| p[c] as f32).collect()).collect()
    };
    let coverage: Option<Vec<glam::DVec3>> = layout.coverage().map(|c| layer(c).collect());
    let alpha = coverage.as_ref().map(|c| c.iter().map(|v| (v.x * inv) as f32).collect::<Vec<f32>>());
    let mut out = Vec::new();
    for pass in layout.passes() {
        let planes = match pass {
            DataPass::Albedo => layout.albedo().map(|k| planes3(k, false)),
            DataPass::Normal => layout.normal().map(|k| planes3(k, false)),
            DataPass::Position => layout.position().map(|k| planes3(k, true)),
            DataPass::Depth => coverage
                .as_ref()
                .map(|c| vec![c.iter().map(|v| if v.x > 0.0 { (v.y / v.x) as f32 } else { NO_DEPTH }).collect()]),
            DataPass::Alpha => alpha.clone().map(|a| vec![a]),
        };
        if let Some(planes) = planes {
            out.push(PassImage { pass, planes });
        }
    }
    (out, alpha.filter(|_| layout.has_alpha()))
}

/// The mean of each light-path pass of a film's sums: per pass, its R, G, B planes.
pub fn light_images(sum: &[super::FixedRgb], layout: Layout, spp: u32) -> Vec<Vec<Vec<f32>>> {
    let inv = 1.0 / spp.max(1) as f64;
    (0..layout.light())
        .map(|k| {
            let v: Vec<glam::DVec3> =
                sum.iter().skip(layout.light_layer(k)).step_by(layout.stride()).map(|s| s.to_dvec3() * inv).collect();
            (0..3).map(|c| v.iter().map(|p| p[c] as f32).collect()).collect()
        })
        .collect()
}

/// A light-path pass's pixels, ready to write.
#[derive(Clone, Debug, PartialEq)]
pub struct LightImage {
    /// The pass's name.
    pub name: String,
    /// Its R, G, B planes, row by row.
    pub planes: Vec<Vec<f32>>,
}

/// What a render writes: the beauty, its alpha (`None`: opaque), the data passes and the
/// light-path passes.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// Mean radiance per pixel (premultiplied by alpha where the background is transparent).
    pub beauty: crate::image::Image,
    /// Coverage per pixel, where the beauty has an alpha.
    pub alpha: Option<Vec<f32>>,
    /// The data passes asked for, in output order.
    pub passes: Vec<PassImage>,
    /// The light-path passes, in the order asked for.
    pub light: Vec<LightImage>,
}

impl Output {
    /// Bytes per pixel of an output of `layout`: the beauty, its alpha and the passes' planes
    /// (f32 each).
    pub fn bytes_per_pixel(layout: Layout) -> u64 {
        let planes: usize = layout.passes().iter().map(|p| p.channels().len()).sum::<usize>() + 3 * layout.light();
        4 * (3 + layout.has_alpha() as u64 + planes as u64)
    }

    /// A `w × h` output of `layout`, all zero, its light-path passes named `names`.
    pub fn empty(w: usize, h: usize, layout: Layout, names: &[String]) -> Output {
        let n = w * h;
        Output {
            light: names.iter().map(|name| LightImage { name: name.clone(), planes: vec![vec![0.0; n]; 3] }).collect(),
            beauty: crate::image::Image::new(w, h),
            alpha: layout.has_alpha().then(|| vec![0.0; n]),
            passes: layout
                .passes()
                .into_iter()
                .map(|pass| PassImage { pass, planes: vec![vec![0.0; n]; pass.channels().len()] })
                .collect(),
        }
    }

    /// The means of `film`'s sums, of its region.
    pub fn of_film(film: &super::Film) -> Output {
        let (passes, alpha) = film.passes();
        let planes = light_images(&film.sum, film.layout, film.spp);
        let light = planes
            .into_iter()
            .enumerate()
            .map(|(k, planes)| LightImage {
                name: film.light.names.get(k).cloned().unwrap_or_else(|| format!("lpe{k}")),
                planes,
            })
            .collect();
        Output { beauty: film.image(), alpha, passes, light }
    }

    /// Copies `tile`, the output of region `r`, into its place in `self`.
    pub fn paste(&mut self, tile: &Output, r: super::Region) {
        let (w, tw) = (self.beauty.width, r.width());
        let rows = |dst: &mut [f32], src: &[f32]| {
            for y in 0..r.height() {
                let d = (r.y0 + y) * w + r.x0;
                dst[d..d + tw].copy_from_slice(&src[y * tw..(y + 1) * tw]);
            }
        };
        for y in 0..r.height() {
            let d = (r.y0 + y) * w + r.x0;
            self.beauty.pixels[d..d + tw].copy_from_slice(&tile.beauty.pixels[y * tw..(y + 1) * tw]);
        }
        if let (Some(dst), Some(src)) = (&mut self.alpha, &tile.alpha) {
            rows(dst, src);
        }
        for (dst, src) in self.passes.iter_mut().zip(&tile.passes) {
            for (d, s) in dst.planes.iter_mut().zip(&src.planes) {
                rows(d, s);
            }
        }
        for (dst, src) in self.light.iter_mut().zip(&tile.light) {
            for (d, s) in dst.planes.iter_mut().zip(&src.planes) {
                rows(d, s);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every subset of passes lays its layers out densely after the beauty, and the mask
    /// stored in files gives the same layout back.
    #[test]
    fn layouts_are_dense_and_round_trip() {
        for bits in 0u32..64 {
            let passes: Vec<DataPass> = DataPass::ALL.into_iter().filter(|p| bits & p.bit() != 0).collect();
            let l = Layout::new(&passes, bits & 32 != 0);
            let mut idx: Vec<usize> =
                [l.albedo(), l.normal(), l.position(), l.coverage()].into_iter().flatten().collect();
            idx.sort();
            assert_eq!(idx, (1..l.stride()).collect::<Vec<_>>(), "{bits:b}");
            assert_eq!(Layout::from_mask(l.mask()), Some(l));
            assert_eq!(l.passes(), passes);
            assert_eq!(l.has_alpha(), passes.contains(&DataPass::Alpha) || bits & 32 != 0);
        }
        assert_eq!(Layout::BEAUTY.stride(), 1);
        assert_eq!(Layout::from_mask(1 << 24), None);
        assert_eq!(Layout::from_mask(17 << LIGHT_SHIFT), None);
        let l = Layout::new(&[DataPass::Depth], false).with_light(3);
        assert_eq!((l.stride(), l.light_layer(0), l.light_layer(2)), (5, 2, 4));
        assert_eq!(Layout::from_mask(l.mask()), Some(l));
    }

    #[test]
    fn pass_names_parse_and_unknown_ones_are_named() {
        let p = parse_passes(&["depth,albedo".into(), "albedo,caustic=LS+DE".into(), "emission".into()]).unwrap();
        assert_eq!(p.data, vec![DataPass::Albedo, DataPass::Depth]);
        assert_eq!(p.light, [("caustic".to_string(), "LS+DE".to_string()), ("emission".into(), "LareaE".into())]);
        assert_eq!(p.key_entries(), ["albedo", "depth", "caustic=LS+DE", "emission=LareaE"]);
        let all = parse_passes(&["all".into()]).unwrap();
        assert_eq!((all.data, all.light.len()), (DataPass::ALL.to_vec(), crate::render::lpe::BUILT_IN.len()));
        let e = parse_passes(&["c=LS+DE,c=LDE".into()]).unwrap_err().to_string();
        assert!(e.contains("given twice"), "{e}");
        let e = parse_passes(&["albedo,shiny".into()]).unwrap_err().to_string();
        assert!(e.contains("\"shiny\"") && e.contains("albedo, normal, position, depth, alpha"), "{e}");
    }

    /// Means: albedo over all samples, position and depth over the samples that hit, alpha the
    /// share that hit, and the no-hit depth where none did.
    #[test]
    fn pass_means_divide_by_the_right_counts() {
        use super::super::FixedRgb;
        let l = Layout::new(&DataPass::ALL, false);
        let mut sum = vec![FixedRgb::default(); 2 * l.stride()];
        // Pixel 0: 4 samples, 1 hit at depth 2, position (1, 2, 3), albedo 0.5.
        sum[l.albedo().unwrap()].add(Vec3::splat(0.5));
        sum[l.position().unwrap()].add(Vec3::new(1.0, 2.0, 3.0));
        sum[l.coverage().unwrap()].add(Vec3::new(1.0, 2.0, 0.0));
        let (passes, alpha) = pass_images(&sum, l, 4);
        let get = |p: DataPass| passes.iter().find(|x| x.pass == p).unwrap().planes.clone();
        assert_eq!(get(DataPass::Albedo)[0], vec![0.125, 0.0]);
        assert_eq!(get(DataPass::Position)[2], vec![3.0, 0.0]);
        assert_eq!(get(DataPass::Depth)[0], vec![2.0, NO_DEPTH]);
        assert_eq!(get(DataPass::Alpha)[0], vec![0.25, 0.0]);
        assert_eq!(alpha.unwrap(), vec![0.25, 0.0]);
    }
}
