//! Issue 2's figure: the rays/s of a whole render next to bare obvhs on the same rays.
//!
//! One run: the scene is rendered with 1 and with 2 threads (interleaved, `repeats` times
//! each; medians); the queries of one more render are recorded and replayed through bare
//! obvhs ([`BareObvhs`]: its own `Triangle::intersect` with `ray_traverse` and
//! `ray_traverse_miss`) and through verity's [`crate::geometry::Accel`], single-threaded.
//! The renderer's share of the bare rate is render rays/s over bare rays/s, both 1 thread.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use serde::Serialize;

use crate::Scene;
use crate::geometry::BareObvhs;
use crate::geometry::accel::{TracedRay, start_recording, stop_recording};
use crate::render::{RenderControl, RenderOptions, render_with};

/// What [`measure`] found (rates in rays per second).
#[derive(Clone, Debug, Serialize)]
pub struct RayRates {
    pub width: u32,
    pub height: u32,
    pub spp: u64,
    /// Rays of one render (closest + shadow).
    pub rays_per_render: u64,
    /// Medians over the repeats.
    pub render_1_thread: f64,
    pub render_2_threads: f64,
    /// render_2_threads / render_1_thread.
    pub thread_scaling: f64,
    pub replayed_rays: u64,
    /// Share of occlusion queries in the replayed mix.
    pub occlusion_share: f64,
    pub bare_obvhs: f64,
    pub verity_accel: f64,
    /// render_1_thread / bare_obvhs.
    pub render_share_of_bare: f64,
    /// verity_accel / bare_obvhs: the cost of verity's own intersection (culling, spheres,
    /// barycentrics) and scaling on the traversal alone.
    pub accel_share_of_bare: f64,
    /// Every time measured, seconds: (1 thread, 2 threads) per repeat, then replays.
    pub render_seconds: Vec<(f64, f64)>,
    pub replay_seconds: Vec<(f64, f64)>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn timed_render(scene: &Scene, spp: u64, threads: usize) -> (f64, u64) {
    let t = Instant::now();
    let r = render_with(
        scene,
        &RenderOptions {
            threads: Some(threads),
            samples: 0..spp,
            progress: false,
            time_limit: None,
        },
        &RenderControl {
            aovs: false,
            ..RenderControl::default()
        },
        &AtomicBool::new(false),
    );
    (t.elapsed().as_secs_f64(), r.stats.rays())
}

fn replay_time(f: impl Fn(&[TracedRay]) -> (u64, u64), rays: &[TracedRay]) -> (f64, (u64, u64)) {
    let t = Instant::now();
    let out = f(rays);
    (t.elapsed().as_secs_f64(), out)
}

/// Measures the scene at its own size with `spp` samples per pixel.
pub fn measure(scene: &Scene, spp: u64, repeats: usize, verbose: bool) -> Option<RayRates> {
    let bare = BareObvhs::build(&scene.triangles, scene.accel.scale())?;
    // Warm up (page in the scene, start the allocator).
    timed_render(scene, 1, 2);
    let mut render_seconds = Vec::new();
    let mut rays = 0;
    for i in 0..repeats.max(1) {
        let (t1, r1) = timed_render(scene, spp, 1);
        let (t2, r2) = timed_render(scene, spp, 2);
        debug_assert_eq!(r1, r2);
        rays = r1;
        if verbose {
            eprintln!(
                "rays: repeat {i}: 1 thread {t1:.3} s, 2 threads {t2:.3} s, {r1} rays ({:.2} / {:.2} Mrays/s)",
                r1 as f64 / t1 / 1e6,
                r2 as f64 / t2 / 1e6
            );
        }
        render_seconds.push((t1, t2));
    }

    // The ray mix of one render, replayed.
    start_recording(16 << 20);
    timed_render(scene, spp, 2);
    let recorded = stop_recording();
    let mut replay_seconds = Vec::new();
    for _ in 0..repeats.max(1) {
        let (tb, hb) = replay_time(|r| bare.replay(r), &recorded);
        let (ta, ha) = replay_time(|r| scene.accel.replay(r), &recorded);
        if verbose {
            eprintln!(
                "rays: replay of {}: bare obvhs {tb:.3} s (hits {hb:?}), verity {ta:.3} s (hits {ha:?})",
                recorded.len()
            );
        }
        replay_seconds.push((tb, ta));
    }
    let n = recorded.len() as f64;
    let r1 = median(render_seconds.iter().map(|t| rays as f64 / t.0).collect());
    let r2 = median(render_seconds.iter().map(|t| rays as f64 / t.1).collect());
    let bare_rate = median(replay_seconds.iter().map(|t| n / t.0).collect());
    let accel_rate = median(replay_seconds.iter().map(|t| n / t.1).collect());
    Some(RayRates {
        width: scene.render.width,
        height: scene.render.height,
        spp,
        rays_per_render: rays,
        render_1_thread: r1,
        render_2_threads: r2,
        thread_scaling: r2 / r1,
        replayed_rays: recorded.len() as u64,
        occlusion_share: recorded.iter().filter(|r| r.occlusion).count() as f64 / n,
        bare_obvhs: bare_rate,
        verity_accel: accel_rate,
        render_share_of_bare: r1 / bare_rate,
        accel_share_of_bare: accel_rate / bare_rate,
        render_seconds,
        replay_seconds,
    })
}

/// The figure as Markdown.
pub fn markdown(r: &RayRates) -> String {
    format!(
        "| measured (showcase {}x{}, {} spp, {} rays per render; {:.0}% occlusion queries) | Mrays/s |\n\
         |---|---|\n\
         | `render`, 1 thread | {:.2} |\n\
         | `render`, 2 threads | {:.2} ({:.2}x) |\n\
         | bare obvhs on the recorded rays, 1 thread | {:.2} |\n\
         | verity's `Accel` on the recorded rays, 1 thread | {:.2} |\n\
         | `render` / bare obvhs | {:.0}% |\n\
         | `Accel` / bare obvhs | {:.0}% |\n",
        r.width,
        r.height,
        r.spp,
        r.rays_per_render,
        100.0 * r.occlusion_share,
        r.render_1_thread / 1e6,
        r.render_2_threads / 1e6,
        r.thread_scaling,
        r.bare_obvhs / 1e6,
        r.verity_accel / 1e6,
        100.0 * r.render_share_of_bare,
        100.0 * r.accel_share_of_bare
    )
}
