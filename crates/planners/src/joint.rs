//! Brute-force joint-state search: A* over the configurations of all UAVs at once, the
//! reference that certifies CBS's optimality on tiny maps (4³–5³, 2–3 UAVs) in the tests.
//!
//! A state is every UAV's voxel; a UAV on its target is finished and stays (the environment's
//! rule). Each step every unfinished UAV moves or stays, and the joint move must be legal
//! under the environment's own `check_transition` (checked on growing prefixes of the UAVs, so
//! illegal partial moves are pruned early). A step costs the number of UAVs still unfinished
//! before it, so a path's cost is the sum of arrival times — the CBS objective. The heuristic
//! is the sum of the unfinished UAVs' exact goal distances (admissible, consistent). No time is
//! kept in the state: nothing in the joint problem depends on it. Exponential in the number of
//! UAVs; `max_states` bounds it.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use pgl_env::{check_transition, Pos};

use crate::graph::Cell;
use crate::hash::FastMap;
use crate::problem::{Problem, D_MIN};

/// Result of the joint search.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum JointResult {
    /// Optimal paths (per UAV, `t = 0..=arrival`) and their sum of costs.
    Optimal {
        /// Per UAV, its cells at `t = 0..=arrival`.
        paths: Vec<Vec<Cell>>,
        /// Their sum of costs.
        soc: u64,
    },
    /// No collision-free solution exists.
    Infeasible,
    /// More than `max_states` states were stored.
    TooLarge,
}

/// Optimal sum-of-costs paths by joint-state A*.
pub fn joint_optimal(problem: &Problem, max_states: usize) -> JointResult {
    let n = problem.agents();
    let graph = problem.graph();
    let goals: Vec<Cell> = (0..n).map(|a| problem.target(a)).collect();
    let h = |s: &[Cell]| -> u64 { (0..n).map(|a| problem.h(a).get(s[a]) as u64).sum() };
    let start: Vec<Cell> = (0..n).map(|a| problem.start(a)).collect();

    // Arena of states: (state, parent, g).
    let mut states: Vec<(Vec<Cell>, usize, u64)> = vec![(start.clone(), usize::MAX, 0)];
    let mut best: FastMap<Vec<Cell>, usize> = FastMap::default();
    best.insert(start.clone(), 0);
    let mut open = BinaryHeap::new();
    open.push(Reverse((h(&start), Reverse(0u64), 0usize)));
    let mut prev_pos: Vec<Pos> = Vec::with_capacity(n);
    let mut next: Vec<Cell> = vec![0; n];
    let mut collisions = Vec::new();

    while let Some(Reverse((_, Reverse(g), id))) = open.pop() {
        if states[id].2 != g {
            continue; // stale
        }
        let state = states[id].0.clone();
        if state == goals {
            return JointResult::Optimal {
                paths: extract(&states, id, &goals),
                soc: g,
            };
        }
        let unfinished = (0..n).filter(|&a| state[a] != goals[a]).count() as u64;
        prev_pos.clear();
        prev_pos.extend(state.iter().map(|&c| graph.pos(c)));
        // Depth-first enumeration of joint moves, pruned by the rules on each prefix.
        let options: Vec<Vec<Cell>> = (0..n)
            .map(|a| {
                if state[a] == goals[a] {
                    vec![state[a]]
                } else {
                    graph.neighbours(state[a]).chain([state[a]]).collect()
                }
            })
            .collect();
        let mut choice = vec![0usize; n];
        let mut k = 0usize;
        let mut next_pos: Vec<Pos> = vec![Pos::default(); n];
        loop {
            if choice[k] == options[k].len() {
                if k == 0 {
                    break;
                }
                choice[k] = 0;
                k -= 1;
                choice[k] += 1;
                continue;
            }
            next[k] = options[k][choice[k]];
            next_pos[k] = graph.pos(next[k]);
            collisions.clear();
            check_transition(
                problem.grid(),
                &prev_pos[..=k],
                &next_pos[..=k],
                D_MIN,
                1,
                &mut collisions,
            );
            if !collisions.is_empty() {
                choice[k] += 1;
                continue;
            }
            if k + 1 < n {
                k += 1;
                continue;
            }
            // A complete legal joint move.
            let g2 = g + unfinished;
            let improves = best.get(&next).is_none_or(|&o| g2 < states[o].2);
            if improves {
                if states.len() >= max_states {
                    return JointResult::TooLarge;
                }
                let nid = states.len();
                states.push((next.clone(), id, g2));
                best.insert(next.clone(), nid);
                open.push(Reverse((g2 + h(&next), Reverse(g2), nid)));
            }
            choice[k] += 1;
        }
    }
    JointResult::Infeasible
}

/// Per-UAV paths from the start to `id`, each cut at its arrival.
fn extract(states: &[(Vec<Cell>, usize, u64)], mut id: usize, goals: &[Cell]) -> Vec<Vec<Cell>> {
    let mut seq = Vec::new();
    while id != usize::MAX {
        seq.push(&states[id].0);
        id = states[id].1;
    }
    seq.reverse();
    (0..goals.len())
        .map(|a| {
            let arrive = seq
                .iter()
                .position(|s| s[a] == goals[a])
                .unwrap_or(seq.len() - 1);
            seq[..=arrive].iter().map(|s| s[a]).collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::{Dims, Grid};

    #[test]
    fn corridor_with_middle_bay_needs_waiting() {
        // 5-long corridor, bay at x = 2, two UAVs head-on: one ducks into the bay.
        let mut g = Grid::empty(Dims::new(5, 2, 1));
        for x in [0, 1, 3, 4] {
            g.set_blocked(Pos::new(x, 1, 0), true);
        }
        let pr = Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(4, 0, 0)],
            &[Pos::new(4, 0, 0), Pos::new(0, 0, 0)],
            50,
        )
        .unwrap();
        match joint_optimal(&pr, 100_000) {
            // UAV 0 waits once, UAV 1 ducks in and out (+2): 5 + 6.
            JointResult::Optimal { soc, paths } => {
                assert_eq!(soc, 11);
                assert_eq!(paths.iter().map(|p| p.len() as u64 - 1).sum::<u64>(), 11);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn head_on_in_a_plain_corridor_is_infeasible() {
        let g = Grid::empty(Dims::new(3, 1, 1));
        let pr = Problem::new(
            &g,
            &[Pos::new(0, 0, 0), Pos::new(2, 0, 0)],
            &[Pos::new(2, 0, 0), Pos::new(0, 0, 0)],
            50,
        )
        .unwrap();
        assert_eq!(joint_optimal(&pr, 10_000), JointResult::Infeasible);
    }
}
