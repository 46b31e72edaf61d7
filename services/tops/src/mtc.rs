//! Minimum torque change (MTC, Uno, Kawato & Suzuki 1989; paper ref. [27]) and minimum
//! commanded torque change (MCTC, Nakano et al. 1999; ref. [28]).
//!
//! # Criteria
//! MTC: `C = ½ ∫₀ᵀ Σ_j (dτ_j/dt)² dt` with τ the joint torque of the arm's inverse dynamics
//! (`τ = M(q)q̈ + h(q, q̇) + Bq̇`, [`biomim_sim_arm::Arm`]).
//! MCTC: the same with the *commanded* torque `τ_c = τ + K (q − q₀) + B_m q̇`, the torque the
//! motor command must produce against the muscles' intrinsic stiffness K and viscosity B_m, so
//! `dτ_c/dt = τ̇ + K q̇ + B_m q̈` (q₀, the equilibrium posture, drops out of the rate). The
//! stiffness and viscosity used ([`MctcParams::nakano_like`]) are stated there.
//! Both with position, velocity and acceleration boundary conditions at both ends.
//!
//! # Discretisation
//! Each joint angle is a Legendre series of degree D on [0, T] (default D = 15):
//! `q_j(t) = Σ_n c_{jn} P_n(2t/T − 1)`, so q̇, q̈, q⃛ are exact; τ̇ is computed exactly along
//! the path by Taylor jets (ID on jets). The integral is a Gauss–Legendre sum over Q nodes
//! (default 48). The 12 boundary conditions are linear equalities `C c = d` on the
//! coefficients. This is a spectral (global-polynomial) collocation of the Euler–Lagrange
//! problem; the MTC optimum is analytic, so the error falls fast with D (tests: D = 15 against
//! D = 23 agree to 1e-6 rad).
//!
//! # Solver
//! Gauss–Newton (Levenberg–Marquardt damped) on the residuals `r_i = √w_i · dτ/dt(t_i)`: each
//! step is the equality-constrained QP `min ½‖r + J δ‖² + ½μ‖δ‖² s.t. C δ = d − C c`, solved by
//! a dense KKT solve ([`crate::qp::solve_equality_qp`], residual-checked); the step is accepted
//! if the true cost falls. The Jacobian of the residuals is `∂τ̇/∂(q, q̇, q̈, q⃛)` (central
//! differences of the jet evaluation) times the basis derivatives. Converged when the step is
//! negligible; the result is then checked: boundary conditions to 1e-9, and first-order
//! optimality `‖∇C + Cᵀλ‖∞ ≤ 1e-6·‖∇C(initial)‖∞` with least-squares multipliers. Anything else
//! is an error.

use crate::qp::solve_equality_qp;
use crate::quadrature::gauss_legendre;
use crate::task::Task;
use crate::PlanError;
use biomim_protocol::tops::SolverInfo;
use biomim_sim_arm::{Arm, Jet};
use nalgebra::{DMatrix, DVector};
use std::time::Instant;

/// Muscle stiffness and viscosity of the MCTC criterion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MctcParams {
    /// K (N·m/rad).
    pub stiffness: [[f64; 2]; 2],
    /// B_m (N·m·s/rad).
    pub viscosity: [[f64; 2]; 2],
}

impl MctcParams {
    /// K = [[10, 3], [3, 10]] N·m/rad, B_m = K/10 s = [[1.0, 0.3], [0.3, 1.0]] N·m·s/rad.
    /// Chosen, not sourced: of the order of the low joint stiffness measured during
    /// movement (Gomi & Kawato 1996/1997, on which Nakano et al. 1999 drew; "(check)"), with
    /// the common viscosity/stiffness ratio of about 0.1 s.
    pub fn nakano_like() -> Self {
        MctcParams { stiffness: [[10.0, 3.0], [3.0, 10.0]], viscosity: [[1.0, 0.3], [0.3, 1.0]] }
    }
}

/// Which torque's rate of change is minimised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Criterion {
    /// MTC: the joint torque.
    TorqueChange,
    /// MCTC: the commanded torque.
    CommandedTorqueChange(MctcParams),
}

impl Criterion {
    pub fn label(&self) -> &'static str {
        match self {
            Criterion::TorqueChange => "MTC",
            Criterion::CommandedTorqueChange(_) => "MCTC",
        }
    }

    /// The minimised rate ρ(t) from q, q̇, q̈, q⃛ of both joints (`d[j] = [q, q̇, q̈, q⃛]`).
    pub fn rate(&self, arm: &Arm, d: &[[f64; 4]; 2]) -> [f64; 2] {
        let q = [Jet::<4>::from_derivatives(d[0]), Jet::<4>::from_derivatives(d[1])];
        let tau = arm.inverse_dynamics_jet(&q);
        let mut r = [tau[0].derivative(1), tau[1].derivative(1)];
        if let Criterion::CommandedTorqueChange(p) = self {
            for i in 0..2 {
                for j in 0..2 {
                    r[i] += p.stiffness[i][j] * d[j][1] + p.viscosity[i][j] * d[j][2];
                }
            }
        }
        r
    }
}

/// P_n^{(k)}(s) for n = 0..=deg, k = 0..=4, by the differentiated three-term recurrence
/// `(n+1) P_{n+1}^{(k)} = (2n+1)(s P_n^{(k)} + k P_n^{(k−1)}) − n P_{n−1}^{(k)}`.
pub fn legendre_derivatives(deg: usize, s: f64) -> Vec<[f64; 5]> {
    let mut p = vec![[0.0; 5]; deg + 1];
    p[0][0] = 1.0;
    if deg >= 1 {
        p[1][0] = s;
        p[1][1] = 1.0;
    }
    for n in 1..deg {
        for k in 0..5 {
            let lower = if k > 0 { k as f64 * p[n][k - 1] } else { 0.0 };
            p[n + 1][k] = ((2 * n + 1) as f64 * (s * p[n][k] + lower) - n as f64 * p[n - 1][k]) / (n + 1) as f64;
        }
    }
    p
}

/// A joint path as two Legendre series on [0, T].
#[derive(Debug, Clone, PartialEq)]
pub struct LegendrePath {
    pub duration: f64,
    pub degree: usize,
    /// Coefficients of joint 0 then joint 1 (length 2(D+1)).
    pub coeffs: Vec<f64>,
}

impl LegendrePath {
    /// Derivatives 0..=4 of both joints at t (clamped to [0, T]).
    pub fn derivatives(&self, t: f64) -> [[f64; 5]; 2] {
        let t = t.clamp(0.0, self.duration);
        let s = 2.0 * t / self.duration - 1.0;
        let p = legendre_derivatives(self.degree, s);
        let sc = 2.0 / self.duration;
        let mut out = [[0.0; 5]; 2];
        let nb = self.degree + 1;
        for j in 0..2 {
            for k in 0..5 {
                let mut v = 0.0;
                for n in 0..nb {
                    v += self.coeffs[j * nb + n] * p[n][k];
                }
                out[j][k] = v * sc.powi(k as i32);
            }
        }
        out
    }

    pub fn joint_jet(&self, t: f64) -> [Jet<5>; 2] {
        let d = self.derivatives(t);
        [Jet::from_derivatives(d[0]), Jet::from_derivatives(d[1])]
    }
}

/// Joint-space boundary conditions: angle, velocity, acceleration at t = 0 and t = T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointBoundary {
    pub start: [[f64; 3]; 2],
    pub end: [[f64; 3]; 2],
}

impl JointBoundary {
    /// From hand-space conditions through the inverse-kinematics jet.
    pub fn from_hand(arm: &Arm, start: [[f64; 3]; 2], end: [[f64; 3]; 2]) -> Result<JointBoundary, biomim_sim_arm::ArmError> {
        let conv = |h: [[f64; 3]; 2]| -> Result<[[f64; 3]; 2], biomim_sim_arm::ArmError> {
            let pj = [Jet::<3>::from_derivatives(h[0]), Jet::<3>::from_derivatives(h[1])];
            let q = arm.inverse_kinematics_jet(&pj)?;
            Ok([[q[0].derivative(0), q[0].derivative(1), q[0].derivative(2)], [q[1].derivative(0), q[1].derivative(1), q[1].derivative(2)]])
        };
        Ok(JointBoundary { start: conv(start)?, end: conv(end)? })
    }
}

/// Discretisation and stopping settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MtcSettings {
    pub degree: usize,
    pub nodes: usize,
    pub max_iterations: usize,
}

impl Default for MtcSettings {
    fn default() -> Self {
        MtcSettings { degree: 15, nodes: 48, max_iterations: 200 }
    }
}

/// A solved MTC/MCTC problem.
#[derive(Debug, Clone)]
pub struct MtcSolution {
    pub path: LegendrePath,
    /// ½∫‖ρ‖² dt at the optimum.
    pub cost: f64,
    pub iterations: usize,
    /// ‖∇C + Cᵀλ‖∞ / ‖∇C(initial)‖∞.
    pub stationarity: f64,
    /// Largest boundary-condition violation.
    pub boundary_violation: f64,
    /// Largest KKT residual of the step QPs.
    pub kkt_residual: f64,
}

struct Discretisation {
    t: f64,
    nb: usize,
    /// √(weight) at each node.
    sw: Vec<f64>,
    /// ψ[i][n][k] = d^k/dt^k P_n at node i (k = 0..=3).
    psi: Vec<Vec<[f64; 4]>>,
    c: DMatrix<f64>,
    d: DVector<f64>,
}

impl Discretisation {
    fn new(t: f64, settings: &MtcSettings, bc: &JointBoundary) -> Self {
        let nb = settings.degree + 1;
        let (x, w) = gauss_legendre(settings.nodes);
        let sc = 2.0 / t;
        let psi = x.iter().map(|&s| legendre_derivatives(settings.degree, s).iter().map(|p| [p[0], p[1] * sc, p[2] * sc * sc, p[3] * sc * sc * sc]).collect()).collect();
        let sw = w.iter().map(|w| (0.5 * t * w).sqrt()).collect();
        let mut c = DMatrix::<f64>::zeros(12, 2 * nb);
        let mut d = DVector::<f64>::zeros(12);
        let ends = [(-1.0, &bc.start), (1.0, &bc.end)];
        let mut row = 0;
        for (s, vals) in ends {
            let p = legendre_derivatives(settings.degree, s);
            for j in 0..2 {
                for k in 0..3 {
                    for n in 0..nb {
                        c[(row, j * nb + n)] = p[n][k] * sc.powi(k as i32);
                    }
                    d[row] = vals[j][k];
                    row += 1;
                }
            }
        }
        Discretisation { t, nb, sw, psi, c, d }
    }

    fn node_derivatives(&self, coeffs: &DVector<f64>, i: usize) -> [[f64; 4]; 2] {
        let mut out = [[0.0; 4]; 2];
        for j in 0..2 {
            for n in 0..self.nb {
                let cn = coeffs[j * self.nb + n];
                for k in 0..4 {
                    out[j][k] += cn * self.psi[i][n][k];
                }
            }
        }
        out
    }

    fn cost(&self, arm: &Arm, crit: &Criterion, coeffs: &DVector<f64>) -> f64 {
        let mut c = 0.0;
        for i in 0..self.sw.len() {
            let r = crit.rate(arm, &self.node_derivatives(coeffs, i));
            c += 0.5 * self.sw[i] * self.sw[i] * (r[0] * r[0] + r[1] * r[1]);
        }
        c
    }

    /// Residuals and their Jacobian.
    fn linearise(&self, arm: &Arm, crit: &Criterion, coeffs: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        let q = self.sw.len();
        let nv = 2 * self.nb;
        let mut r = DVector::<f64>::zeros(2 * q);
        let mut jac = DMatrix::<f64>::zeros(2 * q, nv);
        for i in 0..q {
            let d = self.node_derivatives(coeffs, i);
            let rho = crit.rate(arm, &d);
            r[2 * i] = self.sw[i] * rho[0];
            r[2 * i + 1] = self.sw[i] * rho[1];
            // ∂ρ/∂(q_l^{(k)}) by central differences.
            let mut part = [[[0.0; 4]; 2]; 2]; // [r][l][k]
            for l in 0..2 {
                for k in 0..4 {
                    let h = 1e-6 * (1.0 + d[l][k].abs());
                    let mut dp = d;
                    let mut dm = d;
                    dp[l][k] += h;
                    dm[l][k] -= h;
                    let (a, b) = (crit.rate(arm, &dp), crit.rate(arm, &dm));
                    for rr in 0..2 {
                        part[rr][l][k] = (a[rr] - b[rr]) / (2.0 * h);
                    }
                }
            }
            for rr in 0..2 {
                for l in 0..2 {
                    for n in 0..self.nb {
                        let mut v = 0.0;
                        for k in 0..4 {
                            v += part[rr][l][k] * self.psi[i][n][k];
                        }
                        jac[(2 * i + rr, l * self.nb + n)] = self.sw[i] * v;
                    }
                }
            }
        }
        (r, jac)
    }
}

/// Solves MTC/MCTC on [0, T] with the given boundary conditions (module docs).
pub fn solve(arm: &Arm, crit: &Criterion, bc: &JointBoundary, duration: f64, settings: &MtcSettings) -> Result<MtcSolution, PlanError> {
    let model = crit.label();
    let fail = |reason: String| PlanError::SolverFailed { model, reason };
    if settings.degree < 5 || settings.nodes < settings.degree + 2 {
        return Err(fail(format!("degree {} / nodes {} too small", settings.degree, settings.nodes)));
    }
    let disc = Discretisation::new(duration, settings, bc);
    let nb = disc.nb;
    // Initial guess: the joint-space quintic through the boundary conditions, expanded in the
    // Legendre basis by discrete orthogonality (exact for degree <= 2·nodes − 1 − D).
    let mut coeffs = DVector::<f64>::zeros(2 * nb);
    {
        let (x, w) = gauss_legendre(settings.nodes);
        for j in 0..2 {
            let qn = crate::minimum_jerk::Quintic::from_boundary(bc.start[j][0], bc.start[j][1], bc.start[j][2], bc.end[j][0], bc.end[j][1], bc.end[j][2], duration);
            for (s, wi) in x.iter().zip(&w) {
                let v = qn.derivatives(0.5 * duration * (s + 1.0))[0];
                let p = legendre_derivatives(settings.degree, *s);
                for n in 0..nb.min(6) {
                    coeffs[j * nb + n] += (2 * n + 1) as f64 / 2.0 * wi * p[n][0] * v;
                }
            }
        }
    }
    let mut cost = disc.cost(arm, crit, &coeffs);
    let (r0, j0) = disc.linearise(arm, crit, &coeffs);
    let g0 = (j0.transpose() * &r0).amax().max(1e-300);
    let mut mu = 1e-6;
    let mut kkt_max = 0.0f64;
    let mut iterations = 0;
    let mut converged = false;
    for it in 0..settings.max_iterations {
        iterations = it + 1;
        let (r, jac) = disc.linearise(arm, crit, &coeffs);
        let jtj = jac.transpose() * &jac;
        let grad = jac.transpose() * &r;
        let scale = jtj.diagonal().amax().max(1e-300);
        let resid = &disc.d - &disc.c * &coeffs;
        let mut accepted = false;
        while mu < 1e8 {
            let h = &jtj + DMatrix::<f64>::identity(2 * nb, 2 * nb) * (mu * scale);
            let step = solve_equality_qp(&h, &grad, &disc.c, &resid).map_err(|e| fail(format!("step QP: {e}")))?;
            kkt_max = kkt_max.max(step.kkt_residual);
            let trial = &coeffs + &step.x;
            let tc = disc.cost(arm, crit, &trial);
            let small = step.x.amax() <= 1e-13 * (1.0 + coeffs.amax());
            if tc.is_finite() && (tc <= cost || small) {
                let decrease = cost - tc;
                coeffs = trial;
                cost = tc;
                mu = (mu / 3.0).max(1e-12);
                accepted = true;
                if small || decrease <= 1e-15 * cost.max(1e-300) {
                    converged = true;
                }
                break;
            }
            mu *= 10.0;
        }
        if !accepted {
            // No descent at any damping: we are at the precision floor; the optimality check
            // below decides.
            converged = true;
        }
        if converged {
            break;
        }
    }
    // Self-check: boundary conditions and first-order optimality.
    let bcv = (&disc.c * &coeffs - &disc.d).amax();
    let (r, jac) = disc.linearise(arm, crit, &coeffs);
    let grad = jac.transpose() * &r;
    let cct = &disc.c * disc.c.transpose();
    let lam = cct.lu().solve(&(-(&disc.c * &grad))).ok_or_else(|| fail("boundary-condition matrix is rank deficient".into()))?;
    let stat = (&grad + disc.c.transpose() * lam).amax() / g0;
    if !converged {
        return Err(fail(format!("no convergence in {iterations} Gauss–Newton iterations (stationarity {stat:e})")));
    }
    if !(bcv <= 1e-9) {
        return Err(fail(format!("boundary conditions violated by {bcv:e}")));
    }
    if !(stat <= 1e-6) {
        return Err(fail(format!("not stationary: ‖∇C + Cᵀλ‖∞ / ‖∇C₀‖∞ = {stat:e}")));
    }
    Ok(MtcSolution {
        path: LegendrePath { duration: disc.t, degree: settings.degree, coeffs: coeffs.iter().copied().collect() },
        cost,
        iterations,
        stationarity: stat,
        boundary_violation: bcv,
        kkt_residual: kkt_max,
    })
}

/// ½∫‖ρ‖² dt of any joint path (given as a jet function) with `nodes` Gauss–Legendre nodes: the
/// same cost the solver minimises, for comparing other models' paths (e.g. minimum jerk).
pub fn cost_of_path(arm: &Arm, crit: &Criterion, duration: f64, nodes: usize, joint_jet: impl Fn(f64) -> [Jet<5>; 2]) -> f64 {
    let (x, w) = gauss_legendre(nodes);
    x.iter()
        .zip(&w)
        .map(|(s, wi)| {
            let q = joint_jet(0.5 * duration * (s + 1.0));
            let d = [
                [q[0].derivative(0), q[0].derivative(1), q[0].derivative(2), q[0].derivative(3)],
                [q[1].derivative(0), q[1].derivative(1), q[1].derivative(2), q[1].derivative(3)],
            ];
            let r = crit.rate(arm, &d);
            0.25 * duration * wi * (r[0] * r[0] + r[1] * r[1])
        })
        .sum()
}

/// An MTC or MCTC plan of the task: the ballistic path with the target centre's state at t_f as
/// its end condition, then the target centre; the command executing it.
#[derive(Debug, Clone)]
pub struct TorqueChangePlan {
    pub criterion: Criterion,
    pub solution: MtcSolution,
    pub commands: Vec<[f64; 2]>,
    pub solver: SolverInfo,
    pub solve_time_s: f64,
}

impl TorqueChangePlan {
    /// Joint jet at t: the solved path before t_f, the target centre after.
    pub fn joint_jet(&self, task: &Task, t: f64) -> Result<[Jet<5>; 2], PlanError> {
        if t < task.t_f {
            Ok(self.solution.path.joint_jet(t))
        } else {
            task.target_joint_jet(t)
        }
    }

    pub fn plan(task: &Task, crit: Criterion, settings: &MtcSettings) -> Result<TorqueChangePlan, PlanError> {
        let t0 = Instant::now();
        let (p, v, a) = (task.target_f, task.target_v, task.target_a);
        let s = task.start;
        let bc = JointBoundary::from_hand(&task.arm, [[s[0], 0.0, 0.0], [s[1], 0.0, 0.0]], [[p[0], v[0], a[0]], [p[1], v[1], a[1]]])
            .map_err(|e| PlanError::Infeasible(format!("{} boundary conditions: {e}", crit.label())))?;
        let solution = solve(&task.arm, &crit, &bc, task.t_f, settings)?;
        let mut plan = TorqueChangePlan {
            criterion: crit,
            solution,
            commands: Vec::new(),
            solver: SolverInfo { method: String::new(), status: "solved".into(), iterations: 0, residual: 0.0, constraint_violation: 0.0 },
            solve_time_s: 0.0,
        };
        // The ballistic path must stay in the workspace (it is a joint path: check the elbow).
        for i in 0..=200 {
            let t = task.t_f * i as f64 / 200.0;
            let q = plan.solution.path.derivatives(t);
            if !(q[1][0] > 0.0 && q[1][0] < std::f64::consts::PI) {
                return Err(PlanError::Infeasible(format!("{} path leaves the elbow-flexed workspace at t = {t:.3} s", crit.label())));
            }
        }
        let commands = task.arm.commands_for_joint_path(task.n_e, task.dt, |t| plan.joint_jet(task, t))?;
        plan.commands = commands;
        plan.solve_time_s = t0.elapsed().as_secs_f64();
        plan.solver = SolverInfo {
            method: format!("Gauss-Newton/LM, dense KKT steps; Legendre degree {}, {} Gauss-Legendre nodes; residual = relative stationarity", settings.degree, settings.nodes),
            status: "solved".into(),
            iterations: plan.solution.iterations as u32,
            residual: plan.solution.stationarity,
            constraint_violation: plan.solution.boundary_violation,
        };
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::speed_peaks;
    use biomim_sim_arm::min_jerk_rest_to_rest;

    const START: [f64; 2] = [-0.15, 0.35];

    fn rest_to_rest(arm: &Arm) -> JointBoundary {
        JointBoundary::from_hand(arm, [[START[0], 0.0, 0.0], [START[1], 0.0, 0.0]], [[START[0] + 0.3, 0.0, 0.0], [START[1], 0.0, 0.0]]).unwrap()
    }

    #[test]
    fn legendre_derivatives_match_finite_differences() {
        let s = 0.37;
        let p = legendre_derivatives(9, s);
        let h = 1e-5;
        let pp = legendre_derivatives(9, s + h);
        let pm = legendre_derivatives(9, s - h);
        for n in 0..=9 {
            for k in 0..4 {
                let fd = (pp[n][k] - pm[n][k]) / (2.0 * h);
                assert!((fd - p[n][k + 1]).abs() < 1e-5 * (1.0 + fd.abs()), "n {n} k {k}");
            }
        }
        // P_n(1) = 1, P_n'(1) = n(n+1)/2.
        let e = legendre_derivatives(9, 1.0);
        for n in 0..=9 {
            assert!((e[n][0] - 1.0).abs() < 1e-14);
            assert!((e[n][1] - (n * (n + 1)) as f64 / 2.0).abs() < 1e-12);
        }
    }

    /// MTC on a rest-to-rest reach (0.3 m rightward in 0.5 s): boundary conditions to 1e-6,
    /// single-peaked speed, cost no higher than the minimum-jerk path's under the same
    /// criterion, and agreement with a finer discretisation.
    #[test]
    fn mtc_rest_to_rest_reach() {
        let arm = Arm::uno1989();
        let bc = rest_to_rest(&arm);
        let sol = solve(&arm, &Criterion::TorqueChange, &bc, 0.5, &MtcSettings::default()).unwrap();
        assert!(sol.boundary_violation < 1e-6);
        assert!(sol.stationarity < 1e-6);
        for (t, want) in [(0.0, &bc.start), (0.5, &bc.end)] {
            let d = sol.path.derivatives(t);
            for j in 0..2 {
                for k in 0..3 {
                    assert!((d[j][k] - want[j][k]).abs() < 1e-6, "t {t} joint {j} order {k}");
                }
            }
        }
        // Speed profile: single-peaked.
        let speed: Vec<f64> = (0..=500)
            .map(|i| {
                let d = sol.path.derivatives(0.5 * i as f64 / 500.0);
                let v = arm.jacobian([d[0][0], d[1][0]]) * nalgebra::Vector2::new(d[0][1], d[1][1]);
                v.norm()
            })
            .collect();
        assert_eq!(speed_peaks(&speed, 0.02), 1, "MTC speed profile is not single-peaked");
        // MJ's path under the MTC criterion costs at least as much.
        let mj = cost_of_path(&arm, &Criterion::TorqueChange, 0.5, 48, |t| arm.inverse_kinematics_jet(&min_jerk_rest_to_rest(START, [0.3, 0.0], 0.5, t)).unwrap());
        assert!(sol.cost <= mj, "MTC {} > MJ {}", sol.cost, mj);
        // The cost of the MTC path recomputed through the public evaluator agrees.
        let again = cost_of_path(&arm, &Criterion::TorqueChange, 0.5, 48, |t| sol.path.joint_jet(t));
        assert!((again - sol.cost).abs() < 1e-9 * sol.cost);
        // Finer discretisation: same path and cost.
        let fine = solve(&arm, &Criterion::TorqueChange, &bc, 0.5, &MtcSettings { degree: 23, nodes: 64, max_iterations: 200 }).unwrap();
        assert!((fine.cost - sol.cost).abs() < 1e-6 * sol.cost, "{} vs {}", fine.cost, sol.cost);
        for i in 0..=50 {
            let t = 0.5 * i as f64 / 50.0;
            let (a, b) = (sol.path.derivatives(t), fine.path.derivatives(t));
            for j in 0..2 {
                assert!((a[j][0] - b[j][0]).abs() < 1e-6, "t {t} joint {j}");
            }
        }
    }

    /// MCTC reduces its own criterion below MTC's path, and MTC's below MCTC's path: each
    /// model is optimal for its criterion only.
    #[test]
    fn mctc_and_mtc_are_each_optimal_for_their_criterion() {
        let arm = Arm::uno1989();
        let bc = rest_to_rest(&arm);
        let mctc = Criterion::CommandedTorqueChange(MctcParams::nakano_like());
        let s1 = solve(&arm, &Criterion::TorqueChange, &bc, 0.5, &MtcSettings::default()).unwrap();
        let s2 = solve(&arm, &mctc, &bc, 0.5, &MtcSettings::default()).unwrap();
        assert!(s2.boundary_violation < 1e-9);
        let c2_on_1 = cost_of_path(&arm, &mctc, 0.5, 48, |t| s1.path.joint_jet(t));
        let c1_on_2 = cost_of_path(&arm, &Criterion::TorqueChange, 0.5, 48, |t| s2.path.joint_jet(t));
        assert!(s2.cost < c2_on_1);
        assert!(s1.cost < c1_on_2);
    }

    #[test]
    fn plans_on_the_paper_task() {
        let task = Task::paper().unwrap();
        for crit in [Criterion::TorqueChange, Criterion::CommandedTorqueChange(MctcParams::nakano_like())] {
            let p = TorqueChangePlan::plan(&task, crit, &MtcSettings::default()).unwrap();
            assert_eq!(p.commands.len(), task.n_e);
            // The end condition at t_f is the target centre's state.
            let q = p.solution.path.joint_jet(task.t_f);
            let hand = task.arm.forward_kinematics_jet(&q);
            for i in 0..2 {
                assert!((hand[i].derivative(0) - task.target_f[i]).abs() < 1e-9);
                assert!((hand[i].derivative(1) - task.target_v[i]).abs() < 1e-8);
                assert!((hand[i].derivative(2) - task.target_a[i]).abs() < 1e-7);
            }
        }
    }
}
