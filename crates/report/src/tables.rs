//! Rendering of report tables (the paper's Tables 2–4 and the optimality gap) to Markdown for
//! reading and to CSV for re-analysis. Markdown cells are rounded and scaled like the paper
//! (`AUC (×10⁴)`); CSV cells carry the unscaled value with full precision and, for aggregated
//! cells, separate `_mean`, `_std` and `_n` columns, so no number has to be parsed back out of
//! a "12.3 ± 0.4" string.

use crate::stats::MeanStd;

/// One cell of a table.
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    /// Free text (algorithm name, grid).
    Text(String),
    /// An integer count.
    Count(usize),
    /// A mean ± std over seeds or episodes.
    Stat(MeanStd),
}

/// A column: its Markdown title, its CSV key and how its numbers are displayed.
#[derive(Clone, Debug, PartialEq)]
pub struct Column {
    /// Header in Markdown, e.g. `AUC (×10⁴)`.
    pub title: String,
    /// Header stem in CSV, e.g. `auc` (unit in docs/REPORT.md).
    pub key: String,
    /// Markdown shows `value / scale`.
    pub scale: f64,
    /// Digits after the decimal point in Markdown.
    pub decimals: usize,
}

impl Column {
    /// A column shown as `value / scale` with `decimals` digits.
    pub fn new(title: &str, key: &str, scale: f64, decimals: usize) -> Self {
        Self {
            title: title.to_string(),
            key: key.to_string(),
            scale,
            decimals,
        }
    }

    /// A text column.
    pub fn text(title: &str, key: &str) -> Self {
        Self::new(title, key, 1.0, 0)
    }
}

/// A titled table with notes (definitions, counts) printed under it in Markdown.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Heading of the Markdown table.
    pub title: String,
    /// Column definitions.
    pub columns: Vec<Column>,
    /// Rows of cells, one cell per column.
    pub rows: Vec<Vec<Cell>>,
    /// Lines printed under the Markdown table (definitions, warnings).
    pub notes: Vec<String>,
}

impl Table {
    /// An empty table with the given columns.
    pub fn new(title: &str, columns: Vec<Column>) -> Self {
        Self {
            title: title.to_string(),
            columns,
            rows: Vec::new(),
            notes: Vec::new(),
        }
    }

    /// GitHub-flavoured Markdown: a `###` title, the table, then the notes.
    pub fn to_markdown(&self) -> String {
        let mut s = format!("### {}\n\n", self.title);
        let titles: Vec<&str> = self.columns.iter().map(|c| c.title.as_str()).collect();
        s.push_str(&format!("| {} |\n", titles.join(" | ")));
        let rule: Vec<&str> = self
            .columns
            .iter()
            .enumerate()
            .map(|(i, _)| if i == 0 { "---" } else { "---:" })
            .collect();
        s.push_str(&format!("|{}|\n", rule.join("|")));
        for row in &self.rows {
            let cells: Vec<String> = row
                .iter()
                .zip(&self.columns)
                .map(|(cell, col)| match cell {
                    Cell::Text(t) => t.replace('|', "\\|"),
                    Cell::Count(n) => n.to_string(),
                    Cell::Stat(m) => m.cell(col.scale, col.decimals),
                })
                .collect();
            s.push_str(&format!("| {} |\n", cells.join(" | ")));
        }
        if !self.notes.is_empty() {
            s.push('\n');
            for n in &self.notes {
                s.push_str(&format!("{n}\n"));
            }
        }
        s
    }

    /// CSV with one header line. Stat columns expand to `key_mean,key_std,key_n`, unscaled.
    pub fn to_csv(&self) -> String {
        let mut header = Vec::new();
        let stat_col: Vec<bool> = (0..self.columns.len())
            .map(|c| {
                self.rows
                    .iter()
                    .any(|r| matches!(r.get(c), Some(Cell::Stat(_))))
            })
            .collect();
        for (col, &is_stat) in self.columns.iter().zip(&stat_col) {
            if is_stat {
                for suffix in ["mean", "std", "n"] {
                    header.push(format!("{}_{suffix}", col.key));
                }
            } else {
                header.push(col.key.clone());
            }
        }
        let mut s = header.join(",");
        s.push('\n');
        for row in &self.rows {
            let mut fields = Vec::new();
            for (cell, &is_stat) in row.iter().zip(&stat_col) {
                match cell {
                    Cell::Text(t) => fields.push(csv_escape(t)),
                    Cell::Count(n) => fields.push(n.to_string()),
                    Cell::Stat(m) => {
                        fields.push(csv_number(m.mean));
                        fields.push(csv_number(m.std));
                        fields.push(m.n.to_string());
                    }
                }
                if is_stat && !matches!(cell, Cell::Stat(_)) {
                    // A text cell in a stat column still fills the three fields.
                    fields.push(String::new());
                    fields.push(String::new());
                }
            }
            s.push_str(&fields.join(","));
            s.push('\n');
        }
        s
    }
}

/// A number for CSV: empty when not finite (missing), shortest round-trip form otherwise.
fn csv_number(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// Quotes a CSV field when it holds a comma, a quote or a newline.
fn csv_escape(t: &str) -> String {
    if t.contains([',', '"', '\n']) {
        format!("\"{}\"", t.replace('"', "\"\""))
    } else {
        t.to_string()
    }
}

/// The paper's spelling of an algorithm key (`pgl-qmix` → `PGL-QMIX`); unknown keys as given.
pub fn display_name(algo: &str) -> String {
    match algo.to_ascii_lowercase().as_str() {
        "pgl-qmix" | "pgl_qmix" | "pglqmix" => "PGL-QMIX",
        "no-prior" | "no_prior" => "No-Prior",
        "no-ilstm" | "no_ilstm" => "No-iLSTM",
        "no-slstm" | "no_slstm" => "No-sLSTM",
        "mappo" => "MAPPO",
        "qmix" => "QMIX",
        "vdn" => "VDN",
        "cbs" => "CBS",
        "pp" | "prioritized" | "prioritised" => "PP",
        "astar" | "a*" | "independent-astar" => "Independent A*",
        "prior" => "A* prior flown",
        _ => return algo.to_string(),
    }
    .to_string()
}

/// Sort key placing rows in the paper's order (PGL-QMIX, No-Prior, No-iLSTM, No-sLSTM, MAPPO,
/// QMIX, VDN), then the classical planners, then anything else by name.
pub fn paper_order(algo: &str) -> (usize, String) {
    const ORDER: [&str; 11] = [
        "PGL-QMIX",
        "No-Prior",
        "No-iLSTM",
        "No-sLSTM",
        "MAPPO",
        "QMIX",
        "VDN",
        "CBS",
        "PP",
        "Independent A*",
        "A* prior flown",
    ];
    let name = display_name(algo);
    let rank = ORDER.iter().position(|&o| o == name).unwrap_or(ORDER.len());
    (rank, name)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Table {
        let mut t = Table::new(
            "T",
            vec![
                Column::text("Algorithm", "algo"),
                Column::new("AUC (×10⁴)", "auc", 1e4, 3),
                Column::text("Runs", "runs"),
            ],
        );
        t.rows.push(vec![
            Cell::Text("PGL-QMIX".into()),
            Cell::Stat(MeanStd::of_values([169_110.0, 169_130.0])),
            Cell::Count(2),
        ]);
        t.rows.push(vec![
            Cell::Text("a,b".into()),
            Cell::Stat(MeanStd::of_options([None])),
            Cell::Count(1),
        ]);
        t.notes.push("AUC: trapezoid.".into());
        t
    }

    #[test]
    fn markdown_scales_and_rounds_like_the_paper() {
        let md = sample().to_markdown();
        assert!(md.starts_with("### T\n\n| Algorithm | AUC (×10⁴) | Runs |\n|---|---:|---:|\n"));
        assert!(md.contains("| PGL-QMIX | 16.912 ± 0.001 | 2 |"), "{md}");
        assert!(md.contains("| a,b | — | 1 |"));
        assert!(md.ends_with("\nAUC: trapezoid.\n"));
    }

    #[test]
    fn csv_is_unscaled_with_separate_std_and_n() {
        let csv = sample().to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "algo,auc_mean,auc_std,auc_n,runs");
        assert!(
            lines[1].starts_with("PGL-QMIX,169120,14.142135623"),
            "{}",
            lines[1]
        );
        assert!(lines[1].ends_with(",2,2"));
        assert_eq!(lines[2], "\"a,b\",,,0,1");
    }

    #[test]
    fn names_and_order_follow_the_paper() {
        assert_eq!(display_name("no-ilstm"), "No-iLSTM");
        assert_eq!(display_name("my-algo"), "my-algo");
        let mut algos = vec!["vdn", "zeta", "pgl-qmix", "cbs", "qmix"];
        algos.sort_by_key(|a| paper_order(a));
        assert_eq!(algos, vec!["pgl-qmix", "qmix", "vdn", "cbs", "zeta"]);
    }
}
