//! Fuzz checkpoint loading.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = relight::render::checkpoint::load_bytes(data, std::path::Path::new("fuzz.ckpt"));
});
