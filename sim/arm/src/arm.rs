//! The two-link planar arm (shoulder, elbow) in the horizontal plane, with joint viscosity and a
//! second-order muscle filter from motor command to joint torque.
//!
//! # Geometry
//! The shoulder is at the origin; `q1` is the shoulder angle from the +x axis, `q2` the elbow
//! angle relative to the upper arm (counter-clockwise positive). The hand is at
//! `p = (l1 cos q1 + l2 cos(q1+q2), l1 sin q1 + l2 sin(q1+q2))`. Inverse kinematics takes the
//! elbow-flexed branch `0 < q2 < π` (a right arm seen from above, hand in front of the body).
//!
//! # Rigid-body dynamics (Uno, Kawato & Suzuki 1989, eq. of motion of their two-link model)
//! With `I1`, `I2` the moments of inertia about the proximal joints and `c = M2·L1·S2`:
//! ```text
//! M11 = I1 + I2 + M2 L1² + 2c cos q2,   M12 = M21 = I2 + c cos q2,   M22 = I2
//! h1  = −c sin q2 (2 q̇1 q̇2 + q̇2²),      h2  = c sin q2 q̇1²
//! τ   = M(q) q̈ + h(q, q̇) + B q̇            (B: joint viscosity)
//! ```
//! There is no gravity (the arm moves in the horizontal plane) and no joint stiffness.
//!
//! # Muscle filter
//! The torque is the motor command `u` through a second-order low-pass filter
//! `(1 + t1 s)(1 + t2 s) τ = u`, realised as two first-order stages
//! `t1 ȧ = u − a`, `t2 τ̇ = a − τ`. The inverse, used to turn a planned torque profile into a
//! command, is `u = τ + (t1 + t2) τ̇ + t1 t2 τ̈`.
//!
//! # State
//! `x = (q1, q2, q̇1, q̇2, a1, a2, τ1, τ2)`: [`State`], 8 numbers.

use crate::jet::Jet;
use crate::ArmError;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

/// The arm-plus-muscle state `(q1, q2, q̇1, q̇2, a1, a2, τ1, τ2)`.
pub type State = SVector<f64, 8>;
/// ∂x_{k+1}/∂x_k of one integration step.
pub type Mat8 = SMatrix<f64, 8, 8>;
/// ∂x_{k+1}/∂u_k of one integration step.
pub type Mat82 = SMatrix<f64, 8, 2>;

/// Indices into [`State`].
pub mod idx {
    pub const Q1: usize = 0;
    pub const Q2: usize = 1;
    pub const QD1: usize = 2;
    pub const QD2: usize = 3;
    pub const A1: usize = 4;
    pub const A2: usize = 5;
    pub const TAU1: usize = 6;
    pub const TAU2: usize = 7;
}

/// Rigid-body parameters of the two links.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmParams {
    /// Link lengths (m): upper arm, forearm (+ hand).
    pub l1: f64,
    pub l2: f64,
    /// Link masses (kg).
    pub m1: f64,
    pub m2: f64,
    /// Distance from the proximal joint to each link's centre of mass (m).
    pub s1: f64,
    pub s2: f64,
    /// Moments of inertia about the proximal joint (kg·m²).
    pub i1: f64,
    pub i2: f64,
    /// Joint viscosity matrix B (N·m·s/rad), `[[b11, b12], [b21, b22]]`.
    pub viscosity: [[f64; 2]; 2],
}

impl ArmParams {
    /// Uno, Kawato & Suzuki (1989), *Biol. Cybern.* 61:89–101, table of the two-link model.
    ///
    /// All values are "(check)"-level in the project's NOTES.md: recalled from the literature,
    /// not confirmed against the paper by any source here:
    /// L1 = 0.25 m, L2 = 0.35 m, M1 = 0.9 kg, M2 = 1.1 kg, S1 = 0.11 m, S2 = 0.15 m,
    /// I1 = 0.065 kg·m², I2 = 0.100 kg·m² (taken as about the proximal joint, the convention of
    /// the equation of motion above), viscosity ≈ 0.08 N·m·s/rad (NOTES: "≈ 0.08"; taken as
    /// diagonal, b11 = b22 = 0.08, no cross term). M1 and S1 do not enter the dynamics when I1 is
    /// about the shoulder; they are kept for completeness.
    pub fn uno1989() -> Self {
        ArmParams { l1: 0.25, l2: 0.35, m1: 0.9, m2: 1.1, s1: 0.11, s2: 0.15, i1: 0.065, i2: 0.100, viscosity: [[0.08, 0.0], [0.0, 0.08]] }
    }

    /// Li & Todorov (2004, iLQR arm; values verified in their code per NOTES.md): I1 = 0.025,
    /// I2 = 0.045 kg·m², M2 = 1.1 kg, L1 = 0.30, L2 = 0.33 m, S2 = 0.16 m,
    /// B = [[0.05, 0.025], [0.025, 0.05]]. M1 and S1 are not given there (unused in the
    /// dynamics); 1.4 kg and 0.11 m are placeholders.
    pub fn li_todorov() -> Self {
        ArmParams { l1: 0.30, l2: 0.33, m1: 1.4, m2: 1.1, s1: 0.11, s2: 0.16, i1: 0.025, i2: 0.045, viscosity: [[0.05, 0.025], [0.025, 0.05]] }
    }

    /// Positive, finite lengths, masses and inertias; `I2 ≥ M2 S2²` (the inertia about the
    /// elbow includes the parallel-axis term); a symmetric positive semi-definite viscosity.
    pub fn check(&self) -> Result<(), ArmError> {
        let pos = [("l1", self.l1), ("l2", self.l2), ("m1", self.m1), ("m2", self.m2), ("s1", self.s1), ("s2", self.s2), ("i1", self.i1), ("i2", self.i2)];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(ArmError::Parameter { name, value: v, reason: "must be finite and > 0" });
            }
        }
        if self.i2 < self.m2 * self.s2 * self.s2 {
            return Err(ArmError::Parameter { name: "i2", value: self.i2, reason: "is less than M2·S2² (inertia about the elbow)" });
        }
        let b = self.viscosity;
        if b.iter().flatten().any(|v| !v.is_finite()) || (b[0][1] - b[1][0]).abs() > 1e-12 || b[0][0] < 0.0 || b[1][1] < 0.0 || b[0][0] * b[1][1] < b[0][1] * b[1][0] {
            return Err(ArmError::Parameter { name: "viscosity", value: b[0][1], reason: "must be finite, symmetric and positive semi-definite" });
        }
        Ok(())
    }
}

/// Second-order muscle filter `(1 + t1 s)(1 + t2 s) τ = u`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MuscleFilter {
    /// Time constants (s).
    pub t1: f64,
    pub t2: f64,
}

impl MuscleFilter {
    /// 30 ms and 40 ms: the "second-order muscle-like low-pass filter" of Harris & Wolpert
    /// (1998, *Nature* 394:780) as recalled in NOTES.md ("time constants 30–40 ms (check)").
    pub fn harris_wolpert() -> Self {
        MuscleFilter { t1: 0.030, t2: 0.040 }
    }

    pub fn check(&self) -> Result<(), ArmError> {
        for (name, v) in [("t1", self.t1), ("t2", self.t2)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ArmError::Parameter { name, value: v, reason: "must be finite and > 0" });
            }
        }
        Ok(())
    }

    /// The filter's discrete map over one RK4 step of length h (the plant's integrator; the
    /// filter is linear and decoupled from the mechanics, so the full-state RK4 step restricted
    /// to (a, τ) is exactly this map): `(a, τ)⁺ = Φ (a, τ) + Γ u` for each joint.
    pub fn discrete(&self, h: f64) -> (Matrix2<f64>, Vector2<f64>) {
        let f = Matrix2::new(-1.0 / self.t1, 0.0, 1.0 / self.t2, -1.0 / self.t2);
        let g = Vector2::new(1.0 / self.t1, 0.0);
        let hf = f * h;
        let hf2 = hf * hf;
        let hf3 = hf2 * hf;
        let id = Matrix2::identity();
        let phi = id + hf + hf2 / 2.0 + hf3 / 6.0 + hf3 * hf / 24.0;
        let gam = (id + hf / 2.0 + hf2 / 6.0 + hf3 / 24.0) * g * h;
        (phi, gam)
    }

    /// Commands `u_0 … u_{n−1}` that make the discrete filter's torque equal `targets[k]` at
    /// the end of step k, starting from activation `a0` and torque `tau0`. This is the exact
    /// inverse of the sampled filter (its sampling zero lies inside the unit circle for
    /// h < t1, t2, so the inverse is stable); it lets a kinematic plan whose torque rises
    /// with a nonzero slope at t = 0 (minimum jerk, MTC) be executed from a resting muscle,
    /// at the price of a large first command. The continuous inverse
    /// [`MuscleFilter::command_for`] sampled at step midpoints assumes the filter already
    /// carries the plan's state and, from rest, lets the hand drift centimetres off the plan.
    pub fn commands_for_torques(&self, a0: [f64; 2], tau0: [f64; 2], targets: &[[f64; 2]], h: f64) -> Vec<[f64; 2]> {
        let (phi, gam) = self.discrete(h);
        let mut s = [Vector2::new(a0[0], tau0[0]), Vector2::new(a0[1], tau0[1])];
        targets
            .iter()
            .map(|tgt| {
                let mut u = [0.0; 2];
                for j in 0..2 {
                    let free = phi * s[j];
                    u[j] = (tgt[j] - free[1]) / gam[1];
                    s[j] = free + gam * u[j];
                }
                u
            })
            .collect()
    }

    /// The command that makes the filter output follow a torque jet:
    /// `u = τ + (t1 + t2) τ̇ + t1 t2 τ̈` (needs the jet valid to order 2).
    pub fn command_for<const N: usize>(&self, tau: &Jet<N>) -> f64 {
        let d1 = if N > 1 { tau.derivative(1) } else { 0.0 };
        let d2 = if N > 2 { tau.derivative(2) } else { 0.0 };
        tau.value() + (self.t1 + self.t2) * d1 + self.t1 * self.t2 * d2
    }
}

/// The plant: rigid-body parameters plus muscle filter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Arm {
    pub params: ArmParams,
    pub muscle: MuscleFilter,
}

impl Default for Arm {
    fn default() -> Self {
        Arm::uno1989()
    }
}

impl Arm {
    /// Uno et al. (1989) links with the Harris & Wolpert (1998) muscle filter.
    pub fn uno1989() -> Self {
        Arm { params: ArmParams::uno1989(), muscle: MuscleFilter::harris_wolpert() }
    }

    pub fn check(&self) -> Result<(), ArmError> {
        self.params.check()?;
        self.muscle.check()
    }

    /// `c = M2·L1·S2`, the coupling coefficient of the equation of motion.
    fn coupling(&self) -> f64 {
        self.params.m2 * self.params.l1 * self.params.s2
    }

    fn viscosity(&self) -> Matrix2<f64> {
        let b = self.params.viscosity;
        Matrix2::new(b[0][0], b[0][1], b[1][0], b[1][1])
    }

    // ----- kinematics -------------------------------------------------------------------

    /// Hand position of joint angles q.
    pub fn forward_kinematics(&self, q: [f64; 2]) -> [f64; 2] {
        let (l1, l2) = (self.params.l1, self.params.l2);
        let q12 = q[0] + q[1];
        [l1 * q[0].cos() + l2 * q12.cos(), l1 * q[0].sin() + l2 * q12.sin()]
    }

    /// ∂p/∂q.
    pub fn jacobian(&self, q: [f64; 2]) -> Matrix2<f64> {
        let (l1, l2) = (self.params.l1, self.params.l2);
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        Matrix2::new(-l1 * s1 - l2 * s12, -l2 * s12, l1 * c1 + l2 * c12, l2 * c12)
    }

    /// ∂J/∂q1 and ∂J/∂q2.
    pub fn jacobian_derivatives(&self, q: [f64; 2]) -> [Matrix2<f64>; 2] {
        let (l1, l2) = (self.params.l1, self.params.l2);
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        let d1 = Matrix2::new(-l1 * c1 - l2 * c12, -l2 * c12, -l1 * s1 - l2 * s12, -l2 * s12);
        let d2 = Matrix2::new(-l2 * c12, -l2 * c12, -l2 * s12, -l2 * s12);
        [d1, d2]
    }

    /// Inverse kinematics, elbow-flexed branch `0 < q2 < π`. Errors when the point is out of
    /// reach or so close to the workspace boundary (|cos q2| > 0.999) that the Jacobian is
    /// nearly singular.
    pub fn inverse_kinematics(&self, p: [f64; 2]) -> Result<[f64; 2], ArmError> {
        let (l1, l2) = (self.params.l1, self.params.l2);
        if !(p[0].is_finite() && p[1].is_finite()) {
            return Err(ArmError::NotFinite("hand position"));
        }
        let r2 = p[0] * p[0] + p[1] * p[1];
        let c2 = (r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
        if c2.abs() > 0.999 {
            return Err(ArmError::OutOfReach { x: p[0], y: p[1], distance: r2.sqrt(), min: (l1 - l2).abs(), max: l1 + l2 });
        }
        let q2 = c2.acos();
        let q1 = p[1].atan2(p[0]) - (l2 * q2.sin()).atan2(l1 + l2 * c2);
        Ok([q1, q2])
    }

    /// Forward kinematics of joint-angle jets.
    pub fn forward_kinematics_jet<const N: usize>(&self, q: &[Jet<N>; 2]) -> [Jet<N>; 2] {
        let (l1, l2) = (self.params.l1, self.params.l2);
        let (s1, c1) = q[0].sin_cos();
        let (s12, c12) = (q[0] + q[1]).sin_cos();
        [c1 * l1 + c12 * l2, s1 * l1 + s12 * l2]
    }

    /// Inverse kinematics of a hand-path jet: the joint-angle jet with the same time
    /// derivatives. Order by order, `J(q₀)·q_k = p_k − [FK(q with q_k = 0)]_k` (the k-th
    /// coefficient of FK is linear in q_k with the Jacobian as coefficient).
    pub fn inverse_kinematics_jet<const N: usize>(&self, p: &[Jet<N>; 2]) -> Result<[Jet<N>; 2], ArmError> {
        let q0 = self.inverse_kinematics([p[0].value(), p[1].value()])?;
        let mut q = [Jet::<N>::constant(q0[0]), Jet::<N>::constant(q0[1])];
        let jinv = self.jacobian(q0).try_inverse().ok_or(ArmError::Singular)?;
        for k in 1..N {
            let f = self.forward_kinematics_jet(&q);
            let rhs = Vector2::new(p[0].0[k] - f[0].0[k], p[1].0[k] - f[1].0[k]);
            let qk = jinv * rhs;
            q[0].0[k] = qk[0];
            q[1].0[k] = qk[1];
        }
        Ok(q)
    }

    // ----- dynamics ---------------------------------------------------------------------

    /// Inertia matrix M(q2).
    pub fn mass_matrix(&self, q2: f64) -> Matrix2<f64> {
        let p = &self.params;
        let c = self.coupling() * q2.cos();
        let m11 = p.i1 + p.i2 + p.m2 * p.l1 * p.l1 + 2.0 * c;
        let m12 = p.i2 + c;
        Matrix2::new(m11, m12, m12, p.i2)
    }

    /// Centripetal and Coriolis torques h(q2, q̇).
    pub fn bias(&self, q2: f64, qd: [f64; 2]) -> Vector2<f64> {
        let cs = self.coupling() * q2.sin();
        Vector2::new(-cs * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]), cs * qd[0] * qd[0])
    }

    /// Inverse dynamics τ = M(q) q̈ + h(q, q̇) + B q̇.
    pub fn inverse_dynamics(&self, q: [f64; 2], qd: [f64; 2], qdd: [f64; 2]) -> [f64; 2] {
        let tau = self.mass_matrix(q[1]) * Vector2::new(qdd[0], qdd[1]) + self.bias(q[1], qd) + self.viscosity() * Vector2::new(qd[0], qd[1]);
        [tau[0], tau[1]]
    }

    /// Forward dynamics q̈ = M⁻¹ (τ − h − B q̇). M is positive definite for every q2 when
    /// `I1 + M2 L1² > M2² L1² S2² / I2`, which holds for any physical link (checked in tests).
    pub fn forward_dynamics(&self, q: [f64; 2], qd: [f64; 2], tau: [f64; 2]) -> [f64; 2] {
        let m = self.mass_matrix(q[1]);
        let rhs = Vector2::new(tau[0], tau[1]) - self.bias(q[1], qd) - self.viscosity() * Vector2::new(qd[0], qd[1]);
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        [(m[(1, 1)] * rhs[0] - m[(0, 1)] * rhs[1]) / det, (m[(0, 0)] * rhs[1] - m[(1, 0)] * rhs[0]) / det]
    }

    /// Inverse dynamics along a joint-angle jet: the torque jet (valid to order N−3).
    pub fn inverse_dynamics_jet<const N: usize>(&self, q: &[Jet<N>; 2]) -> [Jet<N>; 2] {
        let p = &self.params;
        let b = p.viscosity;
        let cpl = self.coupling();
        let qd = [q[0].dt(), q[1].dt()];
        let qdd = [qd[0].dt(), qd[1].dt()];
        let (s2, c2) = q[1].sin_cos();
        let m11 = c2 * (2.0 * cpl) + Jet::constant(p.i1 + p.i2 + p.m2 * p.l1 * p.l1);
        let m12 = c2 * cpl + Jet::constant(p.i2);
        let m22 = Jet::<N>::constant(p.i2);
        let h1 = -(s2 * cpl) * (qd[0] * qd[1] * 2.0 + qd[1] * qd[1]);
        let h2 = s2 * cpl * qd[0] * qd[0];
        let t1 = m11 * qdd[0] + m12 * qdd[1] + h1 + qd[0] * b[0][0] + qd[1] * b[0][1];
        let t2 = m12 * qdd[0] + m22 * qdd[1] + h2 + qd[0] * b[1][0] + qd[1] * b[1][1];
        [t1, t2]
    }

    /// The motor command that makes the arm follow a joint-angle jet (valid to order 4):
    /// inverse dynamics, then the inverse muscle filter.
    pub fn command_for_joint_jet(&self, q: &[Jet<5>; 2]) -> [f64; 2] {
        let tau = self.inverse_dynamics_jet(q);
        [self.muscle.command_for(&tau[0]), self.muscle.command_for(&tau[1])]
    }

    /// The motor command for a hand-path jet (valid to order 4).
    pub fn command_for_hand_jet(&self, p: &[Jet<5>; 2]) -> Result<[f64; 2], ArmError> {
        let q = self.inverse_kinematics_jet(p)?;
        Ok(self.command_for_joint_jet(&q))
    }

    /// Commands that execute a planned joint path from rest: the torque of the path at each
    /// step end t_{k+1} (inverse dynamics on the jet) is met exactly through the sampled
    /// muscle filter ([`MuscleFilter::commands_for_torques`]).
    pub fn commands_for_joint_path<E>(&self, n: usize, dt: f64, mut joint_jet: impl FnMut(f64) -> Result<[Jet<5>; 2], E>) -> Result<Vec<[f64; 2]>, E> {
        let mut targets = Vec::with_capacity(n);
        for k in 0..n {
            let q = joint_jet((k + 1) as f64 * dt)?;
            let tau = self.inverse_dynamics_jet(&q);
            targets.push([tau[0].value(), tau[1].value()]);
        }
        Ok(self.muscle.commands_for_torques([0.0; 2], [0.0; 2], &targets, dt))
    }

    /// The state of the arm when it moves exactly along a joint jet (valid to order 3):
    /// q, q̇, and the muscle states `τ` and `a = τ + t2 τ̇`.
    pub fn state_on_joint_jet<const N: usize>(&self, q: &[Jet<N>; 2]) -> State {
        let tau = self.inverse_dynamics_jet(q);
        let t2 = self.muscle.t2;
        let d1 = |j: &Jet<N>| if N > 1 { j.derivative(1) } else { 0.0 };
        State::from_column_slice(&[
            q[0].value(),
            q[1].value(),
            d1(&q[0]),
            d1(&q[1]),
            tau[0].value() + t2 * d1(&tau[0]),
            tau[1].value() + t2 * d1(&tau[1]),
            tau[0].value(),
            tau[1].value(),
        ])
    }

    /// The arm at rest at joint angles q: zero velocity, zero muscle activation and torque.
    pub fn rest_state(q: [f64; 2]) -> State {
        let mut x = State::zeros();
        x[idx::Q1] = q[0];
        x[idx::Q2] = q[1];
        x
    }

    /// Hand position of a state.
    pub fn hand(&self, x: &State) -> [f64; 2] {
        self.forward_kinematics([x[idx::Q1], x[idx::Q2]])
    }

    /// Hand velocity J(q) q̇ of a state.
    pub fn hand_velocity(&self, x: &State) -> [f64; 2] {
        let v = self.jacobian([x[idx::Q1], x[idx::Q2]]) * Vector2::new(x[idx::QD1], x[idx::QD2]);
        [v[0], v[1]]
    }

    /// Kinetic energy ½ q̇ᵀ M q̇.
    pub fn kinetic_energy(&self, x: &State) -> f64 {
        let qd = Vector2::new(x[idx::QD1], x[idx::QD2]);
        0.5 * qd.dot(&(self.mass_matrix(x[idx::Q2]) * qd))
    }

    /// ẋ = f(x, u) with the command u held.
    pub fn derivative(&self, x: &State, u: [f64; 2]) -> State {
        let qdd = self.forward_dynamics([x[0], x[1]], [x[2], x[3]], [x[idx::TAU1], x[idx::TAU2]]);
        let (t1, t2) = (self.muscle.t1, self.muscle.t2);
        State::from_column_slice(&[x[2], x[3], qdd[0], qdd[1], (u[0] - x[4]) / t1, (u[1] - x[5]) / t1, (x[4] - x[6]) / t2, (x[5] - x[7]) / t2])
    }

    /// The non-trivial rows of ∂f/∂x: ∂q̈/∂(q2, q̇1, q̇2, τ1, τ2) as a 2×5 array (∂q̈/∂q1 = 0:
    /// the dynamics do not depend on the shoulder angle; ∂q̈/∂a = 0). Also returns q̈.
    fn qdd_partials(&self, x: &State) -> ([[f64; 5]; 2], [f64; 2]) {
        let q2 = x[idx::Q2];
        let qd = [x[idx::QD1], x[idx::QD2]];
        let m = self.mass_matrix(q2);
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        let minv = Matrix2::new(m[(1, 1)], -m[(0, 1)], -m[(1, 0)], m[(0, 0)]) / det;
        let b = self.viscosity();
        let h = self.bias(q2, qd);
        let tau = Vector2::new(x[idx::TAU1], x[idx::TAU2]);
        let qdd = minv * (tau - h - b * Vector2::new(qd[0], qd[1]));
        let cpl = self.coupling();
        let (s, c) = q2.sin_cos();
        // ∂M/∂q2 and ∂h/∂q2.
        let dm = Matrix2::new(-2.0 * cpl * s, -cpl * s, -cpl * s, 0.0);
        let dh_q2 = Vector2::new(-cpl * c * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]), cpl * c * qd[0] * qd[0]);
        let d_q2 = minv * (-(dm * qdd) - dh_q2);
        // ∂h/∂q̇.
        let dh_qd = Matrix2::new(-cpl * s * 2.0 * qd[1], -cpl * s * (2.0 * qd[0] + 2.0 * qd[1]), 2.0 * cpl * s * qd[0], 0.0);
        let d_qd = minv * (-dh_qd - b);
        let mut g = [[0.0; 5]; 2];
        for r in 0..2 {
            g[r][0] = d_q2[r];
            g[r][1] = d_qd[(r, 0)];
            g[r][2] = d_qd[(r, 1)];
            g[r][3] = minv[(r, 0)];
            g[r][4] = minv[(r, 1)];
        }
        (g, [qdd[0], qdd[1]])
    }

    /// ∂f/∂x and ∂f/∂u of the continuous dynamics.
    pub fn derivative_jacobian(&self, x: &State) -> (Mat8, Mat82) {
        let (g, _) = self.qdd_partials(x);
        let (t1, t2) = (self.muscle.t1, self.muscle.t2);
        let mut fx = Mat8::zeros();
        fx[(0, 2)] = 1.0;
        fx[(1, 3)] = 1.0;
        for r in 0..2 {
            for (j, col) in [1usize, 2, 3, 6, 7].iter().enumerate() {
                fx[(2 + r, *col)] = g[r][j];
            }
        }
        fx[(4, 4)] = -1.0 / t1;
        fx[(5, 5)] = -1.0 / t1;
        fx[(6, 4)] = 1.0 / t2;
        fx[(6, 6)] = -1.0 / t2;
        fx[(7, 5)] = 1.0 / t2;
        fx[(7, 7)] = -1.0 / t2;
        let mut fu = Mat82::zeros();
        fu[(4, 0)] = 1.0 / t1;
        fu[(5, 1)] = 1.0 / t1;
        (fx, fu)
    }

    /// One classical Runge–Kutta (RK4) step of length h with the command held (zero-order
    /// hold). This step *is* the plant: the Monte Carlo rollouts and the planners' moment
    /// propagation use the same discrete map.
    pub fn step(&self, x: &State, u: [f64; 2], h: f64) -> State {
        let k1 = self.derivative(x, u);
        let k2 = self.derivative(&(x + k1 * (0.5 * h)), u);
        let k3 = self.derivative(&(x + k2 * (0.5 * h)), u);
        let k4 = self.derivative(&(x + k3 * h), u);
        x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
    }

    /// [`Arm::step`] with its exact Jacobians A = ∂x⁺/∂x and B = ∂x⁺/∂u (the tangent-linear
    /// RK4, differentiating every stage). The muscle rows are constant; only the q̈ rows are
    /// evaluated at the stage points, so the sensitivity propagation costs a few hundred flops.
    pub fn step_tangent(&self, x: &State, u: [f64; 2], h: f64) -> (State, Mat8, Mat82) {
        let (t1, t2) = (self.muscle.t1, self.muscle.t2);
        // Z = d(stage point)/d(x, u), 8 × 10, row-major arrays for speed.
        let mut z = [[0.0f64; 10]; 8];
        for (i, row) in z.iter_mut().enumerate() {
            row[i] = 1.0;
        }
        let mut acc_x = State::zeros();
        let mut acc_z = [[0.0f64; 10]; 8];
        let weights = [1.0, 2.0, 2.0, 1.0];
        let offsets = [0.0, 0.5, 0.5, 1.0];
        let mut k_prev = State::zeros();
        let mut dk_prev = [[0.0f64; 10]; 8];
        for s in 0..4 {
            let xs = if s == 0 { *x } else { x + k_prev * (offsets[s] * h) };
            if s > 0 {
                for r in 0..8 {
                    for c in 0..10 {
                        z[r][c] = if r == c { 1.0 } else { 0.0 } + offsets[s] * h * dk_prev[r][c];
                    }
                }
            }
            let (g, qdd) = self.qdd_partials(&xs);
            let k = State::from_column_slice(&[xs[2], xs[3], qdd[0], qdd[1], (u[0] - xs[4]) / t1, (u[1] - xs[5]) / t1, (xs[4] - xs[6]) / t2, (xs[5] - xs[7]) / t2]);
            let mut dk = [[0.0f64; 10]; 8];
            for c in 0..10 {
                dk[0][c] = z[2][c];
                dk[1][c] = z[3][c];
                for r in 0..2 {
                    dk[2 + r][c] = g[r][0] * z[1][c] + g[r][1] * z[2][c] + g[r][2] * z[3][c] + g[r][3] * z[6][c] + g[r][4] * z[7][c];
                }
                let eu0 = if c == 8 { 1.0 } else { 0.0 };
                let eu1 = if c == 9 { 1.0 } else { 0.0 };
                dk[4][c] = (eu0 - z[4][c]) / t1;
                dk[5][c] = (eu1 - z[5][c]) / t1;
                dk[6][c] = (z[4][c] - z[6][c]) / t2;
                dk[7][c] = (z[5][c] - z[7][c]) / t2;
            }
            acc_x += k * weights[s];
            for r in 0..8 {
                for c in 0..10 {
                    acc_z[r][c] += weights[s] * dk[r][c];
                }
            }
            k_prev = k;
            dk_prev = dk;
        }
        let xn = x + acc_x * (h / 6.0);
        let mut a = Mat8::identity();
        let mut b = Mat82::zeros();
        for r in 0..8 {
            for c in 0..8 {
                a[(r, c)] += h / 6.0 * acc_z[r][c];
            }
            b[(r, 0)] = h / 6.0 * acc_z[r][8];
            b[(r, 1)] = h / 6.0 * acc_z[r][9];
        }
        (xn, a, b)
    }

    /// Integrates a command sequence (one command per step of length `dt`, held) from `x0`;
    /// returns the `n + 1` states.
    pub fn simulate(&self, x0: &State, commands: &[[f64; 2]], dt: f64) -> Vec<State> {
        let mut xs = Vec::with_capacity(commands.len() + 1);
        let mut x = *x0;
        xs.push(x);
        for u in commands {
            x = self.step(&x, *u, dt);
            xs.push(x);
        }
        xs
    }

    /// Like [`Arm::simulate`] but each command step is split into `substeps` RK4 steps, for
    /// finely sampled output paths (`n·substeps + 1` states).
    pub fn simulate_fine(&self, x0: &State, commands: &[[f64; 2]], dt: f64, substeps: usize) -> Vec<State> {
        let m = substeps.max(1);
        let h = dt / m as f64;
        let mut xs = Vec::with_capacity(commands.len() * m + 1);
        let mut x = *x0;
        xs.push(x);
        for u in commands {
            for _ in 0..m {
                x = self.step(&x, *u, h);
                xs.push(x);
            }
        }
        xs
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm() -> Arm {
        Arm::uno1989()
    }

    #[test]
    fn parameters_are_valid_and_mass_matrix_positive_definite() {
        for a in [Arm::uno1989(), Arm { params: ArmParams::li_todorov(), ..Arm::uno1989() }] {
            a.check().unwrap();
            for i in 0..64 {
                let q2 = -3.1 + 6.2 * i as f64 / 63.0;
                let m = a.mass_matrix(q2);
                assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0, "q2 = {q2}");
                assert_eq!(m[(0, 1)], m[(1, 0)]);
            }
        }
        let mut bad = ArmParams::uno1989();
        bad.l1 = -0.1;
        assert!(matches!(bad.check(), Err(ArmError::Parameter { name: "l1", .. })));
        bad = ArmParams::uno1989();
        bad.i2 = 0.01; // below M2·S2² = 0.02475
        assert!(bad.check().is_err());
        bad = ArmParams::uno1989();
        bad.viscosity = [[0.08, 0.05], [0.0, 0.08]];
        assert!(bad.check().is_err());
    }

    #[test]
    fn fk_ik_round_trip_and_jacobian() {
        let a = arm();
        let mut n = 0;
        for i in 0..21 {
            for j in 0..21 {
                let p = [-0.4 + 0.04 * i as f64, 0.05 + 0.03 * j as f64];
                match a.inverse_kinematics(p) {
                    Ok(q) => {
                        n += 1;
                        assert!(q[1] > 0.0 && q[1] < std::f64::consts::PI);
                        let back = a.forward_kinematics(q);
                        assert!((back[0] - p[0]).abs() < 1e-12 && (back[1] - p[1]).abs() < 1e-12);
                        // Jacobian against central differences.
                        let jac = a.jacobian(q);
                        let h = 1e-6;
                        for c in 0..2 {
                            let mut qp = q;
                            let mut qm = q;
                            qp[c] += h;
                            qm[c] -= h;
                            let (fp, fm) = (a.forward_kinematics(qp), a.forward_kinematics(qm));
                            for r in 0..2 {
                                let fd = (fp[r] - fm[r]) / (2.0 * h);
                                assert!((fd - jac[(r, c)]).abs() < 1e-8);
                            }
                        }
                        let dj = a.jacobian_derivatives(q);
                        for c in 0..2 {
                            let mut qp = q;
                            let mut qm = q;
                            qp[c] += h;
                            qm[c] -= h;
                            let fd = (a.jacobian(qp) - a.jacobian(qm)) / (2.0 * h);
                            assert!((fd - dj[c]).abs().max() < 1e-8);
                        }
                    }
                    Err(ArmError::OutOfReach { distance, min, max, .. }) => {
                        // Only points truly at or beyond the workspace boundary are refused.
                        assert!(distance > 0.59 || distance < min + 0.01 || distance > max - 0.01);
                    }
                    Err(e) => panic!("{e}"),
                }
            }
        }
        assert!(n > 250, "only {n} reachable points");
        assert!(a.inverse_kinematics([0.7, 0.0]).is_err());
        assert!(a.inverse_kinematics([f64::NAN, 0.0]).is_err());
    }

    #[test]
    fn inverse_and_forward_dynamics_agree() {
        let a = arm();
        let cases = [([0.3, 1.2], [0.0, 0.0], [1.0, -2.0]), ([-0.5, 2.0], [1.5, -2.0], [-3.0, 4.0]), ([1.0, 0.4], [-2.0, 3.0], [0.5, 0.5])];
        for (q, qd, qdd) in cases {
            let tau = a.inverse_dynamics(q, qd, qdd);
            let back = a.forward_dynamics(q, qd, tau);
            assert!((back[0] - qdd[0]).abs() < 1e-12 && (back[1] - qdd[1]).abs() < 1e-12);
        }
    }

    /// The jet inverse dynamics is the time derivative of the plain one along a path.
    #[test]
    fn jet_dynamics_and_kinematics_match_finite_differences() {
        let a = arm();
        // q(t) = q0 + v t + w t² + z t³ + y t⁴
        let q0 = [0.4, 1.6];
        let v = [1.0, -0.8];
        let w = [-2.0, 1.5];
        let z = [3.0, -2.0];
        let y = [1.0, 2.0];
        let qf = |t: f64, i: usize| q0[i] + v[i] * t + w[i] * t * t + z[i] * t.powi(3) + y[i] * t.powi(4);
        let qdf = |t: f64, i: usize| v[i] + 2.0 * w[i] * t + 3.0 * z[i] * t * t + 4.0 * y[i] * t.powi(3);
        let qddf = |t: f64, i: usize| 2.0 * w[i] + 6.0 * z[i] * t + 12.0 * y[i] * t * t;
        let t0 = 0.1;
        let jet = |i: usize| Jet::<5>::from_derivatives([qf(t0, i), qdf(t0, i), qddf(t0, i), 6.0 * z[i] + 24.0 * y[i] * t0, 24.0 * y[i]]);
        let qj = [jet(0), jet(1)];
        let tau_j = a.inverse_dynamics_jet(&qj);
        let tau = |t: f64| a.inverse_dynamics([qf(t, 0), qf(t, 1)], [qdf(t, 0), qdf(t, 1)], [qddf(t, 0), qddf(t, 1)]);
        let h = 1e-4;
        for r in 0..2 {
            assert!((tau_j[r].value() - tau(t0)[r]).abs() < 1e-12);
            let d1 = (tau(t0 + h)[r] - tau(t0 - h)[r]) / (2.0 * h);
            let d2 = (tau(t0 + h)[r] - 2.0 * tau(t0)[r] + tau(t0 - h)[r]) / (h * h);
            assert!((tau_j[r].derivative(1) - d1).abs() < 1e-6 * (1.0 + d1.abs()));
            assert!((tau_j[r].derivative(2) - d2).abs() < 1e-3 * (1.0 + d2.abs()));
        }
        // IK jet recovers the joint jet from the FK jet.
        let pj = a.forward_kinematics_jet(&qj);
        let back = a.inverse_kinematics_jet(&pj).unwrap();
        for r in 0..2 {
            for k in 0..5 {
                assert!((back[r].0[k] - qj[r].0[k]).abs() < 1e-9, "joint {r} order {k}");
            }
        }
    }

    #[test]
    fn continuous_and_step_jacobians_match_finite_differences() {
        let a = arm();
        let x = State::from_column_slice(&[0.3, 1.7, 0.8, -1.1, 0.6, -0.4, 0.3, 0.2]);
        let u = [0.9, -0.7];
        let (fx, fu) = a.derivative_jacobian(&x);
        let (_, sa, sb) = a.step_tangent(&x, u, 0.01);
        let eps = 1e-6;
        for c in 0..8 {
            let mut xp = x;
            let mut xm = x;
            xp[c] += eps;
            xm[c] -= eps;
            let fd = (a.derivative(&xp, u) - a.derivative(&xm, u)) / (2.0 * eps);
            let sd = (a.step(&xp, u, 0.01) - a.step(&xm, u, 0.01)) / (2.0 * eps);
            for r in 0..8 {
                assert!((fd[r] - fx[(r, c)]).abs() < 1e-6, "f ({r},{c}) {} {}", fd[r], fx[(r, c)]);
                assert!((sd[r] - sa[(r, c)]).abs() < 1e-8, "A ({r},{c}) {} {}", sd[r], sa[(r, c)]);
            }
        }
        for c in 0..2 {
            let mut up = u;
            let mut um = u;
            up[c] += eps;
            um[c] -= eps;
            let fd = (a.derivative(&x, up) - a.derivative(&x, um)) / (2.0 * eps);
            let sd = (a.step(&x, up, 0.01) - a.step(&x, um, 0.01)) / (2.0 * eps);
            for r in 0..8 {
                assert!((fd[r] - fu[(r, c)]).abs() < 1e-6);
                assert!((sd[r] - sb[(r, c)]).abs() < 1e-8, "B ({r},{c})");
            }
        }
        let (xn, _, _) = a.step_tangent(&x, u, 0.01);
        assert!((xn - a.step(&x, u, 0.01)).norm() < 1e-15);
    }

    /// Power balance: dE_kin/dt = q̇ᵀ(τ − B q̇) (the Coriolis terms do no work). Without
    /// viscosity and torque the kinetic energy is conserved; with viscosity it decays.
    #[test]
    fn energy_and_viscosity_sanity() {
        let mut free = arm();
        free.params.viscosity = [[0.0, 0.0], [0.0, 0.0]];
        let mut x = State::from_column_slice(&[0.2, 1.5, 2.0, -3.0, 0.0, 0.0, 0.0, 0.0]);
        let e0 = free.kinetic_energy(&x);
        for _ in 0..1000 {
            x = free.step(&x, [0.0, 0.0], 0.001);
        }
        assert!(((free.kinetic_energy(&x) - e0) / e0).abs() < 1e-8, "energy drift");

        let a = arm();
        let mut x = State::from_column_slice(&[0.2, 1.5, 2.0, -3.0, 0.0, 0.0, 0.0, 0.0]);
        let mut prev = a.kinetic_energy(&x);
        for _ in 0..200 {
            let xn = a.step(&x, [0.0, 0.0], 0.001);
            let e = a.kinetic_energy(&xn);
            assert!(e < prev, "viscosity must dissipate");
            // Dissipated power ≈ q̇ᵀ B q̇ (midpoint rule).
            let qd = |s: &State| Vector2::new(s[2], s[3]);
            let pw = 0.5 * (qd(&x).dot(&(a.viscosity() * qd(&x))) + qd(&xn).dot(&(a.viscosity() * qd(&xn))));
            assert!(((prev - e) / 0.001 - pw).abs() < 1e-3 * pw, "power balance");
            prev = e;
            x = xn;
        }
        // With torque: ΔE = ∫ q̇ᵀ τ dt − ∫ q̇ᵀ B q̇ dt along a driven run.
        let mut x = State::from_column_slice(&[0.2, 1.5, 0.0, 0.0, 0.5, -0.3, 0.5, -0.3]);
        let e_start = a.kinetic_energy(&x);
        let mut work = 0.0;
        let h = 1e-4;
        for _ in 0..2000 {
            let xn = a.step(&x, [0.5, -0.3], h);
            let p = |s: &State| s[2] * s[6] + s[3] * s[7] - Vector2::new(s[2], s[3]).dot(&(a.viscosity() * Vector2::new(s[2], s[3])));
            work += 0.5 * h * (p(&x) + p(&xn));
            x = xn;
        }
        assert!((a.kinetic_energy(&x) - e_start - work).abs() < 1e-6 * work.abs().max(1e-3));
    }

    /// Step response of the muscle filter: τ(t) = 1 − (t1 e^{−t/t1} − t2 e^{−t/t2})/(t1 − t2).
    #[test]
    fn muscle_filter_step_response() {
        let a = arm();
        let (t1, t2) = (a.muscle.t1, a.muscle.t2);
        let mut x = Arm::rest_state([0.3, 1.5]);
        let dt = 0.001;
        for k in 1..=200 {
            x = a.step(&x, [1.0, 0.0], dt);
            let t = k as f64 * dt;
            let exact = 1.0 - (t1 * (-t / t1).exp() - t2 * (-t / t2).exp()) / (t1 - t2);
            assert!((x[idx::TAU1] - exact).abs() < 1e-8, "t = {t}: {} vs {exact}", x[idx::TAU1]);
            assert_eq!(x[idx::TAU2], 0.0);
        }
    }

    /// The discrete filter map is what the full-state RK4 step does to (a, τ), and the
    /// discrete inverse meets its torque targets exactly.
    #[test]
    fn discrete_muscle_map_and_inverse() {
        let a = arm();
        let (phi, gam) = a.muscle.discrete(0.01);
        let x = State::from_column_slice(&[0.3, 1.7, 0.8, -1.1, 0.6, -0.4, 0.3, 0.2]);
        let u = [0.9, -0.7];
        let xn = a.step(&x, u, 0.01);
        for j in 0..2 {
            let s = phi * Vector2::new(x[4 + j], x[6 + j]) + gam * u[j];
            assert!((s[0] - xn[4 + j]).abs() < 1e-14 && (s[1] - xn[6 + j]).abs() < 1e-14);
        }
        let targets: Vec<[f64; 2]> = (1..=60).map(|k| [(0.1 * k as f64).sin(), 0.3 * (0.07 * k as f64).cos() - 0.3]).collect();
        let cmds = a.muscle.commands_for_torques([0.0; 2], [0.0; 2], &targets, 0.01);
        let xs = a.simulate(&Arm::rest_state([0.5, 1.5]), &cmds, 0.01);
        for (k, t) in targets.iter().enumerate() {
            assert!((xs[k + 1][idx::TAU1] - t[0]).abs() < 1e-9 && (xs[k + 1][idx::TAU2] - t[1]).abs() < 1e-9);
        }
        // Stable inverse: bounded commands for bounded, smooth targets.
        assert!(cmds.iter().flatten().all(|u| u.abs() < 30.0));
    }

    /// The planner's step (10 ms) against a 1 ms reference on a driven reach: the hand paths
    /// agree to well under 0.1 mm, so 10 ms RK4 is an adequate plant discretisation.
    #[test]
    fn ten_millisecond_steps_are_accurate() {
        let a = arm();
        let q0 = a.inverse_kinematics([-0.15, 0.35]).unwrap();
        let x0 = Arm::rest_state(q0);
        let cmds: Vec<[f64; 2]> = (0..50)
            .map(|k| {
                let t = (k as f64 + 0.5) * 0.01;
                [2.0 * (6.0 * t).sin(), -1.5 * (5.0 * t).sin()]
            })
            .collect();
        let coarse = a.simulate(&x0, &cmds, 0.01);
        let fine = a.simulate_fine(&x0, &cmds, 0.01, 10);
        for k in 0..=50 {
            let pc = a.hand(&coarse[k]);
            let pf = a.hand(&fine[10 * k]);
            let d = ((pc[0] - pf[0]).powi(2) + (pc[1] - pf[1]).powi(2)).sqrt();
            assert!(d < 1e-4, "step {k}: {d} m");
        }
    }
}
