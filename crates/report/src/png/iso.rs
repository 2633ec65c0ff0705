//! An isometric 3D still of one map with its routes, as PNG: the still counterpart of the
//! interactive viewer (`pglqmix view`). Parallel projection with the viewer towards
//! `(+x, +y, +z)`: screen `u = (x − y)·cos 30°`, `v = (x + y)·sin 30° − z` (v downwards).
//!
//! Painter's algorithm, exact for unit voxels under this view: every obstacle voxel draws its
//! exposed faces that face the viewer (+x, +y, +z), the route segments are drawn with them,
//! and everything is drawn in increasing `x + y + z` of its centre (far to near). Obstacles
//! are translucent, so a route behind a building shows through it, dimmed; starts (○) and
//! targets (■) are drawn last, on top.

use pgl_env::{Grid, Pos};
use plotters::prelude::*;

use super::{canvas, encode, ensure_font, hex, key_note, plot_err, SANS};
use crate::error::Result;
use crate::plots::RouteView;
use crate::svg::PALETTE;

/// Size of an isometric still in pixels.
pub const ISO_SIZE: (u32, u32) = (1100, 1000);
/// UAVs per legend row.
const LEGEND_COLUMNS: usize = 4;

const COS30: f64 = 0.866_025_403_784_438_6;

/// Projection of world points into the image's drawing box.
struct Iso {
    scale: f64,
    offset: (f64, f64),
}

impl Iso {
    fn raw(p: [f64; 3]) -> (f64, f64) {
        ((p[0] - p[1]) * COS30, (p[0] + p[1]) * 0.5 - p[2])
    }

    /// Fits the grid's box into `(x0, y0)–(x1, y1)` pixels.
    fn fit(n: [f64; 3], x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        let corners = (0..8).map(|c| {
            Self::raw([
                if c & 1 == 1 { n[0] } else { 0.0 },
                if c & 2 == 2 { n[1] } else { 0.0 },
                if c & 4 == 4 { n[2] } else { 0.0 },
            ])
        });
        let (mut lo, mut hi) = (
            (f64::INFINITY, f64::INFINITY),
            (f64::NEG_INFINITY, f64::NEG_INFINITY),
        );
        for (u, v) in corners {
            lo = (lo.0.min(u), lo.1.min(v));
            hi = (hi.0.max(u), hi.1.max(v));
        }
        let scale = ((x1 - x0) / (hi.0 - lo.0)).min((y1 - y0) / (hi.1 - lo.1));
        let pad = (
            (x1 - x0 - scale * (hi.0 - lo.0)) / 2.0,
            (y1 - y0 - scale * (hi.1 - lo.1)) / 2.0,
        );
        Self {
            scale,
            offset: (x0 + pad.0 - scale * lo.0, y0 + pad.1 - scale * lo.1),
        }
    }

    fn px(&self, p: [f64; 3]) -> (i32, i32) {
        let (u, v) = Self::raw(p);
        (
            (self.offset.0 + self.scale * u).round() as i32,
            (self.offset.1 + self.scale * v).round() as i32,
        )
    }
}

/// Something drawn in depth order.
enum Item {
    Face([(i32, i32); 4], RGBAColor),
    Segment((i32, i32), (i32, i32), RGBColor),
}

/// The visible exposed faces of obstacle voxel `p` (+z, +x, +y), translucent.
fn voxel_faces(grid: &Grid, p: Pos, iso: &Iso, out: &mut Vec<(f64, Item)>) {
    let free = |q: Pos| !grid.dims().contains(q) || grid.is_free(q);
    let (x, y, z) = (p.x as f64, p.y as f64, p.z as f64);
    let key = x + y + z + 1.5;
    let mut face = |corners: [[f64; 3]; 4], c: (u8, u8, u8)| {
        out.push((
            key,
            Item::Face(corners.map(|q| iso.px(q)), RGBAColor(c.0, c.1, c.2, 0.62)),
        ));
    };
    if free(Pos::new(p.x, p.y, p.z + 1)) {
        let t = z + 1.0;
        face(
            [
                [x, y, t],
                [x + 1.0, y, t],
                [x + 1.0, y + 1.0, t],
                [x, y + 1.0, t],
            ],
            (176, 184, 198),
        );
    }
    if free(Pos::new(p.x + 1, p.y, p.z)) {
        let s = x + 1.0;
        face(
            [
                [s, y, z],
                [s, y + 1.0, z],
                [s, y + 1.0, z + 1.0],
                [s, y, z + 1.0],
            ],
            (128, 136, 152),
        );
    }
    if free(Pos::new(p.x, p.y + 1, p.z)) {
        let s = y + 1.0;
        face(
            [
                [x, s, z],
                [x + 1.0, s, z],
                [x + 1.0, s, z + 1.0],
                [x, s, z + 1.0],
            ],
            (100, 108, 124),
        );
    }
}

/// The isometric still of `grid` with `routes` (their smoothed curves), titled.
pub fn iso_png(grid: &Grid, routes: &[RouteView<'_>], title: &str) -> Result<Vec<u8>> {
    ensure_font()?;
    let (w, h) = ISO_SIZE;
    let mut buf = canvas(w, h);
    let err = plot_err(title);
    let d = grid.dims();
    let n = [d.nx as f64, d.ny as f64, d.nz as f64];
    let legend_rows = routes.len().div_ceil(LEGEND_COLUMNS) as u32;
    let legend_top = h - 30 - 26 * legend_rows;
    let iso = Iso::fit(n, 40.0, 60.0, w as f64 - 40.0, legend_top as f64 - 20.0);
    let centre = |p: Pos| [p.x as f64 + 0.5, p.y as f64 + 0.5, p.z as f64 + 0.5];

    let mut items: Vec<(f64, Item)> = Vec::new();
    for i in (0..d.len()).filter(|&i| grid.is_blocked_index(i)) {
        voxel_faces(grid, d.pos(i), &iso, &mut items);
    }
    for (i, r) in routes.iter().enumerate() {
        let colour = hex(PALETTE[i % PALETTE.len()]);
        let pts = &r.smoothed.points;
        for s in pts.windows(2) {
            let p = [s[0], s[1]].map(|q| [q[0] + 0.5, q[1] + 0.5, q[2] + 0.5]);
            let key = (p[0][0] + p[1][0] + p[0][1] + p[1][1] + p[0][2] + p[1][2]) / 2.0;
            items.push((key, Item::Segment(iso.px(p[0]), iso.px(p[1]), colour)));
        }
    }
    // Stable: faces of one voxel keep their order (top, then sides).
    items.sort_by(|a, b| a.0.total_cmp(&b.0));

    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.draw(&Text::new(title.to_string(), (40, 18), (SANS, 24)))
            .map_err(&err)?;
        // The ground and the grid's box, under everything.
        let ground = [
            [0.0, 0.0, 0.0],
            [n[0], 0.0, 0.0],
            [n[0], n[1], 0.0],
            [0.0, n[1], 0.0],
        ];
        root.draw(&Polygon::new(
            ground.map(|p| iso.px(p)).to_vec(),
            RGBColor(236, 238, 242).filled(),
        ))
        .map_err(&err)?;
        let edge = RGBColor(170, 175, 185);
        for c in 0..8u32 {
            for bit in [1u32, 2, 4] {
                if c & bit == 0 {
                    let corner =
                        |c: u32| [0, 1, 2].map(|a| if c & (1 << a) != 0 { n[a] } else { 0.0 });
                    root.draw(&PathElement::new(
                        vec![iso.px(corner(c)), iso.px(corner(c | bit))],
                        edge.stroke_width(1),
                    ))
                    .map_err(&err)?;
                }
            }
        }
        for (label, p) in [
            ("x", [n[0] + 1.5, 0.0, 0.0]),
            ("y", [0.0, n[1] + 1.5, 0.0]),
            ("z", [0.0, 0.0, n[2] + 1.0]),
        ] {
            root.draw(&Text::new(label, iso.px(p), (SANS, 18)))
                .map_err(&err)?;
        }
        for (_, item) in &items {
            match item {
                Item::Face(c, colour) => root.draw(&Polygon::new(c.to_vec(), colour.filled())),
                Item::Segment(a, b, colour) => {
                    root.draw(&PathElement::new(vec![*a, *b], colour.stroke_width(3)))
                }
            }
            .map_err(&err)?;
        }
        let m = (iso.scale * 0.35).clamp(4.0, 9.0) as i32;
        for (i, r) in routes.iter().enumerate() {
            let colour = hex(PALETTE[i % PALETTE.len()]);
            if let Some(&s) = r.raw.first() {
                let c = iso.px(centre(s));
                root.draw(&Circle::new(c, m, WHITE.filled()))
                    .map_err(&err)?;
                root.draw(&Circle::new(c, m, colour.stroke_width(2)))
                    .map_err(&err)?;
            }
            if let Some(t) = r.target.or(r.raw.last().copied()) {
                let (x, y) = iso.px(centre(t));
                root.draw(&Rectangle::new(
                    [(x - m, y - m), (x + m, y + m)],
                    colour.filled(),
                ))
                .map_err(&err)?;
            }
            let (row, col) = ((i / LEGEND_COLUMNS) as i32, (i % LEGEND_COLUMNS) as i32);
            let (lx, ly) = (40 + col * 260, legend_top as i32 + 26 * row);
            root.draw(&PathElement::new(
                vec![(lx, ly), (lx + 28, ly)],
                colour.stroke_width(4),
            ))
            .map_err(&err)?;
            root.draw(&Text::new(
                format!("UAV {i}"),
                (lx + 36, ly - 9),
                (SANS, 16),
            ))
            .map_err(&err)?;
        }
        key_note(
            &root,
            "isometric view; ○ start, ■ target, lines: cubic B-spline routes; grey: obstacle voxels (translucent)",
            (40, h as i32 - 24),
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
    fn the_still_is_a_decodable_png_with_obstacles_and_routes() {
        let mut g = Grid::empty(Dims::new(10, 10, 8));
        for z in 0..6 {
            for x in 4..6 {
                g.set_blocked(Pos::new(x, 4, z), true);
            }
        }
        let route: Vec<Pos> = (0..10).map(|y| Pos::new(8, y, 3)).collect();
        let sm = smoothed(&route);
        let views = [RouteView {
            raw: &route,
            smoothed: &sm,
            target: Some(Pos::new(8, 9, 3)),
        }];
        let (w, h, rgb) = decode(&iso_png(&g, &views, "instance 0").unwrap());
        assert_eq!((w, h), ISO_SIZE);
        assert!(non_white(&rgb) > 50_000, "{}", non_white(&rgb));
        assert!(
            count_near(&rgb, [0x1f, 0x77, 0xb4], 12) > 300,
            "{}",
            count_near(&rgb, [0x1f, 0x77, 0xb4], 12)
        );
        // Translucent obstacle faces: bluish greys darker than the ground.
        let faces = rgb
            .chunks(3)
            .filter(|p| p[2] > p[0] && p[0] > 110 && p[0] < 215 && p[2] - p[0] < 40)
            .count();
        assert!(faces > 2_000, "{faces} face pixels");
    }

    #[test]
    fn the_projection_fits_the_box_and_puts_near_corners_low() {
        let iso = Iso::fit([10.0, 10.0, 10.0], 0.0, 0.0, 100.0, 100.0);
        let far = iso.px([0.0, 0.0, 10.0]);
        let near = iso.px([10.0, 10.0, 0.0]);
        assert!(far.1 <= 1 && near.1 >= 99, "{far:?} {near:?}");
        assert_eq!(far.0, near.0);
    }
}
