//! Seeded value noise and its fractal sum (fbm), the modulation of a noisy medium.
//!
//! | key (`[medium] noise`) | type | unit | default | range | meaning |
//! |---|---|---|---|---|---|
//! | `frequency` | float | 1/m | - | > 0 | lattice cells per metre of the first octave |
//! | `amplitude` | float | - | - | [0, 1] | sigma_t is multiplied by `1 + amplitude * fbm` |
//! | `octaves` | integer | - | - | >= 1 | octaves summed, each at twice the frequency and half the weight |
//! | `seed` | integer | - | - | u32 | selects the lattice values |
//!
//! ```toml
//! [medium]
//! density = 0.1
//! noise = { frequency = 0.5, amplitude = 0.5, octaves = 4, seed = 1 }
//! ```
//!
//! Each octave is value noise: a hashed value in [-1, 1) at every integer
//! lattice point, blended inside a cell with the quintic fade
//! `6f^5 - 15f^4 + 10f^3` (C2, no lattice artefacts in the first two
//! derivatives). Value noise rather than gradient noise because a trilinear
//! blend of values in [-1, 1] with weights in [0, 1] is a convex combination:
//! `fbm` is in [-1, 1] by construction, which is what makes
//! `(1 + amplitude) * envelope` a true majorant. Octave `i` samples the point
//! at `2^i` times the frequency with weight `2^-i`, hashed with its own index,
//! and the sum is divided by the total weight. Everything is a pure function
//! of (point, octaves, seed): no tables, no state.

use glam::DVec3;

/// A 64-bit avalanche of the lattice point, seed and octave.
fn hash(ix: i64, iy: i64, iz: i64, seed: u32, octave: u32) -> u64 {
    let mut h = (ix as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (iz as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
        ^ ((u64::from(seed) << 32) | u64::from(octave)).wrapping_mul(0xD6E8_FEB8_6659_FD93);
    // SplitMix64 finaliser
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^ (h >> 31)
}

/// The lattice value at an integer point, in [-1, 1).
fn lattice(ix: i64, iy: i64, iz: i64, seed: u32, octave: u32) -> f64 {
    (hash(ix, iy, iz, seed, octave) >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
}

/// The quintic fade 6f^5 - 15f^4 + 10f^3, mapping [0, 1] onto [0, 1].
fn fade(f: f64) -> f64 {
    f * f * f * (f * (f * 6.0 - 15.0) + 10.0)
}

fn lerp(a: f64, b: f64, w: f64) -> f64 {
    a + w * (b - a)
}

/// Value noise of one octave at `p` (lattice units), in [-1, 1].
pub fn value_noise(p: DVec3, seed: u32, octave: u32) -> f64 {
    let cell = p.floor();
    let (ix, iy, iz) = (cell.x as i64, cell.y as i64, cell.z as i64);
    let f = p - cell;
    let (wx, wy, wz) = (fade(f.x), fade(f.y), fade(f.z));
    let v = |dx: i64, dy: i64, dz: i64| lattice(ix + dx, iy + dy, iz + dz, seed, octave);
    // Trilinear blend: along x, then y, then z
    let x00 = lerp(v(0, 0, 0), v(1, 0, 0), wx);
    let x10 = lerp(v(0, 1, 0), v(1, 1, 0), wx);
    let x01 = lerp(v(0, 0, 1), v(1, 0, 1), wx);
    let x11 = lerp(v(0, 1, 1), v(1, 1, 1), wx);
    lerp(lerp(x00, x10, wy), lerp(x01, x11, wy), wz)
}

/// Fractal sum of `octaves` octaves of value noise at `p` (lattice units of the first octave), in [-1, 1];
/// 0 for no octaves.
pub fn fbm(p: DVec3, octaves: u32, seed: u32) -> f64 {
    let (mut sum, mut total, mut weight, mut scale) = (0.0, 0.0, 1.0, 1.0);
    for octave in 0..octaves {
        sum += weight * value_noise(p * scale, seed, octave);
        total += weight;
        weight *= 0.5;
        scale *= 2.0;
    }
    if total == 0.0 {
        0.0
    } else {
        (sum / total).clamp(-1.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::medium::test_util::Rng;

    fn random_point(rng: &mut Rng, extent: f64) -> DVec3 {
        DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * (2.0 * extent) - extent
    }

    #[test]
    fn fbm_is_bounded_and_uses_its_range() {
        let mut rng = Rng::new(1);
        let (mut lo, mut hi, mut sum, mut sum2) = (1.0f64, -1.0f64, 0.0, 0.0);
        let n = 20_000;
        for _ in 0..n {
            let p = random_point(&mut rng, 1e3);
            let v = fbm(p, 4, 7);
            assert!((-1.0..=1.0).contains(&v), "fbm out of range: {v}");
            lo = lo.min(v);
            hi = hi.max(v);
            sum += v;
            sum2 += v * v;
        }
        // Not a constant: it spreads over much of [-1, 1] around a mean near 0
        assert!(lo < -0.5 && hi > 0.5, "range [{lo}, {hi}]");
        let mean = sum / n as f64;
        let sd = (sum2 / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 0.02 && sd > 0.2, "mean {mean} sd {sd}");
    }

    #[test]
    fn noise_interpolates_lattice_values_and_is_continuous() {
        // At lattice points value noise is the hashed value; across a cell face it is continuous
        for &(x, y, z) in &[(0i64, 0i64, 0i64), (-3, 5, 12), (1000, -7, 2)] {
            let p = DVec3::new(x as f64, y as f64, z as f64);
            assert_eq!(value_noise(p, 3, 0), lattice(x, y, z, 3, 0));
            let below = value_noise(p - DVec3::splat(1e-12), 3, 0);
            assert!((below - lattice(x, y, z, 3, 0)).abs() < 1e-9);
        }
        let mut rng = Rng::new(2);
        for _ in 0..1000 {
            let p = random_point(&mut rng, 50.0);
            let q = p + DVec3::new(1e-7, -1e-7, 1e-7);
            assert!((fbm(p, 5, 1) - fbm(q, 5, 1)).abs() < 1e-5);
        }
    }

    #[test]
    fn deterministic_and_seeded() {
        let p = DVec3::new(0.3, 1.7, -2.2);
        assert_eq!(fbm(p, 4, 1), fbm(p, 4, 1));
        let mut rng = Rng::new(3);
        let differ = (0..100)
            .filter(|_| {
                let q = random_point(&mut rng, 10.0);
                fbm(q, 4, 1) != fbm(q, 4, 2)
            })
            .count();
        assert_eq!(differ, 100);
        assert_eq!(fbm(p, 0, 1), 0.0);
    }
}
