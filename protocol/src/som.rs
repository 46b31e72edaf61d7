//! Messages and keys of the SOM navigation loop (paper section II).
//!
//! Lockstep: the sonar-world simulator publishes a [`SonarReading`] for tick t on
//! `biomim/sonar-world/<instance>/reading/<run_id>`; the navigator answers with the
//! [`HeadingCommand`] for the same tick on `biomim/som-navigator/<instance>/heading/<run_id>`;
//! the simulator steps once with it and publishes tick t + 1. Both are must-not-lose traffic
//! (`CongestionControl::Block`, ARCHITECTURE.md "The bus").

use crate::keys::ROOT;
use crate::{check_finite, check_id, Message};
use serde::{Deserialize, Serialize};

/// Service name of the SOM/SOR navigator.
pub const NAVIGATOR: &str = "som-navigator";
/// Service name of the sonar-world simulator.
pub const SONAR_WORLD: &str = "sonar-world";
/// Number of sonars (paper section II.B: backward, rightward, right-forward, leftward,
/// left-forward, forward).
pub const SONARS: usize = 6;
/// Largest range accepted on the bus, metres (far beyond any ultrasonic sonar; guards garbage).
pub const MAX_RANGE_M: f64 = 1000.0;

/// A robot pose in the map frame (metres, radians CCW).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct PoseMsg {
    pub x_m: f64,
    pub y_m: f64,
    pub theta: f64,
}

/// The six sonar ranges at one tick.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SonarReading {
    pub run_id: String,
    pub tick: u64,
    /// r1..r6 in the paper's order (backward, rightward, right-forward, leftward, left-forward,
    /// forward), metres; exactly [`SONARS`] values, finite, in [0, [`MAX_RANGE_M`]].
    pub ranges_m: Vec<f64>,
    /// Optional target direction (tx, ty) in the robot frame, e.g. from a teaching rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target: Option<[f64; 2]>,
    /// Ground-truth pose, for dashboards (navigators must not use it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseMsg>,
}

impl Message for SonarReading {
    const KIND: &'static str = "som.sonar_reading";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        if self.ranges_m.len() != SONARS {
            return Err(format!("{} ranges (need exactly {SONARS})", self.ranges_m.len()));
        }
        check_finite("ranges_m", &self.ranges_m)?;
        if let Some(i) = self.ranges_m.iter().position(|&r| !(0.0..=MAX_RANGE_M).contains(&r)) {
            return Err(format!("ranges_m[{i}] = {} is outside [0, {MAX_RANGE_M}] m", self.ranges_m[i]));
        }
        if let Some(t) = self.target {
            check_finite("target", &t)?;
        }
        if let Some(p) = self.pose {
            check_finite("pose", &[p.x_m, p.y_m, p.theta])?;
        }
        Ok(())
    }
}

/// The navigator's answer: the heading (target direction) (tx, ty) in the robot frame, tx
/// forward, ty left (paper section II.C: "the target direction, the heading of the robot").
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct HeadingCommand {
    pub run_id: String,
    /// The tick of the reading it answers.
    pub tick: u64,
    pub heading: [f64; 2],
    /// The SOR map's winner for the reading (node index, as in [`SomView`]), when the navigator
    /// is the SOR map: what the dashboard highlights (paper Fig. 3). Not used by the simulator.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub winner: Option<u32>,
}

impl Message for HeadingCommand {
    const KIND: &'static str = "som.heading";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        check_finite("heading", &self.heading)?;
        if self.heading.iter().any(|h| h.abs() > 1e6) {
            return Err("heading component above 1e6".into());
        }
        Ok(())
    }
}

/// What the sonar world did with the navigator's answer at one tick (telemetry for dashboards,
/// published after every step on [`applied`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct AppliedHeading {
    pub run_id: String,
    pub tick: u64,
    /// Instance of the navigator asked (its [`SomView`] is at [`som_view`]).
    pub navigator: String,
    /// The heading applied: the reply's, or (0, 0) (robot held) on a miss or a rejected reply.
    pub heading: [f64; 2],
    pub winner: Option<u32>,
    /// `ok`, `deadline` or `rejected`.
    pub outcome: String,
    /// Whether the disc touched a wall in this step, and the run's count so far.
    pub collided: bool,
    pub collisions: u64,
}

impl Message for AppliedHeading {
    const KIND: &'static str = "som.applied_heading";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        check_id("navigator", &self.navigator)?;
        check_finite("heading", &self.heading)?;
        if !["ok", "deadline", "rejected"].contains(&self.outcome.as_str()) {
            return Err(format!("outcome `{}` is not ok, deadline or rejected", self.outcome));
        }
        Ok(())
    }
}

/// Largest map sent on the bus, pixels (4096 × 4096).
pub const MAX_MAP_PIXELS: usize = 1 << 24;

/// A sonar world's pixel map, as its `map` queryable serves it to dashboards.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct WorldMapView {
    pub name: String,
    pub width: u32,
    pub height: u32,
    /// Side of a pixel, m. Poses are in metres from the lower-left corner of pixel (0, 0).
    pub resolution_m: f64,
    /// The robot's radius, m.
    pub radius_m: f64,
    /// The wall mask, run-length coded: lengths of alternating runs, free first (a first run of
    /// 0 if pixel (0, 0) is a wall), over the pixels row by row from the **bottom** row (j = 0,
    /// y = 0 m) up, left to right in a row. The lengths sum to width × height.
    pub walls_rle: Vec<u32>,
}

impl WorldMapView {
    /// Run-length codes a wall mask given row by row from the bottom row.
    pub fn encode_walls(walls: &[bool]) -> Vec<u32> {
        let mut runs = Vec::new();
        let (mut cur, mut n) = (false, 0u32);
        for &w in walls {
            if w != cur {
                runs.push(n);
                cur = w;
                n = 0;
            }
            n += 1;
        }
        runs.push(n);
        runs
    }

    /// The wall mask, row by row from the bottom row.
    pub fn walls(&self) -> Vec<bool> {
        let mut out = Vec::with_capacity((self.width * self.height) as usize);
        for (k, &n) in self.walls_rle.iter().enumerate() {
            out.extend(std::iter::repeat_n(k % 2 == 1, n as usize));
        }
        out
    }
}

impl Message for WorldMapView {
    const KIND: &'static str = "som.world_map";
    fn validate(&self) -> Result<(), String> {
        let n = self.width as usize * self.height as usize;
        if n == 0 || n > MAX_MAP_PIXELS {
            return Err(format!("{} × {} pixels (need 1..={MAX_MAP_PIXELS})", self.width, self.height));
        }
        if !(self.resolution_m.is_finite() && self.resolution_m > 0.0) {
            return Err(format!("resolution_m = {} must be > 0", self.resolution_m));
        }
        check_finite("radius_m", &[self.radius_m])?;
        let total: u64 = self.walls_rle.iter().map(|&r| r as u64).sum();
        if total != n as u64 {
            return Err(format!("walls_rle covers {total} pixels, the map has {n}"));
        }
        Ok(())
    }
}

/// A navigator's SOR map, as its `som` queryable serves it: per node its lattice position, the
/// target direction of its output part (Fig. 2) and its U-matrix value over the input part.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SomView {
    pub cols: u32,
    pub rows: u32,
    /// `rectangular` or `hexagonal`.
    pub lattice: String,
    /// Lattice position of each node (x right, y up; hexagonal rows shifted), in node index
    /// order (the index of [`HeadingCommand::winner`]).
    pub positions: Vec<[f64; 2]>,
    /// (tx, ty) of each node's output part.
    pub headings: Vec<[f64; 2]>,
    /// Mean input-space distance of each node to its lattice neighbours.
    pub u_matrix: Vec<f64>,
}

impl Message for SomView {
    const KIND: &'static str = "som.som_view";
    fn validate(&self) -> Result<(), String> {
        let n = self.cols as usize * self.rows as usize;
        if n == 0 || n > 1 << 20 {
            return Err(format!("{} × {} nodes", self.cols, self.rows));
        }
        for (what, len) in [("positions", self.positions.len()), ("headings", self.headings.len()), ("u_matrix", self.u_matrix.len())] {
            if len != n {
                return Err(format!("{len} {what} for {n} nodes"));
            }
        }
        check_finite("positions", &self.positions.concat())?;
        check_finite("headings", &self.headings.concat())?;
        check_finite("u_matrix", &self.u_matrix)?;
        Ok(())
    }
}

/// Readings of one simulator instance and run.
pub fn sonar_reading(instance: &str, run_id: &str) -> String {
    format!("{ROOT}/{SONAR_WORLD}/{instance}/reading/{run_id}")
}

/// Heading commands of one navigator instance and run.
pub fn heading(instance: &str, run_id: &str) -> String {
    format!("{ROOT}/{NAVIGATOR}/{instance}/heading/{run_id}")
}

/// What one sonar world applied, each step (telemetry).
pub fn applied(instance: &str, run_id: &str) -> String {
    format!("{ROOT}/{SONAR_WORLD}/{instance}/applied/{run_id}")
}

/// Queryable of a sonar world: its [`WorldMapView`].
pub fn world_map(instance: &str) -> String {
    format!("{ROOT}/{SONAR_WORLD}/{instance}/map")
}

/// Queryable of a navigator: its [`SomView`].
pub fn som_view(instance: &str) -> String {
    format!("{ROOT}/{NAVIGATOR}/{instance}/som")
}

/// Every reading / heading of every instance and run.
pub const SONAR_READING_ALL: &str = "biomim/sonar-world/*/reading/*";
pub const APPLIED_ALL: &str = "biomim/sonar-world/*/applied/*";
pub const HEADING_ALL: &str = "biomim/som-navigator/*/heading/*";

/// Parses a reading key into `(instance, run_id)`.
pub fn parse_sonar_reading(key: &str) -> Option<(&str, &str)> {
    crate::keys::parse_run_key(key, SONAR_WORLD, "reading")
}

/// Parses an applied-heading key into `(instance, run_id)`.
pub fn parse_applied(key: &str) -> Option<(&str, &str)> {
    crate::keys::parse_run_key(key, SONAR_WORLD, "applied")
}

/// Parses a heading key into `(instance, run_id)`.
pub fn parse_heading(key: &str) -> Option<(&str, &str)> {
    crate::keys::parse_run_key(key, NAVIGATOR, "heading")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode, ProtocolError};

    fn reading() -> SonarReading {
        SonarReading { run_id: "run-1".into(), tick: 7, ranges_m: vec![1.0, 0.5, 0.7, 2.0, 3.0, 0.4], target: None, pose: Some(PoseMsg { x_m: 1.0, y_m: 2.0, theta: 0.1 }) }
    }

    #[test]
    fn round_trip() {
        let r = reading();
        let back: SonarReading = decode(&encode(&r)).unwrap();
        assert_eq!(back, r);
        let h = HeadingCommand { run_id: "run-1".into(), tick: 7, heading: [0.9, -0.1], winner: Some(12) };
        let back: HeadingCommand = decode(&encode(&h)).unwrap();
        assert_eq!(back, h);
    }

    #[test]
    fn rejects_five_ranges_nan_and_negative() {
        let mut r = reading();
        r.ranges_m.pop();
        let e = decode::<SonarReading>(&encode(&r)).unwrap_err();
        assert!(matches!(&e, ProtocolError::Invalid { detail, .. } if detail.contains("5 ranges")), "{e}");
        let mut r = reading();
        r.ranges_m[2] = -0.1;
        assert!(r.validate().unwrap_err().contains("ranges_m[2]"));
        // NaN cannot be written as JSON by serde_json (it becomes null), so check both paths.
        let mut r = reading();
        r.ranges_m[0] = f64::NAN;
        assert!(r.validate().unwrap_err().contains("not finite"));
        let json = br#"{"schema":1,"kind":"som.sonar_reading","body":{"run_id":"a","tick":0,"ranges_m":[null,1,1,1,1,1]}}"#;
        assert!(matches!(decode::<SonarReading>(json), Err(ProtocolError::Json { .. })));
        let h = HeadingCommand { run_id: "a/b".into(), tick: 0, heading: [1.0, 0.0], winner: None };
        assert!(h.validate().is_err());
        let h = HeadingCommand { run_id: "a".into(), tick: 0, heading: [f64::INFINITY, 0.0], winner: None };
        assert!(h.validate().is_err());
    }

    #[test]
    fn map_and_som_views_round_trip_and_reject_bad_sizes() {
        let walls = vec![true, true, false, false, false, true, false, true, true];
        let rle = WorldMapView::encode_walls(&walls);
        assert_eq!(rle, vec![0, 2, 3, 1, 1, 2]);
        let m = WorldMapView { name: "m".into(), width: 3, height: 3, resolution_m: 0.05, radius_m: 0.2, walls_rle: rle };
        let back: WorldMapView = decode(&encode(&m)).unwrap();
        assert_eq!(back.walls(), walls);
        let mut bad = m.clone();
        bad.walls_rle.push(1);
        assert!(bad.validate().unwrap_err().contains("covers 10 pixels"));
        assert_eq!(WorldMapView::encode_walls(&[false, false]), vec![2]);
        let v =
            SomView { cols: 2, rows: 1, lattice: "rectangular".into(), positions: vec![[0.0, 0.0], [1.0, 0.0]], headings: vec![[1.0, 0.0], [0.0, 1.0]], u_matrix: vec![0.1, 0.2] };
        assert_eq!(decode::<SomView>(&encode(&v)).unwrap(), v);
        let mut bad = v.clone();
        bad.u_matrix.pop();
        assert!(bad.validate().unwrap_err().contains("1 u_matrix for 2 nodes"));
        let a = AppliedHeading { run_id: "r".into(), tick: 3, navigator: "nav".into(), heading: [0.0, 0.0], winner: None, outcome: "maybe".into(), collided: false, collisions: 0 };
        assert!(a.validate().unwrap_err().contains("maybe"));
    }

    #[test]
    fn keys() {
        let k = heading("nav0", "run-1");
        assert_eq!(k, "biomim/som-navigator/nav0/heading/run-1");
        assert_eq!(parse_heading(&k), Some(("nav0", "run-1")));
        assert_eq!(parse_sonar_reading(&k), None);
        let k = sonar_reading("w0", "run-1");
        assert_eq!(k, "biomim/sonar-world/w0/reading/run-1");
        assert_eq!(parse_sonar_reading(&k), Some(("w0", "run-1")));
        assert_eq!(parse_applied(&applied("w0", "run-1")), Some(("w0", "run-1")));
        assert_eq!(world_map("w0"), "biomim/sonar-world/w0/map");
        assert_eq!(som_view("nav0"), "biomim/som-navigator/nav0/som");
    }
}

/// Queryable of a navigator for the lockstep loop: a [`SonarReading`] in, the
/// [`HeadingCommand`] for that tick out.
pub fn navigator_step(instance: &str) -> String {
    format!("biomim/{NAVIGATOR}/{instance}/step")
}
