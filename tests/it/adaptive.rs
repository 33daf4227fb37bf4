//! `render --target-error`: adaptive sampling stops converged pixels, its error estimate is
//! honest against an independent high-spp reference (an upper bound with Sobol' points),
//! and it stays deterministic.

use crate::common;

use std::sync::atomic::AtomicBool;

use verity::image::metrics::REL_MSE_EPSILON;
use verity::render::{RenderControl, RenderOptions, RenderResult, pixel_rel_error, render_with};

/// A sphere on a plane under a point light and the environment: the upper rows see only
/// the environment (every sample the same: a uniform region), the lower rows the plane and
/// the sphere (noisy: jitter over edges, environment occlusion, bounces).
const SCENE: &str = r#"
[render]
width = 48
height = 32
spp = 4096
max_depth = 3
seed = 11

[camera]
eye = [0.0, 1.0, 4.0]
target = [0.0, 1.0, 0.0]
fov_y = 60.0

[environment]
radiance = 0.3

[[material]]
name = "m"
albedo = 0.6

[[object]]
shape = "plane"
material = "m"
scale = 20.0

[[object]]
shape = "sphere"
material = "m"
scale = 0.5
translate = [0.0, 0.5, 0.0]

[[light]]
kind = "point"
position = [0.5, 1.5, 1.0]
intensity = 3.0
"#;

fn adaptive(
    scene: &verity::Scene,
    e: f64,
    threads: Option<usize>,
    seed_samples: u64,
) -> RenderResult {
    let opts = RenderOptions {
        threads,
        samples: 0..seed_samples,
        progress: false,
        time_limit: None,
    };
    let ctl = RenderControl {
        target_error: Some(e),
        ..RenderControl::default()
    };
    render_with(scene, &opts, &ctl, &AtomicBool::new(false))
}

#[test]
fn uniform_region_converges_with_fewer_samples_than_a_noisy_one() {
    let scene = common::scene(SCENE);
    let r = adaptive(&scene, 0.002, Some(2), 4096);
    let (w, h) = (r.film.width, r.film.height);
    // The top row sees the sky only, the bottom row the plane.
    let top: Vec<u64> = (0..w).map(|x| r.film.pixels[x].n).collect();
    let bottom: Vec<u64> = (0..w).map(|x| r.film.pixels[(h - 1) * w + x].n).collect();
    let fewest = r.film.pixels.iter().map(|p| p.n).min().unwrap();
    assert!(fewest >= 16);
    assert!(
        top.iter().all(|&n| n == fewest),
        "sky pixels stop first: {top:?}"
    );
    let mean_bottom = bottom.iter().sum::<u64>() as f64 / w as f64;
    let most = r.film.pixels.iter().map(|p| p.n).max().unwrap();
    assert!(
        mean_bottom > fewest as f64 && most > 4 * fewest,
        "noisy pixels took more samples: bottom row {bottom:?}, most {most}"
    );
    // Every pixel below the cap stopped by the rule.
    assert!(
        r.film
            .pixels
            .iter()
            .all(|p| p.n == 4096 || pixel_rel_error(p) <= 0.002)
    );
    assert!(!r.stats.stopped_early);
}

#[test]
fn adaptive_render_is_deterministic_across_thread_counts() {
    let scene = common::scene(SCENE);
    let a = adaptive(&scene, 0.05, Some(1), 4096);
    let b = adaptive(&scene, 0.05, Some(2), 4096);
    assert_eq!(a.film.pixels, b.film.pixels);
    // A pixel's samples are a prefix of its indices: a plain render of the same count
    // gives the same statistics.
    let i = a.film.pixels.len() - 3;
    let n = a.film.pixels[i].n;
    let plain = common::run(
        &common::scene(&SCENE.replace("spp = 4096", &format!("spp = {n}"))),
        Some(1),
    );
    // spp changes only whether one sample means the pixel centre (n > 1 here).
    assert!(n > 1);
    assert_eq!(plain.film.pixels[i], a.film.pixels[i]);
}

/// The adaptive render of SCENE under `sampler` (stopping at relative error 0.01) against
/// an independent high-spp reference: the share of pixel errors within 1.96 estimated
/// standard errors, the measured relMSE over the one the film's variances predict, and the
/// number of values.
fn error_against_estimate(sampler: &str) -> (f64, f64, usize) {
    let text = SCENE.replace("seed = 11", &format!("seed = 11\nsampler = \"{sampler}\""));
    let r = adaptive(&common::scene(&text), 0.01, Some(2), 4096);
    // An independent reference: another seed, many samples.
    let reference = common::run(
        &common::scene(
            &SCENE
                .replace("seed = 11", "seed = 12345\nsampler = \"independent\"")
                .replace("spp = 4096", "spp = 2048"),
        ),
        Some(2),
    );
    let (mut inside, mut total) = (0usize, 0usize);
    let (mut actual, mut predicted) = (0.0, 0.0);
    for (t, rf) in r.film.pixels.iter().zip(&reference.film.pixels) {
        let (vt, vr) = (t.var_of_mean(), rf.var_of_mean());
        // Grey scene: the channels are equal, so one of them carries all the information.
        for c in 0..1 {
            let d = t.mean[c] - rf.mean[c];
            let s2 = vt[c] + vr[c];
            let denom = rf.mean[c] * rf.mean[c] + REL_MSE_EPSILON;
            actual += d * d / denom;
            predicted += s2 / denom;
            if s2 > 0.0 {
                total += 1;
                inside += usize::from(d.abs() <= 1.96 * s2.sqrt());
            }
        }
    }
    let coverage = inside as f64 / total as f64;
    let ratio = actual / predicted;
    eprintln!(
        "{sampler}: coverage {coverage:.4} of {total}, measured / predicted relMSE {ratio:.3}"
    );
    (coverage, ratio, total)
}

#[test]
fn error_estimate_is_honest_against_a_high_spp_reference() {
    // Independent samples: the film's variance of the mean is unbiased, so the error of
    // each plane pixel against the reference, in units of the estimated standard error of
    // the difference, is within 1.96 about 95% of the time, and the relMSE it predicts
    // equals the one measured within their noise (each term is about a chi-square with
    // one degree of freedom: relative sd sqrt(2 / n)).
    let (coverage, ratio, total) = error_against_estimate("independent");
    // Binomial standard error of a 95% coverage over `total` values, 4 sigma either way.
    let se = (0.95 * 0.05 / total as f64).sqrt();
    assert!(
        (coverage - 0.95).abs() < 4.0 * se + 0.01,
        "coverage {coverage:.3} of {total} values"
    );
    let sd = (2.0 / total as f64).sqrt();
    assert!(
        (ratio - 1.0).abs() < 4.0 * sd,
        "measured / predicted relMSE = {ratio:.3} (sd {sd:.3})"
    );
}

#[test]
fn error_estimate_is_an_upper_bound_with_sobol_points() {
    // Sobol' points (the default): the sample variance of stratified samples overstates
    // the error of their mean, so the film's estimate is conservative: at least 95% of the
    // errors within 1.96 estimated standard errors, and the relMSE measured clearly below
    // the one predicted. Both would fail if the points did worse than independent ones.
    let (coverage, ratio, total) = error_against_estimate("sobol");
    let se = (0.95 * 0.05 / total as f64).sqrt();
    assert!(
        coverage > 0.95 - 4.0 * se,
        "coverage {coverage:.3} of {total} values"
    );
    let sd = (2.0 / total as f64).sqrt();
    assert!(
        ratio + 4.0 * sd < 1.0,
        "measured / predicted relMSE = {ratio:.3} (sd {sd:.3}): not below 1"
    );
}
