//! Data passes and compositing output: closed-form passes of hand-built scenes, coverage alpha,
//! passes that leave the beauty unchanged, and EXR layers, metadata, PNG alpha and merged
//! shards as written by the binary.

mod common;

use common::*;
use glam::{Vec3, Vec4};
use relight::integrator::{Background, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::aov::{DataPass, Layout, Output, NO_DEPTH};
use relight::render::{render_from, Film};
use relight::scene::demo::quad;
use relight::scene::{Camera, Material, Scene};

/// Renders `scene` under a constant sky of radiance 1 with the passes of `layout`.
fn render_passes(scene: Scene, background: Background, cam: &Camera, (w, h): (usize, usize), layout: Layout) -> Output {
    let env = EnvLight::new(&CubeMap::constant(8, Vec3::ONE), EnvLightOptions::new());
    let world = World::build(scene, env, LightSelect::Power, background);
    let o = opts(w, h, 8, 3, Strategy::MisNormal, 4);
    let film = Film::new(w, h).with_layout(layout);
    Output::of_film(&render_from(&world, cam, &o, film, None).film)
}

fn plane(p: &Output, pass: DataPass, c: usize) -> &[f32] {
    &p.passes.iter().find(|x| x.pass == pass).expect("pass written").planes[c]
}

/// A Lambertian sheet of albedo (0.2, 0.4, 0.6) in the plane z = 0 covering x in [x0, 50],
/// seen head-on from z = 3.
fn sheet(x0: f32) -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(Material {
        base_color: Vec4::new(0.2, 0.4, 0.6, 1.0),
        metallic: 0.0,
        roughness: 1.0,
        ..Default::default()
    });
    quad(Vec3::new(x0, -50.0, 0.0), Vec3::new(50.0 - x0, 0.0, 0.0), Vec3::new(0.0, 100.0, 0.0), 1.0)
        .add_to(&mut scene, 0);
    scene
}

/// Head-on to a plane 3 m away: depth is 3 in every pixel (camera-space depth, not the ray's
/// length, which grows to 3/cos 20° at the corners), the normal faces the camera, the
/// position lies on the plane, the albedo is the base colour and the alpha is 1. Tolerances:
/// f32 rounding of t·(d·forward) and of a mean of 8 equal values, under 1e-5 relative.
#[test]
fn passes_of_a_plane_seen_head_on_are_its_closed_forms() {
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 40f32.to_radians());
    let out = render_passes(sheet(-50.0), Background::Probe, &cam, (16, 12), Layout::new(&DataPass::ALL, false));
    for i in 0..16 * 12 {
        assert!(
            (plane(&out, DataPass::Depth, 0)[i] - 3.0).abs() < 3e-5,
            "depth {}",
            plane(&out, DataPass::Depth, 0)[i]
        );
        let n = Vec3::new(
            plane(&out, DataPass::Normal, 0)[i],
            plane(&out, DataPass::Normal, 1)[i],
            plane(&out, DataPass::Normal, 2)[i],
        );
        assert!((n - Vec3::Z).length() < 1e-5, "normal {n}");
        assert!(plane(&out, DataPass::Position, 2)[i].abs() < 1e-5);
        let a = [0, 1, 2].map(|c| plane(&out, DataPass::Albedo, c)[i]);
        assert!((a[0] - 0.2).abs() < 1e-6 && (a[1] - 0.4).abs() < 1e-6 && (a[2] - 0.6).abs() < 1e-6, "{a:?}");
        assert_eq!(plane(&out, DataPass::Alpha, 0)[i], 1.0);
    }
    // The corner's position: where the ray through the corner pixel's samples meets z = 0,
    // within the pixel's footprint (3 · 2 tan 20° / 12 = 0.18 m).
    let x = plane(&out, DataPass::Position, 0)[0];
    let half_w = 3.0 * (20f32.to_radians()).tan() * 16.0 / 12.0;
    assert!((x + half_w).abs() < 0.2, "corner x {x} vs {}", -half_w);
}

/// A sheet covering exactly the right half of the view: alpha is 1 there and 0 on the left
/// (the boundary falls between pixel columns, so no pixel is mixed); over a transparent
/// background the left half's beauty is exactly 0, and its depth is the no-hit value.
#[test]
fn coverage_is_the_share_of_samples_that_hit_and_the_background_goes_transparent() {
    let cam = Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 40f32.to_radians());
    let out =
        render_passes(sheet(0.0), Background::Color(Vec3::ZERO), &cam, (16, 8), Layout::new(&[DataPass::Depth], true));
    let alpha = out.alpha.as_ref().expect("a transparent background has an alpha");
    for y in 0..8 {
        for x in 0..16 {
            let i = y * 16 + x;
            if x < 8 {
                assert_eq!((alpha[i], out.beauty.pixels[i]), (0.0, Vec3::ZERO), "pixel {x},{y}");
                assert_eq!(plane(&out, DataPass::Depth, 0)[i], NO_DEPTH);
            } else {
                assert_eq!(alpha[i], 1.0, "pixel {x},{y}");
                assert!(out.beauty.pixels[i].max_element() > 0.0);
            }
        }
    }
    // A pixel that the edge crosses: a sheet from x = 0.05 m covers most of column 8 (its
    // footprint is 3 · 2 tan 20° / 8 = 0.27 m wide), so its alpha is strictly inside (0, 1).
    let out = render_passes(sheet(0.05), Background::Color(Vec3::ZERO), &cam, (16, 8), Layout::new(&[], true));
    let a = out.alpha.unwrap()[8];
    assert!(a > 0.0 && a < 1.0, "edge pixel alpha {a}");
}

/// A polished mirror floor reflecting a red wall: where the camera sees the mirror, the albedo
/// and normal are the wall's (tinted by the mirror's 0.9), as a denoiser's guide must be,
/// while position and depth stay the mirror's.
#[test]
fn albedo_and_normal_look_through_a_mirror() {
    let mut scene = Scene::default();
    scene.materials.push(Material {
        base_color: Vec4::new(0.9, 0.9, 0.9, 1.0),
        metallic: 1.0,
        roughness: 0.0,
        ..Default::default()
    });
    scene.materials.push(Material { base_color: Vec4::new(1.0, 0.0, 0.0, 1.0), ..common::lambert(1.0) });
    quad(Vec3::new(-50.0, 0.0, 50.0), Vec3::new(100.0, 0.0, 0.0), Vec3::new(0.0, 0.0, -100.0), 1.0)
        .add_to(&mut scene, 0);
    quad(Vec3::new(-50.0, -50.0, -5.0), Vec3::new(100.0, 0.0, 0.0), Vec3::new(0.0, 100.0, 0.0), 1.0)
        .add_to(&mut scene, 1);
    // Looking down at the floor: every pixel sees the mirror.
    let cam = Camera::look_at("c", Vec3::new(0.0, 1.0, 3.0), Vec3::new(0.0, 0.0, 0.0), 20f32.to_radians());
    let out = render_passes(scene, Background::Probe, &cam, (8, 8), Layout::new(&DataPass::ALL, false));
    for i in 0..64 {
        let a = Vec3::from_array([0, 1, 2].map(|c| plane(&out, DataPass::Albedo, c)[i]));
        let n = Vec3::from_array([0, 1, 2].map(|c| plane(&out, DataPass::Normal, c)[i]));
        assert!((a - Vec3::new(0.9, 0.0, 0.0)).length() < 1e-5, "albedo {a}");
        assert!((n - Vec3::Z).length() < 1e-5, "normal {n}");
        assert!(plane(&out, DataPass::Position, 1)[i].abs() < 1e-5, "the position is the mirror's");
    }
}

/// Asking for passes changes no bit of the beauty: they take no random numbers.
#[test]
fn passes_leave_the_beauty_unchanged() {
    let cam = Camera::look_at("c", Vec3::new(0.0, 1.0, 3.0), Vec3::ZERO, 0.8);
    let a = render_passes(plane_scene(0.5), Background::Probe, &cam, (12, 8), Layout::BEAUTY);
    let b = render_passes(plane_scene(0.5), Background::Probe, &cam, (12, 8), Layout::new(&DataPass::ALL, true));
    assert_eq!(a.beauty.pixels, b.beauty.pixels);
    assert!(a.passes.is_empty() && a.alpha.is_none());
}

fn read_exr(path: &std::path::Path) -> exr::prelude::FlatImage {
    exr::prelude::read_all_flat_layers_from_file(path).expect("the EXR reads back")
}

fn channels(img: &exr::prelude::FlatImage) -> Vec<String> {
    img.layer_data[0].channel_data.list.iter().map(|c| c.name.to_string()).collect()
}

fn attribute(img: &exr::prelude::FlatImage, name: &str) -> Option<String> {
    img.layer_data[0].attributes.other.iter().find(|(k, _)| exr::prelude::Text::eq(k, name)).map(|(_, v)| match v {
        exr::meta::attribute::AttributeValue::Text(t) => t.to_string(),
        v => format!("{v:?}"),
    })
}

/// The binary's EXR: beauty R G B A and each pass as NAME.C, in float or half, with the
/// render's settings in the header; the beauty's channels equal a render without passes.
#[test]
fn the_exr_holds_layers_and_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let (full, plain) = (dir.path().join("full.exr"), dir.path().join("plain.exr"));
    let base = ["render", "--size", "24x16", "--spp", "2", "--seed", "7", "--quiet"];
    let with = |extra: &[&str], out: &std::path::Path| {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", out.to_str().unwrap()]);
        let r = relight(&args);
        assert_eq!(r.0, 0, "{}", r.2);
    };
    with(&["--aov", "albedo,normal,position,depth,alpha", "--background", "transparent"], &full);
    with(&["--background", "transparent"], &plain);
    let img = read_exr(&full);
    let mut names = channels(&img);
    names.sort();
    let want = [
        "A",
        "B",
        "G",
        "R",
        "albedo.B",
        "albedo.G",
        "albedo.R",
        "alpha.A",
        "depth.Z",
        "normal.X",
        "normal.Y",
        "normal.Z",
        "position.X",
        "position.Y",
        "position.Z",
    ];
    assert_eq!(names, want);
    assert_eq!(attribute(&img, "relight/seed").as_deref(), Some("7"));
    assert_eq!(attribute(&img, "relight/spp").as_deref(), Some("2"));
    assert_eq!(attribute(&img, "relight/strategy").as_deref(), Some("mis-normal"));
    assert_eq!(attribute(&img, "relight/background").as_deref(), Some("transparent"));
    assert!(attribute(&img, "relight/render_seconds").is_some());
    // The camera actually used, whatever chose it: the demo's glTF camera here.
    let eye = attribute(&img, "relight/camera_eye").expect("the camera's position");
    assert_eq!(eye.split(',').filter(|c| c.parse::<f32>().is_ok()).count(), 3, "{eye}");
    let fov: f32 = attribute(&img, "relight/camera_yfov_degrees").unwrap().parse().unwrap();
    assert!(fov > 1.0 && fov < 179.0, "{fov}");
    let samples = |img: &exr::prelude::FlatImage, name: &str| -> Vec<f32> {
        let c = img.layer_data[0].channel_data.list.iter().find(|c| c.name.to_string() == name).unwrap();
        c.sample_data.values_as_f32().collect()
    };
    let plain_img = read_exr(&plain);
    for c in ["R", "G", "B", "A"] {
        assert_eq!(samples(&img, c), samples(&plain_img, c), "channel {c}");
    }
    // The light-path passes too take no random number: the beauty of `--aov all` is the same.
    let every = dir.path().join("every.exr");
    with(&["--aov", "all", "--background", "transparent"], &every);
    let every = read_exr(&every);
    for c in ["R", "G", "B", "A"] {
        assert_eq!(samples(&every, c), samples(&plain_img, c), "channel {c} with the light-path passes");
    }
    assert_eq!(channels(&every).len(), want.len() + 3 * relight::render::lpe::BUILT_IN.len());
    assert_eq!(samples(&img, "A"), samples(&img, "alpha.A"));
    // The demo's camera sees sky at the top left and the floor at the bottom centre.
    let a = samples(&img, "A");
    assert_eq!((a[0], a[15 * 24 + 12]), (0.0, 1.0));
    // Half floats on request.
    let half = dir.path().join("half.exr");
    with(&["--aov", "depth", "--exr-half"], &half);
    let img = read_exr(&half);
    assert_eq!(channels(&img).len(), 5);
    assert!(img.layer_data[0]
        .channel_data
        .list
        .iter()
        .all(|c| matches!(c.sample_data, exr::prelude::FlatSamples::F16(_))));
}

/// A PNG over a transparent background is RGBA with the coverage as its alpha.
#[test]
fn a_png_over_a_transparent_background_has_alpha() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.png");
    let r = relight(&[
        "render",
        "--size",
        "24x16",
        "--spp",
        "1",
        "--quiet",
        "--background",
        "transparent",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    let img = image::open(&out).unwrap();
    assert_eq!(img.color(), image::ColorType::Rgba8);
    let img = img.to_rgba8();
    assert_eq!(img.get_pixel(0, 0).0, [0, 0, 0, 0]);
    assert_eq!(img.get_pixel(12, 15).0[3], 255);
}

/// Shards with passes merge into the very file one render writes, every channel bit for bit.
#[test]
fn shards_with_passes_merge_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let base = [
        "render",
        "--size",
        "20x12",
        "--spp",
        "4",
        "--quiet",
        "--aov",
        "albedo,depth,diffuse_direct,caustic=LS+DE",
        "--background",
        "transparent",
    ];
    let run = |extra: &[&str]| {
        let mut args = base.to_vec();
        args.extend_from_slice(extra);
        let r = relight(&args);
        assert_eq!(r.0, 0, "{}", r.2);
    };
    run(&["-o", &p("whole.exr")]);
    run(&["--shard", "0/2", "-o", &p("a.rla")]);
    run(&["--shard", "1/2", "-o", &p("b.rla")]);
    let r = relight(&["merge", &p("a.rla"), &p("b.rla"), "-o", &p("merged.exr")]);
    assert_eq!(r.0, 0, "{}", r.2);
    let (whole, merged) = (read_exr(p("whole.exr").as_ref()), read_exr(p("merged.exr").as_ref()));
    assert_eq!(channels(&whole), channels(&merged));
    for (a, b) in whole.layer_data[0].channel_data.list.iter().zip(&merged.layer_data[0].channel_data.list) {
        let (x, y): (Vec<f32>, Vec<f32>) =
            (a.sample_data.values_as_f32().collect(), b.sample_data.values_as_f32().collect());
        assert_eq!(
            x.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            "{}",
            a.name
        );
    }
    assert_eq!(
        attribute(&merged, "relight/aovs").as_deref(),
        Some("[\"albedo\",\"depth\",\"diffuse_direct=LRDE\",\"caustic=LS+DE\"]")
    );
    assert!(channels(&merged).iter().any(|c| c == "caustic.G"));
}

/// Bad requests fail before any rendering, naming the problem.
#[test]
fn bad_pass_requests_are_clear_errors() {
    let r = relight(&["render", "--aov", "albedo,glow", "-o", "x.exr"]);
    assert_clean_error(&r, "unknown pass");
    assert!(r.2.contains("albedo, normal, position, depth, alpha"), "{}", r.2);
    let r = relight(&["render", "--aov", "depth", "-o", "x.png"]);
    assert_clean_error(&r, "give an .exr output");
    let r = relight(&["render", "--background", "transparent", "-o", "x.hdr"]);
    assert_clean_error(&r, "needs an output with alpha");
    for bad in ["-1", "0", "nan", "inf"] {
        let r = relight(&["render", "--preview-every", bad, "-o", "x.exr"]);
        assert_clean_error(&r, "--preview-every");
    }
    let r = relight(&["render", "--tev", "no.such.host.invalid:14158", "-o", "x.exr"]);
    assert_clean_error(&r, "cannot resolve");
}

/// A tev packet as tev's `Ipc.cpp` reads it, decoded here from the documented format: the
/// type and, for `CreateImage` and `UpdateImageV3`, the fields the test checks.
#[derive(Debug)]
enum TevPacket {
    Close(String),
    Create { name: String, size: (i32, i32), channels: Vec<String> },
    Update { channels: Vec<String>, rows: (i32, i32), width: i32, data: Vec<Vec<f32>> },
}

fn decode_tev(mut b: &[u8]) -> Vec<TevPacket> {
    fn take<'a>(b: &mut &'a [u8], n: usize) -> &'a [u8] {
        let (h, t) = b.split_at(n);
        *b = t;
        h
    }
    fn int(b: &mut &[u8]) -> i32 {
        i32::from_le_bytes(take(b, 4).try_into().unwrap())
    }
    fn long(b: &mut &[u8]) -> i64 {
        i64::from_le_bytes(take(b, 8).try_into().unwrap())
    }
    fn text(b: &mut &[u8]) -> String {
        let end = b.iter().position(|&c| c == 0).expect("NUL-terminated string");
        let s = String::from_utf8(take(b, end).to_vec()).unwrap();
        take(b, 1);
        s
    }
    let mut out = Vec::new();
    while !b.is_empty() {
        let size = u32::from_le_bytes(b[..4].try_into().unwrap()) as usize;
        let mut p = &b[4..size];
        b = &b[size..];
        let kind = take(&mut p, 1)[0];
        out.push(match kind {
            2 => TevPacket::Close(text(&mut p)),
            4 => {
                let _focus = take(&mut p, 1);
                let name = text(&mut p);
                let size = (int(&mut p), int(&mut p));
                let n = int(&mut p);
                TevPacket::Create { name, size, channels: (0..n).map(|_| text(&mut p)).collect() }
            }
            6 => {
                let _focus = take(&mut p, 1);
                let _name = text(&mut p);
                let n = int(&mut p) as usize;
                let channels: Vec<String> = (0..n).map(|_| text(&mut p)).collect();
                let (_x, y, width, height) = (int(&mut p), int(&mut p), int(&mut p), int(&mut p));
                let offsets: Vec<i64> = (0..n).map(|_| long(&mut p)).collect();
                let strides: Vec<i64> = (0..n).map(|_| long(&mut p)).collect();
                let floats: Vec<f32> = p.chunks_exact(4).map(|c| f32::from_le_bytes(c.try_into().unwrap())).collect();
                let pixels = (width * height) as usize;
                let data = (0..n)
                    .map(|c| (0..pixels).map(|i| floats[(offsets[c] + i as i64 * strides[c]) as usize]).collect())
                    .collect();
                TevPacket::Update { channels, rows: (y, y + height), width, data }
            }
            k => panic!("unexpected packet type {k}"),
        });
    }
    out
}

/// `--tev` streams the image to a listener speaking tev's protocol: the image created with
/// the EXR's channels, then updates whose last complete set is the written file, bit for bit.
#[test]
fn tev_gets_the_image_and_its_passes() {
    use std::io::Read;
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        let mut bytes = Vec::new();
        s.read_to_end(&mut bytes).unwrap();
        bytes
    });
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    let tev = format!("127.0.0.1:{port}");
    let r = relight(&[
        "render",
        "--size",
        "24x16",
        "--spp",
        "8",
        "--pass-spp",
        "2",
        "--quiet",
        "--aov",
        "depth",
        "--tev",
        &tev,
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    let packets = decode_tev(&server.join().unwrap());
    let name = out.display().to_string();
    assert!(matches!(&packets[0], TevPacket::Close(n) if *n == name), "{:?}", packets[0]);
    let TevPacket::Create { name: created, size, channels } = &packets[1] else { panic!("{:?}", packets[1]) };
    assert_eq!((created, *size), (&name, (24, 16)));
    assert_eq!(channels, &["R", "G", "B", "A", "depth.Z"]);
    // The final updates (the last that cover rows 0..16) are the file's channels.
    let file = exr_channels(&out);
    let Some(TevPacket::Update { channels, rows, width, data }) = packets.last() else { panic!("no update") };
    assert_eq!((*rows, *width), ((0, 16), 24), "one band holds this small image");
    for (c, d) in channels.iter().zip(data) {
        let f = &file.iter().find(|(n, _)| n == c).unwrap().1;
        assert_eq!(&d.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), f, "channel {c}");
    }
}

/// An unreachable tev is an error before anything is loaded or written.
#[test]
fn an_unreachable_tev_is_a_clear_error() {
    // A port nothing listens on: bind one, then free it.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.png");
    let r = relight(&["render", "--tev", &format!("127.0.0.1:{port}"), "-o", out.to_str().unwrap()]);
    assert_clean_error(&r, "cannot connect");
    assert!(r.2.contains("start tev first"), "{}", r.2);
    assert!(!out.exists());
}

/// `--preview-every` writes the output while the render goes on: the file appears long before
/// a render of a million samples per pixel could end, and is a readable image.
#[test]
fn previews_appear_while_rendering() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.exr");
    let ready = spawn_ready(&[
        "render",
        "--size",
        "16x9",
        "--spp",
        "1000000",
        "--pass-spp",
        "1",
        "--quiet",
        "--preview-every",
        "0.2",
        "-o",
        out.to_str().unwrap(),
    ]);
    let t = std::time::Instant::now();
    while !out.exists() && t.elapsed() < std::time::Duration::from_secs(60) {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(out.exists(), "no preview within a minute");
    let channels = exr_channels(&out);
    assert_eq!(channels.len(), 4);
    let (code, err) = ready.signal_and_wait("INT");
    assert_eq!(code, Some(130), "the render was still going when the preview appeared: {err}");
}

/// The channels of an EXR written by the binary, by name, as f32.
fn exr_floats(path: &std::path::Path) -> std::collections::HashMap<String, Vec<f32>> {
    exr_channels(path).into_iter().map(|(n, bits)| (n, bits.into_iter().map(f32::from_bits).collect())).collect()
}

/// The built-in light-path passes add up to the beauty, pixel by pixel and channel by channel,
/// to f32 rounding (the passes are means of separate exact sums: a few units in the last place
/// of the largest term), on the demo (area light, polished metal, caustic photons) and on the
/// materials scene (glass, clearcoat, sheen); and each takes a real share.
#[test]
fn built_in_light_passes_add_up_to_the_beauty() {
    let dir = tempfile::tempdir().unwrap();
    let materials = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/materials.glb");
    for (k, scene) in [None, Some(materials)].into_iter().enumerate() {
        let out = dir.path().join(format!("p{k}.exr"));
        let mut args =
            vec!["render", "--size", "40x24", "--spp", "4", "--quiet", "--aov", "all", "-o", out.to_str().unwrap()];
        args.extend(scene);
        let r = relight(&args);
        assert_eq!(r.0, 0, "{}", r.2);
        let ch = exr_floats(&out);
        let passes: Vec<&str> = relight::render::lpe::BUILT_IN.iter().map(|(n, _)| *n).collect();
        let mut share = vec![0.0f64; passes.len()];
        for (c, name) in ["R", "G", "B"].iter().enumerate() {
            let beauty = &ch[*name];
            for (i, &b) in beauty.iter().enumerate() {
                let parts: Vec<f32> = passes.iter().map(|p| ch[&format!("{p}.{name}")][i]).collect();
                let sum: f32 = parts.iter().sum();
                let scale: f32 = b.abs() + parts.iter().map(|x| x.abs()).sum::<f32>();
                assert!(
                    (sum - b).abs() <= 1e-5 * scale.max(1e-3),
                    "scene {k}, pixel {i}, {name}: {sum} vs {b} ({parts:?})"
                );
                for (s, p) in share.iter_mut().zip(&parts) {
                    *s += *p as f64;
                }
                let _ = c;
            }
        }
        // Every pass but emission (only the demo has an emitter in view) carries light.
        for (p, s) in passes.iter().zip(&share) {
            if *p != "emission" && *p != "transmission" {
                assert!(*s > 0.0, "scene {k}: pass {p} is empty");
            }
        }
        if k == 1 {
            assert!(
                share[passes.iter().position(|p| *p == "transmission").unwrap()] > 0.0,
                "no transmission through the glass"
            );
        }
    }
}

/// Expressions pick the paths they name: on the demo, caustics `LS+DE` (the photons' sun
/// glints off the polished spheres) are nonzero somewhere and no larger than the beauty, and
/// where the camera sees the sky the environment pass is the beauty.
#[test]
fn expressions_pick_their_paths() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.exr");
    let r = relight(&[
        "render",
        "--size",
        "48x27",
        "--spp",
        "4",
        "--quiet",
        "--aov",
        "caustic=LS+DE,environment,sky=LenvE",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    let ch = exr_floats(&out);
    let (beauty, caustic) = (&ch["G"], &ch["caustic.G"]);
    assert!(caustic.iter().any(|&c| c > 0.0), "no caustic");
    assert!(caustic.iter().zip(beauty).all(|(c, b)| *c <= b * (1.0 + 1e-5) + 1e-6));
    // The top-left pixel sees the sky only.
    assert_eq!((ch["environment.G"][0], ch["sky.G"][0]), (beauty[0], beauty[0]));
}

/// A bad expression or pass name fails before any work, naming the character or the name.
#[test]
fn bad_light_path_expressions_are_clear_errors() {
    let r = relight(&["render", "--aov", "caustic=LS+DX", "-o", "x.exr"]);
    assert_clean_error(&r, "at character 5: unknown event 'X'");
    let r = relight(&["render", "--aov", "albedo=LDE", "-o", "x.exr"]);
    assert_clean_error(&r, "not a built-in pass's");
    let r = relight(&["render", "--aov", "a=L(DE", "-o", "x.exr"]);
    assert_clean_error(&r, "is not closed");
    let r = relight(&["render", "--aov", "diffuse_direct", "-o", "x.png"]);
    assert_clean_error(&r, "give an .exr output");
}
