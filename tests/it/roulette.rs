//! The shadow rays' Russian roulette (`shadow_roulette`, integrator::path): a light
//! sample whose contribution, unoccluded, is below that fraction of the largest one its
//! sample has added is traced with probability in proportion, and divided by it.
//!
//! Every closed-form, furnace and reference test of the suite runs with the default on;
//! these add:
//! - a closed form that the roulette acts on: a floor lit by a bright and a dim point
//!   light, pixel by pixel, with the roulette at 0.5 (the dim light's rays traced about a
//!   fifth of the time);
//! - images with and without it agree block by block on the showcase, spot.toml and
//!   three_lights_fog;
//! - it does what it is for: fewer shadow rays (a count, not a time);
//! - the key and the flag, and `render -v`;
//! - the path's own roulette (from the third event) leaves the next segment's
//!   in-scattering at the throughput its continuation was drawn with.

use crate::common;

/// A floor lit by two point lights straight above two points of it, the second a tenth as
/// bright: max_depth 1, no medium, independent numbers.
const TWO_LIGHTS: &str = r#"
[render]
width = 24
height = 16
spp = 256
max_depth = 1
sampler = "independent"

[camera]
eye = [0.0, 3.0, 3.0]
target = [0.0, 0.0, 0.0]
fov_y = 60.0

[[material]]
name = "grey"
albedo = 0.5

[[object]]
shape = "plane"
material = "grey"
scale = 10.0

[[light]]
kind = "point"
position = [-0.5, 1.0, 0.0]
intensity = 10.0

[[light]]
kind = "point"
position = [1.0, 1.5, 0.5]
intensity = 1.0
"#;

/// The closed form of TWO_LIGHTS at film position (fx, fy): albedo / pi times the sum of
/// I cos / d^2 over the lights, on the floor (black beyond it).
fn two_lights_closed_form(scene: &verity::Scene, fx: f64, fy: f64) -> [f64; 3] {
    let ray = scene.camera.ray(fx, fy, 24, 16);
    let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3().normalize());
    if d.y >= 0.0 || d.y.is_nan() {
        return [0.0; 3];
    }
    let p = o + d * (-o.y / d.y);
    if p.x.abs() > 10.0 || p.z.abs() > 10.0 {
        return [0.0; 3];
    }
    let lights = [
        (glam::DVec3::new(-0.5, 1.0, 0.0), 10.0),
        (glam::DVec3::new(1.0, 1.5, 0.5), 1.0),
    ];
    let e: f64 = lights
        .iter()
        .map(|&(q, i)| {
            let v = q - p;
            i * (v.y / v.length()) / v.length_squared()
        })
        .sum();
    [0.5 / std::f64::consts::PI * e; 3]
}

fn with_roulette(text: &str, fraction: f64, seed: u64) -> verity::Scene {
    let mut d = common::desc(text);
    d.render.shadow_roulette = Some(fraction);
    d.render.seed = seed;
    verity::Scene::build(&d).unwrap()
}

#[test]
fn a_floor_lit_by_a_bright_and_a_dim_light_matches_its_closed_form() {
    // With 0.5 the dim light's samples (about a tenth of the bright one's) are traced about
    // a fifth of the time and weighted by the inverse: unbiased, so the closed form holds
    // pixel by pixel (the oracle's jitter variance over each pixel as the floor). A
    // roulette that forgot its weight loses about 7% of the light: z of 20 and more.
    let scene = with_roulette(TWO_LIGHTS, 0.5, 7);
    let r = common::run(&scene, None);
    let expected: Vec<([f64; 3], f64)> = (0..24 * 16)
        .map(|i| {
            common::footprint(16, i % 24, i / 24, |fx, fy| {
                two_lights_closed_form(&scene, fx, fy)
            })
        })
        .collect();
    common::assert_z(
        "two lights, roulette 0.5",
        common::z_scores(&r, &expected, 1e-6),
        5.0,
    );
    // The roulette acted: fewer shadow rays than two per sample on the floor.
    let off = common::run(&with_roulette(TWO_LIGHTS, 0.0, 7), None);
    assert!(
        (r.stats.shadow_rays as f64) < 0.8 * off.stats.shadow_rays as f64,
        "{} shadow rays with the roulette, {} without",
        r.stats.shadow_rays,
        off.stats.shadow_rays
    );
}

#[test]
fn images_with_the_roulette_equal_those_without_and_trace_fewer_shadow_rays() {
    let mut failures = Vec::new();
    for (name, spp) in [
        ("showcase", 256),
        ("spot", 512),
        ("bench/three_lights_fog", 256),
    ] {
        let scene = |fraction: f64, seed: u64| {
            let mut desc = common::example(name, "independent", (40, 30), spp, seed);
            desc.render.shadow_roulette = Some(fraction);
            verity::Scene::build(&desc).unwrap()
        };
        let on = common::run(&scene(0.5, 21), None);
        let off = common::run(&scene(0.0, 22), None);
        failures.extend(common::block_departures(
            &format!("{name}, shadow roulette 0.5 against none,"),
            &common::blocks(&off, 4),
            &common::blocks(&on, 4),
            4.5,
        ));
        let (a, b) = (on.stats.shadow_rays, off.stats.shadow_rays);
        assert!(
            (a as f64) < 0.95 * b as f64,
            "{name}: {a} shadow rays with the roulette, {b} without"
        );
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_key_and_the_flag_are_read_and_wrong_values_refused() {
    let (dir, path) = common::cli::scene_dir(
        &TWO_LIGHTS.replace("max_depth = 1", "max_depth = 1\nshadow_roulette = 0.0"),
    );
    let scene = path.to_str().unwrap();
    let v = |args: &[&str]| common::cli::code_and_text(dir.path(), args);
    // A 2-spp render with -v and `flags`, which must succeed: its text.
    let verbose = |scene: &str, flags: &[&str], out: &str| {
        let args = [&["render", scene, "--spp", "2", "-v", "-o", out][..], flags].concat();
        let (code, text) = v(&args);
        assert_eq!(code, Some(0), "{args:?}: {text}");
        text
    };
    let out = verbose(scene, &[], "a");
    assert!(out.contains("shadow rays: every one traced"), "{out}");
    let out = verbose(scene, &["--shadow-roulette", "0.3"], "b");
    assert!(out.contains("less than 0.3 of the largest"), "{out}");
    let (code, out) = v(&["render", scene, "--shadow-roulette", "1.5", "-o", "c"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(out.contains("[0, 1)"), "{out}");
    common::cli::write_file(dir.path(), "bad.toml", "[render]\nshadow_roulette = -0.1\n");
    let (code, out) = v(&["render", "bad.toml"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(
        out.contains("shadow_roulette") && out.contains("[0, 1)") && out.contains(":2"),
        "{out}"
    );
    common::cli::write_file(
        dir.path(),
        "word.toml",
        "[render]\nshadow_roulette = \"often\"\n",
    );
    let (code, out) = v(&["render", "word.toml"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(
        out.contains("word.toml:2") && out.contains("\"auto\" or a fraction"),
        "{out}"
    );
    // "auto": on where a medium scatters, off elsewhere.
    let out = verbose(scene, &["--shadow-roulette", "auto"], "d");
    assert!(out.contains("shadow rays: every one traced"), "{out}");
    common::cli::write_file(
        dir.path(),
        "fog.toml",
        &format!("{TWO_LIGHTS}\n[medium]\ndensity = 0.1\nalbedo = 0.5\n"),
    );
    let out = verbose("fog.toml", &[], "e");
    assert!(out.contains("less than 0.05 of the largest"), "{out}");
    // Nothing was written by the refused renders.
    for name in ["c", "bad", "word"] {
        assert!(
            !dir.path().join(format!("{name}.exr")).exists(),
            "{name}.exr"
        );
    }
}

/// The path's Russian roulette (from the third event) is played once the next segment's
/// in-scattering is gathered, so that light keeps the throughput its continuation was
/// drawn with: in every replayed path, an in-scattering step has the throughput of the
/// step before it. Played before the segment (as until the tenth session), a surviving
/// path's weight 1 / q multiplied that light too: on this scene single samples were 100
/// times their pixel's mean (docs/PERFORMANCE.md).
#[test]
fn the_paths_roulette_leaves_the_next_segments_in_scattering_alone() {
    let desc = common::example("bench/point_uniform_fog", "independent", (24, 16), 64, 12);
    let scene = verity::Scene::build(&desc).unwrap();
    let (mut ended, mut checked) = (0, 0);
    for (x, y) in [(20, 12), (22, 10), (12, 8), (4, 13), (18, 4)] {
        for s in 0..64 {
            let r = verity::replay::replay(&scene, x, y, s).unwrap();
            assert!(r.trace_matches, "pixel ({x}, {y}) sample {s}");
            for pair in r.trace.windows(2) {
                if pair[1].event.contains("in-scattered") {
                    checked += 1;
                    assert_eq!(
                        pair[1].beta, pair[0].beta,
                        "pixel ({x}, {y}) sample {s}: {:?} after {:?}",
                        pair[1].event, pair[0].event
                    );
                }
            }
            ended += r
                .trace
                .iter()
                .filter(|t| t.event.contains("ended by Russian roulette"))
                .count();
        }
    }
    // The roulette played, and the check saw segments after it.
    assert!(
        ended > 20 && checked > 1000,
        "{ended} ended, {checked} checked"
    );
}
