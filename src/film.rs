//! Accumulation: per pixel f64 mean, M2 (sum of squared deviations) and count, updated one
//! sample at a time (Welford) and merged exactly between shards (Chan et al.).

/// Running mean and M2 of one scalar.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Welford {
    pub n: u64,
    pub mean: f64,
    pub m2: f64,
}

impl Welford {
    #[inline]
    pub fn add(&mut self, x: f64) {
        self.n += 1;
        let d = x - self.mean;
        self.mean += d / self.n as f64;
        self.m2 += d * (x - self.mean);
    }

    pub fn mean(&self) -> f64 {
        self.mean
    }

    /// The sample variance (n - 1 in the denominator); 0 below two samples.
    pub fn var(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            self.m2 / (self.n - 1) as f64
        }
    }

    /// The variance of the mean: var / n; 0 below two samples.
    pub fn var_of_mean(&self) -> f64 {
        if self.n < 2 {
            0.0
        } else {
            self.var() / self.n as f64
        }
    }

    /// Chan's pairwise combination: exactly the statistics of the union of both sample sets.
    pub fn merge(&self, o: &Welford) -> Welford {
        let n = self.n + o.n;
        if n == 0 {
            return Welford::default();
        }
        let (na, nb) = (self.n as f64, o.n as f64);
        let d = o.mean - self.mean;
        Welford {
            n,
            mean: self.mean + d * nb / n as f64,
            m2: self.m2 + o.m2 + d * d * na * nb / n as f64,
        }
    }
}

/// One pixel's running statistics of R, G, B (one count: every sample has all three).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelStats {
    pub n: u64,
    pub mean: [f64; 3],
    pub m2: [f64; 3],
}

impl PixelStats {
    #[inline]
    pub fn add(&mut self, x: [f64; 3]) {
        self.n += 1;
        let inv = 1.0 / self.n as f64;
        for c in 0..3 {
            let d = x[c] - self.mean[c];
            self.mean[c] += d * inv;
            self.m2[c] += d * (x[c] - self.mean[c]);
        }
    }

    /// The variance of the pixel mean per channel (0 below two samples).
    pub fn var_of_mean(&self) -> [f64; 3] {
        if self.n < 2 {
            return [0.0; 3];
        }
        let k = 1.0 / ((self.n - 1) as f64 * self.n as f64);
        self.m2.map(|m| m * k)
    }

    /// Chan's pairwise merge.
    pub fn merge(&self, o: &PixelStats) -> PixelStats {
        let mut out = PixelStats {
            n: self.n + o.n,
            ..Default::default()
        };
        for c in 0..3 {
            let a = Welford {
                n: self.n,
                mean: self.mean[c],
                m2: self.m2[c],
            };
            let b = Welford {
                n: o.n,
                mean: o.mean[c],
                m2: o.m2[c],
            };
            let m = a.merge(&b);
            out.mean[c] = m.mean;
            out.m2[c] = m.m2;
        }
        out
    }
}

/// The image being accumulated, row-major, row 0 at the top.
#[derive(Clone, Debug)]
pub struct Film {
    pub width: usize,
    pub height: usize,
    pub pixels: Vec<PixelStats>,
}

impl Film {
    pub fn new(width: usize, height: usize) -> Film {
        Film {
            width,
            height,
            pixels: vec![PixelStats::default(); width * height],
        }
    }

    /// The mean colour of every pixel, f32.
    pub fn color(&self) -> Vec<[f32; 3]> {
        self.pixels
            .iter()
            .map(|p| p.mean.map(|m| m as f32))
            .collect()
    }

    /// The variance of every pixel mean, f32.
    pub fn variance(&self) -> Vec<[f32; 3]> {
        self.pixels
            .iter()
            .map(|p| p.var_of_mean().map(|v| v as f32))
            .collect()
    }

    pub fn sample_count(&self) -> Vec<f32> {
        self.pixels.iter().map(|p| p.n as f32).collect()
    }
}

/// How converged a film is: the relative standard error of each pixel mean,
/// sqrt(mean of the channels' variances of the mean) / (mean of the channels), with pixels
/// darker than 1% of the image's mean measured against that floor instead (a black pixel has
/// no relative error to speak of).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Convergence {
    pub median: f64,
    pub p99: f64,
    pub max: f64,
    /// The fraction of pixels at or below 1%.
    pub within_1_percent: f64,
}

impl Film {
    /// The relative standard error per pixel (see [`Convergence`]).
    pub fn relative_errors(&self) -> Vec<f64> {
        let means: Vec<f64> = self
            .pixels
            .iter()
            .map(|p| (p.mean[0] + p.mean[1] + p.mean[2]) / 3.0)
            .collect();
        let image_mean = means.iter().sum::<f64>() / means.len().max(1) as f64;
        let floor = (0.01 * image_mean).max(f64::MIN_POSITIVE);
        self.pixels
            .iter()
            .zip(&means)
            .map(|(p, m)| {
                let v = p.var_of_mean();
                ((v[0] + v[1] + v[2]) / 3.0).sqrt() / m.max(floor)
            })
            .collect()
    }

    /// Median, 99th percentile and maximum of the relative standard errors.
    pub fn convergence(&self) -> Convergence {
        let mut e = self.relative_errors();
        if e.is_empty() {
            return Convergence::default();
        }
        e.sort_by(f64::total_cmp);
        let at = |q: f64| e[((e.len() - 1) as f64 * q).round() as usize];
        Convergence {
            median: at(0.5),
            p99: at(0.99),
            max: e[e.len() - 1],
            within_1_percent: e.iter().filter(|&&x| x <= 0.01).count() as f64 / e.len() as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn welford_matches_two_pass_and_merges_exactly() {
        let xs: Vec<f64> = (0..1000)
            .map(|i| ((i * 7919) % 1000) as f64 * 1e-3 + 1e6)
            .collect();
        let mut w = Welford::default();
        xs.iter().for_each(|&x| w.add(x));
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (xs.len() - 1) as f64;
        assert!((w.mean() - mean).abs() < 1e-9);
        assert!((w.var() - var).abs() < 1e-9 * var);
        let (mut a, mut b) = (Welford::default(), Welford::default());
        xs[..313].iter().for_each(|&x| a.add(x));
        xs[313..].iter().for_each(|&x| b.add(x));
        let m = a.merge(&b);
        assert_eq!(m.n, w.n);
        assert!((m.mean - w.mean).abs() < 1e-9 && (m.m2 - w.m2).abs() < 1e-9 * w.m2);
        assert_eq!(a.merge(&Welford::default()), a);
    }
}
