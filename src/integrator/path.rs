//! The path integrator: physically based ground truth with participating media.
//!
//! Per camera sample the path alternates ray segments and scattering events (at most
//! `max_depth`, each gathering light by next-event estimation). Each step has its function
//! on [`Path`]:
//!
//! - `segment_inscatter`: on each segment through the medium, the direct light scattered
//!   towards the ray, by equiangular samples towards each light (a line light's point and
//!   the distance sampled jointly) and/or at the free-flight collision, as the plan says
//!   (`DistanceSampling`), with power-heuristic weights wherever both techniques can
//!   produce the same point.
//! - `segment_emitters` (emitters in fog, `emitter_equiangular`): on each such segment one
//!   point on the emitting triangles and an equiangular distance towards it, weighted by
//!   the power heuristic against the two other techniques that give the same (collision,
//!   emitter point): the collision's next-event estimation and its continuation hitting
//!   the emitter; their weights include it in turn.
//! - `through_medium`: the segment's collision. Free flight chooses between a collision
//!   (throughput times albedo) and what lies beyond; with `medium_split` the camera
//!   segment follows both (weights 1 - T and T), a segment with nothing beyond forces its
//!   collision, and one whose collision could gather nothing takes T. Where the
//!   collision takes place (`place_collision`, `collision_sampling`): free flight's place,
//!   or an equiangular sample about one of the plan's collision lights, weighted by the
//!   one-sample balance heuristic.
//! - `medium_event`, `surface_event`: next-event estimation at a collision (where the
//!   equiangular samples do not cover a light) and at a surface (every light and the
//!   uniform environment, the latter with MIS against the continuation).
//! - `continue_from_medium`, `continue_from_surface`: the continuation direction, from the
//!   phase function or BRDF, or from their mixture with densities aimed at the lights
//!   (`direction_sampling`, integrator::direction) and aimed at the surfaces the lights
//!   light (`lit_surface_sampling`, integrator::footprint), weighted by f / p_mix. A
//!   footprint's density needs the direction's first hit: with footprints in the mixture
//!   the weight waits in `deferred` until the next segment's closest hit is found
//!   (`resolve_deferred`).
//! - `connect` (`lit_surface_technique`, where the plan connects): at each scattering
//!   event, per footprint a point its light lights first (drawn as the footprint draws it)
//!   and the light's next-event estimate there, seen from the event, weighted by the
//!   balance heuristic against the continuation's density of reaching that point; the
//!   next-event estimate of that light at the continuation's next hit takes the
//!   complementary weight (`surface_lights`), and the footprints take no share of the
//!   continuation.
//! - `escape`: a ray that leaves sees the environment (through the medium: free flight
//!   or the split did the attenuation).
//! - Emitting surfaces: at a surface the emitting triangles are sampled too (one point,
//!   power-proportional triangle choice, uniform in area), weighted by the power heuristic
//!   against the continuation's density; a ray that hits an emitting surface adds its
//!   emission, weighted against that next-event estimation when it came from a surface
//!   (weight 1 from the camera or a medium collision, where emitters are not sampled).
//!
//! Russian roulette from the third event, on the throughput the BSDF's or phase
//! function's sampling alone would have left (divided by the split's weight), and in a
//! medium only once the next segment's in-scattering is gathered (`survival`,
//! `roulette_after_segment`).

use glam::{DVec3, Vec3};
use smallvec::SmallVec;

use super::SurfacePoint;
use super::direction::{Aims, CONE_FRACTION, Cones};
use super::footprint;
use super::guide::{self, Record};
use crate::geometry::Ray;
use crate::light::emitters::emitted;
use crate::light::line::TowardRay;
use crate::light::{Light, LineSampling};
use crate::math::frame::Frame;
use crate::math::rng::SampleRng;
use crate::math::sampling::{cosine_hemisphere, cosine_hemisphere_pdf};
use crate::medium::passage::Passage;
use crate::medium::profiled::{Profiled, Technique};
use crate::medium::{
    FreeFlight, FreeFlightMethod, Medium, TransmittanceEstimator, equiangular, phase,
};
use crate::plan::{DirectionPlan, DistanceSampling, EmitterSampling, MediumPlan, Plan};
use crate::scene::Scene;
use crate::scene::desc::LightSource;

/// A scattering vertex a connection leaves from.
#[derive(Clone, Copy)]
enum Vertex<'s, 'a> {
    /// A collision in the medium `vol` at p, on a ray of unit direction d.
    Medium { p: Vec3, d: DVec3, vol: Volume<'a> },
    /// A surface point, seen from wo.
    Surface { sp: &'s SurfacePoint, wo: Vec3 },
}

/// Counters for one sample: rays traced.
#[derive(Clone, Copy, Debug, Default)]
pub struct Counters {
    pub closest: u64,
    pub shadow: u64,
}

#[inline]
fn power_heuristic(a: f64, b: f64) -> f64 {
    let (a2, b2) = (a * a, b * b);
    if a2.is_infinite() {
        // A density that is +inf (a direction exactly at a light) takes all the weight.
        if b2.is_infinite() { 0.5 } else { 1.0 }
    } else if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// The power heuristic's weight of technique a among a, b and c (densities in one measure;
/// 0 for a technique that cannot produce the sample).
#[inline]
fn power_heuristic3(a: f64, b: f64, c: f64) -> f64 {
    let (a2, b2, c2) = (a * a, b * b, c * c);
    if a2.is_infinite() {
        // A density that is +inf (a direction exactly at a light) shares the weight with
        // the other infinite ones.
        1.0 / (1.0 + f64::from(u8::from(b2.is_infinite()) + u8::from(c2.is_infinite())))
    } else if b2.is_infinite() || c2.is_infinite() {
        0.0
    } else if a2 + b2 + c2 > 0.0 {
        a2 / (a2 + b2 + c2)
    } else {
        0.0
    }
}

/// Where the last ray came from, for MIS on the environment it may reach.
#[derive(Clone, Copy)]
enum Prev {
    Camera,
    /// A surface: the pdf of the direction taken (the BRDF's or the mixture's) and the
    /// shading normal.
    Surface(f64, Vec3),
    /// A medium collision: the pdf of the direction taken (the phase function's or the
    /// mixture's), for MIS on an emitter the ray may hit (the environment is only reached
    /// by phase sampling).
    Medium(f64),
}

/// The equiangular technique's interval and aim for one light on one segment.
#[derive(Clone, Copy)]
struct EqSetup {
    t0: f64,
    t1: f64,
    /// The point aimed at (the light; for a line light the point chosen on it).
    aim: DVec3,
    /// The pdf of having chosen `aim` (per metre of a line light; 1 otherwise).
    aim_pdf: f64,
    /// A line light's points for this segment (jointly with t: see light::line).
    line: Option<TowardRay>,
}

/// A segment through the medium on which the emitters' equiangular technique sampled: the
/// ray and its part in the medium, kept for that technique's pdf at a collision on it and
/// at an emitter the collision's continuation hits.
#[derive(Clone, Copy)]
struct EmitterSegment {
    o: DVec3,
    d: DVec3,
    t0: f64,
    t1: f64,
    /// The phase function's g in the technique's density (0: plain equiangular sampling).
    g: f64,
}

/// A collision on an [`EmitterSegment`]: its distance and free flight's density there.
#[derive(Clone, Copy)]
struct EmitterCollision {
    seg: EmitterSegment,
    t: f64,
    p_ff: f64,
}

impl EmitterSegment {
    /// The part of the segment the equiangular technique samples towards the emitter point
    /// y (front normal n): in front of a one-sided emitter's plane, and an infinite
    /// segment cut far beyond y (free flight covers the rest, with weight 1 there).
    #[inline]
    fn interval(&self, y: DVec3, n: DVec3, two_sided: bool) -> Option<(f64, f64)> {
        let (mut t0, mut t1) = (self.t0, self.t1);
        if !two_sided {
            // n . (o + t d - y) > 0
            let (a, b) = (n.dot(self.o - y), n.dot(self.d));
            if b == 0.0 {
                if !(a > 0.0) {
                    return None;
                }
            } else if b > 0.0 {
                t0 = t0.max(-a / b);
            } else {
                t1 = t1.min(-a / b);
            }
        }
        if !t1.is_finite() {
            let v = y - self.o;
            t1 = v.dot(self.d).max(t0) + 1e3 * v.length().max(1.0);
        }
        (t1 > t0).then_some((t0, t1))
    }

    /// The density per unit t with which the technique picks t, given the emitter point y.
    #[inline]
    fn pdf(&self, y: DVec3, n: DVec3, two_sided: bool, t: f64) -> f64 {
        match self.interval(y, n, two_sided) {
            Some((t0, t1)) => equiangular::pdf(self.o, self.d, t0, t1, y, self.g, t),
            None => 0.0,
        }
    }
}

/// The per-light pdf a segment's equiangular technique has for a point t (given its aim).
#[inline]
fn eq_pdf(e: Option<(f64, Technique)>, t: f64) -> f64 {
    e.map_or(0.0, |(aim_pdf, su)| aim_pdf * su.pdf(t))
}

/// The pdf with which the line light's own sampler (used at free-flight vertices and
/// surfaces) picks the point at distance s along it, from p.
#[inline]
fn line_point_pdf(light: &Light, p: DVec3, s: f64, how: LineSampling) -> f64 {
    match light {
        Light::Line(l) => l.pdf_s(p, s, how),
        _ => 1.0,
    }
}

/// Distance along a line light of a point on it (0 for other lights).
#[inline]
fn line_s(light: &Light, q: DVec3) -> f64 {
    match light {
        Light::Line(l) => (q - l.a.as_dvec3()).dot((l.b - l.a).as_dvec3().normalize()),
        _ => 0.0,
    }
}

/// The medium context of a scene: the medium, its plan and the integrator settings.
#[derive(Clone, Copy)]
struct Volume<'a> {
    m: &'a Medium,
    plan: MediumPlan,
}

impl Volume<'_> {
    /// Transmittance along a segment (t_max may be infinite).
    #[inline]
    fn tr(&self, o: DVec3, d: DVec3, t_max: f64, rng: &mut SampleRng) -> f64 {
        // On the side stream: ratio tracking's count of numbers varies (math::rng).
        rng.side(|r| {
            self.m
                .transmittance(o, d, t_max, self.plan.transmittance, &mut || r.f64())
        })
    }

    /// True when transmittances are the closed form (no noise, `analytic`): then optical
    /// depths add and one `exp` serves a whole shadow path (medium::passage).
    #[inline]
    fn closed_form(&self) -> bool {
        self.plan.transmittance == TransmittanceEstimator::Analytic && self.m.has_closed_form()
    }

    /// The segment [0, t_max] of o + t d prepared for [`Volume::point`] and the closed-form
    /// free flight (media without noise only).
    #[inline]
    fn passage(&self, o: DVec3, d: DVec3, t_max: f64) -> Option<Passage> {
        self.m.passage(o, d, t_max)
    }

    /// The transmittance of the whole segment [0, t_far], by the passage where the
    /// estimator is the closed form.
    #[inline]
    fn segment_tr(
        &self,
        seg: Option<&Passage>,
        (o, d, t_far): (DVec3, DVec3, f64),
        rng: &mut SampleRng,
    ) -> f64 {
        match seg
            .filter(|_| self.closed_form())
            .and_then(Passage::tau_total)
        {
            Some(tau) => (-tau).exp(),
            None => self.tr(o, d, t_far, rng),
        }
    }

    /// Free flight along o + t d on [0, t_far] (`Medium::sample_free_flight`), by the
    /// passage `seg` of that segment where the plan's method is the closed form.
    #[inline]
    fn free_flight(
        &self,
        seg: Option<&Passage>,
        (o, d, t_far): (DVec3, DVec3, f64),
        rng: &mut SampleRng,
    ) -> FreeFlight {
        if let Some(seg) = seg.filter(|_| self.plan.free_flight == FreeFlightMethod::ClosedForm)
            && let Some(total) = seg.tau_total()
        {
            let tau_star = -(-rng.f64()).ln_1p();
            if tau_star >= total {
                return FreeFlight::Pass;
            }
            if let Some(t) = seg.invert(tau_star) {
                return if t.is_finite() {
                    FreeFlight::Scatter { t: t.min(seg.t1) }
                } else {
                    FreeFlight::Pass
                };
            }
            // Out of the passage's range: the general form, with the same variate.
            return match self.m.collision_at_depth(o, d, t_far, tau_star) {
                Some(t) => FreeFlight::Scatter { t },
                None => FreeFlight::Pass,
            };
        }
        // On the side stream: delta tracking's count of numbers varies (math::rng).
        rng.side(|r| {
            self.m
                .sample_free_flight(o, d, t_far, self.plan.free_flight, &mut || r.f64())
        })
    }

    /// A collision forced into [0, t_far] (`Medium::sample_collision_in`): (t, the
    /// probability of colliding there), by the passage where there is one.
    #[inline]
    fn collision_in(
        &self,
        seg: Option<&Passage>,
        (o, d, t_far): (DVec3, DVec3, f64),
        u: f64,
    ) -> Option<(f64, f64)> {
        if let Some(seg) = seg
            && let Some(total) = seg.tau_total()
        {
            let p_collide = -(-total).exp_m1();
            if !(p_collide > 0.0) {
                return None;
            }
            let tau_star = -(-u * p_collide).ln_1p();
            let t = match seg.invert(tau_star) {
                Some(t) if t.is_finite() => t.min(seg.t1),
                Some(_) => return None,
                None => self.m.collision_at_depth(o, d, t_far, tau_star)?,
            };
            return Some((t, p_collide));
        }
        self.m.sample_collision_in(o, d, t_far, u)
    }

    /// sigma_t at the point p = o + t d of a segment and the attenuation from the ray's
    /// origin to it: by the passage where there is one, else the general estimators.
    #[inline]
    fn point(
        &self,
        seg: Option<&Passage>,
        (o, d, t): (DVec3, DVec3, f64),
        p: Vec3,
        rng: &mut SampleRng,
    ) -> AtPoint {
        if let Some((sigma, tau)) = seg.filter(|_| self.closed_form()).and_then(|s| s.at(t)) {
            return AtPoint {
                sigma,
                atten: Atten::tau(tau),
                exact: true,
            };
        }
        AtPoint {
            sigma: self.m.sigma_t(p.as_dvec3()),
            atten: Atten::scale(self.tr(o, d, t, rng)),
            exact: false,
        }
    }

    /// Free flight's density at the point of [`Volume::point`] on the segment [0, t_far]
    /// (`Medium::free_flight_pdf`): from the point's own sigma_t and optical depth where
    /// they are the closed form's.
    #[inline]
    fn free_flight_pdf(&self, at: &AtPoint, (o, d, t): (DVec3, DVec3, f64), t_far: f64) -> f64 {
        if at.exact {
            at.sigma * d.length() * at.atten.value()
        } else {
            self.m.free_flight_pdf(o, d, t_far, t)
        }
    }
}

/// sigma_t at a point of a segment and the attenuation from the segment's origin to it
/// ([`Volume::point`]); `exact` when both are the closed form's.
#[derive(Clone, Copy, Debug)]
struct AtPoint {
    sigma: f64,
    atten: Atten,
    exact: bool,
}

/// A transmittance as `scale * exp(-tau)`: closed forms give optical depths, which add, so
/// that a path to a light takes one `exp` at the end; estimators give their estimate as
/// the scale.
#[derive(Clone, Copy, Debug)]
struct Atten {
    tau: f64,
    scale: f64,
}

impl Atten {
    /// Optical depths beyond this attenuate to exactly 0 (exp(-745.2) rounds to 0).
    const TAU_BLACK: f64 = 745.2;

    fn tau(tau: f64) -> Atten {
        Atten { tau, scale: 1.0 }
    }

    fn scale(scale: f64) -> Atten {
        Atten { tau: 0.0, scale }
    }

    /// Both attenuations, one after the other.
    fn then(self, b: Atten) -> Atten {
        Atten {
            tau: self.tau + b.tau,
            scale: self.scale * b.scale,
        }
    }

    /// True when the transmittance is exactly 0.
    fn is_black(self) -> bool {
        !(self.scale > 0.0) || !(self.tau < Self::TAU_BLACK)
    }

    fn value(self) -> f64 {
        if self.tau == 0.0 {
            self.scale
        } else {
            self.scale * (-self.tau).exp()
        }
    }
}

/// Transmittance (medium) times visibility (surfaces) from p, a point in the medium, to a
/// light sample: its point, or out to infinity for a light at infinity (dist = +inf).
#[inline]
fn shadow_medium_to(
    scene: &Scene,
    vol: &Volume,
    p: Vec3,
    ls: &crate::light::LightSample,
    rng: &mut SampleRng,
    c: &mut Counters,
) -> f64 {
    if ls.dist.is_finite() {
        return shadow_medium(scene, vol, p, ls.p, rng, c);
    }
    if plan_has_surfaces(scene) {
        c.shadow += 1;
        if scene.accel.occluded(p, ls.wi, f32::INFINITY) {
            return 0.0;
        }
    }
    vol.tr(p.as_dvec3(), ls.wi.as_dvec3(), f64::INFINITY, rng)
}

/// [`shadow_medium_to`] from a point p whose sigma_t the caller has: by one optical depth
/// where the closed form allows ([`Medium::tau_between`]), to be combined before its `exp`.
#[inline]
fn shadow_medium_atten(
    scene: &Scene,
    vol: &Volume,
    (p, sigma_p): (Vec3, f64),
    ls: &crate::light::LightSample,
    rng: &mut SampleRng,
    c: &mut Counters,
) -> Atten {
    if !(ls.dist.is_finite() && vol.closed_form()) {
        return Atten::scale(shadow_medium_to(scene, vol, p, ls, rng, c));
    }
    shadow_point_atten(scene, vol, (p, sigma_p), ls.p, rng, c)
}

/// [`shadow_medium`] from a point p whose sigma_t the caller has, to q: as
/// [`shadow_medium_atten`].
#[inline]
fn shadow_point_atten(
    scene: &Scene,
    vol: &Volume,
    (p, sigma_p): (Vec3, f64),
    q: Vec3,
    rng: &mut SampleRng,
    c: &mut Counters,
) -> Atten {
    if !vol.closed_form() {
        return Atten::scale(shadow_medium(scene, vol, p, q, rng, c));
    }
    let v = q - p;
    let dist = v.length();
    if !(dist > 0.0) {
        return Atten::scale(0.0);
    }
    if plan_has_surfaces(scene) {
        c.shadow += 1;
        if scene.accel.occluded(p, v / dist, dist * (1.0 - 1e-5)) {
            return Atten::scale(0.0);
        }
    }
    let (pd, qd) = (p.as_dvec3(), q.as_dvec3());
    match vol.m.tau_between(pd, sigma_p, qd, vol.m.sigma_t(qd)) {
        Some(tau) => Atten::tau(tau),
        None => Atten::scale(vol.tr(pd, (v / dist).as_dvec3(), f64::from(dist), rng)),
    }
}

/// Transmittance (medium) times visibility (surfaces) from p to q, p a point in the medium.
#[inline]
fn shadow_medium(
    scene: &Scene,
    vol: &Volume,
    p: Vec3,
    q: Vec3,
    rng: &mut SampleRng,
    c: &mut Counters,
) -> f64 {
    let v = q - p;
    let dist = v.length();
    if !(dist > 0.0) {
        return 0.0;
    }
    let w = v / dist;
    // No surfaces: no BVH query (and none counted).
    if plan_has_surfaces(scene) {
        c.shadow += 1;
        if scene.accel.occluded(p, w, dist * (1.0 - 1e-5)) {
            return 0.0;
        }
    }
    vol.tr(p.as_dvec3(), w.as_dvec3(), f64::from(dist), rng)
}

#[inline]
fn plan_has_surfaces(scene: &Scene) -> bool {
    !scene.accel.is_empty()
}

/// One step of a traced path (`verity render --pixel X,Y --sample N`).
#[derive(Clone, Debug)]
pub struct TraceStep {
    /// What happened, in words and numbers.
    pub event: String,
    /// The radiance gathered so far, after this step.
    pub l: Vec3,
    /// The path throughput after this step.
    pub beta: Vec3,
}

/// The radiance arriving at the camera along `ray`.
pub fn radiance(
    scene: &Scene,
    plan: &Plan,
    ray: Ray,
    rng: &mut SampleRng,
    c: &mut Counters,
) -> Vec3 {
    Path::new(scene, plan, ray, rng, c, None).run()
}

/// [`radiance`], recording each continuation for the guide's training (integrator::guide):
/// where it left from, its direction and the radiance it then brought, over its density.
pub fn radiance_training(
    scene: &Scene,
    plan: &Plan,
    ray: Ray,
    rng: &mut SampleRng,
    c: &mut Counters,
    records: &mut Vec<Record>,
) -> Vec3 {
    let mut path = Path::new(scene, plan, ray, rng, c, None);
    path.records = Some(records);
    path.run()
}

/// [`radiance`], recording every step of the path in `trace`: the same random numbers in
/// the same order, so the same value.
pub fn radiance_traced(
    scene: &Scene,
    plan: &Plan,
    ray: Ray,
    rng: &mut SampleRng,
    c: &mut Counters,
    trace: &mut Vec<TraceStep>,
) -> Vec3 {
    Path::new(scene, plan, ray, rng, c, Some(trace)).run()
}

/// What a step leaves the path to do.
enum Next {
    /// Trace `ray` (the path continued from a scattering event).
    Trace,
    /// The segment reached its far end: a surface, or the environment.
    Reach,
    /// The path ends.
    End,
}

/// One camera path: the scene, its plan, the sample's random stream, and the path's state.
struct Path<'a, 'r> {
    scene: &'a Scene,
    plan: &'a Plan,
    vol: Option<Volume<'a>>,
    rng: &'r mut SampleRng,
    c: &'r mut Counters,
    trace: Option<&'r mut Vec<TraceStep>>,
    /// The ray being followed.
    ray: Ray,
    /// Radiance gathered so far.
    l: Vec3,
    /// The part of it the film keeps (`render --only`; unused without).
    kept: Vec3,
    /// Path throughput.
    beta: Vec3,
    prev: Prev,
    /// The point of the last surface event (for the pdf of emitters its ray may hit).
    prev_p: Vec3,
    /// Scattering events so far.
    events: u32,
    /// The equiangular set-up of each light on the current segment (for MIS at a
    /// collision on it).
    eq: SmallVec<[Option<EqSetup>; 8]>,
    /// Beside each set-up, its substitution towards the aim, for the sample and for the
    /// pdf at a collision on the segment (None: the technique cannot sample there). Kept
    /// apart so that a set-up stays small: copied whole it would be a call to memcpy, and
    /// the spot scenes were 4% to 6% slower for it.
    eq_su: SmallVec<[Option<Technique>; 8]>,
    /// The current segment's ray, prepared for the set-ups (with `eq`).
    along: Option<equiangular::Along>,
    /// Russian roulette left for after the next segment's in-scattering: the last
    /// continuation's importance (`roulette_after_segment`).
    rr_due: Option<f64>,
    /// The current segment's part in a medium with a closed form, prepared once for the
    /// questions its steps ask at several points (medium::passage).
    seg: Option<Passage>,
    /// The emitters' equiangular technique on the current segment (None where it did not
    /// sample), and at the last collision (for the MIS of the collision's next-event
    /// estimation and of an emitter its continuation hits).
    emitter_seg: Option<EmitterSegment>,
    emitter_coll: Option<EmitterCollision>,
    /// The light-aimed techniques of the direction mixture at the current vertex (empty:
    /// the BSDF or phase function alone).
    aims: Aims,
    /// The cones towards the lit spheres at the current vertex (`lit_sphere_sampling`).
    cones: Cones,
    /// The branch a split camera segment left for later: what lies beyond it.
    pending: Option<Fork>,
    /// A continuation whose weight waits for the first hit of its ray (footprints).
    deferred: Option<Deferred>,
    /// The lights' next-event estimate at the surface the current segment reaches was
    /// already taken (with the segment's transmittance as weight) before its free-flight
    /// choice: the surface event skips it. Set by `lights_before_choice`; cleared at each
    /// segment's start and each fork's, the only ways to a surface event, and by that event.
    lights_done: bool,
    /// The vertex the current ray left connected to the footprints' lit points
    /// (`connect`): the next-event estimation at the ray's hit is weighted against them.
    connected: bool,
    /// The guide's distribution at the current vertex, if it learnt one there.
    guide_cdf: Option<[f32; guide::BINS]>,
    /// Training the guide: the finished records, and the continuations of this branch
    /// still gathering (vertex, direction, density, radiance so far, throughput after the
    /// continuation's weight).
    records: Option<&'r mut Vec<Record>>,
    open: Vec<(Vec3, Vec3, f64, Vec3, Vec3)>,
    /// The largest contribution (its largest channel) a light's sample has added to this
    /// sample so far: the scale of the shadow rays' Russian roulette.
    added_max: f32,
    /// The product of the split's weights in beta (T or 1 - T; 1 without a split):
    /// Russian roulette divides it out, so that it does not undo the split.
    split_w: f32,
}

/// The mixture's fractions at one vertex (they sum to 1).
#[derive(Clone, Copy, Debug)]
struct Fractions {
    /// The BSDF's or phase function's.
    own: f64,
    /// The light-aimed techniques' (integrator::direction::Aims).
    aims: f64,
    /// The footprints' (integrator::footprint).
    foot: f64,
    /// The guide's (integrator::guide).
    guided: f64,
    /// The lit spheres' cones (integrator::direction::Cones).
    cones: f64,
}

/// A continuation drawn from a mixture with footprints: its weight f / p_mix needs the
/// footprints' densities, which need the first surface the ray hits
/// (integrator::footprint), so it is applied once the ray is traced.
#[derive(Clone, Copy)]
struct Deferred {
    /// The vertex the ray left.
    x: Vec3,
    /// f cos at a surface, the phase function at a medium collision.
    f: Vec3,
    /// The mixture's density of the direction without the footprints.
    p_rest: f64,
    /// The BSDF's or phase function's own density of it (for Russian roulette).
    p_own: f64,
    /// The footprints' fraction of the mixture at the vertex.
    frac: f64,
    /// The footprint (its index in the plan) and the lit point that drew the direction.
    drawn: Option<(usize, Vec3)>,
    /// The shading normal at a surface vertex; None at a medium collision.
    ns: Option<Vec3>,
}

/// Russian roulette's probability of survival for a path of throughput `beta_max` (its
/// largest channel) whose last continuation had the mixture's density `importance` times
/// the BSDF's or phase function's own (1 without a mixture), under the camera split's
/// weight `split_w`: min(1, beta_max importance / split_w).
///
/// That is the throughput as the BSDF's or phase function's sampling alone would have left
/// it. A direction the mixture aimed at a light has a small throughput because it was
/// likely to be drawn, and gathers much along its next segment (next to the light): by the
/// throughput alone, roulette kept such a path rarely and then with a large weight (on a
/// point light in fog, single samples 300 to 450 times their pixel's mean). So a surviving path's
/// throughput, beta / q, is at most split_w / importance.
#[inline(always)]
fn survival(beta_max: f32, importance: f64, split_w: f32) -> f32 {
    let importance = if importance.is_finite() && importance > 0.0 {
        importance as f32
    } else {
        1.0
    };
    (beta_max * importance / split_w).min(1.0)
}

/// The probability with which the shadow rays' roulette traces a light sample of
/// unoccluded contribution `unoccluded` under `scale` (`shadow_roulette` times the largest
/// contribution added so far), or None: below the scale it does not play. In proportion,
/// but never below the smallest normal f32, so that its inverse, the weight, stays finite
/// (any probability in (0, 1] with its inverse as the weight is unbiased; a tiny
/// contribution at a huge scale would otherwise give 1 / p = inf and 0 * inf = NaN).
#[inline(always)]
fn roulette_probability(unoccluded: f32, scale: f32) -> Option<f32> {
    (unoccluded < scale).then(|| (unoccluded / scale).max(f32::MIN_POSITIVE))
}

/// A path's state at the far end of a split segment.
#[derive(Clone, Copy)]
struct Fork {
    ray: Ray,
    beta: Vec3,
    split_w: f32,
    prev: Prev,
    events: u32,
    sp: Option<SurfacePoint>,
}

impl<'a, 'r> Path<'a, 'r> {
    fn new(
        scene: &'a Scene,
        plan: &'a Plan,
        ray: Ray,
        rng: &'r mut SampleRng,
        c: &'r mut Counters,
        trace: Option<&'r mut Vec<TraceStep>>,
    ) -> Self {
        let vol = match (&scene.volume, plan.medium) {
            (Some(m), Some(p)) => Some(Volume { m, plan: p }),
            _ => None,
        };
        Path {
            scene,
            plan,
            vol,
            rng,
            c,
            trace,
            ray,
            l: Vec3::ZERO,
            kept: Vec3::ZERO,
            beta: Vec3::ONE,
            prev: Prev::Camera,
            prev_p: Vec3::ZERO,
            events: 0,
            eq: SmallVec::new(),
            eq_su: SmallVec::new(),
            along: None,
            rr_due: None,
            seg: None,
            emitter_seg: None,
            emitter_coll: None,
            aims: Aims::default(),
            cones: Cones::default(),
            pending: None,
            deferred: None,
            lights_done: false,
            connected: false,
            guide_cdf: None,
            records: None,
            open: Vec::new(),
            added_max: 0.0,
            split_w: 1.0,
        }
    }

    /// Records a step when tracing (the text is only made then).
    #[inline(always)]
    fn note(&mut self, event: impl FnOnce() -> String) {
        if let Some(t) = self.trace.as_deref_mut() {
            t.push(TraceStep {
                event: event(),
                l: self.l,
                beta: self.beta,
            });
        }
    }

    /// Russian roulette on a light sample's shadow ray, whose contribution if unoccluded
    /// would be `unoccluded` (its largest channel): below `shadow_roulette` times the
    /// largest contribution already added to this sample, the ray is traced with
    /// probability unoccluded / that and its contribution divided by it. The weight to
    /// apply, or None: the ray is not traced (the sample adds nothing). Unbiased; the
    /// variance it adds to the sample is at most `shadow_roulette` times its largest
    /// contribution times the skipped one, and a traced ray adds at most that fraction of
    /// the largest contribution (no spikes).
    #[inline(always)]
    fn shadow_roulette(&mut self, unoccluded: f32) -> Option<f32> {
        let Some(p) = roulette_probability(unoccluded, self.plan.shadow_roulette * self.added_max)
        else {
            return Some(1.0);
        };
        // On the side stream: the roulette draws only below its scale (math::rng).
        if self.rng.side(SampleRng::f32) < p {
            Some(1.0 / p)
        } else {
            self.note(|| format!("shadow ray not traced (Russian roulette, p {p})"));
            None
        }
    }

    /// Adds a light's contribution to the sample (and to the roulette's scale).
    #[inline(always)]
    fn add_light(&mut self, add: Vec3, order: u32, source: LightSource) {
        self.gather(add, order, source);
        self.added_max = self.added_max.max(add.max_element());
    }

    /// Adds a contribution of this order (scattering events between its source and the
    /// camera) from this source to the radiance, and to the part the film keeps
    /// (`render --only`).
    #[inline(always)]
    fn gather(&mut self, add: Vec3, order: u32, source: LightSource) {
        self.l += add;
        if let Some(only) = &self.scene.render.only
            && only.keeps(order, source)
        {
            self.kept += add;
        }
    }

    /// Follows the path to its end: segment after segment, each through the medium to a
    /// surface or the environment, with the scattering events between them; then the
    /// branch a split camera segment left for later, if any.
    #[inline(always)]
    fn run(mut self) -> Vec3 {
        let (o, d) = (self.ray.o, self.ray.d);
        self.note(|| format!("ray o={o} d={d}"));
        'segments: loop {
            let mut sp = self.find_surface();
            let mut next = match self.deferred.take() {
                Some(d) if !self.resolve_deferred(d, sp.as_ref()) => Next::End,
                _ => match self.vol {
                    Some(vol) => self.through_medium(vol, sp),
                    None => Next::Reach,
                },
            };
            loop {
                next = match next {
                    Next::Trace => continue 'segments,
                    Next::Reach => match sp {
                        None => {
                            self.escape();
                            Next::End
                        }
                        Some(s) => self.surface_event(&s),
                    },
                    Next::End => {
                        self.close_records();
                        let Some(f) = self.pending.take() else {
                            break 'segments;
                        };
                        // The split camera segment's other branch: what lies beyond it.
                        self.ray = f.ray;
                        self.beta = f.beta;
                        self.split_w = f.split_w;
                        self.prev = f.prev;
                        self.events = f.events;
                        self.connected = false;
                        self.lights_done = false;
                        // A roulette left for the ended branch's next segment is not this
                        // branch's.
                        self.rr_due = None;
                        // Its numbers from a stream of its own, whose first ones are Sobol'
                        // points like the first branch's (the surface's light samples and
                        // continuation; past the first branch's, they were independent).
                        self.rng.branch(1);
                        sp = f.sp;
                        self.note(|| {
                            "the camera segment's other branch: what lies beyond it".into()
                        });
                        if self.beta.max_element() <= 0.0 {
                            Next::End
                        } else {
                            Next::Reach
                        }
                    }
                };
            }
        }
        if self.scene.render.only.is_some() {
            self.kept
        } else {
            self.l
        }
    }

    /// The closest surface along the ray.
    #[inline(always)]
    fn find_surface(&mut self) -> Option<SurfacePoint> {
        let sp = if self.plan.has_surfaces {
            self.c.closest += 1;
            SurfacePoint::find(self.scene, &self.ray, f32::INFINITY)
        } else {
            None
        };
        match &sp {
            Some(s) => self.note(|| {
                format!(
                    "hit at t={} p={} ns={} material {}",
                    s.t, s.p, s.ns, s.material
                )
            }),
            None => self.note(|| "no surface along the ray".into()),
        }
        sp
    }

    /// The segment through the medium to the surface `sp` (or to infinity): its
    /// attenuation, the light scattered along it, and a collision that scatters the path.
    ///
    /// Free flight chooses between the collision (probability 1 - T) and what lies beyond
    /// (T), each with weight 1. With `split` in the plan, that binary choice is replaced
    /// where it only adds variance: the camera segment follows both branches (the
    /// collision forced into the segment with weight 1 - T now, what lies beyond with
    /// weight T after this path ends), a segment whose far end adds nothing (no surface,
    /// no environment) forces its collision, and one whose collision could gather nothing
    /// takes the weight T. All unbiased: each is the free-flight choice's expectation over
    /// one of its branches.
    #[inline(always)]
    fn through_medium(&mut self, vol: Volume<'a>, sp: Option<SurfacePoint>) -> Next {
        let t_far = sp.map_or(f64::INFINITY, |s| f64::from(s.t));
        let (o, d) = (self.ray.o.as_dvec3(), self.ray.d.as_dvec3());
        self.lights_done = false;
        self.seg = vol.passage(o, d, t_far);
        if !vol.plan.scatters {
            // Absorption only: the segment's transmittance, no collisions.
            self.beta *= vol.segment_tr(self.seg.as_ref(), (o, d, t_far), self.rng) as f32;
            self.note(|| "absorbing medium: throughput times the segment's transmittance".into());
            return if self.beta.max_element() <= 0.0 || !self.due_roulette() {
                Next::End
            } else {
                Next::Reach
            };
        }
        self.segment_inscatter(vol, t_far);
        self.segment_emitters(vol, t_far);
        if !self.due_roulette() {
            return Next::End;
        }
        if vol.plan.split {
            if !self.collision_can_gather(vol) {
                // A collision here would end the path with nothing gathered but the
                // environment, which the segment gathers without one.
                self.segment_environment(vol, t_far);
                self.beta *= vol.segment_tr(self.seg.as_ref(), (o, d, t_far), self.rng) as f32;
                self.note(|| {
                    "no collision could gather: throughput times the segment's transmittance".into()
                });
                return if self.beta.max_element() <= 0.0 {
                    Next::End
                } else {
                    Next::Reach
                };
            }
            let beyond_adds = sp.is_some() || self.plan.has_environment;
            let camera = matches!(self.prev, Prev::Camera);
            if camera && beyond_adds && vol.plan.split_camera {
                // Both branches, with the closed form's weights T and 1 - T (a partition
                // of one: a furnace stays exact). What lies beyond waits until this path
                // ends.
                let tau = match self.seg.as_ref().and_then(Passage::tau_total) {
                    Some(tau) => tau,
                    None => vol.m.envelope_optical_depth(o, d, t_far),
                };
                let tr = (-tau).exp();
                self.pending = Some(Fork {
                    ray: self.ray,
                    beta: self.beta * tr as f32,
                    split_w: self.split_w * tr as f32,
                    prev: self.prev,
                    events: self.events,
                    sp,
                });
                return self.forced_collision(vol, t_far, true);
            }
            if !beyond_adds {
                return self.forced_collision(vol, t_far, false);
            }
        }
        // The segment's optical depth where free flight's choice has a closed form.
        let closed_total = self
            .seg
            .and_then(|s| s.tau_total())
            .filter(|_| vol.plan.free_flight == FreeFlightMethod::ClosedForm);
        let mixed_total = closed_total.filter(|_| vol.plan.collision_mix > 0.0);
        let t = if let Some(total) = mixed_total {
            // Free flight's choice between a collision and what lies beyond, by the
            // closed form; the collision's place from the mixture (place_collision).
            let u = self.rng.f64();
            let p_collide = -(-total).exp_m1();
            if let Some(s) = sp.as_ref().filter(|_| vol.plan.lights_beyond) {
                self.lights_before_choice(s, 1.0 - p_collide);
            }
            if !(u < p_collide) {
                return Next::Reach;
            }
            if self.events >= self.plan.max_depth {
                return Next::End;
            }
            let Some((t, _, ratio)) = self.place_collision(vol, (o, d, t_far), u / p_collide)
            else {
                return Next::Reach;
            };
            self.beta *= ratio as f32;
            self.note(|| format!("collision placed at t={t} (mixture weight {ratio})"));
            t
        } else {
            if let Some(total) = closed_total
                && let Some(s) = sp.as_ref().filter(|_| vol.plan.lights_beyond)
            {
                self.lights_before_choice(s, (-total).exp());
            }
            let flight = vol.free_flight(self.seg.as_ref(), (o, d, t_far), self.rng);
            let FreeFlight::Scatter { t } = flight else {
                return Next::Reach;
            };
            t
        };
        if self.events >= self.plan.max_depth {
            // The last event was spent: the ray could only have gone on to the environment.
            return Next::End;
        }
        self.medium_event(vol, t_far, t)
    }

    /// The collision branch alone: a collision forced into [0, t_far] with weight 1 - T
    /// where the medium has a closed form (`split`: that weight is the split's, which
    /// Russian roulette divides out); elsewhere free flight's collision, the branch
    /// ending where it passes (the same expectation).
    #[inline(always)]
    fn forced_collision(&mut self, vol: Volume<'a>, t_far: f64, split: bool) -> Next {
        let (o, d) = (self.ray.o.as_dvec3(), self.ray.d.as_dvec3());
        let u = self.rng.f64();
        let t = if vol.m.has_closed_form() {
            let Some((t, p_collide, ratio)) = self.place_collision(vol, (o, d, t_far), u) else {
                return Next::End;
            };
            self.beta *= (p_collide * ratio) as f32;
            if ratio != 1.0 {
                self.note(|| format!("collision placed at t={t} (mixture weight {ratio})"));
            }
            if split {
                self.split_w *= p_collide as f32;
            }
            t
        } else {
            let flight = vol.free_flight(self.seg.as_ref(), (o, d, t_far), self.rng);
            let FreeFlight::Scatter { t } = flight else {
                return Next::End;
            };
            t
        };
        self.medium_event(vol, t_far, t)
    }

    /// The place of a collision known to happen on the current segment [0, t_far] (a
    /// medium with a closed form), from one uniform `u`: free flight's place, conditional
    /// on colliding there, for `u` below 1 - `collision_mix`, else an equiangular sample
    /// about one of the lights that can reach the segment, each as likely. Returns (t, the
    /// probability of colliding on the segment, free flight's conditional density at t
    /// over the mixture's: the one-sample balance heuristic's weight).
    #[inline]
    fn place_collision(
        &self,
        vol: Volume<'a>,
        (o, d, t_far): (DVec3, DVec3, f64),
        u: f64,
    ) -> Option<(f64, f64, f64)> {
        let passage = self.seg.and_then(|s| Some((s, s.tau_total()?)));
        let Some((seg, total)) = passage.filter(|_| vol.plan.collision_mix > 0.0) else {
            return vol
                .collision_in(self.seg.as_ref(), (o, d, t_far), u)
                .map(|(t, p)| (t, p, 1.0));
        };
        // Each light's set-up for the collision: a spot's about its apex over the whole
        // segment (beside its beam, near the apex, light scattered once is as bright as
        // inside it), the others' those of the segment's in-scattering. The spots' are
        // made first, then referenced with the others' (a set-up is 96 bytes: copied into
        // a list of eight, each was a call to memcpy).
        let is_spot = |k: usize| matches!(self.scene.lights[self.plan.lights[k]], Light::Spot(_));
        let mut apexes: SmallVec<[equiangular::Setup; 2]> = SmallVec::new();
        let spots = self.plan.collision_lights.iter().any(|&k| is_spot(k));
        let clip = spots.then(|| vol.m.clip(o, d, t_far)).flatten();
        let along = clip.and_then(|_| equiangular::Along::new(o, d));
        if let (Some((t0, t1)), Some(along)) = (clip, along.as_ref()) {
            for &k in &self.plan.collision_lights {
                let light = &self.scene.lights[self.plan.lights[k]];
                if let Light::Spot(sp) = light {
                    let apex = sp.position.as_dvec3();
                    // Within the light's `range`, as the in-scattering's set-ups.
                    let (t0, t1) = match light.reach() {
                        None => (t0, t1),
                        Some((c, r)) => match clip_to_ball(o, d, c.as_dvec3(), f64::from(r)) {
                            Some((a, b)) => (t0.max(a), t1.min(b)),
                            None => continue,
                        },
                    };
                    let t1 = cut_far(o, d, t0, t1, apex);
                    apexes.extend(equiangular::Setup::along(
                        along,
                        t0,
                        t1,
                        apex,
                        &vol.plan.equiangular,
                    ));
                }
            }
        }
        let sus: SmallVec<[&equiangular::Setup; 8]> = self
            .plan
            .collision_lights
            .iter()
            .filter(|&&k| !is_spot(k))
            .filter_map(|&k| self.eq_su.get(k).and_then(Option::as_ref)?.plain())
            .chain(&apexes)
            .collect();
        mixed_collision(&vol, &seg, total, (o, d, t_far), &sus, u)
    }

    /// Whether a collision on the current segment could add anything: a continuation
    /// that gathers (not the last event), or light gathered at the collision itself (an
    /// emitting surface's next-event estimation, or the free-flight technique, used for a
    /// light unless equiangular samples cover it here). The environment's light scattered
    /// on a segment whose collision could not gather is `segment_environment`'s.
    #[inline(always)]
    fn collision_can_gather(&self, vol: Volume<'a>) -> bool {
        let max = self.plan.max_depth;
        if self.events >= max {
            return false;
        }
        if self.events + 1 < max {
            return true;
        }
        let emitters_sampled = matches!(
            self.plan.emitters,
            Some(EmitterSampling::Mis | EmitterSampling::LightOnly)
        ) && !self.scene.emitters.is_empty();
        emitters_sampled
            || vol.plan.sampling != DistanceSampling::Equiangular
            || self.eq.len() < self.plan.lights.len()
            || self.eq.iter().any(Option::is_none)
    }

    /// Direct light scattered towards the camera along the segment [0, t_far]: the
    /// equiangular technique, one sample per light (records each light's set-up in `eq`
    /// for the collision's MIS).
    #[inline(always)]
    fn segment_inscatter(&mut self, vol: Volume<'a>, t_far: f64) {
        self.eq.clear();
        self.eq_su.clear();
        if self.events >= self.plan.max_depth || vol.plan.sampling == DistanceSampling::FreeFlight {
            return;
        }
        let (o, d) = (self.ray.o.as_dvec3(), self.ray.d.as_dvec3());
        let Some((t0, t1)) = vol.m.clip(o, d, t_far) else {
            return;
        };
        let seg = self.seg;
        // The ray's length and unit directions once for every light's set-up.
        let (along, unit) = (equiangular::Along::new(o, d), d.normalize());
        self.along = along;
        let kernel = &vol.plan.equiangular;
        for &li in &self.plan.lights {
            let light = &self.scene.lights[li];
            let u_aim = self.rng.f64();
            let u_t = self.rng.f64();
            let setup = eq_setup(light, (o, d, unit), t0, t1, u_aim);
            let su = setup
                .and_then(|e| eq_technique(light, along.as_ref()?, &e, kernel, vol.plan.falloff));
            self.eq.push(setup);
            self.eq_su.push(su);
            let Some(e) = setup else { continue };
            let Some(su) = su else { continue };
            let (t, pdf_t) = su.sample(u_t);
            let p_eq = pdf_t * e.aim_pdf;
            let p = self.ray.o + self.ray.d * t as f32;
            let Some(ls) = aim_sample(light, p, e.aim.as_vec3()) else {
                continue;
            };
            let at = vol.point(seg.as_ref(), (o, d, t), p, self.rng);
            let (sigma_t, tr_cam) = (at.sigma, at.atten);
            let w = match vol.plan.sampling {
                DistanceSampling::Mis => {
                    let s = line_s(light, e.aim);
                    let p_ff = vol.free_flight_pdf(&at, (o, d, t), t_far)
                        * line_point_pdf(light, p.as_dvec3(), s, self.plan.line_sampling);
                    power_heuristic(p_eq, p_ff)
                }
                _ => 1.0,
            };
            let ph = phase::hg_eval(ls.wi.as_dvec3().dot(d), vol.m.g());
            let f = sigma_t * vol.m.albedo() * (ph * w / p_eq);
            if f.max_element() <= 0.0 || tr_cam.is_black() {
                continue;
            }
            let unoccluded = (self.beta * ls.li * (f * tr_cam.value()).as_vec3()).max_element();
            let Some(rr) = self.shadow_roulette(unoccluded) else {
                continue;
            };
            let tr_light =
                shadow_medium_atten(self.scene, &vol, (p, sigma_t), &ls, self.rng, self.c);
            let tr = tr_cam.then(tr_light).value();
            let add = self.beta * ls.li * (f * tr).as_vec3() * rr;
            self.add_light(add, self.events + 1, LightSource::Light(li));
            self.note(|| {
                format!(
                    "light {} ({}) in-scattered at t={t} (equiangular, weight {w}): + {add}",
                    li + 1,
                    light.kind_name()
                )
            });
        }
    }

    /// Light of the emitting triangles scattered towards the camera along the segment
    /// [0, t_far]: one emitter point chosen as next-event estimation chooses it (triangle
    /// in proportion to its power, uniform in area), then a distance along the segment by
    /// equiangular sampling towards it; weighted by the power heuristic against a
    /// collision at that distance gathering the same point by next-event estimation or by
    /// its continuation (in the measure (t, area on the emitter)). Records the segment in
    /// `emitter_seg` for the MIS of those two.
    #[inline(always)]
    fn segment_emitters(&mut self, vol: Volume<'a>, t_far: f64) {
        self.emitter_seg = None;
        if !self.plan.emitter_equiangular || self.events >= self.plan.max_depth {
            return;
        }
        let Some(mode) = self.plan.emitters else {
            return;
        };
        let (o, d) = (self.ray.o.as_dvec3(), self.ray.d.as_dvec3());
        let Some((t0, t1)) = vol.m.clip(o, d, t_far) else {
            return;
        };
        let seg = EmitterSegment {
            o,
            d,
            t0,
            t1,
            g: vol.plan.equiangular.g(),
        };
        self.emitter_seg = Some(seg);
        let (u, uv, u_t) = (self.rng.f64(), self.rng.f32x2(), self.rng.f64());
        let Some(y) = self.scene.emitters.sample_point(u, uv) else {
            return;
        };
        let (yd, n) = (y.p.as_dvec3(), y.n.as_dvec3());
        let Some((a, b)) = seg.interval(yd, n, y.two_sided) else {
            return;
        };
        let Some((t, pdf_t)) = equiangular::sample(o, d, a, b, yd, seg.g, u_t) else {
            return;
        };
        let x = self.ray.o + self.ray.d * t as f32;
        let v = y.p - x;
        let d2 = v.length_squared();
        if !(d2 > 0.0) {
            return;
        }
        let wi = v / d2.sqrt();
        let le = emitted(y.emission, y.n, y.two_sided, -wi);
        let g = f64::from(y.n.dot(wi).abs()) / f64::from(d2);
        if le.max_element() <= 0.0 || !(g > 0.0) {
            return;
        }
        let ph = phase::hg_eval(wi.as_dvec3().dot(d), vol.m.g());
        // The densities of the three techniques for (t, y).
        let p_eq = pdf_t * y.pdf_area;
        let nee = matches!(mode, EmitterSampling::Mis | EmitterSampling::LightOnly);
        let cont = matches!(mode, EmitterSampling::Mis | EmitterSampling::BsdfOnly)
            && self.events + 1 < self.plan.max_depth;
        let at = vol.point(self.seg.as_ref(), (o, d, t), x, self.rng);
        let w = if nee || cont {
            let p_ff = vol.free_flight_pdf(&at, (o, d, t), t_far);
            let p_nee = if nee { p_ff * y.pdf_area } else { 0.0 };
            let p_cont = if cont {
                let mixing = self.aim_from(x, None);
                let p_dir = self.mixture_pdf(mixing, ph, wi.as_dvec3())
                    + self.footprint_term(mixing, x, y.p, y.n);
                p_ff * p_dir * g
            } else {
                0.0
            };
            power_heuristic3(p_eq, p_nee, p_cont)
        } else {
            1.0
        };
        let f = at.sigma * vol.m.albedo() * (ph * g * w / p_eq);
        if f.max_element() <= 0.0 || at.atten.is_black() {
            return;
        }
        let tr_light = shadow_point_atten(self.scene, &vol, (x, at.sigma), y.p, self.rng, self.c);
        let tr = at.atten.then(tr_light).value();
        let add = self.beta * le * (f * tr).as_vec3();
        self.gather(add, self.events + 1, LightSource::Emission);
        self.note(|| {
            format!(
                "emitter point {} in-scattered at t={t} (equiangular, weight {w}): + {add}",
                y.p
            )
        });
    }

    /// A free-flight collision at distance t on the segment [0, t_far]: the albedo, the
    /// direct light by the free-flight technique where the plan asks for it, and the
    /// continuation.
    #[inline(always)]
    fn medium_event(&mut self, vol: Volume<'a>, t_far: f64, t: f64) -> Next {
        let (o, d) = (self.ray.o.as_dvec3(), self.ray.d.as_dvec3());
        self.events += 1;
        self.beta *= vol.m.albedo().as_vec3();
        let p = self.ray.o + self.ray.d * t as f32;
        let events = self.events;
        self.note(|| format!("medium collision {events} at t={t} p={p}"));
        // sigma_t and free flight's density here, once for every light and the emitters,
        // and only where asked for (the equiangular samples may cover every light).
        let eq_covers = |k: usize| {
            vol.plan.sampling == DistanceSampling::Equiangular
                && self.eq.get(k).copied().flatten().is_some()
        };
        let nee = (0..self.plan.lights.len()).any(|k| !eq_covers(k));
        let want_p_ff =
            (nee && vol.plan.sampling == DistanceSampling::Mis) || self.emitter_seg.is_some();
        let (sigma_p, p_ff) = if nee || want_p_ff {
            match self.seg.and_then(|s| s.at(t)) {
                Some((sigma, tau)) => (sigma, sigma * d.length() * (-tau).exp()),
                None => (
                    vol.m.sigma_t(p.as_dvec3()),
                    if want_p_ff {
                        vol.m.free_flight_pdf(o, d, t_far, t)
                    } else {
                        0.0
                    },
                ),
            }
        } else {
            (0.0, 0.0)
        };
        for (k, &li) in self.plan.lights.iter().enumerate() {
            let light = &self.scene.lights[li];
            let u = self.rng.f32();
            let setup = self.eq.get(k).copied().flatten();
            if vol.plan.sampling == DistanceSampling::Equiangular && setup.is_some() {
                // The equiangular samples cover this light on this segment.
                continue;
            }
            let Some(ls) = light.sample(p, u, self.plan.line_sampling) else {
                continue;
            };
            let w = if vol.plan.sampling == DistanceSampling::Mis {
                let p_ff = p_ff
                    * line_point_pdf(
                        light,
                        p.as_dvec3(),
                        line_s(light, ls.p.as_dvec3()),
                        self.plan.line_sampling,
                    );
                // The equiangular technique's pdf for the same (t, emitting point): on a
                // line light its aim has the joint sampler's pdf, the light itself
                // otherwise.
                let at_point = setup.and_then(|e| match e.line {
                    Some(toward) => {
                        let su = equiangular::Setup::along(
                            self.along.as_ref()?,
                            e.t0,
                            e.t1,
                            ls.p.as_dvec3(),
                            &vol.plan.equiangular,
                        )?;
                        Some((
                            toward.pdf(line_s(light, ls.p.as_dvec3())),
                            Technique::Plain(su),
                        ))
                    }
                    None => Some((e.aim_pdf, self.eq_su.get(k).copied().flatten()?)),
                });
                power_heuristic(p_ff, eq_pdf(at_point, t))
            } else {
                1.0
            };
            let ph = phase::hg_eval(ls.wi.as_dvec3().dot(d), vol.m.g()) as f32;
            let contrib = self.beta * ls.li * (ph * w as f32);
            if contrib.max_element() <= 0.0 {
                continue;
            }
            let Some(rr) = self.shadow_roulette(contrib.max_element()) else {
                continue;
            };
            let contrib = contrib * rr;
            let tr =
                shadow_medium_atten(self.scene, &vol, (p, sigma_p), &ls, self.rng, self.c).value();
            self.add_light(contrib * tr as f32, self.events, LightSource::Light(li));
            self.note(|| {
                format!(
                    "light {} ({}) at the collision (free flight, weight {w}): + {}",
                    li + 1,
                    light.kind_name(),
                    contrib * tr as f32
                )
            });
        }
        let last = self.events == self.plan.max_depth;
        // The light-aimed techniques at p, once: the emitters' MIS and the continuation
        // both use them (the last event has no continuation).
        let mixing = if last { None } else { self.aim_from(p, None) };
        self.emitter_coll = self
            .emitter_seg
            .map(|seg| EmitterCollision { seg, t, p_ff });
        self.medium_emitters(vol, p, last, mixing);
        if !last {
            self.connect(Vertex::Medium { p, d, vol }, mixing);
        }
        if last {
            // The environment's light scattered here: no continuation will escape towards
            // it (a collision before the last gathers it that way).
            self.environment_at(vol, p, self.beta, self.events);
            let m = self.plan.max_depth;
            self.note(|| format!("max_depth {m} reached"));
            return Next::End;
        }
        self.continue_from_medium(vol, p, mixing)
    }

    /// The environment's light scattered on the last segment where no collision is placed
    /// (it would be the last event, with nothing else to gather): a place drawn as a
    /// collision's given one on the segment, its probability and the albedo the weight (in
    /// noise fog free flight's own collision, or none), then `environment_at` there. A
    /// collision placed on the last segment for another reason gathers it itself
    /// (`medium_event`), never both.
    #[inline(always)]
    fn segment_environment(&mut self, vol: Volume<'a>, t_far: f64) {
        // After the last event (the last surface's continuation, kept for the escape's
        // weight) a scattering would be one too many.
        if !self.plan.has_environment || self.events >= self.plan.max_depth {
            return;
        }
        let (o, d) = (self.ray.o.as_dvec3(), self.ray.d.as_dvec3());
        // A closed form: a place given a collision, weighted by its probability; noise: free
        // flight's own collision (delta tracking), or none.
        let (t, p_collide) = if vol.m.has_closed_form() {
            let u = self.rng.f64();
            match vol.collision_in(self.seg.as_ref(), (o, d, t_far), u) {
                Some(place) => place,
                None => return,
            }
        } else {
            match vol.free_flight(self.seg.as_ref(), (o, d, t_far), self.rng) {
                FreeFlight::Scatter { t } => (t, 1.0),
                FreeFlight::Pass => return,
            }
        };
        let p = self.ray.o + self.ray.d * t as f32;
        let beta = self.beta * (vol.m.albedo() * p_collide).as_vec3();
        self.environment_at(vol, p, beta, self.events + 1);
    }

    /// The environment seen from a scattering point p in the medium, with throughput
    /// `beta` there: one direction from the phase function (weight 1: no other technique
    /// gathers it here), the transmittance out of the medium along it, 0 where a surface
    /// is in the way.
    #[inline(always)]
    fn environment_at(&mut self, vol: Volume<'a>, p: Vec3, beta: Vec3, order: u32) {
        if !self.plan.has_environment {
            return;
        }
        self.rng.fit_in_run(2);
        let (u1, u2) = (self.rng.f64(), self.rng.f64());
        let (wi, _) = phase::hg_sample(self.ray.d.as_dvec3(), vol.m.g(), u1, u2);
        let ls = crate::light::LightSample {
            wi: wi.as_vec3(),
            dist: f32::INFINITY,
            p,
            li: self.scene.environment,
        };
        let tr = shadow_medium_to(self.scene, &vol, p, &ls, self.rng, self.c);
        let add = beta * self.scene.environment * tr as f32;
        self.gather(add, order, LightSource::Environment);
        self.note(|| format!("the environment scattered at {p}, towards {wi}: + {add}"));
    }

    /// Next-event estimation of the emitting triangles at a medium collision at p: one
    /// point, weighted against the continuation's chance of finding it (the phase
    /// function's, or the mixture's when `mixing`), except at the last event, which has no
    /// continuation.
    #[inline(always)]
    fn medium_emitters(
        &mut self,
        vol: Volume<'a>,
        p: Vec3,
        last: bool,
        mixing: Option<&DirectionPlan>,
    ) {
        let Some(mode) = self.plan.emitters else {
            return;
        };
        if mode == EmitterSampling::BsdfOnly || self.scene.emitters.is_empty() {
            return;
        }
        let (u, uv) = (self.rng.f64(), self.rng.f32x2());
        let Some(es) = self.scene.emitters.sample(p, u, uv) else {
            return;
        };
        let (d, g) = (self.ray.d.as_dvec3(), vol.m.g());
        let wi = es.wi.as_dvec3();
        let ph = phase::hg_eval(wi.dot(d), g);
        let w = if let Some(ce) = self.emitter_coll {
            // Against the segment's equiangular technique too, in the measure (t, solid
            // angle at p): its density there is p_eq(t | point) times the point's, free
            // flight's p_ff(t) times the point's or the continuation's.
            let p_point = f64::from(es.pdf);
            let p_eq = ce
                .seg
                .pdf(es.p.as_dvec3(), es.n.as_dvec3(), es.two_sided, ce.t);
            let p_cont = if last || mode == EmitterSampling::LightOnly {
                0.0
            } else {
                ce.p_ff
                    * (self.mixture_pdf(mixing, ph, wi)
                        + self.footprint_term(mixing, p, es.p, es.n))
            };
            power_heuristic3(ce.p_ff * p_point, p_eq * p_point, p_cont)
        } else if last || mode == EmitterSampling::LightOnly {
            1.0
        } else {
            let p_cont =
                self.mixture_pdf(mixing, ph, wi) + self.footprint_term(mixing, p, es.p, es.n);
            power_heuristic(f64::from(es.pdf), p_cont)
        };
        let contrib = self.beta * es.le * (ph * w / f64::from(es.pdf)) as f32;
        if contrib.max_element() <= 0.0 {
            return;
        }
        let tr = shadow_medium(self.scene, &vol, p, es.p, self.rng, self.c);
        let add = contrib * tr as f32;
        self.gather(add, self.events, LightSource::Emission);
        self.note(|| {
            format!(
                "emitter point {} from the collision (weight {w}): + {add}",
                es.p
            )
        });
    }

    /// No light-aimed technique, cone or guide distribution at the current vertex.
    #[inline(always)]
    fn clear_mixture(&mut self) {
        self.aims.clear();
        self.cones.clear();
        self.guide_cdf = None;
    }

    /// The light-aimed techniques of the mixture at vertex c (a surface's: with its
    /// geometric normal), when the plan mixes: the plan's mixture when some light can be
    /// aimed at from c.
    #[inline(always)]
    fn aim_from(&mut self, c: Vec3, normal: Option<Vec3>) -> Option<&'a DirectionPlan> {
        self.clear_mixture();
        let dp = self.plan.direction.as_ref()?;
        let lights = &self.scene.lights;
        self.aims.at(
            c.as_dvec3(),
            normal.map(Vec3::as_dvec3),
            dp.lights
                .iter()
                .zip(&dp.reach)
                .map(|(&i, &r)| (&lights[i], r)),
        );
        if !dp.spheres.is_empty() {
            self.cones
                .at(c.as_dvec3(), normal.map(Vec3::as_dvec3), &dp.spheres);
        }
        // At a surface, the cell's distribution times the cosine about the normal at the
        // bins' centres (a floor of a twentieth keeps every bin of the cell possible); in a
        // medium the cell's own (the phase function is mild next to the cell's lobes, and
        // 64 evaluations of it per vertex cost more than they saved).
        if let Some(cell) = dp.guide.as_deref().and_then(|g| g.at(c)) {
            let mut local = *cell;
            let ok = match normal {
                Some(n) => guide::product(cell, |w| w.dot(n).max(0.0) + 0.05, &mut local),
                None => true,
            };
            self.guide_cdf = ok.then_some(local);
        }
        (!self.aims.is_empty()
            || !self.cones.is_empty()
            || !dp.footprints.is_empty()
            || !dp.connections.is_empty()
            || self.guide_cdf.is_some())
        .then_some(dp)
    }

    /// The mixture's fractions at this vertex (aims, cones and guide set): the BSDF's or
    /// phase function's, the light-aimed techniques', the footprints', the guide's, the
    /// lit spheres' cones'. The cones take [`CONE_FRACTION`] where the vertex sees a lit
    /// sphere; the other techniques present share what the BSDF leaves of the rest equally,
    /// except that the aims and the footprints split their two shares n : 1 for n lights
    /// aimed at.
    #[inline(always)]
    fn fractions(&self, dp: &DirectionPlan) -> Fractions {
        let present = [
            !self.aims.is_empty(),
            !dp.footprints.is_empty(),
            self.guide_cdf.is_some(),
        ];
        let cones = if self.cones.is_empty() {
            0.0
        } else {
            CONE_FRACTION
        };
        let n = present.iter().filter(|&&p| p).count();
        if n == 0 {
            return Fractions {
                own: 1.0 - cones,
                aims: 0.0,
                foot: 0.0,
                guided: 0.0,
                cones,
            };
        }
        let rest = 1.0 - cones;
        let alpha = dp.bsdf_fraction * rest;
        let share = (1.0 - dp.bsdf_fraction) * rest / n as f64;
        let f = |p: bool| if p { share } else { 0.0 };
        // With both, the aims and the footprints split their two shares as if the
        // footprints were one more light: the lit surfaces are one source among the lights
        // (docs/PERFORMANCE.md, thirteenth session; one light: a share each, as before).
        let (aims, foot) = if present[0] && present[1] {
            let lights = dp.lights.len().max(1) as f64;
            let pair = 2.0 * share;
            (pair * lights / (lights + 1.0), pair / (lights + 1.0))
        } else {
            (f(present[0]), f(present[1]))
        };
        Fractions {
            own: alpha,
            aims,
            foot,
            guided: f(present[2]),
            cones,
        }
    }

    /// The mixture's direction at vertex x when `u_pick` (in [own, 1)) chose one of the
    /// techniques beside the BSDF's or phase function's: a light aim, the guide or a
    /// footprint, by their fractions; with the footprint and point that drew it, if one did.
    /// None: the technique found no direction (the path ends).
    #[inline(always)]
    fn draw_aimed(
        &mut self,
        dp: &DirectionPlan,
        x: Vec3,
        u_pick: f64,
        u: [f64; 3],
    ) -> Option<(DVec3, Option<(usize, Vec3)>)> {
        let Fractions {
            own,
            aims,
            foot,
            guided,
            cones,
        } = self.fractions(dp);
        let u_rest = u_pick - own;
        if aims > 0.0 && (u_rest < aims || (cones == 0.0 && foot == 0.0 && guided == 0.0)) {
            return Some((self.aims.sample(u_rest / aims, u)?, None));
        }
        let u_rest = u_rest - aims;
        if cones > 0.0 && (u_rest < cones || (foot == 0.0 && guided == 0.0)) {
            return Some((self.cones.sample(u_rest / cones, u[0], u[1])?, None));
        }
        let u_rest = u_rest - cones;
        if guided > 0.0 && (u_rest >= foot || foot == 0.0) {
            let cdf = self.guide_cdf.as_ref()?;
            let u_bin = (((u_rest - foot) / guided) as f32).min(1.0 - f32::EPSILON);
            let wi = guide::sample(cdf, u_bin, u[0] as f32, u[1] as f32);
            return Some((wi.as_dvec3(), None));
        }
        let Some((k, y)) = self.footprint_sample(dp, u_rest / foot, u) else {
            self.note(|| "the footprint's light ray hit nothing: the path ends".into());
            return None;
        };
        Some(((y - x).try_normalize()?.as_dvec3(), Some((k, y))))
    }

    /// A direction from the footprints at x: a footprint by share (`u_pick`), a direction
    /// from its light (`u`), and the first surface point that light ray hits. Returns the
    /// footprint's index in the plan and the point.
    #[inline(always)]
    fn footprint_sample(
        &mut self,
        dp: &DirectionPlan,
        u_pick: f64,
        u: [f64; 3],
    ) -> Option<(usize, Vec3)> {
        let mut acc = 0.0;
        let mut k = dp.footprints.len() - 1;
        for (i, f) in dp.footprints.iter().enumerate() {
            acc += f.share;
            if u_pick < acc {
                k = i;
                break;
            }
        }
        self.c.closest += 1;
        let y = dp.footprints[k].sample_point(self.scene, u[0], u[1])?;
        Some((k, y))
    }

    /// The medium's transmittance from the surface point sp to the point q in the
    /// direction w (from the origin a ray towards w leaves from); 1 without a medium.
    #[inline(always)]
    fn tr_from_surface(&mut self, sp: &SurfacePoint, w: Vec3, q: Vec3) -> f64 {
        match &self.vol {
            Some(vol) => {
                let o = sp.origin_towards(w);
                vol.tr(
                    o.as_dvec3(),
                    w.as_dvec3(),
                    f64::from((q - o).length()),
                    self.rng,
                )
            }
            None => 1.0,
        }
    }

    /// Connections from the vertex `at` to the footprints' lit points: per footprint, a
    /// point y its light lights first (drawn as the footprint draws it), then the light's
    /// next-event estimation at y seen from the vertex, weighted by the balance heuristic
    /// against the continuation's chance of reaching y and estimating the same there.
    #[inline(always)]
    fn connect(&mut self, at: Vertex<'_, 'a>, mixing: Option<&'a DirectionPlan>) {
        self.connected = false;
        let Some(dp) = mixing.filter(|dp| !dp.connections.is_empty()) else {
            return;
        };
        if self.events >= self.plan.max_depth {
            return;
        }
        self.connected = true;
        let x = match at {
            Vertex::Medium { p, .. } => p,
            Vertex::Surface { sp, .. } => sp.p,
        };
        for fp in &dp.connections {
            self.rng.fit_in_run(3);
            let (u1, u2, u3) = (self.rng.f64(), self.rng.f64(), self.rng.f32());
            let w_s = fp.emit(u1, u2).as_vec3();
            self.c.closest += 1;
            let Some(y) = SurfacePoint::find(
                self.scene,
                &Ray::new(fp.origin.as_vec3(), w_s),
                f32::INFINITY,
            ) else {
                continue;
            };
            let v = y.p - x;
            let dist = v.length();
            if !(dist > 0.0) {
                continue;
            }
            let w = v / dist;
            // The vertex on the lit side of y (else the light's estimate there is 0).
            if w.dot(y.ng) >= 0.0 {
                continue;
            }
            let material_y = self.scene.materials[y.material as usize].at(y.uv);
            let light = &self.scene.lights[fp.light];
            let Some(ls) = light.sample(y.p, u3, self.plan.line_sampling) else {
                continue;
            };
            let cos_l = ls.wi.dot(y.ns);
            if cos_l <= 0.0 || ls.wi.dot(y.ng) <= 0.0 {
                continue;
            }
            let f_y = material_y.eval(-w, ls.wi, y.ns);
            let (f_x, p_cont) = match at {
                Vertex::Medium { d, vol, .. } => {
                    let ph = phase::hg_eval(w.as_dvec3().dot(d), vol.m.g());
                    (
                        Vec3::splat(ph as f32),
                        self.mixture_pdf(mixing, ph, w.as_dvec3()),
                    )
                }
                Vertex::Surface { sp, wo } => {
                    let cos = w.dot(sp.ns);
                    if w.dot(sp.ng) <= 0.0 || cos <= 0.0 {
                        continue;
                    }
                    let m = self.scene.materials[sp.material as usize].at(sp.uv);
                    (
                        m.eval(wo, w, sp.ns) * cos,
                        self.continuation_pdf(sp, wo, w, mixing),
                    )
                }
            };
            let dens = fp.density(x.as_dvec3(), y.p.as_dvec3(), y.ng.as_dvec3());
            if !(dens > 0.0) {
                continue;
            }
            let contrib =
                self.beta * f_x * f_y * ls.li * (f64::from(cos_l) / (dens + p_cont)) as f32;
            if contrib.max_element() <= 0.0 {
                continue;
            }
            let Some(rr) = self.shadow_roulette(contrib.max_element()) else {
                continue;
            };
            self.c.shadow += 1;
            let t_xy = match at {
                Vertex::Medium { vol, .. } => {
                    shadow_medium(self.scene, &vol, x, y.p, self.rng, self.c)
                }
                Vertex::Surface { sp, .. } if sp.sees_point(self.scene, y.p) => {
                    self.tr_from_surface(sp, w, y.p)
                }
                Vertex::Surface { .. } => 0.0,
            };
            if !(t_xy > 0.0) {
                continue;
            }
            let t_yl = self.tr_from_surface(&y, ls.wi, ls.p);
            // The continuation's own footprints (those of its mixture) reach y too: their
            // part of its density, evaluated only for a connection that got this far (a
            // query per footprint). The roulette above decided on the weight without it,
            // which bounds the weight with it.
            let p_foot = self.footprint_term(mixing, x, y.p, y.ng);
            let mis = if p_foot > 0.0 {
                (dens + p_cont) / (dens + p_cont + p_foot)
            } else {
                1.0
            };
            let add = contrib * (rr * (t_xy * t_yl * mis) as f32);
            self.add_light(add, self.events + 1, LightSource::Light(fp.light));
            self.note(|| {
                format!(
                    "connection to {} lit by light {}: + {add}",
                    y.p,
                    fp.light + 1
                )
            });
        }
    }

    /// sum_j share_j p_j(w) over the footprints, for the direction from x whose first hit
    /// is y (geometric normal n); `drawn`, the footprint that drew y, is known to light it.
    #[inline(always)]
    fn footprint_pdf(
        &mut self,
        dp: &DirectionPlan,
        x: Vec3,
        y: Vec3,
        n: Vec3,
        drawn: Option<usize>,
    ) -> f64 {
        let mut sum = 0.0;
        for (j, f) in dp.footprints.iter().enumerate() {
            let p = f.density(x.as_dvec3(), y.as_dvec3(), n.as_dvec3());
            if p > 0.0
                && (drawn == Some(j) || {
                    self.c.closest += 1;
                    f.lights_first(self.scene, y)
                })
            {
                sum += f.share * p;
            }
        }
        sum
    }

    /// Training the guide: a continuation from x towards w drawn with density pdf, its
    /// weight applied (before Russian roulette, which divides the throughput by its own
    /// probability: the estimate stays unbiased).
    #[inline(always)]
    fn record_continuation(&mut self, x: Vec3, w: Vec3, pdf: f64) {
        if self.records.is_some() {
            self.open.push((x, w, pdf, self.l, self.beta));
        }
    }

    /// Training the guide: the branch ended, so each of its continuations has gathered all
    /// it will: the radiance it brought is the radiance gathered since, over the throughput
    /// after its weight (the mean over the channels the throughput carries).
    fn close_records(&mut self) {
        let Some(out) = self.records.as_deref_mut() else {
            return;
        };
        for (x, w, pdf, l0, beta) in self.open.drain(..) {
            let dl = self.l - l0;
            let (mut sum, mut n) = (0.0f32, 0u32);
            for k in 0..3 {
                if beta[k] > 0.0 {
                    sum += dl[k] / beta[k];
                    n += 1;
                }
            }
            if n > 0 && pdf > 0.0 && pdf.is_finite() {
                out.push(Record {
                    x,
                    w,
                    value: (f64::from(sum / n as f32) / pdf) as f32,
                });
            }
        }
    }

    /// Applies a deferred continuation's weight now that its ray found `sp` (or nothing):
    /// fails a footprint's sample whose ray hit something other than the drawn point, adds
    /// the footprints' density to p_mix, sets the previous vertex's pdf, plays Russian
    /// roulette. False when the path ends.
    #[inline(always)]
    fn resolve_deferred(&mut self, d: Deferred, sp: Option<&SurfacePoint>) -> bool {
        let Some(dp) = self.plan.direction.as_ref() else {
            return false;
        };
        // A footprint's sample succeeds where its density is non-zero, by the predicate the
        // other techniques' evaluation uses (integrator::footprint): the ray's first hit is
        // the drawn point, inside the cone, lit first by the light.
        if let Some((j, y)) = d.drawn {
            let f = dp.footprints[j];
            let ok = sp.is_some_and(|s| {
                footprint::reached(s.p, y, d.x)
                    && f.density(d.x.as_dvec3(), s.p.as_dvec3(), s.ng.as_dvec3()) > 0.0
                    && {
                        self.c.closest += 1;
                        f.lights_first(self.scene, s.p)
                    }
            });
            if !ok {
                self.note(|| {
                    "the lit point drawn is not the ray's first hit: the path ends".into()
                });
                return false;
            }
        }
        let p_f = match sp {
            Some(s) => self.footprint_pdf(dp, d.x, s.p, s.ng, d.drawn.map(|(j, _)| j)),
            None => 0.0,
        };
        let p_mix = d.p_rest + d.frac * p_f;
        if !(p_mix > 0.0) {
            return false;
        }
        // p_mix is +inf only exactly at a light: the weight is then 0.
        self.beta *= d.f * (1.0 / p_mix) as f32;
        self.prev = match d.ns {
            Some(ns) => Prev::Surface(p_mix, ns),
            None => Prev::Medium(p_mix),
        };
        self.record_continuation(d.x, self.ray.d, p_mix);
        self.note(|| format!("continuation weighed at its hit: footprints {p_f}, p_mix {p_mix}"));
        if self.beta.max_element() <= 0.0 {
            return false;
        }
        matches!(self.roulette_after_segment(p_mix / d.p_own), Next::Trace)
    }

    /// The density of a continuation that mixes (`mixing`, with the aims and the guide at
    /// this vertex) the BSDF's or phase function's own density `p_own` with the light-aimed
    /// ones and the guide's (not the footprints': see `footprint_term`); `p_own` alone
    /// without a mixture.
    #[inline(always)]
    fn mixture_pdf(&self, mixing: Option<&DirectionPlan>, p_own: f64, wi: DVec3) -> f64 {
        match mixing {
            None => p_own,
            Some(dp) => {
                let Fractions {
                    own,
                    aims,
                    guided,
                    cones,
                    ..
                } = self.fractions(dp);
                let p_aims = if aims > 0.0 {
                    aims * self.aims.pdf(wi)
                } else {
                    0.0
                };
                let p_cones = if cones > 0.0 {
                    cones * self.cones.pdf(wi)
                } else {
                    0.0
                };
                let p_guide = match &self.guide_cdf {
                    Some(cdf) if guided > 0.0 => guided * f64::from(guide::pdf(cdf, wi.as_vec3())),
                    _ => 0.0,
                };
                own * p_own + p_aims + p_guide + p_cones
            }
        }
    }

    /// The footprints' part of the continuation's density towards a point q (normal n) that
    /// the vertex x sees first (a next-event sample's point): 0 without footprints.
    #[inline(always)]
    fn footprint_term(&mut self, mixing: Option<&DirectionPlan>, x: Vec3, q: Vec3, n: Vec3) -> f64 {
        match mixing {
            Some(dp) if !dp.footprints.is_empty() => {
                let frac = self.fractions(dp).foot;
                frac * self.footprint_pdf(dp, x, q, n, None)
            }
            _ => 0.0,
        }
    }

    /// The continuation from a medium collision at p: a direction from the phase function,
    /// or from the mixture (`mixing`, aims set at p) of it and the light-aimed densities
    /// (weight phase / p_mix).
    #[inline(always)]
    fn continue_from_medium(
        &mut self,
        vol: Volume<'a>,
        p: Vec3,
        mixing: Option<&'a DirectionPlan>,
    ) -> Next {
        let d = self.ray.d.as_dvec3();
        let g = vol.m.g();
        let mut importance = 1.0;
        // The continuation's numbers from one Sobol' point (math::rng).
        self.rng.fit_in_run(if mixing.is_some() { 4 } else { 2 });
        let (wi, pdf) = match mixing {
            None => phase::hg_sample(d, g, self.rng.f64(), self.rng.f64()),
            Some(dp) => {
                let u_pick = self.rng.f64();
                let u = [self.rng.f64(), self.rng.f64(), self.rng.f64()];
                let Fractions { own, foot, .. } = self.fractions(dp);
                let mut drawn = None;
                let wi = if u_pick < own {
                    phase::hg_sample(d, g, u[0], u[1]).0
                } else {
                    let Some((wi, by)) = self.draw_aimed(dp, p, u_pick, u) else {
                        return Next::End;
                    };
                    drawn = by;
                    wi
                };
                let ph = phase::hg_eval(wi.dot(d), g);
                let p_rest = self.mixture_pdf(mixing, ph, wi);
                if foot > 0.0 {
                    self.ray = Ray::new(p, wi.as_vec3());
                    self.prev_p = p;
                    self.deferred = Some(Deferred {
                        x: p,
                        f: Vec3::splat(ph as f32),
                        p_rest,
                        p_own: ph,
                        frac: foot,
                        drawn,
                        ns: None,
                    });
                    let nd = self.ray.d;
                    self.note(|| format!("continuation (weighed at its hit): ray d={nd}"));
                    return Next::Trace;
                }
                // p_mix is +inf only exactly at a light: the weight is then 0.
                let weight = ph / p_rest;
                self.beta *= weight as f32;
                self.note(|| format!("direction mixture: phase {ph}, p_mix {p_rest}"));
                importance = p_rest / ph;
                (wi, p_rest)
            }
        };
        self.ray = Ray::new(p, wi.as_vec3());
        self.prev = Prev::Medium(pdf);
        self.prev_p = p;
        self.record_continuation(p, self.ray.d, pdf);
        let nd = self.ray.d;
        self.note(|| format!("continuation: ray d={nd}"));
        if self.beta.max_element() <= 0.0 {
            return Next::End;
        }
        self.roulette_after_segment(importance)
    }

    /// The ray found no surface: the environment, weighted against its own sampling at the
    /// last vertex.
    #[inline(always)]
    fn escape(&mut self) {
        if !self.plan.has_environment {
            self.note(|| "escaped".into());
            return;
        }
        let w = match self.prev {
            Prev::Camera | Prev::Medium(_) => 1.0,
            Prev::Surface(pdf_bsdf, ns) => power_heuristic(
                pdf_bsdf,
                f64::from(cosine_hemisphere_pdf(self.ray.d.dot(ns))),
            ) as f32,
        };
        let add = self.beta * self.scene.environment * w;
        self.gather(add, self.events, LightSource::Environment);
        self.note(|| format!("escaped: environment (weight {w}): + {add}"));
    }

    /// A surface event: next-event estimation of every light and the environment, then
    /// the continuation.
    #[inline(always)]
    fn surface_event(&mut self, sp: &SurfacePoint) -> Next {
        self.surface_emission(sp);
        if self.events == self.plan.max_depth {
            let m = self.plan.max_depth;
            self.note(|| format!("max_depth {m} reached"));
            return Next::End;
        }
        self.events += 1;
        let material = self.scene.materials[sp.material as usize].at(sp.uv);
        if material.is_black() {
            self.note(|| "black material: the path ends".into());
            return Next::End;
        }
        let wo = -self.ray.d;
        let lights_done = std::mem::take(&mut self.lights_done);
        let mixing = if self.last_event_needs_no_mixture() {
            self.clear_mixture();
            None
        } else {
            self.aim_from(sp.p, Some(sp.ng))
        };
        if !lights_done {
            self.surface_lights(sp, wo);
        }
        self.surface_emitters(sp, wo, mixing);
        self.surface_environment(sp, wo, mixing);
        self.connect(Vertex::Surface { sp, wo }, mixing);
        self.continue_from_surface(sp, wo, mixing)
    }

    /// The lights' next-event estimate at the surface `sp` that the current segment
    /// reaches with probability `tr` (its transmittance, in closed form), taken before free
    /// flight chooses between the segment's collision and the surface, with weight `tr`;
    /// the surface event skips it if the choice reaches the surface (`lights_done`).
    /// Unbiased: the estimate's expectation is free flight's, T times the surface's
    /// estimate; what changes is that it no longer depends on the binary choice, whose
    /// variance (a fraction T (1 - T) of its square) leaves it. The choice itself, and the
    /// continuations of both branches, stay as they were (`lights_beyond`).
    #[inline(always)]
    fn lights_before_choice(&mut self, sp: &SurfacePoint, tr: f64) {
        // As the surface event: past the last event, or at a black surface, no estimate.
        if self.events >= self.plan.max_depth {
            return;
        }
        let material = self.scene.materials[sp.material as usize].at(sp.uv);
        if material.is_black() {
            return;
        }
        self.note(|| {
            format!(
                "the lights at the surface beyond, before free flight's choice (weight T = {tr})"
            )
        });
        let beta = self.beta;
        self.beta *= tr as f32;
        self.events += 1;
        self.surface_lights(sp, -self.ray.d);
        self.events -= 1;
        self.beta = beta;
        self.lights_done = true;
    }

    /// Whether the surface event just counted is the last (`max_depth`) and its
    /// continuation can find nothing the mixture aims at: it gathers only the environment
    /// and emitting surfaces at its hit, and no light, lit surface or lit sphere adds to it
    /// there (the mixture's aims, footprints and cones serve later events). Without
    /// emitters or a guide the BSDF alone then draws it, as it does at the last medium
    /// event: the work of setting up the aims and of their densities is saved, and the
    /// environment's next-event estimate is weighted against the BSDF's density alone.
    #[inline(always)]
    fn last_event_needs_no_mixture(&self) -> bool {
        self.events == self.plan.max_depth
            && self.scene.emitters.is_empty()
            && self
                .plan
                .direction
                .as_ref()
                .is_none_or(|dp| dp.guide.is_none())
    }

    /// The density with which the continuation from a surface picks wi: the BRDF's, or
    /// the mixture's when the plan mixes here.
    #[inline(always)]
    fn continuation_pdf(
        &self,
        sp: &SurfacePoint,
        wo: Vec3,
        wi: Vec3,
        mixing: Option<&DirectionPlan>,
    ) -> f64 {
        let material = self.scene.materials[sp.material as usize].at(sp.uv);
        let pdf_f = f64::from(material.pdf(wo, wi, sp.ns));
        self.mixture_pdf(mixing, pdf_f, wi.as_dvec3())
    }

    /// The radiance an emitting surface sends back along the ray, weighted against the
    /// next-event estimation of emitters at the last surface event.
    #[inline(always)]
    fn surface_emission(&mut self, sp: &SurfacePoint) {
        let Some(mode) = self.plan.emitters else {
            return;
        };
        let material = &self.scene.materials[sp.material as usize];
        if !material.emits() {
            return;
        }
        // A ray hits only faces that emit towards it (a culled back face is not hit).
        let le = material.emission;
        let w = match self.prev {
            Prev::Camera => 1.0,
            // Emitting spheres are not sampled by next-event estimation.
            Prev::Surface(..) | Prev::Medium(_) if sp.prim >= self.scene.triangles.len() as u32 => {
                1.0
            }
            Prev::Medium(pdf_dir)
                if self.emitter_coll.is_some() && mode != EmitterSampling::LightOnly =>
            {
                self.emission_weight_against_equiangular(sp, pdf_dir, mode) as f32
            }
            Prev::Surface(pdf_bsdf, _) | Prev::Medium(pdf_bsdf) => match mode {
                EmitterSampling::BsdfOnly => 1.0,
                EmitterSampling::LightOnly => 0.0,
                EmitterSampling::Mis => {
                    let t = &self.scene.triangles[sp.prim as usize];
                    let pdf_light = self.scene.emitters.pdf(
                        self.prev_p,
                        sp.p,
                        t.ng_raw().normalize(),
                        le,
                        !t.cull_back_faces,
                    );
                    power_heuristic(pdf_bsdf, f64::from(pdf_light)) as f32
                }
            },
        };
        let add = self.beta * le * w;
        self.gather(add, self.events, LightSource::Emission);
        self.note(|| format!("emitting surface (weight {w}): + {add}"));
    }

    /// The weight of an emitter hit by the continuation from the last collision, which lay
    /// on a segment where the emitters' equiangular technique sampled: the power heuristic
    /// among the continuation, the collision's next-event estimation (when the plan has
    /// it) and the equiangular technique, in the measure (t, area on the emitter).
    #[inline(always)]
    fn emission_weight_against_equiangular(
        &self,
        sp: &SurfacePoint,
        pdf_dir: f64,
        mode: EmitterSampling,
    ) -> f64 {
        let Some(ce) = self.emitter_coll else {
            return 1.0;
        };
        let t = &self.scene.triangles[sp.prim as usize];
        let n = t.ng_raw().normalize();
        let material = &self.scene.materials[sp.material as usize];
        let p_area = self
            .scene
            .emitters
            .pdf_area(material.emission, !t.cull_back_faces);
        let v = (sp.p - self.prev_p).as_dvec3();
        let d2 = v.length_squared();
        let cos_e = n.as_dvec3().dot(v).abs() / d2.sqrt();
        let y = sp.p.as_dvec3();
        let p_eq = ce.seg.pdf(y, n.as_dvec3(), !t.cull_back_faces, ce.t);
        let p_nee = match mode {
            EmitterSampling::Mis => ce.p_ff * p_area,
            _ => 0.0,
        };
        power_heuristic3(ce.p_ff * pdf_dir * cos_e / d2, p_nee, p_eq * p_area)
    }

    /// Next-event estimation at a surface: one point on the emitting triangles, weighted
    /// against the continuation's chance of finding it (the BRDF's, or the mixture's).
    #[inline(always)]
    fn surface_emitters(&mut self, sp: &SurfacePoint, wo: Vec3, mixing: Option<&DirectionPlan>) {
        let Some(mode) = self.plan.emitters else {
            return;
        };
        if mode == EmitterSampling::BsdfOnly || self.scene.emitters.is_empty() {
            return;
        }
        let (u, uv) = (self.rng.f64(), self.rng.f32x2());
        let Some(es) = self.scene.emitters.sample(sp.p, u, uv) else {
            return;
        };
        let cos = es.wi.dot(sp.ns);
        if cos <= 0.0 || es.wi.dot(sp.ng) <= 0.0 {
            return;
        }
        let material = self.scene.materials[sp.material as usize].at(sp.uv);
        let f = material.eval(wo, es.wi, sp.ns);
        if f.max_element() <= 0.0 {
            return;
        }
        let w = match mode {
            EmitterSampling::Mis => {
                let p_cont = self.continuation_pdf(sp, wo, es.wi, mixing)
                    + self.footprint_term(mixing, sp.p, es.p, es.n);
                power_heuristic(f64::from(es.pdf), p_cont) as f32
            }
            _ => 1.0,
        };
        self.c.shadow += 1;
        if !sp.sees_point(self.scene, es.p) {
            self.note(|| format!("emitter point {}: occluded", es.p));
            return;
        }
        let tr = self.tr_from_surface(sp, es.wi, es.p) as f32;
        let add = self.beta * f * es.le * (cos * w * tr / es.pdf);
        self.gather(add, self.events, LightSource::Emission);
        self.note(|| format!("emitter point {} (weight {w}): + {add}", es.p));
    }

    /// Next-event estimation at a surface: every light, through the medium.
    #[inline(always)]
    fn surface_lights(&mut self, sp: &SurfacePoint, wo: Vec3) {
        let material = self.scene.materials[sp.material as usize].at(sp.uv);
        // The previous vertex connected to the footprints' lit points: their lights'
        // estimates here are weighted against those connections.
        let against = match self.prev {
            Prev::Surface(p, _) | Prev::Medium(p) if self.connected => {
                self.plan.direction.as_ref().map(|dp| (dp, p))
            }
            _ => None,
        };
        for &li in &self.plan.lights {
            let light = &self.scene.lights[li];
            let u = self.rng.f32();
            let Some(ls) = light.sample(sp.p, u, self.plan.line_sampling) else {
                continue;
            };
            let cos = ls.wi.dot(sp.ns);
            if cos <= 0.0 || ls.wi.dot(sp.ng) <= 0.0 {
                continue;
            }
            let mut contrib = self.beta * material.eval(wo, ls.wi, sp.ns) * ls.li * cos;
            if let Some((dp, p_prev)) = against
                && let Some(fp) = dp.connections.iter().find(|f| f.light == li)
            {
                let dens = fp.density(self.prev_p.as_dvec3(), sp.p.as_dvec3(), sp.ng.as_dvec3());
                if dens > 0.0 {
                    contrib *= (p_prev / (p_prev + dens)) as f32;
                }
            }
            if contrib.max_element() <= 0.0 {
                continue;
            }
            let Some(rr) = self.shadow_roulette(contrib.max_element()) else {
                continue;
            };
            let contrib = contrib * rr;
            self.c.shadow += 1;
            if sp.sees_light(self.scene, &ls) {
                let tr = match &self.vol {
                    Some(vol) => {
                        let o = sp.origin_towards(ls.wi);
                        // To the light's point, or to infinity (the medium's bounds).
                        let reach = if ls.dist.is_finite() {
                            f64::from((ls.p - o).length())
                        } else {
                            f64::INFINITY
                        };
                        vol.tr(o.as_dvec3(), ls.wi.as_dvec3(), reach, self.rng) as f32
                    }
                    None => 1.0,
                };
                self.add_light(contrib * tr, self.events, LightSource::Light(li));
                self.note(|| {
                    format!(
                        "light {} ({}): + {}",
                        li + 1,
                        light.kind_name(),
                        contrib * tr
                    )
                });
            } else {
                self.note(|| format!("light {} ({}): occluded", li + 1, light.kind_name()));
            }
        }
    }

    /// Next-event estimation at a surface: the environment, by cosine-weighted directions,
    /// weighted against the continuation's own chance of escaping that way.
    #[inline(always)]
    fn surface_environment(&mut self, sp: &SurfacePoint, wo: Vec3, mixing: Option<&DirectionPlan>) {
        let u_env = self.rng.f32x2();
        if !self.plan.has_environment {
            return;
        }
        let material = self.scene.materials[sp.material as usize].at(sp.uv);
        let wi = Frame::from_z(sp.ns).to_world(cosine_hemisphere(u_env));
        let pdf_light = cosine_hemisphere_pdf(wi.dot(sp.ns));
        if !(pdf_light > 0.0 && wi.dot(sp.ng) > 0.0) {
            return;
        }
        let f = material.eval(wo, wi, sp.ns);
        if f.max_element() <= 0.0 {
            return;
        }
        let w = power_heuristic(
            f64::from(pdf_light),
            self.continuation_pdf(sp, wo, wi, mixing),
        ) as f32;
        self.c.shadow += 1;
        if !sp.sees_direction(self.scene, wi) {
            return;
        }
        let tr = match &self.vol {
            Some(vol) => vol.tr(
                sp.origin_towards(wi).as_dvec3(),
                wi.as_dvec3(),
                f64::INFINITY,
                self.rng,
            ) as f32,
            None => 1.0,
        };
        let add = self.beta * f * self.scene.environment * (wi.dot(sp.ns) * w * tr / pdf_light);
        self.gather(add, self.events, LightSource::Environment);
        self.note(|| format!("environment towards {wi} (weight {w}): + {add}"));
    }

    /// The continuation from a surface: a direction from the BRDF, or from the mixture of
    /// it and the light-aimed densities (weight f cos / p_mix).
    #[inline(always)]
    fn continue_from_surface(
        &mut self,
        sp: &SurfacePoint,
        wo: Vec3,
        mixing: Option<&DirectionPlan>,
    ) -> Next {
        let material = self.scene.materials[sp.material as usize].at(sp.uv);
        let mut drawn = None;
        let mut deferred_frac = 0.0;
        // The BSDF's own density of the direction (Russian roulette's importance); 0: the
        // BSDF alone drew it.
        let mut p_own = 0.0;
        // The continuation's numbers from one Sobol' point (math::rng): which technique
        // or lobe draws it and its direction, stratified together.
        self.rng.fit_in_run(if mixing.is_some() { 4 } else { 3 });
        let (wi, f, pdf) = match mixing {
            None => {
                let u_lobe = self.rng.f32();
                let u_dir = self.rng.f32x2();
                let Some(bs) = material.sample(wo, sp.ns, u_lobe, u_dir) else {
                    self.note(|| "no BRDF sample: the path ends".into());
                    return Next::End;
                };
                (bs.wi, bs.f, f64::from(bs.pdf))
            }
            Some(dp) => {
                let u_pick = self.rng.f64();
                let u = [self.rng.f64(), self.rng.f64(), self.rng.f64()];
                let Fractions { own, foot, .. } = self.fractions(dp);
                let wi = if u_pick < own {
                    let u_lobe = (u_pick / own) as f32;
                    let u_dir = [u[0] as f32, u[1] as f32];
                    let Some(bs) = material.sample(wo, sp.ns, u_lobe, u_dir) else {
                        self.note(|| "no BRDF sample: the path ends".into());
                        return Next::End;
                    };
                    bs.wi
                } else {
                    let Some((wi, by)) = self.draw_aimed(dp, sp.p, u_pick, u) else {
                        return Next::End;
                    };
                    drawn = by;
                    wi.as_vec3()
                };
                let f = material.eval(wo, wi, sp.ns);
                deferred_frac = foot;
                p_own = f64::from(material.pdf(wo, wi, sp.ns));
                (wi, f, self.mixture_pdf(mixing, p_own, wi.as_dvec3()))
            }
        };
        let cos = wi.dot(sp.ns);
        if wi.dot(sp.ng) <= 0.0 || cos <= 0.0 || f.max_element() <= 0.0 {
            self.note(|| "continuation below the surface or of zero BRDF: the path ends".into());
            return Next::End;
        }
        if deferred_frac > 0.0 {
            if self.events == self.plan.max_depth
                && !self.plan.has_environment
                && self.plan.emitters.is_none()
            {
                // As below: nothing left for the last event's continuation to find.
                return Next::End;
            }
            self.prev = Prev::Surface(pdf, sp.ns);
            self.prev_p = sp.p;
            self.ray = sp.spawn(wi);
            self.deferred = Some(Deferred {
                x: sp.p,
                f: f * cos,
                p_rest: pdf,
                p_own,
                frac: deferred_frac,
                drawn,
                ns: Some(sp.ns),
            });
            let (o, d) = (self.ray.o, self.ray.d);
            self.note(|| format!("continuation (weighed at its hit): ray o={o} d={d}"));
            return Next::Trace;
        }
        // pdf is +inf only exactly at a light: the weight is then 0.
        self.beta *= f * (f64::from(cos) / pdf) as f32;
        self.prev = Prev::Surface(pdf, sp.ns);
        self.prev_p = sp.p;
        self.ray = sp.spawn(wi);
        self.record_continuation(sp.p, wi, pdf);
        let (o, d) = (self.ray.o, self.ray.d);
        self.note(|| format!("continuation (pdf {pdf}): ray o={o} d={d}"));
        if self.beta.max_element() <= 0.0 {
            return Next::End;
        }
        let next = self.roulette_after_segment(if p_own > 0.0 { pdf / p_own } else { 1.0 });
        if self.events == self.plan.max_depth
            && !self.plan.has_environment
            && self.plan.emitters.is_none()
        {
            // The last event's continuation could only have found the environment or an
            // emitter.
            return Next::End;
        }
        next
    }

    /// Russian roulette for the path about to be traced: at once without a medium, else
    /// played once the next segment's in-scattering is gathered (`rr_due`, in
    /// `through_medium`), so that the light a continuation finds along that segment keeps
    /// the throughput it was drawn with. Played first, the roulette's weight 1 / q also
    /// multiplied that light: where a path of small throughput passed next to a point
    /// light, it was multiplied by 843, and the sample was 100 times its pixel's mean
    /// (point_uniform_fog).
    #[inline(always)]
    fn roulette_after_segment(&mut self, importance: f64) -> Next {
        if self.vol.is_some() && self.events >= self.plan.rr_start {
            self.rr_due = Some(importance);
            return Next::Trace;
        }
        self.roulette(importance)
    }

    /// The roulette `roulette_after_segment` left for after the segment's in-scattering;
    /// false when the path ends by it.
    #[inline(always)]
    fn due_roulette(&mut self) -> bool {
        match self.rr_due.take() {
            Some(importance) => matches!(self.roulette(importance), Next::Trace),
            None => true,
        }
    }

    /// Russian roulette: survive with probability min(1, max throughput times
    /// `importance` / split weight) from `rr_start` on, `importance` the continuation's
    /// p_mix over the BSDF's or phase function's own density of it (1 without a mixture).
    /// Any probability in (0, 1] is unbiased. Trace when the path survives.
    #[inline(always)]
    fn roulette(&mut self, importance: f64) -> Next {
        let u = self.rng.f32();
        if self.events < self.plan.rr_start {
            return Next::Trace;
        }
        let q = survival(self.beta.max_element(), importance, self.split_w);
        if !(u < q) {
            self.note(|| "ended by Russian roulette".into());
            return Next::End;
        }
        self.beta /= q;
        Next::Trace
    }
}

/// The equiangular technique for one light on the segment [t0, t1] (t1 may be infinite):
/// the part of it the light can reach (a spot light's cone), made finite, and the aim.
/// `unit` is `d.normalize()`, made once per segment.
fn eq_setup(
    light: &Light,
    (o, d, unit): (DVec3, DVec3, DVec3),
    t0: f64,
    t1: f64,
    u_aim: f64,
) -> Option<EqSetup> {
    // (aim, its pdf, the line's sampler, the light's centre, the part of the segment it
    // can reach)
    // A light with a `range` reaches only the part of the segment inside its ball.
    let (t0, t1) = match light.reach() {
        None => (t0, t1),
        Some((c, r)) => {
            let (a, b) = clip_to_ball(o, d, c.as_dvec3(), f64::from(r))?;
            (t0.max(a), t1.min(b))
        }
    };
    if !(t1 > t0) {
        return None;
    }
    let (aim, aim_pdf, line, centre, t0, t1) = match light {
        // Nothing to aim at: free flight gathers a light at infinity.
        Light::Directional(_) => return None,
        Light::Point(p) => (
            p.position.as_dvec3(),
            1.0,
            None,
            p.position.as_dvec3(),
            t0,
            t1,
        ),
        Light::Spot(s) => {
            let (a, b) = equiangular::clip_to_cone(
                o,
                d,
                t0,
                t1,
                s.position.as_dvec3(),
                s.direction.as_dvec3(),
                f64::from(s.cos_outer),
            )?;
            (
                s.position.as_dvec3(),
                1.0,
                None,
                s.position.as_dvec3(),
                a,
                b,
            )
        }
        Light::Line(l) => {
            let (a, b) = (l.a.as_dvec3(), l.b.as_dvec3());
            let toward = l.toward_ray(o, unit)?;
            let (s, pdf) = toward.sample(u_aim);
            let len = (b - a).length();
            (
                a + (b - a) * (s / len),
                pdf,
                Some(toward),
                (a + b) * 0.5,
                t0,
                t1,
            )
        }
    };
    // Free flight covers what lies beyond the cut: its weight is 1 wherever this technique
    // cannot sample.
    let t1 = cut_far(o, d, t0, t1, centre);
    (t1 > t0).then_some(EqSetup {
        t0,
        t1,
        aim,
        aim_pdf,
        line,
    })
}

/// The equiangular technique of one light on a segment, given its interval and aim: a spot
/// light's shaped by its falloff where the plan says so (`equiangular_falloff`), the plain
/// set-up otherwise and where the shaped one cannot be made (medium::profiled).
#[inline]
fn eq_technique(
    light: &Light,
    along: &equiangular::Along,
    e: &EqSetup,
    kernel: &equiangular::Kernel,
    falloff: bool,
) -> Option<Technique> {
    if falloff
        && let Light::Spot(s) = light
        && let Some(p) = Profiled::along(along, e.t0, e.t1, e.aim, kernel.g(), &s.cone())
    {
        return Some(Technique::Profiled(p));
    }
    equiangular::Setup::along(along, e.t0, e.t1, e.aim, kernel).map(Technique::Plain)
}

/// The end of an equiangular technique's interval [t0, t1] about `centre` on the ray
/// o + t d (the camera's and the paths' directions are unit): an infinite segment is cut
/// far beyond the light (a function of the light, not of the aim, so the pdf of every aim
/// has the same interval); free flight covers the rest.
#[inline]
fn cut_far(o: DVec3, d: DVec3, t0: f64, t1: f64, centre: DVec3) -> f64 {
    if t1.is_finite() {
        t1
    } else {
        let dist = (centre - o).length();
        (centre - o).dot(d).max(t0) + 1e3 * dist.max(1.0)
    }
}

/// The part (t0, t1) of the line o + t d (d unit) inside the ball of centre c and radius r.
fn clip_to_ball(o: DVec3, d: DVec3, c: DVec3, r: f64) -> Option<(f64, f64)> {
    let oc = o - c;
    let b = oc.dot(d);
    // The squared distance of the line from c, without the cancellation of b^2 - |oc|^2.
    let h2 = (oc - d * b).length_squared();
    let disc = r * r - h2;
    if !(disc > 0.0) {
        return None;
    }
    let s = disc.sqrt();
    Some((-b - s, -b + s))
}

/// A collision's place on a segment where one is known to happen, from one uniform `u`:
/// free flight's place (conditional on colliding in [0, t_far]; `collision_in`) for `u`
/// below 1 - `collision_mix`, else an equiangular sample from one of `sus`, each as likely.
/// Returns (t, the probability 1 - exp(-total) of colliding on the segment, free flight's
/// conditional density at t over the mixture's: the one-sample balance heuristic's
/// weight, at most 1 / (1 - `collision_mix`)). Every technique's density is evaluated
/// whichever drew t, so the weighted place has free flight's expectation.
#[inline]
fn mixed_collision(
    vol: &Volume,
    seg: &Passage,
    total: f64,
    (o, d, t_far): (DVec3, DVec3, f64),
    sus: &[&equiangular::Setup],
    u: f64,
) -> Option<(f64, f64, f64)> {
    let mix = vol.plan.collision_mix;
    let n = sus.len();
    if n == 0 || !(mix > 0.0) {
        return vol
            .collision_in(Some(seg), (o, d, t_far), u)
            .map(|(t, p)| (t, p, 1.0));
    }
    let alpha = 1.0 - mix;
    let (t, p_collide) = if u < alpha {
        vol.collision_in(Some(seg), (o, d, t_far), u / alpha)?
    } else {
        let v = (u - alpha) / mix * n as f64;
        let k = (v as usize).min(n - 1);
        let u = (v - k as f64).clamp(0.0, 1.0 - f64::EPSILON / 2.0);
        let p_collide = -(-total).exp_m1();
        if !(p_collide > 0.0) {
            return None;
        }
        (sus[k].sample(u).0, p_collide)
    };
    let ff = match seg.at(t) {
        Some((sigma, tau)) => sigma * d.length() * (-tau).exp(),
        None => vol.m.free_flight_pdf(o, d, t_far, t),
    } / p_collide;
    let eq = sus.iter().map(|su| su.pdf(t)).sum::<f64>() / n as f64;
    let ratio = ff / (alpha * ff + mix * eq);
    ratio.is_finite().then_some((t, p_collide, ratio))
}

/// The light as seen from p when the technique chose the emitting point `aim`: for a line
/// light, the point `aim` as an emitter of the intensity per metre (the aim's pdf divides
/// elsewhere); for point and spot lights, their own sample.
#[inline]
fn aim_sample(light: &Light, p: Vec3, aim: Vec3) -> Option<crate::light::LightSample> {
    match light {
        Light::Line(l) => {
            let v = aim - p;
            let d2 = v.length_squared();
            if !(d2 > 0.0) {
                return None;
            }
            let dist = d2.sqrt();
            Some(crate::light::LightSample {
                wi: v / dist,
                dist,
                p: aim,
                li: l.intensity / (l.length() * d2),
            })
        }
        other => other.sample(p, 0.0, LineSampling::Uniform),
    }
}

#[cfg(test)]
mod tests {
    use super::{Volume, mixed_collision, roulette_probability, survival};
    use crate::math::rng::SampleRng;
    use crate::medium::equiangular::{Kernel, Setup};
    use crate::medium::{FreeFlightMethod, Medium, TransmittanceEstimator};
    use crate::plan::{DistanceSampling, MediumPlan};
    use glam::DVec3;

    #[test]
    fn a_collision_placed_by_the_mixture_has_free_flights_distribution() {
        // Per bin of t, the mean of the weight times the bin's indicator must be free
        // flight's probability of the bin given a collision on [0, t_far]: in uniform fog
        // (e^{-sigma a} - e^{-sigma b}) / (1 - e^{-sigma t_far}) in closed form, in height
        // fog from the passage's optical depths. Two lights, one next to the ray (its
        // samples crowd there), one whose set-up covers part of the segment; 400k draws,
        // z-scores with the draws' own variance. Weighted 1, as free flight's own places
        // are, the first bin comes out 75 standard errors low.
        let albedo = DVec3::splat(0.8);
        let (o, d) = (
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.0, 0.1, 0.0).normalize(),
        );
        let t_far = 6.0;
        for (name, m, g) in [
            (
                "uniform",
                Medium::new(0.4, 0.0, 0.0, albedo, 0.0, None, None),
                0.0,
            ),
            (
                "height",
                Medium::new(0.7, 0.6, 0.0, albedo, 0.3, None, None),
                0.3,
            ),
        ] {
            for mix in [0.0, 0.3, 0.7] {
                let plan = MediumPlan {
                    transmittance: TransmittanceEstimator::Analytic,
                    free_flight: FreeFlightMethod::ClosedForm,
                    sampling: DistanceSampling::Equiangular,
                    split: true,
                    split_camera: true,
                    scatters: true,
                    equiangular: Kernel::new(g),
                    falloff: true,
                    lights_beyond: true,
                    collision_mix: mix,
                };
                let vol = Volume { m: &m, plan };
                let seg = m.passage(o, d, t_far).unwrap();
                let total = seg.tau_total().unwrap();
                let setups = [
                    Setup::new(o, d, 0.0, t_far, DVec3::new(2.0, 1.25, 0.03), g).unwrap(),
                    Setup::new(o, d, 1.0, 4.0, DVec3::new(5.0, 3.0, 1.0), g).unwrap(),
                ];
                let sus = [&setups[0], &setups[1]];
                let tau = |t: f64| match name {
                    "uniform" => 0.4 * t,
                    _ => seg.at(t).unwrap().1,
                };
                let bins = 24;
                let edge = |k: usize| t_far * k as f64 / bins as f64;
                let want: Vec<f64> = (0..bins)
                    .map(|k| {
                        ((-tau(edge(k))).exp() - (-tau(edge(k + 1))).exp()) / (-(-total).exp_m1())
                    })
                    .collect();
                let n = 400_000;
                let (mut sum, mut sq) = (vec![0.0; bins], vec![0.0; bins]);
                let mut rng = SampleRng::new(11, 0, 0);
                for _ in 0..n {
                    let (t, p_collide, w) =
                        mixed_collision(&vol, &seg, total, (o, d, t_far), &sus, rng.f64()).unwrap();
                    assert!((0.0..=t_far).contains(&t), "{name} {mix}: t {t}");
                    assert!((p_collide + (-total).exp_m1()).abs() < 1e-15);
                    assert!(
                        w > 0.0 && w <= 1.0 / (1.0 - mix) + 1e-9,
                        "{name} {mix}: {w}"
                    );
                    if mix == 0.0 {
                        assert_eq!(w, 1.0);
                    }
                    let k = ((t / t_far * bins as f64) as usize).min(bins - 1);
                    sum[k] += w;
                    sq[k] += w * w;
                }
                for k in 0..bins {
                    let mean = sum[k] / n as f64;
                    let var = (sq[k] / n as f64 - mean * mean) / n as f64;
                    let z = (mean - want[k]) / var.max(1e-30).sqrt();
                    assert!(
                        z.abs() < 4.5,
                        "{name} mix {mix} bin {k}: {mean} against {} (z {z:.2})",
                        want[k]
                    );
                }
            }
        }
    }

    #[test]
    fn a_surviving_paths_throughput_is_at_most_the_split_weight_over_the_importance() {
        for &split_w in &[1.0f32, 0.3] {
            for &importance in &[1.0, 0.5, 3.0, 40.0, 2.8e7] {
                for &beta in &[1e-9f32, 1e-4, 0.02, 0.5, 1.0, 4.0] {
                    let q = survival(beta, importance, split_w);
                    assert!(q > 0.0 && q <= 1.0, "q {q}");
                    let after = beta / q;
                    let bound = (split_w / importance as f32).max(beta);
                    assert!(
                        after <= bound * (1.0 + 1e-6),
                        "beta {beta} importance {importance}: {after} > {bound}"
                    );
                }
            }
        }
        // Without the importance a light-aimed path of throughput 0.02 would survive with
        // probability 0.02 and then carry 1.
        assert_eq!(survival(0.02, 1.0, 1.0), 0.02);
        assert!((survival(0.02, 20.0, 1.0) - 0.4).abs() < 1e-6);
        // A non-finite or zero importance falls back to the throughput alone.
        assert_eq!(survival(0.02, f64::INFINITY, 1.0), 0.02);
        assert_eq!(survival(0.02, 0.0, 1.0), 0.02);
    }

    #[test]
    fn the_roulettes_probability_is_proportional_below_the_scale_and_its_weight_finite() {
        assert_eq!(roulette_probability(2.0, 1.0), None);
        assert_eq!(roulette_probability(1.0, 1.0), None);
        assert_eq!(roulette_probability(0.25, 1.0), Some(0.25));
        assert_eq!(roulette_probability(1.0, 0.0), None);
        assert_eq!(roulette_probability(f32::NAN, 1.0), None);
        // A denormal contribution, a huge scale, a zero one: the weight stays finite, and
        // a contribution times it at most about the scale.
        for (c, scale) in [
            (1e-45f32, 1.0f32),
            (1e-30, 3e38),
            (0.0, 1.0),
            (1.0, f32::MAX),
        ] {
            let p = roulette_probability(c, scale).unwrap();
            assert!(
                p > 0.0 && p <= 1.0 && (1.0 / p).is_finite(),
                "{c} {scale}: {p}"
            );
            assert!((c * (1.0 / p)).is_finite(), "{c} {scale}: {p}");
        }
    }
}
