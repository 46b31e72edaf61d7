//! Minimum jerk (Flash & Hogan 1985; paper ref. [26]): the hand path minimising ∫‖x⃛‖² dt is,
//! per coordinate, the quintic meeting position, velocity and acceleration at both ends.
//!
//! With `x(t) = c0 + c1 t + … + c5 t⁵` on [0, T], c0 = p0, c1 = v0, c2 = a0/2, and with
//! `h = p1 − p0 − v0 T − a0 T²/2`, `dv = v1 − v0 − a0 T`, `da = a1 − a0`:
//! ```text
//! c3 = (10 h − 4 dv T + da T²/2) / T³
//! c4 = (−15 h + 7 dv T − da T²) / T⁴
//! c5 = (6 h − 3 dv T + da T²/2) / T⁵
//! ```
//! (the solution of the 3 × 3 end-condition system). For the paper's task (start at rest,
//! end = the target centre's state at t_f: (0.3, 0) m, (0, 0.8) m/s, (0, −3.2) m/s², T = 0.5 s)
//! this gives (c3, c4, c5) = (24, −72, 57.6) in x and (−16, 57.6, −51.2) in y (NOTES.md).
//!
//! On the task the MJ hand path covers the ballistic part [0, t_f]; from t_f on the hand
//! follows the target centre (whose state it matches at t_f). The motor command executing it
//! is the feed-forward command: inverse kinematics and dynamics by jets give the torque at each
//! step end, met exactly through the sampled muscle filter from rest
//! ([`biomim_sim_arm::Arm::commands_for_joint_path`]).

use crate::task::Task;
use crate::PlanError;
use biomim_protocol::tops::SolverInfo;
use biomim_sim_arm::Jet;
use std::time::Instant;

/// One coordinate's quintic on [0, T].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    pub c: [f64; 6],
    pub duration: f64,
}

impl Quintic {
    /// The quintic with the given end conditions (module docs).
    pub fn from_boundary(p0: f64, v0: f64, a0: f64, p1: f64, v1: f64, a1: f64, t: f64) -> Self {
        let h = p1 - p0 - v0 * t - 0.5 * a0 * t * t;
        let dv = v1 - v0 - a0 * t;
        let da = a1 - a0;
        Quintic {
            c: [
                p0,
                v0,
                0.5 * a0,
                (10.0 * h - 4.0 * dv * t + 0.5 * da * t * t) / t.powi(3),
                (-15.0 * h + 7.0 * dv * t - da * t * t) / t.powi(4),
                (6.0 * h - 3.0 * dv * t + 0.5 * da * t * t) / t.powi(5),
            ],
            duration: t,
        }
    }

    /// Derivatives 0..=5 at t.
    pub fn derivatives(&self, t: f64) -> [f64; 6] {
        let c = &self.c;
        [
            c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5])))),
            c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5]))),
            2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5])),
            6.0 * c[3] + t * (24.0 * c[4] + t * 60.0 * c[5]),
            24.0 * c[4] + t * 120.0 * c[5],
            120.0 * c[5],
        ]
    }

    /// ∫₀ᵀ x⃛² dt (the jerk cost of this coordinate), by 8-point Gauss–Legendre (exact: the
    /// integrand is a quartic).
    pub fn jerk_cost(&self) -> f64 {
        let (x, w) = crate::quadrature::gauss_legendre(8);
        let t = self.duration;
        x.iter()
            .zip(&w)
            .map(|(s, w)| {
                let d = self.derivatives(0.5 * t * (s + 1.0));
                0.5 * t * w * d[3] * d[3]
            })
            .sum()
    }
}

/// The minimum-jerk plan of the task.
#[derive(Debug, Clone)]
pub struct MinimumJerk {
    pub x: Quintic,
    pub y: Quintic,
    /// One command per step over [0, t_e].
    pub commands: Vec<[f64; 2]>,
    pub solver: SolverInfo,
    pub solve_time_s: f64,
}

impl MinimumJerk {
    /// The ballistic quintic only (no command): start at rest, end at the target centre's
    /// state at t_f. Microseconds.
    pub fn ballistic(task: &Task) -> (Quintic, Quintic) {
        let (p, v, a) = (task.target_f, task.target_v, task.target_a);
        let s = task.start;
        let t = task.t_f;
        (Quintic::from_boundary(s[0], 0.0, 0.0, p[0], v[0], a[0], t), Quintic::from_boundary(s[1], 0.0, 0.0, p[1], v[1], a[1], t))
    }

    /// Hand jet at time t: the quintic before t_f, the target centre after.
    pub fn hand_jet(task: &Task, x: &Quintic, y: &Quintic, t: f64) -> [Jet<5>; 2] {
        if t < task.t_f {
            let (dx, dy) = (x.derivatives(t), y.derivatives(t));
            [Jet::from_derivatives([dx[0], dx[1], dx[2], dx[3], dx[4]]), Jet::from_derivatives([dy[0], dy[1], dy[2], dy[3], dy[4]])]
        } else {
            task.target_jet(t)
        }
    }

    /// The full plan: quintic and its feed-forward command.
    pub fn plan(task: &Task) -> Result<MinimumJerk, PlanError> {
        let t0 = Instant::now();
        let (x, y) = Self::ballistic(task);
        // Self-check: the end conditions hold.
        let mut viol = 0.0f64;
        let (dx0, dy0) = (x.derivatives(0.0), y.derivatives(0.0));
        let (dx1, dy1) = (x.derivatives(task.t_f), y.derivatives(task.t_f));
        let want_end = [(task.target_f[0], task.target_f[1]), (task.target_v[0], task.target_v[1]), (task.target_a[0], task.target_a[1])];
        let want_start = [(task.start[0], task.start[1]), (0.0, 0.0), (0.0, 0.0)];
        for k in 0..3 {
            viol = viol.max((dx0[k] - want_start[k].0).abs()).max((dy0[k] - want_start[k].1).abs()).max((dx1[k] - want_end[k].0).abs()).max((dy1[k] - want_end[k].1).abs());
        }
        if !(viol < 1e-9) {
            return Err(PlanError::SolverFailed { model: "MJ", reason: format!("end conditions violated by {viol:e}") });
        }
        let commands = task.arm.commands_for_joint_path(task.n_e, task.dt, |t| {
            task.arm.inverse_kinematics_jet(&Self::hand_jet(task, &x, &y, t)).map_err(|e| PlanError::Infeasible(format!("MJ path at t = {t:.3} s: {e}")))
        })?;
        let solve_time_s = t0.elapsed().as_secs_f64();
        Ok(MinimumJerk {
            x,
            y,
            commands,
            solver: SolverInfo {
                method: "closed-form quintic (Flash & Hogan 1985) + feed-forward command".into(),
                status: "solved".into(),
                iterations: 0,
                residual: 0.0,
                constraint_violation: viol,
            },
            solve_time_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// NOTES.md: coefficients (24, −72, 57.6) and (−16, 57.6, −51.2); the dip of −0.0923 m at
    /// t = 0.3275 s; path/chord 1.284; peak speed 1.201 m/s at 0.237 s.
    #[test]
    fn paper_task_numbers_from_notes() {
        let x = Quintic::from_boundary(0.0, 0.0, 0.0, 0.3, 0.0, 0.0, 0.5);
        let y = Quintic::from_boundary(0.0, 0.0, 0.0, 0.0, 0.8, -3.2, 0.5);
        for (got, want) in x.c[3..].iter().zip([24.0, -72.0, 57.6]) {
            assert!((got - want).abs() < 1e-9, "x: {got} vs {want}");
        }
        for (got, want) in y.c[3..].iter().zip([-16.0, 57.6, -51.2]) {
            assert!((got - want).abs() < 1e-9, "y: {got} vs {want}");
        }
        assert_eq!(&x.c[..3], &[0.0, 0.0, 0.0]);
        // The dip: y' = 0 in (0, T) by bisection on the velocity.
        let (mut lo, mut hi) = (0.2, 0.45);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if y.derivatives(mid)[1] < 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let t_dip = 0.5 * (lo + hi);
        assert!((t_dip - 0.3275).abs() < 5e-4, "dip at {t_dip}");
        assert!((y.derivatives(t_dip)[0] + 0.0923).abs() < 5e-5, "dip {}", y.derivatives(t_dip)[0]);
        // Path length over chord and peak speed on a fine grid.
        let n = 50_000;
        let (mut len, mut peak, mut t_peak) = (0.0, 0.0, 0.0);
        let mut prev = [0.0, 0.0];
        for i in 1..=n {
            let t = 0.5 * i as f64 / n as f64;
            let p = [x.derivatives(t)[0], y.derivatives(t)[0]];
            len += ((p[0] - prev[0]).powi(2) + (p[1] - prev[1]).powi(2)).sqrt();
            prev = p;
            let v = x.derivatives(t)[1].hypot(y.derivatives(t)[1]);
            if v > peak {
                peak = v;
                t_peak = t;
            }
        }
        assert!((len / 0.3 - 1.284).abs() < 5e-4, "path/chord {}", len / 0.3);
        assert!((peak - 1.201).abs() < 5e-4, "peak {peak}");
        assert!((t_peak - 0.237).abs() < 5e-4, "t_peak {t_peak}");
    }

    /// Rest-to-rest: peak speed 1.875·D/T at T/2, and any quintic's end conditions hold.
    #[test]
    fn rest_to_rest_and_general_boundaries() {
        let (d, t) = (0.3, 0.5);
        let q = Quintic::from_boundary(0.1, 0.0, 0.0, 0.1 + d, 0.0, 0.0, t);
        assert!((q.derivatives(t / 2.0)[1] - 1.875 * d / t).abs() < 1e-12);
        let q = Quintic::from_boundary(0.3, -1.0, 2.0, -0.2, 0.7, -5.0, 0.8);
        let (a, b) = (q.derivatives(0.0), q.derivatives(0.8));
        for (got, want) in [(a[0], 0.3), (a[1], -1.0), (a[2], 2.0), (b[0], -0.2), (b[1], 0.7), (b[2], -5.0)] {
            assert!((got - want).abs() < 1e-10);
        }
        // Rest-to-rest jerk cost 720 D²/T⁵ (Flash & Hogan 1985).
        let q = Quintic::from_boundary(0.0, 0.0, 0.0, d, 0.0, 0.0, t);
        assert!((q.jerk_cost() - 720.0 * d * d / t.powi(5)).abs() < 1e-8 * 720.0 * d * d / t.powi(5));
    }

    /// The MJ quintic minimises jerk: perturbations that keep the end conditions cost more.
    #[test]
    fn quintic_is_the_jerk_minimiser() {
        let q = Quintic::from_boundary(0.0, 0.0, 0.0, 0.0, 0.8, -3.2, 0.5);
        let base = q.jerk_cost();
        // s³(T−s)³ vanishes with its first two derivatives at both ends.
        let (x, w) = crate::quadrature::gauss_legendre(16);
        for eps in [1e-2, -1e-2, 1e-1] {
            let cost: f64 = x
                .iter()
                .zip(&w)
                .map(|(s, w)| {
                    let t = 0.25 * (s + 1.0);
                    // third derivative of eps·t³(T−t)³ with T = 0.5, expanded numerically.
                    let h = 1e-3;
                    let f = |t: f64| q.derivatives(t)[0] + eps * t.powi(3) * (0.5 - t).powi(3) * 1e3;
                    let j = (f(t + 2.0 * h) - 2.0 * f(t + h) + 2.0 * f(t - h) - f(t - 2.0 * h)) / (2.0 * h.powi(3));
                    0.25 * w * j * j
                })
                .sum();
            assert!(cost > base, "eps {eps}: {cost} <= {base}");
        }
    }

    #[test]
    fn plan_on_paper_task() {
        let task = Task::paper().unwrap();
        let mj = MinimumJerk::plan(&task).unwrap();
        assert_eq!(mj.commands.len(), 100);
        assert!(mj.solver.constraint_violation < 1e-9);
        assert!(mj.commands.iter().flatten().all(|u| u.is_finite()));
    }
}
