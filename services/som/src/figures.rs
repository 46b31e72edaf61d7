//! PNG figures: the map coloured by target direction (paper Fig. 2), the U-matrix, the winner for
//! a reading (Fig. 3), and trajectories on the map (Fig. 4). Plain RGB rasters through the `png`
//! crate; no plotting library.
//!
//! Lattice drawing: node (x, y) is a `cell × cell` block, x to the right and y **up** (row 0 at
//! the bottom of the image); on the hexagonal lattice odd rows are shifted right by half a cell.

use crate::som::{Lattice, Som};
use crate::sor::SorMap;
use biomim_sim_sonar::map::{write_rgb_png, MapError};
use biomim_sim_sonar::PixelMap;
use std::path::Path;

/// An RGB raster, row 0 at the top.
#[derive(Debug, Clone)]
pub struct Canvas {
    pub w: usize,
    pub h: usize,
    pub rgb: Vec<u8>,
}

impl Canvas {
    pub fn new(w: usize, h: usize, bg: [u8; 3]) -> Canvas {
        let mut rgb = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            rgb.extend_from_slice(&bg);
        }
        Canvas { w, h, rgb }
    }
    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let k = (y as usize * self.w + x as usize) * 3;
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }
    pub fn fill(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: [u8; 3]) {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                self.set(x, y, c);
            }
        }
    }
    pub fn outline(&mut self, x0: i64, y0: i64, w: i64, h: i64, c: [u8; 3]) {
        for x in x0..x0 + w {
            self.set(x, y0, c);
            self.set(x, y0 + h - 1, c);
        }
        for y in y0..y0 + h {
            self.set(x0, y, c);
            self.set(x0 + w - 1, y, c);
        }
    }
    /// A straight line (Bresenham).
    pub fn line(&mut self, a: (i64, i64), b: (i64, i64), c: [u8; 3]) {
        let (mut x0, mut y0) = a;
        let (x1, y1) = b;
        let dx = (x1 - x0).abs();
        let dy = -(y1 - y0).abs();
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let mut err = dx + dy;
        loop {
            self.set(x0, y0, c);
            if x0 == x1 && y0 == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x0 += sx;
            }
            if e2 <= dx {
                err += dx;
                y0 += sy;
            }
        }
    }
    pub fn save(&self, path: &Path) -> Result<(), MapError> {
        write_rgb_png(path, self.w, self.h, &self.rgb)
    }
}

/// HSV (h in degrees, s and v in [0, 1]) to RGB.
pub fn hsv(h: f64, s: f64, v: f64) -> [u8; 3] {
    let h = h.rem_euclid(360.0) / 60.0;
    let c = v * s;
    let x = c * (1.0 - (h % 2.0 - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    let to = |u: f64| ((u + m).clamp(0.0, 1.0) * 255.0).round() as u8;
    [to(r), to(g), to(b)]
}

/// The colour of a target direction (Fig. 2): hue = heading angle atan2(ty, tx) (0° forward is
/// red, 90° left is yellow-green, 180° back is cyan, −90° right is violet), value = |t| (≤ 1).
pub fn heading_colour(t: [f64; 2]) -> [u8; 3] {
    let a = t[1].atan2(t[0]).to_degrees();
    let m = (t[0] * t[0] + t[1] * t[1]).sqrt().min(1.0);
    hsv(a, 1.0, 0.25 + 0.75 * m)
}

fn node_block(som: &Som, node: usize, cell: usize) -> (i64, i64) {
    let (x, y) = som.coords(node);
    let shift = if som.lattice() == Lattice::Hexagonal && y % 2 == 1 { cell / 2 } else { 0 };
    let px = (x * cell + shift) as i64;
    let py = ((som.rows() - 1 - y) * cell) as i64;
    (px, py)
}

fn lattice_canvas(som: &Som, cell: usize, extra_w: usize) -> Canvas {
    let w = som.cols() * cell + cell / 2 + extra_w;
    Canvas::new(w, som.rows() * cell, [255, 255, 255])
}

/// Draws a colour-wheel legend of heading colours with its centre at (cx, cy).
fn wheel(c: &mut Canvas, cx: i64, cy: i64, r: i64) {
    for dy in -r..=r {
        for dx in -r..=r {
            let d = ((dx * dx + dy * dy) as f64).sqrt();
            if d <= r as f64 {
                // Image y points down; the robot's forward is up in the legend, left to the left.
                let t = [-dy as f64 / r as f64, -dx as f64 / r as f64];
                c.set(cx + dx, cy + dy, heading_colour(t));
            }
        }
    }
}

/// Fig. 2: each node coloured by its target direction, with a colour-wheel legend (forward up,
/// left to the left).
pub fn heading_map(sor: &SorMap, cell: usize) -> Canvas {
    let som = &sor.som;
    let legend = som.rows() * cell / 2;
    let mut c = lattice_canvas(som, cell, legend + cell);
    for k in 0..som.nodes() {
        let o = sor.node_output(k);
        let (px, py) = node_block(som, k, cell);
        c.fill(px, py, cell as i64, cell as i64, heading_colour([o[0], o[1]]));
    }
    let cx = (som.cols() * cell + cell / 2 + cell / 2 + legend / 2) as i64;
    wheel(&mut c, cx, (som.rows() * cell / 2) as i64, (legend / 2 - 2) as i64);
    c
}

/// The U-matrix in grey (white = far from the neighbours: cluster borders).
pub fn u_matrix_image(som: &Som, mask: Option<&[bool]>, cell: usize) -> Canvas {
    let u = som.u_matrix(mask);
    let (lo, hi) = u.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    let span = (hi - lo).max(1e-12);
    let mut c = lattice_canvas(som, cell, 0);
    for (k, &v) in u.iter().enumerate() {
        let g = (((v - lo) / span) * 255.0).round() as u8;
        let (px, py) = node_block(som, k, cell);
        c.fill(px, py, cell as i64, cell as i64, [g, g, g]);
    }
    c
}

/// Fig. 3: for one reading, the input-space distance of every node (dark = near) on the left,
/// the heading map on the right, the winner outlined in white on both, and the recalled heading
/// as an arrow from the centre of a small panel on the far right.
pub fn winner_figure(sor: &SorMap, ranges_m: &[f64], cell: usize) -> Result<Canvas, crate::som::SomError> {
    let som = &sor.som;
    let x = sor.encode_input(ranges_m)?;
    let (winner, _) = sor.winner(ranges_m)?;
    let d: Vec<f64> = (0..som.nodes()).map(|k| (0..sor.inputs).map(|i| (x[i] - som.weight(k)[i]).powi(2)).sum::<f64>().sqrt()).collect();
    let dmax = d.iter().cloned().fold(1e-12, f64::max);
    let panel = som.cols() * cell + cell / 2;
    let arrow_w = som.rows() * cell / 2;
    let mut c = Canvas::new(panel * 2 + cell + arrow_w, som.rows() * cell, [255, 255, 255]);
    let heading = sor.recall(ranges_m)?;
    for k in 0..som.nodes() {
        let (px, py) = node_block(som, k, cell);
        let g = ((d[k] / dmax).sqrt() * 255.0).round() as u8;
        c.fill(px, py, cell as i64, cell as i64, [g, g, g]);
        let o = sor.node_output(k);
        c.fill(px + (panel + cell) as i64, py, cell as i64, cell as i64, heading_colour([o[0], o[1]]));
    }
    let (wx, wy) = node_block(som, winner, cell);
    for off in [0i64, (panel + cell) as i64] {
        c.outline(wx + off - 1, wy - 1, cell as i64 + 2, cell as i64 + 2, [255, 255, 255]);
        c.outline(wx + off - 2, wy - 2, cell as i64 + 4, cell as i64 + 4, [0, 0, 0]);
    }
    let ox = (panel * 2 + cell + arrow_w / 2) as i64;
    let oy = (som.rows() * cell / 2) as i64;
    let len = (arrow_w / 2 - 4) as f64;
    let n = (heading[0].powi(2) + heading[1].powi(2)).sqrt().max(1e-9);
    // Forward is up, left is left, as in the legend.
    let tip = (ox - (heading[1] / n * len) as i64, oy - (heading[0] / n * len) as i64);
    for w in -1..=1 {
        c.line((ox + w, oy), (tip.0 + w, tip.1), heading_colour([heading[0], heading[1]]));
    }
    c.fill(ox - 3, oy - 3, 7, 7, [0, 0, 0]);
    Ok(c)
}

/// Fig. 4: the map (free black, walls light grey), trajectories as white lines, collisions as
/// red dots, the robot's final position as a white square of its diameter.
pub fn trajectories(map: &PixelMap, paths: &[Vec<(f64, f64)>], collisions: &[(f64, f64)], radius_m: f64, scale: usize) -> Canvas {
    let s = scale.max(1);
    let (w, h) = (map.width() * s, map.height() * s);
    let mut c = Canvas::new(w, h, [0, 0, 0]);
    for j in 0..map.height() {
        for i in 0..map.width() {
            if map.is_wall(i as i64, j as i64) {
                c.fill((i * s) as i64, ((map.height() - 1 - j) * s) as i64, s as i64, s as i64, [190, 190, 170]);
            }
        }
    }
    let res = map.resolution_m();
    let to_px = |p: (f64, f64)| ((p.0 / res * s as f64) as i64, (h as f64 - p.1 / res * s as f64) as i64);
    for path in paths {
        for seg in path.windows(2) {
            c.line(to_px(seg[0]), to_px(seg[1]), [255, 255, 255]);
        }
        if let Some(&last) = path.last() {
            let (x, y) = to_px(last);
            let r = (radius_m / res * s as f64) as i64;
            c.fill(x - r, y - r, 2 * r, 2 * r, [255, 255, 255]);
        }
    }
    for &p in collisions {
        let (x, y) = to_px(p);
        c.fill(x - 2, y - 2, 5, 5, [230, 30, 30]);
    }
    c
}
