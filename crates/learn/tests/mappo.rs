//! MAPPO end to end: the two-UAV tiny world (`experiments/mappo_tiny2.toml`) is learned far
//! above a random policy, the best checkpoint re-evaluates to its recorded success through
//! `pglqmix eval`'s path, and a run stopped mid-training and resumed writes the same metrics
//! rows (every column but the wall times) as the uninterrupted run, for the GRU and the LSTM
//! cell; a saved checkpoint loads back into a learner with identical outputs.

mod common;

use std::sync::atomic::{AtomicBool, Ordering};

use common::{random_success, resume_key};
use pgl_learn::evaluate::{evaluate_checkpoint, GreedyActor};
use pgl_learn::launch::AnyTrainer;
use pgl_learn::mappo::{checkpoint, CellKind, MappoLearner, MappoTrainer};
use pgl_learn::rundir::read_metrics;
use pgl_learn::trainer::Event;
use pgl_learn::{Algo, TrainConfig};

const TINY2: &str = include_str!("../../../experiments/mappo_tiny2.toml");

#[test]
fn mappo_learns_two_uavs() {
    let cfg = TrainConfig::from_toml_str(TINY2, "experiments/mappo_tiny2.toml").unwrap();
    assert_eq!(cfg.algo, Algo::Mappo);
    assert!(
        !cfg.env_config().prior.enabled,
        "the paper's MAPPO sees no prior"
    );
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("run");
    let mut t = AnyTrainer::create(&cfg, &root).unwrap();
    let summary = t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert!(summary.finished);
    let rows = read_metrics(&root).unwrap();
    assert_eq!(rows.len(), (cfg.total_steps / cfg.eval_interval) as usize);
    let random = random_success(&cfg);
    let last = summary.last_eval.clone().unwrap();
    for r in &rows {
        eprintln!("{}", r.to_csv());
    }
    eprintln!(
        "MAPPO two UAVs: random {random:.3} | last {:.3} | wall {:.1}s",
        last.eval_success_rate, summary.wall_s
    );
    // Seed 3 ends at 89.1% (best 92.2%; experiments/mappo_tiny2.toml); random: 0%.
    assert!(
        last.eval_success_rate >= (random + 0.5).max(0.6),
        "final greedy success {:.3} vs random {random:.3}",
        last.eval_success_rate
    );
    let best = summary.best_eval.clone().unwrap();
    let (r, file) = evaluate_checkpoint(&root, None, None).unwrap();
    assert_eq!(file.episodes.len(), cfg.eval_count);
    assert_eq!(file.algo, "mappo");
    assert!((r.success_rate - best.eval_success_rate).abs() < 1e-4);
}

const SMALL: &str = r#"
algo = "mappo"
grid = 6
seed = 5
total_steps = 2_400
eval_interval = 400
eval_count = 12
n_envs = 4
checkpoint_interval = 1_000

[env]
max_steps = 20

[env.world.scenario]
n_uavs = 2
min_start_target_dist = 3.0

[mappo]
rollout_steps = 20
hidden = 16
"#;

fn check_resume(cell: CellKind) {
    let mut cfg = TrainConfig::from_toml_str(SMALL, "small").unwrap();
    cfg.mappo.cell = cell;
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight");
    let mut t = MappoTrainer::create(&cfg, &straight).unwrap();
    t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    let want: Vec<String> = read_metrics(&straight)
        .unwrap()
        .iter()
        .map(resume_key)
        .collect();
    assert_eq!(want.len(), 6);

    // Raise the stop flag at a step that is neither an evaluation nor a checkpoint boundary;
    // the loop stops at the end of that rollout (80 transitions each).
    let cut = dir.path().join("cut");
    let stop = AtomicBool::new(false);
    let mut t = AnyTrainer::create(&cfg, &cut).unwrap();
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
    assert_eq!(s.env_steps, 1_360);
    drop(t);
    let mut t = AnyTrainer::resume(&cut).unwrap();
    let s = t.run(&AtomicBool::new(false), &mut |_| {}).unwrap();
    assert!(s.finished);
    let got: Vec<String> = read_metrics(&cut).unwrap().iter().map(resume_key).collect();
    assert_eq!(
        got, want,
        "{cell:?}: resumed run differs from the uninterrupted one"
    );

    // save → load → same weights, value statistics and outputs.
    let AnyTrainer::Mappo(t) = t else {
        panic!("a MAPPO run resumed as a Q-learner run")
    };
    let ck = cut.join("checkpoints").join("last");
    let cfg2 = pgl_learn::checkpoint::load_config(&ck).unwrap();
    assert_eq!(cfg2, cfg);
    let l = t.learner();
    let mut fresh = MappoLearner::new(&cfg, l.dims, 999).unwrap();
    checkpoint::load_weights(&ck, &mut fresh).unwrap();
    assert_eq!(fresh.actor_ps.values(), l.actor_ps.values());
    assert_eq!(fresh.critic_ps.values(), l.critic_ps.values());
    assert_eq!(fresh.actor_opt.m, l.actor_opt.m);
    assert_eq!(fresh.value_norm, l.value_norm);
    let obs: Vec<f32> = (0..l.dims.n_agents * l.dims.obs_dim)
        .map(|k| (k % 5) as f32 * 0.1)
        .collect();
    let n = l.dims.n_agents;
    let (mut s1, mut s2) = (fresh.initial_state(n), l.initial_state(n));
    let mut sc = Vec::new();
    assert_eq!(
        fresh.act_scores(&obs, &mut s1, &mut sc).unwrap(),
        l.act_scores(&obs, &mut s2, &mut sc).unwrap()
    );
}

#[test]
fn mappo_resume_equals_uninterrupted_gru() {
    check_resume(CellKind::Gru);
}

#[test]
fn mappo_resume_equals_uninterrupted_lstm() {
    check_resume(CellKind::Lstm);
}
