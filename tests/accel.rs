//! Ray–triangle and BVH robustness: the watertight triangle test lets no ray through
//! the edges and vertices of a closed mesh, and surfaces very close to the ray origin are
//! still found (the box test has no minimum entry distance, unlike obvhs's own traversal,
//! which clamps it to 1e-4).

use glam::Vec3;
use relight::accel::{Accel, Ray};
use relight::sampling::rng::Rng;
use relight::sampling::warp::uniform_sphere;
use std::collections::HashMap;

/// A closed icosphere (subdivision `level`) with radial displacement
/// `1 + 0.15 sin(6x) sin(6y) sin(6z)`, as in the Embree comparison, and its vertices.
fn icosphere(level: u32) -> (Vec<[Vec3; 3]>, Vec<Vec3>) {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<[f64; 3]> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| {
        let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        [p[0] / n, p[1] / n, p[2] / n]
    })
    .collect();
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..level {
        let mut mid: HashMap<(usize, usize), usize> = HashMap::new();
        let mut m = |a: usize, b: usize, v: &mut Vec<[f64; 3]>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                let p = [v[a][0] + v[b][0], v[a][1] + v[b][1], v[a][2] + v[b][2]];
                let n = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
                v.push([p[0] / n, p[1] / n, p[2] / n]);
                v.len() - 1
            })
        };
        let mut nf = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (m(a, b, &mut v), m(b, c, &mut v), m(c, a, &mut v));
            nf.extend_from_slice(&[[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = nf;
    }
    let vs: Vec<Vec3> = v
        .iter()
        .map(|p| {
            let s = 1.0 + 0.15 * (6.0 * p[0]).sin() * (6.0 * p[1]).sin() * (6.0 * p[2]).sin();
            Vec3::new((p[0] * s) as f32, (p[1] * s) as f32, (p[2] * s) as f32)
        })
        .collect();
    (f.iter().map(|t| t.map(|i| vs[i])).collect(), vs)
}

#[test]
fn no_ray_from_inside_a_closed_mesh_escapes() {
    // 20,480 triangles. Every ray from a point inside must hit: 300k random rays from random
    // interior points, rays from the centre aimed exactly at every vertex and every edge
    // midpoint (where Möller–Trumbore's independent per-triangle tests can both reject), and
    // rays along the surface from just inside it. Any miss is a crack.
    let (tris, verts) = icosphere(5);
    let (accel, _) = Accel::build(&tris);
    let mut rng = Rng::new(1);
    let mut misses = 0;
    for _ in 0..300_000 {
        let o = uniform_sphere(rng.next_vec2()) * 0.8 * rng.next_f32().cbrt();
        let d = uniform_sphere(rng.next_vec2());
        misses += accel.closest(o, d, 0.0, f32::INFINITY, |_, _, _| true).is_none() as usize;
    }
    assert_eq!(misses, 0, "random interior rays escaped");
    for p in &verts {
        assert!(accel.closest(Vec3::ZERO, p.normalize(), 0.0, f32::INFINITY, |_, _, _| true).is_some(), "vertex {p}");
    }
    for t in &tris {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let d = ((a + b) * 0.5).normalize();
            assert!(accel.closest(Vec3::ZERO, d, 0.0, f32::INFINITY, |_, _, _| true).is_some(), "edge {a} {b}");
            assert!(!accel.occluded(Vec3::ZERO, d, 0.0, 0.5, |_, _, _| true), "nothing before the surface");
            assert!(accel.occluded(Vec3::ZERO, d, 0.0, 2.0, |_, _, _| true), "edge {a} {b} (occlusion)");
        }
    }
}

#[test]
fn surfaces_very_close_to_the_origin_are_found() {
    // Points 1e-6 … 1e-5 inside the surface (along the hit triangle's normal), rays leaving at
    // 45–80° from that outward normal: the surface is 1e-6 … 6e-5 away, closer than the 1e-4
    // that obvhs's own box test clamps entry distances to. Each must hit within 1e-3.
    let (tris, _) = icosphere(4);
    let (accel, order) = Accel::build(&tris);
    let mut rng = Rng::new(2);
    let mut n = 0;
    for _ in 0..20_000 {
        let dir = uniform_sphere(rng.next_vec2());
        let Some(h) = accel.closest(Vec3::ZERO, dir, 0.0, f32::INFINITY, |_, _, _| true) else {
            panic!("centre ray missed");
        };
        let t = tris[order[h.tri as usize] as usize];
        let nrm = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
        let nrm = if nrm.dot(dir) < 0.0 { -nrm } else { nrm };
        let depth = 1e-6 + 9e-6 * rng.next_f32();
        let o = dir * h.t - nrm * depth;
        // A direction between 45° and 80° from the outward normal.
        let side = nrm.cross(uniform_sphere(rng.next_vec2())).normalize_or(nrm.any_orthonormal_vector());
        let ang = (45.0 + 35.0 * rng.next_f32()).to_radians();
        let d = (nrm * ang.cos() + side * ang.sin()).normalize();
        let hit = accel.closest(o, d, 0.0, f32::INFINITY, |_, _, _| true);
        assert!(hit.is_some_and(|x| x.t < 1e-3), "ray from {depth:e} inside missed the nearby surface: {hit:?}");
        n += 1;
    }
    assert_eq!(n, 20_000);
}

#[test]
fn coherent_rays_find_the_same_hits_in_a_prefetching_tree() {
    // 327,680 triangles: a tree of about 12 MB, big enough that traversal prefetches children
    // (8 MB or more), which `closest_coherent` skips. Skipping it must change nothing: the
    // same hit, bit for bit, for camera-like rays (a pinhole grid, most hitting) and random
    // ones, with an alpha-like `accept` rejecting every fifth triangle; and no interior ray
    // escapes through a crack.
    let (tris, _) = icosphere(7);
    let (accel, _) = Accel::build(&tris);
    assert!(accel.prefetches(), "the test needs a tree that prefetches");
    let bits = |h: Option<relight::accel::Hit>| h.map(|h| (h.t.to_bits(), h.tri, h.uv.x.to_bits(), h.uv.y.to_bits()));
    let accept = |t: u32, _: f32, _: f32| !t.is_multiple_of(5);
    let mut rng = Rng::new(9);
    let (mut hits, mut escaped) = (0, 0);
    for i in 0..40_000 {
        let (o, d) = if i % 2 == 0 {
            let (x, y) = ((i / 2 % 200) as f32 / 100.0 - 1.0, (i / 400) as f32 / 50.0 - 1.0);
            (Vec3::new(0.0, 0.0, 3.5), Vec3::new(0.4 * x, 0.4 * y, -1.0).normalize())
        } else {
            (uniform_sphere(rng.next_vec2()) * 0.8 * rng.next_f32().cbrt(), uniform_sphere(rng.next_vec2()))
        };
        let plain = accel.closest(o, d, 0.0, f32::INFINITY, accept);
        assert_eq!(bits(accel.closest_coherent(o, d, accept)), bits(plain), "ray {i} ({o}, {d})");
        hits += plain.is_some() as usize;
        if i % 2 == 1 {
            escaped += accel.closest_coherent(o, d, |_, _, _| true).is_none() as usize;
        }
    }
    // Interior rays (half of them) nearly all hit; of the grid rays, about a quarter do.
    assert!(hits > 22_000, "the test must exercise hits: {hits}");
    assert_eq!(escaped, 0, "interior rays escaped");
}

#[test]
fn streams_find_the_hits_single_rays_find() {
    // Streams of many lengths (0, 1, fewer than 8 in flight, a few more, and long ones that
    // refill their slots many times) against the same rays one by one, on a tree big enough
    // to interleave (12 MB, level-7 icosphere) and on a small one (one by one inside the
    // stream too). Rays: from inside (all hit), from the bounding box outside the mesh
    // (about half hit), and segments (random `tmin` and `tmax`, some ending before the
    // surface), with an alpha-like `accept` rejecting every fifth triangle. Each ray must get
    // the same hit bit for bit, triangle included (the stream runs each ray's own traversal,
    // in the same order), and the same occlusion answer; whichever order rays finish in; with
    // the AVX and the SSE box tests.
    let accept = |t: u32, _: f32, _: f32| !t.is_multiple_of(5);
    let bits = |h: &Option<relight::accel::Hit>| h.map(|h| (h.t.to_bits(), h.tri, h.uv.x.to_bits(), h.uv.y.to_bits()));
    let mut rng = Rng::new(47);
    for (level, interleaves) in [(7, true), (4, false)] {
        let (tris, _) = icosphere(level);
        let (mut accel, _) = Accel::build(&tris);
        assert_eq!(accel.interleaves(), interleaves, "level {level}");
        let (mut hits, mut occluded, mut total) = (0, 0, 0);
        // Both box tests (each stream and its one-by-one rays on the same one).
        let simds = [relight::accel::Simd::Avx, relight::accel::Simd::Sse];
        for (len, simd) in [0, 1, 3, 8, 9, 20, 1000, 5000].into_iter().flat_map(|n| simds.map(|s| (n, s))) {
            if !accel.set_simd(simd) {
                continue;
            }
            let rays: Vec<Ray> = (0..len)
                .map(|i| {
                    let d = uniform_sphere(rng.next_vec2());
                    match i % 3 {
                        0 => Ray::new(uniform_sphere(rng.next_vec2()) * 0.8 * rng.next_f32().cbrt(), d),
                        1 => Ray::new((rng.next_vec2().extend(rng.next_f32()) * 2.0 - 1.0) * 1.15, d),
                        _ => {
                            let o = uniform_sphere(rng.next_vec2()) * 0.7;
                            let tmin = 0.3 * rng.next_f32();
                            Ray { o, d, tmin, tmax: tmin + 1.2 * rng.next_f32() }
                        }
                    }
                })
                .collect();
            let mut got = vec![None; len + 1];
            let mut occ = vec![true; len + 1];
            accel.closest_stream(&rays, accept, &mut got);
            accel.occluded_stream(&rays, accept, &mut occ);
            for (i, r) in rays.iter().enumerate() {
                let what = format!("level {level}, {simd:?}, stream of {len}, ray {i} ({r:?})");
                let single = accel.closest(r.o, r.d, r.tmin, r.tmax, accept);
                assert_eq!(bits(&got[i]), bits(&single), "{what}");
                assert_eq!(occ[i], accel.occluded(r.o, r.d, r.tmin, r.tmax, accept), "{what}: occlusion");
                assert_eq!(occ[i], single.is_some(), "{what}: occlusion against the closest hit");
                (hits, occluded) = (hits + single.is_some() as usize, occluded + occ[i] as usize);
            }
            // Past the rays, nothing is written.
            assert!(got[len].is_none() && occ[len], "level {level}, stream of {len}: wrote past the rays");
            total += len;
        }
        // Interior rays all hit, so at least a third of all; some rays must miss.
        assert!(hits > total / 3 && hits < total, "level {level}: {hits} hits of {total}");
        assert_eq!(hits, occluded);
    }
}

/// Checks that a packet's hits are those of the same rays traced one by one
/// (`closest_coherent`): the same distance bit for bit, and the same triangle and
/// barycentrics, or else (a tie) another triangle that the ray hits at exactly that distance.
/// Returns the hits.
fn check_packet(
    accel: &Accel,
    tris: &[[Vec3; 3]],
    order: &[u32],
    rays: &[(Vec3, Vec3)],
    accept: impl Fn(u32, f32, f32) -> bool + Copy,
    what: &str,
) -> (bool, usize) {
    use relight::accel::{ShearedRay, TriGeom};
    let mut out = [None; relight::accel::PACKET];
    let packet = accel.closest_packet(rays, accept, &mut out);
    let mut hits = 0;
    for (i, (&(o, d), got)) in rays.iter().zip(out).enumerate() {
        let single = accel.closest_coherent(o, d, accept);
        match (got, single) {
            (None, None) => {}
            (Some(g), Some(s)) => {
                assert_eq!(g.t.to_bits(), s.t.to_bits(), "{what}, ray {i} ({o}, {d}): distance");
                if g.tri == s.tri {
                    assert_eq!(
                        (g.uv.x.to_bits(), g.uv.y.to_bits()),
                        (s.uv.x.to_bits(), s.uv.y.to_bits()),
                        "{what}, ray {i}"
                    );
                } else {
                    let sr = ShearedRay::new(o.into(), d.into());
                    let own = TriGeom::new(tris[order[g.tri as usize] as usize]).intersect(&sr, 0.0, f32::INFINITY);
                    assert_eq!(own.map(|h| h.0.to_bits()), Some(g.t.to_bits()), "{what}, ray {i}: not a tie");
                }
                assert!(accept(g.tri, g.uv.x, g.uv.y), "{what}, ray {i}: a rejected triangle");
                hits += 1;
            }
            (g, s) => panic!("{what}, ray {i} ({o}, {d}): packet {g:?}, single {s:?}"),
        }
    }
    (packet, hits)
}

#[test]
fn packets_find_the_hits_single_rays_find() {
    // Packets of camera rays (4 × 2 pixels of a 258 × 258 pinhole image at 40°, jittered, and
    // shorter packets along the right edge), and of an orthographic camera's rays (one
    // direction, origins spread over the packet, which exercises the interval pre-test's
    // origin bounds), against the displaced icosphere with an alpha-like `accept` rejecting
    // every fifth triangle. Each ray must get what it gets alone; packets straddling the
    // image's centre lines, whose rays go both ways along an axis, are traced ray by ray, and
    // the others as packets (so that a packet path that silently never ran fails the test).
    let (tris, _) = icosphere(6);
    let (mut accel, order) = Accel::build(&tris);
    let accept = |t: u32, _: f32, _: f32| !t.is_multiple_of(5);
    let mut rng = Rng::new(31);
    // 258 pixels wide, so that the tiles at 128 straddle the centre lines.
    let n = 258;
    let tan = 20f32.to_radians().tan();
    let (mut together, mut alone, mut hits) = (0, 0, 0);
    for simd in [relight::accel::Simd::Avx, relight::accel::Simd::Sse] {
        if !accel.set_simd(simd) {
            eprintln!("note: this CPU has no AVX; only the one-by-one path is tested");
            continue;
        }
        for ortho in [false, true] {
            for ty in (0..n).step_by(2) {
                for tx in (0..n).step_by(4) {
                    let width = if tx + 4 >= n { 1 + (ty / 2) % 4 } else { 4 };
                    let mut rays = Vec::new();
                    for (dx, dy) in (0..2).flat_map(|dy| (0..width).map(move |dx| (dx, dy))) {
                        let j = rng.next_vec2();
                        let x = ((tx + dx) as f32 + j.x) / n as f32 * 2.0 - 1.0;
                        let y = 1.0 - ((ty + dy) as f32 + j.y) / n as f32 * 2.0;
                        rays.push(if ortho {
                            (Vec3::new(1.3 * x, 1.3 * y, 3.5), Vec3::new(0.05, -0.03, -1.0).normalize())
                        } else {
                            (Vec3::new(0.0, 0.0, 3.5), Vec3::new(x * tan, y * tan, -1.0).normalize())
                        });
                    }
                    let what = format!("{simd:?}, ortho {ortho}, tile ({tx}, {ty})");
                    let (packet, h) = check_packet(&accel, &tris, &order, &rays, accept, &what);
                    hits += h;
                    let straddles = !ortho && (tx == 128 || ty == 128);
                    assert_eq!(packet, simd == relight::accel::Simd::Avx && !straddles, "{what}");
                    if packet {
                        together += 1;
                    } else {
                        alone += 1;
                    }
                }
            }
        }
    }
    eprintln!("{together} packets traced together, {alone} ray by ray, {hits} hits");
    assert!(hits > 50_000, "the test must exercise hits: {hits}");
}
