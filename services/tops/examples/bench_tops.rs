//! Solve time per model on the paper's moving-target task (median of repeated solves, one
//! thread: nothing here spawns threads), then the full experiment: the table, Monte Carlo
//! execution (10 000 rollouts per plan), the TOPS starts and the verdict on the paper's claim.
//!
//! ```sh
//! CARGO_TARGET_DIR=/work/biomim-target cargo run --release -p biomim-tops --example bench_tops [-- out.json]
//! ```
//! With a path argument the full experiment result (paths, speed profiles, commands, table) is
//! written there as JSON.

use biomim_protocol::tops::{TaskSpec, TrajectoryModel};
use biomim_tops::experiment::{format_table, plan_model, run_experiment, ExperimentSettings, TopsSeeds};
use biomim_tops::minimum_jerk::MinimumJerk;
use biomim_tops::task::Task;
use biomim_tops::tops::TopsSettings;
use std::time::Instant;

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    xs[xs.len() / 2]
}

fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    let mut ts = Vec::with_capacity(reps);
    for _ in 0..reps {
        let t0 = Instant::now();
        std::hint::black_box(f());
        ts.push(t0.elapsed().as_secs_f64());
    }
    let min = ts.iter().cloned().fold(f64::INFINITY, f64::min);
    (median(ts), min)
}

fn fmt(s: f64) -> String {
    if s < 1e-3 {
        format!("{:8.2} µs", s * 1e6)
    } else if s < 1.0 {
        format!("{:8.2} ms", s * 1e3)
    } else {
        format!("{:8.3} s ", s)
    }
}

fn main() {
    let out_path = std::env::args().nth(1);
    let spec = TaskSpec::paper();
    let (t_task, _) = time(20, || Task::new(&spec).map(|t| t.k));
    let task = match Task::new(&spec) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("task: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "Moving-target task (paper III.B): start {:?} m, target at +{:?} m at t_f = {} s, v = {:?} m/s, a = {:?} m/s^2, D_T = {} m, t_e = {} s, dt = {} s",
        spec.start_m, spec.target.offset_m, spec.timing.t_f_s, spec.target.velocity_mps, spec.target.acceleration_mps2, spec.target.diameter_m, spec.timing.t_e_s, spec.timing.dt_s
    );
    println!("noise k = {:.5} (calibrated: {:?})", task.k, task.calibration.map(|c| c.target_sd_m));
    println!("E_ref = {:.3} N^2 m^2 (= 100 x E_MJ)", task.energy_ref);
    println!("task set-up (validation, calibration of k, E_ref): median {}", fmt(t_task).trim());
    println!();
    println!("Solve time per model, median of repeats, one thread:");
    let settings = TopsSettings::default();
    let (mj_q, mj_qmin) = time(20_000, || MinimumJerk::ballistic(&task));
    println!("  {:<34} {}  (min {})  x20000", "MJ quintic (closed form)", fmt(mj_q), fmt(mj_qmin).trim());
    let (mj_p, _) = time(2000, || MinimumJerk::plan(&task).map(|p| p.commands.len()));
    println!("  {:<34} {}  x2000", "MJ + feed-forward command", fmt(mj_p));
    for (m, reps) in [(TrajectoryModel::MinimumTorqueChange, 30), (TrajectoryModel::MinimumCommandedTorqueChange, 30), (TrajectoryModel::MinimumVariance, 30)] {
        let (t, tmin) = time(reps, || plan_model(&task, m, 0.0, &settings, TopsSeeds::All).map(|p| p.commands.len()));
        println!("  {:<34} {}  (min {})  x{reps}", m.label(), fmt(t), fmt(tmin).trim());
    }
    for alpha in [0.0, 5.0] {
        for (seeds, name) in [(TopsSeeds::Quick, "2 starts"), (TopsSeeds::All, "3 starts")] {
            let mut per_start = Vec::new();
            let (t, tmin) = time(3, || {
                let p = plan_model(&task, TrajectoryModel::Tops, alpha, &settings, seeds);
                if let Ok(p) = &p {
                    per_start.extend(p.tops_starts.iter().map(|s| s.time_s));
                }
                p.map(|p| p.commands.len())
            });
            println!("  {:<34} {}  (min {})  x3; per start: median {}", format!("TOPS({alpha}) {name}"), fmt(t), fmt(tmin).trim(), fmt(median(per_start)).trim());
        }
    }
    println!();
    let t0 = Instant::now();
    let result = match run_experiment(&spec, &ExperimentSettings::default()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("experiment failed: {e}");
            std::process::exit(1);
        }
    };
    println!("Experiment (all models + 10 000 Monte Carlo rollouts each) in {:.2} s", t0.elapsed().as_secs_f64());
    println!("dev = signed largest deviation of the ballistic path (0..t_f) from its chord, + = the target's side;");
    println!("T_A predicted (linearised moments), MC = measured share of time in the target; C_T at the row's alpha");
    println!("(TOPS: its alpha; others 0) and at alpha = 5; exec = plan vs predicted mean of its command.");
    print!("{}", format_table(&result));
    println!();
    println!("Monte Carlo vs prediction:");
    for m in &result.models {
        if let (Some(mc), Some(z)) = (m.monte_carlo, m.monte_carlo_z) {
            println!(
                "  {:<8} predicted T_A {:.4}, measured {:.4} ± {:.4} (n = {}), z = {:+.2}; peak command {:.2} N·m",
                m.label, mc.planner_task_achievement, mc.share_in_target, mc.standard_error, mc.rollouts, z, m.peak_command_nm
            );
        }
    }
    println!();
    for m in result.models.iter().filter(|m| !m.tops_starts.is_empty()) {
        println!("{} starts:", m.label);
        for s in &m.tops_starts {
            println!(
                "  {:<18} C_T {:.5} -> {:.6}, T_A {:.4}, dev {:+.2} mm, {} it, |grad| {:.1e}, {:?}, {:.2} s{}",
                s.seed,
                s.initial_cost,
                s.cost,
                s.task_achievement,
                1000.0 * s.signed_deviation_m,
                s.iterations,
                s.gradient_norm,
                s.status,
                s.time_s,
                if s.chosen { "  <- chosen" } else { "" }
            );
        }
    }
    println!();
    println!("reproduces_paper_claim = {}", result.reproduces_paper_claim);
    println!("{}", result.verdict);
    if let Some(p) = out_path {
        match serde_json::to_string_pretty(&result) {
            Ok(j) => match std::fs::write(&p, j) {
                Ok(()) => println!("wrote {p}"),
                Err(e) => eprintln!("cannot write {p}: {e}"),
            },
            Err(e) => eprintln!("cannot serialise: {e}"),
        }
    }
}
