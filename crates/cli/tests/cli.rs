//! End-to-end tests of the `pglqmix` binary: the documented command chains work as written,
//! and bad input ends in a one-line error naming what is wrong (exit code 1), never in a panic,
//! a backtrace or a half-written output file.

use std::path::Path;
use std::process::{Command, Output};

fn pglqmix(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pglqmix"))
        .args(args)
        .current_dir(dir)
        // Backtraces are on in some shells; the binary must not print one anyway.
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("the pglqmix binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Asserts a clean failure: exit code 1, an `error:` line containing `needle`, no panic.
fn assert_clean_error(o: &Output, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "expected exit 1, stderr: {err}");
    assert!(
        err.starts_with("error: "),
        "stderr should start with 'error: ': {err}"
    );
    assert!(
        err.contains(needle),
        "stderr should mention {needle:?}: {err}"
    );
    assert!(!err.contains("panicked"), "panic in: {err}");
    assert!(!err.contains("Stack backtrace"), "backtrace in: {err}");
}

#[test]
fn suite_plan_validate_report_chain() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let o = pglqmix(
        &[
            "suite",
            "export",
            "--size",
            "12",
            "--seed",
            "3",
            "--count",
            "8",
            "--out",
            "suite.json",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let show = pglqmix(&["suite", "show", "suite.json", "--verify"], dir);
    assert!(show.status.success(), "{}", stderr(&show));

    for algo in ["cbs", "pp", "astar"] {
        let out = format!("{algo}.json");
        let o = pglqmix(
            &[
                "plan",
                "--algo",
                algo,
                "--suite",
                "suite.json",
                "--out",
                &out,
            ],
            dir,
        );
        assert!(o.status.success(), "plan {algo}: {}", stderr(&o));
        let o = pglqmix(
            &["validate", "--suite", "suite.json", "--trajectories", &out],
            dir,
        );
        assert!(
            o.status.success(),
            "validate {algo}: {}{}",
            stdout(&o),
            stderr(&o)
        );
        assert!(stdout(&o).contains("valid"), "{}", stdout(&o));
    }
    // CBS claims to solve everything: --require-success must hold.
    let o = pglqmix(
        &[
            "validate",
            "--suite",
            "suite.json",
            "--trajectories",
            "cbs.json",
            "--require-success",
        ],
        dir,
    );
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));

    let o = pglqmix(
        &[
            "report",
            "paths",
            "--suite",
            "suite.json",
            "--trajectories",
            "pp.json",
            "--reference",
            "cbs.json",
            "--out",
            "report",
        ],
        dir,
    );
    assert!(o.status.success(), "{}{}", stdout(&o), stderr(&o));
    assert!(dir.join("report").is_dir());
}

#[test]
fn a_tampered_trajectory_fails_validation() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let o = pglqmix(
        &[
            "suite",
            "export",
            "--size",
            "10",
            "--seed",
            "5",
            "--count",
            "4",
            "--out",
            "suite.json",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let o = pglqmix(
        &[
            "plan",
            "--algo",
            "cbs",
            "--suite",
            "suite.json",
            "--out",
            "cbs.json",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));

    // Teleport the first UAV of the first episode: its second position jumps two voxels.
    let text = std::fs::read_to_string(dir.join("cbs.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    let path = &mut v["episodes"][0]["paths"][0];
    let first = path[0].clone();
    let mut jumped = first.clone();
    jumped[0] = serde_json::json!(first[0].as_i64().unwrap() + 2);
    path.as_array_mut().unwrap().insert(1, jumped);
    std::fs::write(dir.join("bad.json"), serde_json::to_string(&v).unwrap()).unwrap();

    let o = pglqmix(
        &[
            "validate",
            "--suite",
            "suite.json",
            "--trajectories",
            "bad.json",
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(1), "{}{}", stdout(&o), stderr(&o));
    assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
}

#[test]
fn bad_inputs_are_clear_errors_and_leave_no_file() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();

    let o = pglqmix(&["suite", "export", "--size", "0", "--out", "x.json"], dir);
    assert_clean_error(&o, "dimensions");
    let o = pglqmix(
        &[
            "suite",
            "export",
            "--size",
            "20",
            "--density",
            "1.5",
            "--out",
            "x.json",
        ],
        dir,
    );
    assert_clean_error(&o, "density");
    // An empty suite: no rate over it is defined.
    let o = pglqmix(
        &[
            "suite", "export", "--size", "8", "--count", "0", "--out", "x.json",
        ],
        dir,
    );
    assert_clean_error(&o, "`suite.count`: 0 instances: a suite needs at least one");
    assert!(!dir.join("x.json").exists(), "an empty suite was written");
    // Far more UAVs than a 3³ grid can hold at distinct, separated voxels.
    let o = pglqmix(
        &[
            "suite", "export", "--size", "3", "--n-uavs", "40", "--count", "1", "--out", "x.json",
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(!stderr(&o).contains("panicked"));
    assert!(
        !dir.join("x.json").exists(),
        "a failed export must not leave a file"
    );

    std::fs::write(dir.join("broken.json"), "{not json").unwrap();
    let o = pglqmix(
        &[
            "validate",
            "--suite",
            "broken.json",
            "--trajectories",
            "broken.json",
        ],
        dir,
    );
    assert_clean_error(&o, "JSON");
    let o = pglqmix(
        &[
            "plan",
            "--algo",
            "cbs",
            "--suite",
            "missing.json",
            "--out",
            "t.json",
        ],
        dir,
    );
    assert_clean_error(&o, "missing.json");
    assert!(!dir.join("t.json").exists());

    let o = pglqmix(
        &["eval", "--checkpoint", "no-such-run", "--out", "t.json"],
        dir,
    );
    assert_clean_error(&o, "no-such-run");
    assert!(!dir.join("t.json").exists());

    std::fs::write(dir.join("typo.toml"), "gama = 0.9\n").unwrap();
    let o = pglqmix(
        &["train", "--config", "typo.toml", "--steps", "10", "--quiet"],
        dir,
    );
    assert_clean_error(&o, "gama");
    std::fs::write(dir.join("bad.toml"), "gamma = \"high\"\n").unwrap();
    let o = pglqmix(
        &["train", "--config", "bad.toml", "--steps", "10", "--quiet"],
        dir,
    );
    assert_clean_error(&o, "gamma");
    assert!(
        !dir.join("runs").exists(),
        "a rejected config must not create a run directory"
    );
}

/// `pglqmix … | head` closes stdout early: the command still does its work and exits quietly.
#[test]
fn a_closed_stdout_is_not_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    for args in [
        &[
            "suite", "export", "--size", "6", "--count", "2", "--out", "s.json",
        ][..],
        &["suite", "show", "s.json", "--instance", "1"][..],
        &[
            "plan", "--algo", "astar", "--suite", "s.json", "--out", "t.json",
        ][..],
        &["validate", "--suite", "s.json", "--trajectories", "t.json"][..],
    ] {
        // A pipe whose read end is already closed: the first write fails with EPIPE.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let o = Command::new(env!("CARGO_BIN_EXE_pglqmix"))
            .args(args)
            .current_dir(dir)
            .env("RUST_BACKTRACE", "1")
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .unwrap();
        let err = stderr(&o);
        assert!(
            o.status.success(),
            "{args:?}: {:?}, stderr: {err}",
            o.status
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    assert!(dir.join("s.json").exists() && dir.join("t.json").exists());
}

#[test]
fn a_bad_kernel_level_fails_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // (A level above the CPU's best is refused the same way; simd.rs tests that message, which
    // depends on the CPU.)
    for (value, needle) in [
        (
            "sse9",
            "PGL_NN_SIMD = \"sse9\" is not a level; allowed here: auto,",
        ),
        ("avx-512", "PGL_NN_SIMD = \"avx-512\" is not a level"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_pglqmix"))
            .args(["suite", "export", "--size", "12", "--count", "2"])
            .args(["--out", "s.json"])
            .current_dir(dir)
            .env("PGL_NN_SIMD", value)
            .output()
            .unwrap();
        assert_clean_error(&o, needle);
        assert!(!dir.join("s.json").exists(), "{value}: wrote output");
    }
    let o = Command::new(env!("CARGO_BIN_EXE_pglqmix"))
        .args(["suite", "export", "--size", "12", "--count", "2"])
        .args(["--out", "s.json"])
        .current_dir(dir)
        .env("PGL_NN_SIMD", "scalar")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
}
