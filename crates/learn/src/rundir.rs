//! The run directory: the end of a training run's data flow and the start of the report's. It
//! holds everything needed to understand and repeat a run:
//!
//! ```text
//! <run>/config.toml      resolved TrainConfig (re-loadable with --config)
//! <run>/meta.json        seed, crate version, the binary's git commit and dirty flag (when
//!                        known, from build.rs), rustc version, start time
//! <run>/metrics.csv      one row per evaluation, appended and flushed row by row
//! <run>/checkpoints/last/, checkpoints/best/   (see checkpoint.rs)
//! <run>/summary.json     final counters and best/last evaluation, written at the end
//! <run>/lock             pid of the process training here (see runlock.rs)
//! ```
//!
//! Every file except the append-only `metrics.csv` is written to a temporary file and renamed.
//! Reopening a run for resume repairs what a crash can leave: a cut-off last line of
//! `metrics.csv` (and rows after the checkpoint) is dropped, and temporaries (`*.tmp`) are
//! removed.

use crate::config::TrainConfig;
use crate::error::LearnError;
use crate::runlock::RunLock;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The `metrics.csv` header. A report reads columns by these names; new columns go at the end.
pub const METRICS_HEADER: &str = "env_steps,episodes,updates,wall_s,epsilon,loss,eval_return_mean,eval_return_std,eval_success_rate,eval_collision_rate,eval_timeout_rate,eval_path_len_mean,eval_path_len_max,eval_wall_s";

/// One evaluation row of `metrics.csv`. Rates are fractions in [0, 1].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MetricsRow {
    pub env_steps: u64,
    pub episodes: u64,
    pub updates: u64,
    /// Training wall time so far (seconds, across resumes).
    pub wall_s: f64,
    pub epsilon: f32,
    /// Mean TD loss of the updates since the previous row (NaN before the first update).
    pub loss: f32,
    pub eval_return_mean: f64,
    pub eval_return_std: f64,
    pub eval_success_rate: f64,
    pub eval_collision_rate: f64,
    pub eval_timeout_rate: f64,
    /// Mean flight path length (voxels moved) over all UAVs of all evaluation episodes.
    pub eval_path_len_mean: f64,
    pub eval_path_len_max: f64,
    /// Wall time of this evaluation alone (seconds).
    pub eval_wall_s: f64,
}

impl MetricsRow {
    /// Parses a row written by [`MetricsRow::to_csv`] (extra trailing columns are ignored).
    pub fn from_csv(line: &str) -> Option<Self> {
        let v: Vec<&str> = line.trim().split(',').collect();
        if v.len() < 14 {
            return None;
        }
        let f = |i: usize| v[i].parse::<f64>().ok();
        let u = |i: usize| v[i].parse::<u64>().ok();
        Some(MetricsRow {
            env_steps: u(0)?,
            episodes: u(1)?,
            updates: u(2)?,
            wall_s: f(3)?,
            epsilon: f(4)? as f32,
            loss: f(5)? as f32,
            eval_return_mean: f(6)?,
            eval_return_std: f(7)?,
            eval_success_rate: f(8)?,
            eval_collision_rate: f(9)?,
            eval_timeout_rate: f(10)?,
            eval_path_len_mean: f(11)?,
            eval_path_len_max: f(12)?,
            eval_wall_s: f(13)?,
        })
    }

    /// The row in `METRICS_HEADER` order.
    pub fn to_csv(&self) -> String {
        format!(
            "{},{},{},{:.3},{:.5},{:.6},{:.4},{:.4},{:.5},{:.5},{:.5},{:.3},{:.3},{:.4}",
            self.env_steps,
            self.episodes,
            self.updates,
            self.wall_s,
            self.epsilon,
            self.loss,
            self.eval_return_mean,
            self.eval_return_std,
            self.eval_success_rate,
            self.eval_collision_rate,
            self.eval_timeout_rate,
            self.eval_path_len_mean,
            self.eval_path_len_max,
            self.eval_wall_s
        )
    }
}

/// Provenance of a run, written once to `meta.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunMeta {
    pub seed: u64,
    pub algo: String,
    pub version: String,
    pub git_commit: Option<String>,
    /// Whether tracked files differed from `git_commit` when the run was created (`None` when
    /// git could not say, or in run directories from before this field).
    #[serde(default)]
    pub git_dirty: Option<bool>,
    /// Seconds since the Unix epoch when the run was created.
    pub created_unix: u64,
    /// `rustc --version` of the build (absent in run directories from before this field).
    #[serde(default)]
    pub rustc: Option<String>,
    /// The numeric kernels the run used, e.g. `simd avx512, gemm avx512` (`PGL_NN_SIMD`,
    /// `PGL_NN_GEMM`; docs/perf/nn.md): the same seed gives the same numbers on the AVX-512
    /// and AVX2 kernels, other numbers on the scalar ones or matrixmultiply (absent in run
    /// directories from before this field).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernels: Option<String>,
}

impl RunMeta {
    /// The provenance of a new run of `cfg` by this binary: the commit, dirty flag and rustc
    /// that build.rs recorded when the binary was built.
    pub fn of_build(cfg: &TrainConfig) -> Self {
        Self {
            seed: cfg.seed,
            algo: cfg.algo.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: option_env!("PGL_BUILD_GIT_COMMIT").map(str::to_string),
            git_dirty: option_env!("PGL_BUILD_GIT_DIRTY").map(|d| d == "true"),
            created_unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
            rustc: option_env!("PGL_BUILD_RUSTC").map(str::to_string),
            kernels: Some(pgl_nn::simd::kernels_in_use()),
        }
    }
}

/// The final word on a run, written to `summary.json` when training stops.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Summary {
    pub algo: String,
    pub grid: usize,
    pub seed: u64,
    pub env_steps: u64,
    pub episodes: u64,
    pub updates: u64,
    pub wall_s: f64,
    /// Whether training reached `total_steps` (false after Ctrl-C).
    pub finished: bool,
    pub last_eval: Option<MetricsRow>,
    pub best_eval: Option<MetricsRow>,
    /// Seconds spent collecting experience, updating, and evaluating.
    pub time_rollout_s: f64,
    pub time_update_s: f64,
    pub time_eval_s: f64,
}

/// Writes `bytes` to `path` atomically (temp file in the same directory, then rename; see
/// [`pgl_env::write_atomic`]).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), LearnError> {
    pgl_env::write_atomic(path, bytes).map_err(|e| LearnError::io(path, e))
}

/// Whether a `last` checkpoint is due after a rollout step from `before` to `after` env steps:
/// every `interval` steps before the end (the end saves its own), and at the run's first
/// evaluation (`first_eval`), so that a run killed early is resumable, not a dead end.
pub fn last_checkpoint_due(
    before: u64,
    after: u64,
    interval: u64,
    total: u64,
    first_eval: bool,
) -> bool {
    after < total && (first_eval || after / interval > before / interval)
}

/// Whether `name` is a temporary left by an interrupted write: a checkpoint's `<name>.tmp`
/// directory or [`write_atomic`]'s `.<file>.tmp<pid>`.
fn is_temporary(name: &str) -> bool {
    name.ends_with(".tmp")
        || name.starts_with('.')
            && name
                .rsplit_once(".tmp")
                .is_some_and(|(_, pid)| !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes the temporaries an interrupted write left in `root`, `root/checkpoints` and the
/// checkpoint directories; returns how many.
pub fn clean_temporaries(root: &Path) -> Result<usize, LearnError> {
    let ck = root.join("checkpoints");
    let mut dirs = vec![root.to_path_buf(), ck.clone()];
    for name in ["last", "best", "last.old", "best.old"] {
        dirs.push(ck.join(name));
    }
    let mut removed = 0;
    for dir in dirs {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries {
            let entry = entry.map_err(|e| LearnError::io(&dir, e))?;
            if !is_temporary(&entry.file_name().to_string_lossy()) {
                continue;
            }
            let p = entry.path();
            let r = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            r.map_err(|e| LearnError::io(&p, e))?;
            removed += 1;
        }
    }
    Ok(removed)
}

/// Removes what a run directory holds of a previous attempt besides its config and provenance
/// (`checkpoints/best`, `summary.json`), before the run restarts from step 0.
pub fn discard_progress(root: &Path) -> Result<(), LearnError> {
    let best = root.join("checkpoints").join("best");
    for dir in [best.clone(), best.with_extension("old")] {
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|e| LearnError::io(&dir, e))?;
        }
    }
    let summary = root.join("summary.json");
    if summary.exists() {
        std::fs::remove_file(&summary).map_err(|e| LearnError::io(&summary, e))?;
    }
    Ok(())
}

/// An open run directory with its metrics file.
#[derive(Debug)]
pub struct RunDir {
    root: PathBuf,
    metrics: File,
    _lock: RunLock,
}

impl RunDir {
    /// The default place for a new run: `runs/<algo>-<grid>-s<seed>`, with `-2`, `-3`, … added
    /// when that exists already.
    pub fn default_path(cfg: &TrainConfig) -> PathBuf {
        let base = format!("{}-{}-s{}", cfg.algo, cfg.grid, cfg.seed);
        let mut p = PathBuf::from("runs").join(&base);
        let mut k = 2;
        while p.exists() {
            p = PathBuf::from("runs").join(format!("{base}-{k}"));
            k += 1;
        }
        p
    }

    /// Fails when `root` already holds a run (a `config.toml`).
    pub fn check_fresh(root: &Path) -> Result<(), LearnError> {
        if root.join("config.toml").exists() {
            return Err(LearnError::Checkpoint(format!(
                "{} already holds a run; use --resume to continue it or pick another --out",
                root.display()
            )));
        }
        Ok(())
    }

    /// Creates a fresh run directory at `root` (which must not hold a run yet), takes its lock
    /// and writes the resolved config, the provenance and the metrics header.
    pub fn create(root: &Path, cfg: &TrainConfig) -> Result<Self, LearnError> {
        Self::check_fresh(root)?;
        std::fs::create_dir_all(root.join("checkpoints")).map_err(|e| LearnError::io(root, e))?;
        let lock = RunLock::acquire(root)?;
        // Checked again under the lock: another process may have created the run meanwhile.
        Self::check_fresh(root)?;
        write_atomic(&root.join("config.toml"), cfg.to_toml().as_bytes())?;
        let json = serde_json::to_vec_pretty(&RunMeta::of_build(cfg)).expect("RunMeta serialises");
        write_atomic(&root.join("meta.json"), &json)?;
        write_atomic(
            &root.join("metrics.csv"),
            format!("{METRICS_HEADER}\n").as_bytes(),
        )?;
        Self::open_metrics(root, lock)
    }

    /// Re-opens an existing run (whose `lock` the caller holds) to continue it after a
    /// checkpoint taken at `env_steps` (0: a restart from scratch): rows written after that
    /// checkpoint (by the interrupted process), a cut-off last line and unreadable rows are
    /// dropped, so the resumed curve continues exactly where the checkpoint stood, and
    /// temporaries of interrupted writes are removed.
    pub fn reopen(lock: RunLock, root: &Path, env_steps: u64) -> Result<Self, LearnError> {
        clean_temporaries(root)?;
        let path = root.join("metrics.csv");
        let text = match std::fs::read(&path) {
            Ok(b) => String::from_utf8_lossy(&b).into_owned(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => String::new(),
            Err(e) => return Err(LearnError::io(&path, e)),
        };
        let mut kept = format!("{METRICS_HEADER}\n");
        // Only whole lines: the last one lacks its newline when a write was cut off.
        let whole = text.rfind('\n').map_or("", |i| &text[..i]);
        for line in whole.lines().skip(1) {
            if MetricsRow::from_csv(line).is_some_and(|r| r.env_steps <= env_steps) {
                kept.push_str(line);
                kept.push('\n');
            }
        }
        write_atomic(&path, kept.as_bytes())?;
        Self::open_metrics(root, lock)
    }

    fn open_metrics(root: &Path, lock: RunLock) -> Result<Self, LearnError> {
        let path = root.join("metrics.csv");
        let metrics = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| LearnError::io(&path, e))?;
        Ok(Self {
            root: root.to_path_buf(),
            metrics,
            _lock: lock,
        })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `<run>/checkpoints/<name>`.
    pub fn checkpoint_dir(&self, name: &str) -> PathBuf {
        self.root.join("checkpoints").join(name)
    }

    /// Appends one row and flushes it to disk, so a crash loses nothing already evaluated.
    pub fn append_metrics(&mut self, row: &MetricsRow) -> Result<(), LearnError> {
        let path = self.root.join("metrics.csv");
        writeln!(self.metrics, "{}", row.to_csv()).map_err(|e| LearnError::io(&path, e))?;
        self.metrics
            .sync_data()
            .map_err(|e| LearnError::io(&path, e))
    }

    /// Writes `summary.json` atomically.
    pub fn write_summary(&self, s: &Summary) -> Result<(), LearnError> {
        let json = serde_json::to_vec_pretty(s).expect("Summary serialises");
        write_atomic(&self.root.join("summary.json"), &json)
    }
}

/// Reads a run's `metrics.csv` back (the report crate has its own reader; this one serves
/// resume tests and the CLI's final message).
pub fn read_metrics(root: &Path) -> Result<Vec<MetricsRow>, LearnError> {
    let path = root.join("metrics.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
    let mut rows = Vec::new();
    for line in text.lines().skip(1).filter(|l| !l.trim().is_empty()) {
        rows.push(MetricsRow::from_csv(line).ok_or_else(|| {
            LearnError::Checkpoint(format!("bad metrics row in {}: {line}", path.display()))
        })?);
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(step: u64) -> MetricsRow {
        MetricsRow {
            env_steps: step,
            episodes: step / 10,
            updates: step / 40,
            wall_s: 1.5,
            epsilon: 0.5,
            loss: f32::NAN,
            eval_return_mean: 3.0,
            eval_return_std: 1.0,
            eval_success_rate: 0.25,
            eval_collision_rate: 0.5,
            eval_timeout_rate: 0.25,
            eval_path_len_mean: 12.0,
            eval_path_len_max: 20.0,
            eval_wall_s: 0.1,
        }
    }

    #[test]
    fn header_has_the_agreed_columns_and_rows_match_it() {
        assert_eq!(METRICS_HEADER.split(',').count(), 14);
        assert_eq!(row(200).to_csv().split(',').count(), 14);
    }

    #[test]
    fn run_dir_writes_config_meta_and_rows_and_reopen_truncates() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("run");
        let cfg = TrainConfig::default();
        let mut run = RunDir::create(&root, &cfg).unwrap();
        for s in [200, 400, 600] {
            run.append_metrics(&row(s)).unwrap();
        }
        let back = TrainConfig::from_file(&root.join("config.toml")).unwrap();
        assert_eq!(back, cfg);
        let meta: RunMeta =
            serde_json::from_slice(&std::fs::read(root.join("meta.json")).unwrap()).unwrap();
        assert_eq!(meta.seed, 1);
        // The build recorded the commit (this is a git checkout) and the compiler.
        assert_eq!(
            meta.git_commit.as_ref().map(String::len),
            Some(40),
            "{meta:?}"
        );
        assert!(meta.git_dirty.is_some());
        assert!(
            meta.rustc.as_ref().is_some_and(|v| v.starts_with("rustc ")),
            "{meta:?}"
        );
        // A meta.json from before the dirty flag still loads.
        let old: RunMeta = serde_json::from_str(
            r#"{"seed": 2, "algo": "vdn", "version": "0.1.0", "git_commit": null, "created_unix": 0}"#,
        )
        .unwrap();
        assert_eq!((old.seed, old.git_dirty, old.rustc), (2, None, None));
        assert!(
            RunDir::create(&root, &cfg).is_err(),
            "must not overwrite a run"
        );
        drop(run);
        let lock = RunLock::acquire(&root).unwrap();
        let mut run = RunDir::reopen(lock, &root, 400).unwrap();
        run.append_metrics(&row(600)).unwrap();
        let rows = read_metrics(&root).unwrap();
        assert_eq!(
            rows.iter().map(|r| r.env_steps).collect::<Vec<_>>(),
            [200, 400, 600]
        );
        assert_eq!(rows[0].eval_success_rate, 0.25);
        assert!(rows[0].loss.is_nan());
    }

    #[test]
    fn reopen_drops_a_cut_off_last_line_and_cleans_temporaries() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path().join("run");
        let mut run = RunDir::create(&root, &TrainConfig::default()).unwrap();
        run.append_metrics(&row(200)).unwrap();
        drop(run);
        // A disk-full append: half a row, no newline.
        let mut f = OpenOptions::new()
            .append(true)
            .open(root.join("metrics.csv"))
            .unwrap();
        f.write_all(b"400,40,10,1.5").unwrap();
        drop(f);
        let ck = root.join("checkpoints");
        std::fs::create_dir_all(ck.join("last.tmp")).unwrap();
        std::fs::write(ck.join("last.tmp/replay.bin"), b"partial").unwrap();
        std::fs::write(root.join(".summary.json.tmp123"), b"{").unwrap();
        let lock = RunLock::acquire(&root).unwrap();
        let mut run = RunDir::reopen(lock, &root, 1_000).unwrap();
        run.append_metrics(&row(400)).unwrap();
        let text = std::fs::read_to_string(root.join("metrics.csv")).unwrap();
        assert_eq!(text.lines().count(), 3, "{text}");
        let rows = read_metrics(&root).unwrap();
        assert_eq!(
            rows.iter().map(|r| r.env_steps).collect::<Vec<_>>(),
            [200, 400]
        );
        assert!(!ck.join("last.tmp").exists());
        assert!(!root.join(".summary.json.tmp123").exists());
        assert!(root.join("config.toml").exists(), "only temporaries go");
    }

    #[test]
    fn the_first_evaluation_and_every_interval_save_last() {
        assert!(last_checkpoint_due(192, 200, 10_000, 150_000, true));
        assert!(!last_checkpoint_due(392, 400, 10_000, 150_000, false));
        assert!(last_checkpoint_due(9_992, 10_000, 10_000, 150_000, false));
        // The end saves its own.
        assert!(!last_checkpoint_due(1_992, 2_000, 10_000, 2_000, true));
    }
}
