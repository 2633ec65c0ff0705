use super::*;
use crate::world::Suite;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn small_cfg() -> EnvConfig {
    let mut cfg = EnvConfig::cube(10);
    cfg.train_pool_size = 4;
    cfg.max_steps = 30;
    cfg
}

#[test]
fn shapes_and_auto_reset() {
    // Unmasked moves: then only arrival restricts `avail`.
    let cfg = EnvConfig {
        mask_blocked_moves: false,
        ..small_cfg()
    };
    let mut b = BatchEnv::new_train(&cfg, 3, 1).unwrap();
    let (n, od, sd) = (b.n_agents(), b.obs_dim(), b.state_dim());
    assert_eq!((n, od, sd), (4, 96, 53));
    assert_eq!(b.obs().len(), 3 * n * od);
    assert_eq!(b.state().len(), 3 * sd);
    assert_eq!(b.avail().len(), 3 * n * 7);
    let stay = vec![6u8; 3 * n];
    let mut ended = 0;
    for t in 1..=30 {
        b.step(&stay).unwrap();
        for k in 0..3 {
            assert_eq!(
                b.truncated()[k],
                t == 30,
                "only the time limit ends a hovering episode"
            );
            assert!(!b.terminated()[k]);
        }
        ended += b.drain_episodes().len();
    }
    assert_eq!(ended, 3);
    // After the auto-reset the time feature is back to 0 and final_state holds t = 30.
    assert_eq!(b.state()[sd - 1], 0.0);
    assert_eq!(b.final_state()[sd - 1], 1.0);
    assert_eq!(b.final_avail().len(), 3 * n * 7);
    assert!(
        b.final_avail().iter().all(|&a| a == 1.0),
        "nobody finished, nothing masked"
    );
    assert!(b.step(&stay[1..]).is_err());
}

#[test]
fn without_auto_reset_an_ended_episode_waits_for_reset() {
    let cfg = small_cfg();
    let mut b = BatchEnv::new_train(&cfg, 2, 1).unwrap();
    b.set_auto_reset(false);
    assert!(!b.auto_resets());
    let stay = vec![6u8; 2 * b.n_agents()];
    for _ in 0..30 {
        b.step(&stay).unwrap();
    }
    assert!(b.truncated().iter().all(|&t| t));
    let sd = b.state_dim();
    // Still the ended episode: its last state (t = 30 of 30), and it stays done.
    assert_eq!(b.state()[sd - 1], 1.0);
    assert_eq!(b.state(), b.final_state());
    let before = b.envs()[0].positions().to_vec();
    b.step(&stay).unwrap();
    assert!(b.truncated().iter().all(|&t| t));
    assert_eq!(b.reward(), &[0.0, 0.0]);
    assert_eq!(b.envs()[0].positions(), &before[..]);
    assert_eq!(b.drain_episodes().len(), 2, "each episode ended once");
    b.reset().unwrap();
    assert!(b.truncated().iter().all(|&t| !t));
    assert_eq!(b.state()[sd - 1], 0.0);
}

#[test]
fn pool_refreshes_by_env_steps() {
    let cfg = EnvConfig {
        train_pool_refresh_steps: 10,
        ..small_cfg()
    };
    let mut b = BatchEnv::new_train(&cfg, 3, 1).unwrap();
    let drawn = |b: &BatchEnv| b.pool.as_ref().unwrap().fresh.taken();
    assert_eq!(drawn(&b), 4);
    // Random actions end episodes quickly; the refresh rate does not depend on it.
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for _ in 0..20 {
        let a: Vec<u8> = (0..12).map(|_| rng.gen_range(0..7)).collect();
        b.step(&a).unwrap();
    }
    assert_eq!(drawn(&b), 4 + 60 / 10);
}

#[test]
fn same_seed_same_numbers() {
    let cfg = EnvConfig {
        train_pool_refresh_steps: 3,
        ..small_cfg()
    };
    let run_with = |seed, workers| {
        let mut b = BatchEnv::new_train_with(&cfg, 2, seed, workers).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut acc = Vec::new();
        for _ in 0..100 {
            let a: Vec<u8> = (0..8).map(|_| rng.gen_range(0..7)).collect();
            b.step(&a).unwrap();
            acc.extend_from_slice(b.reward());
            acc.push(b.obs().iter().sum());
        }
        acc
    };
    let run = |seed| run_with(seed, 0);
    assert_eq!(run(3), run(3));
    assert_ne!(run(3), run(4));
    // Fresh pool instances made ahead on worker threads are the inline ones.
    for workers in [1, 2, 3] {
        assert_eq!(run_with(3, workers), run(3), "{workers} prefetch workers");
    }
    let mut b = BatchEnv::new_train_with(&cfg, 2, 3, 2).unwrap();
    b.step(&[0; 8]).unwrap();
    let mut c = b.clone();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    for _ in 0..50 {
        let a: Vec<u8> = (0..8).map(|_| rng.gen_range(0..7)).collect();
        b.step(&a).unwrap();
        c.step(&a).unwrap();
        assert_eq!(b.obs(), c.obs(), "a clone steps like its original");
    }
}

#[test]
fn eval_mode_stays_done_and_records() {
    let cfg = small_cfg();
    let suite = Suite::new(10, 2, 2);
    let mut b = BatchEnv::new_eval(&cfg, suite.instances().unwrap()).unwrap();
    // Drive UAV 0 of env 0 off the grid: move −x until it leaves.
    let mut a = vec![6u8; 8];
    a[0] = 1;
    let mut steps = 0;
    while !b.terminated()[0] {
        b.step(&a).unwrap();
        steps += 1;
    }
    let obs0 = b.obs()[..b.obs_dim()].to_vec();
    b.step(&a).unwrap();
    assert!(b.terminated()[0] && b.reward()[0] == 0.0);
    assert_eq!(&b.obs()[..b.obs_dim()], &obs0[..]);
    let tr = b.trajectories();
    assert_eq!(tr[0].outcome, crate::trajectory::Outcome::Collision);
    assert_eq!(tr[0].paths[0].len(), steps + 1);
    assert!(!b.all_done());
}

/// Everything a batch step returns, for comparing two batches step by step.
fn outputs(b: &mut BatchEnv) -> (Vec<f32>, Vec<EpisodeStats>) {
    let mut v = Vec::new();
    v.extend_from_slice(b.obs());
    v.extend_from_slice(b.state());
    v.extend_from_slice(b.avail());
    v.extend_from_slice(b.reward());
    v.extend_from_slice(b.reward_terms());
    let ended: Vec<bool> = (0..b.n_envs())
        .map(|k| b.terminated()[k] || b.truncated()[k])
        .collect();
    v.extend(ended.iter().map(|&e| e as u8 as f32));
    let (n, od, sd) = (b.n_agents(), b.obs_dim(), b.state_dim());
    for (k, _) in ended.iter().enumerate().filter(|(_, &e)| e) {
        v.extend_from_slice(&b.final_obs()[k * n * od..(k + 1) * n * od]);
        v.extend_from_slice(&b.final_state()[k * sd..(k + 1) * sd]);
        v.extend_from_slice(&b.final_avail()[k * n * 7..(k + 1) * n * 7]);
    }
    (v, b.drain_episodes())
}

#[test]
fn two_threads_step_like_one() {
    // 40 environments: chunks of one, both threads busy; random actions end episodes (and
    // reset them from the pool) nearly every step, and the pool refreshes every 3 env steps.
    let cfg = EnvConfig {
        train_pool_refresh_steps: 3,
        ..small_cfg()
    };
    let b_envs = 40;
    let mut one = BatchEnv::new_train_with(&cfg, b_envs, 3, 0).unwrap();
    one.set_step_threads(1);
    let mut two = BatchEnv::new_train_with(&cfg, b_envs, 3, 0).unwrap();
    two.set_step_threads(2);
    assert_eq!((one.step_threads(), two.step_threads()), (1, 2));
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let na = b_envs * one.n_agents();
    let mut ended = 0;
    for t in 0..200 {
        let a: Vec<u8> = (0..na).map(|_| rng.gen_range(0..7)).collect();
        one.step(&a).unwrap();
        two.step(&a).unwrap();
        let (o1, o2) = (outputs(&mut one), outputs(&mut two));
        ended += o1.1.len();
        assert_eq!(o1, o2, "step {t}");
        if t == 100 {
            // Without auto-reset, then a full reset: the same draws.
            one.set_auto_reset(false);
            two.set_auto_reset(false);
        }
        if t == 120 {
            one.reset().unwrap();
            two.reset().unwrap();
            one.set_auto_reset(true);
            two.set_auto_reset(true);
            assert_eq!(outputs(&mut one), outputs(&mut two), "after reset");
        }
    }
    assert!(ended > 500, "episodes ended and reset: {ended}");
    // The helper made the pool's fresh instances: the same stream, taken as far.
    let taken = |b: &BatchEnv| b.pool.as_ref().unwrap().fresh.taken();
    assert_eq!(taken(&one), taken(&two));
    // A clone of a two-thread batch steps on threads of its own, like its original.
    let mut c = two.clone();
    assert_eq!(c.step_threads(), 2);
    for _ in 0..20 {
        let a: Vec<u8> = (0..na).map(|_| rng.gen_range(0..7)).collect();
        two.step(&a).unwrap();
        c.step(&a).unwrap();
        assert_eq!(outputs(&mut two), outputs(&mut c));
    }
}

#[test]
fn two_threads_evaluate_like_one() {
    let cfg = small_cfg();
    let suite = Suite::new(10, 2, 40);
    let mut one = BatchEnv::new_eval(&cfg, suite.instances().unwrap()).unwrap();
    one.set_step_threads(1);
    let mut two = BatchEnv::new_eval(&cfg, suite.instances().unwrap()).unwrap();
    two.set_step_threads(2);
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let na = 40 * one.n_agents();
    while !one.all_done() {
        let a: Vec<u8> = (0..na).map(|_| rng.gen_range(0..7)).collect();
        one.step(&a).unwrap();
        two.step(&a).unwrap();
        assert_eq!(outputs(&mut one), outputs(&mut two));
    }
    assert!(two.all_done());
    assert_eq!(one.trajectories(), two.trajectories());
}

#[test]
fn small_batches_step_on_one_thread_unless_told() {
    let cfg = small_cfg();
    let b = BatchEnv::new_train(&cfg, 8, 1).unwrap();
    assert_eq!(b.step_threads(), 1, "8 environments: no helper");
    assert_eq!(crew::threads_for(31, 2), 1);
    assert_eq!(crew::threads_for(32, 2), 2);
    assert_eq!(crew::threads_for(128, 1), 1);
}
