//! `relight assemble`: brackets to radiance maps with a known answer. Synthetic brackets of a
//! shipped probe are made through a known S-shaped film curve (not a gamma), 8-bit
//! quantisation and sensor noise; the recovered curve and the merged map are compared with
//! the truth. Fixed seeds throughout.

mod common;

use common::{assert_clean_error, relight};
use glam::Vec3;
use relight::capture::align::{align, Shift};
use relight::capture::ball::{crop_ball, find_ball, merge_views, Circle};
use relight::capture::frames::Frame;
use relight::capture::merge::merge;
use relight::capture::response::{debevec, robertson, Response, DEFAULT_SMOOTHNESS, LEVELS};
use relight::capture::synthetic::{self, film, film_g, half};
use relight::image::io::read_image;
use relight::image::{luminance, Image, Limits};
use relight::probe::source::Source;
use std::path::Path;

/// Frames of `img` through the film curve (see `capture::synthetic`).
fn bracket(img: &Image, times: &[f64], seed: u64) -> Vec<Frame> {
    synthetic::bracket(img, times, seed, film)
}

/// The shipped city probe at half size (256×128): 17 stops, a sun.
fn city() -> Image {
    half(&read_image(Path::new("probes/city_512.hdr"), &Limits::from_env()).unwrap().0)
}

/// Noise-free frames of `img` exposed `times` through `curve`, rounded to 8 bits.
fn exact_bracket(img: &Image, times: &[f64], curve: fn(f32) -> f32) -> Vec<Frame> {
    times
        .iter()
        .map(|&t| {
            let codes = img
                .pixels
                .iter()
                .map(|p| p.to_array().map(|v| curve(v * t as f32).round().clamp(0.0, 255.0) as u8))
                .collect();
            Frame::from_codes8("exact.png", img.width, img.height, codes)
        })
        .collect()
}

/// Seven exposures two stops apart, 1/64 s to 64 s.
fn times7() -> Vec<f64> {
    (0..7).map(|k| 2f64.powi(2 * k - 6)).collect()
}

/// The largest error of `r`'s curves against the film curve over codes 16..=239, after the
/// one offset that `g(128) = 0` leaves free (the absolute scale).
fn curve_error(r: &Response) -> f64 {
    curve_error_against(r, film_g)
}

/// [`curve_error`] against the true curve `truth`.
fn curve_error_against(r: &Response, truth: fn(f64) -> f64) -> f64 {
    let mut worst = 0.0f64;
    for g in &r.g {
        let zs = 16..=239usize;
        let offset = zs.clone().map(|z| g[z] - truth(z as f64)).sum::<f64>() / zs.clone().count() as f64;
        for z in zs {
            worst = worst.max((g[z] - truth(z as f64) - offset).abs());
        }
    }
    worst
}

/// A gamma camera, `Z = 255 (x / 2)^(1/2.2)`, clipping at x = 2.
fn gamma(x: f32) -> f32 {
    255.0 * (x / 2.0).max(0.0).powf(1.0 / 2.2).min(1.0)
}

/// Its `g(z) = ln(2 (z / 255)^2.2)`.
fn gamma_g(z: f64) -> f64 {
    (2.0 * (z / 255.0).powf(2.2)).ln()
}

/// Relative MSE of `merged` against `truth` over the pixels some frame exposed well (every
/// channel's code in 16..=239 in at least one frame), after the least-squares global scale.
fn map_error(merged: &Image, truth: &Image, frames: &[Frame]) -> (f64, usize) {
    let well = |i: usize| frames.iter().any(|f| (0..3).all(|c| (16.0..=239.0).contains(&f.level(i, c))));
    let idx: Vec<usize> = (0..truth.pixels.len()).filter(|&i| well(i)).collect();
    // Scale k minimising Σ ((k m − t)/t)²: k = Σ (m/t) / Σ (m/t)².
    let (mut a, mut b) = (0.0f64, 0.0f64);
    for &i in &idx {
        for c in 0..3 {
            let q = (merged.pixels[i][c] / truth.pixels[i][c]) as f64;
            a += q;
            b += q * q;
        }
    }
    let k = a / b;
    let mut e = 0.0f64;
    for &i in &idx {
        for c in 0..3 {
            let t = truth.pixels[i][c] as f64;
            e += ((k * merged.pixels[i][c] as f64 - t) / t).powi(2);
        }
    }
    (e / (3 * idx.len()) as f64, idx.len())
}

#[test]
fn debevec_recovers_a_film_curve_and_the_probe() {
    let truth = city();
    let times = times7();
    let frames = bracket(&truth, &times, 1);
    let r = debevec(&frames, &times, 128, DEFAULT_SMOOTHNESS).unwrap();
    // g(128) = 0 pins the scale, in every channel.
    assert!(r.g.iter().all(|g| g[128].abs() < 1e-6), "{:?}", r.g.map(|g| g[128]));
    // The curve: 1% exposure noise and ±½-code rounding at a slope of about 30 codes per unit
    // of ln exposure mid-range give errors near 0.02; 0.06 (6% in exposure) leaves room for
    // the steep ends of the S, where one code spans 0.1 in ln exposure.
    let e = curve_error(&r);
    assert!(e < 0.06, "Debevec curve error {e:.4} in ln exposure");
    let (merged, _) = merge(&frames, &times, &r, &[Shift::default(); 7]);
    let (rel, n) = map_error(&merged, &truth, &frames);
    assert!(n > truth.pixels.len() * 9 / 10, "{n} well-exposed pixels");
    // Seven frames average the 1% noise down to about 0.5% per pixel (relMSE ~3e-5); the
    // curve's error adds at most its own 6%² = 4e-3 where it peaks: bound 2e-3.
    assert!(rel < 2e-3, "merged relMSE {rel:.2e} over {n} pixels");
}

#[test]
fn robertson_converges_on_a_noise_free_bracket() {
    // Robertson et al.'s iteration on a noise-free bracket (gamma curve, 1 EV steps) reaches
    // the true curve: within 0.03 in ln exposure over codes 16..=239 (measured 0.021, the
    // 8-bit rounding). With noise its fixed point drifts (see `robertson`'s docs: 0.04 to
    // 1.2 over the cases Debevec's fit keeps within 0.042), which the next test shows.
    let truth = city();
    let times: Vec<f64> = (0..9).map(|k| 2f64.powi(k - 4)).collect();
    let frames = exact_bracket(&truth, &times, gamma);
    let r = robertson(&frames, &times, 30).unwrap();
    assert!(r.g.iter().all(|g| g[128].abs() < 1e-9));
    let e = curve_error_against(&r, gamma_g);
    assert!(e < 0.03, "Robertson on exact data: curve error {e:.4}");
}

#[test]
fn robertson_is_looser_than_debevec_on_noisy_brackets() {
    // The same film-curve bracket, 1% noise: Debevec's fit stays within its bound where
    // Robertson's drifts (measured 0.21 against 0.006 on this seed). This pins the advice in
    // the help (debevec is the default) rather than a property to keep.
    let truth = city();
    let times: Vec<f64> = (0..9).map(|k| 2f64.powi(k - 4)).collect();
    let frames = bracket(&truth, &times, 2);
    let d = curve_error(&debevec(&frames, &times, 100, DEFAULT_SMOOTHNESS).unwrap());
    let r = curve_error(&robertson(&frames, &times, 30).unwrap());
    assert!(d < 0.06 && r > d, "Debevec {d:.3}, Robertson {r:.3}");
}

#[test]
fn a_wrong_curve_is_caught() {
    // Negative control for the bounds above: the linear response applied to film-curve frames
    // fails the curve bound eightfold and the map bound (measured 4.7e-3: a curve's error
    // mostly cancels in the map, since each pixel is measured near mid-grey in some frame).
    let truth = city();
    let times = times7();
    let frames = bracket(&truth, &times, 3);
    let r = Response::linear();
    assert!(curve_error(&r) > 0.5, "{}", curve_error(&r));
    let (merged, _) = merge(&frames, &times, &r, &[Shift::default(); 7]);
    assert!(map_error(&merged, &truth, &frames).0 > 2e-3);
}

#[test]
fn linear_frames_merge_exactly_with_the_linear_response() {
    // A linear camera (g = ln(z/128)) with no noise: each well-exposed code gives E·t to
    // within rounding, ½ code in 128 (0.4%) at mid-range; merged over frames, relMSE < 1e-4.
    let truth = city();
    let times = times7();
    let frames = exact_bracket(&truth, &times, |x| x * 128.0);
    let (merged, stats) = merge(&frames, &times, &Response::linear(), &[Shift::default(); 7]);
    let (rel, _) = map_error(&merged, &truth, &frames);
    assert!(rel < 1e-4, "{rel:.2e}");
    // The sun saturates even the shortest frame: counted, and estimated at or below the truth.
    assert!(stats.saturated > 0 && stats.saturated < 50, "{stats:?}");
}

#[test]
fn alignment_finds_known_shifts() {
    // Frames of one photo shifted by known whole pixels: the median threshold bitmaps find
    // each shift exactly, whatever the exposure.
    let truth = city();
    // Ward's bitmaps need each frame's median neither black nor saturated: 2 EV apart.
    let times = [0.25, 1.0, 4.0];
    let base = bracket(&truth, &times, 4);
    let (w, h) = (truth.width, truth.height);
    let shifts = [Shift { dx: 5, dy: -3 }, Shift::default(), Shift { dx: -7, dy: 4 }];
    let moved: Vec<Frame> = base
        .iter()
        .zip(&shifts)
        .map(|(f, s)| {
            // The frame's pixel (x + dx, y + dy) shows the reference's (x, y).
            let codes = (0..w * h)
                .map(|i| {
                    let (x, y) = ((i % w) as i32 - s.dx, (i / w) as i32 - s.dy);
                    let (x, y) = (x.clamp(0, w as i32 - 1) as usize, y.clamp(0, h as i32 - 1) as usize);
                    f.codes[y * w + x].map(|c| c as u8)
                })
                .collect();
            Frame::from_codes8(&f.path, w, h, codes)
        })
        .collect();
    assert_eq!(align(&moved, 1, 6), shifts.to_vec());
}

/// A `w`×`h` photo of a mirror ball of circle `c` reflecting `probe` (a lat-long), 4×4
/// supersampled, in front of a textured wall.
fn ball_photo(probe: &Image, c: Circle, w: usize, h: usize) -> Image {
    let src = Source::LatLong(probe);
    let mut img = Image::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let mut acc = Vec3::ZERO;
            for k in 0..16 {
                let (px, py) = (x as f64 + (k % 4) as f64 / 4.0 + 0.125, y as f64 + (k / 4) as f64 / 4.0 + 0.125);
                let (s, t) = ((px - c.cx) / c.r, (py - c.cy) / c.r);
                let r2 = s * s + t * t;
                acc += if r2 <= 1.0 {
                    // The mirror-ball mapping of `probe::mapping` (centre +Z, y up).
                    let k = 2.0 * (1.0 - r2).sqrt();
                    src.lookup(Vec3::new((s * k) as f32, (-t * k) as f32, (1.0 - 2.0 * r2) as f32))
                } else {
                    let stripe = ((px / 23.0).floor() + (py / 37.0).floor()) as i64 % 2;
                    Vec3::splat(0.3 + 0.2 * stripe as f32) * Vec3::new(1.0, 0.9, 0.8)
                };
            }
            img.pixels[y * w + x] = acc / 16.0;
        }
    }
    img
}

#[test]
fn a_mirror_ball_is_found_and_unwrapped() {
    let probe = city();
    let c = Circle { cx: 171.3, cy: 118.7, r: 83.4 };
    let photo = ball_photo(&probe, c, 320, 240);
    let times = times7();
    let frames = bracket(&photo, &times, 5);
    let r = debevec(&frames, &times, 128, DEFAULT_SMOOTHNESS).unwrap();
    let (merged, _) = merge(&frames, &times, &r, &[Shift::default(); 7]);
    let found = find_ball(&merged, Path::new("photo.png")).unwrap();
    let d = ((found.cx - c.cx).powi(2) + (found.cy - c.cy).powi(2)).sqrt();
    assert!(d < 1.0 && (found.r - c.r).abs() < 1.0, "found {found:?}, true {c:?}");
    // Looked up in every direction more than 60° from the rim (which smears all that is
    // behind the ball), the unwrapped ball matches the probe up to the unknown global scale.
    let ball = crop_ball(&merged, &found, 160);
    let (median, q90) = ball_error(&Source::Sphere(&ball), &probe);
    // The photo and then the crop each resample (about 1.5° each), so the probe's sharp
    // edges (buildings against the sky) keep a tail of large errors; the bulk must match.
    // Measured: median 0.015 and 90% 0.17 for the exact photo cropped at the true circle;
    // 0.027 and 0.17 after bracketing and merging; 0.038 and 0.24 at the circle found.
    assert!(median < 0.06 && q90 < 0.3, "ball vs probe: median relative error {median:.3}, 90% {q90:.3}");
    // Negative control: the ball mirrored left to right (a sign error in the mapping) fails.
    let mut flipped = ball.clone();
    for y in 0..160 {
        for x in 0..160 {
            flipped.pixels[y * 160 + x] = ball.pixels[y * 160 + 159 - x];
        }
    }
    let (median_f, _) = ball_error(&Source::Sphere(&flipped), &probe);
    assert!(median_f > 0.1, "a mirrored ball passes: median {median_f:.3}");
}

/// Median and 90th percentile of the relative luminance error of `ball` against `probe`, over
/// 4000 directions (a Fibonacci sphere) with `z > −0.5`, after the median scale.
fn ball_error(ball: &Source, probe: &Image) -> (f32, f32) {
    let probe = Source::LatLong(probe);
    let mut pairs = Vec::new();
    for k in 0..4000 {
        let z = 1.0 - 2.0 * ((k as f32 + 0.5) / 4000.0);
        let phi = k as f32 * 2.399_963;
        let d = Vec3::new((1.0 - z * z).sqrt() * phi.cos(), (1.0 - z * z).sqrt() * phi.sin(), z);
        if d.z > -0.5 {
            pairs.push((luminance(ball.lookup(d)), luminance(probe.lookup(d))));
        }
    }
    // The scale: the median ratio (a least-squares one would follow the few directions where
    // the blurred sun falls on dark texels).
    let mut ratios: Vec<f32> = pairs.iter().map(|(b, t)| b / t).collect();
    ratios.sort_by(f32::total_cmp);
    let scale = 1.0 / ratios[ratios.len() / 2];
    let mut rel: Vec<f32> = pairs.iter().map(|(b, t)| (b * scale - t).abs() / t).collect();
    rel.sort_by(f32::total_cmp);
    (rel[rel.len() / 2], rel[rel.len() * 9 / 10])
}

#[test]
fn two_views_remove_the_photographer() {
    // Two mirror-ball maps of the probe, view B from 90° about +Y (its camera on +X), each
    // with a black photographer at the ball's centre: merged, the camera directions (+Z for
    // A, +X for B) show the probe again.
    let probe = city();
    let src = Source::LatLong(&probe);
    let view = |angle: f32| {
        let to_world = glam::Quat::from_rotation_y(angle.to_radians());
        let n = 256;
        let mut img = Image::new(n, n);
        for y in 0..n {
            for x in 0..n {
                let (s, t) = (2.0 * (x as f32 + 0.5) / n as f32 - 1.0, 1.0 - 2.0 * (y as f32 + 0.5) / n as f32);
                let r2 = s * s + t * t;
                if r2 > 1.0 {
                    continue;
                }
                let k = 2.0 * (1.0 - r2).sqrt();
                let d = Vec3::new(s * k, t * k, 1.0 - 2.0 * r2);
                img.pixels[y * n + x] = if r2 < 0.02 { Vec3::ZERO } else { src.lookup(to_world * d) };
            }
        }
        img
    };
    let (a, b) = (view(0.0), view(90.0));
    let cube = merge_views(&a, &b, 90.0, 64);
    for d in [Vec3::Z, Vec3::X] {
        let got = cube.lookup(d);
        let want = src.lookup(d);
        // Two bilinear resamplings (ball, cube) soften the probe: measured 5% at +Z.
        assert!((got - want).length() < 0.1 * want.length(), "{d}: merged {got} vs probe {want}");
    }
    // Without the second view the photographer stays: view A alone is black at +Z.
    assert!(Source::Sphere(&a).lookup(Vec3::Z).length() < 1e-3);
}

fn write_png8(path: &Path, f: &Frame) {
    let bytes: Vec<u8> = f.codes.iter().flat_map(|c| c.map(|v| v as u8)).collect();
    image::save_buffer(path, &bytes, f.width as u32, f.height as u32, image::ExtendedColorType::Rgb8).unwrap();
}

/// A JPEG of `f` whose EXIF records `time` seconds.
fn write_jpeg_exif(path: &Path, f: &Frame, time: (u32, u32)) {
    use image::ImageEncoder;
    let field = exif::Field {
        tag: exif::Tag::ExposureTime,
        ifd_num: exif::In::PRIMARY,
        value: exif::Value::Rational(vec![exif::Rational { num: time.0, denom: time.1 }]),
    };
    let mut w = exif::experimental::Writer::new();
    w.push_field(&field);
    let mut blob = std::io::Cursor::new(Vec::new());
    w.write(&mut blob, false).unwrap();
    let bytes: Vec<u8> = f.codes.iter().flat_map(|c| c.map(|v| v as u8)).collect();
    let mut out = Vec::new();
    let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 98);
    enc.set_exif_metadata(blob.into_inner()).unwrap();
    enc.write_image(&bytes, f.width as u32, f.height as u32, image::ExtendedColorType::Rgb8).unwrap();
    std::fs::write(path, out).unwrap();
}

#[test]
fn the_command_line_assembles_from_exif_and_reuses_a_saved_curve() {
    let dir = tempfile::tempdir().unwrap();
    let truth = city();
    let times = [(1u32, 64u32), (1, 4), (4, 1), (64, 1)];
    let t: Vec<f64> = times.iter().map(|&(a, b)| a as f64 / b as f64).collect();
    let frames = bracket(&truth, &t, 6);
    let mut paths = Vec::new();
    for (k, (f, &tt)) in frames.iter().zip(&times).enumerate() {
        let p = dir.path().join(format!("f{k}.jpg"));
        write_jpeg_exif(&p, f, tt);
        paths.push(p.display().to_string());
    }
    // EXIF times, Debevec, the curve saved with its plots, a lat-long written as EXR.
    let out = dir.path().join("merged.exr");
    let curve = dir.path().join("camera.json");
    let mut args = vec!["assemble"];
    args.extend(paths.iter().map(String::as_str));
    let (o, c) = (out.display().to_string(), curve.display().to_string());
    args.extend(["-o", &o, "--save-response", &c]);
    let r = relight(&args);
    assert_eq!(r.0, 0, "{}", r.2);
    for p in [&out, &curve, &curve.with_extension("png"), &curve.with_extension("svg")] {
        assert!(p.exists(), "{} missing", p.display());
    }
    let saved = Response::load(&curve).unwrap();
    assert_eq!(saved.g[0].len(), LEVELS);
    let (merged, _) = read_image(&out, &Limits::from_env()).unwrap();
    // Four frames 4 EV apart (each pixel well exposed in about one) and JPEG at quality 98
    // on top of the noise: measured 5.4e-3, bound 1e-2.
    let (rel, _) = map_error(&merged, &truth, &frames);
    assert!(rel < 1e-2, "EXIF-timed merge relMSE {rel:.2e}");
    // The saved curve reused, --times winning over EXIF (the same times given in seconds),
    // converted to a cross: the same radiance.
    let out2 = dir.path().join("again.exr");
    let o2 = out2.display().to_string();
    let mut args = vec!["assemble"];
    args.extend(paths.iter().map(String::as_str));
    args.extend(["-o", &o2, "--response", &c, "--times", "1/64,0.25,4,64", "--to", "cross"]);
    let r = relight(&args);
    assert_eq!(r.0, 0, "{}", r.2);
    let (cross, _) = read_image(&out2, &Limits::from_env()).unwrap();
    assert_eq!(cross.width * 3, cross.height * 4);
    // And `info` reports the assembled probe's range.
    let info = relight(&["info", &o2]);
    assert!(info.0 == 0 && info.1.contains("dynamic range"), "{}", info.2);
}

#[test]
fn bad_brackets_are_refused_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let small = city();
    let frames = bracket(&small, &[0.25, 4.0], 7);
    let p = |n: &str| dir.path().join(n).display().to_string();
    write_png8(Path::new(&p("a.png")), &frames[0]);
    write_png8(Path::new(&p("b.png")), &frames[1]);
    let other = Frame::from_codes8("c.png", 10, 10, vec![[128, 128, 128]; 100]);
    write_png8(Path::new(&p("c.png")), &other);
    let white = Frame::from_codes8("w.png", small.width, small.height, vec![[255; 3]; small.pixels.len()]);
    write_png8(Path::new(&p("w1.png")), &white);
    write_png8(Path::new(&p("w2.png")), &white);
    let out = p("out.exr");
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec![p("a.png"), p("c.png"), "--times".into(), "1,2".into()], "c.png"),
        (vec![p("a.png"), "--times".into(), "1".into()], "two or more"),
        (vec![p("a.png"), p("b.png"), "--times".into(), "1/4,0.25".into()], "same exposure"),
        (vec![p("a.png"), p("b.png")], "no EXIF ExposureTime"),
        (vec![p("w1.png"), p("w2.png"), "--times".into(), "1,2".into()], "saturated"),
        (
            vec![p("a.png"), p("b.png"), "--times".into(), "1,2".into(), "--ball".into(), "250,60,40".into()],
            "not inside",
        ),
        (vec![p("a.png"), p("b.png"), "--times".into(), "1,2,3".into()], "3 times for 2 frames"),
        (vec![p("a.png"), p("b.png"), "--times".into(), "1,-2".into()], "--times"),
        (
            vec![p("a.png"), p("b.png"), "--times".into(), "1,2".into(), "--response".into(), p("a.png")],
            "not a response curve",
        ),
        (vec![p("a.png"), p("nope.png"), "--times".into(), "1,2".into()], "nope.png"),
        (
            vec![p("a.png"), p("b.png"), "--times".into(), "1,2".into(), "--max-pixels".into(), "100".into()],
            "a.png: image claims",
        ),
    ];
    for (args, needle) in cases {
        let mut all = vec!["assemble".to_string()];
        all.extend(args);
        all.extend(["-o".to_string(), out.clone()]);
        let r = relight(&all.iter().map(String::as_str).collect::<Vec<_>>());
        assert_clean_error(&r, needle);
        assert!(!Path::new(&out).exists(), "{all:?} wrote its output");
    }
    let r = relight(&["assemble", &p("a.png"), &p("b.png"), "--times", "1,2", "-o", &p("out.png")]);
    assert_clean_error(&r, ".exr, .hdr or .pfm");
    // Equal sizes, distinct times: the same two frames assemble.
    let r = relight(&["assemble", &p("a.png"), &p("b.png"), "--times", "1/4,4", "-o", &out]);
    assert_eq!(r.0, 0, "{}", r.2);
}

#[test]
fn the_command_line_finds_a_ball_aligns_and_merges_views() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).display().to_string();
    let probe = city();
    let c = Circle { cx: 171.3, cy: 118.7, r: 83.4 };
    let photo = ball_photo(&probe, c, 320, 240);
    let times = [0.25, 1.0, 4.0];
    let names: Vec<String> = bracket(&photo, &times, 8)
        .iter()
        .enumerate()
        .map(|(k, f)| {
            let name = p(&format!("ball{k}.png"));
            write_png8(Path::new(&name), f);
            name
        })
        .collect();
    let mut args: Vec<&str> = vec!["assemble"];
    args.extend(names.iter().map(String::as_str));
    let base = args.clone();
    // Found, aligned (nothing to shift), unwrapped to a lat-long of face size 32.
    let (ll, views_a) = (p("ll.exr"), p("a.exr"));
    args.extend(["--times", "1/4,1,4", "--ball", "auto", "--align", "--to", "latlong", "--size", "32", "-o", &ll]);
    let r = relight(&args);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("mirror ball at (171.") && r.2.contains("shift (+0, +0)"), "{}", r.2);
    let (img, _) = read_image(Path::new(&ll), &Limits::from_env()).unwrap();
    assert_eq!((img.width, img.height), (128, 64));
    // The given circle, Robertson's curve, a 64-pixel ball; then two views of it merged.
    let mut args = base.clone();
    args.extend([
        "--times",
        "1/4,1,4",
        "--ball",
        "171.3,118.7,83.4",
        "--ball-size",
        "64",
        "--response",
        "robertson",
        "--iterations",
        "5",
        "-o",
        &views_a,
    ]);
    let r = relight(&args);
    assert_eq!(r.0, 0, "{}", r.2);
    let (ball, _) = read_image(Path::new(&views_a), &Limits::from_env()).unwrap();
    assert_eq!((ball.width, ball.height), (64, 64));
    let views = format!("{views_a},{views_a}");
    let cross = p("cross.exr");
    let r = relight(&[
        "assemble",
        "--ball-views",
        &views,
        "--ball-angle",
        "90",
        "--to",
        "cross",
        "--size",
        "16",
        "-o",
        &cross,
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert_eq!(read_image(Path::new(&cross), &Limits::from_env()).unwrap().0.width, 64);
    // Debevec's knobs, and the linear response, run; bad views are refused.
    for extra in [["--smoothness", "10", "--samples", "150"], ["--response", "linear", "--smoothness", "0"]] {
        let mut args = base.clone();
        let out = p("knobs.exr");
        args.extend(["--times", "1/4,1,4", "-o", &out]);
        args.extend(extra);
        let r = relight(&args);
        assert_eq!(r.0, 0, "{extra:?}: {}", r.2);
    }
    let out = p("never.exr");
    assert_clean_error(&relight(&["assemble", "--ball-views", &views_a, "-o", &out]), "two files");
    let not_square = format!("{ll},{views_a}");
    assert_clean_error(&relight(&["assemble", "--ball-views", &not_square, "-o", &out]), "square");
    let mut args = base.clone();
    args.extend(["--ball-views", &views, "-o", &out]);
    assert_clean_error(&relight(&args), "no bracket");
    assert_clean_error(&relight(&["assemble", "-o", &out]), "give the bracket");
    assert!(!Path::new(&out).exists());
}

#[test]
fn sixteen_bit_png_and_tiff_frames_read_on_the_curve_scale() {
    // A 16-bit code sits between the curve's 256 levels: 65535 → 255, 32896 → 128.
    let dir = tempfile::tempdir().unwrap();
    let codes: Vec<u16> = [0u16, 32896, 65535].iter().flat_map(|&c| [c, c, c]).collect();
    let bytes: Vec<u8> = codes.iter().flat_map(|c| c.to_ne_bytes()).collect();
    for name in ["f16.png", "f16.tif"] {
        let p = dir.path().join(name);
        image::save_buffer(&p, &bytes, 3, 1, image::ExtendedColorType::Rgb16).unwrap();
        let f = relight::capture::frames::read_frame(&p, &Limits::from_env()).unwrap();
        assert_eq!(f.bits, 16, "{name}");
        let levels: Vec<f32> = (0..3).map(|i| f.level(i, 0)).collect();
        assert_eq!(levels, vec![0.0, 128.0, 255.0], "{name}");
    }
    // An 8-bit TIFF keeps its codes; a float image is refused as already a radiance map.
    let p = dir.path().join("f8.tif");
    image::save_buffer(&p, &[7u8, 7, 7], 1, 1, image::ExtendedColorType::Rgb8).unwrap();
    assert_eq!(relight::capture::frames::read_frame(&p, &Limits::from_env()).unwrap().codes, vec![[7, 7, 7]]);
    let p = dir.path().join("hdr.exr");
    relight::image::io::write_image(&p, &Image::new(2, 2), &relight::image::io::WriteOptions::default()).unwrap();
    let e = relight::capture::frames::read_frame(&p, &Limits::from_env()).unwrap_err().to_string();
    assert!(e.contains("hdr.exr") && e.contains("not a bracket format"), "{e}");
}

#[test]
fn bad_assemble_flags_are_refused_before_any_frame_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.exr");
    let o = out.to_str().unwrap();
    // The frames need not exist: the flags are checked first.
    for (flags, needle) in [
        (&["--samples", "1"][..], "--samples must be 2 to 5000"),
        (&["--iterations", "0"], "--iterations must be 1 to 1000"),
        (&["--smoothness", "-1"], "--smoothness must be a number ≥ 0"),
        (&["--smoothness", "NaN"], "--smoothness must be a number ≥ 0"),
        (&["--ball", "1,2"], "is not `auto` or CX,CY,R"),
        (&["--ball", "10,10,-3"], "is not `auto` or CX,CY,R"),
        (&["--ball-size", "0"], "--ball-size must be 1 to 16384"),
        (&["--size", "100000"], "--size must be 1 to 16384"),
        (&["--ball-angle", "NaN"], "--ball-angle must be a finite number"),
        (&["--response", "nope.json"], "nope.json"),
    ] {
        let mut args = vec!["assemble", "a.png", "b.png", "-o", o];
        args.extend(flags);
        assert_clean_error(&relight(&args), needle);
        assert!(!out.exists());
    }
}
