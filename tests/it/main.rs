//! verity's integration tests: one test binary with a module per area (STYLE.md habit 15).
//!
//! Each extra test binary would link the whole crate again; under the release profile
//! that was most of `cargo test --release`'s time (docs/PERFORMANCE.md, "The newcomer's
//! wait"). The helpers every area shares live in [`common`], once.

mod common;

mod adaptive;
mod bad_input;
mod collisions;
mod compare;
mod diagnose;
mod directions;
mod equiangular_falloff;
mod equiangular_phase;
mod footprints;
mod gltf;
mod guiding;
mod interrupt;
mod jitter;
mod lights_beyond;
mod media;
mod only;
mod pbr;
mod properties;
mod raster;
mod reference;
mod roulette;
mod sampler;
mod shards;
mod spheres;
mod stress;
mod surfaces;
mod validate;

/// With `autotests = false` a test file outside this binary would never run: every test
/// file must be a module here.
#[test]
fn every_test_file_is_a_module_of_this_binary() {
    let tests = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let main = std::fs::read_to_string(tests.join("it/main.rs")).unwrap();
    let rust_files = |dir: &std::path::Path| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "rs"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    let outside = rust_files(&tests);
    assert!(
        outside.is_empty(),
        "these files of tests/ would never run: {outside:?}.rs; move each into tests/it/ and add `mod NAME;` to tests/it/main.rs"
    );
    for name in rust_files(&tests.join("it")) {
        if name != "main" {
            assert!(
                main.lines().any(|l| l.trim() == format!("mod {name};")),
                "tests/it/{name}.rs is not declared in tests/it/main.rs, so it never runs"
            );
        }
    }
}
