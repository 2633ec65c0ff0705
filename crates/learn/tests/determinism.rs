//! Determinism whatever the thread count: the TD update gives the same parameters bit for bit
//! for every Q-learner (with two threads or more the online and target passes run side by
//! side, `pgl_nn::par::join`, each on its share of the threads), and an evaluation in two
//! halves side by side gives one batch's metrics and trajectories. Its own test binary,
//! because the thread count is process-wide.

use pgl_learn::evaluate::Evaluator;
use pgl_learn::prior_policy::evaluate_prior;
use pgl_learn::q_learner::{NetDims, QLearner};
use pgl_learn::replay::{Episode, EpisodeShape, ReplayBuffer, N_ACTIONS};
use pgl_learn::{Algo, TrainConfig};
use pgl_nn::gemm::{set_threads, with_threads};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 4;
const SHAPE: EpisodeShape = EpisodeShape {
    n_agents: N,
    obs_dim: 24,
    state_dim: 12,
};

/// 32 synthetic episodes of 5–14 steps (enough rows that the products and recurrences split).
fn buffer() -> ReplayBuffer {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut buf = ReplayBuffer::new(32, SHAPE);
    for _ in 0..32 {
        let t: usize = rng.gen_range(5..15);
        let ep = Episode {
            len: t,
            obs: (0..(t + 1) * N * SHAPE.obs_dim)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            state: (0..(t + 1) * SHAPE.state_dim)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            avail: (0..(t + 1) * N * N_ACTIONS)
                .map(|k| u8::from(k % N_ACTIONS == 0 || rng.gen_bool(0.7)))
                .collect(),
            actions: (0..t * N).map(|_| rng.gen_range(0..7u8)).collect(),
            reward: (0..t).map(|_| rng.gen_range(-1.0..1.0)).collect(),
            terminated: rng.gen_bool(0.5),
        };
        buf.push(ep).unwrap();
    }
    buf
}

/// Losses of three updates (groups of 8 episodes) and the final online and target values.
fn run(algo: Algo, threads: usize) -> (Vec<u32>, Vec<f32>, Vec<f32>) {
    set_threads(threads);
    let buf = buffer();
    let dims = NetDims {
        n_agents: N,
        obs_dim: SHAPE.obs_dim,
        state_dim: SHAPE.state_dim,
    };
    let cfg = TrainConfig {
        algo,
        ..TrainConfig::default()
    };
    let mut learner = QLearner::new(algo.spec(), dims, &cfg, 3).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut losses = Vec::new();
    for _ in 0..3 {
        let groups = buf.sample_groups(32, 8, &mut rng).unwrap();
        let s = learner.update_groups(&groups, 5e-4).unwrap();
        assert!(s.loss.is_finite());
        losses.push(s.loss.to_bits());
    }
    (
        losses,
        learner.params.values().to_vec(),
        learner.target.values().to_vec(),
    )
}

#[test]
fn every_q_learner_has_the_same_bits_for_one_two_and_three_threads() {
    for algo in Algo::ALL {
        let one = run(algo, 1);
        let same = |other: (Vec<u32>, Vec<f32>, Vec<f32>)| {
            one.0 == other.0
                && one
                    .1
                    .iter()
                    .zip(&other.1)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
                && one
                    .2
                    .iter()
                    .zip(&other.2)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        };
        assert!(same(run(algo, 2)), "{algo:?}: 2 threads differ from 1");
        assert!(same(run(algo, 3)), "{algo:?}: 3 threads differ from 1");
    }
    set_threads(0);
}

#[test]
fn an_evaluation_in_two_halves_equals_one_batch() {
    // Two UAVs on 6³, an odd suite (halves of 17 and 16), untrained PGL-QMIX weights (the
    // recurrent state of each half's rows is compacted as its episodes end).
    let cfg = TrainConfig::from_toml_str(
        "grid = 6\nseed = 3\neval_count = 33\nlstm_hidden = 32\nfc_hidden = 32\n\
         [env]\nmax_steps = 30\n[env.world.scenario]\nn_uavs = 2\nmin_start_target_dist = 3.0\n",
        "test",
    )
    .unwrap();
    let env_cfg = cfg.env_config();
    let suite = Evaluator::suite_for(&env_cfg, cfg.grid, cfg.eval_seed, cfg.eval_count);
    let eval = |threads: usize| {
        with_threads(threads, || {
            let mut ev = Evaluator::from_suite(&env_cfg, &suite).unwrap();
            let (n_agents, obs_dim, state_dim) = ev.dims();
            let dims = NetDims {
                n_agents,
                obs_dim,
                state_dim,
            };
            let learner = QLearner::new(cfg.algo.spec(), dims, &cfg, 7).unwrap();
            let mut r = ev.run(&learner).unwrap();
            r.wall_s = 0.0;
            (ev.count(), r, ev.trajectories())
        })
    };
    let one = eval(1);
    assert_eq!(one.0, 33);
    let two = eval(2);
    assert_eq!(one.0, two.0);
    assert_eq!(
        format!("{:?}", one.1),
        format!("{:?}", two.1),
        "metrics differ"
    );
    assert_eq!(one.2, two.2, "trajectories differ");
    assert!(two.2.iter().enumerate().all(|(k, t)| t.instance == k));
}

#[test]
fn the_prior_flown_in_two_halves_gives_one_batchs_metrics_and_order() {
    // Four UAVs on 6³ flying their A* priors: successes, collisions and many episode lengths,
    // so the merge back into one batch's finishing order matters for the float sums.
    let cfg = TrainConfig::from_toml_str(
        "grid = 6\n[env]\nmax_steps = 30\n[env.world.scenario]\nn_uavs = 4\n\
         min_start_target_dist = 2.0\n",
        "test",
    )
    .unwrap();
    let env_cfg = cfg.env_config();
    let suite = Evaluator::suite_for(&env_cfg, cfg.grid, 11, 41);
    let fly = |threads: usize| {
        with_threads(threads, || {
            let inst = suite.instances().unwrap();
            let r = suite.suite_ref(&inst);
            let (mut res, file) = evaluate_prior(&env_cfg, inst, r).unwrap();
            res.wall_s = 0.0;
            (format!("{res:?}"), file.episodes)
        })
    };
    let one = fly(1);
    let outcomes: std::collections::HashSet<_> = one.1.iter().map(|t| t.outcome).collect();
    let lengths: std::collections::HashSet<_> = one.1.iter().map(|t| t.paths[0].len()).collect();
    assert!(outcomes.len() >= 2, "outcomes {outcomes:?}");
    assert!(lengths.len() >= 3, "episode lengths {lengths:?}");
    for threads in [2, 3] {
        assert_eq!(one, fly(threads), "{threads} threads");
    }
}
