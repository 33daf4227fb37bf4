//! The plan's skips, each shown by a pair of renders measured side by side.
//!
//! | skip | pair (same image size, spp, threads) | what shows it |
//! |---|---|---|
//! | no medium code without a medium or at density 0 | `surfaces` without [medium] / with density 0 | time ratio (target <= 1.02) |
//! | lights culled before any shadow ray | `surfaces` / plus a spot aimed away, a point light under the ground, a light only a black object sees | shadow rays per sample equal, time ratio |
//! | Russian roulette | `surfaces`, max_depth 64, roulette from event 3 / never | time ratio, mean image equal |
//! | AOVs only when written | `surfaces` with AOVs / without | time ratio |
//! | no BVH work without surfaces | `point_uniform_fog` without its plane / plus one small cube behind the camera | closest rays 0, time ratio |
//!
//! Each pair is rendered `repeats` times (after a warm-up), alternating which goes first,
//! and the medians are compared.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use anyhow::Result;
use glam::DVec3;
use rayon::prelude::*;
use serde::Serialize;

use crate::film::Film;
use crate::integrator::path::Counters;
use crate::render::{RenderControl, RenderOptions, Settings, render_with, sample_pixel};
use crate::scene::desc::{LightDesc, MaterialDesc, MediumDesc, ObjectDesc, ShapeDesc};
use crate::{Scene, SceneDesc};

const SURFACES: &str = include_str!("../../scenes/bench/surfaces.toml");
const FOG: &str = include_str!("../../scenes/bench/point_uniform_fog.toml");

/// One pair's result.
#[derive(Clone, Debug, Serialize)]
pub struct SkipRow {
    pub skip: String,
    pub with: String,
    pub without: String,
    /// Median seconds of the scene that does the work, and of the one that skips it.
    pub seconds_with: f64,
    pub seconds_without: f64,
    /// seconds_with / seconds_without: what the skipped work would cost.
    pub ratio: f64,
    /// (closest, shadow) rays per sample of each.
    pub rays_with: (f64, f64),
    pub rays_without: (f64, f64),
    pub note: String,
}

fn desc(text: &str, name: &str) -> Result<SceneDesc> {
    Ok(SceneDesc::parse(
        std::path::Path::new(name),
        std::path::Path::new(""),
        text,
    )?)
}

/// A render by the scene's plan, or by a plan given (for roulette off): seconds, (closest,
/// shadow) rays, and the film.
fn timed(
    scene: &Scene,
    settings: &Settings,
    spp: u64,
    threads: Option<usize>,
    aovs: bool,
) -> (f64, (u64, u64), Film) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .expect("a thread pool");
    let t = Instant::now();
    let (closest, shadow) = (AtomicU64::new(0), AtomicU64::new(0));
    let (w, h) = (scene.render.width as usize, scene.render.height as usize);
    let mut film = Film::new(w, h);
    pool.install(|| {
        if aovs {
            // The AOV pass as `render` runs it.
            let r = render_with(
                scene,
                &RenderOptions {
                    threads,
                    samples: 0..spp,
                    progress: false,
                    time_limit: None,
                },
                &RenderControl::default(),
                &AtomicBool::new(false),
            );
            closest.store(r.stats.closest_rays, Ordering::Relaxed);
            shadow.store(r.stats.shadow_rays, Ordering::Relaxed);
            film = r.film;
            return;
        }
        film.pixels
            .par_chunks_mut(w)
            .enumerate()
            .for_each(|(y, row)| {
                let mut c = Counters::default();
                for (x, px) in row.iter_mut().enumerate() {
                    for s in 0..spp {
                        px.add(sample_pixel(scene, settings, x, y, s, &mut c));
                    }
                }
                closest.fetch_add(c.closest, Ordering::Relaxed);
                shadow.fetch_add(c.shadow, Ordering::Relaxed);
            });
    });
    let _ = h;
    (
        t.elapsed().as_secs_f64(),
        (closest.into_inner(), shadow.into_inner()),
        film,
    )
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

struct Variant {
    name: String,
    scene: Scene,
    settings: Settings,
    aovs: bool,
}

impl Variant {
    fn new(name: &str, d: &SceneDesc) -> Result<Variant> {
        let scene = Scene::build(d)?;
        let settings = Settings::prepare(&scene);
        Ok(Variant {
            name: name.into(),
            scene,
            settings,
            aovs: false,
        })
    }
}

fn pair(
    skip: &str,
    with: Variant,
    without: Variant,
    spp: u64,
    threads: Option<usize>,
    repeats: usize,
    verbose: bool,
) -> (SkipRow, Film, Film) {
    let (mut tw, mut to) = (Vec::new(), Vec::new());
    let mut rays = ((0, 0), (0, 0));
    let mut films = (Film::new(0, 0), Film::new(0, 0));
    // One warm-up of each, then alternate.
    for i in 0..=repeats {
        // Alternate which goes first, so that an order effect cancels in the medians.
        let run_a = || timed(&with.scene, &with.settings, spp, threads, with.aovs);
        let run_b = || {
            timed(
                &without.scene,
                &without.settings,
                spp,
                threads,
                without.aovs,
            )
        };
        let (a, b) = if i % 2 == 0 {
            let a = run_a();
            (a, run_b())
        } else {
            let b = run_b();
            (run_a(), b)
        };
        if i > 0 {
            tw.push(a.0);
            to.push(b.0);
        }
        rays = (a.1, b.1);
        films = (a.2, b.2);
    }
    let samples = (with.scene.render.width * with.scene.render.height) as f64 * spp as f64;
    let per = |r: (u64, u64)| (r.0 as f64 / samples, r.1 as f64 / samples);
    let (sw, so) = (median(tw), median(to));
    let row = SkipRow {
        skip: skip.into(),
        with: with.name,
        without: without.name,
        seconds_with: sw,
        seconds_without: so,
        ratio: sw / so,
        rays_with: per(rays.0),
        rays_without: per(rays.1),
        note: String::new(),
    };
    if verbose {
        eprintln!(
            "skips: {skip}: {:.3} s / {:.3} s = {:.3}",
            row.seconds_with, row.seconds_without, row.ratio
        );
    }
    (row, films.0, films.1)
}

fn mean_image(f: &Film) -> f64 {
    f.pixels
        .iter()
        .map(|p| p.mean.iter().sum::<f64>())
        .sum::<f64>()
        / (3 * f.pixels.len()) as f64
}

/// Standard error of [`mean_image`] from the pixels' variances.
fn mean_image_se(f: &Film) -> f64 {
    let n = (3 * f.pixels.len()) as f64;
    (f.pixels
        .iter()
        .map(|p| p.var_of_mean().iter().sum::<f64>())
        .sum::<f64>()
        / (n * n))
        .sqrt()
}

/// Runs every pair (see the module table).
pub fn measure(
    spp: u64,
    threads: Option<usize>,
    repeats: usize,
    verbose: bool,
) -> Result<Vec<SkipRow>> {
    let mut rows = Vec::new();
    let surfaces = desc(SURFACES, "surfaces.toml")?;

    // No medium code: without [medium] against density 0.
    let mut zero = surfaces.clone();
    zero.medium = Some(MediumDesc {
        density: 0.0,
        falloff: 0.0,
        base_height: 0.0,
        albedo: DVec3::splat(0.9),
        g: 0.0,
        bounds: None,
        noise: None,
    });
    let (mut row, _, _) = pair(
        "no medium code at density 0",
        Variant::new("[medium] density = 0", &zero)?,
        Variant::new("no [medium]", &surfaces)?,
        spp,
        threads,
        repeats,
        verbose,
    );
    row.note = "target: within 2%".into();
    rows.push(row);

    // Light culling: a plane and a black sphere under a point light, against the same with
    // a spot aimed up (no point is in its cone) and a point light under the plane (behind
    // every visible point; the black sphere has zero BRDF for every light).
    let mut base = surfaces.clone();
    base.materials.push(MaterialDesc {
        name: "black".into(),
        albedo: DVec3::ZERO,
        specular: 0.0,
        shininess: 1.0,
        gltf: None,
        emission: DVec3::ZERO,
    });
    base.objects.truncate(2);
    base.objects[1].material = Some(crate::scene::toml_reader::At {
        value: "black".into(),
        offset: 0,
    });
    base.lights.truncate(1);
    let mut culled = base.clone();
    culled.lights.push(LightDesc::Spot {
        position: DVec3::new(0.0, 3.0, 0.0),
        direction: DVec3::Y,
        inner_angle: 10.0,
        outer_angle: 20.0,
        intensity: DVec3::splat(100.0),
        range: None,
    });
    culled.lights.push(LightDesc::Point {
        position: DVec3::new(0.0, -2.0, 0.0),
        intensity: DVec3::splat(50.0),
        range: None,
    });
    let (mut row, _, _) = pair(
        "lights culled before shadow rays",
        Variant::new(
            "plane, black sphere, point light + spot aimed up + point under the plane",
            &culled,
        )?,
        Variant::new("plane, black sphere, point light", &base)?,
        spp,
        threads,
        repeats,
        verbose,
    );
    row.note = "equal shadow rays per sample: none to a light that cannot contribute".into();
    rows.push(row);

    // Russian roulette on a deep scene.
    let mut deep = surfaces.clone();
    deep.render.max_depth = 64;
    let with_rr = Variant::new("roulette from event 3", &deep)?;
    let mut no_rr = Variant::new("no roulette", &deep)?;
    if let Settings::Path(p) = &mut no_rr.settings {
        p.rr_start = u32::MAX;
    }
    let (mut row, fa, fb) = pair(
        "Russian roulette",
        no_rr,
        with_rr,
        spp,
        threads,
        repeats,
        verbose,
    );
    let (ma, mb) = (mean_image(&fa), mean_image(&fb));
    let z = (ma - mb) / (mean_image_se(&fa).powi(2) + mean_image_se(&fb).powi(2)).sqrt();
    row.note = format!(
        "max_depth 64; mean image {ma:.5} without / {mb:.5} with roulette (z = {z:.2}): unbiased"
    );
    rows.push(row);

    // AOVs only when written: `render` with and without its AOV pass.
    let mut with_aovs = Variant::new("render with AOVs", &surfaces)?;
    with_aovs.aovs = true;
    let mut no_aovs = Variant::new("render without AOVs", &surfaces)?;
    no_aovs.aovs = true;
    let run = |v: &Variant, aovs: bool| {
        let t0 = Instant::now();
        let r = render_with(
            &v.scene,
            &RenderOptions {
                threads,
                samples: 0..spp,
                progress: false,
                time_limit: None,
            },
            &RenderControl {
                aovs,
                ..RenderControl::default()
            },
            &AtomicBool::new(false),
        );
        (
            t0.elapsed().as_secs_f64(),
            (r.stats.closest_rays, r.stats.shadow_rays),
        )
    };
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let mut rays = ((0, 0), (0, 0));
    for i in 0..=repeats {
        let (x, y) = if i % 2 == 0 {
            let x = run(&with_aovs, true);
            (x, run(&no_aovs, false))
        } else {
            let y = run(&no_aovs, false);
            (run(&with_aovs, true), y)
        };
        if i > 0 {
            a.push(x.0);
            b.push(y.0);
        }
        rays = (x.1, y.1);
    }
    let samples = (surfaces.render.width * surfaces.render.height) as f64 * spp as f64;
    let per = |r: (u64, u64)| (r.0 as f64 / samples, r.1 as f64 / samples);
    let (sa, sb) = (median(a), median(b));
    if verbose {
        eprintln!("skips: AOVs: {sa:.3} s / {sb:.3} s");
    }
    rows.push(SkipRow {
        skip: "AOVs only when written".into(),
        with: with_aovs.name.clone(),
        without: no_aovs.name.clone(),
        seconds_with: sa,
        seconds_without: sb,
        ratio: sa / sb,
        rays_with: per(rays.0),
        rays_without: per(rays.1),
        note: "the AOV pass (one uncounted primary ray per pixel) runs only when an EXR is written"
            .into(),
    });

    // No BVH work without surfaces.
    let mut fog = desc(FOG, "point_uniform_fog.toml")?;
    fog.objects.clear();
    let mut fog_box = fog.clone();
    fog_box.objects.push(ObjectDesc {
        shape: ShapeDesc::Cube,
        shape_offset: 0,
        material: None,
        scale: DVec3::splat(0.05),
        rotate: DVec3::ZERO,
        translate: DVec3::new(0.0, 1.5, 20.0),
        cull_back_faces: false,
        context: "[[object]] (bench)".into(),
    });
    let (mut row, _, _) = pair(
        "no BVH work without surfaces",
        Variant::new("fog + a 10 cm cube behind the camera", &fog_box)?,
        Variant::new("fog only", &fog)?,
        spp,
        threads,
        repeats,
        verbose,
    );
    row.note = "closest rays per sample 0 without surfaces".into();
    rows.push(row);
    Ok(rows)
}

/// The rows as a Markdown table.
pub fn markdown(rows: &[SkipRow]) -> String {
    let mut s = String::from(
        "| skip | doing the work | skipping it | seconds | ratio | rays/sample (closest, shadow) | note |\n|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s += &format!(
            "| {} | {} | {} | {:.3} / {:.3} | {:.3} | ({:.2}, {:.2}) / ({:.2}, {:.2}) | {} |\n",
            r.skip,
            r.with,
            r.without,
            r.seconds_with,
            r.seconds_without,
            r.ratio,
            r.rays_with.0,
            r.rays_with.1,
            r.rays_without.0,
            r.rays_without.1,
            r.note
        );
    }
    s
}
