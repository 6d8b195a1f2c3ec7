//! The smallest hostile inputs of each class that once hung, aborted or lost a file: each must
//! now fail at once with one clear line and a non-zero exit, within 1 GiB of address space,
//! writing nothing.

mod common;

use common::{assert_clean_error, relight};
use std::path::Path;
use std::time::{Duration, Instant};

/// Address space a refused command may use: 1 GiB (the binary, its threads' stacks and
/// malloc's arenas take about 0.3 GiB of it; each case once took 2.6 to 40 GB or hung).
const MEMORY_BOUND: &str = "--as=1073741824";

/// Runs relight under [`MEMORY_BOUND`] and asserts a clean, quick failure naming `needle`.
fn refused(args: &[&str], needle: &str) {
    let t = Instant::now();
    let out = std::process::Command::new("prlimit")
        .args([MEMORY_BOUND, "--", env!("CARGO_BIN_EXE_relight")])
        .args(args)
        .output()
        .expect("prlimit (util-linux) runs relight");
    let r = (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert_clean_error(&r, needle);
    // Each is refused before any work: well under a second on one core (the bound leaves
    // room for a loaded machine; a hang would be killed by the test harness much later).
    assert!(t.elapsed() < Duration::from_secs(10), "{args:?} took {:?}", t.elapsed());
}

#[test]
fn node_graphs_that_are_not_trees_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let o = out.to_str().unwrap();
    for (name, json, needle) in [
        // Once a hang: a node that is its own child, twice.
        (
            "self.gltf",
            r#"{"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],"nodes":[{"children":[0,0]}]}"#,
            "node 0 lists child 0 twice",
        ),
        // Once 2^24 instances: a node listing the next twice.
        (
            "dag.gltf",
            r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"children":[1,1]},{}]}"#,
            "node 0 lists child 1 twice",
        ),
        (
            "two_parents.gltf",
            r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0,1]}],"nodes":[{"children":[2]},{"children":[2]},{}]}"#,
            "node 2 is a child of both node 0 and node 1",
        ),
        (
            "loop.gltf",
            r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[]}],"nodes":[{"children":[1]},{"children":[0]}]}"#,
            "its own ancestor",
        ),
        (
            "root.gltf",
            r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[1]}],"nodes":[{"children":[1]},{}]}"#,
            "scene 0 has node 1 as a root, but it is a child of node 0",
        ),
        (
            "missing.gltf",
            r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"children":[5]}]}"#,
            "child 5, which does not exist",
        ),
        ("v3.gltf", r#"{"asset":{"version":"3.0"},"scenes":[{"nodes":[]}]}"#, "asset.version is \"3.0\""),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, json).unwrap();
        refused(&["render", p.to_str().unwrap(), "--size", "8x8", "-o", o], needle);
        assert!(!out.exists());
    }
}

#[test]
fn inputs_that_are_not_regular_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.exr");
    let o = out.to_str().unwrap();
    // /dev/zero never ends: once read until memory ran out.
    refused(&["info", "/dev/zero"], "/dev/zero: is not a regular file");
    refused(&["convert", "/dev/zero", "--to", "cross", "-o", o], "not a regular file");
    // A FIFO blocks the open until someone writes: once a hang.
    let fifo = dir.path().join("probe.hdr");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success());
    assert!(made, "mkfifo is part of coreutils");
    let f = fifo.to_str().unwrap();
    refused(&["info", f], "probe.hdr: is not a regular file");
    refused(&["render", "--probe", f, "--size", "8x8", "-o", o], "not a regular file");
    assert!(!out.exists());
}

#[test]
fn an_output_that_is_an_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let probe = dir.path().join("p.hdr");
    std::fs::copy("probes/forest_256.hdr", &probe).unwrap();
    let before = std::fs::read(&probe).unwrap();
    let p = probe.to_str().unwrap();
    let dotted = format!("{}/./p.hdr", dir.path().display());
    refused(&["convert", p, "--to", "latlong", "-o", p], "is also an input");
    refused(&["render", "--probe", p, "--size", "8x8", "-o", &dotted], "is also an input");
    let png = dir.path().join("p.png");
    let q = png.to_str().unwrap();
    assert_eq!(relight(&["tonemap", p, "-o", q]).0, 0);
    let png_before = std::fs::read(&png).unwrap();
    refused(&["tonemap", q, "-o", q], "is also an input");
    assert_eq!(std::fs::read(&png).unwrap(), png_before);
    refused(&["assemble", p, p, "--times", "1,2", "-o", p], "is also an input");
    assert_eq!(std::fs::read(&probe).unwrap(), before, "the input was changed");
}

#[test]
fn a_film_over_the_memory_budget_is_refused_before_loading() {
    // 16384×8192 once aborted at 4 GB; with a budget it is one line.
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("big.png");
    refused(
        &["render", "--size", "16384x8192", "--max-memory", "4000", "-o", o.to_str().unwrap()],
        "--size: the 16384x8192 film needs 16384.0 MiB",
    );
    assert!(!Path::new(&o).exists());
}

#[test]
fn images_that_each_fit_are_refused_when_together_they_do_not() {
    // Three small PNGs that decode to 2048×2048 each: 128 MiB apiece at 32 B per texture
    // pixel, so a 300 MiB budget takes two and refuses the third (each alone was once
    // capped, the total was not).
    let dir = tempfile::tempdir().unwrap();
    let zeros = image::RgbImage::new(2048, 2048);
    for name in ["a.png", "b.png", "c.png"] {
        zeros.save(dir.path().join(name)).unwrap();
        assert!(std::fs::metadata(dir.path().join(name)).unwrap().len() < 200_000);
    }
    let quad = [glam::Vec3::ZERO, glam::Vec3::X, glam::Vec3::new(1.0, 0.0, 1.0), glam::Vec3::Z];
    let json = common::render::quad_gltf(&quad, r#"[{"mesh":0}]"#, "[0]")
        .replace(
            r#""baseColorFactor":[0.8,0.8,0.8,1],"#,
            r#""baseColorTexture":{"index":0},"metallicRoughnessTexture":{"index":1},"#,
        )
        .replace(r#""doubleSided":true"#, r#""doubleSided":true,"emissiveTexture":{"index":2}"#)
        .replace(
            r#""meshes":"#,
            r#""textures":[{"source":0},{"source":1},{"source":2}],"images":[{"uri":"a.png"},{"uri":"b.png"},{"uri":"c.png"}],"meshes":"#,
        );
    let g = dir.path().join("m.gltf");
    std::fs::write(&g, json).unwrap();
    let out = dir.path().join("out.png");
    let (g, o) = (g.to_str().unwrap(), out.to_str().unwrap());
    let args = ["render", g, "--size", "8x8", "--spp", "1", "--quiet", "-o", o];
    refused(
        &[&args[..], &["--max-memory", "300"]].concat(),
        "decoding texture image 2 (2048×2048) needs 128.0 MiB, with 256.0 MiB",
    );
    assert!(!out.exists());
    // With room for all three, the same file renders.
    let r = relight(&[&args[..], &["--max-memory", "500"]].concat());
    assert_eq!(r.0, 0, "{}", r.2);
}

#[test]
fn a_probe_over_what_the_scene_left_of_the_budget_is_refused() {
    // The probe's cube map and distributions are charged after the scene and the film: the
    // 256×128 forest probe makes a 64×64×6 cube (24,576 texels × 60 B = 1.4 MiB), and a 1 MiB
    // budget that holds the film and the decoded probe (0.9 MiB) cannot hold it.
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("o.exr");
    let quad = [glam::Vec3::ZERO, glam::Vec3::X, glam::Vec3::new(1.0, 0.0, 1.0), glam::Vec3::Z];
    let g = dir.path().join("q.gltf");
    std::fs::write(&g, common::render::quad_gltf(&quad, r#"[{"mesh":0}]"#, "[0]")).unwrap();
    let args = ["render", g.to_str().unwrap(), "--probe", "probes/forest_256.hdr", "--size", "8x8", "--spp", "1"];
    refused(
        &[&args[..], &["--max-memory", "1", "-o", o.to_str().unwrap()]].concat(),
        "cube map and its light distributions needs",
    );
    assert!(!o.exists());
}

#[test]
fn a_link_out_of_the_model_folder_is_refused() {
    // The fence on names alone once read a buffer through a symlink to a file outside.
    let dir = tempfile::tempdir().unwrap();
    let model = dir.path().join("model");
    std::fs::create_dir(&model).unwrap();
    std::fs::write(dir.path().join("secret.bin"), [0u8; 16]).unwrap();
    std::os::unix::fs::symlink("../secret.bin", model.join("link.bin")).unwrap();
    let gltf = model.join("m.gltf");
    std::fs::write(&gltf, r#"{"asset":{"version":"2.0"},"buffers":[{"byteLength":16,"uri":"link.bin"}]}"#).unwrap();
    let out = dir.path().join("out.png");
    let (g, o) = (gltf.to_str().unwrap(), out.to_str().unwrap());
    refused(&["render", g, "--size", "8x8", "-o", o], "outside the model's folder");
    assert!(!out.exists());
    // Allowed when asked.
    let r = relight(&["render", g, "--size", "8x8", "--spp", "1", "--allow-outside-files", "-o", o]);
    assert_eq!(r.0, 0, "{}", r.2);
}

#[test]
fn checkpoints_are_sealed_and_checked_against_the_command() {
    // Once: a swapped width and height panicked or wrote another size with exit 0; a sample
    // count of 0 doubled the brightness; NaN sums made a NaN image with exit 0.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.exr");
    let o = out.to_str().unwrap();
    let render = ["render", "--size", "32x16", "--spp", "8", "--pass-spp", "2", "--quiet", "-o", o];
    let mut first = render.to_vec();
    first.extend(["--time-limit", "0"]);
    let r = relight(&first);
    assert_eq!(r.0, 0, "a time limit stops after one pass, with a checkpoint: {}", r.2);
    let ckpt = dir.path().join("c.exr.ckpt");
    let bytes = std::fs::read(&ckpt).unwrap();
    let n = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    // Width, height, region (x0, y0, x1, y1), shard (K, M, N), first sample, spp, then the sums.
    let at = 12 + n;
    let spp_at = at + 40;
    let edit = |name: &str, f: &dyn Fn(&mut Vec<u8>), reseal: bool| {
        let mut b = bytes.clone();
        f(&mut b);
        if reseal {
            let body = b.len() - 8;
            let sum = relight::render::checkpoint::checksum(&b[..body]);
            b[body..].copy_from_slice(&sum.to_le_bytes());
        }
        let p = dir.path().join(name);
        std::fs::write(&p, b).unwrap();
        p.display().to_string()
    };
    let put = |b: &mut Vec<u8>, o: usize, v: u32| b[o..o + 4].copy_from_slice(&v.to_le_bytes());
    let cases = [
        (edit("edited.ckpt", &|b| put(b, spp_at, 1), false), "checksum does not match"),
        (
            edit(
                "swapped.ckpt",
                &|b| {
                    for (o, v) in [(at, 16), (at + 4, 32), (at + 16, 16), (at + 20, 32)] {
                        put(b, o, v);
                    }
                },
                true,
            ),
            "the checkpoint is 16×32, the render is 32×16",
        ),
        (edit("zero.ckpt", &|b| put(b, spp_at, 0), true), "holds no samples"),
        (
            edit("more.ckpt", &|b| put(b, spp_at, 100), true),
            "holds samples 0..100 but shard 0/1 of 8 spp is samples 0..8",
        ),
        (
            edit("huge.ckpt", &|b| b[at + 48..at + 64].copy_from_slice(&i128::MAX.to_le_bytes()), true),
            "pixel 0 has a sum no 2 samples can make",
        ),
    ];
    let before = std::fs::read(&out).unwrap();
    for (p, needle) in &cases {
        let mut args = render.to_vec();
        args.extend(["--resume", p]);
        refused(&args, needle);
        assert_eq!(std::fs::read(&out).unwrap(), before, "{p}: the partial image was replaced");
    }
}

#[test]
fn sizes_and_offsets_from_flags_and_files_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.exr");
    let o = out.to_str().unwrap();
    // A face of 4096 makes a 16384×12288 cross (2.4 GB): once an abort, now over the pixel cap.
    refused(
        &["convert", "probes/forest_256.hdr", "--size", "4096", "--to", "cross", "-o", o],
        "the output would be 16384×12288 = 201326592 pixels at face size 4096",
    );
    // A bufferView offset of 2^64 − 1 under an image once wrapped past the length test and
    // panicked slicing the buffer.
    let gltf = dir.path().join("offset.gltf");
    std::fs::write(
        &gltf,
        r#"{"asset":{"version":"2.0"},"scenes":[{"nodes":[0]}],"nodes":[{"mesh":0}],
        "buffers":[{"byteLength":48,"uri":"data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAAAA"}],
        "bufferViews":[{"buffer":0,"byteLength":36},{"buffer":0,"byteOffset":18446744073709551615,"byteLength":4}],
        "accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}],
        "images":[{"bufferView":1,"mimeType":"image/png"}],"textures":[{"source":0}],
        "materials":[{"pbrMetallicRoughness":{"baseColorTexture":{"index":0}}}],
        "meshes":[{"primitives":[{"attributes":{"POSITION":0},"material":0}]}]}"#,
    )
    .unwrap();
    let png = dir.path().join("o.png");
    let r = relight(&["render", gltf.to_str().unwrap(), "--size", "8x8", "--spp", "1", "-o", png.to_str().unwrap()]);
    assert!(!r.2.contains("panicked"), "{}", r.2);
    assert!(r.2.contains("image 0: buffer view out of range"), "{}", r.2);
    assert!(!out.exists());
}

#[test]
fn an_index_count_that_is_not_whole_triangles_is_said() {
    // Seven indices: two triangles and one stray index, which once passed silently.
    let dir = tempfile::tempdir().unwrap();
    let gltf = dir.path().join("seven.gltf");
    // Four positions (48 bytes) then seven u16 indices 0 1 2 0 2 3 1 (14 bytes, padded to 16).
    let mut buf: Vec<u8> =
        [0f32, 0., 0., 1., 0., 0., 1., 1., 0., 0., 1., 0.].iter().flat_map(|v| v.to_le_bytes()).collect();
    buf.extend([0u16, 1, 2, 0, 2, 3, 1, 0].iter().flat_map(|v| v.to_le_bytes()));
    use base64::Engine as _;
    let uri = base64::engine::general_purpose::STANDARD.encode(&buf);
    std::fs::write(
        &gltf,
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
            "buffers":[{{"byteLength":64,"uri":"data:application/octet-stream;base64,{uri}"}}],
            "bufferViews":[{{"buffer":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":14}}],
            "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}},
                         {{"bufferView":1,"componentType":5123,"count":7,"type":"SCALAR"}}],
            "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1}}]}}]}}"#
        ),
    )
    .unwrap();
    let png = dir.path().join("o.png");
    let r = relight(&["render", gltf.to_str().unwrap(), "--size", "8x8", "--spp", "1", "-o", png.to_str().unwrap()]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("7 indices is not a whole number of triangles; the last 1 ignored"), "{}", r.2);
    assert!(r.2.contains("2 triangles"), "{}", r.2);
}

#[test]
fn accessors_that_do_not_fit_their_views_are_skipped() {
    // From the structure-aware fuzz target: the gltf crate's reader computes
    // `offset + stride · (count − 1) + size` unchecked; a count of 0 underflowed. Such
    // accessors, and strides shorter than an element, now skip the primitive with a warning.
    let dir = tempfile::tempdir().unwrap();
    let uri = "data:application/octet-stream;base64,AAAAAAAAAAAAAAAAAACAPwAAAAAAAAAAAAAAAAAAgD8AAAAAAAAAAAAAAAAAAAAA";
    for (name, view, accessor) in [
        ("count0", r#"{"buffer":0,"byteLength":36}"#, r#""count":0"#),
        ("stride", r#"{"buffer":0,"byteLength":36,"byteStride":4}"#, r#""count":3"#),
        ("past_end", r#"{"buffer":0,"byteLength":36}"#, r#""count":3,"byteOffset":18446744073709551600"#),
    ] {
        let gltf = dir.path().join(format!("{name}.gltf"));
        std::fs::write(
            &gltf,
            format!(
                r#"{{"asset":{{"version":"2.0"}},"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
                "buffers":[{{"byteLength":48,"uri":"{uri}"}}],"bufferViews":[{view}],
                "accessors":[{{"bufferView":0,"componentType":5126,{accessor},"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
                "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}]}}"#
            ),
        )
        .unwrap();
        let png = dir.path().join("o.png");
        let r =
            relight(&["render", gltf.to_str().unwrap(), "--size", "8x8", "--spp", "1", "-o", png.to_str().unwrap()]);
        assert!(!r.2.contains("panicked"), "{name}: {}", r.2);
        assert!(r.2.contains("accessor 0 does not fit its bufferView"), "{name}: {}", r.2);
    }
}

#[test]
fn a_probe_with_nothing_finite_and_bounded_is_said() {
    // Texels of 3e38 are finite, but radiance times a solid angle overflows f32: the render
    // once came out black without a word. Values over 1e20 now count as infinite.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("huge.pfm");
    let (w, h) = (8usize, 4usize);
    let mut b = format!("PF\n{w} {h}\n-1.0\n").into_bytes();
    b.extend((0..w * h * 3).flat_map(|_| 3e38f32.to_le_bytes()));
    std::fs::write(&p, b).unwrap();
    let out = dir.path().join("o.exr");
    let r = relight(&[
        "render",
        "--probe",
        p.to_str().unwrap(),
        "--size",
        "8x8",
        "--spp",
        "1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("huge.pfm: replaced 0 NaN, 96 infinite (or over 1e20)"), "{}", r.2);
    assert!(r.2.contains("huge.pfm: the probe is black everywhere: it lights nothing"), "{}", r.2);
    // `info` counts them too.
    let i = relight(&["info", p.to_str().unwrap()]);
    assert!(i.1.contains("96 Inf"), "{}", i.1);
}
