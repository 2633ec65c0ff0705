//! Warm starts (`train --init-weights DIR`, `init_weights` in a config): the new run's agent
//! network starts as the source's, the mixer is copied only where its shapes fit (another N
//! leaves it fresh), the run directory records the source, and every misuse is one clear error
//! that leaves no run directory behind.

mod harness;

use std::path::Path;

use harness::{assert_clean_error, assert_ok, pglqmix, stderr, TINY};
use pgl_nn::io::read_safetensors;

/// TINY with the N-independent observation (2 nearest neighbours, no agent id) and `n` UAVs.
fn tiny_knn(n: usize) -> String {
    TINY.replace("[env]\n", "[env]\nneighbours = 2\nagent_id = false\n")
        .replace("n_uavs = 1", &format!("n_uavs = {n}"))
}

fn write(dir: &Path, name: &str, text: &str) {
    std::fs::write(dir.join(name), text).unwrap();
}

/// The named tensors of a safetensors file.
fn tensors(path: &Path) -> Vec<(String, Vec<f32>)> {
    read_safetensors(path)
        .unwrap()
        .0
        .into_iter()
        .filter(|t| !t.name.starts_with("optim."))
        .map(|t| (t.name.clone(), t.as_f32().unwrap().to_vec()))
        .collect()
}

fn get<'a>(ts: &'a [(String, Vec<f32>)], name: &str) -> &'a [f32] {
    &ts.iter().find(|(n, _)| n == name).unwrap().1
}

/// Trains the source run `src` (two UAVs, `two.toml`) in `dir`.
fn train_source(dir: &Path) {
    write(dir, "two.toml", &tiny_knn(2));
    assert_ok(&pglqmix(
        &["train", "--config", "two.toml", "--out", "src", "--quiet"],
        dir,
    ));
}

#[test]
fn a_warm_start_copies_the_agent_and_the_mixer_where_it_fits() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    train_source(dir);
    assert_ok(&pglqmix(
        &[
            "export-weights",
            "--checkpoint",
            "src",
            "--which",
            "last",
            "--out",
            "w",
        ],
        dir,
    ));
    let src = tensors(&dir.join("w/model.safetensors"));

    // A run whose learner never updates (it would need 50 episodes first): its final
    // checkpoint holds exactly the parameters it started from.
    let frozen = format!(
        "learn_start_episodes = 50\nmin_updates_per_step = 0.0\n{}",
        tiny_knn(2)
    );
    write(dir, "frozen.toml", &frozen);
    let o = pglqmix(
        &[
            "train",
            "--config",
            "frozen.toml",
            "--init-weights",
            "w",
            "--out",
            "same",
            "--quiet",
        ],
        dir,
    );
    assert_ok(&o);
    assert!(
        stderr(&o).contains("warm start from w") && stderr(&o).contains("mixer copied"),
        "{}",
        stderr(&o)
    );
    let init: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("same/init.json")).unwrap())
            .unwrap();
    assert_eq!(init["source_n_uavs"], 2);
    assert_eq!(init["mixer_copied"], true);
    assert_eq!(init["model_fnv1a"].as_str().unwrap().len(), 16);
    let cfg = std::fs::read_to_string(dir.join("same/config.toml")).unwrap();
    assert!(cfg.contains("init_weights = \"w\""), "{cfg}");
    let same = tensors(&dir.join("same/checkpoints/last/model.safetensors"));
    let summary = std::fs::read_to_string(dir.join("same/summary.json")).unwrap();
    assert!(summary.contains("\"updates\": 0"), "{summary}");
    for (name, v) in &src {
        assert_eq!(get(&same, name), &v[..], "{name} was not copied");
    }

    // Four UAVs: the agent network is the same, the mixer reads a larger state and stays fresh.
    write(
        dir,
        "four.toml",
        &frozen.replace("n_uavs = 2", "n_uavs = 4"),
    );
    let o = pglqmix(
        &[
            "train",
            "--config",
            "four.toml",
            "--init-weights",
            "src",
            "--out",
            "four",
            "--quiet",
        ],
        dir,
    );
    assert_ok(&o);
    assert!(stderr(&o).contains("mixer fresh"), "{}", stderr(&o));
    let four = tensors(&dir.join("four/checkpoints/last/model.safetensors"));
    let mut agent = 0;
    for (name, v) in &src {
        if name.starts_with("agent.") {
            assert_eq!(get(&four, name), &v[..], "{name} was not copied");
            agent += 1;
        } else if let Some((_, w)) = four.iter().find(|(n, _)| n == name) {
            assert!(w.len() != v.len() || w != v, "{name} was copied");
        }
    }
    assert!(agent > 0);
    let init = std::fs::read_to_string(dir.join("four/init.json")).unwrap();
    assert!(init.contains("\"mixer_copied\": false"), "{init}");
}

#[test]
fn bad_warm_starts_are_clear_errors_and_leave_no_run() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    train_source(dir);
    let run = |cfg: &str, init: &str, out: &str| {
        pglqmix(
            &[
                "train",
                "--config",
                cfg,
                "--init-weights",
                init,
                "--out",
                out,
                "--quiet",
            ],
            dir,
        )
    };
    // Not there.
    let o = run("two.toml", "nowhere", "a");
    assert_clean_error(&o, &["`init_weights`", "nowhere", "not a directory"]);
    // A directory without a checkpoint.
    std::fs::create_dir_all(dir.join("empty")).unwrap();
    let o = run("two.toml", "empty", "b");
    assert_clean_error(&o, &["`init_weights`", "empty", "neither a checkpoint"]);
    // Another observation layout: the agent's first layer does not fit.
    write(dir, "three.toml", &TINY.replace("n_uavs = 1", "n_uavs = 3"));
    let o = run("three.toml", "src", "c");
    assert_clean_error(&o, &["`init_weights`", "agent.fc1", "observation layouts"]);
    // Another architecture.
    let o = pglqmix(
        &[
            "train",
            "--config",
            "two.toml",
            "--algo",
            "no-ilstm",
            "--init-weights",
            "src",
            "--out",
            "d",
            "--quiet",
        ],
        dir,
    );
    assert_clean_error(&o, &["`init_weights`", "no tensor", "another architecture"]);
    // MAPPO has no warm start.
    let o = pglqmix(
        &[
            "train",
            "--config",
            "two.toml",
            "--algo",
            "mappo",
            "--init-weights",
            "src",
            "--out",
            "e",
            "--quiet",
        ],
        dir,
    );
    assert_clean_error(&o, &["`init_weights`", "not mappo"]);
    for d in ["a", "b", "c", "d", "e"] {
        assert!(!dir.join(d).exists(), "a failed warm start left {d}/");
    }
    // --resume takes the run's own checkpoint; --init-weights beside it is refused by clap.
    let o = pglqmix(&["train", "--resume", "src", "--init-weights", "src"], dir);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}
