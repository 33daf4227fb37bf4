//! Continuations aimed at the surfaces a light lights (`lit_surface_sampling`,
//! integrator::footprint).
//!
//! - The sampler follows its density: directions from a vertex, drawn through a light's
//!   first hits in a room with an occluder, a sphere and culled walls, binned over the
//!   sphere and chi-square tested against the density integrated per bin (the density as
//!   the integrator evaluates it: the ray's first hit, lit first by the light); the share
//!   of samples that succeed against the density's total mass (the technique is
//!   defective: a drawn point the vertex does not see fails).
//! - Unbiased: images with footprints on, reached by continuations and by connections
//!   (`lit_surface_technique`), equal those with them off (and v0.1's,
//!   tests/it/directions.rs) within 4.5 sigma, image mean and blocks.
//! - The plan: where auto turns them on, what "on", "off" and `direction_sampling =
//!   "bsdf"` do, where auto connects, and that `render -v` says so.

use crate::common;

use glam::Vec3;
use verity::geometry::Ray;
use verity::integrator::SurfacePoint;
use verity::integrator::footprint::{Footprint, reached};
use verity::plan::Plan;

/// A room (walls culled from outside), a floor, a box and a ball, lit by `light`.
fn room(light: &str) -> String {
    with_enclosure(
        "shape = \"cube\"\nmaterial = \"grey\"\nscale = [-3.0, -2.0, -3.0]\ntranslate = [0.0, 2.0, 0.0]\ncull_back_faces = true",
        light,
    )
}

/// An open floor (the square [-3, 3]^2, nothing around it), a box and a ball, lit by
/// `light` from above: a point light there emits only into the cone about the surfaces'
/// box (integrator::footprint::bounding_cone).
fn open_floor(light: &str) -> String {
    with_enclosure("shape = \"plane\"\nmaterial = \"grey\"\nscale = 3.0", light)
}

/// A box and a ball with `enclosure` (one object's keys: the room or the floor), lit by
/// `light`.
fn with_enclosure(enclosure: &str, light: &str) -> String {
    format!(
        r#"
[render]
width = 32
height = 24
max_depth = 3

[camera]
eye = [0.0, 1.5, 4.5]
target = [0.0, 0.6, 0.0]
up = [0.0, 1.0, 0.0]
fov_y = 55.0

[[material]]
name = "grey"
albedo = 0.5

[[object]]
{enclosure}

[[object]]
shape = "cube"
material = "grey"
scale = 0.4
rotate = [0.0, 25.0, 0.0]
translate = [0.3, 0.4, -0.2]

[[object]]
shape = "sphere"
material = "grey"
scale = 0.35
translate = [-0.8, 0.35, 0.3]

{light}
"#
    )
}

const SPOT: &str = r#"
[[light]]
kind = "spot"
position = [0.2, 3.2, 0.1]
direction = [-0.1, -1.0, -0.05]
inner_angle = 20.0
outer_angle = 35.0
intensity = 20.0
"#;

const POINT: &str = r#"
[[light]]
kind = "point"
position = [1.1, 1.9, 0.8]
intensity = 5.0
"#;

/// The choice a key's word names (the words of verity::scene::desc).
fn word<T: Copy>(choices: &[(&str, T)], w: &str) -> T {
    verity::scene::desc::pick("test", w, choices).unwrap()
}

/// The chi-square critical value at a tail probability of 1e-4 (Wilson-Hilferty).
fn chi2_critical(dof: usize) -> f64 {
    let k = dof as f64;
    let z = 3.719;
    k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
}

/// (chi-square, degrees of freedom, z of the floor's share) of the footprint's sampler at
/// vertex x, on the floor of the room: the successful samples' points binned by position,
/// against the density the integrator evaluates (the direction's density at x, through the
/// ray's first hit and the light's visibility test) changed to area, integrated per bin by
/// a midpoint rule. In area the density is bounded (in direction it has an integrable pole
/// at every silhouette, which no midpoint rule integrates well); the Jacobian itself is
/// checked in closed form by integrator::footprint's own tests.
fn chi_square(scene_text: &str, x: Vec3) -> (f64, usize, f64) {
    let scene = common::scene(scene_text);
    let f = Footprint::of(0, &scene.lights[0], verity::plan::surface_bounds(&scene))
        .expect("a point or spot light");
    // The floor y = 0, x and z in [-3, 3].
    let nb = 24usize;
    let cell = 6.0 / nb as f64;
    let bin = |y: Vec3| {
        let i = (((y.x + 3.0) / cell as f32) as usize).min(nb - 1);
        let j = (((y.z + 3.0) / cell as f32) as usize).min(nb - 1);
        i * nb + j
    };
    let on_floor = |y: Vec3| y.y.abs() < 1e-4 && y.x.abs() < 3.0 && y.z.abs() < 3.0;
    // The density of the points x sees, per square metre: p(w) cos / d^2, w towards y.
    let area_density = |y: Vec3| {
        let v = y - x;
        let d2 = f64::from(v.length_squared());
        let w = v / d2.sqrt() as f32;
        match SurfacePoint::find(&scene, &Ray::new(x, w), f32::INFINITY) {
            Some(sp) if reached(sp.p, y, x) => {
                f.pdf_towards(&scene, x, w) * f64::from(w.y.abs()) / d2
            }
            _ => 0.0,
        }
    };
    let sub = 8usize;
    let mut mass = vec![0.0f64; nb * nb];
    for (k, m) in mass.iter_mut().enumerate() {
        let (i, j) = (k / nb, k % nb);
        let mut sum = 0.0;
        for a in 0..sub {
            for b in 0..sub {
                let px = -3.0 + cell * (i as f64 + (a as f64 + 0.5) / sub as f64);
                let pz = -3.0 + cell * (j as f64 + (b as f64 + 0.5) / sub as f64);
                sum += area_density(Vec3::new(px as f32, 0.0, pz as f32));
            }
        }
        *m = sum * (cell / sub as f64).powi(2);
    }
    let total: f64 = mass.iter().sum();
    // Draw: a point lit first, kept when x sees it (the integrator's success test).
    let n = 200_000u64;
    let mut counts = vec![0u64; nb * nb];
    let mut floor = 0u64;
    let mut rng = verity::math::rng::SampleRng::new(3, 1, 4);
    for _ in 0..n {
        let Some(y) = f.sample_point(&scene, rng.f64(), rng.f64()) else {
            continue;
        };
        let Some(w) = (y - x).try_normalize() else {
            continue;
        };
        let Some(sp) = SurfacePoint::find(&scene, &Ray::new(x, w), f32::INFINITY) else {
            continue;
        };
        if reached(sp.p, y, x) && on_floor(y) {
            floor += 1;
            counts[bin(y)] += 1;
        }
    }
    assert!(
        total > 0.05,
        "the floor holds {total} of the density: not a test"
    );
    let share = floor as f64 / n as f64;
    let z_share = (share - total) / (total * (1.0 - total) / n as f64).sqrt();
    // Bins expecting fewer than 5 samples are pooled into one.
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut pool_e, mut pool_o) = (0.0, 0.0);
    for (m, &c) in mass.iter().zip(&counts) {
        let e = m * n as f64;
        if e >= 5.0 {
            chi2 += (c as f64 - e).powi(2) / e;
            dof += 1;
        } else {
            pool_e += e;
            pool_o += c as f64;
        }
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e).powi(2) / pool_e;
        dof += 1;
    }
    (chi2, dof - 1, z_share)
}

#[test]
fn the_sampler_follows_its_density_in_a_room_with_occluders() {
    for (label, light, x) in [
        (
            "spot, vertex beside the box",
            SPOT,
            Vec3::new(0.9, 0.9, 0.6),
        ),
        (
            "spot, vertex above the ball",
            SPOT,
            Vec3::new(-0.7, 1.2, 0.4),
        ),
        (
            "point, vertex in the room",
            POINT,
            Vec3::new(-0.5, 1.4, -0.9),
        ),
        (
            "point above an open floor, its cone",
            POINT,
            Vec3::new(-0.5, 1.4, -0.9),
        ),
    ] {
        let text = if label.contains("open floor") {
            open_floor(light)
        } else {
            room(light)
        };
        let (chi2, dof, z) = chi_square(&text, x);
        assert!(
            chi2 < chi2_critical(dof),
            "{label}: chi2 {chi2:.1} with {dof} dof"
        );
        assert!(
            z.abs() < 4.0,
            "{label}: the floor's share of the samples, z {z:.2}"
        );
    }
}

#[test]
fn footprints_by_either_technique_render_the_image_of_footprints_off() {
    let fog = "[medium]\ndensity = 0.3\nalbedo = 0.8\ng = 0.3\n";
    let cases = [
        ("spot in fog", format!("{}{fog}", room(SPOT))),
        (
            "point and spot in fog",
            format!("{}{POINT}{fog}", room(SPOT)),
        ),
        ("spot, no fog", room(SPOT)),
        (
            "point above an open floor in fog, its cone",
            format!("{}{fog}", open_floor(POINT)),
        ),
    ];
    let nb = 4;
    let mut failures = Vec::new();
    for (label, text) in &cases {
        let render = |mode: &str, technique: &str, spp: u32, seed: u64| {
            let mut d = common::desc(text);
            d.render.spp = spp;
            d.render.seed = seed;
            d.render.direction_sampling = verity::scene::desc::DirectionSamplingChoice::Mixture;
            d.render.lit_surface_sampling =
                word(verity::scene::desc::LIT_SURFACE_SAMPLING_CHOICES, mode);
            d.render.lit_surface_technique = word(
                verity::scene::desc::LIT_SURFACE_TECHNIQUE_CHOICES,
                technique,
            );
            let scene = verity::Scene::build(&d).unwrap();
            let plan = Plan::of(&scene);
            let dp = plan.direction.as_ref();
            let n_fp = dp.map_or(0, |dp| dp.footprints.len() + dp.connections.len());
            assert_eq!(n_fp > 0, mode == "on", "{label} {mode}: {plan}");
            assert_eq!(
                dp.is_some_and(|dp| !dp.connections.is_empty()),
                mode == "on" && technique == "connection",
                "{label} {mode} {technique}: {plan}"
            );
            common::blocks(&common::run(&scene, None), nb)
        };
        let off = render("off", "auto", 512, 21);
        for (technique, seed) in [("continuation", 22), ("connection", 23)] {
            let on = render("on", technique, 512, seed);
            // 17 values per comparison, 8 comparisons: 4.5 sigma is a one-in-1000 event
            // for all.
            failures.extend(common::block_departures(
                &format!("{label}, {technique} against off,"),
                &off,
                &on,
                4.5,
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_plan_aims_at_lit_surfaces_where_the_mixture_aims_at_their_lights() {
    let plan = |text: &str, mode: &str, direction: &str| {
        let mut d = common::desc(text);
        d.render.lit_surface_sampling =
            word(verity::scene::desc::LIT_SURFACE_SAMPLING_CHOICES, mode);
        d.render.direction_sampling =
            word(verity::scene::desc::DIRECTION_SAMPLING_CHOICES, direction);
        let p = Plan::of(&verity::Scene::build(&d).unwrap());
        // None: no mixture, or a mixture without footprints (the cones towards the room's
        // lit ball make a mixture of their own, tests/it/spheres.rs).
        let lights = p
            .direction
            .as_ref()
            .map(|dp| {
                dp.footprints
                    .iter()
                    .chain(&dp.connections)
                    .map(|f| f.light)
                    .collect::<Vec<_>>()
            })
            .filter(|l| !l.is_empty());
        (lights, p.to_string())
    };
    let thick = format!(
        "{}{POINT}[medium]\ndensity = 0.3\nalbedo = 0.8\n",
        room(SPOT)
    );
    let thin = format!(
        "{}{POINT}[medium]\ndensity = 0.001\nalbedo = 0.8\n",
        room(SPOT)
    );
    // Auto: where the mixture aims at the lights (fog thick enough at them).
    assert_eq!(plan(&thick, "auto", "auto").0, Some(vec![0, 1]));
    assert_eq!(plan(&thin, "auto", "auto").0, None);
    // Without fog auto leaves them off; "on" turns them on anyway.
    assert_eq!(plan(&room(SPOT), "auto", "auto").0, None);
    assert_eq!(plan(&room(SPOT), "on", "auto").0, Some(vec![0]));
    assert_eq!(plan(&thin, "on", "auto").0, Some(vec![0, 1]));
    // "off", and BSDF sampling alone, leave them out.
    assert_eq!(plan(&thick, "off", "auto").0, None);
    assert_eq!(plan(&thick, "on", "bsdf").0, None);
    // A line light has no footprint; max_depth 1 has no continuation to aim.
    let line = room(
        "[[light]]\nkind = \"line\"\na = [-1.0, 2.0, 0.0]\nb = [1.0, 2.0, 0.0]\nintensity = 5.0\n",
    );
    assert_eq!(plan(&line, "on", "auto").0, None);
    let depth1 = room(SPOT).replace("max_depth = 3", "max_depth = 1");
    let (fp, text) = plan(&depth1, "on", "auto");
    assert_eq!(fp, None);
    assert!(text.contains("no lit surface to aim at"), "{text}");
    // render -v says which lights' surfaces are aimed at, and with two lights aimed at,
    // that the surfaces take one light's share; with one light it does not say so.
    let (_, text) = plan(&thick, "auto", "auto");
    assert!(
        text.contains("at the surfaces lit by lights [1, 2] (together as one more light: 1/3 "),
        "{text}"
    );
    let one = format!("{}[medium]\ndensity = 0.3\nalbedo = 0.8\n", room(SPOT));
    let (fp, text) = plan(&one, "auto", "auto");
    assert_eq!(fp, Some(vec![0]));
    assert!(!text.contains("one more light"), "{text}");
}

/// The plan of `text` with `lit_surface_technique` set to the word `technique`.
fn plan_with_technique(text: &str, technique: &str) -> Plan {
    let mut d = common::desc(text);
    d.render.lit_surface_technique = word(
        verity::scene::desc::LIT_SURFACE_TECHNIQUE_CHOICES,
        technique,
    );
    Plan::of(&verity::Scene::build(&d).unwrap())
}

#[test]
fn the_lit_surfaces_are_reached_by_connections_where_the_mixture_aims_at_one_light() {
    let plan = |text: &str, technique: &str| {
        let p = plan_with_technique(text, technique);
        let connect = p
            .direction
            .as_ref()
            .is_some_and(|dp| !dp.connections.is_empty());
        (connect, p.to_string())
    };
    let fog = "[medium]\ndensity = 0.3\nalbedo = 0.8\n";
    let one = format!("{}{fog}", room(SPOT));
    let two = format!("{}{POINT}{fog}", room(SPOT));
    // Auto: connections with one light aimed at, continuations with two.
    let (connect, text) = plan(&one, "auto");
    assert!(connect, "{text}");
    assert!(
        text.contains("surfaces lit by lights [1]: by connections ("),
        "{text}"
    );
    // The connections take no share of the continuation, so the lit ball keeps its cone.
    assert!(text.contains("at 1 bright sphere(s)"), "{text}");
    let (connect, text) = plan(&two, "auto");
    assert!(!connect, "{text}");
    assert!(!text.contains("by connections"), "{text}");
    assert!(text.contains("(together as one more light: 1/3 "), "{text}");
    // Either technique when asked for.
    assert!(!plan(&one, "continuation").0);
    let (connect, text) = plan(&two, "connection");
    assert!(connect, "{text}");
    assert!(!text.contains("one more light"), "{text}");
    // Nothing to connect to without footprints (no fog: auto aims at nothing).
    assert!(!plan(&room(SPOT), "connection").0);
}

#[test]
fn a_lone_spot_connects_where_nothing_is_aimed_at_and_renders_the_image_without() {
    let plan = |text: &str, technique: &str| {
        let p = plan_with_technique(text, technique);
        let dp = p.direction.as_ref();
        (
            dp.map(|dp| dp.connections.iter().map(|f| f.light).collect::<Vec<_>>())
                .unwrap_or_default(),
            dp.is_some_and(|dp| !dp.lights.is_empty() || !dp.footprints.is_empty()),
            p.to_string(),
        )
    };
    let thin = "[medium]\ndensity = 0.001\nalbedo = 0.8\n";
    let noise = "[medium]\ndensity = 0.001\nalbedo = 0.8\nnoise = { frequency = 0.8, amplitude = 0.5, octaves = 2 }\n";
    // A spot alone in fog too thin to aim at: connections, and nothing in the
    // continuation's mixture.
    let (connections, mixture, shown) = plan(&format!("{}{thin}", room(SPOT)), "auto");
    assert_eq!(connections, vec![0], "{shown}");
    assert!(!mixture, "{shown}");
    assert!(
        shown.contains("surfaces lit by lights [1]: by connections"),
        "{shown}"
    );
    // Not without fog (surfaces-only scenes keep their time), not beside another light,
    // not with shadow rays that track noise, not for a point light, not with the
    // continuation asked for.
    let none = [
        (room(SPOT), "auto"),
        (format!("{}{POINT}{thin}", room(SPOT)), "auto"),
        (format!("{}{noise}", room(SPOT)), "auto"),
        (format!("{}{thin}", room(POINT)), "auto"),
        (format!("{}{thin}", room(SPOT)), "continuation"),
    ];
    for (text, technique) in &none {
        let (connections, mixture, shown) = plan(text, technique);
        assert!(connections.is_empty() && !mixture, "{technique}: {shown}");
    }
    // Unbiased: the lone spot's connections, in fog too thin to aim at, against none.
    let fog = format!(
        "{}[medium]\ndensity = 0.05\nalbedo = 0.8\ng = 0.3\n",
        room(SPOT)
    );
    assert_eq!(plan(&fog, "auto").0, vec![0]);
    let render = |mode: &str, seed: u64| {
        let mut d = common::desc(&fog);
        d.render.spp = 512;
        d.render.seed = seed;
        d.render.lit_surface_sampling =
            word(verity::scene::desc::LIT_SURFACE_SAMPLING_CHOICES, mode);
        common::blocks(&common::run(&verity::Scene::build(&d).unwrap(), None), 4)
    };
    let failures = common::block_departures(
        "a lone spot's connections against none,",
        &render("off", 41),
        &render("auto", 42),
        4.5,
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The image of `scene` through `plan`: blocks as [`common::blocks`] gives them, from each
/// pixel's samples' mean and variance of the mean.
fn blocks_with_plan(scene: &verity::Scene, plan: Plan, nb: usize) -> Vec<(f64, f64)> {
    use verity::render::{Settings, sample_pixel};
    let (w, h) = (scene.render.width as usize, scene.render.height as usize);
    let spp = scene.render.spp;
    let settings = Settings::Path(Box::new(plan));
    let mut out = vec![(0.0, 0.0); nb * nb + 1];
    let mut counts = vec![0usize; nb * nb + 1];
    let mut c = verity::integrator::path::Counters::default();
    for y in 0..h {
        for x in 0..w {
            let (mut s1, mut s2) = (0.0, 0.0);
            for k in 0..u64::from(spp) {
                let v = sample_pixel(scene, &settings, x, y, k, &mut c)[0];
                s1 += v;
                s2 += v * v;
            }
            let n = f64::from(spp);
            let mean = s1 / n;
            let var_of_mean = (s2 / n - mean * mean).max(0.0) / (n - 1.0);
            let b = (y * nb / h) * nb + x * nb / w;
            for k in [b, nb * nb] {
                out[k].0 += mean;
                out[k].1 += var_of_mean;
                counts[k] += 1;
            }
        }
    }
    for (o, &n) in out.iter_mut().zip(&counts) {
        let n = n as f64;
        *o = (o.0 / n, o.1 / (n * n));
    }
    out
}

/// A plan the rules never make, which the integrator must still get right: one light's lit
/// surfaces reached by connections (a point light's), another's by the continuation's
/// mixture (a spot's). A connection then weighs the continuation's chance of reaching its
/// point through the mixture's footprints too; leaving that out counts light twice, here by
/// 0.24% of the image (z 1 at this spp: below what the test resolves, as the mixture's
/// footprints take a small share). Dropping the continuation's complementary weight
/// (`surface_lights`) fails it.
#[test]
fn connections_beside_footprints_in_the_mixture_render_the_image_of_footprints_off() {
    // The point light beside the spot: its connections draw points in the spot's pool,
    // where the spot's footprint in the mixture has a density larger than the point's.
    let beside = "[[light]]\nkind = \"point\"\nposition = [0.3, 3.1, 0.15]\nintensity = 20.0\n";
    let text = format!(
        "{}{beside}[medium]\ndensity = 0.3\nalbedo = 0.8\ng = 0.3\n",
        room(SPOT)
    );
    let with = |mode: &str, seed: u64| {
        let mut d = common::desc(&text);
        d.render.spp = 256;
        d.render.seed = seed;
        d.render.lit_surface_sampling =
            word(verity::scene::desc::LIT_SURFACE_SAMPLING_CHOICES, mode);
        d.render.lit_surface_technique = word(
            verity::scene::desc::LIT_SURFACE_TECHNIQUE_CHOICES,
            "continuation",
        );
        let scene = verity::Scene::build(&d).unwrap();
        let plan = Plan::of(&scene);
        (scene, plan)
    };
    let (scene_off, off) = with("off", 31);
    let (scene_mixed, mut mixed) = with("on", 32);
    let dp = mixed.direction.as_mut().expect("a mixture");
    assert_eq!(dp.footprints.len(), 2, "{off}");
    let point = dp.footprints.remove(1);
    assert_eq!(point.light, 1);
    dp.connections.push(point);
    Footprint::shares(&mut dp.footprints, &scene_mixed.lights);
    let nb = 4;
    let a = blocks_with_plan(&scene_off, off, nb);
    let b = blocks_with_plan(&scene_mixed, mixed, nb);
    let failures =
        common::block_departures("connections beside footprints against off,", &a, &b, 4.5);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Far from the origin a hit point's rounding exceeds 1e-4 of a short distance: a light 5
/// cm from a wall must still find the points it lit lit first (the tests' slack holds the
/// coordinates' rounding), or the other techniques would see no density where the
/// footprint samples (a bias the review of the fourth session measured at 1% to 8%, before
/// the slack had its absolute term and the drawn sample had to pass the same test).
#[test]
fn points_a_light_lit_stay_lit_first_far_from_the_origin() {
    // The room's +x wall's centre, 5 cm in, after the rotation (degrees about x, y, z).
    let m = verity::scene::mesh::object_transform(
        glam::DVec3::ONE,
        glam::DVec3::new(10.0, 30.0, 5.0),
        glam::DVec3::ZERO,
    );
    let wall = m
        .transform_vector3(glam::DVec3::new(1.95, 0.0, 0.0))
        .as_vec3();
    for offset in [0.0f32, 100.0, 1e4] {
        let text = format!(
            r#"
[render]
width = 8
height = 8

[camera]
eye = [{o}, 1.0, {o2}]
target = [{o}, 1.0, 0.0]
up = [0.0, 1.0, 0.0]
fov_y = 50.0

[[material]]
name = "grey"
albedo = 0.5

[[object]]
shape = "cube"
material = "grey"
scale = [-2.0, -1.5, -2.0]
rotate = [10.0, 30.0, 5.0]
translate = [{o}, 1.5, 0.0]
cull_back_faces = true

[[light]]
kind = "point"
position = [{lx}, {ly}, {lz}]
intensity = 1.0
"#,
            o = offset,
            o2 = 1.5,
            // 5 cm inside the room's +x wall, which the rotation tilts off every axis.
            lx = offset + wall.x,
            ly = 1.5 + wall.y,
            lz = wall.z
        );
        let scene = common::scene(&text);
        let f = Footprint::of(0, &scene.lights[0], verity::plan::surface_bounds(&scene)).unwrap();
        let mut rng = verity::math::rng::SampleRng::new(9, 9, 9);
        let (mut drawn, mut unlit) = (0u32, 0u32);
        for _ in 0..100_000 {
            if let Some(y) = f.sample_point(&scene, rng.f64(), rng.f64()) {
                drawn += 1;
                if !f.lights_first(&scene, y) {
                    unlit += 1;
                }
            }
        }
        assert!(drawn > 90_000, "offset {offset}: {drawn} points drawn");
        // A few in 1e5 may still fail where the light's second ray slips through the crack
        // between two triangles at the room's edges: those samples fail for every
        // technique alike (the same predicate decides), so they cost nothing but the sample.
        assert!(
            f64::from(unlit) < 1e-4 * f64::from(drawn),
            "offset {offset}: {unlit} of {drawn} points the light drew fail its own test"
        );
    }
}
