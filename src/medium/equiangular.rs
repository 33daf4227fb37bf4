//! Equiangular sampling (Kulla and Fajardo 2012) of a distance along a ray
//! towards a point `c` (a point light, a point of a line light), and clipping
//! a ray to a spot light's cone.
//!
//! With the ray `o + t d` in arc length `s = t |d|`, `delta` the arc length of
//! the foot of `c` on the ray and `D` the distance from `c` to the ray, the
//! substitution `s - delta = D tan(theta)` makes the `1 / r^2` of the light
//! uniform in `theta`:
//!
//! `pdf(s) = D / ((theta_b - theta_a) (D^2 + (s - delta)^2))`, `theta_{a,b} = atan((s_{0,1} - delta) / D)`.
//!
//! Numerics: `theta_b - theta_a` is one `atan2` (no difference of nearly equal
//! angles for a segment far from `c`), and the sample is
//! `s = s0 + (D^2 + A^2) tan(phi) / (D - A tan(phi))`, `A = s0 - delta`,
//! `phi = u (theta_b - theta_a)`: the addition formula of `tan` measured from
//! `s0`, exact at `u = 0`.
//!
//! Fallback near the point: when the ray passes through `c` or within
//! `1e-9 * max(|s0 - delta|, |s1 - delta|)` of it, `D` is floored to that
//! value, `D_e`. The sampler is then the same formula with `D_e`, pdf
//! proportional to `1 / (D_e^2 + (s - delta)^2)`: still a normalised density on
//! `[t0, t1]`, finite (at most `1 / ((theta_b - theta_a) D_e)` per metre) and
//! non-zero everywhere on it, so no estimator divides by a zero or infinite pdf.
//! [`sample`] and [`pdf`] apply the same floor, so they always agree.
//!
//! Times the phase function (`g != 0`, Henyey-Greenstein of that `g`): light scattered
//! at `o + t d` towards the ray's origin carries `HG(mu) / r^2`, with `mu` the cosine
//! between `d` and the direction to `c`, which is `-sin(theta)`. HG is proportional to
//! `k^(-3/2)`, `k = 1 + g^2 + 2 g sin(theta)`, whose integral in `theta` is an elliptic
//! one; `1 / k` has a closed form that inverts in closed form too. So the density in
//! `theta` is `1 / (Z k)`, and in arc length
//!
//! `pdf(s) = D / (Z (a r^2 + b x r))`, `x = s - delta`, `r = sqrt(D^2 + x^2)`,
//! `a = 1 + g^2`, `b = 2 g`, `c = 1 - g^2`, `Z = 2 (phi_b - phi_a) / c`,
//!
//! with `phi = atan((a tan(theta / 2) + b) / c)`. The weight `HG / pdf` then varies as
//! `k^(-1/2)`, within a factor `(1 + |g|) / (1 - |g|)` along the segment, where plain
//! equiangular sampling leaves the phase function's `((1 + |g|) / (1 - |g|))^3`: on a ray
//! through the light the relative standard deviation of the weight is 0.21 instead of 0.66
//! at `g = 0.3`, 0.32 instead of 1.20 at `g = 0.5`, 0.47 instead of 4.05 at `g = 0.9`.
//! `phi` spans less than `pi / 2`, so `phi_b - phi_a` is one `atan` of the tangents'
//! difference, and a sample is `tan(phi_a + u (phi_b - phi_a))` by the addition formula
//! (one `tan`, as plain equiangular sampling takes), then `tan(theta / 2) = (c tan(phi) -
//! b) / a` and `x = 2 D tan(theta / 2) / (1 - tan(theta / 2)^2)`. The set-up is plain
//! equiangular sampling in two places, whose numerics are exact:
//! - where the segment spans less than [`PHASE_MIN_SPAN`] of angle seen from `c`: the
//!   phase function varies by less than `2 |g|` times that along it (the test is on the
//!   angle's tangent, which saves the plain set-up's `atan2`);
//! - where the ray passes within [`PHASE_MIN_DIST_REL`] of the point, relative to its
//!   distance from the segment's ends: `1 - tan(theta / 2)^2` would lose its digits.
//!
//! [`Setup::new`] makes that choice once, for the sample and the pdf alike. With `g = 0`
//! every set-up is the plain one, bit for bit as before the phase function came in.
//!
//! `t1` must be finite: clip an escaping ray first (to the medium's bounds or a
//! spot light's cone with [`clip_to_cone`]), and cover the rest with another
//! strategy (free flight, through MIS).

use glam::DVec3;

use crate::math::elementary::atan2;

/// Relative distance below which the ray counts as passing through the point.
const FLOOR_REL: f64 = 1e-9;

/// Below this angle (radians) seen from the point, a segment's set-up leaves the phase
/// function out (see the module's doc).
pub const PHASE_MIN_SPAN: f64 = 1e-3;

/// Closer than this to the point, relative to the segment's ends, a ray's set-up leaves the
/// phase function out: there `tan(theta / 2)` is within that of -1 or 1 over nearly all the
/// segment, and `1 - tan(theta / 2)^2` would lose its digits.
pub const PHASE_MIN_DIST_REL: f64 = 1e-6;

/// The substitution of one (ray, interval, point, phase function): made once
/// ([`Setup::new`]), it serves the sample and the pdf at every later point (one `atan2`
/// or `atan`, where [`sample`] and [`pdf`] each take one).
#[derive(Clone, Copy, Debug)]
pub struct Setup {
    /// |d|: arc length per unit t.
    speed: f64,
    /// Arc length from `o` to the foot of `c`.
    delta: f64,
    /// Distance from `c` to the ray, floored.
    dist: f64,
    /// s0 - delta; with the phase function, tan(phi_a).
    a: f64,
    /// theta_b - theta_a, in (0, pi); with the phase function, phi_b - phi_a, in
    /// (0, pi / 2).
    span: f64,
    /// The phase function's g; 0: plain equiangular sampling.
    g: f64,
    /// With the phase function: the constants of the sample's tan(theta / 2) = (h0 + h1
    /// tan(u span)) / (1 - a tan(u span)) (h0 = tan(theta_a / 2)), the kernel's 2 g / (1 +
    /// g^2), and the pdf's numerator |d| D (1 - g^2) / ((1 + g^2) 2 span).
    h0: f64,
    h1: f64,
    kb: f64,
    norm: f64,
    /// The interval.
    t0: f64,
    t1: f64,
}

/// A ray prepared once for the set-ups of every light on one segment: its arc length per
/// unit t and its unit direction (`d / |d|`).
#[derive(Clone, Copy, Debug)]
pub struct Along {
    o: DVec3,
    speed: f64,
    dn: DVec3,
}

impl Along {
    /// The ray `o + t d`; None where `d` is zero or not finite.
    #[inline]
    pub fn new(o: DVec3, d: DVec3) -> Option<Along> {
        let speed = d.length();
        (speed > 0.0 && speed.is_finite()).then(|| Along {
            o,
            speed,
            dn: d / speed,
        })
    }

    /// The origin, the arc length per unit t and the unit direction.
    #[inline]
    pub fn parts(&self) -> (DVec3, f64, DVec3) {
        (self.o, self.speed, self.dn)
    }
}

/// The phase function's constants in the set-up, which depend on `g` alone: made once per
/// medium ([`Kernel::new`]) instead of once per light and segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kernel {
    g: f64,
    /// 1 + g^2, 2 g, 1 - g^2, their products (1 + g^2)(1 - g^2) and (1 - g^2)^2, and the
    /// ratios (1 - g^2) / (1 + g^2) and 2 g / (1 + g^2).
    ka: f64,
    kb: f64,
    kc: f64,
    kakc: f64,
    kc2: f64,
    gc: f64,
    gb: f64,
}

impl Kernel {
    /// The constants for Henyey-Greenstein's `g` (0: plain equiangular sampling).
    pub fn new(g: f64) -> Kernel {
        let (ka, kb, kc) = (1.0 + g * g, 2.0 * g, 1.0 - g * g);
        Kernel {
            g,
            ka,
            kb,
            kc,
            kakc: ka * kc,
            kc2: kc * kc,
            gc: kc / ka,
            gb: kb / ka,
        }
    }

    /// The phase function's g.
    pub fn g(&self) -> f64 {
        self.g
    }
}

fn setup(o: DVec3, d: DVec3, t0: f64, t1: f64, c: DVec3, g: f64) -> Option<Setup> {
    Setup::along(&Along::new(o, d)?, t0, t1, c, &Kernel::new(g))
}

impl Setup {
    /// The set-up of [`sample`] and [`pdf`] for these arguments, or `None` where
    /// [`sample`] gives `None`.
    pub fn new(o: DVec3, d: DVec3, t0: f64, t1: f64, c: DVec3, g: f64) -> Option<Setup> {
        setup(o, d, t0, t1, c, g)
    }

    /// [`Setup::new`] on a ray prepared once ([`Along`]) with the constants of its phase
    /// function ([`Kernel`]): the same bits.
    pub fn along(ray: &Along, t0: f64, t1: f64, c: DVec3, k: &Kernel) -> Option<Setup> {
        let (speed, dn, g) = (ray.speed, ray.dn, k.g);
        if !(t0.is_finite() && t1.is_finite() && t1 > t0) {
            return None;
        }
        let oc = c - ray.o;
        let delta = oc.dot(dn);
        let a = t0 * speed - delta;
        let b = t1 * speed - delta;
        let dist = oc.cross(dn).length().max(FLOOR_REL * a.abs().max(b.abs()));
        // theta_b - theta_a = atan2(D (b - a), D^2 + a b)
        let (sin_part, cos_part) = (dist * (t1 - t0) * speed, dist * dist + a * b);
        let near = dist <= PHASE_MIN_DIST_REL * a.abs().max(b.abs());
        // tan(theta_b - theta_a) < PHASE_MIN_SPAN: the phase function would vary by less
        // than 2 |g| times that (PHASE_MIN_SPAN is small, so it stands for its own atan).
        let narrow = cos_part > 0.0 && sin_part < PHASE_MIN_SPAN * cos_part;
        if g == 0.0 || narrow || near || !(g.abs() < 1.0) {
            let span = atan2(sin_part, cos_part);
            return (span > 0.0 && span.is_finite() && dist.is_finite()).then_some(Setup {
                speed,
                delta,
                dist,
                a,
                span,
                g: 0.0,
                h0: 0.0,
                h1: 0.0,
                kb: 0.0,
                norm: 0.0,
                t0,
                t1,
            });
        }
        // tan(theta / 2) = x / (r + D) at both ends, then tan(phi) = (k_a u + k_b) / k_c.
        let (ka, kb, kc) = (k.ka, k.kb, k.kc);
        let half = |x: f64| x / ((dist * dist + x * x).sqrt() + dist);
        let (ua, ub) = (half(a), half(b));
        let (pa, pb) = (ka * ua + kb, ka * ub + kb);
        // phi_b - phi_a = atan((B - A) / (1 + A B)), A = pa / kc, B = pb / kc; 1 + A B > 0
        // since phi spans less than pi / 2.
        let span_phi = (k.kakc * (ub - ua) / (k.kc2 + pa * pb)).atan();
        let tan_a = pa / kc;
        // tan(theta / 2) = (c tan(phi) - b) / a with tan(phi) = (A + tau) / (1 - A tau):
        // (ua + tau (c + b A) / a) / (1 - A tau), since (c A - b) / a = ua.
        let (gc, gb) = (k.gc, k.gb);
        (span_phi > 0.0 && span_phi.is_finite() && dist.is_finite()).then_some(Setup {
            speed,
            delta,
            dist,
            a: tan_a,
            span: span_phi,
            g,
            h0: ua,
            h1: gc + gb * tan_a,
            kb: gb,
            norm: speed * dist * gc / (2.0 * span_phi),
            t0,
            t1,
        })
    }

    /// The density per unit t at ray parameter t (inside the interval).
    #[inline]
    fn pdf_inside(&self, t: f64) -> f64 {
        let x = t * self.speed - self.delta;
        let r2 = self.dist * self.dist + x * x;
        if self.g == 0.0 {
            return self.speed * self.dist / (self.span * r2);
        }
        // D / (Z r^2 k), Z = 2 span / c, k = a + b x / r, a and b divided out.
        self.norm / (r2 + self.kb * x * r2.sqrt())
    }

    /// [`sample`] with this set-up: the same bits.
    #[inline]
    pub fn sample(&self, u: f64) -> (f64, f64) {
        let tan_phi = (u * self.span).tan();
        let (dist, a) = (self.dist, self.a);
        let t = if self.g == 0.0 {
            let s_rel = (dist * dist + a * a) * tan_phi / (dist - a * tan_phi);
            self.t0 + s_rel / self.speed
        } else {
            // tan(theta / 2) = n / m, then x = D tan(theta) = 2 D n m / (m^2 - n^2), the
            // difference of squares as a product (no cancellation where n -> +-m).
            let (n, m) = (self.h0 + tan_phi * self.h1, 1.0 - a * tan_phi);
            let x = 2.0 * dist * n * m / ((m - n) * (m + n));
            (self.delta + x) / self.speed
        };
        let t = t.clamp(self.t0, self.t1);
        (t, self.pdf_inside(t))
    }

    /// [`pdf`] with this set-up: the same bits.
    #[inline]
    pub fn pdf(&self, t: f64) -> f64 {
        if t >= self.t0 && t <= self.t1 {
            self.pdf_inside(t)
        } else {
            0.0
        }
    }
}

/// Samples `t` in `[t0, t1]` (finite) along `o + t d` with density proportional to `1 / |o + t d - c|^2`, times
/// `1 / (1 + g^2 - 2 g mu)` (`mu` the cosine between `d` and the direction to `c`; `g = 0`: plain equiangular
/// sampling), from a uniform `u` in [0, 1): returns `(t, pdf)`, the pdf per unit `t`. `None` if the interval is empty
/// or infinite or `d` is zero.
pub fn sample(
    o: DVec3,
    d: DVec3,
    t0: f64,
    t1: f64,
    c: DVec3,
    g: f64,
    u: f64,
) -> Option<(f64, f64)> {
    Some(setup(o, d, t0, t1, c, g)?.sample(u))
}

/// The density per unit `t` of [`sample`] at `t`; 0 outside `[t0, t1]` or where `sample` gives `None`.
pub fn pdf(o: DVec3, d: DVec3, t0: f64, t1: f64, c: DVec3, g: f64, t: f64) -> f64 {
    setup(o, d, t0, t1, c, g).map_or(0.0, |su| su.pdf(t))
}

/// The part of `[t0, t1]` (`t0` finite, `t1` may be `+inf`) of `o + t d` inside the cone of apex `apex`, unit axis
/// `axis` and half-angle `acos(cos_half)`, or `None` if it is empty.
///
/// A point `p` is inside when `(p - apex) . axis >= cos_half |p - apex|`. For half-angles up to 90 degrees
/// (`cos_half >= 0`, every spot light) the cone is convex and the part is one interval, found exactly. For wider
/// cones it can be two intervals: the hull of both is returned.
pub fn clip_to_cone(
    o: DVec3,
    d: DVec3,
    t0: f64,
    t1: f64,
    apex: DVec3,
    axis: DVec3,
    cos_half: f64,
) -> Option<(f64, f64)> {
    if !(t0.is_finite() && t1 > t0) {
        return None;
    }
    // Measured from the line's point nearest the apex, tc: from an origin far from the
    // apex, f's coefficients are of the order of that distance squared while f itself is of
    // the order of the line's distance D from the apex squared near it, and for D below the
    // square root of epsilon times the distance the roots there were lost (a ray from 27 m
    // away, drawn towards a point 1e-8 m from the apex, was inside the cone for one clip and
    // outside for another: one sample of 1e5 in a pixel of 4e-3). From the nearest point
    // the coefficients are of the order of D^2 and 1.
    let tc = {
        let d2 = d.length_squared();
        if d2 > 0.0 {
            (apex - o).dot(d) / d2
        } else {
            0.0
        }
    };
    // t1 > t0 (above), so the clamp's bounds are ordered; t1 may be +inf.
    let tc = if tc.is_finite() { tc.clamp(t0, t1) } else { t0 };
    let (lo, hi) = (t0, t1);
    let (o, t0, t1) = (o + d * tc, t0 - tc, t1 - tc);
    let shift = |part: Option<(f64, f64)>| {
        let (a, b) = part?;
        let (a, b) = ((a + tc).max(lo), (b + tc).min(hi));
        (b > a).then_some((a, b))
    };
    let inside = |t: f64| {
        let v = o + d * t - apex;
        v.dot(axis) >= cos_half * v.length()
    };
    // Where the inside test can change: roots of f(t) = (v.axis)^2 - cos^2 |v|^2 (the double cone) and of v.axis
    let w = o - apex;
    let (da, wa) = (d.dot(axis), w.dot(axis));
    let c2 = cos_half * cos_half;
    let qa = da * da - c2 * d.length_squared();
    let qb = da * wa - c2 * d.dot(w);
    let qc = wa * wa - c2 * w.length_squared();
    if cos_half > 0.0
        && qa != 0.0
        && let Some(part) = convex_part(t0, t1, (qa, qb, qc), da, inside)
    {
        return shift(part);
    }
    shift(any_part(t0, t1, (qa, qb, qc), (da, wa), inside))
}

/// [`clip_to_cone`] for any cone: the cuts (the roots of f and of v . axis) inside the
/// interval, sorted, and one point of each piece between them tested.
fn any_part(
    t0: f64,
    t1: f64,
    (qa, qb, qc): (f64, f64, f64),
    (da, wa): (f64, f64),
    inside: impl Fn(f64) -> bool,
) -> Option<(f64, f64)> {
    let mut cuts = [f64::NAN; 3];
    if qa == 0.0 {
        if qb != 0.0 {
            cuts[0] = -qc / (2.0 * qb);
        }
    } else {
        let disc = qb * qb - qa * qc;
        if disc >= 0.0 {
            // Stable roots of qa t^2 + 2 qb t + qc
            let q = -(qb + disc.sqrt().copysign(qb));
            if q == 0.0 {
                cuts[0] = -qb / qa;
            } else {
                cuts[0] = q / qa;
                cuts[1] = qc / q;
            }
        }
    }
    if da != 0.0 {
        cuts[2] = -wa / da;
    }
    // The interval's ends and the cuts inside it, sorted (no allocation: this runs per
    // sample).
    let mut buf = [t0, t1, f64::NAN, f64::NAN, f64::NAN];
    let mut n = 2;
    for &t in &cuts {
        if t > t0 && t < t1 {
            buf[n] = t;
            n += 1;
        }
    }
    let points = &mut buf[..n];
    points.sort_by(f64::total_cmp);
    // Test one point inside each piece between cuts; keep the hull of the pieces inside
    let mut hull: Option<(f64, f64)> = None;
    for pair in points.windows(2) {
        let (x, y) = (pair[0], pair[1]);
        if y <= x {
            continue;
        }
        let mid = if y.is_finite() {
            0.5 * (x + y)
        } else {
            x + x.abs().max(1.0)
        };
        if inside(mid) {
            hull = Some(hull.map_or((x, y), |(lo, _)| (lo, y)));
        }
    }
    hull
}

/// [`clip_to_cone`] for a cone narrower than a half-space (`cos_half > 0`), from the roots
/// of f(t) = qa t^2 + 2 qb t + qc (qa != 0) alone, without sorting the cuts or testing a
/// point of each piece: the cone's inside is then the part of the line where f >= 0 in the
/// forward nappe (v . axis >= 0), one interval. Where the line's direction lies inside the
/// cone's angle (qa > 0) f >= 0 outside the roots, and the forward nappe holds the far side
/// for `da` = d . axis > 0, the near side otherwise (f < 0 where v . axis = 0, so the roots
/// are real). Where it lies outside (qa < 0) f >= 0 between them, in one nappe, which the
/// inside test at the midpoint tells (the test itself, not the sign of v . axis: about the
/// apex the roots are a double root's, off by the square root of epsilon, and only the
/// test tells a sliver of rounding from the cone). Some(None): empty. None: rounding left a
/// case for the general code (roots not real where they must be).
#[inline]
fn convex_part(
    t0: f64,
    t1: f64,
    (qa, qb, qc): (f64, f64, f64),
    da: f64,
    inside: impl Fn(f64) -> bool,
) -> Option<Option<(f64, f64)>> {
    let disc = qb * qb - qa * qc;
    if !(disc >= 0.0) {
        // qa < 0: f < 0 everywhere, nothing inside; qa > 0: impossible but by rounding.
        return (qa < 0.0).then_some(None);
    }
    let q = -(qb + disc.sqrt().copysign(qb));
    if q == 0.0 {
        return None;
    }
    let (r0, r1) = (q / qa, qc / q);
    let (lo, hi) = if r0 <= r1 { (r0, r1) } else { (r1, r0) };
    let (a, b) = if qa > 0.0 {
        if da > 0.0 {
            (hi, f64::INFINITY)
        } else {
            (f64::NEG_INFINITY, lo)
        }
    } else {
        if !inside(0.5 * (lo + hi)) {
            return Some(None);
        }
        (lo, hi)
    };
    let (a, b) = (a.max(t0), b.min(t1));
    Some((b > a).then_some((a, b)))
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{Rng, assert_chi_square, integrate};
    use super::*;

    /// (o, d, t0, t1, c) configurations, each with a note.
    fn configs() -> Vec<(&'static str, DVec3, DVec3, f64, f64, DVec3)> {
        let o = DVec3::new(0.0, 1.0, 0.0);
        vec![
            (
                "foot inside",
                o,
                DVec3::X,
                0.0,
                10.0,
                DVec3::new(3.0, 2.0, 0.5),
            ),
            (
                "foot before",
                o,
                DVec3::X,
                0.0,
                10.0,
                DVec3::new(-4.0, 1.5, 0.0),
            ),
            (
                "foot after, non-unit d",
                o,
                DVec3::new(0.0, 0.0, 2.5),
                0.5,
                3.0,
                DVec3::new(0.2, 1.0, 12.0),
            ),
            (
                "close to the ray",
                o,
                DVec3::X,
                0.0,
                4.0,
                DVec3::new(1.0, 1.0 + 1e-3, 0.0),
            ),
            (
                "far segment",
                o,
                DVec3::X,
                1e4,
                1e4 + 10.0,
                DVec3::new(0.0, 2.0, 0.0),
            ),
            (
                "through the point",
                o,
                DVec3::X,
                0.0,
                4.0,
                DVec3::new(1.33, 1.0, 0.0),
            ),
            (
                "below the floor",
                o,
                DVec3::X,
                0.0,
                4.0,
                DVec3::new(2.27, 1.0 + 1e-12, 0.0),
            ),
            (
                "on the line, outside",
                o,
                DVec3::X,
                1.0,
                3.0,
                DVec3::new(-0.5, 1.0, 0.0),
            ),
        ]
    }

    /// The phase functions' g the tests run with: 0 is plain equiangular sampling.
    const GS: [f64; 6] = [0.0, 0.3, -0.5, 0.9, -0.97, 0.999];

    #[test]
    fn pdf_integrates_to_one_and_is_finite() {
        for g in GS {
            for (what, o, d, t0, t1, c) in configs() {
                let total = integrate(|t| pdf(o, d, t0, t1, c, g, t), t0, t1, 1e-13);
                assert!(
                    (total - 1.0).abs() < 1e-10,
                    "{what}, g {g}: integral {total}"
                );
                for i in 0..=1000 {
                    let t = t0 + (t1 - t0) * i as f64 / 1000.0;
                    let p = pdf(o, d, t0, t1, c, g, t);
                    assert!(p.is_finite() && p > 0.0, "{what}, g {g}: pdf({t}) = {p}");
                }
                assert_eq!(pdf(o, d, t0, t1, c, g, t1 + 1.0), 0.0);
            }
            // Exactly at the point the floored pdf is finite
            let p = pdf(
                DVec3::ZERO,
                DVec3::X,
                0.0,
                4.0,
                DVec3::new(1.5, 0.0, 0.0),
                g,
                1.5,
            );
            assert!(p.is_finite() && p > 0.0, "g {g}");
        }
    }

    #[test]
    fn the_pdf_is_proportional_to_the_inverse_square_times_the_phase_kernel() {
        // pdf(t) |p - c|^2 (1 + g^2 - 2 g mu) is one constant along the segment, mu the
        // cosine between d and the direction from p = o + t d to c, by plain vector
        // geometry; with the integral of 1 above this is the density. (Where the set-up
        // left the phase function out, g counts as 0.)
        for g in GS {
            for (what, o, d, t0, t1, c) in configs() {
                let su = setup(o, d, t0, t1, c, g).unwrap();
                let g_used = su.g;
                let plain = [
                    "far segment",
                    "through the point",
                    "below the floor",
                    "on the line, outside",
                ];
                if !plain.contains(&what) {
                    assert_eq!(g_used, g, "{what}: the phase function left out");
                }
                let value = |t: f64| {
                    let v = c - (o + d * t);
                    let mu = v.normalize().dot(d.normalize());
                    su.pdf(t) * v.length_squared() * (1.0 + g_used * g_used - 2.0 * g_used * mu)
                };
                let first = value(t0 + 1e-3 * (t1 - t0));
                for i in 1..=200 {
                    let t = t0 + (t1 - t0) * i as f64 / 200.0;
                    let v = value(t);
                    if what == "through the point" || what == "below the floor" {
                        // The floor replaces D: proportional to 1 / (D_e^2 + x^2) instead.
                        continue;
                    }
                    assert!(
                        (v / first - 1.0).abs() < 1e-9,
                        "{what}, g {g}: pdf r^2 k = {v} at t = {t}, {first} at the start"
                    );
                }
            }
        }
    }

    #[test]
    fn histograms_match_pdf() {
        let n = 100_000;
        let bins = 40;
        for (j, g) in GS.into_iter().enumerate() {
            for (k, (what, o, d, t0, t1, c)) in configs().into_iter().enumerate() {
                // Bin edges roughly equal in angle seen from c (textbook delta + D tan(theta)), so that the
                // spikes of the near-point cases spread over many bins; the masses come from the pdf alone
                let su = setup(o, d, t0, t1, c, 0.0).unwrap();
                let theta_a = (su.a / su.dist).atan();
                let mut edges: Vec<f64> = (0..=bins)
                    .map(|i| {
                        let theta = theta_a + su.span * i as f64 / bins as f64;
                        ((su.delta + su.dist * theta.tan()) / su.speed).clamp(t0, t1)
                    })
                    .collect();
                (edges[0], edges[bins]) = (t0, t1);
                let mut rng = Rng::new(70 + k as u64 + 100 * j as u64);
                let mut counts = vec![0.0; bins];
                for _ in 0..n {
                    let (t, p) = sample(o, d, t0, t1, c, g, rng.uniform()).unwrap();
                    assert!(t >= t0 && t <= t1, "{what}, g {g}: t={t}");
                    assert!(
                        (p - pdf(o, d, t0, t1, c, g, t)).abs() <= 1e-12 * p,
                        "{what}, g {g}: returned pdf"
                    );
                    let bin = edges.partition_point(|&e| e <= t).clamp(1, bins) - 1;
                    counts[bin] += 1.0;
                }
                let expected: Vec<f64> = edges
                    .windows(2)
                    .map(|e| {
                        n as f64 * integrate(|t| pdf(o, d, t0, t1, c, g, t), e[0], e[1], 1e-12)
                    })
                    .collect();
                assert_chi_square(&counts, &expected, &format!("{what}, g {g}"));
            }
        }
    }

    #[test]
    fn samples_are_monotone_and_exact_at_ends() {
        for g in GS {
            for (what, o, d, t0, t1, c) in configs() {
                let (first, _) = sample(o, d, t0, t1, c, g, 0.0).unwrap();
                if g == 0.0 {
                    assert_eq!(first, t0, "{what}");
                } else {
                    assert!(
                        (first - t0).abs() <= 1e-9 * (t1 - t0),
                        "{what}, g {g}: {first}"
                    );
                }
                let (last, _) = sample(o, d, t0, t1, c, g, 1.0 - 1e-16).unwrap();
                assert!(
                    (last - t1).abs() <= 1e-5 * (t1 - t0),
                    "{what}, g {g}: u -> 1 gives {last}"
                );
                let mut prev = t0;
                for i in 1..2000 {
                    let (t, _) = sample(o, d, t0, t1, c, g, i as f64 / 2000.0).unwrap();
                    assert!(
                        t >= prev,
                        "{what}, g {g}: not monotone at u={}",
                        i as f64 / 2000.0
                    );
                    prev = t;
                }
            }
            assert!(sample(DVec3::ZERO, DVec3::X, 0.0, f64::INFINITY, DVec3::Y, g, 0.5).is_none());
            assert!(sample(DVec3::ZERO, DVec3::X, 2.0, 2.0, DVec3::Y, g, 0.5).is_none());
            assert!(sample(DVec3::ZERO, DVec3::ZERO, 0.0, 1.0, DVec3::Y, g, 0.5).is_none());
        }
    }

    #[test]
    fn the_phase_product_cuts_the_weights_spread_as_the_closed_form_says() {
        // On a ray through a point light (seen from far on both sides), the weight
        // HG(mu) / (r^2 pdf) of each technique by quadrature, against the module doc's
        // figures: relative standard deviations 0.66 -> 0.21 (g 0.3), 1.20 -> 0.32 (0.5).
        let (o, d, c) = (
            DVec3::new(-1e3, 0.0, 0.0),
            DVec3::X,
            DVec3::new(0.0, 1e-2, 0.0),
        );
        let (t0, t1) = (0.0, 2e3);
        for (g, plain_sd, product_sd) in [(0.3, 0.66, 0.21), (0.5, 1.20, 0.32)] {
            let hg = |mu: f64| {
                (1.0 - g * g)
                    / (4.0 * std::f64::consts::PI * (1.0 + g * g - 2.0 * g * mu).powf(1.5))
            };
            let rel_sd = |g_su: f64| {
                let su = setup(o, d, t0, t1, c, g_su).unwrap();
                // E_p[w^2] / E_p[w]^2 - 1 with w = f / p: the integrals of f^2 / p and f,
                // in theta (the substitution spreads the spike).
                let n = 200_000;
                let (mut m1, mut m2) = (0.0, 0.0);
                for i in 0..n {
                    let theta = -std::f64::consts::FRAC_PI_2
                        + std::f64::consts::PI * (i as f64 + 0.5) / n as f64;
                    let t = 1e3 + 1e-2 * theta.tan();
                    if !(t > t0 && t < t1) {
                        continue;
                    }
                    let v = c - (o + d * t);
                    let f = hg(v.normalize().dot(d)) / v.length_squared();
                    let dt = 1e-2 / theta.cos().powi(2) * std::f64::consts::PI / n as f64;
                    m1 += f * dt;
                    m2 += f * f / su.pdf(t) * dt;
                }
                (m2 / (m1 * m1) - 1.0).sqrt()
            };
            let (plain, product) = (rel_sd(0.0), rel_sd(g));
            assert!((plain - plain_sd).abs() < 0.01, "g {g}: plain {plain}");
            assert!(
                (product - product_sd).abs() < 0.01,
                "g {g}: product {product}"
            );
        }
    }

    #[test]
    fn the_convex_cones_roots_give_the_general_codes_part() {
        // The same rays through narrow and wide convex cones, by the roots and by the
        // sorted cuts: the same interval (ends within rounding), or none for both.
        let mut rng = Rng::new(22);
        let (mut fast, mut nonempty) = (0, 0);
        for i in 0..100_000 {
            let o = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 6.0 - 3.0;
            let apex = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0 - 1.0;
            let axis = rng.unit_vector();
            // Some rays aimed at the apex, or along the axis.
            let d = match i % 4 {
                0 => (apex - o).normalize(),
                1 => axis * (if rng.uniform() < 0.5 { 1.0 } else { -1.0 }),
                _ => rng.unit_vector() * (0.5 + rng.uniform()),
            };
            let cos_half = [0.999, 0.9, 0.5, 0.05][i % 4 / 2 + (i / 4) % 3];
            let (t0, t1) = if i % 5 == 0 {
                (0.0, f64::INFINITY)
            } else {
                (rng.uniform(), 1.0 + 9.0 * rng.uniform())
            };
            let inside = |t: f64| {
                let v = o + d * t - apex;
                v.dot(axis) >= cos_half * v.length()
            };
            let w = o - apex;
            let (da, wa) = (d.dot(axis), w.dot(axis));
            let c2 = cos_half * cos_half;
            let q = (
                da * da - c2 * d.length_squared(),
                da * wa - c2 * d.dot(w),
                wa * wa - c2 * w.length_squared(),
            );
            let general = any_part(t0, t1, q, (da, wa), inside);
            let Some(by_roots) = convex_part(t0, t1, q, da, inside) else {
                continue;
            };
            fast += 1;
            nonempty += usize::from(general.is_some());
            // Rays through the apex meet it at a double root: ends agree to about the square
            // root of epsilon there.
            let close = |a: f64, b: f64| a == b || (a - b).abs() <= 1e-6 * (1.0 + a.abs());
            let agree = match (general, by_roots) {
                (Some((a, b)), Some((c, e))) => close(a, c) && close(b, e),
                (None, None) => true,
                // A sliver at a tangent or about the apex (a double root, so rounding of order
                // the square root of epsilon), within rounding of empty.
                (Some((a, b)), None) | (None, Some((a, b))) => b - a <= 1e-6 * (1.0 + a.abs()),
            };
            assert!(
                agree,
                "o={o} d={d} apex={apex} axis={axis} cos={cos_half} [{t0}, {t1}]: general {general:?}, roots {by_roots:?}"
            );
        }
        // Rays aimed at the apex inside the cone's angle have a double root there, which
        // rounding can make complex: the general code takes those.
        assert!(
            fast > 97_000 && nonempty > 20_000,
            "{fast} by roots, {nonempty} not empty"
        );
    }

    #[test]
    fn cone_clip_against_brute_force() {
        let mut rng = Rng::new(21);
        let (mut some, mut partial) = (0, 0);
        for _ in 0..400 {
            let o = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 6.0 - 3.0;
            let d = rng.unit_vector() * (0.5 + rng.uniform());
            let apex = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 2.0 - 1.0;
            let axis = rng.unit_vector();
            let cos_half = rng.uniform().max(0.05);
            let (t0, t1) = (0.0, 10.0);
            let clip = clip_to_cone(o, d, t0, t1, apex, axis, cos_half);
            some += usize::from(clip.is_some());
            partial += usize::from(clip.is_some_and(|(a, b)| a > t0 || b < t1));
            let n = 4000;
            for i in 0..n {
                let t = t0 + (t1 - t0) * (i as f64 + 0.5) / n as f64;
                let v = o + d * t - apex;
                let inside = v.dot(axis) >= cos_half * v.length();
                let in_clip = clip.is_some_and(|(a, b)| t >= a && t <= b);
                let near = clip.is_some_and(|(a, b)| (t - a).abs() < 1e-7 || (t - b).abs() < 1e-7);
                assert!(
                    inside == in_clip || near,
                    "o={o} d={d} apex={apex} axis={axis} cos={cos_half} t={t} clip={clip:?}"
                );
            }
        }
        assert!(
            some > 50 && partial > 30,
            "few cone crossings: {some}, {partial}"
        );
        // Infinite rays: along the axis from behind the apex, and across a narrow cone
        let clip = clip_to_cone(
            DVec3::new(0.0, -2.0, 0.0),
            DVec3::Y,
            0.0,
            f64::INFINITY,
            DVec3::ZERO,
            DVec3::Y,
            0.9,
        );
        assert_eq!(clip, Some((2.0, f64::INFINITY)));
        let (a, b) = clip_to_cone(
            DVec3::new(-5.0, 4.0, 0.0),
            DVec3::X,
            0.0,
            f64::INFINITY,
            DVec3::ZERO,
            DVec3::Y,
            0.8,
        )
        .unwrap();
        // Crosses |x| <= 4 * tan(acos(0.8)) = 3 at y = 4
        assert!(
            (a - 2.0).abs() < 1e-12 && (b - 8.0).abs() < 1e-12,
            "({a}, {b})"
        );
        assert!(
            clip_to_cone(
                DVec3::new(-5.0, -4.0, 0.0),
                DVec3::X,
                0.0,
                f64::INFINITY,
                DVec3::ZERO,
                DVec3::Y,
                0.8
            )
            .is_none()
        );
    }

    /// A line far from the apex passing within D of it, at right angles to the axis through
    /// the point D down the axis: its part inside the cone is |s| <= D tan(half) about that
    /// point, exactly. From 27 m away the clip once lost it for D below about 3e-7 m (f's
    /// coefficients there are some 700, f itself D^2), so that one clip of a ray drawn
    /// towards a point near a spot's apex found the cone and another did not.
    #[test]
    fn a_line_passing_next_to_the_apex_from_far_away_keeps_its_part_inside() {
        let apex = DVec3::new(0.3, 4.0, -0.2);
        let axis = DVec3::new(0.0, -1.0, 0.0);
        let half = 24f64.to_radians();
        let u = DVec3::new(1.0, 0.0, 0.5).normalize();
        for dist in [1e-2, 1e-4, 1e-6, 1e-8, 1e-10] {
            let q = apex + axis * dist;
            let o = q - u * 27.0;
            let (a, b) = clip_to_cone(o, u, 0.0, f64::INFINITY, apex, axis, half.cos())
                .unwrap_or_else(|| panic!("D = {dist}: no part inside"));
            let w = dist * half.tan();
            assert!(
                ((b - a) / (2.0 * w) - 1.0).abs() < 1e-3,
                "D = {dist}: length {} against {}",
                b - a,
                2.0 * w
            );
            assert!(
                ((a + b) / 2.0 - 27.0).abs() < 1e-3 * w + 1e-13,
                "D = {dist}: centre {}",
                (a + b) / 2.0
            );
            // The same line with a direction of another length, and started beyond the
            // apex on an interval that ends before it: nothing there.
            let (a2, b2) =
                clip_to_cone(o, u * 2.5, 0.0, f64::INFINITY, apex, axis, half.cos()).unwrap();
            assert!(
                ((b2 - a2) * 2.5 / (2.0 * w) - 1.0).abs() < 1e-3,
                "D = {dist}, |d| = 2.5"
            );
            assert_eq!(clip_to_cone(o, u, 0.0, 26.0, apex, axis, half.cos()), None);
        }
    }
}
