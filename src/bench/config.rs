//! The configurations a scene is benchmarked under: named values for the `[render]`
//! estimator keys (the key table of [`crate::bench`]).

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;

use crate::SceneDesc;
use crate::scene::desc::{
    COLLISION_SAMPLING_CHOICES, DIRECTION_SAMPLING_CHOICES, EMITTER_EQUIANGULAR_CHOICES,
    EQUIANGULAR_FALLOFF_CHOICES, EQUIANGULAR_PHASE_CHOICES, GUIDING_CHOICES, JITTER_CHOICES,
    LIGHTS_BEYOND_CHOICES, LINE_SAMPLING_CHOICES, LIT_SPHERE_SAMPLING_CHOICES,
    LIT_SURFACE_SAMPLING_CHOICES, LIT_SURFACE_TECHNIQUE_CHOICES, MEDIUM_SAMPLING_CHOICES,
    MEDIUM_SPLIT_CHOICES, RenderDesc, SAMPLER_CHOICES, TRANSMITTANCE_CHOICES, shadow_roulette_word,
};

/// The default baseline: what pbrt-v4's and Mitsuba 3's volumetric path tracers do.
pub const DEFAULT_BASELINE: &str = "free_flight+delta_tracking";

/// A named set of values for the `[render]` estimator keys.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BenchConfig {
    pub name: String,
    /// (key, value) as written in a scene file.
    pub keys: Vec<(String, String)>,
}

impl BenchConfig {
    /// A configuration from `(key, value)` pairs (checked by [`BenchConfig::apply`]).
    pub fn new(name: &str, keys: &[(&str, &str)]) -> BenchConfig {
        BenchConfig {
            name: name.into(),
            keys: keys
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        }
    }

    /// Parses `NAME:KEY=VALUE,KEY=VALUE` (`NAME:` alone keeps every key "auto").
    pub fn parse(s: &str) -> Result<BenchConfig> {
        let (name, rest) = s
            .split_once(':')
            .ok_or_else(|| anyhow!("--config {s:?}: expected NAME:KEY=VALUE,..."))?;
        if name.is_empty() {
            bail!("--config {s:?}: the name before ':' is empty");
        }
        let mut keys = Vec::new();
        for kv in rest.split(',').filter(|kv| !kv.trim().is_empty()) {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| anyhow!("--config {s:?}: {kv:?} is not KEY=VALUE"))?;
            keys.push((k.trim().to_string(), v.trim().to_string()));
        }
        let c = BenchConfig {
            name: name.into(),
            keys,
        };
        c.apply(&mut RenderDesc::default())
            .with_context(|| format!("--config {s:?}"))?;
        Ok(c)
    }

    /// Sets the keys on a scene's `[render]`.
    pub fn apply(&self, r: &mut RenderDesc) -> Result<()> {
        fn pick<T: Copy>(key: &str, v: &str, options: &[(&str, T)]) -> Result<T> {
            options
                .iter()
                .find(|(n, _)| *n == v)
                .map(|(_, t)| *t)
                .ok_or_else(|| {
                    let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
                    anyhow!("{key} = {v:?}: expected one of {}", names.join(", "))
                })
        }
        for (k, v) in &self.keys {
            match k.as_str() {
                "transmittance" => r.transmittance = pick(k, v, TRANSMITTANCE_CHOICES)?,
                "medium_sampling" => r.medium_sampling = pick(k, v, MEDIUM_SAMPLING_CHOICES)?,
                "line_sampling" => r.line_sampling = pick(k, v, LINE_SAMPLING_CHOICES)?,
                "direction_sampling" => {
                    r.direction_sampling = pick(k, v, DIRECTION_SAMPLING_CHOICES)?
                }
                "lit_surface_sampling" => {
                    r.lit_surface_sampling = pick(k, v, LIT_SURFACE_SAMPLING_CHOICES)?
                }
                "lit_surface_technique" => {
                    r.lit_surface_technique = pick(k, v, LIT_SURFACE_TECHNIQUE_CHOICES)?
                }
                "guiding" => r.guiding = pick(k, v, GUIDING_CHOICES)?,
                "medium_split" => r.medium_split = pick(k, v, MEDIUM_SPLIT_CHOICES)?,
                "emitter_equiangular" => {
                    r.emitter_equiangular = pick(k, v, EMITTER_EQUIANGULAR_CHOICES)?
                }
                "equiangular_phase" => r.equiangular_phase = pick(k, v, EQUIANGULAR_PHASE_CHOICES)?,
                "lights_beyond" => r.lights_beyond = pick(k, v, LIGHTS_BEYOND_CHOICES)?,
                "equiangular_falloff" => {
                    r.equiangular_falloff = pick(k, v, EQUIANGULAR_FALLOFF_CHOICES)?
                }
                "collision_sampling" => {
                    r.collision_sampling = pick(k, v, COLLISION_SAMPLING_CHOICES)?
                }
                "sampler" => r.sampler = pick(k, v, SAMPLER_CHOICES)?,
                "jitter" => r.jitter = pick(k, v, JITTER_CHOICES)?,
                "lit_sphere_sampling" => {
                    r.lit_sphere_sampling = pick(k, v, LIT_SPHERE_SAMPLING_CHOICES)?
                }
                "shadow_roulette" => {
                    r.shadow_roulette =
                        shadow_roulette_word(v).map_err(|e| anyhow!("shadow_roulette = {e}"))?
                }
                "march_step" => {
                    let step: f64 = v
                        .parse()
                        .map_err(|_| anyhow!("march_step = {v:?}: expected metres"))?;
                    if !(step > 0.0 && step.is_finite()) {
                        bail!("march_step = {v}: expected a step > 0 metres");
                    }
                    r.march_step = step;
                }
                other => bail!(
                    "unknown key {other:?}: expected transmittance, medium_sampling, line_sampling, direction_sampling, lit_surface_sampling, lit_surface_technique, guiding, medium_split, emitter_equiangular, equiangular_phase, equiangular_falloff, lights_beyond, collision_sampling, sampler, jitter, lit_sphere_sampling, shadow_roulette or march_step"
                ),
            }
        }
        Ok(())
    }

    /// `key=value,...`, or `all auto`.
    pub fn describe(&self) -> String {
        if self.keys.is_empty() {
            return "all auto".into();
        }
        let kv: Vec<String> = self.keys.iter().map(|(k, v)| format!("{k}={v}")).collect();
        kv.join(",")
    }
}

/// The configurations worth comparing on a scene: auto, the free-flight baselines, each
/// distance sampler, the emitters' equiangular samples on and off when something emits in
/// a medium, and both line samplers when there is a line light.
pub fn default_configs(desc: &SceneDesc) -> Vec<BenchConfig> {
    let mut c = vec![BenchConfig::new("auto", &[])];
    if let Some(m) = desc.medium.as_ref().filter(|m| m.density > 0.0) {
        let closed = m.noise.as_ref().is_none_or(|n| n.amplitude == 0.0);
        let t = if closed { "analytic" } else { "ratio_tracking" };
        c.push(BenchConfig::new(
            DEFAULT_BASELINE,
            &[
                ("medium_sampling", "free_flight"),
                ("transmittance", "delta_tracking"),
            ],
        ));
        for s in ["free_flight", "equiangular", "mis"] {
            c.push(BenchConfig::new(
                &format!("{s}+{t}"),
                &[("medium_sampling", s), ("transmittance", t)],
            ));
        }
        let emits = desc
            .materials
            .iter()
            .any(|m| m.emission.max_element() > 0.0)
            || desc
                .imports
                .iter()
                .any(|i| i.data.materials.iter().any(|m| m.emits()));
        if emits {
            for on in ["on", "off"] {
                c.push(BenchConfig::new(
                    &format!("emitter_equiangular_{on}"),
                    &[("emitter_equiangular", on)],
                ));
            }
        }
        if !closed {
            c.push(BenchConfig::new(
                "mis+delta_tracking",
                &[
                    ("medium_sampling", "mis"),
                    ("transmittance", "delta_tracking"),
                ],
            ));
        }
    }
    if desc
        .lights
        .iter()
        .any(|l| matches!(l, crate::scene::desc::LightDesc::Line { .. }))
    {
        for s in ["uniform", "solid_angle"] {
            c.push(BenchConfig::new(
                &format!("line_{s}"),
                &[("line_sampling", s)],
            ));
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::desc::{MediumSamplingChoice, TransmittanceChoice};

    #[test]
    fn configs_parse_and_refuse_bad_keys() {
        let c =
            BenchConfig::parse("eq:medium_sampling=equiangular,transmittance=analytic").unwrap();
        assert_eq!(c.name, "eq");
        let mut r = RenderDesc::default();
        c.apply(&mut r).unwrap();
        assert_eq!(r.medium_sampling, MediumSamplingChoice::Equiangular);
        assert_eq!(r.transmittance, TransmittanceChoice::Analytic);
        assert!(BenchConfig::parse("auto:").unwrap().keys.is_empty());
        assert!(BenchConfig::parse("x:transmitance=analytic").is_err());
        assert!(BenchConfig::parse("x:transmittance=fast").is_err());
        assert!(BenchConfig::parse("x:march_step=-1").is_err());
        assert!(BenchConfig::parse("no_colon").is_err());
        let e = BenchConfig::parse("e:emitter_equiangular=off").unwrap();
        e.apply(&mut r).unwrap();
        assert_eq!(
            r.emitter_equiangular,
            crate::scene::desc::EmitterEquiangularChoice::Off
        );
        assert!(BenchConfig::parse("e:emitter_equiangular=mis").is_err());
        assert!(BenchConfig::parse(":transmittance=analytic").is_err());
    }
}
