//! Warps from uniforms to directions and distances, each with its pdf.
//!
//! Conventions: directions are unit `Vec3`; solid-angle pdfs are per steradian; the local
//! frame has its normal on +z.

use std::f32::consts::{FRAC_1_PI, PI};

use crate::math::elementary::atan2;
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

/// The GGX (Trowbridge-Reitz) distribution of normals, isotropic, for a unit half vector in
/// the local frame: D = alpha^2 / (pi (cos^2 (alpha^2 - 1) + 1)^2) for h.z > 0, else 0. The
/// denominator is written as sin^2 + alpha^2 cos^2 with sin^2 = h.x^2 + h.y^2, which keeps
/// its precision in f32 at the peak of a narrow lobe (where 1 - cos^2 cancels).
#[inline]
pub fn ggx_d(h: Vec3, alpha: f32) -> f32 {
    if h.z <= 0.0 {
        return 0.0;
    }
    let a2 = alpha * alpha;
    let denom = h.x * h.x + h.y * h.y + a2 * h.z * h.z;
    a2 / (PI * denom * denom)
}

/// The Smith masking function of GGX for a direction whose cosine to the normal is
/// `cos` > 0: G1 = 2 cos / (cos + sqrt(alpha^2 + (1 - alpha^2) cos^2)).
#[inline]
pub fn ggx_g1(cos: f32, alpha: f32) -> f32 {
    let a2 = alpha * alpha;
    2.0 * cos / (cos + (a2 + (1.0 - a2) * cos * cos).sqrt())
}

/// A half vector from the GGX distribution of normals visible from `wo` (local frame,
/// wo.z > 0): Heitz 2018, "Sampling the GGX Distribution of Visible Normals" (JCGT 7(4)).
/// Its pdf is [`ggx_vndf_pdf`].
#[inline]
pub fn ggx_vndf(wo: Vec3, alpha: f32, u: [f32; 2]) -> Vec3 {
    // The view direction in the hemisphere configuration (alpha = 1).
    let vh = Vec3::new(alpha * wo.x, alpha * wo.y, wo.z).normalize();
    // An orthonormal basis around it (T1 = +x when vh is the normal).
    let lensq = vh.x * vh.x + vh.y * vh.y;
    let t1 = if lensq > 0.0 {
        Vec3::new(-vh.y, vh.x, 0.0) / lensq.sqrt()
    } else {
        Vec3::X
    };
    let t2 = vh.cross(t1);
    // A point on the projected disk, its lower half squeezed by the visible fraction.
    let r = u[0].sqrt();
    let phi = 2.0 * PI * u[1];
    let p1 = r * phi.cos();
    let p2 = r * phi.sin();
    let s = 0.5 * (1.0 + vh.z);
    let p2 = (1.0 - s) * (1.0 - p1 * p1).max(0.0).sqrt() + s * p2;
    // Reprojected onto the hemisphere, then back to the ellipsoid configuration.
    let nh = t1 * p1 + t2 * p2 + vh * (1.0 - p1 * p1 - p2 * p2).max(0.0).sqrt();
    Vec3::new(alpha * nh.x, alpha * nh.y, nh.z.max(0.0)).normalize()
}

/// The pdf of [`ggx_vndf`] per steradian of half vectors: D_wo(h) = G1(wo) max(0, wo.h)
/// D(h) / wo.z.
#[inline]
pub fn ggx_vndf_pdf(wo: Vec3, h: Vec3, alpha: f32) -> f32 {
    if wo.z <= 0.0 {
        return 0.0;
    }
    ggx_g1(wo.z, alpha) * wo.dot(h).max(0.0) * ggx_d(h, alpha) / wo.z
}

/// A half vector from the GGX distribution of normals itself, pdf D(h) h.z
/// ([`ggx_ndf_pdf`]): the classic sampler (Walter et al. 2007) that VNDF sampling improves on,
/// kept for the benchmark.
#[inline]
pub fn ggx_ndf(alpha: f32, u: [f32; 2]) -> Vec3 {
    // tan^2 theta = alpha^2 u / (1 - u), so cos^2 = (1 - u) / (1 - u + alpha^2 u).
    // Both from their own quotients: 1 - cos^2 would cancel for narrow lobes.
    let a2 = alpha * alpha;
    let q = 1.0 - u[0] + a2 * u[0];
    let cos_t = ((1.0 - u[0]) / q).clamp(0.0, 1.0).sqrt();
    let sin_t = (a2 * u[0] / q).clamp(0.0, 1.0).sqrt();
    let phi = 2.0 * PI * u[1];
    Vec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t)
}

/// The pdf of [`ggx_ndf`] per steradian of half vectors.
#[inline]
pub fn ggx_ndf_pdf(h: Vec3, alpha: f32) -> f32 {
    ggx_d(h, alpha) * h.z.max(0.0)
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
    if let Some(span) = inverse_square_span(h, delta, s0, s1) {
        // theta = theta_0 + u span; with a = s0 - delta and tan_u = tan(u span),
        // s - s0 = h (tan theta - tan theta_0) = (h^2 + a^2) tan_u / (h - a tan_u), whose
        // denominator stays positive while theta < pi / 2.
        let tan_u = (u * span).tan();
        let a = s0 - delta;
        let s = (s0 + (h * h + a * a) * tan_u / (h - a * tan_u)).clamp(s0, s1);
        (s, inverse_square_pdf_with(h, delta, span, s))
    } else {
        (s0 + u * len, 1.0 / len)
    }
}

/// The pdf of [`inverse_square`] at s (the same fallback rule).
#[inline]
pub fn inverse_square_pdf(h: f64, delta: f64, s0: f64, s1: f64, s: f64) -> f64 {
    match inverse_square_span(h, delta, s0, s1) {
        Some(span) => inverse_square_pdf_with(h, delta, span, s),
        None => 1.0 / (s1 - s0),
    }
}

#[inline]
fn inverse_square_pdf_with(h: f64, delta: f64, dtheta: f64, s: f64) -> f64 {
    h / (dtheta * (h * h + (s - delta) * (s - delta)))
}

/// The angle the interval subtends, theta_1 - theta_0 in (0, pi), as one atan2 (tan of the
/// difference: h (s1 - s0) / (h^2 + (s0 - delta)(s1 - delta))), or None where the
/// inverse-square density is numerically degenerate (h tiny relative to the interval's
/// distances).
#[inline]
fn inverse_square_span(h: f64, delta: f64, s0: f64, s1: f64) -> Option<f64> {
    let (a, b) = (s0 - delta, s1 - delta);
    let scale = a.abs().max(b.abs()).max(s1 - s0);
    if !(h > 1e-7 * scale) || !(s1 > s0) {
        return None;
    }
    let span = atan2(h * (s1 - s0), h * h + a * b);
    (span > 1e-12).then_some(span)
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

    /// Simpson's rule on an n x n grid of panels over the rectangle [a, b] x [c, d].
    pub fn simpson2(f: &impl Fn(f64, f64) -> f64, [a, b, c, d]: [f64; 4], n: usize) -> f64 {
        simpson(|x| simpson(|y| f(x, y), c, d, n), a, b, n)
    }

    /// The integral of f over a rectangle, adaptive: a cell is split in four until Simpson's
    /// rule on it and on its quarters agree within 15 eps (Richardson), at most `depth`
    /// times. It resolves the jumps that a pdf has at the horizon.
    pub fn adaptive2(f: &impl Fn(f64, f64) -> f64, r: [f64; 4], eps: f64, depth: u32) -> f64 {
        fn go(f: &impl Fn(f64, f64) -> f64, r: [f64; 4], whole: f64, eps: f64, depth: u32) -> f64 {
            let [a, b, c, d] = r;
            let (mx, my) = ((a + b) * 0.5, (c + d) * 0.5);
            let quarters = [
                [a, mx, c, my],
                [mx, b, c, my],
                [a, mx, my, d],
                [mx, b, my, d],
            ];
            let parts = quarters.map(|q| simpson2(f, q, 2));
            let sum: f64 = parts.iter().sum();
            if depth == 0 || (sum - whole).abs() <= 15.0 * eps {
                return sum + (sum - whole) / 15.0;
            }
            quarters
                .iter()
                .zip(parts)
                .map(|(q, p)| go(f, *q, p, eps / 4.0, depth - 1))
                .sum()
        }
        go(f, r, simpson2(f, r, 2), eps, depth)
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

    /// A chi-square test of a direction sampler that may fail (None: the sample is lost, as
    /// a BSDF sample below the surface is) against its pdf, on bins about `axis`: theta
    /// edges spaced as ln(1 + theta / beta) (fine near the axis for a lobe of angular size
    /// beta), 24 bins in phi, and one bin for the failures, expected n (1 - integral of the
    /// pdf). The pdf is integrated over each cell adaptively ([`adaptive2`]) in the warped
    /// variable. `label` names the case in the failure message.
    pub fn chi2_lobe(
        label: &str,
        axis: Vec3,
        beta: f64,
        n: usize,
        mut sample: impl FnMut(&mut SampleRng) -> Option<Vec3>,
        pdf: impl Fn(Vec3) -> f64,
    ) {
        let (nt, np) = (32usize, 24usize);
        let frame = Frame::from_z(axis);
        let span = (1.0 + std::f64::consts::PI / beta).ln();
        let theta_of = |w: f64| beta * ((w * span).exp() - 1.0);
        let dtheta_dw = |w: f64| beta * span * (w * span).exp();
        let mut obs = vec![0.0; nt * np + 1];
        let mut r = SampleRng::new(4242, 7, 1);
        for _ in 0..n {
            let Some(wd) = sample(&mut r) else {
                obs[nt * np] += 1.0;
                continue;
            };
            assert!((wd.length() - 1.0).abs() < 1e-3, "{wd}");
            let l = frame.to_local(wd).as_dvec3();
            // Not acos(z): near the axis z = 1 - theta^2 / 2 has lost theta to rounding.
            let theta = l.x.hypot(l.y).atan2(l.z);
            let w = (1.0 + theta / beta).ln() / span;
            let ti = ((w * nt as f64) as usize).min(nt - 1);
            let phi = l.y.atan2(l.x).rem_euclid(2.0 * std::f64::consts::PI);
            let pj = ((phi / (2.0 * std::f64::consts::PI) * np as f64) as usize).min(np - 1);
            obs[ti * np + pj] += 1.0;
        }
        let mut exp = vec![0.0; nt * np + 1];
        let mut total = 0.0;
        for i in 0..nt {
            for j in 0..np {
                let (w0, w1) = (i as f64 / nt as f64, (i + 1) as f64 / nt as f64);
                let (p0, p1) = (
                    2.0 * std::f64::consts::PI * j as f64 / np as f64,
                    2.0 * std::f64::consts::PI * (j + 1) as f64 / np as f64,
                );
                let m = adaptive2(
                    &|w, phi| {
                        let theta = theta_of(w);
                        let local = glam::DVec3::new(
                            theta.sin() * phi.cos(),
                            theta.sin() * phi.sin(),
                            theta.cos(),
                        );
                        theta.sin() * dtheta_dw(w) * pdf(frame.to_world(local.as_vec3()))
                    },
                    [w0, w1, p0, p1],
                    1e-9,
                    6,
                );
                exp[i * np + j] = m * n as f64;
                total += m;
            }
        }
        assert!(
            total < 1.0 + 5e-4,
            "{label}: the pdf integrates to {total} > 1"
        );
        exp[nt * np] = (1.0 - total).max(0.0) * n as f64;
        let (stat, dof) = chi2(&obs, &exp);
        assert!(
            stat < chi2_critical(dof),
            "{label}: chi2 {stat} with {dof} dof (critical {}); failures {} vs expected {}",
            chi2_critical(dof),
            obs[nt * np],
            exp[nt * np]
        );
    }

    #[test]
    fn ggx_vndf_matches_its_pdf() {
        for alpha in [0.05f32 * 0.05, 0.3 * 0.3, 1.0] {
            for wo in [
                Vec3::Z,
                Vec3::new(0.6, 0.0, 0.8),
                Vec3::new(-0.3, 0.95, 0.08).normalize(),
            ] {
                chi2_lobe(
                    &format!("VNDF alpha {alpha} wo {wo}"),
                    Vec3::Z,
                    f64::from(alpha),
                    300_000,
                    |r| Some(ggx_vndf(wo, alpha, r.f32x2())),
                    |h| f64::from(ggx_vndf_pdf(wo, h, alpha)),
                );
            }
        }
    }

    #[test]
    fn ggx_ndf_matches_its_pdf() {
        for alpha in [0.05f32 * 0.05, 0.09, 1.0] {
            chi2_lobe(
                &format!("NDF alpha {alpha}"),
                Vec3::Z,
                f64::from(alpha),
                200_000,
                |r| Some(ggx_ndf(alpha, r.f32x2())),
                |h| f64::from(ggx_ndf_pdf(h, alpha)),
            );
        }
    }

    #[test]
    fn ggx_d_is_normalised_and_g1_matches_the_separable_form() {
        // The projected area of the microfacets is the macro surface's: integral D cos = 1.
        for alpha in [0.01f64, 0.2, 0.7, 1.0] {
            let a2 = alpha * alpha;
            // Simpson over cos theta = c = 1 - s^4, a variable that resolves the peak.
            let integral = simpson(
                |s| {
                    let c = 1.0 - s.powi(4);
                    let dc = 4.0 * s.powi(3);
                    let h = Vec3::new((1.0 - c * c).max(0.0).sqrt() as f32, 0.0, c as f32);
                    2.0 * std::f64::consts::PI * f64::from(ggx_d(h, alpha as f32)) * c * dc
                },
                0.0,
                1.0,
                20_000,
            );
            assert!((integral - 1.0).abs() < 2e-3, "alpha {alpha}: {integral}");
            for c in [0.05f64, 0.5, 1.0] {
                let g1 = 2.0 * c / (c + (a2 + (1.0 - a2) * c * c).sqrt());
                assert!((f64::from(ggx_g1(c as f32, alpha as f32)) - g1).abs() < 1e-6);
            }
        }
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

    /// The one-atan2 span and the sampler's tangent addition against the definition,
    /// theta uniform between atan((s0 - delta) / h) and atan((s1 - delta) / h) and
    /// s = delta + h tan(theta), in std's functions: the foot before, inside and after the
    /// interval, near and far.
    #[test]
    fn inverse_square_matches_its_definition() {
        let mut r = SampleRng::new(3, 1, 4);
        for _ in 0..20_000 {
            let scale = (r.f64() * 20.0 - 10.0).exp2();
            let (s0, s1) = (r.f64() * scale, (1.0 + r.f64() * 3.0) * scale);
            let delta = (r.f64() * 6.0 - 2.5) * scale;
            let h = (r.f64() * 14.0 - 10.0).exp2() * scale;
            let (t0, t1) = (((s0 - delta) / h).atan(), ((s1 - delta) / h).atan());
            let want_pdf = h / ((t1 - t0) * (h * h + (s0 - delta).powi(2)));
            let got_pdf = inverse_square_pdf(h, delta, s0, s1, s0);
            assert!(
                (got_pdf - want_pdf).abs() <= 1e-9 * want_pdf,
                "pdf {got_pdf} vs {want_pdf}"
            );
            for u in [0.0, 0.25, 0.5, 0.75, 1.0] {
                let want = (delta + h * (t0 + u * (t1 - t0)).tan()).clamp(s0, s1);
                let (got, _) = inverse_square(h, delta, s0, s1, u);
                let tol = 1e-9 * (s1 - s0) + 1e-13 * delta.abs().max(s1.abs());
                assert!(
                    (got - want).abs() <= tol,
                    "u {u}: {got} vs {want} (h {h}, delta {delta}, [{s0}, {s1}])"
                );
            }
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
