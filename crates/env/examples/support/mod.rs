//! The action policies of the stepping examples (`env_timing`, `stepping_ab`).

use pgl_env::BatchEnv;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The next node of each UAV's reference path with probability 0.9, else a random action.
pub fn guided_actions(env: &BatchEnv, rng: &mut ChaCha8Rng, actions: &mut [u8]) {
    let n = env.n_agents();
    for (k, e) in env.envs().iter().enumerate() {
        for (i, &p) in e.positions().iter().enumerate() {
            let path = e.reference_path(i);
            let j = path.iter().position(|&q| q == p);
            let next = j.and_then(|j| path.get(j + 1)).copied().unwrap_or(p);
            let a = pgl_env::Action::between(p, next).map_or(6, |a| a as u8);
            actions[k * n + i] = if rng.gen_bool(0.9) {
                a
            } else {
                rng.gen_range(0..7)
            };
        }
    }
}

/// Uniformly among the available actions of each UAV (`avail`: `[B·N, 7]`, 1.0 = available),
/// as `pglqmix_env.VecEnv.random_actions` draws them.
pub fn random_actions(avail: &[f32], rng: &mut ChaCha8Rng, actions: &mut [u8]) {
    pgl_env::random_available_actions(avail, rng, actions);
}
