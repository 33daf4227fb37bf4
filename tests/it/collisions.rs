//! A collision's place in fog (`collision_sampling`, integrator::path `place_collision`):
//! free flight's place, or an equiangular sample about one of the lights that reach the
//! segment, weighted by the one-sample balance heuristic.
//!
//! The placement's distribution is a unit test of integrator::path (per bin of t, the
//! weighted places have free flight's probabilities). These add:
//! - images with the mixture equal those with free flight's places alone, block by block,
//!   on the scenes where it runs by default;
//! - it does what it is for: a point light in fog, lit by light that scattered near it,
//!   converges with less variance at the same samples;
//! - the key, the flag, `render -v`, and where "auto" leaves it off.

use crate::common;
use verity::scene::desc::CollisionSamplingChoice::{self, FreeFlight, Mixture};

fn render(
    name: &str,
    choice: CollisionSamplingChoice,
    (w, h): (u32, u32),
    spp: u32,
    seed: u64,
) -> verity::render::RenderResult {
    let mut desc = common::example(name, "independent", (w, h), spp, seed);
    desc.render.collision_sampling = choice;
    common::run(&verity::Scene::build(&desc).unwrap(), None)
}

/// Where `text` (a scene file) rendered with the mixture departs, block by block, from it
/// rendered with free flight's places (40x30, 256 independent spp, other seeds).
fn departures_of_text(label: &str, text: &str) -> Vec<String> {
    let render = |choice: CollisionSamplingChoice, seed: u64| {
        let mut desc = common::desc(text);
        (desc.render.width, desc.render.height, desc.render.spp) = (40, 30, 256);
        desc.render.seed = seed;
        desc.render.sampler = verity::scene::desc::SamplerChoice::Independent;
        desc.render.collision_sampling = choice;
        common::run(&verity::Scene::build(&desc).unwrap(), None)
    };
    let (free, mixed) = (render(FreeFlight, 51), render(Mixture, 52));
    common::block_departures(
        &format!("{label}, collision_sampling mixture against free_flight,"),
        &common::blocks(&free, 4),
        &common::blocks(&mixed, 4),
        4.5,
    )
}

fn scene_text(name: &str) -> String {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("scenes/{name}.toml"));
    std::fs::read_to_string(path).unwrap()
}

#[test]
fn images_with_collisions_placed_near_the_lights_equal_free_flights() {
    let mut failures = Vec::new();
    for (name, spp) in [
        ("showcase", 128),
        ("spot", 256),
        ("bench/three_lights_fog", 128),
        ("bench/point_uniform_fog", 128),
        ("bench/spot_height_fog", 256),
        ("bench/spot_unbounded_fog", 256),
        ("gltf_in_fog", 64),
    ] {
        let free = render(name, FreeFlight, (40, 30), spp, 41);
        let mixed = render(name, Mixture, (40, 30), spp, 42);
        failures.extend(common::block_departures(
            &format!("{name}, collision_sampling mixture against free_flight,"),
            &common::blocks(&free, 4),
            &common::blocks(&mixed, 4),
            4.5,
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn beside_emitting_surfaces_the_mixture_keeps_the_image() {
    // scenes/emitter_fog.toml with a point light in its fog: the emitters' equiangular
    // samples and the collision's next-event estimation of them are weighted against free
    // flight's density at the collision, whichever technique placed it.
    let text = scene_text("emitter_fog").replace(
        "max_depth = 3",
        "max_depth = 3\nemitter_equiangular = \"on\"",
    ) + "\n[[light]]\nkind = \"point\"\nposition = [0.6, 1.0, 0.4]\nintensity = 3.0\n";
    let failures = departures_of_text("emitter_fog with a point light", &text);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn a_spot_with_a_range_keeps_the_image() {
    // spot.toml's spot with `range`: its light, and the collision's places about its
    // apex, stop at the ball of that radius.
    let text = scene_text("spot");
    assert!(text.contains("intensity = [120.0, 110.0, 90.0]"));
    let text = text.replace(
        "intensity = [120.0, 110.0, 90.0]",
        "intensity = [120.0, 110.0, 90.0]\nrange = 3.0",
    );
    let failures = departures_of_text("spot.toml with range 3", &text);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn collisions_placed_near_a_point_light_cut_the_variance() {
    // bench/point_uniform_fog: most of the fog's light beyond single scattering has
    // scattered near the light. Measured (independent numbers, 48x32, 128 spp, the film's
    // variance summed over the image): free flight's places 1.86x to 2.10x the mixture's
    // over seeds 1 to 6; 8 seeds of the Sobol' sampler at 96x64 and 64 spp: 1.93x the MSE.
    let free = render("bench/point_uniform_fog", FreeFlight, (48, 32), 128, 7);
    let mixed = render("bench/point_uniform_fog", Mixture, (48, 32), 128, 7);
    let (vf, vm) = (
        common::summed_variance(&free, |_| true),
        common::summed_variance(&mixed, |_| true),
    );
    assert!(
        vf > 1.3 * vm,
        "free flight {vf:.4e}, mixture {vm:.4e}: ratio {:.3}",
        vf / vm
    );
}

#[test]
fn collisions_placed_near_the_lights_are_the_same_bits_on_any_thread_count() {
    let mut desc = common::example("bench/three_lights_fog", "sobol", (24, 16), 16, 3);
    desc.render.collision_sampling = Mixture;
    let scene = verity::Scene::build(&desc).unwrap();
    let bits = |threads| {
        common::run(&scene, Some(threads))
            .film
            .pixels
            .iter()
            .map(|p| p.mean.map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(1), bits(2));
}

#[test]
fn the_key_and_the_flag_are_read_and_wrong_values_refused() {
    let text = scene_text("bench/three_lights_fog");
    let (dir, path) = common::cli::scene_dir(&text);
    let scene = path.to_str().unwrap();
    let v = |args: &[&str]| common::cli::code_and_text(dir.path(), args);
    let verbose = |scene: &str, flags: &[&str], out: &str| {
        common::cli::plan_text(dir.path(), scene, flags, out)
    };
    let mixture =
        "a collision's place: free flight's 0.30, equiangular about lights [1, 2, 3] 0.70";
    assert!(verbose(scene, &[], "a").contains(mixture));
    assert!(verbose(scene, &["--collision-sampling", "mixture"], "b").contains(mixture));
    assert!(
        !verbose(scene, &["--collision-sampling", "free_flight"], "c")
            .contains("a collision's place")
    );
    // "auto" leaves it off where the collision gathers light itself (MIS with free
    // flight), and "mixture" cannot run where free flight has no closed form.
    assert!(!verbose(scene, &["--medium-sampling", "mis"], "d").contains("a collision's place"));
    let out = verbose(
        scene,
        &[
            "--collision-sampling",
            "mixture",
            "--transmittance",
            "ratio_tracking",
        ],
        "e",
    );
    assert!(
        !out.contains("a collision's place")
            && out
                .contains("collision_sampling = \"mixture\" needs free flight by the closed form"),
        "{out}"
    );
    let (code, out) = v(&[
        "render",
        scene,
        "--collision-sampling",
        "equiangular",
        "-o",
        "f",
    ]);
    assert_ne!(code, Some(0), "{out}");
    assert!(
        out.contains("\"auto\", \"free_flight\", \"mixture\""),
        "{out}"
    );
    common::cli::write_file(
        dir.path(),
        "bad.toml",
        "[render]\ncollision_sampling = \"lights\"\n",
    );
    let (code, out) = v(&["render", "bad.toml", "-o", "g"]);
    assert_ne!(code, Some(0), "{out}");
    assert!(
        out.contains("bad.toml:2")
            && out.contains("collision_sampling")
            && out.contains("\"mixture\""),
        "{out}"
    );
    // The showcase's lights sit in thin fog (the direction mixture aims at none of them):
    // "auto" leaves the collisions to free flight, "mixture" takes all three.
    let showcase = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/showcase.toml");
    let showcase = showcase.to_str().unwrap();
    assert!(!verbose(showcase, &[], "s1").contains("a collision's place"));
    assert!(verbose(showcase, &["--collision-sampling", "mixture"], "s2").contains(mixture));
    // No light that equiangular samples aim at: free flight alone.
    common::cli::write_file(
        dir.path(),
        "env.toml",
        "[render]\nmax_depth = 3\n[environment]\nradiance = 1.0\n[medium]\ndensity = 0.3\n",
    );
    assert!(!verbose("env.toml", &[], "h").contains("a collision's place"));
    for out in ["a", "b", "c", "d", "e"] {
        assert!(dir.path().join(format!("{out}.exr")).exists());
    }
}
