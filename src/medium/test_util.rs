//! Test helpers for the medium and fog maths: a seeded generator, adaptive
//! Gauss-Kronrod quadrature, chi-square and z statistics.

/// SplitMix64: a small seeded generator of uniforms in [0, 1).
pub struct Rng(u64);

impl Rng {
    /// A generator with the given seed.
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next uniform in [0, 1), 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// A unit vector uniform on the sphere.
    pub fn unit_vector(&mut self) -> glam::DVec3 {
        let z = 2.0 * self.uniform() - 1.0;
        let phi = std::f64::consts::TAU * self.uniform();
        let r = (1.0 - z * z).sqrt();
        glam::DVec3::new(r * phi.cos(), z, r * phi.sin())
    }

    /// A closure drawing from this generator, the shape the medium code takes.
    pub fn closure(&mut self) -> impl FnMut() -> f64 + '_ {
        move || self.uniform()
    }
}

// Kronrod 15-point nodes and weights, Gauss 7-point weights (QUADPACK qk15)
const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_18,
    0.140_653_259_715_525_92,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_83,
];
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// One Gauss-Kronrod 7-15 panel: (Kronrod estimate, error estimate), the error scaled as QUADPACK's qk15 does
/// (`|K - G|` alone overstates the Kronrod rule's error by orders of magnitude on smooth integrands).
fn gk15(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64) -> (f64, f64) {
    let c = 0.5 * (a + b);
    let h = 0.5 * (b - a);
    let fc = f(c);
    let mut values = [(0.0, 0.0); 7];
    let mut k = WGK[7] * fc;
    let mut g = WG[3] * fc;
    for (j, value) in values.iter_mut().enumerate() {
        let x = h * XGK[j];
        *value = (f(c - x), f(c + x));
        let s = value.0 + value.1;
        k += WGK[j] * s;
        if j % 2 == 1 {
            g += WG[j / 2] * s;
        }
    }
    // resasc: the integral of |f - mean|, the scale of the error
    let mean = 0.5 * k;
    let mut asc = WGK[7] * (fc - mean).abs();
    for (j, &(f1, f2)) in values.iter().enumerate() {
        asc += WGK[j] * ((f1 - mean).abs() + (f2 - mean).abs());
    }
    let asc = asc * h.abs();
    let mut err = ((k - g) * h).abs();
    if asc != 0.0 && err != 0.0 {
        err = asc * (200.0 * err / asc).powf(1.5).min(1.0);
    }
    (k * h, err)
}

/// Globally adaptive Gauss-Kronrod quadrature of f over a finite [a, b] to a relative tolerance.
pub fn integrate(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, rel_tol: f64) -> f64 {
    assert!(a.is_finite() && b.is_finite(), "finite interval only");
    if a == b {
        return 0.0;
    }
    /// A panel ordered by its error estimate.
    struct Panel(f64, f64, f64, f64);
    impl PartialEq for Panel {
        fn eq(&self, other: &Self) -> bool {
            self.3 == other.3
        }
    }
    impl Eq for Panel {}
    impl PartialOrd for Panel {
        fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(other))
        }
    }
    impl Ord for Panel {
        fn cmp(&self, other: &Self) -> std::cmp::Ordering {
            self.3.total_cmp(&other.3)
        }
    }
    let (v, e) = gk15(&mut f, a, b);
    let mut panels = std::collections::BinaryHeap::from([Panel(a, b, v, e)]);
    let (mut total, mut err) = (v, e);
    for i in 0..50_000 {
        if i % 64 == 63 {
            // Refresh the running sums against drift
            total = panels.iter().map(|p| p.2).sum();
            err = panels.iter().map(|p| p.3).sum();
        }
        if err <= rel_tol * total.abs() || err == 0.0 {
            break;
        }
        let Panel(pa, pb, pv, pe) = panels.pop().unwrap();
        let m = 0.5 * (pa + pb);
        let (v1, e1) = gk15(&mut f, pa, m);
        let (v2, e2) = gk15(&mut f, m, pb);
        total += v1 + v2 - pv;
        err += e1 + e2 - pe;
        panels.push(Panel(pa, m, v1, e1));
        panels.push(Panel(m, pb, v2, e2));
    }
    // Neumaier-compensated sum of the panels
    let (mut sum, mut comp) = (0.0f64, 0.0f64);
    for p in &panels {
        let t = sum + p.2;
        comp += if sum.abs() >= p.2.abs() {
            (sum - t) + p.2
        } else {
            (p.2 - t) + sum
        };
        sum = t;
    }
    sum + comp
}

/// Integral of f over [a, inf) by the substitution t = a + x / (1 - x), x in [0, 1).
pub fn integrate_to_infinity(mut f: impl FnMut(f64) -> f64, a: f64, rel_tol: f64) -> f64 {
    integrate(
        |x| {
            let w = 1.0 - x;
            f(a + x / w) / (w * w)
        },
        0.0,
        1.0,
        rel_tol,
    )
}

/// Pearson's chi-square statistic and degrees of freedom, merging neighbouring bins until each expects >= 5.
pub fn chi_square(observed: &[f64], expected: &[f64]) -> (f64, usize) {
    assert_eq!(observed.len(), expected.len());
    let (mut stat, mut bins) = (0.0, 0usize);
    let (mut o, mut e) = (0.0, 0.0);
    for (&oi, &ei) in observed.iter().zip(expected) {
        assert!(ei >= 0.0);
        if ei == 0.0 {
            assert_eq!(oi, 0.0, "a sample fell where the pdf is zero");
        }
        o += oi;
        e += ei;
        if e >= 5.0 {
            stat += (o - e) * (o - e) / e;
            bins += 1;
            o = 0.0;
            e = 0.0;
        }
    }
    if e > 0.0 || o > 0.0 {
        // Fold the remainder into the statistic as one more bin
        assert!(e > 0.0, "samples where nothing was expected");
        stat += (o - e) * (o - e) / e;
        bins += 1;
    }
    (stat, bins.saturating_sub(1))
}

/// The chi-square quantile at upper-tail probability 1e-5 (Wilson-Hilferty).
pub fn chi_square_limit(df: usize) -> f64 {
    let k = df as f64;
    let z = 4.265; // standard normal quantile of 1 - 1e-5
    let c = 2.0 / (9.0 * k);
    k * (1.0 - c + z * c.sqrt()).powi(3)
}

/// Asserts a histogram matches expected counts under a chi-square test.
pub fn assert_chi_square(observed: &[f64], expected: &[f64], what: &str) {
    let (stat, df) = chi_square(observed, expected);
    assert!(df >= 3, "{what}: too few bins ({df})");
    let limit = chi_square_limit(df);
    assert!(
        stat < limit,
        "{what}: chi-square {stat:.1} > {limit:.1} at df {df}"
    );
}

/// Mean and standard error of the mean of the samples.
pub fn mean_and_stderr(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadrature_is_accurate() {
        let e = integrate(f64::exp, 0.0, 1.0, 1e-15);
        assert!((e - (std::f64::consts::E - 1.0)).abs() < 1e-15);
        let s = integrate(f64::sin, 0.0, std::f64::consts::PI, 1e-15);
        assert!((s - 2.0).abs() < 1e-14);
        let steep = integrate(|x| (-x).exp(), 0.0, 1e3, 1e-15);
        assert!((steep - 1.0).abs() < 1e-14, "{steep}");
        let tail = integrate_to_infinity(|x| (-x).exp(), 2.0, 1e-13);
        assert!((tail - (-2.0f64).exp()).abs() < 1e-13);
    }

    #[test]
    fn chi_square_rejects_a_wrong_histogram() {
        let expected = vec![100.0; 20];
        let good: Vec<f64> = (0..20)
            .map(|i| 100.0 + if i % 2 == 0 { 8.0 } else { -8.0 })
            .collect();
        let bad: Vec<f64> = (0..20)
            .map(|i| 100.0 + if i < 10 { 30.0 } else { -30.0 })
            .collect();
        let (s, df) = chi_square(&good, &expected);
        assert!(s < chi_square_limit(df));
        let (s, df) = chi_square(&bad, &expected);
        assert!(s > chi_square_limit(df));
    }
}
