//! Criterion micro benchmarks: `cargo bench --features bench --bench micro` (release; a few seconds each).
//!
//! | group | what | rays / evaluations |
//! |---|---|---|
//! | `bvh_closest` | verity's `Accel::closest` against bare obvhs (`Triangle::intersect` + `ray_traverse`) | the closest-hit queries a showcase render made |
//! | `bvh_occluded` | `Accel::occluded` against bare obvhs `ray_traverse_miss` | its shadow queries |
//! | `optical_depth` | `Medium::transmittance` per estimator and density | random rays through the medium |
//! | `samplers` | free flight, equiangular, Henyey-Greenstein, line light, cosine hemisphere, BRDF | one sample each |
//!
//! The ray mixes are recorded from a real render (`accel::start_recording`), so the BVH rates
//! are those of the renderer's own queries.

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use glam::{DVec3, Vec3};
use verity::geometry::BareObvhs;
use verity::geometry::accel::{TracedRay, start_recording, stop_recording};
use verity::light::{Light, LineLight, LineSampling};
use verity::math::rng::SampleRng;
use verity::medium::{
    FreeFlightMethod, Medium, NoiseParams, TransmittanceEstimator, equiangular, phase,
};
use verity::render::{RenderOptions, render};
use verity::scene::builtin;

fn config() -> Criterion {
    Criterion::default()
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2))
        .sample_size(20)
}

/// The queries of a small showcase render.
fn recorded_rays() -> (verity::Scene, Vec<TracedRay>, Vec<TracedRay>) {
    let mut desc = builtin::showcase_desc().expect("the showcase");
    desc.render.width = 96;
    desc.render.height = 54;
    desc.render.spp = 4;
    let scene = verity::Scene::build(&desc).expect("the showcase builds");
    start_recording(1 << 20);
    render(
        &scene,
        &RenderOptions {
            threads: Some(1),
            samples: 0..4,
            progress: false,
            time_limit: None,
        },
        &AtomicBool::new(false),
    );
    let rays = stop_recording();
    let (occ, closest): (Vec<TracedRay>, Vec<TracedRay>) =
        rays.into_iter().partition(|r| r.occlusion);
    (scene, closest, occ)
}

fn bvh(c: &mut Criterion) {
    let (scene, closest, occ) = recorded_rays();
    let bare = BareObvhs::build(&scene.triangles, scene.accel.scale()).expect("triangles");
    let mut g = c.benchmark_group("bvh_closest");
    g.throughput(Throughput::Elements(closest.len() as u64));
    g.bench_function("verity", |b| {
        b.iter(|| {
            closest
                .iter()
                .filter(|r| scene.accel.closest(r.o, r.d, r.t_max).is_some())
                .count()
        })
    });
    g.bench_function("bare_obvhs", |b| {
        b.iter(|| {
            closest
                .iter()
                .filter(|r| bare.closest(r.o, r.d, r.t_max).is_some())
                .count()
        })
    });
    g.finish();
    let mut g = c.benchmark_group("bvh_occluded");
    g.throughput(Throughput::Elements(occ.len() as u64));
    g.bench_function("verity", |b| {
        b.iter(|| {
            occ.iter()
                .filter(|r| scene.accel.occluded(r.o, r.d, r.t_max))
                .count()
        })
    });
    g.bench_function("bare_obvhs", |b| {
        b.iter(|| {
            occ.iter()
                .filter(|r| bare.occluded(r.o, r.d, r.t_max))
                .count()
        })
    });
    g.finish();
}

fn media() -> [(&'static str, Medium); 3] {
    let bounds = Some((DVec3::splat(-20.0), DVec3::splat(20.0)));
    [
        (
            "uniform",
            Medium::new(0.2, 0.0, 0.0, DVec3::splat(0.9), 0.3, bounds, None),
        ),
        (
            "height",
            Medium::new(0.2, 0.4, 0.0, DVec3::splat(0.9), 0.3, bounds, None),
        ),
        (
            "noise",
            Medium::new(
                0.2,
                0.2,
                0.0,
                DVec3::splat(0.9),
                0.3,
                bounds,
                Some(NoiseParams {
                    frequency: 0.6,
                    amplitude: 0.7,
                    octaves: 3,
                    seed: 7,
                }),
            ),
        ),
    ]
}

/// Rays from around the origin in random directions, 10 m long.
fn random_rays(n: usize) -> Vec<(DVec3, DVec3)> {
    let mut rng = SampleRng::new(1, 2, 3);
    (0..n)
        .map(|_| {
            let o = DVec3::new(rng.f64() - 0.5, rng.f64() * 3.0, rng.f64() - 0.5) * 4.0;
            let z = 2.0 * rng.f64() - 1.0;
            let phi = std::f64::consts::TAU * rng.f64();
            let r = (1.0 - z * z).sqrt();
            (o, DVec3::new(r * phi.cos(), z, r * phi.sin()))
        })
        .collect()
}

fn optical_depth(c: &mut Criterion) {
    let rays = random_rays(1024);
    let mut g = c.benchmark_group("optical_depth");
    g.throughput(Throughput::Elements(rays.len() as u64));
    for (name, m) in media() {
        let mut ests = vec![
            (
                "ray_march_0.05",
                TransmittanceEstimator::RayMarch { step: 0.05 },
            ),
            ("ratio_tracking", TransmittanceEstimator::RatioTracking),
            ("delta_tracking", TransmittanceEstimator::DeltaTracking),
        ];
        if m.has_closed_form() {
            ests.insert(0, ("analytic", TransmittanceEstimator::Analytic));
        }
        for (en, est) in ests {
            g.bench_function(format!("{name}/{en}"), |b| {
                let mut rng = SampleRng::new(5, 6, 7);
                b.iter(|| {
                    rays.iter()
                        .map(|&(o, d)| m.transmittance(o, d, 10.0, est, &mut || rng.f64()))
                        .sum::<f64>()
                })
            });
        }
    }
    g.finish();
}

fn samplers(c: &mut Criterion) {
    let rays = random_rays(1024);
    let mut g = c.benchmark_group("samplers");
    g.throughput(Throughput::Elements(rays.len() as u64));
    for (name, m) in media() {
        let method = if m.has_closed_form() {
            FreeFlightMethod::ClosedForm
        } else {
            FreeFlightMethod::DeltaTracking
        };
        g.bench_function(format!("free_flight/{name}"), |b| {
            let mut rng = SampleRng::new(8, 9, 10);
            b.iter(|| {
                for &(o, d) in &rays {
                    black_box(m.sample_free_flight(o, d, 10.0, method, &mut || rng.f64()));
                }
            })
        });
    }
    let light = DVec3::new(0.5, 2.0, 0.3);
    // Plain (g 0) and times the phase function (g 0.3): set-up and sample.
    for (name, phase_g) in [("equiangular", 0.0), ("equiangular_phase", 0.3)] {
        g.bench_function(name, |b| {
            let mut rng = SampleRng::new(11, 12, 13);
            b.iter(|| {
                for &(o, d) in &rays {
                    black_box(equiangular::sample(
                        o,
                        d,
                        0.0,
                        10.0,
                        light,
                        phase_g,
                        rng.f64(),
                    ));
                }
            })
        });
    }
    g.bench_function("henyey_greenstein", |b| {
        let mut rng = SampleRng::new(14, 15, 16);
        b.iter(|| {
            for &(_, d) in &rays {
                black_box(phase::hg_sample(d, 0.3, rng.f64(), rng.f64()));
            }
        })
    });
    let line = Light::Line(LineLight {
        a: Vec3::new(-1.0, 0.5, 0.0),
        b: Vec3::new(1.0, 0.5, 0.0),
        intensity: Vec3::splat(10.0),
    });
    for (sn, how) in [
        ("uniform", LineSampling::Uniform),
        ("solid_angle", LineSampling::SolidAngle),
    ] {
        g.bench_function(format!("line_light/{sn}"), |b| {
            let mut rng = SampleRng::new(17, 18, 19);
            b.iter(|| {
                for &(o, _) in &rays {
                    black_box(line.sample(o.as_vec3(), rng.f32(), how));
                }
            })
        });
    }
    g.bench_function("cosine_hemisphere", |b| {
        let mut rng = SampleRng::new(20, 21, 22);
        b.iter(|| {
            for _ in 0..rays.len() {
                black_box(verity::math::sampling::cosine_hemisphere(rng.f32x2()));
            }
        })
    });
    let scene = builtin::showcase().expect("the showcase");
    let mat = scene.materials[0].at(glam::Vec2::ZERO);
    g.bench_function("brdf_lambert_phong", |b| {
        let mut rng = SampleRng::new(23, 24, 25);
        b.iter(|| {
            for &(_, d) in &rays {
                black_box(mat.sample(-d.as_vec3(), Vec3::Y, rng.f32(), rng.f32x2()));
            }
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = config();
    targets = bvh, optical_depth, samplers
}
criterion_main!(benches);
