//! Structure-aware glTF fuzzing: the input is read as a recipe for a document's node graph
//! (children lists that may repeat, loop or point past the end), bufferViews and accessors
//! (offsets, lengths, strides and counts up to 2^64), an image in a bufferView and a mesh, so
//! that mutations reach the importer's graph and range checks rather than the JSON parser.
#![no_main]
use libfuzzer_sys::fuzz_target;
use serde_json::{json, Value};

#[path = "recipe.rs"]
mod recipe;
use recipe::Recipe;

fn document(r: &mut Recipe) -> Value {
    let n = (r.byte() % 32) as u64;
    let nodes: Vec<Value> = (0..n)
        .map(|_| {
            let k = r.byte() % 4;
            let children: Vec<u64> = (0..k).map(|_| r.byte() as u64 % (n + 2)).collect();
            let mut node = json!({ "children": children });
            if r.byte() % 2 == 0 {
                node["mesh"] = json!(0);
            }
            node
        })
        .collect();
    let roots: Vec<u64> = (0..r.byte() % 3).map(|_| r.byte() as u64 % (n + 2)).collect();
    // 64 bytes of a buffer: positions of a triangle, then indices.
    let mut buf: Vec<u8> = [0f32, 0., 0., 1., 0., 0., 0., 1., 0.].iter().flat_map(|v| v.to_le_bytes()).collect();
    buf.extend([0u16, 1, 2, 2, 1, 0].iter().flat_map(|v| v.to_le_bytes()));
    buf.resize(64, 0);
    use base64::Engine as _;
    let uri =
        format!("data:application/octet-stream;base64,{}", base64::engine::general_purpose::STANDARD.encode(&buf));
    let views: Vec<Value> = (0..3)
        .map(|_| {
            let mut v = json!({ "buffer": 0, "byteOffset": r.number(), "byteLength": r.number() });
            if r.byte() % 4 == 0 {
                v["byteStride"] = json!(r.number());
            }
            v
        })
        .collect();
    let accessor = |r: &mut Recipe, ty: &str, ct: u64| {
        json!({ "bufferView": r.byte() % 4, "byteOffset": r.number(), "componentType": ct, "count": r.number(), "type": ty,
                "min": [0, 0, 0], "max": [1, 1, 0] })
    };
    let ct = [5120u64, 5121, 5122, 5123, 5125, 5126][(r.byte() % 6) as usize];
    let accessors = vec![accessor(r, "VEC3", 5126), accessor(r, "SCALAR", ct)];
    json!({
        "asset": { "version": "2.0" },
        "scene": 0,
        "scenes": [{ "nodes": roots }],
        "nodes": nodes,
        "buffers": [{ "byteLength": 64, "uri": uri }],
        "bufferViews": views,
        "accessors": accessors,
        "images": [{ "bufferView": r.byte() % 4, "mimeType": "image/png" }],
        "textures": [{ "source": 0 }],
        "materials": [{ "pbrMetallicRoughness": { "baseColorTexture": { "index": 0 } } }],
        "meshes": [{ "primitives": [{ "attributes": { "POSITION": 0 }, "indices": 1, "material": 0 }] }],
    })
}

fuzz_target!(|data: &[u8]| {
    let doc = document(&mut Recipe(data));
    let bytes = serde_json::to_vec(&doc).unwrap_or_default();
    let opts = relight::scene::gltf_import::ImportOptions {
        allow_outside: false,
        limits: Some(relight::scene::gltf_import::SceneLimits {
            max_triangles: 1 << 16,
            images: relight::image::Limits::new(1 << 20, 64 << 20),
        }),
    };
    let dir = std::env::temp_dir().join("relight-fuzz-empty");
    let _ = std::fs::create_dir_all(&dir);
    let _ = relight::scene::gltf_import::import_gltf_bytes(&bytes, &dir.join("fuzz.gltf"), &opts);
});
