//! Time to the same error for the sampling choices of physically based surfaces:
//!
//! - scenes/metal_rough_spheres.toml (glossy): the GGX lobe sampled by its visible normals
//!   (Heitz 2018, the default) against the distribution of normals (Walter et al. 2007);
//! - scenes/emitting_panel.toml: the emitting panel by MIS (next-event estimation and BRDF
//!   hits, power heuristic; the default) against next-event estimation alone and BRDF
//!   sampling alone.
//!
//! ```text
//! cargo run --release --example pbr_bench -- [--size 96x72] [--max-spp 256] [--ref-spp 2048]
//! ```
//!
//! For each scene: a reference by the default configuration at `--ref-spp` with another
//! seed; then every configuration at 1, 2, 4, ... `--max-spp` samples per pixel, interleaved
//! level by level, each level recording cumulative seconds and the RMSE against the
//! reference corrected for the reference's own noise (its mean variance of the pixel mean
//! is subtracted from the MSE). The time to the largest final RMSE among the
//! configurations is interpolated in log-log ([`verity::bench::time_to_error`]). Prints a
//! Markdown table (docs/PERFORMANCE.md, "Physically based surfaces").

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use rayon::prelude::*;
use verity::film::Film;
use verity::integrator::path::Counters;
use verity::material::{MicrofacetSampling, Model};
use verity::plan::{EmitterSampling, Plan};
use verity::render::{Settings, sample_pixel};
use verity::{Scene, SceneDesc};

/// One configuration: a name, the scene as it renders, and the plan it renders with.
struct Config {
    name: &'static str,
    scene: Scene,
    plan: Plan,
}

/// Renders samples [s0, s1) of every pixel into `film`; returns (seconds, rays).
fn render_range(c: &Config, film: &mut Film, s0: u64, s1: u64) -> (f64, u64) {
    let settings = Settings::Path(Box::new(c.plan.clone()));
    let w = c.scene.render.width as usize;
    let rays = AtomicU64::new(0);
    let t = Instant::now();
    film.pixels
        .par_chunks_mut(w)
        .enumerate()
        .for_each(|(y, row)| {
            let mut counters = Counters::default();
            for (x, px) in row.iter_mut().enumerate() {
                for s in s0..s1 {
                    let v = sample_pixel(&c.scene, &settings, x, y, s, &mut counters);
                    if v.iter().all(|x| x.is_finite()) {
                        px.add(v);
                    }
                }
            }
            rays.fetch_add(counters.closest + counters.shadow, Ordering::Relaxed);
        });
    (t.elapsed().as_secs_f64(), rays.into_inner())
}

fn load(path: &str, width: u32, height: u32, seed: u64) -> Result<Scene> {
    let mut desc = SceneDesc::load(Path::new(path)).with_context(|| path.to_string())?;
    desc.render.width = width;
    desc.render.height = height;
    desc.render.seed = seed;
    Ok(Scene::build(&desc)?)
}

/// The RMSE of `film` against the reference, minus the reference's own noise.
fn corrected_rmse(film: &Film, reference: &Film) -> f64 {
    let (mut mse, mut var) = (0.0, 0.0);
    for (p, r) in film.pixels.iter().zip(&reference.pixels) {
        for ((a, b), v) in p.mean.iter().zip(&r.mean).zip(r.var_of_mean()) {
            mse += (a - b).powi(2);
            var += v;
        }
    }
    let n = (3 * film.pixels.len()) as f64;
    ((mse - var) / n).max(0.0).sqrt()
}

fn bench_scene(
    title: &str,
    reference: &Config,
    configs: &[Config],
    max_spp: u64,
    ref_spp: u64,
) -> String {
    let (w, h) = (
        reference.scene.render.width as usize,
        reference.scene.render.height as usize,
    );
    eprintln!("{title}: reference, {ref_spp} spp");
    let mut ref_film = Film::new(w, h);
    render_range(reference, &mut ref_film, 0, ref_spp);
    let mut films: Vec<Film> = configs.iter().map(|_| Film::new(w, h)).collect();
    let mut curves: Vec<Vec<(f64, f64)>> = configs.iter().map(|_| Vec::new()).collect();
    let mut seconds = vec![0.0; configs.len()];
    let mut rays = vec![0u64; configs.len()];
    let (mut s0, mut s1) = (0u64, 1u64);
    while s1 <= max_spp {
        for (k, c) in configs.iter().enumerate() {
            let (t, r) = render_range(c, &mut films[k], s0, s1);
            seconds[k] += t;
            rays[k] += r;
            let e = corrected_rmse(&films[k], &ref_film);
            curves[k].push((seconds[k], e));
            eprintln!("  {} {s1} spp: {:.3} s, RMSE {e:.5}", c.name, seconds[k]);
        }
        s0 = s1;
        s1 *= 2;
    }
    let target = curves
        .iter()
        .map(|c| c.last().map_or(0.0, |p| p.1))
        .fold(0.0, f64::max);
    // A second, tighter target: the largest final RMSE among the others than the first.
    let target2 = curves[1..]
        .iter()
        .map(|c| c.last().map_or(0.0, |p| p.1))
        .fold(0.0, f64::max);
    let base = verity::bench::time_to_error(&curves[0], target).map(|t| t.0);
    let base2 = verity::bench::time_to_error(&curves[1], target2).map(|t| t.0);
    let mut out = format!(
        "### {title}\n\n{w}x{h} pixels, reference {ref_spp} spp; target 1 = RMSE {target:.5} (the largest final one), \
         target 2 = RMSE {target2:.5} (the largest final one but {}'s)\n\n\
         | configuration | RMSE at {max_spp} spp | seconds at {max_spp} spp | rays/sample | seconds to target 1 | speed-up over {} | seconds to target 2 | speed-up over {} |\n|---|---|---|---|---|---|---|---|\n",
        configs[0].name, configs[0].name, configs[1].name
    );
    for (k, c) in configs.iter().enumerate() {
        let tt = verity::bench::time_to_error(&curves[k], target);
        let fmt_t = tt.map_or("-".into(), |(t, ex)| {
            format!("{t:.3}{}", if ex { " (extrapolated)" } else { "" })
        });
        let speed = match (base, tt) {
            (Some(b), Some((t, _))) if t > 0.0 => format!("{:.2}x", b / t),
            _ => "-".into(),
        };
        let tt2 = verity::bench::time_to_error(&curves[k], target2);
        let fmt_t2 = tt2.map_or("-".into(), |(t, ex)| {
            format!("{t:.3}{}", if ex { " (extrapolated)" } else { "" })
        });
        let speed2 = match (base2, tt2) {
            (Some(b), Some((t, _))) if t > 0.0 => format!("{:.2}x", b / t),
            _ => "-".into(),
        };
        out += &format!(
            "| {} | {:.5} | {:.3} | {:.2} | {fmt_t} | {speed} | {fmt_t2} | {speed2} |\n",
            c.name,
            curves[k].last().map_or(0.0, |p| p.1),
            seconds[k],
            rays[k] as f64 / (w * h) as f64 / max_spp as f64,
        );
    }
    out
}

fn main() -> Result<()> {
    let mut size = (96u32, 72u32);
    let (mut max_spp, mut ref_spp) = (256u64, 2048u64);
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = || it.next().context(format!("{a} needs a value"));
        match a.as_str() {
            "--size" => {
                let v = value()?;
                let (x, y) = v.split_once('x').context("--size WxH")?;
                size = (x.parse()?, y.parse()?);
            }
            "--max-spp" => max_spp = value()?.parse()?,
            "--ref-spp" => ref_spp = value()?.parse()?,
            other => {
                bail!("unknown argument {other}; expected --size WxH, --max-spp N, --ref-spp N")
            }
        }
    }
    let (w, h) = size;

    // Glossy: VNDF against NDF sampling of the specular lobe.
    let glossy = "scenes/metal_rough_spheres.toml";
    let config = |name, seed, sampling| -> Result<Config> {
        let mut scene = load(glossy, w, h, seed)?;
        for m in &mut scene.materials {
            if let Model::Gltf(g) = &mut m.model {
                g.sampling = sampling;
            }
        }
        let plan = Plan::of(&scene);
        Ok(Config { name, scene, plan })
    };
    let reference = config("reference", 1_000_003, MicrofacetSampling::Vndf)?;
    let glossy_table = bench_scene(
        "Glossy spheres (scenes/metal_rough_spheres.toml): GGX half vectors",
        &reference,
        &[
            config("ndf", 0, MicrofacetSampling::Ndf)?,
            config("vndf", 0, MicrofacetSampling::Vndf)?,
        ],
        max_spp,
        ref_spp,
    );

    // Emitting panel: MIS against each technique alone.
    let panel = "scenes/emitting_panel.toml";
    let config = |name, seed, mode| -> Result<Config> {
        let scene = load(panel, w, h, seed)?;
        let mut plan = Plan::of(&scene);
        plan.emitters = Some(mode);
        Ok(Config { name, scene, plan })
    };
    let reference = config("reference", 1_000_003, EmitterSampling::Mis)?;
    let panel_table = bench_scene(
        "Emitting panel (scenes/emitting_panel.toml): emitter sampling",
        &reference,
        &[
            config("bsdf_only", 0, EmitterSampling::BsdfOnly)?,
            config("light_only", 0, EmitterSampling::LightOnly)?,
            config("mis", 0, EmitterSampling::Mis)?,
        ],
        max_spp,
        ref_spp,
    );
    println!("{glossy_table}\n{panel_table}");
    Ok(())
}
