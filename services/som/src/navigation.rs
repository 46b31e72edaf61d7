//! Navigation with the SOR map (paper section II.C–D), its baselines, trials and metrics, and
//! the lockstep loop of the bus as a pure function.
//!
//! "The robot takes an action by finding the best-matching node in the map" (II.C): a
//! [`Navigator`] turns six ranges into a target direction (tx, ty), which [`SonarWorld::step`]
//! follows. Baselines on the same maps and seeds: the teaching rule itself ([`BasicRules`]) and a
//! [`BraitenbergVehicle`].

use crate::rules::BasicRules;
use crate::sor::SorMap;
use biomim_protocol::som::{HeadingCommand, PoseMsg, SomView, SonarReading, WorldMapView, SONARS};
use biomim_protocol::{decode, encode, Message, ProtocolError};
use biomim_sim_sonar::sonar::idx;
use biomim_sim_sonar::{OffsetTable, PixelMap, Pose, SonarWorld, StepOutcome, WorldConfig, WorldError};
use serde::{Deserialize, Serialize};

#[derive(Debug, thiserror::Error)]
pub enum NavError {
    #[error("a reading must have exactly {SONARS} ranges, got {0}")]
    RangeCount(usize),
    #[error("range {index} = {value} is not a finite number >= 0")]
    BadRange { index: usize, value: f64 },
    #[error(transparent)]
    World(#[from] WorldError),
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error("the SOR map failed: {0}")]
    Som(#[from] crate::som::SomError),
    #[error("heading for tick {got} answers a reading of tick {want}")]
    TickMismatch { want: u64, got: u64 },
    #[error("invalid message: {0}")]
    Invalid(String),
}

/// Checks a reading: exactly six finite, non-negative ranges.
pub fn check_ranges(r: &[f64]) -> Result<[f64; 6], NavError> {
    if r.len() != SONARS {
        return Err(NavError::RangeCount(r.len()));
    }
    let mut out = [0.0; 6];
    for (i, &v) in r.iter().enumerate() {
        if !(v.is_finite() && v >= 0.0) {
            return Err(NavError::BadRange { index: i, value: v });
        }
        out[i] = v;
    }
    Ok(out)
}

/// Braitenberg's vehicle 2a/3-style obstacle avoider (Braitenberg, "Vehicles", 1984): each
/// wheel is driven by a base speed plus the *uncrossed* excitation of the proximity sensors on
/// its own side (an obstacle on the left speeds up the left wheel, turning the vehicle away), and
/// inhibited by the forward sensor, which also excites the right wheel a little (a fixed left
/// turn bias, as the paper's robot turns left in corners). Proximity p = max(0, 1 − r/range_m).
/// The heading sent is (forward, turn) = ((v_L + v_R)/2, (v_R − v_L)/2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BraitenbergVehicle {
    pub range_m: f64,
    pub base: f64,
    /// Excitation of a wheel by the diagonal and side sensors of its own side.
    pub w_diagonal: f64,
    pub w_side: f64,
    /// Inhibition of both wheels by the forward sensor.
    pub w_forward: f64,
    /// Extra excitation of the right wheel by the forward sensor (left turn bias).
    pub w_bias: f64,
}

impl Default for BraitenbergVehicle {
    fn default() -> Self {
        BraitenbergVehicle { range_m: 1.2, base: 1.0, w_diagonal: 1.6, w_side: 0.6, w_forward: 1.4, w_bias: 0.9 }
    }
}

impl BraitenbergVehicle {
    pub fn heading(&self, r: &[f64; 6]) -> [f64; 2] {
        let p = |k: usize| (1.0 - r[k] / self.range_m).max(0.0);
        let front = p(idx::FWD);
        let v_left = self.base + self.w_diagonal * p(idx::LEFT_FWD) + self.w_side * p(idx::LEFT) - self.w_forward * front;
        let v_right = self.base + self.w_diagonal * p(idx::RIGHT_FWD) + self.w_side * p(idx::RIGHT) - self.w_forward * front + self.w_bias * front;
        [(v_left + v_right) / 2.0, (v_right - v_left) / 2.0]
    }
}

/// What turns a reading into a heading.
#[derive(Debug, Clone)]
pub enum Controller {
    /// The SOR map (the paper's navigator).
    Sor(Box<SorMap>),
    /// The teaching rule itself.
    Rule(BasicRules),
    Braitenberg(BraitenbergVehicle),
}

impl Controller {
    pub fn name(&self) -> &'static str {
        match self {
            Controller::Sor(_) => "sor",
            Controller::Rule(_) => "rule",
            Controller::Braitenberg(_) => "braitenberg",
        }
    }
}

/// The navigator: a reading in, a heading out. Pure (no bus, no clock); the service wraps
/// [`Navigator::step`].
#[derive(Debug, Clone)]
pub struct Navigator {
    pub controller: Controller,
    handled: u64,
}

impl Navigator {
    pub fn new(controller: Controller) -> Navigator {
        Navigator { controller, handled: 0 }
    }

    /// A SOR navigator from a saved map (`sor_map.json`); the error names the file.
    pub fn from_map_file(path: &std::path::Path) -> Result<Navigator, NavError> {
        let (sor, _) = crate::io::load_sor(path).map_err(|e| NavError::Invalid(format!("{}: {e}", path.display())))?;
        Ok(Navigator::new(Controller::Sor(Box::new(sor))))
    }

    pub fn handled(&self) -> u64 {
        self.handled
    }

    /// The target direction (tx, ty) for six ranges in metres.
    pub fn heading(&self, ranges_m: &[f64]) -> Result<[f64; 2], NavError> {
        Ok(self.heading_and_winner(ranges_m)?.0)
    }

    /// The target direction, and the SOR map's winner node (`None` for the baselines).
    pub fn heading_and_winner(&self, ranges_m: &[f64]) -> Result<([f64; 2], Option<usize>), NavError> {
        let r = check_ranges(ranges_m)?;
        Ok(match &self.controller {
            Controller::Sor(map) => {
                let (y, w) = map.recall_with_winner(&r)?;
                ([y[0], y[1]], Some(w))
            }
            Controller::Rule(rules) => (rules.heading(&r), None),
            Controller::Braitenberg(b) => (b.heading(&r), None),
        })
    }

    /// One step of the bus protocol: a [`SonarReading`] in, the [`HeadingCommand`] for the same
    /// run and tick out. Invalid readings are errors (the service counts and logs them).
    pub fn step(&mut self, reading: &SonarReading) -> Result<HeadingCommand, NavError> {
        reading.validate().map_err(NavError::Invalid)?;
        let (heading, winner) = self.heading_and_winner(&reading.ranges_m)?;
        self.handled += 1;
        Ok(HeadingCommand { run_id: reading.run_id.clone(), tick: reading.tick, heading, winner: winner.map(|w| w as u32) })
    }

    /// The SOR map for dashboards (Fig. 2 colours, U-matrix over the ranges); `None` for the
    /// baselines, which have no map.
    pub fn som_view(&self) -> Option<SomView> {
        let Controller::Sor(map) = &self.controller else { return None };
        let som = &map.som;
        Some(SomView {
            cols: som.cols() as u32,
            rows: som.rows() as u32,
            lattice: match som.lattice() {
                crate::som::Lattice::Rectangular => "rectangular",
                crate::som::Lattice::Hexagonal => "hexagonal",
            }
            .into(),
            positions: (0..som.nodes()).map(|k| som.position(k)).map(|(x, y)| [x, y]).collect(),
            headings: (0..som.nodes()).map(|k| map.node_output(k)).map(|o| [o[0], o[1]]).collect(),
            u_matrix: som.u_matrix(Some(map.input_mask())),
        })
    }
}

/// Metrics of one trial.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialMetrics {
    pub map: String,
    pub controller: String,
    pub seed: u64,
    pub steps: u64,
    /// Steps in which the robot hit a wall.
    pub collisions: u64,
    pub collisions_per_1000_steps: f64,
    /// Step (1-based) of the first collision; `None` if there was none.
    pub steps_to_first_collision: Option<u64>,
    /// Share of the free cells (0.4 m squares the robot's centre can reach) the centre entered.
    pub coverage: f64,
    /// Mean distance from the disc's edge to the nearest wall, m.
    pub mean_clearance_m: f64,
    pub min_clearance_m: f64,
    /// Path smoothness: total absolute heading change per metre travelled, rad/m (lower is
    /// smoother).
    pub turn_per_m: f64,
    /// Mean |Δω| between steps, rad/s per step (lower is smoother).
    pub mean_abs_turn_rate_change: f64,
    pub distance_m: f64,
}

/// A trial's metrics and its path.
#[derive(Debug, Clone)]
pub struct Trial {
    pub metrics: TrialMetrics,
    /// Centre positions (m), one per step, starting with the start pose.
    pub path: Vec<(f64, f64)>,
    pub collision_points: Vec<(f64, f64)>,
}

/// Side of a coverage cell, m (the robot's diameter).
pub const COVERAGE_CELL_M: f64 = 0.4;

/// The coverage grid of a map: which 0.4 m cells hold at least one pixel centre where the robot's
/// centre can be (disc clear of walls).
#[derive(Debug, Clone)]
pub struct CoverageGrid {
    pub cols: usize,
    pub rows: usize,
    pub cell_m: f64,
    pub reachable: Vec<bool>,
}

impl CoverageGrid {
    pub fn new(map: &PixelMap, radius_m: f64) -> CoverageGrid {
        let res = map.resolution_m();
        let cell_m = COVERAGE_CELL_M;
        let cols = ((map.width() as f64 * res) / cell_m).ceil() as usize;
        let rows = ((map.height() as f64 * res) / cell_m).ceil() as usize;
        let r_px = radius_m / res;
        let table = OffsetTable::new(r_px + 2.0);
        let mut reachable = vec![false; cols * rows];
        for j in 0..map.height() {
            for i in 0..map.width() {
                if map.is_wall(i as i64, j as i64) {
                    continue;
                }
                let (x, y) = (i as f64 + 0.5, j as f64 + 0.5);
                if table.clearance_px(map, x, y, r_px + 1.0) >= r_px {
                    let c = ((x * res / cell_m) as usize).min(cols - 1);
                    let r = ((y * res / cell_m) as usize).min(rows - 1);
                    reachable[r * cols + c] = true;
                }
            }
        }
        CoverageGrid { cols, rows, cell_m, reachable }
    }

    pub fn cell(&self, x_m: f64, y_m: f64) -> Option<usize> {
        if x_m < 0.0 || y_m < 0.0 {
            return None;
        }
        let (c, r) = ((x_m / self.cell_m) as usize, (y_m / self.cell_m) as usize);
        (c < self.cols && r < self.rows).then_some(r * self.cols + c)
    }

    pub fn reachable_count(&self) -> usize {
        self.reachable.iter().filter(|r| **r).count()
    }
}

/// Runs one trial: `steps` control periods from `start`, sonar noise seeded by `seed`.
pub fn run_trial(map: &PixelMap, world_cfg: &WorldConfig, navigator: &Navigator, start: Pose, steps: u64, seed: u64, grid: Option<&CoverageGrid>) -> Result<Trial, NavError> {
    let owned;
    let grid = match grid {
        Some(g) => g,
        None => {
            owned = CoverageGrid::new(map, world_cfg.robot.radius_m);
            &owned
        }
    };
    let mut world = SonarWorld::new(map.clone(), world_cfg.clone(), start, seed)?;
    let mut visited = vec![false; grid.reachable.len()];
    let mut path = vec![(start.x_m, start.y_m)];
    if let Some(c) = grid.cell(start.x_m, start.y_m) {
        visited[c] = true;
    }
    let mut reading = world.reading();
    let mut first = None;
    let mut collision_points = Vec::new();
    let (mut clear_sum, mut clear_min) = (0.0, f64::INFINITY);
    let (mut turn_sum, mut dist, mut dw_sum) = (0.0, 0.0, 0.0);
    let mut last_theta = start.theta;
    let mut last_w = 0.0;
    for _ in 0..steps {
        let heading = navigator.heading(&reading.ranges_m)?;
        let o: StepOutcome = world.step(heading)?;
        if o.collided {
            first.get_or_insert(o.tick);
            collision_points.push((o.pose.x_m, o.pose.y_m));
        }
        if let Some(c) = grid.cell(o.pose.x_m, o.pose.y_m) {
            visited[c] = true;
        }
        clear_sum += o.clearance_m;
        clear_min = clear_min.min(o.clearance_m);
        let mut dth = o.pose.theta - last_theta;
        dth = (dth + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        turn_sum += dth.abs();
        last_theta = o.pose.theta;
        dw_sum += (o.omega_rad_s - last_w).abs();
        last_w = o.omega_rad_s;
        dist += o.moved_m;
        path.push((o.pose.x_m, o.pose.y_m));
        reading = o.reading;
    }
    let reach = grid.reachable_count().max(1);
    let covered = visited.iter().zip(&grid.reachable).filter(|(v, r)| **v && **r).count();
    let n = steps.max(1) as f64;
    let metrics = TrialMetrics {
        map: map.name.clone(),
        controller: navigator.controller.name().into(),
        seed,
        steps,
        collisions: world.collisions(),
        collisions_per_1000_steps: world.collisions() as f64 * 1000.0 / n,
        steps_to_first_collision: first,
        coverage: covered as f64 / reach as f64,
        mean_clearance_m: clear_sum / n,
        min_clearance_m: if clear_min.is_finite() { clear_min } else { 0.0 },
        turn_per_m: if dist > 1e-9 { turn_sum / dist } else { 0.0 },
        mean_abs_turn_rate_change: dw_sum / n,
        distance_m: dist,
    };
    Ok(Trial { metrics, path, collision_points })
}

/// The bus loop as a pure function: every tick the world's reading is put in a
/// [`SonarReading`], encoded and decoded as on the wire, handed to [`Navigator::step`], whose
/// [`HeadingCommand`] is encoded, decoded, checked against the tick, and stepped. Returns the
/// outcomes; equals [`run_trial`]'s motion for the same inputs.
pub fn lockstep(world: &mut SonarWorld, navigator: &mut Navigator, run_id: &str, steps: u64) -> Result<Vec<StepOutcome>, NavError> {
    lockstep_observed(world, navigator, run_id, steps, |_, _, _| Ok(()))
}

/// [`lockstep`], calling `observe` with each step's reading, the navigator's answer and the
/// outcome (what a replay into the live view needs).
pub fn lockstep_observed(
    world: &mut SonarWorld,
    navigator: &mut Navigator,
    run_id: &str,
    steps: u64,
    mut observe: impl FnMut(&SonarReading, &HeadingCommand, &StepOutcome) -> Result<(), NavError>,
) -> Result<Vec<StepOutcome>, NavError> {
    let mut reading = world.reading();
    let mut out = Vec::with_capacity(steps as usize);
    for _ in 0..steps {
        let tick = world.tick();
        let p = world.pose();
        let msg =
            SonarReading { run_id: run_id.to_string(), tick, ranges_m: reading.ranges_m.to_vec(), target: None, pose: Some(PoseMsg { x_m: p.x_m, y_m: p.y_m, theta: p.theta }) };
        let received: SonarReading = decode(&encode(&msg))?;
        let cmd = navigator.step(&received)?;
        let back: HeadingCommand = decode(&encode(&cmd))?;
        if back.tick != tick {
            return Err(NavError::TickMismatch { want: tick, got: back.tick });
        }
        let o = world.step(back.heading)?;
        observe(&received, &back, &o)?;
        reading = o.reading;
        out.push(o);
    }
    Ok(out)
}

/// A built-in world (`pool` gets the pool's vehicle dynamics) with the robot at a free start pose
/// (0.3 m clearance) drawn from `seed`: what the services and benchmarks run.
pub fn builtin_world(name: &str, seed: u64) -> Result<SonarWorld, NavError> {
    let cfg = if name == "pool" { biomim_sim_sonar::WorldConfig::pool() } else { biomim_sim_sonar::WorldConfig::default() };
    builtin_world_with(name, cfg, seed)
}

/// A world from a built-in name or a map file: ROS map_server `.yaml` (with its PGM/PNG image,
/// resolution and thresholds), or a `.png` / `.pgm` image read with `conv` (the paper's convention,
/// free black, unless told otherwise). The robot starts at a free pose (0.3 m clearance) drawn from
/// `seed`. Errors name the file.
pub fn world_from(spec: &str, conv: biomim_sim_sonar::map::PixelConvention, seed: u64) -> Result<SonarWorld, NavError> {
    if biomim_sim_sonar::builtin::by_name(spec).is_some() {
        return builtin_world(spec, seed);
    }
    let path = std::path::Path::new(spec);
    let ext = path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).unwrap_or_default();
    let map = match ext.as_str() {
        "yaml" | "yml" => PixelMap::load_ros_yaml(path),
        "png" => PixelMap::load_png(path, conv),
        "pgm" => PixelMap::load_pgm(path, conv),
        _ => {
            return Err(NavError::Invalid(format!("world `{spec}` is neither a built-in ({}) nor a .yaml/.png/.pgm map file", biomim_sim_sonar::builtin::NAMES.join(", "))));
        }
    }
    .map_err(|e| NavError::Invalid(format!("{spec}: {e}")))?;
    let cfg = WorldConfig::default();
    let mut rng = biomim_sim_sonar::Rng::new(seed);
    let start = SonarWorld::random_free_pose(&map, &cfg, 0.3, &mut rng).map_err(|e| NavError::Invalid(format!("{spec}: {e}")))?;
    Ok(SonarWorld::new(map, cfg, start, seed)?)
}

/// [`builtin_world`] with a given world configuration (e.g. the experiment's noisy sonars).
pub fn builtin_world_with(name: &str, cfg: WorldConfig, seed: u64) -> Result<SonarWorld, NavError> {
    let map = biomim_sim_sonar::builtin::by_name(name).ok_or_else(|| NavError::Invalid(format!("no built-in world `{name}`")))?;
    let mut rng = biomim_sim_sonar::Rng::new(seed);
    let start = SonarWorld::random_free_pose(&map, &cfg, 0.3, &mut rng)?;
    Ok(SonarWorld::new(map, cfg, start, seed)?)
}

/// The world's map as dashboards draw it.
pub fn world_map_view(world: &SonarWorld) -> WorldMapView {
    let m = world.map();
    WorldMapView {
        name: m.name.clone(),
        width: m.width() as u32,
        height: m.height() as u32,
        resolution_m: m.resolution_m(),
        radius_m: world.config().robot.radius_m,
        walls_rle: WorldMapView::encode_walls(m.walls()),
    }
}
