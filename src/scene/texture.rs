//! Textures: decoded once to linear f32 RGBA, sampled bilinearly with glTF wrap modes and
//! KHR_texture_transform.

use glam::{Mat3, Vec2, Vec3, Vec4};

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

/// A decoded texture (linear values; sRGB textures are decoded at load).
#[derive(Clone, Debug)]
pub struct Texture {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// Texels, row-major, top row first.
    pub texels: Vec<Vec4>,
    /// Wrap in u.
    pub wrap_s: Wrap,
    /// Wrap in v.
    pub wrap_t: Wrap,
    /// Nearest-neighbour magnification (glTF NEAREST mag filter).
    pub nearest: bool,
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

fn wrap(x: i64, n: usize, w: Wrap) -> usize {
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
    /// Bilinear lookup at `uv` (glTF: u right, v down from the top-left of the image).
    pub fn sample(&self, uv: Vec2) -> Vec4 {
        if !uv.is_finite() {
            return self.texels[0];
        }
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        if self.nearest {
            let xi = wrap((x + 0.5).floor() as i64, self.width, self.wrap_s);
            let yi = wrap((y + 0.5).floor() as i64, self.height, self.wrap_t);
            return self.texels[yi * self.width + xi];
        }
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let t = |xi: i64, yi: i64| {
            self.texels[wrap(yi, self.height, self.wrap_t) * self.width + wrap(xi, self.width, self.wrap_s)]
        };
        let top = t(x0, y0).lerp(t(x0 + 1, y0), fx);
        let bot = t(x0, y0 + 1).lerp(t(x0 + 1, y0 + 1), fx);
        top.lerp(bot, fy)
    }

    /// The mean texel value (used to estimate emitted power).
    pub fn mean(&self) -> Vec4 {
        self.texels.iter().copied().sum::<Vec4>() / self.texels.len().max(1) as f32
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
