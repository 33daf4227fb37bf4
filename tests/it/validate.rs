//! `verity validate`: the files it writes, its rows, and its numbers against `compare`'s
//! metrics on the same EXRs.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use crate::common::cli::ok;
use crate::common::desc;
use verity::compare::{CompareOptions, compare_images, load_input};
use verity::image::exr::read_exr;
use verity::image::png::read_png_image;
use verity::validate::{ValidateOptions, validate, variants};

const SCENE: &str = r#"
[render]
width = 24
height = 16
spp = 4
max_depth = 2
[camera]
eye = [0.0, 3.0, 4.0]
target = [0.0, 0.0, 0.0]
fov_y = 60.0
[environment]
radiance = 0.1
[[material]]
name = "m"
albedo = 0.6
[[object]]
shape = "plane"
scale = 4.0
material = "m"
[[object]]
shape = "sphere"
scale = 0.5
translate = [0.0, 0.5, 0.0]
material = "m"
[[light]]
kind = "point"
position = [0.5, 1.5, 0.3]
intensity = 4.0
[[light]]
kind = "line"
a = [-1.5, 0.4, -1.0]
b = [1.5, 0.4, -1.0]
intensity = 3.0
"#;

fn opts(dir: &Path) -> ValidateOptions {
    ValidateOptions {
        out_dir: dir.to_path_buf(),
        threads: Some(2),
        progress: false,
    }
}

#[test]
fn validate_writes_every_file_and_its_numbers_are_compares() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    let report = validate(&desc(SCENE), &opts(&dir), &AtomicBool::new(false)).unwrap();

    // The rows: whole, its direct light (max_depth is 2), the point light, the line light
    // both ways, the environment, the model with shadows.
    let names: Vec<&str> = report.rows.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "whole model",
            "direct light only",
            "light 1 (point) alone",
            "line light 2, closest point",
            "line light 2, analytic",
            "environment alone",
            "shadows on"
        ]
    );
    assert!(report.notes.iter().any(|n| n.contains("no [medium]")));

    // Every file, and each row's PNG holds two 24x16 images and a heatmap beside them.
    for f in ["report.md", "report.json", "path.exr", "raster.exr"] {
        assert!(dir.join(f).is_file(), "{f} is missing");
    }
    for r in &report.rows {
        let png = read_png_image(dir.join(&r.image)).unwrap();
        assert!(
            png.width > 3 * 24 && png.height >= 16,
            "{}: {}x{}",
            r.image,
            png.width,
            png.height
        );
    }
    let left: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");

    // The whole row's numbers are compare's on the EXRs, raster against path.
    let (raster, path) = (
        load_input(dir.join("raster.exr")).unwrap(),
        load_input(dir.join("path.exr")).unwrap(),
    );
    let m = compare_images(&raster, &path, &CompareOptions::default()).unwrap();
    let whole = &report.rows[0];
    assert_eq!(whole.metrics, m);
    assert!(m.rmse > 0.0);
    let mean = |p: &[[f32; 3]]| {
        let mut acc = [0.0f64; 3];
        for v in p {
            for c in 0..3 {
                acc[c] += f64::from(v[c]);
            }
        }
        acc.map(|a| a / p.len() as f64)
    };
    assert_eq!(whole.mean_path, mean(&path.pixels));
    assert_eq!(whole.mean_raster, mean(&raster.pixels));
    let exr = read_exr(dir.join("raster.exr")).unwrap();
    assert_eq!(exr.meta.integrator, "raster");
    assert_eq!(
        read_exr(dir.join("path.exr")).unwrap().meta.integrator,
        "path"
    );

    // report.json holds the same numbers; report.md the table and the hint.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).unwrap()).unwrap();
    let rows = json["rows"].as_array().unwrap();
    assert_eq!(rows.len(), report.rows.len());
    // (serde_json's default float parsing may differ in the last bit.)
    for (key, want) in [
        ("rmse", m.rmse),
        ("rel_mse", m.rel_mse),
        ("max_abs_error", m.max_abs_error),
    ] {
        let got = rows[0]["metrics"][key].as_f64().unwrap();
        assert!(
            (got - want).abs() <= 1e-15 * want,
            "report.json {key}: {got} vs {want}"
        );
    }
    let md = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(md.contains("| whole model |") && md.contains("verity compare shot.png"));

    // The known sign: the closest-point line light overestimates, the analytic one much less.
    let bias = |name: &str| {
        report
            .rows
            .iter()
            .find(|r| r.name == name)
            .unwrap()
            .relative_bias
            .unwrap()
    };
    assert!(bias("line light 2, closest point") > 0.5);
    assert!(bias("line light 2, analytic") < bias("line light 2, closest point"));
}

#[test]
fn an_exact_scene_validates_to_rounding_error() {
    // Lambert, one point light, nothing in its way, direct light only: the model is exact,
    // sample by sample.
    let text = SCENE
        .replace("max_depth = 2", "max_depth = 1")
        .replace("[environment]\nradiance = 0.1\n", "");
    let text = &text[..text.find("[[object]]\nshape = \"sphere\"").unwrap()];
    let text =
        format!("{text}[[light]]\nkind = \"point\"\nposition = [0.5, 1.5, 0.3]\nintensity = 4.0\n");
    let tmp = tempfile::tempdir().unwrap();
    let report = validate(&desc(&text), &opts(tmp.path()), &AtomicBool::new(false)).unwrap();
    // The whole model, the light alone and the model with shadows (nothing casts one).
    assert_eq!(report.rows.len(), 3);
    for r in &report.rows {
        assert!(r.metrics.pixels > 0);
        assert!(
            r.metrics.max_abs_error < 1e-5 && r.mean_path[0] > 1e-2,
            "{}: max error {}",
            r.name,
            r.metrics.max_abs_error
        );
        // Nor is there noise in the difference: both took the same pixel samples.
        assert!(r.noise_rmse < 1e-6, "{}: noise {}", r.name, r.noise_rmse);
    }
    // Each image has the jitter's noise on its own (the plane's edge against the black),
    // which the sum of their variances counted as the difference's.
    let path = read_exr(tmp.path().join("path.exr")).unwrap();
    let var = path.variance.unwrap();
    let per_pixel = var.iter().map(|v| f64::from(v[0] + v[1] + v[2]) / 3.0);
    let summed = (2.0 * per_pixel.sum::<f64>() / var.len() as f64).sqrt();
    assert!(summed > 1e-3, "the images' own noise {summed}");
}

#[test]
fn fog_rows_follow_the_medium() {
    let with_medium = format!("{SCENE}[medium]\ndensity = 0.1\n");
    let (rows, notes) = variants(&desc(&with_medium));
    let names: Vec<&str> = rows.iter().map(|r| r.name.as_str()).collect();
    for n in ["fog off", "fog only", "light leg through fog"] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    assert!(rows.iter().all(|r| r.name == "fog only"
        || r.name == "whole model"
        || r.name == "direct light only"
        || r.name == "light leg through fog"
        || r.name == "shadows on"
        || r.desc.medium.is_none()));
    // The direct light keeps the fog (its single scattering) and is the only row besides
    // the lights' that leaves max_depth.
    let direct = rows.iter().find(|r| r.name == "direct light only").unwrap();
    assert!(direct.desc.medium.is_some() && direct.what.contains("in the fog"));
    for r in &rows {
        let isolates = r.name.starts_with("light ") && r.name != "light leg through fog"
            || r.name.starts_with("line light")
            || r.name == "environment alone"
            || r.name == "direct light only";
        let want = if isolates { 1 } else { 2 };
        assert_eq!(r.desc.render.max_depth, want, "{}", r.name);
    }
    let leg = rows
        .iter()
        .find(|r| r.name == "light leg through fog")
        .unwrap();
    assert!(leg.desc.raster.light_attenuation);
    assert!(notes.iter().all(|n| !n.contains("no [medium]")));
    // Emitting surfaces alone: their direct light too.
    let glowing = with_medium.replace("albedo = 0.6\n", "albedo = 0.6\nemission = 0.5\n");
    let (rows, _) = variants(&desc(&glowing));
    let row = rows
        .iter()
        .find(|r| r.name == "emitting surfaces alone")
        .unwrap();
    assert_eq!(row.desc.render.max_depth, 1);

    // The fog rows render end to end and are reported.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("out");
    let report = validate(&desc(&with_medium), &opts(&dir), &AtomicBool::new(false))
        .unwrap_or_else(|e| panic!("{e}"));
    for n in ["fog off", "fog only", "light leg through fog"] {
        assert!(report.rows.iter().any(|r| r.name == n), "{n} not reported");
    }
    assert!(dir.join("path.exr").exists() && dir.join("raster.exr").exists());
}

#[test]
fn the_cli_prints_the_table_and_the_next_step() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = tmp.path().join("small.toml");
    std::fs::write(&scene, SCENE).unwrap();
    let dir = tmp.path().join("v");
    let stdout = ok(
        tmp.path(),
        &[
            "validate",
            scene.to_str().unwrap(),
            "-o",
            dir.to_str().unwrap(),
            "--spp",
            "2",
            "--width",
            "12",
            "--height",
            "8",
            "--threads",
            "1",
        ],
    );
    assert!(stdout.contains("| row | RMSE | relMSE | max |"), "{stdout}");
    assert!(stdout.contains("| whole model |"));
    let hint = format!(
        "verity compare shot.png {}/raster.exr (shader bugs) and {}/path.exr (approximation error)",
        dir.display(),
        dir.display()
    );
    assert!(stdout.contains(&hint), "{stdout}");
    let exr = read_exr(dir.join("path.exr")).unwrap();
    assert_eq!((exr.width, exr.height), (12, 8));
    assert_eq!(exr.sample_count.unwrap()[0], 2.0);
}

#[test]
fn a_truth_black_within_its_noise_has_no_relative_bias() {
    // distance_fog lit by its environment alone, without its fog: the inward box hides it
    // from every path but a stray one, so the truth's image mean is a speck and a ratio to it says nothing
    // (its environment row printed +3.2e7% when that row had the scene's max_depth). The
    // row says "n/a", as for an exactly black truth; a row with light keeps its bias.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut d = verity::SceneDesc::load(&root.join("scenes/distance_fog.toml")).unwrap();
    d.render.spp = 16;
    let (lit, fog) = (d.lights.clone(), d.medium.take());
    d.lights.clear();
    let tmp = tempfile::tempdir().unwrap();
    let report = validate(&d, &opts(tmp.path()), &AtomicBool::new(false)).unwrap();
    let whole = &report.rows[0];
    let sum = |m: [f64; 3]| m[0] + m[1] + m[2];
    assert!(
        sum(whole.mean_path) > 0.0 && sum(whole.mean_path) < 1e-5 * sum(whole.mean_raster),
        "{:?} against {:?}",
        whole.mean_path,
        whole.mean_raster
    );
    assert_eq!(whole.relative_bias, None);
    (d.lights, d.medium) = (lit, fog);
    d.render.spp = 4;
    let report = validate(&d, &opts(tmp.path()), &AtomicBool::new(false)).unwrap();
    assert!(report.rows[0].relative_bias.is_some_and(|b| b < -0.2));
}

#[test]
fn a_lights_row_is_its_direct_light_and_the_bounces_have_a_row_of_their_own() {
    // A point light inside an inward box of Lambert walls: nothing shadows it, so the raster
    // model is exact for its direct light, sample by sample, while the walls light each
    // other at max_depth 3, which no term of the model holds. The light's row must show
    // the exact model (it charged the bounces to the light's falloff: -27% on the
    // showcase's spot), and the bounces must show as the whole row's deficit against the
    // direct light's.
    let text = r#"
[render]
width = 24
height = 16
spp = 8
max_depth = 3
[camera]
eye = [0.0, 0.0, 1.5]
target = [0.0, 0.0, 0.0]
fov_y = 70.0
[[material]]
name = "wall"
albedo = 0.7
[[object]]
shape = "cube"
scale = -2.0
cull_back_faces = true
material = "wall"
[[light]]
kind = "point"
position = [0.3, 0.4, -0.2]
intensity = 3.0
"#;
    let tmp = tempfile::tempdir().unwrap();
    let report = validate(&desc(text), &opts(tmp.path()), &AtomicBool::new(false)).unwrap();
    let names: Vec<&str> = report.rows.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "whole model",
            "direct light only",
            "light 1 (point) alone",
            "shadows on"
        ]
    );
    let row = |name: &str| report.rows.iter().find(|r| r.name == name).unwrap();
    for name in ["direct light only", "light 1 (point) alone"] {
        let r = row(name);
        assert!(
            r.metrics.max_abs_error < 1e-5 && r.mean_path[0] > 1e-2,
            "{name}: max error {} on a mean of {}",
            r.metrics.max_abs_error,
            r.mean_path[0]
        );
    }
    // The raster model does not depend on max_depth; the truth gains the bounces, by many
    // standard errors of its image mean (pixels independent, the raster image noiseless).
    let (whole, direct) = (row("whole model"), row("direct light only"));
    assert_eq!(whole.mean_raster, direct.mean_raster);
    let pixels = f64::from(report.width * report.height);
    let se = whole.noise_rmse / pixels.sqrt();
    let gain = whole.mean_path[0] - direct.mean_path[0];
    assert!(
        gain > 10.0 * se,
        "bounces {gain} against a standard error {se}"
    );
    assert!(
        whole.relative_bias.unwrap() < -0.2,
        "{:?}",
        whole.relative_bias
    );
}

#[test]
fn a_paired_render_holds_the_difference_of_the_two_renders_sample_by_sample() {
    // Three lights in fog, path paired with raster: the difference film's mean is the
    // raster render's minus the path render's (each sample of the pair is the one the
    // raster render takes), the path film is the unpaired render's bit for bit, and where
    // the path's own noise dominates (the fog) the difference's variance is about the
    // path's, the raster model adding only its jitter's.
    let mut d = crate::common::example("bench/three_lights_fog", "auto", (24, 16), 16, 5);
    let path = verity::Scene::build(&d).unwrap();
    d.render.integrator = verity::scene::desc::IntegratorKind::Raster;
    let raster = verity::Scene::build(&d).unwrap();
    let opts = verity::render::RenderOptions {
        threads: Some(2),
        samples: 0..16,
        progress: false,
        time_limit: None,
    };
    let stop = AtomicBool::new(false);
    let (paired, diffs) = verity::render::render_paired(&path, &[&raster], &opts, &stop);
    let diff = &diffs[0];
    let alone = verity::render::render(&path, &opts, &stop);
    let r = verity::render::render(&raster, &opts, &stop);
    assert_eq!(paired.film.color(), alone.film.color());
    let (mut var_diff, mut var_path) = (0.0, 0.0);
    for ((dp, pp), rp) in diff
        .pixels
        .iter()
        .zip(&paired.film.pixels)
        .zip(&r.film.pixels)
    {
        assert_eq!(dp.n, 16);
        for c in 0..3 {
            let want = rp.mean[c] - pp.mean[c];
            assert!(
                (dp.mean[c] - want).abs() <= 1e-9 * (rp.mean[c].abs() + pp.mean[c].abs()),
                "{} against {want}",
                dp.mean[c]
            );
        }
        var_diff += dp.var_of_mean().iter().sum::<f64>();
        var_path += pp.var_of_mean().iter().sum::<f64>();
    }
    let ratio = var_diff / var_path;
    assert!(
        (0.8..1.25).contains(&ratio),
        "difference / path variance {ratio}"
    );

    // Several pairs at once (validate's rows that change only the raster model): each
    // pair's film is the one it makes paired alone.
    d.raster.shadows = true;
    let shadowed = verity::Scene::build(&d).unwrap();
    let (both, films) = verity::render::render_paired(&path, &[&raster, &shadowed], &opts, &stop);
    let (_, alone_films) = verity::render::render_paired(&path, &[&shadowed], &opts, &stop);
    assert_eq!(both.film.color(), paired.film.color());
    for (k, want) in [(0, &diffs[0]), (1, &alone_films[0])] {
        for (a, b) in films[k].pixels.iter().zip(&want.pixels) {
            assert_eq!(
                (a.n, a.mean, a.var_of_mean()),
                (b.n, b.mean, b.var_of_mean())
            );
        }
    }
    assert!(
        films[0]
            .pixels
            .iter()
            .zip(&films[1].pixels)
            .any(|(a, b)| a.mean != b.mean),
        "the shadows change the model somewhere"
    );
}

#[test]
fn the_shadows_row_is_the_model_with_its_shadow_rays() {
    // A Lambert ball on a plane under a point light, direct light only: the model's one
    // mistake is the ball's missing shadow. With `shadows` it is exact sample by sample
    // (a perfect shadow map is the path's own shadow ray), and the whole model is brighter
    // than the truth by many standard errors of its image mean.
    let text = SCENE
        .replace("max_depth = 2", "max_depth = 1")
        .replace("spp = 4", "spp = 32")
        .replace("[environment]\nradiance = 0.1\n", "");
    let text = &text[..text.find("[[light]]").unwrap()];
    let text =
        format!("{text}[[light]]\nkind = \"point\"\nposition = [0.2, 2.0, 0.1]\nintensity = 4.0\n");
    let tmp = tempfile::tempdir().unwrap();
    let report = validate(&desc(&text), &opts(tmp.path()), &AtomicBool::new(false)).unwrap();
    let row = |name: &str| report.rows.iter().find(|r| r.name == name).unwrap();
    let shadows = row("shadows on");
    assert!(
        shadows.metrics.max_abs_error < 1e-5 && shadows.mean_path[0] > 1e-2,
        "max error {}",
        shadows.metrics.max_abs_error
    );
    let whole = row("whole model");
    let pixels = f64::from(report.width * report.height);
    let excess = whole.mean_raster[0] - whole.mean_path[0];
    assert!(
        excess > 10.0 * whole.noise_rmse / pixels.sqrt(),
        "the missing shadow adds {excess}, noise {}",
        whole.noise_rmse
    );
}
