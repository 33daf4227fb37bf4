//! One scene's benchmark: the reference, then every configuration at 1, 2, 4, ... spp,
//! round-robin by level (see [`crate::bench`]).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde::Serialize;

use super::config::{BenchConfig, DEFAULT_BASELINE};
use super::summary::{SummaryRow, summarise};
use crate::film::Film;
use crate::image::metrics;
use crate::plan::Plan;
use crate::render::{RenderControl, RenderOptions, render_with};
use crate::{Scene, SceneDesc};

/// Where the reference comes from.
#[derive(Clone, Debug)]
pub enum ReferenceSource {
    /// Render it with every key auto, this many samples per pixel, another seed.
    Render { spp: u64 },
    /// Read it (its Variance channels, when present, correct the RMSE).
    File(PathBuf),
}

/// How to run a benchmark.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    pub threads: Option<usize>,
    /// Per configuration: no new level starts once this much time is spent.
    pub max_seconds: f64,
    /// The largest level, samples per pixel.
    pub max_spp: u64,
    pub reference: ReferenceSource,
    /// The configuration the speed-ups are measured against (default: [`DEFAULT_BASELINE`],
    /// or `line_uniform`, or the first).
    pub baseline: Option<String>,
    /// The error the summary's times are for (default: the largest final corrected RMSE
    /// among the configurations, so that every one of them reaches it).
    pub target_rmse: Option<f64>,
    /// Print a line per level on stderr.
    pub verbose: bool,
    /// Rounds of the cost measurement after the levels (0: none; [`Cost`]).
    pub cost_rounds: usize,
}

/// Seconds of each configuration's render in a round of the cost measurement (from the
/// levels' mean cost per sample, at least one sample per pixel).
pub const COST_ROUND_SECONDS: f64 = 0.5;

/// A configuration's time per sample, measured apart from the levels: in each round every
/// configuration renders about [`COST_ROUND_SECONDS`] of further samples, one after the
/// other (in the opposite order in every other round), so that a change of the machine's
/// speed within a run touches every configuration alike. The levels' own times cannot do
/// that: a configuration that reaches the target early does so in the first seconds of the
/// run, one that needs many samples near its end, and a shared machine's speed moves by a
/// third within minutes (docs/PERFORMANCE.md, twenty-first session).
#[derive(Clone, Debug, Serialize)]
pub struct Cost {
    /// The median over the rounds, wall seconds per sample (the render's threads, all
    /// pixels: a sample is one pixel's).
    pub seconds_per_sample: f64,
    /// Each round's.
    pub rounds: Vec<f64>,
}

/// One level of one configuration.
#[derive(Clone, Debug, Serialize)]
pub struct BenchPoint {
    pub spp: u64,
    /// Cumulative wall seconds of the renders up to this level.
    pub seconds: f64,
    pub samples: u64,
    pub rays: u64,
    pub rmse: f64,
    pub rel_mse: f64,
    /// sqrt(max(MSE - the reference's mean variance, 0)).
    pub rmse_corrected: f64,
}

/// One configuration's curve.
#[derive(Clone, Debug, Serialize)]
pub struct ConfigRun {
    pub config: BenchConfig,
    /// What the plan resolved its keys to.
    pub plan: String,
    pub points: Vec<BenchPoint>,
    /// With `cost_rounds`: its time per sample, measured in rounds beside the others.
    pub cost: Option<Cost>,
}

/// A scene's benchmark.
#[derive(Clone, Debug, Serialize)]
pub struct SceneRun {
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub reference: String,
    /// Mean variance of the reference pixels (subtracted from each MSE).
    pub reference_variance: f64,
    pub baseline: String,
    pub target_rmse: f64,
    pub runs: Vec<ConfigRun>,
    pub summary: Vec<SummaryRow>,
}

fn film_color(film: &Film) -> Vec<[f32; 3]> {
    film.color()
}

fn mean_variance(v: &[[f32; 3]]) -> f64 {
    v.iter()
        .flat_map(|p| p.iter().map(|&c| f64::from(c)))
        .sum::<f64>()
        / (3 * v.len().max(1)) as f64
}

/// Merges `b` (a later sample range) into `a`.
fn merge_into(a: &mut Film, b: &Film) {
    for (p, q) in a.pixels.iter_mut().zip(&b.pixels) {
        *p = p.merge(q);
    }
}

/// Benchmarks one scene (its `[render]` as given: size, max_depth, seed).
pub fn run_scene(
    name: &str,
    desc: &SceneDesc,
    configs: &[BenchConfig],
    opts: &BenchOptions,
    interrupted: &AtomicBool,
) -> Result<SceneRun> {
    if configs.is_empty() {
        bail!("{name}: no configurations to measure");
    }
    let ctl = RenderControl {
        aovs: false,
        ..RenderControl::default()
    };
    // Every level jitters (spp 1 would mean the pixel centre).
    let mut base = desc.clone();
    base.render.spp = opts.max_spp.max(2) as u32;

    // The reference.
    let (reference, ref_var, ref_what) = match &opts.reference {
        ReferenceSource::File(p) => {
            let img = crate::image::exr::read_exr(p)?;
            if (img.width, img.height) != (desc.render.width as usize, desc.render.height as usize)
            {
                bail!(
                    "{}: {}x{} does not match the scene's {}x{}",
                    p.display(),
                    img.width,
                    img.height,
                    desc.render.width,
                    desc.render.height
                );
            }
            let v = img.variance.as_deref().map_or(0.0, mean_variance);
            (img.color, v, p.display().to_string())
        }
        ReferenceSource::Render { spp } => {
            let mut d = base.clone();
            d.render.spp = (*spp).max(2) as u32;
            d.render.seed = desc.render.seed.wrapping_add(0x9e37_79b9);
            // Independent samples: the correction subtracts the reference's estimated
            // variance, which only they estimate without bias (Sobol' points would
            // overstate it, math::rng).
            d.render.sampler = crate::scene::desc::SamplerChoice::Independent;
            let scene = Scene::build(&d)?;
            let t = Instant::now();
            let r = render_with(
                &scene,
                &RenderOptions {
                    threads: opts.threads,
                    samples: 0..u64::from(d.render.spp),
                    progress: opts.verbose,
                    time_limit: None,
                },
                &ctl,
                interrupted,
            );
            if opts.verbose {
                eprintln!(
                    "{name}: reference {} spp in {:.1} s",
                    r.stats.spp_done,
                    t.elapsed().as_secs_f64()
                );
            }
            let v = mean_variance(&r.film.variance());
            (
                film_color(&r.film),
                v,
                format!(
                    "auto, independent samples, {} spp, seed {}",
                    r.stats.spp_done, d.render.seed
                ),
            )
        }
    };

    // The scenes, one per configuration.
    let mut scenes = Vec::new();
    for c in configs {
        let mut d = base.clone();
        c.apply(&mut d.render)
            .with_context(|| format!("configuration {}", c.name))?;
        let scene = Scene::build(&d)?;
        let plan = Plan::of(&scene).to_string();
        scenes.push((scene, plan));
    }
    let (w, h) = (desc.render.width as usize, desc.render.height as usize);
    let mut films: Vec<Film> = configs.iter().map(|_| Film::new(w, h)).collect();
    let mut runs: Vec<ConfigRun> = configs
        .iter()
        .zip(&scenes)
        .map(|(c, (_, plan))| ConfigRun {
            config: c.clone(),
            plan: plan.clone(),
            points: Vec::new(),
            cost: None,
        })
        .collect();
    let mut totals = vec![(0.0f64, 0u64); configs.len()];

    // Round-robin over levels: 1, 2, 4, ... spp.
    let mut spp = 1u64;
    let mut prev = 0u64;
    while spp <= opts.max_spp && !interrupted.load(Ordering::Relaxed) {
        let mut any = false;
        for (k, (scene, _)) in scenes.iter().enumerate() {
            if totals[k].0 >= opts.max_seconds {
                continue;
            }
            any = true;
            let t = Instant::now();
            let r = render_with(
                scene,
                &RenderOptions {
                    threads: opts.threads,
                    samples: prev..spp,
                    progress: false,
                    time_limit: None,
                },
                &ctl,
                interrupted,
            );
            totals[k].0 += t.elapsed().as_secs_f64();
            totals[k].1 += r.stats.rays();
            merge_into(&mut films[k], &r.film);
            let m = metrics::compute(&films[k].color(), &reference, w, h, None)?;
            let p = BenchPoint {
                spp,
                seconds: totals[k].0,
                samples: spp * (w * h) as u64,
                rays: totals[k].1,
                rmse: m.rmse,
                rel_mse: m.rel_mse,
                rmse_corrected: (m.mse - ref_var).max(0.0).sqrt(),
            };
            if opts.verbose {
                eprintln!(
                    "{name}: {:<28} {:>6} spp {:>8.3} s  rmse {:.3e}  corrected {:.3e}",
                    configs[k].name, p.spp, p.seconds, p.rmse, p.rmse_corrected
                );
            }
            runs[k].points.push(p);
        }
        if !any {
            break;
        }
        prev = spp;
        spp *= 2;
    }

    if opts.cost_rounds > 0 && !interrupted.load(Ordering::Relaxed) {
        measure_costs(name, &scenes, &mut runs, opts, &ctl, interrupted);
    }

    // The summary.
    let baseline = match &opts.baseline {
        Some(b) => {
            if !configs.iter().any(|c| &c.name == b) {
                bail!("{name}: no configuration named {b:?} to be the baseline");
            }
            b.clone()
        }
        None => [DEFAULT_BASELINE, "line_uniform"]
            .iter()
            .find(|b| configs.iter().any(|c| c.name == **b))
            .map_or(configs[0].name.clone(), |b| b.to_string()),
    };
    let target = match opts.target_rmse {
        Some(t) => t,
        None => runs
            .iter()
            .filter_map(|r| r.points.last().map(|p| p.rmse_corrected))
            .fold(0.0, f64::max),
    };
    let summary = summarise(&runs, &baseline, target);
    Ok(SceneRun {
        scene: name.into(),
        width: desc.render.width,
        height: desc.render.height,
        reference: ref_what,
        reference_variance: ref_var,
        baseline,
        target_rmse: target,
        runs,
        summary,
    })
}

/// The cost rounds ([`Cost`]): each configuration renders samples past its last level (so
/// none repeats a level's), about [`COST_ROUND_SECONDS`] per round at its levels' mean
/// cost, the configurations in turn, every other round in the opposite order.
fn measure_costs(
    name: &str,
    scenes: &[(Scene, String)],
    runs: &mut [ConfigRun],
    opts: &BenchOptions,
    ctl: &RenderControl,
    interrupted: &AtomicBool,
) {
    let pixels = |scene: &Scene| u64::from(scene.render.width) * u64::from(scene.render.height);
    // Per configuration: the next sample index and the samples per pixel of a round.
    let mut next: Vec<Option<(u64, u64)>> = runs
        .iter()
        .zip(scenes)
        .map(|(run, (scene, _))| {
            let last = run.points.last()?;
            let per_sample = last.seconds / last.samples.max(1) as f64;
            let spp = (COST_ROUND_SECONDS / (per_sample * pixels(scene) as f64)).ceil();
            let spp = if spp.is_finite() {
                spp.clamp(1.0, 1e9) as u64
            } else {
                1
            };
            Some((last.spp, spp))
        })
        .collect();
    let mut measured: Vec<Vec<f64>> = vec![Vec::new(); runs.len()];
    for round in 0..opts.cost_rounds {
        let order: Vec<usize> = if round % 2 == 0 {
            (0..runs.len()).collect()
        } else {
            (0..runs.len()).rev().collect()
        };
        for k in order {
            if interrupted.load(Ordering::Relaxed) {
                return;
            }
            let Some((start, spp)) = next[k] else {
                continue;
            };
            let scene = &scenes[k].0;
            let t = Instant::now();
            let r = render_with(
                scene,
                &RenderOptions {
                    threads: opts.threads,
                    samples: start..start + spp,
                    progress: false,
                    time_limit: None,
                },
                ctl,
                interrupted,
            );
            let seconds = t.elapsed().as_secs_f64();
            if r.stats.stopped_early {
                return;
            }
            let per_sample = seconds / (spp * pixels(scene)) as f64;
            measured[k].push(per_sample);
            next[k] = Some((start + spp, spp));
            if opts.verbose {
                eprintln!(
                    "{name}: {:<28} cost round {} {:>6} spp {:>8.3} s  {:.3} us/sample",
                    runs[k].config.name,
                    round + 1,
                    spp,
                    seconds,
                    per_sample * 1e6
                );
            }
        }
    }
    for (run, m) in runs.iter_mut().zip(measured) {
        if !m.is_empty() {
            run.cost = Some(Cost {
                seconds_per_sample: median(&m),
                rounds: m,
            });
        }
    }
}

/// The median (the mean of the middle two for an even count); NaN for none.
pub(super) fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    match s.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => s[n / 2],
        n => 0.5 * (s[n / 2 - 1] + s[n / 2]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point light in fog over a floor, 24x16: a bench in a fraction of a second.
    fn small() -> SceneDesc {
        let text = r#"
[render]
width = 24
height = 16
max_depth = 2
seed = 5
[camera]
eye = [0.0, 1.0, 4.0]
target = [0.0, 0.5, 0.0]
[[material]]
name = "floor"
albedo = 0.5
[[object]]
shape = "plane"
material = "floor"
scale = 4.0
[[light]]
kind = "point"
position = [0.0, 1.0, 0.0]
intensity = 2.0
[medium]
density = 0.2
albedo = 0.8
"#;
        SceneDesc::parse(
            std::path::Path::new("small.toml"),
            std::path::Path::new(""),
            text,
        )
        .expect("the test scene")
    }

    #[test]
    fn cost_rounds_time_every_configuration_and_leave_the_curves_alone() {
        let desc = small();
        let configs = [
            BenchConfig::new("auto", &[]),
            BenchConfig::parse("bsdf:direction_sampling=bsdf").unwrap(),
        ];
        let opts = |cost_rounds| BenchOptions {
            threads: Some(1),
            max_seconds: 0.05,
            max_spp: 8,
            reference: ReferenceSource::Render { spp: 16 },
            baseline: Some("bsdf".into()),
            target_rmse: None,
            verbose: false,
            cost_rounds,
        };
        let stop = AtomicBool::new(false);
        let plain = run_scene("small", &desc, &configs, &opts(0), &stop).unwrap();
        let timed = run_scene("small", &desc, &configs, &opts(3), &stop).unwrap();
        for (a, b) in plain.runs.iter().zip(&timed.runs) {
            assert!(a.cost.is_none());
            let c = b.cost.as_ref().expect("measured");
            assert_eq!(c.rounds.len(), 3);
            assert!(c.rounds.iter().all(|&s| s > 0.0 && s.is_finite()));
            assert_eq!(c.seconds_per_sample, median(&c.rounds));
            // The levels' errors are the same: the rounds render samples past them.
            let errs = |r: &ConfigRun| r.points.iter().map(|p| p.rmse).collect::<Vec<_>>();
            assert_eq!(errs(a), errs(b));
        }
        for (row, plain_row) in timed.summary.iter().zip(&plain.summary) {
            assert!(row.seconds_to_target_at_cost.is_some_and(|t| t > 0.0));
            assert!(plain_row.seconds_to_target_at_cost.is_none());
        }
        assert_eq!(timed.summary[1].speedup_at_cost, Some(1.0));
        let md = crate::bench::markdown(std::slice::from_ref(&timed));
        assert!(md.contains("median of 3 rounds"), "{md}");
    }
}
