//! Aggregation over seeds: the "mean ± std" cells of every table. A metric that some runs
//! never reach (a run that never hits 80% success has no first-80% step) is aggregated over
//! the runs that reached it and the cell says how many did, instead of silently averaging a
//! placeholder.

use serde::{Deserialize, Serialize};

/// Mean, sample standard deviation and counts of one metric over runs (or episodes).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Mean over the values present (NaN when none is).
    pub mean: f64,
    /// Sample standard deviation (`n − 1` denominator; 0 for a single value, NaN for none).
    pub std: f64,
    /// Number of values present.
    pub n: usize,
    /// Number of values asked for (present or not).
    pub of: usize,
}

impl MeanStd {
    /// Aggregates the present (`Some`, finite) values of `xs`.
    pub fn of_options(xs: impl IntoIterator<Item = Option<f64>>) -> Self {
        let mut of = 0;
        let vals: Vec<f64> = xs
            .into_iter()
            .inspect(|_| of += 1)
            .flatten()
            .filter(|v| v.is_finite())
            .collect();
        let n = vals.len();
        let mean = if n == 0 {
            f64::NAN
        } else {
            vals.iter().sum::<f64>() / n as f64
        };
        let std = match n {
            0 => f64::NAN,
            1 => 0.0,
            _ => (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt(),
        };
        Self { mean, std, n, of }
    }

    /// Aggregates plain values (non-finite ones count as missing).
    pub fn of_values(xs: impl IntoIterator<Item = f64>) -> Self {
        Self::of_options(xs.into_iter().map(Some))
    }

    /// Formats as a table cell with `decimals` digits after dividing by `scale`:
    /// `12.34` (one value), `12.34 ± 0.56` (several), `—` (none), with ` (n/of)` appended
    /// when some values are missing.
    pub fn cell(&self, scale: f64, decimals: usize) -> String {
        if self.n == 0 {
            return "—".to_string();
        }
        let mut s = format!("{:.*}", decimals, self.mean / scale);
        if self.n > 1 {
            s.push_str(&format!(" ± {:.*}", decimals, self.std / scale));
        }
        if self.n < self.of {
            s.push_str(&format!(" ({}/{})", self.n, self.of));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std_by_hand() {
        // mean 4, deviations −2, 0, 2 → Σ² = 8, /(3−1) = 4, std 2.
        let m = MeanStd::of_values([2.0, 4.0, 6.0]);
        assert_eq!((m.mean, m.std, m.n, m.of), (4.0, 2.0, 3, 3));
        assert_eq!(m.cell(1.0, 1), "4.0 ± 2.0");
        assert_eq!(m.cell(2.0, 2), "2.00 ± 1.00");
    }

    #[test]
    fn missing_values_are_counted_not_averaged() {
        let m = MeanStd::of_options([Some(3.0), None, Some(f64::NAN)]);
        assert_eq!((m.mean, m.std, m.n, m.of), (3.0, 0.0, 1, 3));
        assert_eq!(m.cell(1.0, 0), "3 (1/3)");
        assert_eq!(MeanStd::of_options([None]).cell(1.0, 2), "—");
    }
}
