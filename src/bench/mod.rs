//! `verity bench`: error against run time, per estimator configuration.
//!
//! For each scene and each configuration (values for the `[render]` estimator keys) the
//! scene is rendered at doubling sample counts 1, 2, 4, ... (each level renders only the new
//! sample range and merges it into the film: a pixel's samples are indexed, so this equals a
//! fresh render of that many samples). Each level records wall time, samples, rays, and the
//! error against a reference: RMSE, relMSE, and the RMSE corrected for the reference's own
//! noise (the reference's mean Variance is subtracted from the MSE, which is unbiased for
//! independent seeds and independent samples: a rendered reference uses `sampler =
//! "independent"`; a `--reference` file made with Sobol' points overstates its variance, so
//! the corrected RMSE comes out low). Configurations are measured round-robin by level so that a machine's
//! load changes touch all of them alike.
//!
//! | key (`--config NAME:KEY=VALUE,...`) | values |
//! |---|---|
//! | `transmittance` | `auto`, `analytic`, `ray_march`, `ratio_tracking`, `delta_tracking` |
//! | `medium_sampling` | `auto`, `free_flight`, `equiangular`, `mis` |
//! | `line_sampling` | `auto`, `uniform`, `solid_angle` |
//! | `direction_sampling` | `auto`, `bsdf`, `mixture` |
//! | `lit_surface_sampling` | `auto`, `off`, `on` |
//! | `lit_surface_technique` | `auto`, `continuation`, `connection` |
//! | `guiding` | `auto`, `off`, `on` |
//! | `medium_split` | `auto`, `camera`, `none` |
//! | `emitter_equiangular` | `auto`, `on`, `off` |
//! | `equiangular_phase` | `auto`, `on`, `off` |
//! | `equiangular_falloff` | `auto`, `on`, `off` |
//! | `lights_beyond` | `auto`, `on`, `off` |
//! | `collision_sampling` | `auto`, `free_flight`, `mixture` |
//! | `sampler` | `auto`, `independent`, `sobol` |
//! | `march_step` | metres, > 0 |
//!
//! | output (in `-o DIR`) | what |
//! |---|---|
//! | `bench.csv` | one row per (scene, configuration, level) |
//! | `bench.json` | the same with the plans and the summaries |
//! | `bench.png` | log-log plot per scene: seconds against corrected RMSE, a line per configuration |
//! | `summary.md` | per scene: time to reach the target RMSE, speed-up over the baseline |
//! | `rays.md`, `rays.json` | with `--rays`: [`rays`], render rays/s against bare obvhs |
//! | `skips.md`, `skips.json` | with `--skips`: [`skips`], the plan's skips measured |
//!
//! The time to reach a target error is interpolated linearly in log-log between the two
//! levels around the last crossing; beyond the measured range it is extrapolated with the
//! Monte Carlo rate (time ~ error^-2) and marked so.
//!
//! The levels' wall times are taken where they fall in the run: a configuration that
//! reaches the target in few samples does so in its first seconds, one that needs many near
//! the end, and a shared machine's speed can move by a third in between. `--cost-rounds N`
//! adds a measurement that such drift does not skew ([`run::Cost`]): after the levels, N
//! rounds in which every configuration renders about half a second of further samples in
//! turn (every other round in the opposite order). The summary then gives each one's time
//! to the target at its cost per sample, the median of its ratios to the baseline's round by
//! round times the baseline's median: the errors at each level are fixed by the seeds, so
//! only the cost is measured, and it is measured side by side.
//!
//! | file | what |
//! |---|---|
//! | `config.rs` | the configurations: `--config NAME:KEY=VALUE,...` and the default set per scene |
//! | `run.rs` | one scene's curves: the reference, then every configuration level by level |
//! | `summary.rs` | the time each curve takes to reach the target error, and the speed-ups |
//! | `output.rs` | `summary.md`, `bench.csv`, `bench.json` |
//! | `plot.rs` | `bench.png` |
//! | `suite.rs` | the built-in suite, `scenes/bench/` |

mod config;
mod output;
mod plot;
pub mod rays;
mod run;
pub mod skips;
mod suite;
mod summary;

pub use config::{BenchConfig, DEFAULT_BASELINE, default_configs};
pub use output::{csv, markdown, write_outputs};
pub use plot::plot_rgb;
pub use run::{BenchOptions, BenchPoint, ConfigRun, ReferenceSource, SceneRun, run_scene};
pub use suite::{SuiteScene, suite};
pub use summary::{SummaryRow, time_to_error};
