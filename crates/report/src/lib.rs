//! `pgl-report`: the last stage of the data flow (world → env → rollout → replay → learner →
//! evaluation → **report**). It turns what the other crates export — a run's `metrics.csv` and
//! `summary.json`, trajectory files from the learners' evaluation and from the classical
//! planners, and the suite they were run on — into the paper's numbers: the curve metrics of
//! Tables 2 and 3, the path and safety metrics of Table 4 on cubic-B-spline-smoothed routes,
//! the optimality gap against CBS, Markdown/CSV tables and hand-written SVG plots.
//!
//! Everything is re-derivable from the exported files alone; every formula is stated in the
//! module that computes it and in docs/REPORT.md.
//!
//! Modules in data-flow order:
//! - curves: [`metrics_csv`] (read `metrics.csv` by header) → [`curve`] (AUC, steady values,
//!   convergence and first-80% steps) → [`runs`] (run directories, seeds grouped into the rows
//!   of Tables 2 and 3);
//! - paths: [`traj`] (suite and trajectory files of `pgl-env`) → [`episodes`] → [`bspline`]
//!   (smoothing) and [`clearance`] (exact obstacle distance) → [`paths`] (one episode) →
//!   [`path_table`] (Table 4), [`gap`] (optimality gap against CBS) and [`failures`] (failed
//!   episodes by their first violation);
//! - output: [`stats`] (mean ± std), [`tables`] (Markdown/CSV), [`svg`] and [`plots`]
//!   (SVG figures), [`png`] (the same figures and an isometric still as PNG, with plotters), [`io`] (atomic writes), and [`pipeline`], the two jobs end to end that the
//!   `pglqmix report` command calls;
//! - studies: [`rliable`] (IQM, stratified bootstrap intervals) → [`success_table`] and
//!   [`study`], the report of a whole folder of runs (`pglqmix report RUNS_DIR`).

#![warn(missing_docs)]

pub mod bspline;
pub mod clearance;
pub mod curve;
pub mod episodes;
pub mod error;
pub mod failures;
pub mod gap;
pub mod io;
pub mod metrics_csv;
pub mod path_table;
pub mod paths;
pub mod pipeline;
pub mod plots;
pub mod png;
pub mod rliable;
pub mod runs;
pub mod stats;
pub mod study;
pub mod success_table;
pub mod svg;
pub mod tables;
pub mod traj;

pub use curve::{curve_metrics, CurveMetrics, CurveSpec};
pub use episodes::{EpisodeRoutes, TrajectorySet};
pub use error::{ReportError, Result};
pub use metrics_csv::{Curve, MetricsTable};
pub use paths::{episode_path_metrics, EpisodePathMetrics, PathOptions};
pub use pipeline::{curves_report, paths_report, PathsRequest, ReportOutput};
pub use stats::MeanStd;
