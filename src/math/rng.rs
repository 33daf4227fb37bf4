//! Counter-based randomness: every number is a pure function of
//! (seed, pixel, sample index, dimension), so a render is bit-identical for any thread count
//! and any split of the sample range into shards.
//!
//! Two kinds of stream (`[render] sampler`):
//! - **independent:** every number hashed from its coordinates;
//! - **sobol:** the first [`SOBOL_DIMENSIONS`] numbers of each sample come from padded,
//!   Owen-scrambled, shuffled Sobol' points (Burley 2020, by the `sobol_burley` crate),
//!   scrambled per pixel: in runs of four, each run the first four Sobol' dimensions under
//!   its own shuffle of the sample indices. The numbers after them are independent. Any
//!   2^k consecutive indices from a multiple of 2^k then stratify each number into 2^k
//!   intervals, the first two numbers of each run (the first run's are the pixel jitter)
//!   form a (0, k, 2)-net, and numbers of different runs are independent of each other. Each point is still uniform on its own, so
//!   every estimator stays unbiased; its error falls faster than 1 / sqrt(spp) wherever
//!   the integrand is not all noise (the pixel's edges, the first bounce's light).
//!   Samples from index [`SOBOL_SAMPLES`] on are independent.
//!
//! Where a path's numbers fall decides what the points stratify, so the integrator lays
//! them out (docs/PERFORMANCE.md, "The sampler's dimensions"): [`SampleRng::fit_in_run`]
//! keeps a continuation's numbers in one run of four; [`SampleRng::branch`] gives the
//! second branch of a split camera segment a stream and Sobol' runs of its own; and
//! [`SampleRng::side`] takes the choices whose count of numbers varies (tracking, the
//! shadow rays' roulette) off the stream, so they do not move the choices after them.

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

/// How the numbers of a sample are drawn (module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sampler {
    Independent,
    Sobol,
}

/// The numbers of a sample that come from its Sobol' points: the pixel jitter and the
/// first vertices' choices (more measured no better: docs/PERFORMANCE.md).
pub const SOBOL_DIMENSIONS: u32 = 16;

/// The first dimension of a sample's side stream ([`SampleRng::side`]): beyond every
/// branch's range (2^40 each).
const SIDE_BASE: u64 = 1 << 62;

/// The side stream's first Sobol' run: apart from every branch's (2^16 runs each).
const SIDE_RUN_BASE: u32 = 0xFFFE_0000;

/// The sample indices the Sobol' points cover (the crate's 16-bit index).
pub const SOBOL_SAMPLES: u64 = 1 << 16;

/// The first four dimensions of the Sobol' sequence at a bit-reversed index, as
/// `sobol_burley::parts::sobol_int4_rev(index_rev, 0)` gives them, by table. A point is the
/// xor of the direction numbers of its index's set bits (the crate takes the top 16 bits of
/// the reversed index), so it is the xor of two points: one of the index's top byte alone,
/// one of its second byte alone, each tabulated for all 256 values (8 KiB). The crate's
/// loop over the set bits ends after a varying count of steps, a mispredicted branch in
/// nearly every call: a fifth of the time of a render of surfaces was in it
/// (docs/PERFORMANCE.md, "The Sobol' points by table").
#[inline(always)]
fn sobol4_rev(index_rev: u32) -> [u32; 4] {
    static TABLE: std::sync::LazyLock<Box<[[[u32; 4]; 256]; 2]>> = std::sync::LazyLock::new(|| {
        let mut t = Box::new([[[0u32; 4]; 256]; 2]);
        for b in 0..256u32 {
            t[0][b as usize] = sobol_burley::parts::sobol_int4_rev(b << 24, 0).into();
            t[1][b as usize] = sobol_burley::parts::sobol_int4_rev(b << 16, 0).into();
        }
        t
    });
    let t = &**TABLE;
    let (a, b) = (
        t[0][(index_rev >> 24) as usize],
        t[1][((index_rev >> 16) & 0xFF) as usize],
    );
    [a[0] ^ b[0], a[1] ^ b[1], a[2] ^ b[2], a[3] ^ b[3]]
}

/// The random stream of one sample of one pixel; `dim` counts the numbers drawn so far.
#[derive(Clone, Debug)]
pub struct SampleRng {
    key: u64,
    dim: u64,
    /// The dimensions drawn from the Sobol' point (0: an independent stream), counted
    /// from `base`.
    sobol_dims: u32,
    /// The first dimension of the current branch (0 for the sample's own; `branch`).
    base: u64,
    /// The first Sobol' run of the current branch.
    run_base: u32,
    /// The side stream's next dimension (`side`).
    side_dim: u64,
    /// The sample index, bits reversed, as `sobol_burley::parts` takes it.
    sobol_index_rev: u32,
    /// The pixel's scrambling seed.
    sobol_seed: u32,
    /// The run of four numbers loaded in `run` (u32::MAX: none yet).
    run_id: u32,
    /// That run's four numbers, 32 bits of a fraction each.
    run: [u32; 4],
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
            sobol_dims: 0,
            base: 0,
            run_base: 0,
            side_dim: SIDE_BASE,
            sobol_index_rev: 0,
            sobol_seed: 0,
            run_id: u32::MAX,
            run: [0; 4],
        }
    }

    /// The stream of sample `sample` of pixel `pixel` under `seed`, drawn as `sampler`
    /// says. With [`Sampler::Sobol`] its numbers after the first [`SOBOL_DIMENSIONS`] (and
    /// all of them from sample [`SOBOL_SAMPLES`] on) are those of [`SampleRng::new`].
    pub fn for_sample(sampler: Sampler, seed: u64, pixel: u64, sample: u64) -> Self {
        let mut r = SampleRng::new(seed, pixel, sample);
        if sampler == Sampler::Sobol && sample < SOBOL_SAMPLES {
            let pixel_seed = mix64(
                mix64(seed ^ 0x50B0_1000_0000_0000) ^ pixel.wrapping_mul(0xC2B2_AE3D_27D4_EB4F),
            );
            r.sobol_seed = (pixel_seed >> 32) as u32;
            r.sobol_index_rev = (sample as u32).reverse_bits();
            r.sobol_dims = SOBOL_DIMENSIONS;
        }
        r
    }

    /// Run `k` of the sample's padded Sobol' points: four numbers, 32 bits of a fraction
    /// each, the first four dimensions of the Sobol' sequence under a shuffle of the sample
    /// indices of the run's own (a nested scramble, which keeps every aligned run of 2^k
    /// indices a run of 2^k points), each number under a scramble of its own. One sequence
    /// over many dimensions would pair dimensions whose 2-D projections are poor: its
    /// (105, 226) integrated a smooth function 5 times worse than independent numbers at
    /// 256 samples (a test below).
    #[inline]
    fn sobol_run(&self, k: u32) -> [u32; 4] {
        use sobol_burley::parts::{hash, owen_scramble_rev};
        const LANE: [u32; 4] = [0x912F_69BA, 0x174F_18AB, 0x691E_72CA, 0xB40C_C1B8];
        let run_seed = hash(self.sobol_seed ^ hash(k.wrapping_add(0x9E37_79B9)));
        let index = owen_scramble_rev(self.sobol_index_rev, run_seed);
        let sobol = sobol4_rev(index);
        // The scrambles lane by lane: the baseline x86-64 target has no 32-bit lane
        // multiply, and emulating it cost more than four scalar ones.
        std::array::from_fn(|j| {
            owen_scramble_rev(sobol[j], hash(run_seed ^ LANE[j])).reverse_bits()
        })
    }

    /// How many numbers have been drawn (in the current branch).
    pub fn dimension(&self) -> u64 {
        self.dim - self.base
    }

    /// Makes the next `n` numbers (at most four) share one run of four: skips to the start
    /// of the next run if they would straddle two. They then come from one Sobol' point,
    /// so a choice made of several of them (which technique draws a continuation, and its
    /// direction) is stratified jointly; numbers that already fit stay where they are,
    /// with those drawn before them in their run (a collision's distance and the
    /// direction after it). Each number skipped is never drawn, so estimators stay
    /// unbiased.
    #[inline(always)]
    pub fn fit_in_run(&mut self, n: u64) {
        debug_assert!(n <= 4);
        let rel = self.dim - self.base;
        if (rel & 3) + n > 4 {
            self.dim = self.base + ((rel + 3) & !3);
        }
    }

    /// Runs `f` on the sample's side stream: numbers from a range of dimensions of their
    /// own, which the stream's count does not see, the first [`SOBOL_DIMENSIONS`] of them
    /// from Sobol' runs of their own (as a branch's). For the choices whose count of
    /// numbers varies from sample to sample (a shadow ray's roulette, which plays only
    /// below its scale; ratio and delta tracking's steps): drawn from the stream, each
    /// would move every later choice to another dimension in some samples, so that the
    /// Sobol' points no longer stratify those choices over the pixel's samples. Every
    /// number stays uniform and each dimension is drawn once, so estimators stay
    /// unbiased.
    #[inline(always)]
    pub fn side<R>(&mut self, f: impl FnOnce(&mut SampleRng) -> R) -> R {
        let (dim, base, run_base) = (self.dim, self.base, self.run_base);
        self.dim = self.side_dim;
        self.base = SIDE_BASE;
        self.run_base = SIDE_RUN_BASE;
        let r = f(self);
        self.side_dim = self.dim;
        self.dim = dim;
        self.base = base;
        self.run_base = run_base;
        r
    }

    /// Restarts the stream as branch `b` (at least 1) of the sample: numbers from a range
    /// of dimensions that neither the sample's own stream nor another branch reaches (2^40
    /// each), the first [`SOBOL_DIMENSIONS`] of them from Sobol' runs of the branch's own.
    /// A path that splits follows its second branch from here, so that branch's first
    /// choices are stratified over the pixel's samples as the first branch's are, instead
    /// of falling past the Sobol' dimensions the first branch used up. Every number stays
    /// uniform and each dimension is drawn once, so estimators stay unbiased.
    pub fn branch(&mut self, b: u32) {
        debug_assert!(b >= 1);
        self.base = u64::from(b) << 40;
        self.dim = self.base;
        self.run_base = b << 16;
        self.run_id = u32::MAX;
    }

    #[inline(always)]
    fn next_u64(&mut self) -> u64 {
        let mut x = mix64(self.key ^ self.dim.wrapping_mul(0xD1B5_4A32_D192_ED03));
        let rel = self.dim - self.base;
        if rel < u64::from(self.sobol_dims) {
            let k = (rel >> 2) as u32 + self.run_base;
            if k != self.run_id {
                self.run = self.sobol_run(k);
                self.run_id = k;
            }
            // The point's coordinate in the high bits; the independent low bits place the
            // number uniformly inside the point's 2^-32 interval.
            let v = self.run[(rel & 3) as usize];
            x = (u64::from(v) << 32) | (x & 0xFFFF_FFFF);
        }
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
    fn the_sobol_table_gives_the_crates_points_bit_for_bit() {
        // Every 16-bit index the crate reads, under low bits that it ignores.
        for i in 0..=u16::MAX as u32 {
            let index_rev = (i << 16) | (mix64(u64::from(i)) as u32 & 0xFFFF);
            let crate_point: [u32; 4] = sobol_burley::parts::sobol_int4_rev(index_rev, 0).into();
            assert_eq!(
                sobol4_rev(index_rev),
                crate_point,
                "index_rev {index_rev:#010x}"
            );
        }
    }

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

    /// The numbers of samples `samples` of one pixel in dimensions `dims`, Sobol' streams.
    fn sobol_points(pixel: u64, samples: std::ops::Range<u64>, dims: &[u64]) -> Vec<Vec<f64>> {
        samples
            .map(|s| {
                let mut r = SampleRng::for_sample(Sampler::Sobol, 3, pixel, s);
                let mut out = vec![0.0; dims.len()];
                for d in 0..=*dims.iter().max().unwrap() {
                    let x = r.f64();
                    if let Some(k) = dims.iter().position(|&e| e == d) {
                        out[k] = x;
                    }
                }
                out
            })
            .collect()
    }

    #[test]
    fn sobol_jitter_is_a_0_k_2_net_for_every_aligned_power_of_two_run() {
        // 2^k points of dims 0 and 1 from an aligned run of indices: every box of
        // 2^a x 2^(k-a) cells holds exactly one point. Independent numbers fail this at
        // once (the chance that 256 of them fill 256 cells is 256!/256^256).
        for (pixel, start, k) in [(0u64, 0u64, 8u32), (17, 256, 8), (5, 0, 10), (9, 3072, 10)] {
            let n = 1u64 << k;
            let pts = sobol_points(pixel, start..start + n, &[0, 1]);
            for a in 0..=k {
                let (nx, ny) = (1u64 << a, 1u64 << (k - a));
                let mut seen = vec![false; n as usize];
                for p in &pts {
                    let (i, j) = ((p[0] * nx as f64) as u64, (p[1] * ny as f64) as u64);
                    let cell = (i * ny + j) as usize;
                    assert!(
                        !seen[cell],
                        "pixel {pixel}, run {start}, box {nx}x{ny}: two points"
                    );
                    seen[cell] = true;
                }
            }
        }
        let mut r = SampleRng::new(3, 0, 0);
        let mut cells = [false; 256];
        let filled = (0..256)
            .filter(|_| {
                let c = (r.f64() * 16.0) as usize * 16 + (r.f64() * 16.0) as usize;
                !std::mem::replace(&mut cells[c], true)
            })
            .count();
        assert!(
            filled < 200,
            "independent points filled {filled} of 256 cells"
        );
    }

    #[test]
    fn sobol_stratifies_every_dimension_it_covers() {
        // Each of the first SOBOL_DIMENSIONS numbers, over 2^9 consecutive samples: one per
        // interval of 1/512.
        let dims: Vec<u64> = vec![2, 3, 4, 7, 9, 14, u64::from(SOBOL_DIMENSIONS) - 1];
        let n = 512;
        let pts = sobol_points(11, 512..512 + n, &dims);
        for (k, d) in dims.iter().enumerate() {
            let mut seen = vec![false; n as usize];
            for p in &pts {
                let cell = (p[k] * n as f64) as usize;
                assert!(!seen[cell], "dimension {d}: two samples in interval {cell}");
                seen[cell] = true;
            }
        }
    }

    #[test]
    fn sobol_streams_are_independent_beyond_their_dimensions_and_samples() {
        let nth = |sampler, s, d| SampleRng::for_sample(sampler, 4, 6, s).nth(d);
        let covered = SOBOL_DIMENSIONS as usize;
        for d in [covered, covered + 1, covered + 40] {
            assert_eq!(nth(Sampler::Sobol, 5, d), nth(Sampler::Independent, 5, d));
        }
        for d in [0, 1, 2, covered - 1] {
            assert_ne!(nth(Sampler::Sobol, 5, d), nth(Sampler::Independent, 5, d));
            let s = SOBOL_SAMPLES + 3;
            assert_eq!(nth(Sampler::Sobol, s, d), nth(Sampler::Independent, s, d));
        }
        // The independent sampler is SampleRng::new.
        assert_eq!(
            nth(Sampler::Independent, 5, 3),
            SampleRng::new(4, 6, 5).nth(3)
        );
    }

    #[test]
    fn sobol_points_are_uniform_and_scrambled_apart_from_pixel_to_pixel() {
        // One sample index over many pixels: each pixel's own scramble makes the numbers
        // uniform (mean 1/2, variance 1/12) and uncorrelated between neighbours; one
        // scramble for all would give the same number everywhere.
        let n = 20_000u64;
        for (s, d) in [(0u64, 0u64), (1, 1), (6, 2), (100, 13)] {
            let xs: Vec<f64> = (0..=n)
                .map(|p| {
                    let mut r = SampleRng::for_sample(Sampler::Sobol, 9, p, s);
                    (0..d).for_each(|_| {
                        r.f64();
                    });
                    r.f64()
                })
                .collect();
            let nf = n as f64;
            let mean = xs[..n as usize].iter().sum::<f64>() / nf;
            let var = xs[..n as usize]
                .iter()
                .map(|x| (x - mean).powi(2))
                .sum::<f64>()
                / nf;
            let z = (mean - 0.5) / (1.0f64 / 12.0 / nf).sqrt();
            assert!(z.abs() < 4.0, "sample {s} dim {d}: z = {z}");
            assert!(
                (var - 1.0 / 12.0).abs() < 0.003,
                "sample {s} dim {d}: var = {var}"
            );
            let corr = 12.0 * (xs.windows(2).map(|w| w[0] * w[1]).sum::<f64>() / nf - mean * mean);
            assert!(
                (corr * nf.sqrt()).abs() < 4.0,
                "sample {s} dim {d}: corr {corr}"
            );
        }
    }

    #[test]
    fn sobol_integrates_a_smooth_pixel_far_better_than_independent_samples() {
        // f(x, y) = exp(x y) over the unit square, 256 samples per pixel, 400 pixels:
        // unbiased (the mean of the estimates within 4 standard errors of the exact
        // integral), and the estimates' variance far below the independent estimator's
        // sigma^2 / 256 (for a smooth integrand scrambled nets give about N^-3).
        let exact = 1.317_902_151_454_403_8; // sum_k 1 / (k! (k + 1)^2)
        let sigma2 = {
            // E[f^2] - I^2 with E[f^2] = sum_k 2^k / (k! (k + 1)^2).
            let (mut e2, mut term) = (0.0, 1.0);
            for k in 0..40 {
                if k > 0 {
                    term *= 2.0 / f64::from(k);
                }
                e2 += term / f64::from((k + 1) * (k + 1));
            }
            e2 - exact * exact
        };
        let (n, pixels) = (256u64, 400u64);
        let est: Vec<f64> = (0..pixels)
            .map(|p| {
                (0..n)
                    .map(|s| {
                        let mut r = SampleRng::for_sample(Sampler::Sobol, 1, p, s);
                        (r.f64() * r.f64()).exp()
                    })
                    .sum::<f64>()
                    / n as f64
            })
            .collect();
        let mean = est.iter().sum::<f64>() / pixels as f64;
        let var = est.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / (pixels - 1) as f64;
        let z = (mean - exact) / (var / pixels as f64).sqrt();
        assert!(z.abs() < 4.0, "mean {mean} against {exact}: z = {z}");
        let iid = sigma2 / n as f64;
        assert!(
            var < iid / 100.0,
            "variance {var:e} against independent {iid:e}"
        );
    }

    #[test]
    fn no_two_dimensions_integrate_worse_than_independent_numbers() {
        // exp(x y) over pairs of dimensions (x, y), 256 samples per pixel, 32 pixels: the
        // RMSE against the exact integral, over the independent estimator's sqrt(sigma^2 /
        // 256). Every pair within a run of four comes from the first four Sobol'
        // dimensions: far better than independent. Pairs across runs are independently
        // shuffled: no worse (1.6 is 4 standard deviations of a chi-square with 32 degrees
        // of freedom). One sequence over all 256 dimensions failed this: (105, 226) gave
        // 5.1 (the padding's reason).
        let exact = 1.317_902_151_454_403_8;
        let iid = (0.105_069_7_f64 / 256.0).sqrt(); // sigma^2 of exp(x y): E[f^2] - I^2
        // The construction over 256 numbers, though the stream uses the first
        // SOBOL_DIMENSIONS of them.
        let dims = 256usize;
        let (n, pixels) = (256usize, 32u64);
        let draws: Vec<Vec<f64>> = (0..pixels)
            .flat_map(|p| {
                (0..n as u64).map(move |s| {
                    let r = SampleRng::for_sample(Sampler::Sobol, 1, p, s);
                    (0..dims as u32)
                        .map(|d| f64::from(r.sobol_run(d / 4)[(d % 4) as usize]) / 2f64.powi(32))
                        .collect()
                })
            })
            .collect();
        let ratio = |d: usize, e: usize| {
            let se: f64 = draws
                .chunks(n)
                .map(|px| {
                    let est = px.iter().map(|x| (x[d] * x[e]).exp()).sum::<f64>() / n as f64;
                    (est - exact).powi(2)
                })
                .sum();
            (se / pixels as f64).sqrt() / iid
        };
        let mut pairs: Vec<(usize, usize)> = (0..dims - 1).map(|d| (d, d + 1)).collect();
        pairs.extend(
            (0..dims)
                .map(|d| (d, (7 * d + 3) % dims))
                .filter(|(d, e)| d != e),
        );
        pairs.extend([(105, 226), (0, 255), (2, 130)]);
        for (d, e) in pairs {
            let r = ratio(d, e);
            if d / 4 == e / 4 {
                assert!(
                    r < 0.25,
                    "dimensions {d} and {e} of one run: {r:.2} of independent"
                );
            } else {
                assert!(r < 1.6, "dimensions {d} and {e}: {r:.2} of independent");
            }
        }
    }

    #[test]
    fn a_group_fitted_in_a_run_comes_from_one_point_and_a_fitting_one_stays() {
        // Where the group lands: in place when it fits in what is left of the run, else
        // at the next run's start.
        for drawn in 0..9u64 {
            for n in 1..=4u64 {
                let mut r = SampleRng::for_sample(Sampler::Sobol, 1, 2, 3);
                (0..drawn).for_each(|_| {
                    r.f64();
                });
                r.fit_in_run(n);
                let at = r.dimension();
                let expect = if drawn % 4 + n <= 4 {
                    drawn
                } else {
                    drawn.div_ceil(4) * 4
                };
                assert_eq!(at, expect, "{drawn} drawn, a group of {n}");
            }
        }
        // After three numbers, a pair fitted in a run is a (0, 8, 2)-net over 256 samples;
        // drawn where it was (numbers 3 and 4, two runs) it is not: independent pairs
        // fill some 160 of the 256 cells.
        let cells_filled = |fit: bool| {
            let mut seen = [false; 256];
            for s in 0..256u64 {
                let mut r = SampleRng::for_sample(Sampler::Sobol, 1, 9, s);
                (0..3).for_each(|_| {
                    r.f64();
                });
                if fit {
                    r.fit_in_run(2);
                }
                let (x, y) = (r.f64(), r.f64());
                seen[(x * 16.0) as usize * 16 + (y * 16.0) as usize] = true;
            }
            seen.iter().filter(|&&c| c).count()
        };
        assert_eq!(cells_filled(true), 256);
        assert!(cells_filled(false) < 220, "{}", cells_filled(false));
    }

    #[test]
    fn a_branch_draws_sobol_points_of_its_own_apart_from_the_samples_stream() {
        // After `branch`, the count restarts and the first two numbers are again a
        // (0, 8, 2)-net over an aligned run of 256 samples, although the sample's own
        // stream has already drawn 20 numbers (without the branch they would be numbers
        // 20 and 21: independent, and no net).
        let (n, pixel) = (256u64, 7u64);
        let pts: Vec<(f64, f64)> = (0..n)
            .map(|s| {
                let mut r = SampleRng::for_sample(Sampler::Sobol, 2, pixel, s);
                (0..20).for_each(|_| {
                    r.f64();
                });
                r.branch(1);
                assert_eq!(r.dimension(), 0);
                (r.f64(), r.f64())
            })
            .collect();
        for a in 0..=8 {
            let (nx, ny) = (1u64 << a, 1u64 << (8 - a));
            let mut seen = vec![false; n as usize];
            for &(x, y) in &pts {
                let cell = ((x * nx as f64) as u64 * ny + (y * ny as f64) as u64) as usize;
                assert!(!seen[cell], "box {nx}x{ny}: two points");
                seen[cell] = true;
            }
        }
        // No number of the branch is one of the sample's own (the same dimension drawn
        // twice would correlate the two branches), within and past the Sobol' window.
        let covered = SOBOL_DIMENSIONS as usize;
        for s in [0u64, 5, 300] {
            let own: Vec<u64> = (0..3 * covered)
                .map(|d| SampleRng::for_sample(Sampler::Sobol, 2, pixel, s).nth(d))
                .collect();
            let mut r = SampleRng::for_sample(Sampler::Sobol, 2, pixel, s);
            r.branch(1);
            for d in 0..3 * covered {
                let x = r.next_u64();
                assert!(
                    !own.contains(&x),
                    "sample {s}: the branch's number {d} is the stream's"
                );
            }
        }
        // The branch's first number and the stream's first are independent: exp(x y) over
        // them, 256 samples in each of 32 pixels, integrates no worse than independent
        // numbers do (1.6: as in the test above). Were the branch's first run the
        // stream's again, x = y: the estimates would tend to the integral of exp(x^2),
        // 1.46, some 7 times independent's RMSE away.
        let exact = 1.317_902_151_454_403_8;
        let iid = (0.105_069_7_f64 / 256.0).sqrt();
        let se: f64 = (0..32u64)
            .map(|p| {
                let est = (0..n)
                    .map(|s| {
                        let mut r = SampleRng::for_sample(Sampler::Sobol, 2, p, s);
                        let x = r.f64();
                        r.branch(1);
                        (x * r.f64()).exp()
                    })
                    .sum::<f64>()
                    / n as f64;
                (est - exact).powi(2)
            })
            .sum();
        let ratio = (se / 32.0).sqrt() / iid;
        assert!(ratio < 1.6, "{ratio:.2} of independent");
    }

    #[test]
    fn side_draws_leave_the_stream_as_it_was_and_are_numbers_of_their_own() {
        // The stream's numbers with side draws between them (a varying count, as tracking
        // and the roulette draw) are its numbers without, in the sample's stream and in a
        // branch, within and past the Sobol' window and past the Sobol' samples.
        for s in [0u64, 7, SOBOL_SAMPLES + 3] {
            for branch in [None, Some(1)] {
                let start = || {
                    let mut r = SampleRng::for_sample(Sampler::Sobol, 3, 5, s);
                    if let Some(b) = branch {
                        r.branch(b);
                    }
                    r
                };
                let plain: Vec<u64> = (0..40).map(|d| start().nth(d)).collect();
                let (mut r, mut side) = (start(), Vec::new());
                for d in 0..40u64 {
                    for _ in 0..d % 3 {
                        side.push(r.side(|r| r.next_u64()));
                    }
                    assert_eq!(r.dimension(), d);
                    assert_eq!(r.next_u64(), plain[d as usize], "sample {s}, number {d}");
                }
                // None of the side's numbers is one of the stream's, and none repeats.
                let mut seen = side.clone();
                seen.sort_unstable();
                seen.dedup();
                assert_eq!(seen.len(), side.len(), "sample {s}: a side number repeats");
                assert!(side.iter().all(|x| !plain.contains(x)), "sample {s}");
            }
        }
        // The side's first two numbers over an aligned run of 256 samples are a
        // (0, 8, 2)-net (Sobol' runs of its own), whatever the stream drew before; after
        // 20 side numbers they are independent (some 160 of 256 cells filled).
        let cells_filled = |skip: usize| {
            let mut seen = [false; 256];
            for s in 0..256u64 {
                let mut r = SampleRng::for_sample(Sampler::Sobol, 4, 11, s);
                (0..(s % 7)).for_each(|_| {
                    r.f64();
                });
                let (x, y) = r.side(|r| {
                    (0..skip).for_each(|_| {
                        r.f64();
                    });
                    (r.f64(), r.f64())
                });
                seen[(x * 16.0) as usize * 16 + (y * 16.0) as usize] = true;
            }
            seen.iter().filter(|&&c| c).count()
        };
        assert_eq!(cells_filled(0), 256);
        assert!(cells_filled(20) < 220, "{}", cells_filled(20));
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
