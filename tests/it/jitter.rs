//! `[render] jitter`: near the image of a point or spot light in fog the pixel jitter is
//! drawn about it (verity::jitter). The mixture estimates the same image as the uniform
//! jitter, it removes most of the variance of the pixel that holds the light, the replay
//! repeats its samples, and the key and the flag are read. The densities themselves are
//! unit tests of verity::jitter (exact integrals, a chi-square test, the bound).

use std::path::Path;

use verity::scene::desc::{JITTER_CHOICES, pick};

use crate::common;

/// scenes/bench/three_lights_fog.toml at 48x32 with independent numbers (an honest
/// variance), max_depth 1 (the camera ray's in-scattering, where the light's image is
/// singular), `jitter` and `spp` set.
fn three_lights(jitter: &str, spp: u32, seed: u64) -> verity::Scene {
    let mut desc = common::example("bench/three_lights_fog", "independent", (48, 32), spp, seed);
    desc.render.max_depth = 1;
    desc.render.jitter = pick("jitter", jitter, JITTER_CHOICES).unwrap();
    verity::Scene::build(&desc).unwrap()
}

/// The pixels within the mixture's reach of each light's image.
fn pole_pixels(scene: &verity::Scene) -> Vec<(usize, usize)> {
    let plan = verity::plan::Plan::of(scene);
    let mut out = Vec::new();
    for q in plan.poles.points() {
        for y in 0..scene.render.height as usize {
            for x in 0..scene.render.width as usize {
                let dx = (x as f64 - q.x).max(q.x - (x as f64 + 1.0)).max(0.0);
                let dy = (y as f64 - q.y).max(q.y - (y as f64 + 1.0)).max(0.0);
                if dx * dx + dy * dy < verity::jitter::NEAR * verity::jitter::NEAR {
                    out.push((x, y));
                }
            }
        }
    }
    out
}

#[test]
fn the_plan_finds_the_point_and_spot_lights_in_view() {
    // The point light and the spot's apex are in view and in the fog; the line light is
    // not a pole. "uniform" and a scene without scattering have none.
    let scene = three_lights("auto", 4, 1);
    let plan = verity::plan::Plan::of(&scene);
    assert_eq!(plan.poles.points().len(), 2, "{:?}", plan.poles);
    assert!(
        plan.to_string()
            .contains("pixel jitter: uniform, mixed with")
    );
    for q in plan.poles.points() {
        // The ray through the image passes through the light (within rounding).
        let ray = scene.camera.ray(q.x, q.y, 48, 32);
        let near = scene.lights.iter().any(|l| {
            let (p, _) = l.extent();
            let v = (p - ray.o).as_dvec3();
            let along = v.dot(ray.d.as_dvec3());
            (v - ray.d.as_dvec3() * along).length() < 1e-4
        });
        assert!(near, "no light on the ray through {q}");
    }
    let plan = verity::plan::Plan::of(&three_lights("uniform", 4, 1));
    assert!(plan.poles.is_empty());
    assert!(plan.to_string().contains("pixel jitter: uniform\n"));
}

#[test]
fn the_mixture_and_the_uniform_jitter_give_the_same_image() {
    // Per block of a 4 x 4 grid and over the image, and pixel by pixel where the mixture
    // acts (the uniform side's variance is heavy-tailed there, so 4.5 sigma).
    let a = common::run(&three_lights("uniform", 1024, 3), None);
    let scene = three_lights("lights", 1024, 4);
    let b = common::run(&scene, None);
    let mut failures = common::block_departures(
        "lights against uniform,",
        &common::blocks(&a, 4),
        &common::blocks(&b, 4),
        4.5,
    );
    let pixels = pole_pixels(&scene);
    assert!(pixels.len() >= 2, "{pixels:?}");
    for &(x, y) in &pixels {
        let (pa, pb) = (a.film.pixels[y * 48 + x], b.film.pixels[y * 48 + x]);
        let (va, vb) = (pa.var_of_mean(), pb.var_of_mean());
        for c in 0..3 {
            let z = (pb.mean[c] - pa.mean[c]) / (va[c] + vb[c]).sqrt();
            if z.is_nan() || z.abs() >= 4.5 {
                failures.push(format!(
                    "pixel ({x}, {y}) channel {c}: {} against {} (z {z:.2})",
                    pb.mean[c], pa.mean[c]
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_mixture_removes_most_of_the_light_pixels_variance() {
    // The pixel that holds the point light's image: with the uniform jitter its samples
    // vary as 1 / (distance of the ray from the light), whose variance over the pixel
    // diverges; with the mixture it is bounded. Measured: 3.5 times lower at 96x64; at
    // least 2 times is asserted, per channel.
    let scene = three_lights("lights", 1024, 5);
    let plan = verity::plan::Plan::of(&scene);
    // The point light's image (the brighter of the two poles' pixels).
    let a = common::run(&three_lights("uniform", 1024, 5), None);
    let b = common::run(&scene, None);
    let (x, y) = plan
        .poles
        .points()
        .iter()
        .map(|q| (q.x as usize, q.y as usize))
        .max_by(|p, q| {
            let m = |(x, y): (usize, usize)| a.film.pixels[y * 48 + x].mean[2];
            m(*p).total_cmp(&m(*q))
        })
        .unwrap();
    let (va, vb) = (
        a.film.pixels[y * 48 + x].var_of_mean(),
        b.film.pixels[y * 48 + x].var_of_mean(),
    );
    for c in 0..3 {
        assert!(
            vb[c] * 2.0 < va[c],
            "pixel ({x}, {y}) channel {c}: variance {} with the mixture, {} uniform",
            vb[c],
            va[c]
        );
    }
}

#[test]
fn a_replayed_sample_of_a_light_pixel_is_the_renders() {
    // The replay draws the same jitter and weight: its value is the render's sample, and
    // the traced path times the weight gives the same bits.
    let scene = three_lights("auto", 64, 6);
    let (x, y) = pole_pixels(&scene)[0];
    let mut weighted = 0;
    for s in 0..64 {
        let r = verity::replay::replay(&scene, x, y, s).unwrap();
        assert!(r.trace_matches, "sample {s}");
        weighted += usize::from(r.jitter_weight != 1.0);
    }
    assert!(weighted > 0, "no sample was drawn about the light");
}

#[test]
fn the_key_and_the_flag_are_read_and_wrong_words_refused() {
    let dir = tempfile::tempdir().unwrap();
    let scene = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bench/three_lights_fog.toml"),
    )
    .unwrap()
    .replace("seed = 3", "seed = 3\njitter = \"uniform\"");
    std::fs::write(dir.path().join("a.toml"), &scene).unwrap();
    let v = |args: &[&str]| common::cli::code_and_text(dir.path(), args);
    let (code, text) = v(&["render", "a.toml", "--spp", "1", "-v", "-o", "x"]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("pixel jitter: uniform\n"), "{text}");
    let (code, text) = v(&[
        "render", "a.toml", "--spp", "1", "-v", "--jitter", "auto", "-o", "x",
    ]);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("pixel jitter: uniform, mixed with"), "{text}");
    let (code, text) = v(&["render", "a.toml", "--jitter", "poles", "-o", "x"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("--jitter") && text.contains("\"auto\", \"lights\", \"uniform\""),
        "{text}"
    );
    std::fs::write(
        dir.path().join("b.toml"),
        scene.replace("jitter = \"uniform\"", "jitter = \"centre\""),
    )
    .unwrap();
    let (code, text) = v(&["render", "b.toml", "-o", "y"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("b.toml") && text.contains("jitter") && text.contains("uniform"),
        "{text}"
    );
    assert!(!dir.path().join("y.exr").exists());
}
