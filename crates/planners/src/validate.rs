//! The trajectory validator: the last stage every planner's and learner's output goes through
//! before a number is reported. It checks a trajectory file against its suite, recomputes each
//! episode's outcome and metrics from the raw paths alone, and compares them with what the
//! producer claimed.
//!
//! Checked, per episode, as [`Violation`]s: the file refers to this suite (size, seed, count,
//! fingerprint); one episode per instance at most; one path per UAV, none empty; every path
//! starts at its UAV's start; every step is one of the seven actions (`pgl_env::invalid_moves`);
//! a UAV that reached its target stays there; at most `max_steps` (200) steps; the claimed
//! outcome equals the recomputed one; the claimed steps, flight distances, minimum obstacle
//! distance and minimum inter-UAV distance match within `tolerance`. Collisions are found by
//! the environment's own rules (`pgl_env::check_paths`); a colliding episode is not a
//! violation when it is reported as `collision` (a learner that crashes is a result, not a
//! corrupt file), and [`ValidateConfig::require_success`] turns every unsuccessful episode
//! into a violation (for planners that claim to solve everything). A claimed `collision` that
//! the positions do not show is accepted and counted as a collision: with
//! `terminate_on_collision = false` the environment cancels colliding moves, leaving no trace,
//! and such a claim can only understate a result.
//!
//! Metrics follow the environment exactly: positions are extended with the last one up to
//! the episode length `T` (a finished UAV stays), the obstacle distance is the distance field
//! (boundary counted as obstacle) at every UAV's voxel for `t = 0..=T`, the inter-UAV distance
//! is the Euclidean distance of every pair at every `t`, and flight distance is the number of
//! moves. A UAV's cost (arrival time) is the first `t` at which it is at its target.

use std::path::Path;

use pgl_env::{
    check_paths, invalid_moves, EnvError, EpisodeTrajectory, Instance, Outcome, Pos, SuiteFile,
    TrajectoryFile,
};
use serde::{Deserialize, Serialize};

use crate::problem::{DEFAULT_MAX_STEPS, D_MIN};

/// Validator settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ValidateConfig {
    /// Longest allowed episode (the environment's step limit, 200).
    pub max_steps: usize,
    /// The collision distance (the paper's `d_min = 1`).
    pub d_min: f32,
    /// Absolute tolerance for claimed real-valued metrics.
    pub tolerance: f64,
    /// Treat every episode that is not a success as a violation.
    pub require_success: bool,
}

impl Default for ValidateConfig {
    fn default() -> Self {
        Self {
            max_steps: DEFAULT_MAX_STEPS as usize,
            d_min: D_MIN,
            tolerance: 1e-4,
            require_success: false,
        }
    }
}

/// One thing wrong with a trajectory file. `instance` is the suite index of the episode,
/// `uav` a UAV index, `t` a time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, thiserror::Error)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// The file was written for another suite.
    #[error("the file refers to suite {claimed}, the suite file is {actual}")]
    SuiteMismatch {
        /// The file's suite reference.
        claimed: String,
        /// The suite file's.
        actual: String,
    },
    /// An instance appears more than once.
    #[error("instance {instance} appears more than once")]
    DuplicateEpisode {
        /// The instance.
        instance: usize,
    },
    /// Not one path per UAV.
    #[error("instance {instance}: {got} paths for {expected} UAVs")]
    UavCount {
        /// The instance.
        instance: usize,
        /// UAVs in the instance.
        expected: usize,
        /// Paths in the episode.
        got: usize,
    },
    /// A UAV without any position.
    #[error("instance {instance}: UAV {uav} has an empty path")]
    EmptyPath {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
    },
    /// A path that does not begin at its UAV's start.
    #[error("instance {instance}: UAV {uav} starts at {got:?}, not at its start {expected:?}")]
    WrongStart {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
        /// The scenario's start.
        expected: Pos,
        /// The path's first position.
        got: Pos,
    },
    /// A step `t - 1 → t` that is not one of the seven actions.
    #[error("instance {instance}: UAV {uav} step {t} is not one of the seven actions")]
    IllegalMove {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
        /// Time of the position after the jump.
        t: usize,
    },
    /// A UAV moves away from its target after reaching it.
    #[error("instance {instance}: UAV {uav} leaves its target at t = {t} after reaching it")]
    LeftTarget {
        /// The instance.
        instance: usize,
        /// The UAV.
        uav: usize,
        /// First time it is elsewhere again.
        t: usize,
    },
    /// More steps than the episode limit.
    #[error("instance {instance}: {steps} steps, more than the limit {limit}")]
    StepLimit {
        /// The instance.
        instance: usize,
        /// The episode's steps.
        steps: usize,
        /// The limit.
        limit: usize,
    },
    /// The claimed outcome is not what the paths give.
    #[error("instance {instance}: claimed outcome {claimed:?}, the paths give {actual:?}")]
    OutcomeMismatch {
        /// The instance.
        instance: usize,
        /// What the file says.
        claimed: Outcome,
        /// What the validator recomputes.
        actual: Outcome,
    },
    /// Not a success although success is required.
    #[error("instance {instance}: outcome {actual:?} where success is required")]
    NotSolved {
        /// The instance.
        instance: usize,
        /// The recomputed outcome.
        actual: Outcome,
    },
    /// A claimed metric differs from the recomputed one by more than the tolerance.
    #[error("instance {instance}: claimed {metric} = {claimed}, recomputed {actual}")]
    MetricMismatch {
        /// The instance.
        instance: usize,
        /// Which metric (`steps`, `path_lengths[i]`, `min_obstacle_dist`, `min_uav_dist`).
        metric: String,
        /// What the file says.
        claimed: f64,
        /// What the validator recomputes.
        actual: f64,
    },
}

/// Errors of the validator's file-level entry point.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// A file could not be read, parsed or decoded (wrong format, version, fingerprint, …).
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The files were read but the trajectories break the rules; the full report is attached.
    #[error("{} violation(s); first: {}", .0.violations.len(), .0.violations[0])]
    Violations(Box<Report>),
}

/// Metrics of one episode, recomputed from its paths.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMetrics {
    /// Index of the instance in the suite.
    pub instance: usize,
    /// Recomputed outcome (`unsolved` when the producer gave up without paths).
    pub outcome: Outcome,
    /// Episode length `T` (longest path minus one).
    pub steps: usize,
    /// Moves per UAV (flight distance in voxels).
    pub path_lengths: Vec<f64>,
    /// First time each UAV is at its target (its cost), `None` when it never is.
    pub arrivals: Vec<Option<usize>>,
    /// Sum of arrival times, when every UAV arrived.
    pub soc: Option<usize>,
    /// Latest arrival time, when every UAV arrived.
    pub makespan: Option<usize>,
    /// Collisions under the environment's rules.
    pub collisions: usize,
    /// Smallest obstacle distance over UAVs and time (`None` without positions).
    pub min_obstacle_dist: Option<f64>,
    /// Smallest distance between two UAVs over time (`None` with fewer than two UAVs).
    pub min_uav_dist: Option<f64>,
}

/// Aggregates over the episodes of a file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Episodes checked.
    pub episodes: usize,
    /// Episodes with recomputed outcome `success`.
    pub successes: usize,
    /// … `collision`.
    pub collisions: usize,
    /// … `timeout`.
    pub timeouts: usize,
    /// … `unsolved` (no paths).
    pub unsolved: usize,
    /// `successes / episodes`.
    pub success_rate: f64,
    /// Mean and maximum flight distance per UAV over successful episodes.
    pub mean_path_length: Option<f64>,
    /// See `mean_path_length`.
    pub max_path_length: Option<f64>,
    /// Mean sum of costs and makespan over successful episodes.
    pub mean_soc: Option<f64>,
    /// See `mean_soc`.
    pub mean_makespan: Option<f64>,
    /// Over successful episodes: the smallest and the mean per-episode minimum distance to
    /// an obstacle, and the same for the inter-UAV distance.
    pub min_obstacle_dist: Option<f64>,
    /// See `min_obstacle_dist`.
    pub mean_min_obstacle_dist: Option<f64>,
    /// See `min_obstacle_dist`.
    pub min_uav_dist: Option<f64>,
    /// See `min_obstacle_dist`.
    pub mean_min_uav_dist: Option<f64>,
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let o = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
        writeln!(f, "episodes              {}", self.episodes)?;
        writeln!(
            f,
            "success rate          {:.4} ({} success, {} collision, {} timeout, {} unsolved)",
            self.success_rate, self.successes, self.collisions, self.timeouts, self.unsolved
        )?;
        writeln!(f, "mean path length      {}", o(self.mean_path_length))?;
        writeln!(f, "max path length       {}", o(self.max_path_length))?;
        writeln!(f, "mean sum of costs     {}", o(self.mean_soc))?;
        writeln!(f, "mean makespan         {}", o(self.mean_makespan))?;
        writeln!(
            f,
            "min obstacle distance {} (mean of episode minima {})",
            o(self.min_obstacle_dist),
            o(self.mean_min_obstacle_dist)
        )?;
        write!(
            f,
            "min inter-UAV dist.   {} (mean of episode minima {})",
            o(self.min_uav_dist),
            o(self.mean_min_uav_dist)
        )
    }
}

/// The validator's answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The producer named in the trajectory file.
    pub algo: String,
    /// Recomputed metrics per checked episode, in file order.
    pub episodes: Vec<EpisodeMetrics>,
    /// Aggregates over `episodes`.
    pub summary: Summary,
    /// Everything wrong with the file (empty: valid).
    pub violations: Vec<Violation>,
}

impl Report {
    /// Whether the file has no violation.
    pub fn is_valid(&self) -> bool {
        self.violations.is_empty()
    }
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
        .map(|p| p.windows(2).filter(|w| w[0] != w[1]).count() as f64)
        .collect();
    let targets = &inst.scenario.targets;
    let arrivals: Vec<Option<usize>> = paths
        .iter()
        .enumerate()
        .map(|(i, p)| targets.get(i).and_then(|&g| p.iter().position(|&q| q == g)))
        .collect();
    let all_arrived = live && arrivals.iter().all(Option::is_some);
    let soc = all_arrived.then(|| arrivals.iter().map(|a| a.unwrap()).sum());
    let makespan = all_arrived.then(|| arrivals.iter().map(|a| a.unwrap()).max().unwrap_or(0));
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
        min_obstacle_dist: min_o.is_finite().then_some(min_o),
        min_uav_dist: min_u.is_finite().then_some(min_u),
    }
}

/// Checks one episode and returns its metrics; violations are appended to `out`.
pub fn check_episode(
    inst: &Instance,
    ep: &EpisodeTrajectory,
    cfg: &ValidateConfig,
    out: &mut Vec<Violation>,
) -> EpisodeMetrics {
    let instance = ep.instance;
    let paths = ep.pos_paths();
    let n = inst.n_uavs();
    if ep.outcome == Outcome::Unsolved && paths.iter().all(Vec::is_empty) {
        // The producer gave up and says so: nothing to check but the requirement.
        if cfg.require_success {
            out.push(Violation::NotSolved {
                instance,
                actual: Outcome::Unsolved,
            });
        }
        return episode_metrics(inst, instance, &[], cfg.d_min);
    }
    if paths.len() != n {
        out.push(Violation::UavCount {
            instance,
            expected: n,
            got: paths.len(),
        });
        return episode_metrics(inst, instance, &[], cfg.d_min);
    }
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
                expected: start,
                got: first,
            });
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
        return episode_metrics(inst, instance, &[], cfg.d_min);
    }
    for (uav, t) in invalid_moves(&paths) {
        out.push(Violation::IllegalMove { instance, uav, t });
    }
    let mut m = episode_metrics(inst, instance, &paths, cfg.d_min);
    if m.steps > cfg.max_steps {
        out.push(Violation::StepLimit {
            instance,
            steps: m.steps,
            limit: cfg.max_steps,
        });
    }
    let consistent = match (ep.outcome, m.outcome) {
        (a, b) if a == b => true,
        // A producer may give up with partial paths, as long as they are not a solution.
        (Outcome::Unsolved, actual) => actual != Outcome::Success,
        // With `terminate_on_collision = false` the environment cancels colliding moves, so a
        // collision can leave no trace in the positions. Claiming one is never optimistic:
        // accept it and count the episode as the failure it claims to be.
        (Outcome::Collision, _) => {
            m.outcome = Outcome::Collision;
            m.soc = None;
            m.makespan = None;
            true
        }
        _ => false,
    };
    if !consistent {
        out.push(Violation::OutcomeMismatch {
            instance,
            claimed: ep.outcome,
            actual: m.outcome,
        });
    }
    if cfg.require_success && m.outcome != Outcome::Success {
        out.push(Violation::NotSolved {
            instance,
            actual: m.outcome,
        });
    }
    if let Some(c) = &ep.claimed {
        let mut cmp = |metric: String, claimed: f64, actual: f64| {
            if (claimed - actual).abs() > cfg.tolerance {
                out.push(Violation::MetricMismatch {
                    instance,
                    metric,
                    claimed,
                    actual,
                });
            }
        };
        cmp("steps".into(), c.steps as f64, m.steps as f64);
        if c.path_lengths.len() != n {
            cmp(
                "path_lengths.len".into(),
                c.path_lengths.len() as f64,
                n as f64,
            );
        } else {
            for (i, (&a, &b)) in c.path_lengths.iter().zip(&m.path_lengths).enumerate() {
                cmp(format!("path_lengths[{i}]"), a, b);
            }
        }
        // Optional claims are compared when present; a claimed value where none can be
        // computed (no positions, one UAV) compares against infinity and fails.
        let actual = |x: Option<f64>| x.unwrap_or(f64::INFINITY);
        if let Some(v) = c.min_obstacle_dist {
            cmp("min_obstacle_dist".into(), v, actual(m.min_obstacle_dist));
        }
        if let Some(v) = c.min_uav_dist {
            cmp("min_uav_dist".into(), v, actual(m.min_uav_dist));
        }
    }
    m
}

fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, k) = xs.fold((0.0, 0usize), |(s, k), x| (s + x, k + 1));
    (k > 0).then(|| s / k as f64)
}

/// Aggregates episode metrics.
pub fn summarize(episodes: &[EpisodeMetrics]) -> Summary {
    let count = |o: Outcome| episodes.iter().filter(|e| e.outcome == o).count();
    let ok: Vec<&EpisodeMetrics> = episodes
        .iter()
        .filter(|e| e.outcome == Outcome::Success)
        .collect();
    let lengths = || ok.iter().flat_map(|e| e.path_lengths.iter().copied());
    let min = |xs: &mut dyn Iterator<Item = f64>| {
        xs.fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.min(x))))
    };
    Summary {
        episodes: episodes.len(),
        successes: ok.len(),
        collisions: count(Outcome::Collision),
        timeouts: count(Outcome::Timeout),
        unsolved: count(Outcome::Unsolved),
        success_rate: if episodes.is_empty() {
            0.0
        } else {
            ok.len() as f64 / episodes.len() as f64
        },
        mean_path_length: mean(lengths()),
        max_path_length: lengths().reduce(f64::max),
        mean_soc: mean(ok.iter().filter_map(|e| e.soc.map(|s| s as f64))),
        mean_makespan: mean(ok.iter().filter_map(|e| e.makespan.map(|s| s as f64))),
        min_obstacle_dist: min(&mut ok.iter().filter_map(|e| e.min_obstacle_dist)),
        mean_min_obstacle_dist: mean(ok.iter().filter_map(|e| e.min_obstacle_dist)),
        min_uav_dist: min(&mut ok.iter().filter_map(|e| e.min_uav_dist)),
        mean_min_uav_dist: mean(ok.iter().filter_map(|e| e.min_uav_dist)),
    }
}

/// Validates `traj` against the suite `suite` (already decoded into `instances`).
pub fn validate(
    suite: &SuiteFile,
    instances: &[Instance],
    traj: &TrajectoryFile,
    cfg: &ValidateConfig,
) -> Report {
    let mut violations = Vec::new();
    let s = &traj.suite;
    let (claimed, actual) = (
        format!(
            "{}³ seed {} count {} fingerprint {}",
            s.size, s.seed, s.count, s.fingerprint
        ),
        format!(
            "{}³ seed {} count {} fingerprint {}",
            suite.size, suite.seed, suite.count, suite.fingerprint
        ),
    );
    if claimed != actual {
        violations.push(Violation::SuiteMismatch { claimed, actual });
    }
    let mut seen = vec![false; instances.len()];
    let mut episodes = Vec::with_capacity(traj.episodes.len());
    for ep in &traj.episodes {
        let Some(inst) = instances.get(ep.instance) else {
            // `TrajectoryFile::check` bounds instances by the file's own count; the suite
            // mismatch above already reports a different count.
            continue;
        };
        if std::mem::replace(&mut seen[ep.instance], true) {
            violations.push(Violation::DuplicateEpisode {
                instance: ep.instance,
            });
            continue;
        }
        episodes.push(check_episode(inst, ep, cfg, &mut violations));
    }
    let summary = summarize(&episodes);
    Report {
        algo: traj.algo.clone(),
        episodes,
        summary,
        violations,
    }
}

/// Reads both files, validates, and fails with [`ValidateError::Violations`] on any violation.
pub fn validate_files(
    suite_path: &Path,
    traj_path: &Path,
    cfg: &ValidateConfig,
) -> Result<Report, ValidateError> {
    let suite = SuiteFile::read(suite_path)?;
    let instances = suite.to_instances()?;
    let traj = TrajectoryFile::read(traj_path)?;
    let report = validate(&suite, &instances, &traj, cfg);
    if report.is_valid() {
        Ok(report)
    } else {
        Err(ValidateError::Violations(Box::new(report)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::{AstarOptions, ClaimedMetrics, Dims, Grid, Scenario};

    /// Two UAVs on an open 4 × 3 × 1 slab with one obstacle at (1, 1).
    fn inst() -> Instance {
        let mut g = Grid::empty(Dims::new(4, 3, 1));
        g.set_blocked(Pos::new(1, 1, 0), true);
        let sc = Scenario {
            starts: vec![Pos::new(0, 0, 0), Pos::new(3, 2, 0)],
            targets: vec![Pos::new(3, 0, 0), Pos::new(0, 2, 0)],
        };
        Instance::from_parts(g, sc, AstarOptions::default()).unwrap()
    }

    fn ep(paths: &[&[[i32; 3]]], outcome: Outcome) -> EpisodeTrajectory {
        EpisodeTrajectory {
            instance: 0,
            paths: paths.iter().map(|p| p.to_vec()).collect(),
            outcome,
            claimed: None,
        }
    }

    const A: &[[i32; 3]] = &[[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]];
    const B: &[[i32; 3]] = &[[3, 2, 0], [2, 2, 0], [1, 2, 0], [0, 2, 0]];

    fn check(e: &EpisodeTrajectory, cfg: &ValidateConfig) -> (EpisodeMetrics, Vec<Violation>) {
        let mut v = Vec::new();
        let m = check_episode(&inst(), e, cfg, &mut v);
        (m, v)
    }

    #[test]
    fn a_clean_success_has_the_right_metrics() {
        let cfg = ValidateConfig::default();
        let (m, v) = check(&ep(&[A, B], Outcome::Success), &cfg);
        assert_eq!(v, vec![]);
        assert_eq!(m.outcome, Outcome::Success);
        assert_eq!((m.steps, m.soc, m.makespan), (3, Some(6), Some(3)));
        assert_eq!(m.path_lengths, vec![3.0, 3.0]);
        // The rows y = 0 and y = 2 are 2 apart; the UAVs pass each other 1 apart in x.
        assert_eq!(m.min_uav_dist, Some(5f32.sqrt() as f64));
        let d = inst().distance;
        let expect = [A, B]
            .iter()
            .flat_map(|p| p.iter())
            .map(|&q| d.get(Pos::from(q)) as f64)
            .fold(f64::INFINITY, f64::min);
        assert_eq!(m.min_obstacle_dist, Some(expect));
    }

    #[test]
    fn wrong_claims_and_malformed_paths_are_violations() {
        let cfg = ValidateConfig::default();
        // Claimed a success, but B flies down into A's row and swaps voxels with A.
        let b_meets: &[[i32; 3]] = &[
            [3, 2, 0],
            [3, 1, 0],
            [3, 0, 0],
            [2, 0, 0],
            [2, 1, 0],
            [2, 2, 0],
            [1, 2, 0],
            [0, 2, 0],
        ];
        let (m, v) = check(&ep(&[A, b_meets], Outcome::Success), &cfg);
        assert_eq!(m.outcome, Outcome::Collision);
        assert!(matches!(
            v[..],
            [Violation::OutcomeMismatch {
                actual: Outcome::Collision,
                ..
            }]
        ));
        // A claimed collision the positions do not show is accepted, and counted as one.
        let (m, v) = check(&ep(&[A, B], Outcome::Collision), &cfg);
        assert_eq!((m.outcome, m.soc, v), (Outcome::Collision, None, vec![]));
        // The same episode reported honestly is valid (a crash is a result).
        let (_, v) = check(&ep(&[A, b_meets], Outcome::Collision), &cfg);
        assert_eq!(v, vec![]);
        // A jump, a wrong start, leaving the target.
        let jump: &[[i32; 3]] = &[[0, 0, 0], [2, 0, 0], [3, 0, 0]];
        let (_, v) = check(&ep(&[jump, B], Outcome::Success), &cfg);
        assert!(matches!(
            v[..],
            [Violation::IllegalMove { uav: 0, t: 1, .. }]
        ));
        let (_, v) = check(&ep(&[&A[1..], B], Outcome::Success), &cfg);
        assert!(v
            .iter()
            .any(|x| matches!(x, Violation::WrongStart { uav: 0, .. })));
        let leave: &[[i32; 3]] = &[
            [0, 0, 0],
            [1, 0, 0],
            [2, 0, 0],
            [3, 0, 0],
            [3, 1, 0],
            [3, 0, 0],
        ];
        let (_, v) = check(&ep(&[leave, B], Outcome::Success), &cfg);
        assert!(matches!(
            v[..],
            [Violation::LeftTarget { uav: 0, t: 4, .. }]
        ));
        // Too many paths; too many steps.
        let (_, v) = check(&ep(&[A, B, B], Outcome::Success), &cfg);
        assert!(matches!(
            v[..],
            [Violation::UavCount {
                expected: 2,
                got: 3,
                ..
            }]
        ));
        let short = ValidateConfig {
            max_steps: 2,
            ..ValidateConfig::default()
        };
        let (_, v) = check(&ep(&[A, B], Outcome::Success), &short);
        assert!(matches!(
            v[..],
            [Violation::StepLimit {
                steps: 3,
                limit: 2,
                ..
            }]
        ));
    }

    #[test]
    fn claimed_metrics_are_compared() {
        let cfg = ValidateConfig::default();
        let mut e = ep(&[A, B], Outcome::Success);
        e.claimed = Some(ClaimedMetrics {
            steps: 3,
            path_lengths: vec![3.0, 4.0],
            episode_return: Some(12.5),
            min_obstacle_dist: None,
            min_uav_dist: Some(5f32.sqrt() as f64),
        });
        let (_, v) = check(&e, &cfg);
        assert_eq!(
            v,
            vec![Violation::MetricMismatch {
                instance: 0,
                metric: "path_lengths[1]".into(),
                claimed: 4.0,
                actual: 3.0
            }]
        );
        // Unsolved without paths is fine, unless success is required.
        let u = ep(&[], Outcome::Unsolved);
        assert_eq!(check(&u, &cfg).1, vec![]);
        let strict = ValidateConfig {
            require_success: true,
            ..cfg
        };
        assert!(matches!(
            check(&u, &strict).1[..],
            [Violation::NotSolved { .. }]
        ));
        // Timeout: stopped short of the target.
        let (m, v) = check(
            &ep(&[&A[..3], B], Outcome::Timeout),
            &ValidateConfig::default(),
        );
        assert_eq!((m.outcome, m.soc), (Outcome::Timeout, None));
        assert_eq!(v, vec![]);
    }

    #[test]
    fn summary_aggregates_successes_only() {
        let i = inst();
        let ok = episode_metrics(&i, 0, &ep(&[A, B], Outcome::Success).pos_paths(), D_MIN);
        let none = episode_metrics(&i, 1, &[], D_MIN);
        let s = summarize(&[ok, none]);
        assert_eq!((s.episodes, s.successes, s.unsolved), (2, 1, 1));
        assert_eq!(s.success_rate, 0.5);
        assert_eq!(s.mean_path_length, Some(3.0));
        assert_eq!(s.mean_soc, Some(6.0));
        assert_eq!(s.min_uav_dist, Some(5f32.sqrt() as f64));
    }
}
