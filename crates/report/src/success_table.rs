//! The success-rate table of a study: for every success rate of every (algorithm, grid) —
//! steady and max success of the learning curve (Table 3) and the final greedy success on the
//! evaluation suite — mean ± std over seeds, the interquartile mean and the stratified
//! bootstrap 95% interval of the IQM ([`crate::rliable`]); one row per grid, and one over all
//! grids (stratified by grid) for an algorithm run on several.

use std::collections::BTreeMap;

use crate::rliable::{BootstrapSpec, SeedStats, TaskScores};
use crate::tables::{display_name, paper_order};

/// Which success rate a score is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SuccessMetric {
    /// Mean success over the last evaluations of the curve.
    Steady,
    /// Highest success of the curve.
    Max,
    /// Greedy success of the trajectories in the run directory (learners: the best
    /// checkpoint; planners: the plan) on the whole suite.
    Final,
}

impl SuccessMetric {
    fn label(self) -> &'static str {
        match self {
            SuccessMetric::Steady => "steady success",
            SuccessMetric::Max => "max success",
            SuccessMetric::Final => "final greedy success",
        }
    }

    fn key(self) -> &'static str {
        match self {
            SuccessMetric::Steady => "steady_success",
            SuccessMetric::Max => "max_success",
            SuccessMetric::Final => "final_success",
        }
    }
}

/// One run's score.
#[derive(Clone, Debug, PartialEq)]
pub struct Score {
    /// Algorithm key.
    pub algo: String,
    /// Grid side.
    pub grid: Option<usize>,
    /// Which rate.
    pub metric: SuccessMetric,
    /// The rate, a fraction in [0, 1].
    pub value: f64,
}

/// One row of the table.
#[derive(Clone, Debug, PartialEq)]
pub struct SuccessRow {
    /// Algorithm key.
    pub algo: String,
    /// `Some(n)`: grid n³; `None`: every grid, stratified.
    pub grid: Option<usize>,
    /// Which rate.
    pub metric: SuccessMetric,
    /// Runs counted.
    pub runs: usize,
    /// The statistics.
    pub stats: SeedStats,
}

/// Rows in paper order (algorithm, then grid with the all-grid row last, then metric).
pub fn success_rows(scores: &[Score], spec: &BootstrapSpec) -> Vec<SuccessRow> {
    type Key = ((usize, String), SuccessMetric);
    let mut by: BTreeMap<Key, (String, BTreeMap<Option<usize>, TaskScores>)> = BTreeMap::new();
    for s in scores.iter().filter(|s| s.value.is_finite()) {
        by.entry((paper_order(&s.algo), s.metric))
            .or_insert_with(|| (s.algo.clone(), BTreeMap::new()))
            .1
            .entry(s.grid)
            .or_default()
            .push(s.value);
    }
    let mut rows = Vec::new();
    for ((_, metric), (algo, tasks)) in by {
        for (grid, runs) in &tasks {
            rows.push(SuccessRow {
                algo: algo.clone(),
                grid: *grid,
                metric,
                runs: runs.len(),
                stats: SeedStats::of(std::slice::from_ref(runs), spec),
            });
        }
        if tasks.len() > 1 {
            let all: Vec<TaskScores> = tasks.values().cloned().collect();
            rows.push(SuccessRow {
                algo,
                grid: None,
                metric,
                runs: all.iter().map(Vec::len).sum(),
                stats: SeedStats::of(&all, spec),
            });
        }
    }
    // Group the rows of one algorithm by grid: steady, max, final under each grid.
    rows.sort_by_key(|r| {
        (
            paper_order(&r.algo),
            r.grid.map_or(usize::MAX, |g| g),
            r.metric,
        )
    });
    rows
}

fn grid_label(g: Option<usize>) -> String {
    g.map_or_else(|| "all (stratified)".into(), |n| format!("{n}³"))
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{:.2}", 100.0 * x)
    } else {
        "—".into()
    }
}

/// The table as Markdown (percentages) with its definitions.
pub fn success_markdown(rows: &[SuccessRow], spec: &BootstrapSpec) -> String {
    let mut s = String::from(
        "### Success rates over seeds (rliable)\n\n| Algorithm | Grid | Rate | Runs | Mean ± std (%) | IQM (%) | 95% CI of the IQM (%) |\n|---|---:|---|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | [{}, {}] |\n",
            display_name(&r.algo),
            grid_label(r.grid),
            r.metric.label(),
            r.runs,
            r.stats.mean_std.cell(0.01, 2),
            pct(r.stats.iqm),
            pct(r.stats.ci.0),
            pct(r.stats.ci.1)
        ));
    }
    s.push_str(&format!(
        "\nIQM = interquartile mean (scipy's trim_mean with 25% cut at each end over the runs \
         pooled; with 3 seeds nothing is cut and it equals the mean). CI = stratified \
         bootstrap percentile interval of the IQM: {} replicates resampling the seeds within \
         each grid (ChaCha8, seed {}), {:.0}% coverage. Final greedy success counts a missing \
         episode as a failure. Definitions in docs/REPORT.md.\n",
        spec.reps,
        spec.seed,
        100.0 * spec.size
    ));
    s
}

/// The table as CSV (fractions, full precision).
pub fn success_csv(rows: &[SuccessRow]) -> String {
    let mut s = String::from("algo,grid,rate,runs,mean,std,iqm,ci_low,ci_high\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{}\n",
            r.algo,
            r.grid.map_or("all".into(), |g| g.to_string()),
            r.metric.key(),
            r.runs,
            r.stats.mean_std.mean,
            r.stats.mean_std.std,
            r.stats.iqm,
            r.stats.ci.0,
            r.stats.ci.1
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn score(algo: &str, grid: usize, metric: SuccessMetric, value: f64) -> Score {
        Score {
            algo: algo.into(),
            grid: Some(grid),
            metric,
            value,
        }
    }

    #[test]
    fn rows_per_grid_and_over_grids_with_hand_values() {
        use SuccessMetric::*;
        let spec = BootstrapSpec {
            reps: 2_000,
            ..Default::default()
        };
        let scores = vec![
            score("cbs", 20, Final, 1.0),
            score("pgl-qmix", 20, Final, 0.9),
            score("pgl-qmix", 20, Final, 0.7),
            score("pgl-qmix", 30, Final, 0.8),
            score("pgl-qmix", 20, Steady, 0.5),
        ];
        let rows = success_rows(&scores, &spec);
        let keys: Vec<(String, Option<usize>, SuccessMetric, usize)> = rows
            .iter()
            .map(|r| (r.algo.clone(), r.grid, r.metric, r.runs))
            .collect();
        assert_eq!(
            keys,
            [
                ("pgl-qmix".into(), Some(20), Steady, 1),
                ("pgl-qmix".into(), Some(20), Final, 2),
                ("pgl-qmix".into(), Some(30), Final, 1),
                ("pgl-qmix".into(), None, Final, 3),
                ("cbs".into(), Some(20), Final, 1),
            ]
        );
        // 20³: mean of 0.9 and 0.7 = 0.8, std √0.02 = 0.1414; all grids: (0.9+0.7+0.8)/3.
        assert!((rows[1].stats.mean_std.mean - 0.8).abs() < 1e-12);
        assert!((rows[1].stats.mean_std.std - 0.02f64.sqrt()).abs() < 1e-12);
        assert!((rows[3].stats.iqm - 0.8).abs() < 1e-12);
        // All grids, stratified: 30³'s one run is in every replicate, so the IQM of a
        // replicate is (a + b + 0.8)/3 with a, b drawn from {0.9, 0.7}: 2.2/3 (p 1/4), 2.4/3
        // (1/2) or 2.6/3 (1/4), so the 2.5% and 97.5% quantiles are the extremes.
        let (lo, hi) = rows[3].stats.ci;
        assert!(
            (lo - 2.2 / 3.0).abs() < 1e-9 && (hi - 2.6 / 3.0).abs() < 1e-9,
            "{lo} {hi}"
        );
        let md = success_markdown(&rows, &spec);
        assert!(
            md.contains("| PGL-QMIX | 20³ | final greedy success | 2 | 80.00 ± 14.14 | 80.00 |"),
            "{md}"
        );
        assert!(
            md.contains(
                "| CBS | 20³ | final greedy success | 1 | 100.00 | 100.00 | [100.00, 100.00] |"
            ),
            "{md}"
        );
        assert!(md.contains("| PGL-QMIX | all (stratified) |"), "{md}");
        let csv = success_csv(&rows);
        let all: Vec<&str> = csv.lines().nth(4).unwrap().split(',').collect();
        assert_eq!(all[..4], ["pgl-qmix", "all", "final_success", "3"], "{csv}");
        assert!(
            (all[4].parse::<f64>().unwrap() - 0.8).abs() < 1e-12,
            "{csv}"
        );
    }
}
