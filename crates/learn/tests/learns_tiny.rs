//! End to end: PGL-QMIX trained from scratch on a 6³ world (default obstacle mix, one UAV, 30
//! steps) must end with a greedy success rate on the held-out evaluation suite far above a
//! uniformly random policy's on the same suite. The whole pipeline runs: training-map stream,
//! rollout, replay, learner, batched evaluation, run directory, checkpoints, and
//! `evaluate_checkpoint` on the best weights. A second test trains PGL-QMIX on two UAVs with
//! `experiments/tiny2.toml`, the multi-agent path end to end.

use std::sync::atomic::AtomicBool;

mod common;

use common::random_success;
use pgl_learn::evaluate::evaluate_checkpoint;
use pgl_learn::rundir::read_metrics;
use pgl_learn::trainer::Trainer;
use pgl_learn::TrainConfig;

const TINY: &str = r#"
grid = 6
seed = 3
total_steps = 12_000
buffer_episodes = 2_000
batch_episodes = 32
epsilon_anneal_steps = 8_000
updates_per_episode = 2.0
lr_final = 5e-4
eval_interval = 2_000
eval_count = 64
lstm_hidden = 64
fc_hidden = 64
checkpoint_interval = 6_000

[env]
max_steps = 30

[env.world.scenario]
n_uavs = 1
min_start_target_dist = 3.0
"#;

#[test]
fn pgl_qmix_learns_a_tiny_world() {
    let cfg = TrainConfig::from_toml_str(TINY, "tiny").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("run");
    let mut trainer = Trainer::create(&cfg, &root).unwrap();
    let summary = trainer.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert!(summary.finished);
    let rows = read_metrics(&root).unwrap();
    assert_eq!(rows.len(), (cfg.total_steps / cfg.eval_interval) as usize);
    let random = random_success(&cfg);
    let best = summary.best_eval.clone().unwrap();
    let last = summary.last_eval.clone().unwrap();
    eprintln!(
        "random {random:.3} | last {:.3} | best {:.3} at {} | wall {:.1}s (rollout {:.1}, update {:.1}, eval {:.1})",
        last.eval_success_rate, best.eval_success_rate, best.env_steps, summary.wall_s,
        summary.time_rollout_s, summary.time_update_s, summary.time_eval_s
    );
    for r in &rows {
        eprintln!("{}", r.to_csv());
    }
    // The learned greedy policy must beat random by a wide margin, at the end of training.
    assert!(
        last.eval_success_rate >= (random + 0.25).max(0.3),
        "final greedy success {:.3} vs random {random:.3}",
        last.eval_success_rate
    );
    // The best checkpoint re-evaluates to the success rate recorded for it.
    let (r, file) = evaluate_checkpoint(&root, None, None).unwrap();
    assert_eq!(file.episodes.len(), cfg.eval_count);
    // (metrics.csv keeps 5 decimals, so compare to that precision.)
    assert!(
        (r.success_rate - best.eval_success_rate).abs() < 1e-4,
        "re-evaluated {} vs recorded {}",
        r.success_rate,
        best.eval_success_rate
    );
}

/// The committed two-UAV experiment file, so the test and `experiments/tiny2.toml` cannot drift.
const TINY2: &str = include_str!("../../../experiments/tiny2.toml");

#[test]
fn pgl_qmix_learns_two_uavs() {
    let mut cfg = TrainConfig::from_toml_str(TINY2, "experiments/tiny2.toml").unwrap();
    assert_eq!(cfg.env.world.scenario.n_uavs, 2);
    assert_eq!(cfg.algo, "pgl-qmix".parse().unwrap());
    // The first 6,000 of the experiment's 8,000 steps keep the test well under a minute.
    cfg.total_steps = 6_000;
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("run");
    let mut trainer = Trainer::create(&cfg, &root).unwrap();
    let summary = trainer.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert!(summary.finished);
    let random = random_success(&cfg);
    let last = summary.last_eval.clone().unwrap();
    eprintln!(
        "two UAVs: random {random:.3} | last {:.3} | best {:.3} | wall {:.1}s",
        last.eval_success_rate,
        summary.best_eval.as_ref().unwrap().eval_success_rate,
        summary.wall_s
    );
    for r in read_metrics(&root).unwrap() {
        eprintln!("{}", r.to_csv());
    }
    // Seed 3 reaches 93.8% at 6,000 steps (best evaluation 95.3%; experiments/tiny2.toml); random
    // succeeds on none of the 64 maps.
    // The bar is well below that, so the test checks "learns", not a tuned figure.
    assert!(
        last.eval_success_rate >= (random + 0.5).max(0.6),
        "final two-UAV greedy success {:.3} vs random {random:.3}",
        last.eval_success_rate
    );
    // The best checkpoint re-evaluates to its recorded success (two UAVs: batched evaluation
    // with episodes ending at different steps).
    let best = summary.best_eval.clone().unwrap();
    let (r, file) = evaluate_checkpoint(&root, None, None).unwrap();
    assert_eq!(file.episodes.len(), cfg.eval_count);
    assert!((r.success_rate - best.eval_success_rate).abs() < 1e-4);
}
