//! Step (vi), beyond the paper: the distributed GA tunes what the fit to human angles cannot give
//! — feedback gains, motor gains, posture, tempo, amplitude, start speed and ramp — with the
//! distance walked before a fall as the evaluation (issue 3). The network itself (step (v)'s
//! best) is held.
//!
//! Gene → setting (x is the coded value in [−6.141, 6.141]):
//!
//! | gene | setting | map |
//! |---|---|---|
//! | 0–2 | touch feedback gains, hip, knee, ankle | |x| / 3 |
//! | 3 | trunk-inclination feed | |x| / 2 |
//! | 4 | posture reflex (rad per rad) | |x| / 2 |
//! | 5 | amplitude scale of the targets | 0.2 + |x| / 6 |
//! | 6 | initial forward speed, m/s | |x| / 5 |
//! | 7 | ramp-in time, s | |x| / 3 |
//! | 8 | joint stiffness and damping scale | exp(x / 6) |
//! | 9 | tempo: every CPG time constant × | exp(x / 12) |
//! | 10 | torso servo gain (SIMBICON stance hip), rad per rad | |x| / 2 |
//! | 11 | its damping, rad per rad/s | |x| / 20 |
//! | 12 | foot placement per m ahead of the stance ankle, rad/m | |x| / 6 |
//! | 13 | foot placement per m/s of forward speed, rad·s/m | |x| / 12 |
//! | 14 | torso lean held, rad | x / 30 |
//! | 15 | free mode only: coronal roll servo (stance hip ab/adduction), rad per rad | |x| / 2 |
//! | 16 | free mode only: lateral foot placement per m toward the swing side, rad/m | |x| / 3 |
//! | 17 | free mode only: lateral foot placement per m/s that way, rad·s/m | |x| / 12 |
//! | 18 | free mode only: waist obliquity and rotation amplitude × | |x| / 6 |
//! | 19 | `walk.hip_rotation` only: heading servo, share of the way to the wanted heading (0–1) | |x| / 6 |
//! | 20 | `walk.hip_rotation` only: its damping, rad per rad/s of turning | |x| / 20 |
//! | 21 | `walk.hip_rotation` only: steering back to the line, rad of heading per m off it | |x| / 12 |
//! | last 2 | `walk.knee_genes` only: the knees' amplitude ×, then their stiffness and damping × | [`knee_factor`] |
//!
//! The knee genes (`walk.knee_genes`) come after every other gene of the mode (15 and 16
//! sagittal, 19 and 20 free, 22 and 23 with hip rotation) and scale the knees on top of genes 5
//! and 8, which move every joint alike: with those alone every walker's knees swung 24–28°
//! against the gait data's 55°, whatever the knees' charges asked (docs/walker.md). Each factor
//! is exp(x/6) (0.36–2.78), and exactly 1 for |x| < [`KNEE_NEUTRAL_X`]: a seed genome without
//! the genes gets the code nearest 0 for them ([`crate::engine::seed_codes`]) and walks as
//! it walked, bit for bit.
//!
//! Sagittal mode has no ab/adduction joint (and welds the waist's obliquity and rotation), so
//! its genome is the first 15 genes (and a seeded sagittal run draws the same genomes as before
//! the free genes existed). A free genome of 18 genes (before gene 18) reads with the waist as
//! fitted (× 1).
//!
//! Every trial starts in the posture of the CPG's pattern (its first targets after the warm-up)
//! at the start speed, so the walk starts inside its gait.
//!
//! Error: E = 1 / (1 + d⁺ + 0.5·t + 10·u), d⁺ the forward distance (m) at the fall or the
//! trial's end, t the time (s) before the fall, u = 1 when the trial ends upright; both d⁺ and u
//! are earned by stepping (below). Distance alone
//! rewards a fast fall forward over a walker that keeps its balance: 2 m fallen in 2 s scored
//! above 20 s of stepping on the spot. With the survival and stepping terms (below) a walker
//! that falls at once scores about 1, one that stands still through a 60 s trial 7, one that
//! steps on the spot through it 41, one that walks 20 m in it with 20 strides or more 61.
//! The completion term makes ending upright worth more than the last metres before a fall
//! (measured: without it the best walker fell at 59.5 s of 60 with 18.9 m). The roulette fitness
//! 1/E² grows with all three.
//!
//! Heading (`walk.ga_heading_m_per_rad`, h; absent: 0): a trial that ends upright loses h·Δψ
//! of its credit, Δψ the range its pelvis' heading swung over (max − min, unwrapped), at most
//! its completion credit (10 m). Distance counts only up to 1 m a stride, so without it a weave
//! costs a walker nothing: session 13's default walker, scored without it, swung 75° over its
//! 60 s walk (README). With h = 6 a 75° swing costs 7.9 m, a 30° one 3.1 m. Falls do not pay it
//! (see [`trial_credit`]).
//!
//! Path (`walk.ga_path_m_per_m`, p; absent: 0): every trial loses p·s of its credit, s the
//! farthest its pelvis strayed sideways from its line, the credit floored at 0. With p = 1 a
//! walker of the heading-term run 13.5–26.3 m off its line after 60 s would lose that many metres
//! of its about 100 (README, session 14); a fall where it stands pays next to nothing.
//!
//! Knee shape (`walk.ga_knee_shape_m`, K; absent: 0): a trial that ends upright loses
//! K·(1 − r̄)/2 of its credit, r̄ the mean over its two knees of the correlation of the knee's
//! mean gait cycle from [`biomim_physics::stride::COMPARE_FROM_S`] on (each from its own foot's heel strikes) with the gait
//! data's knee flexion: walk.md's knee correlation, computed the same way
//! (`biomim_physics::stride`). The heading's and this charge together take at most the
//! completion credit, so a walker still outscores a fall. Nothing else in the score asks for
//! human angles, and every walker found without it walks stiff-kneed (knees 0.01–0.13;
//! docs/walker.md, "The walk against the gait data"). With K = 10 a walker whose knees
//! correlate 0.1 loses 4.5 m, one whose knees correlate 0.6 loses 2 m. A knee without two
//! strides from [`biomim_physics::stride::COMPARE_FROM_S`] on, or flat, counts r = −1.
//!
//! Knee range (`walk.ga_knee_range_m`, G; absent: 0): a trial that ends upright loses G·ḡ of
//! its credit, ḡ the mean over its two knees of |R − R_d| / R_d (at most 1), R the range (max −
//! min) of the knee's mean gait cycle, taken as the shape's, and R_d the data's (55.1°); with
//! the heading's and the shape's charge at most the completion credit. The shape's charge is a
//! correlation, blind to the knees' height: a knee of any amplitude with the data's shape scores
//! it in full, and the knees of every walker before the charge swung 26–28° against the data's
//! 55° (docs/walker.md, "The knees' targets against their walk"). With G = 10 such a knee (ḡ ≈ 0.5) loses 5 m, one
//! of 40° 2.7 m; a knee without two strides from [`biomim_physics::stride::COMPARE_FROM_S`] on,
//! or flat, counts ḡ = 1.
//!
//! Stepping: d⁺ counts at most 1 m per stride, and all but 0.1 m/s of the survival credit and
//! the completion credit are scaled by the stepping rate r = min(1, n · 3 s / t) (n strides in
//! t seconds; the goal, 20 strides in 60 s, is one per 3 s). A stride is a right heel
//! strike after the foot was off the ground (`biomim_physics::walk`). Measured, on multibody
//! joints: with the score above alone, the best genome glided 12.7 m through the 60 s trial on
//! feet that never left the ground (0 strides), coasting down from its 0.98 m/s start; with only
//! the distance capped by strides and u scaled by n/20, both joint kinds converged on standing
//! still (credit ≈ 30–32 after 8 of 20 generations): standing outscored stepping and falling.

use biomim_cpg::controller::Feedback;
use biomim_physics::walk::{pattern_posture, run_trial, TrialConfig};
use biomim_protocol::ga::{EvalProblem, EvalSettings, WalkProblem};
use biomim_protocol::physics::WalkerState;
use biomim_sim_biped::{BipedConfig, Mode};
use serde::{Deserialize, Serialize};

/// Genes of the sagittal-plane tuning; the free biped's has [`GENES_FREE`].
pub const GENES: usize = 15;
pub const GENES_FREE: usize = 19;
/// Free genomes written before gene 18 (the waist's amplitude).
pub const GENES_FREE_V1: usize = 18;
/// The free biped with hip rotation (`walk.hip_rotation`): the heading servo's three genes more.
pub const GENES_ROTATION: usize = 22;
/// The knees' own genes (`walk.knee_genes`), after the mode's others.
pub const KNEE_GENES: usize = 2;
/// A knee gene within this of 0 gives a factor of exactly 1: the codes nearest 0 of the paper's
/// coding are ±0.0015 (half its step of 0.0030; `crate::genome`).
pub const KNEE_NEUTRAL_X: f64 = 0.004;

/// A knee gene's factor: exp(x/6), from 0.359 to 2.783 over the paper's range, exactly 1 within
/// [`KNEE_NEUTRAL_X`] of 0.
pub fn knee_factor(x: f64) -> f64 {
    if x.abs() < KNEE_NEUTRAL_X {
        1.0
    } else {
        (x / 6.0).exp()
    }
}

/// A step-(vi) genome of a run in `sagittal` or free mode from its hex (`results.json`): free
/// genomes from before the waist gene ([`GENES_FREE_V1`]) read too.
pub fn genome_from_hex(hex: &str, sagittal: bool, hip_rotation: bool, knee_genes: bool, coding: &crate::genome::Coding) -> Result<crate::genome::Genome, String> {
    let bits = |genes: usize| genes * coding.bits as usize;
    let v1 = !sagittal && !hip_rotation && !knee_genes && hex.len() == bits(GENES_FREE_V1).div_ceil(4);
    let genes = if v1 { GENES_FREE_V1 } else { self::genes(sagittal, hip_rotation, knee_genes) };
    crate::genome::Genome::from_hex(hex, bits(genes))
}

/// Genes of step (vi) for the mode (`hip_rotation` counts in free mode only), with the knees'
/// own ([`KNEE_GENES`]) after them.
pub fn genes(sagittal: bool, hip_rotation: bool, knee_genes: bool) -> usize {
    let mode = match (sagittal, hip_rotation) {
        (true, _) => GENES,
        (false, false) => GENES_FREE,
        (false, true) => GENES_ROTATION,
    };
    mode + if knee_genes { KNEE_GENES } else { 0 }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WalkTuning {
    pub feedback: Feedback,
    pub initial_speed: f64,
    pub ramp_s: f64,
    pub stiffness_scale: f64,
    pub tempo: f64,
    /// The knees' stiffness and damping on top of `stiffness_scale` (`walk.knee_genes`; absent:
    /// 1, every walker before the gene).
    #[serde(default = "biomim_protocol::ga::unit_factor", skip_serializing_if = "biomim_protocol::ga::is_unit_factor")]
    pub knee_stiffness: f64,
}

impl WalkTuning {
    /// The tuning of a genome's values; the mode is read from their count (every count of
    /// [`genes`] is another).
    pub fn decode(all: &[f64]) -> Result<Self, String> {
        let knees = [GENES, GENES_FREE, GENES_ROTATION].map(|n| n + KNEE_GENES).contains(&all.len());
        let x = if knees { &all[..all.len() - KNEE_GENES] } else { all };
        if ![GENES, GENES_FREE_V1, GENES_FREE, GENES_ROTATION].contains(&x.len()) {
            return Err(format!(
                "{} walk genes, need {GENES} (sagittal), {GENES_FREE} (free; {GENES_FREE_V1} before the waist gene) or {GENES_ROTATION} (free with hip rotation), each with {KNEE_GENES} more with the knees' genes",
                all.len()
            ));
        }
        let (knee_amplitude, knee_stiffness) = if knees { (knee_factor(all[x.len()]), knee_factor(all[x.len() + 1])) } else { (1.0, 1.0) };
        let coronal = |i: usize, scale: f64| x.get(i).map_or(0.0, |v| v.abs() / scale);
        Ok(Self {
            feedback: Feedback {
                enabled: true,
                hip: x[0].abs() / 3.0,
                knee: x[1].abs() / 3.0,
                ankle: x[2].abs() / 3.0,
                trunk: x[3].abs() / 2.0,
                posture: x[4].abs() / 2.0,
                amplitude: 0.2 + x[5].abs() / 6.0,
                torso: x[10].abs() / 2.0,
                posture_rate: x[11].abs() / 20.0,
                place_d: x[12].abs() / 6.0,
                place_v: x[13].abs() / 12.0,
                lean: x[14] / 30.0,
                roll: coronal(15, 2.0),
                place_lat_d: coronal(16, 3.0),
                place_lat_v: coronal(17, 12.0),
                waist: x.get(18).map_or(1.0, |v| v.abs() / 6.0),
                knee_amplitude,
                // Not a gene (`biomim walk --knees A,S,OFFSET_DEG` sets it by hand).
                knee_offset: 0.0,
                // The problem's, set in `trial` (not a gene).
                heading_frame: false,
                yaw: coronal(19, 6.0),
                yaw_rate: coronal(20, 20.0),
                steer: coronal(21, 12.0),
                // The problem's, set in `trial` (not a gene).
                slope_lean: 0.0,
                stance_feed: biomim_protocol::ga::StanceFeed::Extend,
                phase_reset: biomim_protocol::ga::PhaseReset::None,
            },
            initial_speed: x[6].abs() / 5.0,
            ramp_s: x[7].abs() / 3.0,
            stiffness_scale: (x[8] / 6.0).exp(),
            tempo: (x[9] / 12.0).exp(),
            knee_stiffness,
        })
    }

    /// The CPG settings under this tuning's tempo.
    pub fn settings(&self, base: &EvalSettings) -> EvalSettings {
        EvalSettings { tau_min_s: base.tau_min_s * self.tempo, tau_scale_s: base.tau_scale_s * self.tempo, ..*base }
    }

    /// The controller's feedback under problem `w`: the genes' gains with the problem's settings
    /// that are no genes (the balance layer's frame, the slope lean, the stance feed's rule, the
    /// phase reset). Every trial's, and the
    /// controller `biomim walk` sets up.
    pub fn feedback_under(&self, w: &WalkProblem) -> Feedback {
        Feedback { heading_frame: w.heading_frame, slope_lean: w.slope_lean, stance_feed: w.stance_feed, phase_reset: w.phase_reset, ..self.feedback }
    }

    /// The trial this tuning runs (also what `biomim walk` replays), starting in `posture`
    /// ([`biomim_physics::walk::pattern_posture`]).
    pub fn trial(&self, w: &WalkProblem, dt_s: f64, posture: [f64; 9]) -> TrialConfig {
        let mut biped = BipedConfig {
            mode: if w.sagittal { Mode::Sagittal } else { Mode::Free },
            slope_deg: w.slope_deg,
            friction: w.friction,
            initial_speed: self.initial_speed,
            initial_angles: posture,
            joint_kind: w.joints,
            solver_iterations: w.solver_iterations,
            pgs_iterations: w.pgs_iterations,
            friction_in_bias_pass: w.friction_in_bias_pass,
            stabilization_iterations: w.stabilization_iterations,
            ground_half_width_m: w.ground_half_width_m,
            hip_rotation: w.hip_rotation.then(biomim_sim_biped::JointSpec::rotation_default),
            ..BipedConfig::default()
        };
        biped.substeps = ((dt_s / biped.dt_s).round() as u32).max(1);
        biped.dt_s = dt_s / biped.substeps as f64;
        for j in biped.joints.iter_mut().chain([&mut biped.hip_abduction]).chain(biped.hip_rotation.as_mut()) {
            j.k *= self.stiffness_scale;
            j.c *= self.stiffness_scale;
        }
        for k in [biomim_cpg::biped::KNEE_R, biomim_cpg::biped::KNEE_L] {
            biped.joints[k].k *= self.knee_stiffness;
            biped.joints[k].c *= self.knee_stiffness;
        }
        let feedback = self.feedback_under(w);
        TrialConfig { duration_s: w.trial_s, warm_up_s: w.warm_up_s, ramp_s: self.ramp_s, biped, feedback, push: None }
    }
}

/// The error of one walk genome: E = 1 / (1 + mean over the replicas of max(0, d⁺ + 0.5·t + 10·u
/// − h·Δψ − p·s)), with d⁺ and u earned by stepping ([`credit`]), h and p the problem's
/// `heading_m_per_rad` and `path_m_per_m`, Δψ the range the pelvis' heading swung over in the
/// trial (`TrialMetrics::heading_range_rad`; charged to trials that end upright, at most their
/// 10·u) and s the farthest the pelvis strayed sideways from its line (`sideways_max_m`)
/// ([`trial_credit`]). Returned with the simulated seconds its trials walked (each until its fall,
/// or its whole `trial_s`): the work the coordinator's watchdog measures a worker's speed by.
pub fn score(p: &EvalProblem, w: &WalkProblem, values: &[f64]) -> Result<(f64, f64), String> {
    let t = WalkTuning::decode(values)?;
    let settings = t.settings(&p.settings);
    let posture = pattern_posture(&p.base_params, &p.structure, &settings, t.feedback, w.warm_up_s).map_err(|e| e.to_string())?;
    // The knees are traced only where they are charged: without the terms every trial runs as
    // it did before the options.
    let knee_data = if w.knee_shape_m > 0.0 || w.knee_range_m > 0.0 {
        Some(&p.targets.signal("knee_flexion").map_err(|e| format!("walk.knee_shape_m / knee_range_m: {e}"))?.mean_deg)
    } else {
        None
    };
    let (mut credit, mut simulated_s) = (0.0, 0.0);
    let trials = replica_trials(t.initial_speed, w);
    for (speed, slope_deg) in &trials {
        let mut cfg = t.trial(w, p.settings.dt_s, posture);
        cfg.biped.initial_speed = *speed;
        cfg.biped.slope_deg = *slope_deg;
        let mut knees = KneeTrace::default();
        let m = run_trial(&p.base_params, &p.structure, &settings, &cfg, "ga", |s, _| {
            if knee_data.is_some() {
                knees.push(s);
            }
        })
        .map_err(|e| e.to_string())?;
        let fit = knee_data.map_or(KneeFit::DATA, |d| knees.fit(d));
        credit += trial_credit_with_knees(&m, fit, Charges::of(w));
        simulated_s += m.time_s;
    }
    Ok((1.0 / (1.0 + credit / trials.len() as f64), simulated_s))
}

/// A trial's knee angles and foot contacts, tick by tick, for the knee shape's charge.
#[derive(Debug, Clone, Default)]
pub struct KneeTrace {
    t: Vec<f64>,
    /// Right, left knee flexion, deg.
    knees: [Vec<f64>; 2],
    /// Right, left foot on the ground (heel or toe).
    down: [Vec<bool>; 2],
}

impl KneeTrace {
    pub fn push(&mut self, s: &WalkerState) {
        // The state's angles: hip, knee, ankle of the right leg, then of the left.
        let knee = |k: usize| s.angles.get(k).copied().unwrap_or(f64::NAN).to_degrees();
        self.record(s.time_s, [knee(1), knee(4)], [s.feet[0].heel || s.feet[0].toe, s.feet[1].heel || s.feet[1].toe]);
    }

    /// One tick: the time, the knees' flexion (deg) and whether each foot is down.
    fn record(&mut self, t: f64, knees_deg: [f64; 2], down: [bool; 2]) {
        self.t.push(t);
        for leg in 0..2 {
            self.knees[leg].push(knees_deg[leg]);
            self.down[leg].push(down[leg]);
        }
    }

    /// The knees against `data` ([`KneeFit`]), each from its own foot's heel strikes from
    /// [`biomim_physics::stride::COMPARE_FROM_S`] on, as walk.md's figures: a knee with no
    /// stride there, a non-finite angle or a flat cycle counts a correlation of −1 and a range
    /// gap of 1.
    pub fn fit(&self, data: &[f64]) -> KneeFit {
        use biomim_physics::stride::{compare, profile, strikes_from, COMPARE_FROM_S};
        let (mut r_sum, mut gap_sum) = (0.0, 0.0);
        for leg in 0..2 {
            let from = strikes_from(&self.t, &self.down[leg], COMPARE_FROM_S);
            let c = profile(&self.t, &self.knees[leg], &from, false).map(|p| compare(&p.mean, data));
            r_sum += c.map(|c| c.correlation).filter(|r| r.is_finite()).unwrap_or(-1.0);
            let gap =
                c.filter(|c| c.correlation.is_finite() && c.walk_range.is_finite() && c.data_range > 0.0).map(|c| ((c.walk_range - c.data_range).abs() / c.data_range).min(1.0));
            gap_sum += gap.unwrap_or(1.0);
        }
        KneeFit { correlation: r_sum / 2.0, range_gap: gap_sum / 2.0 }
    }
}

/// A trial's knees against the gait data's, for the knees' charges ([`trial_credit_with_knees`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeFit {
    /// The mean over both knees of the correlation of the knee's mean cycle with the data's
    /// (−1 to 1; walk.md's knee correlation).
    pub correlation: f64,
    /// The mean over both knees of |range − the data's range| / the data's range, at most 1 (0:
    /// the data's 55° of flexion over the cycle; the walkers of sessions 21–30 swing 26–28°, a
    /// gap of about 0.5).
    pub range_gap: f64,
}

impl KneeFit {
    /// Knees like the data's: no charge.
    pub const DATA: KneeFit = KneeFit { correlation: 1.0, range_gap: 0.0 };
}

/// One trial's credit, m: min(d⁺, 1 m · n) + (0.1 + 0.4·r)·t + 10·r·u, with the stepping rate
/// r = min(1, n · 3 s / t) (module docs).
pub fn credit(m: &biomim_physics::walk::TrialMetrics) -> f64 {
    let strides = m.strides as f64;
    let distance = m.distance_m.max(0.0).min(METRES_PER_STRIDE * strides);
    let rate = stepping_rate(m);
    let upright = completion_credit(m);
    distance + (STANDING_M_PER_S + (SURVIVAL_M_PER_S - STANDING_M_PER_S) * rate) * m.time_s + upright
}

/// What step (vi) charges a trial's credit with beyond [`credit`]: its weave and its drift
/// (`WalkProblem::heading_m_per_rad` and `path_m_per_m`; both 0: nothing).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Charges {
    /// m of credit per radian the pelvis' heading swung, for a trial that ends upright.
    pub heading_m_per_rad: f64,
    /// m of credit per metre the pelvis strayed sideways from its line at most, every trial.
    pub path_m_per_m: f64,
    /// m of credit at most for knees unlike the data's, for a trial that ends upright.
    pub knee_shape_m: f64,
    /// m of credit at most for knees that swing through another range than the data's, for a
    /// trial that ends upright.
    pub knee_range_m: f64,
}

impl Charges {
    pub const NONE: Charges = Charges { heading_m_per_rad: 0.0, path_m_per_m: 0.0, knee_shape_m: 0.0, knee_range_m: 0.0 };

    pub fn of(w: &WalkProblem) -> Charges {
        Charges { heading_m_per_rad: w.heading_m_per_rad, path_m_per_m: w.path_m_per_m, knee_shape_m: w.knee_shape_m, knee_range_m: w.knee_range_m }
    }
}

/// One trial's credit in the score: [`credit`], less two charges, floored at 0.
///
/// Heading: a trial that ends upright loses `heading_m_per_rad` for every radian the pelvis'
/// heading swung over it, at most the completion credit it earned. Only the walks that end
/// upright pay it, so it ranks walkers without blinding the search for them (measured: charged
/// to every trial and floored at 0, nearly every genome of the first 19 generations earned no
/// credit (error 1), a fall twisting the pelvis as much as a weave; the best error was 0.45 at
/// generation 19; session 13's run, without the term, ended at 0.0110).
///
/// Path: every trial, fall or not, loses `path_m_per_m` for every metre the pelvis strayed from
/// its line at most (`TrialMetrics::sideways_max_m`), uncapped. Unlike the heading a fall does
/// not move the pelvis far sideways (it falls where it stands), so the charge does not blind the
/// search the way the heading charged to falls did; and a walk that drifts off the ground's edge
/// (20 m) pays for the drift that took it there. Why: the heading term alone bred a walker whose
/// heading held (28–42° from 11 starts) but which walked crabwise, 13.5–26.3 m off its line in
/// 60 s (session 14's generation-23 best on 400 m wide ground; README).
pub fn trial_credit(m: &biomim_physics::walk::TrialMetrics, charges: Charges) -> f64 {
    trial_credit_with_knees(m, KneeFit::DATA, charges)
}

/// [`trial_credit`] with the knees' charges (module docs, "Knee shape", "Knee range"): a trial
/// that ends upright also loses `knee_shape_m`·(1 − r)/2, r its knees' correlation with the
/// data's, and `knee_range_m`·g, g their range's gap from the data's ([`KneeTrace::fit`]), the
/// heading's and the knees' charges together at most its completion credit. With both weights
/// 0 it is [`trial_credit`] bit for bit (a charge of +0.0 added).
pub fn trial_credit_with_knees(m: &biomim_physics::walk::TrialMetrics, knees: KneeFit, charges: Charges) -> f64 {
    let mut c = credit(m);
    if !m.fell {
        // A correlation or gap that could not be read counts as the worst (−1, 1); with no
        // weight the charge is +0.0 whatever they are.
        let r = if knees.correlation.is_finite() { knees.correlation.clamp(-1.0, 1.0) } else { -1.0 };
        let g = if knees.range_gap.is_finite() { knees.range_gap.clamp(0.0, 1.0) } else { 1.0 };
        let knees = charges.knee_shape_m * (1.0 - r) / 2.0 + charges.knee_range_m * g;
        c -= (charges.heading_m_per_rad * m.heading_range_rad + knees).min(completion_credit(m));
    }
    (c - charges.path_m_per_m * m.sideways_max_m).max(0.0)
}

/// The stepping rate r = min(1, n · 3 s / t) of a trial ([`credit`]).
pub fn stepping_rate(m: &biomim_physics::walk::TrialMetrics) -> f64 {
    if m.time_s > 0.0 {
        (m.strides as f64 * GOAL_STRIDE_PERIOD_S / m.time_s).min(1.0)
    } else {
        0.0
    }
}

/// The completion credit of a trial: 10·r if it ends upright, else 0 ([`credit`]).
pub fn completion_credit(m: &biomim_physics::walk::TrialMetrics) -> f64 {
    if m.fell {
        0.0
    } else {
        COMPLETION_M * stepping_rate(m)
    }
}

/// The most distance a stride earns, m (human strides are about 1.4 m; our walkers' 0.3–0.4 m).
pub const METRES_PER_STRIDE: f64 = 1.0;
/// The stepping rate of the goal (20 strides in 60 s): one stride per 3 s.
pub const GOAL_STRIDE_PERIOD_S: f64 = 3.0;
/// Survival credit without stepping, m per second upright (of the full 0.5).
pub const STANDING_M_PER_S: f64 = 0.1;

/// The trials of one evaluation, (start speed, slope in degrees): the replicas' speeds on the
/// problem's ground, then, with `slope_replicas_deg` > 0, the tuned speed onto a slope down and
/// one up (from the biped's `slope_start_m`, 2 m).
pub fn replica_trials(v: f64, w: &WalkProblem) -> Vec<(f64, f64)> {
    let speeds = if w.fresh_trials { drawn_speeds(v, w.replicas, w.draw) } else { replica_speeds(v, w.replicas) };
    let mut t: Vec<(f64, f64)> = speeds.into_iter().map(|s| (s, w.slope_deg)).collect();
    if w.slope_replicas_deg > 0.0 {
        t.push((v, -w.slope_replicas_deg));
        t.push((v, w.slope_replicas_deg));
    }
    t.extend(drawn_slopes(w.drawn_slopes, w.slope_replicas_deg, w.draw).into_iter().map(|s| (v, s)));
    t
}

/// The angles of `n` slope trials drawn for draw `draw` (`WalkProblem::drawn_slopes`), degrees:
/// alternately downhill and uphill (the first down), each steepness uniform over
/// (0, `max_deg`], from a stream of the draw alone (not the start speeds', so that the count of
/// flat replicas does not move them), so every genome of a generation walks the same slopes.
pub fn drawn_slopes(n: u32, max_deg: f64, draw: u64) -> Vec<f64> {
    let mut rng = crate::rng::Rng::seed(draw ^ SLOPE_STREAM);
    // 1 − u: u is in [0, 1), so the steepness is in (0, max_deg], never flat ground.
    (0..n).map(|k| (if k % 2 == 0 { -max_deg } else { max_deg }) * (1.0 - rng.uniform())).collect()
}

/// Mixed into a draw for its slopes' stream ("slopes" in ASCII): the same draw seeds the start
/// speeds' stream as it is.
const SLOPE_STREAM: u64 = 0x736c_6f70_6573;

/// Start speeds of `n` replicas: spread evenly over ±2 % of `v` (just `v` for one).
pub fn replica_speeds(v: f64, n: u32) -> Vec<f64> {
    let n = n.max(1);
    if n == 1 {
        return vec![v];
    }
    (0..n).map(|r| v * (1.0 + REPLICA_SPREAD * (2.0 * r as f64 / (n - 1) as f64 - 1.0))).collect()
}

/// Relative spread of the replicas' start speeds (±2 %).
pub const REPLICA_SPREAD: f64 = 0.02;

/// Start speeds of `n` replicas drawn for generation draw `draw` (`walk.fresh_trials`):
/// v · (1 + u), u uniform over ±[`REPLICA_SPREAD`], from a stream seeded by the draw alone, so
/// every genome of the generation, on any worker, walks the same speeds.
pub fn drawn_speeds(v: f64, n: u32, draw: u64) -> Vec<f64> {
    let mut rng = crate::rng::Rng::seed(draw);
    (0..n.max(1)).map(|_| v * (1.0 + rng.range(-REPLICA_SPREAD, REPLICA_SPREAD))).collect()
}

/// Metres of credit per second walked without a fall (see the module's error).
pub const SURVIVAL_M_PER_S: f64 = 0.5;
/// Metres of credit for ending the trial upright.
pub const COMPLETION_M: f64 = 10.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn credit_is_earned_by_stepping() {
        let m = |fell: bool, time_s: f64, distance_m: f64, strides: u32| biomim_physics::walk::TrialMetrics {
            mode: biomim_sim_biped::Mode::Sagittal,
            feedback: true,
            slope_deg: 0.0,
            duration_s: 60.0,
            fell,
            time_s,
            distance_m,
            mean_speed_m_s: distance_m / time_s,
            strides,
            stride_period_s: f64::NAN,
            stride_length_m: f64::NAN,
            cost_of_transport: f64::NAN,
            pushed: false,
            heading_end_rad: 0.0,
            sideways_max_m: 0.0,
            heading_range_rad: 0.0,
            pelvis_rotation_rad: f64::NAN,
            off_ground: false,
        };
        // A walker: 17 m in 46 strides, upright at 60 s: 17 + 30 + 10.
        assert!((credit(&m(false, 60.0, 17.0, 46)) - 57.0).abs() < 1e-12);
        // A glider: 12.7 m on feet that never left the ground: 0.1 m/s of standing only.
        assert!((credit(&m(false, 60.0, 12.7, 0)) - 6.0).abs() < 1e-12);
        // 10 strides of 0.5 m in 60 s: r = 0.5; all 5 m count.
        assert!((credit(&m(false, 60.0, 5.0, 10)) - (5.0 + 0.3 * 60.0 + 5.0)).abs() < 1e-12);
        // Stepping, then a fall: 3 strides in 8 s (r = 1), 4 m capped at 3; it beats standing.
        assert!((credit(&m(true, 8.0, 4.0, 3)) - (3.0 + 4.0)).abs() < 1e-12);
        assert!(credit(&m(true, 8.0, 4.0, 3)) > credit(&m(false, 60.0, 0.0, 0)));
        // Backward: no distance credit (1 stride in 2 s: r = 1).
        assert!((credit(&m(true, 2.0, -1.0, 1)) - 1.0).abs() < 1e-12);
        // The heading term: the walker above, its heading swinging over 1.3 rad.
        let weave = biomim_physics::walk::TrialMetrics { heading_range_rad: 1.3, ..m(false, 60.0, 17.0, 46) };
        let h = |heading_m_per_rad: f64| Charges { heading_m_per_rad, ..Charges::NONE };
        assert_eq!(trial_credit(&weave, Charges::NONE), credit(&weave), "no weight, no term");
        assert!((trial_credit(&weave, h(5.0)) - (57.0 - 6.5)).abs() < 1e-12);
        // A straighter walk of the same distance scores higher.
        let straight = biomim_physics::walk::TrialMetrics { heading_range_rad: 0.4, ..weave };
        assert!(trial_credit(&straight, h(5.0)) > trial_credit(&weave, h(5.0)));
        // At most the completion credit: a walker that turned round still beats a fall.
        let round = biomim_physics::walk::TrialMetrics { heading_range_rad: 4.0, ..weave };
        assert!((trial_credit(&round, h(5.0)) - 47.0).abs() < 1e-12);
        // A fall that spins pays nothing: 1 stride in 2 s, a turn of 3 rad.
        let spin = biomim_physics::walk::TrialMetrics { heading_range_rad: 3.0, ..m(true, 2.0, 0.5, 1) };
        assert_eq!(trial_credit(&spin, h(5.0)), credit(&spin));
        // The path term: the walker above, 14 m off its line at most, pays 1.5 m a metre...
        let p = |path_m_per_m: f64| Charges { path_m_per_m, ..Charges::NONE };
        let drift = biomim_physics::walk::TrialMetrics { sideways_max_m: 14.0, ..m(false, 60.0, 17.0, 46) };
        assert!((trial_credit(&drift, p(1.5)) - (57.0 - 21.0)).abs() < 1e-12);
        // ... a walker on its line outscores it, and a walker that drifts further scores less.
        let on_line = biomim_physics::walk::TrialMetrics { sideways_max_m: 0.5, ..drift };
        let off_edge = biomim_physics::walk::TrialMetrics { sideways_max_m: 20.0, ..drift };
        assert!(trial_credit(&on_line, p(1.5)) > trial_credit(&drift, p(1.5)) && trial_credit(&drift, p(1.5)) > trial_credit(&off_edge, p(1.5)));
        // ... falls pay it too (3 strides in 8 s, 0.4 m sideways), and no credit goes below 0.
        let fall = biomim_physics::walk::TrialMetrics { sideways_max_m: 0.4, ..m(true, 8.0, 4.0, 3) };
        assert!((trial_credit(&fall, p(1.5)) - (7.0 - 0.6)).abs() < 1e-12);
        let wide_fall = biomim_physics::walk::TrialMetrics { sideways_max_m: 9.0, ..fall };
        assert_eq!(trial_credit(&wide_fall, p(1.5)), 0.0);
        // Both terms: the heading's (capped at 10) and the path's add.
        let both = Charges { heading_m_per_rad: 5.0, path_m_per_m: 1.5, ..Charges::NONE };
        let weave_drift = biomim_physics::walk::TrialMetrics { heading_range_rad: 1.3, ..drift };
        assert!((trial_credit(&weave_drift, both) - (57.0 - 6.5 - 21.0)).abs() < 1e-12);
        // The knee shape: without its weight nothing changes, bit for bit, whatever r is.
        let k = |knee_shape_m: f64| Charges { knee_shape_m, ..Charges::NONE };
        let kr = |correlation: f64| KneeFit { correlation, range_gap: 0.0 };
        for r in [1.0, 0.3, -1.0, f64::NAN] {
            for range_gap in [0.0, 0.5, 1.0, f64::NAN] {
                let fit = KneeFit { correlation: r, range_gap };
                assert_eq!(trial_credit_with_knees(&weave_drift, fit, both).to_bits(), trial_credit(&weave_drift, both).to_bits(), "r = {r}, gap {range_gap}");
            }
        }
        // The walker above: knees correlating 0.1 cost 10 · 0.45 m, like the data's nothing,
        // opposite the whole 10 m (its completion credit), unread as opposite.
        let walker = m(false, 60.0, 17.0, 46);
        assert!((trial_credit_with_knees(&walker, kr(0.1), k(10.0)) - (57.0 - 4.5)).abs() < 1e-12);
        assert_eq!(trial_credit_with_knees(&walker, kr(1.0), k(10.0)), 57.0);
        assert!((trial_credit_with_knees(&walker, kr(-1.0), k(10.0)) - 47.0).abs() < 1e-12);
        assert_eq!(trial_credit_with_knees(&walker, kr(f64::NAN), k(10.0)), trial_credit_with_knees(&walker, kr(-1.0), k(10.0)));
        // Better knees score higher; a fall pays nothing for its knees.
        assert!(trial_credit_with_knees(&walker, kr(0.6), k(10.0)) > trial_credit_with_knees(&walker, kr(0.1), k(10.0)));
        let fall = m(true, 8.0, 4.0, 3);
        assert_eq!(trial_credit_with_knees(&fall, kr(-1.0), k(10.0)), credit(&fall));
        // With the heading's, at most the completion credit together: 6.5 + 4.5 m capped at 10.
        let bad_knees_weave = Charges { heading_m_per_rad: 5.0, knee_shape_m: 10.0, ..Charges::NONE };
        assert!((trial_credit_with_knees(&weave, kr(0.1), bad_knees_weave) - 47.0).abs() < 1e-12);
        assert!((trial_credit_with_knees(&weave, kr(0.8), bad_knees_weave) - (57.0 - 6.5 - 1.0)).abs() < 1e-12);
        // The knee range: knees swinging half the data's range (a gap of 0.5) cost 10 · 0.5 m;
        // the data's range nothing; a gap unread as the whole; the shape's charge adds; a fall
        // pays nothing; with the heading's, at most the completion credit.
        let g = |range_gap: f64| KneeFit { correlation: 1.0, range_gap };
        let kg = Charges { knee_range_m: 10.0, ..Charges::NONE };
        assert!((trial_credit_with_knees(&walker, g(0.5), kg) - (57.0 - 5.0)).abs() < 1e-12);
        assert_eq!(trial_credit_with_knees(&walker, g(0.0), kg), 57.0);
        assert_eq!(trial_credit_with_knees(&walker, g(f64::NAN), kg), trial_credit_with_knees(&walker, g(1.0), kg));
        assert!(trial_credit_with_knees(&walker, g(0.3), kg) > trial_credit_with_knees(&walker, g(0.5), kg), "higher knees, nearer the data's range, score more");
        let shape_and_range = Charges { knee_shape_m: 10.0, knee_range_m: 10.0, ..Charges::NONE };
        assert!((trial_credit_with_knees(&walker, KneeFit { correlation: 0.6, range_gap: 0.5 }, shape_and_range) - (57.0 - 2.0 - 5.0)).abs() < 1e-12);
        assert_eq!(trial_credit_with_knees(&fall, g(1.0), kg), credit(&fall));
        let all = Charges { heading_m_per_rad: 5.0, knee_range_m: 10.0, ..Charges::NONE };
        assert!((trial_credit_with_knees(&weave, g(0.5), all) - 47.0).abs() < 1e-12, "6.5 + 5 m capped at 10");
    }

    /// The knees' correlation with the data: a knee that walks the data's cycle from its own
    /// foot's heel strikes correlates 1 (the same curve, its strides any length), one a quarter
    /// of a cycle late less; strides before 10 s do not count, and a knee with none after it
    /// counts −1.
    #[test]
    fn the_knee_trace_correlates_each_knee_from_its_own_heel_strikes() {
        // A data-like knee: one swing-flexion bump a cycle, at 72 % (as the data's).
        let data: Vec<f64> = (0..50).map(|k| 5.0 + 55.0 * (-((k as f64 / 50.0 - 0.72) / 0.08).powi(2)).exp()).collect();
        let at = |phase: f64| 5.0 + 55.0 * (-((phase.rem_euclid(1.0) - 0.72) / 0.08).powi(2)).exp();
        // Strides of 0.9 s (right) and the left half a cycle later, ticks of 10 ms, 30 s; the
        // left knee `late` of a cycle behind its foot.
        let trace = |late: f64, seconds: f64| {
            let mut tr = KneeTrace::default();
            for i in 0..(seconds / 0.01) as usize {
                let t = i as f64 * 0.01;
                let (pr, pl) = (t / 0.9, t / 0.9 - 0.5);
                // Each foot down over the first 60 % of its cycle.
                tr.record(t, [at(pr), at(pl - late)], [pr.rem_euclid(1.0) < 0.6, pl.rem_euclid(1.0) < 0.6]);
            }
            tr
        };
        let in_step = trace(0.0, 30.0).fit(&data).correlation;
        assert!(in_step > 0.99, "{in_step}");
        let late = trace(0.25, 30.0).fit(&data).correlation;
        assert!(late < 0.6 && late > -0.5, "{late}: one knee in step (1), one a quarter late");
        // 9.5 s: every stride before 10 s, none counts: both −1.
        assert_eq!(trace(0.0, 9.5).fit(&data).correlation, -1.0);
        // Heel strikes found only from 10 s on: a trace whose right knee is flat is −1 for it.
        let mut flat = KneeTrace::default();
        for i in 0..3000 {
            let t = i as f64 * 0.01;
            let (pr, pl) = (t / 0.9, t / 0.9 - 0.5);
            flat.record(t, [10.0, at(pl)], [pr.rem_euclid(1.0) < 0.6, pl.rem_euclid(1.0) < 0.6]);
        }
        let r = flat.fit(&data).correlation;
        assert!((r - (-1.0 + 1.0) / 2.0).abs() < 0.01, "{r}: a flat knee (−1) and one in step (1)");
        // The range gap: knees swinging the data's range (55°) none, a flat one the whole gap.
        let in_step = trace(0.0, 30.0).fit(&data);
        assert!(in_step.range_gap < 0.02, "{in_step:?}");
        let flat_fit = flat.fit(&data);
        assert!((flat_fit.range_gap - 0.5).abs() < 0.02, "{flat_fit:?}: a flat knee (1) and one in step (about 0)");
        // Knees swinging half the data's range: a gap of a half; their shape the same (r ~ 1).
        let mut half = KneeTrace::default();
        for i in 0..3000 {
            let t = i as f64 * 0.01;
            let (pr, pl) = (t / 0.9, t / 0.9 - 0.5);
            half.record(t, [5.0 + (at(pr) - 5.0) / 2.0, 5.0 + (at(pl) - 5.0) / 2.0], [pr.rem_euclid(1.0) < 0.6, pl.rem_euclid(1.0) < 0.6]);
        }
        let h = half.fit(&data);
        assert!((h.range_gap - 0.5).abs() < 0.02 && h.correlation > 0.99, "{h:?}");
        // 9.5 s: no stride counts: the whole gap.
        assert_eq!(trace(0.0, 9.5).fit(&data).range_gap, 1.0);
    }

    #[test]
    fn genomes_of_every_length_decode() {
        let x = |n: usize| (0..n).map(|i| if i == 18 { 3.0 } else { 1.5 }).collect::<Vec<f64>>();
        // Sagittal (15) and free genomes from before the waist gene (18): the waist as fitted.
        for n in [GENES, GENES_FREE_V1] {
            assert_eq!(WalkTuning::decode(&x(n)).unwrap().feedback.waist, 1.0, "{n} genes");
        }
        let free = WalkTuning::decode(&x(GENES_FREE)).unwrap().feedback;
        assert_eq!((free.waist, free.roll), (0.5, 0.75));
        assert_eq!((free.yaw, free.yaw_rate, free.steer), (0.0, 0.0, 0.0), "no heading servo without its genes");
        let rot = WalkTuning::decode(&x(GENES_ROTATION)).unwrap().feedback;
        assert_eq!((rot.waist, rot.roll, rot.yaw, rot.yaw_rate, rot.steer), (0.5, 0.75, 0.25, 0.075, 0.125));
        for n in [14, 16, 20, 23, 25] {
            let e = WalkTuning::decode(&x(n)).unwrap_err();
            assert!(e.contains(&format!("{n} walk genes")), "{e}");
        }
        // Without the knees' genes the knees are the shared genes' alone.
        for n in [GENES, GENES_FREE_V1, GENES_FREE, GENES_ROTATION] {
            let t = WalkTuning::decode(&x(n)).unwrap();
            assert_eq!((t.feedback.knee_amplitude, t.knee_stiffness), (1.0, 1.0), "{n} genes");
        }
        // With them (the last two genes, 1.5 and then -3 here), every other gene reads as
        // in its mode without them.
        for (mode, sagittal, rotation) in [(GENES, true, false), (GENES_FREE, false, false), (GENES_ROTATION, false, true)] {
            let n = genes(sagittal, rotation, true);
            assert_eq!(n, mode + KNEE_GENES);
            let mut v = x(mode);
            v.extend([1.5, -3.0]);
            let (with, without) = (WalkTuning::decode(&v).unwrap(), WalkTuning::decode(&x(mode)).unwrap());
            assert_eq!((with.feedback.knee_amplitude, with.knee_stiffness), ((1.5f64 / 6.0).exp(), (-0.5f64).exp()), "{mode} genes and the knees'");
            let strip = |t: WalkTuning| WalkTuning { knee_stiffness: 1.0, feedback: Feedback { knee_amplitude: 1.0, ..t.feedback }, ..t };
            assert_eq!(strip(with), without, "{mode} genes and the knees'");
        }
    }

    /// The knees' factor is exp(x/6) but exactly 1 at the paper's codes nearest 0 (a seed genome
    /// without the genes is padded with one of them: `crate::engine::seed_codes`), and no other
    /// code of that coding gives 1.
    #[test]
    fn a_knee_gene_is_neutral_at_the_codes_nearest_zero_alone() {
        let c = crate::genome::Coding::PAPER;
        assert_eq!(knee_factor(c.value(c.code(0.0))), 1.0);
        let neutral: Vec<u32> = (0..c.levels()).filter(|&code| knee_factor(c.value(code)) == 1.0).collect();
        assert_eq!(neutral, vec![2047, 2048]);
        assert_eq!(knee_factor(c.value(2049)), (c.value(2049) / 6.0).exp());
        assert!((knee_factor(6.141) - 2.78292).abs() < 1e-5 && (knee_factor(-6.141) - 0.35934).abs() < 1e-5);
    }

    /// The knees' stiffness scales the knee joints' k and c on top of the shared scale, and no
    /// other joint's.
    #[test]
    fn the_knee_stiffness_scales_the_knee_joints_alone() {
        let x: Vec<f64> = (0..genes(false, true, true)).map(|i| if i == GENES_ROTATION + 1 { 3.0 } else { 1.2 }).collect();
        let t = WalkTuning::decode(&x).unwrap();
        let plain = WalkTuning { knee_stiffness: 1.0, ..t };
        let w = WalkProblem { hip_rotation: true, sagittal: false, knee_genes: true, ..problem() };
        let (a, b) = (t.trial(&w, 0.01, [0.0; 9]).biped, plain.trial(&w, 0.01, [0.0; 9]).biped);
        for k in 0..9 {
            let f = if k == biomim_cpg::biped::KNEE_R || k == biomim_cpg::biped::KNEE_L { 0.5f64.exp() } else { 1.0 };
            assert_eq!((a.joints[k].k, a.joints[k].c), (b.joints[k].k * f, b.joints[k].c * f), "joint {k}");
            assert_eq!((a.joints[k].tau_max, a.joints[k].min, a.joints[k].max), (b.joints[k].tau_max, b.joints[k].min, b.joints[k].max), "joint {k}");
        }
        assert_eq!((a.hip_abduction, a.hip_rotation), (b.hip_abduction, b.hip_rotation));
    }

    #[test]
    fn run_genomes_read_from_hex_in_both_modes() {
        let c = crate::genome::Coding::PAPER;
        let hex = |genes: usize| crate::genome::Genome::from_codes(&vec![2048; genes], &c).to_hex();
        assert_eq!(genome_from_hex(&hex(GENES), true, false, false, &c).unwrap().genes(&c), GENES);
        assert_eq!(genome_from_hex(&hex(GENES_FREE), false, false, false, &c).unwrap().genes(&c), GENES_FREE);
        assert_eq!(genome_from_hex(&hex(GENES_FREE_V1), false, false, false, &c).unwrap().genes(&c), GENES_FREE_V1);
        assert_eq!(genome_from_hex(&hex(GENES_ROTATION), false, true, false, &c).unwrap().genes(&c), GENES_ROTATION);
        for (sagittal, rotation) in [(true, false), (false, false), (false, true)] {
            let n = genes(sagittal, rotation, true);
            assert_eq!(genome_from_hex(&hex(n), sagittal, rotation, true, &c).unwrap().genes(&c), n);
            // A run with the knees' genes reads its own genomes only, and one without them not its.
            assert!(genome_from_hex(&hex(n - KNEE_GENES), sagittal, rotation, true, &c).unwrap_err().contains("hex digits"));
            assert!(genome_from_hex(&hex(n), sagittal, rotation, false, &c).unwrap_err().contains("hex digits"));
        }
        assert!(genome_from_hex(&hex(GENES_FREE_V1), false, false, true, &c).unwrap_err().contains("hex digits"));
        // A hip-rotation run reads its own genomes only (not a 19-gene one as if it were).
        assert!(genome_from_hex(&hex(GENES_FREE), false, true, false, &c).unwrap_err().contains("hex digits"));
        // A sagittal run does not take a free genome.
        assert!(genome_from_hex(&hex(GENES_FREE), true, false, false, &c).unwrap_err().contains("hex digits"));
    }

    #[test]
    fn replicas_spread_the_start_speed_evenly() {
        assert_eq!(replica_speeds(0.5, 1), vec![0.5]);
        let v = replica_speeds(0.5, 3);
        assert_eq!(v.len(), 3);
        assert!((v[0] - 0.49).abs() < 1e-12 && (v[1] - 0.5).abs() < 1e-12 && (v[2] - 0.51).abs() < 1e-12, "{v:?}");
        let v = replica_speeds(1.0, 5);
        assert!((v[0] - 0.98).abs() < 1e-12 && (v[4] - 1.02).abs() < 1e-12 && (v[2] - 1.0).abs() < 1e-12, "{v:?}");
    }

    #[test]
    fn fresh_replicas_are_drawn_per_generation() {
        let a = drawn_speeds(1.0, 3, 7);
        assert_eq!(a, drawn_speeds(1.0, 3, 7), "a draw is a pure function of its number");
        assert_ne!(a, drawn_speeds(1.0, 3, 8), "another generation walks other speeds");
        assert!(a.iter().all(|s| (s - 1.0).abs() <= REPLICA_SPREAD), "{a:?}");
        // Not the fixed grid (−2 %, 0, +2 %).
        assert!(a.iter().zip(replica_speeds(1.0, 3)).all(|(x, y)| x != &y), "{a:?}");
        // Over many draws they fill the spread.
        let all: Vec<f64> = (1..200).flat_map(|d| drawn_speeds(1.0, 3, d)).collect();
        let (lo, hi) = all.iter().fold((f64::MAX, f64::MIN), |(l, h), &s| (l.min(s), h.max(s)));
        assert!(lo < 0.981 && hi > 1.019, "{lo} {hi}");
    }

    fn problem() -> WalkProblem {
        WalkProblem {
            trial_s: 60.0,
            sagittal: true,
            slope_deg: 0.0,
            friction: 0.9,
            warm_up_s: 3.0,
            replicas: 3,
            joints: biomim_protocol::physics::Joints::Impulse,
            solver_iterations: 2,
            pgs_iterations: 4,
            friction_in_bias_pass: false,
            stabilization_iterations: 1,
            slope_replicas_deg: 0.0,
            fresh_trials: false,
            draw: 0,
            heading_frame: false,
            ground_half_width_m: 20.0,
            hip_rotation: false,
            heading_m_per_rad: 0.0,
            path_m_per_m: 0.0,
            knee_shape_m: 0.0,
            knee_range_m: 0.0,
            knee_genes: false,
            slope_lean: 0.0,
            stance_feed: biomim_protocol::ga::StanceFeed::Extend,
            phase_reset: biomim_protocol::ga::PhaseReset::None,
            drawn_slopes: 0,
        }
    }

    #[test]
    fn slope_replicas_add_a_walk_down_and_one_up() {
        let w = problem();
        let flat = replica_trials(1.0, &w);
        assert_eq!(flat.len(), 3);
        assert!(flat.iter().all(|&(_, s)| s == 0.0));
        let t = replica_trials(1.0, &WalkProblem { slope_replicas_deg: 3.0, ..w });
        assert_eq!(&t[..3], &flat[..]);
        assert_eq!(&t[3..], &[(1.0, -3.0), (1.0, 3.0)]);
        // Drawn slopes come after the two, at the tuned speed, within them, down and up by
        // turns, the same for the same draw and other for another, whatever the flat count.
        let d = WalkProblem { slope_replicas_deg: 6.0, drawn_slopes: 4, fresh_trials: true, draw: 11, ..w };
        let t = replica_trials(1.0, &d);
        assert_eq!((t.len(), &t[3..5]), (9, &[(1.0, -6.0), (1.0, 6.0)][..]));
        let s: Vec<f64> = t[5..].iter().map(|&(v, s)| if v == 1.0 { s } else { f64::NAN }).collect();
        assert!(s.iter().enumerate().all(|(k, &x)| x != 0.0 && x.abs() <= 6.0 && (x < 0.0) == (k % 2 == 0)), "{s:?}");
        assert_eq!(s, drawn_slopes(4, 6.0, 11));
        assert_eq!(replica_trials(1.0, &WalkProblem { replicas: 5, ..d })[7..], t[5..]);
        assert_ne!(drawn_slopes(4, 6.0, 12), s);
        assert_ne!(drawn_slopes(4, 6.0, 11)[..2], drawn_slopes(4, 6.0, 11)[2..], "each trial its own angle");
        // The stream is part of every run's record: the first four slopes of the default seed's
        // step-(vi) pick draw, as computed apart from this crate (a Python xoshiro256**; README,
        // "Slopes drawn between"). A change here changes what every run with drawn slopes walked.
        let pick = drawn_slopes(4, 6.0, 9_482_140_534_615_710_809);
        for (got, want) in pick.iter().zip([-3.612545324847583, 2.905684196544928, -2.7617183656897524, 5.821140589304047]) {
            assert!((got - want).abs() < 1e-12, "{pick:?}");
        }
    }
}
