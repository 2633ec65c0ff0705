//! Resume equals uninterrupted: a run stopped in the middle of episodes (Ctrl-C path: the stop
//! flag) and continued with `Trainer::resume` writes the same metrics rows, every column but the
//! wall times, as the same run without interruption. Also: a saved checkpoint loads back into a
//! network with identical outputs.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};

use common::resume_key;
use pgl_learn::checkpoint;
use pgl_learn::q_learner::{NetDims, QLearner};
use pgl_learn::rundir::read_metrics;
use pgl_learn::trainer::{Event, Trainer};
use pgl_learn::{Algo, TrainConfig};

const SMALL: &str = r#"
grid = 6
seed = 5
total_steps = 2_400
buffer_episodes = 300
batch_episodes = 8
epsilon_anneal_steps = 1_500
updates_per_episode = 1.0
eval_interval = 400
eval_count = 12
n_envs = 4
lstm_hidden = 16
fc_hidden = 16
gru_hidden = 16
qmix_embed = 8
hypernet_hidden = 8
checkpoint_interval = 1_000

[env]
max_steps = 20

[env.world.scenario]
n_uavs = 2
min_start_target_dist = 3.0
"#;

fn check_algo(algo: Algo) {
    let mut cfg = TrainConfig::from_toml_str(SMALL, "small").unwrap();
    cfg.algo = algo;
    check(cfg);
}

fn check(cfg: TrainConfig) {
    let algo = cfg.algo;
    let dir = tempfile::tempdir().unwrap();

    let straight = dir.path().join("straight");
    let mut t = Trainer::create(&cfg, &straight).unwrap();
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    let want: Vec<String> = read_metrics(&straight)
        .unwrap()
        .iter()
        .map(resume_key)
        .collect();
    assert_eq!(want.len(), 6);

    // Stop at a step that is neither an evaluation nor a checkpoint boundary.
    let cut = dir.path().join("cut");
    let stop = AtomicBool::new(false);
    let mut t = Trainer::create(&cfg, &cut).unwrap();
    let s = t
        .run(&stop, &mut |ev| {
            if let Event::Step(p) = ev {
                if p.env_steps >= 1_300 {
                    stop.store(true, Ordering::Relaxed);
                }
            }
        })
        .unwrap();
    assert!(!s.finished);
    assert_eq!(s.env_steps, 1_300);
    drop(t);
    let mut t = Trainer::resume(&cut).unwrap();
    let s = t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert!(s.finished);
    let got: Vec<String> = read_metrics(&cut).unwrap().iter().map(resume_key).collect();
    assert_eq!(
        got, want,
        "{algo}: resumed run differs from the uninterrupted one"
    );

    // save → load → same outputs.
    let ck = cut.join("checkpoints").join("last");
    let cfg2 = checkpoint::load_config(&ck).unwrap();
    // config.toml holds the env the run used (the algo set above switched the prior).
    assert_eq!(cfg2, cfg.clone().resolved());
    let dims = t.learner().dims;
    let mut fresh = QLearner::new(algo.spec(), dims, &cfg, 999).unwrap();
    checkpoint::load_weights(&ck, &mut fresh).unwrap();
    assert_eq!(fresh.params.values(), t.learner().params.values());
    assert_eq!(fresh.target.values(), t.learner().target.values());
    let obs: Vec<f32> = (0..dims.n_agents * dims.obs_dim)
        .map(|k| (k % 5) as f32 * 0.1)
        .collect();
    let (mut s1, mut s2) = (
        fresh.initial_state(dims.n_agents),
        t.learner().initial_state(dims.n_agents),
    );
    let mut sc = Vec::new();
    assert_eq!(
        fresh.act_q(&obs, &mut s1, &mut sc).unwrap(),
        t.learner().act_q(&obs, &mut s2, &mut sc).unwrap()
    );
    let _: NetDims = dims;
}

#[test]
fn resume_equals_uninterrupted_for_pgl_qmix() {
    check_algo(Algo::PglQmix);
}

#[test]
fn resume_equals_uninterrupted_for_qmix() {
    check_algo(Algo::Qmix);
}

/// The early-learning schedule (a growing batch from 2 episodes, a per-step floor on the
/// update count) resumes exactly too: its top-up state lives in the checkpoint.
#[test]
fn resume_equals_uninterrupted_with_the_early_schedule() {
    let mut cfg = TrainConfig::from_toml_str(SMALL, "small").unwrap();
    cfg.learn_start_episodes = 2;
    cfg.updates_per_episode = 0.25;
    cfg.min_updates_per_step = 0.02;
    check(cfg);
}
