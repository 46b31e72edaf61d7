//! TOPS(α): task optimisation in the presence of signal-dependent noise (paper section III.A,
//! equation (4); Harris & Wolpert 1998; Miyamoto, Wolpert & Kawato's TOPS model, which the
//! paper applies to the moving target).
//!
//! # Criterion
//! ```text
//! C_T = (1 − T_A) + α · E / E_ref,     E = (1/t_e) ∫₀^{t_e} Σ_j τ_j² dt
//! ```
//! T_A is the time-average over the tracking window [t_f, t_e] of the probability that the
//! hand is inside the moving target circle, with the hand distribution predicted through the
//! noisy arm ([`crate::evaluate`]). No boundary condition is imposed: the hand may reach the
//! target from any side, at any speed.
//!
//! # Energy normalisation (the scale trap of NOTES.md)
//! With raw torques a 0.3 m / 0.5 s rest-to-rest minimum-jerk reach of this arm has
//! ∫Στ²dt = 5.0 N²m²s (3.6–5.9 over start postures; NOTES.md: ≈ 4.6), and the minimum-jerk plan
//! of the moving-target task has E = 14.4 N²m², so α = 5 on raw torques makes the energy term
//! about 70 against (1 − T_A) ≤ 1: the plan would give up the task. The paper does not state its
//! units. Here `E_ref = 100 · E_MJ`, E_MJ the energy of the minimum-jerk plan of the
//! same task ([`crate::task::ENERGY_REF_FACTOR`]): α is the price, in percentage points of T_A,
//! of spending the MJ plan's energy. α = 5 then weighs an MJ-sized energy as 0.05 — the size of
//! the (1 − T_A) shortfall at the calibrated noise — which is what the paper's comparison needs:
//! TOPS(5) still does the task (maximum task achievement) but buys it more cheaply
//! (with minimum energy), rather than one term swamping the other.
//!
//! # Parametrisation
//! The motor command of each joint is a sum of M Gaussian radial basis functions in time
//! (default M = 16 centres evenly spaced on [0, t_e], width = spacing), sampled at each step's
//! midpoint and held for the step (as Miyamoto et al. parametrise TOPS with an RBF network).
//! Smoothness comes from the noise (large, abrupt commands are noisy) and from the basis.
//!
//! # Solver
//! BFGS on the 2M weights (preconditioned by the basis' Gram matrix,
//! [`RbfBasis::preconditioner`]) with an Armijo backtracking line search. The gradient is exact (to
//! finite-difference precision in one place): a reverse (adjoint) sweep through the mean and
//! covariance recursions
//! ```text
//! x_{k+1} = F(x_k, u_k),  P_{k+1} = A_k P_k A_kᵀ + B_k k² diag(u_k²) B_kᵀ
//! ```
//! including the dependence of the Jacobians A_k, B_k on the trajectory, whose contraction
//! ⟨Â, ∂A/∂z⟩ + ⟨B̂, ∂B/∂z⟩ is taken by central differences of the tangent RK4 step
//! (tests check the whole gradient against finite differences of C_T). The problem is
//! non-convex: several starts are run (seeds from the conventional models' commands and a
//! straight-line reach), and the one with the lowest C_T is the plan; all are reported.
//! A start is accepted as solved when ‖∇C‖∞ ≤ 1e-6 (or ≤ 1e-4 when the line search can no
//! longer decrease C at machine precision); if no start is solved, planning fails.

use crate::evaluate::{energy_of_states, evaluate_commands};
use crate::task::Task;
use crate::PlanError;
use biomim_protocol::tops::SolverInfo;
use biomim_sim_arm::{propagate_moments, Mat8, Mat82, State};
use nalgebra::{DMatrix, DVector, Matrix2};
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Gaussian RBF basis of the command.
#[derive(Debug, Clone)]
pub struct RbfBasis {
    pub centres: Vec<f64>,
    pub width: f64,
    /// Φ[k][i]: basis i at the midpoint of step k.
    phi: Vec<Vec<f64>>,
}

impl RbfBasis {
    pub fn new(task: &Task, m: usize) -> RbfBasis {
        let m = m.max(2);
        let width = task.t_e / (m - 1) as f64;
        let centres: Vec<f64> = (0..m).map(|i| i as f64 * width).collect();
        let phi = (0..task.n_e)
            .map(|k| {
                let t = (k as f64 + 0.5) * task.dt;
                centres.iter().map(|c| (-0.5 * ((t - c) / width).powi(2)).exp()).collect()
            })
            .collect();
        RbfBasis { centres, width, phi }
    }

    pub fn size(&self) -> usize {
        self.centres.len()
    }

    /// Commands of weights `w` (joint 0's M weights, then joint 1's).
    pub fn commands(&self, w: &[f64]) -> Vec<[f64; 2]> {
        let m = self.size();
        self.phi
            .iter()
            .map(|row| {
                let mut u = [0.0; 2];
                for (i, p) in row.iter().enumerate() {
                    u[0] += p * w[i];
                    u[1] += p * w[m + i];
                }
                u
            })
            .collect()
    }

    /// Least-squares weights of a command sequence (ridge 1e-10 for conditioning).
    pub fn fit(&self, commands: &[[f64; 2]]) -> Vec<f64> {
        let m = self.size();
        let n = self.phi.len().min(commands.len());
        let mut g = DMatrix::<f64>::zeros(m, m);
        let mut b = [DVector::<f64>::zeros(m), DVector::<f64>::zeros(m)];
        for k in 0..n {
            for i in 0..m {
                for j in 0..m {
                    g[(i, j)] += self.phi[k][i] * self.phi[k][j];
                }
                b[0][i] += self.phi[k][i] * commands[k][0];
                b[1][i] += self.phi[k][i] * commands[k][1];
            }
        }
        let ridge = 1e-10 * g.trace() / m as f64;
        for i in 0..m {
            g[(i, i)] += ridge;
        }
        let chol = g.cholesky();
        let mut w = vec![0.0; 2 * m];
        if let Some(c) = chol {
            for j in 0..2 {
                let x = c.solve(&b[j]);
                w[j * m..(j + 1) * m].copy_from_slice(x.as_slice());
            }
        }
        w
    }

    /// The preconditioner T = G^{−1/2} (G = ΦᵀΦ/n, the Gram matrix of the basis over the
    /// steps), block-diagonal over the two joints: in v = T⁻¹w the commands' basis is orthonormal,
    /// so the optimiser sees the cost as a function of the command itself (far fewer BFGS
    /// iterations than in raw weights, whose overlapping Gaussians are strongly correlated).
    pub fn preconditioner(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let m = self.size();
        let n = self.phi.len().max(1) as f64;
        let mut g = DMatrix::<f64>::zeros(m, m);
        for row in &self.phi {
            for i in 0..m {
                for j in 0..m {
                    g[(i, j)] += row[i] * row[j] / n;
                }
            }
        }
        let e = g.symmetric_eigen();
        let lmax = e.eigenvalues.amax();
        let mut t = DMatrix::<f64>::zeros(m, m);
        let mut tinv = DMatrix::<f64>::zeros(m, m);
        for k in 0..m {
            let l = e.eigenvalues[k].max(1e-12 * lmax);
            let v = e.eigenvectors.column(k);
            t += v * v.transpose() / l.sqrt();
            tinv += v * v.transpose() * l.sqrt();
        }
        (t, tinv)
    }

    /// ∂C/∂w from ∂C/∂u_k.
    fn pull_back(&self, du: &[[f64; 2]]) -> Vec<f64> {
        let m = self.size();
        let mut g = vec![0.0; 2 * m];
        for (row, d) in self.phi.iter().zip(du) {
            for (i, p) in row.iter().enumerate() {
                g[i] += p * d[0];
                g[m + i] += p * d[1];
            }
        }
        g
    }
}

/// Settings of the TOPS optimiser.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TopsSettings {
    /// RBFs per joint.
    pub basis: usize,
    pub max_iterations: usize,
    /// ‖∇C‖∞ at which a start counts as converged.
    pub gradient_tol: f64,
}

impl Default for TopsSettings {
    fn default() -> Self {
        TopsSettings { basis: 16, max_iterations: 600, gradient_tol: 1e-6 }
    }
}

/// C_T of weights `w` (forward pass only; identical to [`evaluate_commands`]'s cost).
pub fn cost(task: &Task, basis: &RbfBasis, alpha: f64, w: &[f64]) -> f64 {
    evaluate_commands(task, &basis.commands(w), alpha).cost
}

/// ⟨Â, A(z)⟩ + ⟨B̂, B(z)⟩ at z = (x, u).
fn contraction(task: &Task, x: &State, u: [f64; 2], ah: &Mat8, bh: &Mat82) -> f64 {
    let (_, a, b) = task.arm.step_tangent(x, u, task.dt);
    a.component_mul(ah).sum() + b.component_mul(bh).sum()
}

/// C_T and its exact gradient with respect to the weights (module docs).
pub fn cost_and_gradient(task: &Task, basis: &RbfBasis, alpha: f64, w: &[f64]) -> (f64, Vec<f64>) {
    let us = basis.commands(w);
    let n = us.len();
    let m = propagate_moments(&task.arm, &task.x0, &us, task.dt, task.k);
    let k2 = task.k * task.k;
    // Outputs in the tracking window.
    let nf = task.n_f;
    let mut ta = 0.0;
    let mut out_gm = vec![[0.0; 2]; n + 1];
    let mut out_gs = vec![Matrix2::<f64>::zeros(); n + 1];
    for j in nf..=n {
        let x = &m.mean[j];
        let jac = task.arm.jacobian([x[0], x[1]]);
        let pqq = Matrix2::new(m.cov[j][(0, 0)], m.cov[j][(0, 1)], m.cov[j][(1, 0)], m.cov[j][(1, 1)]);
        let sig = jac * pqq * jac.transpose();
        let c = task.target_centre(task.time(j));
        let g = task.quadrature.probability_with_gradient(c, task.arm.hand(x), &sig);
        let wj = task.weights[j - nf];
        ta += wj * g.p;
        out_gm[j] = [-wj * g.dp_dm[0], -wj * g.dp_dm[1]];
        out_gs[j] = -g.dp_dcov * wj;
    }
    let energy = energy_of_states(task, &m.mean);
    let c_t = (1.0 - ta) + alpha * energy / task.energy_ref;
    let ce = alpha / (task.energy_ref * task.t_e);
    // Reverse sweep.
    let mut xh = State::zeros();
    let mut ph = Mat8::zeros();
    let mut uh = vec![[0.0; 2]; n];
    for k in (0..=n).rev() {
        let x = &m.mean[k];
        if k >= nf {
            let q = [x[0], x[1]];
            let jac = task.arm.jacobian(q);
            let gm = nalgebra::Vector2::new(out_gm[k][0], out_gm[k][1]);
            let gs = out_gs[k];
            let jt_gm = jac.transpose() * gm;
            xh[0] += jt_gm[0];
            xh[1] += jt_gm[1];
            let add = jac.transpose() * gs * jac;
            for r in 0..2 {
                for c in 0..2 {
                    ph[(r, c)] += add[(r, c)];
                }
            }
            let pqq = Matrix2::new(m.cov[k][(0, 0)], m.cov[k][(0, 1)], m.cov[k][(1, 0)], m.cov[k][(1, 1)]);
            let dj = task.arm.jacobian_derivatives(q);
            for i in 0..2 {
                xh[i] += 2.0 * (gs * dj[i] * pqq * jac.transpose()).trace();
            }
        }
        let we = if k == 0 || k == n { 0.5 * task.dt } else { task.dt };
        xh[6] += ce * we * 2.0 * x[6];
        xh[7] += ce * we * 2.0 * x[7];
        if k == 0 {
            break;
        }
        let (a, b, p, u, xp) = (&m.a[k - 1], &m.b[k - 1], &m.cov[k - 1], us[k - 1], &m.mean[k - 1]);
        let btpb = b.transpose() * ph * b;
        let mut ug = b.transpose() * xh;
        ug[0] += 2.0 * k2 * u[0] * btpb[(0, 0)];
        ug[1] += 2.0 * k2 * u[1] * btpb[(1, 1)];
        let ah = ph * a * p * 2.0;
        let mut bd = *b;
        for r in 0..8 {
            bd[(r, 0)] *= k2 * u[0] * u[0];
            bd[(r, 1)] *= k2 * u[1] * u[1];
        }
        let bh = ph * bd * 2.0;
        let mut xg = a.transpose() * xh;
        if ah.amax() > 0.0 || bh.amax() > 0.0 {
            // Second-order term: the Jacobians' dependence on (x, u). ∂/∂q1 = 0 (the dynamics do
            // not depend on the shoulder angle).
            for i in 1..10 {
                let zi = if i < 8 { xp[i] } else { u[i - 8] };
                let h = 1e-6 * (1.0 + zi.abs());
                let (mut xpp, mut xmm, mut upp, mut umm) = (*xp, *xp, u, u);
                if i < 8 {
                    xpp[i] += h;
                    xmm[i] -= h;
                } else {
                    upp[i - 8] += h;
                    umm[i - 8] -= h;
                }
                let d = (contraction(task, &xpp, upp, &ah, &bh) - contraction(task, &xmm, umm, &ah, &bh)) / (2.0 * h);
                if i < 8 {
                    xg[i] += d;
                } else {
                    ug[i - 8] += d;
                }
            }
        }
        uh[k - 1] = [ug[0], ug[1]];
        ph = a.transpose() * ph * a;
        xh = xg;
    }
    (c_t, basis.pull_back(&uh))
}

/// How one start ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartStatus {
    /// ‖∇C‖∞ ≤ gradient_tol.
    Converged,
    /// The line search could not decrease C further and ‖∇C‖∞ ≤ 100·gradient_tol.
    PrecisionLimit,
    /// Neither: not a solution.
    Failed,
}

/// One optimisation start.
#[derive(Debug, Clone)]
pub struct TopsRun {
    pub seed: String,
    pub weights: Vec<f64>,
    pub commands: Vec<[f64; 2]>,
    pub cost: f64,
    pub task_achievement: f64,
    pub energy_term: f64,
    pub initial_cost: f64,
    pub iterations: usize,
    pub gradient_norm: f64,
    pub status: StartStatus,
    pub time_s: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn amax(a: &[f64]) -> f64 {
    a.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

/// BFGS from `w0` (module docs).
pub fn optimise(task: &Task, basis: &RbfBasis, alpha: f64, seed: &str, w0: Vec<f64>, settings: &TopsSettings) -> TopsRun {
    let t0 = Instant::now();
    let n = w0.len();
    let m = basis.size();
    let (tm, tinv) = basis.preconditioner();
    // w = T v (per joint); ∂C/∂v = T ∂C/∂w (T symmetric).
    let to_w = |v: &[f64]| -> Vec<f64> {
        let mut w = vec![0.0; n];
        for j in 0..2 {
            let x = &tm * DVector::from_column_slice(&v[j * m..(j + 1) * m]);
            w[j * m..(j + 1) * m].copy_from_slice(x.as_slice());
        }
        w
    };
    let to_v = |w: &[f64]| -> Vec<f64> {
        let mut v = vec![0.0; n];
        for j in 0..2 {
            let x = &tinv * DVector::from_column_slice(&w[j * m..(j + 1) * m]);
            v[j * m..(j + 1) * m].copy_from_slice(x.as_slice());
        }
        v
    };
    let fg = |v: &[f64]| -> (f64, Vec<f64>, Vec<f64>) {
        let (c, gw) = cost_and_gradient(task, basis, alpha, &to_w(v));
        let mut gv = vec![0.0; n];
        for j in 0..2 {
            let x = &tm * DVector::from_column_slice(&gw[j * m..(j + 1) * m]);
            gv[j * m..(j + 1) * m].copy_from_slice(x.as_slice());
        }
        (c, gv, gw)
    };
    let mut w = to_v(&w0);
    let (mut f, mut g, mut gw) = fg(&w);
    let initial_cost = f;
    let mut h = DMatrix::<f64>::identity(n, n) * (0.1 / amax(&g).max(1e-12));
    let mut scaled = false;
    let mut status = StartStatus::Failed;
    let mut iterations = 0;
    for it in 0..settings.max_iterations {
        iterations = it;
        if amax(&gw) <= settings.gradient_tol {
            status = StartStatus::Converged;
            break;
        }
        let gv = DVector::from_column_slice(&g);
        let mut p: Vec<f64> = (-(&h * &gv)).iter().copied().collect();
        let mut slope = dot(&g, &p);
        if !(slope < 0.0) {
            h = DMatrix::identity(n, n) * (0.1 / amax(&g).max(1e-12));
            p = g.iter().map(|x| -x * h[(0, 0)]).collect();
            slope = dot(&g, &p);
        }
        // The full step is tried with the gradient (it is usually accepted, and then the
        // gradient is needed anyway); backtracking uses the cheaper cost-only pass.
        let mut t = 1.0;
        let mut accepted = None;
        let w1: Vec<f64> = w.iter().zip(&p).map(|(a, b)| a + b).collect();
        let (f1, g1, gw1) = fg(&w1);
        if f1.is_finite() && f1 <= f + 1e-4 * slope {
            accepted = Some((w1, Some((f1, g1, gw1))));
        } else {
            for _ in 0..40 {
                t *= 0.5;
                let wt: Vec<f64> = w.iter().zip(&p).map(|(a, b)| a + t * b).collect();
                let ft = cost(task, basis, alpha, &to_w(&wt));
                if ft.is_finite() && ft <= f + 1e-4 * t * slope {
                    accepted = Some((wt, None));
                    break;
                }
            }
        }
        let Some((wn, known)) = accepted else {
            // No decrease along this direction: at the precision limit if the gradient is small.
            status = if amax(&gw) <= 100.0 * settings.gradient_tol { StartStatus::PrecisionLimit } else { StartStatus::Failed };
            break;
        };
        let (fnew, gn, gwn) = match known {
            Some(v) => v,
            None => fg(&wn),
        };
        let s: Vec<f64> = wn.iter().zip(&w).map(|(a, b)| a - b).collect();
        let y: Vec<f64> = gn.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sy = dot(&s, &y);
        if sy > 1e-12 * dot(&s, &s).sqrt() * dot(&y, &y).sqrt() {
            if !scaled {
                h = DMatrix::identity(n, n) * (sy / dot(&y, &y));
                scaled = true;
            }
            let sv = DVector::from_column_slice(&s);
            let yv = DVector::from_column_slice(&y);
            let rho = 1.0 / sy;
            let hy = &h * &yv;
            let yhy = yv.dot(&hy);
            // H⁺ = H − ρ(H y sᵀ + s yᵀ H) + (ρ² yᵀHy + ρ) s sᵀ
            h = &h - (&hy * sv.transpose() + &sv * hy.transpose()) * rho + &sv * sv.transpose() * (rho * rho * yhy + rho);
        }
        w = wn;
        f = fnew;
        g = gn;
        gw = gwn;
        iterations = it + 1;
    }
    if status == StartStatus::Failed && amax(&gw) <= settings.gradient_tol {
        status = StartStatus::Converged;
    }
    let w = to_w(&w);
    let commands = basis.commands(&w);
    let ev = evaluate_commands(task, &commands, alpha);
    TopsRun {
        seed: seed.to_string(),
        weights: w,
        commands,
        cost: f,
        task_achievement: ev.task_achievement,
        energy_term: ev.energy_term,
        initial_cost,
        iterations,
        gradient_norm: amax(&gw),
        status,
        time_s: t0.elapsed().as_secs_f64(),
    }
}

/// A TOPS(α) plan: the best of several starts.
#[derive(Debug, Clone)]
pub struct TopsPlan {
    pub alpha: f64,
    pub runs: Vec<TopsRun>,
    /// Index of the chosen run.
    pub best: usize,
    pub commands: Vec<[f64; 2]>,
    pub solver: SolverInfo,
    pub solve_time_s: f64,
}

/// Plans TOPS(α) from the given seed command sequences (module docs).
pub fn plan(task: &Task, alpha: f64, seeds: &[(String, Vec<[f64; 2]>)], settings: &TopsSettings) -> Result<TopsPlan, PlanError> {
    let t0 = Instant::now();
    if seeds.is_empty() {
        return Err(PlanError::SolverFailed { model: "TOPS", reason: "no starting point".into() });
    }
    let basis = RbfBasis::new(task, settings.basis);
    let runs: Vec<TopsRun> = seeds.iter().map(|(name, cmds)| optimise(task, &basis, alpha, name, basis.fit(cmds), settings)).collect();
    let best = runs.iter().enumerate().filter(|(_, r)| r.status != StartStatus::Failed && r.cost.is_finite()).min_by(|a, b| a.1.cost.total_cmp(&b.1.cost)).map(|(i, _)| i);
    let Some(best) = best else {
        let detail: Vec<String> = runs.iter().map(|r| format!("{}: C_T {:.5}, ‖∇C‖∞ {:.1e} after {} iterations", r.seed, r.cost, r.gradient_norm, r.iterations)).collect();
        return Err(PlanError::SolverFailed { model: "TOPS", reason: format!("no start converged ({})", detail.join("; ")) });
    };
    let b = &runs[best];
    task.check_command_limit("TOPS", &b.commands)?;
    let solver = SolverInfo {
        method: format!("BFGS on {} RBF weights, adjoint gradient, {} starts (best: {}); residual = ‖∇C_T‖∞", 2 * basis.size(), runs.len(), b.seed),
        status: "solved".into(),
        iterations: b.iterations as u32,
        residual: b.gradient_norm,
        constraint_violation: 0.0,
    };
    Ok(TopsPlan { alpha, commands: b.commands.clone(), best, runs, solver, solve_time_s: t0.elapsed().as_secs_f64() })
}

/// Seed command sequences for TOPS: the given conventional plans plus a straight-line reach
/// (minimum-jerk rest-to-rest to the target centre at t_f, then the centre).
pub fn straight_seed(task: &Task) -> Result<Vec<[f64; 2]>, PlanError> {
    let d = [task.target_f[0] - task.start[0], task.target_f[1] - task.start[1]];
    task.arm.commands_for_joint_path(task.n_e, task.dt, |t| {
        if t < task.t_f {
            task.arm.inverse_kinematics_jet(&biomim_sim_arm::min_jerk_rest_to_rest(task.start, d, task.t_f, t)).map_err(|e| PlanError::Infeasible(format!("straight seed: {e}")))
        } else {
            task.target_joint_jet(t)
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::minimum_jerk::MinimumJerk;

    /// The adjoint gradient against central differences of C_T, for α = 0 and α = 5, at the
    /// minimum-jerk seed.
    #[test]
    fn adjoint_gradient_matches_finite_differences() {
        let task = Task::paper().unwrap();
        let basis = RbfBasis::new(&task, 16);
        let mj = MinimumJerk::plan(&task).unwrap();
        let w = basis.fit(&mj.commands);
        for alpha in [0.0, 5.0] {
            let (c, g) = cost_and_gradient(&task, &basis, alpha, &w);
            assert!((c - cost(&task, &basis, alpha, &w)).abs() < 1e-14, "forward passes disagree");
            let gmax = amax(&g);
            for i in [0, 3, 7, 12, 16, 20, 25, 31] {
                let h = 1e-5;
                let mut wp = w.clone();
                let mut wm = w.clone();
                wp[i] += h;
                wm[i] -= h;
                let fd = (cost(&task, &basis, alpha, &wp) - cost(&task, &basis, alpha, &wm)) / (2.0 * h);
                assert!((fd - g[i]).abs() < 1e-5 * gmax + 1e-8, "α {alpha} w[{i}]: adjoint {} vs fd {fd}", g[i]);
            }
        }
    }

    #[test]
    fn rbf_fit_reproduces_a_representable_command() {
        let task = Task::paper().unwrap();
        let basis = RbfBasis::new(&task, 16);
        let w: Vec<f64> = (0..32).map(|i| ((i * 7 % 11) as f64 - 5.0) * 0.3).collect();
        let back = basis.fit(&basis.commands(&w));
        let (a, b) = (basis.commands(&w), basis.commands(&back));
        for (x, y) in a.iter().zip(&b) {
            assert!((x[0] - y[0]).abs() < 1e-6 && (x[1] - y[1]).abs() < 1e-6);
        }
    }
}
