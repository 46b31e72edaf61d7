//! Does the bulge side of TOPS depend on the modelling choices the paper leaves open? Runs MJ
//! and TOPS(0), TOPS(5) (two starts each) on variants of the moving-target task: start posture,
//! noise level, arm parameters, RBF count, step, α scale, muscle time constants.
//!
//! ```sh
//! CARGO_TARGET_DIR=/work/biomim-target cargo run --release -p biomim-tops --example sensitivity
//! ```

use biomim_protocol::tops::{TaskSpec, TrajectoryModel};
use biomim_sim_arm::{Arm, ArmParams, MuscleFilter};
use biomim_tops::experiment::{plan_model, table_row, TopsSeeds};
use biomim_tops::task::Task;
use biomim_tops::tops::TopsSettings;

struct Variant {
    name: String,
    spec: TaskSpec,
    arm: Arm,
    tops: TopsSettings,
    alphas: Vec<f64>,
}

fn main() {
    let base = TaskSpec::paper();
    let arm = Arm::uno1989();
    let ts = TopsSettings::default();
    let v = |name: &str, spec: TaskSpec, arm: Arm, tops: TopsSettings| Variant { name: name.into(), spec, arm, tops, alphas: vec![0.0, 5.0] };
    let mut variants = vec![v("baseline", base, arm, ts)];
    for (name, sd) in [("noise SD 0.5 cm", 0.005), ("noise SD 1 cm", 0.01), ("noise SD 2 cm", 0.02)] {
        let mut s = base;
        s.noise.calibration_sd_m = sd;
        variants.push(v(name, s, arm, ts));
    }
    for start in [[-0.15, 0.30], [-0.15, 0.42], [-0.30, 0.30], [0.0, 0.30], [-0.25, 0.20]] {
        let mut s = base;
        s.start_m = start;
        variants.push(v(&format!("start {start:?}"), s, arm, ts));
    }
    variants.push(v("Li & Todorov arm", base, Arm { params: ArmParams::li_todorov(), ..arm }, ts));
    variants.push(v("muscle 10/10 ms", base, Arm { muscle: MuscleFilter { t1: 0.01, t2: 0.01 }, ..arm }, ts));
    variants.push(v("RBF M = 10", base, arm, TopsSettings { basis: 10, ..ts }));
    variants.push(v("RBF M = 24", base, arm, TopsSettings { basis: 24, ..ts }));
    let mut s = base;
    s.timing.dt_s = 0.005;
    variants.push(v("dt = 5 ms", s, arm, ts));
    variants.push(Variant { alphas: vec![50.0, 500.0], ..v("alpha 50, 500", base, arm, ts) });

    println!("{:<22} {:>8} {:>9} | {:>22} {:>22}", "variant", "k", "MJ dev", "TOPS(a0) dev / T_A", "TOPS(a1) dev / T_A");
    for var in variants {
        let task = match Task::with_arm(&var.spec, var.arm) {
            Ok(t) => t,
            Err(e) => {
                println!("{:<22} task error: {e}", var.name);
                continue;
            }
        };
        let mj = match plan_model(&task, TrajectoryModel::MinimumJerk, 0.0, &var.tops, TopsSeeds::Quick) {
            Ok(p) => p,
            Err(e) => {
                println!("{:<22} MJ error: {e}", var.name);
                continue;
            }
        };
        let (mj_row, _) = table_row(&task, &mj, 0.0);
        let mut cols = Vec::new();
        for &a in &var.alphas {
            match plan_model(&task, TrajectoryModel::Tops, a, &var.tops, TopsSeeds::Quick) {
                Ok(p) => {
                    let (row, _) = table_row(&task, &p, a);
                    let starts: Vec<String> = p.tops_starts.iter().map(|s| format!("{:+.1}", 1000.0 * s.signed_deviation_m)).collect();
                    cols.push(format!("a={a}: {:+6.1} mm / {:.4} (starts {})", 1000.0 * row.signed_deviation_m, row.task_achievement, starts.join(", ")));
                }
                Err(e) => cols.push(format!("a={a}: error {e}")),
            }
        }
        println!("{:<22} {:>8.4} {:>+7.1}mm | {}", var.name, task.k, 1000.0 * mj_row.signed_deviation_m, cols.join(" | "));
    }
}
