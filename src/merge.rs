//! Shards: renders of disjoint sample ranges of one scene, combined exactly.
//!
//! `verity render --samples START..END` renders only those sample indices of every pixel;
//! since every random number is a function of (seed, pixel, sample index, dimension), the
//! shards of a render are exactly the parts of the single-machine render. `verity merge`
//! reads their EXRs and combines each pixel's statistics with Chan's pairwise update:
//!
//! | from the EXR | per pixel |
//! |---|---|
//! | `SampleCount` | n |
//! | `R`, `G`, `B` | mean |
//! | `Variance.R/G/B` | the variance of the mean, M2 / (n (n - 1)): so M2 = Variance * n * (n - 1) |
//!
//! n = na + nb, mean = ma + (mb - ma) nb / n, M2 = M2a + M2b + (mb - ma)^2 na nb / n,
//! in f64; the result is stored in f32 like a render's, so a merge equals the render of
//! the union of the ranges to within f32 rounding of the inputs.
//!
//! Shards merge only when they are shards of one render. The header attributes compared:
//!
//! | attribute | must be |
//! |---|---|
//! | `verity.scene_hash` | equal (the same scene file) |
//! | width x height | equal |
//! | `verity.integrator` | equal |
//! | `verity.extra.verity.settings` | equal (size, spp, seed, max_depth, estimators, raster keys) |
//! | `verity.extra.verity.gamma` | equal (the PNG encoding) |
//! | sample ranges | pairwise disjoint |
//!
//! A merged file records the union of the ranges: `sample_start`/`sample_end` are its
//! ends, and when the union has gaps `verity.extra.verity.sample_ranges` lists its parts
//! (`0..32,48..64`), so that a later merge still sees exactly which samples it holds.
//! AOVs (albedo, normal, depth: the pixel-centre ray's first hit) are the same in every
//! shard and are taken from the first file.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use crate::film::{Film, PixelStats};
use crate::image::png::Encoding;
use crate::image::{ImageError, RenderImage, exr};

/// The `extra` key of the settings fingerprint ([`crate::render::settings_fingerprint`]).
pub const EXTRA_SETTINGS: &str = "verity.settings";
/// The `extra` key of the PNG encoding ("2.2", "srgb", ...).
pub const EXTRA_GAMMA: &str = "verity.gamma";
/// The `extra` key listing the sample ranges of a merge whose union has gaps.
pub const EXTRA_SAMPLE_RANGES: &str = "verity.sample_ranges";
/// The `extra` key of the number of shards a merged file was made from.
pub const EXTRA_SHARDS: &str = "verity.shards";
/// The `extra` key of the ray count.
pub const EXTRA_RAYS: &str = "verity.rays";

/// Why shards cannot be merged; every message names the files.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    /// A file could not be read (the message names it).
    #[error("{0}")]
    Read(ImageError),
    /// Fewer than two files.
    #[error("merge needs at least two EXR files, got {0}")]
    TooFew(usize),
    /// A file lacks what a merge needs (SampleCount, Variance, a sample range).
    #[error("{}: {message}", path.display())]
    NotAShard {
        /// The file.
        path: PathBuf,
        /// What is missing.
        message: String,
    },
    /// Two files are not shards of the same render.
    #[error("{} and {} are not shards of one render: {}", a.display(), b.display(), differences.join("; "))]
    Mismatch {
        /// The first file (the reference).
        a: PathBuf,
        /// The file that differs.
        b: PathBuf,
        /// Each difference, named: "scene hash 0123 vs 4567".
        differences: Vec<String>,
    },
    /// Two files hold some of the same samples.
    #[error("{} (samples {}) and {} (samples {}) overlap in samples {}..{}: each sample may be merged once", a.display(), ranges_text(a_ranges), b.display(), ranges_text(b_ranges), overlap.start, overlap.end)]
    Overlap {
        /// One file.
        a: PathBuf,
        /// Its ranges.
        a_ranges: Vec<Range<u64>>,
        /// The other.
        b: PathBuf,
        /// Its ranges.
        b_ranges: Vec<Range<u64>>,
        /// The first overlap found.
        overlap: Range<u64>,
    },
}

impl From<ImageError> for MergeError {
    fn from(e: ImageError) -> Self {
        MergeError::Read(e)
    }
}

/// "0..32,48..64".
pub fn ranges_text(ranges: &[Range<u64>]) -> String {
    ranges
        .iter()
        .map(|r| format!("{}..{}", r.start, r.end))
        .collect::<Vec<_>>()
        .join(",")
}

/// Parses "START..END" (START < END) as a sample range.
pub fn parse_range(s: &str) -> Result<Range<u64>, String> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| format!("`{s}` is not a sample range START..END (e.g. 0..32)"))?;
    let number = |t: &str| {
        t.trim()
            .parse::<u64>()
            .map_err(|_| format!("`{t}` in `{s}` is not a sample index (a whole number >= 0)"))
    };
    let (start, end) = (number(a)?, number(b)?);
    if start >= end {
        return Err(format!(
            "sample range `{s}` is empty: START must be below END (END is exclusive)"
        ));
    }
    Ok(start..end)
}

/// The sample ranges a render holds: its `verity.sample_ranges` list, else
/// `sample_start..sample_end`. Empty ranges are dropped.
pub fn sample_ranges(image: &RenderImage) -> Result<Vec<Range<u64>>, String> {
    let m = &image.meta;
    let mut ranges = match m.extra.get(EXTRA_SAMPLE_RANGES) {
        Some(list) => list
            .split(',')
            .map(parse_range)
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| format!("attribute {EXTRA_SAMPLE_RANGES}: {e}"))?,
        None => std::iter::once(m.sample_start..m.sample_end).collect(),
    };
    ranges.retain(|r| r.start < r.end);
    ranges.sort_by_key(|r| r.start);
    Ok(ranges)
}

/// Sorted, disjoint ranges with touching ones joined.
fn coalesce(mut ranges: Vec<Range<u64>>) -> Vec<Range<u64>> {
    ranges.sort_by_key(|r| r.start);
    let mut out: Vec<Range<u64>> = Vec::new();
    for r in ranges {
        match out.last_mut() {
            Some(last) if r.start <= last.end => last.end = last.end.max(r.end),
            _ => out.push(r),
        }
    }
    out
}

/// The first overlap of two sorted range lists.
fn overlap(a: &[Range<u64>], b: &[Range<u64>]) -> Option<Range<u64>> {
    for x in a {
        for y in b {
            let (s, e) = (x.start.max(y.start), x.end.min(y.end));
            if s < e {
                return Some(s..e);
            }
        }
    }
    None
}

/// The PNG encoding a render recorded (`verity.gamma`), or None when it recorded none.
pub fn recorded_encoding(image: &RenderImage) -> Option<Encoding> {
    let g = image.meta.extra.get(EXTRA_GAMMA)?;
    match g.trim() {
        "srgb" => Some(Encoding::Srgb),
        "linear" => Some(Encoding::Linear),
        other => other
            .parse::<f32>()
            .ok()
            .filter(|g| *g > 0.0 && g.is_finite())
            .map(Encoding::Gamma),
    }
}

/// The per-pixel statistics of a render: n from SampleCount, the mean, and
/// M2 = Variance * n * (n - 1).
fn pixel_stats(path: &Path, image: &RenderImage) -> Result<Vec<PixelStats>, MergeError> {
    let not = |message: &str| MergeError::NotAShard {
        path: path.to_path_buf(),
        message: message.to_string(),
    };
    let count = image
        .sample_count
        .as_ref()
        .ok_or_else(|| not("no SampleCount channel: not a verity render, cannot merge"))?;
    let variance = image
        .variance
        .as_ref()
        .ok_or_else(|| not("no Variance.R/G/B channels: not a verity render, cannot merge"))?;
    let mut out = Vec::with_capacity(count.len());
    for ((&c, mean), var) in count.iter().zip(&image.color).zip(variance) {
        if !(c >= 0.0 && c.fract() == 0.0 && c.is_finite()) {
            return Err(not(&format!(
                "SampleCount {c} is not a whole number of samples"
            )));
        }
        let n = c as u64;
        let k = if n < 2 { 0.0 } else { (n * (n - 1)) as f64 };
        let mean = mean.map(f64::from);
        let var = var.map(f64::from);
        if n > 0 && !(mean.iter().chain(&var).all(|v| v.is_finite())) {
            return Err(not(&format!(
                "a pixel with {n} samples has a non-finite mean or variance"
            )));
        }
        out.push(PixelStats {
            n,
            mean: if n == 0 { [0.0; 3] } else { mean },
            m2: var.map(|v| v * k),
        });
    }
    Ok(out)
}

/// The differences between two renders that keep them from being shards of one render.
fn differences(a: &RenderImage, b: &RenderImage) -> Vec<String> {
    let mut d = Vec::new();
    let (ma, mb) = (&a.meta, &b.meta);
    if ma.scene_hash != mb.scene_hash {
        d.push(format!(
            "scene (scene_hash {} vs {}): they render different scene files",
            show(&ma.scene_hash),
            show(&mb.scene_hash)
        ));
    }
    if (a.width, a.height) != (b.width, b.height) {
        d.push(format!(
            "size ({}x{} vs {}x{})",
            a.width, a.height, b.width, b.height
        ));
    }
    if ma.integrator != mb.integrator {
        d.push(format!(
            "integrator ({} vs {})",
            show(&ma.integrator),
            show(&mb.integrator)
        ));
    }
    let setting = |m: &crate::image::RenderMeta, k: &str| m.extra.get(k).cloned();
    let (sa, sb) = (setting(ma, EXTRA_SETTINGS), setting(mb, EXTRA_SETTINGS));
    if sa != sb {
        d.push(format!(
            "settings ({}): `{}` vs `{}`",
            setting_diff(sa.as_deref(), sb.as_deref()),
            sa.as_deref().unwrap_or("none recorded"),
            sb.as_deref().unwrap_or("none recorded")
        ));
    }
    let (ga, gb) = (setting(ma, EXTRA_GAMMA), setting(mb, EXTRA_GAMMA));
    if ga.is_some() && gb.is_some() && ga != gb {
        d.push(format!(
            "PNG gamma ({} vs {})",
            ga.unwrap_or_default(),
            gb.unwrap_or_default()
        ));
    }
    d
}

fn show(s: &str) -> &str {
    if s.is_empty() { "none recorded" } else { s }
}

/// The `key=value` words of two fingerprints that differ: "seed=1 vs seed=2".
fn setting_diff(a: Option<&str>, b: Option<&str>) -> String {
    let words = |s: Option<&str>| -> BTreeMap<String, String> {
        s.unwrap_or_default()
            .split(' ')
            .filter(|w| !w.is_empty())
            .enumerate()
            .map(|(i, w)| match w.split_once('=') {
                Some((k, v)) => (k.to_string(), v.to_string()),
                None => (format!("#{i}"), w.to_string()),
            })
            .collect()
    };
    let (wa, wb) = (words(a), words(b));
    let mut out = String::new();
    for k in wa.keys().chain(wb.keys().filter(|k| !wa.contains_key(*k))) {
        let (x, y) = (wa.get(k), wb.get(k));
        if x != y {
            if !out.is_empty() {
                out.push_str(", ");
            }
            let _ = write!(
                out,
                "{k} {} vs {}",
                x.map_or("-", String::as_str),
                y.map_or("-", String::as_str)
            );
        }
    }
    if out.is_empty() { "differ".into() } else { out }
}

/// Merges renders read from files (see [`merge_images`]).
pub fn merge_files(paths: &[PathBuf]) -> Result<RenderImage, MergeError> {
    let images = paths
        .iter()
        .map(|p| Ok((p.clone(), exr::read_exr(p)?)))
        .collect::<Result<Vec<_>, MergeError>>()?;
    merge_images(&images)
}

/// Merges shards of one render: checks that they are (same scene, size, integrator,
/// settings, PNG gamma; disjoint sample ranges) and combines every pixel exactly.
pub fn merge_images(shards: &[(PathBuf, RenderImage)]) -> Result<RenderImage, MergeError> {
    if shards.len() < 2 {
        return Err(MergeError::TooFew(shards.len()));
    }
    let (first_path, first) = &shards[0];

    // Same render, disjoint samples.
    let mut ranges = Vec::with_capacity(shards.len());
    for (path, image) in shards {
        let r = sample_ranges(image).map_err(|message| MergeError::NotAShard {
            path: path.clone(),
            message,
        })?;
        ranges.push(r);
        let d = differences(first, image);
        if !d.is_empty() {
            return Err(MergeError::Mismatch {
                a: first_path.clone(),
                b: path.clone(),
                differences: d,
            });
        }
    }
    for i in 0..shards.len() {
        for j in i + 1..shards.len() {
            if let Some(o) = overlap(&ranges[i], &ranges[j]) {
                return Err(MergeError::Overlap {
                    a: shards[i].0.clone(),
                    a_ranges: ranges[i].clone(),
                    b: shards[j].0.clone(),
                    b_ranges: ranges[j].clone(),
                    overlap: o,
                });
            }
        }
    }

    // Chan's update, pixel by pixel, in the files' order.
    let mut pixels = pixel_stats(first_path, first)?;
    for (path, image) in &shards[1..] {
        let other = pixel_stats(path, image)?;
        for (p, o) in pixels.iter_mut().zip(&other) {
            *p = p.merge(o);
        }
    }
    let film = Film {
        width: first.width,
        height: first.height,
        pixels,
    };

    // The header: the union of the ranges, summed costs.
    let union = coalesce(ranges.concat());
    let mut meta = first.meta.clone();
    meta.sample_start = union.first().map_or(0, |r| r.start);
    meta.sample_end = union.last().map_or(0, |r| r.end);
    meta.render_seconds = shards.iter().map(|s| s.1.meta.render_seconds).sum();
    meta.nonfinite_samples = shards.iter().map(|s| s.1.meta.nonfinite_samples).sum();
    if union.len() > 1 {
        meta.extra
            .insert(EXTRA_SAMPLE_RANGES.into(), ranges_text(&union));
    } else {
        meta.extra.remove(EXTRA_SAMPLE_RANGES);
    }
    let shard_count: u64 = shards
        .iter()
        .map(|s| {
            s.1.meta
                .extra
                .get(EXTRA_SHARDS)
                .and_then(|v| v.parse().ok())
                .unwrap_or(1)
        })
        .sum();
    meta.extra
        .insert(EXTRA_SHARDS.into(), shard_count.to_string());
    let rays: Option<u64> = shards
        .iter()
        .map(|s| {
            s.1.meta
                .extra
                .get(EXTRA_RAYS)
                .and_then(|v| v.parse::<u64>().ok())
        })
        .sum();
    match rays {
        Some(r) => meta.extra.insert(EXTRA_RAYS.into(), r.to_string()),
        None => meta.extra.remove(EXTRA_RAYS),
    };

    Ok(RenderImage {
        width: film.width,
        height: film.height,
        color: film.color(),
        variance: Some(film.variance()),
        sample_count: Some(film.sample_count()),
        albedo: first.albedo.clone(),
        normal: first.normal.clone(),
        depth: first.depth.clone(),
        meta,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::RenderMeta;

    /// A shard of a 3x2 "render" whose pixel i takes the values f(i, s) for samples s in
    /// `range`, through the same Film a render uses.
    fn shard(range: Range<u64>, f: impl Fn(usize, u64) -> [f64; 3]) -> RenderImage {
        let mut film = Film::new(3, 2);
        for (i, p) in film.pixels.iter_mut().enumerate() {
            for s in range.clone() {
                p.add(f(i, s));
            }
        }
        let mut meta = RenderMeta {
            scene_hash: "00ff".into(),
            integrator: "path".into(),
            sample_start: range.start,
            sample_end: range.end,
            spp: 64,
            render_seconds: 1.5,
            ..Default::default()
        };
        meta.extra
            .insert(EXTRA_SETTINGS.into(), "3x2 spp=64 seed=0".into());
        meta.extra.insert(EXTRA_GAMMA.into(), "2.2".into());
        meta.extra.insert(EXTRA_RAYS.into(), "100".into());
        RenderImage {
            width: 3,
            height: 2,
            color: film.color(),
            variance: Some(film.variance()),
            sample_count: Some(film.sample_count()),
            albedo: Some(vec![[0.5; 3]; 6]),
            normal: Some(vec![[0.0, 1.0, 0.0]; 6]),
            depth: Some(vec![2.0; 6]),
            meta,
        }
    }

    /// Deterministic, varied sample values around an offset (a mean far from 0 tests the
    /// cancellation in M2).
    fn value(i: usize, s: u64) -> [f64; 3] {
        let h = crate::math::rng::mix64(s * 7 + i as u64) >> 11;
        let u = h as f64 / (1u64 << 53) as f64;
        [u, 3.0 + 0.01 * u, 1e3 * u * u]
    }

    fn named(images: Vec<RenderImage>) -> Vec<(PathBuf, RenderImage)> {
        images
            .into_iter()
            .enumerate()
            .map(|(i, im)| (PathBuf::from(format!("s{i}.exr")), im))
            .collect()
    }

    #[test]
    fn three_shards_merge_to_the_whole_within_f32_rounding() {
        let whole = shard(0..64, value);
        let parts = named(vec![
            shard(40..64, value),
            shard(0..17, value),
            shard(17..40, value),
        ]);
        let m = merge_images(&parts).unwrap();
        assert_eq!(m.sample_count, whole.sample_count);
        assert_eq!((m.meta.sample_start, m.meta.sample_end), (0, 64));
        assert!(!m.meta.extra.contains_key(EXTRA_SAMPLE_RANGES));
        assert_eq!(m.meta.extra[EXTRA_SHARDS], "3");
        assert_eq!(m.meta.extra[EXTRA_RAYS], "300");
        assert_eq!(m.meta.render_seconds, 4.5);
        let eps = f64::from(f32::EPSILON);
        for i in 0..6 {
            for c in 0..3 {
                let (a, b) = (f64::from(m.color[i][c]), f64::from(whole.color[i][c]));
                // Inputs rounded to f32 (relative eps/2 each), the output once more.
                assert!((a - b).abs() <= 2.0 * eps * b.abs(), "mean {a} vs {b}");
                let va = f64::from(m.variance.as_ref().unwrap()[i][c]);
                let vb = f64::from(whole.variance.as_ref().unwrap()[i][c]);
                // M2's cross term (mb - ma)^2 na nb / n carries the means' rounding.
                let tol = 4.0 * eps * vb + 4.0 * eps * b.abs() * vb.sqrt();
                assert!((va - vb).abs() <= tol, "variance {va} vs {vb} (tol {tol})");
            }
        }
    }

    #[test]
    fn a_gap_is_recorded_and_closes_in_a_later_merge() {
        let m = merge_images(&named(vec![shard(0..8, value), shard(16..24, value)])).unwrap();
        assert_eq!(m.meta.extra[EXTRA_SAMPLE_RANGES], "0..8,16..24");
        assert_eq!(sample_ranges(&m).unwrap(), vec![0..8, 16..24]);
        // The gap's samples can be merged in later; the gap's neighbours cannot.
        let err = merge_images(&named(vec![m.clone(), shard(4..12, value)])).unwrap_err();
        assert!(err.to_string().contains("overlap in samples 4..8"), "{err}");
        let full = merge_images(&named(vec![m, shard(8..16, value)])).unwrap();
        assert!(!full.meta.extra.contains_key(EXTRA_SAMPLE_RANGES));
        assert_eq!((full.meta.sample_start, full.meta.sample_end), (0, 24));
        assert_eq!(full.meta.extra[EXTRA_SHARDS], "3");
    }

    #[test]
    fn refuses_what_is_not_one_render_naming_the_difference_and_the_files() {
        let a = shard(0..8, value);
        let case = |edit: &dyn Fn(&mut RenderImage), want: &[&str]| {
            let mut b = shard(8..16, value);
            edit(&mut b);
            let err = merge_images(&named(vec![a.clone(), b]))
                .unwrap_err()
                .to_string();
            for w in want.iter().chain(&["s0.exr", "s1.exr"]) {
                assert!(err.contains(w), "`{w}` not in: {err}");
            }
        };
        case(
            &|b| b.meta.scene_hash = "1234".into(),
            &["scene", "00ff", "1234"],
        );
        case(
            &|b| b.meta.integrator = "raster".into(),
            &["integrator", "raster"],
        );
        case(
            &|b| {
                b.meta
                    .extra
                    .insert(EXTRA_SETTINGS.into(), "3x2 spp=64 seed=7".into());
            },
            &["settings", "seed 0 vs 7"],
        );
        case(
            &|b| {
                b.meta.extra.insert(EXTRA_GAMMA.into(), "srgb".into());
            },
            &["gamma", "srgb"],
        );
        case(
            &|b| {
                b.width = 2;
                b.height = 3;
            },
            &["size", "3x2 vs 2x3"],
        );
        case(
            &|b| {
                b.meta.sample_start = 4;
            },
            &["overlap", "4..8", "0..8", "4..16"],
        );
        let mut b = shard(8..16, value);
        b.sample_count = None;
        let err = merge_images(&named(vec![a.clone(), b]))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("s1.exr") && err.contains("SampleCount"),
            "{err}"
        );
        assert!(matches!(
            merge_images(&named(vec![a.clone()])),
            Err(MergeError::TooFew(1))
        ));
    }

    #[test]
    fn ranges_parse_and_refuse_nonsense() {
        assert_eq!(parse_range("0..32"), Ok(0..32));
        assert_eq!(parse_range(" 5 .. 6"), Ok(5..6));
        for bad in ["", "5", "3..3", "4..2", "-1..3", "a..b", "0..1..2"] {
            assert!(parse_range(bad).is_err(), "{bad}");
        }
        assert_eq!(coalesce(vec![4..6, 0..2, 2..3]), vec![0..3, 4..6]);
    }
}
