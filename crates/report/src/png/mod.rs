//! The report's figures as PNG, next to the SVGs of [`crate::plots`]: learning curves with a
//! shaded band over seeds per algorithm ([`curves`], the paper's Figure 1), the top and side
//! projections of one episode's routes ([`routes`]) and an isometric 3D still of its map with
//! the routes ([`iso`]). Drawn with `plotters` on its bitmap backend; text is rasterised by
//! `ab_glyph` from an embedded DejaVu Sans (`fonts/`, Bitstream Vera license), so the binary
//! needs no system font library (no fontconfig, no freetype). Encoded with the `png` crate.
//!
//! Each function returns the PNG bytes; the caller writes them atomically beside the SVG.

pub mod curves;
pub mod iso;
pub mod routes;

use plotters::coord::Shift;
use plotters::prelude::{BitMapBackend, DrawingArea, IntoFont, Text};
use plotters::style::{Color, FontStyle, RGBColor};

use crate::error::{ReportError, Result};

pub use curves::curve_png;
pub use iso::iso_png;
pub use routes::routes_png;

/// DejaVu Sans, the only font the figures use (registered as "sans-serif").
const FONT: &[u8] = include_bytes!("../../fonts/DejaVuSans.ttf");
/// The font family name figures ask for.
pub(crate) const SANS: &str = "sans-serif";

/// Registers [`FONT`] with plotters once per process.
pub(crate) fn ensure_font() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok =
        *ONCE.get_or_init(|| plotters::style::register_font(SANS, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(ReportError::Figure(
            "the embedded DejaVu Sans font does not parse".into(),
        ))
    }
}

/// A drawing error of plotters, as the report's error.
pub(crate) fn plot_err<E: std::fmt::Debug>(what: &str) -> impl Fn(E) -> ReportError + '_ {
    move |e| ReportError::Figure(format!("drawing {what}: {e:?}"))
}

/// Draws a figure's one-line grey key (what the marks mean) at `at`.
pub(crate) fn key_note(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    text: &str,
    at: (i32, i32),
) -> Result<()> {
    let style = (SANS, 14)
        .into_font()
        .color(&RGBColor(80, 80, 80).to_rgba());
    area.draw(&Text::new(text, at, style))
        .map_err(plot_err("the key"))
}

/// `#rrggbb` as a plotters colour (grey for anything else).
pub(crate) fn hex(c: &str) -> RGBColor {
    let byte = |i: usize| u8::from_str_radix(c.get(i..i + 2).unwrap_or("80"), 16).unwrap_or(128);
    if c.len() == 7 && c.starts_with('#') {
        RGBColor(byte(1), byte(3), byte(5))
    } else {
        RGBColor(128, 128, 128)
    }
}

/// An RGB canvas of `width × height` pixels, white.
pub(crate) fn canvas(width: u32, height: u32) -> Vec<u8> {
    vec![255; (width * height * 3) as usize]
}

/// Encodes an RGB buffer as PNG.
pub(crate) fn encode(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let err = |e: png::EncodingError| ReportError::Figure(format!("encoding PNG: {e}"));
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Best);
        let mut w = enc.write_header().map_err(err)?;
        w.write_image_data(rgb).map_err(err)?;
    }
    Ok(out)
}

#[cfg(test)]
pub(crate) mod test_util {
    //! Decoding for the figure tests: size and "not blank" checks on the real bytes.

    /// Decodes a PNG: `(width, height, rgb)`.
    pub fn decode(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(bytes);
        let mut r = dec.read_info().expect("a PNG header");
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).expect("PNG data");
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// Pixels within `tol` (sum of channel differences) of `c`.
    pub fn count_near(rgb: &[u8], c: [u8; 3], tol: i32) -> usize {
        rgb.chunks(3)
            .filter(|p| {
                (0..3)
                    .map(|i| (p[i] as i32 - c[i] as i32).abs())
                    .sum::<i32>()
                    <= tol
            })
            .count()
    }

    /// A route's B-spline smoothing, 8 samples a step.
    pub fn smoothed(route: &[pgl_env::Pos]) -> crate::bspline::SmoothedPath {
        let f: Vec<[f64; 3]> = route
            .iter()
            .map(|p| [p.x as f64, p.y as f64, p.z as f64])
            .collect();
        crate::bspline::SmoothedPath::from_route(&f, 8).expect("a non-empty route")
    }

    /// Pixels that are not white.
    pub fn non_white(rgb: &[u8]) -> usize {
        rgb.chunks(3).filter(|p| p != &[255, 255, 255]).count()
    }
}
