//! Spot light with the Frostbite / glTF falloff.
//!
//! | key | type | unit | default | range |
//! |---|---|---|---|---|
//! | `position` | [x, y, z] | m | required | finite |
//! | `direction` | [x, y, z] | - | required | non-zero; normalised |
//! | `inner_angle` | number | degrees | 15 | 0 <= inner <= outer |
//! | `outer_angle` | number | degrees | 25 | <= 90 |
//! | `intensity` | colour | W/sr | required | >= 0 (peak) |
//! | `range` | number | m | none | > 0; v2: times clamp(1 - (d / range)^4, 0, 1) |
//!
//! ```toml
//! [[light]]
//! kind = "spot"
//! position = [0.0, 4.0, 0.0]
//! direction = [0.0, -1.0, 0.0]
//! inner_angle = 15.0
//! outer_angle = 25.0
//! intensity = 50.0
//! ```
//!
//! Intensity towards a direction at angle s from the axis: I * t^2 with
//! t = clamp((cos s - cos o) / (cos i - cos o), 0, 1). References disagree here (pbrt
//! smoothsteps in cos, Mitsuba ramps linearly in angle); verity squares a linear ramp in
//! cos, as glTF's KHR_lights_punctual and Frostbite do, everywhere. inner == outer is a hard
//! edge: full intensity for cos s >= cos o, zero outside.

use glam::Vec3;

use crate::medium::profiled::Cone;

use super::{LightSample, range_window};

#[derive(Clone, Debug)]
pub struct SpotLight {
    pub position: Vec3,
    /// Unit axis.
    pub direction: Vec3,
    pub cos_inner: f32,
    pub cos_outer: f32,
    /// Peak W/sr.
    pub intensity: Vec3,
    /// metres; None = no limit
    pub range: Option<f32>,
}

/// The Frostbite / glTF falloff t^2 for a direction with cosine `cos_s` to the axis.
#[inline]
pub fn spot_falloff(cos_s: f32, cos_inner: f32, cos_outer: f32) -> f32 {
    if cos_inner <= cos_outer {
        // Hard edge (inner == outer).
        return if cos_s >= cos_outer { 1.0 } else { 0.0 };
    }
    let t = ((cos_s - cos_outer) / (cos_inner - cos_outer)).clamp(0.0, 1.0);
    t * t
}

impl SpotLight {
    #[inline]
    pub fn sample(&self, p: Vec3) -> Option<LightSample> {
        let v = self.position - p;
        let d2 = v.length_squared();
        if !(d2 > 0.0) {
            return None;
        }
        let dist = d2.sqrt();
        let wi = v / dist;
        let falloff = spot_falloff(-wi.dot(self.direction), self.cos_inner, self.cos_outer)
            * range_window(dist, self.range);
        if falloff <= 0.0 {
            return None;
        }
        Some(LightSample {
            wi,
            dist,
            p: self.position,
            li: self.intensity * (falloff / d2),
        })
    }

    /// The light's falloff and range window, for the equiangular samples that follow them
    /// (medium::profiled).
    pub fn cone(&self) -> Cone {
        Cone {
            axis: self.direction.as_dvec3(),
            cos_inner: f64::from(self.cos_inner),
            cos_outer: f64::from(self.cos_outer),
            range: self.range,
        }
    }

    /// The falloff towards world point q (1 on the axis inside the inner cone).
    #[inline]
    pub fn falloff_towards(&self, q: Vec3) -> f32 {
        let w = (q - self.position).normalize_or_zero();
        spot_falloff(w.dot(self.direction), self.cos_inner, self.cos_outer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn falloff_is_the_squared_linear_ramp_in_cos() {
        let (i, o) = (15f32.to_radians().cos(), 25f32.to_radians().cos());
        assert_eq!(spot_falloff(1.0, i, o), 1.0);
        assert_eq!(spot_falloff(i, i, o), 1.0);
        assert_eq!(spot_falloff(o, i, o), 0.0);
        let mid = 0.5 * (i + o);
        assert!((spot_falloff(mid, i, o) - 0.25).abs() < 1e-5);
        assert_eq!(spot_falloff(30f32.to_radians().cos(), i, o), 0.0);
        // Hard edge.
        assert_eq!(spot_falloff(o + 1e-4, o, o), 1.0);
        assert_eq!(spot_falloff(o - 1e-4, o, o), 0.0);
    }
}
