#![allow(clippy::approx_constant)] // the MANIFEST figures are quoted as printed there
//! The real-data suite: runs on the folder `RELIGHT_DATA` names (the probes and models its
//! `MANIFEST.md` lists), with `RELIGHT_DATA=DIR cargo test --release -- --ignored`. Every
//! test panics loudly when the data folder is not given.

mod common;

use common::*;
use relight::image::io::read_image;
use relight::image::Limits;
use relight::probe::resample::cube_to_image;
use relight::probe::stats::{probe_info, TexelSet};
use relight::probe::{read_probe_source, InputMapping, Mapping};

fn limits() -> Limits {
    Limits::new(Limits::DEFAULT_MAX_PIXELS, 16 << 30)
}

fn from_for(path: &str) -> InputMapping {
    if path.starts_with("probes/angular/") {
        InputMapping::Angular
    } else if path.starts_with("probes/sphere/") {
        InputMapping::Sphere
    } else {
        InputMapping::Auto
    }
}

const ALL_PROBES: &[&str] = &[
    "probes/latlong/city_half_zip.exr",
    "probes/latlong/courtyard_half_zip.exr",
    "probes/latlong/forest_half_zip.exr",
    "probes/latlong/forest.hdr",
    "probes/latlong/interior_half_piz.exr",
    "probes/latlong/studio_float_zip.exr",
    "probes/latlong/studio.pfm",
    "probes/latlong/sunrise_float_piz.exr",
    "probes/latlong/sunrise.hdr",
    "probes/latlong/city_dwab.exr",
    "probes/latlong/StageEnvLatLong.exr",
    "probes/latlong/WavyLinesLatLong.exr",
    "probes/latlong/axes_latlong.exr",
    "probes/latlong/ennis.hdr",
    "probes/latlong/grace.hdr",
    "probes/latlong/pisa.hdr",
    "probes/latlong/uffizi.hdr",
    "probes/latlong/chinese_garden_1k.hdr",
    "probes/cube/StageEnvCube.exr",
    "probes/cube/WavyLinesCube.exr",
    "probes/angular/forest_angular_cycles.exr",
    "probes/angular/studio_angular_cycles.exr",
    "probes/angular/axes_angular_cycles.exr",
    "probes/sphere/forest_mirrorball_cycles.exr",
    "probes/sphere/axes_mirrorball_cycles.exr",
    "probes/sphere/WavyLinesSphere.exr",
];

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn every_real_probe_loads_with_its_mapping() {
    let data = data_dir();
    for p in ALL_PROBES {
        let src = read_probe_source(&data.join(p), from_for(p), &limits()).unwrap_or_else(|e| panic!("{p}: {e}"));
        let want = if p.contains("/cube/") {
            Mapping::Strip
        } else if p.contains("/angular/") {
            Mapping::Angular
        } else if p.contains("/sphere/") {
            Mapping::Sphere
        } else {
            Mapping::Latlong
        };
        assert_eq!(src.mapping, want, "{p}");
        let info = probe_info(&src);
        assert!(info.power.iter().all(|&x| x > 0.0 && x.is_finite()), "{p}: {:?}", info.power);
    }
    // What OpenEXR files carry in practice: DWAB decodes; tiled, mip-mapped files give level 0.
    let city = read_probe_source(&data.join("probes/latlong/city_dwab.exr"), InputMapping::Auto, &limits()).unwrap();
    assert_eq!(city.file.compression, "dwab");
    let stage =
        read_probe_source(&data.join("probes/latlong/StageEnvLatLong.exr"), InputMapping::Auto, &limits()).unwrap();
    assert_eq!((stage.file.width, stage.file.height), (1000, 500));
    let sphere =
        read_probe_source(&data.join("probes/sphere/WavyLinesSphere.exr"), InputMapping::Sphere, &limits()).unwrap();
    assert!(sphere.file.channels.starts_with("RGBA"), "{}", sphere.file.channels);
}

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn power_matches_the_manifest() {
    let data = data_dir();
    // ∫ L dω per channel as MANIFEST.md gives it (oiiotool / Blender-side integrals).
    let cases: &[(&str, [f64; 3])] = &[
        ("probes/latlong/forest_half_zip.exr", [6.6578, 6.8146, 7.1469]),
        ("probes/latlong/studio_float_zip.exr", [3.8542, 4.3027, 4.6372]),
        ("probes/latlong/studio.pfm", [3.8542, 4.3027, 4.6372]),
        ("probes/latlong/axes_latlong.exr", [6.2832, 6.2832, 6.2832]),
        ("probes/angular/forest_angular_cycles.exr", [6.6578, 6.8146, 7.1468]),
        ("probes/angular/studio_angular_cycles.exr", [3.8537, 4.3022, 4.6367]),
        ("probes/angular/axes_angular_cycles.exr", [6.2825, 6.2826, 6.2832]),
        ("probes/sphere/forest_mirrorball_cycles.exr", [6.6563, 6.8132, 7.1456]),
    ];
    for (p, want) in cases {
        let src = read_probe_source(&data.join(p), from_for(p), &limits()).unwrap();
        let got = TexelSet::of_source(&src).power();
        for c in 0..3 {
            let rel = (got[c] - want[c]).abs() / want[c];
            // The studio files hold 3 tiny negative values and forest 784 (clamped to 0 here):
            // a difference far below 0.1%.
            assert!(rel < 1e-3, "{p} channel {c}: {} vs MANIFEST {}", got[c], want[c]);
        }
    }
}

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn every_conversion_preserves_the_power_of_real_probes() {
    let data = data_dir();
    let dir = tempfile::tempdir().unwrap();
    // One probe per format, codec and mapping, and the sunniest ones (CI budget: ~30 s).
    let probes = [
        "probes/latlong/city_dwab.exr",
        "probes/latlong/interior_half_piz.exr",
        "probes/latlong/sunrise.hdr",
        "probes/latlong/studio.pfm",
        "probes/latlong/StageEnvLatLong.exr",
        "probes/latlong/chinese_garden_1k.hdr",
        "probes/cube/StageEnvCube.exr",
        "probes/angular/forest_angular_cycles.exr",
        "probes/sphere/forest_mirrorball_cycles.exr",
    ];
    for p in probes {
        let src = read_probe_source(&data.join(p), from_for(p), &limits()).unwrap();
        let p0 = TexelSet::of_source(&src).power();
        for to in ["cross", "latlong", "angular", "sphere", "strip"] {
            let out = dir.path().join(format!("o_{to}.exr"));
            let from = match from_for(p) {
                InputMapping::Angular => "angular",
                InputMapping::Sphere => "sphere",
                _ => "auto",
            };
            let r = relight(&[
                "convert",
                data.join(p).to_str().unwrap(),
                "--from",
                from,
                "--to",
                to,
                "-o",
                out.to_str().unwrap(),
            ]);
            assert_eq!(r.0, 0, "{p} → {to}: {}", r.2);
            let back_from = match to {
                "angular" => InputMapping::Angular,
                "sphere" => InputMapping::Sphere,
                _ => InputMapping::Auto,
            };
            let back = read_probe_source(&out, back_from, &limits()).unwrap();
            let p1 = TexelSet::of_source(&back).power();
            for c in 0..3 {
                let rel = (p1[c] - p0[c]).abs() / p0[c];
                assert!(rel < 0.005, "{p} → {to}: channel {c} {} vs {} ({:.3}%)", p1[c], p0[c], 100.0 * rel);
            }
        }
    }
}

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn openexr_cube_strip_matches_its_latlong_twin() {
    // StageEnvCube.exr (OpenEXR strip, envmap = cube) and StageEnvLatLong.exr are the same
    // scene: read both into cubes of one size and compare.
    let data = data_dir();
    let n = 64;
    let cube = read_probe_source(&data.join("probes/cube/StageEnvCube.exr"), InputMapping::Auto, &limits())
        .unwrap()
        .to_cube(Some(n), 0.0);
    let ll = read_probe_source(&data.join("probes/latlong/StageEnvLatLong.exr"), InputMapping::Auto, &limits())
        .unwrap()
        .to_cube(Some(n), 0.0);
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (a, b) in cube.texels().iter().zip(ll.texels()) {
        num += (*a - *b).length_squared() as f64;
        den += b.length_squared() as f64;
    }
    let e = (num / den).sqrt();
    // Measured 0.034 (two independently filtered versions of a very high-contrast scene);
    // any wrong face order or orientation gives errors near 1.
    assert!(e < 0.1, "strip vs lat-long relative RMSE {e}");
    // A rotated strip (the wrong frame) must be far off: the comparison can fail.
    let wrong = relight::probe::resample::to_cube(&relight::probe::source::Source::Cube(&cube), n, 90.0);
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (a, b) in wrong.texels().iter().zip(ll.texels()) {
        num += (*a - *b).length_squared() as f64;
        den += b.length_squared() as f64;
    }
    assert!((num / den).sqrt() > 0.5);
}

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn cycles_angular_and_mirror_ball_renders_match_our_mappings() {
    // The axes probe rendered by Blender Cycles into an angular map and a mirror ball, against
    // our own conversion of the lat-long axes probe.
    let data = data_dir();
    let ll = read_probe_source(&data.join("probes/latlong/axes_latlong.exr"), InputMapping::Auto, &limits()).unwrap();
    let cube = ll.to_cube(Some(128), 0.0);
    for (file, m, rmax) in [
        ("probes/angular/axes_angular_cycles.exr", Mapping::Angular, 0.97f32),
        ("probes/sphere/axes_mirrorball_cycles.exr", Mapping::Sphere, 0.9),
    ] {
        let (theirs, _) = read_image(&data.join(file), &limits()).unwrap();
        let ours = cube_to_image(&cube, m, theirs.width, theirs.height, 0.0);
        let agreement = |img: &relight::image::Image| {
            let (mut same, mut total) = (0, 0);
            for y in 0..theirs.height {
                for x in 0..theirs.width {
                    let s = 2.0 * (x as f32 + 0.5) / theirs.width as f32 - 1.0;
                    let t = 2.0 * (y as f32 + 0.5) / theirs.height as f32 - 1.0;
                    if s * s + t * t > rmax * rmax {
                        continue;
                    }
                    total += 1;
                    if (img.get(x, y) - theirs.get(x, y)).abs().max_element() < 0.1 {
                        same += 1;
                    }
                }
            }
            same as f64 / total as f64
        };
        let frac = agreement(&ours);
        // Pixels on colour boundaries are blends and may differ; everything else must agree.
        // Measured: 100% of the pixels agree for both maps.
        assert!(frac > 0.98, "{file}: only {:.1}% of pixels agree", 100.0 * frac);
        // A mirrored map agrees on far fewer pixels: the comparison can fail.
        let flipped = relight::image::Image::from_fn(ours.width, ours.height, |x, y| ours.get(ours.width - 1 - x, y));
        let fr = agreement(&flipped);
        assert!(fr < 0.9, "{file}: a mirrored map still agrees on {:.1}%", 100.0 * fr);
    }
}

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn gltf_models_import_with_expected_counts() {
    use relight::scene::gltf_import::import_gltf;
    let data = data_dir();
    // (model, nodes, triangles, materials incl. the default one, textures, cameras), as
    // measured on import; the glTF files' own counts: DamagedHelmet 46356 indices, etc.
    let cases: &[(&str, usize, usize, usize, usize, usize)] = &[
        ("models/DamagedHelmet/DamagedHelmet.glb", 2, 15452, 2, 4, 0),
        ("models/FlightHelmet/FlightHelmet.gltf", 6, 94722, 7, 15, 0),
        ("models/CornellBox/CornellBox.glb", 4, 36, 6, 0, 0),
        // 10 decoded textures: texture 0 is used only by a clearcoatTexture.
        ("models/ClearCoatTest/ClearCoatTest.gltf", 33, 37116, 20, 10, 0),
        ("models/TextureTransformTest/TextureTransformTest.gltf", 12, 24, 10, 5, 0),
        ("models/Cameras/Cameras.gltf", 3, 2, 1, 0, 2), // one perspective, one orthographic
        ("models/BoxTextured/BoxTextured.glb", 2, 12, 2, 1, 0),
    ];
    for &(p, nodes, tris, mats, texs, cams) in cases {
        let s = import_gltf(&data.join(p), &Default::default()).unwrap_or_else(|e| panic!("{p}: {e}"));
        assert_eq!(
            (s.node_count, s.mesh.len(), s.materials.len(), s.textures.len(), s.cameras.len()),
            (nodes, tris, mats, texs, cams),
            "{p}"
        );
    }
    // CornellBox's light is emissive with KHR_materials_emissive_strength.
    let cb = import_gltf(&data.join("models/CornellBox/CornellBox.glb"), &Default::default()).unwrap();
    assert!(cb.materials.iter().any(|m| m.is_emissive()));
    // The gltfpack model requires extensions we do not decode: a clear error naming them.
    let e = import_gltf(&data.join("models/DamagedHelmet_gltfpack_ktx2/DamagedHelmet.glb"), &Default::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("KHR_mesh_quantization") && e.contains("KHR_texture_basisu"), "{e}");
}

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn clearcoat_test_materials_report_the_files_values() {
    use relight::scene::gltf_import::import_gltf;
    let data = data_dir();
    let s = import_gltf(&data.join("models/ClearCoatTest/ClearCoatTest.gltf"), &Default::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    let get = |n: &str| s.materials.iter().find(|m| m.name == n).unwrap_or_else(|| panic!("no material {n}"));
    // Values as written in ClearCoatTest.gltf's KHR_materials_clearcoat objects.
    let simple = get("Simple_Coated");
    assert_eq!((simple.clearcoat, simple.clearcoat_roughness), (1.0, 0.03));
    assert!(simple.clearcoat_tex.is_none() && simple.clearcoat_normal_tex.is_none());
    let partial = get("Partial_Coated");
    assert_eq!((partial.clearcoat, partial.clearcoat_roughness), (1.0, 0.03));
    assert!(partial.clearcoat_tex.is_some());
    let rough = get("RoughVariations_Coated");
    assert_eq!((rough.clearcoat, rough.clearcoat_roughness), (1.0, 1.0));
    assert!(rough.clearcoat_roughness_tex.is_some());
    let coat_norm = get("CoatNorm_Coated");
    assert_eq!(coat_norm.clearcoat_normal_tex.map(|t| t.1), Some(1.0));
    assert!(get("Simple_Base").clearcoat == 0.0);
    // And it renders under a real probe with finite, non-negative pixels (CLI, default camera).
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cc.exr");
    let r = relight(&[
        "render",
        data.join("models/ClearCoatTest/ClearCoatTest.gltf").to_str().unwrap(),
        "--probe",
        data.join("probes/latlong/chinese_garden_1k.hdr").to_str().unwrap(),
        "--size",
        "64x48",
        "--spp",
        "4",
        "--quiet",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    let (img, _) = read_image(&out, &limits()).unwrap();
    assert!(img.pixels.iter().all(|p| p.is_finite() && p.min_element() >= 0.0));
}

#[test]
#[ignore = "real-data suite: needs RELIGHT_DATA"]
fn real_models_render_with_real_probes() {
    let data = data_dir();
    let dir = tempfile::tempdir().unwrap();
    for (m, p) in [
        ("models/FlightHelmet/FlightHelmet.gltf", "probes/latlong/StageEnvLatLong.exr"),
        ("models/CornellBox/CornellBox.glb", "probes/latlong/studio.pfm"),
        ("models/DamagedHelmet/DamagedHelmet.glb", "probes/latlong/chinese_garden_1k.hdr"),
    ] {
        let out = dir.path().join("o.exr");
        let r = relight(&[
            "render",
            data.join(m).to_str().unwrap(),
            "--probe",
            data.join(p).to_str().unwrap(),
            "--size",
            "48x48",
            "--spp",
            "2",
            "--quiet",
            "-o",
            out.to_str().unwrap(),
        ]);
        assert_eq!(r.0, 0, "{m}: {}", r.2);
        let (img, _) = read_image(&out, &limits()).unwrap();
        assert!(img.pixels.iter().all(|p| p.is_finite()), "{m}: non-finite pixels");
        assert!(img.pixels.iter().any(|p| p.max_element() > 0.0), "{m}: black image");
    }
}
