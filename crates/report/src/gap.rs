//! The optimality gap of a policy against the classical optimum on the same suite (issue 3):
//! per episode where both the policy and the reference (CBS) succeeded,
//! `gap_len = Σ_i L_i(policy) / Σ_i L_i(CBS)` with `L_i` the raw flight distance (moves) and
//! `gap_soc = Σ_i T_i(policy) / Σ_i T_i(CBS)` with `T_i` the arrival step — the sum of costs CBS
//! minimises (waits before arrival count). `gap_soc ≥ 1` whenever CBS was optimal; `gap_len`
//! can dip below 1 because CBS trades waits for moves only when that lowers the sum of costs.
//! Success rates of both are reported next to the gaps.

use serde::Serialize;

use crate::episodes::TrajectorySet;
use crate::error::{ReportError, Result};
use crate::stats::MeanStd;
use crate::tables::{display_name, Cell, Column, Table};

/// Per-episode gap.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EpisodeGap {
    /// Instance index in the suite.
    pub index: usize,
    /// Whether the policy's episode succeeded.
    pub policy_success: bool,
    /// Whether the reference solved the instance.
    pub reference_success: bool,
    /// `Σ L_i / Σ L_i(ref)`; `None` unless both succeeded (and the reference moved at all).
    pub length_ratio: Option<f64>,
    /// `Σ T_i / Σ T_i(ref)`; `None` unless both succeeded.
    pub soc_ratio: Option<f64>,
}

/// The gap of one trajectory set against the reference.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GapSummary {
    /// The policy's algorithm key.
    pub label: String,
    /// The policy's trajectory file name, shown next to the label (several seeds of one
    /// algorithm make distinguishable rows).
    pub file: Option<String>,
    /// The reference's algorithm key (normally `cbs`).
    pub reference: String,
    /// Counted instances without a policy episode (failures in `policy_success_rate`).
    pub missing: usize,
    /// Per-episode gaps, in the policy file's order.
    pub episodes: Vec<EpisodeGap>,
    /// Fraction of the counted instances the policy solved (missing ones are failures).
    pub policy_success_rate: f64,
    /// Fraction of the same instances the reference solved.
    pub reference_success_rate: f64,
    /// `gap_len` over the episodes both solved.
    pub length_ratio: MeanStd,
    /// `gap_soc` over the episodes both solved.
    pub soc_ratio: MeanStd,
    /// Median of `gap_len` (NaN when no episode was solved by both).
    pub length_ratio_median: f64,
    /// Maximum of `gap_len` (NaN when none).
    pub length_ratio_max: f64,
}

fn flight(routes: &[Vec<pgl_env::Pos>]) -> (f64, usize) {
    let mut len = 0.0;
    let mut soc = 0;
    for r in routes {
        len += r.windows(2).map(|w| w[0].dist(w[1]) as f64).sum::<f64>();
        let mut end = r.len();
        while end >= 2 && r[end - 1] == r[end - 2] {
            end -= 1;
        }
        soc += end.saturating_sub(1);
    }
    (len, soc)
}

/// Compares `policy` with `reference` episode by episode (matched by scenario index). Every
/// policy episode needs a reference episode with the same starts; otherwise the files are not
/// from the same suite and this is a [`ReportError::Mismatch`].
pub fn optimality_gap(policy: &TrajectorySet, reference: &TrajectorySet) -> Result<GapSummary> {
    if policy.episodes.is_empty() {
        return Err(ReportError::Empty(format!("{}: no episodes", policy.label)));
    }
    let mut episodes = Vec::with_capacity(policy.episodes.len());
    for e in &policy.episodes {
        let r = reference.episode(e.index).ok_or_else(|| {
            ReportError::Mismatch(format!(
                "episode {} of {} is missing from the reference {}",
                e.index, policy.label, reference.label
            ))
        })?;
        let starts =
            |rs: &[Vec<pgl_env::Pos>]| rs.iter().map(|x| x.first().copied()).collect::<Vec<_>>();
        if starts(&e.routes) != starts(&r.routes) {
            return Err(ReportError::Mismatch(format!(
                "episode {}: {} and {} start from different positions (not the same suite?)",
                e.index, policy.label, reference.label
            )));
        }
        let (pl, ps) = flight(&e.routes);
        let (rl, rs) = flight(&r.routes);
        let both = e.success && r.success;
        episodes.push(EpisodeGap {
            index: e.index,
            policy_success: e.success,
            reference_success: r.success,
            length_ratio: (both && rl > 0.0).then(|| pl / rl),
            soc_ratio: (both && rs > 0).then(|| ps as f64 / rs as f64),
        });
    }
    let n = episodes.len() as f64;
    let mut lens: Vec<f64> = episodes.iter().filter_map(|g| g.length_ratio).collect();
    lens.sort_by(f64::total_cmp);
    let median = match lens.len() {
        0 => f64::NAN,
        k if k % 2 == 1 => lens[k / 2],
        k => 0.5 * (lens[k / 2 - 1] + lens[k / 2]),
    };
    Ok(GapSummary {
        label: policy.label.clone(),
        file: None,
        reference: reference.label.clone(),
        missing: 0,
        policy_success_rate: episodes.iter().filter(|g| g.policy_success).count() as f64 / n,
        reference_success_rate: episodes.iter().filter(|g| g.reference_success).count() as f64 / n,
        // Over the episodes both solved only: the "Both solved" column gives the count.
        length_ratio: MeanStd::of_values(episodes.iter().filter_map(|g| g.length_ratio)),
        soc_ratio: MeanStd::of_values(episodes.iter().filter_map(|g| g.soc_ratio)),
        length_ratio_median: median,
        length_ratio_max: lens.last().copied().unwrap_or(f64::NAN),
        episodes,
    })
}

impl GapSummary {
    /// Counts `expected` instances in the policy's success rate: the ones it has no episode
    /// for are failures (a file with its failures removed does not look better).
    pub fn over_counted(mut self, expected: usize) -> Self {
        let solved = self.episodes.iter().filter(|g| g.policy_success).count();
        self.missing = expected.saturating_sub(self.episodes.len());
        self.policy_success_rate = solved as f64 / expected.max(1) as f64;
        self
    }

    /// The row label: the algorithm, and the file when known.
    pub fn row_label(&self) -> String {
        match &self.file {
            Some(f) => format!("{} ({f})", display_name(&self.label)),
            None => display_name(&self.label),
        }
    }
}

/// The gap table: one row per policy file.
pub fn gap_table(rows: &[GapSummary]) -> Table {
    let reference = rows
        .first()
        .map_or("CBS".to_string(), |r| display_name(&r.reference));
    let cols = vec![
        Column::text("Algorithm", "algo"),
        Column::text("Episodes", "episodes"),
        Column::text("Missing", "missing"),
        Column::new("Success (%)", "success", 0.01, 2),
        Column::new(
            &format!("{reference} success (%)"),
            "reference_success",
            0.01,
            2,
        ),
        Column::text("Both solved", "both"),
        Column::new(&format!("Length / {reference}"), "length_ratio", 1.0, 3),
        Column::new("Median", "length_ratio_median", 1.0, 3),
        Column::new("Max", "length_ratio_max", 1.0, 3),
        Column::new(&format!("SoC / {reference}"), "soc_ratio", 1.0, 3),
    ];
    let mut t = Table::new(&format!("Optimality gap against {reference}"), cols);
    for r in rows {
        let one = |v: f64| Cell::Stat(MeanStd::of_values([v]));
        t.rows.push(vec![
            Cell::Text(r.row_label()),
            Cell::Count(r.episodes.len()),
            Cell::Count(r.missing),
            one(r.policy_success_rate),
            one(r.reference_success_rate),
            Cell::Count(r.length_ratio.n),
            Cell::Stat(r.length_ratio),
            one(r.length_ratio_median),
            one(r.length_ratio_max),
            Cell::Stat(r.soc_ratio),
        ]);
    }
    t.notes = vec![format!(
        "Per episode solved by both: Σ_i L_i / Σ_i L_i({reference}) (L: flight distance in \
             voxels) and Σ_i T_i / Σ_i T_i({reference}) (T: arrival step, the sum of costs); \
             mean ± std over those episodes. Success is over every counted instance: a missing \
             episode is a failure."
    )];
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episodes::EpisodeRoutes;
    use pgl_env::Pos;

    fn ep(index: usize, success: bool, routes: Vec<Vec<(i32, i32, i32)>>) -> EpisodeRoutes {
        EpisodeRoutes {
            index,
            success,
            routes: routes
                .into_iter()
                .map(|r| r.into_iter().map(|(x, y, z)| Pos::new(x, y, z)).collect())
                .collect(),
        }
    }

    #[test]
    fn hand_computed_ratios() {
        // Episode 0: CBS moves 2 (arrives t = 2); the policy detours 4 moves and waits once
        // (arrives t = 5): length ratio 2, SoC ratio 2.5. Episode 1: the policy failed.
        let cbs = TrajectorySet {
            label: "cbs".into(),
            episodes: vec![
                ep(0, true, vec![vec![(0, 0, 0), (1, 0, 0), (2, 0, 0)]]),
                ep(1, true, vec![vec![(5, 5, 5), (5, 5, 4)]]),
            ],
        };
        let pol = TrajectorySet {
            label: "vdn".into(),
            episodes: vec![
                ep(
                    0,
                    true,
                    vec![vec![
                        (0, 0, 0),
                        (0, 1, 0),
                        (0, 1, 0),
                        (1, 1, 0),
                        (2, 1, 0),
                        (2, 0, 0),
                        (2, 0, 0),
                    ]],
                ),
                ep(1, false, vec![vec![(5, 5, 5), (5, 5, 5)]]),
            ],
        };
        let g = optimality_gap(&pol, &cbs).unwrap();
        assert_eq!(g.episodes[0].length_ratio, Some(2.0));
        assert_eq!(g.episodes[0].soc_ratio, Some(2.5));
        assert_eq!(g.episodes[1].length_ratio, None);
        assert_eq!(
            (g.policy_success_rate, g.reference_success_rate),
            (0.5, 1.0)
        );
        assert_eq!((g.length_ratio.mean, g.length_ratio.n), (2.0, 1));
        assert_eq!(g.length_ratio_median, 2.0);
        let md = gap_table(&[g]).to_markdown();
        assert!(
            md.contains("| VDN | 2 | 0 | 50.00 | 100.00 | 1 | 2.000 | 2.000 | 2.000 | 2.500 |"),
            "{md}"
        );
        // Named by file and counted over four instances: the two missing ones are failures.
        let mut g = optimality_gap(&pol, &cbs).unwrap().over_counted(4);
        g.file = Some("vdn-s1.json".into());
        let md = gap_table(&[g]).to_markdown();
        assert!(md.contains("| VDN (vdn-s1.json) | 2 | 2 | 25.00 |"), "{md}");
    }

    #[test]
    fn different_suites_are_rejected() {
        let a = TrajectorySet {
            label: "a".into(),
            episodes: vec![ep(0, true, vec![vec![(0, 0, 0)]])],
        };
        let b = TrajectorySet {
            label: "b".into(),
            episodes: vec![ep(0, true, vec![vec![(1, 0, 0)]])],
        };
        assert!(matches!(
            optimality_gap(&a, &b),
            Err(ReportError::Mismatch(_))
        ));
        let c = TrajectorySet {
            label: "c".into(),
            episodes: vec![ep(3, true, vec![vec![(0, 0, 0)]])],
        };
        assert!(matches!(
            optimality_gap(&c, &a),
            Err(ReportError::Mismatch(_))
        ));
    }
}
