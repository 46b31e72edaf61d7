//! The 3-D biped in rapier3d 0.36 (no zenoh): the plant the CPG walks (paper section I).
//!
//! # Body (de Leva 1996 mass fractions, Drillis & Contini segment lengths; NOTES.md)
//! For height H and mass M (defaults 1.75 m, 70 kg):
//!
//! | body | mass | size | source |
//! |---|---|---|---|
//! | pelvis | 0.1117 M (− 2 kg of hip links in free mode) | box 0.191 H wide, 0.10 m tall | de Leva lower trunk; hip width |
//! | upper body (trunk, head, arms) | 0.4911 M − 2·3 kg | box 0.30 × 0.50 × 0.20 m | de Leva trunk − lower trunk + head + arms |
//! | waist links (2) | 3 kg each (from the upper body) | small boxes | between the three waist hinges; lighter links make the iterative joint solver wobble; welded to the upper body in sagittal mode |
//! | hip links (2, free mode) | 1 kg each (from the pelvis) | small boxes | between each hip's ab/adduction and flexion hinges |
//! | hip yaw links (2, free mode with `hip_rotation` only) | 0.5 kg each (from the pelvis) | small boxes | between the pelvis and each hip's ab/adduction hinge |
//! | thigh | 0.1416 M | capsule, length 0.245 H | de Leva; Drillis & Contini |
//! | shank | 0.0433 M | capsule, length 0.246 H | |
//! | foot | 0.0137 M | heel and toe boxes, length 0.152 H, ankle 0.039 H above the sole | |
//!
//! Other inertias follow from the shapes at uniform density (rapier's mass properties of the collider
//! with the stated mass). The four links' inertia is set instead: 0.05 kg·m² each
//! ([`LINK_INERTIA_KG_M2`]); their boxes' own, 0.0006–0.0018 kg·m², let the free biped fold at the
//! hips and waist standing still on impulse joints.
//!
//! In sagittal mode the two waist links are welded to the upper body (the hinges between them are
//! locked there): their mass stays at the waist, as one mass-only collider of the upper body. In
//! free mode each hip has a link (1 kg, from the pelvis' mass) between its ab/adduction and
//! flexion hinges.
//!
//! # Joints
//! Revolute joints, either rapier's multibody joints (reduced coordinates: one coordinate per
//! hinge, exact, like MuJoCo's; the default) or its impulse joints (constraints between bodies of
//! 6 coordinates each, solved iteratively; they give a little under load), with
//! `MotorModel::ForceBased` position motors, so that the gains are
//! physical (N·m/rad, N·m·s/rad) and the torque is capped: τ = clamp(k(θ* − θ) − c θ̇, ±τ_max).
//! Standing still on zero targets for 10 s (`examples/standing.rs`): multibody joints stand on
//! one solver iteration per step; impulse joints need 8 iterations, or 1 iteration of 8
//! Gauss–Seidel sweeps (on rapier's default 4 × 1 the sagittal biped topples within 10 s).
//! Axes (Y up, X forward, Z to the left): hips, knees, ankles and waist tilt about Z, waist
//! obliquity about X, waist rotation about Y. Signs: hip flexion, ankle dorsiflexion and waist
//! tilt are +Z; knee flexion is −Z (the shank swings back). Limits from human ranges (see
//! [`JointSpec::paper_defaults`]).
//!
//! Body parts collide with the ground only, not with each other (legs can pass through each
//! other: a simplification, stated).
//!
//! # Sensors
//! Each foot has a heel and a toe collider; each reports a contact flag and the normal force from
//! the narrow phase (`total_impulse / dt`, contact recycling off in the solver's sense: we read the
//! pair after every step).
//!
//! # Modes
//! `Mode::Free`: the free 3-D biped, with hip ab/adduction (outward positive; not a joint of the
//! CPG network: the controller's coronal balance drives it), and, opt-in
//! ([`BipedConfig::hip_rotation`]), hip rotation (external positive; the controller's heading
//! servo drives it). `Mode::Sagittal`: the pelvis is held
//! to the sagittal plane (lateral translation and roll and yaw locked, like a boom: body locks
//! with impulse joints, a planar joint to a fixed body with multibody joints), the non-sagittal
//! waist hinges are welded and the hips have no ab/adduction; every report says which mode ran.

use rapier3d::prelude::*;
use serde::{Deserialize, Serialize};

/// Joints the CPG drives, in the bus's (and the CPG network's) order.
pub use biomim_protocol::physics::JOINTS;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Free,
    Sagittal,
}

pub use biomim_protocol::physics::Joints;

/// One joint's motor and limits.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointSpec {
    /// Stiffness k, N·m/rad.
    pub k: f64,
    /// Damping c, N·m·s/rad.
    pub c: f64,
    /// Torque limit, N·m.
    pub tau_max: f64,
    /// Angle limits in rad, in the joint's own sign convention (flexion positive).
    pub min: f64,
    pub max: f64,
}

impl JointSpec {
    /// Gains sized for a 70 kg body: the two ankles together must out-stiffen the toppling
    /// gravity moment m·g·h ≈ 70 · 9.81 · 1.0 ≈ 690 N·m/rad of quiet standing (2 × 1000 here);
    /// torque caps above the peaks of walking (about 1.5–2 N·m/kg at the ankle, 1–1.5 at hip and
    /// knee: Winter 2009); waist damping 200 N·m·s/rad damps the upper body. More ankle damping
    /// would damp the standing sway (damping ratio ≈ 0.16 here) but makes the light foot
    /// (0.96 kg) chatter on the ground. Human ranges of motion (degrees: hip −30..120, knee 0..140, ankle
    /// −50..30, waist ±30/±20/±30).
    pub fn paper_defaults() -> [JointSpec; 9] {
        let d = |k, c, t, lo: f64, hi: f64| JointSpec { k, c, tau_max: t, min: lo.to_radians(), max: hi.to_radians() };
        [
            d(800.0, 40.0, 200.0, -30.0, 120.0),
            d(800.0, 40.0, 200.0, 0.0, 140.0),
            d(1000.0, 50.0, 250.0, -50.0, 30.0),
            d(800.0, 40.0, 200.0, -30.0, 120.0),
            d(800.0, 40.0, 200.0, 0.0, 140.0),
            d(1000.0, 50.0, 250.0, -50.0, 30.0),
            d(1200.0, 200.0, 300.0, -30.0, 30.0),
            d(1200.0, 200.0, 300.0, -20.0, 20.0),
            d(1200.0, 200.0, 300.0, -30.0, 30.0),
        ]
    }

    /// Hip ab/adduction (free mode): the hip flexion's motor (k 800, c 40, τ_max 200); human
    /// range 30° adduction to 45° abduction.
    pub fn abduction_default() -> JointSpec {
        JointSpec { k: 800.0, c: 40.0, tau_max: 200.0, min: (-30.0f64).to_radians(), max: 45.0f64.to_radians() }
    }

    /// Hip rotation (free mode, [`BipedConfig::hip_rotation`]): k 3000 N·m/rad, c 150
    /// N·m·s/rad, τ_max 300 N·m; range ±40° internal/external rotation (adult hip rotation is
    /// about 35–45° each way in the usual goniometry tables (check); the walk uses a few
    /// degrees). Why stiffer than the other hip hinges (800, 40, 200): the default walker, tuned
    /// without the joint, walks 60 s without it; with it on zero targets it fell at 8.2 s on the
    /// flexion's motor and walked 40.3 s on this one (`biomim walk RUN --heading-servo 0,0,0
    /// --trace t.csv`, session 12): a soft yaw hinge lets the body spin on the stance leg.
    pub fn rotation_default() -> JointSpec {
        JointSpec { k: 3000.0, c: 150.0, tau_max: 300.0, min: (-40.0f64).to_radians(), max: 40.0f64.to_radians() }
    }
}

/// Everything that defines a biped and its world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BipedConfig {
    pub height_m: f64,
    pub mass_kg: f64,
    pub mode: Mode,
    pub joints: [JointSpec; 9],
    /// Ground slope in degrees, positive uphill in the walking direction (+X).
    pub slope_deg: f64,
    /// Where the slope begins, m ahead of the start (flat ground before it; 0: the walk starts
    /// on the slope). Walking onto a slope tests the gait's adaptation rather than its start.
    #[serde(default = "default_slope_start")]
    pub slope_start_m: f64,
    pub friction: f64,
    /// Physics step and substeps per control tick.
    pub dt_s: f64,
    pub substeps: u32,
    /// Impulse or multibody joints. Absent from a file: impulse joints and 4 iterations, the model
    /// of the files written before these options ([`Default`] is multibody and 1).
    #[serde(default)]
    pub joint_kind: Joints,
    /// rapier's solver iterations per physics step (its substeps; rapier's default is 4).
    #[serde(default = "biomim_protocol::ga::four_iterations")]
    pub solver_iterations: u32,
    /// rapier's projected Gauss–Seidel sweeps within each solver iteration (its
    /// `num_internal_pgs_iterations`, default 1). A sweep re-solves the constraints without
    /// rebuilding them, so it costs less than an iteration: impulse joints stand still on 1
    /// iteration × 8 sweeps (the experiment's, 51–63k steps/s) and on 2 × 4 (39–51k), where
    /// rapier's default 4 × 1 topples and 8 × 1 stands at 11–22k (examples/standing.rs).
    #[serde(default = "biomim_protocol::ga::one_iteration")]
    pub pgs_iterations: u32,
    /// rapier's `friction_in_bias_pass`: friction (the feet's sliding and twisting) is solved in
    /// every Gauss–Seidel sweep of the biased pass as well as in the stabilization pass, rather
    /// than in the stabilization pass alone (rapier's default, false: one sweep a step,
    /// whatever `pgs_iterations` says). Absent: false, the model of every run before the option.
    /// On 1 × 8 with false the default walker's stance feet twisted (median 0.46 rad a stance,
    /// session 12) and its heading swung over 100–253° in 60 s; with true the same genome walked
    /// 60 s from 21 of 21 starts, its heading swinging over 54–60° (README, "Friction in every
    /// sweep").
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub friction_in_bias_pass: bool,
    /// rapier's stabilization (unbiased, "relax") sweeps per solver iteration
    /// (`num_internal_stabilization_iterations`; its default and absent from a file: 1). 0: no
    /// such pass, and rapier then solves friction in the biased sweeps.
    #[serde(default = "biomim_protocol::ga::one_iteration", skip_serializing_if = "biomim_protocol::ga::is_one")]
    pub stabilization_iterations: u32,
    /// Initial joint angles (rad, joint convention) and forward speed (m/s).
    pub initial_angles: [f64; 9],
    pub initial_speed: f64,
    /// Hip ab/adduction (free mode only; outward positive), not driven by the CPG network but by
    /// the controller's coronal balance. Sagittal mode has no such joint.
    #[serde(default = "JointSpec::abduction_default")]
    pub hip_abduction: JointSpec,
    /// Hip rotation (free mode only; about the pelvis' vertical, external positive): a yaw hinge
    /// from the pelvis to a light link (0.5 kg, from the pelvis) ahead of the ab/adduction hinge,
    /// the order of most humanoid robots' hips (yaw, roll, pitch). None (the default, and every
    /// run before this option): no such joint, the stance foot's yaw is the pelvis' and nothing
    /// but the feet's slipping turns the walker. Not driven by the CPG network: the
    /// controller's heading servo does ([`Biped::set_rotation_targets`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hip_rotation: Option<JointSpec>,
    /// Principal inertia (kg·m²) of each light link of the free biped (the two waist links, the
    /// two hip links), about their centres. 0: their small boxes' own (0.0018 and 0.0006 kg·m²;
    /// what a file without this field had). On impulse joints those tiny inertias between heavy
    /// segments let the free biped fold over its hips and waist standing still on every solver
    /// setting tried; with 0.05 it stands on 1 iteration × 8 sweeps (`examples/standing.rs
    /// free`). Sagittal mode has no such links (its waist links are welded to the upper body).
    #[serde(default)]
    pub link_inertia_kg_m2: f64,
    /// Uneven terrain: boxes of this height (m) scattered every `bump_spacing_m` ahead (0: flat).
    pub bump_height_m: f64,
    pub bump_spacing_m: f64,
    /// Half the ground's width across the walk (Z), m: a walk that drifts this far sideways
    /// walks off its edge and falls (the walking report names such trials). 20, a 40 m wide
    /// world, is what every run so far had (step (vi) and the experiment), hence the default
    /// (the experiment's config: `walk.ground_half_width_m`).
    /// The width is not neutral inside the edges either: the feet's contacts with a wider box
    /// differ in the last bits, and the walks, chaotic, part from the narrow world's within
    /// seconds (`biomim walk RUN --ground-half-width 200`, README).
    #[serde(default = "biomim_protocol::ga::forty_metre_ground")]
    pub ground_half_width_m: f64,
}

impl Default for BipedConfig {
    fn default() -> Self {
        Self {
            height_m: 1.75,
            mass_kg: 70.0,
            mode: Mode::Sagittal,
            joints: JointSpec::paper_defaults(),
            slope_deg: 0.0,
            slope_start_m: default_slope_start(),
            friction: 0.9,
            dt_s: 0.0025,
            substeps: 4,
            // Multibody joints on one solver iteration: the biped stands still on them in both
            // modes, where impulse joints need 8 iterations or 8 sweeps and stand in sagittal
            // mode only (examples/standing.rs). The experiment picks its own (`walk.joints`).
            joint_kind: Joints::Multibody,
            solver_iterations: 1,
            pgs_iterations: 1,
            friction_in_bias_pass: false,
            stabilization_iterations: 1,
            initial_angles: [0.0; 9],
            initial_speed: 0.0,
            hip_abduction: JointSpec::abduction_default(),
            hip_rotation: None,
            link_inertia_kg_m2: LINK_INERTIA_KG_M2,
            bump_height_m: 0.0,
            bump_spacing_m: 0.5,
            ground_half_width_m: biomim_protocol::ga::forty_metre_ground(),
        }
    }
}

/// Where rapier 0.36 solves friction: in every Gauss–Seidel sweep when `friction_in_bias_pass`
/// is set or there is no stabilization pass to keep it for (`staged_island_solver/solve.rs`:
/// `wo_bias || friction_in_bias_pass || num_internal_stabilization_iterations == 0`), else in
/// the stabilization sweeps only.
pub fn friction_in_every_sweep(friction_in_bias_pass: bool, stabilization_iterations: u32) -> bool {
    friction_in_bias_pass || stabilization_iterations == 0
}

/// How walk.md and the benchmarks name where friction is solved.
pub fn friction_solved(friction_in_bias_pass: bool, stabilization_iterations: u32) -> &'static str {
    if friction_in_every_sweep(friction_in_bias_pass, stabilization_iterations) {
        "in every sweep"
    } else {
        "in the stabilization sweep only"
    }
}

/// Half the width of each foot's sole boxes (heel and toe), m.
pub const FOOT_HALF_WIDTH_M: f64 = 0.05;

/// The free biped's light links' inertia ([`BipedConfig::link_inertia_kg_m2`]): a radius of
/// gyration of 0.22 m for the 1 kg hip links, 0.13 m for the 3 kg waist links. It adds about 2 %
/// to the leg's ab/adduction inertia about the hip (≈ 2.7 kg·m² from the segment table: thigh
/// 0.61, shank 1.30, foot 0.81) and, two waist links' worth, to the upper body's pitch inertia
/// about the hips (≈ 4.2 kg·m²: 28.4 kg with its centre 0.35 m above them, 0.69 of its own).
pub const LINK_INERTIA_KG_M2: f64 = 0.05;

fn default_slope_start() -> f64 {
    2.0
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum BipedError {
    #[error("biped config: {0}")]
    Config(String),
    #[error("joint target {index} ({name}) = {value} is not finite")]
    Target { index: usize, name: &'static str, value: f64 },
    #[error("{0} joint targets, the biped has 9")]
    TargetCount(usize),
}

impl BipedConfig {
    pub fn check(&self) -> Result<(), BipedError> {
        let bad = |m: String| Err(BipedError::Config(m));
        if !(0.5..=2.5).contains(&self.height_m) {
            return bad(format!("height_m = {} must be in [0.5, 2.5]", self.height_m));
        }
        if !(10.0..=200.0).contains(&self.mass_kg) {
            return bad(format!("mass_kg = {} must be in [10, 200]", self.mass_kg));
        }
        // The protocol's check, which a config's `walk.slopes_deg` and `--slopes` meet when read.
        if let Err(e) = biomim_protocol::ga::check_slope_deg("slope_deg", self.slope_deg) {
            return bad(e);
        }
        if !(self.slope_start_m.is_finite() && (0.0..=100.0).contains(&self.slope_start_m)) {
            return bad(format!("slope_start_m = {} must be in [0, 100]", self.slope_start_m));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0 && self.friction <= 5.0) {
            return bad(format!("friction = {} must be in [0, 5]", self.friction));
        }
        if !(self.dt_s.is_finite() && self.dt_s > 1e-5 && self.dt_s <= 0.02) {
            return bad(format!("dt_s = {} must be in (1e-5, 0.02]", self.dt_s));
        }
        biomim_protocol::ga::check_ground_half_width("ground_half_width_m", self.ground_half_width_m).map_err(BipedError::Config)?;
        if self.substeps == 0 || self.substeps > 100 {
            return bad(format!("substeps = {} must be in 1..=100", self.substeps));
        }
        if self.solver_iterations == 0 || self.solver_iterations > 50 {
            return bad(format!("solver_iterations = {} must be in 1..=50", self.solver_iterations));
        }
        if self.pgs_iterations == 0 || self.pgs_iterations > 50 {
            return bad(format!("pgs_iterations = {} must be in 1..=50", self.pgs_iterations));
        }
        biomim_protocol::ga::check_stabilization_iterations("stabilization_iterations", self.stabilization_iterations).map_err(BipedError::Config)?;
        if self.hip_rotation.is_some() && self.mode != Mode::Free {
            return bad("hip_rotation needs mode = free (the sagittal biped's pelvis cannot yaw)".into());
        }
        for (i, j) in self.joints.iter().chain([&self.hip_abduction]).chain(self.hip_rotation.as_ref()).enumerate() {
            let name = JOINTS.get(i).copied().unwrap_or(if i == 9 { "hip_abduction" } else { "hip_rotation" });
            let ok = [j.k, j.c, j.tau_max, j.min, j.max].iter().all(|x| x.is_finite()) && j.k >= 0.0 && j.c >= 0.0 && j.tau_max > 0.0 && j.min <= j.max;
            if !ok {
                return bad(format!("joints[{i}] ({name}) = {j:?}: need finite k, c ≥ 0, tau_max > 0, min ≤ max"));
            }
        }
        if self.initial_angles.iter().any(|a| !a.is_finite()) || !self.initial_speed.is_finite() {
            return bad("initial_angles and initial_speed must be finite".into());
        }
        if !(self.link_inertia_kg_m2.is_finite() && (0.0..=1.0).contains(&self.link_inertia_kg_m2)) {
            return bad(format!("link_inertia_kg_m2 = {} must be in [0, 1] (0: the links' boxes' own)", self.link_inertia_kg_m2));
        }
        if !(self.bump_height_m.is_finite() && (0.0..=0.1).contains(&self.bump_height_m)) {
            return bad(format!("bump_height_m = {} must be in [0, 0.1]", self.bump_height_m));
        }
        if !(self.bump_spacing_m.is_finite() && self.bump_spacing_m >= 0.1) {
            return bad(format!("bump_spacing_m = {} must be ≥ 0.1", self.bump_spacing_m));
        }
        Ok(())
    }

    /// Height of the ground at `x` (flat up to `slope_start_m`, then the slope).
    pub fn ground_height(&self, x: f64) -> f64 {
        if self.slope_deg == 0.0 || x <= self.slope_start_m {
            0.0
        } else {
            (x - self.slope_start_m) * self.slope_deg.to_radians().tan()
        }
    }

    /// Control tick: `dt_s · substeps`.
    pub fn tick_s(&self) -> f64 {
        self.dt_s * self.substeps as f64
    }
}

/// Contact sensing of one foot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct FootContact {
    pub heel: bool,
    pub toe: bool,
    /// Normal forces, N.
    pub heel_force: f64,
    pub toe_force: f64,
}

impl FootContact {
    pub fn any(&self) -> bool {
        self.heel || self.toe
    }
    pub fn force(&self) -> f64 {
        self.heel_force + self.toe_force
    }
}

/// What the simulator reports every control tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BipedState {
    pub mode: Mode,
    pub time_s: f64,
    /// Joint angles and velocities in the joints' convention (rad, rad/s).
    pub angles: [f64; 9],
    pub velocities: [f64; 9],
    /// Torques the motors applied in the last substep (computed from the motor law).
    pub torques: [f64; 9],
    /// Right and left hip ab/adduction angle (rad, outward positive; free mode; 0 in sagittal).
    pub abduction: [f64; 2],
    /// Right and left hip rotation angle (rad, external positive), when the biped has the joint
    /// ([`BipedConfig::hip_rotation`]); None without it.
    pub rotation: Option<[f64; 2]>,
    pub feet: [FootContact; 2],
    /// Pelvis position (m), orientation (quaternion x, y, z, w), linear velocity (m/s).
    pub pelvis_pos: [f64; 3],
    pub pelvis_rot: [f64; 4],
    pub pelvis_vel: [f64; 3],
    /// Trunk (upper body) tilt from vertical, rad.
    pub trunk_tilt: f64,
    /// Right and left ankle positions (the foot bodies' origins), m.
    pub ankles: [[f64; 3]; 2],
    /// Pelvis height above the ground under it, m.
    pub pelvis_height_m: f64,
    /// Every body's pose, for drawing: name, position, rotation (x, y, z, w), half extents.
    pub bodies: Vec<BodyPose>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BodyPose {
    pub name: String,
    pub pos: [f32; 3],
    pub rot: [f32; 4],
    pub half_size: [f32; 3],
}

#[derive(Clone, Copy)]
enum JointHandle {
    Impulse(ImpulseJointHandle),
    Multibody(MultibodyJointHandle),
    /// A hinge this mode locks, built as a weld (the sagittal waist's obliquity and rotation):
    /// it reads 0.
    Welded,
}

struct Joint {
    handle: JointHandle,
    parent: RigidBodyHandle,
    child: RigidBodyHandle,
    /// Axis in the parent's frame and the sign from joint convention to the rotation about it.
    axis: Vector,
    sign: f32,
}

/// The biped and its world.
pub struct Biped {
    pub config: BipedConfig,
    world: PhysicsWorld,
    joints: Vec<Joint>,
    /// Hip ab/adduction joints, right and left (free mode; empty in sagittal mode).
    abduction: Vec<Joint>,
    abduction_targets: [f64; 2],
    /// Hip rotation joints, right and left (with `hip_rotation`; else empty).
    rotation: Vec<Joint>,
    rotation_targets: [f64; 2],
    pelvis: RigidBodyHandle,
    trunk: RigidBodyHandle,
    feet: [RigidBodyHandle; 2],
    /// (heel, toe) collider handles per foot, and the ground colliders.
    foot_colliders: [(ColliderHandle, ColliderHandle); 2],
    ground: Vec<ColliderHandle>,
    bodies: Vec<(String, RigidBodyHandle, [f32; 3])>,
    targets: [f64; 9],
    torques: [f64; 9],
    time_s: f64,
    start_x: f64,
    /// A push waiting for the next physics step.
    push: Option<Vector>,
}

/// The body's colliders touch the ground only, never each other: rapier turns contacts off only
/// between the two bodies of a joint, and the waist links sit inside the pelvis and upper body.
const BODY: InteractionGroups = InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
const GROUND: InteractionGroups = InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);

fn v3(x: f64, y: f64, z: f64) -> Vector {
    Vector::new(x as f32, y as f32, z as f32)
}

/// Sets the right and left motors of a pair of hinges outside the network (ab/adduction,
/// rotation) to `targets` clamped to `spec`'s limits; returns the clamped targets. A target that
/// is not finite is refused before any motor changes (`first_index` numbers the pair in errors).
fn set_pair(world: &mut PhysicsWorld, joints: &[Joint], spec: JointSpec, targets: [f64; 2], first_index: usize, names: [&'static str; 2]) -> Result<[f64; 2], BipedError> {
    for (k, &t) in targets.iter().enumerate() {
        if !t.is_finite() {
            return Err(BipedError::Target { index: first_index + k, name: names[k], value: t });
        }
    }
    let clamped = targets.map(|t| t.clamp(spec.min, spec.max));
    for (j, t) in joints.iter().zip(clamped) {
        let target = j.sign * t as f32;
        match j.handle {
            JointHandle::Impulse(h) => {
                if let Some(ij) = world.impulse_joints.get_mut(h, true) {
                    ij.data.set_motor_position(JointAxis::AngX, target, spec.k as f32, spec.c as f32);
                }
            }
            JointHandle::Multibody(h) => {
                if let Some(link) = world.multibody_joints.get_mut(h).and_then(|(mb, id)| mb.link_mut(id)) {
                    link.joint.data.set_motor_position(JointAxis::AngX, target, spec.k as f32, spec.c as f32);
                }
            }
            JointHandle::Welded => {}
        }
    }
    Ok(clamped)
}

impl Biped {
    pub fn new(config: BipedConfig) -> Result<Self, BipedError> {
        config.check()?;
        let c = &config;
        let (h, m) = (c.height_m, c.mass_kg);
        let mut world = PhysicsWorld::new();
        world.integration_parameters.dt = c.dt_s as f32;
        world.integration_parameters.num_solver_iterations = c.solver_iterations as usize;
        world.integration_parameters.num_internal_pgs_iterations = c.pgs_iterations as usize;
        world.integration_parameters.friction_in_bias_pass = c.friction_in_bias_pass;
        world.integration_parameters.num_internal_stabilization_iterations = c.stabilization_iterations as usize;
        let mut bodies_list = Vec::new();

        // Segment geometry (Drillis & Contini fractions of H).
        let thigh_l = 0.245 * h;
        let shank_l = 0.246 * h;
        let foot_l = 0.152 * h;
        let ankle_h = 0.039 * h;
        let hip_w = 0.191 * h;
        let r_thigh = 0.06;
        let r_shank = 0.045;
        let pelvis_h = 0.10;
        let upper_h = 0.50;

        // The initial posture (joint convention, clamped to the limits): every body is placed by
        // the sagittal chain pelvis → thigh → shank → foot (rotations about Z: hip flexion +,
        // knee flexion −, ankle dorsiflexion +), then the whole body is lowered onto the ground
        // (the sole corner nearest it touches it). All zeros: standing straight, soles flat.
        let q: Vec<f64> = (0..9).map(|i| c.initial_angles[i].clamp(c.joints[i].min, c.joints[i].max)).collect();
        let rot = |phi: f64, x: f64, y: f64| (x * phi.cos() - y * phi.sin(), x * phi.sin() + y * phi.cos());
        let heel_len = 0.25 * foot_l + 0.02;
        let toe_len = foot_l - heel_len;
        // Per leg (right, left): world angles of thigh, shank, foot; hip-relative knee and ankle.
        let leg_pose = |hip: f64, knee: f64, ankle: f64| {
            let (pt, ps) = (hip, hip - knee);
            let pf = ps + ankle;
            let kx = rot(pt, 0.0, -thigh_l);
            let ax = (kx.0 + rot(ps, 0.0, -shank_l).0, kx.1 + rot(ps, 0.0, -shank_l).1);
            (pt, ps, pf, kx, ax)
        };
        let legs = [leg_pose(q[0], q[1], q[2]), leg_pose(q[3], q[4], q[5])];
        // Hip height such that the sole corner nearest the ground touches it: a corner at
        // (x, y) from the hip is on the ground when hip_y = g(x) − y (g the ground's height); on
        // a slope the feet of a stride posture are at different heights.
        let mut hip_y = f64::NEG_INFINITY;
        for (_, _, pf, _, ax) in legs {
            for cx in [-heel_len + 0.02, 0.02 + toe_len] {
                let (dx, dy) = rot(pf, cx, -ankle_h);
                hip_y = hip_y.max(c.ground_height(ax.0 + dx) - (ax.1 + dy));
            }
        }
        let pelvis_y = hip_y + pelvis_h / 2.0;

        let ground_body = world.bodies.insert(RigidBodyBuilder::fixed());
        let mut ground = Vec::new();
        let ground_box = |half_len: f64, x: f64| {
            ColliderBuilder::cuboid(half_len as f32, 0.5, c.ground_half_width_m as f32).translation(v3(x, -0.5, 0.0)).friction(c.friction as f32).collision_groups(GROUND).build()
        };
        if c.slope_deg == 0.0 {
            ground.push(world.colliders.insert_with_parent(ground_box(200.0, 0.0), ground_body, &mut world.bodies));
        } else {
            // Flat up to the slope's start, then a plane hinged there.
            let x0 = c.slope_start_m;
            ground.push(world.colliders.insert_with_parent(ground_box(100.0, x0 - 100.0), ground_body, &mut world.bodies));
            let slope_body = world.bodies.insert(RigidBodyBuilder::fixed().translation(v3(x0, 0.0, 0.0)).rotation(v3(0.0, 0.0, c.slope_deg.to_radians())));
            ground.push(world.colliders.insert_with_parent(ground_box(200.0, 200.0), slope_body, &mut world.bodies));
        }
        if c.bump_height_m > 0.0 {
            // Uneven terrain: thin slats across the path, alternating heights (deterministic).
            let mut x = 0.6;
            let mut k = 0;
            while x < 60.0 {
                let hgt = c.bump_height_m * if k % 2 == 0 { 1.0 } else { 0.5 };
                let b = ColliderBuilder::cuboid(0.05, hgt as f32 / 2.0, 2.0).translation(v3(x, hgt / 2.0, 0.0)).friction(c.friction as f32).collision_groups(GROUND).build();
                ground.push(world.colliders.insert_with_parent(b, ground_body, &mut world.bodies));
                x += c.bump_spacing_m;
                k += 1;
            }
        }

        // Sagittal mode: impulse joints lock the pelvis' lateral translation, roll and yaw on the
        // body; multibody joints hang the pelvis on a fixed boom by a planar joint (below).
        let locked = match (c.mode, c.joint_kind) {
            (Mode::Sagittal, Joints::Impulse) => LockedAxes::TRANSLATION_LOCKED_Z | LockedAxes::ROTATION_LOCKED_X | LockedAxes::ROTATION_LOCKED_Y,
            _ => LockedAxes::empty(),
        };
        // A light link's inertia (free mode) is set explicitly; other bodies' follows from the shape.
        let mut add_body = |world: &mut PhysicsWorld, name: &str, pos: Vector, phi: f64, shape: ColliderBuilder, mass: f64, half: [f32; 3], lock: LockedAxes, link: bool| {
            let shape = if link && c.link_inertia_kg_m2 > 0.0 {
                shape.mass_properties(MassProperties::new(Vector::ZERO, mass as f32, Vector::splat(c.link_inertia_kg_m2 as f32)))
            } else {
                shape.mass(mass as f32)
            };
            let b = world.bodies.insert(RigidBodyBuilder::dynamic().translation(pos).rotation(v3(0.0, 0.0, phi)).can_sleep(false).locked_axes(lock).linvel(v3(
                c.initial_speed,
                0.0,
                0.0,
            )));
            world.colliders.insert_with_parent(shape.friction(c.friction as f32).collision_groups(BODY).build(), b, &mut world.bodies);
            bodies_list.push((name.to_string(), b, half));
            b
        };
        let link_mass = 3.0;
        let upper_m = 0.4911 * m - 2.0 * link_mass;
        // Free mode: a hip link (a 0.03 m cube at each hip joint, between its ab/adduction and
        // flexion hinges) of 1 kg taken from the pelvis, whose lower corners it sits in.
        let hip_link_mass = if c.mode == Mode::Free { 1.0 } else { 0.0 };
        // With hip rotation, a yaw link of 0.5 kg per hip, also from the pelvis.
        let yaw_link_mass = if c.hip_rotation.is_some() { 0.5 } else { 0.0 };
        let pelvis = add_body(
            &mut world,
            "pelvis",
            v3(0.0, pelvis_y, 0.0),
            0.0,
            ColliderBuilder::cuboid(0.08, (pelvis_h / 2.0) as f32, (hip_w / 2.0) as f32),
            0.1117 * m - 2.0 * (hip_link_mass + yaw_link_mass),
            [0.08, (pelvis_h / 2.0) as f32, (hip_w / 2.0) as f32],
            locked,
            false,
        );
        // Sagittal mode locks the waist's obliquity and rotation, so the two links between the
        // waist hinges are welded to the upper body there: one body and one hinge (tilt) instead
        // of three and three, the links' mass kept where it was (at the waist, on the upper body).
        let sagittal = c.mode == Mode::Sagittal;
        let waist_links = if sagittal {
            None
        } else {
            // The waist's two links (3 kg each, taken from the upper body), one per hinge after
            // the first, inserted in this order (the handles, and so the trajectory, follow it).
            let [w1, w2] = ["waist_1", "waist_2"].map(|name| {
                add_body(
                    &mut world,
                    name,
                    v3(0.0, pelvis_y + pelvis_h / 2.0, 0.0),
                    q[6],
                    ColliderBuilder::cuboid(0.03, 0.03, 0.03),
                    link_mass,
                    [0.03; 3],
                    LockedAxes::empty(),
                    true,
                )
            });
            Some((w1, w2))
        };
        let (tx, ty) = rot(q[6], 0.0, upper_h / 2.0);
        let trunk = add_body(
            &mut world,
            "upper_body",
            v3(tx, pelvis_y + pelvis_h / 2.0 + ty, 0.0),
            q[6],
            ColliderBuilder::cuboid(0.10, (upper_h / 2.0) as f32, 0.15),
            upper_m,
            [0.10, (upper_h / 2.0) as f32, 0.15],
            LockedAxes::empty(),
            false,
        );
        if sagittal {
            // The two links (0.03 m cubes, `link_mass` each, both at the waist) as one mass-only
            // collider of twice the mass (the same inertia); it touches nothing.
            let links = ColliderBuilder::cuboid(0.03, 0.03, 0.03)
                .translation(v3(0.0, -upper_h / 2.0, 0.0))
                .mass(2.0 * link_mass as f32)
                .collision_groups(InteractionGroups::none())
                .build();
            world.colliders.insert_with_parent(links, trunk, &mut world.bodies);
        }

        let mut joints = Vec::new();
        let mut abduction_joints = Vec::new();
        let mut rotation_joints = Vec::new();
        let mut foot_colliders = Vec::new();
        let mut feet_list = Vec::new();
        let mut foot_bodies = Vec::new();
        let waist_anchor = v3(0.0, pelvis_h / 2.0, 0.0);
        // Legs: right (z = −hip_w/2) then left (+).
        for (leg, side) in [-1.0f64, 1.0].into_iter().enumerate() {
            let z = side * hip_w / 2.0;
            let nm = if side < 0.0 { "r" } else { "l" };
            let (pt, ps, pf, kx, ax) = legs[leg];
            let tc = rot(pt, 0.0, -thigh_l / 2.0);
            let sc = rot(ps, 0.0, -shank_l / 2.0);
            let thigh = add_body(
                &mut world,
                &format!("thigh_{nm}"),
                v3(tc.0, hip_y + tc.1, z),
                pt,
                ColliderBuilder::capsule_y((thigh_l / 2.0 - r_thigh) as f32, r_thigh as f32),
                0.1416 * m,
                [r_thigh as f32, (thigh_l / 2.0) as f32, r_thigh as f32],
                LockedAxes::empty(),
                false,
            );
            let shank = add_body(
                &mut world,
                &format!("shank_{nm}"),
                v3(kx.0 + sc.0, hip_y + kx.1 + sc.1, z),
                ps,
                ColliderBuilder::capsule_y((shank_l / 2.0 - r_shank) as f32, r_shank as f32),
                0.0433 * m,
                [r_shank as f32, (shank_l / 2.0) as f32, r_shank as f32],
                LockedAxes::empty(),
                false,
            );
            // Foot body: its origin at the ankle; heel box behind, toe box ahead (ankle at 25 %).
            let foot = world.bodies.insert(RigidBodyBuilder::dynamic().translation(v3(ax.0, hip_y + ax.1, z)).rotation(v3(0.0, 0.0, pf)).can_sleep(false).linvel(v3(
                c.initial_speed,
                0.0,
                0.0,
            )));
            let half_w = FOOT_HALF_WIDTH_M as f32;
            let fm = 0.0137 * m;
            let heel = ColliderBuilder::cuboid((heel_len / 2.0) as f32, (ankle_h / 2.0) as f32, half_w)
                .translation(v3(-heel_len / 2.0 + 0.02, -ankle_h / 2.0, 0.0))
                .mass((fm * heel_len / foot_l) as f32)
                .friction(c.friction as f32)
                .collision_groups(BODY)
                .build();
            let toe = ColliderBuilder::cuboid((toe_len / 2.0) as f32, (ankle_h / 2.0) as f32, half_w)
                .translation(v3(0.02 + toe_len / 2.0, -ankle_h / 2.0, 0.0))
                .mass((fm * toe_len / foot_l) as f32)
                .friction(c.friction as f32)
                .collision_groups(BODY)
                .build();
            let hh = world.colliders.insert_with_parent(heel, foot, &mut world.bodies);
            let th = world.colliders.insert_with_parent(toe, foot, &mut world.bodies);
            foot_colliders.push((hh, th));
            foot_bodies.push(foot);
            feet_list.push((format!("foot_{nm}"), foot, [(foot_l / 2.0) as f32, (ankle_h / 2.0) as f32, half_w]));
            // The hip: flexion from the pelvis (sagittal mode), or ab/adduction (about X, outward
            // positive: +X rotation swings the right leg out, −X the left) to the hip link, then
            // flexion from it (free mode).
            // With hip rotation the ab/adduction hinge hangs from a yaw link (about Y, external
            // positive: +Y turns the right leg's toes out, −Y the left's) instead of the pelvis.
            let hip_parent = if c.mode == Mode::Free {
                let (abd_parent, abd_anchor) = if c.hip_rotation.is_some() {
                    let yaw = add_body(
                        &mut world,
                        &format!("hip_yaw_{nm}"),
                        v3(0.0, hip_y, z),
                        0.0,
                        ColliderBuilder::cuboid(0.03, 0.03, 0.03),
                        yaw_link_mass,
                        [0.03; 3],
                        LockedAxes::empty(),
                        true,
                    );
                    rotation_joints.push(Some((pelvis, yaw, Vector::Y, -side as f32, v3(0.0, -pelvis_h / 2.0, z), v3(0.0, 0.0, 0.0))));
                    (yaw, v3(0.0, 0.0, 0.0))
                } else {
                    (pelvis, v3(0.0, -pelvis_h / 2.0, z))
                };
                let link = add_body(
                    &mut world,
                    &format!("hip_{nm}"),
                    v3(0.0, hip_y, z),
                    0.0,
                    ColliderBuilder::cuboid(0.03, 0.03, 0.03),
                    hip_link_mass,
                    [0.03; 3],
                    LockedAxes::empty(),
                    true,
                );
                abduction_joints.push(Some((abd_parent, link, Vector::X, -side as f32, abd_anchor, v3(0.0, 0.0, 0.0))));
                (link, v3(0.0, 0.0, 0.0))
            } else {
                (pelvis, v3(0.0, -pelvis_h / 2.0, z))
            };
            let specs = [
                (hip_parent.0, thigh, hip_parent.1, v3(0.0, thigh_l / 2.0, 0.0), 1.0f32),
                (thigh, shank, v3(0.0, -thigh_l / 2.0, 0.0), v3(0.0, shank_l / 2.0, 0.0), -1.0),
                (shank, foot, v3(0.0, -shank_l / 2.0, 0.0), v3(0.0, 0.0, 0.0), 1.0),
            ];
            for (p, ch, a1, a2, sign) in specs {
                joints.push(Some((p, ch, Vector::Z, sign, a1, a2)));
            }
        }
        // Waist: tilt (Z), obliquity (X), rotation (Y), pelvis → w1 → w2 → upper body; in
        // sagittal mode the tilt hinge alone, pelvis → upper body (the others welded: `None`).
        match waist_links {
            Some((w1, w2)) => {
                joints.push(Some((pelvis, w1, Vector::Z, 1.0, waist_anchor, v3(0.0, 0.0, 0.0))));
                joints.push(Some((w1, w2, Vector::X, 1.0, v3(0.0, 0.0, 0.0), v3(0.0, 0.0, 0.0))));
                joints.push(Some((w2, trunk, Vector::Y, 1.0, v3(0.0, 0.0, 0.0), v3(0.0, -upper_h / 2.0, 0.0))));
            }
            None => {
                joints.push(Some((pelvis, trunk, Vector::Z, 1.0, waist_anchor, v3(0.0, -upper_h / 2.0, 0.0))));
                joints.extend([None, None]);
            }
        }

        bodies_list.extend(feet_list);
        // The hip ab/adduction joints come after the nine of the network (indices 9 and 10).
        let n_abduction = abduction_joints.len();
        joints.extend(abduction_joints);
        // Then the hip rotation joints (11 and 12), when the biped has them.
        let n_rotation = rotation_joints.len();
        joints.extend(rotation_joints);
        let multibody = c.joint_kind == Joints::Multibody;
        if multibody && c.mode == Mode::Sagittal {
            // The boom: a fixed body and a planar joint (forward, up, pitch) to the pelvis. It is
            // inserted first, so the whole body is one multibody rooted at the boom.
            let boom = world.bodies.insert(RigidBodyBuilder::fixed());
            let planar = GenericJointBuilder::new(JointAxesMask::LIN_Z | JointAxesMask::ANG_X | JointAxesMask::ANG_Y)
                .local_anchor1(world.bodies[pelvis].translation())
                .contacts_enabled(false);
            world.multibody_joints.insert(boom, pelvis, planar, true).ok_or_else(|| BipedError::Config("the boom joint was refused".into()))?;
        }
        let mut js = Vec::new();
        for (i, joint) in joints.into_iter().enumerate() {
            let Some((p, ch, axis, sign, a1, a2)) = joint else {
                js.push(Joint { handle: JointHandle::Welded, parent: trunk, child: trunk, axis: Vector::Z, sign: 1.0 });
                continue;
            };
            // Joints 11 and 12 exist only with `hip_rotation`.
            let spec = c.joints.get(i).copied().or(c.hip_rotation.filter(|_| i >= 11)).unwrap_or(c.hip_abduction);
            let name = JOINTS.get(i).copied().unwrap_or(["hip_abduction_r", "hip_abduction_l", "hip_rotation_r", "hip_rotation_l"][(i - 9).min(3)]);
            let (lo, hi) = (spec.min, spec.max);
            // Limits in rotation-about-axis terms: sign flips them for knee.
            let (rlo, rhi) = if sign > 0.0 { (lo, hi) } else { (-hi, -lo) };
            let joint = RevoluteJointBuilder::new(axis)
                .local_anchor1(a1)
                .local_anchor2(a2)
                .contacts_enabled(false)
                .limits([rlo as f32, rhi as f32])
                .motor_model(MotorModel::ForceBased)
                .motor_position(0.0, spec.k as f32, spec.c as f32)
                .motor_max_force(spec.tau_max as f32);
            let handle = if !multibody {
                JointHandle::Impulse(world.impulse_joints.insert(p, ch, joint, true))
            } else {
                let h = world.multibody_joints.insert(p, ch, joint, true).ok_or_else(|| BipedError::Config(format!("multibody joint {name} refused")))?;
                JointHandle::Multibody(h)
            };
            js.push(Joint { handle, parent: p, child: ch, axis, sign });
        }
        if multibody {
            // Multibody links are placed by their joint coordinates (zero at insertion): set each
            // hinge to its initial angle and the whole body to the start speed, then place the
            // bodies from the coordinates.
            let PhysicsWorld { bodies, multibody_joints, .. } = &mut world;
            let pelvis_link = *multibody_joints.rigid_body_link(pelvis).ok_or_else(|| BipedError::Config("pelvis not in the multibody".into()))?;
            let links: Vec<(usize, f32)> = js
                .iter()
                .enumerate()
                .filter_map(|(i, j)| {
                    if let JointHandle::Multibody(h) = j.handle {
                        multibody_joints.get(h).map(|(_, id)| (id, j.sign * q.get(i).copied().unwrap_or(0.0) as f32))
                    } else {
                        None
                    }
                })
                .collect();
            let mb = multibody_joints.get_multibody_mut(pelvis_link.multibody).ok_or_else(|| BipedError::Config("no multibody".into()))?;
            // The root's type (free or fixed) and its pose are read from its rigid body here.
            mb.forward_kinematics(bodies, true);
            let mut disp = vec![0.0; mb.ndofs()];
            for &(id, angle) in &links {
                disp[mb.link(id).expect("link").assembly_id()] = angle;
            }
            mb.apply_displacements(&disp);
            // Forward speed: the first coordinate of the pelvis' joint (free or planar) is its x.
            let at = mb.link(pelvis_link.id).expect("pelvis link").assembly_id();
            mb.generalized_velocity_mut()[at] = c.initial_speed as f32;
            mb.forward_kinematics(bodies, false);
            mb.update_rigid_bodies(bodies, true);
        }
        let rotation = js.split_off(js.len() - n_rotation);
        let abduction = js.split_off(js.len() - n_abduction);
        let start_x = world.bodies[pelvis].translation().x as f64;
        let mut b = Self {
            config,
            world,
            joints: js,
            abduction,
            abduction_targets: [0.0; 2],
            rotation,
            rotation_targets: [0.0; 2],
            pelvis,
            trunk,
            feet: [foot_bodies[0], foot_bodies[1]],
            foot_colliders: [foot_colliders[0], foot_colliders[1]],
            ground,
            bodies: bodies_list,
            targets: [0.0; 9],
            torques: [0.0; 9],
            time_s: 0.0,
            start_x,
            push: None,
        };
        let init = b.config.initial_angles;
        b.set_targets(&init)?;
        Ok(b)
    }

    /// Sets the joint targets (rad, joint convention), clamped to the joint limits.
    pub fn set_targets(&mut self, targets: &[f64]) -> Result<(), BipedError> {
        if targets.len() != 9 {
            return Err(BipedError::TargetCount(targets.len()));
        }
        for (i, &t) in targets.iter().enumerate() {
            if !t.is_finite() {
                return Err(BipedError::Target { index: i, name: JOINTS[i], value: t });
            }
        }
        for (i, &t) in targets.iter().enumerate() {
            let spec = self.config.joints[i];
            let t = t.clamp(spec.min, spec.max);
            self.targets[i] = t;
            let j = &self.joints[i];
            let (target, k, c) = (j.sign * t as f32, spec.k as f32, spec.c as f32);
            match j.handle {
                JointHandle::Impulse(h) => {
                    if let Some(ij) = self.world.impulse_joints.get_mut(h, true) {
                        ij.data.set_motor_position(JointAxis::AngX, target, k, c);
                    }
                }
                JointHandle::Multibody(h) => {
                    if let Some((mb, id)) = self.world.multibody_joints.get_mut(h) {
                        if let Some(link) = mb.link_mut(id) {
                            link.joint.data.set_motor_position(JointAxis::AngX, target, k, c);
                        }
                    }
                }
                JointHandle::Welded => {}
            }
        }
        Ok(())
    }

    /// Sets the hip ab/adduction targets (rad, outward positive), clamped to the joint's limits.
    /// Sagittal mode has no such joint: the targets are kept (and reported) but move nothing.
    pub fn set_abduction_targets(&mut self, targets: [f64; 2]) -> Result<(), BipedError> {
        let spec = self.config.hip_abduction;
        self.abduction_targets = set_pair(&mut self.world, &self.abduction, spec, targets, 9, ["hip_abduction_r", "hip_abduction_l"])?;
        Ok(())
    }

    /// The hip ab/adduction targets in effect.
    pub fn abduction_targets(&self) -> [f64; 2] {
        self.abduction_targets
    }

    /// Sets the hip rotation targets (rad, external positive), clamped to the joint's limits. A
    /// biped without the joint ([`BipedConfig::hip_rotation`] None) keeps (and reports) them
    /// but moves nothing, as sagittal mode does with ab/adduction.
    pub fn set_rotation_targets(&mut self, targets: [f64; 2]) -> Result<(), BipedError> {
        let spec = self.config.hip_rotation.unwrap_or_else(JointSpec::rotation_default);
        self.rotation_targets = set_pair(&mut self.world, &self.rotation, spec, targets, 11, ["hip_rotation_r", "hip_rotation_l"])?;
        Ok(())
    }

    /// The hip rotation targets in effect.
    pub fn rotation_targets(&self) -> [f64; 2] {
        self.rotation_targets
    }

    /// Whether the biped has hip rotation joints.
    pub fn has_hip_rotation(&self) -> bool {
        !self.rotation.is_empty()
    }

    /// Joint angle about its axis, in the joint convention.
    fn joint_angle(&self, j: &Joint) -> f64 {
        match j.handle {
            JointHandle::Welded => return 0.0,
            JointHandle::Multibody(h) => {
                // The hinge's own coordinate (its angular X, after the three linear ones).
                if let Some(link) = self.world.multibody_joints.get(h).and_then(|(mb, id)| mb.link(id)) {
                    return (j.sign * link.joint.coords()[3]) as f64;
                }
            }
            JointHandle::Impulse(_) => {}
        }
        let r1 = self.world.bodies[j.parent].rotation();
        let r2 = self.world.bodies[j.child].rotation();
        let rel = r1.inverse() * *r2;
        // Twist of the relative rotation about the (parent-frame) axis.
        let d = rel.x * j.axis.x + rel.y * j.axis.y + rel.z * j.axis.z;
        let ang = 2.0 * d.atan2(rel.w);
        let ang = if ang > std::f32::consts::PI {
            ang - 2.0 * std::f32::consts::PI
        } else if ang < -std::f32::consts::PI {
            ang + 2.0 * std::f32::consts::PI
        } else {
            ang
        };
        (j.sign * ang) as f64
    }

    fn joint_velocity(&self, j: &Joint) -> f64 {
        match j.handle {
            JointHandle::Welded => return 0.0,
            JointHandle::Multibody(h) => {
                if let Some((mb, id)) = self.world.multibody_joints.get(h) {
                    if let Some(link) = mb.link(id) {
                        return (j.sign * mb.joint_velocity(link)[0]) as f64;
                    }
                }
            }
            JointHandle::Impulse(_) => {}
        }
        let w1 = self.world.bodies[j.parent].angvel();
        let w2 = self.world.bodies[j.child].angvel();
        let axis_world = *self.world.bodies[j.parent].rotation() * j.axis;
        let w = w2 - w1;
        (j.sign * (w.x * axis_world.x + w.y * axis_world.y + w.z * axis_world.z)) as f64
    }

    /// One control tick: `substeps` physics steps with the current targets.
    pub fn step(&mut self) {
        for k in 0..self.config.substeps {
            // The motor law's torques, for the state (and the cost of transport, which takes
            // them once per tick): only the last substep's survive, so only it computes them
            // (the motors themselves act inside rapier's solver, not through these).
            if k + 1 == self.config.substeps {
                for (i, j) in self.joints.iter().enumerate() {
                    let s = self.config.joints[i];
                    let tau = s.k * (self.targets[i] - self.joint_angle(j)) - s.c * self.joint_velocity(j);
                    self.torques[i] = tau.clamp(-s.tau_max, s.tau_max);
                }
            }
            let pushed = self.push.take();
            if let (Some(p), Some(b)) = (pushed, self.world.bodies.get_mut(self.pelvis)) {
                b.add_force(p / self.config.dt_s as f32, true);
            }
            self.world.step();
            if pushed.is_some() {
                if let Some(b) = self.world.bodies.get_mut(self.pelvis) {
                    b.reset_forces(true);
                }
            }
            self.time_s += self.config.dt_s;
        }
    }

    /// An impulse on the pelvis (N·s), e.g. a push: applied as a force over the next physics
    /// step (impulse / dt), which works alike for impulse and multibody joints (a multibody
    /// link's velocity comes from its joint coordinates, so a velocity change would be lost).
    pub fn push(&mut self, impulse: [f64; 3]) {
        self.push = Some(v3(impulse[0], impulse[1], impulse[2]));
    }

    fn foot(&self, k: usize) -> FootContact {
        let (heel, toe) = self.foot_colliders[k];
        let dt = self.config.dt_s;
        let sense = |c: ColliderHandle| {
            let mut on = false;
            let mut f = 0.0;
            for &g in &self.ground {
                if let Some(pair) = self.world.narrow_phase.contact_pair(c, g) {
                    if pair.has_any_active_contact() {
                        on = true;
                        f += pair.total_impulse().length() as f64 / dt;
                    }
                }
            }
            (on, f)
        };
        let (h, hf) = sense(heel);
        let (t, tf) = sense(toe);
        FootContact { heel: h, toe: t, heel_force: hf, toe_force: tf }
    }

    pub fn state(&self) -> BipedState {
        let mut angles = [0.0; 9];
        let mut velocities = [0.0; 9];
        for (i, j) in self.joints.iter().enumerate() {
            angles[i] = self.joint_angle(j);
            velocities[i] = self.joint_velocity(j);
        }
        let p = &self.world.bodies[self.pelvis];
        let t = p.translation();
        let r = p.rotation();
        let v = p.linvel();
        let tr = self.world.bodies[self.trunk].rotation();
        let up = *tr * Vector::Y;
        let trunk_tilt = (up.y.clamp(-1.0, 1.0) as f64).acos();
        let bodies = self
            .bodies
            .iter()
            .map(|(n, h, half)| {
                let b = &self.world.bodies[*h];
                let (t, r) = (b.translation(), b.rotation());
                BodyPose { name: n.clone(), pos: [t.x, t.y, t.z], rot: [r.x, r.y, r.z, r.w], half_size: *half }
            })
            .collect();
        let pair = |joints: &[Joint]| {
            let mut a = [0.0; 2];
            for (k, j) in joints.iter().enumerate() {
                a[k] = self.joint_angle(j);
            }
            a
        };
        BipedState {
            mode: self.config.mode,
            time_s: self.time_s,
            abduction: pair(&self.abduction),
            rotation: self.has_hip_rotation().then(|| pair(&self.rotation)),
            angles,
            velocities,
            torques: self.torques,
            feet: [self.foot(0), self.foot(1)],
            pelvis_pos: [t.x as f64, t.y as f64, t.z as f64],
            pelvis_rot: [r.x as f64, r.y as f64, r.z as f64, r.w as f64],
            pelvis_vel: [v.x as f64, v.y as f64, v.z as f64],
            trunk_tilt,
            pelvis_height_m: self.pelvis_height_m(),
            ankles: self.feet.map(|f| {
                let t = self.world.bodies[f].translation();
                [t.x as f64, t.y as f64, t.z as f64]
            }),
            bodies,
        }
    }

    /// Pelvis height above the ground under it, m (cheap: no state message is built).
    pub fn pelvis_height_m(&self) -> f64 {
        let t = self.world.bodies[self.pelvis].translation();
        t.y as f64 - self.config.ground_height(t.x as f64)
    }

    /// Forward distance of the pelvis from its start, m.
    pub fn distance(&self) -> f64 {
        self.world.bodies[self.pelvis].translation().x as f64 - self.start_x
    }

    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|(_, h, _)| self.world.bodies[*h].mass() as f64).sum()
    }

    /// Each body's name and mass, kg (what rapier computed from its colliders), for checking a
    /// model built elsewhere from the same config (bench/mujoco).
    pub fn body_masses(&self) -> Vec<(String, f64)> {
        self.bodies.iter().map(|(n, h, _)| (n.clone(), self.world.bodies[*h].mass() as f64)).collect()
    }

    /// The joint targets in effect (after clamping to the limits).
    pub fn targets(&self) -> [f64; 9] {
        self.targets
    }

    pub fn time_s(&self) -> f64 {
        self.time_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every joint kind in both modes, each on its solver settings: impulse joints on the
    /// experiment's 1 iteration × 8 Gauss–Seidel sweeps, on 2 × 4 (it stands too), and on
    /// rapier's default 4 × 1 (the runs made before `pgs_iterations`), multibody on the biped's
    /// default 1 × 1.
    fn variants() -> Vec<BipedConfig> {
        let mut v = Vec::new();
        for mode in [Mode::Sagittal, Mode::Free] {
            v.push(BipedConfig { mode, joint_kind: Joints::Impulse, solver_iterations: 1, pgs_iterations: 8, ..BipedConfig::default() });
            v.push(BipedConfig { mode, joint_kind: Joints::Impulse, solver_iterations: 2, pgs_iterations: 4, ..BipedConfig::default() });
            v.push(BipedConfig { mode, joint_kind: Joints::Impulse, solver_iterations: 4, ..BipedConfig::default() });
            v.push(BipedConfig { mode, joint_kind: Joints::Multibody, solver_iterations: 1, ..BipedConfig::default() });
        }
        v
    }

    /// A body's orientation by its name (`Biped::bodies`).
    fn rotation_of(b: &Biped, name: &str) -> Rotation {
        *b.world.bodies[b.bodies.iter().find(|(n, _, _)| n == name).expect("a body of that name").1].rotation()
    }

    #[test]
    fn mass_matches_de_leva() {
        for cfg in variants() {
            let b = Biped::new(cfg.clone()).unwrap();
            let m = b.total_mass();
            assert!((m - 70.0).abs() < 0.5, "{:?} {:?}: {m}", cfg.mode, cfg.joint_kind);
        }
    }

    #[test]
    fn deterministic_bit_for_bit() {
        for cfg in variants() {
            let run = || {
                let mut b = Biped::new(cfg.clone()).unwrap();
                let mut out = Vec::new();
                for k in 0..200 {
                    let phase = k as f64 * 0.05;
                    b.set_targets(&[0.3 * phase.sin(), 0.4, 0.0, -0.3 * phase.sin(), 0.4, 0.0, 0.0, 0.0, 0.0]).unwrap();
                    b.step();
                    out.push(b.state().pelvis_pos);
                }
                out
            };
            assert_eq!(run(), run(), "{:?} {:?}", cfg.mode, cfg.joint_kind);
        }
    }

    /// Stands `seconds` on zero targets and checks the ground carries the weight.
    fn stands(cfg: &BipedConfig, seconds: f64) {
        let mut b = Biped::new(cfg.clone()).unwrap();
        for _ in 0..200 {
            b.step();
        }
        // Standing on: both feet on the ground, carrying the body's weight (averaged over the
        // ticks, within 10 %), the pelvis not sinking.
        let w = 70.0 * 9.81;
        let mut f = 0.0;
        let ticks = (seconds / cfg.tick_s()).round() as usize;
        for _ in 0..ticks {
            b.step();
            let s = b.state();
            assert!(s.feet[0].any() && s.feet[1].any(), "{:?} {:?}: {:?}", cfg.mode, cfg.joint_kind, s.feet);
            f += s.feet[0].force() + s.feet[1].force();
        }
        f /= ticks as f64;
        assert!((f - w).abs() < 0.1 * w, "{:?} {:?}: ground force {f} N against weight {w} N", cfg.mode, cfg.joint_kind);
        let s = b.state();
        assert!(s.pelvis_pos[1] > 0.95 && s.trunk_tilt < 0.35 && s.pelvis_pos[0].abs() < 0.2, "{:?} {:?}: {:?} tilt {}", cfg.mode, cfg.joint_kind, s.pelvis_pos, s.trunk_tilt);
    }

    #[test]
    fn stands_and_feels_the_ground() {
        // Impulse joints: 2 s more after the first 2 s (they sway on their ankles, damping ratio
        // ≈ 0.16, and with 4 solver iterations fall within 10 s: examples/standing.rs).
        stands(&BipedConfig { joint_kind: Joints::Impulse, solver_iterations: 4, ..BipedConfig::default() }, 2.0);
        // On 2 iterations of 4 Gauss–Seidel sweeps, and on 1 of 8 (the experiment's), they stand
        // 10 s in both modes (in free mode on the links' set inertia: below).
        for mode in [Mode::Sagittal, Mode::Free] {
            for (iterations, sweeps) in [(2, 4), (1, 8)] {
                stands(&BipedConfig { mode, joint_kind: Joints::Impulse, solver_iterations: iterations, pgs_iterations: sweeps, ..BipedConfig::default() }, 10.0);
            }
        }
        // Multibody joints hold exactly: 10 s, in both modes.
        for mode in [Mode::Sagittal, Mode::Free] {
            stands(&BipedConfig { mode, joint_kind: Joints::Multibody, solver_iterations: 1, ..BipedConfig::default() }, 10.0);
        }
    }

    /// Why `link_inertia_kg_m2` exists: with the light links' own box inertia the free biped on
    /// impulse joints folds over its hips and waist standing still (the pelvis falls below half
    /// its height within 10 s), on the experiment's solver setting.
    #[test]
    fn the_free_biped_folds_on_light_links_without_their_inertia() {
        let cfg = BipedConfig { mode: Mode::Free, joint_kind: Joints::Impulse, solver_iterations: 1, pgs_iterations: 8, link_inertia_kg_m2: 0.0, ..BipedConfig::default() };
        let mut b = Biped::new(cfg.clone()).unwrap();
        let start = b.state().pelvis_pos[1];
        let mut lowest = start;
        for _ in 0..(10.0 / cfg.tick_s()).round() as usize {
            b.step();
            lowest = lowest.min(b.state().pelvis_pos[1]);
        }
        assert!(lowest < 0.5 * start, "pelvis {start} m at the start, lowest {lowest} m");
    }

    /// Hip rotation (free mode, opt-in): the biped with the joints stands 10 s on the
    /// experiment's solver setting and on multibody joints; with the right leg lifted and turned
    /// out 0.3 rad, the joint reads within 0.05 rad of it in 0.25 s and the right foot's heading
    /// has turned by about as much against the pelvis'; a biped without the joint reports 0, and
    /// a sagittal one with it is a named config error.
    #[test]
    fn the_hip_rotation_joint_turns_the_foot_and_the_biped_still_stands() {
        let with = |joint_kind, solver_iterations, pgs_iterations| BipedConfig {
            mode: Mode::Free,
            joint_kind,
            solver_iterations,
            pgs_iterations,
            hip_rotation: Some(JointSpec::rotation_default()),
            ..BipedConfig::default()
        };
        stands(&with(Joints::Impulse, 1, 8), 10.0);
        stands(&with(Joints::Multibody, 1, 1), 10.0);
        let heading = |q: [f32; 4]| biomim_protocol::physics::heading(q.map(f64::from));
        for (joint_kind, its, sweeps) in [(Joints::Impulse, 1, 8), (Joints::Multibody, 1, 1)] {
            let mut b = Biped::new(with(joint_kind, its, sweeps)).unwrap();
            assert!(b.has_hip_rotation());
            assert_eq!(b.body_masses().iter().filter(|(n, _)| n.starts_with("hip_yaw")).count(), 2);
            assert!((b.total_mass() - 70.0).abs() < 1e-3, "{}", b.total_mass());
            b.set_targets(&[0.6, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
            b.set_rotation_targets([0.3, 0.0]).unwrap();
            for _ in 0..25 {
                b.step();
            }
            let s = b.state();
            let r = s.rotation.expect("the biped has hip rotation");
            assert!((r[0] - 0.3).abs() < 0.05, "{joint_kind:?}: rotation {r:?}");
            // The foot's heading in the pelvis' frame (the pelvis rolls and pitches over the
            // stance leg meanwhile, which world headings would mix in). External rotation of
            // the right leg turns its toes to the right, −Z: heading +.
            let rel = rotation_of(&b, "pelvis").inverse() * rotation_of(&b, "foot_r");
            let turn = heading([rel.x, rel.y, rel.z, rel.w]);
            assert!((turn - 0.3).abs() < 0.08, "{joint_kind:?}: the right foot turned {turn} rad against the pelvis");
            assert_eq!(b.rotation_targets(), [0.3, 0.0]);
            assert!(b.set_rotation_targets([0.0, f64::INFINITY]).unwrap_err().to_string().contains("hip_rotation_l"));
            assert_eq!(b.rotation_targets(), [0.3, 0.0], "a refused target changes nothing");
        }
        let mut without = Biped::new(BipedConfig { mode: Mode::Free, ..BipedConfig::default() }).unwrap();
        assert!(!without.has_hip_rotation());
        without.set_rotation_targets([0.3, 0.3]).unwrap();
        without.step();
        assert_eq!(without.state().rotation, None);
        let e = Biped::new(BipedConfig { mode: Mode::Sagittal, hip_rotation: Some(JointSpec::rotation_default()), ..BipedConfig::default() }).err().expect("refused");
        assert!(e.to_string().contains("hip_rotation needs mode = free"), "{e}");
        let bad = JointSpec { tau_max: 0.0, ..JointSpec::rotation_default() };
        let e = Biped::new(BipedConfig { mode: Mode::Free, hip_rotation: Some(bad), ..BipedConfig::default() }).err().expect("refused");
        assert!(e.to_string().contains("hip_rotation"), "{e}");
    }

    #[test]
    fn a_bad_link_inertia_is_a_named_error() {
        for v in [-0.1, f64::NAN, 2.0] {
            let e = Biped::new(BipedConfig { link_inertia_kg_m2: v, ..BipedConfig::default() }).err().expect("rejected");
            assert!(e.to_string().contains("link_inertia_kg_m2"), "{e}");
        }
    }

    #[test]
    fn a_push_moves_it() {
        // 15 N·s forward on a 70 kg body: about 0.2 m/s. The pelvis must move forward at once,
        // whatever holds the joints together.
        for cfg in variants() {
            let mut b = Biped::new(cfg.clone()).unwrap();
            for _ in 0..50 {
                b.step();
            }
            let x0 = b.state().pelvis_pos[0];
            b.push([15.0, 0.0, 0.0]);
            b.step();
            let s = b.state();
            assert!(s.pelvis_vel[0] > 0.1, "{:?} {:?}: pelvis speed {} m/s after the push", cfg.mode, cfg.joint_kind, s.pelvis_vel[0]);
            assert!(s.pelvis_pos[0] > x0, "{:?} {:?}", cfg.mode, cfg.joint_kind);
        }
    }

    #[test]
    fn starts_in_the_given_posture_on_the_ground() {
        // A mid-stride posture (hip flexion, knee flexion, ankle): every joint reads it at t = 0,
        // the lowest sole corner touches the ground, and after one tick a foot feels it.
        // Mid-swing (right foot up), and a split stance with both soles flat, 0.5 m apart.
        for cfg in variants() {
            for q in [[0.5, 0.3, 0.05, -0.2, 0.1, -0.1, 0.05, 0.0, 0.0], [0.3, 0.0, -0.3, -0.3, 0.0, 0.3, 0.0, 0.0, 0.0]] {
                for slope_deg in [0.0, 6.0, -6.0] {
                    posed_on(&cfg, q, slope_deg);
                }
            }
        }
    }

    /// The posture `q` on a slope: read back at t = 0, its sole corner nearest the ground on it
    /// (none inside), and a foot on the ground after one tick.
    fn posed_on(cfg: &BipedConfig, q: [f64; 9], slope_deg: f64) {
        let what = format!("{:?} {:?} slope {slope_deg}°", cfg.mode, cfg.joint_kind);
        let b = Biped::new(BipedConfig { initial_angles: q, slope_deg, slope_start_m: 0.0, initial_speed: 0.0, ..cfg.clone() }).unwrap();
        let mut nearest = f64::INFINITY;
        for &(heel, toe) in &b.foot_colliders {
            for h in [heel, toe] {
                let col = &b.world.colliders[h];
                let half = col.shape().as_cuboid().unwrap().half_extents;
                for k in 0..8 {
                    let sign = |bit: i32| if k & bit == 0 { -1.0 } else { 1.0 };
                    let corner = col.position().transform_point(Vector::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z));
                    // Height above the ground under the corner (flat behind the slope's start).
                    nearest = nearest.min(corner.y as f64 - b.config.ground_height(corner.x as f64));
                }
            }
        }
        assert!(nearest.abs() < 1e-3, "{what}: the nearest sole corner is {nearest} m above the ground");
        let s0 = b.state();
        for i in 0..7 {
            assert!((s0.angles[i] - q[i]).abs() < 1e-4, "{what}: joint {} reads {} for {}", JOINTS[i], s0.angles[i], q[i]);
        }
        let mut b = b;
        b.step();
        let s = b.state();
        assert!(s.feet[0].any() || s.feet[1].any(), "{what}: no foot on the ground: {:?}", s.feet);
        // Placed on the ground, not above or in it: the first tick moves the pelvis by < 5 mm.
        assert!((s.pelvis_pos[1] - s0.pelvis_pos[1]).abs() < 0.005, "{what}: {} → {}", s0.pelvis_pos[1], s.pelvis_pos[1]);
    }

    #[test]
    fn the_start_speed_is_every_body_s() {
        // Every segment starts at the start speed (the multibody sets it by the pelvis' joint
        // coordinate, impulse joints body by body).
        for cfg in variants() {
            let b = Biped::new(BipedConfig { initial_speed: 0.7, ..cfg.clone() }).unwrap();
            let s = b.state();
            assert!((s.pelvis_vel[0] - 0.7).abs() < 1e-4, "{:?} {:?}: {:?}", cfg.mode, cfg.joint_kind, s.pelvis_vel);
            for (_, h, _) in &b.bodies {
                let v = b.world.bodies[*h].linvel();
                assert!((v.x - 0.7).abs() < 1e-3 && v.y.abs() < 1e-3, "{:?} {:?}: {v:?}", cfg.mode, cfg.joint_kind);
            }
        }
    }

    #[test]
    fn bad_targets_are_errors() {
        let mut b = Biped::new(BipedConfig::default()).unwrap();
        assert_eq!(b.set_targets(&[0.0; 5]), Err(BipedError::TargetCount(5)));
        let mut t = [0.0; 9];
        t[4] = f64::NAN;
        assert!(matches!(b.set_targets(&t), Err(BipedError::Target { index: 4, .. })));
        let bad = BipedConfig { slope_deg: 45.0, ..BipedConfig::default() };
        assert!(Biped::new(bad).is_err());
        let bad = BipedConfig { solver_iterations: 0, ..BipedConfig::default() };
        assert!(Biped::new(bad).is_err());
        let bad = BipedConfig { pgs_iterations: 51, ..BipedConfig::default() };
        assert!(matches!(Biped::new(bad), Err(BipedError::Config(m)) if m.contains("pgs_iterations = 51")));
    }

    #[test]
    fn joint_angles_follow_targets() {
        for cfg in variants() {
            let mut b = Biped::new(cfg.clone()).unwrap();
            let t = [0.2, 0.3, 0.1, 0.2, 0.3, 0.1, 0.0, 0.0, 0.0];
            b.set_targets(&t).unwrap();
            for _ in 0..100 {
                b.step();
            }
            let s = b.state();
            for i in [1, 4] {
                assert!((s.angles[i] - t[i]).abs() < 0.1, "{:?} {:?}: joint {} at {} for target {}", cfg.mode, cfg.joint_kind, JOINTS[i], s.angles[i], t[i]);
            }
            // The reported velocity is the angle's rate: compare with a finite difference.
            b.set_targets(&[0.6, 0.8, 0.1, 0.2, 0.3, 0.1, 0.0, 0.0, 0.0]).unwrap();
            let a0 = b.state().angles[1];
            b.step();
            let s = b.state();
            let fd = (s.angles[1] - a0) / cfg.tick_s();
            assert!((s.velocities[1] - fd).abs() < 0.5 + 0.3 * fd.abs(), "{:?} {:?}: knee rate {} against {fd}", cfg.mode, cfg.joint_kind, s.velocities[1]);
        }
    }

    #[test]
    fn the_free_biped_abducts_its_hips_outward() {
        // Free mode has hip ab/adduction. The right leg is lifted (hip and knee flexed, so its
        // foot leaves the ground) and abducted 0.15 rad: within 0.25 s the angle is within
        // 0.05 rad of it and the right ankle has moved to the right (−Z) of the pelvis. Sagittal
        // mode has no such joint: the angle reads 0 and the ankle stays in its plane.
        for (joint_kind, solver_iterations, pgs_iterations) in [(Joints::Impulse, 2, 4), (Joints::Impulse, 4, 1), (Joints::Multibody, 1, 1)] {
            for mode in [Mode::Free, Mode::Sagittal] {
                let cfg = BipedConfig { mode, joint_kind, solver_iterations, pgs_iterations, ..BipedConfig::default() };
                let mut b = Biped::new(cfg).unwrap();
                // The right ankle's lateral place in the pelvis' frame (the body tips toward the
                // lifted leg meanwhile, so world coordinates would mix in that roll).
                let side = |b: &Biped| {
                    let a = b.state().ankles[0];
                    b.world.bodies[b.pelvis].position().inverse_transform_point(v3(a[0], a[1], a[2])).z as f64
                };
                let z0 = side(&b);
                b.set_targets(&[0.6, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]).unwrap();
                b.set_abduction_targets([0.15, 0.0]).unwrap();
                for _ in 0..25 {
                    b.step();
                }
                let s = b.state();
                let z = side(&b);
                if mode == Mode::Free {
                    assert!((s.abduction[0] - 0.15).abs() < 0.05, "{joint_kind:?}: abduction {:?}", s.abduction);
                    assert!(z < z0 - 0.02, "{joint_kind:?}: right ankle {z0} → {z} m to the left of the pelvis");
                } else {
                    assert_eq!(s.abduction, [0.0; 2]);
                    assert!((z - z0).abs() < 1e-4, "{joint_kind:?}: right ankle {z0} → {z} m to the left of the pelvis");
                }
                assert_eq!(b.abduction_targets(), [0.15, 0.0]);
                assert!(b.set_abduction_targets([f64::NAN, 0.0]).is_err());
            }
        }
    }

    /// Friction solved in every sweep ([`BipedConfig::friction_in_bias_pass`], or no
    /// stabilization pass) holds the planted feet against a yaw push that rapier's default
    /// (friction in its one stabilization sweep a step) lets them slip under: the walker's
    /// weave of sessions 9–12 (docs/walker.md, "Friction in every sweep").
    #[test]
    fn friction_in_every_sweep_holds_the_planted_feet_against_a_yaw_push() {
        // The turn of each foot 10 s after an 80 N·m yaw torque on the pelvis for 0.2 s, on
        // the free biped standing on the experiment's solver (1 iteration × 8 sweeps). Measured:
        // rapier's default 0.09 and 0.12 rad (slipped); friction in every sweep −0.006 and
        // −0.004, no stabilization pass −0.009 and −0.011, as standing unpushed (−0.004 to
        // −0.010); 120 N·m topples every setting.
        let turn = |friction_in_bias_pass, stabilization_iterations| {
            let cfg = BipedConfig {
                mode: Mode::Free,
                joint_kind: Joints::Impulse,
                solver_iterations: 1,
                pgs_iterations: 8,
                friction_in_bias_pass,
                stabilization_iterations,
                ..BipedConfig::default()
            };
            let mut b = Biped::new(cfg).unwrap();
            let heading = |b: &Biped, n: &str| {
                let r = rotation_of(b, n);
                biomim_protocol::physics::heading([r.x, r.y, r.z, r.w].map(f64::from))
            };
            for _ in 0..50 {
                b.step();
            }
            let h0 = [heading(&b, "foot_r"), heading(&b, "foot_l")];
            for k in 0..1000 {
                let p = b.pelvis;
                if k < 20 {
                    b.world.bodies.get_mut(p).unwrap().add_torque(Vector::new(0.0, 80.0, 0.0), true);
                }
                b.step();
                b.world.bodies.get_mut(p).unwrap().reset_torques(true);
            }
            assert!(b.pelvis_height_m() > 0.9, "it stands ({friction_in_bias_pass}, {stabilization_iterations})");
            [heading(&b, "foot_r") - h0[0], heading(&b, "foot_l") - h0[1]]
        };
        let default = turn(false, 1);
        assert!(default.iter().all(|t| *t > 0.05), "rapier's default: the feet slip {default:?}");
        for (fib, stab) in [(true, 1), (false, 0)] {
            let t = turn(fib, stab);
            assert!(t.iter().all(|t| t.abs() < 0.02), "friction in every sweep ({fib}, {stab}): the feet turned {t:?}");
        }
        assert!(friction_in_every_sweep(true, 1) && friction_in_every_sweep(false, 0) && !friction_in_every_sweep(false, 1));
        let bad = BipedConfig { stabilization_iterations: 51, ..BipedConfig::default() };
        assert!(Biped::new(bad).err().expect("51 sweeps refused").to_string().contains("stabilization_iterations = 51"));
    }
}
