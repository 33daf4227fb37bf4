//! The camera, exactly glm::lookAt + glm::perspective, or the rasterizer's own matrices.
//!
//! | key | type | unit | default |
//! |---|---|---|---|
//! | `eye` | [x, y, z] | m | [0, 2, 8] |
//! | `target` | [x, y, z] | m | [0, 0.5, 0] |
//! | `up` | [x, y, z] | - | [0, 1, 0] |
//! | `fov_y` | number | degrees | 45 (vertical) |
//! | `view`, `projection` | 16 numbers each | column-major | instead of the four above |
//!
//! Pixel (x, y), y = 0 the top row; a sample at (x + u, y + v) maps to
//! ndc = (2(x+u)/W - 1, 1 - 2(y+v)/H). The ray starts at the eye (no near plane).

use glam::{DMat4, DVec3, DVec4};

use crate::geometry::Ray;
use crate::scene::desc::CameraDesc;

#[derive(Clone, Debug)]
pub enum Camera {
    /// Eye, forward f, right r * tan(fov/2) * aspect, up u' * tan(fov/2).
    LookAt {
        eye: DVec3,
        f: DVec3,
        r: DVec3,
        u: DVec3,
    },
    /// The eye and inverse(projection * view).
    Matrices { eye: DVec3, world_from_clip: DMat4 },
}

impl Camera {
    /// The camera of a description for an image of width x height.
    pub fn new(desc: &CameraDesc, width: u32, height: u32) -> Camera {
        let aspect = f64::from(width) / f64::from(height);
        match desc {
            CameraDesc::LookAt {
                eye,
                target,
                up,
                fov_y,
            } => {
                let f = (*target - *eye).normalize();
                let r = f.cross(*up).normalize();
                let u = r.cross(f);
                let th = (fov_y.to_radians() * 0.5).tan();
                Camera::LookAt {
                    eye: *eye,
                    f,
                    r: r * th * aspect,
                    u: u * th,
                }
            }
            CameraDesc::Matrices { view, projection } => {
                let eye = view.inverse().transform_point3(DVec3::ZERO);
                Camera::Matrices {
                    eye,
                    world_from_clip: (*projection * *view).inverse(),
                }
            }
        }
    }

    /// The eye, metres.
    pub fn eye(&self) -> DVec3 {
        match self {
            Camera::LookAt { eye, .. } | Camera::Matrices { eye, .. } => *eye,
        }
    }

    /// The ray through film position (px, py) in pixels (x right, y down from the top-left).
    #[inline]
    pub fn ray(&self, px: f64, py: f64, width: u32, height: u32) -> Ray {
        let ndc_x = 2.0 * px / f64::from(width) - 1.0;
        let ndc_y = 1.0 - 2.0 * py / f64::from(height);
        let (eye, d) = match self {
            Camera::LookAt { eye, f, r, u } => (*eye, (*f + *r * ndc_x + *u * ndc_y).normalize()),
            Camera::Matrices {
                eye,
                world_from_clip,
            } => {
                let p = *world_from_clip * DVec4::new(ndc_x, ndc_y, 0.0, 1.0);
                let p = p.truncate() / p.w;
                (*eye, (p - *eye).normalize())
            }
        };
        Ray::new(eye.as_vec3(), d.as_vec3())
    }
}
