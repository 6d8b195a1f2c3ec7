//! Environment importance sampling: chi-square goodness of fit, normalisation,
//! sample/pdf agreement, unbiasedness and variance, degenerate probes.

mod common;
use common::{exact_irradiance, shipped_cube, sparse_cube, texel_probs, tiny_sun};
use glam::{Vec2, Vec3};
use relight::image::luminance;
use relight::light::{EnvLight, EnvLightOptions};
use relight::probe::CubeMap;
use relight::sampling::chi2::{chi2_discrete, Chi2Test, SIGNIFICANCE};
use relight::sampling::power_heuristic;
use relight::sampling::rng::Rng;
use relight::sampling::warp::{cosine_hemisphere, uniform_sphere, UNIFORM_SPHERE_PDF};

fn cube_fn(n: usize, f: impl Fn(Vec3) -> Vec3 + Sync) -> CubeMap {
    let c0 = CubeMap::constant(n, Vec3::ZERO);
    CubeMap::from_fn(n, |face, x, y| f(c0.texel_dir(face, x, y)))
}

fn opts(alias: bool, compensated: bool) -> EnvLightOptions {
    EnvLightOptions { alias, compensated, ..EnvLightOptions::new() }
}

/// Chi-square on a grid aligned with the cube's texels (4×4 texels per cell), where the
/// expected probability of each cell is the exact sum of its texels' pmf: no quadrature, so
/// even a one-texel sun is tested exactly.
fn aligned_chi2(sampled: &EnvLight, claimed: &EnvLight, cube: &CubeMap, n_samples: usize, seed: u64) -> f64 {
    let n = cube.size();
    let g = n / 4;
    let cell = |d: Vec3| {
        let (f, x, y) = cube.texel_of(d);
        (f * g + y / 4) * g + x / 4
    };
    // The texels' probabilities (exact: see `texel_probs`), summed over each cell.
    let tp = texel_probs(cube, |d| claimed.pdf(d));
    let mut probs = vec![0.0f64; 6 * g * g];
    for f in 0..6 {
        for y in 0..n {
            for x in 0..n {
                probs[(f * g + y / 4) * g + x / 4] += tp[(f * n + y) * n + x];
            }
        }
    }
    let mut counts = vec![0u64; probs.len()];
    let mut rng = Rng::new(seed);
    for _ in 0..n_samples {
        let s = sampled.sample(rng.next_vec2()).unwrap();
        counts[cell(s.dir)] += 1;
    }
    chi2_discrete(&counts, &probs).p_value
}

#[test]
fn chi2_env_sampler_on_a_real_probe() {
    // forest_256.hdr: a real capture (CC0), shipped. Spherical grid, pdf integrated by quadrature.
    let cube = shipped_cube("forest_256.hdr", 32);
    for alias in [false, true] {
        let light = EnvLight::new(&cube, opts(alias, false));
        // Cube-face cells, 2×2 per texel: texel edges fall on cell edges.
        let r = Chi2Test::cube(64).run(1_000_000, 7, |u| light.sample(u).map(|s| s.dir), |d| light.pdf(d));
        assert!(r.p_value > SIGNIFICANCE, "alias={alias}: {r:?}");
    }
}

#[test]
fn chi2_env_sampler_on_sunny_probes() {
    // A real sunny probe and a synthetic one-texel sun, on texel-aligned grids.
    for (name, cube) in [("city_512.hdr", shipped_cube("city_512.hdr", 64)), ("tiny sun", tiny_sun(64))] {
        for alias in [false, true] {
            let light = EnvLight::new(&cube, opts(alias, false));
            let p = aligned_chi2(&light, &light, &cube, 1_000_000, 3);
            assert!(p > SIGNIFICANCE, "{name} alias={alias}: p = {p}");
        }
    }
}

#[test]
fn chi2_env_sampler_within_texels() {
    // Within a texel the pdf follows the cube Jacobian (1 + a² + b²)^{3/2}; a constant probe at a
    // coarse size makes that the whole pdf, tested on cells 8×8 times finer than the texels.
    let cube = CubeMap::constant(4, Vec3::ONE);
    let light = EnvLight::new(&cube, opts(false, false));
    let r = Chi2Test::cube(32).run(1_000_000, 5, |u| light.sample(u).map(|s| s.dir), |d| light.pdf(d));
    assert!(r.p_value > SIGNIFICANCE, "{r:?}");
    // And the same test rejects a sampler that ignores the Jacobian (uniform in the sphere).
    let r = Chi2Test::cube(32).run(1_000_000, 5, |u| light.sample(u).map(|s| s.dir), |_| UNIFORM_SPHERE_PDF);
    assert!(r.p_value < 1e-6, "the within-texel test cannot fail: {r:?}");
}

#[test]
fn chi2_rejects_a_wrong_env_pdf() {
    // A test that cannot fail is a defect: sample the sunny probe but claim the pdf of the
    // compensated distribution.
    let cube = tiny_sun(32);
    let plain = EnvLight::new(&cube, opts(false, false));
    let wrong = EnvLight::new(&cube, opts(false, true));
    assert!(aligned_chi2(&plain, &wrong, &cube, 200_000, 1) < 1e-6);
}

#[test]
fn pdf_integrates_to_one() {
    // Quadrature on cube-face cells (64 midpoints per texel edge-aligned cell; the pdf is smooth
    // inside each), for a real probe, a constant one and the one-texel sun, plain and
    // compensated, CDF and alias: within 0.1% (measured: within 1e-6).
    for (name, cube) in [
        ("forest", shipped_cube("forest_256.hdr", 32)),
        ("constant", CubeMap::constant(8, Vec3::ONE)),
        ("tiny sun", tiny_sun(32)),
    ] {
        for compensated in [false, true] {
            for alias in [false, true] {
                let light = EnvLight::new(&cube, opts(alias, compensated));
                let total: f64 = Chi2Test::cube(cube.size()).expected_probs(&|d| light.pdf(d)).iter().sum();
                assert!((total - 1.0).abs() < 1e-3, "{name} compensated={compensated} alias={alias}: ∫p dω = {total}");
            }
        }
    }
    // A θ/φ quadrature (independent of the cube parameterisation) agrees to 1%: it converges
    // slowly across the pdf's texel-edge jumps, which is why the tests above use face cells.
    let light = EnvLight::new(&shipped_cube("forest_256.hdr", 32), opts(false, false));
    let total: f64 = Chi2Test::new(512, 1024).quadrature(2).expected_probs(&|d| light.pdf(d)).iter().sum();
    assert!((total - 1.0).abs() < 1e-2, "θ/φ quadrature: {total}");
}

#[test]
fn sampled_pdf_equals_pdf_of_the_direction() {
    for (cube, rot) in [(shipped_cube("city_512.hdr", 64), 0.0), (tiny_sun(16), 37.0)] {
        for alias in [false, true] {
            for compensated in [false, true] {
                let light = EnvLight::new(&cube, EnvLightOptions { rotate_y_deg: rot, ..opts(alias, compensated) });
                let mut rng = Rng::new(11);
                for _ in 0..100_000 {
                    let s = light.sample(rng.next_vec2()).unwrap();
                    let p = light.pdf(s.dir);
                    assert!((p - s.pdf).abs() <= 1e-4 * s.pdf, "pdf {p} vs sampled {}", s.pdf);
                    assert_eq!(light.radiance(s.dir), s.radiance);
                }
            }
        }
    }
}

/// ∫ luminance(L) dω exactly: the sum over texels.
fn exact_lum_power(cube: &CubeMap) -> f64 {
    let n = cube.size();
    cube.texels()
        .iter()
        .enumerate()
        .map(|(i, t)| luminance(*t) as f64 * cube.texel_solid_angle(i % n, (i / n) % n) as f64)
        .sum()
}

#[test]
fn importance_sampled_power_is_unbiased_and_far_less_noisy() {
    let cube = shipped_cube("city_512.hdr", 64);
    let light = EnvLight::new(&cube, opts(false, false));
    let exact = exact_lum_power(&cube);
    let n = 200_000;
    let (mut s_is, mut s2_is, mut s_u, mut s2_u) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut rng = Rng::new(21);
    for _ in 0..n {
        let s = light.sample(rng.next_vec2()).unwrap();
        let v = luminance(s.radiance) as f64 / s.pdf as f64;
        s_is += v;
        s2_is += v * v;
        let d = uniform_sphere(rng.next_vec2());
        let w = luminance(light.radiance(d)) as f64 / UNIFORM_SPHERE_PDF as f64;
        s_u += w;
        s2_u += w * w;
    }
    let nf = n as f64;
    let (m_is, var_is) = (s_is / nf, s2_is / nf - (s_is / nf).powi(2));
    let (m_u, var_u) = (s_u / nf, s2_u / nf - (s_u / nf).powi(2));
    let se_is = (var_is / nf).sqrt();
    let se_u = (var_u / nf).sqrt();
    assert!((m_is - exact).abs() < 3.0 * se_is.max(1e-9 * exact), "IS mean {m_is} vs exact {exact} (se {se_is})");
    assert!((m_u - exact).abs() < 3.0 * se_u, "uniform mean {m_u} vs exact {exact} (se {se_u})");
    let ratio = var_u / var_is;
    eprintln!("city_512: variance uniform / importance = {ratio:.3e}");
    assert!(ratio > 100.0, "variance ratio {ratio}");
}

#[test]
fn mis_compensation_stays_unbiased_and_is_measured() {
    // Irradiance on an upward surface, E = ∫ L cos⁺θ dω, by MIS of cosine-hemisphere and
    // environment sampling (power heuristic, one sample each), with plain and compensated
    // environment distributions. Both must agree with the exact value within 4 standard errors,
    // and the compensated one must have the lower variance.
    let cube = shipped_cube("city_512.hdr", 32);
    let exact = exact_irradiance(&cube, Vec3::Y);
    let mut vars = Vec::new();
    for compensated in [false, true] {
        let light = EnvLight::new(&cube, opts(false, compensated));
        let mut rng = Rng::new(5);
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        let count = 200_000;
        for _ in 0..count {
            let mut v = 0.0f64;
            // Cosine sample (local +Z is world +Y).
            let w = cosine_hemisphere(rng.next_vec2());
            let d = Vec3::new(w.x, w.z, -w.y);
            let p_bsdf = d.y.max(0.0) / std::f32::consts::PI;
            if p_bsdf > 0.0 {
                let wt = power_heuristic(p_bsdf, light.pdf(d));
                v += (luminance(light.radiance(d)) * d.y * wt / p_bsdf) as f64;
            }
            if let Some(e) = light.sample(rng.next_vec2()) {
                if e.dir.y > 0.0 {
                    let pb = e.dir.y / std::f32::consts::PI;
                    let wt = power_heuristic(e.pdf, pb);
                    v += (luminance(e.radiance) * e.dir.y * wt / e.pdf) as f64;
                }
            }
            s += v;
            s2 += v * v;
        }
        let mean = s / count as f64;
        let var = s2 / count as f64 - mean * mean;
        let se = (var / count as f64).sqrt();
        assert!((mean - exact).abs() < 4.0 * se, "compensated={compensated}: {mean} vs exact {exact} (se {se})");
        vars.push(var);
    }
    let ratio = vars[0] / vars[1];
    eprintln!("city_512 upward irradiance, MIS variance plain / compensated = {ratio:.3}");
    // `relight render` uses the compensated distribution by default because of this: 4.4 here
    // (seed 5); each variance estimate from 200,000 samples is good to a few per cent, so the
    // bound of 2 fails only if compensation stops paying.
    assert!(ratio > 2.0, "compensation should reduce the MIS variance: plain / compensated = {ratio}");
}

#[test]
fn degenerate_probes() {
    // All black: no light, no division by zero.
    let black = EnvLight::new(&CubeMap::constant(8, Vec3::ZERO), opts(false, false));
    assert!(black.is_black());
    assert!(black.sample(Vec2::new(0.3, 0.6)).is_none());
    assert_eq!(black.pdf(Vec3::Y), 0.0);
    assert_eq!(black.power(), Vec3::ZERO);
    for alias in [false, true] {
        // A single hot texel: every sample lands in it.
        let mut t = vec![Vec3::ZERO; 6 * 8 * 8];
        t[3 * 64 + 5 * 8 + 2] = Vec3::new(1.0, 2.0, 3.0);
        let cube = CubeMap::new(8, t);
        let light = EnvLight::new(&cube, opts(alias, false));
        let mut rng = Rng::new(2);
        for _ in 0..10_000 {
            let s = light.sample(rng.next_vec2()).unwrap();
            assert_eq!(cube.texel_of(s.dir), (3, 2, 5));
            assert!(s.pdf.is_finite() && s.pdf > 0.0);
        }
        // NaN, infinite and negative texels are treated as black, never sampled.
        let mut t = vec![Vec3::ONE; 6 * 8 * 8];
        t[0] = Vec3::splat(f32::NAN);
        t[1] = Vec3::new(f32::INFINITY, f32::NEG_INFINITY, f32::NAN);
        t[2] = Vec3::splat(-5.0);
        let cube = CubeMap::new(8, t);
        let light = EnvLight::new(&cube, opts(alias, false));
        assert!(light.power().is_finite());
        for _ in 0..50_000 {
            let s = light.sample(rng.next_vec2()).unwrap();
            let (f, x, y) = cube.texel_of(s.dir);
            assert!(!(f == 0 && y == 0 && x < 3), "sampled a bad texel");
            assert!(s.radiance.is_finite());
        }
        // Compensated weights of a constant probe are all zero: falls back to the plain ones.
        let c = EnvLight::new(&CubeMap::constant(4, Vec3::ONE), opts(alias, true));
        assert!(c.sample(Vec2::new(0.5, 0.5)).is_some());
    }
}

#[test]
fn rotation_and_intensity_apply_without_rebuilding() {
    let cube = tiny_sun(16);
    let mut light = EnvLight::new(&cube, opts(false, false));
    let d = Vec3::new(0.3, 0.5, -0.8).normalize();
    let (l0, p0) = (light.radiance(d), light.pdf(d));
    light.set_transform(90.0, 2.0);
    // Rotating the environment by +90° moves what was at d to R_y(90°) d.
    let rd = relight::probe::mapping::rotate_y(d, 90.0);
    assert_eq!(light.radiance(rd), 2.0 * l0);
    assert!((light.pdf(rd) - p0).abs() < 1e-4 * p0);
    assert!((light.power() - 2.0 * EnvLight::new(&cube, opts(false, false)).power()).length() < 1e-3);
    let _ = cube_fn(2, |d| d);
}

#[test]
fn distribution_is_positive_wherever_radiance_is() {
    // The light looks up the radiance it samples (piecewise-constant texels), so every
    // direction with positive radiance has a positive pdf: checked on a real probe with a wide
    // dynamic range and on a probe of mostly black texels with a few dim ones.
    for cube in [shipped_cube("city_512.hdr", 64), sparse_cube(16, 37, 1e-6, 100, 1e4)] {
        for alias in [false, true] {
            let light = EnvLight::new(&cube, opts(alias, false));
            let mut rng = Rng::new(3);
            for _ in 0..200_000 {
                let d = uniform_sphere(rng.next_vec2());
                if light.radiance(d).max_element() > 0.0 {
                    assert!(light.pdf(d) > 0.0, "radiance {} but pdf 0 at {d}", light.radiance(d));
                }
            }
        }
    }
}
