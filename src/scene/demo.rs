//! The built-in demo scene, generated here and stored as `scenes/demo.glb`: a ground plane
//! with a checker texture, a row of five spheres from rough dielectric to polished metal, a
//! textured box, an emissive panel, and a camera. `relight render` with no scene renders it
//! (the file is embedded in the binary, so it works from any folder).

use glam::{Vec2, Vec3};
use serde_json::json;

/// The demo scene as embedded in the binary.
pub const DEMO_GLB: &[u8] = include_bytes!("../../scenes/demo.glb");
/// The demo probe as embedded in the binary (a CC0 city square with a strong sun).
pub const DEMO_PROBE_HDR: &[u8] = include_bytes!("../../probes/city_512.hdr");

/// An indexed mesh.
pub struct MeshData {
    /// Positions.
    pub pos: Vec<Vec3>,
    /// Normals.
    pub nrm: Vec<Vec3>,
    /// UVs.
    pub uv: Vec<Vec2>,
    /// Triangle indices.
    pub idx: Vec<u32>,
}

/// A UV sphere.
pub fn sphere(center: Vec3, r: f32, seg: u32, rings: u32) -> MeshData {
    let mut m = MeshData { pos: vec![], nrm: vec![], uv: vec![], idx: vec![] };
    for j in 0..=rings {
        let v = j as f32 / rings as f32;
        let th = v * std::f32::consts::PI;
        for i in 0..=seg {
            let u = i as f32 / seg as f32;
            let ph = u * 2.0 * std::f32::consts::PI;
            let n = Vec3::new(th.sin() * ph.cos(), th.cos(), -th.sin() * ph.sin());
            m.pos.push(center + r * n);
            m.nrm.push(n);
            m.uv.push(Vec2::new(u, v));
        }
    }
    for j in 0..rings {
        for i in 0..seg {
            let a = j * (seg + 1) + i;
            let b = a + seg + 1;
            m.idx.extend_from_slice(&[a, b, a + 1, a + 1, b, b + 1]);
        }
    }
    m
}

/// A quad with corner `o`, edges `u`, `v` (normal `u × v`), UVs scaled by `tile`.
pub fn quad(o: Vec3, u: Vec3, v: Vec3, tile: f32) -> MeshData {
    let n = u.cross(v).normalize();
    MeshData {
        pos: vec![o, o + u, o + u + v, o + v],
        nrm: vec![n; 4],
        uv: vec![Vec2::new(0.0, 0.0), Vec2::new(tile, 0.0), Vec2::new(tile, tile), Vec2::new(0.0, tile)],
        idx: vec![0, 1, 2, 0, 2, 3],
    }
}

/// An axis-aligned box with centre `c` and half extents `h`, faces wound outwards.
pub fn cuboid(c: Vec3, h: Vec3) -> MeshData {
    let mut m = MeshData { pos: vec![], nrm: vec![], uv: vec![], idx: vec![] };
    let faces = [
        (Vec3::new(-h.x, -h.y, h.z), Vec3::new(2.0 * h.x, 0.0, 0.0), Vec3::new(0.0, 2.0 * h.y, 0.0)),
        (Vec3::new(h.x, -h.y, -h.z), Vec3::new(-2.0 * h.x, 0.0, 0.0), Vec3::new(0.0, 2.0 * h.y, 0.0)),
        (Vec3::new(h.x, -h.y, h.z), Vec3::new(0.0, 0.0, -2.0 * h.z), Vec3::new(0.0, 2.0 * h.y, 0.0)),
        (Vec3::new(-h.x, -h.y, -h.z), Vec3::new(0.0, 0.0, 2.0 * h.z), Vec3::new(0.0, 2.0 * h.y, 0.0)),
        (Vec3::new(-h.x, h.y, h.z), Vec3::new(2.0 * h.x, 0.0, 0.0), Vec3::new(0.0, 0.0, -2.0 * h.z)),
        (Vec3::new(-h.x, -h.y, -h.z), Vec3::new(2.0 * h.x, 0.0, 0.0), Vec3::new(0.0, 0.0, 2.0 * h.z)),
    ];
    for (o, u, v) in faces {
        let q = quad(c + o, u, v, 1.0);
        let base = m.pos.len() as u32;
        m.pos.extend(q.pos);
        m.nrm.extend(q.nrm);
        m.uv.extend(q.uv);
        m.idx.extend(q.idx.iter().map(|i| i + base));
    }
    m
}

fn checker_png() -> Vec<u8> {
    let n = 64u32;
    let mut px = Vec::with_capacity((n * n * 3) as usize);
    for y in 0..n {
        for x in 0..n {
            let c = if ((x / 8) + (y / 8)) % 2 == 0 { [200u8, 200, 196] } else { [70, 72, 80] };
            px.extend_from_slice(&c);
        }
    }
    let mut out = Vec::new();
    use image::ImageEncoder;
    // Writing to a Vec cannot fail for a valid 8-bit RGB buffer.
    let _ = image::codecs::png::PngEncoder::new(&mut out).write_image(&px, n, n, image::ExtendedColorType::Rgb8);
    out
}

/// Builds the demo scene as GLB bytes.
pub fn demo_glb() -> Vec<u8> {
    // (mesh, material index)
    let spheres: Vec<(Vec3, u32)> = (0..5).map(|i| (Vec3::new(-2.0 + i as f32, 0.4, 0.0), i + 1)).collect();
    let mut geoms: Vec<(&str, MeshData, u32)> =
        vec![("ground", quad(Vec3::new(-4.0, 0.0, 3.0), Vec3::new(8.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -7.0), 8.0), 0)];
    for (c, m) in &spheres {
        geoms.push(("sphere", sphere(*c, 0.4, 48, 24), *m));
    }
    geoms.push(("box", cuboid(Vec3::new(0.9, 0.3, -1.3), Vec3::new(0.3, 0.3, 0.3)), 6));
    geoms.push((
        "panel",
        quad(Vec3::new(-1.5, 2.6, -2.0), Vec3::new(0.0, -1.2, 1.2), Vec3::new(1.0, 0.0, 0.0), 1.0),
        7,
    ));
    let materials = json!([
        {"name": "ground", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 0.85}},
        {"name": "rough_dielectric", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.15, 0.1, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.9}},
        {"name": "glossy_dielectric", "pbrMetallicRoughness": {"baseColorFactor": [0.1, 0.4, 0.8, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.25}},
        {"name": "rough_gold", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 0.77, 0.34, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.5}},
        {"name": "brushed_steel", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.82, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.25}},
        {"name": "polished_copper", "pbrMetallicRoughness": {"baseColorFactor": [0.95, 0.64, 0.54, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.05}},
        {"name": "textured_box", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "baseColorFactor": [0.9, 0.85, 0.6, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.5}},
        {"name": "emitter", "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
         "emissiveFactor": [1.0, 0.85, 0.7], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 6.0}}, "doubleSided": false}
    ]);
    build_glb(geoms, materials, &["KHR_materials_emissive_strength"], "relight demo (src/scene/demo.rs)")
}

/// Builds the materials showcase (`scenes/materials.glb`): five spheres on the checker
/// ground, left to right clear glass (a refracting volume), frosted thin-walled glass, green
/// absorbing glass (Beer–Lambert), red paint under a clearcoat, and sheen velvet, with the
/// demo's camera.
pub fn materials_glb() -> Vec<u8> {
    let mut geoms: Vec<(&str, MeshData, u32)> =
        vec![("ground", quad(Vec3::new(-4.0, 0.0, 3.0), Vec3::new(8.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -7.0), 8.0), 0)];
    for i in 0..5 {
        geoms.push(("sphere", sphere(Vec3::new(-2.0 + i as f32, 0.4, 0.0), 0.4, 64, 32), i + 1));
    }
    let materials = json!([
        {"name": "ground", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 0.85}},
        {"name": "clear_glass", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}, "KHR_materials_volume": {"thicknessFactor": 0.8},
                        "KHR_materials_ior": {"ior": 1.5}}},
        {"name": "frosted_thin_glass", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.35},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0}}},
        {"name": "green_glass", "pbrMetallicRoughness": {"metallicFactor": 0.0, "roughnessFactor": 0.0},
         "extensions": {"KHR_materials_transmission": {"transmissionFactor": 1.0},
                        "KHR_materials_volume": {"thicknessFactor": 0.8, "attenuationColor": [0.2, 0.8, 0.3], "attenuationDistance": 0.4}}},
        {"name": "clearcoat_paint", "pbrMetallicRoughness": {"baseColorFactor": [0.6, 0.04, 0.03, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.6},
         "extensions": {"KHR_materials_clearcoat": {"clearcoatFactor": 1.0, "clearcoatRoughnessFactor": 0.05}}},
        {"name": "velvet", "pbrMetallicRoughness": {"baseColorFactor": [0.05, 0.05, 0.25, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.9},
         "extensions": {"KHR_materials_sheen": {"sheenColorFactor": [0.9, 0.6, 0.8], "sheenRoughnessFactor": 0.4}}}
    ]);
    let used = [
        "KHR_materials_transmission",
        "KHR_materials_volume",
        "KHR_materials_ior",
        "KHR_materials_clearcoat",
        "KHR_materials_sheen",
    ];
    build_glb(geoms, materials, &used, "relight materials showcase (src/scene/demo.rs)")
}

/// Writes meshes (name, geometry, material), materials, the checker texture and the demo's
/// camera into a GLB.
fn build_glb(
    geoms: Vec<(&str, MeshData, u32)>,
    materials: serde_json::Value,
    used: &[&str],
    generator: &str,
) -> Vec<u8> {
    let mut bin: Vec<u8> = Vec::new();
    let mut views = vec![];
    let mut accessors = vec![];
    let mut push_view = |bin: &mut Vec<u8>, bytes: &[u8], target: Option<u32>| -> usize {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let off = bin.len();
        bin.extend_from_slice(bytes);
        let mut v = json!({"buffer": 0, "byteOffset": off, "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        views.push(v);
        views.len() - 1
    };
    let mut meshes = vec![];
    let mut nodes = vec![];
    for (name, g, mat) in geoms {
        let f32s = |v: &[f32]| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
        let pos: Vec<f32> = g.pos.iter().flat_map(|p| p.to_array()).collect();
        let nrm: Vec<f32> = g.nrm.iter().flat_map(|p| p.to_array()).collect();
        let uv: Vec<f32> = g.uv.iter().flat_map(|p| p.to_array()).collect();
        let idx: Vec<u8> = g.idx.iter().flat_map(|i| i.to_le_bytes()).collect();
        let (lo, hi) =
            g.pos.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
        let vp = push_view(&mut bin, &f32s(&pos), Some(34962));
        let vn = push_view(&mut bin, &f32s(&nrm), Some(34962));
        let vu = push_view(&mut bin, &f32s(&uv), Some(34962));
        let vi = push_view(&mut bin, &idx, Some(34963));
        let a0 = accessors.len();
        accessors.push(json!({"bufferView": vp, "componentType": 5126, "count": g.pos.len(), "type": "VEC3", "min": lo.to_array(), "max": hi.to_array()}));
        accessors.push(json!({"bufferView": vn, "componentType": 5126, "count": g.pos.len(), "type": "VEC3"}));
        accessors.push(json!({"bufferView": vu, "componentType": 5126, "count": g.pos.len(), "type": "VEC2"}));
        accessors.push(json!({"bufferView": vi, "componentType": 5125, "count": g.idx.len(), "type": "SCALAR"}));
        meshes.push(json!({"name": name, "primitives": [{"attributes": {"POSITION": a0, "NORMAL": a0 + 1, "TEXCOORD_0": a0 + 2}, "indices": a0 + 3, "material": mat}]}));
        nodes.push(json!({"name": name, "mesh": meshes.len() - 1}));
    }
    let png = checker_png();
    let vimg = push_view(&mut bin, &png, None);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let eye = Vec3::new(0.0, 1.6, 4.2);
    let target = Vec3::new(0.0, 0.45, -0.4);
    let f = (target - eye).normalize();
    // Rotation taking -Z to f with +Y kept up: yaw 0, pitch about X.
    let pitch = f.y.asin();
    let q = glam::Quat::from_rotation_x(pitch);
    nodes.push(json!({"name": "camera", "camera": 0, "translation": eye.to_array(), "rotation": q.to_array()}));
    let node_ids: Vec<usize> = (0..nodes.len()).collect();
    let doc = json!({
        "asset": {"version": "2.0", "generator": generator},
        "extensionsUsed": used,
        "scene": 0,
        "scenes": [{"nodes": node_ids}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "cameras": [{"type": "perspective", "perspective": {"yfov": 0.75, "aspectRatio": 16.0 / 9.0, "znear": 0.05}}],
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}],
        "images": [{"bufferView": vimg, "mimeType": "image/png"}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    let mut js = serde_json::to_vec(&doc).unwrap_or_default();
    while !js.len().is_multiple_of(4) {
        js.push(b' ');
    }
    let total = 12 + 8 + js.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(js.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&js);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    out
}

impl MeshData {
    /// Adds the mesh's triangles to a scene with material `material`.
    pub fn add_to(&self, scene: &mut super::Scene, material: u32) {
        let mesh = &mut scene.mesh;
        let base = mesh.vertex_count() as u32;
        for k in 0..self.pos.len() {
            let v = super::Vertex { p: self.pos[k], n: self.nrm[k], uv: self.uv[k], ..Default::default() };
            // The demo's meshes are a few thousand vertices: far from the u32 limit.
            let _ = mesh.push_vertex(&v);
        }
        for t in self.idx.chunks_exact(3) {
            mesh.push_tri([t[0], t[1], t[2]].map(|i| base + i), material);
        }
    }
}
