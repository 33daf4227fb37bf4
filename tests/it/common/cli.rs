//! Helpers for the tests that run the `verity` binary: the command, a run that must not
//! panic, a run that must succeed, scene files in temporary folders, and what a folder
//! holds.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `verity` binary that cargo built for these tests.
pub fn verity() -> Command {
    Command::new(env!("CARGO_BIN_EXE_verity"))
}

/// Runs `verity ARGS` in `dir`, asserting that it did not panic (it may fail).
pub fn verity_in(dir: &Path, args: &[&str]) -> Output {
    let out = verity().current_dir(dir).args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!stderr.contains("panicked"), "{args:?} panicked:\n{stderr}");
    out
}

/// Runs `verity ARGS` in `dir` (asserting that it did not panic): its exit code and its
/// stdout followed by its stderr.
pub fn code_and_text(dir: &Path, args: &[&str]) -> (Option<i32>, String) {
    let out = verity_in(dir, args);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr),
    )
}

/// Runs `verity ARGS` in `dir`, asserting that it succeeded; returns its stdout.
pub fn ok(dir: &Path, args: &[&str]) -> String {
    let out = verity_in(dir, args);
    assert!(
        out.status.success(),
        "{args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A temporary folder holding `scene.toml` with this text, and the scene file's path.
pub fn scene_dir(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, text).unwrap();
    (dir, scene)
}

/// `render -v` of `scene` in `dir` (1 spp at 8x6, to `out`) with extra `flags`: its
/// output, the plan included; panics unless it succeeds.
pub fn plan_text(dir: &Path, scene: &str, flags: &[&str], out: &str) -> String {
    let args = [
        &[
            "render", scene, "--spp", "1", "--width", "8", "--height", "6", "-v", "-o", out,
        ][..],
        flags,
    ]
    .concat();
    let (code, text) = code_and_text(dir, &args);
    assert_eq!(code, Some(0), "{args:?}: {text}");
    text
}

/// Writes a text file (a scene, an OBJ) into `dir`.
pub fn write_file(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

/// What `dir` holds, sorted.
pub fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}
