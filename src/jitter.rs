//! The pixel jitter: uniform over the pixel, or, near the image of a light inside fog,
//! a one-sample mixture of the uniform jitter and a density about that image.
//!
//! Why: a camera ray that passes a point or spot light at distance h through scattering
//! fog gathers in-scattered light proportional to 1/h (the equiangular sample along the
//! ray takes the 1/r^2 of the light along it, not the 1/h across rays). Over the pixel
//! that holds the light's image h is, to first order, proportional to the distance rho
//! from that image (up to the camera's anisotropy there, a bounded factor), so
//! the pixel's integrand is C / rho: its mean is finite, its variance (the integral of
//! 1/rho^2 over the pixel) diverges. With a uniform jitter that one pixel held 42% of the
//! variance of scenes/bench/three_lights_fog.toml at max_depth 1 (docs/PERFORMANCE.md).
//!
//! The technique, in the pixel that holds a light's image q: a point drawn with density
//! 1 / (M rho) over the pixel (M normalises it: the fan of four triangles that join q to
//! the pixel's sides, each sampled exactly, [`Fan`]), mixed with the uniform jitter
//! (density 1, chosen with probability [`UNIFORM_SHARE`]) by the one-sample balance
//! heuristic. Each sample is weighted by 1 / p_mix, so C / rho times the weight stays below
//! M C / (1 - UNIFORM_SHARE): the variance is bounded, and the estimator is unbiased (p_mix
//! is positive over the whole pixel). A pixel within [`NEAR`] of q (its neighbour when q
//! lies near their common side) takes the fan about its own point q' nearest to q: since
//! |p - q| >= |p - q'| for every p of the pixel, the same bound holds there. Every other
//! pixel keeps the uniform jitter, bit for bit.
//!
//! A spot's apex is one-sided: camera rays that pass it on the side of its beam cross the
//! beam next to the apex, the others meet it far away or not at all (on three lights in fog,
//! 90% of the apex pixel's value came from a wedge of +-45 degrees about the beam's axis
//! on the film). In the pixel that holds an apex's image, half of the fan's share goes to
//! the fan restricted to that wedge ([`Fan::wedge`]: each side's interval of angles cut
//! to it), twice the angle the cone's edge spans on the film ([`beam_wedge`]). The weight
//! stays bounded there, by the wedge's mass times C over its share.
//!
//! The images (poles) are the film positions of the point and spot lights that sit where
//! the medium scatters ([`Poles::of`], chosen by the plan). Only the path integrator uses
//! them; the raster model has no fog to be singular in.

use std::f64::consts::{FRAC_PI_2, PI};

use glam::DVec2;
use smallvec::SmallVec;

use crate::scene::Scene;

/// The probability of the uniform jitter in a pixel near a pole.
pub const UNIFORM_SHARE: f64 = 0.3;

/// The distance from a pole (pixels) within which a pixel mixes in its fan.
pub const NEAR: f64 = 0.5;

/// The film positions (pixels, x right and y down from the top-left corner) of lights in
/// fog.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Poles {
    points: Vec<DVec2>,
    /// Beside each point, for a spot's apex, the film angles (lo, hi) of the wedge about it
    /// where camera rays pass the apex on the side of its beam ([`Poles::of`]).
    wedges: Vec<Option<(f64, f64)>>,
}

/// A sampled film position and its weight (1 / p_mix relative to the pixel's area; 0 where
/// the density is infinite, at the pole itself).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jitter {
    pub x: f64,
    pub y: f64,
    pub weight: f64,
}

/// The density 1 / (M rho) about a pole q inside a pixel, split into the four triangles
/// that join q to the pixel's sides. In the triangle of a side at distance d from q, a
/// point is q + r (d n + s t) (n the side's outward normal, t along it), with s = d
/// sinh(v), v uniform between asinh(s0 / d) and asinh(s1 / d) (the side's ends) and r
/// uniform in [0, 1): the angle's marginal of 1 / rho is d / cos(psi), whose integral is
/// d asinh(tan psi). The side's mass is d (asinh(s1 / d) - asinh(s0 / d)); M their sum.
#[derive(Clone, Copy, Debug)]
struct Fan {
    q: DVec2,
    /// Per side: d, the foot's normal n, asinh(s0 / d), asinh(s1 / d), mass.
    sides: [(f64, DVec2, f64, f64, f64); 4],
    mass: f64,
}

/// A fan restricted to a wedge ([`Fan::wedge`]) and the wedge's film angles (lo, hi).
type Wedge = (Fan, (f64, f64));

impl Fan {
    /// The fan's density restricted to the directions from q whose film angle lies in
    /// [lo, hi] (at most pi wide): each side's interval of v cut to the wedge's.
    fn wedge(q: DVec2, x0: f64, y0: f64, (lo, hi): (f64, f64)) -> Fan {
        let mut fan = Fan::new(q, x0, y0);
        for s in &mut fan.sides {
            let (d, n, a, b, _) = *s;
            if !(d > 0.0) {
                continue;
            }
            // The wedge's angles measured from the side's normal, towards t = n turned by
            // +90 degrees (a point's tan(psi) is sinh(v)), in (-pi, pi].
            let phi_n = n.y.atan2(n.x);
            let mut from = (lo - phi_n).rem_euclid(2.0 * PI);
            if from > PI {
                from -= 2.0 * PI;
            }
            let (mut ca, mut cb) = (1.0, 0.0);
            for shift in [-2.0 * PI, 0.0, 2.0 * PI] {
                let (p0, p1) = (from + shift, from + shift + (hi - lo));
                let (p0, p1) = (p0.max(-FRAC_PI_2), p1.min(FRAC_PI_2));
                if p1 > p0 {
                    (ca, cb) = (p0.tan().asinh().max(a), p1.tan().asinh().min(b));
                }
            }
            *s = if cb > ca {
                (d, n, ca, cb, d * (cb - ca))
            } else {
                (0.0, n, 0.0, 0.0, 0.0)
            };
        }
        fan.mass = fan.sides.iter().map(|s| s.4).sum();
        fan
    }

    fn new(q: DVec2, x0: f64, y0: f64) -> Fan {
        let side = |d: f64, n: DVec2, s0: f64, s1: f64| {
            if d > 0.0 {
                let (a, b) = ((s0 / d).asinh(), (s1 / d).asinh());
                (d, n, a, b, d * (b - a))
            } else {
                (0.0, n, 0.0, 0.0, 0.0)
            }
        };
        // Tangent t = (-n.y, n.x) for each outward normal n.
        let sides = [
            side(x0 + 1.0 - q.x, DVec2::X, y0 - q.y, y0 + 1.0 - q.y),
            side(q.x - x0, DVec2::NEG_X, q.y - (y0 + 1.0), q.y - y0),
            side(y0 + 1.0 - q.y, DVec2::Y, q.x - (x0 + 1.0), q.x - x0),
            side(q.y - y0, DVec2::NEG_Y, x0 - q.x, x0 + 1.0 - q.x),
        ];
        let mass = sides.iter().map(|s| s.4).sum();
        Fan { q, sides, mass }
    }

    /// A point of the pixel by the density, from w (picks the side and the angle) and r.
    fn sample(&self, w: f64, r: f64) -> DVec2 {
        let mut left = w * self.mass;
        let mut pick = 3;
        for (i, s) in self.sides.iter().enumerate() {
            if s.4 > 0.0 && (left < s.4 || i == 3) {
                pick = i;
                break;
            }
            left -= s.4;
        }
        let (d, n, a, b, mass) = self.sides[pick];
        if !(mass > 0.0) {
            return self.q;
        }
        let v = a + (left / mass).clamp(0.0, 1.0) * (b - a);
        let t = DVec2::new(-n.y, n.x);
        self.q + r * (d * n + d * v.sinh() * t)
    }

    /// The density at p, relative to the pixel's area.
    fn density(&self, p: DVec2) -> f64 {
        1.0 / (self.mass * (p - self.q).length())
    }

    /// The density at p of the fan restricted to the wedge [lo, hi] ([`Fan::wedge`]).
    fn wedge_density(&self, p: DVec2, (lo, hi): (f64, f64)) -> f64 {
        let v = p - self.q;
        let off = (v.y.atan2(v.x) - lo).rem_euclid(2.0 * PI);
        if self.mass > 0.0 && off <= hi - lo {
            1.0 / (self.mass * v.length())
        } else {
            0.0
        }
    }
}

impl Poles {
    /// The images of the point and spot lights `lights` (indices into the scene's lights)
    /// that lie where the scene's medium scatters, in front of the camera and on the image.
    pub fn of(scene: &Scene, lights: &[usize]) -> Poles {
        use crate::light::Light;
        let Some(vol) = scene.volume.as_ref() else {
            return Poles::default();
        };
        if vol.albedo().max_element() <= 0.0 {
            return Poles::default();
        }
        let (w, h) = (scene.render.width, scene.render.height);
        let film = |p: glam::DVec3| scene.camera.film_position(p, w, h);
        let (points, wedges) = lights
            .iter()
            .filter_map(|&i| match &scene.lights[i] {
                Light::Point(l) => Some((l.position.as_dvec3(), None)),
                Light::Spot(l) => Some((
                    l.position.as_dvec3(),
                    Some((l.direction.as_dvec3(), f64::from(l.cos_outer))),
                )),
                Light::Line(_) | Light::Directional(_) => None,
            })
            .filter(|&(p, _)| vol.sigma_t(p) > 0.0)
            .filter_map(|(p, beam)| Some((p, film(p)?, beam)))
            .filter(|(_, q, _)| {
                q.x >= 0.0 && q.y >= 0.0 && q.x < f64::from(w) && q.y < f64::from(h)
            })
            .map(|(p, q, beam)| {
                (
                    q,
                    beam.and_then(|(axis, cos)| beam_wedge(&film, p, q, axis, cos)),
                )
            })
            .unzip();
        Poles { points, wedges }
    }

    /// Poles at the given film positions (tests, and scenes built by hand).
    pub fn at(points: Vec<DVec2>) -> Poles {
        let wedges = vec![None; points.len()];
        Poles { points, wedges }
    }

    /// Poles at the given film positions, each with its wedge (tests).
    pub fn with_wedges(points: Vec<DVec2>, wedges: Vec<Option<(f64, f64)>>) -> Poles {
        assert_eq!(points.len(), wedges.len());
        Poles { points, wedges }
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn points(&self) -> &[DVec2] {
        &self.points
    }

    /// How many of the poles are spots' apexes with a wedge.
    pub fn wedge_count(&self) -> usize {
        self.wedges.iter().flatten().count()
    }

    /// The fans of the poles within [`NEAR`] of pixel (x, y): each about the pixel's point
    /// nearest to the pole (the pole itself when it is inside), with its wedge where the
    /// pole is a spot's apex inside this pixel.
    #[inline]
    fn fans(&self, x: usize, y: usize) -> SmallVec<[(Fan, Option<Wedge>); 1]> {
        let (x0, y0) = (x as f64, y as f64);
        let (lo, hi) = (DVec2::new(x0, y0), DVec2::new(x0 + 1.0, y0 + 1.0));
        self.points
            .iter()
            .zip(&self.wedges)
            .map(|(q, w)| (q.clamp(lo, hi), q, w))
            .filter(|(c, q, _)| c.distance_squared(**q) < NEAR * NEAR)
            .map(|(c, q, w)| {
                let wedge = w
                    .filter(|_| c == *q)
                    .map(|w| (Fan::wedge(c, x0, y0, w), w))
                    .filter(|(f, _)| f.mass > 0.0);
                (Fan::new(c, x0, y0), wedge)
            })
            .collect()
    }

    /// A film position in pixel (x, y) from two uniform numbers, with its weight.
    #[inline]
    pub fn sample(&self, x: usize, y: usize, u0: f64, u1: f64) -> Jitter {
        let (x0, y0) = (x as f64, y as f64);
        let uniform = Jitter {
            x: x0 + u0,
            y: y0 + u1,
            weight: 1.0,
        };
        if self.points.is_empty() {
            return uniform;
        }
        let fans = self.fans(x, y);
        if fans.is_empty() {
            return uniform;
        }
        let k = fans.len() as f64;
        let p = if u0 < UNIFORM_SHARE {
            DVec2::new(x0 + u0 / UNIFORM_SHARE, y0 + u1)
        } else {
            // The rest of u0 picks the pole, then (a spot's apex) its fan or its wedge,
            // half each, then the side and the angle.
            let v = (u0 - UNIFORM_SHARE) / (1.0 - UNIFORM_SHARE) * k;
            let i = (v as usize).min(fans.len() - 1);
            let f = (v - i as f64).clamp(0.0, 1.0);
            match &fans[i] {
                (fan, None) => fan.sample(f, u1),
                (fan, Some(_)) if f < 0.5 => fan.sample(f * 2.0, u1),
                (_, Some((wedge, _))) => wedge.sample((f - 0.5) * 2.0, u1),
            }
        };
        let poles: f64 = fans
            .iter()
            .map(|(fan, wedge)| match wedge {
                None => fan.density(p),
                Some((wf, w)) => 0.5 * fan.density(p) + 0.5 * wf.wedge_density(p, *w),
            })
            .sum();
        let d = UNIFORM_SHARE + (1.0 - UNIFORM_SHARE) * poles / k;
        Jitter {
            x: p.x,
            y: p.y,
            weight: if d.is_finite() { 1.0 / d } else { 0.0 },
        }
    }
}

/// The wedge of film angles about a spot's apex image q where camera rays pass the apex on
/// the side of its beam: the beam's axis projected onto the film, widened to twice the
/// angle its cone's edge spans there (the rays that pass the apex at a small distance on
/// that side cross the beam near the apex, where its light is strongest; those on the
/// other side meet it far away or not at all). None where the cone's edge projects more
/// than 80 degrees from the axis (the camera looks along the beam) or off the film.
fn beam_wedge(
    film: &impl Fn(glam::DVec3) -> Option<DVec2>,
    apex: glam::DVec3,
    q: DVec2,
    axis: glam::DVec3,
    cos_outer: f64,
) -> Option<(f64, f64)> {
    let axis = axis.try_normalize()?;
    let scale = 1e-4 * apex.length().max(1.0);
    let angle = |dir: glam::DVec3| {
        let v = film(apex + dir * scale)? - q;
        (v.length() > 0.0).then(|| v.y.atan2(v.x))
    };
    let phi = angle(axis)?;
    let (e1, e2) = axis.any_orthonormal_pair();
    let sin = (1.0 - cos_outer * cos_outer).max(0.0).sqrt();
    let mut spread = 0.0f64;
    for j in 0..16 {
        let beta = j as f64 * (PI / 8.0);
        let edge = axis * cos_outer + (e1 * beta.cos() + e2 * beta.sin()) * sin;
        let mut d = (angle(edge)? - phi).rem_euclid(2.0 * PI);
        if d > PI {
            d -= 2.0 * PI;
        }
        spread = spread.max(d.abs());
    }
    if !(spread < 80f64.to_radians()) {
        return None;
    }
    let half = (2.0 * spread).min(FRAC_PI_2);
    Some((phi - half, phi + half))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The integral over pixel (x, y) of g, by the estimator, with n stratified pairs.
    fn estimate(poles: &Poles, x: usize, y: usize, g: impl Fn(DVec2) -> f64, n: usize) -> f64 {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                let u0 = (i as f64 + 0.5) / n as f64;
                let u1 = (j as f64 + 0.5) / n as f64;
                let jt = poles.sample(x, y, u0, u1);
                if jt.weight > 0.0 {
                    s += g(DVec2::new(jt.x, jt.y)) * jt.weight;
                }
            }
        }
        s / (n * n) as f64
    }

    /// The integral of 1 / rho about q over the directions in [lo, hi] within pixel (2, 3):
    /// quadrature in angle of the distance from q to the pixel's boundary.
    fn mass_by_quadrature(q: DVec2, (lo, hi): (f64, f64)) -> f64 {
        let m = 200_000;
        let boundary = |phi: f64| {
            let (c, sn) = (phi.cos(), phi.sin());
            let tx = if c > 0.0 {
                (3.0 - q.x) / c
            } else {
                (2.0 - q.x) / c
            };
            let ty = if sn > 0.0 {
                (4.0 - q.y) / sn
            } else {
                (3.0 - q.y) / sn
            };
            tx.min(ty)
        };
        (0..m)
            .map(|k| boundary(lo + (k as f64 + 0.5) / m as f64 * (hi - lo)))
            .sum::<f64>()
            * (hi - lo)
            / m as f64
    }

    #[test]
    fn without_a_near_pole_the_jitter_is_the_uniform_one() {
        let poles = Poles::at(vec![DVec2::new(10.5, 10.5)]);
        for (x, y) in [(0, 0), (7, 10), (10, 13)] {
            let j = poles.sample(x, y, 0.25, 0.75);
            assert_eq!(
                j,
                Jitter {
                    x: x as f64 + 0.25,
                    y: y as f64 + 0.75,
                    weight: 1.0
                }
            );
        }
        assert_eq!(Poles::default().sample(3, 4, 0.5, 0.1).weight, 1.0);
    }

    #[test]
    fn the_weighted_jitter_integrates_a_pixel_exactly() {
        // Against the closed form of the integral of smooth functions over the pixel, for
        // poles inside, on a side of, beside and at a corner of the pixel, and two at once.
        let cases = [
            vec![DVec2::new(5.3, 7.6)],
            vec![DVec2::new(5.0, 7.5)],
            vec![DVec2::new(6.4, 7.2)],
            vec![DVec2::new(4.8, 8.3)],
            vec![DVec2::new(5.3, 7.6), DVec2::new(5.9, 7.1)],
        ];
        for points in cases {
            let poles = Poles::at(points.clone());
            // 1, x - 5 and (y - 7)^2 integrate to 1, 1/2 and 1/3 over pixel (5, 7).
            let one = estimate(&poles, 5, 7, |_| 1.0, 1000);
            let lin = estimate(&poles, 5, 7, |p| p.x - 5.0, 1000);
            let sq = estimate(&poles, 5, 7, |p| (p.y - 7.0).powi(2), 1000);
            for (got, want) in [(one, 1.0), (lin, 0.5), (sq, 1.0 / 3.0)] {
                assert!(
                    (got - want).abs() < 2e-3,
                    "{points:?}: {got} against {want}"
                );
            }
        }
    }

    #[test]
    fn the_singular_integrand_has_bounded_weighted_values() {
        // C / |p - q| about a pole inside pixel (2, 3) and about one just beside it: every
        // weighted value is below M C / (1 - uniform share), M the fan's mass about the
        // pixel's point nearest to q, and the mean is the integral of 1 / |p - q| over the
        // pixel by midpoint quadrature (independent of the fan's closed form).
        for q in [DVec2::new(2.3, 3.6), DVec2::new(2.7, 2.9)] {
            let poles = Poles::at(vec![q]);
            let (lo, hi) = (DVec2::new(2.0, 3.0), DVec2::new(3.0, 4.0));
            let fan = Fan::new(q.clamp(lo, hi), 2.0, 3.0);
            let bound = fan.mass / (1.0 - UNIFORM_SHARE);
            let mut max: f64 = 0.0;
            let n = 1000;
            let mut s = 0.0;
            for i in 0..n {
                for j in 0..n {
                    let u = ((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                    let jt = poles.sample(2, 3, u.0, u.1);
                    assert!(jt.weight > 0.0 && jt.weight < 1.0 / UNIFORM_SHARE + 1e-12);
                    let v = jt.weight / (DVec2::new(jt.x, jt.y) - q).length();
                    max = max.max(v);
                    s += v;
                }
            }
            assert!(max <= bound * (1.0 + 1e-9), "{q}: {max} above {bound}");
            let m = 2000;
            let mut exact = 0.0;
            for a in 0..m {
                for b in 0..m {
                    let p = DVec2::new(
                        2.0 + (a as f64 + 0.5) / m as f64,
                        3.0 + (b as f64 + 0.5) / m as f64,
                    );
                    exact += 1.0 / (p - q).length();
                }
            }
            exact /= (m * m) as f64;
            let got = s / (n * n) as f64;
            assert!(
                (got - exact).abs() < 3e-3 * exact,
                "{q}: {got} against {exact}"
            );
        }
        // The fan's mass is the integral of 1 / rho about an interior point (quadrature in
        // angle of the distance to the boundary).
        let q = DVec2::new(2.3, 3.6);
        let exact = mass_by_quadrature(q, (0.0, 2.0 * PI));
        let mass = Fan::new(q, 2.0, 3.0).mass;
        assert!(
            (mass - exact).abs() < 1e-6 * exact,
            "{mass} against {exact}"
        );
    }

    #[test]
    fn a_wedge_about_a_spots_apex_keeps_the_pixel_exact_and_bounds_its_side() {
        // The wedge's mass is the integral of 1 / rho over the directions in the wedge
        // (quadrature in angle of the distance to the boundary), for wedges that cross
        // two sides, one side, and wrap past the angle pi.
        let q = DVec2::new(2.3, 3.6);
        for w in [(-0.4, 0.9), (0.1, 0.3), (2.9, 3.9), (-3.5, -2.0)] {
            let exact = mass_by_quadrature(q, w);
            let mass = Fan::wedge(q, 2.0, 3.0, w).mass;
            assert!(
                (mass - exact).abs() < 1e-6 * exact,
                "{w:?}: {mass} against {exact}"
            );
        }
        // Smooth functions integrate exactly with a wedge beside the fan, and C / rho on
        // the wedge's side (nothing elsewhere) has weighted values below the wedge's mass
        // times C over its share, with the mean of midpoint quadrature.
        let w = (-0.6, 0.8);
        let poles = Poles::with_wedges(vec![q], vec![Some(w)]);
        let one = estimate(&poles, 2, 3, |_| 1.0, 1000);
        let lin = estimate(&poles, 2, 3, |p| p.x - 2.0, 1000);
        let sq = estimate(&poles, 2, 3, |p| (p.y - 3.0).powi(2), 1000);
        for (got, want) in [(one, 1.0), (lin, 0.5), (sq, 1.0 / 3.0)] {
            assert!((got - want).abs() < 2e-3, "{got} against {want}");
        }
        let side = |p: DVec2| {
            let v = p - q;
            let a = v.y.atan2(v.x);
            if a >= w.0 && a <= w.1 {
                1.0 / v.length()
            } else {
                0.0
            }
        };
        let bound = Fan::wedge(q, 2.0, 3.0, w).mass / (0.5 * (1.0 - UNIFORM_SHARE));
        let n = 1000;
        let (mut s, mut max) = (0.0, 0.0f64);
        for i in 0..n {
            for j in 0..n {
                let jt = poles.sample(
                    2,
                    3,
                    (i as f64 + 0.5) / n as f64,
                    (j as f64 + 0.5) / n as f64,
                );
                let v = side(DVec2::new(jt.x, jt.y)) * jt.weight;
                max = max.max(v);
                s += v;
            }
        }
        assert!(max <= bound * (1.0 + 1e-9), "{max} above {bound}");
        let m = 2000;
        let mut exact = 0.0;
        for a in 0..m {
            for b in 0..m {
                exact += side(DVec2::new(
                    2.0 + (a as f64 + 0.5) / m as f64,
                    3.0 + (b as f64 + 0.5) / m as f64,
                ));
            }
        }
        exact /= (m * m) as f64;
        let got = s / (n * n) as f64;
        assert!((got - exact).abs() < 3e-3 * exact, "{got} against {exact}");
        // The wedge's fan alone: its values on its side never exceed its mass (a test that
        // the sampler stays inside the wedge and follows 1 / rho there).
        let wf = Fan::wedge(q, 2.0, 3.0, w);
        for i in 0..200 {
            for j in 0..200 {
                let p = wf.sample((i as f64 + 0.5) / 200.0, (j as f64 + 0.5) / 200.0);
                let d = wf.wedge_density(p, w);
                assert!(d > 0.0, "{p}: outside the wedge");
                assert!((side(p) / d - wf.mass).abs() < 1e-9 * wf.mass, "{p}");
            }
        }
    }

    #[test]
    fn the_fan_follows_its_density() {
        // Chi-square over a 10 x 10 grid of the pixel: the counts of 2e5 independent draws
        // against each cell's probability by quadrature of 1 / (M rho), for poles in the
        // middle, near a side and near a corner.
        use crate::math::rng::SampleRng;
        for q in [
            DVec2::new(0.5, 0.5),
            DVec2::new(0.97, 0.4),
            DVec2::new(0.02, 0.01),
        ] {
            let fan = Fan::new(q, 0.0, 0.0);
            let (cells, n) = (10usize, 200_000usize);
            let mut counts = vec![0f64; cells * cells];
            let mut r = SampleRng::new(5, 6, 7);
            for _ in 0..n {
                let p = fan.sample(r.f64(), r.f64());
                assert!(p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0, "{p}");
                let (i, j) = (
                    ((p.x * cells as f64) as usize).min(cells - 1),
                    ((p.y * cells as f64) as usize).min(cells - 1),
                );
                counts[j * cells + i] += 1.0;
            }
            let m = 40;
            let mut chi2 = 0.0;
            let mut total = 0.0;
            for j in 0..cells {
                for i in 0..cells {
                    let mut prob = 0.0;
                    for b in 0..m {
                        for a in 0..m {
                            let p = DVec2::new(
                                (i as f64 + (a as f64 + 0.5) / m as f64) / cells as f64,
                                (j as f64 + (b as f64 + 0.5) / m as f64) / cells as f64,
                            );
                            prob += fan.density(p);
                        }
                    }
                    prob /= (m * m * cells * cells) as f64;
                    total += prob;
                    let e = prob * n as f64;
                    chi2 += (counts[j * cells + i] - e).powi(2) / e;
                }
            }
            // The cell holding the pole is the quadrature's worst; 1% of slack in total.
            assert!((total - 1.0).abs() < 1e-2, "{q}: total {total}");
            // 99 degrees of freedom: mean 99, sd 14; 200 is above 7 sd.
            assert!(chi2 < 200.0, "{q}: chi-square {chi2}");
        }
    }
}
