//! Transmittance `T = exp(-integral of sigma_t)` along a ray through the medium,
//! by four estimators, and the null-collision machinery they share with
//! free-flight sampling.
//!
//! | `[render] transmittance` | [`TransmittanceEstimator`] | bias | cost | note |
//! |---|---|---|---|---|
//! | `"analytic"` | `Analytic` | none | O(1) | closed form of the envelope; media without noise only |
//! | `"ray_march"` | `RayMarch { step }` | O(step^2) in the mean | length / step lookups | `march_step`, metres |
//! | `"ratio_tracking"` | `RatioTracking` | none | ~ majorant optical depth lookups | product of `1 - sigma_t / majorant` |
//! | `"delta_tracking"` | `DeltaTracking` | none | up to the first real collision | 0 or 1 |
//!
//! Ray marching takes one random offset `xi` per ray: step `i` covers
//! `[t0 + i h, t0 + (i + 1) h]` (the last one cut at the end) and looks up
//! sigma_t at the fraction `xi` of it. The optical depth estimate is then
//! unbiased, and `exp(-tau_hat)` has a bias of order `h^2` (for a fixed `xi`
//! the error is of order `h`, the rectangle rule's). An infinite interval (a
//! ray rising out of height fog) is marched until the bound `(1 + amplitude) *`
//! envelope optical depth left is below 1e-9.
//!
//! Tracking samples tentative collisions against a piecewise majorant:
//! - while the majorant optical depth left is above 1, pieces over which the
//!   envelope changes by at most a factor e, each with the constant majorant
//!   [`Medium::majorant`] (a uniform medium is one piece);
//! - the rest (a thin tail, possibly infinite: a rising ray) with the majorant
//!   `(1 + amplitude) * envelope(t)` itself, whose collisions are sampled by
//!   the closed-form inversion; it is finite where the tail's optical depth is.
//!
//! A single exponential `tau*` is carried across piece boundaries (the memoryless
//! property), so a piece without a collision costs no random number. Ratio
//! tracking plays Russian roulette below a weight of 1e-4. Where the majorant
//! equals sigma_t (no noise), ratio tracking's weight `1 - sigma_t / majorant` is
//! 0 and it degenerates to the track-length estimator, as it does in the
//! literature: use `Analytic` for those media.

use std::ops::ControlFlow;

use glam::DVec3;

use super::{Medium, exponential_height};

/// How a transmittance is estimated (the scene's `[render] transmittance`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TransmittanceEstimator {
    /// The closed form of the envelope: exact without noise (a noise medium falls back to ratio tracking).
    Analytic,
    /// Jittered fixed-step ray marching; `step` in metres.
    RayMarch {
        /// Step length, metres.
        step: f64,
    },
    /// Ratio tracking against the piecewise majorant (unbiased).
    RatioTracking,
    /// Delta tracking against the piecewise majorant (unbiased, 0 or 1).
    DeltaTracking,
}

/// The factor by which ratio tracking raises its majorant above the density's bound. With
/// the bound itself, a medium without noise (where the bound is the density) would make
/// ratio tracking a 0-or-1 estimate; with a majorant mu > sigma the estimate is
/// (1 - sigma/mu)^K, K Poisson, whose second moment exp(-(2 sigma - sigma^2/mu) L) falls as mu
/// rises: 2 gives exp(-1.5 sigma L) against exp(-sigma L), for twice the tentative collisions.
pub(crate) const RATIO_BOOST: f64 = 2.0;
/// Majorant optical depth left below which tracking switches to the envelope-shaped majorant.
const TAIL_TAU: f64 = 1.0;
/// Optical depth bound left at which ray marching of an infinite interval stops.
const MARCH_TAIL_TAU: f64 = 1e-9;
/// Majorant optical depth of a piece below which tracking switches to the envelope-shaped majorant.
const THIN_PIECE_TAU: f64 = 1e-3;
/// Ratio-tracking weight below which Russian roulette starts.
const ROULETTE_WEIGHT: f64 = 1e-4;
/// exp(-745) is below the smallest subnormal: optical depths beyond this give T = 0 exactly.
const TAU_BLACK: f64 = 745.0;

/// A unit exponential variate from a uniform in [0, 1).
pub(crate) fn exp1(rng: &mut impl FnMut() -> f64) -> f64 {
    -(-rng()).ln_1p()
}

impl Medium {
    /// Transmittance along `o + t d` over `[0, t_max]` (within the bounds; `t_max` may be `+inf`) by `est`.
    ///
    /// `Analytic` on a noise medium, or `RayMarch` with a step that is not positive and finite, is a caller error:
    /// it debug-asserts and uses ratio tracking.
    pub fn transmittance(
        &self,
        o: DVec3,
        d: DVec3,
        t_max: f64,
        est: TransmittanceEstimator,
        rng: &mut impl FnMut() -> f64,
    ) -> f64 {
        if self.is_vacuum() || d == DVec3::ZERO {
            return 1.0;
        }
        let Some((t0, t1)) = self.clip(o, d, t_max) else {
            return 1.0;
        };
        let envelope_tau = self.envelope_tau(o, d, t0, t1);
        match est {
            TransmittanceEstimator::Analytic if self.has_closed_form() => (-envelope_tau).exp(),
            // An infinite interval that never thins out (for amplitude 1 too: fbm is not -1 along a whole ray),
            // or a T below the smallest float
            _ if envelope_tau.is_infinite() || envelope_tau * self.noise_min() >= TAU_BLACK => 0.0,
            TransmittanceEstimator::RayMarch { step } if step > 0.0 && step.is_finite() => {
                let xi = rng();
                let tau = self.march(o, d, (t0, t1), step, xi, |_, _, _| {
                    ControlFlow::<()>::Continue(())
                });
                match tau {
                    ControlFlow::Continue(tau) => (-tau).exp(),
                    ControlFlow::Break(_) => 0.0,
                }
            }
            TransmittanceEstimator::Analytic
            | TransmittanceEstimator::RatioTracking
            | TransmittanceEstimator::RayMarch { .. } => {
                debug_assert!(
                    est == TransmittanceEstimator::RatioTracking,
                    "{est:?}: analytic on a noise medium, or a march step that is not positive"
                );
                self.ratio_tracking(o, d, t0, t1, rng)
            }
            TransmittanceEstimator::DeltaTracking => {
                let collided = self.track(o, d, t0, t1, rng, 1.0, |t, ratio, rng| {
                    if rng() < ratio {
                        ControlFlow::Break(t)
                    } else {
                        ControlFlow::Continue(())
                    }
                });
                if collided.is_some() { 0.0 } else { 1.0 }
            }
        }
    }

    /// Ratio tracking over `[t0, t1]` (already clipped), with Russian roulette on small weights.
    fn ratio_tracking(
        &self,
        o: DVec3,
        d: DVec3,
        t0: f64,
        t1: f64,
        rng: &mut impl FnMut() -> f64,
    ) -> f64 {
        let mut weight = 1.0;
        let stopped = self.track(o, d, t0, t1, rng, RATIO_BOOST, |_, ratio, rng| {
            weight *= 1.0 - ratio;
            if weight < ROULETTE_WEIGHT {
                if rng() * ROULETTE_WEIGHT >= weight {
                    return ControlFlow::Break(());
                }
                weight = ROULETTE_WEIGHT;
            }
            ControlFlow::Continue(())
        });
        if stopped.is_some() { 0.0 } else { weight }
    }

    /// Tentative collisions on `[t0, t1]` (clipped, `t1` may be `+inf` if the envelope optical depth is finite),
    /// in order, against the piecewise majorant. `collide(t, sigma_t / majorant, rng)` decides at each; the first
    /// `Break` ends the walk and is returned, `None` if the walk passed `t1`.
    /// `boost` >= 1 multiplies the majorant: 1 for delta tracking and free flight, more for
    /// ratio tracking, whose variance falls as the majorant rises (see [`RATIO_BOOST`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn track<B, R: FnMut() -> f64>(
        &self,
        o: DVec3,
        d: DVec3,
        t0: f64,
        t1: f64,
        rng: &mut R,
        boost: f64,
        mut collide: impl FnMut(f64, f64, &mut R) -> ControlFlow<B>,
    ) -> Option<B> {
        let speed = d.length();
        let scale = self.noise_max() * boost;
        // Exponent change of the envelope per unit t
        let dk_dt = (self.falloff * d.y).abs();
        let mut t = t0;
        let mut tau_star = exp1(rng);
        while t < t1 {
            // A piece over which the envelope changes by at most a factor e
            let mut t_end = if dk_dt == 0.0 {
                t1
            } else {
                (t + 1.0 / dk_dt).min(t1)
            };
            if t_end <= t {
                t_end = t1;
            }
            let major = self.majorant(o, d, t, t_end) * boost;
            let major_t = major * speed;
            // The tail, or a piece so thin that walking piece by piece would take millions
            // of them (a ray descending from far above steep fog): the envelope-shaped
            // majorant, exact anywhere, takes over.
            if major_t * (t_end - t) < THIN_PIECE_TAU
                || scale * self.envelope_tau(o, d, t, t1) <= TAIL_TAU
            {
                // Tail: the majorant is (1 + amplitude) * envelope, collisions by closed-form inversion
                loop {
                    let y = o.y + d.y * t;
                    let s = exponential_height::invert_optical_depth(
                        self.density,
                        self.falloff,
                        self.base_height,
                        y,
                        d.y / speed,
                        tau_star / scale,
                    )?;
                    let t_next = t + s / speed;
                    if t_next >= t1 {
                        return None;
                    }
                    t = t_next;
                    let p = o + d * t;
                    let major = scale * self.envelope(p.y);
                    let ratio = if major > 0.0 {
                        self.sigma_t_unbounded(p) / major
                    } else {
                        0.0
                    };
                    if let ControlFlow::Break(b) = collide(t, ratio, rng) {
                        return Some(b);
                    }
                    tau_star = exp1(rng);
                }
            }
            loop {
                let room = major_t * (t_end - t);
                if tau_star >= room {
                    tau_star -= room;
                    t = t_end;
                    break;
                }
                t += tau_star / major_t;
                let p = o + d * t;
                let ratio = self.sigma_t_unbounded(p) / major;
                debug_assert!(
                    ratio <= 1.0 + 1e-12,
                    "majorant below sigma_t: ratio {ratio}"
                );
                if let ControlFlow::Break(b) = collide(t, ratio, rng) {
                    return Some(b);
                }
                tau_star = exp1(rng);
            }
        }
        None
    }

    /// Jittered ray marching of `[t0, t1]` (clipped) with a step of `step` metres (> 0) and offset `xi`.
    ///
    /// `step_fn(t_a, t_b, sigma_t_times_speed)` sees each step, whose sigma_t is taken constant; a `Break` stops the
    /// march early. Returns the marched optical depth, or `Break` (also when it exceeds `TAU_BLACK`: T = 0).
    pub(crate) fn march<B>(
        &self,
        o: DVec3,
        d: DVec3,
        (t0, t1): (f64, f64),
        step: f64,
        xi: f64,
        mut step_fn: impl FnMut(f64, f64, f64) -> ControlFlow<B>,
    ) -> ControlFlow<Option<B>, f64> {
        let speed = d.length();
        debug_assert!(step > 0.0 && step.is_finite(), "march step {step}");
        // Where sigma_t is constant along the ray (uniform, or a horizontal ray through
        // height fog, without noise) every step size gives the same, exact result: one
        // step. Otherwise a thin start is skipped, up to where the bound on its optical
        // depth reaches MARCH_TAIL_TAU (a ray descending from far above steep fog).
        let constant = self.noise.is_none() && (self.falloff == 0.0 || d.y == 0.0);
        let t0 = if constant {
            t0
        } else {
            self.march_start(o, d, t0, t1)
        };
        let t_end = if t1.is_finite() {
            t1
        } else if constant {
            f64::INFINITY
        } else {
            self.march_end(o, d, t0)
        };
        let h = if constant {
            f64::INFINITY
        } else {
            step / speed
        };
        let mut tau = 0.0;
        let mut i = 0.0f64;
        loop {
            let t_a = if i == 0.0 { t0 } else { t0 + i * h };
            if t_a >= t_end {
                return ControlFlow::Continue(tau);
            }
            let t_b = (t0 + (i + 1.0) * h).min(t_end);
            let t_look = if constant {
                t_a
            } else {
                t_a + xi * (t_b - t_a)
            };
            let rate = self.sigma_t_unbounded(o + d * t_look) * speed;
            if let ControlFlow::Break(b) = step_fn(t_a, t_b, rate) {
                return ControlFlow::Break(Some(b));
            }
            if rate == 0.0 && t_b.is_infinite() {
                return ControlFlow::Continue(tau);
            }
            tau += rate * (t_b - t_a);
            if tau >= TAU_BLACK {
                return ControlFlow::Break(None);
            }
            i += 1.0;
        }
    }

    /// The t from which marching `[t0, t1]` must start: `t0`, or, when the ray descends into a
    /// density growing from negligible, the t before which the bound on the optical depth is
    /// below `MARCH_TAIL_TAU`.
    fn march_start(&self, o: DVec3, d: DVec3, t0: f64, t1: f64) -> f64 {
        let speed = d.length();
        if self.falloff * d.y >= 0.0 {
            return t0;
        }
        let s = exponential_height::invert_optical_depth(
            self.density * self.noise_max(),
            self.falloff,
            self.base_height,
            o.y + d.y * t0,
            d.y / speed,
            MARCH_TAIL_TAU,
        );
        match s {
            Some(s) if s.is_finite() => (t0 + s / speed).min(t1),
            _ => t0,
        }
    }

    /// For an infinite interval whose envelope thins out: the t beyond which the bound on the optical depth left
    /// is below `MARCH_TAIL_TAU` (`+inf` if it does not thin out: then only a `Break` ends the march).
    fn march_end(&self, o: DVec3, d: DVec3, t0: f64) -> f64 {
        let speed = d.length();
        // Optical depth left from arc length s: A exp(-dk s) / dk, A the envelope at t0, dk per metre
        let dk = self.falloff * d.y / speed;
        if dk <= 0.0 {
            return f64::INFINITY;
        }
        let ln_left = self.noise_max().ln() + self.density.ln()
            - self.falloff * (o.y + d.y * t0 - self.base_height)
            - dk.ln();
        let s = ((ln_left - MARCH_TAIL_TAU.ln()) / dk).max(0.0);
        t0 + s / speed
    }
}

#[cfg(test)]
mod tests {
    use super::super::NoiseParams;
    use super::super::test_util::{Rng, integrate, mean_and_stderr};
    use super::*;

    fn exponential(bounds: Option<(DVec3, DVec3)>) -> Medium {
        Medium::new(0.5, 0.6, 1.0, DVec3::ONE, 0.0, bounds, None)
    }

    fn noisy(falloff: f64) -> Medium {
        let noise = NoiseParams {
            frequency: 0.8,
            amplitude: 0.7,
            octaves: 3,
            seed: 4,
        };
        Medium::new(0.3, falloff, 0.0, DVec3::ONE, 0.0, None, Some(noise))
    }

    /// exp(-quadrature of sigma_t over the clipped ray): independent of every estimator.
    fn t_quadrature(m: &Medium, o: DVec3, d: DVec3, t_max: f64) -> f64 {
        let Some((t0, t1)) = m.clip(o, d, t_max) else {
            return 1.0;
        };
        let tau = integrate(
            |t| m.sigma_t_unbounded(o + d * t) * d.length(),
            t0,
            t1,
            1e-10,
        );
        (-tau).exp()
    }

    /// |z| of an estimator's mean against an exact value, with the estimated standard error.
    fn z_score(
        m: &Medium,
        o: DVec3,
        d: DVec3,
        t_max: f64,
        est: TransmittanceEstimator,
        exact: f64,
        seed: u64,
    ) -> f64 {
        z_score_n(m, (o, d, t_max), est, exact, seed, 20_000)
    }

    /// The same with `n` samples.
    fn z_score_n(
        m: &Medium,
        (o, d, t_max): (DVec3, DVec3, f64),
        est: TransmittanceEstimator,
        exact: f64,
        seed: u64,
        n: usize,
    ) -> f64 {
        let mut rng = Rng::new(seed);
        let mut u = rng.closure();
        let xs: Vec<f64> = (0..n)
            .map(|_| m.transmittance(o, d, t_max, est, &mut u))
            .collect();
        let (mean, se) = mean_and_stderr(&xs);
        assert!(se > 0.0, "{est:?}: no variance, mean {mean} vs {exact}");
        (mean - exact) / se
    }

    /// Rays of the z-tests: (origin, direction, t_max) with T well inside (0, 1).
    fn rays() -> Vec<(DVec3, DVec3, f64)> {
        vec![
            (
                DVec3::new(0.0, 1.0, 0.0),
                DVec3::new(1.0, 0.3, 0.0).normalize(),
                3.0,
            ),
            // Horizontal, below the base (denser), non-unit direction
            (DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.0, 0.0, 2.5), 0.5),
            // Steep descent over many pieces: envelope grows by e^6
            (
                DVec3::new(0.0, 10.0, 0.0),
                DVec3::new(0.1, -1.0, 0.0).normalize(),
                10.0,
            ),
            // Rising to infinity: the tail
            (
                DVec3::new(0.0, 2.0, 0.0),
                DVec3::new(0.0, 0.5, 1.0).normalize(),
                f64::INFINITY,
            ),
        ]
    }

    #[test]
    fn tracking_agrees_with_analytic() {
        // The steep ray starts above these bounds
        let bounds = (DVec3::new(-2.0, -5.0, -2.0), DVec3::new(6.0, 8.0, 6.0));
        let media = [
            exponential(None),
            exponential(Some(bounds)),
            Medium::new(0.25, 0.0, 0.0, DVec3::ONE, 0.0, None, None),
        ];
        let mut seed = 100;
        for m in &media {
            for &(o, d, t_max) in &rays() {
                if m.is_homogeneous() && t_max.is_infinite() {
                    continue;
                }
                let exact =
                    m.transmittance(o, d, t_max, TransmittanceEstimator::Analytic, &mut || 0.5);
                assert!(exact > 0.05 && exact < 0.95, "test ray T={exact}");
                assert!(
                    t_max.is_infinite() || (exact - t_quadrature(m, o, d, t_max)).abs() < 1e-10
                );
                for est in [
                    TransmittanceEstimator::RatioTracking,
                    TransmittanceEstimator::DeltaTracking,
                ] {
                    seed += 1;
                    let z = z_score(m, o, d, t_max, est, exact, seed);
                    assert!(z.abs() < 4.0, "{est:?} z={z} on {m:?} ray {o} {d} {t_max}");
                }
            }
        }
    }

    #[test]
    fn tracking_agrees_with_quadrature_in_noise() {
        let mut seed = 200;
        for m in &[noisy(0.0), noisy(0.6)] {
            for &(o, d, t_max) in &rays()[..3] {
                let exact = t_quadrature(m, o, d, t_max);
                assert!(exact > 0.02 && exact < 0.98, "test ray T={exact}");
                for est in [
                    TransmittanceEstimator::RatioTracking,
                    TransmittanceEstimator::DeltaTracking,
                ] {
                    seed += 1;
                    let z = z_score(m, o, d, t_max, est, exact, seed);
                    assert!(z.abs() < 4.0, "{est:?} z={z} ray {o} {d} {t_max}");
                }
            }
        }
        // Rising to infinity through noise: against quadrature to where the envelope is below 1e-18
        let m = noisy(0.6);
        let (o, d, _) = rays()[3];
        let exact = t_quadrature(&m, o, d, 70.0 / (0.6 * d.y));
        let z = z_score(
            &m,
            o,
            d,
            f64::INFINITY,
            TransmittanceEstimator::RatioTracking,
            exact,
            300,
        );
        assert!(z.abs() < 4.0, "ratio tracking to infinity z={z}");
    }

    #[test]
    fn ratio_tracking_roulette_is_unbiased() {
        // T ~ 2e-5: ratio-tracking weights fall below the roulette threshold on most rays. The estimator is
        // skewed (relative deviation ~18 per ray), hence the larger sample count
        let noise = NoiseParams {
            frequency: 0.8,
            amplitude: 0.7,
            octaves: 3,
            seed: 4,
        };
        let m = Medium::new(1.0, 0.0, 0.0, DVec3::ONE, 0.0, None, Some(noise));
        let (o, d, t_max) = (DVec3::ZERO, DVec3::new(1.0, 0.1, 0.2).normalize(), 11.0);
        let exact = t_quadrature(&m, o, d, t_max);
        assert!(exact < 1e-4 && exact > 1e-6, "T={exact}");
        let est = TransmittanceEstimator::RatioTracking;
        let z = z_score_n(&m, (o, d, t_max), est, exact, 400, 200_000);
        assert!(z.abs() < 4.0, "ratio tracking with roulette z={z}");
    }

    /// The least-squares slope of ln(err) against ln(step).
    fn slope(steps: &[f64], errs: &[f64]) -> f64 {
        let xs: Vec<f64> = steps.iter().map(|s| s.ln()).collect();
        let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
        let n = xs.len() as f64;
        let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
        let sxx: f64 = xs.iter().map(|x| (x - mx) * (x - mx)).sum();
        sxy / sxx
    }

    #[test]
    fn ray_march_converges_at_its_order() {
        // A sloped ray through height fog: sigma_t differs at the ends, so the rectangle rule errs at order h
        let m = exponential(None);
        let (o, d, t_max) = (
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.8, 0.0).normalize(),
            4.0,
        );
        let exact = m.transmittance(o, d, t_max, TransmittanceEstimator::Analytic, &mut || 0.5);
        let steps: Vec<f64> = [8.0, 16.0, 32.0, 64.0, 128.0]
            .iter()
            .map(|n| 4.0 / n)
            .collect();
        let (mut fixed, mut mean) = (Vec::new(), Vec::new());
        for &step in &steps {
            let est = TransmittanceEstimator::RayMarch { step };
            // One fixed offset: first order
            fixed.push((m.transmittance(o, d, t_max, est, &mut || 0.0) - exact).abs());
            // The expectation over the offset (Gauss-Kronrod over xi): second order
            let e = integrate(
                |xi| m.transmittance(o, d, t_max, est, &mut || xi),
                0.0,
                1.0,
                1e-13,
            );
            mean.push((e - exact).abs());
        }
        let (s1, s2) = (slope(&steps, &fixed), slope(&steps, &mean));
        assert!(
            (s1 - 1.0).abs() < 0.1,
            "fixed-offset order {s1}, errors {fixed:?}"
        );
        assert!((s2 - 2.0).abs() < 0.1, "mean order {s2}, errors {mean:?}");
        // And in noise, the mean converges to the quadrature
        let m = noisy(0.3);
        let exact = t_quadrature(&m, o, d, t_max);
        let e = integrate(
            |xi| {
                m.transmittance(
                    o,
                    d,
                    t_max,
                    TransmittanceEstimator::RayMarch { step: 0.01 },
                    &mut || xi,
                )
            },
            0.0,
            1.0,
            1e-10,
        );
        assert!((e - exact).abs() < 1e-4, "{e} vs {exact}");
    }

    #[test]
    fn ray_march_to_infinity_and_edge_cases() {
        let m = exponential(None);
        let (o, d) = (
            DVec3::new(0.0, 2.0, 0.0),
            DVec3::new(0.0, 1.0, 1.0).normalize(),
        );
        let exact = m.transmittance(
            o,
            d,
            f64::INFINITY,
            TransmittanceEstimator::Analytic,
            &mut || 0.5,
        );
        let e = integrate(
            |xi| {
                m.transmittance(
                    o,
                    d,
                    f64::INFINITY,
                    TransmittanceEstimator::RayMarch { step: 0.02 },
                    &mut || xi,
                )
            },
            0.0,
            1.0,
            1e-12,
        );
        assert!((e - exact).abs() < 1e-5, "{e} vs {exact}");
        // Descending or horizontal to infinity: black; vacuum and empty clips: clear
        for est in [
            TransmittanceEstimator::Analytic,
            TransmittanceEstimator::RatioTracking,
            TransmittanceEstimator::DeltaTracking,
            TransmittanceEstimator::RayMarch { step: 0.1 },
        ] {
            assert_eq!(
                m.transmittance(o, DVec3::X, f64::INFINITY, est, &mut || 0.5),
                0.0
            );
            assert_eq!(
                noisy(0.0).transmittance(o, DVec3::X, f64::INFINITY, est, &mut || 0.5),
                0.0
            );
            let vacuum = Medium::new(0.0, 0.0, 0.0, DVec3::ONE, 0.0, None, None);
            assert_eq!(
                vacuum.transmittance(o, DVec3::X, f64::INFINITY, est, &mut || 0.5),
                1.0
            );
            let boxed = exponential(Some((DVec3::splat(5.0), DVec3::splat(6.0))));
            assert_eq!(
                boxed.transmittance(o, DVec3::X, 100.0, est, &mut || 0.5),
                1.0
            );
            assert_eq!(m.transmittance(o, d, 0.0, est, &mut || 0.5), 1.0);
        }
        // Very dense: exactly 0 without looping
        let dense = Medium::new(1e3, 0.0, 0.0, DVec3::ONE, 0.0, None, None);
        assert_eq!(
            dense.transmittance(
                o,
                DVec3::X,
                10.0,
                TransmittanceEstimator::RatioTracking,
                &mut || 0.5
            ),
            0.0
        );
    }
}
