//! `pglqmix view` through the binary: a page from a suite and trajectory files, a page from a
//! run directory's checkpoint, and a clean one-line error (nothing written) for every input a
//! user can get wrong: a missing file, a file that is no trajectory file, a trajectory file
//! made on another suite, an instance out of range, an output that cannot be written, and
//! missing or contradictory arguments.

mod harness;

use harness::*;
use std::path::Path;

/// A suite `s.json` (10³, 3 instances) and its CBS plan `cbs.json` in `dir`.
fn suite_and_plan(dir: &Path) {
    write_suite(&small_suite(10, 3), dir, "s.json");
    assert_ok(&pglqmix(
        &[
            "plan", "--algo", "cbs", "--suite", "s.json", "--out", "cbs.json",
        ],
        dir,
    ));
}

fn view(args: &[&str], dir: &Path) -> std::process::Output {
    let mut a = vec!["view"];
    a.extend_from_slice(args);
    pglqmix(&a, dir)
}

#[test]
fn view_writes_one_page_and_one_instance_is_smaller() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    suite_and_plan(dir);
    assert_ok(&pglqmix(
        &[
            "plan",
            "--algo",
            "astar",
            "--suite",
            "s.json",
            "--out",
            "astar.json",
        ],
        dir,
    ));
    let out = assert_ok(&view(
        &[
            "--suite",
            "s.json",
            "--trajectories",
            "cbs.json",
            "astar.json",
            "--reference-paths",
            "--out",
            "v.html",
        ],
        dir,
    ));
    assert!(out.contains("wrote v.html"), "{out}");
    let html = std::fs::read_to_string(dir.join("v.html")).unwrap();
    assert!(html.contains(r#"id="scene-data""#) && html.contains("three.js r187"));
    assert!(html.contains(r#""name":"cbs.json""#) && html.contains(r#""name":"astar.json""#));
    assert_ok(&view(
        &[
            "--suite",
            "s.json",
            "--trajectories",
            "cbs.json",
            "--instance",
            "2",
            "--out",
            "one.html",
        ],
        dir,
    ));
    let one = std::fs::metadata(dir.join("one.html")).unwrap().len();
    assert!(one < html.len() as u64);
}

#[test]
fn view_errors_name_the_file_the_instance_and_what_is_allowed() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    suite_and_plan(dir);
    write_suite(&small_suite(12, 2), dir, "other.json");
    assert_ok(&pglqmix(
        &[
            "plan",
            "--algo",
            "cbs",
            "--suite",
            "other.json",
            "--out",
            "other-cbs.json",
        ],
        dir,
    ));
    let cases: &[(&[&str], &[&str])] = &[
        (
            &[
                "--suite",
                "s.json",
                "--trajectories",
                "nope.json",
                "--out",
                "v.html",
            ],
            &["nope.json", "No such file"],
        ),
        (
            &[
                "--suite",
                "missing.json",
                "--trajectories",
                "cbs.json",
                "--out",
                "v.html",
            ],
            &["missing.json", "No such file"],
        ),
        // A suite file where a trajectory file belongs.
        (
            &[
                "--suite",
                "s.json",
                "--trajectories",
                "other.json",
                "--out",
                "v.html",
            ],
            &["other.json is not a trajectory file (its format is `pgl-qmix-suite`"],
        ),
        (
            &[
                "--suite",
                "s.json",
                "--trajectories",
                "other-cbs.json",
                "--out",
                "v.html",
            ],
            &[
                "other-cbs.json was made on suite 12³ seed 3",
                "not on s.json",
            ],
        ),
        (
            &[
                "--suite",
                "s.json",
                "--trajectories",
                "cbs.json",
                "--instance",
                "3",
                "--out",
                "v.html",
            ],
            &["--instance 3 is not an instance of s.json, which has 3 (0 to 2)"],
        ),
        (
            &[
                "--suite",
                "s.json",
                "--trajectories",
                "cbs.json",
                "--out",
                "cbs.json/v.html",
            ],
            &["cbs.json", "not a directory"],
        ),
        (
            &[
                "--suite",
                "s.json",
                "--trajectories",
                "cbs.json",
                "--out",
                ".",
            ],
            &["it is a directory"],
        ),
        (
            &["--trajectories", "cbs.json", "--out", "v.html"],
            &["give --suite"],
        ),
        (
            &["--suite", "s.json", "--out", "v.html"],
            &["--suite s.json needs --trajectories"],
        ),
        (
            &[
                "--suite",
                "s.json",
                "--trajectories",
                "cbs.json",
                "--which",
                "best",
                "--out",
                "v.html",
            ],
            &["--which best needs a run directory"],
        ),
        (
            &["norun", "--out", "v.html"],
            &["norun", "neither a checkpoint nor a run directory"],
        ),
    ];
    for (args, needles) in cases {
        let o = view(args, dir);
        assert_clean_error(&o, needles);
        assert!(!dir.join("v.html").exists(), "{args:?} left a page");
    }
}

#[test]
fn view_of_a_run_directory_evaluates_its_checkpoint_on_its_suite() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("tiny.toml"), TINY).unwrap();
    assert_ok(&pglqmix(
        &["train", "--config", "tiny.toml", "--out", "run", "--quiet"],
        dir,
    ));
    // The instance is checked before the evaluation.
    let o = view(&["run", "--instance", "4", "--out", "v.html"], dir);
    assert_clean_error(
        &o,
        &["--instance 4 is not an instance of the evaluation suite of run, which has 4 (0 to 3)"],
    );
    let o = view(&["run", "--which", "last", "--out", "v.html"], dir);
    assert_ok(&o);
    assert!(
        stderr(&o).contains("checkpoints/last (the run's last)"),
        "{}",
        stderr(&o)
    );
    let html = std::fs::read_to_string(dir.join("v.html")).unwrap();
    assert!(html.contains("(greedy)") && html.contains("the evaluation suite of run"));
    // Another suite's file does not go with the run's suite.
    write_suite(&small_suite(10, 3), dir, "s.json");
    assert_ok(&pglqmix(
        &[
            "plan", "--algo", "cbs", "--suite", "s.json", "--out", "cbs.json",
        ],
        dir,
    ));
    let o = view(
        &["run", "--trajectories", "cbs.json", "--out", "w.html"],
        dir,
    );
    assert_clean_error(
        &o,
        &[
            "cbs.json was made on suite 10³",
            "the evaluation suite of run",
        ],
    );
    // With --suite, the checkpoint is evaluated on that suite: here one with 4 UAVs, which a
    // network trained for one cannot fly, and the error says so after the evaluation note.
    let o = view(
        &[
            "run",
            "--suite",
            "s.json",
            "--trajectories",
            "cbs.json",
            "--out",
            "w.html",
        ],
        dir,
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error: evaluating run/checkpoints/best")
            && err.contains("the suite has 4 UAVs but the checkpoint was trained with 1"),
        "{err}"
    );
    assert!(!dir.join("w.html").exists());
}
