//! Physically based surfaces: the glTF metallic-roughness BRDF, textures and emitting
//! surfaces, end to end, each against something that could disagree: closed forms (Lambert's
//! polygon formula, the raster model's formula written out again), quadrature of the BRDF's
//! directional albedo (furnaces), texel positions, and error messages for bad input.

use std::f64::consts::PI;
use std::path::Path;

use crate::common::*;
use glam::{DVec3, Vec3};
use verity::geometry::Ray;
use verity::material::{GltfBrdf, MicrofacetSampling};
use verity::plan::{EmitterSampling, Plan};

/// The glTF BRDF as SCENE_FORMAT.md writes it, in f64 (l to the light, v to the viewer).
fn gltf_brdf(base: DVec3, metallic: f64, roughness: f64, l: DVec3, v: DVec3, n: DVec3) -> DVec3 {
    let (diffuse, specular_over_d, d) = gltf_brdf_lobes(base, metallic, roughness, l, v, n);
    diffuse + specular_over_d * d
}

/// [`gltf_brdf`]'s two lobes: the diffuse one, and the specular one as (specular / D, D),
/// D the GGX distribution of the half vector.
fn gltf_brdf_lobes(
    base: DVec3,
    metallic: f64,
    roughness: f64,
    l: DVec3,
    v: DVec3,
    n: DVec3,
) -> (DVec3, DVec3, f64) {
    let alpha = roughness * roughness;
    let a2 = alpha * alpha;
    let h = (l + v).normalize();
    let (nh, nl, nv) = (n.dot(h), n.dot(l), n.dot(v));
    let chi = |x: f64| if x > 0.0 { 1.0 } else { 0.0 };
    let d = a2 * chi(nh) / (PI * (nh * nh * (a2 - 1.0) + 1.0).powi(2));
    let vis = chi(h.dot(l)) * chi(h.dot(v))
        / ((nl.abs() + (a2 + (1.0 - a2) * nl * nl).sqrt())
            * (nv.abs() + (a2 + (1.0 - a2) * nv * nv).sqrt()));
    let w = (1.0 - v.dot(h).abs()).powi(5);
    let metal = vis * (base + (DVec3::ONE - base) * w);
    let f = 0.04 + 0.96 * w;
    let diffuse = (1.0 - metallic) * (1.0 - f) * base / PI;
    let specular = (1.0 - metallic) * DVec3::splat(f * vis) + metallic * metal;
    (diffuse, specular, d)
}

// ---------------------------------------------------------------------------------------
// Emitting surfaces

/// A Lambertian floor (albedo 0.6) under a two-sided emitting square [-0.5, 0.5]^2 at
/// height 1 (radiance 2), direct light only.
const EMITTER_SCENE: &str = r#"
[render]
max_depth = 1
[[material]]
name = "floor"
albedo = 0.6
[[material]]
name = "lamp"
albedo = 0.0
emission = 2.0
[[object]]
shape = "plane"
scale = 3.0
material = "floor"
[[object]]
shape = "plane"
scale = [0.5, 1.0, 0.5]
rotate = [180.0, 0.0, 0.0]
translate = [0.0, 1.0, 0.0]
material = "lamp"
"#;

/// The irradiance at p (normal n) of a uniform polygon of radiance `le` entirely above
/// p's tangent plane: Lambert's formula E = le / 2 |sum_k theta_k n . g_k|, theta_k the
/// angle the edge k subtends at p and g_k the unit normal of the plane through p and it.
fn polygon_irradiance(p: DVec3, n: DVec3, q: &[DVec3], le: f64) -> f64 {
    let mut s = 0.0;
    for k in 0..q.len() {
        let a = (q[k] - p).normalize();
        let b = (q[(k + 1) % q.len()] - p).normalize();
        let theta = a.dot(b).clamp(-1.0, 1.0).acos();
        s += theta * n.dot(a.cross(b).normalize());
    }
    0.5 * le * s.abs()
}

#[test]
fn emitting_square_over_a_floor_is_lamberts_polygon_formula_with_and_without_mis() {
    let scene = scene(EMITTER_SCENE);
    assert_eq!(scene.emitters.triangles.len(), 2);
    let eye = Vec3::new(0.0, 0.4, 2.5);
    let square = [
        DVec3::new(-0.5, 1.0, -0.5),
        DVec3::new(0.5, 1.0, -0.5),
        DVec3::new(0.5, 1.0, 0.5),
        DVec3::new(-0.5, 1.0, 0.5),
    ];
    let mut rays = Vec::new();
    let mut expected = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            let p = DVec3::new(-1.6 + 0.8 * i as f64, 0.0, -1.6 + 0.8 * j as f64);
            rays.push(Ray::new(eye, (p.as_vec3() - eye).normalize()));
            expected.push(0.6 / PI * polygon_irradiance(p, DVec3::Y, &square, 2.0));
        }
    }
    // Seen directly from below, the emitter is its radiance, exactly.
    rays.push(Ray::new(eye, (Vec3::new(0.1, 1.0, 0.2) - eye).normalize()));
    expected.push(2.0);
    for mode in [
        EmitterSampling::Mis,
        EmitterSampling::LightOnly,
        EmitterSampling::BsdfOnly,
    ] {
        let mut plan = Plan::of(&scene);
        assert_eq!(plan.emitters, Some(EmitterSampling::Mis));
        plan.emitters = Some(mode);
        let stats = ray_stats_with(&scene, &plan, &rays, 6000);
        assert_z(
            &format!("emitting square, {mode:?}"),
            z_rays(&stats, &expected, None, 1e-5),
            4.5,
        );
    }
}

#[test]
fn a_scene_without_emitters_skips_them_and_the_raster_model_adds_emission_only() {
    let plain = scene(&EMITTER_SCENE.replace("emission = 2.0", ""));
    assert!(plain.emitters.is_empty());
    assert_eq!(Plan::of(&plain).emitters, None);
    // The raster model: the emitter shows its emission and lights nothing.
    let raster = scene(EMITTER_SCENE);
    let settings = verity::integrator::raster::RasterSettings::of(&raster);
    let mut c = verity::integrator::path::Counters::default();
    let eye = Vec3::new(0.0, 0.4, 2.5);
    let up = verity::integrator::raster::radiance(
        &raster,
        &settings,
        Ray::new(eye, (Vec3::new(0.1, 1.0, 0.2) - eye).normalize()),
        &mut c,
    );
    assert!((up - DVec3::splat(2.0)).abs().max_element() < 1e-6, "{up}");
    let down = verity::integrator::raster::radiance(
        &raster,
        &settings,
        Ray::new(eye, (Vec3::new(0.3, 0.0, 0.1) - eye).normalize()),
        &mut c,
    );
    assert_eq!(down, DVec3::ZERO);
}

// ---------------------------------------------------------------------------------------
// Furnaces

/// The directional albedo of a BRDF for wo at cosine mu to the normal, by Simpson's rule
/// over the hemisphere in (cos theta, phi), n x n panels.
fn albedo_quadrature(m: &GltfBrdf, mu: f64, n: usize) -> f64 {
    let wo = Vec3::new((1.0 - mu * mu).sqrt() as f32, 0.0, mu as f32);
    let (nc, np) = (n, n);
    let simpson_w = |i: usize, n: usize| {
        if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        }
    };
    let mut s = 0.0;
    for i in 0..=nc {
        let c = i as f64 / nc as f64;
        let r = (1.0 - c * c).max(0.0).sqrt();
        let mut row = 0.0;
        for j in 0..=np {
            let phi = 2.0 * PI * j as f64 / np as f64;
            let wi = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, c as f32);
            row += simpson_w(j, np) * f64::from(m.eval(wo, wi, Vec3::Z).x) * c;
        }
        s += simpson_w(i, nc) * row * (2.0 * PI / np as f64 / 3.0);
    }
    s / nc as f64 / 3.0
}

#[test]
fn furnace_white_metal_and_white_dielectric_spheres_show_their_directional_albedo() {
    let l_env = 0.8;
    for (label, keys, metallic, roughness) in [
        (
            "white metal",
            "metallic = 1.0\nroughness = 0.3",
            1.0f32,
            0.3f32,
        ),
        (
            "white dielectric",
            "metallic = 0.0\nroughness = 0.5",
            0.0,
            0.5,
        ),
    ] {
        let scene = scene(&format!(
            r#"
[render]
max_depth = 4
[environment]
radiance = {l_env}
[[material]]
name = "white"
base_color = 1.0
{keys}
[[object]]
shape = "sphere"
material = "white"
"#
        ));
        let m = GltfBrdf::new(Vec3::ONE, metallic, roughness, MicrofacetSampling::Vndf);
        // Parallel rays along -z at impact parameter b: the hit's normal makes
        // cos = sqrt(1 - b^2) with the view.
        let mut rays = Vec::new();
        let mut expected = Vec::new();
        for k in 0..10 {
            let b = 0.095 * k as f64;
            rays.push(Ray::new(Vec3::new(b as f32, 0.0, 4.0), -Vec3::Z));
            let mu = (1.0 - b * b).sqrt();
            let e = albedo_quadrature(&m, mu, 600);
            // A white metal never reflects more than it receives. (The specification's
            // dielectric mix weights the diffuse term by 1 - F(V.H), not by what the
            // specular lobe leaves: by this quadrature a white dielectric of roughness 0.5
            // reflects 1.009 at mu = 0.52, and one of roughness 0.3 about 1.3 at mu = 0.05,
            // so no such bound holds for it.)
            if metallic == 1.0 {
                assert!(e <= 1.0 + 1e-4, "{label}: albedo {e} above 1 at mu {mu}");
            }
            expected.push(l_env * e);
        }
        let stats = ray_stats(&scene, &rays, 4000);
        assert_z(
            &format!("furnace, {label}"),
            z_rays(&stats, &expected, None, 1e-5),
            4.5,
        );
    }
}

/// The roughness of the grid's rows.
const GRID_ROUGHNESS: [f64; 3] = [0.3, 0.6, 1.0];

/// A grid of spheres with metallic 0, 0.5, 1 (columns) and roughness 0.3, 0.6, 1 (rows):
/// the layout of Khronos's MetalRoughSpheres sample model, made here because the model
/// itself is not reachable from this machine.
fn metal_rough_grid(
    metallics: [f64; 3],
    material_keys: impl Fn(f64, f64) -> String,
    extra: &str,
) -> String {
    let mut s = format!(
        "[render]\nwidth = 64\nheight = 48\nspp = 64\nmax_depth = 8\n[camera]\neye = [0.0, 0.0, 7.0]\ntarget = [0.0, 0.0, 0.0]\nfov_y = 40.0\n{extra}\n"
    );
    for (i, metallic) in metallics.iter().enumerate() {
        for (j, roughness) in GRID_ROUGHNESS.iter().enumerate() {
            s += &format!(
                "[[material]]\nname = \"m{i}{j}\"\nmetallic = {metallic}\nroughness = {roughness}\n{}\n[[object]]\nshape = \"sphere\"\nscale = 0.45\ntranslate = [{}, {}, 0.0]\nmaterial = \"m{i}{j}\"\n",
                material_keys(*metallic, *roughness),
                (i as f64 - 1.0) * 1.1,
                (j as f64 - 1.0) * 1.1
            );
        }
    }
    s
}

#[test]
fn metal_rough_sphere_grid_renders_and_its_white_metal_furnace_never_gains_energy() {
    // Coloured, under a point light and a little environment: renders, with both
    // integrators, without a non-finite sample.
    let lit = metal_rough_grid(
        [0.0, 0.5, 1.0],
        |m, r| format!("base_color = [{}, 0.6, 0.3]", 0.4 + 0.5 * m * r),
        "[environment]\nradiance = 0.1\n[[light]]\nkind = \"point\"\nposition = [2.0, 3.0, 4.0]\nintensity = 40.0",
    );
    for integrator in ["path", "raster"] {
        let s = scene(&lit.replace(
            "[render]",
            &format!("[render]\nintegrator = \"{integrator}\""),
        ));
        let r = run(&s, None);
        assert_eq!(r.stats.nonfinite_samples, 0, "{integrator}");
        assert!(
            r.film
                .pixels
                .iter()
                .all(|p| p.mean.iter().all(|&c| c >= 0.0))
        );
    }
    // The furnace version, white metals: uniform radiance 1, no lights. The background is
    // 1 exactly; a white metal reflects at most what it receives (the unit tests hold its
    // albedo to quadrature), so no pixel exceeds 1, and the spheres lose energy on average
    // (between microfacets). The white dielectric gains energy at grazing angles (the
    // specification's mix weights its diffuse term by 1 - F(V.H), not by what the specular
    // lobe leaves; the sphere furnace above holds it to its quadrature), so it has no such
    // bound and is left out here.
    let furnace = scene(&metal_rough_grid(
        [1.0; 3],
        |_, _| "base_color = 1.0".into(),
        "[environment]\nradiance = 1.0",
    ));
    let r = run(&furnace, None);
    assert_eq!(r.stats.nonfinite_samples, 0);
    let mut sphere = verity::film::Welford::default();
    for (p, z) in r.film.pixels.iter().zip(&r.aovs.depth) {
        let sd = p.var_of_mean()[0].sqrt();
        if z.is_infinite() && sd == 0.0 {
            assert!((p.mean[0] - 1.0).abs() < 1e-6, "background {}", p.mean[0]);
            continue;
        }
        assert!(
            p.mean[0] <= 1.0 + 5.0 * sd + 1e-6,
            "pixel {} > 1 (sd {sd})",
            p.mean[0]
        );
        if z.is_finite() {
            sphere.add(p.mean[0]);
        }
    }
    assert!(sphere.n > 200, "{} sphere pixels", sphere.n);
    assert!(
        sphere.mean() < 1.0 - 10.0 * sphere.var_of_mean().sqrt(),
        "mean sphere pixel {}",
        sphere.mean()
    );
}

// ---------------------------------------------------------------------------------------
// A stand-in for Khronos's MetalRoughSpheres (tests/gltf/metal_rough_spheres*.gltf)

/// Sphere (i, j) of tests/gltf/metal_rough_spheres.gltf, as tools/make_gltf_tests.py writes
/// it: centre ((i - 2), (j - 2), 0) m, radius 0.4 m; metallic (the texture's B) and
/// roughness (G) the nearest 8-bit values of i / 4 and 0.2 + 0.2 j, times factors 1.
fn mr_sphere(i: usize, j: usize) -> (DVec3, f64, f64) {
    let q = |x: f64| (255.0 * x).round() / 255.0;
    (
        DVec3::new(i as f64 - 2.0, j as f64 - 2.0, 0.0),
        q(i as f64 / 4.0),
        q(0.2 + 0.2 * j as f64),
    )
}

const MR_RADIUS: f64 = 0.4;

/// An orthonormal frame (t, b) about the unit vector n.
fn frame_about(n: DVec3) -> (DVec3, DVec3) {
    let t = if n.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let t = (t - n * n.dot(t)).normalize();
    (t, n.cross(t))
}

/// What one bounce of a uniform environment of radiance 1 reflects from a white glTF
/// surface at x towards wo (shading normal ns, geometric normal ng): the integral of
/// f cos(ns, wi) over the directions above both normals that none of the spheres
/// `occluders` (radius MR_RADIUS) blocks. The diffuse lobe by the midpoint rule over
/// (cos theta, phi) about ns (n x 2n panels); the specular lobe over the GGX distribution's
/// own coordinates, half vectors h(u1, u2) of density D(h) cos theta_h (tan^2 theta_h =
/// alpha^2 u1 / (1 - u1)), where D cancels: the integrand is (specular / D) cos 4 |wo.h| /
/// cos theta_h (2n x 2n panels). Written from the specification (`gltf_brdf_lobes`), not
/// from verity's BRDF.
#[allow(clippy::too_many_arguments)]
fn one_bounce_albedo(
    metallic: f64,
    roughness: f64,
    x: DVec3,
    wo: DVec3,
    ns: DVec3,
    ng: DVec3,
    occluders: &[DVec3],
    n: usize,
) -> f64 {
    let seen = |wi: DVec3| {
        wi.dot(ns) > 0.0
            && wi.dot(ng) > 0.0
            && occluders.iter().all(|c| {
                let oc = x - *c;
                let b = oc.dot(wi);
                b >= 0.0 || b * b - (oc.length_squared() - MR_RADIUS * MR_RADIUS) <= 0.0
            })
    };
    let (t, bt) = frame_about(ns);
    let lobes = |wi: DVec3| gltf_brdf_lobes(DVec3::ONE, metallic, roughness, wi, wo, ns);
    let mut diffuse = 0.0;
    if metallic < 1.0 {
        let (nc, np) = (n, 2 * n);
        for a in 0..nc {
            let c = (a as f64 + 0.5) / nc as f64;
            let r = (1.0 - c * c).sqrt();
            for k in 0..np {
                let phi = 2.0 * PI * (k as f64 + 0.5) / np as f64;
                let wi = ns * c + (t * phi.cos() + bt * phi.sin()) * r;
                if seen(wi) {
                    diffuse += lobes(wi).0.x * c;
                }
            }
        }
        diffuse *= 2.0 * PI / (nc * np) as f64;
    }
    let alpha = (roughness * roughness).max(1e-3);
    let m = 2 * n;
    let mut specular = 0.0;
    for a in 0..m {
        let u1 = (a as f64 + 0.5) / m as f64;
        let tan2 = alpha * alpha * u1 / (1.0 - u1);
        let cos_h = 1.0 / (1.0 + tan2).sqrt();
        let sin_h = (1.0 - cos_h * cos_h).sqrt();
        for k in 0..m {
            let phi = 2.0 * PI * (k as f64 + 0.5) / m as f64;
            let h = ns * cos_h + (t * phi.cos() + bt * phi.sin()) * sin_h;
            let oh = wo.dot(h);
            if oh <= 0.0 {
                continue;
            }
            let wi = h * (2.0 * oh) - wo;
            if seen(wi) {
                specular += lobes(wi).1.x * wi.dot(ns) * 4.0 * oh / cos_h;
            }
        }
    }
    diffuse + specular / (m * m) as f64
}

#[test]
fn khronos_style_metal_rough_spheres_render_and_their_furnace_is_one_bounce_of_the_brdf() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/gltf");
    // The model, as a glTF scene of its own: imported (25 spheres through one
    // metallic-roughness texture) and rendered by both integrators, and by `verity render`,
    // without error.
    let mut desc = verity::SceneDesc::load(&dir.join("metal_rough_spheres.gltf"))
        .unwrap_or_else(|e| panic!("{e}"));
    desc.render.width = 48;
    desc.render.height = 48;
    desc.render.spp = 16;
    let lit = verity::Scene::build(&desc).unwrap();
    assert_eq!(lit.lights.len(), 1);
    assert_eq!(lit.triangles.len(), 25 * 32 * 30);
    for integrator in ["path", "raster"] {
        let mut d = desc.clone();
        d.render.integrator = match integrator {
            "path" => verity::scene::desc::IntegratorKind::Path,
            _ => verity::scene::desc::IntegratorKind::Raster,
        };
        let r = run(&verity::Scene::build(&d).unwrap(), None);
        assert_eq!(r.stats.nonfinite_samples, 0, "{integrator}");
        assert!(
            r.film
                .pixels
                .iter()
                .all(|p| p.mean.iter().all(|&c| c >= 0.0))
        );
        assert!(
            r.aovs.depth.iter().any(|z| z.is_finite()),
            "{integrator}: no sphere seen"
        );
    }
    let out = tempfile::tempdir().unwrap();
    let file = dir.join("metal_rough_spheres.gltf");
    crate::common::cli::ok(
        out.path(),
        &[
            "render",
            file.to_str().unwrap(),
            "--spp",
            "2",
            "--width",
            "24",
            "--height",
            "24",
            "--quiet",
            "-o",
            "mrs",
        ],
    );
    assert!(out.path().join("mrs.exr").is_file());

    // Its furnace version: white base colour, uniform environment L, no lights, no fog,
    // one bounce (a sphere's neighbours hide part of its environment and send nothing
    // back, which the oracle counts exactly).
    let l_env = 0.8;
    let furnace = scene_in(
        &format!(
            "[render]\nwidth = 64\nheight = 64\nspp = 64\nmax_depth = 1\n[environment]\nradiance = {l_env}\n[[import]]\ngltf = \"metal_rough_spheres_white.gltf\"\n"
        ),
        &dir,
    );
    assert!(furnace.lights.is_empty() && furnace.volume.is_none());
    let eye = DVec3::new(0.0, 0.0, 9.0);
    let centres: Vec<DVec3> = (0..25).map(|k| mr_sphere(k % 5, k / 5).0).collect();
    // Per sphere three rays from the eye, at points of its surface facing the eye and
    // tilted 35 and 60 degrees from it.
    let mut rays = Vec::new();
    let mut expected = Vec::new();
    for k in 0..25 {
        let (c, metallic, roughness) = mr_sphere(k % 5, k / 5);
        let to_eye = (eye - c).normalize();
        let (t, b) = frame_about(to_eye);
        for (m, tilt) in [0.0f64, 35.0, 60.0].iter().enumerate() {
            let side = if m == 1 {
                t
            } else {
                (t + b * (k as f64 - 12.0).signum()).normalize()
            };
            let nrm = to_eye * tilt.to_radians().cos() + side * tilt.to_radians().sin();
            let ray = ray_to_point(eye, c + nrm * (0.97 * MR_RADIUS));
            let sp = verity::integrator::SurfacePoint::find(&furnace, &ray, f32::INFINITY)
                .expect("the ray hits its sphere");
            let (x, ns, ng) = (sp.p.as_dvec3(), sp.ns.as_dvec3(), sp.ng.as_dvec3());
            assert!(
                (x - c).length() < MR_RADIUS + 1e-3,
                "ray {k}.{m} hit another sphere"
            );
            let wo = -ray.d.as_dvec3();
            assert!(wo.dot(ns) > 0.3, "ray {k}.{m}: mu {}", wo.dot(ns));
            let others: Vec<DVec3> = centres.iter().copied().filter(|o| *o != c).collect();
            let a = one_bounce_albedo(metallic, roughness, x, wo, ns, ng, &others, 96);
            // A white metal never reflects more than it receives.
            if metallic == 1.0 {
                assert!(a <= 1.0, "sphere {k}: one-bounce albedo {a} > 1");
            }
            rays.push(ray);
            expected.push(l_env * a);
        }
    }
    // The oracle's quadratures against the sphere furnace's (Simpson over the hemisphere of
    // verity's BRDF), unoccluded, where both apply.
    for (metallic, roughness, mu) in [(0.0, 0.6, 0.7f64), (1.0, 0.6, 0.4), (0.5, 0.4, 0.9)] {
        let wo = DVec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
        let ours = one_bounce_albedo(
            metallic,
            roughness,
            DVec3::ZERO,
            wo,
            DVec3::Z,
            DVec3::Z,
            &[],
            96,
        );
        let m = GltfBrdf::new(
            Vec3::ONE,
            metallic as f32,
            roughness as f32,
            MicrofacetSampling::Vndf,
        );
        let simpson = albedo_quadrature(&m, mu, 600);
        assert!(
            (ours - simpson).abs() < 2e-4,
            "({metallic}, {roughness}, {mu}): {ours} vs {simpson}"
        );
    }
    let stats = ray_stats(&furnace, &rays, 3000);
    assert_z(
        "metal-rough spheres furnace, one bounce, against quadrature",
        z_rays(&stats, &expected, None, 1e-5),
        4.5,
    );
    // The whole furnace image: the background is L exactly, no pixel is brighter than L
    // beyond its noise, and nothing is non-finite.
    let r = run(&furnace, None);
    assert_eq!(r.stats.nonfinite_samples, 0);
    let mut on_spheres = 0;
    for (p, z) in r.film.pixels.iter().zip(&r.aovs.depth) {
        let sd = p.var_of_mean()[0].sqrt();
        if z.is_infinite() && sd == 0.0 {
            assert!((p.mean[0] - l_env).abs() < 1e-6, "background {}", p.mean[0]);
            continue;
        }
        assert!(
            p.mean[0] <= l_env + 4.5 * sd + 1e-6,
            "pixel {} > L = {l_env} (sd {sd})",
            p.mean[0]
        );
        on_spheres += usize::from(z.is_finite());
    }
    assert!(on_spheres > 500, "{on_spheres} sphere pixels");
}

/// A ray from `from` through `to`.
fn ray_to_point(from: DVec3, to: DVec3) -> Ray {
    Ray::new(from.as_vec3(), (to - from).normalize().as_vec3())
}

// ---------------------------------------------------------------------------------------
// The raster model

#[test]
fn raster_model_is_the_gltf_brdf_times_irradiance_plus_ambient_and_emission() {
    let (base, metallic, roughness) = (DVec3::new(0.8, 0.5, 0.2), 0.3, 0.4);
    let s = scene(&format!(
        r#"
[render]
integrator = "raster"
[environment]
radiance = 0.2
[[material]]
name = "m"
base_color = [{}, {}, {}]
metallic = {metallic}
roughness = {roughness}
emission = [0.0, 0.0, 0.5]
[[object]]
shape = "sphere"
material = "m"
[[light]]
kind = "point"
position = [2.0, 3.0, 2.0]
intensity = 10.0
"#,
        base.x, base.y, base.z
    ));
    let settings = verity::integrator::raster::RasterSettings::of(&s);
    let mut c = verity::integrator::path::Counters::default();
    for (x, y) in [(0.3, 0.2), (0.6, 0.5), (-0.2, 0.7), (0.0, 0.0)] {
        let got = verity::integrator::raster::radiance(
            &s,
            &settings,
            Ray::new(Vec3::new(x as f32, y as f32, 4.0), -Vec3::Z),
            &mut c,
        );
        let p = DVec3::new(x, y, (1.0 - x * x - y * y).sqrt());
        let n = p;
        let to_light = DVec3::new(2.0, 3.0, 2.0) - p;
        let l = to_light.normalize();
        let e = 10.0 * n.dot(l).max(0.0) / to_light.length_squared();
        let want = gltf_brdf(base, metallic, roughness, l, DVec3::Z, n) * e
            + base * (1.0 - metallic) * 0.2
            + DVec3::new(0.0, 0.0, 0.5);
        assert!(
            (got - want).abs().max_element() < 2e-4 * want.max_element(),
            "at ({x}, {y}): {got} vs {want}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Textures

const TEX: u32 = 16;

/// A 16 x 16 checkerboard whose every texel differs (red = column, green = row, blue
/// alternates 30 / 220), as an 8-bit sRGB PNG.
fn write_checker(path: &Path) -> Vec<[u8; 3]> {
    let mut texels = Vec::new();
    for j in 0..TEX {
        for i in 0..TEX {
            let b = if (i + j) % 2 == 0 { 220 } else { 30 };
            texels.push([(i * 15) as u8, (j * 15 + 5) as u8, b]);
        }
    }
    let raw: Vec<u8> = texels.iter().flatten().copied().collect();
    image::RgbImage::from_raw(TEX, TEX, raw)
        .unwrap()
        .save(path)
        .unwrap();
    texels
}

fn srgb(v: u8) -> f64 {
    let c = f64::from(v) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

#[test]
fn checkerboard_texture_lands_texel_for_texel_on_a_plane_and_an_obj_quad() {
    let dir = tempfile::tempdir().unwrap();
    let texels = write_checker(&dir.path().join("checker.png"));
    // OBJ texture coordinates have v up: the same quad as the plane shape, vt = (u, 1 - v).
    std::fs::write(
        dir.path().join("quad.obj"),
        "v -1 0 -1\nv -1 0 1\nv 1 0 1\nv 1 0 -1\nvt 0 1\nvt 0 0\nvt 1 0\nvt 1 1\nf 1/1 2/2 3/3 4/4\n",
    )
    .unwrap();
    for object in ["shape = \"plane\"", "mesh = \"quad.obj\""] {
        // Looking straight down at [-1, 1]^2 with a 90 degree field of view: pixel (x, y)'s
        // centre is texel (x, y)'s centre.
        let s = scene_in(
            &format!(
                r#"
[render]
integrator = "raster"
width = {TEX}
height = {TEX}
spp = 1
[camera]
eye = [0.0, 1.0, 0.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov_y = 90.0
[environment]
radiance = 1.0
[[material]]
name = "checker"
base_color = 1.0
metallic = 0.0
base_color_texture = "checker.png"
[[object]]
{object}
material = "checker"
"#
            ),
            dir.path(),
        );
        let r = run(&s, Some(1));
        for (k, p) in r.film.pixels.iter().enumerate() {
            for (c, &t) in texels[k].iter().enumerate() {
                let want = srgb(t);
                assert!(
                    (p.mean[c] - want).abs() < 1e-4,
                    "{object}: pixel ({}, {}) channel {c}: {} vs texel {}",
                    k % TEX as usize,
                    k / TEX as usize,
                    p.mean[c],
                    want
                );
            }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Bad input: every message names the file, the line, the key and what would be right.

#[test]
fn bad_material_keys_are_refused_with_file_line_key_and_the_right_values() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("junk.png"), b"not a png").unwrap();
    let material = |body: &str| {
        format!(
            "[[material]]\nname = \"m\"\n{body}\n[[object]]\nshape = \"plane\"\nmaterial = \"m\"\n"
        )
    };
    // A textured material on an OBJ without texture coordinates.
    image::RgbImage::from_raw(1, 1, vec![10, 20, 30])
        .unwrap()
        .save(dir.path().join("good.png"))
        .unwrap();
    std::fs::write(
        dir.path().join("bare.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 0 1\nf 1 2 3\n",
    )
    .unwrap();
    let e = scene_error_in(
        "[[material]]\nname = \"t\"\nbase_color_texture = \"good.png\"\n[[object]]\nmesh = \"bare.obj\"\nmaterial = \"t\"\n",
        dir.path(),
    );
    for w in [
        "test.toml:6:",
        "`material`",
        "texture coordinates",
        "bare.obj",
        "face 1",
    ] {
        assert!(e.contains(w), "{e:?} does not say {w:?}");
    }
    for (body, wants) in [
        (
            "albedo = 0.5\nmetallic = 1.0",
            &["test.toml:4:", "`metallic`", "`albedo`", "one set of keys"][..],
        ),
        (
            "roughness = 0.5\nshininess = 8.0",
            &["test.toml:4:", "`shininess`", "`roughness`"][..],
        ),
        (
            "roughness = 1.5",
            &["test.toml:3:", "`roughness`", "out of range", "[0, 1]"][..],
        ),
        (
            "metallic = -0.1",
            &["test.toml:3:", "`metallic`", "[0, 1]"][..],
        ),
        (
            "base_color = [0.5, 2.0, 0.5]",
            &["test.toml:3:", "`base_color`", "[0, 1]"][..],
        ),
        (
            "emission = -1.0",
            &["test.toml:3:", "`emission`", ">= 0"][..],
        ),
        (
            "emission = [1.0, 1e300, 0.0]",
            &["test.toml:3:", "`emission`", "at most 1e30"][..],
        ),
        (
            "metalic = 1.0",
            &["test.toml:3:", "`metalic`", "did you mean `metallic`"][..],
        ),
        (
            "base_color_texture = 3",
            &["test.toml:3:", "`base_color_texture`", "expected a string"][..],
        ),
        (
            "base_color_texture = \"missing.png\"",
            &[
                "test.toml:3:",
                "`base_color_texture`",
                "missing.png",
                "no such file",
                "PNG",
            ][..],
        ),
        (
            "metallic_roughness_texture = \"junk.png\"",
            &[
                "test.toml:3:",
                "`metallic_roughness_texture`",
                "junk.png",
                "PNG",
            ][..],
        ),
    ] {
        let e = scene_error_in(&material(body), dir.path());
        for w in wants {
            assert!(e.contains(w), "for {body:?}: {e:?} does not say {w:?}");
        }
    }
}

#[test]
fn path_and_raster_agree_exactly_on_a_gltf_sphere_under_a_point_light() {
    // Direct light only, no environment, nothing to shadow: both integrators compute
    // f(wo, l) I cos / r^2 for the same camera rays, sample by sample.
    let text = |integrator: &str| {
        format!(
            r#"
[render]
integrator = "{integrator}"
width = 48
height = 36
spp = 4
max_depth = 1
[[material]]
name = "m"
base_color = [0.9, 0.4, 0.2]
metallic = 0.6
roughness = 0.35
[[object]]
shape = "sphere"
material = "m"
[[light]]
kind = "point"
position = [1.5, 2.0, 3.0]
intensity = 20.0
"#
        )
    };
    let path = run(&scene(&text("path")), Some(1));
    let raster = run(&scene(&text("raster")), Some(1));
    let mut lit = 0;
    for (p, r) in path.film.pixels.iter().zip(&raster.film.pixels) {
        for c in 0..3 {
            assert!(
                (p.mean[c] - r.mean[c]).abs() <= 1e-4 * r.mean[c].abs() + 1e-7,
                "path {} vs raster {}",
                p.mean[c],
                r.mean[c]
            );
        }
        lit += usize::from(r.mean[0] > 1e-3);
    }
    assert!(lit > 60, "{lit} lit pixels");
}

#[test]
fn validate_adds_the_physically_based_rows_and_isolating_rows_leave_emitters_dark() {
    let desc = verity::SceneDesc::parse(
        Path::new("test.toml"),
        Path::new("."),
        &format!(
            "{EMITTER_SCENE}\n[environment]\nradiance = 0.1\n[[material]]\nname = \"g\"\nmetallic = 1.0\nroughness = 0.3\n[[light]]\nkind = \"point\"\nposition = [0.0, 2.0, 0.0]\nintensity = 1.0\n"
        ),
    )
    .unwrap();
    let (rows, notes) = verity::validate::variants(&desc);
    let names: Vec<&str> = rows.iter().map(|r| r.name.as_str()).collect();
    for n in ["emitting surfaces alone", "shadows on"] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    // max_depth is 1 in this scene: no "direct light only" row.
    assert!(!names.contains(&"direct light only"));
    assert!(notes.iter().any(|n| n.contains("single-scattering")));
    for r in &rows {
        let emits = r
            .desc
            .materials
            .iter()
            .any(|m| m.emission.max_element() > 0.0);
        let isolating = r.name.contains("alone") && r.name != "emitting surfaces alone";
        assert!(!(isolating && emits), "{} keeps the emitters lit", r.name);
        if r.name == "emitting surfaces alone" {
            assert!(emits && r.desc.lights.is_empty() && r.desc.environment == DVec3::ZERO);
        }
    }
}

#[test]
fn metallic_roughness_texture_is_linear_with_metal_in_blue() {
    // Blue 255 (metal) in the left half of the texture, 0 in the right half; green (the
    // roughness) varies and must not matter to the ambient term base_color (1 - metallic).
    let dir = tempfile::tempdir().unwrap();
    let mut raw = Vec::new();
    for _j in 0..TEX {
        for i in 0..TEX {
            raw.extend_from_slice(&[0, (i * 16) as u8, if i < TEX / 2 { 255 } else { 0 }]);
        }
    }
    image::RgbImage::from_raw(TEX, TEX, raw)
        .unwrap()
        .save(dir.path().join("mr.png"))
        .unwrap();
    // A half-grey blue: linear 128 / 255 would be 0.502, sRGB-decoded 0.2158.
    let mut half = Vec::new();
    for _ in 0..TEX * TEX {
        half.extend_from_slice(&[0, 0, 128]);
    }
    image::RgbImage::from_raw(TEX, TEX, half)
        .unwrap()
        .save(dir.path().join("half.png"))
        .unwrap();
    let render = |texture: &str| {
        let s = scene_in(
            &format!(
                r#"
[render]
integrator = "raster"
width = {TEX}
height = {TEX}
spp = 1
[camera]
eye = [0.0, 1.0, 0.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov_y = 90.0
[environment]
radiance = 1.0
[[material]]
name = "m"
base_color = [0.8, 0.6, 0.4]
metallic = 1.0
roughness = 0.5
metallic_roughness_texture = "{texture}"
[[object]]
shape = "plane"
material = "m"
"#
            ),
            dir.path(),
        );
        run(&s, Some(1))
    };
    let r = render("mr.png");
    for (k, p) in r.film.pixels.iter().enumerate() {
        let metal = if k % TEX as usize >= TEX as usize / 2 {
            0.0
        } else {
            1.0
        };
        for (c, base) in [0.8, 0.6, 0.4].iter().enumerate() {
            let want = base * (1.0 - metal);
            assert!(
                (p.mean[c] - want).abs() < 1e-4,
                "pixel {k} channel {c}: {} vs {want}",
                p.mean[c]
            );
        }
    }
    let r = render("half.png");
    let metal = 128.0 / 255.0;
    for p in &r.film.pixels {
        assert!(
            (p.mean[0] - 0.8 * (1.0 - metal)).abs() < 1e-4,
            "{}",
            p.mean[0]
        );
    }
}

#[test]
fn emitting_square_with_a_point_light_beside_it_under_both_direction_samplers() {
    // The emitter square plus a point light at the side, low enough that the square never
    // shadows it: E = Lambert's polygon term + I cos / r^2, whether the continuation is the
    // BRDF's or the mixture aimed at the point light (then the emitters' MIS weights use
    // the mixture's density).
    let light = DVec3::new(2.5, 0.8, 0.0);
    let eye = Vec3::new(0.0, 0.4, 2.5);
    let square = [
        DVec3::new(-0.5, 1.0, -0.5),
        DVec3::new(0.5, 1.0, -0.5),
        DVec3::new(0.5, 1.0, 0.5),
        DVec3::new(-0.5, 1.0, 0.5),
    ];
    let (mut rays, mut expected) = (Vec::new(), Vec::new());
    for i in 0..4 {
        for j in 0..4 {
            let p = DVec3::new(-1.5 + 0.9 * i as f64, 0.0, -1.5 + 0.9 * j as f64);
            rays.push(Ray::new(eye, (p.as_vec3() - eye).normalize()));
            let v = light - p;
            let e_point = 3.0 * v.normalize().y / v.length_squared();
            expected.push(0.6 / PI * (polygon_irradiance(p, DVec3::Y, &square, 2.0) + e_point));
        }
    }
    for sampling in ["bsdf", "mixture"] {
        let text = EMITTER_SCENE.replace(
            "max_depth = 1",
            &format!("max_depth = 1\ndirection_sampling = \"{sampling}\""),
        ) + "[[light]]\nkind = \"point\"\nposition = [2.5, 0.8, 0.0]\nintensity = 3.0\n"
            // A scattering medium too thin to change anything at this precision (optical
            // depths below 1e-8), so that the plan mixes directions aimed at the light.
            + "[medium]\ndensity = 1e-9\n";
        let s = scene(&text);
        assert_eq!(
            Plan::of(&s).direction.is_some(),
            sampling == "mixture",
            "{sampling}: the plan's direction mixture"
        );
        let stats = ray_stats(&s, &rays, 6000);
        assert_z(
            &format!("emitting square and a point light, direction_sampling = {sampling}"),
            z_rays(&stats, &expected, None, 1e-5),
            4.5,
        );
    }
}

// ---------------------------------------------------------------------------------------
// Emitting surfaces in fog

/// An emitting square [-0.5, 0.5]^2 at height 1 facing down (radiance 2) inside a box of
/// homogeneous fog [-2, 2]^3 (sigma_t 0.3, albedo 0.9, g 0.3), nothing else.
fn fog_emitter_scene(max_depth: u32) -> verity::Scene {
    scene(&fog_emitter_text(max_depth))
}

/// The text of [`fog_emitter_scene`].
fn fog_emitter_text(max_depth: u32) -> String {
    format!(
        r#"
[render]
max_depth = {max_depth}
[[material]]
name = "lamp"
albedo = 0.0
emission = 2.0
[[object]]
shape = "plane"
scale = [0.5, 1.0, 0.5]
rotate = [180.0, 0.0, 0.0]
translate = [0.0, 1.0, 0.0]
material = "lamp"
cull_back_faces = true
[medium]
density = 0.3
albedo = 0.9
g = 0.3
bounds = {{ min = [-2.0, -2.0, -2.0], max = [2.0, 2.0, 2.0] }}
"#
    )
}

/// Camera rays from outside the box that pass below the square, and three that rise
/// through the square's plane beside it, into the fog behind the one-sided square (none
/// sees it).
fn fog_emitter_rays() -> Vec<Ray> {
    let eye = Vec3::new(0.0, 0.2, 3.0);
    let below = (0..12).map(|k| {
        let x = -1.5 + 0.27 * k as f32;
        let y = -0.6 + 0.07 * k as f32;
        Vec3::new(x, y, -2.0)
    });
    let rising = [
        Vec3::new(1.2, 1.8, -1.0),
        Vec3::new(-1.0, 1.9, -1.5),
        Vec3::new(0.3, 1.9, -1.8),
    ];
    below
        .chain(rising)
        .map(|target| Ray::new(eye, (target - eye).normalize()))
        .collect()
}

/// Single scattering of the square along a ray, by the midpoint rule in t (600 steps
/// through the box) and over the square (48 x 48): sigma_s T(0, t) p(cos) Le cos_e / r^2
/// T(x, y), written out here from the definitions.
fn fog_emitter_single_scattering(ray: &Ray) -> f64 {
    let (sigma_t, albedo, g, le) = (0.3, 0.9, 0.3, 2.0);
    let o = ray.o.as_dvec3();
    let d = ray.d.as_dvec3();
    // The ray's part inside the box, by slabs.
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for a in 0..3 {
        let (ta, tb) = ((-2.0 - o[a]) / d[a], (2.0 - o[a]) / d[a]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    let hg = |c: f64| (1.0 - g * g) / (4.0 * PI * (1.0 + g * g - 2.0 * g * c).powf(1.5));
    let (nt, na) = (600, 48);
    let dt = (t1 - t0) / nt as f64;
    let da = 1.0 / na as f64;
    let mut total = 0.0;
    for i in 0..nt {
        let t = t0 + (i as f64 + 0.5) * dt;
        let x = o + d * t;
        let mut inner = 0.0;
        for u in 0..na {
            for v in 0..na {
                let y = DVec3::new(
                    -0.5 + (u as f64 + 0.5) * da,
                    1.0,
                    -0.5 + (v as f64 + 0.5) * da,
                );
                let w = y - x;
                let r2 = w.length_squared();
                let r = r2.sqrt();
                let wi = w / r;
                // The square faces down: cos_e = -n . (-wi) with n = -y.
                let cos_e = wi.y;
                if cos_e <= 0.0 {
                    continue;
                }
                // Both points are inside the box: the whole leg is in the fog.
                inner += hg(wi.dot(d)) * le * cos_e / r2 * (-sigma_t * r).exp() * da * da;
            }
        }
        total += albedo * sigma_t * (-sigma_t * (t - t0)).exp() * inner * dt;
    }
    total
}

/// z of the difference of two estimators, ray by ray: (max |z|, mean z, n).
fn z_between(a: &[verity::film::PixelStats], b: &[verity::film::PixelStats]) -> (f64, f64, usize) {
    let (mut max_z, mut sum, mut n) = (0.0f64, 0.0, 0);
    for (x, y) in a.iter().zip(b) {
        let v = x.var_of_mean()[0] + y.var_of_mean()[0];
        if v > 0.0 {
            let z = (x.mean[0] - y.mean[0]) / v.sqrt();
            max_z = max_z.max(z.abs());
            sum += z;
            n += 1;
        }
    }
    (max_z, sum / n.max(1) as f64, n)
}

/// The plan of a scene with the emitters gathered as `mode` says, and with or without the
/// equiangular technique towards them.
fn emitter_plan(scene: &verity::Scene, mode: EmitterSampling, equiangular: bool) -> Plan {
    let mut p = Plan::of(scene);
    p.emitters = Some(mode);
    p.emitter_equiangular = equiangular;
    p
}

#[test]
fn an_emitting_square_in_fog_by_next_event_estimation_and_by_phase_sampling_alone() {
    let rays = fog_emitter_rays();
    let expected: Vec<f64> = rays.iter().map(fog_emitter_single_scattering).collect();
    assert!(expected.iter().all(|&e| e > 1e-3), "{expected:?}");
    // One event: the collision's next-event estimation of the square (weight 1: there is
    // no continuation), against quadrature.
    let one = fog_emitter_scene(1);
    let plan = Plan::of(&one);
    assert_eq!(plan.emitters, Some(EmitterSampling::Mis));
    let nee = ray_stats_with(
        &one,
        &emitter_plan(&one, EmitterSampling::Mis, false),
        &rays,
        4000,
    );
    assert_z(
        "fog, emitter by NEE at the collision",
        z_rays(&nee, &expected, None, 1e-5),
        4.5,
    );
    // Two events, emitters found by the phase function alone: the same single scattering
    // (the second collision gathers nothing without next-event estimation).
    let two = fog_emitter_scene(2);
    let bsdf_only = emitter_plan(&two, EmitterSampling::BsdfOnly, false);
    let phase = ray_stats_with(&two, &bsdf_only, &rays, 40000);
    assert_z(
        "fog, emitter by phase sampling alone",
        z_rays(&phase, &expected, None, 1e-5),
        4.5,
    );
    // Two events of MIS against three of phase sampling alone: both are the light of
    // paths with one and with two scattering events (without next-event estimation the
    // light of a collision is gathered only by the continuation from it).
    let mis_two = ray_stats_with(
        &two,
        &emitter_plan(&two, EmitterSampling::Mis, false),
        &rays,
        4000,
    );
    let three = fog_emitter_scene(3);
    let phase_three = emitter_plan(&three, EmitterSampling::BsdfOnly, false);
    let phase_two_events = ray_stats_with(&three, &phase_three, &rays, 40000);
    assert_z(
        "fog, MIS (2 events) against phase sampling alone (3 events)",
        z_between(&mis_two, &phase_two_events),
        4.5,
    );
    // Three events: MIS of both techniques against next-event estimation alone.
    let mis = ray_stats_with(
        &three,
        &emitter_plan(&three, EmitterSampling::Mis, false),
        &rays,
        4000,
    );
    let nee_only = ray_stats_with(
        &three,
        &emitter_plan(&three, EmitterSampling::LightOnly, false),
        &rays,
        4000,
    );
    assert_z(
        "fog, MIS against NEE alone, 3 events",
        z_between(&mis, &nee_only),
        4.5,
    );
    // And multiple scattering adds to single scattering.
    for (m, e) in mis.iter().zip(&expected) {
        assert!(m.mean[0] > *e, "{} <= {e}", m.mean[0]);
    }
}

#[test]
fn equiangular_samples_towards_an_emitting_square_in_fog_alone_and_in_mis() {
    let rays = fog_emitter_rays();
    let expected: Vec<f64> = rays.iter().map(fog_emitter_single_scattering).collect();
    // The plan turns it on here: the square is inside the fog.
    let one = fog_emitter_scene(1);
    assert!(Plan::of(&one).emitter_equiangular);
    let off =
        scene(&fog_emitter_text(1).replace("[render]", "[render]\nemitter_equiangular = \"off\""));
    assert!(!Plan::of(&off).emitter_equiangular);
    // Nor where it does not pay (docs/PERFORMANCE.md): the fog too thin at the square (its
    // optical depth over the square's distance from the eye, 8.06 m, below 0.02), or the
    // square outside the fog.
    let thin = scene(&fog_emitter_text(1).replace("density = 0.3", "density = 0.002"));
    assert!(!Plan::of(&thin).emitter_equiangular);
    let thin_on = scene(
        &fog_emitter_text(1)
            .replace("density = 0.3", "density = 0.002")
            .replace("[render]", "[render]\nemitter_equiangular = \"on\""),
    );
    assert!(Plan::of(&thin_on).emitter_equiangular);
    let below =
        scene(&fog_emitter_text(1).replace("max = [2.0, 2.0, 2.0]", "max = [2.0, 0.9, 2.0]"));
    assert!(!Plan::of(&below).emitter_equiangular);
    // One event. The equiangular technique alone (no next-event estimation at the
    // collision, and the last event has no continuation), then in MIS with the collision's
    // next-event estimation: each against quadrature.
    let alone = ray_stats_with(
        &one,
        &emitter_plan(&one, EmitterSampling::BsdfOnly, true),
        &rays,
        4000,
    );
    assert_z(
        "fog, emitter by equiangular samples alone",
        z_rays(&alone, &expected, None, 1e-5),
        4.5,
    );
    let with_nee = ray_stats_with(
        &one,
        &emitter_plan(&one, EmitterSampling::Mis, true),
        &rays,
        4000,
    );
    assert_z(
        "fog, emitter by equiangular samples and NEE at the collision (MIS)",
        z_rays(&with_nee, &expected, None, 1e-5),
        4.5,
    );
    // Two events, the equiangular technique and the continuation (no next-event
    // estimation): single and double scattering, against phase sampling alone.
    let two = fog_emitter_scene(2);
    let three = fog_emitter_scene(3);
    let eq_phase = ray_stats_with(
        &two,
        &emitter_plan(&two, EmitterSampling::BsdfOnly, true),
        &rays,
        4000,
    );
    let phase = ray_stats_with(
        &three,
        &emitter_plan(&three, EmitterSampling::BsdfOnly, false),
        &rays,
        40000,
    );
    assert_z(
        "fog, equiangular and phase sampling (2 events) against phase sampling alone (3 events)",
        z_between(&eq_phase, &phase),
        4.5,
    );
    // Three events, all three techniques in MIS against MIS without the equiangular one.
    let mis_on = ray_stats_with(
        &three,
        &emitter_plan(&three, EmitterSampling::Mis, true),
        &rays,
        4000,
    );
    let mis_off = ray_stats_with(
        &three,
        &emitter_plan(&three, EmitterSampling::Mis, false),
        &rays,
        4000,
    );
    assert_z(
        "fog, MIS with the equiangular technique against MIS without it, 3 events",
        z_between(&mis_on, &mis_off),
        4.0,
    );
    // And with next-event estimation alone beside it (no continuation weight).
    let eq_nee = ray_stats_with(
        &three,
        &emitter_plan(&three, EmitterSampling::LightOnly, true),
        &rays,
        4000,
    );
    assert_z(
        "fog, equiangular and NEE against MIS without equiangular, 3 events",
        z_between(&eq_nee, &mis_off),
        4.0,
    );
    // A point light beside the square and the direction mixture aimed at it: the
    // continuation's density in the weights is the mixture's.
    let lit = |on: &str| {
        let text = fog_emitter_text(3).replace(
            "[render]",
            &format!("[render]\ndirection_sampling = \"mixture\"\nemitter_equiangular = \"{on}\""),
        );
        scene(&format!(
            "{text}[[light]]\nkind = \"point\"\nposition = [1.0, 0.0, 0.0]\nintensity = 0.5\n"
        ))
    };
    // A floor in the fog under the square, which the first rays hit (the camera segment
    // split at a surface, surface events between collisions): on against off.
    let floor = |on: &str| {
        let text = fog_emitter_text(3).replace(
            "[render]",
            &format!("[render]\nemitter_equiangular = \"{on}\""),
        );
        scene(&format!(
            "{text}[[material]]\nname = \"floor\"\nalbedo = 0.7\n[[object]]\nshape = \"plane\"\nscale = 2.0\ntranslate = [0.0, -0.4, 0.0]\nmaterial = \"floor\"\n"
        ))
    };
    let (a, b) = (floor("on"), floor("off"));
    assert!(Plan::of(&a).has_surfaces);
    assert_z(
        "fog over a floor, equiangular towards the emitter on against off",
        z_between(&ray_stats(&a, &rays, 4000), &ray_stats(&b, &rays, 4000)),
        4.0,
    );
    let (lit_on, lit_off) = (lit("on"), lit("off"));
    assert!(Plan::of(&lit_on).direction.is_some());
    let a = ray_stats(&lit_on, &rays, 4000);
    let b = ray_stats(&lit_off, &rays, 4000);
    assert_z(
        "fog with a point light and the mixture, equiangular towards the emitter on against off",
        z_between(&a, &b),
        4.0,
    );
    // And over the floor, with a square that reflects too (albedo 0.5), both of which the
    // point light lights: the mixture aims continuations at those footprints too, the
    // square included, and every weight takes their density.
    let footprint = |on: &str| {
        let text = fog_emitter_text(3).replace("albedo = 0.0", "albedo = 0.5").replace(
            "[render]",
            &format!(
                "[render]\ndirection_sampling = \"mixture\"\nlit_surface_sampling = \"on\"\nlit_surface_technique = \"continuation\"\nemitter_equiangular = \"{on}\""
            ),
        );
        scene(&format!(
            "{text}[[light]]\nkind = \"point\"\nposition = [1.0, 0.0, 0.0]\nintensity = 0.5\n[[material]]\nname = \"floor\"\nalbedo = 0.7\n[[object]]\nshape = \"plane\"\nscale = 2.0\ntranslate = [0.0, -0.4, 0.0]\nmaterial = \"floor\"\n"
        ))
    };
    let (fp_on, fp_off) = (footprint("on"), footprint("off"));
    assert!(
        Plan::of(&fp_on)
            .direction
            .is_some_and(|d| !d.footprints.is_empty())
    );
    assert_z(
        "fog over a lit floor, footprints in the mixture, equiangular towards the emitter on against off",
        z_between(
            &ray_stats(&fp_on, &rays, 4000),
            &ray_stats(&fp_off, &rays, 4000),
        ),
        4.0,
    );
}
