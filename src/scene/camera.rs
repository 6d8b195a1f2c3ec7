//! Pinhole cameras (glTF perspective: looks along local -Z, +Y up, +X right).

use glam::{Vec2, Vec3};

/// A perspective camera.
#[derive(Clone, Debug)]
pub struct Camera {
    /// Name (the glTF camera's, else its node's; empty when neither has one).
    pub name: String,
    /// Eye position.
    pub eye: Vec3,
    /// Unit forward direction.
    pub forward: Vec3,
    /// Unit up direction (orthogonal to forward).
    pub up: Vec3,
    /// Unit right direction.
    pub right: Vec3,
    /// Vertical field of view in radians (perspective cameras).
    pub yfov: f32,
    /// For an orthographic camera, the half extents `(xmag, ymag)` of the view (glTF); `None`
    /// for a perspective camera.
    pub ortho: Option<(f32, f32)>,
}

impl Camera {
    /// A camera at `eye` looking at `target`, with +Y as the up hint.
    pub fn look_at(name: &str, eye: Vec3, target: Vec3, yfov: f32) -> Camera {
        let forward = (target - eye).normalize_or(Vec3::NEG_Z);
        let hint = if forward.cross(Vec3::Y).length_squared() < 1e-8 { Vec3::Z } else { Vec3::Y };
        let right = forward.cross(hint).normalize();
        let up = right.cross(forward);
        Camera { name: name.into(), eye, forward, up, right, yfov, ortho: None }
    }

    /// The camera orbited about the vertical axis through `center` by `degrees`,
    /// counter-clockwise seen from above (the probe's `--rotate-y` sense,
    /// [`crate::probe::mapping::rotate_y`]): eye and orientation turn together, so the camera
    /// keeps looking at what it looked at, from the side.
    pub fn orbit_y(&self, center: Vec3, degrees: f32) -> Camera {
        use crate::probe::mapping::rotate_y;
        Camera {
            eye: center + rotate_y(self.eye - center, degrees),
            forward: rotate_y(self.forward, degrees),
            up: rotate_y(self.up, degrees),
            right: rotate_y(self.right, degrees),
            ..self.clone()
        }
    }

    /// A camera that frames a bounding sphere from a 3/4 view looking slightly down.
    pub fn framing(center: Vec3, radius: f32, aspect: f32) -> Camera {
        let yfov = 40f32.to_radians();
        let half = (yfov * 0.5).min((yfov * 0.5).tan().atan2(1.0 / aspect.max(1e-3)));
        let dist = radius.max(1e-3) / half.sin() * 1.05;
        let dir = Vec3::new(0.6, 0.35, 1.0).normalize();
        Camera::look_at("auto", center + dir * dist, center, yfov)
    }

    /// The ray (origin, unit direction) through film point `p` in `[0,1]²` (x right, y down) for
    /// aspect w/h. Orthographic cameras keep glTF's `ymag` and widen `xmag` to the image's aspect.
    #[inline]
    pub fn ray(&self, p: Vec2, aspect: f32) -> (Vec3, Vec3) {
        self.rays(aspect).ray(p)
    }

    /// The camera prepared for images of aspect w/h: what every ray shares is computed once.
    #[inline]
    pub fn rays(&self, aspect: f32) -> CameraRays<'_> {
        let scale = match self.ortho {
            None => (self.yfov * 0.5).tan(),
            Some((_, ymag)) => ymag,
        };
        CameraRays { cam: self, scale, aspect }
    }
}

/// A [`Camera`] prepared for one image aspect ([`Camera::rays`]).
#[derive(Clone, Copy, Debug)]
pub struct CameraRays<'a> {
    cam: &'a Camera,
    /// `tan(yfov / 2)` for a perspective camera, `ymag` for an orthographic one.
    scale: f32,
    aspect: f32,
}

impl CameraRays<'_> {
    /// The ray (origin, unit direction) through film point `p` in `[0,1]²` (x right, y down):
    /// screen point `s = ((2p.x − 1)·k·aspect, (1 − 2p.y)·k)` with `k` = `scale`; a
    /// perspective ray leaves the eye along `forward + s.x·right + s.y·up`, an orthographic
    /// one leaves `eye + s.x·right + s.y·up` along `forward`.
    #[inline]
    pub fn ray(&self, p: Vec2) -> (Vec3, Vec3) {
        let c = self.cam;
        let sx = (2.0 * p.x - 1.0) * self.scale * self.aspect;
        let sy = (1.0 - 2.0 * p.y) * self.scale;
        match c.ortho {
            None => (c.eye, (c.forward + sx * c.right + sy * c.up).normalize()),
            Some(_) => (c.eye + sx * c.right + sy * c.up, c.forward),
        }
    }

    /// The eye (the origin of a perspective camera's rays).
    #[inline]
    pub fn eye(&self) -> Vec3 {
        self.cam.eye
    }

    /// True for a perspective camera.
    #[inline]
    pub fn is_perspective(&self) -> bool {
        self.cam.ortho.is_none()
    }

    /// The inverse of [`Self::ray`] for a perspective camera: the film point whose ray leaves
    /// the eye along `d` (any length), with the film's importance factor `1 / (A cos³θ)`, where
    /// `A = 4k²·aspect` is the film's area on the image plane at distance 1 and `θ` the angle
    /// between `d` and the view direction (a film area `dp` at `p` sees `dω = cos³θ dp`).
    /// `None` outside the film, behind the eye, and for orthographic cameras.
    #[inline]
    pub fn film_point_of(&self, d: Vec3) -> Option<(Vec2, f32)> {
        let c = self.cam;
        let z = d.dot(c.forward);
        if c.ortho.is_some() || z <= 0.0 {
            return None;
        }
        let (sx, sy) = (d.dot(c.right) / z, d.dot(c.up) / z);
        let p = Vec2::new(0.5 * (sx / (self.scale * self.aspect) + 1.0), 0.5 * (1.0 - sy / self.scale));
        if !(0.0..1.0).contains(&p.x) || !(0.0..1.0).contains(&p.y) {
            return None;
        }
        let cos = z / d.length();
        Some((p, 1.0 / (4.0 * self.scale * self.scale * self.aspect * cos * cos * cos)))
    }
}
