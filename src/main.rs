//! The `verity` command line: render, compare, validate, merge (and, as it arrives, bench).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};

use verity::render::{RenderControl, RenderOptions, render_with};
use verity::scene::builtin;
use verity::{Scene, SceneDesc};

#[derive(Parser, Debug)]
#[command(
    name = "verity",
    version,
    about = "A path-traced reference renderer for fog and lights, with the rasterizer's analytic model beside it"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a scene to OUT.exr (linear, with variance and AOVs) and OUT.png.
    Render(Box<RenderArgs>),
    /// Compare an image against a reference: metrics, heatmap, CI thresholds.
    Compare(verity::compare::CompareArgs),
    /// Name the shader mistake that explains a rasterizer's screenshot of a scene
    /// (DIR/report.md, report.json, index.html, the images and evidence masks).
    Diagnose(verity::diagnose::DiagnoseArgs),
    /// Render ground truth and the raster model of a scene and report what each
    /// approximation costs (DIR/report.md, report.json, one PNG per row, path.exr, raster.exr).
    Validate(ValidateArgs),
    /// Merge EXRs of disjoint sample ranges of one render (`render --samples A..B`) into
    /// OUT.exr and OUT.png, exactly (Chan's update of mean, variance and count).
    Merge(MergeArgs),
    /// Error against run time per estimator configuration: DIR/bench.csv, bench.json,
    /// bench.png (log-log plot) and summary.md (time to a target error, speed-ups).
    Bench(BenchArgs),
}

#[derive(Args, Debug)]
struct MergeArgs {
    /// The shards' EXR files (two or more).
    #[arg(required = true, num_args = 2.., value_name = "SHARD.exr")]
    inputs: Vec<PathBuf>,
    /// Output name: writes OUT.exr and OUT.png (a .exr or .png ending is accepted).
    #[arg(short, long, value_name = "OUT")]
    output: PathBuf,
    /// No summary.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// Scene files (TOML); without any, the built-in suite (scenes/bench/*.toml).
    scenes: Vec<PathBuf>,
    /// The reference image (one scene only); default: rendered with every key auto.
    #[arg(long, value_name = "REF.exr", conflicts_with = "reference_spp")]
    reference: Option<PathBuf>,
    /// Samples per pixel of the rendered reference (with another seed).
    #[arg(long, value_name = "N", default_value_t = 4096)]
    reference_spp: u64,
    /// A configuration NAME:KEY=VALUE,... of the [render] estimator keys (transmittance,
    /// medium_sampling, line_sampling, direction_sampling, lit_surface_sampling,
    /// lit_surface_technique, guiding, medium_split, emitter_equiangular,
    /// equiangular_phase, equiangular_falloff, lights_beyond, collision_sampling, sampler, jitter, lit_sphere_sampling,
    /// shadow_roulette, march_step); repeat for more. Default: a set per scene.
    #[arg(long = "config", value_name = "NAME:KEY=VALUE,...")]
    configs: Vec<String>,
    /// The configuration speed-ups are measured against.
    #[arg(long, value_name = "NAME")]
    baseline: Option<String>,
    /// The error of the summary's times (default: the largest final RMSE, reached by all).
    #[arg(long, value_name = "E")]
    target_rmse: Option<f64>,
    /// Output folder.
    #[arg(short, long, value_name = "DIR", default_value = "bench")]
    output: PathBuf,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Per configuration and scene: no new level starts after this many seconds.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    max_seconds: f64,
    /// The largest level, samples per pixel.
    #[arg(long, value_name = "N", default_value_t = 1 << 16)]
    max_spp: u64,
    /// After the levels, this many rounds in which every configuration renders about half
    /// a second of further samples in turn; the summary then adds each one's median time per
    /// sample and the time to the target at it, which a machine whose speed drifts during
    /// the run does not skew (0: none).
    #[arg(long, value_name = "N", default_value_t = 0)]
    cost_rounds: usize,
    /// Image width (overrides each scene's [render] width).
    #[arg(long, value_name = "W")]
    width: Option<u32>,
    /// Image height (overrides each scene's [render] height).
    #[arg(long, value_name = "H")]
    height: Option<u32>,
    /// No line per level on stderr.
    #[arg(short, long)]
    quiet: bool,
    /// Instead of the curves: rays/s of `render` (1 and 2 threads) against bare obvhs on the
    /// same recorded rays, on the showcase scene (or the one SCENE given).
    #[arg(long, conflicts_with = "skips")]
    rays: bool,
    /// Instead of the curves: each skip of the plan, measured by a pair of renders.
    #[arg(long)]
    skips: bool,
    /// Samples per pixel of each render of --rays (default 4) and --skips (default 64).
    #[arg(long, value_name = "N")]
    spp: Option<u64>,
    /// Repeats of each timing of --rays and --skips (medians are reported).
    #[arg(long, value_name = "N", default_value_t = 5)]
    repeats: usize,
}

#[derive(Args, Debug)]
struct ValidateArgs {
    /// The scene file (TOML); without it, the embedded showcase scene.
    scene: Option<PathBuf>,
    /// The output folder. Default: SCENE-validate in the current folder.
    #[arg(short, long, value_name = "DIR")]
    output: Option<PathBuf>,
    /// Samples per pixel of every render (overrides [render] spp).
    #[arg(long, value_name = "N")]
    spp: Option<u32>,
    /// Image width in pixels (overrides [render] width).
    #[arg(long, value_name = "W")]
    width: Option<u32>,
    /// Image height in pixels (overrides [render] height).
    #[arg(long, value_name = "H")]
    height: Option<u32>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
}

#[derive(Args, Debug)]
struct RenderArgs {
    /// The scene file (TOML); without it, the embedded showcase scene.
    scene: Option<PathBuf>,
    /// Output name: writes OUT.exr and OUT.png (a .exr or .png ending is accepted).
    /// Default: the scene file's name in the current folder (showcase for the built-in scene).
    #[arg(short, long, value_name = "OUT")]
    output: Option<PathBuf>,
    /// Samples per pixel (overrides [render] spp).
    #[arg(long, value_name = "N")]
    spp: Option<u32>,
    /// Image width in pixels (overrides [render] width).
    #[arg(long, value_name = "W")]
    width: Option<u32>,
    /// Image height in pixels (overrides [render] height).
    #[arg(long, value_name = "H")]
    height: Option<u32>,
    /// Random seed (overrides [render] seed).
    #[arg(long, value_name = "S")]
    seed: Option<u64>,
    /// Transmittance estimator (overrides [render] transmittance): auto, analytic,
    /// ray_march, ratio_tracking, delta_tracking.
    #[arg(long, value_name = "NAME")]
    transmittance: Option<String>,
    /// The shadow rays' Russian roulette (overrides [render] shadow_roulette): a light
    /// sample whose contribution, unoccluded, is below this fraction of the largest its
    /// sample has added is traced with probability in proportion; 0 traces every one;
    /// auto (0.05 where a medium scatters, 0 elsewhere).
    #[arg(long, value_name = "FRACTION")]
    shadow_roulette: Option<String>,
    /// Ray-marching step in metres (overrides [render] march_step).
    #[arg(long, value_name = "METRES")]
    march_step: Option<f64>,
    /// Where to scatter in a medium (overrides [render] medium_sampling): auto,
    /// free_flight, equiangular, mis.
    #[arg(long, value_name = "NAME")]
    medium_sampling: Option<String>,
    /// Points on a line light (overrides [render] line_sampling): auto, uniform, solid_angle.
    #[arg(long, value_name = "NAME")]
    line_sampling: Option<String>,
    /// How a path continues at a scattering event (overrides [render] direction_sampling):
    /// auto, bsdf, mixture.
    #[arg(long, value_name = "NAME")]
    direction_sampling: Option<String>,
    /// Whether continuations are also aimed at the surfaces that point and spot lights
    /// light directly (overrides [render] lit_surface_sampling): auto, off, on.
    #[arg(long, value_name = "NAME")]
    lit_surface_sampling: Option<String>,
    /// How the paths reach those surfaces (overrides [render] lit_surface_technique): auto,
    /// continuation (aimed continuations), connection (connections from every scattering
    /// vertex to points the light lights).
    #[arg(long, value_name = "NAME")]
    lit_surface_technique: Option<String>,
    /// Whether continuations are also drawn from directions learnt in a short training
    /// pass before the render (overrides [render] guiding): auto, off, on.
    #[arg(long, value_name = "NAME")]
    guiding: Option<String>,
    /// How a segment through a scattering medium chooses between its collision and what
    /// lies beyond it (overrides [render] medium_split): auto, camera, none.
    #[arg(long, value_name = "NAME")]
    medium_split: Option<String>,
    /// Equiangular samples towards the emitting surfaces along segments through a
    /// scattering medium (overrides [render] emitter_equiangular): auto, on, off.
    #[arg(long, value_name = "NAME")]
    emitter_equiangular: Option<String>,
    /// Whether the equiangular samples' density includes the phase function (overrides
    /// [render] equiangular_phase): auto (on where g != 0), on, off.
    #[arg(long, value_name = "NAME")]
    equiangular_phase: Option<String>,
    /// Whether the equiangular samples towards a spot light follow its falloff, its range
    /// window and the phase function (overrides [render] equiangular_falloff): auto (on),
    /// on, off.
    #[arg(long, value_name = "NAME")]
    equiangular_falloff: Option<String>,
    /// Whether a segment through a scattering medium takes the lights' next-event estimate
    /// at the surface beyond it (weight T) before free flight chooses between its collision
    /// and that surface (overrides [render] lights_beyond): auto (on where the medium's
    /// transmittance has a closed form), on, off.
    #[arg(long, value_name = "NAME")]
    lights_beyond: Option<String>,
    /// Where a collision in a scattering medium takes place along its segment (overrides
    /// [render] collision_sampling): auto (the mixture about the lights the direction
    /// mixture aims at, where light in the medium is gathered by equiangular samples and
    /// the density has a closed form), free_flight, mixture.
    #[arg(long, value_name = "NAME")]
    collision_sampling: Option<String>,
    /// How the numbers of each sample are drawn (overrides [render] sampler): auto (=
    /// sobol), independent, sobol.
    #[arg(long, value_name = "NAME")]
    sampler: Option<String>,
    /// How the pixel jitter is drawn (overrides [render] jitter): auto (= lights: mixed
    /// with a density about the images of point and spot lights in fog), lights, uniform.
    #[arg(long, value_name = "NAME")]
    jitter: Option<String>,
    /// Whether the direction mixture also aims at bright spheres, emitting or lit directly
    /// by a point or spot light (overrides [render] lit_sphere_sampling): auto (where no
    /// footprint aims at their lights and they outshine the environment), on, off.
    #[arg(long, value_name = "NAME")]
    lit_sphere_sampling: Option<String>,
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Stop after this many seconds and write what is done (SampleCount says how much).
    #[arg(long, value_name = "SECONDS")]
    time_limit: Option<f64>,
    /// No progress bar and no summary.
    #[arg(short, long)]
    quiet: bool,
    /// Adaptive sampling: stop each pixel once the estimated relative standard error of its
    /// mean is at most E, and the render when every pixel has (or at --spp, default 65536).
    #[arg(long, value_name = "E")]
    target_error: Option<f64>,
    /// Print the plan: what the scene needs, what is chosen and what is skipped.
    #[arg(short, long)]
    verbose: bool,
    /// Render only these sample indices of every pixel, START..END (END exclusive), e.g.
    /// one shard of a render to `verity merge` later. Default: 0..spp.
    #[arg(long, value_name = "START..END", value_parser = verity::merge::parse_range)]
    samples: Option<std::ops::Range<u64>>,
    /// With --sample: replay that one sample of pixel X,Y exactly as the render computes it,
    /// print its radiance (and the path integrator's steps) and write nothing.
    #[arg(long, value_name = "X,Y", value_parser = parse_pixel, requires = "sample")]
    pixel: Option<(usize, usize)>,
    /// The sample index to replay with --pixel.
    #[arg(long, value_name = "N", requires = "pixel")]
    sample: Option<u64>,
    /// Stream every pass to a running tev viewer (channels R, G, B and Variance.*), at
    /// HOST:PORT (default 127.0.0.1:14158). No viewer there is a warning, not an error.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = verity::tev::DEFAULT_ADDRESS)]
    tev: Option<String>,
    /// Keep only part of the light (the rest is traced and estimated as usual, with the same
    /// random numbers, so the parts of a render add up to it): order=N (light that
    /// scattered N times on its way to the camera: 1 is single scattering and direct
    /// lighting), light=N (the scene's light N: its [[light]] tables from 1 in file order,
    /// then the imported glTF lights, as `verity validate` and `render -v` number them),
    /// environment, emission; joined by commas, e.g. order=1,light=1. Terms of one kind are
    /// alternatives.
    #[arg(long, value_name = "TERMS")]
    only: Option<String>,
}

/// Set by the first Ctrl-C (or SIGTERM): the render stops after its current pass and writes.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// First signal: stop after the current pass and write; second: exit at once, writing nothing.
fn install_interrupt_handler() {
    let result = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            eprintln!("\ninterrupted again: exiting without writing");
            std::process::exit(130);
        }
        eprintln!(
            "\ninterrupted: stopping after the current pass and writing the samples done so far (Ctrl-C again to quit without writing)"
        );
    });
    if let Err(e) = result {
        eprintln!("note: Ctrl-C will not save a partial render: {e}");
    }
}

fn parse_pixel(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("`{s}` is not a pixel X,Y (two whole numbers, e.g. 12,7)");
    let (x, y) = s.split_once(',').ok_or_else(bad)?;
    Ok((
        x.trim().parse().map_err(|_| bad())?,
        y.trim().parse().map_err(|_| bad())?,
    ))
}

fn load_desc(scene: Option<&Path>) -> Result<SceneDesc> {
    Ok(match scene {
        Some(p) => SceneDesc::load(p)?,
        None => builtin::showcase_desc()?,
    })
}

/// The estimator flags, which override the [render] keys of the same names.
fn apply_estimator_flags(desc: &mut SceneDesc, a: &RenderArgs) -> Result<()> {
    use verity::scene::desc::{
        COLLISION_SAMPLING_CHOICES, DIRECTION_SAMPLING_CHOICES, EMITTER_EQUIANGULAR_CHOICES,
        EQUIANGULAR_FALLOFF_CHOICES, EQUIANGULAR_PHASE_CHOICES, GUIDING_CHOICES, JITTER_CHOICES,
        LIGHTS_BEYOND_CHOICES, LINE_SAMPLING_CHOICES, LIT_SPHERE_SAMPLING_CHOICES,
        LIT_SURFACE_SAMPLING_CHOICES, LIT_SURFACE_TECHNIQUE_CHOICES, MEDIUM_SAMPLING_CHOICES,
        MEDIUM_SPLIT_CHOICES, SAMPLER_CHOICES, TRANSMITTANCE_CHOICES, pick, shadow_roulette_word,
    };
    if let Some(t) = &a.transmittance {
        desc.render.transmittance =
            pick("--transmittance", t, TRANSMITTANCE_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(m) = &a.medium_sampling {
        desc.render.medium_sampling =
            pick("--medium-sampling", m, MEDIUM_SAMPLING_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(l) = &a.line_sampling {
        desc.render.line_sampling =
            pick("--line-sampling", l, LINE_SAMPLING_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(d) = &a.direction_sampling {
        desc.render.direction_sampling =
            pick("--direction-sampling", d, DIRECTION_SAMPLING_CHOICES)
                .map_err(anyhow::Error::msg)?;
    }
    if let Some(l) = &a.lit_surface_sampling {
        desc.render.lit_surface_sampling =
            pick("--lit-surface-sampling", l, LIT_SURFACE_SAMPLING_CHOICES)
                .map_err(anyhow::Error::msg)?;
    }
    if let Some(l) = &a.lit_surface_technique {
        desc.render.lit_surface_technique =
            pick("--lit-surface-technique", l, LIT_SURFACE_TECHNIQUE_CHOICES)
                .map_err(anyhow::Error::msg)?;
    }
    if let Some(g) = &a.guiding {
        desc.render.guiding = pick("--guiding", g, GUIDING_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(m) = &a.medium_split {
        desc.render.medium_split =
            pick("--medium-split", m, MEDIUM_SPLIT_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(e) = &a.emitter_equiangular {
        desc.render.emitter_equiangular =
            pick("--emitter-equiangular", e, EMITTER_EQUIANGULAR_CHOICES)
                .map_err(anyhow::Error::msg)?;
    }
    if let Some(e) = &a.equiangular_phase {
        desc.render.equiangular_phase = pick("--equiangular-phase", e, EQUIANGULAR_PHASE_CHOICES)
            .map_err(anyhow::Error::msg)?;
    }
    if let Some(e) = &a.equiangular_falloff {
        desc.render.equiangular_falloff =
            pick("--equiangular-falloff", e, EQUIANGULAR_FALLOFF_CHOICES)
                .map_err(anyhow::Error::msg)?;
    }
    if let Some(l) = &a.lights_beyond {
        desc.render.lights_beyond =
            pick("--lights-beyond", l, LIGHTS_BEYOND_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(c) = &a.collision_sampling {
        desc.render.collision_sampling =
            pick("--collision-sampling", c, COLLISION_SAMPLING_CHOICES)
                .map_err(anyhow::Error::msg)?;
    }
    if let Some(x) = &a.sampler {
        desc.render.sampler = pick("--sampler", x, SAMPLER_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(x) = &a.jitter {
        desc.render.jitter = pick("--jitter", x, JITTER_CHOICES).map_err(anyhow::Error::msg)?;
    }
    if let Some(x) = &a.lit_sphere_sampling {
        desc.render.lit_sphere_sampling =
            pick("--lit-sphere-sampling", x, LIT_SPHERE_SAMPLING_CHOICES)
                .map_err(anyhow::Error::msg)?;
    }
    if let Some(x) = &a.shadow_roulette {
        desc.render.shadow_roulette =
            shadow_roulette_word(x).map_err(|e| anyhow::anyhow!("--shadow-roulette: {e}"))?;
    }
    if let Some(step) = a.march_step {
        if !(step > 0.0 && step.is_finite()) {
            bail!("--march-step must be a positive number of metres, not {step}");
        }
        desc.render.march_step = step;
    }
    Ok(())
}

/// `--spp`, `--width` and `--height`, which override the [render] keys of the same names.
fn apply_size_flags(
    desc: &mut SceneDesc,
    spp: Option<u32>,
    width: Option<u32>,
    height: Option<u32>,
) -> Result<()> {
    if let Some(s) = positive("spp", spp, 1 << 24)? {
        desc.render.spp = s;
    }
    if let Some(w) = positive("width", width, 16384)? {
        desc.render.width = w;
    }
    if let Some(h) = positive("height", height, 16384)? {
        desc.render.height = h;
    }
    Ok(())
}

fn positive(name: &str, v: Option<u32>, max: u32) -> Result<Option<u32>> {
    match v {
        Some(0) => bail!("--{name} must be at least 1"),
        Some(x) if x > max => bail!("--{name} {x} is larger than the limit {max}"),
        other => Ok(other),
    }
}

fn cmd_render(a: &RenderArgs) -> Result<()> {
    let mut desc = load_desc(a.scene.as_deref())?;
    if let Some(s) = positive("spp", a.spp, 1 << 24)? {
        desc.render.spp = s;
    }
    let target_error = target_error_arg(a.target_error)?;
    if target_error.is_some() && a.spp.is_none() {
        desc.render.spp = TARGET_ERROR_SPP_CAP;
    }
    if let Some(w) = positive("width", a.width, 16384)? {
        desc.render.width = w;
    }
    if let Some(h) = positive("height", a.height, 16384)? {
        desc.render.height = h;
    }
    if let Some(s) = a.seed {
        desc.render.seed = s;
    }
    apply_estimator_flags(&mut desc, a)?;
    if let Some(o) = &a.only {
        desc.render.only = Some(verity::scene::desc::Only::parse(o).map_err(anyhow::Error::msg)?);
    }
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let time_limit = match a.time_limit {
        Some(t) if !(t > 0.0 && t.is_finite()) => {
            bail!("--time-limit must be a positive number of seconds, not {t}")
        }
        t => t.map(Duration::from_secs_f64),
    };
    let scene = Scene::build(&desc)?;
    if let Some(only) = &scene.render.only {
        check_only(only, &scene)?;
    }
    if !a.quiet {
        for n in &scene.notes {
            eprintln!("note: {n}");
        }
    }
    if a.verbose {
        print_settings(&scene);
    }
    let out = match &a.output {
        Some(o) => o.clone(),
        None => match &a.scene {
            Some(p) => PathBuf::from(p.file_stem().context("the scene path has no file name")?),
            None => PathBuf::from("showcase"),
        },
    };
    check_output_folder(&out)?;
    let opts = RenderOptions {
        threads: a.threads,
        samples: a.samples.clone().unwrap_or(0..u64::from(scene.render.spp)),
        progress: !a.quiet,
        time_limit,
    };
    install_interrupt_handler();
    if !a.quiet {
        eprintln!(
            "rendering {}x{}, samples {}..{} of every pixel (Ctrl-C stops after the current pass and writes what is done)",
            scene.render.width, scene.render.height, opts.samples.start, opts.samples.end
        );
    }
    if let Some(addr) = &a.tev {
        check_tev_address(addr)?;
    }
    let ctl = RenderControl {
        target_error,
        on_pass: a
            .tev
            .as_deref()
            .and_then(|addr| tev_hook(addr, &out, &scene)),
        ..RenderControl::default()
    };
    let result = render_with(&scene, &opts, &ctl, &INTERRUPTED);
    let image = verity::output::to_image(&scene, &result, opts.samples.start);
    let (exr, png) = verity::output::write_outputs(&image, verity::output::encoding(&scene), &out)?;
    if result.stats.nonfinite_samples > 0 {
        let ex: Vec<String> = result
            .stats
            .nonfinite_examples
            .iter()
            .map(|(x, y, s)| format!("pixel {x},{y} sample {s}"))
            .collect();
        eprintln!(
            "warning: {} samples were NaN or infinite and were left out (not blacked out); first: {}",
            result.stats.nonfinite_samples,
            ex.join("; ")
        );
        if let Some((x, y, s)) = result.stats.nonfinite_examples.first() {
            eprintln!(
                "  replay one with: verity render {} --pixel {x},{y} --sample {s} (and the same --spp/--width/--height/--seed)",
                a.scene
                    .as_deref()
                    .map_or("".into(), |p| p.display().to_string())
            );
        }
    }
    if !a.quiet {
        let s = &result.stats;
        let conv = result.film.convergence();
        if result.film.pixels.iter().all(|p| p.n >= 2) {
            eprintln!(
                "relative standard error per pixel: median {:.2}%, 99th percentile {:.2}%, {:.0}% of pixels at or below 1%",
                conv.median * 100.0,
                conv.p99 * 100.0,
                conv.within_1_percent * 100.0
            );
        } else {
            // One sample has no variance to estimate: say so rather than print 0%.
            eprintln!(
                "relative standard error per pixel: not estimated (it needs at least 2 samples per pixel)"
            );
        }
        eprintln!(
            "wrote {} and {} ({}x{}, {} spp{}, {:.2} s, {:.2} Mrays/s)",
            exr.display(),
            png.display(),
            scene.render.width,
            scene.render.height,
            if s.spp_done == opts.samples.end - opts.samples.start {
                s.spp_done.to_string()
            } else {
                format!(
                    "{} of {} (samples {}..{})",
                    s.spp_done,
                    opts.samples.end - opts.samples.start,
                    opts.samples.start,
                    opts.samples.start + s.spp_done
                )
            },
            if s.stopped_early {
                " (stopped early)"
            } else {
                ""
            },
            s.seconds,
            s.rays() as f64 / s.seconds / 1e6
        );
        if let Some(only) = &scene.render.only {
            eprintln!(
                "  (the image holds only the light --only {} keeps)",
                only.word()
            );
        }
        if let Some(e) = target_error {
            report_target_error(&result, e);
        }
    }
    Ok(())
}

/// Refuses an `--only` that cannot apply to this scene: a light it does not have, or the
/// raster integrator (which has no paths to take apart).
fn check_only(only: &verity::scene::desc::Only, scene: &Scene) -> Result<()> {
    if scene.render.integrator != verity::scene::desc::IntegratorKind::Path {
        bail!(
            "--only takes the path integrator's light apart; this scene has [render] integrator = \"raster\" (remove the key or --only)"
        );
    }
    let n = scene.lights.len();
    if let Some(&l) = only.lights.iter().find(|&&l| l >= n) {
        if n == 0 {
            bail!("--only light={}: the scene has no lights", l + 1);
        }
        bail!(
            "--only light={}: the scene has {n} light(s), numbered 1 to {n} (its [[light]] tables in file order, then the imported glTF lights)",
            l + 1
        );
    }
    Ok(())
}

/// Refuses a `--tev` value that is not HOST:PORT (e.g. a scene file that --tev took).
fn check_tev_address(addr: &str) -> Result<()> {
    let port = addr
        .rsplit_once(':')
        .map(|(host, port)| (host, port.parse::<u16>()));
    match port {
        Some((host, Ok(p))) if !host.is_empty() && p > 0 => Ok(()),
        _ => bail!(
            "--tev takes HOST:PORT, e.g. {}, not `{addr}` (give the scene before --tev, or the address after it)",
            verity::tev::DEFAULT_ADDRESS
        ),
    }
}

/// `render --tev`: a pass hook that streams the film to tev; None (with a warning) when
/// tev cannot be reached. A send that fails later warns once and stops the streaming.
fn tev_hook(address: &str, out: &Path, scene: &Scene) -> Option<verity::render::PassHook> {
    let name = out
        .file_stem()
        .map_or("verity".into(), |s| s.to_string_lossy().into_owned());
    let (w, h) = (scene.render.width as usize, scene.render.height as usize);
    match verity::tev::Tev::connect(address, &name, w, h) {
        Ok(tev) => {
            let tev = std::sync::Mutex::new(Some(tev));
            let address = address.to_string();
            Some(verity::render::PassHook(std::sync::Arc::new(
                move |film: &verity::film::Film, _spp: u64| {
                    let Ok(mut guard) = tev.lock() else {
                        return;
                    };
                    if let Some(t) = guard.as_mut()
                        && let Err(e) = t.update(film)
                    {
                        eprintln!(
                            "warning: tev at {address} went away ({e}); rendering on without it"
                        );
                        *guard = None;
                    }
                },
            )))
        }
        Err(e) => {
            eprintln!("warning: {e}; rendering without the live preview");
            None
        }
    }
}

/// `render --pixel X,Y --sample N`: the sample's radiance (and path), no files.
fn cmd_replay(a: &RenderArgs) -> Result<()> {
    let mut desc = load_desc(a.scene.as_deref())?;
    apply_size_flags(&mut desc, a.spp, a.width, a.height)?;
    if let Some(s) = a.seed {
        desc.render.seed = s;
    }
    apply_estimator_flags(&mut desc, a)?;
    let scene = Scene::build(&desc)?;
    let (Some((x, y)), Some(n)) = (a.pixel, a.sample) else {
        bail!("--pixel X,Y and --sample N go together");
    };
    let r = verity::replay::replay(&scene, x, y, n).map_err(anyhow::Error::msg)?;
    print!("{}", verity::replay::describe(&r));
    Ok(())
}

/// `merge A.exr B.exr ... -o OUT`.
fn cmd_merge(a: &MergeArgs) -> Result<()> {
    let merged = verity::merge::merge_files(&a.inputs)?;
    let encoding = verity::merge::recorded_encoding(&merged).unwrap_or_else(|| {
        eprintln!(
            "note: the shards record no PNG gamma (rendered before it was recorded): using 2.2"
        );
        verity::image::png::Encoding::Gamma(2.2)
    });
    let (exr, png) = verity::output::write_outputs(&merged, encoding, &a.output)?;
    if !a.quiet {
        let ranges = verity::merge::sample_ranges(&merged).map_err(anyhow::Error::msg)?;
        let counts = merged.sample_count.as_deref().unwrap_or_default();
        let (lo, hi) = counts.iter().fold((f32::INFINITY, 0.0f32), |(lo, hi), &c| {
            (lo.min(c), hi.max(c))
        });
        eprintln!(
            "merged {} files: samples {} ({} to {} per pixel); wrote {} and {}",
            a.inputs.len(),
            verity::merge::ranges_text(&ranges),
            lo,
            hi,
            exr.display(),
            png.display()
        );
        if merged.meta.nonfinite_samples > 0 {
            eprintln!(
                "warning: the shards left out {} NaN or infinite samples in all (see each shard's warning)",
                merged.meta.nonfinite_samples
            );
        }
    }
    Ok(())
}

/// The per-pixel cap of `render --target-error` without --spp.
const TARGET_ERROR_SPP_CAP: u32 = 1 << 16;

fn target_error_arg(e: Option<f64>) -> Result<Option<f64>> {
    match e {
        Some(e) if !(e > 0.0 && e.is_finite()) => {
            bail!("--target-error must be a positive relative error (e.g. 0.01), not {e}")
        }
        e => Ok(e),
    }
}

/// `render -v`: the plan of the path integrator, or the raster settings.
fn print_settings(scene: &Scene) {
    match verity::render::Settings::of(scene) {
        verity::render::Settings::Path(plan) => eprint!("{plan}"),
        verity::render::Settings::Raster(r) => eprintln!("raster model: {r:?}"),
    }
}

/// After `render --target-error`: where the samples went and the error estimate.
fn report_target_error(result: &verity::render::RenderResult, e: f64) {
    let film = &result.film;
    let counts: Vec<u64> = film.pixels.iter().map(|p| p.n).collect();
    let converged = film
        .pixels
        .iter()
        .filter(|p| verity::render::pixel_rel_error(p) <= e)
        .count();
    let (lo, hi) = (
        counts.iter().min().copied().unwrap_or(0),
        counts.iter().max().copied().unwrap_or(0),
    );
    let mean = counts.iter().sum::<u64>() as f64 / counts.len().max(1) as f64;
    eprintln!(
        "target error {e}: {converged} of {} pixels converged; samples per pixel {lo}..{hi} (mean {mean:.1}); estimated relative standard error of the image {:.3e}",
        counts.len(),
        verity::render::image_rel_error(film)
    );
}

/// `bench --rays` and `bench --skips`.
fn cmd_bench_extra(a: &BenchArgs) -> Result<()> {
    use verity::bench::{rays, skips};
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    let write = |name: &str, text: &str| -> Result<()> {
        let p = a.output.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    if a.rays {
        if a.scenes.len() > 1 {
            bail!("--rays takes at most one scene");
        }
        let mut desc = load_desc(a.scenes.first().map(PathBuf::as_path))?;
        if let Some(w) = positive("width", a.width, 16384)? {
            desc.render.width = w;
        }
        if let Some(h) = positive("height", a.height, 16384)? {
            desc.render.height = h;
        }
        desc.render.spp = desc.render.spp.max(2);
        let scene = Scene::build(&desc)?;
        let r = rays::measure(&scene, a.spp.unwrap_or(4), a.repeats, !a.quiet)
            .context("the scene has no triangles for bare obvhs")?;
        let md = rays::markdown(&r);
        print!("{md}");
        write("rays.md", &md)?;
        write("rays.json", &serde_json::to_string_pretty(&r)?)?;
    } else {
        let rows = skips::measure(a.spp.unwrap_or(64), a.threads, a.repeats, !a.quiet)?;
        let md = skips::markdown(&rows);
        print!("{md}");
        write("skips.md", &md)?;
        write("skips.json", &serde_json::to_string_pretty(&rows)?)?;
    }
    Ok(())
}

fn cmd_bench(a: &BenchArgs) -> Result<()> {
    use verity::bench::{self, BenchConfig, BenchOptions, ReferenceSource};
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    if !(a.max_seconds > 0.0) {
        bail!("--max-seconds must be positive");
    }
    if a.max_spp == 0 || a.reference_spp < 2 {
        bail!("--max-spp must be at least 1 and --reference-spp at least 2");
    }
    if a.rays || a.skips {
        return cmd_bench_extra(a);
    }
    let scenes = if a.scenes.is_empty() {
        bench::suite()?
    } else {
        a.scenes.clone()
    };
    if a.reference.is_some() && scenes.len() != 1 {
        bail!("--reference takes one scene; {} given", scenes.len());
    }
    let configs: Vec<BenchConfig> = a
        .configs
        .iter()
        .map(|c| BenchConfig::parse(c))
        .collect::<Result<_>>()?;
    let opts = BenchOptions {
        threads: a.threads,
        max_seconds: a.max_seconds,
        max_spp: a.max_spp,
        reference: match &a.reference {
            Some(p) => ReferenceSource::File(p.clone()),
            None => ReferenceSource::Render {
                spp: a.reference_spp,
            },
        },
        baseline: a.baseline.clone(),
        target_rmse: a.target_rmse,
        verbose: !a.quiet,
        cost_rounds: a.cost_rounds,
    };
    let interrupted = AtomicBool::new(false);
    let mut runs = Vec::new();
    for path in &scenes {
        let mut desc = SceneDesc::load(path)?;
        if let Some(w) = positive("width", a.width, 16384)? {
            desc.render.width = w;
        }
        if let Some(h) = positive("height", a.height, 16384)? {
            desc.render.height = h;
        }
        let cs = if configs.is_empty() {
            bench::default_configs(&desc)
        } else {
            configs.clone()
        };
        let name = path
            .file_stem()
            .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
        runs.push(bench::run_scene(&name, &desc, &cs, &opts, &interrupted)?);
        // Write after every scene: a long suite leaves its results so far.
        bench::write_outputs(&runs, &a.output)?;
    }
    print!("{}", bench::markdown(&runs));
    println!(
        "wrote {0}/bench.csv, bench.json, bench.png and summary.md",
        a.output.display()
    );
    Ok(())
}

fn cmd_validate(a: &ValidateArgs) -> Result<()> {
    let mut desc = load_desc(a.scene.as_deref())?;
    apply_size_flags(&mut desc, a.spp, a.width, a.height)?;
    if a.threads == Some(0) {
        bail!("--threads must be at least 1");
    }
    let out_dir = match &a.output {
        Some(o) => o.clone(),
        None => {
            let stem = match &a.scene {
                Some(p) => p
                    .file_stem()
                    .context("the scene path has no file name")?
                    .to_string_lossy()
                    .into_owned(),
                None => "showcase".into(),
            };
            PathBuf::from(format!("{stem}-validate"))
        }
    };
    let opts = verity::validate::ValidateOptions {
        out_dir: out_dir.clone(),
        threads: a.threads,
        progress: true,
    };
    let report = verity::validate::validate(&desc, &opts, &AtomicBool::new(false))?;
    print!("{}", verity::validate::markdown_table(&report));
    for n in &report.notes {
        println!("note: {n}");
    }
    println!();
    println!(
        "wrote {}/report.md, report.json, path.exr, raster.exr and one PNG per row",
        out_dir.display()
    );
    println!("{}", verity::validate::hint(&out_dir));
    Ok(())
}

/// The error and its causes, leaving out a cause whose text the message already contains.
fn error_chain(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg = format!("{msg}: {c}");
        }
    }
    msg
}

/// Refuses an output name whose folder does not exist, before any rendering is done.
fn check_output_folder(out: &Path) -> Result<()> {
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        bail!(
            "cannot write {}: the folder {} does not exist",
            out.display(),
            dir.display()
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Render(a) if a.pixel.is_some() => cmd_replay(a),
        Command::Render(a) => cmd_render(a),
        Command::Compare(a) => return ExitCode::from(verity::compare::run(a) as u8),
        Command::Diagnose(a) => return ExitCode::from(verity::diagnose::run(a) as u8),
        Command::Validate(a) => cmd_validate(a),
        Command::Merge(a) => cmd_merge(a),
        Command::Bench(a) => cmd_bench(a),
    };
    match result {
        // Interrupted, and what was done is written: the usual exit status of SIGINT.
        Ok(()) if INTERRUPTED.load(Ordering::SeqCst) => ExitCode::from(130),
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}
