//! KHR_lights_punctual lights: point, spot and directional. They are delta lights, so every
//! strategy samples them explicitly (`integrator::direct`).

use glam::Vec3;

/// The kind of a KHR_lights_punctual light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PunctualKind {
    /// Point light: radiant intensity `I` (glTF's candela, used as intensity in the scene's units).
    Point,
    /// Spot light with the cosines of its inner and outer cone angles.
    Spot {
        /// cos(innerConeAngle)
        cos_inner: f32,
        /// cos(outerConeAngle)
        cos_outer: f32,
    },
    /// Directional light: irradiance `E` on a surface facing it (glTF's lux).
    Directional,
}

/// A KHR_lights_punctual light in world space.
#[derive(Clone, Copy, Debug)]
pub struct PunctualLight {
    /// Kind.
    pub kind: PunctualKind,
    /// Position (point and spot).
    pub position: Vec3,
    /// Unit direction the light shines along (the node's -Z).
    pub direction: Vec3,
    /// Colour × intensity.
    pub intensity: Vec3,
}

impl PunctualLight {
    /// What arrives at point `p` from the light ([`Incident`]).
    #[inline]
    pub(crate) fn incident(&self, p: Vec3) -> Incident {
        match self.kind {
            PunctualKind::Directional => Incident { wi: -self.direction, dist: f32::INFINITY, li: self.intensity },
            _ => {
                let d = self.position - p;
                let dist2 = d.length_squared().max(1e-12);
                let dist = dist2.sqrt();
                let wi = d / dist;
                let mut li = self.intensity / dist2;
                if let PunctualKind::Spot { cos_inner, cos_outer } = self.kind {
                    let scale = 1.0 / (cos_inner - cos_outer).max(1e-3);
                    let t = ((-wi).dot(self.direction) * scale - cos_outer * scale).clamp(0.0, 1.0);
                    li *= t * t;
                }
                Incident { wi, dist, li }
            }
        }
    }
}

/// What arrives at a point from a punctual light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Incident {
    /// Unit direction towards the light.
    pub wi: Vec3,
    /// Distance to the light (∞ for a directional light).
    pub dist: f32,
    /// Incident radiance factor: intensity / d² with the spot's smooth cone falloff (glTF
    /// spec), or the directional light's irradiance.
    pub li: Vec3,
}
