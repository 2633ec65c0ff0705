//! The run directory: the end of a training run's data flow and the start of the report's. It
//! holds everything needed to understand and repeat a run:
//!
//! ```text
//! <run>/config.toml      resolved TrainConfig (re-loadable with --config)
//! <run>/meta.json        seed, crate version, git commit and dirty flag (when known), start time
//! <run>/metrics.csv      one row per evaluation, flushed row by row
//! <run>/checkpoints/last/, checkpoints/best/   (see checkpoint.rs)
//! <run>/summary.json     final counters and best/last evaluation, written at the end
//! ```
//!
//! Every file except the append-only `metrics.csv` is written to a temporary file and renamed.

use crate::config::TrainConfig;
use crate::error::LearnError;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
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

/// The commit of the working tree the binary runs in, when git is there to say.
fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
}

/// Whether the working tree has uncommitted changes to tracked files.
fn git_dirty() -> Option<bool> {
    let out = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .ok()?;
    out.status.success().then_some(!out.stdout.is_empty())
}

/// An open run directory with its metrics file.
#[derive(Debug)]
pub struct RunDir {
    root: PathBuf,
    metrics: File,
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

    /// Creates a fresh run directory at `root` (which must not hold a run yet) and writes the
    /// resolved config, the provenance and the metrics header.
    pub fn create(root: &Path, cfg: &TrainConfig) -> Result<Self, LearnError> {
        if root.join("config.toml").exists() {
            return Err(LearnError::Checkpoint(format!(
                "{} already holds a run; use --resume to continue it or pick another --out",
                root.display()
            )));
        }
        std::fs::create_dir_all(root.join("checkpoints")).map_err(|e| LearnError::io(root, e))?;
        write_atomic(&root.join("config.toml"), cfg.to_toml().as_bytes())?;
        let meta = RunMeta {
            seed: cfg.seed,
            algo: cfg.algo.to_string(),
            version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit: git_commit(),
            git_dirty: git_dirty(),
            created_unix: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0),
        };
        let json = serde_json::to_vec_pretty(&meta).expect("RunMeta serialises");
        write_atomic(&root.join("meta.json"), &json)?;
        write_atomic(
            &root.join("metrics.csv"),
            format!("{METRICS_HEADER}\n").as_bytes(),
        )?;
        Self::open_metrics(root)
    }

    /// Re-opens an existing run to continue it after a checkpoint taken at `env_steps`: rows
    /// written after that checkpoint (by the interrupted process) are dropped, so the resumed
    /// curve continues exactly where the checkpoint stood.
    pub fn reopen(root: &Path, env_steps: u64) -> Result<Self, LearnError> {
        let path = root.join("metrics.csv");
        let f = File::open(&path).map_err(|e| LearnError::io(&path, e))?;
        let mut kept = String::new();
        for (i, line) in BufReader::new(f).lines().enumerate() {
            let line = line.map_err(|e| LearnError::io(&path, e))?;
            let keep = i == 0
                || line
                    .split(',')
                    .next()
                    .and_then(|s| s.parse::<u64>().ok())
                    .is_some_and(|s| s <= env_steps);
            if keep {
                kept.push_str(&line);
                kept.push('\n');
            }
        }
        write_atomic(&path, kept.as_bytes())?;
        Self::open_metrics(root)
    }

    fn open_metrics(root: &Path) -> Result<Self, LearnError> {
        let path = root.join("metrics.csv");
        let metrics = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| LearnError::io(&path, e))?;
        Ok(Self {
            root: root.to_path_buf(),
            metrics,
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
        // git knows the commit exactly when it knows whether the tree is dirty.
        assert_eq!(meta.git_commit.is_some(), meta.git_dirty.is_some());
        // A meta.json from before the dirty flag still loads.
        let old: RunMeta = serde_json::from_str(
            r#"{"seed": 2, "algo": "vdn", "version": "0.1.0", "git_commit": null, "created_unix": 0}"#,
        )
        .unwrap();
        assert_eq!((old.seed, old.git_dirty), (2, None));
        assert!(
            RunDir::create(&root, &cfg).is_err(),
            "must not overwrite a run"
        );
        drop(run);
        let mut run = RunDir::reopen(&root, 400).unwrap();
        run.append_metrics(&row(600)).unwrap();
        let rows = read_metrics(&root).unwrap();
        assert_eq!(
            rows.iter().map(|r| r.env_steps).collect::<Vec<_>>(),
            [200, 400, 600]
        );
        assert_eq!(rows[0].eval_success_rate, 0.25);
        assert!(rows[0].loss.is_nan());
    }
}
