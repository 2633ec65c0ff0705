//! The report's figures, as SVG: learning curves per algorithm (mean over seeds with a ±1 std
//! band, the paper's reward and success figures) and orthographic projections of one episode's
//! routes over the obstacles (top view x–y and side view x–z, raw voxel route dashed, smoothed
//! route solid, start ○, target □).

use pgl_env::{Grid, Pos};

use crate::bspline::SmoothedPath;
use crate::metrics_csv::Curve;
use crate::svg::{nice_ticks, tick_label, Svg, PALETTE};

/// One algorithm's curve over seeds, on a common step grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Legend text (the algorithm's display name).
    pub label: String,
    /// Env steps of the common grid.
    pub steps: Vec<f64>,
    /// Mean over seeds at each step.
    pub mean: Vec<f64>,
    /// Sample std over seeds at each step (0 with one seed).
    pub std: Vec<f64>,
    /// Number of seeds averaged.
    pub seeds: usize,
}

/// Linear interpolation of a curve at `s` (inside its step range).
fn interp(c: &Curve, s: f64) -> f64 {
    let k = c.steps.partition_point(|&x| x < s);
    if k == 0 {
        return c.values[0];
    }
    if k >= c.len() {
        return c.values[c.len() - 1];
    }
    let (s0, s1) = (c.steps[k - 1], c.steps[k]);
    let w = (s - s0) / (s1 - s0);
    c.values[k - 1] * (1.0 - w) + c.values[k] * w
}

impl Band {
    /// Mean and std of several seeds' curves on the steps of the first curve, cut at the
    /// shortest curve's end; curves evaluated at other steps are linearly interpolated.
    /// `None` when there is no non-empty curve.
    pub fn from_curves(label: &str, curves: &[Curve]) -> Option<Self> {
        let curves: Vec<&Curve> = curves.iter().filter(|c| !c.is_empty()).collect();
        let first = curves.first()?;
        let end = curves
            .iter()
            .map(|c| c.steps[c.len() - 1])
            .fold(f64::INFINITY, f64::min);
        let start = curves
            .iter()
            .map(|c| c.steps[0])
            .fold(f64::NEG_INFINITY, f64::max);
        let steps: Vec<f64> = first
            .steps
            .iter()
            .copied()
            .filter(|&s| s >= start && s <= end)
            .collect();
        let k = curves.len() as f64;
        let mut mean = Vec::with_capacity(steps.len());
        let mut std = Vec::with_capacity(steps.len());
        for &s in &steps {
            let v: Vec<f64> = curves.iter().map(|c| interp(c, s)).collect();
            let m = v.iter().sum::<f64>() / k;
            let var = if v.len() > 1 {
                v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1.0)
            } else {
                0.0
            };
            mean.push(m);
            std.push(var.sqrt());
        }
        Some(Self {
            label: label.to_string(),
            steps,
            mean,
            std,
            seeds: curves.len(),
        })
    }
}

/// Plot geometry: the data rectangle inside margins.
struct Frame {
    left: f64,
    top: f64,
    width: f64,
    height: f64,
    x: (f64, f64),
    y: (f64, f64),
}

impl Frame {
    fn px(&self, x: f64) -> f64 {
        self.left + (x - self.x.0) / (self.x.1 - self.x.0) * self.width
    }
    fn py(&self, y: f64) -> f64 {
        self.top + self.height - (y - self.y.0) / (self.y.1 - self.y.0) * self.height
    }

    /// Axes box, ticks, grid lines and labels.
    fn axes(&self, svg: &mut Svg, x_label: &str, y_label: &str) {
        let grid = "stroke:#e0e0e0;stroke-width:1";
        for t in nice_ticks(self.x.0, self.x.1, 6) {
            let x = self.px(t);
            svg.line((x, self.top), (x, self.top + self.height), grid);
            svg.text(
                x,
                self.top + self.height + 16.0,
                11.0,
                "middle",
                0.0,
                &tick_label(t),
            );
        }
        for t in nice_ticks(self.y.0, self.y.1, 5) {
            let y = self.py(t);
            svg.line((self.left, y), (self.left + self.width, y), grid);
            svg.text(self.left - 6.0, y + 4.0, 11.0, "end", 0.0, &tick_label(t));
        }
        svg.rect(
            self.left,
            self.top,
            self.width,
            self.height,
            "fill:none;stroke:#333333;stroke-width:1",
        );
        svg.text(
            self.left + self.width / 2.0,
            self.top + self.height + 36.0,
            12.0,
            "middle",
            0.0,
            x_label,
        );
        let (cx, cy) = (self.left - 46.0, self.top + self.height / 2.0);
        svg.text(cx, cy, 12.0, "middle", -90.0, y_label);
    }
}

/// Range of finite values, padded by 5% (a flat range is widened by 1).
fn padded_range(vals: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// The axes of a curve figure (SVG here, PNG in [`crate::png::curves`]).
pub(crate) struct CurveRanges {
    /// Env steps shown: the bands' steps padded by 5%, from 0 at the lowest.
    pub x: (f64, f64),
    /// Values shown (after `y_scale`).
    pub y: (f64, f64),
    /// Displayed values are clamped into this range.
    pub clip: (f64, f64),
}

/// [`CurveRanges`] of `bands`: with `y_range`, that range padded by 2% (values clipped into
/// it); without, mean ± std of every band, padded by 5%.
pub(crate) fn curve_ranges(
    bands: &[Band],
    y_scale: f64,
    y_range: Option<(f64, f64)>,
) -> CurveRanges {
    let x = padded_range(bands.iter().flat_map(|b| b.steps.iter().copied()));
    let (y, clip) = match y_range {
        Some((lo, hi)) => {
            let pad = 0.02 * (hi - lo);
            ((lo - pad, hi + pad), (lo, hi))
        }
        None => {
            let y = padded_range(bands.iter().flat_map(|b| {
                b.mean
                    .iter()
                    .zip(&b.std)
                    .flat_map(|(m, s)| [(m - s) * y_scale, (m + s) * y_scale])
                    .collect::<Vec<_>>()
            }));
            (y, (f64::NEG_INFINITY, f64::INFINITY))
        }
    };
    CurveRanges {
        x: (x.0.max(0.0).min(x.1 - 1e-9), x.1),
        y,
        clip,
    }
}

/// Learning curves: one line per band (mean) with a shaded ±1 std area; `y_scale` multiplies
/// values for display (100 for success rates in %). `y_range` fixes the displayed range (e.g.
/// 0–100% for rates, so a band never suggests a rate above 100%); values are clipped into it.
/// Without it the range covers the bands, padded by 5%.
pub fn curve_plot(
    bands: &[Band],
    title: &str,
    y_label: &str,
    y_scale: f64,
    y_range: Option<(f64, f64)>,
) -> String {
    let (w, h) = (760.0, 440.0);
    let mut svg = Svg::new(w, h);
    let CurveRanges { x, y, clip } = curve_ranges(bands, y_scale, y_range);
    let y_scale_clip = |v: f64| (v * y_scale).clamp(clip.0, clip.1);
    let f = Frame {
        left: 70.0,
        top: 40.0,
        width: w - 70.0 - 170.0,
        height: h - 40.0 - 60.0,
        x,
        y,
    };
    svg.text(w / 2.0 - 50.0, 24.0, 15.0, "middle", 0.0, title);
    f.axes(&mut svg, "environment steps", y_label);
    for (i, b) in bands.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        if b.seeds > 1 {
            let mut area: Vec<(f64, f64)> = b
                .steps
                .iter()
                .zip(b.mean.iter().zip(&b.std))
                .map(|(&s, (m, sd))| (f.px(s), f.py(y_scale_clip(m + sd))))
                .collect();
            area.extend(
                b.steps
                    .iter()
                    .zip(b.mean.iter().zip(&b.std))
                    .rev()
                    .map(|(&s, (m, sd))| (f.px(s), f.py(y_scale_clip(m - sd)))),
            );
            svg.polygon(
                &area,
                &format!("fill:{color};fill-opacity:0.18;stroke:none"),
            );
        }
        let line: Vec<(f64, f64)> = b
            .steps
            .iter()
            .zip(&b.mean)
            .map(|(&s, &m)| (f.px(s), f.py(y_scale_clip(m))))
            .collect();
        svg.polyline(&line, &format!("stroke:{color};stroke-width:1.6"));
        let ly = f.top + 14.0 + 20.0 * i as f64;
        let lx = f.left + f.width + 16.0;
        svg.line(
            (lx, ly - 4.0),
            (lx + 22.0, ly - 4.0),
            &format!("stroke:{color};stroke-width:3"),
        );
        let seeds = if b.seeds == 1 { "seed" } else { "seeds" };
        svg.text(
            lx + 28.0,
            ly,
            12.0,
            "start",
            0.0,
            &format!("{} ({} {seeds})", b.label, b.seeds),
        );
    }
    svg.finish()
}

/// One UAV's route for the trajectory figure.
pub struct RouteView<'a> {
    /// The voxel route, one position per step.
    pub raw: &'a [Pos],
    /// Its B-spline smoothing.
    pub smoothed: &'a SmoothedPath,
    /// The UAV's target from the suite (drawn ■); when the route ends elsewhere (a failed
    /// episode) its end is drawn ×.
    pub target: Option<Pos>,
}

/// Top (x–y) and side (x–z) orthographic projections of one episode over its map. Obstacle
/// cells are shaded by how many obstacle voxels the projection ray crosses (darker = more).
pub fn trajectory_plot(grid: &Grid, routes: &[RouteView<'_>], title: &str) -> String {
    let d = grid.dims();
    // About 300 px per panel whatever the grid size; markers scale with the cell.
    let cell = (300.0 / d.nx.max(d.ny).max(d.nz).max(1) as f64).clamp(4.0, 60.0);
    let marker = (cell * 0.3).clamp(3.0, 7.0);
    let panel_w = d.nx as f64 * cell;
    let (top_h, side_h) = (d.ny as f64 * cell, d.nz as f64 * cell);
    let (margin, gap) = (50.0, 60.0);
    // One legend line per UAV plus the key line.
    let legend_h = 20.0 * (routes.len() + 2) as f64;
    // Wide enough for the key lines even on a tiny grid.
    let width = (margin * 2.0 + panel_w * 2.0 + gap).max(560.0);
    let height = margin + 30.0 + top_h.max(side_h) + 50.0 + legend_h;
    let mut svg = Svg::new(width, height);
    svg.text(width / 2.0, 26.0, 15.0, "middle", 0.0, title);
    let top0 = (margin, margin + 20.0);
    let side0 = (margin + panel_w + gap, margin + 20.0);
    // Projection counts: top view sums over z, side view over y.
    let mut top = vec![0usize; d.nx * d.ny];
    let mut side = vec![0usize; d.nx * d.nz];
    for i in (0..d.len()).filter(|&i| grid.is_blocked_index(i)) {
        let p = d.pos(i);
        let (x, y, z) = (p.x as usize, p.y as usize, p.z as usize);
        top[x + d.nx * y] += 1;
        side[x + d.nx * z] += 1;
    }
    // Screen y grows downwards; world y (top view) and z (side view) grow upwards.
    let draw_cells =
        |svg: &mut Svg, origin: (f64, f64), counts: &[usize], rows: usize, depth: usize| {
            for r in 0..rows {
                for x in 0..d.nx {
                    let c = counts[x + d.nx * r];
                    if c > 0 {
                        let shade = 0.25 + 0.65 * c as f64 / depth.max(1) as f64;
                        svg.rect(
                            origin.0 + x as f64 * cell,
                            origin.1 + (rows - 1 - r) as f64 * cell,
                            cell,
                            cell,
                            &format!("fill:#404040;fill-opacity:{shade:.2};stroke:none"),
                        );
                    }
                }
            }
        };
    draw_cells(&mut svg, top0, &top, d.ny, d.nz);
    draw_cells(&mut svg, side0, &side, d.nz, d.ny);
    let to_top = |p: [f64; 3]| {
        (
            top0.0 + (p[0] + 0.5) * cell,
            top0.1 + (d.ny as f64 - 0.5 - p[1]) * cell,
        )
    };
    let to_side = |p: [f64; 3]| {
        (
            side0.0 + (p[0] + 0.5) * cell,
            side0.1 + (d.nz as f64 - 0.5 - p[2]) * cell,
        )
    };
    for (origin, h, label) in [
        (top0, top_h, "top view (x–y)"),
        (side0, side_h, "side view (x–z)"),
    ] {
        svg.rect(
            origin.0,
            origin.1,
            panel_w,
            h,
            "fill:none;stroke:#333333;stroke-width:1",
        );
        svg.text(
            origin.0 + panel_w / 2.0,
            origin.1 + h + 18.0,
            12.0,
            "middle",
            0.0,
            label,
        );
    }
    for (i, r) in routes.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let raw: Vec<[f64; 3]> = r
            .raw
            .iter()
            .map(|p| [p.x as f64, p.y as f64, p.z as f64])
            .collect();
        for project in [&to_top as &dyn Fn([f64; 3]) -> (f64, f64), &to_side] {
            let dashed =
                format!("stroke:{color};stroke-width:1;stroke-dasharray:3,3;stroke-opacity:0.7");
            svg.polyline(
                &raw.iter().map(|&p| project(p)).collect::<Vec<_>>(),
                &dashed,
            );
            let solid = format!("stroke:{color};stroke-width:2");
            let pts: Vec<(f64, f64)> = r.smoothed.points.iter().map(|&p| project(p)).collect();
            svg.polyline(&pts, &solid);
            if let Some(&s) = raw.first() {
                svg.circle(
                    project(s),
                    marker,
                    &format!("fill:#ffffff;stroke:{color};stroke-width:2"),
                );
            }
            let end = r.raw.last().copied();
            if let Some(t) = r.target.or(end) {
                let (tx, ty) = project([t.x as f64, t.y as f64, t.z as f64]);
                svg.rect(
                    tx - marker,
                    ty - marker,
                    2.0 * marker,
                    2.0 * marker,
                    &format!("fill:{color};stroke:none"),
                );
            }
            if let (Some(e), Some(t)) = (end, r.target) {
                if e != t {
                    let (ex, ey) = project([e.x as f64, e.y as f64, e.z as f64]);
                    let style = format!("stroke:{color};stroke-width:2.5");
                    svg.line(
                        (ex - marker, ey - marker),
                        (ex + marker, ey + marker),
                        &style,
                    );
                    svg.line(
                        (ex - marker, ey + marker),
                        (ex + marker, ey - marker),
                        &style,
                    );
                }
            }
        }
        let ly = margin + 20.0 + top_h.max(side_h) + 44.0 + 20.0 * i as f64;
        svg.line(
            (margin, ly - 4.0),
            (margin + 22.0, ly - 4.0),
            &format!("stroke:{color};stroke-width:3"),
        );
        svg.text(
            margin + 28.0,
            ly,
            12.0,
            "start",
            0.0,
            &format!(
                "UAV {i}: {:.1} voxels raw, {:.1} smoothed",
                crate::bspline::polyline_length(&raw),
                r.smoothed.length()
            ),
        );
    }
    let key_y = margin + 20.0 + top_h.max(side_h) + 44.0 + 20.0 * routes.len() as f64;
    svg.text(
        margin,
        key_y,
        11.0,
        "start",
        0.0,
        "○ start, ■ target, × end of a route that missed its target; solid: cubic B-spline,",
    );
    svg.text(
        margin,
        key_y + 16.0,
        11.0,
        "start",
        0.0,
        "dashed: raw voxel route; grey: obstacle voxels along the view axis (darker = more)",
    );
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use pgl_env::Dims;

    fn c(steps: &[f64], v: &[f64]) -> Curve {
        Curve::new("r", steps, v).unwrap()
    }

    #[test]
    fn bands_average_seeds_on_common_steps() {
        let a = c(&[200.0, 400.0, 600.0], &[0.0, 2.0, 4.0]);
        let b = c(&[200.0, 400.0], &[2.0, 4.0]);
        let band = Band::from_curves("x", &[a, b]).unwrap();
        assert_eq!(band.steps, vec![200.0, 400.0]);
        assert_eq!(band.mean, vec![1.0, 3.0]);
        assert!((band.std[0] - 2f64.sqrt()).abs() < 1e-12);
        // A seed evaluated at other steps is interpolated: 300 → halfway.
        let odd = c(&[100.0, 300.0, 500.0], &[0.0, 10.0, 20.0]);
        let base = c(&[200.0, 400.0], &[0.0, 0.0]);
        let band = Band::from_curves("y", &[base, odd]).unwrap();
        assert_eq!(band.mean, vec![2.5, 7.5]);
        assert!(Band::from_curves("z", &[]).is_none());
    }

    #[test]
    fn curve_plot_draws_one_line_and_one_band_per_multi_seed_algorithm() {
        let a = Band::from_curves(
            "PGL-QMIX",
            &[c(&[0.0, 200.0], &[0.0, 1.0]), c(&[0.0, 200.0], &[0.0, 0.5])],
        )
        .unwrap();
        let b = Band::from_curves("VDN", &[c(&[0.0, 200.0], &[0.0, 0.2])]).unwrap();
        let svg = curve_plot(
            &[a, b],
            "Success",
            "success rate (%)",
            100.0,
            Some((0.0, 100.0)),
        );
        assert_eq!(svg.matches("<polyline").count(), 2);
        assert_eq!(svg.matches("<polygon").count(), 1);
        assert!(svg.contains("PGL-QMIX (2 seeds)") && svg.contains("VDN (1 seed)"));
    }

    #[test]
    fn trajectory_plot_shows_obstacles_and_both_route_kinds() {
        let mut g = Grid::empty(Dims::new(6, 5, 4));
        g.set_blocked(Pos::new(2, 2, 0), true);
        g.set_blocked(Pos::new(2, 2, 1), true);
        let route: Vec<Pos> = (0..6).map(|x| Pos::new(x, 0, 1)).collect();
        let f: Vec<[f64; 3]> = route
            .iter()
            .map(|p| [p.x as f64, p.y as f64, p.z as f64])
            .collect();
        let sm = SmoothedPath::from_route(&f, 4).unwrap();
        let svg = trajectory_plot(
            &g,
            &[RouteView {
                raw: &route,
                smoothed: &sm,
                target: Some(Pos::new(5, 0, 1)),
            }],
            "episode 0",
        );
        // Top view: one column with 2 voxels; side view: two cells with 1 voxel each.
        assert_eq!(svg.matches("fill:#404040").count(), 3);
        // Raw and smoothed polylines in both panels.
        assert_eq!(svg.matches("<polyline").count(), 4);
        assert!(svg.contains("UAV 0: 5.0 voxels raw, 5.0 smoothed"));
        // Only the legend swatch is a <line>; a route that misses its target adds a × (two
        // lines) in each panel.
        assert_eq!(svg.matches("<line").count(), 1);
        let missed = trajectory_plot(
            &g,
            &[RouteView {
                raw: &route,
                smoothed: &sm,
                target: Some(Pos::new(5, 4, 3)),
            }],
            "episode 0",
        );
        assert_eq!(missed.matches("<line").count(), 5);
    }
}
