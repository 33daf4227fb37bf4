//! Small numeric pieces shared by everything: counter-based random numbers, warps with their
//! pdfs, and orthonormal frames.

pub mod elementary;
pub mod frame;
pub mod rng;
pub mod sampling;
