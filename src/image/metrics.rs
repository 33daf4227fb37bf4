//! Error metrics between a test image `t` and a reference image `r`.
//!
//! Every metric is a mean (or order statistic) over all compared pixels and
//! their 3 channels, accumulated in f64. A pixel is compared only when all 6 of
//! its values (3 in each image) are finite; the others are counted in
//! `excluded_pixels`, and the NaN / infinity counts of each image are reported
//! separately (a pixel with a NaN in one channel and an infinity in another
//! counts in both).
//!
//! | field           | definition                                                  |
//! |-----------------|-------------------------------------------------------------|
//! | `mse`           | mean (t - r)^2                                              |
//! | `rmse`          | sqrt(mse)                                                   |
//! | `rel_mse`       | mean (t - r)^2 / (r^2 + [`REL_MSE_EPSILON`])                |
//! | `mae`           | mean \|t - r\|                                              |
//! | `smape`         | mean 2\|t - r\| / (\|t\| + \|r\|), a term is 0 where t = r = 0; in [0, 2] |
//! | `psnr`          | 10 log10(1 / mse) dB, peak 1; +inf when mse = 0             |
//! | `max_abs_error` | max \|t - r\|                                               |
//! | `p99_abs_error` | 99th percentile of \|t - r\| (nearest rank, over 3 x pixels values) |
//!
//! With no pixel compared (all excluded, or an empty crop is refused before)
//! the means are NaN. In JSON, NaN is written as `null` and infinities as the
//! strings `"inf"` / `"-inf"` (JSON has no such numbers); see [`Metrics`].

use serde::{Deserialize, Serialize};

/// The epsilon added to r^2 in the denominator of relMSE. It keeps dark
/// reference pixels from dominating: below r ~ 0.1 the error counts as an
/// absolute one (scaled by 100), above it as a relative one.
pub const REL_MSE_EPSILON: f64 = 1e-2;

/// A rectangle of pixels, `x, y` its top-left corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Crop {
    /// Left column (inclusive).
    pub x: usize,
    /// Top row (inclusive).
    pub y: usize,
    /// Width in pixels (at least 1).
    pub width: usize,
    /// Height in pixels (at least 1).
    pub height: usize,
}

impl std::str::FromStr for Crop {
    type Err = String;

    /// Parses `X,Y,W,H` (non-negative integers, W and H at least 1).
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let numbers: Option<Vec<usize>> = parts.iter().map(|p| p.parse().ok()).collect();
        match numbers.as_deref() {
            Some(&[x, y, width, height]) if width > 0 && height > 0 => Ok(Self {
                x,
                y,
                width,
                height,
            }),
            _ => Err(format!(
                "crop `{s}` is not valid: expected X,Y,W,H with non-negative integers and W, H >= 1"
            )),
        }
    }
}

impl Crop {
    /// Checks that the rectangle lies inside a `width` x `height` image.
    pub fn check(&self, width: usize, height: usize) -> Result<(), MetricsError> {
        let inside = self.width > 0
            && self.height > 0
            && self
                .x
                .checked_add(self.width)
                .is_some_and(|end| end <= width)
            && self
                .y
                .checked_add(self.height)
                .is_some_and(|end| end <= height);
        if inside {
            Ok(())
        } else {
            Err(MetricsError::CropOutOfBounds {
                crop: *self,
                width,
                height,
            })
        }
    }

    /// The whole of a `width` x `height` image.
    pub fn full(width: usize, height: usize) -> Self {
        Self {
            x: 0,
            y: 0,
            width,
            height,
        }
    }

    /// Row-major pixel indices of the rectangle in an image `image_width` wide.
    fn indices(self, image_width: usize) -> impl Iterator<Item = usize> {
        (self.y..self.y + self.height)
            .flat_map(move |y| (self.x..self.x + self.width).map(move |x| y * image_width + x))
    }
}

impl std::fmt::Display for Crop {
    /// `WxH at X,Y`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}x{} at {},{}", self.width, self.height, self.x, self.y)
    }
}

/// Why metrics could not be computed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MetricsError {
    /// A buffer does not hold `width * height` pixels.
    #[error("the {which} image has {len} pixels, expected {expected} ({width}x{height})")]
    Length {
        /// `test` or `reference`.
        which: &'static str,
        /// Pixels in the buffer.
        len: usize,
        /// `width * height`.
        expected: usize,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// The crop rectangle is empty or reaches outside the image.
    #[error("crop {crop} does not fit inside the {width}x{height} image")]
    CropOutOfBounds {
        /// The rectangle asked for.
        crop: Crop,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
}

/// The comparison of a test image against a reference (see the module table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// The compared rectangle (the whole image when not cropped).
    pub region: Crop,
    /// Pixels that entered the metrics (all 6 values finite).
    pub pixels: u64,
    /// Pixels left out because a value in either image was NaN or infinite.
    pub excluded_pixels: u64,
    /// Mean squared error.
    #[serde(with = "nonfinite")]
    pub mse: f64,
    /// Root mean squared error.
    #[serde(with = "nonfinite")]
    pub rmse: f64,
    /// Mean of (t - r)^2 / (r^2 + [`REL_MSE_EPSILON`]).
    #[serde(with = "nonfinite")]
    pub rel_mse: f64,
    /// Mean absolute error.
    #[serde(with = "nonfinite")]
    pub mae: f64,
    /// Symmetric mean absolute percentage error, in [0, 2].
    #[serde(with = "nonfinite")]
    pub smape: f64,
    /// Peak signal-to-noise ratio for peak 1, in dB; +inf when mse = 0.
    #[serde(with = "nonfinite")]
    pub psnr: f64,
    /// Largest absolute error.
    #[serde(with = "nonfinite")]
    pub max_abs_error: f64,
    /// 99th-percentile absolute error (nearest rank).
    #[serde(with = "nonfinite")]
    pub p99_abs_error: f64,
    /// Pixels of the test image (in the region) with a NaN.
    pub test_nan: u64,
    /// Pixels of the test image (in the region) with an infinity.
    pub test_inf: u64,
    /// Pixels of the reference image (in the region) with a NaN.
    pub reference_nan: u64,
    /// Pixels of the reference image (in the region) with an infinity.
    pub reference_inf: u64,
}

/// Computes [`Metrics`] of `test` against `reference`, both `width` x `height`
/// row-major, over `crop` (the whole image when `None`).
pub fn compute(
    test: &[[f32; 3]],
    reference: &[[f32; 3]],
    width: usize,
    height: usize,
    crop: Option<Crop>,
) -> Result<Metrics, MetricsError> {
    let region = check_inputs(test, reference, width, height, crop)?;

    let mut counts = [0u64; 4]; // test NaN, test inf, reference NaN, reference inf
    let (mut pixels, mut excluded) = (0u64, 0u64);
    let (mut sum_sq, mut sum_rel, mut sum_abs, mut sum_smape) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let mut max_abs = 0.0f64;
    let mut abs_errors: Vec<f32> = Vec::with_capacity(3 * region.width * region.height);

    for i in region.indices(width) {
        let (t, r) = (test[i], reference[i]);

        // Count and skip non-finite pixels.
        let nan = |p: [f32; 3]| p.iter().any(|c| c.is_nan());
        let inf = |p: [f32; 3]| p.iter().any(|c| c.is_infinite());
        counts[0] += u64::from(nan(t));
        counts[1] += u64::from(inf(t));
        counts[2] += u64::from(nan(r));
        counts[3] += u64::from(inf(r));
        if !t.iter().chain(&r).all(|c| c.is_finite()) {
            excluded += 1;
            continue;
        }

        // Accumulate the per-channel terms.
        pixels += 1;
        for k in 0..3 {
            let (t, r) = (f64::from(t[k]), f64::from(r[k]));
            let diff = t - r;
            let abs = diff.abs();
            sum_sq += diff * diff;
            sum_rel += diff * diff / (r * r + REL_MSE_EPSILON);
            sum_abs += abs;
            let denominator = t.abs() + r.abs();
            if denominator > 0.0 {
                sum_smape += 2.0 * abs / denominator;
            }
            max_abs = max_abs.max(abs);
            abs_errors.push(abs as f32);
        }
    }

    let values = 3.0 * pixels as f64;
    let mse = sum_sq / values;
    let (max_abs_error, p99_abs_error) = if pixels == 0 {
        (f64::NAN, f64::NAN)
    } else {
        (max_abs, f64::from(nearest_rank(&mut abs_errors, 0.99)))
    };
    Ok(Metrics {
        region,
        pixels,
        excluded_pixels: excluded,
        mse,
        rmse: mse.sqrt(),
        rel_mse: sum_rel / values,
        mae: sum_abs / values,
        smape: sum_smape / values,
        psnr: if mse == 0.0 {
            f64::INFINITY
        } else {
            -10.0 * mse.log10()
        },
        max_abs_error,
        p99_abs_error,
        test_nan: counts[0],
        test_inf: counts[1],
        reference_nan: counts[2],
        reference_inf: counts[3],
    })
}

/// The per-pixel error of the heatmap: mean over the 3 channels of |t - r|,
/// for the pixels of `crop` (row-major, `crop.width` wide); NaN where a value
/// in either image is not finite.
pub fn per_pixel_error(
    test: &[[f32; 3]],
    reference: &[[f32; 3]],
    width: usize,
    height: usize,
    crop: Option<Crop>,
) -> Result<Vec<f32>, MetricsError> {
    let region = check_inputs(test, reference, width, height, crop)?;
    Ok(region
        .indices(width)
        .map(|i| {
            let (t, r) = (test[i], reference[i]);
            if !t.iter().chain(&r).all(|c| c.is_finite()) {
                return f32::NAN;
            }
            let sum: f64 = (0..3)
                .map(|k| (f64::from(t[k]) - f64::from(r[k])).abs())
                .sum();
            (sum / 3.0) as f32
        })
        .collect())
}

/// Checks the buffer lengths and the crop; returns the region to compare.
fn check_inputs(
    test: &[[f32; 3]],
    reference: &[[f32; 3]],
    width: usize,
    height: usize,
    crop: Option<Crop>,
) -> Result<Crop, MetricsError> {
    let expected = width * height;
    for (which, len) in [("test", test.len()), ("reference", reference.len())] {
        if len != expected {
            return Err(MetricsError::Length {
                which,
                len,
                expected,
                width,
                height,
            });
        }
    }
    let region = crop.unwrap_or(Crop::full(width, height));
    region.check(width, height)?;
    Ok(region)
}

/// The nearest-rank `q`-quantile of `values` (not empty): the smallest value
/// with at least a fraction `q` of the values at or below it. Reorders `values`.
fn nearest_rank(values: &mut [f32], q: f64) -> f32 {
    let n = values.len();
    let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
    let (_, value, _) = values.select_nth_unstable_by(rank - 1, f32::total_cmp);
    *value
}

/// Serde for f64 that JSON cannot hold: NaN as `null`, infinities as the
/// strings `"inf"` and `"-inf"`; finite values as numbers.
pub(crate) mod nonfinite {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes `value`, spelling non-finite values as described above.
    pub fn serialize<S: Serializer>(value: &f64, serializer: S) -> Result<S::Ok, S::Error> {
        if value.is_finite() {
            serializer.serialize_f64(*value)
        } else if value.is_nan() {
            serializer.serialize_none()
        } else if *value > 0.0 {
            serializer.serialize_str("inf")
        } else {
            serializer.serialize_str("-inf")
        }
    }

    /// The JSON forms [`serialize`] writes.
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
        Null(()),
    }

    /// Reads a number, `null` (NaN), `"inf"`, `"-inf"` or `"nan"`.
    pub fn deserialize<'de, D: Deserializer<'de>>(deserializer: D) -> Result<f64, D::Error> {
        match Repr::deserialize(deserializer)? {
            Repr::Number(x) => Ok(x),
            Repr::Null(()) => Ok(f64::NAN),
            Repr::Text(s) => match s.as_str() {
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                "nan" => Ok(f64::NAN),
                _ => Err(serde::de::Error::custom(format!(
                    "expected a number, null, \"inf\" or \"-inf\", found \"{s}\""
                ))),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    #[test]
    fn two_pixel_images_by_hand() {
        // Test and reference, 2x1. Differences per value:
        // pixel 0: t = (0.5, 0, 1), r = (0.25, 0, 1)    -> d = (0.25, 0, 0)
        // pixel 1: t = (0, 2, 0.5), r = (0.5, 1, 0.5)   -> d = (-0.5, 1, 0)
        let test = [[0.5, 0.0, 1.0], [0.0, 2.0, 0.5]];
        let reference = [[0.25, 0.0, 1.0], [0.5, 1.0, 0.5]];
        let m = compute(&test, &reference, 2, 1, None).unwrap();

        let mse = (0.0625 + 0.25 + 1.0) / 6.0;
        assert_eq!((m.pixels, m.excluded_pixels), (2, 0));
        assert!(close(m.mse, mse), "{}", m.mse);
        assert!(close(m.rmse, mse.sqrt()));
        let rel = 0.0625 / (0.0625 + 0.01) + 0.25 / (0.25 + 0.01) + 1.0 / (1.0 + 0.01);
        assert!(close(m.rel_mse, rel / 6.0), "{}", m.rel_mse);
        assert!(close(m.mae, (0.25 + 0.5 + 1.0) / 6.0));
        // SMAPE terms: 2*0.25/0.75, 0 (both zero), 0, 2*0.5/0.5, 2*1/3, 0.
        let smape = (2.0 * 0.25 / 0.75 + 2.0 + 2.0 / 3.0) / 6.0;
        assert!(close(m.smape, smape), "{}", m.smape);
        assert!(close(m.psnr, 10.0 * (1.0 / mse).log10()));
        assert_eq!(m.max_abs_error, 1.0);
        // 6 values: rank ceil(0.99 * 6) = 6, the largest.
        assert_eq!(m.p99_abs_error, 1.0);
        assert_eq!(m.region, Crop::full(2, 1));
    }

    #[test]
    fn identical_images_have_zero_error_and_infinite_psnr() {
        let image = [[0.1, 0.2, 0.3], [0.0, 0.0, 0.0]];
        let m = compute(&image, &image, 2, 1, None).unwrap();
        assert_eq!(
            (m.mse, m.mae, m.smape, m.max_abs_error),
            (0.0, 0.0, 0.0, 0.0)
        );
        assert_eq!(m.psnr, f64::INFINITY);
    }

    #[test]
    fn p99_is_the_nearest_rank() {
        // 100 pixels with errors 0.01 .. 1.00 in the red channel only: 300
        // values, 200 of them 0. Rank ceil(0.99 * 300) = 297 -> the 97th
        // non-zero error, 0.97.
        let test: Vec<[f32; 3]> = (1..=100).map(|i| [i as f32 / 100.0, 0.0, 0.0]).collect();
        let reference = vec![[0.0; 3]; 100];
        let m = compute(&test, &reference, 10, 10, None).unwrap();
        assert_eq!(m.p99_abs_error, f64::from(0.97f32));
        assert_eq!(m.max_abs_error, 1.0);
    }

    #[test]
    fn non_finite_pixels_are_counted_and_excluded() {
        let nan = f32::NAN;
        let inf = f32::INFINITY;
        let test = [[nan, inf, 0.0], [0.5, 0.5, 0.5], [0.0; 3]];
        let reference = [[0.0; 3], [0.0; 3], [-inf, 0.0, 0.0]];
        let m = compute(&test, &reference, 3, 1, None).unwrap();
        assert_eq!(
            (m.test_nan, m.test_inf, m.reference_nan, m.reference_inf),
            (1, 1, 0, 1)
        );
        assert_eq!((m.pixels, m.excluded_pixels), (1, 2));
        assert!(close(m.mse, 0.25));
        assert!(m.mse.is_finite() && m.max_abs_error == 0.5);
    }

    #[test]
    fn all_excluded_gives_nan_metrics() {
        let m = compute(&[[f32::NAN; 3]], &[[0.0; 3]], 1, 1, None).unwrap();
        assert_eq!(m.pixels, 0);
        assert!(m.mse.is_nan() && m.psnr.is_nan() && m.p99_abs_error.is_nan());
    }

    #[test]
    fn crop_selects_the_rectangle() {
        // 3x2 images; the error is 1 only at (2, 1), 0 elsewhere.
        let mut test = vec![[0.0; 3]; 6];
        test[5] = [1.0; 3];
        let reference = vec![[0.0; 3]; 6];
        let whole = compute(&test, &reference, 3, 2, None).unwrap();
        assert!(close(whole.mse, 1.0 / 6.0));
        let crop = Crop {
            x: 1,
            y: 1,
            width: 2,
            height: 1,
        };
        let cropped = compute(&test, &reference, 3, 2, Some(crop)).unwrap();
        assert_eq!(cropped.pixels, 2);
        assert!(close(cropped.mse, 0.5));
        let away = Crop {
            x: 0,
            y: 0,
            width: 2,
            height: 2,
        };
        assert_eq!(
            compute(&test, &reference, 3, 2, Some(away)).unwrap().mse,
            0.0
        );

        let errors = per_pixel_error(&test, &reference, 3, 2, Some(crop)).unwrap();
        assert_eq!(errors, vec![0.0, 1.0]);

        for bad in [
            Crop {
                x: 2,
                y: 0,
                width: 2,
                height: 1,
            },
            Crop {
                x: 0,
                y: 2,
                width: 1,
                height: 1,
            },
            Crop {
                x: 0,
                y: 0,
                width: 0,
                height: 1,
            },
            Crop {
                x: usize::MAX,
                y: 0,
                width: 2,
                height: 1,
            },
        ] {
            assert!(matches!(
                compute(&test, &reference, 3, 2, Some(bad)),
                Err(MetricsError::CropOutOfBounds { .. })
            ));
        }
    }

    #[test]
    fn crop_parses_x_y_w_h() {
        assert_eq!(
            "1, 2,30,4".parse::<Crop>(),
            Ok(Crop {
                x: 1,
                y: 2,
                width: 30,
                height: 4
            })
        );
        for bad in ["1,2,3", "1,2,3,4,5", "a,b,c,d", "-1,0,1,1", "0,0,0,1", ""] {
            assert!(bad.parse::<Crop>().is_err(), "{bad}");
        }
    }

    #[test]
    fn length_mismatch_is_an_error() {
        let err = compute(&[[0.0; 3]], &[[0.0; 3]; 2], 1, 1, None).unwrap_err();
        assert!(err.to_string().contains("reference"), "{err}");
    }

    #[test]
    fn json_round_trips_nonfinite_values() {
        let image = [[0.25, 0.5, 1.0]];
        let mut m = compute(&image, &image, 1, 1, None).unwrap();
        m.rel_mse = f64::NAN;
        let json = serde_json::to_string(&m).unwrap();
        assert!(json.contains("\"psnr\":\"inf\""), "{json}");
        assert!(json.contains("\"rel_mse\":null"), "{json}");
        let back: Metrics = serde_json::from_str(&json).unwrap();
        assert_eq!(back.psnr, f64::INFINITY);
        assert!(back.rel_mse.is_nan());
        assert_eq!(back.mse, 0.0);
        assert_eq!(back.region, m.region);
    }
}
