//! Trajectory sets → the paper's Table 4 (obstacle distances, inter-UAV distance, average and
//! maximum path length), for raw voxel routes and for their B-spline smoothing, plus a
//! per-episode CSV. Per-episode quantities are defined in [`crate::paths`]; a table cell is the
//! mean ± sample std over the episodes used, pooled over every trajectory file that carries
//! the same algorithm label (several seeds of one algorithm make one row).
//!
//! Episodes used: the successful ones by default (a failed episode's routes stop at a
//! collision or the step limit, so their length means something else); `include_failed` keeps
//! all of them, each route cut before its first off-grid position (an out-of-bounds collision).

use std::collections::BTreeMap;

use pgl_env::Grid;
use serde::Serialize;

use crate::episodes::TrajectorySet;
use crate::error::{ReportError, Result};
use crate::paths::{episode_path_metrics, EpisodePathMetrics, PathOptions, PathSummary};
use crate::stats::MeanStd;
use crate::tables::{display_name, paper_order, Cell, Column, Table};

/// The measured episodes of one trajectory set.
#[derive(Clone, Debug, Serialize)]
pub struct MeasuredSet {
    /// Algorithm key of the file.
    pub label: String,
    /// The trajectory file's name, when known (a column of `episodes.csv`).
    pub file: Option<String>,
    /// Instances the file is counted over (its episodes by default; the pipeline sets the
    /// suite's counted instances, so that a missing episode is a failure).
    pub total: usize,
    /// Successful episodes in the file.
    pub successes: usize,
    /// `(scenario index, success, metrics)` of the episodes used.
    pub episodes: Vec<(usize, bool, EpisodePathMetrics)>,
}

/// Measures the episodes of `set` on their suite maps (`maps[index]`).
pub fn measure_set(
    set: &TrajectorySet,
    maps: &[Grid],
    opts: &PathOptions,
    include_failed: bool,
) -> Result<MeasuredSet> {
    set.check_against(maps)?;
    let mut episodes = Vec::new();
    for e in set.episodes.iter().filter(|e| e.success || include_failed) {
        let grid = &maps[e.index];
        let routes = e.routes_on_map(grid.dims());
        let m = episode_path_metrics(grid, &routes, opts).ok_or_else(|| {
            ReportError::Mismatch(format!(
                "{}: episode {} has no UAV or an empty route",
                set.label, e.index
            ))
        })?;
        // (a route whose start is already off the map is empty and reported above)
        episodes.push((e.index, e.success, m));
    }
    Ok(MeasuredSet {
        label: set.label.clone(),
        file: None,
        total: set.episodes.len(),
        successes: set.episodes.iter().filter(|e| e.success).count(),
        episodes,
    })
}

/// Which version of the routes a table shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RouteKind {
    /// Voxel centres, step by step.
    Raw,
    /// The clamped cubic B-spline through them.
    Smoothed,
}

/// Table 4, one row per algorithm label (rows in the paper's order).
pub fn table4(sets: &[MeasuredSet], kind: RouteKind) -> Table {
    let mut by_label: BTreeMap<(usize, String), Vec<&MeasuredSet>> = BTreeMap::new();
    for s in sets {
        by_label.entry(paper_order(&s.label)).or_default().push(s);
    }
    let cols = vec![
        Column::text("Algorithm", "algo"),
        Column::text("Files", "files"),
        Column::text("Episodes used", "episodes"),
        Column::new("Success (%)", "success", 0.01, 2),
        Column::new("Min Obst distance", "min_obstacle_dist", 1.0, 2),
        Column::new("Avg Obst distance", "avg_obstacle_dist", 1.0, 2),
        Column::new("Inter-UAV Min Distance", "inter_uav_min_dist", 1.0, 2),
        Column::new(
            "Inter-UAV Mean Closest Distance",
            "inter_uav_mean_closest_dist",
            1.0,
            2,
        ),
        Column::new("Avg Path Length", "avg_path_len", 1.0, 2),
        Column::new("Max Path Length", "max_path_len", 1.0, 2),
    ];
    let what = match kind {
        RouteKind::Raw => "raw voxel routes",
        RouteKind::Smoothed => "cubic B-spline smoothed routes",
    };
    let mut t = Table::new(&format!("Path quality, {what} (Table 4)"), cols);
    for group in by_label.values() {
        let eps: Vec<&PathSummary> = group
            .iter()
            .flat_map(|s| &s.episodes)
            .map(|(_, _, m)| match kind {
                RouteKind::Raw => &m.raw,
                RouteKind::Smoothed => &m.smoothed,
            })
            .collect();
        let total: usize = group.iter().map(|s| s.total).sum();
        let succ: usize = group.iter().map(|s| s.successes).sum();
        let stat = |f: &dyn Fn(&PathSummary) -> Option<f64>| {
            Cell::Stat(MeanStd::of_options(eps.iter().map(|e| f(e))))
        };
        t.rows.push(vec![
            Cell::Text(display_name(&group[0].label)),
            Cell::Count(group.len()),
            Cell::Count(eps.len()),
            Cell::Stat(MeanStd::of_values([succ as f64 / total.max(1) as f64])),
            stat(&|e| Some(e.min_obstacle_dist)),
            stat(&|e| Some(e.avg_obstacle_dist)),
            stat(&|e| e.inter_uav_min_dist),
            stat(&|e| e.inter_uav_mean_closest_dist),
            stat(&|e| Some(e.avg_path_len)),
            stat(&|e| Some(e.max_path_len)),
        ]);
    }
    t.notes = vec![
        "Per episode: min / sample-mean Euclidean distance to the nearest obstacle voxel centre \
         (grid boundary counts as obstacle), time-aligned minimum distance between two UAVs and \
         its time average (mean closest-pair distance), mean and max over UAVs of the flight length; cells are mean ± std over the episodes \
         used (successful ones unless --all-episodes), in voxels."
            .into(),
    ];
    t
}

/// One line per (set, episode) with raw and smoothed metrics, for re-analysis.
pub fn episodes_table(sets: &[MeasuredSet]) -> Table {
    let mut cols = vec![
        Column::text("Algorithm", "algo"),
        Column::text("File", "file"),
        Column::text("Episode", "episode"),
        Column::text("Success", "success"),
        Column::text("Sum of arrival steps", "soc"),
    ];
    for prefix in ["raw", "smooth"] {
        for (title, key) in [
            ("min obst", "min_obstacle_dist"),
            ("avg obst", "avg_obstacle_dist"),
            ("inter-UAV min", "inter_uav_min_dist"),
            ("inter-UAV mean closest", "inter_uav_mean_closest_dist"),
            ("avg length", "avg_path_len"),
            ("max length", "max_path_len"),
        ] {
            cols.push(Column::new(
                &format!("{prefix} {title}"),
                &format!("{prefix}_{key}"),
                1.0,
                3,
            ));
        }
    }
    let mut t = Table::new("Episodes", cols);
    for s in sets {
        for (index, success, m) in &s.episodes {
            let mut row = vec![
                Cell::Text(s.label.clone()),
                Cell::Text(s.file.clone().unwrap_or_default()),
                Cell::Count(*index),
                Cell::Text(success.to_string()),
                Cell::Count(m.sum_of_arrival_steps),
            ];
            for p in [&m.raw, &m.smoothed] {
                for v in [
                    Some(p.min_obstacle_dist),
                    Some(p.avg_obstacle_dist),
                    p.inter_uav_min_dist,
                    p.inter_uav_mean_closest_dist,
                    Some(p.avg_path_len),
                    Some(p.max_path_len),
                ] {
                    row.push(Cell::Stat(MeanStd::of_options([v])));
                }
            }
            t.rows.push(row);
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episodes::EpisodeRoutes;
    use pgl_env::{Dims, Pos};

    fn straight(y: i32, len: i32) -> Vec<Pos> {
        (0..=len).map(|x| Pos::new(x, y, 1)).collect()
    }

    #[test]
    fn rows_pool_episodes_of_one_label_and_skip_failures() {
        let maps = vec![Grid::empty(Dims::new(8, 8, 3)); 2];
        let set = |label: &str, len: i32| TrajectorySet {
            label: label.into(),
            episodes: vec![
                EpisodeRoutes {
                    index: 0,
                    success: true,
                    routes: vec![straight(1, len), straight(4, len)],
                },
                EpisodeRoutes {
                    index: 1,
                    success: false,
                    routes: vec![straight(1, 1), straight(4, 1)],
                },
            ],
        };
        let opts = PathOptions::default();
        let a = measure_set(&set("qmix", 4), &maps, &opts, false).unwrap();
        let b = measure_set(&set("qmix", 6), &maps, &opts, false).unwrap();
        assert_eq!((a.total, a.successes, a.episodes.len()), (2, 1, 1));
        let md = table4(&[a.clone(), b], RouteKind::Smoothed).to_markdown();
        // Lengths 4 and 6 → 5 ± 1.41; the UAVs stay 3 apart; clearance min 1 (the start
        // x = 0 is one voxel from the boundary layer x = −1).
        assert!(
            md.contains("| QMIX | 2 | 2 | 50.00 | 1.00 ± 0.00 |"),
            "{md}"
        );
        assert!(
            md.contains("| 3.00 ± 0.00 | 5.00 ± 1.41 | 5.00 ± 1.41 |"),
            "{md}"
        );
        let all = measure_set(&set("qmix", 4), &maps, &opts, true).unwrap();
        assert_eq!(episodes_table(&[all]).rows.len(), 2);
    }

    #[test]
    fn routes_off_the_map_are_a_mismatch() {
        let maps = vec![Grid::empty(Dims::cube(3))];
        let bad = TrajectorySet {
            label: "x".into(),
            episodes: vec![EpisodeRoutes {
                index: 0,
                success: true,
                routes: vec![vec![Pos::new(0, 0, 0), Pos::new(3, 0, 0)]],
            }],
        };
        assert!(matches!(
            measure_set(&bad, &maps, &PathOptions::default(), false),
            Err(ReportError::Mismatch(_))
        ));
        // The same route in a failed episode is an out-of-bounds collision: measured up to
        // the grid's edge with --all-episodes.
        let mut failed = bad.clone();
        failed.episodes[0].success = false;
        let m = measure_set(&failed, &maps, &PathOptions::default(), true).unwrap();
        assert_eq!(m.episodes[0].2.per_uav[0].raw_length, 0.0);
        assert!(measure_set(&failed, &maps, &PathOptions::default(), false)
            .unwrap()
            .episodes
            .is_empty());
        let missing = TrajectorySet {
            label: "x".into(),
            episodes: vec![EpisodeRoutes {
                index: 4,
                success: true,
                routes: vec![vec![Pos::new(0, 0, 0)]],
            }],
        };
        assert!(measure_set(&missing, &maps, &PathOptions::default(), false).is_err());
    }
}
