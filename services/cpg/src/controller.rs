//! The CPG controller (paper section I: "the fitted CPG parameters are introduced to the bipedal
//! walk simulations, and feedback signals from touch sensors on foot are fed to the variables
//! feed"). Pure: the physics arrives as [`Sensors`], targets leave as angles.
//!
//! # Feedback (after Taga 1991; NOTES.md)
//! With c_j = (normal force of foot j) / (body weight), clipped to [0, 1.5]:
//! - the hip, knee and ankle oscillators of the loaded leg get a feed that pushes their output
//!   toward extension (less flexion): `+g·c_j` on the neuron whose activity *lowers* the joint's
//!   flexion output (the sign of the fitted gain decides which one that is) and `−g·c_j` on the
//!   other. A loaded leg extends and stays in stance longer; an unloaded one swings: the rhythm
//!   entrains to contact timing.
//! - phased (`stance_feed`, beyond the paper; [`StanceFeed::Phased`]): the knee's and ankle's
//!   feed is `p·g·c_j` instead, p turning over with d = min(1, c_other / 0.5), how far the other
//!   foot has taken its half of the body: the knee toward extension in single support and toward
//!   flexion in double support (p = 1 − 2d), the ankle toward dorsiflexion in single support and
//!   plantarflexion in double support (p = 2d − 1), as the gait data's stance (its loading
//!   response and pre-swing flex the knee and plantarflex the ankle, its single support extends
//!   the knee and dorsiflexes the ankle). Taga's rule plantarflexes the loaded ankle through the
//!   whole stance; the default walker's ankle correlates −0.28 / −0.24 with the data's (README,
//!   "The walk against the gait data"). [`StanceFeed::PhasedKnee`]: the knee so, the ankle as
//!   Taga's.
//! - trunk inclination θ (forward positive) feeds both hips with `g_trunk·θ` toward flexion of the
//!   stance hip, which rotates the trunk back up (Taga's posture feedback).
//!
//! # Phase reset (beyond the paper; `phase_reset`, [`PhaseReset`])
//! Under the touch feed the default walker's knees run a quarter of a cycle behind its hips
//! (walk.md's lag: +26 / +22 %), where the network alone keeps them within 4 % of the data's
//! timing (docs/walker.md, "The walk against the gait data"). Phase resetting at foot contact (used on
//! bipeds by e.g. Aoi & Tsuchiya 2005, "Locomotion control of a biped robot using nonlinear
//! oscillators") puts the rhythm back where the contact says it is. Here it is the knee's and ankle's phase against the hip's that is restored: at
//! the warm-up's end one period of the network's own rhythm is recorded (on a copy of it,
//! [`FREE_CYCLE_WINDOW_S`], from one upward crossing of the right hip's mean to the next), and
//! at a leg's event its knee's and ankle's (or the knee's alone) four neurons are set to their
//! state at the recorded tick whose hip is nearest the leg's hip now in (angle, rate), each
//! scaled by the free rhythm's (half range about its centre, largest rate): the hip's phase,
//! read off its loop. Events: touchdown, a foot's load rising to [`SLOPE_SWING_LOAD`] after it
//! was below it; toe-off, its load falling below that after it carried [`SLOPE_PLANT_LOAD`].
//! The hips and the waist keep their state, so the rhythm still entrains through them. A
//! network that does not oscillate alone records no cycle and is never reset.
//! [`PhaseReset::ToeOffKneeRightHip`] reads both legs' phase off the right hip's loop: on
//! session 25's toe-off walker the right hip is at 0.36 rad rising at 0.60 rad/s at the right
//! toe-off (ticks 4–5 of the 69 recorded), the left hip at 0.36 rad nearly still at the left's
//! (0.06 rad/s, ticks 67–1, where the free left knee is at 0.15 rad, extended), so the left
//! knee was set extended at the start of its swing (docs/walker.md, "The phase reset keyed on
//! the right hip").
//! [`PhaseReset::ToeOffKneeSwingStart`] reads no hip: at a leg's toe-off its knee is set to its
//! state at the recorded tick where that knee rises through its mean (the start of its swing
//! flexion; the gait data's knee crosses its mean upward at 58 % of the cycle, toe-off comes near
//! 60 %), a fixed phase of the leg's own rhythm, alike for both legs (as the resets of Aoi &
//! Tsuchiya 2005). Under the right-hip key the left foot lifted late against the right hip and
//! the left knee was set past its flexion (docs/walker.md, "Why the left knee still does not
//! swing under the right-hip key").
//!
//! # Balance (beyond the paper; Yin, Loken & van de Panne 2007, SIMBICON)
//! Playing the fitted human pattern back on position servos falls within one or two steps
//! (measured: 0.7–1.4 s from standing or from the pattern's posture at walking speed), because
//! nothing holds the trunk up or puts the feet where they catch the body. On top of the CPG's
//! targets, with the stance leg's share of the load w_j = c_j / (c_r + c_l):
//! - torso servo: the stance hip's target is blended (by w_j) toward θ_hip − k_t(φ − φ_lean)
//!   − k_d φ̇ (φ the pelvis pitch, forward positive), so the hip's servo torque holds the trunk at
//!   the lean; the swing hip's pattern is taken against the vertical (target − φ);
//! - foot placement: the unloaded leg's hip flexes by c_d·d + c_v·v (d how far the pelvis is
//!   ahead of the stance ankle, v its forward speed);
//! - the posture reflex (older, additive): stance hip target − g·φ·c_j.
//! Balance is not a feed into the oscillators and stays on when the touch feedback is off.
//!
//! # Coronal balance (free mode; beyond the paper, SIMBICON's coronal half)
//! The network drives no hip ab/adduction; the free biped has it, and these two rules drive it
//! (outward positive, both legs), with φ the pelvis roll (left side down positive) and w_j as above:
//! - stance: the hip's target is its measured angle + s_j·(k_r·φ + k_d·φ̇) (s_r = +1, s_l = −1),
//!   so its servo rolls the pelvis level over the stance foot;
//! - swing: the leg held vertical in the world (−s_j·φ) plus lateral foot placement
//!   c_ld·d_j + c_lv·v_j, d_j how far the pelvis has moved toward leg j's side from the stance
//!   ankle beyond where it was at the start, v_j its speed that way.
//! Lateral quantities are in the world frame (the walk is along +X), or with `heading_frame` in
//! the pelvis' heading frame.
//!
//! # Heading servo (free mode with hip rotation; beyond the paper)
//! Without a hip rotation joint the pelvis' yaw is the stance foot's, and nothing turns the
//! walker back when its feet slip round: the default walker's heading swung over 108° in its
//! 60 s (`walk.md`, "heading range"), where the gait data's pelvis rotates over 8.9° within a
//! stride (`walk.md`'s "pelvis rotation" is that figure of a walk). A biped with hip rotation
//! (`hip_rotation`; external positive, so a foot's heading is ψ + s_j·r_j with s_r = +1,
//! s_l = −1) gets, with ψ the pelvis' heading (toward −Z positive) and the wanted heading
//! ψ* = clamp(k_s·z, ±[`MAX_STEER_RAD`]) (z the pelvis' offset from the walk's line, +Z
//! positive: steering back onto the line), and w_j as above:
//! - stance: the hip's target is s_j·(φ_j − ψ_j*) + s_j·k_ψ̇·ψ̇, φ_j the stance foot's heading
//!   when it was planted (ψ + s_j·r_j at the tick its load share rose past one half) and
//!   ψ_j* = φ_j + k_ψ·(ψ* − φ_j): the servo turns the pelvis on the planted foot from the
//!   foot's heading toward ψ* (k_ψ = 1: all the way);
//! - swing: s_j·k_ψ·(ψ* − ψ), so the foot lands facing ψ* (k_ψ = 1: all the way; gains over 1
//!   act as 1 on both legs, the rest of k_ψ is unused);
//! Why the planted heading and not the measured angle: a target of "measured r_j + a
//! correction" leaves the stance leg's rotation without a spring; measured (`biomim walk
//! --heading-servo 1,0,0 --trace`), the stance foot then spun on the ground (its heading
//! −0.44 → 1.58 rad in 0.2 s, the hip's yaw torque above what the sole's friction holds) and
//! the target followed it round: the walker fell at 1.7 s.
//! k_ψ = 0 (the default) leaves the rotation targets at 0.
//!
//! # Slope (beyond the paper)
//! The balance layer holds one lean φ_lean whatever the ground, and walkers tuned on ±3–5°
//! pitch over going down steeper ground (README: the default walker's trunk tilt peaks at 25°
//! on the flat, 28–36° on −5°, 45° within 6 s on −6° as it speeds up). The slope lean
//! (`slope_lean`, k_γ) moves the torso servo's lean with the slope the walker senses:
//! φ_lean + k_γ·γ̂, with γ̂ the slope between the last two footholds of the foot put down
//! last: a foothold is where a foot's ankle is when, after a swing (its load under
//! [`SLOPE_SWING_LOAD`]), it carries [`SLOPE_PLANT_LOAD`]; γ̂ = atan(Δy / Δx), Δy its height
//! above the same foot's foothold a stride before and Δx how far ahead of it along the pelvis'
//! heading (at least [`SLOPE_MIN_STRIDE_M`]; within ±[`SLOPE_MAX_RAD`]; 0 until each foot's
//! third foothold, the first being the start's). One foot against itself, a stride apart,
//! because the walkers limp: when each foot of the ±5° walker takes over the load its left
//! ankle is 0.15–0.20 m above flat ground, its right 0.07–0.11 m, so one foot against the
//! other read 4–13° up and down by turns.
//! Measured on flat ground (the ±5° walker, 60 s): every reading within 1.2° after the first
//! three, those within 2.3°; on −3° from 2 m on, −1.4° to −4.5° after the first three. A first
//! version took the slope from the pelvis' path (its vertical against its forward speed through
//! a 1 s low-pass): measured (`biomim walk --slope-lean`), on flat ground, where a sound sense
//! reads about 0, it felled the ±5° walker within 1.2 s at k_γ = 3 and within 5.5 s at 2.
//!
//! Waist: the CPG's waist outputs are pelvis angles in the data; the biped's waist hinges sit
//! between pelvis and upper body, so they get the oscillating part with the opposite sign
//! (the upper body counter-rotates to stay upright): target = −a·(θ − θ̄), a the amplitude
//! scale and θ̄ the pattern's centre, the midpoint of its range over the second half of the
//! warm-up (`offset` without a warm-up). The centre is not `offset`: θ = gain·(y_e − y_f) +
//! offset, and an asymmetric pair's y_e − y_f does not average 0. Measured (`biomim walk
//! --trace`): with −a·(θ − offset) the waist rotation's target sat at 1.4 to 1.8 rad in the
//! committed run's walk, and 1.6 to 2.1 rad in a free-mode run's, beyond the ±30° limit: the
//! free biped's upper body was held at its +30° rotation limit from 0.5 s on (90 % of that walk).

use crate::biped::{BipedCpg, BipedError, GAIN, JOINTS};
use biomim_protocol::ga::{EvalSettings, PhaseReset, ResetKey, StanceFeed, Structure};

/// Feedback gains (dimensionless: feed per unit body-weight load, per rad of trunk tilt).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feedback {
    pub enabled: bool,
    pub hip: f64,
    pub knee: f64,
    pub ankle: f64,
    pub trunk: f64,
    /// Posture reflex, rad of stance-hip target per rad of forward lean (0: off). Not a CPG
    /// feed: it bends the loaded leg's hip target back, the way a hip strategy holds the trunk.
    #[serde(default)]
    pub posture: f64,
    /// Scales the oscillating part of every target (1: the fitted amplitude).
    #[serde(default = "biomim_protocol::ga::unit_factor")]
    pub amplitude: f64,
    /// Pitch damping, rad of stance-hip target per rad/s of forward pitching: of the torso servo
    /// when `torso` ≠ 0, else of the posture reflex.
    #[serde(default)]
    pub posture_rate: f64,
    /// Foot placement (SIMBICON, Yin, Loken & van de Panne 2007: θ_swing = θ_d + c_d·d + c_v·v):
    /// rad of swing-hip flexion per m the pelvis is ahead of the stance ankle, and per m/s of
    /// forward speed. A body that runs ahead puts its next foot further forward, and catches
    /// itself. Not in the paper: its walker had no balance beyond the touch feed.
    #[serde(default)]
    pub place_d: f64,
    /// Torso servo in the world frame (SIMBICON): the stance hip's target becomes its measured
    /// angle − torso·pitch − posture_rate·pitch rate, blended in by the stance leg's share of the
    /// load; the swing hip's pattern is taken against the vertical instead of the pelvis
    /// (− pitch). 0: off, the CPG's hip pattern is used as fitted.
    #[serde(default)]
    pub torso: f64,
    /// The pitch the torso servo holds, rad forward (SIMBICON's torso lean: leaning walks on).
    #[serde(default)]
    pub lean: f64,
    #[serde(default)]
    pub place_v: f64,
    /// Coronal balance (free mode): stance-hip roll servo, rad of ab/adduction per rad of pelvis
    /// roll (0: off, the ab/adduction targets stay 0); its damping is `posture_rate`.
    #[serde(default)]
    pub roll: f64,
    /// Lateral foot placement, rad of swing-hip abduction per m the pelvis has moved toward the
    /// swing side, and per m/s of speed that way.
    #[serde(default)]
    pub place_lat_d: f64,
    #[serde(default)]
    pub place_lat_v: f64,
    /// Scales the waist obliquity's and rotation's oscillation on top of `amplitude` (free
    /// mode; sagittal mode welds those hinges; 1: as fitted). The fitted rotation pattern drifts
    /// under the feed: with 1 it held the free walker's upper body at its ±30° rotation limit.
    #[serde(default = "biomim_protocol::ga::unit_factor")]
    pub waist: f64,
    /// Scales the knees' oscillation on top of `amplitude` (a step-(vi) gene with
    /// `walk.knee_genes`; 1: as `amplitude` alone, every walker before the gene). Absent from
    /// every file before it.
    #[serde(default = "biomim_protocol::ga::unit_factor", skip_serializing_if = "biomim_protocol::ga::is_unit_factor")]
    pub knee_amplitude: f64,
    /// Rad added to both knees' targets after the scaling (flexion positive; 0: none, every
    /// walker before it). Not a gene: `biomim walk --knees A,S,OFFSET_DEG` sets it by hand, to
    /// ask whether knees whose targets run into the knee's 0° limit walk with them raised.
    /// Absent from every file before it.
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub knee_offset: f64,
    /// Measure the balance layer's distances, speeds, pitch and roll in the pelvis' heading
    /// frame (its yaw taken out) rather than the world's (free mode; absent: the world's, as
    /// every run before this option). The free walkers' pelvis faces 0.2–0.4 rad off the walk's
    /// +X for most of a walk (`biomim walk RUN --trace`), so world-frame "ahead" and "lateral"
    /// mix the two.
    #[serde(default)]
    pub heading_frame: bool,
    /// Heading servo (free mode with hip rotation; module docs): k_ψ, how much of the way from
    /// the planted foot's heading (stance) or the pelvis' (swing) to the wanted one the hips
    /// turn, 0 to 1 (0: off, the rotation targets stay 0; more acts as 1); k_ψ̇, rad of stance-hip
    /// rotation per rad/s of turning; k_s, rad of wanted heading per m off the walk's line.
    /// Absent from every file before the joint.
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub yaw: f64,
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub yaw_rate: f64,
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub steer: f64,
    /// Slope lean (beyond the paper; module docs, "Slope"): rad of the torso servo's lean per
    /// rad of the ground's slope as the walker senses it, uphill positive, so that it leans back
    /// going downhill (0: off, the lean fixed whatever the ground, every walker before it). Not
    /// a gene: the config's `walk.slope_lean`. Absent from every file before it.
    #[serde(default, skip_serializing_if = "biomim_protocol::ga::is_zero")]
    pub slope_lean: f64,
    /// The touch feed's rule at the loaded knee and ankle (module docs, "Feedback"): Taga's
    /// extension through the stance, or phased by support. Not a gene: the config's
    /// `walk.stance_feed`. Absent from every file before it.
    #[serde(default, skip_serializing_if = "StanceFeed::is_extend")]
    pub stance_feed: StanceFeed,
    /// When each leg's knee and ankle oscillators are set back in step with its hip (module
    /// docs, "Phase reset"). Not a gene: the config's `walk.phase_reset`. Absent from every file
    /// before it.
    #[serde(default, skip_serializing_if = "PhaseReset::is_none")]
    pub phase_reset: PhaseReset,
}

/// With [`StanceFeed::Phased`], a leg is in double support once the other foot carries this
/// much, body weights (half the body, as [`SLOPE_PLANT_LOAD`]); the knee's and ankle's feed
/// turns over linearly from single support (the other foot unloaded) to it.
pub const PHASED_DOUBLE_SUPPORT_LOAD: f64 = 0.5;

/// How long the phase reset's record of the network's own rhythm runs, s: several periods of
/// every rhythm fitted so far (0.69–1.0 s; README), of which the last whole one is kept.
pub const FREE_CYCLE_WINDOW_S: f64 = 5.0;

/// The least forward distance between two footholds of a foot, m, that the slope sense takes a
/// slope from (strides are about 1.1 m, README; a foot put down again near where it was, as
/// when stepping on the spot, gives no slope).
pub const SLOPE_MIN_STRIDE_M: f64 = 0.2;

/// A foot carrying less than this, body weights, is in the air (swinging).
pub const SLOPE_SWING_LOAD: f64 = 0.05;

/// A foot put down after a swing makes a foothold once it carries this much, body weights (half
/// the body: it has taken over the stance).
pub const SLOPE_PLANT_LOAD: f64 = 0.5;

/// The most the slope sense reads, rad (30°, the steepest ground a config may ask for:
/// `biomim_protocol::ga::check_slope_deg`).
pub const SLOPE_MAX_RAD: f64 = std::f64::consts::FRAC_PI_6;

/// The most the heading servo turns away from the walk's line to steer back onto it, rad (about
/// 17°: a walker 1 m off the line at k_s = 0.3 heads back at 0.3 rad).
pub const MAX_STEER_RAD: f64 = 0.3;

impl Default for Feedback {
    fn default() -> Self {
        Self {
            enabled: true,
            hip: 0.6,
            knee: 0.3,
            ankle: 0.3,
            trunk: 1.0,
            posture: 0.0,
            amplitude: 1.0,
            posture_rate: 0.0,
            place_d: 0.0,
            place_v: 0.0,
            torso: 0.0,
            lean: 0.0,
            roll: 0.0,
            place_lat_d: 0.0,
            place_lat_v: 0.0,
            waist: 1.0,
            knee_amplitude: 1.0,
            knee_offset: 0.0,
            heading_frame: false,
            yaw: 0.0,
            yaw_rate: 0.0,
            steer: 0.0,
            slope_lean: 0.0,
            stance_feed: StanceFeed::Extend,
            phase_reset: PhaseReset::None,
        }
    }
}

/// What the controller needs from the plant each tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sensors {
    /// Normal force on the right and left foot, in body weights.
    pub load: [f64; 2],
    /// Trunk inclination, rad, forward positive.
    pub trunk_pitch: f64,
    /// Forward speed of the pelvis, m/s.
    pub forward_speed: f64,
    /// How far the pelvis is ahead of the right and the left ankle, m (along the walk).
    pub ahead: [f64; 2],
    /// Measured right and left hip flexion, rad.
    pub hip_angles: [f64; 2],
    /// Pelvis roll, rad, left side down positive (free mode; 0 in sagittal mode).
    pub roll: f64,
    /// Measured right and left hip ab/adduction, rad, outward positive.
    pub abduction: [f64; 2],
    /// For the right and the left leg: how far the pelvis is toward that leg's side from the
    /// other leg's ankle, m.
    pub lateral: [f64; 2],
    /// Pelvis speed to the right and to the left, m/s (one is minus the other).
    pub lateral_speed: [f64; 2],
    /// Pelvis heading ψ, rad, toward −Z positive (`biomim_protocol::physics::heading`; the world's,
    /// whatever the frame of the rest), and its offset from the walk's line, m, +Z positive.
    pub heading: f64,
    pub sideways: f64,
    /// Measured right and left hip rotation, rad, external positive (0 without the joint).
    pub rotation: [f64; 2],
    /// Right and left ankle positions, m, world frame (+Y up; the slope sense's footholds).
    pub ankles: [[f64; 3]; 2],
}

pub struct CpgController {
    pub cpg: BipedCpg,
    pub feedback: Feedback,
    dt: f64,
    /// Sign of each joint's gain (which neuron raises the flexion output).
    gain_sign: [f64; 9],
    offset: [f64; 9],
    /// Centre of each waist joint's pattern θ̄ (module docs: Waist).
    waist_center: [f64; 3],
    out: [f64; 9],
    /// The previous tick's pitch (for its rate), none before the first tick.
    last_pitch: Option<f64>,
    last_roll: Option<f64>,
    /// `lateral` at the first tick (both feet under the hips): the placement's zero.
    lateral0: Option<[f64; 2]>,
    abduction: [f64; 2],
    last_heading: Option<f64>,
    rotation: [f64; 2],
    /// Each foot's heading when it was planted (the heading servo's φ_j), none while it swings.
    planted: [Option<f64>; 2],
    /// Where each foot's ankle was at its last foothold (put down after a swing: the slope
    /// sense's), meaningful from its first; kept while it swings.
    foothold: [[f64; 3]; 2],
    /// The slope the sense last read, rad, uphill positive (0 until a foot's third foothold).
    slope: f64,
    /// Whether each foot has been in the air (its load below [`SLOPE_SWING_LOAD`]) since its
    /// last foothold.
    swung: [bool; 2],
    /// Footholds of each foot so far.
    footholds: [u32; 2],
    /// One period of the network's own rhythm, for the phase reset (empty without one, or when
    /// the network does not oscillate alone).
    free_cycle: Vec<CycleSample>,
    /// Each hip's pattern over `free_cycle`: its centre, half range and largest rate (the phase
    /// estimate's scales).
    hip_scale: [[f64; 3]; 2],
    /// Where each knee's swing flexion starts in `free_cycle` (the first tick, going round, at
    /// which it rises through its mean), right and left; None when a knee does not
    /// ([`PhaseReset::ToeOffKneeSwingStart`]).
    swing_start: Option<[usize; 2]>,
    /// Whether each foot has been off the ground since its last touchdown, and has carried the
    /// body since its last toe-off (the phase reset's events).
    airborne: [bool; 2],
    carried: [bool; 2],
    /// Phase resets so far, right and left.
    resets: [u32; 2],
}

/// One tick of the network's own rhythm: the hips' outputs and rates, and every neuron's state.
#[derive(Debug, Clone)]
struct CycleSample {
    hip: [f64; 2],
    hip_rate: [f64; 2],
    /// The knees' angles, right and left ([`PhaseReset::ToeOffKneeSwingStart`]).
    knee: [f64; 2],
    u: Vec<f64>,
    v: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    #[error(transparent)]
    Network(#[from] BipedError),
    #[error("sensor value {what} = {value} is not finite")]
    Sensor { what: &'static str, value: f64 },
}

impl CpgController {
    /// A controller for the whole nine-joint network from a full parameter vector.
    pub fn new(params: &[f64], structure: &Structure, settings: &EvalSettings, feedback: Feedback) -> Result<Self, BipedError> {
        let joints: Vec<usize> = (0..JOINTS.len()).collect();
        let cpg = BipedCpg::new(params, &joints, structure, settings)?;
        let mut gain_sign = [1.0; 9];
        let mut offset = [0.0; 9];
        for k in 0..9 {
            gain_sign[k] = if params[crate::biped::osc_slot(k, GAIN)] >= 0.0 { 1.0 } else { -1.0 };
            offset[k] = params[crate::biped::osc_slot(k, crate::biped::OFFSET)];
        }
        let waist_center = crate::biped::WAIST.map(|k| offset[k]);
        Ok(Self {
            cpg,
            feedback,
            dt: settings.dt_s,
            gain_sign,
            offset,
            waist_center,
            out: [0.0; 9],
            last_pitch: None,
            last_roll: None,
            lateral0: None,
            abduction: [0.0; 2],
            last_heading: None,
            rotation: [0.0; 2],
            planted: [None; 2],
            foothold: [[0.0; 3]; 2],
            slope: 0.0,
            swung: [false; 2],
            footholds: [0; 2],
            free_cycle: Vec::new(),
            hip_scale: [[0.0; 3]; 2],
            swing_start: None,
            airborne: [false; 2],
            carried: [false; 2],
            resets: [0; 2],
        })
    }

    /// Sets feed from the sensors, steps the network by dt, returns the joint targets (rad, the
    /// biped's joint convention).
    pub fn tick(&mut self, s: &Sensors) -> Result<[f64; 9], ControllerError> {
        let checked = [
            ("load[0]", s.load[0]),
            ("load[1]", s.load[1]),
            ("trunk_pitch", s.trunk_pitch),
            ("forward_speed", s.forward_speed),
            ("ahead[0]", s.ahead[0]),
            ("ahead[1]", s.ahead[1]),
            ("hip_angles[0]", s.hip_angles[0]),
            ("hip_angles[1]", s.hip_angles[1]),
            ("roll", s.roll),
            ("abduction[0]", s.abduction[0]),
            ("abduction[1]", s.abduction[1]),
            ("lateral[0]", s.lateral[0]),
            ("lateral[1]", s.lateral[1]),
            ("lateral_speed[0]", s.lateral_speed[0]),
            ("lateral_speed[1]", s.lateral_speed[1]),
            ("heading", s.heading),
            ("sideways", s.sideways),
            ("rotation[0]", s.rotation[0]),
            ("rotation[1]", s.rotation[1]),
            ("ankles[0].x", s.ankles[0][0]),
            ("ankles[0].y", s.ankles[0][1]),
            ("ankles[0].z", s.ankles[0][2]),
            ("ankles[1].x", s.ankles[1][0]),
            ("ankles[1].y", s.ankles[1][1]),
            ("ankles[1].z", s.ankles[1][2]),
        ];
        for (what, v) in checked {
            if !v.is_finite() {
                return Err(ControllerError::Sensor { what, value: v });
            }
        }
        let f = self.feedback;
        let feed = &mut self.cpg.net.feed;
        feed.iter_mut().for_each(|x| *x = 0.0);
        if f.enabled {
            for (leg, joints) in [[0usize, 1, 2], [3, 4, 5]].iter().enumerate() {
                let c = s.load[leg].clamp(0.0, 1.5);
                // +1: toward extension (Taga's), −1: toward flexion, for hip, knee and ankle.
                let phase = match f.stance_feed {
                    StanceFeed::Extend => [1.0; 3],
                    rule => {
                        // d = 0 in single support, 1 in double support (the other foot carries
                        // half the body weight or more; module docs, "Feedback").
                        let d = (s.load[1 - leg] / PHASED_DOUBLE_SUPPORT_LOAD).clamp(0.0, 1.0);
                        let ankle = if rule == StanceFeed::PhasedKnee { 1.0 } else { 2.0 * d - 1.0 };
                        [1.0, 1.0 - 2.0 * d, ankle]
                    }
                };
                for ((&k, g), p) in joints.iter().zip([f.hip, f.knee, f.ankle]).zip(phase) {
                    // Toward extension: raise the neuron that lowers the flexion output (the
                    // data's convention: knee flexion and ankle dorsiflexion positive). Taga's
                    // phase is 1.0 exactly, so its feed is every earlier walker's, bit for bit.
                    let (e, fl) = (2 * k, 2 * k + 1);
                    let toward = g * c * p * self.gain_sign[k];
                    feed[fl] += toward;
                    feed[e] -= toward;
                }
                // Trunk posture: a forward-leaning trunk flexes the stance hip.
                let k = joints[0];
                let t = f.trunk * s.trunk_pitch * c.min(1.0) * self.gain_sign[k];
                feed[2 * k] += t;
                feed[2 * k + 1] -= t;
            }
        }
        let before = self.out;
        self.cpg.net.step(self.dt);
        self.cpg.angles(&mut self.out);
        if !f.phase_reset.is_none() {
            self.phase_reset(s, &before);
        }
        let mut t = self.out;
        for k in 0..9 {
            // The knees' own scale on top (a × 1 is a, so a walker without it keeps its targets
            // bit for bit).
            let a = if k == crate::biped::KNEE_R || k == crate::biped::KNEE_L { f.amplitude * f.knee_amplitude } else { f.amplitude };
            t[k] = self.offset[k] + a * (self.out[k] - self.offset[k]);
        }
        if f.knee_offset != 0.0 {
            t[crate::biped::KNEE_R] += f.knee_offset;
            t[crate::biped::KNEE_L] += f.knee_offset;
        }
        for (i, (k, c)) in crate::biped::WAIST.into_iter().zip(self.waist_center).enumerate() {
            // Tilt, obliquity, rotation: the last two scaled by `waist`.
            let scale = if i == 0 { f.amplitude } else { f.amplitude * f.waist };
            t[k] = -scale * (self.out[k] - c);
        }
        let pitch_rate = self.last_pitch.map_or(0.0, |p| (s.trunk_pitch - p) / self.dt);
        self.last_pitch = Some(s.trunk_pitch);
        // Without the slope lean the sense is not run: nothing else reads it, and the tick's
        // targets stay those of every walker before it, bit for bit.
        let lean = if f.slope_lean != 0.0 { f.lean + f.slope_lean * self.sense_slope(s) } else { f.lean };
        // Balance (torso servo, posture reflex, foot placement) is not a feed into the
        // oscillators: it stays on with the touch feedback off, so that "without feedback" means
        // without the paper's touch feed only.
        if f.torso != 0.0 {
            let total = s.load[0].max(0.0) + s.load[1].max(0.0);
            for (leg, hip) in [0usize, 3].into_iter().enumerate() {
                let w = if total > 1e-3 { s.load[leg].max(0.0) / total } else { 0.0 };
                let stance = s.hip_angles[leg] - f.torso * (s.trunk_pitch - lean) - f.posture_rate * pitch_rate;
                let swing = t[hip] - s.trunk_pitch;
                t[hip] = w * stance + (1.0 - w) * swing;
            }
        }
        {
            for (leg, hip) in [0usize, 3].into_iter().enumerate() {
                let load = s.load[leg].clamp(0.0, 1.0);
                // Stance: the posture reflex holds the trunk up.
                let rate = if f.torso != 0.0 { 0.0 } else { f.posture_rate * pitch_rate };
                t[hip] -= (f.posture * s.trunk_pitch + rate) * load;
                // Swing (fully when unloaded, not at all from half the body weight on): the foot
                // goes where it catches the body, measured from the other (stance) ankle.
                let swing = (1.0 - 2.0 * s.load[leg]).clamp(0.0, 1.0);
                t[hip] += swing * (f.place_d * s.ahead[1 - leg] + f.place_v * s.forward_speed);
            }
        }
        self.abduction = self.coronal(s);
        self.rotation = self.heading_servo(s);
        Ok(t)
    }

    /// Sets a leg's knee and ankle (or knee alone) to their state in the network's own rhythm at
    /// the hip's phase, at the leg's touchdown or toe-off (module docs, "Phase reset"); `before`
    /// holds the outputs of the tick before.
    fn phase_reset(&mut self, s: &Sensors, before: &[f64; 9]) {
        let rule = self.feedback.phase_reset;
        for leg in 0..2 {
            let load = s.load[leg];
            let touchdown = self.airborne[leg] && load >= SLOPE_SWING_LOAD;
            let toe_off = self.carried[leg] && load < SLOPE_SWING_LOAD;
            if load < SLOPE_SWING_LOAD {
                self.airborne[leg] = true;
                self.carried[leg] = false;
            } else {
                self.airborne[leg] = false;
                self.carried[leg] |= load >= SLOPE_PLANT_LOAD;
            }
            let event = if rule.at_toe_off() { toe_off } else { touchdown };
            if !event || self.free_cycle.is_empty() {
                continue;
            }
            let hip = 3 * leg;
            let tick = match rule.key(leg) {
                ResetKey::Hip(by) => self.tick_at_hip_phase(by, before),
                // A fixed phase of the leg's own rhythm, whatever the hips' (module docs).
                ResetKey::SwingStart => match self.swing_start {
                    Some(ticks) => ticks[leg],
                    None => continue,
                },
            };
            let nearest = &self.free_cycle[tick];
            let (mut u, mut v) = (self.cpg.net.u().to_vec(), self.cpg.net.v().to_vec());
            let joints = if rule.ankle() { hip + 1..hip + 3 } else { hip + 1..hip + 2 };
            for n in 2 * joints.start..2 * joints.end {
                u[n] = nearest.u[n];
                v[n] = nearest.v[n];
            }
            self.cpg.net.set_state(&u, &v);
            self.cpg.angles(&mut self.out);
            self.resets[leg] += 1;
        }
    }

    /// The tick of the recorded free rhythm that hip `by` (0 the right, 1 the left) is at now:
    /// its phase as a point on its normalised (angle, rate) loop, the nearest recorded tick
    /// there (module docs, "Phase reset"); `before` the outputs of the tick before.
    fn tick_at_hip_phase(&self, by: usize, before: &[f64; 9]) -> usize {
        let [centre, half, top] = self.hip_scale[by];
        let key = |angle: f64, rate: f64| ((angle - centre) / half, rate / top);
        let (x, y) = key(self.out[3 * by], (self.out[3 * by] - before[3 * by]) / self.dt);
        let distance = |c: &CycleSample| {
            let (a, b) = key(c.hip[by], c.hip_rate[by]);
            (a - x).powi(2) + (b - y).powi(2)
        };
        (0..self.free_cycle.len()).min_by(|&a, &b| distance(&self.free_cycle[a]).total_cmp(&distance(&self.free_cycle[b]))).expect("a cycle")
    }

    /// Phase resets so far, right and left (module docs, "Phase reset").
    pub fn resets(&self) -> [u32; 2] {
        self.resets
    }

    /// Records one period of the network's own rhythm from its present state (on a copy: the
    /// network's state is left as it is), the last whole one of [`FREE_CYCLE_WINDOW_S`], from
    /// one upward crossing of the right hip's mean to the next; none when the hips do not
    /// cross it twice (a network at rest).
    fn record_free_cycle(&mut self) {
        let mut net = self.cpg.clone();
        let mut out = [0.0; 9];
        net.angles(&mut out);
        let mut rec = Vec::new();
        for _ in 0..(FREE_CYCLE_WINDOW_S / self.dt).round() as usize {
            let prev = out;
            net.net.step(self.dt);
            net.angles(&mut out);
            let rate = |k: usize| (out[k] - prev[k]) / self.dt;
            rec.push(CycleSample { hip: [out[0], out[3]], hip_rate: [rate(0), rate(3)], knee: [out[1], out[4]], u: net.net.u().to_vec(), v: net.net.v().to_vec() });
        }
        let ups = crate::mean_rises(&rec.iter().map(|r| r.hip[0]).collect::<Vec<_>>());
        self.free_cycle = match ups[..] {
            [.., a, b] => rec[a..b].to_vec(),
            _ => Vec::new(),
        };
        for leg in 0..2 {
            let (lo, hi, top) = self
                .free_cycle
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY, 0.0f64), |(lo, hi, top), c| (lo.min(c.hip[leg]), hi.max(c.hip[leg]), top.max(c.hip_rate[leg].abs())));
            if !(hi > lo && top > 0.0) {
                self.free_cycle.clear();
                return;
            }
            self.hip_scale[leg] = [0.5 * (lo + hi), 0.5 * (hi - lo), top];
        }
        let rise = |leg: usize| crate::mean_rise_round(&self.free_cycle.iter().map(|c| c.knee[leg]).collect::<Vec<_>>());
        self.swing_start = rise(0).zip(rise(1)).map(|(r, l)| [r, l]);
    }

    /// The ground's slope between a foot's last two footholds, rad, uphill positive (module
    /// docs, "Slope"), updated when a foot is put down after a swing.
    fn sense_slope(&mut self, s: &Sensors) -> f64 {
        for leg in 0..2 {
            if s.load[leg] < SLOPE_SWING_LOAD {
                self.swung[leg] = true;
            } else if self.swung[leg] && s.load[leg] >= SLOPE_PLANT_LOAD {
                // Put down after a swing: a foothold.
                self.swung[leg] = false;
                let here = s.ankles[leg];
                // A foot's first foothold is the start's (the body is put down on it, in the
                // pattern's posture), no stride of the gait: measured on flat ground (the ±5°
                // walker), the first reading of each foot from it was 8.1° and 6.3° off, the
                // next within 2.3°.
                self.footholds[leg] += 1;
                if self.footholds[leg] >= 3 {
                    let there = self.foothold[leg];
                    // The heading servo's forward axis: (cos ψ, 0, −sin ψ), ψ toward −Z positive.
                    let (sin, cos) = s.heading.sin_cos();
                    let ahead = (here[0] - there[0]) * cos - (here[2] - there[2]) * sin;
                    if ahead >= SLOPE_MIN_STRIDE_M {
                        self.slope = ((here[1] - there[1]) / ahead).atan().clamp(-SLOPE_MAX_RAD, SLOPE_MAX_RAD);
                    }
                }
                self.foothold[leg] = here;
            }
        }
        self.slope
    }

    /// The hip rotation targets of the heading servo (module docs), right and left.
    fn heading_servo(&mut self, s: &Sensors) -> [f64; 2] {
        let f = self.feedback;
        let wrap = biomim_protocol::physics::wrap_angle;
        let turn_rate = self.last_heading.map_or(0.0, |h| wrap(s.heading - h)) / self.dt;
        self.last_heading = Some(s.heading);
        if f.yaw == 0.0 {
            return [0.0; 2];
        }
        let wanted = (f.steer * s.sideways).clamp(-MAX_STEER_RAD, MAX_STEER_RAD);
        let error = wrap(s.heading - wanted);
        let k = f.yaw.min(1.0);
        let total = s.load[0].max(0.0) + s.load[1].max(0.0);
        let mut out = [0.0; 2];
        for (leg, side) in [(0usize, 1.0), (1, -1.0)] {
            let w = if total > 1e-3 { s.load[leg].max(0.0) / total } else { 0.0 };
            // The foot's heading is latched when it takes over the load, and forgotten when it
            // gives it up.
            let foot = s.heading + side * s.rotation[leg];
            let planted = if w > 0.5 {
                *self.planted[leg].get_or_insert(foot)
            } else {
                self.planted[leg] = None;
                foot
            };
            let goal = planted + k * wrap(wanted - planted);
            let stance = side * (wrap(planted - goal) + f.yaw_rate * turn_rate);
            let swing = -side * k * error;
            out[leg] = w * stance + (1.0 - w) * swing;
        }
        out
    }

    /// The hip rotation targets of the last tick (rad, external positive).
    pub fn rotation(&self) -> [f64; 2] {
        self.rotation
    }

    /// The hip ab/adduction targets of the coronal balance (module docs), right and left.
    fn coronal(&mut self, s: &Sensors) -> [f64; 2] {
        let f = self.feedback;
        let roll_rate = self.last_roll.map_or(0.0, |r| (s.roll - r) / self.dt);
        self.last_roll = Some(s.roll);
        let zero = *self.lateral0.get_or_insert(s.lateral);
        if f.roll == 0.0 {
            return [0.0; 2];
        }
        let total = s.load[0].max(0.0) + s.load[1].max(0.0);
        let mut out = [0.0; 2];
        for (leg, side) in [(0usize, 1.0), (1, -1.0)] {
            let w = if total > 1e-3 { s.load[leg].max(0.0) / total } else { 0.0 };
            let stance = s.abduction[leg] + side * (f.roll * s.roll + f.posture_rate * roll_rate);
            let place = f.place_lat_d * (s.lateral[leg] - zero[leg]) + f.place_lat_v * s.lateral_speed[leg];
            let swing = -side * s.roll + place;
            out[leg] = w * stance + (1.0 - w) * swing;
        }
        out
    }

    /// The hip ab/adduction targets of the last tick (rad, outward positive).
    pub fn abduction(&self) -> [f64; 2] {
        self.abduction
    }

    /// Runs the network alone (no feed) for `seconds`, so the walk starts on its limit cycle rather
    /// than in its start-up transient.
    /// The waist patterns' centres θ̄ are taken over its second half (module docs: Waist).
    pub fn warm_up(&mut self, seconds: f64) {
        self.cpg.net.feed.iter_mut().for_each(|x| *x = 0.0);
        let n = (seconds / self.dt).round() as usize;
        let mut range = [(f64::INFINITY, f64::NEG_INFINITY); 3];
        for i in 0..n {
            self.cpg.net.step(self.dt);
            if i >= n / 2 {
                self.cpg.angles(&mut self.out);
                for (r, k) in range.iter_mut().zip(crate::biped::WAIST) {
                    *r = (r.0.min(self.out[k]), r.1.max(self.out[k]));
                }
            }
        }
        if n >= 2 {
            self.waist_center = range.map(|(lo, hi)| 0.5 * (lo + hi));
        }
        // The tick's outputs, so that the first tick's hip rate (the phase reset's) is the
        // network's.
        self.cpg.angles(&mut self.out);
        if !self.feedback.phase_reset.is_none() {
            self.record_free_cycle();
        }
    }

    /// Neuron outputs y_i (for dashboards).
    pub fn outputs(&self) -> Vec<f64> {
        (0..self.cpg.net.len()).map(|i| self.cpg.net.y(i)).collect()
    }
}
