//! The embedded default scene: scenes/showcase.toml and its terrain OBJ, compiled into the
//! binary so that `verity render` works from any folder.

use std::path::Path;

use super::{Scene, SceneDesc, SceneError};

/// The showcase scene's text.
pub const SHOWCASE_TOML: &str = include_str!("../../scenes/showcase.toml");
/// The terrain mesh it names.
pub const TERRAIN_OBJ: &str = include_str!("../../scenes/terrain.obj");

/// Files the embedded scene may name, by their path in the scene.
pub const EMBEDDED_FILES: &[(&str, &str)] = &[("terrain.obj", TERRAIN_OBJ)];

/// The name under which the embedded scene reports itself.
pub const SHOWCASE_NAME: &str = "<built-in showcase>";

/// The embedded default scene's description.
pub fn showcase_desc() -> Result<SceneDesc, SceneError> {
    SceneDesc::parse(Path::new(SHOWCASE_NAME), Path::new(""), SHOWCASE_TOML)
}

/// The embedded default scene, built.
pub fn showcase() -> Result<Scene, SceneError> {
    Scene::build(&showcase_desc()?)
}
