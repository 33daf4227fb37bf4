//! PNG output and input: 8-bit display-encoded images.
//!
//! A PNG holds display values in [0, 1], not radiance. [`Encoding`] says how
//! linear values map to display values:
//!
//! | encoding     | encode (linear -> display)                 | decode (display -> linear)          |
//! |--------------|--------------------------------------------|-------------------------------------|
//! | `Gamma(g)`   | `x^(1/g)` (g > 0; 2.2 is the usual one)    | `v^g`                               |
//! | `Srgb`       | IEC 61966-2-1 piecewise curve              | its inverse                         |
//! | `Linear`     | `x`                                        | `v`                                 |
//!
//! [`write_png`] encodes, then clamps to [0, 1], rounds to 8 bits (NaN and
//! negative values become 0, +inf becomes 1), and writes RGB atomically.
//! [`read_png`] returns the stored values scaled to [0, 1] (8- and 16-bit;
//! grey, grey+alpha, RGB, RGBA; alpha is dropped, not composited) and the bit
//! depth; [`decode`] turns them into linear values. `gAMA`, `sRGB` and `iCCP`
//! chunks are not interpreted: the caller says which [`Encoding`] applies.

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use ::image::codecs::png::PngEncoder;
use ::image::{DynamicImage, ExtendedColorType, ImageEncoder, ImageFormat};

use super::{ImageError, write_atomic};

/// How linear values are display-encoded (see the module table).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Encoding {
    /// A pure power law with display gamma `g`: encoded = linear^(1/g).
    Gamma(f32),
    /// The sRGB transfer curve (linear toe, then a 2.4 power).
    Srgb,
    /// No encoding: display values are the linear values.
    Linear,
}

impl Default for Encoding {
    /// Gamma 2.2, what a rasterizer's "gamma correction" usually means.
    fn default() -> Self {
        Self::Gamma(2.2)
    }
}

impl std::fmt::Display for Encoding {
    /// `gamma 2.2`, `sRGB` or `linear`, as used in compare's report.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Gamma(g) => write!(f, "gamma {g}"),
            Self::Srgb => write!(f, "sRGB"),
            Self::Linear => write!(f, "linear (no decoding)"),
        }
    }
}

impl std::str::FromStr for Encoding {
    type Err = String;

    /// Parses `srgb`, `linear` or a positive finite gamma such as `2.2`.
    fn from_str(s: &str) -> Result<Self, String> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("srgb") {
            return Ok(Self::Srgb);
        }
        if s.eq_ignore_ascii_case("linear") {
            return Ok(Self::Linear);
        }
        match s.parse::<f32>() {
            Ok(g) if g.is_finite() && g > 0.0 => Ok(Self::Gamma(g)),
            _ => Err(format!(
                "gamma `{s}` is not valid: expected a positive number such as 2.2, `srgb` or `linear`"
            )),
        }
    }
}

impl Encoding {
    /// Display value of the linear value `x`, not clamped (negative inputs give
    /// their negated encoding of |x|, NaN stays NaN).
    pub fn encode(self, x: f32) -> f32 {
        // In f64, so that the curves meet their end points exactly (1 -> 1).
        let magnitude = f64::from(x.abs());
        let encoded = match self {
            Self::Gamma(g) => magnitude.powf(1.0 / f64::from(g)),
            Self::Srgb => {
                if magnitude <= 0.003_130_8 {
                    12.92 * magnitude
                } else {
                    1.055 * magnitude.powf(1.0 / 2.4) - 0.055
                }
            }
            Self::Linear => magnitude,
        };
        (encoded as f32).copysign(x)
    }

    /// Linear value of the display value `v`; the inverse of [`Encoding::encode`].
    pub fn decode(self, v: f32) -> f32 {
        let magnitude = f64::from(v.abs());
        let linear = match self {
            Self::Gamma(g) => magnitude.powf(f64::from(g)),
            Self::Srgb => {
                if magnitude <= 0.040_45 {
                    magnitude / 12.92
                } else {
                    ((magnitude + 0.055) / 1.055).powf(2.4)
                }
            }
            Self::Linear => magnitude,
        };
        (linear as f32).copysign(v)
    }

    /// Checks that a gamma is positive and finite.
    pub fn check(self) -> Result<(), String> {
        match self {
            Self::Gamma(g) if !(g.is_finite() && g > 0.0) => Err(format!(
                "gamma {g} is not valid: it must be positive and finite"
            )),
            _ => Ok(()),
        }
    }
}

/// Linear values of the display-encoded `values` (the per-pixel [`Encoding::decode`]).
pub fn decode(values: &[[f32; 3]], encoding: Encoding) -> Vec<[f32; 3]> {
    values
        .iter()
        .map(|v| v.map(|c| encoding.decode(c)))
        .collect()
}

/// Display values of the linear `values`, clamped to [0, 1]; non-finite
/// values are kept as they are, so that they can still be counted.
pub fn encode_clamped(values: &[[f32; 3]], encoding: Encoding) -> Vec<[f32; 3]> {
    values
        .iter()
        .map(|v| {
            v.map(|c| {
                if c.is_finite() {
                    encoding.encode(c).clamp(0.0, 1.0)
                } else {
                    c
                }
            })
        })
        .collect()
}

/// The 8-bit code of a linear value: encode, clamp to [0, 1], round; NaN -> 0.
pub fn quantize(x: f32, encoding: Encoding) -> u8 {
    let v = encoding.encode(x);
    if v.is_nan() {
        return 0;
    }
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Writes linear RGB `pixels` (row-major, top row first) as an 8-bit RGB PNG,
/// display-encoded with `encoding`, atomically.
pub fn write_png(
    path: impl AsRef<Path>,
    width: usize,
    height: usize,
    pixels: &[[f32; 3]],
    encoding: Encoding,
) -> Result<(), ImageError> {
    let path = path.as_ref();
    encoding
        .check()
        .map_err(|message| ImageError::invalid(path, message))?;
    if pixels.len() != width * height {
        return Err(ImageError::invalid(
            path,
            format!("{} pixels given for a {width}x{height} image", pixels.len()),
        ));
    }
    let bytes: Vec<u8> = pixels
        .iter()
        .flat_map(|p| p.map(|c| quantize(c, encoding)))
        .collect();
    write_png_rgb8(path, width, height, &bytes)
}

/// Writes 8-bit RGB bytes (3 per pixel, row-major, top row first) as a PNG, atomically.
pub fn write_png_rgb8(
    path: impl AsRef<Path>,
    width: usize,
    height: usize,
    rgb: &[u8],
) -> Result<(), ImageError> {
    let path = path.as_ref();
    if width == 0 || height == 0 || rgb.len() != 3 * width * height {
        return Err(ImageError::invalid(
            path,
            format!(
                "{} bytes given for a {width}x{height} RGB image (sides must be at least 1)",
                rgb.len()
            ),
        ));
    }
    let (Ok(w), Ok(h)) = (u32::try_from(width), u32::try_from(height)) else {
        return Err(ImageError::invalid(path, "image too large for PNG"));
    };
    write_atomic(path, |writer| {
        PngEncoder::new(writer)
            .write_image(rgb, w, h, ExtendedColorType::Rgb8)
            .map_err(|e| ImageError::Png {
                path: path.to_path_buf(),
                message: e.to_string(),
            })
    })
}

/// A PNG read back: size, values in [0, 1] as stored (still display-encoded),
/// and the bit depth per channel (8 or 16).
#[derive(Debug, Clone, PartialEq)]
pub struct PngImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Stored values divided by 255 (or 65535), row-major, top row first.
    pub pixels: Vec<[f32; 3]>,
    /// Bits per channel in the file: 8 or 16.
    pub bit_depth: u8,
}

/// What [`read_png`] returns: `(width, height, values in [0, 1], bit depth)`.
pub type PngTuple = (usize, usize, Vec<[f32; 3]>, u8);

/// Reads a PNG: returns `(width, height, values in [0, 1], bit depth)`.
/// Grey is replicated to RGB; alpha is dropped.
pub fn read_png(path: impl AsRef<Path>) -> Result<PngTuple, ImageError> {
    let image = read_png_image(path)?;
    Ok((image.width, image.height, image.pixels, image.bit_depth))
}

/// [`read_png`] returning a named struct.
pub fn read_png_image(path: impl AsRef<Path>) -> Result<PngImage, ImageError> {
    let path = path.as_ref();
    let file = File::open(path).map_err(|e| ImageError::io(path, e))?;
    let decoded =
        ::image::load(BufReader::new(file), ImageFormat::Png).map_err(|e| ImageError::Png {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
    let (width, height) = (decoded.width() as usize, decoded.height() as usize);

    // Scale integer codes to [0, 1] exactly: code / (2^bits - 1).
    let (pixels, bit_depth): (Vec<[f32; 3]>, u8) = match &decoded {
        DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageRgb8(_)
        | DynamicImage::ImageRgba8(_) => {
            let rgb = decoded.to_rgb8();
            let pixels = rgb
                .pixels()
                .map(|p| p.0.map(|c| f32::from(c) / 255.0))
                .collect();
            (pixels, 8)
        }
        DynamicImage::ImageLuma16(_)
        | DynamicImage::ImageLumaA16(_)
        | DynamicImage::ImageRgb16(_)
        | DynamicImage::ImageRgba16(_) => {
            let rgb = decoded.to_rgb16();
            let pixels = rgb
                .pixels()
                .map(|p| p.0.map(|c| f32::from(c) / 65535.0))
                .collect();
            (pixels, 16)
        }
        other => {
            return Err(ImageError::format(
                path,
                format!("unsupported PNG pixel type {:?}", other.color()),
            ));
        }
    };
    Ok(PngImage {
        width,
        height,
        pixels,
        bit_depth,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encodings_invert() {
        for encoding in [
            Encoding::Gamma(2.2),
            Encoding::Gamma(1.8),
            Encoding::Srgb,
            Encoding::Linear,
        ] {
            for i in 0..=1000 {
                let x = i as f32 / 1000.0;
                let back = encoding.decode(encoding.encode(x));
                assert!((back - x).abs() <= 1e-6, "{encoding:?} x={x} back={back}");
            }
        }
    }

    #[test]
    fn srgb_matches_its_definition_at_known_points() {
        // The linear toe, the break points and mid grey of IEC 61966-2-1.
        assert!((Encoding::Srgb.encode(0.002) - 0.02584).abs() < 1e-6);
        assert!((Encoding::Srgb.decode(0.04045) - 0.04045 / 12.92).abs() < 1e-7);
        assert!((Encoding::Srgb.encode(0.214_041_14) - 0.5).abs() < 1e-5);
        assert_eq!(Encoding::Srgb.encode(1.0), 1.0);
        assert!((Encoding::Gamma(2.2).decode(0.5) - 0.5f32.powf(2.2)).abs() < 1e-7);
    }

    #[test]
    fn parses_gamma_arguments() {
        assert_eq!("2.2".parse::<Encoding>(), Ok(Encoding::Gamma(2.2)));
        assert_eq!("sRGB".parse::<Encoding>(), Ok(Encoding::Srgb));
        assert_eq!("linear".parse::<Encoding>(), Ok(Encoding::Linear));
        for bad in ["0", "-2.2", "nan", "inf", "gamma", ""] {
            assert!(bad.parse::<Encoding>().is_err(), "{bad}");
        }
    }

    #[test]
    fn quantize_clamps_after_encoding_and_blacks_nan() {
        let g = Encoding::Gamma(2.2);
        assert_eq!(quantize(f32::NAN, g), 0);
        assert_eq!(quantize(-1.0, g), 0);
        assert_eq!(quantize(0.0, g), 0);
        assert_eq!(quantize(1.0, g), 255);
        assert_eq!(quantize(7.0, g), 255);
        assert_eq!(quantize(f32::INFINITY, g), 255);
        // 0.5^(1/2.2) = 0.72974 -> 186.08 -> 186.
        assert_eq!(quantize(0.5, g), 186);
        assert_eq!(quantize(0.5, Encoding::Linear), 128);
    }

    #[test]
    fn gamma_png_round_trips_within_quantisation() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("ramp.png");
        let g = Encoding::Gamma(2.2);
        let (width, height) = (64, 16);
        let pixels: Vec<[f32; 3]> = (0..width * height)
            .map(|i| {
                let x = i as f32 / (width * height - 1) as f32;
                [x, x * x, (1.0 - x).sqrt()]
            })
            .collect();
        write_png(&path, width, height, &pixels, g).unwrap();
        let (w, h, stored, bits) = read_png(&path).unwrap();
        assert_eq!((w, h, bits), (width, height, 8));
        let linear = decode(&stored, g);

        for (original, back) in pixels.iter().zip(&linear) {
            for k in 0..3 {
                // The 8-bit step that contains the encoded value, in linear units.
                let code = (g.encode(original[k]) * 255.0).floor().min(254.0);
                let step = g.decode((code + 1.0) / 255.0) - g.decode(code / 255.0);
                let err = (back[k] - original[k]).abs();
                assert!(
                    err <= step + 1e-7,
                    "x={} back={} err={err} step={step}",
                    original[k],
                    back[k]
                );
            }
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn reads_16_bit_grey_and_rgba() {
        let dir = tempfile::tempdir().unwrap();

        let grey16 = dir.path().join("grey16.png");
        let buffer =
            ::image::ImageBuffer::<::image::Luma<u16>, _>::from_raw(2, 1, vec![0u16, 65535])
                .unwrap();
        buffer.save(&grey16).unwrap();
        let (w, h, pixels, bits) = read_png(&grey16).unwrap();
        assert_eq!((w, h, bits), (2, 1, 16));
        assert_eq!(pixels, vec![[0.0; 3], [1.0; 3]]);

        let rgba8 = dir.path().join("rgba8.png");
        let buffer =
            ::image::RgbaImage::from_raw(1, 2, vec![255, 0, 51, 0, 0, 102, 255, 255]).unwrap();
        buffer.save(&rgba8).unwrap();
        let (w, h, pixels, bits) = read_png(&rgba8).unwrap();
        assert_eq!((w, h, bits), (1, 2, 8));
        assert_eq!(pixels, vec![[1.0, 0.0, 0.2], [0.0, 0.4, 1.0]]);
    }

    #[test]
    fn bad_input_and_bad_files_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.png");
        assert!(write_png(&path, 2, 2, &[[0.0; 3]; 3], Encoding::Srgb).is_err());
        assert!(write_png(&path, 1, 1, &[[0.0; 3]], Encoding::Gamma(0.0)).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);

        std::fs::write(&path, b"\x89PNG but not really").unwrap();
        let message = read_png(&path).unwrap_err().to_string();
        assert!(message.contains("x.png"), "{message}");
    }
}
