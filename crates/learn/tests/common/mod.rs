//! Helpers shared by the end-to-end learning tests.
#![allow(dead_code)] // each test binary uses a part of these helpers

use pgl_env::{BatchEnv, Outcome};
use pgl_learn::evaluate::Evaluator;
use pgl_learn::rundir::MetricsRow;
use pgl_learn::TrainConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Success rate of uniformly random actions on the run's evaluation suite.
pub fn random_success(cfg: &TrainConfig) -> f64 {
    let env_cfg = cfg.env_config();
    let suite = Evaluator::suite_for(&env_cfg, cfg.grid, cfg.eval_seed, cfg.eval_count);
    let mut env = BatchEnv::new_eval(&env_cfg, suite.instances().unwrap()).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut actions = vec![0u8; env.n_envs() * env.n_agents()];
    while !env.all_done() {
        actions.iter_mut().for_each(|a| *a = rng.gen_range(0..7));
        env.step(&actions).unwrap();
    }
    let stats = env.drain_episodes();
    stats
        .iter()
        .filter(|s| s.outcome == Outcome::Success)
        .count() as f64
        / stats.len() as f64
}

/// Everything of a metrics row that must not depend on interruptions (all but the wall times).
pub fn resume_key(r: &MetricsRow) -> String {
    let mut r = r.clone();
    r.wall_s = 0.0;
    r.eval_wall_s = 0.0;
    r.to_csv()
}
