//! Claim comparison: what the producer says about an episode (its outcome and its claimed
//! metrics) against what the rule replay recomputed. The outcome must be the recomputed one;
//! a producer may give up (`unsolved`) with partial paths that are not a solution. A claimed
//! `collision` that the positions do not show is a mismatch like any other: a trajectory file
//! must show its collisions (the environment records them with `terminate_on_collision = true`,
//! its default; with `false` it cancels colliding moves, and such files do not validate).
//! Claimed real-valued metrics must match within the tolerance.

use pgl_env::{ClaimedMetrics, Outcome};

use super::replay::EpisodeMetrics;
use super::violation::Violation;

/// Compares the claimed outcome with the recomputed one.
pub fn compare_outcome(claimed: Outcome, m: &EpisodeMetrics, out: &mut Vec<Violation>) {
    let consistent = match (claimed, m.outcome) {
        (a, b) if a == b => true,
        // A producer may give up with partial paths, as long as they are not a solution.
        (Outcome::Unsolved, actual) => actual != Outcome::Success,
        _ => false,
    };
    if !consistent {
        out.push(Violation::OutcomeMismatch {
            instance: m.instance,
            claimed,
            actual: m.outcome,
            collision: m.collision_events.first().cloned(),
        });
    }
}

/// Compares claimed metrics with the recomputed ones (`n` UAVs).
pub fn compare_metrics(
    c: &ClaimedMetrics,
    m: &EpisodeMetrics,
    n: usize,
    tolerance: f64,
    out: &mut Vec<Violation>,
) {
    let instance = m.instance;
    let mut cmp = |metric: String, claimed: f64, actual: f64| {
        // Written as "within" so that a NaN claim is a mismatch too.
        let within = (claimed - actual).abs() <= tolerance;
        if !within {
            out.push(Violation::MetricMismatch {
                instance,
                metric,
                claimed,
                actual,
            });
        }
    };
    cmp("steps".into(), c.steps as f64, m.steps as f64);
    if c.path_lengths.len() != n {
        cmp(
            "path_lengths.len".into(),
            c.path_lengths.len() as f64,
            n as f64,
        );
    } else {
        for (i, (&a, &b)) in c.path_lengths.iter().zip(&m.path_lengths).enumerate() {
            cmp(format!("path_lengths[{i}]"), a, b);
        }
    }
    // Optional claims are compared when present; a claimed value where none can be computed
    // (no positions, one UAV) compares against infinity and fails.
    let actual = |x: Option<f64>| x.unwrap_or(f64::INFINITY);
    if let Some(v) = c.min_obstacle_dist {
        cmp("min_obstacle_dist".into(), v, actual(m.min_obstacle_dist));
    }
    if let Some(v) = c.min_uav_dist {
        cmp("min_uav_dist".into(), v, actual(m.min_uav_dist));
    }
}
