//! The six sonars and their 30° cones (paper, section II.B and II.D).
//!
//! "The target underwater robot is equipped with 6 ultrasonic range sensors in the horizontal
//! plane … set in backward, rightward, right-forward, leftward, left-forward and forward"
//! (section II.B), and "the robot simulator calculates the distances as the pixel number from
//! the center of robot to the first light pixel within the range of 30 degrees for the each
//! direction" (section II.D).
//!
//! Here, exactly: the reading of sonar k is the smallest Euclidean distance from the robot's
//! centre to the **centre** of a wall pixel whose centre lies inside the cone sector
//! (|angle to the sonar's axis| ≤ 15°) and not farther than the maximum range; with no such pixel
//! it is the maximum range. Distances are in pixels (the paper's unit) and metres.
//!
//! The scan visits pixels in order of distance from the robot's pixel (a table sorted once) and
//! stops as soon as no unvisited pixel can beat the current readings, so a reading costs about
//! as many pixel look-ups as there are pixels closer than the farthest of the six readings.

use crate::map::PixelMap;

/// Order and angles of the six sonars (r1..r6 in the paper's order), relative to the heading,
/// counter-clockwise positive: backward 180°, rightward −90°, right-forward −45°, leftward +90°,
/// left-forward +45°, forward 0°. The paper names the directions; the 45° diagonals are ours.
pub const SONAR_NAMES: [&str; 6] = ["backward", "rightward", "right-forward", "leftward", "left-forward", "forward"];
pub const SONAR_ANGLES_DEG: [f64; 6] = [180.0, -90.0, -45.0, 90.0, 45.0, 0.0];
/// Indices into a reading, by direction.
pub mod idx {
    pub const BACK: usize = 0;
    pub const RIGHT: usize = 1;
    pub const RIGHT_FWD: usize = 2;
    pub const LEFT: usize = 3;
    pub const LEFT_FWD: usize = 4;
    pub const FWD: usize = 5;
}

/// Half of √2: the farthest a point in a pixel is from that pixel's centre.
const HALF_DIAG: f64 = std::f64::consts::FRAC_1_SQRT_2;

/// The sonar layout and range.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SonarSpec {
    /// Axis of each sonar relative to the heading, degrees, CCW positive.
    pub angles_deg: [f64; 6],
    /// Full cone angle (paper: 30°).
    pub cone_deg: f64,
    /// Maximum range, metres. Not given in the paper; 3 m is a typical ultrasonic range.
    pub max_range_m: f64,
    /// Standard deviation of additive Gaussian noise on each reading, metres (0 = exact).
    pub noise_sd_m: f64,
}

impl Default for SonarSpec {
    fn default() -> Self {
        SonarSpec { angles_deg: SONAR_ANGLES_DEG, cone_deg: 30.0, max_range_m: 3.0, noise_sd_m: 0.0 }
    }
}

/// Pixel offsets sorted by distance from the origin pixel's centre, up to a radius.
#[derive(Debug, Clone)]
pub struct OffsetTable {
    /// (di, dj, distance between the two pixel centres)
    offsets: Vec<(i32, i32, f64)>,
    radius: f64,
}

impl OffsetTable {
    /// All offsets whose centre distance is at most `radius_px + √2` (so that every pixel within
    /// `radius_px` of any point in the origin pixel is listed).
    pub fn new(radius_px: f64) -> OffsetTable {
        let reach = radius_px + 2.0 * HALF_DIAG;
        let r = reach.ceil() as i32;
        let mut offsets = Vec::new();
        for dj in -r..=r {
            for di in -r..=r {
                let d = ((di * di + dj * dj) as f64).sqrt();
                if d <= reach {
                    offsets.push((di, dj, d));
                }
            }
        }
        offsets.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.1.cmp(&b.1)).then(a.0.cmp(&b.0)));
        OffsetTable { offsets, radius: radius_px }
    }

    pub fn radius_px(&self) -> f64 {
        self.radius
    }

    /// Distance (pixels) from the point (x, y) to the nearest wall pixel **square**, capped at
    /// `cap_px` (returned when no wall is nearer). Used for collisions and clearance.
    pub fn clearance_px(&self, map: &PixelMap, x: f64, y: f64, cap_px: f64) -> f64 {
        let ci = x.floor() as i64;
        let cj = y.floor() as i64;
        let mut best = cap_px.min(self.radius);
        for &(di, dj, nominal) in &self.offsets {
            // A point in pixel (ci, cj) is within HALF_DIAG of its centre, and a point of the
            // wall square within HALF_DIAG of that square's centre.
            if nominal - 2.0 * HALF_DIAG > best {
                break;
            }
            let (i, j) = (ci + di as i64, cj + dj as i64);
            if !map.is_wall(i, j) {
                continue;
            }
            let dx = (i as f64 - x).max(0.0).max(x - (i as f64 + 1.0));
            let dy = (j as f64 - y).max(0.0).max(y - (j as f64 + 1.0));
            let d = (dx * dx + dy * dy).sqrt();
            if d < best {
                best = d;
            }
        }
        best
    }

    /// The six cone readings (pixels) at (x, y) with heading `theta` (rad), for sonar axes
    /// `axes_rad` (relative to the heading), half-angle `half_rad`, range `max_px`.
    pub fn cone_readings(&self, map: &PixelMap, x: f64, y: f64, theta: f64, axes_rad: &[f64; 6], half_rad: f64, max_px: f64) -> [f64; 6] {
        let max_px = max_px.min(self.radius);
        let mut dirs = [(0.0, 0.0); 6];
        for k in 0..6 {
            let a = theta + axes_rad[k];
            dirs[k] = (a.cos(), a.sin());
        }
        let cos_half = half_rad.cos();
        let mut best = [max_px; 6];
        let mut worst = max_px;
        let ci = x.floor() as i64;
        let cj = y.floor() as i64;
        for &(di, dj, nominal) in &self.offsets {
            // The true centre distance is within HALF_DIAG of `nominal` (the robot is somewhere
            // inside its pixel), so once nominal − HALF_DIAG exceeds every reading, no later
            // pixel can shorten one.
            if nominal - HALF_DIAG > worst {
                break;
            }
            let (i, j) = (ci + di as i64, cj + dj as i64);
            if !map.is_wall(i, j) {
                continue;
            }
            let vx = i as f64 + 0.5 - x;
            let vy = j as f64 + 0.5 - y;
            let d = (vx * vx + vy * vy).sqrt();
            if d > worst {
                continue;
            }
            let mut changed = false;
            for k in 0..6 {
                if d < best[k] {
                    // Inside the sector: angle to the axis ≤ half-angle, i.e. v·a ≥ |v| cos(half).
                    // A wall pixel whose centre is the robot's centre (d = 0) is in every cone.
                    let dot = vx * dirs[k].0 + vy * dirs[k].1;
                    if dot >= d * cos_half - 1e-12 {
                        best[k] = d;
                        changed = true;
                    }
                }
            }
            if changed {
                worst = best.iter().cloned().fold(0.0, f64::max);
            }
        }
        best
    }
}

/// Converts the spec's angles to radians.
pub fn axes_rad(spec: &SonarSpec) -> [f64; 6] {
    let mut a = [0.0; 6];
    for k in 0..6 {
        a[k] = spec.angles_deg[k].to_radians();
    }
    a
}
