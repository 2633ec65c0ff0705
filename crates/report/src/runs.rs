//! Run directories → the paper's Tables 2 and 3. A run directory is written by the learner
//! (`crates/learn/src/rundir.rs`): `metrics.csv` (one row per evaluation), `config.toml` (the
//! resolved config), `meta.json` (seed, algo, at creation) and `summary.json` (at the end).
//! Runs are grouped by (grid, algorithm); each group is one table row, mean ± std over its
//! seeds.
//!
//! Identity of a run, first source that has it: `summary.json` (`algo`, `grid`, `seed`), then
//! `config.toml` (same keys, top level), then `meta.json` (`algo`, `seed`), then the directory
//! name as the algorithm. A run still training has no summary yet and is reported as is.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::curve::{curve_metrics, CurveMetrics, CurveSpec};
use crate::error::{ReportError, Result};
use crate::metrics_csv::MetricsTable;
use crate::stats::MeanStd;
use crate::tables::{display_name, paper_order, Cell, Column, Table};

/// One loaded run.
#[derive(Clone, Debug)]
pub struct Run {
    /// The run directory.
    pub dir: PathBuf,
    /// Algorithm key as the learner writes it (e.g. `pgl-qmix`).
    pub algo: String,
    /// Side of the cubic grid, when known.
    pub grid: Option<usize>,
    /// The run's master seed, when known.
    pub seed: Option<u64>,
    /// Its parsed `metrics.csv`.
    pub metrics: MetricsTable,
}

/// Identity fields found so far while reading a run directory.
#[derive(Default)]
struct Identity {
    algo: Option<String>,
    grid: Option<usize>,
    seed: Option<u64>,
}

impl Identity {
    fn fill(&mut self, algo: Option<String>, grid: Option<u64>, seed: Option<u64>) {
        self.algo = self.algo.take().or(algo);
        self.grid = self.grid.or(grid.map(|g| g as usize));
        self.seed = self.seed.or(seed);
    }
}

/// Loads `dir/metrics.csv` and the run's identity. A missing or malformed summary, config or
/// meta file is skipped (the next source is tried); a missing `metrics.csv` is an error.
pub fn load_run(dir: &Path) -> Result<Run> {
    let metrics = MetricsTable::read(&dir.join("metrics.csv"))?;
    let mut id = Identity::default();
    for name in ["summary.json", "meta.json"] {
        if let Ok(text) = std::fs::read_to_string(dir.join(name)) {
            let path = dir.join(name);
            let v: serde_json::Value =
                serde_json::from_str(&text).map_err(|source| ReportError::Json { path, source })?;
            let s = |k: &str| v.get(k).and_then(|x| x.as_str()).map(str::to_string);
            let u = |k: &str| v.get(k).and_then(|x| x.as_u64());
            id.fill(s("algo"), u("grid"), u("seed"));
        }
        if name == "summary.json" {
            // config.toml sits between the summary and the meta file in precedence.
            if let Ok(text) = std::fs::read_to_string(dir.join("config.toml")) {
                if let Ok(v) = text.parse::<toml::Table>() {
                    let s = |k: &str| v.get(k).and_then(|x| x.as_str()).map(str::to_string);
                    let u = |k: &str| {
                        v.get(k)
                            .and_then(|x| x.as_integer())
                            .and_then(|i| u64::try_from(i).ok())
                    };
                    id.fill(s("algo"), u("grid"), u("seed"));
                }
            }
        }
    }
    let fallback = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    Ok(Run {
        dir: dir.to_path_buf(),
        algo: id.algo.unwrap_or(fallback),
        grid: id.grid,
        seed: id.seed,
        metrics,
    })
}

/// One run with its computed metrics.
#[derive(Clone, Debug, Serialize)]
pub struct RunMetrics {
    /// Index of the run in the slice given to [`group_runs`].
    pub index: usize,
    /// The run directory.
    pub dir: PathBuf,
    /// Algorithm key.
    pub algo: String,
    /// Grid side, when known.
    pub grid: Option<usize>,
    /// Seed, when known.
    pub seed: Option<u64>,
    /// Tables 2 and 3 metrics of the run.
    pub metrics: CurveMetrics,
}

/// The runs of one (grid, algorithm) pair.
#[derive(Clone, Debug)]
pub struct RunGroup {
    /// Grid side shared by the runs (`None`: unknown).
    pub grid: Option<usize>,
    /// Algorithm key shared by the runs.
    pub algo: String,
    /// The seeds' runs.
    pub runs: Vec<RunMetrics>,
}

/// Computes every run's metrics and groups them by (grid, algorithm), groups ordered by grid
/// then the paper's row order.
pub fn group_runs(runs: &[Run], spec: &CurveSpec) -> Result<Vec<RunGroup>> {
    if runs.is_empty() {
        return Err(ReportError::Empty("no run directories given".into()));
    }
    let mut groups: BTreeMap<(Option<usize>, (usize, String)), RunGroup> = BTreeMap::new();
    for (index, run) in runs.iter().enumerate() {
        let metrics = curve_metrics(&run.metrics, spec).map_err(|e| match e {
            // Say which run a curve error belongs to.
            ReportError::TooShort { .. } | ReportError::NonMonotoneSteps { .. } => {
                ReportError::Mismatch(format!("{}: {e}", run.dir.display()))
            }
            e => e,
        })?;
        let key = (run.grid, paper_order(&run.algo));
        groups
            .entry(key)
            .or_insert_with(|| RunGroup {
                grid: run.grid,
                algo: run.algo.clone(),
                runs: Vec::new(),
            })
            .runs
            .push(RunMetrics {
                index,
                dir: run.dir.clone(),
                algo: run.algo.clone(),
                grid: run.grid,
                seed: run.seed,
                metrics,
            });
    }
    Ok(groups.into_values().collect())
}

fn grid_label(g: Option<usize>) -> String {
    g.map_or_else(|| "?".to_string(), |n| format!("{n}³"))
}

fn stat(group: &RunGroup, f: impl Fn(&CurveMetrics) -> Option<f64>) -> Cell {
    Cell::Stat(MeanStd::of_options(
        group.runs.iter().map(|r| f(&r.metrics)),
    ))
}

fn head(group: &RunGroup) -> Vec<Cell> {
    vec![
        Cell::Text(display_name(&group.algo)),
        Cell::Text(grid_label(group.grid)),
        Cell::Count(group.runs.len()),
    ]
}

fn head_columns() -> Vec<Column> {
    vec![
        Column::text("Algorithm", "algo"),
        Column::text("Grid", "grid"),
        Column::text("Seeds", "seeds"),
    ]
}

/// Table 2: AUC (×10⁴), steady average reward, convergence step (×10⁴).
pub fn table2(groups: &[RunGroup], spec: &CurveSpec) -> Table {
    let mut cols = head_columns();
    cols.extend([
        Column::new("AUC (×10⁴)", "auc", 1e4, 3),
        Column::new("Steady Average Reward", "steady_return", 1.0, 2),
        Column::new("Convergence Step (×10⁴)", "convergence_step", 1e4, 2),
    ]);
    let mut t = Table::new("Convergence performance (Table 2)", cols);
    for g in groups {
        let mut row = head(g);
        row.push(stat(g, |m| Some(m.auc)));
        row.push(stat(g, |m| Some(m.steady_return)));
        row.push(stat(g, |m| m.convergence_step));
        t.rows.push(row);
    }
    t.notes = vec![
        format!(
            "AUC = Σ_k (R_k + R_{{k−1}})/2 · (s_k − s_{{k−1}})/u over the evaluations (R: mean \
             greedy return, s: env steps, u = {} env step(s)), shown ÷ 10⁴.",
            spec.auc_step_unit
        ),
        format!(
            "Steady = mean of the last {:.0}% of evaluations. Convergence step = first \
             evaluation after which the centred moving average (±{} evaluations) stays within \
             {:.0}% of the curve's rise of the steady value; — = not converged, (k/n) = k of \
             n seeds converged.",
            spec.steady_fraction * 100.0,
            spec.smoothing_half_width,
            spec.convergence_tolerance * 100.0
        ),
        "Mean ± sample std over seeds; definitions in docs/REPORT.md.".into(),
    ];
    // The AUC grows with the horizon: say so when the seeds of a row stop at different steps.
    for g in groups {
        let last = g.runs.iter().map(|r| r.metrics.last_step);
        let (lo, hi) = last.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), s| {
            (a.min(s), b.max(s))
        });
        if hi > lo {
            t.notes.push(format!(
                "Warning: the {} runs of {} ({}) end between {lo} and {hi} env steps; their AUCs \
                 cover different horizons (use --max-step {lo}).",
                g.runs.len(),
                display_name(&g.algo),
                grid_label(g.grid)
            ));
        }
    }
    t
}

/// Table 3: first X% success step (×10⁴), steady success rate (%), max success rate (%).
pub fn table3(groups: &[RunGroup], spec: &CurveSpec) -> Table {
    let pct = (spec.success_threshold * 100.0).round();
    let mut cols = head_columns();
    cols.extend([
        Column::new(
            &format!("First {pct}% Success Step (×10⁴)"),
            "first_success_step",
            1e4,
            2,
        ),
        Column::new("Steady Success Rate (%)", "steady_success", 0.01, 2),
        Column::new("Max Success Rate (%)", "max_success", 0.01, 1),
    ]);
    let mut t = Table::new("Success rate performance (Table 3)", cols);
    for g in groups {
        let mut row = head(g);
        row.push(stat(g, |m| m.first_success_step));
        row.push(stat(g, |m| Some(m.steady_success)));
        row.push(stat(g, |m| Some(m.max_success)));
        t.rows.push(row);
    }
    t.notes = vec![
        format!(
            "First {pct}% step = first evaluation with success rate ≥ {pct}% (raw curve); — = \
             never reached. Steady = mean over the last {:.0}% of evaluations. Success rates \
             are fractions in the CSV, percentages here.",
            spec.steady_fraction * 100.0
        ),
        "Mean ± sample std over seeds; definitions in docs/REPORT.md.".into(),
    ];
    t
}

/// One line per run with every curve metric (CSV keys as in Tables 2 and 3).
pub fn runs_table(groups: &[RunGroup]) -> Table {
    let cols = vec![
        Column::text("Run", "dir"),
        Column::text("Algorithm", "algo"),
        Column::text("Grid", "grid"),
        Column::text("Seed", "seed"),
        Column::text("Evaluations", "evaluations"),
        Column::new("Last step", "last_step", 1.0, 0),
        Column::new("AUC (×10⁴)", "auc", 1e4, 3),
        Column::new("Steady reward", "steady_return", 1.0, 2),
        Column::new("Convergence (×10⁴)", "convergence_step", 1e4, 2),
        Column::new("First success (×10⁴)", "first_success_step", 1e4, 2),
        Column::new("Steady success (%)", "steady_success", 0.01, 2),
        Column::new("Max success (%)", "max_success", 0.01, 1),
    ];
    let mut t = Table::new("Runs", cols);
    for r in groups.iter().flat_map(|g| &g.runs) {
        let one = |v: Option<f64>| Cell::Stat(MeanStd::of_options([v]));
        let m = &r.metrics;
        t.rows.push(vec![
            Cell::Text(r.dir.display().to_string()),
            Cell::Text(r.algo.clone()),
            Cell::Text(r.grid.map_or_else(String::new, |g| g.to_string())),
            Cell::Text(r.seed.map_or_else(String::new, |s| s.to_string())),
            Cell::Count(m.evaluations),
            one(Some(m.last_step)),
            one(Some(m.auc)),
            one(Some(m.steady_return)),
            one(m.convergence_step),
            one(m.first_success_step),
            one(Some(m.steady_success)),
            one(Some(m.max_success)),
        ]);
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    fn write_run(root: &Path, name: &str, files: &[(&str, &str)]) -> PathBuf {
        let d = root.join(name);
        fs::create_dir_all(&d).unwrap();
        for (f, text) in files {
            fs::write(d.join(f), text).unwrap();
        }
        d
    }

    const CSV: &str = "env_steps,eval_return_mean,eval_success_rate\n200,0,0\n400,10,0.9\n";

    #[test]
    fn identity_comes_from_summary_then_config_then_meta_then_name() {
        let root = tempfile::tempdir().unwrap();
        let a = write_run(
            root.path(),
            "a",
            &[
                ("metrics.csv", CSV),
                ("summary.json", r#"{"algo":"qmix","grid":30,"seed":2}"#),
                ("config.toml", "algo = \"vdn\"\ngrid = 20\nseed = 9\n"),
            ],
        );
        let r = load_run(&a).unwrap();
        assert_eq!(
            (r.algo.as_str(), r.grid, r.seed),
            ("qmix", Some(30), Some(2))
        );
        let b = write_run(
            root.path(),
            "b",
            &[
                ("metrics.csv", CSV),
                ("config.toml", "algo = \"vdn\"\ngrid = 20\n"),
                ("meta.json", r#"{"algo":"qmix","seed":5}"#),
            ],
        );
        let r = load_run(&b).unwrap();
        assert_eq!(
            (r.algo.as_str(), r.grid, r.seed),
            ("vdn", Some(20), Some(5))
        );
        let c = write_run(root.path(), "my-run", &[("metrics.csv", CSV)]);
        assert_eq!(load_run(&c).unwrap().algo, "my-run");
        let missing = root.path().join("nothing");
        assert!(matches!(load_run(&missing), Err(ReportError::Io { .. })));
    }

    #[test]
    fn seeds_of_one_algorithm_form_one_row_in_paper_order() {
        let root = tempfile::tempdir().unwrap();
        let mk = |name: &str, algo: &str, last: f64| {
            let csv =
                format!("env_steps,eval_return_mean,eval_success_rate\n200,0,0\n400,{last},1\n");
            let d = write_run(
                root.path(),
                name,
                &[
                    ("metrics.csv", csv.as_str()),
                    ("summary.json", &format!(r#"{{"algo":"{algo}","grid":20}}"#)),
                ],
            );
            load_run(&d).unwrap()
        };
        let runs = vec![
            mk("v", "vdn", 4.0),
            mk("p1", "pgl-qmix", 10.0),
            mk("p2", "pgl-qmix", 20.0),
        ];
        let spec = CurveSpec::default();
        let groups = group_runs(&runs, &spec).unwrap();
        assert_eq!(groups.len(), 2);
        assert_eq!(groups[0].algo, "pgl-qmix");
        // AUCs: (0+10)/2·200 = 1000 and 2000 → mean 1500, std 707.1.
        let md = table2(&groups, &spec).to_markdown();
        assert!(
            md.contains("| PGL-QMIX | 20³ | 2 | 0.150 ± 0.071 | 15.00 ± 7.07 |"),
            "{md}"
        );
        let md3 = table3(&groups, &spec).to_markdown();
        assert!(
            md3.contains("| VDN | 20³ | 1 | 0.04 | 100.00 | 100.0 |"),
            "{md3}"
        );
        assert_eq!(runs_table(&groups).rows.len(), 3);
    }

    #[test]
    fn runs_of_different_length_are_flagged() {
        let root = tempfile::tempdir().unwrap();
        let summary = r#"{"algo":"qmix","grid":20}"#;
        let long = "env_steps,eval_return_mean,eval_success_rate\n200,0,0\n400,1,0\n600,1,0\n";
        let a = write_run(
            root.path(),
            "a",
            &[("metrics.csv", CSV), ("summary.json", summary)],
        );
        let b = write_run(
            root.path(),
            "b",
            &[("metrics.csv", long), ("summary.json", summary)],
        );
        let runs = [load_run(&a).unwrap(), load_run(&b).unwrap()];
        let spec = CurveSpec::default();
        let md = table2(&group_runs(&runs, &spec).unwrap(), &spec).to_markdown();
        assert!(md.contains("end between 400 and 600 env steps"), "{md}");
    }

    #[test]
    fn a_too_short_run_names_its_directory() {
        let root = tempfile::tempdir().unwrap();
        let d = write_run(
            root.path(),
            "short",
            &[(
                "metrics.csv",
                "env_steps,eval_return_mean,eval_success_rate\n200,1,0\n",
            )],
        );
        let e = group_runs(&[load_run(&d).unwrap()], &CurveSpec::default()).unwrap_err();
        assert!(e.to_string().contains("short"), "{e}");
        assert!(matches!(
            group_runs(&[], &CurveSpec::default()),
            Err(ReportError::Empty(_))
        ));
    }
}
