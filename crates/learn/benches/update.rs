//! Cost of one learner update and of one batched acting step, per algorithm, on synthetic
//! batches of the paper's size (B = 128 episodes, N = 4 UAVs). Each iteration also checks that
//! the loss is finite, so the benchmark cannot silently time a broken update.

use criterion::{criterion_group, criterion_main, Criterion};
use pgl_learn::q_learner::{NetDims, QLearner};
use pgl_learn::replay::{Episode, EpisodeBatch, EpisodeShape, ReplayBuffer, N_ACTIONS};
use pgl_learn::{Algo, TrainConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const OBS_DIM: usize = 80;
const STATE_DIM: usize = 40;
const N: usize = 4;

const SHAPE: EpisodeShape = EpisodeShape {
    n_agents: N,
    obs_dim: OBS_DIM,
    state_dim: STATE_DIM,
};

fn batch(b: usize, t: usize) -> EpisodeBatch {
    let eps = episodes(&vec![t; b]);
    let refs: Vec<&Episode> = eps.iter().collect();
    EpisodeBatch::from_episodes(&refs, SHAPE)
}

/// Synthetic episodes of the given lengths.
fn episodes(lens: &[usize]) -> Vec<Episode> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    lens.iter()
        .map(|&t| Episode {
            len: t,
            obs: (0..(t + 1) * N * OBS_DIM)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            state: (0..(t + 1) * STATE_DIM)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            avail: vec![1; (t + 1) * N * N_ACTIONS],
            actions: (0..t * N).map(|_| rng.gen_range(0..7u8)).collect(),
            reward: (0..t).map(|_| rng.gen_range(-1.0..1.0)).collect(),
            terminated: true,
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let t: usize = std::env::var("BENCH_T")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(50);
    let batch = batch(128, t);
    let dims = NetDims {
        n_agents: N,
        obs_dim: OBS_DIM,
        state_dim: STATE_DIM,
    };
    let mut g = c.benchmark_group(format!("update_b128_t{t}"));
    g.sample_size(10);
    for algo in [Algo::PglQmix, Algo::NoIlstm, Algo::Qmix, Algo::Vdn] {
        let cfg = TrainConfig {
            algo,
            ..TrainConfig::default()
        };
        let mut learner = QLearner::new(algo.spec(), dims, &cfg, 1).unwrap();
        g.bench_function(algo.name(), |bch| {
            bch.iter(|| {
                let s = learner.update(&batch, 5e-4).unwrap();
                assert!(s.loss.is_finite());
            })
        });
    }
    g.finish();
    // A batch as training on 20³ samples it once the policy mostly succeeds: 116 episodes of
    // 30-60 steps and 12 timeouts of 200 (seeded), as one padded batch (T = 200 for all) and as
    // length-sorted groups of 16 episodes (`update_group_episodes`, the default).
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let lens: Vec<usize> = (0..128)
        .map(|k| {
            if k % 11 == 5 {
                200
            } else {
                rng.gen_range(30..=60)
            }
        })
        .collect();
    let eps = episodes(&lens);
    let mut buf = ReplayBuffer::new(128, SHAPE);
    for e in eps {
        buf.push(e).unwrap();
    }
    let mut g = c.benchmark_group("update_b128_mixed_lengths");
    g.sample_size(10);
    for group in [0usize, 16] {
        let groups = buf
            .sample_groups(128, group, &mut ChaCha8Rng::seed_from_u64(3))
            .unwrap();
        let cfg = TrainConfig::default();
        let mut learner = QLearner::new(Algo::PglQmix.spec(), dims, &cfg, 1).unwrap();
        g.bench_function(format!("pgl-qmix_groups_of_{group}"), |bch| {
            bch.iter(|| {
                let s = learner.update_groups(&groups, 5e-4).unwrap();
                assert!(s.loss.is_finite());
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("act_step_512_rows");
    for algo in [Algo::PglQmix, Algo::Qmix] {
        let cfg = TrainConfig {
            algo,
            ..TrainConfig::default()
        };
        let learner = QLearner::new(algo.spec(), dims, &cfg, 1).unwrap();
        let mut st = learner.initial_state(512);
        let obs = vec![0.1f32; 512 * OBS_DIM];
        let mut scratch = Vec::new();
        g.bench_function(algo.name(), |bch| {
            bch.iter(|| {
                let q = learner.act_q(&obs, &mut st, &mut scratch).unwrap();
                assert!(q[0].is_finite());
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
