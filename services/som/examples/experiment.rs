//! Runs the whole SOM navigation experiment and writes a run folder.
//!
//! ```text
//! cargo run --release -p biomim-som --example experiment -- \
//!     [--out runs/<name>] [--steps 10000] [--trials 5] [--seed 2026] [--bad-examples] \
//!     [--noise SD_M] [--quick]
//! ```
//! `--noise`: Gaussian sonar noise (m) during the trials (teaching data stays exact).
//! SOR variants: `--clip M` (input clip), `--sigma-end S` (final radius), `--output-weight W`,
//! `--gamma G` (similarity-weighted recall instead of the winner's output).
//! `--quick`: 1,000 steps, 2 trials. Prints the report (also written to `<out>/report.md`).

use biomim_som::experiment::{report_md, run_experiment, ExperimentConfig};
use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let get = |name: &str| -> Option<String> { args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned()) };
    let mut cfg = ExperimentConfig::default();
    if args.iter().any(|a| a == "--quick") {
        cfg.steps = 1000;
        cfg.trials_per_map = 2;
    }
    let parse = |name: &str| -> Result<Option<u64>, String> { get(name).map(|v| v.parse::<u64>().map_err(|e| format!("{name} {v}: {e}"))).transpose() };
    match (parse("--steps"), parse("--trials"), parse("--seed")) {
        (Ok(s), Ok(t), Ok(seed)) => {
            if let Some(s) = s {
                cfg.steps = s;
            }
            if let Some(t) = t {
                cfg.trials_per_map = t as usize;
            }
            if let Some(seed) = seed {
                cfg.seed = seed;
            }
        }
        (a, b, c) => {
            for e in [a.err(), b.err(), c.err()].into_iter().flatten() {
                eprintln!("experiment: {e}");
            }
            return ExitCode::FAILURE;
        }
    }
    cfg.with_bad_examples = args.iter().any(|a| a == "--bad-examples");
    if let Some(v) = get("--noise") {
        match v.parse::<f64>() {
            Ok(sd) if sd >= 0.0 => {
                cfg.world.sonar.noise_sd_m = sd;
                cfg.pool_world.sonar.noise_sd_m = sd;
            }
            _ => {
                eprintln!("experiment: --noise {v} must be a number >= 0 (metres)");
                return ExitCode::FAILURE;
            }
        }
    }
    // Variants of the SOR map (defaults in ExperimentConfig::default()).
    let float = |name: &str| get(name).map(|v| v.parse::<f64>().map_err(|e| format!("{name} {v}: {e}")));
    for (name, slot) in [("--clip", 0), ("--sigma-end", 1), ("--output-weight", 2), ("--gamma", 3)] {
        match float(name) {
            None => {}
            Some(Err(e)) => {
                eprintln!("experiment: {e}");
                return ExitCode::FAILURE;
            }
            Some(Ok(v)) => match slot {
                0 => cfg.sor.input_clip = v,
                1 => {
                    if let biomim_som::SorTraining::Batch(b) = &mut cfg.sor.training {
                        b.radius.end = v;
                    }
                }
                2 => cfg.sor.output_weight = v,
                _ => cfg.sor.recall = biomim_som::Recall::WeightedAverage { gamma: v },
            },
        }
    }
    let out = get("--out").map(PathBuf::from);
    match run_experiment(&cfg, out.as_deref()) {
        Ok(r) => {
            println!("{}", report_md(&r));
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("experiment: {e}");
            ExitCode::FAILURE
        }
    }
}
