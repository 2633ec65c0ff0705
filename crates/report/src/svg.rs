//! A minimal SVG writer for the report's plots ([`crate::plots`]): just the elements the plots
//! use, with escaped text and numbers rounded to 0.01 px so files stay small and diffable.
//! Written by hand to keep the report free of a plotting dependency.

use std::fmt::Write;

/// The colour cycle of every plot (Tableau 10), one per algorithm or UAV.
pub const PALETTE: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

/// An SVG document being built.
#[derive(Clone, Debug)]
pub struct Svg {
    width: f64,
    height: f64,
    body: String,
}

/// Escapes the five XML special characters.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// A coordinate rounded to 0.01 (plots need no more, files stay small).
fn n(v: f64) -> String {
    let r = (v * 100.0).round() / 100.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r}")
    }
}

impl Svg {
    /// An empty document of `width × height` px with a white background.
    pub fn new(width: f64, height: f64) -> Self {
        let mut s = Self {
            width,
            height,
            body: String::new(),
        };
        s.rect(0.0, 0.0, width, height, "fill:#ffffff");
        s
    }

    /// A rectangle with a CSS `style`.
    pub fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, style: &str) {
        let _ = writeln!(
            self.body,
            r#"<rect x="{}" y="{}" width="{}" height="{}" style="{}"/>"#,
            n(x),
            n(y),
            n(w),
            n(h),
            escape(style)
        );
    }

    /// A straight line.
    pub fn line(&mut self, a: (f64, f64), b: (f64, f64), style: &str) {
        let _ = writeln!(
            self.body,
            r#"<line x1="{}" y1="{}" x2="{}" y2="{}" style="{}"/>"#,
            n(a.0),
            n(a.1),
            n(b.0),
            n(b.1),
            escape(style)
        );
    }

    fn points(pts: &[(f64, f64)]) -> String {
        pts.iter()
            .map(|&(x, y)| format!("{},{}", n(x), n(y)))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// An open polyline (non-finite points are skipped).
    pub fn polyline(&mut self, pts: &[(f64, f64)], style: &str) {
        let pts: Vec<_> = pts
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        if pts.len() < 2 {
            return;
        }
        let _ = writeln!(
            self.body,
            r#"<polyline points="{}" style="fill:none;{}"/>"#,
            Self::points(&pts),
            escape(style)
        );
    }

    /// A closed polygon (non-finite points are skipped).
    pub fn polygon(&mut self, pts: &[(f64, f64)], style: &str) {
        let pts: Vec<_> = pts
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite())
            .collect();
        if pts.len() < 3 {
            return;
        }
        let _ = writeln!(
            self.body,
            r#"<polygon points="{}" style="{}"/>"#,
            Self::points(&pts),
            escape(style)
        );
    }

    /// A circle.
    pub fn circle(&mut self, c: (f64, f64), r: f64, style: &str) {
        let _ = writeln!(
            self.body,
            r#"<circle cx="{}" cy="{}" r="{}" style="{}"/>"#,
            n(c.0),
            n(c.1),
            n(r),
            escape(style)
        );
    }

    /// Text at `(x, y)`; `anchor` is `start`, `middle` or `end`; `rotate` in degrees.
    pub fn text(&mut self, x: f64, y: f64, size: f64, anchor: &str, rotate: f64, content: &str) {
        let transform = if rotate != 0.0 {
            format!(r#" transform="rotate({} {} {})""#, n(rotate), n(x), n(y))
        } else {
            String::new()
        };
        let _ = writeln!(
            self.body,
            r#"<text x="{}" y="{}" font-size="{}" text-anchor="{}" font-family="sans-serif"{}>{}</text>"#,
            n(x),
            n(y),
            n(size),
            escape(anchor),
            transform,
            escape(content)
        );
    }

    /// The finished document.
    pub fn finish(self) -> String {
        format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" \
             width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n{}</svg>\n",
            self.body,
            w = n(self.width),
            h = n(self.height)
        )
    }
}

/// "Nice" tick positions covering `[lo, hi]` (steps of 1, 2 or 5 × 10^k, about `target`
/// ticks).
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo];
    }
    let raw = (hi - lo) / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label without float noise (`0.30000000000000004` → `0.3`, `150000` → `150k`).
pub fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a >= 1e4 && (v / 1e3).fract().abs() < 1e-9 {
        return format!("{}k", (v / 1e3) as i64);
    }
    let s = format!("{:.6}", v);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn documents_are_well_formed_and_escaped() {
        let mut s = Svg::new(100.0, 50.0);
        s.text(1.0, 2.0, 10.0, "start", 0.0, "a < b & \"c\"");
        s.polyline(&[(0.0, 0.0), (f64::NAN, 1.0), (1.0, 1.0)], "stroke:red");
        s.polyline(&[(0.0, 0.0)], "stroke:red");
        let doc = s.finish();
        assert!(doc.starts_with("<?xml"));
        assert!(doc.contains("a &lt; b &amp; &quot;c&quot;"));
        assert_eq!(doc.matches("<polyline").count(), 1);
        assert!(doc.contains(r#"points="0,0 1,1""#));
        assert!(doc.trim_end().ends_with("</svg>"));
    }

    #[test]
    fn ticks_are_round_numbers_inside_the_range() {
        assert_eq!(
            nice_ticks(0.0, 150_000.0, 5),
            vec![0.0, 50_000.0, 100_000.0, 150_000.0]
        );
        assert_eq!(
            nice_ticks(0.0, 1.0, 5),
            vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
        );
        assert_eq!(nice_ticks(-3.0, 7.0, 5), vec![-2.0, 0.0, 2.0, 4.0, 6.0]);
        assert_eq!(tick_label(0.6000000000000001), "0.6");
        assert_eq!(tick_label(150_000.0), "150k");
        assert_eq!(tick_label(-0.0), "0");
        assert_eq!(tick_label(25.0), "25");
    }
}
