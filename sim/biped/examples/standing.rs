//! The biped standing still on zero targets for 10 s, for impulse and multibody joints and
//! several solver iterations: physics steps per second, and whether it stays up.
//!
//! `cargo run --release -p biomim-sim-biped --example standing [sagittal|free]`
//!
//! Why it is here: it is the quickest look at the accuracy/speed trade of rapier's settings (see
//! `bench/mujoco/README.md`): with impulse joints the standing biped needs about 8 solver
//! iterations to stay up, or 2 iterations of 4 Gauss–Seidel sweeps each (cheaper: a sweep does
//! not rebuild the constraints); with multibody joints one is enough, but a multibody step costs
//! more.
use biomim_sim_biped::{Biped, BipedConfig, Joints, Mode};
use std::time::Instant;

fn main() {
    let mode = match std::env::args().nth(1).as_deref() {
        Some("free") => Mode::Free,
        _ => Mode::Sagittal,
    };
    // (solver iterations, Gauss–Seidel sweeps per iteration)
    let settings = [(8, 1), (4, 1), (2, 1), (1, 1), (2, 4), (1, 8)];
    for kind in [Joints::Impulse, Joints::Multibody] {
        for (iterations, sweeps) in settings {
            let cfg = BipedConfig { mode, joint_kind: kind, solver_iterations: iterations, pgs_iterations: sweeps, ..BipedConfig::default() };
            let mut b = Biped::new(cfg.clone()).expect("the default biped builds");
            let start = b.state().pelvis_pos[1];
            let ticks = (10.0 / cfg.tick_s()).round() as u32;
            let t0 = Instant::now();
            let mut lowest = f64::INFINITY;
            for _ in 0..ticks {
                b.step();
                lowest = lowest.min(b.state().pelvis_pos[1]);
            }
            let rate = (ticks * cfg.substeps) as f64 / t0.elapsed().as_secs_f64();
            let s = b.state();
            let stood = lowest > 0.9 * start;
            println!(
                "{mode:?}, {kind:?} joints, {iterations} solver iterations × {sweeps} sweeps: {rate:.0} steps/s; {} (pelvis {start:.3} m at the start, lowest {lowest:.3} m; trunk tilt {:.3} rad at 10 s)",
                if stood { "stands" } else { "falls" },
                s.trunk_tilt
            );
        }
    }
}
