//! Continuations aimed at the surfaces a light lights directly: its footprint.
//!
//! Why: in the showcase the fog is thin at the lights, and the noise that stays after the
//! light-aimed mixture (integrator::direction) is light that a surface reflects after the
//! light lit it: the spot's pool on the terrain, the ground under the point and line lights.
//! Seen from a dark vertex such a patch is small and bright, and BSDF or phase sampling
//! finds it a few times per pixel: speckles that fade only as 1 / sqrt(spp).
//!
//! The technique, at a vertex x: a direction w_s from the light (uniform on the sphere for
//! a point light, uniform in the outer cone for a spot light: density `p_emit`), the first
//! surface y it hits, and the continuation w towards y. So y has the area density
//! `p_emit |cos theta_s| / d_s^2` of the light's own first hits, proportional to the
//! irradiance the light gives it (without the falloff), and w has the density per
//! steradian at x
//!
//! `p_F(w) = p_emit (|n_y . w_s| / d_s^2) (d_x^2 / |n_y . w|)`
//!
//! with n_y the geometric normal at y, d_s = |y - light|, d_x = |y - x|. A direction counts
//! only through the first surface y* that x sees along it, and one predicate decides for
//! every technique: p_F(w) is non-zero exactly when y* is lit first by the light (its own
//! ray towards y* hits nothing before it: one query from the light), y* is inside the cone
//! and not grazed. A footprint's sample succeeds when the continuation's first hit is the
//! drawn y and that predicate holds at the hit (so rounding can never give a sample a
//! density the other techniques would not see); otherwise the path ends. Both tests take
//! the same slack, 1e-4 of the distance plus the rounding of the point's coordinates. The density is defective (it integrates to the chance that the sample
//! succeeds), which the one-sample balance heuristic allows: E[f / p_mix] over the mixture
//! is the integral of f wherever p_mix is the density of the successful samples.
//!
//! The density is evaluated after the continuation's ray found its first hit, so the
//! path's weight f / p_mix is applied then (integrator::path, `Deferred`).
//!
//! The same points also serve connections (`lit_surface_technique`, integrator::path
//! `connect`). There every scattering vertex draws a lit point y and adds the light's
//! next-event estimate at y, weighted by the balance heuristic between `p_F` and the
//! continuation's density towards y. The continuation's own estimate at its next hit takes
//! the complementary weight, and the footprints are then no technique of the mixture.

use std::f64::consts::PI;

use glam::{DVec3, Vec3};

use super::SurfacePoint;
use super::direction::basis;
use crate::geometry::Ray;
use crate::light::Light;
use crate::scene::Scene;

/// The relative tolerance of the technique's two tests: a continuation reached the drawn
/// point, a light's ray reached a point first.
pub const TOLERANCE: f32 = 1e-4;

/// The slack of both tests at a point y reached over a distance d: [`TOLERANCE`] of d, and
/// the rounding of y's coordinates (a hit point's f32 error grows with its coordinates, not
/// with the distance: a light 5 cm from a wall far from the origin needs this term).
#[inline]
fn slack(y: Vec3, d: f32) -> f32 {
    TOLERANCE * d + 1e-5 * y.abs().max_element()
}

/// Whether a continuation from x whose first hit is q reached the point y a footprint drew
/// (within [`slack`]).
#[inline]
pub fn reached(q: Vec3, y: Vec3, x: Vec3) -> bool {
    (q - y).length() <= slack(y, (y - x).length())
}

/// A cone from `o` that holds the box [lo, hi]: its unit axis and the cosine of its
/// half-angle, below 90 degrees (so that the cone is convex and holds the box because it
/// holds its corners). None where `o` is in the box or no such cone holds it. Of five axes,
/// towards the box's centre, the mean of the corners' directions and the three axes' (each
/// on the centre's side), the narrowest cone.
pub fn bounding_cone(o: DVec3, lo: DVec3, hi: DVec3) -> Option<(DVec3, f64)> {
    if !(o.is_finite() && lo.is_finite() && hi.is_finite()) || (o.cmpge(lo) & o.cmple(hi)).all() {
        return None;
    }
    let corners: [DVec3; 8] = std::array::from_fn(|i| {
        let pick = |bit: usize, a: f64, b: f64| if i & bit == 0 { a } else { b };
        DVec3::new(
            pick(1, lo.x, hi.x),
            pick(2, lo.y, hi.y),
            pick(4, lo.z, hi.z),
        ) - o
    });
    let mut units = [DVec3::ZERO; 8];
    for (u, c) in units.iter_mut().zip(corners) {
        *u = c.try_normalize()?;
    }
    let mean = units.iter().copied().sum::<DVec3>().try_normalize();
    let centre = (0.5 * (lo + hi) - o).try_normalize();
    // The box's faces' normals too: from just above a wide flat box, straight down.
    let towards = centre.unwrap_or(DVec3::ZERO);
    let faces = [DVec3::X, DVec3::Y, DVec3::Z].map(|a| if a.dot(towards) < 0.0 { -a } else { a });
    [centre, mean]
        .into_iter()
        .flatten()
        .chain(faces)
        .map(|axis| {
            let cos = units.iter().map(|u| u.dot(axis)).fold(1.0f64, f64::min);
            (axis, cos)
        })
        .filter(|&(_, cos)| cos > 1e-3)
        .max_by(|a, b| a.1.total_cmp(&b.1))
}

/// The footprint technique of one light.
#[derive(Clone, Copy, Debug)]
pub struct Footprint {
    /// The light's index in the scene.
    pub light: usize,
    /// Where its rays start.
    pub origin: DVec3,
    /// A spot light's unit axis (unused for a point light).
    axis: DVec3,
    /// The cosine of the emission cone's half-angle (-1: the whole sphere).
    cos_outer: f64,
    /// The density per steradian of the emitted directions.
    p_emit: f64,
    /// The technique's share among the footprints of a mixture.
    pub share: f64,
}

impl Footprint {
    /// The technique for a point or spot light (other lights have no point to emit from
    /// or no closed-form density of first hits). `share` is set by [`Footprint::shares`].
    ///
    /// `surfaces` is the box that holds every surface (plan::surface_bounds). A point light
    /// outside it emits only into the cone about it ([`bounding_cone`]): a direction out
    /// of that cone hits nothing, and its sample would end the path (above an open floor,
    /// half of the sphere's). Any cone gives an unbiased technique, since the density is
    /// zero exactly where the sampler never goes; this one only spends no samples on the
    /// sky. A spot keeps its own cone.
    pub fn of(index: usize, light: &Light, surfaces: Option<(DVec3, DVec3)>) -> Option<Footprint> {
        let (origin, axis, cos_outer) = match light {
            Light::Point(l) => {
                let o = l.position.as_dvec3();
                match surfaces.and_then(|(lo, hi)| bounding_cone(o, lo, hi)) {
                    Some((axis, cos)) => (o, axis, cos),
                    None => (o, DVec3::Z, -1.0),
                }
            }
            Light::Spot(l) => (
                l.position.as_dvec3(),
                l.direction.as_dvec3().normalize(),
                f64::from(l.cos_outer).clamp(-1.0, 1.0),
            ),
            Light::Line(_) | Light::Directional(_) => return None,
        };
        let solid_angle = 2.0 * PI * (1.0 - cos_outer);
        (solid_angle > 0.0).then_some(Footprint {
            light: index,
            origin,
            axis,
            cos_outer,
            p_emit: 1.0 / solid_angle,
            share: 0.0,
        })
    }

    /// The light's emitted power in its cone (for the shares), of its largest channel.
    fn power(&self, light: &Light) -> f64 {
        let i = light.max_intensity().max(0.0);
        f64::from(i) / self.p_emit
    }

    /// Sets the shares: half in proportion to each light's power in its cone, half uniform
    /// (as the light-aimed techniques do), so that no footprint has a vanishing share.
    pub fn shares(footprints: &mut [Footprint], lights: &[Light]) {
        let n = footprints.len() as f64;
        let total: f64 = footprints.iter().map(|f| f.power(&lights[f.light])).sum();
        for f in footprints.iter_mut() {
            let by_power = if total > 0.0 && total.is_finite() {
                f.power(&lights[f.light]) / total
            } else {
                1.0 / n
            };
            f.share = 0.5 * by_power + 0.5 / n;
        }
    }

    /// A unit direction from the light with density `p_emit`, from two uniforms.
    #[inline]
    pub fn emit(&self, u1: f64, u2: f64) -> DVec3 {
        let cos = 1.0 - u1 * (1.0 - self.cos_outer);
        let sin = (1.0 - cos * cos).max(0.0).sqrt();
        let (sp, cp) = (2.0 * PI * u2).sin_cos();
        let (s, t) = basis(self.axis);
        (s * (sin * cp) + t * (sin * sp) + self.axis * cos).normalize()
    }

    /// The first surface point a ray from the light hits, its direction drawn from two
    /// uniforms (one closest-hit query); None when it hits nothing.
    #[inline]
    pub fn sample_point(&self, scene: &Scene, u1: f64, u2: f64) -> Option<Vec3> {
        let w = self.emit(u1, u2).as_vec3();
        let o = self.origin.as_vec3();
        let hit = scene.accel.closest(o, w, f32::INFINITY)?;
        Some(o + w * hit.t)
    }

    /// Whether the light's own ray towards the surface point y hits nothing before it
    /// (within [`TOLERANCE`]; one closest-hit query, so that a face culled from the light's
    /// side is not lit, as [`Footprint::sample_point`] would never reach it).
    #[inline]
    pub fn lights_first(&self, scene: &Scene, y: Vec3) -> bool {
        let o = self.origin.as_vec3();
        let v = y - o;
        let d = v.length();
        if !(d > 0.0) {
            return false;
        }
        let e = slack(y, d);
        match scene.accel.closest(o, v / d, d + e) {
            Some(h) => h.t >= d - e,
            None => false,
        }
    }

    /// The density at x of the unit direction w, found as the integrator finds it: the
    /// first hit of the ray from x, lit first by the light (for tests and tools: the
    /// integrator already has the hit).
    pub fn pdf_towards(&self, scene: &Scene, x: Vec3, w: Vec3) -> f64 {
        let Some(sp) = SurfacePoint::find(scene, &Ray::new(x, w), f32::INFINITY) else {
            return 0.0;
        };
        let p = self.density(x.as_dvec3(), sp.p.as_dvec3(), sp.ng.as_dvec3());
        if p > 0.0 && self.lights_first(scene, sp.p) {
            p
        } else {
            0.0
        }
    }

    /// The density per steradian at x of the direction towards y, a surface point with
    /// geometric normal n (either orientation) that the light's own ray reaches first (the
    /// caller tests that). 0 outside the cone, and for y grazed from x or from the light.
    #[inline]
    pub fn density(&self, x: DVec3, y: DVec3, n: DVec3) -> f64 {
        let vs = y - self.origin;
        let ds2 = vs.length_squared();
        let vx = y - x;
        let dx2 = vx.length_squared();
        if !(ds2 > 0.0 && dx2 > 0.0) {
            return 0.0;
        }
        let ds = ds2.sqrt();
        if self.cos_outer > -1.0 && vs.dot(self.axis) < self.cos_outer * ds {
            return 0.0;
        }
        let cos_s = n.dot(vs).abs() / ds;
        let cos_x = n.dot(vx).abs() / dx2.sqrt();
        if !(cos_s > 0.0 && cos_x > 0.0) {
            return 0.0;
        }
        self.p_emit * cos_s / ds2 * dx2 / cos_x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{PointLight, SpotLight};
    use glam::Vec3;

    fn spot(cos_outer: f32) -> Light {
        Light::Spot(SpotLight {
            position: Vec3::new(0.3, 2.0, -0.2),
            direction: Vec3::new(0.1, -1.0, 0.2).normalize(),
            cos_inner: 1.0f32.min(cos_outer + 0.05),
            cos_outer,
            intensity: Vec3::splat(10.0),
            range: None,
        })
    }

    /// The emitted directions are uniform in the cone: the fraction inside a smaller cone
    /// about the axis is the ratio of the solid angles (binomial z-score).
    #[test]
    fn emitted_directions_are_uniform_in_the_cone() {
        let f = Footprint::of(0, &spot(0.8), None).unwrap();
        let mut rng = crate::math::rng::SampleRng::new(7, 1, 2);
        let n = 200_000;
        let mut inner = 0;
        for _ in 0..n {
            let w = f.emit(rng.f64(), rng.f64());
            assert!((w.length() - 1.0).abs() < 1e-12);
            assert!(w.dot(f.axis) >= 0.8 - 1e-12);
            if w.dot(f.axis) >= 0.9 {
                inner += 1;
            }
        }
        let p = (1.0 - 0.9) / (1.0 - 0.8);
        let z = (f64::from(inner) - n as f64 * p) / (n as f64 * p * (1.0 - p)).sqrt();
        assert!(z.abs() < 4.0, "z = {z}");
    }

    /// Over the directions from x to an infinite plane below a point light, the density
    /// integrates to the share of the light's sphere that hits the plane: 1/2.
    #[test]
    fn the_density_over_a_plane_integrates_to_the_lights_share_of_it() {
        let light = Light::Point(PointLight {
            position: Vec3::new(0.0, 1.5, 0.0),
            intensity: Vec3::ONE,
            range: None,
        });
        let f = Footprint::of(0, &light, None).unwrap();
        let x = DVec3::new(1.0, 0.7, -0.4);
        let n = DVec3::Y;
        // Directions below the horizon of x, in (theta, phi) about -y: the hit on y = 0 is
        // x + w * (x.y / cos theta).
        let (nt, np) = (2000, 400);
        let mut sum = 0.0;
        for i in 0..nt {
            let theta = (i as f64 + 0.5) / nt as f64 * (PI / 2.0);
            for j in 0..np {
                let phi = (j as f64 + 0.5) / np as f64 * 2.0 * PI;
                let w = DVec3::new(
                    theta.sin() * phi.cos(),
                    -theta.cos(),
                    theta.sin() * phi.sin(),
                );
                let y = x + w * (x.y / theta.cos());
                sum += f.density(x, y, n) * theta.sin();
            }
        }
        let integral = sum * (PI / 2.0 / nt as f64) * (2.0 * PI / np as f64);
        assert!((integral - 0.5).abs() < 2e-3, "{integral}");
    }

    /// The cone holds every point of the box (corners, and points drawn inside it), is
    /// narrower than a hemisphere, and is None from inside the box.
    #[test]
    fn the_bounding_cone_holds_the_box() {
        let mut rng = crate::math::rng::SampleRng::new(3, 1, 4);
        let boxes = [
            (DVec3::new(-8.0, 0.0, -8.0), DVec3::new(8.0, 1.0, 8.0)),
            (DVec3::new(-3.0, 0.0, -3.0), DVec3::new(3.0, 0.0, 3.0)),
            (DVec3::new(1.0, 2.0, 3.0), DVec3::new(1.5, 2.25, 3.5)),
        ];
        let lights = [
            DVec3::new(-0.6, 1.1, 1.8),
            DVec3::new(1.1, 1.9, 0.8),
            DVec3::new(0.0, 20.0, 0.0),
            DVec3::new(12.0, 0.5, -4.0),
        ];
        let mut cones = 0;
        for (lo, hi) in boxes {
            for o in lights {
                let Some((axis, cos)) = bounding_cone(o, lo, hi) else {
                    continue;
                };
                cones += 1;
                assert!((axis.length() - 1.0).abs() < 1e-12 && cos > 0.0 && cos <= 1.0);
                for _ in 0..2000 {
                    let p = lo + (hi - lo) * DVec3::new(rng.f64(), rng.f64(), rng.f64());
                    let v = (p - o).normalize();
                    assert!(v.dot(axis) >= cos - 1e-12, "{o} {lo} {hi}: {p} outside");
                }
            }
        }
        assert!(cones >= 8, "{cones} cones: not a test");
        let (lo, hi) = boxes[0];
        assert_eq!(bounding_cone(DVec3::new(0.0, 0.5, 0.0), lo, hi), None);
        // Just above a flat box's centre only a hemisphere holds it.
        assert_eq!(
            bounding_cone(DVec3::new(0.0, 1e-6, 0.0), boxes[1].0, boxes[1].1),
            None
        );
    }

    /// A point light above the centre of a square, with the cone about the square: the
    /// density over the directions from x to the square integrates to the square's solid
    /// angle from the light over the cone's (a closed form for each).
    #[test]
    fn the_density_in_the_cone_integrates_to_the_squares_share_of_it() {
        let (h, s) = (1.5, 2.0);
        let light = Light::Point(PointLight {
            position: Vec3::new(0.0, h as f32, 0.0),
            intensity: Vec3::ONE,
            range: None,
        });
        let bounds = (DVec3::new(-s, 0.0, -s), DVec3::new(s, 0.0, s));
        let f = Footprint::of(0, &light, Some(bounds)).unwrap();
        assert!(f.cos_outer > 0.0, "no cone: {f:?}");
        // The square's solid angle from above its centre: 4 atan(s^2 / (h sqrt(2 s^2 + h^2))).
        let square = 4.0 * (s * s / (h * (2.0 * s * s + h * h).sqrt())).atan();
        let cone = 2.0 * PI * (1.0 - f.cos_outer);
        let x = DVec3::new(0.7, 0.9, -0.4);
        // Over the square's points in area: p(w) cos_x / d_x^2 dA.
        let n = 1000;
        let cell = 2.0 * s / n as f64;
        let mut sum = 0.0;
        for i in 0..n {
            for j in 0..n {
                let y = DVec3::new(
                    -s + (i as f64 + 0.5) * cell,
                    0.0,
                    -s + (j as f64 + 0.5) * cell,
                );
                let v = y - x;
                let cos_x = v.y.abs() / v.length();
                sum += f.density(x, y, DVec3::Y) * cos_x / v.length_squared();
            }
        }
        let integral = sum * cell * cell;
        let expect = square / cone;
        assert!(
            (integral / expect - 1.0).abs() < 1e-3,
            "{integral} against {expect}"
        );
    }

    /// Outside the cone the density is 0; inside, it is the Jacobian chain written out.
    #[test]
    fn the_density_is_zero_outside_the_cone_and_the_jacobian_inside() {
        let f = Footprint::of(0, &spot(0.9), None).unwrap();
        let x = DVec3::new(2.0, 0.5, 1.0);
        let n = DVec3::new(0.0, 1.0, 0.0);
        let below = f.origin + f.axis * 2.0;
        let y = DVec3::new(below.x, 0.0, below.z);
        let (vs, vx) = (y - f.origin, y - x);
        let expect = (1.0 / (2.0 * PI * (1.0 - f64::from(0.9f32))))
            * (vs.normalize().y.abs() / vs.length_squared())
            * (vx.length_squared() / vx.normalize().y.abs());
        assert!((f.density(x, y, n) / expect - 1.0).abs() < 1e-12);
        assert_eq!(f.density(x, DVec3::new(5.0, 0.0, 0.0), n), 0.0);
    }
}
