//! The planners and the environment agree: planned paths replayed as actions in `pgl_env::Env`
//! give the outcome the planner claims (CBS and PP solutions succeed, colliding independent
//! A* paths collide), and the environment's own recorded trajectory — with the environment's
//! claimed metrics — passes the validator.

use std::sync::Arc;

use pgl_env::{Action, Env, EnvConfig, Instance, Outcome, Pos, Suite, SuiteFile, WorldConfig};
use pgl_planners::validate::check_episode;
use pgl_planners::{CbsConfig, Planner, PpConfig, Status, ValidateConfig, DEFAULT_MAX_STEPS};

/// Replays `paths` in the environment and returns its trajectory episode.
fn replay(inst: &Instance, paths: &[Vec<Pos>]) -> pgl_env::EpisodeTrajectory {
    let mut env = Env::new(&EnvConfig::default(), Arc::new(inst.clone()), true).unwrap();
    let mut t = 0;
    while !env.is_done() {
        let actions: Vec<u8> = paths
            .iter()
            .map(|p| {
                let (a, b) = (p[t.min(p.len() - 1)], p[(t + 1).min(p.len() - 1)]);
                Action::between(a, b).expect("planned steps are actions") as u8
            })
            .collect();
        env.step(&actions).unwrap();
        t += 1;
    }
    env.episode_trajectory(0)
}

#[test]
fn planned_paths_behave_as_claimed_in_the_environment() {
    let mut world = WorldConfig::cube(12);
    world.scenario.n_uavs = 8;
    let suite = Suite::with_world(12, 11, 6, world);
    let file = SuiteFile::generate(&suite).unwrap();
    let instances = file.to_instances().unwrap();
    let cfg = ValidateConfig::default();
    let mut collisions_seen = 0;
    for inst in &instances {
        for planner in [
            Planner::Cbs(CbsConfig::default()),
            Planner::Pp(PpConfig::default()),
            Planner::Astar,
        ] {
            let out = planner.plan(inst, DEFAULT_MAX_STEPS).unwrap();
            let Some(paths) = &out.paths else { continue };
            let ep = replay(inst, paths);
            let expect = match out.stats.status {
                Status::Solved => Outcome::Success,
                Status::Collides => Outcome::Collision,
                s => panic!("{s:?} with paths"),
            };
            assert_eq!(ep.outcome, expect, "{}", planner.name());
            collisions_seen += (expect == Outcome::Collision) as usize;
            if expect == Outcome::Success {
                // The environment ends when the last UAV arrives: at the makespan.
                assert_eq!(
                    ep.claimed.as_ref().unwrap().steps as u64,
                    out.stats.makespan.unwrap()
                );
                // Same positions, each planned path extended at its target.
                for (rec, plan) in ep.pos_paths().iter().zip(paths) {
                    assert_eq!(&rec[..plan.len()], &plan[..]);
                    assert!(rec[plan.len()..]
                        .iter()
                        .all(|&q| q == *plan.last().unwrap()));
                }
            }
            let mut violations = Vec::new();
            let m = check_episode(inst, &ep, &cfg, &mut violations);
            assert_eq!(
                violations,
                vec![],
                "{}: env claims disagree with validator",
                planner.name()
            );
            assert_eq!(m.outcome, expect);
        }
    }
    // The suite is crowded enough that independent paths do collide somewhere.
    assert!(collisions_seen > 0);
}
