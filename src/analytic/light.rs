//! Closed forms of lights on surfaces, shared by the raster model and the tests.
//!
//! | function | what it gives |
//! |---|---|
//! | [`closest_point_on_segment`] | the point of [a, b] nearest to p: where the closest-point line light sits |
//! | [`clip_segment_above_plane`] | the part of [a, b] on the side n points to of the plane through p |
//! | [`segment_irradiance_unclipped`] | the integral of cos / r^2 over [a, b] (m^-1), when all of it is above the plane |
//! | [`segment_irradiance`] | the same after clipping at the tangent plane: the irradiance per unit intensity per metre |
//!
//! An isotropic segment of intensity I' per metre (W/sr/m) gives a surface point p with unit
//! normal n the irradiance E = I' * integral over [a, b] of n.(q - p) / |q - p|^3 dq. With
//! L0 = a - p, L1 = b - p and l = |b - a|, when the whole segment is above the tangent plane,
//!
//! E = I' * l * (n.L0 / |L0| + n.L1 / |L1|) / (|L0| |L1| + L0.L1).
//!
//! The denominator |L0||L1| (1 + cos g), g the angle between L0 and L1, cancels when p lies
//! close to the segment between its ends (g near pi); there it is evaluated as
//! |L0 x L1|^2 / (|L0||L1| - L0.L1), which is the same number without the cancellation.
//!
//! A segment that dips below the tangent plane must be clipped first: the formula
//! integrates n.(q - p) with its sign, so a part below the plane would subtract light.

use glam::DVec3;

/// The point of the segment [a, b] closest to p (a when a == b).
#[inline]
pub fn closest_point_on_segment(p: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    let ab = b - a;
    let len2 = ab.length_squared();
    if !(len2 > 0.0) {
        return a;
    }
    let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
    a + ab * t
}

/// The part of [a, b] with n.(q - p) >= 0, or None when the whole segment is below the
/// plane through p with normal n (or touches it only). The order of the ends is kept.
#[inline]
pub fn clip_segment_above_plane(p: DVec3, n: DVec3, a: DVec3, b: DVec3) -> Option<(DVec3, DVec3)> {
    let (h0, h1) = (n.dot(a - p), n.dot(b - p));
    match (h0 > 0.0, h1 > 0.0) {
        (true, true) => Some((a, b)),
        (false, false) => None,
        // One end below: cut where the height along the segment crosses zero.
        (true, false) => Some((a, a + (b - a) * (h0 / (h0 - h1)))),
        (false, true) => Some((a + (b - a) * (h0 / (h0 - h1)), b)),
    }
}

/// The integral of n.(q - p) / |q - p|^3 over q in [a, b] (per metre, m^-1), valid when the
/// whole segment is on the side of the tangent plane n points to. Zero for a degenerate
/// configuration (p on the segment).
#[inline]
pub fn segment_irradiance_unclipped(p: DVec3, n: DVec3, a: DVec3, b: DVec3) -> f64 {
    let (l0, l1) = (a - p, b - p);
    let (r0, r1) = (l0.length(), l1.length());
    let l = (b - a).length();
    if !(r0 > 0.0 && r1 > 0.0 && l > 0.0) {
        return 0.0;
    }
    // |L0||L1| + L0.L1, without cancellation when L0 and L1 point apart.
    let dot = l0.dot(l1);
    let denom = if dot >= 0.0 {
        r0 * r1 + dot
    } else {
        l0.cross(l1).length_squared() / (r0 * r1 - dot)
    };
    if !(denom > 0.0) {
        return 0.0;
    }
    l * (n.dot(l0) / r0 + n.dot(l1) / r1) / denom
}

/// The integral of max(0, n.(q - p)) / |q - p|^3 over q in [a, b] (m^-1): clip at the
/// tangent plane, then [`segment_irradiance_unclipped`]. Times the intensity per metre
/// (W/sr/m) it is the unshadowed irradiance at p (W/m^2).
#[inline]
pub fn segment_irradiance(p: DVec3, n: DVec3, a: DVec3, b: DVec3) -> f64 {
    match clip_segment_above_plane(p, n, a, b) {
        Some((a, b)) => segment_irradiance_unclipped(p, n, a, b),
        None => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Composite Simpson's rule with n (even) intervals.
    fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for i in 1..n {
            s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    /// The irradiance integral by quadrature over the segment, clipping inside the integrand.
    fn quadrature(p: DVec3, n: DVec3, a: DVec3, b: DVec3) -> f64 {
        let l = (b - a).length();
        simpson(
            |s| {
                let v = a + (b - a) * (s / l) - p;
                n.dot(v).max(0.0) / v.length().powi(3)
            },
            0.0,
            l,
            200_000,
        )
    }

    #[test]
    fn closest_point_is_the_clamped_projection() {
        let (a, b) = (DVec3::new(-1.0, 2.0, 0.0), DVec3::new(1.0, 2.0, 0.0));
        let c = |p| closest_point_on_segment(p, a, b);
        assert_eq!(c(DVec3::new(0.25, 0.0, 3.0)), DVec3::new(0.25, 2.0, 0.0));
        assert_eq!(c(DVec3::new(-5.0, 0.0, 0.0)), a);
        assert_eq!(c(DVec3::new(7.0, 9.0, -1.0)), b);
        assert_eq!(closest_point_on_segment(DVec3::ONE, a, a), a);
        // The closest point is no farther than any other point of the segment.
        let p = DVec3::new(0.3, -0.7, 0.4);
        let q = c(p);
        for i in 0..=100 {
            let s = a + (b - a) * (i as f64 / 100.0);
            assert!((q - p).length() <= (s - p).length() + 1e-12);
        }
    }

    #[test]
    fn clipping_keeps_the_part_above_the_plane() {
        let (p, n) = (DVec3::ZERO, DVec3::Y);
        let (a, b) = (DVec3::new(-1.0, -1.0, 0.0), DVec3::new(1.0, 3.0, 0.0));
        let (c0, c1) = clip_segment_above_plane(p, n, a, b).unwrap();
        assert!((c0 - DVec3::new(-0.5, 0.0, 0.0)).length() < 1e-15);
        assert_eq!(c1, b);
        let (d0, d1) = clip_segment_above_plane(p, n, b, a).unwrap();
        assert_eq!(d0, b);
        assert!((d1 - DVec3::new(-0.5, 0.0, 0.0)).length() < 1e-15);
        assert!(clip_segment_above_plane(p, n, -b, a).is_none());
        assert_eq!(clip_segment_above_plane(p, n, -a, b), Some((-a, b)));
    }

    #[test]
    fn segment_irradiance_matches_quadrature_at_hand_picked_points() {
        let cases = [
            // Parallel to the surface, right above p.
            (
                DVec3::ZERO,
                DVec3::Y,
                DVec3::new(-1.0, 1.0, 0.0),
                DVec3::new(1.0, 1.0, 0.0),
            ),
            // Oblique, off to the side, tilted normal.
            (
                DVec3::new(0.3, 0.0, -0.2),
                DVec3::new(0.2, 1.0, 0.1).normalize(),
                DVec3::new(-1.5, 0.6, 0.2),
                DVec3::new(1.0, 0.9, -0.8),
            ),
            // Crossing the tangent plane: clipping matters.
            (
                DVec3::ZERO,
                DVec3::Y,
                DVec3::new(-2.0, -1.0, 0.5),
                DVec3::new(1.0, 2.0, 0.5),
            ),
            // Very close to the segment between its ends (the cancelling case).
            (
                DVec3::ZERO,
                DVec3::Y,
                DVec3::new(-1.0, 1e-3, 0.0),
                DVec3::new(1.0, 1e-3, 0.0),
            ),
        ];
        for (i, (p, n, a, b)) in cases.into_iter().enumerate() {
            let e = segment_irradiance(p, n, a, b);
            let q = quadrature(p, n, a, b);
            assert!((e - q).abs() <= 1e-6 * q, "case {i}: {e} vs quadrature {q}");
        }
    }

    #[test]
    fn segment_irradiance_is_zero_below_the_plane_and_symmetric_in_the_ends() {
        let (p, n) = (DVec3::ZERO, DVec3::Y);
        let (a, b) = (DVec3::new(-1.0, -0.5, 0.0), DVec3::new(2.0, -0.1, 1.0));
        assert_eq!(segment_irradiance(p, n, a, b), 0.0);
        let (a, b) = (DVec3::new(-1.0, 0.5, 0.3), DVec3::new(2.0, 1.5, 1.0));
        let (e0, e1) = (
            segment_irradiance(p, n, a, b),
            segment_irradiance(p, n, b, a),
        );
        assert!((e0 - e1).abs() <= 1e-15 * e0);
    }

    #[test]
    fn right_under_a_parallel_segment_the_closed_form_is_one_over_h_sqrt_h2_plus_l2_over_4() {
        // Segment of length l at height h centred over p: integral = l / (h sqrt(h^2 + l^2/4)).
        for (h, l) in [(0.1, 2.0), (1.0, 2.0), (10.0, 0.5)] {
            let e = segment_irradiance(
                DVec3::ZERO,
                DVec3::Y,
                DVec3::new(-0.5 * l, h, 0.0),
                DVec3::new(0.5 * l, h, 0.0),
            );
            let want = l / (h * (h * h + 0.25 * l * l).sqrt());
            assert!(
                (e - want).abs() <= 1e-13 * want,
                "h {h} l {l}: {e} vs {want}"
            );
        }
    }
}
