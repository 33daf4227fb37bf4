//! False-colour error images with a colour bar.
//!
//! [`write_heatmap`] maps each pixel's error linearly from the smallest to the
//! largest finite error onto the *inferno* colormap (black, purple, red,
//! orange, pale yellow: perceptually ordered and readable in grey). Below the
//! image it draws a strip:
//!
//! ```text
//! +--------------------------+
//! |          image           |
//! +--------------------------+
//! | [=== colour bar ========]|   min .. max, left to right
//! |  |     |     |     |     |   ticks at 0, 1/4, 1/2, 3/4, 1 of the scale
//! |  0                 1.2E-2|   the scale's min and max, 5x7 digits
//! |  MEAN ABS ERROR          |   the label (upper-cased)
//! +--------------------------+
//! ```
//!
//! | element          | value                                                    |
//! |------------------|----------------------------------------------------------|
//! | colormap         | inferno, 10 sRGB control points, linear interpolation    |
//! | non-finite error | cyan (0, 255, 255): inferno never comes near it          |
//! | scale            | min..max of the finite errors (0..0 when none)           |
//! | canvas width     | the image width, widened (background grey) to fit the text |
//! | text             | built-in 5x7 font: digits, A-Z, `. - + : = / ( ) % _ ,`; others as `?` |
//! | glyph scale      | 1 px per font pixel, one more per 200 px of width (at most 4) |

use std::path::Path;

use super::ImageError;
use super::png::write_png_rgb8;

/// Inferno at 10 evenly spaced points of [0, 1], sRGB 8-bit.
const INFERNO: [[u8; 3]; 10] = [
    [0x00, 0x00, 0x04],
    [0x1b, 0x0c, 0x41],
    [0x4a, 0x0c, 0x6b],
    [0x78, 0x1c, 0x6d],
    [0xa5, 0x2c, 0x60],
    [0xcf, 0x44, 0x46],
    [0xed, 0x69, 0x25],
    [0xfb, 0x9b, 0x06],
    [0xf7, 0xd1, 0x3d],
    [0xfc, 0xff, 0xa4],
];

/// Colour of pixels whose error is NaN or infinite.
pub const NONFINITE_COLOUR: [u8; 3] = [0, 255, 255];
/// Background of the strip (and of any widening of the canvas).
const BACKGROUND: [u8; 3] = [48, 48, 48];
/// Ticks and text.
const FOREGROUND: [u8; 3] = [255, 255, 255];

/// The scale a heatmap was drawn with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    /// Error shown as the colormap's first colour.
    pub min: f32,
    /// Error shown as the colormap's last colour.
    pub max: f32,
}

/// The colormap's sRGB colour at `t` in [0, 1] (clamped; NaN gives the first).
pub fn colormap(t: f32) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let position = t * (INFERNO.len() - 1) as f32;
    let i = (position.floor() as usize).min(INFERNO.len() - 2);
    let f = position - i as f32;
    let (a, b) = (INFERNO[i], INFERNO[i + 1]);
    [0, 1, 2].map(|k| (f32::from(a[k]) + f * (f32::from(b[k]) - f32::from(a[k]))).round() as u8)
}

/// Writes a false-colour PNG of `per_pixel_error` (`width` x `height`,
/// row-major, top row first) with a colour bar labelled `label`; returns the
/// scale used.
pub fn write_heatmap(
    path: impl AsRef<Path>,
    width: usize,
    height: usize,
    per_pixel_error: &[f32],
    label: &str,
) -> Result<Scale, ImageError> {
    let path = path.as_ref();
    if width == 0 || height == 0 || per_pixel_error.len() != width * height {
        return Err(ImageError::invalid(
            path,
            format!(
                "{} errors given for a {width}x{height} heatmap (sides must be at least 1)",
                per_pixel_error.len()
            ),
        ));
    }

    // Scale from the finite errors.
    let finite = per_pixel_error.iter().copied().filter(|e| e.is_finite());
    let (min, max) = finite.fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), e| {
        (lo.min(e), hi.max(e))
    });
    let scale = if min <= max {
        Scale { min, max }
    } else {
        Scale { min: 0.0, max: 0.0 }
    };
    let normalise = |e: f32| {
        if scale.max > scale.min {
            (e - scale.min) / (scale.max - scale.min)
        } else {
            0.0
        }
    };

    // Layout: glyph scale, canvas size, rows of the strip.
    let s = (1 + width / 200).min(4);
    let margin = 2 * s;
    let min_text = format_value(scale.min);
    let max_text = format_value(scale.max);
    let label_text = label.to_uppercase();
    let text_width = |text: &str| text.chars().count() * 6 * s;
    let needed = 2 * margin
        + (text_width(&min_text) + 6 * s + text_width(&max_text)).max(text_width(&label_text));
    let canvas_width = width.max(needed).max(32);
    let bar_top = height + margin;
    let bar_height = 8 * s;
    let tick_top = bar_top + bar_height;
    let tick_height = 3 * s;
    let numbers_top = tick_top + tick_height + s;
    let label_top = numbers_top + 9 * s;
    let canvas_height = label_top + if label_text.is_empty() { 0 } else { 9 * s } + margin;

    let mut canvas = Canvas::new(canvas_width, canvas_height);

    // The image.
    for y in 0..height {
        for x in 0..width {
            let e = per_pixel_error[y * width + x];
            let colour = if e.is_finite() {
                colormap(normalise(e))
            } else {
                NONFINITE_COLOUR
            };
            canvas.set(x, y, colour);
        }
    }

    // The colour bar, min at the left.
    let (bar_left, bar_right) = (margin, canvas_width - margin); // right exclusive
    let bar_span = (bar_right - bar_left - 1).max(1);
    for x in bar_left..bar_right {
        let colour = colormap((x - bar_left) as f32 / bar_span as f32);
        canvas.fill(x, bar_top, 1, bar_height, colour);
    }

    // Ticks at 0, 1/4, 1/2, 3/4, 1.
    for quarter in 0..=4 {
        let x = bar_left + (quarter * bar_span) / 4;
        let x = x.min(bar_right - s);
        canvas.fill(x, tick_top, s, tick_height, FOREGROUND);
    }

    // The numbers under the end ticks, and the label.
    canvas.text(bar_left, numbers_top, s, &min_text);
    canvas.text(
        bar_right - text_width(&max_text) + s,
        numbers_top,
        s,
        &max_text,
    );
    canvas.text(bar_left, label_top, s, &label_text);

    write_png_rgb8(path, canvas_width, canvas_height, &canvas.rgb)?;
    Ok(scale)
}

/// `x` in a short form for the colour bar: `0`, 4 significant digits between
/// 1e-3 and 1e4, otherwise `1.23E-5` style.
pub fn format_value(x: f32) -> String {
    if x == 0.0 {
        return "0".to_string();
    }
    let magnitude = x.abs();
    if (1e-3..1e4).contains(&magnitude) {
        let decimals = (3 - magnitude.log10().floor() as i32).max(0) as usize;
        let text = format!("{x:.decimals$}");
        if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        }
    } else {
        format!("{x:.2E}")
    }
}

/// An 8-bit RGB drawing surface.
struct Canvas {
    /// Width in pixels.
    width: usize,
    /// Height in pixels.
    height: usize,
    /// Row-major RGB bytes.
    rgb: Vec<u8>,
}

impl Canvas {
    /// A canvas filled with the background colour.
    fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rgb: BACKGROUND.repeat(width * height),
        }
    }

    /// Sets one pixel; pixels outside are ignored.
    fn set(&mut self, x: usize, y: usize, colour: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y * self.width + x);
            self.rgb[i..i + 3].copy_from_slice(&colour);
        }
    }

    /// Fills a `w` x `h` rectangle at (x, y), clipped to the canvas.
    fn fill(&mut self, x: usize, y: usize, w: usize, h: usize, colour: [u8; 3]) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.set(xx, yy, colour);
            }
        }
    }

    /// Draws `text` with the 5x7 font scaled by `s`, top-left at (x, y).
    fn text(&mut self, x: usize, y: usize, s: usize, text: &str) {
        for (n, c) in text.chars().enumerate() {
            let glyph = glyph(c);
            let left = x + n * 6 * s;
            for (row, bits) in glyph.iter().enumerate() {
                for column in 0..5 {
                    if bits & (0b10000 >> column) != 0 {
                        self.fill(left + column * s, y + row * s, s, s, FOREGROUND);
                    }
                }
            }
        }
    }
}

/// The 5x7 bitmap of `c` (upper-cased), 7 rows top to bottom, bit 4 = left.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [
            0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110,
        ],
        '1' => [
            0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
        '2' => [
            0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111,
        ],
        '3' => [
            0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110,
        ],
        '4' => [
            0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010,
        ],
        '5' => [
            0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110,
        ],
        '6' => [
            0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110,
        ],
        '7' => [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000,
        ],
        '8' => [
            0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110,
        ],
        '9' => [
            0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100,
        ],
        'A' => [
            0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001,
        ],
        'B' => [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110,
        ],
        'C' => [
            0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110,
        ],
        'D' => [
            0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100,
        ],
        'E' => [
            0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111,
        ],
        'F' => [
            0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000,
        ],
        'G' => [
            0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111,
        ],
        'H' => [
            0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001,
        ],
        'I' => [
            0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
        'J' => [
            0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100,
        ],
        'K' => [
            0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001,
        ],
        'L' => [
            0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111,
        ],
        'M' => [
            0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001,
        ],
        'N' => [
            0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001,
        ],
        'O' => [
            0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110,
        ],
        'P' => [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000,
        ],
        'Q' => [
            0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101,
        ],
        'R' => [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001,
        ],
        'S' => [
            0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110,
        ],
        'T' => [
            0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100,
        ],
        'U' => [
            0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110,
        ],
        'V' => [
            0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100,
        ],
        'W' => [
            0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010,
        ],
        'X' => [
            0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001,
        ],
        'Y' => [
            0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100,
        ],
        'Z' => [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111,
        ],
        '.' => [
            0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100,
        ],
        ',' => [
            0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000,
        ],
        '-' => [
            0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000,
        ],
        '+' => [
            0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000,
        ],
        ':' => [
            0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000,
        ],
        '=' => [
            0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000,
        ],
        '/' => [
            0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000,
        ],
        '(' => [
            0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010,
        ],
        ')' => [
            0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000,
        ],
        '%' => [
            0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011,
        ],
        '_' => [
            0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111,
        ],
        ' ' => [0; 7],
        _ => [
            0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100,
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::png::read_png;

    /// Rec. 709 luma of an sRGB colour, on display values.
    fn luma(c: [u8; 3]) -> f32 {
        0.2126 * f32::from(c[0]) + 0.7152 * f32::from(c[1]) + 0.0722 * f32::from(c[2])
    }

    #[test]
    fn colormap_is_ordered_from_black_to_pale_yellow() {
        assert_eq!(colormap(0.0), INFERNO[0]);
        assert_eq!(colormap(1.0), INFERNO[9]);
        assert_eq!(colormap(2.0), INFERNO[9]);
        assert_eq!(colormap(f32::NAN), INFERNO[0]);
        // Perceptual order: luma rises strictly along the map.
        let mut previous = -1.0;
        for i in 0..=100 {
            let l = luma(colormap(i as f32 / 100.0));
            assert!(l > previous, "luma falls at {i}: {l} <= {previous}");
            previous = l;
        }
    }

    #[test]
    fn formats_scale_values() {
        assert_eq!(format_value(0.0), "0");
        assert_eq!(format_value(0.5), "0.5");
        assert_eq!(format_value(0.012346), "0.01235");
        assert_eq!(format_value(123.456), "123.5");
        assert_eq!(format_value(2.0), "2");
        assert_eq!(format_value(1.5e-5), "1.50E-5");
        assert_eq!(format_value(3.0e6), "3.00E6");
    }

    #[test]
    fn heatmap_pixels_follow_the_scale_and_flag_nonfinite() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("heat.png");
        let (width, height) = (40, 3);
        let mut errors: Vec<f32> = (0..width * height)
            .map(|i| 0.5 + (i % width) as f32 / (width - 1) as f32)
            .collect();
        errors[width + 7] = f32::NAN;
        let scale = write_heatmap(&path, width, height, &errors, "mean abs error").unwrap();
        assert_eq!(scale, Scale { min: 0.5, max: 1.5 });

        let (w, h, pixels, bits) = read_png(&path).unwrap();
        assert_eq!(bits, 8);
        assert!(w >= width && h > height, "{w}x{h}");
        let code = |x: usize, y: usize| pixels[y * w + x].map(|v| (v * 255.0).round() as u8);
        assert_eq!(code(0, 0), colormap(0.0));
        assert_eq!(code(width - 1, 2), colormap(1.0));
        assert_eq!(code(20, 1), colormap(20.0 / 39.0));
        assert_eq!(code(7, 1), NONFINITE_COLOUR);

        // The colour bar, its ends and the tick under its left end.
        let s = 1;
        let bar_y = height + 2 * s + 4 * s;
        assert_eq!(code(2 * s, bar_y), colormap(0.0));
        assert_eq!(code(w - 2 * s - 1, bar_y), colormap(1.0));
        assert_eq!(code(2 * s, height + 2 * s + 8 * s), FOREGROUND);
        // Some text was drawn below the ticks.
        let text_rows = height + 2 * s + 12 * s..h;
        let lit = text_rows
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| code(x, y) == FOREGROUND)
            .count();
        assert!(lit > 20, "{lit} text pixels");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn constant_or_all_nonfinite_errors_do_not_divide_by_zero() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("flat.png");
        let scale = write_heatmap(&path, 2, 1, &[0.25, 0.25], "").unwrap();
        assert_eq!(
            scale,
            Scale {
                min: 0.25,
                max: 0.25
            }
        );
        let scale = write_heatmap(&path, 1, 1, &[f32::INFINITY], "x").unwrap();
        assert_eq!(scale, Scale { min: 0.0, max: 0.0 });
        assert!(write_heatmap(&path, 2, 2, &[0.0], "x").is_err());
    }
}
