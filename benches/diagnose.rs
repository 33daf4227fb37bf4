//! `verity diagnose` at 320x240: the time to name the mistake (target: under 10 s), for the
//! worst case, a screenshot that nothing explains (so every pair of mistakes is tried).
//!
//! `cargo bench --features bench --bench diagnose`

use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use verity::diagnose::variants::Mistakes;
use verity::diagnose::{diagnose, model_screenshot};
use verity::{Scene, SceneDesc};

fn scene(path: &str, w: u32, h: u32) -> Scene {
    let mut desc = SceneDesc::load(Path::new(path)).expect("the scene loads");
    (desc.render.width, desc.render.height) = (w, h);
    Scene::build(&desc).expect("the scene builds")
}

fn display(bytes: &[u8]) -> Vec<[f32; 3]> {
    bytes
        .chunks(3)
        .map(|c| [c[0], c[1], c[2]].map(|v| f32::from(v) / 255.0))
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("diagnose");
    g.sample_size(10);
    for (shot_of, diagnosed_as, w, h) in [
        ("scenes/gamma.toml", "scenes/spot.toml", 320, 240),
        ("scenes/gamma.toml", "scenes/height_fog.toml", 320, 240),
        ("scenes/spot.toml", "scenes/showcase.toml", 320, 180),
    ] {
        let a = scene(shot_of, w, h);
        let b = scene(diagnosed_as, w, h);
        let enc = verity::output::encoding(&b);
        let shot = display(&model_screenshot(&a, Mistakes::CLEAN, enc));
        let name = format!(
            "{} as {} {w}x{h} (unknown: all pairs)",
            shot_of.trim_start_matches("scenes/"),
            diagnosed_as.trim_start_matches("scenes/")
        );
        g.bench_function(name, |bench| {
            bench.iter(|| {
                let d = diagnose(&b, &shot, enc);
                assert_eq!(d.verdict, "unknown");
                d
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
