//! One evaluator for every model: the statistics of a command sequence on the noisy arm.
//!
//! Given the commands u_0 … u_{n_e−1} (held for dt each), [`evaluate_commands`] propagates mean
//! and covariance ([`biomim_sim_arm::propagate_moments`]) and computes the terms of equation (4):
//! ```text
//! T_A = Σ_j ω_j P(hand_j ∈ target_j),   j = n_f … n_e, trapezoid weights ω (Σ ω = 1)
//! E   = (1/t_e) ∫₀^{t_e} Σ τ_j² dt       (trapezoid over the step times, mean torque)
//! C_T = (1 − T_A) + α · E / E_ref          (E_ref: see `task::ENERGY_REF_FACTOR`)
//! ```
//! So every row of the table is scored by the same function, whatever the model optimised.
//! [`monte_carlo_share`] executes the same commands on the nonlinear noisy arm and measures the
//! same time-average of "hand inside the circle".

use crate::task::Task;
use biomim_protocol::tops::MonteCarloShare;
use biomim_sim_arm::{hand_covariance, propagate_moments, rollout, Moments, Rng, SignalDependentNoise};
use nalgebra::Matrix2;

/// The statistics of one command sequence.
#[derive(Debug, Clone)]
pub struct Evaluation {
    pub task_achievement: f64,
    /// E of equation (4), N²·m².
    pub energy: f64,
    /// α E / E_ref.
    pub energy_term: f64,
    pub cost: f64,
    /// P(hand in target) at each tracking step j = n_f..=n_e.
    pub p_in: Vec<f64>,
    /// Predicted mean hand and its covariance at every step 0..=n_e.
    pub hand_mean: Vec<[f64; 2]>,
    pub hand_cov: Vec<Matrix2<f64>>,
    pub moments: Moments,
}

/// Energy E = (1/t_e) Σ_k ω^E_k ‖τ_k‖² with trapezoid weights over the step times 0..=n_e.
pub fn energy_of_states(task: &Task, xs: &[biomim_sim_arm::State]) -> f64 {
    let n = xs.len() - 1;
    let mut e = 0.0;
    for (k, x) in xs.iter().enumerate() {
        let w = if k == 0 || k == n { 0.5 * task.dt } else { task.dt };
        e += w * (x[6] * x[6] + x[7] * x[7]);
    }
    e / task.t_e
}

/// Scores a command sequence (module docs). `commands.len()` must be `task.n_e`.
pub fn evaluate_commands(task: &Task, commands: &[[f64; 2]], alpha: f64) -> Evaluation {
    let moments = propagate_moments(&task.arm, &task.x0, commands, task.dt, task.k);
    let mut hand_mean = Vec::with_capacity(moments.mean.len());
    let mut hand_cov = Vec::with_capacity(moments.mean.len());
    for (x, p) in moments.mean.iter().zip(&moments.cov) {
        hand_mean.push(task.arm.hand(x));
        hand_cov.push(hand_covariance(&task.arm, x, p));
    }
    let mut p_in = Vec::with_capacity(task.n_e - task.n_f + 1);
    let mut ta = 0.0;
    for j in task.n_f..=task.n_e.min(commands.len()) {
        let c = task.target_centre(task.time(j));
        let p = task.quadrature.probability(c, hand_mean[j], &hand_cov[j]);
        ta += task.weights[j - task.n_f] * p;
        p_in.push(p);
    }
    let energy = energy_of_states(task, &moments.mean);
    let energy_term = alpha * energy / task.energy_ref;
    Evaluation {
        // Reported clamped; the cost keeps the raw (smooth) value.
        task_achievement: ta.clamp(0.0, 1.0),
        energy,
        energy_term,
        cost: (1.0 - ta) + energy_term,
        p_in,
        hand_mean,
        hand_cov,
        moments,
    }
}

/// Executes `commands` `rollouts` times on the noisy nonlinear arm (seeded) and measures the
/// trapezoid-weighted share of the tracking window with the hand inside the target circle.
pub fn monte_carlo_share(task: &Task, commands: &[[f64; 2]], rollouts: u32, seed: u64, planner_task_achievement: f64) -> MonteCarloShare {
    let mut rng = Rng::seed_from(seed);
    let noise = SignalDependentNoise { k: task.k };
    let r2 = task.radius * task.radius;
    let centres: Vec<[f64; 2]> = (task.n_f..=task.n_e).map(|j| task.target_centre(task.time(j))).collect();
    let (mut s1, mut s2) = (0.0, 0.0);
    for _ in 0..rollouts {
        let mut share = 0.0;
        rollout(&task.arm, &task.x0, commands, task.dt, noise, &mut rng, |k, x| {
            if k >= task.n_f && k <= task.n_e {
                let p = task.arm.hand(x);
                let c = centres[k - task.n_f];
                if (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) <= r2 {
                    share += task.weights[k - task.n_f];
                }
            }
        });
        s1 += share;
        s2 += share * share;
    }
    let n = rollouts.max(1) as f64;
    let mean = s1 / n;
    let var = if rollouts > 1 { ((s2 - n * mean * mean) / (n - 1.0)).max(0.0) } else { 0.0 };
    MonteCarloShare { rollouts, share_in_target: mean, standard_error: (var / n).sqrt(), planner_task_achievement }
}
