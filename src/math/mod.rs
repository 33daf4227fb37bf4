//! Small numeric pieces shared by everything: counter-based random numbers, warps with their
//! pdfs, orthonormal frames, and `atan2` and `asinh` at half the standard library's cost.

pub mod elementary;
pub mod frame;
pub mod rng;
pub mod sampling;
