//! The files `verity bench -o DIR` writes: `summary.md`, `bench.csv`, `bench.json`, and
//! `bench.png` (drawn by [`super::plot`]).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};

use super::plot::plot_rgb;
use super::run::SceneRun;

/// The summary of every scene as Markdown tables.
pub fn markdown(runs: &[SceneRun]) -> String {
    let mut s = String::new();
    for r in runs {
        let _ = writeln!(
            s,
            "### {} ({}x{}; reference: {})\n",
            r.scene, r.width, r.height, r.reference
        );
        let _ = writeln!(
            s,
            "Target RMSE {:.3e} (corrected for the reference's noise); baseline `{}`.\n",
            r.target_rmse, r.baseline
        );
        // With the cost rounds: three more columns.
        let rounds = r
            .runs
            .iter()
            .filter_map(|run| run.cost.as_ref())
            .map(|c| c.rounds.len())
            .max();
        let _ = match rounds {
            None => writeln!(
                s,
                "| configuration | keys | last level | Mrays/s | seconds to target | speed-up |\n|---|---|---|---|---|---|"
            ),
            Some(n) => writeln!(
                s,
                "| configuration | keys | last level | Mrays/s | seconds to target | speed-up | us per sample (median of {n} rounds) | seconds to target at that cost | speed-up at that cost |\n|---|---|---|---|---|---|---|---|---|"
            ),
        };
        for (run, row) in r.runs.iter().zip(&r.summary) {
            let last = run.points.last();
            let level = last.map_or("-".into(), |p| {
                format!(
                    "{} spp, {:.2} s, RMSE {:.3e}",
                    p.spp, p.seconds, p.rmse_corrected
                )
            });
            let mrays = last.map_or("-".into(), |p| {
                format!("{:.2}", p.rays as f64 / p.seconds / 1e6)
            });
            let time = match row.seconds_to_target {
                Some(t) => format!("{t:.3}{}", if row.extrapolated { " (extrap.)" } else { "" }),
                None => "not reached".into(),
            };
            let speedup = row.speedup.map_or("-".into(), |x| format!("{x:.2}x"));
            let costs = match (rounds, &run.cost) {
                (None, _) => String::new(),
                (Some(_), None) => " - | - | - |".into(),
                (Some(_), Some(c)) => format!(
                    " {:.3} | {} | {} |",
                    c.seconds_per_sample * 1e6,
                    row.seconds_to_target_at_cost
                        .map_or("not reached".into(), |t| {
                            format!("{t:.3}{}", if row.extrapolated { " (extrap.)" } else { "" })
                        }),
                    row.speedup_at_cost
                        .map_or("-".into(), |x| format!("{x:.2}x"))
                ),
            };
            let _ = writeln!(
                s,
                "| `{}` | {} | {} | {} | {} | {} |{costs}",
                row.config,
                run.config.describe(),
                level,
                mrays,
                time,
                speedup
            );
        }
        if rounds.is_some() {
            let _ = writeln!(
                s,
                "\nAt that cost: each configuration's seconds per sample taken as the median of its \
                 ratios to the baseline's in the same round, times the baseline's median, and its \
                 levels' samples at it (the errors at each level do not depend on the machine)."
            );
        }
        let _ = writeln!(s);
    }
    s
}

/// One CSV row per (scene, configuration, level).
pub fn csv(runs: &[SceneRun]) -> String {
    let mut s =
        String::from("scene,config,keys,spp,seconds,samples,rays,rmse,rel_mse,rmse_corrected\n");
    for r in runs {
        for run in &r.runs {
            for p in &run.points {
                let _ = writeln!(
                    s,
                    "{},{},\"{}\",{},{:.6},{},{},{:.6e},{:.6e},{:.6e}",
                    r.scene,
                    run.config.name,
                    run.config.describe(),
                    p.spp,
                    p.seconds,
                    p.samples,
                    p.rays,
                    p.rmse,
                    p.rel_mse,
                    p.rmse_corrected
                );
            }
        }
    }
    s
}

/// Writes bench.csv, bench.json, bench.png and summary.md into `dir`.
pub fn write_outputs(runs: &[SceneRun], dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let write = |name: &str, text: &str| -> Result<()> {
        let p = dir.join(name);
        std::fs::write(&p, text).with_context(|| format!("writing {}", p.display()))
    };
    write("bench.csv", &csv(runs))?;
    write("bench.json", &serde_json::to_string_pretty(runs)?)?;
    write("summary.md", &markdown(runs))?;
    let width = 1200;
    let (rgb, height) = plot_rgb(runs, width, 480)?;
    crate::image::png::write_png_rgb8(
        dir.join("bench.png"),
        width as usize,
        height as usize,
        &rgb,
    )?;
    Ok(())
}
