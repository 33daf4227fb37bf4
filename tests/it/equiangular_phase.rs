//! The equiangular samples' density times the phase function (`equiangular_phase`,
//! medium::equiangular): `1 / (r^2 (1 + g^2 - 2 g mu))` along a segment, which inverts in
//! closed form, where plain equiangular sampling takes `1 / r^2` alone.
//!
//! The sampler's density, its histogram and its spread are unit tests of the module; the
//! single-scattering quadratures of tests/it/media.rs run with it on and off. These add:
//! - it does what it is for: on rays that pass close to a point light in forward-scattering
//!   fog, the variance of single scattering falls as the closed form of the weight's spread
//!   says, and the two estimates agree;
//! - images with it off agree block by block with the scenes' own choices, which take it
//!   (`common::off_against_auto`), on the showcase, spot.toml and three_lights_fog;
//! - the key, the flag and `render -v`.

use crate::common;

/// Single scattering of a point light at the origin in a box of uniform fog of `g`, seen
/// by a camera whose narrow view is centred on it, so that its rays pass within a few
/// centimetres of the light.
fn near_light(g: f64, phase: &str) -> verity::Scene {
    common::scene(&format!(
        r#"
[render]
width = 8
height = 8
spp = 1
max_depth = 1
medium_sampling = "equiangular"
equiangular_phase = "{phase}"
seed = 5

[camera]
eye = [0.0, 0.0, 4.0]
target = [0.0, 0.0, 0.0]
fov_y = 2.0

[[light]]
kind = "point"
position = [0.0, 0.0, 0.0]
intensity = 1.0

[medium]
density = 0.2
albedo = 1.0
g = {g}
bounds = {{ min = [-5.0, -5.0, -5.0], max = [5.0, 5.0, 5.0] }}
"#
    ))
}

#[test]
fn near_a_light_the_phase_product_cuts_the_variance_and_keeps_the_mean() {
    // On a ray through the light the weight's relative standard deviation is 0.32 with
    // the product and 1.20 without at g = 0.5 (the module's closed form): the variance
    // falls to about 1/14. Measured here: 0.074 at g = 0.5, 0.071 at -0.5, 0.028 at 0.8 (the
    // transmittance, the same in both, is close to 1 this near the light). Each ray's two
    // means must agree too.
    for (g, most) in [(0.5, 0.1), (-0.5, 0.1), (0.8, 0.04)] {
        let (on, off) = (near_light(g, "on"), near_light(g, "off"));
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
                "g {g}, ray {i}: {} on against {} off (z {z:.2})",
                x.mean[0],
                y.mean[0]
            );
            var_on += vx;
            var_off += vy;
        }
        assert!(
            var_on < most * var_off,
            "g {g}: variance {var_on:.4e} with the product, {var_off:.4e} without"
        );
    }
}

#[test]
fn images_with_the_phase_product_equal_those_without() {
    let failures = common::off_against_auto(
        "equiangular_phase",
        &[
            ("showcase", 192),
            ("spot", 384),
            ("bench/three_lights_fog", 192),
        ],
        32,
        |desc| desc.render.equiangular_phase = verity::scene::desc::EquiangularPhaseChoice::Off,
        |plan| {
            plan.medium
                .as_ref()
                .is_some_and(|m| m.equiangular.g() != 0.0)
        },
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
    let verbose = |flags: &[&str], out: &str| common::cli::plan_text(dir.path(), scene, flags, out);
    let product = "its density times the phase function's 1 / (1 + g^2 - 2 g mu), g 0.3";
    assert!(verbose(&[], "a").contains(product));
    assert!(verbose(&["--equiangular-phase", "on"], "b").contains(product));
    let out = verbose(&["--equiangular-phase", "off"], "c");
    assert!(
        out.contains("direct light by Equiangular") && !out.contains(product),
        "{out}"
    );
    let (code, out) = v(&["render", scene, "--equiangular-phase", "yes", "-o", "d"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(out.contains("\"auto\", \"on\", \"off\""), "{out}");
    common::cli::write_file(
        dir.path(),
        "bad.toml",
        "[render]\nequiangular_phase = \"maybe\"\n",
    );
    let (code, out) = v(&["render", "bad.toml", "-o", "e"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(
        out.contains("bad.toml:2") && out.contains("equiangular_phase") && out.contains("\"off\""),
        "{out}"
    );
    // Isotropic fog: nothing to multiply by.
    let iso = text.replace("g = 0.3", "g = 0.0");
    common::cli::write_file(dir.path(), "iso.toml", &iso);
    let (code, out) = v(&[
        "render", "iso.toml", "--spp", "1", "--width", "8", "--height", "6", "-v", "-o", "f",
    ]);
    assert_eq!(code, Some(0), "{out}");
    assert!(!out.contains("phase function's"), "{out}");
    for name in ["d", "e"] {
        assert!(
            !dir.path().join(format!("{name}.exr")).exists(),
            "{name}.exr"
        );
    }
}
