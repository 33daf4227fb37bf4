//! Lights inside fog: the direction mixture (`direction_sampling`) and the split camera
//! segment (`medium_split`) against the v0.1 estimators they replace.
//!
//! - Unbiased: on the example scenes with lights inside fog, every combination renders
//!   the same image as v0.1's BSDF sampling with free flight's binary choice, image mean
//!   and 4 x 4 blocks z-tested with both variances.
//! - Bounded variance: for a point light in a thin unbounded medium seen after one
//!   scattering, the second moment of the one-scatter estimator, decade by decade of the
//!   angle between the continuation and the direction to the light: with BSDF (phase)
//!   sampling every decade adds as much as the one before (the log divergence), with the
//!   mixture each adds a tenth of the one before (a convergent sum).
//! - The plan: where auto turns each on, and that `render -v` says so.

use crate::common;

use std::f64::consts::PI;
use std::path::Path;

use glam::{DVec3, Vec3};
use verity::SceneDesc;
use verity::integrator::direction::{Aims, BSDF_FRACTION};
use verity::light::{Light, PointLight};
use verity::medium::{equiangular, phase};
use verity::plan::Plan;

fn load(name: &str) -> SceneDesc {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    SceneDesc::load(&root.join("scenes").join(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Renders a scene with the given `[render]` estimator keys.
fn render_with(
    desc: &SceneDesc,
    size: (u32, u32),
    spp: u32,
    seed: u64,
    direction: &str,
    split: &str,
    lit: &str,
) -> verity::render::RenderResult {
    use verity::scene::desc::{
        DIRECTION_SAMPLING_CHOICES, LIT_SURFACE_SAMPLING_CHOICES, MEDIUM_SPLIT_CHOICES, pick,
    };
    let mut d = desc.clone();
    d.render.width = size.0;
    d.render.height = size.1;
    d.render.spp = spp;
    d.render.seed = seed;
    d.render.direction_sampling = pick("direction", direction, DIRECTION_SAMPLING_CHOICES).unwrap();
    d.render.medium_split = pick("split", split, MEDIUM_SPLIT_CHOICES).unwrap();
    d.render.lit_surface_sampling = pick("lit", lit, LIT_SURFACE_SAMPLING_CHOICES).unwrap();
    common::run(&verity::Scene::build(&d).unwrap(), None)
}

#[test]
fn mixture_and_split_render_the_v01_image() {
    // (scene, size, spp of the v0.1 side, spp of the others)
    let cases: &[(&str, (u32, u32), u32, u32)] = &[
        ("spot.toml", (48, 36), 1024, 256),
        ("line_light.toml", (48, 36), 512, 128),
        ("showcase.toml", (64, 36), 512, 128),
        ("bench/three_lights_fog.toml", (48, 32), 1024, 256),
    ];
    let nb = 4;
    let mut failures = Vec::new();
    for &(name, size, spp_old, spp_new) in cases {
        let desc = load(name);
        let old = common::blocks(
            &render_with(&desc, size, spp_old, 11, "bsdf", "none", "off"),
            nb,
        );
        for (direction, split, lit) in [
            ("mixture", "camera", "on"),
            ("mixture", "camera", "off"),
            ("mixture", "none", "auto"),
            ("bsdf", "camera", "auto"),
        ] {
            let new = common::blocks(
                &render_with(&desc, size, spp_new, 12, direction, split, lit),
                nb,
            );
            // 17 values per configuration, 16 configurations: 4.5 sigma is a
            // one-in-30000 event for each.
            failures.extend(common::block_departures(
                &format!("{name} {direction}/{split}/{lit} against v0.1's estimator,"),
                &old,
                &new,
                4.5,
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The second moment of the one-scatter estimator per decade of theta, for continuation
/// densities `pdf` (per steradian, about the direction to the light): vertex c at
/// distance 1 from a point light of unit intensity in a thin unbounded medium (sigma_s
/// and the transmittance taken as 1, isotropic phase). The continuation's estimator is
/// f(w) G(w) / p(w), G the equiangular estimate of the light scattered along c + t w
/// (exact for an isotropic phase without attenuation: its pdf is the integrand's shape).
/// Each decade's integral of (f G)^2 / p is estimated with directions uniform in the
/// decade's band.
fn second_moment_by_decade(pdf: &dyn Fn(DVec3) -> f64, decades: usize) -> Vec<f64> {
    let c = DVec3::ZERO;
    let a = DVec3::Z;
    let f = 1.0 / (4.0 * PI);
    let mut rng = verity::math::rng::SampleRng::new(5, 0, 0);
    let mut out = Vec::new();
    for k in 0..decades {
        let (th_hi, th_lo) = (10f64.powi(-(k as i32)), 10f64.powi(-(k as i32) - 1));
        let (z_lo, z_hi) = (th_hi.cos(), th_lo.cos());
        let band = 2.0 * PI * (z_hi - z_lo);
        let n = 20_000;
        let mut sum = 0.0;
        for _ in 0..n {
            // Uniform in solid angle within the band: cos theta uniform. Written as
            // 1 - cos to keep tiny angles exact.
            let (om_lo, om_hi) = (1.0 - z_hi, 1.0 - z_lo);
            let one_minus = om_lo + rng.f64() * (om_hi - om_lo);
            let sin = (one_minus * (2.0 - one_minus)).sqrt();
            let phi = 2.0 * PI * rng.f64();
            let w = DVec3::new(sin * phi.cos(), sin * phi.sin(), 1.0 - one_minus);
            // Far enough for the ray's integral, near enough that equiangular sampling's
            // floor on the distance (1e-9 of the interval) stays below the rays' D.
            let t_max = 100.0;
            let (t, p_t) = equiangular::sample(c, w, 0.0, t_max, a, 0.0, rng.f64()).unwrap();
            let g = 1.0 / ((c + w * t - a).length_squared() * p_t);
            let x = f * g;
            let p = pdf(w);
            sum += x * x / p;
        }
        out.push(band * sum / n as f64);
    }
    out
}

#[test]
fn mixture_bounds_the_variance_of_light_scattered_near_a_light() {
    let light = Light::Point(PointLight {
        position: Vec3::Z,
        intensity: Vec3::ONE,
        range: None,
    });
    let mut aims = Aims::default();
    aims.at(DVec3::ZERO, None, std::iter::once((&light, f64::INFINITY)));
    let g = 0.0;
    let phase_pdf = |w: DVec3| phase::hg_eval(w.dot(DVec3::Z), g);
    let mix_pdf = |w: DVec3| BSDF_FRACTION * phase_pdf(w) + (1.0 - BSDF_FRACTION) * aims.pdf(w);
    let decades = 6;
    let bsdf = second_moment_by_decade(&phase_pdf, decades);
    let mix = second_moment_by_decade(&mix_pdf, decades);
    // BSDF: (pi - theta)^2 / (2 sin theta) per unit theta: every decade adds about
    // pi^2 ln(10) / 2 = 11.4, without end.
    for k in 1..decades {
        assert!(
            bsdf[k] > 0.8 * bsdf[k - 1] && bsdf[k] > 10.0,
            "bsdf decade {k}: {bsdf:?}"
        );
    }
    let total_bsdf: f64 = bsdf.iter().sum();
    assert!(total_bsdf > 55.0, "{bsdf:?}");
    // Mixture: about pi^3 / (2 (1 - alpha)) (pi - theta) / sin theta per unit solid
    // angle: each decade a tenth of the one before, the sum bounded.
    for k in 2..decades {
        assert!(mix[k] < 0.15 * mix[k - 1], "mixture decade {k}: {mix:?}");
    }
    let total_mix: f64 = mix.iter().sum();
    let tail: f64 = mix[3..].iter().sum();
    assert!(tail < 0.01 * total_mix, "{mix:?}");
}

#[test]
fn plan_mixes_and_splits_where_lights_are_inside_scattering_fog() {
    let plan = |desc: &SceneDesc| Plan::of(&verity::Scene::build(desc).unwrap());
    // The spot light inside fog: both on, aimed at the spot.
    let p = plan(&load("spot.toml"));
    assert_eq!(
        p.direction.as_ref().map(|d| d.lights.clone()),
        Some(vec![0])
    );
    assert!(p.medium.unwrap().split);
    assert!(p.to_string().contains("directions: mixture"), "{p}");
    // Surfaces only: no light to aim through (the lit ball is aimed at by its cone,
    // tests/it/spheres.rs; without it the BSDF alone).
    let p = plan(&load("bench/surfaces.toml"));
    assert!(p.medium.is_none());
    assert!(p.direction.as_ref().is_some_and(|d| d.lights.is_empty()));
    let mut surfaces = load("bench/surfaces.toml");
    surfaces.render.lit_sphere_sampling = verity::scene::desc::LitSphereSamplingChoice::Off;
    let p = plan(&surfaces);
    assert!(p.direction.is_none() && p.medium.is_none());
    assert!(
        p.to_string()
            .contains("directions: BSDF/phase sampling alone"),
        "{p}"
    );
    // A light far outside the medium's bounds: BSDF alone, with the reason.
    let mut far = load("spot.toml");
    if let verity::scene::desc::LightDesc::Spot { position, .. } = &mut far.lights[0] {
        *position = DVec3::new(0.0, 40.0, 0.0);
    } else {
        panic!("spot.toml's first light is a spot");
    }
    // (No light is aimed at; the spot-lit ball may still be, by its cone: tests/it/spheres.rs.)
    let no_aims = |p: &Plan| p.direction.as_ref().is_none_or(|d| d.lights.is_empty());
    let p = plan(&far);
    assert!(no_aims(&p), "{p}");
    assert!(
        p.notes
            .iter()
            .any(|n| n.contains("no light inside or near the medium")),
        "{p}"
    );
    // The showcase's lights hang where its height fog has thinned out: not aimed at.
    let p = plan(&load("showcase.toml"));
    assert!(no_aims(&p), "{p}");
    assert!(
        p.notes.iter().any(|n| n.contains("in fog thinner than")),
        "{p}"
    );
    assert!(p.medium.unwrap().split_camera);
    // max_depth 1: no continuation gathers.
    let mut d1 = load("spot.toml");
    d1.render.max_depth = 1;
    assert!(plan(&d1).direction.is_none());
    // Forced by the key, and off by the key.
    let mut m = load("bench/surfaces.toml");
    m.render.direction_sampling = verity::scene::desc::DirectionSamplingChoice::Mixture;
    assert!(plan(&m).direction.is_some());
    let mut b = load("spot.toml");
    b.render.direction_sampling = verity::scene::desc::DirectionSamplingChoice::Bsdf;
    b.render.medium_split = verity::scene::desc::MediumSplitChoice::None;
    let p = plan(&b);
    assert!(p.direction.is_none() && !p.medium.unwrap().split);
}

#[test]
fn render_flags_and_scene_keys_name_the_choices() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/spot.toml");
    let out = common::cli::verity()
        .args([
            "render", "-v", "--spp", "1", "--width", "8", "--height", "6",
        ])
        .arg(&scene)
        .arg("-o")
        .arg(dir.path().join("x"))
        .args([
            "--direction-sampling",
            "mixture",
            "--medium-split",
            "camera",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("directions: mixture"), "{err}");
    assert!(err.contains("camera segment split"), "{err}");
    let out = common::cli::verity()
        .args(["render", "--direction-sampling", "mix"])
        .arg(&scene)
        .arg("-o")
        .arg(dir.path().join("y"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("\"bsdf\"") && err.contains("\"mixture\""),
        "{err}"
    );
    assert!(!dir.path().join("y.exr").exists());
    // The scene key, misspelt, names the line and the closest word.
    let text = "[render]\ndirection_sampling = \"mixtures\"\n";
    let e = SceneDesc::parse(Path::new("s.toml"), Path::new("."), text).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("direction_sampling")
            && msg.contains("s.toml:2")
            && msg.contains("did you mean \"mixture\""),
        "{msg}"
    );
}

/// The beam aim's reach (plan::spot_reach): a spot `h` above a floor, pointing straight
/// down with half-angle `gamma`, lights the floor out to h / cos(gamma) from its apex;
/// the beam is aimed no farther, whether the fog's box or the floor ends it.
#[test]
fn the_beam_is_aimed_only_as_far_as_the_fog_and_the_floor_reach() {
    let (h, gamma) = (4.0f64, 24.0f64);
    let text = |bounds: &str, floor: bool| {
        format!(
            r#"
[render]
width = 8
height = 6
max_depth = 2
[camera]
eye = [0.0, 2.0, 7.0]
target = [0.0, 0.6, 0.0]
[[material]]
name = "grey"
albedo = 0.5
{}
[[light]]
kind = "spot"
position = [0.0, {h}, 0.0]
direction = [0.0, -1.0, 0.0]
inner_angle = 10.0
outer_angle = {gamma}
intensity = 100.0
[medium]
density = 0.2
albedo = 0.9
{bounds}
"#,
            if floor {
                "[[object]]\nshape = \"plane\"\nmaterial = \"grey\"\nscale = 20.0"
            } else {
                ""
            }
        )
    };
    let reach = |bounds: &str, floor: bool| {
        let scene = crate::common::scene(&text(bounds, floor));
        let d = Plan::of(&scene)
            .direction
            .expect("the mixture aims at the spot");
        assert_eq!(d.lights, vec![0]);
        d.reach[0]
    };
    let slant = h / gamma.to_radians().cos();
    // The floor in unbounded fog.
    let r = reach("", true);
    assert!(
        r >= slant && r <= 1.03 * slant,
        "floor: {r} against {slant}"
    );
    // A box that ends 1 m above the floor ends the beam first.
    let high = (h - 1.0) / gamma.to_radians().cos();
    let r = reach(
        "bounds = { min = [-20.0, 1.0, -20.0], max = [20.0, 10.0, 20.0] }",
        true,
    );
    assert!(r >= high && r <= 1.03 * high, "box: {r} against {high}");
    // Neither: the beam is not cut (four times the apex's distance, as before).
    assert_eq!(reach("", false), f64::INFINITY);
}
