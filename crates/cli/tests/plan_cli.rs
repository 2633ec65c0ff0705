//! `pglqmix plan` and `pglqmix eval` outputs (issue 15, item 12), through the binary: an
//! instance beyond `--max-steps` is written as `unsolved` (and validate counts it as a
//! failure) instead of aborting the suite; `--out` equal to the suite is refused; an output
//! that cannot be written is an error before anything is computed.

mod harness;

use harness::*;

#[test]
fn max_steps_marks_instances_unsolved_instead_of_aborting() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    write_suite(&small_suite(12, 3), dir, "s.json");
    let out = assert_ok(&pglqmix(
        &[
            "plan",
            "--algo",
            "cbs",
            "--suite",
            "s.json",
            "--out",
            "t.json",
            "--max-steps",
            "3",
        ],
        dir,
    ));
    assert!(out.contains("over --max-steps  3 (unsolved)"), "{out}");
    let t: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("t.json")).unwrap()).unwrap();
    let eps = t["episodes"].as_array().unwrap();
    assert_eq!(eps.len(), 3);
    assert!(eps.iter().all(|e| e["outcome"] == "unsolved"), "{t}");
    // Counted as failures by the validator.
    let o = pglqmix(
        &[
            "validate",
            "--suite",
            "s.json",
            "--trajectories",
            "t.json",
            "--require-success",
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(stdout(&o).contains("(0 success, 0 collision, 0 timeout, 3 unsolved, 0 missing)"));
}

#[test]
fn the_suite_is_never_overwritten_and_outputs_are_checked_first() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    write_suite(&small_suite(8, 2), dir, "s.json");
    let before = std::fs::read(dir.join("s.json")).unwrap();
    for out in ["s.json", "./s.json"] {
        let o = pglqmix(
            &["plan", "--algo", "astar", "--suite", "s.json", "--out", out],
            dir,
        );
        assert_clean_error(&o, &["--out", "is the suite file"]);
    }
    let o = pglqmix(
        &[
            "plan", "--algo", "astar", "--suite", "s.json", "--out", "t.json", "--stats", "s.json",
        ],
        dir,
    );
    assert_clean_error(&o, &["--stats", "is the suite file"]);
    assert_eq!(std::fs::read(dir.join("s.json")).unwrap(), before);
    // An output under a regular file cannot be written: said before planning.
    std::fs::write(dir.join("file"), "x").unwrap();
    let o = pglqmix(
        &[
            "plan",
            "--algo",
            "cbs",
            "--suite",
            "s.json",
            "--out",
            "file/t.json",
        ],
        dir,
    );
    assert_clean_error(&o, &["file/t.json", "is not a directory"]);
    let o = pglqmix(
        &["plan", "--algo", "cbs", "--suite", "s.json", "--out", "."],
        dir,
    );
    assert_clean_error(&o, &["is a directory"]);
    // eval: the output is checked before the checkpoint is even read.
    let o = pglqmix(
        &[
            "eval",
            "--checkpoint",
            "no-such-run",
            "--out",
            "file/t.json",
        ],
        dir,
    );
    assert_clean_error(&o, &["file/t.json", "is not a directory"]);
}
