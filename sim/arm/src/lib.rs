//! The arm plant of the TOPS experiment (paper section III): a two-link planar arm (shoulder,
//! elbow) in the horizontal plane with the Uno, Kawato & Suzuki (1989) parameters, joint
//! viscosity, a second-order muscle filter from motor command to torque, and
//! signal-dependent command noise (Harris & Wolpert 1998). No zenoh, no threads.
//!
//! - [`arm`]: parameters (with their sources), kinematics, inverse/forward dynamics, the RK4
//!   step and its exact Jacobians.
//! - [`jet`]: Taylor jets for exact time derivatives (q̇…q⁗ through IK, τ…τ̈ through ID).
//! - [`noise`]: seeded xoshiro256** + Box–Muller, and the `u(1 + kε)` noise model.
//! - [`stats`]: mean/covariance propagation, Monte Carlo rollouts, calibration of k.
//!
//! Parameter values and their standing:
//!
//! | value | source | standing |
//! |---|---|---|
//! | L1 = 0.25, L2 = 0.35 m; M1 = 0.9, M2 = 1.1 kg; S1 = 0.11, S2 = 0.15 m; I1 = 0.065, I2 = 0.100 kg·m² | Uno, Kawato & Suzuki 1989 | "(check)" in NOTES.md: recalled, not confirmed here |
//! | viscosity b11 = b22 = 0.08, b12 = b21 = 0 N·m·s/rad | NOTES.md "viscosity ≈ 0.08" (Uno 1989) | "(check)"; diagonal form is our reading |
//! | muscle time constants 30 ms and 40 ms | Harris & Wolpert 1998 (NOTES.md: 30–40 ms) | "(check)" |
//! | noise k | calibrated ([`stats::calibrate_noise`]): 0.75 cm end-point SD of a 0.3 m, 0.5 s minimum-jerk reach at dt = 10 ms; k = 0.0367 from the start (−0.15, 0.35) m | NOTES.md: 0.5–1 cm |
//! | Li & Todorov 2004 set ([`arm::ArmParams::li_todorov`]) | NOTES.md | "verified in code" |

// Index loops mirror the equations (rows, joints, Taylor orders); negated comparisons such as
// `!(x > 0.0)` are deliberate: they reject NaN as well.
#![allow(clippy::needless_range_loop, clippy::neg_cmp_op_on_partial_ord)]

pub mod arm;
pub mod jet;
pub mod noise;
pub mod stats;

pub use arm::{idx, Arm, ArmParams, Mat8, Mat82, MuscleFilter, State};
pub use jet::Jet;
pub use noise::{Rng, SignalDependentNoise};
pub use stats::{
    calibrate_noise, endpoint_sd, endpoint_spread_monte_carlo, hand_covariance, min_jerk_rest_to_rest, plain_reach_commands, propagate_moments, rollout, whole_steps, Calibration,
    Moments,
};

/// What can go wrong in the arm model. Every message names the offending value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ArmError {
    #[error(
        "hand position ({x:.4}, {y:.4}) m is {distance:.4} m from the shoulder; the arm reaches \
         {min:.3}..{max:.3} m (with a margin from the fully stretched or folded arm)"
    )]
    OutOfReach { x: f64, y: f64, distance: f64, min: f64, max: f64 },
    #[error("the arm Jacobian is singular here")]
    Singular,
    #[error("{0} is not finite")]
    NotFinite(&'static str),
    #[error("arm parameter `{name}` = {value} {reason}")]
    Parameter { name: &'static str, value: f64, reason: &'static str },
    #[error("duration {duration} s is not a whole number of steps of {dt} s")]
    Steps { duration: f64, dt: f64 },
}
