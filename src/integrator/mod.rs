//! Integrators: per sample, radiance (and first-hit AOVs) as a pure function of
//! (scene, plan, pixel, sample index).

pub mod direction;
pub mod footprint;
pub mod guide;
pub mod path;
pub mod raster;
pub mod surface;

pub use surface::SurfacePoint;
