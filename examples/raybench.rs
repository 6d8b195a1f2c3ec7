//! Ray-kernel benchmark on exactly the mesh and rays of `$RELIGHT_REFS/embree_bench.py`, so
//! that relight's BVH and Embree 4 are measured side by side (`bash benches/embree.sh` runs
//! both and prints the ratios):
//!
//!     cargo run --release --example raybench -- MESH.ply[.gz] [--threads N]
//!
//! MESH is the script's `out/bench_mesh.ply.gz` (level-8 displaced icosphere, 1,310,720
//! triangles). Rays, as the script specifies them: 1024×1024 pinhole primary rays from
//! (0, 0, 3.5) with a 40° vertical field of view, and 2^20 random rays (origin uniform in the
//! bounding box, direction uniform on the sphere, splitmix64 streams), float64 arithmetic cast
//! to float32. Prints best-of-3 closest-hit and occlusion rates, hit counts and Σt (the
//! script's checksums), one `RESULT` line per set. Primary rays are traced as the renderer
//! traces camera rays, in packets of 8 rays through 4 × 2 pixels (`Accel::closest_packet`,
//! a coherent batch); a `PACKET` line gives their rate traced one by one
//! (`Accel::closest_coherent`), and a `PREFETCH` line, for trees that prefetch, one by one
//! without the coherent hint. Random rays, in trees too big for the cache (the ones that
//! interleave, `Accel::interleaves`), are traced as streams of 4096 with 8 in flight
//! (`Accel::closest_stream`, `Accel::occluded_stream`); a `STREAM` line gives their rates
//! one by one in the same run. In smaller trees they go one by one.
//!
//!     cargo run --release --example raybench -- SCENE.glb|demo [--threads N] [--export DIR]
//!
//! A glTF scene (or the built-in demo) instead: its world-space triangles, 1024×1024 primary
//! rays with the same 40° recipe from a camera on +Z that frames the scene's bounding sphere,
//! and 2^20 random rays in its bounding box. `--export DIR` writes the triangles
//! (`mesh.f32`, 9 floats each) and the rays (`NAME.f32`, origin and direction, 6 floats each)
//! so that `benches/embree_scene.py DIR` runs Embree on exactly the same input.

use glam::Vec3;
use relight::accel::{Accel, Ray, Simd};
use relight::scene::{Mesh, Vertex};
use std::io::Read;
use std::time::Instant;

/// A mesh's triangles, and the bytes of its data in relight's [`Mesh`] and as glTF stores it.
struct Input {
    tris: Vec<[Vec3; 3]>,
    mesh_bytes: usize,
    gltf_bytes: usize,
}

/// The PLY's indexed triangles. As glTF it would be positions and 32-bit indices.
fn read_ply(path: &str) -> Result<Input, String> {
    let raw = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
    let bytes = if path.ends_with(".gz") {
        let mut out = Vec::new();
        flate2::read::GzDecoder::new(&raw[..]).read_to_end(&mut out).map_err(|e| format!("{path}: {e}"))?;
        out
    } else {
        raw
    };
    let end = bytes.windows(11).position(|w| w == b"end_header\n").ok_or("no PLY header")? + 11;
    let header = String::from_utf8_lossy(&bytes[..end]);
    let count = |el: &str| -> Result<usize, String> {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {el} ")).and_then(|n| n.trim().parse().ok()))
            .ok_or(format!("no element {el}"))
    };
    let (nv, nf) = (count("vertex")?, count("face")?);
    let body = &bytes[end..];
    if body.len() < nv * 12 + nf * 13 {
        return Err("truncated PLY".into());
    }
    let f32_at = |o: usize| f32::from_le_bytes([body[o], body[o + 1], body[o + 2], body[o + 3]]);
    let v: Vec<Vec3> = (0..nv).map(|i| Vec3::new(f32_at(i * 12), f32_at(i * 12 + 4), f32_at(i * 12 + 8))).collect();
    let fb = &body[nv * 12..];
    let u32_at = |o: usize| u32::from_le_bytes([fb[o], fb[o + 1], fb[o + 2], fb[o + 3]]);
    let mut mesh = Mesh::default();
    for p in &v {
        mesh.push_vertex(&Vertex { p: *p, ..Default::default() });
    }
    for i in 0..nf {
        let o = i * 13;
        let idx = [u32_at(o + 1), u32_at(o + 5), u32_at(o + 9)];
        if fb[o] != 3 || !mesh.push_tri(idx, 0) {
            return Err(format!("face {i} is not a valid triangle"));
        }
    }
    Ok(Input { tris: mesh.triangles().collect(), mesh_bytes: mesh.memory_bytes(), gltf_bytes: nv * 12 + nf * 12 })
}

/// The script's splitmix64 uniform in [0, 1): stream `s`, index `i`.
fn uniform(stream: u64, i: u64) -> f64 {
    let seed = 0x5EED_0000_0000_0000u64.wrapping_add(stream.wrapping_mul(1 << 32)).wrapping_add(i);
    let x = seed.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 * (2f64).powi(-53)
}

fn primary_rays(eye: Vec3) -> Vec<(Vec3, Vec3)> {
    let (w, h) = (1024usize, 1024usize);
    let t = 20f64.to_radians().tan();
    (0..w * h)
        .map(|k| {
            let (px, py) = ((k % w) as f64, (k / w) as f64);
            let d = [
                ((px + 0.5) / w as f64 * 2.0 - 1.0) * t * w as f64 / h as f64,
                (1.0 - (py + 0.5) / h as f64 * 2.0) * t,
                -1.0,
            ];
            let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
            (eye, Vec3::new((d[0] / n) as f32, (d[1] / n) as f32, (d[2] / n) as f32))
        })
        .collect()
}

fn random_rays(n: usize, lo: Vec3, hi: Vec3) -> Vec<(Vec3, Vec3)> {
    (0..n as u64)
        .map(|i| {
            let u: Vec<f64> = (0..5).map(|s| uniform(s, i)).collect();
            let o = [0, 1, 2].map(|a| (lo[a] as f64 + (hi[a] as f64 - lo[a] as f64) * u[a]) as f32);
            let z = 1.0 - 2.0 * u[3];
            let phi = 2.0 * std::f64::consts::PI * u[4];
            let r = (1.0 - z * z).max(0.0).sqrt();
            (Vec3::from_array(o), Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32))
        })
        .collect()
}

/// The world-space triangles of a glTF scene, or of the built-in demo. Its glTF data is the
/// bytes of the accessors its mesh primitives use (indices and vertex attributes), each mesh
/// counted once however many nodes instance it.
fn read_scene(path: &str) -> Result<Input, String> {
    use relight::scene::gltf_import::{import_gltf_bytes, ImportOptions};
    let bytes = if path == "demo" {
        relight::scene::demo::DEMO_GLB.to_vec()
    } else {
        std::fs::read(path).map_err(|e| format!("{path}: {e}"))?
    };
    let name = if path == "demo" { "demo.glb" } else { path };
    let scene =
        import_gltf_bytes(&bytes, std::path::Path::new(name), &ImportOptions::default()).map_err(|e| e.to_string())?;
    let doc = gltf::Gltf::from_slice_without_validation(&bytes).map_err(|e| format!("{path}: {e}"))?;
    let size = |a: gltf::Accessor| a.count() * a.size();
    let gltf_bytes = doc
        .meshes()
        .flat_map(|m| m.primitives().collect::<Vec<_>>())
        .map(|p| p.indices().map_or(0, size) + p.attributes().map(|(_, a)| size(a)).sum::<usize>())
        .sum();
    Ok(Input { tris: scene.mesh.triangles().collect(), mesh_bytes: scene.mesh.memory_bytes(), gltf_bytes })
}

/// Writes the triangles and ray sets as little-endian f32 arrays for `benches/embree_scene.py`.
fn export(dir: &str, tris: &[[Vec3; 3]], sets: &[(&str, Vec<(Vec3, Vec3)>)]) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let f32s = |v: Vec<f32>| v.iter().flat_map(|x| x.to_le_bytes()).collect::<Vec<u8>>();
    std::fs::write(
        format!("{dir}/mesh.f32"),
        f32s(tris.iter().flat_map(|t| t.iter().flat_map(|p| p.to_array())).collect()),
    )?;
    for (name, rays) in sets {
        std::fs::write(
            format!("{dir}/{name}.f32"),
            f32s(rays.iter().flat_map(|(o, d)| o.to_array().into_iter().chain(d.to_array())).collect()),
        )?;
    }
    Ok(())
}

fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = None;
    let mut b = f64::INFINITY;
    for _ in 0..n {
        let t = Instant::now();
        let v = f();
        b = b.min(t.elapsed().as_secs_f64());
        out = Some(v);
    }
    (b, out.expect("n > 0"))
}

/// How closest-hit rays are traced.
#[derive(Clone, Copy)]
enum How {
    /// In packets of 8 consecutive rays (`Accel::closest_packet`).
    Packets,
    /// One by one, as a coherent batch (`Accel::closest_coherent`).
    Coherent,
    /// Interleaved, 8 rays in flight (`Accel::closest_stream`, `Accel::occluded_stream`).
    Stream,
    /// One by one (`Accel::closest`, `Accel::occluded`).
    Plain,
}

/// The rays of a `w`-pixel-wide image in scanline order, reordered into tiles of 4 × 2
/// pixels, tile after tile in scanline order (`w` a multiple of 4, an even number of rows).
fn tiles(rays: &[(Vec3, Vec3)], w: usize) -> Vec<(Vec3, Vec3)> {
    let h = rays.len() / w;
    assert!(w.is_multiple_of(4) && h.is_multiple_of(2) && rays.len() == w * h);
    let mut out = Vec::with_capacity(rays.len());
    for ty in (0..h).step_by(2) {
        for tx in (0..w).step_by(4) {
            for y in ty..ty + 2 {
                out.extend_from_slice(&rays[y * w + tx..y * w + tx + 4]);
            }
        }
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(path) = args.first() else {
        eprintln!("usage: raybench MESH.ply[.gz]|SCENE.glb|demo [--threads N] [--export DIR]");
        std::process::exit(2);
    };
    let threads: usize =
        args.iter().position(|a| a == "--threads").and_then(|i| args.get(i + 1)?.parse().ok()).unwrap_or(1);
    let is_scene = path == "demo" || path.ends_with(".glb") || path.ends_with(".gltf");
    let input = match if is_scene { read_scene(path) } else { read_ply(path) } {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    };
    let tris = &input.tris;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
    let (lo, hi) =
        tris.iter().flatten().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
    let t0 = Instant::now();
    let (mut accel, _) = pool.install(|| Accel::build(tris));
    let per_tri = |b: usize| b as f64 / tris.len() as f64;
    println!(
        "mesh: {} triangles; BVH build {:.2} s; BVH + triangles {:.1} B/triangle",
        tris.len(),
        t0.elapsed().as_secs_f64(),
        per_tri(accel.memory_bytes())
    );
    println!(
        "MEMORY relight bvh={:.1} mesh={:.1} total={:.1} B/triangle | glTF data {:.1} B/triangle",
        per_tri(accel.memory_bytes()),
        per_tri(input.mesh_bytes),
        per_tri(accel.memory_bytes() + input.mesh_bytes),
        per_tri(input.gltf_bytes)
    );
    let (nodes, blocks, depth) = accel.shape();
    let (leaves, spanning) = accel.leaves();
    println!(
        "bvh: {nodes} nodes of 8 children, {blocks} blocks of up to 4 triangles ({:.2} triangles per block), {depth} levels; \
         {leaves} leaves, {:.1}% of them running into a second block",
        tris.len() as f64 / blocks as f64,
        100.0 * spanning as f64 / leaves as f64
    );
    let eye = if is_scene {
        // Frame the bounding sphere with the 40° field of view, from +Z.
        let r = (hi - lo).length() * 0.5;
        (lo + hi) * 0.5 + Vec3::new(0.0, 0.0, 1.05 * r / 20f32.to_radians().sin())
    } else {
        Vec3::new(0.0, 0.0, 3.5)
    };
    let sets = [("primary_1024x1024", primary_rays(eye)), ("random_1048576", random_rays(1 << 20, lo, hi))];
    if let Some(dir) = args.iter().position(|a| a == "--export").and_then(|i| args.get(i + 1)) {
        if let Err(e) = export(dir, tris, &sets) {
            eprintln!("error: {dir}: {e}");
            std::process::exit(1);
        }
    }
    use rayon::prelude::*;
    // Cracks: a random ray whose origin is inside the closed mesh must hit it. The displaced
    // icosphere is star-shaped about the origin, so a point p is inside when the mesh along
    // the ray from 0 towards p lies beyond |p|.
    let inside = |p: Vec3| {
        let n = p.length();
        n > 0.0
            && accel
                .closest(Vec3::ZERO, p / n, 0.0, f32::INFINITY, |_, _, _| true)
                .is_some_and(|h| h.t > n * (1.0 + 1e-5))
    };
    let cracks: Vec<usize> = pool.install(|| {
        (0..if is_scene { 0 } else { sets[1].1.len() })
            .into_par_iter()
            .filter(|&i| {
                let (o, d) = sets[1].1[i];
                accel.closest(o, d, 0.0, f32::INFINITY, |_, _, _| true).is_none() && inside(o)
            })
            .collect()
    });
    if !is_scene {
        println!(
            "random rays from inside the closed mesh that miss it (cracks): {} {:?}",
            cracks.len(),
            &cracks[..cracks.len().min(8)]
        );
    }
    for &i in cracks.iter().take(3) {
        let (o, d) = sets[1].1[i];
        let n = o.length();
        let h = accel.closest(Vec3::ZERO, o / n, 0.0, f32::INFINITY, |_, _, _| true);
        let back = accel.closest(o, -d, 0.0, f32::INFINITY, |_, _, _| true);
        let sr = relight::accel::ShearedRay::new(o.into(), d.into());
        let brute: Vec<(usize, f32)> = tris
            .iter()
            .enumerate()
            .filter_map(|(k, p)| relight::accel::TriGeom::new(*p).intersect(&sr, 0.0, f32::INFINITY).map(|h| (k, h.0)))
            .collect();
        eprintln!("  brute force over all triangles: {brute:?}");
        eprintln!(
            "  ray {i}: o {o:?} |o| {n} surface at {:?}; d {d:?}; reverse hit {:?}",
            h.map(|h| h.t),
            back.map(|b| b.t)
        );
    }
    // Both box-test instruction sets where the CPU has AVX, alternating round by round (best
    // of 3 each), so that their ratio is measured in the same run; RESULT reports the one the
    // renderer uses (`Simd::detect`).
    let default_simd = accel.simd();
    // Primary rays are camera rays through neighbouring pixels: they are traced as the
    // renderer traces its camera rays, in packets of 8 (4 × 2 pixels,
    // `Accel::closest_packet`), which go without prefetching (a coherent batch). Lines
    // `PACKET` and `PREFETCH` give what the packets and the hint are worth.
    let coherent = |name: &str| name.starts_with("primary");
    // Random rays are traced as a stream (`Accel::closest_stream`, interleaved) in trees that
    // interleave; a `STREAM` line gives what that is worth against one by one.
    // `pairs` and `c` are the same rays, as `(o, d)` (for packets) and as `Ray`s.
    let trace = |accel: &Accel, pairs: &[(Vec3, Vec3)], c: &[Ray], how: How| -> (usize, f64) {
        let mut out = [None; relight::accel::PACKET];
        let mut sum = (0usize, 0f64);
        let mut add = |h: Option<relight::accel::Hit>| {
            if let Some(h) = h {
                sum = (sum.0 + 1, sum.1 + h.t as f64);
            }
        };
        match how {
            How::Packets => {
                for p in pairs.chunks(relight::accel::PACKET) {
                    accel.closest_packet(p, |_, _, _| true, &mut out);
                    out[..p.len()].iter().for_each(|&h| add(h));
                }
            }
            How::Coherent => pairs.iter().for_each(|&(o, d)| add(accel.closest_coherent(o, d, |_, _, _| true))),
            How::Stream => {
                let mut hits = vec![None; c.len()];
                accel.closest_stream(c, |_, _, _| true, &mut hits);
                hits.iter().for_each(|&h| add(h));
            }
            How::Plain => c.iter().for_each(|r| add(accel.closest(r.o, r.d, r.tmin, r.tmax, |_, _, _| true))),
        }
        sum
    };
    let occluded = |accel: &Accel, c: &[Ray], how: How| -> usize {
        if let How::Stream = how {
            let mut occ = vec![false; c.len()];
            accel.occluded_stream(c, |_, _, _| true, &mut occ);
            occ.iter().filter(|&&o| o).count()
        } else {
            c.iter().filter(|r| accel.occluded(r.o, r.d, r.tmin, r.tmax, |_, _, _| true)).count()
        }
    };
    let variants: Vec<Simd> = [Simd::Sse, Simd::Avx].into_iter().filter(|s| s.available()).collect();
    for (name, rays) in &sets {
        // Packets take 4 × 2 pixels of the 1024 × 1024 image: the same rays, in tile order.
        let pairs = &if coherent(name) { tiles(rays, 1024) } else { rays.clone() };
        let rays: Vec<Ray> = pairs.iter().map(|&(o, d)| Ray::new(o, d)).collect();
        // Streams only interleave in trees too big for the cache; in others they would go one
        // by one, through a buffer.
        let how = if coherent(name) {
            How::Packets
        } else if accel.interleaves() {
            How::Stream
        } else {
            How::Plain
        };
        // Best of `rounds` passes over the rays.
        let timed = |accel: &Accel, how: How, rounds: usize| {
            best_of(rounds, || {
                pool.install(|| {
                    pairs
                        .par_chunks(4096)
                        .zip(rays.par_chunks(4096))
                        .map(|(p, c)| trace(accel, p, c, how))
                        .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1))
                })
            })
        };
        let timed_occlusion = |accel: &Accel, how: How| {
            best_of(1, || pool.install(|| rays.par_chunks(4096).map(|c| occluded(accel, c, how)).sum::<usize>()))
        };
        let mut best = vec![(f64::INFINITY, 0usize, 0f64, f64::INFINITY, 0usize); variants.len()];
        for _ in 0..3 {
            for (k, &simd) in variants.iter().enumerate() {
                accel.set_simd(simd);
                let accel = &accel;
                let (tc, (hits, sum_t)) = timed(accel, how, 1);
                let (to, occ) = timed_occlusion(accel, how);
                let b = &mut best[k];
                *b = (b.0.min(tc), hits, sum_t, b.3.min(to), occ);
            }
        }
        accel.set_simd(default_simd);
        if coherent(name) {
            // What the packets are worth: the same rays one by one, as a coherent batch (best
            // of 3, alternating with the packets so that both see the same machine).
            let (mut tp, mut t1, mut hits) = (f64::INFINITY, f64::INFINITY, 0);
            for _ in 0..3 {
                tp = tp.min(timed(&accel, How::Packets, 1).0);
                let (t, (h, _)) = timed(&accel, How::Coherent, 1);
                (t1, hits) = (t1.min(t), h);
            }
            println!(
                "PACKET {name}: one by one {:.3}s {:.2} Mrays/s hits={hits} | packets of 8 {:.3}s {:.2} Mrays/s | packets / one by one speed {:.2}",
                t1,
                rays.len() as f64 / t1 / 1e6,
                tp,
                rays.len() as f64 / tp / 1e6,
                t1 / tp
            );
        }
        if let How::Stream = how {
            // What the stream is worth: the same rays one by one (best of 3, alternating).
            let (mut ts, mut t1, mut os, mut o1) = (f64::INFINITY, f64::INFINITY, f64::INFINITY, f64::INFINITY);
            let mut same = true;
            for _ in 0..3 {
                let (a, (hs, sums)) = timed(&accel, How::Stream, 1);
                let (b, (h1, sum1)) = timed(&accel, How::Plain, 1);
                let (c, occs) = timed_occlusion(&accel, How::Stream);
                let (d, occ1) = timed_occlusion(&accel, How::Plain);
                // The same hits; Σt to rounding, as threads may sum the chunks in another order.
                same &= hs == h1 && (sums - sum1).abs() <= 1e-9 * sum1.abs() && occs == occ1;
                (ts, t1, os, o1) = (ts.min(a), t1.min(b), os.min(c), o1.min(d));
            }
            assert!(same, "stream and one-by-one answers differ");
            println!(
                "STREAM {name}: closest one by one {:.3}s {:.2} Mrays/s | stream {:.3}s {:.2} Mrays/s | stream / one by one speed {:.2}; \
                 occlusion one by one {:.2} Mrays/s | stream {:.2} Mrays/s | speed {:.2}",
                t1,
                rays.len() as f64 / t1 / 1e6,
                ts,
                rays.len() as f64 / ts / 1e6,
                t1 / ts,
                rays.len() as f64 / o1 / 1e6,
                rays.len() as f64 / os / 1e6,
                o1 / os
            );
        }
        if coherent(name) && accel.prefetches() {
            // What the hint is worth: the same rays traced one by one, prefetching.
            let (t, (hits, _)) = timed(&accel, How::Plain, 3);
            println!(
                "PREFETCH {name}: closest with prefetching (no coherent hint) {:.3}s {:.2} Mrays/s hits={hits}",
                t,
                rays.len() as f64 / t / 1e6
            );
        }
        let rate = |t: f64| rays.len() as f64 / t / 1e6;
        for (k, &simd) in variants.iter().enumerate() {
            let (tc, hits, sum_t, to, occ) = best[k];
            println!(
                "SIMD {name} {simd:?}: closest {:.2} Mrays/s hits={hits} sum_t={sum_t:.6} | occlusion {:.2} Mrays/s occluded={occ}",
                rate(tc),
                rate(to)
            );
        }
        if variants.len() == 2 {
            assert_eq!((best[0].1, best[0].2, best[0].4), (best[1].1, best[1].2, best[1].4), "SSE and AVX disagree");
            println!(
                "SIMD {name} AVX / SSE speed: closest {:.2}, occlusion {:.2}",
                best[0].0 / best[1].0,
                best[0].3 / best[1].3
            );
        }
        let k = variants.iter().position(|&s| s == default_simd).unwrap_or(0);
        let (tc, hits, sum_t, to, occ) = best[k];
        println!(
            "RESULT {name} threads={threads} rays={} closest {:.3}s {:.2} Mrays/s hits={hits} sum_t={sum_t:.6} | occlusion {:.3}s {:.2} Mrays/s occluded={occ}",
            rays.len(),
            tc,
            rate(tc),
            to,
            rate(to)
        );
    }
}
