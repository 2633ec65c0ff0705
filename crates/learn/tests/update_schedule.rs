//! When the learner updates: `learn_start_episodes` (the batch grows to `batch_episodes` from
//! that many episodes), `updates_per_episode` and the per-step floor `min_updates_per_step`,
//! counted from the `updates` and `episodes` columns of metrics.csv.

use std::sync::atomic::AtomicBool;

use pgl_learn::rundir::{read_metrics, MetricsRow};
use pgl_learn::trainer::Trainer;
use pgl_learn::TrainConfig;

const SMALL: &str = r#"
grid = 6
seed = 3
total_steps = 1_200
buffer_episodes = 300
batch_episodes = 8
epsilon_anneal_steps = 1_000
eval_interval = 200
eval_count = 4
n_envs = 4
lstm_hidden = 8
fc_hidden = 8
gru_hidden = 8
qmix_embed = 4
hypernet_hidden = 4

[env]
max_steps = 20

[env.world.scenario]
n_uavs = 2
min_start_target_dist = 3.0
"#;

fn run_rows(extra: &str) -> Vec<MetricsRow> {
    let cfg = TrainConfig::from_toml_str(&format!("{extra}\n{SMALL}"), "small").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("run");
    Trainer::create(&cfg, &root)
        .unwrap()
        .run(&AtomicBool::new(false), &mut |_| {})
        .unwrap();
    read_metrics(&root).unwrap()
}

#[test]
fn updates_start_at_learn_start_episodes_with_a_growing_batch() {
    // One update per episode; the first `learn_start_episodes − 1` episodes owe updates that
    // are dropped, every later episode makes one.
    // Above the batch size (8) the start is the batch size: PyMARL's rule.
    for (start, dropped) in [(8u64, 7u64), (50, 7), (2, 1), (1, 0)] {
        let rows = run_rows(&format!(
            "learn_start_episodes = {start}\nupdates_per_episode = 1.0\nmin_updates_per_step = 0.0"
        ));
        assert_eq!(rows.len(), 6);
        for r in &rows {
            assert_eq!(
                r.updates,
                r.episodes.saturating_sub(dropped),
                "learn_start_episodes {start} at {} steps",
                r.env_steps
            );
        }
        assert!(
            rows.last().unwrap().episodes > 8,
            "the run must outlast the start"
        );
    }
}

#[test]
fn the_per_step_floor_bounds_the_update_count_from_below() {
    // No updates per episode: only the floor owes updates, 0.05 per environment step. The
    // owed updates before the first episode ends (at most 4 envs × 20 steps × 0.05 = 4) are
    // dropped because the buffer is empty.
    let rows = run_rows(
        "learn_start_episodes = 1\nupdates_per_episode = 0.0\nmin_updates_per_step = 0.05",
    );
    for r in &rows {
        let floor = (0.05 * r.env_steps as f64).floor() as u64;
        assert!(
            r.updates <= floor && r.updates + 4 >= floor,
            "{} updates at {} steps, floor {floor}",
            r.updates,
            r.env_steps
        );
    }
    assert_eq!(rows.last().unwrap().env_steps, 1_200);
    // With both: the total owed is the larger of the two rates' totals, never their sum.
    let both = run_rows(
        "learn_start_episodes = 1\nupdates_per_episode = 1.0\nmin_updates_per_step = 0.05",
    );
    let last = both.last().unwrap();
    let owed = (last.episodes as f64).max(0.05 * last.env_steps as f64);
    assert!(
        (last.updates as f64) <= owed + 1e-9 && last.updates as f64 + 5.0 >= owed,
        "{} updates, {} episodes, {} steps",
        last.updates,
        last.episodes,
        last.env_steps
    );
    // Without the floor, updates are exactly the per-episode rule.
    let plain =
        run_rows("learn_start_episodes = 1\nupdates_per_episode = 1.0\nmin_updates_per_step = 0.0");
    let last = plain.last().unwrap();
    assert_eq!(last.updates, last.episodes);
}

#[test]
fn schedule_fields_are_validated_with_their_names() {
    for (text, field) in [
        ("learn_start_episodes = 0", "learn_start_episodes"),
        ("min_updates_per_step = -1.0", "min_updates_per_step"),
        ("min_updates_per_step = nan", "min_updates_per_step"),
    ] {
        let e = TrainConfig::from_toml_str(text, "x.toml").unwrap_err();
        assert!(e.to_string().contains(field), "{text}: {e}");
    }
}
