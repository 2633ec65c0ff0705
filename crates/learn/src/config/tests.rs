//! Unit tests of the training configuration: Table 1 defaults, TOML overrides, validation.

use super::*;

/// Pins the paper's Table 1 (and the protocol of its evaluation section).
#[test]
fn defaults_are_table_1() {
    let c = TrainConfig::default();
    assert_eq!(c.algo, Algo::PglQmix);
    assert_eq!(c.grid, 20);
    assert_eq!(c.gamma, 0.99);
    assert_eq!(c.buffer_episodes, 10_000);
    assert_eq!(c.batch_episodes, 128);
    assert_eq!(c.total_steps, 150_000);
    assert_eq!(c.epsilon_min, 0.01);
    assert_eq!(c.lr, 5e-4);
    assert_eq!(c.lstm_hidden, 128);
    assert_eq!(c.fc_hidden, 128);
    assert_eq!(c.eval_interval, 200);
    assert_eq!(c.eval_count, 128);
    assert_eq!(c.grad_clip, 10.0);
    assert_eq!(c.env.max_steps, 200, "Table 1: max episode length");
    assert_eq!(c.env.perception_radius, 3.0);
    assert_eq!(c.env.d_min, 1.0);
    assert_eq!(c.env.world.scenario.n_uavs, 4);
    c.validate().unwrap();
    // Ours, not the paper's: the early-learning schedule (docs/LEARN.md, "Learning early").
    assert_eq!(c.learn_start_episodes, 16);
    assert_eq!(c.min_updates_per_step, 0.005);
    assert_eq!(c.updates_per_episode, 0.25);
}

#[test]
fn toml_overrides_only_named_fields_and_round_trips() {
    let c = TrainConfig::from_toml_str("algo = \"qmix\"\ngrid = 30\ntau = 0.05\n", "test").unwrap();
    assert_eq!(c.algo, Algo::Qmix);
    assert_eq!(c.grid, 30);
    assert_eq!(c.tau, 0.05);
    assert_eq!(c.batch_episodes, 128);
    let back = TrainConfig::from_toml_str(&c.to_toml(), "round trip").unwrap();
    assert_eq!(back, c);
}

#[test]
fn env_config_follows_grid_algo_and_gamma() {
    let c = TrainConfig::from_toml_str(
        "algo = \"no-prior\"\ngrid = 30\ngamma = 0.95\nshaping_gamma = 0.95\n[env]\nmax_steps = 50\n",
        "t",
    )
    .unwrap();
    let e = c.env_config();
    assert_eq!(e.world.map.dims, Dims::cube(30));
    assert!(!e.prior.enabled);
    assert_eq!(e.reward.gamma, 0.95);
    assert_eq!(e.max_steps, 50);
    assert!(TrainConfig::default().env_config().prior.enabled);
    // The shaping discount is its own field (default 1.0, the plain progress reward).
    let c = TrainConfig::from_toml_str("gamma = 0.95\n", "t").unwrap();
    assert_eq!(c.env_config().reward.gamma, 1.0);
    assert!(TrainConfig::from_toml_str("shaping_gamma = 1.5\n", "t").is_err());
}

#[test]
fn every_experiment_file_loads() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&path).unwrap();
            // Sweep files (`pglqmix sweep`, a top-level `[sweep]` table) list runs, not
            // a run's fields.
            let doc: toml::Table = toml::from_str(&text).unwrap();
            if doc.contains_key("sweep") {
                continue;
            }
            TrainConfig::from_toml_str(&text, &path.display().to_string())
                .unwrap_or_else(|e| panic!("{e}"));
            n += 1;
        }
    }
    assert!(n >= 6, "found {n} experiment files in {}", dir.display());
    // The paper's environment really switches our additions off.
    let text = std::fs::read_to_string(dir.join("paper_env_20.toml")).unwrap();
    let e = TrainConfig::from_toml_str(&text, "paper_env_20")
        .unwrap()
        .env_config();
    assert!(!e.mask_blocked_moves && !e.prior.replan_when_lost && !e.prior.move_hint);
    assert!(!e.prior.replan_off_path);
    assert_eq!(e.reward.gamma, 0.99);
}

#[test]
fn unknown_keys_and_bad_values_are_clear_errors() {
    let e = TrainConfig::from_toml_str("gama = 0.9\n", "x.toml").unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("x.toml") && msg.contains("gama"), "{msg}");
    let e = TrainConfig::from_toml_str("gamma = 1.5\n", "x.toml").unwrap_err();
    assert!(
        matches!(e, ConfigError::Invalid { field: "gamma", .. }),
        "{e}"
    );
    let e = TrainConfig::from_toml_str("algo = \"ippo\"\n", "x.toml").unwrap_err();
    assert!(matches!(e, ConfigError::Parse { .. }), "{e}");
}

/// MAPPO sees no prior by default; `env.prior.enabled = true` (or `mappo.prior`) turns it
/// on, and the choice survives the config.toml round trip of a run directory.
#[test]
fn mappo_prior_is_off_by_default_and_switchable() {
    let c = TrainConfig::from_toml_str("algo = \"mappo\"\n", "t").unwrap();
    assert!(!c.env_config().prior.enabled);
    let back = TrainConfig::from_toml_str(&c.to_toml(), "round trip").unwrap();
    assert!(!back.env_config().prior.enabled);
    let on = "algo = \"mappo\"\n[env.prior]\nenabled = true\n";
    let c = TrainConfig::from_toml_str(on, "t").unwrap();
    assert!(c.mappo.prior && c.env_config().prior.enabled);
    let back = TrainConfig::from_toml_str(&c.to_toml(), "round trip").unwrap();
    assert!(back.env_config().prior.enabled);
    let c = TrainConfig::from_toml_str("algo = \"mappo\"\n[mappo]\nprior = true\n", "t").unwrap();
    assert!(c.env_config().prior.enabled);
    // The Q-learners' prior is still their algorithm's.
    let c = TrainConfig::from_toml_str("algo = \"qmix\"\n[mappo]\nprior = true\n", "t").unwrap();
    assert!(!c.env_config().prior.enabled);
    let e = TrainConfig::from_toml_str("[mappo]\nrollout_steps = 15\n", "t").unwrap_err();
    assert!(e.to_string().contains("mappo.rollout_steps"), "{e}");
}

#[test]
fn schedules_are_linear_and_clamped() {
    let c = TrainConfig::default();
    assert_eq!(c.epsilon_at(0), 1.0);
    assert!((c.epsilon_at(25_000) - 0.505).abs() < 1e-6);
    assert_eq!(c.epsilon_at(50_000), 0.01);
    assert_eq!(c.epsilon_at(1_000_000), 0.01);
    assert_eq!(c.lr_at(0), 5e-4);
    assert!((c.lr_at(150_000) - 5e-5).abs() < 1e-9);
    assert!((c.lr_at(300_000) - 5e-5).abs() < 1e-9);
}

#[test]
fn a_bad_lr_names_lr_and_its_value_and_lr_final_follows_lr() {
    for (text, value) in [("lr = -0.001\n", "-0.001"), ("lr = nan\n", "NaN")] {
        let e = TrainConfig::from_toml_str(text, "x.toml").unwrap_err();
        assert!(matches!(e, ConfigError::Invalid { field: "lr", .. }), "{e}");
        let msg = e.to_string();
        assert!(msg.contains("`lr`") && msg.contains(value), "{msg}");
    }
    // The schedule's end defaults to a tenth of lr, so a small lr is valid.
    let c = TrainConfig::from_toml_str("lr = 1e-5\n", "x.toml").unwrap();
    assert_eq!(c.lr_end(), 1e-6);
    // The default's end is exactly the f32 5e-5 (the default run's numbers are unchanged).
    assert_eq!(TrainConfig::default().lr_end(), 5e-5);
    assert_eq!(TrainConfig::default().lr_final, None);
    let e = TrainConfig::from_toml_str("lr = 1e-5\nlr_final = 1e-4\n", "x").unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("`lr_final`") && msg.contains("0.0001"),
        "{msg}"
    );
    // A written lr_final round-trips; an unset one stays unset.
    let c = TrainConfig::from_toml_str("lr_final = 5e-4\n", "x").unwrap();
    assert_eq!(TrainConfig::from_toml_str(&c.to_toml(), "x").unwrap(), c);
    assert!(!TrainConfig::default().to_toml().contains("lr_final"));
}

#[test]
fn settings_the_run_overrides_conflict_unless_equal() {
    let e = TrainConfig::from_toml_str(
        "grid = 20\n[env.world.map.dims]\nnx = 30\nny = 30\nnz = 30\n",
        "x.toml",
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("env.world.map.dims") && msg.contains("30×30×30") && msg.contains("grid = 20"),
        "{msg}"
    );
    TrainConfig::from_toml_str(
        "grid = 30\n[env.world.map.dims]\nnx = 30\nny = 30\nnz = 30\n",
        "x",
    )
    .unwrap();
    let e = TrainConfig::from_toml_str("algo = \"vdn\"\n[env.prior]\nenabled = true\n", "x")
        .unwrap_err();
    assert!(
        e.to_string().contains("env.prior.enabled") && e.to_string().contains("vdn"),
        "{e}"
    );
    let e = TrainConfig::from_toml_str("[env.reward]\ngamma = 0.99\n", "x").unwrap_err();
    assert!(e.to_string().contains("shaping_gamma = 1"), "{e}");
    TrainConfig::from_toml_str("shaping_gamma = 0.99\n[env.reward]\ngamma = 0.99\n", "x").unwrap();
    // A run directory's config.toml from before this check (20³ dims beside grid = 30)
    // still loads as a run file.
    let old = "grid = 30\n[env.world.map.dims]\nnx = 20\nny = 20\nnz = 20\n";
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("config.toml");
    std::fs::write(&p, old).unwrap();
    let c = TrainConfig::from_run_file(&p).unwrap();
    assert_eq!(c.env.world.map.dims, Dims::cube(30));
}

#[test]
fn run_files_without_later_fields_get_the_values_they_were_made_with() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("config.toml");
    std::fs::write(&p, "grid = 20\nbatch_episodes = 64\n").unwrap();
    let old = TrainConfig::from_run_file(&p).unwrap();
    assert_eq!(old.learn_start_episodes, 64);
    assert_eq!(old.min_updates_per_step, 0.0);
    assert_eq!(old.env.prior.replan_by, pgl_env::ReplanBy::Astar);
    assert!(!old.env.give_way_hint);
    // A file of today's build keeps its own values, and an experiment file its defaults.
    let now = TrainConfig::default();
    std::fs::write(&p, now.to_toml()).unwrap();
    let back = TrainConfig::from_run_file(&p).unwrap();
    assert_eq!(back.learn_start_episodes, now.learn_start_episodes);
    assert_eq!(back.min_updates_per_step, now.min_updates_per_step);
    assert_eq!(back.env.prior.replan_by, pgl_env::ReplanBy::Field);
    assert!(back.env.give_way_hint);
    let exp = TrainConfig::from_toml_str("grid = 20\n", "x").unwrap();
    assert_eq!(exp.env.prior.replan_by, pgl_env::ReplanBy::Field);
    assert!(exp.env.give_way_hint);
    assert_eq!(exp.learn_start_episodes, 16);
}

#[test]
fn config_toml_has_no_f32_noise_and_round_trips() {
    let c = TrainConfig {
        grid: 30,
        tau: 0.007,
        ..TrainConfig::default()
    };
    let text = c.to_toml();
    assert!(text.contains("\ngamma = 0.99\n"), "{text}");
    assert!(text.contains("\ntau = 0.007\n"), "{text}");
    assert!(!text.contains("00000"), "{text}");
    let back = TrainConfig::from_toml_str(&text, "round trip").unwrap();
    assert_eq!(back, c.resolved());
}
