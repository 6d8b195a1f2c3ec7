//! The scene: world-space triangles with their shading data, glTF metallic-roughness
//! materials, textures and cameras. Import from glTF is in [`gltf_import`]; the built-in demo
//! scene is written by [`demo`].

pub mod camera;
pub mod demo;
pub mod gltf_import;
pub mod mesh;
pub mod texture;

pub use camera::{Camera, CameraRays};
use glam::{Vec3, Vec4};
pub use mesh::{Mesh, Tri, Vertex};
pub use texture::{TexRef, Texture};

/// How a material's alpha is used (glTF `alphaMode`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AlphaMode {
    /// Alpha ignored.
    Opaque,
    /// Alpha below the cutoff is a hole (also for shadow rays).
    Mask(f32),
    /// Alpha is coverage, treated stochastically.
    Blend,
}

/// A glTF 2.0 metallic-roughness material (spec Appendix B) with the PBR-next extensions:
/// KHR_materials_specular, _ior, _emissive_strength, _transmission, _volume, _clearcoat,
/// _sheen and _unlit. Texture factors multiply their textures, as the specifications say.
#[derive(Clone, Debug)]
pub struct Material {
    /// Name, for messages.
    pub name: String,
    /// Base colour factor (linear RGBA).
    pub base_color: Vec4,
    /// Base colour texture (sRGB).
    pub base_color_tex: Option<TexRef>,
    /// Metallic factor.
    pub metallic: f32,
    /// Roughness factor (perceptual; α = roughness²).
    pub roughness: f32,
    /// Metallic (B) / roughness (G) texture.
    pub metallic_roughness_tex: Option<TexRef>,
    /// Emission (factor × strength), linear RGB radiance.
    pub emissive: Vec3,
    /// Emissive texture (sRGB).
    pub emissive_tex: Option<TexRef>,
    /// Tangent-space normal texture and its scale.
    pub normal_tex: Option<(TexRef, f32)>,
    /// Alpha mode.
    pub alpha: AlphaMode,
    /// Whether back faces are visible and lit as front faces.
    pub double_sided: bool,
    /// KHR_materials_specular `specularFactor` (1 by default).
    pub specular: f32,
    /// KHR_materials_specular `specularColorFactor` (1 by default).
    pub specular_color: Vec3,
    /// KHR_materials_specular `specularTexture` (A channel).
    pub specular_tex: Option<TexRef>,
    /// KHR_materials_specular `specularColorTexture` (RGB, sRGB).
    pub specular_color_tex: Option<TexRef>,
    /// KHR_materials_ior (1.5 by default).
    pub ior: f32,
    /// KHR_materials_transmission `transmissionFactor` (0 by default).
    pub transmission: f32,
    /// KHR_materials_transmission `transmissionTexture` (R channel).
    pub transmission_tex: Option<TexRef>,
    /// KHR_materials_volume `thicknessFactor`: 0 means thin-walled (the default, also without
    /// the extension); above 0 the mesh bounds a volume and refracts.
    pub thickness: f32,
    /// KHR_materials_volume `attenuationColor` (linear; 1 by default).
    pub attenuation_color: Vec3,
    /// KHR_materials_volume `attenuationDistance` in metres (∞ by default).
    pub attenuation_distance: f32,
    /// KHR_materials_clearcoat `clearcoatFactor` (0 by default).
    pub clearcoat: f32,
    /// KHR_materials_clearcoat `clearcoatTexture` (R channel).
    pub clearcoat_tex: Option<TexRef>,
    /// KHR_materials_clearcoat `clearcoatRoughnessFactor` (0 by default).
    pub clearcoat_roughness: f32,
    /// KHR_materials_clearcoat `clearcoatRoughnessTexture` (G channel).
    pub clearcoat_roughness_tex: Option<TexRef>,
    /// KHR_materials_clearcoat `clearcoatNormalTexture` and its scale. Without it the coat uses
    /// the geometric (vertex) normal, not the base layer's normal map.
    pub clearcoat_normal_tex: Option<(TexRef, f32)>,
    /// KHR_materials_sheen `sheenColorFactor` (0 by default: no sheen).
    pub sheen_color: Vec3,
    /// KHR_materials_sheen `sheenColorTexture` (RGB, sRGB).
    pub sheen_color_tex: Option<TexRef>,
    /// KHR_materials_sheen `sheenRoughnessFactor` (0 by default).
    pub sheen_roughness: f32,
    /// KHR_materials_sheen `sheenRoughnessTexture` (A channel).
    pub sheen_roughness_tex: Option<TexRef>,
    /// KHR_materials_unlit: the surface shows its base colour and reflects nothing.
    pub unlit: bool,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            name: "default".into(),
            base_color: Vec4::ONE,
            base_color_tex: None,
            metallic: 1.0,
            roughness: 1.0,
            metallic_roughness_tex: None,
            emissive: Vec3::ZERO,
            emissive_tex: None,
            normal_tex: None,
            alpha: AlphaMode::Opaque,
            double_sided: false,
            specular: 1.0,
            specular_color: Vec3::ONE,
            specular_tex: None,
            specular_color_tex: None,
            ior: 1.5,
            transmission: 0.0,
            transmission_tex: None,
            thickness: 0.0,
            attenuation_color: Vec3::ONE,
            attenuation_distance: f32::INFINITY,
            clearcoat: 0.0,
            clearcoat_tex: None,
            clearcoat_roughness: 0.0,
            clearcoat_roughness_tex: None,
            clearcoat_normal_tex: None,
            sheen_color: Vec3::ZERO,
            sheen_color_tex: None,
            sheen_roughness: 0.0,
            sheen_roughness_tex: None,
            unlit: false,
        }
    }
}

impl Material {
    /// True if the material emits light (unlit materials are not lights: they show their
    /// colour to rays that hit them but are not sampled as emitters).
    pub fn is_emissive(&self) -> bool {
        !self.unlit && self.emissive.max_element() > 0.0
    }

    /// True if the material refracts into a volume (transmission with a KHR_materials_volume
    /// thickness above 0); thin-walled transmission does not.
    pub fn has_volume(&self) -> bool {
        self.transmission > 0.0 && self.thickness > 0.0
    }

    /// Absorption coefficient of the volume, `σ_a = -ln(attenuationColor) / attenuationDistance`
    /// per channel (Beer–Lambert: transmittance `exp(-σ_a d)` over a path of length `d`).
    pub fn absorption(&self) -> Vec3 {
        let d = self.attenuation_distance;
        if !(d.is_finite() && d > 0.0) {
            return Vec3::ZERO;
        }
        let c = self.attenuation_color.clamp(Vec3::splat(1e-6), Vec3::ONE);
        Vec3::new(-c.x.ln(), -c.y.ln(), -c.z.ln()) / d
    }
}

pub use crate::light::punctual::{Incident, PunctualKind, PunctualLight};

/// Indexed triangles in world space, with materials, textures and cameras.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Triangles and their vertex attributes.
    pub mesh: Mesh,
    /// Materials.
    pub materials: Vec<Material>,
    /// Decoded textures.
    pub textures: Vec<Texture>,
    /// Cameras found in the file, in node order.
    pub cameras: Vec<Camera>,
    /// KHR_lights_punctual lights.
    pub lights: Vec<PunctualLight>,
    /// Warnings collected while importing (one line each).
    pub warnings: Vec<String>,
    /// glTF nodes visited.
    pub node_count: usize,
}

impl Scene {
    /// Axis-aligned bounds of all triangles, or `None` for an empty scene.
    pub fn bounds(&self) -> Option<(Vec3, Vec3)> {
        let mut it = self.mesh.triangles().flatten();
        let first = it.next()?;
        Some(it.fold((first, first), |(lo, hi), p| (lo.min(p), hi.max(p))))
    }
}
