//! End to end through the files a user handles: generate a suite, export it, plan it with each
//! planner, write the trajectory file, read both back and validate. Solutions of PP and CBS must
//! pass with `require_success`; independent A* passes as long as its collisions are reported as
//! such; tampered files are rejected with the right violation.

use pgl_env::{Outcome, Suite, SuiteFile, TrajectoryFile, WorldConfig};
use pgl_planners::{
    plan_suite, validate, validate_files, CbsConfig, Planner, PpConfig, ValidateConfig,
    ValidateError, Violation, DEFAULT_MAX_STEPS,
};

fn suite() -> (SuiteFile, Vec<pgl_env::Instance>) {
    // A crowded small suite (8 UAVs on 12³) so that the planners have conflicts to resolve.
    let mut world = WorldConfig::cube(12);
    world.scenario.n_uavs = 8;
    let s = Suite::with_world(12, 11, 6, world);
    let file = SuiteFile::generate(&s).unwrap();
    let inst = file.to_instances().unwrap();
    (file, inst)
}

#[test]
fn planners_outputs_pass_the_validator() {
    let (file, inst) = suite();
    let dir = tempfile::tempdir().unwrap();
    let suite_path = dir.path().join("suite.json");
    file.write(&suite_path).unwrap();
    let strict = ValidateConfig {
        require_success: true,
        ..ValidateConfig::default()
    };
    let mut cbs_soc = Vec::new();
    for planner in [
        Planner::Cbs(CbsConfig::default()),
        Planner::Pp(PpConfig::default()),
        Planner::Astar,
    ] {
        let (traj, stats) = plan_suite(&file, &inst, None, &planner, DEFAULT_MAX_STEPS).unwrap();
        assert_eq!(traj.algo, planner.name());
        assert_eq!(stats.len(), inst.len());
        let path = dir.path().join(format!("{}.json", planner.name()));
        traj.write(&path).unwrap();
        let report = match planner {
            Planner::Astar => validate_files(&suite_path, &path, &ValidateConfig::default()),
            _ => validate_files(&suite_path, &path, &strict),
        }
        .unwrap_or_else(|e| panic!("{}: {e}", planner.name()));
        // The validator's recomputed sum of costs agrees with the planner's own statistics.
        for (ep, st) in report.episodes.iter().zip(&stats) {
            if ep.outcome == Outcome::Success {
                assert_eq!(ep.soc.map(|s| s as u64), st.stats.soc);
                assert_eq!(ep.makespan.map(|s| s as u64), st.stats.makespan);
            }
        }
        match planner {
            Planner::Cbs(_) => {
                assert_eq!(report.summary.success_rate, 1.0);
                cbs_soc = report.episodes.iter().map(|e| e.soc.unwrap()).collect();
            }
            Planner::Pp(_) => {
                for (e, &c) in report.episodes.iter().zip(&cbs_soc) {
                    if let Some(s) = e.soc {
                        assert!(c <= s, "CBS {c} > PP {s}");
                    }
                }
            }
            Planner::Astar => {
                // Independent paths are the lower bound of every solution.
                for (e, &c) in report.episodes.iter().zip(&cbs_soc) {
                    let lb: usize = e.arrivals.iter().map(|a| a.unwrap()).sum();
                    assert!(lb <= c);
                }
                let collided = report.summary.collisions;
                let strict_result = validate_files(&suite_path, &path, &strict);
                assert_eq!(strict_result.is_err(), collided > 0);
            }
        }
    }
}

#[test]
fn tampered_files_are_rejected() {
    let (file, inst) = suite();
    let planner = Planner::Cbs(CbsConfig::default());
    let (traj, _) = plan_suite(&file, &inst, Some(2), &planner, DEFAULT_MAX_STEPS).unwrap();
    assert_eq!(traj.episodes.len(), 1);
    assert_eq!(traj.episodes[0].instance, 2);
    // A one-instance file covers the suite only as the subset it is (issue 15: without the
    // subset, the other five instances are missing and count as failures).
    let whole = validate(&file, &inst, &traj, &ValidateConfig::default());
    assert!(matches!(
        &whole.violations[..],
        [Violation::MissingEpisodes { instances, expected: 6 }] if instances == &[0, 1, 3, 4, 5]
    ));
    assert_eq!(whole.summary.success_rate, 1.0 / 6.0);
    let cfg = ValidateConfig {
        instances: Some(vec![2]),
        ..ValidateConfig::default()
    };
    assert!(validate(&file, &inst, &traj, &cfg).is_valid());

    let violations = |t: &TrajectoryFile| validate(&file, &inst, t, &cfg).violations;
    // Claimed flight distance off by one.
    let mut t = traj.clone();
    t.episodes[0].claimed.as_mut().unwrap().path_lengths[0] += 1.0;
    assert!(matches!(
        violations(&t)[..],
        [Violation::MetricMismatch { .. }]
    ));
    // Teleport: drop a middle position of UAV 0.
    let mut t = traj.clone();
    let p = &mut t.episodes[0].paths[0];
    p.remove(p.len() / 2);
    assert!(violations(&t)
        .iter()
        .any(|v| matches!(v, Violation::IllegalMove { uav: 0, .. })));
    // Another suite.
    let mut t = traj.clone();
    t.suite.fingerprint = "0000000000000000".into();
    assert!(matches!(violations(&t)[0], Violation::SuiteMismatch { .. }));
    // The same instance twice.
    let mut t = traj.clone();
    t.episodes.push(t.episodes[0].clone());
    assert!(matches!(
        violations(&t)[..],
        [Violation::DuplicateEpisode { instance: 2 }]
    ));
    // Through the files: a violation is an error.
    let dir = tempfile::tempdir().unwrap();
    let (sp, tp) = (dir.path().join("s.json"), dir.path().join("t.json"));
    file.write(&sp).unwrap();
    let mut t = traj.clone();
    t.episodes[0].outcome = Outcome::Timeout;
    t.write(&tp).unwrap();
    match validate_files(&sp, &tp, &cfg) {
        Err(ValidateError::Violations(r)) => {
            assert!(matches!(
                r.violations[..],
                [Violation::OutcomeMismatch { .. }]
            ))
        }
        other => panic!("{other:?}"),
    }
    // An instance index beyond the suite is a typed error, not a panic.
    assert!(plan_suite(&file, &inst, Some(99), &planner, DEFAULT_MAX_STEPS).is_err());
}
