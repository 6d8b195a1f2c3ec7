//! Writes the built-in demo scene to `scenes/demo.glb`: `cargo run --example make_demo`.
fn main() {
    let bytes = relight::scene::demo::demo_glb();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/demo.glb");
    if let Err(e) = relight::image::atomic::write_bytes_atomic(&path, &bytes) {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    eprintln!("wrote {} ({} bytes)", path.display(), bytes.len());
}
