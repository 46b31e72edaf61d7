//! One biped configuration standing on zero targets, stepped for a given simulated time: a
//! target for `perf record` (the standing example mixes eight configurations).
//!
//! `cargo run --release -p biomim-sim-biped --example rate -- [impulse|multibody] [ITERATIONS] [SECONDS] [sagittal|free] [SWEEPS] [FRICTION_EVERY_SWEEP: true|false] [STABILIZATION_SWEEPS]`
use biomim_sim_biped::{Biped, BipedConfig, Joints, Mode};
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let kind = if a.get(1).is_some_and(|x| x == "multibody") { Joints::Multibody } else { Joints::Impulse };
    let iterations: u32 = a.get(2).and_then(|x| x.parse().ok()).unwrap_or(4);
    let seconds: f64 = a.get(3).and_then(|x| x.parse().ok()).unwrap_or(20.0);
    let mode = if a.get(4).is_some_and(|x| x == "free") { Mode::Free } else { Mode::Sagittal };
    let sweeps: u32 = a.get(5).and_then(|x| x.parse().ok()).unwrap_or(1);
    let friction_in_bias_pass = a.get(6).is_some_and(|x| x == "true");
    let stabilization_iterations: u32 = a.get(7).and_then(|x| x.parse().ok()).unwrap_or(1);
    let cfg =
        BipedConfig { mode, joint_kind: kind, solver_iterations: iterations, pgs_iterations: sweeps, friction_in_bias_pass, stabilization_iterations, ..BipedConfig::default() };
    let mut b = Biped::new(cfg.clone()).expect("the default biped builds");
    let ticks = (seconds / cfg.tick_s()).round() as u32;
    let t0 = Instant::now();
    for _ in 0..ticks {
        b.step();
    }
    let rate = (ticks * cfg.substeps) as f64 / t0.elapsed().as_secs_f64();
    // A digest of the end state's bits (FNV-1a over every body's pose and the joint angles and
    // velocities): two builds (other compiler flags, say) that step alike print the same.
    let s = b.state();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bits: u64| {
        for byte in bits.to_le_bytes() {
            h = (h ^ byte as u64).wrapping_mul(0x0100_0000_01b3);
        }
    };
    s.angles.iter().chain(&s.velocities).chain(&s.pelvis_pos).for_each(|x| eat(x.to_bits()));
    s.bodies.iter().flat_map(|p| p.pos.iter().chain(&p.rot)).for_each(|x| eat(x.to_bits() as u64));
    let friction = biomim_sim_biped::friction_solved(friction_in_bias_pass, stabilization_iterations);
    println!("{mode:?}, {kind:?} joints, {iterations} iterations × {sweeps} sweeps, {stabilization_iterations} stabilization sweep(s), friction solved {friction}: {rate:.0} steps/s over {seconds} s; pelvis at {:.3} m; state digest {h:016x}", b.pelvis_height_m());
}
