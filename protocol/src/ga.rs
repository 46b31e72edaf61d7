//! Messages of the distributed genetic algorithm (paper section I.C).
//!
//! A coordinator sends [`EvalBatch`]es to the workers' `eval` queryables and gets one
//! [`EvalResult`] per batch; it publishes a [`GenerationReport`] per generation, a [`StepSummary`]
//! per staged step and a [`RunSummary`] at the end. An [`EvalProblem`] carries everything a
//! worker needs (structure, inherited parameters, target curves), so workers hold no state and a
//! worker on another host needs no data files.

use crate::{check_finite, check_id, Message};
use serde::{Deserialize, Serialize};

/// The five staged steps of the paper (section I.C, Fig. 1).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum StepId {
    /// (i) the two hip joints.
    Hips,
    /// (ii) both hips, the knee and the ankle of one (the right) leg.
    OneLeg,
    /// (iii) the lower body, left and right legs sharing parameters (symmetric).
    LowerBody,
    /// (iv) the upper body (waist) and the waist–hip links, the lower body held.
    UpperBody,
    /// (v) the whole network.
    Whole,
    /// (vi), beyond the paper: walk tuning with physics in the loop (feedback gains, motor
    /// gains, posture, tempo, start speed), scored by the distance walked before a fall.
    Walk,
}

impl StepId {
    pub const ALL: [StepId; 5] = [StepId::Hips, StepId::OneLeg, StepId::LowerBody, StepId::UpperBody, StepId::Whole];
    /// The paper's numbering, `i` to `v`.
    pub fn roman(self) -> &'static str {
        match self {
            StepId::Hips => "i",
            StepId::OneLeg => "ii",
            StepId::LowerBody => "iii",
            StepId::UpperBody => "iv",
            StepId::Whole => "v",
            StepId::Walk => "vi",
        }
    }
}

/// Connections among the hip, knee and ankle oscillators of a leg (the step (ii) comparison).
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum LegLinks {
    /// hip → knee → ankle only (the paper's choice after step (ii)).
    Unidirectional,
    /// hip ↔ knee ↔ ankle.
    Bidirectional,
}

/// The network structure options the paper compares.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Hash)]
pub struct Structure {
    /// Self-recurrent connections w_ii (compared in step (i); the paper drops them after).
    pub self_recurrent: bool,
    pub leg_links: LegLinks,
    /// Ours, beyond the paper: step (v) keeps the legs mirrored as step (iii) fits them (each
    /// right-leg slot a gene that also sets its left mirror; the waist's slots free), where the
    /// paper's step (v) frees every slot and lets the two legs' parameters part. Written only
    /// when set, so that every run before it reads and writes as it did.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub symmetric_legs: bool,
}

impl Structure {
    /// The paper's structure after its comparisons: no self-recurrent connections (step (i)),
    /// unidirectional leg links (step (ii)), every parameter free in step (v).
    pub const PAPER: Structure = Structure { self_recurrent: false, leg_links: LegLinks::Unidirectional, symmetric_legs: false };
}

/// One joint's target over one gait cycle: `mean_deg[k]` at phase k / n (heel strike = 0).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct JointTarget {
    /// Network joint name, e.g. `hip_r`, `knee_l`, `waist_tilt`.
    pub joint: String,
    /// Data signal it was taken from, e.g. `hip_flexion` (with the phase shift for the left leg).
    pub signal: String,
    pub mean_deg: Vec<f64>,
    /// Between-subject SD at each sample.
    pub sd_deg: Vec<f64>,
}

/// Target joint angles of every network joint.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TargetSet {
    /// Stride period: one gait cycle in seconds.
    pub period_s: f64,
    pub joints: Vec<JointTarget>,
}

impl TargetSet {
    /// The first joint target taken from the data's `signal` (e.g. `knee_flexion`: the right
    /// knee's, the left's being the same curve half a cycle on), or an error naming it. What
    /// walk.md's comparison and step (vi)'s knee charge set a walk against.
    pub fn signal(&self, signal: &str) -> Result<&JointTarget, String> {
        self.joints.iter().find(|j| j.signal == signal).ok_or_else(|| format!("the gait data have no {signal}"))
    }
}

/// How a network is integrated and scored.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct EvalSettings {
    /// Fixed RK4 step.
    pub dt_s: f64,
    /// Simulated time discarded before scoring.
    pub transient_s: f64,
    /// Gait cycles scored after the transient.
    pub cycles: u32,
    /// Tonic input u0 of equation (1).
    pub u0: f64,
    /// Time constants are `tau_min_s + tau_scale_s·|x|` for the coded value x.
    pub tau_min_s: f64,
    pub tau_scale_s: f64,
}

/// Everything needed to score a genome of one staged step.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EvalProblem {
    pub step: StepId,
    /// The walking trial of step (vi); absent for the fitting steps.
    #[serde(default)]
    pub walk: Option<WalkProblem>,
    /// Bits per gene and the coded range [−range, range] (paper: 12 bits, 6.141).
    pub bits: u32,
    pub range: f64,
    pub structure: Structure,
    /// The full network parameter vector the step starts from; genes overwrite their slots.
    pub base_params: Vec<f64>,
    pub targets: TargetSet,
    pub settings: EvalSettings,
}

impl EvalProblem {
    pub fn check(&self) -> Result<(), String> {
        check_finite("base_params", &self.base_params)?;
        if !(2..=24).contains(&self.bits) {
            return Err(format!("bits = {} must be in 2..=24", self.bits));
        }
        if !(self.range.is_finite() && self.range > 0.0) {
            return Err(format!("range = {} must be finite and > 0", self.range));
        }
        let s = &self.settings;
        let pos = [("dt_s", s.dt_s), ("tau_min_s", s.tau_min_s), ("tau_scale_s", s.tau_scale_s)];
        for (n, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("settings.{n} = {v} must be finite and > 0"));
            }
        }
        if !(s.transient_s.is_finite() && s.transient_s >= 0.0) {
            return Err(format!("settings.transient_s = {} must be finite and >= 0", s.transient_s));
        }
        if !s.u0.is_finite() {
            return Err("settings.u0 is not finite".into());
        }
        match (self.step, &self.walk) {
            (StepId::Walk, Some(w)) => w.check()?,
            (StepId::Walk, None) => return Err("step vi (walk) needs a `walk` trial".into()),
            (_, Some(_)) => return Err(format!("step {} takes no `walk` trial", self.step.roman())),
            _ => {}
        }
        if s.cycles == 0 || s.cycles > 100 {
            return Err(format!("settings.cycles = {} must be in 1..=100", s.cycles));
        }
        let p = self.targets.period_s;
        if !(p.is_finite() && p > 0.05 && p < 100.0) {
            return Err(format!("targets.period_s = {p} must be in (0.05, 100) s"));
        }
        if s.dt_s > p / 8.0 {
            return Err(format!("settings.dt_s = {} is too coarse for a {p} s cycle", s.dt_s));
        }
        let sim = s.transient_s + p * s.cycles as f64;
        if sim / s.dt_s > 1e7 {
            return Err(format!("{sim} s at dt {} is more than 1e7 steps", s.dt_s));
        }
        for j in &self.targets.joints {
            if j.mean_deg.len() < 4 || j.mean_deg.len() != j.sd_deg.len() {
                return Err(format!("target `{}`: {} means and {} SDs (need equal, >= 4)", j.joint, j.mean_deg.len(), j.sd_deg.len()));
            }
            check_finite(&format!("target `{}` mean_deg", j.joint), &j.mean_deg)?;
            check_finite(&format!("target `{}` sd_deg", j.joint), &j.sd_deg)?;
            if j.sd_deg.iter().any(|&x| x <= 0.0) {
                return Err(format!("target `{}` has an SD <= 0", j.joint));
            }
        }
        Ok(())
    }
}

/// How the touch feed acts on the loaded leg's knee and ankle (`walk.stance_feed`; the
/// controller's rule is `biomim_cpg::controller::Feedback::stance_feed`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StanceFeed {
    /// Taga 1991 (NOTES.md): every loaded joint is fed toward extension, the ankle toward
    /// plantarflexion, through the whole stance (every run before the option, hence the default).
    #[default]
    Extend,
    /// The knee and ankle by support phase, from the gait data (the embedded Schwartz 2008 free
    /// speed): in double support (loading response, 0–12 % of the cycle, and pre-swing, 50–62 %)
    /// the knee flexes (5.6° → 19.3° by 12 %, 9.5° → 46.3° from 48 % to 64 %) and the ankle
    /// plantarflexes (to −5.6° at 4 %, −19.8° at 64 %); in single support the knee extends (to
    /// 6.2° at 40 %) and the ankle dorsiflexes (to +11.8° at 44 %). The loaded knee is fed toward
    /// extension and the loaded ankle toward dorsiflexion while the other foot is off the
    /// ground, both the other way while it carries half the body weight or more; the hip as
    /// Taga's.
    Phased,
    /// The knee as [`StanceFeed::Phased`], the ankle as Taga's (toward plantarflexion through
    /// the stance): the ankle's plantarflexing stance feed is what holds the walkers found so
    /// far up (docs/walker.md, "The stance feed phased by support").
    PhasedKnee,
}

impl std::str::FromStr for StanceFeed {
    type Err = String;

    /// The config's and `biomim walk --stance-feed`'s names ([`StanceFeed::NAMED`]).
    fn from_str(s: &str) -> Result<Self, String> {
        parse_named(&Self::NAMED, s, "stance feed")
    }
}

impl std::fmt::Display for StanceFeed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(name_of(&Self::NAMED, self))
    }
}

/// The choice of `named` called `s`, or an error naming `s` and every name (`what` says what
/// the choice is: "stance feed"). A config's, a message's and a flag's names are one table's.
fn parse_named<T: Copy>(named: &[(T, &'static str)], s: &str, what: &str) -> Result<T, String> {
    named.iter().find(|(_, name)| *name == s).map(|&(choice, _)| choice).ok_or_else(|| {
        let names: Vec<String> = named.iter().map(|(_, n)| format!("{n:?}")).collect();
        format!("{s:?} is no {what}: {} or {}", names[..names.len() - 1].join(", "), names[names.len() - 1])
    })
}

fn name_of<T: PartialEq>(named: &[(T, &'static str)], choice: &T) -> &'static str {
    named.iter().find(|(c, _)| c == choice).map_or("?", |(_, name)| name)
}

impl StanceFeed {
    /// Every rule and its name, in configs, messages and on the command line alike (serde's
    /// `snake_case` names; a test holds them equal).
    pub const NAMED: [(StanceFeed, &'static str); 3] = [(StanceFeed::Extend, "extend"), (StanceFeed::Phased, "phased"), (StanceFeed::PhasedKnee, "phased_knee")];

    /// For `skip_serializing_if`: Taga's rule stays out of a message or file, which then reads
    /// as every one written before the option.
    pub fn is_extend(&self) -> bool {
        *self == StanceFeed::Extend
    }
}

/// When the CPG controller sets a leg's knee and ankle oscillators back in step with its hip
/// (`walk.phase_reset`; beyond the paper; the controller's `Feedback::phase_reset`, whose docs
/// say how): at the leg's touchdown, at its toe-off, or never. Phase resetting at foot contact
/// is an established CPG feedback for bipeds (e.g. Aoi & Tsuchiya 2005); here it re-phases the
/// knee and ankle only, to the state they have in the network's own rhythm at the hip's phase,
/// because the default walker's knees run a quarter of a cycle behind its hips under the touch
/// feed while the network alone keeps them in step (docs/walker.md, "The walk against the gait data").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseReset {
    /// Never (every run before the option, hence the default).
    #[default]
    None,
    /// The knee and the ankle, when the foot comes down after a swing.
    Touchdown,
    /// The knee alone, when the foot comes down after a swing.
    TouchdownKnee,
    /// The knee and the ankle, when the foot leaves the ground after carrying the body.
    ToeOff,
    /// The knee alone, when the foot leaves the ground after carrying the body.
    ToeOffKnee,
    /// The knee alone at toe-off, as `ToeOffKnee`, but with both legs' phase read off the right
    /// hip's loop: the left hip oscillator of session 25's toe-off walker reaches the left
    /// toe-off at another point of its rhythm than the right one at the right's (docs/walker.md,
    /// "The phase reset keyed on the right hip").
    ToeOffKneeRightHip,
    /// The knee alone at toe-off, set to where its own swing flexion starts in the network's
    /// rhythm (the knee's upward crossing of its mean in the recorded period; the gait data's knee
    /// crosses its mean upward at 58 % of the cycle, toe-off comes near 60 %), whatever either
    /// hip's phase: one rule alike for both legs, at a fixed phase of the leg's own rhythm, as the
    /// phase resets of Aoi & Tsuchiya 2005 (docs/walker.md, "Why the left knee still does not swing
    /// under the right-hip key").
    ToeOffKneeSwingStart,
}

impl PhaseReset {
    /// Every choice and its name, in configs, messages and on the command line alike (serde's
    /// `snake_case` names; a test holds them equal).
    pub const NAMED: [(PhaseReset, &'static str); 7] = [
        (PhaseReset::None, "none"),
        (PhaseReset::Touchdown, "touchdown"),
        (PhaseReset::TouchdownKnee, "touchdown_knee"),
        (PhaseReset::ToeOff, "toe_off"),
        (PhaseReset::ToeOffKnee, "toe_off_knee"),
        (PhaseReset::ToeOffKneeRightHip, "toe_off_knee_right_hip"),
        (PhaseReset::ToeOffKneeSwingStart, "toe_off_knee_swing_start"),
    ];

    /// For `skip_serializing_if`: no reset stays out of a message or file, which then reads as
    /// every one written before the option.
    pub fn is_none(&self) -> bool {
        *self == PhaseReset::None
    }

    /// Whether the ankle is re-phased with the knee.
    pub fn ankle(&self) -> bool {
        matches!(self, PhaseReset::Touchdown | PhaseReset::ToeOff)
    }

    /// Whether the reset comes at toe-off (else at touchdown, or never).
    pub fn at_toe_off(&self) -> bool {
        matches!(self, PhaseReset::ToeOff | PhaseReset::ToeOffKnee | PhaseReset::ToeOffKneeRightHip | PhaseReset::ToeOffKneeSwingStart)
    }

    /// What `leg`'s reset (0 the right, 1 the left) reads to find the state it sets: a hip's
    /// phase (the leg's own, or the right's for both legs), or none (a fixed phase of the
    /// leg's own rhythm).
    pub fn key(&self, leg: usize) -> ResetKey {
        match self {
            PhaseReset::ToeOffKneeRightHip => ResetKey::Hip(0),
            PhaseReset::ToeOffKneeSwingStart => ResetKey::SwingStart,
            _ => ResetKey::Hip(leg),
        }
    }
}

/// What a phase reset reads ([`PhaseReset::key`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResetKey {
    /// The phase of this hip (0 the right, 1 the left) on its (angle, rate) loop.
    Hip(usize),
    /// No hip: the recorded tick where the leg's own knee rises through its mean.
    SwingStart,
}

impl std::str::FromStr for PhaseReset {
    type Err = String;

    /// The config's and `biomim walk --phase-reset`'s names ([`PhaseReset::NAMED`]).
    fn from_str(s: &str) -> Result<Self, String> {
        parse_named(&Self::NAMED, s, "phase reset")
    }
}

impl std::fmt::Display for PhaseReset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(name_of(&Self::NAMED, self))
    }
}

/// The trial a step (vi) genome is scored on.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct WalkProblem {
    /// Simulated seconds per trial.
    pub trial_s: f64,
    /// `true`: the pelvis held to the sagittal plane (boom); `false`: the free 3-D biped.
    pub sagittal: bool,
    pub slope_deg: f64,
    pub friction: f64,
    /// The CPG runs alone this long before the walk.
    pub warm_up_s: f64,
    /// Trials per evaluation, at start speeds spread ±2 % around the tuned one (1: the tuned
    /// speed only). The score is their mean: a walk that survives only its one nominal
    /// trajectory does not win.
    #[serde(default = "one_replica")]
    pub replicas: u32,
    /// The biped's joints and rapier's solver iterations per physics step (absent: impulse
    /// joints and 4 iterations, what runs made before these options used).
    #[serde(default)]
    pub joints: crate::physics::Joints,
    #[serde(default = "four_iterations")]
    pub solver_iterations: u32,
    /// rapier's projected Gauss–Seidel sweeps within each solver iteration (absent: 1, rapier's
    /// default and what runs made before this option used). Sweeps are cheaper than iterations:
    /// impulse joints on 1 iteration × 8 sweeps or 2 × 4 stand still, where 4 × 1 topple.
    #[serde(default = "one_iteration")]
    pub pgs_iterations: u32,
    /// rapier's friction in every biased sweep (`BipedConfig::friction_in_bias_pass`; absent:
    /// false, every run before the option) and its stabilization sweeps per iteration (absent: 1).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub friction_in_bias_pass: bool,
    #[serde(default = "one_iteration", skip_serializing_if = "is_one")]
    pub stabilization_iterations: u32,
    /// Two more trials per evaluation, walking onto slopes of −this and +this degrees from 2 m
    /// on (as the walking experiment's slope sweep does), at the tuned start speed (absent or 0:
    /// none). A gait tuned on flat ground alone fell within a second of every slope.
    #[serde(default)]
    pub slope_replicas_deg: f64,
    /// The flat replicas' start speeds drawn anew each generation, uniform over ±2 % of the
    /// tuned one, instead of the fixed −2 %, …, +2 % (absent: fixed). Every genome of a
    /// generation walks the same draw, and the elites are scored again on it. Measured: on fixed
    /// replicas the free biped's best genome walked 60 s from exactly −2 % and +2 % and fell
    /// within 2.6–21.9 s from 25 start speeds between and around them, some 0.02 % off: the GA
    /// had memorised the trials it was scored on.
    #[serde(default)]
    pub fresh_trials: bool,
    /// The generation's draw (set by the coordinator from the seed, the step and the
    /// generation; 0 with fixed replicas). Part of the problem, so any worker scores a genome
    /// the same.
    #[serde(default)]
    pub draw: u64,
    /// The controller's balance layer measures in the pelvis' heading frame
    /// (`Feedback::heading_frame`; absent: the world's).
    #[serde(default)]
    pub heading_frame: bool,
    /// Half the ground's width across the walk, m (`BipedConfig::ground_half_width_m`; absent:
    /// 20, the 40 m wide world of every run before this option). A walk that drifts this far
    /// sideways steps off the edge and falls.
    #[serde(default = "forty_metre_ground")]
    pub ground_half_width_m: f64,
    /// The free biped has hip rotation joints and the controller a heading servo, whose gains
    /// are three more step-(vi) genes (absent or false: neither, every run before the option).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub hip_rotation: bool,
    /// Credit a trial that ends upright loses per radian its pelvis' heading swung over it (the
    /// range of `TrialMetrics::heading_range_rad`), at most its completion credit, m/rad
    /// (`biomim_ga::walking::trial_credit`; absent or 0: none, every run before the option).
    /// Distance is credited only up to 1 m a stride, so without it a walker that weaves loses
    /// nothing by it: session 13's default walker swung 75° in 60 s, its stance feet turning
    /// 10–18° a step (README).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub heading_m_per_rad: f64,
    /// Credit every trial loses per metre its pelvis strayed from its line at most (the
    /// largest sideways offset, `TrialMetrics::sideways_max_m`), m/m, the trial's credit floored
    /// at 0 (`biomim_ga::walking::trial_credit`; absent or 0: none, every run before the option).
    /// The heading term alone bred walkers that kept their heading but not their line (one held
    /// it within 28–42° from 11 starts and drifted 13.5–26.3 m sideways in 60 s; README, session 14).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub path_m_per_m: f64,
    /// Credit a trial that ends upright loses as its knees walk unlike the gait data's, m: K ·
    /// (1 − r̄)/2, r̄ the mean over both knees of the correlation of the knee's mean gait cycle
    /// from 10 s on with the data's (walk.md's figure), the heading's and this charge together
    /// at most its completion credit (`biomim_ga::walking::trial_credit_with_knees`; absent or
    /// 0: none, every run before the option). Nothing else in the score asks for human angles:
    /// every walker found without it walks stiff-kneed, its knees correlating 0.01–0.13 with
    /// the data's (docs/walker.md, "The walk against the gait data").
    #[serde(default, skip_serializing_if = "is_zero")]
    pub knee_shape_m: f64,
    /// Step (vi): a trial that ends upright loses up to this much credit, m, as its knees swing
    /// through another range than the gait data's: G · ḡ, ḡ the mean over both knees of |R − R_d|
    /// / R_d at most 1 (`biomim_ga::walking::trial_credit_with_knees`; absent or 0: none, every
    /// run before the option). The shape's charge is blind to the knees' height.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub knee_range_m: f64,
    /// Step (vi) has two genes more, the knees' own: the amplitude of their targets' oscillation
    /// and their joints' stiffness, each × exp(x/6) on top of the shared amplitude and stiffness
    /// genes (`biomim_ga::walking::WalkTuning`; absent or false: neither, the genome of every run
    /// before the option). The shared genes move every joint alike, and with them every walker's
    /// knees swung 24–28° against the data's 55° whatever the knees' charge
    /// (docs/walker.md, "A charge on the knees' range").
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub knee_genes: bool,
    /// The controller's slope lean, rad of lean per rad of sensed slope (`Feedback::slope_lean`;
    /// absent or 0: none, every run before the option). Not a gene: every genome walks with it.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub slope_lean: f64,
    /// The touch feed's rule at the loaded knee and ankle ([`StanceFeed`]; absent: Taga's, every
    /// run before the option). Not a gene: every genome walks with it.
    #[serde(default, skip_serializing_if = "StanceFeed::is_extend")]
    pub stance_feed: StanceFeed,
    /// When the controller re-phases each leg's knee and ankle to its hip ([`PhaseReset`];
    /// absent: never, every run before the option). Not a gene: every genome walks with it.
    #[serde(default, skip_serializing_if = "PhaseReset::is_none")]
    pub phase_reset: PhaseReset,
    /// This many more trials per evaluation, at the tuned start speed onto slopes from 2 m on
    /// whose angles are drawn from the generation's draw (`walk.fresh_trials`, needed):
    /// alternately down and up, each steepness uniform over (0, `slope_replicas_deg`]
    /// (`biomim_ga::walking::drawn_slopes`; absent or 0: none, every run before the option).
    /// Scored on flat ground and the two ends of the sweep alone, session 20's GA bred walkers
    /// that walked ∓6° and fell on −4°, −1° and +1° (docs/walker.md, "The heading servo's gains").
    #[serde(default, skip_serializing_if = "is_zero_u32")]
    pub drawn_slopes: u32,
}

/// For `skip_serializing_if`: a count at its default of 0 stays out of the message.
pub fn is_zero_u32(n: &u32) -> bool {
    *n == 0
}

/// For `skip_serializing_if`: a weight at its default of 0 stays out of the message.
pub fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// For `serde(default)`: a scale factor absent from a file is 1 (as fitted, or as tuned).
pub fn unit_factor() -> f64 {
    1.0
}

/// For `skip_serializing_if`: a scale factor at its default of 1 stays out of the file, so that
/// a file of a walker without it reads as before, byte for byte.
pub fn is_unit_factor(x: &f64) -> bool {
    *x == 1.0
}

/// Checks the heading range's weight in step (vi)'s credit, m/rad (the config key and the
/// problem's field alike); `what` names it in the error.
pub fn check_heading_weight(what: &str, w: f64) -> Result<(), String> {
    check_credit_weight(what, w, "m/rad")
}

/// Checks the path's weight in step (vi)'s credit, m of credit per m off the line (the config
/// key and the problem's field alike); `what` names it in the error.
pub fn check_path_weight(what: &str, w: f64) -> Result<(), String> {
    check_credit_weight(what, w, "m/m")
}

/// Checks a knee charge's weight in step (vi)'s credit, m: the knees' shape's and their
/// range's (the config key and the problem's field alike); `what` names it in the error.
pub fn check_knee_weight(what: &str, w: f64) -> Result<(), String> {
    check_credit_weight(what, w, "m")
}

fn check_credit_weight(what: &str, w: f64, unit: &str) -> Result<(), String> {
    if w.is_finite() && (0.0..=100.0).contains(&w) {
        Ok(())
    } else {
        Err(format!("{what} = {w} must be in [0, 100] {unit}"))
    }
}

/// Checks the slope lean, rad of lean per rad of sensed slope (the config key, the problem's
/// field and `biomim walk --slope-lean` alike); `what` names it in the error. Within ±5: at 5
/// the steepest slope a config may ask for (30°) would lean the trunk by 150°.
pub fn check_slope_lean(what: &str, k: f64) -> Result<(), String> {
    if k.is_finite() && k.abs() <= 5.0 {
        Ok(())
    } else {
        Err(format!("{what} = {k} must be in [-5, 5]"))
    }
}

/// Most slope trials an evaluation may draw (`WalkProblem::drawn_slopes`, the config's
/// `walk.ga_drawn_slopes` and `walk.ga_pick_drawn_slopes`): as many as its flat trials may be
/// (`WalkProblem::REPLICAS_MAX`), so an evaluation walks at most 64 + 2 + 64 trials.
pub const DRAWN_SLOPES_MAX: u32 = WalkProblem::REPLICAS_MAX;

/// Checks a count of drawn slope trials (the config keys and the problem's field alike); `what`
/// names it in the error. They are drawn within the step's slope angle, so they need one.
pub fn check_drawn_slopes(what: &str, n: u32, slope_deg: f64) -> Result<(), String> {
    if n > DRAWN_SLOPES_MAX {
        return Err(format!("{what} = {n} must be in 0..={DRAWN_SLOPES_MAX}"));
    }
    if n > 0 && !(slope_deg > 0.0) {
        return Err(format!("{what} = {n} needs a slope angle to draw within (walk.ga_slope_deg > 0; it is {slope_deg})"));
    }
    Ok(())
}

/// Half the width of the ground of the runs made before `ground_half_width_m` existed, m.
pub fn forty_metre_ground() -> f64 {
    20.0
}

/// Checks a ground slope, degrees (uphill positive): finite and within ±30° (the biped's bound:
/// `BipedConfig::check` in sim/biped calls this), so that a config or flag is refused when it is read
/// rather than when the walk reaches that trial.
pub fn check_slope_deg(what: &str, deg: f64) -> Result<(), String> {
    if deg.is_finite() && deg.abs() <= 30.0 {
        Ok(())
    } else {
        Err(format!("{what} = {deg} must be in [-30, 30]"))
    }
}

/// Checks a ground half width, m (the config key, the biped's field and `biomim walk
/// --ground-half-width` alike); `what` names it in the error.
pub fn check_ground_half_width(what: &str, w: f64) -> Result<(), String> {
    if w.is_finite() && (1.0..=1000.0).contains(&w) {
        Ok(())
    } else {
        Err(format!("{what} = {w} must be in [1, 1000] m"))
    }
}

/// Checks rapier's stabilization sweeps per solver iteration (the config key, the biped's field
/// and `biomim walk --stabilization-iterations` alike); `what` names it in the error. 0 is
/// allowed: no stabilization pass (rapier then solves friction in every sweep).
pub fn check_stabilization_iterations(what: &str, n: u32) -> Result<(), String> {
    if n <= 50 {
        Ok(())
    } else {
        Err(format!("{what} = {n} must be in 0..=50"))
    }
}

fn one_replica() -> u32 {
    1
}

pub fn one_iteration() -> u32 {
    1
}

pub fn four_iterations() -> u32 {
    4
}

/// For `skip_serializing_if`: a count at its default of 1 stays out of the file.
pub fn is_one(n: &u32) -> bool {
    *n == 1
}

impl WalkProblem {
    /// Most trials an evaluation walks per genome (and so step (vi)'s final pick's trials,
    /// `walk.ga_pick_trials`): 64 walks of 60 s are about a minute of one core (README: 58.7
    /// simulated seconds a second in-process, session 15).
    pub const REPLICAS_MAX: u32 = 64;

    pub fn check(&self) -> Result<(), String> {
        if !(self.trial_s.is_finite() && self.trial_s > 0.0 && self.trial_s <= 600.0) {
            return Err(format!("walk.trial_s = {} must be in (0, 600]", self.trial_s));
        }
        if !(1..=50).contains(&self.solver_iterations) {
            return Err(format!("walk.solver_iterations = {} must be in 1..=50", self.solver_iterations));
        }
        if !(self.slope_replicas_deg.is_finite() && (0.0..=15.0).contains(&self.slope_replicas_deg)) {
            return Err(format!("walk.slope_replicas_deg = {} must be in [0, 15]", self.slope_replicas_deg));
        }
        if !(1..=50).contains(&self.pgs_iterations) {
            return Err(format!("walk.pgs_iterations = {} must be in 1..=50", self.pgs_iterations));
        }
        check_stabilization_iterations("walk.stabilization_iterations", self.stabilization_iterations)?;
        check_heading_weight("walk.heading_m_per_rad", self.heading_m_per_rad)?;
        check_path_weight("walk.path_m_per_m", self.path_m_per_m)?;
        check_knee_weight("walk.knee_shape_m", self.knee_shape_m)?;
        check_knee_weight("walk.knee_range_m", self.knee_range_m)?;
        check_slope_lean("walk.slope_lean", self.slope_lean)?;
        check_drawn_slopes("walk.drawn_slopes", self.drawn_slopes, self.slope_replicas_deg)?;
        if self.drawn_slopes > 0 && !self.fresh_trials {
            return Err(format!("walk.drawn_slopes = {} needs walk.fresh_trials: its slopes are drawn from the generation's draw", self.drawn_slopes));
        }
        if !(1..=Self::REPLICAS_MAX).contains(&self.replicas) {
            return Err(format!("walk.replicas = {} must be in 1..={}", self.replicas, Self::REPLICAS_MAX));
        }
        check_slope_deg("walk.slope_deg", self.slope_deg)?;
        if !(self.friction.is_finite() && (0.0..=5.0).contains(&self.friction)) {
            return Err(format!("walk.friction = {} must be in [0, 5]", self.friction));
        }
        if !(self.warm_up_s.is_finite() && (0.0..=60.0).contains(&self.warm_up_s)) {
            return Err(format!("walk.warm_up_s = {} must be in [0, 60]", self.warm_up_s));
        }
        if self.hip_rotation && self.sagittal {
            return Err("walk.hip_rotation needs the free biped (walk.sagittal = false): the sagittal pelvis cannot yaw".into());
        }
        check_ground_half_width("walk.ground_half_width_m", self.ground_half_width_m)
    }
}

/// A batch of genomes to score. Genomes are bit strings packed as hex, 4 bits a character,
/// most significant bit first; `12 · genes` bits, the last character zero-padded.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalBatch {
    pub run_id: String,
    pub batch_id: u64,
    pub step_index: u32,
    pub generation: u32,
    /// The problem to score the genomes on. The coordinator sends it with the first batch of a
    /// step to each worker and leaves it out after that (it is ~20 KB of JSON, the genomes of a
    /// batch ~1 KB): then `problem_id` names the one the worker was sent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem: Option<EvalProblem>,
    /// Names the problem (unique per run and step). A worker keeps the problems it was sent under
    /// their ids; a batch naming one it does not have gets an error reply, and the coordinator
    /// sends the problem again.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub problem_id: Option<String>,
    pub genomes: Vec<String>,
}

impl Message for EvalBatch {
    const KIND: &'static str = "ga.eval_batch";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        match (&self.problem, &self.problem_id) {
            (Some(p), _) => p.check()?,
            (None, Some(id)) => check_id("problem_id", id)?,
            (None, None) => return Err("neither a problem nor a problem_id".into()),
        }
        if self.genomes.is_empty() || self.genomes.len() > 100_000 {
            return Err(format!("{} genomes (need 1..=100000)", self.genomes.len()));
        }
        let n = self.genomes[0].len();
        for (i, g) in self.genomes.iter().enumerate() {
            if g.len() != n {
                return Err(format!("genome {i} has {} hex digits, genome 0 has {n}", g.len()));
            }
            if let Some(c) = g.chars().find(|c| !c.is_ascii_hexdigit()) {
                return Err(format!("genome {i} holds `{c}`, not a hex digit"));
            }
        }
        Ok(())
    }
}

/// The error reply of a worker's eval queryable: why it answered a batch with no errors. The
/// coordinator acts on `refusal`, not on the text: a batch the worker could not take is sent
/// again and not held against its genomes; any other failure counts toward giving up on a
/// genome (`biomim_ga::service::GENOME_FAILURES_MAX`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct EvalRefusal {
    /// The batch's id, or 0 when the batch could not be parsed.
    pub batch_id: u64,
    pub refusal: Refusal,
    /// What went wrong, naming the worker's key (for people reading it with the zenoh CLI).
    pub error: String,
}

/// What kind of no a worker's [`EvalRefusal`] is.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Refusal {
    /// The worker is shutting down and did not finish the batch.
    Stopping,
    /// The batch names a problem (`problem_id`) the worker does not hold: send it with the batch.
    UnknownProblem,
    /// The batch is not a valid `EvalBatch` (JSON, schema, kind or its values).
    BadBatch,
    /// Scoring the batch failed: a genome the step cannot score, or a score that is not a
    /// finite error ≥ 0 (a fault in the step's score), or the evaluation panicked.
    Failed,
}

impl Refusal {
    /// The worker could not take the batch; another worker (or this one, sent the problem) can.
    pub fn is_transient(self) -> bool {
        matches!(self, Refusal::Stopping | Refusal::UnknownProblem)
    }
}

impl Message for EvalRefusal {
    const KIND: &'static str = "ga.eval_refusal";
    fn validate(&self) -> Result<(), String> {
        if self.error.is_empty() {
            return Err("empty error".into());
        }
        Ok(())
    }
}

/// The worker's answer: one error per genome, in batch order.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EvalResult {
    pub run_id: String,
    pub batch_id: u64,
    pub worker: String,
    pub errors: Vec<f64>,
    /// Step (vi): the simulated seconds the batch's trials walked in all, each until its fall or
    /// its whole `trial_s`. The coordinator's watchdog learns a worker's speed from it, per
    /// simulated second, and bounds a batch's time by the worst case, every trial walked to its
    /// end. Absent for a fitting step and from a worker that predates it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulated_s: Option<f64>,
}

impl Message for EvalResult {
    const KIND: &'static str = "ga.eval_result";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        check_finite("errors", &self.errors)?;
        if self.errors.iter().any(|&e| e < 0.0) {
            return Err("an error is negative".into());
        }
        if let Some(s) = self.simulated_s {
            if !(s.is_finite() && s >= 0.0) {
                return Err(format!("simulated_s = {s} must be finite and at least 0"));
            }
        }
        Ok(())
    }
}

/// Error statistics of one generation.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Stats {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
    pub std: f64,
}

/// The best network's output against the target for one joint over one cycle (phase aligned).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct JointFit {
    pub joint: String,
    pub target_deg: Vec<f64>,
    pub sd_deg: Vec<f64>,
    pub output_deg: Vec<f64>,
    pub rms_deg: f64,
    /// Mean between-subject SD of the signal over the cycle.
    pub mean_sd_deg: f64,
}

/// Published after every generation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GenerationReport {
    pub run_id: String,
    pub step_index: u32,
    pub step: StepId,
    /// e.g. `i-self`, `ii-bi`, `v`.
    pub label: String,
    pub generation: u32,
    pub generations: u32,
    pub stats: Stats,
    /// Evaluations done in this run so far.
    pub evaluations: u64,
    pub elapsed_s: f64,
    pub best_fit: Vec<JointFit>,
}

impl Message for GenerationReport {
    const KIND: &'static str = "ga.generation";
    fn validate(&self) -> Result<(), String> {
        check_id("run_id", &self.run_id)?;
        let s = self.stats;
        check_finite("stats", &[s.min, s.mean, s.max, s.std])
    }
}

/// Published when a staged step ends.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StepSummary {
    pub run_id: String,
    pub step_index: u32,
    pub step: StepId,
    pub label: String,
    pub structure: Structure,
    pub generations: u32,
    pub best_error: f64,
    /// The best genome, hex packed.
    pub best_genome: String,
    /// The full parameter vector with the best genome applied.
    pub best_params: Vec<f64>,
    pub best_fit: Vec<JointFit>,
    /// Per-generation statistics (the logbook).
    pub logbook: Vec<Stats>,
    /// Errors of the hall of fame, best first.
    pub hall_of_fame: Vec<f64>,
    pub elapsed_s: f64,
    /// Step (vi)'s final pick, when the run made one (`walk.ga_pick_candidates`): its
    /// `best_genome` and `best_error` are then the pick's winner and its error on the pick's
    /// trials. Absent: the GA's best of the last generation, as in every run before the option.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pick: Option<Pick>,
    /// Step (vi) started from `walk.seed_genome`: that genome's error in the step's first
    /// generation, on this run's network (absent: no seed genome, or another step).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed_error: Option<f64>,
}

/// Step (vi)'s final pick: the GA's best of a generation is the best on one draw of a few trials,
/// so the step re-scores its candidates (the last generation's best distinct genomes and the
/// step's hall of fame) on `trials` start speeds of their own draw, the same for every
/// candidate, and names the best of them the step's walker.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pick {
    /// Flat trials per candidate (start speeds drawn within ±2 % of its tuned one), plus the
    /// step's slope trials if it has them.
    pub trials: u32,
    /// The step's slope trials' angle, degrees: each candidate also walks onto a slope of this
    /// many degrees down and one up (`walk.ga_slope_deg`); 0 (absent): none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub slope_deg: f64,
    /// The angles, degrees, of the slope trials each candidate also walked, drawn from the
    /// pick's draw within ∓`slope_deg` (`walk.ga_pick_drawn_slopes`, `WalkProblem::drawn_slopes`),
    /// kept so that a reader need not draw them again; empty (absent): none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub drawn_slopes_deg: Vec<f64>,
    /// The draw the pick's start speeds (and drawn slopes) come from (no generation of the step
    /// walks it).
    pub draw: u64,
    /// In the order they were scored: the last generation's by rank, then the hall of fame's.
    pub candidates: Vec<PickCandidate>,
    /// Index into `candidates` of the winner (the lowest pick error; ties to the first).
    pub winner: usize,
}

/// What a final pick walks each candidate on, in words: `start_speeds` drawn start speeds, the
/// step's two slope trials when `slope_deg` > 0, and `drawn_slopes` slopes drawn within them
/// (the coordinator's status and log, and [`Pick::summary`]).
pub fn pick_trials_text(start_speeds: u32, slope_deg: f64, drawn_slopes: u32) -> String {
    match (slope_deg > 0.0, drawn_slopes) {
        (false, _) => format!("{start_speeds} start speeds"),
        (true, 0) => format!("{start_speeds} start speeds and slopes of ∓{slope_deg}°"),
        (true, n) => format!("{start_speeds} start speeds, slopes of ∓{slope_deg}° and {n} slopes drawn within them"),
    }
}

impl Pick {
    /// The pick in a line: the winner, its errors, and the GA's own best on the pick's trials
    /// (for the logs, the Rerun GA log and walk.md). None for a pick without its winner.
    pub fn summary(&self) -> Option<String> {
        let (w, ga) = (self.candidates.get(self.winner)?, self.candidates.first()?);
        let ga_best = if self.winner == 0 {
            "the GA's best of the last generation itself".to_string()
        } else {
            format!("the GA's best of the last generation: {:.4} on them", ga.pick_error)
        };
        let drawn = if self.drawn_slopes_deg.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.drawn_slopes_deg.iter().map(|d| format!("{d:+.1}°")).collect::<Vec<_>>().join(", "))
        };
        Some(format!(
            "candidate {} of {}, {}, error {:.4} on the pick's {}{drawn}, {:.4} in the GA; {ga_best}",
            self.winner + 1,
            self.candidates.len(),
            w.from,
            w.pick_error,
            pick_trials_text(self.trials, self.slope_deg, self.drawn_slopes_deg.len() as u32),
            w.ga_error
        ))
    }
}

/// One candidate of [`Pick`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PickCandidate {
    pub genome: String,
    /// Where it came from: `generation G rank R`, or `hall of fame`.
    pub from: String,
    /// Its error in the GA (on the trials of the generation that scored it).
    pub ga_error: f64,
    /// Its error on the pick's trials.
    pub pick_error: f64,
}

impl Message for StepSummary {
    const KIND: &'static str = "ga.step_summary";
}

/// Published when the staged fit ends.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunSummary {
    pub run_id: String,
    pub seed: u64,
    pub steps: Vec<String>,
    /// Best error of the last fitting step (v); step (vi)'s is in its step summary.
    pub final_error: f64,
    pub final_params: Vec<f64>,
    pub evaluations: u64,
    pub elapsed_s: f64,
}

impl Message for RunSummary {
    const KIND: &'static str = "ga.run_summary";
}

#[cfg(test)]
mod walk_problem_tests {
    use super::*;

    /// A pick's line names the winner and where it came from, and the GA's best on the pick's
    /// trials unless it is the winner; a pick without its winner has none.
    #[test]
    fn a_pick_says_what_won_and_what_the_gas_best_did() {
        let c = |from: &str, ga_error: f64, pick_error: f64| PickCandidate { genome: "ab".into(), from: from.into(), ga_error, pick_error };
        let mut p = Pick {
            trials: 21,
            slope_deg: 0.0,
            drawn_slopes_deg: vec![],
            draw: 7,
            candidates: vec![c("generation 7 rank 1", 0.0104, 0.0107), c("hall of fame", 0.0105, 0.0106)],
            winner: 1,
        };
        let line = p.summary().unwrap();
        assert_eq!(line, "candidate 2 of 2, hall of fame, error 0.0106 on the pick's 21 start speeds, 0.0105 in the GA; the GA's best of the last generation: 0.0107 on them");
        p.winner = 0;
        assert!(p.summary().unwrap().ends_with("the GA's best of the last generation itself"), "{:?}", p.summary());
        // A step with slope trials says its pick walked them too, and its record keeps the
        // angle; one without writes no `slope_deg` (the record of every run before it).
        assert!(!serde_json::to_string(&p).unwrap().contains("slope_deg"));
        p.slope_deg = 3.0;
        assert!(p.summary().unwrap().contains("on the pick's 21 start speeds and slopes of ∓3°, 0.0104 in the GA"), "{:?}", p.summary());
        assert_eq!(serde_json::from_str::<Pick>(&serde_json::to_string(&p).unwrap()).unwrap(), p);
        // Slopes drawn within the two: said, and kept in the record (absent before).
        assert!(!serde_json::to_string(&p).unwrap().contains("drawn_slopes"));
        p.drawn_slopes_deg = vec![-2.25, 0.5];
        assert!(p.summary().unwrap().contains("on the pick's 21 start speeds, slopes of ∓3° and 2 slopes drawn within them (-2.2°, +0.5°), 0.0104"), "{:?}", p.summary());
        assert_eq!(serde_json::from_str::<Pick>(&serde_json::to_string(&p).unwrap()).unwrap(), p);
        p.winner = 2;
        assert_eq!(p.summary(), None);
    }

    /// A worker's refusal reads back as sent, its JSON names the kind in snake case, and only a
    /// batch the worker could not take is transient.
    #[test]
    fn a_refusal_round_trips_and_says_whether_it_is_the_genomes() {
        let r = EvalRefusal { batch_id: 4, refusal: Refusal::UnknownProblem, error: "biomim/ga-worker/w/eval: unknown problem `s5`".into() };
        let bytes = crate::encode(&r);
        assert!(String::from_utf8_lossy(&bytes).contains(r#""refusal":"unknown_problem""#));
        assert_eq!(crate::decode::<EvalRefusal>(&bytes).unwrap(), r);
        let transient: Vec<bool> = [Refusal::Stopping, Refusal::UnknownProblem, Refusal::BadBatch, Refusal::Failed].iter().map(|k| k.is_transient()).collect();
        assert_eq!(transient, [true, true, false, false]);
        let empty = EvalRefusal { error: String::new(), ..r };
        assert!(crate::decode::<EvalRefusal>(&crate::encode(&empty)).is_err(), "an empty error is invalid");
        assert!(crate::decode::<EvalRefusal>(b"the worker is stopping").is_err(), "plain text is not a refusal");
    }

    /// A worker's answer says the simulated seconds it walked only for a walk (a fitting step's
    /// JSON has no such key, and one from before it reads as none); seconds below 0 are refused
    /// with their name (JSON has no infinite or NaN number: serde_json writes them as null, which
    /// reads as none).
    #[test]
    fn an_answer_says_its_simulated_seconds_only_for_a_walk() {
        let fitting = EvalResult { run_id: "r1".into(), batch_id: 3, worker: "w".into(), errors: vec![0.5, 0.25], simulated_s: None };
        let bytes = crate::encode(&fitting);
        assert!(!String::from_utf8_lossy(&bytes).contains("simulated_s"));
        let walk = EvalResult { simulated_s: Some(361.5), ..fitting.clone() };
        assert_eq!(crate::decode::<EvalResult>(&crate::encode(&walk)).unwrap().simulated_s, Some(361.5));
        for bad in [-1.0, -1e-9] {
            let e = crate::decode::<EvalResult>(&crate::encode(&EvalResult { simulated_s: Some(bad), ..fitting.clone() })).unwrap_err().to_string();
            assert!(e.contains("simulated_s") && e.contains("ga.eval_result"), "{e}");
        }
    }

    /// A problem written before the joint and solver options reads as that model: impulse
    /// joints, 4 solver iterations of one Gauss–Seidel sweep each, one replica, fixed.
    #[test]
    fn an_old_problem_reads_as_the_old_model() {
        let p: WalkProblem = serde_json::from_str(r#"{"trial_s": 60.0, "sagittal": true, "slope_deg": 0.0, "friction": 0.9, "warm_up_s": 3.0}"#).unwrap();
        assert_eq!((p.joints, p.solver_iterations, p.pgs_iterations, p.replicas), (crate::physics::Joints::Impulse, 4, 1, 1));
        assert_eq!(p.slope_replicas_deg, 0.0);
        assert_eq!((p.fresh_trials, p.draw, p.heading_frame), (false, 0, false), "fixed replicas, world frame");
        assert_eq!(p.ground_half_width_m, 20.0, "the 40 m wide ground");
        assert_eq!((p.friction_in_bias_pass, p.stabilization_iterations), (false, 1), "rapier's contact solver defaults");
        assert_eq!((p.heading_m_per_rad, p.path_m_per_m, p.knee_shape_m), (0.0, 0.0, 0.0), "no heading, path or knee term");
        assert_eq!(p.stance_feed, StanceFeed::Extend, "Taga's touch feed");
        assert_eq!(p.phase_reset, PhaseReset::None, "no phase reset");
        p.check().unwrap();
        let json = serde_json::to_string(&p).unwrap();
        assert!(
            !json.contains("friction_in_bias_pass")
                && !json.contains("stabilization_iterations")
                && !json.contains("heading_m_per_rad")
                && !json.contains("path_m_per_m")
                && !json.contains("knee_shape_m")
                && !json.contains("stance_feed")
                && !json.contains("phase_reset"),
            "the defaults stay out of the message: {json}"
        );
    }

    #[test]
    fn solver_settings_out_of_range_are_named() {
        let p: WalkProblem =
            serde_json::from_str(r#"{"trial_s": 60.0, "sagittal": true, "slope_deg": 0.0, "friction": 0.9, "warm_up_s": 3.0, "solver_iterations": 2, "pgs_iterations": 0}"#)
                .unwrap();
        let e = p.check().unwrap_err();
        assert!(e.contains("walk.pgs_iterations = 0"), "{e}");
        let p = WalkProblem { pgs_iterations: 4, solver_iterations: 51, ..p };
        assert!(p.check().unwrap_err().contains("walk.solver_iterations = 51"));
        let p = WalkProblem { solver_iterations: 2, slope_replicas_deg: f64::NAN, ..p };
        assert!(p.check().unwrap_err().contains("walk.slope_replicas_deg = NaN"));
        let p = WalkProblem { slope_replicas_deg: 0.0, heading_m_per_rad: -1.0, ..p };
        assert_eq!(p.check().unwrap_err(), "walk.heading_m_per_rad = -1 must be in [0, 100] m/rad");
        let p = WalkProblem { heading_m_per_rad: f64::NAN, ..p };
        assert!(p.check().unwrap_err().contains("walk.heading_m_per_rad = NaN"));
        let p = WalkProblem { heading_m_per_rad: 0.0, path_m_per_m: 101.0, ..p };
        assert_eq!(p.check().unwrap_err(), "walk.path_m_per_m = 101 must be in [0, 100] m/m");
        let p = WalkProblem { path_m_per_m: f64::INFINITY, ..p };
        assert!(p.check().unwrap_err().contains("walk.path_m_per_m = inf"));
        let p = WalkProblem { path_m_per_m: 0.0, knee_shape_m: -0.1, ..p };
        assert_eq!(p.check().unwrap_err(), "walk.knee_shape_m = -0.1 must be in [0, 100] m");
        assert!(WalkProblem { knee_shape_m: f64::NAN, ..p }.check().unwrap_err().contains("walk.knee_shape_m = NaN"));
        WalkProblem { knee_shape_m: 100.0, ..p }.check().unwrap();
        let p = WalkProblem { knee_shape_m: 0.0, ..p };
        let p = WalkProblem { heading_m_per_rad: 0.0, stabilization_iterations: 51, ..p };
        assert!(p.check().unwrap_err().contains("walk.stabilization_iterations = 51"));
        WalkProblem { stabilization_iterations: 0, ..p }.check().unwrap();
        let p = WalkProblem { stabilization_iterations: 0, slope_lean: -5.5, ..p };
        assert_eq!(p.check().unwrap_err(), "walk.slope_lean = -5.5 must be in [-5, 5]");
        assert!(WalkProblem { slope_lean: f64::NAN, ..p }.check().unwrap_err().contains("walk.slope_lean = NaN"));
        WalkProblem { slope_lean: 1.5, ..p }.check().unwrap();
        // Drawn slopes: within a slope angle, from a generation's draw, at most 64.
        let p = WalkProblem { slope_lean: 0.0, drawn_slopes: 2, ..p };
        assert_eq!(p.check().unwrap_err(), "walk.drawn_slopes = 2 needs a slope angle to draw within (walk.ga_slope_deg > 0; it is 0)");
        let p = WalkProblem { slope_replicas_deg: 6.0, ..p };
        assert_eq!(p.check().unwrap_err(), "walk.drawn_slopes = 2 needs walk.fresh_trials: its slopes are drawn from the generation's draw");
        let p = WalkProblem { fresh_trials: true, ..p };
        p.check().unwrap();
        assert_eq!(WalkProblem { drawn_slopes: 65, ..p }.check().unwrap_err(), "walk.drawn_slopes = 65 must be in 0..=64");
        // A problem without them writes no `drawn_slopes` (the message of every run before).
        assert!(serde_json::to_string(&p).unwrap().contains(r#""drawn_slopes":2"#));
        assert!(!serde_json::to_string(&WalkProblem { drawn_slopes: 0, ..p }).unwrap().contains("drawn_slopes"));
    }

    /// The phased stance feed goes on the bus by name; a name no version knows is an error that
    /// names it (a worker refuses the batch rather than score it under Taga's rule).
    #[test]
    fn the_stance_feed_travels_by_name() {
        let p: WalkProblem = serde_json::from_str(r#"{"trial_s": 60.0, "sagittal": false, "slope_deg": 0.0, "friction": 0.9, "warm_up_s": 3.0, "stance_feed": "phased"}"#).unwrap();
        assert_eq!(p.stance_feed, StanceFeed::Phased);
        assert!(serde_json::to_string(&p).unwrap().contains(r#""stance_feed":"phased""#));
        let e = serde_json::from_str::<WalkProblem>(r#"{"trial_s": 60.0, "sagittal": false, "slope_deg": 0.0, "friction": 0.9, "warm_up_s": 3.0, "stance_feed": "flex"}"#)
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown variant `flex`") && e.contains("extend") && e.contains("phased_knee"), "{e}");
        assert_eq!(["extend", "phased", "phased_knee"].map(|n| n.parse::<StanceFeed>().unwrap().to_string()), ["extend", "phased", "phased_knee"]);
        assert_eq!("Phased".parse::<StanceFeed>().unwrap_err(), r#""Phased" is no stance feed: "extend", "phased" or "phased_knee""#);
        // One list of names: serde's, the parser's and the display's are the same.
        for (rule, name) in StanceFeed::NAMED {
            assert_eq!((serde_json::to_string(&rule).unwrap(), rule.to_string()), (format!("{name:?}"), name.to_string()));
        }
        let knee: WalkProblem = serde_json::from_str(&serde_json::to_string(&WalkProblem { stance_feed: StanceFeed::PhasedKnee, ..p }).unwrap()).unwrap();
        assert_eq!(knee.stance_feed, StanceFeed::PhasedKnee);
    }

    /// The phase reset goes on the bus by name, as the stance feed; an unknown one is named.
    #[test]
    fn the_phase_reset_travels_by_name() {
        let json = r#"{"trial_s": 60.0, "sagittal": false, "slope_deg": 0.0, "friction": 0.9, "warm_up_s": 3.0, "phase_reset": "touchdown_knee"}"#;
        let p: WalkProblem = serde_json::from_str(json).unwrap();
        assert_eq!(p.phase_reset, PhaseReset::TouchdownKnee);
        assert!(serde_json::to_string(&p).unwrap().contains(r#""phase_reset":"touchdown_knee""#));
        let e = serde_json::from_str::<WalkProblem>(&json.replace("touchdown_knee", "heel")).unwrap_err().to_string();
        assert!(e.contains("unknown variant `heel`") && e.contains("toe_off_knee"), "{e}");
        assert_eq!(
            "heel".parse::<PhaseReset>().unwrap_err(),
            r#""heel" is no phase reset: "none", "touchdown", "touchdown_knee", "toe_off", "toe_off_knee", "toe_off_knee_right_hip" or "toe_off_knee_swing_start""#
        );
        for (choice, name) in PhaseReset::NAMED {
            assert_eq!((serde_json::to_string(&choice).unwrap(), choice.to_string()), (format!("{name:?}"), name.to_string()));
            assert_eq!(name.parse::<PhaseReset>(), Ok(choice));
        }
        let which: Vec<(bool, bool)> = PhaseReset::NAMED.iter().map(|(c, _)| (c.at_toe_off(), c.ankle())).collect();
        assert_eq!(which, [(false, false), (false, true), (false, false), (true, true), (true, false), (true, false), (true, false)]);
        let keys: Vec<[ResetKey; 2]> = PhaseReset::NAMED.iter().map(|(c, _)| [c.key(0), c.key(1)]).collect();
        let (own, right, none) = ([ResetKey::Hip(0), ResetKey::Hip(1)], [ResetKey::Hip(0); 2], [ResetKey::SwingStart; 2]);
        assert_eq!(keys, [own, own, own, own, own, right, none], "only the right-hip rule reads the left leg's phase off the right hip; the swing-start rule reads no hip");
    }
}
