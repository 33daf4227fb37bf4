//! Emitting triangles as lights: the surfaces whose material has `emission` > 0, each a
//! uniform (Lambertian) emitter of that radiance from every side a ray can hit it (both
//! sides, or only the front one with `cull_back_faces = true`).
//!
//! Next-event estimation picks a triangle with probability proportional to its power (area
//! times mean emitted radiance times its number of emitting sides), then a point uniformly
//! on its area; the solid-angle pdf of the direction to that point is
//! p_A d^2 / |cos theta_e|, p_A = P(triangle) / area. [`Emitters::pdf`] gives the same pdf
//! for a direction a BSDF sample found, for multiple importance sampling.
//!
//! Emitting spheres are not in this list: they are reached by BSDF and phase sampling only
//! (unbiased, weight 1), as the plan notes.

use glam::Vec3;

use crate::geometry::Triangle;
use crate::material::Material;

/// One emitting triangle.
#[derive(Clone, Debug)]
pub struct EmitterTriangle {
    pub p0: Vec3,
    pub e1: Vec3,
    pub e2: Vec3,
    /// Unit normal of the front side (counter-clockwise).
    pub n: Vec3,
    /// m^2
    pub area: f32,
    /// W/m^2/sr
    pub emission: Vec3,
    pub two_sided: bool,
}

/// A sampled point on an emitter as seen from a shading point.
#[derive(Clone, Copy, Debug)]
pub struct EmitterSample {
    /// Unit direction from the shading point to the emitting point.
    pub wi: Vec3,
    /// The emitting point.
    pub p: Vec3,
    /// The emitting triangle's unit front normal.
    pub n: Vec3,
    /// Emitted radiance towards the shading point.
    pub le: Vec3,
    /// The solid-angle pdf of wi (finite and positive).
    pub pdf: f32,
    /// The emitting triangle's sidedness.
    pub two_sided: bool,
    /// The pdf per unit area (m^-2) of the emitting point: P(triangle) / area.
    pub pdf_area: f64,
}

/// A point on an emitting triangle chosen as [`Emitters::sample`] chooses it, before any
/// shading point is known (the equiangular technique aims at it).
#[derive(Clone, Copy, Debug)]
pub struct EmitterPoint {
    pub p: Vec3,
    /// The triangle's front normal (unit).
    pub n: Vec3,
    /// W/m^2/sr, towards its emitting sides.
    pub emission: Vec3,
    pub two_sided: bool,
    /// The pdf per unit area (m^-2) of having chosen p: P(triangle) / area.
    pub pdf_area: f64,
}

/// The scene's emitting triangles and the power-proportional distribution over them.
#[derive(Clone, Debug, Default)]
pub struct Emitters {
    pub triangles: Vec<EmitterTriangle>,
    /// Running sums of the triangles' weights (area * mean emission * sides).
    cdf: Vec<f64>,
    total: f64,
}

/// The radiance a surface emits towards a point on side `towards` of it (a vector from
/// the surface to the viewer): its emission, or zero from a culled back face.
#[inline]
pub fn emitted(emission: Vec3, front: Vec3, two_sided: bool, towards: Vec3) -> Vec3 {
    if two_sided || front.dot(towards) > 0.0 {
        emission
    } else {
        Vec3::ZERO
    }
}

#[inline]
fn mean(c: Vec3) -> f64 {
    (f64::from(c.x) + f64::from(c.y) + f64::from(c.z)) / 3.0
}

impl Emitters {
    /// The emitting triangles of a scene (degenerate ones cannot be hit and are left out).
    pub fn build(triangles: &[Triangle], materials: &[Material]) -> Emitters {
        let mut out = Emitters::default();
        for t in triangles {
            let m = &materials[t.material as usize];
            if !m.emits() || t.is_degenerate() {
                continue;
            }
            let ng = t.ng_raw();
            let area = 0.5 * ng.length();
            let tri = EmitterTriangle {
                p0: t.p[0],
                e1: t.p[1] - t.p[0],
                e2: t.p[2] - t.p[0],
                n: ng.normalize(),
                area,
                emission: m.emission,
                two_sided: !t.cull_back_faces,
            };
            let w = f64::from(area) * mean(m.emission) * if tri.two_sided { 2.0 } else { 1.0 };
            if !(w > 0.0) || !w.is_finite() {
                continue;
            }
            out.total += w;
            out.cdf.push(out.total);
            out.triangles.push(tri);
        }
        out
    }

    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The probability density per unit area, on a triangle of this emission and sidedness,
    /// of the point [`Emitters::sample`] picks: P(triangle) / area = mean(Le) sides / total.
    #[inline]
    pub fn pdf_area(&self, emission: Vec3, two_sided: bool) -> f64 {
        if self.total > 0.0 {
            mean(emission) * if two_sided { 2.0 } else { 1.0 } / self.total
        } else {
            0.0
        }
    }

    /// A point on an emitter: `u` picks the triangle in proportion to its power (f64: an
    /// f32 uniform's 2^-24 steps would never pick a triangle less likely than that, while
    /// [`Emitters::pdf`] counts it), `uv` the point, uniformly in area.
    #[inline]
    pub fn sample_point(&self, u: f64, uv: [f32; 2]) -> Option<EmitterPoint> {
        let target = u * self.total;
        let k = self
            .cdf
            .partition_point(|&c| c <= target)
            .min(self.triangles.len().checked_sub(1)?);
        let t = &self.triangles[k];
        // Uniform on the triangle: b1 = 1 - sqrt(u0), b2 = u1 sqrt(u0).
        let su = uv[0].sqrt();
        Some(EmitterPoint {
            p: t.p0 + t.e1 * (1.0 - su) + t.e2 * (uv[1] * su),
            n: t.n,
            emission: t.emission,
            two_sided: t.two_sided,
            pdf_area: self.pdf_area(t.emission, t.two_sided),
        })
    }

    /// Samples a point on an emitter for the shading point p ([`Emitters::sample_point`]).
    /// None when the point is on the non-emitting side, or seen edge-on.
    #[inline]
    pub fn sample(&self, p: Vec3, u: f64, uv: [f32; 2]) -> Option<EmitterSample> {
        let e = self.sample_point(u, uv)?;
        let v = e.p - p;
        let d2 = v.length_squared();
        if !(d2 > 0.0) {
            return None;
        }
        let wi = v / d2.sqrt();
        let cos_e = e.n.dot(-wi);
        let le = emitted(e.emission, e.n, e.two_sided, -wi);
        if le.max_element() <= 0.0 || cos_e == 0.0 {
            return None;
        }
        let pdf = (e.pdf_area * f64::from(d2) / f64::from(cos_e.abs())) as f32;
        (pdf > 0.0 && pdf.is_finite()).then_some(EmitterSample {
            wi,
            p: e.p,
            le,
            pdf,
            n: e.n,
            two_sided: e.two_sided,
            pdf_area: e.pdf_area,
        })
    }

    /// The solid-angle pdf with which [`Emitters::sample`], from p, picks the point q of an
    /// emitting triangle with this front normal, emission and sidedness.
    #[inline]
    pub fn pdf(&self, p: Vec3, q: Vec3, n: Vec3, emission: Vec3, two_sided: bool) -> f32 {
        let v = q - p;
        let d2 = v.length_squared();
        let cos_e = n.dot(v).abs() / d2.sqrt();
        if !(d2 > 0.0) || cos_e == 0.0 {
            return 0.0;
        }
        (self.pdf_area(emission, two_sided) * f64::from(d2) / f64::from(cos_e)) as f32
    }

    /// The total emitted power, W (pi times area times radiance, per side).
    pub fn power(&self) -> Vec3 {
        self.triangles
            .iter()
            .map(|t| {
                t.emission * (std::f32::consts::PI * t.area * if t.two_sided { 2.0 } else { 1.0 })
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::Welford;
    use crate::math::rng::SampleRng;

    fn quad(emission: Vec3, cull: bool) -> (Vec<Triangle>, Vec<Material>) {
        let mut m = Material::phong(Vec3::ZERO, 0.0, 0.0);
        m.emission = emission;
        let p = [
            Vec3::new(-1.0, 2.0, -0.5),
            Vec3::new(1.0, 2.0, -0.5),
            Vec3::new(1.0, 2.0, 0.5),
            Vec3::new(-1.0, 2.0, 0.5),
        ];
        let t = |a: usize, b: usize, c: usize| Triangle {
            p: [p[a], p[b], p[c]],
            n: None,
            uv: None,
            material: 0,
            cull_back_faces: cull,
        };
        (vec![t(0, 2, 1), t(0, 3, 2)], vec![m])
    }

    /// The solid angle of the quad seen from p, estimated through the sampler (1 / pdf per
    /// sample), against the pdf the BSDF side would compute for the same points.
    #[test]
    fn sampled_pdf_matches_pdf_and_integrates_the_solid_angle() {
        let (tris, mats) = quad(Vec3::new(1.0, 2.0, 3.0), false);
        let e = Emitters::build(&tris, &mats);
        assert_eq!(e.triangles.len(), 2);
        let p = Vec3::new(0.3, 0.0, 0.2);
        let mut acc = Welford::default();
        let mut r = SampleRng::new(1, 2, 3);
        for _ in 0..100_000 {
            let s = e.sample(p, r.f64(), r.f32x2()).expect("both sides emit");
            let k = e.triangles.iter().position(|t| {
                let n = t.n;
                (s.p - t.p0).dot(n).abs() < 1e-5
            });
            let t = &e.triangles[k.unwrap()];
            let pdf = e.pdf(p, s.p, t.n, t.emission, t.two_sided);
            assert!((pdf - s.pdf).abs() <= 1e-4 * pdf);
            acc.add(1.0 / f64::from(s.pdf));
        }
        // The solid angle of the rectangle [-1, 1] x [-0.5, 0.5] at height 2, from p: the
        // closed form for a rectangle corner-on (sum of four), Omega = atan(ab / (h sqrt(h^2
        // + a^2 + b^2))) per corner rectangle.
        let h = 2.0f64;
        let corner = |a: f64, b: f64| {
            a.signum()
                * b.signum()
                * (a.abs() * b.abs() / (h * (h * h + a * a + b * b).sqrt())).atan()
        };
        let (x0, x1, z0, z1) = (-1.0 - 0.3, 1.0 - 0.3, -0.5 - 0.2, 0.5 - 0.2);
        let omega = corner(x1, z1) - corner(x0, z1) - corner(x1, z0) + corner(x0, z0);
        let z = (acc.mean() - omega) / acc.var_of_mean().sqrt();
        assert!(
            z.abs() < 4.5,
            "solid angle {} vs {omega} (z {z})",
            acc.mean()
        );
    }

    #[test]
    fn one_sided_emitters_emit_from_the_front_only_and_power_is_pi_area_radiance() {
        let (tris, mats) = quad(Vec3::ONE, true);
        let e = Emitters::build(&tris, &mats);
        let n = e.triangles[0].n;
        let front = Vec3::new(0.0, 2.0, 0.0) + n;
        let back = Vec3::new(0.0, 2.0, 0.0) - n;
        let mut r = SampleRng::new(0, 0, 0);
        assert!(e.sample(front, r.f64(), r.f32x2()).is_some());
        assert!(e.sample(back, r.f64(), r.f32x2()).is_none());
        assert!((e.power() - Vec3::splat(std::f32::consts::PI * 2.0)).length() < 1e-5);
        let two = Emitters::build(&quad(Vec3::ONE, false).0, &mats);
        assert!((two.power() - Vec3::splat(std::f32::consts::PI * 4.0)).length() < 1e-5);
    }

    #[test]
    fn triangles_are_chosen_in_proportion_to_their_power() {
        use crate::math::sampling::tests::{chi2, chi2_critical};
        // Four triangles of areas 0.5, 2, 0.5, 0.5 and emissions 1, 1, 3, (1, 0, 0) (mean
        // 1/3), one of them one-sided: weights 1, 4, 3, 1/3 (two-sided counts twice).
        let mut mats = Vec::new();
        for e in [
            Vec3::ONE,
            Vec3::ONE,
            Vec3::splat(3.0),
            Vec3::new(1.0, 0.0, 0.0),
        ] {
            let mut m = Material::phong(Vec3::ZERO, 0.0, 0.0);
            m.emission = e;
            mats.push(m);
        }
        let tri = |x: f32, s: f32, material: u32, cull: bool| Triangle {
            p: [
                Vec3::new(x, 5.0, 0.0),
                Vec3::new(x + s, 5.0, 0.0),
                Vec3::new(x, 5.0, s),
            ],
            n: None,
            uv: None,
            material,
            cull_back_faces: cull,
        };
        let tris = vec![
            tri(0.0, 1.0, 0, false),
            tri(3.0, 2.0, 1, false),
            tri(6.0, 1.0, 2, true),
            tri(9.0, 1.0, 3, false),
        ];
        let e = Emitters::build(&tris, &mats);
        let w = [2.0 * 0.5, 2.0 * 2.0, 3.0 * 0.5, 2.0 * 0.5 / 3.0];
        let total: f64 = w.iter().sum();
        // Seen from below, every triangle emits towards p (the one-sided one winds
        // counter-clockwise seen from below: its front faces down).
        assert!(e.triangles[2].n.y < 0.0);
        let p = Vec3::new(5.0, 0.0, 0.5);
        let n = 200_000;
        let mut obs = vec![0.0; 4];
        let mut r = SampleRng::new(8, 8, 8);
        for _ in 0..n {
            let s = e
                .sample(p, r.f64(), r.f32x2())
                .expect("every triangle faces p");
            obs[((s.p.x / 3.0).floor() as usize).min(3)] += 1.0;
        }
        let exp: Vec<f64> = w.iter().map(|x| x / total * n as f64).collect();
        let (stat, dof) = chi2(&obs, &exp);
        assert!(
            stat < chi2_critical(dof),
            "chi2 {stat} ({dof} dof): {obs:?} vs {exp:?}"
        );
    }
}
