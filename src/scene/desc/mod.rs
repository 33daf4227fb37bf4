//! The scene file as written: the schema of ../shared/SCENE_FORMAT.md, read key by key.
//!
//! Every value is checked here for type and range, with the file, line and key in the
//! message; cross-references (materials by name, OBJ files) are resolved in `build.rs`.
//! Defaults are the ones the README's format reference lists.

//!
//! One file per part of the scene: `render.rs`, `camera.rs`, `materials.rs`, `objects.rs`,
//! `lights.rs`, `media.rs`, `raster.rs`, `import.rs` (`[[import]]` of a glTF file); this
//! file holds the whole scene and the helpers they share.

mod camera;
mod import;
mod lights;
mod materials;
mod media;
mod objects;
mod raster;
mod render;

use std::path::{Path, PathBuf};

use glam::DVec3;

use super::SceneError;
use super::toml_reader::{At, Source, Table, parse};

use camera::{default_camera, read_camera};
use import::read_import;
use lights::read_light;
use materials::read_material;
use media::read_medium;
use objects::read_object;
use raster::read_raster;
use render::read_render;

pub use camera::CameraDesc;
pub use import::{CameraChoice, ImportDesc};
pub use lights::LightDesc;
pub use materials::{GLTF_KEYS, GltfMaterialDesc, MaterialDesc, PHONG_KEYS};
pub use media::{MediumDesc, NoiseDesc};
pub use objects::{ObjectDesc, ShapeDesc};
pub use raster::{FogChoice, GammaDesc, HeightFogChoice, RasterDesc, RasterLineLight};
pub use render::{
    COLLISION_SAMPLING_CHOICES, CollisionSamplingChoice, DIRECTION_SAMPLING_CHOICES,
    DirectionSamplingChoice, EMITTER_EQUIANGULAR_CHOICES, EQUIANGULAR_FALLOFF_CHOICES,
    EQUIANGULAR_PHASE_CHOICES, EmitterEquiangularChoice, EquiangularFalloffChoice,
    EquiangularPhaseChoice, GUIDING_CHOICES, GuidingChoice, IntegratorKind, JITTER_CHOICES,
    JitterChoice, LIGHTS_BEYOND_CHOICES, LINE_SAMPLING_CHOICES, LIT_SPHERE_SAMPLING_CHOICES,
    LIT_SURFACE_SAMPLING_CHOICES, LIT_SURFACE_TECHNIQUE_CHOICES, LightSource, LightsBeyondChoice,
    LineSamplingChoice, LitSphereSamplingChoice, LitSurfaceSamplingChoice,
    LitSurfaceTechniqueChoice, MEDIUM_SAMPLING_CHOICES, MEDIUM_SPLIT_CHOICES, MediumSamplingChoice,
    MediumSplitChoice, ONLY_TERMS, Only, RenderDesc, SAMPLER_CHOICES, SHADOW_ROULETTE,
    SamplerChoice, TRANSMITTANCE_CHOICES, TransmittanceChoice, pick, shadow_roulette_ok,
    shadow_roulette_word,
};

/// The whole scene file, validated value by value.
#[derive(Clone, Debug)]
pub struct SceneDesc {
    pub render: RenderDesc,
    pub camera: CameraDesc,
    pub environment: DVec3,
    pub materials: Vec<MaterialDesc>,
    pub objects: Vec<ObjectDesc>,
    pub lights: Vec<LightDesc>,
    pub medium: Option<MediumDesc>,
    pub raster: RasterDesc,
    /// The file as named by the user (for messages), and its folder (for OBJ paths).
    pub file: PathBuf,
    pub dir: PathBuf,
    /// FNV-1a 64 of the scene file's bytes, hex.
    pub hash: String,
    /// Line numbers of keys, for messages raised after parsing.
    pub(crate) lines: Vec<usize>,
    /// v2: the `[[import]]`ed glTF files (their lights are already in `lights`).
    pub imports: Vec<ImportDesc>,
    /// The glTF `aspectRatio` of the camera, when the camera came from an import.
    pub camera_aspect: Option<f64>,
}

const TOP_KEYS: &[&str] = &[
    "render",
    "camera",
    "environment",
    "material",
    "object",
    "light",
    "medium",
    "raster",
    "import",
];

/// FNV-1a, 64 bit: a stable fingerprint of the scene file for EXR headers and merges.
pub fn fnv1a64(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

pub(super) fn dv(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

/// The largest intensity, irradiance or radiance a scene may give: verity's radiance is
/// f32 (at most 3.4e38), and a light's value is multiplied by pdf ratios and phase
/// functions on the way. Found by tools/fuzz.rs: `intensity = 1e39` rendered infinite
/// pixels.
pub(super) const MAX_RADIOMETRIC: f64 = 1e30;

/// A colour: `[r, g, b]` or one number; every component finite and within `ok`.
pub(super) fn colour(
    t: &mut Table,
    key: &'static str,
    default: DVec3,
    ok: impl Fn(f64) -> bool,
    what: &str,
) -> Result<DVec3, SceneError> {
    match t.vec3(key, true)? {
        None => Ok(default),
        Some(At { value, offset }) => {
            if value.iter().all(|&x| ok(x)) {
                Ok(dv(value))
            } else {
                Err(t.src().error(
                    offset,
                    format!(
                        "key `{key}` in {}: {value:?} is out of range: expected {what}",
                        t.context()
                    ),
                ))
            }
        }
    }
}

pub(super) fn vec3_or(
    t: &mut Table,
    key: &'static str,
    default: DVec3,
) -> Result<DVec3, SceneError> {
    Ok(t.vec3(key, false)?.map_or(default, |v| dv(v.value)))
}

pub(super) fn required_vec3(
    t: &mut Table,
    key: &'static str,
    what: &str,
) -> Result<At<DVec3>, SceneError> {
    match t.vec3(key, false)? {
        Some(At { value, offset }) => Ok(At {
            value: dv(value),
            offset,
        }),
        None => Err(t.missing(key, format!("{} needs key `{key}` ({what})", t.context()))),
    }
}

impl SceneDesc {
    /// Reads and validates a scene file from disk: a TOML scene, or a glTF file (.gltf or
    /// .glb) as a scene of its own.
    pub fn load(path: &Path) -> Result<SceneDesc, SceneError> {
        if Self::is_gltf_path(path) {
            return Self::from_gltf(path);
        }
        let bytes = std::fs::read(path).map_err(|e| SceneError::Io {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| SceneError::At {
            file: path.display().to_string(),
            line: 1,
            message: format!(
                "not UTF-8 text (byte {}): a scene is a TOML file",
                e.utf8_error().valid_up_to()
            ),
        })?;
        let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::parse(path, &dir, &text)
    }

    /// Reads and validates scene text; `dir` resolves relative OBJ paths.
    pub fn parse(file: &Path, dir: &Path, text: &str) -> Result<SceneDesc, SceneError> {
        let src = Source::new(file, text);
        let doc = parse(&src, text)?;
        let mut top = Table::new(&src, doc.get_ref(), 0, "the scene");

        let render = match top.table("render", "[render]".into())? {
            Some(t) => read_render(t)?,
            None => RenderDesc::default(),
        };
        let camera = match top.table("camera", "[camera]".into())? {
            Some(t) => Some(read_camera(t)?),
            None => None,
        };
        let environment = match top.table("environment", "[environment]".into())? {
            Some(mut t) => {
                let l = colour(
                    &mut t,
                    "radiance",
                    DVec3::ZERO,
                    |x| (0.0..=MAX_RADIOMETRIC).contains(&x),
                    "a radiance >= 0 and at most 1e30 W/m^2/sr (verity's radiance is f32)",
                )?;
                t.finish(&["radiance"])?;
                l
            }
            None => DVec3::ZERO,
        };
        let materials = top
            .array_of_tables("material")?
            .into_iter()
            .map(read_material)
            .collect::<Result<Vec<_>, _>>()?;
        for (i, m) in materials.iter().enumerate() {
            if materials[..i].iter().any(|o| o.name == m.name) {
                return Err(SceneError::At {
                    file: file.display().to_string(),
                    line: 1,
                    message: format!(
                        "material name `{}` is used twice; names must be unique",
                        m.name
                    ),
                });
            }
        }
        let objects = top
            .array_of_tables("object")?
            .into_iter()
            .map(read_object)
            .collect::<Result<Vec<_>, _>>()?;
        let mut lights = top
            .array_of_tables("light")?
            .into_iter()
            .map(read_light)
            .collect::<Result<Vec<_>, _>>()?;
        let import_tables = top.array_of_tables("import")?;
        let medium = match top.table("medium", "[medium]".into())? {
            Some(t) => Some(read_medium(t)?),
            None => None,
        };
        let raster = match top.table("raster", "[raster]".into())? {
            Some(t) => read_raster(t)?,
            None => RasterDesc::default(),
        };
        top.finish(TOP_KEYS)?;
        let imports = import_tables
            .into_iter()
            .map(|t| read_import(t, dir))
            .collect::<Result<Vec<_>, _>>()?;
        let (camera, camera_aspect) = match camera {
            Some(c) => {
                // A [camera] table wins; a camera asked for by name must still exist.
                for imp in &imports {
                    if imp.camera_offset.is_some() {
                        imp.chosen_camera().map_err(|e| {
                            src.error(
                                imp.camera_offset.unwrap_or(0),
                                format!("key `camera` in [[import]] {}: {e}", imp.path.display()),
                            )
                        })?;
                    }
                }
                (c, None)
            }
            None if imports.is_empty() => (default_camera(), None),
            None => import_camera(&imports, |imp, e| {
                src.error(
                    imp.camera_offset.unwrap_or(imp.offset),
                    format!("[[import]] {}: {e}", imp.path.display()),
                )
            })?,
        };
        let mut hash_bytes = text.as_bytes().to_vec();
        for imp in &imports {
            lights.extend(imp.data.lights.iter().cloned());
            hash_bytes.extend_from_slice(imp.data.hash.as_bytes());
        }

        Ok(SceneDesc {
            render,
            camera,
            camera_aspect,
            imports,
            environment,
            materials,
            objects,
            lights,
            medium,
            raster,
            file: file.to_path_buf(),
            dir: dir.to_path_buf(),
            hash: fnv1a64(&hash_bytes),
            lines: line_starts(text),
        })
    }

    /// A glTF file (.gltf or .glb) as a scene of its own: that one import, the [render]
    /// defaults, no environment, medium or [raster] settings, the file's camera.
    pub fn from_gltf(path: &Path) -> Result<SceneDesc, SceneError> {
        let import = ImportDesc::whole_file(path)?;
        let file_error = |_: &ImportDesc, e: String| SceneError::File {
            file: path.display().to_string(),
            message: e,
        };
        let imports = vec![import];
        let (camera, camera_aspect) = import_camera(&imports, file_error)?;
        Ok(SceneDesc {
            render: RenderDesc::default(),
            camera,
            camera_aspect,
            environment: DVec3::ZERO,
            materials: Vec::new(),
            objects: Vec::new(),
            lights: imports[0].data.lights.clone(),
            medium: None,
            raster: RasterDesc::default(),
            file: path.to_path_buf(),
            dir: path.parent().map(Path::to_path_buf).unwrap_or_default(),
            hash: imports[0].data.hash.clone(),
            lines: vec![0],
            imports,
        })
    }

    /// Whether a path names a glTF file (by its extension).
    pub fn is_gltf_path(path: &Path) -> bool {
        path.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"))
    }

    /// The line of a byte offset of the scene text.
    pub fn line_of(&self, offset: usize) -> usize {
        self.lines.partition_point(|&s| s <= offset)
    }

    /// An error at a byte offset of the scene text.
    pub fn error_at(&self, offset: usize, message: impl Into<String>) -> SceneError {
        SceneError::At {
            file: self.file.display().to_string(),
            line: self.line_of(offset),
            message: message.into(),
        }
    }
}

/// The camera of a scene without [camera]: the first import that chooses one by name or
/// index, else the first import's first camera; none placed anywhere is an error.
fn import_camera(
    imports: &[ImportDesc],
    error: impl Fn(&ImportDesc, String) -> SceneError,
) -> Result<(CameraDesc, Option<f64>), SceneError> {
    let asked = imports
        .iter()
        .find(|i| i.camera != CameraChoice::First)
        .into_iter()
        .chain(imports.iter());
    for imp in asked {
        if let Some(c) = imp.chosen_camera().map_err(|e| error(imp, e))? {
            let desc = c
                .desc
                .clone()
                .expect("chosen_camera refuses orthographic cameras");
            return Ok((desc, c.aspect_ratio));
        }
    }
    Err(error(
        &imports[0],
        "no camera: the glTF file places none (no node with a `camera`) and the scene has no \
         [camera]; add a camera to the file, or import it from a TOML scene with a [camera] table"
            .into(),
    ))
}

fn line_starts(text: &str) -> Vec<usize> {
    let mut starts = vec![0];
    starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
    starts
}
