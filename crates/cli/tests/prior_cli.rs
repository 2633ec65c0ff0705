//! `pglqmix eval --prior`: the A* prior flown through the environment without learning. Under
//! the paper's rules it is the blind prior of `plan --algo astar` (the same maps succeed), under
//! right of way (`env.right_of_way`) no UAVs meet, and every misuse is one clear error line.

mod harness;

use harness::{assert_clean_error, assert_ok, pglqmix};

fn verdicts(dir: &std::path::Path, traj: &str) -> Vec<(u64, String)> {
    let o = pglqmix(
        &[
            "validate",
            "--suite",
            "s.json",
            "--trajectories",
            traj,
            "--json",
        ],
        dir,
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    v["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["instance"].as_u64().unwrap(),
                e["outcome"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn the_prior_flown_is_blind_astar_and_right_of_way_removes_its_collisions() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    assert_ok(&pglqmix(
        &[
            "suite",
            "export",
            "--size",
            "10",
            "--count",
            "24",
            "--n-uavs",
            "8",
            "--placement",
            "cross",
            "--out",
            "s.json",
        ],
        dir,
    ));
    assert_ok(&pglqmix(
        &[
            "plan",
            "--suite",
            "s.json",
            "--algo",
            "astar",
            "--out",
            "astar.json",
        ],
        dir,
    ));
    let out = assert_ok(&pglqmix(
        &[
            "eval",
            "--prior",
            "--suite",
            "s.json",
            "--out",
            "prior.json",
        ],
        dir,
    ));
    assert!(out.contains("24 episodes"), "{out}");
    let astar = verdicts(dir, "astar.json");
    let prior = verdicts(dir, "prior.json");
    let ok = |v: &[(u64, String)]| -> Vec<u64> {
        v.iter()
            .filter(|(_, o)| o == "success")
            .map(|&(i, _)| i)
            .collect()
    };
    assert_eq!(ok(&astar), ok(&prior), "the same maps succeed");
    assert!(
        ok(&prior).len() < 24,
        "the test needs maps where the prior collides"
    );
    assert_ok(&pglqmix(
        &[
            "eval",
            "--prior",
            "--suite",
            "s.json",
            "--env",
            "right_of_way = true\nparked_as_obstacles = true",
            "--out",
            "row.json",
        ],
        dir,
    ));
    let row = verdicts(dir, "row.json");
    assert!(row.iter().all(|(_, o)| o != "collision"), "{row:?}");
    // The same masks from an experiment file (as a sweep flies the prior of an experiment):
    // the same episodes, whatever learner and grid the file names.
    std::fs::write(
        dir.join("exp.toml"),
        "algo = \"no-prior\"\ngrid = 30\n[env]\nright_of_way = true\nparked_as_obstacles = true\n",
    )
    .unwrap();
    assert_ok(&pglqmix(
        &[
            "eval",
            "--prior",
            "--train-config",
            "exp.toml",
            "--suite",
            "s.json",
            "--out",
            "row2.json",
        ],
        dir,
    ));
    assert_eq!(
        std::fs::read_to_string(dir.join("row.json")).unwrap(),
        std::fs::read_to_string(dir.join("row2.json")).unwrap()
    );
}

#[test]
fn prior_misuse_is_one_clear_error() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    assert_ok(&pglqmix(
        &[
            "suite", "export", "--size", "6", "--count", "2", "--out", "s.json",
        ],
        dir,
    ));
    // clap's usage errors exit with 2 and name the missing or conflicting flag.
    let o = pglqmix(&["eval", "--out", "t.json"], dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(harness::stderr(&o).contains("--checkpoint"));
    let o = pglqmix(&["eval", "--prior", "--out", "t.json"], dir);
    assert_eq!(o.status.code(), Some(2));
    assert!(harness::stderr(&o).contains("--suite"));
    let o = pglqmix(
        &[
            "eval",
            "--prior",
            "--checkpoint",
            "x",
            "--suite",
            "s.json",
            "--out",
            "t.json",
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(harness::stderr(&o).contains("cannot be used with"));
    let o = pglqmix(
        &[
            "eval",
            "--prior",
            "--suite",
            "s.json",
            "--env",
            "[prior]\nmove_hint = false",
            "--out",
            "t.json",
        ],
        dir,
    );
    assert_clean_error(&o, &["env.prior.move_hint"]);
    let o = pglqmix(
        &[
            "eval",
            "--prior",
            "--suite",
            "missing.json",
            "--out",
            "t.json",
        ],
        dir,
    );
    assert_clean_error(&o, &["missing.json"]);
    // --train-config only with --prior; a bad file is named with the field.
    let o = pglqmix(
        &[
            "eval",
            "--checkpoint",
            "x",
            "--train-config",
            "c.toml",
            "--out",
            "t.json",
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(harness::stderr(&o).contains("--prior"));
    std::fs::write(dir.join("bad.toml"), "[env]\nright_of_way = 3\n").unwrap();
    let o = pglqmix(
        &[
            "eval",
            "--prior",
            "--train-config",
            "bad.toml",
            "--suite",
            "s.json",
            "--out",
            "t.json",
        ],
        dir,
    );
    assert_clean_error(&o, &["bad.toml", "right_of_way"]);
    assert!(!dir.join("t.json").exists(), "no file from a failed run");
}
