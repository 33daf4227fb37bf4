//! Shards and replays through the command line: `render --samples A..B` renders that part
//! of every pixel, `merge` combines shards into exactly the whole render and refuses what
//! is not one render, and `render --pixel X,Y --sample N` replays the very sample a render
//! took.
// Per-channel loops over [f64; 3] read better indexed (as in the library).
#![allow(clippy::needless_range_loop)]

use std::path::Path;

use crate::common::cli::{listing, ok, scene_dir, verity_in};
use verity::image::RenderImage;
use verity::image::exr::read_exr;

/// Fog, every light kind, surfaces and the environment: every estimator runs.
const SCENE: &str = r#"
[render]
width = 20
height = 14
spp = 64
max_depth = 4
[camera]
eye = [0.0, 1.5, 5.0]
target = [0.0, 0.5, 0.0]
fov_y = 50.0
[environment]
radiance = 0.2
[[material]]
name = "m"
albedo = [0.7, 0.5, 0.3]
specular = 0.2
shininess = 20.0
[[object]]
shape = "plane"
scale = 4.0
material = "m"
[[object]]
shape = "sphere"
scale = 0.6
translate = [0.5, 0.6, 0.0]
material = "m"
[[light]]
kind = "point"
position = [1.0, 2.0, 1.0]
intensity = 5.0
[[light]]
kind = "spot"
position = [-1.0, 2.5, 0.5]
direction = [0.3, -1.0, 0.0]
inner_angle = 10.0
outer_angle = 30.0
intensity = 20.0
[[light]]
kind = "line"
a = [-1.5, 1.0, -1.0]
b = [1.5, 1.2, -1.0]
intensity = 6.0
[medium]
density = 0.15
falloff = 0.3
albedo = 0.8
g = 0.3
"#;

fn render(dir: &Path, out: &str, extra: &[&str]) -> RenderImage {
    let mut args = vec!["render", "scene.toml", "-o", out, "--quiet"];
    args.extend_from_slice(extra);
    ok(dir, &args);
    read_exr(dir.join(format!("{out}.exr"))).unwrap()
}

#[test]
fn shards_merge_to_the_whole_render_within_f32_rounding() {
    let (dir, _) = scene_dir(SCENE);
    let d = dir.path();
    let a = render(d, "a", &["--samples", "0..32"]);
    let b = render(d, "b", &["--samples", "32..64", "--threads", "1"]);
    let whole = render(d, "whole", &[]);
    assert_eq!((a.meta.sample_start, a.meta.sample_end), (0, 32));
    assert_eq!((b.meta.sample_start, b.meta.sample_end), (32, 64));
    assert_eq!(a.meta.extra["verity.gamma"], "2.2");
    let stderr = verity_in(d, &["merge", "a.exr", "b.exr", "-o", "m"]).stderr;
    let stderr = String::from_utf8_lossy(&stderr);
    assert!(stderr.contains("samples 0..64"), "{stderr}");
    assert!(d.join("m.png").is_file());
    let m = read_exr(d.join("m.exr")).unwrap();

    assert_eq!((m.meta.sample_start, m.meta.sample_end), (0, 64));
    assert_eq!(m.meta.scene_hash, whole.meta.scene_hash);
    assert_eq!(
        m.meta.extra["verity.settings"],
        whole.meta.extra["verity.settings"]
    );
    assert_eq!(m.sample_count, whole.sample_count);
    assert_eq!(m.albedo, whole.albedo);
    assert_eq!(m.depth, whole.depth);
    let eps = f64::from(f32::EPSILON);
    let (va, vb) = (a.variance.unwrap(), b.variance.unwrap());
    let (vm, vw) = (m.variance.unwrap(), whole.variance.unwrap());
    let counts = a.sample_count.unwrap();
    let mut nonzero = 0;
    for i in 0..m.color.len() {
        assert_eq!(counts[i], 32.0, "pixel {i}: no sample was left out");
        for c in 0..3 {
            let (ma, mb) = (f64::from(a.color[i][c]), f64::from(b.color[i][c]));
            let (mm, mw) = (f64::from(m.color[i][c]), f64::from(whole.color[i][c]));
            // Each input mean carries half an ulp, the merged and the whole one more each.
            let tol = 0.5 * eps * (0.5 * ma.abs() + 0.5 * mb.abs() + mm.abs() + mw.abs());
            assert!(
                (mm - mw).abs() <= tol,
                "pixel {i} channel {c}: merged mean {mm} vs whole {mw} (tol {tol:e})"
            );
            // The variance: half an ulp on each input and output, and the cross term
            // (mb - ma)^2 na nb / n with |mb - ma| <= sqrt(M2 n / (na nb)) carries the
            // means' rounding: d(M2) <= 2 |mb - ma| * eps/2 (|ma| + |mb|) * na nb / n.
            let (n, na, nb) = (64.0, 32.0, 32.0);
            let v = f64::from(vw[i][c]);
            let d_max = (v * n * (n - 1.0) * n / (na * nb)).sqrt();
            let m2_err = d_max * eps * (ma.abs() + mb.abs()) * na * nb / n;
            let tol_v = eps * (f64::from(va[i][c]) + f64::from(vb[i][c]) + f64::from(vm[i][c]) + v)
                + m2_err / (n * (n - 1.0));
            let got = f64::from(vm[i][c]);
            assert!(
                (got - v).abs() <= tol_v,
                "pixel {i} channel {c}: merged variance {got} vs whole {v} (tol {tol_v:e})"
            );
            nonzero += usize::from(v > 0.0);
        }
    }
    assert!(
        nonzero > m.color.len(),
        "the scene is noisy enough to test the variance"
    );
}

/// Runs a merge that must be refused and returns its stderr, checking that nothing was
/// written and that the message names both files.
fn refused(dir: &Path, a: &str, b: &str) -> String {
    let out = verity_in(dir, &["merge", a, b, "-o", "bad"]);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{a} + {b} merged: {stderr}");
    assert!(stderr.contains(a) && stderr.contains(b), "{stderr}");
    assert!(!dir.join("bad.exr").exists() && !dir.join("bad.png").exists());
    stderr
}

#[test]
fn merge_refuses_what_is_not_one_render_and_says_why() {
    let (dir, _) = scene_dir(SCENE);
    let d = dir.path();
    let small = ["--width", "8", "--height", "6", "--spp", "8"];
    let shard = |out: &str, extra: &[&str]| {
        let mut args = small.to_vec();
        args.extend_from_slice(extra);
        render(d, out, &args);
    };
    shard("a", &["--samples", "0..4"]);
    shard("b", &["--samples", "4..8"]);
    shard("overlap", &["--samples", "3..6"]);
    shard("seed", &["--samples", "4..8", "--seed", "9"]);
    shard("indep", &["--samples", "4..8", "--sampler", "independent"]);
    shard("sobol", &["--samples", "4..8", "--sampler", "sobol"]);
    render(
        d,
        "size",
        &[
            "--width",
            "9",
            "--height",
            "6",
            "--spp",
            "8",
            "--samples",
            "4..8",
        ],
    );
    std::fs::write(
        d.join("other.toml"),
        SCENE.replace("density = 0.15", "density = 0.2"),
    )
    .unwrap();
    ok(
        d,
        &[
            "render",
            "other.toml",
            "-o",
            "scene",
            "-q",
            "--width",
            "8",
            "--height",
            "6",
            "--spp",
            "8",
            "--samples",
            "4..8",
        ],
    );
    let raster = SCENE.replace("max_depth = 4", "max_depth = 4\nintegrator = \"raster\"");
    std::fs::write(d.join("raster.toml"), raster).unwrap();
    ok(
        d,
        &[
            "render",
            "raster.toml",
            "-o",
            "raster",
            "-q",
            "--width",
            "8",
            "--height",
            "6",
            "--spp",
            "8",
            "--samples",
            "4..8",
        ],
    );
    ok(d, &["merge", "a.exr", "b.exr", "-o", "fine", "-q"]);
    // "auto" is Sobol' points: the same numbers, so the same render.
    ok(
        d,
        &["merge", "a.exr", "sobol.exr", "-o", "fine_sobol", "-q"],
    );

    let e = refused(d, "a.exr", "overlap.exr");
    assert!(e.contains("overlap in samples 3..4"), "{e}");
    let e = refused(d, "a.exr", "seed.exr");
    assert!(e.contains("settings") && e.contains("seed 0 vs 9"), "{e}");
    let e = refused(d, "a.exr", "indep.exr");
    assert!(e.contains("sampler Sobol vs Independent"), "{e}");
    let e = refused(d, "a.exr", "size.exr");
    assert!(e.contains("size (8x6 vs 9x6)"), "{e}");
    let e = refused(d, "a.exr", "scene.exr");
    assert!(e.contains("scene (scene_hash"), "{e}");
    let e = refused(d, "a.exr", "raster.exr");
    assert!(e.contains("integrator (path vs raster)"), "{e}");
    // A file merged from shards still knows its samples.
    let e = refused(d, "fine.exr", "overlap.exr");
    assert!(e.contains("samples 0..8"), "{e}");
    // One file is not a merge, a missing one is named.
    assert!(
        !verity_in(d, &["merge", "a.exr", "-o", "x"])
            .status
            .success()
    );
    let out = verity_in(d, &["merge", "a.exr", "missing.exr", "-o", "bad"]);
    let e = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        e.contains("missing.exr") && e.matches("No such file").count() == 1,
        "{e}"
    );
    assert!(!d.join("bad.exr").exists());
}

/// The radiance line of a replay: (R, G, B) as printed (shortest round-trip f64).
fn replayed(stdout: &str) -> [f64; 3] {
    let line = stdout.lines().next().unwrap();
    let values: Vec<f64> = line
        .split("radiance ")
        .nth(1)
        .unwrap_or_else(|| panic!("no radiance in `{line}`"))
        .split_whitespace()
        .map(|v| v.parse().unwrap())
        .collect();
    [values[0], values[1], values[2]]
}

#[test]
fn a_replayed_sample_is_the_pixel_of_a_one_sample_render_of_it() {
    for (label, text) in [
        ("path", SCENE.to_string()),
        (
            "raster",
            SCENE.replace("max_depth = 4", "max_depth = 4\nintegrator = \"raster\""),
        ),
    ] {
        let (dir, _) = scene_dir(&text);
        let d = dir.path();
        for sample in [0u64, 5, 63] {
            let range = format!("{sample}..{}", sample + 1);
            let one = render(d, "one", &["--samples", &range]);
            let before = listing(d);
            for (x, y) in [(0usize, 0usize), (10, 9), (19, 13), (7, 4)] {
                let stdout = ok(
                    d,
                    &[
                        "render",
                        "scene.toml",
                        "--pixel",
                        &format!("{x},{y}"),
                        "--sample",
                        &sample.to_string(),
                    ],
                );
                let v = replayed(&stdout);
                let px = one.color[y * one.width + x];
                assert_eq!(
                    v.map(|c| (c as f32).to_bits()),
                    px.map(f32::to_bits),
                    "{label}: pixel {x},{y} sample {sample}: replay {v:?} vs render {px:?}\n{stdout}"
                );
                if label == "path" {
                    assert!(stdout.contains("path (radiance so far"), "{stdout}");
                    assert!(!stdout.contains("warning"), "{stdout}");
                }
            }
            assert_eq!(before, listing(d), "{label}: a replay wrote files");
        }
    }
    // Outside the image, or half the flags: refused.
    let (dir, _) = scene_dir(SCENE);
    for args in [
        &["render", "scene.toml", "--pixel", "20,0", "--sample", "0"][..],
        &["render", "scene.toml", "--pixel", "3,4"][..],
        &["render", "scene.toml", "--sample", "3"][..],
        &["render", "scene.toml", "--pixel", "3;4", "--sample", "1"][..],
        &["render", "scene.toml", "--samples", "5..5"][..],
    ] {
        let out = verity_in(dir.path(), args);
        assert!(!out.status.success(), "{args:?} was accepted");
    }
}
