//! Statistics of the noisy arm: moment propagation, Monte Carlo rollouts, noise calibration.
//!
//! # Moments (what the planners predict)
//! With the command sequence `u_k` held for `dt` and executed as `u_k(1 + k ε_k)`, the state
//! obeys `x_{k+1} = F(x_k, u_k + k·diag(u_k)ε_k)` (`F` = one RK4 step, [`Arm::step`]).
//! Linearised about the noise-free trajectory (first-order, the "extended Kalman" moment
//! propagation used by Harris & Wolpert 1998 for linear plants and, with linearisation, for the
//! arm):
//! ```text
//! x̄_{k+1} = F(x̄_k, u_k)
//! P_{k+1} = A_k P_k A_kᵀ + B_k diag(k² u_k²) B_kᵀ,   A_k = ∂F/∂x, B_k = ∂F/∂u at (x̄_k, u_k)
//! hand:  m_k = FK(q̄_k),   Σ_k = J(q̄_k) P_k[q,q] J(q̄_k)ᵀ
//! ```
//! The Monte Carlo rollouts ([`rollout`]) run the *nonlinear* noisy plant, so comparing them
//! with the moments measures the linearisation error.
//!
//! # Calibration of k
//! `k` is a coefficient of variation per held step, so it depends on `dt`. It is calibrated on
//! a plain reach: the minimum-jerk rest-to-rest hand path (Flash & Hogan 1985) over
//! `displacement` in `duration`, executed by its feed-forward command (inverse kinematics and
//! dynamics by jets, the torque met at each step end through the sampled muscle filter,
//! [`Arm::commands_for_joint_path`]). The predicted
//! end-point covariance at the end of the movement is exactly proportional to k² (the mean
//! does not depend on k), so `k = target_sd / sd(k = 1)`, where the end-point SD is the
//! per-axis RMS `sqrt(tr Σ / 2)`. NOTES.md asks for an end-point SD of 0.5–1 cm for a 0.3 m
//! reach; the default target used by the planner is 0.75 cm (mid-range).

use crate::arm::{Arm, Mat8, Mat82, State};
use crate::jet::Jet;
use crate::noise::{Rng, SignalDependentNoise};
use crate::ArmError;
use nalgebra::Matrix2;
use serde::{Deserialize, Serialize};

/// Mean states, covariances and the step Jacobians along a command sequence.
#[derive(Debug, Clone)]
pub struct Moments {
    /// x̄_0 … x̄_n.
    pub mean: Vec<State>,
    /// P_0 … P_n.
    pub cov: Vec<Mat8>,
    /// A_0 … A_{n−1}.
    pub a: Vec<Mat8>,
    /// B_0 … B_{n−1}.
    pub b: Vec<Mat82>,
}

/// Propagates mean and covariance through the linearised noisy plant (module docs).
pub fn propagate_moments(arm: &Arm, x0: &State, commands: &[[f64; 2]], dt: f64, k: f64) -> Moments {
    let n = commands.len();
    let mut m = Moments { mean: Vec::with_capacity(n + 1), cov: Vec::with_capacity(n + 1), a: Vec::with_capacity(n), b: Vec::with_capacity(n) };
    let mut x = *x0;
    let mut p = Mat8::zeros();
    m.mean.push(x);
    m.cov.push(p);
    let k2 = k * k;
    for u in commands {
        let (xn, a, b) = arm.step_tangent(&x, *u, dt);
        let mut bd = b;
        for r in 0..8 {
            bd[(r, 0)] *= k2 * u[0] * u[0];
            bd[(r, 1)] *= k2 * u[1] * u[1];
        }
        p = a * p * a.transpose() + bd * b.transpose();
        x = xn;
        m.mean.push(x);
        m.cov.push(p);
        m.a.push(a);
        m.b.push(b);
    }
    m
}

/// Hand covariance J P_qq Jᵀ of a state with covariance P.
pub fn hand_covariance(arm: &Arm, x: &State, p: &Mat8) -> Matrix2<f64> {
    let j = arm.jacobian([x[0], x[1]]);
    let pqq = Matrix2::new(p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]);
    j * pqq * j.transpose()
}

/// One noisy execution of a command sequence; `visit(k, &x_k)` sees every state, k = 0..=n.
pub fn rollout(arm: &Arm, x0: &State, commands: &[[f64; 2]], dt: f64, noise: SignalDependentNoise, rng: &mut Rng, mut visit: impl FnMut(usize, &State)) {
    let mut x = *x0;
    visit(0, &x);
    for (i, u) in commands.iter().enumerate() {
        let ue = noise.apply(*u, rng);
        x = arm.step(&x, ue, dt);
        visit(i + 1, &x);
    }
}

/// Hand jet at time t of the minimum-jerk rest-to-rest movement from `p0` by `d` in `duration`
/// (Flash & Hogan 1985): `p0 + d·(10s³ − 15s⁴ + 6s⁵)`, `s = t/duration`, held outside.
pub fn min_jerk_rest_to_rest(p0: [f64; 2], d: [f64; 2], duration: f64, t: f64) -> [Jet<5>; 2] {
    let s = (t / duration).clamp(0.0, 1.0);
    let inside = t > 0.0 && t < duration;
    let f = [
        10.0 * s.powi(3) - 15.0 * s.powi(4) + 6.0 * s.powi(5),
        (30.0 * s * s - 60.0 * s.powi(3) + 30.0 * s.powi(4)) / duration,
        (60.0 * s - 180.0 * s * s + 120.0 * s.powi(3)) / duration.powi(2),
        (60.0 - 360.0 * s + 360.0 * s * s) / duration.powi(3),
        (-360.0 + 720.0 * s) / duration.powi(4),
    ];
    let mut out = [Jet::<5>::constant(0.0); 2];
    for i in 0..2 {
        let mut dv = [0.0; 5];
        dv[0] = p0[i] + d[i] * f[0];
        if inside {
            for k in 1..5 {
                dv[k] = d[i] * f[k];
            }
        }
        out[i] = Jet::from_derivatives(dv);
    }
    out
}

/// Number of whole steps of `dt` in `duration`, or an error if it is not (within 1e-9) whole.
pub fn whole_steps(duration: f64, dt: f64) -> Result<usize, ArmError> {
    if !(duration.is_finite() && dt.is_finite() && dt > 0.0 && duration > 0.0) {
        return Err(ArmError::NotFinite("duration or dt"));
    }
    let n = (duration / dt).round();
    if (n * dt - duration).abs() > 1e-9 * duration.max(1.0) || !(1.0..=1e7).contains(&n) {
        return Err(ArmError::Steps { duration, dt });
    }
    Ok(n as usize)
}

/// Feed-forward command of the minimum-jerk rest-to-rest reach: its torque met at every step
/// end through the sampled muscle filter ([`Arm::commands_for_joint_path`]).
pub fn plain_reach_commands(arm: &Arm, start: [f64; 2], displacement: [f64; 2], duration: f64, dt: f64) -> Result<Vec<[f64; 2]>, ArmError> {
    let n = whole_steps(duration, dt)?;
    arm.commands_for_joint_path(n, dt, |t| arm.inverse_kinematics_jet(&min_jerk_rest_to_rest(start, displacement, duration, t)))
}

/// Per-axis RMS end-point SD `sqrt(tr Σ / 2)` predicted by the moments at the last step.
pub fn endpoint_sd(arm: &Arm, x0: &State, commands: &[[f64; 2]], dt: f64, k: f64) -> f64 {
    let m = propagate_moments(arm, x0, commands, dt, k);
    let n = commands.len();
    let s = hand_covariance(arm, &m.mean[n], &m.cov[n]);
    (0.5 * s.trace()).max(0.0).sqrt()
}

/// Result of [`calibrate_noise`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// The calibrated coefficient of variation.
    pub k: f64,
    /// The end-point SD it gives (m).
    pub target_sd_m: f64,
    /// Predicted end-point SD at k = 1 (m); SD is exactly linear in k.
    pub sd_per_unit_k_m: f64,
    pub displacement_m: [f64; 2],
    pub duration_s: f64,
    pub dt_s: f64,
}

/// Calibrates k so that the plain reach ends with end-point SD `target_sd` (module docs).
pub fn calibrate_noise(arm: &Arm, start: [f64; 2], displacement: [f64; 2], duration: f64, dt: f64, target_sd: f64) -> Result<Calibration, ArmError> {
    if !(target_sd.is_finite() && target_sd > 0.0) {
        return Err(ArmError::Parameter { name: "target_sd", value: target_sd, reason: "must be finite and > 0" });
    }
    let cmds = plain_reach_commands(arm, start, displacement, duration, dt)?;
    let x0 = Arm::rest_state(arm.inverse_kinematics(start)?);
    let sd1 = endpoint_sd(arm, &x0, &cmds, dt, 1.0);
    if !(sd1.is_finite() && sd1 > 0.0) {
        return Err(ArmError::Singular);
    }
    Ok(Calibration { k: target_sd / sd1, target_sd_m: target_sd, sd_per_unit_k_m: sd1, displacement_m: displacement, duration_s: duration, dt_s: dt })
}

/// Monte Carlo end-point mean and covariance of a command sequence (`rollouts` noisy runs).
pub fn endpoint_spread_monte_carlo(arm: &Arm, x0: &State, commands: &[[f64; 2]], dt: f64, noise: SignalDependentNoise, rollouts: usize, seed: u64) -> ([f64; 2], Matrix2<f64>) {
    let mut rng = Rng::seed_from(seed);
    let n = commands.len();
    let (mut sx, mut sy, mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for _ in 0..rollouts {
        let mut end = State::zeros();
        rollout(arm, x0, commands, dt, noise, &mut rng, |k, x| {
            if k == n {
                end = *x;
            }
        });
        let p = arm.hand(&end);
        sx += p[0];
        sy += p[1];
        sxx += p[0] * p[0];
        sxy += p[0] * p[1];
        syy += p[1] * p[1];
    }
    let r = rollouts.max(2) as f64;
    let (mx, my) = (sx / r, sy / r);
    let c = Matrix2::new(sxx / r - mx * mx, sxy / r - mx * my, sxy / r - mx * my, syy / r - my * my) * (r / (r - 1.0));
    ([mx, my], c)
}

#[cfg(test)]
mod tests {
    use super::*;

    const START: [f64; 2] = [-0.15, 0.35];

    /// The calibrated k gives the target end-point SD by prediction, and a Monte Carlo run of
    /// the nonlinear noisy arm (4000 rollouts) agrees within 5 %.
    #[test]
    fn calibration_meets_target_spread() {
        let arm = Arm::uno1989();
        let cal = calibrate_noise(&arm, START, [0.3, 0.0], 0.5, 0.01, 0.0075).unwrap();
        assert!(cal.k > 0.0 && cal.k < 5.0, "k = {}", cal.k);
        let cmds = plain_reach_commands(&arm, START, [0.3, 0.0], 0.5, 0.01).unwrap();
        let x0 = Arm::rest_state(arm.inverse_kinematics(START).unwrap());
        let sd = endpoint_sd(&arm, &x0, &cmds, 0.01, cal.k);
        assert!((sd - 0.0075).abs() < 1e-12);
        // SD is linear in k.
        assert!((endpoint_sd(&arm, &x0, &cmds, 0.01, 2.0 * cal.k) - 0.015).abs() < 1e-12);
        let (_, c) = endpoint_spread_monte_carlo(&arm, &x0, &cmds, 0.01, SignalDependentNoise { k: cal.k }, 4000, 99);
        let mc_sd = (0.5 * c.trace()).sqrt();
        assert!((mc_sd / 0.0075 - 1.0).abs() < 0.05, "Monte Carlo SD {mc_sd}");
    }

    /// The moments' covariance agrees with a Monte Carlo estimate element by element.
    #[test]
    fn moments_match_monte_carlo_covariance() {
        let arm = Arm::uno1989();
        let cmds = plain_reach_commands(&arm, START, [0.3, 0.0], 0.5, 0.01).unwrap();
        let x0 = Arm::rest_state(arm.inverse_kinematics(START).unwrap());
        let k = 0.2;
        let m = propagate_moments(&arm, &x0, &cmds, 0.01, k);
        let s = hand_covariance(&arm, &m.mean[50], &m.cov[50]);
        let (mean, c) = endpoint_spread_monte_carlo(&arm, &x0, &cmds, 0.01, SignalDependentNoise { k }, 4000, 5);
        let pm = arm.hand(&m.mean[50]);
        let scale = s.trace();
        for r in 0..2 {
            assert!((mean[r] - pm[r]).abs() < 4.0 * (s[(r, r)] / 4000.0).sqrt() + 1e-4);
            for cc in 0..2 {
                assert!((c[(r, cc)] - s[(r, cc)]).abs() < 0.08 * scale, "({r},{cc})");
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let arm = Arm::uno1989();
        assert!(calibrate_noise(&arm, START, [0.3, 0.0], 0.5, 0.01, -1.0).is_err());
        assert!(calibrate_noise(&arm, START, [0.3, 0.0], 0.5, 0.03, 0.0075).is_err());
        assert!(calibrate_noise(&arm, [2.0, 0.0], [0.3, 0.0], 0.5, 0.01, 0.0075).is_err());
        assert!(whole_steps(f64::NAN, 0.01).is_err());
        assert_eq!(whole_steps(0.5, 0.01).unwrap(), 50);
    }
}
