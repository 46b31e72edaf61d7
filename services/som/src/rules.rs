//! The "basic rules" the map is taught (paper, Fig. 2: "Results of learning from the basic
//! rules"), and teaching data sampled from them.
//!
//! The paper does not list its rules; it describes what the trained map does: go forward in the
//! open ("upper side of the map"), go back ("lower side"), turn right or left, and "the robot
//! tends to transit in the forward direction and turn left in the corner" (section II.D). The
//! rules below have exactly these behaviours, with distances of our own (stated on the fields):
//!
//! 1. **Boxed in** (forward and both diagonal sonars below `boxed_m`): back off, turning towards
//!    the side with more room — unless the backward sonar is also short, then turn in place.
//! 2. **Blocked ahead** (forward below `front_m`, or a diagonal below `diagonal_m`): turn towards
//!    the more open side, **left on a near tie** (the paper's left turns in corners); turn in place
//!    when the forward range is below `stop_m`, otherwise turn while creeping forward.
//! 3. **Open**: go forward, steering away from side walls nearer than `side_m`.
//!
//! The output is the target direction (tx, ty) in the robot frame, a unit vector.

use crate::sor::TeachingPair;
use biomim_sim_sonar::sonar::idx;
use biomim_sim_sonar::{PixelMap, Rng, SonarWorld, WorldConfig, WorldError};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BasicRules {
    /// Forward range below which the way ahead counts as blocked, m.
    pub front_m: f64,
    /// Diagonal (±45°) range below which the way ahead counts as blocked, m.
    pub diagonal_m: f64,
    /// Forward range below which the robot turns in place, m.
    pub stop_m: f64,
    /// All three front sonars below this: boxed in, back off, m.
    pub boxed_m: f64,
    /// Backward range needed to back off, m.
    pub back_m: f64,
    /// Side walls nearer than this push the heading away, m.
    pub side_m: f64,
    /// Strength of that push (ty per unit of normalised imbalance).
    pub steer_gain: f64,
    /// Left is chosen unless the right side has this factor more room.
    pub left_bias: f64,
}

impl Default for BasicRules {
    fn default() -> Self {
        BasicRules { front_m: 0.8, diagonal_m: 0.55, stop_m: 0.45, boxed_m: 0.4, back_m: 0.4, side_m: 0.8, steer_gain: 0.8, left_bias: 1.1 }
    }
}

/// Which of the three rules applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RuleCase {
    BoxedIn,
    Blocked,
    Open,
}

impl BasicRules {
    /// Which rule applies to six ranges.
    pub fn case(&self, r: &[f64; 6]) -> RuleCase {
        let (rfwd, lfwd, fwd) = (r[idx::RIGHT_FWD], r[idx::LEFT_FWD], r[idx::FWD]);
        if fwd < self.boxed_m && lfwd < self.boxed_m && rfwd < self.boxed_m {
            RuleCase::BoxedIn
        } else if fwd < self.front_m || lfwd < self.diagonal_m || rfwd < self.diagonal_m {
            RuleCase::Blocked
        } else {
            RuleCase::Open
        }
    }

    /// The target direction for six ranges (metres, paper order).
    pub fn heading(&self, r: &[f64; 6]) -> [f64; 2] {
        let (back, right, rfwd, left, lfwd, fwd) = (r[idx::BACK], r[idx::RIGHT], r[idx::RIGHT_FWD], r[idx::LEFT], r[idx::LEFT_FWD], r[idx::FWD]);
        let left_room = left + lfwd;
        let right_room = right + rfwd;
        let turn = if right_room > self.left_bias * left_room { -1.0 } else { 1.0 };
        match self.case(r) {
            // 1. Boxed in.
            RuleCase::BoxedIn => {
                if back > self.back_m {
                    unit(-1.0, 0.5 * turn)
                } else {
                    [0.0, turn]
                }
            }
            // 2. Blocked ahead.
            RuleCase::Blocked => {
                if fwd < self.stop_m || lfwd.min(rfwd) < self.stop_m * 0.8 {
                    [0.0, turn]
                } else {
                    let a = 60f64.to_radians();
                    [a.cos(), turn * a.sin()]
                }
            }
            // 3. Open: forward, pushed away from near side walls.
            RuleCase::Open => {
                let c = self.side_m;
                let push = (left.min(c) - right.min(c)) / c + 0.5 * (lfwd.min(c) - rfwd.min(c)) / c;
                unit(1.0, self.steer_gain * push)
            }
        }
    }
}

fn unit(x: f64, y: f64) -> [f64; 2] {
    let n = (x * x + y * y).sqrt();
    [x / n, y / n]
}

/// How teaching data is sampled.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeachingConfig {
    /// Free poses sampled per training map.
    pub samples_per_map: usize,
    /// Share of the samples where the "open" rule applies; the rest are poses where the robot
    /// is blocked or boxed in. Uniform sampling over free poses would give mostly open poses
    /// (about 80 % on the training maps), and the SOM spends its nodes where the data is dense,
    /// so the rarer cases that avoid collisions would get few nodes (stated choice: 0.35).
    pub open_share: f64,
    /// Also generate bad examples: at each sampled pose, a random heading that collides within
    /// `bad_horizon_steps` steps becomes a teaching pair with evaluation `bad_evaluation` (< 0).
    pub bad_examples: bool,
    pub bad_horizon_steps: usize,
    pub bad_evaluation: f64,
    pub seed: u64,
}

impl Default for TeachingConfig {
    fn default() -> Self {
        TeachingConfig { samples_per_map: 8000, open_share: 0.35, bad_examples: false, bad_horizon_steps: 8, bad_evaluation: -0.5, seed: 1 }
    }
}

/// One row of the teaching data file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TeachingSample {
    pub map: String,
    pub x_m: f64,
    pub y_m: f64,
    pub theta: f64,
    pub ranges_m: [f64; 6],
    pub target: [f64; 2],
    pub evaluation: f64,
}

impl TeachingSample {
    pub fn pair(&self) -> TeachingPair {
        TeachingPair { input: self.ranges_m.to_vec(), output: self.target.to_vec(), evaluation: self.evaluation }
    }
}

/// Samples teaching data from the rules at free poses of the maps (exact readings).
pub fn teaching_data(maps: &[PixelMap], world: &WorldConfig, rules: &BasicRules, cfg: &TeachingConfig) -> Result<Vec<TeachingSample>, WorldError> {
    let mut out = Vec::new();
    for (m, map) in maps.iter().enumerate() {
        let mut rng = Rng::stream(cfg.seed, 100 + m as u64);
        let start = SonarWorld::random_free_pose(map, world, 0.0, &mut rng)?;
        let mut probe = SonarWorld::new(map.clone(), world.clone(), start, cfg.seed)?;
        let open_target = (cfg.samples_per_map as f64 * cfg.open_share.clamp(0.0, 1.0)).round() as usize;
        let other_target = cfg.samples_per_map - open_target;
        let (mut open_made, mut other_made) = (0usize, 0usize);
        let mut tries = 0usize;
        while open_made + other_made < cfg.samples_per_map {
            tries += 1;
            if tries > cfg.samples_per_map * 200 + 1000 {
                break; // too few poses of one kind on this map: keep what we have
            }
            let pose = SonarWorld::random_free_pose(map, world, 0.0, &mut rng)?;
            let r = probe.reading_at(pose).ranges_m;
            let open = rules.case(&r) == RuleCase::Open;
            if (open && open_made >= open_target) || (!open && other_made >= other_target) {
                continue;
            }
            if open {
                open_made += 1;
            } else {
                other_made += 1;
            }
            let target = rules.heading(&r);
            let sample =
                |target: [f64; 2], evaluation: f64| TeachingSample { map: map.name.clone(), x_m: pose.x_m, y_m: pose.y_m, theta: pose.theta, ranges_m: r, target, evaluation };
            out.push(sample(target, 1.0));
            if cfg.bad_examples {
                let a = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
                let h = [a.cos(), a.sin()];
                probe.teleport(pose)?;
                let mut hit = false;
                for _ in 0..cfg.bad_horizon_steps {
                    if probe.step(h)?.collided {
                        hit = true;
                        break;
                    }
                }
                if hit {
                    out.push(sample(h, cfg.bad_evaluation));
                }
            }
        }
    }
    Ok(out)
}

/// Writes teaching data as CSV: `map,x_m,y_m,theta,r1..r6,tx,ty,evaluation`.
pub fn write_teaching_csv(path: &std::path::Path, data: &[TeachingSample]) -> std::io::Result<()> {
    use std::io::Write;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(f, "map,x_m,y_m,theta,r1_back,r2_right,r3_right_fwd,r4_left,r5_left_fwd,r6_fwd,tx,ty,evaluation")?;
    for s in data {
        write!(f, "{},{:.4},{:.4},{:.5}", s.map, s.x_m, s.y_m, s.theta)?;
        for r in s.ranges_m {
            write!(f, ",{r:.4}")?;
        }
        writeln!(f, ",{:.5},{:.5},{}", s.target[0], s.target[1], s.evaluation)?;
    }
    f.flush()
}
