//! The render driver: passes of samples over the whole film, rows in parallel.
//!
//! Each pixel's samples are taken in index order by one thread, and every random number is
//! a function of (seed, pixel, sample, dimension), so the film is bit-identical for any
//! thread count, and a sample range rendered alone is exactly that part of the full render.
//! Passes double in size (1, 1, 2, 4, ... samples per pixel) so that a time limit or an
//! interruption stops with every pixel at about the same count.

use std::ops::Range;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

use crate::film::{Film, PixelStats};
use crate::geometry::Ray;
use crate::image::metrics::REL_MSE_EPSILON;
use crate::integrator::SurfacePoint;
use crate::integrator::guide::{Guide, Record};
use crate::integrator::path::{self, Counters};
use crate::integrator::raster::{self, RasterSettings};
use crate::jitter::Jitter;
use crate::math::rng::SampleRng;
use crate::plan::{DirectionPlan, Plan};
use crate::scene::Scene;
use crate::scene::desc::{EquiangularPhaseChoice, IntegratorKind, JitterChoice};

/// How to run a render.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// The sample indices of every pixel to take.
    pub samples: Range<u64>,
    /// Show a progress bar on stderr (only when stderr is a terminal).
    pub progress: bool,
    /// Stop after this much time, between passes.
    pub time_limit: Option<Duration>,
}

/// Controls beyond [`RenderOptions`], for `render --target-error` and `bench`.
#[derive(Clone, Debug)]
pub struct RenderControl {
    /// Adaptive sampling: a pixel stops once the estimated relative standard error of its
    /// mean ([`pixel_rel_error`]) is at most this at two checks in a row, and the render
    /// once every pixel has stopped.
    pub target_error: Option<f64>,
    /// Samples every pixel takes before it may stop (variance estimates need a few).
    pub min_samples: u64,
    /// Compute the first-hit AOVs (skip them when nothing writes them).
    pub aovs: bool,
    /// Called after every pass with the film and the samples per pixel done (`render --tev`).
    pub on_pass: Option<PassHook>,
}

/// A function called after every pass: it sees the film, and cannot change the render.
#[derive(Clone)]
pub struct PassHook(pub std::sync::Arc<PassFn>);

/// The function of a [`PassHook`]: the film and the samples per pixel done.
pub type PassFn = dyn Fn(&Film, u64) + Send + Sync;

impl std::fmt::Debug for PassHook {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("PassHook")
    }
}

impl Default for RenderControl {
    fn default() -> Self {
        RenderControl {
            target_error: None,
            min_samples: 16,
            aovs: true,
            on_pass: None,
        }
    }
}

/// Consecutive checks (between passes) that must find a pixel converged before it stops.
const CONVERGED_CHECKS: u8 = 2;

/// The estimated relative standard error of a pixel mean: the root mean over the channels
/// of Var[mean] / (mean^2 + [`REL_MSE_EPSILON`]), the relMSE that `compare` would measure
/// against the converged image, estimated from the pixel's own samples. +inf below two.
pub fn pixel_rel_error(p: &PixelStats) -> f64 {
    if p.n < 2 {
        return f64::INFINITY;
    }
    let v = p.var_of_mean();
    let rel: f64 = (0..3)
        .map(|c| v[c] / (p.mean[c] * p.mean[c] + REL_MSE_EPSILON))
        .sum::<f64>()
        / 3.0;
    rel.sqrt()
}

/// The estimated relative standard error of the whole image: sqrt of the mean over pixels
/// of [`pixel_rel_error`]^2 (an estimate of sqrt(relMSE) against the converged image).
pub fn image_rel_error(film: &Film) -> f64 {
    let sum: f64 = film.pixels.iter().map(|p| pixel_rel_error(p).powi(2)).sum();
    (sum / film.pixels.len().max(1) as f64).sqrt()
}

/// First-hit AOVs of the pixel-centre ray.
#[derive(Clone, Debug, Default)]
pub struct Aovs {
    pub albedo: Vec<[f32; 3]>,
    pub normal: Vec<[f32; 3]>,
    /// Distance from the eye to the first hit, +inf if none.
    pub depth: Vec<f32>,
}

/// What a render measured.
#[derive(Clone, Debug, Default)]
pub struct RenderStats {
    pub seconds: f64,
    pub closest_rays: u64,
    pub shadow_rays: u64,
    /// Samples taken per pixel (the last sample index taken is samples.start + this - 1).
    pub spp_done: u64,
    /// Whether the render stopped early (time limit or interruption).
    pub stopped_early: bool,
    /// Samples that came out NaN or infinite: counted, never accumulated.
    pub nonfinite_samples: u64,
    /// The first few of them as (x, y, sample index), for `render --pixel X,Y --sample N`.
    pub nonfinite_examples: Vec<(usize, usize, u64)>,
}

impl RenderStats {
    pub fn rays(&self) -> u64 {
        self.closest_rays + self.shadow_rays
    }
}

/// A finished render.
#[derive(Clone, Debug)]
pub struct RenderResult {
    pub film: Film,
    pub aovs: Aovs,
    pub stats: RenderStats,
}

/// The integrator a scene's `integrator` key chooses, with its per-scene decisions.
#[derive(Clone, Debug)]
pub enum Settings {
    Path(Box<Plan>),
    Raster(RasterSettings),
}

impl Settings {
    /// The settings of the scene's integrator (the plan; no guide trained yet).
    pub fn of(scene: &Scene) -> Settings {
        match scene.render.integrator {
            IntegratorKind::Path => Settings::Path(Box::new(Plan::of(scene))),
            IntegratorKind::Raster => Settings::Raster(RasterSettings::of(scene)),
        }
    }

    /// [`Settings::of`], with the guide trained where the plan asks for one
    /// (integrator::guide): what a render and a replay of one of its samples use.
    pub fn prepare(scene: &Scene) -> Settings {
        let mut s = Settings::of(scene);
        if let Settings::Path(plan) = &mut s
            && let Some(spp) = plan.guide_training
            && let Some(guide) = train_guide(scene, plan, spp)
        {
            plan.direction
                .get_or_insert_with(|| DirectionPlan {
                    bsdf_fraction: crate::integrator::direction::BSDF_FRACTION,
                    lights: Vec::new(),
                    reach: Vec::new(),
                    footprints: Vec::new(),
                    connections: Vec::new(),
                    spheres: Vec::new(),
                    guide: None,
                })
                .guide = Some(Arc::new(guide));
        }
        s
    }
}

/// The most samples the guide's training takes over the whole image: beyond it, one pixel
/// of each k x k block trains, its rays jittered over the block.
const TRAINING_BUDGET: u64 = 1 << 18;

/// The guide learnt from `spp` samples per pixel (or per block of pixels) of random streams
/// the render never uses (sample indices counted down from u64::MAX), the same for every
/// shard; records are gathered per row of blocks and joined in row order.
fn train_guide(scene: &Scene, plan: &Plan, spp: u32) -> Option<Guide> {
    let (w, h) = (scene.render.width as usize, scene.render.height as usize);
    let per_pixel = u64::from(spp);
    let mut k = 1usize;
    while ((w.div_ceil(k) * h.div_ceil(k)) as u64) * per_pixel > TRAINING_BUDGET {
        k += 1;
    }
    let (bw, bh) = (w.div_ceil(k), h.div_ceil(k));
    let rows: Vec<Vec<Record>> = (0..bh)
        .into_par_iter()
        .map(|by| {
            let mut records = Vec::new();
            let mut c = Counters::default();
            for bx in 0..bw {
                let (x, y) = (bx * k, by * k);
                let pixel = (y * w + x) as u64;
                for s in 0..per_pixel {
                    let mut rng = SampleRng::new(scene.render.seed, pixel, u64::MAX - s);
                    let (u, v) = (rng.f64() * k as f64, rng.f64() * k as f64);
                    let (px, py) = ((x as f64 + u).min(w as f64), (y as f64 + v).min(h as f64));
                    let ray = scene.camera.ray(px, py, w as u32, h as u32);
                    path::radiance_training(scene, plan, ray, &mut rng, &mut c, &mut records);
                }
            }
            records
        })
        .collect();
    Guide::build(&rows.concat())
}

/// The start of one sample of one pixel: its random stream (`[render] sampler`), the
/// camera ray through a point jittered by the stream's first two numbers (the pixel centre
/// when the scene asks for one sample per pixel), and the jitter's weight (crate::jitter:
/// 1 for the uniform jitter; 0 for a point exactly on a light's image, where the mixture's
/// density is infinite: a sample of value 0). Both integrators, and the replay, start
/// every sample here.
#[inline]
pub fn camera_sample(
    scene: &Scene,
    settings: &Settings,
    x: usize,
    y: usize,
    sample: u64,
) -> (Ray, SampleRng, f64) {
    let (w, h) = (scene.render.width, scene.render.height);
    let pixel = (y * w as usize + x) as u64;
    let mut rng = SampleRng::for_sample(scene.render.sampler(), scene.render.seed, pixel, sample);
    let j = if scene.render.spp == 1 {
        Jitter {
            x: x as f64 + 0.5,
            y: y as f64 + 0.5,
            weight: 1.0,
        }
    } else {
        let (u, v) = (rng.f64(), rng.f64());
        match settings {
            Settings::Path(plan) => plan.poles.sample(x, y, u, v),
            Settings::Raster(_) => Jitter {
                x: x as f64 + u,
                y: y as f64 + v,
                weight: 1.0,
            },
        }
    };
    (scene.camera.ray(j.x, j.y, w, h), rng, j.weight)
}

/// One sample of one pixel: the radiance along [`camera_sample`]'s ray by the scene's
/// integrator, times the jitter's weight.
#[inline]
pub fn sample_pixel(
    scene: &Scene,
    settings: &Settings,
    x: usize,
    y: usize,
    sample: u64,
    c: &mut Counters,
) -> [f64; 3] {
    let (ray, mut rng, weight) = camera_sample(scene, settings, x, y, sample);
    if weight == 0.0 {
        return [0.0; 3];
    }
    let l = match settings {
        Settings::Path(s) => {
            let l = path::radiance(scene, s, ray, &mut rng, c);
            [f64::from(l.x), f64::from(l.y), f64::from(l.z)]
        }
        Settings::Raster(s) => raster::radiance(scene, s, ray, c).to_array(),
    };
    l.map(|v| v * weight)
}

fn aovs(scene: &Scene) -> Aovs {
    let (w, h) = (scene.render.width as usize, scene.render.height as usize);
    let per_pixel: Vec<([f32; 3], [f32; 3], f32)> = (0..w * h)
        .into_par_iter()
        .map(|i| {
            let ray = scene.camera.ray(
                (i % w) as f64 + 0.5,
                (i / w) as f64 + 0.5,
                w as u32,
                h as u32,
            );
            match SurfacePoint::find(scene, &ray, f32::INFINITY) {
                Some(sp) => (
                    scene.materials[sp.material as usize]
                        .at(sp.uv)
                        .albedo()
                        .to_array(),
                    sp.ns.to_array(),
                    sp.t,
                ),
                None => ([0.0; 3], [0.0; 3], f32::INFINITY),
            }
        })
        .collect();
    Aovs {
        albedo: per_pixel.iter().map(|p| p.0).collect(),
        normal: per_pixel.iter().map(|p| p.1).collect(),
        depth: per_pixel.iter().map(|p| p.2).collect(),
    }
}

/// Renders the scene's film over the given sample range.
pub fn render(scene: &Scene, opts: &RenderOptions, interrupted: &AtomicBool) -> RenderResult {
    render_with(scene, opts, &RenderControl::default(), interrupted)
}

/// Renders with adaptive stopping and output choices ([`RenderControl`]). A pixel's samples
/// are still its indices `samples.start, +1, ...` in order: a pixel that stops has taken a
/// prefix of them, so the film depends only on the stopping rule, not on thread count.
pub fn render_with(
    scene: &Scene,
    opts: &RenderOptions,
    ctl: &RenderControl,
    interrupted: &AtomicBool,
) -> RenderResult {
    render_in_pool(scene, &[], opts, ctl, interrupted).0
}

/// [`render`], and beside it, for each of `pairs`, the film of its samples minus `scene`'s,
/// sample by sample: a pair is the same scene for another integrator or other settings of
/// it (same size, seed, spp and sampler), and its sample `s` of a pixel is the one its own
/// render takes there. The difference film's
/// variance is the difference's own: where the two take the same pixel jitter, its noise
/// (at edges) cancels, which the sum of the two films' variances cannot show (`verity
/// validate`'s noise). They take the same jitter except where the path's plan mixes it
/// about the image of a light in fog (`jitter`: within half a pixel of it), whose samples
/// then differ and nothing cancels. A pair with a non-finite sample on either side is left
/// out of the difference (the renders' own films leave out only their own).
pub fn render_paired(
    scene: &Scene,
    pairs: &[&Scene],
    opts: &RenderOptions,
    interrupted: &AtomicBool,
) -> (RenderResult, Vec<Film>) {
    let r = &scene.render;
    for p in pairs.iter().map(|p| &p.render) {
        assert!(
            (r.width, r.height, r.spp, r.seed, r.sampler())
                == (p.width, p.height, p.spp, p.seed, p.sampler()),
            "a paired render needs the same image size, spp, seed and sampler"
        );
    }
    render_in_pool(scene, pairs, opts, &RenderControl::default(), interrupted)
}

fn render_in_pool(
    scene: &Scene,
    pairs: &[&Scene],
    opts: &RenderOptions,
    ctl: &RenderControl,
    interrupted: &AtomicBool,
) -> (RenderResult, Vec<Film>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads.unwrap_or(0))
        .build()
        .expect("a thread pool");
    pool.install(|| render_passes(scene, pairs, opts, ctl, interrupted))
}

fn render_passes(
    scene: &Scene,
    pairs: &[&Scene],
    opts: &RenderOptions,
    ctl: &RenderControl,
    interrupted: &AtomicBool,
) -> (RenderResult, Vec<Film>) {
    let start = Instant::now();
    let (w, h) = (scene.render.width as usize, scene.render.height as usize);
    let settings = Settings::prepare(scene);
    let mut film = Film::new(w, h);
    let pairs: Vec<(&Scene, Settings)> = pairs.iter().map(|&p| (p, Settings::prepare(p))).collect();
    // The difference films, row by row: row y holds each pair's row in turn; without a
    // pair, one placeholder per row (the rows are zipped with the film's).
    let diff_row = (pairs.len() * w).max(1);
    let mut diff = vec![PixelStats::default(); diff_row * h];
    let total = opts.samples.end.saturating_sub(opts.samples.start);

    let bar = if opts.progress {
        let b = ProgressBar::new(total * (w * h) as u64);
        b.set_style(
            ProgressStyle::with_template("{bar:40} {percent:>3}% {msg} eta {eta}")
                .expect("a valid template"),
        );
        b
    } else {
        ProgressBar::hidden()
    };

    let nonfinite = std::sync::Mutex::new(Vec::<(usize, usize, u64)>::new());
    let nonfinite_count = AtomicU64::new(0);
    let closest = AtomicU64::new(0);
    let shadow = AtomicU64::new(0);
    let mut done = 0u64;
    let mut pass = 1u64;
    let mut stopped_early = false;
    // Adaptive sampling: pixels still taking samples.
    let mut active = vec![true; w * h];
    let mut met = vec![0u8; w * h];
    while done < total {
        let n = pass.min(total - done);
        let first = opts.samples.start + done;
        film.pixels
            .par_chunks_mut(w)
            .zip(active.par_chunks(w))
            .zip(diff.par_chunks_mut(diff_row))
            .enumerate()
            // A row per task: rayon's adaptive split otherwise left pieces of many rows,
            // and a pass ended with one thread on the last of them (2 threads against 1 on
            // the showcase at 16 spp: 1.79x, 1.88x with this; docs/PERFORMANCE.md).
            .with_max_len(1)
            .for_each(|(y, ((row, row_active), diff_row))| {
                let mut c = Counters::default();
                for (x, px) in row.iter_mut().enumerate() {
                    if !row_active[x] {
                        continue;
                    }
                    for s in first..first + n {
                        let l = sample_pixel(scene, &settings, x, y, s, &mut c);
                        if l.iter().all(|v| v.is_finite()) {
                            px.add(l);
                            for (j, (p, ps)) in pairs.iter().enumerate() {
                                // The pairs' rays are not this render's: not counted.
                                let r = sample_pixel(p, ps, x, y, s, &mut Counters::default());
                                if r.iter().all(|v| v.is_finite()) {
                                    diff_row[j * w + x].add(std::array::from_fn(|k| r[k] - l[k]));
                                }
                            }
                        } else {
                            // Never accumulated, never blacked out: counted and reported.
                            nonfinite_count.fetch_add(1, Ordering::Relaxed);
                            let mut list = nonfinite.lock().expect("no panics while held");
                            if list.len() < 16 {
                                list.push((x, y, s));
                            }
                        }
                    }
                }
                closest.fetch_add(c.closest, Ordering::Relaxed);
                shadow.fetch_add(c.shadow, Ordering::Relaxed);
                bar.inc(n * w as u64);
            });
        done += n;
        pass = (pass * 2).min(16).max(if done == 1 { 1 } else { 2 });
        if let Some(hook) = &ctl.on_pass {
            (hook.0)(&film, done);
        }
        let secs = start.elapsed().as_secs_f64();
        let rays = closest.load(Ordering::Relaxed) + shadow.load(Ordering::Relaxed);
        bar.set_message(format!(
            "{done}/{total} spp, {:.2} Mrays/s",
            rays as f64 / secs / 1e6
        ));
        // Adaptive sampling: stop the pixels that have converged, and the render with the last.
        if let Some(e) = ctl.target_error
            && done >= ctl.min_samples
        {
            // A pixel stops at the second check in a row that finds it converged: stopping at
            // the first would favour the pixels whose variance happens to be underestimated.
            active
                .par_iter_mut()
                .zip(met.par_iter_mut())
                .zip(film.pixels.par_iter())
                .for_each(|((a, m), p)| {
                    if *a {
                        *m = if pixel_rel_error(p) <= e { *m + 1 } else { 0 };
                        *a = *m < CONVERGED_CHECKS;
                    }
                });
            if !active.contains(&true) {
                break;
            }
        }
        if interrupted.load(Ordering::Relaxed)
            || opts.time_limit.is_some_and(|t| start.elapsed() >= t)
        {
            stopped_early = done < total;
            break;
        }
    }
    bar.finish_and_clear();
    let aovs = if ctl.aovs {
        aovs(scene)
    } else {
        Aovs::default()
    };
    // Each pair's film: its part of every row.
    let diffs = (0..pairs.len())
        .map(|j| Film {
            width: w,
            height: h,
            pixels: diff
                .chunks(diff_row)
                .flat_map(|row| &row[j * w..(j + 1) * w])
                .cloned()
                .collect(),
        })
        .collect();
    let result = RenderResult {
        film,
        aovs,
        stats: RenderStats {
            seconds: start.elapsed().as_secs_f64(),
            closest_rays: closest.into_inner(),
            shadow_rays: shadow.into_inner(),
            spp_done: done,
            stopped_early,
            nonfinite_samples: nonfinite_count.into_inner(),
            nonfinite_examples: {
                let mut v = nonfinite.into_inner().expect("no panics while held");
                v.sort_unstable();
                v
            },
        },
    };
    (result, diffs)
}

/// The settings two shards must share to be merged: everything that changes what a sample
/// computes, except the sample range.
pub fn settings_fingerprint(scene: &Scene) -> String {
    let r = &scene.render;
    let raster = match r.integrator {
        IntegratorKind::Path => String::new(),
        IntegratorKind::Raster => format!(" raster={:?}", scene.raster),
    };
    // The path tracer's resolved choices.
    let plan = (r.integrator == IntegratorKind::Path).then(|| Plan::of(scene));
    format!(
        "{}x{} spp={} max_depth={} seed={} integrator={:?} transmittance={:?} march_step={} medium_sampling={:?} line_sampling={:?} direction_sampling={:?} lit_surface_sampling={:?} lit_surface_technique={:?} lit_sphere_sampling={:?} guiding={:?} medium_split={:?} emitter_equiangular={:?} equiangular_phase={} equiangular_falloff={} lights_beyond={} collision_sampling={:?} sampler={:?} jitter={} shadow_roulette={}",
        r.width,
        r.height,
        r.spp,
        r.max_depth,
        r.seed,
        r.integrator,
        r.transmittance,
        r.march_step,
        r.medium_sampling,
        r.line_sampling,
        r.direction_sampling,
        r.lit_surface_sampling,
        r.lit_surface_technique,
        r.lit_sphere_sampling,
        r.guiding,
        r.medium_split,
        r.emitter_equiangular,
        // Resolved: "auto" and "on" take the same samples.
        if r.equiangular_phase == EquiangularPhaseChoice::Off {
            "off"
        } else {
            "on"
        },
        // Resolved by the plan: "auto" and "on" take the same samples, and where it takes
        // none (no spot light, no medium, free flight alone) every choice does.
        if plan
            .as_ref()
            .and_then(|p| p.medium.as_ref())
            .is_some_and(|m| m.falloff)
        {
            "on"
        } else {
            "off"
        },
        // Resolved by the plan: "auto" and "on" take the same samples, and where it takes
        // none (no scattering medium with a closed form, no light) every choice does.
        if plan
            .as_ref()
            .and_then(|p| p.medium.as_ref())
            .is_some_and(|m| m.lights_beyond)
        {
            "on"
        } else {
            "off"
        },
        r.collision_sampling,
        // Resolved, so that "auto" and "sobol" shards (the same numbers) merge.
        r.sampler(),
        // Resolved: "auto" and "lights" draw the same jitter.
        if r.jitter == JitterChoice::Uniform {
            "uniform"
        } else {
            "lights"
        },
        // Resolved: "auto" and its value are the same numbers.
        plan.as_ref().map_or(0.0, |p| p.shadow_roulette)
    ) + &raster
        // Only where set, so that whole renders keep the fingerprint they had.
        // lights_from: the sixteenth session's shards numbered the lights from 0, so the
        // same word kept another light; the marker keeps merge from joining the two.
        + &r.only.as_ref().map_or(String::new(), |o| {
            format!(" only={} lights_from=1", o.word())
        })
}
