//! The first thing a ray hits, resolved for shading: point, normals turned towards the
//! arriving ray (two-sided shading), material, and a robust way to leave the surface.

use glam::{Vec2, Vec3};

use crate::geometry::{Ray, offset_origin};
use crate::scene::Scene;

/// Whether the material reads a texture, so that its points need texture coordinates.
#[inline]
fn textured(scene: &Scene, material: u32) -> bool {
    scene.materials[material as usize].is_textured()
}

/// A shading point on a surface.
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub p: Vec3,
    /// Rounding error bound of p, per axis.
    pub p_err: Vec3,
    /// Geometric normal, unit, on the side the ray came from.
    pub ng: Vec3,
    /// Shading normal, unit, in the same hemisphere as ng.
    pub ns: Vec3,
    pub material: u32,
    /// Texture coordinates (glTF's TEXCOORD_0 convention); (0, 0) where the material reads
    /// no texture (nothing else reads them, and on a sphere they cost an atan2 and an acos).
    pub uv: Vec2,
    /// The primitive hit: a triangle index, or the number of triangles plus a sphere index.
    pub prim: u32,
    /// Distance from the ray origin.
    pub t: f32,
    /// The origin of rays leaving on the side of `ng` ([`offset_origin`] towards `ng`),
    /// made once: it is the same for every such ray (the lights' shadow rays, the
    /// environment's, the continuation), and only rays into the surface need another.
    o_front: Vec3,
}

impl SurfacePoint {
    /// The closest surface along the ray before t_max, if any.
    #[inline]
    pub fn find(scene: &Scene, ray: &Ray, t_max: f32) -> Option<SurfacePoint> {
        let hit = scene.accel.closest(ray.o, ray.d, t_max)?;
        let n_tris = scene.triangles.len() as u32;
        let (p, p_err, ng, ns, material, uv) = if hit.prim < n_tris {
            let tri = &scene.triangles[hit.prim as usize];
            let (p, err) = tri.point(hit.b1, hit.b2);
            let ng = scene.accel.triangle_normal(hit.prim);
            let ns = tri.shading_normal(hit.b1, hit.b2, ng);
            let uv = if textured(scene, tri.material) {
                tri.uv(hit.b1, hit.b2)
            } else {
                Vec2::ZERO
            };
            (p, err, ng, ns, tri.material, uv)
        } else {
            let s = &scene.spheres[(hit.prim - n_tris) as usize];
            let (p, n, err) = s.surface(ray.o, ray.d, hit.t);
            let uv = if textured(scene, s.material) {
                s.uv(ray.o, ray.d, hit.t)
            } else {
                Vec2::ZERO
            };
            (p, err, n, n, s.material, uv)
        };
        // Two-sided: both normals face the arriving ray.
        let (ng, mut ns) = if ng.dot(ray.d) > 0.0 {
            (-ng, -ns)
        } else {
            (ng, ns)
        };
        if ns.dot(ng) < 0.0 {
            ns = (ns - 2.0 * ns.dot(ng) * ng).normalize_or(ng);
        }
        Some(SurfacePoint {
            p,
            p_err,
            ng,
            ns,
            material,
            uv,
            prim: hit.prim,
            t: hit.t,
            o_front: offset_origin(p, p_err, ng, ng),
        })
    }

    /// The origin for a ray leaving towards w: [`offset_origin`] towards w, which depends on
    /// w only through the side of the surface it points to.
    #[inline]
    pub fn origin_towards(&self, w: Vec3) -> Vec3 {
        if w.dot(self.ng) < 0.0 {
            offset_origin(self.p, self.p_err, self.ng, w)
        } else {
            self.o_front
        }
    }

    /// A ray leaving towards w.
    #[inline]
    pub fn spawn(&self, w: Vec3) -> Ray {
        Ray::new(self.origin_towards(w), w)
    }

    /// True when nothing blocks the segment to point q.
    #[inline]
    pub fn sees_point(&self, scene: &Scene, q: Vec3) -> bool {
        let o = self.origin_towards(q - self.p);
        let v = q - o;
        let dist = v.length();
        if !(dist > 0.0) {
            return true;
        }
        !scene.accel.occluded(o, v / dist, dist * (1.0 - 1e-5))
    }

    /// True when nothing blocks the way to a light sample: its point, or the direction out
    /// to infinity for a light at infinity.
    #[inline]
    pub fn sees_light(&self, scene: &Scene, ls: &crate::light::LightSample) -> bool {
        if ls.dist.is_finite() {
            self.sees_point(scene, ls.p)
        } else {
            self.sees_direction(scene, ls.wi)
        }
    }

    /// True when nothing blocks the direction w out to infinity.
    #[inline]
    pub fn sees_direction(&self, scene: &Scene, w: Vec3) -> bool {
        !scene
            .accel
            .occluded(self.origin_towards(w), w, f32::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec3;

    use super::SurfacePoint;
    use crate::geometry::{Ray, offset_origin};

    #[test]
    fn origin_towards_is_offset_origin_for_every_direction() {
        let d = crate::scene::SceneDesc::parse(
            std::path::Path::new("t.toml"),
            std::path::Path::new("."),
            "[[object]]\nshape = \"sphere\"\ntranslate = [0.3, 1.0, -2.0]\nscale = 0.7\n\
             [[object]]\nshape = \"plane\"\ntranslate = [0.0, -1.0, 0.0]\nscale = 20.0\n",
        )
        .unwrap();
        let s = crate::scene::Scene::build(&d).unwrap();
        let mut rng = crate::math::rng::SampleRng::new(4, 5, 6);
        let mut next = || rng.f32() * 2.0 - 1.0;
        let mut found = 0;
        for _ in 0..2000 {
            let o = Vec3::new(next(), next() + 2.0, next() + 4.0);
            // Towards the sphere, or down to the plane.
            let target = Vec3::new(
                0.3 + next(),
                1.0 + next() - 2.5 * next().abs(),
                -2.0 + next(),
            );
            let dir = (target - o).normalize();
            let Some(sp) = SurfacePoint::find(&s, &Ray::new(o, dir), f32::INFINITY) else {
                continue;
            };
            found += 1;
            let tangent = sp.ng.any_orthonormal_vector();
            for w in [
                sp.ng,
                -sp.ng,
                tangent,
                -dir,
                dir,
                Vec3::new(next(), next(), next()),
            ] {
                let want = offset_origin(sp.p, sp.p_err, sp.ng, w);
                let got = sp.origin_towards(w);
                assert_eq!(
                    got.to_array().map(f32::to_bits),
                    want.to_array().map(f32::to_bits)
                );
            }
        }
        assert!(found > 500, "{found} hits");
    }
}
