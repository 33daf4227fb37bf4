//! The `verity` command line: render, compare, validate (and, as they arrive, bench, merge).
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};

use verity::render::{RenderOptions, render};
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
    Render(RenderArgs),
    /// Compare an image against a reference: metrics, heatmap, CI thresholds.
    Compare(verity::compare::CompareArgs),
    /// Render ground truth and the raster model of a scene and report what each
    /// approximation costs (DIR/report.md, report.json, one PNG per row, path.exr, raster.exr).
    Validate(ValidateArgs),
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
    /// Worker threads (default: all cores).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// Stop after this many seconds and write what is done (SampleCount says how much).
    #[arg(long, value_name = "SECONDS")]
    time_limit: Option<f64>,
    /// No progress bar and no summary.
    #[arg(short, long)]
    quiet: bool,
}

fn load_desc(scene: Option<&Path>) -> Result<SceneDesc> {
    Ok(match scene {
        Some(p) => SceneDesc::load(p)?,
        None => builtin::showcase_desc()?,
    })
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
    if let Some(w) = positive("width", a.width, 16384)? {
        desc.render.width = w;
    }
    if let Some(h) = positive("height", a.height, 16384)? {
        desc.render.height = h;
    }
    if let Some(s) = a.seed {
        desc.render.seed = s;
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
    if !a.quiet {
        for n in &scene.notes {
            eprintln!("note: {n}");
        }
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
        samples: 0..u64::from(scene.render.spp),
        progress: !a.quiet,
        time_limit,
    };
    let interrupted = AtomicBool::new(false);
    let result = render(&scene, &opts, &interrupted);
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
    }
    if !a.quiet {
        let s = &result.stats;
        let conv = result.film.convergence();
        eprintln!(
            "relative standard error per pixel: median {:.2}%, 99th percentile {:.2}%, {:.0}% of pixels at or below 1%",
            conv.median * 100.0,
            conv.p99 * 100.0,
            conv.within_1_percent * 100.0
        );
        eprintln!(
            "wrote {} and {} ({}x{}, {} spp{}, {:.2} s, {:.2} Mrays/s)",
            exr.display(),
            png.display(),
            scene.render.width,
            scene.render.height,
            s.spp_done,
            if s.stopped_early {
                " (stopped early)"
            } else {
                ""
            },
            s.seconds,
            s.rays() as f64 / s.seconds / 1e6
        );
    }
    Ok(())
}

fn cmd_validate(a: &ValidateArgs) -> Result<()> {
    let mut desc = load_desc(a.scene.as_deref())?;
    if let Some(s) = positive("spp", a.spp, 1 << 24)? {
        desc.render.spp = s;
    }
    if let Some(w) = positive("width", a.width, 16384)? {
        desc.render.width = w;
    }
    if let Some(h) = positive("height", a.height, 16384)? {
        desc.render.height = h;
    }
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
        Command::Render(a) => cmd_render(a),
        Command::Compare(a) => return ExitCode::from(verity::compare::run(a) as u8),
        Command::Validate(a) => cmd_validate(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", error_chain(&e));
            ExitCode::FAILURE
        }
    }
}
