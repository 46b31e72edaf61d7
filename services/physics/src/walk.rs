//! The walking experiment (issue 3, paper section I): the CPG controller and the biped stepped in
//! lockstep, in-process, and the metrics of a trial.
//!
//! Fall rule: the trial ends as a fall when the pelvis is below half its starting height above the
//! ground under it, or the upper body leans more than 45° from vertical.
//! Strides: counted at right heel strikes (right foot contact going from none to any); stride
//! period and length are means over the strides after the first.
//! Mechanical cost of transport: Σ_joints ∫|τ·ω| dt / (m g d), d the distance walked (NOTES.md).

use biomim_cpg::controller::{CpgController, Feedback, Sensors};
use biomim_protocol::ga::{EvalSettings, Structure};
use biomim_protocol::physics::{FootSense, JointTargets, WalkerState};
use biomim_sim_biped::{Biped, BipedConfig, BipedState, Mode};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Gait phase in [0, 1) of the stride after `after_strides` right heel strikes.
    pub phase: f64,
    pub after_strides: u32,
    /// Impulse on the pelvis, N·s (x forward, z left).
    pub impulse: [f64; 3],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialConfig {
    pub duration_s: f64,
    /// The CPG runs alone this long first (its start-up transient), and its targets are blended
    /// in from the standing posture over `ramp_s`.
    pub warm_up_s: f64,
    pub ramp_s: f64,
    pub biped: BipedConfig,
    pub feedback: Feedback,
    pub push: Option<Push>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialMetrics {
    pub mode: Mode,
    pub feedback: bool,
    pub slope_deg: f64,
    pub duration_s: f64,
    pub fell: bool,
    /// Time until the fall, or the whole duration.
    pub time_s: f64,
    pub distance_m: f64,
    pub mean_speed_m_s: f64,
    pub strides: u32,
    pub stride_period_s: f64,
    pub stride_length_m: f64,
    pub cost_of_transport: f64,
    pub pushed: bool,
    /// The pelvis' heading at the trial's end (rad, [`heading`]; 0: still facing the walk's +X).
    /// The free biped has no hip rotation joint, so its walks turn only by its feet pivoting,
    /// and nothing steers them back (README, session 8's −1.25 % trace).
    #[serde(default)]
    pub heading_end_rad: f64,
    /// The largest sideways (Z) offset of the pelvis from its start, m.
    #[serde(default)]
    pub sideways_max_m: f64,
    /// How far the pelvis' heading swung over the trial: the range (max − min) of its heading,
    /// unwrapped tick to tick so that a turn past ±180° counts as the turn it is, rad. The
    /// default walker's flat walk weaves between −54° and +54° (README, session 10). It holds
    /// the walk's slow turns as well as its swing within a stride: the figure to compare with
    /// the gait data's pelvis is [`Self::pelvis_rotation_rad`].
    #[serde(default)]
    pub heading_range_rad: f64,
    /// The pelvis' rotation within a stride: the range (max − min) of its unwrapped heading from
    /// one right heel strike to the next, the mean over the strides after the first (as the
    /// stride period's), rad; NaN with fewer than two such strides. The gait data's pelvis
    /// rotation is this range over the gait cycle (Schwartz et al. 2008, `data/gait`: 8.9° at
    /// free speed, 12.8° fast), where [`Self::heading_range_rad`] also holds the walk's slow
    /// turns over the whole trial. Absent from a file (walk.json before session 23): NaN.
    #[serde(default = "unknown")]
    pub pelvis_rotation_rad: f64,
    /// Whether a foot went past the ground's side edge (`BipedConfig::ground_half_width_m`): a
    /// fall after it is the walk leaving the world, not the gait failing on it. The 40 m wide
    /// ground of every run so far ended 6 of the default walker's 21 trials so (session 9).
    #[serde(default)]
    pub off_ground: bool,
}

/// A metric a file written before it does not hold.
fn unknown() -> f64 {
    f64::NAN
}

#[derive(Debug, thiserror::Error)]
pub enum WalkError {
    #[error(transparent)]
    Biped(#[from] biomim_sim_biped::BipedError),
    #[error(transparent)]
    Network(#[from] biomim_cpg::biped::BipedError),
    #[error(transparent)]
    Controller(#[from] biomim_cpg::controller::ControllerError),
    #[error("trial: {0}")]
    Config(String),
}

/// The heading of a rotation (the pelvis', a foot's): in the protocol crate, beside the state
/// whose rotations it reads.
pub use biomim_protocol::physics::heading;

/// Sensors for the controller from the walker's state message, in the world frame (the walk
/// along +X), or with `heading_frame` in the pelvis' heading frame: every horizontal distance
/// and speed turned by −[`heading`], and pitch and roll taken from the pelvis' rotation with
/// its yaw removed. At heading 0 the two are the same.
pub fn sensors(s: &WalkerState, heading_frame: bool) -> Sensors {
    let psi = if heading_frame { heading(s.pelvis_rot) } else { 0.0 };
    let (sin, cos) = psi.sin_cos();
    // The heading frame's forward axis is (cos ψ, 0, −sin ψ), its left axis (sin ψ, 0, cos ψ).
    let fwd = |v: [f64; 3]| if heading_frame { v[0] * cos - v[2] * sin } else { v[0] };
    let left = |v: [f64; 3]| if heading_frame { v[0] * sin + v[2] * cos } else { v[2] };
    let q = if heading_frame {
        // conj(q_yaw) ⊗ q, q_yaw = (0, sin ψ/2, 0, cos ψ/2): the rotation with its yaw removed.
        let (sh, ch) = (psi / 2.0).sin_cos();
        let [x, y, z, w] = s.pelvis_rot;
        [ch * x - sh * z, ch * y - sh * w, ch * z + sh * x, ch * w + sh * y]
    } else {
        s.pelvis_rot
    };
    // Pitch of the pelvis about +Z; rotating about +Z tips the body backward (its up vector goes
    // toward −X), so forward lean is −pitch.
    let pitch_z = 2.0 * (q[3] * q[2] + q[0] * q[1]).atan2(1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]));
    let load = |k: usize| (s.feet[k].heel_force + s.feet[k].toe_force) / s.weight_n;
    let rel = |k: usize| [s.pelvis_pos[0] - s.ankles[k][0], 0.0, s.pelvis_pos[2] - s.ankles[k][2]];
    // Roll: the pelvis' left axis (local +Z) in the world; its downward tilt is the roll, left
    // side down positive (a rotation by φ about +X takes +Z to (0, −sin φ, cos φ)).
    let left_y = 2.0 * (q[1] * q[2] - q[3] * q[0]);
    let roll = (-left_y).clamp(-1.0, 1.0).asin();
    // Toward the right is −Z: the pelvis' offset toward each leg's side from the other's ankle.
    let lateral = [-left(rel(1)), left(rel(0))];
    let abduction = if s.abduction.len() == 2 { [s.abduction[0], s.abduction[1]] } else { [0.0; 2] };
    let rotation = if s.rotation.len() == 2 { [s.rotation[0], s.rotation[1]] } else { [0.0; 2] };
    let v = s.pelvis_vel;
    Sensors {
        load: [load(0), load(1)],
        trunk_pitch: -pitch_z,
        forward_speed: fwd(v),
        ahead: [fwd(rel(0)), fwd(rel(1))],
        hip_angles: [s.angles[0], s.angles[3]],
        roll,
        abduction,
        lateral,
        lateral_speed: [-left(v), left(v)],
        // The heading servo's, in the world frame whatever `heading_frame` (it steers there).
        heading: heading(s.pelvis_rot),
        sideways: s.pelvis_pos[2],
        rotation,
        ankles: s.ankles,
    }
}

/// The state message of a biped state (what the simulator puts on the bus).
pub fn state_message(run_id: &str, tick: u64, s: &BipedState, weight_n: f64) -> WalkerState {
    let f = |c: &biomim_sim_biped::FootContact| FootSense { heel: c.heel, toe: c.toe, heel_force: c.heel_force, toe_force: c.toe_force };
    WalkerState {
        run_id: run_id.to_string(),
        tick,
        time_s: s.time_s,
        angles: s.angles.to_vec(),
        velocities: s.velocities.to_vec(),
        torques: s.torques.to_vec(),
        feet: [f(&s.feet[0]), f(&s.feet[1])],
        pelvis_pos: s.pelvis_pos,
        pelvis_rot: s.pelvis_rot,
        pelvis_vel: s.pelvis_vel,
        trunk_tilt: s.trunk_tilt,
        ankles: s.ankles,
        pelvis_height_m: s.pelvis_height_m,
        weight_n,
        applied_targets: Vec::new(),
        abduction: if s.mode == Mode::Free { s.abduction.to_vec() } else { Vec::new() },
        rotation: s.rotation.map_or(Vec::new(), |r| r.to_vec()),
        bodies: s.bodies.iter().map(|b| biomim_protocol::physics::Body { name: b.name.clone(), pos: b.pos, rot: b.rot, half_size: b.half_size }).collect(),
    }
}

/// The posture the CPG's pattern starts in: the targets of its first tick after the warm-up
/// (no feed, full amplitude scaling as configured). A walk started in this posture, at walking
/// speed and without a ramp, starts inside its gait instead of from standing still.
pub fn pattern_posture(params: &[f64], structure: &Structure, settings: &EvalSettings, feedback: Feedback, warm_up_s: f64) -> Result<[f64; 9], WalkError> {
    // No phase reset either: its record of the free rhythm (taken at the warm-up's end) would
    // go unused, and its first tick, on no load, is no event.
    let quiet = Feedback { enabled: false, phase_reset: biomim_protocol::ga::PhaseReset::None, ..feedback };
    let mut ctl = CpgController::new(params, structure, settings, quiet)?;
    ctl.warm_up(warm_up_s.max(0.0));
    Ok(ctl.tick(&Sensors::default())?)
}

/// The controller side of the loop: the same code in-process and in the CPG controller service.
pub struct WalkController {
    pub ctl: CpgController,
    ramp_ticks: f64,
    /// The posture the walk starts in (the pattern's, [`pattern_posture`]); the ramp blends
    /// from it.
    start: [f64; 9],
}

impl WalkController {
    pub fn new(params: &[f64], structure: &Structure, settings: &EvalSettings, feedback: Feedback, warm_up_s: f64, ramp_s: f64) -> Result<Self, WalkError> {
        let mut ctl = CpgController::new(params, structure, settings, feedback)?;
        ctl.warm_up(warm_up_s.max(0.0));
        let start = pattern_posture(params, structure, settings, feedback, warm_up_s)?;
        Ok(Self { ctl, ramp_ticks: (ramp_s / settings.dt_s).max(0.0), start })
    }

    /// Targets for the state of tick `s.tick`: the CPG stepped once with the state's feedback,
    /// blended in from the start posture over the ramp.
    pub fn on_state(&mut self, s: &WalkerState) -> Result<JointTargets, WalkError> {
        let mut t = self.ctl.tick(&sensors(s, self.ctl.feedback.heading_frame))?;
        let blend = if self.ramp_ticks > 0.0 { (s.tick as f64 / self.ramp_ticks).min(1.0) } else { 1.0 };
        t.iter_mut().zip(&self.start).for_each(|(x, s0)| *x = s0 + blend * (*x - s0));
        // Ab/adduction ramps in from 0 (the start posture has none).
        let abduction = if s.abduction.is_empty() { Vec::new() } else { self.ctl.abduction().iter().map(|a| blend * a).collect() };
        // So does hip rotation, for a walker that has it.
        let rotation = if s.rotation.is_empty() { Vec::new() } else { self.ctl.rotation().iter().map(|a| blend * a).collect() };
        Ok(JointTargets { run_id: s.run_id.clone(), tick: s.tick, targets: t.to_vec(), neurons: self.ctl.outputs(), abduction, rotation })
    }
}

/// The simulator side of the loop: the biped, its metrics and the push schedule.
pub struct PhysicsSession {
    pub biped: Biped,
    pub monitor: TrialMonitor,
    pub config: TrialConfig,
    pub tick: u64,
    pub pushed: bool,
    state: BipedState,
    run_id: String,
}

impl PhysicsSession {
    pub fn new(config: &TrialConfig, run_id: &str) -> Result<Self, WalkError> {
        config.check()?;
        let biped = Biped::new(config.biped.clone())?;
        let state = biped.state();
        let monitor = TrialMonitor::new(&state, biped.total_mass(), config.biped.ground_half_width_m);
        Ok(Self { biped, monitor, config: config.clone(), tick: 0, pushed: false, state, run_id: run_id.into() })
    }

    /// The state message of the current tick.
    pub fn message(&self) -> WalkerState {
        let mut m = state_message(&self.run_id, self.tick, &self.state, self.monitor.weight_n());
        if self.tick > 0 {
            m.applied_targets = self.biped.targets().to_vec();
        }
        m
    }

    pub fn state(&self) -> &BipedState {
        &self.state
    }

    /// Ticks in the trial.
    pub fn ticks(&self) -> u64 {
        (self.config.duration_s / self.config.biped.tick_s()).round() as u64
    }

    /// Applies targets (held from the last tick when `None`), pushes if due, steps one control
    /// tick; returns true when the walker has fallen.
    pub fn step(&mut self, targets: Option<&JointTargets>) -> Result<bool, WalkError> {
        if let Some(t) = targets {
            self.biped.set_targets(&t.targets)?;
            match t.abduction.as_slice() {
                [] => {}
                [r, l] => self.biped.set_abduction_targets([*r, *l])?,
                more => return Err(WalkError::Config(format!("{} abduction targets (0 or 2)", more.len()))),
            }
            match t.rotation.as_slice() {
                [] => {}
                [r, l] => self.biped.set_rotation_targets([*r, *l])?,
                more => return Err(WalkError::Config(format!("{} rotation targets (0 or 2)", more.len()))),
            }
        }
        if let (Some(p), false) = (&self.config.push, self.pushed) {
            if let Some((stride, ph)) = self.monitor.phase(self.state.time_s) {
                if stride > p.after_strides && ph >= p.phase {
                    self.biped.push(p.impulse);
                    self.pushed = true;
                }
            }
        }
        self.biped.step();
        self.state = self.biped.state();
        self.tick += 1;
        Ok(self.monitor.update(&self.state, self.config.biped.tick_s()))
    }

    pub fn metrics(&self) -> TrialMetrics {
        self.monitor.metrics(&self.config, self.pushed)
    }
}

/// Tracks a trial's metrics tick by tick (shared by the in-process loop and the services).
pub struct TrialMonitor {
    start_height: f64,
    start_x: f64,
    weight_n: f64,
    pub fell: bool,
    pub work_j: f64,
    prev_right: bool,
    pub strikes: Vec<(f64, f64)>,
    pub time_s: f64,
    pub x: f64,
    start_z: f64,
    sideways_max_m: f64,
    /// The last state's pelvis heading ([`heading`], in (−π, π]), and the same unwrapped tick to
    /// tick, with its least and greatest values so far (rad).
    heading: f64,
    heading_unwrapped: f64,
    heading_min: f64,
    heading_max: f64,
    /// The unwrapped heading's least and greatest values since the last right heel strike, and
    /// the sum and count of the completed strides' ranges after the first stride (rad).
    stride_heading_min: f64,
    stride_heading_max: f64,
    stride_rotation_sum: f64,
    stride_rotations: u32,
    ground_half_width_m: f64,
    off_ground: bool,
}

impl TrialMonitor {
    pub fn new(s0: &BipedState, mass_kg: f64, ground_half_width_m: f64) -> Self {
        let h0 = heading(s0.pelvis_rot);
        Self {
            start_height: s0.pelvis_height_m,
            start_x: s0.pelvis_pos[0],
            weight_n: mass_kg * 9.81,
            fell: false,
            work_j: 0.0,
            prev_right: s0.feet[0].any(),
            strikes: Vec::new(),
            time_s: s0.time_s,
            x: s0.pelvis_pos[0],
            start_z: s0.pelvis_pos[2],
            sideways_max_m: 0.0,
            heading: h0,
            heading_unwrapped: h0,
            heading_min: h0,
            heading_max: h0,
            stride_heading_min: h0,
            stride_heading_max: h0,
            stride_rotation_sum: 0.0,
            stride_rotations: 0,
            ground_half_width_m,
            off_ground: false,
        }
    }

    /// Updates with a new state after `dt` seconds; returns true when the trial has fallen.
    pub fn update(&mut self, s: &BipedState, dt: f64) -> bool {
        for i in 0..9 {
            self.work_j += (s.torques[i] * s.velocities[i]).abs() * dt;
        }
        self.time_s = s.time_s;
        self.x = s.pelvis_pos[0];
        self.sideways_max_m = self.sideways_max_m.max((s.pelvis_pos[2] - self.start_z).abs());
        // The heading's change since the last tick, taken into [−π, π): a tick turns the pelvis
        // by far less than half a turn. This runs in step (vi)'s evaluations too, which do not
        // score it: about 41 ns a tick (heading, unwrap, range; a stand-alone loop of these lines,
        // session 11) against a tick of about 100 µs, 0.04 %.
        let h = heading(s.pelvis_rot);
        let turn = biomim_protocol::physics::wrap_angle(h - self.heading);
        self.heading = h;
        self.heading_unwrapped += turn;
        let hu = self.heading_unwrapped;
        self.heading_min = self.heading_min.min(hu);
        self.heading_max = self.heading_max.max(hu);
        self.stride_heading_min = self.stride_heading_min.min(hu);
        self.stride_heading_max = self.stride_heading_max.max(hu);
        let right = s.feet[0].any();
        if right && !self.prev_right {
            // A stride ends at this strike (its heading counted in both strides it joins); the
            // first one, from the first strike, is left out, as the stride period leaves it.
            if self.strikes.len() >= 2 {
                self.stride_rotation_sum += self.stride_heading_max - self.stride_heading_min;
                self.stride_rotations += 1;
            }
            self.stride_heading_min = hu;
            self.stride_heading_max = hu;
            self.strikes.push((s.time_s, s.pelvis_pos[0]));
        }
        self.prev_right = right;
        // A sole's side past the edge (the feet are 0.05 m half-wide, `FOOT_HALF_WIDTH_M`).
        if s.ankles.iter().any(|a| a[2].abs() + biomim_sim_biped::FOOT_HALF_WIDTH_M > self.ground_half_width_m) {
            self.off_ground = true;
        }
        if s.pelvis_height_m < 0.5 * self.start_height || s.trunk_tilt > 45f64.to_radians() {
            self.fell = true;
        }
        self.fell
    }

    pub fn metrics(&self, cfg: &TrialConfig, pushed: bool) -> TrialMetrics {
        let d = self.x - self.start_x;
        let t = self.time_s;
        let (mut period, mut length) = (f64::NAN, f64::NAN);
        if self.strikes.len() >= 3 {
            let s = &self.strikes[1..];
            let n = (s.len() - 1) as f64;
            period = (s[s.len() - 1].0 - s[0].0) / n;
            length = (s[s.len() - 1].1 - s[0].1) / n;
        }
        TrialMetrics {
            mode: cfg.biped.mode,
            feedback: cfg.feedback.enabled,
            slope_deg: cfg.biped.slope_deg,
            duration_s: cfg.duration_s,
            fell: self.fell,
            time_s: t,
            distance_m: d,
            mean_speed_m_s: if t > 0.0 { d / t } else { 0.0 },
            strides: self.strikes.len().saturating_sub(1) as u32,
            stride_period_s: period,
            stride_length_m: length,
            cost_of_transport: if d > 0.05 { self.work_j / (self.weight_n * d) } else { f64::NAN },
            pushed,
            heading_end_rad: self.heading,
            sideways_max_m: self.sideways_max_m,
            heading_range_rad: self.heading_max - self.heading_min,
            pelvis_rotation_rad: if self.stride_rotations > 0 { self.stride_rotation_sum / self.stride_rotations as f64 } else { f64::NAN },
            off_ground: self.off_ground,
        }
    }

    pub fn weight_n(&self) -> f64 {
        self.weight_n
    }

    /// Phase in the current stride (from the last two right heel strikes), if known.
    pub fn phase(&self, now: f64) -> Option<(u32, f64)> {
        let n = self.strikes.len();
        if n < 2 {
            return None;
        }
        let period = self.strikes[n - 1].0 - self.strikes[n - 2].0;
        if period <= 0.0 {
            return None;
        }
        Some(((n - 1) as u32, ((now - self.strikes[n - 1].0) / period).fract()))
    }
}

/// The longest trial, simulated s: an hour of walking is 60 times the experiment's trial, and
/// bounds what one message can ask of a simulator.
pub const MAX_TRIAL_S: f64 = 3600.0;

impl TrialConfig {
    pub fn check(&self) -> Result<(), WalkError> {
        if !(self.duration_s.is_finite() && self.duration_s > 0.0 && self.duration_s <= MAX_TRIAL_S) {
            return Err(WalkError::Config(format!("duration_s = {} must be in (0, {MAX_TRIAL_S}]", self.duration_s)));
        }
        if !(self.warm_up_s.is_finite() && self.ramp_s.is_finite() && self.warm_up_s >= 0.0 && self.ramp_s >= 0.0) {
            return Err(WalkError::Config("warm_up_s and ramp_s must be finite and >= 0".into()));
        }
        if let Some(p) = &self.push {
            if !(0.0..1.0).contains(&p.phase) || p.impulse.iter().any(|x| !x.is_finite()) {
                return Err(WalkError::Config(format!("push {p:?}: phase in [0, 1), finite impulse")));
            }
        }
        self.biped.check()?;
        Ok(())
    }
}

/// Runs one trial in-process, through the same state and target messages the services exchange;
/// `on_tick` sees every tick (for recordings).
pub fn run_trial(
    params: &[f64],
    structure: &Structure,
    settings: &EvalSettings,
    cfg: &TrialConfig,
    run_id: &str,
    mut on_tick: impl FnMut(&WalkerState, &JointTargets),
) -> Result<TrialMetrics, WalkError> {
    let tick = cfg.biped.tick_s();
    if (tick - settings.dt_s).abs() > 1e-9 {
        return Err(WalkError::Config(format!("the control tick {tick} s (dt_s × substeps) must equal the CPG step {} s", settings.dt_s)));
    }
    let mut phys = PhysicsSession::new(cfg, run_id)?;
    let mut ctl = WalkController::new(params, structure, settings, cfg.feedback, cfg.warm_up_s, cfg.ramp_s)?;
    for _ in 0..phys.ticks() {
        let state = phys.message();
        let targets = ctl.on_state(&state)?;
        on_tick(&state, &targets);
        if phys.step(Some(&targets))? {
            break;
        }
    }
    Ok(phys.metrics())
}

#[cfg(test)]
mod tests {
    use super::*;
    use biomim_protocol::physics::FootSense;

    /// The heading's range: a weave of ±40° gives 80°, and a turn on through ±180° counts as
    /// the turn it is (unwrapped), not as the jump from +179° to −179°.
    #[test]
    fn the_heading_range_unwraps_turns_past_half_a_turn() {
        let cfg = BipedConfig { mode: Mode::Free, ..BipedConfig::default() };
        let s0 = Biped::new(cfg).unwrap().state();
        let range = |headings_deg: &[f64]| {
            let mut m = TrialMonitor::new(&s0, 70.0, 20.0);
            let mut s = s0.clone();
            for &h in headings_deg {
                let half = (h / 2.0).to_radians();
                s.pelvis_rot = [0.0, half.sin(), 0.0, half.cos()];
                m.update(&s, 0.01);
            }
            let cfg = TrialConfig { duration_s: 1.0, warm_up_s: 0.0, ramp_s: 0.0, biped: BipedConfig::default(), feedback: Feedback::default(), push: None };
            m.metrics(&cfg, false).heading_range_rad.to_degrees()
        };
        assert!(heading(s0.pelvis_rot).abs() < 1e-9, "the walk starts facing +X");
        let weave: Vec<f64> = (0..=80).map(|k| 40.0 * (k as f64 * 0.2).sin()).collect();
        assert!((range(&weave) - 80.0).abs() < 0.5, "{}", range(&weave));
        // 0 → 170 → 190 (reads −170) → 200 (reads −160): 200° of turn.
        let turn: Vec<f64> = (0..=40).map(|k| k as f64 * 5.0).collect();
        assert!((range(&turn) - 200.0).abs() < 1e-6, "{}", range(&turn));
        assert_eq!(range(&[]), 0.0);
    }

    /// The pelvis' rotation within a stride: a weave of ±6° a stride gives 12° whatever the walk's
    /// slow turn (which the trial's heading range holds), the first stride (from the first
    /// strike) is left out, and fewer than two later strides give none (NaN).
    #[test]
    fn the_pelvis_rotation_is_the_heading_range_within_a_stride() {
        let cfg = BipedConfig { mode: Mode::Free, ..BipedConfig::default() };
        let mut s0 = Biped::new(cfg).unwrap().state();
        s0.feet = Default::default();
        // Ticks of 10 ms, strides of 1 s: the right foot down for the first 0.3 s of each, so
        // strikes at ticks 1, 100, 200, ...; a swing of ±20° in the first stride, ±6° after,
        // and `turn_deg_s` of slow turn throughout.
        let walk = |ticks: u32, turn_deg_s: f64| {
            let mut m = TrialMonitor::new(&s0, 70.0, 20.0);
            let mut s = s0.clone();
            for k in 1..=ticks {
                let t = k as f64 * 0.01;
                let swing = if k < 100 { 20.0 } else { 6.0 };
                let h = swing * (std::f64::consts::TAU * t).sin() + turn_deg_s * t;
                let half = (h / 2.0).to_radians();
                s.pelvis_rot = [0.0, half.sin(), 0.0, half.cos()];
                s.time_s = t;
                s.feet[0].heel = k % 100 < 30;
                m.update(&s, 0.01);
            }
            let cfg = TrialConfig { duration_s: 1.0, warm_up_s: 0.0, ramp_s: 0.0, biped: BipedConfig::default(), feedback: Feedback::default(), push: None };
            m.metrics(&cfg, false)
        };
        let weave = walk(2000, 0.0);
        assert_eq!(weave.strides, 20);
        let deg = weave.pelvis_rotation_rad.to_degrees();
        assert!((deg - 12.0).abs() < 0.05, "{deg}");
        assert!((weave.heading_range_rad.to_degrees() - 40.0).abs() < 0.05, "the first stride's swing is the trial's");
        // 3°/s over 20 s: 60° of turn in the trial's range; within a stride the weave's trough
        // comes half a stride after its crest, 1.5° further round, so the stride's range is
        // about 12 − 1.5 (10.536°, the extremes a little off the quarter strides).
        let turning = walk(2000, 3.0);
        let deg = turning.pelvis_rotation_rad.to_degrees();
        assert!((10.50..=10.56).contains(&deg), "{deg}");
        assert!(turning.heading_range_rad.to_degrees() > 60.0, "{turning:?}");
        // Strikes at ticks 1 and 100 and 200: the one stride after the first.
        assert!((walk(200, 0.0).pelvis_rotation_rad.to_degrees() - 12.0).abs() < 0.05);
        assert!(walk(199, 0.0).pelvis_rotation_rad.is_nan());
    }

    /// Heading and sideways offset are tracked, and a fall after a sole's side went past the
    /// ground's edge is marked off the ground; a fall inside the edges is not.
    #[test]
    fn a_fall_past_the_edge_is_marked_off_the_ground() {
        let cfg = BipedConfig { mode: Mode::Free, ..BipedConfig::default() };
        let s0 = Biped::new(cfg).unwrap().state();
        let walk = |past_edge: bool| {
            let mut m = TrialMonitor::new(&s0, 70.0, 20.0);
            let mut s = s0.clone();
            // Turned 30° about +Y, 19.9 m to the side: the pelvis inside the edge.
            let half = 15f64.to_radians();
            s.pelvis_rot = [0.0, half.sin(), 0.0, half.cos()];
            s.pelvis_pos[2] = s0.pelvis_pos[2] + 19.9;
            s.ankles[1][2] = if past_edge { 19.96 } else { 19.94 };
            assert!(!m.update(&s, 0.01));
            s.pelvis_height_m = 0.4 * s0.pelvis_height_m;
            assert!(m.update(&s, 0.01), "the pelvis below half its start height is a fall");
            let cfg = TrialConfig { duration_s: 1.0, warm_up_s: 0.0, ramp_s: 0.0, biped: BipedConfig::default(), feedback: Feedback::default(), push: None };
            m.metrics(&cfg, false)
        };
        let off = walk(true);
        assert!(off.fell && off.off_ground, "{off:?}");
        assert!((off.sideways_max_m - 19.9).abs() < 1e-9, "{off:?}");
        assert!((off.heading_end_rad - 30f64.to_radians()).abs() < 1e-9, "{off:?}");
        let inside = walk(false);
        assert!(inside.fell && !inside.off_ground, "{inside:?}");
    }

    /// A walker state with a tilted, rolled pelvis, moving, its ankles apart.
    fn state(rot: [f64; 4], turn: impl Fn([f64; 3]) -> [f64; 3]) -> WalkerState {
        WalkerState {
            run_id: "t".into(),
            tick: 0,
            time_s: 0.0,
            angles: vec![0.1; 9],
            velocities: vec![0.0; 9],
            torques: vec![0.0; 9],
            feet: [FootSense { heel: true, toe: true, heel_force: 300.0, toe_force: 100.0 }, FootSense::default()],
            pelvis_pos: turn([0.3, 0.95, 0.1]),
            pelvis_rot: rot,
            pelvis_vel: turn([1.1, 0.05, -0.2]),
            trunk_tilt: 0.0,
            ankles: [turn([0.1, 0.1, -0.12]), turn([0.55, 0.1, 0.15])],
            pelvis_height_m: 0.95,
            weight_n: 686.0,
            applied_targets: Vec::new(),
            abduction: vec![0.02, -0.03],
            rotation: Vec::new(),
            bodies: Vec::new(),
        }
    }

    /// q1 ⊗ q2, (x, y, z, w).
    fn mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
        [
            a[3] * b[0] + a[0] * b[3] + a[1] * b[2] - a[2] * b[1],
            a[3] * b[1] - a[0] * b[2] + a[1] * b[3] + a[2] * b[0],
            a[3] * b[2] + a[0] * b[1] - a[1] * b[0] + a[2] * b[3],
            a[3] * b[3] - a[0] * b[0] - a[1] * b[1] - a[2] * b[2],
        ]
    }

    /// The same walker turned by ψ about the vertical: in the heading frame its sensors are
    /// the unturned walker's; in the world frame they are not. Unturned, both frames agree.
    #[test]
    fn heading_frame_sensors_do_not_see_the_walkers_yaw() {
        // Pitch forward 0.2 rad (about −Z) and roll 0.1 rad (about +X).
        let (p, r) = (-0.1f64, 0.05f64);
        let pitch = [0.0, 0.0, p.sin(), p.cos()];
        let roll = [r.sin(), 0.0, 0.0, r.cos()];
        let rot = mul(pitch, roll);
        let straight = state(rot, |v| v);
        let a = sensors(&straight, true);
        assert_eq!(a, sensors(&straight, false), "at heading 0 the frames agree");
        assert!((heading(rot)).abs() < 1e-12);
        for psi in [0.3f64, -0.4, 1.2] {
            let yaw = [0.0, (psi / 2.0).sin(), 0.0, (psi / 2.0).cos()];
            let (sin, cos) = psi.sin_cos();
            // A rotation by ψ about +Y: (x, z) → (x cos ψ + z sin ψ, −x sin ψ + z cos ψ).
            let turned = state(mul(yaw, rot), |v| [v[0] * cos + v[2] * sin, v[1], -v[0] * sin + v[2] * cos]);
            assert!((heading(turned.pelvis_rot) - psi).abs() < 1e-12, "heading {} for ψ = {psi}", heading(turned.pelvis_rot));
            let b = sensors(&turned, true);
            let close = |x: f64, y: f64| (x - y).abs() < 1e-12;
            assert!(close(a.trunk_pitch, b.trunk_pitch) && close(a.roll, b.roll) && close(a.forward_speed, b.forward_speed), "ψ = {psi}: {a:?} against {b:?}");
            for k in 0..2 {
                assert!(close(a.ahead[k], b.ahead[k]) && close(a.lateral[k], b.lateral[k]) && close(a.lateral_speed[k], b.lateral_speed[k]), "ψ = {psi}: {a:?} against {b:?}");
            }
            let w = sensors(&turned, false);
            let seen: f64 = (0..2).map(|k| (w.ahead[k] - a.ahead[k]).abs() + (w.lateral[k] - a.lateral[k]).abs()).sum();
            assert!(seen > 0.05, "ψ = {psi}: the world frame sees the turn ({seen})");
        }
    }
}
