//! Multi-UAV consistency checks of the learner's data flow (rollout → replay → learner, and the
//! batched evaluation) with N = 2: the row-ordering and layout bugs that a one-UAV run cannot
//! show, because with one UAV the orders `[B, N]` and `[N, B]` coincide. They were written to
//! test the hypothesis that a layout bug keeps two-UAV runs from learning; they pass, which
//! rules it out (see docs/LEARN.md, "Known limits").

use pgl_env::{BatchEnv, Suite};
use pgl_learn::evaluate::Evaluator;
use pgl_learn::q_learner::{NetDims, QLearner};
use pgl_learn::rollout::Rollout;
use pgl_learn::{Algo, Episode, EpisodeBatch, EpisodeShape, TrainConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn two_uav_config(algo: Algo, hidden: usize, max_steps: usize) -> TrainConfig {
    let mut c = TrainConfig::from_toml_str(
        &format!(
            "grid = 6\nlstm_hidden = {hidden}\nfc_hidden = {hidden}\ngru_hidden = {hidden}\n\
             qmix_embed = 4\nhypernet_hidden = 4\ngrad_clip = 1e9\n[env]\nmax_steps = {max_steps}\n\
             [env.world.scenario]\nn_uavs = 2\nmin_start_target_dist = 3.0\n"
        ),
        "test",
    )
    .unwrap();
    c.algo = algo;
    c
}

fn dims(c: &TrainConfig) -> NetDims {
    let env = BatchEnv::new_train(&c.env_config(), 1, 5).unwrap();
    NetDims {
        n_agents: env.n_agents(),
        obs_dim: env.obs_dim(),
        state_dim: env.state_dim(),
    }
}

/// A few finished two-UAV episodes of different lengths from an exploring rollout.
fn episodes(c: &TrainConfig, l: &QLearner) -> (Vec<Episode>, EpisodeShape) {
    let mut ro = Rollout::new(&c.env_config(), 4, 11, l).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut eps = Vec::new();
    while eps.len() < 6 {
        eps.extend(ro.step(l, 0.7, &mut rng).unwrap().episodes);
    }
    (eps, ro.shape())
}

/// Greedy evaluation of 64 two-UAV episodes in one batch (128 agent rows, so the recurrent
/// step splits its rows over threads, and rows are compacted as episodes end) gives the same
/// trajectories as every episode alone.
#[test]
fn batched_evaluation_equals_one_episode_at_a_time() {
    for algo in [Algo::PglQmix, Algo::Vdn] {
        let c = two_uav_config(algo, 64, 30);
        let ec = c.env_config();
        let inst = Suite::with_world(6, 7, 64, ec.world.clone())
            .instances()
            .unwrap();
        let mut ev = Evaluator::new(&ec, inst.clone()).unwrap();
        let l = QLearner::new(c.algo.spec(), dims(&c), &c, 3).unwrap();
        ev.run(&l).unwrap();
        let all = ev.trajectories();
        for (k, i) in inst.into_iter().enumerate() {
            let mut one = Evaluator::new(&ec, vec![i]).unwrap();
            one.run(&l).unwrap();
            assert_eq!(
                one.trajectories()[0].paths,
                all[k].paths,
                "{algo}: episode {k}"
            );
        }
    }
}

/// The loss of a batch is the mask-weighted mean of its episodes' losses, whatever their
/// order: no mixing of episodes or agents across the batch in the agent, the mixers, the
/// double-Q target or the masks.
#[test]
fn batch_loss_is_the_weighted_mean_of_episode_losses() {
    for algo in Algo::ALL {
        let c = two_uav_config(algo, 16, 12);
        let d = dims(&c);
        let fresh = || QLearner::new(c.algo.spec(), d, &c, 3).unwrap();
        let (eps, shape) = episodes(&c, &fresh());
        let refs: Vec<&Episode> = eps.iter().collect();
        let loss = |b: &[&Episode]| {
            fresh()
                .update(&EpisodeBatch::from_episodes(b, shape), 0.0)
                .unwrap()
                .loss
        };
        let full = loss(&refs);
        let mut rev = refs.clone();
        rev.reverse();
        let (mut num, mut den) = (0.0, 0.0);
        for e in &refs {
            num += loss(&[e]) * e.len as f32;
            den += e.len as f32;
        }
        assert!(
            (full - num / den).abs() < 1e-3 * (1.0 + full.abs()),
            "{algo}: batch {full} vs per-episode {}",
            num / den
        );
        let full_rev = loss(&rev);
        assert!(
            (full - full_rev).abs() < 1e-3 * (1.0 + full.abs()),
            "{algo}: {full} vs reversed {full_rev}"
        );
    }
}

/// The parameter gradients of a whole two-UAV update (agent, mixer, double-Q target, masks)
/// match central differences of its loss.
#[test]
fn update_gradients_match_finite_differences() {
    for algo in Algo::ALL {
        let c = two_uav_config(algo, 8, 8);
        let d = dims(&c);
        let (eps, shape) = episodes(&c, &QLearner::new(c.algo.spec(), d, &c, 3).unwrap());
        let refs: Vec<&Episode> = eps.iter().collect();
        let batch = EpisodeBatch::from_episodes(&refs, shape);
        let mut l = QLearner::new(c.algo.spec(), d, &c, 3).unwrap();
        let base = l.params.values().to_vec();
        l.update(&batch, 0.0).unwrap();
        let grads = l.params.grads().to_vec();
        assert!(grads.iter().any(|&g| g != 0.0), "{algo}: zero gradient");
        let loss_at = |v: &[f32]| {
            let mut m = QLearner::new(c.algo.spec(), d, &c, 3).unwrap();
            m.params.values_mut().copy_from_slice(v);
            m.update(&batch, 0.0).unwrap().loss as f64
        };
        let mut bad = Vec::new();
        for k in (0..grads.len()).step_by(grads.len() / 40 + 1) {
            let e = 3e-3;
            let (mut vp, mut vm) = (base.clone(), base.clone());
            vp[k] += e;
            vm[k] -= e;
            let fd = (loss_at(&vp) - loss_at(&vm)) / (2.0 * e as f64);
            if (fd - grads[k] as f64).abs() > 5e-2 * (1.0 + fd.abs()) {
                bad.push((k, grads[k], fd));
            }
        }
        // One miss is tolerated: a double-Q argmax or ReLU kink can sit inside ±e.
        assert!(bad.len() <= 1, "{algo}: {bad:?}");
    }
}
