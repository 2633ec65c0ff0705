//! One colour per UAV: the report's palette (`pgl_report::svg::PALETTE`, the colours of the
//! SVG and PNG figures) without its grey, which is the obstacles' colour here, then hues
//! spaced by the golden angle at a fixed saturation and lightness, so 16 or 40 UAVs still get
//! distinct, saturated colours (the browser check finds routes by their hue).

use pgl_report::svg::PALETTE;

/// `n` colours as `#rrggbb`.
pub fn palette(n: usize) -> Vec<String> {
    let base: Vec<&str> = PALETTE.iter().copied().filter(|&c| c != GREY).collect();
    (0..n)
        .map(|i| match base.get(i) {
            Some(c) => (*c).to_string(),
            None => {
                let hue = (i - base.len()) as f64 * 137.507_764 % 360.0;
                hsl_hex(hue, 0.75, 0.45)
            }
        })
        .collect()
}

/// The report palette's grey, left out.
const GREY: &str = "#7f7f7f";

/// HSL (hue in degrees, saturation and lightness in [0, 1]) as `#rrggbb`.
fn hsl_hex(h: f64, s: f64, l: f64) -> String {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = h / 60.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    format!("#{:02x}{:02x}{:02x}", byte(r), byte(g), byte(b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_report_palette_comes_first_and_every_colour_differs() {
        let p = palette(40);
        assert_eq!(p[0], "#1f77b4");
        assert_eq!(p[8], "#17becf");
        assert!(!p.contains(&GREY.to_string()));
        let set: std::collections::HashSet<&String> = p.iter().collect();
        assert_eq!(set.len(), 40);
        assert_eq!(hsl_hex(0.0, 1.0, 0.5), "#ff0000");
        assert_eq!(hsl_hex(120.0, 1.0, 0.5), "#00ff00");
        assert_eq!(hsl_hex(240.0, 1.0, 0.5), "#0000ff");
    }
}
