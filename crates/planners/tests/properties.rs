//! Property tests of the planners on tiny random voxel worlds (4³–5³, 2–3 UAVs, random
//! clutter): CBS is conflict-free under the environment's rules, optimal (equal to the
//! brute-force joint-state search), never worse than prioritised planning, and its switches
//! (conflict prioritisation, bypass) change speed but not the optimum.

use pgl_env::{check_paths, invalid_moves, Dims, Grid, Pos};
use pgl_planners::joint::{joint_optimal, JointResult};
use pgl_planners::{
    plan_cbs, plan_independent, plan_prioritized, CbsConfig, PlanError, PlanOutcome, PpConfig,
    Problem, Status, D_MIN,
};
use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random tiny world and scenario; `None` when the draw is not a valid problem (a target
/// walled off, say). With `swap` the UAVs' targets are each other's starts (a rotation), which
/// forces them to interact; otherwise starts and targets are 2n distinct random voxels.
fn tiny_problem(
    side: usize,
    n: usize,
    density: f64,
    swap: bool,
    seed: u64,
) -> Option<(Grid, Problem)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let dims = Dims::cube(side);
    let blocked: Vec<bool> = (0..dims.len()).map(|_| rng.gen_bool(density)).collect();
    let grid = Grid::from_blocked(dims, blocked).unwrap();
    let free: Vec<usize> = (0..dims.len())
        .filter(|&i| !grid.is_blocked_index(i))
        .collect();
    if free.len() < 2 * n {
        return None;
    }
    // 2n distinct free voxels: starts and targets never coincide.
    let mut picks: Vec<usize> = Vec::new();
    while picks.len() < 2 * n {
        let c = free[rng.gen_range(0..free.len())];
        if !picks.contains(&c) {
            picks.push(c);
        }
    }
    let starts: Vec<Pos> = picks[..n].iter().map(|&i| dims.pos(i)).collect();
    let targets: Vec<Pos> = if swap {
        (0..n).map(|a| starts[(a + 1) % n]).collect()
    } else {
        picks[n..].iter().map(|&i| dims.pos(i)).collect()
    };
    match Problem::new(&grid, &starts, &targets, 60) {
        Ok(p) => Some((grid, p)),
        Err(PlanError::Unreachable { .. }) => None,
        Err(e) => panic!("unexpected problem error {e}"),
    }
}

/// Paths start at the starts, end at the targets, move by single axis steps, and are
/// collision-free under the environment's rules.
fn assert_valid(grid: &Grid, pr: &Problem, out: &PlanOutcome) {
    let paths = out.paths.as_ref().expect("solved outcomes carry paths");
    for (a, p) in paths.iter().enumerate() {
        assert_eq!(pr.graph().cell(p[0]), Some(pr.start(a)));
        assert_eq!(pr.graph().cell(*p.last().unwrap()), Some(pr.target(a)));
        // A UAV that reaches its target stays: the target appears only at the end.
        assert!(p[..p.len() - 1]
            .iter()
            .all(|&q| pr.graph().cell(q) != Some(pr.target(a))));
    }
    assert!(invalid_moves(paths).is_empty());
    assert_eq!(check_paths(grid, paths, D_MIN), vec![]);
    let soc: u64 = paths.iter().map(|p| p.len() as u64 - 1).sum();
    assert_eq!(out.stats.soc, Some(soc));
    assert_eq!(
        out.stats.makespan,
        paths.iter().map(|p| p.len() as u64 - 1).max()
    );
    assert!(soc >= out.stats.soc_lb);
}

/// A node budget that keeps the rare infeasible draw (which CBS can only refute by exhausting
/// its tree) from dominating the test time.
fn budget() -> CbsConfig {
    CbsConfig {
        max_nodes: 20_000,
        ..CbsConfig::default()
    }
}

proptest! {
    // A fixed seed: CI sees the same 512 worlds every run (the repository's reproducibility
    // rule); change it locally to explore others.
    #![proptest_config(ProptestConfig {
        cases: 512,
        rng_seed: RngSeed::Fixed(20_251_215),
        ..ProptestConfig::default()
    })]

    #[test]
    fn cbs_is_optimal_conflict_free_and_beats_pp(
        side in 4usize..=5,
        n in 2usize..=3,
        density in 0.0f64..0.3,
        swap in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let Some((grid, pr)) = tiny_problem(side, n, density, swap, seed) else {
            return Ok(());
        };
        let cbs = plan_cbs(&pr, &budget());
        let joint = joint_optimal(&pr, 400_000);
        match (&joint, cbs.stats.status) {
            (JointResult::Optimal { soc, .. }, Status::Solved) => {
                assert_valid(&grid, &pr, &cbs);
                prop_assert!(cbs.stats.optimal);
                prop_assert_eq!(cbs.stats.soc, Some(*soc));
                prop_assert_eq!(cbs.stats.lower_bound, *soc);
            }
            // No solution at all: CBS cannot prove that quickly in general (its tree only closes
            // at the step limit), so it either closes every branch or runs out of budget.
            (JointResult::Infeasible, Status::Failed | Status::BudgetExhausted) => {}
            (JointResult::TooLarge, _) => {}
            (j, s) => prop_assert!(false, "joint {:?} but CBS {:?}", j, s),
        }
        let pp = plan_prioritized(&pr, &PpConfig::default());
        if pp.stats.status == Status::Solved {
            assert_valid(&grid, &pr, &pp);
            prop_assert_eq!(cbs.stats.status, Status::Solved);
            prop_assert!(cbs.stats.soc.unwrap() <= pp.stats.soc.unwrap());
        }
        // Independent A* is the lower bound, and is optimal exactly when it does not collide.
        let ind = plan_independent(&pr);
        prop_assert_eq!(ind.stats.soc, Some(pr.soc_lb()));
        if ind.stats.status == Status::Solved {
            prop_assert_eq!(cbs.stats.soc, Some(pr.soc_lb()));
        }
    }

    #[test]
    fn cbs_improvements_keep_the_optimum(
        side in 4usize..=5,
        n in 2usize..=3,
        density in 0.0f64..0.3,
        swap in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let Some((grid, pr)) = tiny_problem(side, n, density, swap, seed) else {
            return Ok(());
        };
        let full = plan_cbs(&pr, &budget());
        let plain = plan_cbs(&pr, &CbsConfig {
            prioritize_conflicts: false,
            bypass: false,
            ..budget()
        });
        if full.stats.status == Status::Solved && plain.stats.status == Status::Solved {
            assert_valid(&grid, &pr, &plain);
            prop_assert_eq!(full.stats.soc, plain.stats.soc);
        }
        // A run that stops early proves a bound the other's optimum respects.
        for (a, b) in [(&full, &plain), (&plain, &full)] {
            if let (Status::BudgetExhausted, Some(soc)) = (a.stats.status, b.stats.soc) {
                prop_assert!(a.stats.lower_bound <= soc);
            }
        }
    }
}

/// The random worlds above are not trivially conflict-free: on fixed seeds, a good share of
/// the rotated-target draws has an optimum strictly above the independent lower bound, and
/// CBS matches the joint search on every one of them.
#[test]
fn fixed_draws_exercise_real_conflicts() {
    let (mut compared, mut with_gap) = (0, 0);
    for seed in 0..300u64 {
        let Some((grid, pr)) = tiny_problem(4, 3, 0.3, true, seed) else {
            continue;
        };
        let JointResult::Optimal { soc, .. } = joint_optimal(&pr, 400_000) else {
            continue;
        };
        let cbs = plan_cbs(&pr, &budget());
        assert_valid(&grid, &pr, &cbs);
        assert_eq!(cbs.stats.soc, Some(soc), "seed {seed}");
        compared += 1;
        with_gap += (soc > pr.soc_lb()) as usize;
    }
    // 285 and 54 when written (the draws are deterministic, ChaCha8); the bounds are slack
    // so that the test states the property rather than the exact counts.
    assert!(compared >= 250, "only {compared} comparable draws");
    assert!(
        with_gap >= 40,
        "only {with_gap} draws where the UAVs must deviate"
    );
}
