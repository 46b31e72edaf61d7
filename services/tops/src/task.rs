//! The moving-target task of the paper (section III.B) and its validation.
//!
//! The hand starts at rest at `start`. At the ballistic time t_f a target circle of diameter
//! D_T appears at `start + offset` and moves with constant acceleration,
//! `c(t) = c_f + v (t − t_f) + ½ a (t − t_f)²` for t_f ≤ t ≤ t_e. In the paper: offset
//! (0.3, 0) m, v = (0, 0.8) m/s, a = (0, −3.2) m/s², D_T = 0.05 m, t_f = 0.5 s, t_e = 1 s, so
//! the target rises 0.1 m and is back on the start line at t_e (NOTES.md).
//!
//! Time is discretised in steps of dt (default 10 ms): the command is held over each step, the
//! task achievement is evaluated at the step times t_j = j·dt, j = n_f … n_e (n_f = t_f/dt,
//! n_e = t_e/dt), with trapezoid weights summing to 1, so T_A is the time-average over
//! [t_f, t_e] of the probability that the hand is in the target.
//!
//! Validation ([`Task::new`]) turns every bad input into a [`PlanError::InvalidTask`] naming
//! the request field: the range checks of [`TaskSpec::check_fields`], and the arm-dependent
//! ones: the start and the whole target-centre path must be reachable.

use crate::evaluate::{evaluate_commands, Evaluation};
use crate::minimum_jerk::MinimumJerk;
use crate::quadrature::DiscQuadrature;
use crate::PlanError;
use biomim_protocol::tops::TaskSpec;
use biomim_sim_arm::{calibrate_noise, whole_steps, Arm, Calibration, Jet, State};

/// Energy normalisation of equation (4) (module `tops` docs): the energy term is
/// `α · E / E_ref` with `E_ref = ENERGY_REF_FACTOR · E_MJ`, E_MJ the energy of the minimum-jerk
/// plan of the same task. With 100, α is "the price, in percentage points of T_A, of spending
/// the minimum-jerk plan's energy": α = 5 makes an MJ-sized energy cost 0.05, the size of the
/// (1 − T_A) shortfall at the calibrated noise level, so neither term swamps the other.
pub const ENERGY_REF_FACTOR: f64 = 100.0;

/// A validated task, with the arm, its start posture and the noise level resolved.
#[derive(Debug, Clone)]
pub struct Task {
    pub spec: TaskSpec,
    pub arm: Arm,
    /// Hand start (m) and its joint angles.
    pub start: [f64; 2],
    pub q_start: [f64; 2],
    /// Rest state at the start.
    pub x0: State,
    /// Target centre at t_f (absolute, m), velocity, acceleration, radius.
    pub target_f: [f64; 2],
    pub target_v: [f64; 2],
    pub target_a: [f64; 2],
    pub radius: f64,
    pub t_f: f64,
    pub t_e: f64,
    pub dt: f64,
    pub n_f: usize,
    pub n_e: usize,
    /// The noise coefficient used and, when it was calibrated, how.
    pub k: f64,
    pub calibration: Option<Calibration>,
    pub command_limit: Option<f64>,
    /// E_ref of the energy term (N²·m²).
    pub energy_ref: f64,
    /// Tracking-window weights ω_j, j = n_f..=n_e (index j − n_f), Σ ω = 1.
    pub weights: Vec<f64>,
    pub quadrature: DiscQuadrature,
}

fn invalid(field: &str, reason: String) -> PlanError {
    PlanError::InvalidTask { field: field.to_string(), reason }
}

impl Task {
    /// Validates a task specification on the Uno et al. (1989) arm.
    pub fn new(spec: &TaskSpec) -> Result<Task, PlanError> {
        Task::with_arm(spec, Arm::uno1989())
    }

    /// The paper's task ([`TaskSpec::paper`]).
    pub fn paper() -> Result<Task, PlanError> {
        Task::new(&TaskSpec::paper())
    }

    pub fn with_arm(spec: &TaskSpec, arm: Arm) -> Result<Task, PlanError> {
        spec.check_fields().map_err(|e| invalid(&e.field, e.reason))?;
        arm.check().map_err(|e| invalid("arm", e.to_string()))?;
        let tm = spec.timing;
        let n_f = whole_steps(tm.t_f_s, tm.dt_s).map_err(|e| invalid("task.timing.t_f_s", e.to_string()))?;
        let n_e = whole_steps(tm.t_e_s, tm.dt_s).map_err(|e| invalid("task.timing.t_e_s", e.to_string()))?;
        if n_f < 5 {
            return Err(invalid("task.timing.t_f_s", format!("t_f = {} s is only {n_f} steps of dt = {} s (need >= 5)", tm.t_f_s, tm.dt_s)));
        }
        if n_e < n_f + 2 {
            return Err(invalid("task.timing.t_e_s", format!("the tracking window t_f..t_e = {}..{} s has fewer than 2 steps", tm.t_f_s, tm.t_e_s)));
        }
        let start = spec.start_m;
        let q_start = arm.inverse_kinematics(start).map_err(|e| invalid("task.start_m", format!("the start is not reachable: {e}")))?;
        let tgt = spec.target;
        let target_f = [start[0] + tgt.offset_m[0], start[1] + tgt.offset_m[1]];
        let mut task = Task {
            spec: *spec,
            arm,
            start,
            q_start,
            x0: Arm::rest_state(q_start),
            target_f,
            target_v: tgt.velocity_mps,
            target_a: tgt.acceleration_mps2,
            radius: 0.5 * tgt.diameter_m,
            t_f: n_f as f64 * tm.dt_s,
            t_e: n_e as f64 * tm.dt_s,
            dt: tm.dt_s,
            n_f,
            n_e,
            k: 0.0,
            calibration: None,
            command_limit: spec.command_limit_nm,
            energy_ref: 1.0,
            weights: Vec::new(),
            quadrature: DiscQuadrature::standard(0.5 * tgt.diameter_m),
        };
        // The target centre must stay in the workspace (checked on a 1 ms grid), or the
        // conventional models cannot follow it.
        let m = ((task.t_e - task.t_f) / 0.001).ceil() as usize;
        for i in 0..=m {
            let t = task.t_f + (task.t_e - task.t_f) * i as f64 / m as f64;
            let c = task.target_centre(t);
            if let Err(e) = arm.inverse_kinematics(c) {
                return Err(invalid("task.target", format!("the target centre leaves the arm's workspace at t = {t:.3} s: {e}")));
            }
        }
        let nw = n_e - n_f;
        task.weights = (0..=nw).map(|i| if i == 0 || i == nw { 0.5 / nw as f64 } else { 1.0 / nw as f64 }).collect();
        task.k = match spec.noise.k {
            Some(k) => k,
            None => {
                let cal = calibrate_noise(&arm, start, tgt.offset_m, task.t_f, task.dt, spec.noise.calibration_sd_m)
                    .map_err(|e| invalid("task.noise", format!("cannot calibrate k: {e}")))?;
                task.calibration = Some(cal);
                cal.k
            }
        };
        // E_ref from the minimum-jerk plan (module `tops` docs).
        let mj = MinimumJerk::plan(&task)?;
        let ev = evaluate_commands(&task, &mj.commands, 0.0);
        if !(ev.energy.is_finite() && ev.energy > 0.0) {
            return Err(PlanError::Infeasible(format!("the minimum-jerk reference plan has energy {}; cannot normalise the energy term", ev.energy)));
        }
        task.energy_ref = ENERGY_REF_FACTOR * ev.energy;
        Ok(task)
    }

    /// Target centre at time t (the constant-acceleration motion, also extrapolated outside
    /// [t_f, t_e]).
    pub fn target_centre(&self, t: f64) -> [f64; 2] {
        let s = t - self.t_f;
        [self.target_f[0] + self.target_v[0] * s + 0.5 * self.target_a[0] * s * s, self.target_f[1] + self.target_v[1] * s + 0.5 * self.target_a[1] * s * s]
    }

    /// Hand-space jet of the target centre at time t.
    pub fn target_jet(&self, t: f64) -> [Jet<5>; 2] {
        let s = t - self.t_f;
        let mut out = [Jet::<5>::constant(0.0); 2];
        for i in 0..2 {
            out[i] = Jet::from_derivatives([
                self.target_f[i] + self.target_v[i] * s + 0.5 * self.target_a[i] * s * s,
                self.target_v[i] + self.target_a[i] * s,
                self.target_a[i],
                0.0,
                0.0,
            ]);
        }
        out
    }

    /// Joint-space jet of the target centre (for the conventional models' tracking part).
    pub fn target_joint_jet(&self, t: f64) -> Result<[Jet<5>; 2], PlanError> {
        self.arm.inverse_kinematics_jet(&self.target_jet(t)).map_err(|e| PlanError::Infeasible(format!("target centre at t = {t:.3} s: {e}")))
    }

    /// Step times t_j = j·dt.
    pub fn time(&self, j: usize) -> f64 {
        j as f64 * self.dt
    }

    /// Unit vector of the target's direction of motion at t_f (the side the paper's convex
    /// paths bulge to); falls back to the acceleration, then to +y.
    pub fn motion_direction(&self) -> [f64; 2] {
        for v in [self.target_v, self.target_a] {
            let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
            if n > 1e-12 {
                return [v[0] / n, v[1] / n];
            }
        }
        [0.0, 1.0]
    }

    /// Evaluation of a command sequence on this task (T_A, energy, C_T at `alpha`).
    pub fn evaluate(&self, commands: &[[f64; 2]], alpha: f64) -> Evaluation {
        evaluate_commands(self, commands, alpha)
    }

    /// Refuses a plan whose command exceeds the task's command limit, if any.
    pub fn check_command_limit(&self, model: &str, commands: &[[f64; 2]]) -> Result<(), PlanError> {
        if let Some(lim) = self.command_limit {
            let peak = commands.iter().flatten().fold(0.0f64, |m, u| m.max(u.abs()));
            if peak > lim * (1.0 + 1e-9) {
                return Err(PlanError::Infeasible(format!("{model}'s command peaks at {peak:.3} N·m, above task.command_limit_nm = {lim}")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_task_numbers() {
        let t = Task::paper().unwrap();
        assert_eq!((t.n_f, t.n_e), (50, 100));
        // NOTES.md: the target rises to 0.100 m at 0.75 s and is back at y = 0 at t_e.
        let c = t.target_centre(0.75);
        assert!((c[1] - t.start[1] - 0.1).abs() < 1e-12);
        assert!((t.target_centre(1.0)[1] - t.start[1]).abs() < 1e-12);
        assert!((t.target_centre(0.5)[0] - t.start[0] - 0.3).abs() < 1e-12);
        assert!((t.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(t.k > 0.0 && t.calibration.is_some());
        assert!(t.energy_ref > 0.0);
        assert_eq!(t.motion_direction(), [0.0, 1.0]);
    }

    #[test]
    fn invalid_tasks_name_their_field() {
        let base = TaskSpec::paper();
        let check = |f: &dyn Fn(&mut TaskSpec), field: &str| {
            let mut s = base;
            f(&mut s);
            match Task::new(&s) {
                Err(PlanError::InvalidTask { field: got, reason }) => {
                    assert_eq!(got, field, "{reason}")
                }
                other => panic!("{field}: expected InvalidTask, got {other:?}"),
            }
        };
        check(&|s| s.timing.t_f_s = -0.5, "task.timing.t_f_s");
        check(&|s| s.timing.t_e_s = 0.4, "task.timing.t_e_s");
        check(&|s| s.timing.t_e_s = 0.5, "task.timing.t_e_s");
        check(&|s| s.timing.t_f_s = f64::NAN, "task.timing.t_f_s");
        check(&|s| s.target.diameter_m = 0.0, "task.target.diameter_m");
        check(&|s| s.target.diameter_m = -0.05, "task.target.diameter_m");
        check(&|s| s.start_m = [1.0, 1.0], "task.start_m");
        check(&|s| s.target.offset_m = [0.9, 0.0], "task.target");
        check(&|s| s.target.velocity_mps = [0.0, 8.0], "task.target");
        check(&|s| s.noise.k = Some(f64::NAN), "task.noise.k");
        check(&|s| s.timing.t_f_s = 0.02, "task.timing.t_f_s");
    }
}
