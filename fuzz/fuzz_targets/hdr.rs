//! Fuzz the HDR decoder: any bytes give an image or an error, never a panic or an
//! allocation above the pixel cap.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let limits = relight::image::Limits::new(1 << 22, 512 << 20);
    let _ = relight::image::hdr::decode_hdr(data, std::path::Path::new("fuzz.hdr"), &limits);
});
