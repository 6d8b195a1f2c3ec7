//! Fuzz probe loading: format detection by magic, mapping detection (aspect, envmap
//! attribute), cube-cross and strip splitting, and conversion to a small cube map.
#![no_main]
use libfuzzer_sys::fuzz_target;
use relight::probe::InputMapping;

fuzz_target!(|data: &[u8]| {
    let limits = relight::image::Limits::new(1 << 20, 512 << 20);
    let path = std::path::Path::new("fuzz.probe");
    if let Ok((img, info)) = relight::image::io::decode_image(data, path, &limits) {
        let from = match data.first().copied().unwrap_or(0) % 4 {
            0 => InputMapping::Auto,
            1 => InputMapping::Cross,
            2 => InputMapping::Vcross,
            _ => InputMapping::Angular,
        };
        if let Ok(src) = relight::probe::load::probe_from_image(path, img, info, from) {
            let _ = src.to_cube(Some(4), 0.0);
            let _ = relight::probe::stats::probe_info(&src);
        }
    }
});
