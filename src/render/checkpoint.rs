//! Accumulation files: a film's exact sums ([`super::film`]) with the key of the render
//! settings and the share of the samples and pixels they hold. A checkpoint (`OUT.ckpt`, so
//! that an interrupted render resumes exactly where it stopped) and a shard (`--shard K/M`,
//! put together by `relight merge`) are both such files.
//!
//! Format (little-endian):
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic `RLCKPT04` |
//! | 4 + n | key length n, then the key (UTF-8 JSON of the settings, [`RenderKey`]) |
//! | 4 × 2 | the whole image's width and height |
//! | 4 × 4 | the region held: x0, y0, x1, y1 (`[x0, x1) × [y0, y1)`) |
//! | 4 × 3 | shard index K, shard count M, the render's samples per pixel N |
//! | 4 × 2 | first sample held, samples held (per pixel) |
//! | 4 | the layers held per pixel: the mask of [`Layout::mask`] (0: the beauty alone) |
//! | 48 × L per pixel | the region's sums, row by row: L layers ([`Layout::stride`]) per pixel, each three `i128`, counts of 2^-40 |
//! | 8 | FNV-1a (64-bit) checksum of every byte before it |
//!
//! Shard K of M holds samples `[K·N/M, (K+1)·N/M)` ([`Shard::share`]) when complete; a plain
//! render's checkpoint is shard 0 of 1. The checksum makes a damaged or edited file an error
//! rather than a wrong image.
use super::aov::Layout;
use super::film::{FixedRgb, Region};
use super::Film;
use crate::integrator::{Strategy, ESTIMATOR_VERSION};
use crate::light::LightSelect;
use crate::probe::InputMapping;
use crate::sampling::sobol::SamplerKind;
use crate::{Error, Result};
use std::io::Write;
use std::ops::Range;
use std::path::Path;

const MAGIC: &[u8; 8] = b"RLCKPT04";

/// Earlier formats: without a checksum (01), with f64 sums (02), without layers (03).
const OLDER: [&[u8; 8]; 3] = [b"RLCKPT01", b"RLCKPT02", b"RLCKPT03"];

/// Bytes per layer of a pixel's sums.
const PIXEL_BYTES: usize = 48;

/// The u32 fields after the key.
const FIELDS: usize = 12;

/// Which of a render's M independent tasks a film is: task `index` of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Shard {
    /// K, from 0.
    pub index: u32,
    /// M, at least 1.
    pub count: u32,
}

impl Shard {
    /// The whole render as one task.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// The sample indices shard K of M takes of a render of `spp` samples per pixel:
    /// `[K·N/M, (K+1)·N/M)`, so that the M shares are disjoint, cover `0..N` and differ in
    /// size by at most one.
    pub fn share(&self, spp: u32) -> Range<u32> {
        let at = |k: u32| (k as u64 * spp as u64 / self.count.max(1) as u64) as u32;
        at(self.index)..at(self.index + 1)
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A film with what it is part of: the contents of an accumulation file.
#[derive(Clone, Debug)]
pub struct Accumulation {
    /// The sums, region and samples held.
    pub film: Film,
    /// The render settings' key ([`RenderKey::to_key_string`]).
    pub key: String,
    /// Which task of the render this is.
    pub shard: Shard,
    /// The render's samples per pixel (`--spp`), of which the shard's share is
    /// [`Shard::share`].
    pub spp_total: u32,
}

impl Accumulation {
    /// Whether the film holds the whole of its shard's share.
    pub fn is_complete(&self) -> bool {
        let share = self.shard.share(self.spp_total);
        self.film.first_sample == share.start && self.film.spp == share.len() as u32
    }
}

/// FNV-1a, 64 bits (Fowler, Noll and Vo; offset basis 0xcbf29ce484222325, prime
/// 0x100000001b3): the file's checksum. Not cryptographic: it catches damage and edits that
/// forget it.
pub fn checksum(bytes: &[u8]) -> u64 {
    checksum_more(0xcbf2_9ce4_8422_2325, bytes)
}

/// The checksum of the bytes hashed into `hash`, then `bytes`.
fn checksum_more(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, &b| (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

/// The bytes of a file's header: everything before the sums.
fn header_bytes(h: &Header, capacity: usize) -> Vec<u8> {
    let r = h.region;
    let mut b = Vec::with_capacity(56 + h.key.len() + capacity);
    b.extend_from_slice(MAGIC);
    b.extend_from_slice(&(h.key.len() as u32).to_le_bytes());
    b.extend_from_slice(h.key.as_bytes());
    let fields = [h.size.0, h.size.1, r.x0, r.y0, r.x1, r.y1].map(|v| v as u32);
    let more = [h.shard.index, h.shard.count, h.spp_total, h.first_sample, h.spp, h.layout.mask()];
    for v in fields.into_iter().chain(more) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

/// The file's bytes.
pub fn to_bytes(acc: &Accumulation) -> Vec<u8> {
    let film = &acc.film;
    let h = Header {
        path: Default::default(),
        key: acc.key.clone(),
        size: (film.width, film.height),
        region: film.region,
        shard: acc.shard,
        spp_total: acc.spp_total,
        first_sample: film.first_sample,
        spp: film.spp,
        layout: film.layout,
    };
    let mut b = header_bytes(&h, film.sum.len() * PIXEL_BYTES + 8);
    for s in &film.sum {
        for c in s.0 {
            b.extend_from_slice(&c.to_le_bytes());
        }
    }
    b.extend_from_slice(&checksum(&b).to_le_bytes());
    b
}

/// Writes an accumulation file atomically.
pub fn save(path: &Path, acc: &Accumulation) -> Result<()> {
    let b = to_bytes(acc);
    crate::image::atomic::write_atomic(path, |w| w.write_all(&b).map_err(|e| Error::io(path, e)))
}

/// Reads an accumulation file. Sizes are checked against the file's length before anything
/// is allocated.
pub fn load(path: &Path) -> Result<Accumulation> {
    let b = crate::input::read_input(path)?;
    load_bytes(&b, path)
}

/// What an accumulation file holds, without its sums: read from the file's first bytes, so that
/// `relight merge` can check a whole set of files before it reads any in full.
#[derive(Clone, Debug)]
pub struct Header {
    /// The file.
    pub path: std::path::PathBuf,
    /// The render settings' key.
    pub key: String,
    /// The whole image's width and height.
    pub size: (usize, usize),
    /// The pixels held.
    pub region: Region,
    /// Which task of the render.
    pub shard: Shard,
    /// The render's samples per pixel.
    pub spp_total: u32,
    /// The first sample held.
    pub first_sample: u32,
    /// Samples held per pixel.
    pub spp: u32,
    /// The layers held per pixel.
    pub layout: Layout,
}

impl Header {
    /// Whether the file holds the whole of its shard's share.
    pub fn is_complete(&self) -> bool {
        let share = self.shard.share(self.spp_total);
        self.first_sample == share.start && self.spp == share.len() as u32
    }
}

/// The longest key read (a key is a few hundred bytes of JSON).
const MAX_KEY: usize = 1 << 20;

/// Reads an accumulation file's header, checking that the file's length is the one the header
/// implies (the checksum is checked when the file is read in full).
pub fn read_header(path: &Path) -> Result<Header> {
    use std::io::Read;
    let bad = |m: &str| Error::format(path, format!("not a relight accumulation file: {m}"));
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if !meta.is_file() {
        return Err(Error::format(path, "is not a regular file: give an accumulation file (.rla)"));
    }
    let mut f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = [0u8; 12];
    f.read_exact(&mut head).map_err(|_| bad("truncated"))?;
    if OLDER.iter().any(|m| head[..8] == **m) {
        return Err(bad("made by an older relight: render it again"));
    }
    if &head[..8] != MAGIC {
        return Err(bad("wrong magic"));
    }
    let klen = u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as usize;
    if klen > MAX_KEY {
        return Err(bad("the key is too long"));
    }
    let mut rest = vec![0u8; klen + 4 * FIELDS];
    f.read_exact(&mut rest).map_err(|_| bad("truncated"))?;
    let key = String::from_utf8(rest[..klen].to_vec()).map_err(|_| bad("key is not UTF-8"))?;
    let v: Vec<u32> = rest[klen..].chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    let h = header_of(path, key, &v).map_err(|m| bad(&m))?;
    check_counts(h.shard, h.spp_total, h.first_sample, h.spp).map_err(|m| bad(&m))?;
    let want = (h.region.area() as u64)
        .checked_mul((PIXEL_BYTES * h.layout.stride()) as u64)
        .and_then(|n| n.checked_add(12 + klen as u64 + 4 * FIELDS as u64 + 8));
    if want != Some(meta.len()) {
        return Err(bad(&format!("the file has {} bytes, its header implies {want:?}", meta.len())));
    }
    Ok(h)
}

/// The header of the [`FIELDS`] fields after the key (size, region, shard, counts, layers), its
/// region checked to lie inside the image and its layers known.
fn header_of(path: &Path, key: String, v: &[u32]) -> Result<Header, String> {
    let size = (v[0] as usize, v[1] as usize);
    let region = Region { x0: v[2] as usize, y0: v[3] as usize, x1: v[4] as usize, y1: v[5] as usize };
    if !region.is_inside(size.0, size.1) {
        return Err(format!("region {region} is not inside the {}×{} image", size.0, size.1));
    }
    let (shard, spp_total, first_sample, spp) = (Shard { index: v[6], count: v[7] }, v[8], v[9], v[10]);
    let layout =
        Layout::from_mask(v[11]).ok_or_else(|| format!("it holds layers {:#x} this relight does not know", v[11]))?;
    Ok(Header { path: path.to_path_buf(), key, size, region, shard, spp_total, first_sample, spp, layout })
}

/// One pixel's sums from its 48 bytes.
fn pixel_sum(p: &[u8]) -> FixedRgb {
    FixedRgb(std::array::from_fn(|c| i128::from_le_bytes(p[16 * c..16 * c + 16].try_into().unwrap_or([0; 16]))))
}

/// Adds the sums of the file `h` was read from to `sum` (its region's pixels, row by row),
/// reading it a piece at a time, so that merging needs no copy of a whole part. The header
/// must still be `h`; the checksum is checked at the end, so after an error `sum` holds part
/// of a damaged file and must be thrown away.
pub fn add_sums(h: &Header, sum: &mut [FixedRgb]) -> Result<()> {
    use std::io::Read;
    let path = h.path.as_path();
    let bad = |m: &str| Error::format(path, format!("not a relight accumulation file: {m}"));
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut f = std::io::BufReader::with_capacity(1 << 20, file);
    let want = header_bytes(h, 0);
    let mut head = vec![0u8; want.len()];
    f.read_exact(&mut head).map_err(|_| bad("truncated"))?;
    if head != want || sum.len() != h.region.area() * h.layout.stride() {
        return Err(Error::format(path, "changed while it was being merged"));
    }
    let mut hash = checksum(&head);
    let mut chunk = vec![0u8; 4096 * PIXEL_BYTES];
    for (i, block) in sum.chunks_mut(4096).enumerate() {
        let bytes = &mut chunk[..block.len() * PIXEL_BYTES];
        f.read_exact(bytes).map_err(|_| bad("truncated"))?;
        hash = checksum_more(hash, bytes);
        for (j, (s, p)) in block.iter_mut().zip(bytes.chunks_exact(PIXEL_BYTES)).enumerate() {
            let v = pixel_sum(p);
            if !v.is_plausible() {
                let pixel = (i * 4096 + j) / h.layout.stride();
                return Err(bad(&format!("pixel {pixel} has a sum no {} samples can make", h.spp)));
            }
            s.merge(&v);
        }
    }
    let mut stored = [0u8; 8];
    f.read_exact(&mut stored).map_err(|_| bad("truncated"))?;
    if hash.to_le_bytes() != stored {
        return Err(bad("the checksum does not match: the file is damaged or was edited"));
    }
    Ok(())
}

/// Reads an accumulation file held in memory; `path` is used in messages.
pub fn load_bytes(b: &[u8], path: &Path) -> Result<Accumulation> {
    let bad = |m: &str| Error::format(path, format!("not a relight accumulation file: {m}"));
    if b.len() >= 8 && OLDER.iter().any(|m| &b[..8] == *m) {
        return Err(bad("made by an older relight: render again without --resume"));
    }
    if b.len() < 12 || &b[..8] != MAGIC {
        return Err(bad("wrong magic"));
    }
    let u32_at = |o: usize| -> Result<u32> {
        b.get(o..o + 4).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]])).ok_or_else(|| bad("truncated"))
    };
    let klen = u32_at(8)? as usize;
    let key = b.get(12..12usize.saturating_add(klen)).ok_or_else(|| bad("truncated key"))?;
    let key = String::from_utf8(key.to_vec()).map_err(|_| bad("key is not UTF-8"))?;
    let o = 12 + klen;
    let f: Vec<u32> = (0..FIELDS).map(|i| u32_at(o + 4 * i)).collect::<Result<_>>()?;
    let hd = header_of(path, key, &f).map_err(|m| bad(&m))?;
    let ((w, h), region, shard) = (hd.size, hd.region, hd.shard);
    let (spp_total, first, spp) = (hd.spp_total, hd.first_sample, hd.spp);
    // Checked: a hostile size whose byte count wraps around must not pass the length test
    // (found by fuzzing: 2^31 × 0x72758080 pixels × 24 bytes wrapped to the file's length).
    let n = region.area();
    let need = n.checked_mul(PIXEL_BYTES * hd.layout.stride()).ok_or_else(|| bad("size overflows"))?;
    let data = b.get(o + 4 * FIELDS..).unwrap_or(&[]);
    if data.len() != need.saturating_add(8) {
        return Err(bad(&format!(
            "{n} pixels need {need} bytes of sums and 8 of checksum, the file has {}",
            data.len()
        )));
    }
    let (data, stored) = data.split_at(need);
    if checksum(&b[..b.len() - 8]).to_le_bytes() != stored {
        return Err(bad("the checksum does not match: the file is damaged or was edited"));
    }
    check_counts(shard, spp_total, first, spp).map_err(|m| bad(&m))?;
    let sum: Vec<FixedRgb> = data.chunks_exact(PIXEL_BYTES).map(pixel_sum).collect();
    if let Some(i) = sum.iter().position(|s| !s.is_plausible()) {
        return Err(bad(&format!("pixel {} has a sum no {spp} samples can make", i / hd.layout.stride())));
    }
    // The light-path passes' names and expressions are in the key.
    let light = std::sync::Arc::new(crate::render::aov::LightSet::from_key(&hd.key).unwrap_or_default());
    let film = Film { width: w, height: h, region, sum, layout: hd.layout, light, spp, first_sample: first };
    Ok(Accumulation { film, key: hd.key, shard, spp_total })
}

/// Checks the sample counts of a file: a shard index within its count, at least one sample,
/// and the samples held inside the shard's share.
fn check_counts(shard: Shard, spp_total: u32, first: u32, spp: u32) -> Result<(), String> {
    if shard.count == 0 || shard.index >= shard.count {
        return Err(format!("shard {shard} does not exist"));
    }
    if spp == 0 {
        return Err("it holds no samples".into());
    }
    let share = shard.share(spp_total);
    if first != share.start || first.checked_add(spp).is_none_or(|end| end > share.end) {
        return Err(format!(
            "it holds samples {first}..{} but shard {shard} of {spp_total} spp is samples {}..{}",
            first as u64 + spp as u64,
            share.start,
            share.end
        ));
    }
    Ok(())
}

/// Checks that a loaded checkpoint continues the render asked for (of `film`'s size and region,
/// as shard `shard` of `spp` samples per pixel): the same image size, region and shard, and
/// no more samples than asked for.
pub fn check_resume(acc: &Accumulation, path: &Path, film: &Film, shard: Shard, spp: u32) -> Result<()> {
    let f = &acc.film;
    let refuse = |m: String| Err(Error::format(path, m));
    if (f.width, f.height) != (film.width, film.height) {
        return refuse(format!(
            "the checkpoint is {}×{}, the render is {}×{} (--size)",
            f.width, f.height, film.width, film.height
        ));
    }
    if f.region != film.region {
        return refuse(format!(
            "the checkpoint holds region {}, the render is of {} (--region)",
            f.region, film.region
        ));
    }
    // A whole render may resume towards more samples than it first asked for; a shard's
    // share depends on the render's count, which must then be the same.
    let whole = acc.shard == Shard::WHOLE && shard == Shard::WHOLE;
    if acc.shard != shard || (!whole && acc.spp_total != spp) {
        return refuse(format!(
            "the checkpoint is shard {} of a {}-spp render, the render is shard {shard} of {spp} spp (--shard, --spp)",
            acc.shard, acc.spp_total
        ));
    }
    if f.spp > spp {
        return refuse(format!("the checkpoint already holds {} spp, more than --spp {spp}", f.spp));
    }
    if f.layout != film.layout {
        return refuse("the checkpoint holds other passes than the render asks for (--aov, --background)".into());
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
    /// Camera orbit about the vertical axis through the model's centre, degrees (a turntable).
    pub orbit_y: f32,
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
    /// The passes asked for ([`super::aov::Requested::key_entries`]).
    pub aovs: &'a [String],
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
        if self.orbit_y != 0.0 {
            key["orbit_y"] = self.orbit_y.into();
        }
        key["estimator"] = ESTIMATOR_VERSION.into();
        key["photons"] = self.photons.into();
        key["fork"] = self.fork.into();
        if !self.aovs.is_empty() {
            key["aovs"] = self.aovs.to_vec().into();
        }
        key.to_string()
    }
}
