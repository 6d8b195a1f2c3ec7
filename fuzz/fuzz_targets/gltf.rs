//! Fuzz glTF/GLB import, data URIs included; external references resolve inside an empty
//! folder (and escaping or network URIs must be refused).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let opts = relight::scene::gltf_import::ImportOptions {
        allow_outside: false,
        limits: Some(relight::scene::gltf_import::SceneLimits {
            max_triangles: 1 << 16,
            images: relight::image::Limits::new(1 << 20, 64 << 20),
        }),
    };
    let dir = std::env::temp_dir().join("relight-fuzz-empty");
    let _ = std::fs::create_dir_all(&dir);
    let _ = relight::scene::gltf_import::import_gltf_bytes(data, &dir.join("fuzz.gltf"), &opts);
});
