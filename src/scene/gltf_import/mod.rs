//! glTF 2.0 import (`.gltf` with external or data-URI buffers and images, and `.glb`) through
//! the `gltf` crate: the default scene's node hierarchy with full transforms, every TRIANGLES
//! primitive (indexed or not), positions/normals/tangents/UV0/COLOR_0, metallic-roughness
//! materials with the PBR-next extensions (specular, ior, emissive_strength, transmission,
//! volume, unlit through the crate; clearcoat and sheen from the raw extension JSON, with the
//! same validation) and KHR_texture_transform on every slot, textures decoded once, cameras.
//! Instances are flattened into world space. Required extensions we do not implement are an
//! error naming them; optional ones get one warning each.

mod material;
mod mesh;
mod tangents;
mod uri;

use material::Decoded;
use uri::load_uri;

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

/// Options for importing.
#[derive(Clone, Debug, Default)]
pub struct ImportOptions {
    /// Allow buffer and image URIs outside the model's folder (absolute or `..` paths).
    pub allow_outside: bool,
    /// Caps on triangles and estimated memory; `None`: [`SceneLimits::from_env`].
    pub limits: Option<SceneLimits>,
}

/// Caps on the size of a scene, checked from the accessors' counts before their data is read.
#[derive(Clone, Debug)]
pub struct SceneLimits {
    /// Most triangles (after instancing). Default 2^26 (67 million); `--max-triangles` or
    /// `RELIGHT_MAX_TRIANGLES`.
    pub max_triangles: u64,
    /// The pixel cap of textures, and the memory budget that textures and the estimated scene
    /// memory (triangles × [`BYTES_PER_TRIANGLE`] + vertices × [`BYTES_PER_VERTEX`]) are
    /// charged to.
    pub images: crate::image::Limits,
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
            images: crate::image::Limits::from_env(),
        }
    }
}

fn fmt_err(path: &Path, m: impl std::fmt::Display) -> Error {
    Error::format(path, m.to_string())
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
    check_version(&value, path)?;
    check_references(&value, path)?;
    check_node_trees(&value, path)?;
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

/// Refuses a file whose `asset.version` is not 2.x (glTF 1.0 and future major versions are
/// other formats).
fn check_version(v: &serde_json::Value, path: &Path) -> Result<()> {
    match v.pointer("/asset/version").and_then(|x| x.as_str()) {
        Some(ver) if ver.split('.').next() == Some("2") => Ok(()),
        Some(ver) => Err(fmt_err(path, format!("asset.version is {ver:?}: relight reads glTF 2.x"))),
        None => Err(fmt_err(path, "invalid glTF: no asset.version")),
    }
}

/// Checks that the node hierarchy is what glTF requires, disjoint strict trees: each child
/// exists and has one parent, no node is its own ancestor, and the scenes' root nodes have no
/// parent. Before this check a node listing itself as a child hung the import, and 24 nodes
/// each listing the next twice expanded one quad 2^24 times.
fn check_node_trees(v: &serde_json::Value, path: &Path) -> Result<()> {
    let nodes = v.get("nodes").and_then(|n| n.as_array()).map(|n| n.as_slice()).unwrap_or(&[]);
    let n = nodes.len();
    let tree_err = |m: String| fmt_err(path, format!("invalid glTF: {m}: node hierarchies must be trees"));
    let mut parent: Vec<Option<usize>> = vec![None; n];
    for (i, node) in nodes.iter().enumerate() {
        let children = node.get("children").and_then(|c| c.as_array()).map(|c| c.as_slice()).unwrap_or(&[]);
        for c in children {
            let c = match c.as_u64() {
                Some(c) if (c as usize) < n && c < u64::from(u32::MAX) => c as usize,
                _ => {
                    return Err(fmt_err(
                        path,
                        format!("invalid glTF: node {i} has child {c}, which does not exist (there are {n} nodes)"),
                    ))
                }
            };
            match parent[c] {
                Some(p) if p == i => return Err(tree_err(format!("node {i} lists child {c} twice"))),
                Some(p) => return Err(tree_err(format!("node {c} is a child of both node {p} and node {i}"))),
                None => parent[c] = Some(i),
            }
        }
    }
    // Each node has at most one parent, so a cycle is a chain of parents that comes back:
    // walk up from each node, marking what has been shown to reach a root (linear time).
    let mut state = vec![0u8; n]; // 0 unknown, 1 on the current walk, 2 reaches a root
    let mut walk = Vec::new();
    for start in 0..n {
        let mut k = start;
        while state[k] == 0 {
            state[k] = 1;
            walk.push(k);
            match parent[k] {
                Some(p) => k = p,
                None => break,
            }
        }
        // Stopped at a node of this walk that has a parent: the walk came back to it. (At a
        // root, the walk stops on the root itself, which has none.)
        if state[k] == 1 && parent[k].is_some() {
            return Err(tree_err(format!("node {k} is its own ancestor")));
        }
        for &w in &walk {
            state[w] = 2;
        }
        walk.clear();
    }
    let scenes = v.get("scenes").and_then(|s| s.as_array()).map(|s| s.as_slice()).unwrap_or(&[]);
    for (si, scene) in scenes.iter().enumerate() {
        for r in scene.get("nodes").and_then(|r| r.as_array()).map(|r| r.as_slice()).unwrap_or(&[]) {
            match r.as_u64().map(|r| r as usize).filter(|&r| r < n) {
                None => {
                    return Err(fmt_err(
                        path,
                        format!("invalid glTF: scene {si} has root node {r}, which does not exist"),
                    ))
                }
                Some(r) => {
                    if let Some(p) = parent[r] {
                        return Err(tree_err(format!(
                            "scene {si} has node {r} as a root, but it is a child of node {p}"
                        )));
                    }
                }
            }
        }
    }
    Ok(())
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

struct Importer<'a> {
    path: &'a Path,
    base: PathBuf,
    opts: &'a ImportOptions,
    buffers: Vec<Vec<u8>>,
    images: HashMap<usize, Option<Decoded>>,
    textures: HashMap<(usize, bool), Option<u32>>,
    scene: Scene,
    caps: SceneLimits,
    /// Total triangles claimed so far (from accessor counts).
    claimed: u64,
    /// Bytes of the claimed meshes charged to the memory budget so far.
    charged: u64,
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
}

/// Imports a `.gltf` or `.glb` file.
pub fn import_gltf(path: &Path, opts: &ImportOptions) -> Result<Scene> {
    let bytes = crate::input::read_input(path)?;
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
        caps: opts.limits.clone().unwrap_or_else(SceneLimits::from_env),
        claimed: 0,
        charged: 0,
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
