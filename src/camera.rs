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

    /// The film position (pixels, as [`Camera::ray`] takes them) whose ray passes through
    /// `p`, or None for a point not in front of the eye.
    pub fn film_position(&self, p: DVec3, width: u32, height: u32) -> Option<glam::DVec2> {
        let (ndc_x, ndc_y) = match self {
            Camera::LookAt { eye, f, r, u } => {
                let v = p - *eye;
                let z = v.dot(*f);
                if !(z > 0.0) {
                    return None;
                }
                (
                    v.dot(*r) / (r.length_squared() * z),
                    v.dot(*u) / (u.length_squared() * z),
                )
            }
            Camera::Matrices {
                world_from_clip, ..
            } => {
                let c = world_from_clip.inverse() * p.extend(1.0);
                if !(c.w > 0.0) {
                    return None;
                }
                (c.x / c.w, c.y / c.w)
            }
        };
        let q = glam::DVec2::new(
            (ndc_x + 1.0) * 0.5 * f64::from(width),
            (1.0 - ndc_y) * 0.5 * f64::from(height),
        );
        q.is_finite().then_some(q)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn film_position_is_the_inverse_of_ray() {
        let look = CameraDesc::LookAt {
            eye: DVec3::new(0.3, 1.6, 7.5),
            target: DVec3::new(-0.2, 1.2, 0.0),
            up: DVec3::Y,
            fov_y: 55.0,
        };
        // A right-handed view from (1, 2, 5) towards the origin, and OpenGL's perspective
        // (fov_y 0.8 rad, aspect 1.5, near 0.1, far 100), written out.
        let eye = DVec3::new(1.0, 2.0, 5.0);
        let f = (-eye).normalize();
        let r = f.cross(DVec3::Y).normalize();
        let u = r.cross(f);
        let view = DMat4::from_cols(
            r.extend(0.0),
            u.extend(0.0),
            (-f).extend(0.0),
            eye.extend(1.0),
        )
        .inverse();
        let (t, a, n, fa) = (1.0 / 0.4f64.tan(), 1.5, 0.1, 100.0);
        let projection = DMat4::from_cols(
            DVec4::new(t / a, 0.0, 0.0, 0.0),
            DVec4::new(0.0, t, 0.0, 0.0),
            DVec4::new(0.0, 0.0, (fa + n) / (n - fa), -1.0),
            DVec4::new(0.0, 0.0, 2.0 * fa * n / (n - fa), 0.0),
        );
        let matrices = CameraDesc::Matrices { view, projection };
        for desc in [look, matrices] {
            let cam = Camera::new(&desc, 96, 64);
            for (px, py) in [(0.0, 0.0), (41.3, 34.7), (95.9, 63.9), (-3.0, 70.0)] {
                let ray = cam.ray(px, py, 96, 64);
                let p = ray.o.as_dvec3() + ray.d.as_dvec3() * 4.7;
                let q = cam.film_position(p, 96, 64).expect("in front");
                assert!(
                    (q.x - px).abs() < 1e-4 && (q.y - py).abs() < 1e-4,
                    "{desc:?}: ({px}, {py}) came back as {q}"
                );
            }
            // Behind the eye: no film position.
            let ray = cam.ray(40.0, 30.0, 96, 64);
            let behind = ray.o.as_dvec3() - ray.d.as_dvec3() * 2.0;
            assert_eq!(cam.film_position(behind, 96, 64), None);
        }
    }
}
