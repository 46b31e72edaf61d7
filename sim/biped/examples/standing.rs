//! The biped standing still on zero targets for 10 s, for impulse and multibody joints and
//! several solver iterations: physics steps per second, and whether it stays up.
//!
//! `cargo run --release -p biomim-sim-biped --example standing [sagittal|free] [boxes]`
//! (`boxes`: the free biped's light links with their boxes' own inertia, as before
//! `BipedConfig::link_inertia_kg_m2`; they fold standing on impulse joints)
//!
//! Why it is here: it is the quickest look at the accuracy/speed trade of rapier's settings (see
//! `bench/mujoco/README.md`): with impulse joints the standing biped needs about 8 solver
//! iterations to stay up, or 2 iterations of 4 Gauss–Seidel sweeps each (cheaper: a sweep does
//! not rebuild the constraints); with multibody joints one is enough, but a multibody step costs
//! more.
use biomim_sim_biped::{Biped, BipedConfig, Joints, Mode, LINK_INERTIA_KG_M2};
use std::time::Instant;

fn main() {
    let mode = match std::env::args().nth(1).as_deref() {
        Some("free") => Mode::Free,
        _ => Mode::Sagittal,
    };
    let link_inertia_kg_m2 = if std::env::args().nth(2).as_deref() == Some("boxes") { 0.0 } else { LINK_INERTIA_KG_M2 };
    // (solver iterations, Gauss–Seidel sweeps per iteration)
    let settings = [(8, 1), (4, 1), (2, 1), (1, 1), (2, 4), (1, 8), (8, 4), (1, 2), (1, 4), (2, 2)];
    for kind in [Joints::Impulse, Joints::Multibody] {
        for (iterations, sweeps) in settings {
            let cfg = BipedConfig { mode, link_inertia_kg_m2, joint_kind: kind, solver_iterations: iterations, pgs_iterations: sweeps, ..BipedConfig::default() };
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
                "{mode:?} (links {link_inertia_kg_m2} kg·m²), {kind:?} joints, {iterations} solver iterations × {sweeps} sweeps: {rate:.0} steps/s; {} (pelvis {start:.3} m at the start, lowest {lowest:.3} m; trunk tilt {:.3} rad at 10 s)",
                if stood { "stands" } else { "falls" },
                s.trunk_tilt
            );
        }
    }
}
