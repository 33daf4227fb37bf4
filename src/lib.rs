//! verity: a CPU path-traced reference renderer for fog and lights, with the rasterizer's
//! analytic model evaluated on the same scene and camera.
//!
//! The flow (see ARCHITECTURE.md): `scene` reads and validates a TOML file into a [`Scene`];
//! `render` drives an integrator over the film; `image` writes EXR and PNG.

#![forbid(unsafe_code)]
#![warn(missing_debug_implementations)]
#![allow(missing_debug_implementations)]

pub mod camera;
pub mod film;
pub mod geometry;
pub mod integrator;
pub mod light;
pub mod material;
pub mod math;
pub mod render;
pub mod scene;

pub use scene::{Scene, SceneDesc, SceneError};
