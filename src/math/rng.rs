//! Counter-based randomness: every number is a pure function of
//! (seed, pixel, sample index, dimension), so a render is bit-identical for any thread count
//! and any split of the sample range into shards.

/// A 64-bit finaliser with good avalanche (Pelle Evensen's "moremur").
#[inline(always)]
pub fn mix64(mut x: u64) -> u64 {
    x ^= x >> 27;
    x = x.wrapping_mul(0x3C79_AC49_2BA7_B653);
    x ^= x >> 33;
    x = x.wrapping_mul(0x1C69_B3F7_4AC4_AE35);
    x ^= x >> 27;
    x
}

/// The random stream of one sample of one pixel; `dim` counts the numbers drawn so far.
#[derive(Clone, Debug)]
pub struct SampleRng {
    key: u64,
    dim: u64,
}

impl SampleRng {
    /// The stream of sample `sample` of pixel `pixel` (row-major index) under `seed`.
    pub fn new(seed: u64, pixel: u64, sample: u64) -> Self {
        let key =
            mix64(mix64(seed ^ 0x5EED_0000_0000_0000) ^ pixel.wrapping_mul(0x9E37_79B9_7F4A_7C15))
                ^ mix64(sample.wrapping_add(0xA076_1D64_78BD_642F));
        SampleRng {
            key: mix64(key),
            dim: 0,
        }
    }

    /// How many numbers have been drawn.
    pub fn dimension(&self) -> u64 {
        self.dim
    }

    #[inline(always)]
    fn next_u64(&mut self) -> u64 {
        let x = mix64(self.key ^ self.dim.wrapping_mul(0xD1B5_4A32_D192_ED03));
        self.dim += 1;
        x
    }

    /// A uniform number in [0, 1) with 53 random bits.
    #[inline(always)]
    pub fn f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A uniform number in [0, 1) with 24 random bits (never rounds up to 1).
    #[inline(always)]
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 * (1.0 / (1u32 << 24) as f32)
    }

    /// Two uniforms in [0, 1).
    #[inline(always)]
    pub fn f32x2(&mut self) -> [f32; 2] {
        [self.f32(), self.f32()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniforms_have_the_right_mean_and_variance() {
        // 1e5 draws: mean 1/2 with sd sqrt(1/12/n); variance 1/12.
        let n = 100_000;
        let mut r = SampleRng::new(7, 3, 11);
        let xs: Vec<f64> = (0..n).map(|_| r.f64()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let z = (mean - 0.5) / (1.0f64 / 12.0 / n as f64).sqrt();
        assert!(z.abs() < 4.0, "z = {z}");
        assert!((var - 1.0 / 12.0).abs() < 0.002, "var = {var}");
    }

    #[test]
    fn streams_differ_by_pixel_sample_and_seed_and_repeat_exactly() {
        let a: Vec<u64> = (0..4)
            .map(|d| SampleRng::new(1, 2, 3).clone().nth(d))
            .collect();
        let again: Vec<u64> = (0..4)
            .map(|d| SampleRng::new(1, 2, 3).clone().nth(d))
            .collect();
        assert_eq!(a, again);
        for (s, p, i) in [(2, 2, 3), (1, 3, 3), (1, 2, 4)] {
            let b: Vec<u64> = (0..4)
                .map(|d| SampleRng::new(s, p, i).clone().nth(d))
                .collect();
            assert_ne!(a, b);
        }
        // Adjacent streams are uncorrelated: correlation of first draws over many pixels.
        let n = 20_000;
        let (mut sxy, mut sx, mut sy) = (0.0, 0.0, 0.0);
        for p in 0..n {
            let x = SampleRng::new(0, p, 0).f64();
            let y = SampleRng::new(0, p + 1, 0).f64();
            sxy += x * y;
            sx += x;
            sy += y;
        }
        let nf = n as f64;
        let cov = sxy / nf - sx / nf * sy / nf;
        let corr = cov * 12.0;
        assert!((corr * nf.sqrt()).abs() < 4.0, "corr {corr}");
    }

    impl SampleRng {
        fn nth(mut self, d: usize) -> u64 {
            for _ in 0..d {
                self.next_u64();
            }
            self.next_u64()
        }
    }
}
