//! `pglqmix sweep` end to end on tiny runs (6³, one UAV, tiny networks: each run well under a
//! second): a sweep runs every run and leaves a consistent manifest, the same command again
//! skips everything at once, a run stopped by SIGTERM resumes from its checkpoint, a changed
//! sweep over the directory is refused unless --force, the Slurm scripts are written and their
//! `run-one` tasks work, `pglqmix report` reports the directory; and every user error (bad
//! sweep keys, unknown algorithms, bad Slurm options) is one clean line.

mod harness;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use harness::{assert_clean_error, assert_ok, pglqmix, stderr, TINY};

/// A sweep of pgl-qmix (seeds 1, 2) and cbs on 6³ with the tiny override; `extra` goes into
/// `[sweep]`.
fn sweep_file(dir: &Path, extra: &str) -> PathBuf {
    std::fs::write(dir.join("tiny.toml"), TINY).unwrap();
    let text = format!(
        "[sweep]\nalgos = [\"pgl-qmix\", \"cbs\"]\ngrids = [6]\nseeds = [1, 2]\nbaseline = false\n{extra}\
         [sweep.experiments]\ntiny = \"tiny.toml\"\n"
    );
    let path = dir.join("s.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn manifest(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("manifest.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn states(out: &Path) -> Vec<String> {
    manifest(out)
        .iter()
        .map(|r| r["state"].as_str().unwrap().to_string())
        .collect()
}

fn spawn(args: &[&str], dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_pglqmix"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the pglqmix binary starts")
}

fn wait_for(what: &str, secs: u64, mut cond: impl FnMut() -> bool) {
    let t = Instant::now();
    while !cond() {
        assert!(
            t.elapsed() < Duration::from_secs(secs),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_sweep_runs_skips_when_done_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let file = sweep_file(dir.path(), "");
    let o = pglqmix(
        &["sweep", "s.toml", "--out", "out", "--jobs", "2"],
        dir.path(),
    );
    let text = assert_ok(&o);
    assert!(
        text.contains("3 run(s): 3 done (3 now, 0 before)"),
        "{text}"
    );
    let out = dir.path().join("out");
    assert_eq!(states(&out), ["done", "done", "done"]);
    let rows = manifest(&out);
    assert_eq!(rows[0]["name"], "pgl-qmix-6-s1-tiny");
    assert_eq!(rows[2]["name"], "cbs-6-tiny");
    assert_eq!(rows[2]["exit_code"], 0);
    assert!(rows[0]["wall_s"].as_f64().unwrap() > 0.0);
    assert!(rows[0]["command"].as_str().unwrap().starts_with(
        "pglqmix train --algo pgl-qmix --grid 6 --seed 1 --config experiments/tiny.toml"
    ));
    for run in ["pgl-qmix-6-s1-tiny", "pgl-qmix-6-s2-tiny", "cbs-6-tiny"] {
        for f in ["suite.json", "trajectories.json", "validation.json"] {
            assert!(out.join(run).join(f).is_file(), "{run}/{f}");
        }
    }
    // The learners' suite is the trainer's evaluation suite, the planner's the same one.
    let fp = |run: &str| {
        let s = std::fs::read_to_string(out.join(run).join("suite.json")).unwrap();
        serde_json::from_str::<serde_json::Value>(&s).unwrap()["fingerprint"].clone()
    };
    assert_eq!(fp("pgl-qmix-6-s1-tiny"), fp("cbs-6-tiny"));

    // Again: nothing runs, at once.
    let t = Instant::now();
    let o = pglqmix(
        &["sweep", file.to_str().unwrap(), "--out", "out"],
        dir.path(),
    );
    let text = assert_ok(&o);
    assert!(text.contains("3 done (0 now, 3 before)"), "{text}");
    assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
    assert!(!stderr(&o).contains("started"), "{}", stderr(&o));

    let o = pglqmix(
        &["report", "out", "--out", "rep", "--bootstrap-reps", "500"],
        dir.path(),
    );
    let md = assert_ok(&o);
    for needle in [
        "Table 2",
        "Table 3",
        "Table 4",
        "Optimality gap",
        "Success rates over seeds (rliable)",
        "| PGL-QMIX | 6³ | final greedy success | 2 |",
        "| CBS | 6³ | final greedy success | 1 | 100.00 | 100.00 | [100.00, 100.00] |",
        "Commands (run in the sweep directory)",
        "- cbs-6-tiny: `pglqmix suite export --size 6 --train-config experiments/tiny.toml",
    ] {
        assert!(md.contains(needle), "report lacks {needle:?}:\n{md}");
    }
    for f in [
        "report.md",
        "success_stats.csv",
        "table2.csv",
        "paths_6/gap.csv",
    ] {
        assert!(dir.path().join("rep").join(f).is_file(), "{f}");
    }
    // The existing subcommands still work beside the folder form.
    let o = pglqmix(
        &["report", "curves", "--runs", "out", "--out", "cur"],
        dir.path(),
    );
    assert_ok(&o);
}

/// `prior` flies the A* prior in the environment of the run's experiment (here with right of
/// way, under which no UAVs meet), and the report names it beside the planners; `--only`
/// runs a part of a sweep.
#[test]
fn the_prior_is_flown_under_the_experiments_masks() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("row.toml"),
        "grid = 8\neval_count = 16\n[env]\nright_of_way = true\n\
         [env.world.scenario]\nn_uavs = 6\nplacement = \"cross\"\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("p.toml"),
        "[sweep]\nalgos = [\"prior\", \"astar\"]\ngrids = [8]\nbaseline = false\n\
         [sweep.experiments]\nrow = \"row.toml\"\n",
    )
    .unwrap();
    // --only runs the runs of the algorithms it names and leaves the rest pending.
    let o = pglqmix(
        &["sweep", "p.toml", "--out", "out", "--only", "ippo"],
        dir.path(),
    );
    assert_clean_error(&o, &["--only \"ippo\"", "it has: prior, astar"]);
    let text = assert_ok(&pglqmix(
        &["sweep", "p.toml", "--out", "out", "--only", "astar"],
        dir.path(),
    ));
    assert!(
        text.contains("1 done (1 now, 0 before)") && text.contains("1 pending"),
        "{text}"
    );
    let out = dir.path().join("out");
    assert_eq!(states(&out), ["pending", "done"]);
    // A report of the half-done sweep leaves the pending run out of every table, and says so.
    let md = assert_ok(&pglqmix(
        &["report", "out", "--out", "rep0", "--bootstrap-reps", "200"],
        dir.path(),
    ));
    assert!(
        md.contains("Not done, so left out of every table: 1 pending"),
        "{md}"
    );
    assert!(
        md.contains("| Independent A* | 8³ | final greedy success |"),
        "{md}"
    );
    assert!(
        !md.contains("| A* prior flown | 8³ | final greedy success |"),
        "{md}"
    );
    assert_ok(&pglqmix(&["sweep", "p.toml", "--out", "out"], dir.path()));
    assert_eq!(states(&out), ["done", "done"]);
    let rows = manifest(&out);
    assert_eq!(rows[0]["name"], "prior-8-row");
    assert!(rows[0]["command"].as_str().unwrap().contains(
        "pglqmix eval --prior --suite prior-8-row/suite.json --train-config experiments/row.toml"
    ));
    let v: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("prior-8-row/validation.json")).unwrap(),
    )
    .unwrap();
    let outcomes: Vec<&str> = v["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["outcome"].as_str().unwrap())
        .collect();
    assert_eq!(outcomes.len(), 16);
    assert!(!outcomes.contains(&"collision"), "{outcomes:?}");
    let md = assert_ok(&pglqmix(
        &["report", "out", "--out", "rep", "--bootstrap-reps", "200"],
        dir.path(),
    ));
    assert!(
        md.contains("| A* prior flown | 8³ | final greedy success |"),
        "{md}"
    );
    assert!(!md.contains("Not done"), "{md}");
}

#[cfg(unix)]
#[test]
fn sigterm_interrupts_the_sweep_and_the_same_command_resumes() {
    let dir = tempfile::tempdir().unwrap();
    // Long enough (seconds) to be stopped while training; the first checkpoint comes at the
    // first evaluation.
    std::fs::write(
        dir.path().join("tiny.toml"),
        TINY.replace("total_steps = 64", "total_steps = 60000"),
    )
    .unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        "[sweep]\nalgos = [\"vdn\"]\ngrids = [6]\nseeds = [1]\nbaseline = false\n\
         [sweep.experiments]\ntiny = \"tiny.toml\"\n",
    )
    .unwrap();
    let run = dir.path().join("out/vdn-6-s1-tiny");
    let child = spawn(&["sweep", "s.toml", "--out", "out"], dir.path());
    wait_for("the first checkpoint", 60, || {
        run.join("checkpoints/last/model.safetensors").exists()
    });
    // SAFETY: signalling a child we spawned.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let out = dir.path().join("out");
    let row = &manifest(&out)[0];
    assert_eq!(row["state"], "interrupted", "{row}");
    assert_eq!(row["exit_code"], 130, "train saved and exited 130: {row}");
    assert_eq!(row["step"], "train");
    let stopped_at = std::fs::read_to_string(run.join("metrics.csv"))
        .unwrap()
        .lines()
        .count();

    // The same command resumes it: `train --resume` from the checkpoint.
    let o = pglqmix(&["sweep", "s.toml", "--out", "out"], dir.path());
    assert_ok(&o);
    assert!(
        stderr(&o).contains("resumed vdn-6-s1-tiny"),
        "{}",
        stderr(&o)
    );
    let row = &manifest(&out)[0];
    assert_eq!(
        (row["state"].as_str(), row["attempts"].as_u64()),
        (Some("done"), Some(2)),
        "{row}"
    );
    let log = std::fs::read_to_string(out.join("logs/vdn-6-s1-tiny.log")).unwrap();
    assert!(
        log.contains("== ") && log.contains("pglqmix train --resume vdn-6-s1-tiny --quiet"),
        "{log}"
    );
    assert!(
        std::fs::read_to_string(run.join("metrics.csv"))
            .unwrap()
            .lines()
            .count()
            >= stopped_at,
        "the resumed run kept its curve"
    );
}

#[test]
fn a_changed_sweep_is_refused_unless_forced_and_failed_runs_wait_for_retry() {
    let dir = tempfile::tempdir().unwrap();
    sweep_file(dir.path(), "");
    assert_ok(&pglqmix(&["sweep", "s.toml", "--out", "out"], dir.path()));
    let changed = sweep_file(dir.path(), "seeds = [1, 3]\n");
    // seeds given twice in the table: rewrite cleanly instead.
    let text = std::fs::read_to_string(&changed)
        .unwrap()
        .replace("seeds = [1, 2]\n", "");
    std::fs::write(&changed, text).unwrap();
    let o = pglqmix(&["sweep", "s.toml", "--out", "out"], dir.path());
    assert_clean_error(
        &o,
        &[
            "holds a different sweep",
            "added: pgl-qmix-6-s3-tiny",
            "removed: pgl-qmix-6-s2-tiny",
            "--force",
        ],
    );
    let o = pglqmix(&["sweep", "s.toml", "--out", "out", "--force"], dir.path());
    let text = assert_ok(&o);
    assert!(text.contains("3 done (1 now, 2 before)"), "{text}");
    // --quick is another sweep too.
    let o = pglqmix(&["sweep", "s.toml", "--out", "out", "--quick"], dir.path());
    assert_clean_error(&o, &["--quick was not given"]);

    // A run that fails (its suite file is made unwritable by a directory in the way) is
    // failed, skipped on the next call and run again with --retry-failed.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("tiny.toml"), TINY).unwrap();
    std::fs::write(
        dir.path().join("p.toml"),
        "[sweep]\nalgos = [\"astar\"]\ngrids = [6]\nbaseline = false\n[sweep.experiments]\ntiny = \"tiny.toml\"\n",
    )
    .unwrap();
    std::fs::create_dir_all(dir.path().join("out")).unwrap();
    let o = pglqmix(&["sweep", "p.toml", "--out", "out"], dir.path());
    assert_ok(&o);
    let traj = dir.path().join("out/astar-6-tiny/trajectories.json");
    std::fs::remove_file(&traj).unwrap();
    std::fs::create_dir_all(traj.join("blocker")).unwrap();
    // Reset the run to pending (without a state file it would take `done` from the manifest).
    let state = dir.path().join("out/.sweep/state/astar-6-tiny.json");
    std::fs::write(
        &state,
        r#"{"state":"pending","exit_code":null,"step":null,"steps_done":0,"wall_s":0.0,"attempts":0,"host":null,"pid":null}"#,
    )
    .unwrap();
    let o = pglqmix(&["sweep", "p.toml", "--out", "out"], dir.path());
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("failed astar-6-tiny: step plan exited with status 1"),
        "{err}"
    );
    assert!(
        err.contains("error: 1 run(s) failed: astar-6-tiny") && err.contains("--retry-failed"),
        "{err}"
    );
    assert_eq!(states(&dir.path().join("out")), ["failed"]);
    let o = pglqmix(&["sweep", "p.toml", "--out", "out"], dir.path());
    assert!(
        stderr(&o).contains("skipped astar-6-tiny: it failed before"),
        "{}",
        stderr(&o)
    );
    std::fs::remove_dir_all(&traj).unwrap();
    let o = pglqmix(
        &["sweep", "p.toml", "--out", "out", "--retry-failed"],
        dir.path(),
    );
    assert_ok(&o);
    assert!(
        stderr(&o).contains("retrying astar-6-tiny"),
        "{}",
        stderr(&o)
    );
    assert_eq!(states(&dir.path().join("out")), ["done"]);
}

#[test]
fn slurm_scripts_and_run_one() {
    let dir = tempfile::tempdir().unwrap();
    sweep_file(dir.path(), "");
    let o = pglqmix(
        &[
            "sweep",
            "s.toml",
            "--out",
            "out",
            "--slurm",
            "--time",
            "00:30:00",
            "--cpus-per-task",
            "2",
            "--mem",
            "2G",
            "--array-limit",
            "2",
            "--max-array-size",
            "2",
            "--partition",
            "debug",
        ],
        dir.path(),
    );
    let text = assert_ok(&o);
    assert!(
        text.contains("sbatch")
            && text.contains("sweep-0.sbatch")
            && text.contains("sweep-1.sbatch"),
        "{text}"
    );
    let out = dir.path().join("out");
    assert_eq!(
        states(&out),
        ["pending", "pending", "pending"],
        "nothing ran"
    );
    let s0 = std::fs::read_to_string(out.join("sweep-0.sbatch")).unwrap();
    for needle in [
        "#SBATCH --array=0-1%2\n",
        "#SBATCH --time=00:30:00\n",
        "#SBATCH --cpus-per-task=2\n",
        "#SBATCH --mem=2G\n",
        "#SBATCH --partition=debug\n",
        "#SBATCH --requeue\n",
        "#SBATCH --signal=B:TERM@",
        "sweep run-one --manifest",
        "scontrol requeue",
    ] {
        assert!(s0.contains(needle), "{needle:?} in {s0}");
    }
    let s1 = std::fs::read_to_string(out.join("sweep-1.sbatch")).unwrap();
    assert!(
        s1.contains("#SBATCH --array=0-0%2\n")
            && s1.contains("index=$(( 2 + SLURM_ARRAY_TASK_ID ))"),
        "{s1}"
    );

    // What an array task runs: one run each, and again is a no-op.
    let run_one = |i: &str| {
        let args = [
            "sweep",
            "run-one",
            "--manifest",
            "out/manifest.jsonl",
            "--index",
            i,
        ];
        pglqmix(&args, dir.path())
    };
    for i in ["2", "0", "0"] {
        assert_ok(&run_one(i));
    }
    assert_eq!(states(&out), ["done", "pending", "done"]);
    let o = run_one("7");
    assert_clean_error(&o, &["--index 7", "runs 0 to 2"]);
    // The local sweep picks up the rest.
    let o = pglqmix(&["sweep", "s.toml", "--out", "out"], dir.path());
    assert!(assert_ok(&o).contains("3 done (1 now, 2 before)"));
}

#[test]
fn user_errors_are_one_clean_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let write = |name: &str, text: &str| std::fs::write(d.join(name), text).unwrap();
    write(
        "unknown_key.toml",
        "[sweep]\nalgos = [\"vdn\"]\nseed = [1]\n",
    );
    assert_clean_error(
        &pglqmix(&["sweep", "unknown_key.toml"], d),
        &["unknown_key.toml", "unknown field `seed`"],
    );
    write("algo.toml", "[sweep]\nalgos = [\"ippo\"]\n");
    assert_clean_error(
        &pglqmix(&["sweep", "algo.toml"], d),
        &["sweep.algos", "\"ippo\"", "pgl-qmix", "mappo", "cbs"],
    );
    write("grid.toml", "[sweep]\nalgos = [\"vdn\"]\ngrids = [-20]\n");
    assert_clean_error(
        &pglqmix(&["sweep", "grid.toml"], d),
        &["sweep.grids", "-20"],
    );
    write(
        "noexp.toml",
        "[sweep]\nalgos = [\"vdn\"]\n[sweep.experiments]\nx = \"missing.toml\"\n",
    );
    assert_clean_error(
        &pglqmix(&["sweep", "noexp.toml"], d),
        &["sweep.experiments.x", "missing.toml"],
    );
    write("badexp.toml", "gamma = 3.0\n");
    write(
        "bad.toml",
        "[sweep]\nalgos = [\"vdn\"]\ngrids = [20]\n[sweep.experiments]\nx = \"badexp.toml\"\n",
    );
    assert_clean_error(
        &pglqmix(&["sweep", "bad.toml"], d),
        &["vdn-20-s1-x", "gamma"],
    );
    assert_clean_error(&pglqmix(&["sweep", "nothere.toml"], d), &["nothere.toml"]);
    assert!(
        !d.join("runs").exists(),
        "nothing is written for a bad sweep file"
    );

    write("ok.toml", "[sweep]\nalgos = [\"cbs\"]\ngrids = [6]\n");
    for (flag, value, needle) in [
        ("--time", "1:00", "--time 1:00: a time limit as HH:MM:SS"),
        ("--time", "00:61:00", "--time 00:61:00"),
        ("--time", "00:01:00", "more than 120 s"),
        (
            "--cpus-per-task",
            "0",
            "--cpus-per-task 0: a positive whole number",
        ),
        ("--cpus-per-task", "two", "--cpus-per-task two"),
        ("--mem", "lots", "--mem lots"),
        ("--array-limit", "0", "--array-limit 0"),
        ("--max-array-size", "1", "--max-array-size 1: at least 2"),
    ] {
        let o = pglqmix(
            &["sweep", "ok.toml", "--slurm", "--out", "o", flag, value],
            d,
        );
        assert_clean_error(&o, &[needle]);
        assert!(!d.join("o").exists(), "{flag} {value}: nothing written");
    }
    // A Slurm option without --slurm is a usage error (clap's, exit 2).
    let o = pglqmix(&["sweep", "ok.toml", "--time", "01:00:00"], d);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = pglqmix(&["sweep", "ok.toml", "--jobs", "0"], d);
    assert_clean_error(&o, &["--jobs 0"]);
    // A directory in the way of a new sweep.
    std::fs::create_dir_all(d.join("busy/cbs-6")).unwrap();
    assert_clean_error(
        &pglqmix(&["sweep", "ok.toml", "--out", "busy"], d),
        &["cbs-6", "not part of a sweep"],
    );
    assert_clean_error(
        &pglqmix(&["report", "nowhere", "--out", "r"], d),
        &["nowhere"],
    );
}
