//! verity: a CPU path-traced reference renderer for fog and lights.

pub mod analytic;
pub mod medium;
