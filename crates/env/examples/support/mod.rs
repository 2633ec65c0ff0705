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

/// Uniformly among the available actions of each UAV (`avail`: `[B·N, 7]`, 1.0 = available).
pub fn random_actions(avail: &[f32], rng: &mut ChaCha8Rng, actions: &mut [u8]) {
    for (a, m) in actions.iter_mut().zip(avail.chunks_exact(7)) {
        let count = m.iter().filter(|&&x| x > 0.5).count();
        let mut r = rng.gen_range(0..count.max(1));
        *a = 6;
        for (k, &x) in m.iter().enumerate() {
            if x > 0.5 {
                if r == 0 {
                    *a = k as u8;
                    break;
                }
                r -= 1;
            }
        }
    }
}
