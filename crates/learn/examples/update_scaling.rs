//! How one PGL-QMIX update and its memory grow with the number of UAVs, on the traffic
//! scenarios' N-independent observation (`experiments/traffic-*.toml`: 4 nearest neighbours,
//! no agent id, the prior with K = 8): synthetic batches of `B` episodes of `T` steps for
//! N = 4, 8, 16, the median wall time of `REPS` updates after one warm-up, and the bytes of one
//! stored episode and of the sampled batch. Every update's loss is checked to be finite.
//!
//!   cargo run --release -p pgl-learn --example update_scaling [B T REPS]   (default 128 40 5)
//!
//! `PGL_NN_THREADS` sets the thread count as in training.

use std::time::Instant;

use pgl_env::{EnvConfig, ObsLayout};
use pgl_learn::q_learner::{NetDims, QLearner};
use pgl_learn::replay::{Episode, EpisodeBatch, EpisodeShape, N_ACTIONS};
use pgl_learn::{Algo, TrainConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn arg(i: usize, default: usize) -> usize {
    std::env::args()
        .nth(i)
        .map(|s| {
            s.parse()
                .unwrap_or_else(|_| panic!("argument {i} must be a count, got {s}"))
        })
        .unwrap_or(default)
}

/// Synthetic episodes of `t` steps with random observations, states, actions and rewards.
fn episodes(b: usize, t: usize, shape: EpisodeShape, rng: &mut ChaCha8Rng) -> Vec<Episode> {
    let (n, od, sd) = (shape.n_agents, shape.obs_dim, shape.state_dim);
    (0..b)
        .map(|_| Episode {
            len: t,
            obs: (0..(t + 1) * n * od)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            state: (0..(t + 1) * sd)
                .map(|_| rng.gen_range(-1.0..1.0))
                .collect(),
            avail: vec![1; (t + 1) * n * N_ACTIONS],
            actions: (0..t * n).map(|_| rng.gen_range(0..7u8)).collect(),
            reward: (0..t).map(|_| rng.gen_range(-1.0..1.0)).collect(),
            terminated: true,
        })
        .collect()
}

fn main() {
    let (b, t, reps) = (arg(1, 128), arg(2, 40), arg(3, 5).max(1));
    let env = EnvConfig {
        neighbours: Some(4),
        agent_id: false,
        ..EnvConfig::default()
    };
    println!(
        "PGL-QMIX update, B = {b} episodes of T = {t} steps, median of {reps} (after one warm-up)"
    );
    println!("| N | obs_dim | state_dim | parameters | update (ms) | ms per UAV | stored episode (KiB) | batch (MiB) |");
    println!("|---|---|---|---|---|---|---|---|");
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for n in [4usize, 8, 16] {
        let l = ObsLayout::of(&env, n);
        let shape = EpisodeShape {
            n_agents: n,
            obs_dim: l.obs_dim,
            state_dim: l.state_dim,
        };
        let eps = episodes(b, t, shape, &mut rng);
        let per_episode = eps[0].obs.len() * 4
            + eps[0].state.len() * 4
            + eps[0].avail.len()
            + eps[0].actions.len()
            + eps[0].reward.len() * 4;
        let refs: Vec<&Episode> = eps.iter().collect();
        let batch = EpisodeBatch::from_episodes(&refs, shape);
        let dims = NetDims {
            n_agents: n,
            obs_dim: l.obs_dim,
            state_dim: l.state_dim,
        };
        let cfg = TrainConfig::default();
        let mut learner = QLearner::new(Algo::PglQmix.spec(), dims, &cfg, 1).expect("learner");
        let mut times = Vec::with_capacity(reps);
        for rep in 0..=reps {
            let t0 = Instant::now();
            let s = learner.update(&batch, 5e-4).expect("update");
            assert!(s.loss.is_finite(), "loss {} at N = {n}", s.loss);
            if rep > 0 {
                times.push(t0.elapsed().as_secs_f64() * 1e3);
            }
        }
        times.sort_by(f64::total_cmp);
        let med = times[times.len() / 2];
        println!(
            "| {n} | {} | {} | {} | {med:.1} | {:.1} | {:.1} | {:.1} |",
            l.obs_dim,
            l.state_dim,
            learner.params.num_scalars(),
            med / n as f64,
            per_episode as f64 / 1024.0,
            (per_episode * b) as f64 / (1024.0 * 1024.0)
        );
    }
}
