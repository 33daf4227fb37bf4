//! Participating media: the density field, its majorants, transmittance
//! estimators, free-flight distance sampling, the Henyey-Greenstein phase
//! function and equiangular sampling towards a point.
//!
//! | key (`[medium]`) | type | unit | default | range | see |
//! |---|---|---|---|---|---|
//! | `density` | float | 1/m | 0.1 | >= 0 (0 = vacuum) | [`exponential_height`] |
//! | `falloff` | float | 1/m | 0 | any (0 = uniform) | [`exponential_height`] |
//! | `base_height` | float | m | 0 | any | [`exponential_height`] |
//! | `albedo` | colour | - | 0.9 | [0, 1] per channel | sigma_s / sigma_t |
//! | `g` | float | - | 0 | (-1, 1) | [`phase`] |
//! | `bounds` | `{ min, max }` | m | everywhere | min <= max | [`Medium::clip`] |
//! | `noise` | `{ frequency, amplitude, octaves, seed }` | - | none | see [`noise`] | [`noise`] |
//!
//! ```toml
//! [medium]
//! density = 0.1
//! falloff = 0.3
//! base_height = 0.0
//! albedo = [0.9, 0.9, 0.95]
//! g = 0.3
//! bounds = { min = [-50.0, -1.0, -50.0], max = [50.0, 30.0, 50.0] }
//! noise = { frequency = 0.5, amplitude = 0.5, octaves = 4, seed = 1 }
//! ```
//!
//! The extinction coefficient (grey, 1/m) is
//! `sigma_t(p) = envelope(p.y) * (1 + amplitude * fbm(p * frequency))` inside
//! the bounds and 0 outside, with `envelope(y) = density * exp(-falloff * (y -
//! base_height))`. The envelope has closed forms (optical depth, free-flight
//! inversion); with noise only the bound `(1 + amplitude) * envelope` does.
//!
//! Conventions of every ray function here:
//! - A ray is `o + t * d`. `d` need not be unit: `t` is the ray parameter, the
//!   length of `[t0, t1]` is `(t1 - t0) * |d|` metres, and every density in `t`
//!   (free-flight and equiangular pdfs) is per unit `t`, i.e. includes `|d|`.
//! - The medium is the part of `[0, t_max]` inside the bounds ([`Medium::clip`]);
//!   `t_max` may be `+inf` (a ray leaving the scene). The origin may be inside or
//!   outside the bounds.
//! - Random numbers come from the caller's `rng: &mut impl FnMut() -> f64`
//!   returning uniforms in [0, 1): no state is kept here, so renders stay a
//!   pure function of the caller's sample stream.
//!
//! | file | what |
//! |---|---|
//! | `exponential_height.rs` | envelope density, optical depth, its inversion |
//! | `noise.rs` | seeded value noise and fbm |
//! | `transmittance.rs` | [`TransmittanceEstimator`]: analytic, ray marching, ratio and delta tracking |
//! | `free_flight.rs` | [`FreeFlight`] distance sampling, its pdf and pass probability |
//! | `phase.rs` | Henyey-Greenstein |
//! | `equiangular.rs` | Kulla-Fajardo sampling towards a point, cone clipping |
//! | `passage.rs` | a segment prepared once: sigma_t and optical depth at its points, optical depths to a light, one `exp` per shadow path |

pub mod equiangular;
pub mod exponential_height;
pub mod free_flight;
pub mod noise;
pub mod passage;
pub mod phase;
pub mod profiled;
pub mod transmittance;

#[cfg(test)]
pub(crate) mod test_util;

use glam::DVec3;

pub use free_flight::{FreeFlight, FreeFlightMethod};
pub use transmittance::TransmittanceEstimator;

/// The part `(t0, t1)` of `[0, t_max]` whose points `o + t d` lie inside the box `bounds`
/// (slabs), or `None` if it is empty; without a box it is `(0, t_max)`. `t_max` may be
/// `+inf`; `d` need not be unit. A ray touching the box in a single point gives `None`.
pub fn clip_to_bounds(
    bounds: Option<(DVec3, DVec3)>,
    o: DVec3,
    d: DVec3,
    t_max: f64,
) -> Option<(f64, f64)> {
    if t_max.is_nan() || t_max <= 0.0 {
        return None;
    }
    let Some((lo, hi)) = bounds else {
        return Some((0.0, t_max));
    };
    // The three slabs written out, not a loop over `o[axis]`: glam's indexing is a match
    // with a panic arm, which the loop kept (a branch per read: 3% to 5% of the
    // instructions of a point light in uniform fog, docs/PERFORMANCE.md).
    let slab = |(t0, t1): (f64, f64), oi: f64, di: f64, lo: f64, hi: f64| {
        if di == 0.0 {
            // Parallel to the slab: inside it for every t, or never
            if oi < lo || oi > hi {
                return None;
            }
            return Some((t0, t1));
        }
        let (ta, tb) = ((lo - oi) / di, (hi - oi) / di);
        Some((t0.max(ta.min(tb)), t1.min(ta.max(tb))))
    };
    let t = slab((0.0f64, t_max), o.x, d.x, lo.x, hi.x)?;
    let t = slab(t, o.y, d.y, lo.y, hi.y)?;
    let (t0, t1) = slab(t, o.z, d.z, lo.z, hi.z)?;
    (t0 < t1).then_some((t0, t1))
}

/// Noise modulation of a medium: sigma_t is multiplied by `1 + amplitude * fbm(p * frequency)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseParams {
    /// Lattice cells per metre of the first octave, 1/m.
    pub frequency: f64,
    /// Modulation depth in [0, 1].
    pub amplitude: f64,
    /// Number of octaves (each twice the frequency, half the weight).
    pub octaves: u32,
    /// Selects the lattice values.
    pub seed: u32,
}

/// A participating medium: envelope density, albedo, HG asymmetry, optional bounds and noise.
#[derive(Clone, Debug, PartialEq)]
pub struct Medium {
    density: f64,
    falloff: f64,
    base_height: f64,
    albedo: DVec3,
    g: f64,
    bounds: Option<(DVec3, DVec3)>,
    noise: Option<NoiseParams>,
}

impl Medium {
    /// A medium from validated scene values (the loader checks ranges; here they are only debug-asserted).
    ///
    /// A noise with `amplitude == 0` or no octaves multiplies by 1 and is dropped, so the medium keeps its closed
    /// forms.
    pub fn new(
        density: f64,
        falloff: f64,
        base_height: f64,
        albedo: DVec3,
        g: f64,
        bounds: Option<(DVec3, DVec3)>,
        noise: Option<NoiseParams>,
    ) -> Medium {
        debug_assert!(density >= 0.0 && density.is_finite(), "density {density}");
        debug_assert!(falloff.is_finite() && base_height.is_finite());
        debug_assert!(g > -1.0 && g < 1.0, "g {g}");
        debug_assert!(
            bounds.is_none_or(|(lo, hi)| lo.cmple(hi).all()),
            "bounds {bounds:?}"
        );
        debug_assert!(
            noise.is_none_or(|n| (0.0..=1.0).contains(&n.amplitude) && n.frequency.is_finite()),
            "noise {noise:?}"
        );
        let noise = noise.filter(|n| n.amplitude > 0.0 && n.octaves > 0);
        Medium {
            density,
            falloff,
            base_height,
            albedo,
            g,
            bounds,
            noise,
        }
    }

    /// Extinction coefficient at `base_height`, 1/m.
    pub fn density(&self) -> f64 {
        self.density
    }

    /// Height falloff `b` of the envelope, 1/m (0 = uniform).
    pub fn falloff(&self) -> f64 {
        self.falloff
    }

    /// Height at which the envelope equals `density`, m.
    pub fn base_height(&self) -> f64 {
        self.base_height
    }

    /// Single-scattering albedo sigma_s / sigma_t per RGB channel.
    pub fn albedo(&self) -> DVec3 {
        self.albedo
    }

    /// Henyey-Greenstein asymmetry parameter.
    pub fn g(&self) -> f64 {
        self.g
    }

    /// The bounds box (min, max), or `None` for everywhere.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        self.bounds
    }

    /// The noise modulation, if any (a no-op noise is dropped by [`Medium::new`]).
    pub fn noise(&self) -> Option<NoiseParams> {
        self.noise
    }

    /// True when the medium has no density at all.
    pub fn is_vacuum(&self) -> bool {
        self.density == 0.0
    }

    /// True when optical depth and free flight have closed forms (no noise).
    pub fn has_closed_form(&self) -> bool {
        self.noise.is_none()
    }

    /// True when sigma_t is the same everywhere inside the bounds (no falloff, no noise).
    pub fn is_homogeneous(&self) -> bool {
        self.falloff == 0.0 && self.noise.is_none()
    }

    /// The largest value of the noise factor `1 + amplitude * fbm`.
    pub(crate) fn noise_max(&self) -> f64 {
        self.noise.map_or(1.0, |n| 1.0 + n.amplitude)
    }

    /// The smallest value of the noise factor `1 + amplitude * fbm`.
    pub(crate) fn noise_min(&self) -> f64 {
        self.noise.map_or(1.0, |n| 1.0 - n.amplitude)
    }

    /// The envelope density at height `y`, 1/m.
    pub fn envelope(&self, y: f64) -> f64 {
        exponential_height::envelope(self.density, self.falloff, self.base_height, y)
    }

    /// The envelope at `o + t d`, with `t` possibly infinite; the same bits as `envelope((o + d * t).y)` for finite `t`.
    pub(crate) fn envelope_on_ray(&self, o: DVec3, d: DVec3, t: f64) -> f64 {
        let y = if t.is_infinite() && d.y != 0.0 {
            d.y.signum() * t
        } else if t.is_infinite() {
            o.y
        } else {
            o.y + d.y * t
        };
        self.envelope(y)
    }

    /// sigma_t at `p` ignoring the bounds (callers have clipped).
    pub(crate) fn sigma_t_unbounded(&self, p: DVec3) -> f64 {
        let envelope = self.envelope(p.y);
        match self.noise {
            None => envelope,
            Some(n) => {
                envelope * (1.0 + n.amplitude * noise::fbm(p * n.frequency, n.octaves, n.seed))
            }
        }
    }

    /// True when `p` is inside the bounds (inclusive; always without bounds).
    pub fn contains(&self, p: DVec3) -> bool {
        self.bounds
            .is_none_or(|(lo, hi)| p.cmpge(lo).all() && p.cmple(hi).all())
    }

    /// Extinction coefficient sigma_t at `p`, 1/m (0 outside the bounds).
    pub fn sigma_t(&self, p: DVec3) -> f64 {
        if self.contains(p) {
            self.sigma_t_unbounded(p)
        } else {
            0.0
        }
    }

    /// The part `(t0, t1)` of `[0, t_max]` whose points `o + t d` lie inside the bounds, or `None` if it is empty.
    ///
    /// Without bounds it is `(0, t_max)`, whatever the density. `t_max` may be `+inf`; `d` need not be unit (or even
    /// non-zero). A ray touching the box in a single point gives `None`.
    pub fn clip(&self, o: DVec3, d: DVec3, t_max: f64) -> Option<(f64, f64)> {
        clip_to_bounds(self.bounds, o, d, t_max)
    }

    /// An upper bound of sigma_t on the segment `[t0, t1]` of `o + t d` (bounds ignored, `t1` may be `+inf`), 1/m:
    /// the envelope at the segment's denser end (its lower end for `falloff > 0`) times `1 + amplitude`.
    ///
    /// It is never below [`Medium::sigma_t`] at any point `o + d * t` of the segment, with exactly the same
    /// rounding at the ends; it is `+inf` for an infinite segment on which the density grows without bound.
    pub fn majorant(&self, o: DVec3, d: DVec3, t0: f64, t1: f64) -> f64 {
        if self.is_vacuum() {
            return 0.0;
        }
        let envelope = self
            .envelope_on_ray(o, d, t0)
            .max(self.envelope_on_ray(o, d, t1));
        envelope * self.noise_max()
    }

    /// The closed-form optical depth of the envelope over `[t0, t1]` of `o + t d`, bounds ignored (`t1` may be `+inf`).
    pub(crate) fn envelope_tau(&self, o: DVec3, d: DVec3, t0: f64, t1: f64) -> f64 {
        let speed = d.length();
        if self.is_vacuum() || speed == 0.0 || t1 <= t0 {
            return 0.0;
        }
        let y_start = o.y + d.y * t0;
        let length = if t1.is_infinite() {
            f64::INFINITY
        } else {
            (t1 - t0) * speed
        };
        exponential_height::optical_depth(
            self.density,
            self.falloff,
            self.base_height,
            y_start,
            d.y / speed,
            length,
        )
    }

    /// The optical depth of the envelope density over `[0, t_max]` within the bounds; exact sigma_t optical depth when
    /// [`Medium::has_closed_form`], otherwise that of the envelope only.
    pub fn envelope_optical_depth(&self, o: DVec3, d: DVec3, t_max: f64) -> f64 {
        match self.clip(o, d, t_max) {
            Some((t0, t1)) => self.envelope_tau(o, d, t0, t1),
            None => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_util::{Rng, integrate};
    use super::*;

    fn noisy(falloff: f64, bounds: Option<(DVec3, DVec3)>) -> Medium {
        let noise = NoiseParams {
            frequency: 0.7,
            amplitude: 0.8,
            octaves: 4,
            seed: 9,
        };
        Medium::new(
            0.4,
            falloff,
            1.0,
            DVec3::splat(0.8),
            0.2,
            bounds,
            Some(noise),
        )
    }

    fn random_dir(rng: &mut Rng) -> DVec3 {
        let z = 2.0 * rng.uniform() - 1.0;
        let phi = std::f64::consts::TAU * rng.uniform();
        let r = (1.0 - z * z).sqrt();
        DVec3::new(r * phi.cos(), z, r * phi.sin())
    }

    #[test]
    fn majorant_bounds_sigma_t_on_random_segments() {
        let mut rng = Rng::new(11);
        let media = [
            noisy(0.0, None),
            noisy(0.4, None),
            noisy(-0.3, None),
            noisy(2.0, Some((DVec3::splat(-3.0), DVec3::splat(4.0)))),
            Medium::new(0.3, 0.5, 0.0, DVec3::ONE, 0.0, None, None),
        ];
        let mut tight = 0;
        for m in &media {
            for _ in 0..2000 {
                let o = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 10.0 - 5.0;
                // Directions include exact horizontals and non-unit lengths
                let mut d = random_dir(&mut rng) * (0.1 + 3.0 * rng.uniform());
                if rng.uniform() < 0.1 {
                    d.y = 0.0;
                }
                let t0 = 2.0 * rng.uniform();
                let t1 = t0 + 5.0 * rng.uniform();
                let major = m.majorant(o, d, t0, t1);
                for i in 0..=20 {
                    // Both ends exactly, and interior points
                    let t = if i == 20 {
                        t1
                    } else {
                        t0 + (t1 - t0) * (i as f64 / 20.0)
                    };
                    let sigma = m.sigma_t(o + d * t);
                    assert!(sigma <= major, "sigma {sigma} > majorant {major} at t={t}");
                    if sigma > 0.5 * major {
                        tight += 1;
                    }
                }
            }
        }
        // The bound is not vacuous: sigma_t often comes within a factor 2 of it
        assert!(tight > 10_000, "majorant rarely tight: {tight}");
        // Infinite segments: decaying density bounded by the start, growing density unbounded
        let m = noisy(0.4, None);
        let o = DVec3::new(0.0, 2.0, 0.0);
        assert_eq!(
            m.majorant(o, DVec3::Y, 0.0, f64::INFINITY),
            m.envelope(2.0) * 1.8
        );
        assert_eq!(m.majorant(o, -DVec3::Y, 0.0, f64::INFINITY), f64::INFINITY);
        assert_eq!(
            m.majorant(o, DVec3::X, 0.0, f64::INFINITY),
            m.envelope(2.0) * 1.8
        );
    }

    #[test]
    fn sigma_t_is_envelope_times_noise_inside_bounds() {
        let b = (DVec3::new(-1.0, 0.0, -1.0), DVec3::new(1.0, 2.0, 1.0));
        let m = Medium::new(0.5, 0.7, 1.0, DVec3::ONE, 0.0, Some(b), None);
        assert!((m.sigma_t(DVec3::new(0.0, 1.0, 0.0)) - 0.5).abs() < 1e-16);
        assert!((m.sigma_t(DVec3::new(0.5, 2.0, 0.0)) - 0.5 * (-0.7f64).exp()).abs() < 1e-16);
        assert_eq!(m.sigma_t(DVec3::new(0.0, 2.5, 0.0)), 0.0);
        assert_eq!(m.sigma_t(DVec3::new(-1.5, 1.0, 0.0)), 0.0);
        let n = noisy(0.0, None);
        let p = DVec3::new(0.3, 0.2, 0.1);
        let f = noise::fbm(p * 0.7, 4, 9);
        assert!((n.sigma_t(p) - 0.4 * (1.0 + 0.8 * f)).abs() < 1e-16);
        assert!(!n.has_closed_form() && m.has_closed_form() && !m.is_homogeneous());
        // A no-op noise is dropped
        let q = NoiseParams {
            frequency: 1.0,
            amplitude: 0.0,
            octaves: 3,
            seed: 0,
        };
        assert!(Medium::new(0.1, 0.0, 0.0, DVec3::ONE, 0.0, None, Some(q)).is_homogeneous());
        assert!(Medium::new(0.0, 0.0, 0.0, DVec3::ONE, 0.0, None, None).is_vacuum());
    }

    #[test]
    fn clip_against_brute_force() {
        let b = (DVec3::new(-1.0, -2.0, 0.5), DVec3::new(3.0, 1.0, 2.0));
        let m = Medium::new(0.1, 0.0, 0.0, DVec3::ONE, 0.0, Some(b), None);
        let mut rng = Rng::new(5);
        let mut hits = 0;
        for _ in 0..500 {
            let o = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 8.0 - 4.0;
            let mut d = random_dir(&mut rng) * 2.0;
            // Parallel to one of the slabs, on each axis in turn.
            let parallel = rng.uniform();
            if parallel < 0.3 {
                d[(parallel * 10.0) as usize] = 0.0;
            }
            let t_max = 6.0 * rng.uniform();
            let clip = m.clip(o, d, t_max);
            hits += usize::from(clip.is_some());
            for i in 0..400 {
                let t = t_max * (i as f64 + 0.5) / 400.0;
                let inside = m.contains(o + d * t);
                let in_clip = clip.is_some_and(|(t0, t1)| t >= t0 && t <= t1);
                let near_edge =
                    clip.is_some_and(|(t0, t1)| (t - t0).abs() < 1e-9 || (t - t1).abs() < 1e-9);
                assert!(
                    inside == in_clip || near_edge,
                    "o={o} d={d} t={t} clip={clip:?}"
                );
            }
        }
        assert!(hits > 30 && hits < 470, "{hits}");
        // Infinite t_max, parallel rays, empty ranges
        let o = DVec3::new(0.0, 0.0, 1.0);
        assert_eq!(m.clip(o, DVec3::X, f64::INFINITY), Some((0.0, 3.0)));
        assert_eq!(
            m.clip(DVec3::new(0.0, 5.0, 1.0), DVec3::X, f64::INFINITY),
            None
        );
        assert_eq!(m.clip(o, DVec3::X, 0.0), None);
        let unbounded = Medium::new(0.1, 0.3, 0.0, DVec3::ONE, 0.0, None, None);
        assert_eq!(
            unbounded.clip(o, DVec3::Y, f64::INFINITY),
            Some((0.0, f64::INFINITY))
        );
    }

    #[test]
    fn envelope_optical_depth_with_bounds_matches_quadrature() {
        let b = (DVec3::new(-2.0, -1.0, -2.0), DVec3::new(2.0, 3.0, 2.0));
        let m = Medium::new(0.6, 0.8, 0.5, DVec3::ONE, 0.0, Some(b), None);
        let mut rng = Rng::new(8);
        for _ in 0..200 {
            let o = DVec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 12.0 - 6.0;
            let d = random_dir(&mut rng) * (0.5 + rng.uniform());
            let t_max = 15.0 * rng.uniform();
            let tau = m.envelope_optical_depth(o, d, t_max);
            let q = match m.clip(o, d, t_max) {
                Some((t0, t1)) => integrate(
                    |t| m.sigma_t_unbounded(o + d * t) * d.length(),
                    t0,
                    t1,
                    1e-14,
                ),
                None => 0.0,
            };
            assert!((tau - q).abs() <= 1e-12 * q.max(1e-300), "{tau} vs {q}");
        }
    }
}
