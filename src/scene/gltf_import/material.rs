//! Materials and textures: the metallic-roughness model with the PBR-next extensions, texture
//! transforms on every slot, and images decoded once and shared by the textures made from them.

use super::uri::load_uri;
use super::*;

/// A KHR_texture_transform: `uv' = T · R · S · uv`, optionally with another UV set.
#[derive(Clone, Copy, Debug)]
pub(super) struct UvTransform {
    offset: [f32; 2],
    rotation: f32,
    scale: [f32; 2],
    tex_coord: Option<u32>,
}

impl UvTransform {
    pub(super) fn from_gltf(t: gltf::texture::TextureTransform) -> UvTransform {
        UvTransform { offset: t.offset(), rotation: t.rotation(), scale: t.scale(), tex_coord: t.tex_coord() }
    }

    /// From the raw JSON of a texture info's `extensions.KHR_texture_transform` (for the
    /// texture slots the `gltf` crate does not type: normal, clearcoat, sheen). Malformed
    /// members take their defaults.
    pub(super) fn from_json(v: &serde_json::Value) -> UvTransform {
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

/// A decoded glTF image, shared by the textures made from it (a colour texture and a linear one
/// may read the same image): 8-bit images as their RGBA bytes, others as f32 RGBA, still
/// undecoded. The decoder's own image is dropped as soon as this is made, so an import holds
/// each image once.
pub(super) enum Decoded {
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

/// Memory a texture image takes per pixel at its peak: the decoder's image (at most RGBA f32,
/// 16 B) and the copy kept for textures ([`Decoded`]: RGBA bytes or RGBA f32, 16 B at most).
const TEXTURE_BYTES_PER_PIXEL: u64 = 32;

impl Decoded {
    pub(super) fn new(img: image::DynamicImage) -> Decoded {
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
    pub(super) fn texture(&self, srgb: bool, wrap: (Wrap, Wrap), nearest: bool) -> Option<Texture> {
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

impl Importer<'_> {
    pub(super) fn image(&mut self, img: gltf::Image) -> Option<&Decoded> {
        let idx = img.index();
        if !self.images.contains_key(&idx) {
            let bytes: Result<Vec<u8>> = match img.source() {
                gltf::image::Source::View { view, .. } => {
                    let b = self.buffers.get(view.buffer().index());
                    // Checked: a hostile offset near 2^64 must not wrap past the length test.
                    let range = view.offset().checked_add(view.length()).map(|end| view.offset()..end);
                    match (b, range) {
                        (Some(b), Some(r)) if r.end <= b.len() => Ok(b[r].to_vec()),
                        _ => Err(fmt_err(self.path, format!("image {idx}: buffer view out of range"))),
                    }
                }
                gltf::image::Source::Uri { uri, .. } => load_uri(uri, &self.base, self.path, self.opts),
            };
            let decoded = bytes.and_then(|b| self.decode(idx, &b));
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

    /// Decodes image `idx` after checking its size against the pixel cap and charging it to
    /// the memory budget (a failed charge is an error for the import, not a warning).
    fn decode(&mut self, idx: usize, b: &[u8]) -> Result<image::DynamicImage> {
        let reader = || {
            image::ImageReader::new(std::io::Cursor::new(b)).with_guessed_format().map_err(|e| fmt_err(self.path, e))
        };
        let (w, h) = reader()?.into_dimensions().map_err(|e| fmt_err(self.path, format!("image {idx}: {e}")))?;
        let pixels = w as u64 * h as u64;
        let limits = &self.caps.images;
        if pixels > limits.max_pixels || pixels == 0 {
            return Err(fmt_err(self.path, format!("image {idx} is {w}×{h}, over --max-pixels {}", limits.max_pixels)));
        }
        let what = format!("decoding texture image {idx} ({w}×{h})");
        if let Err(e) = limits.budget.charge(self.path, &what, pixels * TEXTURE_BYTES_PER_PIXEL) {
            self.error.get_or_insert(e);
            return Err(fmt_err(self.path, format!("image {idx}: over the memory budget")));
        }
        let mut r = reader()?;
        let mut l = image::Limits::default();
        l.max_alloc = Some(limits.max_pixels.saturating_mul(16));
        r.limits(l);
        r.decode().map_err(|e| fmt_err(self.path, format!("image {idx}: {e}")))
    }

    pub(super) fn texture(&mut self, tex: gltf::Texture, srgb: bool) -> Option<u32> {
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

    pub(super) fn tex_ref(
        &mut self,
        tex: gltf::Texture,
        texcoord: u32,
        tt: Option<UvTransform>,
        srgb: bool,
    ) -> Option<TexRef> {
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
    pub(super) fn info(&mut self, i: gltf::texture::Info, srgb: bool) -> Option<TexRef> {
        let tt = i.texture_transform().map(UvTransform::from_gltf);
        self.tex_ref(i.texture(), i.tex_coord(), tt, srgb)
    }

    /// A texture slot from raw extension JSON (`{"index", "texCoord", "scale",
    /// "extensions": {"KHR_texture_transform"}}`), validated like the typed ones: a bad index
    /// or shape is a warning and the slot is ignored. Returns the reference and its `scale`.
    pub(super) fn raw_info(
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

    pub(super) fn material(&mut self, doc: &gltf::Document, m: gltf::Material) -> Material {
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
}

#[cfg(test)]
mod tests {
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
}
