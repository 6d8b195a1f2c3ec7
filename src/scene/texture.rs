//! Textures: 8-bit images kept as bytes with a decoding table, others as linear f32 RGBA;
//! sampled bilinearly with glTF wrap modes and KHR_texture_transform.

use glam::{Mat3, Vec2, Vec3, Vec4};
use std::sync::Arc;

/// glTF sampler wrap mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Wrap {
    /// REPEAT
    Repeat,
    /// MIRRORED_REPEAT
    Mirror,
    /// CLAMP_TO_EDGE
    Clamp,
}

/// A decoded texture: linear values, sampled bilinearly.
#[derive(Clone, Debug)]
pub struct Texture {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    texels: Texels,
    /// Wrap in u.
    pub wrap_s: Wrap,
    /// Wrap in v.
    pub wrap_t: Wrap,
    /// Nearest-neighbour magnification (glTF NEAREST mag filter).
    pub nearest: bool,
}

/// How a texture's texels are held. 8-bit images (nearly every glTF texture) keep their bytes,
/// 4 per texel, and decode through a 256-entry table per byte value (pbrt-v4 keeps 8-bit images
/// the same way): a quarter of the memory of f32 RGBA, which a model with a dozen 4096²
/// textures needs (3 GB against 0.8 GB). Other images are f32 RGBA.
#[derive(Clone, Debug)]
enum Texels {
    /// RGBA bytes; colour through `rgb` (sRGB-decoded or linear), alpha through `alpha`
    /// (always linear).
    Rgba8 { data: Arc<[[u8; 4]]>, rgb: Box<[f32; 256]>, alpha: Box<[f32; 256]> },
    /// f32 RGBA, linear.
    Rgba32F(Vec<Vec4>),
}

impl Texels {
    #[inline(always)]
    fn get(&self, i: usize) -> Vec4 {
        match self {
            Texels::Rgba8 { data, rgb, alpha } => {
                let [r, g, b, a] = data[i];
                Vec4::new(rgb[r as usize], rgb[g as usize], rgb[b as usize], alpha[a as usize])
            }
            Texels::Rgba32F(t) => t[i],
        }
    }

    fn len(&self) -> usize {
        match self {
            Texels::Rgba8 { data, .. } => data.len(),
            Texels::Rgba32F(t) => t.len(),
        }
    }
}

/// A material's use of a texture: which one, which UV set, and its KHR_texture_transform.
#[derive(Clone, Copy, Debug)]
pub struct TexRef {
    /// Index into `Scene::textures`.
    pub texture: u32,
    /// UV set (0 or 1).
    pub texcoord: u32,
    /// UV transform (KHR_texture_transform: T · R · S), identity when absent.
    pub transform: Mat3,
}

/// Texel index `x` of a row or column of `n` texels under wrap mode `w`. Indices inside
/// `[0, n)` are their own texel in every mode, and bilinear taps almost always are, so they
/// skip the modes' integer division.
#[inline]
fn wrap(x: i64, n: usize, w: Wrap) -> usize {
    if (0..n as i64).contains(&x) {
        return x as usize;
    }
    wrap_outside(x, n, w)
}

/// The texels of indices `x` and `x + 1` (a bilinear footprint's two columns or rows) under
/// wrap mode `w`. Repeating, the second follows from the first without a division, and a
/// power-of-two size takes no division at all (`x mod n` is then `x & (n − 1)`, negative `x`
/// included, in two's complement).
#[inline]
fn wrap_pair(x: i64, n: usize, w: Wrap) -> (usize, usize) {
    match w {
        Wrap::Repeat => {
            let a = if n.is_power_of_two() { (x & (n as i64 - 1)) as usize } else { wrap(x, n, w) };
            (a, if a + 1 == n { 0 } else { a + 1 })
        }
        // Saturating: a huge but finite UV makes `x` the largest i64.
        _ => (wrap(x, n, w), wrap(x.saturating_add(1), n, w)),
    }
}

/// [`wrap`] for any `x`: the modes' definitions (glTF 2.0 `sampler.wrapS` / `wrapT`).
fn wrap_outside(x: i64, n: usize, w: Wrap) -> usize {
    let n = n as i64;
    (match w {
        Wrap::Repeat => x.rem_euclid(n),
        Wrap::Clamp => x.clamp(0, n - 1),
        Wrap::Mirror => {
            let m = x.rem_euclid(2 * n);
            if m < n {
                m
            } else {
                2 * n - 1 - m
            }
        }
    }) as usize
}

impl Texture {
    /// A texture of `width × height` linear f32 RGBA texels (row-major, top row first), or
    /// `None` when the sizes disagree or it is empty.
    pub(crate) fn from_rgba32f(
        width: usize,
        height: usize,
        texels: Vec<Vec4>,
        wrap: (Wrap, Wrap),
        nearest: bool,
    ) -> Option<Self> {
        (width > 0 && height > 0 && texels.len() == width * height).then_some(Texture {
            width,
            height,
            texels: Texels::Rgba32F(texels),
            wrap_s: wrap.0,
            wrap_t: wrap.1,
            nearest,
        })
    }

    /// A texture of `width × height` RGBA bytes (shared: textures made from one image keep one
    /// copy), whose byte value `v` means `rgb[v]` in the colour channels and `alpha[v]` in alpha
    /// (the tables hold the decoded linear values); `None` when the sizes disagree or it is
    /// empty.
    pub(crate) fn from_rgba8(
        width: usize,
        height: usize,
        data: Arc<[[u8; 4]]>,
        rgb: [f32; 256],
        alpha: [f32; 256],
        wrap: (Wrap, Wrap),
        nearest: bool,
    ) -> Option<Self> {
        (width > 0 && height > 0 && data.len() == width * height).then(|| Texture {
            width,
            height,
            texels: Texels::Rgba8 { data, rgb: Box::new(rgb), alpha: Box::new(alpha) },
            wrap_s: wrap.0,
            wrap_t: wrap.1,
            nearest,
        })
    }

    /// Texel `(x, y)`, linear.
    #[inline]
    pub fn texel(&self, x: usize, y: usize) -> Vec4 {
        self.texels.get(y * self.width + x)
    }

    /// Bilinear lookup at `uv` (glTF: u right, v down from the top-left of the image).
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        if !uv.is_finite() {
            return self.texels.get(0);
        }
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        if self.nearest {
            let xi = wrap((x + 0.5).floor() as i64, self.width, self.wrap_s);
            let yi = wrap((y + 0.5).floor() as i64, self.height, self.wrap_t);
            return self.texels.get(yi * self.width + xi);
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        // The footprint's two columns and two rows, each wrapped once rather than once per tap.
        let (c0, c1) = wrap_pair(x0, self.width, self.wrap_s);
        let (r0, r1) = wrap_pair(y0, self.height, self.wrap_t);
        let (r0, r1) = (r0 * self.width, r1 * self.width);
        let t = |row: usize, col: usize| self.texels.get(row + col);
        let top = t(r0, c0).lerp(t(r0, c1), fx);
        let bot = t(r1, c0).lerp(t(r1, c1), fx);
        top.lerp(bot, fy)
    }

    /// The mean texel value (used to estimate emitted power).
    pub fn mean(&self) -> Vec4 {
        (0..self.texels.len()).map(|i| self.texels.get(i)).sum::<Vec4>() / self.texels.len().max(1) as f32
    }
}

impl TexRef {
    /// Applies the UV transform.
    #[inline]
    pub fn uv(&self, uv: Vec2) -> Vec2 {
        let p = self.transform * Vec3::new(uv.x, uv.y, 1.0);
        Vec2::new(p.x, p.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_keeps_each_modes_definition() {
        // The in-range shortcut and the pair's second index must give what the modes'
        // definitions give, on both sides of the range and far outside it.
        let far = [i64::MIN, i64::MIN + 1, -(1 << 40), 1 << 40, i64::MAX - 1, i64::MAX];
        for n in [1usize, 2, 3, 7, 16, 1 << 20] {
            for x in (-40i64..40).chain(far) {
                for w in [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror] {
                    assert_eq!(wrap(x, n, w), wrap_outside(x, n, w), "x {x} n {n} {w:?}");
                    assert!(wrap(x, n, w) < n);
                    let (a, b) = wrap_pair(x, n, w);
                    assert_eq!(a, wrap_outside(x, n, w), "x {x} n {n} {w:?}");
                    if x < i64::MAX {
                        assert_eq!(b, wrap_outside(x + 1, n, w), "x {x} n {n} {w:?}");
                    }
                    assert!(a < n && b < n);
                }
            }
            assert_eq!(wrap(-1, n, Wrap::Repeat), n - 1);
            assert_eq!(wrap(n as i64, n, Wrap::Clamp), n - 1);
            assert_eq!(wrap(-1, n, Wrap::Mirror), 0);
        }
    }

    /// Bytes through the tables sample exactly as the same values stored as f32, at any `uv`,
    /// in every wrap mode, and reject sizes that disagree.
    #[test]
    fn byte_texels_sample_as_their_decoded_values() {
        let mut rng = crate::sampling::rng::Rng::new(9);
        let (w, h) = (7, 5);
        let data: Vec<[u8; 4]> = (0..w * h).map(|_| std::array::from_fn(|_| (rng.next_u64() & 255) as u8)).collect();
        let rgb: [f32; 256] = std::array::from_fn(|v| crate::image::tonemap::srgb_decode(v as f32 / 255.0));
        let alpha: [f32; 256] = std::array::from_fn(|v| v as f32 / 255.0);
        let f32s = data
            .iter()
            .map(|p| Vec4::new(rgb[p[0] as usize], rgb[p[1] as usize], rgb[p[2] as usize], alpha[p[3] as usize]))
            .collect::<Vec<_>>();
        for wrap in [(Wrap::Repeat, Wrap::Mirror), (Wrap::Clamp, Wrap::Repeat)] {
            for nearest in [false, true] {
                let a = Texture::from_rgba8(w, h, data.clone().into(), rgb, alpha, wrap, nearest).unwrap();
                let b = Texture::from_rgba32f(w, h, f32s.clone(), wrap, nearest).unwrap();
                assert_eq!(a.texel(3, 2), b.texel(3, 2));
                for _ in 0..2000 {
                    let uv = Vec2::new(rng.next_f32() * 3.0 - 1.0, rng.next_f32() * 3.0 - 1.0);
                    assert_eq!(a.sample(uv), b.sample(uv), "{uv}");
                }
                assert_eq!(a.mean(), b.mean());
            }
        }
        assert!(Texture::from_rgba8(w, h, data[1..].into(), rgb, alpha, (Wrap::Repeat, Wrap::Repeat), false).is_none());
        assert!(Texture::from_rgba32f(0, 0, Vec::new(), (Wrap::Repeat, Wrap::Repeat), false).is_none());
    }
}
