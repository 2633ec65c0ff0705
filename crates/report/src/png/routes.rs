//! One episode's routes as PNG: the top (x–y) and side (x–z) orthographic projections over
//! the obstacles, as [`crate::plots::trajectory_plot`] draws them in SVG: obstacle cells shaded
//! by how many obstacle voxels the view ray crosses, the raw voxel route dashed, the cubic
//! B-spline solid, start ○, target ■, and × where a route ended off its target.

use pgl_env::{Grid, Pos};
use plotters::coord::Shift;
use plotters::prelude::*;

use super::{canvas, encode, ensure_font, hex, key_note, plot_err, SANS};
use crate::error::{ReportError, Result};
use crate::plots::RouteView;
use crate::svg::PALETTE;

/// Width of a projection figure; its height grows with the number of UAVs in the legend.
pub const ROUTES_WIDTH: u32 = 1200;
/// Height of the two panels.
const PANELS_H: u32 = 620;
/// Legend line height.
const LINE_H: u32 = 26;

/// The height of a projection figure with `n` routes.
pub fn routes_height(n: usize) -> u32 {
    PANELS_H + 40 + LINE_H * (n as u32 + 1)
}

fn f3(p: Pos) -> [f64; 3] {
    [p.x as f64, p.y as f64, p.z as f64]
}

/// One panel: `across` is the world axis drawn upwards (1 = y for the top view, 2 = z for the
/// side view); obstacle voxels are counted along the other.
fn panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    grid: &Grid,
    routes: &[RouteView<'_>],
    across: usize,
    caption: &str,
) -> Result<()> {
    let err = plot_err(caption);
    let d = grid.dims();
    let n = [d.nx, d.ny, d.nz];
    let (rows, depth_axis) = (n[across], 3 - across);
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (SANS, 20))
        .margin(14)
        .x_label_area_size(34)
        .y_label_area_size(40)
        .build_cartesian_2d(0f64..d.nx as f64, 0f64..rows as f64)
        .map_err(&err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x")
        .y_desc(if across == 1 { "y" } else { "z" })
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style((SANS, 14))
        .axis_desc_style((SANS, 16))
        .draw()
        .map_err(&err)?;
    let mut count = vec![0usize; d.nx * rows];
    for i in (0..d.len()).filter(|&i| grid.is_blocked_index(i)) {
        let p = f3(d.pos(i));
        count[p[0] as usize + d.nx * p[across] as usize] += 1;
    }
    let depth = n[depth_axis].max(1) as f64;
    let cells = count
        .iter()
        .enumerate()
        .filter(|(_, &c)| c > 0)
        .map(|(k, &c)| {
            let (x, r) = ((k % d.nx) as f64, (k / d.nx) as f64);
            let shade = 0.25 + 0.65 * c as f64 / depth;
            Rectangle::new(
                [(x, r), (x + 1.0, r + 1.0)],
                RGBColor(64, 64, 64).mix(shade).filled(),
            )
        });
    chart.draw_series(cells).map_err(&err)?;
    let at = |p: [f64; 3]| (p[0] + 0.5, p[across] + 0.5);
    let marker = (area.dim_in_pixel().1 as f64 / rows.max(1) as f64 * 0.3).clamp(3.0, 8.0) as i32;
    for (i, r) in routes.iter().enumerate() {
        let colour = hex(PALETTE[i % PALETTE.len()]);
        let raw: Vec<(f64, f64)> = r.raw.iter().map(|&p| at(f3(p))).collect();
        chart
            .draw_series(DashedLineSeries::new(
                raw.clone(),
                6,
                5,
                colour.mix(0.75).stroke_width(2),
            ))
            .map_err(&err)?;
        let smooth = r.smoothed.points.iter().map(|&p| at(p));
        chart
            .draw_series(LineSeries::new(smooth, colour.stroke_width(3)))
            .map_err(&err)?;
        if let Some(&s) = raw.first() {
            chart
                .draw_series([
                    Circle::new(s, marker, WHITE.filled()),
                    Circle::new(s, marker, colour.stroke_width(2)),
                ])
                .map_err(&err)?;
        }
        let end = r.raw.last().copied();
        if let Some(t) = r.target.or(end) {
            chart
                .draw_series(std::iter::once(
                    EmptyElement::at(at(f3(t)))
                        + Rectangle::new([(-marker, -marker), (marker, marker)], colour.filled()),
                ))
                .map_err(&err)?;
        }
        if let (Some(e), Some(t)) = (end, r.target) {
            if e != t {
                chart
                    .draw_series(std::iter::once(Cross::new(
                        at(f3(e)),
                        marker + 2,
                        colour.stroke_width(3),
                    )))
                    .map_err(&err)?;
            }
        }
    }
    Ok(())
}

/// The two projections of one episode over its map, with a legend of the UAVs' lengths.
pub fn routes_png(grid: &Grid, routes: &[RouteView<'_>], title: &str) -> Result<Vec<u8>> {
    ensure_font()?;
    if routes.len() > 200 {
        return Err(ReportError::Figure(format!(
            "{} routes are too many for one figure",
            routes.len()
        )));
    }
    let (w, h) = (ROUTES_WIDTH, routes_height(routes.len()));
    let mut buf = canvas(w, h);
    let err = plot_err(title);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let root = root.titled(title, (SANS, 24)).map_err(&err)?;
        let (panels, legend) = root.split_vertically(PANELS_H);
        let (top, side) = panels.split_horizontally(w / 2);
        panel(&top, grid, routes, 1, "top view (x–y)")?;
        panel(&side, grid, routes, 2, "side view (x–z)")?;
        for (i, r) in routes.iter().enumerate() {
            let colour = hex(PALETTE[i % PALETTE.len()]);
            let y = 18 + (LINE_H * i as u32) as i32;
            legend
                .draw(&PathElement::new(
                    vec![(50, y), (80, y)],
                    colour.stroke_width(4),
                ))
                .map_err(&err)?;
            let raw: Vec<[f64; 3]> = r.raw.iter().map(|&p| f3(p)).collect();
            legend
                .draw(&Text::new(
                    format!(
                        "UAV {i}: {:.1} voxels raw, {:.1} smoothed",
                        crate::bspline::polyline_length(&raw),
                        r.smoothed.length()
                    ),
                    (90, y - 9),
                    (SANS, 16),
                ))
                .map_err(&err)?;
        }
        let key = 18 + (LINE_H * routes.len() as u32) as i32;
        key_note(
            &legend,
            "○ start, ■ target, × end of a route that missed its target; solid: cubic B-spline, dashed: raw voxel route; grey: obstacles along the view axis",
            (50, key - 8),
        )?;
        root.present().map_err(&err)?;
    }
    encode(w, h, &buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::png::test_util::{count_near, decode, non_white, smoothed};
    use pgl_env::Dims;

    #[test]
    fn projections_are_a_decodable_png_of_the_right_size_with_routes_and_obstacles() {
        let mut g = Grid::empty(Dims::new(10, 8, 6));
        for z in 0..4 {
            g.set_blocked(Pos::new(4, 4, z), true);
        }
        let route: Vec<Pos> = (0..10).map(|x| Pos::new(x, 1, 2)).collect();
        let sm = smoothed(&route);
        let views = [RouteView {
            raw: &route,
            smoothed: &sm,
            target: Some(Pos::new(9, 1, 2)),
        }];
        let (w, h, rgb) = decode(&routes_png(&g, &views, "episode 0").unwrap());
        assert_eq!((w, h), (ROUTES_WIDTH, routes_height(1)));
        assert!(non_white(&rgb) > 10_000);
        assert!(count_near(&rgb, [0x1f, 0x77, 0xb4], 12) > 300);
        // The obstacle column: grey cells in both panels.
        let grey = rgb
            .chunks(3)
            .filter(|p| p[0] == p[1] && p[1] == p[2] && p[0] > 60 && p[0] < 200)
            .count();
        assert!(grey > 1_000, "{grey} grey pixels");
    }
}
