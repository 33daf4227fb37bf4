//! `[render] sampler`: Sobol' points (the default) and independent numbers estimate the same
//! image, the key and the flag are read and refused as the others are, and `render -v`
//! names the choice. The points' own properties (nets, stratification, uniformity,
//! independence beyond their dimensions) are unit tests of math::rng.

use std::path::Path;

use crate::common;

/// `scenes/NAME.toml` at a small size with `sampler`, `spp` and `seed` set.
fn scene_file(name: &str, sampler: &str, spp: u32, seed: u64) -> verity::Scene {
    verity::Scene::build(&common::example(name, sampler, (40, 30), spp, seed)).unwrap()
}

#[test]
fn sobol_points_and_independent_numbers_give_the_same_images() {
    // Fog lit by lights inside it (a spot; a spot, a line and a point light), a surfaces
    // scene under both kinds of light and the environment, and the showcase: per block of
    // a 4 x 4 grid and over the whole image, the two means agree within their variances.
    // With Sobol' points the film's variance overstates the error (math::rng), which
    // widens the allowance a little; a sampler biased by a quarter still fails at once.
    let cases = [
        ("spot", 256),
        ("bench/three_lights_fog", 128),
        ("bench/surfaces", 256),
        ("showcase", 64),
    ];
    let nb = 4;
    let mut failures = Vec::new();
    for (name, spp) in cases {
        let sobol = common::blocks(&common::run(&scene_file(name, "sobol", spp, 41), None), nb);
        let indep = common::blocks(
            &common::run(&scene_file(name, "independent", spp, 42), None),
            nb,
        );
        // 17 values per scene, 4 scenes: 4.5 sigma is a one-in-2000 event for all.
        failures.extend(common::block_departures(
            &format!("{name}, sobol against independent,"),
            &indep,
            &sobol,
            4.5,
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn sobol_pixel_errors_stay_within_the_films_estimate() {
    // Pixel by pixel against a reference of independent samples (its variance honest):
    // the squared errors in units of both estimated variances average at most about 1
    // (the Sobol' side's estimate is an upper bound, math::rng). Block means cannot see a
    // sampler whose pixels err beyond their estimate in both directions; this can.
    for (name, spp, ref_spp) in [("spot", 256, 2048), ("bench/three_lights_fog", 128, 1024)] {
        let test = common::run(&scene_file(name, "sobol", spp, 51), None);
        let reference = common::run(&scene_file(name, "independent", ref_spp, 52), None);
        let (mut sum, mut n) = (0.0, 0usize);
        for (t, r) in test.film.pixels.iter().zip(&reference.film.pixels) {
            let (vt, vr) = (t.var_of_mean(), r.var_of_mean());
            for c in 0..3 {
                let v = vt[c] + vr[c];
                if v > 0.0 {
                    sum += (t.mean[c] - r.mean[c]).powi(2) / v;
                    n += 1;
                }
            }
        }
        // Each term about a chi-square with one degree of freedom (sd sqrt(2) / sqrt(n) of
        // the mean); 4 sd above 1 allows for the reference's heavy tails.
        let mean = sum / n as f64;
        let limit = 1.0 + 4.0 * (2.0 / n as f64).sqrt();
        assert!(
            mean < limit,
            "{name}: mean squared z {mean:.3} over {n} values (limit {limit:.3})"
        );
    }
}

#[test]
fn the_surface_beyond_a_split_camera_segment_draws_sobol_points_too() {
    // A floor under a uniform sky, seen through a slab of fog that absorbs most of what it
    // collides with: the camera segment splits, and most of each pixel is the floor's
    // light (its sky sample and continuation), estimated after the collision branch has
    // drawn some twenty numbers. Those come from Sobol' points of the branch's own
    // (SampleRng::branch), so over 8 seeds the pixel means vary far less than the
    // film's independent-sample variance says: 0.24 of it, against 0.93 when the floor's
    // numbers followed the collision branch's, independent by then. The empirical
    // variance has some 450 degrees of freedom (64 pixels, 8 seeds): 0.5 sits more than
    // 30 of its standard deviations from either figure.
    let text = |seed: u64| {
        format!(
            r#"
[render]
width = 8
height = 8
spp = 64
max_depth = 6
seed = {seed}

[camera]
eye = [0.0, 1.0, 2.0]
target = [0.0, 0.0, 0.0]
fov_y = 10.0

[environment]
radiance = 1.0

[[material]]
name = "floor"
albedo = 0.8

[[object]]
shape = "plane"
material = "floor"
scale = 50.0

[medium]
density = 0.3
albedo = 0.05
bounds = {{ min = [-50.0, -1.0, -50.0], max = [50.0, 1.5, 50.0] }}
"#
        )
    };
    let renders: Vec<_> = (1..=8)
        .map(|seed| common::run(&common::scene(&text(seed)), None))
        .collect();
    let pixels = renders[0].film.pixels.len();
    let (mut empirical, mut film) = (0.0, 0.0);
    for i in 0..pixels {
        let means: Vec<f64> = renders.iter().map(|r| r.film.pixels[i].mean[0]).collect();
        let m = means.iter().sum::<f64>() / means.len() as f64;
        empirical += means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (means.len() - 1) as f64;
        film += renders
            .iter()
            .map(|r| r.film.pixels[i].var_of_mean()[0])
            .sum::<f64>()
            / renders.len() as f64;
    }
    let ratio = empirical / film;
    assert!(
        ratio < 0.5,
        "the pixel means vary by {ratio:.3} of the film's independent-sample variance"
    );
}

#[test]
fn the_sampler_key_and_flag_are_read_and_a_wrong_word_names_the_right_ones() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/spot.toml");
    let run = |extra: &[&str], out: &str| {
        let o = common::cli::verity()
            .args([
                "render", "-v", "--spp", "2", "--width", "8", "--height", "6",
            ])
            .arg(&scene)
            .arg("-o")
            .arg(dir.path().join(out))
            .args(extra)
            .output()
            .unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (ok, err) = run(&[], "a");
    assert!(ok, "{err}");
    assert!(err.contains("Owen-scrambled Sobol' points"), "{err}");
    let (ok, err) = run(&["--sampler", "independent"], "b");
    assert!(ok, "{err}");
    assert!(err.contains("samples: every number independent"), "{err}");
    let (ok, err) = run(&["--sampler", "halton"], "c");
    assert!(!ok);
    assert!(
        err.contains("--sampler `halton` is not one of \"auto\", \"independent\", \"sobol\""),
        "{err}"
    );
    assert!(
        !dir.path().join("c.exr").exists(),
        "a refused render wrote its EXR"
    );
    // In a scene file: the key, its line, and the words that would be right.
    let text = "[render]\nwidth = 4\nheight = 4\nsampler = \"random\"\n[camera]\neye = [0.0, 0.0, 1.0]\ntarget = [0.0, 0.0, 0.0]\n";
    let e = common::scene_error_in(text, dir.path());
    assert!(e.contains("sampler"), "{e}");
    assert!(e.contains("test.toml:4"), "{e}");
    assert!(
        e.contains("\"independent\"") && e.contains("\"sobol\""),
        "{e}"
    );
}
