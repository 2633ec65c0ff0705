//! End-to-end tests of the environment on generated suites: following the A* reference paths
//! reaches the targets, the recorded trajectories satisfy the shared collision rules exactly
//! when the environment reports no collision, reward shaping telescopes over real episodes,
//! and a suite survives export → import.

use pgl_env::{
    check_paths, Action, BatchEnv, EnvConfig, Outcome, Pos, Suite, SuiteFile, TrajectoryFile,
};
use rand::{Rng, SeedableRng};

/// The action that moves each UAV one node along its reference path (stay at the end).
fn follow(env: &pgl_env::Env) -> Vec<u8> {
    let inst = env.instance();
    env.positions()
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let path = &inst.ref_paths[i];
            let j = path.iter().position(|&q| q == p).unwrap_or(path.len() - 1);
            let next = path.get(j + 1).copied().unwrap_or(p);
            Action::between(p, next).unwrap_or(Action::Stay) as u8
        })
        .collect()
}

#[test]
fn following_reference_paths_agrees_with_the_rules() {
    let cfg = EnvConfig::cube(16);
    let suite = Suite::with_world(16, 11, 24, cfg.world.clone());
    let instances = suite.instances().unwrap();
    let mut batch = BatchEnv::new_eval(&cfg, instances.clone()).unwrap();
    let n = batch.n_agents();
    while !batch.all_done() {
        let actions: Vec<u8> = batch.envs().iter().flat_map(follow).collect();
        assert_eq!(actions.len(), batch.n_envs() * n);
        batch.step(&actions).unwrap();
    }
    let episodes = batch.trajectories();
    let mut successes = 0;
    for (ep, inst) in episodes.iter().zip(&instances) {
        let paths: Vec<Vec<Pos>> = ep.pos_paths();
        let collisions = check_paths(&inst.grid, &paths, cfg.d_min);
        match ep.outcome {
            Outcome::Success => {
                successes += 1;
                assert!(
                    collisions.is_empty(),
                    "success with collisions {collisions:?}"
                );
                for (i, p) in paths.iter().enumerate() {
                    assert_eq!(*p.last().unwrap(), inst.scenario.targets[i]);
                }
                let claimed = ep.claimed.as_ref().unwrap();
                let moves: f64 = claimed.path_lengths.iter().sum();
                let ref_moves: usize = inst.ref_paths.iter().map(|p| p.len() - 1).sum();
                assert_eq!(moves as usize, ref_moves);
            }
            Outcome::Collision => assert!(!collisions.is_empty()),
            other => panic!("unexpected outcome {other:?}"),
        }
    }
    // Independent shortest paths rarely meet with 4 UAVs in 16³; most episodes succeed.
    assert!(
        successes >= episodes.len() / 2,
        "{successes} of {}",
        episodes.len()
    );
    let file = TrajectoryFile::new(suite.suite_ref(&instances), "reference-paths", episodes);
    let back = TrajectoryFile::from_json(&file.to_json().unwrap()).unwrap();
    // Paths, outcomes and integers round-trip exactly; floats within an ulp (serde_json's
    // default float parser is not correctly rounded, and claimed floats are informational:
    // the validator recomputes them).
    assert_eq!(
        (&back.suite, &back.algo, back.episodes.len()),
        (&file.suite, &file.algo, file.episodes.len())
    );
    for (x, y) in back.episodes.iter().zip(&file.episodes) {
        assert_eq!(
            (&x.paths, x.outcome, x.instance),
            (&y.paths, y.outcome, y.instance)
        );
        let (cx, cy) = (x.claimed.as_ref().unwrap(), y.claimed.as_ref().unwrap());
        assert_eq!((cx.steps, &cx.path_lengths), (cy.steps, &cy.path_lengths));
        let close = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => (a - b).abs() <= 1e-12 * a.abs().max(1.0),
            (a, b) => a == b,
        };
        assert!(close(cx.episode_return, cy.episode_return));
        assert!(close(cx.min_uav_dist, cy.min_uav_dist));
        assert!(close(cx.min_obstacle_dist, cy.min_obstacle_dist));
    }
}

#[test]
fn shaping_telescopes_over_real_episodes() {
    use pgl_env::{ShapingAggregate, ShapingDistance};
    for (aggregate, distance) in [
        (ShapingAggregate::Mean, ShapingDistance::Euclidean),
        (ShapingAggregate::Sum, ShapingDistance::Geodesic),
    ] {
        let mut cfg = EnvConfig {
            max_steps: 40,
            ..EnvConfig::cube(12)
        };
        cfg.reward.shaping_aggregate = aggregate;
        cfg.reward.shaping_distance = distance;
        let gamma = cfg.reward.gamma as f64;
        let suite = Suite::with_world(12, 5, 8, cfg.world.clone());
        let instances = suite.instances().unwrap();
        let mut batch = BatchEnv::new_eval(&cfg, instances.clone()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let b = batch.n_envs();
        let n = batch.n_agents();
        let mut disc = vec![0.0f64; b];
        let mut t = 0;
        while !batch.all_done() {
            let done: Vec<bool> = batch.envs().iter().map(|e| e.is_done()).collect();
            // Random available actions: every position stays a free voxel (collisions between
            // UAVs still happen), where the geodesic distance is defined.
            let avail = batch.avail().to_vec();
            let actions: Vec<u8> = (0..b * n)
                .map(|r| loop {
                    let a = rng.gen_range(0..7);
                    if avail[r * 7 + a] != 0.0 {
                        break a as u8;
                    }
                })
                .collect();
            batch.step(&actions).unwrap();
            for k in 0..b {
                if !done[k] {
                    disc[k] += gamma.powi(t) * batch.reward_terms()[k * pgl_env::N_TERMS] as f64;
                }
            }
            t += 1;
        }
        for (k, e) in batch.envs().iter().enumerate() {
            let inst = &instances[k];
            let phi = |ps: &[Pos]| {
                let s: f64 = ps
                    .iter()
                    .enumerate()
                    .map(|(i, &p)| match distance {
                        ShapingDistance::Euclidean => p.dist(inst.scenario.targets[i]) as f64,
                        ShapingDistance::Geodesic => inst.geodesic_to_target(i, p).unwrap() as f64,
                    })
                    .sum();
                match aggregate {
                    ShapingAggregate::Mean => -s / n as f64,
                    ShapingAggregate::Sum => -s,
                }
            };
            let steps = e.t() as i32;
            let expect = gamma.powi(steps) * phi(e.positions()) - phi(&inst.scenario.starts);
            assert!(
                (disc[k] - expect).abs() < 1e-3,
                "{aggregate:?}/{distance:?} env {k}: {} vs {expect}",
                disc[k]
            );
        }
    }
}

#[test]
fn suite_export_import_round_trip() {
    let suite = Suite::new(20, 7, 6);
    let file = SuiteFile::generate(&suite).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("suite.json");
    file.write(&path).unwrap();
    let back = SuiteFile::read(&path).unwrap();
    assert_eq!(back, file);
    assert_eq!(back.to_instances().unwrap(), suite.instances().unwrap());
    assert!(back.regenerates().unwrap());
    // The exported JSON is self-describing.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    assert_eq!(v["format"], "pgl-qmix-suite");
    assert_eq!(v["version"], 1);
    assert_eq!(v["instances"][0]["dims"], serde_json::json!([20, 20, 20]));
}

#[test]
fn bad_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.json");
    std::fs::write(&path, "{\"format\": \"pgl-qmix-suite\"").unwrap();
    assert!(SuiteFile::read(&path).is_err());
    assert!(SuiteFile::read(&dir.path().join("missing.json")).is_err());
    let mut file = SuiteFile::generate(&Suite::new(8, 1, 2)).unwrap();
    file.format = "something-else".into();
    assert!(matches!(
        file.to_instances(),
        Err(pgl_env::EnvError::BadFormat { .. })
    ));
}

#[test]
fn the_reward_prefers_following_the_prior_to_acting_at_random() {
    // Same 32 instances, two policies: the reference-path follower must earn more on average
    // and succeed more often than uniform random actions, or the reward is mis-designed.
    let cfg = EnvConfig::cube(16);
    let instances = Suite::with_world(16, 3, 32, cfg.world.clone())
        .instances()
        .unwrap();
    let run = |guided: bool| {
        let mut batch = BatchEnv::new_eval(&cfg, instances.clone()).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
        let n = batch.n_agents();
        let mut ret = vec![0.0f64; batch.n_envs()];
        while !batch.all_done() {
            let actions: Vec<u8> = if guided {
                batch.envs().iter().flat_map(follow).collect()
            } else {
                (0..batch.n_envs() * n)
                    .map(|_| rng.gen_range(0..7))
                    .collect()
            };
            batch.step(&actions).unwrap();
            for (r, &x) in ret.iter_mut().zip(batch.reward()) {
                *r += x as f64;
            }
        }
        let successes = batch
            .trajectories()
            .iter()
            .filter(|e| e.outcome == Outcome::Success)
            .count();
        (ret.iter().sum::<f64>() / ret.len() as f64, successes)
    };
    let (guided_ret, guided_ok) = run(true);
    let (random_ret, random_ok) = run(false);
    assert!(
        guided_ret > random_ret + 10.0,
        "guided {guided_ret} vs random {random_ret}"
    );
    assert!(guided_ok > random_ok, "{guided_ok} vs {random_ok}");
    assert!(random_ret < 0.0, "random play should not pay: {random_ret}");
}

#[test]
fn eval_batches_reject_bad_input() {
    let cfg = EnvConfig::cube(10);
    assert!(BatchEnv::new_eval(&cfg, vec![]).is_err());
    let mut a = Suite::new(10, 1, 1).instances().unwrap();
    let mut three = pgl_env::WorldConfig::cube(10);
    three.scenario.n_uavs = 3;
    a.extend(Suite::with_world(10, 1, 1, three).instances().unwrap());
    assert!(matches!(
        BatchEnv::new_eval(&cfg, a),
        Err(pgl_env::EnvError::LengthMismatch { .. })
    ));
    let bad = EnvConfig {
        max_steps: 0,
        ..EnvConfig::cube(10)
    };
    assert!(BatchEnv::new_train(&bad, 2, 0).is_err());
    assert!(BatchEnv::new_train(&cfg, 0, 0).is_err());
}

/// Pins the generator: a change of any of these fingerprints changes every suite, so it must
/// come with a bump of `SUITE_VERSION` (and new pinned values here).
#[test]
fn suite_generation_is_pinned() {
    assert_eq!(pgl_env::SUITE_VERSION, 1);
    let fp = |suite: &Suite| pgl_env::fingerprint(&suite.instances().unwrap());
    assert_eq!(fp(&Suite::new(20, 7, 4)), "605dc7824d8f4f1d");
    let mut cross = pgl_env::WorldConfig::cube(12);
    cross.scenario.placement = pgl_env::Placement::Cross;
    assert_eq!(fp(&Suite::with_world(12, 1, 3, cross)), "44ee943090f34b79");
}
