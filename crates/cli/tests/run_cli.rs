//! End-to-end tests of `pglqmix train` and `eval` on run directories: a run directory is always
//! resumable or restartable (a checkpoint at the first evaluation, a restart when there is none,
//! nothing left by a failed start), SIGTERM saves like Ctrl-C and exits 130, a live run is
//! locked, configs that cannot run fail fast, and messages name fields, values and causes once.
//! Every run here is a 6³ world with one UAV and tiny networks: well under a second.

use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod harness;
use harness::TINY;

/// [`TINY`] with `total_steps` replaced.
fn tiny_with_steps(steps: u64) -> String {
    TINY.replace("total_steps = 64", &format!("total_steps = {steps}"))
}

fn pglqmix(args: &[&str], dir: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pglqmix"))
        .args(args)
        .current_dir(dir)
        .env("RUST_BACKTRACE", "1")
        .output()
        .expect("the pglqmix binary runs")
}

fn spawn(args: &[&str], dir: &Path) -> Child {
    Command::new(env!("CARGO_BIN_EXE_pglqmix"))
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the pglqmix binary starts")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts exit code 1 with one `error:` line containing every needle, and no panic.
fn assert_error(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "stderr: {err}");
    assert!(err.starts_with("error: "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "stderr should mention {n:?}: {err}");
    }
}

/// Waits until `cond` holds (polling), failing after `secs`.
fn wait_for(what: &str, secs: u64, mut cond: impl FnMut() -> bool) {
    let t = Instant::now();
    while !cond() {
        assert!(t.elapsed() < Duration::from_secs(secs), "timed out: {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn metrics_steps(run: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(run.join("metrics.csv")).unwrap();
    assert!(text.ends_with('\n'), "a cut-off last line: {text}");
    text.lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

#[cfg(unix)]
fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: plain kill(2) on a child this test spawned and has not reaped.
    let r = unsafe { libc::kill(child.id() as libc::pid_t, sig) };
    assert_eq!(r, 0, "kill failed");
}

/// Waits for `child` to exit (at most 60 s).
fn wait_exit(child: &mut Child) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(t.elapsed() < Duration::from_secs(60), "child did not exit");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Item 5, 6 and 7 of issue 15: the first evaluation leaves a resumable `last` checkpoint, a
/// second process on the run is refused with the pid, SIGTERM saves and exits 130, and resume
/// repairs a cut-off metrics line and removes checkpoint temporaries.
#[cfg(unix)]
#[test]
fn sigterm_saves_exits_130_and_a_live_run_is_locked() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("long.toml"), tiny_with_steps(100_000_000)).unwrap();
    let run = dir.join("run");
    let mut child = spawn(
        &["train", "--config", "long.toml", "--out", "run", "--quiet"],
        dir,
    );
    // Long before checkpoint_interval (10,000 steps): the first evaluation saves `last`.
    wait_for("first checkpoint", 60, || {
        run.join("checkpoints/last/state.json").exists()
    });
    let lock = std::fs::read_to_string(run.join("lock")).unwrap();
    assert_eq!(lock.trim(), child.id().to_string());
    let o = pglqmix(&["train", "--resume", "run", "--quiet"], dir);
    assert_error(&o, &["in use by process", &child.id().to_string()]);

    signal(&child, libc::SIGTERM);
    let status = wait_exit(&mut child);
    assert_eq!(status.code(), Some(130), "{status:?}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["finished"], false);
    let saved = summary["env_steps"].as_u64().unwrap();
    assert!(saved >= 16);
    assert!(!run.join("lock").exists(), "the lock goes with its process");
    let steps = metrics_steps(&run);
    assert!(steps.iter().all(|&s| s <= saved), "{steps:?} vs {saved}");

    // What a full disk leaves: half a metrics row and a checkpoint temporary.
    let mut csv = std::fs::OpenOptions::new()
        .append(true)
        .open(run.join("metrics.csv"))
        .unwrap();
    std::io::Write::write_all(&mut csv, b"999999,12,3,0.5").unwrap();
    drop(csv);
    std::fs::create_dir_all(run.join("checkpoints/last.tmp")).unwrap();
    std::fs::write(run.join("checkpoints/last.tmp/replay.bin"), vec![0u8; 1000]).unwrap();
    // A lock left by a process that is gone is stale.
    std::fs::write(run.join("lock"), "2147483000\n").unwrap();
    let mut child = spawn(&["train", "--resume", "run", "--quiet"], dir);
    wait_for("a row after the resume", 60, || {
        std::fs::read_to_string(run.join("metrics.csv"))
            .is_ok_and(|t| t.lines().filter(|l| !l.starts_with("999999")).count() > steps.len() + 1)
    });
    assert!(!run.join("checkpoints/last.tmp").exists());
    signal(&child, libc::SIGINT);
    assert_eq!(wait_exit(&mut child).code(), Some(130));
    let after = metrics_steps(&run);
    assert!(after.windows(2).all(|w| w[0] < w[1]), "{after:?}");
    assert_eq!(&after[..steps.len()], &steps[..]);
}

/// Item 4: a run directory with a config but no checkpoint (killed before the first one)
/// restarts from step 0 with its config, dropping rows of the dead attempt; a failed start
/// leaves nothing behind.
#[test]
fn a_run_without_checkpoint_restarts_and_a_failed_start_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    let run = dir.join("run");
    std::fs::create_dir_all(run.join("checkpoints")).unwrap();
    std::fs::write(run.join("config.toml"), TINY).unwrap();
    let header = "env_steps,episodes,updates,wall_s,epsilon,loss,eval_return_mean,eval_return_std,eval_success_rate,eval_collision_rate,eval_timeout_rate,eval_path_len_mean,eval_path_len_max,eval_wall_s";
    std::fs::write(run.join("metrics.csv"), format!("{header}\n16,0,0,0.1,0.9")).unwrap();
    let o = pglqmix(&["train", "--resume", "run", "--quiet"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("restarting the run from step 0"),
        "{}",
        stderr(&o)
    );
    assert_eq!(metrics_steps(&run), [16, 32, 48, 64]);

    std::fs::write(
        dir.join("dense.toml"),
        format!("{TINY}\n[env.world.map]\ndensity = 0.99\n"),
    )
    .unwrap();
    let o = pglqmix(
        &[
            "train",
            "--config",
            "dense.toml",
            "--out",
            "dense",
            "--quiet",
        ],
        dir,
    );
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        !dir.join("dense").exists(),
        "a failed start must leave nothing"
    );
}

/// A bad `PGL_ENV_PREFETCH` (the pool's worker threads), `PGL_ENV_THREADS` (the threads that
/// step a batch) or `PGL_NN_THREADS` fails at once, naming the variable and its value, and
/// leaves no run directory; `0` (inline) and one stepping thread run.
#[test]
fn bad_thread_variables_fail_fast_and_leave_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("tiny.toml"), TINY).unwrap();
    let train = |out: &str, var: &str, value: &str| {
        Command::new(env!("CARGO_BIN_EXE_pglqmix"))
            .args(["train", "--config", "tiny.toml", "--out", out, "--quiet"])
            .current_dir(dir)
            .env(var, value)
            .output()
            .expect("the pglqmix binary runs")
    };
    let o = train("bad", "PGL_ENV_PREFETCH", "two");
    assert_error(&o, &["PGL_ENV_PREFETCH", "\"two\"", "whole number"]);
    assert!(
        !dir.join("bad").exists(),
        "a failed start must leave nothing"
    );
    for (var, values, allowed) in [
        ("PGL_ENV_THREADS", ["0", "3", "two"], "must be 1 or 2"),
        ("PGL_NN_THREADS", ["0", "-1", "1.5"], ">= 1"),
    ] {
        for value in values {
            let o = train("bad", var, value);
            assert_error(&o, &[var, value, allowed]);
            assert!(
                !dir.join("bad").exists(),
                "a failed start must leave nothing"
            );
        }
    }
    let o = train("inline", "PGL_ENV_PREFETCH", "0");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(metrics_steps(&dir.join("inline")), [16, 32, 48, 64]);
    let o = train("one", "PGL_ENV_THREADS", "1");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(metrics_steps(&dir.join("one")), [16, 32, 48, 64]);
}

/// Item 8: 500 UAVs on 20³ fail at once with the memory estimate.
#[test]
fn an_impossible_config_fails_fast_with_the_estimate() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("big.toml"), "[env.world.scenario]\nn_uavs = 500\n").unwrap();
    let t = Instant::now();
    let o = pglqmix(
        &["train", "--config", "big.toml", "--out", "big", "--quiet"],
        dir,
    );
    let secs = t.elapsed().as_secs_f64();
    assert_error(&o, &["needs at least", "GiB", "n_uavs"]);
    // Well under a second unloaded; the bound leaves room for a busy CI machine.
    assert!(secs < 5.0, "took {secs:.1}s");
    assert!(!dir.join("big").exists());
}

/// Items 9, 10 and 14: invalid values name the field written and its value; conflicting
/// settings name both; each cause prints once.
#[test]
fn messages_name_the_field_its_value_and_each_cause_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("neg.toml"), "lr = -0.001\n").unwrap();
    let o = pglqmix(&["train", "--config", "neg.toml", "--quiet"], dir);
    assert_error(&o, &["`lr`", "-0.001"]);
    assert!(!stderr(&o).contains("lr_final"), "{}", stderr(&o));
    // A small lr is valid: the schedule's end defaults to a tenth of it.
    std::fs::write(dir.join("small.toml"), format!("lr = 1e-5\n{TINY}")).unwrap();
    let o = pglqmix(
        &[
            "train",
            "--config",
            "small.toml",
            "--out",
            "small",
            "--quiet",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));

    std::fs::write(
        dir.join("dims.toml"),
        "grid = 20\n[env.world.map.dims]\nnx = 30\nny = 30\nnz = 30\n",
    )
    .unwrap();
    let o = pglqmix(&["train", "--config", "dims.toml", "--quiet"], dir);
    assert_error(&o, &["env.world.map.dims", "grid = 20", "30×30×30"]);
    assert!(!stderr(&o).contains("Dims {"), "{}", stderr(&o));

    // A training mix: a density out of range, a family the generator refuses, a typo.
    for (name, toml, needles) in [
        (
            "mix.toml",
            "[env.train_mix]\ndensities = [0.12, 1.5]\n",
            &["env.train_mix.densities", "1.5", "[0, 1)"][..],
        ),
        (
            "urban.toml",
            "[env.train_mix]\nkinds = [\"urban\"]\ndensities = [0.95]\n",
            &["env.train_mix", "urban", "0.95"][..],
        ),
        (
            "kind.toml",
            "[env.train_mix]\nkinds = [\"forest\"]\n",
            &["forest", "urban"][..],
        ),
        // World fields are named by their full TOML path, with the value.
        (
            "uavs.toml",
            "[env.world.scenario]\nn_uavs = 0\n",
            &["`env.world.scenario.n_uavs`", "got 0"][..],
        ),
        (
            "density.toml",
            "[env.world.map]\ndensity = 1.5\n",
            &["`env.world.map.density`", "1.5", "< 1"][..],
        ),
        (
            "footprint.toml",
            "[env.world.map]\nfootprint_min = 9\n",
            &["`env.world.map.footprint_min`", "9..=5"][..],
        ),
    ] {
        std::fs::write(dir.join(name), toml).unwrap();
        let o = pglqmix(&["train", "--config", name, "--quiet"], dir);
        assert_error(&o, needles);
    }

    let o = pglqmix(&["train", "--config", "missing.toml", "--quiet"], dir);
    assert_error(&o, &["missing.toml"]);
    assert_eq!(
        stderr(&o).matches("os error 2").count(),
        1,
        "{}",
        stderr(&o)
    );
}

/// Items 13 and 15: provenance of the binary, progress without a terminal, rounding of
/// --steps said, a final evaluation at a total off the eval grid, f32 values without noise,
/// and eval saying which checkpoint it used.
#[test]
fn provenance_progress_final_eval_and_eval_which() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    std::fs::write(dir.join("tiny.toml"), TINY).unwrap();
    // --steps 20 with 8 environments runs 24 steps, and says so.
    let o = pglqmix(
        &[
            "train",
            "--config",
            "tiny.toml",
            "--steps",
            "20",
            "--out",
            "run",
            "--progress-every",
            "0",
        ],
        dir,
    );
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("the run takes 24 steps"), "{err}");
    // No terminal, no --quiet: progress lines on stderr, rates without decimals.
    let line = err
        .lines()
        .find(|l| l.starts_with("progress: step 8/20"))
        .unwrap_or_else(|| panic!("no progress line: {err}"));
    let rate = line.split(" | ").nth(1).unwrap();
    assert!(rate.ends_with("/s") && !rate.contains('.'), "{line}");
    let run = dir.join("run");
    // Evaluations at 16 and, though 24 is no multiple of eval_interval 16, at the end.
    assert_eq!(metrics_steps(&run), [16, 24]);

    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("\ngamma = 0.99\n"), "{config}");
    assert!(!config.contains("0000000"), "{config}");
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("meta.json")).unwrap()).unwrap();
    // Built from a git checkout, run outside one: the commit is the binary's.
    assert_eq!(
        meta["git_commit"].as_str().map(str::len),
        Some(40),
        "{meta}"
    );
    assert!(
        meta["rustc"].as_str().unwrap().starts_with("rustc "),
        "{meta}"
    );

    let o = pglqmix(&["eval", "--checkpoint", "run", "--out", "t.json"], dir);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("the run's best"), "{}", stderr(&o));
    let o = pglqmix(
        &[
            "eval",
            "--checkpoint",
            "run",
            "--which",
            "last",
            "--out",
            "t2.json",
        ],
        dir,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("checkpoints/last (the run's last)"),
        "{}",
        stderr(&o)
    );
}

/// The same seed gives the same numbers on CPUs with AVX-512 and on those with AVX2 only: a
/// short run forced onto the AVX2 kernels (`PGL_NN_SIMD=avx2`: the gates on 8 lanes, the
/// 6×16 GEMM kernel, the narrow products' 16 partial sums in two registers) writes the
/// checkpoint the AVX-512 kernels write, byte for byte.
#[test]
fn avx2_and_avx512_kernels_train_the_same_network() {
    #[cfg(target_arch = "x86_64")]
    let both = std::arch::is_x86_feature_detected!("avx512f")
        && std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("fma");
    #[cfg(not(target_arch = "x86_64"))]
    let both = false;
    if !both {
        eprintln!("skipped: this CPU lacks AVX-512F or AVX2 + FMA, so it runs one of the two only");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path();
    // Layers of 32 and a 128-wide LSTM: products on the tiled kernels (n >= 16) and on the
    // narrow ones (the 7 Q-values, the mixer's per-UAV weights), two UAVs, 40 updates.
    let config = TINY
        .replace("lstm_hidden = 8", "lstm_hidden = 32")
        .replace("fc_hidden = 8", "fc_hidden = 32")
        .replace("total_steps = 64", "total_steps = 160")
        .replace("n_uavs = 1", "n_uavs = 2");
    std::fs::write(dir.join("mid.toml"), config).unwrap();
    let train = |out: &str, simd: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_pglqmix"))
            .args(["train", "--config", "mid.toml", "--out", out, "--quiet"])
            .current_dir(dir)
            .env("PGL_NN_SIMD", simd)
            .output()
            .expect("the pglqmix binary runs");
        assert!(o.status.success(), "{}", stderr(&o));
    };
    train("wide", "avx512");
    train("narrow", "avx2");
    let meta = std::fs::read_to_string(dir.join("narrow/meta.json")).unwrap();
    assert!(meta.contains("simd avx2, gemm avx2"), "{meta}");
    for file in [
        "model.safetensors",
        "target.safetensors",
        "acting.safetensors",
    ] {
        let read = |run: &str| std::fs::read(dir.join(run).join("checkpoints/last").join(file));
        assert_eq!(
            read("wide").unwrap(),
            read("narrow").unwrap(),
            "{file} differs"
        );
    }
    let updates = |run: &str| {
        let m = std::fs::read_to_string(dir.join(run).join("metrics.csv")).unwrap();
        let last = m.lines().last().unwrap().to_string();
        last.split(',').nth(2).unwrap().parse::<u64>().unwrap()
    };
    assert!(
        updates("wide") >= 10,
        "the run must learn: {} updates",
        updates("wide")
    );
}
