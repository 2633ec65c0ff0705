//! The commands of one run, each a child process of the `pglqmix` binary run in the sweep
//! directory (so every path is relative to it and the directory can be moved):
//!
//! - learner: `train` (or `train --resume DIR` when DIR already holds a run), `suite export
//!   --train-config DIR/config.toml` (the suite the trainer evaluated on), `eval --suite` on
//!   that file (greedy trajectories of the best checkpoint), `validate --json`;
//! - planner: `suite export` (the evaluation suite of the run's configuration), `plan`
//!   (for `prior`: `eval --prior` in the experiment's environment), `validate --json`.
//!
//! Every step but `train` is quick and idempotent, so an interrupted run resumes at its first
//! unfinished step and only `train` needs its own resume logic.

use std::path::{Path, PathBuf};

use crate::spec::{experiment_copy, Planner, RunKind, RunSpec};

/// The files a run leaves in its directory besides the learner's own.
pub const SUITE_FILE: &str = "suite.json";
/// The greedy (learner) or planned trajectories.
pub const TRAJECTORIES_FILE: &str = "trajectories.json";
/// `pglqmix validate --json` of the trajectories.
pub const VALIDATION_FILE: &str = "validation.json";
/// The planner's per-instance statistics.
pub const STATS_FILE: &str = "stats.json";

/// One child process of a run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Step {
    /// Short name for messages (`train`, `suite`, `eval`, `plan`, `validate`).
    pub name: &'static str,
    /// Arguments after the program name.
    pub args: Vec<String>,
    /// Where the step's standard output goes (relative to the sweep directory); `None`: the
    /// run's log.
    pub stdout: Option<PathBuf>,
}

impl Step {
    fn new(name: &'static str, args: &[&str]) -> Self {
        Self {
            name,
            args: args.iter().map(|s| s.to_string()).collect(),
            stdout: None,
        }
    }

    /// The command as a shell would read it (`pglqmix train --algo …`).
    pub fn display(&self) -> String {
        let mut s = String::from("pglqmix");
        for a in &self.args {
            s.push(' ');
            if a.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_./=:,".contains(c))
            {
                s.push_str(a);
            } else {
                s.push_str(&format!("'{}'", a.replace('\'', "'\\''")));
            }
        }
        if let Some(o) = &self.stdout {
            s.push_str(&format!(" > {}", o.display()));
        }
        s
    }
}

fn join(dir: &str, file: &str) -> String {
    Path::new(dir).join(file).display().to_string()
}

/// The train step: a fresh run, or `train --resume` when `resume` (the directory already holds
/// a run: a `config.toml`).
pub fn train_step(run: &RunSpec, resume: bool) -> Step {
    let dir = run.name.as_str();
    if resume {
        return Step::new("train", &["train", "--resume", dir, "--quiet"]);
    }
    let RunKind::Learner(algo) = run.kind else {
        unreachable!("train_step of a planner run")
    };
    let mut args: Vec<String> = vec![
        "train".into(),
        "--algo".into(),
        algo.name().into(),
        "--grid".into(),
        run.grid.to_string(),
    ];
    if let Some(s) = run.seed {
        args.extend(["--seed".into(), s.to_string()]);
    }
    if let Some(e) = &run.experiment {
        args.extend(["--config".into(), experiment_copy(e).display().to_string()]);
    }
    if let Some(s) = run.steps {
        args.extend(["--steps".into(), s.to_string()]);
    }
    if let Some(k) = run.eval_interval {
        args.extend(["--eval-interval".into(), k.to_string()]);
    }
    args.extend(["--out".into(), dir.into(), "--quiet".into()]);
    Step {
        name: "train",
        args,
        stdout: None,
    }
}

/// Every step of `run`, the train step as for a fresh run (`resume`: as for a resumed one).
pub fn steps(run: &RunSpec, resume: bool) -> Vec<Step> {
    let dir = run.name.as_str();
    let suite = join(dir, SUITE_FILE);
    let traj = join(dir, TRAJECTORIES_FILE);
    let max = run.max_steps.to_string();
    let mut validate = Step::new(
        "validate",
        &[
            "validate",
            "--suite",
            &suite,
            "--trajectories",
            &traj,
            "--max-steps",
            &max,
            "--json",
        ],
    );
    validate.stdout = Some(PathBuf::from(join(dir, VALIDATION_FILE)));
    match run.kind {
        RunKind::Learner(_) => vec![
            train_step(run, resume),
            Step::new(
                "suite",
                &[
                    "suite",
                    "export",
                    "--train-config",
                    &join(dir, "config.toml"),
                    "--out",
                    &suite,
                ],
            ),
            Step::new(
                "eval",
                &[
                    "eval",
                    "--checkpoint",
                    dir,
                    "--suite",
                    &suite,
                    "--out",
                    &traj,
                ],
            ),
            validate,
        ],
        RunKind::Planner(p) => {
            let grid = run.grid.to_string();
            let mut export = vec!["suite", "export", "--size", &grid];
            let copy = run
                .experiment
                .as_ref()
                .map(|e| experiment_copy(e).display().to_string());
            if let Some(c) = &copy {
                export.extend(["--train-config", c]);
            }
            export.extend(["--out", &suite]);
            if p == Planner::Prior {
                let mut fly = vec!["eval", "--prior", "--suite", &suite];
                if let Some(c) = &copy {
                    fly.extend(["--train-config", c]);
                }
                fly.extend(["--out", &traj]);
                return vec![
                    Step::new("suite", &export),
                    Step::new("plan", &fly),
                    validate,
                ];
            }
            vec![
                Step::new("suite", &export),
                Step::new(
                    "plan",
                    &[
                        "plan",
                        "--algo",
                        p.name(),
                        "--suite",
                        &suite,
                        "--out",
                        &traj,
                        "--stats",
                        &join(dir, STATS_FILE),
                        "--max-steps",
                        &max,
                    ],
                ),
                validate,
            ]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_learn::Algo;

    fn learner() -> RunSpec {
        RunSpec {
            name: "pgl-qmix-20-s1-x".into(),
            kind: RunKind::Learner(Algo::PglQmix),
            grid: 20,
            seed: Some(1),
            experiment: Some("x".into()),
            steps: Some(3000),
            eval_interval: Some(1500),
            max_steps: 200,
        }
    }

    #[test]
    fn learner_commands() {
        let s = steps(&learner(), false);
        let shown: Vec<String> = s.iter().map(Step::display).collect();
        assert_eq!(
            shown,
            [
                "pglqmix train --algo pgl-qmix --grid 20 --seed 1 --config experiments/x.toml \
                 --steps 3000 --eval-interval 1500 --out pgl-qmix-20-s1-x --quiet",
                "pglqmix suite export --train-config pgl-qmix-20-s1-x/config.toml --out \
                 pgl-qmix-20-s1-x/suite.json",
                "pglqmix eval --checkpoint pgl-qmix-20-s1-x --suite pgl-qmix-20-s1-x/suite.json \
                 --out pgl-qmix-20-s1-x/trajectories.json",
                "pglqmix validate --suite pgl-qmix-20-s1-x/suite.json --trajectories \
                 pgl-qmix-20-s1-x/trajectories.json --max-steps 200 --json > \
                 pgl-qmix-20-s1-x/validation.json",
            ]
        );
        assert_eq!(
            steps(&learner(), true)[0].display(),
            "pglqmix train --resume pgl-qmix-20-s1-x --quiet"
        );
    }

    #[test]
    fn planner_commands() {
        let run = RunSpec {
            name: "cbs-30".into(),
            kind: RunKind::Planner(Planner::Cbs),
            grid: 30,
            seed: None,
            experiment: None,
            steps: None,
            eval_interval: None,
            max_steps: 150,
        };
        let s = steps(&run, false);
        assert_eq!(
            s[0].display(),
            "pglqmix suite export --size 30 --out cbs-30/suite.json"
        );
        assert_eq!(
            s[1].display(),
            "pglqmix plan --algo cbs --suite cbs-30/suite.json --out cbs-30/trajectories.json \
             --stats cbs-30/stats.json --max-steps 150"
        );
        assert_eq!(s[2].name, "validate");
    }

    #[test]
    fn the_prior_is_flown_in_the_experiments_environment() {
        let run = RunSpec {
            name: "prior-20-row".into(),
            kind: RunKind::Planner(Planner::Prior),
            grid: 20,
            seed: None,
            experiment: Some("row".into()),
            steps: None,
            eval_interval: None,
            max_steps: 200,
        };
        let shown: Vec<String> = steps(&run, false).iter().map(Step::display).collect();
        assert_eq!(
            shown[..2],
            [
                "pglqmix suite export --size 20 --train-config experiments/row.toml --out \
                 prior-20-row/suite.json",
                "pglqmix eval --prior --suite prior-20-row/suite.json --train-config \
                 experiments/row.toml --out prior-20-row/trajectories.json",
            ]
        );
        assert!(shown[2].starts_with("pglqmix validate"));
    }

    #[test]
    fn odd_arguments_are_quoted() {
        let s = Step::new("x", &["a b", "it's"]);
        assert_eq!(s.display(), "pglqmix 'a b' 'it'\\''s'");
    }
}
