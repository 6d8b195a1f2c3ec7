//! glTF 2.0 import (`.gltf` with external or data-URI buffers and images, and `.glb`) through
//! the `gltf` crate: the default scene's node hierarchy with full transforms, every TRIANGLES
//! primitive (indexed or not), positions/normals/tangents/UV0/COLOR_0, metallic-roughness
//! materials with the PBR-next extensions (specular, ior, emissive_strength, transmission,
//! volume, unlit through the crate; clearcoat and sheen from the raw extension JSON, with the
//! same validation) and KHR_texture_transform on every slot, textures decoded once, cameras.
//! Instances are flattened into world space. Required extensions we do not implement are an
//! error naming them; optional ones get one warning each.

use super::texture::{TexRef, Texture, Wrap};
use super::{AlphaMode, Camera, Material, Mesh, Scene, Vertex};
use crate::image::tonemap::srgb_decode;
use crate::{Error, Result};
use glam::{Mat3, Mat4, Vec2, Vec3, Vec4};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// Extensions whose presence in `extensionsRequired` we accept (we implement or safely
/// approximate them).
pub const SUPPORTED_REQUIRED: &[&str] = &[
    "KHR_materials_emissive_strength",
    "KHR_materials_ior",
    "KHR_materials_specular",
    "KHR_texture_transform",
    "KHR_lights_punctual",
    "KHR_materials_transmission",
    "KHR_materials_volume",
    "KHR_materials_unlit",
    "KHR_materials_clearcoat",
    "KHR_materials_sheen",
];

/// A KHR_texture_transform: `uv' = T · R · S · uv`, optionally with another UV set.
#[derive(Clone, Copy, Debug)]
struct UvTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
    tex_coord: Option<u32>,
}

impl UvTransform {
    fn from_gltf(t: gltf::texture::TextureTransform) -> UvTransform {
        UvTransform { offset: t.offset(), rotation: t.rotation(), scale: t.scale(), tex_coord: t.tex_coord() }
    }

    /// From the raw JSON of a texture info's `extensions.KHR_texture_transform` (for the
    /// texture slots the `gltf` crate does not type: normal, clearcoat, sheen). Malformed
    /// members take their defaults.
    fn from_json(v: &serde_json::Value) -> UvTransform {
        let num = |x: &serde_json::Value| x.as_f64().map(|f| f as f32).filter(|f| f.is_finite());
        let pair = |k: &str, d: [f32; 2]| match v.get(k).and_then(|a| a.as_array()) {
            Some(a) if a.len() == 2 => [num(&a[0]).unwrap_or(d[0]), num(&a[1]).unwrap_or(d[1])],
            _ => d,
        };
        UvTransform {
            offset: pair("offset", [0.0, 0.0]),
            rotation: v.get("rotation").and_then(num).unwrap_or(0.0),
            scale: pair("scale", [1.0, 1.0]),
            tex_coord: v.get("texCoord").and_then(|t| t.as_u64()).map(|t| t.min(u32::MAX as u64) as u32),
        }
    }
}

/// Options for importing.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// Allow buffer and image URIs outside the model's folder (absolute or `..` paths).
    pub allow_outside: bool,
    /// Caps on triangles and estimated memory; `None`: [`SceneLimits::from_env`].
    pub limits: Option<SceneLimits>,
}

/// Caps on the size of a scene, checked from the accessors' counts before their data is read.
#[derive(Clone, Copy, Debug)]
pub struct SceneLimits {
    /// Most triangles (after instancing). Default 2^26 (67 million); `--max-triangles` or
    /// `RELIGHT_MAX_TRIANGLES`.
    pub max_triangles: u64,
    /// Most bytes of the estimated scene memory (triangles × [`BYTES_PER_TRIANGLE`] + vertices
    /// × [`BYTES_PER_VERTEX`]).
    /// Default 16 GiB; `--max-memory` (in MiB) or `RELIGHT_MAX_MEMORY_MB`.
    pub max_bytes: u64,
}

/// Memory per triangle of the flattened scene: BVH and intersection data (46 B measured by
/// `examples/raybench.rs`), the triangle record (16 B) and the corner positions handed to the
/// BVH build (36 B, freed after it), rounded up.
pub const BYTES_PER_TRIANGLE: u64 = 110;

/// Memory per vertex at most: every attribute stream of [`Mesh`] present
/// (position, normal, two UV sets, colour, tangent).
pub const BYTES_PER_VERTEX: u64 = 72;

impl SceneLimits {
    /// The defaults, or the environment's overrides.
    pub fn from_env() -> SceneLimits {
        let get = |k: &str| std::env::var(k).ok().and_then(|v| v.trim().parse::<u64>().ok());
        SceneLimits {
            max_triangles: get("RELIGHT_MAX_TRIANGLES").unwrap_or(1 << 26),
            max_bytes: get("RELIGHT_MAX_MEMORY_MB").map(|m| m.saturating_mul(1 << 20)).unwrap_or(16 << 30),
        }
    }
}

fn fmt_err(path: &Path, m: impl std::fmt::Display) -> Error {
    Error::format(path, m.to_string())
}

/// Decodes the base64 of a `data:` URI (RFC 4648, the standard alphabet or the URL-safe one,
/// padding optional, white space ignored), with the `base64` crate.
fn base64_decode(s: &str) -> Option<Vec<u8>> {
    use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
    use base64::Engine as _;
    let lenient = GeneralPurposeConfig::new()
        .with_decode_padding_mode(DecodePaddingMode::Indifferent)
        .with_decode_allow_trailing_bits(true);
    let clean: String = s.chars().filter(|c| !c.is_ascii_whitespace()).collect();
    GeneralPurpose::new(&base64::alphabet::STANDARD, lenient)
        .decode(&clean)
        .or_else(|_| GeneralPurpose::new(&base64::alphabet::URL_SAFE, lenient).decode(&clean))
        .ok()
}

/// Resolves a URI to bytes: `data:` URIs, or a file relative to the model's folder. Refuses
/// network URIs, and paths outside the folder unless allowed.
fn load_uri(uri: &str, base: &Path, path: &Path, opts: &ImportOptions) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest.split_once(";base64,").ok_or_else(|| fmt_err(path, "data: URI is not base64"))?;
        return base64_decode(data).ok_or_else(|| fmt_err(path, "data: URI has invalid base64"));
    }
    if uri.contains("://") {
        return Err(fmt_err(path, format!("refusing network URI {uri:?}: relight does not access the network; download the file next to the model")));
    }
    let decoded = percent_decode(uri);
    let rel = Path::new(&decoded);
    if !opts.allow_outside
        && (rel.is_absolute() || rel.components().any(|c| matches!(c, std::path::Component::ParentDir)))
    {
        return Err(fmt_err(
            path,
            format!("refusing URI {uri:?} outside the model's folder (pass --allow-outside-files to allow)"),
        ));
    }
    let full = base.join(rel);
    std::fs::read(&full).map_err(|e| Error::io(full, e))
}

/// A URI's percent-encoded bytes decoded (RFC 3986; an invalid escape is kept as it is),
/// as text.
fn percent_decode(s: &str) -> String {
    percent_encoding::percent_decode_str(s).decode_utf8_lossy().into_owned()
}

/// Parses the glTF document, checking `extensionsRequired`: extensions we do not support are
/// a clear error naming them; supported ones are removed so that the crate's validation
/// (which knows fewer) accepts the file.
fn parse_document(bytes: &[u8], path: &Path) -> Result<(gltf::Document, Option<Vec<u8>>, Vec<String>)> {
    let (json_bytes, blob): (Vec<u8>, Option<Vec<u8>>) = if bytes.starts_with(b"glTF") {
        let glb = gltf::binary::Glb::from_slice(bytes).map_err(|e| fmt_err(path, format!("invalid GLB: {e}")))?;
        (glb.json.into_owned(), glb.bin.map(|b| b.into_owned()))
    } else {
        (bytes.to_vec(), None)
    };
    let mut value: serde_json::Value =
        serde_json::from_slice(&json_bytes).map_err(|e| fmt_err(path, format!("invalid glTF JSON: {e}")))?;
    if let Some(req) = value.get_mut("extensionsRequired").and_then(|v| v.as_array_mut()) {
        let names: Vec<String> = req.iter().filter_map(|v| v.as_str().map(String::from)).collect();
        let unsupported: Vec<&String> = names.iter().filter(|n| !SUPPORTED_REQUIRED.contains(&n.as_str())).collect();
        if !unsupported.is_empty() {
            let list: Vec<&str> = unsupported.iter().map(|s| s.as_str()).collect();
            return Err(fmt_err(
                path,
                format!("the file requires glTF extensions that relight does not support: {}", list.join(", ")),
            ));
        }
        req.clear();
    }
    // Optional extensions relight does not implement: one warning each, then render without.
    let mut warnings = Vec::new();
    if let Some(used) = value.get("extensionsUsed").and_then(|v| v.as_array()) {
        for name in used.iter().filter_map(|v| v.as_str()) {
            if !SUPPORTED_REQUIRED.contains(&name) {
                warnings.push(format!(
                    "the file uses the glTF extension {name}, which relight does not implement; rendering without it"
                ));
            }
        }
    }
    check_references(&value, path)?;
    let root: gltf::json::Root =
        serde_json::from_value(value).map_err(|e| fmt_err(path, format!("invalid glTF: {e}")))?;
    // The crate's validation indexes some arrays without checking (found by fuzzing:
    // gltf-json 1.4.1 mesh.rs primitive_validate_hook); `check_references` rules those out,
    // and a panic that still happens becomes an error instead of a crash.
    let doc = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| gltf::Document::from_json(root)))
        .map_err(|_| fmt_err(path, "invalid glTF: the gltf crate's validation failed on this file"))?
        // `from_json` fails only by validation, whose message begins "invalid glTF:" itself.
        .map_err(|e| fmt_err(path, e.to_string()))?;

    Ok((doc, blob, warnings))
}

/// Checks, on the raw JSON, the references that `gltf`'s validation dereferences without
/// bounds checks: every primitive's attribute, index and target accessors and its material.
fn check_references(v: &serde_json::Value, path: &Path) -> Result<()> {
    let len = |k: &str| v.get(k).and_then(|a| a.as_array()).map_or(0, |a| a.len());
    let (naccessors, nmaterials) = (len("accessors"), len("materials"));
    let meshes = v.get("meshes").and_then(|m| m.as_array()).map(|m| m.as_slice()).unwrap_or(&[]);
    for (mi, mesh) in meshes.iter().enumerate() {
        let prims = mesh.get("primitives").and_then(|p| p.as_array()).map(|p| p.as_slice()).unwrap_or(&[]);
        for (pi, prim) in prims.iter().enumerate() {
            let bad = |what: &str, i: u64, n: usize| {
                fmt_err(
                    path,
                    format!("invalid glTF: mesh {mi} primitive {pi}: {what} {i} does not exist (there are {n})"),
                )
            };
            let mut refs: Vec<u64> = Vec::new();
            if let Some(attrs) = prim.get("attributes").and_then(|a| a.as_object()) {
                refs.extend(attrs.values().filter_map(|x| x.as_u64()));
            }
            if let Some(t) = prim.get("targets").and_then(|t| t.as_array()) {
                for target in t.iter().filter_map(|x| x.as_object()) {
                    refs.extend(target.values().filter_map(|x| x.as_u64()));
                }
            }
            refs.extend(prim.get("indices").and_then(|x| x.as_u64()));
            if let Some(&i) = refs.iter().find(|&&i| i as usize >= naccessors) {
                return Err(bad("accessor", i, naccessors));
            }
            if let Some(m) = prim.get("material").and_then(|x| x.as_u64()) {
                if m as usize >= nmaterials {
                    return Err(bad("material", m, nmaterials));
                }
            }
        }
    }
    Ok(())
}

/// A decoded glTF image, shared by the textures made from it (a colour texture and a linear one
/// may read the same image): 8-bit images as their RGBA bytes, others as f32 RGBA, still
/// undecoded. The decoder's own image is dropped as soon as this is made, so an import holds
/// each image once.
enum Decoded {
    /// RGBA bytes, and what the image crate's f32 conversion makes of each byte value in this
    /// image's own format (`ramp[v]`: a colour channel and the alpha channel of value `v`).
    Bytes {
        w: usize,
        h: usize,
        data: std::sync::Arc<[[u8; 4]]>,
        ramp: Box<[[f32; 4]; 256]>,
    },
    Float {
        w: usize,
        h: usize,
        data: Vec<[f32; 4]>,
    },
}

impl Decoded {
    fn new(img: image::DynamicImage) -> Decoded {
        let (w, h) = (img.width() as usize, img.height() as usize);
        use image::DynamicImage::*;
        // The byte values 0..=255 as a 256×1 image of the same format, converted as the image
        // itself would be: the conversion differs between formats (grey with alpha does not
        // round like RGBA), so the table must come from the image's own one.
        let ramp = |ramp: image::DynamicImage| {
            let f = ramp.to_rgba32f();
            Box::new(std::array::from_fn(|v| f.get_pixel(v as u32, 0).0))
        };
        let v = |x: u32| x as u8;
        let ramp = match &img {
            ImageLuma8(_) => ramp(ImageLuma8(image::GrayImage::from_fn(256, 1, |x, _| image::Luma([v(x)])))),
            ImageLumaA8(_) => {
                ramp(ImageLumaA8(image::GrayAlphaImage::from_fn(256, 1, |x, _| image::LumaA([v(x), v(x)]))))
            }
            ImageRgb8(_) => ramp(ImageRgb8(image::RgbImage::from_fn(256, 1, |x, _| image::Rgb([v(x); 3])))),
            ImageRgba8(_) => ramp(ImageRgba8(image::RgbaImage::from_fn(256, 1, |x, _| image::Rgba([v(x); 4])))),
            _ => return Decoded::Float { w, h, data: img.into_rgba32f().pixels().map(|p| p.0).collect() },
        };
        Decoded::Bytes { w, h, data: img.into_rgba8().pixels().map(|p| p.0).collect(), ramp }
    }

    /// A texture of this image: colour channels sRGB-decoded if `srgb`, alpha linear.
    fn texture(&self, srgb: bool, wrap: (Wrap, Wrap), nearest: bool) -> Option<Texture> {
        let decode = |p: [f32; 4]| {
            if srgb {
                Vec4::new(srgb_decode(p[0]), srgb_decode(p[1]), srgb_decode(p[2]), p[3])
            } else {
                Vec4::from_array(p)
            }
        };
        match self {
            Decoded::Bytes { w, h, data, ramp } => {
                // The tables hold what the f32 path gives each byte value (the image crate's
                // own u8 → f32 conversion, then the sRGB decode), so both agree to the bit.
                let (mut rgb, mut alpha) = ([0f32; 256], [0f32; 256]);
                for (v, &p) in ramp.iter().enumerate() {
                    let d = decode(p);
                    (rgb[v], alpha[v]) = (d.x, d.w);
                }
                Texture::from_rgba8(*w, *h, data.clone(), rgb, alpha, wrap, nearest)
            }
            Decoded::Float { w, h, data } => {
                Texture::from_rgba32f(*w, *h, data.iter().map(|&p| decode(p)).collect(), wrap, nearest)
            }
        }
    }
}

struct Importer<'a> {
    path: &'a Path,
    base: PathBuf,
    opts: &'a ImportOptions,
    buffers: Vec<Vec<u8>>,
    images: HashMap<usize, Option<Decoded>>,
    textures: HashMap<(usize, bool), Option<u32>>,
    scene: Scene,
    limits: crate::image::Limits,
    caps: SceneLimits,
    /// Total triangles claimed so far (from accessor counts).
    claimed: u64,
    /// Total vertices claimed so far.
    claimed_vertices: u64,
    /// The first limit exceeded: import stops with this error.
    error: Option<Error>,
}

impl Importer<'_> {
    fn warn(&mut self, m: String) {
        if !self.scene.warnings.contains(&m) {
            self.scene.warnings.push(m);
        }
    }

    fn image(&mut self, img: gltf::Image) -> Option<&Decoded> {
        let idx = img.index();
        if !self.images.contains_key(&idx) {
            let bytes: Result<Vec<u8>> = match img.source() {
                gltf::image::Source::View { view, .. } => {
                    let b = self.buffers.get(view.buffer().index());
                    match b {
                        Some(b) if view.offset() + view.length() <= b.len() => {
                            Ok(b[view.offset()..view.offset() + view.length()].to_vec())
                        }
                        _ => Err(fmt_err(self.path, format!("image {idx}: buffer view out of range"))),
                    }
                }
                gltf::image::Source::Uri { uri, .. } => load_uri(uri, &self.base, self.path, self.opts),
            };
            let decoded = bytes.and_then(|b| {
                let mut r = image::ImageReader::new(std::io::Cursor::new(&b))
                    .with_guessed_format()
                    .map_err(|e| fmt_err(self.path, e))?;
                let mut l = image::Limits::default();
                l.max_alloc = Some(self.limits.max_pixels.saturating_mul(16));
                r.limits(l);
                r.decode().map_err(|e| fmt_err(self.path, format!("image {idx}: {e}")))
            });
            let v = match decoded {
                Ok(d) => Some(Decoded::new(d)),
                Err(e) => {
                    self.warn(format!("{e}; the texture is ignored"));
                    None
                }
            };
            self.images.insert(idx, v);
        }
        self.images.get(&idx).and_then(|o| o.as_ref())
    }

    fn texture(&mut self, tex: gltf::Texture, srgb: bool) -> Option<u32> {
        let key = (tex.index(), srgb);
        if let Some(v) = self.textures.get(&key) {
            return *v;
        }
        let sampler = tex.sampler();
        let wrap = |w: gltf::texture::WrappingMode| match w {
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
        };
        let (ws, wt) = (wrap(sampler.wrap_s()), wrap(sampler.wrap_t()));
        let nearest = matches!(sampler.mag_filter(), Some(gltf::texture::MagFilter::Nearest));
        let out = self.image(tex.source()).and_then(|img| img.texture(srgb, (ws, wt), nearest));
        let id = out.map(|t| {
            self.scene.textures.push(t);
            (self.scene.textures.len() - 1) as u32
        });
        self.textures.insert(key, id);
        id
    }

    fn tex_ref(&mut self, tex: gltf::Texture, texcoord: u32, tt: Option<UvTransform>, srgb: bool) -> Option<TexRef> {
        let id = self.texture(tex, srgb)?;
        let mut transform = Mat3::IDENTITY;
        let mut texcoord = texcoord;
        if let Some(t) = tt {
            let [ox, oy] = t.offset;
            let [sx, sy] = t.scale;
            let r = t.rotation;
            // KHR_texture_transform: uv' = T · R · S · uv, with R = [[cos, sin], [-sin, cos]].
            let tm = Mat3::from_cols(Vec3::X, Vec3::Y, Vec3::new(ox, oy, 1.0));
            let rm = Mat3::from_cols(Vec3::new(r.cos(), -r.sin(), 0.0), Vec3::new(r.sin(), r.cos(), 0.0), Vec3::Z);
            let sm = Mat3::from_diagonal(Vec3::new(sx, sy, 1.0));
            transform = tm * rm * sm;
            if let Some(tc) = t.tex_coord {
                texcoord = tc;
            }
        }
        if texcoord > 1 {
            self.warn(format!("a texture uses TEXCOORD_{texcoord}; relight reads TEXCOORD_0 and _1 (using _0)"));
            texcoord = 0;
        }
        Some(TexRef { texture: id, texcoord, transform })
    }

    /// A typed texture slot (the `gltf` crate's `Info`), with its KHR_texture_transform.
    fn info(&mut self, i: gltf::texture::Info, srgb: bool) -> Option<TexRef> {
        let tt = i.texture_transform().map(UvTransform::from_gltf);
        self.tex_ref(i.texture(), i.tex_coord(), tt, srgb)
    }

    /// A texture slot from raw extension JSON (`{"index", "texCoord", "scale",
    /// "extensions": {"KHR_texture_transform"}}`), validated like the typed ones: a bad index
    /// or shape is a warning and the slot is ignored. Returns the reference and its `scale`.
    fn raw_info(
        &mut self,
        doc: &gltf::Document,
        v: Option<&serde_json::Value>,
        srgb: bool,
        slot: &str,
    ) -> Option<(TexRef, f32)> {
        let v = v?;
        let Some(idx) = v.get("index").and_then(|x| x.as_u64()) else {
            self.warn(format!("{slot} has no valid texture index; it is ignored"));
            return None;
        };
        let Some(tex) = usize::try_from(idx).ok().and_then(|i| doc.textures().nth(i)) else {
            self.warn(format!("{slot} refers to texture {idx}, which does not exist; it is ignored"));
            return None;
        };
        let texcoord = v.get("texCoord").and_then(|x| x.as_u64()).unwrap_or(0).min(u32::MAX as u64) as u32;
        let scale = v.get("scale").and_then(|x| x.as_f64()).map(|f| f as f32).filter(|f| f.is_finite()).unwrap_or(1.0);
        let tt = v.get("extensions").and_then(|e| e.get("KHR_texture_transform")).map(UvTransform::from_json);
        self.tex_ref(tex, texcoord, tt, srgb).map(|r| (r, scale))
    }

    fn material(&mut self, doc: &gltf::Document, m: gltf::Material) -> Material {
        let pbr = m.pbr_metallic_roughness();
        let mut out = Material {
            name: m.name().unwrap_or("unnamed").to_string(),
            base_color: Vec4::from_array(pbr.base_color_factor()),
            metallic: pbr.metallic_factor(),
            roughness: pbr.roughness_factor(),
            emissive: Vec3::from_array(m.emissive_factor()) * m.emissive_strength().unwrap_or(1.0),
            double_sided: m.double_sided(),
            ior: m.ior().unwrap_or(1.5),
            unlit: m.unlit(),
            ..Material::default()
        };
        if let Some(i) = pbr.base_color_texture() {
            out.base_color_tex = self.info(i, true);
        }
        if let Some(i) = pbr.metallic_roughness_texture() {
            out.metallic_roughness_tex = self.info(i, false);
        }
        if let Some(i) = m.emissive_texture() {
            out.emissive_tex = self.info(i, true);
        }
        if let Some(i) = m.normal_texture() {
            let tt = i.extension_value("KHR_texture_transform").map(UvTransform::from_json);
            if let Some(r) = self.tex_ref(i.texture(), i.tex_coord(), tt, false) {
                out.normal_tex = Some((r, i.scale()));
            }
        }
        out.alpha = match m.alpha_mode() {
            gltf::material::AlphaMode::Opaque => AlphaMode::Opaque,
            gltf::material::AlphaMode::Mask => AlphaMode::Mask(m.alpha_cutoff().unwrap_or(0.5)),
            gltf::material::AlphaMode::Blend => AlphaMode::Blend,
        };
        if let Some(s) = m.specular() {
            out.specular = s.specular_factor();
            out.specular_color = Vec3::from_array(s.specular_color_factor());
            if let Some(i) = s.specular_texture() {
                out.specular_tex = self.info(i, false);
            }
            if let Some(i) = s.specular_color_texture() {
                out.specular_color_tex = self.info(i, true);
            }
        }
        if let Some(t) = m.transmission() {
            out.transmission = t.transmission_factor();
            if let Some(i) = t.transmission_texture() {
                out.transmission_tex = self.info(i, false);
            }
        }
        if let Some(v) = m.volume() {
            out.thickness = v.thickness_factor();
            out.attenuation_distance = v.attenuation_distance();
            out.attenuation_color = Vec3::from_array(v.attenuation_color());
        }
        let name = out.name.clone();
        let num = |v: &serde_json::Value, k: &str, d: f32| {
            v.get(k).and_then(|x| x.as_f64()).map(|f| f as f32).filter(|f| f.is_finite()).unwrap_or(d)
        };
        let vec3 = |v: &serde_json::Value, k: &str| -> Option<Vec3> {
            let a = v.get(k).and_then(|a| a.as_array()).filter(|a| a.len() == 3);
            let c: Option<Vec<f32>> =
                a.map(|a| a.iter().map(|x| x.as_f64().map(|f| f as f32).filter(|f| f.is_finite())).collect())?;
            c.map(|c| Vec3::new(c[0], c[1], c[2]))
        };
        // KHR_materials_clearcoat and _sheen: the gltf crate keeps them as raw JSON.
        if let Some(c) = m.extension_value("KHR_materials_clearcoat").cloned() {
            out.clearcoat = num(&c, "clearcoatFactor", 0.0);
            out.clearcoat_roughness = num(&c, "clearcoatRoughnessFactor", 0.0);
            let slot = |k: &str| format!("material {name}: KHR_materials_clearcoat {k}");
            out.clearcoat_tex =
                self.raw_info(doc, c.get("clearcoatTexture"), false, &slot("clearcoatTexture")).map(|t| t.0);
            out.clearcoat_roughness_tex = self
                .raw_info(doc, c.get("clearcoatRoughnessTexture"), false, &slot("clearcoatRoughnessTexture"))
                .map(|t| t.0);
            out.clearcoat_normal_tex =
                self.raw_info(doc, c.get("clearcoatNormalTexture"), false, &slot("clearcoatNormalTexture"));
        }
        if let Some(c) = m.extension_value("KHR_materials_sheen").cloned() {
            out.sheen_color = vec3(&c, "sheenColorFactor").unwrap_or(Vec3::ZERO);
            out.sheen_roughness = num(&c, "sheenRoughnessFactor", 0.0);
            let slot = |k: &str| format!("material {name}: KHR_materials_sheen {k}");
            out.sheen_color_tex =
                self.raw_info(doc, c.get("sheenColorTexture"), true, &slot("sheenColorTexture")).map(|t| t.0);
            out.sheen_roughness_tex =
                self.raw_info(doc, c.get("sheenRoughnessTexture"), false, &slot("sheenRoughnessTexture")).map(|t| t.0);
        }
        let sanitize = |x: f32, lo: f32, hi: f32, d: f32| if x.is_finite() { x.clamp(lo, hi) } else { d };
        out.metallic = sanitize(out.metallic, 0.0, 1.0, 1.0);
        out.roughness = sanitize(out.roughness, 0.0, 1.0, 1.0);
        out.specular = sanitize(out.specular, 0.0, 1.0, 1.0);
        out.ior = sanitize(out.ior, 1.0, 10.0, 1.5);
        out.transmission = sanitize(out.transmission, 0.0, 1.0, 0.0);
        out.thickness = sanitize(out.thickness, 0.0, f32::MAX, 0.0);
        out.clearcoat = sanitize(out.clearcoat, 0.0, 1.0, 0.0);
        out.clearcoat_roughness = sanitize(out.clearcoat_roughness, 0.0, 1.0, 0.0);
        out.sheen_roughness = sanitize(out.sheen_roughness, 0.0, 1.0, 0.0);
        if out.attenuation_distance.is_nan() || out.attenuation_distance <= 0.0 {
            out.attenuation_distance = f32::INFINITY;
        }
        let clamp01 = |v: Vec3, d: Vec3| if v.is_finite() { v.clamp(Vec3::ZERO, Vec3::ONE) } else { d };
        out.attenuation_color = clamp01(out.attenuation_color, Vec3::ONE);
        out.sheen_color = clamp01(out.sheen_color, Vec3::ZERO);
        if !out.specular_color.is_finite() {
            out.specular_color = Vec3::ONE;
        }
        out.specular_color = out.specular_color.max(Vec3::ZERO);
        if !out.base_color.is_finite() {
            out.base_color = Vec4::ONE;
        }
        if !out.emissive.is_finite() {
            out.emissive = Vec3::ZERO;
        }
        out
    }

    fn node(&mut self, node: gltf::Node, parent: Mat4, mat_ids: &HashMap<Option<usize>, u32>, depth: usize) {
        if depth > 256 {
            self.warn("node hierarchy deeper than 256 levels: the rest is skipped".into());
            return;
        }
        self.scene.node_count += 1;
        let local = Mat4::from_cols_array_2d(&node.transform().matrix());
        let world = parent * local;
        if let Some(cam) = node.camera() {
            let eye = world.transform_point3(Vec3::ZERO);
            let fwd = world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z);
            let up0 = world.transform_vector3(Vec3::Y).normalize_or(Vec3::Y);
            let right = fwd.cross(up0).normalize_or(Vec3::X);
            let up = right.cross(fwd);
            let name = cam.name().or(node.name()).unwrap_or_default().to_string();
            let (yfov, ortho) = match cam.projection() {
                gltf::camera::Projection::Perspective(p) => {
                    (if p.yfov().is_finite() && p.yfov() > 0.0 { p.yfov() } else { 0.8 }, None)
                }
                gltf::camera::Projection::Orthographic(o) => {
                    let ok = |v: f32| if v.is_finite() && v != 0.0 { v.abs() } else { 1.0 };
                    (0.8, Some((ok(o.xmag()), ok(o.ymag()))))
                }
            };
            self.scene.cameras.push(Camera { name, eye, forward: fwd, up, right, yfov, ortho });
        }
        if let Some(light) = node.light() {
            use gltf::khr_lights_punctual::Kind;
            let kind = match light.kind() {
                Kind::Point => super::PunctualKind::Point,
                Kind::Directional => super::PunctualKind::Directional,
                Kind::Spot { inner_cone_angle, outer_cone_angle } => {
                    super::PunctualKind::Spot { cos_inner: inner_cone_angle.cos(), cos_outer: outer_cone_angle.cos() }
                }
            };
            let intensity = Vec3::from_array(light.color()) * light.intensity();
            if intensity.is_finite() && intensity.max_element() > 0.0 {
                if light.range().is_some() {
                    self.warn("a punctual light's range is ignored (inverse-square falloff everywhere)".into());
                }
                self.scene.lights.push(super::PunctualLight {
                    kind,
                    position: world.transform_point3(Vec3::ZERO),
                    direction: world.transform_vector3(Vec3::NEG_Z).normalize_or(Vec3::NEG_Z),
                    intensity,
                });
            }
        }
        if let Some(mesh) = node.mesh() {
            let normal_m = Mat3::from_mat4(world).inverse().transpose();
            let flip = Mat3::from_mat4(world).determinant() < 0.0;
            for prim in mesh.primitives() {
                if prim.mode() != gltf::mesh::Mode::Triangles {
                    self.warn(format!(
                        "mesh {:?}: primitive mode {:?} is not TRIANGLES; skipped",
                        mesh.name().unwrap_or(""),
                        prim.mode()
                    ));
                    continue;
                }
                let mat = mat_ids.get(&prim.material().index()).copied().unwrap_or(0);
                let name = mesh.name().unwrap_or("").to_string();
                // A panic inside the gltf crate's readers skips the primitive instead of crashing.
                let done = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    self.primitive(&prim, world, normal_m, flip, mat, &name)
                }));
                if done.is_err() {
                    self.warn(format!("mesh {name:?}: a primitive could not be read (malformed accessor); skipped"));
                }
            }
        }
        for child in node.children() {
            self.node(child, world, mat_ids, depth + 1);
        }
    }

    fn primitive(
        &mut self,
        prim: &gltf::Primitive,
        world: Mat4,
        normal_m: Mat3,
        flip: bool,
        mat: u32,
        mesh_name: &str,
    ) {
        // Caps, from the accessors' counts, before any vertex data is read.
        let claim = match prim.indices() {
            Some(i) => i.count() as u64 / 3,
            None => prim.get(&gltf::Semantic::Positions).map_or(0, |a| a.count() as u64 / 3),
        };
        self.claimed = self.claimed.saturating_add(claim);
        let vertices = prim.get(&gltf::Semantic::Positions).map_or(0, |a| a.count() as u64);
        self.claimed_vertices = self.claimed_vertices.saturating_add(vertices);
        let bytes = self
            .claimed
            .saturating_mul(BYTES_PER_TRIANGLE)
            .saturating_add(self.claimed_vertices.saturating_mul(BYTES_PER_VERTEX));
        // The BVH's own ceiling holds whatever the caps say.
        let ceiling = crate::accel::MAX_TRIANGLES as u64;
        let max_triangles = self.caps.max_triangles.min(ceiling);
        if self.claimed > max_triangles || bytes > self.caps.max_bytes {
            if self.error.is_none() && self.claimed > ceiling && self.caps.max_triangles >= ceiling {
                self.error = Some(fmt_err(
                    self.path,
                    format!(
                        "the scene has at least {} triangles, more than the {ceiling} (2^27) relight's BVH can hold",
                        self.claimed
                    ),
                ));
            }
            if self.error.is_none() {
                let (msg, limit, flag) = if self.claimed > max_triangles {
                    (
                        format!("the scene has at least {} triangles", self.claimed),
                        max_triangles,
                        "--max-triangles or RELIGHT_MAX_TRIANGLES",
                    )
                } else {
                    (
                        format!(
                            "the scene needs at least {:.1} MiB ({} triangles × {BYTES_PER_TRIANGLE} B + {} vertices × {BYTES_PER_VERTEX} B)",
                            bytes as f64 / (1u64 << 20) as f64,
                            self.claimed,
                            self.claimed_vertices
                        ),
                        self.caps.max_bytes >> 20,
                        "--max-memory (MiB) or RELIGHT_MAX_MEMORY_MB",
                    )
                };
                self.error = Some(Error::Limit { path: self.path.to_path_buf(), msg, limit, flag });
            }
            return;
        }
        // Component types and shapes the spec allows, checked before the crate reads them
        // (it reaches `unreachable!()` on others; found by fuzzing).
        use gltf::accessor::{DataType as T, Dimensions as D};
        let ok = |a: Option<gltf::Accessor>, types: &[T], dims: &[D]| {
            a.is_none_or(|a| types.contains(&a.data_type()) && dims.contains(&a.dimensions()))
        };
        let checks = [
            ("indices", ok(prim.indices(), &[T::U8, T::U16, T::U32], &[D::Scalar])),
            ("POSITION", ok(prim.get(&gltf::Semantic::Positions), &[T::F32], &[D::Vec3])),
            ("NORMAL", ok(prim.get(&gltf::Semantic::Normals), &[T::F32], &[D::Vec3])),
            ("TANGENT", ok(prim.get(&gltf::Semantic::Tangents), &[T::F32], &[D::Vec4])),
            ("TEXCOORD_0", ok(prim.get(&gltf::Semantic::TexCoords(0)), &[T::F32, T::U8, T::U16], &[D::Vec2])),
            ("TEXCOORD_1", ok(prim.get(&gltf::Semantic::TexCoords(1)), &[T::F32, T::U8, T::U16], &[D::Vec2])),
            ("COLOR_0", ok(prim.get(&gltf::Semantic::Colors(0)), &[T::F32, T::U8, T::U16], &[D::Vec3, D::Vec4])),
        ];
        if let Some((name, _)) = checks.iter().find(|c| !c.1) {
            self.warn(format!("mesh {mesh_name:?}: the {name} accessor has a component type or shape glTF does not allow; primitive skipped"));
            return;
        }
        let buffers = &self.buffers;
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d[..]));
        let Some(pos) = reader.read_positions() else {
            self.warn(format!("mesh {mesh_name:?}: a primitive has no positions; skipped"));
            return;
        };
        let pos: Vec<Vec3> = pos.map(|p| world.transform_point3(Vec3::from_array(p))).collect();
        let nv = pos.len();
        let normals: Option<Vec<Vec3>> =
            reader.read_normals().map(|it| it.map(|n| (normal_m * Vec3::from_array(n)).normalize_or_zero()).collect());
        let uvs: Option<Vec<Vec2>> = reader.read_tex_coords(0).map(|it| it.into_f32().map(Vec2::from_array).collect());
        let uvs1: Option<Vec<Vec2>> = reader.read_tex_coords(1).map(|it| it.into_f32().map(Vec2::from_array).collect());
        let colors: Option<Vec<Vec4>> =
            reader.read_colors(0).map(|it| it.into_rgba_f32().map(Vec4::from_array).collect());
        let tangents: Option<Vec<Vec4>> = reader.read_tangents().map(|it| {
            it.map(|t| {
                let v = Mat3::from_mat4(world) * Vec3::new(t[0], t[1], t[2]);
                v.normalize_or_zero().extend(t[3])
            })
            .collect()
        });
        let indices: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..nv as u32).collect(),
        };
        let sized = |len: Option<usize>| len.is_none_or(|l| l == nv);
        if !sized(normals.as_ref().map(Vec::len))
            || !sized(uvs.as_ref().map(Vec::len))
            || !sized(colors.as_ref().map(Vec::len))
            || !sized(tangents.as_ref().map(Vec::len))
        {
            self.warn(format!(
                "mesh {mesh_name:?}: attribute counts differ from the position count; primitive skipped"
            ));
            return;
        }
        if indices.iter().any(|&i| i as usize >= nv) {
            self.warn(format!("mesh {mesh_name:?}: index out of range ({} vertices); primitive skipped", nv));
            return;
        }
        // The primitive's vertices, in world space, then its triangles over them.
        let base = self.scene.mesh.vertex_count();
        if base + nv > u32::MAX as usize {
            self.warn(format!("mesh {mesh_name:?}: the scene passes 2^32 vertices; primitive skipped"));
            return;
        }
        for i in 0..nv {
            let v = Vertex {
                p: pos[i],
                n: normals.as_ref().map_or(Vec3::ZERO, |n| n[i]),
                uv: uvs.as_ref().map_or(Vec2::ZERO, |u| u[i]),
                uv1: uvs1.as_ref().map(|u| u[i]),
                color: colors.as_ref().map_or(Vec4::ONE, |c| c[i]),
                tangent: tangents.as_ref().map_or(Vec4::ZERO, |t| t[i]),
            };
            // Within u32 range: checked above.
            let _ = self.scene.mesh.push_vertex(&v);
        }
        let mut bad = 0usize;
        let start = self.scene.mesh.len();
        for t in indices.chunks_exact(3) {
            let mut ids = [t[0] as usize, t[1] as usize, t[2] as usize];
            if flip {
                ids.swap(1, 2);
            }
            let p = ids.map(|i| pos[i]);
            if !p.iter().all(|v| v.is_finite()) {
                bad += 1;
                continue;
            }
            let ng = (p[1] - p[0]).cross(p[2] - p[0]);
            if ng.length_squared() == 0.0 || !ng.is_finite() {
                continue; // degenerate: invisible, skip silently
            }
            self.scene.mesh.push_tri(ids.map(|i| (base + i) as u32), mat);
        }
        if bad > 0 {
            self.warn(format!("mesh {mesh_name:?}: {bad} triangles with NaN or infinite positions skipped"));
        }
        // A normal map without tangents: MikkTSpace tangents, as the glTF spec asks.
        let normal_set = self.scene.materials.get(mat as usize).and_then(|m| m.normal_tex.map(|(t, _)| t.texcoord));
        if let (Some(set), None) = (normal_set, &tangents) {
            if !generate_tangents(&mut self.scene.mesh, start, set) {
                self.warn(format!(
                    "mesh {mesh_name:?}: MikkTSpace could not build tangents; per-triangle ones are used"
                ));
            }
        }
    }
}

/// MikkTSpace tangents (Mikkelsen 2008) for the triangles of `mesh` from `start` on, with UV
/// set `set`. MikkTSpace gives a tangent per triangle corner; a vertex whose corners get
/// different tangents is split, so each corner reads its own. Returns `false` if MikkTSpace
/// failed (the tangents are then left at zero).
fn generate_tangents(mesh: &mut Mesh, start: usize, set: u32) -> bool {
    let faces = mesh.len() - start;
    let mut g = MikkGeometry { mesh: &*mesh, start, set, corners: vec![[Vec4::ZERO; 3]; faces] };
    if !mikktspace::generate_tangents(&mut g) {
        return false;
    }
    let corners = g.corners;
    // (vertex, tangent bits) → the vertex that carries that tangent.
    let mut carrier: HashMap<(u32, [u32; 4]), u32> = HashMap::new();
    let mut claimed = std::collections::HashSet::new();
    for (k, tri_corners) in corners.iter().enumerate() {
        let tri = start + k;
        for (c, &tg) in tri_corners.iter().enumerate() {
            let v = mesh.tri(tri as u32).v[c];
            let key = (v, tg.to_array().map(f32::to_bits));
            let target = match carrier.get(&key) {
                Some(&w) => w,
                None if claimed.insert(v) => {
                    mesh.set_tangent(v, tg);
                    v
                }
                None => match mesh.push_vertex(&Vertex { tangent: tg, ..mesh.vertex(v) }) {
                    Some(w) => w,
                    None => return false,
                },
            };
            carrier.insert(key, target);
            mesh.set_corner(tri, c, target);
        }
    }
    true
}

/// The triangles of one primitive, seen by MikkTSpace as faces of three vertices. UVs are
/// given as (u, 1 - v), so that the bitangent points up the image, which is glTF's +Y for
/// normal textures. Zero normals (none in the file) are given as the geometric normal.
struct MikkGeometry<'a> {
    mesh: &'a Mesh,
    start: usize,
    set: u32,
    /// The tangents MikkTSpace returns, per triangle corner.
    corners: Vec<[Vec4; 3]>,
}

impl MikkGeometry<'_> {
    fn vertex(&self, face: usize, vert: usize) -> u32 {
        self.mesh.tri((self.start + face) as u32).v[vert]
    }
}

impl mikktspace::Geometry for MikkGeometry<'_> {
    fn num_faces(&self) -> usize {
        self.corners.len()
    }
    fn num_vertices_of_face(&self, _face: usize) -> usize {
        3
    }
    fn position(&self, face: usize, vert: usize) -> [f32; 3] {
        self.mesh.position(self.vertex(face, vert)).to_array()
    }
    fn normal(&self, face: usize, vert: usize) -> [f32; 3] {
        let n = self.mesh.normal(self.vertex(face, vert));
        if n != Vec3::ZERO {
            return n.to_array();
        }
        let p = self.mesh.positions((self.start + face) as u32);
        (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero().to_array()
    }
    fn tex_coord(&self, face: usize, vert: usize) -> [f32; 2] {
        let uv = self.mesh.uv_set(self.set, self.vertex(face, vert));
        [uv.x, 1.0 - uv.y]
    }
    fn set_tangent_encoded(&mut self, tangent: [f32; 4], face: usize, vert: usize) {
        self.corners[face][vert] = Vec4::from_array(tangent);
    }
}

/// Imports a `.gltf` or `.glb` file.
pub fn import_gltf(path: &Path, opts: &ImportOptions) -> Result<Scene> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    import_gltf_bytes(&bytes, path, opts)
}

/// Imports glTF held in memory; `path` locates external files and names errors.
pub fn import_gltf_bytes(bytes: &[u8], path: &Path, opts: &ImportOptions) -> Result<Scene> {
    let (doc, blob, warnings) = parse_document(bytes, path)?;
    let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut buffers = Vec::new();
    let mut blob = blob;
    for b in doc.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => {
                blob.take().ok_or_else(|| fmt_err(path, "buffer refers to the GLB binary chunk, which is missing"))?
            }
            gltf::buffer::Source::Uri(uri) => load_uri(uri, &base, path, opts)?,
        };
        if data.len() < b.length() {
            return Err(fmt_err(
                path,
                format!("buffer {} holds {} bytes, the file says {}", b.index(), data.len(), b.length()),
            ));
        }
        buffers.push(data);
    }
    let mut imp = Importer {
        path,
        base,
        opts,
        buffers,
        images: HashMap::new(),
        textures: HashMap::new(),
        scene: Scene::default(),
        limits: crate::image::Limits::from_env(),
        caps: opts.limits.unwrap_or_else(SceneLimits::from_env),
        claimed: 0,
        claimed_vertices: 0,
        error: None,
    };
    for w in warnings {
        imp.warn(w);
    }
    // Material 0 is the glTF default material (used by primitives without one).
    imp.scene.materials.push(Material::default());
    let mut mat_ids = HashMap::new();
    mat_ids.insert(None, 0u32);
    for m in doc.materials() {
        let idx = m.index();
        let mat = imp.material(&doc, m);
        imp.scene.materials.push(mat);
        mat_ids.insert(idx, (imp.scene.materials.len() - 1) as u32);
    }
    let scene = doc.default_scene().or_else(|| doc.scenes().next());
    match scene {
        Some(s) => {
            for n in s.nodes() {
                imp.node(n, Mat4::IDENTITY, &mat_ids, 0);
            }
        }
        None => {
            // No scene: every root node.
            let mut is_child = vec![false; doc.nodes().count()];
            for n in doc.nodes() {
                for c in n.children() {
                    is_child[c.index()] = true;
                }
            }
            for n in doc.nodes().filter(|n| !is_child[n.index()]) {
                imp.node(n, Mat4::IDENTITY, &mat_ids, 0);
            }
        }
    }
    if imp.scene.mesh.is_empty() {
        imp.warn("the scene has no triangles".into());
    }
    if let Some(e) = imp.error {
        return Err(e);
    }
    Ok(imp.scene)
}

#[cfg(test)]
mod tests {
    #[test]
    fn data_uris_and_percent_escapes_decode() {
        let bytes: Vec<u8> = (0u8..=255).collect();
        use base64::Engine as _;
        let std = base64::engine::general_purpose::STANDARD.encode(&bytes);
        let url = base64::engine::general_purpose::URL_SAFE_NO_PAD.encode(&bytes);
        assert_eq!(base64_decode(&std).as_deref(), Some(&bytes[..]));
        assert_eq!(base64_decode(&url).as_deref(), Some(&bytes[..]), "URL-safe, unpadded");
        let wrapped: String =
            std.as_bytes().chunks(76).map(|c| std::str::from_utf8(c).unwrap()).collect::<Vec<_>>().join("\r\n");
        assert_eq!(base64_decode(&wrapped).as_deref(), Some(&bytes[..]), "line breaks");
        assert_eq!(base64_decode("AAEC").as_deref(), Some(&[0u8, 1, 2][..]));
        assert_eq!(base64_decode("A*EC"), None);
        assert_eq!(percent_decode("my%20model/tex%C3%A9.png"), "my model/texé.png");
        assert_eq!(percent_decode("100%zz%2"), "100%zz%2", "invalid escapes stay as they are");
    }

    use super::*;

    /// A texture made from the image's bytes holds, texel by texel, the bits of the f32 path
    /// (the image crate's `to_rgba32f`, then the sRGB decode of the colour channels), in every
    /// 8-bit format and for colour and linear use; other formats take the f32 path. Grey with
    /// alpha rounds its bytes differently from RGBA, so one table for all formats would fail.
    #[test]
    fn byte_textures_equal_the_f32_path_in_every_format() {
        use image::DynamicImage::*;
        let mut rng = crate::sampling::rng::Rng::new(4);
        let mut byte = || (rng.next_u64() & 255) as u8;
        let (w, h) = (9u32, 4u32);
        let px: Vec<[u8; 4]> = (0..w * h).map(|_| [byte(), byte(), byte(), byte()]).collect();
        let at = |x: u32, y: u32| px[(y * w + x) as usize];
        let images = [
            ImageLuma8(image::GrayImage::from_fn(w, h, |x, y| image::Luma([at(x, y)[0]]))),
            ImageLumaA8(image::GrayAlphaImage::from_fn(w, h, |x, y| image::LumaA([at(x, y)[0], at(x, y)[3]]))),
            ImageRgb8(image::RgbImage::from_fn(w, h, |x, y| image::Rgb([at(x, y)[0], at(x, y)[1], at(x, y)[2]]))),
            ImageRgba8(image::RgbaImage::from_fn(w, h, |x, y| image::Rgba(at(x, y)))),
            ImageRgb16(image::ImageBuffer::from_fn(w, h, |x, y| {
                image::Rgb(at(x, y).map(|c| c as u16 * 257)[..3].try_into().unwrap())
            })),
        ];
        for img in images {
            let name = format!("{:?}", img.color());
            let f32s = img.to_rgba32f();
            let d = Decoded::new(img);
            for srgb in [false, true] {
                let t = d.texture(srgb, (Wrap::Repeat, Wrap::Repeat), false).unwrap();
                for (x, y, p) in f32s.enumerate_pixels() {
                    let p = p.0;
                    let want = if srgb {
                        Vec4::new(srgb_decode(p[0]), srgb_decode(p[1]), srgb_decode(p[2]), p[3])
                    } else {
                        Vec4::from_array(p)
                    };
                    let got = t.texel(x as usize, y as usize);
                    assert_eq!(
                        got.to_array().map(f32::to_bits),
                        want.to_array().map(f32::to_bits),
                        "{name} srgb {srgb} ({x}, {y})"
                    );
                }
            }
        }
    }

    /// Triangles (0, 2, 1) and (0, 3, 2) over four vertices with normal +Y.
    fn two_triangles(p: [Vec3; 4], uv: [Vec2; 4]) -> Mesh {
        let mut mesh = Mesh::default();
        for k in 0..4 {
            mesh.push_vertex(&Vertex { p: p[k], n: Vec3::Y, uv: uv[k], ..Vertex::default() });
        }
        mesh.push_tri([0, 2, 1], 0);
        mesh.push_tri([0, 3, 2], 0);
        mesh
    }

    #[test]
    fn mikktspace_tangents_follow_the_gltf_convention() {
        // A quad in the XZ plane facing +Y, U along +X and V along +Z (V grows down the image).
        // glTF: T = ∂p/∂u = +X and B = (N × T)·w must point up the image, i.e. to -Z.
        let p =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 1.0), Vec3::new(0.0, 0.0, 1.0)];
        let uv = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(1.0, 1.0), Vec2::new(0.0, 1.0)];
        let mut mesh = two_triangles(p, uv);
        assert!(generate_tangents(&mut mesh, 0, 0));
        assert_eq!(mesh.vertex_count(), 4, "one smooth UV chart: no vertex is split");
        for i in 0..4 {
            let t = mesh.tangent(i);
            assert!((t.truncate() - Vec3::X).length() < 1e-4, "tangent {t}");
            let b = Vec3::Y.cross(t.truncate()) * t.w;
            assert!((b - Vec3::NEG_Z).length() < 1e-4, "bitangent {b}");
        }
    }

    #[test]
    fn mikktspace_splits_vertices_whose_corners_get_different_tangents() {
        // Two triangles sharing the edge 0–2, the second with its UVs mirrored in U (a mirror
        // seam, as on a symmetric model): T = +X on the first, -X on the second. The two shared
        // vertices must be split so that each triangle reads its own tangent.
        let p =
            [Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.0, 1.0), Vec3::new(-1.0, 0.0, 0.0)];
        let uv = [Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0), Vec2::new(1.0, 0.0)];
        let mut mesh = two_triangles(p, uv);
        assert!(generate_tangents(&mut mesh, 0, 0));
        assert_eq!(mesh.vertex_count(), 6, "vertices 0 and 2 are split");
        for (tri, want) in [(0u32, Vec3::X), (1, Vec3::NEG_X)] {
            for v in mesh.tri(tri).v {
                let t = mesh.tangent(v);
                assert!((t.truncate() - want).length() < 1e-4, "triangle {tri}: tangent {t}, want {want}");
                assert_eq!(mesh.position(v), p[[0, 1, 2, 3, 0, 2][v as usize]], "a split vertex keeps its position");
            }
        }
    }
}
