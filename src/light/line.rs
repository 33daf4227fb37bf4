//! Line light: an isotropic segment, sampled along its length.
//!
//! | key | type | unit | default | range |
//! |---|---|---|---|---|
//! | `a`, `b` | [x, y, z] | m | required | finite; a == b is a point light |
//! | `intensity` | colour | W/sr | required | >= 0, the whole segment's |
//!
//! ```toml
//! [[light]]
//! kind = "line"
//! a = [-1.0, 2.0, 0.0]
//! b = [1.0, 2.0, 0.0]
//! intensity = 10.0
//! ```
//!
//! Each piece ds is an isotropic point emitter of intensity * ds / |b - a|. A point s on the
//! segment is chosen either uniformly in length (pdf 1 / l) or with pdf proportional to
//! 1 / r^2 as seen from the shading point (the equiangular tan-substitution), which cancels
//! the inverse-square factor and leaves only the cosine's variation.
//!
//! For the light scattered along a ray through a medium, [`LineLight::toward_ray`] picks
//! the point jointly with the ray's distance (the estimator of virtual ray lights, Novak,
//! Nowrouzezahrai, Dachsbacher and Jarosz 2012): s with pdf proportional to 1 / h(s), h(s)
//! the distance of the segment's point y(s) from the ray's line, then t equiangular
//! towards y(s). The joint pdf is 1 / (Z (theta_b - theta_a)(s) r^2), Z the normaliser of
//! 1 / h, so the estimate is bounded by pi Z times the rest: it grows only as log(1 / h0)
//! when the ray passes at h0 from the segment, as the radiance does. Picking s first from
//! the point's view and then t leaves the 1 / h(s) of a single point, whose variance
//! diverges (logarithmically) near the segment.

use glam::{DVec3, Vec3};

use super::LightSample;
use crate::math::elementary::asinh;
use crate::math::sampling::{inverse_square, inverse_square_pdf};

/// How a point on the segment is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineSampling {
    /// pdf 1 / length.
    Uniform,
    /// pdf proportional to 1 / r^2 from the shading point.
    SolidAngle,
}

/// Points on a segment for the light scattered along one ray: pdf per metre
/// proportional to 1 / h(s), h(s) = sqrt(h0^2 + k^2 (s - s_star)^2) the distance of the
/// point y(s) from the ray's line (k the sine of the angle between the lines).
/// `s = s_star + (h0 / k) sinh(x)`, x uniform between the images x0 = asinh(A) of 0 and
/// x0 + span of the length. x0 itself is never taken: since s_star + (h0 / k) A = 0, with
/// w = x - x0 and m = e^w - 1,
/// s = (h0 / 2k) m (e^x0 m + 2 cosh x0) / (1 + m),
/// a sum of positive terms (e^x0 = cosh x0 + A written as 1 / (cosh x0 - A) where A < 0),
/// so the set-up needs one asinh (of the span's sinh), the sampler one expm1, and neither
/// cancels: not near the pole, not past it, not for a ray nearly parallel to the segment.
#[derive(Clone, Copy, Debug)]
pub struct TowardRay {
    len: f64,
    s_star: f64,
    h0: f64,
    k: f64,
    /// (h0 / 2k) e^x0 and (h0 / k) cosh x0.
    grow: f64,
    two_cosh: f64,
    /// asinh(k (len - s_star) / h0) - x0; 0 means uniform in length (the ray parallel to
    /// the segment: h is constant).
    span: f64,
}

impl TowardRay {
    /// A distance along the segment and its pdf per metre, from a uniform.
    #[inline]
    pub fn sample(&self, u: f64) -> (f64, f64) {
        if self.span == 0.0 {
            return (u * self.len, 1.0 / self.len);
        }
        let m = (u * self.span).exp_m1();
        let s = (m * (self.grow * m + self.two_cosh) / (1.0 + m)).min(self.len);
        (s, self.pdf(s))
    }

    /// The pdf per metre of [`TowardRay::sample`] at s in [0, length].
    #[inline]
    pub fn pdf(&self, s: f64) -> f64 {
        if self.span == 0.0 {
            return 1.0 / self.len;
        }
        let ds = self.k * (s - self.s_star);
        self.k / (self.span * (self.h0 * self.h0 + ds * ds).sqrt())
    }
}

#[derive(Clone, Debug)]
pub struct LineLight {
    pub a: Vec3,
    pub b: Vec3,
    /// Total W/sr of the segment.
    pub intensity: Vec3,
}

impl LineLight {
    pub fn length(&self) -> f32 {
        (self.b - self.a).length()
    }

    /// The joint sampler's points for the ray o + t d (d unit), or None for a segment of
    /// zero length.
    pub fn toward_ray(&self, o: DVec3, d: DVec3) -> Option<TowardRay> {
        let a = self.a.as_dvec3();
        let ab = self.b.as_dvec3() - a;
        let len = ab.length();
        if !(len > 0.0 && len.is_finite()) {
            return None;
        }
        let e = ab / len;
        // h(s)^2 = |m + s kv|^2, m = (a - o) x d, kv = e x d.
        let m = (a - o).cross(d);
        let kv = e.cross(d);
        let k = kv.length();
        // The ray passing through the segment's line: floor h0 (as equiangular sampling
        // floors its distance) so that the density stays finite and normalised.
        let floor = 1e-9 * len.max((a - o).length());
        let uniform = TowardRay {
            len,
            s_star: 0.0,
            h0: 0.0,
            k: 0.0,
            grow: 0.0,
            two_cosh: 0.0,
            span: 0.0,
        };
        if !(k > 1e-12) {
            return Some(uniform);
        }
        let s_star = -m.dot(kv) / (k * k);
        let h0 = (m.cross(kv).length() / k).max(floor);
        // The ends' images A < B (|k s_star| <= |a - o|, so |A|, |B| <= 2e9: no overflow),
        // and sinh(asinh B - asinh A) = B cosh_a - A cosh_b, written without cancellation
        // where A and B have the same sign.
        let (ea, eb) = (k * (0.0 - s_star) / h0, k * (len - s_star) / h0);
        let (cosh_a, cosh_b) = ((1.0 + ea * ea).sqrt(), (1.0 + eb * eb).sqrt());
        let sinh_span = if ea < 0.0 && eb > 0.0 {
            eb * cosh_a - ea * cosh_b
        } else {
            (k * len / h0) * (eb + ea) / (eb * cosh_a + ea * cosh_b)
        };
        let span = asinh(sinh_span);
        // Nearly parallel (h varies by less than a part in 1e9 along the segment), or a
        // degenerate span: uniform in length.
        if !(span > 1e-9 && span.is_finite()) {
            return Some(uniform);
        }
        // e^x0 = cosh_a + A, written as 1 / (cosh_a - A) where it would cancel.
        let e_x0 = if ea < 0.0 {
            1.0 / (cosh_a - ea)
        } else {
            cosh_a + ea
        };
        let scale = h0 / (2.0 * k);
        Some(TowardRay {
            len,
            s_star,
            h0,
            k,
            grow: scale * e_x0,
            two_cosh: 2.0 * scale * cosh_a,
            span,
        })
    }

    /// The length, and the perpendicular distance h from p to the segment's line and the
    /// distance delta of its foot from a: the inverse-square sampler's parameters.
    #[inline]
    fn seen_from(&self, p: DVec3) -> (f64, f64, f64) {
        let a = self.a.as_dvec3();
        let ab = self.b.as_dvec3() - a;
        let len = ab.length();
        let t = ab / len;
        let ap = p - a;
        let delta = ap.dot(t);
        (len, (ap - t * delta).length(), delta)
    }

    /// The distance along the segment (from a) and its pdf per metre.
    #[inline]
    pub fn sample_s(&self, p: Vec3, u: f32, how: LineSampling) -> (f64, f64) {
        let (len, h, delta) = self.seen_from(p.as_dvec3());
        match how {
            LineSampling::Uniform => (f64::from(u) * len, 1.0 / len),
            LineSampling::SolidAngle => inverse_square(h, delta, 0.0, len, f64::from(u)),
        }
    }

    /// The pdf per metre with which [`LineLight::sample_s`] picks distance s from p.
    #[inline]
    pub fn pdf_s(&self, p: DVec3, s: f64, how: LineSampling) -> f64 {
        let (len, h, delta) = self.seen_from(p);
        match how {
            LineSampling::Uniform => 1.0 / len,
            LineSampling::SolidAngle => inverse_square_pdf(h, delta, 0.0, len, s),
        }
    }

    #[inline]
    pub fn sample(&self, p: Vec3, u: f32, how: LineSampling) -> Option<LightSample> {
        let len = self.length();
        if !(len > 0.0) {
            return None;
        }
        let (s, pdf) = self.sample_s(p, u, how);
        let q = (self.a.as_dvec3() + (self.b - self.a).as_dvec3() * (s / f64::from(len))).as_vec3();
        let v: DVec3 = q.as_dvec3() - p.as_dvec3();
        let d2 = v.length_squared();
        if !(d2 > 0.0) {
            return None;
        }
        let dist = d2.sqrt();
        // Intensity per metre over (pdf r^2).
        let w = 1.0 / (f64::from(len) * pdf * d2);
        Some(LightSample {
            wi: (v / dist).as_vec3(),
            dist: dist as f32,
            p: q,
            li: self.intensity * w as f32,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::rng::SampleRng;

    fn light() -> LineLight {
        LineLight {
            a: Vec3::new(-1.0, 1.0, 0.0),
            b: Vec3::new(2.0, 1.5, 0.5),
            intensity: Vec3::ONE,
        }
    }

    /// Rays passing the segment at various distances and angles, parallel to it, and
    /// through it.
    fn rays() -> Vec<(DVec3, DVec3)> {
        let l = light();
        let (a, b) = (l.a.as_dvec3(), l.b.as_dvec3());
        let e = (b - a).normalize();
        let mid = (a + b) * 0.5;
        let side = e.cross(DVec3::Z).normalize();
        vec![
            (
                DVec3::new(0.0, 0.0, 5.0),
                DVec3::new(0.1, 0.2, -1.0).normalize(),
            ),
            (mid + side * 1e-4 - DVec3::Z * 3.0, DVec3::Z),
            (a + side * 0.3, e),
            (mid - DVec3::Y * 2.0, DVec3::Y),
            (
                b + e * 2.0 + DVec3::Y * 0.01,
                (DVec3::Y + e * 1e-3).normalize(),
            ),
        ]
    }

    /// The integral of `f` over [lo, hi] by a midpoint rule graded geometrically towards
    /// `pole` (where f may peak as 1 / |s - pole|), independent of the sampler's maths.
    fn graded(lo: f64, hi: f64, pole: f64, f: &impl Fn(f64) -> f64) -> f64 {
        if pole > lo && pole < hi {
            return graded(lo, pole, pole, f) + graded(pole, hi, pole, f);
        }
        // Distances from the pole: from the near end to the far end.
        let (near, far) = if pole <= lo {
            (lo - pole, hi - pole)
        } else {
            (pole - hi, pole - lo)
        };
        let sign = if pole <= lo { 1.0 } else { -1.0 };
        let start = near.max(far * 1e-14);
        let n = 4000;
        let ratio = (far / start).powf(1.0 / n as f64);
        // The innermost piece [near, start], then geometric pieces.
        let mut sum = f(pole + sign * 0.5 * (near + start)) * (start - near);
        let mut x = start;
        for _ in 0..n {
            let x1 = (x * ratio).min(far);
            sum += f(pole + sign * 0.5 * (x + x1)) * (x1 - x);
            x = x1;
        }
        sum
    }

    #[test]
    fn toward_ray_density_integrates_to_one() {
        let l = light();
        let len = f64::from(l.length());
        for (o, d) in rays() {
            let tr = l.toward_ray(o, d).unwrap();
            let sum = graded(0.0, len, tr.s_star, &|s| tr.pdf(s));
            assert!((sum - 1.0).abs() < 1e-4, "ray {o} {d}: {sum}");
        }
    }

    #[test]
    fn toward_ray_sampler_follows_its_density() {
        let l = light();
        let len = f64::from(l.length());
        for (o, d) in rays() {
            let tr = l.toward_ray(o, d).unwrap();
            // Bins uniform in s; each one's mass by the graded rule.
            let nb = 50;
            let mass: Vec<f64> = (0..nb)
                .map(|i| {
                    let (lo, hi) = (len * i as f64 / nb as f64, len * (i + 1) as f64 / nb as f64);
                    graded(lo, hi, tr.s_star, &|s| tr.pdf(s))
                })
                .collect();
            let mut counts = vec![0u64; nb];
            let mut r = SampleRng::new(21, 0, 0);
            let n = 200_000;
            for _ in 0..n {
                let (s, pdf) = tr.sample(r.f64());
                assert!((0.0..=len).contains(&s), "{s} {tr:?}");
                assert!((pdf - tr.pdf(s)).abs() <= 1e-9 * pdf);
                counts[((s / len * nb as f64) as usize).min(nb - 1)] += 1;
            }
            let chi2: f64 = counts
                .iter()
                .zip(&mass)
                .map(|(&c, &m)| {
                    let e = m * n as f64;
                    (c as f64 - e).powi(2) / e
                })
                .sum();
            // 49 degrees of freedom: the 1e-4 tail is at about 95.
            assert!(chi2 < 95.0, "ray {o} {d}: chi2 {chi2}");
        }
    }

    /// The set-up's one asinh and the sampler's one exp against the definition, x uniform
    /// between asinh(A) and asinh(B) and s = s_star + (h0 / k) sinh(x), in std's functions,
    /// over rays of every kind: near the segment, far from it, nearly parallel to it, with
    /// the pole inside and far outside the segment.
    #[test]
    fn toward_ray_matches_its_definition() {
        let l = light();
        let (a, b) = (l.a.as_dvec3(), l.b.as_dvec3());
        let mut r = SampleRng::new(8, 1, 0);
        for i in 0..20_000 {
            let scale = (r.f64() * 16.0 - 8.0).exp2();
            let o = DVec3::new(r.f64() - 0.5, r.f64() - 0.5, r.f64() - 0.5) * 8.0 * scale;
            let d = if i % 4 == 0 {
                // Nearly parallel to the segment.
                ((b - a).normalize() + DVec3::new(r.f64(), r.f64(), r.f64()) * 1e-6).normalize()
            } else {
                DVec3::new(r.f64() - 0.5, r.f64() - 0.5, r.f64() - 0.5).normalize()
            };
            let tr = l.toward_ray(o, d).unwrap();
            if tr.span == 0.0 {
                continue;
            }
            let x0 = (-tr.k * tr.s_star / tr.h0).asinh();
            let x1 = (tr.k * (tr.len - tr.s_star) / tr.h0).asinh();
            let tol = 1e-12 * (tr.len + tr.s_star.abs()) * x0.abs().max(x1.abs()).max(1.0);
            assert!(
                ((x1 - x0) - tr.span).abs() <= 1e-10 * tr.span + 1e-14 * x0.abs().max(x1.abs()),
                "span {} vs {} for {o} {d}",
                tr.span,
                x1 - x0
            );
            for u in [0.0, 0.1, 0.5, 0.9, 1.0] {
                let want =
                    (tr.s_star + tr.h0 / tr.k * (x0 + u * (x1 - x0)).sinh()).clamp(0.0, tr.len);
                let (got, _) = tr.sample(u);
                assert!(
                    (got - want).abs() <= tol,
                    "u {u}: s {got} vs {want} for {o} {d} ({tr:?})"
                );
            }
        }
    }

    /// The joint (s, t) estimator of the light scattered along a ray, against quadrature:
    /// its mean is the double integral of 1 / r^2, and its values stay bounded as the ray
    /// passes closer to the segment, where a point chosen first from the segment's middle
    /// view and then t equiangular towards it diverges.
    #[test]
    fn joint_estimate_is_unbiased_and_bounded_near_the_segment() {
        use crate::medium::equiangular;
        let l = LineLight {
            a: Vec3::new(-1.0, 0.0, 0.0),
            b: Vec3::new(1.0, 0.0, 0.0),
            intensity: Vec3::ONE,
        };
        let (a, b) = (l.a.as_dvec3(), l.b.as_dvec3());
        for h in [1e-1, 1e-3, 1e-5] {
            // A ray crossing the segment's middle at right angles (in z), at distance h.
            let o = DVec3::new(0.2, h, -2.0);
            let d = DVec3::Z;
            let (t0, t1) = (0.0, 4.0);
            let tr = l.toward_ray(o, d).unwrap();
            let mut r = SampleRng::new(2, 0, 0);
            let n = 200_000;
            let (mut sum, mut max) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let (s, p_s) = tr.sample(r.f64());
                let y = a + (b - a) * (s / 2.0);
                let (t, p_t) = equiangular::sample(o, d, t0, t1, y, 0.0, r.f64()).unwrap();
                let r2 = (o + d * t - y).length_squared();
                let x = 1.0 / (r2 * p_s * p_t);
                sum += x;
                max = max.max(x);
            }
            let mean = sum / n as f64;
            // Quadrature of the double integral: for each s, the t integral in closed
            // form (atan), then a graded rule in s about the crossing point.
            let ns = 400_000;
            let mut q = 0.0;
            for i in 0..ns {
                let u = (i as f64 + 0.5) / ns as f64;
                let y = a + (b - a) * u;
                let foot = (y - o).dot(d);
                let dist = (y - o).cross(d).length();
                let inner = ((t1 - foot) / dist).atan() - ((t0 - foot) / dist).atan();
                q += inner / dist * 2.0 / ns as f64;
            }
            assert!((mean - q).abs() < 0.01 * q, "h {h}: {mean} vs {q}");
            // Bounded: no value above pi Z (Z the normaliser of 1 / h(s)), which grows
            // only as ln(1 / h) while the mean does too.
            let z = tr.span / tr.k;
            assert!(
                max <= std::f64::consts::PI * z * (1.0 + 1e-9),
                "h {h}: {max} > pi {z}"
            );
            assert!(max < 3.0 * q, "h {h}: max {max} against mean {q}");
        }
    }
}
