//! The equiangular samples towards a spot light by its falloff (`equiangular_falloff`,
//! medium::profiled): the density through the spot's falloff, its range window and the
//! phase function at 9 angles seen from the light, piecewise linear in that angle.
//!
//! The sampler's density, its histogram and its spread are unit tests of the module; the
//! spot's single scattering against a quadrature along each ray (tests/it/media.rs) runs
//! with it on and off. These add:
//! - it does what it is for: on rays across a beam whose edges ramp over half its width, the
//!   variance of single scattering falls many times, and the two estimates agree ray by ray;
//! - images with it off agree block by block with the scenes' own choices, which take it
//!   (`common::off_against_auto`), on the showcase, spot.toml and three_lights_fog (every
//!   order of scattering, MIS at the collisions included);
//! - the key, the flag and `render -v`.

use crate::common;
use verity::scene::desc::{EquiangularFalloffChoice, MediumSamplingChoice};

/// Single scattering of a spot light with a wide ramp (inner 10, outer 25 degrees) pointing
/// down through a box of uniform fog, seen from the side, so that every ray crosses the
/// beam, both ramps included.
fn across_the_beam(falloff: &str, range: &str) -> verity::Scene {
    common::scene(&format!(
        r#"
[render]
width = 8
height = 8
spp = 1
max_depth = 1
medium_sampling = "equiangular"
equiangular_falloff = "{falloff}"
seed = 5

[camera]
eye = [0.0, 0.0, 6.0]
target = [0.0, 0.0, 0.0]
fov_y = 20.0

[[light]]
kind = "spot"
position = [0.0, 2.5, 0.0]
direction = [0.05, -1.0, 0.0]
inner_angle = 10.0
outer_angle = 25.0
intensity = 5.0
{range}

[medium]
density = 0.3
albedo = 0.9
g = 0.4
bounds = {{ min = [-5.0, -5.0, -5.0], max = [5.0, 5.0, 7.0] }}
"#
    ))
}

#[test]
fn across_a_beam_the_falloff_samples_cut_the_variance_and_keep_the_mean() {
    // Plain equiangular samples (with the phase function) leave the weight the falloff's
    // shape, a relative spread of about 0.5 on such a chord (the module's test); with the
    // falloff in the density the spread left is the piecewise-linear fit's and the
    // transmittance's. Measured here: the variance summed over the rays falls to 0.046 of
    // plain's without a range and 0.035 with one that ends inside the fog.
    for range in ["", "range = 3.0"] {
        let (on, off) = (across_the_beam("on", range), across_the_beam("off", range));
        let rays: Vec<_> = (0..64)
            .map(|k| {
                on.camera
                    .ray((k % 8) as f64 + 0.5, (k / 8) as f64 + 0.5, 8, 8)
            })
            .collect();
        let a = common::ray_stats(&on, &rays, 2000);
        let b = common::ray_stats(&off, &rays, 2000);
        let (mut var_on, mut var_off, mut lit) = (0.0, 0.0, 0);
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            let (vx, vy) = (x.var_of_mean()[0], y.var_of_mean()[0]);
            if x.mean[0] > 0.0 {
                lit += 1;
            }
            if vx + vy == 0.0 {
                assert_eq!((x.mean[0], y.mean[0]), (0.0, 0.0), "{range} ray {i}");
                continue;
            }
            let z = (x.mean[0] - y.mean[0]) / (vx + vy).sqrt();
            assert!(
                z.abs() < 5.0,
                "{range} ray {i}: {} on against {} off (z {z:.2})",
                x.mean[0],
                y.mean[0]
            );
            var_on += vx;
            var_off += vy;
        }
        assert!(lit >= 32, "{range}: only {lit} of 64 rays cross the beam");
        assert!(
            var_on < 0.1 * var_off,
            "{range}: variance {var_on:.4e} with the falloff, {var_off:.4e} without"
        );
    }
}

#[test]
fn images_with_the_falloff_samples_equal_those_without() {
    let failures = common::off_against_auto(
        "equiangular_falloff",
        &[
            ("showcase", 192),
            ("spot", 384),
            ("bench/three_lights_fog", 192),
        ],
        42,
        |desc| desc.render.equiangular_falloff = EquiangularFalloffChoice::Off,
        |plan| plan.medium.as_ref().is_some_and(|m| m.falloff),
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_key_and_the_flag_are_read_and_wrong_values_refused() {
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
    let note = "towards spot lights by their falloff";
    assert!(verbose(scene, &[], "a").contains(note));
    assert!(verbose(scene, &["--equiangular-falloff", "on"], "b").contains(note));
    let out = verbose(scene, &["--equiangular-falloff", "off"], "c");
    assert!(
        out.contains("direct light by Equiangular") && !out.contains(note),
        "{out}"
    );
    let (code, out) = v(&["render", scene, "--equiangular-falloff", "yes", "-o", "d"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(out.contains("\"auto\", \"on\", \"off\""), "{out}");
    common::cli::write_file(
        dir.path(),
        "bad.toml",
        "[render]\nequiangular_falloff = \"maybe\"\n",
    );
    let (code, out) = v(&["render", "bad.toml", "-o", "e"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(
        out.contains("bad.toml:2")
            && out.contains("equiangular_falloff")
            && out.contains("\"off\""),
        "{out}"
    );
    // Without a spot light there is nothing to follow.
    let spotless: String = text
        .split("[[light]]")
        .filter(|part| !part.contains("kind = \"spot\""))
        .collect::<Vec<_>>()
        .join("[[light]]");
    assert!(!spotless.contains("\"spot\""), "{spotless}");
    common::cli::write_file(dir.path(), "spotless.toml", &spotless);
    assert!(!verbose("spotless.toml", &[], "f").contains(note));
    for name in ["d", "e"] {
        assert!(
            !dir.path().join(format!("{name}.exr")).exists(),
            "{name}.exr"
        );
    }
}

#[test]
fn the_settings_fingerprint_tells_the_choice_only_where_a_spot_is_in_fog() {
    // Shards merge only with equal fingerprints: on and off take different samples where a
    // spot light is in fog, and the same samples where none is or there is no fog.
    let fingerprint = |name: &str,
                       fog: bool,
                       sampling: MediumSamplingChoice,
                       falloff: EquiangularFalloffChoice| {
        let mut desc = common::example(name, "auto", (8, 6), 1, 1);
        desc.render.equiangular_falloff = falloff;
        desc.render.medium_sampling = sampling;
        if !fog {
            desc.medium = None;
        }
        verity::render::settings_fingerprint(&verity::Scene::build(&desc).unwrap())
    };
    use EquiangularFalloffChoice::{Auto, Off, On};
    let spot = |f| fingerprint("spot", true, MediumSamplingChoice::Auto, f);
    assert_eq!(spot(Auto), spot(On));
    assert_ne!(spot(On), spot(Off));
    let spotless = |f| {
        fingerprint(
            "bench/point_uniform_fog",
            true,
            MediumSamplingChoice::Auto,
            f,
        )
    };
    assert_eq!(spotless(On), spotless(Off));
    let fogless = |f| fingerprint("spot", false, MediumSamplingChoice::Auto, f);
    assert_eq!(fogless(On), fogless(Off));
    // Free flight alone takes no equiangular samples: the falloff has none to shape.
    let free_flight = |f| fingerprint("spot", true, MediumSamplingChoice::FreeFlight, f);
    assert_eq!(free_flight(On), free_flight(Off));
}
