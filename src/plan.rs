//! The plan: decided once per scene, before any sample, from what the scene needs. It picks
//! the estimators the `"auto"` keys leave open, and records what is skipped, so that work a
//! scene does not need is never done per sample. `verity render -v` prints it.

use std::fmt;

use crate::integrator::direction::LitSphere;
use crate::integrator::footprint::Footprint;
use crate::integrator::guide::Guide;
use crate::jitter::Poles;
use crate::light::LineSampling;
use crate::math::rng::{SOBOL_DIMENSIONS, SOBOL_SAMPLES, Sampler};
use crate::medium::{FreeFlightMethod, TransmittanceEstimator};
use crate::scene::Scene;
use crate::scene::desc::{
    CollisionSamplingChoice, DirectionSamplingChoice, EmitterEquiangularChoice,
    EquiangularFalloffChoice, EquiangularPhaseChoice, GuidingChoice, JitterChoice,
    LightsBeyondChoice, LineSamplingChoice, LitSphereSamplingChoice, LitSurfaceSamplingChoice,
    LitSurfaceTechniqueChoice, MediumSamplingChoice, MediumSplitChoice, SHADOW_ROULETTE,
    TransmittanceChoice,
};

/// Where a medium's direct light is gathered along a ray segment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DistanceSampling {
    /// Next-event estimation at free-flight collisions only.
    FreeFlight,
    /// Equiangular samples towards each light; free flight only where they cannot reach.
    Equiangular,
    /// Both, combined by the power heuristic.
    Mis,
}

/// How the path integrator gathers the light of emitting surfaces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EmitterSampling {
    /// Next-event estimation of the emitting triangles and BSDF-sampled hits on them, both
    /// weighted by the power heuristic (the default).
    Mis,
    /// Next-event estimation only: a BSDF-sampled ray that hits an emitting triangle after
    /// a surface adds nothing (for tests and the benchmark).
    LightOnly,
    /// BSDF sampling only: no next-event estimation of emitters (for tests and the
    /// benchmark).
    BsdfOnly,
}

/// What the path integrator does inside a medium.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MediumPlan {
    pub transmittance: TransmittanceEstimator,
    pub free_flight: FreeFlightMethod,
    pub sampling: DistanceSampling,
    /// The segment's choice between collision and what lies beyond: true for
    /// `medium_split = "camera"` (the camera segment follows both; elsewhere a collision is
    /// forced where nothing lies beyond and skipped where it gathers nothing), false for
    /// free flight's binary choice everywhere.
    pub split: bool,
    /// `split` on the camera segment too: only where the density has a closed form (its
    /// weights T and 1 - T are then exact and sum to one).
    pub split_camera: bool,
    /// False when the albedo is 0: nothing scatters, so no collisions are sampled and no
    /// direct light is gathered in the medium; segments are only attenuated.
    pub scatters: bool,
    /// The phase function in the equiangular samples' density (`equiangular_phase`;
    /// medium::equiangular): its g, 0 for plain equiangular sampling, and the set-up's
    /// constants of it.
    pub equiangular: crate::medium::equiangular::Kernel,
    /// A spot light's equiangular samples follow its falloff, its range window and (with
    /// `equiangular`'s g) the phase function (`equiangular_falloff`; medium::profiled).
    /// Resolved: true only where it takes samples, with a spot light among the lights and
    /// equiangular samples on the segments (not free flight alone).
    pub falloff: bool,
    /// A segment that may reach a surface takes the lights' next-event estimate there with
    /// weight T before free flight chooses between its collision and the surface
    /// (`lights_beyond`; integrator::path). Resolved: true only where the medium scatters,
    /// its transmittance has a closed form and there is a light.
    pub lights_beyond: bool,
    /// The share of a collision's place drawn from the lights' equiangular set-ups on its
    /// segment (`collision_sampling`; integrator::path): 0 for free flight's alone.
    pub collision_mix: f64,
}

/// How paths continue at scattering events when the mixture is on: the BSDF or phase
/// function with probability `bsdf_fraction`, else a direction aimed at one of `lights`
/// (integrator::direction) or at the surfaces one of `footprints` lights directly
/// (integrator::footprint); where a vertex has both, each gets half of the rest.
#[derive(Clone, Debug)]
pub struct DirectionPlan {
    pub bsdf_fraction: f64,
    /// The lights aimed at, by index: those inside or near a scattering medium.
    pub lights: Vec<usize>,
    /// Beside each of `lights`, how far from it its light can scatter in the medium (a
    /// spot's beam: integrator::direction::beam_reach; +inf for the others).
    pub reach: Vec<f64>,
    /// The lights whose directly lit surfaces the continuation aims at (techniques of its
    /// mixture), with their shares.
    pub footprints: Vec<Footprint>,
    /// The lights whose directly lit surfaces are reached by connections
    /// (`lit_surface_technique`): every scattering vertex connects to a point each of them
    /// lights, and they take no share of the continuation (integrator::path, `connect`).
    pub connections: Vec<Footprint>,
    /// The bright spheres (emitting, or lit directly by point and spot lights), aimed at
    /// by cones (`lit_sphere_sampling`; integrator::direction::Cones).
    pub spheres: Vec<LitSphere>,
    /// The learnt directions (`guiding`): set by the training before the render
    /// (render::Settings::prepare), None until then.
    pub guide: Option<std::sync::Arc<Guide>>,
}

/// The per-scene decisions.
#[derive(Clone, Debug)]
pub struct Plan {
    pub max_depth: u32,
    pub line_sampling: LineSampling,
    /// The first scattering event at which Russian roulette may end a path.
    pub rr_start: u32,
    /// None: no medium code runs at all (no [medium], or density 0).
    pub medium: Option<MediumPlan>,
    /// None: every continuation from the BSDF or phase function alone.
    pub direction: Option<DirectionPlan>,
    /// Lights that can contribute (non-zero intensity), by index.
    pub lights: Vec<usize>,
    pub has_environment: bool,
    pub has_surfaces: bool,
    /// None: no surface emits, no emission code runs. Otherwise how emitters are gathered.
    pub emitters: Option<EmitterSampling>,
    /// Equiangular samples towards the emitting triangles on every segment through the
    /// scattering medium (`emitter_equiangular`), weighted by the power heuristic against
    /// the collision's next-event estimation of them and the continuation that hits them.
    pub emitter_equiangular: bool,
    /// The samples per pixel of the guide's training before the render (`guiding`;
    /// integrator::guide), or None: no guide.
    pub guide_training: Option<u32>,
    /// The shadow rays' Russian roulette (`shadow_roulette`; integrator::path): the
    /// fraction of a sample's largest contribution below which a light sample's shadow ray
    /// is traced with probability in proportion; 0: every one traced.
    pub shadow_roulette: f32,
    /// The lights whose equiangular samples place collisions (`collision_sampling`;
    /// integrator::path `place_collision`), as positions in `lights`; empty where free
    /// flight alone places them.
    pub collision_lights: Vec<usize>,
    /// How each sample's numbers are drawn (`sampler`; read by render::camera_sample from
    /// the scene, recorded here for `render -v`).
    pub sampler: Sampler,
    /// The images of lights in fog that the pixel jitter is drawn about (`jitter`;
    /// crate::jitter); empty: the uniform jitter everywhere.
    pub poles: Poles,
    /// Human-readable lines: what was chosen and what is skipped.
    pub notes: Vec<String>,
}

impl Plan {
    /// Decides for a scene.
    pub fn of(scene: &Scene) -> Plan {
        let r = &scene.render;
        let mut notes = Vec::new();
        let lights: Vec<usize> = (0..scene.lights.len())
            .filter(|&i| scene.lights[i].max_intensity() > 0.0)
            .collect();
        if lights.len() < scene.lights.len() {
            notes.push(format!(
                "{} light(s) with zero intensity skipped",
                scene.lights.len() - lights.len()
            ));
        }
        // A light whose `range` ball holds nothing it could light (no surface, no medium)
        // adds nothing anywhere.
        let surfaces = surface_bounds(scene);
        let lit = lit_region(scene, surfaces);
        let (lights, beyond): (Vec<usize>, Vec<usize>) =
            lights
                .into_iter()
                .partition(|&i| match scene.lights[i].reach() {
                    None => true,
                    Some((c, r)) => lit.is_some_and(|(lo, hi)| {
                        let c = c.as_dvec3();
                        let q = c.clamp(lo, hi);
                        (q - c).length() < f64::from(r)
                    }),
                });
        if !beyond.is_empty() {
            notes.push(format!(
                "light(s) {:?}: nothing within their range (no surface, no medium): skipped",
                numbered(beyond.iter().copied())
            ));
        }
        let has_environment = scene.environment.max_element() > 0.0;
        if !has_environment {
            notes.push("no environment radiance: environment sampling skipped".into());
        }
        let has_surfaces = !scene.accel.is_empty();
        if !has_surfaces {
            notes.push("no surfaces: no BVH traversal".into());
        }
        let emitting_spheres = scene
            .spheres
            .iter()
            .any(|s| scene.materials[s.material as usize].emits());
        let emitters = if scene.emitters.is_empty() && !emitting_spheres {
            notes.push("no emitting surfaces: emission is not looked at".into());
            None
        } else {
            if emitting_spheres {
                notes.push(
                    "emitting spheres have no next-event estimation: BSDF and phase sampling reach them, and the cones of lit_sphere_sampling"
                        .into(),
                );
            }
            Some(EmitterSampling::Mis)
        };
        let line_sampling = match r.line_sampling {
            LineSamplingChoice::Uniform => LineSampling::Uniform,
            LineSamplingChoice::SolidAngle | LineSamplingChoice::Auto => LineSampling::SolidAngle,
        };

        let mut medium = match &scene.volume {
            None => {
                notes.push("no medium: no medium code runs".into());
                None
            }
            Some(m) if m.is_vacuum() => {
                notes.push("medium density is 0: no medium code runs".into());
                None
            }
            Some(m) => {
                let closed = m.has_closed_form();
                let transmittance = match r.transmittance {
                    TransmittanceChoice::Analytic | TransmittanceChoice::Auto if closed => {
                        TransmittanceEstimator::Analytic
                    }
                    TransmittanceChoice::Analytic
                    | TransmittanceChoice::Auto
                    | TransmittanceChoice::RatioTracking => TransmittanceEstimator::RatioTracking,
                    TransmittanceChoice::DeltaTracking => TransmittanceEstimator::DeltaTracking,
                    TransmittanceChoice::RayMarch => {
                        TransmittanceEstimator::RayMarch { step: r.march_step }
                    }
                };
                if r.transmittance == TransmittanceChoice::Analytic && !closed {
                    notes.push("transmittance = \"analytic\" has no closed form in a noise medium: ratio tracking instead".into());
                }
                let free_flight = match transmittance {
                    TransmittanceEstimator::Analytic => FreeFlightMethod::ClosedForm,
                    TransmittanceEstimator::RayMarch { step } => {
                        FreeFlightMethod::RayMarch { step }
                    }
                    TransmittanceEstimator::RatioTracking
                    | TransmittanceEstimator::DeltaTracking => FreeFlightMethod::DeltaTracking,
                };
                let sampling = match r.medium_sampling {
                    MediumSamplingChoice::FreeFlight => DistanceSampling::FreeFlight,
                    MediumSamplingChoice::Equiangular => DistanceSampling::Equiangular,
                    MediumSamplingChoice::Mis => DistanceSampling::Mis,
                    // Measured by `verity bench` (docs/PERFORMANCE.md): with lights,
                    // equiangular sampling reached the suite's errors soonest on every fog
                    // scene (1.08x to 1.3x sooner than MIS with free flight, whose extra
                    // free-flight light samples cost more than they remove in these media);
                    // without lights only free flight can gather anything.
                    MediumSamplingChoice::Auto if lights.is_empty() => DistanceSampling::FreeFlight,
                    MediumSamplingChoice::Auto => DistanceSampling::Equiangular,
                };
                let scatters = m.albedo().max_element() > 0.0;
                if !scatters {
                    notes.push("medium albedo is 0: no collisions or in-scattering, segments are only attenuated".into());
                }
                let split = scatters && r.medium_split != MediumSplitChoice::None;
                Some(MediumPlan {
                    transmittance,
                    free_flight,
                    sampling,
                    split,
                    split_camera: split && closed,
                    scatters,
                    // Measured at equal spp and by `verity bench` (docs/PERFORMANCE.md,
                    // "The lights' estimate beyond a segment").
                    lights_beyond: scatters
                        && free_flight == FreeFlightMethod::ClosedForm
                        && !lights.is_empty()
                        && r.lights_beyond != LightsBeyondChoice::Off,
                    collision_mix: 0.0,
                    // Measured by `verity bench` (docs/PERFORMANCE.md, "Equiangular samples
                    // that follow a spot's falloff").
                    falloff: r.equiangular_falloff != EquiangularFalloffChoice::Off
                        && sampling != DistanceSampling::FreeFlight
                        && lights
                            .iter()
                            .any(|&i| matches!(scene.lights[i], crate::light::Light::Spot(_))),
                    equiangular: crate::medium::equiangular::Kernel::new(
                        match r.equiangular_phase {
                            EquiangularPhaseChoice::Off => 0.0,
                            // Measured by `verity bench` (docs/PERFORMANCE.md, "Equiangular
                            // samples times the phase function").
                            EquiangularPhaseChoice::Auto | EquiangularPhaseChoice::On => m.g(),
                        },
                    ),
                })
            }
        };
        let direction = direction_plan(scene, &lights, medium.as_ref(), surfaces, &mut notes);
        let collision_lights = match medium.as_mut() {
            Some(m) => collision_plan(
                r.collision_sampling,
                m,
                direction.as_ref(),
                scene,
                &lights,
                &mut notes,
            ),
            None => Vec::new(),
        };
        let emitter_equiangular =
            emitter_equiangular_plan(scene, emitters, medium.as_ref(), &mut notes);
        let guide_training = guide_training(scene, &lights, medium.as_ref(), &mut notes);
        let poles = jitter_plan(scene, &lights, medium.as_ref());
        Plan {
            collision_lights,
            poles,
            guide_training,
            max_depth: r.max_depth,
            direction,
            line_sampling,
            rr_start: 3,
            medium,
            lights,
            has_environment,
            has_surfaces,
            emitters,
            emitter_equiangular,
            sampler: r.sampler(),
            shadow_roulette: r.shadow_roulette.unwrap_or(
                if medium.as_ref().is_some_and(|m| m.scatters) {
                    SHADOW_ROULETTE
                } else {
                    0.0
                },
            ) as f32,
            notes,
        }
    }
}

/// The share of a collision's place that equiangular samples about the lights draw
/// (`collision_sampling = "auto"` and `"mixture"`). Measured by equal-sample MSE, 8 seeds
/// (docs/PERFORMANCE.md, "Collisions placed near the lights"): 0.5 to 0.9 all gain, 0.7
/// the most on three lights in fog.
pub const COLLISION_MIX: f64 = 0.7;

/// `collision_sampling`'s plan: sets the medium's share of [`COLLISION_MIX`] where the
/// mixture runs, and returns the positions in `lights` of the lights whose equiangular
/// samples place collisions. `"mixture"`: every point, spot and line light, where free
/// flight has the closed form. `"auto"`: the lights the direction mixture aims at (in or
/// near fog of optical depth >= 0.4 at the light), where the lights' in-scattering is
/// equiangular samples alone (with `medium_sampling = "mis"` a collision gathers light
/// itself, weighted against free flight's density). Measured: thin fog at the light (the
/// showcase, spot_height_fog) lost 8% to 9% in time to the same error with every light
/// placing collisions (docs/PERFORMANCE.md).
fn collision_plan(
    choice: CollisionSamplingChoice,
    m: &mut MediumPlan,
    direction: Option<&DirectionPlan>,
    scene: &Scene,
    lights: &[usize],
    notes: &mut Vec<String>,
) -> Vec<usize> {
    let aimable = |i: usize| !matches!(scene.lights[i], crate::light::Light::Directional(_));
    let can = m.scatters && m.free_flight == FreeFlightMethod::ClosedForm;
    let chosen: Vec<usize> = match choice {
        CollisionSamplingChoice::FreeFlight => Vec::new(),
        CollisionSamplingChoice::Mixture => {
            let all: Vec<usize> = (0..lights.len()).filter(|&k| aimable(lights[k])).collect();
            if !can || all.is_empty() {
                notes.push("collision_sampling = \"mixture\" needs free flight by the closed form (no noise, analytic transmittance) and a point, spot or line light: free flight instead".into());
                Vec::new()
            } else {
                all
            }
        }
        CollisionSamplingChoice::Auto if can && m.sampling == DistanceSampling::Equiangular => {
            let aimed = direction.map_or(&[][..], |d| &d.lights[..]);
            (0..lights.len())
                .filter(|&k| aimable(lights[k]) && aimed.contains(&lights[k]))
                .collect()
        }
        CollisionSamplingChoice::Auto => Vec::new(),
    };
    m.collision_mix = if chosen.is_empty() {
        0.0
    } else {
        COLLISION_MIX
    };
    chosen
}

/// The pixel jitter: with `jitter = "auto"` or `"lights"`, drawn about the images of the
/// point and spot lights that sit where the medium scatters (crate::jitter); uniform
/// without a scattering medium, without such a light in view, or with `"uniform"`.
fn jitter_plan(scene: &Scene, lights: &[usize], medium: Option<&MediumPlan>) -> Poles {
    if scene.render.jitter == JitterChoice::Uniform || !medium.is_some_and(|m| m.scatters) {
        return Poles::default();
    }
    Poles::of(scene, lights)
}

/// The least optical depth, at an emitting triangle's own density over its distance from
/// the eye, for `emitter_equiangular = "auto"` to aim at the emitters.
pub const EMITTER_EQUIANGULAR_MIN_DEPTH: f64 = 0.02;

/// Where the emitters' equiangular technique runs: never without emitting triangles or a
/// scattering medium; with `"auto"`, where an emitting triangle is inside the medium (its
/// bounding box meets the medium's bounds; an unbounded medium holds every triangle) and
/// the fog there has optical depth at least [`EMITTER_EQUIANGULAR_MIN_DEPTH`] over the
/// triangle's distance from the eye.
fn emitter_equiangular_plan(
    scene: &Scene,
    emitters: Option<EmitterSampling>,
    medium: Option<&MediumPlan>,
    notes: &mut Vec<String>,
) -> bool {
    let choice = scene.render.emitter_equiangular;
    if emitters.is_none() || scene.emitters.is_empty() || choice == EmitterEquiangularChoice::Off {
        return false;
    }
    let Some(vol) = scene
        .volume
        .as_ref()
        .filter(|_| medium.is_some_and(|m| m.scatters))
    else {
        return false;
    };
    if choice == EmitterEquiangularChoice::On {
        return true;
    }
    // Measured (docs/PERFORMANCE.md, scenes/emitter_fog.toml and variants of it): with the
    // panel inside the fog the technique reached the same error 2.3x to 17x sooner, from
    // optical depth 0.037 (over the panel's distance from the eye) up; at 0.011 it was
    // 0.95x, and with the panel above a layer of fog 0.68x. The threshold lies between
    // those measurements, not derived from them.
    let eye = scene.camera.eye();
    let (mut inside, mut thick) = (false, false);
    for t in &scene.emitters.triangles {
        let (a, b, c) = (
            t.p0.as_dvec3(),
            (t.p0 + t.e1).as_dvec3(),
            (t.p0 + t.e2).as_dvec3(),
        );
        let meets = match vol.bounds() {
            None => true,
            Some((lo, hi)) => a.min(b).min(c).cmple(hi).all() && a.max(b).max(c).cmpge(lo).all(),
        };
        if !meets {
            continue;
        }
        inside = true;
        let centre = (a + b + c) / 3.0;
        if vol.envelope(centre.y) * (centre - eye).length() >= EMITTER_EQUIANGULAR_MIN_DEPTH {
            thick = true;
            break;
        }
    }
    if !inside {
        notes.push(
            "no emitting surface inside the medium: no equiangular samples towards emitters".into(),
        );
    } else if !thick {
        notes.push(format!(
            "emitting surfaces in fog thinner than optical depth {EMITTER_EQUIANGULAR_MIN_DEPTH} over their distance from the eye: no equiangular samples towards them"
        ));
    }
    thick
}

/// The samples per pixel that train the guide before the render with `guiding = "on"`: a
/// sixteenth of the scene's spp, 1 to 4, where paths continue (max_depth >= 2) through
/// something that scatters (surfaces, or a medium with albedo) and something emits; none
/// with "off", "auto" (measured: it pays on the showcase alone) or `direction_sampling =
/// "bsdf"`.
fn guide_training(
    scene: &Scene,
    lights: &[usize],
    medium: Option<&MediumPlan>,
    notes: &mut Vec<String>,
) -> Option<u32> {
    let r = &scene.render;
    let choice = r.guiding;
    if choice == GuidingChoice::Off || r.direction_sampling == DirectionSamplingChoice::Bsdf {
        return None;
    }
    let scatters = !scene.accel.is_empty() || medium.is_some_and(|m| m.scatters);
    let lit =
        !lights.is_empty() || scene.environment.max_element() > 0.0 || !scene.emitters.is_empty();
    if r.max_depth < 2 || !scatters || !lit {
        if choice == GuidingChoice::On {
            notes.push(
                "guiding = \"on\" with max_depth 1 or nothing to scatter or no light: no guide"
                    .into(),
            );
        }
        return None;
    }
    match choice {
        GuidingChoice::On => Some((r.spp / 16).clamp(1, 4)),
        // Measured (docs/PERFORMANCE.md): 1.2x on the showcase's median, a loss on every
        // other scene of scenes/ and scenes/bench; no rule tells them apart yet.
        _ => {
            notes.push("guiding: off (auto; \"on\" learns directions before the render)".into());
            None
        }
    }
}

/// The box holding everything a light can light: the surfaces, and the medium (its bounds,
/// or all of space); None when the scene holds nothing.
fn lit_region(
    scene: &Scene,
    surfaces: Option<(glam::DVec3, glam::DVec3)>,
) -> Option<(glam::DVec3, glam::DVec3)> {
    use glam::DVec3;
    let (mut lo, mut hi) = surfaces.unwrap_or((DVec3::INFINITY, DVec3::NEG_INFINITY));
    if let Some(m) = scene.volume.as_ref().filter(|m| !m.is_vacuum()) {
        match m.bounds() {
            None => return Some((DVec3::NEG_INFINITY, DVec3::INFINITY)),
            Some((a, b)) => {
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
    }
    (lo.cmple(hi).all()).then_some((lo, hi))
}

/// The box holding every surface (triangles and spheres); None without surfaces.
pub fn surface_bounds(scene: &Scene) -> Option<(glam::DVec3, glam::DVec3)> {
    use glam::DVec3;
    let mut lo = DVec3::INFINITY;
    let mut hi = DVec3::NEG_INFINITY;
    for t in &scene.triangles {
        for p in t.p {
            lo = lo.min(p.as_dvec3());
            hi = hi.max(p.as_dvec3());
        }
    }
    for s in &scene.spheres {
        let w = &s.world_from_object;
        let c = glam::Vec3::from(w.translation).as_dvec3();
        let m = w.matrix3;
        // The unit sphere's box: the centre plus the absolute column sums, per axis.
        let e = glam::DVec3::new(
            f64::from(m.x_axis.x.abs() + m.y_axis.x.abs() + m.z_axis.x.abs()),
            f64::from(m.x_axis.y.abs() + m.y_axis.y.abs() + m.z_axis.y.abs()),
            f64::from(m.x_axis.z.abs() + m.y_axis.z.abs() + m.z_axis.z.abs()),
        );
        lo = lo.min(c - e);
        hi = hi.max(c + e);
    }
    (lo.cmple(hi).all()).then_some((lo, hi))
}

/// The least optical depth, at a light's own density over its distance from the eye, for
/// the direction mixture to aim at it.
pub const MIXTURE_MIN_DEPTH: f64 = 0.4;

/// The direction mixture: the lights aimed at ([`aimed_lights`]) and the footprints
/// ([`footprint_lights`]); None when there are neither.
fn direction_plan(
    scene: &Scene,
    lights: &[usize],
    medium: Option<&MediumPlan>,
    surfaces: Option<(glam::DVec3, glam::DVec3)>,
    notes: &mut Vec<String>,
) -> Option<DirectionPlan> {
    let aimed = aimed_lights(scene, lights, medium, notes).unwrap_or_default();
    let technique = scene.render.lit_surface_technique;
    // Where nothing is aimed at, a spot that is the scene's one light, in fog, for
    // connections (its pool is then all the light after one bounce), where shadow rays
    // through the medium cost no tracking. Measured, docs/PERFORMANCE.md, fifteenth
    // session: 1.48x at equal time on a spot in height fog, 4x on a ball in thin fog;
    // 0.87x in noise fog (ratio tracking), 0.96x to 1.06x beside other lights. Without fog
    // 1.14x for 1.31x the time per sample: left out, as surfaces-only scenes keep their
    // time.
    let lone_spot = aimed.is_empty()
        && lights.len() == 1
        && matches!(scene.lights[lights[0]], crate::light::Light::Spot(_))
        && medium.is_some_and(|m| m.transmittance == TransmittanceEstimator::Analytic)
        && technique != LitSurfaceTechniqueChoice::Continuation;
    let lit = footprint_lights(scene, lights, &aimed, lone_spot, surfaces, notes);
    let connect = match technique {
        LitSurfaceTechniqueChoice::Connection => true,
        LitSurfaceTechniqueChoice::Continuation => false,
        // Measured (docs/PERFORMANCE.md, fourteenth session): connections paid 1.3x to
        // 1.5x at equal time where the mixture aims at one light, and lost 0.75x to 0.9x
        // where it aims at two or three (fifteenth session: a spot's alone too).
        LitSurfaceTechniqueChoice::Auto => aimed.len() == 1 || lone_spot,
    };
    let (connections, mut footprints) = if connect {
        (lit, Vec::new())
    } else {
        (Vec::new(), lit)
    };
    // Connections leave the continuation to the other techniques, so a lit sphere's cone
    // stays for their lights.
    let spheres = lit_spheres(scene, lights, &footprints, notes);
    if aimed.is_empty() && footprints.is_empty() && connections.is_empty() && spheres.is_empty() {
        return None;
    }
    Footprint::shares(&mut footprints, &scene.lights);
    let reach = aimed
        .iter()
        .map(|&i| match &scene.lights[i] {
            crate::light::Light::Spot(l) => spot_reach(scene, l),
            _ => f64::INFINITY,
        })
        .collect();
    Some(DirectionPlan {
        bsdf_fraction: crate::integrator::direction::BSDF_FRACTION,
        reach,
        lights: aimed,
        footprints,
        connections,
        spheres,
        guide: None,
    })
}

/// How far from its apex a spot's beam can scatter light, for the mixture's beam aim
/// (integrator::direction::BeamView): where it leaves the medium's box
/// (integrator::direction::beam_reach), or sooner where surfaces end it. With surfaces, the
/// farthest of the first hits (each at most the box's exit) along the cone's generators,
/// three rings of directions inside it, its axis and the box's corners it holds, plus 2%.
/// Any radius keeps the technique exact; one a little short only narrows it.
fn spot_reach(scene: &Scene, l: &crate::light::SpotLight) -> f64 {
    use crate::integrator::direction::{beam_directions, beam_reach};
    let bounds = scene.volume.as_ref().and_then(|m| m.bounds());
    let (apex, axis, cos_half) = (
        l.position.as_dvec3(),
        l.direction.as_dvec3(),
        f64::from(l.cos_outer),
    );
    let in_box = beam_reach(apex, axis, cos_half, bounds);
    if scene.accel.is_empty() {
        return in_box;
    }
    let mut reach = 0.0f64;
    for dir in beam_directions(apex, axis, cos_half, bounds) {
        let exit = crate::medium::clip_to_bounds(bounds, apex, dir, f64::INFINITY)
            .map_or(0.0, |(_, t1)| t1);
        let ray = crate::geometry::Ray::new(apex.as_vec3(), dir.as_vec3());
        let hit = crate::integrator::SurfacePoint::find(scene, &ray, f32::INFINITY)
            .map_or(f64::INFINITY, |s| f64::from(s.t));
        reach = reach.max(exit.min(hit));
    }
    (reach * 1.02).min(in_box)
}

/// The bright spheres of the mixture (`lit_sphere_sampling`): the spheres of the scene that
/// emit, or reflect (albedo above 0) where a point or spot light reaches (inside a spot's
/// cone, within `range`, the light outside them), each with its brightness (pi times its
/// estimated radiance: the mean emission plus the mean albedo times the lights' unoccluded
/// irradiance at its centre over pi, for the shares). None with
/// "off", `direction_sampling = "bsdf"`, or max_depth 1 (nothing gathers after the
/// continuation). "auto" leaves out the lights whose lit surfaces the footprints already
/// aim at (measured, docs/PERFORMANCE.md: with them the cones cost 10% to 20% on spot.toml
/// and three_lights_fog; without them they paid 1.36x on the showcase and bench/surfaces),
/// and spheres not [`LIT_SPHERE_MIN_CONTRAST`] times as bright as the environment.
fn lit_spheres(
    scene: &Scene,
    lights: &[usize],
    footprints: &[Footprint],
    notes: &mut Vec<String>,
) -> Vec<LitSphere> {
    use crate::light::Light;
    let choice = scene.render.lit_sphere_sampling;
    if choice == LitSphereSamplingChoice::Off
        || scene.render.direction_sampling == DirectionSamplingChoice::Bsdf
        || scene.spheres.is_empty()
    {
        return Vec::new();
    }
    if scene.render.max_depth < 2 {
        if choice == LitSphereSamplingChoice::On {
            notes.push(
                "lit_sphere_sampling = \"on\" with max_depth 1: nothing gathers after a continuation".into(),
            );
        }
        return Vec::new();
    }
    let mut out = Vec::new();
    let mut dim = 0;
    for s in &scene.spheres {
        let material = &scene.materials[s.material as usize];
        let albedo = material.at(glam::Vec2::splat(0.5)).albedo();
        let albedo = f64::from(albedo.x + albedo.y + albedo.z) / 3.0;
        let emission = material.emission;
        let emission = f64::from(emission.x + emission.y + emission.z) / 3.0;
        if !(albedo > 0.0) && !(emission > 0.0) {
            continue;
        }
        let m = s.world_from_object.matrix3;
        let cols = [m.x_axis, m.y_axis, m.z_axis];
        let orthogonal = (0..3).all(|i| {
            (i + 1..3)
                .all(|j| cols[i].dot(cols[j]).abs() <= 1e-6 * cols[i].length() * cols[j].length())
        });
        // The bounding radius: the largest column for a scale and rotation, else the
        // Frobenius norm (at least the largest singular value).
        let radius = f64::from(if orthogonal {
            cols.iter().map(|c| c.length()).fold(0.0, f32::max)
        } else {
            cols.iter().map(|c| c.length_squared()).sum::<f32>().sqrt()
        });
        let centre = glam::Vec3::from(s.world_from_object.translation).as_dvec3();
        if !(radius > 0.0 && radius.is_finite() && centre.is_finite()) {
            continue;
        }
        let mut irradiance = 0.0;
        let aimed_already = |i: usize| {
            choice == LitSphereSamplingChoice::Auto && footprints.iter().any(|f| f.light == i)
        };
        for &i in lights.iter().filter(|&&i| !aimed_already(i)) {
            let (position, intensity, range) = match &scene.lights[i] {
                Light::Point(l) => (l.position, l.intensity, l.range),
                Light::Spot(l) => (l.position, l.intensity, l.range),
                Light::Line(_) | Light::Directional(_) => continue,
            };
            let v = centre - position.as_dvec3();
            let d = v.length();
            if !(d > radius) || range.is_some_and(|r| d - radius >= f64::from(r)) {
                continue;
            }
            if let Light::Spot(l) = &scene.lights[i] {
                // The cone meets the sphere: the angle to the centre, less the sphere's
                // half-angle, within the outer cone.
                let to_centre = (v / d).dot(l.direction.as_dvec3()).clamp(-1.0, 1.0).acos();
                let half = (radius / d).min(1.0).asin();
                if to_centre - half > f64::from(l.cos_outer).clamp(-1.0, 1.0).acos() {
                    continue;
                }
            }
            let mean = f64::from(intensity.x + intensity.y + intensity.z) / 3.0;
            irradiance += mean / (d * d);
        }
        // An emitting sphere has no next-event estimation: the cones are its only
        // technique besides the BSDF and phase function.
        let radiance = emission + albedo * irradiance / std::f64::consts::PI;
        if !(radiance > 0.0) {
            continue;
        }
        // Against a bright environment a lit sphere is no stronger a source than the sky
        // that BSDF samples already find (measured: with the cones, a point-lit ball of
        // radiance about 0.25 under a sky of 0.3 had 37% more variance; a ball of 8.6
        // times the sky's radiance, and the first ball without the sky, had less).
        let sky = f64::from(scene.environment.max_element());
        if choice == LitSphereSamplingChoice::Auto && radiance < LIT_SPHERE_MIN_CONTRAST * sky {
            dim += 1;
            continue;
        }
        out.push(LitSphere {
            centre,
            radius,
            brightness: std::f64::consts::PI * radiance,
        });
    }
    if dim > 0 {
        notes.push(format!(
            "{dim} bright sphere(s) less than {LIT_SPHERE_MIN_CONTRAST} times as bright as the environment: not aimed at (lit_sphere_sampling = \"on\" would)"
        ));
    }
    out
}

/// How much brighter than the environment (estimated radiance: emission plus albedo times
/// irradiance over pi, against the environment's largest channel) a sphere must be for
/// `lit_sphere_sampling = "auto"` to aim at it: set between a ball that lost (0.8 times
/// the sky) and one that gained (8.6 times), not derived.
pub const LIT_SPHERE_MIN_CONTRAST: f64 = 2.0;

/// The footprints, where a path can continue from a vertex to a lit surface and gather
/// there (surfaces, max_depth >= 2): with `lit_surface_sampling = "on"` every point and
/// spot light; with "auto" those of them the mixture aims at (`aimed`: lights in fog thick
/// enough, where the footprints were measured to pay, docs/PERFORMANCE.md) or, with
/// `lone_spot`, the scene's one light, a spot in fog where nothing is aimed at (for
/// connections); none with "off" or `direction_sampling = "bsdf"`. `surfaces`: the box
/// of every surface ([`surface_bounds`]), which a point light's footprint emits towards.
fn footprint_lights(
    scene: &Scene,
    lights: &[usize],
    aimed: &[usize],
    lone_spot: bool,
    surfaces: Option<(glam::DVec3, glam::DVec3)>,
    notes: &mut Vec<String>,
) -> Vec<Footprint> {
    let choice = scene.render.lit_surface_sampling;
    if choice == LitSurfaceSamplingChoice::Off
        || scene.render.direction_sampling == DirectionSamplingChoice::Bsdf
    {
        return Vec::new();
    }
    if scene.accel.is_empty() || scene.render.max_depth < 2 {
        if choice == LitSurfaceSamplingChoice::On {
            notes.push(
                "lit_surface_sampling = \"on\" without surfaces or with max_depth 1: no lit surface to aim at".into(),
            );
        }
        return Vec::new();
    }
    // Auto: the lights aimed at, and the lone spot where nothing is (for connections).
    let lone_spot = lone_spot && choice == LitSurfaceSamplingChoice::Auto;
    lights
        .iter()
        .filter(|&&i| choice == LitSurfaceSamplingChoice::On || aimed.contains(&i) || lone_spot)
        .filter_map(|&i| Footprint::of(i, &scene.lights[i], surfaces))
        .collect()
}

/// Where aiming at the lights pays: a light inside or near a scattering medium (the
/// medium's bounds grown by a tenth of their diagonal; an unbounded medium holds every
/// light), and paths long enough to gather light after a continuation (max_depth >= 2).
fn aimed_lights(
    scene: &Scene,
    lights: &[usize],
    medium: Option<&MediumPlan>,
    notes: &mut Vec<String>,
) -> Option<Vec<usize>> {
    let choice = scene.render.direction_sampling;
    if choice == DirectionSamplingChoice::Bsdf {
        return None;
    }
    if choice == DirectionSamplingChoice::Mixture {
        if lights.is_empty() {
            notes.push(
                "direction_sampling = \"mixture\" with no lights: BSDF sampling alone".into(),
            );
            return None;
        }
        let aimable: Vec<usize> = lights
            .iter()
            .copied()
            .filter(|&i| !scene.lights[i].is_at_infinity())
            .collect();
        if aimable.is_empty() {
            notes.push(
                "direction_sampling = \"mixture\" with no light to aim at (a directional light has no point): BSDF sampling alone".into(),
            );
            return None;
        }
        return Some(aimable);
    }
    // auto
    let scattering = medium.is_some_and(|m| m.scatters);
    let vol = scene.volume.as_ref().filter(|_| scattering)?;
    if scene.render.max_depth < 2 {
        notes.push(
            "max_depth 1: no continuation gathers light, directions from the BSDF alone".into(),
        );
        return None;
    }
    let near: Vec<usize> = lights
        .iter()
        .copied()
        .filter(|&i| !scene.lights[i].is_at_infinity())
        .filter(|&i| match vol.bounds() {
            None => true,
            Some((lo, hi)) => {
                let margin = 0.1 * (hi - lo).length();
                let (a, b) = scene.lights[i].extent();
                let (lo, hi) = (lo - margin, hi + margin);
                a.as_dvec3().cmple(hi).all() && b.as_dvec3().cmpge(lo).all()
            }
        })
        .collect();
    if near.is_empty() {
        notes.push("no light inside or near the medium: directions from the BSDF alone".into());
        return None;
    }
    // The fog must be there at the light: its optical depth over the light's distance from
    // the eye at the light's own density. Measured (docs/PERFORMANCE.md): in the showcase
    // (depths 0.013 at the spot, 0.35 at the line light, 0.08 at the point light) aiming at
    // any of them cost more than it removed; on scenes/spot.toml (0.46) and
    // three_lights_fog (0.7 to 1) the mixture halves the time to an error. The threshold is
    // set between those measurements, not derived: a per-vertex weight would be better.
    let eye = scene.camera.eye();
    let (thick, thin): (Vec<usize>, Vec<usize>) = near.into_iter().partition(|&i| {
        let (a, b) = scene.lights[i].extent();
        [a, b, (a + b) * 0.5].iter().any(|q| {
            let q = q.as_dvec3();
            vol.envelope(q.y) * (q - eye).length() >= MIXTURE_MIN_DEPTH
        })
    });
    if !thin.is_empty() {
        notes.push(format!(
            "light(s) {:?} in fog thinner than optical depth {MIXTURE_MIN_DEPTH} over their distance from the eye: not aimed at",
            numbered(thin.iter().copied())
        ));
    }
    if thick.is_empty() {
        return None;
    }
    Some(thick)
}

/// Scene light indices as `render -v` prints them: numbered from 1, as `verity validate`'s
/// rows and `render --only light=N` number the lights.
fn numbered(indices: impl Iterator<Item = usize>) -> Vec<usize> {
    indices.map(|i| i + 1).collect()
}

impl fmt::Display for Plan {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "plan:")?;
        writeln!(
            f,
            "  max_depth {}, Russian roulette from event {}",
            self.max_depth, self.rr_start
        )?;
        writeln!(
            f,
            "  lights: {} active, line lights sampled {:?}",
            self.lights.len(),
            self.line_sampling
        )?;
        if let Some(e) = self.emitters {
            writeln!(
                f,
                "  emitting surfaces: {e:?}{}",
                if self.emitter_equiangular {
                    ", and equiangular samples towards them on segments through the medium"
                } else {
                    ""
                }
            )?;
        }
        match &self.medium {
            Some(m) => writeln!(
                f,
                "  medium: transmittance {:?}, free flight {:?}, direct light by {:?}{}{}, {}{}{}",
                m.transmittance,
                m.free_flight,
                m.sampling,
                match (m.sampling, m.equiangular.g()) {
                    (DistanceSampling::FreeFlight, _) => String::new(),
                    (_, 0.0) => String::new(),
                    (_, g) => format!(
                        " (its density times the phase function's 1 / (1 + g^2 - 2 g mu), g {g})"
                    ),
                },
                match (m.falloff, m.equiangular.g()) {
                    (false, _) => "",
                    (_, 0.0) => " (towards spot lights by their falloff and range window)",
                    _ => " (towards spot lights by their falloff, range window and phase function)",
                },
                if m.split_camera {
                    "camera segment split into its collision and what lies beyond"
                } else if m.split {
                    "collisions forced where nothing lies beyond (no split: no closed form)"
                } else {
                    "free flight chooses collision or passage"
                },
                if m.lights_beyond {
                    "; the lights' next-event estimate at the surface beyond a segment taken before free flight's choice (weight T)"
                } else {
                    ""
                },
                if m.collision_mix > 0.0 {
                    format!(
                        "; a collision's place: free flight's {:.2}, equiangular about lights {:?} {:.2} (one-sample balance heuristic)",
                        1.0 - m.collision_mix,
                        numbered(self.collision_lights.iter().map(|&k| self.lights[k])),
                        m.collision_mix
                    )
                } else {
                    String::new()
                }
            )?,
            None => writeln!(f, "  medium: none")?,
        }
        // A plan of connections alone continues by the BSDF or phase function alone.
        let mixture = self.direction.as_ref().filter(|d| {
            !(d.lights.is_empty()
                && d.footprints.is_empty()
                && d.guide.is_none()
                && d.spheres.is_empty())
        });
        match mixture {
            Some(d) if d.lights.is_empty() && d.footprints.is_empty() && d.guide.is_none() => {
                writeln!(
                    f,
                    "  directions: BSDF/phase sampling, and towards {} bright sphere(s) (lit or emitting) with a share of {} where one is in view (one-sample balance heuristic)",
                    d.spheres.len(),
                    crate::integrator::direction::CONE_FRACTION
                )?
            }
            Some(d) => writeln!(
                f,
                "  directions: mixture, BSDF/phase {}, aimed at lights {:?}{}, at the surfaces lit by lights {:?}{}{} (one-sample balance heuristic)",
                d.bsdf_fraction,
                numbered(d.lights.iter().copied()),
                d.lights
                    .iter()
                    .zip(&d.reach)
                    .filter(|(_, r)| r.is_finite())
                    .map(|(i, r)| format!(
                        " (light {}'s beam out to {r:.2} m, where the fog or the surfaces end it)",
                        i + 1
                    ))
                    .collect::<String>(),
                numbered(d.footprints.iter().map(|f| f.light)),
                if d.lights.len() > 1 && !d.footprints.is_empty() {
                    format!(
                        " (together as one more light: 1/{} of their and the aims' part)",
                        d.lights.len() + 1
                    )
                } else {
                    String::new()
                },
                if d.spheres.is_empty() {
                    String::new()
                } else {
                    format!(
                        ", at {} bright sphere(s) (lit or emitting) with a share of {} where one is in view",
                        d.spheres.len(),
                        crate::integrator::direction::CONE_FRACTION
                    )
                }
            )?,
            None => writeln!(f, "  directions: BSDF/phase sampling alone")?,
        }
        if let Some(d) = self
            .direction
            .as_ref()
            .filter(|d| !d.connections.is_empty())
        {
            writeln!(
                f,
                "  surfaces lit by lights {:?}: by connections (each scattering vertex connects to a point each of these lights lights first, beside the continuation; balance heuristic)",
                numbered(d.connections.iter().map(|c| c.light))
            )?;
        }
        if let Some(spp) = self.guide_training {
            writeln!(
                f,
                "  guiding: directions learnt from {spp} spp before the render"
            )?;
        }
        if self.shadow_roulette > 0.0 {
            writeln!(
                f,
                "  shadow rays: Russian roulette where a light sample would add less than {} of the largest contribution its sample has added",
                self.shadow_roulette
            )?;
        } else {
            writeln!(f, "  shadow rays: every one traced (no Russian roulette)")?;
        }
        match self.sampler {
            Sampler::Sobol => writeln!(
                f,
                "  samples: the first {SOBOL_DIMENSIONS} numbers of each of the first {SOBOL_SAMPLES} samples of a pixel from its Owen-scrambled Sobol' points (padded: runs of four, each shuffled apart), the rest independent; the far branch of a split camera segment, and tracking and the shadow rays' roulette (a side stream), draw points of their own"
            )?,
            Sampler::Independent => writeln!(f, "  samples: every number independent")?,
        }
        if self.poles.is_empty() {
            writeln!(f, "  pixel jitter: uniform")?;
        } else {
            let at: Vec<String> = self
                .poles
                .points()
                .iter()
                .map(|q| format!("({:.1}, {:.1})", q.x, q.y))
                .collect();
            writeln!(
                f,
                "  pixel jitter: uniform, mixed with a density 1 / distance about the image(s) of {} point or spot light(s) in fog, at film position(s) {} (in the pixels within {} of each)",
                at.len(),
                at.join(", "),
                crate::jitter::NEAR
            )?;
            let wedges = self.poles.wedge_count();
            if wedges > 0 {
                writeln!(
                    f,
                    "  pixel jitter: in the pixel of {wedges} spot apex(es), half of that density restricted to the wedge of film angles on the side of the beam"
                )?;
            }
        }
        for n in &self.notes {
            writeln!(f, "  skip: {n}")?;
        }
        Ok(())
    }
}
