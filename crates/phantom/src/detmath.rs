//! Logarithm and sine/cosine from plain `+ - * /` and bit operations.
//!
//! Why not `f64::ln`/`f64::sin_cos`: those call the platform's libm, whose last-bit rounding differs between
//! systems, and the phantom promises the same bytes on every machine. IEEE-754 basic operations (including
//! `sqrt`, `floor`, `round`) are exact to the last bit everywhere, so functions built only from them are too.
//! Accuracy is about 1e-9, far finer than anything the phantom needs (noise is rounded to whole HU,
//! positions to sub-micrometre), and the short polynomials keep the per-voxel noise cheap.

use std::f64::consts::{LN_2, SQRT_2, TAU};

/// Natural logarithm of a positive, finite, normal `x` (the callers pass uniforms in (0, 1] and positive
/// lengths; a zero, negative or NaN input gives NaN rather than a wrong number).
pub(crate) fn ln(x: f64) -> f64 {
    if !(x.is_normal() && x > 0.0) {
        return f64::NAN;
    }
    // x = m · 2^e with m in [1, 2), then fold m into [√½, √2) so the series below converges fast.
    let bits = x.to_bits();
    let mut exponent = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > SQRT_2 {
        m *= 0.5;
        exponent += 1;
    }
    // ln m = 2·atanh(s) with s = (m − 1)/(m + 1), |s| ≤ 0.172: five odd terms leave under 1e-9.
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series = 2.0 + s2 * (2.0 / 3.0 + s2 * (2.0 / 5.0 + s2 * (2.0 / 7.0 + s2 * (2.0 / 9.0))));
    exponent as f64 * LN_2 + s * series
}

/// `(sin, cos)` of an angle given in turns (1 turn = 360°), for |turns| < 2^50.
pub(crate) fn sin_cos_turns(turns: f64) -> (f64, f64) {
    // Reduce to the nearest quarter turn, leaving |x| ≤ π/4 where short Taylor series are exact enough
    // (the first omitted terms, x^11/11! and x^12/12!, are below 2e-9).
    let quarter = round_half_up(turns * 4.0);
    let x = (turns - quarter as f64 * 0.25) * TAU;
    let x2 = x * x;
    // Coefficients are constant quotients, folded at compile time: no division per call.
    let sin =
        x * (1.0 + x2 * (-1.0 / 6.0 + x2 * (1.0 / 120.0 + x2 * (-1.0 / 5040.0 + x2 * (1.0 / 362_880.0)))));
    let cos = 1.0
        + x2 * (-1.0 / 2.0
            + x2 * (1.0 / 24.0 + x2 * (-1.0 / 720.0 + x2 * (1.0 / 40_320.0 + x2 * (-1.0 / 3_628_800.0)))));
    match quarter.rem_euclid(4) {
        0 => (sin, cos),
        1 => (cos, -sin),
        2 => (-sin, -cos),
        _ => (-cos, sin),
    }
}

/// The nearest integer, halves rounded up, from exact operations only: `f64::round` is a libm call on
/// baseline x86-64, and a slow one.
pub(crate) fn round_half_up(x: f64) -> i64 {
    let whole = x as i64;
    let fraction = x - whole as f64;
    if fraction >= 0.5 {
        whole + 1
    } else if fraction < -0.5 {
        whole - 1
    } else {
        whole
    }
}

/// Cosine of an angle in degrees.
pub(crate) fn cos_deg(degrees: f64) -> f64 {
    sin_cos_turns(degrees / 360.0).1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ln_matches_std_to_rounding() {
        for &x in &[1e-300, 2.328e-10, 0.001, 0.5, 0.7, 1.0, 1.414, 1.42, 2.0, 3.7, 1e10, 1e300] {
            let (ours, std) = (ln(x), x.ln());
            assert!((ours - std).abs() <= 1e-9 * std.abs().max(1.0), "ln({x}) = {ours}, std {std}");
        }
        assert!(ln(0.0).is_nan() && ln(-1.0).is_nan() && ln(f64::NAN).is_nan());
    }

    #[test]
    fn sin_cos_match_std_over_several_turns() {
        for n in -2000..=2000 {
            let turns = n as f64 * 0.00137;
            let (s, c) = sin_cos_turns(turns);
            let (ss, sc) = (turns * TAU).sin_cos();
            assert!((s - ss).abs() < 2e-9 && (c - sc).abs() < 2e-9, "{turns}: {s} {c} vs {ss} {sc}");
        }
        assert!((cos_deg(60.0) - 0.5).abs() < 1e-9);
    }

    #[test]
    fn rounding_is_to_nearest() {
        for (x, r) in [
            (0.0, 0),
            (0.49, 0),
            (0.5, 1),
            (2.51, 3),
            (-0.5, 0),
            (-0.51, -1),
            (-2.7, -3),
            (1e12, 1_000_000_000_000),
        ] {
            assert_eq!(round_half_up(x), r, "{x}");
        }
    }
}
