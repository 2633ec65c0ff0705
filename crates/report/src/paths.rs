//! Path and safety metrics of one episode's routes (the paper's Table 4), on the raw voxel
//! routes and on their cubic-B-spline smoothing ([`crate::bspline`]), with exact clearances
//! ([`crate::clearance`]). Input: the map and, per UAV, its position at every step (the
//! trajectory files of the learners' evaluation and of the classical planners).
//!
//! Per episode, over all UAVs `i` and their samples (raw: the voxel at each step `0..=T_i`;
//! smoothed: the curve at `t = k/q`):
//! - **path length** `L_i`: raw = `Σ_t ‖p_i(t+1) − p_i(t)‖` (moves; waits cost nothing),
//!   smoothed = length of the sampled curve; **avg** = `mean_i L_i`, **max** = `max_i L_i`;
//! - **min obstacle distance** = `min_{i,s} clear(s)`, **avg obstacle distance** =
//!   `mean_{i,s} clear(s)` (sample-weighted);
//! - **inter-UAV min distance** = `min_t min_{i<j} ‖p_i(t) − p_j(t)‖`, time-aligned, a
//!   finished UAV holding its last position (it stays at its target), and its time average
//!   `mean_t min_{i<j} ‖p_i(t) − p_j(t)‖` (an extra column: the paper's definition is unclear).
//!
//! `T_i` is the route's last step before trailing repeats of its final position (the arrival
//! step of a finished UAV).

use pgl_env::{Grid, Pos};
use serde::{Deserialize, Serialize};

use crate::bspline::{dist, polyline_length, trim_trailing_repeats, SmoothedPath};
use crate::clearance::Obstacles;

/// Sampling and obstacle conventions of the path metrics.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathOptions {
    /// Curve samples per time step (default 8; lengths change by < 0.1% beyond it on 20³).
    pub samples_per_step: usize,
    /// Whether the outside of the grid counts as obstacle (default true, as the environment's
    /// distance field and collision rules do).
    pub boundary_is_obstacle: bool,
}

impl Default for PathOptions {
    fn default() -> Self {
        Self {
            samples_per_step: 8,
            boundary_is_obstacle: true,
        }
    }
}

/// One UAV's route metrics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RouteMetrics {
    /// `T_i`: steps until the route stops changing (arrival step of a finished UAV).
    pub arrival_step: usize,
    /// Flight distance of the voxel route (moves).
    pub raw_length: f64,
    /// Length of the sampled B-spline.
    pub smoothed_length: f64,
    /// Smallest obstacle clearance over the route's voxels.
    pub raw_min_clearance: f64,
    /// Mean obstacle clearance over the route's voxels (one per step).
    pub raw_mean_clearance: f64,
    /// Smallest obstacle clearance over the curve samples.
    pub smoothed_min_clearance: f64,
    /// Mean obstacle clearance over the curve samples.
    pub smoothed_mean_clearance: f64,
}

/// The Table 4 quantities of one episode, for one kind of route (raw or smoothed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PathSummary {
    /// `min_{i,s} clear(s)` over all UAVs' samples.
    pub min_obstacle_dist: f64,
    /// `mean_{i,s} clear(s)`, sample-weighted.
    pub avg_obstacle_dist: f64,
    /// Time-aligned `min_t min_{i<j} ‖p_i(t) − p_j(t)‖`; `None` with fewer than two UAVs.
    pub inter_uav_min_dist: Option<f64>,
    /// `mean_t min_{i<j} ‖p_i(t) − p_j(t)‖`, the closest pair's distance averaged over the
    /// episode (until the last UAV's route ends); `None` with fewer than two UAVs.
    pub inter_uav_mean_closest_dist: Option<f64>,
    /// `mean_i L_i`.
    pub avg_path_len: f64,
    /// `max_i L_i`.
    pub max_path_len: f64,
}

/// Everything measured on one episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodePathMetrics {
    /// One entry per UAV, in UAV order.
    pub per_uav: Vec<RouteMetrics>,
    /// The Table 4 quantities on the voxel routes.
    pub raw: PathSummary,
    /// The Table 4 quantities on the smoothed routes.
    pub smoothed: PathSummary,
    /// `Σ_i L_i` on the raw routes (flight distance of the team).
    pub raw_total_length: f64,
    /// `Σ_i T_i`: the sum of costs in MAPF terms (waits before arrival count).
    pub sum_of_arrival_steps: usize,
}

/// Computes the path metrics of one episode. `routes[i][t]` is UAV `i` at step `t`; routes
/// may differ in length (a shorter one holds its last position). Returns `None` when there is
/// no UAV or an empty route.
pub fn episode_path_metrics(
    grid: &Grid,
    routes: &[Vec<Pos>],
    opts: &PathOptions,
) -> Option<EpisodePathMetrics> {
    if routes.is_empty() || routes.iter().any(Vec::is_empty) {
        return None;
    }
    let obstacles = Obstacles {
        grid,
        boundary: opts.boundary_is_obstacle,
    };
    let q = opts.samples_per_step.max(1);
    let raw: Vec<Vec<[f64; 3]>> = routes
        .iter()
        .map(|r| {
            r.iter()
                .map(|p| [p.x as f64, p.y as f64, p.z as f64])
                .collect()
        })
        .collect();
    let smooth: Vec<SmoothedPath> = raw
        .iter()
        .map(|r| SmoothedPath::from_route(r, q))
        .collect::<Option<_>>()?;

    let mut per_uav = Vec::with_capacity(routes.len());
    let (mut raw_clear, mut smooth_clear) = (Stats::default(), Stats::default());
    for (r, s) in raw.iter().zip(&smooth) {
        let trimmed = trim_trailing_repeats(r);
        let rc = Stats::over(trimmed.iter().map(|&p| obstacles.clearance(p)));
        let sc = Stats::over(s.points.iter().map(|&p| obstacles.clearance(p)));
        raw_clear.merge(&rc);
        smooth_clear.merge(&sc);
        per_uav.push(RouteMetrics {
            arrival_step: trimmed.len() - 1,
            raw_length: polyline_length(trimmed),
            smoothed_length: s.length(),
            raw_min_clearance: rc.min,
            raw_mean_clearance: rc.mean(),
            smoothed_min_clearance: sc.min,
            smoothed_mean_clearance: sc.mean(),
        });
    }

    let horizon = routes.iter().map(Vec::len).max().unwrap_or(1) - 1;
    let raw_inter = closest_pair_over_time(routes.len(), horizon, |i, t| {
        raw[i][t.min(raw[i].len() - 1)]
    });
    let smooth_inter = closest_pair_over_time(routes.len(), horizon * q, |i, k| {
        smooth[i].at_time(k as f64 / q as f64, q)
    });
    let lengths = |f: fn(&RouteMetrics) -> f64| per_uav.iter().map(f).collect::<Vec<_>>();
    let summary = |lens: Vec<f64>, clear: &Stats, inter: Option<(f64, f64)>| PathSummary {
        min_obstacle_dist: clear.min,
        avg_obstacle_dist: clear.mean(),
        inter_uav_min_dist: inter.map(|p| p.0),
        inter_uav_mean_closest_dist: inter.map(|p| p.1),
        avg_path_len: lens.iter().sum::<f64>() / lens.len() as f64,
        max_path_len: lens.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    };
    let raw_lens = lengths(|m| m.raw_length);
    let raw_total_length = raw_lens.iter().sum();
    Some(EpisodePathMetrics {
        raw: summary(raw_lens, &raw_clear, raw_inter),
        smoothed: summary(lengths(|m| m.smoothed_length), &smooth_clear, smooth_inter),
        raw_total_length,
        sum_of_arrival_steps: per_uav.iter().map(|m| m.arrival_step).sum(),
        per_uav,
    })
}

/// With `c_k = min_{i<j} ‖at(i, k) − at(j, k)‖` the closest pair's distance at sample `k`:
/// `(min_{k ≤ last} c_k, mean_{k ≤ last} c_k)`, or `None` with fewer than two UAVs.
fn closest_pair_over_time(
    n: usize,
    last: usize,
    at: impl Fn(usize, usize) -> [f64; 3],
) -> Option<(f64, f64)> {
    (n >= 2).then(|| {
        let (mut min, mut sum) = (f64::INFINITY, 0.0);
        let mut pos = Vec::with_capacity(n);
        for k in 0..=last {
            pos.clear();
            pos.extend((0..n).map(|i| at(i, k)));
            let mut closest = f64::INFINITY;
            for i in 0..n {
                for j in i + 1..n {
                    closest = closest.min(dist(pos[i], pos[j]));
                }
            }
            min = min.min(closest);
            sum += closest;
        }
        (min, sum / (last + 1) as f64)
    })
}

/// Running minimum and mean of a sample set.
#[derive(Clone, Copy, Debug)]
struct Stats {
    min: f64,
    sum: f64,
    count: usize,
}

impl Default for Stats {
    fn default() -> Self {
        Self {
            min: f64::INFINITY,
            sum: 0.0,
            count: 0,
        }
    }
}

impl Stats {
    fn over(xs: impl Iterator<Item = f64>) -> Self {
        let mut s = Self::default();
        for x in xs {
            s.min = s.min.min(x);
            s.sum += x;
            s.count += 1;
        }
        s
    }

    fn merge(&mut self, o: &Stats) {
        self.min = self.min.min(o.min);
        self.sum += o.sum;
        self.count += o.count;
    }

    fn mean(&self) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            self.sum / self.count as f64
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::Dims;

    fn line(y: i32, z: i32, xs: std::ops::RangeInclusive<i32>) -> Vec<Pos> {
        xs.map(|x| Pos::new(x, y, z)).collect()
    }

    #[test]
    fn two_parallel_straight_routes_on_an_empty_map() {
        // 9×5×5 empty grid, boundary as obstacle; UAV 0 along y = 1, UAV 1 along y = 3, both
        // at z = 2, from x = 1 to x = 7: length 6 raw and smoothed; clearance from the
        // boundary: min over the route of min(x+1, 9−x, y+1, 5−y, z+1, 5−z) = 2 (x = 1, y = 1
        // or y = 3, z = 2); inter-UAV distance 2 at every step.
        let g = Grid::empty(Dims::new(9, 5, 5));
        let routes = vec![line(1, 2, 1..=7), line(3, 2, 1..=7)];
        let m = episode_path_metrics(&g, &routes, &PathOptions::default()).unwrap();
        for s in [m.raw, m.smoothed] {
            assert!((s.avg_path_len - 6.0).abs() < 1e-9);
            assert!((s.max_path_len - 6.0).abs() < 1e-9);
            assert!((s.min_obstacle_dist - 2.0).abs() < 1e-9);
            assert!((s.inter_uav_min_dist.unwrap() - 2.0).abs() < 1e-9);
            assert!((s.inter_uav_mean_closest_dist.unwrap() - 2.0).abs() < 1e-9);
        }
        // Raw clearances per step, x = 1..=7 on y = 1: min(x+1, 9−x, 2) = 2 everywhere.
        assert!((m.raw.avg_obstacle_dist - 2.0).abs() < 1e-12);
        assert_eq!(m.sum_of_arrival_steps, 12);
        assert_eq!(m.raw_total_length, 12.0);
    }

    #[test]
    fn obstacle_distances_by_hand() {
        // 5×1×1 corridor, obstacle at x = 4, no boundary: a UAV going 0→2 sees clearances
        // 4, 3, 2 (raw): min 2, mean 3.
        let mut g = Grid::empty(Dims::new(5, 1, 1));
        g.set_blocked(Pos::new(4, 0, 0), true);
        let opts = PathOptions {
            boundary_is_obstacle: false,
            ..PathOptions::default()
        };
        let m = episode_path_metrics(&g, &[line(0, 0, 0..=2)], &opts).unwrap();
        assert_eq!(m.raw.min_obstacle_dist, 2.0);
        assert_eq!(m.raw.avg_obstacle_dist, 3.0);
        assert_eq!(m.raw.inter_uav_min_dist, None);
        // Smoothed: the route is flown at constant velocity, so the curve is at x = t and the
        // 17 samples t = k/8 on [0, 2] have clearances 4 − t: min 2, mean 4 − 1 = 3.
        assert!((m.smoothed.min_obstacle_dist - 2.0).abs() < 1e-9);
        assert!((m.smoothed.avg_obstacle_dist - 3.0).abs() < 1e-9);
    }

    #[test]
    fn inter_uav_distance_is_time_aligned_and_finished_uavs_hold_their_targets() {
        // UAV 0 stops at (2,0,0) after 2 steps; UAV 1 passes (2,1,0) at step 4.
        let g = Grid::empty(Dims::new(6, 3, 1));
        let a = line(0, 0, 0..=2);
        let b: Vec<Pos> = (0..=5).rev().map(|x| Pos::new(x, 1, 0)).collect();
        let opts = PathOptions {
            boundary_is_obstacle: false,
            ..PathOptions::default()
        };
        let m = episode_path_metrics(&g, &[a, b], &opts).unwrap();
        // Step 3: (2,0,0) vs (2,1,0) → 1 — only if UAV 0 holds its target.
        assert_eq!(m.raw.inter_uav_min_dist, Some(1.0));
        // Closest-pair distances at t = 0..=5: (0,0)-(5,1) √26, (1,0)-(4,1) √10, (2,0)-(3,1)
        // √2, then UAV 0 holds (2,0): (2,1) → 1, (1,1) → √2, (0,1) → √5.
        let want = [26f64, 10.0, 2.0, 1.0, 2.0, 5.0]
            .iter()
            .map(|v| v.sqrt())
            .sum::<f64>()
            / 6.0;
        assert!((m.raw.inter_uav_mean_closest_dist.unwrap() - want).abs() < 1e-12);
        assert_eq!(m.per_uav[0].arrival_step, 2);
        assert_eq!(m.per_uav[1].arrival_step, 5);
        // Without time alignment the geometric minimum over all point pairs would also be 1;
        // check alignment instead: with UAV 1 delayed by waits the distance grows.
        let b_late: Vec<Pos> = std::iter::once(Pos::new(5, 2, 0))
            .chain((3..=5).rev().map(|x| Pos::new(x, 2, 0)))
            .collect();
        let m2 = episode_path_metrics(&g, &[line(0, 0, 0..=2), b_late], &opts).unwrap();
        assert_eq!(m2.raw.inter_uav_min_dist, Some(5f64.sqrt()));
    }

    #[test]
    fn smoothed_inter_uav_distance_is_time_aligned() {
        // Head-on in neighbouring lanes at one voxel per step: they pass at t = 3, where both
        // are at x = 3, one voxel apart; raw and smoothed agree because constant velocity is
        // reproduced in time.
        let g = Grid::empty(Dims::new(7, 2, 1));
        let a = line(0, 0, 0..=6);
        let b: Vec<Pos> = (0..=6).rev().map(|x| Pos::new(x, 1, 0)).collect();
        let opts = PathOptions {
            boundary_is_obstacle: false,
            ..PathOptions::default()
        };
        let m = episode_path_metrics(&g, &[a.clone(), b.clone()], &opts).unwrap();
        assert_eq!(m.raw.inter_uav_min_dist, Some(1.0));
        assert!((m.smoothed.inter_uav_min_dist.unwrap() - 1.0).abs() < 1e-9);
        // UAV 1 first waits 3 steps at x = 6, so x₁(t) = 9 − t after that and they pass at
        // t = 4.5, between steps: the raw routes are √2 apart at t = 4 and t = 5, the smoothed
        // ones (sampled every 1/8 step) come closer, down to about 1 at t = 4.5.
        let late: Vec<Pos> = std::iter::repeat_n(b[0], 3)
            .chain(b.iter().copied())
            .collect();
        let m2 = episode_path_metrics(&g, &[a, late], &opts).unwrap();
        assert_eq!(m2.raw.inter_uav_min_dist, Some(2f64.sqrt()));
        let s = m2.smoothed.inter_uav_min_dist.unwrap();
        assert!((1.0..2f64.sqrt()).contains(&s), "{s}");
    }

    #[test]
    fn empty_input_is_none() {
        let g = Grid::empty(Dims::cube(2));
        assert!(episode_path_metrics(&g, &[], &PathOptions::default()).is_none());
        assert!(episode_path_metrics(&g, &[vec![]], &PathOptions::default()).is_none());
    }
}
