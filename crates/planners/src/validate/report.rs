//! Reporting: the aggregates over a file's episodes and the validator's answer. Rates are over
//! every instance the file must cover — the whole suite, or the subset the user named with
//! `--instances` — so a file with its failed episodes removed does not report a higher success
//! rate: a missing instance counts as a failure, and [`Coverage`] says which instances were
//! counted, which are missing and which episodes lay outside the subset.

use pgl_env::Outcome;
use serde::{Deserialize, Serialize};

use super::replay::EpisodeMetrics;
use super::violation::{index_list, Violation};

/// Which instances a validation counted.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Coverage {
    /// Instances in the suite file (its real number, not the header's `count`).
    pub suite_instances: usize,
    /// Whether the user asked for a subset (`--instances`); otherwise every instance counts.
    pub subset: bool,
    /// The instances the rates are over, ascending.
    pub counted: Vec<usize>,
    /// Counted instances without an episode in the file (each a failure).
    pub missing: Vec<usize>,
    /// Episodes of the file outside the subset (not checked, not counted).
    pub skipped: Vec<usize>,
}

impl std::fmt::Display for Coverage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.subset {
            write!(
                f,
                "instances             {} of the suite's {} counted (--instances {})",
                self.counted.len(),
                self.suite_instances,
                index_list(&self.counted)
            )?;
        } else {
            write!(
                f,
                "instances             all {} of the suite counted",
                self.suite_instances
            )?;
        }
        if !self.missing.is_empty() {
            write!(
                f,
                "\nmissing               {} (no episode, counted as failures): {}",
                self.missing.len(),
                index_list(&self.missing)
            )?;
        }
        if !self.skipped.is_empty() {
            write!(
                f,
                "\nskipped               {} episode(s) outside --instances: {}",
                self.skipped.len(),
                index_list(&self.skipped)
            )?;
        }
        Ok(())
    }
}

/// Aggregates over the counted instances.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Instances counted (episodes checked plus missing ones).
    pub episodes: usize,
    /// Episodes with recomputed outcome `success`.
    pub successes: usize,
    /// … `collision`.
    pub collisions: usize,
    /// … `timeout`.
    pub timeouts: usize,
    /// … `unsolved` (no paths).
    pub unsolved: usize,
    /// Counted instances without an episode.
    pub missing: usize,
    /// `successes / episodes` (0 when nothing is counted).
    pub success_rate: f64,
    /// Mean and maximum flight distance per UAV over successful episodes.
    pub mean_path_length: Option<f64>,
    /// See `mean_path_length`.
    pub max_path_length: Option<f64>,
    /// Mean sum of costs and makespan over successful episodes.
    pub mean_soc: Option<f64>,
    /// See `mean_soc`.
    pub mean_makespan: Option<f64>,
    /// Over successful episodes: the smallest and the mean per-episode minimum distance to
    /// an obstacle, and the same for the inter-UAV distance.
    pub min_obstacle_dist: Option<f64>,
    /// See `min_obstacle_dist`.
    pub mean_min_obstacle_dist: Option<f64>,
    /// See `min_obstacle_dist`.
    pub min_uav_dist: Option<f64>,
    /// See `min_obstacle_dist`.
    pub mean_min_uav_dist: Option<f64>,
}

impl std::fmt::Display for Summary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let o = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.3}"));
        writeln!(f, "episodes              {}", self.episodes)?;
        writeln!(
            f,
            "success rate          {:.4} ({} success, {} collision, {} timeout, {} unsolved, {} missing)",
            self.success_rate, self.successes, self.collisions, self.timeouts, self.unsolved, self.missing
        )?;
        writeln!(f, "mean path length      {}", o(self.mean_path_length))?;
        writeln!(f, "max path length       {}", o(self.max_path_length))?;
        writeln!(f, "mean sum of costs     {}", o(self.mean_soc))?;
        writeln!(f, "mean makespan         {}", o(self.mean_makespan))?;
        writeln!(
            f,
            "min obstacle distance {} (mean of episode minima {})",
            o(self.min_obstacle_dist),
            o(self.mean_min_obstacle_dist)
        )?;
        write!(
            f,
            "min inter-UAV dist.   {} (mean of episode minima {})",
            o(self.min_uav_dist),
            o(self.mean_min_uav_dist)
        )
    }
}

fn mean(xs: impl Iterator<Item = f64>) -> Option<f64> {
    let (s, k) = xs.fold((0.0, 0usize), |(s, k), x| (s + x, k + 1));
    (k > 0).then(|| s / k as f64)
}

/// Aggregates episode metrics; `missing` counted instances had no episode (failures).
pub fn summarize(episodes: &[EpisodeMetrics], missing: usize) -> Summary {
    let count = |o: Outcome| episodes.iter().filter(|e| e.outcome == o).count();
    let ok: Vec<&EpisodeMetrics> = episodes
        .iter()
        .filter(|e| e.outcome == Outcome::Success)
        .collect();
    let lengths = || ok.iter().flat_map(|e| e.path_lengths.iter().copied());
    let min = |xs: &mut dyn Iterator<Item = f64>| {
        xs.fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.min(x))))
    };
    let counted = episodes.len() + missing;
    Summary {
        episodes: counted,
        successes: ok.len(),
        collisions: count(Outcome::Collision),
        timeouts: count(Outcome::Timeout),
        unsolved: count(Outcome::Unsolved),
        missing,
        success_rate: if counted == 0 {
            0.0
        } else {
            ok.len() as f64 / counted as f64
        },
        mean_path_length: mean(lengths()),
        max_path_length: lengths().reduce(f64::max),
        mean_soc: mean(ok.iter().filter_map(|e| e.soc.map(|s| s as f64))),
        mean_makespan: mean(ok.iter().filter_map(|e| e.makespan.map(|s| s as f64))),
        min_obstacle_dist: min(&mut ok.iter().filter_map(|e| e.min_obstacle_dist)),
        mean_min_obstacle_dist: mean(ok.iter().filter_map(|e| e.min_obstacle_dist)),
        min_uav_dist: min(&mut ok.iter().filter_map(|e| e.min_uav_dist)),
        mean_min_uav_dist: mean(ok.iter().filter_map(|e| e.min_uav_dist)),
    }
}

/// The validator's answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// The producer named in the trajectory file.
    pub algo: String,
    /// Which instances were counted, which are missing.
    pub coverage: Coverage,
    /// Recomputed metrics per checked episode, in file order.
    pub episodes: Vec<EpisodeMetrics>,
    /// Aggregates over the counted instances.
    pub summary: Summary,
    /// Everything wrong with the file (empty: valid).
    pub violations: Vec<Violation>,
}

impl Report {
    /// Whether the file has no violation.
    pub fn is_valid(&self) -> bool {
        self.violations.is_empty()
    }
}
