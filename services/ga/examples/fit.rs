//! In-process staged fit without the bus, for quick experiments:
//! `cargo run --release -p biomim-ga --example fit -- [generations] [population] [seed]`.
use biomim_ga::engine::{Advance, FitConfig, GaConfig, StagedFit};
use biomim_ga::gait::{load_targets, EMBEDDED_CSV};
use biomim_ga::Evaluator;
use biomim_protocol::ga::{EvalSettings, Structure};
use std::time::Instant;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let gens: u32 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(100);
    let pop: usize = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(500);
    let seed: u64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(1);
    let config = FitConfig {
        seed,
        ga: GaConfig { generations: gens, population: pop, ..GaConfig::default() },
        settings: EvalSettings { dt_s: 0.01, transient_s: 3.0, cycles: 2, u0: 1.0, tau_min_s: 0.02, tau_scale_s: 0.2 },
        targets: load_targets(EMBEDDED_CSV, "embedded", "Free", 1.0).unwrap(),
        structure: Structure::PAPER,
        compare_structures: true,
        walk: None,
    };
    let mut fit = StagedFit::new(config).unwrap();
    let t0 = Instant::now();
    let mut ev = Evaluator::new(fit.problem()).unwrap();
    while !fit.is_finished() {
        for i in fit.pending() {
            let v = fit.values(fit.genome(i));
            let e = ev.error(&v).unwrap();
            fit.record(i, e);
        }
        match fit.advance() {
            Advance::StepDone { result, .. } => {
                println!("{:7} E={:.3} evals={} t={:.1}s", result.label, result.best_error, result.evaluations, t0.elapsed().as_secs_f64());
                if !fit.is_finished() {
                    ev = Evaluator::new(fit.problem()).unwrap();
                }
            }
            Advance::Generation { generation, stats, label, .. } if generation % 20 == 0 => {
                println!("  {label} gen {generation}: min {:.3} mean {:.3}", stats.min, stats.mean);
            }
            _ => {}
        }
    }
    let n = fit.evaluations();
    let dt = t0.elapsed().as_secs_f64();
    println!("{n} evaluations in {dt:.1} s: {:.0}/s", n as f64 / dt);
}
