//! Preparing a sweep directory: a new one gets `sweep.json`, the experiment copies and a
//! manifest of pending runs; an existing one is reused when it holds the same sweep (same
//! hash), and refused when it holds another unless `--force`, which keeps the state of every
//! unchanged run, moves the directory of a changed run aside (`<run>.replaced-N`) so it starts
//! afresh, and drops the runs the new sweep no longer has from the manifest (their directories
//! stay).
//!
//! A sweep directory copied without its hidden `.sweep/` folder (a published sweep, or
//! `cp dir/*`) still records every run's state in `manifest.jsonl`: a run without a state file
//! takes its state from there, so finished runs stay finished instead of being started again
//! over their own outputs.

use std::collections::BTreeMap;
use std::path::Path;

use crate::error::{Result, SweepError};
use crate::manifest::{
    read_manifest, write_atomic, write_manifest, write_status, Layout, ManifestRow, SweepRecord,
};
use crate::spec::RunSpec;
use crate::state::RunState;

/// What [`prepare`] found and did.
#[derive(Debug)]
pub struct Prepared {
    /// The record in force.
    pub record: SweepRecord,
    /// The manifest rows with their current states.
    pub rows: Vec<ManifestRow>,
    /// Lines to show the user (reuse, replaced runs, dropped runs).
    pub notes: Vec<String>,
}

/// How run `r` of `old` compares with the same-named run of `new`.
fn same_run(old: &SweepRecord, new: &SweepRecord, r: &RunSpec) -> bool {
    let text = |rec: &SweepRecord, run: &RunSpec| {
        run.experiment
            .as_ref()
            .and_then(|e| rec.sweep.experiment(e))
            .map(|e| e.text.clone())
    };
    old.sweep
        .runs
        .iter()
        .find(|o| o.name == r.name)
        .is_some_and(|o| o == r && text(old, o) == text(new, r))
}

/// A short account of the differences between two sweeps: runs added, removed, changed.
fn differences(old: &SweepRecord, new: &SweepRecord) -> String {
    let names = |rec: &SweepRecord| -> BTreeMap<String, ()> {
        rec.sweep
            .runs
            .iter()
            .map(|r| (r.name.clone(), ()))
            .collect()
    };
    let (o, n) = (names(old), names(new));
    let list = |v: Vec<&String>| {
        let shown: Vec<&str> = v.iter().take(4).map(|s| s.as_str()).collect();
        let more = v.len().saturating_sub(4);
        format!(
            "{}{}",
            shown.join(", "),
            if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            }
        )
    };
    let added: Vec<&String> = n.keys().filter(|k| !o.contains_key(*k)).collect();
    let removed: Vec<&String> = o.keys().filter(|k| !n.contains_key(*k)).collect();
    let changed: Vec<&String> = new
        .sweep
        .runs
        .iter()
        .filter(|r| o.contains_key(&r.name) && !same_run(old, new, r))
        .map(|r| &r.name)
        .collect();
    let mut parts = Vec::new();
    if old.sweep.quick != new.sweep.quick {
        parts.push(format!(
            "--quick was {}",
            if old.sweep.quick {
                "given"
            } else {
                "not given"
            }
        ));
    }
    for (what, v) in [("added", added), ("removed", removed), ("changed", changed)] {
        if !v.is_empty() {
            parts.push(format!("{} run(s) {what}: {}", v.len(), list(v)));
        }
    }
    parts.join("; ")
}

/// Writes the experiment copies, the record and the manifest of `new` into `layout`, checking
/// any sweep already there.
pub fn prepare(layout: &Layout, new: SweepRecord, force: bool) -> Result<Prepared> {
    std::fs::create_dir_all(&layout.root).map_err(|e| SweepError::io(&layout.root, e))?;
    let old = SweepRecord::read(layout)?;
    let mut notes = Vec::new();
    match &old {
        Some(old) if old.hash == new.hash => {
            notes.push(format!(
                "{} holds this sweep already: finished runs are skipped, interrupted ones resumed",
                layout.root.display()
            ));
            restore_states(layout, &mut notes)?;
            // Keep the original record (its invocation), only the rows are refreshed.
            let rows = write_manifest(layout, old)?;
            return Ok(Prepared {
                record: old.clone(),
                rows,
                notes,
            });
        }
        Some(old) if !force => {
            return Err(SweepError::Conflict(format!(
                "{} holds a different sweep ({}; from {}): use another --out, or --force to \
                 replace it (unchanged runs are kept)",
                layout.root.display(),
                differences(old, &new),
                old.source.display()
            )));
        }
        Some(old) => {
            restore_states(layout, &mut notes)?;
            notes.push(format!(
                "replacing the sweep in {}: {}",
                layout.root.display(),
                differences(old, &new)
            ));
            for r in &new.sweep.runs {
                if same_run(old, &new, r) {
                    continue;
                }
                if let Some(aside) = move_aside(layout, &r.name)? {
                    notes.push(format!(
                        "{} changed: its old directory is now {}",
                        r.name,
                        aside.display()
                    ));
                }
                remove_if_exists(&layout.state(&r.name))?;
            }
            for r in &old.sweep.runs {
                if !new.sweep.runs.iter().any(|n| n.name == r.name) {
                    remove_if_exists(&layout.state(&r.name))?;
                    if layout.run_dir(&r.name).exists() {
                        notes.push(format!(
                            "{} is no longer in the sweep; its directory stays",
                            r.name
                        ));
                    }
                }
            }
        }
        None => {
            // A directory that is not a sweep yet: nothing of a run may be in the way.
            if let Some(r) = new
                .sweep
                .runs
                .iter()
                .find(|r| layout.run_dir(&r.name).exists())
            {
                return Err(SweepError::Conflict(format!(
                    "{} already exists and is not part of a sweep: move it or use another --out",
                    layout.run_dir(&r.name).display()
                )));
            }
        }
    }
    for e in &new.sweep.experiments {
        write_atomic(&layout.root.join(e.copy_path()), e.text.as_bytes())?;
    }
    new.write(layout)?;
    let rows = write_manifest(layout, &new)?;
    Ok(Prepared {
        record: new,
        rows,
        notes,
    })
}

/// Gives every run of `manifest.jsonl` that has no state file the state its row records (see
/// the module doc), and says so in `notes`. A run recorded as interrupted (or running) resumes
/// from its checkpoints; a copy without them (published runs have none) cannot, so its
/// directory is moved aside (`RUN.replaced-N`) and the run starts afresh.
fn restore_states(layout: &Layout, notes: &mut Vec<String>) -> Result<()> {
    let path = layout.manifest();
    if !path.exists() {
        return Ok(());
    }
    let mut n = 0;
    for row in read_manifest(&path)? {
        if row.status.state == RunState::Pending || layout.state(&row.name).exists() {
            continue;
        }
        let resumable = matches!(row.status.state, RunState::Done | RunState::Failed)
            || layout.run_dir(&row.name).join("checkpoints").is_dir();
        if resumable {
            write_status(layout, &row.name, &row.status)?;
            n += 1;
        } else if let Some(aside) = move_aside(layout, &row.name)? {
            notes.push(format!(
                "{} was {} and its copy has no checkpoints to resume from: its directory is now \
                 {}, and it starts afresh",
                row.name,
                row.status.state.name(),
                aside.display()
            ));
        }
    }
    if n > 0 {
        notes.push(format!(
            "{n} run(s) had no state file under {}: their states are taken from manifest.jsonl",
            layout.root.join(".sweep").display()
        ));
    }
    Ok(())
}

/// Moves run `name`'s directory, if there is one, to the first free `name.replaced-N`.
fn move_aside(layout: &Layout, name: &str) -> Result<Option<std::path::PathBuf>> {
    let dir = layout.run_dir(name);
    if !dir.exists() {
        return Ok(None);
    }
    let mut k = 1;
    let aside = loop {
        let p = layout.root.join(format!("{name}.replaced-{k}"));
        if !p.exists() {
            break p;
        }
        k += 1;
    };
    std::fs::rename(&dir, &aside).map_err(|e| SweepError::io(&dir, e))?;
    Ok(Some(aside))
}

fn remove_if_exists(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(SweepError::io(path, e)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::{read_status, write_status};
    use crate::spec::Sweep;
    use crate::state::{RunState, RunStatus};

    fn record(seeds: &str) -> SweepRecord {
        let text = format!("[sweep]\nalgos = [\"vdn\"]\ngrids = [20]\nseeds = [{seeds}]\n");
        let s = Sweep::from_toml_str(&text, Path::new("s.toml"), false).unwrap();
        SweepRecord::new(s, Path::new("s.toml"), vec![])
    }

    #[test]
    fn same_sweep_reuses_a_changed_one_is_refused_and_force_keeps_unchanged_runs() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        let p = prepare(&layout, record("1, 2"), false).unwrap();
        assert_eq!(p.rows.len(), 2);
        let done = RunStatus {
            state: RunState::Done,
            attempts: 1,
            ..Default::default()
        };
        write_status(&layout, "vdn-20-s1", &done).unwrap();
        let again = prepare(&layout, record("1, 2"), false).unwrap();
        assert_eq!(again.rows[0].status.state, RunState::Done);

        let e = prepare(&layout, record("1, 3"), false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("different sweep")
                && e.contains("added: vdn-20-s3")
                && e.contains("removed: vdn-20-s2")
                && e.contains("--force"),
            "{e}"
        );
        std::fs::create_dir_all(layout.run_dir("vdn-20-s2")).unwrap();
        let f = prepare(&layout, record("1, 3"), true).unwrap();
        assert_eq!(f.rows.len(), 2);
        assert_eq!(
            read_status(&layout, "vdn-20-s1").unwrap().state,
            RunState::Done
        );
        assert!(
            f.notes.iter().any(|n| n.contains("vdn-20-s2 is no longer")),
            "{:?}",
            f.notes
        );
    }

    #[test]
    fn a_copy_without_its_hidden_state_keeps_the_states_of_its_manifest() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        prepare(&layout, record("1, 2"), false).unwrap();
        let done = RunStatus {
            state: RunState::Done,
            steps_done: 4,
            wall_s: 12.5,
            attempts: 1,
            ..Default::default()
        };
        write_status(&layout, "vdn-20-s1", &done).unwrap();
        prepare(&layout, record("1, 2"), false).unwrap();
        // Published without `.sweep/`: the manifest still says seed 1 is done.
        std::fs::remove_dir_all(dir.path().join(".sweep")).unwrap();
        let p = prepare(&layout, record("1, 2"), false).unwrap();
        assert_eq!(p.rows[0].status, done);
        assert_eq!(p.rows[1].status.state, RunState::Pending);
        assert_eq!(read_status(&layout, "vdn-20-s1").unwrap(), done);
        assert!(
            p.notes
                .iter()
                .any(|n| n.contains("1 run(s)") && n.contains("manifest.jsonl")),
            "{:?}",
            p.notes
        );
        // An interrupted run whose copy has no checkpoints is moved aside and starts afresh.
        let interrupted = RunStatus {
            state: RunState::Interrupted,
            attempts: 1,
            ..Default::default()
        };
        write_status(&layout, "vdn-20-s2", &interrupted).unwrap();
        std::fs::create_dir_all(layout.run_dir("vdn-20-s2")).unwrap();
        prepare(&layout, record("1, 2"), false).unwrap();
        std::fs::remove_dir_all(dir.path().join(".sweep")).unwrap();
        let p = prepare(&layout, record("1, 2"), false).unwrap();
        assert_eq!(p.rows[0].status, done);
        assert_eq!(p.rows[1].status.state, RunState::Pending);
        assert!(!layout.run_dir("vdn-20-s2").exists());
        assert!(dir.path().join("vdn-20-s2.replaced-1").is_dir());
        assert!(
            p.notes
                .iter()
                .any(|n| n.contains("vdn-20-s2 was interrupted") && n.contains("afresh")),
            "{:?}",
            p.notes
        );
        // A state file, where there is one, wins over the manifest's row.
        let again = prepare(&layout, record("1, 2"), false).unwrap();
        assert!(!again.notes.iter().any(|n| n.contains("manifest.jsonl")));
    }

    #[test]
    fn a_run_directory_in_the_way_of_a_new_sweep_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        std::fs::create_dir_all(layout.run_dir("vdn-20-s1")).unwrap();
        let e = prepare(&layout, record("1"), false)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("vdn-20-s1") && e.contains("not part of a sweep"),
            "{e}"
        );
    }

    #[test]
    fn force_moves_a_changed_run_aside() {
        let dir = tempfile::tempdir().unwrap();
        let layout = Layout::new(dir.path());
        prepare(&layout, record("1"), false).unwrap();
        std::fs::create_dir_all(layout.run_dir("vdn-20-s1")).unwrap();
        let mut quick = record("1");
        quick.sweep.runs[0].steps = Some(10);
        quick.hash = crate::manifest::sweep_hash(&quick.sweep);
        let p = prepare(&layout, quick, true).unwrap();
        assert!(dir.path().join("vdn-20-s1.replaced-1").is_dir());
        assert!(!layout.run_dir("vdn-20-s1").exists());
        assert_eq!(p.rows[0].status.state, RunState::Pending);
    }
}
