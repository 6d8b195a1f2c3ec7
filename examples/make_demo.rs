//! Writes the built-in demo scene to `scenes/demo.glb` and the materials showcase to
//! `scenes/materials.glb`: `cargo run --example make_demo`.
fn main() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    for (name, bytes) in
        [("demo.glb", relight::scene::demo::demo_glb()), ("materials.glb", relight::scene::demo::materials_glb())]
    {
        let path = dir.join(name);
        if let Err(e) = relight::image::atomic::write_bytes_atomic(&path, &bytes) {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
        eprintln!("wrote {} ({} bytes)", path.display(), bytes.len());
    }
}
