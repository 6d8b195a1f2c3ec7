//! The command line as a user meets it: help that groups and hides, each verb's own options,
//! flags checked before any work, and `relight tonemap`.

mod common;

use common::{assert_clean_error, relight};
use relight::image::io::{read_image, write_image, WriteOptions};
use relight::image::{Image, Limits};
use std::path::Path;

fn limits() -> Limits {
    Limits::new(1 << 26, 16 << 30)
}

fn write_exr(path: &Path, img: &Image) {
    write_image(path, img, &WriteOptions::default()).unwrap();
}

#[test]
fn render_short_help_is_short_and_grouped() {
    let short = relight(&["render", "-h"]);
    assert_eq!(short.0, 0, "{}", short.2);
    let lines = short.1.lines().count();
    // 15 options in five groups with their blank lines and the header: about 40 lines. The long
    // help lists every option with paragraphs; -h must stay a screenful.
    assert!(lines <= 45, "`render -h` has {lines} lines:\n{}", short.1);
    for heading in ["Scene and camera:", "Lighting:", "Output:", "Advanced sampling:", "Shards, tiles and frames:"] {
        assert!(short.1.contains(heading), "no {heading} in -h:\n{}", short.1);
    }
    // The research knobs and the limits are in --help only.
    for hidden in ["--split", "--fork", "--photons", "--uniform-split", "--max-triangles", "--max-pixels"] {
        assert!(!short.1.contains(hidden), "{hidden} shown by -h");
    }
    let long = relight(&["render", "--help"]);
    for flag in ["--split", "--fork", "--photons", "--uniform-split", "--max-triangles", "--max-pixels", "Limits:"] {
        assert!(long.1.contains(flag), "{flag} missing from --help");
    }
    // Every -h line fits a terminal a little wider than 80 columns but for clap's value lists.
    for verb in ["render", "compare", "convert", "info", "tonemap", "assemble", "merge"] {
        let r = relight(&[verb, "-h"]);
        assert_eq!(r.0, 0, "{verb} -h: {}", r.2);
        let l = relight(&[verb, "--help"]);
        for text in [&r.1, &l.1] {
            assert_eq!(process_words(text), None, "`{verb}` help");
            assert!(!text.contains("BENCHMARKS.md"), "`{verb}` help cites the benchmark tables");
        }
    }
}

/// The first word or path in `text` that speaks of how the project was made rather than of what
/// it does: a work period, a tracker's numbered item, a folder outside the repository. (The
/// words are assembled here so that this file does not hold them itself.)
fn process_words(text: &str) -> Option<String> {
    let lower = text.to_lowercase();
    let period = ["ses", "sion"].concat();
    if let Some(i) = lower.find(&period) {
        return Some(lower[i..].chars().take(40).collect());
    }
    let outside = ["../", "shared/"].concat();
    if let Some(i) = lower.find(&outside) {
        return Some(lower[i..].chars().take(40).collect());
    }
    for item in [["iss", "ue "].concat(), ["iss", "ues "].concat(), ["iss", "ue #"].concat()] {
        for (i, _) in lower.match_indices(&item) {
            let rest = &lower[i + item.len()..];
            if rest.starts_with(|c: char| c.is_ascii_digit()) {
                return Some(lower[i..].chars().take(40).collect());
            }
        }
    }
    None
}

#[test]
fn no_file_speaks_of_how_the_project_was_made() {
    // Every text file of the repository: sources, tests, docs, scripts. `.ci/` is left out: CI
    // runs the real-data suite from the folder beside its checkout, by construction.
    fn walk(dir: &Path, found: &mut Vec<String>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                if !["target", ".git", ".ci", "corpus", "artifacts", "coverage"].contains(&name.as_str()) {
                    walk(&p, found);
                }
            } else if let Ok(text) = std::fs::read_to_string(&p) {
                if let Some(w) = process_words(&text) {
                    found.push(format!("{}: {w:?}", p.display()));
                }
            }
        }
    }
    let mut found = Vec::new();
    walk(Path::new(env!("CARGO_MANIFEST_DIR")), &mut found);
    assert!(found.is_empty(), "files that speak of the process:\n{}", found.join("\n"));
    // The check can fail.
    assert!(process_words(&["see ", "iss", "ue 12"].concat()).is_some());
    assert!(process_words(&["Ses", "sion 4 measured"].concat()).is_some());
    assert!(process_words("issued a prefetch; the shared mesh").is_none());
}

#[test]
fn each_verb_lists_only_the_options_it_uses() {
    for verb in ["convert", "info", "tonemap"] {
        let r = relight(&[verb, "--help"]);
        for unused in ["--max-triangles", "--allow-outside-files", "--spp"] {
            assert!(!r.1.contains(unused), "`{verb} --help` lists {unused}");
        }
        for used in ["--max-pixels", "--max-memory"] {
            assert!(r.1.contains(used), "`{verb} --help` lacks {used}");
        }
    }
    // compare takes --threads like render, and its default strategies include render's default.
    let c = relight(&["compare", "--help"]);
    assert!(c.1.contains("--threads"));
    let default =
        c.1.lines().skip_while(|l| !l.trim_start().starts_with("--strategies")).find(|l| l.contains("[default:"));
    assert!(default.is_some_and(|l| l.contains("mis-normal")), "{}", c.1);
    // The same PNG defaults wherever a PNG is written.
    for verb in ["render", "compare", "convert", "tonemap"] {
        let r = relight(&[verb, "--help"]);
        let tm = r.1.lines().skip_while(|l| !l.trim_start().starts_with("--tonemap")).find(|l| l.contains("[default:"));
        assert!(tm.is_some_and(|l| l.contains("khronos-neutral")), "`{verb}`: tonemap default:\n{}", r.1);
    }
}

#[test]
fn an_unwritable_output_fails_before_the_scene_is_read() {
    let dir = tempfile::tempdir().unwrap();
    // A scene that does not exist: if the output were checked after loading, the error would
    // name the scene. Naming the output shows that nothing was read or rendered first.
    let missing = dir.path().join("nope.glb");
    let m = missing.to_str().unwrap();
    let no_folder = dir.path().join("no/such/folder/x.png");
    for (out, needle) in [
        (no_folder.to_str().unwrap(), "does not exist"),
        (dir.path().to_str().unwrap(), "is a folder"),
        ("x.tiff", "unknown output extension"),
        ("x.jpg", "JPEG output is not supported"),
        ("/proc/relight_test.png", "cannot create a file in /proc"),
    ] {
        let r = relight(&["render", m, "-o", out]);
        assert_clean_error(&r, needle);
        assert!(!r.2.contains("nope.glb"), "the scene was read before the output was checked: {}", r.2);
    }
    // convert and tonemap check theirs before reading the input, too.
    let r = relight(&["convert", m, "--to", "cross", "-o", no_folder.to_str().unwrap()]);
    assert_clean_error(&r, "does not exist");
    let r = relight(&["tonemap", m, "-o", no_folder.to_str().unwrap()]);
    assert_clean_error(&r, "does not exist");
    // compare's output folder must be writable.
    let r = relight(&["compare", m, "-o", "/proc/relight_compare"]);
    assert_clean_error(&r, "/proc/relight_compare");
    assert!(!dir.path().join("no").exists(), "a failed check left a folder behind");
}

#[test]
fn nonsense_numbers_are_refused_with_the_flag_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let o = out.to_str().unwrap();
    let cases: &[(&[&str], &str)] = &[
        (&["--eye", "0,0,0", "--target", "0,0,0"], "same point"),
        (&["--eye", "1,2,3", "--target", "1,2,3"], "same point"),
        (&["--target", "0,0,0"], "--target needs --eye"),
        (&["--fov", "0"], "--fov"),
        (&["--fov", "-30"], "--fov"),
        (&["--fov", "180"], "--fov"),
        // Negative numbers parse alike in both spellings, and are refused by the check.
        (&["--probe-intensity", "-1"], "--probe-intensity"),
        (&["--probe-intensity=-1"], "--probe-intensity"),
        (&["--probe-intensity", "NaN"], "--probe-intensity"),
        (&["--probe-intensity", "inf"], "--probe-intensity"),
        (&["--rotate-y", "NaN"], "--rotate-y"),
        (&["--exposure", "NaN"], "--exposure"),
        (&["--exposure", "1e30"], "--exposure"),
        (&["--time-limit", "-1"], "--time-limit"),
        (&["--time-limit", "NaN"], "--time-limit"),
        (&["--photons", "-1"], "--photons"),
        (&["--background", "-1,0,0"], "--background"),
        (&["--threads", "100000"], "--threads"),
        (&["--pass-spp", "0"], "--pass-spp"),
    ];
    for (args, needle) in cases {
        let mut a = vec!["render", "-o", o];
        a.extend_from_slice(args);
        let r = relight(&a);
        assert_clean_error(&r, needle);
        assert!(!out.exists(), "{args:?} wrote an image");
    }
    // compare and tonemap check the flags they share with render the same way, before work.
    let cmp_dir = dir.path().join("cmp");
    let c = cmp_dir.to_str().unwrap();
    for (args, needle) in [
        (&["--threads", "100000"][..], "--threads"),
        (&["--exposure", "NaN"], "--exposure"),
        (&["--fov", "0"], "--fov"),
        (&["--probe-intensity=-2"], "--probe-intensity"),
        (&["--equal-time", "-1"], "--equal-time"),
    ] {
        let mut a = vec!["compare", "--size", "8x8", "--spp", "2", "--quiet", "-o", c];
        a.extend_from_slice(args);
        assert_clean_error(&relight(&a), needle);
        assert!(!cmp_dir.join("report.json").exists(), "{args:?} wrote a report");
    }
    let t = dir.path().join("t.png");
    let r = relight(&["tonemap", "nope.exr", "--exposure", "inf", "-o", t.to_str().unwrap()]);
    assert_clean_error(&r, "--exposure");
    // A negative rotation is fine (it is a direction), in both spellings.
    for args in [&["--rotate-y", "-90"][..], &["--rotate-y=-90"]] {
        let mut a = vec!["render", "--size", "8x8", "--spp", "1", "--quiet", "-o", o];
        a.extend_from_slice(args);
        let r = relight(&a);
        assert_eq!(r.0, 0, "{args:?}: {}", r.2);
    }
    let p = dir.path().join("p.exr");
    write_exr(&p, &Image::from_fn(8, 4, |_, _| glam::Vec3::ONE));
    let ps = p.to_str().unwrap();
    let dst = dir.path().join("q.exr");
    let d = dst.to_str().unwrap();
    for (args, needle) in [
        (&["--rotate-y", "NaN"][..], "--rotate-y"),
        (&["--exposure", "inf"], "--exposure"),
        (&["--size", "0"], "--size"),
        (&["--size", "18446744073709551615"], "--size"),
    ] {
        let mut a = vec!["convert", ps, "--to", "latlong", "-o", d];
        a.extend_from_slice(args);
        assert_clean_error(&relight(&a), needle);
        assert!(!dst.exists());
    }
}

/// A glTF with one triangle and two cameras without names, on nodes without names.
fn unnamed_cameras_gltf(dir: &Path) -> std::path::PathBuf {
    let pos: [f32; 9] = [-1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
    let bytes: Vec<u8> = pos.iter().flat_map(|f| f.to_le_bytes()).collect();
    let json = serde_json::json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [{"mesh": 0}, {"camera": 0, "translation": [0, 0.5, 3]}, {"camera": 1, "translation": [0, 0.5, 4]}],
        "cameras": [
            {"type": "perspective", "perspective": {"yfov": 0.8, "znear": 0.01}},
            {"type": "perspective", "perspective": {"yfov": 0.6, "znear": 0.01}}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}}]}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 3, "type": "VEC3",
                       "min": [-1, 0, 0], "max": [1, 1, 0]}],
        "bufferViews": [{"buffer": 0, "byteLength": 36}],
        "buffers": [{"byteLength": 36, "uri": format!("data:application/octet-stream;base64,{}", common::base64(&bytes))}]
    });
    let p = dir.join("cams.gltf");
    std::fs::write(&p, serde_json::to_string(&json).unwrap()).unwrap();
    p
}

#[test]
fn unnamed_cameras_are_listed_by_index() {
    let dir = tempfile::tempdir().unwrap();
    let scene = unnamed_cameras_gltf(dir.path());
    let out = dir.path().join("x.exr");
    let (s, o) = (scene.to_str().unwrap(), out.to_str().unwrap());
    let with_camera =
        |c: &str| relight(&["render", s, "--camera", c, "--size", "8x8", "--spp", "1", "--quiet", "-o", o]);
    let r = with_camera("7");
    assert_clean_error(&r, "2 camera(s)");
    assert!(r.2.contains(": 0, 1"), "cameras not listed by index: {}", r.2);
    assert!(!r.2.contains("camera, camera"), "{}", r.2);
    // Index 1 picks the second camera.
    let r = with_camera("1");
    assert_eq!(r.0, 0, "{}", r.2);
}

#[test]
fn convert_refuses_a_picture_shaped_like_a_cross() {
    let dir = tempfile::tempdir().unwrap();
    // A 4:3 render-like image: light everywhere, also where a cross has no face.
    let pic = dir.path().join("render.exr");
    write_exr(&pic, &Image::from_fn(64, 48, |x, y| glam::Vec3::splat(0.2 + (x + y) as f32 / 112.0)));
    let out = dir.path().join("out.exr");
    let (p, o) = (pic.to_str().unwrap(), out.to_str().unwrap());
    let r = relight(&["convert", p, "--to", "latlong", "-o", o]);
    assert_clean_error(&r, "pass --from");
    assert!(r.2.contains("not black"), "{}", r.2);
    assert!(!out.exists(), "a refused conversion wrote a file");
    // Said to be a cross, it converts (the user knows best).
    let r = relight(&["convert", p, "--from", "cross", "--to", "latlong", "-o", o]);
    assert_eq!(r.0, 0, "{}", r.2);
    // A real cross, written by relight, still converts with --from auto (its unused cells are 0),
    // and so does one whose unused cells hold noise under 0.1% of its light.
    let cross = dir.path().join("cross.exr");
    let r = relight(&["convert", "probes/forest_256.hdr", "--to", "cross", "-o", cross.to_str().unwrap()]);
    assert_eq!(r.0, 0, "{}", r.2);
    let r = relight(&["convert", cross.to_str().unwrap(), "--to", "latlong", "-o", o]);
    assert_eq!(r.0, 0, "{}", r.2);
    let (mut img, _) = read_image(&cross, &limits()).unwrap();
    let n = img.width / 4;
    img.set(0, 0, glam::Vec3::splat(1e-4));
    img.set(3 * n + 1, 2 * n + 1, glam::Vec3::splat(1e-4));
    write_exr(&cross, &img);
    let r = relight(&["convert", cross.to_str().unwrap(), "--to", "latlong", "-o", o]);
    assert_eq!(r.0, 0, "{}", r.2);
}

fn info_json(path: &Path, from: &str) -> serde_json::Value {
    let r = relight(&["info", path.to_str().unwrap(), "--from", from, "--json"]);
    assert_eq!(r.0, 0, "{}", r.2);
    serde_json::from_str(&r.1).unwrap()
}

#[test]
fn info_measures_range_and_statistics_over_the_map_itself() {
    let dir = tempfile::tempdir().unwrap();
    // A lat-long test pattern from 0.1 to 1: log2(10) = 3.32 stops, whatever the resolution.
    let ramp = dir.path().join("ramp.exr");
    write_exr(&ramp, &Image::from_fn(1024, 512, |x, _| glam::Vec3::splat(0.1 + 0.9 * x as f32 / 1023.0)));
    let j = info_json(&ramp, "latlong");
    let stops = j["dynamic_range_stops"].as_f64().unwrap();
    // The percentiles cut 1% at the dark end (0.1 → 0.109) and 0.001% at the bright end:
    // log2(1 / 0.109) = 3.20; between that and 3.32.
    assert!((3.15..=3.33).contains(&stops), "dynamic range {stops} stops for a 0.1-1 ramp");
    // One hot and one near-black texel do not move it: at 1024×512 one texel is at most
    // 3.7e-6 of the sphere, under the 1e-5 the bright end leaves out.
    let (mut img, _) = read_image(&ramp, &limits()).unwrap();
    img.set(5, 256, glam::Vec3::splat(1e6));
    img.set(9, 256, glam::Vec3::splat(1e-7));
    write_exr(&ramp, &img);
    let stops2 = info_json(&ramp, "latlong")["dynamic_range_stops"].as_f64().unwrap();
    assert!((stops2 - stops).abs() < 0.05, "{stops} -> {stops2} stops from two outliers");
    // An angular map of constant radiance 2 inside its disk, black outside: the mean over the
    // map's own domain is 2 (over the whole square it would be 2·π/4).
    let ang = dir.path().join("ang.exr");
    write_exr(
        &ang,
        &Image::from_fn(64, 64, |x, y| {
            let (u, v) = ((x as f32 + 0.5) / 32.0 - 1.0, (y as f32 + 0.5) / 32.0 - 1.0);
            glam::Vec3::splat(if u * u + v * v <= 1.0 { 2.0 } else { 0.0 })
        }),
    );
    for from in ["angular", "sphere"] {
        let j = info_json(&ang, from);
        for c in 0..3 {
            let m = j["mean"][c].as_f64().unwrap();
            assert!((m - 2.0).abs() < 1e-9, "{from}: mean {m} over the disk");
            assert_eq!(j["min"][c].as_f64().unwrap(), 2.0, "{from}: min over the disk");
        }
        assert!(j["dynamic_range_stops"].as_f64().unwrap().abs() < 1e-9);
    }
}

/// The 8-bit RGB bytes of a PNG.
fn image_rgb8(path: &Path) -> Vec<u8> {
    image::open(path).unwrap().into_rgb8().into_raw()
}

#[test]
fn tonemap_matches_render_and_re_exposes() {
    let dir = tempfile::tempdir().unwrap();
    let (exr, png) = (dir.path().join("r.exr"), dir.path().join("r.png"));
    let base = ["render", "--size", "48x27", "--spp", "2", "--quiet", "--seed", "3"];
    for (out, extra) in [(&exr, &[][..]), (&png, &["--exposure", "-1", "--tonemap", "agx"])] {
        let mut a = base.to_vec();
        a.extend_from_slice(&["-o", out.to_str().unwrap()]);
        a.extend_from_slice(extra);
        let r = relight(&a);
        assert_eq!(r.0, 0, "{}", r.2);
    }
    // The EXR tonemapped afterwards is the PNG the render wrote, byte for byte.
    let t = dir.path().join("t.png");
    let r =
        relight(&["tonemap", exr.to_str().unwrap(), "--exposure", "-1", "--tonemap", "agx", "-o", t.to_str().unwrap()]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert_eq!(std::fs::read(&t).unwrap(), std::fs::read(&png).unwrap(), "tonemap differs from render's PNG");
    // Auto exposure brings the log-average luminance to 0.18: a constant 0.72 image needs -2 EV.
    let grey = dir.path().join("grey.exr");
    write_exr(&grey, &Image::from_fn(4, 4, |x, _| glam::Vec3::splat(if x == 0 { 0.0 } else { 0.72 })));
    let r = relight(&["tonemap", grey.to_str().unwrap(), "--auto-exposure", "-o", t.to_str().unwrap()]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("exposure -2.00 EV"), "{}", r.2);
    let r = relight(&[
        "tonemap",
        grey.to_str().unwrap(),
        "--auto-exposure",
        "--exposure",
        "0.5",
        "-o",
        t.to_str().unwrap(),
    ]);
    assert!(r.2.contains("exposure -1.50 EV"), "{}", r.2);
    // 0.72 · 2^-1.5 = 0.2546; Khronos PBR Neutral subtracts 0.04 below its shoulder (0.76),
    // then sRGB-encodes to 8 bits: the PNG's byte is that, to rounding.
    let png_bytes = image_rgb8(&t);
    let expect = relight::image::tonemap::srgb_encode(0.72 * 0.5f32.powf(1.5) - 0.04) * 255.0;
    assert!((png_bytes[3] as f32 - expect).abs() <= 0.5 + 1e-3, "byte {}, expected {expect}", png_bytes[3]);
    // Bad input: not a PNG output, a missing input, a broken file.
    assert_clean_error(&relight(&["tonemap", grey.to_str().unwrap(), "-o", "x.exr"]), "writes PNG");
    let missing = dir.path().join("missing.exr");
    assert_clean_error(&relight(&["tonemap", missing.to_str().unwrap(), "-o", t.to_str().unwrap()]), "missing.exr");
    let junk = dir.path().join("junk.exr");
    std::fs::write(&junk, b"not an image").unwrap();
    assert_clean_error(&relight(&["tonemap", junk.to_str().unwrap(), "-o", t.to_str().unwrap()]), "junk.exr");
}
