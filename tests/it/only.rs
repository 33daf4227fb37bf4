//! `render --only`: the part of the light a render keeps, by the number of scattering events
//! between its source and the camera (its order) and by its source. Oracles: the parts of a
//! render add up to the render (every path is traced with the same numbers whatever is
//! kept), and the light of orders 0 and 1 is what a render with `max_depth = 1` computes
//! (another plan, other paths: a z-test).

use crate::common::cli::{code_and_text, listing};
use crate::common::{block_departures, blocks, desc, example, run};
use verity::render::RenderResult;
use verity::scene::desc::Only;
use verity::{Scene, SceneDesc};

fn render_only(
    name: &str,
    (w, h): (u32, u32),
    spp: u32,
    max_depth: u32,
    only: &str,
) -> RenderResult {
    render_desc(example(name, "auto", (w, h), spp, 3), max_depth, only)
}

fn render_desc(mut desc: SceneDesc, max_depth: u32, only: &str) -> RenderResult {
    desc.render.max_depth = max_depth;
    desc.render.only = (!only.is_empty()).then(|| Only::parse(only).unwrap());
    run(&Scene::build(&desc).unwrap(), Some(2))
}

/// A directional light and the environment over a floor in a box of fog: a light the
/// equiangular samples cannot aim at, which the collisions gather by free flight.
const SUN_IN_FOG: &str = r#"
    [render]
    width = 24
    height = 16
    spp = 256
    seed = 5
    [camera]
    eye = [0.0, 1.5, 6.0]
    target = [0.0, 0.5, 0.0]
    fov_y = 50.0
    [environment]
    radiance = 0.3
    [[material]]
    name = "floor"
    albedo = 0.6
    [[object]]
    shape = "plane"
    scale = 10.0
    material = "floor"
    [[light]]
    kind = "directional"
    direction = [0.3, -1.0, -0.2]
    irradiance = 2.0
    [medium]
    density = 0.3
    albedo = 0.8
    g = 0.3
    bounds = { min = [-10.0, 0.0, -10.0], max = [10.0, 4.0, 10.0] }
"#;

/// The per-pixel means of the renders that keep `parts`, summed, against the whole render:
/// equal to the rounding of f32 sums. Returns each part's image mean.
fn parts_add_up(name: &str, parts: &[String]) -> Vec<f64> {
    let (size, spp, depth) = ((24, 16), 8, 3);
    let whole = render_only(name, size, spp, depth, "");
    let renders: Vec<RenderResult> = parts
        .iter()
        .map(|p| render_only(name, size, spp, depth, p))
        .collect();
    for (i, w) in whole.film.pixels.iter().enumerate() {
        for c in 0..3 {
            let sum: f64 = renders.iter().map(|r| r.film.pixels[i].mean[c]).sum();
            let tol = 1e-5 * w.mean[c].abs() + 1e-9;
            assert!(
                (sum - w.mean[c]).abs() <= tol,
                "{name}, pixel {i} channel {c}: the parts {parts:?} add up to {sum}, the render is {}",
                w.mean[c]
            );
        }
    }
    renders
        .iter()
        .map(|r| r.film.pixels.iter().map(|p| p.mean[0]).sum::<f64>() / r.film.pixels.len() as f64)
        .collect()
}

#[test]
fn the_parts_of_a_render_by_order_and_by_source_add_up_to_it() {
    // Three lights in fog with a dim environment; an emitting panel in fog.
    let orders: Vec<String> = (0..=4).map(|o| format!("order={o}")).collect();
    let means = parts_add_up("bench/three_lights_fog", &orders);
    // The environment seen through the fog, then one, two and three scattering events; no
    // path of max_depth 3 has a fourth.
    assert!(means[..4].iter().all(|&m| m > 0.0), "{means:?}");
    assert_eq!(means[4], 0.0, "{means:?}");
    let sources: Vec<String> = ["light=1", "light=2", "light=3", "environment", "emission"]
        .map(String::from)
        .to_vec();
    let means = parts_add_up("bench/three_lights_fog", &sources);
    assert!(means[..4].iter().all(|&m| m > 0.0), "{means:?}");
    assert_eq!(means[4], 0.0, "no emitting surface: {means:?}");
    // Terms of two kinds both hold: each light's orders add up to it.
    let mut light2: Vec<String> = (0..=3).map(|o| format!("light=2,order={o}")).collect();
    light2.extend(["light=1", "light=3", "environment"].map(String::from));
    parts_add_up("bench/three_lights_fog", &light2);

    let means = parts_add_up("emitter_fog", &orders);
    assert!(means[1] > 0.0 && means[2] > 0.0, "{means:?}");
    // No lights and no environment: the panel is the light.
    let means = parts_add_up("emitter_fog", &["emission".into(), "environment".into()]);
    assert!(means[0] > 0.0, "the panel's light: {means:?}");
}

#[test]
fn orders_0_and_1_are_what_max_depth_1_renders() {
    // Different plans (max_depth 1 has no direction mixture, no footprints, no collisions
    // that continue), so different paths: the two agree only if every contribution is
    // counted at its order. Labelling a light's next-event estimate at the second vertex
    // as order 1 adds its whole indirect light (z in the hundreds); so does dropping the
    // environment a collision at the last event scatters.
    // Noise fog takes its collisions by delta tracking: the environment there too.
    let example = |name: &str| example(name, "auto", (24, 16), 256, 3);
    let cases = [
        (
            "bench/three_lights_fog",
            example("bench/three_lights_fog"),
            "light=1",
        ),
        (
            "bench/three_lights_fog",
            example("bench/three_lights_fog"),
            "light=2",
        ),
        (
            "bench/three_lights_fog",
            example("bench/three_lights_fog"),
            "light=3",
        ),
        (
            "bench/three_lights_fog",
            example("bench/three_lights_fog"),
            "environment",
        ),
        ("noise_fog", example("noise_fog"), "environment"),
        ("a sun in fog", desc(SUN_IN_FOG), "light=1"),
        ("a sun in fog", desc(SUN_IN_FOG), "environment"),
    ];
    for (name, scene, only) in cases {
        let deep = render_desc(scene.clone(), 3, &format!("order=0,order=1,{only}"));
        let direct = render_desc(scene, 1, only);
        let label = format!("{name} {only}");
        let bad = block_departures(&label, &blocks(&direct, 4), &blocks(&deep, 4), 4.5);
        assert!(bad.is_empty(), "{}", bad.join("\n"));
    }
}

/// `verity render` of three lights in fog at 8x8 in `dir` with `--only ONLY` and `extra`:
/// its exit code and its output.
fn render_cli(dir: &std::path::Path, only: &str, extra: &[&str]) -> (Option<i32>, String) {
    let scene = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenes/bench/three_lights_fog.toml"
    );
    let mut args = vec![
        "render", scene, "--width", "8", "--height", "8", "--only", only,
    ];
    args.extend(extra);
    code_and_text(dir, &args)
}

#[test]
fn an_only_the_scene_cannot_take_is_refused_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("ordr=1", "is not a term"),
        ("order=-1", "is not a whole number"),
        ("order=1,light=x", "is not a whole number"),
        ("light=4", "the scene has 3 light(s), numbered 1 to 3"),
        ("light=0", "lights are numbered from 1"),
    ];
    for (only, expect) in cases {
        let (code, text) = render_cli(dir.path(), only, &["--spp", "1", "-q", "-o", "out"]);
        assert_ne!(code, Some(0), "--only {only} was accepted:\n{text}");
        assert!(text.contains(expect), "--only {only}: {text}");
        if expect == "is not a term" {
            assert!(
                text.contains("order=N"),
                "--only {only} names no right terms: {text}"
            );
        }
        assert!(
            listing(dir.path()).is_empty(),
            "--only {only} left {:?}",
            listing(dir.path())
        );
    }
    let shard = ["--spp", "4", "--samples", "0..2", "-o", "out"];
    let (code, text) = render_cli(dir.path(), "order=1,light=3", &shard);
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("only the light --only order=1,light=3 keeps"),
        "{text}"
    );
    // Shards that kept different parts are not one render.
    let rest = ["--spp", "4", "--samples", "2..4", "-q", "-o", "rest"];
    let (code, text) = render_cli(dir.path(), "order=2", &rest);
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = code_and_text(dir.path(), &["merge", "out.exr", "rest.exr", "-o", "both"]);
    assert_ne!(
        code,
        Some(0),
        "shards of different parts were merged:\n{text}"
    );
    assert!(
        text.contains("only order=1,light=3 vs order=2"),
        "the refusal does not name --only: {text}"
    );
}
