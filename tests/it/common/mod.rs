//! Helpers shared by the integration tests: scenes from TOML text, renders, z-tests; in
//! [`cli`], running the binary.

pub mod cli;

use std::path::Path;
use std::sync::atomic::AtomicBool;

use verity::render::{RenderOptions, RenderResult, render};
use verity::{Scene, SceneDesc};

/// The description of a scene from TOML text (paths relative to the current folder).
pub fn desc(text: &str) -> SceneDesc {
    desc_in(text, Path::new("."))
}

/// The description of a scene from TOML text (OBJ and texture paths relative to `dir`).
pub fn desc_in(text: &str, dir: &Path) -> SceneDesc {
    SceneDesc::parse(Path::new("test.toml"), dir, text).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// A scene from TOML text (OBJ paths relative to `dir`).
pub fn scene_in(text: &str, dir: &Path) -> Scene {
    Scene::build(&desc_in(text, dir)).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

pub fn scene(text: &str) -> Scene {
    scene_in(text, Path::new("."))
}

/// The description of the project's `scenes/NAME.toml`, with `sampler` set (by its word)
/// and the size, spp and seed a test asks for.
pub fn example(name: &str, sampler: &str, (w, h): (u32, u32), spp: u32, seed: u64) -> SceneDesc {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.toml"));
    let mut desc = SceneDesc::load(&path).unwrap_or_else(|e| panic!("{e}"));
    desc.render.width = w;
    desc.render.height = h;
    desc.render.spp = spp;
    desc.render.seed = seed;
    desc.render.sampler =
        verity::scene::desc::pick("sampler", sampler, verity::scene::desc::SAMPLER_CHOICES)
            .unwrap();
    desc
}

/// The summed variance of the pixel means (all channels) over the pixels `keep` admits
/// (by index).
pub fn summed_variance(r: &RenderResult, keep: impl Fn(usize) -> bool) -> f64 {
    r.film
        .pixels
        .iter()
        .enumerate()
        .filter(|(i, _)| keep(*i))
        .map(|(_, p)| p.var_of_mean().iter().sum::<f64>())
        .sum()
}

/// The message of the error that reading or building the scene text gives (OBJ and texture
/// paths relative to `dir`); panics if the scene is accepted.
pub fn scene_error_in(text: &str, dir: &Path) -> String {
    match SceneDesc::parse(Path::new("test.toml"), dir, text).and_then(|d| Scene::build(&d)) {
        Ok(_) => panic!("the scene was accepted:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// Renders every sample of the scene's spp, quietly.
pub fn run(scene: &Scene, threads: Option<usize>) -> RenderResult {
    let opts = RenderOptions {
        threads,
        samples: 0..u64::from(scene.render.spp),
        progress: false,
        time_limit: None,
    };
    render(scene, &opts, &AtomicBool::new(false))
}

/// The average of f over the footprint of pixel (x, y) by an n x n midpoint rule, and the
/// variance of f over the footprint (of channel 0): what one jittered sample varies by when
/// the shading itself is deterministic.
pub fn footprint(
    n: usize,
    x: usize,
    y: usize,
    f: impl Fn(f64, f64) -> [f64; 3],
) -> ([f64; 3], f64) {
    let mut acc = [0.0; 3];
    let mut sq = 0.0;
    for j in 0..n {
        for i in 0..n {
            let v = f(
                x as f64 + (i as f64 + 0.5) / n as f64,
                y as f64 + (j as f64 + 0.5) / n as f64,
            );
            for c in 0..3 {
                acc[c] += v[c];
            }
            sq += v[0] * v[0];
        }
    }
    let k = 1.0 / (n * n) as f64;
    let mean = acc.map(|a| a * k);
    (mean, (sq * k - mean[0] * mean[0]).max(0.0))
}

/// Per-pixel z-scores of a render against expected values: (mean - expected) / sqrt(v),
/// v the larger of the film's variance of the mean and `floor_var` (the oracle's own
/// variance of one sample over the footprint divided by the count: a pixel whose few
/// samples all missed an edge shows no variance but is not exact), and f32 rounding. Pixels with v = 0
/// must match to `exact_tol` (relative). Returns (max |z|, mean z, count).
pub fn z_scores(
    r: &RenderResult,
    expected: &[([f64; 3], f64)],
    exact_tol: f64,
) -> (f64, f64, usize) {
    let (mut max_z, mut sum_z, mut n) = (0.0f64, 0.0, 0usize);
    let mut worst = String::new();
    for (i, (p, (e, floor_var))) in r.film.pixels.iter().zip(expected).enumerate() {
        let var = p.var_of_mean();
        for c in 0..3 {
            // The radiance is computed in f32: its rounding (~1e-7 relative) is a floor too.
            let v = var[c]
                .max(floor_var / p.n.max(1) as f64)
                .max((1e-6 * e[c]).powi(2));
            let d = p.mean[c] - e[c];
            if v <= 0.0 {
                assert!(
                    d.abs() <= exact_tol * e[c].abs().max(1e-12),
                    "pixel {i} channel {c}: {} vs exact {} (no variance)",
                    p.mean[c],
                    e[c]
                );
                continue;
            }
            let z = d / v.sqrt();
            if z.abs() > max_z {
                worst = format!(
                    "pixel {i} ({}, {}): {} vs {} (sd {:.3e}, n {})",
                    i % r.film.width,
                    i / r.film.width,
                    p.mean[c],
                    e[c],
                    v.sqrt(),
                    p.n
                );
            }
            max_z = max_z.max(z.abs());
            sum_z += z;
            n += 1;
        }
    }
    if max_z > 5.0 {
        eprintln!("largest z {max_z:.2} at {worst}");
    }
    (max_z, if n > 0 { sum_z / n as f64 } else { 0.0 }, n)
}

/// Asserts a z-test: no pixel beyond `limit` and the mean z within 5 standard errors of 0
/// (the z's are independent across pixels, so their mean has standard error 1/sqrt(n)).
pub fn assert_z(label: &str, (max_z, mean_z, n): (f64, f64, usize), limit: f64) {
    assert!(n > 0, "{label}: nothing was tested");
    assert!(
        max_z < limit,
        "{label}: max |z| = {max_z:.2} over {n} values (limit {limit})"
    );
    assert!(
        mean_z.abs() < 5.0 / (n as f64).sqrt(),
        "{label}: mean z = {mean_z:.4} over {n} values: a bias"
    );
}

/// `n` samples of the path integrator along each fixed ray (no pixel jitter): per-ray
/// statistics, for tests whose oracle is an integral along one ray.
pub fn ray_stats(
    scene: &Scene,
    rays: &[verity::geometry::Ray],
    n: u64,
) -> Vec<verity::film::PixelStats> {
    ray_stats_with(scene, &verity::plan::Plan::of(scene), rays, n)
}

/// [`ray_stats`] with a given plan (a test may change the plan's choices).
pub fn ray_stats_with(
    scene: &Scene,
    plan: &verity::plan::Plan,
    rays: &[verity::geometry::Ray],
    n: u64,
) -> Vec<verity::film::PixelStats> {
    use rayon::prelude::*;
    rays.par_iter()
        .enumerate()
        .map(|(i, ray)| {
            let mut stats = verity::film::PixelStats::default();
            let mut c = verity::integrator::path::Counters::default();
            for s in 0..n {
                let mut rng = verity::math::rng::SampleRng::new(scene.render.seed, i as u64, s);
                let l = verity::integrator::path::radiance(scene, plan, *ray, &mut rng, &mut c);
                stats.add([f64::from(l.x), f64::from(l.y), f64::from(l.z)]);
            }
            stats
        })
        .collect()
}

/// z-test of per-ray statistics against expected values (same rules as [`z_scores`]);
/// `sample_var`, when given, is the oracle's own variance of one sample per ray: a floor
/// for rays whose rare contributions all missed (estimated variance 0, truth not 0).
pub fn z_rays(
    stats: &[verity::film::PixelStats],
    expected: &[f64],
    sample_var: Option<&[f64]>,
    exact_tol: f64,
) -> (f64, f64, usize) {
    let (mut max_z, mut sum_z, mut n) = (0.0f64, 0.0, 0usize);
    for (i, (s, e)) in stats.iter().zip(expected).enumerate() {
        let floor = sample_var.map_or(0.0, |v| v[i] / s.n as f64);
        let v = s.var_of_mean()[0].max(floor).max((1e-6 * e).powi(2));
        let d = s.mean[0] - e;
        if v <= 0.0 {
            assert!(
                d.abs() <= exact_tol * e.abs().max(1e-12),
                "ray {i}: {} vs exact {e}",
                s.mean[0]
            );
            continue;
        }
        let z = d / v.sqrt();
        if z.abs() > 5.0 {
            eprintln!("ray {i}: {} vs {e} (z {z:.2})", s.mean[0]);
        }
        max_z = max_z.max(z.abs());
        sum_z += z;
        n += 1;
    }
    (max_z, if n > 0 { sum_z / n as f64 } else { 0.0 }, n)
}

/// Where two renders' [`blocks`] disagree: a line per block (the last entry is the whole
/// image) whose means `b` against `a` differ by more than `limit` standard deviations of
/// the difference, or differ at all where neither has variance (a block that sees only a
/// uniform environment is exact). `label` begins each line.
pub fn block_departures(
    label: &str,
    a: &[(f64, f64)],
    b: &[(f64, f64)],
    limit: f64,
) -> Vec<String> {
    let mut out = Vec::new();
    let n = a.len().min(b.len());
    for (k, (a, b)) in a.iter().zip(b).enumerate() {
        let what = if k + 1 == n {
            "image".to_string()
        } else {
            format!("block {k}")
        };
        let var = a.1 + b.1;
        if var == 0.0 {
            if a.0 != b.0 {
                out.push(format!(
                    "{label} {what}: {} against {} (both exact)",
                    b.0, a.0
                ));
            }
            continue;
        }
        let z = (b.0 - a.0) / var.sqrt();
        if z.is_nan() || z.abs() > limit {
            out.push(format!(
                "{label} {what}: {} against {} (z {z:.2})",
                b.0, a.0
            ));
        }
    }
    out
}

/// The project's `scenes/NAME.toml` with every key as its file gives it, auto where it says
/// nothing, for the shared image ([`auto_blocks`]): 40x30, independent numbers (honest
/// variances), seed 7, and as many samples as the most any test compared with it took
/// before they shared it.
fn auto_desc(name: &str) -> SceneDesc {
    let spp = match name {
        "spot" => 512,
        "showcase" | "bench/three_lights_fog" => 256,
        _ => 128,
    };
    example(name, "independent", (40, 30), spp, 7)
}

/// The blocks ([`blocks`], 4 x 4) of [`auto_desc`]'s render. Rendered once per run of the
/// suite and shared by every test that compares a technique turned off against the scene's
/// own choices ([`off_against_auto`]): each of those renders only its own side, and they
/// used to render this one each, with its technique set on, at a seed of its own. The cache
/// holds one cell per scene, so tests of different scenes render in parallel and a test
/// that needs a scene another is rendering waits for it.
pub fn auto_blocks(name: &str) -> Vec<(f64, f64)> {
    use std::collections::HashMap;
    use std::sync::{Arc, Mutex, OnceLock};
    type Cell = Arc<OnceLock<Vec<(f64, f64)>>>;
    static CELLS: OnceLock<Mutex<HashMap<String, Cell>>> = OnceLock::new();
    let cell = CELLS
        .get_or_init(Default::default)
        .lock()
        .unwrap()
        .entry(name.to_string())
        .or_default()
        .clone();
    cell.get_or_init(|| blocks(&run(&Scene::build(&auto_desc(name)).unwrap(), None), 4))
        .clone()
}

/// Where the project's scenes `scenes` ((name, spp)) render differently with a technique
/// off than with the scene's own choices ([`auto_blocks`]), which must take it: `off(desc)`
/// turns the technique off, `takes(plan)` says whether a plan takes it. Off renders at
/// 40x30 with independent numbers, `spp` samples and seed `seed`; the two are compared
/// block by block ([`blocks`], 4 x 4) at 4.5 standard deviations. Lines begin "NAME, `what`
/// off against auto (on),"; a scene whose plan under auto does not take the technique is a
/// line too. Empty where every image agrees.
pub fn off_against_auto(
    what: &str,
    scenes: &[(&str, u32)],
    seed: u64,
    off: impl Fn(&mut SceneDesc),
    takes: impl Fn(&verity::plan::Plan) -> bool,
) -> Vec<String> {
    let mut failures = Vec::new();
    for &(name, spp) in scenes {
        let plan = verity::plan::Plan::of(&Scene::build(&auto_desc(name)).unwrap());
        if !takes(&plan) {
            failures.push(format!(
                "{name}: the plan under auto does not take {what}: {plan}"
            ));
            continue;
        }
        let mut desc = example(name, "independent", (40, 30), spp, seed);
        off(&mut desc);
        let image = run(&Scene::build(&desc).unwrap(), None);
        failures.extend(block_departures(
            &format!("{name}, {what} off against auto (on),"),
            &auto_blocks(name),
            &blocks(&image, 4),
            4.5,
        ));
    }
    failures
}

/// Per block of an nb x nb grid (and last, for the whole image): the mean of channel 0 and
/// the variance of that mean, from the film's per-pixel variance of the mean.
pub fn blocks(r: &RenderResult, nb: usize) -> Vec<(f64, f64)> {
    let (w, h) = (r.film.width, r.film.height);
    let mut out = vec![(0.0, 0.0); nb * nb + 1];
    let mut counts = vec![0usize; nb * nb + 1];
    for (i, p) in r.film.pixels.iter().enumerate() {
        let (x, y) = (i % w, i / w);
        let b = (y * nb / h) * nb + x * nb / w;
        for k in [b, nb * nb] {
            out[k].0 += p.mean[0];
            out[k].1 += p.var_of_mean()[0];
            counts[k] += 1;
        }
    }
    for (o, &n) in out.iter_mut().zip(&counts) {
        let n = n as f64;
        *o = (o.0 / n, o.1 / (n * n));
    }
    out
}
