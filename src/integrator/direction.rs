//! The continuation direction at a scattering event: the BSDF or phase sampler mixed with
//! densities aimed at the lights (`direction_sampling = "mixture"`), and with cones towards
//! bright spheres (`lit_sphere_sampling`, [`Cones`]).
//!
//! Why: at a vertex c the next segment gathers the light scattered along it by equiangular
//! samples, whose estimate for a ray at angle theta from the direction to a light at
//! distance L goes as 1 / (L sin theta). With directions from the BSDF or phase function
//! alone its second moment, the integral of dtheta / sin theta, diverges: fog lit by light
//! that scattered once near a light is speckled at any sample count. A density with a
//! 1 / theta pole at the light removes the divergence.
//!
//! The densities, about the vertex c:
//! - point lights: the isotropic case of joint importance
//!   sampling (Georgiev, Krivanek, Hachisuka, Nowrouzezahrai and Jarosz 2013). In an
//!   unbounded medium the integral over t of 1 / |c + t w - a|^2 is (pi - theta) /
//!   (L sin theta), and over all directions it is pi^3 / L, so
//!   `p(w) = (pi - theta) / (pi^3 sin theta)` is normalised, and the geometric part of the
//!   estimator is bounded by pi^3 / L. Sampled by `theta = pi (1 - sqrt(1 - u1))`,
//!   `phi = 2 pi u2`.
//! - spot lights, aimed at the beam: a point x drawn in the cone (directions uniform in
//!   its solid angle Omega, distance r from the apex uniform in [0, R], R four times the
//!   apex's distance from c, or less where the beam leaves the medium's box sooner
//!   ([`beam_reach`]): density 1 / (Omega R r^2) per volume, the inverse square of the
//!   apex), and w towards it. Its density is the integral along the ray c + t w,
//!   through the cone and the ball r < R, of t^2 / (Omega R r^2), in closed form
//!   (`t - delta = u`, `D` the apex's distance from the ray's line):
//!   `u - (D^2 - delta^2) / D atan(u / D) + delta ln(D^2 + u^2)`. It is the in-scattering
//!   potential of the beam along each ray (without its falloff), so it holds the 1 / theta
//!   pole at the apex, but only for rays that cross the beam: aiming at the apex alone
//!   spends most directions on rays that miss the cone.
//! - line lights, aimed at the segment: in spherical coordinates about the segment's axis
//!   e (polar angle beta from e, azimuth phi measured from the plane of c and the
//!   segment), the segment is the arc phi = 0, beta in [beta_b, beta_a]. The light
//!   scattered along a ray from c has a logarithmic singularity on that arc, so beta is
//!   uniform on the arc (the segment's points with pdf ~ 1 / r^2) and phi has density
//!   `ln(pi / |phi|) / (2 pi)` (|phi| = pi u1 u2: the product of two uniforms has density
//!   -ln x): `p(w) = ln(pi / |phi|) / (2 pi (beta_a - beta_b) sin beta)`.
//!
//! The mixture is `p_mix = alpha p_f + (1 - alpha) sum_k P_k p_k`, and the path's weight
//! is f / p_mix whichever technique drew the direction (the one-sample balance heuristic:
//! unbiased, no other weights, nothing clamped). P_k is half in proportion to each light's
//! unoccluded in-scattering potential at c (intensity times the integral of 1 / distance
//! over the emitter) and half uniform, so no light that is in the mixture is left with a
//! vanishing share of its pole. A density is +inf only for a direction exactly at a light
//! (theta = 0, phi = 0): p_mix is then +inf and the weight f / p_mix is 0, never inf / inf.

use std::f64::consts::PI;

use glam::DVec3;

use crate::light::Light;
use crate::math::elementary::atan2;

/// The fraction of continuations drawn by the BSDF or phase function in a mixture.
pub const BSDF_FRACTION: f64 = 0.5;

/// An orthonormal basis (s, t) completing the unit vector n (Duff et al. 2017).
#[inline]
pub(crate) fn basis(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// The density per steradian of directions w about the unit `axis`, (pi - theta) /
/// (pi^3 sin theta), theta the angle between them. +inf at theta = 0.
#[inline]
pub fn point_pdf(axis: DVec3, w: DVec3) -> f64 {
    let sin = axis.cross(w).length();
    // pi - theta, the angle from the antipode, taken as that angle itself: near the
    // antipode pi - atan2(sin, cos) would be a difference of nearly equal numbers.
    let from_antipode = atan2(sin, -axis.dot(w));
    from_antipode / (PI * PI * PI * sin)
}

/// A direction from [`point_pdf`] about the unit `axis`, from two uniforms.
#[inline]
pub fn point_sample(axis: DVec3, u1: f64, u2: f64) -> DVec3 {
    // theta = pi (1 - sqrt(1 - u1)), written without cancellation for small u1.
    let theta = PI * u1 / (1.0 + (1.0 - u1).sqrt());
    let (sin_t, cos_t) = theta.sin_cos();
    let (sin_p, cos_p) = (2.0 * PI * u2).sin_cos();
    let (s, t) = basis(axis);
    (s * (sin_t * cos_p) + t * (sin_t * sin_p) + axis * cos_t).normalize()
}

/// A line light's segment as seen from a vertex c: the frame of the arc density.
#[derive(Clone, Copy, Debug)]
pub struct SegmentView {
    /// The segment's unit axis, a -> b.
    e: DVec3,
    /// From c towards the segment's line, perpendicular to it.
    n1: DVec3,
    /// e x n1.
    n2: DVec3,
    /// The polar angle (from e) of b, the smaller of the two, as the point (x, y) = (len -
    /// delta, h) whose angle it is: the sampler alone takes the angle, and most views
    /// serve only densities.
    beta_b_at: (f64, f64),
    /// beta_a - beta_b: the angle the segment subtends at c, in (0, pi).
    span: f64,
    /// cos beta_b and cos beta_a (the larger and the smaller): the arc's range of e . w,
    /// which [`SegmentView::pdf`] tests without an angle.
    cos_b: f64,
    cos_a: f64,
}

impl SegmentView {
    /// The view of the segment [a, b] from c; None when c is on the segment's line (the
    /// segment is seen edge-on: a set of vertices of measure zero).
    pub fn new(c: DVec3, a: DVec3, b: DVec3) -> Option<SegmentView> {
        Self::with_integral(c, a, b).map(|(view, _)| view)
    }

    /// [`SegmentView::new`] and the integral of 1 / |c - y| over the segment's points y
    /// (the line light's potential at c), from the same distances: asinh((len - delta) /
    /// h) - asinh(-delta / h) = ln(((len - delta) + |b - c|) / (|a - c| - delta)), each of
    /// the two sums written as h^2 over its conjugate where it would cancel.
    pub fn with_integral(c: DVec3, a: DVec3, b: DVec3) -> Option<(SegmentView, f64)> {
        let ab = b - a;
        let len = ab.length();
        if !(len > 0.0) {
            return None;
        }
        let e = ab / len;
        let ca = c - a;
        let delta = ca.dot(e);
        let perp = ca - e * delta;
        let h = perp.length();
        if !(h > 1e-9 * len.max(ca.length())) || !h.is_finite() {
            return None;
        }
        let n1 = -perp / h;
        let n2 = e.cross(n1);
        let (va, vb) = (a - c, b - c);
        let span = atan2(va.cross(vb).length(), va.dot(vb));
        // cos beta at the ends: e . (a - c) / |a - c| and e . (b - c) / |b - c|.
        let (ra, rb) = (va.length(), vb.length());
        let cos_a = -delta / ra;
        let cos_b = (len - delta) / rb;
        let to_b = len - delta;
        let up = if to_b >= 0.0 {
            to_b + rb
        } else {
            h * h / (rb - to_b)
        };
        let down = if delta <= 0.0 {
            ra - delta
        } else {
            h * h / (ra + delta)
        };
        let integral = (up / down).ln();
        (span > 0.0 && span.is_finite()).then_some((
            SegmentView {
                e,
                n1,
                n2,
                beta_b_at: (to_b, h),
                span,
                cos_b,
                cos_a,
            },
            integral,
        ))
    }

    /// A direction from the arc density, from three uniforms (u1 gives both beta and the
    /// side of the arc's plane: its two halves are each uniform).
    #[inline]
    pub fn sample(&self, u1: f64, u2: f64, u3: f64) -> DVec3 {
        let beta = self.beta_b() + (u1 * 2.0).fract() * self.span;
        let x = u2 * u3;
        let phi = if u1 < 0.5 { PI * x } else { -PI * x };
        let (sin_b, cos_b) = beta.sin_cos();
        let (sin_p, cos_p) = phi.sin_cos();
        (self.e * cos_b + (self.n1 * cos_p + self.n2 * sin_p) * sin_b).normalize()
    }

    /// The polar angle of b.
    #[inline]
    fn beta_b(&self) -> f64 {
        atan2(self.beta_b_at.1, self.beta_b_at.0)
    }

    /// The density per steradian of [`SegmentView::sample`] at the unit direction w.
    #[inline]
    pub fn pdf(&self, w: DVec3) -> f64 {
        // beta in [beta_b, beta_b + span], by its cosine (decreasing in beta on [0, pi]).
        let cos = self.e.dot(w);
        if !(cos <= self.cos_b && cos >= self.cos_a) {
            return 0.0;
        }
        let sin_b = self.e.cross(w).length();
        let phi = atan2(w.dot(self.n2), w.dot(self.n1)).abs();
        if phi >= PI {
            return 0.0;
        }
        (PI / phi).ln() / (2.0 * PI * self.span * sin_b)
    }
}

/// A spot light's beam as seen from a vertex c: the cone of apex `apex`, unit `axis` and
/// half-angle acos(`cos_half`), truncated at distance `radius` from the apex.
#[derive(Clone, Copy, Debug)]
pub struct BeamView {
    c: DVec3,
    apex: DVec3,
    axis: DVec3,
    cos_half: f64,
    radius: f64,
}

impl BeamView {
    /// The beam from c, truncated at four times the apex's distance, or at `reach` (the
    /// farthest its light can scatter: [`beam_reach`]) if that is nearer; None when c is at
    /// the apex, the cone is empty or nothing of it is in reach.
    pub fn new(c: DVec3, apex: DVec3, axis: DVec3, cos_half: f64, reach: f64) -> Option<BeamView> {
        let dist = (apex - c).length();
        let radius = (4.0 * dist).min(reach);
        (dist > 0.0 && dist.is_finite() && cos_half < 1.0 && radius > 0.0).then_some(BeamView {
            c,
            apex,
            axis,
            cos_half,
            radius,
        })
    }

    /// A direction towards a point of the beam, from three uniforms; None in the
    /// measure-zero case that the point is c itself.
    #[inline]
    pub fn sample(&self, u1: f64, u2: f64, u3: f64) -> Option<DVec3> {
        let cos_t = 1.0 - u1 * (1.0 - self.cos_half);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (sin_p, cos_p) = (2.0 * PI * u2).sin_cos();
        let (s, t) = basis(self.axis);
        let v = s * (sin_t * cos_p) + t * (sin_t * sin_p) + self.axis * cos_t;
        let x = self.apex + v * (self.radius * u3);
        let to = x - self.c;
        let len = to.length();
        (len > 0.0).then(|| to / len)
    }

    /// The density per steradian of [`BeamView::sample`] at the unit direction w.
    #[inline]
    pub fn pdf(&self, w: DVec3) -> f64 {
        let omega = 2.0 * PI * (1.0 - self.cos_half);
        // The ray's part inside the ball r < radius ...
        let oc = self.c - self.apex;
        let b = oc.dot(w);
        let disc = b * b - (oc.length_squared() - self.radius * self.radius);
        if !(disc > 0.0) {
            return 0.0;
        }
        let sq = disc.sqrt();
        let (ball0, ball1) = ((-b - sq).max(0.0), -b + sq);
        if !(ball1 > ball0) {
            return 0.0;
        }
        // ... and inside the cone.
        let Some((t0, t1)) = crate::medium::equiangular::clip_to_cone(
            self.c,
            w,
            ball0,
            ball1,
            self.apex,
            self.axis,
            self.cos_half,
        ) else {
            return 0.0;
        };
        // The integral of t^2 / r^2 over [t0, t1], with u = t - delta.
        let delta = (self.apex - self.c).dot(w);
        let d2 = (self.apex - self.c).cross(w).length_squared();
        let d = d2.sqrt();
        let (u0, u1) = (t0 - delta, t1 - delta);
        if !(d > 1e-12 * self.radius) {
            // The ray through the apex: t^2 / u^2 is not integrable at u = 0, which lies
            // in the beam's closure (the apex).
            return if u0 <= 0.0 && u1 >= 0.0 {
                f64::INFINITY
            } else {
                ((u1 - u0) - delta * delta * (1.0 / u1 - 1.0 / u0)
                    + 2.0 * delta * (u1.abs() / u0.abs()).ln())
                .max(0.0)
                    / (omega * self.radius)
            };
        }
        let span = atan2(d * (u1 - u0), d2 + u0 * u1);
        let integral = (u1 - u0)
            + (delta * delta - d2) / d * span
            + delta * ((d2 + u1 * u1) / (d2 + u0 * u0)).ln();
        integral.max(0.0) / (omega * self.radius)
    }
}

/// The generators of a cone's surface that [`beam_reach`] follows (with its axis).
pub const REACH_GENERATORS: usize = 64;

/// How far from its apex a spot light's beam (unit `axis`, half-angle acos(`cos_half`))
/// can scatter light: the farthest point of the cone inside the medium's box `bounds`
/// (+inf without one; 0 when the cone misses the box). A beam truncated there loses none
/// of its in-scattering, and its aimed directions no longer go to points outside the
/// fog: in scenes/spot.toml the fog ends at the floor 4 m below the apex, where four times
/// the apex's distance from the floor's points reaches 20 m and more.
///
/// The farthest point of the cone and the box (both convex) is a corner of the box inside
/// the cone or lies on the cone's surface, where each generator leaves the box at its
/// exit. This takes the corners and the exits of [`REACH_GENERATORS`] generators and the
/// axis, plus 2% for the generators between them. Any radius keeps the technique exact
/// (its density is that of the truncated beam); one a little short only narrows it.
pub fn beam_reach(apex: DVec3, axis: DVec3, cos_half: f64, bounds: Option<(DVec3, DVec3)>) -> f64 {
    let Some((lo, hi)) = bounds else {
        return f64::INFINITY;
    };
    let mut reach = 0.0f64;
    for corner in box_corners(lo, hi) {
        let v = corner - apex;
        if v.dot(axis) >= cos_half * v.length() {
            reach = reach.max(v.length());
        }
    }
    for dir in cone_ring(axis, cos_half, REACH_GENERATORS).chain([axis]) {
        if let Some((_, exit)) =
            crate::medium::clip_to_bounds(Some((lo, hi)), apex, dir, f64::INFINITY)
        {
            reach = reach.max(exit);
        }
    }
    reach * 1.02
}

/// The directions from a spot's apex that the plan follows to find how far its beam
/// reaches past surfaces (plan::spot_reach): [`REACH_GENERATORS`] generators of the cone's
/// surface, three rings of a sixteen inside it, its axis, and the directions of the box's
/// corners that the cone holds.
pub fn beam_directions(
    apex: DVec3,
    axis: DVec3,
    cos_half: f64,
    bounds: Option<(DVec3, DVec3)>,
) -> Vec<DVec3> {
    let mut dirs: Vec<DVec3> = cone_ring(axis, cos_half, REACH_GENERATORS).collect();
    for f in [0.25, 0.5, 0.75] {
        dirs.extend(cone_ring(axis, 1.0 - f * (1.0 - cos_half), 16));
    }
    dirs.push(axis);
    if let Some((lo, hi)) = bounds {
        for corner in box_corners(lo, hi) {
            let v = corner - apex;
            if v.dot(axis) >= cos_half * v.length() && v.length() > 0.0 {
                dirs.push(v.normalize());
            }
        }
    }
    dirs
}

/// `n` unit directions at the angle acos(`cos_t`) from the unit `axis`, evenly in azimuth.
fn cone_ring(axis: DVec3, cos_t: f64, n: usize) -> impl Iterator<Item = DVec3> {
    let (s, t) = basis(axis);
    let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
    (0..n).map(move |k| {
        let (sin_p, cos_p) = (2.0 * PI * k as f64 / n as f64).sin_cos();
        s * (sin_t * cos_p) + t * (sin_t * sin_p) + axis * cos_t
    })
}

/// The eight corners of the box [lo, hi].
fn box_corners(lo: DVec3, hi: DVec3) -> [DVec3; 8] {
    std::array::from_fn(|k| {
        DVec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        )
    })
}

/// One light's technique at a vertex.
#[derive(Clone, Copy, Debug)]
enum Aim {
    /// Towards a point light: the unit axis.
    Point(DVec3),
    /// Towards a spot light's beam.
    Beam(BeamView),
    /// Towards a segment.
    Segment(SegmentView),
}

impl Aim {
    #[inline]
    fn pdf(&self, w: DVec3) -> f64 {
        match self {
            Aim::Point(axis) => point_pdf(*axis, w),
            Aim::Beam(b) => b.pdf(w),
            Aim::Segment(v) => v.pdf(w),
        }
    }

    #[inline]
    fn sample(&self, u: [f64; 3]) -> Option<DVec3> {
        match self {
            Aim::Point(axis) => Some(point_sample(*axis, u[0], u[1])),
            Aim::Beam(b) => b.sample(u[0], u[1], u[2]),
            Aim::Segment(v) => Some(v.sample(u[0], u[1], u[2])),
        }
    }
}

/// The light-aimed half of the mixture at one vertex: each technique with its share.
#[derive(Clone, Debug, Default)]
pub struct Aims {
    /// (technique, its probability among the aims).
    aims: smallvec::SmallVec<[(Aim, f64); 4]>,
}

impl Aims {
    /// The techniques at vertex c for `lights` (the plan's mixture lights); empty when
    /// none can aim from c. At a surface (`normal` given), a light wholly below the
    /// tangent plane is left out: every direction aimed at it would leave below the
    /// surface (the choice depends only on c, so the densities stay exact).
    pub fn at<'l>(
        &mut self,
        c: DVec3,
        normal: Option<DVec3>,
        lights: impl Iterator<Item = (&'l Light, f64)>,
    ) {
        self.aims.clear();
        let mut potential_sum = 0.0;
        for (light, reach) in lights {
            if let Some(n) = normal {
                let above = |q: glam::Vec3| (q.as_dvec3() - c).dot(n) > 0.0;
                let visible = match light {
                    Light::Point(l) => above(l.position),
                    Light::Spot(l) => above(l.position),
                    Light::Line(l) => above(l.a) || above(l.b),
                    // No pole to aim at (the plan leaves it out).
                    Light::Directional(_) => false,
                };
                if !visible {
                    continue;
                }
            }
            let Some((aim, potential)) = aim_at(c, light, reach) else {
                continue;
            };
            potential_sum += potential;
            self.aims.push((aim, potential));
        }
        let n = self.aims.len() as f64;
        for (_, p) in &mut self.aims {
            let by_potential = if potential_sum > 0.0 && potential_sum.is_finite() {
                *p / potential_sum
            } else {
                1.0 / n
            };
            *p = 0.5 * by_potential + 0.5 / n;
        }
    }

    pub fn clear(&mut self) {
        self.aims.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.aims.is_empty()
    }

    /// A direction: `u_pick` chooses the technique (by share), `u` drives it.
    #[inline]
    pub fn sample(&self, u_pick: f64, u: [f64; 3]) -> Option<DVec3> {
        let mut acc = 0.0;
        for (aim, p) in &self.aims {
            acc += p;
            if u_pick < acc {
                return aim.sample(u);
            }
        }
        self.aims.last().and_then(|(aim, _)| aim.sample(u))
    }

    /// sum_k P_k p_k(w): the density of [`Aims::sample`] at the unit direction w.
    #[inline]
    pub fn pdf(&self, w: DVec3) -> f64 {
        self.aims.iter().map(|(aim, p)| p * aim.pdf(w)).sum()
    }
}

/// A bright sphere (`lit_sphere_sampling`): one that emits, or that a point or spot light
/// lights directly, with its brightness: pi times its estimated radiance (the mean
/// emission, plus the mean albedo times the unoccluded irradiance the plan's lights bring
/// to its centre over pi), for the shares between spheres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LitSphere {
    pub centre: DVec3,
    pub radius: f64,
    pub brightness: f64,
}

/// The fraction of continuations drawn towards the bright spheres where a vertex sees one
/// (measured on the showcase: 0.05 and 0.1 gained the most, 0.25 less; docs/PERFORMANCE.md).
pub const CONE_FRACTION: f64 = 0.1;

/// The cone about the unit `axis` that holds a sphere: the cosine of its half-angle and
/// 1 minus it, made from sin^2 of the half-angle without cancellation (a small sphere's
/// 1 - cos is sin^2 / (1 + cos)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    pub axis: DVec3,
    pub cos_max: f64,
    pub one_minus_cos: f64,
}

impl Cone {
    /// The cone from c's side of a sphere at unit direction `axis`, sin of the half-angle
    /// squared `sin2` (radius^2 / distance^2, below 1).
    #[inline]
    pub fn new(axis: DVec3, sin2: f64) -> Cone {
        let cos_max = (1.0 - sin2).max(0.0).sqrt();
        Cone {
            axis,
            cos_max,
            one_minus_cos: sin2 / (1.0 + cos_max),
        }
    }

    /// The density of directions uniform in the cone: 1 / (2 pi (1 - cos_max)) inside.
    #[inline]
    pub fn pdf(&self, w: DVec3) -> f64 {
        if self.axis.dot(w) >= self.cos_max {
            1.0 / (2.0 * PI * self.one_minus_cos)
        } else {
            0.0
        }
    }

    /// A direction uniform in the cone from two uniforms.
    #[inline]
    pub fn sample(&self, u1: f64, u2: f64) -> DVec3 {
        let one_minus = u1 * self.one_minus_cos;
        let cos = 1.0 - one_minus;
        let sin = (one_minus * (2.0 - one_minus)).max(0.0).sqrt();
        let phi = 2.0 * PI * u2;
        let (s, t) = basis(self.axis);
        (self.axis * cos + (s * phi.cos() + t * phi.sin()) * sin).normalize()
    }
}

/// The sphere-aimed part of the mixture at one vertex: for each bright sphere the vertex
/// sees (outside it, and not wholly below a surface's tangent plane), the cone that holds
/// it, with a share half in proportion to brightness times the cone's solid angle and
/// half uniform. Why: a ball lit by a spot, or one that glows, is a small, strong source;
/// fog and surfaces near it found it only by their BSDF or phase samples, so its light
/// arrived as rare large values (the showcase's speckles). An emitting sphere has no
/// next-event estimation, so the cones are its only light-aimed technique.
#[derive(Clone, Debug, Default)]
pub struct Cones {
    /// (cone, share).
    cones: smallvec::SmallVec<[(Cone, f64); 2]>,
}

impl Cones {
    /// The cones at vertex c (a surface's: with its geometric normal) towards `spheres`.
    pub fn at(&mut self, c: DVec3, normal: Option<DVec3>, spheres: &[LitSphere]) {
        self.cones.clear();
        let mut sum = 0.0;
        for s in spheres {
            let v = s.centre - c;
            let d = v.length();
            // Inside the sphere (or on it, within rounding) nothing is aimed at.
            if !(d > s.radius * (1.0 + 1e-6)) || !d.is_finite() {
                continue;
            }
            if normal.is_some_and(|n| v.dot(n) < -s.radius) {
                continue;
            }
            let sin2 = (s.radius / d).powi(2);
            let weight = s.brightness * sin2;
            sum += weight;
            self.cones.push((Cone::new(v / d, sin2), weight));
        }
        let n = self.cones.len() as f64;
        for (_, w) in &mut self.cones {
            let by_weight = if sum > 0.0 && sum.is_finite() {
                *w / sum
            } else {
                1.0 / n
            };
            *w = 0.5 * by_weight + 0.5 / n;
        }
    }

    pub fn clear(&mut self) {
        self.cones.clear();
    }

    pub fn is_empty(&self) -> bool {
        self.cones.is_empty()
    }

    /// A direction: `u_pick` chooses the cone (by share), (u1, u2) the direction in it.
    #[inline]
    pub fn sample(&self, u_pick: f64, u1: f64, u2: f64) -> Option<DVec3> {
        let mut acc = 0.0;
        for (cone, p) in &self.cones {
            acc += p;
            if u_pick < acc {
                return Some(cone.sample(u1, u2));
            }
        }
        self.cones.last().map(|(cone, _)| cone.sample(u1, u2))
    }

    /// sum_j P_j p_j(w): the density of [`Cones::sample`] at the unit direction w.
    #[inline]
    pub fn pdf(&self, w: DVec3) -> f64 {
        self.cones.iter().map(|(cone, p)| p * cone.pdf(w)).sum()
    }
}

/// The technique for one light at c and its in-scattering potential (intensity times the
/// integral of 1 / distance over the emitter, for the shares). None when it cannot aim.
fn aim_at(c: DVec3, light: &Light, reach: f64) -> Option<(Aim, f64)> {
    if light.is_at_infinity() {
        return None;
    }
    let point = |q: DVec3, intensity: f64| {
        let v = q - c;
        let dist = v.length();
        (dist > 0.0 && dist.is_finite()).then(|| (Aim::Point(v / dist), intensity / dist))
    };
    match light {
        Light::Point(l) => point(l.position.as_dvec3(), mean(l.intensity)),
        Light::Spot(l) => {
            let apex = l.position.as_dvec3();
            let beam = BeamView::new(
                c,
                apex,
                l.direction.as_dvec3(),
                f64::from(l.cos_outer),
                reach,
            )?;
            // The cone's share of a sphere of directions.
            let cone = 0.5 * (1.0 - f64::from(l.cos_outer));
            Some((
                Aim::Beam(beam),
                mean(l.intensity) * cone / (apex - c).length(),
            ))
        }
        Light::Directional(_) => None,
        Light::Line(l) => {
            let (a, b) = (l.a.as_dvec3(), l.b.as_dvec3());
            // The integral of 1 / |c - y(s)| ds over the segment.
            let (view, integral) = SegmentView::with_integral(c, a, b)?;
            Some((
                Aim::Segment(view),
                mean(l.intensity) / (b - a).length() * integral,
            ))
        }
    }
}

#[inline]
fn mean(v: glam::Vec3) -> f64 {
    f64::from(v.x + v.y + v.z) / 3.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::{LineLight, PointLight};
    use crate::math::rng::SampleRng;
    use glam::Vec3;

    fn uniform_sphere(u1: f64, u2: f64) -> DVec3 {
        let z = 1.0 - 2.0 * u1;
        let r = (1.0 - z * z).max(0.0).sqrt();
        let phi = 2.0 * PI * u2;
        DVec3::new(r * phi.cos(), r * phi.sin(), z)
    }

    /// The integral of a density over the sphere by a product midpoint rule in
    /// (cos theta, phi) about `pole`, refined towards the pole, where the point density
    /// is singular.
    fn sphere_integral(pole: DVec3, pdf: impl Fn(DVec3) -> f64) -> f64 {
        let (s, t) = basis(pole);
        let mut sum = 0.0;
        // theta on a graded grid: fine near the pole.
        let nt = 4000;
        let np = 256;
        for i in 0..nt {
            let (x0, x1) = (i as f64 / nt as f64, (i + 1) as f64 / nt as f64);
            let (th0, th1) = (PI * x0 * x0, PI * x1 * x1);
            let th = 0.5 * (th0 + th1);
            let band = th0.cos() - th1.cos();
            for j in 0..np {
                let phi = 2.0 * PI * (j as f64 + 0.5) / np as f64;
                let w = s * (th.sin() * phi.cos()) + t * (th.sin() * phi.sin()) + pole * th.cos();
                sum += pdf(w) * band * 2.0 * PI / np as f64;
            }
        }
        sum
    }

    #[test]
    fn point_density_integrates_to_one() {
        let axis = DVec3::new(0.3, -0.5, 0.8).normalize();
        let total = sphere_integral(axis, |w| point_pdf(axis, w));
        assert!((total - 1.0).abs() < 2e-3, "{total}");
    }

    /// The closed form it rests on: the integral over t > 0 of 1 / |c + t w - a|^2 is
    /// (pi - theta) / (L sin theta).
    #[test]
    fn point_density_is_the_normalised_ray_integral() {
        let (c, a) = (DVec3::ZERO, DVec3::new(0.0, 0.0, 2.0));
        for theta in [0.05f64, 0.4, 1.3, 2.5, 3.0] {
            let w = DVec3::new(theta.sin(), 0.0, theta.cos());
            // Quadrature in the equiangular angle: t - t_foot = D tan(x).
            let (l, foot, d) = (2.0, 2.0 * theta.cos(), 2.0 * theta.sin());
            let (x0, x1) = ((-foot / d).atan(), PI / 2.0);
            let n = 100_000;
            let mut sum = 0.0;
            for i in 0..n {
                let x = x0 + (x1 - x0) * (i as f64 + 0.5) / n as f64;
                let t = foot + d * x.tan();
                let r2 = (c + w * t - a).length_squared();
                sum += (x1 - x0) / n as f64 * d / (x.cos() * x.cos()) / r2;
            }
            let closed = (PI - theta) / (l * theta.sin());
            assert!(
                (sum - closed).abs() < 1e-6 * closed,
                "theta {theta}: {sum} vs {closed}"
            );
            let p = point_pdf(DVec3::Z, w);
            assert!((p - closed * l / PI.powi(3)).abs() < 1e-12 * p);
        }
    }

    /// Chi-square of sampled directions against the density, on bins equal in the density's
    /// own mass (theta bins by its CDF, phi bins uniform).
    fn chi_square_point(axis: DVec3) -> f64 {
        let (s, t) = basis(axis);
        let (nt, np) = (20usize, 8usize);
        let mut counts = vec![0u64; nt * np];
        let mut r = SampleRng::new(11, 0, 0);
        let n = 400_000u64;
        for _ in 0..n {
            let w = point_sample(axis, r.f64(), r.f64());
            assert!((w.length() - 1.0).abs() < 1e-12);
            let theta = axis.cross(w).length().atan2(axis.dot(w));
            let phi = w.dot(t).atan2(w.dot(s)).rem_euclid(2.0 * PI);
            // The CDF of theta: 1 - (pi - theta)^2 / pi^2.
            let cdf = 1.0 - ((PI - theta) / PI).powi(2);
            let bi = ((cdf * nt as f64) as usize).min(nt - 1);
            let bj = ((phi / (2.0 * PI) * np as f64) as usize).min(np - 1);
            counts[bi * np + bj] += 1;
        }
        let e = n as f64 / (nt * np) as f64;
        counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum()
    }

    #[test]
    fn point_sampler_follows_its_density() {
        // 160 bins, 159 degrees of freedom: the 1e-4 tail is at about 230.
        for axis in [DVec3::Z, -DVec3::Z, DVec3::new(1.0, 2.0, -0.5).normalize()] {
            let chi2 = chi_square_point(axis);
            assert!(chi2 < 230.0, "axis {axis}: chi2 {chi2}");
        }
    }

    #[test]
    fn point_density_is_finite_and_positive_near_and_at_the_antipode() {
        let axis = DVec3::X;
        for eps in [1e-3, 1e-8, 1e-14] {
            let w = DVec3::new(1.0, eps, 0.0).normalize();
            let p = point_pdf(axis, w);
            assert!(
                p.is_finite() && p > 0.0 && p * eps > 0.9 / PI.powi(2),
                "{eps}: {p}"
            );
            let w = DVec3::new(-1.0, eps, 0.0).normalize();
            let p = point_pdf(axis, w);
            assert!(p.is_finite() && p >= 0.0 && p < 1.0 / PI.powi(3) + 1e-6);
        }
        assert_eq!(point_pdf(axis, axis), f64::INFINITY);
    }

    fn views() -> Vec<(DVec3, DVec3, DVec3)> {
        vec![
            // c beside the middle of the segment
            (
                DVec3::ZERO,
                DVec3::new(-1.0, 1.0, 0.0),
                DVec3::new(1.0, 1.0, 0.0),
            ),
            // c far beyond an end, close to the line
            (
                DVec3::new(5.0, 0.05, 0.2),
                DVec3::new(-1.0, 0.0, 0.0),
                DVec3::new(1.0, 0.0, 0.0),
            ),
            // close to the segment
            (
                DVec3::new(0.3, 1e-3, 0.0),
                DVec3::new(0.0, 0.0, -2.0),
                DVec3::new(0.0, 0.0, 3.0),
            ),
        ]
    }

    #[test]
    fn segment_density_integrates_to_one() {
        for (c, a, b) in views() {
            let v = SegmentView::new(c, a, b).unwrap();
            // Integrate in (beta, phi) about the segment's axis, graded towards phi = 0.
            let (nb, np) = (800, 4000);
            let mut sum = 0.0;
            for i in 0..nb {
                let b0 = v.beta_b() + v.span * i as f64 / nb as f64;
                let b1 = v.beta_b() + v.span * (i + 1) as f64 / nb as f64;
                let beta = 0.5 * (b0 + b1);
                let band = b0.cos() - b1.cos();
                for j in 0..np {
                    for sign in [-1.0, 1.0] {
                        let (x0, x1) = (j as f64 / np as f64, (j + 1) as f64 / np as f64);
                        let (p0, p1) = (PI * x0 * x0, PI * x1 * x1);
                        let phi = sign * 0.5 * (p0 + p1);
                        let w =
                            v.e * beta.cos() + (v.n1 * phi.cos() + v.n2 * phi.sin()) * beta.sin();
                        sum += v.pdf(w) * band * (p1 - p0);
                    }
                }
            }
            assert!((sum - 1.0).abs() < 3e-3, "c {c}: {sum}");
            // And nothing outside the band.
            let mut r = SampleRng::new(5, 0, 0);
            let mut outside = 0.0;
            for _ in 0..10_000 {
                let w = uniform_sphere(r.f64(), r.f64());
                let beta = v.e.cross(w).length().atan2(v.e.dot(w));
                if beta < v.beta_b() || beta > v.beta_b() + v.span {
                    outside += v.pdf(w);
                }
            }
            assert_eq!(outside, 0.0);
        }
    }

    #[test]
    fn segment_sampler_follows_its_density() {
        for (c, a, b) in views() {
            let v = SegmentView::new(c, a, b).unwrap();
            // Bins: beta uniform in the band (its marginal is uniform), phi by the CDF of
            // ln(pi / |phi|) / (2 pi): F(x) = x (1 + ln(pi / x)) / (2 pi) for x = |phi|.
            let (nb, np) = (10usize, 16usize);
            let mut counts = vec![0u64; nb * np];
            let mut r = SampleRng::new(7, 0, 0);
            let n = 320_000u64;
            for _ in 0..n {
                let w = v.sample(r.f64(), r.f64(), r.f64());
                let beta = v.e.cross(w).length().atan2(v.e.dot(w));
                let phi = w.dot(v.n2).atan2(w.dot(v.n1));
                let x = phi.abs();
                let half = x * (1.0 + (PI / x).ln()) / (2.0 * PI);
                let cdf = if phi < 0.0 { 0.5 - half } else { 0.5 + half };
                let bi = (((beta - v.beta_b()) / v.span * nb as f64) as usize).min(nb - 1);
                let bj = ((cdf * np as f64) as usize).min(np - 1);
                counts[bi * np + bj] += 1;
            }
            let e = n as f64 / (nb * np) as f64;
            let chi2: f64 = counts.iter().map(|&k| (k as f64 - e).powi(2) / e).sum();
            // 159 degrees of freedom.
            assert!(chi2 < 230.0, "c {c}: chi2 {chi2}");
        }
    }

    /// The line light's potential from the view's distances against its definition in
    /// std's asinh, from vertices near the segment, beside it, far beyond each end and
    /// far away.
    #[test]
    fn segment_integral_matches_its_definition() {
        let (a, b) = (DVec3::new(-1.0, 0.2, 0.0), DVec3::new(1.5, -0.3, 0.4));
        let mut r = SampleRng::new(9, 0, 0);
        for _ in 0..20_000 {
            let scale = (r.f64() * 24.0 - 12.0).exp2();
            let c = a.lerp(b, r.f64() * 3.0 - 1.0)
                + DVec3::new(r.f64() - 0.5, r.f64() - 0.5, r.f64() - 0.5) * scale;
            let Some((_, integral)) = SegmentView::with_integral(c, a, b) else {
                continue;
            };
            let len = (b - a).length();
            let e = (b - a) / len;
            let delta = (c - a).dot(e);
            let h = ((c - a) - e * delta).length();
            let want = ((len - delta) / h).asinh() - (-delta / h).asinh();
            // std's difference of two asinh loses their size times epsilon where they are
            // large and of one sign.
            let size = ((len - delta) / h).abs().max((delta / h).abs()).max(1.0);
            assert!(
                (integral - want).abs() <= 1e-12 * want + 1e-15 * size,
                "c {c}: {integral} vs {want}"
            );
        }
    }

    #[test]
    fn segment_seen_edge_on_cannot_aim() {
        let (a, b) = (DVec3::ZERO, DVec3::X);
        assert!(SegmentView::new(DVec3::new(2.0, 0.0, 0.0), a, b).is_none());
        assert!(SegmentView::new(DVec3::new(0.5, 0.0, 0.0), a, b).is_none());
        assert!(SegmentView::new(DVec3::new(0.5, 1e-6, 0.0), a, b).is_some());
    }

    fn beams() -> Vec<BeamView> {
        let axis = DVec3::new(0.1, -1.0, 0.0).normalize();
        let apex = DVec3::new(0.0, 4.0, 0.0);
        vec![
            // beside the beam, below the apex
            BeamView::new(
                DVec3::new(-2.0, 1.5, 1.0),
                apex,
                axis,
                24f64.to_radians().cos(),
                f64::INFINITY,
            ),
            // inside the beam
            BeamView::new(
                DVec3::new(0.1, 2.0, 0.0),
                apex,
                axis,
                24f64.to_radians().cos(),
                f64::INFINITY,
            ),
            // above the apex, a wide cone
            BeamView::new(
                DVec3::new(0.5, 5.0, 0.3),
                apex,
                axis,
                80f64.to_radians().cos(),
                f64::INFINITY,
            ),
            // beside the beam, truncated at its reach in a box of fog above y = 0
            BeamView::new(
                DVec3::new(-2.0, 0.5, 1.0),
                apex,
                axis,
                24f64.to_radians().cos(),
                beam_reach(
                    apex,
                    axis,
                    24f64.to_radians().cos(),
                    Some((DVec3::new(-6.0, 0.0, -6.0), DVec3::new(6.0, 5.0, 6.0))),
                ),
            ),
        ]
        .into_iter()
        .map(Option::unwrap)
        .collect()
    }

    /// Every direction the beam aim draws has a positive density, however near the apex
    /// its point and however far the vertex: the mixture's one-sample balance heuristic
    /// divides by that density. The point's distance from the apex is uniform, so points
    /// 1e-8 of the reach from it are drawn once in 1e8; from 27 m away the cone clip once
    /// lost them (one sample 1e5 in a pixel of 4e-3, docs/PERFORMANCE.md).
    #[test]
    fn every_direction_the_beam_aim_draws_has_a_positive_density_next_to_the_apex() {
        let axis = DVec3::new(0.1, -1.0, 0.0).normalize();
        let apex = DVec3::new(0.0, 4.0, 0.0);
        let mut rng = SampleRng::new(41, 5, 9);
        // (distance, the smallest exponent of u3): f64 resolves a point only beyond about
        // 1e-16 of its distance from the vertex, so from 30 km the nearest points drawn are
        // 5e-10 m from the apex.
        for &(far, lowest) in &[(3.0, -13.0), (27.0, -13.0), (300.0, -13.0), (3e4, -10.0)] {
            for k in 0..200 {
                let c = apex + uniform_sphere(rng.f64(), rng.f64()) * far;
                let Some(beam) = BeamView::new(c, apex, axis, 24f64.to_radians().cos(), 4.7) else {
                    continue;
                };
                // The point's distance from the apex: 10^lowest to 1e-1 of the reach.
                let u3 = 10f64.powf(lowest + (-1.0 - lowest) * (k as f64 / 199.0));
                let Some(w) = beam.sample(rng.f64(), rng.f64(), u3) else {
                    continue;
                };
                let p = beam.pdf(w);
                assert!(
                    p > 0.0,
                    "from {far} m, u3 {u3:e}: density {p} of a drawn direction"
                );
            }
        }
    }

    #[test]
    fn beam_density_integrates_to_one() {
        for b in beams() {
            let pole = (b.apex - b.c).normalize();
            let total = sphere_integral(pole, |w| b.pdf(w));
            assert!((total - 1.0).abs() < 5e-3, "{b:?}: {total}");
        }
    }

    #[test]
    fn a_beams_reach_is_the_farthest_point_of_the_cone_in_the_box() {
        // Against brute force: directions in the cone (half of them on its surface, where
        // the farthest points lie, and those of the box's corners inside it), each followed
        // out from the apex in steps of 5 mm to the last point inside the box. None is beyond the reach, and the farthest comes
        // within 3% of it (the 2% margin and the draws' spread).
        let mut r = SampleRng::new(21, 0, 0);
        let boxes = [
            (DVec3::new(-6.0, 0.0, -6.0), DVec3::new(6.0, 5.0, 6.0)),
            (DVec3::new(-1.0, -3.0, -2.0), DVec3::new(4.0, 1.0, 0.5)),
        ];
        for (k, (lo, hi)) in boxes.into_iter().enumerate() {
            for (apex, axis, half) in [
                (
                    DVec3::new(0.0, 4.0, 0.0),
                    DVec3::new(0.1, -1.0, 0.0),
                    24.0f64,
                ),
                (DVec3::new(0.5, 0.5, -0.5), DVec3::new(1.0, 0.3, -0.2), 60.0),
                (DVec3::new(0.2, 2.0, 0.1), DVec3::new(-0.3, -1.0, 0.2), 5.0),
            ] {
                let (axis, cos_half) = (axis.normalize(), half.to_radians().cos());
                let reach = beam_reach(apex, axis, cos_half, Some((lo, hi)));
                let (s, t) = basis(axis);
                let mut farthest = 0.0f64;
                // The directions of the box's corners, where the cone holds them, and
                // random ones.
                let corners: Vec<DVec3> = (0..8)
                    .map(|c| {
                        let pick = |bit: i32, a: f64, b: f64| if c & bit == 0 { a } else { b };
                        DVec3::new(
                            pick(1, lo.x, hi.x),
                            pick(2, lo.y, hi.y),
                            pick(4, lo.z, hi.z),
                        )
                    })
                    .map(|c| (c - apex).normalize())
                    .filter(|v| v.dot(axis) >= cos_half)
                    .collect();
                for i in 0..3000 + corners.len() {
                    let v = if i >= 3000 {
                        corners[i - 3000]
                    } else {
                        let cos_t = if i % 2 == 0 {
                            cos_half
                        } else {
                            1.0 - r.f64() * (1.0 - cos_half)
                        };
                        let sin_t = (1.0 - cos_t * cos_t).sqrt();
                        let (sp, cp) = (2.0 * PI * r.f64()).sin_cos();
                        s * (sin_t * cp) + t * (sin_t * sp) + axis * cos_t
                    };
                    for step in 0..8000 {
                        let dist = step as f64 * 0.005;
                        let x = apex + v * dist;
                        if x.cmpge(lo).all() && x.cmple(hi).all() {
                            farthest = farthest.max(dist);
                        }
                    }
                }
                let what = format!("box {k}, half-angle {half}");
                assert!(
                    farthest <= reach,
                    "{what}: {farthest} beyond the reach {reach}"
                );
                assert!(
                    farthest >= reach / 1.03,
                    "{what}: the reach {reach}, the farthest point {farthest}"
                );
            }
        }
        // Without a box the fog has no end; a cone that misses the box reaches nothing.
        let (apex, axis) = (DVec3::new(0.0, 4.0, 0.0), DVec3::Y);
        assert_eq!(beam_reach(apex, axis, 0.9, None), f64::INFINITY);
        let bounds = Some((DVec3::splat(-1.0), DVec3::splat(1.0)));
        assert_eq!(beam_reach(apex, axis, 0.9, bounds), 0.0);
        assert!(BeamView::new(DVec3::ZERO, apex, axis, 0.9, 0.0).is_none());
    }

    /// The closed form of the density against quadrature of its line integral.
    #[test]
    fn beam_density_is_its_line_integral() {
        let mut r = SampleRng::new(8, 0, 0);
        for b in beams() {
            let omega = 2.0 * PI * (1.0 - b.cos_half);
            let mut checked = 0;
            for _ in 0..200 {
                let Some(w) = b.sample(r.f64(), r.f64(), r.f64()) else {
                    continue;
                };
                // Midpoint rule in the equiangular angle x, t = delta + D tan(x), which
                // resolves the peak of width D where the ray passes the apex:
                // t^2 / r^2 dt = t^2 / D dx.
                let n = 200_000;
                let t_max = (b.c - b.apex).length() + b.radius;
                let delta = (b.apex - b.c).dot(w);
                let dist = (b.apex - b.c).cross(w).length();
                let (x0, x1) = ((-delta / dist).atan(), ((t_max - delta) / dist).atan());
                let mut sum = 0.0;
                for i in 0..n {
                    let x = x0 + (x1 - x0) * (i as f64 + 0.5) / n as f64;
                    let t = delta + dist * x.tan();
                    let v = b.c + w * t - b.apex;
                    let r2 = v.length_squared();
                    if r2 < b.radius * b.radius && v.dot(b.axis) >= b.cos_half * r2.sqrt() {
                        sum += t * t / dist * (x1 - x0) / n as f64;
                    }
                }
                let q = sum / (omega * b.radius);
                let p = b.pdf(w);
                // Midpoint rule on a ray that may pass near the apex (a 1 / u^2 peak).
                assert!(
                    (p - q).abs() <= 2e-3 * q + 1e-9,
                    "{w}: {p} vs quadrature {q}"
                );
                checked += 1;
            }
            assert!(checked > 190);
        }
    }

    /// Directions from q = (uniform + the beam's sampler) / 2: the mean of p / q is 1 only
    /// if p integrates to 1 and the sampler draws from p.
    #[test]
    fn beam_sampler_follows_its_density() {
        for b in beams() {
            let mut r = SampleRng::new(13, 0, 0);
            let n = 400_000;
            let (mut s, mut s2) = (0.0, 0.0);
            for _ in 0..n {
                let w = if r.f64() < 0.5 {
                    uniform_sphere(r.f64(), r.f64())
                } else {
                    b.sample(r.f64(), r.f64(), r.f64()).unwrap()
                };
                let p = b.pdf(w);
                let x = p / (0.5 / (4.0 * PI) + 0.5 * p);
                s += x;
                s2 += x * x;
            }
            let m = s / n as f64;
            let se = ((s2 / n as f64 - m * m) / n as f64).sqrt();
            assert!(((m - 1.0) / se).abs() < 4.0, "{b:?}: {m} +- {se}");
        }
    }

    /// The whole light-aimed mixture: its density integrates to one over the sphere
    /// (against uniform sampling) and its samples follow it (the mean of g / pdf over its
    /// own samples equals the integral of g for a smooth test function g).
    #[test]
    fn cone_density_integrates_to_one_and_its_sampler_follows_it() {
        // Against quadrature about the axis, for a wide and a tiny cone (the tiny one's
        // 1 - cos_max would have lost every digit to cancellation).
        for (axis, sin2) in [
            (DVec3::new(0.2, -0.9, 0.4).normalize(), 0.3),
            (DVec3::Z, 1e-12),
        ] {
            let cone = Cone::new(axis, sin2);
            // 1 - sqrt(1 - x): by its series where the difference would cancel.
            let exact = if sin2 < 1e-4 {
                sin2 / 2.0 + sin2 * sin2 / 8.0
            } else {
                1.0 - (1.0 - sin2).sqrt()
            };
            assert!(
                (cone.one_minus_cos - exact).abs() <= 1e-12 * exact,
                "{} against {exact}",
                cone.one_minus_cos
            );
            if sin2 > 1e-6 {
                let total = sphere_integral(axis, |w| cone.pdf(w));
                assert!((total - 1.0).abs() < 2e-3, "{total}");
            }
            // Chi-square: 1 - cos uniform on [0, 1 - cos_max] and phi uniform, 10 x 8 bins.
            let (s, t) = basis(axis);
            let (nc, np) = (10usize, 8usize);
            let mut counts = vec![0u64; nc * np];
            let mut r = SampleRng::new(12, 0, 0);
            let n = 200_000u64;
            for _ in 0..n {
                let w = cone.sample(r.f64(), r.f64());
                assert!((w.length() - 1.0).abs() < 1e-12);
                assert!(cone.pdf(w) > 0.0, "{w} outside the cone");
                // 1 - cos from the perpendicular part, exact for the tiny cone too.
                let perp = (w - axis * w.dot(axis)).length_squared();
                let one_minus = perp / (1.0 + w.dot(axis));
                let bc = ((one_minus / cone.one_minus_cos * nc as f64) as usize).min(nc - 1);
                let phi = w.dot(t).atan2(w.dot(s)).rem_euclid(2.0 * PI);
                let bp = ((phi / (2.0 * PI) * np as f64) as usize).min(np - 1);
                counts[bc * np + bp] += 1;
            }
            let e = n as f64 / (nc * np) as f64;
            let chi2: f64 = counts.iter().map(|&c| (c as f64 - e).powi(2) / e).sum();
            // 79 degrees of freedom: the 1e-4 tail is at about 130.
            assert!(chi2 < 130.0, "sin2 {sin2}: chi2 {chi2}");
        }
    }

    #[test]
    fn cones_share_by_brightness_and_skip_what_they_cannot_see() {
        let spheres = [
            LitSphere {
                centre: DVec3::new(0.0, 2.0, 0.0),
                radius: 0.5,
                brightness: 3.0,
            },
            LitSphere {
                centre: DVec3::new(0.0, -2.0, 0.0),
                radius: 0.5,
                brightness: 1.0,
            },
            LitSphere {
                centre: DVec3::new(5.0, 0.0, 0.0),
                radius: 6.0,
                brightness: 1.0,
            },
        ];
        let mut cones = Cones::default();
        // In a medium at the origin: the first two (the third holds the vertex).
        cones.at(DVec3::ZERO, None, &spheres);
        assert_eq!(cones.cones.len(), 2);
        let shares: Vec<f64> = cones.cones.iter().map(|(_, p)| *p).collect();
        assert!(
            (shares[0] - (0.5 * 0.75 + 0.25)).abs() < 1e-12,
            "{shares:?}"
        );
        assert!(
            (shares[1] - (0.5 * 0.25 + 0.25)).abs() < 1e-12,
            "{shares:?}"
        );
        // On a floor facing up: the sphere below is left out.
        cones.at(DVec3::ZERO, Some(DVec3::Y), &spheres);
        assert_eq!(cones.cones.len(), 1);
        // The density of the mixture of cones integrates to 1.
        cones.at(DVec3::ZERO, None, &spheres);
        let total = sphere_integral(DVec3::Y, |w| cones.pdf(w));
        assert!((total - 1.0).abs() < 3e-3, "{total}");
    }

    #[test]
    fn mixture_integrates_to_one_and_its_sampler_follows_it() {
        let lights = [
            Light::Point(PointLight {
                position: Vec3::new(1.0, 0.5, 0.0),
                intensity: Vec3::splat(3.0),
                range: None,
            }),
            Light::Line(LineLight {
                a: Vec3::new(-1.0, 1.0, -1.0),
                b: Vec3::new(-1.0, 1.0, 2.0),
                intensity: Vec3::new(4.0, 2.0, 1.0),
            }),
        ];
        let mut aims = Aims::default();
        aims.at(
            DVec3::new(0.0, 0.2, 0.1),
            None,
            lights.iter().map(|l| (l, f64::INFINITY)),
        );
        assert_eq!(aims.aims.len(), 2);
        let shares: f64 = aims.aims.iter().map(|(_, p)| p).sum();
        assert!((shares - 1.0).abs() < 1e-12);

        // The density's integral, by directions from the defensive mixture q = (uniform +
        // the sampler) / 2: the mean of p / q is 1 only if p integrates to 1 and the
        // sampler draws from p (uniform directions alone would give p^2 a divergent
        // integral: the point density's pole).
        let mut r = SampleRng::new(3, 0, 0);
        let (mut sum, mut sum2) = (0.0, 0.0);
        let n = 400_000;
        for _ in 0..n {
            let w = if r.f64() < 0.5 {
                uniform_sphere(r.f64(), r.f64())
            } else {
                aims.sample(r.f64(), [r.f64(), r.f64(), r.f64()]).unwrap()
            };
            let p = aims.pdf(w);
            let defensive = 0.5 / (4.0 * PI) + 0.5 * p;
            let x = p / defensive;
            sum += x;
            sum2 += x * x;
        }
        let mean = sum / n as f64;
        let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
        assert!(((mean - 1.0) / se).abs() < 4.0, "{mean} +- {se}");

        // Its samples follow it: E[g / p] = integral of g, g(w) = 1 + w.x (integral 4 pi).
        let (mut s, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let w = aims.sample(r.f64(), [r.f64(), r.f64(), r.f64()]).unwrap();
            let x = (1.0 + w.x) / aims.pdf(w);
            s += x;
            s2 += x * x;
        }
        let m = s / n as f64;
        let se = ((s2 / n as f64 - m * m) / n as f64).sqrt();
        assert!(
            ((m - 4.0 * PI) / se).abs() < 4.0,
            "{m} +- {se} vs {}",
            4.0 * PI
        );
    }
}
