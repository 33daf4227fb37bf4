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

/// The per-axis multipliers of the lattice hash, and the seed's and octave's.
const HASH_X: u64 = 0x9E37_79B9_7F4A_7C15;
const HASH_Y: u64 = 0xC2B2_AE3D_27D4_EB4F;
const HASH_Z: u64 = 0x1656_67B1_9E37_79F9;
const HASH_SEED: u64 = 0xD6E8_FEB8_6659_FD93;

/// The seed's and octave's term of the lattice hash.
#[inline(always)]
fn seed_term(seed: u32, octave: u32) -> u64 {
    ((u64::from(seed) << 32) | u64::from(octave)).wrapping_mul(HASH_SEED)
}

/// SplitMix64's finaliser of the xor of the hash's terms: a 64-bit avalanche of the
/// lattice point, seed and octave.
#[inline(always)]
fn finalise(mut h: u64) -> u64 {
    h = (h ^ (h >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    h ^ (h >> 31)
}

/// A 64-bit avalanche of the lattice point, seed and octave.
#[cfg(test)]
fn hash(ix: i64, iy: i64, iz: i64, seed: u32, octave: u32) -> u64 {
    finalise(
        (ix as u64).wrapping_mul(HASH_X)
            ^ (iy as u64).wrapping_mul(HASH_Y)
            ^ (iz as u64).wrapping_mul(HASH_Z)
            ^ seed_term(seed, octave),
    )
}

/// The lattice value of a hash, in [-1, 1).
#[inline(always)]
fn unit(h: u64) -> f64 {
    (h >> 11) as f64 * (2.0 / (1u64 << 53) as f64) - 1.0
}

/// The lattice value at an integer point, in [-1, 1).
#[cfg(test)]
fn lattice(ix: i64, iy: i64, iz: i64, seed: u32, octave: u32) -> f64 {
    unit(hash(ix, iy, iz, seed, octave))
}

/// `(x.floor() as i64, x - x.floor())`, the same bits, without the call that the baseline
/// x86-64 target (no SSE4.1 `roundsd`) makes of `floor`: a truncating conversion and a
/// correction below 2^52, where every float has a fraction to lose; `floor` itself
/// beyond, and for NaN.
#[inline(always)]
fn floor_split(x: f64) -> (i64, f64) {
    const EXACT: f64 = 4_503_599_627_370_496.0; // 2^52
    if x.abs() < EXACT {
        let i = x as i64;
        let i = i - i64::from(i as f64 > x);
        (i, x - i as f64)
    } else {
        let c = x.floor();
        (c as i64, x - c)
    }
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
    let ((ix, fx), (iy, fy), (iz, fz)) = (floor_split(p.x), floor_split(p.y), floor_split(p.z));
    let (wx, wy, wz) = (fade(fx), fade(fy), fade(fz));
    // Each term of the hash once per axis and corner ((i + 1) C = i C + C, wrapping): the
    // same bits as hashing each corner on its own.
    let term = |i: i64, c: u64| {
        let t = (i as u64).wrapping_mul(c);
        [t, t.wrapping_add(c)]
    };
    let (hx, hy, hz) = (term(ix, HASH_X), term(iy, HASH_Y), term(iz, HASH_Z));
    let s = seed_term(seed, octave);
    let v = |dx: usize, dy: usize, dz: usize| unit(finalise(hx[dx] ^ hy[dy] ^ hz[dz] ^ s));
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

    /// Value noise as first written: `floor`, and every corner hashed on its own.
    fn value_noise_per_corner(p: DVec3, seed: u32, octave: u32) -> f64 {
        let cell = p.floor();
        let (ix, iy, iz) = (cell.x as i64, cell.y as i64, cell.z as i64);
        let f = p - cell;
        let (wx, wy, wz) = (fade(f.x), fade(f.y), fade(f.z));
        let v = |dx: i64, dy: i64, dz: i64| {
            lattice(
                ix.wrapping_add(dx),
                iy.wrapping_add(dy),
                iz.wrapping_add(dz),
                seed,
                octave,
            )
        };
        let x00 = lerp(v(0, 0, 0), v(1, 0, 0), wx);
        let x10 = lerp(v(0, 1, 0), v(1, 1, 0), wx);
        let x01 = lerp(v(0, 0, 1), v(1, 0, 1), wx);
        let x11 = lerp(v(0, 1, 1), v(1, 1, 1), wx);
        lerp(lerp(x00, x10, wy), lerp(x01, x11, wy), wz)
    }

    #[test]
    fn value_noise_is_the_per_corner_hash_bit_for_bit() {
        let mut rng = Rng::new(5);
        let same = |p: DVec3| {
            let (a, b) = (value_noise(p, 9, 2), value_noise_per_corner(p, 9, 2));
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{p}: {a} vs {b}"
            );
        };
        for extent in [1.0, 1e3, 1e9, 1e17, 1e300] {
            for _ in 0..2000 {
                same(random_point(&mut rng, extent));
            }
        }
        // Integers, halves, -0.0, the edges of 2^52 and of i64, infinities and NaN.
        let edges = [
            0.0,
            -0.0,
            -1.0,
            0.5,
            -0.5,
            -1e-300,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9.3e18,
            -9.3e18,
            f64::INFINITY,
            f64::NAN,
        ];
        for &x in &edges {
            for &y in &edges[..4] {
                same(DVec3::new(x, y, -x));
                same(DVec3::new(y, x, 0.25));
            }
        }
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
