//! From a finished render to files: OUT.exr (linear, every channel of the contract, the
//! header saying how it was made) and OUT.png (display encoded with the scene's gamma).
//! Both are written to temporary files first and renamed, so that no reader ever sees a
//! truncated file; if the second write fails, the first is removed again.

use std::path::{Path, PathBuf};

use crate::image::png::Encoding;
use crate::image::{RenderImage, RenderMeta, exr, png};
use crate::render::RenderResult;
use crate::scene::Scene;
use crate::scene::desc::{GammaDesc, IntegratorKind};

/// The EXR and PNG paths of an output name: `OUT`, `OUT.exr` or `OUT.png` all give
/// (OUT.exr, OUT.png).
pub fn output_paths(out: &Path) -> (PathBuf, PathBuf) {
    let base = match out
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
    {
        Some(e) if e == "exr" || e == "png" => out.with_extension(""),
        _ => out.to_path_buf(),
    };
    let mut exr = base.clone().into_os_string();
    exr.push(".exr");
    let mut png = base.into_os_string();
    png.push(".png");
    (PathBuf::from(exr), PathBuf::from(png))
}

/// The PNG encoding of a scene's `gamma`.
pub fn encoding(scene: &Scene) -> Encoding {
    match scene.raster.gamma {
        GammaDesc::Power(g) => Encoding::Gamma(g as f32),
        GammaDesc::Srgb => Encoding::Srgb,
    }
}

/// The integrator's name as the EXR header records it.
pub fn integrator_name(scene: &Scene) -> &'static str {
    match scene.render.integrator {
        IntegratorKind::Path => "path",
        IntegratorKind::Raster => "raster",
    }
}

/// The in-memory EXR of a render.
pub fn to_image(scene: &Scene, r: &RenderResult, sample_start: u64) -> RenderImage {
    let mut meta = RenderMeta {
        version: env!("CARGO_PKG_VERSION").to_string(),
        scene_hash: scene.hash.clone(),
        integrator: integrator_name(scene).to_string(),
        seed: scene.render.seed,
        sample_start,
        sample_end: sample_start + r.stats.spp_done,
        spp: u64::from(scene.render.spp),
        render_seconds: r.stats.seconds,
        nonfinite_samples: r.stats.nonfinite_samples,
        ..Default::default()
    };
    meta.extra
        .insert("verity.width".into(), scene.render.width.to_string());
    meta.extra
        .insert("verity.height".into(), scene.render.height.to_string());
    meta.extra.insert(
        "verity.max_depth".into(),
        scene.render.max_depth.to_string(),
    );
    meta.extra
        .insert("verity.rays".into(), r.stats.rays().to_string());
    meta.extra.insert(
        "verity.settings".into(),
        crate::render::settings_fingerprint(scene),
    );
    // The PNG encoding, so that `verity merge` writes the merged PNG the same way.
    meta.extra.insert(
        crate::merge::EXTRA_GAMMA.into(),
        match scene.raster.gamma {
            GammaDesc::Power(g) => g.to_string(),
            GammaDesc::Srgb => "srgb".to_string(),
        },
    );
    RenderImage {
        width: r.film.width,
        height: r.film.height,
        color: r.film.color(),
        variance: Some(r.film.variance()),
        sample_count: Some(r.film.sample_count()),
        albedo: Some(r.aovs.albedo.clone()),
        normal: Some(r.aovs.normal.clone()),
        depth: Some(r.aovs.depth.clone()),
        meta,
    }
}

/// Writes OUT.exr and OUT.png; on failure neither is left behind.
pub fn write_outputs(
    image: &RenderImage,
    encoding: Encoding,
    out: &Path,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let (exr_path, png_path) = output_paths(out);
    exr::write_exr(&exr_path, image)?;
    if let Err(e) = png::write_png(&png_path, image.width, image.height, &image.color, encoding) {
        let _ = std::fs::remove_file(&exr_path);
        return Err(e.into());
    }
    Ok((exr_path, png_path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_names_accept_either_extension() {
        for o in ["out", "out.exr", "out.png", "out.EXR"] {
            let (e, p) = output_paths(Path::new(o));
            assert_eq!(
                (e.to_str().unwrap(), p.to_str().unwrap()),
                ("out.exr", "out.png"),
                "{o}"
            );
        }
        let (e, _) = output_paths(Path::new("dir/a.b"));
        assert_eq!(e, PathBuf::from("dir/a.b.exr"));
    }
}
