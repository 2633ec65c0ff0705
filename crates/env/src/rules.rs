//! THE collision rules of pgl-qmix, shared by the environment, the classical planners and the
//! trajectory validator (architecture invariant: one set of rules).
//!
//! A joint transition `prev → next` (all UAVs move simultaneously) is a collision when
//! - a UAV leaves the grid ([`CollisionKind::OutOfBounds`]) or enters an obstacle voxel
//!   ([`CollisionKind::Obstacle`]);
//! - two UAVs end closer than `d_min` ([`CollisionKind::SameVoxel`]; with the paper's
//!   `d_min = 1` voxel that means the same voxel);
//! - two UAVs swap voxels ([`CollisionKind::Swap`]): they would pass through each other.
//!
//! A UAV at its target is finished and stays there, still occupying its voxel, so another UAV
//! entering that voxel is a `SameVoxel` collision like any other. Paths shorter than the longest
//! one are extended with their last position for that reason.

use serde::{Deserialize, Serialize};

use crate::grid::{Grid, Pos};

/// What went wrong.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CollisionKind {
    /// The UAV left the grid.
    OutOfBounds,
    /// The UAV is on an obstacle voxel.
    Obstacle,
    /// Two UAVs are closer than `d_min` (same voxel for `d_min = 1`).
    SameVoxel,
    /// Two UAVs exchanged voxels in one step.
    Swap,
}

/// One violation. For pairwise kinds `uav < other`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Collision {
    /// The rule violated.
    pub kind: CollisionKind,
    /// The UAV (the lower index for pairwise kinds).
    pub uav: usize,
    /// The other UAV of a pairwise kind.
    pub other: Option<usize>,
    /// Time index of the positions where the violation is observed (`next` is time `t`).
    pub t: usize,
}

/// Collisions of the single joint configuration `pos` at time `t` (no motion): bounds,
/// obstacles and pairwise distance. Appends to `out`.
pub fn check_positions(grid: &Grid, pos: &[Pos], d_min: f32, t: usize, out: &mut Vec<Collision>) {
    let d2_min = d_min * d_min;
    for (i, &p) in pos.iter().enumerate() {
        if !grid.dims().contains(p) {
            out.push(Collision {
                kind: CollisionKind::OutOfBounds,
                uav: i,
                other: None,
                t,
            });
        } else if !grid.is_free(p) {
            out.push(Collision {
                kind: CollisionKind::Obstacle,
                uav: i,
                other: None,
                t,
            });
        }
    }
    for i in 0..pos.len() {
        for j in i + 1..pos.len() {
            if (pos[i].dist2(pos[j]) as f32) < d2_min || pos[i] == pos[j] {
                out.push(Collision {
                    kind: CollisionKind::SameVoxel,
                    uav: i,
                    other: Some(j),
                    t,
                });
            }
        }
    }
}

/// Collisions of the joint transition `prev` (time `t - 1`) → `next` (time `t`). Appends to
/// `out`; an empty result means the transition is legal. `prev` and `next` have one entry per
/// UAV (extra entries of the longer slice are ignored).
pub fn check_transition(
    grid: &Grid,
    prev: &[Pos],
    next: &[Pos],
    d_min: f32,
    t: usize,
    out: &mut Vec<Collision>,
) {
    let n = prev.len().min(next.len());
    check_positions(grid, &next[..n], d_min, t, out);
    for i in 0..n {
        for j in i + 1..n {
            if prev[i] != prev[j] && next[i] == prev[j] && next[j] == prev[i] {
                out.push(Collision {
                    kind: CollisionKind::Swap,
                    uav: i,
                    other: Some(j),
                    t,
                });
            }
        }
    }
}

/// All collisions along whole paths (`paths[i][t]` = UAV i at time t), including the start
/// configuration at `t = 0`. A path shorter than the longest stays at its last position (a
/// finished UAV keeps occupying its target). Empty paths are ignored.
pub fn check_paths(grid: &Grid, paths: &[Vec<Pos>], d_min: f32) -> Vec<Collision> {
    let live: Vec<&Vec<Pos>> = paths.iter().filter(|p| !p.is_empty()).collect();
    let mut out = Vec::new();
    let horizon = live.iter().map(|p| p.len()).max().unwrap_or(0);
    if horizon == 0 {
        return out;
    }
    let at = |t: usize| -> Vec<Pos> { live.iter().map(|p| p[t.min(p.len() - 1)]).collect() };
    let mut prev = at(0);
    check_positions(grid, &prev, d_min, 0, &mut out);
    for t in 1..horizon {
        let next = at(t);
        check_transition(grid, &prev, &next, d_min, t, &mut out);
        prev = next;
    }
    // Report UAV indices of the caller's `paths`, not of the filtered list.
    let map: Vec<usize> = paths
        .iter()
        .enumerate()
        .filter(|(_, p)| !p.is_empty())
        .map(|(i, _)| i)
        .collect();
    for c in &mut out {
        c.uav = map[c.uav];
        c.other = c.other.map(|o| map[o]);
    }
    out
}

/// Steps that are not one of the seven actions (a jump of more than one axis step):
/// `(uav, t)` for each move `paths[uav][t - 1] → paths[uav][t]` with Manhattan length > 1.
/// Not a collision, but a malformed trajectory; the validator rejects it.
pub fn invalid_moves(paths: &[Vec<Pos>]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (i, p) in paths.iter().enumerate() {
        for t in 1..p.len() {
            if p[t - 1].manhattan(p[t]) > 1 {
                out.push((i, t));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Dims;

    fn grid() -> Grid {
        let mut g = Grid::empty(Dims::cube(5));
        g.set_blocked(Pos::new(2, 2, 2), true);
        g
    }

    fn kinds(v: &[Collision]) -> Vec<CollisionKind> {
        v.iter().map(|c| c.kind).collect()
    }

    #[test]
    fn wall_and_obstacle() {
        let g = grid();
        let mut out = Vec::new();
        check_transition(
            &g,
            &[Pos::new(0, 0, 0)],
            &[Pos::new(-1, 0, 0)],
            1.0,
            3,
            &mut out,
        );
        assert_eq!(
            out,
            vec![Collision {
                kind: CollisionKind::OutOfBounds,
                uav: 0,
                other: None,
                t: 3
            }]
        );
        out.clear();
        check_transition(
            &g,
            &[Pos::new(1, 2, 2)],
            &[Pos::new(2, 2, 2)],
            1.0,
            1,
            &mut out,
        );
        assert_eq!(kinds(&out), vec![CollisionKind::Obstacle]);
    }

    #[test]
    fn same_voxel_and_swap() {
        let g = grid();
        let mut out = Vec::new();
        let (a, b) = (Pos::new(0, 0, 0), Pos::new(1, 0, 0));
        check_transition(&g, &[a, Pos::new(2, 0, 0)], &[b, b], 1.0, 1, &mut out);
        assert_eq!(
            out,
            vec![Collision {
                kind: CollisionKind::SameVoxel,
                uav: 0,
                other: Some(1),
                t: 1
            }]
        );
        out.clear();
        check_transition(&g, &[a, b], &[b, a], 1.0, 1, &mut out);
        assert_eq!(kinds(&out), vec![CollisionKind::Swap]);
        out.clear();
        // Following each other in a line is legal.
        check_transition(&g, &[a, b], &[b, Pos::new(2, 0, 0)], 1.0, 1, &mut out);
        assert!(out.is_empty());
        // A larger d_min turns adjacency into a violation.
        check_transition(
            &g,
            &[a, Pos::new(3, 0, 0)],
            &[b, Pos::new(2, 0, 0)],
            1.5,
            1,
            &mut out,
        );
        assert_eq!(kinds(&out), vec![CollisionKind::SameVoxel]);
    }

    #[test]
    fn finished_uav_stays_in_the_way() {
        let g = grid();
        // UAV 1 finishes at (1,0,0) at t = 0; UAV 0 flies into it at t = 2.
        let paths = vec![
            vec![Pos::new(0, 1, 0), Pos::new(0, 0, 0), Pos::new(1, 0, 0)],
            vec![Pos::new(1, 0, 0)],
        ];
        let c = check_paths(&g, &paths, 1.0);
        assert_eq!(
            c,
            vec![Collision {
                kind: CollisionKind::SameVoxel,
                uav: 0,
                other: Some(1),
                t: 2
            }]
        );
        // Same with an empty path in between: indices refer to the caller's slice.
        let paths = vec![paths[0].clone(), vec![], paths[1].clone()];
        assert_eq!(check_paths(&g, &paths, 1.0)[0].other, Some(2));
    }

    #[test]
    fn start_configuration_is_checked_and_jumps_are_reported() {
        let g = grid();
        let paths = vec![
            vec![Pos::new(2, 2, 2)],
            vec![Pos::new(0, 0, 0), Pos::new(2, 0, 0)],
        ];
        // UAV 0 sits on the obstacle at t = 0 and, extended, at t = 1: reported at both times.
        let c = check_paths(&g, &paths, 1.0);
        assert_eq!(kinds(&c), vec![CollisionKind::Obstacle; 2]);
        assert_eq!((c[0].uav, c[0].t, c[1].t), (0, 0, 1));
        assert_eq!(invalid_moves(&paths), vec![(1, 1)]);
    }
}
