//! Isotropic point light.
//!
//! | key | type | unit | default | range |
//! |---|---|---|---|---|
//! | `position` | [x, y, z] | m | required | finite |
//! | `intensity` | colour | W/sr | required | >= 0 |
//!
//! ```toml
//! [[light]]
//! kind = "point"
//! position = [0.0, 3.0, 0.0]
//! intensity = [10.0, 10.0, 10.0]
//! ```
//! Irradiance on a surface facing it at distance r: I / r^2.

use glam::Vec3;

use super::LightSample;

#[derive(Clone, Debug)]
pub struct PointLight {
    pub position: Vec3,
    /// W/sr
    pub intensity: Vec3,
}

impl PointLight {
    #[inline]
    pub fn sample(&self, p: Vec3) -> Option<LightSample> {
        let v = self.position - p;
        let d2 = v.length_squared();
        if !(d2 > 0.0) {
            return None;
        }
        let dist = d2.sqrt();
        Some(LightSample {
            wi: v / dist,
            dist,
            p: self.position,
            li: self.intensity / d2,
        })
    }
}
