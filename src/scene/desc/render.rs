//! `[render]`: image size, samples, the integrator and the estimators' choices.

use super::super::SceneError;
use super::super::toml_reader::Table;

/// Which integrator renders the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntegratorKind {
    /// Physically based ground truth.
    Path,
    /// The rasterizer's analytic model.
    Raster,
}

/// How the path integrator estimates transmittance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TransmittanceChoice {
    Auto,
    Analytic,
    RayMarch,
    RatioTracking,
    DeltaTracking,
}

/// Where the path integrator scatters in a medium.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MediumSamplingChoice {
    Auto,
    FreeFlight,
    Equiangular,
    Mis,
}

/// How points on a line light are chosen.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineSamplingChoice {
    Auto,
    Uniform,
    SolidAngle,
}

/// How the path continues at a scattering event.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DirectionSamplingChoice {
    Auto,
    /// The BSDF or phase function alone.
    Bsdf,
    /// The BSDF or phase function mixed with directions aimed at the lights.
    Mixture,
}

/// Whether continuations are also aimed at the surfaces that point and spot lights light
/// directly (integrator::footprint).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LitSurfaceSamplingChoice {
    Auto,
    Off,
    On,
}

/// How the paths reach the lit surfaces (integrator::footprint): by continuations aimed at
/// them, or by connections from each scattering vertex to points the lights light.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LitSurfaceTechniqueChoice {
    Auto,
    Continuation,
    Connection,
}

/// Whether continuations are also drawn from directions learnt before the render
/// (integrator::guide).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GuidingChoice {
    Auto,
    Off,
    On,
}

/// How the numbers of each sample are drawn (math::rng): "auto" is Sobol'.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SamplerChoice {
    Auto,
    /// Every number independent of every other.
    Independent,
    /// The first numbers of each sample from an Owen-scrambled Sobol' point per pixel.
    Sobol,
}

/// Whether the direction mixture also aims continuations at the spheres a point or spot
/// light lights directly (integrator::direction::Cones).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LitSphereSamplingChoice {
    Auto,
    Off,
    On,
}

/// How the pixel jitter is drawn (crate::jitter): "auto" mixes in a density about the
/// images of point and spot lights in fog.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JitterChoice {
    Auto,
    /// Uniform over the pixel everywhere.
    Uniform,
    /// The mixture about the lights' images (the same as auto).
    Lights,
}

/// How a ray segment through a scattering medium chooses between its collision and what
/// lies beyond it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MediumSplitChoice {
    Auto,
    /// The camera segment follows both (weights 1 - T and T); later segments force the
    /// collision where nothing lies beyond, and take T where a collision gathers nothing.
    Camera,
    /// Free flight chooses one, everywhere (v0.1).
    None,
}

/// Whether a segment through a scattering medium gets equiangular samples towards points
/// on the emitting surfaces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EmitterEquiangularChoice {
    Auto,
    /// One emitter point per segment (chosen as next-event estimation chooses it), a
    /// distance along the segment towards it; MIS with the collision's next-event
    /// estimation and the continuation that hits the emitter.
    On,
    /// Emitters in fog only by the collision's next-event estimation and the continuation.
    Off,
}

/// Whether the equiangular samples' density includes the phase function
/// (medium::equiangular).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EquiangularPhaseChoice {
    /// On wherever the phase function is not isotropic (g != 0).
    Auto,
    /// The density times `1 / (1 + g^2 - 2 g mu)`, which inverts in closed form: the
    /// weight is left with the square root of that factor of the phase function.
    On,
    /// Plain equiangular sampling (the light's `1 / r^2` alone).
    Off,
}

/// Whether the equiangular samples towards a spot light follow its falloff
/// (medium::profiled).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EquiangularFalloffChoice {
    /// On (a spot light's samples by its falloff, its range window and, where
    /// `equiangular_phase` takes it, the phase function).
    Auto,
    /// The density through the falloff times the range window (times the phase function
    /// where `equiangular_phase` takes it) at 9 angles seen from the light, piecewise
    /// linear in that angle.
    On,
    /// The equiangular density of `equiangular_phase` for spot lights too.
    Off,
}

/// Where a collision in a scattering medium takes place along its segment
/// (integrator::path, `place_collision`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CollisionSamplingChoice {
    /// The mixture where it can be used: a medium with a closed form whose light is
    /// gathered by equiangular samples; free flight elsewhere.
    Auto,
    /// Free flight's place alone (the density's `sigma_t T(t)`).
    FreeFlight,
    /// Free flight's place or an equiangular sample about one of the lights that reach the
    /// segment, weighted by the one-sample balance heuristic.
    Mixture,
}

/// The words of `transmittance` and what they mean.
pub const TRANSMITTANCE_CHOICES: &[(&str, TransmittanceChoice)] = &[
    ("auto", TransmittanceChoice::Auto),
    ("analytic", TransmittanceChoice::Analytic),
    ("ray_march", TransmittanceChoice::RayMarch),
    ("ratio_tracking", TransmittanceChoice::RatioTracking),
    ("delta_tracking", TransmittanceChoice::DeltaTracking),
];

/// The words of `medium_sampling` and what they mean.
pub const MEDIUM_SAMPLING_CHOICES: &[(&str, MediumSamplingChoice)] = &[
    ("auto", MediumSamplingChoice::Auto),
    ("free_flight", MediumSamplingChoice::FreeFlight),
    ("equiangular", MediumSamplingChoice::Equiangular),
    ("mis", MediumSamplingChoice::Mis),
];

/// The words of `line_sampling` and what they mean.
pub const LINE_SAMPLING_CHOICES: &[(&str, LineSamplingChoice)] = &[
    ("auto", LineSamplingChoice::Auto),
    ("uniform", LineSamplingChoice::Uniform),
    ("solid_angle", LineSamplingChoice::SolidAngle),
];

/// The words of `direction_sampling` and what they mean.
pub const DIRECTION_SAMPLING_CHOICES: &[(&str, DirectionSamplingChoice)] = &[
    ("auto", DirectionSamplingChoice::Auto),
    ("bsdf", DirectionSamplingChoice::Bsdf),
    ("mixture", DirectionSamplingChoice::Mixture),
];

/// The words of `lit_surface_sampling` and what they mean.
pub const LIT_SURFACE_SAMPLING_CHOICES: &[(&str, LitSurfaceSamplingChoice)] = &[
    ("auto", LitSurfaceSamplingChoice::Auto),
    ("off", LitSurfaceSamplingChoice::Off),
    ("on", LitSurfaceSamplingChoice::On),
];

/// The words of `lit_surface_technique` and what they mean.
pub const LIT_SURFACE_TECHNIQUE_CHOICES: &[(&str, LitSurfaceTechniqueChoice)] = &[
    ("auto", LitSurfaceTechniqueChoice::Auto),
    ("continuation", LitSurfaceTechniqueChoice::Continuation),
    ("connection", LitSurfaceTechniqueChoice::Connection),
];

/// The words of `guiding` and what they mean.
pub const GUIDING_CHOICES: &[(&str, GuidingChoice)] = &[
    ("auto", GuidingChoice::Auto),
    ("off", GuidingChoice::Off),
    ("on", GuidingChoice::On),
];

/// The words of `medium_split` and what they mean.
pub const MEDIUM_SPLIT_CHOICES: &[(&str, MediumSplitChoice)] = &[
    ("auto", MediumSplitChoice::Auto),
    ("camera", MediumSplitChoice::Camera),
    ("none", MediumSplitChoice::None),
];

/// The words of `sampler` and what they mean.
pub const SAMPLER_CHOICES: &[(&str, SamplerChoice)] = &[
    ("auto", SamplerChoice::Auto),
    ("independent", SamplerChoice::Independent),
    ("sobol", SamplerChoice::Sobol),
];

/// The words of `lit_sphere_sampling` and what they mean.
pub const LIT_SPHERE_SAMPLING_CHOICES: &[(&str, LitSphereSamplingChoice)] = &[
    ("auto", LitSphereSamplingChoice::Auto),
    ("off", LitSphereSamplingChoice::Off),
    ("on", LitSphereSamplingChoice::On),
];

/// The words of `jitter` and what they mean.
pub const JITTER_CHOICES: &[(&str, JitterChoice)] = &[
    ("auto", JitterChoice::Auto),
    ("lights", JitterChoice::Lights),
    ("uniform", JitterChoice::Uniform),
];

/// The words of `emitter_equiangular` and what they mean.
pub const EMITTER_EQUIANGULAR_CHOICES: &[(&str, EmitterEquiangularChoice)] = &[
    ("auto", EmitterEquiangularChoice::Auto),
    ("on", EmitterEquiangularChoice::On),
    ("off", EmitterEquiangularChoice::Off),
];

/// The words of `collision_sampling` and what they mean.
pub const COLLISION_SAMPLING_CHOICES: &[(&str, CollisionSamplingChoice)] = &[
    ("auto", CollisionSamplingChoice::Auto),
    ("free_flight", CollisionSamplingChoice::FreeFlight),
    ("mixture", CollisionSamplingChoice::Mixture),
];

/// The words of `equiangular_phase` and what they mean.
pub const EQUIANGULAR_PHASE_CHOICES: &[(&str, EquiangularPhaseChoice)] = &[
    ("auto", EquiangularPhaseChoice::Auto),
    ("on", EquiangularPhaseChoice::On),
    ("off", EquiangularPhaseChoice::Off),
];

/// Whether a segment through a scattering medium takes the lights' next-event estimate at
/// the surface beyond it before free flight's choice between its collision and that
/// surface (integrator::path, `lights_before_choice`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightsBeyondChoice {
    /// On (where the medium's transmittance has a closed form).
    Auto,
    /// The estimate taken with weight T, the segment's transmittance, whichever branch
    /// the choice then takes; the surface event skips it if reached.
    On,
    /// Only the surface event takes it, when free flight reaches the surface (v0.1).
    Off,
}

/// The words of `lights_beyond` and what they mean.
pub const LIGHTS_BEYOND_CHOICES: &[(&str, LightsBeyondChoice)] = &[
    ("auto", LightsBeyondChoice::Auto),
    ("on", LightsBeyondChoice::On),
    ("off", LightsBeyondChoice::Off),
];

/// The words of `equiangular_falloff` and what they mean.
pub const EQUIANGULAR_FALLOFF_CHOICES: &[(&str, EquiangularFalloffChoice)] = &[
    ("auto", EquiangularFalloffChoice::Auto),
    ("on", EquiangularFalloffChoice::On),
    ("off", EquiangularFalloffChoice::Off),
];

/// One of `options` by name, for command-line flags that override [render] keys; the error
/// lists the words that would be right.
pub fn pick<T: Copy>(flag: &str, value: &str, options: &[(&str, T)]) -> Result<T, String> {
    options
        .iter()
        .find(|(n, _)| *n == value)
        .map(|(_, t)| *t)
        .ok_or_else(|| {
            let names: Vec<String> = options.iter().map(|(n, _)| format!("\"{n}\"")).collect();
            format!("{flag} `{value}` is not one of {}", names.join(", "))
        })
}

/// `[render]`.
#[derive(Clone, Debug)]
pub struct RenderDesc {
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub max_depth: u32,
    pub integrator: IntegratorKind,
    pub seed: u64,
    pub transmittance: TransmittanceChoice,
    /// metres
    pub march_step: f64,
    pub medium_sampling: MediumSamplingChoice,
    pub line_sampling: LineSamplingChoice,
    pub direction_sampling: DirectionSamplingChoice,
    pub lit_surface_sampling: LitSurfaceSamplingChoice,
    pub lit_surface_technique: LitSurfaceTechniqueChoice,
    pub guiding: GuidingChoice,
    pub medium_split: MediumSplitChoice,
    pub emitter_equiangular: EmitterEquiangularChoice,
    pub equiangular_phase: EquiangularPhaseChoice,
    pub equiangular_falloff: EquiangularFalloffChoice,
    pub lights_beyond: LightsBeyondChoice,
    pub collision_sampling: CollisionSamplingChoice,
    pub sampler: SamplerChoice,
    pub jitter: JitterChoice,
    pub lit_sphere_sampling: LitSphereSamplingChoice,
    /// The shadow rays' Russian roulette (integrator::path): a light sample whose
    /// contribution, unoccluded, is below this fraction of the largest one its sample has
    /// added is traced with probability in proportion; 0 traces every shadow ray. None:
    /// "auto" ([`SHADOW_ROULETTE`] where a medium scatters, 0 elsewhere; crate::plan).
    pub shadow_roulette: Option<f64>,
    /// The contributions the film keeps (`render --only`; not a scene-file key): None keeps
    /// them all.
    pub only: Option<Only>,
}

/// Where a contribution's light comes from, for [`Only`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LightSource {
    /// A light, by its index in the scene's lights: the [[light]] tables from 0 in file
    /// order, then the imported glTF lights (`--only` and the messages number them from 1).
    Light(usize),
    /// The environment's radiance.
    Environment,
    /// An emitting surface.
    Emission,
}

/// The part of the light a render keeps (`render --only`): by the number of scattering
/// events between the source and the camera (its order: a surface reflection or a collision
/// in the medium each count one, the collision that scatters a light's in-scattering
/// included; 0 is the environment or an emitting surface seen directly), and by its source.
/// Every path is traced and every estimate made as without it, with the same random
/// numbers, so the parts of a render add up to the render; only the kept ones reach the
/// film.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Only {
    /// The orders kept; empty: every order.
    pub orders: Vec<u32>,
    /// The lights kept, by their index in the scene's list (from 0; `--only` numbers them
    /// from 1, as `verity validate`'s rows and `render -v` do); with `environment` and
    /// `emission` empty and false: every source.
    pub lights: Vec<usize>,
    pub environment: bool,
    pub emission: bool,
}

/// What `--only` takes, for messages.
pub const ONLY_TERMS: &str = "order=N (scattering events between the source and the camera), light=N (the scene's light N: its [[light]] tables from 1 in file order, then the imported glTF lights, as `verity validate` and `render -v` number them), environment or emission, joined by commas";

impl Only {
    /// `order=1,light=1`, ...: terms of one kind are alternatives, of two kinds both must
    /// hold. Lights are numbered from 1.
    pub fn parse(text: &str) -> Result<Only, String> {
        let mut only = Only::default();
        for term in text.split(',').map(str::trim) {
            let number = |v: &str, least: u32| {
                v.parse::<u32>().map_err(|_| {
                    format!("--only `{term}`: `{v}` is not a whole number of {least} or more")
                })
            };
            match term.split_once('=').map(|(k, v)| (k.trim(), v.trim())) {
                Some(("order", v)) => only.orders.push(number(v, 0)?),
                Some(("light", v)) => match number(v, 1)? {
                    0 => {
                        return Err(format!(
                            "--only `{term}`: lights are numbered from 1 (the first [[light]] table is light=1, as in `verity validate`'s rows)"
                        ));
                    }
                    n => only.lights.push(n as usize - 1),
                },
                None if term == "environment" => only.environment = true,
                None if term == "emission" => only.emission = true,
                _ => return Err(format!("--only `{term}` is not a term: {ONLY_TERMS}")),
            }
        }
        only.orders.sort_unstable();
        only.orders.dedup();
        only.lights.sort_unstable();
        only.lights.dedup();
        Ok(only)
    }

    /// Whether a contribution of this order from this source is kept.
    #[inline]
    pub fn keeps(&self, order: u32, source: LightSource) -> bool {
        let any_source = self.lights.is_empty() && !self.environment && !self.emission;
        (self.orders.is_empty() || self.orders.contains(&order))
            && (any_source
                || match source {
                    LightSource::Light(i) => self.lights.contains(&i),
                    LightSource::Environment => self.environment,
                    LightSource::Emission => self.emission,
                })
    }

    /// The terms in one canonical order (`order=0,order=2,light=1,emission`), for the
    /// settings' fingerprint and the messages.
    pub fn word(&self) -> String {
        let mut terms: Vec<String> = self.orders.iter().map(|o| format!("order={o}")).collect();
        terms.extend(self.lights.iter().map(|l| format!("light={}", l + 1)));
        if self.environment {
            terms.push("environment".into());
        }
        if self.emission {
            terms.push("emission".into());
        }
        terms.join(",")
    }
}

impl RenderDesc {
    /// The sampler `sampler` asks for ("auto": Sobol').
    pub fn sampler(&self) -> crate::math::rng::Sampler {
        use crate::math::rng::Sampler;
        match self.sampler {
            SamplerChoice::Independent => Sampler::Independent,
            SamplerChoice::Auto | SamplerChoice::Sobol => Sampler::Sobol,
        }
    }
}

impl Default for RenderDesc {
    fn default() -> Self {
        RenderDesc {
            width: 320,
            height: 240,
            spp: 64,
            max_depth: 8,
            integrator: IntegratorKind::Path,
            seed: 0,
            transmittance: TransmittanceChoice::Auto,
            march_step: 0.05,
            medium_sampling: MediumSamplingChoice::Auto,
            line_sampling: LineSamplingChoice::Auto,
            direction_sampling: DirectionSamplingChoice::Auto,
            lit_surface_sampling: LitSurfaceSamplingChoice::Auto,
            lit_surface_technique: LitSurfaceTechniqueChoice::Auto,
            guiding: GuidingChoice::Auto,
            medium_split: MediumSplitChoice::Auto,
            emitter_equiangular: EmitterEquiangularChoice::Auto,
            equiangular_phase: EquiangularPhaseChoice::Auto,
            equiangular_falloff: EquiangularFalloffChoice::Auto,
            lights_beyond: LightsBeyondChoice::Auto,
            collision_sampling: CollisionSamplingChoice::Auto,
            sampler: SamplerChoice::Auto,
            jitter: JitterChoice::Auto,
            lit_sphere_sampling: LitSphereSamplingChoice::Auto,
            shadow_roulette: None,
            only: None,
        }
    }
}

/// `shadow_roulette = "auto"` where a medium scatters. Measured (docs/PERFORMANCE.md, time
/// to the same RMSE against none, two runs): 1.08x and 1.07x on spot.toml, 1.16x and 1.13x
/// on the showcase, 1.05x and 0.98x on three_lights_fog; on surfaces alone (shadow rays
/// there cost no transmittance) 0.98x, so "auto" leaves it off without a scattering medium.
/// 0.1, 0.2 and 0.5 lost on three_lights_fog.
pub const SHADOW_ROULETTE: f64 = 0.05;

/// What `shadow_roulette` takes, for messages.
const SHADOW_ROULETTE_RANGE: &str = "\"auto\" or a fraction in [0, 1) (0: every shadow ray traced)";

/// Whether x is a valid `shadow_roulette`: a fraction in [0, 1).
pub fn shadow_roulette_ok(x: f64) -> bool {
    (0.0..1.0).contains(&x)
}

/// A `shadow_roulette` written as a word (a flag's, a bench configuration's): "auto"
/// (None) or a fraction in [0, 1).
pub fn shadow_roulette_word(v: &str) -> Result<Option<f64>, String> {
    if v == "auto" {
        return Ok(None);
    }
    match v.parse::<f64>() {
        Ok(x) if shadow_roulette_ok(x) => Ok(Some(x)),
        _ => Err(format!("{v:?}: expected {SHADOW_ROULETTE_RANGE}")),
    }
}

const RENDER_KEYS: &[&str] = &[
    "width",
    "height",
    "spp",
    "max_depth",
    "integrator",
    "seed",
    "transmittance",
    "march_step",
    "medium_sampling",
    "line_sampling",
    "direction_sampling",
    "lit_surface_sampling",
    "lit_surface_technique",
    "guiding",
    "medium_split",
    "emitter_equiangular",
    "equiangular_phase",
    "equiangular_falloff",
    "lights_beyond",
    "collision_sampling",
    "sampler",
    "jitter",
    "lit_sphere_sampling",
    "shadow_roulette",
];

pub(super) fn read_render(mut t: Table) -> Result<RenderDesc, SceneError> {
    let d = RenderDesc::default();
    let r = RenderDesc {
        width: t.integer_in("width", d.width.into(), 1, 16384)? as u32,
        height: t.integer_in("height", d.height.into(), 1, 16384)? as u32,
        spp: t.integer_in("spp", d.spp.into(), 1, 1 << 24)? as u32,
        max_depth: t.integer_in("max_depth", d.max_depth.into(), 1, 1024)? as u32,
        integrator: t.choice(
            "integrator",
            d.integrator,
            &[
                ("path", IntegratorKind::Path),
                ("raster", IntegratorKind::Raster),
            ],
        )?,
        seed: t.integer_in("seed", 0, 0, i64::MAX as u64)?,
        transmittance: t.choice("transmittance", d.transmittance, TRANSMITTANCE_CHOICES)?,
        march_step: t.number_in("march_step", d.march_step, |x| x > 0.0, "a step > 0 metres")?,
        medium_sampling: t.choice(
            "medium_sampling",
            d.medium_sampling,
            MEDIUM_SAMPLING_CHOICES,
        )?,
        line_sampling: t.choice("line_sampling", d.line_sampling, LINE_SAMPLING_CHOICES)?,
        direction_sampling: t.choice(
            "direction_sampling",
            d.direction_sampling,
            DIRECTION_SAMPLING_CHOICES,
        )?,
        lit_surface_sampling: t.choice(
            "lit_surface_sampling",
            d.lit_surface_sampling,
            LIT_SURFACE_SAMPLING_CHOICES,
        )?,
        lit_surface_technique: t.choice(
            "lit_surface_technique",
            d.lit_surface_technique,
            LIT_SURFACE_TECHNIQUE_CHOICES,
        )?,
        guiding: t.choice("guiding", d.guiding, GUIDING_CHOICES)?,
        medium_split: t.choice("medium_split", d.medium_split, MEDIUM_SPLIT_CHOICES)?,
        emitter_equiangular: t.choice(
            "emitter_equiangular",
            d.emitter_equiangular,
            EMITTER_EQUIANGULAR_CHOICES,
        )?,
        equiangular_phase: t.choice(
            "equiangular_phase",
            d.equiangular_phase,
            EQUIANGULAR_PHASE_CHOICES,
        )?,
        equiangular_falloff: t.choice(
            "equiangular_falloff",
            d.equiangular_falloff,
            EQUIANGULAR_FALLOFF_CHOICES,
        )?,
        lights_beyond: t.choice("lights_beyond", d.lights_beyond, LIGHTS_BEYOND_CHOICES)?,
        collision_sampling: t.choice(
            "collision_sampling",
            d.collision_sampling,
            COLLISION_SAMPLING_CHOICES,
        )?,
        sampler: t.choice("sampler", d.sampler, SAMPLER_CHOICES)?,
        jitter: t.choice("jitter", d.jitter, JITTER_CHOICES)?,
        lit_sphere_sampling: t.choice(
            "lit_sphere_sampling",
            d.lit_sphere_sampling,
            LIT_SPHERE_SAMPLING_CHOICES,
        )?,
        shadow_roulette: if t.is_string("shadow_roulette") {
            match t.string("shadow_roulette")? {
                Some(word) if word.value != "auto" => {
                    return Err(t.key_error(
                        word.offset,
                        "shadow_roulette",
                        format!("{:?}: expected {SHADOW_ROULETTE_RANGE}", word.value),
                    ));
                }
                _ => None,
            }
        } else if t.has("shadow_roulette") {
            Some(t.number_in(
                "shadow_roulette",
                0.0,
                shadow_roulette_ok,
                SHADOW_ROULETTE_RANGE,
            )?)
        } else {
            d.shadow_roulette
        },
        only: None,
    };
    t.finish(RENDER_KEYS)?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::{LightSource, Only};

    #[test]
    fn only_keeps_either_term_of_a_kind_and_both_kinds() {
        // Lights are numbered from 1: light=2 is the scene's second, index 1.
        let o = Only::parse(" order=2, light=2,order=0,light=2").unwrap();
        assert_eq!(o.word(), "order=0,order=2,light=2");
        assert!(o.keeps(0, LightSource::Light(1)) && o.keeps(2, LightSource::Light(1)));
        assert!(!o.keeps(1, LightSource::Light(1)), "order 1 is not kept");
        assert!(!o.keeps(2, LightSource::Light(0)), "light 1 is not kept");
        assert!(!o.keeps(2, LightSource::Environment) && !o.keeps(2, LightSource::Emission));
        let sources = Only::parse("environment,emission").unwrap();
        assert!(
            sources.keeps(7, LightSource::Environment) && sources.keeps(0, LightSource::Emission)
        );
        assert!(!sources.keeps(1, LightSource::Light(0)));
        let orders = Only::parse("order=1").unwrap();
        assert!(
            orders.keeps(1, LightSource::Light(5)) && orders.keeps(1, LightSource::Environment)
        );
        assert!(!orders.keeps(2, LightSource::Emission));
        for bad in [
            "",
            "order",
            "order=",
            "order=1.5",
            "light=-2",
            "lights=1",
            "order=1,,light=1",
            "light=0",
        ] {
            assert!(Only::parse(bad).is_err(), "{bad:?} was accepted");
        }
    }
}
