//! The path integrator: physically based ground truth.
//!
//! Per camera sample: trace to the first surface; at every scattering event (at most
//! `max_depth` of them) gather light by next-event estimation from every light and from the
//! environment, then continue by sampling the BRDF. The uniform environment is estimated
//! twice and the two are combined with multiple importance sampling (power heuristic):
//! cosine-weighted directions about the shading normal at the vertex, and the BRDF-sampled
//! continuation that escapes. Russian roulette on the path throughput from the third event.

use glam::Vec3;

use super::SurfacePoint;
use crate::geometry::Ray;
use crate::light::LineSampling;
use crate::math::frame::Frame;
use crate::math::rng::SampleRng;
use crate::math::sampling::{cosine_hemisphere, cosine_hemisphere_pdf};
use crate::scene::Scene;

/// What the path integrator needs besides the scene.
#[derive(Clone, Copy, Debug)]
pub struct PathSettings {
    pub max_depth: u32,
    pub line_sampling: LineSampling,
    /// The first scattering event at which Russian roulette may end a path.
    pub rr_start: u32,
}

/// Counters for one sample: rays traced.
#[derive(Clone, Copy, Debug, Default)]
pub struct Counters {
    pub closest: u64,
    pub shadow: u64,
}

#[inline]
fn power_heuristic(a: f32, b: f32) -> f32 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 { a2 / (a2 + b2) } else { 0.0 }
}

/// The radiance arriving at the camera along `ray`.
pub fn radiance(
    scene: &Scene,
    s: &PathSettings,
    mut ray: Ray,
    rng: &mut SampleRng,
    c: &mut Counters,
) -> Vec3 {
    let env = scene.environment;
    let has_env = env.max_element() > 0.0;
    let mut l = Vec3::ZERO;
    let mut beta = Vec3::ONE;
    // The BRDF pdf and shading normal of the vertex the ray left, for MIS on escape.
    let mut prev: Option<(f32, Vec3)> = None;
    let mut events = 0u32;

    loop {
        c.closest += 1;
        let Some(sp) = SurfacePoint::find(scene, &ray, f32::INFINITY) else {
            // Escaped: the environment, weighted against its own sampling at the last vertex.
            if has_env {
                let w = match prev {
                    None => 1.0,
                    Some((pdf_bsdf, ns)) => {
                        power_heuristic(pdf_bsdf, cosine_hemisphere_pdf(ray.d.dot(ns)))
                    }
                };
                l += beta * env * w;
            }
            break;
        };
        if events == s.max_depth {
            break;
        }
        events += 1;
        let material = &scene.materials[sp.material as usize];
        let wo = -ray.d;
        if material.is_black() {
            break;
        }

        // Next-event estimation: every light.
        for light in &scene.lights {
            let u = rng.f32();
            let Some(ls) = light.sample(sp.p, u, s.line_sampling) else {
                continue;
            };
            let cos = ls.wi.dot(sp.ns);
            if cos <= 0.0 || ls.wi.dot(sp.ng) <= 0.0 {
                continue;
            }
            let f = material.eval(wo, ls.wi, sp.ns);
            let contrib = beta * f * ls.li * cos;
            if contrib.max_element() <= 0.0 {
                continue;
            }
            c.shadow += 1;
            if sp.sees_point(scene, ls.p) {
                l += contrib;
            }
        }

        // Next-event estimation: the environment.
        let u_env = rng.f32x2();
        if has_env {
            let wi = Frame::from_z(sp.ns).to_world(cosine_hemisphere(u_env));
            let pdf_light = cosine_hemisphere_pdf(wi.dot(sp.ns));
            if pdf_light > 0.0 && wi.dot(sp.ng) > 0.0 {
                let f = material.eval(wo, wi, sp.ns);
                if f.max_element() > 0.0 {
                    let w = power_heuristic(pdf_light, material.pdf(wo, wi, sp.ns));
                    c.shadow += 1;
                    if sp.sees_direction(scene, wi) {
                        l += beta * f * env * (wi.dot(sp.ns) * w / pdf_light);
                    }
                }
            }
        }

        // Continue by sampling the BRDF.
        let u_lobe = rng.f32();
        let u_dir = rng.f32x2();
        let Some(bs) = material.sample(wo, sp.ns, u_lobe, u_dir) else {
            break;
        };
        if bs.wi.dot(sp.ng) <= 0.0 {
            break;
        }
        beta *= bs.f * (bs.wi.dot(sp.ns) / bs.pdf);
        prev = Some((bs.pdf, sp.ns));
        ray = sp.spawn(bs.wi);

        // Russian roulette: survive with probability min(1, max throughput).
        let u_rr = rng.f32();
        if events >= s.rr_start {
            let q = beta.max_element().min(1.0);
            if !(u_rr < q) {
                break;
            }
            beta /= q;
        }
        if events == s.max_depth && !has_env {
            // The last event's BRDF ray could only find the environment.
            break;
        }
    }
    l
}
