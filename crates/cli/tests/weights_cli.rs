//! `pglqmix export-weights` and evaluation with another number of UAVs than trained: a
//! weights-only checkpoint scores exactly like the checkpoint it came from, a run trained on an
//! observation that does not depend on N runs on suites of other N (and its trajectories
//! validate), and every misuse is one clear error line.

mod harness;

use std::path::Path;

use harness::{assert_clean_error, assert_ok, pglqmix, TINY};

/// TINY with the N-independent observation (2 nearest neighbours, no agent id) and 2 UAVs.
fn tiny_knn() -> String {
    TINY.replace("[env]\n", "[env]\nneighbours = 2\nagent_id = false\n")
        .replace("n_uavs = 1", "n_uavs = 2")
}

fn train(dir: &Path, config: &str, out: &str) {
    std::fs::write(dir.join(format!("{out}.toml")), config).unwrap();
    assert_ok(&pglqmix(
        &[
            "train",
            "--config",
            &format!("{out}.toml"),
            "--out",
            out,
            "--quiet",
        ],
        dir,
    ));
}

fn assert_needles(text: &str, needles: &[&str]) {
    for n in needles {
        assert!(text.contains(n), "{n:?} missing from: {text}");
    }
}

fn trajectories(path: &Path) -> serde_json::Value {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v
}

#[test]
fn weights_only_checkpoint_scores_like_the_full_one_and_transfers_to_other_n() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    train(dir, &tiny_knn(), "run");
    let out = assert_ok(&pglqmix(
        &[
            "export-weights",
            "--checkpoint",
            "run",
            "--which",
            "last",
            "--out",
            "w",
        ],
        dir,
    ));
    assert!(out.contains("exported checkpoint"), "{out}");
    let full = std::fs::metadata(dir.join("run/checkpoints/last/model.safetensors"))
        .unwrap()
        .len();
    let only = std::fs::metadata(dir.join("w/model.safetensors"))
        .unwrap()
        .len();
    // Adam's two moments are gone: a third of the bytes, give or take the header.
    assert!(only * 2 < full, "weights {only} B vs checkpoint {full} B");
    let names: Vec<String> = pgl_nn::io::read_safetensors(&dir.join("w/model.safetensors"))
        .unwrap()
        .0
        .into_iter()
        .map(|t| t.name)
        .collect();
    assert!(!names.is_empty() && names.iter().all(|n| !n.starts_with("optim.")));
    for f in ["replay.bin", "target.safetensors", "acting.safetensors"] {
        assert!(!dir.join("w").join(f).exists(), "{f} was exported");
    }
    // Same greedy trajectories from the weights as from the full checkpoint, own suite.
    let run_last = "run/checkpoints/last";
    assert_ok(&pglqmix(
        &["eval", "--checkpoint", run_last, "--out", "full.json"],
        dir,
    ));
    assert_ok(&pglqmix(
        &["eval", "--checkpoint", "w", "--out", "w.json"],
        dir,
    ));
    assert_eq!(
        trajectories(&dir.join("full.json")),
        trajectories(&dir.join("w.json"))
    );
    // Re-exporting over a weights-only directory replaces it.
    assert_ok(&pglqmix(
        &["export-weights", "--checkpoint", run_last, "--out", "w"],
        dir,
    ));

    // Trained with 2 UAVs, evaluated with 3 and with 1; the validator accepts the routes.
    for n in ["3", "1"] {
        let suite = format!("s{n}.json");
        assert_ok(&pglqmix(
            &[
                "suite",
                "export",
                "--train-config",
                "run.toml",
                "--n-uavs",
                n,
                "--out",
                &suite,
            ],
            dir,
        ));
        let traj = format!("t{n}.json");
        let out = assert_ok(&pglqmix(
            &[
                "eval",
                "--checkpoint",
                "w",
                "--suite",
                &suite,
                "--out",
                &traj,
            ],
            dir,
        ));
        assert!(out.contains("4 episodes"), "{out}");
        let v = trajectories(&dir.join(&traj));
        let uavs = v["episodes"][0]["paths"].as_array().map(Vec::len);
        assert_eq!(uavs, Some(n.parse().unwrap()), "{v}");
        assert_ok(&pglqmix(
            &["validate", "--suite", &suite, "--trajectories", &traj],
            dir,
        ));
    }

    // Flown under changed environment settings (--env): UAVs parked on their targets become
    // obstacles for the others. An unknown field, or a field that changes the observation the
    // network reads, is one error line, and nothing is written.
    let out = assert_ok(&pglqmix(
        &[
            "eval",
            "--checkpoint",
            "w",
            "--suite",
            "s3.json",
            "--env",
            "parked_as_obstacles = true",
            "--out",
            "tp.json",
        ],
        dir,
    ));
    assert!(out.contains("4 episodes"), "{out}");
    let v = trajectories(&dir.join("tp.json"));
    assert_eq!(v["episodes"][0]["paths"].as_array().map(Vec::len), Some(3));
    for (fragment, needles) in [
        (
            "parked_as_obstacle = true",
            &["--env", "unknown field", "parked_as_obstacle"][..],
        ),
        (
            "[prior]\nk = 3",
            &["--env", "observations of", "network takes"][..],
        ),
    ] {
        let o = pglqmix(
            &[
                "eval",
                "--checkpoint",
                "w",
                "--env",
                fragment,
                "--out",
                "bad.json",
            ],
            dir,
        );
        let err = harness::stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        let last = err.lines().last().unwrap_or_default();
        assert!(last.starts_with("error: "), "{err}");
        assert_needles(last, needles);
        assert!(!dir.join("bad.json").exists());
    }
}

#[test]
fn an_n_dependent_observation_refuses_another_n_and_export_errors_are_clear() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    train(dir, TINY, "paper");
    assert_ok(&pglqmix(
        &[
            "suite",
            "export",
            "--train-config",
            "paper.toml",
            "--n-uavs",
            "2",
            "--out",
            "s2.json",
        ],
        dir,
    ));
    let o = pglqmix(
        &[
            "eval",
            "--checkpoint",
            "paper",
            "--suite",
            "s2.json",
            "--out",
            "t.json",
        ],
        dir,
    );
    // eval names the checkpoint it uses first, then the one error line.
    let err = harness::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.starts_with("evaluating checkpoint paper/checkpoints/best"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    let last = err.lines().last().unwrap_or_default();
    assert!(last.starts_with("error: "), "{err}");
    assert_needles(
        last,
        &[
            "the suite has 2 UAVs",
            "trained with 1",
            "env.neighbours",
            "env.agent_id true",
        ],
    );
    assert!(!dir.join("t.json").exists());

    // --out names something that is not a weights-only checkpoint: refused, left alone.
    std::fs::create_dir(dir.join("mine")).unwrap();
    std::fs::write(dir.join("mine/notes.txt"), "keep me").unwrap();
    let o = pglqmix(
        &["export-weights", "--checkpoint", "paper", "--out", "mine"],
        dir,
    );
    assert_clean_error(&o, &["--out mine exists", "not a weights-only checkpoint"]);
    assert!(dir.join("mine/notes.txt").exists());
    // No checkpoint there.
    let o = pglqmix(
        &["export-weights", "--checkpoint", "nowhere", "--out", "w"],
        dir,
    );
    assert_clean_error(&o, &["nowhere"]);
    assert!(!dir.join("w").exists());
    // A run directory without the checkpoint --which asks for.
    std::fs::remove_dir_all(dir.join("paper/checkpoints/best")).unwrap();
    let o = pglqmix(
        &[
            "export-weights",
            "--checkpoint",
            "paper",
            "--which",
            "best",
            "--out",
            "w",
        ],
        dir,
    );
    assert_clean_error(&o, &["--which best", "has no best checkpoint"]);
    // A weights-only checkpoint cannot be resumed from (it is no run directory).
    assert_ok(&pglqmix(
        &["export-weights", "--checkpoint", "paper", "--out", "w"],
        dir,
    ));
    let o = pglqmix(&["train", "--resume", "w"], dir);
    assert_clean_error(&o, &["published weights only", "cannot resume"]);
    assert!(!dir.join("w/metrics.csv").exists());
}
