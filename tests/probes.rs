//! Probe mappings, layouts, conversions and bad input. Synthetic probes only; the
//! real probes are exercised in `real_data.rs`.

mod common;

use common::*;
use glam::Vec3;
use relight::image::io::{read_image, write_image, WriteOptions};
use relight::image::{Image, Limits};
use relight::probe::stats::TexelSet;
use relight::probe::{read_probe_source, CubeMap, InputMapping, Mapping};
use relight::sampling::{rng::Rng, warp::uniform_sphere};
use std::f32::consts::PI;
use std::path::Path;

fn limits() -> Limits {
    Limits::new(Limits::DEFAULT_MAX_PIXELS, 16 << 30)
}

/// A cube map whose texels store their own direction (+2, so all values are positive).
fn direction_probe(n: usize) -> CubeMap {
    let c0 = CubeMap::constant(n, Vec3::ZERO);
    CubeMap::from_fn(n, |f, x, y| c0.texel_dir(f, x, y) + Vec3::splat(2.0))
}

fn convert(cube: &CubeMap, to: Mapping, dir: &Path, name: &str) -> std::path::PathBuf {
    let src = dir.join("src.pfm");
    write_image(
        &src,
        &relight::probe::layout::cube_to_cross(cube, &relight::probe::mapping::HCROSS),
        &WriteOptions::default(),
    )
    .unwrap();
    let out = dir.join(name);
    let r = relight(&["convert", src.to_str().unwrap(), "--to", to.name(), "-o", out.to_str().unwrap()]);
    assert_eq!(r.0, 0, "{}", r.2);
    out
}

/// The doc's (conventions.md) forward formulas, written out again independently of the
/// library: the pixel `(x, y)` (continuous) where direction `d` is stored.
fn doc_pixel(m: Mapping, d: Vec3, w: f32, h: f32) -> Option<(f32, f32)> {
    match m {
        Mapping::Latlong => {
            let u = 0.5 + d.z.atan2(d.x) / (2.0 * PI);
            let v = d.y.acos() / PI;
            Some((u * w, v * h))
        }
        Mapping::Angular => {
            let alpha = (-d.z).acos();
            let hyp = d.x.hypot(d.y);
            let (s, t) = (d.x / hyp * alpha / PI, d.y / hyp * alpha / PI);
            Some(((s + 1.0) / 2.0 * w, (1.0 - t) / 2.0 * h))
        }
        Mapping::Sphere => {
            let k = (2.0 * (1.0 + d.z)).sqrt();
            let (s, t) = (d.x / k, d.y / k);
            Some(((s + 1.0) / 2.0 * w, (1.0 - t) / 2.0 * h))
        }
        Mapping::Cross | Mapping::Vcross => {
            // Face frames from the text: side faces +Y up, right = n × Y; +Y: right +X, down -Z;
            // -Y: right +X, up -Z. Cells from the cross diagrams.
            let a = d.abs();
            let (n, right, down) = if a.x >= a.y && a.x >= a.z {
                let n = Vec3::new(d.x.signum(), 0.0, 0.0);
                (n, n.cross(Vec3::Y), Vec3::NEG_Y)
            } else if a.y >= a.z {
                if d.y > 0.0 {
                    (Vec3::Y, Vec3::X, Vec3::NEG_Z)
                } else {
                    (Vec3::NEG_Y, Vec3::X, Vec3::Z)
                }
            } else {
                let n = Vec3::new(0.0, 0.0, d.z.signum());
                (n, n.cross(Vec3::Y), Vec3::NEG_Y)
            };
            let m_ = d.dot(n);
            let (fa, fb) = (d.dot(right) / m_, d.dot(down) / m_);
            let cell = |v: Vec3| -> (f32, f32, bool) {
                match (v.x as i32, v.y as i32, v.z as i32) {
                    (0, 1, 0) => (1.0, 0.0, false),
                    (-1, 0, 0) => (0.0, 1.0, false),
                    (0, 0, -1) => (1.0, 1.0, false),
                    (1, 0, 0) => (2.0, 1.0, false),
                    (0, -1, 0) => (1.0, 2.0, false),
                    _ if m == Mapping::Cross => (3.0, 1.0, false),
                    _ => (1.0, 3.0, true),
                }
            };
            let (cx, cy, rot) = cell(n);
            let (fa, fb) = if rot { (-fa, -fb) } else { (fa, fb) };
            let face = if m == Mapping::Cross { w / 4.0 } else { w / 3.0 };
            Some(((cx + (fa + 1.0) / 2.0) * face, (cy + (fb + 1.0) / 2.0) * face))
        }
        _ => None,
    }
}

#[test]
fn every_mapping_and_layout_is_oriented_as_documented() {
    let dir = tempfile::tempdir().unwrap();
    let cube = direction_probe(32);
    for m in [Mapping::Latlong, Mapping::Angular, Mapping::Sphere, Mapping::Cross, Mapping::Vcross] {
        let out = convert(&cube, m, dir.path(), &format!("o_{}.pfm", m.name()));
        let (img, _) = read_image(&out, &limits()).unwrap();
        let mut rng = Rng::new(42);
        let mut checked = 0;
        for _ in 0..600 {
            let d = uniform_sphere(rng.next_vec2());
            // Stay clear of each map's singular rim, where texels are huge.
            if (m == Mapping::Angular && d.z > 0.5) || (m == Mapping::Sphere && d.z < -0.5) {
                continue;
            }
            let (x, y) = doc_pixel(m, d, img.width as f32, img.height as f32).unwrap();
            let (xi, yi) = ((x as usize).min(img.width - 1), (y as usize).min(img.height - 1));
            let got = (img.get(xi, yi) - Vec3::splat(2.0)).normalize();
            // One texel is at most ~0.07 rad across here; a wrong orientation is off by ~1 rad.
            assert!(got.dot(d) > 0.1f32.cos(), "{}: direction {d} stored at ({xi},{yi}) reads {got}", m.name());
            checked += 1;
        }
        assert!(checked > 300);
    }
}

#[test]
fn axis_colours_land_where_the_conventions_say() {
    // The synthetic axes probe: each of ±X, ±Y, ±Z has its own colour.
    let dir = tempfile::tempdir().unwrap();
    let c0 = CubeMap::constant(16, Vec3::ZERO);
    let cube = CubeMap::from_fn(16, |f, x, y| axis_colour(c0.texel_dir(f, x, y)));
    let (red, cyan, green, magenta, blue, yellow) =
        (Vec3::X, Vec3::new(0.0, 1.0, 1.0), Vec3::Y, Vec3::new(1.0, 0.0, 1.0), Vec3::Z, Vec3::new(1.0, 1.0, 0.0));
    let at = |img: &Image, u: f32, v: f32| img.get((u * img.width as f32) as usize, (v * img.height as f32) as usize);
    let ll = read_image(&convert(&cube, Mapping::Latlong, dir.path(), "ll.pfm"), &limits()).unwrap().0;
    assert_eq!(at(&ll, 0.5, 0.5), red, "lat-long centre is +X");
    assert_eq!(at(&ll, 0.25, 0.5), yellow, "lat-long u = 0.25 is -Z");
    assert_eq!(at(&ll, 0.75, 0.5), blue, "lat-long u = 0.75 is +Z");
    assert_eq!(at(&ll, 0.01, 0.5), cyan, "lat-long seam is -X");
    assert_eq!(at(&ll, 0.3, 0.02), green, "lat-long top is +Y");
    assert_eq!(at(&ll, 0.3, 0.98), magenta, "lat-long bottom is -Y");
    let an = read_image(&convert(&cube, Mapping::Angular, dir.path(), "an.pfm"), &limits()).unwrap().0;
    assert_eq!(at(&an, 0.5, 0.5), yellow, "angular centre is -Z");
    assert_eq!(at(&an, 0.76, 0.5), red);
    assert_eq!(at(&an, 0.5, 0.24), green);
    assert_eq!(at(&an, 0.24, 0.5), cyan);
    assert_eq!(at(&an, 0.5, 0.76), magenta);
    assert_eq!(at(&an, 0.99, 0.5), blue, "angular rim is +Z");
    assert_eq!(at(&an, 0.01, 0.01), Vec3::ZERO, "outside the disk is black");
    let sp = read_image(&convert(&cube, Mapping::Sphere, dir.path(), "sp.pfm"), &limits()).unwrap().0;
    assert_eq!(at(&sp, 0.5, 0.5), blue, "mirror-ball centre is +Z");
    assert_eq!(at(&sp, 0.9, 0.5), red);
    assert_eq!(at(&sp, 0.5, 0.1), green);
    assert_eq!(at(&sp, 0.995, 0.5), yellow, "mirror-ball rim is -Z");
    let cr = read_image(&convert(&cube, Mapping::Cross, dir.path(), "cr.pfm"), &limits()).unwrap().0;
    for (u, v, c) in [
        (1.5, 0.5, green),
        (0.5, 1.5, cyan),
        (1.5, 1.5, yellow),
        (2.5, 1.5, red),
        (3.5, 1.5, blue),
        (1.5, 2.5, magenta),
        (0.5, 0.5, Vec3::ZERO),
    ] {
        assert_eq!(at(&cr, u / 4.0, v / 3.0), c, "cross cell ({u}, {v})");
    }
    let vc = read_image(&convert(&cube, Mapping::Vcross, dir.path(), "vc.pfm"), &limits()).unwrap().0;
    for (u, v, c) in [
        (1.5, 0.5, green),
        (0.5, 1.5, cyan),
        (1.5, 1.5, yellow),
        (2.5, 1.5, red),
        (1.5, 2.5, magenta),
        (1.5, 3.5, blue),
    ] {
        assert_eq!(at(&vc, u / 3.0, v / 4.0), c, "vcross cell ({u}, {v})");
    }
}

/// For each texel along each face edge, the texel across the edge on the neighbouring face.
fn edge_pairs(c: &CubeMap) -> Vec<(usize, usize)> {
    let n = c.size();
    let mut pairs = Vec::new();
    let mut edges = std::collections::HashSet::new();
    for f in 0..6 {
        let fr = relight::probe::mapping::FACES[f];
        for k in 0..n {
            for (x, y, out) in [(0, k, -fr.right), (n - 1, k, fr.right), (k, 0, -fr.down), (k, n - 1, fr.down)] {
                let d = c.texel_dir(f, x, y);
                let across = (d + out * (1.5 / n as f32)).normalize();
                let (g, gx, gy) = c.texel_of(across);
                assert_ne!(g, f);
                edges.insert((f.min(g), f.max(g)));
                pairs.push((c.index(f, x, y), c.index(g, gx, gy)));
            }
        }
    }
    assert_eq!(edges.len(), 12, "a cube has 12 edges");
    pairs
}

#[test]
fn written_cubes_are_seamless_on_all_12_edges() {
    let dir = tempfile::tempdir().unwrap();
    let n = 64;
    let c0 = CubeMap::constant(n, Vec3::ZERO);
    let cube = CubeMap::from_fn(n, |f, x, y| smooth(c0.texel_dir(f, x, y)));
    // The 12 edges: pairs of axes; points along each edge, nudged half a texel to either side,
    // looked up in the written file with the doc's formulas (independent of the library).
    let axes = [Vec3::X, Vec3::NEG_X, Vec3::Y, Vec3::NEG_Y, Vec3::Z, Vec3::NEG_Z];
    let mut edges = Vec::new();
    for i in 0..6 {
        for j in i + 1..6 {
            if axes[i].dot(axes[j]) == 0.0 {
                edges.push((axes[i], axes[j]));
            }
        }
    }
    assert_eq!(edges.len(), 12);
    for m in [Mapping::Cross, Mapping::Vcross] {
        let out = convert(&cube, m, dir.path(), &format!("seam_{}.exr", m.name()));
        let (img, _) = read_image(&out, &limits()).unwrap();
        let mut worst = 0.0f32;
        for &(a, b) in &edges {
            let along = a.cross(b);
            for k in 1..40 {
                let t = -0.95 + 1.9 * k as f32 / 40.0;
                let e = a + b + t * along; // a point on the edge shared by faces a and b
                let eps = 1.0 / n as f32; // half a texel in face coordinates
                let on_a = (e - eps * b).normalize();
                let on_b = (e - eps * a).normalize();
                let pa = doc_pixel(m, on_a, img.width as f32, img.height as f32).unwrap();
                let pb = doc_pixel(m, on_b, img.width as f32, img.height as f32).unwrap();
                let va = img.get(pa.0 as usize, pa.1 as usize);
                let vb = img.get(pb.0 as usize, pb.1 as usize);
                worst = worst.max((va - vb).length());
            }
        }
        // Texels across an edge are about one texel (≈ 2/n rad) apart and |∇smooth| < 1, so they
        // differ by less than 2/n ≈ 0.031; a misplaced or mirrored face differs by O(1).
        assert!(worst < 2.0 / n as f32, "{}: worst edge mismatch {worst}", m.name());
    }
    // The six-file layout, read back: texels across each edge agree.
    let out = convert(&cube, Mapping::Faces, dir.path(), "seam_faces.exr");
    let c = read_probe_source(&out, InputMapping::Faces, &limits()).unwrap().to_cube(None, 0.0);
    let t = c.texels();
    let worst = edge_pairs(&c).iter().map(|&(i, j)| (t[i] - t[j]).length()).fold(0.0f32, f32::max);
    assert!(worst < 2.0 / n as f32, "faces: worst edge mismatch {worst}");
}

#[test]
fn round_trips_through_the_cube_are_accurate() {
    let dir = tempfile::tempdir().unwrap();
    // Lat-long → cube → lat-long.
    let (w, h) = (256, 128);
    let ll = Image::from_fn(w, h, |x, y| {
        smooth(relight::probe::mapping::latlong_uv_to_dir(glam::Vec2::new(
            (x as f32 + 0.5) / w as f32,
            (y as f32 + 0.5) / h as f32,
        )))
    });
    let p = dir.path().join("ll.exr");
    write_image(&p, &ll, &WriteOptions::default()).unwrap();
    let o1 = dir.path().join("cube.exr");
    assert_eq!(relight(&["convert", p.to_str().unwrap(), "--to", "cross", "-o", o1.to_str().unwrap()]).0, 0);
    let o2 = dir.path().join("ll2.exr");
    assert_eq!(relight(&["convert", o1.to_str().unwrap(), "--to", "latlong", "-o", o2.to_str().unwrap()]).0, 0);
    let back = read_image(&o2, &limits()).unwrap().0;
    let e = rel_rmse(&back, &ll);
    // Two bilinear resamplings of a smooth function at equal density: error O(h²).
    // Measured 1.3e-4 (earlier, at 2 points per source texel); the bound leaves margin.
    assert!(e < 5e-4, "lat-long round trip relative RMSE {e}");

    // Angular → cube → angular.
    let s = 256;
    let an = Image::from_fn(s, s, |x, y| {
        relight::probe::mapping::angular_uv_to_dir(glam::Vec2::new(
            (x as f32 + 0.5) / s as f32,
            (y as f32 + 0.5) / s as f32,
        ))
        .map(smooth)
        .unwrap_or(Vec3::ZERO)
    });
    let p = dir.path().join("an.exr");
    write_image(&p, &an, &WriteOptions::default()).unwrap();
    let o1 = dir.path().join("an_cube.exr");
    assert_eq!(
        relight(&["convert", p.to_str().unwrap(), "--from", "angular", "--to", "cross", "-o", o1.to_str().unwrap()]).0,
        0
    );
    let o2 = dir.path().join("an2.exr");
    assert_eq!(relight(&["convert", o1.to_str().unwrap(), "--to", "angular", "-o", o2.to_str().unwrap()]).0, 0);
    let back = read_image(&o2, &limits()).unwrap().0;
    // Compare inside r < 0.9: the angular map's rim (+Z) is squeezed into a thin ring that a
    // 64² cube face cannot represent texel for texel.
    let mask = |img: &Image| {
        Image::from_fn(s, s, |x, y| {
            let (u, v) = (2.0 * (x as f32 + 0.5) / s as f32 - 1.0, 2.0 * (y as f32 + 0.5) / s as f32 - 1.0);
            if u * u + v * v < 0.81 {
                img.get(x, y)
            } else {
                Vec3::ZERO
            }
        })
    };
    let e = rel_rmse(&mask(&back), &mask(&an));
    // Measured 8.9e-5.
    assert!(e < 5e-4, "angular round trip relative RMSE {e}");
}

fn power_of(path: &Path, from: InputMapping) -> [f64; 3] {
    let src = read_probe_source(path, from, &limits()).unwrap();
    TexelSet::of_source(&src).power()
}

#[test]
fn every_conversion_preserves_power() {
    // A sunny synthetic lat-long: sky 1 plus a sun of radiance 5000 covering ~2×2 texels.
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (512, 256);
    let sun = Vec3::new(0.3, 0.8, -0.52).normalize();
    let ll = Image::from_fn(w, h, |x, y| {
        let d = relight::probe::mapping::latlong_uv_to_dir(glam::Vec2::new(
            (x as f32 + 0.5) / w as f32,
            (y as f32 + 0.5) / h as f32,
        ));
        let base = Vec3::new(0.4, 0.6, 1.0) * (0.5 + 0.5 * d.y.max(0.0));
        if d.dot(sun) > (1.5f32).to_radians().cos() {
            base + Vec3::new(5000.0, 4000.0, 3000.0)
        } else {
            base
        }
    });
    let p = dir.path().join("sunny.exr");
    write_image(&p, &ll, &WriteOptions::default()).unwrap();
    let p0 = power_of(&p, InputMapping::Auto);
    for (m, size) in [
        (Mapping::Cross, None),
        (Mapping::Vcross, None),
        (Mapping::Strip, None),
        (Mapping::Faces, None),
        (Mapping::Latlong, None),
        (Mapping::Angular, None),
        (Mapping::Sphere, None),
        (Mapping::Cross, Some(16)),
        (Mapping::Latlong, Some(300)),
    ] {
        let out = dir.path().join(format!("o_{}.exr", m.name()));
        let mut args = vec!["convert", p.to_str().unwrap(), "--to", m.name(), "-o", out.to_str().unwrap()];
        let s = size.map(|s| s.to_string()).unwrap_or_default();
        if size.is_some() {
            args.extend(["--size", &s]);
        }
        let r = relight(&args);
        assert_eq!(r.0, 0, "{}", r.2);
        let from = match m {
            Mapping::Angular => InputMapping::Angular,
            Mapping::Sphere => InputMapping::Sphere,
            Mapping::Faces => InputMapping::Faces,
            _ => InputMapping::Auto,
        };
        let p1 = power_of(&out, from);
        for c in 0..3 {
            let rel = (p1[c] - p0[c]).abs() / p0[c];
            assert!(
                rel < 0.005,
                "{} size {size:?}: channel {c} power {} vs {} ({:.3}%)",
                m.name(),
                p1[c],
                p0[c],
                rel * 100.0
            );
        }
    }
}

#[test]
fn pfm_reads_both_byte_orders_bottom_up() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (3, 2);
    let vals = |x: usize, y: usize| Vec3::new(x as f32, y as f32, 0.5 + (x * y) as f32);
    for little in [true, false] {
        let mut bytes = format!("PF\n{w} {h}\n{}\n", if little { "-1.0" } else { "1.0" }).into_bytes();
        for y in (0..h).rev() {
            for x in 0..w {
                for c in vals(x, y).to_array() {
                    bytes.extend_from_slice(&if little { c.to_le_bytes() } else { c.to_be_bytes() });
                }
            }
        }
        let p = dir.path().join(format!("t{little}.pfm"));
        std::fs::write(&p, &bytes).unwrap();
        let (img, _) = read_image(&p, &limits()).unwrap();
        for y in 0..h {
            for x in 0..w {
                assert_eq!(img.get(x, y), vals(x, y), "little={little} ({x},{y})");
            }
        }
    }
    // Grey `Pf`.
    let mut bytes = b"Pf\n2 1\n-1\n".to_vec();
    bytes.extend_from_slice(&0.25f32.to_le_bytes());
    bytes.extend_from_slice(&4.0f32.to_le_bytes());
    let p = dir.path().join("g.pfm");
    std::fs::write(&p, &bytes).unwrap();
    let (img, _) = read_image(&p, &limits()).unwrap();
    assert_eq!(img.pixels, vec![Vec3::splat(0.25), Vec3::splat(4.0)]);
}

#[test]
fn every_writer_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let img = Image::from_fn(8, 4, |x, y| Vec3::new(x as f32 * 0.5, y as f32 * 2.0, 0.125));
    for (ext, tol) in [("exr", 0.0), ("pfm", 0.0), ("hdr", 1.0 / 128.0)] {
        let p = dir.path().join(format!("w.{ext}"));
        write_image(&p, &img, &WriteOptions::default()).unwrap();
        let back = read_image(&p, &limits()).unwrap().0;
        for (a, b) in back.pixels.iter().zip(&img.pixels) {
            // RGBE keeps 8 bits of mantissa per channel relative to the largest channel.
            assert!((*a - *b).abs().max_element() <= tol * b.max_element().max(1e-6), "{ext}: {a} vs {b}");
        }
    }
}

#[test]
fn bad_inputs_give_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let d = |n: &str| dir.path().join(n);
    let s = |p: &std::path::PathBuf| p.to_str().unwrap().to_string();
    // A good EXR to corrupt.
    let good = d("good.exr");
    write_image(&good, &Image::from_fn(64, 32, |x, _| Vec3::splat(x as f32)), &WriteOptions::default()).unwrap();
    let bytes = std::fs::read(&good).unwrap();
    std::fs::write(d("trunc.exr"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::write(d("trunc_header.exr"), &bytes[..20]).unwrap();
    let mut corrupt = bytes.clone();
    for b in corrupt.iter_mut().skip(400).step_by(7) {
        *b ^= 0x5a;
    }
    std::fs::write(d("corrupt.exr"), &corrupt).unwrap();
    std::fs::write(d("magic.exr"), b"this is not an image at all").unwrap();
    std::fs::write(d("empty.hdr"), b"").unwrap();
    std::fs::write(d("huge.pfm"), b"PF\n100000 100000\n-1\n\0\0\0\0").unwrap();
    std::fs::write(d("zero.pfm"), b"PF\n0 0\n-1\n").unwrap();
    std::fs::write(d("short.pfm"), b"PF\n4 4\n-1\n\0\0\0\0").unwrap();
    std::fs::write(d("huge.hdr"), b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2000000000 +X 2000000000\n").unwrap();
    let mut square = b"PF\n8 8\n-1\n".to_vec();
    square.extend(std::iter::repeat_n(0u8, 8 * 8 * 12));
    std::fs::write(d("square.pfm"), &square).unwrap();
    let mut wide = b"PF\n6 4\n-1\n".to_vec();
    wide.extend(std::iter::repeat_n(0u8, 6 * 4 * 12));
    std::fs::write(d("wide.pfm"), &wide).unwrap();
    let cases: Vec<(String, Vec<String>, &str)> = vec![
        ("trunc".into(), vec![s(&d("trunc.exr"))], "trunc.exr"),
        ("trunc_header".into(), vec![s(&d("trunc_header.exr"))], "trunc_header.exr"),
        ("corrupt".into(), vec![s(&d("corrupt.exr"))], "corrupt.exr"),
        ("magic".into(), vec![s(&d("magic.exr"))], "not a recognised image"),
        ("empty".into(), vec![s(&d("empty.hdr"))], "empty"),
        ("missing".into(), vec![s(&d("nope.exr"))], "nope.exr"),
        ("huge pfm".into(), vec![s(&d("huge.pfm"))], "limit"),
        ("zero".into(), vec![s(&d("zero.pfm"))], "empty"),
        ("short".into(), vec![s(&d("short.pfm"))], "truncated"),
        ("huge hdr".into(), vec![s(&d("huge.hdr"))], "huge.hdr"),
        ("square auto".into(), vec![s(&d("square.pfm"))], "--from (convert, info)"),
        ("non-square angular".into(), vec![s(&d("wide.pfm")), "--from".into(), "angular".into()], "square"),
        ("bad aspect".into(), vec![s(&d("wide.pfm"))], "cannot tell the mapping"),
    ];
    for (what, args, needle) in cases {
        let mut a = vec!["convert".to_string()];
        a.extend(args.clone());
        a.extend(["--to".into(), "cross".into(), "-o".into(), s(&d("out.exr"))]);
        let r = relight(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_clean_error(&r, needle);
        let mut a = vec!["info".to_string()];
        a.extend(args);
        let r = relight(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_clean_error(&r, needle);
        assert!(!d("out.exr").exists(), "{what}: output written despite the error");
    }
    // render names its own flag for the mapping.
    let r = relight(&["render", "--probe", &s(&d("square.pfm")), "--size", "8x8", "-o", &s(&d("out.png"))]);
    assert_clean_error(&r, "--probe-mapping (render, compare): angular or sphere");
    assert!(!d("out.png").exists());
    // A missing output folder: an error naming it, and nothing left behind.
    let r = relight(&["convert", &s(&good), "--to", "cross", "-o", &s(&d("no/such/dir/out.exr"))]);
    assert_clean_error(&r, "does not exist");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    // An unknown output extension.
    assert_clean_error(&relight(&["convert", &s(&good), "--to", "cross", "-o", &s(&d("x.tiff"))]), "extension");
}

#[test]
fn nan_inf_and_negative_texels_are_replaced_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let mut img = Image::from_fn(8, 4, |_, _| Vec3::ONE);
    img.set(0, 0, Vec3::new(f32::NAN, 1.0, 1.0));
    img.set(1, 0, Vec3::new(f32::INFINITY, f32::NEG_INFINITY, 1.0));
    img.set(2, 0, Vec3::new(-0.5, 1.0, -2.0));
    let p = dir.path().join("bad.pfm");
    write_image(&p, &img, &WriteOptions::default()).unwrap();
    let r = relight(&["info", p.to_str().unwrap(), "--json"]);
    assert_eq!(r.0, 0, "{}", r.2);
    let j: serde_json::Value = serde_json::from_str(&r.1).unwrap();
    assert_eq!(j["nan_count"], 1);
    assert_eq!(j["inf_count"], 2);
    assert_eq!(j["negative_count"], 2);
    let src = read_probe_source(&p, InputMapping::Auto, &limits()).unwrap();
    assert!(src.image.pixels.iter().all(|p| p.is_finite() && p.min_element() >= 0.0));
    let r =
        relight(&["convert", p.to_str().unwrap(), "--to", "cross", "-o", dir.path().join("o.exr").to_str().unwrap()]);
    assert!(r.2.contains("replaced 1 NaN, 2 infinite (or over 1e20) and 2 negative"), "{}", r.2);
}

#[test]
fn info_json_has_every_key_and_right_values() {
    // Constant radiance 1 over the sphere: power 4π, upward irradiance π, sun fraction 1%.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("one.exr");
    write_image(&p, &Image::from_fn(64, 32, |_, _| Vec3::ONE), &WriteOptions::default()).unwrap();
    let r = relight(&["info", p.to_str().unwrap(), "--json"]);
    assert_eq!(r.0, 0, "{}", r.2);
    let j: serde_json::Value = serde_json::from_str(&r.1).unwrap();
    for k in [
        "width",
        "height",
        "mapping",
        "channels",
        "compression",
        "min",
        "max",
        "mean",
        "nan_count",
        "inf_count",
        "negative_count",
        "power",
        "irradiance_up",
        "brightest_direction",
        "brightest_azimuth_deg",
        "brightest_elevation_deg",
        "sun_fraction",
    ] {
        assert!(j.get(k).is_some(), "missing key {k}");
    }
    assert_eq!(j["width"], 64);
    assert_eq!(j["mapping"], "latlong");
    assert_eq!(j["compression"], "zip");
    let pw = j["power"][1].as_f64().unwrap();
    assert!((pw - 4.0 * std::f64::consts::PI).abs() < 1e-4, "power {pw}");
    let irr = j["irradiance_up"][0].as_f64().unwrap();
    // Midpoint rule over 32 rows: error O(1/32²) relative.
    assert!((irr - std::f64::consts::PI).abs() < 2e-3 * std::f64::consts::PI, "irradiance {irr}");
    let sf = j["sun_fraction"].as_f64().unwrap();
    assert!((sf - 0.01).abs() < 1e-6, "sun fraction {sf}");
}

#[test]
fn brightest_direction_and_azimuth_are_in_the_world_frame() {
    let dir = tempfile::tempdir().unwrap();
    // A hot texel at +X (lat-long centre): azimuth 90° (0° = -Z, 90° = +X), elevation ~0.
    let mut img = Image::from_fn(64, 32, |_, _| Vec3::splat(0.1));
    img.set(32, 16, Vec3::splat(100.0));
    let p = dir.path().join("hot.pfm");
    write_image(&p, &img, &WriteOptions::default()).unwrap();
    let r = relight(&["info", p.to_str().unwrap(), "--json"]);
    let j: serde_json::Value = serde_json::from_str(&r.1).unwrap();
    let az = j["brightest_azimuth_deg"].as_f64().unwrap();
    let el = j["brightest_elevation_deg"].as_f64().unwrap();
    // The texel centre is half a texel (2.8°) off the axis in each direction.
    assert!((az - 90.0).abs() < 6.0 && el.abs() < 6.0, "azimuth {az}, elevation {el}");
    assert!(j["brightest_direction"][0].as_f64().unwrap() > 0.99);
}

#[test]
fn rotation_moves_plus_x_towards_minus_z() {
    let dir = tempfile::tempdir().unwrap();
    let mut img = Image::from_fn(64, 32, |_, _| Vec3::splat(0.1));
    img.set(32, 16, Vec3::splat(100.0)); // +X
    let p = dir.path().join("hot.pfm");
    write_image(&p, &img, &WriteOptions::default()).unwrap();
    let o = dir.path().join("rot.exr");
    assert_eq!(
        relight(&["convert", p.to_str().unwrap(), "--to", "latlong", "--rotate-y", "90", "-o", o.to_str().unwrap()]).0,
        0
    );
    let j: serde_json::Value = serde_json::from_str(&relight(&["info", o.to_str().unwrap(), "--json"]).1).unwrap();
    let d = &j["brightest_direction"];
    assert!(d[2].as_f64().unwrap() < -0.98, "after +90°, +X should be at -Z: {d}");
}

#[test]
fn one_by_one_images() {
    // A 1×1 image is square: auto refuses it; as an explicit lat-long it is a constant sky.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("one.pfm");
    write_image(&p, &Image::from_fn(1, 1, |_, _| Vec3::splat(2.0)), &WriteOptions::default()).unwrap();
    assert_clean_error(&relight(&["info", p.to_str().unwrap()]), "--from (convert, info)");
    let r = relight(&["info", p.to_str().unwrap(), "--from", "latlong", "--json"]);
    assert_eq!(r.0, 0, "{}", r.2);
    let j: serde_json::Value = serde_json::from_str(&r.1).unwrap();
    let pw = j["power"][0].as_f64().unwrap();
    assert!((pw - 8.0 * std::f64::consts::PI).abs() < 1e-4, "1×1 constant sky power {pw}");
    let o = dir.path().join("o.exr");
    let r = relight(&["convert", p.to_str().unwrap(), "--from", "latlong", "--to", "cross", "-o", o.to_str().unwrap()]);
    assert_eq!(r.0, 0, "{}", r.2);
}

#[test]
fn htj2k_exr_is_refused_with_the_reason() {
    // Patch a valid EXR's compression attribute to HTJ2K (OpenEXR code 10, HTJ2K256), which the
    // exr crate cannot decode: a clear error naming it, not a panic or garbage.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ok.exr");
    write_image(&p, &Image::from_fn(8, 4, |_, _| Vec3::ONE), &WriteOptions::default()).unwrap();
    let mut bytes = std::fs::read(&p).unwrap();
    let key = b"compression\0compression\0\x01\0\0\0";
    let at = bytes.windows(key.len()).position(|w| w == key).expect("compression attribute") + key.len();
    bytes[at] = 10;
    let bad = dir.path().join("htj2k.exr");
    std::fs::write(&bad, &bytes).unwrap();
    let r = relight(&["info", bad.to_str().unwrap()]);
    assert_clean_error(&r, "htj2k.exr");
    assert!(r.2.to_lowercase().contains("htj2k") || r.2.contains("not supported"), "{}", r.2);
}

#[test]
fn shipped_probes_keep_their_power_through_every_conversion() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["city_512.hdr", "forest_256.hdr"] {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("probes").join(name);
        let p0 = power_of(&p, InputMapping::Auto);
        for (to, from) in [
            ("cross", InputMapping::Auto),
            ("vcross", InputMapping::Auto),
            ("strip", InputMapping::Auto),
            ("latlong", InputMapping::Auto),
            ("angular", InputMapping::Angular),
            ("sphere", InputMapping::Sphere),
        ] {
            let out = dir.path().join(format!("o_{to}.exr"));
            let r = relight(&["convert", p.to_str().unwrap(), "--to", to, "-o", out.to_str().unwrap()]);
            assert_eq!(r.0, 0, "{}", r.2);
            let p1 = power_of(&out, from);
            for c in 0..3 {
                let rel = (p1[c] - p0[c]).abs() / p0[c];
                assert!(rel < 0.005, "{name} → {to}: channel {c} {} vs {} ({:.3}%)", p1[c], p0[c], 100.0 * rel);
            }
        }
    }
}

/// Runs relight with stdout (`on_stdout`) or stderr a pipe whose reader is already closed, as
/// in `relight info p.exr | head -1` once `head` has gone: returns (exit code, the other stream).
fn relight_into_closed_pipe(args: &[&str], on_stdout: bool) -> (i32, String) {
    use std::process::{Command, Stdio};
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let mut c = Command::new(env!("CARGO_BIN_EXE_relight"));
    c.args(args);
    let out = if on_stdout { c.stdout(writer).stderr(Stdio::piped()) } else { c.stderr(writer).stdout(Stdio::piped()) }
        .output()
        .unwrap();
    let other = if on_stdout { out.stderr } else { out.stdout };
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&other).into_owned())
}

#[test]
fn a_closed_pipe_ends_the_output_without_a_panic() {
    // Every write to such a pipe fails (EPIPE). `println!` and `eprintln!` panic on that (exit
    // 101); relight stops printing and exits 0, and its files are written whole.
    let dir = tempfile::tempdir().unwrap();
    let probe = dir.path().join("p.exr");
    write_image(&probe, &Image::from_fn(32, 16, |x, y| Vec3::new(x as f32, y as f32, 1.0)), &WriteOptions::default())
        .unwrap();
    let p = probe.to_str().unwrap();
    for args in [vec!["info", p], vec!["info", p, "--json"]] {
        let (code, err) = relight_into_closed_pipe(&args, true);
        assert_eq!(code, 0, "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    // Messages on stderr: convert's and render's "wrote …" lines.
    let cube = dir.path().join("cube.pfm");
    let (code, out) = relight_into_closed_pipe(&["convert", p, "--to", "strip", "-o", cube.to_str().unwrap()], false);
    assert_eq!(code, 0, "{out}");
    assert_eq!(read_image(&cube, &Limits::default()).unwrap().0.width, 8);
    let png = dir.path().join("r.png");
    let args = ["render", "--probe", p, "--size", "16x9", "--spp", "1", "-o", png.to_str().unwrap()];
    let (code, out) = relight_into_closed_pipe(&args, false);
    assert_eq!(code, 0, "{out}");
    assert!(png.exists());
}
