//! Scenes: the TOML file (`desc.rs`, read through `toml_reader.rs`), its geometry
//! (`mesh.rs`), the validated scene the integrators see (`build.rs`) and the embedded
//! default scene (`builtin.rs`).

pub mod build;
pub mod builtin;
pub mod desc;
pub mod mesh;
pub mod toml_reader;

pub use build::Scene;
pub use desc::SceneDesc;

/// What is wrong with a scene, and where.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// A problem at a line of a file (the scene, or an OBJ it names).
    #[error("{file}:{line}: {message}")]
    At {
        file: String,
        line: usize,
        message: String,
    },
    /// The file cannot be read at all.
    #[error("cannot read scene file {file}: {message}")]
    Io { file: String, message: String },
}
