//! What the page shows, as one serialisable value: per instance its obstacles (merged quads,
//! [`crate::mesh`]), starts, targets, optionally the A* reference paths, and for every
//! trajectory file its episode there: the raw voxel routes, their cubic B-spline smoothing
//! (`pgl_report::bspline`, the curves Table 4 measures) and the collisions the validator finds
//! (`pgl_planners::validate`, the environment's own rules). The page's script draws this and
//! nothing else, so every mark on screen comes from the same code as the numbers in reports.
//!
//! Compact on purpose (one JSON blob in the page): starts and targets are flat `[x0, y0, z0,
//! x1, …]` integer arrays; routes and reference paths are *delta-coded* flat arrays (the first
//! position, then each step's change: mostly 0 and ±1); smoothed curves are delta-coded in
//! hundredths of a voxel. A decoder adds each entry to the one three places before it.

use std::collections::HashMap;

use pgl_env::{Instance, Outcome, SuiteFile, TrajectoryFile};
use pgl_planners::validate::{validate, CollisionEvent, EpisodeMetrics, ValidateConfig};
use pgl_report::bspline::SmoothedPath;
use serde::Serialize;

use crate::error::{Result, ViewError};
use crate::mesh::exposed_quads;
use crate::palette::palette;

/// How a page is made.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewOptions {
    /// Show only this instance (default: every instance of the suite).
    pub instance: Option<usize>,
    /// Include the suite's A* reference paths (the priors), drawn on request.
    pub reference_paths: bool,
    /// Curve samples per step of the B-spline smoothing (4 draws smooth curves; Table 4
    /// measures with 8).
    pub samples_per_step: usize,
}

impl Default for ViewOptions {
    fn default() -> Self {
        Self {
            instance: None,
            reference_paths: false,
            samples_per_step: 4,
        }
    }
}

/// One trajectory file to show.
#[derive(Clone, Debug)]
pub struct Layer {
    /// How the page names it (the file name).
    pub name: String,
    /// Its content.
    pub file: TrajectoryFile,
}

/// The suite a page is made for: its file (or a run's suite, encoded the same way), decoded.
pub struct SuiteInput<'a> {
    /// How messages and the page name it (a path, or "the run's evaluation suite").
    pub name: String,
    /// The suite as the files store it (size, seed, fingerprint; the validator's input).
    pub file: &'a SuiteFile,
    /// Its decoded instances.
    pub instances: &'a [Instance],
}

/// The whole page's data.
#[derive(Clone, Debug, Serialize)]
pub struct Scene {
    /// Page title.
    pub title: String,
    /// Which suite.
    pub suite: SuiteInfo,
    /// One colour per UAV (`#rrggbb`), the report's palette first.
    pub palette: Vec<String>,
    /// Samples per step of the smoothed curves.
    pub samples_per_step: usize,
    /// The trajectory files, in the order given.
    pub files: Vec<FileInfo>,
    /// The instances shown.
    pub instances: Vec<InstanceScene>,
}

/// The suite, as the page's header shows it.
#[derive(Clone, Debug, Serialize)]
pub struct SuiteInfo {
    /// File name or description.
    pub name: String,
    /// Grid side.
    pub size: usize,
    /// Suite seed.
    pub seed: u64,
    /// Instances in the suite.
    pub count: usize,
    /// Fingerprint.
    pub fingerprint: String,
}

/// One trajectory file's header and the validator's verdict.
#[derive(Clone, Debug, Serialize)]
pub struct FileInfo {
    /// File name.
    pub name: String,
    /// Algorithm that produced it.
    pub algo: String,
    /// Episodes checked.
    pub episodes: usize,
    /// Of which successes (recomputed).
    pub successes: usize,
    /// Of which ended in a collision (recomputed).
    pub collisions: usize,
    /// Number of validator violations.
    pub violation_count: usize,
    /// The first few violations, as the validator prints them.
    pub violations: Vec<String>,
}

/// One map and what every file did on it.
#[derive(Clone, Debug, Serialize)]
pub struct InstanceScene {
    /// Suite index.
    pub index: usize,
    /// Grid dimensions `[nx, ny, nz]`.
    pub dims: [usize; 3],
    /// Number of obstacle voxels.
    pub obstacles: usize,
    /// Exposed obstacle faces, merged and grouped by plane ([`crate::mesh`]).
    pub quads: Vec<u32>,
    /// Starts, flat.
    pub starts: Vec<i32>,
    /// Targets, flat.
    pub targets: Vec<i32>,
    /// A* reference paths per UAV, delta-coded (only with `reference_paths`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<Vec<Vec<i32>>>,
    /// `runs[f]`: file `f`'s episode on this instance, `None` when it has none.
    pub runs: Vec<Option<RunScene>>,
}

/// One episode of one file.
#[derive(Clone, Debug, Serialize)]
pub struct RunScene {
    /// The outcome the file claims.
    pub claimed: &'static str,
    /// The outcome the validator recomputes from the positions.
    pub outcome: &'static str,
    /// Episode length (steps).
    pub steps: usize,
    /// Voxel route per UAV, delta-coded, one position per step.
    pub paths: Vec<Vec<i32>>,
    /// B-spline smoothing per UAV, delta-coded hundredths of a voxel, `samples_per_step` a
    /// step.
    pub smooth: Vec<Vec<i32>>,
    /// Flight distance per UAV (voxels moved).
    pub lengths: Vec<f64>,
    /// Smoothed length per UAV.
    pub smooth_lengths: Vec<f64>,
    /// Collisions found by the validator.
    pub collisions: Vec<CollisionMark>,
}

/// A collision, where and when it happened.
#[derive(Clone, Debug, Serialize)]
pub struct CollisionMark {
    /// `vertex`, `swap`, `obstacle` or `out_of_grid`.
    pub kind: pgl_planners::validate::CollisionName,
    /// Step.
    pub t: usize,
    /// UAVs involved.
    pub uavs: Vec<usize>,
    /// Voxel of the first UAV at `t`.
    pub at: [i32; 3],
    /// The validator's sentence.
    pub text: String,
}

impl From<&CollisionEvent> for CollisionMark {
    fn from(c: &CollisionEvent) -> Self {
        Self {
            kind: c.kind,
            t: c.t,
            uavs: c.uavs.clone(),
            at: c.at,
            text: c.to_string(),
        }
    }
}

/// Violations listed per file in the page (the count is always given).
const SHOWN_VIOLATIONS: usize = 5;

fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Success => "success",
        Outcome::Collision => "collision",
        Outcome::Timeout => "timeout",
        Outcome::Unsolved => "unsolved",
    }
}

/// Delta coding of a flat list of 3D points: the first point, then each point minus the one
/// before (saturating, for hostile off-grid values).
pub fn delta3(flat: &[i32]) -> Vec<i32> {
    (0..flat.len())
        .map(|i| {
            if i < 3 {
                flat[i]
            } else {
                flat[i].saturating_sub(flat[i - 3])
            }
        })
        .collect()
}

fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

fn describe(size: usize, seed: u64, count: usize, fingerprint: &str) -> String {
    format!("{size}³ seed {seed}, {count} instances, fingerprint {fingerprint}")
}

/// Checks that `layer` was made on `suite` (the fingerprint names its maps and scenarios).
pub fn check_suite(
    layer_path: &std::path::Path,
    file: &TrajectoryFile,
    suite: &SuiteInput,
) -> Result<()> {
    let s = &file.suite;
    if s.fingerprint != suite.file.fingerprint {
        return Err(ViewError::OtherSuite {
            path: layer_path.to_path_buf(),
            claimed: describe(s.size, s.seed, s.count, &s.fingerprint),
            suite: suite.name.clone(),
            actual: describe(
                suite.file.size,
                suite.file.seed,
                suite.instances.len(),
                &suite.file.fingerprint,
            ),
        });
    }
    Ok(())
}

/// Checks that `k` is an instance of `suite`.
pub fn check_instance(suite: &SuiteInput, k: usize) -> Result<()> {
    let count = suite.instances.len();
    if k >= count {
        return Err(ViewError::NoSuchInstance {
            instance: k,
            suite: suite.name.clone(),
            count,
            last: count.saturating_sub(1),
        });
    }
    Ok(())
}

/// Builds the page's data: the instances to show (all, or `opts.instance`) with every
/// layer's episode on them, validated and smoothed.
pub fn build_scene(suite: &SuiteInput, layers: &[Layer], opts: &ViewOptions) -> Result<Scene> {
    let count = suite.instances.len();
    if count == 0 {
        return Err(ViewError::Empty(format!("{} has no instances", suite.name)));
    }
    let shown: Vec<usize> = match opts.instance {
        Some(k) => {
            check_instance(suite, k)?;
            vec![k]
        }
        None => (0..count).collect(),
    };
    let cfg = ValidateConfig {
        instances: opts.instance.map(|k| vec![k]),
        ..ValidateConfig::default()
    };
    let q = opts.samples_per_step.max(1);
    let mut files = Vec::with_capacity(layers.len());
    // metrics[f]: instance → the validator's recomputation of file f's episode there.
    let mut metrics: Vec<HashMap<usize, EpisodeMetrics>> = Vec::with_capacity(layers.len());
    for l in layers {
        let report = validate(suite.file, suite.instances, &l.file, &cfg);
        // With --instance only that instance is counted: episodes elsewhere are no finding.
        let violations: Vec<String> = report.violations.iter().map(|v| v.to_string()).collect();
        files.push(FileInfo {
            name: l.name.clone(),
            algo: l.file.algo.clone(),
            episodes: report.episodes.len(),
            successes: report
                .episodes
                .iter()
                .filter(|m| m.outcome == Outcome::Success)
                .count(),
            collisions: report
                .episodes
                .iter()
                .filter(|m| m.outcome == Outcome::Collision)
                .count(),
            violation_count: violations.len(),
            violations: violations.into_iter().take(SHOWN_VIOLATIONS).collect(),
        });
        metrics.push(
            report
                .episodes
                .into_iter()
                .map(|m| (m.instance, m))
                .collect(),
        );
    }
    let mut n_uavs = 0;
    let mut instances = Vec::with_capacity(shown.len());
    for &k in &shown {
        let inst = &suite.instances[k];
        n_uavs = n_uavs.max(inst.n_uavs());
        let d = inst.dims();
        let flat =
            |ps: &[pgl_env::Pos]| -> Vec<i32> { ps.iter().flat_map(|p| p.to_array()).collect() };
        let runs = layers
            .iter()
            .zip(&metrics)
            .map(|(l, m)| {
                let ep = l.file.episodes.iter().find(|e| e.instance == k)?;
                let m = m.get(&k);
                n_uavs = n_uavs.max(ep.paths.len());
                Some(run_scene(ep, m, q))
            })
            .collect();
        instances.push(InstanceScene {
            index: k,
            dims: [d.nx, d.ny, d.nz],
            obstacles: inst.grid.obstacle_count(),
            quads: exposed_quads(&inst.grid),
            starts: flat(&inst.scenario.starts),
            targets: flat(&inst.scenario.targets),
            reference: opts
                .reference_paths
                .then(|| inst.ref_paths.iter().map(|p| delta3(&flat(p))).collect()),
            runs,
        });
    }
    Ok(Scene {
        title: format!(
            "{} ({}³, seed {}, {} of {count} instances)",
            suite.name,
            suite.file.size,
            suite.file.seed,
            shown.len()
        ),
        suite: SuiteInfo {
            name: suite.name.clone(),
            size: suite.file.size,
            seed: suite.file.seed,
            count,
            fingerprint: suite.file.fingerprint.clone(),
        },
        palette: palette(n_uavs),
        samples_per_step: q,
        files,
        instances,
    })
}

/// One episode: raw and smoothed routes, lengths, and the validator's collisions (none when
/// the validator could not replay the paths, e.g. a malformed file, which its violations say).
fn run_scene(ep: &pgl_env::EpisodeTrajectory, m: Option<&EpisodeMetrics>, q: usize) -> RunScene {
    let smoothed: Vec<Option<SmoothedPath>> = ep
        .paths
        .iter()
        .map(|p| {
            let f: Vec<[f64; 3]> = p.iter().map(|a| a.map(f64::from)).collect();
            SmoothedPath::from_route(&f, q)
        })
        .collect();
    RunScene {
        claimed: outcome_name(ep.outcome),
        outcome: outcome_name(m.map_or(ep.outcome, |m| m.outcome)),
        steps: ep
            .paths
            .iter()
            .map(Vec::len)
            .max()
            .unwrap_or(1)
            .saturating_sub(1),
        paths: ep
            .paths
            .iter()
            .map(|p| delta3(&p.iter().flatten().copied().collect::<Vec<_>>()))
            .collect(),
        smooth: smoothed
            .iter()
            .map(|s| {
                let h: Vec<i32> = s
                    .iter()
                    .flat_map(|s| s.points.iter().flatten())
                    .map(|&c| (c * 100.0).round() as i32)
                    .collect();
                delta3(&h)
            })
            .collect(),
        lengths: m.map_or_else(Vec::new, |m| {
            m.path_lengths.iter().map(|&x| round2(x)).collect()
        }),
        smooth_lengths: smoothed
            .iter()
            .map(|s| s.as_ref().map_or(0.0, |s| round2(s.length())))
            .collect(),
        collisions: m.map_or_else(Vec::new, |m| {
            m.collision_events.iter().map(CollisionMark::from).collect()
        }),
    }
}
