//! Regression tests for inputs found by fuzzing (`fuzz/`): each must give a clear error or
//! a warning and a skipped part, never a panic. The files live in `tests/fuzz_regressions/`,
//! named by target.

use std::path::Path;

#[test]
fn every_fuzz_finding_is_a_clear_error() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        let bytes = std::fs::read(&p).unwrap();
        let result = std::panic::catch_unwind(|| {
            if name.starts_with("checkpoint_") {
                relight::render::checkpoint::load_bytes(&bytes, &p)
                    .map(|_| vec![String::new()])
                    .map_err(|e| e.to_string())
            } else if name.starts_with("gltf_") {
                relight::scene::gltf_import::import_gltf_bytes(&bytes, &p, &Default::default())
                    .map(|s| s.warnings)
                    .map_err(|e| e.to_string())
            } else {
                relight::image::io::decode_image(&bytes, &p, &relight::image::Limits::from_env())
                    .map(|_| Vec::new())
                    .map_err(|e| e.to_string())
            }
        });
        match result.unwrap_or_else(|_| panic!("{name}: panicked")) {
            Err(err) => assert!(err.contains(&name), "{name}: the error does not name the file: {err}"),
            Ok(warnings) => assert!(!warnings.is_empty(), "{name}: accepted without a warning"),
        }
        n += 1;
    }
    assert!(n >= 1, "no regression inputs found");
}

#[test]
fn gltf_primitive_referring_to_a_missing_accessor() {
    // Minimised from the first `gltf` fuzz crash: gltf-json 1.4.1's validation indexed the
    // (empty) accessor list for the POSITION attribute and panicked.
    let p = Path::new("min.gltf");
    for json in [
        r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}]}"#,
        r#"{"asset":{"version":"2.0"},"accessors":[],"meshes":[{"primitives":[{"attributes":{"NORMAL":3},"indices":9}]}]}"#,
        r#"{"asset":{"version":"2.0"},"meshes":[{"primitives":[{"attributes":{},"material":2}]}]}"#,
    ] {
        let e = relight::scene::gltf_import::import_gltf_bytes(json.as_bytes(), p, &Default::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("does not exist"), "{e}");
    }
}

#[test]
fn gltf_accessors_of_types_the_spec_forbids_are_skipped() {
    // From the second `gltf` fuzz crash: FLOAT indices reached `unreachable!()` in gltf 1.4.1.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions/gltf_float_indices.gltf");
    let s = relight::scene::gltf_import::import_gltf(&p, &Default::default()).unwrap();
    assert!(s.mesh.is_empty());
    assert!(s.warnings.iter().any(|w| w.contains("indices accessor")), "{:?}", s.warnings);
}

#[test]
fn checkpoint_whose_byte_count_wraps_around() {
    // From the `checkpoint` fuzz crash: 2^31 × 0x72758080 pixels; × 24 bytes wrapped around
    // usize to the file's own length, passed the length check and allocated 2^61 sums.
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions/checkpoint_wrapping_size.ckpt");
    let bytes = std::fs::read(&p).unwrap();
    let e = match relight::render::checkpoint::load_bytes(&bytes, &p) {
        Ok(_) => panic!("accepted"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("not a relight accumulation file") && e.contains("checkpoint_wrapping_size.ckpt"), "{e}");
}
