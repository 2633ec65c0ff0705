//! The two report jobs end to end, as library functions so that the CLI (`pglqmix report
//! curves|paths`) only parses arguments: read the inputs, compute, write every artefact
//! atomically into one output directory, and return the Markdown summary to print.
//!
//! `curves`: run directories → `curves.md` (Tables 2 and 3), `table2.csv`, `table3.csv`,
//! `runs.csv`, and per grid `reward_<n>.svg`, `success_<n>.svg` (and `.png` of each).
//! `paths`: suite + trajectory files (+ CBS reference) → `paths.md` (Table 4 smoothed and raw,
//! optimality gap), `table4_smoothed.csv`, `table4_raw.csv`, `episodes.csv`, `gap.csv`, and
//! `episode<k>_<algo>.svg` projections of one episode per algorithm, the same as `.png`, and
//! `episode<k>_<algo>_iso.png`, an isometric 3D still of the map with the routes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use pgl_env::Pos;

use crate::bspline::SmoothedPath;
use crate::curve::CurveSpec;
use crate::error::{ReportError, Result};
use crate::failures::{count_failures, failure_table};
use crate::gap::{gap_table, optimality_gap};
use crate::io::write_atomic;
use crate::metrics_csv::{RETURN_COLUMN, SUCCESS_COLUMN};
use crate::path_table::{episodes_table, measure_set, table4, RouteKind};
use crate::paths::PathOptions;
use crate::plots::{curve_plot, trajectory_plot, Band, RouteView};
use crate::png::{curve_png, iso_png, routes_png};
use crate::runs::{group_runs, load_run, runs_table, table2, table3};
use crate::tables::{display_name, Table};
use crate::traj::{load_suite, load_trajectories};

/// What a report job wrote.
#[derive(Clone, Debug, Default)]
pub struct ReportOutput {
    /// The Markdown tables (also written to `curves.md` / `paths.md`).
    pub markdown: String,
    /// Every file written, in order.
    pub files: Vec<PathBuf>,
}

impl ReportOutput {
    fn write(&mut self, out: &Path, name: &str, content: impl AsRef<[u8]>) -> Result<()> {
        let path = out.join(name);
        write_atomic(&path, content.as_ref())?;
        self.files.push(path);
        Ok(())
    }

    fn table(&mut self, out: &Path, stem: &str, t: &Table) -> Result<()> {
        self.write(out, &format!("{stem}.csv"), t.to_csv())
    }
}

/// Expands the `--runs` arguments: a directory holding `metrics.csv` is a run; any other
/// directory stands for its immediate subdirectories that are runs (sorted by name), so
/// `--runs runs/` reports every run under `runs/`.
pub fn expand_run_dirs(paths: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in paths {
        if p.join("metrics.csv").is_file() {
            out.push(p.clone());
            continue;
        }
        let entries = std::fs::read_dir(p).map_err(|e| ReportError::io(p, e))?;
        let mut subs: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|d| d.join("metrics.csv").is_file())
            .collect();
        if subs.is_empty() {
            return Err(ReportError::Empty(format!(
                "{}: neither a run directory (no metrics.csv) nor a folder of runs",
                p.display()
            )));
        }
        subs.sort();
        out.append(&mut subs);
    }
    Ok(out)
}

/// Tables 2 and 3 and the learning-curve figures from run directories.
pub fn curves_report(runs: &[PathBuf], spec: &CurveSpec, out: &Path) -> Result<ReportOutput> {
    spec.validate()?;
    let dirs = expand_run_dirs(runs)?;
    // A run that has just started (fewer than two evaluations) is skipped and named, so one
    // fresh directory does not stop the report of a whole folder.
    let mut loaded = Vec::new();
    let mut skipped = Vec::new();
    for d in &dirs {
        let run = load_run(d)?;
        let evals = run.metrics.curve(RETURN_COLUMN)?.len();
        if evals < 2 {
            skipped.push(format!("{} ({evals} evaluation(s))", d.display()));
        } else {
            loaded.push(run);
        }
    }
    let groups = group_runs(&loaded, spec)?;
    let mut o = ReportOutput::default();
    let (t2, t3) = (table2(&groups, spec), table3(&groups, spec));
    let skipped_note = if skipped.is_empty() {
        String::new()
    } else {
        format!(" Skipped, too short: {}.", skipped.join(", "))
    };
    o.markdown = format!(
        "# Learning curves\n\n{} run(s); definitions in docs/REPORT.md.{skipped_note}\n\n{}\n{}",
        loaded.len(),
        t2.to_markdown(),
        t3.to_markdown()
    );
    let md = o.markdown.clone();
    o.write(out, "curves.md", &md)?;
    o.table(out, "table2", &t2)?;
    o.table(out, "table3", &t3)?;
    o.table(out, "runs", &runs_table(&groups))?;

    // One figure per grid, one band per algorithm (groups are already in paper order).
    let mut by_grid: BTreeMap<Option<usize>, Vec<(Band, Band)>> = BTreeMap::new();
    for g in &groups {
        let pick = |col: &str| {
            g.runs
                .iter()
                .map(|r| {
                    let c = loaded[r.index].metrics.curve(col)?;
                    Ok(match spec.max_step {
                        Some(m) => c.truncated(m),
                        None => c,
                    })
                })
                .collect::<Result<Vec<_>>>()
        };
        let name = display_name(&g.algo);
        if let (Some(r), Some(s)) = (
            Band::from_curves(&name, &pick(RETURN_COLUMN)?),
            Band::from_curves(&name, &pick(SUCCESS_COLUMN)?),
        ) {
            by_grid.entry(g.grid).or_default().push((r, s));
        }
    }
    for (grid, bands) in by_grid {
        let (suffix, label) = match grid {
            Some(n) => (format!("_{n}"), format!(", {n}³")),
            None => (String::new(), String::new()),
        };
        let (rew, suc): (Vec<Band>, Vec<Band>) = bands.into_iter().unzip();
        let figures = [
            (
                "reward",
                &rew,
                format!("Evaluation return{label}"),
                "mean greedy return",
                1.0,
                None,
            ),
            (
                "success",
                &suc,
                format!("Evaluation success{label}"),
                "success rate (%)",
                100.0,
                Some((0.0, 100.0)),
            ),
        ];
        for (stem, bands, title, y_label, scale, range) in figures {
            let svg = curve_plot(bands, &title, y_label, scale, range);
            o.write(out, &format!("{stem}{suffix}.svg"), &svg)?;
            let png = curve_png(bands, &title, y_label, scale, range)?;
            o.write(out, &format!("{stem}{suffix}.png"), &png)?;
        }
    }
    Ok(o)
}

/// Inputs of [`paths_report`].
#[derive(Clone, Debug)]
pub struct PathsRequest {
    /// The suite file the trajectories were produced on.
    pub suite: PathBuf,
    /// Trajectory files; files with the same algorithm are pooled.
    pub trajectories: Vec<PathBuf>,
    /// CBS (or any reference planner) trajectories on the same suite, for the optimality gap.
    pub reference: Option<PathBuf>,
    /// Output directory.
    pub out: PathBuf,
    /// Smoothing and obstacle conventions.
    pub options: PathOptions,
    /// Measure failed episodes too (default: successful ones only).
    pub include_failed: bool,
    /// Episode (instance index) drawn for each algorithm; `None` draws nothing.
    pub plot_episode: Option<usize>,
    /// Count only these instances (an explicit subset); `None`: every instance of the suite,
    /// a missing episode being a failure.
    pub instances: Option<Vec<usize>>,
}

/// Row labels of `paths`: each file's name, lengthened by its parent folders until every label
/// is distinct (a sweep's `qmix-20-s1/trajectories.json` and `qmix-20-s2/trajectories.json`);
/// the same path given twice keeps its whole display.
fn file_labels(paths: &[&Path]) -> Vec<String> {
    let parts: Vec<Vec<String>> = paths
        .iter()
        .map(|p| {
            p.components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect()
        })
        .collect();
    let longest = parts.iter().map(Vec::len).max().unwrap_or(1);
    for k in 1..=longest {
        let labels: Vec<String> = parts
            .iter()
            .map(|c| c[c.len().saturating_sub(k)..].join("/"))
            .collect();
        let distinct: std::collections::HashSet<&String> = labels.iter().collect();
        if distinct.len() == labels.len() {
            return labels;
        }
    }
    paths.iter().map(|p| p.display().to_string()).collect()
}

/// The instances a report counts (ascending), checked against the suite's `n` instances.
fn counted_instances(req: &PathsRequest, n: usize) -> Result<Vec<usize>> {
    if let Some(k) = req.plot_episode.filter(|&k| k >= n) {
        return Err(ReportError::Mismatch(format!(
            "--plot-episode {k} is not an instance of {}, which has {n} (0 to {})",
            req.suite.display(),
            n.saturating_sub(1)
        )));
    }
    let Some(v) = &req.instances else {
        return Ok((0..n).collect());
    };
    if let Some(&k) = v.iter().find(|&&k| k >= n) {
        return Err(ReportError::Mismatch(format!(
            "--instances {k} is not an instance of {}, which has {n} (0 to {})",
            req.suite.display(),
            n.saturating_sub(1)
        )));
    }
    let mut v = v.clone();
    v.sort_unstable();
    v.dedup();
    Ok(v)
}

/// Keeps the episodes of the counted instances; returns the counted instances it lacks.
fn restrict(set: &mut crate::episodes::TrajectorySet, counted: &[usize]) -> Vec<usize> {
    set.episodes
        .retain(|e| counted.binary_search(&e.index).is_ok());
    counted
        .iter()
        .copied()
        .filter(|&k| set.episode(k).is_none())
        .collect()
}

/// The Markdown line that says which instances were counted and what each file lacks.
fn coverage_note(
    req: &PathsRequest,
    n: usize,
    counted: &[usize],
    missing: &[(String, Vec<usize>)],
) -> String {
    let list = |xs: &[usize]| {
        xs.iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut note = match req.instances {
        Some(_) => format!(
            "Instances counted: {} of the suite's {n} (--instances {}).",
            counted.len(),
            list(counted)
        ),
        None => format!("Instances counted: all {n} of the suite."),
    };
    let lacking: Vec<String> = missing
        .iter()
        .filter(|(_, m)| !m.is_empty())
        .map(|(f, m)| format!("{f} lacks {} ({})", m.len(), list(m)))
        .collect();
    if lacking.is_empty() {
        note.push_str(" No episode is missing.");
    } else {
        note.push_str(&format!(
            " Missing episodes count as failures: {}.",
            lacking.join("; ")
        ));
    }
    note
}

/// A file-name-safe version of a label.
fn slug(label: &str) -> String {
    label
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Table 4 (smoothed and raw), the optimality gap and the trajectory figures.
pub fn paths_report(req: &PathsRequest) -> Result<ReportOutput> {
    if req.trajectories.is_empty() {
        return Err(ReportError::Empty("no trajectory files given".into()));
    }
    let suite = load_suite(&req.suite)?;
    let n = suite.maps.len();
    let counted = counted_instances(req, n)?;
    let ref_row = req
        .reference
        .as_ref()
        .filter(|rp| !req.trajectories.contains(rp));
    let labelled: Vec<&Path> = req
        .trajectories
        .iter()
        .chain(ref_row)
        .map(PathBuf::as_path)
        .collect();
    let labels = file_labels(&labelled);
    let mut missing = Vec::new();
    let mut sets = Vec::new();
    for (t, label) in req.trajectories.iter().zip(&labels) {
        let mut set = load_trajectories(t, &suite)?;
        missing.push((label.clone(), restrict(&mut set, &counted)));
        sets.push(set);
    }
    let mut reference = req
        .reference
        .as_ref()
        .map(|r| load_trajectories(r, &suite))
        .transpose()?;
    if let (Some(r), Some(rp)) = (&mut reference, &req.reference) {
        let lacks = restrict(r, &counted);
        if !req.trajectories.contains(rp) {
            missing.push((labels[req.trajectories.len()].clone(), lacks));
        }
    }
    let files: Vec<String> = missing.iter().map(|(f, _)| f.clone()).collect();
    // The reference is a row of Table 4 too, unless it was also given as a trajectory file.
    let mut measured_inputs: Vec<&crate::episodes::TrajectorySet> = sets.iter().collect();
    if let (Some(r), Some(rp)) = (&reference, &req.reference) {
        if !req.trajectories.contains(rp) {
            measured_inputs.push(r);
        }
    }
    let measured = measured_inputs
        .iter()
        .zip(&files)
        .map(|(s, f)| {
            let mut m = measure_set(s, &suite.maps, &req.options, req.include_failed)?;
            m.file = Some(f.clone());
            m.total = counted.len();
            Ok(m)
        })
        .collect::<Result<Vec<_>>>()?;

    let mut o = ReportOutput::default();
    let smooth = table4(&measured, RouteKind::Smoothed);
    let raw = table4(&measured, RouteKind::Raw);
    let mut md = format!(
        "# Path quality on {} ({} instances, {}³)\n\nDefinitions in docs/REPORT.md; smoothing: \
         clamped uniform cubic B-spline, {} samples per step. {}\n\n{}\n{}",
        suite.path.display(),
        suite.maps.len(),
        suite.size,
        req.options.samples_per_step,
        coverage_note(req, n, &counted, &missing),
        smooth.to_markdown(),
        raw.to_markdown()
    );
    o.table(&req.out, "table4_smoothed", &smooth)?;
    o.table(&req.out, "table4_raw", &raw)?;
    o.table(&req.out, "episodes", &episodes_table(&measured))?;
    if let Some(r) = &reference {
        let gaps = sets
            .iter()
            .zip(&files)
            .map(|(s, f)| {
                let mut g = optimality_gap(s, r)?.over_counted(counted.len());
                g.file = Some(f.clone());
                Ok(g)
            })
            .collect::<Result<Vec<_>>>()?;
        let t = gap_table(&gaps);
        md.push('\n');
        md.push_str(&t.to_markdown());
        o.table(&req.out, "gap", &t)?;
    }
    // The rules' collision distance of every suite: the environment's default (the paper's
    // d_min = 1 voxel), which the validator uses too.
    let d_min = pgl_env::EnvConfig::default().d_min;
    let failures: Vec<_> = measured_inputs
        .iter()
        .zip(&files)
        .map(|(s, f)| count_failures(s, f, &suite.maps, &suite.targets, d_min))
        .collect();
    let t = failure_table(&failures);
    md.push('\n');
    md.push_str(&t.to_markdown());
    o.table(&req.out, "failures", &t)?;
    o.markdown = md.clone();
    o.write(&req.out, "paths.md", &md)?;

    if let Some(k) = req.plot_episode {
        let mut drawn = std::collections::BTreeSet::new();
        for s in &measured_inputs {
            let Some(e) = s.episode(k) else { continue };
            if !drawn.insert(s.label.clone()) {
                continue; // one figure per algorithm: the first file of its label
            }
            let routes = e.routes_on_map(suite.maps[k].dims());
            // (UAV, route, smoothing); an empty route (a UAV recorded only off the map) is
            // left out.
            let smoothed: Vec<(usize, &Vec<Pos>, SmoothedPath)> = routes
                .iter()
                .enumerate()
                .filter_map(|(i, r)| {
                    let f: Vec<[f64; 3]> = r
                        .iter()
                        .map(|p| [p.x as f64, p.y as f64, p.z as f64])
                        .collect();
                    SmoothedPath::from_route(&f, req.options.samples_per_step).map(|s| (i, r, s))
                })
                .collect();
            let views: Vec<RouteView> = smoothed
                .iter()
                .map(|(i, raw, smoothed)| RouteView {
                    raw,
                    smoothed,
                    target: suite.targets[k].get(*i).copied(),
                })
                .collect();
            let outcome = if e.success { "success" } else { "failure" };
            let title = format!("{}, instance {k} ({outcome})", display_name(&s.label));
            let svg = trajectory_plot(&suite.maps[k], &views, &title);
            let stem = format!("episode{k}_{}", slug(&s.label));
            o.write(&req.out, &format!("{stem}.svg"), &svg)?;
            let png = routes_png(&suite.maps[k], &views, &title)?;
            o.write(&req.out, &format!("{stem}.png"), &png)?;
            let png = iso_png(&suite.maps[k], &views, &title)?;
            o.write(&req.out, &format!("{stem}_iso.png"), &png)?;
        }
    }
    Ok(o)
}

#[cfg(test)]
mod tests {
    use super::file_labels;
    use std::path::Path;

    #[test]
    fn labels_grow_until_distinct() {
        let p = |s: &'static str| Path::new(s);
        // Distinct names stay names.
        assert_eq!(
            file_labels(&[p("a/astar.json"), p("b/cbs.json")]),
            ["astar.json", "cbs.json"]
        );
        // A sweep's runs share the name: the run folder tells them apart.
        assert_eq!(
            file_labels(&[
                p("sweep/qmix-20-s1/trajectories.json"),
                p("sweep/qmix-20-s2/trajectories.json"),
                p("results/pgl-qmix-20/cbs.json"),
            ]),
            [
                "qmix-20-s1/trajectories.json",
                "qmix-20-s2/trajectories.json",
                "pgl-qmix-20/cbs.json"
            ]
        );
        // Paths of different depths.
        assert_eq!(
            file_labels(&[p("t.json"), p("x/t.json")]),
            ["t.json", "x/t.json"]
        );
        // The same file twice cannot be told apart: whole paths.
        assert_eq!(
            file_labels(&[p("r/t.json"), p("r/t.json")]),
            ["r/t.json", "r/t.json"]
        );
    }
}
