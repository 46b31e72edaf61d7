//! The moving-target experiment of the paper (section III.B–C, Fig. 6): every model on the same
//! task, the hand paths and speed profiles, the comparison table, Monte Carlo execution of every
//! plan, and the check of the paper's claim.
//!
//! The claim checked: TOPS(α = 0) and TOPS(α = 5) predict paths that bulge (convex) to the side
//! of the target's motion, while MJ, MTC and MCTC — which are given the target centre's state at
//! t_f as their boundary condition — hook to the other side. "Bulge side" is the sign of the
//! largest deviation of the ballistic path (0..t_f) from its start–end chord ([`crate::metrics`]).
//! `reproduces_paper_claim` is true only if all five signs come out as the paper says.
//!
//! Paths: for MJ, MTC and MCTC the planned path (their plans are kinematic); for MV and TOPS the
//! predicted mean path of the noisy arm under their commands. Every model's T_A, energy and
//! cost come from the same evaluator ([`crate::evaluate`]) applied to its command, and every
//! command is executed 10 000 times on the noisy arm (Monte Carlo share of time in the target).

use crate::evaluate::{evaluate_commands, monte_carlo_share};
use crate::metrics::{ballistic_metrics, PathMetrics};
use crate::minimum_jerk::MinimumJerk;
use crate::mtc::{Criterion, MctcParams, MtcSettings, TorqueChangePlan};
use crate::mv::{self, VarianceWeight};
use crate::task::{Task, ENERGY_REF_FACTOR};
use crate::tops::{self, StartStatus, TopsSettings};
use crate::PlanError;
use biomim_protocol::tops::{MonteCarloShare, SolverInfo, TableRow, TaskSpec, TrajectoryModel};
use biomim_sim_arm::{Arm, Calibration, Jet};
use nalgebra::Vector2;
use serde::Serialize;

/// Output paths are sampled `PATH_SUBSTEPS` times per command step (1 ms at dt = 10 ms).
pub const PATH_SUBSTEPS: usize = 10;

/// TOPS refuses tasks with more steps than this (its cost per iteration is linear in the step
/// count; 1000 steps is about 10 s a start).
pub const MAX_OPTIMISED_STEPS: usize = 1000;

/// A model's hand path over 0..t_e.
#[derive(Debug, Clone, Serialize)]
pub struct HandPath {
    pub dt_s: f64,
    pub hand_m: Vec<[f64; 2]>,
    pub speed_mps: Vec<f64>,
}

/// The planned path of a kinematic plan from its joint jet.
pub fn path_from_joint_jet(task: &Task, jet: impl Fn(f64) -> Result<[Jet<5>; 2], PlanError>) -> Result<HandPath, PlanError> {
    let n = task.n_e * PATH_SUBSTEPS;
    let dt = task.dt / PATH_SUBSTEPS as f64;
    let mut hand = Vec::with_capacity(n + 1);
    let mut speed = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let q = jet(i as f64 * dt)?;
        let qv = [q[0].value(), q[1].value()];
        hand.push(task.arm.forward_kinematics(qv));
        let v = task.arm.jacobian(qv) * Vector2::new(q[0].derivative(1), q[1].derivative(1));
        speed.push(v.norm());
    }
    Ok(HandPath { dt_s: dt, hand_m: hand, speed_mps: speed })
}

/// The predicted mean path of a command sequence (noise-free plant, finely sampled).
pub fn mean_path(task: &Task, commands: &[[f64; 2]]) -> HandPath {
    let xs = task.arm.simulate_fine(&task.x0, commands, task.dt, PATH_SUBSTEPS);
    HandPath {
        dt_s: task.dt / PATH_SUBSTEPS as f64,
        hand_m: xs.iter().map(|x| task.arm.hand(x)).collect(),
        speed_mps: xs
            .iter()
            .map(|x| {
                let v = task.arm.hand_velocity(x);
                (v[0] * v[0] + v[1] * v[1]).sqrt()
            })
            .collect(),
    }
}

/// Largest distance between two paths sampled alike.
pub fn path_distance(a: &HandPath, b: &HandPath) -> f64 {
    a.hand_m.iter().zip(&b.hand_m).map(|(p, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt()).fold(0.0, f64::max)
}

/// One plan, model-agnostic: what the table and the figures need.
#[derive(Debug, Clone)]
pub struct PlanOutput {
    pub model: TrajectoryModel,
    pub label: String,
    /// α of the model (TOPS) or 0 (the others have none).
    pub alpha: f64,
    pub commands: Vec<[f64; 2]>,
    pub path: HandPath,
    /// Max distance between the model's path and the predicted mean of its command.
    pub execution_deviation_m: f64,
    pub solver: SolverInfo,
    pub solve_time_s: f64,
    pub tops_starts: Vec<TopsStart>,
}

/// One TOPS start, summarised.
#[derive(Debug, Clone, Serialize)]
pub struct TopsStart {
    pub seed: String,
    pub initial_cost: f64,
    pub cost: f64,
    pub task_achievement: f64,
    pub signed_deviation_m: f64,
    pub iterations: usize,
    pub gradient_norm: f64,
    pub status: StartStatus,
    pub time_s: f64,
    pub chosen: bool,
}

/// Which TOPS starts to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopsSeeds {
    /// Minimum jerk, minimum variance and a straight-line reach (the experiment).
    All,
    /// Minimum jerk and the straight-line reach (the service default; faster).
    Quick,
}

/// Plans one model on a task.
pub fn plan_model(task: &Task, model: TrajectoryModel, alpha: f64, tops_settings: &TopsSettings, seeds: TopsSeeds) -> Result<PlanOutput, PlanError> {
    let conventional = |label: &str, commands: Vec<[f64; 2]>, path: HandPath, solver: SolverInfo, t: f64| -> Result<PlanOutput, PlanError> {
        task.check_command_limit(label, &commands)?;
        let exec = mean_path(task, &commands);
        Ok(PlanOutput {
            model,
            label: label.to_string(),
            alpha: 0.0,
            execution_deviation_m: path_distance(&path, &exec),
            commands,
            path,
            solver,
            solve_time_s: t,
            tops_starts: Vec::new(),
        })
    };
    match model {
        TrajectoryModel::MinimumJerk => {
            let mj = MinimumJerk::plan(task)?;
            let path = path_from_joint_jet(task, |t| {
                task.arm.inverse_kinematics_jet(&MinimumJerk::hand_jet(task, &mj.x, &mj.y, t)).map_err(|e| PlanError::Infeasible(format!("MJ path: {e}")))
            })?;
            conventional("MJ", mj.commands, path, mj.solver, mj.solve_time_s)
        }
        TrajectoryModel::MinimumTorqueChange | TrajectoryModel::MinimumCommandedTorqueChange => {
            let crit = if model == TrajectoryModel::MinimumTorqueChange { Criterion::TorqueChange } else { Criterion::CommandedTorqueChange(MctcParams::nakano_like()) };
            let p = TorqueChangePlan::plan(task, crit, &MtcSettings::default())?;
            let path = path_from_joint_jet(task, |t| p.joint_jet(task, t))?;
            conventional(crit.label(), p.commands.clone(), path, p.solver.clone(), p.solve_time_s)
        }
        TrajectoryModel::MinimumVariance => {
            let t0 = std::time::Instant::now();
            let mj = MinimumJerk::plan(task)?;
            let mvp = mv::plan(task, VarianceWeight::Trace, &mj.commands)?;
            let path = mean_path(task, &mvp.commands);
            Ok(PlanOutput {
                model,
                label: "MV".into(),
                alpha: 0.0,
                commands: mvp.commands,
                path,
                execution_deviation_m: 0.0,
                solver: mvp.solver,
                solve_time_s: t0.elapsed().as_secs_f64(),
                tops_starts: Vec::new(),
            })
        }
        TrajectoryModel::Tops => {
            if task.n_e > MAX_OPTIMISED_STEPS {
                return Err(PlanError::InvalidTask {
                    field: "task.timing.dt_s".into(),
                    reason: format!("TOPS optimises at most {MAX_OPTIMISED_STEPS} steps; t_e / dt_s = {} (use dt_s >= {:.4} s)", task.n_e, task.t_e / MAX_OPTIMISED_STEPS as f64),
                });
            }
            let t0 = std::time::Instant::now();
            let mj = MinimumJerk::plan(task)?;
            let mut seed_list = vec![("minimum jerk".to_string(), mj.commands.clone())];
            if seeds == TopsSeeds::All {
                match mv::plan(task, VarianceWeight::Trace, &mj.commands) {
                    Ok(m) => seed_list.push(("minimum variance".into(), m.commands)),
                    Err(PlanError::Infeasible(_)) => {}
                    Err(e) => return Err(e),
                }
            }
            seed_list.push(("straight reach".into(), tops::straight_seed(task)?));
            let plan = tops::plan(task, alpha, &seed_list, tops_settings)?;
            let n_b = task.n_f * PATH_SUBSTEPS;
            let dir = task.motion_direction();
            let starts = plan
                .runs
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let p = mean_path(task, &r.commands);
                    let m = ballistic_metrics(&p.hand_m, &p.speed_mps, p.dt_s, n_b, dir);
                    TopsStart {
                        seed: r.seed.clone(),
                        initial_cost: r.initial_cost,
                        cost: r.cost,
                        task_achievement: r.task_achievement,
                        signed_deviation_m: m.signed_deviation_m,
                        iterations: r.iterations,
                        gradient_norm: r.gradient_norm,
                        status: r.status,
                        time_s: r.time_s,
                        chosen: i == plan.best,
                    }
                })
                .collect();
            let path = mean_path(task, &plan.commands);
            Ok(PlanOutput {
                model,
                label: format!("TOPS({alpha})"),
                alpha,
                commands: plan.commands,
                path,
                execution_deviation_m: 0.0,
                solver: plan.solver,
                solve_time_s: t0.elapsed().as_secs_f64(),
                tops_starts: starts,
            })
        }
    }
}

/// The table row of a plan, scored at `alpha`.
pub fn table_row(task: &Task, out: &PlanOutput, alpha: f64) -> (TableRow, PathMetrics) {
    let m = ballistic_metrics(&out.path.hand_m, &out.path.speed_mps, out.path.dt_s, task.n_f * PATH_SUBSTEPS, task.motion_direction());
    let ev = evaluate_commands(task, &out.commands, alpha);
    (
        TableRow {
            model: out.label.clone(),
            alpha,
            signed_deviation_m: m.signed_deviation_m,
            max_deviation_target_side_m: m.max_deviation_target_side_m,
            max_deviation_other_side_m: m.max_deviation_other_side_m,
            path_over_chord: m.path_over_chord,
            peak_speed_mps: m.peak_speed_mps,
            peak_speed_time_s: m.peak_speed_time_s,
            task_achievement: ev.task_achievement,
            energy_n2m2: ev.energy,
            energy_term: ev.energy_term,
            cost: ev.cost,
            solve_time_s: out.solve_time_s,
        },
        m,
    )
}

/// Settings of [`run_experiment`].
#[derive(Debug, Clone, Copy)]
pub struct ExperimentSettings {
    pub monte_carlo_rollouts: u32,
    pub seed: u64,
    pub tops: TopsSettings,
    /// The α values of TOPS (paper: 0 and 5).
    pub alphas: [f64; 2],
}

impl Default for ExperimentSettings {
    fn default() -> Self {
        ExperimentSettings { monte_carlo_rollouts: 10_000, seed: 1, tops: TopsSettings::default(), alphas: [0.0, 5.0] }
    }
}

/// One model's results.
#[derive(Debug, Clone, Serialize)]
pub struct ModelResult {
    pub label: String,
    pub model: TrajectoryModel,
    pub row: TableRow,
    /// C_T at α = 0 and α = 5 for comparison across models.
    pub cost_alpha0: f64,
    pub cost_alpha5: f64,
    pub path: HandPath,
    pub execution_deviation_m: f64,
    pub commands_nm: Vec<[f64; 2]>,
    pub peak_command_nm: f64,
    pub monte_carlo: Option<MonteCarloShare>,
    /// (measured − predicted) / standard error.
    pub monte_carlo_z: Option<f64>,
    pub solver: SolverInfo,
    pub tops_starts: Vec<TopsStart>,
}

/// The sign of one model's bulge and what the paper says it should be.
#[derive(Debug, Clone, Serialize)]
pub struct BulgeSign {
    pub model: String,
    pub signed_deviation_m: f64,
    /// "target side" or "other side".
    pub side: String,
    /// "target side" for TOPS, "other side" for MJ, MTC, MCTC, "-" for MV (not in Fig. 6).
    pub paper: String,
    pub agrees: Option<bool>,
}

/// Everything the experiment produced.
#[derive(Debug, Clone, Serialize)]
pub struct ExperimentResult {
    pub task: TaskSpec,
    pub arm: Arm,
    pub noise_k: f64,
    pub calibration: Option<Calibration>,
    pub energy_ref_n2m2: f64,
    pub energy_normalisation: String,
    pub target_path_m: Vec<[f64; 2]>,
    pub models: Vec<ModelResult>,
    pub bulge_signs: Vec<BulgeSign>,
    pub reproduces_paper_claim: bool,
    pub verdict: String,
}

/// Runs every model on the task (module docs).
pub fn run_experiment(spec: &TaskSpec, settings: &ExperimentSettings) -> Result<ExperimentResult, PlanError> {
    let task = Task::new(spec)?;
    let mut outputs = Vec::new();
    for m in [TrajectoryModel::MinimumJerk, TrajectoryModel::MinimumTorqueChange, TrajectoryModel::MinimumCommandedTorqueChange, TrajectoryModel::MinimumVariance] {
        outputs.push(plan_model(&task, m, 0.0, &settings.tops, TopsSeeds::All)?);
    }
    for a in settings.alphas {
        outputs.push(plan_model(&task, TrajectoryModel::Tops, a, &settings.tops, TopsSeeds::All)?);
    }
    let mut models = Vec::new();
    for (i, out) in outputs.iter().enumerate() {
        let (row, _) = table_row(&task, out, out.alpha);
        let ev0 = evaluate_commands(&task, &out.commands, 0.0);
        let ev5 = evaluate_commands(&task, &out.commands, 5.0);
        let mc =
            (settings.monte_carlo_rollouts > 0).then(|| monte_carlo_share(&task, &out.commands, settings.monte_carlo_rollouts, settings.seed + i as u64, row.task_achievement));
        let z = mc.map(|m| (m.share_in_target - m.planner_task_achievement) / m.standard_error.max(1e-12));
        models.push(ModelResult {
            label: out.label.clone(),
            model: out.model,
            row,
            cost_alpha0: ev0.cost,
            cost_alpha5: ev5.cost,
            path: out.path.clone(),
            execution_deviation_m: out.execution_deviation_m,
            peak_command_nm: out.commands.iter().flatten().fold(0.0f64, |m, u| m.max(u.abs())),
            commands_nm: out.commands.clone(),
            monte_carlo: mc,
            monte_carlo_z: z,
            solver: out.solver.clone(),
            tops_starts: out.tops_starts.clone(),
        });
    }
    let side = |d: f64| if d > 0.0 { "target side" } else { "other side" }.to_string();
    let bulge_signs: Vec<BulgeSign> = models
        .iter()
        .map(|m| {
            let paper = match m.model {
                TrajectoryModel::Tops => "target side",
                TrajectoryModel::MinimumVariance => "-",
                _ => "other side",
            };
            let s = side(m.row.signed_deviation_m);
            BulgeSign { model: m.label.clone(), signed_deviation_m: m.row.signed_deviation_m, agrees: (paper != "-").then(|| paper == s), side: s, paper: paper.into() }
        })
        .collect();
    let reproduces = bulge_signs.iter().all(|b| b.agrees != Some(false));
    let describe: Vec<String> = bulge_signs.iter().map(|b| format!("{} {:+.1} mm ({})", b.model, 1000.0 * b.signed_deviation_m, b.side)).collect();
    let verdict = if reproduces {
        format!(
            "REPRODUCES: TOPS(0) and TOPS(5) bulge to the side of the target's motion and MJ, MTC, MCTC \
             hook to the other side. Signed largest deviations from the chord: {}.",
            describe.join(", ")
        )
    } else {
        let wrong: Vec<&str> = bulge_signs.iter().filter(|b| b.agrees == Some(false)).map(|b| b.model.as_str()).collect();
        format!(
            "DOES NOT REPRODUCE: {} bulge to the side opposite to what the paper reports. Signed largest \
             deviations from the chord (+ = target's side): {}.",
            wrong.join(", "),
            describe.join(", ")
        )
    };
    let n = ((task.t_e - task.t_f) / task.dt * PATH_SUBSTEPS as f64).round() as usize;
    let target_path_m = (0..=n).map(|i| task.target_centre(task.t_f + (task.t_e - task.t_f) * i as f64 / n as f64)).collect();
    Ok(ExperimentResult {
        task: *spec,
        arm: task.arm,
        noise_k: task.k,
        calibration: task.calibration,
        energy_ref_n2m2: task.energy_ref,
        energy_normalisation: format!(
            "energy term = alpha * E / E_ref with E = (1/t_e) * integral of sum tau_j^2 dt and E_ref = {ENERGY_REF_FACTOR} * E_MJ \
             (E_MJ = {:.4} N^2 m^2, the minimum-jerk plan's energy)",
            task.energy_ref / ENERGY_REF_FACTOR
        ),
        target_path_m,
        models,
        bulge_signs,
        reproduces_paper_claim: reproduces,
        verdict,
    })
}

/// The table as aligned text (for the benchmark and reports).
pub fn format_table(result: &ExperimentResult) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<9} {:>9} {:>9} {:>9} {:>7} {:>8} {:>7} {:>7} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>8}\n",
        "model", "dev(mm)", "+side", "-side", "len/ch", "vpk m/s", "t_pk s", "T_A", "MC", "E N2m2", "Eterm", "C_T", "C_T(a=5)", "exec(mm)", "solve s"
    ));
    for m in &result.models {
        let r = &m.row;
        let mc = m.monte_carlo.map(|x| format!("{:.4}", x.share_in_target)).unwrap_or_else(|| "-".into());
        s.push_str(&format!(
            "{:<9} {:>+9.2} {:>9.2} {:>9.2} {:>7.3} {:>8.3} {:>7.3} {:>7.4} {:>8} {:>8.3} {:>8.4} {:>8.4} {:>9.4} {:>9.2} {:>8.4}\n",
            m.label,
            1000.0 * r.signed_deviation_m,
            1000.0 * r.max_deviation_target_side_m,
            1000.0 * r.max_deviation_other_side_m,
            r.path_over_chord,
            r.peak_speed_mps,
            r.peak_speed_time_s,
            r.task_achievement,
            mc,
            r.energy_n2m2,
            r.energy_term,
            r.cost,
            m.cost_alpha5,
            1000.0 * m.execution_deviation_m,
            r.solve_time_s
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole experiment (with few rollouts, to keep the test short): every model plans,
    /// the numbers are finite, the conventional models hook to the side opposite the target's
    /// motion (NOTES.md: MJ dips to −0.0923 m), every TOPS start converged, TOPS beats every
    /// conventional model on its own criterion, and the reported verdict agrees with the signs.
    #[test]
    fn experiment_runs_and_is_self_consistent() {
        let settings = ExperimentSettings { monte_carlo_rollouts: 1500, ..Default::default() };
        let r = run_experiment(&TaskSpec::paper(), &settings).unwrap();
        assert_eq!(r.models.len(), 6);
        for m in &r.models {
            m.row.check().unwrap();
            assert_eq!(m.path.hand_m.len(), 1001);
            let mc = m.monte_carlo.unwrap();
            assert!(mc.rollouts == 1500);
            // The linearised prediction is close to the nonlinear Monte Carlo.
            assert!((mc.share_in_target - m.row.task_achievement).abs() < 0.03, "{}: {mc:?}", m.label);
        }
        let by = |l: &str| r.models.iter().find(|m| m.label == l).unwrap();
        let mj = by("MJ");
        assert!((mj.row.max_deviation_other_side_m + 0.0923).abs() < 0.003, "{}", mj.row.max_deviation_other_side_m);
        for l in ["MJ", "MTC", "MCTC"] {
            assert!(by(l).row.signed_deviation_m < 0.0, "{l}");
            assert!(by(l).execution_deviation_m < 0.002, "{l} executes {} m off its plan", by(l).execution_deviation_m);
        }
        for a in ["TOPS(0)", "TOPS(5)"] {
            let t = by(a);
            assert!(t.tops_starts.iter().all(|s| s.status != StartStatus::Failed), "{a}");
            for l in ["MJ", "MTC", "MCTC", "MV"] {
                let (tc, oc) = if a == "TOPS(0)" { (t.cost_alpha0, by(l).cost_alpha0) } else { (t.cost_alpha5, by(l).cost_alpha5) };
                assert!(tc < oc, "{a} C_T {tc} >= {l} {oc}");
            }
        }
        // TOPS(5) spends less energy than TOPS(0).
        assert!(by("TOPS(5)").row.energy_n2m2 < by("TOPS(0)").row.energy_n2m2);
        let consistent = r.bulge_signs.iter().all(|b| b.agrees != Some(false));
        assert_eq!(r.reproduces_paper_claim, consistent);
        assert!(r.verdict.starts_with(if consistent { "REPRODUCES" } else { "DOES NOT REPRODUCE" }));
        // Serialisable.
        let json = serde_json::to_string(&r).unwrap();
        assert!(json.contains("reproduces_paper_claim"));
    }
}
