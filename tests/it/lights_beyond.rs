//! The lights' next-event estimate at the surface beyond a segment, taken before free
//! flight's choice between the segment's collision and that surface (`lights_beyond`,
//! integrator::path `lights_before_choice`): weight T, the segment's transmittance in
//! closed form, whichever branch the choice then takes.
//!
//! - it does what it is for: where free flight chooses on the camera segment
//!   (`medium_split = "none"`), the floor's light no longer depends on that choice, and
//!   each ray's variance falls to what the in-scattering leaves, with the same mean;
//! - images with it off agree block by block with the scenes' own choices, which take it
//!   (`common::off_against_auto`), on three lights in fog, the showcase and a point light
//!   in fog (every order, the later segments' choices included);
//! - the key, the flag, `render -v` and the settings fingerprint.

use crate::common;
use verity::scene::desc::LightsBeyondChoice;

/// A floor lit by a point light, seen through uniform fog from above at a slant, one
/// scattering event: the camera ray's in-scattering and, beyond it, the floor's next-event
/// estimate, which free flight reaches with probability T (v0.1's binary choice).
fn floor_through_fog(lights_beyond: &str) -> verity::Scene {
    common::scene(&format!(
        r#"
[render]
width = 8
height = 8
spp = 1
max_depth = 1
medium_split = "none"
lights_beyond = "{lights_beyond}"
seed = 7

[camera]
eye = [0.0, 3.0, 5.0]
target = [0.0, 0.0, 0.0]
fov_y = 30.0

[[material]]
name = "floor"
albedo = 0.6

[[object]]
shape = "plane"
material = "floor"
scale = 10.0

[[light]]
kind = "point"
position = [0.5, 1.5, 0.5]
intensity = 6.0

[medium]
density = 0.25
albedo = 0.05
g = 0.2
bounds = {{ min = [-10.0, 0.0, -10.0], max = [10.0, 6.0, 10.0] }}
"#
    ))
}

#[test]
fn the_floors_light_no_longer_depends_on_free_flights_choice() {
    // Free flight reaches the floor with probability T = e^{-0.25 t}, about 0.2 to 0.3 on
    // these rays, so the floor's estimate F came with a variance of F^2 T (1 - T) beside
    // the in-scattering's (made small here by the fog's albedo of 0.05, its extinction
    // kept). Measured: the variance summed over the rays falls to 0.0015 of off's, and
    // every ray's mean agrees; with the estimate taken at weight 1 or twice, the means
    // depart by many standard errors.
    let (on, off) = (floor_through_fog("on"), floor_through_fog("off"));
    let rays: Vec<_> = (0..64)
        .map(|k| {
            on.camera
                .ray((k % 8) as f64 + 0.5, (k / 8) as f64 + 0.5, 8, 8)
        })
        .collect();
    let a = common::ray_stats(&on, &rays, 4000);
    let b = common::ray_stats(&off, &rays, 4000);
    let (mut var_on, mut var_off) = (0.0, 0.0);
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        let (vx, vy) = (x.var_of_mean()[0], y.var_of_mean()[0]);
        let z = (x.mean[0] - y.mean[0]) / (vx + vy).sqrt();
        assert!(
            z.abs() < 5.0,
            "ray {i}: {} on against {} off (z {z:.2})",
            x.mean[0],
            y.mean[0]
        );
        var_on += vx;
        var_off += vy;
    }
    assert!(
        var_on < 0.02 * var_off,
        "variance {var_on:.4e} with the lights beyond, {var_off:.4e} without"
    );
}

#[test]
fn images_with_the_lights_beyond_equal_those_without() {
    let failures = common::off_against_auto(
        "lights_beyond",
        &[
            ("bench/three_lights_fog", 192),
            ("showcase", 192),
            ("bench/point_uniform_fog", 128),
        ],
        52,
        |desc| desc.render.lights_beyond = LightsBeyondChoice::Off,
        |plan| plan.medium.as_ref().is_some_and(|m| m.lights_beyond),
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_key_the_flag_and_the_fingerprint() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/bench/three_lights_fog.toml"),
    )
    .unwrap();
    let (dir, path) = common::cli::scene_dir(&text);
    let scene = path.to_str().unwrap();
    let v = |args: &[&str]| common::cli::code_and_text(dir.path(), args);
    let verbose = |scene: &str, flags: &[&str], out: &str| {
        common::cli::plan_text(dir.path(), scene, flags, out)
    };
    let note = "the lights' next-event estimate at the surface beyond a segment";
    assert!(verbose(scene, &[], "a").contains(note));
    assert!(verbose(scene, &["--lights-beyond", "on"], "b").contains(note));
    assert!(!verbose(scene, &["--lights-beyond", "off"], "c").contains(note));
    let (code, out) = v(&["render", scene, "--lights-beyond", "yes", "-o", "d"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(out.contains("\"auto\", \"on\", \"off\""), "{out}");
    common::cli::write_file(
        dir.path(),
        "bad.toml",
        "[render]\nlights_beyond = \"maybe\"\n",
    );
    let (code, out) = v(&["render", "bad.toml", "-o", "e"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(
        out.contains("bad.toml:2") && out.contains("lights_beyond"),
        "{out}"
    );
    for name in ["d", "e"] {
        assert!(
            !dir.path().join(format!("{name}.exr")).exists(),
            "{name}.exr"
        );
    }
    // Shards merge only with equal fingerprints: on and off take different samples in fog
    // with a closed form, the same where there is no fog or its free flight is tracked.
    let fingerprint = |name: &str, fog: bool, lights_beyond: LightsBeyondChoice| {
        let mut desc = common::example(name, "auto", (8, 6), 1, 1);
        desc.render.lights_beyond = lights_beyond;
        if !fog {
            desc.medium = None;
        }
        verity::render::settings_fingerprint(&verity::Scene::build(&desc).unwrap())
    };
    use LightsBeyondChoice::{Auto, Off, On};
    let fog = |c| fingerprint("bench/three_lights_fog", true, c);
    assert_eq!(fog(Auto), fog(On));
    assert_ne!(fog(On), fog(Off));
    let fogless = |c| fingerprint("bench/three_lights_fog", false, c);
    assert_eq!(fogless(On), fogless(Off));
    let noise = |c| fingerprint("bench/noise_fog", true, c);
    assert_eq!(noise(On), noise(Off));
}
