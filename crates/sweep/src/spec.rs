//! The sweep file (`experiments/paper.toml`): a `[sweep]` table listing algorithms, grids,
//! seeds and named experiment overrides, read strictly (unknown keys are errors) and resolved
//! into one [`RunSpec`] per run, each with a directory name made from its settings. Every
//! run's training configuration is built and validated here, before anything runs.
//!
//! ```toml
//! [sweep]
//! algos = ["pgl-qmix", "qmix", "cbs"]   # learners and planners (astar, pp, cbs, prior)
//! grids = [20, 30, 40]                  # default [20, 30, 40]
//! seeds = [1, 2, 3]                     # default [1, 2, 3]; learners only
//! # steps = 150000                      # default: the experiment's total_steps
//! # quick_steps = 3000                  # steps of every learner run under --quick
//! # baseline = true                     # also run without any override (default true)
//! [sweep.experiments]                   # optional: name = experiment TOML (relative to this file)
//! pymarl_start = "pymarl_start_20.toml"
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use pgl_learn::{Algo, RunOverrides, TrainConfig};
use serde::{Deserialize, Serialize};

use crate::error::{Result, SweepError};

/// Steps of a learner run under `--quick` when the sweep file does not say.
pub const DEFAULT_QUICK_STEPS: u64 = 4_000;

/// The classical planners a sweep can run (`pglqmix plan --algo`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Planner {
    /// Independent A* per UAV (the prior, flown blindly).
    Astar,
    /// Prioritised planning.
    Pp,
    /// Conflict-based search (optimal).
    Cbs,
    /// The A* prior flown through the environment of the run's experiment (`pglqmix eval
    /// --prior`): independent A* under the paper's rules, the baseline of an experiment's
    /// masks (parked UAVs as obstacles, right of way) otherwise.
    Prior,
}

impl Planner {
    /// Every planner, in the order of the paper's tables.
    pub const ALL: [Planner; 4] = [Planner::Astar, Planner::Pp, Planner::Cbs, Planner::Prior];

    /// The name used on the command line and in run names.
    pub fn name(self) -> &'static str {
        match self {
            Planner::Astar => "astar",
            Planner::Pp => "pp",
            Planner::Cbs => "cbs",
            Planner::Prior => "prior",
        }
    }
}

/// What a run does: train a learner, or solve the suite with a planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", content = "algo", rename_all = "lowercase")]
pub enum RunKind {
    /// `pglqmix train` (then `eval` and `validate`).
    Learner(#[serde(with = "algo_name")] Algo),
    /// `pglqmix plan` (then `validate`).
    Planner(Planner),
}

mod algo_name {
    use pgl_learn::Algo;
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(a: &Algo, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(a.name())
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Algo, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

impl RunKind {
    /// The algorithm's command-line name (`pgl-qmix`, `cbs`, …).
    pub fn algo_name(&self) -> &'static str {
        match self {
            RunKind::Learner(a) => a.name(),
            RunKind::Planner(p) => p.name(),
        }
    }

    /// Parses a name from the sweep file: a learner (`Algo`) or a planner.
    fn parse(s: &str) -> Option<Self> {
        if let Some(p) = Planner::ALL.iter().find(|p| p.name() == s.trim()) {
            return Some(RunKind::Planner(*p));
        }
        s.parse::<Algo>().ok().map(RunKind::Learner)
    }
}

/// One run of a sweep: what it runs, on which grid, with which seed and override.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    /// Directory name under the sweep's output directory, unique in the sweep.
    pub name: String,
    /// Learner or planner.
    #[serde(flatten)]
    pub kind: RunKind,
    /// Side of the cubic grid.
    pub grid: usize,
    /// Master seed (learners; planners are deterministic and have none).
    pub seed: Option<u64>,
    /// Name of the experiment override (`[sweep.experiments]`), if any.
    pub experiment: Option<String>,
    /// Training steps given on the command line (`steps`, or `quick_steps` under `--quick`);
    /// `None`: the experiment's `total_steps`.
    pub steps: Option<u64>,
    /// Evaluation interval given on the command line: under `--quick`, half the steps (two
    /// evaluations, the fewest a learning curve has); `None`: the experiment's.
    pub eval_interval: Option<u64>,
    /// Step limit of an episode (the planners' `--max-steps`), from the resolved config.
    pub max_steps: usize,
}

/// A named experiment override: the TOML text, copied into the sweep directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Experiment {
    /// Its name in `[sweep.experiments]`.
    pub name: String,
    /// The file as the sweep file names it (resolved against the sweep file's folder).
    pub source: PathBuf,
    /// The file's text.
    pub text: String,
}

impl Experiment {
    /// Where the copy lives, relative to the sweep directory.
    pub fn copy_path(&self) -> PathBuf {
        experiment_copy(&self.name)
    }
}

/// The path of experiment `name`'s copy, relative to the sweep directory.
pub fn experiment_copy(name: &str) -> PathBuf {
    PathBuf::from("experiments").join(format!("{name}.toml"))
}

/// A resolved sweep: every run in a fixed order (experiment, grid, algorithm, seed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// Under `--quick`.
    pub quick: bool,
    /// The named overrides, in name order.
    pub experiments: Vec<Experiment>,
    /// The runs.
    pub runs: Vec<RunSpec>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepDoc {
    sweep: RawSweep,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    algos: Vec<String>,
    grids: Option<Vec<i64>>,
    seeds: Option<Vec<i64>>,
    steps: Option<i64>,
    quick_steps: Option<i64>,
    baseline: Option<bool>,
    #[serde(default)]
    experiments: BTreeMap<String, PathBuf>,
}

/// The directory name of a run: `<algo>-<grid>[-s<seed>][-<experiment>]`, e.g.
/// `pgl-qmix-20-s1`, `cbs-30`, `pgl-qmix-20-s1-pymarl_start`.
pub fn run_name(
    kind: &RunKind,
    grid: usize,
    seed: Option<u64>,
    experiment: Option<&str>,
) -> String {
    let mut s = format!("{}-{grid}", kind.algo_name());
    if let Some(seed) = seed {
        s.push_str(&format!("-s{seed}"));
    }
    if let Some(e) = experiment {
        s.push('-');
        s.push_str(e);
    }
    s
}

fn is_valid_name(s: &str) -> bool {
    !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

fn algo_choices() -> String {
    let mut v: Vec<&str> = Algo::every().map(|a| a.name()).collect();
    v.extend(Planner::ALL.iter().map(|p| p.name()));
    v.join(", ")
}

impl Sweep {
    /// Reads and resolves a sweep file. `quick` applies `quick_steps` to every learner run.
    pub fn from_file(path: &Path, quick: bool) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| SweepError::io(path, e))?;
        Self::from_toml_str(&text, path, quick)
    }

    /// Resolves the text of a sweep file; `path` names it in errors and anchors the relative
    /// paths of its experiment files.
    pub fn from_toml_str(text: &str, path: &Path, quick: bool) -> Result<Self> {
        let doc: SweepDoc = toml::from_str(text).map_err(|e| SweepError::Parse {
            path: path.to_path_buf(),
            message: e.message().to_string()
                + &e.span()
                    .map(|s| format!(" (at byte {})", s.start))
                    .unwrap_or_default(),
        })?;
        let raw = doc.sweep;
        let invalid = |field: &str, value: String, allowed: &str| SweepError::Invalid {
            path: path.to_path_buf(),
            field: format!("sweep.{field}"),
            value,
            allowed: allowed.to_string(),
        };
        if raw.algos.is_empty() {
            return Err(invalid("algos", "[]".into(), "list at least one algorithm"));
        }
        let mut kinds = Vec::new();
        for a in &raw.algos {
            let k = RunKind::parse(a).ok_or_else(|| {
                invalid(
                    "algos",
                    format!("{a:?}"),
                    &format!("one of {}", algo_choices()),
                )
            })?;
            if kinds.contains(&k) {
                return Err(invalid("algos", format!("{a:?}"), "each algorithm once"));
            }
            kinds.push(k);
        }
        let positive = |field: &str, xs: &[i64]| -> Result<Vec<u64>> {
            if xs.is_empty() {
                return Err(invalid(field, "[]".into(), "list at least one value"));
            }
            let mut out = Vec::new();
            for &x in xs {
                let v = u64::try_from(x)
                    .map_err(|_| invalid(field, x.to_string(), "non-negative integers"))?;
                if out.contains(&v) {
                    return Err(invalid(field, x.to_string(), "each value once"));
                }
                out.push(v);
            }
            Ok(out)
        };
        let grids: Vec<usize> = positive("grids", raw.grids.as_deref().unwrap_or(&[20, 30, 40]))?
            .into_iter()
            .map(|g| g as usize)
            .collect();
        if let Some(&g) = grids.iter().find(|&&g| g < 4) {
            return Err(invalid("grids", g.to_string(), "cube sides of at least 4"));
        }
        let seeds = positive("seeds", raw.seeds.as_deref().unwrap_or(&[1, 2, 3]))?;
        let steps_field = |field: &str, v: Option<i64>| -> Result<Option<u64>> {
            v.map(|s| {
                u64::try_from(s)
                    .ok()
                    .filter(|&s| s > 0)
                    .ok_or_else(|| invalid(field, s.to_string(), "a positive number of steps"))
            })
            .transpose()
        };
        let steps = steps_field("steps", raw.steps)?;
        let quick_steps =
            steps_field("quick_steps", raw.quick_steps)?.unwrap_or(DEFAULT_QUICK_STEPS);
        let run_steps = if quick { Some(quick_steps) } else { steps };
        let eval_interval = quick.then_some((quick_steps / 2).max(1));

        let base = path.parent().unwrap_or(Path::new("."));
        let mut experiments = Vec::new();
        for (name, file) in &raw.experiments {
            if !is_valid_name(name) {
                return Err(invalid(
                    "experiments",
                    format!("{name:?}"),
                    "names of letters, digits, '_' and '-'",
                ));
            }
            let source = base.join(file);
            let text = std::fs::read_to_string(&source).map_err(|e| {
                invalid(
                    &format!("experiments.{name}"),
                    format!("{:?}", file.display().to_string()),
                    &format!("an experiment TOML file ({}: {e})", source.display()),
                )
            })?;
            experiments.push(Experiment {
                name: name.clone(),
                source,
                text,
            });
        }
        let baseline = raw.baseline.unwrap_or(true);
        if !baseline && experiments.is_empty() {
            return Err(invalid(
                "baseline",
                "false".into(),
                "true, or name at least one experiment in [sweep.experiments]",
            ));
        }
        let variants: Vec<Option<&Experiment>> = baseline
            .then_some(None)
            .into_iter()
            .chain(experiments.iter().map(Some))
            .collect();

        let mut runs = Vec::new();
        for exp in &variants {
            for &grid in &grids {
                for kind in &kinds {
                    let seeds: Vec<Option<u64>> = match kind {
                        RunKind::Learner(_) => seeds.iter().map(|&s| Some(s)).collect(),
                        RunKind::Planner(_) => vec![None],
                    };
                    for seed in seeds {
                        let name = run_name(kind, grid, seed, exp.map(|e| e.name.as_str()));
                        let learner = matches!(kind, RunKind::Learner(_));
                        let (steps, eval_interval) = if learner {
                            (run_steps, eval_interval)
                        } else {
                            (None, None)
                        };
                        let cfg =
                            resolve_config(&name, *kind, grid, seed, *exp, steps, eval_interval)?;
                        runs.push(RunSpec {
                            name,
                            kind: *kind,
                            grid,
                            seed,
                            experiment: exp.map(|e| e.name.clone()),
                            steps,
                            eval_interval,
                            max_steps: cfg.env.max_steps,
                        });
                    }
                }
            }
        }
        Ok(Sweep {
            quick,
            experiments,
            runs,
        })
    }

    /// The experiment named `name`.
    pub fn experiment(&self, name: &str) -> Option<&Experiment> {
        self.experiments.iter().find(|e| e.name == name)
    }
}

/// The training configuration a run uses (planners: the one whose evaluation suite they solve),
/// validated now so that a bad override fails before any run starts.
fn resolve_config(
    name: &str,
    kind: RunKind,
    grid: usize,
    seed: Option<u64>,
    exp: Option<&Experiment>,
    steps: Option<u64>,
    eval_interval: Option<u64>,
) -> Result<TrainConfig> {
    let overrides = RunOverrides {
        algo: match kind {
            RunKind::Learner(a) => Some(a),
            RunKind::Planner(_) => None,
        },
        grid: Some(grid),
        seed,
        total_steps: steps,
        eval_interval,
    };
    TrainConfig::load_with(exp.map(|e| e.source.as_path()), &overrides).map_err(|e| {
        SweepError::Config {
            run: name.to_string(),
            message: e.to_string(),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep(text: &str) -> Result<Sweep> {
        Sweep::from_toml_str(text, Path::new("s.toml"), false)
    }

    #[test]
    fn run_names_come_from_the_settings() {
        let l = RunKind::Learner(Algo::PglQmix);
        assert_eq!(run_name(&l, 20, Some(1), None), "pgl-qmix-20-s1");
        assert_eq!(
            run_name(&l, 20, Some(1), Some("pymarl_start")),
            "pgl-qmix-20-s1-pymarl_start"
        );
        assert_eq!(
            run_name(&RunKind::Planner(Planner::Cbs), 30, None, None),
            "cbs-30"
        );
    }

    #[test]
    fn defaults_order_and_counts() {
        let s = sweep("[sweep]\nalgos = [\"vdn\", \"cbs\"]\n").unwrap();
        // 3 grids × (3 seeds of vdn + cbs).
        assert_eq!(s.runs.len(), 12);
        let names: Vec<&str> = s.runs.iter().take(4).map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["vdn-20-s1", "vdn-20-s2", "vdn-20-s3", "cbs-20"]);
        assert_eq!(s.runs[3].seed, None);
        assert_eq!(s.runs[3].steps, None);
        assert_eq!(s.runs[0].max_steps, TrainConfig::default().env.max_steps);
        let q = Sweep::from_toml_str(
            "[sweep]\nalgos = [\"vdn\", \"cbs\"]\n",
            Path::new("s"),
            true,
        )
        .unwrap();
        assert_eq!(q.runs[0].steps, Some(DEFAULT_QUICK_STEPS));
        assert_eq!(q.runs[0].eval_interval, Some(DEFAULT_QUICK_STEPS / 2));
        assert_eq!(q.runs[3].steps, None, "planners take no steps");
        assert_eq!(q.runs[3].eval_interval, None);
    }

    #[test]
    fn experiments_are_read_relative_to_the_sweep_file() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("small.toml"), "eval_count = 8\n").unwrap();
        let path = dir.path().join("s.toml");
        let text = "[sweep]\nalgos = [\"qmix\"]\ngrids = [20]\nseeds = [4]\nbaseline = false\n\
                    [sweep.experiments]\nsmall = \"small.toml\"\n";
        let s = Sweep::from_toml_str(text, &path, false).unwrap();
        assert_eq!(s.runs.len(), 1);
        assert_eq!(s.runs[0].name, "qmix-20-s4-small");
        assert_eq!(s.experiment("small").unwrap().text, "eval_count = 8\n");
    }

    #[test]
    fn bad_fields_are_named_with_their_value() {
        let e = sweep("[sweep]\nalgos = [\"ippo\"]\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sweep.algos") && e.contains("ippo") && e.contains("cbs"),
            "{e}"
        );
        let e = sweep("[sweep]\nalgos = [\"vdn\"]\nseed = [1]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown field `seed`"), "{e}");
        let e = sweep("[sweep]\nalgos = [\"vdn\"]\ngrids = [2]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sweep.grids") && e.contains("at least 4"), "{e}");
        let e = sweep("[sweep]\nalgos = [\"vdn\"]\nsteps = 0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sweep.steps") && e.contains("positive"), "{e}");
        let e = sweep("[sweep]\nalgos = [\"vdn\", \"vdn\"]\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("each algorithm once"), "{e}");
        let e = sweep("[sweep]\nalgos = [\"vdn\"]\n[sweep.experiments]\nx = \"nope.toml\"\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("sweep.experiments.x") && e.contains("nope.toml"),
            "{e}"
        );
        let e = sweep("algos = [\"vdn\"]\n").unwrap_err().to_string();
        assert!(e.contains("sweep"), "{e}");
    }

    #[test]
    fn a_bad_override_fails_before_running() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("bad.toml"), "gamma = 2.0\n").unwrap();
        let text =
            "[sweep]\nalgos = [\"vdn\"]\ngrids = [20]\n[sweep.experiments]\nbad = \"bad.toml\"\n";
        let e = Sweep::from_toml_str(text, &dir.path().join("s.toml"), false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("vdn-20-s1-bad") && e.contains("gamma"), "{e}");
    }
}
