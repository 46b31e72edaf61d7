//! Built-in worlds, drawn in code at 0.05 m/pixel (the ROS default resolution; the paper gives
//! none): rooms and corridors in a **training** set and a different **test** set, and the 6 m
//! circular pool of the Twin-Burger experiment (paper section II.D).
//!
//! Every map is closed by a wall 0.1 m (2 px) thick; obstacles are solid; doors are 1.2 m wide,
//! corridors at least 1.4 m, so the 0.4 m robot passes everywhere.

use crate::map::PixelMap;

/// Metres per pixel of every built-in map.
pub const BUILTIN_RESOLUTION_M: f64 = 0.05;
/// Diameter of the pool (paper: "a circular pool with the diameter of 6 [m]").
pub const POOL_DIAMETER_M: f64 = 6.0;

/// Draws walls on a grid in metres.
#[derive(Debug, Clone)]
pub struct MapBuilder {
    name: String,
    w: usize,
    h: usize,
    res: f64,
    wall: Vec<bool>,
}

impl MapBuilder {
    /// An empty (all free) map of `w_m × h_m` metres.
    pub fn new(name: &str, w_m: f64, h_m: f64) -> MapBuilder {
        let res = BUILTIN_RESOLUTION_M;
        let w = (w_m / res).round() as usize;
        let h = (h_m / res).round() as usize;
        MapBuilder { name: name.into(), w, h, res, wall: vec![false; w * h] }
    }

    fn px(&self, m: f64) -> i64 {
        (m / self.res).round() as i64
    }

    /// Fills the axis-aligned rectangle [x0, x1) × [y0, y1) (metres) with wall.
    pub fn rect(mut self, x0: f64, y0: f64, x1: f64, y1: f64) -> MapBuilder {
        let (i0, i1) = (self.px(x0.min(x1)).max(0), self.px(x0.max(x1)).min(self.w as i64));
        let (j0, j1) = (self.px(y0.min(y1)).max(0), self.px(y0.max(y1)).min(self.h as i64));
        for j in j0..j1 {
            for i in i0..i1 {
                self.wall[j as usize * self.w + i as usize] = true;
            }
        }
        self
    }

    /// Clears (makes free) a rectangle: doors.
    pub fn clear(mut self, x0: f64, y0: f64, x1: f64, y1: f64) -> MapBuilder {
        let (i0, i1) = (self.px(x0.min(x1)).max(0), self.px(x0.max(x1)).min(self.w as i64));
        let (j0, j1) = (self.px(y0.min(y1)).max(0), self.px(y0.max(y1)).min(self.h as i64));
        for j in j0..j1 {
            for i in i0..i1 {
                self.wall[j as usize * self.w + i as usize] = false;
            }
        }
        self
    }

    /// Fills a disc (pixel centres within `r` metres of (cx, cy)).
    pub fn disc(mut self, cx: f64, cy: f64, r: f64) -> MapBuilder {
        for j in 0..self.h {
            for i in 0..self.w {
                let x = (i as f64 + 0.5) * self.res - cx;
                let y = (j as f64 + 0.5) * self.res - cy;
                if x * x + y * y <= r * r {
                    self.wall[j * self.w + i] = true;
                }
            }
        }
        self
    }

    /// Walls of thickness `t` metres along the four edges.
    pub fn border(self, t: f64) -> MapBuilder {
        let (w, h) = (self.w as f64 * self.res, self.h as f64 * self.res);
        self.rect(0.0, 0.0, w, t).rect(0.0, h - t, w, h).rect(0.0, 0.0, t, h).rect(w - t, 0.0, w, h)
    }

    /// Everything outside the disc of radius `r` around (cx, cy) becomes wall.
    pub fn outside_circle(mut self, cx: f64, cy: f64, r: f64) -> MapBuilder {
        for j in 0..self.h {
            for i in 0..self.w {
                let x = (i as f64 + 0.5) * self.res - cx;
                let y = (j as f64 + 0.5) * self.res - cy;
                if x * x + y * y > r * r {
                    self.wall[j * self.w + i] = true;
                }
            }
        }
        self
    }

    pub fn build(self) -> PixelMap {
        // Built-in maps are valid by construction (non-empty, free space present); a failure is
        // a bug in this file.
        PixelMap::from_walls(&self.name, self.w, self.h, self.res, self.wall).expect("built-in maps are valid")
    }
}

const T: f64 = 0.1; // wall thickness

/// A 10 × 8 m room with three boxes.
pub fn train_room() -> PixelMap {
    MapBuilder::new("train_room", 10.0, 8.0).border(T).rect(2.0, 2.0, 3.2, 3.0).rect(6.5, 4.5, 7.5, 6.5).rect(4.0, 5.5, 5.0, 6.3).build()
}

/// A rectangular ring corridor 1.6 m wide around a 6.6 × 4.6 m block.
pub fn train_corridor_loop() -> PixelMap {
    MapBuilder::new("train_corridor_loop", 10.0, 8.0).border(T).rect(1.7, 1.7, 8.3, 6.3).build()
}

/// Two 6 × 6 m rooms joined by a 1.2 m door, a box in each.
pub fn train_two_rooms() -> PixelMap {
    MapBuilder::new("train_two_rooms", 12.0, 6.0).border(T).rect(5.95, 0.0, 6.05, 6.0).clear(5.9, 2.4, 6.1, 3.6).rect(2.0, 3.5, 3.0, 4.5).rect(8.5, 1.5, 9.7, 2.3).build()
}

/// A 12 × 10 m office: a corridor along the bottom, three rooms above with doors, a desk.
pub fn test_office() -> PixelMap {
    MapBuilder::new("test_office", 12.0, 10.0)
        .border(T)
        // wall between corridor (y < 2.5) and rooms
        .rect(0.0, 2.45, 12.0, 2.55)
        .clear(1.4, 2.4, 2.6, 2.6)
        .clear(5.4, 2.4, 6.6, 2.6)
        .clear(9.4, 2.4, 10.6, 2.6)
        // room dividers
        .rect(3.95, 2.5, 4.05, 10.0)
        .rect(7.95, 2.5, 8.05, 10.0)
        // desks
        .rect(1.0, 6.5, 2.6, 7.3)
        .rect(5.5, 5.0, 6.3, 7.5)
        .disc(10.0, 7.0, 0.5)
        .build()
}

/// A zigzag corridor: three parallel legs about 2.1 m wide, joined at alternate ends by 1.5 m
/// openings.
pub fn test_zigzag() -> PixelMap {
    MapBuilder::new("test_zigzag", 10.0, 7.0).border(T).rect(0.0, 2.25, 8.4, 2.45).rect(1.6, 4.55, 10.0, 4.75).build()
}

/// A 10 × 10 m hall with nine round pillars (0.4 m radius) on a 2.5 m grid and one off-grid.
pub fn test_pillars() -> PixelMap {
    let mut b = MapBuilder::new("test_pillars", 10.0, 10.0).border(T);
    for gx in [2.5, 5.0, 7.5] {
        for gy in [2.5, 5.0, 7.5] {
            b = b.disc(gx, gy, 0.4);
        }
    }
    b.rect(3.5, 8.3, 4.5, 9.9).build()
}

/// The 6 m circular pool (paper section II.D), centred in a 6.3 m square: pixels whose centre is
/// outside the 3 m circle are wall.
pub fn pool() -> PixelMap {
    let side = POOL_DIAMETER_M + 0.3;
    MapBuilder::new("pool", side, side).outside_circle(side / 2.0, side / 2.0, POOL_DIAMETER_M / 2.0).build()
}

/// The maps teaching data is sampled from.
pub fn training_maps() -> Vec<PixelMap> {
    vec![train_room(), train_corridor_loop(), train_two_rooms()]
}

/// Maps never used for training.
pub fn test_maps() -> Vec<PixelMap> {
    vec![test_office(), test_zigzag(), test_pillars()]
}

/// Every built-in map's name (training maps, test maps, the pool), for messages that list them.
pub const NAMES: [&str; 7] = ["train_room", "train_corridor_loop", "train_two_rooms", "test_office", "test_zigzag", "test_pillars", "pool"];

/// A built-in map by name (one of [`NAMES`]).
pub fn by_name(name: &str) -> Option<PixelMap> {
    Some(match name {
        "train_room" => train_room(),
        "train_corridor_loop" => train_corridor_loop(),
        "train_two_rooms" => train_two_rooms(),
        "test_office" => test_office(),
        "test_zigzag" => test_zigzag(),
        "test_pillars" => test_pillars(),
        "pool" => pool(),
        _ => return None,
    })
}

#[cfg(test)]
mod names_tests {
    #[test]
    fn every_name_is_a_map_of_that_name() {
        for n in super::NAMES {
            assert_eq!(super::by_name(n).map(|m| m.name), Some(n.to_string()));
        }
        let listed: Vec<String> = super::training_maps().into_iter().chain(super::test_maps()).chain([super::pool()]).map(|m| m.name).collect();
        assert_eq!(listed, super::NAMES.map(String::from).to_vec());
    }
}
