//! Free-flight distance sampling: where along a ray the next real collision
//! with the medium happens, or that none happens before `t_max`.
//!
//! | `FreeFlightMethod` | media | exact | random numbers |
//! |---|---|---|---|
//! | `ClosedForm` | no noise | yes: inverts the optical depth in closed form (log1p) | 1 |
//! | `DeltaTracking` | any, noise included | yes (unbiased) | 2 per tentative collision |
//! | `RayMarch { step }` | any | consistent, O(step^2) in the mean | 2 |
//!
//! The result [`FreeFlight::Scatter`] at `t` is a real collision sampled with
//! density `sigma_t(t) * T(t0, t)` (per unit `t`): the caller multiplies its
//! throughput by the albedo `sigma_s / sigma_t`. [`FreeFlight::Pass`] has the
//! probability `T` of the whole clipped interval, weight 1. With `t_max = +inf`
//! and a ray rising out of height fog, `Pass` is an escape with probability
//! `exp(-tau(inf))`.
//!
//! [`Medium::free_flight_pdf`] and [`Medium::free_flight_pass_prob`] describe the
//! closed-form sampler, for MIS against equiangular sampling. For a noise medium
//! they are those of the envelope density (the sampler the closed form would be
//! on the envelope), not of delta tracking on the true density, whose pdf has no
//! closed form: MIS weights built from them stay valid weights (any positive
//! function of `t` gives an unbiased MIS combination when both strategies use
//! it), they are just not the balance heuristic of the sampler actually used.

use std::ops::ControlFlow;

use glam::DVec3;

use super::Medium;
use super::exponential_height;
use super::transmittance::exp1;

/// The outcome of free-flight sampling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FreeFlight {
    /// A real collision at ray parameter `t` (throughput times albedo).
    Scatter {
        /// Ray parameter of the collision.
        t: f64,
    },
    /// No collision before `t_max` (weight 1).
    Pass,
}

/// How free-flight distances are sampled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FreeFlightMethod {
    /// Closed-form inversion of the envelope optical depth (media without noise; noise falls back to delta tracking).
    ClosedForm,
    /// Delta tracking against the piecewise majorant.
    DeltaTracking,
    /// Inversion of the jittered ray-marched optical depth; `step` in metres.
    RayMarch {
        /// Step length, metres.
        step: f64,
    },
}

impl Medium {
    /// Samples the next real collision along `o + t d` in `[0, t_max]` (within the bounds; `t_max` may be `+inf`).
    ///
    /// `ClosedForm` on a noise medium, or `RayMarch` with a step that is not positive and finite, is a caller error:
    /// it debug-asserts and uses delta tracking.
    pub fn sample_free_flight(
        &self,
        o: DVec3,
        d: DVec3,
        t_max: f64,
        method: FreeFlightMethod,
        rng: &mut impl FnMut() -> f64,
    ) -> FreeFlight {
        if self.is_vacuum() || d == DVec3::ZERO {
            return FreeFlight::Pass;
        }
        let Some((t0, t1)) = self.clip(o, d, t_max) else {
            return FreeFlight::Pass;
        };
        match method {
            FreeFlightMethod::ClosedForm if self.has_closed_form() => {
                self.closed_form_flight(o, d, t0, t1, rng)
            }
            FreeFlightMethod::RayMarch { step } if step > 0.0 && step.is_finite() => {
                let tau_star = exp1(rng);
                let xi = rng();
                let mut tau = 0.0;
                let flow = self.march(o, d, (t0, t1), step, xi, |t_a, t_b, rate| {
                    let step_tau = rate * (t_b - t_a);
                    if tau + step_tau > tau_star {
                        // sigma_t is constant over the step: invert linearly
                        return ControlFlow::Break(t_a + (tau_star - tau) / rate);
                    }
                    tau += step_tau;
                    ControlFlow::Continue(())
                });
                match flow {
                    ControlFlow::Break(Some(t)) => FreeFlight::Scatter { t },
                    _ => FreeFlight::Pass,
                }
            }
            FreeFlightMethod::ClosedForm
            | FreeFlightMethod::DeltaTracking
            | FreeFlightMethod::RayMarch { .. } => {
                debug_assert!(
                    method == FreeFlightMethod::DeltaTracking,
                    "{method:?}: closed form on a noise medium, or a march step that is not positive"
                );
                let hit = self.track(o, d, t0, t1, rng, 1.0, |t, ratio, rng| {
                    if rng() < ratio {
                        ControlFlow::Break(t)
                    } else {
                        ControlFlow::Continue(())
                    }
                });
                hit.map_or(FreeFlight::Pass, |t| FreeFlight::Scatter { t })
            }
        }
    }

    /// Closed-form inversion over the clipped `[t0, t1]`: pass if the unit exponential exceeds the total optical depth.
    fn closed_form_flight(
        &self,
        o: DVec3,
        d: DVec3,
        t0: f64,
        t1: f64,
        rng: &mut impl FnMut() -> f64,
    ) -> FreeFlight {
        let tau_star = exp1(rng);
        if tau_star >= self.envelope_tau(o, d, t0, t1) {
            return FreeFlight::Pass;
        }
        // tau_star < tau(t0, t1) guarantees an inverse up to rounding at the far end
        match self.invert_in(o, d, t0, t1, tau_star) {
            Some(t) => FreeFlight::Scatter { t },
            None => FreeFlight::Pass,
        }
    }

    /// The `t` in the clipped `[0, t_max]` at which the envelope's optical depth reaches
    /// `tau_star` (closed form; the caller knows it is below the whole segment's), or
    /// None beyond the medium.
    pub(crate) fn collision_at_depth(
        &self,
        o: DVec3,
        d: DVec3,
        t_max: f64,
        tau_star: f64,
    ) -> Option<f64> {
        let (t0, t1) = self.clip(o, d, t_max)?;
        self.invert_in(o, d, t0, t1, tau_star)
    }

    /// The ray parameter in `[t0, t1]` at which the envelope's optical depth from t0
    /// reaches `tau_star` (closed form), or None beyond the medium.
    fn invert_in(&self, o: DVec3, d: DVec3, t0: f64, t1: f64, tau_star: f64) -> Option<f64> {
        let speed = d.length();
        let s = exponential_height::invert_optical_depth(
            self.density,
            self.falloff,
            self.base_height,
            o.y + d.y * t0,
            d.y / speed,
            tau_star,
        )?;
        Some((t0 + s / speed).min(t1))
    }

    /// A collision forced into the segment `[0, t_max]` of a medium with a closed form
    /// (no noise): t with density `sigma_t(t) |d| T(0, t) / P` and P = 1 - T(0, t_max), the
    /// probability that free flight would have collided there; `(t, P)`. The free-flight
    /// estimator's collision branch, conditioned on colliding: weight P instead of a
    /// binary choice. None when nothing can collide (P = 0) or the medium has noise (the
    /// envelope is not its density).
    pub fn sample_collision_in(
        &self,
        o: DVec3,
        d: DVec3,
        t_max: f64,
        u: f64,
    ) -> Option<(f64, f64)> {
        if !self.has_closed_form() || self.is_vacuum() || d == DVec3::ZERO {
            return None;
        }
        let (t0, t1) = self.clip(o, d, t_max)?;
        let p_collide = -(-self.envelope_tau(o, d, t0, t1)).exp_m1();
        if !(p_collide > 0.0) {
            return None;
        }
        // The unit exponential's inverse CDF on [0, P): always below the optical depth.
        let tau_star = -(-u * p_collide).ln_1p();
        Some((self.invert_in(o, d, t0, t1, tau_star)?, p_collide))
    }

    /// The density per unit `t` of [`FreeFlight::Scatter`] at `t` under the closed-form sampler,
    /// `sigma_t(t) |d| T(t0, t)`, 0 outside the clipped interval; for a noise medium that of the envelope density.
    pub fn free_flight_pdf(&self, o: DVec3, d: DVec3, t_max: f64, t: f64) -> f64 {
        match self.clip(o, d, t_max) {
            Some((t0, t1)) if self.density > 0.0 && t >= t0 && t <= t1 => {
                self.envelope_on_ray(o, d, t) * d.length() * (-self.envelope_tau(o, d, t0, t)).exp()
            }
            _ => 0.0,
        }
    }

    /// The probability of [`FreeFlight::Pass`] under the closed-form sampler, `exp(-tau)` over the clipped
    /// `[0, t_max]`; for a noise medium that of the envelope density.
    pub fn free_flight_pass_prob(&self, o: DVec3, d: DVec3, t_max: f64) -> f64 {
        (-self.envelope_optical_depth(o, d, t_max)).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::super::NoiseParams;
    use super::super::test_util::{Rng, assert_chi_square, integrate, integrate_to_infinity};
    use super::*;

    const BINS: usize = 40;

    /// Histogram of `n` samples over `[t0, t_hi]` in BINS bins, then [t_hi, t1] (if t_hi < t1), then Pass.
    fn histogram(
        m: &Medium,
        ray: (DVec3, DVec3, f64),
        method: FreeFlightMethod,
        t_hi: f64,
        n: usize,
        seed: u64,
    ) -> Vec<f64> {
        let (o, d, t_max) = ray;
        let (t0, t1) = m.clip(o, d, t_max).unwrap();
        let mut counts = vec![0.0; BINS + 2];
        let mut rng = Rng::new(seed);
        let mut u = rng.closure();
        for _ in 0..n {
            match m.sample_free_flight(o, d, t_max, method, &mut u) {
                FreeFlight::Scatter { t } => {
                    assert!(t >= t0 && t <= t1, "t={t} outside [{t0}, {t1}]");
                    let bin = ((t - t0) / (t_hi - t0) * BINS as f64).floor() as usize;
                    // t = t1 exactly belongs to the last bin when the bins end at t1
                    counts[bin.min(if t_hi >= t1 { BINS - 1 } else { BINS })] += 1.0;
                }
                FreeFlight::Pass => counts[BINS + 1] += 1.0,
            }
        }
        counts
    }

    /// Expected counts of the histogram from bin masses of a density (by quadrature) and a pass probability.
    fn expected(
        pdf: impl Fn(f64) -> f64,
        t0: f64,
        t_hi: f64,
        t1: f64,
        pass: f64,
        n: usize,
    ) -> Vec<f64> {
        let width = (t_hi - t0) / BINS as f64;
        let mut masses: Vec<f64> = (0..BINS)
            .map(|i| {
                integrate(
                    &pdf,
                    t0 + i as f64 * width,
                    t0 + (i + 1) as f64 * width,
                    1e-13,
                )
            })
            .collect();
        masses.push(if t1.is_infinite() {
            integrate_to_infinity(&pdf, t_hi, 1e-13)
        } else {
            integrate(&pdf, t_hi, t1, 1e-13)
        });
        masses.push(pass);
        masses.iter().map(|m| m * n as f64).collect()
    }

    fn rays() -> Vec<(Medium, (DVec3, DVec3, f64))> {
        let exp = |bounds| Medium::new(0.5, 0.6, 1.0, DVec3::ONE, 0.0, bounds, None);
        let boxed = (DVec3::new(-1.0, -1.0, 2.0), DVec3::new(1.0, 4.0, 6.0));
        vec![
            (
                Medium::new(0.3, 0.0, 0.0, DVec3::ONE, 0.0, None, None),
                (DVec3::ZERO, DVec3::X, 5.0),
            ),
            // Rising to infinity: escapes
            (
                exp(None),
                (
                    DVec3::new(0.0, 1.0, 0.0),
                    DVec3::new(0.0, 0.5, 1.0).normalize(),
                    f64::INFINITY,
                ),
            ),
            // Steep descent, non-unit direction
            (
                exp(None),
                (DVec3::new(0.0, 8.0, 0.0), DVec3::new(0.3, -2.0, 0.0), 4.0),
            ),
            // Exactly horizontal, and nearly
            (exp(None), (DVec3::new(0.0, 0.5, 0.0), DVec3::Z, 3.0)),
            (
                exp(None),
                (DVec3::new(0.0, 0.5, 0.0), DVec3::new(0.0, 1e-9, 1.0), 3.0),
            ),
            // Origin outside the bounds
            (
                exp(Some(boxed)),
                (DVec3::new(0.0, 0.0, 0.0), DVec3::new(0.0, 0.2, 1.0), 20.0),
            ),
        ]
    }

    #[test]
    fn closed_form_matches_pdf_and_pdf_integrates_to_one() {
        let n = 100_000;
        for (k, (m, ray)) in rays().into_iter().enumerate() {
            let (o, d, t_max) = ray;
            let (t0, t1) = m.clip(o, d, t_max).unwrap();
            let t_hi = if t1.is_infinite() { t0 + 15.0 } else { t1 };
            let pdf = |t: f64| m.free_flight_pdf(o, d, t_max, t);
            let pass = m.free_flight_pass_prob(o, d, t_max);
            assert!(pass > 0.01 && pass < 0.9, "ray {k}: pass {pass}");
            let want = expected(pdf, t0, t_hi, t1, pass, n);
            // The pdf and the pass probability sum to one
            let total: f64 = want.iter().sum::<f64>() / n as f64;
            assert!((total - 1.0).abs() < 1e-10, "ray {k}: total mass {total}");
            let got = histogram(
                &m,
                ray,
                FreeFlightMethod::ClosedForm,
                t_hi,
                n,
                40 + k as u64,
            );
            assert_chi_square(&got, &want, &format!("closed form, ray {k}"));
            // Delta tracking samples the same density
            let got = histogram(
                &m,
                ray,
                FreeFlightMethod::DeltaTracking,
                t_hi,
                n / 2,
                60 + k as u64,
            );
            let want: Vec<f64> = want.iter().map(|w| w / 2.0).collect();
            assert_chi_square(&got, &want, &format!("delta tracking, ray {k}"));
        }
    }

    #[test]
    fn closed_form_inverts_exactly_and_is_stable_at_horizontal() {
        let m = Medium::new(0.5, 0.6, 1.0, DVec3::ONE, 0.0, None, None);
        let o = DVec3::new(0.0, 3.0, 0.0);
        for &dy in &[0.0, 1e-12, -1e-12, 1e-6, -0.7, 0.7] {
            let d = DVec3::new(1.0, dy, 0.0);
            for &u in &[0.0f64, 0.1, 0.5, 0.9] {
                let want = -(-u).ln_1p();
                match m.sample_free_flight(o, d, 1e3, FreeFlightMethod::ClosedForm, &mut || u) {
                    // The sampled t has optical depth -ln(1 - u)
                    FreeFlight::Scatter { t } => {
                        let tau = m.envelope_optical_depth(o, d, t);
                        assert!(
                            (tau - want).abs() <= 1e-13 * want,
                            "dy={dy} u={u}: {tau} vs {want}"
                        );
                    }
                    // Only if the whole ray's optical depth is below -ln(1 - u)
                    FreeFlight::Pass => {
                        assert!(m.envelope_optical_depth(o, d, 1e3) <= want, "dy={dy} u={u}")
                    }
                }
            }
        }
        // Horizontal and 1e-12 off it give the same t to ~1e-11
        let t_of = |dy: f64| match m.sample_free_flight(
            o,
            DVec3::new(1.0, dy, 0.0),
            1e3,
            FreeFlightMethod::ClosedForm,
            &mut || 0.7,
        ) {
            FreeFlight::Scatter { t } => t,
            FreeFlight::Pass => panic!("pass"),
        };
        assert!((t_of(0.0) - t_of(1e-12)).abs() < 1e-10 * t_of(0.0));
        // Escape: a rising ray with u beyond 1 - exp(-tau(inf)) passes
        let up = DVec3::new(0.0, 1.0, 0.0);
        let escape = m.free_flight_pass_prob(o, up, f64::INFINITY);
        assert!((escape - (-(0.5 * (-1.2f64).exp() / 0.6)).exp()).abs() < 1e-15);
        let u_edge = 1.0 - escape;
        assert_eq!(
            m.sample_free_flight(
                o,
                up,
                f64::INFINITY,
                FreeFlightMethod::ClosedForm,
                &mut || u_edge + 1e-9
            ),
            FreeFlight::Pass
        );
        assert!(matches!(
            m.sample_free_flight(o, up, f64::INFINITY, FreeFlightMethod::ClosedForm, &mut || u_edge - 1e-9),
            FreeFlight::Scatter { t } if t.is_finite() && t > 10.0
        ));
        // Vacuum passes, pdf 0
        let vacuum = Medium::new(0.0, 0.0, 0.0, DVec3::ONE, 0.0, None, None);
        assert_eq!(
            vacuum.sample_free_flight(o, up, 1.0, FreeFlightMethod::ClosedForm, &mut || 0.5),
            FreeFlight::Pass
        );
        assert_eq!(vacuum.free_flight_pdf(o, up, 1.0, 0.5), 0.0);
        assert_eq!(vacuum.free_flight_pass_prob(o, up, f64::INFINITY), 1.0);
    }

    #[test]
    fn delta_tracking_in_noise_matches_quadrature() {
        let noise = NoiseParams {
            frequency: 0.9,
            amplitude: 0.9,
            octaves: 3,
            seed: 2,
        };
        let m = Medium::new(0.4, 0.3, 0.0, DVec3::ONE, 0.0, None, Some(noise));
        let ray = (
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.0, -0.2, 0.3).normalize(),
            6.0,
        );
        let (o, d, t_max) = ray;
        // Scatter density sigma_t(t) T(t): bin masses are differences of T at the edges
        let n = 100_000;
        let width = t_max / BINS as f64;
        let sigma = |t: f64| m.sigma_t(o + d * t);
        let mut tau = 0.0f64;
        let mut want = Vec::new();
        for i in 0..BINS {
            let a = i as f64 * width;
            let step = integrate(sigma, a, a + width, 1e-12);
            want.push(((-tau).exp() - (-(tau + step)).exp()) * n as f64);
            tau += step;
        }
        want.push(0.0);
        want.push((-tau).exp() * n as f64);
        assert!((-tau).exp() > 0.05 && (-tau).exp() < 0.9);
        let got = histogram(&m, ray, FreeFlightMethod::DeltaTracking, t_max, n, 7);
        assert_chi_square(&got, &want, "delta tracking in noise");
        // Ray-marched inversion with a fine step: its O(step^2) bias is far below the statistical error
        let got = histogram(
            &m,
            ray,
            FreeFlightMethod::RayMarch { step: 0.02 },
            t_max,
            n / 4,
            8,
        );
        let want: Vec<f64> = want.iter().map(|w| w / 4.0).collect();
        assert_chi_square(&got, &want, "ray-marched inversion in noise");
    }

    #[test]
    fn ray_march_inversion_matches_ray_march_transmittance() {
        // Pass probability of the marched inversion = the marched transmittance for the same offset
        let m = Medium::new(0.5, 0.6, 1.0, DVec3::ONE, 0.0, None, None);
        let (o, d) = (DVec3::ZERO, DVec3::new(1.0, 0.8, 0.0).normalize());
        let step = 0.5;
        let xi = 0.25;
        let t_march = m.transmittance(
            o,
            d,
            4.0,
            super::super::TransmittanceEstimator::RayMarch { step },
            &mut || xi,
        );
        // u1 just below / above 1 - T: the first draw is tau*, the second xi
        for (u1, want_pass) in [(1.0 - t_march - 1e-9, false), (1.0 - t_march + 1e-9, true)] {
            let mut draws = [u1, xi].into_iter();
            let f =
                m.sample_free_flight(o, d, 4.0, FreeFlightMethod::RayMarch { step }, &mut || {
                    draws.next().unwrap()
                });
            assert_eq!(f == FreeFlight::Pass, want_pass, "u1={u1}: {f:?}");
        }
    }
}
