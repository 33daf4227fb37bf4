//! `verity render --pixel X,Y --sample N`: one sample of one pixel, replayed exactly.
//!
//! A sample is a pure function of (scene, seed, pixel, sample index), so the value here is
//! bit for bit the one the full render computed for that sample, the one it left out if
//! it was NaN or infinite (the render's warning names pixel and sample). The value comes
//! from [`crate::render::sample_pixel`] itself; for the path integrator the path is traced
//! a second time with the same random stream to list its steps, and the two values are
//! checked to agree.
//!
//! | what | where from |
//! |---|---|
//! | the random stream | `SampleRng::for_sample(sampler, seed, y * width + x, N)` |
//! | the camera ray | jittered by the stream's first two numbers (the pixel centre when spp = 1; near the image of a light in fog drawn about it, and the value weighted: crate::jitter): `render::camera_sample` |
//! | the value | `render::sample_pixel` (the render's own function) |
//! | the trace | `integrator::path::radiance_traced` on the same ray and stream |

use std::fmt::Write as _;

use crate::geometry::Ray;
use crate::integrator::path::{self, Counters, TraceStep};
use crate::render::{Settings, camera_sample, sample_pixel};
use crate::scene::Scene;

/// One replayed sample.
#[derive(Clone, Debug)]
pub struct Replay {
    /// The pixel's column.
    pub x: usize,
    /// The pixel's row (0 at the top).
    pub y: usize,
    /// The sample index.
    pub sample: u64,
    /// The camera ray of the sample.
    pub ray: Ray,
    /// The pixel jitter's weight (1 for the uniform jitter; crate::jitter).
    pub jitter_weight: f64,
    /// The radiance, exactly as the render computed it (it may be NaN or infinite).
    pub radiance: [f64; 3],
    /// The path's steps (path integrator only; empty for the raster model).
    pub trace: Vec<TraceStep>,
    /// True when the traced path gave the same bits as the render's value (always, unless
    /// the trace and the render have drifted apart: a bug).
    pub trace_matches: bool,
}

impl Replay {
    /// True when every channel is finite (the render accumulated it).
    pub fn is_finite(&self) -> bool {
        self.radiance.iter().all(|v| v.is_finite())
    }
}

/// Replays sample `sample` of pixel (x, y); an error when the pixel is outside the image.
pub fn replay(scene: &Scene, x: usize, y: usize, sample: u64) -> Result<Replay, String> {
    let (w, h) = (scene.render.width, scene.render.height);
    if x >= w as usize || y >= h as usize {
        return Err(format!(
            "pixel {x},{y} is outside the {w}x{h} image (x in 0..{w}, y in 0..{h}, y = 0 the top row)"
        ));
    }
    let settings = Settings::prepare(scene);
    let mut c = Counters::default();
    let radiance = sample_pixel(scene, &settings, x, y, sample, &mut c);

    // The same stream and ray as sample_pixel.
    let (ray, mut rng, weight) = camera_sample(scene, &settings, x, y, sample);
    let mut trace = Vec::new();
    let trace_matches = match &settings {
        Settings::Path(_) if weight == 0.0 => radiance == [0.0; 3],
        Settings::Path(plan) => {
            let l = path::radiance_traced(scene, plan, ray, &mut rng, &mut c, &mut trace);
            let traced = [f64::from(l.x), f64::from(l.y), f64::from(l.z)];
            let traced = traced.map(|v| v * weight);
            traced.map(f64::to_bits) == radiance.map(f64::to_bits)
        }
        Settings::Raster(_) => true,
    };
    Ok(Replay {
        x,
        y,
        sample,
        ray,
        jitter_weight: weight,
        radiance,
        trace,
        trace_matches,
    })
}

/// The replay as text: the value line first (`pixel X,Y sample N: radiance R G B`, each
/// number in Rust's shortest round-trip form), then the trace.
pub fn describe(r: &Replay) -> String {
    let [a, b, c] = r.radiance;
    let mut s = format!(
        "pixel {},{} sample {}: radiance {a:?} {b:?} {c:?}\n",
        r.x, r.y, r.sample
    );
    if r.jitter_weight != 1.0 {
        let _ = writeln!(
            s,
            "  the jitter was drawn about the image of a light in fog: the path's value times {:?}{}",
            r.jitter_weight,
            if r.jitter_weight == 0.0 {
                " (the point is the light's image itself, where the density is infinite: no path traced)"
            } else {
                ""
            }
        );
    }
    if !r.is_finite() {
        s.push_str(
            "  not finite: a render counts this sample in nonfinite_samples and leaves it out of the pixel\n",
        );
    }
    if !r.trace.is_empty() {
        s.push_str("path (radiance so far | throughput):\n");
        for (i, t) in r.trace.iter().enumerate() {
            let _ = writeln!(s, "  {i:>3}. {}  [L {} | beta {}]", t.event, t.l, t.beta);
        }
    }
    if !r.trace_matches {
        s.push_str("warning: the traced path gave a different value than the render's sample (a bug; please report it)\n");
    }
    s
}
