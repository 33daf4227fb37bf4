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

use glam::{DVec3, Vec3};

use super::LightSample;
use crate::math::sampling::{inverse_square, inverse_square_pdf};

/// How a point on the segment is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineSampling {
    /// pdf 1 / length.
    Uniform,
    /// pdf proportional to 1 / r^2 from the shading point.
    SolidAngle,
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
