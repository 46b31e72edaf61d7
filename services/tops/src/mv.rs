//! Minimum variance (Harris & Wolpert 1998, paper ref. [29]): the model TOPS extends.
//!
//! # Formulation on the moving-target task
//! Harris & Wolpert minimise the positional variance over a post-movement period, with the
//! mean constrained to the target. Here, like the other conventional models, MV gets the
//! target centre's state at t_f as its boundary condition: the mean arm-plus-muscle state at
//! t_f must equal the state of an arm moving exactly with the target centre (hand position,
//! velocity, acceleration and jerk of the centre; 8 numbers: q, q̇, muscle activation a and
//! torque τ). From t_f on, the command is the fixed feed-forward command that keeps the mean
//! on the centre (the "post-movement" period is the tracking window). The ballistic commands
//! u_0 … u_{n_f−1} minimise
//! ```text
//! V = Σ_{j = n_f}^{n_e} ω_j tr(W_j Σ_j)        (W_j = I: the positional variance)
//! ```
//! With signal-dependent noise Σ_j = Σ_k G_jk k² diag(u_k²) G_jkᵀ + (fixed tracking part), so,
//! with the arm linearised about the mean trajectory, V is a diagonal quadratic in the
//! ballistic commands, `Σ_k Σ_i d_ki u_ki²` with `d_ki = k² (H_k e_i)ᵀ Q_f (H_k e_i)`,
//! `H_k = Φ(n_f, k+1) B_k`, `Q_f = Σ_j ω_j L_jᵀ W_j L_j`, `L_j = J(q̄_j)[I 0] Φ(j, n_f)`; and the
//! boundary condition is linear, `Σ_k H_k u_k = x* − x̄_{n_f} + Σ_k H_k ū_k`.
//!
//! # Solver
//! Sequential convex programming: re-linearise about the current mean, solve the QP, repeat
//! until the nonlinear boundary condition holds (‖x_{n_f} − x*‖∞ ≤ 1e-9) and the commands stop
//! changing (1e-9 N·m). Each QP has 2·n_f variables and 8 equalities: solved in closed form by
//! the Schur complement `u = D⁻¹Hᵀ(HD⁻¹Hᵀ)⁻¹r` (dense, residual-checked), or by Clarabel when the
//! task bounds the command (|u| ≤ limit: then an infeasible bound is reported as infeasible).
//! On a linear plant this is Harris & Wolpert's QP exactly; on the arm the fixed point solves
//! the QP of its own linearisation (the dependence of G on the trajectory is not
//! differentiated; the effect is second order in the noise).
//!
//! # Mean pinned at the centre, TOPS(α → 0)
//! With the mean on the centre, maximising T_A is minimising a weighted variance: linearising
//! p_j(Σ_j) gives W_j = −∂p_j/∂Σ_j ([`VarianceWeight::TaskAchievement`], re-evaluated at each
//! iteration). For an isotropic hand distribution −∂p/∂Σ ∝ I, so this reduces to MV; the tests
//! compare the two.

use crate::qp::{solve_qp_clarabel, QpFailure};
use crate::task::Task;
use crate::PlanError;
use biomim_protocol::tops::SolverInfo;
use biomim_sim_arm::{hand_covariance, propagate_moments, Mat8, Mat82, State};
use nalgebra::{DMatrix, DVector, Matrix2, SMatrix, SVector};
use std::time::Instant;

/// The variance weighting W_j.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarianceWeight {
    /// W_j = I: minimum variance.
    Trace,
    /// W_j = −∂p_j/∂Σ_j (PSD part): the mean-pinned TOPS(α → 0).
    TaskAchievement,
}

/// A minimum-variance plan.
#[derive(Debug, Clone)]
pub struct MinimumVariance {
    /// Ballistic then tracking commands (n_e).
    pub commands: Vec<[f64; 2]>,
    /// V at the solution (m², weighted).
    pub objective: f64,
    pub solver: SolverInfo,
    pub solve_time_s: f64,
}

fn fail(reason: String) -> PlanError {
    PlanError::SolverFailed { model: "MV", reason }
}

/// The 8-state of an arm moving with the target centre at time t.
pub fn target_state(task: &Task, t: f64) -> Result<State, PlanError> {
    let q = task.target_joint_jet(t)?;
    Ok(task.arm.state_on_joint_jet(&q))
}

/// The fixed tracking commands u_{n_f} … u_{n_e−1}: the centre's torque at every step end met
/// from the target state's muscle state at t_f.
pub fn tracking_commands(task: &Task) -> Result<Vec<[f64; 2]>, PlanError> {
    let xs = target_state(task, task.t_f)?;
    let mut targets = Vec::with_capacity(task.n_e - task.n_f);
    for k in task.n_f..task.n_e {
        let q = task.target_joint_jet(task.time(k + 1))?;
        let tau = task.arm.inverse_dynamics_jet(&q);
        targets.push([tau[0].value(), tau[1].value()]);
    }
    Ok(task.arm.muscle.commands_for_torques([xs[4], xs[5]], [xs[6], xs[7]], &targets, task.dt))
}

fn psd_part(m: &Matrix2<f64>) -> Matrix2<f64> {
    let s = 0.5 * (m + m.transpose());
    let e = s.symmetric_eigen();
    let mut out = Matrix2::zeros();
    for i in 0..2 {
        let l = e.eigenvalues[i].max(0.0);
        let v = e.eigenvectors.column(i);
        out += v * v.transpose() * l;
    }
    out
}

/// Plans minimum variance (or the mean-pinned TOPS(α → 0) with `TaskAchievement`).
pub fn plan(task: &Task, weight: VarianceWeight, seed_ballistic: &[[f64; 2]]) -> Result<MinimumVariance, PlanError> {
    let t0 = Instant::now();
    let nf = task.n_f;
    let ne = task.n_e;
    if seed_ballistic.len() < nf {
        return Err(fail(format!("seed has {} commands, need {nf}", seed_ballistic.len())));
    }
    if !(task.k > 0.0) {
        return Err(PlanError::InvalidTask {
            field: "task.noise.k".into(),
            reason: "minimum variance needs signal-dependent noise, k > 0 (with k = 0 every plan has zero variance)".into(),
        });
    }
    let x_star = target_state(task, task.t_f)?;
    let tracking = tracking_commands(task)?;
    task.check_command_limit("MV (tracking part)", &tracking)?;
    let mut u: Vec<[f64; 2]> = seed_ballistic[..nf].to_vec();
    if let Some(lim) = task.command_limit {
        for c in u.iter_mut().flatten() {
            *c = c.clamp(-lim, lim);
        }
    }
    let assemble = |ub: &[[f64; 2]]| -> Vec<[f64; 2]> {
        let mut all = ub.to_vec();
        all.extend_from_slice(&tracking);
        all
    };
    let k2 = task.k * task.k;
    let nv = 2 * nf;
    let mut iterations = 0;
    let mut last_change = f64::INFINITY;
    let mut violation;
    let mut qp_residual = 0.0f64;
    let mut converged = false;
    let max_it = 80;
    for it in 0..max_it {
        iterations = it + 1;
        let all = assemble(&u);
        let m = propagate_moments(&task.arm, &task.x0, &all, task.dt, task.k);
        violation = (m.mean[nf] - x_star).amax();
        // H_k = Φ(n_f, k+1) B_k for k < n_f.
        let mut h: Vec<Mat82> = vec![Mat82::zeros(); nf];
        let mut s = Mat8::identity();
        for k in (0..nf).rev() {
            h[k] = s * m.b[k];
            s *= m.a[k];
        }
        // Q_f = Σ_j ω_j L_jᵀ W_j L_j, L_j = J_j [I 0] Φ(j, n_f).
        let mut qf = Mat8::zeros();
        let mut phi = Mat8::identity();
        for j in nf..=ne {
            let x = &m.mean[j];
            let jac = task.arm.jacobian([x[0], x[1]]);
            let w = match weight {
                VarianceWeight::Trace => Matrix2::identity(),
                VarianceWeight::TaskAchievement => {
                    let c = task.target_centre(task.time(j));
                    let sig = hand_covariance(&task.arm, x, &m.cov[j]);
                    let g = task.quadrature.probability_with_gradient(c, task.arm.hand(x), &sig);
                    psd_part(&(-g.dp_dcov))
                }
            };
            let mut sel = SMatrix::<f64, 2, 8>::zeros();
            sel[(0, 0)] = 1.0;
            sel[(1, 1)] = 1.0;
            let l = jac * sel * phi;
            qf += l.transpose() * w * l * task.weights[j - nf];
            if j < ne {
                phi = m.a[j] * phi;
            }
        }
        let mut d = vec![0.0; nv];
        let mut hm = DMatrix::<f64>::zeros(8, nv);
        for k in 0..nf {
            for i in 0..2 {
                let col: SVector<f64, 8> = h[k].column(i).into_owned();
                d[2 * k + i] = k2 * col.dot(&(qf * col));
                for r in 0..8 {
                    hm[(r, 2 * k + i)] = col[r];
                }
            }
        }
        let dmax = d.iter().cloned().fold(0.0, f64::max);
        if !(dmax > 0.0 && dmax.is_finite()) {
            return Err(fail(format!("variance weights degenerate (max {dmax:e}); is k = {} > 0?", task.k)));
        }
        for v in d.iter_mut() {
            *v = v.max(1e-12 * dmax) / dmax;
        }
        let ubar = DVector::from_iterator(nv, u.iter().flatten().copied());
        let mut r = DVector::from_iterator(8, (x_star - m.mean[nf]).iter().copied()) + &hm * &ubar;
        // Row scaling (the state mixes radians and newton-metres).
        for row in 0..8 {
            let sc = hm.row(row).amax().max(1e-300);
            for c in 0..nv {
                hm[(row, c)] /= sc;
            }
            r[row] /= sc;
        }
        let unew: DVector<f64> = match task.command_limit {
            None => {
                // u = D⁻¹Hᵀ S⁻¹ r, S = H D⁻¹ Hᵀ.
                let mut hd = hm.clone();
                for c in 0..nv {
                    for row in 0..8 {
                        hd[(row, c)] /= d[c];
                    }
                }
                let sm = &hd * hm.transpose();
                let lam = sm.clone().cholesky().ok_or_else(|| fail("the boundary condition at t_f is not controllable (singular Schur complement)".into()))?.solve(&r);
                let x = hd.transpose() * &lam;
                // Self-check: feasibility and stationarity (2Du = Hᵀ(2λ)).
                let feas = (&hm * &x - &r).amax() / (1.0 + r.amax());
                let mut stat = 0.0f64;
                let htl = hm.transpose() * &lam;
                for c in 0..nv {
                    stat = stat.max((d[c] * x[c] - htl[c]).abs());
                }
                let stat = stat / (1.0 + htl.amax());
                qp_residual = qp_residual.max(feas).max(stat);
                if !(feas < 1e-9 && stat < 1e-9) {
                    return Err(fail(format!("QP solve residuals: feasibility {feas:e}, stationarity {stat:e}")));
                }
                x
            }
            Some(lim) => {
                let mut p = DMatrix::<f64>::zeros(nv, nv);
                for c in 0..nv {
                    p[(c, c)] = 2.0 * d[c];
                }
                let q = DVector::<f64>::zeros(nv);
                let mut ai = DMatrix::<f64>::zeros(2 * nv, nv);
                let mut bi = DVector::<f64>::zeros(2 * nv);
                for c in 0..nv {
                    ai[(c, c)] = 1.0;
                    ai[(nv + c, c)] = -1.0;
                    bi[c] = lim;
                    bi[nv + c] = lim;
                }
                match solve_qp_clarabel(&p, &q, &hm, &r, &ai, &bi, 1e-6) {
                    Ok(sol) => {
                        qp_residual = qp_residual.max(sol.primal_residual).max(sol.dual_residual);
                        DVector::from_vec(sol.x)
                    }
                    Err(QpFailure::Infeasible(s)) => {
                        return Err(PlanError::Infeasible(format!(
                            "MV: the target centre's state at t_f cannot be reached with |u| <= {lim} N·m \
                             (task.command_limit_nm): {s}"
                        )))
                    }
                    Err(QpFailure::Failed(s)) => return Err(fail(format!("QP: {s}"))),
                }
            }
        };
        let change = (&unew - &ubar).amax();
        for k in 0..nf {
            u[k] = [unew[2 * k], unew[2 * k + 1]];
        }
        last_change = change;
        if change < 1e-9 && violation < 1e-8 {
            converged = true;
            break;
        }
    }
    let commands = assemble(&u);
    let m = propagate_moments(&task.arm, &task.x0, &commands, task.dt, task.k);
    violation = (m.mean[nf] - x_star).amax();
    if !converged || !(violation < 1e-8) {
        return Err(fail(format!(
            "no convergence in {iterations} SCP iterations (last command change {last_change:e} N·m, \
             boundary violation {violation:e})"
        )));
    }
    let mut objective = 0.0;
    for j in nf..=ne {
        objective += task.weights[j - nf] * hand_covariance(&task.arm, &m.mean[j], &m.cov[j]).trace();
    }
    task.check_command_limit("MV", &commands)?;
    let label = match weight {
        VarianceWeight::Trace => "W = I",
        VarianceWeight::TaskAchievement => "W = -dp/dSigma (mean-pinned TOPS, alpha -> 0)",
    };
    Ok(MinimumVariance {
        commands,
        objective,
        solver: SolverInfo {
            method: format!(
                "SCP, {} per step ({label}); residual = largest QP feasibility/stationarity residual",
                if task.command_limit.is_some() { "Clarabel QP" } else { "dense Schur-complement KKT" }
            ),
            status: "solved".into(),
            iterations: iterations as u32,
            residual: qp_residual,
            constraint_violation: violation,
        },
        solve_time_s: t0.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minimum_jerk::MinimumJerk;
    use biomim_protocol::tops::TaskSpec;

    /// MV meets its boundary condition, and has less weighted variance than the minimum-jerk
    /// plan, which meets the same condition in position, velocity and acceleration.
    #[test]
    fn mv_on_the_paper_task() {
        let task = Task::paper().unwrap();
        let mj = MinimumJerk::plan(&task).unwrap();
        let mv = plan(&task, VarianceWeight::Trace, &mj.commands).unwrap();
        assert!(mv.solver.constraint_violation < 1e-8);
        let m = propagate_moments(&task.arm, &task.x0, &mj.commands, task.dt, task.k);
        let mut v_mj = 0.0;
        for j in task.n_f..=task.n_e {
            v_mj += task.weights[j - task.n_f] * hand_covariance(&task.arm, &m.mean[j], &m.cov[j]).trace();
        }
        assert!(mv.objective < v_mj, "MV {} vs MJ {}", mv.objective, v_mj);
        let (e_mv, e_mj) = (task.evaluate(&mv.commands, 0.0), task.evaluate(&mj.commands, 0.0));
        assert!(e_mv.task_achievement > e_mj.task_achievement);
    }

    /// The α → 0, mean-at-centre case: maximising T_A with the mean pinned (W = −∂p/∂Σ)
    /// against minimum variance (W = I), same boundary condition. Each is optimal for its own
    /// criterion (pinned T_A ≥ MV's T_A; MV's variance ≤ the pinned plan's), and the T_A values
    /// agree closely. (They coincide exactly only for an isotropic hand distribution, where
    /// −∂p/∂Σ ∝ I: checked below; on the arm the covariance is anisotropic, SD ratio ≈ 2.4, and the
    /// ballistic paths differ by ~1 cm where T_A is flat.)
    #[test]
    fn mean_pinned_tops_reduces_to_minimum_variance() {
        let task = Task::paper().unwrap();
        let mj = MinimumJerk::plan(&task).unwrap();
        let mv = plan(&task, VarianceWeight::Trace, &mj.commands).unwrap();
        let pin = plan(&task, VarianceWeight::TaskAchievement, &mv.commands).unwrap();
        assert!(pin.solver.constraint_violation < 1e-8);
        let (a, b) = (task.evaluate(&mv.commands, 0.0), task.evaluate(&pin.commands, 0.0));
        assert!(b.task_achievement >= a.task_achievement - 1e-9, "{} < {}", b.task_achievement, a.task_achievement);
        assert!(mv.objective <= pin.objective * (1.0 + 1e-9), "{} > {}", mv.objective, pin.objective);
        assert!((b.task_achievement - a.task_achievement).abs() < 2e-3);
        // Both means sit on the target centre over the tracking window.
        for j in task.n_f..=task.n_e {
            let c = task.target_centre(task.time(j));
            for m in [&a.hand_mean[j], &b.hand_mean[j]] {
                assert!(((m[0] - c[0]).powi(2) + (m[1] - c[1]).powi(2)).sqrt() < 1e-3);
            }
        }
        // Isotropic hand distribution at the centre: −∂p/∂Σ ∝ I, so W = −∂p/∂Σ is MV's weight.
        let g = task.quadrature.probability_with_gradient([0.1, 0.4], [0.1, 0.4], &Matrix2::new(4e-5, 0.0, 0.0, 4e-5));
        let w = -g.dp_dcov;
        assert!(w[(0, 0)] > 0.0 && (w[(0, 0)] - w[(1, 1)]).abs() < 1e-9 * w[(0, 0)] && w[(0, 1)].abs() < 1e-9 * w[(0, 0)]);
    }

    /// A command limit below what the boundary condition needs is infeasible (Clarabel's
    /// certificate), reported as an error; a loose limit gives MV's answer with the bound
    /// respected.
    #[test]
    fn command_limits() {
        let mut spec = TaskSpec::paper();
        let free_task = Task::new(&spec).unwrap();
        let mj = MinimumJerk::plan(&free_task).unwrap();
        let free = plan(&free_task, VarianceWeight::Trace, &mj.commands).unwrap();
        let peak = free.commands[..free_task.n_f].iter().flatten().fold(0.0f64, |m, u| m.max(u.abs()));
        let track_peak = free.commands[free_task.n_f..].iter().flatten().fold(0.0f64, |m, u| m.max(u.abs()));
        spec.command_limit_nm = Some(track_peak.max(0.8 * peak) + 1e-3);
        let task = Task::new(&spec).unwrap();
        let bounded = plan(&task, VarianceWeight::Trace, &mj.commands).unwrap();
        let lim = spec.command_limit_nm.unwrap();
        assert!(bounded.commands.iter().flatten().all(|u| u.abs() <= lim * (1.0 + 1e-6)));
        assert!(bounded.objective >= free.objective * (1.0 - 1e-9));
        assert!(bounded.solver.constraint_violation < 1e-8);
        // Too tight for the ballistic part (but not for tracking): Clarabel certifies
        // infeasibility, reported as an error.
        assert!(track_peak + 1e-3 < 0.3 * peak, "premise: tracking needs much less than the reach");
        spec.command_limit_nm = Some(track_peak + 1e-3);
        let tight = Task::new(&spec).unwrap();
        match plan(&tight, VarianceWeight::Trace, &mj.commands) {
            Err(PlanError::Infeasible(msg)) => {
                assert!(msg.contains("command_limit_nm") && msg.contains("Clarabel"), "{msg}")
            }
            other => panic!("expected infeasible, got {:?}", other.map(|p| p.objective)),
        }
        spec.command_limit_nm = Some(0.01);
        let tiny = Task::new(&spec).unwrap();
        assert!(matches!(plan(&tiny, VarianceWeight::Trace, &mj.commands), Err(PlanError::Infeasible(_))));
    }
}
