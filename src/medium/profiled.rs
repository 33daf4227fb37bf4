//! Equiangular sampling shaped by what a light sends along the segment (`equiangular_falloff`).
//!
//! Plain equiangular sampling ([`super::equiangular`]) makes the `1 / r^2` of a point-like
//! light uniform in the angle `theta` seen from it (`s - delta = D tan(theta)`). A spot light
//! also sends less towards the edge of its cone: its falloff goes from 1 inside the inner
//! cone to 0 at the outer one, and on a ray through the beam the ramps at both ends are a
//! large part of the clipped interval. Where the equiangular sample lands in a ramp its
//! weight is small, in the core it is large: on the default scene's beam the weights of one
//! pixel spread with a relative standard deviation of 0.53, and 0.10 with this module's
//! density.
//!
//! In `theta` the point of the ray is `c + D (e cos(theta) + dn sin(theta)) / cos(theta)`,
//! `e` the unit vector from `c` to the ray's foot and `dn` the ray's unit direction: the
//! direction from the light is `e cos(theta) + dn sin(theta)`, a unit vector turning in one
//! plane, and its distance `D / cos(theta)`. So the light's profile (the spot's falloff
//! towards that direction, times its `range` window at that distance) and the phase function
//! towards the ray's origin (`mu = -sin(theta)`) cost a few multiplications per angle, the
//! sines and cosines of evenly spaced angles coming from one rotation. [`Profiled`]
//! evaluates their product at [`BINS`] + 1 evenly spaced angles of `[theta_a, theta_b]` and
//! samples the piecewise-linear density through them (a bin by its trapezoid's area, then
//! the place in it by the inverse of a linear density: one square root). In arc length
//!
//! `pdf(s) = q(theta(s)) D / (D^2 + (s - delta)^2)`,
//!
//! `q` the normalised piecewise-linear density in `theta`. The weight `f / pdf` is then the
//! interpolation's error alone, besides what neither technique holds (transmittance and
//! density along the segment, the shadow).
//!
//! Unbiased wherever the light sends anything: every node's value is floored to
//! [`FLOOR`] times the largest (a defensive share, never a clamp of the estimate), so `q` is
//! positive on the whole interval. Numerics are the plain set-up's: `theta - theta_a` of a
//! point is one `atan2` of the two angles' difference, and a sample is measured from `s0` by
//! the addition formula of `tan`, exact at `u = 0`. Where `e` is not well defined (the ray
//! within [`super::equiangular::PHASE_MIN_DIST_REL`] of the light, relative to the segment's
//! ends) or nothing the light sends reaches a node, [`Profiled::along`] gives `None` and the
//! caller keeps the plain set-up.

use glam::DVec3;

use super::equiangular::{Along, PHASE_MIN_DIST_REL, Setup};
use crate::light::range_window;
use crate::math::elementary::atan2;

/// The bins of the piecewise-linear density in `theta`.
pub const BINS: usize = 8;

/// Each node's value is at least this share of the largest (a defensive density).
pub const FLOOR: f64 = 1e-3;

/// A spot light's profile: what it sends towards a direction at angle `s` from its axis and
/// at distance `r`, over its peak (light::spot): `x^2`, `x = clamp((cos s - cos_outer) /
/// (cos_inner - cos_outer), 0, 1)` (a hard edge where inner = outer), times the range window
/// (light::range_window).
#[derive(Clone, Copy, Debug)]
pub struct Cone {
    /// The unit axis.
    pub axis: DVec3,
    pub cos_inner: f64,
    pub cos_outer: f64,
    /// metres; None for no limit.
    pub range: Option<f32>,
}

/// The equiangular technique of one light on one segment, shaped by the light's profile.
#[derive(Clone, Copy, Debug)]
pub struct Profiled {
    /// |d|: arc length per unit t.
    speed: f64,
    /// Arc length from `o` to the foot of `c`.
    delta: f64,
    /// Distance from `c` to the ray.
    dist: f64,
    /// s0 - delta.
    a: f64,
    /// One bin's width in theta: (theta_b - theta_a) / BINS.
    bin: f64,
    /// The density's values at the nodes theta_a + k bin, divided by the largest.
    nodes: [f32; BINS + 1],
    /// The density's integral in units of bins: the sum of the trapezoids.
    total: f64,
    t0: f64,
    t1: f64,
}

impl Profiled {
    /// The set-up on the ray `ray` over `[t0, t1]` (finite) towards the spot light at `c` of
    /// profile `cone` and the phase function's `g` (0: isotropic). `None` where the plain
    /// set-up should be kept (see the module's doc).
    pub fn along(ray: &Along, t0: f64, t1: f64, c: DVec3, g: f64, cone: &Cone) -> Option<Profiled> {
        let (o, speed, dn) = ray.parts();
        if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
            return None;
        }
        let oc = c - o;
        let delta = oc.dot(dn);
        let (a, b) = (t0 * speed - delta, t1 * speed - delta);
        let dist = oc.cross(dn).length();
        if !(dist > PHASE_MIN_DIST_REL * a.abs().max(b.abs())) || !dist.is_finite() {
            return None;
        }
        // e: from c towards the ray's foot, perpendicular to dn.
        let e = dn * delta - oc;
        let e = (e - dn * e.dot(dn)).try_normalize()?;
        let span = atan2(dist * (t1 - t0) * speed, dist * dist + a * b);
        if !(span > 0.0 && span.is_finite()) {
            return None;
        }
        let bin = span / BINS as f64;
        let r0 = (dist * dist + a * a).sqrt();
        let (mut cos, mut sin) = (dist / r0, a / r0);
        let (rot_s, rot_c) = bin.sin_cos();
        // The direction from c is e cos + dn sin: its cosine to the axis is ea cos + da sin.
        // Henyey-Greenstein towards the ray's origin (mu = -sin) is proportional to
        // k^(-3/2), k = 1 + g^2 + 2 g sin (phase::hg_eval; the constant divides out).
        // The falloff's ramp x = (cos_s - cos_outer) / (cos_inner - cos_outer) is linear in
        // cos and sin: x = xc cos + xs sin - x0.
        let (ea, da) = (e.dot(cone.axis), dn.dot(cone.axis));
        let hard = cone.cos_inner <= cone.cos_outer;
        let ramp = if hard {
            1.0
        } else {
            1.0 / (cone.cos_inner - cone.cos_outer)
        };
        let (xc, xs, x0) = (ea * ramp, da * ramp, cone.cos_outer * ramp);
        let (ka, kb) = (1.0 + g * g, 2.0 * g);
        let mut values = [0f64; BINS + 1];
        let mut top = 0f64;
        for v in values.iter_mut() {
            let x = xc * cos + xs * sin - x0;
            let falloff = if hard {
                if x >= 0.0 { 1.0 } else { 0.0 }
            } else {
                let x = x.clamp(0.0, 1.0);
                x * x
            };
            let window = f64::from(range_window((dist / cos) as f32, cone.range));
            let phase = if g == 0.0 {
                1.0
            } else {
                let k = ka + kb * sin;
                1.0 / (k * k.sqrt())
            };
            *v = falloff * window * phase;
            top = top.max(*v);
            (cos, sin) = (cos * rot_c - sin * rot_s, sin * rot_c + cos * rot_s);
        }
        let mut nodes = [0f32; BINS + 1];
        if !(top > 0.0 && top.is_finite()) {
            return None;
        }
        for (n, v) in nodes.iter_mut().zip(values) {
            *n = (v / top).max(FLOOR) as f32;
        }
        let total = nodes
            .windows(2)
            .map(|w| 0.5 * (f64::from(w[0]) + f64::from(w[1])))
            .sum();
        Some(Profiled {
            speed,
            delta,
            dist,
            a,
            bin,
            nodes,
            total,
            t0,
            t1,
        })
    }

    /// The density per unit t at ray parameter t inside the interval, given the angle
    /// `phi = theta - theta_a` there (from t: [`Profiled::pdf`]).
    #[inline]
    fn pdf_at(&self, t: f64, phi: f64) -> f64 {
        let pos = (phi / self.bin).max(0.0);
        let k = (pos as usize).min(BINS - 1);
        let f = (pos - k as f64).min(1.0);
        let (v0, v1) = (f64::from(self.nodes[k]), f64::from(self.nodes[k + 1]));
        let q = (v0 + (v1 - v0) * f) / (self.total * self.bin);
        let x = t * self.speed - self.delta;
        q * self.speed * self.dist / (self.dist * self.dist + x * x)
    }

    /// A distance from a uniform `u` in [0, 1): `(t, pdf per unit t)`.
    #[inline]
    pub fn sample(&self, u: f64) -> (f64, f64) {
        let mut rest = u * self.total;
        let (mut k, mut f) = (BINS - 1, 1.0);
        for (i, w) in self.nodes.windows(2).enumerate() {
            let (v0, v1) = (f64::from(w[0]), f64::from(w[1]));
            let area = 0.5 * (v0 + v1);
            if rest < area {
                // v0 f + (v1 - v0) f^2 / 2 = rest, the root without cancellation.
                k = i;
                f = (2.0 * rest / (v0 + (v0 * v0 + 2.0 * (v1 - v0) * rest).max(0.0).sqrt()))
                    .clamp(0.0, 1.0);
                break;
            }
            rest -= area;
        }
        let tan_phi = ((k as f64 + f) * self.bin).tan();
        let (dist, a) = (self.dist, self.a);
        let s_rel = (dist * dist + a * a) * tan_phi / (dist - a * tan_phi);
        let t = (self.t0 + s_rel / self.speed).clamp(self.t0, self.t1);
        // The density from t itself, as `pdf` gives it (the same bits for the collision's
        // MIS, and right where the clamp moved t).
        (t, self.pdf(t))
    }

    /// The density per unit t of [`Profiled::sample`] at t; 0 outside the interval.
    #[inline]
    pub fn pdf(&self, t: f64) -> f64 {
        if !(t >= self.t0 && t <= self.t1) {
            return 0.0;
        }
        // theta - theta_a = atan2(D (x - a), D^2 + a x), x - a = (t - t0) |d|.
        let x = t * self.speed - self.delta;
        let dist = self.dist;
        let phi = atan2(dist * (t - self.t0) * self.speed, dist * dist + self.a * x);
        self.pdf_at(t, phi)
    }
}

/// The equiangular technique of one light on one segment: the plain set-up (with the phase
/// function where it is on) or the one shaped by the light's profile.
#[derive(Clone, Copy, Debug)]
pub enum Technique {
    Plain(Setup),
    Profiled(Profiled),
}

impl Technique {
    /// A distance from a uniform `u` in [0, 1): `(t, pdf per unit t)`.
    #[inline]
    pub fn sample(&self, u: f64) -> (f64, f64) {
        match self {
            Technique::Plain(su) => su.sample(u),
            Technique::Profiled(p) => p.sample(u),
        }
    }

    /// The density per unit t at t; 0 outside the interval.
    #[inline]
    pub fn pdf(&self, t: f64) -> f64 {
        match self {
            Technique::Plain(su) => su.pdf(t),
            Technique::Profiled(p) => p.pdf(t),
        }
    }

    /// The plain set-up, where it is one.
    #[inline]
    pub fn plain(&self) -> Option<&Setup> {
        match self {
            Technique::Plain(su) => Some(su),
            Technique::Profiled(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::phase;
    use super::super::test_util::{Rng, assert_chi_square, integrate};
    use super::*;

    /// A spot's profile of these angles (degrees) and range.
    fn spot(axis: DVec3, inner_deg: f64, outer_deg: f64, range: f64) -> Cone {
        Cone {
            axis,
            cos_inner: inner_deg.to_radians().cos(),
            cos_outer: outer_deg.to_radians().cos(),
            range: range.is_finite().then_some(range as f32),
        }
    }

    /// The spot's profile by plain vector geometry, against which the nodes' values (the
    /// ramp by multiplications, the rotation) are checked: the direction `w` from the
    /// light, `r` its distance.
    fn profile_of(cone: &Cone, w: DVec3, r: f64) -> f64 {
        let cos_s = w.normalize().dot(cone.axis);
        let x = if cone.cos_inner > cone.cos_outer {
            ((cos_s - cone.cos_outer) / (cone.cos_inner - cone.cos_outer)).clamp(0.0, 1.0)
        } else if cos_s >= cone.cos_outer {
            1.0
        } else {
            0.0
        };
        let q = cone
            .range
            .map_or(0.0, |range| (r / f64::from(range)).powi(4));
        x * x * (1.0 - q).clamp(0.0, 1.0)
    }

    /// (what, o, d, t0, t1, c, profile, g) configurations.
    type Config = (&'static str, DVec3, DVec3, f64, f64, DVec3, Cone, f64);

    fn configs() -> Vec<Config> {
        let down = DVec3::new(0.1, -1.0, 0.05).normalize();
        let c = DVec3::new(0.0, 5.0, 0.0);
        let o = DVec3::new(-8.0, 1.0, 0.3);
        // The outer cone's chord on the ray o + t X (with its ramps at both ends).
        let chord = |outer: f64| {
            super::super::equiangular::clip_to_cone(
                o,
                DVec3::X,
                0.0,
                100.0,
                c,
                down,
                outer.to_radians().cos(),
            )
            .unwrap()
        };
        let (a, b) = chord(22.0);
        let (a2, b2) = chord(5.0);
        vec![
            (
                "the beam's chord, g 0.4",
                o,
                DVec3::X,
                a,
                b,
                c,
                (spot(down, 12.0, 22.0, f64::INFINITY)),
                0.4,
            ),
            (
                "the beam's chord, g 0",
                o,
                DVec3::X,
                a,
                b,
                c,
                (spot(down, 12.0, 22.0, f64::INFINITY)),
                0.0,
            ),
            (
                "a narrow cone without a core, g -0.7",
                o,
                DVec3::X,
                a2,
                b2,
                c,
                (spot(down, 0.0, 5.0, f64::INFINITY)),
                -0.7,
            ),
            (
                "a range that ends inside, g 0.9, non-unit d",
                o,
                DVec3::X * 2.5,
                a / 2.5,
                b / 2.5,
                c,
                (spot(down, 12.0, 22.0, 5.0)),
                0.9,
            ),
            // Extremes (their spread is not asserted: a phase function this peaked is
            // narrower than a bin): a ray 1e-4 from a light that lights a half-space, on both
            // sides of its foot (a span of pi - 5e-5), and a segment running out to where
            // its angle is pi / 2 - 4e-4.
            (
                "extreme: next to the light, span near pi, g 0.999",
                DVec3::new(-4.0, 5.0 + 1e-4, 0.0),
                DVec3::X,
                0.0,
                8.0,
                c,
                spot(DVec3::Y, 90.0, 90.0, f64::INFINITY),
                0.999,
            ),
            (
                "extreme: far along to pi / 2, g -0.97",
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::X,
                0.0,
                1e4,
                c,
                spot(-DVec3::Y, 90.0, 90.0, f64::INFINITY),
                -0.97,
            ),
            (
                "a hard edge, far along",
                o,
                DVec3::X,
                0.0,
                40.0,
                c,
                spot(-DVec3::Y, 90.0, 90.0, f64::INFINITY),
                0.3,
            ),
        ]
    }

    #[test]
    fn pdf_integrates_to_one_and_is_positive_inside() {
        for (what, o, d, t0, t1, c, profile, g) in configs() {
            let ray = Along::new(o, d).unwrap();
            let p = Profiled::along(&ray, t0, t1, c, g, &profile)
                .unwrap_or_else(|| panic!("{what}: no set-up"));
            let total = integrate(|t| p.pdf(t), t0, t1, 1e-12);
            assert!((total - 1.0).abs() < 1e-9, "{what}: integral {total}");
            for i in 0..=1000 {
                let t = t0 + (t1 - t0) * i as f64 / 1000.0;
                assert!(p.pdf(t).is_finite() && p.pdf(t) > 0.0, "{what}: pdf({t})");
            }
            assert_eq!(p.pdf(t1 + 1e-3), 0.0);
            assert_eq!(p.pdf(t0 - 1e-3), 0.0);
        }
    }

    #[test]
    fn histograms_match_pdf() {
        let n = 100_000;
        let bins = 40;
        for (k, (what, o, d, t0, t1, c, profile, g)) in configs().into_iter().enumerate() {
            let ray = Along::new(o, d).unwrap();
            let p = Profiled::along(&ray, t0, t1, c, g, &profile).unwrap();
            // Edges equal in angle seen from the light (delta + D tan(theta)), so that the
            // spike of a ray next to the light spreads over many bins.
            let theta_a = p.a.atan2(p.dist);
            let span = p.bin * BINS as f64;
            let mut edges: Vec<f64> = (0..=bins)
                .map(|i| {
                    let theta = theta_a + span * i as f64 / bins as f64;
                    ((p.delta + p.dist * theta.tan()) / p.speed).clamp(t0, t1)
                })
                .collect();
            (edges[0], edges[bins]) = (t0, t1);
            let mut rng = Rng::new(300 + k as u64);
            let mut counts = vec![0.0; bins];
            for _ in 0..n {
                let (t, pdf) = p.sample(rng.uniform());
                assert!(t >= t0 && t <= t1, "{what}: t={t}");
                assert!(
                    pdf == p.pdf(t),
                    "{what}: returned pdf {pdf} against {}",
                    p.pdf(t)
                );
                let bin = edges.partition_point(|&e| e <= t).clamp(1, bins) - 1;
                counts[bin] += 1.0;
            }
            let expected: Vec<f64> = edges
                .windows(2)
                .map(|e| n as f64 * integrate(|t| p.pdf(t), e[0], e[1], 1e-12))
                .collect();
            assert_chi_square(&counts, &expected, what);
        }
    }

    #[test]
    fn the_weight_follows_the_profile_times_the_phase_over_r2() {
        // The integrand f(t) = profile * HG(mu) / r^2 by plain vector geometry: the weight
        // f / pdf must be nearly constant where f is not small (the interpolation's error
        // alone), and its relative standard deviation under the pdf far below plain
        // equiangular sampling's.
        for (what, o, d, t0, t1, c, profile, g) in configs() {
            let ray = Along::new(o, d).unwrap();
            let f = |t: f64| {
                let p = o + d * t;
                let v = p - c;
                let r = v.length();
                let mu = (-v / r).dot(d.normalize());
                profile_of(&profile, v / r, r) * phase::hg_eval(mu, g) / (r * r) * d.length()
            };
            let p = Profiled::along(&ray, t0, t1, c, g, &profile).unwrap();
            let plain =
                Setup::along(&ray, t0, t1, c, &super::super::equiangular::Kernel::new(g)).unwrap();
            let spread = |pdf: &dyn Fn(f64) -> f64| {
                let m1 = integrate(&f, t0, t1, 1e-12);
                let m2 = integrate(|t| f(t) * f(t) / pdf(t), t0, t1, 1e-12);
                (m2 / (m1 * m1) - 1.0).max(0.0).sqrt()
            };
            let (rs_profiled, rs_plain) = (spread(&|t| p.pdf(t)), spread(&|t| plain.pdf(t)));
            assert!(rs_profiled.is_finite(), "{what}: spread {rs_profiled}");
            assert!(
                what.starts_with("extreme") || rs_profiled < 0.12,
                "{what}: relative spread {rs_profiled} (plain {rs_plain})"
            );
            if what.contains("chord") || what.contains("range") || what.contains("narrow") {
                assert!(rs_plain > 0.25, "{what}: plain's spread {rs_plain}");
            }
        }
    }

    #[test]
    fn samples_are_monotone_and_start_at_t0() {
        for (what, o, d, t0, t1, c, profile, g) in configs() {
            let ray = Along::new(o, d).unwrap();
            let p = Profiled::along(&ray, t0, t1, c, g, &profile).unwrap();
            assert_eq!(p.sample(0.0).0, t0, "{what}");
            let (last, _) = p.sample(1.0 - 1e-16);
            assert!((last - t1).abs() <= 1e-6 * (t1 - t0), "{what}: {last}");
            let mut prev = t0;
            for i in 1..2000 {
                let (t, _) = p.sample(i as f64 / 2000.0);
                assert!(t >= prev, "{what}: not monotone at {i}");
                prev = t;
            }
        }
    }

    #[test]
    fn degenerate_rays_keep_the_plain_set_up() {
        let ray = Along::new(DVec3::ZERO, DVec3::X).unwrap();
        let one = &spot(-DVec3::Y, 90.0, 90.0, f64::INFINITY);
        // Through the light, an empty or infinite interval, a light that sends nothing (its
        // cone turned away, or all of the ray beyond its range), a profile that is not a
        // number.
        assert!(Profiled::along(&ray, 0.0, 4.0, DVec3::new(1.5, 0.0, 0.0), 0.3, one).is_none());
        assert!(Profiled::along(&ray, 0.0, 4.0, DVec3::new(1.5, 1e-12, 0.0), 0.3, one).is_none());
        assert!(Profiled::along(&ray, 2.0, 2.0, DVec3::Y, 0.3, one).is_none());
        assert!(Profiled::along(&ray, 0.0, f64::INFINITY, DVec3::Y, 0.3, one).is_none());
        let away = &spot(DVec3::Y, 5.0, 10.0, f64::INFINITY);
        assert!(Profiled::along(&ray, 0.0, 4.0, DVec3::Y, 0.3, away).is_none());
        let short = &spot(-DVec3::Y, 90.0, 90.0, 0.5);
        assert!(Profiled::along(&ray, 0.0, 4.0, DVec3::Y, 0.3, short).is_none());
        let nan = &spot(DVec3::NAN, 5.0, 10.0, f64::INFINITY);
        assert!(Profiled::along(&ray, 0.0, 4.0, DVec3::Y, 0.3, nan).is_none());
        assert!(Profiled::along(&ray, 0.0, 4.0, DVec3::Y, 0.3, one).is_some());
    }
}
