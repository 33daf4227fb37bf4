//! Continuations aimed at the spheres a light lights (`lit_sphere_sampling`, the cones of
//! integrator::direction). The cone's density and sampler, and the shares, are unit tests
//! there.
//!
//! - Unbiased: images with the cones off equal the scenes' own choices, which take them
//!   (`common::off_against_auto`), within 4.5 sigma, image mean and blocks, on the showcase
//!   (the mixture is otherwise off there) and spot.toml (lights aimed at and footprints
//!   beside them).
//! - It does what it is for: the fog around a spot-lit ball loses variance.
//! - The plan: which spheres are lit (inside the spot's cone, not emitting, reflecting),
//!   what "on", "off", `direction_sampling = "bsdf"` and max_depth 1 do, what `render -v`
//!   says, and the key and the flag.

use crate::common;

use verity::plan::Plan;
use verity::scene::desc::{LIT_SPHERE_SAMPLING_CHOICES, pick};

#[test]
fn cones_on_render_the_image_of_cones_off() {
    let failures = common::off_against_auto(
        "lit_sphere_sampling (the cones)",
        &[("showcase", 256), ("spot", 512)],
        22,
        |desc| {
            desc.render.lit_sphere_sampling =
                pick("lit", "off", LIT_SPHERE_SAMPLING_CHOICES).unwrap()
        },
        |plan| {
            plan.direction
                .as_ref()
                .is_some_and(|d| !d.spheres.is_empty())
        },
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A ball in thin fog, a spot aimed at it from the camera's side: the fog around the ball
/// is lit by the beam and by the ball. Independent numbers, so the film's variance is the
/// estimator's; no connections to the lit points (a lone spot's, under auto), which reach
/// the ball's lit side too: the cones against the phase function alone.
const BALL_IN_FOG: &str = r#"
[render]
width = 32
height = 24
max_depth = 2
spp = 256
sampler = "independent"
lit_surface_sampling = "off"

[camera]
eye = [0.0, 1.0, 5.0]
target = [0.0, 1.0, 0.0]
fov_y = 40.0

[[material]]
name = "white"
albedo = 0.8

[[object]]
shape = "sphere"
material = "white"
scale = 0.5
translate = [0.0, 1.0, 0.0]

[[light]]
kind = "spot"
position = [1.0, 1.8, 1.5]
direction = [-1.0, -0.8, -1.5]
inner_angle = 12.0
outer_angle = 16.0
intensity = 40.0

[medium]
density = 0.05
albedo = 0.9
g = 0.0
"#;

/// A scene from TOML text with `lit_sphere_sampling` and the seed set, and its render.
fn render_text(text: &str, mode: &str, seed: u64) -> (verity::Scene, verity::render::RenderResult) {
    let mut d = common::desc(text);
    d.render.lit_sphere_sampling = pick("lit", mode, LIT_SPHERE_SAMPLING_CHOICES).unwrap();
    d.render.seed = seed;
    let scene = verity::Scene::build(&d).unwrap();
    let r = common::run(&scene, None);
    (scene, r)
}

#[test]
fn the_cones_take_variance_from_what_the_lit_ball_lights() {
    // Fog vertices found the ball by phase samples alone, as rare large values; with the
    // cones a tenth of them go towards it. The summed variance of the pixel means falls
    // (measured 1.45x; 1.2x asserted). Without the cones the film's own estimate misses
    // part of the tail (pixels none of whose samples found the ball), so the true ratio is
    // larger. The two images agree, block by block.
    let ((_, on), (_, off)) = (
        render_text(BALL_IN_FOG, "on", 31),
        render_text(BALL_IN_FOG, "off", 32),
    );
    let (v_on, v_off) = (
        common::summed_variance(&on, |_| true),
        common::summed_variance(&off, |_| true),
    );
    assert!(
        v_on * 1.2 < v_off,
        "variance {v_on} with the cones, {v_off} without"
    );
    let failures = common::block_departures(
        "ball in fog, cones on against off,",
        &common::blocks(&off, 4),
        &common::blocks(&on, 4),
        4.5,
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// A floor lit by a small glowing ball alone: no light, no next-event estimation of the
/// ball; BSDF samples find it as rare large values.
const GLOW: &str = r#"
[render]
width = 24
height = 16
max_depth = 2
spp = 256
sampler = "independent"

[camera]
eye = [0.0, 2.0, 4.0]
target = [0.0, 0.0, 0.0]

[[material]]
name = "grey"
albedo = 0.5

[[material]]
name = "lamp"
albedo = 0.0
emission = 20.0

[[object]]
shape = "plane"
material = "grey"
scale = 4.0

[[object]]
shape = "sphere"
material = "lamp"
scale = 0.15
translate = [0.0, 0.6, 0.0]
"#;

/// The closed form of GLOW at film position (fx, fy): the ball's emission where the ray
/// meets it; on the floor, albedo times the emission times (r / d)^2 times the cosine
/// towards the ball's centre (the irradiance of a uniform sphere wholly above the
/// horizon, pi L (r / d)^2 cos, times albedo / pi); black beyond the floor.
fn glow_closed_form(scene: &verity::Scene, fx: f64, fy: f64) -> [f64; 3] {
    let ray = scene.camera.ray(fx, fy, 24, 16);
    let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3().normalize());
    let (c, r) = (glam::DVec3::new(0.0, 0.6, 0.0), 0.15);
    // The ball first: |o + t d - c| = r.
    let oc = o - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - r * r);
    if disc >= 0.0 && -b - disc.sqrt() > 0.0 {
        return [20.0; 3];
    }
    if d.y >= 0.0 || d.y.is_nan() {
        return [0.0; 3];
    }
    let p = o + d * (-o.y / d.y);
    if p.x.abs() > 4.0 || p.z.abs() > 4.0 {
        return [0.0; 3];
    }
    let v = c - p;
    let dist2 = v.length_squared();
    let cos = v.y / dist2.sqrt();
    [0.5 * 20.0 * r * r / dist2 * cos; 3]
}

#[test]
fn an_emitting_sphere_is_aimed_at_without_lights() {
    // The glowing ball, the floor's only light, has no next-event estimation: with the
    // cones its light on the floor matches the closed form pixel by pixel (the oracle's
    // jitter variance over each footprint as the floor of each pixel's variance: the
    // ball's edges). Without them the floor's summed variance is higher: measured 4.8x,
    // 3x asserted (many floor pixels never found the ball in 256 samples, so that side's
    // own estimate understates it).
    let (scene, on) = render_text(GLOW, "auto", 41);
    let (_, off) = render_text(GLOW, "off", 42);
    let expected: Vec<([f64; 3], f64)> = (0..24 * 16)
        .map(|i| {
            common::footprint(16, i % 24, i / 24, |fx, fy| {
                glow_closed_form(&scene, fx, fy)
            })
        })
        .collect();
    let (max_z, mean_z, n) = common::z_scores(&on, &expected, 1e-6);
    assert!(
        max_z < 5.0 && mean_z.abs() < 0.2,
        "max z {max_z}, mean z {mean_z} over {n}"
    );
    // The floor: pixels that do not see the ball itself.
    let floor = |i: usize| expected[i].0[0] < 1.0;
    let (v_on, v_off) = (
        common::summed_variance(&on, floor),
        common::summed_variance(&off, floor),
    );
    assert!(
        v_on * 3.0 < v_off,
        "variance {v_on} with the cones, {v_off} without"
    );
}

/// A floor and three balls under a spot light aimed at the first: the second lies outside
/// the cone, the third emits (and is aimed at for that).
const BALLS: &str = r#"
[render]
width = 16
height = 12
max_depth = 3

[camera]
eye = [0.0, 1.5, 6.0]
target = [0.0, 0.5, 0.0]

[[material]]
name = "grey"
albedo = 0.5

[[material]]
name = "lamp"
albedo = 0.5
emission = 2.0

[[object]]
shape = "plane"
material = "grey"
scale = 5.0

[[object]]
shape = "sphere"
material = "grey"
scale = 0.5
translate = [0.0, 0.5, 0.0]

[[object]]
shape = "sphere"
material = "grey"
scale = 0.4
translate = [3.0, 0.4, 0.0]

[[object]]
shape = "sphere"
material = "lamp"
scale = 0.3
translate = [0.3, 0.3, 0.8]

[[light]]
kind = "spot"
position = [0.0, 4.0, 0.0]
direction = [0.0, -1.0, 0.0]
inner_angle = 10.0
outer_angle = 20.0
intensity = 50.0
"#;

#[test]
fn the_plan_aims_at_the_spheres_its_lights_light() {
    let plan = |text: &str, mode: &str, direction: &str| {
        let mut d = common::desc(text);
        d.render.lit_sphere_sampling = pick("lit", mode, LIT_SPHERE_SAMPLING_CHOICES).unwrap();
        d.render.direction_sampling = pick(
            "direction",
            direction,
            verity::scene::desc::DIRECTION_SAMPLING_CHOICES,
        )
        .unwrap();
        let p = Plan::of(&verity::Scene::build(&d).unwrap());
        let spheres = p.direction.as_ref().map(|dp| {
            dp.spheres
                .iter()
                .map(|s| (s.centre.x, s.radius))
                .collect::<Vec<_>>()
        });
        // A mixture without spheres (a lone spot's connections) aims at none.
        (spheres.filter(|s| !s.is_empty()), p.to_string())
    };
    // The ball in the cone and the lamp (it emits), not the ball outside the cone.
    let (spheres, text) = plan(BALLS, "auto", "auto");
    let spheres = spheres.expect("a mixture");
    assert_eq!(spheres.len(), 2, "{spheres:?}");
    assert!(spheres[0].0.abs() < 1e-6 && (spheres[0].1 - 0.5).abs() < 1e-6);
    assert!((spheres[1].0 - 0.3).abs() < 1e-6 && (spheres[1].1 - 0.3).abs() < 1e-6);
    assert!(text.contains("towards 2 bright sphere(s)"), "{text}");
    assert_eq!(plan(BALLS, "on", "auto").0.map(|s| s.len()), Some(2));
    // A wider cone lights the second ball too.
    let wide = BALLS.replace("outer_angle = 20.0", "outer_angle = 60.0");
    assert_eq!(plan(&wide, "auto", "auto").0.map(|s| s.len()), Some(3));
    // "off", BSDF sampling alone and max_depth 1 aim at none.
    assert_eq!(plan(BALLS, "off", "auto").0, None);
    assert_eq!(plan(BALLS, "on", "bsdf").0, None);
    let depth1 = BALLS.replace("max_depth = 3", "max_depth = 1");
    let (spheres, text) = plan(&depth1, "on", "auto");
    assert_eq!(spheres, None);
    assert!(
        text.contains("nothing gathers after a continuation"),
        "{text}"
    );
    // A light inside the sphere lights nothing outside it: the lamp alone.
    let inside = BALLS.replace("position = [0.0, 4.0, 0.0]", "position = [0.0, 0.5, 0.0]");
    assert_eq!(plan(&inside, "auto", "auto").0.map(|s| s.len()), Some(1));
}

#[test]
fn the_key_and_the_flag_are_read_and_wrong_words_refused() {
    let dir = tempfile::tempdir().unwrap();
    let text = BALLS.replace(
        "max_depth = 3",
        "max_depth = 3\nlit_sphere_sampling = \"off\"",
    );
    std::fs::write(dir.path().join("a.toml"), &text).unwrap();
    let v = |args: &[&str]| common::cli::code_and_text(dir.path(), args);
    let (code, out) = v(&["render", "a.toml", "--spp", "2", "-v", "-o", "x"]);
    assert_eq!(code, Some(0), "{out}");
    assert!(!out.contains("bright sphere"), "{out}");
    let args = [
        "render",
        "a.toml",
        "--spp",
        "2",
        "-v",
        "--lit-sphere-sampling",
        "on",
        "-o",
        "x",
    ];
    let (code, out) = v(&args);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("towards 2 bright sphere(s)"), "{out}");
    let (code, out) = v(&[
        "render",
        "a.toml",
        "--lit-sphere-sampling",
        "yes",
        "-o",
        "x",
    ]);
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("--lit-sphere-sampling") && out.contains("\"off\""),
        "{out}"
    );
    std::fs::write(
        dir.path().join("b.toml"),
        text.replace("lit_sphere_sampling = \"off\"", "lit_sphere_sampling = 1"),
    )
    .unwrap();
    let (code, out) = v(&["render", "b.toml", "-o", "y"]);
    assert_eq!(code, Some(1), "{out}");
    assert!(
        out.contains("b.toml") && out.contains("lit_sphere_sampling"),
        "{out}"
    );
    assert!(!dir.path().join("y.exr").exists());
}
