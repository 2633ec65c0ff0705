//! The paper's learning-curve metrics (Tables 2 and 3), computed from one run's evaluation
//! curves ([`crate::metrics_csv`]). Each formula is stated exactly here and in docs/REPORT.md;
//! the paper names the quantities but leaves windows and tolerances open, so every choice is a
//! documented, overridable field of [`CurveSpec`].
//!
//! With evaluations `(s_k, R_k)`, `k = 0..n−1` (env steps, mean greedy return):
//! - **AUC** `= Σ_{k=1}^{n−1} (R_k + R_{k−1})/2 · Δ_k`, `Δ_k = (s_k − s_{k−1}) / u` with the
//!   step unit `u` ([`CurveSpec::auc_step_unit`], default 1 env step; trapezoidal rule; unit:
//!   return × u). Tables print `AUC / 10⁴`.
//! - **Steady value** = mean of the last `⌈f·n⌉` evaluations (`f` = [`CurveSpec::steady_fraction`]).
//! - **Convergence step** = the first `s_k` after which the centred moving average `m_j`
//!   stays within `δ = tol·|S − m_0|` of the steady value `S` for every `j ≥ k` (a settling
//!   time: `tol` is a fraction of the total rise of the curve). A flat curve (`S = m_0`, no
//!   rise) has none: it is shown as "—", like a curve that has not settled.
//! - **First-80%-success step** = the first `s_k` with success rate `≥ 0.8` (raw curve).
//! - **Steady / max success** = steady value / maximum of the success curve.

use serde::{Deserialize, Serialize};

use crate::error::{ReportError, Result};
use crate::metrics_csv::{Curve, MetricsTable, RETURN_COLUMN, SUCCESS_COLUMN};

/// The free parameters of the curve metrics. Defaults are ours (the paper gives none).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveSpec {
    /// Fraction of the last evaluations averaged for steady values (default 0.1: the last
    /// 75 of 750 evaluations, i.e. the last 15,000 of 150,000 steps).
    pub steady_fraction: f64,
    /// Half-width `h` of the centred moving average used by the convergence step: `m_j` is the
    /// mean of `R_{j−h..=j+h}`, clipped at the ends (default 5: 11 evaluations, 2,200 steps).
    pub smoothing_half_width: usize,
    /// Settling band as a fraction of the curve's rise `|S − m_0|` (default 0.05).
    pub convergence_tolerance: f64,
    /// Success-rate threshold of the "first X% success step" (default 0.8, Table 3).
    pub success_threshold: f64,
    /// Optional common horizon: evaluations after this many env steps are ignored.
    pub max_step: Option<f64>,
    /// The unit of Δ in the AUC, in env steps (default 1). The paper does not state its Δ;
    /// its magnitudes (AUC 16.9×10⁴ at a steady reward of 137.6 over 1.5×10⁵ steps) fit
    /// Δ counted in hundreds of steps, i.e. `auc_step_unit = 100` (docs/REPORT.md).
    pub auc_step_unit: f64,
}

impl Default for CurveSpec {
    fn default() -> Self {
        Self {
            steady_fraction: 0.1,
            smoothing_half_width: 5,
            convergence_tolerance: 0.05,
            success_threshold: 0.8,
            max_step: None,
            auc_step_unit: 1.0,
        }
    }
}

impl CurveSpec {
    /// Checks every field's domain.
    pub fn validate(&self) -> Result<()> {
        let f = self.steady_fraction;
        if !(f > 0.0 && f <= 1.0) {
            return Err(ReportError::BadParameter {
                name: "steady_fraction",
                value: f,
                why: "must lie in (0, 1]",
            });
        }
        let t = self.convergence_tolerance;
        if !(t.is_finite() && t >= 0.0) {
            return Err(ReportError::BadParameter {
                name: "convergence_tolerance",
                value: t,
                why: "must be finite and non-negative",
            });
        }
        let th = self.success_threshold;
        if !(th > 0.0 && th <= 1.0) {
            return Err(ReportError::BadParameter {
                name: "success_threshold",
                value: th,
                why: "must lie in (0, 1]: a fraction of episodes (0.8 = 80%)",
            });
        }
        let u = self.auc_step_unit;
        if !(u.is_finite() && u > 0.0) {
            return Err(ReportError::BadParameter {
                name: "auc_step_unit",
                value: u,
                why: "must be a positive number of env steps",
            });
        }
        if let Some(m) = self.max_step {
            if m.is_nan() {
                return Err(ReportError::BadParameter {
                    name: "max_step",
                    value: m,
                    why: "must be a number",
                });
            }
        }
        Ok(())
    }
}

/// Trapezoidal area under a curve, `Σ (R_k + R_{k−1})/2 · (s_k − s_{k−1})`, in
/// value × env steps. Needs at least two evaluations.
pub fn auc_trapezoid(c: &Curve) -> Result<f64> {
    c.require(2)?;
    Ok(c.steps
        .windows(2)
        .zip(c.values.windows(2))
        .map(|(s, r)| 0.5 * (r[0] + r[1]) * (s[1] - s[0]))
        .sum())
}

/// The index range of the steady window: the last `⌈fraction·n⌉` evaluations (at least one).
pub fn steady_window(n: usize, fraction: f64) -> std::ops::Range<usize> {
    // The epsilon keeps 0.1·750 = 75 from rounding up to 76 through float error.
    let k = ((fraction * n as f64) - 1e-9).ceil().max(1.0) as usize;
    n - k.min(n)..n
}

/// Mean of the curve over its steady window.
pub fn steady_mean(c: &Curve, fraction: f64) -> Result<f64> {
    c.require(1)?;
    let w = steady_window(c.len(), fraction);
    let len = w.len() as f64;
    Ok(c.values[w].iter().sum::<f64>() / len)
}

/// Centred moving average with half-width `h`, clipped at both ends (no padding, no lag).
pub fn smooth_centered(values: &[f64], h: usize) -> Vec<f64> {
    // Prefix sums make it O(n) for any window.
    let mut prefix = Vec::with_capacity(values.len() + 1);
    prefix.push(0.0);
    for v in values {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + v);
    }
    (0..values.len())
        .map(|j| {
            let lo = j.saturating_sub(h);
            let hi = (j + h + 1).min(values.len());
            (prefix[hi] - prefix[lo]) / (hi - lo) as f64
        })
        .collect()
}

/// A rise `|S − m_0|` at most this fraction of `max(1, |S|)` makes a curve flat.
pub const FLAT_RELATIVE: f64 = 1e-9;

/// The settling step of a curve (see the module docs). `None` when the smoothed curve's last
/// point is still outside the band, i.e. the run had not converged by its end, and for a flat
/// curve (no rise, [`FLAT_RELATIVE`]), which has nothing to converge to.
pub fn convergence_step(c: &Curve, spec: &CurveSpec) -> Result<Option<f64>> {
    c.require(1)?;
    let steady = steady_mean(c, spec.steady_fraction)?;
    let m = smooth_centered(&c.values, spec.smoothing_half_width);
    let rise = (steady - m[0]).abs();
    // A flat curve never rose: there is nothing to converge to, and a settling time of its
    // first evaluation would be a number without meaning. It gets none (shown as —).
    if rise <= FLAT_RELATIVE * steady.abs().max(1.0) {
        return Ok(None);
    }
    let band = spec.convergence_tolerance * rise;
    // Walk back from the end while inside the band; the first index of that suffix settles.
    let inside = |v: f64| (v - steady).abs() <= band;
    let suffix = m.iter().rev().take_while(|&&v| inside(v)).count();
    Ok((suffix > 0).then(|| c.steps[c.len() - suffix]))
}

/// The first step at which the (raw) curve reaches `threshold`, or `None` if it never does.
pub fn first_reach_step(c: &Curve, threshold: f64) -> Option<f64> {
    c.values
        .iter()
        .position(|&v| v >= threshold)
        .map(|k| c.steps[k])
}

/// Maximum of a curve (`None` when it is empty).
pub fn max_value(c: &Curve) -> Option<f64> {
    c.values.iter().copied().reduce(f64::max)
}

/// All Table 2 and Table 3 metrics of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurveMetrics {
    /// Finite evaluations used (after the horizon cut).
    pub evaluations: usize,
    /// Env steps of the last evaluation used.
    pub last_step: f64,
    /// Trapezoidal AUC of the return curve, in return × [`CurveSpec::auc_step_unit`] steps.
    pub auc: f64,
    /// Mean return over the steady window.
    pub steady_return: f64,
    /// Settling step of the return curve (`None`: not converged).
    pub convergence_step: Option<f64>,
    /// First step with success rate ≥ the threshold (`None`: never reached).
    pub first_success_step: Option<f64>,
    /// Mean success rate (fraction in [0, 1]) over the steady window.
    pub steady_success: f64,
    /// Maximum success rate (fraction).
    pub max_success: f64,
}

/// Computes every curve metric of a run's `metrics.csv`.
pub fn curve_metrics(table: &MetricsTable, spec: &CurveSpec) -> Result<CurveMetrics> {
    spec.validate()?;
    let cut = |c: Curve| match spec.max_step {
        Some(m) => c.truncated(m),
        None => c,
    };
    let ret = cut(table.curve(RETURN_COLUMN)?);
    let succ = cut(table.curve(SUCCESS_COLUMN)?);
    ret.require(2)?;
    succ.require(1)?;
    Ok(CurveMetrics {
        evaluations: ret.len(),
        last_step: ret.steps[ret.len() - 1],
        auc: auc_trapezoid(&ret)? / spec.auc_step_unit,
        steady_return: steady_mean(&ret, spec.steady_fraction)?,
        convergence_step: convergence_step(&ret, spec)?,
        first_success_step: first_reach_step(&succ, spec.success_threshold),
        steady_success: steady_mean(&succ, spec.steady_fraction)?,
        max_success: max_value(&succ).unwrap_or(f64::NAN),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(steps: &[f64], values: &[f64]) -> Curve {
        Curve::new("r", steps, values).unwrap()
    }

    #[test]
    fn auc_matches_a_hand_computed_trapezoid() {
        // (0+2)/2·200 + (2+4)/2·200 + (4+4)/2·400 = 200 + 600 + 1600 = 2400.
        let c = curve(&[0.0, 200.0, 400.0, 800.0], &[0.0, 2.0, 4.0, 4.0]);
        assert_eq!(auc_trapezoid(&c).unwrap(), 2400.0);
        assert!(matches!(
            auc_trapezoid(&curve(&[1.0], &[1.0])),
            Err(ReportError::TooShort {
                found: 1,
                needed: 2,
                ..
            })
        ));
    }

    #[test]
    fn steady_window_is_the_last_tenth_rounded_up() {
        assert_eq!(steady_window(750, 0.1), 675..750);
        assert_eq!(steady_window(25, 0.1), 22..25);
        assert_eq!(steady_window(3, 0.1), 2..3);
        assert_eq!(steady_window(4, 1.0), 0..4);
        let c = curve(&[1.0, 2.0, 3.0, 4.0, 5.0], &[0.0, 0.0, 0.0, 2.0, 4.0]);
        assert_eq!(steady_mean(&c, 0.4).unwrap(), 3.0);
    }

    #[test]
    fn centred_smoothing_clips_at_the_ends() {
        let m = smooth_centered(&[0.0, 3.0, 6.0, 9.0], 1);
        assert_eq!(m, vec![1.5, 3.0, 6.0, 7.5]);
        assert_eq!(smooth_centered(&[1.0, 5.0], 0), vec![1.0, 5.0]);
    }

    #[test]
    fn convergence_step_on_a_step_curve() {
        // 0 for five evaluations, then 10 forever: with no smoothing the curve settles at the
        // first 10 (step 600); the band is 5% of the rise 10 − 0.
        let steps: Vec<f64> = (1..=20).map(|k| 100.0 * k as f64).collect();
        let values: Vec<f64> = (0..20).map(|k| if k < 5 { 0.0 } else { 10.0 }).collect();
        let c = curve(&steps, &values);
        let spec = CurveSpec {
            smoothing_half_width: 0,
            ..CurveSpec::default()
        };
        assert_eq!(convergence_step(&c, &spec).unwrap(), Some(600.0));
        // Half-width 1: m_4 = (0+0+10)/3, m_5 = (0+10+10)/3 = 6.67 (outside), m_6 = 10.
        let spec1 = CurveSpec {
            smoothing_half_width: 1,
            ..spec
        };
        assert_eq!(convergence_step(&c, &spec1).unwrap(), Some(700.0));
    }

    #[test]
    fn a_late_dip_delays_convergence_and_a_final_drop_means_not_converged() {
        let steps: Vec<f64> = (1..=20).map(|k| k as f64).collect();
        let mut values = vec![10.0; 20];
        values[0] = 0.0;
        values[12] = 5.0; // leaves the band at index 12: settles at index 13 (step 14).
        let spec = CurveSpec {
            smoothing_half_width: 0,
            steady_fraction: 0.1,
            ..CurveSpec::default()
        };
        assert_eq!(
            convergence_step(&curve(&steps, &values), &spec).unwrap(),
            Some(14.0)
        );
        // Steady window = last 2 points {10, 0} → S = 5; the last point 0 is 5 away, the band
        // is 0.05·|5 − 0| = 0.25: not converged.
        let mut v2 = vec![10.0; 20];
        v2[0] = 0.0;
        v2[19] = 0.0;
        assert_eq!(convergence_step(&curve(&steps, &v2), &spec).unwrap(), None);
    }

    #[test]
    fn a_flat_curve_gets_no_convergence_step() {
        // Issue 15: it used to "converge" at its first evaluation (0.02×10⁴ steps).
        let c = curve(&[200.0, 400.0, 600.0], &[3.0, 3.0, 3.0]);
        assert_eq!(convergence_step(&c, &CurveSpec::default()).unwrap(), None);
        let c = curve(&[200.0, 400.0, 600.0], &[-200.0, -200.0, -200.0]);
        assert_eq!(convergence_step(&c, &CurveSpec::default()).unwrap(), None);
        // Any real rise is still measured.
        let c = curve(&[200.0, 400.0, 600.0], &[0.0, 1.0, 1.0]);
        assert!(convergence_step(
            &c,
            &CurveSpec {
                smoothing_half_width: 0,
                ..CurveSpec::default()
            }
        )
        .unwrap()
        .is_some());
    }

    #[test]
    fn a_success_threshold_outside_zero_one_is_an_error() {
        for th in [0.0, -0.5, 1.5, 80.0, f64::NAN] {
            let spec = CurveSpec {
                success_threshold: th,
                ..CurveSpec::default()
            };
            let e = spec.validate().unwrap_err().to_string();
            assert!(
                e.contains("success_threshold") && e.contains("(0, 1]"),
                "{e}"
            );
        }
        assert!(CurveSpec {
            success_threshold: 1.0,
            ..CurveSpec::default()
        }
        .validate()
        .is_ok());
    }

    #[test]
    fn first_reach_uses_the_raw_curve_and_includes_equality() {
        let c = curve(&[200.0, 400.0, 600.0, 800.0], &[0.5, 0.79, 0.8, 0.3]);
        assert_eq!(first_reach_step(&c, 0.8), Some(600.0));
        assert_eq!(first_reach_step(&c, 0.81), None);
        assert_eq!(max_value(&c), Some(0.8));
    }

    #[test]
    fn full_metrics_from_a_csv_with_a_horizon() {
        let text = "env_steps,eval_return_mean,eval_success_rate\n\
                    200,0,0\n400,2,0.5\n600,4,0.9\n800,4,1.0\n1000,100,1.0\n";
        let t = MetricsTable::parse(std::path::Path::new("m.csv"), text).unwrap();
        let spec = CurveSpec {
            steady_fraction: 0.5,
            smoothing_half_width: 0,
            max_step: Some(800.0),
            ..CurveSpec::default()
        };
        let m = curve_metrics(&t, &spec).unwrap();
        assert_eq!(m.evaluations, 4);
        assert_eq!(m.last_step, 800.0);
        assert_eq!(m.auc, 200.0 + 600.0 + 800.0);
        let per_hundred = CurveSpec {
            auc_step_unit: 100.0,
            ..spec
        };
        assert_eq!(curve_metrics(&t, &per_hundred).unwrap().auc, 16.0);
        assert_eq!(m.steady_return, 4.0);
        assert_eq!(m.convergence_step, Some(600.0));
        assert_eq!(m.first_success_step, Some(600.0));
        assert!((m.steady_success - 0.95).abs() < 1e-12);
        assert_eq!(m.max_success, 1.0);
    }

    #[test]
    fn bad_parameters_are_rejected() {
        let spec = CurveSpec {
            steady_fraction: 0.0,
            ..CurveSpec::default()
        };
        assert!(matches!(
            spec.validate(),
            Err(ReportError::BadParameter {
                name: "steady_fraction",
                ..
            })
        ));
    }

    mod props {
        use super::*;
        use proptest::prelude::*;

        proptest! {
            #[test]
            fn auc_of_a_constant_is_value_times_span(v in -100.0f64..100.0, n in 2usize..50) {
                let steps: Vec<f64> = (0..n).map(|k| 200.0 * k as f64).collect();
                let c = curve(&steps, &vec![v; n]);
                let expect = v * 200.0 * (n - 1) as f64;
                prop_assert!((auc_trapezoid(&c).unwrap() - expect).abs() <= 1e-9 * expect.abs().max(1.0));
            }

            #[test]
            fn smoothing_preserves_bounds(values in proptest::collection::vec(-1e3f64..1e3, 1..60), h in 0usize..8) {
                let m = smooth_centered(&values, h);
                let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                prop_assert!(m.iter().all(|&x| x >= lo - 1e-9 && x <= hi + 1e-9));
            }

            #[test]
            fn converged_suffix_is_inside_the_band(values in proptest::collection::vec(0.0f64..10.0, 1..60)) {
                let steps: Vec<f64> = (1..=values.len()).map(|k| k as f64).collect();
                let c = curve(&steps, &values);
                let spec = CurveSpec::default();
                if let Some(s) = convergence_step(&c, &spec).unwrap() {
                    let k = steps.iter().position(|&x| x == s).unwrap();
                    let steady = steady_mean(&c, spec.steady_fraction).unwrap();
                    let m = smooth_centered(&values, spec.smoothing_half_width);
                    let band = spec.convergence_tolerance * (steady - m[0]).abs();
                    prop_assert!(m[k..].iter().all(|v| (v - steady).abs() <= band));
                    prop_assert!(k == 0 || (m[k - 1] - steady).abs() > band);
                }
            }
        }
    }
}
