//! verity: a CPU path-traced reference renderer for fog and lights.

pub mod compare;
pub mod image;
