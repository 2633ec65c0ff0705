//! Rule replay: what the raw paths of one episode say, with no regard to what the producer
//! claims. [`check_paths_shape`] finds malformed paths (one per UAV, none empty, from the
//! UAV's start, every step one of the seven actions, no position off the grid that a move
//! from inside does not explain, a finished UAV stays, at most `max_steps` steps);
//! [`episode_metrics`] recomputes outcome and metrics under the environment's collision rules
//! (`pgl_env::check_paths`).
//!
//! Metrics follow the environment exactly: positions are extended with the last one up to
//! the episode length `T` (a finished UAV stays), the obstacle distance is the distance field
//! (boundary counted as obstacle) at every UAV's voxel for `t = 0..=T`, the inter-UAV distance
//! is the Euclidean distance of every pair at every `t`, and flight distance is the number of
//! voxels moved (the Manhattan length of each step, so a malformed jump is not counted as one
//! move). A UAV's cost (arrival time) is the first `t` at which it is at its target.

use pgl_env::{check_paths, EpisodeTrajectory, Instance, Outcome, Pos};
use serde::{Deserialize, Serialize};

use super::violation::{CollisionEvent, Violation};
use super::ValidateConfig;

/// Metrics of one episode, recomputed from its paths.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Index of the instance in the suite.
    pub instance: usize,
    /// Recomputed outcome (`unsolved` when the producer gave up without paths).
    pub outcome: Outcome,
    /// Episode length `T` (longest path minus one).
    pub steps: usize,
    /// Voxels moved per UAV (flight distance).
    pub path_lengths: Vec<f64>,
    /// First time each UAV is at its target (its cost), `None` when it never is.
    pub arrivals: Vec<Option<usize>>,
    /// Sum of arrival times, when every UAV arrived.
    pub soc: Option<usize>,
    /// Latest arrival time, when every UAV arrived.
    pub makespan: Option<usize>,
    /// Number of collisions under the environment's rules.
    pub collisions: usize,
    /// The collisions, located (kind, step, UAVs, voxel).
    pub collision_events: Vec<CollisionEvent>,
    /// Smallest obstacle distance over UAVs and time (`None` without positions).
    pub min_obstacle_dist: Option<f64>,
    /// Smallest distance between two UAVs over time (`None` with fewer than two UAVs).
    pub min_uav_dist: Option<f64>,
}

/// Recomputes the metrics of `paths` on `inst` (no checks beyond collisions, which use the
/// environment's rules with safety distance `d_min`).
pub fn episode_metrics(
    inst: &Instance,
    instance: usize,
    paths: &[Vec<Pos>],
    d_min: f32,
) -> EpisodeMetrics {
    let n = paths.len();
    let live = paths.iter().all(|p| !p.is_empty()) && n > 0;
    let steps = paths
        .iter()
        .map(|p| p.len())
        .max()
        .unwrap_or(1)
        .saturating_sub(1);
    let at = |p: &[Pos], t: usize| p[t.min(p.len() - 1)];
    let path_lengths: Vec<f64> = paths
        .iter()
        .map(|p| p.windows(2).map(|w| w[0].manhattan(w[1]) as f64).sum())
        .collect();
    let targets = &inst.scenario.targets;
    let arrivals: Vec<Option<usize>> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| targets.get(i).and_then(|&g| p.iter().position(|&q| q == g)))
        .collect();
    let all_arrived = live && arrivals.iter().all(Option::is_some);
    let soc = all_arrived.then(|| arrivals.iter().flatten().sum());
    let makespan = all_arrived.then(|| arrivals.iter().flatten().copied().max().unwrap_or(0));
    let collisions = if live {
        check_paths(&inst.grid, paths, d_min)
    } else {
        Vec::new()
    };
    let (mut min_o, mut min_u) = (f64::INFINITY, f64::INFINITY);
    if live {
        let dims = inst.grid.dims();
        for t in 0..=steps {
            for i in 0..n {
                let p = at(&paths[i], t);
                // Off-grid positions are collisions already; the field has no value there.
                if dims.contains(p) {
                    min_o = min_o.min(inst.distance.get(p) as f64);
                }
                for q in &paths[i + 1..] {
                    min_u = min_u.min(p.dist(at(q, t)) as f64);
                }
            }
        }
    }
    let outcome = if !live {
        Outcome::Unsolved
    } else if !collisions.is_empty() {
        Outcome::Collision
    } else if paths
        .iter()
        .zip(targets)
        .all(|(p, &g)| p.last() == Some(&g))
    {
        Outcome::Success
    } else {
        Outcome::Timeout
    };
    EpisodeMetrics {
        instance,
        outcome,
        steps,
        path_lengths,
        arrivals,
        soc,
        makespan,
        collisions: collisions.len(),
        collision_events: collisions
            .iter()
            .map(|c| CollisionEvent::new(c, paths))
            .collect(),
        min_obstacle_dist: min_o.is_finite().then_some(min_o),
        min_uav_dist: min_u.is_finite().then_some(min_u),
    }
}

/// Checks the shape of `ep`'s paths on `inst` (see the module doc), appending violations to
/// `out`. Returns the paths when they can be replayed (one non-empty path per UAV).
pub fn check_paths_shape(
    inst: &Instance,
    ep: &EpisodeTrajectory,
    cfg: &ValidateConfig,
    out: &mut Vec<Violation>,
) -> Option<Vec<Vec<Pos>>> {
    let instance = ep.instance;
    let paths = ep.pos_paths();
    let n = inst.n_uavs();
    if paths.len() != n {
        out.push(Violation::UavCount {
            instance,
            expected: n,
            got: paths.len(),
        });
        return None;
    }
    let dims = inst.grid.dims();
    let mut well_formed = true;
    for (uav, p) in paths.iter().enumerate() {
        let Some(&first) = p.first() else {
            out.push(Violation::EmptyPath { instance, uav });
            well_formed = false;
            continue;
        };
        let start = inst.scenario.starts[uav];
        if first != start {
            out.push(Violation::WrongStart {
                instance,
                uav,
                expected: start.to_array(),
                got: first.to_array(),
            });
        }
        for t in 1..p.len() {
            let (from, to) = (p[t - 1], p[t]);
            let voxels = from.manhattan(to);
            // A single move off the grid is an out-of-grid collision (the rules name it).
            let leaves_by_one_move = dims.contains(from) && voxels == 1;
            if !dims.contains(to) && !leaves_by_one_move {
                out.push(Violation::OffGrid {
                    instance,
                    uav,
                    t,
                    pos: to.to_array(),
                    dims: format!("the {}x{}x{} grid", dims.nx, dims.ny, dims.nz),
                });
            } else if voxels > 1 {
                out.push(Violation::IllegalMove {
                    instance,
                    uav,
                    t,
                    from: from.to_array(),
                    to: to.to_array(),
                    voxels,
                });
            }
        }
        let target = inst.scenario.targets[uav];
        if let Some(a) = p.iter().position(|&q| q == target) {
            if let Some(t) = p[a..].iter().position(|&q| q != target) {
                out.push(Violation::LeftTarget {
                    instance,
                    uav,
                    t: a + t,
                });
            }
        }
    }
    if !well_formed {
        return None;
    }
    let steps = paths.iter().map(Vec::len).max().unwrap_or(1) - 1;
    if steps > cfg.max_steps {
        out.push(Violation::StepLimit {
            instance,
            steps,
            limit: cfg.max_steps,
        });
    }
    Some(paths)
}
