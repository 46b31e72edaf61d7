//! The sonar world: a disc robot on a pixel map, its six sonars, collisions, and the vehicle
//! dynamics of the pool experiment.
//!
//! Frame: the pose is in metres in the map frame, whose origin is the lower-left corner of pixel
//! (0, 0), x right, y up, heading θ counter-clockwise from +x. (A ROS map's `origin` is kept on
//! the [`PixelMap`] for reporting; it does not move the frame.)
//!
//! A step: the heading command (tx, ty), a target direction in the robot frame (tx forward, ty
//! left; the paper's "target direction expressed in the vector form of x-y coordinate", section
//! II.B), becomes commanded speeds by [`RobotSpec::command`]; the plant (kinematic unicycle, or
//! [`PoolDynamics`] with inertia and drag) moves the disc in sub-steps of at most a quarter pixel;
//! a sub-step that would make the disc overlap a wall pixel is not taken, the robot stops there
//! and the step counts as a collision. A wall is at least one pixel thick and the disc at least
//! one pixel in radius, so the disc can never pass through one (no tunnelling).

use crate::map::{MapError, PixelMap};
use crate::rng::Rng;
use crate::sonar::{axes_rad, OffsetTable, SonarSpec};

/// Why a world could not be built or stepped.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    #[error(transparent)]
    Map(#[from] MapError),
    #[error("invalid world configuration: {0}")]
    Config(String),
    #[error("start pose ({x:.3}, {y:.3}) m collides with a wall on map `{map}`")]
    StartInWall { map: String, x: f64, y: f64 },
    #[error("no collision-free start pose found on map `{map}` after {tries} tries")]
    NoFreePose { map: String, tries: usize },
    #[error("heading command [{0}, {1}] is not finite")]
    BadCommand(f64, f64),
}

/// A pose in the map frame.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    /// Heading, radians CCW from +x, kept in (−π, π].
    pub theta: f64,
}

/// The disc robot and its unicycle limits. None of these numbers is in the paper (it gives no
/// robot size or speed for the simulation); they are stated choices: a 0.4 m disc, 0.3 m/s
/// forward, 0.15 m/s in reverse, 1.5 rad/s (86°/s) turn rate.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RobotSpec {
    pub radius_m: f64,
    pub max_speed_m_s: f64,
    pub max_reverse_m_s: f64,
    pub max_turn_rad_s: f64,
    /// ω_cmd = turn_gain · (angle of the target direction), rad/s per rad.
    pub turn_gain: f64,
}

impl Default for RobotSpec {
    fn default() -> Self {
        RobotSpec { radius_m: 0.2, max_speed_m_s: 0.3, max_reverse_m_s: 0.15, max_turn_rad_s: 1.5, turn_gain: 3.0 }
    }
}

impl RobotSpec {
    /// Commanded (v, ω) for a target direction (tx, ty) in the robot frame: the robot turns
    /// towards the direction (ω = gain·φ, φ = atan2(ty, tx), saturated) and drives along its
    /// heading at v = v_max·|t|·cos φ (negative, i.e. reversing, when the target is behind),
    /// |t| capped at 1. A zero vector stops the robot.
    pub fn command(&self, heading: [f64; 2]) -> (f64, f64) {
        let [tx, ty] = heading;
        let m = (tx * tx + ty * ty).sqrt();
        if m < 1e-9 {
            return (0.0, 0.0);
        }
        let phi = ty.atan2(tx);
        let v = (self.max_speed_m_s * m.min(1.0) * phi.cos()).clamp(-self.max_reverse_m_s, self.max_speed_m_s);
        let w = (self.turn_gain * phi).clamp(-self.max_turn_rad_s, self.max_turn_rad_s);
        (v, w)
    }

    fn check(&self) -> Result<(), String> {
        let pos = [("radius_m", self.radius_m), ("max_speed_m_s", self.max_speed_m_s), ("max_turn_rad_s", self.max_turn_rad_s), ("turn_gain", self.turn_gain)];
        for (n, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("robot.{n} = {v} must be finite and > 0"));
            }
        }
        if !(self.max_reverse_m_s.is_finite() && self.max_reverse_m_s >= 0.0) {
            return Err(format!("robot.max_reverse_m_s = {} must be >= 0", self.max_reverse_m_s));
        }
        Ok(())
    }
}

/// Surge and yaw dynamics of an underwater vehicle for the pool experiment (Twin-Burger,
/// paper section II.D). The paper gives no model; this is the simplest one with inertia and
/// drag, with stated numbers of our own (not Twin-Burger's, which are not given):
///
///   m·v̇ = F − c_v·v·|v|,   I·ω̇ = N − c_ω·ω·|ω|,
///
/// where the thrust F and the yaw moment N come from a speed controller with drag feed-forward,
/// F = clamp(k_v·(v_cmd − v) + c_v·v_cmd·|v_cmd|, ±F_max), N likewise. The vehicle has no sway
/// (side slip is neglected).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PoolDynamics {
    /// Mass including added mass, kg.
    pub mass_kg: f64,
    /// Yaw inertia including added inertia, kg·m².
    pub inertia_kg_m2: f64,
    /// Quadratic surge drag, N·s²/m².
    pub drag_surge: f64,
    /// Quadratic yaw drag, N·m·s².
    pub drag_yaw: f64,
    pub max_thrust_n: f64,
    pub max_moment_nm: f64,
    /// Speed-controller gains, N/(m/s) and N·m/(rad/s).
    pub gain_surge: f64,
    pub gain_yaw: f64,
}

impl Default for PoolDynamics {
    fn default() -> Self {
        PoolDynamics { mass_kg: 60.0, inertia_kg_m2: 8.0, drag_surge: 40.0, drag_yaw: 5.0, max_thrust_n: 20.0, max_moment_nm: 8.0, gain_surge: 200.0, gain_yaw: 40.0 }
    }
}

impl PoolDynamics {
    fn check(&self) -> Result<(), String> {
        let all = [("mass_kg", self.mass_kg), ("inertia_kg_m2", self.inertia_kg_m2), ("max_thrust_n", self.max_thrust_n), ("max_moment_nm", self.max_moment_nm)];
        for (n, v) in all {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("pool.{n} = {v} must be finite and > 0"));
            }
        }
        let nonneg = [("drag_surge", self.drag_surge), ("drag_yaw", self.drag_yaw), ("gain_surge", self.gain_surge), ("gain_yaw", self.gain_yaw)];
        for (n, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("pool.{n} = {v} must be finite and >= 0"));
            }
        }
        Ok(())
    }

    /// Accelerations (m/s², rad/s²) at velocities (v, ω) for commands (v_cmd, ω_cmd).
    pub fn accel(&self, v: f64, w: f64, v_cmd: f64, w_cmd: f64) -> (f64, f64) {
        let f = (self.gain_surge * (v_cmd - v) + self.drag_surge * v_cmd * v_cmd.abs()).clamp(-self.max_thrust_n, self.max_thrust_n);
        let n = (self.gain_yaw * (w_cmd - w) + self.drag_yaw * w_cmd * w_cmd.abs()).clamp(-self.max_moment_nm, self.max_moment_nm);
        ((f - self.drag_surge * v * v.abs()) / self.mass_kg, (n - self.drag_yaw * w * w.abs()) / self.inertia_kg_m2)
    }
}

/// How commanded speeds become motion.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Plant {
    /// The unicycle follows the commanded (v, ω) at once (the paper's pixel simulator).
    Kinematic,
    /// Inertia and drag (the pool vehicle).
    Pool(PoolDynamics),
}

/// Everything about a world except its map.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorldConfig {
    pub robot: RobotSpec,
    pub sonar: SonarSpec,
    pub plant: Plant,
    /// Control period, seconds (one heading command per step).
    pub dt_s: f64,
}

impl Default for WorldConfig {
    fn default() -> Self {
        WorldConfig { robot: RobotSpec::default(), sonar: SonarSpec::default(), plant: Plant::Kinematic, dt_s: 0.1 }
    }
}

impl WorldConfig {
    /// The pool configuration: same robot and sonars, with [`PoolDynamics`].
    pub fn pool() -> WorldConfig {
        WorldConfig { plant: Plant::Pool(PoolDynamics::default()), ..WorldConfig::default() }
    }

    pub fn check(&self, map: &PixelMap) -> Result<(), WorldError> {
        self.robot.check().map_err(WorldError::Config)?;
        if let Plant::Pool(p) = &self.plant {
            p.check().map_err(WorldError::Config)?;
        }
        let s = &self.sonar;
        if !(s.max_range_m.is_finite() && s.max_range_m > 0.0) {
            return Err(WorldError::Config(format!("sonar.max_range_m = {} must be > 0", s.max_range_m)));
        }
        if !(s.cone_deg.is_finite() && s.cone_deg > 0.0 && s.cone_deg < 180.0) {
            return Err(WorldError::Config(format!("sonar.cone_deg = {} must be in (0, 180)", s.cone_deg)));
        }
        if !(s.noise_sd_m.is_finite() && s.noise_sd_m >= 0.0) {
            return Err(WorldError::Config(format!("sonar.noise_sd_m = {} must be >= 0", s.noise_sd_m)));
        }
        if s.angles_deg.iter().any(|a| !a.is_finite()) {
            return Err(WorldError::Config("sonar.angles_deg must be finite".into()));
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0 && self.dt_s <= 1.0) {
            return Err(WorldError::Config(format!("dt_s = {} must be in (0, 1]", self.dt_s)));
        }
        let r_px = self.robot.radius_m / map.resolution_m();
        if r_px < 1.0 {
            return Err(WorldError::Config(format!("robot radius {} m is {r_px:.2} pixels on map `{}`; at least 1 pixel is needed", self.robot.radius_m, map.name)));
        }
        if s.max_range_m / map.resolution_m() > 4000.0 {
            return Err(WorldError::Config("sonar range above 4000 pixels".into()));
        }
        Ok(())
    }
}

/// The six readings at one pose.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Reading {
    /// Paper's unit: pixels from the robot's centre to the first wall pixel.
    pub ranges_px: [f64; 6],
    pub ranges_m: [f64; 6],
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepOutcome {
    /// Steps done so far, this one included.
    pub tick: u64,
    pub pose: Pose,
    /// The readings at the new pose (input to the next command).
    pub reading: Reading,
    /// The disc would have overlapped a wall during this step and was stopped.
    pub collided: bool,
    /// Distance from the disc's edge to the nearest wall pixel, metres, capped at the sonar range.
    pub clearance_m: f64,
    /// Path length of this step, metres.
    pub moved_m: f64,
    /// Velocities at the end of the step.
    pub v_m_s: f64,
    pub omega_rad_s: f64,
}

/// A disc robot with six sonars on a pixel map.
#[derive(Debug, Clone)]
pub struct SonarWorld {
    map: PixelMap,
    cfg: WorldConfig,
    table: OffsetTable,
    axes: [f64; 6],
    pose: Pose,
    v: f64,
    omega: f64,
    rng: Rng,
    tick: u64,
    collisions: u64,
}

fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x > std::f64::consts::PI {
        x -= t;
    } else if x <= -std::f64::consts::PI {
        x += t;
    }
    x
}

impl SonarWorld {
    /// A world with the robot at `start`; `seed` drives the sonar noise.
    pub fn new(map: PixelMap, cfg: WorldConfig, start: Pose, seed: u64) -> Result<SonarWorld, WorldError> {
        cfg.check(&map)?;
        if !(start.x_m.is_finite() && start.y_m.is_finite() && start.theta.is_finite()) {
            return Err(WorldError::Config("start pose is not finite".into()));
        }
        let res = map.resolution_m();
        let table = OffsetTable::new((cfg.sonar.max_range_m / res).max(cfg.robot.radius_m / res + 2.0));
        let axes = axes_rad(&cfg.sonar);
        let world = SonarWorld {
            map,
            cfg,
            table,
            axes,
            pose: Pose { theta: wrap_angle(start.theta), ..start },
            v: 0.0,
            omega: 0.0,
            rng: Rng::stream(seed, 0x50_4E_41_52),
            tick: 0,
            collisions: 0,
        };
        if world.collides_at(start.x_m, start.y_m) {
            return Err(WorldError::StartInWall { map: world.map.name.clone(), x: start.x_m, y: start.y_m });
        }
        Ok(world)
    }

    /// A random collision-free pose with at least `margin_m` between the disc and any wall.
    pub fn random_free_pose(map: &PixelMap, cfg: &WorldConfig, margin_m: f64, rng: &mut Rng) -> Result<Pose, WorldError> {
        cfg.check(map)?;
        let res = map.resolution_m();
        let table = OffsetTable::new(cfg.robot.radius_m / res + margin_m.max(0.0) / res + 2.0);
        let need = (cfg.robot.radius_m + margin_m.max(0.0)) / res;
        let tries = 100_000;
        for _ in 0..tries {
            let x = rng.range(0.0, map.width() as f64);
            let y = rng.range(0.0, map.height() as f64);
            if map.is_wall(x.floor() as i64, y.floor() as i64) {
                continue;
            }
            if table.clearance_px(map, x, y, need + 1.0) >= need {
                let theta = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
                return Ok(Pose { x_m: x * res, y_m: y * res, theta });
            }
        }
        Err(WorldError::NoFreePose { map: map.name.clone(), tries })
    }

    pub fn map(&self) -> &PixelMap {
        &self.map
    }
    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }
    pub fn pose(&self) -> Pose {
        self.pose
    }
    pub fn tick(&self) -> u64 {
        self.tick
    }
    /// Steps in which the robot hit a wall.
    pub fn collisions(&self) -> u64 {
        self.collisions
    }

    fn radius_px(&self) -> f64 {
        self.cfg.robot.radius_m / self.map.resolution_m()
    }

    /// Does the disc centred at (x, y) metres overlap a wall pixel?
    pub fn collides_at(&self, x_m: f64, y_m: f64) -> bool {
        let res = self.map.resolution_m();
        let r = self.radius_px();
        self.table.clearance_px(&self.map, x_m / res, y_m / res, r + 1.0) < r
    }

    /// Distance from the disc's edge to the nearest wall, metres (capped at the sonar range).
    pub fn clearance_m(&self) -> f64 {
        self.clearance_at_m(self.pose.x_m, self.pose.y_m)
    }

    /// The same at any position.
    pub fn clearance_at_m(&self, x_m: f64, y_m: f64) -> f64 {
        let res = self.map.resolution_m();
        let cap = self.cfg.sonar.max_range_m / res;
        let c = self.table.clearance_px(&self.map, x_m / res, y_m / res, cap);
        (c - self.radius_px()).max(0.0) * res
    }

    /// Moves the robot to `pose` at rest (velocities zero); an error if the disc would overlap
    /// a wall there.
    pub fn teleport(&mut self, pose: Pose) -> Result<(), WorldError> {
        if !(pose.x_m.is_finite() && pose.y_m.is_finite() && pose.theta.is_finite()) {
            return Err(WorldError::Config("pose is not finite".into()));
        }
        if self.collides_at(pose.x_m, pose.y_m) {
            return Err(WorldError::StartInWall { map: self.map.name.clone(), x: pose.x_m, y: pose.y_m });
        }
        self.pose = Pose { theta: wrap_angle(pose.theta), ..pose };
        self.v = 0.0;
        self.omega = 0.0;
        Ok(())
    }

    /// Exact (noise-free) cone readings at an arbitrary pose.
    pub fn reading_at(&self, pose: Pose) -> Reading {
        let res = self.map.resolution_m();
        let s = &self.cfg.sonar;
        let ranges_px = self.table.cone_readings(&self.map, pose.x_m / res, pose.y_m / res, pose.theta, &self.axes, (s.cone_deg / 2.0).to_radians(), s.max_range_m / res);
        let mut ranges_m = [0.0; 6];
        for k in 0..6 {
            ranges_m[k] = ranges_px[k] * res;
        }
        Reading { ranges_px, ranges_m }
    }

    /// The readings at the current pose, with the configured noise (clamped to [0, range]).
    pub fn reading(&mut self) -> Reading {
        let mut r = self.reading_at(self.pose);
        let sd = self.cfg.sonar.noise_sd_m;
        if sd > 0.0 {
            let res = self.map.resolution_m();
            let max = self.cfg.sonar.max_range_m;
            for k in 0..6 {
                let m = (r.ranges_m[k] + sd * self.rng.normal()).clamp(0.0, max);
                r.ranges_m[k] = m;
                r.ranges_px[k] = m / res;
            }
        }
        r
    }

    /// One control period with a heading command (tx, ty) in the robot frame.
    pub fn step(&mut self, heading: [f64; 2]) -> Result<StepOutcome, WorldError> {
        if !(heading[0].is_finite() && heading[1].is_finite()) {
            return Err(WorldError::BadCommand(heading[0], heading[1]));
        }
        let (v_cmd, w_cmd) = self.cfg.robot.command(heading);
        let dt = self.cfg.dt_s;
        let res = self.map.resolution_m();
        // Bound on speed during the step, to choose sub-steps of at most 0.25 px and 0.05 rad.
        let (v_bound, w_bound) = match &self.cfg.plant {
            Plant::Kinematic => (v_cmd.abs(), w_cmd.abs()),
            Plant::Pool(p) => (self.v.abs().max(v_cmd.abs()) + p.max_thrust_n / p.mass_kg * dt, self.omega.abs().max(w_cmd.abs()) + p.max_moment_nm / p.inertia_kg_m2 * dt),
        };
        let n_sub = ((v_bound * dt / res / 0.25).ceil().max((w_bound * dt / 0.05).ceil()).max(1.0)) as usize;
        let h = dt / n_sub as f64;
        let mut collided = false;
        let mut moved = 0.0;
        let (mut x, mut y, mut th) = (self.pose.x_m, self.pose.y_m, self.pose.theta);
        for _ in 0..n_sub {
            match &self.cfg.plant {
                Plant::Kinematic => {
                    self.v = v_cmd;
                    self.omega = w_cmd;
                }
                Plant::Pool(p) => {
                    // Semi-implicit Euler.
                    let (a, b) = p.accel(self.v, self.omega, v_cmd, w_cmd);
                    self.v += a * h;
                    self.omega += b * h;
                }
            }
            th = wrap_angle(th + self.omega * h);
            if collided {
                // Blocked for the rest of this step: turning in place is still possible (a disc
                // that turns covers no new area).
                continue;
            }
            let nx = x + self.v * th.cos() * h;
            let ny = y + self.v * th.sin() * h;
            if self.collides_at(nx, ny) {
                collided = true;
                self.v = 0.0;
            } else {
                moved += ((nx - x).powi(2) + (ny - y).powi(2)).sqrt();
                x = nx;
                y = ny;
            }
        }
        self.pose = Pose { x_m: x, y_m: y, theta: th };
        self.tick += 1;
        if collided {
            self.collisions += 1;
        }
        let reading = self.reading();
        Ok(StepOutcome { tick: self.tick, pose: self.pose, reading, collided, clearance_m: self.clearance_m(), moved_m: moved, v_m_s: self.v, omega_rad_s: self.omega })
    }
}
