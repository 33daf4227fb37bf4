//! The acceleration structure: an obvhs CWBVH over triangles and spheres, closest hit and
//! occlusion. This is the only file that imports obvhs.
//!
//! The BVH works in a space scaled from the world by a power of two `scale` (exact in
//! floating point) chosen so that the scene's extent is about 100 units: obvhs's CWBVH
//! ignores boxes closer than 1e-4 units along the ray, which would swallow whole scenes a
//! millimetre across, and the scaling makes that floor a constant fraction of the scene.
//! Directions stay unit length, so t scales by the same factor.
//!
//! For benchmarks (issue 2's figure) it also holds [`BareObvhs`], obvhs as its own examples
//! use it (its `Triangle::intersect`, `build_cwbvh_from_tris`), and a ray recorder: while
//! [`start_recording`] is in force every query of every `Accel` is also stored, so a
//! render's exact ray mix can be replayed through both.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use glam::{Affine3A, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::cwbvh::CwBvh;
use obvhs::cwbvh::builder::{build_cwbvh, build_cwbvh_from_tris};
use obvhs::ray::{Ray as BvhRay, RayHit};
use obvhs::{Boundable, BvhBuildParams};

use super::shapes::{SphereInstance, Triangle, intersect_sphere, intersect_triangle};

/// One primitive in the BVH's order and space.
#[derive(Clone, Debug)]
enum Prim {
    Tri {
        v0: Vec3A,
        e1: Vec3A,
        e2: Vec3A,
        cull: bool,
    },
    Sphere {
        object_from_bvh: Box<Affine3A>,
        cull_sign: f32,
    },
}

struct Bound(Aabb);

impl Boundable for Bound {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// A closest hit: world distance, the scene's primitive index (triangles first, then
/// spheres), and the triangle barycentrics (b1, b2).
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub b1: f32,
    pub b2: f32,
}

/// The BVH and its primitives.
pub struct Accel {
    bvh: Option<CwBvh>,
    prims: Vec<Prim>,
    /// BVH slot -> scene primitive index.
    order: Vec<u32>,
    scale: f32,
    inv_scale: f32,
    /// The unit geometric normal of each triangle, in scene order (`ng_raw` normalised;
    /// zero for a degenerate one, which is never hit): made once here rather than at every
    /// hit.
    tri_ng: Vec<Vec3>,
    /// World-space bounds of everything (empty when there is nothing).
    pub bounds_min: Vec3,
    pub bounds_max: Vec3,
}

impl Accel {
    /// Builds the BVH over the triangles (indices 0..n) and spheres (n..n+m). Degenerate
    /// triangles keep their index but are not in the BVH: they can never be hit.
    pub fn build(triangles: &[Triangle], spheres: &[SphereInstance]) -> Accel {
        let mut wmin = Vec3::splat(f32::INFINITY);
        let mut wmax = Vec3::splat(f32::NEG_INFINITY);
        let sphere_bounds: Vec<(Vec3, Vec3)> = spheres
            .iter()
            .map(|s| {
                let m = s.world_from_object;
                let r = Vec3::new(
                    m.matrix3.row(0).length(),
                    m.matrix3.row(1).length(),
                    m.matrix3.row(2).length(),
                );
                let c = Vec3::from(m.translation);
                (c - r, c + r)
            })
            .collect();
        for t in triangles.iter().filter(|t| !t.is_degenerate()) {
            for p in t.p {
                wmin = wmin.min(p);
                wmax = wmax.max(p);
            }
        }
        for (lo, hi) in &sphere_bounds {
            wmin = wmin.min(*lo);
            wmax = wmax.max(*hi);
        }
        let extent = (wmax - wmin).max_element();
        let scale = if extent.is_finite() && extent > 0.0 {
            2f32.powi((100.0 / extent).log2().round().clamp(-100.0, 100.0) as i32)
        } else {
            1.0
        };
        let ray_from_world = Affine3A::from_scale(Vec3::splat(scale));

        let mut prims = Vec::with_capacity(triangles.len() + spheres.len());
        let mut bounds = Vec::with_capacity(prims.capacity());
        // Scene index of each primitive given to the builder: degenerate triangles are left
        // out (they can never be hit, and a pile of identical boxes made obvhs's CWBVH
        // conversion fail an assertion).
        let mut live: Vec<u32> = Vec::with_capacity(prims.capacity());
        for (i, t) in triangles.iter().enumerate() {
            let [a, b, c] = t.p.map(|p| Vec3A::from(p * scale));
            prims.push(Prim::Tri {
                v0: a,
                e1: b - a,
                e2: c - a,
                cull: t.cull_back_faces && !t.is_degenerate(),
            });
            if !t.is_degenerate() {
                live.push(i as u32);
                bounds.push(Bound(Aabb {
                    min: a.min(b).min(c),
                    max: a.max(b).max(c),
                }));
            }
        }
        for (s, (lo, hi)) in spheres.iter().zip(&sphere_bounds) {
            let cull_sign = if s.cull_back_faces {
                s.front_sign()
            } else {
                0.0
            };
            prims.push(Prim::Sphere {
                object_from_bvh: Box::new(s.object_from_world * ray_from_world.inverse()),
                cull_sign,
            });
            live.push((prims.len() - 1) as u32);
            bounds.push(Bound(Aabb {
                min: Vec3A::from(*lo * scale),
                max: Vec3A::from(*hi * scale),
            }));
        }

        let (bvh, order) = if bounds.is_empty() {
            (None, Vec::new())
        } else {
            let bvh = build_cwbvh(
                &bounds,
                BvhBuildParams::medium_build(),
                &mut Duration::default(),
            );
            let order: Vec<u32> = bvh
                .primitive_indices
                .iter()
                .map(|&k| live[k as usize])
                .collect();
            (Some(bvh), order)
        };
        // Reorder once so the traversal's ids index `prims` directly.
        let mut slots: Vec<Option<Prim>> = prims.into_iter().map(Some).collect();
        let prims = order
            .iter()
            .map(|&i| slots[i as usize].take().expect("each id once"))
            .collect();
        Accel {
            bvh,
            prims,
            order,
            scale,
            inv_scale: 1.0 / scale,
            // normalize_or_zero is normalize wherever normalize is finite.
            tri_ng: triangles
                .iter()
                .map(|t| t.ng_raw().normalize_or_zero())
                .collect(),
            bounds_min: wmin,
            bounds_max: wmax,
        }
    }

    /// The unit geometric normal of triangle `i` (a scene index below the triangle count):
    /// `ng_raw().normalize()`, bit for bit.
    #[inline]
    pub fn triangle_normal(&self, i: u32) -> Vec3 {
        self.tri_ng[i as usize]
    }

    /// True when there is no geometry at all (rays can skip traversal).
    pub fn is_empty(&self) -> bool {
        self.bvh.is_none()
    }

    #[inline(always)]
    fn intersect_prim(prim: &Prim, ray: &BvhRay, t_max: f32) -> (f32, f32, f32) {
        match prim {
            Prim::Tri { v0, e1, e2, cull } => {
                intersect_triangle(ray.origin, ray.direction, t_max, *v0, *e1, *e2, *cull)
                    .unwrap_or((f32::INFINITY, 0.0, 0.0))
            }
            Prim::Sphere {
                object_from_bvh,
                cull_sign,
            } => (
                intersect_sphere(
                    ray.origin,
                    ray.direction,
                    t_max,
                    object_from_bvh,
                    *cull_sign,
                )
                .unwrap_or(f32::INFINITY),
                0.0,
                0.0,
            ),
        }
    }

    /// The closest hit along o + t d (d unit) with t < t_max (metres). A direction with a
    /// -0.0 component is the same direction with +0.0 ([`unsigned_zeros`]).
    #[inline]
    pub fn closest(&self, o: Vec3, d: Vec3, t_max: f32) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        if RECORDING.load(Ordering::Relaxed) {
            record(o, d, t_max, false);
        }
        let ray = BvhRay::new(
            Vec3A::from(o * self.scale),
            unsigned_zeros(d),
            0.0,
            t_max * self.scale,
        );
        let mut hit = RayHit::none();
        let mut bary = (0.0, 0.0);
        let found = bvh.ray_traverse(ray, &mut hit, |r, id| {
            let (t, b1, b2) = Self::intersect_prim(&self.prims[id], r, r.tmax);
            if t < r.tmax {
                bary = (b1, b2);
            }
            t
        });
        // `bary` belongs to the last accepted candidate, which is the closest one: the
        // traversal only accepts t below the current tmax.
        found.then(|| Hit {
            t: hit.t * self.inv_scale,
            prim: self.order[hit.primitive_id as usize],
            b1: bary.0,
            b2: bary.1,
        })
    }

    /// True when something blocks o + t d for 0 < t < t_max (metres; may be infinite).
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, t_max: f32) -> bool {
        let Some(bvh) = self.bvh.as_ref() else {
            return false;
        };
        if RECORDING.load(Ordering::Relaxed) {
            record(o, d, t_max, true);
        }
        let ray = BvhRay::new(
            Vec3A::from(o * self.scale),
            unsigned_zeros(d),
            0.0,
            t_max * self.scale,
        );
        !bvh.ray_traverse_miss(ray, |r, id| {
            Self::intersect_prim(&self.prims[id], r, r.tmax).0
        })
    }

    /// The power-of-two factor from world space to BVH space.
    pub fn scale(&self) -> f32 {
        self.scale
    }
}

/// A query as the renderer made it (world space), for replay.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracedRay {
    pub o: Vec3,
    /// Unit direction.
    pub d: Vec3,
    /// Metres; may be infinite.
    pub t_max: f32,
    /// An occlusion query (any hit) rather than a closest hit.
    pub occlusion: bool,
}

static RECORDING: AtomicBool = AtomicBool::new(false);
static RECORDED: Mutex<(Vec<TracedRay>, usize)> = Mutex::new((Vec::new(), 0));

#[cold]
#[inline(never)]
fn record(o: Vec3, d: Vec3, t_max: f32, occlusion: bool) {
    let mut r = RECORDED.lock().expect("no panics while held");
    if r.0.len() < r.1 {
        r.0.push(TracedRay {
            o,
            d,
            t_max,
            occlusion,
        });
    }
}

/// Starts storing every BVH query of this process (up to `limit` of them). A benchmark
/// tool: the store is global, so record one render at a time.
pub fn start_recording(limit: usize) {
    let mut r = RECORDED.lock().expect("no panics while held");
    *r = (Vec::new(), limit);
    RECORDING.store(true, Ordering::Relaxed);
}

/// Stops recording and returns the queries stored since [`start_recording`].
pub fn stop_recording() -> Vec<TracedRay> {
    RECORDING.store(false, Ordering::Relaxed);
    std::mem::take(&mut RECORDED.lock().expect("no panics while held").0)
}

/// obvhs as its examples use it: a CWBVH from `build_cwbvh_from_tris` over obvhs
/// `Triangle`s, intersected by `Triangle::intersect` (no culling, no spheres), in the
/// same scaled space as [`Accel`].
pub struct BareObvhs {
    bvh: CwBvh,
    /// In BVH order.
    tris: Vec<obvhs::triangle::Triangle>,
    scale: f32,
}

impl BareObvhs {
    /// Builds over the non-degenerate triangles, scaled by `scale` (use [`Accel::scale`]).
    /// None when there are none.
    pub fn build(triangles: &[Triangle], scale: f32) -> Option<BareObvhs> {
        let tris: Vec<obvhs::triangle::Triangle> = triangles
            .iter()
            .filter(|t| !t.is_degenerate())
            .map(|t| {
                let [v0, v1, v2] = t.p.map(|p| Vec3A::from(p * scale));
                obvhs::triangle::Triangle { v0, v1, v2 }
            })
            .collect();
        if tris.is_empty() {
            return None;
        }
        let bvh = build_cwbvh_from_tris(
            &tris,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        // Reorder once, as obvhs's cornell_box example does.
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&i| tris[i as usize])
            .collect();
        Some(BareObvhs { bvh, tris, scale })
    }

    /// The closest hit distance (metres) along o + t d before t_max.
    #[inline]
    pub fn closest(&self, o: Vec3, d: Vec3, t_max: f32) -> Option<f32> {
        let ray = BvhRay::new(
            Vec3A::from(o * self.scale),
            unsigned_zeros(d),
            0.0,
            t_max * self.scale,
        );
        let mut hit = RayHit::none();
        self.bvh
            .ray_traverse(ray, &mut hit, |r, id| self.tris[id].intersect(r))
            .then(|| hit.t / self.scale)
    }

    /// True when some triangle blocks o + t d before t_max.
    #[inline]
    pub fn occluded(&self, o: Vec3, d: Vec3, t_max: f32) -> bool {
        let ray = BvhRay::new(
            Vec3A::from(o * self.scale),
            unsigned_zeros(d),
            0.0,
            t_max * self.scale,
        );
        !self
            .bvh
            .ray_traverse_miss(ray, |r, id| self.tris[id].intersect(r))
    }

    /// Replays queries: (closest hits found, occlusion queries blocked).
    pub fn replay(&self, rays: &[TracedRay]) -> (u64, u64) {
        let (mut hits, mut blocked) = (0, 0);
        for r in rays {
            if r.occlusion {
                blocked += u64::from(self.occluded(r.o, r.d, r.t_max));
            } else {
                hits += u64::from(self.closest(r.o, r.d, r.t_max).is_some());
            }
        }
        (hits, blocked)
    }
}

impl Accel {
    /// Replays queries through this BVH: (closest hits found, occlusion queries blocked).
    pub fn replay(&self, rays: &[TracedRay]) -> (u64, u64) {
        let (mut hits, mut blocked) = (0, 0);
        for r in rays {
            if r.occlusion {
                blocked += u64::from(self.occluded(r.o, r.d, r.t_max));
            } else {
                hits += u64::from(self.closest(r.o, r.d, r.t_max).is_some());
            }
        }
        (hits, blocked)
    }
}

/// The direction with every -0.0 component made +0.0 (x + 0.0 does exactly that and
/// nothing else): obvhs's traversal misses every box for a ray whose direction has a
/// negative zero component (measured: an axis-aligned ray along -z through a sphere at
/// the origin found nothing).
#[inline]
fn unsigned_zeros(d: Vec3) -> Vec3A {
    Vec3A::from(d) + Vec3A::ZERO
}

#[cfg(test)]
mod signed_zero_tests {
    use glam::Vec3;

    #[test]
    fn axis_aligned_rays_with_negative_zero_components_hit() {
        let d = crate::scene::SceneDesc::parse(
            std::path::Path::new("t.toml"),
            std::path::Path::new("."),
            "[[object]]\nshape = \"sphere\"\n[[object]]\nshape = \"plane\"\ntranslate = [0.0, -2.0, 0.0]\n",
        )
        .unwrap();
        let s = crate::scene::Scene::build(&d).unwrap();
        for o in [Vec3::new(0.3, 0.2, 4.0), Vec3::new(0.0, 0.0, 4.0)] {
            for dir in [-Vec3::Z, Vec3::new(0.0, 0.0, -1.0)] {
                let hit = s.accel.closest(o, dir, f32::INFINITY);
                assert!(hit.is_some(), "{o} along {dir:?}");
                assert!(s.accel.occluded(o, dir, f32::INFINITY), "{o} along {dir:?}");
            }
        }
        let down = Vec3::new(-0.0, -1.0, -0.0);
        assert!(
            s.accel
                .closest(Vec3::new(0.5, 5.0, 0.5), down, f32::INFINITY)
                .is_some()
        );
    }
}

#[cfg(test)]
mod normal_tests {
    use glam::Vec3;

    use super::Accel;
    use crate::geometry::Triangle;

    #[test]
    fn stored_normals_are_the_normalised_cross_products_bit_for_bit() {
        let mut rng = crate::math::rng::SampleRng::new(1, 2, 3);
        let mut next = || rng.f32() * 2.0 - 1.0;
        let tris: Vec<Triangle> = (0..5000)
            .map(|i| {
                let c = Vec3::new(next(), next(), next()) * 10f32.powi(i % 7 - 3);
                let size = 10f32.powi(i % 5 - 4);
                Triangle {
                    p: [0, 1, 2].map(|_| c + Vec3::new(next(), next(), next()) * size),
                    n: None,
                    uv: None,
                    material: 0,
                    cull_back_faces: false,
                }
            })
            .collect();
        let accel = Accel::build(&tris, &[]);
        // A degenerate triangle is never hit: its normal is never asked for.
        let live: Vec<_> = tris
            .iter()
            .enumerate()
            .filter(|(_, t)| !t.is_degenerate())
            .collect();
        assert!(live.len() > 3000, "{} live", live.len());
        for (i, t) in live {
            let want = t.ng_raw().normalize();
            let got = accel.triangle_normal(i as u32);
            assert_eq!(
                got.to_array().map(f32::to_bits),
                want.to_array().map(f32::to_bits)
            );
        }
    }
}
