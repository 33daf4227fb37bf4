//! The summary of a scene's curves: the time each configuration takes to reach the target
//! error, and its speed-up over the baseline.

use serde::Serialize;

use super::run::{ConfigRun, Cost, median};

/// One row of a scene's summary.
#[derive(Clone, Debug, Serialize)]
pub struct SummaryRow {
    pub config: String,
    /// Seconds to reach the target RMSE (None: the curve stops above it and flattens).
    pub seconds_to_target: Option<f64>,
    /// The time lies beyond the measured levels (Monte Carlo rate assumed).
    pub extrapolated: bool,
    /// Baseline time / this time.
    pub speedup: Option<f64>,
    /// With the cost rounds: the time to the target at the measured cost per sample (the
    /// curve's samples times it: the median of its ratios to the baseline's cost round by
    /// round, times the baseline's median), and the speed-up over the baseline by the same
    /// measure.
    /// The RMSE at each level does not depend on the machine (fixed seeds), so these move
    /// only with the cost rounds, which run side by side.
    pub seconds_to_target_at_cost: Option<f64>,
    pub speedup_at_cost: Option<f64>,
}

/// The time a curve reaches error `e` (log-log interpolation; see the module docs), and
/// whether it was extrapolated. None when the curve never gets there and is not falling.
pub fn time_to_error(points: &[(f64, f64)], e: f64) -> Option<(f64, bool)> {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .copied()
        .filter(|&(t, err)| t > 0.0 && err > 0.0 && t.is_finite() && err.is_finite())
        .collect();
    let (&first, &last) = (pts.first()?, pts.last()?);
    if !(e > 0.0) {
        return None;
    }
    // The last level still above the target: the crossing after it is the one that stays.
    match pts.iter().rposition(|&(_, err)| err > e) {
        None => Some((first.0 * (first.1 / e).powi(2), first.1 < e)),
        Some(i) if i + 1 < pts.len() => {
            let ((t0, e0), (t1, e1)) = (pts[i], pts[i + 1]);
            let f = (e.ln() - e0.ln()) / (e1.ln() - e0.ln());
            Some(((t0.ln() + f * (t1.ln() - t0.ln())).exp(), false))
        }
        Some(_) => {
            // Above the target at the end: extrapolate only a curve that is still falling
            // (a biased estimator's floor is not).
            let n = pts.len();
            let falling = n >= 2 && pts[n - 1].1 < pts[n - 2].1 * 0.95;
            falling.then(|| (last.0 * (last.1 / e).powi(2), true))
        }
    }
}

/// A configuration's seconds per sample for the summary: the median over the rounds of its
/// ratio to the baseline's in the same round, times the baseline's median. Pairs by round,
/// since the machine's speed moves between rounds (a round's configurations render within
/// seconds of each other) and a median of each alone would keep that drift.
fn cost_beside(c: &Cost, base: &Cost) -> f64 {
    let ratios: Vec<f64> = c
        .rounds
        .iter()
        .zip(&base.rounds)
        .map(|(a, b)| a / b)
        .filter(|r| r.is_finite() && *r > 0.0)
        .collect();
    median(&ratios) * base.seconds_per_sample
}

/// One row per configuration: its time to `target` and its speed-up over `baseline`.
pub(super) fn summarise(runs: &[ConfigRun], baseline: &str, target: f64) -> Vec<SummaryRow> {
    let times: Vec<Option<(f64, bool)>> = runs
        .iter()
        .map(|r| {
            let pts: Vec<(f64, f64)> = r
                .points
                .iter()
                .map(|p| (p.seconds, p.rmse_corrected))
                .collect();
            time_to_error(&pts, target)
        })
        .collect();
    let base = runs.iter().position(|r| r.config.name == baseline);
    let base_cost = base.and_then(|i| runs[i].cost.as_ref());
    let at_cost: Vec<Option<f64>> = runs
        .iter()
        .map(|r| {
            let c = cost_beside(r.cost.as_ref()?, base_cost?);
            let pts: Vec<(f64, f64)> = r
                .points
                .iter()
                .map(|p| (p.samples as f64 * c, p.rmse_corrected))
                .collect();
            time_to_error(&pts, target).map(|t| t.0)
        })
        .collect();
    let base_time = base.and_then(|i| times[i]).map(|t| t.0);
    let base_at_cost = base.and_then(|i| at_cost[i]);
    let ratio = |b: Option<f64>, t: Option<f64>| match (b, t) {
        (Some(b), Some(t)) if t > 0.0 => Some(b / t),
        _ => None,
    };
    runs.iter()
        .zip(times.iter().zip(&at_cost))
        .map(|(r, (t, &c))| SummaryRow {
            config: r.config.name.clone(),
            seconds_to_target: t.map(|t| t.0),
            extrapolated: t.is_some_and(|t| t.1),
            speedup: ratio(base_time, t.map(|t| t.0)),
            seconds_to_target_at_cost: c,
            speedup_at_cost: ratio(base_at_cost, c),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::config::BenchConfig;
    use crate::bench::run::{BenchPoint, median};

    #[test]
    fn time_to_error_interpolates_and_extrapolates_in_log_log() {
        // error = t^-1/2 exactly: every estimate is exact.
        let pts: Vec<(f64, f64)> = [1.0, 2.0, 4.0, 8.0]
            .iter()
            .map(|&t: &f64| (t, 1.0 / t.sqrt()))
            .collect();
        let (t, ex) = time_to_error(&pts, 0.5).unwrap();
        assert!((t - 4.0).abs() < 1e-12 && !ex);
        let (t, ex) = time_to_error(&pts, 1.0 / 3f64.sqrt()).unwrap();
        assert!((t - 3.0).abs() < 1e-9 && !ex, "{t}");
        let (t, ex) = time_to_error(&pts, 0.25).unwrap();
        assert!((t - 16.0).abs() < 1e-9 && ex);
        let (t, ex) = time_to_error(&pts, 2.0).unwrap();
        assert!((t - 0.25).abs() < 1e-9 && ex);
        // The last crossing counts: an early lucky dip does not.
        let noisy = [(1.0, 0.4), (2.0, 0.6), (4.0, 0.5), (8.0, 0.3)];
        let (t, _) = time_to_error(&noisy, 0.45).unwrap();
        assert!(t > 4.0 && t < 8.0, "{t}");
        // A floor (biased estimator) is never extrapolated below.
        let floor = [(1.0, 0.5), (2.0, 0.4), (4.0, 0.4)];
        assert!(time_to_error(&floor, 0.1).is_none());
    }

    #[test]
    fn summary_speedup_is_baseline_time_over_time() {
        let run = |name: &str, scale: f64| ConfigRun {
            config: BenchConfig::new(name, &[]),
            plan: String::new(),
            points: [1.0, 2.0, 4.0]
                .iter()
                .map(|&t: &f64| BenchPoint {
                    spp: 1,
                    seconds: t * scale,
                    samples: 0,
                    rays: 0,
                    rmse: 0.0,
                    rel_mse: 0.0,
                    rmse_corrected: 1.0 / t.sqrt(),
                })
                .collect(),
            cost: None,
        };
        let runs = vec![run("base", 10.0), run("fast", 1.0)];
        let s = summarise(&runs, "base", 0.6);
        assert!((s[0].speedup.unwrap() - 1.0).abs() < 1e-12);
        assert!((s[1].speedup.unwrap() - 10.0).abs() < 1e-9);
        assert!(s[1].seconds_to_target_at_cost.is_none() && s[1].speedup_at_cost.is_none());
    }

    #[test]
    fn the_speedup_at_cost_is_the_samples_ratio_times_the_cost_ratio() {
        // "good" needs 4x fewer samples for an error (RMSE 0.5 / sqrt(samples) against 1 /
        // sqrt(samples)) at 2x the cost per sample: 2x at cost, whatever the levels' own
        // wall times say (here the machine was 3x slower while "good" ran its levels).
        let run = |name: &str, err: f64, wall: f64, cost: [f64; 3]| ConfigRun {
            config: BenchConfig::new(name, &[]),
            plan: String::new(),
            points: [100u64, 200, 400, 800]
                .iter()
                .map(|&n| BenchPoint {
                    spp: n,
                    seconds: n as f64 * wall,
                    samples: n,
                    rays: 0,
                    rmse: 0.0,
                    rel_mse: 0.0,
                    rmse_corrected: err / (n as f64).sqrt(),
                })
                .collect(),
            cost: Some(crate::bench::run::Cost {
                seconds_per_sample: median(&cost),
                rounds: cost.to_vec(),
            }),
        };
        // Three cost rounds in which the machine ran at 1x, 1/3x and 2/3x its speed; good
        // cost 2x, 2x and 2.5x the baseline in them. The median of the paired ratios is 2;
        // the medians of each alone would give 3.75e-3 / 1.5e-3 = 2.5.
        let runs = vec![
            run("base", 1.0, 1e-3, [1e-3, 3e-3, 1.5e-3]),
            run("good", 0.5, 6e-3, [2e-3, 6e-3, 3.75e-3]),
        ];
        let s = summarise(&runs, "base", 1.0 / 600f64.sqrt());
        // base reaches it at 600 samples (0.9 s at its median cost), good at 150 (0.45 s at
        // twice that).
        assert!((s[0].seconds_to_target_at_cost.unwrap() - 0.9).abs() < 1e-9);
        assert!((s[1].seconds_to_target_at_cost.unwrap() - 0.45).abs() < 1e-9);
        assert!((s[1].speedup_at_cost.unwrap() - 2.0).abs() < 1e-9);
        // The wall-clock figure carries the drift: 0.6 s against 0.9 s.
        assert!((s[1].speedup.unwrap() - 0.6 / 0.9).abs() < 1e-9);
    }
}
