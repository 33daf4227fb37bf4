//! Rays, surfaces and the acceleration structure. Only `accel.rs` knows obvhs.

pub mod accel;
pub mod ray;
pub mod shapes;

pub use accel::{Accel, BareObvhs, Hit, TracedRay};
pub use ray::{Ray, offset_origin};
pub use shapes::{SphereInstance, Triangle};
