//! The trajectory validator: the last stage every planner's and learner's output goes through
//! before a number is reported. It checks a trajectory file against its suite, recomputes each
//! episode's outcome and metrics from the raw paths alone, and compares them with what the
//! producer claimed. Three parts, one file each: [`replay`] (what the paths say under the
//! environment's rules), [`claims`] (what the producer says, against that) and [`report`]
//! (coverage of the suite, aggregates, the answer); [`violation`] holds the typed findings.
//!
//! Checked, as [`Violation`]s: the file refers to this suite (size, seed, real instance count,
//! fingerprint); every counted instance has exactly one episode (all of the suite, or the
//! subset [`ValidateConfig::instances`] names; a missing one is a failure and a violation);
//! one path per UAV, none empty; every path starts at its UAV's start; every step is one of
//! the seven actions; no position off the grid but by a single move (an out-of-grid
//! collision); a UAV that reached its target stays there; at most `max_steps` (200) steps; the
//! claimed outcome equals the recomputed one (a claimed collision must show in the
//! positions); the claimed steps, flight distances, minimum obstacle distance and minimum
//! inter-UAV distance match within `tolerance`. Collisions are found by the environment's own
//! rules (`pgl_env::check_paths`) and named by kind, step and UAVs; a colliding episode is not
//! a violation when it is reported as `collision` (a learner that crashes is a result, not a
//! corrupt file), and [`ValidateConfig::require_success`] turns every unsuccessful episode
//! into a violation (for planners that claim to solve everything).

pub mod claims;
pub mod replay;
pub mod report;
pub mod violation;

use std::path::Path;

use pgl_env::{EnvError, EpisodeTrajectory, Instance, Outcome, SuiteFile, TrajectoryFile};
use serde::{Deserialize, Serialize};

pub use replay::{episode_metrics, EpisodeMetrics};
pub use report::{summarize, Coverage, Report, Summary};
pub use violation::{CollisionEvent, CollisionName, Violation};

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
    /// Count only these instances (an explicit subset); `None`: every instance of the suite.
    pub instances: Option<Vec<usize>>,
}

impl Default for ValidateConfig {
    fn default() -> Self {
        Self {
            max_steps: DEFAULT_MAX_STEPS as usize,
            d_min: D_MIN,
            tolerance: 1e-4,
            require_success: false,
            instances: None,
        }
    }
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

/// Checks one episode and returns its metrics; violations are appended to `out`.
pub fn check_episode(
    inst: &Instance,
    ep: &EpisodeTrajectory,
    cfg: &ValidateConfig,
    out: &mut Vec<Violation>,
) -> EpisodeMetrics {
    let instance = ep.instance;
    let not_solved = |m: &EpisodeMetrics, out: &mut Vec<Violation>| {
        if cfg.require_success && m.outcome != Outcome::Success {
            out.push(Violation::NotSolved {
                instance,
                actual: m.outcome,
                collision: m.collision_events.first().cloned(),
            });
        }
    };
    if ep.outcome == Outcome::Unsolved && ep.paths.iter().all(Vec::is_empty) {
        // The producer gave up and says so: nothing to check but the requirement.
        let m = episode_metrics(inst, instance, &[], cfg.d_min);
        not_solved(&m, out);
        return m;
    }
    let Some(paths) = replay::check_paths_shape(inst, ep, cfg, out) else {
        return episode_metrics(inst, instance, &[], cfg.d_min);
    };
    let m = episode_metrics(inst, instance, &paths, cfg.d_min);
    claims::compare_outcome(ep.outcome, &m, out);
    not_solved(&m, out);
    if let Some(c) = &ep.claimed {
        claims::compare_metrics(c, &m, inst.n_uavs(), cfg.tolerance, out);
    }
    m
}

/// Validates `traj` against the suite `suite` (already decoded into `instances`).
pub fn validate(
    suite: &SuiteFile,
    instances: &[Instance],
    traj: &TrajectoryFile,
    cfg: &ValidateConfig,
) -> Report {
    let count = instances.len();
    let mut violations = Vec::new();
    let s = &traj.suite;
    let describe = |size: usize, seed: u64, count: usize, fp: &str| {
        format!("{size}³ seed {seed} count {count} fingerprint {fp}")
    };
    let (claimed, actual) = (
        describe(s.size, s.seed, s.count, &s.fingerprint),
        describe(suite.size, suite.seed, count, &suite.fingerprint),
    );
    if claimed != actual {
        violations.push(Violation::SuiteMismatch { claimed, actual });
    }
    let mut wanted = vec![cfg.instances.is_none(); count];
    for &k in cfg.instances.iter().flatten() {
        match wanted.get_mut(k) {
            Some(w) => *w = true,
            None => violations.push(Violation::NoSuchInstance { instance: k, count }),
        }
    }
    let mut seen = vec![false; count];
    let mut episodes = Vec::with_capacity(traj.episodes.len());
    let mut skipped = Vec::new();
    for ep in &traj.episodes {
        let k = ep.instance;
        if k >= count {
            violations.push(Violation::NoSuchInstance { instance: k, count });
        } else if !wanted[k] {
            skipped.push(k);
        } else if std::mem::replace(&mut seen[k], true) {
            violations.push(Violation::DuplicateEpisode { instance: k });
        } else {
            episodes.push(check_episode(&instances[k], ep, cfg, &mut violations));
        }
    }
    skipped.sort_unstable();
    skipped.dedup();
    let counted: Vec<usize> = (0..count).filter(|&k| wanted[k]).collect();
    let missing: Vec<usize> = counted.iter().copied().filter(|&k| !seen[k]).collect();
    if !missing.is_empty() {
        violations.push(Violation::MissingEpisodes {
            instances: missing.clone(),
            expected: counted.len(),
        });
    }
    let summary = summarize(&episodes, missing.len());
    Report {
        algo: traj.algo.clone(),
        coverage: Coverage {
            suite_instances: count,
            subset: cfg.instances.is_some(),
            counted,
            missing,
            skipped,
        },
        episodes,
        summary,
        violations,
    }
}

/// Reads both files, validates, and fails with [`ValidateError::Violations`] on any violation.
/// Instance indices of the trajectory file are checked against the suite's real instances,
/// not against the count its own header states.
pub fn validate_files(
    suite_path: &Path,
    traj_path: &Path,
    cfg: &ValidateConfig,
) -> Result<Report, ValidateError> {
    let suite = SuiteFile::read(suite_path)?;
    let instances = suite.to_instances()?;
    let traj = TrajectoryFile::read_unbounded(traj_path)?;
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
    use pgl_env::{AstarOptions, ClaimedMetrics, Dims, Grid, Pos, Scenario};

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
        // The same episode reported honestly is valid (a crash is a result).
        let (_, v) = check(&ep(&[A, b_meets], Outcome::Collision), &cfg);
        assert_eq!(v, vec![]);
        // A wrong start, leaving the target.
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
    fn summary_aggregates_successes_only_and_counts_missing_instances_as_failures() {
        let i = inst();
        let ok = episode_metrics(&i, 0, &ep(&[A, B], Outcome::Success).pos_paths(), D_MIN);
        let none = episode_metrics(&i, 1, &[], D_MIN);
        let s = summarize(&[ok, none], 2);
        assert_eq!(
            (s.episodes, s.successes, s.unsolved, s.missing),
            (4, 1, 1, 2)
        );
        assert_eq!(s.success_rate, 0.25);
        assert_eq!(s.mean_path_length, Some(3.0));
        assert_eq!(s.mean_soc, Some(6.0));
        assert_eq!(s.min_uav_dist, Some(5f32.sqrt() as f64));
    }

    #[test]
    fn a_claimed_collision_the_positions_do_not_show_is_rejected() {
        let (m, v) = check(&ep(&[A, B], Outcome::Collision), &ValidateConfig::default());
        assert_eq!(m.outcome, Outcome::Success);
        assert_eq!(
            v,
            vec![Violation::OutcomeMismatch {
                instance: 0,
                claimed: Outcome::Collision,
                actual: Outcome::Success,
                collision: None
            }]
        );
        assert!(v[0].to_string().ends_with(
            "claimed outcome collision, the paths give success (the positions show no collision)"
        ));
    }

    #[test]
    fn collision_messages_name_kind_step_and_uavs() {
        // B waits in A's row at (2, 0): A runs into it at step 2 (a vertex collision).
        let b_blocks: &[[i32; 3]] = &[[3, 2, 0], [3, 1, 0], [3, 0, 0], [2, 0, 0]];
        let a: &[[i32; 3]] = &[[0, 0, 0], [1, 0, 0], [2, 0, 0]];
        let strict = ValidateConfig {
            require_success: true,
            ..ValidateConfig::default()
        };
        let (m, v) = check(&ep(&[a, b_blocks], Outcome::Success), &strict);
        let first = &m.collision_events[0];
        assert_eq!(
            (first.kind, first.t, &first.uavs[..]),
            (CollisionName::Vertex, 3, &[0, 1][..])
        );
        let text: Vec<String> = v.iter().map(|x| x.to_string()).collect();
        assert_eq!(
            text,
            [
                "instance 0: claimed outcome success, the paths give collision: vertex collision of UAVs 0 and 1 at step 3 in [2, 0, 0]",
                "instance 0: outcome collision where success is required: vertex collision of UAVs 0 and 1 at step 3 in [2, 0, 0]",
            ]
        );
        let json = serde_json::to_value(&v[0]).unwrap();
        assert_eq!(json["collision"]["kind"], "vertex");
        // Leaving the grid by one move is an out-of-grid collision, named as such.
        let out: &[[i32; 3]] = &[[0, 0, 0], [0, -1, 0]];
        let (m, v) = check(
            &ep(&[out, B], Outcome::Collision),
            &ValidateConfig::default(),
        );
        assert_eq!(v, vec![]);
        assert_eq!(
            m.collision_events[0].to_string(),
            "out-of-grid collision of UAV 0 at step 1 at [0, -1, 0]"
        );
    }

    #[test]
    fn a_jump_is_an_illegal_move_of_its_real_length() {
        let jump: &[[i32; 3]] = &[[0, 0, 0], [2, 0, 0], [3, 0, 0]];
        let (m, v) = check(
            &ep(&[jump, B], Outcome::Success),
            &ValidateConfig::default(),
        );
        assert_eq!(
            v,
            vec![Violation::IllegalMove {
                instance: 0,
                uav: 0,
                t: 1,
                from: [0, 0, 0],
                to: [2, 0, 0],
                voxels: 2
            }]
        );
        assert!(v[0]
            .to_string()
            .contains("jumps 2 voxels at step 1, from [0, 0, 0] to [2, 0, 0]"));
        // Flight distance counts the voxels moved: 2 + 1, not two moves.
        assert_eq!(m.path_lengths[0], 3.0);
    }

    #[test]
    fn an_off_grid_position_is_reported_as_off_grid() {
        let far: &[[i32; 3]] = &[[0, 0, 0], [40, 0, 0], [i32::MIN, i32::MAX, 0]];
        let (_, v) = check(
            &ep(&[far, B], Outcome::Collision),
            &ValidateConfig::default(),
        );
        assert!(
            matches!(
                v[..],
                [
                    Violation::OffGrid {
                        uav: 0,
                        t: 1,
                        pos: [40, 0, 0],
                        ..
                    },
                    Violation::OffGrid { uav: 0, t: 2, .. },
                ]
            ),
            "{v:?}"
        );
        assert_eq!(
            v[0].to_string(),
            "instance 0: UAV 0 is off the grid at step 1: [40, 0, 0] is outside the 4x3x1 grid"
        );
    }
}
