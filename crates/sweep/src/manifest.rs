//! The sweep directory and its records:
//!
//! ```text
//! OUT/sweep.json            the resolved sweep (runs, experiment texts), its hash, the command
//! OUT/manifest.jsonl        one JSON line per run: index, name, settings, dir, command, state…
//! OUT/experiments/*.toml    copies of the experiment overrides the runs use
//! OUT/logs/<run>.log        every step's output, attempt after attempt
//! OUT/<run>/                the run directory (train's, plus suite.json, trajectories.json,
//!                           validation.json)
//! OUT/.sweep/state/*.json   each run's state (written only by the holder of its lock)
//! OUT/.sweep/locks/*.lock   one lock file per run; OUT/.sweep/lock for a local sweep
//! ```
//!
//! The manifest is rebuilt from the state files (under `.sweep/manifest.lock`) and written
//! atomically, so a reader never sees half of it and no update is lost when Slurm array tasks
//! finish together.

use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Result, SweepError};
use crate::spec::{RunSpec, Sweep};
use crate::state::RunStatus;
use crate::steps::steps;

/// `format` of `sweep.json`.
pub const FORMAT: &str = "pgl-qmix-sweep";
/// `version` of `sweep.json`.
pub const VERSION: u32 = 1;

/// The paths of a sweep directory.
#[derive(Clone, Debug)]
pub struct Layout {
    /// The sweep directory (`--out`).
    pub root: PathBuf,
}

impl Layout {
    /// The layout of sweep directory `root`.
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
        }
    }

    /// `sweep.json`.
    pub fn record(&self) -> PathBuf {
        self.root.join("sweep.json")
    }

    /// `manifest.jsonl`.
    pub fn manifest(&self) -> PathBuf {
        self.root.join("manifest.jsonl")
    }

    fn hidden(&self) -> PathBuf {
        self.root.join(".sweep")
    }

    /// The state file of run `name`.
    pub fn state(&self, name: &str) -> PathBuf {
        self.hidden().join("state").join(format!("{name}.json"))
    }

    /// The lock file of run `name`.
    pub fn run_lock(&self, name: &str) -> PathBuf {
        self.hidden().join("locks").join(format!("{name}.lock"))
    }

    /// The lock a local sweep holds while it runs.
    pub fn sweep_lock(&self) -> PathBuf {
        self.hidden().join("lock")
    }

    fn manifest_lock(&self) -> PathBuf {
        self.hidden().join("manifest.lock")
    }

    /// The log of run `name`.
    pub fn log(&self, name: &str) -> PathBuf {
        self.root.join("logs").join(format!("{name}.log"))
    }

    /// The run directory of `name`.
    pub fn run_dir(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }
}

/// `sweep.json`: the resolved sweep and how it was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRecord {
    /// [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// [`sweep_hash`] of `sweep`: a changed sweep over this directory is refused.
    pub hash: String,
    /// The sweep file as given.
    pub source: PathBuf,
    /// The command line that prepared the directory (the last one, with `--force`).
    pub invocation: Vec<String>,
    /// The resolved sweep.
    pub sweep: Sweep,
}

impl SweepRecord {
    /// The record of `sweep` read from `source`.
    pub fn new(sweep: Sweep, source: &Path, invocation: Vec<String>) -> Self {
        Self {
            format: FORMAT.into(),
            version: VERSION,
            hash: sweep_hash(&sweep),
            source: source.to_path_buf(),
            invocation,
            sweep,
        }
    }

    /// Reads `sweep.json` of `layout`, `None` when there is none.
    pub fn read(layout: &Layout) -> Result<Option<Self>> {
        let path = layout.record();
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(SweepError::io(&path, e)),
        };
        let r: SweepRecord = serde_json::from_str(&text).map_err(|e| SweepError::Corrupt {
            path: path.clone(),
            message: e.to_string(),
        })?;
        if r.format != FORMAT || r.version != VERSION {
            return Err(SweepError::Corrupt {
                path,
                message: format!(
                    "format {} version {}, expected {FORMAT} version {VERSION}",
                    r.format, r.version
                ),
            });
        }
        Ok(Some(r))
    }

    /// Writes `sweep.json` atomically.
    pub fn write(&self, layout: &Layout) -> Result<()> {
        let json = serde_json::to_vec_pretty(self).expect("a sweep record serialises");
        write_atomic(&layout.record(), &json)
    }
}

/// FNV-1a (64 bit) of the runs and the experiment texts, 16 hex digits: what decides whether
/// two sweeps are the same (the sweep file's location and comments do not count).
pub fn sweep_hash(sweep: &Sweep) -> String {
    let exps: Vec<(&str, &str)> = sweep
        .experiments
        .iter()
        .map(|e| (e.name.as_str(), e.text.as_str()))
        .collect();
    let key = serde_json::to_string(&(sweep.quick, &sweep.runs, exps)).expect("serialises");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in key.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// One line of `manifest.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ManifestRow {
    /// Position in the sweep (`sweep run-one --index`, `$SLURM_ARRAY_TASK_ID`).
    pub index: usize,
    /// The run's name (also its directory).
    pub name: String,
    /// What it runs.
    pub settings: RunSpec,
    /// Its run directory, relative to the sweep directory.
    pub dir: String,
    /// Its commands, run in the sweep directory, joined by `&&`.
    pub command: String,
    /// The state, exit code, wall time, attempts.
    #[serde(flatten)]
    pub status: RunStatus,
}

/// Writes `bytes` to `path` atomically (`pgl_env::write_atomic`), with the path in errors.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    pgl_env::write_atomic(path, bytes).map_err(|e| SweepError::io(path, e))
}

/// Reads the state of run `name` (pending when it has none yet).
pub fn read_status(layout: &Layout, name: &str) -> Result<RunStatus> {
    let path = layout.state(name);
    match std::fs::read_to_string(&path) {
        Ok(t) => serde_json::from_str(&t).map_err(|e| SweepError::Corrupt {
            path,
            message: e.to_string(),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(RunStatus::default()),
        Err(e) => Err(SweepError::io(&path, e)),
    }
}

/// Writes the state of run `name` (the caller holds its lock).
pub fn write_status(layout: &Layout, name: &str, status: &RunStatus) -> Result<()> {
    let json = serde_json::to_vec(status).expect("a status serialises");
    write_atomic(&layout.state(name), &json)
}

/// Opens (creating it and its folder) a lock file.
pub fn lock_file(path: &Path) -> Result<File> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| SweepError::io(d, e))?;
    }
    OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map_err(|e| SweepError::io(path, e))
}

/// Takes the lock at `path` without waiting: `Ok(None)` when another process holds it.
pub fn try_lock(path: &Path) -> Result<Option<File>> {
    let f = lock_file(path)?;
    match f.try_lock() {
        Ok(()) => Ok(Some(f)),
        Err(std::fs::TryLockError::WouldBlock) => Ok(None),
        Err(std::fs::TryLockError::Error(e)) => Err(SweepError::io(path, e)),
    }
}

/// The manifest rows of `record` with the current states.
pub fn rows(layout: &Layout, record: &SweepRecord) -> Result<Vec<ManifestRow>> {
    record
        .sweep
        .runs
        .iter()
        .enumerate()
        .map(|(index, run)| {
            let command = steps(run, false)
                .iter()
                .map(|s| s.display())
                .collect::<Vec<_>>()
                .join(" && ");
            Ok(ManifestRow {
                index,
                name: run.name.clone(),
                settings: run.clone(),
                dir: run.name.clone(),
                command,
                status: read_status(layout, &run.name)?,
            })
        })
        .collect()
}

/// Rebuilds `manifest.jsonl` from the state files, under the manifest lock, atomically.
pub fn write_manifest(layout: &Layout, record: &SweepRecord) -> Result<Vec<ManifestRow>> {
    let lock_path = layout.manifest_lock();
    let lock = lock_file(&lock_path)?;
    lock.lock().map_err(|e| SweepError::io(&lock_path, e))?;
    let rows = rows(layout, record)?;
    let mut text = String::new();
    for r in &rows {
        text.push_str(&serde_json::to_string(r).expect("a row serialises"));
        text.push('\n');
    }
    write_atomic(&layout.manifest(), text.as_bytes())?;
    Ok(rows)
}

/// Reads `manifest.jsonl`.
pub fn read_manifest(path: &Path) -> Result<Vec<ManifestRow>> {
    let text = std::fs::read_to_string(path).map_err(|e| SweepError::io(path, e))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|e| SweepError::Corrupt {
                path: path.to_path_buf(),
                message: format!("line {}: {e}", i + 1),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::RunState;

    fn record(algos: &str) -> SweepRecord {
        let text = format!("[sweep]\nalgos = [{algos}]\ngrids = [20]\nseeds = [1, 2]\n");
        let s = Sweep::from_toml_str(&text, Path::new("s.toml"), false).unwrap();
        SweepRecord::new(s, Path::new("s.toml"), vec!["pglqmix".into()])
    }

    #[test]
    fn the_hash_follows_the_runs_not_the_file_location() {
        let a = record("\"vdn\"");
        let mut b = record("\"vdn\"");
        b.source = PathBuf::from("elsewhere/s.toml");
        assert_eq!(a.hash, sweep_hash(&b.sweep));
        assert_ne!(a.hash, record("\"qmix\"").hash);
        let q = Sweep::from_toml_str(
            "[sweep]\nalgos = [\"vdn\"]\ngrids = [20]\nseeds = [1, 2]\n",
            Path::new("s.toml"),
            true,
        )
        .unwrap();
        assert_ne!(a.hash, sweep_hash(&q), "--quick is another sweep");
    }

    #[test]
    fn manifest_rows_carry_the_states_and_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        let rec = record("\"vdn\", \"cbs\"");
        rec.write(&layout).unwrap();
        assert_eq!(SweepRecord::read(&layout).unwrap().unwrap(), rec);
        let done = RunStatus {
            state: RunState::Done,
            exit_code: Some(0),
            steps_done: 4,
            wall_s: 1.5,
            attempts: 1,
            ..Default::default()
        };
        write_status(&layout, "vdn-20-s2", &done).unwrap();
        let rows = write_manifest(&layout, &rec).unwrap();
        assert_eq!(rows.len(), 3);
        let back = read_manifest(&layout.manifest()).unwrap();
        assert_eq!(back, rows);
        assert_eq!(back[1].name, "vdn-20-s2");
        assert_eq!(back[1].status, done);
        assert_eq!(back[0].status.state, RunState::Pending);
        assert_eq!(back[2].index, 2);
        assert!(back[2]
            .command
            .starts_with("pglqmix suite export --size 20"));
        let line = std::fs::read_to_string(layout.manifest()).unwrap();
        let first: serde_json::Value = serde_json::from_str(line.lines().nth(1).unwrap()).unwrap();
        for key in [
            "index",
            "settings",
            "command",
            "dir",
            "state",
            "exit_code",
            "wall_s",
        ] {
            assert!(
                first.get(key).is_some(),
                "manifest lines have `{key}`: {first}"
            );
        }
    }

    #[test]
    fn a_held_run_lock_is_seen_as_busy() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        let held = try_lock(&layout.run_lock("a")).unwrap();
        assert!(held.is_some());
        assert!(try_lock(&layout.run_lock("a")).unwrap().is_none());
        drop(held);
        assert!(try_lock(&layout.run_lock("a")).unwrap().is_some());
    }

    #[test]
    fn a_foreign_record_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        std::fs::write(layout.record(), "{\"format\":\"x\"}").unwrap();
        assert!(matches!(
            SweepRecord::read(&layout),
            Err(SweepError::Corrupt { .. })
        ));
    }
}
