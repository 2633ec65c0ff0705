//! Learning curves as PNG, as the paper's Figure 1: per algorithm the mean over seeds as a
//! line and a shaded band of ±1 standard deviation (drawn when there are several seeds), with
//! a legend naming the algorithm and its number of seeds. The same [`Band`]s as the SVG of
//! [`crate::plots::curve_plot`], with the same colours and ranges.

use plotters::prelude::*;

use super::{canvas, encode, ensure_font, hex, key_note, plot_err, SANS};
use crate::error::Result;
use crate::plots::{curve_ranges, Band, CurveRanges};
use crate::svg::{tick_label, PALETTE};

/// Size of a curve figure in pixels.
pub const CURVE_SIZE: (u32, u32) = (1200, 700);

/// The curves of `bands` as a PNG: `y_scale` multiplies values for display (100 for rates in
/// %), `y_range` fixes the axis (values are clipped into it), as in the SVG.
pub fn curve_png(
    bands: &[Band],
    title: &str,
    y_label: &str,
    y_scale: f64,
    y_range: Option<(f64, f64)>,
) -> Result<Vec<u8>> {
    ensure_font()?;
    let (w, h) = CURVE_SIZE;
    let mut buf = canvas(w, h);
    let err = plot_err(title);
    let CurveRanges { x, y, clip } = curve_ranges(bands, y_scale, y_range);
    let scaled = |v: f64| (v * y_scale).clamp(clip.0, clip.1);
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        let (plot, legend) = root.split_horizontally(w - 260);
        let mut chart = ChartBuilder::on(&plot)
            .caption(title, (SANS, 26))
            .margin(18)
            .x_label_area_size(56)
            .y_label_area_size(80)
            .build_cartesian_2d(x.0..x.1, y.0..y.1)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc("environment steps")
            .y_desc(y_label)
            .x_label_formatter(&|v| tick_label(*v))
            .y_label_formatter(&|v| tick_label(*v))
            .label_style((SANS, 16))
            .axis_desc_style((SANS, 18))
            .light_line_style(RGBColor(238, 238, 238))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(&err)?;
        for (i, b) in bands.iter().enumerate() {
            let colour = hex(PALETTE[i % PALETTE.len()]);
            if b.seeds > 1 {
                let upper = b
                    .steps
                    .iter()
                    .zip(b.mean.iter().zip(&b.std))
                    .map(|(&s, (m, sd))| (s, scaled(m + sd)));
                let lower = b
                    .steps
                    .iter()
                    .zip(b.mean.iter().zip(&b.std))
                    .rev()
                    .map(|(&s, (m, sd))| (s, scaled(m - sd)));
                let area: Vec<(f64, f64)> = upper.chain(lower).collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        area,
                        colour.mix(0.2).filled(),
                    )))
                    .map_err(&err)?;
            }
            let line = b.steps.iter().zip(&b.mean).map(|(&s, &m)| (s, scaled(m)));
            chart
                .draw_series(LineSeries::new(line, colour.stroke_width(3)))
                .map_err(&err)?;
            let ly = 70 + 30 * i as i32;
            legend
                .draw(&PathElement::new(
                    vec![(10, ly), (42, ly)],
                    colour.stroke_width(4),
                ))
                .map_err(&err)?;
            let seeds = if b.seeds == 1 { "seed" } else { "seeds" };
            legend
                .draw(&Text::new(
                    format!("{} ({} {seeds})", b.label, b.seeds),
                    (50, ly - 9),
                    (SANS, 17),
                ))
                .map_err(&err)?;
        }
        if bands.iter().any(|b| b.seeds > 1) {
            let ly = 70 + 30 * bands.len() as i32 + 10;
            key_note(&legend, "band: ±1 std over seeds", (10, ly))?;
        }
        root.present().map_err(&err)?;
    }
    encode(w, h, &buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics_csv::Curve;
    use crate::png::test_util::{count_near, decode, non_white};

    fn c(steps: &[f64], v: &[f64]) -> Curve {
        Curve::new("r", steps, v).unwrap()
    }

    #[test]
    fn curves_are_a_decodable_png_with_bands_in_the_algorithm_colours() {
        let steps: Vec<f64> = (0..20).map(|k| 200.0 * k as f64).collect();
        let rise = |a: f64| {
            steps
                .iter()
                .map(|s| (s / 4000.0 * a).min(1.0))
                .collect::<Vec<_>>()
        };
        let a =
            Band::from_curves("PGL-QMIX", &[c(&steps, &rise(1.0)), c(&steps, &rise(0.6))]).unwrap();
        let b = Band::from_curves("VDN", &[c(&steps, &rise(0.3))]).unwrap();
        let bytes = curve_png(
            &[a, b],
            "Evaluation success",
            "success rate (%)",
            100.0,
            Some((0.0, 100.0)),
        )
        .unwrap();
        let (w, h, rgb) = decode(&bytes);
        assert_eq!((w, h), CURVE_SIZE);
        assert!(
            non_white(&rgb) > 20_000,
            "{} non-white pixels",
            non_white(&rgb)
        );
        // The mean lines in the palette's first two colours, the band a light tint of the first.
        let blue = [0x1f, 0x77, 0xb4];
        assert!(
            count_near(&rgb, blue, 12) > 500,
            "{}",
            count_near(&rgb, blue, 12)
        );
        assert!(count_near(&rgb, [0xff, 0x7f, 0x0e], 12) > 500);
        let tint = [0xd2, 0xe4, 0xf0]; // 20% of #1f77b4 over white
        assert!(
            count_near(&rgb, tint, 12) > 2_000,
            "{}",
            count_near(&rgb, tint, 12)
        );
    }
}
