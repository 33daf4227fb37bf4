//! `verity validate [SCENE] [-o DIR]`: what each approximation of the raster model costs on
//! one scene. Every row is a variant of the scene, rendered by both integrators (same seed,
//! camera and pixel samples) and measured raster against path, as `verity compare
//! DIR/raster.exr DIR/path.exr` would measure it.
//!
//! | row | the variant (both integrators) | shows |
//! |---|---|---|
//! | whole model | the scene as given | the total error of the model |
//! | direct light only | `max_depth = 1` (if the scene's is more) | against the whole model: the cost of the light that scattered more than once, between surfaces and in the fog, which no term of the model holds |
//! | light k alone | only light k; no environment, no medium; `max_depth = 1` | that light's model (falloff, closest point, missing shadows) |
//! | line light k, closest point / analytic | only light k, with each `line_light`; `max_depth = 1` | the closest-point approximation against the closed form |
//! | environment alone | no lights, no medium; `max_depth = 1` (if the environment is not black) | the unoccluded ambient term |
//! | fog off | no medium (if the scene has one) | the surfaces' share of the error |
//! | fog only | no lights, the medium (if it has one and the environment is not black) | the fog colour blend |
//! | light leg through fog | `light_attenuation` flipped (if it has a medium) | ignoring, or including, fog between light and surface |
//! | emitting surfaces alone | no lights, no environment, no medium; `max_depth = 1` (if a material has `emission`) | the raster model shows emission and lights nothing with it |
//! | shadows on / off | `[raster] shadows` flipped (if the scene has lights) | against the whole model: the cost of missing shadows |
//!
//! Rows that isolate a light source (light k alone, environment alone, fog only) leave the
//! emitting surfaces dark. Those that isolate a light's or the environment's model render
//! its direct light alone (`max_depth = 1`): at the scene's depth the light it brings
//! after more bounces, which the model has no term for, was counted as that model's error
//! (the showcase's spot alone read -27% where its falloff is off by +0.3%). "fog only"
//! keeps the scene's depth: the model's fog colour stands in for all the light the fog
//! scatters, multiple scattering included.
//!
//! | file | what |
//! |---|---|
//! | `report.md`, `report.json` | per row: RMSE, relMSE, max abs error (and the rest of compare's metrics), the mean of each image, the noise floor |
//! | `NN-name.png` | per row: ground truth \| raster model \| heatmap of the mean abs error (both images encoded with the scene's `gamma`) |
//! | `path.exr`, `raster.exr` | the whole scene by each integrator (linear, with variance and AOVs) |
//! | `index.html` (+ `path.png`, `raster.png`, `error.png`, `flip.png`) | the HTML report ([`crate::report`]): images, slider, tables, pixel inspector, HDR-FLIP |
//!
//! The "noise" column is the RMSE that the Monte Carlo noise of the difference alone would
//! give, sqrt(mean of the variances of the pixel means of raster - path): an error near it
//! is not measured yet (take more samples), one well above it is the model's. The ground
//! truth is rendered paired with the raster model ([`render_paired`]): both take the same
//! pixel samples (but within half a pixel of the image of a light in fog, where the path's
//! jitter is mixed about it), so the noise they share, the pixel jitter's at edges, cancels
//! in the difference. The sum of the two images' variances counted it twice: where the truth has
//! little noise of its own (a light's direct light on surfaces) it overstated the floor
//! five to ten times (the showcase's spot alone: 0.0102 against an error of 0.0023).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use glam::DVec3;
use serde::Serialize;

use crate::film::Film;
use crate::image::heatmap::write_heatmap;
use crate::image::metrics::{self, Metrics};
use crate::image::png::{Encoding, encode_clamped, read_png_image, write_png_rgb8};
use crate::image::{ImageError, exr};
use crate::output;
use crate::render::{RenderOptions, RenderResult, render, render_paired};
use crate::scene::desc::{IntegratorKind, LightDesc, RasterLineLight};
use crate::scene::{Scene, SceneDesc, SceneError};

/// How to run a validation.
#[derive(Clone, Debug)]
pub struct ValidateOptions {
    /// The folder the report and images go to (created if missing).
    pub out_dir: PathBuf,
    /// Worker threads (None: all cores).
    pub threads: Option<usize>,
    /// Say on stderr which row is rendering.
    pub progress: bool,
}

/// One variant of the scene to render with both integrators.
#[derive(Clone, Debug)]
pub struct Variant {
    /// The row's name in the report.
    pub name: String,
    /// What the variant changes, one phrase.
    pub what: String,
    /// The file name stem of its side-by-side PNG.
    pub slug: String,
    /// The scene (its integrator is set per render).
    pub desc: SceneDesc,
    /// It changes only `[raster]` keys of the whole scene, so its ground truth is the
    /// whole model's (rendered once, paired with each such row's raster model).
    pub raster_only: bool,
}

/// One measured row of the report.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub name: String,
    pub what: String,
    /// The side-by-side PNG, relative to the report's folder.
    pub image: String,
    /// Raster (test) against path (reference), linear values as stored.
    pub metrics: Metrics,
    /// The mean of each image per channel.
    pub mean_path: [f64; 3],
    pub mean_raster: [f64; 3],
    /// (mean raster - mean path) / mean path, channels averaged first; 0 when both are 0,
    /// None (null) when only the ground truth is black.
    pub relative_bias: Option<f64>,
    /// The RMSE the noise of the difference alone would give: sqrt of the mean over
    /// pixels and channels of the variance of the pixel mean of (raster - path), sample by
    /// sample (the two take the same pixel samples, so the noise they share cancels).
    pub noise_rmse: f64,
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// The scene file as named.
    pub scene: String,
    pub width: u32,
    pub height: u32,
    pub spp: u32,
    pub seed: u64,
    pub rows: Vec<Row>,
    /// Rows left out and why, and other remarks.
    pub notes: Vec<String>,
}

/// Why a validation could not finish.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    #[error(transparent)]
    Scene(#[from] SceneError),
    #[error(transparent)]
    Image(#[from] ImageError),
    #[error(transparent)]
    Metrics(#[from] metrics::MetricsError),
    #[error("cannot write {path}: {message}")]
    Io { path: PathBuf, message: String },
}

fn io_error(path: &Path, e: impl std::fmt::Display) -> ValidateError {
    ValidateError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

fn kind_name(l: &LightDesc) -> &'static str {
    match l {
        LightDesc::Point { .. } => "point",
        LightDesc::Spot { .. } => "spot",
        LightDesc::Line { a, b, .. } if a == b => "line of zero length",
        LightDesc::Line { .. } => "line",
        LightDesc::Directional { .. } => "directional",
    }
}

/// The rows of a scene's report, and notes on the rows left out.
pub fn variants(desc: &SceneDesc) -> (Vec<Variant>, Vec<String>) {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let mut push = |name: String, what: String, slug: String, d: SceneDesc, raster_only: bool| {
        let slug = format!("{:02}-{slug}", rows.len() + 1);
        rows.push(Variant {
            name,
            what,
            slug,
            desc: d,
            raster_only,
        });
    };
    push(
        "whole model".into(),
        "the scene as given".into(),
        "whole".into(),
        desc.clone(),
        false,
    );
    // The light that scattered once, which is what a raster model's terms stand for; the
    // rows that isolate one source below are made of it too, so that light that scattered
    // more (between surfaces, in the fog) is not charged to a light's falloff.
    let deeper = desc.render.max_depth > 1;
    let direct = |d: &mut SceneDesc| d.render.max_depth = 1;
    let depth_note = if deeper { "; max_depth = 1" } else { "" };
    if deeper {
        let mut d = desc.clone();
        direct(&mut d);
        let between = if desc.medium.is_some() {
            "between surfaces and in the fog"
        } else {
            "between surfaces"
        };
        push(
            "direct light only".into(),
            format!(
                "max_depth = 1: against the whole model, the cost of the light that scattered more than once ({between})"
            ),
            "direct".into(),
            d,
            false,
        );
    }

    // Rows that isolate one light source leave the emitting surfaces dark.
    let emits = desc
        .materials
        .iter()
        .any(|m| m.emission.max_element() > 0.0);
    let dark = |d: &mut SceneDesc| {
        for m in &mut d.materials {
            m.emission = DVec3::ZERO;
        }
    };

    // Each light alone, in the dark and without fog; a line light with both models.
    let alone = |k: usize| {
        let mut d = desc.clone();
        d.lights = vec![desc.lights[k].clone()];
        d.environment = DVec3::ZERO;
        d.medium = None;
        dark(&mut d);
        direct(&mut d);
        d
    };
    for (k, l) in desc.lights.iter().enumerate() {
        let n = k + 1;
        let kind = kind_name(l);
        if matches!(l, LightDesc::Line { a, b, .. } if a != b) {
            for (mode, label, slug) in [
                (
                    RasterLineLight::ClosestPoint,
                    "closest point",
                    "closest-point",
                ),
                (RasterLineLight::Analytic, "analytic", "analytic"),
            ] {
                let mut d = alone(k);
                d.raster.line_light = mode;
                push(
                    format!("line light {n}, {label}"),
                    format!(
                        "only light {n}, line_light = \"{}\"{depth_note}",
                        slug.replace('-', "_")
                    ),
                    format!("light-{n}-line-{slug}"),
                    d,
                    false,
                );
            }
        } else {
            push(
                format!("light {n} ({kind}) alone"),
                format!("only light {n}; no environment, no medium{depth_note}"),
                format!("light-{n}-{}", kind.replace(' ', "-")),
                alone(k),
                false,
            );
        }
    }
    if desc.lights.is_empty() {
        notes.push("no light rows: the scene has no [[light]]".into());
    }

    // Emitting surfaces alone: the raster model shows their emission and lights nothing.
    if emits {
        let mut d = desc.clone();
        d.lights.clear();
        d.environment = DVec3::ZERO;
        d.medium = None;
        direct(&mut d);
        push(
            "emitting surfaces alone".into(),
            format!(
                "no lights, no environment, no medium{depth_note}: the raster model lights nothing with emission"
            ),
            "emitters".into(),
            d,
            false,
        );
    }

    // The environment alone.
    let has_env = desc.environment.max_element() > 0.0;
    if has_env {
        let mut d = desc.clone();
        d.lights.clear();
        d.medium = None;
        dark(&mut d);
        direct(&mut d);
        push(
            "environment alone".into(),
            format!("no lights, no medium{depth_note}: the ambient term"),
            "environment".into(),
            d,
            false,
        );
    }

    // Fog on and off, and the light's leg through it.
    match &desc.medium {
        None => notes.push(
            "fog rows skipped: the scene has no [medium] (fog off, fog only, light leg through fog)"
                .into(),
        ),
        Some(_) => {
            let mut d = desc.clone();
            d.medium = None;
            push(
                "fog off".into(),
                "no medium in either".into(),
                "fog-off".into(),
                d,
                false,
            );
            if has_env {
                let mut d = desc.clone();
                d.lights.clear();
                dark(&mut d);
                push(
                    "fog only".into(),
                    "no lights: the fog blend under the environment".into(),
                    "fog-only".into(),
                    d,
                    false,
                );
            } else {
                notes.push("\"fog only\" skipped: the environment is black, so the image would be".to_string() + " black");
            }
            if !desc.lights.is_empty() {
                let mut d = desc.clone();
                d.raster.light_attenuation = !desc.raster.light_attenuation;
                push(
                    "light leg through fog".into(),
                    format!("light_attenuation = {}", d.raster.light_attenuation),
                    "light-leg".into(),
                    d,
                    true,
                );
            }
        }
    }
    // Shadows, which a rasterizer leaves out or takes from shadow maps: the model with its
    // `shadows` flipped (a perfect shadow map: one shadow ray per light).
    if !desc.lights.is_empty() {
        let mut d = desc.clone();
        d.raster.shadows = !desc.raster.shadows;
        push(
            format!("shadows {}", if d.raster.shadows { "on" } else { "off" }),
            format!(
                "[raster] shadows = {}: against the whole model, the cost of {} shadows",
                d.raster.shadows,
                if d.raster.shadows { "no" } else { "the" }
            ),
            "shadows".into(),
            d,
            true,
        );
    }
    if desc.materials.iter().any(|m| m.gltf.is_some()) {
        notes.push(
            "the glTF BRDF is single-scattering in both integrators (the specification's): \
             the energy its microfacets lose (a white metal of roughness 1 reflects 1 - ln 2 \
             at normal incidence) is in neither image, so no row can show it; tests/it/pbr.rs \
             measures it with furnaces"
                .into(),
        );
    }
    (rows, notes)
}

/// The scene of a variant for one integrator.
fn build(desc: &SceneDesc, integrator: IntegratorKind) -> Result<Scene, SceneError> {
    let mut d = desc.clone();
    d.render.integrator = integrator;
    Scene::build(&d)
}

fn mean(values: &[[f32; 3]]) -> [f64; 3] {
    let mut acc = [0.0f64; 3];
    for v in values {
        for c in 0..3 {
            acc[c] += f64::from(v[c]);
        }
    }
    acc.map(|a| a / values.len().max(1) as f64)
}

/// Renders every row and writes the report's files; returns the report.
pub fn validate(
    desc: &SceneDesc,
    opts: &ValidateOptions,
    interrupted: &AtomicBool,
) -> Result<Report, ValidateError> {
    let (variants, notes) = variants(desc);

    // Build every scene first: a scene that cannot be built fails before any rendering.
    let scenes = variants
        .iter()
        .map(|v| {
            Ok((
                build(&v.desc, IntegratorKind::Path)?,
                build(&v.desc, IntegratorKind::Raster)?,
            ))
        })
        .collect::<Result<Vec<_>, SceneError>>()?;
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| io_error(&opts.out_dir, e))?;

    let render_opts = |scene: &Scene| RenderOptions {
        threads: opts.threads,
        samples: 0..u64::from(scene.render.spp),
        progress: opts.progress,
        time_limit: None,
    };
    // The rows that change only the raster model share the whole model's ground truth: it
    // is rendered once, paired with each of their raster models (the difference of each).
    let shared: Vec<usize> = (1..variants.len())
        .filter(|&i| variants[i].raster_only)
        .collect();
    let mut whole: Option<(RenderResult, Vec<Film>)> = None;
    let mut rows = Vec::new();
    for (i, (v, (path_scene, raster_scene))) in variants.iter().zip(&scenes).enumerate() {
        if opts.progress {
            eprintln!("row {}/{}: {} ({})", i + 1, variants.len(), v.name, v.what);
        }
        let own;
        let (path, diff) = match (&whole, shared.iter().position(|&j| j == i)) {
            (Some((path, diffs)), Some(k)) => (path, &diffs[k + 1]),
            _ => {
                let mut pairs = vec![raster_scene];
                if i == 0 {
                    pairs.extend(shared.iter().map(|&j| &scenes[j].1));
                }
                own = render_paired(path_scene, &pairs, &render_opts(path_scene), interrupted);
                if i == 0 {
                    whole = Some(own);
                    let (path, diffs) = whole.as_ref().expect("just set");
                    (path, &diffs[0])
                } else {
                    (&own.0, &own.1[0])
                }
            }
        };
        let raster = render(raster_scene, &render_opts(raster_scene), interrupted);
        if i == 0 {
            for (scene, result, name) in [
                (path_scene, path, "path"),
                (raster_scene, &raster, "raster"),
            ] {
                let image = output::to_image(scene, result, 0);
                exr::write_exr(opts.out_dir.join(format!("{name}.exr")), &image)?;
            }
        }
        let png = format!("{}.png", v.slug);
        rows.push(measure(v, path, &raster, diff, &png)?);
        side_by_side(
            &opts.out_dir,
            &png,
            path,
            &raster,
            output::encoding(path_scene),
        )?;
    }

    let r = &desc.render;
    let report = Report {
        scene: desc.file.display().to_string(),
        width: r.width,
        height: r.height,
        spp: r.spp,
        seed: r.seed,
        rows,
        notes,
    };
    let md_path = opts.out_dir.join("report.md");
    std::fs::write(&md_path, markdown(&report, &opts.out_dir))
        .map_err(|e| io_error(&md_path, e))?;
    let json_path = opts.out_dir.join("report.json");
    let json = serde_json::to_string_pretty(&report).map_err(|e| io_error(&json_path, e))?;
    std::fs::write(&json_path, json + "\n").map_err(|e| io_error(&json_path, e))?;
    crate::report::validate_page(&report, &opts.out_dir, output::encoding(&scenes[0].1))?;
    Ok(report)
}

/// The metrics of one row: raster against path.
fn measure(
    v: &Variant,
    path: &RenderResult,
    raster: &RenderResult,
    diff: &Film,
    png: &str,
) -> Result<Row, ValidateError> {
    let (w, h) = (path.film.width, path.film.height);
    let (p, r) = (path.film.color(), raster.film.color());
    let m = metrics::compute(&r, &p, w, h, None)?;
    let (mean_path, mean_raster) = (mean(&p), mean(&r));
    let avg = |x: [f64; 3]| (x[0] + x[1] + x[2]) / 3.0;
    // The truth's image mean within 4 standard errors of 0 is black for the bias: a ratio
    // to it says nothing (an environment boxed in, seen by a stray path, gave +5.2e7%).
    let path_sigma = path
        .film
        .variance()
        .iter()
        .map(|v| v.iter().map(|&c| f64::from(c)).sum::<f64>() / 3.0)
        .sum::<f64>()
        .sqrt()
        / (w * h) as f64;
    let relative_bias = match (avg(mean_path), avg(mean_raster)) {
        (0.0, 0.0) => Some(0.0),
        (p, _) if p.abs() <= 4.0 * path_sigma => None,
        (p, r) => Some(r / p - 1.0),
    };
    // The noise floor: the variance of the difference's pixel means (both integrators took
    // the same pixel samples, so the jitter's noise they share cancels), averaged over
    // pixels and channels.
    let var: f64 = diff
        .variance()
        .iter()
        .map(|v| v.iter().map(|&c| f64::from(c)).sum::<f64>())
        .sum::<f64>()
        / (3 * w * h) as f64;
    Ok(Row {
        name: v.name.clone(),
        what: v.what.clone(),
        image: png.to_string(),
        metrics: m,
        mean_path,
        mean_raster,
        relative_bias,
        noise_rmse: var.sqrt(),
    })
}

/// Writes ground truth | raster model | heatmap as one PNG.
fn side_by_side(
    dir: &Path,
    name: &str,
    path: &RenderResult,
    raster: &RenderResult,
    encoding: Encoding,
) -> Result<(), ValidateError> {
    const GAP: usize = 4;
    const BACKGROUND: u8 = 48;
    let (w, h) = (path.film.width, path.film.height);
    let (p, r) = (path.film.color(), raster.film.color());

    // The heatmap, through a temporary file (heatmap.rs draws its colour bar into a file).
    let errors = metrics::per_pixel_error(&r, &p, w, h, None)?;
    let tmp = dir.join(format!(".{name}.heatmap.tmp.png"));
    let written = write_heatmap(&tmp, w, h, &errors, "mean abs error");
    let heat = written.and_then(|_| read_png_image(&tmp));
    let _ = std::fs::remove_file(&tmp);
    let heat = heat?;

    // The canvas: two images and the heatmap side by side, top-aligned.
    let width = 2 * (w + GAP) + heat.width;
    let height = h.max(heat.height);
    let mut rgb = vec![BACKGROUND; 3 * width * height];
    let mut blit = |x0: usize, pw: usize, ph: usize, pixels: &[[f32; 3]]| {
        for y in 0..ph {
            for x in 0..pw {
                let v = pixels[y * pw + x];
                let at = 3 * (y * width + x0 + x);
                for c in 0..3 {
                    rgb[at + c] = (v[c].clamp(0.0, 1.0) * 255.0).round() as u8;
                }
            }
        }
    };
    blit(0, w, h, &encode_clamped(&p, encoding));
    blit(w + GAP, w, h, &encode_clamped(&r, encoding));
    blit(2 * (w + GAP), heat.width, heat.height, &heat.pixels);
    Ok(write_png_rgb8(dir.join(name), width, height, &rgb)?)
}

/// A number for the table: 4 significant digits, exponent form outside [1e-3, 1e4).
fn num(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else if !x.is_finite() {
        format!("{x}")
    } else if (1e-3..1e4).contains(&x.abs()) {
        let decimals = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

/// The Markdown table of the rows.
pub fn markdown_table(report: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| row | RMSE | relMSE | max | mean path | mean raster | bias | noise | image |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
    let avg = |x: [f64; 3]| (x[0] + x[1] + x[2]) / 3.0;
    for r in &report.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.name,
            num(r.metrics.rmse),
            num(r.metrics.rel_mse),
            num(r.metrics.max_abs_error),
            num(avg(r.mean_path)),
            num(avg(r.mean_raster)),
            r.relative_bias
                .map_or("n/a (black truth)".to_string(), |b| format!(
                    "{:+.2}%",
                    100.0 * b
                )),
            num(r.noise_rmse),
            r.image
        );
    }
    s
}

/// The next step, for a user with a rasterizer.
pub fn hint(dir: &Path) -> String {
    let d = dir.display();
    format!(
        "compare your screenshot: verity compare shot.png {d}/raster.exr (shader bugs) and {d}/path.exr (approximation error)"
    )
}

/// The whole report.md.
pub fn markdown(report: &Report, dir: &Path) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# verity validate: {}\n", report.scene);
    let _ = writeln!(
        s,
        "{}x{}, {} spp, seed {}. Each row renders a variant of the scene with both integrators and \
         measures the raster model against the path-traced ground truth (linear values; mean and \
         bias average the channels; noise is the RMSE the noise of the difference alone would \
         give, the two having taken the same pixel samples).\n",
        report.width, report.height, report.spp, report.seed
    );
    s += &markdown_table(report);
    s += "\n| row | what the variant changes |\n|---|---|\n";
    for r in &report.rows {
        let _ = writeln!(s, "| {} | {} |", r.name, r.what);
    }
    if !report.notes.is_empty() {
        s += "\nNotes:\n\n";
        for n in &report.notes {
            let _ = writeln!(s, "- {n}");
        }
    }
    s += "\nEach image is ground truth | raster model | heatmap of the mean absolute error. \
          path.exr and raster.exr hold the whole scene.\n\n";
    let _ = writeln!(s, "{}", hint(dir));
    s
}
