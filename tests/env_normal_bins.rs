//! The environment distributions per bin of surface normals (`relight render --strategy
//! mis-normal`, the default): chi-square goodness of fit per normal, normalisation of every
//! bin, sample/pdf agreement, positivity wherever there is radiance, unbiasedness of the MIS
//! irradiance estimate, and the variance it saves.

mod common;
use common::{exact_irradiance, shipped_cube, sparse_cube, texel_probs, tiny_sun};
use glam::Vec3;
use relight::image::luminance;
use relight::light::env_bins::{bin_centre, DEFENSIVE, NORMAL_BINS};
use relight::light::{EnvLight, EnvLightOptions, Facing};
use relight::probe::mapping::rotate_y;
use relight::probe::CubeMap;
use relight::sampling::chi2::{chi2_discrete, Chi2Test, SIGNIFICANCE};
use relight::sampling::power_heuristic;
use relight::sampling::rng::Rng;
use relight::sampling::warp::{cosine_hemisphere, orthonormal_basis};

/// Normal bins over the plain power distribution (the positivity tests need it) or, as
/// `relight render` builds them, over the compensated one.
fn binned(cube: &CubeMap, rot: f32, compensated: bool) -> EnvLight {
    EnvLight::new(cube, EnvLightOptions { normal_bins: true, compensated, rotate_y_deg: rot, ..EnvLightOptions::new() })
}

/// Normals to test: the poles, the horizon, and tilted ones.
fn normals() -> Vec<Vec3> {
    vec![Vec3::Y, -Vec3::Y, Vec3::X, Vec3::new(0.3, 0.8, -0.5).normalize(), Vec3::new(-0.6, -0.2, 0.77).normalize()]
}

/// `(normal, mirror direction, lobe weight)`: each normal with the cosine set alone, the lobe
/// set alone around a mirror direction off the normal, and half and half.
fn facings() -> Vec<(Vec3, Vec3, f32)> {
    let mut v = Vec::new();
    for n in normals() {
        let r = (n + Vec3::new(0.3, 0.4, -0.2)).normalize();
        v.extend([(n, r, 0.0), (n, r, 1.0), (n, r, 0.5)]);
    }
    v
}

/// Chi-square of `sampled`'s facing-`fs` samples against `claimed`'s facing-`fc` pdf, on cells
/// of 4 × 4 texels whose expected probabilities are exact sums of texel probabilities. `rot`
/// is the lights' rotation: the cells are those of the cube in the lights' own frame.
fn aligned_chi2(
    sampled: &EnvLight,
    fs: Facing,
    claimed: &EnvLight,
    fc: Facing,
    cube: &CubeMap,
    rot: f32,
    count: usize,
) -> f64 {
    let n = cube.size();
    let g = n / 4;
    let cell = |f: usize, x: usize, y: usize| (f * g + y / 4) * g + x / 4;
    let tp = texel_probs(cube, |d| claimed.pdf_facing(rotate_y(d, rot), fc));
    let mut probs = vec![0.0f64; 6 * g * g];
    for f in 0..6 {
        for y in 0..n {
            for x in 0..n {
                probs[cell(f, x, y)] += tp[(f * n + y) * n + x];
            }
        }
    }
    let mut counts = vec![0u64; probs.len()];
    let mut rng = Rng::new(3);
    for _ in 0..count {
        let s = sampled.sample_facing(fs, rng.next_f32(), rng.next_vec2()).unwrap();
        let (f, x, y) = cube.texel_of(rotate_y(s.dir, -rot));
        counts[cell(f, x, y)] += 1;
    }
    chi2_discrete(&counts, &probs).p_value
}

#[test]
fn chi2_facing_sampler_per_normal() {
    // The forest probe on a spherical-cell grid (quadrature), the one-texel sun on
    // texel-aligned cells (exact), each for normals at the poles, on the horizon and tilted.
    let forest = shipped_cube("forest_256.hdr", 32);
    let sun = tiny_sun(32);
    // 90 tests of a correct sampler, each at the suite's Šidák-corrected level (a p-value
    // scan of the forest cases, 4 seeds × 10 cases at 10⁶ samples, looked uniform: smallest
    // 0.005).
    // Each normal is tested with the cosine set, the lobe set around a mirror direction, and
    // an even mixture of the two.
    let level = SIGNIFICANCE;
    for (rot, comp) in [(0.0, false), (37.0, false), (0.0, true)] {
        let (lf, ls) = (binned(&forest, rot, comp), binned(&sun, rot, comp));
        for (n, r, w) in facings() {
            let f = lf.facing_lobe(n, r, w);
            if rot == 0.0 && !comp {
                // Cells of half a texel: tests the density within texels too. (Not for the
                // compensated light, whose zero texels border positive ones: a sample within
                // rounding of such an edge can be binned by the grid into the zero cell.)
                let mut rng = Rng::new(12);
                let res = Chi2Test::cube(64).run(
                    400_000,
                    7,
                    |u| lf.sample_facing(f, rng.next_f32(), u).map(|s| s.dir),
                    |d| lf.pdf_facing(d, f),
                );
                assert!(res.p_value > level, "forest, normal {n}, lobe {r} × {w}, compensated {comp}: {res:?}");
            } else {
                // Rotated, the texel edges cut such cells and the quadrature misjudges them
                // (p = 0.001 with 24 × 24 points per cell): exact cells in the light's frame,
                // binned by the light's own texel attribution.
                let p = aligned_chi2(&lf, f, &lf, f, &forest, rot, 400_000);
                assert!(p > level, "forest, normal {n}, lobe {r} × {w}, rotation {rot}: p = {p}");
            }
            let f = ls.facing_lobe(n, r, w);
            let p = aligned_chi2(&ls, f, &ls, f, &sun, rot, 400_000);
            assert!(p > level, "tiny sun, normal {n}, lobe {r} × {w}, rotation {rot}, compensated {comp}: p = {p}");
        }
    }
}

#[test]
fn chi2_rejects_another_bins_pdf() {
    // The test can fail: samples for the upward normal, judged by the downward normal's pdf.
    let cube = shipped_cube("forest_256.hdr", 32);
    let light = binned(&cube, 0.0, true);
    let p = aligned_chi2(&light, light.facing(Vec3::Y), &light, light.facing(-Vec3::Y), &cube, 0.0, 100_000);
    assert!(p < 1e-6, "p = {p}");
}

#[test]
fn every_bin_is_normalised_and_positive_wherever_there_is_radiance() {
    // Every one of the NORMAL_BINS distributions of both sets sums to 1 over the texels (exactly, up to f32
    // rounding of the pmf: within 1e-4), on face sizes that the cells divide evenly and that
    // they do not (5 < CELLS, 12 = 8 + 4), and each gives every texel with radiance a positive
    // probability (the defensive share): at least DEFENSIVE × its plain probability. The
    // compensated light is normalised too (its zero texels are BSDF sampling's).
    for (name, cube) in [
        ("forest", shipped_cube("forest_256.hdr", 16)),
        ("tiny sun", tiny_sun(5)),
        ("sparse", sparse_cube(12, 29, 1e-4, 500, 1e3)),
    ] {
        let light = binned(&cube, 0.0, false);
        let comp = binned(&cube, 0.0, true);
        let plain = texel_probs(&cube, |d| light.pdf(d));
        for b in 0..NORMAL_BINS {
            let f = light.facing(bin_centre(b));
            let p = texel_probs(&cube, |d| light.pdf_facing(d, f));
            let total: f64 = p.iter().sum();
            assert!((total - 1.0).abs() < 1e-4, "{name}, bin {b}: Σ p = {total}");
            for (k, (&q, &q0)) in p.iter().zip(&plain).enumerate() {
                let l = luminance(cube.texels()[k]);
                assert_eq!(q0 > 0.0, l > 0.0, "{name}: plain pmf and radiance disagree at texel {k}");
                assert!(q >= 0.999 * DEFENSIVE as f64 * q0, "{name}, bin {b}, texel {k}: {q} < ε × {q0}");
            }
            let f = comp.facing(bin_centre(b));
            let total: f64 = texel_probs(&cube, |d| comp.pdf_facing(d, f)).iter().sum();
            assert!((total - 1.0).abs() < 1e-4, "{name}, compensated, bin {b}: Σ p = {total}");
            // The lobe set's bin (with the normal's cosine bin set to a bin far away).
            for (env, what) in [(&light, "plain"), (&comp, "compensated")] {
                let f = env.facing_lobe(-bin_centre(b), bin_centre(b), 1.0);
                let p = texel_probs(&cube, |d| env.pdf_facing(d, f));
                let total: f64 = p.iter().sum();
                assert!((total - 1.0).abs() < 1e-4, "{name}, {what}, lobe bin {b}: Σ p = {total}");
                if what == "plain" {
                    for (k, (&q, &q0)) in p.iter().zip(&plain).enumerate() {
                        assert!(q >= 0.999 * DEFENSIVE as f64 * q0, "{name}, lobe bin {b}, texel {k}: {q} < ε × {q0}");
                    }
                }
            }
        }
    }
}

#[test]
fn sampled_pdf_equals_pdf_of_the_direction() {
    for (cube, rot, comp) in [(shipped_cube("city_512.hdr", 64), 0.0, true), (tiny_sun(16), 37.0, false)] {
        let light = binned(&cube, rot, comp);
        let mut rng = Rng::new(11);
        for (n, r, w) in facings() {
            let f = light.facing_lobe(n, r, w);
            for _ in 0..20_000 {
                let s = light.sample_facing(f, rng.next_f32(), rng.next_vec2()).unwrap();
                let p = light.pdf_facing(s.dir, f);
                assert!((p - s.pdf).abs() <= 1e-4 * s.pdf, "pdf {p} vs sampled {}", s.pdf);
                assert_eq!(light.radiance(s.dir), s.radiance);
                assert_eq!(light.radiance_pdf_facing(s.dir, f), (s.radiance, p));
            }
        }
    }
    // Without normal bins every facing is the plain distribution.
    let plain = EnvLight::new(&tiny_sun(16), EnvLightOptions::new());
    assert_eq!(plain.facing(Vec3::Y), Facing::ANY);
}

#[test]
fn mis_irradiance_is_unbiased_and_less_noisy_per_normal() {
    // Irradiance E = ∫ L max(0, n·ω) dω by MIS of cosine sampling and environment sampling (one
    // sample each, power heuristic), as `World::li` combines them, with the plain, the
    // compensated and the compensated per-normal distributions (the last two as `mis-comp` and
    // `mis-normal`): all within 4 standard errors of the exact value, and the per-normal one
    // with the lowest variance on every normal.
    let cube = shipped_cube("forest_256.hdr", 32);
    let plain = EnvLight::new(&cube, EnvLightOptions::new());
    let comp = EnvLight::new(&cube, EnvLightOptions { compensated: true, ..EnvLightOptions::new() });
    let light = binned(&cube, 0.0, true);
    let mut total = [0.0f64; 3];
    for nrm in normals() {
        let exact = exact_irradiance(&cube, nrm);
        let (t, b) = orthonormal_basis(nrm);
        let mut vars = [0.0f64; 3];
        let runs = [(&plain, Facing::ANY), (&comp, Facing::ANY), (&light, light.facing(nrm))];
        for (k, (env, f)) in runs.into_iter().enumerate() {
            let mut rng = Rng::new(5);
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            let count = 100_000;
            for _ in 0..count {
                let mut v = 0.0f64;
                let w = cosine_hemisphere(rng.next_vec2());
                let d = t * w.x + b * w.y + nrm * w.z;
                let p_bsdf = w.z / std::f32::consts::PI;
                if p_bsdf > 0.0 {
                    let wt = power_heuristic(p_bsdf, env.pdf_facing(d, f));
                    v += (luminance(env.radiance(d)) * w.z * wt / p_bsdf) as f64;
                }
                if let Some(e) = env.sample_facing(f, rng.next_f32(), rng.next_vec2()) {
                    let c = e.dir.dot(nrm);
                    if c > 0.0 {
                        let wt = power_heuristic(e.pdf, c / std::f32::consts::PI);
                        v += (luminance(e.radiance) * c * wt / e.pdf) as f64;
                    }
                }
                s += v;
                s2 += v * v;
            }
            let mean = s / count as f64;
            let var = s2 / count as f64 - mean * mean;
            let se = (var / count as f64).sqrt();
            assert!((mean - exact).abs() < 4.0 * se, "normal {nrm}, run {k}: {mean} vs exact {exact} (se {se})");
            vars[k] = var / (exact * exact);
        }
        eprintln!(
            "normal {nrm}: relative variance plain {:.4}, compensated {:.4}, per-normal {:.4}",
            vars[0], vars[1], vars[2]
        );
        // Never worse than compensation alone: under the downward normal nothing the
        // compensated light samples is above the horizon, so the bin falls back to the light's
        // own distribution and the estimate is the same (the same numbers give the same
        // samples). Each variance from 100,000 samples is good to a few per cent.
        assert!(vars[2] <= 1.02 * vars[1], "normal {nrm}: {vars:?}");
        for k in 0..3 {
            total[k] += vars[k];
        }
    }
    eprintln!("over the normals: {total:?}");
    // Summed over the five normals: measured 3.5× lower than compensation alone (seed 5, with
    // independent numbers); the bound 2× fails only if the binning stops paying.
    assert!(total[1] > 2.0 * total[2], "{total:?}");
}
