//! Independent A*: every UAV plans alone with the environment's A* (`pgl_env::AstarSearcher`,
//! default options: plain shortest paths) and ignores the others — exactly the paper's prior
//! P_ref. Each path is a shortest path, so its cost is a per-UAV lower bound and the sum is
//! `soc_lb`; the report says how often these paths already collide.

use std::cell::RefCell;
use std::time::Instant;

use pgl_env::{AstarOptions, AstarSearcher};

use crate::conflicts::first_conflicts;
use crate::graph::Cell;
use crate::problem::{soc_makespan, Algo, PlanOutcome, PlanStats, Problem, Status};

thread_local! {
    /// One searcher per thread, kept between instances: its four voxel-sized arrays (1 MB at
    /// 40³) would otherwise be allocated and first touched, page by page, for every instance,
    /// which cost more than the searches themselves (docs/perf/planners.md).
    static SEARCHER: RefCell<Option<AstarSearcher>> = const { RefCell::new(None) };
}

/// Plans every UAV independently. `status` is [`Status::Solved`] (and optimal) when the
/// shortest paths happen not to collide, [`Status::Collides`] otherwise, with
/// `colliding_pairs` counting the pairs that do.
pub fn plan_independent(problem: &Problem) -> PlanOutcome {
    let clock = Instant::now();
    let grid = problem.grid();
    let graph = problem.graph();
    let mut pos_path = Vec::new();
    let mut expanded = 0u64;
    let mut paths: Vec<Vec<Cell>> = Vec::with_capacity(problem.agents());
    SEARCHER.with_borrow_mut(|slot| {
        // A searcher of other dimensions resizes itself on its next search.
        let searcher = slot.get_or_insert_with(|| AstarSearcher::new(grid.dims()));
        for a in 0..problem.agents() {
            let (s, t) = (graph.pos(problem.start(a)), graph.pos(problem.target(a)));
            // `Problem::new` proved every target reachable, so this search succeeds.
            let found = searcher.search(grid, None, s, t, AstarOptions::default(), &mut pos_path);
            debug_assert!(found);
            expanded += searcher.expanded() as u64;
            paths.push(
                pos_path
                    .iter()
                    .map(|&p| graph.cell(p).expect("A* stays on the grid"))
                    .collect(),
            );
        }
    });
    let conflicts = first_conflicts(problem, &paths);
    let (soc, makespan) = soc_makespan(&paths);
    let solved = conflicts.is_empty();
    let soc_lb = problem.soc_lb();
    debug_assert_eq!(soc, soc_lb, "A* paths are shortest paths");
    PlanOutcome {
        paths: Some(problem.to_positions(&paths)),
        stats: PlanStats {
            algo: Algo::Astar,
            status: if solved {
                Status::Solved
            } else {
                Status::Collides
            },
            optimal: solved,
            soc: Some(soc),
            soc_lb,
            lower_bound: soc_lb,
            makespan: Some(makespan),
            comp_time: clock.elapsed().as_secs_f64(),
            low_level_expanded: expanded,
            high_level_generated: 0,
            colliding_pairs: conflicts.len(),
        },
    }
}
