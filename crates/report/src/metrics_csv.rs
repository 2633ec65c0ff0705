//! Reading a run's `metrics.csv` (written row by row by the learner's evaluation, one row per
//! greedy evaluation every 200 environment steps) into named numeric columns, and extracting
//! the learning curves the metrics of [`crate::curve`] are computed on.
//!
//! Columns are found by header name, never by position, so a learner may add columns. Empty
//! fields, `NaN` and `inf` are kept as non-finite values and dropped when a curve is built; a
//! final line cut short by a crash (no trailing newline, too few fields) is skipped and noted in
//! [`MetricsTable::truncated_last_line`]. Any other malformed row is a typed error.

use std::path::{Path, PathBuf};

use crate::error::{ReportError, Result};

/// The x axis of every learning curve: environment transitions collected so far.
pub const STEP_COLUMN: &str = "env_steps";
/// Mean greedy episode return over the evaluation suite (the paper's "reward").
pub const RETURN_COLUMN: &str = "eval_return_mean";
/// Fraction of evaluation episodes in which every UAV reached its target without collision.
pub const SUCCESS_COLUMN: &str = "eval_success_rate";

/// A parsed `metrics.csv`: one `f64` vector per column, all of the same length.
#[derive(Clone, Debug, PartialEq)]
pub struct MetricsTable {
    /// Where the table came from (for error messages).
    pub path: PathBuf,
    /// Header names in file order.
    pub columns: Vec<String>,
    /// `data[c][r]`: column `c`, row `r`. Missing or unparsable-as-float-but-empty fields are NaN.
    data: Vec<Vec<f64>>,
    /// Whether a partial final line (an interrupted write) was skipped.
    pub truncated_last_line: bool,
}

/// One learning curve: finite `(step, value)` pairs with strictly increasing steps.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// The column the values came from (for messages and legends).
    pub name: String,
    /// Environment steps of each evaluation.
    pub steps: Vec<f64>,
    /// The evaluated quantity at each step.
    pub values: Vec<f64>,
    /// Rows dropped because the step or the value was not finite.
    pub dropped: usize,
}

impl MetricsTable {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self> {
        let text = crate::io::read_to_string(path)?;
        Self::parse(path, &text)
    }

    /// Parses CSV text (comma-separated, one header line, no quoting: the learner writes only
    /// numbers). `path` is used in error messages only.
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let bad = |line: usize, message: String| ReportError::BadRow {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines
            .next()
            .ok_or_else(|| bad(1, "empty file: no header line".into()))?;
        let columns: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let mut data = vec![Vec::new(); columns.len()];
        let ends_with_newline = text.ends_with('\n');
        let rows: Vec<(usize, &str)> = lines.collect();
        let mut truncated_last_line = false;
        for (k, &(i, line)) in rows.iter().enumerate() {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != columns.len() {
                let is_last = k + 1 == rows.len();
                if is_last && !ends_with_newline && fields.len() < columns.len() {
                    truncated_last_line = true;
                    continue;
                }
                return Err(bad(
                    i + 1,
                    format!("{} fields, header has {}", fields.len(), columns.len()),
                ));
            }
            for (c, f) in fields.iter().enumerate() {
                data[c].push(parse_field(f).map_err(|m| bad(i + 1, m))?);
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            columns,
            data,
            truncated_last_line,
        })
    }

    /// Number of data rows.
    pub fn rows(&self) -> usize {
        self.data.first().map_or(0, Vec::len)
    }

    /// The values of column `name`, or [`ReportError::MissingColumn`].
    pub fn column(&self, name: &str) -> Result<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|i| self.data[i].as_slice())
            .ok_or_else(|| ReportError::MissingColumn {
                path: self.path.clone(),
                column: name.to_string(),
            })
    }

    /// The curve of column `y` against [`STEP_COLUMN`].
    pub fn curve(&self, y: &str) -> Result<Curve> {
        Curve::new(y, self.column(STEP_COLUMN)?, self.column(y)?)
    }
}

/// Parses one numeric field. Empty means missing (NaN); `nan`/`inf` in any case are accepted
/// because Rust's and Python's float formatting both write them.
fn parse_field(f: &str) -> std::result::Result<f64, String> {
    let t = f.trim();
    if t.is_empty() {
        return Ok(f64::NAN);
    }
    t.parse::<f64>()
        .or_else(|_| match t.to_ascii_lowercase().as_str() {
            "nan" | "-nan" => Ok(f64::NAN),
            "inf" | "+inf" | "infinity" => Ok(f64::INFINITY),
            "-inf" | "-infinity" => Ok(f64::NEG_INFINITY),
            _ => Err(()),
        })
        .map_err(|_| format!("`{t}` is not a number"))
}

impl Curve {
    /// Builds a curve from parallel step and value columns, dropping non-finite pairs.
    /// Errors if the remaining steps do not strictly increase.
    pub fn new(name: &str, steps: &[f64], values: &[f64]) -> Result<Self> {
        let mut c = Curve {
            name: name.to_string(),
            steps: Vec::with_capacity(steps.len()),
            values: Vec::with_capacity(values.len()),
            dropped: 0,
        };
        for (&s, &v) in steps.iter().zip(values) {
            if s.is_finite() && v.is_finite() {
                if c.steps.last().is_some_and(|&last| s <= last) {
                    return Err(ReportError::NonMonotoneSteps {
                        column: name.to_string(),
                        index: c.steps.len(),
                    });
                }
                c.steps.push(s);
                c.values.push(v);
            } else {
                c.dropped += 1;
            }
        }
        c.dropped += steps.len().abs_diff(values.len());
        Ok(c)
    }

    /// Number of finite evaluations.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether the curve has no finite evaluation.
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// The curve restricted to evaluations at `step <= max_step` (a common horizon when runs
    /// of different lengths are compared).
    pub fn truncated(&self, max_step: f64) -> Curve {
        let n = self.steps.partition_point(|&s| s <= max_step);
        Curve {
            name: self.name.clone(),
            steps: self.steps[..n].to_vec(),
            values: self.values[..n].to_vec(),
            dropped: self.dropped,
        }
    }

    /// Errors with [`ReportError::TooShort`] unless at least `needed` points exist.
    pub fn require(&self, needed: usize) -> Result<()> {
        if self.len() < needed {
            return Err(ReportError::TooShort {
                column: self.name.clone(),
                found: self.len(),
                needed,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<MetricsTable> {
        MetricsTable::parse(Path::new("m.csv"), text)
    }

    #[test]
    fn columns_are_found_by_name_and_extras_are_ignored() {
        let t = parse("eval_return_mean,env_steps,extra\n1.5,200,x9\n").unwrap_err();
        assert!(matches!(t, ReportError::BadRow { line: 2, .. }), "{t}");
        let t = parse("eval_return_mean,env_steps,extra\n1.5,200,7\n2.5,400,8\n").unwrap();
        let c = t.curve(RETURN_COLUMN).unwrap();
        assert_eq!(c.steps, vec![200.0, 400.0]);
        assert_eq!(c.values, vec![1.5, 2.5]);
        assert!(matches!(
            t.curve(SUCCESS_COLUMN),
            Err(ReportError::MissingColumn { .. })
        ));
    }

    #[test]
    fn nan_and_empty_fields_are_dropped_from_curves() {
        let t = parse("env_steps,eval_return_mean\n200,NaN\n400,\n600,3\n800,inf\n").unwrap();
        assert_eq!(t.rows(), 4);
        let c = t.curve(RETURN_COLUMN).unwrap();
        assert_eq!(c.steps, vec![600.0]);
        assert_eq!(c.dropped, 3);
    }

    #[test]
    fn a_partial_last_line_is_skipped_but_a_partial_middle_line_is_an_error() {
        let t = parse("env_steps,eval_return_mean\n200,1\n400").unwrap();
        assert!(t.truncated_last_line);
        assert_eq!(t.rows(), 1);
        let e = parse("env_steps,eval_return_mean\n200\n400,1\n").unwrap_err();
        assert!(matches!(e, ReportError::BadRow { line: 2, .. }));
    }

    #[test]
    fn empty_files_and_decreasing_steps_are_typed_errors() {
        assert!(matches!(parse(""), Err(ReportError::BadRow { .. })));
        let t = parse("env_steps,eval_return_mean\n400,1\n200,2\n").unwrap();
        assert!(matches!(
            t.curve(RETURN_COLUMN),
            Err(ReportError::NonMonotoneSteps { index: 1, .. })
        ));
        let header_only = parse("env_steps,eval_return_mean\n").unwrap();
        let c = header_only.curve(RETURN_COLUMN).unwrap();
        assert!(matches!(
            c.require(2),
            Err(ReportError::TooShort { found: 0, .. })
        ));
    }

    #[test]
    fn truncation_keeps_the_horizon_inclusive() {
        let c = Curve::new("r", &[200.0, 400.0, 600.0], &[1.0, 2.0, 3.0]).unwrap();
        assert_eq!(c.truncated(400.0).steps, vec![200.0, 400.0]);
        assert_eq!(c.truncated(100.0).len(), 0);
    }
}
