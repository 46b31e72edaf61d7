//! Messages and keys of the TOPS planner service (paper section III).
//!
//! A client sends a [`PlanRequest`] (the task: start, target motion, timing, noise; the model and
//! α) to the planner's queryable `biomim/tops-planner/<instance>/plan` ([`plan`]); the planner
//! answers with a [`PlanReply`] (the hand path, speed profile, commands and the table's figures)
//! or, for a bad or infeasible task, an error reply carrying a [`PlanFailure`] that says what is
//! wrong (and which field, when one is to blame).
//!
//! Units are in the field names: `_m`, `_s`, `_mps` (m/s), `_mps2` (m/s²), `_nm` (N·m).
//! Coordinates: the shoulder is at the origin, x to the right, y away from the body.

use crate::keys::ROOT;
use crate::{check_finite, check_id, Message};
use serde::{Deserialize, Serialize};

/// Service name in keys and in `biomim service NAME`.
pub const SERVICE: &str = "tops-planner";

/// Queryable of a planner instance: a [`PlanRequest`] in, a [`PlanReply`] (or an error reply
/// with a [`PlanFailure`]) out.
pub fn plan(instance: &str) -> String {
    format!("{ROOT}/{SERVICE}/{instance}/plan")
}

/// The trajectory models of the paper's comparison (Fig. 6), plus minimum variance.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Hash)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryModel {
    /// Flash & Hogan 1985 (paper ref. [26]).
    MinimumJerk,
    /// Uno, Kawato & Suzuki 1989 (ref. [27]).
    MinimumTorqueChange,
    /// Nakano et al. 1999 (ref. [28]).
    MinimumCommandedTorqueChange,
    /// Harris & Wolpert 1998 (ref. [29]); not in Fig. 6.
    MinimumVariance,
    /// TOPS(α), equation (4).
    Tops,
}

impl TrajectoryModel {
    pub const ALL: [TrajectoryModel; 5] = [
        TrajectoryModel::MinimumJerk,
        TrajectoryModel::MinimumTorqueChange,
        TrajectoryModel::MinimumCommandedTorqueChange,
        TrajectoryModel::MinimumVariance,
        TrajectoryModel::Tops,
    ];

    /// The paper's abbreviation: MJ, MTC, MCTC, MV, TOPS.
    pub fn label(self) -> &'static str {
        match self {
            TrajectoryModel::MinimumJerk => "MJ",
            TrajectoryModel::MinimumTorqueChange => "MTC",
            TrajectoryModel::MinimumCommandedTorqueChange => "MCTC",
            TrajectoryModel::MinimumVariance => "MV",
            TrajectoryModel::Tops => "TOPS",
        }
    }
}

/// The moving target (paper III.B (3)): it appears at time `t_f` at `offset_m` from the start
/// and moves with constant acceleration until `t_e`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct TargetMotion {
    /// Target centre at t_f, relative to the hand's start (paper: (0.3, 0) m).
    pub offset_m: [f64; 2],
    /// Velocity at t_f (paper: (0, 0.8) m/s).
    pub velocity_mps: [f64; 2],
    /// Constant acceleration (paper: (0, −3.2) m/s²).
    pub acceleration_mps2: [f64; 2],
    /// Target circle diameter D_T (paper: 0.05 m).
    pub diameter_m: f64,
}

/// Timing of the task.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Timing {
    /// Ballistic movement time t_f (paper: 0.5 s).
    pub t_f_s: f64,
    /// End of tracking t_e (paper: 1 s).
    pub t_e_s: f64,
    /// Command step of the plant and planners; must divide t_f and t_e (default 0.01 s).
    pub dt_s: f64,
}

/// Signal-dependent noise: command `u` executed as `u(1 + kε)`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct NoiseSpec {
    /// Coefficient of variation per step of `dt_s`; `null` = calibrate it.
    pub k: Option<f64>,
    /// When calibrating: the end-point SD (per-axis RMS) of a plain minimum-jerk reach over the
    /// target offset in t_f (default 0.0075 m).
    pub calibration_sd_m: f64,
}

/// One planning task.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct TaskSpec {
    /// Hand start (at rest), relative to the shoulder.
    pub start_m: [f64; 2],
    pub target: TargetMotion,
    pub timing: Timing,
    pub noise: NoiseSpec,
    /// Optional bound |u_j| ≤ limit on every command. Minimum variance plans under it (a QP
    /// with inequalities); for the other models it is a check: a plan whose command exceeds it
    /// is refused as infeasible.
    #[serde(default)]
    pub command_limit_nm: Option<f64>,
}

/// A task field that is out of range: `field` is its path in the request, e.g.
/// `task.timing.t_f_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    pub field: String,
    pub reason: String,
}

impl std::fmt::Display for FieldError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

fn field(field: &str, reason: String) -> FieldError {
    FieldError { field: field.to_string(), reason }
}

fn finite2(name: &str, v: [f64; 2]) -> Result<(), FieldError> {
    check_finite(name, &v).map_err(|e| field(name, e))
}

impl TaskSpec {
    /// The paper's moving-target task (section III.B–C) with the default start
    /// (−0.15, 0.35) m, dt = 10 ms and the noise calibrated to a 0.75 cm end-point SD.
    pub fn paper() -> Self {
        TaskSpec {
            start_m: [-0.15, 0.35],
            target: TargetMotion { offset_m: [0.3, 0.0], velocity_mps: [0.0, 0.8], acceleration_mps2: [0.0, -3.2], diameter_m: 0.05 },
            timing: Timing { t_f_s: 0.5, t_e_s: 1.0, dt_s: 0.01 },
            noise: NoiseSpec { k: None, calibration_sd_m: 0.0075 },
            command_limit_nm: None,
        }
    }

    /// Range checks that need no arm model; the first problem found, naming its field.
    pub fn check_fields(&self) -> Result<(), FieldError> {
        finite2("task.start_m", self.start_m)?;
        let t = &self.target;
        finite2("task.target.offset_m", t.offset_m)?;
        finite2("task.target.velocity_mps", t.velocity_mps)?;
        finite2("task.target.acceleration_mps2", t.acceleration_mps2)?;
        if !(t.diameter_m.is_finite() && t.diameter_m > 0.0 && t.diameter_m <= 1.0) {
            return Err(field("task.target.diameter_m", format!("{} must be finite, > 0 and <= 1 m", t.diameter_m)));
        }
        let tm = &self.timing;
        if !(tm.t_f_s.is_finite() && tm.t_f_s > 0.0) {
            return Err(field("task.timing.t_f_s", format!("{} must be finite and > 0", tm.t_f_s)));
        }
        if !tm.t_e_s.is_finite() || tm.t_e_s <= tm.t_f_s || tm.t_e_s > 10.0 {
            return Err(field("task.timing.t_e_s", format!("{} must be finite, > t_f_s = {} and <= 10 s", tm.t_e_s, tm.t_f_s)));
        }
        if !(tm.dt_s.is_finite() && tm.dt_s >= 1e-4 && tm.dt_s <= 0.05) {
            return Err(field("task.timing.dt_s", format!("{} must be in [0.0001, 0.05] s", tm.dt_s)));
        }
        for (name, v) in [("task.timing.t_f_s", tm.t_f_s), ("task.timing.t_e_s", tm.t_e_s)] {
            let n = (v / tm.dt_s).round();
            if (n * tm.dt_s - v).abs() > 1e-9 * v.max(1.0) {
                return Err(field(name, format!("{v} is not a whole number of dt_s = {}", tm.dt_s)));
            }
        }
        if tm.t_e_s / tm.dt_s > 5000.5 {
            return Err(field("task.timing.dt_s", format!("t_e_s / dt_s = {:.0} steps exceeds 5000", tm.t_e_s / tm.dt_s)));
        }
        if let Some(k) = self.noise.k {
            if !(k.is_finite() && (0.0..=10.0).contains(&k)) {
                return Err(field("task.noise.k", format!("{k} must be finite and in [0, 10]")));
            }
        }
        let sd = self.noise.calibration_sd_m;
        if !(sd.is_finite() && sd > 0.0 && sd <= 0.1) {
            return Err(field("task.noise.calibration_sd_m", format!("{sd} must be finite, > 0 and <= 0.1 m")));
        }
        if let Some(l) = self.command_limit_nm {
            if !(l.is_finite() && l > 0.0) {
                return Err(field("task.command_limit_nm", format!("{l} must be finite and > 0")));
            }
        }
        Ok(())
    }
}

/// A planning request.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PlanRequest {
    /// Echoed in the reply; one key chunk (`[A-Za-z0-9_.-]`, 1..=64).
    pub request_id: String,
    pub task: TaskSpec,
    pub model: TrajectoryModel,
    /// α of equation (4), >= 0; used by TOPS (the other models report C_T at this α).
    pub alpha: f64,
    /// Noisy executions of the plan to measure the share of time in the target (0 = none;
    /// at most 200 000).
    pub monte_carlo_rollouts: u32,
    /// Seed of the Monte Carlo rollouts.
    pub seed: u64,
}

/// Largest accepted number of Monte Carlo rollouts per request.
pub const MAX_ROLLOUTS: u32 = 200_000;
/// Largest accepted α.
pub const MAX_ALPHA: f64 = 1e6;

impl PlanRequest {
    /// [`Message::validate`] with the offending field named.
    pub fn check_fields(&self) -> Result<(), FieldError> {
        check_id("request_id", &self.request_id).map_err(|e| field("request_id", e))?;
        self.task.check_fields()?;
        if !(self.alpha.is_finite() && self.alpha >= 0.0 && self.alpha <= MAX_ALPHA) {
            return Err(field("alpha", format!("{} must be finite and in [0, {MAX_ALPHA}]", self.alpha)));
        }
        if self.monte_carlo_rollouts > MAX_ROLLOUTS {
            return Err(field("monte_carlo_rollouts", format!("{} exceeds {MAX_ROLLOUTS}", self.monte_carlo_rollouts)));
        }
        Ok(())
    }
}

impl Message for PlanRequest {
    const KIND: &'static str = "tops.plan_request";
    fn validate(&self) -> Result<(), String> {
        self.check_fields().map_err(|e| e.to_string())
    }
}

/// One row of the comparison table (the ballistic part 0..t_f for the path figures).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TableRow {
    /// MJ, MTC, MCTC, MV, TOPS(α).
    pub model: String,
    pub alpha: f64,
    /// Largest deviation of the ballistic path from the start–end chord, signed: > 0 on the
    /// side the target moves to (the paper's "convex" side), < 0 on the other side.
    pub signed_deviation_m: f64,
    /// Largest deviation on each side (>= 0 and <= 0).
    pub max_deviation_target_side_m: f64,
    pub max_deviation_other_side_m: f64,
    /// Ballistic path length over chord length.
    pub path_over_chord: f64,
    /// Peak hand speed over 0..t_f and its time.
    pub peak_speed_mps: f64,
    pub peak_speed_time_s: f64,
    /// T_A: the predicted time-average probability that the hand is in the target over t_f..t_e.
    pub task_achievement: f64,
    /// ∫₀^{t_e} Σ τ_j² dt / t_e (N²·m²) of the predicted mean torque.
    pub energy_n2m2: f64,
    /// α times the normalised energy, the second term of equation (4).
    pub energy_term: f64,
    /// C_T of equation (4) at this row's α.
    pub cost: f64,
    /// Wall-clock time of the model's solve (s).
    pub solve_time_s: f64,
}

impl TableRow {
    pub fn check(&self) -> Result<(), String> {
        check_finite(
            "table row",
            &[
                self.alpha,
                self.signed_deviation_m,
                self.max_deviation_target_side_m,
                self.max_deviation_other_side_m,
                self.path_over_chord,
                self.peak_speed_mps,
                self.peak_speed_time_s,
                self.task_achievement,
                self.energy_n2m2,
                self.energy_term,
                self.cost,
                self.solve_time_s,
            ],
        )?;
        if !(0.0..=1.0).contains(&self.task_achievement) {
            return Err(format!("task_achievement {} is not in [0, 1]", self.task_achievement));
        }
        Ok(())
    }
}

/// Monte Carlo execution of a plan on the noisy arm.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct MonteCarloShare {
    pub rollouts: u32,
    /// Measured mean share of t_f..t_e with the hand inside the target circle.
    pub share_in_target: f64,
    /// Its standard error.
    pub standard_error: f64,
    /// The planner's T_A for the same plan.
    pub planner_task_achievement: f64,
}

/// How the model was solved and how well.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SolverInfo {
    /// e.g. "closed-form quintic", "Gauss-Newton, dense KKT", "BFGS on RBF weights".
    pub method: String,
    /// "solved" (only solved plans are replied; failures are errors).
    pub status: String,
    pub iterations: u32,
    /// The solver's own optimality/feasibility residual (see `method`).
    pub residual: f64,
    /// Largest boundary-condition or constraint violation (0 when there is none).
    pub constraint_violation: f64,
}

/// The planner's answer.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PlanReply {
    pub request_id: String,
    pub model: TrajectoryModel,
    pub alpha: f64,
    /// The noise coefficient used (given or calibrated).
    pub noise_k: f64,
    /// The energy normalisation of equation (4) (N²·m²): energy_term = α · energy / this.
    pub energy_ref_n2m2: f64,
    /// Sample interval of `hand_m` and `speed_mps` (from 0 to t_e).
    pub path_dt_s: f64,
    /// The model's hand path (planned path for MJ/MTC/MCTC, predicted mean for MV/TOPS).
    pub hand_m: Vec<[f64; 2]>,
    pub speed_mps: Vec<f64>,
    /// The motor command per step of `dt_s` (N·m), 0..t_e.
    pub commands_nm: Vec<[f64; 2]>,
    pub row: TableRow,
    pub monte_carlo: Option<MonteCarloShare>,
    pub solver: SolverInfo,
}

impl Message for PlanReply {
    const KIND: &'static str = "tops.plan_reply";
    fn validate(&self) -> Result<(), String> {
        check_id("request_id", &self.request_id)?;
        check_finite("scalars", &[self.alpha, self.noise_k, self.energy_ref_n2m2, self.path_dt_s])?;
        // Both are finite here (checked above).
        if self.path_dt_s <= 0.0 || self.energy_ref_n2m2 <= 0.0 {
            return Err("path_dt_s and energy_ref_n2m2 must be > 0".into());
        }
        if self.hand_m.is_empty() || self.hand_m.len() != self.speed_mps.len() {
            return Err(format!("{} hand samples and {} speeds (need equal, >= 1)", self.hand_m.len(), self.speed_mps.len()));
        }
        if self.hand_m.len() > 100_000 || self.commands_nm.len() > 100_000 {
            return Err("more than 100000 samples".into());
        }
        let flat: Vec<f64> = self.hand_m.iter().flatten().copied().collect();
        check_finite("hand_m", &flat)?;
        check_finite("speed_mps", &self.speed_mps)?;
        let flat: Vec<f64> = self.commands_nm.iter().flatten().copied().collect();
        check_finite("commands_nm", &flat)?;
        self.row.check()?;
        if let Some(mc) = &self.monte_carlo {
            check_finite("monte_carlo", &[mc.share_in_target, mc.standard_error, mc.planner_task_achievement])?;
        }
        check_finite("solver", &[self.solver.residual, self.solver.constraint_violation])?;
        Ok(())
    }
}

/// The error reply: what is wrong with the task, or why it could not be planned.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PlanFailure {
    /// The request's id, or "" when the request could not be parsed.
    pub request_id: String,
    /// The offending request field (e.g. `task.timing.t_e_s`), when one is to blame.
    pub field: Option<String>,
    /// "invalid_task", "infeasible" or "solver_failed".
    pub category: String,
    pub error: String,
}

impl Message for PlanFailure {
    const KIND: &'static str = "tops.plan_failure";
    fn validate(&self) -> Result<(), String> {
        if self.error.is_empty() {
            return Err("empty error".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{decode, encode, ProtocolError};

    fn request() -> PlanRequest {
        PlanRequest { request_id: "r1".into(), task: TaskSpec::paper(), model: TrajectoryModel::Tops, alpha: 5.0, monte_carlo_rollouts: 10_000, seed: 7 }
    }

    #[test]
    fn key_and_round_trip() {
        assert_eq!(plan("p1"), "biomim/tops-planner/p1/plan");
        let r = request();
        let back: PlanRequest = decode(&encode(&r)).unwrap();
        assert_eq!(back, r);
        // The wire form is plain JSON a third-party client can write.
        let text = String::from_utf8(encode(&r)).unwrap();
        assert!(text.contains("\"model\":\"tops\""), "{text}");
        assert!(text.contains("\"k\":null"));
    }

    #[test]
    fn bad_fields_are_named() {
        let cases: Vec<(Box<dyn Fn(&mut PlanRequest)>, &str)> = vec![
            (Box::new(|r| r.task.timing.t_f_s = -0.5), "task.timing.t_f_s"),
            (Box::new(|r| r.task.timing.t_e_s = 0.5), "task.timing.t_e_s"),
            (Box::new(|r| r.task.timing.t_e_s = f64::NAN), "task.timing.t_e_s"),
            (Box::new(|r| r.task.target.diameter_m = 0.0), "task.target.diameter_m"),
            (Box::new(|r| r.task.target.velocity_mps[1] = f64::INFINITY), "task.target.velocity_mps"),
            (Box::new(|r| r.alpha = -1.0), "alpha"),
            (Box::new(|r| r.task.timing.dt_s = 0.03), "task.timing.t_f_s"),
            (Box::new(|r| r.task.noise.k = Some(-0.1)), "task.noise.k"),
            (Box::new(|r| r.request_id = "a/b".into()), "request_id"),
            (Box::new(|r| r.monte_carlo_rollouts = MAX_ROLLOUTS + 1), "monte_carlo_rollouts"),
            (Box::new(|r| r.task.command_limit_nm = Some(0.0)), "task.command_limit_nm"),
        ];
        for (mutate, name) in cases {
            let mut r = request();
            mutate(&mut r);
            let e = r.check_fields().unwrap_err();
            assert_eq!(e.field, name, "{e}");
            // decode rejects it too, with the field in the message.
            match decode::<PlanRequest>(&encode(&r)) {
                Err(ProtocolError::Invalid { detail, .. }) => assert!(detail.contains(name)),
                // NaN and infinity become `null` in JSON, which does not parse as a number.
                Err(ProtocolError::Json { .. }) => {}
                other => panic!("{name}: {other:?}"),
            }
        }
        assert!(request().check_fields().is_ok());
    }

    #[test]
    fn reply_validation() {
        let row = TableRow {
            model: "MJ".into(),
            alpha: 0.0,
            signed_deviation_m: -0.09,
            max_deviation_target_side_m: 0.0,
            max_deviation_other_side_m: -0.09,
            path_over_chord: 1.28,
            peak_speed_mps: 1.2,
            peak_speed_time_s: 0.24,
            task_achievement: 0.8,
            energy_n2m2: 3.0,
            energy_term: 0.0,
            cost: 0.2,
            solve_time_s: 1e-6,
        };
        let mut reply = PlanReply {
            request_id: "r1".into(),
            model: TrajectoryModel::MinimumJerk,
            alpha: 0.0,
            noise_k: 0.3,
            energy_ref_n2m2: 300.0,
            path_dt_s: 0.005,
            hand_m: vec![[0.0, 0.0]; 3],
            speed_mps: vec![0.0; 3],
            commands_nm: vec![[0.0, 0.0]; 2],
            row,
            monte_carlo: None,
            solver: SolverInfo { method: "closed form".into(), status: "solved".into(), iterations: 0, residual: 0.0, constraint_violation: 0.0 },
        };
        assert!(reply.validate().is_ok());
        let back: PlanReply = decode(&encode(&reply)).unwrap();
        assert_eq!(back, reply);
        reply.speed_mps.pop();
        assert!(reply.validate().is_err());
        reply.speed_mps.push(0.0);
        reply.row.task_achievement = 1.5;
        assert!(reply.validate().is_err());
    }
}
