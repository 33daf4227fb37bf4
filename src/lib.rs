//! verity: a CPU path-traced reference renderer for fog and lights, with the rasterizer's
//! analytic model evaluated on the same scene and camera.
//!
//! The flow (see ARCHITECTURE.md): `scene` reads and validates a TOML file into a [`Scene`];
//! `render` drives an integrator over the film; `output` and `image` write EXR and PNG;
//! `compare` measures one image against another.

#![forbid(unsafe_code)]
// `!(x > 0.0)` is how this code says "not positive, or NaN": deliberate, everywhere.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Per-channel loops over [f64; 3] read better indexed.
#![allow(clippy::needless_range_loop)]

pub mod analytic;
pub mod bench;
pub mod camera;
pub mod compare;
pub mod diagnose;
pub mod film;
pub mod geometry;
pub mod image;
pub mod integrator;
pub mod jitter;
pub mod light;
pub mod material;
pub mod math;
pub mod medium;
pub mod merge;
pub mod output;
pub mod plan;
pub mod render;
pub mod replay;
pub mod report;
pub mod scene;
pub mod tev;
pub mod texture;
pub mod validate;

pub use scene::{Scene, SceneDesc, SceneError};
