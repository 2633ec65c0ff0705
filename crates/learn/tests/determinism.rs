//! Determinism of the TD update: the same seed gives the same parameters bit for bit whatever
//! the thread count, for every Q-learner. With two threads or more the online and target
//! passes run side by side (`pgl_nn::par::join`), each on its share of the threads. Its own
//! test binary, because the thread count is process-wide.

use pgl_learn::q_learner::{NetDims, QLearner};
use pgl_learn::replay::{Episode, EpisodeShape, ReplayBuffer, N_ACTIONS};
use pgl_learn::{Algo, TrainConfig};
use pgl_nn::gemm::set_threads;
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
