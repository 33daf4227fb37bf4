//! OpenEXR output and input of a [`RenderImage`].
//!
//! [`write_exr`] writes one layer of 32-bit float channels, ZIP-compressed
//! (lossless) scan lines, atomically (temporary file + rename). Only the
//! channels whose buffer is present are written:
//!
//! | channels                             | `RenderImage` field |
//! |--------------------------------------|---------------------|
//! | `R`, `G`, `B`                        | `color`             |
//! | `Variance.R`, `Variance.G`, `Variance.B` | `variance`      |
//! | `SampleCount`                        | `sample_count`      |
//! | `Albedo.R`, `Albedo.G`, `Albedo.B`   | `albedo`            |
//! | `Ns.X`, `Ns.Y`, `Ns.Z`               | `normal`            |
//! | `Z`                                  | `depth`             |
//!
//! [`RenderMeta`] travels as header attributes of type `string` (text), so that
//! 64-bit integers survive (EXR has no 64-bit integer attribute) and the file
//! reads well in `exrheader`:
//!
//! | attribute                  | field               | text form                       |
//! |----------------------------|---------------------|---------------------------------|
//! | `verity.version`           | `version`           | as is                           |
//! | `verity.scene_hash`        | `scene_hash`        | as is                           |
//! | `verity.integrator`        | `integrator`        | as is                           |
//! | `verity.seed`              | `seed`              | decimal u64                     |
//! | `verity.sample_start`      | `sample_start`      | decimal u64                     |
//! | `verity.sample_end`        | `sample_end`        | decimal u64                     |
//! | `verity.spp`               | `spp`               | decimal u64                     |
//! | `verity.render_seconds`    | `render_seconds`    | shortest round-trip f64 (`{}`)  |
//! | `verity.nonfinite_samples` | `nonfinite_samples` | decimal u64                     |
//! | `verity.extra.KEY`         | `extra[KEY]`        | as is                           |
//!
//! Text is stored as UTF-8 bytes; on reading, bytes that are not UTF-8 are
//! taken as Latin-1. Attribute names are limited by OpenEXR to 255 bytes, so
//! an `extra` key may be at most 242 bytes.
//!
//! [`read_exr`] reads any flat EXR: the first layer that has `R`, `G`, `B`
//! (alpha is ignored), or else the first layer with `Y`, read as grey. Half,
//! float and uint channels are all converted to f32. The optional channels and
//! the `verity.*` attributes are read when present; a missing attribute leaves
//! the field at its default, a malformed one is an error.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use ::exr::prelude::{
    AnyChannel, AnyChannels, AttributeValue, Encoding, FlatSamples, Image, Layer, LayerAttributes,
    ReadChannels, ReadLayers, SmallVec, Text, Vec2, WritableImage, read,
};

use super::{ImageError, RenderImage, RenderMeta, write_atomic};

/// Attribute name of [`RenderMeta::version`].
pub const ATTR_VERSION: &str = "verity.version";
/// Attribute name of [`RenderMeta::scene_hash`].
pub const ATTR_SCENE_HASH: &str = "verity.scene_hash";
/// Attribute name of [`RenderMeta::integrator`].
pub const ATTR_INTEGRATOR: &str = "verity.integrator";
/// Attribute name of [`RenderMeta::seed`].
pub const ATTR_SEED: &str = "verity.seed";
/// Attribute name of [`RenderMeta::sample_start`].
pub const ATTR_SAMPLE_START: &str = "verity.sample_start";
/// Attribute name of [`RenderMeta::sample_end`].
pub const ATTR_SAMPLE_END: &str = "verity.sample_end";
/// Attribute name of [`RenderMeta::spp`].
pub const ATTR_SPP: &str = "verity.spp";
/// Attribute name of [`RenderMeta::render_seconds`].
pub const ATTR_RENDER_SECONDS: &str = "verity.render_seconds";
/// Attribute name of [`RenderMeta::nonfinite_samples`].
pub const ATTR_NONFINITE_SAMPLES: &str = "verity.nonfinite_samples";
/// Prefix of the attribute names of [`RenderMeta::extra`] (followed by the key).
pub const ATTR_EXTRA_PREFIX: &str = "verity.extra.";

/// Longest attribute name OpenEXR allows, in bytes.
const MAX_ATTRIBUTE_NAME: usize = 255;

/// Writes `image` to `path` as a single-layer, 32-bit float EXR with
/// verity's metadata, atomically.
pub fn write_exr(path: impl AsRef<Path>, image: &RenderImage) -> Result<(), ImageError> {
    let path = path.as_ref();
    image
        .check_sizes()
        .map_err(|message| ImageError::invalid(path, message))?;

    // Channels: one f32 buffer per channel, planar.
    let mut channels: Vec<AnyChannel<FlatSamples>> = Vec::new();
    push_rgb(&mut channels, ["R", "G", "B"], &image.color);
    if let Some(variance) = &image.variance {
        push_rgb(
            &mut channels,
            ["Variance.R", "Variance.G", "Variance.B"],
            variance,
        );
    }
    if let Some(count) = &image.sample_count {
        channels.push(AnyChannel::new(
            "SampleCount",
            FlatSamples::F32(count.clone()),
        ));
    }
    if let Some(albedo) = &image.albedo {
        push_rgb(&mut channels, ["Albedo.R", "Albedo.G", "Albedo.B"], albedo);
    }
    if let Some(normal) = &image.normal {
        push_rgb(&mut channels, ["Ns.X", "Ns.Y", "Ns.Z"], normal);
    }
    if let Some(depth) = &image.depth {
        channels.push(AnyChannel::new("Z", FlatSamples::F32(depth.clone())));
    }

    // Metadata as text attributes.
    let mut attributes = LayerAttributes::default();
    for (name, value) in meta_attributes(&image.meta) {
        if name.is_empty() || name.len() > MAX_ATTRIBUTE_NAME || name.contains('\0') {
            return Err(ImageError::invalid(
                path,
                format!(
                    "metadata attribute name `{name}` must be 1 to {MAX_ATTRIBUTE_NAME} bytes \
                     without NUL (shorten the extra key)"
                ),
            ));
        }
        attributes
            .other
            .insert(text(&name), AttributeValue::Text(text(&value)));
    }

    let layer = Layer::new(
        Vec2(image.width, image.height),
        attributes,
        Encoding::SMALL_LOSSLESS,
        AnyChannels::sort(SmallVec::from_vec(channels)),
    );
    let exr_image = Image::from_layer(layer);
    write_atomic(path, |writer| {
        exr_image
            .write()
            .to_buffered(writer)
            .map_err(|e| ImageError::Exr {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
    })
}

/// Reads an EXR: colour from the first layer with `R`, `G`, `B` (or `Y` as
/// grey), verity's AOV channels and metadata when present.
pub fn read_exr(path: impl AsRef<Path>) -> Result<RenderImage, ImageError> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|e| ImageError::io(path, e))?;
    let exr_image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .all_layers()
        .all_attributes()
        .from_buffered(BufReader::new(file))
        .map_err(|e| ImageError::Exr {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;

    // The first layer with colour, else the first with luminance.
    let layers = &exr_image.layer_data;
    let layer = layers
        .iter()
        .find(|layer| ["R", "G", "B"].iter().all(|c| find(layer, c).is_some()))
        .or_else(|| layers.iter().find(|layer| find(layer, "Y").is_some()))
        .ok_or_else(|| {
            let names: Vec<String> = layers
                .iter()
                .flat_map(|layer| layer.channel_data.list.iter())
                .map(|channel| channel.name.to_string())
                .collect();
            ImageError::format(
                path,
                format!(
                    "no layer has R, G, B or Y channels (channels found: {})",
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            )
        })?;

    let (width, height) = (layer.size.width(), layer.size.height());
    let n = width * height;
    let channel = |name: &str| -> Result<Option<Vec<f32>>, ImageError> {
        let Some(channel) = find(layer, name) else {
            return Ok(None);
        };
        if channel.sampling != Vec2(1, 1) {
            return Err(ImageError::format(
                path,
                format!("channel {name} is subsampled, which verity does not read"),
            ));
        }
        let values: Vec<f32> = channel.sample_data.values_as_f32().collect();
        if values.len() != n {
            return Err(ImageError::format(
                path,
                format!(
                    "channel {name} has {} samples, expected {n} ({width}x{height})",
                    values.len()
                ),
            ));
        }
        Ok(Some(values))
    };
    let rgb = |names: [&str; 3]| -> Result<Option<Vec<[f32; 3]>>, ImageError> {
        let (Some(r), Some(g), Some(b)) =
            (channel(names[0])?, channel(names[1])?, channel(names[2])?)
        else {
            return Ok(None);
        };
        Ok(Some((0..n).map(|i| [r[i], g[i], b[i]]).collect()))
    };

    let color = match rgb(["R", "G", "B"])? {
        Some(color) => color,
        None => {
            let y = channel("Y")?.expect("layer was chosen for its Y channel");
            y.into_iter().map(|v| [v, v, v]).collect()
        }
    };

    // Metadata: the layer's attributes, then the image's (shared) ones.
    let mut texts: BTreeMap<String, String> = BTreeMap::new();
    for (name, value) in exr_image
        .attributes
        .other
        .iter()
        .chain(layer.attributes.other.iter())
    {
        if let AttributeValue::Text(value) = value {
            texts.insert(text_to_string(name), text_to_string(value));
        }
    }

    Ok(RenderImage {
        width,
        height,
        color,
        variance: rgb(["Variance.R", "Variance.G", "Variance.B"])?,
        sample_count: channel("SampleCount")?,
        albedo: rgb(["Albedo.R", "Albedo.G", "Albedo.B"])?,
        normal: rgb(["Ns.X", "Ns.Y", "Ns.Z"])?,
        depth: channel("Z")?,
        meta: parse_meta(path, &texts)?,
    })
}

/// Appends three channels named `names` holding the components of `values`.
fn push_rgb(channels: &mut Vec<AnyChannel<FlatSamples>>, names: [&str; 3], values: &[[f32; 3]]) {
    for (k, name) in names.into_iter().enumerate() {
        let plane: Vec<f32> = values.iter().map(|v| v[k]).collect();
        channels.push(AnyChannel::new(name, FlatSamples::F32(plane)));
    }
}

/// The channel called `name` in `layer`, also accepting `LAYER.name` when the
/// layer is named (multi-part files may prefix their channels).
fn find<'a>(
    layer: &'a Layer<AnyChannels<FlatSamples>>,
    name: &str,
) -> Option<&'a AnyChannel<FlatSamples>> {
    let prefixed = layer
        .attributes
        .layer_name
        .as_ref()
        .map(|layer_name| format!("{}.{name}", text_to_string(layer_name)));
    let list = &layer.channel_data.list;
    list.iter()
        .find(|c| c.name.as_slice() == name.as_bytes())
        .or_else(|| {
            let prefixed = prefixed.as_ref()?;
            list.iter()
                .find(|c| c.name.as_slice() == prefixed.as_bytes())
        })
}

/// EXR text holding the UTF-8 bytes of `s`.
fn text(s: &str) -> Text {
    Text::from_slice_unchecked(s.as_bytes())
}

/// Decodes EXR text as UTF-8, falling back to Latin-1.
fn text_to_string(text: &Text) -> String {
    let bytes = text.as_slice();
    match std::str::from_utf8(bytes) {
        Ok(s) => s.to_string(),
        Err(_) => bytes.iter().map(|&b| char::from(b)).collect(),
    }
}

/// The (name, text value) pairs that carry `meta`.
fn meta_attributes(meta: &RenderMeta) -> Vec<(String, String)> {
    let mut pairs = vec![
        (ATTR_VERSION.to_string(), meta.version.clone()),
        (ATTR_SCENE_HASH.to_string(), meta.scene_hash.clone()),
        (ATTR_INTEGRATOR.to_string(), meta.integrator.clone()),
        (ATTR_SEED.to_string(), meta.seed.to_string()),
        (ATTR_SAMPLE_START.to_string(), meta.sample_start.to_string()),
        (ATTR_SAMPLE_END.to_string(), meta.sample_end.to_string()),
        (ATTR_SPP.to_string(), meta.spp.to_string()),
        (
            ATTR_RENDER_SECONDS.to_string(),
            meta.render_seconds.to_string(),
        ),
        (
            ATTR_NONFINITE_SAMPLES.to_string(),
            meta.nonfinite_samples.to_string(),
        ),
    ];
    for (key, value) in &meta.extra {
        pairs.push((format!("{ATTR_EXTRA_PREFIX}{key}"), value.clone()));
    }
    pairs
}

/// Rebuilds [`RenderMeta`] from the text attributes found in a file.
fn parse_meta(path: &Path, texts: &BTreeMap<String, String>) -> Result<RenderMeta, ImageError> {
    let string = |name: &str| texts.get(name).cloned().unwrap_or_default();
    let number = |name: &str| -> Result<u64, ImageError> {
        match texts.get(name) {
            None => Ok(0),
            Some(s) => s.trim().parse().map_err(|_| {
                ImageError::format(
                    path,
                    format!("attribute {name} is `{s}`, expected a non-negative integer"),
                )
            }),
        }
    };
    let render_seconds = match texts.get(ATTR_RENDER_SECONDS) {
        None => 0.0,
        Some(s) => s.trim().parse().map_err(|_| {
            ImageError::format(
                path,
                format!("attribute {ATTR_RENDER_SECONDS} is `{s}`, expected a number of seconds"),
            )
        })?,
    };
    let extra = texts
        .iter()
        .filter_map(|(name, value)| {
            name.strip_prefix(ATTR_EXTRA_PREFIX)
                .map(|key| (key.to_string(), value.clone()))
        })
        .collect();
    Ok(RenderMeta {
        version: string(ATTR_VERSION),
        scene_hash: string(ATTR_SCENE_HASH),
        integrator: string(ATTR_INTEGRATOR),
        seed: number(ATTR_SEED)?,
        sample_start: number(ATTR_SAMPLE_START)?,
        sample_end: number(ATTR_SAMPLE_END)?,
        spp: number(ATTR_SPP)?,
        render_seconds,
        nonfinite_samples: number(ATTR_NONFINITE_SAMPLES)?,
        extra,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3x2 image with every AOV and awkward values (negative, tiny, huge,
    /// NaN, infinity, subnormal) so that bit-exactness means something.
    fn full_image() -> RenderImage {
        let (width, height) = (3, 2);
        let n = width * height;
        let f = |i: usize, k: usize| -> f32 {
            let special = [
                -0.0,
                1.0e-40,
                f32::MAX,
                f32::INFINITY,
                f32::NAN,
                -3.25,
                0.1,
                1.0 / 3.0,
            ];
            special[(i * 3 + k) % special.len()] * (1 + k) as f32
        };
        let rgb = |offset: usize| -> Vec<[f32; 3]> {
            (0..n)
                .map(|i| [f(i + offset, 0), f(i + offset, 1), f(i + offset, 2)])
                .collect()
        };
        let mut extra = BTreeMap::new();
        extra.insert("scene_file".to_string(), "scenes/fog café.toml".to_string());
        extra.insert("empty".to_string(), String::new());
        RenderImage {
            width,
            height,
            color: rgb(0),
            variance: Some(rgb(1)),
            sample_count: Some((0..n).map(|i| (i * 64) as f32).collect()),
            albedo: Some(rgb(2)),
            normal: Some(rgb(3)),
            depth: Some((0..n).map(|i| f(i, 1)).collect()),
            meta: RenderMeta {
                version: "0.1.0".to_string(),
                scene_hash: "blake3:0123abcd".to_string(),
                integrator: "path".to_string(),
                seed: u64::MAX,
                sample_start: 1 << 40,
                sample_end: (1 << 40) + 256,
                spp: 256,
                render_seconds: 0.1 + 0.2,
                nonfinite_samples: 3,
                extra,
            },
        }
    }

    /// Compares two f32 buffers bit for bit (NaN == NaN).
    fn bits<const K: usize>(values: &[[f32; K]]) -> Vec<[u32; K]> {
        values.iter().map(|v| v.map(f32::to_bits)).collect()
    }

    #[test]
    fn round_trip_is_bit_exact_with_all_channels_and_metadata() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("render.exr");
        let image = full_image();
        write_exr(&path, &image).unwrap();
        let back = read_exr(&path).unwrap();

        assert_eq!((back.width, back.height), (3, 2));
        assert_eq!(bits(&back.color), bits(&image.color));
        assert_eq!(
            bits(back.variance.as_ref().unwrap()),
            bits(image.variance.as_ref().unwrap())
        );
        assert_eq!(
            bits(back.albedo.as_ref().unwrap()),
            bits(image.albedo.as_ref().unwrap())
        );
        assert_eq!(
            bits(back.normal.as_ref().unwrap()),
            bits(image.normal.as_ref().unwrap())
        );
        let scalar = |v: &Option<Vec<f32>>| -> Vec<[u32; 1]> {
            v.as_ref().unwrap().iter().map(|x| [x.to_bits()]).collect()
        };
        assert_eq!(scalar(&back.sample_count), scalar(&image.sample_count));
        assert_eq!(scalar(&back.depth), scalar(&image.depth));
        assert_eq!(back.meta, image.meta);
        assert_eq!(
            back.meta.render_seconds.to_bits(),
            image.meta.render_seconds.to_bits()
        );

        // Only the destination is left in the folder: no temporary file.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("render.exr")]);
    }

    #[test]
    fn channel_names_are_exactly_verity_s() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("render.exr");
        write_exr(&path, &full_image()).unwrap();
        let exr_image = read()
            .no_deep_data()
            .largest_resolution_level()
            .all_channels()
            .all_layers()
            .all_attributes()
            .from_file(&path)
            .unwrap();
        assert_eq!(exr_image.layer_data.len(), 1);
        let mut names: Vec<String> = exr_image.layer_data[0]
            .channel_data
            .list
            .iter()
            .map(|c| c.name.to_string())
            .collect();
        names.sort();
        let mut expected = vec![
            "R",
            "G",
            "B",
            "Variance.R",
            "Variance.G",
            "Variance.B",
            "SampleCount",
            "Albedo.R",
            "Albedo.G",
            "Albedo.B",
            "Ns.X",
            "Ns.Y",
            "Ns.Z",
            "Z",
        ];
        expected.sort();
        assert_eq!(names, expected);
        for channel in &exr_image.layer_data[0].channel_data.list {
            assert!(matches!(channel.sample_data, FlatSamples::F32(_)));
        }
    }

    #[test]
    fn colour_only_image_has_no_aovs_and_default_meta() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plain.exr");
        let image = RenderImage::new(2, 1, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        write_exr(&path, &image).unwrap();
        assert_eq!(read_exr(&path).unwrap(), image);
    }

    #[test]
    fn reads_foreign_rgba_and_luminance_files() {
        let dir = tempfile::tempdir().unwrap();

        // An RGBA half-float file as other tools write it: alpha is ignored.
        let rgba = dir.path().join("rgba.exr");
        ::exr::prelude::write_rgba_file(&rgba, 2, 1, |x, _y| {
            let v = 0.5 * (x + 1) as f32;
            (v, 2.0 * v, 4.0 * v, 0.25)
        })
        .unwrap();
        let image = read_exr(&rgba).unwrap();
        assert_eq!(image.color, vec![[0.5, 1.0, 2.0], [1.0, 2.0, 4.0]]);
        assert_eq!(image.meta, RenderMeta::default());

        // A luminance-only file reads as grey.
        let grey = dir.path().join("y.exr");
        let channels = AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
            "Y",
            FlatSamples::F32(vec![0.25, 8.0]),
        )]));
        Image::from_channels((2, 1), channels)
            .write()
            .to_file(&grey)
            .unwrap();
        assert_eq!(read_exr(&grey).unwrap().color, vec![[0.25; 3], [8.0; 3]]);
    }

    #[test]
    fn file_without_colour_is_an_error_naming_the_channels() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("depth_only.exr");
        let channels = AnyChannels::sort(SmallVec::from_vec(vec![AnyChannel::new(
            "Z",
            FlatSamples::F32(vec![1.0]),
        )]));
        Image::from_channels((1, 1), channels)
            .write()
            .to_file(&path)
            .unwrap();
        let message = read_exr(&path).unwrap_err().to_string();
        assert!(
            message.contains("depth_only.exr") && message.contains("Z"),
            "{message}"
        );
    }

    #[test]
    fn malformed_verity_attribute_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad_seed.exr");
        let mut attributes = LayerAttributes::default();
        attributes.other.insert(
            Text::from(ATTR_SEED),
            AttributeValue::Text(Text::from("forty-two")),
        );
        let channels = AnyChannels::sort(SmallVec::from_vec(vec![
            AnyChannel::new("R", FlatSamples::F32(vec![1.0])),
            AnyChannel::new("G", FlatSamples::F32(vec![1.0])),
            AnyChannel::new("B", FlatSamples::F32(vec![1.0])),
        ]));
        let layer = Layer::new((1, 1), attributes, Encoding::UNCOMPRESSED, channels);
        Image::from_layer(layer).write().to_file(&path).unwrap();
        let message = read_exr(&path).unwrap_err().to_string();
        assert!(
            message.contains(ATTR_SEED) && message.contains("forty-two"),
            "{message}"
        );
    }

    #[test]
    fn bad_input_is_refused_and_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bad.exr");
        let mut image = RenderImage::new(2, 2, vec![[0.0; 3]; 3]);
        assert!(write_exr(&path, &image).is_err());
        image.color.push([0.0; 3]);
        image.meta.extra.insert("k".repeat(300), "v".to_string());
        let message = write_exr(&path, &image).unwrap_err().to_string();
        assert!(message.contains("extra key"), "{message}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn missing_or_garbage_file_is_an_error_naming_it() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("missing.exr");
        assert!(matches!(read_exr(&missing), Err(ImageError::Io { .. })));
        let garbage = dir.path().join("garbage.exr");
        std::fs::write(&garbage, b"not an exr at all").unwrap();
        let message = read_exr(&garbage).unwrap_err().to_string();
        assert!(message.contains("garbage.exr"), "{message}");
    }
}
