//! Why episodes fail: each failed episode is classified by its first violation under the
//! shared collision rules (`pgl_env::rules`), so that a table says not only how often a planner
//! or policy fails but what cooperation it lacked.
//!
//! | class | the first violation (earliest step; ties: the rules' order) |
//! |---|---|
//! | `swap` | two UAVs exchanged voxels |
//! | `vertex` | two flying UAVs in one voxel (closer than `d_min`) |
//! | `parked` | a UAV flew into the voxel of a UAV already finished on its target |
//! | `obstacle` | a UAV entered an obstacle voxel |
//! | `out_of_grid` | a UAV left the grid |
//! | `timeout` | no violation: some UAV had not arrived when the episode ended |
//! | `unsolved` | no routes (a planner that gave up) |

use pgl_env::rules::{check_paths, CollisionKind};
use pgl_env::{Grid, Pos};

use crate::episodes::TrajectorySet;
use crate::tables::{Cell, Column, Table};

/// The class of a failed episode (see the module table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FailureKind {
    /// Two UAVs exchanged voxels.
    Swap,
    /// Two flying UAVs closer than `d_min` (one voxel).
    Vertex,
    /// A UAV flew into one finished on its target.
    Parked,
    /// A UAV entered an obstacle.
    Obstacle,
    /// A UAV left the grid.
    OutOfGrid,
    /// No violation, but not every UAV arrived.
    Timeout,
    /// No routes.
    Unsolved,
}

impl FailureKind {
    /// Every class, in table order.
    pub const ALL: [FailureKind; 7] = [
        FailureKind::Swap,
        FailureKind::Vertex,
        FailureKind::Parked,
        FailureKind::Obstacle,
        FailureKind::OutOfGrid,
        FailureKind::Timeout,
        FailureKind::Unsolved,
    ];

    /// Column name.
    pub fn name(self) -> &'static str {
        match self {
            FailureKind::Swap => "swap",
            FailureKind::Vertex => "vertex",
            FailureKind::Parked => "parked",
            FailureKind::Obstacle => "obstacle",
            FailureKind::OutOfGrid => "out_of_grid",
            FailureKind::Timeout => "timeout",
            FailureKind::Unsolved => "unsolved",
        }
    }
}

/// The class of a failed episode with `routes` (`routes[i][t]`, a finished UAV's route may end
/// early and then holds its last voxel) on `grid` towards `targets`.
pub fn classify(grid: &Grid, targets: &[Pos], routes: &[Vec<Pos>], d_min: f32) -> FailureKind {
    if routes.iter().all(|r| r.is_empty()) {
        return FailureKind::Unsolved;
    }
    let collisions = check_paths(grid, routes, d_min);
    let Some(first) = collisions.iter().min_by_key(|c| c.t) else {
        return FailureKind::Timeout;
    };
    let at = |i: usize, t: usize| routes[i].get(t).or(routes[i].last()).copied();
    // Finished before step `t`: on its target at t − 1 and at t.
    let parked = |i: usize, t: usize| {
        t > 0
            && targets
                .get(i)
                .is_some_and(|&g| at(i, t - 1) == Some(g) && at(i, t) == Some(g))
    };
    match first.kind {
        CollisionKind::Swap => FailureKind::Swap,
        CollisionKind::SameVoxel => {
            let other = first.other.unwrap_or(first.uav);
            if parked(first.uav, first.t) || parked(other, first.t) {
                FailureKind::Parked
            } else {
                FailureKind::Vertex
            }
        }
        CollisionKind::Obstacle => FailureKind::Obstacle,
        CollisionKind::OutOfBounds => FailureKind::OutOfGrid,
    }
}

/// Failure counts of one trajectory file.
#[derive(Clone, Debug, PartialEq)]
pub struct FailureCounts {
    /// File (or label) the counts belong to.
    pub file: String,
    /// Episodes counted.
    pub episodes: usize,
    /// Failed episodes per class, in [`FailureKind::ALL`] order.
    pub counts: [usize; 7],
}

/// Counts the failed episodes of `set` by class; `maps[k]` and `targets[k]` are instance k's.
pub fn count_failures(
    set: &TrajectorySet,
    file: &str,
    maps: &[Grid],
    targets: &[Vec<Pos>],
    d_min: f32,
) -> FailureCounts {
    let mut counts = [0; 7];
    for e in set.episodes.iter().filter(|e| !e.success) {
        let k = classify(&maps[e.index], &targets[e.index], &e.routes, d_min);
        counts[FailureKind::ALL.iter().position(|&c| c == k).unwrap_or(0)] += 1;
    }
    FailureCounts {
        file: file.to_string(),
        episodes: set.episodes.len(),
        counts,
    }
}

/// The failure table: one row per file, the number of failed episodes of each class.
pub fn failure_table(rows: &[FailureCounts]) -> Table {
    let mut cols = vec![
        Column::text("File", "file"),
        Column::text("Episodes", "episodes"),
        Column::text("Failed", "failed"),
    ];
    cols.extend(
        FailureKind::ALL
            .iter()
            .map(|k| Column::text(k.name(), k.name())),
    );
    let mut t = Table::new("Failures by first violation", cols);
    for r in rows {
        let mut row = vec![
            Cell::Text(r.file.clone()),
            Cell::Count(r.episodes),
            Cell::Count(r.counts.iter().sum()),
        ];
        row.extend(r.counts.iter().map(|&c| Cell::Count(c)));
        t.rows.push(row);
    }
    t.notes = vec![
        "Each failed episode counted once, by its first violation under the shared collision \
         rules: swap (two UAVs exchange voxels), vertex (two flying UAVs in one voxel), parked \
         (a UAV flies into one finished on its target), obstacle, out_of_grid; timeout: no \
         violation, not every UAV arrived; unsolved: a planner gave no routes (docs/REPORT.md)."
            .to_string(),
    ];
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::Dims;

    fn p(x: i32, y: i32, z: i32) -> Pos {
        Pos::new(x, y, z)
    }

    #[test]
    fn each_class_from_its_first_violation() {
        let g = Grid::empty(Dims::cube(5));
        let targets = [p(3, 0, 0), p(0, 0, 0)];
        // UAV 1 moves into the voxel UAV 0 reaches at the same step: vertex.
        let vertex = [vec![p(1, 0, 0), p(2, 0, 0)], vec![p(3, 0, 0), p(2, 0, 0)]];
        assert_eq!(classify(&g, &targets, &vertex, 1.0), FailureKind::Vertex);
        let swap = [vec![p(1, 0, 0), p(2, 0, 0)], vec![p(2, 0, 0), p(1, 0, 0)]];
        assert_eq!(classify(&g, &targets, &swap, 1.0), FailureKind::Swap);
        // UAV 0 sits on its target (3,0,0) from step 1; UAV 1 flies into it at step 3.
        let parked = [
            vec![p(2, 0, 0), p(3, 0, 0)],
            vec![p(3, 2, 0), p(3, 2, 0), p(3, 1, 0), p(3, 0, 0)],
        ];
        let targets_p = [p(3, 0, 0), p(0, 0, 0)];
        assert_eq!(classify(&g, &targets_p, &parked, 1.0), FailureKind::Parked);
        let out = [vec![p(0, 0, 0), p(-1, 0, 0)], vec![p(4, 4, 4)]];
        assert_eq!(classify(&g, &targets, &out, 1.0), FailureKind::OutOfGrid);
        let mut blocked = Grid::empty(Dims::cube(5));
        blocked.set_blocked(p(1, 1, 1), true);
        let hit = [vec![p(1, 1, 0), p(1, 1, 1)], vec![p(4, 4, 4)]];
        assert_eq!(
            classify(&blocked, &targets, &hit, 1.0),
            FailureKind::Obstacle
        );
        let slow = [vec![p(1, 0, 0), p(2, 0, 0)], vec![p(4, 4, 4)]];
        assert_eq!(classify(&g, &targets, &slow, 1.0), FailureKind::Timeout);
        assert_eq!(
            classify(&g, &targets, &[vec![], vec![]], 1.0),
            FailureKind::Unsolved
        );
    }
}
