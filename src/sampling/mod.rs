//! Reusable sampling pieces: counter-based random numbers, warps from [0,1)² to directions,
//! piecewise-constant 1D/2D distributions, alias tables, MIS heuristics and the chi-square
//! goodness-of-fit machinery that tests all of them. Knows nothing of lights or scenes.

pub mod alias;
pub mod chi2;
pub mod distrib;
pub mod rng;
pub mod sobol;
pub mod warp;

/// The power heuristic with β = 2 (Veach 1997, §9.2.4): `w = f² / (f² + g²)`, for pdfs `f`, `g`
/// of one sample each.
#[inline]
pub fn power_heuristic(f: f32, g: f32) -> f32 {
    if f.is_infinite() {
        return 1.0;
    }
    let (f2, g2) = (f * f, g * g);
    if f2 + g2 > 0.0 {
        f2 / (f2 + g2)
    } else {
        0.0
    }
}
