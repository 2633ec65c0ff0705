//! `pglqmix report RUNS_DIR`: the whole report of a folder of runs, typically a sweep
//! directory (`pglqmix sweep`). It finds the runs (the sweep's `manifest.jsonl` when there is
//! one: names, settings, states, commands; otherwise every subdirectory holding `metrics.csv`
//! or `trajectories.json`), splits them by experiment override, and for each one calls the two
//! existing jobs — [`curves_report`] (Tables 2 and 3, learning curves) and, per grid,
//! [`paths_report`] on the runs' trajectories with the CBS run as reference (Table 4, the gap
//! to CBS, route figures) — and adds the success-rate statistics over seeds
//! ([`crate::success_table`]). `report.md` lists every table, the run directories and the
//! command that made each.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::curve::CurveSpec;
use crate::error::{ReportError, Result};
use crate::io::write_atomic;
use crate::paths::PathOptions;
use crate::pipeline::{curves_report, paths_report, PathsRequest, ReportOutput};
use crate::rliable::BootstrapSpec;
use crate::runs::{group_runs, load_run};
use crate::success_table::{success_csv, success_markdown, success_rows, Score, SuccessMetric};
use crate::tables::display_name;
use crate::traj::{load_suite, load_trajectories};

/// The variant of runs made without an experiment override.
pub const BASELINE: &str = "baseline";

/// Inputs of [`study_report`].
#[derive(Clone, Debug)]
pub struct StudyRequest {
    /// The folder of runs (a sweep directory).
    pub runs_dir: PathBuf,
    /// The output directory.
    pub out: PathBuf,
    /// Curve metric parameters (Tables 2 and 3).
    pub curves: CurveSpec,
    /// Path metric parameters (Table 4).
    pub paths: PathOptions,
    /// The bootstrap of the success-rate intervals.
    pub bootstrap: BootstrapSpec,
}

/// One run found in the folder.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyRun {
    /// Its name (the directory name).
    pub name: String,
    /// Its directory.
    pub dir: PathBuf,
    /// A learner (`metrics.csv`) rather than a planner.
    pub learner: bool,
    /// Algorithm key.
    pub algo: String,
    /// Grid side, when known.
    pub grid: Option<usize>,
    /// The experiment override, [`BASELINE`] for none.
    pub variant: String,
    /// The manifest's state (`done`, `failed`, …), when there is a manifest.
    pub state: Option<String>,
    /// The commands that made it, when there is a manifest.
    pub command: Option<String>,
}

fn json_lines(path: &Path) -> Result<Vec<serde_json::Value>> {
    let text = crate::io::read_to_string(path)?;
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            serde_json::from_str(l).map_err(|source| ReportError::Json {
                path: path.to_path_buf(),
                source,
            })
        })
        .collect()
}

/// The runs of `root`: from `manifest.jsonl` when present, else from its subdirectories.
pub fn discover(root: &Path) -> Result<Vec<StudyRun>> {
    let manifest = root.join("manifest.jsonl");
    if manifest.is_file() {
        let mut runs = Vec::new();
        for v in json_lines(&manifest)? {
            let s = |k: &str| v.get(k).and_then(|x| x.as_str()).map(str::to_string);
            let set = |k: &str| v.get("settings").and_then(|x| x.get(k));
            let (Some(name), Some(dir)) = (s("name"), s("dir")) else {
                return Err(ReportError::Mismatch(format!(
                    "{}: a line without `name` and `dir`",
                    manifest.display()
                )));
            };
            runs.push(StudyRun {
                name,
                dir: root.join(dir),
                learner: set("kind").and_then(|k| k.as_str()) == Some("learner"),
                algo: set("algo")
                    .and_then(|a| a.as_str())
                    .unwrap_or("?")
                    .to_string(),
                grid: set("grid").and_then(|g| g.as_u64()).map(|g| g as usize),
                variant: set("experiment")
                    .and_then(|e| e.as_str())
                    .unwrap_or(BASELINE)
                    .to_string(),
                state: s("state"),
                command: s("command"),
            });
        }
        return Ok(runs);
    }
    let entries = std::fs::read_dir(root).map_err(|e| ReportError::io(root, e))?;
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|d| d.join("metrics.csv").is_file() || d.join("trajectories.json").is_file())
        .collect();
    dirs.sort();
    let mut runs = Vec::new();
    for dir in dirs {
        let name = dir
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        let (learner, algo, grid) = if dir.join("metrics.csv").is_file() {
            let r = load_run(&dir)?;
            (true, r.algo, r.grid)
        } else {
            let t = pgl_env::TrajectoryFile::read(&dir.join("trajectories.json")).map_err(
                |source| ReportError::Env {
                    path: dir.join("trajectories.json"),
                    source,
                },
            )?;
            (false, t.algo, Some(t.suite.size))
        };
        runs.push(StudyRun {
            name,
            dir,
            learner,
            algo,
            grid,
            variant: BASELINE.into(),
            state: None,
            command: None,
        });
    }
    if runs.is_empty() {
        return Err(ReportError::Empty(format!(
            "{}: no manifest.jsonl and no run directory (metrics.csv or trajectories.json) in it",
            root.display()
        )));
    }
    Ok(runs)
}

/// The final greedy success of each run with trajectories on `suite`, missing episodes
/// counting as failures.
fn final_scores(runs: &[&StudyRun], suite: &crate::traj::LoadedSuite) -> Result<Vec<Score>> {
    let n = suite.maps.len() as f64;
    runs.iter()
        .map(|r| {
            let set = load_trajectories(&r.dir.join("trajectories.json"), suite)?;
            let ok = set.episodes.iter().filter(|e| e.success).count() as f64;
            Ok(Score {
                algo: r.algo.clone(),
                grid: r.grid,
                metric: SuccessMetric::Final,
                value: ok / n,
            })
        })
        .collect()
}

/// One variant's report into `out`; returns its Markdown and the files written.
fn variant_report(runs: &[&StudyRun], req: &StudyRequest, out: &Path) -> Result<ReportOutput> {
    let mut o = ReportOutput::default();
    let mut scores = Vec::new();
    let learners: Vec<PathBuf> = runs
        .iter()
        .filter(|r| r.learner && r.dir.join("metrics.csv").is_file())
        .map(|r| r.dir.clone())
        .collect();
    if !learners.is_empty() {
        match curves_report(&learners, &req.curves, out) {
            Ok(c) => {
                o.markdown.push_str(&c.markdown);
                o.files.extend(c.files);
            }
            Err(ReportError::Empty(_)) => o
                .markdown
                .push_str("No learner run has two evaluations yet: no Tables 2 and 3.\n"),
            Err(e) => return Err(e),
        }
        let loaded: Vec<_> = learners
            .iter()
            .map(|d| load_run(d))
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .filter(|r| {
                r.metrics
                    .curve(crate::metrics_csv::RETURN_COLUMN)
                    .is_ok_and(|c| c.len() >= 2)
            })
            .collect();
        if !loaded.is_empty() {
            for g in group_runs(&loaded, &req.curves)? {
                for r in &g.runs {
                    for (metric, value) in [
                        (SuccessMetric::Steady, r.metrics.steady_success),
                        (SuccessMetric::Max, r.metrics.max_success),
                    ] {
                        scores.push(Score {
                            algo: r.algo.clone(),
                            grid: r.grid,
                            metric,
                            value,
                        });
                    }
                }
            }
        }
    }
    let mut by_grid: BTreeMap<Option<usize>, Vec<&StudyRun>> = BTreeMap::new();
    for r in runs
        .iter()
        .filter(|r| r.dir.join("trajectories.json").is_file() && r.dir.join("suite.json").is_file())
    {
        by_grid.entry(r.grid).or_default().push(r);
    }
    for (grid, group) in by_grid {
        let suite_path = group[0].dir.join("suite.json");
        let suite = load_suite(&suite_path)?;
        scores.extend(final_scores(&group, &suite)?);
        let reference = group
            .iter()
            .find(|r| r.algo == "cbs")
            .map(|r| r.dir.join("trajectories.json"));
        let trajectories: Vec<PathBuf> = group
            .iter()
            .map(|r| r.dir.join("trajectories.json"))
            .filter(|t| Some(t) != reference.as_ref())
            .collect();
        if trajectories.is_empty() {
            continue;
        }
        let sub = out.join(grid.map_or("paths".into(), |g| format!("paths_{g}")));
        let p = paths_report(&PathsRequest {
            suite: suite_path,
            trajectories,
            reference,
            out: sub,
            options: req.paths,
            include_failed: false,
            plot_episode: Some(0),
            instances: None,
        })?;
        o.markdown.push('\n');
        o.markdown.push_str(&p.markdown);
        o.files.extend(p.files);
    }
    let rows = success_rows(&scores, &req.bootstrap);
    if !rows.is_empty() {
        let md = success_markdown(&rows, &req.bootstrap);
        for (name, text) in [
            ("success_stats.md", md.clone()),
            ("success_stats.csv", success_csv(&rows)),
        ] {
            let path = out.join(name);
            write_atomic(&path, text.as_bytes())?;
            o.files.push(path);
        }
        o.markdown.push('\n');
        o.markdown.push_str(&md);
    }
    Ok(o)
}

/// The sweep's own command, from `sweep.json` when there is one.
fn sweep_command(root: &Path) -> Option<String> {
    let text = std::fs::read_to_string(root.join("sweep.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let args: Vec<&str> = v
        .get("invocation")?
        .as_array()?
        .iter()
        .filter_map(|a| a.as_str())
        .collect();
    (!args.is_empty()).then(|| args.join(" "))
}

/// The runs, their directories, states and commands, as Markdown.
fn runs_section(root: &Path, runs: &[StudyRun]) -> String {
    let mut s = String::from("## Runs\n\n");
    if let Some(c) = sweep_command(root) {
        s.push_str(&format!(
            "Made by `{c}`; each run's commands ran in {}.\n\n",
            root.display()
        ));
    }
    s.push_str(
        "| Run | Algorithm | Grid | Variant | State | Directory |\n|---|---|---:|---|---|---|\n",
    );
    for r in runs {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            r.name,
            display_name(&r.algo),
            r.grid.map_or("?".into(), |g| format!("{g}³")),
            r.variant,
            r.state.as_deref().unwrap_or("—"),
            r.dir.display()
        ));
    }
    if runs.iter().any(|r| r.command.is_some()) {
        s.push_str("\nCommands (run in the sweep directory):\n\n");
        for r in runs {
            if let Some(c) = &r.command {
                s.push_str(&format!("- {}: `{c}`\n", r.name));
            }
        }
    }
    s
}

/// The whole report of `req.runs_dir` into `req.out`: per variant (one, or a subfolder each
/// when there are several) Tables 2–4, the gap to CBS, the figures and the success-rate
/// statistics; `report.md` with all of it and the runs.
pub fn study_report(req: &StudyRequest) -> Result<ReportOutput> {
    req.curves.validate()?;
    let runs = discover(&req.runs_dir)?;
    // A sweep's run that is not done (pending, running, interrupted, failed) has no final
    // policy and at most a partial curve: it is left out of every table, and said so.
    let finished = |r: &&StudyRun| r.state.as_deref().is_none_or(|s| s == "done");
    let mut variants: BTreeMap<&str, Vec<&StudyRun>> = BTreeMap::new();
    for r in runs.iter().filter(finished) {
        variants.entry(r.variant.as_str()).or_default().push(r);
    }
    let mut not_done: BTreeMap<&str, usize> = BTreeMap::new();
    for r in runs.iter().filter(|r| !finished(r)) {
        *not_done
            .entry(r.state.as_deref().unwrap_or("?"))
            .or_default() += 1;
    }
    let left_out = if not_done.is_empty() {
        String::new()
    } else {
        let counts: Vec<String> = not_done.iter().map(|(s, n)| format!("{n} {s}")).collect();
        format!(
            " Not done, so left out of every table: {} (listed under Runs).",
            counts.join(", ")
        )
    };
    let mut o = ReportOutput::default();
    let mut md = format!(
        "# Report of {}\n\n{} run(s); definitions in docs/REPORT.md.{left_out}\n\n",
        req.runs_dir.display(),
        runs.len()
    );
    let several = variants.len() > 1;
    for (variant, vruns) in &variants {
        let out = if several {
            req.out.join(variant)
        } else {
            req.out.clone()
        };
        let v = variant_report(vruns, req, &out)?;
        if several {
            md.push_str(&format!("## Variant {variant} ({})\n\n", out.display()));
        }
        md.push_str(&v.markdown);
        md.push('\n');
        o.files.extend(v.files);
    }
    md.push_str(&runs_section(&req.runs_dir, &runs));
    let path = req.out.join("report.md");
    write_atomic(&path, md.as_bytes())?;
    o.files.push(path);
    o.markdown = md;
    Ok(o)
}
