//! Closed forms shared by the raster model, the path tracer's exact shortcuts and the tests.
pub mod fog;
pub mod light;
