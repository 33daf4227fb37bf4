//! `atan2` and `asinh` at half the cost of the standard library's, for the inner loop.
//!
//! A fog sample takes about twenty angles (the equiangular set-ups, the densities of the
//! direction mixture) and a line light two inverse hyperbolic sines per segment; on the
//! scene with three lights in fog glibc's `atan2` alone was a tenth of the render's time
//! (perf, docs/PERFORMANCE.md). glibc's `atan2` is correctly rounded, which costs a slow
//! path's guard on every call; std's `asinh` goes through `hypot`. These keep within one
//! and two units in the last place of them (the tests check it over 1e6 random inputs
//! spanning 80 binary orders of magnitude, and the special values) at about half the time:
//!
//! - [`atan2`]: one `atan` of the ratio of the smaller to the larger magnitude (at most 1,
//!   so the ratio's rounding moves the angle by at most half an ulp of it), then the
//!   octant by `pi/2 - a` and the half-plane by `pi - a`, whose results lie in `[pi/4, pi]`
//!   where those subtractions are exact to an ulp. Infinite inputs go to the standard
//!   library (their ratio is NaN).
//! - [`asinh`]: `ln_1p(a + a^2 / (1 + sqrt(1 + a^2)))` for `a = |x| < 1e150` (the
//!   `sqrt(1 + a^2) - 1` written without cancellation, so small `x` keep their digits),
//!   `ln(a) + ln 2` beyond, where `a^2` would overflow.

use std::f64::consts::{FRAC_PI_2, LN_2, PI};

/// The angle of the point (x, y) from the positive x axis, in [-pi, pi]: `y.atan2(x)`
/// within one ulp, with the same signed zeros and the same NaN.
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    let (ay, ax) = (y.abs(), x.abs());
    if ay.is_infinite() || ax.is_infinite() {
        return y.atan2(x);
    }
    let a = if ay <= ax {
        if ax == 0.0 { 0.0 } else { (ay / ax).atan() }
    } else {
        // Also NaN: neither comparison holds, and NaN propagates.
        FRAC_PI_2 - (ax / ay).atan()
    };
    let a = if x.is_sign_negative() { PI - a } else { a };
    a.copysign(y)
}

/// The inverse hyperbolic sine, `x.asinh()` within two ulps.
#[inline]
pub fn asinh(x: f64) -> f64 {
    let a = x.abs();
    let r = if a < 1e150 {
        (a + a * a / (1.0 + (1.0 + a * a).sqrt())).ln_1p()
    } else {
        a.ln() + LN_2
    };
    r.copysign(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rng::SampleRng;

    fn ulps(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / (b.abs().max(f64::MIN_POSITIVE) * f64::EPSILON)
        }
    }

    /// A number of either sign spread over 2^-40 .. 2^40.
    fn spread(r: &mut SampleRng) -> f64 {
        (r.f64() - 0.5) * (r.f64() * 80.0 - 40.0).exp2()
    }

    #[test]
    fn atan2_is_within_an_ulp_of_std() {
        let mut r = SampleRng::new(1, 2, 3);
        let mut worst = 0.0f64;
        for _ in 0..1_000_000 {
            let (y, x) = (spread(&mut r), spread(&mut r));
            worst = worst.max(ulps(atan2(y, x), y.atan2(x)));
        }
        assert!(worst <= 1.0, "{worst} ulps");
        assert!(worst > 0.0, "not a copy of std");
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e-310,
            -1e-310,
            f64::INFINITY,
            -f64::INFINITY,
        ];
        for &y in &special {
            for &x in &special {
                let (a, b) = (atan2(y, x), y.atan2(x));
                assert!(
                    a.to_bits() == b.to_bits() || ulps(a, b) <= 1.0,
                    "({y}, {x}): {a} vs {b}"
                );
            }
            assert!(atan2(y, f64::NAN).is_nan() && atan2(f64::NAN, y).is_nan());
        }
    }

    #[test]
    fn asinh_is_within_two_ulps_of_std() {
        let mut r = SampleRng::new(4, 5, 6);
        let mut worst = 0.0f64;
        for _ in 0..1_000_000 {
            let x = spread(&mut r);
            worst = worst.max(ulps(asinh(x), x.asinh()));
        }
        for x in [1e149, 1e151, 1e300, -1e300, f64::MAX, 1e-300, -1e-310] {
            worst = worst.max(ulps(asinh(x), x.asinh()));
        }
        assert!(worst <= 2.0, "{worst} ulps");
        assert!(worst > 0.0, "not a copy of std");
        assert_eq!(asinh(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(asinh(-0.0).to_bits(), (-0.0f64).to_bits());
        assert_eq!(asinh(f64::INFINITY), f64::INFINITY);
        assert_eq!(asinh(-f64::INFINITY), -f64::INFINITY);
        assert!(asinh(f64::NAN).is_nan());
    }
}
