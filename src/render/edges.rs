//! Pixels whose footprint holds an edge, where camera samples beat paths.
//!
//! A pixel's estimate has two sources of noise: where in the pixel the camera ray lands (its
//! first hit's coverage of silhouettes, texture detail, the background), and the light the
//! path from that hit finds. Splitting ([`crate::integrator::World::li`]: several paths per
//! camera ray) cuts only the second. For `n` camera samples of `k` paths, a camera-stage cost
//! `c`, a path cost `b`, and per-sample variances `V_c` (camera) and `V_p` (paths), the
//! error × time is `(V_c + V_p / k)(c + k·b)`, least at `k* = √(c·V_p / (b·V_c))`: many paths
//! where the first hit is the same all over the pixel (`V_c ≈ 0`), one where it is not. (This
//! is the splitting trade-off of Arnold's camera vs. per-hit sample counts; the formula is the
//! usual optimal-allocation argument, e.g. Veach's thesis §2.6 or Bolin and Meyer 1998.)
//!
//! The mask is found before any sample is taken, from one deterministic ray through each pixel
//! corner: a pixel is an edge pixel when the first hits at its four corners differ (one misses,
//! another material, a normal turned by more than [`NORMAL_COS`], a depth jump over
//! [`DEPTH_JUMP`], a colour change over [`COLOR_CHANGE`], or, on a surface of mostly glossy
//! lobes, mirror directions further apart than [`LOBE_FOOTPRINT`] times its GGX α). The last
//! rule is for polished metals and clear glass: the paths from such a hit leave within
//! about `2α` of one direction, so they see the same thing and `V_p` is small, while what the
//! pixel reflects changes across it as fast as the mirror direction does (a curved mirror
//! shrinks the whole environment into a few pixels), which is camera noise `V_c` that only
//! camera samples cut. A pixel that sees only the
//! background is not one: its camera rays have no paths to split, and the probe varies little
//! across a pixel (on the refs scenes the background holds under 1/20 of the error at one
//! sample per pixel). The mask depends on the scene, the camera
//! and the resolution only, not on any sample, so each pixel's estimator stays the unbiased
//! mean of its samples, whichever count it takes: only where the work goes changes. An edge
//! thinner than a pixel can slip between the corners; such a pixel is then just split like the
//! others.

use crate::integrator::{Appearance, World};
use crate::scene::CameraRays;
use glam::Vec2;
use rayon::prelude::*;
use std::f32::consts::PI;

/// Corners whose shading normals have a smaller cosine than this are on two sides of a crease
/// (about 26°). A smooth sphere filling a 256-pixel image turns its normal by ~1.5° per pixel
/// away from its silhouette, so curvature alone does not make edges.
pub const NORMAL_COS: f32 = 0.9;

/// Corners whose hit distances differ by more than this fraction of the nearer one are across
/// an occlusion boundary.
pub const DEPTH_JUMP: f32 = 0.1;

/// Corners whose colours (base colour plus emission) differ in some channel by more than this
/// fraction of the larger one are across a texture or material edge.
pub const COLOR_CHANGE: f32 = 0.1;

/// Corners on a surface of mostly glossy lobes (metallic or transmission above ½; GGX α, at
/// least [`ALPHA_FLOOR`]) whose mirror
/// directions are more than `LOBE_FOOTPRINT · α` radians apart reflect different things: the
/// lobe, about `2α` wide, covers less than half of what the pixel's corners reflect. On the
/// demo at 1 spp (polished copper, α = 0.0025, and brushed steel, α = 0.0625): its pixels'
/// relMSE, each clipped at 100, 0.0653 → 0.0577 over 32 seeds, the copper sphere's upper half
/// 2.8× less, for 3% more edge pixels; 2, 4 and 8 gave the same within 1%. DamagedHelmet at 1
/// spp: relMSE 0.0506 → 0.0349 (32 seeds, paired) for 9% more time (`docs/design.md`, "Edge
/// pixels").
pub const LOBE_FOOTPRINT: f32 = 4.0;

/// The smallest α the mirror rule uses: a flat mirror's corners reflect directions about one
/// pixel apart (0.16° at 256 pixels over 40°), which, like the background seen directly, is not
/// an edge; `LOBE_FOOTPRINT · ALPHA_FLOOR` is 0.23°.
pub const ALPHA_FLOOR: f32 = 1e-3;

/// True when corners `a` and `b` of one pixel see different things (see the module's rules):
/// one misses and the other hits, or they hit different materials, or the same material
/// across a crease, a depth jump or a colour change, or a glossy-only surface whose mirror
/// directions are further apart than its lobe.
pub fn differ(a: &Appearance, b: &Appearance) -> bool {
    if a.material != b.material {
        return true;
    }
    if a.material == u32::MAX {
        return false;
    }
    let dc = (a.color - b.color).abs().max_element();
    let alpha = a.lobe_alpha.max(b.lobe_alpha);
    let mirrors_apart =
        alpha.is_finite() && a.mirror.dot(b.mirror) < (LOBE_FOOTPRINT * alpha.max(ALPHA_FLOOR)).min(PI).cos();
    mirrors_apart
        || a.n.dot(b.n) < NORMAL_COS
        || (a.t - b.t).abs() > DEPTH_JUMP * a.t.min(b.t)
        || dc > COLOR_CHANGE * a.color.max(b.color).max_element() + 1e-4
}

/// Whether a pixel whose corners see `c` is an edge pixel: two of them [`differ`] (a corner
/// that misses differs from one that hits).
pub fn pixel_is_edge(c: &[Appearance; 4]) -> bool {
    (0..4).any(|i| (i + 1..4).any(|j| differ(&c[i], &c[j])))
}

/// Which pixels of a `width × height` image hold an edge.
#[derive(Clone, Debug, PartialEq)]
pub struct EdgeMask {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    edge: Vec<bool>,
}

impl EdgeMask {
    /// Marks the pixels whose four corners [`differ`], tracing one ray per corner where it
    /// matters: first every other corner (the corners of 2×2-pixel blocks), then the five
    /// other corners of each block whose own corners differ. A block whose corners all see the
    /// same surface, or all the background, is taken as smooth inside, so a feature thinner
    /// than two pixels that touches none of its corners is left to splitting. About a quarter
    /// of a ray per pixel where the image is smooth. Block rows in parallel; the result does
    /// not depend on the thread count.
    pub fn find(world: &World, camera: &CameraRays, width: usize, height: usize) -> EdgeMask {
        let corner = |x: usize, y: usize| -> Appearance {
            let (o, d) = camera.ray(Vec2::new(x as f32 / width as f32, y as f32 / height as f32));
            world.appearance(o, d)
        };
        let (bw, bh) = (width.div_ceil(2), height.div_ceil(2));
        let coarse: Vec<Vec<Appearance>> = (0..=bh)
            .into_par_iter()
            .map(|j| (0..=bw).map(|i| corner((2 * i).min(width), (2 * j).min(height))).collect())
            .collect();
        let block_rows: Vec<Vec<bool>> = (0..bh)
            .into_par_iter()
            .map(|j| {
                let (y0, y1) = (2 * j, (2 * j + 2).min(height));
                let mut rows = vec![false; width * (y1 - y0)];
                for i in 0..bw {
                    let (x0, x1) = (2 * i, (2 * i + 2).min(width));
                    let c = [coarse[j][i], coarse[j][i + 1], coarse[j + 1][i], coarse[j + 1][i + 1]];
                    if !pixel_is_edge(&c) {
                        continue;
                    }
                    // The block's corner grid, (x1 - x0 + 1) × (y1 - y0 + 1), its own corners
                    // reused.
                    let mut g = [[c[0]; 3]; 3];
                    for (b, y) in (y0..=y1).enumerate() {
                        for (a, x) in (x0..=x1).enumerate() {
                            g[b][a] = if (x == x0 || x == x1) && (y == y0 || y == y1) {
                                c[usize::from(y == y1) * 2 + usize::from(x == x1)]
                            } else {
                                corner(x, y)
                            };
                        }
                    }
                    for y in y0..y1 {
                        for x in x0..x1 {
                            let (a, b) = (x - x0, y - y0);
                            rows[b * width + x] = pixel_is_edge(&[g[b][a], g[b][a + 1], g[b + 1][a], g[b + 1][a + 1]]);
                        }
                    }
                }
                rows
            })
            .collect();
        EdgeMask { width, height, edge: block_rows.concat() }
    }

    /// A mask with no edge pixel (every pixel split alike).
    pub fn none(width: usize, height: usize) -> EdgeMask {
        EdgeMask { width, height, edge: vec![false; width * height] }
    }

    /// Whether pixel (x, y) holds an edge.
    #[inline]
    pub fn is_edge(&self, x: usize, y: usize) -> bool {
        self.edge[y * self.width + x]
    }

    /// The number of edge pixels.
    pub fn count(&self) -> usize {
        self.edge.iter().filter(|&&e| e).count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn each_rule_tells_corners_apart_and_nothing_else_does() {
        let a = Appearance {
            material: 2,
            t: 3.0,
            n: Vec3::Y,
            color: Vec3::new(0.5, 0.4, 0.3),
            mirror: Vec3::Y,
            lobe_alpha: f32::INFINITY,
        };
        let miss = Appearance::MISS;
        assert!(!differ(&a, &a) && !differ(&miss, &miss));
        // Just inside each threshold: the same surface.
        let tilt = |c: f32| Vec3::new((1.0 - c * c).sqrt(), c, 0.0);
        let near = [
            Appearance { n: tilt(NORMAL_COS + 0.01), ..a },
            Appearance { t: 3.0 * (1.0 + DEPTH_JUMP * 0.9), ..a },
            Appearance { color: Vec3::new(0.5 * (1.0 - COLOR_CHANGE * 0.9), 0.4, 0.3), ..a },
        ];
        // Just across: different.
        let far = [
            Appearance { material: 3, ..a },
            miss,
            Appearance { n: tilt(NORMAL_COS - 0.01), ..a },
            Appearance { t: 3.0 * (1.0 + DEPTH_JUMP * 1.1), ..a },
            Appearance { color: Vec3::new(0.5 * (1.0 - COLOR_CHANGE * 1.1), 0.4, 0.3), ..a },
            Appearance { color: Vec3::new(0.5, 0.4, 0.3 + 0.06), ..a },
        ];
        for b in near {
            assert!(!differ(&a, &b) && !differ(&b, &a), "{b:?}");
        }
        for b in far {
            assert!(differ(&a, &b) && differ(&b, &a), "{b:?}");
        }
        // The mirror rule: on a glossy-only surface, mirror directions just inside and just
        // across `LOBE_FOOTPRINT · α` (α floored at ALPHA_FLOOR); with a diffuse lobe
        // (infinite α) any mirror directions are the same surface.
        let turned = |g: &Appearance, angle: f32| Appearance { mirror: Vec3::new(angle.sin(), angle.cos(), 0.0), ..*g };
        for alpha in [0.0, ALPHA_FLOOR, 0.01, 0.2] {
            let g = Appearance { lobe_alpha: alpha, ..a };
            let limit = LOBE_FOOTPRINT * alpha.max(ALPHA_FLOOR);
            for (angle, apart) in [(0.9 * limit, false), (1.1 * limit, true)] {
                let b = turned(&g, angle);
                assert_eq!((differ(&g, &b), differ(&b, &g)), (apart, apart), "α {alpha}, {angle} rad");
            }
        }
        assert!(!differ(&a, &turned(&a, 1.0)));
        // A pixel is an edge pixel when any two corners differ; the background alone is not.
        assert!(!pixel_is_edge(&[a, near[0], near[1], a]));
        assert!(pixel_is_edge(&[a, a, a, far[2]]));
        assert!(pixel_is_edge(&[a, a, miss, miss]));
        assert!(!pixel_is_edge(&[miss, miss, miss, miss]));
    }
}
