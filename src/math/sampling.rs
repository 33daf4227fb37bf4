//! Warps from uniforms to directions and distances, each with its pdf.
//!
//! Conventions: directions are unit `Vec3`; solid-angle pdfs are per steradian; the local
//! frame has its normal on +z.

use std::f32::consts::{FRAC_1_PI, PI};

use glam::Vec3;

/// Uniform on the unit sphere; pdf 1 / (4 pi).
#[inline]
pub fn uniform_sphere(u: [f32; 2]) -> Vec3 {
    let z = 1.0 - 2.0 * u[0];
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Cosine-weighted on the +z hemisphere (local frame); pdf cos(theta) / pi.
#[inline]
pub fn cosine_hemisphere(u: [f32; 2]) -> Vec3 {
    let r = u[0].sqrt();
    let phi = 2.0 * PI * u[1];
    let z = (1.0 - u[0]).max(0.0).sqrt();
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// The pdf of [`cosine_hemisphere`] for a direction with this cosine to the normal.
#[inline]
pub fn cosine_hemisphere_pdf(cos_theta: f32) -> f32 {
    cos_theta.max(0.0) * FRAC_1_PI
}

/// A direction around +z with pdf (n + 1) / (2 pi) cos^n(alpha), alpha the angle to +z
/// (the Phong lobe's sampling density).
#[inline]
pub fn phong_lobe(u: [f32; 2], n: f32) -> Vec3 {
    let cos_a = u[0].powf(1.0 / (n + 1.0));
    let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
    let phi = 2.0 * PI * u[1];
    Vec3::new(sin_a * phi.cos(), sin_a * phi.sin(), cos_a)
}

/// The pdf of [`phong_lobe`] at a direction whose cosine to the lobe axis is `cos_a`.
#[inline]
pub fn phong_lobe_pdf(cos_a: f32, n: f32) -> f32 {
    if cos_a <= 0.0 {
        0.0
    } else {
        (n + 1.0) * 0.5 * FRAC_1_PI * cos_a.powf(n)
    }
}

/// A distance s in [s0, s1] along a line with pdf proportional to 1 / (h^2 + (s - delta)^2):
/// the inverse-square density seen from a point at perpendicular distance `h` from the line,
/// whose foot is at `delta` (Kulla and Fajardo 2012, "equiangular"). Returns (s, pdf).
///
/// When `h` is so small that the angles degenerate (the point is on the line), it falls back
/// to the uniform density 1 / (s1 - s0), so the pdf is always finite and positive on the
/// interval and no estimator divides by zero.
#[inline]
pub fn inverse_square(h: f64, delta: f64, s0: f64, s1: f64, u: f64) -> (f64, f64) {
    debug_assert!(s1 >= s0);
    let len = s1 - s0;
    if let Some((theta_a, theta_b)) = inverse_square_angles(h, delta, s0, s1) {
        let theta = theta_a + u * (theta_b - theta_a);
        let s = (delta + h * theta.tan()).clamp(s0, s1);
        (s, inverse_square_pdf_with(h, delta, theta_b - theta_a, s))
    } else {
        (s0 + u * len, 1.0 / len)
    }
}

/// The pdf of [`inverse_square`] at s (the same fallback rule).
#[inline]
pub fn inverse_square_pdf(h: f64, delta: f64, s0: f64, s1: f64, s: f64) -> f64 {
    match inverse_square_angles(h, delta, s0, s1) {
        Some((a, b)) => inverse_square_pdf_with(h, delta, b - a, s),
        None => 1.0 / (s1 - s0),
    }
}

#[inline]
fn inverse_square_pdf_with(h: f64, delta: f64, dtheta: f64, s: f64) -> f64 {
    h / (dtheta * (h * h + (s - delta) * (s - delta)))
}

/// The angles subtended by the interval's ends, or None where the inverse-square density
/// is numerically degenerate (h tiny relative to the interval's distances).
#[inline]
fn inverse_square_angles(h: f64, delta: f64, s0: f64, s1: f64) -> Option<(f64, f64)> {
    let scale = (s0 - delta).abs().max((s1 - delta).abs()).max(s1 - s0);
    if !(h > 1e-7 * scale) || !(s1 > s0) {
        return None;
    }
    let a = ((s0 - delta) / h).atan();
    let b = ((s1 - delta) / h).atan();
    (b - a > 1e-12).then_some((a, b))
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::math::frame::Frame;
    use crate::math::rng::SampleRng;

    /// The chi-square critical value for `dof` degrees of freedom at about p = 1e-5
    /// (Wilson-Hilferty approximation, z = 4.26).
    pub fn chi2_critical(dof: usize) -> f64 {
        let k = dof as f64;
        let z = 4.26;
        k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
    }

    /// Pearson's statistic of observed counts against expected counts (bins with expected
    /// count below 5 are pooled).
    pub fn chi2(observed: &[f64], expected: &[f64]) -> (f64, usize) {
        let (mut stat, mut dof) = (0.0, 0usize);
        let (mut po, mut pe) = (0.0, 0.0);
        for (o, e) in observed.iter().zip(expected) {
            po += o;
            pe += e;
            if pe >= 5.0 {
                stat += (po - pe) * (po - pe) / pe;
                dof += 1;
                po = 0.0;
                pe = 0.0;
            }
        }
        if pe > 0.0 {
            stat += (po - pe) * (po - pe) / pe;
            dof += 1;
        }
        (stat, dof.saturating_sub(1).max(1))
    }

    /// Integrates f over [a, b] with composite Simpson on n (even) panels.
    pub fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for i in 1..n {
            s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    /// A histogram over (cos theta, phi) of a direction sampler against its pdf.
    fn check_direction_sampler(sample: impl Fn([f32; 2]) -> Vec3, pdf: impl Fn(Vec3) -> f64) {
        let (nt, np, n) = (24usize, 24usize, 400_000usize);
        let mut obs = vec![0.0; nt * np];
        let mut r = SampleRng::new(42, 0, 0);
        for _ in 0..n {
            let w = sample(r.f32x2());
            assert!((w.length() - 1.0).abs() < 1e-4);
            let ct = ((w.z + 1.0) * 0.5 * nt as f32).clamp(0.0, nt as f32 - 1.0) as usize;
            let phi = w.y.atan2(w.x).rem_euclid(2.0 * PI);
            let cp = (phi / (2.0 * PI) * np as f32).clamp(0.0, np as f32 - 1.0) as usize;
            obs[ct * np + cp] += 1.0;
        }
        let mut exp = vec![0.0; nt * np];
        let mut total = 0.0;
        for i in 0..nt {
            for j in 0..np {
                // Integrate the pdf over the cell in (z, phi): d omega = dz dphi.
                let (z0, z1) = (
                    -1.0 + 2.0 * i as f64 / nt as f64,
                    -1.0 + 2.0 * (i + 1) as f64 / nt as f64,
                );
                let (p0, p1) = (
                    2.0 * std::f64::consts::PI * j as f64 / np as f64,
                    2.0 * std::f64::consts::PI * (j + 1) as f64 / np as f64,
                );
                let m = simpson(
                    |z| {
                        simpson(
                            |phi| {
                                let r = (1.0 - z * z).max(0.0).sqrt();
                                pdf(Vec3::new(
                                    (r * phi.cos()) as f32,
                                    (r * phi.sin()) as f32,
                                    z as f32,
                                ))
                            },
                            p0,
                            p1,
                            8,
                        )
                    },
                    z0,
                    z1,
                    8,
                );
                exp[i * np + j] = m * n as f64;
                total += m;
            }
        }
        assert!((total - 1.0).abs() < 2e-3, "pdf integrates to {total}");
        let (stat, dof) = chi2(&obs, &exp);
        assert!(
            stat < chi2_critical(dof),
            "chi2 {stat} with {dof} dof (critical {})",
            chi2_critical(dof)
        );
    }

    #[test]
    fn uniform_sphere_matches_its_pdf() {
        check_direction_sampler(uniform_sphere, |_| 1.0 / (4.0 * std::f64::consts::PI));
    }

    #[test]
    fn cosine_hemisphere_matches_its_pdf() {
        check_direction_sampler(cosine_hemisphere, |w| cosine_hemisphere_pdf(w.z) as f64);
    }

    #[test]
    fn phong_lobe_matches_its_pdf_around_a_tilted_axis() {
        let axis = Vec3::new(0.3, -0.5, 0.8).normalize();
        let f = Frame::from_z(axis);
        for n in [1.0f32, 8.0, 40.0] {
            check_direction_sampler(
                |u| f.to_world(phong_lobe(u, n)),
                |w| phong_lobe_pdf(w.dot(axis), n) as f64,
            );
        }
    }

    #[test]
    fn inverse_square_pdf_integrates_to_one_and_matches_its_histogram() {
        for (h, delta, s0, s1) in [
            (0.5, 0.3, 0.0, 2.0),
            (0.01, 1.0, 0.0, 2.0),
            (3.0, -5.0, 0.0, 1.0),
            (1e-12, 0.5, 0.0, 1.0),
        ] {
            let total = simpson(|s| inverse_square_pdf(h, delta, s0, s1, s), s0, s1, 20_000);
            assert!((total - 1.0).abs() < 1e-3, "integral {total} for h {h}");
            let bins = 40;
            let n = 200_000;
            let mut obs = vec![0.0; bins];
            let mut r = SampleRng::new(1, 2, 3);
            for _ in 0..n {
                let (s, pdf) = inverse_square(h, delta, s0, s1, r.f64());
                assert!(pdf.is_finite() && pdf > 0.0);
                assert!((pdf - inverse_square_pdf(h, delta, s0, s1, s)).abs() <= 1e-9 * pdf);
                let b =
                    (((s - s0) / (s1 - s0)) * bins as f64).clamp(0.0, bins as f64 - 1.0) as usize;
                obs[b] += 1.0;
            }
            let exp: Vec<f64> = (0..bins)
                .map(|b| {
                    let a = s0 + (s1 - s0) * b as f64 / bins as f64;
                    let c = s0 + (s1 - s0) * (b + 1) as f64 / bins as f64;
                    simpson(|s| inverse_square_pdf(h, delta, s0, s1, s), a, c, 200) * n as f64
                })
                .collect();
            let (stat, dof) = chi2(&obs, &exp);
            assert!(
                stat < chi2_critical(dof),
                "chi2 {stat} ({dof} dof) for h {h}"
            );
        }
    }
}
