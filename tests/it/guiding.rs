//! Path guiding (`guiding = "on"`, integrator::guide): directions learnt in a training
//! pass before the render, one more technique of the continuation mixture.
//!
//! - Unbiased: guided images equal unguided ones within 4.5 sigma (image mean and blocks)
//!   on the showcase, a room lit by a spot and the same room in fog.
//! - Reproducible: the training's random streams and its merge order do not depend on the
//!   threads or the sample range, so a guided render is the same bits on 1 and 2 threads,
//!   and shards merge (per pixel, by the film's own merge) to the whole render within f32
//!   rounding.
//! - The plan: "auto" leaves it off (measured), "on" trains, `render -v` says so.

use crate::common;

use verity::plan::Plan;
use verity::render::{RenderOptions, Settings, render};
use verity::scene::desc::{GUIDING_CHOICES, pick};

const ROOM: &str = r#"
[render]
width = 32
height = 24
spp = 64
max_depth = 4

[camera]
eye = [0.0, 1.5, 4.5]
target = [0.0, 0.6, 0.0]
up = [0.0, 1.0, 0.0]
fov_y = 55.0

[[material]]
name = "grey"
albedo = 0.6

[[material]]
name = "shiny"
albedo = 0.5
specular = 0.4
shininess = 40.0

[[object]]
shape = "cube"
material = "grey"
scale = [-3.0, -2.0, -3.0]
translate = [0.0, 2.0, 0.0]
cull_back_faces = true

[[object]]
shape = "sphere"
material = "shiny"
scale = 0.5
translate = [0.4, 0.5, 0.0]

[[light]]
kind = "spot"
position = [-0.5, 3.5, 0.3]
direction = [0.2, -1.0, 0.0]
inner_angle = 15.0
outer_angle = 25.0
intensity = 30.0
"#;

fn with_guiding(text: &str, mode: &str, spp: u32, seed: u64) -> verity::Scene {
    let mut d = common::desc(text);
    d.render.guiding = pick("guiding", mode, GUIDING_CHOICES).unwrap();
    d.render.spp = spp;
    d.render.seed = seed;
    verity::Scene::build(&d).unwrap()
}

#[test]
fn guided_renders_equal_unguided_ones() {
    let showcase = {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(root.join("scenes/showcase.toml")).unwrap();
        let obj = root.join("scenes/terrain.obj");
        text.replace("\"terrain.obj\"", &format!("{:?}", obj.to_str().unwrap()))
            .replace("width = 400", "width = 48")
            .replace("height = 225", "height = 27")
    };
    let fog = format!("{ROOM}[medium]\ndensity = 0.25\nalbedo = 0.8\ng = 0.3\n");
    let cases = [
        ("showcase", showcase.as_str(), 256),
        ("room", ROOM, 512),
        ("room in fog", fog.as_str(), 512),
    ];
    let nb = 4;
    let mut failures = Vec::new();
    for (label, text, spp) in cases {
        let guided = with_guiding(text, "on", spp, 31);
        let plan = Plan::of(&guided);
        assert!(plan.guide_training.is_some(), "{label}: {plan}");
        let settings = Settings::prepare(&guided);
        let Settings::Path(p) = &settings else {
            panic!("{label}: the path integrator")
        };
        assert!(
            p.direction
                .as_ref()
                .and_then(|d| d.guide.as_ref())
                .is_some(),
            "{label}: the training learnt nothing"
        );
        let on = common::blocks(&common::run(&guided, None), nb);
        let off = common::blocks(&common::run(&with_guiding(text, "off", spp, 32), None), nb);
        // 17 values per scene, 3 scenes: 4.5 sigma is a one-in-3000 event for all.
        failures.extend(common::block_departures(
            &format!("{label}, guided against unguided,"),
            &off,
            &on,
            4.5,
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_guided_render_is_the_same_on_any_thread_count_and_in_shards() {
    let scene = with_guiding(
        &format!("{ROOM}[medium]\ndensity = 0.25\nalbedo = 0.8\n"),
        "on",
        32,
        5,
    );
    let one = common::run(&scene, Some(1));
    let two = common::run(&scene, Some(2));
    for (a, b) in one.film.pixels.iter().zip(&two.film.pixels) {
        assert_eq!(a.mean, b.mean, "1 and 2 threads differ");
    }
    // Two shards, each training its own guide, merged pixel by pixel.
    let shard = |range: std::ops::Range<u64>| {
        let opts = RenderOptions {
            threads: None,
            samples: range,
            progress: false,
            time_limit: None,
        };
        render(&scene, &opts, &std::sync::atomic::AtomicBool::new(false))
    };
    let (a, b) = (shard(0..12), shard(12..32));
    for ((p, q), whole) in a
        .film
        .pixels
        .iter()
        .zip(&b.film.pixels)
        .zip(&one.film.pixels)
    {
        let merged = p.merge(q);
        for c in 0..3 {
            let (m, w) = (merged.mean[c], whole.mean[c]);
            assert!(
                (m - w).abs() <= 1e-6 * w.abs().max(1e-6),
                "shards {m} against the whole render {w}"
            );
        }
    }
}

#[test]
fn auto_leaves_guiding_off_and_on_trains_before_the_render() {
    let plan = |mode: &str, text: &str| Plan::of(&with_guiding(text, mode, 64, 0));
    assert_eq!(plan("auto", ROOM).guide_training, None);
    assert!(plan("auto", ROOM).to_string().contains("guiding: off"));
    assert_eq!(plan("off", ROOM).guide_training, None);
    assert_eq!(plan("on", ROOM).guide_training, Some(4));
    assert_eq!(
        Plan::of(&with_guiding(ROOM, "on", 16, 0)).guide_training,
        Some(1)
    );
    assert!(
        plan("on", ROOM)
            .to_string()
            .contains("directions learnt from 4 spp")
    );
    // Nothing to learn: max_depth 1.
    let direct = ROOM.replace("max_depth = 4", "max_depth = 1");
    assert_eq!(plan("on", &direct).guide_training, None);
    // BSDF sampling alone means no mixture, and so no guide.
    let mut d = common::desc(ROOM);
    d.render.guiding = pick("guiding", "on", GUIDING_CHOICES).unwrap();
    d.render.direction_sampling = verity::scene::desc::DirectionSamplingChoice::Bsdf;
    assert_eq!(
        Plan::of(&verity::Scene::build(&d).unwrap()).guide_training,
        None
    );
}
