//! Participating media end to end: absorbing fog against closed forms, the furnace, single
//! scattering against an independent quadrature along every pixel's ray, and every
//! estimator combination against every other on a noise medium.

use crate::common::*;
use glam::DVec3;
use std::f64::consts::PI;

/// Adaptive Simpson quadrature of f over [a, b] to relative tolerance `tol`, started on 256
/// panels so that a narrow feature (a spot beam crossed by the ray) cannot hide between the
/// first few points.
fn adaptive_simpson(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    let panels = 256;
    let h = (b - a) / panels as f64;
    (0..panels)
        .map(|k| {
            simpson_panel(
                f,
                a + k as f64 * h,
                a + (k + 1) as f64 * h,
                tol / panels as f64,
            )
        })
        .sum()
}

fn simpson_panel(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    #[allow(clippy::too_many_arguments)]
    fn rec(
        f: &dyn Fn(f64) -> f64,
        a: f64,
        b: f64,
        fa: f64,
        fm: f64,
        fb: f64,
        whole: f64,
        tol: f64,
        depth: u32,
    ) -> f64 {
        let m = 0.5 * (a + b);
        let (lm, rm) = (0.5 * (a + m), 0.5 * (m + b));
        let (flm, frm) = (f(lm), f(rm));
        let left = (m - a) / 6.0 * (fa + 4.0 * flm + fm);
        let right = (b - m) / 6.0 * (fm + 4.0 * frm + fb);
        if depth == 0 || (left + right - whole).abs() <= 15.0 * tol {
            left + right + (left + right - whole) / 15.0
        } else {
            rec(f, a, m, fa, flm, fm, left, tol / 2.0, depth - 1)
                + rec(f, m, b, fm, frm, fb, right, tol / 2.0, depth - 1)
        }
    }
    let (fa, fm, fb) = (f(a), f(0.5 * (a + b)), f(b));
    let whole = (b - a) / 6.0 * (fa + 4.0 * fm + fb);
    rec(
        f,
        a,
        b,
        fa,
        fm,
        fb,
        whole,
        tol * whole.abs().max(1e-300),
        12,
    )
}

fn hg(cos: f64, g: f64) -> f64 {
    (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * cos).powf(1.5))
}

/// The ray's parameter interval inside an axis-aligned box (slabs), if any.
fn slab(o: DVec3, d: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, f64)> {
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for i in 0..3 {
        let inv = 1.0 / d[i];
        let (a, b) = ((lo[i] - o[i]) * inv, (hi[i] - o[i]) * inv);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
    }
    (t1 > t0).then_some((t0, t1))
}

const PLANE_W: usize = 48;
const PLANE_H: usize = 36;

#[test]
fn absorbing_fog_attenuates_the_camera_leg_and_the_light_leg() {
    let (lp, i, rho) = (DVec3::new(0.4, 1.2, 0.2), 6.0, 0.7);
    for (density, falloff, base) in [(0.35, 0.0, 0.0), (0.5, 0.8, 0.3)] {
        for transmittance in ["analytic", "ratio_tracking", "delta_tracking"] {
            let text = format!(
                r#"
[render]
width = {PLANE_W}
height = {PLANE_H}
spp = 64
max_depth = 1
transmittance = "{transmittance}"
[camera]
eye = [0.0, 2.5, 3.5]
target = [0.0, 0.0, 0.0]
fov_y = 60.0
[[material]]
name = "m"
albedo = {rho}
[[object]]
shape = "plane"
scale = 3.0
material = "m"
[[light]]
kind = "point"
position = [{}, {}, {}]
intensity = {i}
[medium]
density = {density}
falloff = {falloff}
base_height = {base}
albedo = 0.0
"#,
                lp.x, lp.y, lp.z
            );
            let scene = scene(&text);
            // Optical depth by Simpson on the density, independent of the renderer's closed form.
            let tau = |a: DVec3, b: DVec3| {
                let sigma = |t: f64| density * (-falloff * (a.y + (b.y - a.y) * t - base)).exp();
                adaptive_simpson(&sigma, 0.0, 1.0, 1e-10) * (b - a).length()
            };
            let eye = DVec3::new(0.0, 2.5, 3.5);
            let rays: Vec<_> = (0..12 * 9)
                .map(|k| {
                    scene.camera.ray(
                        (k % 12) as f64 * 4.0 + 2.0,
                        (k / 12) as f64 * 4.0 + 2.0,
                        PLANE_W as u32,
                        PLANE_H as u32,
                    )
                })
                .collect();
            let expected: Vec<f64> = rays
                .iter()
                .map(|ray| {
                    let d = ray.d.as_dvec3();
                    if d.y >= 0.0 {
                        return 0.0;
                    }
                    let p = eye + d * (-eye.y / d.y);
                    if p.x.abs() > 3.0 || p.z.abs() > 3.0 {
                        return 0.0;
                    }
                    let v = lp - p;
                    rho / PI * i * v.y / v.length().powi(3) * (-tau(eye, p) - tau(p, lp)).exp()
                })
                .collect();
            let stats = ray_stats(&scene, &rays, 2048);
            assert_z(
                &format!("absorbing {density}/{falloff}, {transmittance}"),
                z_rays(&stats, &expected, None, 1e-5),
                5.0,
            );
        }
    }
}

#[test]
fn furnace_a_bounded_albedo_one_medium_under_uniform_light_shows_l() {
    for (transmittance, sampling) in [
        ("analytic", "free_flight"),
        ("delta_tracking", "mis"),
        ("ratio_tracking", "equiangular"),
    ] {
        for noise in [
            "",
            "noise = { frequency = 1.5, amplitude = 0.8, octaves = 3, seed = 2 }",
        ] {
            let text = format!(
                r#"
[render]
width = 24
height = 18
spp = 16
max_depth = 1024
transmittance = "{transmittance}"
medium_sampling = "{sampling}"
[camera]
eye = [0.0, 0.5, 4.0]
target = [0.0, 0.0, 0.0]
[environment]
radiance = 0.75
[medium]
density = 1.5
falloff = 0.4
albedo = 1.0
g = 0.5
bounds = {{ min = [-1.0, -1.0, -1.0], max = [1.0, 1.0, 1.0] }}
{noise}
"#
            );
            let r = run(&scene(&text), None);
            for p in &r.film.pixels {
                for c in 0..3 {
                    // Every path that escapes carries exactly L: throughput stays 1.
                    assert!(
                        (p.mean[c] - 0.75).abs() < 1e-6,
                        "{transmittance}/{sampling} {noise}: {} instead of 0.75",
                        p.mean[c]
                    );
                }
            }
        }
    }
}

const SS_W: usize = 24;
const SS_H: usize = 18;

/// Single scattering of a point or spot light in a bounded uniform medium, no surfaces:
/// every pixel against adaptive quadrature of the single-scattering integral along its rays.
fn single_scattering(
    light: &str,
    (sampling, phase, falloff): (&str, &str, &str),
    transmittance: &str,
    radiance_at: &dyn Fn(DVec3, DVec3) -> f64,
) {
    // g = 0.3 and sigma = 0.6 are also what `radiance_at` closures assume.
    let (sigma, albedo, g) = (0.6, 0.8, 0.3);
    // The camera is inside the box, so that every ray crosses a good length of medium: a
    // ray that only clips a corner scatters so rarely that 256 samples may all miss,
    // showing a variance of 0 where the truth is not 0.
    let (lo, hi) = (DVec3::splat(-1.5), DVec3::new(1.5, 1.5, 6.0));
    let text = format!(
        r#"
[render]
width = {SS_W}
height = {SS_H}
spp = 2
max_depth = 1
medium_sampling = "{sampling}"
equiangular_phase = "{phase}"
equiangular_falloff = "{falloff}"
transmittance = "{transmittance}"
[camera]
eye = [0.0, 0.3, 5.0]
target = [0.0, 0.0, 0.0]
fov_y = 45.0
{light}
[medium]
density = {sigma}
albedo = {albedo}
g = {g}
bounds = {{ min = [-1.5, -1.5, -1.5], max = [1.5, 1.5, 6.0] }}
"#
    );
    let scene = scene(&text);
    // The pixel-centre rays, each sampled many times: the oracle is an integral along a ray.
    let rays: Vec<_> = (0..SS_W * SS_H)
        .map(|k| {
            scene.camera.ray(
                (k % SS_W) as f64 + 0.5,
                (k / SS_W) as f64 + 0.5,
                SS_W as u32,
                SS_H as u32,
            )
        })
        .collect();
    let (expected, ff_var): (Vec<f64>, Vec<f64>) = rays
        .iter()
        .map(|ray| {
            let (o, d) = (ray.o.as_dvec3(), ray.d.as_dvec3());
            let Some((t0, t1)) = slab(o, d, lo, hi) else {
                return (0.0, 0.0);
            };
            // Transmittance from the box's entry to p, times sigma_s, times what arrives
            // at p from the light towards the camera (phase and light leg included).
            let f = |t: f64| (-sigma * (t - t0)).exp() * sigma * albedo * radiance_at(o + d * t, d);
            let mean = adaptive_simpson(&f, t0, t1, 1e-8);
            // Free flight collides with density sigma T and scores albedo times the rest:
            // its second moment, for the variance floor of rare grazing contributions.
            let f2 = |t: f64| {
                (-sigma * (t - t0)).exp() * sigma * (albedo * radiance_at(o + d * t, d)).powi(2)
            };
            (
                mean,
                (adaptive_simpson(&f2, t0, t1, 1e-8) - mean * mean).max(0.0),
            )
        })
        .unzip();
    let stats = ray_stats(&scene, &rays, 512);
    // Points and directions are f32: where a ray grazes a spot's cone the falloff's ramp
    // (cos s - cos outer, in f32) loses its digits to the rounding of the point. Two rays
    // at 2e-13 and 2e-12 of the brightest's 8.6e-3 are 5% and 0.2% off for that reason,
    // errors of 1e-12 of the brightest, which the falloff samples' small variance would
    // show as z 17 and 27. Every ray's standard error is floored at 1e-9 of the brightest
    // ray's value, a thousand times that error.
    let scale = expected.iter().fold(0.0f64, |m, &e| m.max(e));
    let rounding = (1e-9 * scale).powi(2) * stats.first().map_or(1, |s| s.n) as f64;
    let floor: Vec<f64> = (0..rays.len())
        .map(|i| {
            rounding.max(if sampling == "free_flight" {
                ff_var[i]
            } else {
                0.0
            })
        })
        .collect();
    let floor = Some(&floor[..]);
    assert_z(
        &format!(
            "single scattering, {sampling} (equiangular_phase {phase}, equiangular_falloff {falloff}), {transmittance}"
        ),
        z_rays(&stats, &expected, floor, 1e-5),
        6.0,
    );
}

#[test]
fn single_scattering_of_a_point_light_matches_quadrature_with_every_distance_sampler() {
    let (lp, i, sigma, g) = (DVec3::new(0.3, 0.2, 0.1), 2.0, 0.6, 0.3);
    let light = format!(
        "[[light]]\nkind = \"point\"\nposition = [{}, {}, {}]\nintensity = {i}",
        lp.x, lp.y, lp.z
    );
    let li = move |p: DVec3, d: DVec3| {
        let v = lp - p;
        let r = v.length();
        hg((v / r).dot(d), g) * i / (r * r) * (-sigma * r).exp()
    };
    // Tracking estimators are held against the analytic one in the noise-fog test below: in
    // a medium without noise their majorant is the density itself and they degenerate to a
    // 0-or-1 estimate, whose rare large values defeat a z-test at this sample count.
    // The equiangular samples with and without the phase function in their density.
    for sampling in [
        ("free_flight", "auto", "auto"),
        ("equiangular", "on", "auto"),
        ("equiangular", "off", "auto"),
        ("mis", "on", "auto"),
        ("mis", "off", "auto"),
    ] {
        single_scattering(&light, sampling, "analytic", &li);
    }
}

#[test]
fn single_scattering_of_a_spot_beam_matches_quadrature() {
    let (lp, axis, i, sigma, g) = (
        DVec3::new(0.2, 1.2, 0.0),
        DVec3::new(-0.1, -1.0, 0.2).normalize(),
        5.0,
        0.6,
        0.3,
    );
    let (ci, co) = (10f64.to_radians().cos(), 20f64.to_radians().cos());
    let light = format!(
        "[[light]]\nkind = \"spot\"\nposition = [{}, {}, {}]\ndirection = [{}, {}, {}]\ninner_angle = 10.0\nouter_angle = 20.0\nintensity = {i}",
        lp.x, lp.y, lp.z, axis.x, axis.y, axis.z
    );
    let li = move |p: DVec3, d: DVec3| {
        let v = lp - p;
        let r = v.length();
        let t = (((-v / r).dot(axis) - co) / (ci - co)).clamp(0.0, 1.0);
        hg((v / r).dot(d), g) * i * t * t / (r * r) * (-sigma * r).exp()
    };
    // The equiangular samples towards the spot by its falloff (equiangular_falloff, the
    // default) and without it, each with and without the phase function.
    for sampling in [
        ("equiangular", "on", "on"),
        ("equiangular", "off", "on"),
        ("equiangular", "on", "off"),
        ("equiangular", "off", "off"),
        ("mis", "on", "on"),
        ("mis", "off", "on"),
        ("mis", "on", "off"),
        ("free_flight", "auto", "auto"),
    ] {
        single_scattering(&light, sampling, "analytic", &li);
    }
}

#[test]
fn every_estimator_combination_renders_the_same_noise_fog_image() {
    let base = |transmittance: &str, sampling: &str| {
        format!(
            r#"
[render]
width = 20
height = 15
spp = 128
max_depth = 3
transmittance = "{transmittance}"
march_step = 0.01
medium_sampling = "{sampling}"
[camera]
eye = [0.0, 1.0, 4.0]
target = [0.0, 0.3, 0.0]
[environment]
radiance = 0.1
[[material]]
name = "m"
albedo = 0.6
[[object]]
shape = "plane"
scale = 3.0
material = "m"
[[light]]
kind = "spot"
position = [0.0, 2.0, 0.0]
direction = [0.2, -1.0, 0.0]
inner_angle = 15.0
outer_angle = 30.0
intensity = 8.0
[[light]]
kind = "line"
a = [-1.0, 0.8, -0.5]
b = [0.5, 0.6, 0.5]
intensity = 2.0
[medium]
density = 0.8
falloff = 0.5
albedo = 0.85
g = 0.4
bounds = {{ min = [-3.0, -0.5, -3.0], max = [3.0, 2.5, 3.0] }}
noise = {{ frequency = 1.2, amplitude = 0.7, octaves = 3, seed = 5 }}
"#
        )
    };
    let reference = run(&scene(&base("ratio_tracking", "mis")), None);
    for (t, s) in [
        ("ratio_tracking", "free_flight"),
        ("ratio_tracking", "equiangular"),
        ("delta_tracking", "mis"),
        ("delta_tracking", "free_flight"),
        ("ray_march", "mis"),
    ] {
        let other = run(&scene(&base(t, s)), None);
        // Compare 5 x 5 blocks of pixels: each block mean averages 3200 samples, enough for
        // the skew of tracking estimators to wash out of the z-scores.
        let (mut max_z, mut sum_z, mut n) = (0.0f64, 0.0, 0);
        for by in 0..3 {
            for bx in 0..4 {
                for c in 0..3 {
                    let (mut ma, mut mb, mut va, mut vb) = (0.0, 0.0, 0.0, 0.0);
                    for y in by * 5..by * 5 + 5 {
                        for x in bx * 5..bx * 5 + 5 {
                            let (a, b) = (
                                &reference.film.pixels[y * 20 + x],
                                &other.film.pixels[y * 20 + x],
                            );
                            ma += a.mean[c] / 25.0;
                            mb += b.mean[c] / 25.0;
                            va += a.var_of_mean()[c] / 625.0;
                            vb += b.var_of_mean()[c] / 625.0;
                        }
                    }
                    let z = (ma - mb) / (va + vb).sqrt();
                    max_z = max_z.max(z.abs());
                    sum_z += z;
                    n += 1;
                }
            }
        }
        assert_z(
            &format!("{t}/{s} against ratio_tracking/mis"),
            (max_z, sum_z / n as f64, n),
            4.5,
        );
    }
}
