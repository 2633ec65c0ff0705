//! What the reliability tests of the `pglqmix` binary share (suite_cli.rs, validate_cli.rs,
//! plan_cli.rs, report_cli.rs, view_cli.rs, run_cli.rs, sweep_cli.rs): a tiny training config,
//! running the binary in a directory, a small exported suite, a suite edit that keeps the
//! fingerprint valid (so that only the invariant under test is broken), and the shape of a
//! clean failure.

#![allow(dead_code)] // each test file uses a part

use std::path::Path;
use std::process::{Command, Output};

use pgl_env::{DistanceField, Instance, Pos, Scenario, Suite, SuiteFile};

/// A run of 64 env steps with an evaluation every 16 (a fraction of a second).
pub const TINY: &str = "grid = 6
seed = 3
total_steps = 64
buffer_episodes = 50
batch_episodes = 4
updates_per_episode = 1.0
eval_interval = 16
eval_count = 4
lstm_hidden = 8
fc_hidden = 8
gru_hidden = 8

[env]
max_steps = 10
train_pool_size = 4

[env.world.scenario]
n_uavs = 1
min_start_target_dist = 3.0
";

/// Runs `pglqmix ARGS` in `dir`.
pub fn pglqmix(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pglqmix"))
        .args(args)
        .current_dir(dir)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("the pglqmix binary runs")
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Asserts a clean failure: exit code 1, one `error:` line containing every needle, no panic.
pub fn assert_clean_error(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "expected exit 1, stderr: {err}");
    assert!(err.starts_with("error: "), "no 'error: ' line: {err}");
    for n in needles {
        assert!(err.contains(n), "stderr should mention {n:?}: {err}");
    }
    assert!(!err.contains("panicked"), "panic in: {err}");
}

/// Asserts success and returns standard output.
pub fn assert_ok(o: &Output) -> String {
    assert!(o.status.success(), "failed: {}{}", stdout(o), stderr(o));
    stdout(o)
}

/// A generated suite of `count` instances on a `size`³ cube (seed 3).
pub fn small_suite(size: usize, count: usize) -> SuiteFile {
    SuiteFile::generate(&Suite::new(size, 3, count)).expect("the suite generates")
}

/// Writes `file` as `name` in `dir`.
pub fn write_suite(file: &SuiteFile, dir: &Path, name: &str) {
    file.write(&dir.join(name)).expect("the suite writes");
}

/// Recomputes the fingerprint of an edited suite file from its records, as a hostile editor
/// would, so that the file fails only on the invariant that the edit broke.
pub fn refingerprint(file: &mut SuiteFile) {
    let insts: Vec<Instance> = file
        .instances
        .iter()
        .map(|r| {
            let dims = pgl_env::Dims::new(r.dims[0], r.dims[1], r.dims[2]);
            let grid = pgl_env::format::rle_decode(dims, &r.obstacles_rle).expect("runs fit");
            let pos = |ps: &[[i32; 3]]| ps.iter().map(|&a| Pos::from(a)).collect();
            Instance {
                distance: DistanceField::new(&grid),
                grid,
                scenario: Scenario {
                    starts: pos(&r.starts),
                    targets: pos(&r.targets),
                },
                ref_paths: Vec::new(),
                target_fields: Vec::new(),
                seed: r.seed,
            }
        })
        .collect();
    file.fingerprint = pgl_env::fingerprint(&insts);
}
