//! The envelope density `density * exp(-falloff * (y - base_height))` of a
//! medium in closed form: its value, its optical depth (from
//! [`crate::analytic::fog`]) and the inversion of the optical depth that
//! free-flight sampling needs. `falloff = 0` is the uniform medium: one code
//! path serves both.
//!
//! | key (`[medium]`) | type | unit | default | range |
//! |---|---|---|---|---|
//! | `density` | float | 1/m | 0.1 | >= 0 |
//! | `falloff` | float | 1/m | 0 | any (0 = uniform) |
//! | `base_height` | float | m | 0 | any |
//!
//! ```toml
//! [medium]
//! density = 0.1      # sigma_t at base_height
//! falloff = 0.3      # 1/m: sigma_t halves every ln(2)/0.3 = 2.3 m of height
//! base_height = 0.0
//! ```
//!
//! As in `analytic::fog`, paths are in arc length `s` (metres) from height
//! `y_start` along a unit direction of y component `dir_y`; `k(s) = falloff *
//! (y(s) - base_height)` is the exponent, so the density is `density *
//! exp(-k)` and `dk/ds = falloff * dir_y` (positive: the density thins along
//! the path, and the path may escape).

pub use crate::analytic::fog::optical_depth_exponential as optical_depth;

/// The largest extinction coefficient a finite height gets, 1/m. Far below `base_height`
/// a steep falloff would overflow to infinity (`1e4 * exp(1e3 * 1e4)`), and infinity makes
/// NaN of every product with a transmittance of 0 and every majorant ratio; at 1e100 per
/// metre the medium is as opaque as infinity over any length above 1e-97 m.
pub const SIGMA_MAX: f64 = 1e100;

/// The envelope density at height `y`, 1/m (at most [`SIGMA_MAX`] at a finite height; the
/// limit, 0 or infinity, at an infinite one).
pub fn envelope(density: f64, falloff: f64, base_height: f64, y: f64) -> f64 {
    if falloff == 0.0 {
        density
    } else {
        let e = density * (-falloff * (y - base_height)).exp();
        if y.is_finite() { e.min(SIGMA_MAX) } else { e }
    }
}

/// `psi(z) = -ln(1 - z) / z` for `z < 1`, `psi(0) = 1`: the inversion's counterpart of `phi`.
fn psi(z: f64) -> f64 {
    if z == 0.0 { 1.0 } else { -(-z).ln_1p() / z }
}

/// The arc length `s >= 0` at which the envelope's optical depth from `y_start` reaches `tau`, or `None` if it never
/// does (the density thins along the path and `tau >= tau(inf)`, or the density is 0).
///
/// With `A = density * exp(-k_start)` the density at the start and `r = tau / A`,
/// `tau(s) = A * (1 - exp(-dk s)) / dk` inverts to `s = -ln(1 - dk r) / dk = r * psi(dk r)`: no division by `dk`,
/// exact as `dk -> 0` (uniform or horizontal) and for either sign of `dk`. When `r` overflows (a nearly empty start
/// on a descending path) the logarithm is expanded as `ln(dk r)`.
pub fn invert_optical_depth(
    density: f64,
    falloff: f64,
    base_height: f64,
    y_start: f64,
    dir_y: f64,
    tau: f64,
) -> Option<f64> {
    debug_assert!(tau >= 0.0);
    if tau == 0.0 {
        return Some(0.0);
    }
    if density <= 0.0 {
        return None;
    }
    let k_start = if falloff == 0.0 {
        0.0
    } else {
        falloff * (y_start - base_height)
    };
    let dk = falloff * dir_y;
    // r = tau / A, the distance at the start density
    let r = tau / density * k_start.exp();
    if dk == 0.0 {
        return r.is_finite().then_some(r);
    }
    let z = dk * r;
    if dk > 0.0 {
        // Thinning: escapes when dk r >= 1, i.e. tau >= tau(inf) = A / dk
        return (z < 1.0).then(|| r * psi(z));
    }
    if z.is_finite() {
        Some(r * psi(z))
    } else {
        // ln(1 + |dk| r) ~ ln|dk| + ln(tau) - ln(density) + k_start
        let w = -dk;
        Some((w.ln() + tau.ln() - density.ln() + k_start) / w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inversion_round_trips() {
        let (a, y0) = (0.2, 1.0);
        for &b in &[0.0, 1e-8, 0.3, -0.3, 5.0] {
            for &dir_y in &[0.0, 1e-12, -1e-12, 1e-5, -1e-5, 0.4, -0.4, 1.0, -1.0] {
                for &y_start in &[-30.0, 1.0, 12.0] {
                    for &s in &[1e-6, 0.3, 2.0, 40.0] {
                        let tau = optical_depth(a, b, y0, y_start, dir_y, s);
                        // Skip where tau saturates (a thinning path far past its dense part): s is ill-conditioned
                        if !(tau > 1e-300 && tau < 1e300) || b * dir_y * s > 15.0 {
                            continue;
                        }
                        let back = invert_optical_depth(a, b, y0, y_start, dir_y, tau)
                            .unwrap_or_else(|| panic!("no inverse b={b} dir_y={dir_y} s={s}"));
                        assert!(
                            (back - s).abs() <= 1e-9 * s,
                            "b={b} dir_y={dir_y} y={y_start} s={s}: got {back}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn escape_and_extremes() {
        let (a, b, y0) = (0.2, 0.5, 0.0);
        // A rising ray's total optical depth is a / (b dir_y): below it an inverse exists, above it none
        let total = optical_depth(a, b, y0, 0.0, 0.5, f64::INFINITY);
        assert!(invert_optical_depth(a, b, y0, 0.0, 0.5, total * (1.0 - 1e-9)).is_some());
        assert!(invert_optical_depth(a, b, y0, 0.0, 0.5, total * 1.000_001).is_none());
        assert!(invert_optical_depth(0.0, b, y0, 0.0, 0.5, 0.1).is_none());
        assert_eq!(invert_optical_depth(a, b, y0, 0.0, 0.5, 0.0), Some(0.0));
        // From 2000 m above the base (density e^-1000, r overflows) descending: finite and right
        let y_start = 2000.0;
        let s = invert_optical_depth(a, b, y0, y_start, -1.0, 1.0).unwrap();
        let back = optical_depth(a, b, y0, y_start, -1.0, s);
        assert!(
            s.is_finite() && (back - 1.0).abs() < 1e-9,
            "s={s} tau={back}"
        );
    }

    #[test]
    fn envelope_values() {
        assert_eq!(envelope(0.3, 0.0, 5.0, 1e300), 0.3);
        // Overflow is capped at finite heights, not at infinite ones.
        assert_eq!(envelope(1e4, 1e3, 1e4, 0.0), SIGMA_MAX);
        assert_eq!(envelope(1e4, 1e3, 0.0, f64::NEG_INFINITY), f64::INFINITY);
        assert!((envelope(0.3, 0.5, 1.0, 3.0) - 0.3 * (-1.0f64).exp()).abs() < 1e-16);
    }
}
