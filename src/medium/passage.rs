//! Closed-form optical depths with fewer transcendental calls, for the questions a path
//! asks of one segment at several points (issue 11: a sample in fog cost twice what its
//! ray queries cost, a fifth of it in `exp`, `expm1` and their kin).
//!
//! [`Passage`] is a ray's part in a medium without noise, prepared once: the clipped
//! interval `[t0, t1]`, sigma_t at `t0` and the exponent's rate along the ray. Then at
//! any `t` on it, sigma_t(t) and the optical depth of `[t0, t]` cost one `expm1` or one
//! `exp` together, where [`Medium::sigma_t`] and [`Medium::envelope_tau`] take three:
//!
//! `sigma(t) = sigma0 e`, `tau(t0, t) = |d| sigma0 u phi(x)`, with `u = t - t0`,
//! `x = c u`, `e = exp(-x)` and `phi(x) = (1 - e) / x`.
//!
//! [`tau_between`] is the optical depth of a straight segment whose end densities the
//! caller already has (the point on the passage, a light's position): with
//! `x = falloff (y_q - y_p)` the exponent's change, `sigma_q = sigma_p exp(-x)`, so
//! `tau = L (sigma_p - sigma_q) / x` needs no transcendental at all where `|x|` is not
//! small, and `L sigma_dense phi(|x|)` through one `expm1` where it is.
//!
//! Error bounds, in units of the relative rounding `eps = 2^-53`:
//! - [`Passage::at`] agrees with the general form to a few eps plus the exponent's own
//!   rounding, `|x| eps`, the same order as that form's (its `exp(-k)` carries the rounding
//!   of `k`). Where `|x| > X_MAX` or the densities leave the normal range it returns
//!   `None` and the caller takes the general form.
//! - [`tau_between`] on its ratio branch (`|x| >= RATIO_MIN`) subtracts two densities
//!   each within `r` of exact (their exponents' rounding, `r = eps (1 + |k|)` for the
//!   larger `|k| = |falloff (y - base_height)|`): the relative error is at most
//!   `2 r / (1 - exp(-RATIO_MIN)) < 9 r`. Below `RATIO_MIN` it is `phi` through `expm1`,
//!   as exact as the general form. The unit tests hold both to these bounds against the
//!   general form and to quadrature.
//!
//! The transmittance of a sample is then one `exp` of the sum of its optical depths.
//! Media with noise, and the stochastic estimators, keep the general code.

use glam::DVec3;

use super::Medium;
use super::exponential_height::SIGMA_MAX;

/// |x| below which `phi` is taken through `expm1` (the ratio would cancel).
pub(crate) const RATIO_MIN: f64 = 0.25;
/// The largest |exponent change| along a passage taken here: `exp(40)` is 2.4e17, far from
/// overflow for any density in the normal range below `SIGMA_MAX / exp(40)`.
const X_MAX: f64 = 40.0;
/// Densities below this are treated by the general form (subnormal rounding).
const SIGMA_MIN: f64 = 1e-290;

/// `phi(x) = (1 - exp(-x)) / x` and `exp(-x)`, by one `expm1` where `|x|` is small and one
/// `exp` elsewhere (no cancellation in `1 - e` there: `e < 0.78` or `e > 1.28`).
#[inline]
fn phi_and_exp(x: f64) -> (f64, f64) {
    if x == 0.0 {
        (1.0, 1.0)
    } else if x.abs() < RATIO_MIN {
        let m = (-x).exp_m1();
        (-m / x, 1.0 + m)
    } else {
        let e = (-x).exp();
        ((1.0 - e) / x, e)
    }
}

/// A ray's part `[t0, t1]` in a medium with a closed form, prepared for [`Passage::at`].
#[derive(Clone, Copy, Debug)]
pub struct Passage {
    /// The part of `[0, t_max]` inside the bounds (`t1` may be `+inf`).
    pub t0: f64,
    pub t1: f64,
    /// |d|: metres per unit t.
    speed: f64,
    /// sigma_t at t0, 1/m.
    sigma0: f64,
    /// The exponent's rate per unit t: sigma(t) = sigma0 exp(-c (t - t0)).
    c: f64,
}

impl Medium {
    /// The part of `o + t d`, `t` in `[0, t_max]`, inside the medium, prepared for
    /// [`Passage::at`]; `None` when it is empty, when the medium has noise or no density,
    /// or when sigma_t at its start is outside the normal range (the general form then).
    pub fn passage(&self, o: DVec3, d: DVec3, t_max: f64) -> Option<Passage> {
        if !self.has_closed_form() || self.is_vacuum() {
            return None;
        }
        let (t0, t1) = self.clip(o, d, t_max)?;
        let speed = d.length();
        let sigma0 = self.envelope_on_ray(o, d, t0);
        (speed > 0.0 && (SIGMA_MIN..SIGMA_MAX).contains(&sigma0)).then_some(Passage {
            t0,
            t1,
            speed,
            sigma0,
            c: self.falloff() * d.y,
        })
    }

    /// The optical depth of the straight segment from `p` to `q`, the whole of it inside the
    /// medium, given sigma_t at both ends (`sigma_p`, `sigma_q`, as
    /// [`Medium::sigma_t`] or [`Passage::at`] give them); `None` where the bounds cut the
    /// segment or a density is outside the normal range (the general form then).
    #[inline]
    pub fn tau_between(&self, p: DVec3, sigma_p: f64, q: DVec3, sigma_q: f64) -> Option<f64> {
        let normal = |s: f64| (SIGMA_MIN..SIGMA_MAX).contains(&s);
        if !(self.has_closed_form()
            && normal(sigma_p)
            && normal(sigma_q)
            && self.contains(p)
            && self.contains(q))
        {
            return None;
        }
        let len = (q - p).length();
        let x = self.falloff() * (q.y - p.y);
        if !len.is_finite() {
            return None;
        }
        Some(if x.abs() >= RATIO_MIN {
            len * (sigma_p - sigma_q) / x
        } else if x >= 0.0 {
            len * sigma_p * phi_and_exp(x).0
        } else {
            len * sigma_q * phi_and_exp(-x).0
        })
    }
}

impl Passage {
    /// The optical depth of the whole passage `[t0, t1]` (`+inf` for an infinite one on
    /// which the density does not thin); `None`: take the general form.
    #[inline]
    pub fn tau_total(&self) -> Option<f64> {
        if self.t1.is_finite() {
            return self.at(self.t1).map(|(_, tau)| tau);
        }
        Some(if self.c > 0.0 {
            self.speed * self.sigma0 / self.c
        } else {
            f64::INFINITY
        })
    }

    /// The `t` at which the optical depth from `t0` reaches `tau >= 0`, `+inf` where it
    /// never does (the density thins too fast), not cut to `t1`: with `r = tau / (|d|
    /// sigma0)` and `z = c r`, `t = t0 + r psi(z)`, `psi(z) = -ln(1 - z) / z` (one `ln_1p`;
    /// the inverse of [`Passage::at`]'s `u phi(c u)`). `None`: take the general form.
    #[inline]
    pub fn invert(&self, tau: f64) -> Option<f64> {
        let r = tau / (self.speed * self.sigma0);
        if !r.is_finite() {
            return None;
        }
        let z = self.c * r;
        if z >= 1.0 {
            return Some(f64::INFINITY);
        }
        let u = if z == 0.0 { r } else { r * (-(-z).ln_1p() / z) };
        Some(self.t0 + u)
    }

    /// sigma_t at `t` and the optical depth of `[t0, t]`, for `t` in `[t0, t1]` (finite);
    /// `None` where the exponent's change exceeds `X_MAX` or sigma_t leaves the normal range.
    #[inline]
    pub fn at(&self, t: f64) -> Option<(f64, f64)> {
        let u = t - self.t0;
        let x = self.c * u;
        if !(x.abs() <= X_MAX && u >= 0.0) {
            return None;
        }
        let (phi, e) = phi_and_exp(x);
        let sigma = self.sigma0 * e;
        (SIGMA_MIN..SIGMA_MAX)
            .contains(&sigma)
            .then_some((sigma, self.speed * self.sigma0 * u * phi))
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{Rng, integrate};
    use super::*;

    fn media() -> Vec<Medium> {
        let albedo = DVec3::splat(0.9);
        vec![
            Medium::new(0.12, 0.6, 0.0, albedo, 0.0, None, None),
            Medium::new(0.5, 0.0, 0.0, albedo, 0.3, None, None),
            Medium::new(2.0, -0.3, 1.0, albedo, 0.0, None, None),
            Medium::new(0.01, 3.0, -2.0, albedo, 0.0, None, None),
            Medium::new(
                0.2,
                0.4,
                0.0,
                albedo,
                0.0,
                Some((DVec3::splat(-5.0), DVec3::splat(5.0))),
                None,
            ),
        ]
    }

    /// The general form of the same quantities.
    fn general(m: &Medium, o: DVec3, d: DVec3, t0: f64, t: f64) -> (f64, f64) {
        (m.sigma_t(o + d * t), m.envelope_tau(o, d, t0, t))
    }

    fn rel(a: f64, b: f64) -> f64 {
        if a == b {
            0.0
        } else {
            (a - b).abs() / a.abs().max(b.abs())
        }
    }

    #[test]
    fn passage_agrees_with_the_general_form_and_quadrature() {
        let mut rng = Rng::new(11);
        let mut worst = 0.0f64;
        for m in media() {
            for _ in 0..2000 {
                let o = DVec3::new(
                    rng.uniform() * 8.0 - 4.0,
                    rng.uniform() * 8.0 - 4.0,
                    rng.uniform() * 8.0 - 4.0,
                );
                let mut d = DVec3::new(
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                )
                .normalize();
                if rng.uniform() < 0.1 {
                    d.y = 0.0; // horizontal rays, exactly
                    d = d.normalize();
                }
                let t_max = 0.1 + rng.uniform() * 12.0;
                let Some(ps) = m.passage(o, d, t_max) else {
                    assert!(m.clip(o, d, t_max).is_none(), "{o} {d}");
                    continue;
                };
                let t = ps.t0 + (ps.t1.min(t_max) - ps.t0) * rng.uniform();
                let (sigma, tau) = ps.at(t).expect("within range");
                let (gs, gt) = general(&m, o, d, ps.t0, t);
                // A few eps plus the exponents' rounding, |k| eps at the larger |k|.
                let y = (o.y.abs() + t_max).max(1.0) + m.base_height().abs();
                let bound = (8.0 + 2.0 * m.falloff().abs() * y) * f64::EPSILON;
                assert!(rel(sigma, gs) < bound, "sigma {sigma} vs {gs}");
                assert!(
                    rel(tau, gt) < bound || (tau - gt).abs() < 1e-300,
                    "tau {tau} vs {gt}"
                );
                worst = worst.max(rel(tau, gt));
            }
        }
        assert!(worst > 0.0, "the two forms are not the same code");
        // And against quadrature, on a descending and a rising ray.
        let m = &media()[0];
        for d in [DVec3::new(0.3, -0.8, 0.1), DVec3::new(0.1, 0.9, -0.3)] {
            let (o, d) = (DVec3::new(0.0, 1.0, 0.0), d.normalize());
            let ps = m.passage(o, d, 6.0).expect("inside");
            let (_, tau) = ps.at(5.0).expect("within range");
            let q = integrate(|t| m.sigma_t(o + d * t), 0.0, 5.0, 1e-14);
            assert!(rel(tau, q) < 1e-12, "{tau} vs {q}");
        }
    }

    #[test]
    fn tau_between_holds_its_bound_on_both_branches() {
        let mut rng = Rng::new(12);
        let mut branches = [0usize; 2];
        for m in media() {
            for _ in 0..4000 {
                let p = DVec3::new(
                    rng.uniform() * 8.0 - 4.0,
                    rng.uniform() * 8.0 - 4.0,
                    rng.uniform() * 8.0 - 4.0,
                );
                // Short and long segments, some level (x = 0), some nearly level.
                let mut q = p + DVec3::new(
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                ) * (rng.uniform() * 16.0);
                match rng.uniform() {
                    u if u < 0.1 => q.y = p.y,
                    u if u < 0.2 => q.y = p.y + (rng.uniform() - 0.5) * 1e-6,
                    _ => {}
                }
                let Some(tau) = m.tau_between(p, m.sigma_t(p), q, m.sigma_t(q)) else {
                    assert!(!(m.contains(p) && m.contains(q)), "{p} {q}");
                    continue;
                };
                let len = (q - p).length();
                let want = m.envelope_optical_depth(p, (q - p) / len, len);
                let x = m.falloff() * (q.y - p.y);
                branches[usize::from(x.abs() >= RATIO_MIN)] += 1;
                let k = m.falloff().abs() * (p.y.abs().max(q.y.abs()) + m.base_height().abs());
                let r = f64::EPSILON * (1.0 + k);
                assert!(
                    rel(tau, want) <= 9.0 * r + 8.0 * f64::EPSILON,
                    "{p} {q}: {tau} vs {want} (x {x})"
                );
            }
        }
        assert!(branches[0] > 100 && branches[1] > 100, "{branches:?}");
        // A segment the bounds cut is left to the general form.
        let m = &media()[4];
        let (p, q) = (DVec3::ZERO, DVec3::new(0.0, 0.0, 9.0));
        assert!(m.tau_between(p, m.sigma_t(p), q, 0.2).is_none());
    }

    #[test]
    fn tau_total_and_invert_agree_with_the_general_form() {
        let mut rng = Rng::new(13);
        let mut n = 0;
        for m in media() {
            for _ in 0..2000 {
                let o = DVec3::new(rng.uniform() * 8.0 - 4.0, rng.uniform() * 8.0 - 4.0, 0.0);
                let d = DVec3::new(
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                    rng.uniform() - 0.5,
                )
                .normalize();
                let t_max = if rng.uniform() < 0.2 {
                    f64::INFINITY
                } else {
                    0.1 + rng.uniform() * 12.0
                };
                let Some(ps) = m.passage(o, d, t_max) else {
                    continue;
                };
                let Some(total) = ps.tau_total() else {
                    continue;
                };
                let want = m.envelope_tau(o, d, ps.t0, ps.t1);
                let y = (o.y.abs() + 12.0) + m.base_height().abs();
                let bound = (8.0 + 2.0 * m.falloff().abs() * y) * f64::EPSILON;
                assert!(
                    rel(total, want) < bound || total == want,
                    "{total} vs {want}"
                );
                // The inverse round-trips through the forward map, and so does the general one.
                let tau = total.min(20.0) * rng.uniform();
                let t = ps.invert(tau).expect("finite");
                let general = m.collision_at_depth(o, d, t_max, tau);
                if t <= ps.t1 {
                    let back = m.envelope_tau(o, d, ps.t0, t);
                    assert!(rel(back, tau) < 1e3 * bound, "{back} vs {tau}");
                    assert!(
                        rel(t, general.expect("reached")) < 1e-12,
                        "{t} vs {general:?}"
                    );
                    n += 1;
                }
            }
        }
        assert!(n > 1000, "{n}");
    }

    #[test]
    fn out_of_range_falls_back() {
        let m = Medium::new(0.1, 2.0, 0.0, DVec3::ONE, 0.0, None, None);
        // A steep descent: the exponent changes by far more than X_MAX.
        let (o, d) = (DVec3::new(0.0, 30.0, 0.0), DVec3::new(0.0, -1.0, 0.0));
        let ps = m.passage(o, d, 60.0).expect("inside");
        assert!(ps.at(1.0).is_some());
        assert!(ps.at(40.0).is_none());
        // High above the base height the density underflows the normal range.
        assert!(m.passage(DVec3::new(0.0, 400.0, 0.0), d, 10.0).is_none());
        // Noise: never.
        let noisy = Medium::new(
            0.1,
            0.0,
            0.0,
            DVec3::ONE,
            0.0,
            None,
            Some(crate::medium::NoiseParams {
                frequency: 1.0,
                amplitude: 0.5,
                octaves: 2,
                seed: 1,
            }),
        );
        assert!(noisy.passage(DVec3::ZERO, d, 1.0).is_none());
        assert!(noisy.tau_between(DVec3::ZERO, 0.1, d, 0.1).is_none());
    }
}
